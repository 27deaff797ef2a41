"""The coarse models of aggressive space mapping for the muscle (thesis Ch 9.2), σ on the
recording grid as the control, and the coarse-model start σ̂ the optimisers use.

* isometric: C(δ, σ̂) = S_δ[σ̂(F_act - F_pas) + F_pas], a linear scaling between the passive
  and the active isometric MTC force at the length (F_act is the σ = 1 equilibrium force:
  "F_max(ℓ_MTC,0)" of Notation 9.2.1 is that force, not the parameter F_max, MODEL.md §5),
  delayed by the EMD δ = 20 ms; P(σ)(t) = (F(σ)(t + δ) - F_pas)/(F_act - F_pas).
* both (a hillmj coarse model, issue 15, :class:`GridCoarseModel`): the reference model itself,
  RK4 on every r-th sample of the recording, with the α∫σ² term of Eq 7.18 in its parameter
  extraction, which is a bounded Gauss-Newton solve. It has what the linear scalings lack:
  Hatze's saturation and length dependence, the tendon's and the lift's dynamics.
* concentric lift of a mass m from l_MTC,0 (thesis: 100 g, 0.97 l_ref): the linear Hill
  coarse model C(σ̂)(t) = l_MTC,0 + t b_rel,0 l_CE,opt (1 - (σ̂ + a_rel,0)/(mg/F_max + a_rel,0)),
  inverted pointwise with the corrected σ̂ = mg/F_max + (F_max a_rel,0 + mg)(l_MTC,0 - l)/(t F_max
  b_rel,0 l_CE,opt) (the thesis' L2868 lacks the +mg/F_max term, MODEL.md §5); by default with the
  isometric EMD shift as well, without which ASM cannot advance the lift-off (see
  :class:`ConcentricCoarseModel`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..control.ocp import TrackingProblem, solve_tracking, trapezoid_weights
from ..equilibrium import find_equilibrium
from ..params import Muscle
from ..protocols import Isometric, Prescribed
from .muscle_ocp import MuscleSystem
from .problem import Prepared

__all__ = [
    "IsometricCoarseModel",
    "ConcentricCoarseModel",
    "GridCoarseModel",
    "coarse_sigma",
    "initial_sigma",
    "EMD_DELAY",
    "COARSE_FLOOR",
]

COARSE_FLOOR = 0.05
"""Lower clip of :func:`coarse_sigma` (see there)."""

EMD_DELAY = 0.020
"""δ of the isometric coarse model [s] (Ch 9.2.1: 20 ms, chosen by trial and error)."""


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
    Hill model, shifted likewise; prescribed: the static curve at the initial length (a start
    only: a stretch's eccentric force reads as a higher σ̂, a shortening's as a lower one). Why not the thesis' σ0 = 0.5: with Hatze activation the
    sensitivity of q to σ vanishes at rest (dq/du = ν u^(ν-1) = 0 at u = 0), so a first
    Gauss-Newton step that overshoots a weak target to σ ≡ 0 lands on a stationary point with
    zero gradient (measured on the bundled ramp and doublet recordings: F RMSE 10 N after one
    step). ``floor`` keeps the start off that point.
    """
    t = np.asarray(t, dtype=float)
    if isinstance(protocol, (Isometric, Prescribed)):
        model = IsometricCoarseModel.for_muscle(muscle, protocol.initial_length(muscle), t, EMD_DELAY, "static")
    else:
        model = ConcentricCoarseModel.for_muscle(muscle, protocol, t, EMD_DELAY)
    return np.clip(model.extract(np.asarray(target, dtype=float)), floor, 1.0)


def initial_sigma(sigma0, muscle: Muscle, protocol, prep: Prepared) -> np.ndarray:
    """The optimisers' start on the (internal) grid: a number, samples on the grid or at the
    recording's samples (interpolated linearly onto the grid), or ``"coarse"``."""
    if isinstance(sigma0, str):
        if sigma0 != "coarse":
            raise ValueError(f"sigma0 = {sigma0!r} is invalid: expected a number in [0, 1], samples or 'coarse'")
        return coarse_sigma(muscle, protocol, prep.t, prep.target)
    s0 = np.asarray(sigma0, dtype=float).ravel()
    if s0.shape != prep.t.shape and s0.shape == prep.sample_t.shape:
        s0 = np.interp(prep.t, prep.sample_t, s0)
    s0 = np.broadcast_to(s0, prep.t.shape).astype(float)
    return checked_sigma0(s0)


def checked_sigma0(s0: np.ndarray) -> np.ndarray:
    """σ0 samples, refused (not clipped) unless all are numbers in [0, 1]."""
    bad = ~(np.isfinite(s0) & (s0 >= 0.0) & (s0 <= 1.0))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        where = "" if s0.size == 1 or np.all(s0 == s0.flat[0]) else f" (sample {k})"
        raise ValueError(f"sigma0 = {float(s0.flat[k])!r}{where} is invalid: expected a stimulation in [0, 1]")
    return s0


@dataclass(frozen=True, eq=False)
class GridCoarseModel:
    """The reference model as its own coarse model: RK4 on every ``factor``-th sample of the
    recording grid (a hillmj coarse model, issue 15).

    Why: the thesis' coarse models (:class:`IsometricCoarseModel`, :class:`ConcentricCoarseModel`)
    are linear in σ̂, while Hatze's activation saturates (σ = 0.3 gives 79 % of the σ = 1 force
    at l_ref) and depends on the CE length; with them B_0 = I is far from the Jacobian of
    P(F(σ)) and Broyden stalls or diverges (J = 2.0, force RMSE 30 × the noise on
    iso_clean_1.00). The same equations on a grid ``factor`` times coarser have the fine model's
    saturation, length dependence and dynamics, so P(F(σ)) ≈ σ and B_0 = I is close; they differ
    from the fine model (adaptive integration, σ linear on the recording grid) only by the
    discretisation, which ASM corrects. Factor 3 (6 ms at 500 Hz) is about as coarse as explicit
    RK4 stays stable through the relaxation (at 8 ms the CE overshoots Hatze's pole ℓ_ρ).

    The control x̂ lives on the coarse grid ``t_coarse``; the fine model gets it interpolated
    linearly (:meth:`to_fine`). The extraction is the regularised tracking problem
    ½∫((C(x̂) - D y)/y_scale)² + α/2∫x̂² with x̂ ∈ [0, 1] (Eq 7.18 on the coarse grid), solved by
    projected Gauss-Newton, so the coarse optimum is not noise differentiated: D averages the
    recording over each coarse node's samples (a boxcar, which lowers the noise by √factor).

    Attributes:
        t: the recording grid [s]; nodes: indices of the coarse nodes in it (every
        ``factor``-th, and the last); system: the :class:`MuscleSystem` on ``t[nodes]``;
        alpha: α of the extraction; output_scale: y_scale.
    """

    t: np.ndarray
    nodes: np.ndarray
    system: MuscleSystem
    alpha: float
    output_scale: float

    @classmethod
    def for_muscle(cls, muscle: Muscle, protocol, t: np.ndarray, *, factor: int = 3, alpha: float = 0.1,
                   output_scale: float = 1.0) -> GridCoarseModel:  # fmt: skip
        t = np.asarray(t, dtype=float)
        if not (isinstance(factor, (int, np.integer)) and factor >= 1):
            raise ValueError(f"coarse grid factor = {factor!r} is invalid: expected an integer >= 1")
        nodes = np.arange(0, t.shape[0], int(factor))
        if nodes[-1] != t.shape[0] - 1:
            nodes = np.append(nodes, t.shape[0] - 1)
        return cls(t, nodes, MuscleSystem(muscle, protocol, t[nodes]), float(alpha), float(output_scale))

    @property
    def t_coarse(self) -> np.ndarray:
        return self.t[self.nodes]

    @property
    def noise_factor(self) -> float:
        """√(samples averaged per node): the noise of D y is the recording's divided by this."""
        return math.sqrt(self.t.shape[0] / self.nodes.shape[0])

    def to_fine(self, x: np.ndarray) -> np.ndarray:
        """x̂ on the coarse grid -> σ on the recording grid (linear, as every σ is replayed)."""
        return np.interp(self.t, self.t_coarse, np.asarray(x, dtype=float))

    def decimate(self, y: np.ndarray) -> np.ndarray:
        """D y: the mean of the recording samples nearest each coarse node."""
        y = np.asarray(y, dtype=float)
        edges = np.concatenate([[0], (self.nodes[1:] + self.nodes[:-1] + 1) // 2, [y.shape[0]]])
        return np.add.reduceat(y, edges[:-1]) / np.diff(edges)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The coarse output on the coarse grid."""
        return self.system.simulate(np.asarray(x, dtype=float)[:, None])[1][:, 0]

    def solve(self, target_coarse: np.ndarray, start: np.ndarray, alpha: float | None = None, *,
              gtol: float = 1e-3, ftol: float = 1e-5, max_iterations: int = 50):  # fmt: skip
        """The regularised coarse optimum for a target on the coarse grid, from ``start``: the
        :class:`~hillmj.control.ocp.TrackingSolution` of projected Gauss-Newton. The tolerances
        are 10× the adjoint method's: J has settled to 4 digits by then, the last digits cost
        half the iterations, and ASM corrects what the coarse model gets wrong anyway."""
        problem = TrackingProblem(self.system, np.asarray(target_coarse, dtype=float),
                                  alpha=self.alpha if alpha is None else float(alpha), lower=0.0, upper=1.0,
                                  output_weights=[1.0 / self.output_scale**2])  # fmt: skip
        return solve_tracking(problem, np.clip(np.asarray(start, dtype=float), 0.0, 1.0)[:, None],
                              max_iterations=max_iterations, gtol=gtol, ftol=ftol)  # fmt: skip

    def misfit(self, x: np.ndarray, target_coarse: np.ndarray) -> float:
        """RMS of C(x̂) - D y over the coarse grid (trapezoidal)."""
        w = trapezoid_weights(self.t_coarse)
        r = self(x) - target_coarse
        return float(np.sqrt(np.sum(w * r * r) / (self.t_coarse[-1] - self.t_coarse[0])))
