"""Aggressive space mapping as a reconstruction method (thesis Ch 9.2): the general solver
(:func:`hillmj.control.asm.aggressive_space_mapping`) with the muscle's coarse models
(:mod:`hillmj.reconstruction.coarse`) and the reference model, or the MuJoCo rig, as fine model.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ...control.asm import aggressive_space_mapping
from ...control.ocp import InvalidStateError, trapezoid_weights
from ...params import Muscle
from ...recordings import Recording
from ..coarse import (
    COARSE_FLOOR,
    EMD_DELAY,
    ConcentricCoarseModel,
    GridCoarseModel,
    IsometricCoarseModel,
    coarse_sigma,
)
from ..engines import ForwardModel
from ..muscle_ocp import CONCENTRIC, ISOMETRIC, PRESCRIBED
from ..problem import ReconstructionResult, finish, prepare

__all__ = ["reconstruct_asm", "FINE_TOL_NOISE", "COARSE_MODELS", "STALL_STEPS"]

COARSE_MODELS = ("linear", "static", "model")
"""``coarse=``: the thesis' linear scalings (``"linear"``; isometric ``"static"`` uses the static
force-σ curve instead), or the reference model on a coarser grid (``"model"``,
:class:`~hillmj.reconstruction.coarse.GridCoarseModel`; isometric and concentric)."""

FINE_TOL_NOISE = 1.4
"""``fine_tol="noise"``: stop when the fine output's RMS misfit is this multiple of the
recording's estimated noise: the quality bar of issue 15 (1.5 × the noise) with a margin for
the estimate's own error (0.0513 N for the true 0.05 N on iso_clean_0.94, where a fit at 1.49 ×
the estimate is 1.53 × the true noise: benchmarks/bench_asm_bundled.py lists both)."""


def reconstruct_asm(
    muscle: Muscle,
    protocol,
    recording: Recording,
    *,
    alpha: float = 0.1,
    tol: float | None = None,
    max_iterations: int = 30,
    delay: float = EMD_DELAY,
    concentric_delay: float = EMD_DELAY,
    coarse: str = "linear",
    keep: str = "best",
    fine_tol: float | str | None = None,
    grid_factor: int | None = None,
    coarse_alpha: float | str | None = None,
    fine: ForwardModel | None = None,
    output_scale: float | None = None,
    engine: ForwardModel | None = None,
) -> ReconstructionResult:
    """σ*(t) by aggressive space mapping (Ch 9) on the recording grid.

    Args:
        muscle, protocol, recording: as :func:`~hillmj.reconstruction.methods.ocp.reconstruct_ocp` (isometric force
            or concentric MTC length).
        alpha: α used only for the uniform objective report (ASM has no regularisation term;
            the iteration budget plays that role).
        tol: ε on the RMS of P(σ_k) - σ̂* (in units of σ̂). Default: 1.5× the recording's noise
            mapped into σ̂ units, at least 1e-3.
        max_iterations: step budget (thesis: 10 for isometric, 8 for concentric).
        delay: the EMD δ of the isometric coarse model [s].
        concentric_delay: δ of the concentric coarse model [s]; 0 is the thesis' model (see
            :class:`ConcentricCoarseModel`).
        coarse: ``"linear"`` (thesis: the linear scaling for forces, the linear Hill model for
            a lift), ``"static"`` (isometric: the model's static σ -> force curve, see
            :class:`IsometricCoarseModel`) or ``"model"`` (the reference model on every
            ``grid_factor``-th sample, :class:`GridCoarseModel`, whose extraction minimises
            the objective J of Eq 7.18 with α = ``coarse_alpha``). ``hillmj reconstruct``
            uses ``"model"``.
        grid_factor: ``coarse="model"``: the coarse grid. Default: every 2nd sample for forces
            (4 ms at 500 Hz; on every 3rd RK4 fails in some relaxations, on every 4th in all),
            every sample for a lift, whose tendon-mass oscillation (period ≈ 11 ms) explicit RK4
            does not follow at 4 ms (the coarse optimum then misses the recorded length by 11 ×
            the noise).
        coarse_alpha: ``coarse="model"``: α of the extraction; default ``alpha``, so that ASM
            approximates the minimiser of the J every method is scored with (in ``hillmj
            reconstruct`` the α the discrepancy principle chose, as the direct method gets it);
            ``"discrepancy"``: its own, by the discrepancy principle on the coarse model.
        keep: ``"best"`` (default: the iterate with the least fine misfit) or ``"last"``.
        fine_tol: stop on the fine model's output misfit instead of the coarse residual: an
            RMS in output units (N or m), or ``"noise"``: :data:`FINE_TOL_NOISE` × the
            recording's estimated noise. Default None: the thesis' test on P(σ_k) - σ̂* (the
            Ch 9 reproduction). ``hillmj reconstruct`` uses ``"noise"``, so that ASM reports
            "converged" only where its σ* reproduces the recording to the noise.
        fine: the fine model σ -> output (default: the reference model; the MuJoCo rig plugs
            in here).
        output_scale, engine: as :func:`~hillmj.reconstruction.methods.ocp.reconstruct_ocp`; the engine also
            serves as the fine model if ``fine`` is not given.
    """
    if coarse not in COARSE_MODELS:
        raise ValueError(f"coarse = {coarse!r} is invalid: expected one of {', '.join(COARSE_MODELS)}")
    prep = prepare(muscle, protocol, recording, alpha=alpha, output_scale=output_scale, engine=engine)
    t = prep.t
    fine_model = fine if fine is not None else prep.engine
    fine_eps = _fine_tolerance(fine_tol, prep.noise_std)
    if coarse == "model":
        return _asm_on_grid(prep, recording, fine_model, tol=tol, max_iterations=max_iterations, keep=keep,
                            fine_eps=fine_eps, factor=grid_factor, coarse_alpha=coarse_alpha)  # fmt: skip
    if prep.mode == PRESCRIBED:
        raise NotImplementedError(
            f"ASM's coarse model {coarse!r} (thesis Ch 9) is for an isometric force or a lift; along a recorded "
            "length use coarse='model' (hillmj reconstruct's default; hillmj asm --coarse model)"
        )
    if prep.mode == ISOMETRIC:
        model = IsometricCoarseModel.for_muscle(muscle, protocol.initial_length(muscle), t, delay, coarse)
        noise_sigma = prep.noise_std / abs(model.f_act - model.f_pas)
        coarse_name = (
            "linear scaling F_pas + σ̂(F_act - F_pas)" if coarse == "linear" else "static equilibrium curve F_eq(σ̂)"
        ) + f", EMD delay {delay * 1e3:g} ms"
    else:
        model = ConcentricCoarseModel.for_muscle(muscle, protocol, t, concentric_delay)
        tau = np.maximum(t - t[0], t[1] - t[0])
        gain = (model.f_max * model.a_rel0 + model.mass * model.g) / (model.f_max * model.b_rel0 * model.l_ce_opt)
        noise_sigma = prep.noise_std * gain * float(np.sqrt(np.mean(1.0 / tau**2)))
        coarse_name = (
            f"linear Hill model with rigid tendon (Ch 9.2.2), corrected inverse, delay {concentric_delay * 1e3:g} ms"
        )
    w = trapezoid_weights(t)
    duration = float(t[-1] - t[0])

    def rms(v):
        return float(np.sqrt(np.sum(w * v * v) / duration))

    eps = max(1.5 * noise_sigma, 1e-3) if tol is None else float(tol)
    wall0 = time.perf_counter()
    sol = aggressive_space_mapping(
        fine_model, model.extract, prep.target, tol=eps, max_iterations=max_iterations, lower=0.0, upper=1.0,
        norm=rms, keep=keep, fine_tol=fine_eps,
    )  # fmt: skip
    wall = time.perf_counter() - wall0
    return finish(
        prep,
        recording,
        method="asm",
        sigma=sol.x,
        iterations=sol.iterations,
        n_model_evaluations=sol.n_fine_evaluations,
        wall_time_s=wall,
        status=sol.status.value,
        message=sol.message + (f"; returned iterate {sol.iterate}" if keep == "best" else ""),
        log=sol.log,
        internal_objective=sol.fine_cost,
        details={
            "coarse_model": coarse_name,
            "sigma_coarse_optimum": sol.x_hat_star,
            "coarse_output": model(sol.x_hat_star),
            "tolerance": eps,
            "fine_tolerance": fine_eps,
            "returned_iterate": sol.iterate,
            "fine_l2_misfit": float(np.sqrt(np.sum(w * (sol.fine_output - prep.target) ** 2))),
        },
        raw=sol,
    )


def _fine_tolerance(fine_tol: float | str | None, noise_std: float) -> float | None:
    if not isinstance(fine_tol, str):
        return None if fine_tol is None else float(fine_tol)
    if fine_tol != "noise":
        raise ValueError(f"fine_tol = {fine_tol!r} is invalid: expected a misfit > 0, 'noise' or None")
    if not noise_std > 0:
        raise ValueError(
            f"fine_tol = 'noise' needs a noise estimate, but the recording's is {noise_std!r}: give fine_tol as a number"
        )
    return FINE_TOL_NOISE * noise_std


def _coarse_alpha(model: GridCoarseModel, target_c: np.ndarray, start: np.ndarray, noise_std: float,
                  bisections: int = 5):  # fmt: skip
    """α of the coarse extraction by the discrepancy principle on the coarse model (as
    :func:`~hillmj.reconstruction.methods.ocp.discrepancy_alpha` does on the fine one): the
    largest α in 1e-4..1 whose coarse fit reaches the noise of D y (the recording's noise /
    √samples per node), or just above the best coarse fit where the discretisation keeps it
    from the noise. Returns (α, x̂ at α, its TrackingSolution, [(α, coarse misfit)] of every solve)."""
    trials = []

    def solve(a, x0):
        sol = model.solve(target_c, x0, a)
        x = sol.controls[:, 0]
        trials.append((a, model.misfit(x, target_c)))
        return x, sol

    lo_a, hi_a = 1e-4, 1.0
    low, low_sol = solve(lo_a, start)
    target = max(noise_std / model.noise_factor, 1.02 * trials[-1][1])
    high, high_sol = solve(hi_a, np.maximum(low, COARSE_FLOOR))
    if trials[-1][1] <= target:
        return hi_a, high, high_sol, trials
    best, best_sol, best_a = low, low_sol, lo_a
    a, b = math.log(lo_a), math.log(hi_a)
    for _ in range(bisections):
        mid = math.exp(0.5 * (a + b))
        x, sol = solve(mid, np.maximum(best, COARSE_FLOOR))
        if trials[-1][1] <= target:
            best, best_sol, best_a, a = x, sol, mid, math.log(mid)
        else:
            b = math.log(mid)
    return best_a, best, best_sol, trials


STALL_STEPS = 2
"""``coarse="model"`` with ``fine_tol``: a level stops after this many Broyden steps without a
better fine fit, and ASM goes on on the next finer grid (see :func:`_asm_on_grid`)."""


def _asm_on_grid(prep, recording, fine_model, *, tol, max_iterations, keep, fine_eps, factor, coarse_alpha):
    """ASM with the reference model on a coarser grid as coarse model (:class:`GridCoarseModel`).

    The controls x live on the coarse grid, the fine model is driven by their linear
    interpolation; P(y) is the regularised coarse optimum for D y, warm-started from the control
    whose output y is (P(F(x)) ≈ x, so the start is near). Where explicit RK4 fails on the
    coarse grid (a CE overshooting Hatze's pole in a fast relaxation), the next finer grid is
    used, down to the recording's own.

    With ``fine_tol`` the grids are levels: where a level's ASM ends without the fine fit
    (its budget spent, or :data:`STALL_STEPS` steps without progress: Broyden left the coarse
    optimum's basin), ASM starts again on the next finer grid, its extraction warm-started from
    the best σ so far, down to the recording's own grid. That finest coarse model is the
    reference model on the fine grid, so against the reference model as fine model its coarse
    optimum is the adjoint method's at the same α: the last level is there for the recording
    the coarse grid cannot represent (issue 15: the doublet at 1.03 l_ref), and the result says
    which level it came from. The best fit over all levels is returned.
    """
    t = prep.t
    muscle, protocol = prep.muscle, prep.protocol
    wall0 = time.perf_counter()
    start_fine = coarse_sigma(muscle, protocol, t, prep.target)
    if factor is None:
        factor = 1 if prep.mode == CONCENTRIC else 2
    levels, best = [], None
    for f in range(int(factor), 0, -1):
        model = GridCoarseModel.for_muscle(muscle, protocol, t, factor=f, output_scale=prep.output_scale)
        try:
            run = _asm_grid_run(prep, fine_model, model, start_fine, tol, max_iterations, keep, fine_eps, coarse_alpha)
        except InvalidStateError:
            if f == 1:
                raise
            levels.append({"grid_factor": f, "status": "RK4 failed"})
            continue
        sol = run["sol"]
        status = "stalled" if sol.message.startswith("stalled") else sol.status.value
        levels.append({"grid_factor": f, "status": status, "iterations": sol.iterations,
                       "coarse_solves": run["coarse_solves"], "fine_evaluations": sol.n_fine_evaluations,
                       "fine_misfit": sol.fine_cost})  # fmt: skip
        if best is None or sol.fine_cost < best["sol"].fine_cost:
            best = run
        if fine_eps is None or sol.converged:
            break
        start_fine = best["model"].to_fine(best["sol"].x)
    return _asm_grid_result(prep, recording, best, levels, keep, tol, fine_eps, time.perf_counter() - wall0)


def _asm_grid_run(prep, fine_model, model, start_fine, tol, max_iterations, keep, fine_eps, coarse_alpha):
    """One level of :func:`_asm_on_grid`: the coarse optimum x̂* and ASM from it."""
    t, tc = prep.t, model.t_coarse
    target_c = model.decimate(prep.target)
    start_c = np.interp(tc, t, start_fine)
    if isinstance(coarse_alpha, str):
        if coarse_alpha != "discrepancy":
            raise ValueError(f"coarse_alpha = {coarse_alpha!r} is invalid: expected α > 0, 'discrepancy' or None")
        alpha_c, x_star, _, trials = _coarse_alpha(model, target_c, start_c, prep.noise_std)
        how = "by the discrepancy principle on the coarse model"
    else:
        alpha_c = prep.alpha if coarse_alpha is None else float(coarse_alpha)
        if not (math.isfinite(alpha_c) and alpha_c > 0):
            raise ValueError(f"coarse_alpha = {coarse_alpha!r} is invalid: expected α > 0, 'discrepancy' or None")
        x_star = model.solve(target_c, start_c, alpha_c).controls[:, 0]
        trials = [(alpha_c, model.misfit(x_star, target_c))]
        how = "as scored" if coarse_alpha is None else "given"
    model = dataclasses.replace(model, alpha=alpha_c)
    n_coarse = [len(trials)]
    last_x = [x_star]

    def fine(x):
        last_x[0] = np.asarray(x, dtype=float)
        return fine_model(model.to_fine(x))

    def extract(y):
        if y is prep.target:  # x̂* = P(y): the discrepancy search solved it
            return x_star
        n_coarse[0] += 1
        return model.solve(model.decimate(y), last_x[0]).controls[:, 0]

    w_f, w_c = trapezoid_weights(t), trapezoid_weights(tc)

    def rms(v):
        w, g = (w_f, t) if v.shape[0] == t.shape[0] else (w_c, tc)
        return float(np.sqrt(np.sum(w * v * v) / (g[-1] - g[0])))

    sol = aggressive_space_mapping(
        fine, extract, prep.target, tol=1e-2 if tol is None else float(tol), max_iterations=max_iterations,
        lower=0.0, upper=1.0, norm=rms, keep=keep, fine_tol=fine_eps,
        stall=None if fine_eps is None else STALL_STEPS,
    )  # fmt: skip
    return {"sol": sol, "model": model, "x_star": x_star, "alpha": alpha_c, "how": how, "trials": trials,
            "coarse_solves": n_coarse[0]}  # fmt: skip


def _asm_grid_result(prep, recording, run, levels, keep, tol, fine_eps, wall):
    sol, model, alpha_c = run["sol"], run["model"], run["alpha"]
    t, tc = prep.t, model.t_coarse
    w_f = trapezoid_weights(t)
    factor = model.nodes[1] - model.nodes[0]
    done = [lv for lv in levels if "iterations" in lv]
    coarse_solves = sum(lv["coarse_solves"] for lv in done)
    grid = f"every {factor} sample"
    if len(levels) > 1:
        grid += " (" + ", ".join(_level_text(lv, prep.noise_std) for lv in levels) + ")"
    return finish(
        prep,
        recording,
        method="asm",
        sigma=model.to_fine(sol.x),
        iterations=sum(lv["iterations"] for lv in done),
        n_model_evaluations=sum(lv["fine_evaluations"] for lv in done),
        wall_time_s=wall,
        status=sol.status.value,
        message=sol.message
        + (f"; returned iterate {sol.iterate}" if keep == "best" else "")
        + f"; coarse α = {alpha_c:.3g} ({run['how']}), {coarse_solves} coarse solves; coarse grid {grid}",
        log=sol.log,
        internal_objective=sol.fine_cost,
        details={
            "coarse_model": f"the reference model, RK4 on {grid} ({(tc[1] - tc[0]) * 1e3:.3g} ms), "
            f"extraction with α∫σ², α = {alpha_c:.3g}",
            "sigma_coarse_optimum": model.to_fine(run["x_star"]),
            "coarse_output": np.interp(t, tc, model(run["x_star"])),
            "coarse_alpha": alpha_c,
            "coarse_alpha_trials": tuple(run["trials"]),
            "coarse_solves": coarse_solves,
            "grid_factor": int(factor),
            "levels": tuple(levels),
            "tolerance": 1e-2 if tol is None else float(tol),
            "fine_tolerance": fine_eps,
            "returned_iterate": sol.iterate,
            "fine_l2_misfit": float(np.sqrt(np.sum(w_f * (sol.fine_output - prep.target) ** 2))),
        },
        raw=sol,
    )


def _level_text(level: dict, noise_std: float) -> str:
    text = f"every {level['grid_factor']}: {level['status']}"
    if "iterations" in level:
        text += f" after {level['iterations']} steps"
        if noise_std > 0:
            text += f" at {level['fine_misfit'] / noise_std:.2f} × the noise"
    return text
