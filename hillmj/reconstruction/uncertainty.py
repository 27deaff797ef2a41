"""How well a recording determines σ: a band around σ*(t) and the segments it leaves open.

The regularised problem J(σ) = ½Σ w_i W (y_i - ȳ_i)² + R(σ) (Eq 7.18, R = α/2 Σ w σ² or the
total variation of :class:`hillmj.control.ocp.TrackingProblem`) is a posterior in disguise:
with white measurement noise of standard deviation s on a grid of step h,
exp(-J/(h W s²)) is the likelihood of the recording times the prior exp(-R/(h W s²)). Its
Laplace approximation at σ* is Gaussian with covariance

    Σ = h W s² (Sᵀ diag(wW) S + ∇²R)⁻¹,          S = ∂y/∂σ (the sensitivity matrix),

with the Gauss-Newton Hessian of J (S from one tangent sweep per sample of the discrete
adjoint system of :mod:`hillmj.reconstruction.muscle_ocp`, so S is the exact derivative of
the discretised model) and s the noise estimate of the recording.

Single samples of σ are not determined by a force: activation low-pass filters σ over tens of
milliseconds, so at 500 Hz the marginal of one sample is the prior's (±0.94 on the bundled
recordings, i.e. anything in [0, 1]). What the data determine is σ averaged over a window of
the muscle's time resolution. The band is therefore that of the running mean of σ over
``window_s`` (default 20 ms): for each t the 90 % interval mean ± z·sd of the window mean of σ*
around t, clipped to the bounds [0, 1] (they hold σ, and the clipped interval holds ≥ 90 % of
the truncated posterior). :func:`band_coverage` is the frequency with which a true σ's window
mean lies inside; ``benchmarks/bench_uncertainty.py`` measures it over seeded synthetic
recordings (docs/control.md).

Where the band is wider than ±``tolerance`` the recording does not determine σ to that
tolerance at this resolution (Hatze's saturation at long lengths, the relaxation tail where σ
has little effect on the force): :meth:`SigmaBand.unidentified_segments` lists those stretches
with the σ interval that fits the data there.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import norm

from ..control.ocp import TrackingProblem, tangent_sweep

__all__ = [
    "SigmaBand",
    "Segment",
    "sigma_band",
    "sensitivity_matrix",
    "band_coverage",
    "window_matrix",
    "window_means",
    "BAND_LEVEL",
    "BAND_MARGIN_S",
    "BAND_WINDOW_S",
    "IDENTIFIED_HALF_WIDTH",
    "MAX_BAND_SAMPLES",
]

BAND_LEVEL = 0.90
"""Probability of the band (the issue's nominal 90 %)."""

BAND_WINDOW_S = 0.02
"""Window [s] of the running mean the band is for: about the rise time of Hatze's and Zajac's
activation (docs/control.md shows the band's width for 4-40 ms)."""

IDENTIFIED_HALF_WIDTH = 0.1
"""σ counts as determined by the recording where the band is at most ± this wide."""

MAX_BAND_SAMPLES = 4000
"""Largest grid the band is computed on in one piece: S, H and its factor are dense, (N+1)²
numbers each (0.13 GB at this size), and the factorisation is O(N³) (seconds at this size).
A longer grid is done in overlapping pieces of 4 × :data:`BAND_MARGIN_S` (each keeps its middle
half), which bounds the memory and makes the cost linear in the duration."""

BAND_MARGIN_S = 0.3
"""Margin [s] each piece of a long recording's band extends beyond the part it keeps: σ acts
on the force for about this long (activation and CE relaxation, 0.1-0.3 s), so the posterior of
σ's running mean hardly depends on data or σ farther away (tests/test_uncertainty.py compares
pieces with the dense band)."""


@dataclass(frozen=True)
class Segment:
    """A stretch [t_start, t_end] [s] where σ is not determined to ± the tolerance: σ* averages
    ``sigma_mean`` there and σ anywhere in [``sigma_low``, ``sigma_high``] fits the data (the
    band's median bounds over the stretch: its ends, where σ switches, are narrower)."""

    t_start: float
    t_end: float
    sigma_mean: float
    sigma_low: float
    sigma_high: float

    def as_dict(self) -> dict:
        return {k: float(getattr(self, k)) for k in ("t_start", "t_end", "sigma_mean", "sigma_low", "sigma_high")}


@dataclass(frozen=True, eq=False)
class SigmaBand:
    """The band of a reconstruction (see the module docstring).

    Attributes:
        t: grid [s].
        mean: running mean of σ* over the window.
        sd: posterior standard deviation of that mean (before clipping).
        lower, upper: the band, clipped to the problem's bounds ([0, 1]).
        level: its probability (0.9).
        window_s: the window [s].
        noise_std: the noise standard deviation s it assumes (output units).
        tolerance: half-width up to which σ counts as determined.
    """

    t: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    level: float
    window_s: float
    noise_std: float
    tolerance: float
    chunk_s: float = 0.0
    grid_t: np.ndarray | None = None
    samples: np.ndarray | None = None

    def at(self, samples: np.ndarray) -> SigmaBand:
        """The band at the grid nodes ``samples`` (a recording's samples within the internal
        grid); :meth:`contains` then still averages σ over the grid."""
        samples = np.asarray(samples)
        if samples.shape[0] == self.t.shape[0]:
            return self
        pick = {k: getattr(self, k)[samples] for k in ("t", "mean", "sd", "lower", "upper")}
        return dataclasses.replace(self, **pick, grid_t=self.t, samples=samples)

    @property
    def half_width(self) -> np.ndarray:
        return 0.5 * (self.upper - self.lower)

    @property
    def identified(self) -> np.ndarray:
        """Samples where the band is at most ± ``tolerance`` wide."""
        return self.half_width <= self.tolerance

    def unidentified_segments(self, min_duration: float | None = None) -> list[Segment]:
        """Contiguous stretches of undetermined σ lasting at least ``min_duration`` [s]
        (default: the window)."""
        min_duration = self.window_s if min_duration is None else float(min_duration)
        bad = ~self.identified
        out = []
        i, n = 0, bad.shape[0]
        while i < n:
            if not bad[i]:
                i += 1
                continue
            j = i
            while j + 1 < n and bad[j + 1]:
                j += 1
            if self.t[j] - self.t[i] >= min_duration:
                sl = slice(i, j + 1)
                out.append(Segment(float(self.t[i]), float(self.t[j]), float(np.mean(self.mean[sl])),
                                   float(np.median(self.lower[sl])), float(np.median(self.upper[sl]))))  # fmt: skip
            i = j + 1
        return out

    def contains(self, sigma: np.ndarray) -> np.ndarray:
        """Whether the window mean of ``sigma`` (e.g. the true σ) lies in the band, per sample.
        ``sigma`` is given at the band's times or, for a band :meth:`at` samples, on the grid
        (samples are interpolated linearly onto it, as σ is between nodes)."""
        sigma = np.asarray(sigma, dtype=float)
        if self.grid_t is None:
            m = window_means(self.t, self.window_s, sigma)
        else:
            g = sigma if sigma.shape[0] == self.grid_t.shape[0] else np.interp(self.grid_t, self.t, sigma)
            m = window_means(self.grid_t, self.window_s, g)[self.samples]
        tol = 1e-12
        return (m >= self.lower - tol) & (m <= self.upper + tol)

    def summary(self) -> dict:
        """JSON-ready: level, window, the share of the record where σ is determined, segments."""
        return {
            "level": self.level,
            "window_s": self.window_s,
            "noise_std": self.noise_std,
            "tolerance": self.tolerance,
            "median_half_width": float(np.median(self.half_width)),
            "piece_s": round(self.chunk_s, 6) or None,
            "fraction_identified": float(np.mean(self.identified)),
            "unidentified_segments": [s.as_dict() for s in self.unidentified_segments()],
        }


def _window_ends(t: np.ndarray, window_s: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    lo = np.searchsorted(t, t - 0.5 * window_s - 1e-12, side="left")
    hi = np.searchsorted(t, t + 0.5 * window_s + 1e-12, side="right")
    return lo, hi


def window_means(t: np.ndarray, window_s: float, x: np.ndarray) -> np.ndarray:
    """:func:`window_matrix` ``@ x`` without the matrix (a long recording's would not fit)."""
    lo, hi = _window_ends(t, window_s)
    cs = np.concatenate([[0.0], np.cumsum(np.asarray(x, dtype=float))])
    return (cs[hi] - cs[lo]) / (hi - lo)


def window_matrix(t: np.ndarray, window_s: float) -> np.ndarray:
    """L with (Lσ)_i the mean of the samples of σ within ±window/2 of t_i (fewer at the ends)."""
    lo, hi = _window_ends(t, window_s)
    L = np.zeros((t.shape[0], t.shape[0]))
    for i, (a, b) in enumerate(zip(lo, hi)):
        L[i, a:b] = 1.0 / (b - a)
    return L


def sensitivity_matrix(system, buffers) -> np.ndarray:
    """S_ij = ∂y_i/∂σ_j (N+1, N+1) of a single-output, single-control system linearised at
    ``buffers`` (:meth:`linearise`), column by column with the tangent sweep."""
    return _sensitivity_block(buffers, 0, system.t.shape[0])


def _sensitivity_block(buffers, lo: int, hi: int) -> np.ndarray:
    """S restricted to nodes lo..hi-1, from a start at x_lo held fixed: the sweep buffers
    (X, Y, Φ, Γ_a, Γ_b, C, D) of :mod:`hillmj.control.ocp` sliced to the piece."""
    _, _, PHI, GA, GB, OC, OD = buffers
    sub = [
        np.ascontiguousarray(a[lo:end]) for a, end in ((PHI, hi - 1), (GA, hi - 1), (GB, hi - 1), (OC, hi), (OD, hi))
    ]
    n = hi - lo
    S = np.empty((n, n))
    e = np.zeros((n, 1))
    dY = np.empty((n, OC.shape[1]))
    for j in range(n):
        e[j, 0] = 1.0
        tangent_sweep(*sub, e, dY)
        S[:, j] = dY[:, 0]
        e[j, 0] = 0.0
    return S


def sigma_band(
    problem: TrackingProblem,
    sigma: np.ndarray,
    noise_std: float,
    *,
    level: float = BAND_LEVEL,
    window_s: float = BAND_WINDOW_S,
    tolerance: float = IDENTIFIED_HALF_WIDTH,
) -> SigmaBand:
    """The band of σ* = ``sigma`` for the regularised problem ``problem`` (module docstring).

    Args:
        problem: the problem σ* solves (its system, target, α, β, output weight).
        sigma: σ* on the grid.
        noise_std: s, the recording's noise standard deviation in output units (> 0).
        level: probability of the band, in (0, 1).
        window_s: window of the running mean [s], >= 0 (0: single samples).
        tolerance: half-width up to which σ counts as determined, > 0.

    Raises:
        ValueError: a bad argument (named), a single-control/single-output system was not
            given, or the grid is too fine for pieces of :data:`MAX_BAND_SAMPLES` nodes.
    """
    if not (0.0 < level < 1.0):
        raise ValueError(f"level = {level!r} is invalid: expected a probability in (0, 1)")
    if not (math.isfinite(window_s) and window_s >= 0.0):
        raise ValueError(f"window_s = {window_s!r} is invalid: expected a window >= 0 s")
    if not (math.isfinite(tolerance) and tolerance > 0.0):
        raise ValueError(f"tolerance = {tolerance!r} is invalid: expected a half-width > 0")
    if not (math.isfinite(noise_std) and noise_std > 0.0):
        raise ValueError(
            f"noise_std = {noise_std!r} is invalid: the band needs the recording's noise level (> 0); "
            "a noise-free recording determines σ exactly where the model is right"
        )
    system = problem.system
    if system.n_controls != 1 or system.n_outputs != 1:
        raise ValueError("sigma_band: expected a system with one control (σ) and one output")
    t = system.t
    n = t.shape[0]
    step = float(np.median(np.diff(t)))
    margin = int(math.ceil(BAND_MARGIN_S / step))
    if n > MAX_BAND_SAMPLES and 4 * margin > MAX_BAND_SAMPLES:
        raise ValueError(
            f"sigma_band: no band at {1 / step:.4g} Hz over {t[-1] - t[0]:.4g} s: its pieces would need "
            f"{4 * margin} grid nodes each (4 × {BAND_MARGIN_S:g} s), more than {MAX_BAND_SAMPLES}; resample the "
            f"recording to <= {MAX_BAND_SAMPLES / (4 * BAND_MARGIN_S):.4g} Hz for a band"
        )
    U = np.asarray(sigma, dtype=float).reshape(n, 1)
    bufs = system.linearise(U)
    W = float(problem.output_weights[0])
    tw = problem.track_weights
    # the likelihood's scale is the sampling interval of the data, not the grid's step
    h = float(np.sum(tw) / max(1, np.count_nonzero(tw) - 1))
    c = h * W * noise_std**2
    if n <= MAX_BAND_SAMPLES:
        pieces, chunk_s = [(0, n, 0, n)], 0.0
    else:
        keep = 2 * margin
        pieces = [(max(0, a - margin), min(n, a + keep + margin), a, min(n, a + keep)) for a in range(0, n, keep)]
        chunk_s = keep * step
    sd = np.empty(n)
    for lo, hi, a, b in pieces:
        S = _sensitivity_block(bufs, lo, hi)
        H = S.T @ (S * (tw[lo:hi] * W)[:, None]) + problem.regularisation_hessian(U, (lo, hi))
        # Σ = c H⁻¹: H is symmetric positive definite (α > 0), so a Cholesky solve
        chol = np.linalg.cholesky(H)
        Z = np.linalg.solve(chol, window_matrix(t[lo:hi], window_s)[a - lo : b - lo].T)
        sd[a:b] = np.sqrt(c * np.sum(Z * Z, axis=0))  # diag(L H⁻¹ Lᵀ) = column sums of Z²
    mean = window_means(t, window_s, U[:, 0])
    z = float(norm.ppf(0.5 + 0.5 * level))
    # the window mean of σ is bounded by the window's bounds (σ ∈ [0, 1] for the muscle)
    lower = np.maximum(mean - z * sd, _window_bound(t, window_s, problem.lower[:, 0]))
    upper = np.minimum(mean + z * sd, _window_bound(t, window_s, problem.upper[:, 0]))
    return SigmaBand(t, mean, sd, lower, upper, float(level), float(window_s), float(noise_std), float(tolerance),
                     chunk_s)  # fmt: skip


def _window_bound(t: np.ndarray, window_s: float, bound: np.ndarray) -> np.ndarray:
    """The window means of a bound, infinite where the window holds an infinite one."""
    finite = np.isfinite(bound)
    out = window_means(t, window_s, np.where(finite, bound, 0.0))
    for sign in (-1.0, 1.0):
        out[window_means(t, window_s, (bound == sign * np.inf).astype(float)) > 0] = sign * np.inf
    return out


def band_coverage(band: SigmaBand, truth: np.ndarray) -> float:
    """Share of the samples whose true window mean lies in the band."""
    return float(np.mean(band.contains(truth)))
