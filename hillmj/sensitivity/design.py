"""Chapter 4.3.4: an isometric experiment designed to reveal the eccentric slope ratio S_e.

The stimulation is a rectangle wave σ_R(t) = a_R·sgn(sin(2π f_R t)) + d_R (clipped to [0, 1]),
at a fixed MTC length; the design maximises a norm of the relative sensitivity
S̃_Se(t) = S_e/F_MTC·dF_MTC/dS_e over t ∈ [0, 1.6] s. The norms, stated because the thesis'
values depend on them (MODEL.md §4J):

* ``linf``: max_t |S̃_Se(t)|;
* ``l2``: the continuous (∫ S̃_Se² dt)^½ (trapezoidal rule on the sample grid) — bounded by
  L∞·√1.6, so the thesis' 0.76 next to an L∞ of 0.117 cannot be a continuous L2 norm;
* ``l2_discrete``: the vector norm (Σ_k S̃_Se(t_k)²)^½ over the samples (1601 at 1 ms), which
  is what the thesis' 0.76 must be (it scales with the sampling rate).

sgn(0) is undefined at t = 0: the experiment starts from the equilibrium at σ = d_R (the
wave's mean, sgn(0) := 0) unless ``start="passive"``; the wave itself begins with a_R + d_R.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..equilibrium import find_equilibrium
from ..params import Muscle
from ..protocols import Isometric
from ..stimulation import Stimulation
from .local import forward_sensitivities
from .sweep import run_sweep

__all__ = ["rectangle_wave", "SeNorms", "se_norms", "SeDesignModel", "DesignSearch", "se_design_search"]


def rectangle_wave(amplitude: float, frequency: float, mean: float, t_span=(0.0, 1.6)) -> Stimulation:
    """σ_R(t) = a·sgn(sin(2πft)) + d, clipped to [0, 1], as a piecewise-constant signal."""
    if not (np.isfinite(frequency) and frequency > 0):
        raise ValueError(f"frequency = {frequency!r} is invalid: expected a positive frequency in Hz")
    if not (0 <= amplitude <= 1 and 0 <= mean <= 1):
        raise ValueError(f"amplitude = {amplitude!r}, mean = {mean!r} are invalid: expected values in [0, 1]")
    half = 0.5 / frequency
    k = np.arange(1, int(np.ceil((t_span[1] - t_span[0]) / half)) + 1)
    times = t_span[0] + k * half
    times = times[times < t_span[1]]
    levels = np.where(np.arange(times.size + 1) % 2 == 0, mean + amplitude, mean - amplitude)
    return Stimulation.piecewise_constant(times, np.clip(levels, 0.0, 1.0))


@dataclass(frozen=True)
class SeNorms:
    """Norms of S̃_Se(t) of one experiment."""

    amplitude: float
    frequency: float
    mean: float
    l_mtc_rel: float
    linf: float
    l2: float
    l2_discrete: float
    n_samples: int


def _norms(s: np.ndarray, t: np.ndarray) -> tuple[float, float, float]:
    s = np.nan_to_num(s)
    return float(np.max(np.abs(s))), float(np.sqrt(np.trapezoid(s**2, t))), float(np.sqrt(np.sum(s**2)))


def se_norms(
    muscle: Muscle,
    stimulation: Stimulation,
    l_mtc_rel: float,
    *,
    start: str = "stimulation",
    start_sigma: float | None = None,
    dt: float = 1e-3,
    t_span=(0.0, 1.6),
    rtol: float = 1e-9,
    parameter: str = "s_e",
    label: tuple[float, float, float] = (np.nan, np.nan, np.nan),
) -> SeNorms:
    """L∞, continuous L2 and discrete L2 norms of S̃_λ(t) (default λ = S_e) of an isometric run.

    ``start``: ``"stimulation"`` (the equilibrium at ``start_sigma``, default σ(t0)),
    or ``"passive"`` (the σ = 0 equilibrium).
    """
    if start not in ("stimulation", "passive"):
        raise ValueError(f"start = {start!r} is invalid: expected 'stimulation' or 'passive'")
    protocol = Isometric(l_mtc_rel=l_mtc_rel, stimulation=stimulation, t_span=t_span)
    sigma0 = 0.0 if start == "passive" else float(stimulation(t_span[0]) if start_sigma is None else start_sigma)
    eq = find_equilibrium(muscle, protocol.initial_length(muscle), sigma0)
    if sigma0 == float(stimulation(t_span[0])):
        res = forward_sensitivities(muscle, protocol, [parameter], dt=dt, rtol=rtol)
    else:  # start from another equilibrium than σ(t0)'s: a fixed state, at rest for these parameters
        res = forward_sensitivities(
            muscle, protocol, [parameter], dt=dt, rtol=rtol, initial="fixed",
            initial_state=(eq.q, eq.l_ce, eq.l_mtc, 0.0),
        )  # fmt: skip
    linf, l2, l2d = _norms(res.normalised("F_MTC")[:, 0], res.t)
    return SeNorms(*label, l_mtc_rel, linf, l2, l2d, int(res.t.size))


@dataclass(frozen=True, eq=False)
class SeDesignModel:
    """Rows (amplitude, frequency [Hz], mean, l_MTC/l_ref) -> (L∞, L2, discrete L2) of S̃_Se
    (picklable for :func:`~hillmj.sensitivity.sweep.run_sweep`)."""

    muscle: Muscle
    dt: float = 1e-3
    t_span: tuple[float, float] = (0.0, 1.6)
    start: str = "stimulation"

    def __call__(self, x: np.ndarray) -> np.ndarray:
        out = np.full((np.asarray(x).shape[0], 3), np.nan)
        for i, (a, f, d, rel) in enumerate(np.asarray(x, dtype=float)):
            try:
                stim = rectangle_wave(a, f, d, self.t_span)
                # sgn(0) := 0: rest at the mean level d before the wave starts
                n = se_norms(self.muscle, stim, rel, start=self.start, start_sigma=d, dt=self.dt, t_span=self.t_span)
            except (ValueError, FloatingPointError, RuntimeError):
                continue
            out[i] = (n.linf, n.l2, n.l2_discrete)
        return out


@dataclass(frozen=True, eq=False)
class DesignSearch:
    """A grid search over rectangle waves (§4.3.4).

    Attributes:
        points: rows (amplitude, frequency, mean, l_mtc_rel).
        norms: rows (L∞, L2, discrete L2) of S̃_Se.
        best_linf, best_l2: the designs with the largest L∞ and, among those within 1 % of it,
            the largest discrete L2 (the thesis' two-step choice), as :class:`SeNorms`.
        reference: the norms of the conventional pulse σ̄ at each length.
    """

    points: np.ndarray
    norms: np.ndarray
    best_linf: SeNorms
    best_l2: SeNorms
    reference: tuple[SeNorms, ...]
    n_samples: int

    def as_columns(self) -> dict:
        return {
            "amplitude": self.points[:, 0],
            "frequency_hz": self.points[:, 1],
            "mean": self.points[:, 2],
            "l_mtc_rel": self.points[:, 3],
            "linf": self.norms[:, 0],
            "l2": self.norms[:, 1],
            "l2_discrete": self.norms[:, 2],
        }


def se_design_search(
    muscle: Muscle,
    *,
    amplitudes: Sequence[float] = (0.05, 0.1, 0.2, 0.3, 0.4),
    frequencies: Sequence[float] = (1.0, 2.0, 4.0, 6.0, 10.0),
    means: Sequence[float] = (0.1, 0.2, 0.3, 0.5, 0.7),
    lengths: Sequence[float] = (0.85, 0.94, 1.03, 1.1),
    dt: float = 1e-3,
    workers: int | None = None,
    scheduler=None,
    store=None,
    progress: bool = False,
) -> DesignSearch:
    """Search rectangle waves for the largest S_e sensitivity (L∞ first, then discrete L2)."""
    grid = np.array(
        [(a, f, d, r) for a in amplitudes for f in frequencies for d in means for r in lengths], dtype=float
    )
    if grid.size == 0:
        raise ValueError("empty design grid: give at least one amplitude, frequency, mean and length")
    model = SeDesignModel(muscle, dt=dt)
    norms = run_sweep(model, grid, chunk_size=8, workers=workers, scheduler=scheduler, store=store,
                      progress=progress, description="S_e designs")  # fmt: skip
    ok = np.isfinite(norms[:, 0])
    if not ok.any():
        raise RuntimeError("no design point could be evaluated")
    i_inf = int(np.nanargmax(norms[:, 0]))
    near = np.flatnonzero(ok & (norms[:, 0] >= 0.99 * norms[i_inf, 0]))
    i_l2 = int(near[np.argmax(norms[near, 2])])
    n_samples = int(round((0.0 + 1.6) / dt)) + 1

    def pack(i: int) -> SeNorms:
        a, f, d, r = grid[i]
        return SeNorms(a, f, d, r, *norms[i], n_samples)

    pulse = Stimulation.pulse(0.1, 1.1)
    reference = tuple(se_norms(muscle, pulse, r, start="passive", dt=dt, label=(1.0, np.nan, np.nan)) for r in lengths)
    return DesignSearch(grid, norms, pack(i_inf), pack(i_l2), reference, n_samples)
