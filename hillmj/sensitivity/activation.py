"""Chapter 3: first- and second-order sensitivities of the activation dynamics alone.

The two one-dimensional activation ODEs of thesis Ch 3, in the activity q itself:

* Zajac (Eq 3.1), parameters Λ_Z = (q_Z,0, σ, q0, τ, β) (Eq 3.22);
* Hatze's compact form (Eq 3.5), parameters Λ_H = (q_H,0, σ, q0, m, ρ_c, ν, ℓ_ρ, ℓ_CE,rel)
  (Eq 3.23), with ρ(ℓ_CE,rel) of Eq 3.4.

The sensitivities S_i = dq/dλ_i obey Eq 3.9 (Eq 3.12 for the initial condition q_0,init:
S(0) = 1) and the second-order sensitivities R_ij = d²q/dλ_idλ_j Eq 3.11 (M = 1):

    R_ij' = f_q R_ij + f_qq S_i S_j + f_qλ_i S_j + f_qλ_j S_i + f_λ_iλ_j,   R_ij(0) = 0.

The right-hand sides' first and second derivatives are exact: they are built factor by
factor with the product and chain rules (a value with its gradient and Hessian carried
through each elementary operation), not by differences. The relative sensitivities are
S̃_i = S_i λ_i/q (Eq 3.13) and R̃_ij = R_ij λ_iλ_j/q (Eq 3.14).

Closed forms: the simplified Zajac model (β = 1, q0 = 0, Eq 3.17-3.21), Zajac's general
linear solution, and Hatze's solution through the free-calcium variable γ (Eq 3.2-3.3:
γ(t) = σ + (γ0-σ)e^{-mt}, valid at constant σ and ℓ_CE). They are the independent checks of
the sensitivity equations and the fast model evaluations of the global analyses.

Thesis start values: Hatze's compact ODE is not Lipschitz at q = q0, so a row starting at
q0 starts at q0 + 2^-52 (first order, as the thesis' MATLAB eps) or at 1.1 q0 (second order:
the second-order equations overflow at q0 + eps, MODEL.md §4E).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

__all__ = [
    "ZAJAC_NAMES",
    "HATZE_NAMES",
    "CH3_ROWS",
    "CH3_ZAJAC",
    "CH3_HATZE",
    "TABLE_3_1",
    "EPS_MATLAB",
    "ActivationSensitivity",
    "activation_sensitivities",
    "rate_derivatives",
    "zajac_solution",
    "hatze_solution",
    "simplified_zajac",
    "chapter3_sensitivities",
    "second_order_extremes",
]

ZAJAC_NAMES = ("q_init", "sigma", "q0", "tau", "beta")
"""Λ_Z of Eq 3.22 (q_init = q_Z,0)."""
HATZE_NAMES = ("q_init", "sigma", "q0", "m", "rho_c", "nu", "l_rho", "l_ce_rel")
"""Λ_H of Eq 3.23 (q_init = q_H,0, l_ce_rel = ℓ_CE,rel)."""

EPS_MATLAB = 2.0**-52
"""The thesis' offset of a start at q0 (MATLAB eps, Ch 3 author's note)."""

CH3_ROWS = ((0.005, 0.01), (0.05, 0.1), (0.2, 0.4), (0.5, 1.0))
"""(q_init, σ) of the rows (i)-(iv) of Figs 3.2 and 3.3."""

CH3_ZAJAC = MappingProxyType({"beta=1": {"q0": 0.005, "tau": 1 / 40, "beta": 1.0},
                              "beta=1/3": {"q0": 0.005, "tau": 1 / 40, "beta": 1 / 3}})  # fmt: skip
"""The two columns of Fig 3.2."""
CH3_HATZE = MappingProxyType(
    {
        "nu=2": {"q0": 0.005, "m": 10.0, "rho_c": 9.10, "nu": 2.0, "l_rho": 2.9, "l_ce_rel": 1.0},
        "nu=3": {"q0": 0.005, "m": 10.0, "rho_c": 7.24, "nu": 3.0, "l_rho": 2.9, "l_ce_rel": 1.0},
    }
)
"""The two columns of Fig 3.3."""

TABLE_3_1 = MappingProxyType(
    {
        "beta": (0.1, 1.0),
        "l_ce_rel": (0.4, 1.6),
        "l_rho": (2.2, 3.6),
        "m": (3.0, 11.0),
        "nu": (1.5, 4.0),
        "q0": (0.001, 0.05),
        "q_init": (0.01, 1.0),
        "rho_c": (4.0, 11.0),
        "sigma": (0.0, 1.0),
        "tau": (0.01, 0.05),
    }
)
"""Table 3.1: lower and upper bounds of the global analysis of the activation dynamics."""


# ----------------------------------------------------------------------------------------------
# second-order jets: (value, gradient, Hessian) with exact product and chain rules


@njit(cache=True, error_model="numpy")
def _var(value, index, n):
    g = np.zeros(n)
    g[index] = 1.0
    return value, g, np.zeros((n, n))


@njit(cache=True, error_model="numpy")
def _const(value, n):
    return value, np.zeros(n), np.zeros((n, n))


@njit(cache=True, error_model="numpy")
def _add(a, b):
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


@njit(cache=True, error_model="numpy")
def _sub(a, b):
    return a[0] - b[0], a[1] - b[1], a[2] - b[2]


@njit(cache=True, error_model="numpy")
def _mul(a, b):
    return (
        a[0] * b[0],
        a[1] * b[0] + a[0] * b[1],
        a[2] * b[0] + a[0] * b[2] + np.outer(a[1], b[1]) + np.outer(b[1], a[1]),
    )


@njit(cache=True, error_model="numpy")
def _scale(a, c):
    return a[0] * c, a[1] * c, a[2] * c


@njit(cache=True, error_model="numpy")
def _recip(a):
    v = 1.0 / a[0]
    return v, -a[1] * v * v, -a[2] * v * v + 2.0 * np.outer(a[1], a[1]) * v * v * v


@njit(cache=True, error_model="numpy")
def _log(a):
    v = 1.0 / a[0]
    return math.log(a[0]), a[1] * v, a[2] * v - np.outer(a[1], a[1]) * v * v


@njit(cache=True, error_model="numpy")
def _exp(a):
    e = math.exp(a[0])
    return e, a[1] * e, (a[2] + np.outer(a[1], a[1])) * e


@njit(cache=True, error_model="numpy")
def _pow(base, exponent):
    """base^exponent = exp(exponent·ln base) for a positive base."""
    return _exp(_mul(exponent, _log(base)))


# The rate is differentiated in x = (d, parameters) with d = q - q0, the distance from the
# basic activity: a start at q0 + 2^-52 is then resolved to full relative precision (in q
# itself an increment below the float spacing at q0, 8.7e-19, is lost and the solution
# freezes, the numerical face of thesis Remark 2.2.2). q0 enters q = q0 + d linearly.


@njit(cache=True, error_model="numpy")
def _zajac_jet(x):
    n = 5
    d, s, q0, tau, beta = _var(x[0], 0, n), _var(x[1], 1, n), _var(x[2], 2, n), _var(x[3], 3, n), _var(x[4], 4, n)
    one = _const(1.0, n)
    num = _sub(_sub(_mul(s, _sub(one, q0)), _mul(_mul(s, _sub(one, beta)), d)), _mul(beta, d))
    return _mul(num, _recip(_mul(tau, _sub(one, q0))))


@njit(cache=True, error_model="numpy")
def _hatze_jet(x):
    n = 8
    d, s, q0, m = _var(x[0], 0, n), _var(x[1], 1, n), _var(x[2], 2, n), _var(x[3], 3, n)
    rc, nu, lr, lrel = _var(x[4], 4, n), _var(x[5], 5, n), _var(x[6], 6, n), _var(x[7], 7, n)
    one = _const(1.0, n)
    inv_nu = _recip(nu)
    # ρ(ℓ) = ρc ℓ (ℓρ - 1)/(ℓρ - ℓ), Eq 3.4
    rho = _mul(_mul(_mul(rc, lrel), _sub(lr, one)), _recip(_sub(lr, lrel)))
    one_q = _sub(_sub(one, q0), d)
    grow = _mul(_pow(one_q, _add(one, inv_nu)), _pow(d, _sub(one, inv_nu)))
    bracket = _sub(_mul(_mul(s, rho), grow), _mul(one_q, d))
    return _mul(_mul(_mul(nu, m), _recip(_sub(one, q0))), bracket)


def rate_derivatives(model: str, x) -> tuple[float, np.ndarray, np.ndarray]:
    """f = dq/dt, ∂f/∂x and ∂²f/∂x² of an activation ODE at x = (d, parameters), d = q - q0.

    ``model`` is ``"zajac"`` (x = (d, σ, q0, τ, β)) or ``"hatze"`` (x = (d, σ, q0, m, ρ_c, ν,
    ℓ_ρ, ℓ_CE,rel)); the derivatives with respect to q0 are at fixed d. Hatze needs
    0 < d < 1 - q0 (the derivatives are singular at q0 and 1).
    """
    x = np.asarray(x, dtype=float)
    jet = _zajac_jet(x) if model == "zajac" else _hatze_jet(x)
    return float(jet[0]), jet[1], jet[2]


@njit(cache=True, error_model="numpy")
def _augmented(model, z, p, n_par):
    """d/dt of z = (d, S (n), R (n×n)) for θ = (q_init, p), d = q - q0; Eq 3.9, 3.12, 3.11."""
    x = np.empty(n_par)  # (q, parameters)
    x[0] = z[0]
    x[1:] = p
    jet = _zajac_jet(x) if model == 0 else _hatze_jet(x)
    f, g, h = jet
    n = n_par  # θ has the same length as x: the initial condition replaces q
    dz = np.empty_like(z)
    dz[0] = f
    s = z[1 : 1 + n]
    fy = g[0]
    # f_θ: zero for q_init (θ_0), the parameter derivatives otherwise
    for i in range(n):
        f_th = g[i] if i > 0 else 0.0
        dz[1 + i] = fy * s[i] + f_th
    if z.shape[0] > 1 + n:
        r = z[1 + n :].reshape(n, n)
        fyy = h[0, 0]
        out = dz[1 + n :].reshape(n, n)
        for i in range(n):
            fyi = h[0, i] if i > 0 else 0.0
            for j in range(n):
                fyj = h[0, j] if j > 0 else 0.0
                fij = h[i, j] if (i > 0 and j > 0) else 0.0
                out[i, j] = fy * r[i, j] + fyy * s[i] * s[j] + fyi * s[j] + fyj * s[i] + fij
    return dz


@njit(cache=True, error_model="numpy")
def _augmented_jacobian(model, z, p, n_par):
    """d(dz/dt)/dz for the stiff solver: exact for first order; for second order without the
    third derivatives of f (a Newton matrix needs no more)."""
    x = np.empty(n_par)
    x[0] = z[0]
    x[1:] = p
    jet = _zajac_jet(x) if model == 0 else _hatze_jet(x)
    _, g, h = jet
    n = n_par
    m = z.shape[0]
    jac = np.zeros((m, m))
    fy, fyy = g[0], h[0, 0]
    jac[0, 0] = fy
    s = z[1 : 1 + n]
    for i in range(n):
        fyi = h[0, i] if i > 0 else 0.0
        jac[1 + i, 0] = fyy * s[i] + fyi
        jac[1 + i, 1 + i] = fy
    if m > 1 + n:
        r = z[1 + n :].reshape(n, n)
        for i in range(n):
            fyi = h[0, i] if i > 0 else 0.0
            for j in range(n):
                fyj = h[0, j] if j > 0 else 0.0
                row = 1 + n + i * n + j
                jac[row, 0] = fyy * r[i, j]
                jac[row, row] = fy
                jac[row, 1 + i] += fyy * s[j] + fyj
                jac[row, 1 + j] += fyy * s[i] + fyi
    return jac


@dataclass(frozen=True, eq=False)
class ActivationSensitivity:
    """Sensitivities of the activity q(t) of a one-dimensional activation ODE.

    Attributes:
        model: ``"zajac"`` or ``"hatze"``.
        t: times [s].
        q: activity q(t) [-].
        parameter_names: θ (:data:`ZAJAC_NAMES` or :data:`HATZE_NAMES`).
        parameter_values: θ's values.
        S: first-order sensitivities dq/dθ_i, shape (n_t, n).
        R: second-order sensitivities d²q/dθ_idθ_j, shape (n_t, n, n), or None.
    """

    model: str
    t: np.ndarray
    q: np.ndarray
    parameter_names: tuple[str, ...]
    parameter_values: np.ndarray
    S: np.ndarray
    R: np.ndarray | None

    @property
    def S_rel(self) -> np.ndarray:
        """S̃_i = S_i θ_i/q (Eq 3.13)."""
        return self.S * self.parameter_values[None, :] / self.q[:, None]

    @property
    def R_rel(self) -> np.ndarray:
        """R̃_ij = R_ij θ_iθ_j/q (Eq 3.14)."""
        if self.R is None:
            raise ValueError("second-order sensitivities were not computed: pass order=2")
        th = self.parameter_values
        return self.R * th[None, :, None] * th[None, None, :] / self.q[:, None, None]

    def index(self, name: str) -> int:
        if name not in self.parameter_names:
            raise ValueError(f"unknown parameter {name!r}: expected one of {', '.join(self.parameter_names)}")
        return self.parameter_names.index(name)


def _parameters(model: str, params: dict) -> tuple[tuple[str, ...], np.ndarray]:
    names = ZAJAC_NAMES if model == "zajac" else HATZE_NAMES
    missing = [n for n in names if n not in params]
    extra = sorted(set(params) - set(names))
    if missing or extra:
        raise ValueError(
            f"{model} activation needs the parameters {', '.join(names)}; missing {missing}, unknown {extra}"
        )
    values = np.array([float(params[n]) for n in names])
    if model == "hatze":
        q_init, q0 = values[0], values[2]
        if not (q0 < q_init < 1.0):
            raise ValueError(
                f"q_init = {q_init!r} is invalid for Hatze's compact ODE: expected q0 < q_init < 1 (q0 = {q0!r}); "
                f"start above the non-Lipschitz point, e.g. q0 + 2**-52"
            )
    return names, values


def activation_sensitivities(
    model: str, params: dict, t, *, order: int = 1, rtol: float = 1e-10, atol: float = 1e-14
) -> ActivationSensitivity:
    """q(t) and its first (and second) order sensitivities by Eqs 3.9, 3.11, 3.12.

    Args:
        model: ``"zajac"`` (Eq 3.1) or ``"hatze"`` (Eq 3.5).
        params: values of :data:`ZAJAC_NAMES` or :data:`HATZE_NAMES`.
        t: sample times [s], increasing from 0.
        order: 1 or 2.
        rtol, atol: tolerances of the integration (scipy LSODA with the analytic Jacobian:
            the sensitivity equations are stiff right after a start near Hatze's
            non-Lipschitz q0, where a difference-quotient Jacobian would step below q0).
    """
    if model not in ("zajac", "hatze"):
        raise ValueError(f"model = {model!r} is invalid: expected 'zajac' or 'hatze'")
    if order not in (1, 2):
        raise ValueError(f"order = {order!r} is invalid: expected 1 or 2")
    names, values = _parameters(model, params)
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be increasing sample times starting at 0")
    n = len(names)
    q0 = values[2]
    z0 = np.zeros(1 + n + (n * n if order == 2 else 0))
    z0[0] = values[0] - q0
    # Eq 3.12 in d = q - q0: dd/dq_init = 1 and dd/dq0 = -1 at t = 0 (so dq/dθ(0) = e_q_init)
    z0[1] = 1.0
    z0[1 + 2] = -1.0
    # Hatze's d is controlled relative to itself (it starts at 2^-52 in the thesis' row i);
    # Zajac's may start at exactly 0 and needs an absolute tolerance
    atol_z = np.full(z0.shape, atol)
    if model == "hatze":
        atol_z[0] = 1e-300
    p = values[1:].copy()
    code = 0 if model == "zajac" else 1
    sol = solve_ivp(
        lambda _t, z: _augmented(code, z, p, n),
        (0.0, float(t[-1])),
        z0,
        method="LSODA",
        jac=lambda _t, z: _augmented_jacobian(code, z, p, n),
        t_eval=t,
        rtol=rtol,
        atol=atol_z,
    )
    if not sol.success:
        raise RuntimeError(f"the {model} sensitivity equations failed: {sol.message}")
    z = sol.y.T
    s_q = z[:, 1 : 1 + n].copy()
    s_q[:, 2] += 1.0  # q = q0 + d
    return ActivationSensitivity(
        model=model,
        t=t,
        q=q0 + z[:, 0],
        parameter_names=names,
        parameter_values=values,
        S=s_q,
        R=z[:, 1 + n :].reshape(-1, n, n).copy() if order == 2 else None,
    )


# ----------------------------------------------------------------------------------------------
# closed forms


def simplified_zajac(t, sigma: float = 1.0, tau: float = 1 / 40, q_init: float = 0.05) -> dict[str, np.ndarray]:
    """Eq 3.18-3.21: q(t) of dq/dt = (σ - q)/τ and its relative sensitivities to σ, τ, q_Z,0."""
    t = np.asarray(t, dtype=float)
    e = np.exp(t / tau)
    den = sigma * (e - 1.0) + q_init
    return {
        "q": sigma * (1.0 - 1.0 / e) + q_init / e,
        "sigma": sigma * (e - 1.0) / den,
        "tau": t * (q_init - sigma) / (tau * den),
        "q_init": q_init / den,
    }


def zajac_solution(t, q_init, sigma, q0, tau, beta) -> np.ndarray:
    """Closed-form solution of Eq 3.1 at constant σ (vectorised over parameter arrays)."""
    k = (beta + sigma - beta * sigma) / (tau * (1.0 - q0))
    q_star = (sigma + beta * q0 - beta * sigma * q0) / (beta + sigma - beta * sigma)
    return q_star + (q_init - q_star) * np.exp(-k * np.asarray(t))


def hatze_solution(t, q_init, sigma, q0, m, rho_c, nu, l_rho, l_ce_rel) -> np.ndarray:
    """Closed-form solution of Hatze's activation at constant σ and ℓ_CE (Eq 3.2-3.4).

    γ(t) = σ + (γ0 - σ)e^{-mt} with γ0 from q_init by inverting Eq 3.3; q = q_H(γ). This is
    the solution of the compact ODE 3.5 that leaves q0 (a start at q_init <= q0 starts from
    rest, γ0 = 0: q below the basic activity is outside Hatze's model).
    """
    rho = rho_c * l_ce_rel * (l_rho - 1.0) / (l_rho - l_ce_rel)  # Eq 3.4, as kernels.rho
    ratio = np.clip((np.asarray(q_init) - q0) / (1.0 - np.asarray(q_init)), 0.0, None)
    gamma0 = ratio ** (1.0 / nu) / rho
    gamma = sigma + (gamma0 - sigma) * np.exp(-m * np.asarray(t))
    y = (rho * gamma) ** nu
    return (q0 + y) / (1.0 + y)


# ----------------------------------------------------------------------------------------------
# the thesis' figure sets


def chapter3_sensitivities(model: str, variant: str, row: int, *, order: int = 1, t_end: float = 0.5, n_t: int = 1001):
    """One panel of Fig 3.2 (Zajac) or Fig 3.3 (Hatze): variant is a key of
    :data:`CH3_ZAJAC` / :data:`CH3_HATZE`, row 0-3 the (q_init, σ) of :data:`CH3_ROWS`.

    Hatze's row (i) starts at q0 + 2^-52 for first order and 1.1 q0 for second order.
    """
    sets = CH3_ZAJAC if model == "zajac" else CH3_HATZE
    if variant not in sets:
        raise ValueError(f"variant {variant!r} is invalid: expected one of {', '.join(sets)}")
    if not 0 <= row < len(CH3_ROWS):
        raise ValueError(f"row = {row!r} is invalid: expected 0-3 for rows (i)-(iv)")
    q_init, sigma = CH3_ROWS[row]
    params = dict(sets[variant], q_init=q_init, sigma=sigma)
    if model == "hatze" and q_init <= params["q0"]:
        params["q_init"] = params["q0"] + EPS_MATLAB if order == 1 else 1.1 * params["q0"]
    return activation_sensitivities(model, params, np.linspace(0.0, t_end, n_t), order=order)


def second_order_extremes(model: str, *, order_pairs: Sequence[tuple[str, str]] | None = None, **kwargs):
    """min and max of every R̃_ij over the four rows and both variants (Ch 3.7.1).

    Returns a dict (name_i, name_j) -> (min, argmin (variant, row), max, argmax (variant, row)).
    """
    sets = CH3_ZAJAC if model == "zajac" else CH3_HATZE
    best: dict = {}
    for variant in sets:
        for row in range(len(CH3_ROWS)):
            res = chapter3_sensitivities(model, variant, row, order=2, **kwargs)
            rr = res.R_rel
            names = res.parameter_names
            for i in range(len(names)):
                for j in range(i, len(names)):
                    key = (names[i], names[j])
                    if order_pairs is not None and key not in order_pairs:
                        continue
                    lo, hi = float(np.min(rr[:, i, j])), float(np.max(rr[:, i, j]))
                    cur = best.get(key)
                    if cur is None:
                        best[key] = [lo, (variant, row), hi, (variant, row)]
                        continue
                    if lo < cur[0]:
                        cur[0], cur[1] = lo, (variant, row)
                    if hi > cur[2]:
                        cur[2], cur[3] = hi, (variant, row)
    return {k: tuple(v) for k, v in best.items()}
