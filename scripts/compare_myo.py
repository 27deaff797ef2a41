"""MyoSuite's elbow with Hill muscles (hillmj convert) against the same model with MuJoCo's own muscles.

Both models get the same open-loop stimulation: every muscle its own seeded random level from
[0, 1], changed every 0.25 s, for 4 s, starting at rest at 1.0 rad (MuJoCo's act = 0; the Hill
plugin's passive equilibrium after mj_resetData). Writes into --out: myo_elbow_native.png (elbow
angle and each muscle's force over time) and myo_elbow_native.md (the table of docs/mujoco.md:
angle difference, peak and mean forces, steps/s of each model in one mj_step(nstep) call per
hold, best of three).

    MUJOCO_GL=egl python scripts/compare_myo.py --out out/myo_compare [--force]
"""

from __future__ import annotations

import argparse
import sys
import time

import mujoco
import numpy as np

from hillmj.envs.myo import myo_model_path
from hillmj.io import OutputDir
from hillmj.mujoco import HillMuscles, conversion

HOLD, DURATION, START, SEED = 0.25, 4.0, 1.0, 0


def run(model, sigma: np.ndarray, hold_steps: int):
    data = mujoco.MjData(model)
    data.qpos[0] = START
    mujoco.mj_forward(model, data)
    angle, force = [], []
    for level in sigma:
        data.ctrl[:] = level
        for _ in range(hold_steps):
            mujoco.mj_step(model, data)
            angle.append(data.qpos[0])
            force.append(-data.actuator_force.copy())
    return data, np.array(angle), np.array(force)


def steps_per_second(model, sigma: np.ndarray, hold_steps: int) -> float:
    best = np.inf
    for _ in range(3):
        data = mujoco.MjData(model)
        data.qpos[0] = START
        t0 = time.perf_counter()
        for level in sigma:
            data.ctrl[:] = level
            mujoco.mj_step(model, data, nstep=hold_steps)
        best = min(best, time.perf_counter() - t0)
    return len(sigma) * hold_steps / best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/myo_compare")
    ap.add_argument("--force", action="store_true")
    args = ap.parse_args(argv)
    with OutputDir(args.out, force=args.force) as out:
        return _main(args, out)


def _main(args: argparse.Namespace, out: OutputDir) -> int:
    out.check(["myo_elbow_native.png", "myo_elbow_native.md"])
    path = myo_model_path()
    native = mujoco.MjModel.from_xml_path(str(path))
    conv = conversion(path)
    hill = conv.spec.compile()
    hold_steps = int(round(HOLD / native.opt.timestep))
    sigma = np.random.default_rng(SEED).uniform(0.0, 1.0, (int(DURATION / HOLD), native.nu))
    hill_data, a_hill, f_hill = run(hill, sigma, hold_steps)
    HillMuscles(hill).check(hill_data)
    _, a_native, f_native = run(native, sigma, hold_steps)
    t = native.opt.timestep * np.arange(1, len(a_hill) + 1)
    names = [native.actuator(i).name for i in range(native.nu)]
    d = np.degrees(a_hill - a_native)
    rate_hill, rate_native = steps_per_second(hill, sigma, hold_steps), steps_per_second(native, sigma, hold_steps)
    lines = [
        f"Same stimulation (seed {SEED}, a level per muscle every {HOLD:g} s, {DURATION:g} s), from rest at {START:g} rad; "
        f"Euler at {native.opt.timestep * 1e3:g} ms.",
        "",
        "| quantity | Hill (converted) | MuJoCo muscles |",
        "|---|---|---|",
        f"| elbow angle: mean / min / max [deg] | {np.degrees(a_hill.mean()):.1f} / {np.degrees(a_hill.min()):.1f} / "
        f"{np.degrees(a_hill.max()):.1f} | {np.degrees(a_native.mean()):.1f} / {np.degrees(a_native.min()):.1f} / "
        f"{np.degrees(a_native.max()):.1f} |",
        f"| angle difference Hill - MuJoCo: RMS / largest [deg] | {np.sqrt(np.mean(d**2)):.1f} / {np.abs(d).max():.1f} | |",
    ]
    for j, name in enumerate(names):
        lines.append(
            f"| {name}: peak / mean force [N] | {f_hill[:, j].max():.0f} / {f_hill[:, j].mean():.0f} | "
            f"{f_native[:, j].max():.0f} / {f_native[:, j].mean():.0f} |"
        )
    lines.append(f"| steps/s (one mj_step(nstep) per hold, best of 3) | {rate_hill:,.0f} | {rate_native:,.0f} |")
    out.write_text("myo_elbow_native.md", "\n".join(lines) + "\n")
    print("\n".join(lines))

    from matplotlib.figure import Figure

    from hillmj.plotstyle import legend_outside

    fig = Figure(figsize=(11, 9), constrained_layout=True)
    grid = fig.add_gridspec(4, 2, height_ratios=[1.3, 1, 1, 1])
    top = fig.add_subplot(grid[0, :])
    top.plot(t, np.degrees(a_hill), color="C0", label="Hill muscles (hillmj convert)")
    top.plot(t, np.degrees(a_native), color="C1", ls="--", label="MuJoCo muscles")
    top.set_ylabel("elbow angle [deg]")
    legend_outside(top, fontsize=8)
    top.set_title("MyoSuite myoelbow_1dof6muscles under the same random stimulation (solid: Hill, dashed: MuJoCo)")
    axes = []
    for j, name in enumerate(names):
        ax = fig.add_subplot(grid[1 + j % 3, j // 3], sharex=top)
        ax.plot(t, f_hill[:, j], color="C0", lw=1)
        ax.plot(t, f_native[:, j], color="C1", ls="--", lw=1)
        ax.set_ylabel(f"{name} force [N]")
        ax.grid(alpha=0.3)
        axes.append(ax)
    for ax in axes[2::3]:
        ax.set_xlabel("time [s]")
    top.grid(alpha=0.3)
    out.write_figure("myo_elbow_native.png", fig)
    return 0


if __name__ == "__main__":
    sys.exit(main())
