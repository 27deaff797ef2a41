"""``hillmj sensitivity`` and ``hillmj estimate``: outputs, refusal to overwrite, one-line errors."""

import numpy as np
import pytest

from hillmj.cli import main
from hillmj.io import read_csv_columns


def test_help_lists_the_new_subcommands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "sensitivity" in out and "estimate" in out


def test_local_writes_and_refuses_overwrite(tmp_path, capsys):
    out = tmp_path / "local"
    argv = ["sensitivity", "local", "--mode", "isometric", "--l-mtc-rel", "0.94", "--names", "Hatze,l_see0",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    cols = read_csv_columns(out / "local_sensitivity.csv")
    assert {"time_s", "F_MTC", "S_norm_m", "S_norm_l_see0"} <= set(cols)
    linf = read_csv_columns(out / "local_linf.csv")
    assert linf["linf"].max() == pytest.approx(15.70, rel=0.01)  # l_SEE0 at 0.94 (Table 5.2 cell)
    assert (out / "local_sensitivity.png").stat().st_size > 10_000
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "already contains" in err and err.count("\n") == 1
    assert main(argv + ["--force"]) == 0


def test_tables_write_the_thesis_comparison(tmp_path):
    out = tmp_path / "tables"
    assert main(["sensitivity", "tables", "--modes", "isometric", "--out", str(out)]) == 0
    comp = read_csv_columns(out / "table_5_2_vs_thesis.csv")
    region = comp["acceptance_region"] == 1
    assert region.sum() == 118 and comp["within_10pct"][region].sum() == 91
    text = (out / "tables.md").read_text()
    assert "Table 5.2" in text and "Table 5.6" in text
    assert (out / "heatmap.png").exists() and (out / "table_5_6.csv").exists()


@pytest.mark.parametrize(
    "argv,match",
    [
        (["sensitivity", "local", "--names", "bogus"], "unknown parameter name 'bogus'"),
        (["sensitivity", "local", "--names", " , "], "empty parameter subset"),
        (["sensitivity", "local", "--params", "Hatze,l_see0"], "use --names Hatze,l_see0"),
        (["estimate", "fit", "--params", "a_rel0,b_rel0"], "use --fit a_rel0,b_rel0"),
        (["sensitivity", "tables", "--modes", "sideways"], "--modes 'sideways' is invalid"),
        (["estimate", "fit"], "no recordings given"),
        (["estimate", "switching", "--recording", "missing.csv"], "missing.csv"),
    ],
)
def test_bad_input_is_one_line(tmp_path, capsys, argv, match):
    assert main(argv + ["--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1


def test_twin_then_fit_its_recordings(tmp_path, capsys):
    out = tmp_path / "twin"
    assert main(["estimate", "twin", "--quick", "--out", str(out)]) == 0
    table = read_csv_columns(out / "table_4_1.csv")
    assert table["model5b"][-1] < table["model3"][-1] / 10
    rec = out / "recordings" / "recording_1.00.csv"
    assert (out / "recordings" / "recording_1.00.json").exists()  # the project's sidecar format
    fit_out = tmp_path / "fit"
    argv = ["estimate", "fit", "--recording", str(rec), "--fit", "m", "--stimulation", "truth",
            "--activation", "model5b", "--set", "m=18", "--out", str(fit_out)]  # fmt: skip
    assert main(argv) == 0
    fit = read_csv_columns(fit_out / "fit_parameters.csv")
    assert fit["estimate"][0] == pytest.approx(22.54, rel=0.01)
    # a bound that excludes the start value, and a recording with too few samples
    capsys.readouterr()
    assert main(argv[:-2] + ["--bound", "m=19:30", "--out", str(tmp_path / "f2")]) == 2
    assert "exclude its start value 18.0" in capsys.readouterr().err
    short = tmp_path / "short.csv"
    short.write_text("time_s,force_N\n" + "\n".join(f"{0.005 * k},{k}" for k in range(5)) + "\n")
    assert main(["estimate", "fit", "--recording", f"{short}@1.0", "--out", str(tmp_path / "f3")]) == 2
    assert "too few" in capsys.readouterr().err


def test_global_activation_sweep(tmp_path):
    out = tmp_path / "global"
    assert main(["sensitivity", "global", "--model", "zajac", "--n", "512", "--workers", "1", "--out", str(out)]) == 0
    cols = read_csv_columns(out / "vbs_tsi.csv")
    assert cols["VBS_q_init"][0] == pytest.approx(1.0, abs=0.05)
    assert np.all(np.isfinite(cols["TSI_sigma"][1:]))


@pytest.mark.slow
def test_portraits_activation_and_design(tmp_path):
    assert main(["sensitivity", "portraits", "--out", str(tmp_path / "p")]) == 0
    t51 = read_csv_columns(tmp_path / "p" / "table_5_1.csv")
    assert t51["linf_N"][0] == pytest.approx(2.05, abs=0.02)  # MODEL.md §4L: 2.05 N over the isometric runs
    assert main(["sensitivity", "activation", "--out", str(tmp_path / "a")]) == 0
    assert (tmp_path / "a" / "fig3_3_hatze.png").exists()
    assert main(["estimate", "design", "--quick", "--workers", "1", "--out", str(tmp_path / "d")]) == 0
    assert "discrete norm" in (tmp_path / "d" / "se_design.md").read_text()
