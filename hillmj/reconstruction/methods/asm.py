"""Aggressive space mapping as a reconstruction method (thesis Ch 9.2): the general solver
(:func:`hillmj.control.asm.aggressive_space_mapping`) with the muscle's coarse models
(:mod:`hillmj.reconstruction.coarse`) and the reference model, or the MuJoCo rig, as fine model.
"""

from __future__ import annotations

import time

import numpy as np

from ...control.asm import aggressive_space_mapping
from ...control.ocp import trapezoid_weights
from ...params import Muscle
from ...recordings import Recording
from ..coarse import EMD_DELAY, ConcentricCoarseModel, IsometricCoarseModel
from ..engines import ForwardModel
from ..muscle_ocp import ISOMETRIC
from ..problem import ReconstructionResult, finish, prepare

__all__ = ["reconstruct_asm"]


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
        coarse: isometric coarse model, ``"linear"`` (thesis) or ``"static"`` (the model's
            static σ -> force curve, see :class:`IsometricCoarseModel`).
        keep: ``"best"`` (default: the iterate with the least fine misfit) or ``"last"``.
        fine: the fine model σ -> output (default: the reference model; the MuJoCo rig plugs
            in here).
        output_scale, engine: as :func:`~hillmj.reconstruction.methods.ocp.reconstruct_ocp`; the engine also
            serves as the fine model if ``fine`` is not given.
    """
    prep = prepare(muscle, protocol, recording, alpha=alpha, output_scale=output_scale, engine=engine)
    t = prep.t
    fine_model = fine if fine is not None else prep.engine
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
        norm=rms, keep=keep,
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
            "returned_iterate": sol.iterate,
            "fine_l2_misfit": float(np.sqrt(np.sum(w * (sol.fine_output - prep.target) ** 2))),
        },
        raw=sol,
    )
