"""MyoSuite's models converted: the timestep check's safe steps against measured chatter.

For each standalone legacy model: the muscles whose safe timestep (``HillMuscles.safe_timesteps``
at the reference pose, what ``hillmj convert`` warns from) the model's own step exceeds, the
model's safe step (the smallest over its muscles), and the total variation of every muscle's
F_MTC/F_max over 1 s of random piecewise-constant σ (seed 0, a level per muscle every 0.2 s)
at a step over that of the same run at a twentieth of it, sampled at the coarse step: at the
model's step and at its safe step. A ratio near 1 is a smooth run; chatter makes it large.
Needs ``myo-sim``.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from hillmj.mujoco import HillMuscles, conversion

MODELS = ("elbow/myoelbow_1dof6muscles.xml", "elbow/myoelbow_1dof6muscles_1dofexo.xml",
          "elbow/myoelbow_1dof6muscles_1dofSoftexo_Ideal.xml", "elbow/myoelbow_1dof6muscles_1dofSoftexo_sim2.xml",
          "elbow/myoelbow_2dof6muscles.xml", "finger/myofinger_v0.xml", "osl/myolegs_osl.xml")  # fmt: skip


def variation(model: mujoco.MjModel, timestep: float, sample: float, seconds=1.0, hold=0.2, seed=0) -> np.ndarray:
    """Total variation of each Hill muscle's F_MTC/F_max, sampled every ``sample`` s, over a run at
    ``timestep`` from ``mj_resetData`` under random piecewise-constant σ: a level per actuator every
    ``hold`` s, the same in time whatever the step."""
    model.opt.timestep = timestep
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    f_max = np.array([hill.muscle(n).ce.f_max for n in hill.names])
    levels = np.random.default_rng(seed).uniform(0.0, 1.0, (int(round(seconds / hold)), model.nu))
    every, steps = int(round(sample / timestep)), int(round(seconds / timestep))
    out = []
    for k in range(steps):
        data.ctrl[:] = levels[min(int(k * timestep / hold + 1e-9), len(levels) - 1)]
        mujoco.mj_step(model, data)
        if (k + 1) % every == 0:
            out.append(-data.actuator_force[hill.actuator_ids] / f_max)
    return np.abs(np.diff(np.array(out), axis=0)).sum(axis=0)


def variation_ratio(model: mujoco.MjModel, timestep: float) -> np.ndarray:
    """Per muscle: :func:`variation` at ``timestep`` over that at ``timestep / 20``, both sampled
    at ``timestep``. Leaves ``model.opt.timestep`` changed."""
    return variation(model, timestep, timestep) / variation(model, timestep / 20, timestep)


def _spread(ratio: np.ndarray, names) -> str:
    worst = int(np.argmax(ratio))
    return f"{np.median(ratio):.2f} / {ratio[worst]:.2f} ({names[worst]})"


def run() -> list[str]:
    try:
        import myo_sim
    except ImportError:
        return ["### MyoSuite models: safe timesteps against chatter", "", "(myo-sim not installed)"]
    legacy = Path(myo_sim.__file__).parent / "models" / "legacy"
    rows = [
        "### MyoSuite models converted: the timestep check's safe steps against chatter",
        "",
        "| model | step | muscles | flagged: safe step (mode) | model's safe step (muscle, mode) | "
        "variation ratio at the step: median / largest | at the safe step: median / largest |",
        "|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for rel in MODELS:
        model = conversion(legacy / rel, tendon="elastic").spec.compile()  # the elastic muscles' check
        step = float(model.opt.timestep)
        checks = HillMuscles(model).safe_timesteps(mujoco.MjData(model))
        names = [c.muscle for c in checks]
        flagged = ", ".join(f"{c.muscle} {c.safe * 1e3:.3g} ms ({c.mode})" for c in checks if c.exceeded) or "none"
        limit = min(checks, key=lambda c: c.safe)
        at_step = variation_ratio(model, step)
        at_safe = variation_ratio(model, limit.safe)
        rows.append(
            f"| {rel} | {step * 1e3:g} ms | {len(checks)} | {flagged} | {limit.safe * 1e3:.3g} ms ({limit.muscle}, "
            f"{limit.mode}) | {_spread(at_step, names)} | {_spread(at_safe, names)} |"
        )
    return rows
