"""Control on the MuJoCo rig: replay cost and agreement, the adjoint OCP optimised through the
rig against the reference-model OCP, ASM with the rig as fine model.

Cases (synthetic recordings from the reference model, MODEL.md §5): the isometric
contraction at l_ref (σ̄ = 1 on [0.1, 1.1) s, 1.6 s at 500 Hz, 0.05 N noise, seed 1) and the
concentric lift of 100 g from 0.97 l_ref (σ = 1 from 0.034 s, 0.5 s at 500 Hz, no noise), for
Hatze (``start``) and Zajac (``ch7_zajac``) activation; α = 0.1, σ0 = 0.5. The rig runs
RK4 at its default 0.1 ms or at 0.5 ms, σ held per step at its step mean.

Usage: ``python benchmarks/run.py bench_control_mujoco`` (or run this file).
"""

from __future__ import annotations

import numpy as np
from timing import median_wall

import hillmj
from hillmj.reconstruction import ReferenceForwardModel, reconstruct_asm, reconstruct_ocp
from hillmj.reconstruction.mujoco_engine import MujocoForwardModel, MujocoSystem
from hillmj.reconstruction.problem import evaluate_stimulation
from hillmj.targets import synthesize

F_MAX = 30.0
ALPHA = 0.1
ISO = hillmj.Isometric(l_mtc_rel=1.0)
CONC = hillmj.Concentric(mass=0.1, l_mtc_rel=0.97, t_stim=0.034, t_span=(0.0, 0.5))
TIMESTEPS = (None, 5e-4)


def _cases():
    out = []
    for variant in ("start", "ch7_zajac"):
        m = hillmj.load_muscle("piglet_soleus", activation=variant)
        out.append((f"isometric, {variant}", m, ISO, synthesize(m, ISO, 1, force_noise=0.05)))
        out.append((f"concentric 100 g, {variant}", m, CONC, synthesize(m, CONC, length_noise=0.0)))
    return out


def _h(h) -> str:
    return "0.1 ms" if h is None else f"{h * 1e3:g} ms"


def _error(fwd, y, y_ref) -> str:
    if fwd.mode == 0:
        return f"{100 * np.sqrt(np.mean((y - y_ref) ** 2)) / F_MAX:.2g} % F_max"
    return f"{np.sqrt(np.mean((y - y_ref) ** 2)) * 1e6:.2g} µm"


def _replay(rows: list[str], cases) -> None:
    rows += [
        "### One replay of the true σ: wall time and agreement with the reference forward model",
        "",
        "| case | engine | wall time (median of 5) | RMS difference from the reference |",
        "|---|---|---|---|",
    ]
    for name, m, proto, rec in cases:
        ref = ReferenceForwardModel(m, proto, rec.t)
        ref(rec.sigma)  # warm caches
        t_ref, y_ref = median_wall(lambda ref=ref, rec=rec: ref(rec.sigma), 5)
        rows.append(f"| {name} | reference (DOPRI5, rtol 1e-8) | {t_ref * 1e3:.1f} ms | – |")
        for h in TIMESTEPS:
            for hold in ("step_mean", "step_start"):
                fwd = MujocoForwardModel(m, proto, rec.t, timestep=h, hold=hold)
                fwd(rec.sigma)
                t_mj, y = median_wall(lambda fwd=fwd, rec=rec: fwd(rec.sigma), 5)
                rows.append(
                    f"| {name} | MuJoCo, ideal rig, RK4 {_h(h)}, {hold} | {t_mj * 1e3:.1f} ms ({t_mj / t_ref:.0f}×) "
                    f"| {_error(fwd, y, y_ref)} |"
                )
        real = MujocoForwardModel(m, proto, rec.t, apparatus="realistic")
        t_mj, y = median_wall(lambda real=real, rec=rec: real(rec.sigma), 3)
        rows.append(
            f"| {name} | MuJoCo, realistic apparatus, RK4 0.1 ms | {t_mj * 1e3:.1f} ms | {_error(real, y, y_ref)} |"
        )
    rows.append("")


def _ocp(rows: list[str], cases) -> None:
    rows += [
        "### Adjoint OCP through the rig (`system=MujocoSystem`) against the reference-model OCP",
        "",
        "J is replayed on the engine the row optimised for (the reference model, or the rig); "
        '"ref σ on rig" is the reference optimum replayed on the same rig.',
        "",
        "| case | system | wall time | J | ref σ on rig | σ RMSE vs truth | RMS(σ − σ_ref) | iterations "
        "| rig runs | status |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, m, proto, rec in cases:
        reconstruct_ocp(m, proto, rec)  # warm caches
        ref = reconstruct_ocp(m, proto, rec)
        rows.append(
            f"| {name} | reference (RK4 on the grid) | {ref.wall_time_s:.2f} s | {ref.objective.total:.6g} | – "
            f"| {ref.sigma_rmse:.4f} | – | {ref.iterations} | – | {ref.status} |"
        )
        settings = [(h, "ideal", "auto") for h in TIMESTEPS]
        if name.endswith("ch7_zajac") and proto is ISO or name.endswith("start") and proto is CONC:
            settings += [(None, "realistic", "rig"), (None, "realistic", "reference")]
        for h, app, along in settings:
            system = MujocoSystem(m, proto, rec.t, timestep=h, apparatus=app, linearise_along=along)
            res = reconstruct_ocp(m, proto, rec, system=system, engine=system.forward)
            _, on_rig = evaluate_stimulation(
                system.forward, rec.t, ref.sigma, ref.target, ALPHA, ref.objective.output_scale
            )
            diff = float(np.sqrt(np.mean((res.sigma - ref.sigma) ** 2)))
            rows.append(
                f"| {name} | MuJoCo {app}, {_h(h)}, along {system.linearise_along_mode} | {res.wall_time_s:.2f} s "
                f"| {res.objective.total:.6g} | {on_rig.total:.6g} | {res.sigma_rmse:.4f} | {diff:.2g} "
                f"| {res.iterations} | {system.forward.n_calls} | {res.status} |"
            )
    rows.append("")


def _asm(rows: list[str], cases) -> None:
    rows += [
        "### ASM with the rig as fine model (`engine=MujocoForwardModel`) against the reference fine model",
        "",
        "| case | fine model | wall time | iterations | fine evaluations | J | output RMSE | σ RMSE vs truth "
        "| status |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, m, proto, rec in cases:
        if name == "isometric, start":
            continue  # the linear coarse model fails with Hatze on either fine model (docs/control.md)
        unit, sc = ("N", 1.0) if proto is ISO else ("µm", 1e6)
        for label, h in (("reference", "ref"), *((f"MuJoCo ideal, {_h(h)}", h) for h in TIMESTEPS)):
            engine = None if h == "ref" else MujocoForwardModel(m, proto, rec.t, timestep=h)
            res = reconstruct_asm(m, proto, rec, engine=engine)
            rows.append(
                f"| {name} | {label} | {res.wall_time_s:.2f} s | {res.iterations} | {res.n_model_evaluations} "
                f"| {res.objective.total:.5g} | {res.output_rmse * sc:.3g} {unit} | {res.sigma_rmse:.4f} | {res.status} |"
            )
    rows.append("")


# the section docs/benchmarks.md shows (run.py); the replays and ASM stay in the results file
HEADLINE = "Adjoint OCP through the rig"


def run() -> list[str]:
    rows: list[str] = []
    cases = _cases()
    _replay(rows, cases)
    _ocp(rows, cases)
    _asm(rows, cases)
    return rows


if __name__ == "__main__":
    print("\n".join(run()))
