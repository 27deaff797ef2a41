"""Electro-mechanical equilibria of the isometric MTC (thesis §2.3.2, Eq 2.13, MODEL.md §3).

At constant stimulation σ and fixed l_MTC (dl_MTC/dt = 0) the CE is at rest exactly where
Φ(l_CE) = F_SEE(l_MTC - l_CE) - F_PEE(l_CE) - F_max q*(l_CE, σ) F_isom(l_CE) = 0, with q* the
steady-state activity (constant for Zajac, l_CE-dependent for Hatze). Φ > 0 as l_CE -> 0+
(when l_MTC > l_SEE,0) and Φ < 0 from l_CE = l_MTC - l_SEE,0 on (slack SEE), so a root exists;
for the reference set it is unique (Φ strictly decreasing). Other sets can have three roots
(thesis Remark 2.3.2), so the solver scans for every sign change, refines each with Brent's
method and classifies it: a root where Φ falls is stable, where it rises unstable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels as K
from .params import Muscle

__all__ = ["Equilibrium", "NoEquilibriumError", "find_equilibrium", "equilibrium_residual", "steady_activation"]


class NoEquilibriumError(ValueError):
    """Raised when Φ(l_CE) has no root: the CE would creep without bound."""


@dataclass(frozen=True)
class Equilibrium:
    """An isometric electro-mechanical equilibrium.

    Attributes:
        l_ce: equilibrium CE length [m].
        l_mtc: MTC length [m].
        sigma: stimulation [-].
        q: steady-state activity q*(l_CE, σ) [-].
        activation_state: the integrated activation variable at rest: q* (Zajac),
            u* = (q*-q0)^(1/ν) (Hatze compact) or γ* = σ (Hatze gamma form).
        f_mtc: MTC force F_SEE = F_PEE + F_max q* F_isom at the equilibrium [N].
        stable: whether Φ decreases through the root (stable) or increases (unstable).
        roots: all roots of Φ found on (0, l_MTC - l_SEE,0], ascending [m].
        stable_roots: flags for ``roots``.
    """

    l_ce: float
    l_mtc: float
    sigma: float
    q: float
    activation_state: float
    f_mtc: float
    stable: bool
    roots: tuple[float, ...]
    stable_roots: tuple[bool, ...]

    @property
    def state(self) -> np.ndarray:
        """State vector (a, l_CE, l_MTC, v_MTC) at rest."""
        return np.array([self.activation_state, self.l_ce, self.l_mtc, 0.0])


def steady_activation(muscle: Muscle, sigma: float, l_ce: float) -> tuple[float, float]:
    """(activation state*, q*) at constant σ and CE length l_ce (Eq 2.3, 2.6); the activation's alone,
    so for either tendon form."""
    p, kind, a = K.pack(muscle, rigid=True)
    s, q = K.steady_activation(float(sigma), float(l_ce), p[K.L_OPT], kind, a)
    return float(s), float(q)


def equilibrium_residual(muscle: Muscle, l_ce, l_mtc: float, sigma: float) -> np.ndarray:
    """Φ(l_CE) of Eq 2.13 at an array of CE lengths [N]."""
    p, kind, a = K.pack(muscle)
    l_ce = np.atleast_1d(np.asarray(l_ce, dtype=float))
    out = np.empty_like(l_ce)
    K.equilibrium_residuals(l_ce, float(l_mtc), float(sigma), p, kind, a, out)
    return out


def find_equilibrium(
    muscle: Muscle,
    l_mtc: float,
    sigma: float = 0.0,
    *,
    n_scan: int = 4096,
    select: str | int = "stable",
    xtol: float = 1e-15,
) -> Equilibrium:
    """The electro-mechanical equilibrium at MTC length ``l_mtc`` and stimulation ``sigma``.

    Φ is first sampled on 129 points of (0, l_MTC - l_SEE,0]; if the samples fall strictly
    the root is unique and refined by Brent's method. Otherwise Φ is scanned on ``n_scan``
    points and every sign change is refined and classified.

    Args:
        muscle: the muscle.
        l_mtc: MTC length [m].
        sigma: constant stimulation in [0, 1].
        n_scan: grid points of the full sign-change scan when Φ is not monotone.
        select: ``"stable"`` (the unique stable root; error if there are several),
            ``"lowest"``/``"highest"`` stable root, or an index into all roots.
        xtol: absolute tolerance of the root [m].

    Raises:
        NoEquilibriumError: if l_MTC <= l_SEE,0 (no root; the CE creeps shorter) or no sign
            change is found.
        ValueError: for σ outside [0, 1], a non-finite l_MTC, or several stable roots with
            ``select="stable"``.
    """
    if not np.isfinite(l_mtc) or l_mtc <= 0:
        raise ValueError(f"l_mtc = {l_mtc!r} is invalid: expected a positive MTC length in m")
    if not (np.isfinite(sigma) and 0.0 <= sigma <= 1.0):
        raise ValueError(f"sigma = {sigma!r} is invalid: expected a stimulation in [0, 1]")
    p, kind, a = K.pack(muscle)
    l_opt = p[K.L_OPT]
    l_see0 = muscle.see.l_see0
    hi = l_mtc - l_see0
    if hi <= 0.0:
        raise NoEquilibriumError(
            f"no equilibrium at l_mtc = {l_mtc:.6g} m: it does not exceed the SEE slack length "
            f"l_see0 = {l_see0:.6g} m, so Phi < 0 for every l_CE and the CE creeps shorter"
        )
    pole = l_opt * a[K.L_RHO] if kind != K.ZAJAC else np.inf
    capped = sigma > 0.0 and hi >= pole
    if capped:
        # q*(l_CE) is undefined at and beyond the pole of Hatze's ρ(l_rel)
        hi = pole * (1.0 - 1e-9)
    lo = hi * 1e-6
    l_mtc, sigma = float(l_mtc), float(sigma)
    if K.equilibrium_residual(lo, l_mtc, sigma, p, kind, a) <= 0.0:
        raise NoEquilibriumError(
            f"no equilibrium at l_mtc = {l_mtc:.6g} m, sigma = {sigma:g}: Phi(l_CE) <= 0 already at l_CE = {lo:.3g} m"
        )
    roots = np.empty(64)
    flags = np.zeros(64, dtype=np.bool_)
    coarse = np.linspace(lo, hi, 129)
    grid = (
        coarse if K.residuals_monotone(coarse, l_mtc, sigma, p, kind, a) else np.linspace(lo, hi, max(int(n_scan), 129))
    )
    count = int(K.equilibrium_roots(grid, l_mtc, sigma, p, kind, a, float(xtol), roots, flags))
    if count == 0:
        extra = (
            f"; the search stopped at the pole of Hatze's rho, l_CE = l_rho l_CE,opt = {pole:.6g} m" if capped else ""
        )
        raise NoEquilibriumError(f"no sign change of Phi found at l_mtc = {l_mtc:.6g} m, sigma = {sigma:g}{extra}")
    count = min(count, roots.shape[0])
    found = [float(r) for r in roots[:count]]
    stable = [bool(s) for s in flags[:count]]
    stable_idx = [i for i, s in enumerate(stable) if s]
    if isinstance(select, (int, np.integer)) and not isinstance(select, bool):
        if not -count <= int(select) < count:
            raise ValueError(f"select = {select} is out of range for {count} roots {found}")
        idx = int(select)
    elif select == "stable":
        if len(stable_idx) != 1:
            raise ValueError(
                f"{len(stable_idx)} stable equilibria at l_mtc = {l_mtc:.6g} m, sigma = {sigma:g}: "
                f"l_CE = {[found[i] for i in stable_idx]} m; pass select='lowest', 'highest' or an index"
            )
        idx = stable_idx[0]
    elif select in ("lowest", "highest"):
        if not stable_idx:
            raise NoEquilibriumError(
                f"no stable equilibrium at l_mtc = {l_mtc:.6g} m, sigma = {sigma:g}: roots {found}"
            )
        idx = stable_idx[0] if select == "lowest" else stable_idx[-1]
    else:
        raise ValueError(f"select = {select!r} is invalid: expected 'stable', 'lowest', 'highest' or an index")
    l_ce = found[idx]
    state, q = K.steady_activation(sigma, l_ce, l_opt, kind, a)
    f_mtc = K.force_law(l_ce, l_mtc, 0.0, q, p)[0]
    return Equilibrium(
        l_ce=l_ce,
        l_mtc=l_mtc,
        sigma=sigma,
        q=float(q),
        activation_state=float(state),
        f_mtc=float(f_mtc),
        stable=stable[idx],
        roots=tuple(found),
        stable_roots=tuple(stable),
    )
