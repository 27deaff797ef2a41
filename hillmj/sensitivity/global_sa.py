"""Variance-based global sensitivity: VBS_i(t) and TSI_i(t) of thesis Eq 3.15.

The thesis' recipe (§3.4, after Saltelli 2002): two independent samples A and B of n points
in the parameter box, and for every parameter i the mixed samples A_B^i (A with column i from
B) and B_A^i (B with column i from A); the model is evaluated at all 2n(N+1) points. Its
literal step 2-3 ("the variance of the family of solutions at A and A_B^i") is no estimator
(that family has the full variance), so the indices are computed with the standard
estimators this design was built for:

    V_i  = ½[mean(f(B)·(f(A_B^i) - f(A))) + mean(f(A)·(f(B_A^i) - f(B)))]   (Saltelli 2010)
    V_Ti = ¼[mean((f(A) - f(A_B^i))²) + mean((f(B) - f(B_A^i))²)]          (Jansen 1999)
    VBS_i = V_i/V,   TSI_i = V_Ti/V = 1 - V_~i/V,

V the variance over A and B, each a function of time when the output is a time series, and
the outputs centred by their mean over all runs first (the first-order estimator is not
invariant to an offset; SALib centres too). The cheaper design without B_A^i (n(N+2) runs, SALib's) uses the first halves of these sums;
with the same samples it reproduces ``SALib.analyze.sobol`` exactly.

Samples are scrambled Sobol' points (seeded); confidence intervals come from a bootstrap
over the n base points. The estimators are checked on the Ishigami and Sobol-G functions,
whose indices are known in closed form (:mod:`hillmj.examples.sobol_functions`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .._deprecated import forward_names
from ..equilibrium import NoEquilibriumError
from ..params import Muscle
from ..protocols import Protocol
from ..simulate import SimulationError, simulate
from .activation import HATZE_NAMES, TABLE_3_1, ZAJAC_NAMES, hatze_solution, zajac_solution
from .sweep import run_sweep

__all__ = [
    "Problem",
    "Design",
    "SobolResult",
    "sample_design",
    "sobol_indices",
    "sobol_analysis",
    "table_3_1_problem",
    "muscle_problem",
    "ActivationResponse",
    "MuscleResponse",
    "salib_layout",
]


# ----------------------------------------------------------------------------------------------
# parameter boxes and designs


@dataclass(frozen=True, eq=False)
class Problem:
    """A box of uniformly distributed parameters.

    Attributes:
        names: parameter names.
        lower, upper: bounds, arrays of the names' length.
    """

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        names = tuple(self.names)
        lo = np.asarray(self.lower, dtype=float)
        hi = np.asarray(self.upper, dtype=float)
        if not names:
            raise ValueError("empty parameter subset: a global analysis needs at least one parameter")
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"parameters {dup} are given twice")
        if lo.shape != (len(names),) or hi.shape != (len(names),):
            raise ValueError(f"bounds must have one value per parameter ({len(names)}), got {lo.shape}, {hi.shape}")
        bad = [(n, a, b) for n, a, b in zip(names, lo, hi) if not (np.isfinite(a) and np.isfinite(b) and a < b)]
        if bad:
            n, a, b = bad[0]
            raise ValueError(f"bounds of {n!r} are invalid: expected lower < upper, got [{a!r}, {b!r}]")
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @classmethod
    def from_bounds(cls, bounds: Mapping[str, tuple[float, float]]) -> Problem:
        return cls(tuple(bounds), np.array([b[0] for b in bounds.values()]), np.array([b[1] for b in bounds.values()]))

    @property
    def dimension(self) -> int:
        return len(self.names)

    def scale(self, unit: np.ndarray) -> np.ndarray:
        """Map points of the unit cube into the box."""
        return self.lower + np.asarray(unit) * (self.upper - self.lower)

    def salib(self) -> dict:
        """The problem as a SALib problem dictionary."""
        return {"num_vars": self.dimension, "names": list(self.names),
                "bounds": [[float(a), float(b)] for a, b in zip(self.lower, self.upper)]}  # fmt: skip


@dataclass(frozen=True, eq=False)
class Design:
    """The sample points of a Sobol' analysis, stacked as they are evaluated.

    ``points`` rows: A (n), B (n), A_B^1..A_B^N (n each), then for the thesis design
    B_A^1..B_A^N (n each).
    """

    problem: Problem
    n: int
    points: np.ndarray
    with_b_a: bool
    seed: int | None

    @property
    def n_evaluations(self) -> int:
        return self.points.shape[0]


def sample_design(problem: Problem, n: int, *, seed: int | None = 0, scheme: str = "thesis") -> Design:
    """The sample points: ``scheme="thesis"`` (A, B, A_B^i, B_A^i: 2n(N+1) runs, §3.4) or
    ``"saltelli"`` (A, B, A_B^i: n(N+2) runs). A and B are the two halves of 2N-dimensional
    scrambled Sobol' points (n a power of two keeps their balance)."""
    from scipy.stats import qmc

    if scheme not in ("thesis", "saltelli"):
        raise ValueError(f"scheme = {scheme!r} is invalid: expected 'thesis' or 'saltelli'")
    if not (isinstance(n, (int, np.integer)) and n >= 2):
        raise ValueError(f"n = {n!r} is invalid: expected at least 2 base samples")
    d = problem.dimension
    sampler = qmc.Sobol(d=2 * d, scramble=True, seed=seed)
    m = int(np.log2(n))
    unit = sampler.random_base2(m) if 2**m == n else sampler.random(int(n))
    a = problem.scale(unit[:, :d])
    b = problem.scale(unit[:, d:])
    blocks = [a, b]
    for i in range(d):
        ab = a.copy()
        ab[:, i] = b[:, i]
        blocks.append(ab)
    if scheme == "thesis":
        for i in range(d):
            ba = b.copy()
            ba[:, i] = a[:, i]
            blocks.append(ba)
    return Design(problem, int(n), np.concatenate(blocks), scheme == "thesis", seed)


# ----------------------------------------------------------------------------------------------
# estimators


@dataclass(frozen=True, eq=False)
class SobolResult:
    """First-order (VBS) and total (TSI) indices of every parameter (Eq 3.15).

    Attributes:
        names: parameters.
        first: VBS_i, shape (N, *output_shape) (time series: (N, n_t)).
        total: TSI_i, same shape.
        first_conf, total_conf: half-widths of the 95 % bootstrap intervals (NaN if no bootstrap).
        variance: V, the output variance, shape output_shape.
        n: base samples; n_used: those without a failed model run.
        scheme: ``"thesis"`` or ``"saltelli"``.
    """

    names: tuple[str, ...]
    first: np.ndarray
    total: np.ndarray
    first_conf: np.ndarray
    total_conf: np.ndarray
    variance: np.ndarray
    n: int
    n_used: int
    scheme: str

    def index(self, name: str) -> int:
        if name not in self.names:
            raise ValueError(f"unknown parameter {name!r}: expected one of {', '.join(self.names)}")
        return self.names.index(name)

    def as_columns(self, t: np.ndarray | None = None) -> dict:
        """CSV columns: for scalar outputs one row per parameter; for time series one row per time."""
        if self.first.ndim == 1:
            return {"parameter": list(self.names), "VBS": self.first, "VBS_conf": self.first_conf,
                    "TSI": self.total, "TSI_conf": self.total_conf}  # fmt: skip
        cols: dict = {"time_s": t if t is not None else np.arange(self.first.shape[1])}
        cols["variance"] = self.variance
        for i, n in enumerate(self.names):
            cols[f"VBS_{n}"] = self.first[i]
        for i, n in enumerate(self.names):
            cols[f"TSI_{n}"] = self.total[i]
        return cols


def _split(y: np.ndarray, n: int, d: int, with_b_a: bool):
    f_a, f_b = y[:n], y[n : 2 * n]
    f_ab = y[2 * n : (2 + d) * n].reshape((d, n) + y.shape[1:])
    f_ba = y[(2 + d) * n : (2 + 2 * d) * n].reshape((d, n) + y.shape[1:]) if with_b_a else None
    return f_a, f_b, f_ab, f_ba


def _estimate(f_a, f_b, f_ab, f_ba):
    with np.errstate(divide="ignore", invalid="ignore"):
        var = np.var(np.concatenate([f_a, f_b], axis=0), axis=0)
        first = np.mean(f_b[None] * (f_ab - f_a[None]), axis=1)
        total = 0.5 * np.mean((f_a[None] - f_ab) ** 2, axis=1)
        if f_ba is not None:
            first = 0.5 * (first + np.mean(f_a[None] * (f_ba - f_b[None]), axis=1))
            total = 0.5 * (total + 0.5 * np.mean((f_b[None] - f_ba) ** 2, axis=1))
        ok = var > 0
        return (
            np.where(ok, first / np.where(ok, var, 1.0), np.nan),
            np.where(ok, total / np.where(ok, var, 1.0), np.nan),
            var,
        )


def sobol_indices(y: np.ndarray, design: Design, *, n_bootstrap: int = 0, seed: int | None = 0) -> SobolResult:
    """VBS and TSI from the model outputs at ``design.points`` (rows in that order).

    Base samples with a non-finite output anywhere (a failed simulation) are dropped, with
    all their mixed points.
    """
    y = np.asarray(y, dtype=float)
    n, d = design.n, design.problem.dimension
    if y.shape[0] != design.n_evaluations:
        raise ValueError(f"{y.shape[0]} outputs for a design of {design.n_evaluations} points")
    f_a, f_b, f_ab, f_ba = _split(y, n, d, design.with_b_a)
    rows_ok = np.all(np.isfinite(f_a.reshape(n, -1)), axis=1) & np.all(np.isfinite(f_b.reshape(n, -1)), axis=1)
    rows_ok &= np.all(np.isfinite(f_ab.reshape(d, n, -1)), axis=(0, 2))
    if f_ba is not None:
        rows_ok &= np.all(np.isfinite(f_ba.reshape(d, n, -1)), axis=(0, 2))
    keep = np.flatnonzero(rows_ok)
    if keep.size < 2:
        raise ValueError(f"only {keep.size} of {n} base samples have finite outputs: too few for an estimate")
    sel = [f_a[keep], f_b[keep], f_ab[:, keep], None if f_ba is None else f_ba[:, keep]]
    # centre by the mean of all kept runs (as SALib): the first-order estimator is not
    # invariant to an offset of the output, and a centred output has the smaller error
    centre = np.mean(np.concatenate([sel[0], sel[1], sel[2].reshape((-1,) + sel[0].shape[1:]),
                                     *(() if sel[3] is None else (sel[3].reshape((-1,) + sel[0].shape[1:]),))]),
                     axis=0)  # fmt: skip
    sel = [None if s is None else s - centre for s in sel]
    first, total, var = _estimate(*sel)
    first_conf = np.full(first.shape, np.nan)
    total_conf = np.full(total.shape, np.nan)
    if n_bootstrap > 0:
        rng = np.random.default_rng(seed)
        boots_f, boots_t = [], []
        for _ in range(int(n_bootstrap)):
            idx = rng.integers(0, keep.size, keep.size)
            bf, bt, _ = _estimate(sel[0][idx], sel[1][idx], sel[2][:, idx], None if sel[3] is None else sel[3][:, idx])
            boots_f.append(bf)
            boots_t.append(bt)
        first_conf = 1.96 * np.std(boots_f, axis=0)
        total_conf = 1.96 * np.std(boots_t, axis=0)
    return SobolResult(
        names=design.problem.names,
        first=first,
        total=total,
        first_conf=first_conf,
        total_conf=total_conf,
        variance=var,
        n=n,
        n_used=int(keep.size),
        scheme="thesis" if design.with_b_a else "saltelli",
    )


def salib_layout(y: np.ndarray, n: int, d: int) -> np.ndarray:
    """Reorder outputs of SALib's Sobol' sample (per base point: A, A_B^1..A_B^N, B) into a
    :class:`Design`'s order (A block, B block, A_B^i blocks) for :func:`sobol_indices`."""
    y = np.asarray(y, dtype=float)
    g = y.reshape((n, d + 2) + y.shape[1:])
    blocks = [g[:, 0], g[:, -1]] + [g[:, 1 + i] for i in range(d)]
    return np.concatenate(blocks, axis=0)


def sobol_analysis(
    model,
    problem: Problem,
    n: int,
    *,
    seed: int | None = 0,
    scheme: str = "thesis",
    n_bootstrap: int = 0,
    workers: int | None = None,
    scheduler=None,
    store=None,
    chunk_size: int = 256,
    progress: bool = False,
) -> tuple[SobolResult, Design, np.ndarray]:
    """Sample, evaluate (in parallel, resumable; see :func:`hillmj.sensitivity.sweep.run_sweep`)
    and estimate. Returns ``(result, design, outputs)``."""
    design = sample_design(problem, n, seed=seed, scheme=scheme)
    y = run_sweep(
        model, design.points, chunk_size=chunk_size, workers=workers, scheduler=scheduler, store=store,
        progress=progress, description="Sobol' runs",
    )  # fmt: skip
    return sobol_indices(y, design, n_bootstrap=n_bootstrap, seed=seed), design, y


# ----------------------------------------------------------------------------------------------
# the muscle and activation models


def table_3_1_problem(model: str) -> Problem:
    """Table 3.1's box for Λ_Z (Zajac) or Λ_H (Hatze) of Eq 3.22/3.23."""
    names = ZAJAC_NAMES if model == "zajac" else HATZE_NAMES if model == "hatze" else None
    if names is None:
        raise ValueError(f"model = {model!r} is invalid: expected 'zajac' or 'hatze'")
    return Problem.from_bounds({n: TABLE_3_1[n] for n in names})


@dataclass(frozen=True, eq=False)
class ActivationResponse:
    """q(t) of the activation ODE for parameter rows in :func:`table_3_1_problem` order
    (closed forms: Zajac's linear solution, Hatze through γ)."""

    model: str
    t: tuple[float, ...]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        t = np.asarray(self.t)[None, :]
        cols = [np.asarray(x)[:, i : i + 1] for i in range(np.asarray(x).shape[1])]
        solution = zajac_solution if self.model == "zajac" else hatze_solution
        return solution(t, *cols)


def muscle_problem(muscle: Muscle, names: Sequence[str] | None = None, *, fraction: float = 0.1) -> Problem:
    """A ±``fraction`` box around the muscle's parameter values (default ±10 %, all parameters).

    The box is the documented range of hillmj's full-model Sobol' analysis: the thesis gives
    no ranges for the MTC parameters. Every corner value must be a valid parameter.
    """
    from .local import resolve_parameters

    if not (0 < fraction < 1):
        raise ValueError(f"fraction = {fraction!r} is invalid: expected a relative half-width in (0, 1)")
    names = resolve_parameters(muscle, names)
    values = np.array([muscle.get(n) for n in names])
    lo, hi = values * (1 - fraction), values * (1 + fraction)
    for n, a, b in zip(names, lo, hi):
        for v in (a, b):
            try:
                muscle.with_parameters(**{n: v})
            except ValueError as exc:
                raise ValueError(f"the ±{fraction:g} box of {n!r} leaves its valid range: {exc}") from None
    return Problem(names, lo, hi)


@dataclass(frozen=True, eq=False)
class MuscleResponse:
    """An output of one experiment for parameter rows (picklable for worker processes).

    Each row sets the parameters ``names`` of ``muscle`` and runs :func:`hillmj.simulate` from
    the protocol's equilibrium for those parameters; a run that fails (no equilibrium, a
    failed integration, an invalid value) gives NaN, which :func:`sobol_indices` drops.

    Attributes:
        muscle: the nominal muscle.
        names: the parameters set by the columns of a row.
        protocol: the experiment.
        t: sample times [s].
        output: a :class:`~hillmj.SimulationResult` attribute (``"F_MTC"``, ``"q"``, ``"l_CE"``).
        rtol: integrator tolerance.
    """

    muscle: Muscle
    names: tuple[str, ...]
    protocol: Protocol
    t: tuple[float, ...]
    output: str = "F_MTC"
    rtol: float = 1e-8

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, dtype=float))
        out = np.full((x.shape[0], len(self.t)), np.nan)
        t = np.asarray(self.t)
        for i, row in enumerate(x):
            try:
                m = self.muscle.from_array(row, self.names)
                out[i] = getattr(simulate(m, self.protocol, t_eval=t, rtol=self.rtol), self.output)
            except (SimulationError, NoEquilibriumError, ValueError, FloatingPointError):
                continue
        return out


# deprecated since issue 13: the analytic test functions are examples
__getattr__ = forward_names(__name__, {
    "hillmj.examples.sobol_functions": ("ishigami", "ishigami_indices", "sobol_g", "sobol_g_indices"),
})  # fmt: skip
