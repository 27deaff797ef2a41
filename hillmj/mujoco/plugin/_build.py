"""How the plugin library is compiled: one place for the build on first use, the tests and
benchmarks/probe_plugin.py.

Only the standard library, so that it can be read before hillmj is importable (and imported
during ``import mujoco``, through the plugin's entry point, without numba or hillmj's own modules).
"""

import hashlib
import platform
from pathlib import Path

SOURCES = ("hill_model.c", "hill_muscle.c")  # in hillmj/mujoco/plugin
HEADERS = ("hill_model.h",)
LIBRARY = "libhillmj_muscle.so"
# -ffp-contract=off: no fused multiply-adds, so that the C force law rounds as hillmj.kernels does
CFLAGS = ("-std=c11", "-O2", "-fvisibility=hidden", "-ffp-contract=off", "-Wall", "-Wextra")


def gcc_command(sources_dir, mujoco_dir, mujoco_version: str, out, plugin_name: str, flags=(), cc: str = "gcc"):
    """The compiler command that builds the plugin from ``sources_dir`` into ``out``, registered as
    ``plugin_name`` (the shipped name, or another so that a probe build can be loaded next to the
    shipped library), with extra ``flags``. ``mujoco_dir`` is the mujoco package directory (its
    ``include`` and ``libmujoco.so.<version>``): the library links MuJoCo by its soname, which
    resolves to the libmujoco the host process has already loaded."""
    return [
        cc,
        *CFLAGS,
        *flags,
        f'-DHM_PLUGIN_NAME="{plugin_name}"',
        "-fPIC",
        "-shared",
        f"-I{mujoco_dir}/include",
        *(f"{sources_dir}/{name}" for name in SOURCES),
        f"-L{mujoco_dir}",
        f"-l:libmujoco.so.{mujoco_version}",
        "-lm",
        "-o",
        str(out),
    ]


def build_name(sources_dir, mujoco_version: str) -> str:
    """The directory name of a build: the MuJoCo version and machine it is for, and a digest of
    what it is built from (the sources and this file, whose flags are part of the build), so that
    a changed source is never served by an old library."""
    digest = hashlib.sha256()
    for name in (*SOURCES, *HEADERS, "_build.py"):
        digest.update(name.encode() + b"\0" + (Path(sources_dir) / name).read_bytes() + b"\0")
    return f"mujoco-{mujoco_version}-{platform.machine()}-{digest.hexdigest()[:16]}"
