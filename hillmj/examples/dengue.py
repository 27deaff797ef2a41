"""The dengue transmission model of thesis Ch 8.3 (Eq 8.6-8.9) with vaccination and fogging.

State x = (S_h, I_h, R_h, S_v, I_v) (host susceptible, infective, recovered; vector
susceptible, infective), controls u = (u_1, u_2) ∈ [0, 1]² (vaccination rate, thermal fogging
rate), time in months:

    S_h' = μN_h - βpS_hI_v - μS_h - u_1S_h          I_h' = βpS_hI_v - (σ + μ)I_h
    R_h' = σI_h - μR_h + u_1S_h                      S_v' = Λ - γqS_vI_h - κS_v - u_2S_v
    I_v' = γqS_vI_h - κI_v - u_2I_v,

with N_h = S_h + I_h + R_h, and J = J^x + J^u = ½(‖I_h‖² + ‖I_v‖²) + ω/2‖u‖² (Eq 8.7),
solved by the general adjoint solver. Parameters: Table 8.1; initial values and horizon:
Table 8.2 (its caption says "T in years", the text that the time unit is the month; T = 10 is
used in the model's unit, months, and is an argument).

The printed adjoint system is inconsistent: Eq 8.8b/8.8c differentiate μN_h with N_h = S_h +
I_h + R_h (the -μz_1 terms), but Eq 8.8a and the gradient Eq 8.9a then lack the terms of R_h'
= ... + u_1S_h (-u_1z_3 in 8.8a, -S_hz_3 in 8.9a: 0 = ωu_1 + S_h(z_1 - z_3)). Here the adjoint is
derived from the discretisation; since N_h is conserved the choice "sum" or "constant" for
N_h changes the adjoint but not the gradient, which a test checks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..control.ocp import RK4System, TrackingProblem, TrackingSolution, solve_tracking

__all__ = [
    "DengueParameters",
    "dengue_system",
    "solve_dengue",
    "DengueSolution",
    "TABLE_8_1",
    "TABLE_8_2",
    "DENGUE_OMEGAS",
]


@dataclass(frozen=True)
class DengueParameters:
    """Table 8.1 (rates per month) and Table 8.2 (initial state, horizon).

    Attributes:
        mu: μ, host birth/death rate [1/month]; beta: β [1/(month·ind)]; p: vector biting rate
        [-]; sigma: σ, recovery rate [1/month]; Lambda: Λ, vector recruitment [ind/month];
        gamma: γ [1/(month·ind)]; q: susceptible vector biting rate [-]; kappa: κ, vector death
        rate [1/month]; x0: (S_h, I_h, R_h, S_v, I_v)(0) [ind]; T: horizon [month].
    """

    mu: float = 1.0 / (12.0 * 60.0)
    beta: float = 0.0025
    p: float = 0.1
    sigma: float = 0.5
    Lambda: float = 300.0
    gamma: float = 0.0033
    q: float = 0.2
    kappa: float = 1.0 / 1.5
    x0: tuple[float, float, float, float, float] = (1000.0, 70.0, 180.0, 20000.0, 100.0)
    T: float = 10.0

    def theta(self, n_h: str) -> np.ndarray:
        if n_h not in ("sum", "constant"):
            raise ValueError(f"n_h = {n_h!r} is invalid: expected 'sum' (N_h = S_h + I_h + R_h) or 'constant'")
        return np.array([self.mu, self.beta, self.p, self.sigma, self.Lambda, self.gamma, self.q, self.kappa,
                         1.0 if n_h == "sum" else 0.0, sum(self.x0[:3])])  # fmt: skip


TABLE_8_1 = DengueParameters()
TABLE_8_2 = TABLE_8_1.x0
DENGUE_OMEGAS = (1e5, 1e6, 3e6, 1e7, 1e8, 1e9)
"""The weights Ω of Figs 8.1-8.6."""


@njit(cache=True)
def _dengue_rhs(t, x, u, th, dx, A, B):
    mu, beta, p, sig, lam, gam, q, kap = th[0], th[1], th[2], th[3], th[4], th[5], th[6], th[7]
    use_sum = th[8] > 0.5
    sh, ih, rh, sv, iv = x[0], x[1], x[2], x[3], x[4]
    nh = sh + ih + rh if use_sum else th[9]
    bp = beta * p
    gq = gam * q
    dx[0] = mu * nh - bp * sh * iv - mu * sh - u[0] * sh
    dx[1] = bp * sh * iv - (sig + mu) * ih
    dx[2] = sig * ih - mu * rh + u[0] * sh
    dx[3] = lam - gq * sv * ih - kap * sv - u[1] * sv
    dx[4] = gq * sv * ih - kap * iv - u[1] * iv
    A[:, :] = 0.0
    B[:, :] = 0.0
    dn = mu if use_sum else 0.0  # ∂(μN_h)/∂(S_h, I_h, R_h)
    A[0, 0] = dn - bp * iv - mu - u[0]
    A[0, 1] = dn
    A[0, 2] = dn
    A[0, 4] = -bp * sh
    A[1, 0] = bp * iv
    A[1, 1] = -(sig + mu)
    A[1, 4] = bp * sh
    A[2, 0] = u[0]
    A[2, 1] = sig
    A[2, 2] = -mu
    A[3, 1] = -gq * sv
    A[3, 3] = -gq * ih - kap - u[1]
    A[4, 1] = gq * sv
    A[4, 3] = gq * ih
    A[4, 4] = -kap - u[1]
    B[0, 0] = -sh
    B[2, 0] = sh
    B[3, 1] = -sv
    B[4, 1] = -iv
    return 0


@njit(cache=True)
def _infective_output(t, x, u, th, y, C, D):
    # y = (I_h, I_v)
    y[0] = x[1]
    y[1] = x[4]
    C[:, :] = 0.0
    D[:, :] = 0.0
    C[0, 1] = 1.0
    C[1, 4] = 1.0
    return 0


def dengue_system(params: DengueParameters = TABLE_8_1, n_intervals: int = 1000, n_h: str = "sum") -> RK4System:
    """The dengue model discretised by RK4 on a uniform grid of [0, T]."""
    return RK4System(
        rhs=_dengue_rhs,
        output=_infective_output,
        theta=params.theta(n_h),
        x0=np.array(params.x0, dtype=float),
        t=np.linspace(0.0, params.T, int(n_intervals) + 1),
        n_controls=2,
        n_outputs=2,
        state_names=("S_h", "I_h", "R_h", "S_v", "I_v"),
        control_names=("u1_vaccination", "u2_fogging"),
        output_names=("I_h", "I_v"),
    )


@dataclass(frozen=True, eq=False)
class DengueSolution:
    """Optimal vaccination/fogging for one ω.

    Attributes:
        omega: ω; j_x: J^x = ½(‖I_h‖² + ‖I_v‖²); j_u: J^u = ω/2‖u‖²; objective: J.
        j_x_uncontrolled: J^x with u = 0. solution: the :class:`TrackingSolution`.
    """

    omega: float
    j_x: float
    j_u: float
    objective: float
    j_x_uncontrolled: float
    solution: TrackingSolution


def solve_dengue(
    omega: float,
    params: DengueParameters = TABLE_8_1,
    *,
    n_intervals: int = 1000,
    n_h: str = "sum",
    method: str = "gauss_newton",
    u0: float = 0.0,
    **options,
) -> DengueSolution:
    """The optimal controls for weight ω (Eq 8.7) with u ∈ [0, 1]²."""
    system = dengue_system(params, n_intervals, n_h)
    problem = TrackingProblem(system, np.zeros((system.t.shape[0], 2)), alpha=float(omega), lower=0.0, upper=1.0)
    options.setdefault("gtol", 1e-6)
    options.setdefault("ftol", 1e-10)
    sol = solve_tracking(problem, u0, method=method, **options)
    _, Y0 = system.simulate(np.zeros((system.t.shape[0], 2)))
    jx0, _ = problem.objective_terms(np.zeros((system.t.shape[0], 2)), Y0)
    return DengueSolution(float(omega), sol.tracking, sol.regularisation, sol.objective, jx0, sol)
