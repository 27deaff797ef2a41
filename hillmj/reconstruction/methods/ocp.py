"""The indirect (adjoint) method: thesis Eqs 7.18-7.23 discretised consistently and solved by the
general tracking solver (:func:`hillmj.control.ocp.solve_tracking`), and the choice of α by the
discrepancy principle built on it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ...control.ocp import TrackingProblem, solve_tracking
from ...params import Muscle
from ...recordings import Recording
from ..coarse import COARSE_FLOOR, initial_sigma
from ..engines import ForwardModel
from ..muscle_ocp import MuscleSystem
from ..problem import ReconstructionResult, finish, prepare

__all__ = ["reconstruct_ocp", "AlphaChoice", "discrepancy_alpha"]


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

    Returns:
        A :class:`ReconstructionResult`; ``details`` holds the co-state λ (thesis sign) and
        ``raw`` the :class:`~hillmj.control.ocp.TrackingSolution`.

    Raises:
        RecordingError, RecordingTooShortError, InvalidRegularisationError: bad input.
    """
    prep = prepare(muscle, protocol, recording, alpha=alpha, output_scale=output_scale, engine=engine)
    wall0 = time.perf_counter()
    if system is None:
        system = MuscleSystem(muscle, protocol, prep.t)
    problem = TrackingProblem(
        system, prep.target, alpha=prep.alpha, lower=0.0, upper=1.0, output_weights=[1.0 / prep.output_scale**2]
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
    return finish(
        prep,
        recording,
        method="ocp",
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
            "discretisation": f"RK4 on the recording grid ({prep.t.shape[0] - 1} steps), σ linear between samples",
            "costate": sol.costate,
            "state_names": getattr(system, "state_names", ()),
            "states": sol.states,
            "projected_gradient_norm": sol.projected_gradient_norm,
        },
        raw=sol,
    )


@dataclass(frozen=True, eq=False)
class AlphaChoice:
    """α chosen by the discrepancy principle, and the adjoint reconstruction at that α.

    Attributes:
        alpha: the largest α tried whose reconstruction fits the recording to ``target_rmse``.
        target_rmse: the output RMSE aimed at: τ × the noise estimate, or just above the best
            fit when the model cannot reach the noise level (artefacts it cannot represent).
        noise_std: noise estimate of the recording (MAD of second differences).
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
    so the search is a bisection in log α between ``bounds``, each solve warm-started.

    Args:
        muscle, protocol, recording, engine: as :func:`reconstruct_ocp`.
        tau: τ >= 1 (1 for an unbiased noise estimate).
        bounds: the α range searched.
        bisections: halvings of the log α bracket (6: within a factor 1.16 for 1e-4..1).
        **ocp_options: passed to :func:`reconstruct_ocp` (``sigma0`` defaults to "coarse").
    """
    lo_a, hi_a = map(float, bounds)
    if not (0 < lo_a < hi_a and math.isfinite(hi_a)):
        raise ValueError(f"bounds = {bounds!r} are invalid: expected 0 < α_min < α_max")
    if not (math.isfinite(tau) and tau >= 1.0):
        raise ValueError(f"tau = {tau!r} is invalid: expected τ >= 1")
    wall0 = time.perf_counter()
    trials: list[tuple[float, float]] = []
    start = ocp_options.pop("sigma0", "coarse")

    def solve(alpha, sigma0):
        r = reconstruct_ocp(muscle, protocol, recording, alpha=alpha, sigma0=sigma0, engine=engine, **ocp_options)
        trials.append((alpha, r.output_rmse))
        return r

    def warm(r):
        return np.maximum(r.sigma, COARSE_FLOOR)

    low = solve(lo_a, start)
    target = max(tau * low.noise_std, 1.02 * low.output_rmse)
    high = solve(hi_a, warm(low))
    if high.output_rmse <= target:
        best, best_a = high, hi_a
    else:
        best, best_a = low, lo_a
        a, b = math.log(lo_a), math.log(hi_a)
        for _ in range(bisections):
            mid = math.exp(0.5 * (a + b))
            r = solve(mid, warm(best))
            if r.output_rmse <= target:
                best, best_a, a = r, mid, math.log(mid)
            else:
                b = math.log(mid)
    at_bound = best_a in (lo_a, hi_a)
    return AlphaChoice(best_a, target, low.noise_std, tuple(trials), best, time.perf_counter() - wall0, at_bound)
