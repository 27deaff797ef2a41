"""How the plugin library is compiled: one place for setup.py, the tests and benchmarks/probe_plugin.py.

No imports, so that setup.py can read it before anything is installed.
"""

SOURCES = ("hill_model.c", "hill_muscle.c")  # in hillmj/mujoco/plugin
HEADERS = ("hill_model.h",)
# -ffp-contract=off: no fused multiply-adds, so that the C force law rounds as hillmj.kernels does
CFLAGS = ("-std=c11", "-O2", "-fvisibility=hidden", "-ffp-contract=off", "-Wall", "-Wextra")
