"""MyoSuite's models converted to Hill muscles, at their own timestep against a run at a twentieth of it.

For each standalone legacy model of myo-sim and MyoSuite's hand (39 muscles) and arm (63), which
myo-sim composes (``myo_sim.build.compose.build_spec("myohand_r")``, ``"myoarm_r"``): 1 s of
seeded random piecewise-constant σ (seed 0, a level per muscle every 0.2 s) at the model's step
and at a twentieth of it, the same levels at the same times (:func:`hillmj.mujoco.compare_timesteps`):
per muscle the total variation of F_MTC/F_max over the run against the fine run's (a ratio near 1
is a smooth run, chatter makes it large; a fine variation below 1 % of F_max is rated against that
floor), the largest difference of a hinge angle between the runs, finiteness, MuJoCo's warnings
and invalid plugin states. Rows: the conversion as ``hillmj convert`` makes it (``tendon="auto"``:
rigid tendons where the elastic ones are beyond the step, implicitfast where their damping needs
it), the conversion with every tendon elastic and the source's integrator (what it was before the
rigid form), and the source model with MuJoCo's own muscles under its integrator and under
implicitfast. Needs ``myo-sim``.
"""

from __future__ import annotations

import contextlib
import copy
import os
import re
import tempfile
import warnings
from pathlib import Path

import mujoco

from hillmj.mujoco import compare_timesteps, conversion

LEGACY = ("elbow/myoelbow_1dof6muscles.xml", "elbow/myoelbow_1dof6muscles_1dofexo.xml",
          "elbow/myoelbow_1dof6muscles_1dofSoftexo_Ideal.xml", "elbow/myoelbow_1dof6muscles_1dofSoftexo_sim2.xml",
          "elbow/myoelbow_2dof6muscles.xml", "finger/myofinger_v0.xml", "osl/myolegs_osl.xml")  # fmt: skip
COMPOSED = ("myohand_r", "myoarm_r")
_INTEGRATORS = {0: "Euler", 1: "RK4", 2: "implicit", 3: "implicitfast"}


def source(name: str):
    """A legacy model's path, or the MjSpec myo-sim composes for ``name`` (its log kept out of the cwd)."""
    import myo_sim

    if name.endswith(".xml"):
        return Path(myo_sim.__file__).parent / "models" / "legacy" / name
    from myo_sim.build.compose import build_spec

    # myo-sim's attach() warns through MuJoCo, whose handler writes MUJOCO_LOG.TXT into the cwd
    with tempfile.TemporaryDirectory() as tmp, contextlib.chdir(tmp), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_spec(name)


def _native(src) -> mujoco.MjModel:
    spec = src.copy() if isinstance(src, mujoco.MjSpec) else mujoco.MjSpec.from_file(str(src))
    return spec.compile()


def _cells(r) -> str:
    health = (
        "yes"
        if r.finite and not r.warnings and not r.invalid
        else f"finite {r.finite}, {r.warnings} warnings, invalid {r.invalid}"
    )
    return f"{r.median_ratio:.2f} / {r.worst_ratio:.2f} ({r.worst_muscle}) | {r.angle_difference:.1f} ({r.angle_joint}) | {health}"


def _why(mapping) -> str:
    """A rigid muscle's reason in short: its elastic safe step over the model's step and mode, its
    tendon's length and the stretch the rigid form leaves out (the full text is the CSV's)."""
    m = mapping.muscle
    found = re.search(r"safe step (\S+) s \(([^)]+)\) with an elastic tendon is (\S+) times", mapping.sources["tendon"])
    safe = (
        f"safe step {float(found.group(1)) * 1e3:.2g} ms ({found.group(2)}), {found.group(3)} h" if found else "given"
    )
    stretch = (m.l_see_loaded - m.see.l_see0) / m.ce.l_ce_opt
    return (
        f"{mapping.actuator} ({safe}; l_SEE,0 = {m.see.l_see0 / m.ce.l_ce_opt:.2g} l_CE,opt, leaves out {stretch:.1%})"
    )


def run() -> list[str]:
    try:
        import myo_sim  # noqa: F401
    except ImportError:
        return ["### MyoSuite models at their own timestep", "", "(myo-sim not installed)"]
    header = [
        "| model | step | run | muscles (rigid) | force variation ratio: median / largest (muscle) | largest angle "
        "difference [deg] (joint) | finite, no warnings, no invalid state |",
        "|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    # the headline: the models as hillmj convert writes them; then what they are compared with
    rows = ["### MyoSuite models converted, at their own timestep: force variation and angles against a run at "
            "a twentieth of it", "", *header]  # fmt: skip
    others = ["", "### The same models with every tendon elastic, and with MuJoCo's own muscles", "", *header]
    rigid_rows = [
        "",
        "### Rigid tendons of the converted models (`hillmj convert`'s choice, the `tendon` row of OUT.muscles.csv)",
        "",
    ]
    for name in (*LEGACY, *COMPOSED):
        src = source(name)
        label = name.split("/")[-1].removesuffix(".xml")
        runs = []
        for what, kw in (("converted", {}), ("converted, all elastic", {"tendon": "elastic", "integrator": "keep"})):
            conv = conversion(src, **kw)
            model = conv.spec.compile()
            rigid = [m.actuator for m in conv.muscles if m.muscle.tendon == "rigid"]
            runs.append((f"{what}, {_INTEGRATORS[int(model.opt.integrator)]}", f"{len(conv.muscles)} ({len(rigid)})",
                         compare_timesteps(model)))  # fmt: skip
            if not kw:
                listed = [_why(m) for m in conv.muscles if m.muscle.tendon == "rigid"]
                rigid_rows.append(f"- {label} ({float(model.opt.timestep) * 1e3:g} ms): {'; '.join(listed) or 'none'}")
        native = _native(src)
        integrator = _INTEGRATORS[int(native.opt.integrator)]
        runs.append((f"MuJoCo's muscles, {integrator}", str(sum(native.actuator_dyntype == mujoco.mjtDyn.mjDYN_MUSCLE)),
                     compare_timesteps(native)))  # fmt: skip
        if integrator != "implicitfast":
            implicit = copy.copy(native)
            implicit.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
            runs.append(("MuJoCo's muscles, implicitfast", runs[-1][1], compare_timesteps(implicit)))
        for i, (what, count, r) in enumerate(runs):
            (rows if i == 0 else others).append(
                f"| {label} | {r.timestep * 1e3:g} ms | {what} | {count} | {_cells(r)} |"
            )
    return rows + others + rigid_rows


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    print("\n".join(run()))
