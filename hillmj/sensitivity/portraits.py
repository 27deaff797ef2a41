"""Chapter 5.2: phase portraits of the four contraction modes (Figs 5.6-5.9) and Table 5.1.

The trajectories of a mode's protocol set projected onto (l_MTC/l_ref, F_MTC) (Fig 5.6),
(v_CE, F_MTC) (Fig 5.7), (l_SEE/l_ref, F_MTC) (Fig 5.8) and (F_MTC, F_SDE) (Fig 5.9), with the
reference curves of the thesis: the MTC's passive (σ = 0) and active (σ = 1) equilibrium
force over l_MTC; the force-velocity relation at l_CE = l_CE,opt and q = 1; F_SEE(l_SEE); and
the damping force at l_CE,opt and v_CE = v_max, -d_SE,max((1-R_SE)F/F_max + R_SE)·v_max.

Table 5.1 measures how sharply a mode traces the SEE characteristic by F_MTC - F_SEE = F_SDE:
its maximum |F_SDE| over all runs and time, and the time-averaged (1/T)∫|F_SDE|dt averaged
over the runs (the thesis does not say how it pooled its runs).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import kernels as K
from ..equilibrium import NoEquilibriumError, find_equilibrium
from ..forces import mtc_forces
from ..params import Muscle
from ..protocols import Protocol
from ..simulate import SimulationResult, simulate
from .tables import MODES, chapter5_muscle, chapter5_protocols

__all__ = ["PortraitSet", "chapter5_simulations", "reference_curves", "damping_deviation", "PORTRAITS"]

PORTRAITS = ("force_length", "force_velocity", "force_see", "sde")
"""Figs 5.6, 5.7, 5.8, 5.9."""


@dataclass(frozen=True, eq=False)
class PortraitSet:
    """The simulations of one mode's protocol set."""

    mode: str
    results: tuple[SimulationResult, ...]
    labels: tuple[str, ...]


def _label(p: Protocol) -> str:
    if p.mode == "isometric":
        return f"{p.l_mtc_rel:.2f}"
    if p.mode == "isotonic":
        return f"{p.load:g} N"
    return f"{p.mass * 1000:g} g"


def chapter5_simulations(
    muscle: Muscle | None = None, modes: Sequence[str] = MODES, *, dt: float = 1e-3
) -> dict[str, PortraitSet]:
    """The protocol sets of Tables 5.2-5.5 simulated with the Ch 5 muscle."""
    m = chapter5_muscle() if muscle is None else muscle
    out = {}
    for mode in modes:
        protos = chapter5_protocols(mode)
        out[mode] = PortraitSet(mode, tuple(simulate(m, p, dt=dt) for p in protos), tuple(_label(p) for p in protos))
    return out


def reference_curves(muscle: Muscle, kind: str, n: int = 200) -> dict[str, np.ndarray]:
    """The reference curve of a portrait (``x``, ``y`` and for force-length two curves)."""
    if kind not in PORTRAITS:
        raise ValueError(f"kind = {kind!r} is invalid: expected one of {', '.join(PORTRAITS)}")
    ce = muscle.ce
    if kind == "force_length":
        rel = np.linspace(0.8, 1.15, n)
        passive, active = np.full(n, np.nan), np.full(n, np.nan)
        for i, r in enumerate(rel):
            try:
                passive[i] = find_equilibrium(muscle, r * muscle.l_mtc_ref, 0.0).f_mtc
                active[i] = find_equilibrium(muscle, r * muscle.l_mtc_ref, 1.0).f_mtc
            except NoEquilibriumError:
                continue
        return {"x": rel, "passive": passive, "active": active}
    if kind == "force_velocity":
        p, _, _ = K.pack(muscle)
        v_max = ce.l_ce_opt * ce.b_rel0 / ce.a_rel0  # at q = 1, l_CE = l_CE,opt: b_rel/a_rel = b_rel0/a_rel0
        v = np.linspace(-v_max, 0.5 * v_max, n)
        return {"x": v, "y": np.array([K.ce_force(ce.l_ce_opt, vi, 1.0, p) for vi in v])}
    if kind == "force_see":
        l_see = np.linspace(0.95, 1.2, n) * muscle.see.l_see0
        f = mtc_forces(muscle, ce.l_ce_opt, ce.l_ce_opt + l_see, 0.0, 1.0).F_SEE
        return {"x": l_see / muscle.l_mtc_ref, "y": f}
    f = np.linspace(0.0, ce.f_max, n)
    v_max = ce.l_ce_opt * ce.b_rel0 / ce.a_rel0
    r_se = muscle.sde.r_se
    return {"x": f, "y": -muscle.d_se_max * ((1 - r_se) * f / ce.f_max + r_se) * v_max}


def damping_deviation(sets: dict[str, PortraitSet]) -> dict[str, tuple[float, float]]:
    """Table 5.1: mode -> (max |F_SDE| over runs and time, mean over runs of (1/T)∫|F_SDE|dt) [N]."""
    out = {}
    for mode, s in sets.items():
        peak = max(float(np.max(np.abs(r.F_SDE))) for r in s.results)
        mean = float(np.mean([np.trapezoid(np.abs(r.F_SDE), r.t) / (r.t[-1] - r.t[0]) for r in s.results]))
        out[mode] = (peak, mean)
    return out
