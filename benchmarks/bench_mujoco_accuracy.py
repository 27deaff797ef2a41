"""MuJoCo accuracy: agreement with the reference on the thesis sets; timestep and integrator cost.

Part 1 runs every protocol of the thesis sets (:func:`hillmj.thesis_protocols`: 10
isometric lengths, 10 isotonic loads, 6 quick-release and 8 concentric masses) on the ideal
rigs at their default timestep and integrator, for Hatze (``start``) and Zajac
(``ch7_zajac``) activation, and prints the RMS difference of F_MTC from
:func:`hillmj.simulate` in % of F_max per case (acceptance: ≤ 0.5 % isometric, ≤ 1 % else).

Part 2 (timestep and integrator):

MuJoCo integrates the muscle states (``act``: activation state and l_CE) with its own
integrator: explicit Euler under ``euler``, ``implicit`` and ``implicitfast`` (only joint and
tendon damping and actuator velocity gains are implicit there, not the user actuator), and
classical Runge-Kutta under ``rk4``. For one representative protocol per ideal rig (piglet
soleus, Hatze ``start`` activation) this prints the RMS difference of F_MTC from
:func:`hillmj.simulate` in % of F_max, and the wall time per simulated second of the
protocol runner (a Python loop around ``mj_step``), for a grid of timesteps. "diverged"
means the run stopped with an invalid muscle state or a MuJoCo warning (the lever's stiff
servo is stable only when integrated implicitly).

Run with ``python benchmarks/run.py bench_mujoco_accuracy`` (a few minutes).
"""

from __future__ import annotations

import time

import numpy as np

import hillmj
from hillmj.mujoco import make_rig
from hillmj.mujoco import run as run_mujoco

TIMESTEPS = (1e-3, 5e-4, 2e-4, 1e-4, 5e-5)
INTEGRATORS = ("euler", "implicitfast", "rk4")
CASES = (
    ("isometric", hillmj.Isometric(l_mtc_rel=1.0)),
    ("lever", hillmj.Isotonic(load=10.0)),
    ("pulley", hillmj.QuickRelease(mass=0.4)),
    ("pulley", hillmj.Concentric(mass=0.4)),
)


def _cell(muscle, rig_name, protocol, integrator, h, ref) -> str:
    rig = make_rig(rig_name, muscle, timestep=h, integrator=integrator)
    t0 = time.perf_counter()
    try:
        res = run_mujoco(rig, protocol, dt=1e-3)
    except hillmj.SimulationError:
        return "diverged"
    wall = (time.perf_counter() - t0) / (protocol.t_span[1] - protocol.t_span[0])
    err = np.sqrt(np.mean((res.F_MTC - ref.F_MTC) ** 2)) / muscle.ce.f_max * 100
    return f"{err:.3g} % ({wall:.2g} s/s)"


RIG_OF = {"isometric": "isometric", "isotonic": "lever", "quick_release": "pulley", "concentric": "pulley"}
CASE_LABEL = {
    "isometric": lambda p: f"{p.l_mtc_rel:g} l_ref",
    "isotonic": lambda p: f"{p.load:g} N",
    "quick_release": lambda p: f"{p.mass * 1000:g} g",
    "concentric": lambda p: f"{p.mass * 1000:g} g",
}


def agreement_rows() -> list[str]:
    muscles = {a: hillmj.load_muscle("piglet_soleus", activation=a) for a in ("start", "ch7_zajac")}
    rows = [
        "### MuJoCo vs reference on the thesis protocol sets (ideal rigs, default timestep and integrator)",
        "",
        "RMS of F_MTC(MuJoCo) - F_MTC(reference) over the 1 ms samples, in % of F_max = 30 N.",
        "",
        "| mode (rig) | case | Hatze `start` | Zajac `ch7_zajac` | limit |",
        "|---|---|---|---|---|",
    ]
    worst, settings = {}, {}
    for mode, rig_name in RIG_OF.items():
        rigs = {a: make_rig(rig_name, m) for a, m in muscles.items()}
        limit = 0.5 if mode == "isometric" else 1.0
        for p in hillmj.thesis_protocols(mode):
            cells = []
            for a, m in muscles.items():
                ref = hillmj.simulate(m, p)
                res = run_mujoco(rigs[a], p)
                diff = res.F_MTC - ref.F_MTC
                err = np.sqrt(np.mean(diff**2)) / m.ce.f_max * 100
                worst[mode] = max(worst.get(mode, 0.0), err)
                if mode == "isotonic":
                    # at t_ramp the reference's v_MTC jumps to the ramp velocity (its sample is
                    # the right limit); the lever gets there within a step
                    keep = np.abs(res.t - p.t_ramp) > 1e-9
                    err2 = np.sqrt(np.mean(diff[keep] ** 2)) / m.ce.f_max * 100
                    cells.append(f"{err:.4f} % ({err2:.4f} % without t_ramp)")
                else:
                    cells.append(f"{err:.4f} %")
            setting = f"{rigs['start'].integrator}, {rigs['start'].timestep:g} s"
            settings[mode] = (rig_name, setting)
            rows.append(
                f"| {mode} ({rig_name}; {setting}) | {CASE_LABEL[mode](p)} | {' | '.join(cells)} | {limit:g} % |"
            )
    rows += [
        "",
        "### MuJoCo vs reference: the worst case per mode over the thesis protocol sets, both activations",
        "",
        "| mode (rig; integrator, timestep) | protocols | worst RMS of F_MTC difference | limit |",
        "|---|---|---|---|",
    ]
    for mode, err in worst.items():
        rig_name, setting = settings[mode]
        limit = 0.5 if mode == "isometric" else 1.0
        rows.append(f"| {mode} ({rig_name}; {setting}) | {len(hillmj.thesis_protocols(mode))} | {err:.4f} % F_max "
                    f"| {limit:g} % |")  # fmt: skip
    return rows


# the section docs/benchmarks.md shows (run.py); the per-case table is in mujoco.md
HEADLINE = "MuJoCo vs reference: the worst case"


def run() -> list[str]:
    muscle = hillmj.load_muscle("piglet_soleus", activation="start")
    rows = agreement_rows() + [
        "",
        "### MuJoCo accuracy vs timestep and integrator: RMS(F_MTC - reference) in % F_max "
        "(wall time per simulated second)",
        "",
        "| rig, protocol | integrator | " + " | ".join(f"h = {h:g} s" for h in TIMESTEPS) + " |",
        "|---|---|" + "---|" * len(TIMESTEPS),
    ]
    for rig_name, protocol in CASES:
        ref = hillmj.simulate(muscle, protocol)
        label = f"{rig_name}, {protocol.mode}"
        for integrator in INTEGRATORS:
            cells = [_cell(muscle, rig_name, protocol, integrator, h, ref) for h in TIMESTEPS]
            rows.append(f"| {label} | {integrator} | " + " | ".join(cells) + " |")
    return rows


if __name__ == "__main__":
    print("\n".join(run()))
