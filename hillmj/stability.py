"""Equilibria and their stability (thesis Chapter 2).

* Activation dynamics: closed-form equilibria of Zajac (Eq 2.3, 2.4) and Hatze (Eq 2.6) with
  their classification: Zajac's single equilibrium is exponentially stable; Hatze's q3* is
  stable with slope -m, q = 1 unstable with slope +νm, q0 semi-stable (non-Lipschitz) for
  σ > 0 and stable with slope -νm for σ = 0.
* Simplified contraction dynamics (Eq 2.7-2.10): the fold (saddle-node) bifurcation of the
  CE equilibria in the external force F_CE, with closed-form equilibria.
* The complete coupled model (Eq 2.11-2.13): the equilibrium CE length over a grid of MTC
  lengths and stimulations for both activation models (the Fig 2.8 table) and the Jacobian
  of the coupled (activation, l_CE) dynamics at an equilibrium with its eigenvalues. The
  force-velocity relation has a kink at v_CE = 0, so the Jacobian is one-sided: it is
  reported on the concentric and on the eccentric side, and the equilibrium is called stable
  when both sides have eigenvalues with negative real part.

Activation rows are in q coordinates (the thesis'), also for Hatze's compact form, which
hillmj integrates in u = (q-q0)^(1/ν).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import kernels as K
from .equilibrium import Equilibrium, NoEquilibriumError, find_equilibrium
from .params import HatzeActivation, Muscle, ZajacActivation

__all__ = [
    "ActivationEquilibrium",
    "zajac_equilibrium",
    "hatze_equilibria",
    "hatze_compact_slope",
    "FoldEquilibrium",
    "simplified_contraction_rate",
    "fold_equilibria",
    "EquilibriumMap",
    "equilibrium_map",
    "CoupledStability",
    "coupled_stability",
]


@dataclass(frozen=True)
class ActivationEquilibrium:
    """An equilibrium of the activation dynamics in q coordinates.

    Attributes:
        q: equilibrium activity.
        slope: d(dq/dt)/dq there [1/s] (NaN where undefined: Hatze's q0 for σ > 0).
        kind: ``"stable"``, ``"unstable"`` or ``"semi-stable"``.
    """

    q: float
    slope: float
    kind: str


def zajac_equilibrium(sigma: float, beta: float, q0: float, tau: float) -> ActivationEquilibrium:
    """Zajac's equilibrium q* = (σ + βq0 - βσq0)/(β + σ - βσ) (Eq 2.3) and slope (Eq 2.4)."""
    act = ZajacActivation(tau=tau, beta=beta, q0=q0)
    a = np.zeros(K.N_ACT)
    a[K.Q0], a[K.TAU], a[K.BETA] = act.q0, act.tau, act.beta
    q, _ = K.steady_activation(float(sigma), 1.0, 1.0, K.ZAJAC, a)
    slope = -(beta + sigma - beta * sigma) / (tau * (1.0 - q0))
    return ActivationEquilibrium(float(q), float(slope), "stable")


def hatze_compact_slope(q: float, sigma: float, rho: float, nu: float, m: float, q0: float) -> float:
    """d/dq of the compact Hatze right-hand side in q (thesis §2.2.2, derivative of Eq 2.5).

    f'(q) = mν/(1-q0)·[2q - q0 - 1 + σρ((1-q)/(q-q0))^(1/ν)(-2q + q0 + 1 + (q0-1)/ν)].
    Undefined (NaN) at q = q0 for σ > 0.
    """
    if q <= q0:
        return -nu * m if sigma == 0.0 else float("nan")
    ratio = ((1.0 - q) / (q - q0)) ** (1.0 / nu) if q < 1.0 else 0.0
    return m * nu / (1.0 - q0) * (2.0 * q - q0 - 1.0 + sigma * rho * ratio * (-2.0 * q + q0 + 1.0 + (q0 - 1.0) / nu))


def hatze_equilibria(sigma: float, rho: float, nu: float, m: float, q0: float) -> tuple[ActivationEquilibrium, ...]:
    """Hatze's equilibria q0, 1 and q3* = ((ρσ)^ν + q0)/((ρσ)^ν + 1) (Eq 2.6), classified.

    Args:
        sigma: stimulation; rho: ρ(l_rel) at the CE length considered; nu, m, q0: Hatze
            parameters.
    """
    HatzeActivation(m=m, nu=nu, rho_c=max(rho, 1e-300), q0=q0)  # validates the parameters
    rs = (rho * sigma) ** nu
    q3 = (rs + q0) / (rs + 1.0)
    eqs = []
    if sigma > 0.0:
        eqs.append(ActivationEquilibrium(q0, float("nan"), "semi-stable"))
        eqs.append(ActivationEquilibrium(float(q3), hatze_compact_slope(q3, sigma, rho, nu, m, q0), "stable"))
    else:
        eqs.append(ActivationEquilibrium(q0, -nu * m, "stable"))
    eqs.append(ActivationEquilibrium(1.0, hatze_compact_slope(1.0, sigma, rho, nu, m, q0), "unstable"))
    return tuple(eqs)


# ------------------------------------------------------------------------------------------
# simplified contraction dynamics and the fold bifurcation


@dataclass(frozen=True)
class FoldEquilibrium:
    """An equilibrium of the simplified contraction dynamics (Eq 2.7).

    Attributes:
        l_ce: CE length [m].
        slope: d f_S/d l_CE (Eq 2.10) [1/s].
        kind: ``"stable"`` (ascending limb), ``"unstable"`` (descending limb) or
            ``"semi-stable"`` (the saddle-node at l_CE,opt).
    """

    l_ce: float
    slope: float
    kind: str


def simplified_contraction_rate(muscle: Muscle, l_ce, f_ce: float, q: float = 1.0) -> np.ndarray:
    """f_S(l_CE) = b_rel l_opt (1 - (q F_isom + a_rel)/(F_CE/F_max + a_rel)) (Eq 2.7).

    a_rel and b_rel are the constants a_rel,0(1+3q)/4 and b_rel,0(3+4q)/7 (no F_isom factor),
    F_CE is a constant external force [N].
    """
    ce = muscle.ce
    a_rel = ce.a_rel0 * (1.0 + 3.0 * q) / 4.0
    b_rel = ce.b_rel0 * (3.0 + 4.0 * q) / 7.0
    l = np.asarray(l_ce, dtype=float)
    f_isom = _f_isom(muscle, l)
    return b_rel * ce.l_ce_opt * (1.0 - (q * f_isom + a_rel) / (f_ce / ce.f_max + a_rel))


def _f_isom(muscle: Muscle, l) -> np.ndarray:
    from .forces import mtc_forces

    l = np.asarray(l, dtype=float)
    return mtc_forces(muscle, l, l + 1.0, 0.0, 1.0).F_isom


def fold_equilibria(muscle: Muscle, f_ce: float, q: float = 1.0) -> tuple[FoldEquilibrium, ...]:
    """Closed-form equilibria of Eq 2.7: F_isom(l*) = F_CE/(q F_max) (Eq 2.8).

    Two (stable ascending, unstable descending) if F_CE < q F_max, the saddle-node l_CE,opt if
    equal, none above: a fold bifurcation with normal form du/dt = μ - u² (Eq 2.9).
    """
    ce = muscle.ce
    c = f_ce / (q * ce.f_max)
    a_rel = ce.a_rel0 * (1.0 + 3.0 * q) / 4.0
    b_rel = ce.b_rel0 * (3.0 + 4.0 * q) / 7.0
    if c > 1.0 or c <= 0.0:
        return ()
    if c == 1.0:
        return (FoldEquilibrium(ce.l_ce_opt, 0.0, "semi-stable"),)
    z = -math.log(c)
    out = []
    for side, w, nu in ((-1.0, ce.delta_w_asc, ce.nu_asc), (1.0, ce.delta_w_des, ce.nu_des)):
        l = ce.l_ce_opt * (1.0 + side * w * z ** (1.0 / nu))
        # Eq 2.10 with dF_isom/dl = -F_isom ν u^(ν-1) sign(x)/(W l_opt), u = |x|/W = z^(1/ν)
        dfi = -c * nu * z ** ((nu - 1.0) / nu) * side / (w * ce.l_ce_opt)
        slope = -b_rel * ce.l_ce_opt * q * dfi / (f_ce / ce.f_max + a_rel)
        out.append(FoldEquilibrium(float(l), float(slope), "stable" if slope < 0 else "unstable"))
    return tuple(out)


# ------------------------------------------------------------------------------------------
# the complete model


@dataclass(frozen=True)
class EquilibriumMap:
    """Equilibrium CE lengths over MTC lengths × stimulations (thesis Fig 2.8).

    Attributes:
        l_mtc_rel: relative MTC lengths (rows).
        sigma: stimulations (columns).
        l_ce_rel: dict activation name -> array (rows × columns) of l_CE*/l_CE,opt; NaN where
            no equilibrium exists (see ``notes``).
        notes: reasons for NaN entries.
    """

    l_mtc_rel: np.ndarray
    sigma: np.ndarray
    l_ce_rel: dict[str, np.ndarray]
    notes: tuple[str, ...]

    def rows(self) -> list[dict[str, float | str]]:
        """Long-format table rows (activation, l_mtc_rel, sigma, l_ce_rel)."""
        out = []
        for name, arr in self.l_ce_rel.items():
            for i, r in enumerate(self.l_mtc_rel):
                for j, s in enumerate(self.sigma):
                    out.append(
                        {"activation": name, "l_mtc_rel": float(r), "sigma": float(s), "l_ce_rel": float(arr[i, j])}
                    )
        return out


def equilibrium_map(
    muscles: dict[str, Muscle],
    l_mtc_rel=(0.7, 0.8, 0.9, 1.0, 1.1, 1.2),
    sigma=(0.0, 0.2, 0.4, 0.6, 0.8, 1.0),
) -> EquilibriumMap:
    """The Fig 2.8 table: l_CE*/l_CE,opt for each muscle (e.g. Hatze and Zajac variants)."""
    l_rel = np.asarray(l_mtc_rel, dtype=float)
    sig = np.asarray(sigma, dtype=float)
    table: dict[str, np.ndarray] = {}
    notes: list[str] = []
    for name, muscle in muscles.items():
        arr = np.full((l_rel.size, sig.size), np.nan)
        for i, r in enumerate(l_rel):
            for j, s in enumerate(sig):
                try:
                    eq = find_equilibrium(muscle, r * muscle.l_mtc_ref, float(s))
                    arr[i, j] = eq.l_ce / muscle.ce.l_ce_opt
                except NoEquilibriumError as exc:
                    notes.append(f"{name}, l_mtc_rel={r:g}, sigma={s:g}: {exc}")
        table[name] = arr
    return EquilibriumMap(l_rel, sig, table, tuple(notes))


@dataclass(frozen=True)
class CoupledStability:
    """Linear stability of the coupled (q, l_CE) dynamics at an isometric equilibrium.

    Attributes:
        equilibrium: the equilibrium.
        jacobian_concentric, jacobian_eccentric: 2×2 one-sided Jacobians
            d(dq/dt, dl_CE/dt)/d(q, l_CE) (γ instead of q for Hatze's gamma form).
        eigenvalues_concentric, eigenvalues_eccentric: their eigenvalues [1/s].
        stable: all eigenvalues of both sides have negative real part.
    """

    equilibrium: Equilibrium
    jacobian_concentric: np.ndarray
    jacobian_eccentric: np.ndarray
    eigenvalues_concentric: np.ndarray
    eigenvalues_eccentric: np.ndarray
    stable: bool


def _activation_row(muscle: Muscle, q: float, state: float, l_ce: float, sigma: float) -> tuple[float, float]:
    """(d rate/d state, d rate/d l_CE) in q coordinates (γ for the gamma form)."""
    p, kind, a = K.pack(muscle)
    l_opt = p[K.L_OPT]
    act = muscle.activation
    if kind == K.HATZE_COMPACT:
        assert isinstance(act, HatzeActivation)
        rho = float(K.rho(l_ce / l_opt, a))
        dq = hatze_compact_slope(q, sigma, rho, act.nu, act.m, act.q0)
        if sigma == 0.0 or q <= act.q0:
            return dq, 0.0
        lr, l_rel = act.l_rho, l_ce / l_opt
        drho_dl = act.rho_c * (lr - 1.0) * lr / ((lr - l_rel) ** 2) / l_opt
        grow = (
            act.nu
            * act.m
            / (1.0 - act.q0)
            * sigma
            * (1.0 - q) ** (1.0 + 1.0 / act.nu)
            * (q - act.q0) ** (1.0 - 1.0 / act.nu)
        )
        return dq, grow * drho_dl
    g_rate = np.zeros(K.N_ACT_IN)
    g_q = np.zeros(K.N_ACT_IN)
    K.activation_gradient(state, sigma, l_ce, l_opt, kind, a, g_rate, g_q)
    return float(g_rate[K.IN_ACT_STATE]), float(g_rate[K.IN_ACT_L_CE])


def coupled_stability(muscle: Muscle, l_mtc: float, sigma: float, *, offset: float = 1e-9) -> CoupledStability:
    """Jacobian and eigenvalues of the coupled model at the isometric equilibrium.

    The one-sided Jacobians are evaluated at l_CE* ∓ ``offset``·l_CE,opt, where v_CE > 0
    (eccentric side) and v_CE < 0 (concentric side).
    """
    eq = find_equilibrium(muscle, l_mtc, sigma)
    p, kind, a = K.pack(muscle)
    l_opt = p[K.L_OPT]
    jacs = []
    for side in (+1.0, -1.0):  # +: l_CE above the root, Φ < 0, concentric; -: eccentric
        l_ce = eq.l_ce + side * offset * l_opt
        state = eq.activation_state
        q = K.activity(state, l_ce, l_opt, kind, a)
        vals = np.empty(K.N_FORCE_OUT)
        g = np.empty((K.N_FORCE_OUT, K.N_FORCE_IN))
        K.force_law_gradient(l_ce, l_mtc, 0.0, q, p, vals, g)
        dv_dq = g[K.OUT_V_CE, K.IN_Q]
        dv_dl = g[K.OUT_V_CE, K.IN_L_CE]
        if kind == K.HATZE_GAMMA:
            gr = np.zeros(K.N_ACT_IN)
            gq = np.zeros(K.N_ACT_IN)
            K.activation_gradient(state, sigma, l_ce, l_opt, kind, a, gr, gq)
            dv_dl = dv_dl + dv_dq * gq[K.IN_ACT_L_CE]
            dv_dstate = dv_dq * gq[K.IN_ACT_STATE]
        else:
            dv_dstate = dv_dq
        r_s, r_l = _activation_row(muscle, eq.q, state, l_ce, sigma)
        jacs.append(np.array([[r_s, r_l], [dv_dstate, dv_dl]]))
    j_con, j_ecc = jacs
    ev_c = np.linalg.eigvals(j_con) if np.all(np.isfinite(j_con)) else np.full(2, np.nan)
    ev_e = np.linalg.eigvals(j_ecc) if np.all(np.isfinite(j_ecc)) else np.full(2, np.nan)
    stable = bool(np.all(ev_c.real < 0) and np.all(ev_e.real < 0))
    return CoupledStability(eq, j_con, j_ecc, ev_c, ev_e, stable)


# ------------------------------------------------------------------------------------------
# slope fields (data for Figs 2.1, 2.3, 2.5, 2.7) and Φ curves (Fig 2.6)


@dataclass(frozen=True)
class SlopeField:
    """Direction field dy/dt on a (t, y) grid plus sample trajectories and equilibria.

    Attributes:
        t: time grid [s]; y: ordinate grid; dydt: slopes, shape (len(y), len(t)).
        trajectories: tuple of (t, y) arrays.
        equilibria: tuple of (value, kind) horizontal lines.
        ylabel, title: labels for plotting.
    """

    t: np.ndarray
    y: np.ndarray
    dydt: np.ndarray
    trajectories: tuple[tuple[np.ndarray, np.ndarray], ...]
    equilibria: tuple[tuple[float, str], ...]
    ylabel: str
    title: str


def _integrate_1d(rate, y0s, t_end, n=400):
    from scipy.integrate import solve_ivp

    t_eval = np.linspace(0.0, t_end, n)
    out = []
    for y0 in y0s:
        sol = solve_ivp(lambda t, y: [rate(t, y[0])], (0.0, t_end), [y0], t_eval=t_eval, rtol=1e-9, atol=1e-12)
        out.append((sol.t, sol.y[0]))
    return tuple(out)


def zajac_slope_field(sigma=0.5, beta=0.8, tau=1 / 40, q0=0.01, t_end=0.2, n=21) -> SlopeField:
    """Fig 2.1: Zajac's direction field with its exponentially stable equilibrium."""
    eq = zajac_equilibrium(sigma, beta, q0, tau)

    def rate(t, q):
        return (sigma * (1 - q0) - sigma * (1 - beta) * (q - q0) - beta * (q - q0)) / (tau * (1 - q0))

    t = np.linspace(0.0, t_end, n)
    y = np.linspace(0.0, 1.0, n)
    slopes = np.tile(np.array([rate(0.0, q) for q in y])[:, None], (1, n))
    trajs = _integrate_1d(rate, (0.02, 0.2, 0.9, 1.0), t_end)
    return SlopeField(t, y, slopes, trajs, ((eq.q, eq.kind),), "q [-]",
                      f"Zajac: sigma={sigma:g}, beta={beta:g}, tau={tau:g} s, q0={q0:g}; q*={eq.q:.4f}")  # fmt: skip


def hatze_slope_field(
    sigma=0.1, nu=3.0, m=11.0, rho_c=9.0, l_rho=2.9, l_rel=1.0, q0=0.001, t_end=0.5, n=21
) -> SlopeField:
    """Fig 2.3: Hatze's compact ODE in q: q0 semi-stable, q3* stable, 1 unstable."""
    a = np.zeros(K.N_ACT)
    a[K.Q0], a[K.L_RHO], a[K.RHO_C], a[K.M_HATZE], a[K.NU_HATZE] = q0, l_rho, rho_c, m, nu
    rho = float(K.rho(l_rel, a))
    eqs = hatze_equilibria(sigma, rho, nu, m, q0)

    def rate(t, q):
        return float(K.compact_rate_q(q, sigma, l_rel, a))

    t = np.linspace(0.0, t_end, n)
    y = np.linspace(q0, 1.0, n)
    slopes = np.tile(np.array([rate(0.0, q) for q in y])[:, None], (1, n))
    trajs = _integrate_1d(rate, (1.1 * q0, 0.05, 0.7, 0.999), t_end)
    return SlopeField(t, y, slopes, trajs, tuple((e.q, e.kind) for e in eqs), "q [-]",
                      f"Hatze: sigma={sigma:g}, nu={nu:g}, m={m:g}, rho_c={rho_c:g}, q0={q0:g}")  # fmt: skip


def fold_slope_field(muscle: Muscle, f_ce: float, q: float = 1.0, t_end: float = 0.05, n=21) -> SlopeField:
    """Fig 2.5: the simplified contraction dynamics (Eq 2.7) at one external force F_CE."""
    l_opt = muscle.ce.l_ce_opt
    y = np.linspace(0.3 * l_opt, 1.7 * l_opt, n)
    t = np.linspace(0.0, t_end, n)
    slopes = np.tile(simplified_contraction_rate(muscle, y, f_ce, q)[:, None], (1, n))

    def rate(t, l):
        return float(simplified_contraction_rate(muscle, np.array([l]), f_ce, q)[0])

    trajs = _integrate_1d(rate, tuple(np.linspace(0.35, 1.3, 6) * l_opt), t_end)
    eqs = tuple((e.l_ce, e.kind) for e in fold_equilibria(muscle, f_ce, q))
    return SlopeField(t, y, slopes, trajs, eqs, "l_CE [m]", f"F_CE = {f_ce / muscle.ce.f_max:g} F_max")


def coupled_slope_field(muscle: Muscle, l_mtc: float, sigma: float = 1.0, t_end: float = 0.5, n=21) -> SlopeField:
    """Fig 2.7: dl_CE/dt over (t, l_CE) of the complete model at fixed l_MTC and σ.

    q(t) starts at 1.1 q0 (Remark 2.2.2) and is integrated with l_CE frozen at each grid
    value; trajectories are full simulations from several l_CE,0 with the same q(0).
    """
    from .protocols import Isometric
    from .simulate import simulate
    from .stimulation import Stimulation

    p, kind, a = K.pack(muscle)
    l_opt = p[K.L_OPT]
    q_init = 1.1 * muscle.activation.q0
    eq = find_equilibrium(muscle, l_mtc, sigma)
    y = np.linspace(0.3 * l_opt, min(1.3 * l_opt, l_mtc - muscle.see.l_see0), n)
    t = np.linspace(0.0, t_end, n)
    slopes = np.empty((n, n))
    for i, l in enumerate(y):
        state0 = K.state_from_activity(q_init, l, l_opt, kind, a)
        from scipy.integrate import solve_ivp

        sol = solve_ivp(lambda tt, s, l=l: [K.activation_rate(s[0], sigma, l, l_opt, kind, a)], (0, t_end), [state0],
                        t_eval=t, rtol=1e-9, atol=1e-12)  # fmt: skip
        for j in range(n):
            qj = K.activity(sol.y[0, j], l, l_opt, kind, a)
            slopes[i, j] = K.force_law(l, l_mtc, 0.0, qj, p)[1]
    trajs = []
    proto = Isometric(l_mtc=l_mtc, stimulation=Stimulation.constant(sigma), t_span=(0.0, t_end))
    for l0 in np.linspace(y[0], y[-1], 5):
        r = simulate(muscle, proto, initial_state=(q_init, l0, l_mtc, 0.0), dt=t_end / 400)
        trajs.append((r.t, r.l_CE))
    return SlopeField(t, y, slopes, tuple(trajs), ((eq.l_ce, "stable" if eq.stable else "unstable"),), "l_CE [m]",
                      f"l_MTC = {l_mtc / muscle.l_mtc_ref:.2f} l_ref, sigma = {sigma:g}")  # fmt: skip


@dataclass(frozen=True)
class PhiCurves:
    """Φ(l_CE) of Eq 2.13 for several MTC lengths and stimulations (Fig 2.6)."""

    l_ce: np.ndarray
    curves: dict[tuple[float, float], np.ndarray]  # (l_mtc_rel, sigma) -> Φ [N]
    roots: dict[tuple[float, float], float]


def phi_curves(muscle: Muscle, l_mtc_rel=(0.9, 1.0, 1.1), sigma=(0.0, 1.0), n: int = 300) -> PhiCurves:
    """Φ over l_CE ∈ [0.3, 1.4] l_CE,opt for each (l_MTC/l_ref, σ), with the roots."""
    from .equilibrium import equilibrium_residual

    l_opt = muscle.ce.l_ce_opt
    l_ce = np.linspace(0.3 * l_opt, 1.4 * l_opt, n)
    curves, roots = {}, {}
    for r in l_mtc_rel:
        for s in sigma:
            curves[(r, s)] = equilibrium_residual(muscle, l_ce, r * muscle.l_mtc_ref, s)
            try:
                roots[(r, s)] = find_equilibrium(muscle, r * muscle.l_mtc_ref, s).l_ce
            except NoEquilibriumError:
                roots[(r, s)] = float("nan")
    return PhiCurves(l_ce, curves, roots)
