"""A general solver for tracking-type optimal control problems (thesis Ch 6-8), first
discretised then optimised consistently: the discrete adjoint of the forward scheme.

The problem (thesis Eq 6.2/6.3, 7.18/7.19, 8.1, 8.7) on a time grid t_0 < ... < t_N:

    min_σ  J(σ) = ½ Σ_i w_i Σ_j W_j (y_ij - ȳ_ij)²  +  α/2 Σ_i w_i Σ_k σ_ik²
    s.t.   x_{i+1} = Π(Φ_h(t_i, x_i, σ_i, σ_{i+1})),   x_0 given,   y_i = g(t_i, x_i, σ_i),
           lower <= σ <= upper,

with w_i the trapezoidal quadrature weights of the grid (so J approximates the integrals of
the thesis: ½‖y - ȳ‖²_L2 + α/2‖σ‖²_L2, *not* the plain grid sums behind the thesis' printed
numbers, MODEL.md §4M), W_j output weights, Φ_h one classical Runge-Kutta (RK4) step with the
control interpolated linearly between grid values, and Π an optional projection (used for
the unilateral table contact of the concentric experiment).

The reduced gradient dJ/dσ is computed by the discrete adjoint of exactly this scheme: one
forward sweep evaluating the stage Jacobians A = ∂f/∂x and B = ∂f/∂σ and condensing them per
step into δx_{i+1} = Φ_i δx_i + Γ_a,i δσ_i + Γ_b,i δσ_{i+1} (:func:`rk4_condense`), one
backward sweep. It therefore equals the derivative of the discretised J (finite differences of
J agree to rounding), which is what makes Newton-type methods with line searches converge
reliably. The same buffers give tangent-linear sweeps, so Gauss-Newton Hessian products cost
two cheap sweeps and no model evaluation. The sweep buffers ``(X, Y, Φ, Γ_a, Γ_b, C, D)`` are
the interface between a system and the solver.
The adjoint at grid node i, p_i = ∂J/∂x_i, is the discrete analogue of minus the thesis'
co-state λ(t_i) (Theorem 6.2.1: λ̇ = -λ∂_x f + ∂_x j, λ(T) = 0, ∂_σ j = λ∂_σ f); results
report λ = -p in the thesis' sign convention.

A system supplies compiled (numba ``njit``) functions

    rhs(t, x, u, theta, dx, A, B) -> int        dx = f, A = ∂f/∂x (n×n), B = ∂f/∂u (n×m);
                                                  return 0, or >= 10 for an invalid state
    output(t, x, u, theta, y, C, D) -> int      y = g, C = ∂g/∂x (p×n), D = ∂g/∂u (p×m)
    project(x, theta, P) -> None                 x <- Π(x) in place, P = Π'(x) (n×n)

where ``theta`` is a float64 parameter array. The forward loop takes these functions as
arguments (numba compiles one specialisation per system and process).

Three optimisers work on the discretised control, all monotone in J: projected Gauss-Newton
with conjugate gradients (the default: 10-40 iterations on the muscle problems), projected L-BFGS-B (scipy), and a projected gradient
method with Barzilai-Borwein steps and an Armijo line search, which is the thesis' update made
convergent (Algorithm 2's σ ← (1-ε)σ + (ε/α)λ_q∂_σf1 is a gradient step of length ε/α;
Ch 8's Step 4 is the same with step δ).
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .errors import InvalidRegularisationError

__all__ = [
    "RK4System",
    "TrackingProblem",
    "TrackingSolution",
    "IterationRecord",
    "OptimizerStatus",
    "solve_tracking",
    "trapezoid_weights",
    "identity_projection",
    "InvalidStateError",
    "Evaluation",
    "METHODS",
    "rk4_stage_state",
    "rk4_stage_control",
    "rk4_combine",
    "adjoint_sweep",
    "tangent_sweep",
    "rk4_condense",
    "rk4_sweep",
    "gauss_newton_apply",
]


class InvalidStateError(FloatingPointError):
    """The forward model reported an invalid state (e.g. a non-finite right-hand side)."""


class OptimizerStatus(enum.Enum):
    """Why an optimisation stopped."""

    CONVERGED = "converged"
    MAX_ITERATIONS = "max_iterations"
    LINE_SEARCH_FAILED = "line_search_failed"
    FAILED = "failed"


def trapezoid_weights(t: np.ndarray) -> np.ndarray:
    """Weights w with Σ w_i f(t_i) the trapezoidal rule for ∫ f dt on the grid t [s]."""
    t = np.asarray(t, dtype=float)
    w = np.zeros_like(t)
    d = np.diff(t)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    return w


@njit(cache=True)
def identity_projection(x, theta, P):
    """Π = identity (no state constraint)."""
    n = x.shape[0]
    for i in range(n):
        for j in range(n):
            P[i, j] = 1.0 if i == j else 0.0


# ------------------------------------------------------------------------------------------
# compiled forward and backward sweeps


@njit(cache=True)
def rk4_stage_state(x, k, s, h, z):
    """z = the state at which RK4 stage s (0..3) is evaluated: x, x + h/2 k1, x + h/2 k2, x + h k3."""
    n = x.shape[0]
    if s == 0:
        for j in range(n):
            z[j] = x[j]
    elif s == 3:
        for j in range(n):
            z[j] = x[j] + h * k[2, j]
    else:
        for j in range(n):
            z[j] = x[j] + 0.5 * h * k[s - 1, j]


@njit(cache=True)
def rk4_stage_control(U, i, s, um):
    """The control at stage s of step i (linear interpolation: u_i, mid-point twice, u_{i+1})."""
    if s == 0:
        return U[i]
    if s == 3:
        return U[i + 1]
    for c in range(U.shape[1]):
        um[c] = 0.5 * (U[i, c] + U[i + 1, c])
    return um


@njit(cache=True)
def rk4_combine(x, k, h, z):
    """z = x + h/6 (k1 + 2k2 + 2k3 + k4); returns False if a component is not finite."""
    ok = True
    for j in range(x.shape[0]):
        z[j] = x[j] + h / 6.0 * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])
        if not np.isfinite(z[j]):
            ok = False
    return ok


@njit(cache=True)
def rk4_condense(A, B, h, Pj, Phi, Ga, Gb):
    """Condense the linearisation of one projected RK4 step into
    δx_{i+1} = Φ δx_i + Γ_a δu_i + Γ_b δu_{i+1}.

    A (4, n, n), B (4, n, m): stage Jacobians ∂f/∂x, ∂f/∂u; Pj (n, n): Jacobian of the
    projection. With δk_s = K_s δx + L_s δu_i + M_s δu_{i+1}, δz_s = δx + c_s h δk_{s-1}
    (c = 0, ½, ½, 1) and the stage controls u_i, (u_i+u_{i+1})/2 (twice), u_{i+1}.
    """
    n = A.shape[1]
    m = B.shape[2]
    K = np.zeros((4, n, n))
    L = np.zeros((4, n, m))
    M = np.zeros((4, n, m))
    Z = np.empty((n, n))
    ZL = np.empty((n, m))
    ZM = np.empty((n, m))
    for s in range(4):
        c = 0.0 if s == 0 else (1.0 if s == 3 else 0.5)
        wl = 1.0 if s == 0 else (0.0 if s == 3 else 0.5)
        wm = 1.0 - wl
        for r in range(n):
            for j in range(n):
                Z[r, j] = (1.0 if r == j else 0.0) + (c * h * K[s - 1, r, j] if s > 0 else 0.0)
            for j in range(m):
                ZL[r, j] = c * h * L[s - 1, r, j] if s > 0 else 0.0
                ZM[r, j] = c * h * M[s - 1, r, j] if s > 0 else 0.0
        for r in range(n):
            for j in range(n):
                acc = 0.0
                for q in range(n):
                    acc += A[s, r, q] * Z[q, j]
                K[s, r, j] = acc
            for j in range(m):
                accl = wl * B[s, r, j]
                accm = wm * B[s, r, j]
                for q in range(n):
                    accl += A[s, r, q] * ZL[q, j]
                    accm += A[s, r, q] * ZM[q, j]
                L[s, r, j] = accl
                M[s, r, j] = accm
    f = h / 6.0
    for r in range(n):
        for j in range(n):
            Z[r, j] = (1.0 if r == j else 0.0) + f * (K[0, r, j] + 2.0 * K[1, r, j] + 2.0 * K[2, r, j] + K[3, r, j])
        for j in range(m):
            ZL[r, j] = f * (L[0, r, j] + 2.0 * L[1, r, j] + 2.0 * L[2, r, j] + L[3, r, j])
            ZM[r, j] = f * (M[0, r, j] + 2.0 * M[1, r, j] + 2.0 * M[2, r, j] + M[3, r, j])
    for r in range(n):
        for j in range(n):
            acc = 0.0
            for q in range(n):
                acc += Pj[r, q] * Z[q, j]
            Phi[r, j] = acc
        for j in range(m):
            acca = 0.0
            accb = 0.0
            for q in range(n):
                acca += Pj[r, q] * ZL[q, j]
                accb += Pj[r, q] * ZM[q, j]
            Ga[r, j] = acca
            Gb[r, j] = accb


@njit(inline="always")
def rk4_sweep(first_stage, rhs, output, project, theta, t, x0, U, X, Y, PHI, GA, GB, OC, OD, with_jac, along):
    """The one RK4 forward sweep, storing the condensed step Jacobians; returns (status,
    failing step).

    At every node the output is evaluated first (``output``), then the four stages of the
    step: the first by ``first_stage``, the others by ``rhs`` (the same function for an
    :class:`RK4System`; a system whose output evaluation already yields the first stage, as
    the muscle's does, hands it over there). The step is projected (``project``) and, with
    ``with_jac``, its linearisation condensed (:func:`rk4_condense`). With ``along`` the states
    X are given (another model's trajectory) and left unchanged: every step is taken and
    linearised from X[i], and x0 is ignored. The callbacks have the signatures of the module
    docstring with ``theta`` passed through; the sweep is inlined into each caller, which
    fixes them at compile time (so a caller with fixed callbacks can be cached).
    """
    N = t.shape[0] - 1
    n = x0.shape[0]
    m = U.shape[1]
    k = np.empty((4, n))
    z = np.empty(n)
    dx = np.empty(n)
    A = np.empty((4, n, n))
    B = np.empty((4, n, m))
    Pj = np.empty((n, n))
    um = np.empty(m)
    if not along:
        X[0, :] = x0
    for i in range(N + 1):
        st = output(t[i], X[i], U[i], theta, Y[i], OC[i], OD[i])
        if st >= 10:
            return st, i
        if i == N:
            break
        h = t[i + 1] - t[i]
        for s in range(4):
            rk4_stage_state(X[i], k, s, h, z)
            ts = t[i] if s == 0 else (t[i + 1] if s == 3 else t[i] + 0.5 * h)
            u = rk4_stage_control(U, i, s, um)
            if s == 0:
                st = first_stage(ts, z, u, theta, dx, A[s], B[s])
            else:
                st = rhs(ts, z, u, theta, dx, A[s], B[s])
            if st >= 10:
                return st, i
            k[s, :] = dx
        if not rk4_combine(X[i], k, h, z):
            return 12, i
        project(z, theta, Pj)
        if with_jac:
            rk4_condense(A, B, h, Pj, PHI[i], GA[i], GB[i])
        if not along:
            X[i + 1, :] = z
    return 0, N


@njit
def _forward(rhs, output, project, theta, t, x0, U, X, Y, PHI, GA, GB, OC, OD, with_jac):
    """:func:`rk4_sweep` for an :class:`RK4System`'s compiled functions (compiled once per
    system and process: the functions are arguments here)."""
    return rk4_sweep(rhs, rhs, output, project, theta, t, x0, U, X, Y, PHI, GA, GB, OC, OD, with_jac, False)


@njit(cache=True)
def adjoint_sweep(PHI, GA, GB, OC, OD, R, G, P):
    """Discrete adjoint of the linearised sweep: the exact transpose of :func:`tangent_sweep`.

    R[i] = ∂J/∂y_i (p); fills G[i] = ∂J/∂u_i (through outputs and dynamics) and the discrete
    adjoint state P[i] = ∂J/∂x_i.
    """
    N = PHI.shape[0]
    n = PHI.shape[1]
    m = GA.shape[2]
    p = R.shape[1]
    for i in range(N, -1, -1):
        for j in range(n):
            acc = 0.0
            for r in range(p):
                acc += OC[i, r, j] * R[i, r]
            if i < N:
                for r in range(n):
                    acc += PHI[i, r, j] * P[i + 1, r]
            P[i, j] = acc
        for c in range(m):
            acc = 0.0
            for r in range(p):
                acc += OD[i, r, c] * R[i, r]
            if i < N:
                for r in range(n):
                    acc += GA[i, r, c] * P[i + 1, r]
            if i > 0:
                for r in range(n):
                    acc += GB[i - 1, r, c] * P[i, r]
            G[i, c] = acc


@njit(cache=True)
def tangent_sweep(PHI, GA, GB, OC, OD, dU, dY):
    """Tangent-linear sweep: dY = (∂y/∂U)·dU from the stored step Jacobians."""
    N = PHI.shape[0]
    n = PHI.shape[1]
    m = GA.shape[2]
    p = OC.shape[1]
    dx = np.zeros(n)
    nx = np.empty(n)
    for i in range(N + 1):
        for r in range(p):
            acc = 0.0
            for j in range(n):
                acc += OC[i, r, j] * dx[j]
            for c in range(m):
                acc += OD[i, r, c] * dU[i, c]
            dY[i, r] = acc
        if i == N:
            break
        for r in range(n):
            acc = 0.0
            for j in range(n):
                acc += PHI[i, r, j] * dx[j]
            for c in range(m):
                acc += GA[i, r, c] * dU[i, c] + GB[i, r, c] * dU[i + 1, c]
            nx[r] = acc
        dx[:] = nx


@njit(cache=True)
def gauss_newton_apply(PHI, GA, GB, OC, OD, wW, aw, V, out):
    """out = (J_yᵀ diag(wW) J_y + diag(aw)) V in one compiled call (tangent, weight, adjoint)."""
    N1 = OC.shape[0]
    p = OC.shape[1]
    n = PHI.shape[1]
    dY = np.empty((N1, p))
    tangent_sweep(PHI, GA, GB, OC, OD, V, dY)
    for i in range(N1):
        for r in range(p):
            dY[i, r] *= wW[i, r]
    P = np.empty((N1, n))
    adjoint_sweep(PHI, GA, GB, OC, OD, dY, out, P)
    for i in range(N1):
        for c in range(V.shape[1]):
            out[i, c] += aw[i] * V[i, c]


# ------------------------------------------------------------------------------------------
# systems


@dataclass(frozen=True, eq=False)
class RK4System:
    """A controlled ODE x' = f(t, x, u), y = g(t, x, u) discretised by RK4 on a grid.

    Attributes:
        rhs, output, project: compiled functions (see the module docstring).
        theta: parameter array passed to them.
        x0: initial state (n,).
        t: time grid (N+1,), strictly increasing.
        n_controls, n_outputs: m and p.
        state_names, control_names, output_names: labels for results.
    """

    rhs: Callable
    output: Callable
    theta: np.ndarray
    x0: np.ndarray
    t: np.ndarray
    n_controls: int
    n_outputs: int
    project: Callable = identity_projection
    state_names: tuple[str, ...] = ()
    control_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        t = np.ascontiguousarray(self.t, dtype=float)
        if t.ndim != 1 or t.shape[0] < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ValueError("RK4System.t must be a strictly increasing 1-D grid of at least 2 finite times [s]")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "x0", np.ascontiguousarray(self.x0, dtype=float))
        object.__setattr__(self, "theta", np.ascontiguousarray(self.theta, dtype=float))

    @property
    def n_states(self) -> int:
        return int(self.x0.shape[0])

    def _buffers(self, with_jac: bool):
        N1 = self.t.shape[0]
        n, m, p = self.n_states, self.n_controls, self.n_outputs
        nj = N1 - 1 if with_jac else 0
        return (
            np.empty((N1, n)),
            np.empty((N1, p)),
            np.empty((nj, n, n)),
            np.empty((nj, n, m)),
            np.empty((nj, n, m)),
            np.empty((N1, p, n)),
            np.empty((N1, p, m)),
        )

    def simulate(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States X (N+1, n) and outputs Y (N+1, p) for controls U (N+1, m)."""
        U = self._controls(U)
        X, Y, PHI, GA, GB, OC, OD = self._buffers(False)
        st, i = _forward(self.rhs, self.output, self.project, self.theta, self.t, self.x0, U,
                         X, Y, PHI, GA, GB, OC, OD, False)  # fmt: skip
        self._raise(st, i)
        return X, Y

    def linearise(self, U: np.ndarray):
        """Forward sweep storing everything the adjoint needs."""
        U = self._controls(U)
        bufs = self._buffers(True)
        X, Y, PHI, GA, GB, OC, OD = bufs
        st, i = _forward(self.rhs, self.output, self.project, self.theta, self.t, self.x0, U,
                         X, Y, PHI, GA, GB, OC, OD, True)  # fmt: skip
        self._raise(st, i)
        return bufs

    def adjoint(self, bufs, dJ_dY: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(∂J/∂U (N+1, m), discrete adjoint ∂J/∂X (N+1, n)) for output sensitivities dJ_dY."""
        X, Y, PHI, GA, GB, OC, OD = bufs
        G = np.empty((self.t.shape[0], self.n_controls))
        P = np.empty_like(X)
        adjoint_sweep(PHI, GA, GB, OC, OD, np.ascontiguousarray(dJ_dY, dtype=float), G, P)
        return G, P

    def tangent(self, bufs, dU: np.ndarray) -> np.ndarray:
        """Output perturbation dY (N+1, p) for a control perturbation dU (N+1, m)."""
        X, Y, PHI, GA, GB, OC, OD = bufs
        dY = np.empty((self.t.shape[0], self.n_outputs))
        tangent_sweep(PHI, GA, GB, OC, OD, np.ascontiguousarray(dU, dtype=float), dY)
        return dY

    def _controls(self, U) -> np.ndarray:
        U = np.asarray(U, dtype=float)
        if U.ndim == 1:
            U = U[:, None]
        if U.shape != (self.t.shape[0], self.n_controls):
            raise ValueError(f"controls have shape {U.shape}, expected ({self.t.shape[0]}, {self.n_controls})")
        return np.ascontiguousarray(U)

    def _raise(self, status: int, i: int) -> None:
        if status >= 10:
            raise InvalidStateError(
                f"the forward model reported status {status} in step {i} (t = {self.t[min(i, len(self.t) - 1)]:.6g})"
            )


# ------------------------------------------------------------------------------------------
# problem, results


@dataclass(frozen=True, eq=False)
class TrackingProblem:
    """min ½Σ w_i Σ_j W_j (y_ij - ȳ_ij)² + α/2 Σ w_i Σ_k σ_ik² + β Σ_i Σ_k TV_ε(σ_i+1,k - σ_ik),
    lower <= σ <= upper, with TV_ε(d) = √(d² + ε²) - ε (a smoothed |d|).

    The β term (off by default) is a discrete total variation, ≈ β∫|dσ/dt| dt: it penalises
    changes of σ rather than σ itself, so unlike α∫σ² it does not pull a plateau that the data
    barely constrain (a saturated force) toward zero, and it keeps the steps of a pulse steep.
    Its Gauss-Newton Hessian is the lagged-diffusivity one (Vogel & Oman 1996),
    β Dᵀ diag(1/√(d² + ε²)) D, which majorises the term's curvature.

    Attributes:
        system: the discretised model (:class:`RK4System` or anything with ``t``,
            ``n_controls``, ``n_outputs``, ``simulate``, ``linearise``, ``adjoint``).
        target: ȳ on the grid, (N+1, p).
        alpha: α > 0, regularisation weight (the thesis' α, ω).
        lower, upper: control bounds, broadcast to (N+1, m) (±inf for none).
        output_weights: W_j (p,), default 1.
        total_variation: β >= 0, weight of the total-variation term [units of J per unit of σ].
        tv_epsilon: ε > 0 of TV_ε [units of σ]: steps much smaller than ε are penalised
            quadratically (noise), larger ones by their size.
        tracking_weights: weights of the tracking sum per grid node (N+1,), default the
            trapezoidal w_i of the grid. A recording sampled more coarsely than the grid is
            tracked at its samples only: its own trapezoidal weights at the nodes that hold a
            sample, 0 elsewhere (the regularisation keeps the grid's w_i).
    """

    system: object
    target: np.ndarray
    alpha: float
    lower: object = -np.inf
    upper: object = np.inf
    output_weights: object = None
    total_variation: float = 0.0
    tv_epsilon: float = 0.1
    tracking_weights: object = None

    def __post_init__(self) -> None:
        if not (isinstance(self.alpha, (int, float, np.floating)) and math.isfinite(self.alpha) and self.alpha > 0):
            raise InvalidRegularisationError(
                f"alpha = {self.alpha!r} is invalid: expected a regularisation weight α > 0 (Eq 6.2, 7.18); "
                "without it the problem has no bounded minimiser"
            )
        sys_ = self.system
        shape = (sys_.t.shape[0], sys_.n_outputs)
        target = np.asarray(self.target, dtype=float)
        if target.ndim == 1 and sys_.n_outputs == 1:
            target = target[:, None]
        if target.shape != shape:
            raise ValueError(f"target has shape {target.shape}, expected {shape}")
        if not np.all(np.isfinite(target)):
            raise ValueError("target contains NaN or infinite values")
        object.__setattr__(self, "target", np.ascontiguousarray(target))
        cshape = (sys_.t.shape[0], sys_.n_controls)
        lo = np.broadcast_to(np.asarray(self.lower, dtype=float), cshape).copy()
        hi = np.broadcast_to(np.asarray(self.upper, dtype=float), cshape).copy()
        if np.any(lo > hi):
            raise ValueError("control bounds are inconsistent: lower > upper somewhere")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        W = np.ones(sys_.n_outputs) if self.output_weights is None else np.asarray(self.output_weights, float)
        if W.shape != (sys_.n_outputs,) or np.any(W < 0) or not np.all(np.isfinite(W)):
            raise ValueError(f"output_weights must be {sys_.n_outputs} finite non-negative numbers")
        object.__setattr__(self, "output_weights", W)
        for name, value, positive in (("total_variation", self.total_variation, False),
                                      ("tv_epsilon", self.tv_epsilon, True)):  # fmt: skip
            if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value)
                    and (value > 0 if positive else value >= 0)):  # fmt: skip
                raise InvalidRegularisationError(
                    f"{name} = {value!r} is invalid: expected a finite number {'> 0' if positive else '>= 0'}"
                )
        if self.tracking_weights is not None:
            tw = np.array(self.tracking_weights, dtype=float)
            if tw.shape != (sys_.t.shape[0],) or not np.all(np.isfinite(tw)) or np.any(tw < 0) or not tw.any():
                raise ValueError(f"tracking_weights must be {sys_.t.shape[0]} finite numbers >= 0, not all 0")
            tw.setflags(write=False)
            object.__setattr__(self, "tracking_weights", tw)

    @property
    def weights(self) -> np.ndarray:
        """Trapezoidal weights w_i of the grid (the regularisation's)."""
        return self._weights

    @property
    def track_weights(self) -> np.ndarray:
        """Weights of the tracking sum per node (:attr:`tracking_weights` or :attr:`weights`)."""
        return self.weights if self.tracking_weights is None else self.tracking_weights

    def __getattr__(self, name):
        # derived arrays computed once (the dataclass is frozen; they are caches, not state)
        if name == "_weights":
            w = trapezoid_weights(self.system.t)
            w.setflags(write=False)
            object.__setattr__(self, "_weights", w)
            return w
        if name == "_output_sensitivity_weights":
            ww = np.ascontiguousarray(self.track_weights[:, None] * self.output_weights[None, :])
            object.__setattr__(self, "_output_sensitivity_weights", ww)
            return ww
        raise AttributeError(name)

    def objective_terms(self, U: np.ndarray, Y: np.ndarray) -> tuple[float, float]:
        """(tracking term, regularisation term) of J for controls U and outputs Y; the
        regularisation term includes the total variation."""
        w = self.weights
        U = np.asarray(U, dtype=float).reshape(self.lower.shape)
        r = Y - self.target
        track = 0.5 * float(np.sum(self._output_sensitivity_weights * r * r))
        reg = 0.5 * self.alpha * float(np.sum(w[:, None] * U * U))
        if self.total_variation:
            d = np.diff(U, axis=0)
            eps = self.tv_epsilon
            reg += self.total_variation * float(np.sum(np.sqrt(d * d + eps * eps) - eps))
        return track, reg

    def _tv_curvature(self, U: np.ndarray) -> np.ndarray:
        """β/√(d² + ε²) per difference of U (N, m): the lagged-diffusivity weights."""
        d = np.diff(U, axis=0)
        return self.total_variation / np.sqrt(d * d + self.tv_epsilon**2)

    def regularisation_gradient(self, U: np.ndarray) -> np.ndarray:
        """d(regularisation term)/dU (N+1, m)."""
        U = np.asarray(U, dtype=float).reshape(self.lower.shape)
        g = self.alpha * self.weights[:, None] * U
        if self.total_variation:
            flux = self._tv_curvature(U) * np.diff(U, axis=0)  # β d/√(d² + ε²)
            g[:-1] -= flux
            g[1:] += flux
        return g

    def _tv_product(self, U: np.ndarray, V: np.ndarray) -> np.ndarray:
        """β Dᵀ diag(1/√(d² + ε²)) D V, d = DU: the TV term's Gauss-Newton Hessian times V."""
        out = np.zeros_like(V)
        flux = self._tv_curvature(np.asarray(U, dtype=float).reshape(self.lower.shape)) * np.diff(V, axis=0)
        out[:-1] -= flux
        out[1:] += flux
        return out

    def regularisation_hessian(self, U: np.ndarray, nodes: tuple[int, int] | None = None) -> np.ndarray:
        """The regularisation term's Gauss-Newton Hessian at U as a matrix ((N+1)m, (N+1)m), in
        the order of U.ravel() (for the posterior of :mod:`hillmj.reconstruction.uncertainty`);
        with ``nodes = (lo, hi)`` its block of nodes lo..hi-1 (a piece of a long grid)."""
        lo, hi = (0, self.lower.shape[0]) if nodes is None else nodes
        shape = (hi - lo, self.lower.shape[1])
        H = np.diag(np.broadcast_to(self.alpha * self.weights[lo:hi, None], shape).ravel().copy())
        if self.total_variation:
            full = np.asarray(U, dtype=float).reshape(self.lower.shape)
            c = self._tv_curvature(full)[lo : hi - 1]  # (N, m): Dᵀ diag(c) D
            m = shape[1]
            idx = np.arange(shape[0] - 1)[:, None] * m + np.arange(m)[None, :]
            a, b = idx.ravel(), (idx + m).ravel()
            np.add.at(H, (a, a), c.ravel())
            np.add.at(H, (b, b), c.ravel())
            np.add.at(H, (a, b), -c.ravel())
            np.add.at(H, (b, a), -c.ravel())
        return H

    def evaluate(self, U: np.ndarray, gradient: bool = True) -> Evaluation:
        """J, its terms and (with ``gradient``) dJ/dU and the adjoint at controls U (N+1, m)."""
        U = np.ascontiguousarray(np.asarray(U, dtype=float).reshape(self.lower.shape))
        if not gradient:
            X, Y = self.system.simulate(U)
            track, reg = self.objective_terms(U, Y)
            return Evaluation(U, track + reg, track, reg, X, Y)
        bufs = self.system.linearise(U)
        X, Y = bufs[0], bufs[1]
        track, reg = self.objective_terms(U, Y)
        R = self._output_sensitivity_weights * (Y - self.target)
        G, P = self.system.adjoint(bufs, R)
        G = G + self.regularisation_gradient(U)
        return Evaluation(U, track + reg, track, reg, X, Y, G, P, bufs)

    def gauss_newton_product(self, evaluation: Evaluation, V: np.ndarray) -> np.ndarray:
        """(J_yᵀ diag(w W) J_y + α diag(w) + the TV term's) V: the Gauss-Newton Hessian of J
        times V (N+1, m), from the Jacobians stored at ``evaluation`` (one tangent and one
        adjoint sweep)."""
        X, Y, PHI, GA, GB, OC, OD = evaluation.buffers
        V = np.ascontiguousarray(V, dtype=float)
        out = np.empty_like(V)
        gauss_newton_apply(PHI, GA, GB, OC, OD, self._output_sensitivity_weights, self.alpha * self.weights, V, out)
        if self.total_variation:
            out += self._tv_product(evaluation.U, V)
        return out


@dataclass(frozen=True, eq=False)
class Evaluation:
    """One evaluation of a :class:`TrackingProblem` at controls U."""

    U: np.ndarray
    objective: float
    tracking: float
    regularisation: float
    X: np.ndarray
    Y: np.ndarray
    G: np.ndarray | None = None
    P: np.ndarray | None = None
    buffers: tuple | None = None


@dataclass(frozen=True)
class IterationRecord:
    """One accepted iterate of an optimiser.

    Attributes:
        iteration: 0 for the initial guess.
        objective, tracking, regularisation: J and its two terms.
        projected_gradient_norm: ‖Π(σ - ∇J) - σ‖_L2 with ∇J the L2 gradient (0 at a KKT point).
        n_evaluations: forward+adjoint sweeps so far.
        wall_time_s: seconds since the start.
    """

    iteration: int
    objective: float
    tracking: float
    regularisation: float
    projected_gradient_norm: float
    n_evaluations: int
    wall_time_s: float


@dataclass(frozen=True, eq=False)
class TrackingSolution:
    """Result of :func:`solve_tracking`.

    Attributes:
        t: grid [s].
        controls: σ* (N+1, m).
        states: x (N+1, n); outputs: y (N+1, p).
        costate: λ (N+1, n) in the thesis' sign convention (λ = -∂J/∂x, Theorem 6.2.1).
        gradient: the L2 gradient of J at σ* (N+1, m) (dJ/dσ_i / w_i).
        objective, tracking, regularisation: J and its terms at σ*.
        projected_gradient_norm: first-order optimality measure at σ*.
        status, message: why the optimiser stopped; ``converged`` is True for CONVERGED.
        iterations, n_evaluations, wall_time_s: work.
        log: the accepted iterates.
        method: "lbfgsb" or "projected_gradient".
    """

    t: np.ndarray
    controls: np.ndarray
    states: np.ndarray
    outputs: np.ndarray
    costate: np.ndarray
    gradient: np.ndarray
    objective: float
    tracking: float
    regularisation: float
    projected_gradient_norm: float
    status: OptimizerStatus
    message: str
    iterations: int
    n_evaluations: int
    wall_time_s: float
    log: tuple[IterationRecord, ...]
    method: str
    extra: dict = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        return self.status is OptimizerStatus.CONVERGED


def _projected_gradient_norm(U, G, lo, hi, w) -> float:
    g2 = G / w[:, None]
    step = np.clip(U - g2, lo, hi) - U
    return float(math.sqrt(np.sum(w[:, None] * step * step)))


METHODS = ("gauss_newton", "lbfgsb", "projected_gradient")


def solve_tracking(
    problem: TrackingProblem,
    controls0,
    *,
    method: str = "gauss_newton",
    max_iterations: int = 200,
    gtol: float = 1e-6,
    ftol: float = 1e-12,
    memory: int = 10,
    cg_max_iterations: int = 400,
) -> TrackingSolution:
    """Minimise the discretised tracking objective over the box-constrained controls.

    Args:
        problem: the :class:`TrackingProblem`.
        controls0: initial guess σ0, broadcast to (N+1, m) and projected onto the bounds.
        method:
            * ``"gauss_newton"`` (default): projected Gauss-Newton (Bertsekas' projected Newton
              with the Gauss-Newton Hessian J_yᵀJ_y + α). Each iteration minimises the
              box-constrained quadratic model by gradient projection and conjugate gradients
              (GPCG; Hessian products cost one tangent and one adjoint sweep over the stored
              Jacobians, no model evaluations), then takes an Armijo step on the true J. Needs
              ``system.tangent``.
            * ``"lbfgsb"``: projected L-BFGS-B with a line search (scipy), on σ scaled so that
              the Euclidean metric is the L2 metric.
            * ``"projected_gradient"``: the thesis' update σ ← Π(σ - s∇J) (Algorithm 2 with
              ε = αs; Ch 8 Step 4 with δ = s) with Barzilai-Borwein steps and Armijo
              backtracking.
        max_iterations: iteration budget.
        gtol: stop when the projected L2 gradient norm is below ``gtol`` times its value at σ0
            (relative first-order optimality).
        ftol: stop when the relative decrease of J in an iteration falls below ``ftol``.
        memory: L-BFGS memory (pairs).
        cg_max_iterations: Hessian-product budget per Gauss-Newton iteration.

    Returns:
        A :class:`TrackingSolution`; its ``log`` holds every accepted iterate (objective
        values are non-increasing for all three methods).
    """
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is invalid: expected one of {', '.join(METHODS)}")
    if not (isinstance(max_iterations, (int, np.integer)) and max_iterations >= 0):
        raise ValueError(f"max_iterations = {max_iterations!r} is invalid: expected a non-negative integer")
    lo, hi = problem.lower, problem.upper
    shape = lo.shape
    U0 = np.clip(np.broadcast_to(np.asarray(controls0, dtype=float), shape), lo, hi).copy()
    w = problem.weights
    wall0 = time.perf_counter()
    counter = {"n": 0}
    log: list[IterationRecord] = []

    def evaluate(U, gradient: bool = True) -> Evaluation:
        counter["n"] += 1
        return problem.evaluate(U, gradient)

    def record(k: int, ev: Evaluation) -> float:
        pg = _projected_gradient_norm(ev.U, ev.G, lo, hi, w)
        log.append(
            IterationRecord(
                k, ev.objective, ev.tracking, ev.regularisation, pg, counter["n"], time.perf_counter() - wall0
            )
        )
        return pg

    ev0 = evaluate(U0)
    pg0 = record(0, ev0)
    if pg0 == 0.0:
        best, status, message, n_it = ev0, OptimizerStatus.CONVERGED, "the initial guess is stationary", 0
    elif max_iterations == 0:
        best, status, message, n_it = ev0, OptimizerStatus.MAX_ITERATIONS, "no iterations allowed", 0
    elif method == "lbfgsb":
        best, status, message, n_it = _lbfgsb(problem, ev0, evaluate, record, pg0, max_iterations, gtol, ftol, memory)
    elif method == "projected_gradient":
        best, status, message, n_it = _projected_gradient(
            problem, ev0, evaluate, record, pg0, max_iterations, gtol, ftol
        )
    else:
        best, status, message, n_it = _gauss_newton(
            problem, ev0, evaluate, record, pg0, max_iterations, gtol, ftol, cg_max_iterations
        )
    pg = _projected_gradient_norm(best.U, best.G, lo, hi, w)
    return TrackingSolution(
        t=problem.system.t,
        controls=best.U,
        states=best.X,
        outputs=best.Y,
        costate=-best.P,
        gradient=best.G / w[:, None],
        objective=best.objective,
        tracking=best.tracking,
        regularisation=best.regularisation,
        projected_gradient_norm=pg,
        status=status,
        message=message,
        iterations=n_it,
        n_evaluations=counter["n"],
        wall_time_s=time.perf_counter() - wall0,
        log=tuple(log),
        method=method,
    )


QP_RTOL_MAX = 0.1
QP_RTOL_POWER = 0.5
FTOL_WINDOW = 5
"""Iterations over which the relative decrease of J is compared with ftol."""


def _converged(pg, pg0, gtol, history, J_new, ftol):
    """Stopping test: relative projected gradient, or J stagnating over FTOL_WINDOW iterations.

    A window rather than one step, because at the force-velocity kink single iterations can
    make tiny progress and the next a large one.
    """
    if pg <= gtol * pg0:
        return "projected gradient norm below gtol relative to the initial guess"
    if len(history) >= FTOL_WINDOW and history[-FTOL_WINDOW] - J_new <= ftol * max(abs(J_new), 1e-300):
        return f"relative decrease of J over {FTOL_WINDOW} iterations below ftol = {ftol:g}"
    return ""


def _box_qp(problem, ev, lo_d, hi_d, rtol, max_products, damping=0.0):
    """Approximately minimise the Gauss-Newton model q(d) = Gᵀd + ½dᵀ(H + μ diag w)d over
    lo_d <= d <= hi_d (μ = ``damping``, Levenberg-Marquardt).

    Gradient projection steps pick the face (many bounds can change at once), conjugate
    gradients minimise on it (Moré & Toraldo's GPCG). Inner products are L2 ones
    (preconditioner diag(w)). Hessian products are cheap (stored Jacobians), the true model is
    not evaluated here.
    """
    w = problem.weights[:, None]
    d = np.zeros_like(ev.U)
    r = ev.G.copy()  # ∇q(d)
    n_prod = 0

    def H(v):
        nonlocal n_prod
        n_prod += 1
        return problem.gauss_newton_product(ev, v) + damping * w * v

    def pg_norm(d, r):
        step = np.clip(d - r / w, lo_d, hi_d) - d
        return float(math.sqrt(np.sum(w * step * step)))

    pg_start = pg_norm(d, r)
    if pg_start == 0.0:
        return d
    while n_prod < max_products:
        # gradient projection phase: steepest descent (L2) along the projection arc
        for _ in range(3):
            dirn = -r / w
            blocked = ((d <= lo_d) & (dirn < 0.0)) | ((d >= hi_d) & (dirn > 0.0))
            dirn[blocked] = 0.0
            Hdir = H(dirn)
            curv = float(np.sum(dirn * Hdir))
            slope = float(np.sum(r * dirn))
            if slope >= 0.0 or curv <= 0.0:
                break
            step = -slope / curv
            accepted = False
            for _ in range(20):
                d_new = np.clip(d + step * dirn, lo_d, hi_d)
                delta = d_new - d
                Hdelta = H(delta)
                lin = float(np.sum(r * delta))
                # sufficient decrease of the model along the arc
                if lin < 0.0 and lin + 0.5 * float(np.sum(delta * Hdelta)) <= 0.1 * lin:
                    accepted = True
                    break
                step *= 0.5
            if not accepted:
                break
            d, r = d_new, r + Hdelta
        if pg_norm(d, r) <= rtol * pg_start:
            break
        # conjugate gradients on the face of d (variables at a bound stay there)
        free = (d > lo_d) & (d < hi_d)
        res = -r * free
        z = res / w
        p = z.copy()
        rz = float(np.sum(res * z))
        rz0 = rz
        while n_prod < max_products and rz > (0.1 * rtol) ** 2 * rz0 and rz > 0.0:
            Hp_full = H(p)  # ∇q changes in every component, the CG residual only on the face
            Hp = Hp_full * free
            pHp = float(np.sum(p * Hp))
            if pHp <= 0.0:
                break
            a = rz / pHp
            # the largest feasible step along p: stop at the first bound it reaches (the model
            # still decreases there, as a is the minimiser along p)
            with np.errstate(divide="ignore", invalid="ignore"):
                room = np.where(p > 0.0, (hi_d - d) / p, np.where(p < 0.0, (lo_d - d) / p, np.inf))
            a_max = float(np.min(room[free])) if np.any(free) else np.inf
            if a_max < a:
                d = np.clip(d + a_max * p, lo_d, hi_d)
                r = r + a_max * Hp_full
                break
            d = d + a * p
            r = r + a * Hp_full
            res = res - a * Hp
            z = res / w
            rz_new = float(np.sum(res * z))
            p = z + (rz_new / rz) * p
            rz = rz_new
        if pg_norm(d, r) <= rtol * pg_start:
            break
    # q(d) = Gᵀd + ½dᵀHd = ½(G + ∇q(d))ᵀd: return no step unless the model decreased
    if 0.5 * float(np.sum((ev.G + r) * d)) >= 0.0:
        return np.zeros_like(d)
    return d


def _gauss_newton(problem, ev, evaluate, record, pg0, max_iterations, gtol, ftol, cg_max):
    lo, hi = problem.lower, problem.upper
    pg = pg0
    # Levenberg-Marquardt damping μ (in units of α): adapted from the ratio of the actual to
    # the predicted decrease, so that strongly non-linear stretches (activation saturation,
    # the force-velocity kink) cost a few rejected trials rather than long line searches
    mu = problem.alpha
    nu = 2.0
    optimistic = False
    history: list[float] = []
    for k in range(1, max_iterations + 1):
        U, G = ev.U, ev.G
        # inexact Newton: the model is solved more accurately as the gradient falls
        rtol = min(QP_RTOL_MAX, (pg / pg0) ** QP_RTOL_POWER)
        new = None
        for _ in range(8):
            delta = _box_qp(problem, ev, lo - U, hi - U, rtol, cg_max, damping=mu)
            lin = float(np.sum(G * delta))
            if lin >= 0.0:
                break
            pred = -(lin + 0.5 * float(np.sum(delta * problem.gauss_newton_product(ev, delta))))
            # after a well-predicted step, evaluate with Jacobians at once (the step is likely to
            # be accepted); otherwise value first, so that rejected trials stay cheap
            trial = evaluate(U + delta, optimistic)
            actual = ev.objective - trial.objective
            rho = actual / pred if pred > 0 else -1.0
            optimistic = rho > 0.5
            if actual > 0.0 and rho > 1e-4:
                new = trial if trial.G is not None else evaluate(U + delta)
                # Nielsen's update: shrink μ smoothly when the model predicts well
                mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                break
            mu = max(mu * nu, 1e-3 * problem.alpha)
            nu *= 2.0
        if new is None:
            # the Gauss-Newton model no longer predicts a decrease that J delivers (typically at
            # the non-smooth force-velocity kink v_CE = 0): try a short projected gradient step
            new = _armijo_gradient_step(problem, ev, evaluate, 1.0 / problem.alpha, max_trials=10)
            if new is None:
                return (
                    ev,
                    OptimizerStatus.CONVERGED,
                    "no further decrease along the Newton or gradient direction",
                    k - 1,
                )
        history.append(ev.objective)
        ev = new
        pg = record(k, ev)
        why = _converged(pg, pg0, gtol, history, ev.objective, ftol)
        if why:
            return ev, OptimizerStatus.CONVERGED, why, k
    return ev, OptimizerStatus.MAX_ITERATIONS, f"iteration budget {max_iterations} reached", max_iterations


def _armijo_gradient_step(problem, ev, evaluate, s, max_trials=60):
    lo, hi = problem.lower, problem.upper
    w = problem.weights[:, None]
    g2 = ev.G / w
    for _ in range(max_trials):
        U_new = np.clip(ev.U - s * g2, lo, hi)
        d = U_new - ev.U
        dd = float(np.sum(w * d * d))
        if dd == 0.0:
            return None
        trial = evaluate(U_new, False)
        # Armijo condition for projected steps (Bertsekas): J decreases by c/s ‖d‖²
        if trial.objective <= ev.objective - 1e-4 / s * dd:
            return evaluate(U_new)
        s *= 0.25
    return None


def _lbfgsb(problem, ev0, evaluate, record, pg0, max_iterations, gtol, ftol, memory):
    from scipy.optimize import minimize

    lo, hi = problem.lower, problem.upper
    shape = lo.shape
    # Optimise z = s·σ with s_i = sqrt(w_i/mean w): the Euclidean metric in z is the L2 metric
    # in σ, so L-BFGS's curvature pairs and its gradient test do not depend on the grid.
    w = problem.weights
    s = np.sqrt(w / w.mean())[:, None] * np.ones(shape)
    scale = float(w.mean())
    last = {"ev": ev0}

    def fun(z):
        ev = evaluate(z.reshape(shape) / s)
        last["ev"] = ev
        return ev.objective / scale, (ev.G / s).ravel() / scale

    state = {"k": 0, "stop": None, "best": ev0}

    def callback(intermediate_result):
        state["k"] += 1
        U = intermediate_result.x.reshape(shape) / s
        ev = last["ev"] if np.array_equal(last["ev"].U, U) else evaluate(U)
        state["best"] = ev
        pg = record(state["k"], ev)
        if pg <= gtol * pg0:
            state["stop"] = "projected gradient norm below gtol relative to the initial guess"
            raise StopIteration

    bounds = [
        (None if not np.isfinite(a) else a, None if not np.isfinite(b) else b)
        for a, b in zip((lo * s).ravel(), (hi * s).ravel())
    ]
    res = minimize(
        fun,
        (ev0.U * s).ravel(),
        jac=True,
        method="L-BFGS-B",
        bounds=bounds,
        callback=callback,
        options={"maxiter": max_iterations, "maxcor": memory, "ftol": ftol, "gtol": 0.0, "maxls": 40},
    )
    best = state["best"]
    if state["stop"]:
        return best, OptimizerStatus.CONVERGED, state["stop"], state["k"]
    msg = str(res.message)
    if res.nit >= max_iterations:
        return best, OptimizerStatus.MAX_ITERATIONS, f"iteration budget {max_iterations} reached ({msg})", state["k"]
    if "REL_REDUCTION_OF_F" in msg or "CONVERGENCE" in msg:
        return best, OptimizerStatus.CONVERGED, f"relative reduction of J below ftol = {ftol:g}", state["k"]
    if "ABNORMAL" in msg:
        return best, OptimizerStatus.LINE_SEARCH_FAILED, f"line search failed ({msg})", state["k"]
    return best, OptimizerStatus.FAILED, msg, state["k"]


def _projected_gradient(problem, ev, evaluate, record, pg0, max_iterations, gtol, ftol):
    w = problem.weights[:, None]
    # initial step: the thesis' ε = 1/2 in σ ← (1-ε)σ + (ε/α)λ∂σf, i.e. s = ε/α
    s = 0.5 / problem.alpha
    history: list[float] = []
    for k in range(1, max_iterations + 1):
        new = _armijo_gradient_step(problem, ev, evaluate, s)
        if new is None:
            return ev, OptimizerStatus.LINE_SEARCH_FAILED, "Armijo backtracking failed", k - 1
        # Barzilai-Borwein step for the next iteration (L2 inner products), safeguarded
        d = new.U - ev.U
        yv = (new.G - ev.G) / w
        sy = float(np.sum(w * d * yv))
        s = float(np.sum(w * d * d)) / sy if sy > 0 else 2.0 * s
        s = min(max(s, 1e-10), 1e10)
        history.append(ev.objective)
        ev = new
        pg = record(k, ev)
        why = _converged(pg, pg0, gtol, history, ev.objective, ftol)
        if why:
            return ev, OptimizerStatus.CONVERGED, why, k
    return ev, OptimizerStatus.MAX_ITERATIONS, f"iteration budget {max_iterations} reached", max_iterations
