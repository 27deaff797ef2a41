"""MyoSuite's models converted to Hill muscles at their own timestep: where a stiff tendon chatters.

For each standalone legacy model: h ω of every muscle (the tendon's spring, ΔF_SEE,0/(ΔU_SEE,l
l_SEE,0), on the mass it moves at the reference pose; ``hillmj convert`` warns above 1), and the
total variation of every muscle's force over a run at the model's own step against the same run at
0.1 ms (sampled at the model's step): 1 s of random piecewise-constant σ (seed 0, a level per
muscle every 0.2 s). A ratio near 1 is a smooth run; chatter makes it large. Needs ``myo-sim``.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from hillmj.mujoco import HillMuscles, conversion
from hillmj.mujoco.converter import _tendon_inverse_masses

MODELS = ("elbow/myoelbow_1dof6muscles.xml", "elbow/myoelbow_2dof6muscles.xml", "finger/myofinger_v0.xml",
          "osl/myolegs_osl.xml")  # fmt: skip


def _forces(conv, timestep, sample_dt, seconds=1.0, hold=0.2):
    model = conv.spec.compile()
    if timestep:
        model.opt.timestep = timestep
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    f_max = np.array([hill.muscle(n).ce.f_max for n in hill.names])
    rng = np.random.default_rng(0)
    every, per_hold = int(round(sample_dt / model.opt.timestep)), int(round(hold / model.opt.timestep))
    out = []
    for k in range(int(round(seconds / model.opt.timestep))):
        if k % per_hold == 0:
            data.ctrl[:] = rng.uniform(0.0, 1.0, model.nu)
        mujoco.mj_step(model, data)
        if (k + 1) % every == 0:
            out.append(-data.actuator_force[hill.actuator_ids] / f_max)
    return hill.names, np.array(out)


def _h_omega(conv):
    model = conv.spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    inv_mass = _tendon_inverse_masses(model, data)
    out = []
    for m in conv.muscles:
        see = m.muscle.see
        k = see.delta_f_see0 / (see.delta_u_l * see.l_see0)
        out.append(model.opt.timestep * math.sqrt(k * inv_mass[model.actuator_trnid[model.actuator(m.actuator).id, 0]]))
    return np.array(out), model.opt.timestep


def run() -> list[str]:
    try:
        import myo_sim
    except ImportError:
        return ["### MyoSuite models at their own timestep", "", "(myo-sim not installed)"]
    legacy = Path(myo_sim.__file__).parent / "models" / "legacy"
    rows = [
        "### MyoSuite models converted: tendon stiffness against the timestep, and chatter",
        "",
        "| model | timestep | muscles | h ω: median / largest | h ω > 1 | force variation at h / at 0.1 ms: median / largest (muscle) |",
        "|---|---|---|---|---|---|",
    ]  # fmt: skip
    for rel in MODELS:
        conv = conversion(legacy / rel)
        h_omega, h = _h_omega(conv)
        names, coarse = _forces(conv, None, h)
        _, fine = _forces(conv, 1e-4, h)
        ratio = np.abs(np.diff(coarse, axis=0)).sum(0) / np.abs(np.diff(fine, axis=0)).sum(0)
        worst = int(np.argmax(ratio))
        rows.append(
            f"| {rel} | {h * 1e3:g} ms | {len(names)} | {np.median(h_omega):.2f} / {h_omega.max():.2f} | "
            f"{int((h_omega > 1).sum())} | {np.median(ratio):.2f} / {ratio.max():.1f} ({names[worst]}) |"
        )
    return rows
