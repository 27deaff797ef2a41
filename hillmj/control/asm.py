"""Aggressive space mapping (ASM, thesis Ch 9, Algorithm 3): the general solver.

Space mapping replaces the expensive *fine* model F (here: the reference muscle model, or the
MuJoCo rig) by a cheap *coarse* model C whose optimisation is trivial. With the parameter
extraction P(x) = argmin_x̂ ‖F(x) - C(x̂)‖ (Eq 9.3) and the coarse optimum
x̂* = argmin_x̂ ‖C(x̂) - y‖ (Eq 9.2), ASM solves P(x) = x̂* by Broyden's method (Eq 9.4-9.6):

    f_k = P(x_k) - x̂*,   h_k = -B_k⁻¹ f_k,   x_{k+1} = Π(x_k + h_k),
    B_{k+1} = B_k + (f_{k+1} - f_k - B_k h_k) h_kᵀ/(h_kᵀh_k)      (good Broyden),

with B_0 = I and B⁻¹ updated by the Sherman-Morrison formula (Eq 9.6). Two corrections to
Algorithm 3 as printed (MODEL.md §4N): the step is -B⁻¹f (the printed +B⁻¹f/‖h‖ points the
wrong way), and it is the full step (the printed unit step h/‖h‖, with which the printed
u = (P(x_{k+1}) - x̂*)/(hᵀh) is not the Broyden update, mostly fails to converge). For a full
step B_k h_k = -f_k, so u = (f_{k+1} - f_k - B_k h_k)/(hᵀh) reduces to the printed
(P(x_{k+1}) - x̂*)/(hᵀh); when the box projection Π shortens a step, the general form is used.
``variant="thesis"`` runs Algorithm 3 literally, for comparison.

The solver knows nothing of muscles: the fine model, the parameter extraction and the norm are
arguments. Its muscle applications (the coarse models of Ch 9.2) are
:mod:`hillmj.reconstruction.coarse` and :func:`hillmj.reconstruction.methods.asm.reconstruct_asm`;
the random linear system of Example 9.1.9 is :mod:`hillmj.examples.linear_system`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._deprecated import forward_names
from .ocp import OptimizerStatus

__all__ = ["ASMIteration", "ASMSolution", "aggressive_space_mapping"]


@dataclass(frozen=True)
class ASMIteration:
    """One ASM iterate.

    Attributes:
        iteration: k (0 = the coarse optimum x̂* as starting point).
        residual_norm: ‖P(x_k) - x̂*‖ (the stopping quantity of Algorithm 3).
        fine_cost: ‖F(x_k) - y‖ in the same norm (the fine model's misfit), if a target is given.
        step_norm: ‖x_k - x_{k-1}‖ (0 for k = 0).
        wall_time_s: seconds since the start.
    """

    iteration: int
    residual_norm: float
    fine_cost: float
    step_norm: float
    wall_time_s: float

    @property
    def objective(self) -> float:
        return self.fine_cost


@dataclass(frozen=True, eq=False)
class ASMSolution:
    """Result of :func:`aggressive_space_mapping`.

    Attributes:
        x: the returned control (the last iterate, or the one with the least fine cost if
            ``keep="best"``).
        x_hat_star: the coarse optimum x̂*.
        residual_norm, fine_cost: at x.
        iterations: Broyden steps taken; n_fine_evaluations: fine model calls.
        status, message: why it stopped; converged: the stopping test (``tol`` on the coarse
            residual, or ``fine_tol`` on the fine misfit) was met.
        log: every iterate.
        wall_time_s: seconds.
        fine_output: F(x).
        iterate: the index k of x in the log.
    """

    x: np.ndarray
    x_hat_star: np.ndarray
    residual_norm: float
    fine_cost: float
    iterations: int
    n_fine_evaluations: int
    status: OptimizerStatus
    message: str
    log: tuple[ASMIteration, ...]
    wall_time_s: float
    fine_output: np.ndarray
    iterate: int

    @property
    def converged(self) -> bool:
        return self.status is OptimizerStatus.CONVERGED


def _euclidean(v: np.ndarray) -> float:
    return float(np.linalg.norm(v))


def aggressive_space_mapping(
    fine: Callable[[np.ndarray], np.ndarray],
    extract: Callable[[np.ndarray], np.ndarray],
    target: np.ndarray,
    *,
    x0: np.ndarray | None = None,
    tol: float = 1e-2,
    max_iterations: int = 100,
    lower: float | np.ndarray = -np.inf,
    upper: float | np.ndarray = np.inf,
    norm: Callable[[np.ndarray], float] = _euclidean,
    keep: str = "last",
    variant: str = "corrected",
    fine_tol: float | None = None,
    stall: int | None = None,
) -> ASMSolution:
    """Algorithm 3 (ASM) with the good Broyden update and the Sherman-Morrison inverse.

    Args:
        fine: the fine model x -> F(x) (pluggable: the reference model, the MuJoCo rig, A x).
        extract: the parameter extraction y -> argmin_x̂ ‖y - C(x̂)‖; P(x) = extract(fine(x)),
            and x̂* = extract(target) is the coarse optimum.
        target: the observation y.
        x0: starting control (default x̂*, as Algorithm 3).
        tol: ε; stop when norm(P(x_k) - x̂*) <= ε.
        max_iterations: N, the step budget.
        lower, upper: box for x (the projection Π; σ ∈ [0, 1] for the muscle).
        norm: the norm ‖·‖ (default Euclidean, as the thesis' linear example).
        keep: ``"last"`` returns x_k at the stop, ``"best"`` the iterate with the least fine
            cost norm(F(x_k) - y) (Broyden iterates are not monotone).
        variant: ``"corrected"`` (full step -B⁻¹f, MODEL.md §4N) or ``"thesis"`` (Algorithm
            3 as printed: x_{k+1} = x_k + h/‖h‖ with h = B⁻¹(P(x_k) - x̂*)).
        fine_tol: if given, the stopping test is on the fine model's misfit instead: stop
            (converged) when norm(F(x_k) - y) <= fine_tol, e.g. a multiple of the noise. Why:
            P(x_k) = x̂* is a statement in the coarse model's parameters; where the coarse
            inverse amplifies noise (the lift's differentiated length) it is met with the fine
            output far from the recording (issue 15: 12 × the noise on the bundled lift), and
            where it is not met the fine output may already fit. ``tol`` then plays no part.
        stall: if given, stop after this many steps in a row without a fine misfit below the
            best so far: Broyden has left the coarse optimum's basin (issue 15's doublet at
            1.03 l_ref) and further steps only cost fine evaluations.
            Default None: the full budget (the Ch 9 reproduction).

    Returns:
        An :class:`ASMSolution` with the iteration log.
    """
    if variant not in ("corrected", "thesis"):
        raise ValueError(f"variant = {variant!r} is invalid: expected 'corrected' or 'thesis'")
    if keep not in ("last", "best"):
        raise ValueError(f"keep = {keep!r} is invalid: expected 'last' or 'best'")
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol = {tol!r} is invalid: expected ε > 0")
    if fine_tol is not None and not (math.isfinite(fine_tol) and fine_tol > 0):
        raise ValueError(f"fine_tol = {fine_tol!r} is invalid: expected a fine misfit > 0")
    if stall is not None and (isinstance(stall, bool) or not isinstance(stall, int) or stall < 1):
        raise ValueError(f"stall = {stall!r} is invalid: expected a number of steps >= 1 or None")
    wall0 = time.perf_counter()
    target = np.asarray(target, dtype=float)
    x_hat_star = np.asarray(extract(target), dtype=float).ravel()
    n = x_hat_star.shape[0]
    lo = np.broadcast_to(np.asarray(lower, dtype=float), (n,))
    hi = np.broadcast_to(np.asarray(upper, dtype=float), (n,))
    x = np.clip(x_hat_star.copy() if x0 is None else np.asarray(x0, dtype=float).ravel(), lo, hi)
    n_fine = 0

    def evaluate(xx):
        nonlocal n_fine
        n_fine += 1
        y = np.asarray(fine(xx), dtype=float)
        return y, np.asarray(extract(y), dtype=float).ravel() - x_hat_star

    y, f = evaluate(x)
    Binv = np.eye(n)
    log = [ASMIteration(0, norm(f), norm(y - target), 0.0, time.perf_counter() - wall0)]
    best = (log[0].fine_cost, x, y, f, 0)
    status, message = OptimizerStatus.MAX_ITERATIONS, f"iteration budget {max_iterations} reached"
    if fine_tol is not None:
        message += f" with ‖F(x_k) - y‖ > {fine_tol:g}"

    def done(entry: ASMIteration) -> str | None:
        if fine_tol is not None:
            return f"‖F(x_k) - y‖ <= {fine_tol:g}" if entry.fine_cost <= fine_tol else None
        return f"‖P(x_k) - x̂*‖ <= ε = {tol:g}" if entry.residual_norm <= tol else None

    k = 0
    for k in range(1, max_iterations + 1):
        if (why := done(log[-1])) is not None:
            status, message = OptimizerStatus.CONVERGED, why
            k -= 1
            break
        if variant == "corrected":
            x_new = np.clip(x - Binv @ f, lo, hi)
            h = x_new - x
        else:
            h = Binv @ f  # Algorithm 3 as printed: h = B⁻¹(P(x_k) - x̂*), x + h/‖h‖
            x_new = np.clip(x + h / np.linalg.norm(h), lo, hi)
        hh_norm2 = float(h @ h)
        if hh_norm2 == 0.0:
            status, message = OptimizerStatus.LINE_SEARCH_FAILED, "the step vanished (the box blocks every direction)"
            k -= 1
            break
        y_new, f_new = evaluate(x_new)
        if not (np.all(np.isfinite(f_new)) and math.isfinite(hh_norm2)):
            status, message = OptimizerStatus.FAILED, f"the iteration diverged (non-finite residual at step {k})"
            break
        # good Broyden, B_{k+1} = B_k + u vᵀ with v = h and u = (Δf - B_k h)/(hᵀh); the
        # thesis' u = (P(x_{k+1}) - x̂*)/(hᵀh) is this for a full step (B_k h = -f_k)
        if variant == "corrected":
            Binv_df = Binv @ (f_new - f)
            Binv_u = (Binv_df - h) / hh_norm2  # B⁻¹u without forming B
        else:
            Binv_u = Binv @ (f_new / hh_norm2)
        vB = h @ Binv  # vᵀB⁻¹
        denom = 1.0 + float(h @ Binv_u)  # 1 + vᵀB⁻¹u
        if abs(denom) < 1e-300 or not math.isfinite(denom):
            status, message = OptimizerStatus.FAILED, "Sherman-Morrison denominator vanished (singular Broyden update)"
            x, y, f = x_new, y_new, f_new
            break
        Binv = Binv - np.outer(Binv_u, vB) / denom  # Eq 9.6
        step = float(np.linalg.norm(x_new - x))
        x, y, f = x_new, y_new, f_new
        log.append(ASMIteration(k, norm(f), norm(y - target), step, time.perf_counter() - wall0))
        if log[-1].fine_cost < best[0]:
            best = (log[-1].fine_cost, x, y, f, k)
        if not np.all(np.isfinite(x)):
            status, message = OptimizerStatus.FAILED, "the iterate became non-finite"
            break
        if stall is not None and k - best[4] >= stall and done(log[-1]) is None:
            message = f"stalled: no fine misfit below iterate {best[4]}'s in {stall} steps"
            break
    else:
        if (why := done(log[-1])) is not None:
            status, message = OptimizerStatus.CONVERGED, why
    if keep == "best":
        _, x, y, f, it = best
    else:
        it = len(log) - 1
    return ASMSolution(
        x=x,
        x_hat_star=x_hat_star,
        residual_norm=norm(f),
        fine_cost=norm(y - target),
        iterations=len(log) - 1,
        n_fine_evaluations=n_fine,
        status=status,
        message=message,
        log=tuple(log),
        wall_time_s=time.perf_counter() - wall0,
        fine_output=y,
        iterate=it,
    )


# deprecated since issue 13: the muscle's space mapping and its coarse models are the
# reconstruction's, Example 9.1.9 is an example
__getattr__ = forward_names(__name__, {
    "hillmj.reconstruction.coarse": ("IsometricCoarseModel", "ConcentricCoarseModel", "EMD_DELAY"),
    "hillmj.reconstruction.methods.asm": ("reconstruct_asm",),
    "hillmj.examples.linear_system": ("linear_system_example",),
})  # fmt: skip
