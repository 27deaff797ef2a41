"""Where the plugin's time goes: the 50-unit bank stepped with probe builds of ``hillmj.muscle``.

Each probe is the shipped plugin source with a few exact text edits (some of them wrong
physics, timing probes only) and extra compiler flags, built with the shipped build's flags
(``hillmj/mujoco/plugin/_build.py``) under its own plugin name (``-DHM_PLUGIN_NAME``) so that
all probes run in one process next to each other and to the native bank. Every round steps each
bank for one slice of about ``SLICE_SECONDS`` in a random order; a probe's figure is the median
(and quartiles) over the rounds of native time / probe time, the acceptance figure of #11 for
the shipped build. Two copies of the shipped build show how far the harness resolves.

With ``--instructions`` (needs valgrind) it also counts, with callgrind, the instructions the
plugin's ``act_dot`` executes (libm's exp included) per muscle and model evaluation in the bank
at sigma = 0.5, for every probe: the difference of two runs of different length, so the rest
start and the set-up drop out. Unlike time, the count does not depend on the machine's load.

Not part of ``make bench`` (it compiles C and takes a few minutes); run it with
``python benchmarks/probe_plugin.py [ROUNDS] [--instructions]`` on an idle core (``taskset -c 1``).
Needs gcc.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_mujoco import bank_xml  # noqa: E402

from hillmj.mujoco.plugin import _build  # noqa: E402

SOURCES = Path(__file__).resolve().parents[1] / "hillmj" / "mujoco" / "plugin"
SLICE_SECONDS = 0.02
BANK = 50  # muscle units
COUNT_STEPS = (300, 1300)  # the two callgrind runs (after a 3000-step settling run each)

# name: (what it shows, [(file, old text, new text)], extra compiler flags)
PROBES = {
    "shipped": ("as shipped", [], []),
    "shipped_copy": ("as shipped, a second copy (the harness's resolution)", [], []),
    "nothing": (
        "the plugin does nothing (zero rates, a fixed force)",
        [
            (
                "hill_muscle.c",
                "  hm_instance* h = (hm_instance*)d->plugin_data[instance];\n"
                "  mjtNum* status = d->plugin_state + m->plugin_stateadr[instance];\n"
                "  /* one compiled evaluation",
                "  hm_instance* h = (hm_instance*)d->plugin_data[instance];\n"
                "  for (int k = 0; k < h->n; k++) {\n"
                "    int adr = m->actuator_actadr[h->id[k]];\n"
                "    d->act_dot[adr] = d->act_dot[adr + 1] = 0.0;\n"
                "    h->f_mtc[k] = 1.0;\n"
                "    h->fresh[k] = 1;\n"
                "  }\n"
                "  if (h->n) return;\n"
                "  mjtNum* status = d->plugin_state + m->plugin_stateadr[instance];\n"
                "  /* one compiled evaluation",
            )
        ],
        [],
    ),
    "no_force_law": (
        "force law skipped (a fixed force; bookkeeping and activation rates as shipped)",
        [
            (
                "hill_muscle.c",
                "    hm_forces_v2 fv;\n    hm_force_law_x2(",
                "    hm_forces_v2 fv = {.f_mtc = {0.98, 0.98}};\n    if (0) hm_force_law_x2(",
            )
        ],
        [],
    ),
    "no_cube_root": (
        "the Hatze rate's w cbrt(w) replaced by w w (wrong rate)",
        [("hill_model.h", "case HM_POW_4_3: return x * CBRT(x); ", "case HM_POW_4_3: return x * x;       ")],
        [],
    ),
    "f_ce_one_division": (
        "F_CE with one division fewer: (qF_isom + A) B l_opt/(B l_opt - v) - A",
        [
            (
                "hill_model.h",
                "*f_ce = f_max * ((qf + a) / (1.0 - v / (b * l_opt)) - a);",
                "*f_ce = f_max * ((qf + a) * (b * l_opt) / (b * l_opt - v) - a);",
            )
        ],
        [],
    ),
    "sse2_only": ("without the evaluation's AVX clone (SSE2 only, as before 339acfa)", [], ["-DHM_AVX_CLONES="]),
    "o3_flags": ("-O3 -fno-math-errno -fno-trapping-math", [], ["-O3", "-fno-math-errno", "-fno-trapping-math"]),
}


def build(name: str, workdir: Path) -> Path:
    """The probe's library, registering the plugin ``hm_<name>``."""
    _, edits, flags = PROBES[name]
    src = workdir / name
    shutil.copytree(SOURCES, src, ignore=shutil.ignore_patterns("*.so", "__pycache__"))
    for fname, old, new in edits:
        text = (src / fname).read_text()
        if text.count(old) != 1:
            raise RuntimeError(
                f"probe {name!r}: the text to replace occurs {text.count(old)} times in {fname}, expected once "
                f"(the plugin source changed; update PROBES): {old[:80]!r}"
            )
        (src / fname).write_text(text.replace(old, new))
    lib = workdir / f"lib_{name}.so"
    cmd = _build.gcc_command(src, Path(mujoco.__file__).parent, mujoco.__version__, lib, f"hm_{name}", flags)
    built = subprocess.run(cmd, capture_output=True, text=True)
    if built.returncode:
        raise RuntimeError(f"probe {name!r}: gcc failed:\n{built.stderr}")
    return lib


# what a callgrind child runs: the bank on probe `name`, settled, then `steps` more steps
_COUNT_CHILD = """
import sys, mujoco
sys.path.insert(0, {benchmarks!r})
from bench_mujoco import bank_xml
mujoco.mj_loadPluginLibrary({lib!r})
model = mujoco.MjModel.from_xml_string(bank_xml({bank}, hill=True).replace("hillmj.muscle", "hm_{name}"))
data = mujoco.MjData(model)
data.ctrl[:] = 0.5
mujoco.mj_step(model, data, nstep=3000)
mujoco.mj_step(model, data, nstep={steps})
"""


def _act_dot_instructions(name: str, lib: Path, steps: int) -> int:
    """Instructions executed in cb_act_dot (and what it calls) over the child's whole run."""
    child = _COUNT_CHILD.format(
        benchmarks=str(Path(__file__).resolve().parent), lib=str(lib), bank=BANK, name=name, steps=steps
    )
    out = subprocess.run(
        ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", "--toggle-collect=cb_act_dot*"]
        + [sys.executable, "-c", child],
        capture_output=True,
        text=True,
        check=True,
    )
    return int(re.search(r"I\s+refs:\s+([\d,]+)", out.stderr).group(1).replace(",", ""))


def count(libs: dict[str, Path]) -> dict[str, float]:
    """Per probe, instructions per muscle and model evaluation (RK4: 4 evaluations per step)."""
    short, long = COUNT_STEPS
    evaluations = (long - short) * 4 * BANK
    return {
        name: (_act_dot_instructions(name, lib, long) - _act_dot_instructions(name, lib, short)) / evaluations
        for name, lib in libs.items()
    }


def measure(libs: dict[str, Path], rounds: int) -> tuple[dict[str, np.ndarray], dict[str, bool]]:
    """Per probe, the ratio native time / probe time of every round, and whether all its muscles stayed valid."""
    banks = {}
    for name, lib in libs.items():
        mujoco.mj_loadPluginLibrary(str(lib))
        model = mujoco.MjModel.from_xml_string(bank_xml(BANK, hill=True).replace("hillmj.muscle", f"hm_{name}"))
        banks[name] = (model, mujoco.MjData(model))
    model = mujoco.MjModel.from_xml_string(bank_xml(BANK, hill=False))
    banks["native"] = (model, mujoco.MjData(model))
    for model, data in banks.values():
        data.ctrl[:] = 0.5
        mujoco.mj_step(model, data, nstep=3000)  # the plugin's rest start, then settled at sigma = 0.5
    model, data = banks["native"]
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, nstep=500)
    nstep = max(50, int(SLICE_SECONDS / ((time.perf_counter() - t0) / 500)))
    times = {key: [] for key in banks}
    rng = np.random.default_rng(0)
    for _ in range(rounds):
        for key in rng.permutation(list(banks)):
            model, data = banks[key]
            t0 = time.perf_counter()
            mujoco.mj_step(model, data, nstep=nstep)
            times[key].append(time.perf_counter() - t0)
    native = np.array(times["native"])
    valid = {name: _all_valid(*banks[name]) for name in libs}
    return {name: native / np.array(times[name]) for name in libs}, valid


def _all_valid(model, data) -> bool:
    """Whether no muscle of the bank met an invalid state (a frozen muscle would time nothing)."""
    nstatus = len(data.plugin_state) // model.nu  # one instance serving all actuators
    return bool(np.all(data.plugin_state[0::nstatus] == 0.0))


def run(rounds: int = 400, instructions: bool = False) -> list[str]:
    with tempfile.TemporaryDirectory() as tmp:
        libs = {name: build(name, Path(tmp)) for name in PROBES}
        ratios, valid = measure(libs, rounds)
        counts = count(libs) if instructions else None
    base = 0.5 * (np.median(ratios["shipped"]) + np.median(ratios["shipped_copy"]))
    rows = [
        f"### Plugin probes: bank of {BANK} units, one shared instance ({rounds} rounds of {SLICE_SECONDS:g} s slices)",
        "",
        "| probe | median ratio Hill/native (quartiles) | minus the shipped build's (mean of both copies) | "
        + ("instructions per muscle and evaluation | " if counts else "")
        + "muscles valid throughout |",
        "|---|---|---|" + ("---|" if counts else "") + "---|",
    ]
    for name, r in ratios.items():
        q25, q50, q75 = np.quantile(r, [0.25, 0.5, 0.75])
        rows.append(
            f"| {PROBES[name][0]} | {q50:.3f} ({q25:.3f}-{q75:.3f}) | {q50 - base:+.3f} | "
            + (f"{counts[name]:.0f} | " if counts else "")
            + f"{'yes' if valid[name] else 'NO: the timing means nothing'} |"
        )
    return rows


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--instructions"]
    print("\n".join(run(int(args[0]) if args else 400, instructions="--instructions" in sys.argv[1:])))
