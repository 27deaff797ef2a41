"""Aggressive space mapping (ASM, thesis Ch 9, Algorithm 3) and its two muscle applications.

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

Muscle cases (Ch 9.2), σ on the recording grid as the control:

* isometric: C(δ, σ̂) = S_δ[σ̂(F_act - F_pas) + F_pas], a linear scaling between the passive
  and the active isometric MTC force at the length (F_act is the σ = 1 equilibrium force:
  "F_max(ℓ_MTC,0)" of Notation 9.2.1 is that force, not the parameter F_max, MODEL.md §5),
  delayed by the EMD δ = 20 ms; P(σ)(t) = (F(σ)(t + δ) - F_pas)/(F_act - F_pas).
* concentric lift of a mass m from l_MTC,0 (thesis: 100 g, 0.97 l_ref): the linear Hill
  coarse model C(σ̂)(t) = l_MTC,0 + t b_rel,0 l_CE,opt (1 - (σ̂ + a_rel,0)/(mg/F_max + a_rel,0)),
  inverted pointwise with the corrected σ̂ = mg/F_max + (F_max a_rel,0 + mg)(l_MTC,0 - l)/(t F_max
  b_rel,0 l_CE,opt) (the thesis' L2868 lacks the +mg/F_max term, MODEL.md §5); by default with the
  isometric EMD shift as well, without which ASM cannot advance the lift-off (see
  :class:`ConcentricCoarseModel`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..equilibrium import find_equilibrium
from ..params import Muscle
from ..protocols import Isometric
from ..recordings import Recording
from .muscle_ocp import ISOMETRIC
from .ocp import OptimizerStatus, trapezoid_weights
from .reconstruct import ForwardModel, ReconstructionResult, finish, prepare

__all__ = [
    "ASMIteration",
    "ASMSolution",
    "aggressive_space_mapping",
    "linear_system_example",
    "IsometricCoarseModel",
    "ConcentricCoarseModel",
    "reconstruct_asm",
    "EMD_DELAY",
]

COARSE_FLOOR = 0.05
"""Lower clip of :func:`coarse_sigma` (see there)."""

EMD_DELAY = 0.020
"""δ of the isometric coarse model [s] (Ch 9.2.1: 20 ms, chosen by trial and error)."""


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
        status, message: why it stopped; converged: residual below the tolerance.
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

    Returns:
        An :class:`ASMSolution` with the iteration log.
    """
    if variant not in ("corrected", "thesis"):
        raise ValueError(f"variant = {variant!r} is invalid: expected 'corrected' or 'thesis'")
    if keep not in ("last", "best"):
        raise ValueError(f"keep = {keep!r} is invalid: expected 'last' or 'best'")
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol = {tol!r} is invalid: expected ε > 0")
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
    k = 0
    for k in range(1, max_iterations + 1):
        if log[-1].residual_norm <= tol:
            status, message = OptimizerStatus.CONVERGED, f"‖P(x_k) - x̂*‖ <= ε = {tol:g}"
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
    else:
        if log[-1].residual_norm <= tol:
            status, message = OptimizerStatus.CONVERGED, f"‖P(x_k) - x̂*‖ <= ε = {tol:g}"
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


def linear_system_example(
    n: int, seed: int, *, tol: float = 1e-2, max_iterations: int = 5000, variant: str = "corrected"
) -> tuple[ASMSolution, np.ndarray]:
    """Example 9.1.7/9.1.9: fine model A x, coarse model D x̂ with D = diag(A).

    A ~ U[-50, 50]^(n×n), y ~ U[-5, 5]^n (the thesis' set-up; it gives no seed). P(x) =
    D⁻¹A x, x̂* = D⁻¹y. Returns (solution, exact A⁻¹y).
    """
    rng = np.random.default_rng(seed)
    A = rng.uniform(-50.0, 50.0, (n, n))
    y = rng.uniform(-5.0, 5.0, n)
    d = np.diag(A).copy()
    sol = aggressive_space_mapping(lambda x: A @ x, lambda v: v / d, y, tol=tol, max_iterations=max_iterations,
                                   variant=variant)  # fmt: skip
    return sol, np.linalg.solve(A, y)


# ------------------------------------------------------------------------------------------
# muscle coarse models


@dataclass(frozen=True, eq=False)
class IsometricCoarseModel:
    """C(δ, σ̂) = S_δ[F_pas + (F_act - F_pas) g(σ̂)] on a time grid (Ch 9.2.1).

    ``g(σ̂) = σ̂`` is the thesis' linear scaling. ``kind="static"`` (a hillmj option) uses
    instead the model's own static input-output curve g(σ̂) = (F_eq(σ̂) - F_pas)/(F_act - F_pas)
    from the isometric equilibria at constant σ̂: for Hatze activation, whose q*(σ) saturates
    near σ ≈ 0.5, the linear coarse model's Jacobian B_0 = I is far from the fine one and ASM
    stalls; the static curve restores it. Outside [0, 1] g is continued linearly.

    Attributes:
        t: grid [s]; delay: δ [s]; f_pas, f_act: passive and active (σ = 1) isometric MTC
        forces [N] at the length; kind: "linear" or "static"; sigma_table, g_table: the
        static curve (kind "static").
    """

    t: np.ndarray
    delay: float
    f_pas: float
    f_act: float
    kind: str = "linear"
    sigma_table: np.ndarray | None = None
    g_table: np.ndarray | None = None

    @classmethod
    def for_muscle(cls, muscle: Muscle, l_mtc: float, t: np.ndarray, delay: float = EMD_DELAY, kind: str = "linear"):
        """F_pas and F_act from the σ = 0 and σ = 1 isometric equilibria at l_mtc."""
        if kind not in ("linear", "static"):
            raise ValueError(f"coarse model kind = {kind!r} is invalid: expected 'linear' (thesis) or 'static'")
        f_pas = find_equilibrium(muscle, l_mtc, 0.0).f_mtc
        f_act = find_equilibrium(muscle, l_mtc, 1.0).f_mtc
        sig = g = None
        if kind == "static":
            sig = np.linspace(0.0, 1.0, 41)
            g = np.array([(find_equilibrium(muscle, l_mtc, float(s)).f_mtc - f_pas) / (f_act - f_pas) for s in sig])
            g = np.maximum.accumulate(g)  # guard: the curve is monotone; rounding must not break it
        return cls(np.asarray(t, dtype=float), float(delay), float(f_pas), float(f_act), kind, sig, g)

    def _g(self, s: np.ndarray) -> np.ndarray:
        if self.kind == "linear":
            return s
        sig, g = self.sigma_table, self.g_table
        lo_slope = (g[1] - g[0]) / (sig[1] - sig[0])
        hi_slope = (g[-1] - g[-2]) / (sig[-1] - sig[-2])
        out = np.interp(s, sig, g)
        out = np.where(s < 0.0, g[0] + lo_slope * s, out)
        return np.where(s > 1.0, g[-1] + hi_slope * (s - 1.0), out)

    def _g_inverse(self, r: np.ndarray) -> np.ndarray:
        if self.kind == "linear":
            return r
        sig, g = self.sigma_table, self.g_table
        lo_slope = (g[1] - g[0]) / (sig[1] - sig[0])
        hi_slope = (g[-1] - g[-2]) / (sig[-1] - sig[-2])
        out = np.interp(r, g, sig)
        out = np.where(r < g[0], (r - g[0]) / lo_slope, out)
        return np.where(r > g[-1], 1.0 + (r - g[-1]) / hi_slope, out)

    def __call__(self, sigma_hat: np.ndarray) -> np.ndarray:
        """The coarse force response [N]: σ̂ delayed by δ, mapped through g, scaled."""
        shifted = np.interp(self.t - self.delay, self.t, np.asarray(sigma_hat, dtype=float))
        return self._g(shifted) * (self.f_act - self.f_pas) + self.f_pas

    def extract(self, force: np.ndarray) -> np.ndarray:
        """argmin_σ̂ ‖C(δ, σ̂) - F‖ = g⁻¹((S_-δ[F] - F_pas)/(F_act - F_pas)) (held at the window end)."""
        ahead = np.interp(self.t + self.delay, self.t, np.asarray(force, dtype=float))
        return self._g_inverse((ahead - self.f_pas) / (self.f_act - self.f_pas))


@dataclass(frozen=True)
class ConcentricCoarseModel:
    """The linear Hill coarse model of Ch 9.2.2 for lifting a mass from l_MTC,0.

    C(σ̂)(t) = l0 + (t - t0) b_rel,0 l_CE,opt (1 - (σ̂(t - δ) + a_rel,0)/(mg/F_max + a_rel,0)).

    The thesis' model has no delay (δ = 0). Before lift-off l = l0 whatever σ was, so its
    extraction is blind to the stimulation that produces the lift-off, and ASM (with B_0 = I,
    "σ acts at once") cannot move the onset earlier: it stalls with the lift-off late (L2 misfit
    ≈ 4.5e-4 on the synthetic 100 g lift, close to the thesis' 4.2e-4). The isometric EMD shift
    δ = 20 ms (a hillmj option, the default of :func:`reconstruct_asm`) fixes this.

    Attributes:
        t: grid [s]; l0: l_MTC,0 [m]; mass [kg]; g [m/s²]; f_max [N]; a_rel0 [-];
        b_rel0 [1/s]; l_ce_opt [m]; delay: δ [s].
    """

    t: np.ndarray
    l0: float
    mass: float
    g: float
    f_max: float
    a_rel0: float
    b_rel0: float
    l_ce_opt: float
    delay: float = 0.0

    @classmethod
    def for_muscle(cls, muscle: Muscle, protocol, t: np.ndarray, delay: float = 0.0):
        ce = muscle.ce
        return cls(np.asarray(t, dtype=float), float(protocol.initial_length(muscle)), float(protocol.mass),
                   float(protocol.g), ce.f_max, ce.a_rel0, ce.b_rel0, ce.l_ce_opt, float(delay))  # fmt: skip

    @property
    def sigma_static(self) -> float:
        """mg/F_max: the σ̂ that holds the weight at zero velocity."""
        return self.mass * self.g / self.f_max

    def __call__(self, sigma_hat: np.ndarray) -> np.ndarray:
        tau = self.t - self.t[0]
        w = self.sigma_static
        s = np.interp(self.t - self.delay, self.t, np.asarray(sigma_hat, dtype=float))
        return self.l0 + tau * self.b_rel0 * self.l_ce_opt * (1.0 - (s + self.a_rel0) / (w + self.a_rel0))

    def extract(self, l_mtc: np.ndarray) -> np.ndarray:
        """σ̂ = mg/F_max + (F_max a_rel,0 + mg)(l0 - l)/(t F_max b_rel,0 l_CE,opt), pointwise
        (corrected, MODEL.md §5) and shifted by δ; at t = t0, where l = l0, the limit mg/F_max."""
        tau = self.t - self.t[0]
        mg = self.mass * self.g
        with np.errstate(divide="ignore", invalid="ignore"):
            s = self.sigma_static + (self.f_max * self.a_rel0 + mg) * (self.l0 - np.asarray(l_mtc, dtype=float)) / (
                tau * self.f_max * self.b_rel0 * self.l_ce_opt
            )
        s = np.where(tau > 0.0, s, self.sigma_static)
        return np.interp(self.t + self.delay, self.t, s) if self.delay else s


def coarse_sigma(
    muscle: Muscle, protocol, t: np.ndarray, target: np.ndarray, floor: float = COARSE_FLOOR
) -> np.ndarray:
    """σ̂ read off the recording through a coarse model, clipped to [floor, 1]: a start for the
    optimisers that already has the stimulation's timing and level.

    Isometric: the static equilibrium curve with the 20 ms EMD shift; concentric: the linear
    Hill model, shifted likewise. Why not the thesis' σ0 = 0.5: with Hatze activation the
    sensitivity of q to σ vanishes at rest (dq/du = ν u^(ν-1) = 0 at u = 0), so a first
    Gauss-Newton step that overshoots a weak target to σ ≡ 0 lands on a stationary point with
    zero gradient (measured on the bundled ramp and doublet recordings: F RMSE 10 N after one
    step). ``floor`` keeps the start off that point.
    """
    t = np.asarray(t, dtype=float)
    if isinstance(protocol, Isometric):
        model = IsometricCoarseModel.for_muscle(muscle, protocol.initial_length(muscle), t, EMD_DELAY, "static")
    else:
        model = ConcentricCoarseModel.for_muscle(muscle, protocol, t, EMD_DELAY)
    return np.clip(model.extract(np.asarray(target, dtype=float)), floor, 1.0)


# ------------------------------------------------------------------------------------------
# the uniform entry point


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
        muscle, protocol, recording: as :func:`hillmj.control.reconstruct_ocp` (isometric force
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
        output_scale, engine: as :func:`~hillmj.control.reconstruct_ocp`; the engine also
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
