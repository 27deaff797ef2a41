"""``hillmj ocp`` and ``hillmj asm``: outputs, refusal to overwrite, one-line named errors."""

import json

import numpy as np
import pytest

import hillmj
from hillmj.io import read_csv_columns, write_csv
from hillmj.recordings import recording_columns
from hillmj.targets import synthesize


@pytest.fixture()
def recording_csv(tmp_path):
    m = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    rec = synthesize(m, hillmj.Isometric(l_mtc_rel=1.0), 4, force_noise=0.05)
    path = tmp_path / "rec.csv"
    write_csv(path, recording_columns(rec))
    return path


def test_ocp_reads_a_recording_and_writes_results(tmp_path, cli, recording_csv):
    out = tmp_path / "ocp"
    code, cap = cli(["ocp", str(recording_csv), "--activation", "zajac", "--l-mtc-rel", "1", "--out", str(out)])
    assert code == 0, cap.err
    cols = read_csv_columns(out / "ocp.csv")
    assert list(cols) == ["time_s", "sigma", "force_N", "force_N_recorded", "sigma_lo", "sigma_hi", "sigma_identified"]
    assert np.all((cols["sigma"] >= 0) & (cols["sigma"] <= 1))
    assert np.all(cols["sigma_lo"] <= cols["sigma_hi"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["methods"]["ocp"]["band"]["level"] == 0.9
    assert summary["methods"]["ocp"]["status"] == "converged"
    assert summary["methods"]["ocp"]["sigma_rmse"] < 0.1  # the CSV's sigma column is the truth
    assert summary["logs"]["ocp"][0]["iteration"] == 0
    assert (out / "reconstruction.png").stat().st_size > 20_000
    assert "| ocp |" in (out / "report.md").read_text()
    before = (out / "ocp.csv").read_bytes()
    code, cap = cli(["ocp", str(recording_csv), "--activation", "zajac", "--l-mtc-rel", "1", "--out", str(out)])
    assert code == 2 and "already contains" in cap.err and cap.err.count("\n") == 1
    assert (out / "ocp.csv").read_bytes() == before


def test_asm_synthetic_concentric_and_linear_example(tmp_path, cli):
    out = tmp_path / "asm"
    code, cap = cli(["asm", "--synthetic", "--mode", "concentric", "--out", str(out)])
    assert code == 0, cap.err
    cols = read_csv_columns(out / "asm.csv")
    assert "l_mtc_m" in cols and cols["time_s"][-1] == pytest.approx(0.5)
    lin = tmp_path / "lin"
    code, cap = cli(["asm", "--linear-example", "--seeds", "3", "--out", str(lin)])
    assert code == 0 and "| 10 | 3 |" in (lin / "linear_system.md").read_text()


def test_asm_coarse_model_stops_on_the_fine_misfit_by_default(tmp_path, cli):
    out = tmp_path / "m"
    code, cap = cli(["asm", "--synthetic", "--coarse", "model", "--out", str(out)])
    assert code == 0, cap.err
    asm = json.loads((out / "summary.json").read_text())["methods"]["asm"]
    assert asm["status"] == "converged" and asm["iterations"] <= 3
    assert asm["output_rmse"] <= 1.55 * asm["noise_std_estimate"] and "‖F(x_k) - y‖" in asm["message"]


def test_ocp_examples_writes_the_chapter_6_and_8_tables(tmp_path, cli):
    out = tmp_path / "ex"
    code, cap = cli(["ocp", "--examples", "--out", str(out)])
    assert code == 0, cap.err
    text = (out / "examples.md").read_text()
    assert "0.112291" in text and "0.0663856" in text and "0.159872" in text  # MODEL.md §4M
    assert "| 0.1 | 0.0663856 |" in text and "| 16.6 | 20.4 |" in text and "20.4 and 4.4 are not" in text
    assert {"example_6_2_2.png", "example_6_2_3.png", "dengue.png"} <= {p.name for p in out.iterdir()}


def _bad_csv(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize(
    "content, match",
    [
        ("time_s,force_N\n0,1\n0.002,1\n0.001,1\n", "strictly increasing"),
        ("time_s,force_N\n0,1\n0.002,abc\n0.004,1\n", "'abc' is not a number"),
        ("time_s,force_N\n0,1\n0.002\n0.004,1\n", "line 3 has 1 fields"),
        ("t,force_N\n0,1\n0.002,1\n0.004,1\n", "missing column time_s"),
        ("time_s,sigma\n0,1\n0.002,1\n0.004,1\n", "needs a force_N or an l_mtc_m column"),
        ("time_s,force_N\n0,1\n0.002,nan\n0.004,1\n", "NaN or infinite value"),
        ("time_s,force_N\n0,1\n0.03,1\n0.06,1\n", "sampling too coarse"),
    ],
)
def test_bad_recordings_exit_2_with_one_line(tmp_path, cli, content, match):
    path = _bad_csv(tmp_path, "bad.csv", content)
    code, cap = cli(["ocp", path, "--out", str(tmp_path / "o")])
    assert code == 2
    assert match in cap.err and cap.err.strip().count("\n") == 0
    assert not (tmp_path / "o" / "ocp.csv").exists()


@pytest.mark.parametrize(
    "argv, match",
    [
        (["ocp", "--synthetic", "--alpha", "0"], "alpha = 0.0 is invalid"),
        (["ocp"], "give either a RECORDING.csv or --synthetic"),
        (["ocp", "missing.csv"], "does not exist"),
        (
            ["ocp", "--synthetic", "--mode", "concentric", "--direct"],
            "force recordings (isometric or along a prescribed length) only",
        ),
    ],
)
def test_bad_options_exit_2_with_one_line(tmp_path, cli, argv, match):
    code, cap = cli(argv + ["--out", str(tmp_path / "o")])
    assert code == 2
    assert match in cap.err and cap.err.strip().count("\n") == 0


def test_short_recording_is_a_named_error(tmp_path, cli, recording_csv):
    cols = read_csv_columns(recording_csv)
    short = tmp_path / "short.csv"
    write_csv(short, {k: v[:100] for k, v in cols.items()})
    code, cap = cli(["ocp", str(short), "--l-mtc-rel", "1", "--out", str(tmp_path / "o")])
    assert code == 2 and "settling time" in cap.err


def test_out_of_reach_target_is_a_warning_not_a_failure(tmp_path, cli, recording_csv):
    cols = read_csv_columns(recording_csv)
    cols["force_N"] = cols["force_N"] + 20.0 * ((cols["time_s"] > 0.5) & (cols["time_s"] < 1.0))
    path = tmp_path / "big.csv"
    write_csv(path, cols)
    code, cap = cli(["ocp", str(path), "--activation", "zajac", "--l-mtc-rel", "1", "--out", str(tmp_path / "o")])
    assert code == 0
    assert "warning:" in cap.err and "achievable band" in cap.err


def test_ocp_through_the_rig_from_the_command_line(tmp_path, cli):
    out = tmp_path / "rig"
    argv = ["ocp", "--synthetic", "--activation", "ch7_zajac", "--engine", "mujoco", "--through-rig",
            "--timestep", "5e-4", "--out", str(out)]  # fmt: skip
    code, cap = cli(argv)
    assert code == 0, cap.err
    s = json.loads((out / "summary.json").read_text())["methods"]["ocp"]
    assert s["engine"] == "mujoco" and s["status"] == "converged"
    # the reference-model optimum of the same twin experiment (test_control_mujoco: J 0.05162 at 0.1 ms)
    assert s["objective"]["total"] == pytest.approx(0.05162, rel=2e-3)
    code, cap = cli(["ocp", "--synthetic", "--through-rig", "--out", str(tmp_path / "x")])
    assert code == 2 and "--through-rig needs --engine mujoco" in cap.err
    code, cap = cli(["ocp", "--synthetic", "--timestep", "1e-3", "--out", str(tmp_path / "y")])
    assert code == 2 and "--timestep needs --engine mujoco" in cap.err


def test_number_or_keyword_options_name_the_bad_value(cli):
    from hillmj.cli.common import number_or

    parse = number_or("auto")
    assert parse("auto") == "auto" and parse("0.25") == 0.25
    code, cap = cli(["reconstruct", "rec.csv", "--alpha", "abc", "--out", "o"])
    assert code == 2 and "'abc' is not a number or 'auto'" in cap.err
    code, cap = cli(["ocp", "--examples", "--sigma0", "half", "--out", "o"])
    assert code == 2 and "'half' is not a number or 'coarse'" in cap.err


def test_reconstruct_a_100_hz_recording_with_a_given_noise_level(tmp_path, cli):
    # a 100 Hz recording with --noise-sd: the report and
    # summary.json say which noise level was used and where from, and the CSV is at the samples
    from hillmj.io import OutputDir
    from hillmj.recordings import write_recording
    from hillmj.stimulation import Stimulation

    muscle = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    proto = hillmj.Isometric(l_mtc_rel=1.0, stimulation=Stimulation.pulse(0.1, 1.1, 1.0), t_span=(0.0, 1.6))
    rec = synthesize(muscle, proto, 7, sample_rate=100.0, force_noise=0.09, noise_correlation_s=0.02)
    with OutputDir(tmp_path / "lab") as out:
        csv, _ = write_recording(out, "iso_100hz", rec)
    code, cap = cli(["reconstruct", csv, "--method", "ocp", "--alpha", "0.1", "--noise-sd", "0.09",
                     "--out", tmp_path / "res", "--no-progress"])  # fmt: skip
    assert code == 0, cap.err
    s = json.loads((tmp_path / "res" / "summary.json").read_text())["recordings"]["iso_100hz"]["methods"]["ocp"]
    assert s["noise_std_estimate"] == 0.09 and s["noise_std_source"] == "option"
    assert "given by --noise-sd" in s["noise_std_detail"] and s["internal_grid_nodes"] == 801
    assert s["noise_lag1"] > 0.4 and s["noise_long_run_sd"] > 0.15  # the estimated colour is kept
    assert s["band"]["truth_coverage"] > 0.85 and not s["residuals"]["structured"]
    assert s["sigma_rmse"] < 0.1 and s["status"] == "converged"
    report = (tmp_path / "res" / "report.md").read_text()
    assert "## Noise level" in report and "| iso_100hz | 0.09 N | option |" in report
    assert "*converged*: the method's stopping test was met" in report
    cols = read_csv_columns(tmp_path / "res" / "ocp.csv")
    assert cols["time_s"].shape == (161,)
    code, cap = cli(["reconstruct", csv, "--method", "ocp", "--noise-sd", "-1", "--out", tmp_path / "bad"])
    assert code == 2 and "--noise-sd -1.0 is invalid: expected the recording's noise SD > 0" in cap.err


def test_ocp_replays_a_100_hz_recording_on_the_mujoco_rig(tmp_path, cli):
    # the rig as engine runs on the grid the method optimises on, not on the 100 Hz samples
    pytest.importorskip("mujoco")
    from hillmj.io import OutputDir
    from hillmj.recordings import write_recording

    muscle = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    rec = synthesize(muscle, hillmj.Isometric(l_mtc_rel=1.0, t_span=(0.0, 0.6)), 0, sample_rate=100.0)
    with OutputDir(tmp_path / "lab") as out:
        csv, _ = write_recording(out, "iso_100hz", rec)
    code, cap = cli(["ocp", csv, "--engine", "mujoco", "--out", tmp_path / "o"])
    assert code == 0, cap.err
    r = json.loads((tmp_path / "o" / "summary.json").read_text())["methods"]["ocp"]
    assert r["engine"] == "mujoco" and r["status"] == "converged" and r["internal_grid_nodes"] == 301
    assert r["output_rmse"] < 2 * rec.truth["noise"]["force_N_sd"]  # fitted to the noise, on the rig
    assert read_csv_columns(tmp_path / "o" / "ocp.csv")["time_s"].shape == (61,)
