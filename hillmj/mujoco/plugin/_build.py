"""How the plugin library is compiled: one place for setup.py, the tests and benchmarks/probe_plugin.py.

No imports, so that setup.py can read it before anything is installed.
"""

SOURCES = ("hill_model.c", "hill_muscle.c")  # in hillmj/mujoco/plugin
HEADERS = ("hill_model.h",)
# -ffp-contract=off: no fused multiply-adds, so that the C force law rounds as hillmj.kernels does
CFLAGS = ("-std=c11", "-O2", "-fvisibility=hidden", "-ffp-contract=off", "-Wall", "-Wextra")


def gcc_command(sources_dir, mujoco_dir, mujoco_version: str, out, plugin_name: str, flags=()) -> list[str]:
    """The gcc command that builds the plugin from ``sources_dir`` into ``out`` outside setup.py,
    registered as ``plugin_name`` (so that it can be loaded next to the shipped library), with extra
    ``flags``: what the tests and benchmarks/probe_plugin.py compile. ``mujoco_dir`` is the mujoco
    package directory (its ``include`` and ``libmujoco.so.<version>``)."""
    return [
        "gcc",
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
