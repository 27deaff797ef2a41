"""Core benchmark: one isometric cycle, hillmj vs a straightforward solve_ivp + plain-Python RHS.

The cycle: t in [0, 1.6] s, σ = 1 on [0.1, 1.1) s, piglet soleus with Hatze (start) activation,
l_MTC = l_ref, output at 500 Hz (the data rate of the thesis' recordings). Accuracy is the
maximum force error over the cycle relative to the peak force, against a tight hillmj
reference (rtol 1e-13). The baseline is tests/independent_model.py (plain Python, written
from MODEL.md) integrated by scipy's solve_ivp (RK45), piece by piece between the switches.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import independent_model as IM  # noqa: E402
from timing import median_wall  # noqa: E402

import hillmj  # noqa: E402
from hillmj.protocols import ISOMETRIC_LENGTHS  # noqa: E402


def run() -> list[str]:
    m = hillmj.load_muscle("piglet_soleus", activation="start")
    dt = 2e-3
    hillmj.simulate(m, "isometric", dt=dt)  # compile
    ref = hillmj.simulate(m, "isometric", rtol=1e-13, dt=dt)
    peak = np.abs(ref.F_MTC).max()
    rows = []

    def err(f):
        return float(np.abs(f - ref.F_MTC).max() / peak)

    res = {}
    for rtol in (1e-8,):
        r = hillmj.simulate(m, "isometric", rtol=rtol, dt=dt)
        t = median_wall(lambda rtol=rtol: hillmj.simulate(m, "isometric", rtol=rtol, dt=dt), 200)[0]
        res[("hillmj", rtol)] = (t, err(r.F_MTC))
    P = IM.params_of(m)
    for rtol in (1e-6, 1e-9):
        _, F = IM.isometric(P, m.l_mtc_ref, ref.t, rtol=rtol, atol=rtol * 1e-3, q_start=m.activation.q0 + 1e-12)
        t = median_wall(
            lambda rtol=rtol: IM.isometric(
                P, m.l_mtc_ref, ref.t, rtol=rtol, atol=rtol * 1e-3, q_start=m.activation.q0 + 1e-12
            ),
            7,
        )[0]
        res[("solve_ivp", rtol)] = (t, err(F))
    ours_t, ours_e = res[("hillmj", 1e-8)]
    rows.append("### Core: one isometric cycle (t ∈ [0, 1.6] s, σ = 1 on [0.1, 1.1) s, 500 Hz output)")
    rows.append("")
    rows.append("| implementation | rtol | wall time per cycle | max force error / peak | speed-up of hillmj |")
    rows.append("|---|---|---|---|---|")
    for (name, rtol), (t, e) in res.items():
        label = "hillmj (numba DOPRI5, events)" if name == "hillmj" else "solve_ivp RK45 + plain-Python RHS"
        rows.append(f"| {label} | {rtol:g} | {t * 1e3:.3f} ms | {e:.2e} | {t / ours_t:.0f}× |")
    # batch of the ten thesis lengths
    protos = [hillmj.Isometric(l_mtc_rel=r) for r in ISOMETRIC_LENGTHS]
    tb = median_wall(lambda: [hillmj.simulate(m, p, dt=dt) for p in protos], 20)[0]
    rows.append("")
    rows.append(
        f"Batch of the ten thesis lengths (0.85-1.10 l_ref), sequential: {tb * 1e3:.2f} ms ({tb / 10 * 1e3:.3f} ms per cycle)."
    )
    base_e = res[("solve_ivp", 1e-9)][1]
    rows.append(
        f"The baseline at rtol 1e-9 does not reach 1e-6 (its error {base_e:.1e} comes from the non-Lipschitz "
        "onset of Hatze's compact ODE at q0, which hillmj integrates in u = (q-q0)^(1/ν)); the speed-up is "
        f"quoted against that run: **{res[('solve_ivp', 1e-9)][0] / ours_t:.0f}×**."
    )
    return rows


if __name__ == "__main__":
    print("\n".join(run()))
