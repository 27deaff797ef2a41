"""#16: errors before the work, named and in one line; physically impossible states refused;
malformed truth a warning; statuses beside every reported number; policies that remember
their environment. (Output transactions: tests/test_io_transaction.py.)"""

from __future__ import annotations

import json
import shutil
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hillmj
from hillmj.forces import invalid_state_reason, mtc_forces, see_strain_limit
from hillmj.recordings import RecordingError, bundled_recordings, checked_truth, read_recording

MUSCLE = hillmj.load_muscle("piglet_soleus")


def _bundled(stem: str):
    return next(p for p in bundled_recordings() if p.stem == stem)


def _copy_recording(tmp_path, stem="iso_clean_1.00"):
    src = _bundled(stem)
    dst = tmp_path / f"{stem}.csv"
    shutil.copy(src, dst)
    shutil.copy(src.with_suffix(".json"), dst.with_suffix(".json"))
    return dst


# -- item 1: output location and inputs checked before any work ---------------------------------


@pytest.mark.parametrize("where", ["file/sub", "/proc/hillmj-out"])
def test_a_bad_out_fails_before_any_reconstruction(tmp_path, cli, monkeypatch, where):
    import hillmj.cli.reconstruct_cmd as cmd

    (tmp_path / "file").write_text("x")
    monkeypatch.setattr(cmd, "run_job", lambda *a, **k: pytest.fail("computed before checking --out"))
    out = where if where.startswith("/") else tmp_path / where
    code, cap = cli(["reconstruct", "--bundled", "default", "--method", "ocp", "--out", out])
    assert code == 2 and cap.err.count("\n") == 1, cap.err
    assert "cannot write results to" in cap.err or "cannot create the output directory" in cap.err
    assert "Traceback" not in cap.err


def test_a_malformed_truth_is_a_warning_and_scoring_is_skipped(tmp_path):
    path = _copy_recording(tmp_path)
    doc = json.loads(path.with_suffix(".json").read_text())
    doc["truth"]["stimulation"].pop("times")
    doc["truth"]["noise"] = {"force_N_sd": "a lot"}
    path.with_suffix(".json").write_text(json.dumps(doc))
    rec = read_recording(path)
    assert "stimulation" not in rec.truth and "noise" not in rec.truth and "muscle" in rec.truth
    assert len(rec.warnings) == 2 and all(str(path.with_suffix(".json")) in w for w in rec.warnings)
    assert "lacks times" in rec.warnings[0] and "'a lot'" in rec.warnings[1]


@pytest.mark.parametrize("truth", ["yes", 3, ["x"], None])
def test_a_truth_that_is_not_an_object_is_dropped(truth):
    kept, notes = checked_truth(truth, "r.json", 10)
    assert kept == {} and len(notes) == (0 if truth is None else 1)


def test_a_malformed_truth_does_not_stop_the_reconstruction(tmp_path, cli):
    path = _copy_recording(tmp_path)
    doc = json.loads(path.with_suffix(".json").read_text())
    doc["truth"] = "yes"
    path.with_suffix(".json").write_text(json.dumps(doc))
    code, cap = cli(["reconstruct", path, "--method", "ocp", "--no-progress", "--out", tmp_path / "o"])
    assert code == 0, cap.err
    assert "truth is a str" in cap.err and (tmp_path / "o" / "ocp.csv").is_file()


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [("activation", ["x"], "expected a string"), ("mode", "wobbly", "expected one of isometric, concentric"),
     ("l_mtc", "long", "expected a number"), ("mass", True, "expected a number")],
)  # fmt: skip
def test_sidecar_types_are_checked_naming_the_sidecar(tmp_path, key, value, expected):
    path = _copy_recording(tmp_path)
    doc = json.loads(path.with_suffix(".json").read_text())
    doc[key] = value
    path.with_suffix(".json").write_text(json.dumps(doc))
    with pytest.raises(RecordingError, match=f"{key} = .* is invalid: {expected}") as err:
        read_recording(path)
    assert str(path.with_suffix(".json")) in str(err.value)


def test_binary_garbage_names_the_file(tmp_path):
    path = tmp_path / "garbage.csv"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(RecordingError, match="garbage.csv: not a text CSV"):
        read_recording(path)
    side = _copy_recording(tmp_path).with_suffix(".json")
    side.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(RecordingError, match=f"{side.name}: not a text JSON"):
        read_recording(side.with_suffix(".csv"))


_cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=4), st.just(""), st.just("1e308")
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    header=st.lists(st.sampled_from(["time_s", "force_N", "l_mtc_m", "sigma", "x", ""]), min_size=1, max_size=5),
    rows=st.lists(st.lists(_cells, min_size=0, max_size=6), max_size=8),
    raw=st.binary(max_size=64),
)
def test_fuzzed_csv_is_read_or_refused_by_name(tmp_path, header, rows, raw):
    """Whatever the bytes, read_recording returns a Recording or raises RecordingError."""
    path = tmp_path / "fuzz.csv"
    text = "\n".join(",".join(r) for r in [header, *rows])
    path.write_bytes(text.encode("utf-8", "surrogatepass") + raw)
    try:
        rec = read_recording(path)
    except RecordingError as exc:
        assert "fuzz.csv" in str(exc)
    else:
        assert np.all(np.isfinite(rec.t)) and np.all(np.diff(rec.t) > 0)


_json = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)
_meta_keys = st.sampled_from(["mode", "preset", "activation", "l_mtc", "l_mtc_rel", "mass", "family", "truth"])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doc=st.dictionaries(_meta_keys, _json, max_size=5), truth=st.dictionaries(
    st.sampled_from(["stimulation", "noise", "muscle", "artefacts", "clean_output", "other"]), _json, max_size=5))  # fmt: skip
def test_fuzzed_sidecars_are_read_or_refused_by_name(tmp_path, doc, truth):
    """A sidecar is read (a bad truth only warns) or refused with RecordingError naming it."""
    path = _copy_recording(tmp_path)
    path.with_suffix(".json").write_text(json.dumps({**doc, "truth": truth}))
    try:
        rec = read_recording(path)
    except RecordingError as exc:
        assert path.with_suffix(".json").name in str(exc)
    else:
        assert all(path.with_suffix(".json").name in w for w in rec.warnings)
        kept, again = checked_truth(rec.truth, "x", rec.t.size)
        assert kept == rec.truth and again == []  # what survives the check passes it


def test_json_integers_beyond_int64_and_double_are_judged_not_crashed_on():
    """JSON integers are unbounded (hypothesis found -2**63 - 1 crashing np.isfinite)."""
    kept, notes = checked_truth({"noise": {"force": -(2**63) - 1}}, "x.json", 3)
    assert "noise" not in kept and any("-9223372036854775809" in n for n in notes)
    kept, notes = checked_truth({"noise": {"force": 2**64}}, "x.json", 3)
    assert kept["noise"] == {"force": 2**64} and notes == []
    kept, notes = checked_truth({"noise": {"force": 10**400}}, "x.json", 3)
    assert "noise" not in kept and notes


# -- item 4: physical plausibility ----------------------------------------------------------------


def test_mtc_forces_flags_states_outside_the_valid_region():
    l_mtc = MUSCLE.l_mtc_ref
    f = mtc_forces(MUSCLE, [0.015, 0.07], l_mtc, 0.0, 0.5)  # the second: l_CE longer than the MTC
    assert f.valid.tolist() == [True, False] and f.n_invalid == 1
    assert "not shorter than l_MTC" in invalid_state_reason(MUSCLE, 0.07, l_mtc)
    # the strain bound: F_SEE = 2 ΔF_SEE,0 exactly there (Eq 7.6's linear part)
    l_see = MUSCLE.see.l_see0 * (1 + see_strain_limit(MUSCLE))
    at = mtc_forces(MUSCLE, 0.015, 0.015 + l_see * np.array([0.999, 1.001]), 0.0, 0.5)
    assert at.valid.tolist() == [True, False]
    np.testing.assert_allclose(at.F_SEE, 2 * MUSCLE.see.delta_f_see0, rtol=0.01)


def test_the_pole_of_rho_is_outside_the_valid_region():
    l_ce = MUSCLE.activation.l_rho * MUSCLE.ce.l_ce_opt * 1.01
    reason = invalid_state_reason(MUSCLE, l_ce, l_ce + MUSCLE.see.l_see0)
    assert reason is not None and "pole ℓ_ρ" in reason


def test_a_start_outside_the_valid_region_is_an_error_not_a_success(cli, tmp_path):
    with pytest.raises(ValueError, match="valid region: the SEE strain"):
        hillmj.simulate(MUSCLE, hillmj.Isometric(l_mtc_rel=5.0))
    code, cap = cli(["simulate", "--l-mtc-rel", "5", "--out", tmp_path / "o"])
    assert code == 2 and "SEE strain" in cap.err and not (tmp_path / "o").exists()
    assert hillmj.simulate(MUSCLE, hillmj.Isometric(l_mtc_rel=1.1)).status.value == "success"
    code, cap = cli(["simulate", "--engine", "mujoco", "--l-mtc-rel", "5", "--out", tmp_path / "m"])
    assert code == 2 and "muscle 'mtc' of this isometric protocol is outside" in cap.err, cap.err


@pytest.mark.parametrize("sigma0", [2.0, -0.1, float("nan")])
def test_sigma0_outside_its_range_is_an_error(sigma0):
    from hillmj.reconstruction.coarse import checked_sigma0

    with pytest.raises(ValueError, match="sigma0 = .* is invalid: expected a stimulation in \\[0, 1\\]"):
        checked_sigma0(np.full(5, sigma0))


def test_ocp_sigma0_and_rate_are_checked(cli, tmp_path):
    code, cap = cli(["ocp", "--synthetic", "--sigma0", "2", "--out", tmp_path / "a"])
    assert code == 2 and "sigma0 = 2.0 is invalid" in cap.err
    code, cap = cli(["ocp", "--synthetic", "--rate-hz", "0", "--out", tmp_path / "b"])
    assert code == 2 and "sample_rate = 0.0 is invalid: expected a value > 0" in cap.err
    assert "Warning" not in cap.err and "nan" not in cap.err.lower()


# -- item 5: statuses beside numbers; policies that know their environment ------------------------


def _result(method, j, status, message=""):
    t = np.linspace(0.0, 1.0, 5)
    return SimpleNamespace(method=method, t=t, output=np.zeros(5), sigma=np.zeros(5), sigma_rmse=0.1, wall_time_s=1.0,
                           objective=SimpleNamespace(total=j), status=status, message=message)  # fmt: skip


def test_table_7_1_excludes_failed_solves_from_its_sums(tmp_path, monkeypatch):
    from hillmj.io import OutputDir
    from hillmj.reconstruction import report

    monkeypatch.setattr(
        report, "plot_reconstruction_grid", lambda *a, **k: __import__("matplotlib.figure").figure.Figure()
    )
    results = {0.85: [_result("ocp", 0.04, "converged"), _result("direct", 0.05, "converged")],
               0.88: [_result("ocp", 0.03, "converged"),
                      _result("direct", 11.386, "failed", "IPOPT: Infeasible_Problem_Detected")]}  # fmt: skip
    study = SimpleNamespace(muscle=MUSCLE, alpha=0.1, lengths=(0.85, 0.88), results=results, recordings={},
                            truth={0.85: SimpleNamespace(total=0.01), 0.88: SimpleNamespace(total=0.02)},
                            with_direct=True)  # fmt: skip
    with OutputDir(tmp_path / "t") as out:
        report.write_table_7_1(out, study)
    md = (tmp_path / "t" / "table_7_1.md").read_text()
    total = next(line for line in md.splitlines() if line.startswith("| Σ"))
    assert "| 0.04 |" in total and "| 0.05 |" in total and "11.4" not in total  # only 0.85 is summed
    assert "over the 1 of 2 lengths" in md and "0.88 (direct: failed, IPOPT: Infeasible_Problem_Detected)" in md
    assert "| converged |" in md and "| failed |" in md
    header, first, second = (line.split(",") for line in (tmp_path / "t" / "table_7_1.csv").read_text().splitlines())
    col = dict(zip(header, zip(first, second)))
    assert col["status_direct"] == ("converged", "failed") and col["in_sums"] == ("1", "0")


def test_unknown_bundled_policy_lists_the_valid_names(cli, tmp_path):
    pytest.importorskip("stable_baselines3")
    code, cap = cli(["rl", "evaluate", "--policy", "bundled:foo", "--out", tmp_path / "e"])
    assert code == 2 and "no bundled policy 'foo': expected one of" in cap.err and "ppo_isometric" in cap.err


def test_evaluation_uses_the_policys_training_environment(cli, tmp_path):
    pytest.importorskip("stable_baselines3")
    from hillmj.rl import bundled_policy, policy_environment

    env_id, kwargs = policy_environment(bundled_policy("ppo_isometric"))
    assert env_id == "HillIsometric-v0" and kwargs["activation"] == "model5b"
    assert kwargs["protocol_options"] == {"l_mtc_rel_range": [0.85, 1.1]}
    code, cap = cli(["rl", "evaluate", "--policy", "bundled:ppo_isometric", "--episodes", "2", "--out", tmp_path / "e"])
    assert code == 0, cap.err
    ev = json.loads((tmp_path / "e" / "evaluation.json").read_text())
    assert ev["env_kwargs"]["activation"] == "model5b"
    # the first two held-out episodes of the shipped evaluation (hillmj/data/policies/ppo_isometric.json)
    shipped = json.loads(_policy_record("ppo_isometric"))["episodes"][:2]
    rows = (tmp_path / "e" / "evaluation.csv").read_text().splitlines()[1:]
    np.testing.assert_allclose([float(r.split(",")[1]) for r in rows], [e["output_rmse"] for e in shipped], rtol=1e-6)


def _policy_record(name: str) -> str:
    from importlib import resources

    return (resources.files("hillmj") / "data" / "policies" / f"{name}.json").read_text(encoding="utf-8")


# -- item 6: progress on a terminal, silence in pipes -------------------------------------------


class _Terminal(__import__("io").StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bars_draw_on_a_terminal_only():
    import io

    from hillmj.progress import progress_bar

    for file, enabled, drawn in ((_Terminal(), True, True), (io.StringIO(), True, False), (_Terminal(), False, False)):
        with progress_bar(total=3, enabled=enabled, file=file, desc="work") as bar:
            bar.update(3)
        assert ("work" in file.getvalue()) is drawn


def test_reconstruct_reports_progress_per_method(cli, tmp_path, monkeypatch):
    """The bar of `hillmj reconstruct` advances per method and names recording and method."""
    import hillmj.cli.reconstruct_cmd as cmd

    seen = []

    class Bar:
        n = 0

        def __init__(self, **kw):
            seen.append(("total", kw["total"]))

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def set_description(self, text):
            seen.append(text)

        def refresh(self):
            seen.append(("n", self.n))

        def write(self, text):
            pass

    monkeypatch.setattr(cmd, "progress_bar", lambda **kw: Bar(**kw))
    code, cap = cli(["reconstruct", _bundled("iso_clean_1.00"), "--method", "ocp,asm", "--out", tmp_path / "o"])
    assert code == 0, cap.err
    # the default α = auto searches α with the adjoint method first
    assert seen[:4] == [("total", 2), "iso_clean_1.00: α search", "iso_clean_1.00: ocp", "iso_clean_1.00: asm"]
    assert seen[-1] == ("n", 2)


def test_table_7_1_run_advances_its_bar_per_length_and_keeps_the_result_lines(cli, tmp_path, monkeypatch):
    import hillmj.cli.ocp_cmd as cmd
    from hillmj.protocols import ISOMETRIC_LENGTHS

    def fake_lengths(muscle, *, progress, **kwargs):
        for rel in ISOMETRIC_LENGTHS:
            progress(f"{rel:g} l_ref: ocp J = 1")
        return "study"

    monkeypatch.setattr(cmd, "thesis_lengths", fake_lengths)
    monkeypatch.setattr(cmd, "write_table_7_1", lambda out, study: [])
    code, cap = cli(["ocp", "--synthetic", "--thesis-lengths", "--out", tmp_path / "t"])
    assert code == 0, cap.err
    assert [line for line in cap.out.splitlines() if "l_ref: ocp J" in line] == [
        f"{rel:g} l_ref: ocp J = 1" for rel in ISOMETRIC_LENGTHS
    ]
