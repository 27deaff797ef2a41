"""The command line: outputs, refusal to overwrite, one-line errors with exit code 2, Ctrl-C, one
run per output directory."""

import json
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from hillmj.cli import main
from hillmj.io import read_csv_columns
from hillmj.recordings import bundled_recordings


def test_help_lists_subcommands(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "simulate" in out and "stability" in out


def test_simulate_writes_csv_json_png_and_refuses_overwrite(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--mode", "isotonic", "--load", "8", "--out", str(out)]) == 0
    cols = read_csv_columns(out / "simulation.csv")
    assert {"time_s", "force_N", "l_mtc_m", "sigma", "q"} <= set(cols)
    iso = cols["phase"] == 2
    np.testing.assert_allclose(cols["force_N"][iso], 8.0, atol=1e-6)
    assert (out / "simulation.png").stat().st_size > 10_000
    before = (out / "simulation.csv").read_bytes()
    capsys.readouterr()
    assert main(["simulate", "--mode", "isometric", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "already contains" in err and "--force" in err and err.count("\n") == 1
    assert (out / "simulation.csv").read_bytes() == before  # untouched
    assert main(["simulate", "--mode", "isometric", "--out", str(out), "--force"]) == 0
    assert (out / "simulation.csv").read_bytes() != before


@pytest.mark.parametrize(
    "argv,match",
    [
        (["simulate", "--preset", "frog", "--out", "x"], None),  # argparse choices: exit 2
        (["simulate", "--activation", "model9", "--out", "{tmp}"], "unknown activation 'model9'"),
        (["simulate", "--set", "f_max=-1", "--out", "{tmp}"], "ContractileElement.f_max = -1.0"),
        (["simulate", "--set", "f_max", "--out", "{tmp}"], "expected NAME=VALUE"),
        (
            ["simulate", "--mode", "concentric", "--l-mtc-rel", "1.0", "--mass", "0.05", "--out", "{tmp}"],
            "exceeds its weight",
        ),
        (["simulate", "--sigma", "1.5", "--out", "{tmp}"], "stimulation value 1.5"),
        (["simulate", "--l-mtc-rel", "0.6", "--out", "{tmp}"], "no equilibrium"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, match):
    argv = [a.replace("{tmp}", str(tmp_path / "o")) for a in argv]
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    if match:
        assert match in err and err.strip().count("\n") == 0
        assert not (tmp_path / "o" / "simulation.csv").exists()


def test_stability_writes_figures_and_tables(tmp_path):
    out = tmp_path / "st"
    assert main(["stability", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {
        "fig2_1_zajac_slope_field.png",
        "fig2_8_equilibrium_map.png",
        "equilibrium_map.csv",
        "stability.md",
    } <= names
    text = (out / "stability.md").read_text()
    assert "0.560000" in text and "0.422209" in text
    cols = read_csv_columns(out / "coupled_stability.csv")
    assert np.all(cols["stable"] == 1)


def _fig_2_8_row(text: str, model: str, rel: str) -> list[str]:
    block = text.split(f"**{model}**", 1)[1]
    row = next(line for line in block.splitlines() if line.startswith(f"| {rel} |"))
    return [c.strip() for c in row.strip("|").split("|")][1:]


def test_stability_setups_say_which_ran_and_ch2_gives_the_thesis_equilibria(tmp_path, capsys):
    """MODEL.md §4G: at 0.9 l_ref the thesis has l_CE* = 0.95 (σ 0) and 0.67 (σ 1) l_CE,opt; the
    reference set gives 0.646 / 0.426, l_SEE,0 = 0.040 m gives 0.947 / 0.675 (Hatze)."""
    for setup, sigma0, sigma1 in (("reference", "0.646", "0.426"), ("ch2", "0.947", "0.675")):
        out = tmp_path / setup
        assert main(["stability", "--setup", setup, "--out", str(out)]) == 0
        assert f"set-up: {setup} (" in capsys.readouterr().out
        text = (out / "stability.md").read_text()
        assert f"Set-up: {setup} (" in text
        names = [n for n in text.split("\n") if n.startswith("**")]
        row = _fig_2_8_row(text, names[0].strip("*"), "0.9")
        assert (row[0], row[-1]) == (sigma0, sigma1), (setup, row)
    assert main(["stability", "--setup", "ch2", "--l-see0", "0.04", "--out", str(tmp_path / "x")]) == 2


def test_module_entry_point_runs():
    res = subprocess.run([sys.executable, "-m", "hillmj", "--version"], capture_output=True, text=True, check=False)
    assert res.returncode == 0 and "hillmj" in res.stdout


def test_outputs_get_umask_permissions(tmp_path):
    import os

    from hillmj.io import OutputDir

    old = os.umask(0o022)
    try:
        p = OutputDir(tmp_path).write_text("a.txt", "x")
    finally:
        os.umask(old)
    assert (p.stat().st_mode & 0o777) == 0o644


def test_a_failing_simulation_is_one_line_and_exit_2(tmp_path, cli):
    code, cap = cli(["simulate", "--l-mtc", "1.0", "--out", tmp_path / "o"])  # a 1 m MTC: a tendon at 1600 % strain
    assert code == 2 and "valid region: the SEE strain" in cap.err and cap.err.strip().count("\n") == 0
    assert "Traceback" not in cap.err and not (tmp_path / "o" / "simulation.csv").exists()


def test_internal_errors_interrupts_and_debug(tmp_path, cli, monkeypatch):
    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    import hillmj.cli as cli_pkg

    argv = ["simulate", "--out", tmp_path / "o"]
    parser_func = cli_pkg.build_parser
    monkeypatch.setattr(cli_pkg, "build_parser", lambda: _with_func(parser_func(), "simulate", broken))
    code, cap = cli(argv)
    assert code == 1 and cap.err.strip().count("\n") == 0
    assert "internal error: ZeroDivisionError: a bug (please report it; hillmj --debug shows the traceback)" in cap.err
    with pytest.raises(ZeroDivisionError):
        cli(["--debug", *argv])
    monkeypatch.setattr(cli_pkg, "build_parser", lambda: _with_func(parser_func(), "simulate", interrupted))
    code, cap = cli(argv)
    assert code == 130 and cap.err.strip() == "hillmj simulate: interrupted"


def test_an_error_raised_while_ctrl_c_unwinds_is_the_interruption(tmp_path, cli, monkeypatch):
    """What ``hillmj rl train --vec-env subproc`` met: the Ctrl-C also ends the worker processes, and
    a clean-up on the KeyboardInterrupt's way out reads their closed pipe."""

    def workers_gone(*args, **kwargs):
        try:
            raise KeyboardInterrupt
        finally:
            raise ConnectionResetError(104, "Connection reset by peer")

    def plain_failure(*args, **kwargs):
        try:
            raise ValueError("a value")
        finally:
            raise ConnectionResetError(104, "Connection reset by peer")

    import hillmj.cli as cli_pkg

    parser_func = cli_pkg.build_parser
    monkeypatch.setattr(cli_pkg, "build_parser", lambda: _with_func(parser_func(), "simulate", workers_gone))
    code, cap = cli(["simulate", "--out", tmp_path / "o"])
    assert code == 130 and cap.err.strip() == "hillmj simulate: interrupted"
    monkeypatch.setattr(cli_pkg, "build_parser", lambda: _with_func(parser_func(), "simulate", plain_failure))
    code, cap = cli(["simulate", "--out", tmp_path / "o"])
    assert code == 2 and cap.err.strip() == "hillmj simulate: error: [Errno 104] Connection reset by peer"


def test_ctrl_c_while_the_commands_load_is_one_line(cli, monkeypatch):
    """Importing the subcommands takes a second or more of each start: Ctrl-C there too."""

    def loading(*args, **kwargs):
        raise KeyboardInterrupt

    import hillmj.cli as cli_pkg

    monkeypatch.setattr(cli_pkg, "build_parser", loading)
    code, cap = cli(["simulate", "--out", "x"])
    assert code == 130 and cap.err == "hillmj: interrupted\n"
    with pytest.raises(KeyboardInterrupt):
        cli(["--debug", "simulate", "--out", "x"])


def _with_func(parser, command, func):
    """The parser with ``command``'s function replaced (argparse keeps it as a sub-parser default)."""
    for action in parser._subparsers._group_actions:
        action.choices[command].set_defaults(func=func)
    return parser


def test_warnings_are_one_line_naming_the_command(tmp_path, cli, monkeypatch):
    out = tmp_path / "here"
    out.mkdir()
    monkeypatch.chdir(out)  # the working directory inside --out: results replaced file by file
    code, cap = cli(["simulate", "--out", "."])
    assert code == 0, cap.err
    assert cap.err.startswith("hillmj simulate: warning: ") and "file by file" in cap.err
    assert cap.err.count("\n") == 1 and "UserWarning" not in cap.err


# ------------------------------------------------------------------------------------------
# Ctrl-C and concurrent runs, in real processes

_AT_WORK = textwrap.dedent(
    """
    import importlib, signal, sys
    # as in a shell: Ctrl-C raises KeyboardInterrupt (a pytest worker may pass SIGINT on ignored)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    method, hold, argv = sys.argv[1], sys.argv[2] == "hold", sys.argv[3:]

    def at_work():
        # the test's cue; with "hold" wait for its line on stdin
        print("at work", file=sys.stderr, flush=True)
        if hold:
            sys.stdin.readline()

    if method == "direct":  # the cue when IPOPT starts, not when the collocation is being built
        import casadi

        nlpsol = casadi.nlpsol

        class Cued:
            def __init__(self, solver):
                self.solver = solver

            def __call__(self, *args, **kwargs):
                at_work()
                return self.solver(*args, **kwargs)

            def __getattr__(self, name):
                return getattr(self.solver, name)

        casadi.nlpsol = lambda *args, **kwargs: Cued(nlpsol(*args, **kwargs))
    else:
        module = importlib.import_module(f"hillmj.reconstruction.methods.{method}")
        entry = getattr(module, f"reconstruct_{method}")

        def cued(*args, **kwargs):
            at_work()
            return entry(*args, **kwargs)

        setattr(module, f"reconstruct_{method}", cued)
    from hillmj.cli import main

    sys.exit(main(argv))
    """
)


def _reconstruct(method: str, out, hold: bool = False) -> subprocess.Popen:
    """``hillmj reconstruct`` of one bundled recording by ``method`` in a new process, cueing "at
    work" on stderr when the method is (see _AT_WORK)."""
    rec = next(p for p in bundled_recordings("clean") if p.stem == "iso_clean_1.00")
    argv = ["reconstruct", str(rec), "--method", method, "--alpha", "0.1", "--out", str(out), "--no-progress"]
    return subprocess.Popen(
        [sys.executable, "-c", _AT_WORK, method, "hold" if hold else "go", *argv],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _wait_until_at_work(proc: subprocess.Popen) -> None:
    for line in proc.stderr:
        if line.strip() == "at work":
            return
    proc.wait(timeout=60)
    pytest.fail(f"the run ended (exit code {proc.returncode}) before its method started")


@pytest.mark.parametrize("method", ["ocp", "asm", "direct", "rl"])
def test_ctrl_c_during_a_method_exits_130_and_writes_nothing(tmp_path, method):
    """SIGINT while the method computes (for direct: while IPOPT iterates, which catches it itself):
    exit code 130, one line, and no trace of the run in the output's parent."""
    if method in ("direct", "rl"):
        pytest.importorskip({"direct": "casadi", "rl": "stable_baselines3"}[method])
    proc = _reconstruct(method, tmp_path / "out")
    try:
        _wait_until_at_work(proc)
        time.sleep(0.2)  # into the method's work (IPOPT alone takes about a minute here)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert err.splitlines() == ["hillmj reconstruct: interrupted"], err
    assert list(tmp_path.iterdir()) == []  # no results, no stage, no lock file


def test_a_second_run_on_the_same_out_fails_at_once_naming_the_first(tmp_path, cli, monkeypatch):
    """Two ``hillmj reconstruct`` on one --out: while the first computes, the second fails with exit
    code 2 before any method runs, naming the directory and the first run's pid; the first then
    writes its results as if alone, and a third run is refused by them, before its method too."""
    out = tmp_path / "out"
    first = _reconstruct("ocp", out, hold=True)
    try:
        _wait_until_at_work(first)
        second = _reconstruct("ocp", out)
        _, err = second.communicate(timeout=120)
        assert second.returncode == 2, err
        assert "at work" not in err
        assert f"{out.resolve()} is in use: another run (pid {first.pid})" in err and err.count("\n") == 1, err
        first.stdin.write("go\n")
        first.stdin.flush()
        _, first_err = first.communicate(timeout=120)
    finally:
        first.kill()
    assert first.returncode == 0, first_err
    assert json.loads((out / "summary.json").read_text())["methods"] == ["ocp"]
    assert sorted(p.name for p in out.iterdir()) == ["ocp.csv", "report.md", "report.png", "summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # the lock file went with its run

    import hillmj.reconstruction.methods.ocp as ocp_method

    def never(*args, **kwargs):
        pytest.fail("the method ran although the results exist")

    monkeypatch.setattr(ocp_method, "reconstruct_ocp", never)
    rec = next(p for p in bundled_recordings("clean") if p.stem == "iso_clean_1.00")
    code, cap = cli(["reconstruct", rec, "--method", "ocp", "--alpha", "0.1", "--out", out, "--no-progress"])
    assert code == 2 and "already contains" in cap.err and "--force" in cap.err, cap.err
