"""Sensitivity benchmark: forward sensitivities of one isometric cycle, and a full-model Sobol' analysis.

1. All 24 first-order sensitivities of the states and F_MTC over one isometric cycle
   (piglet soleus, Hatze Λ_start, l_MTC = l_ref = 6.155 cm, σ = 1 on [0.1, 1.1) s, t ∈ [0, 1.6] s,
   output every 1 ms), by the forward sensitivity equations and by central differences of the
   compiled reference simulation. Accuracy: the largest error of the normalised sensitivities
   S̃ = λ/max|F|·dF/dλ against a tight forward run (rtol 1e-12).
2. VBS/TSI of F_MTC(t) (161 times) over all 24 parameters in a ±10 % box on the same cycle,
   N = 1024 base samples, the thesis' design (2N(d+1) = 51 200 runs) and Saltelli's
   (N(d+2) = 26 624 runs), on the local worker processes (goal: < 60 s on 2 cores).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from timing import median_wall  # noqa: E402  (benchmarks/ is on the path, as run.py sets it)

import hillmj  # noqa: E402
from hillmj.sensitivity import global_sa as G  # noqa: E402
from hillmj.sensitivity.local import finite_difference_sensitivities, forward_sensitivities  # noqa: E402
from hillmj.sensitivity.sweep import default_workers  # noqa: E402
from hillmj.sensitivity.tables import chapter5_muscle, sensitivity_table  # noqa: E402


def _error(res, ref) -> float:
    scale = np.abs(ref.values["F_MTC"]).max()
    e = np.abs(res.sensitivity("F_MTC") - ref.sensitivity("F_MTC")) * np.abs(ref.parameter_values)[None, :] / scale
    return float(np.nanmax(e))


def run() -> list[str]:
    m = chapter5_muscle()
    protocol = hillmj.Isometric(l_mtc_rel=1.0)
    forward_sensitivities(m, protocol)  # compile
    ref = forward_sensitivities(m, protocol, rtol=1e-12)
    rows = ["### Sensitivity: all 24 first-order sensitivities over one isometric cycle (1 ms output)", ""]
    rows += [
        "| method | setting | wall time per cycle | max error of S̃ (vs forward, rtol 1e-12) |",
        "|---|---|---|---|",
    ]
    for rtol in (1e-6, 1e-8, 1e-10):
        r = forward_sensitivities(m, protocol, rtol=rtol)
        t = median_wall(lambda rtol=rtol: forward_sensitivities(m, protocol, rtol=rtol), 20)[0]
        rows.append(
            f"| forward sensitivity equations (compiled DOPRI5) | rtol {rtol:g} | {t * 1e3:.1f} ms | {_error(r, ref):.1e} |"
        )
    r = forward_sensitivities(m, protocol, sensitivity_error_control=False)
    t = median_wall(lambda: forward_sensitivities(m, protocol, sensitivity_error_control=False), 20)[0]
    rows.append(f"| forward, step control on the states only | rtol 1e-08 | {t * 1e3:.1f} ms | {_error(r, ref):.1e} |")
    for step, rtol in ((1e-5, 1e-10), (1e-5, 1e-12)):
        sim = __import__("hillmj.sensitivity.local", fromlist=["reference_simulator"]).reference_simulator(rtol)
        r = finite_difference_sensitivities(m, protocol, rel_step=step, simulator=sim)
        t = median_wall(lambda sim=sim, step=step: finite_difference_sensitivities(m, protocol, rel_step=step,
                                                                                    simulator=sim), 5)[0]  # fmt: skip
        rows.append(f"| central differences of hillmj.simulate (49 runs) | h {step:g}, rtol {rtol:g} | {t * 1e3:.1f} ms | "
                    f"{_error(r, ref):.1e} |")  # fmt: skip
    t = median_wall(lambda: sensitivity_table(m, "isometric"), 3)[0]
    rows += ["", f"Table 5.2 (10 lengths × 24 parameters, forward, rtol 1e-9): {t:.2f} s.", ""]

    workers = default_workers()
    problem = G.muscle_problem(m)
    times = tuple(np.round(np.linspace(0.0, 1.6, 161), 6))
    model = G.MuscleResponse(m, problem.names, protocol, times)
    rows += [f"### Sobol': F_MTC(t) at 161 times, {problem.dimension} parameters (±10 %), N = 1024, {workers} workers",
             "", "| design | model runs | wall time | runs/s |", "|---|---|---|---|"]  # fmt: skip
    for scheme in ("thesis", "saltelli"):
        t0 = time.perf_counter()
        res, design, _ = G.sobol_analysis(model, problem, 1024, seed=0, scheme=scheme, workers=workers, chunk_size=512)
        wall = time.perf_counter() - t0
        rows.append(f"| {scheme} | {design.n_evaluations} | {wall:.1f} s | {design.n_evaluations / wall:.0f} |")
    top = np.argsort(-res.total[:, 20])[:4]
    rows += ["", "Largest TSI at t = 0.2 s (Saltelli run): "
             + ", ".join(f"{problem.names[i]} {res.total[i, 20]:.2f}" for i in top) + "."]  # fmt: skip
    return rows


if __name__ == "__main__":
    print("\n".join(run()))
