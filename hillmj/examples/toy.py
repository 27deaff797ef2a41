"""The linear-quadratic examples of thesis Ch 6, with their correct continuous optima.

Example 6.2.2 (Eq 6.6):  x' = -x + σ, x(0) = 1 on [0, 2], x̄ = 1 on [0, 1] and 0 on (1, 2],
J = ½‖x - x̄‖² + ω/2‖σ‖². The optimality system is λ' = +λ + (x - x̄), λ(2) = 0, ωσ = λ;
Eq 6.6 prints λ' = -λ + ..., and its eigenvalues (-ω ± √ω)/ω follow from that sign error; the
correct ones are ±√(1 + 1/ω) (MODEL.md §4M). :func:`example_6_2_2_exact` solves the correct
linear boundary value problem exactly (matrix exponentials on the two pieces of x̄);
:func:`solve_example_6_2_2` solves the discretised problem with the general adjoint solver of
:mod:`hillmj.control.ocp`.

Example 6.2.3 (Eq 6.8-6.10):  x'' = -x + σ with x(0) = x(2) = 0, target x̄ = (sin1/sin2)·sin t
- Θ(t-1)·sin(t-1) (Eq 6.9). Optimality: λ'' = -λ - (x - x̄), λ(0) = λ(2) = 0, ωσ = λ. As
ω -> 0 the optimal control tends to σ* = -δ(t - 1) (the thesis writes +δ; x̄'' + x̄ = -δ(t-1)).
Solved three ways: (multiple) shooting, the thesis' centred differences (Eq 6.11) and
``scipy.integrate.solve_bvp``.

All J values here are integrals. The thesis' printed values for Ex 6.2.3 (10.6, 0.25, 0.0014)
are plain sums over its 501-point grid (h = 0.004 s), i.e. 250× the integrals.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..control.ocp import RK4System, TrackingProblem, TrackingSolution, solve_tracking

__all__ = [
    "ToySolution",
    "example_6_2_2_target",
    "example_6_2_2_exact",
    "example_6_2_2_system",
    "solve_example_6_2_2",
    "example_6_2_3_target",
    "solve_example_6_2_3",
    "EXAMPLE_6_2_2_OMEGAS",
    "EXAMPLE_6_2_3_OMEGAS",
    "THESIS_GRID_STEP",
]

EXAMPLE_6_2_2_OMEGAS = (10.0, 0.1, 1e-3)
"""ω values of Fig 6.2."""
EXAMPLE_6_2_3_OMEGAS = (1.0, 0.1, 1e-3, 1e-6)
"""ω values of Figs 6.4-6.7."""
THESIS_GRID_STEP = 0.004
EXAMPLE_6_2_2_PRINTED = {10.0: 28.6, 0.1: 20.4, 1e-3: 4.4}
"""The J the thesis printed for Example 6.2.2 per ω: 28.6 is the optimum's grid sum J/0.004
(28.1), 20.4 and 4.4 are not (16.6, 1.97)."""
"""The grid step [s] behind the thesis' printed J values (501 points on [0, 2])."""


@dataclass(frozen=True, eq=False)
class ToySolution:
    """A solution of a Ch 6 example.

    Attributes:
        t: grid; x: state; sigma: control; costate: λ (thesis convention, ωσ = λ).
        objective: J = ½‖x - x̄‖²_L2 + ω/2‖σ‖²_L2 (integral); tracking, regularisation: its terms.
        omega: ω. method: how it was solved. wall_time_s: seconds.
        solution: the optimiser's result (iterations, log) where one was used.
    """

    t: np.ndarray
    x: np.ndarray
    sigma: np.ndarray
    costate: np.ndarray
    objective: float
    tracking: float
    regularisation: float
    omega: float
    method: str
    wall_time_s: float
    solution: TrackingSolution | None = None

    @property
    def thesis_grid_sum(self) -> float:
        """J as the thesis printed it: the integral divided by its grid step 0.004 s."""
        return self.objective / THESIS_GRID_STEP


def _check_omega(omega: float) -> float:
    if not (isinstance(omega, (int, float, np.floating)) and math.isfinite(omega) and omega > 0):
        raise ValueError(f"omega = {omega!r} is invalid: expected a regularisation weight ω > 0")
    return float(omega)


# ------------------------------------------------------------------------------------------
# Example 6.2.2


def example_6_2_2_target(t) -> np.ndarray:
    """x̄(t) = Θ(1 - t) on [0, 2]: 1 on [0, 1], 0 on (1, 2]."""
    t = np.asarray(t, dtype=float)
    return np.where(t <= 1.0, 1.0, 0.0)


def example_6_2_2_exact(omega: float, t=None) -> ToySolution:
    """The exact optimum of Example 6.2.2 (correct co-state sign), sampled at ``t``.

    z = (λ, x) solves z' = M z + (-x̄, 0), M = [[1, 1], [1/ω, -1]], with x(0) = 1 and λ(2) = 0.
    On each piece of x̄ the solution is the constant particular solution plus the two
    eigenmodes e^(∓μ(t - t_piece)), μ = √(1 + 1/ω), each written to decay away from the end it
    is anchored at, so that even ω = 1e-3 (μ ≈ 31.6, e^(2μ) ≈ 1e27) is well conditioned (the
    thesis found its matrix-exponential form unstable for ω <= 1e-4). Four conditions fix the
    four mode amplitudes: x(0) = 1, λ(2) = 0 and continuity of (λ, x) at t = 1. J is
    integrated in closed form per piece.
    """
    wall0 = time.perf_counter()
    omega = _check_omega(omega)
    t = np.linspace(0.0, 2.0, 2001) if t is None else np.asarray(t, dtype=float)
    mu = math.sqrt(1.0 + 1.0 / omega)
    # eigenvectors (λ, x) of M for eigenvalues -μ and +μ: (1 - ev)λ... from row 1: λ + x = ev·λ
    v_minus = np.array([1.0, -1.0 - mu])
    v_plus = np.array([1.0, mu - 1.0])
    pieces = ((0.0, 1.0, 1.0), (1.0, 2.0, 0.0))  # (start, end, x̄)
    M = np.array([[1.0, 1.0], [1.0 / omega, -1.0]])

    def particular(xbar: float) -> np.ndarray:
        return np.linalg.solve(M, np.array([xbar, 0.0]))

    # z(t) = zp + c_minus v_minus e^(-μ(t-a)) + c_plus v_plus e^(μ(t-b)) on piece [a, b]
    def modes(s: float, a: float, b: float) -> np.ndarray:
        return np.column_stack([v_minus * math.exp(-mu * (s - a)), v_plus * math.exp(mu * (s - b))])

    A = np.zeros((4, 4))
    rhs = np.zeros(4)
    zp = [particular(xb) for _, _, xb in pieces]
    A[0, 0:2] = modes(0.0, 0.0, 1.0)[1]  # x(0) = 1
    rhs[0] = 1.0 - zp[0][1]
    A[1, 2:4] = modes(2.0, 1.0, 2.0)[0]  # λ(2) = 0
    rhs[1] = -zp[1][0]
    A[2:4, 0:2] = modes(1.0, 0.0, 1.0)  # continuity at t = 1
    A[2:4, 2:4] = -modes(1.0, 1.0, 2.0)
    rhs[2:4] = zp[1] - zp[0]
    c = np.linalg.solve(A, rhs)

    Z = np.empty((t.size, 2))
    for k, (a, b, _) in enumerate(pieces):
        mask = (t >= a) & (t <= b) if k == 0 else (t > a) & (t <= b)
        for i in np.flatnonzero(mask):
            Z[i] = zp[k] + modes(float(t[i]), a, b) @ c[2 * k : 2 * k + 2]

    def integral_sq(u0: float, um: float, up: float, a: float, b: float) -> float:
        # ∫_a^b (u0 + um e^(-μ(s-a)) + up e^(μ(s-b)))² ds in closed form
        L = b - a
        e1 = (1.0 - math.exp(-mu * L)) / mu  # ∫ e^(-μ(s-a)) = ∫ e^(μ(s-b))
        e2 = (1.0 - math.exp(-2.0 * mu * L)) / (2.0 * mu)
        cross = L * math.exp(-mu * L)  # ∫ e^(-μ(s-a)) e^(μ(s-b))
        return u0 * u0 * L + 2 * u0 * (um + up) * e1 + (um * um + up * up) * e2 + 2 * um * up * cross

    track = reg = 0.0
    for k, (a, b, xb) in enumerate(pieces):
        cm, cp = c[2 * k], c[2 * k + 1]
        track += 0.5 * integral_sq(zp[k][1] - xb, cm * v_minus[1], cp * v_plus[1], a, b)
        reg += 0.5 / omega * integral_sq(zp[k][0], cm * v_minus[0], cp * v_plus[0], a, b)
    return ToySolution(
        t=t,
        x=Z[:, 1],
        sigma=Z[:, 0] / omega,
        costate=Z[:, 0],
        objective=track + reg,
        tracking=track,
        regularisation=reg,
        omega=omega,
        method="exact",
        wall_time_s=time.perf_counter() - wall0,
    )


@njit(cache=True)
def _linear_decay_rhs(t, x, u, theta, dx, A, B):
    # x' = -x + σ (Example 6.2.2)
    dx[0] = -x[0] + u[0]
    A[0, 0] = -1.0
    B[0, 0] = 1.0
    return 0


@njit(cache=True)
def _state_output(t, x, u, theta, y, C, D):
    # y = x
    n = x.shape[0]
    for i in range(n):
        y[i] = x[i]
        for j in range(n):
            C[i, j] = 1.0 if i == j else 0.0
        for j in range(D.shape[1]):
            D[i, j] = 0.0
    return 0


def example_6_2_2_system(n_intervals: int = 2000) -> tuple[RK4System, np.ndarray]:
    """(system, target on the grid) of Example 6.2.2 on a uniform grid of [0, 2].

    The grid has a node at the jump t = 1 of x̄; the target there is the mean ½ of the one-sided
    limits. The trapezoidal J with that node value differs from the trapezoidal rule applied to
    each piece of x̄ separately only by the σ-independent constant h/8, so the discrete optimum
    is that of the piecewise rule and converges at second order.
    """
    n_intervals = int(n_intervals)
    if n_intervals < 2 or n_intervals % 2:
        raise ValueError(f"n_intervals = {n_intervals!r} is invalid: expected an even number >= 2 (a node at t = 1)")
    t = np.linspace(0.0, 2.0, n_intervals + 1)
    target = example_6_2_2_target(t)
    target[n_intervals // 2] = 0.5
    system = RK4System(
        rhs=_linear_decay_rhs,
        output=_state_output,
        theta=np.empty(0),
        x0=np.array([1.0]),
        t=t,
        n_controls=1,
        n_outputs=1,
        state_names=("x",),
        control_names=("sigma",),
        output_names=("x",),
    )
    return system, target


def solve_example_6_2_2(
    omega: float, n_intervals: int = 2000, *, method: str = "gauss_newton", sigma0: float = 0.0, **options
) -> ToySolution:
    """Example 6.2.2 by the general adjoint solver (unbounded control, σ0 = 0 as the thesis).

    Returns a :class:`ToySolution` whose J is the trapezoidal rule on each piece of x̄ (the
    discretised objective plus h/8, see :func:`example_6_2_2_system`) and whose
    ``solution`` field holds the full :class:`~hillmj.control.ocp.TrackingSolution`.
    """
    omega = _check_omega(omega)
    system, target = example_6_2_2_system(n_intervals)
    problem = TrackingProblem(system, target, alpha=omega)
    options.setdefault("gtol", 1e-9)
    sol = solve_tracking(problem, sigma0, method=method, **options)
    h = 2.0 / int(n_intervals)
    return ToySolution(
        t=sol.t,
        x=sol.states[:, 0],
        sigma=sol.controls[:, 0],
        costate=sol.costate[:, 0],
        objective=sol.objective + h / 8.0,
        tracking=sol.tracking + h / 8.0,
        regularisation=sol.regularisation,
        omega=omega,
        method=f"adjoint ({method}, RK4, {int(n_intervals)} steps)",
        wall_time_s=sol.wall_time_s,
        solution=sol,
    )


# ------------------------------------------------------------------------------------------
# Example 6.2.3

_C623 = math.sin(1.0) / math.sin(2.0)


def example_6_2_3_target(t) -> np.ndarray:
    """x̄(t) = (sin 1/sin 2)·sin t - Θ(t-1)·sin(t-1) (Eq 6.9)."""
    t = np.asarray(t, dtype=float)
    return _C623 * np.sin(t) - np.where(t > 1.0, np.sin(t - 1.0), 0.0)


def _bvp_rhs(t, z, omega):
    # z = (x, x', λ, λ'):  x'' = -x + λ/ω,  λ'' = -λ - (x - x̄)
    x, dx, lam, dlam = z
    return np.vstack([dx, -x + lam / omega, dlam, -lam - (x - example_6_2_3_target(t))])


def _objective_623(t, x, lam, omega) -> tuple[float, float]:
    """Trapezoidal J terms on a fine sample of a continuous solution."""
    r = x - example_6_2_3_target(t)
    track = 0.5 * float(np.trapezoid(r * r, t))
    reg = 0.5 / omega * float(np.trapezoid(lam * lam, t))
    return track, reg


def solve_example_6_2_3(omega: float, method: str = "solve_bvp", *, n: int = 4000) -> ToySolution:
    """Example 6.2.3 by ``"shooting"``, ``"centred"`` differences or ``"solve_bvp"``.

    * shooting: the optimality system is linear, so shooting is exact superposition. For small
      ω its solutions grow like exp(ω^(-1/4) t/√2), which ruins single shooting (the thesis'
      slow, iteration-dependent Fig 6.5); the interval is split into segments short enough
      that each grows at most e^3 (multiple shooting), and the continuity conditions form one
      linear system.
    * centred: Eq 6.11 on n interior points (h = 2/(n+1)), one sparse linear solve.
    * solve_bvp: scipy's collocation solver with tolerance 1e-8, mesh refined around t = 1.

    J is evaluated by the trapezoidal rule on a fine sample (n points, plus the mesh).
    """
    from scipy.integrate import solve_bvp, solve_ivp

    omega = _check_omega(omega)
    wall0 = time.perf_counter()
    if method == "centred":
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla

        h = 2.0 / (n + 1)
        t = np.linspace(0.0, 2.0, n + 2)
        ti = t[1:-1]
        lap = sp.diags([np.ones(n - 1), -2.0 * np.ones(n), np.ones(n - 1)], [-1, 0, 1]) / (h * h)
        eye = sp.identity(n)
        # unknowns (λ_1..λ_n, x_1..x_n):
        #   Δλ + λ + x = x̄,   Δx + x - λ/ω = 0
        K = sp.bmat([[lap + eye, eye], [-eye / omega, lap + eye]], format="csc")
        rhs = np.concatenate([example_6_2_3_target(ti), np.zeros(n)])
        sol = spla.spsolve(K, rhs)
        lam = np.concatenate([[0.0], sol[:n], [0.0]])
        x = np.concatenate([[0.0], sol[n:], [0.0]])
    elif method == "solve_bvp":
        t0 = np.unique(np.concatenate([np.linspace(0.0, 2.0, 201), [1.0]]))
        res = solve_bvp(lambda t, z: _bvp_rhs(t, z, omega), lambda za, zb: np.array([za[0], za[2], zb[0], zb[2]]),
                        t0, np.zeros((4, t0.size)), tol=1e-8, max_nodes=1_000_000)  # fmt: skip
        if not res.success:
            raise RuntimeError(f"solve_bvp failed for omega = {omega:g}: {res.message}")
        t = np.unique(np.concatenate([np.linspace(0.0, 2.0, n + 1), res.x]))
        z = res.sol(t)
        x, lam = z[0], z[2]
    elif method == "shooting":
        growth = omega ** (-0.25) / math.sqrt(2.0) + 1.0
        n_seg = max(2, int(math.ceil(2.0 * growth / 3.0)))
        n_seg += n_seg % 2  # a segment boundary at t = 1, where x̄ has its kink
        edges = np.linspace(0.0, 2.0, n_seg + 1)
        opts = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-14}

        def shoot(z0, a, b, forced, dense=False):
            def f(tt, z):
                out = _bvp_rhs(np.atleast_1d(tt), z[:, None], omega)[:, 0]
                if not forced:
                    out[3] += -example_6_2_3_target(tt)  # drop the forcing x̄: homogeneous part
                return out

            return solve_ivp(f, (a, b), z0, dense_output=dense, **opts)

        # segment s: z(t) = Φ_s z_s + φ_s on [edges[s], edges[s+1]]
        Phis, phis = [], []
        for a, b in zip(edges[:-1], edges[1:]):
            cols = [shoot(e, a, b, False).y[:, -1] for e in np.eye(4)]
            Phis.append(np.column_stack(cols))
            phis.append(shoot(np.zeros(4), a, b, True).y[:, -1])
        ns = n_seg
        # unknowns z_0 .. z_{ns-1} (4 each); conditions: x(0)=λ(0)=0, continuity, x(2)=λ(2)=0
        Amat = np.zeros((4 * ns, 4 * ns))
        bvec = np.zeros(4 * ns)
        Amat[0, 0] = 1.0
        Amat[1, 2] = 1.0
        row = 2
        for s in range(ns - 1):
            Amat[row : row + 4, 4 * s : 4 * s + 4] = Phis[s]
            Amat[row : row + 4, 4 * (s + 1) : 4 * (s + 1) + 4] = -np.eye(4)
            bvec[row : row + 4] = -phis[s]
            row += 4
        Amat[row, 4 * (ns - 1) : 4 * ns] = Phis[-1][0]
        Amat[row + 1, 4 * (ns - 1) : 4 * ns] = Phis[-1][2]
        bvec[row] = -phis[-1][0]
        bvec[row + 1] = -phis[-1][2]
        zs = np.linalg.solve(Amat, bvec)
        t = np.linspace(0.0, 2.0, n + 1)
        Z = np.empty((4, t.size))
        for s, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
            sol = shoot(zs[4 * s : 4 * s + 4], a, b, True, dense=True)
            mask = (t >= a) & (t <= b)
            Z[:, mask] = sol.sol(t[mask])
        x, lam = Z[0], Z[2]
    else:
        raise ValueError(f"method = {method!r} is invalid: expected 'shooting', 'centred' or 'solve_bvp'")
    track, reg = _objective_623(t, x, lam, omega)
    return ToySolution(
        t=t,
        x=x,
        sigma=lam / omega,
        costate=lam,
        objective=track + reg,
        tracking=track,
        regularisation=reg,
        omega=omega,
        method=method,
        wall_time_s=time.perf_counter() - wall0,
    )
