"""``--params FILE``: one muscle's parameters on every command that takes a muscle."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import pytest

from hillmj import load_muscle
from hillmj.cli import build_parser, main
from hillmj.cli.common import muscle_from_args
from hillmj.presets import apply_parameters, parameter_values
from hillmj.recordings import bundled_recordings, read_recording

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _muscle(argv, recording=None):
    return muscle_from_args(build_parser().parse_args(argv), recording)


def test_estimate_fit_writes_a_file_that_reads_back_in_a_fresh_process(tmp_path):
    rec = bundled_recordings("clean")[0]
    out = tmp_path / "fit"
    argv = ["estimate", "fit", "--recording", str(rec), "--fit", "m,q0", "--stimulation", "truth",
            "--activation", "model5b", "--set", "m=18", "--max-nfev", "4", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads((out / "params.json").read_text())
    assert doc["preset"] == "piglet_soleus" and doc["activation"] == "model5b" and doc["m"] != 18.0
    # the fitted muscle as the fit saw it, rebuilt here from the values the file holds
    fitted = apply_parameters(load_muscle("piglet_soleus", "model5b"), {"m": doc["m"], "q0": doc["q0"]})
    code = (
        "from hillmj.cli import build_parser; from hillmj.cli.common import muscle_from_args; "
        f"print(repr(muscle_from_args(build_parser().parse_args(['simulate', '--params', {str(out / 'params.json')!r}, "
        "'--out', 'unused']))))"
    )
    env = {**os.environ, "PYTHONPATH": ROOT}
    again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert again.stdout.strip() == repr(fitted)  # every field, floats to the last bit


def test_json_and_csv_give_the_same_muscle_and_set_wins(tmp_path):
    values = {"f_max": 41.5, "l_see0": 0.0432, "tau": 0.03, "beta": 0.6, "l_mtc_ref": 0.062}
    js = tmp_path / "study.json"
    js.write_text(json.dumps({"activation": "ch7_zajac", **values}))
    csv = tmp_path / "study.csv"
    csv.write_text("name,value,unit\nactivation,ch7_zajac,-\n" + "".join(f"{k},{v!r},x\n" for k, v in values.items()))
    a = _muscle(["simulate", "--params", str(js), "--out", "x"])
    b = _muscle(["simulate", "--params", str(csv), "--out", "x"])
    assert a == b
    assert a.activation_kind == "zajac" and a.activation.tau == 0.03 and a.ce.f_max == 41.5 and a.l_mtc_ref == 0.062
    c = _muscle(["simulate", "--params", str(js), "--set", "f_max=50", "--out", "x"])
    assert c.ce.f_max == 50.0 and c.see.l_see0 == 0.0432  # --set over the file, the rest from the file


def test_pennation_is_folded_as_convert_folds_it(tmp_path):
    p = tmp_path / "osim.json"
    p.write_text(json.dumps({"max_isometric_force": 40.0, "optimal_fiber_length": 0.02, "pennation": 0.3}))
    m = _muscle(["simulate", "--params", str(p), "--out", "x"])
    assert m.ce.f_max == pytest.approx(40.0 * math.cos(0.3), rel=1e-15)
    assert m.ce.l_ce_opt == pytest.approx(0.02 * math.cos(0.3), rel=1e-15)


def test_file_choice_wins_over_the_sidecar_and_the_command_line_over_the_file(tmp_path):
    rec = read_recording(bundled_recordings("artefact")[0])  # its sidecar names an activation
    p = tmp_path / "p.json"
    p.write_text(json.dumps({"activation": "model4", "q0": 0.02}))
    m = _muscle(["ocp", "--params", str(p), "--out", "x"], rec)
    assert m.variant == "model4" and m.activation.q0 == 0.02
    m = _muscle(["ocp", "--params", str(p), "--activation", "start", "--out", "x"], rec)
    assert m.variant == "start" and m.activation.q0 == 0.02


@pytest.mark.parametrize(
    "content,suffix,match",
    [
        (
            {"f_max": 30.0, "tua": 0.02},
            ".json",
            "unknown parameter 'tua' for a muscle with hatze activation; expected one of l_see0",
        ),
        ({"f_max": "strong"}, ".json", "f_max = 'strong' is invalid: expected a finite number"),
        ({"f_max": True}, ".json", "f_max = True is invalid: expected a finite number"),
        ({"l_see0": -0.01}, ".json", "l_see0"),
        ({"pennation": 2.0}, ".json", "pennation 2.0 rad is invalid"),
        ("name,val\nf_max,30\n", ".csv", "expected a CSV with the columns name,value"),
        ("actuator,parameter,value\nm1,f_max,30\n", ".csv", "a per-actuator table"),
    ],
)
def test_bad_parameter_file_is_one_line_naming_it(tmp_path, capsys, content, suffix, match):
    p = tmp_path / f"bad{suffix}"
    p.write_text(json.dumps(content) if isinstance(content, dict) else content)
    assert main(["simulate", "--params", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert match in err and str(p) in err and err.count("\n") == 1
    assert not (tmp_path / "o" / "simulation.csv").exists()


def test_every_command_with_a_muscle_reads_the_file(tmp_path, capsys):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps({"nonsense": 1.0}))
    rec = str(bundled_recordings("clean")[0])
    for argv in (
        ["simulate"],
        ["stability"],
        ["sensitivity", "local"],
        ["estimate", "switching", "--recording", rec],
        ["ocp", rec],
        ["asm", rec],
        ["reconstruct", rec, "--method", "ocp"],
    ):
        assert main(argv + ["--params", str(p), "--out", str(tmp_path / argv[0])]) == 2, argv
        assert "unknown parameter 'nonsense'" in capsys.readouterr().err, argv


def test_stability_applies_activation_values_to_their_kind(tmp_path):
    from hillmj.cli import stability_cmd

    p = tmp_path / "p.json"
    p.write_text(json.dumps({"f_max": 33.0, "tau": 0.03, "m": 12.0, "q0": 0.01}))
    args = build_parser().parse_args(["stability", "--params", str(p), "--out", "x"])
    captured = {}
    original = stability_cmd.write_stability
    stability_cmd.write_stability = lambda out, hatze, zajac, setup: captured.update(hatze=hatze, zajac=zajac)
    try:
        stability_cmd._run(args, type("Out", (), {"check": lambda self, names: None, "root": tmp_path})())
    finally:
        stability_cmd.write_stability = original
    h, z = captured["hatze"], captured["zajac"]
    assert h.ce.f_max == z.ce.f_max == 33.0 and h.l_mtc_ref == z.l_mtc_ref == 0.06155
    assert h.activation.m == 12.0 and z.activation.tau == 0.03 and h.activation.q0 == z.activation.q0 == 0.01


def test_parameter_values_round_trip_every_preset_and_variant():
    from hillmj.presets import list_presets, load_muscle, split_parameters

    for preset, variants in list_presets().items():
        for variant in variants:
            m = load_muscle(preset, variant)
            base, numbers = split_parameters(json.loads(json.dumps(parameter_values(m))), "file")
            again = apply_parameters(load_muscle(base["preset"], base["activation"], hatze_form=base.get("hatze_form")),
                                     numbers)  # fmt: skip
            assert again == m, (preset, variant)


def test_mass_is_one_spelling_and_the_old_one_still_parses():
    parser = build_parser()
    assert parser.parse_args(["reconstruct", "r.csv", "--mass", "0.2", "--out", "o"]).mass == 0.2
    assert parser.parse_args(["asm", "r.csv", "--mass-kg", "0.3", "--out", "o"]).mass == 0.3
    assert parser.parse_args(["simulate", "--mass", "0.4", "--out", "o"]).mass == 0.4
