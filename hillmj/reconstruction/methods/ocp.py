"""The indirect (adjoint) method: thesis Eqs 7.18-7.23 discretised consistently and solved by the
general tracking solver (:func:`hillmj.control.ocp.solve_tracking`), the choice of α by the
discrepancy principle built on it, and the same method with a total-variation penalty in place
of Eq 7.18's α∫σ² (``ocp_tv``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...control.ocp import TrackingProblem, solve_tracking, trapezoid_weights
from ...params import Muscle
from ...recordings import NoiseEstimate, Recording
from ..coarse import COARSE_FLOOR, initial_sigma
from ..engines import ForwardModel
from ..muscle_ocp import MuscleSystem
from ..problem import ReconstructionResult, finish, internal_grid, prepare
from ..uncertainty import BAND_WINDOW_S, sigma_band

__all__ = [
    "reconstruct_ocp",
    "reconstruct_ocp_tv",
    "AlphaChoice",
    "discrepancy_alpha",
    "band_for",
    "TV_ALPHA",
    "TV_BOUNDS",
    "TV_EPSILON",
]

TV_ALPHA = 1e-4
"""α of the α∫σ² term kept beside the total variation in ``ocp_tv``: small enough not to pull a
plateau down (the total variation does the smoothing), but > 0 so that the Gauss-Newton model
stays positive definite where σ does not reach the output at all (the last samples)."""

TV_BOUNDS = (1e-6, 1e-2)
"""Range of the total-variation weight β searched by the discrepancy principle (a 0→1→0 pulse
costs 2β; the bundled recordings' tracking term at the noise level is about 2e-3)."""

TV_EPSILON = 0.1
"""ε of the smoothed total variation √(d² + ε²) - ε [units of σ]: steps of σ well below 0.1
between samples (noise) are penalised quadratically, the steps of a pulse about by their height.
Measured on iso_clean_1.08 (β = 6.5e-4, from the coarse start): ε = 0.01 / 0.03 / 0.1 took 136 /
67 / 22 Gauss-Newton iterations to σ RMSE 0.083 / 0.081 / 0.074 (the smaller ε, the less the
lagged-diffusivity model curves like the term, the shorter its steps)."""


def reconstruct_ocp(
    muscle: Muscle,
    protocol,
    recording: Recording,
    *,
    alpha: float = 0.1,
    sigma0: float | np.ndarray | str = 0.5,
    method: str = "gauss_newton",
    max_iterations: int = 200,
    gtol: float = 1e-4,
    ftol: float = 1e-6,
    output_scale: float | None = None,
    engine: ForwardModel | None = None,
    system=None,
    uncertainty: bool = True,
    total_variation: float = 0.0,
    tv_epsilon: float = TV_EPSILON,
    penalty_alpha: float | None = None,
) -> ReconstructionResult:
    """σ*(t) by the indirect (adjoint) method: Eqs 7.18-7.23 discretised consistently.

    The state and co-state systems are the RK4 discretisation on the recording grid and its
    exact discrete adjoint (:mod:`hillmj.reconstruction.muscle_ocp`); σ is optimised by projected
    Gauss-Newton (default), L-BFGS-B or the thesis' projected gradient update
    (:func:`hillmj.control.ocp.solve_tracking`).

    Args:
        muscle: the muscle (activation Zajac or Hatze).
        protocol: ``Isometric(l_mtc=...)`` for a force recording, ``Concentric(mass=...,
            l_mtc=...)`` for an MTC length recording.
        recording: the :class:`Recording`.
        alpha: α of Eq 7.18 (thesis Ch 7: 0.1).
        sigma0: initial guess: a number (thesis: 0.5), samples on the grid, or ``"coarse"``
            (:func:`~hillmj.reconstruction.coarse.coarse_sigma`, read off the recording by a coarse
            model; robust where 0.5 is not, see there).
        method: ``"gauss_newton"``, ``"lbfgsb"`` or ``"projected_gradient"``.
        max_iterations, gtol, ftol: stopping criteria (see :func:`solve_tracking`).
        output_scale: y_scale of the tracking term (default 1 N, or 0.1 mm for lengths).
        engine: forward model for the uniform replay (default: the reference model).
        system: the discretised model to optimise through (default:
            :class:`~hillmj.reconstruction.muscle_ocp.MuscleSystem` on the recording grid). Anything
            with ``t``, ``n_controls = 1``, ``n_outputs = 1``, ``simulate(U)``, ``linearise(U)``
            (returning the sweep buffers ``(X, Y, Φ, Γ_a, Γ_b, C, D)`` of
            :mod:`hillmj.control.ocp`), ``adjoint`` and ``tangent`` works, e.g. a MuJoCo rig
            linearised along its own trajectory.
        uncertainty: compute the 90 % band of σ* (:mod:`hillmj.reconstruction.uncertainty`),
            through ``system``; a recording with more samples than the band handles gets none.
        total_variation, tv_epsilon: β and ε of a total-variation term added to the objective
            (:class:`~hillmj.control.ocp.TrackingProblem`; 0: Eq 7.18 alone).
        penalty_alpha: α of the α∫σ² term optimised, when it differs from the ``alpha`` the
            result is scored with (``ocp_tv`` optimises with :data:`TV_ALPHA`).

    Returns:
        A :class:`ReconstructionResult`; ``details`` holds the co-state λ (thesis sign) and
        ``raw`` the :class:`~hillmj.control.ocp.TrackingSolution`, ``band`` the band.

    Raises:
        RecordingError, RecordingTooShortError, InvalidRegularisationError: bad input.
    """
    prep = prepare(muscle, protocol, recording, alpha=alpha, output_scale=output_scale, engine=engine)
    wall0 = time.perf_counter()
    if system is None:
        system = MuscleSystem(muscle, protocol, prep.t)
    problem = TrackingProblem(
        system,
        prep.target,
        alpha=prep.alpha if penalty_alpha is None else penalty_alpha,
        lower=0.0,
        upper=1.0,
        output_weights=[1.0 / prep.output_scale**2],
        total_variation=total_variation,
        tv_epsilon=tv_epsilon,
        tracking_weights=prep.tracking_weights,
    )
    sol = solve_tracking(
        problem,
        initial_sigma(sigma0, muscle, protocol, prep)[:, None],
        method=method,
        max_iterations=max_iterations,
        gtol=gtol,
        ftol=ftol,
    )
    wall = time.perf_counter() - wall0
    band, band_note = (
        _band(problem, sol.controls[:, 0], prep.noise, prep.samples) if uncertainty else (None, "not asked")
    )
    return finish(
        prep,
        recording,
        method="ocp" if not total_variation else "ocp_tv",
        sigma=sol.controls[:, 0],
        iterations=sol.iterations,
        n_model_evaluations=sol.n_evaluations,
        wall_time_s=wall,
        status=sol.status.value,
        message=sol.message,
        log=sol.log,
        internal_objective=sol.objective,
        details={
            "optimizer": method,
            "discretisation": f"RK4 on the internal grid ({prep.t.shape[0] - 1} steps, the recording's "
            f"{prep.sample_t.shape[0]} samples among its nodes), σ linear between nodes",
            "costate": sol.costate,
            "state_names": getattr(system, "state_names", ()),
            "states": sol.states,
            "projected_gradient_norm": sol.projected_gradient_norm,
            "regularisation": _regularisation_label(problem),
            "band": band_note,
        },
        raw=sol,
        band=band,
    )


def _regularisation_label(problem: TrackingProblem) -> str:
    if not problem.total_variation:
        return f"α/2∫σ² (Eq 7.18), α = {problem.alpha:.4g}"
    return (f"β·TV_ε(σ) + α/2∫σ², β = {problem.total_variation:.4g}, ε = {problem.tv_epsilon:g}, "
            f"α = {problem.alpha:g}")  # fmt: skip


def _band(problem: TrackingProblem, sigma: np.ndarray, noise: NoiseEstimate, samples: np.ndarray):
    """(band at the samples, how it was computed) or (None, why there is none): a recording
    the band cannot handle still gets its reconstruction."""
    wall0 = time.perf_counter()
    try:
        h = float(np.sum(problem.track_weights) / max(1, np.count_nonzero(problem.track_weights) - 1))
        sd = noise.band_sd(h, BAND_WINDOW_S)
        band = sigma_band(problem, sigma, sd).at(samples)
    except ValueError as exc:
        return None, str(exc)
    how = f"Laplace (Gauss-Newton) approximation of the objective at σ* ({time.perf_counter() - wall0:.2f} s)"
    if band.chunk_s:
        how += (
            f", in overlapping pieces of {band.chunk_s:g} s (the posterior is local; a long recording's is not dense)"
        )
    if sd > noise.sd * (1 + 1e-9):
        how += (f"; noise {noise.sd:.4g} with lag-1 correlation {noise.lag1:.2f}: {sd:.4g} over the frequencies σ's "
                f"{BAND_WINDOW_S * 1e3:g} ms running mean passes (long-run SD {noise.long_run_sd:.4g})")  # fmt: skip
    return band, how


def band_for(
    result: ReconstructionResult,
    muscle: Muscle,
    protocol,
    *,
    alpha: float | None = None,
    total_variation: float = 0.0,
    tv_epsilon: float = TV_EPSILON,
    system=None,
) -> ReconstructionResult:
    """``result`` with the band of its σ for the objective with these weights (default: the α
    it was scored with), through ``system`` (default the RK4 :class:`MuscleSystem` on its grid):
    for a σ* another method found for the same objective (direct collocation)."""
    import dataclasses

    grid, samples = internal_grid(result.t)
    system = MuscleSystem(muscle, protocol, grid) if system is None else system
    scale = result.objective.output_scale
    weights = np.zeros(grid.shape[0])
    weights[samples] = trapezoid_weights(result.t)
    target = np.interp(grid, result.t, result.target)
    problem = TrackingProblem(system, target, alpha=result.objective.alpha if alpha is None else alpha,
                              lower=0.0, upper=1.0, output_weights=[1.0 / scale**2],
                              total_variation=total_variation, tv_epsilon=tv_epsilon,
                              tracking_weights=weights)  # fmt: skip
    noise = result.noise if result.noise is not None else NoiseEstimate(result.noise_std, "estimated", "")
    band, note = _band(problem, np.interp(grid, result.grid_t, result.grid_sigma), noise, samples)
    return dataclasses.replace(result, band=band, details={**result.details, "band": note})


@dataclass(frozen=True, eq=False)
class AlphaChoice:
    """α chosen by the discrepancy principle, and the adjoint reconstruction at that α.

    Attributes:
        alpha: the largest α tried whose reconstruction fits the recording to ``target_rmse``.
        target_rmse: the output RMSE aimed at: τ × the noise estimate, or just above the best
            fit when the model cannot reach the noise level (artefacts it cannot represent).
        noise_std: noise SD of the recording (estimated or given: ``result.noise``).
        trials: (α, output RMSE) of every reconstruction tried, in order.
        result: the reconstruction at ``alpha``.
        wall_time_s: time of the whole search.
        at_bound: ``alpha`` is an end of the searched range, so the principle was not met
            inside it (the upper end: even the strongest smoothing fits; the lower end: the
            model cannot fit the recording to its noise level).
    """

    alpha: float
    target_rmse: float
    noise_std: float
    trials: tuple[tuple[float, float], ...]
    result: ReconstructionResult
    wall_time_s: float
    at_bound: bool = False


def discrepancy_alpha(
    muscle: Muscle,
    protocol,
    recording: Recording,
    *,
    tau: float = 1.0,
    bounds: tuple[float, float] = (1e-4, 1.0),
    bisections: int = 6,
    engine: ForwardModel | None = None,
    **ocp_options,
) -> AlphaChoice:
    """Choose α by Morozov's discrepancy principle: the largest α whose adjoint reconstruction
    still fits the recording as well as its noise allows (output RMSE <= τ × noise).

    Why: α trades bias for noise. A fixed α cannot serve every recording: on the bundled data
    α = 1e-3 fits the noise with oscillating σ at sub-maximal plateaus (σ RMSE 0.19), while
    α = 0.1 biases a full stimulation low (σ RMSE 0.12); the discrepancy principle picks
    0.01-0.1 per recording from the data alone. The output RMSE grows monotonically with α,
    so the search is a bisection in log α between ``bounds``, each solve warm-started. The
    band (``uncertainty``) is computed once, for the chosen α.

    Args:
        muscle, protocol, recording, engine: as :func:`reconstruct_ocp`.
        tau: τ >= 1 (1 for an unbiased noise estimate).
        bounds: the α range searched.
        bisections: halvings of the log α bracket (6: within a factor 1.16 for 1e-4..1).
        **ocp_options: passed to :func:`reconstruct_ocp` (``sigma0`` defaults to "coarse").
    """
    wall0 = time.perf_counter()
    uncertainty = ocp_options.pop("uncertainty", True)

    def solve(alpha, sigma0):
        return reconstruct_ocp(muscle, protocol, recording, alpha=alpha, sigma0=sigma0, engine=engine,
                               uncertainty=False, **ocp_options)  # fmt: skip

    start = ocp_options.pop("sigma0", "coarse")
    best, best_a, target, noise, trials, at_bound = _discrepancy(solve, start, bounds, tau, bisections)
    if uncertainty:
        best = band_for(best, muscle, protocol, system=ocp_options.get("system"))
    return AlphaChoice(best_a, target, noise, trials, best, time.perf_counter() - wall0, at_bound)


def _discrepancy(solve: Callable[[float, object], ReconstructionResult], start, bounds, tau, bisections):
    """The discrepancy principle over one regularisation weight: the largest weight in
    ``bounds`` whose ``solve(weight, sigma0)`` fits to τ × the noise (or just above the best
    fit, if the smallest weight cannot reach the noise). Returns (result, weight, target RMSE,
    noise estimate, trials, at a bound)."""
    lo_a, hi_a = map(float, bounds)
    if not (0 < lo_a < hi_a and math.isfinite(hi_a)):
        raise ValueError(f"bounds = {bounds!r} are invalid: expected 0 < smallest < largest regularisation weight")
    if not (math.isfinite(tau) and tau >= 1.0):
        raise ValueError(f"tau = {tau!r} is invalid: expected τ >= 1")
    trials: list[tuple[float, float]] = []

    def run(weight, sigma0):
        r = solve(weight, sigma0)
        trials.append((weight, r.output_rmse))
        return r

    def warm(r):
        return np.maximum(r.grid_sigma, COARSE_FLOOR)

    low = run(lo_a, start)
    target = max(tau * low.noise_std, 1.02 * low.output_rmse)
    high = run(hi_a, warm(low))
    if high.output_rmse <= target:
        best, best_a = high, hi_a
    else:
        best, best_a = low, lo_a
        a, b = math.log(lo_a), math.log(hi_a)
        for _ in range(bisections):
            mid = math.exp(0.5 * (a + b))
            r = run(mid, warm(best))
            if r.output_rmse <= target:
                best, best_a, a = r, mid, math.log(mid)
            else:
                b = math.log(mid)
    return best, best_a, target, low.noise_std, tuple(trials), best_a in (lo_a, hi_a)


def reconstruct_ocp_tv(
    muscle: Muscle,
    protocol,
    recording: Recording,
    *,
    alpha: float = 0.1,
    total_variation: float | str = "auto",
    tv_epsilon: float = TV_EPSILON,
    bounds: tuple[float, float] = TV_BOUNDS,
    tau: float = 1.0,
    bisections: int = 6,
    sigma0: float | np.ndarray | str = "coarse",
    engine: ForwardModel | None = None,
    uncertainty: bool = True,
    **ocp_options,
) -> ReconstructionResult:
    """σ*(t) by the adjoint method with a total-variation penalty β∫|dσ/dt| in place of
    Eq 7.18's α∫σ² (which is kept, with the small :data:`TV_ALPHA`, for positive curvature).

    Why: α∫σ² pulls σ toward zero most where the output is least sensitive to it; at
    1.06-1.10 l_ref Hatze's force saturates from σ ≈ 0.6, so a full stimulation comes back at
    0.86. The total variation penalises changes of σ instead: the onset, where the rise of the
    force does depend on σ, fixes the plateau's level. The result is scored with ``alpha`` like
    every other method (so its J is comparable, not what it minimised).

    Args:
        muscle, protocol, recording, engine, sigma0: as :func:`reconstruct_ocp`.
        alpha: α the result is scored with (Eq 7.18).
        total_variation: β, or ``"auto"``: the largest β in ``bounds`` whose fit reaches
            τ × the noise (the discrepancy principle, as :func:`discrepancy_alpha`).
        tv_epsilon: ε of the smoothed total variation.
        bounds, tau, bisections: the search for β.
        **ocp_options: passed to :func:`reconstruct_ocp`.
    """
    wall0 = time.perf_counter()

    def solve(beta, start):
        return reconstruct_ocp(muscle, protocol, recording, alpha=alpha, sigma0=start, engine=engine,
                               uncertainty=False, total_variation=beta, tv_epsilon=tv_epsilon,
                               penalty_alpha=TV_ALPHA, **ocp_options)  # fmt: skip

    if isinstance(total_variation, str):
        if total_variation != "auto":
            raise ValueError(f"total_variation = {total_variation!r} is invalid: expected β >= 0 or 'auto'")
        best, beta, _, _, trials, at_bound = _discrepancy(solve, sigma0, bounds, tau, bisections)
        how = (f"β = {beta:.4g} by the discrepancy principle ({len(trials)} solves"
               + (", at the end of the searched range" if at_bound else "") + ")")  # fmt: skip
    else:
        best, beta = solve(float(total_variation), sigma0), float(total_variation)
        how = f"β = {beta:.4g} given"
    if uncertainty:
        best = band_for(best, muscle, protocol, alpha=TV_ALPHA, total_variation=beta, tv_epsilon=tv_epsilon,
                        system=ocp_options.get("system"))  # fmt: skip
    wall = time.perf_counter() - wall0
    return dataclasses.replace(best, wall_time_s=wall, message=f"{best.message}; {how}",
                               details={**best.details, "total_variation": beta})  # fmt: skip
