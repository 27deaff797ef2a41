"""The plugin library for the MuJoCo that is running: where it lives, and building it there.

A plugin reads ``mjModel`` and ``mjData`` through the struct layout of the headers it was compiled
with, so each MuJoCo version needs its own build. hillmj ships the C sources and compiles them on
first use with the headers the ``mujoco`` wheel ships (``mujoco/include``), into a directory per
MuJoCo version, machine and source digest (:func:`hillmj.mujoco.plugin._build.build_name`):

1. ``$HILLMJ_PLUGIN_DIR`` if it is set (then only there);
2. else ``lib/`` next to the sources, where the package directory is writable (an editable or a
   user's own install), or ``$XDG_CACHE_HOME/hillmj/plugin`` (``~/.cache/hillmj/plugin``) where it
   is not.

A build is compiled into a temporary file and renamed into place under a file lock, so processes
that start together (pytest workers, vectorised environments) compile it once and never load a
half-written library. Only the standard library here: this runs inside ``import mujoco``.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from . import _build

SOURCES_DIR = Path(__file__).parent
ENV_DIR = "HILLMJ_PLUGIN_DIR"
SUPPORTED = "MuJoCo 4.x (tested with 4.0.1, 4.1.0 and 4.2.0)"


class PluginError(ImportError):
    """The plugin library cannot be built or loaded for the MuJoCo that is running."""


PluginError.__module__ = "hillmj.mujoco"  # where users meet it (and catch it)


def _cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "hillmj" / "plugin"


def _writable(directory: Path) -> bool:
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(directory, os.W_OK | os.X_OK)


def roots() -> tuple[Path, ...]:
    """The directories searched for a build, in order; a missing build goes to the first writable one."""
    given = os.environ.get(ENV_DIR)
    if given:
        return (Path(given),)
    return (SOURCES_DIR / "lib", _cache_root())


def library_path(mujoco_version: str) -> Path:
    """The library for ``mujoco_version``: an existing build, or where one would be built."""
    name = _build.build_name(SOURCES_DIR, mujoco_version)
    candidates = [root / name / _build.LIBRARY for root in roots()]
    for path in candidates:
        if path.is_file():
            return path
    for path in candidates:
        if _writable(path.parent.parent):
            return path
    return candidates[0]


def _compiler() -> str | None:
    cc = os.environ.get("CC") or "gcc"
    return shutil.which(cc)


def _builds_for_other_versions(mujoco_version: str) -> list[str]:
    """The other MuJoCo versions that a build of these sources for this machine exists for."""
    _, _, machine, digest = _build.build_name(SOURCES_DIR, "0").split("-")
    found = set()
    for root in roots():
        if root.is_dir():
            found.update(
                p.parent.name.split("-")[1] for p in root.glob(f"mujoco-*-{machine}-{digest}/{_build.LIBRARY}")
            )
    return sorted(found - {mujoco_version})


def _cannot(mujoco_version: str, why: str) -> PluginError:
    others = _builds_for_other_versions(mujoco_version)
    if others:
        instead = f"or use a MuJoCo that hillmj has built the plugin for here: pip install mujoco=={others[-1]}"
        if len(others) > 1:
            instead += f" (or {', '.join(others[:-1])})"
    else:
        instead = "hillmj has no build for another MuJoCo here either"
    return PluginError(
        f"cannot build the hillmj.muscle plugin for MuJoCo {mujoco_version}, which this process runs: {why}. hillmj "
        f"supports {SUPPORTED} and compiles the plugin for the MuJoCo installed, with the headers its wheel ships: "
        f"install a C compiler (gcc, or set CC), {instead}"
    )


def build(mujoco_version: str, mujoco_dir: Path) -> Path:
    """The library for ``mujoco_version`` (the ``mujoco`` package at ``mujoco_dir``), compiled if missing.

    Raises:
        PluginError: naming the running MuJoCo version, the versions built here, and the fix, if
            the version is not supported, the mujoco package has no headers or library, there
            is no compiler, or compiling fails.
    """
    path = library_path(mujoco_version)
    if path.is_file():
        return path
    if not mujoco_version.startswith("4."):
        raise _cannot(mujoco_version, f"hillmj's C sources are written against MuJoCo 4's API, not {mujoco_version}'s")
    mujoco_dir = Path(mujoco_dir)
    if not (mujoco_dir / "include" / "mujoco" / "mjplugin.h").is_file():
        raise _cannot(
            mujoco_version, f"the mujoco package at {mujoco_dir} has no C headers (include/mujoco/mjplugin.h)"
        )
    if not (mujoco_dir / f"libmujoco.so.{mujoco_version}").is_file():
        raise _cannot(mujoco_version, f"the mujoco package at {mujoco_dir} has no libmujoco.so.{mujoco_version}")
    cc = _compiler()
    if cc is None:
        raise _cannot(mujoco_version, f"no C compiler {os.environ.get('CC') or 'gcc'!r} on the PATH")
    directory = path.parent
    if not _writable(directory):
        raise _cannot(mujoco_version, f"no writable directory for the build (tried {', '.join(map(str, roots()))})")
    with open(directory.parent / f"{directory.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another process may be compiling it: wait, then use its build
        if path.is_file():
            return path
        fd, tmp = tempfile.mkstemp(prefix=".building-", suffix=".so", dir=directory)
        os.close(fd)
        try:
            cmd = _build.gcc_command(SOURCES_DIR, mujoco_dir, mujoco_version, tmp, "hillmj.muscle", cc=cc)
            done = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if done.returncode:
                raise _cannot(mujoco_version, f"compiling failed ({' '.join(cmd)}):\n{done.stderr.strip()[-3000:]}")
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    _prune(path)
    return path


def _prune(path: Path) -> None:
    """Remove the package directory's builds of older sources for the same MuJoCo and machine
    (an editable install's rebuilds would pile up there); the user cache may serve other hillmj
    versions and is left alone."""
    root = SOURCES_DIR / "lib"
    if path.parent.parent != root:
        return
    stem = path.parent.name.rsplit("-", 1)[0]
    for other in root.glob(f"{stem}-*"):
        if other != path.parent and other.is_dir():
            shutil.rmtree(other, ignore_errors=True)
            (root / f"{other.name}.lock").unlink(missing_ok=True)
