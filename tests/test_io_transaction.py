"""Output directories as transactions (#16 item 2): a run's results appear together or not at
all, replacing the earlier result as a whole; the user's own files are never touched."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import hillmj.io
from hillmj.io import OutputDir, OutputExistsError, OutputInUseError, OutputLocationError


def _tree(root: Path) -> dict[str, str]:
    """{relative path: sha256} of every file under root (hidden stages excluded)."""
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file() and ".hillmj-" not in p.as_posix():
            out[p.relative_to(root).as_posix()] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def test_files_appear_only_at_commit(tmp_path):
    root = tmp_path / "out"
    with OutputDir(root) as out:
        out.write_text("a.txt", "1")
        out.write_csv("sub/b.csv", {"x": np.arange(3.0)})
        assert not root.exists()  # nothing visible before the end of the block
    assert _tree(root).keys() == {"a.txt", "sub/b.csv"}
    assert not list(tmp_path.glob(".*hillmj-*"))


def test_failure_leaves_the_old_result_and_no_trace(tmp_path):
    root = tmp_path / "out"
    with OutputDir(root) as out:
        out.write_text("a.txt", "old")
    before = _tree(root)
    with pytest.raises(RuntimeError, match="boom"):
        with OutputDir(root, force=True) as out:
            out.write_text("a.txt", "new")
            raise RuntimeError("boom")
    assert _tree(root) == before
    assert not list(tmp_path.glob(".*hillmj-*"))


def test_failed_first_run_creates_nothing(tmp_path):
    root = tmp_path / "x" / "y" / "out"
    with pytest.raises(KeyboardInterrupt):
        with OutputDir(root) as out:
            out.write_text("a.txt", "1")
            raise KeyboardInterrupt
    assert not (tmp_path / "x").exists()  # the parents made for the stage went too


def test_user_files_survive_as_the_same_inodes(tmp_path):
    root = tmp_path / "out"
    root.mkdir()
    (root / "notes.md").write_text("mine")
    (root / "mine").mkdir()
    (root / "mine" / "data.bin").write_bytes(b"\0\1")
    (root / "empty").mkdir()
    os.symlink("notes.md", root / "link.md")
    inode = (root / "notes.md").stat().st_ino
    with OutputDir(root) as out:
        out.write_text("result.txt", "r")
    assert (root / "notes.md").read_text() == "mine" and (root / "notes.md").stat().st_ino == inode
    assert (root / "mine" / "data.bin").read_bytes() == b"\0\1"
    assert (root / "empty").is_dir() and os.readlink(root / "link.md") == "notes.md"
    assert (root / "result.txt").read_text() == "r"


def test_refusal_without_force_and_discard_of_stale_files(tmp_path):
    root = tmp_path / "out"
    with OutputDir(root) as out:
        out.write_text("a.txt", "1")
        out.write_text("s/stale.csv", "1")
    with pytest.raises(OutputExistsError, match="a.txt"):
        with OutputDir(root) as out:
            out.write_text("a.txt", "2")
    with OutputDir(root, force=True) as out:
        out.write_text("a.txt", "2")
        out.discard("s/stale.csv")
    assert _tree(root).keys() == {"a.txt"} and not (root / "s").exists()


@pytest.mark.parametrize("name", ["/etc/x", "../x", "a/../../x"])
def test_names_outside_the_directory_are_refused(tmp_path, name):
    with OutputDir(tmp_path / "out") as out, pytest.raises(ValueError, match="relative path"):
        out.write_text(name, "1")


def test_unwritable_locations_fail_on_entry_naming_the_path(tmp_path):
    afile = tmp_path / "file"
    afile.write_text("x")
    with pytest.raises(OutputLocationError, match="not a directory"):
        OutputDir(afile)
    with pytest.raises(OutputLocationError, match=str(afile)):
        with OutputDir(afile / "sub"):
            pass
    with pytest.raises(OutputLocationError, match="/proc"):
        with OutputDir("/proc/hillmj-out"):
            pass


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_parent_fails_on_entry(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(OutputLocationError, match=str(ro / "out")):
            with OutputDir(ro / "out"):
                pass
    finally:
        ro.chmod(0o700)


def test_working_directory_inside_the_output_is_kept(tmp_path, monkeypatch):
    root = tmp_path / "out"
    root.mkdir()
    monkeypatch.chdir(root)
    with pytest.warns(UserWarning, match="file by file"):
        with OutputDir(".") as out:
            out.write_text("a.txt", "1")
    assert Path("a.txt").read_text() == "1" and Path.cwd() == root.resolve()


def test_abandoned_stages_of_dead_processes_are_removed(tmp_path):
    root = tmp_path / "out"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".out.hillmj-{int(dead.stdout)}.abc"
    stale.mkdir()
    (stale / "half.csv").write_text("1")
    with OutputDir(root) as out:
        out.write_text("a.txt", "1")
    assert not stale.exists()


_WRITER = textwrap.dedent(
    """
    import importlib.util, select, signal, sys, time
    # Ctrl-C raises KeyboardInterrupt here whatever the test process passed on: in the full suite
    # something earlier in the same worker leaves SIGINT ignored, children inherit that, and the
    # SIGINT trials then saw 25 of 25 runs finish ("new") instead of being interrupted
    signal.signal(signal.SIGINT, signal.default_int_handler)
    # hillmj.io alone (numpy and the standard library): the package's import would dominate the trial
    spec = importlib.util.spec_from_file_location("hillmj_io", sys.argv[3])
    io = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(io)
    root, tag = sys.argv[1], sys.argv[2]

    def mark(step):
        # announce the step and wait until the test has read it: on a loaded machine the test
        # could otherwise fall behind the writer and kill it only after it had committed (never
        # longer than 2 s, so that a lost signal cannot leave the writer waiting for ever)
        print(step, flush=True)
        if select.select([sys.stdin], [], [], 2.0)[0]:
            sys.stdin.readline()

    mark("ready")
    with io.OutputDir(root, force=True) as out:
        for k in range(12):
            mark(f"write {k}")
            out.write_text(f"f{k:02d}.txt", tag * (200 + 50 * k))
            time.sleep(0.002)
        out.discard("only_old.txt")
        mark("commit")
    mark("done")
    """
)


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGINT])
def test_random_interruptions_leave_the_old_or_the_new_result(tmp_path, how):
    """25 runs per signal, each killed at a random moment of its write phase, its commit or after:
    the writer announces each step and waits for the test to read it, the test lets it go on
    with a random one and kills it a random 0-3 ms later, so the phases are sampled whatever the
    machine's load."""
    script = tmp_path / "writer.py"
    script.write_text(_WRITER)
    root = tmp_path / "out"
    root.mkdir()
    (root / "user.txt").write_text("the user's")
    (root / "only_old.txt").write_text("old")
    for k in range(12):
        (root / f"f{k:02d}.txt").write_text("o" * (200 + 50 * k))
    old = _tree(root)
    new = {**{k: v for k, v in old.items() if k != "only_old.txt"}}
    for k in range(12):
        new[f"f{k:02d}.txt"] = hashlib.sha256(("n" * (200 + 50 * k)).encode()).hexdigest()
    rng = np.random.default_rng(16)
    seen = {"old": 0, "new": 0}
    for _ in range(25):
        # put the old result back after a trial that committed
        if _tree(root) != old:
            for k in range(12):
                (root / f"f{k:02d}.txt").write_text("o" * (200 + 50 * k))
            (root / "only_old.txt").write_text("old")
        proc = subprocess.Popen(
            [sys.executable, str(script), str(root), "n", hillmj.io.__file__],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        marks = ["ready"] + [f"write {k}" for k in range(12)] + ["commit", "done"]
        wait_for = marks[rng.integers(len(marks))]
        for line in proc.stdout:
            proc.stdin.write("go\n")  # the writer goes on with the announced step
            proc.stdin.flush()
            if line.strip() == wait_for:
                break
        time.sleep(rng.uniform(0.0, 0.003))
        proc.send_signal(how)
        proc.wait(timeout=30)
        state = _tree(root)
        mixed = {k: ("old" if old.get(k) == v else "new" if new.get(k) == v else "?") for k, v in state.items()}
        assert state in (old, new), f"mixed result after {how!r}: {mixed}, missing {set(old) - set(state)}"
        seen["old" if state == old else "new"] += 1
        assert (root / "user.txt").read_text() == "the user's"
    # waiting for "done" commits, for "ready" does not: both outcomes are in the sample
    assert seen["old"] > 0 and seen["new"] > 0, seen


@pytest.mark.slow
def test_interrupted_cli_reruns_leave_the_old_or_the_new_result(tmp_path):
    """20 `hillmj simulate --force` re-runs, each sent SIGINT or SIGKILL at a random moment
    after it started writing (or before, or after it finished)."""
    root = tmp_path / "out"
    base = [sys.executable, "-m", "hillmj", "simulate", "--out", str(root), "--name", "run"]
    t0 = time.perf_counter()
    subprocess.run(base + ["--l-mtc-rel", "0.94"], check=True, capture_output=True)
    duration = time.perf_counter() - t0  # kill points are drawn relative to it, whatever the load
    (root / "mine.txt").write_text("the user's")
    old = _tree(root)
    rng = np.random.default_rng(20)
    outcomes = []
    for trial in range(20):
        if trial and _tree(root) != old:  # start every trial from the old result
            shutil.rmtree(root)
            subprocess.run(base + ["--l-mtc-rel", "0.94"], check=True, capture_output=True)
            (root / "mine.txt").write_text("the user's")
            old = _tree(root)
        proc = subprocess.Popen(
            base + ["--l-mtc-rel", "1.0", "--force"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        time.sleep(rng.uniform(0.5, 1.3) * duration)
        proc.send_signal(signal.SIGINT if trial % 2 else signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
        state = _tree(root)
        changed = {k for k in ("run.csv", "run.json", "run.png") if state.get(k) != old[k]}
        # old: nothing of the result changed; new: all of it (a 1.0 l_ref run differs in every file)
        assert changed in (set(), {"run.csv", "run.json", "run.png"}), f"mixed result: {sorted(changed)} changed"
        assert state.keys() == old.keys()
        outcomes.append("new" if changed else "old")
        assert (root / "mine.txt").read_text() == "the user's"
        assert b"Traceback" not in err
    assert "old" in outcomes and "new" in outcomes, outcomes


_HOLDER = textwrap.dedent(
    """
    import importlib.util, sys
    spec = importlib.util.spec_from_file_location("hillmj_io", sys.argv[2])
    io = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(io)
    with io.OutputDir(sys.argv[1], force=True) as out:
        out.write_text("a.txt", "the holder's")
        print("open", flush=True)
        sys.stdin.readline()
    """
)


def _holder(root: Path) -> subprocess.Popen:
    """A process with an open transaction on ``root``, until it reads a line."""
    proc = subprocess.Popen(
        [sys.executable, "-c", _HOLDER, str(root), hillmj.io.__file__],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stdout.readline().strip() == "open"
    return proc


def test_one_transaction_at_a_time_per_directory(tmp_path):
    """While another process's transaction is open on the directory, a second one (even with force)
    fails on entry naming the directory and that process, and leaves no trace; once the first
    ends, the lock file has gone with it and the directory is free."""
    root = tmp_path / "sub" / "out"
    holder = _holder(root)
    try:
        for force in (False, True):
            in_use = rf"{re.escape(str(root.resolve()))} is in use: another run \(pid {holder.pid}\)"
            with pytest.raises(OutputInUseError, match=in_use):
                with OutputDir(root, force=force):
                    pytest.fail("entered a directory another transaction holds")
        names = sorted(p.name for p in (tmp_path / "sub").iterdir())
        # the holder's stage and lock file, nothing of ours
        assert [n for n in names if not n.startswith(f".out.hillmj-{holder.pid}.")] == [".out.hillmj.lock"], names
        holder.communicate("go\n", timeout=30)
    finally:
        holder.kill()
    assert holder.returncode == 0 and (root / "a.txt").read_text() == "the holder's"
    assert sorted(p.name for p in (tmp_path / "sub").iterdir()) == ["out"]
    with OutputDir(root, force=True) as out:
        out.write_text("a.txt", "mine")
    assert (root / "a.txt").read_text() == "mine"


def test_a_killed_holder_leaves_the_directory_free(tmp_path):
    """SIGKILL leaves the lock file, not the lock: the kernel releases it with the process."""
    root = tmp_path / "out"
    holder = _holder(root)
    holder.kill()
    holder.wait(timeout=30)
    assert (tmp_path / ".out.hillmj.lock").exists()
    with OutputDir(root) as out:
        out.write_text("a.txt", "mine")
    assert (root / "a.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_second_transaction_in_the_same_process_is_refused_too(tmp_path):
    root = tmp_path / "out"
    with OutputDir(root) as out:
        out.write_text("a.txt", "1")
        with pytest.raises(OutputInUseError, match=rf"another transaction of this process \(pid {os.getpid()}\)"):
            with OutputDir(root, force=True):
                pass
    assert _tree(root).keys() == {"a.txt"}


DROPPED = r"""
import os, signal, sys
from hillmj.io import OutputDir, remember_interrupts

remember_interrupts()


class Finaliser:
    def __del__(self):
        # SIGINT lands while a finaliser runs (as numba's type cache's does under the garbage
        # collector): Python prints "Exception ignored" and drops the KeyboardInterrupt
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):
            pass


try:
    with OutputDir(sys.argv[1]) as out:
        out.write_text("result.txt", "computed after the Ctrl-C")
        f = Finaliser()
        del f
        print("the run went on", flush=True)
except KeyboardInterrupt:
    print("interrupted at commit", flush=True)
"""


def test_a_ctrl_c_a_finaliser_dropped_still_stops_the_commit(tmp_path):
    """A KeyboardInterrupt raised inside a finaliser is lost (Python only prints it); the run goes
    on, and its commit must still see the Ctrl-C, drop the run's files and raise."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", DROPPED, str(out)], capture_output=True, text=True, timeout=60,
                          check=False)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    # the run went on: the KeyboardInterrupt was dropped; Python's "Exception ignored" traceback
    # for it is left out, the interrupt being remembered
    assert proc.stdout.splitlines() == ["the run went on", "interrupted at commit"]
    assert proc.stderr == ""
    assert not out.exists() and os.listdir(tmp_path) == []
