"""Builds the MuJoCo engine plugin ``hillmj.muscle`` (a plain C shared library, not a Python extension).

Everything else about the package is in ``pyproject.toml``. The library is compiled against the
headers of the ``mujoco`` wheel in the build environment (``mujoco/include``), which
``pyproject.toml`` pins to the same version as the runtime dependency: a plugin reads ``mjModel``
and ``mjData`` through the struct layout of the headers it was built with, so it must run with
exactly that MuJoCo. It links ``libmujoco.so.<version>`` by its soname, which resolves to the
library the ``mujoco`` package (or any other host, e.g. ``simulate``) has already loaded.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import os
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

PLUGIN = "hillmj.mujoco.plugin.libhillmj_muscle"
PLUGIN_DIR = "hillmj/mujoco/plugin"
# the sources and compiler flags, shared with the tests and benchmarks/probe_plugin.py (read, not
# imported: nothing is installed yet)
BUILD: dict = {}
exec((Path(__file__).parent / PLUGIN_DIR / "_build.py").read_text(), BUILD)


def _mujoco() -> tuple[Path, str]:
    """The ``mujoco`` package directory and version, found without importing it."""
    spec = importlib.util.find_spec("mujoco")
    if spec is None or not spec.submodule_search_locations:
        sys.exit("building the hillmj.muscle plugin needs the mujoco package (a build requirement in pyproject.toml)")
    return Path(next(iter(spec.submodule_search_locations))), importlib.metadata.version("mujoco")


class BuildPlugin(build_ext):
    """Compiles the plugin as ``libhillmj_muscle.so`` next to its sources (or in the wheel)."""

    def finalize_options(self) -> None:
        super().finalize_options()
        if not sys.platform.startswith("linux"):
            sys.exit(f"the hillmj.muscle plugin builds on Linux only (this is {sys.platform})")
        root, version = _mujoco()
        include = root / "include"
        library = root / f"libmujoco.so.{version}"
        if not (include / "mujoco" / "mjplugin.h").is_file():
            sys.exit(f"the mujoco {version} package at {root} has no C headers (mujoco/include/mujoco/mjplugin.h)")
        if not library.is_file():
            sys.exit(f"the mujoco {version} package at {root} has no {library.name}")
        for ext in self.extensions:
            if str(include) not in ext.include_dirs:  # finalize_options may run more than once
                ext.include_dirs.append(str(include))
                ext.library_dirs.append(str(root))
                ext.extra_link_args.append(f"-l:{library.name}")

    def get_ext_filename(self, fullname: str) -> str:
        # a library MuJoCo loads with mj_loadPluginLibrary, not a module Python imports: no ABI tag
        # (setuptools asks with the full dotted name, distutils with the last part)
        *package, name = PLUGIN.split(".")
        if fullname == PLUGIN:
            return os.path.join(*package, f"{name}.so")
        if fullname == name:
            return f"{name}.so"
        return super().get_ext_filename(fullname)

    def get_export_symbols(self, ext: Extension) -> list[str]:
        return []  # no PyInit_ function: the library registers itself when it is loaded


setup(
    ext_modules=[
        Extension(
            PLUGIN,
            sources=[f"{PLUGIN_DIR}/{name}" for name in BUILD["SOURCES"]],
            depends=[f"{PLUGIN_DIR}/{name}" for name in (*BUILD["HEADERS"], "_build.py")],
            extra_compile_args=list(BUILD["CFLAGS"]),
            libraries=["m"],
        )
    ],
    cmdclass={"build_ext": BuildPlugin},
)
