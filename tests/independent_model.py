"""An independent, deliberately plain Python implementation of the MTC model.

Written directly from MODEL.md §1 (thesis Eqs 2.2, 3.2-3.5, 7.3-7.13) without importing
anything from hillmj's numerics, so tests can compare hillmj against it, and the benchmark
can time a "straightforward solve_ivp + plain-Python right-hand side" against hillmj's
compiled path. Parameters come in as a plain dict of floats (the flat names of
hillmj.params). The compact Hatze ODE is written in q itself (Eq 3.5), started just above
q0 as the thesis does.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def params_of(muscle) -> dict:
    """Flatten a hillmj Muscle into a dict (the only place this module touches hillmj)."""
    d = {n: muscle.get(n) for n in muscle.parameter_names}
    d["eccentric"] = bool(muscle.ce.eccentric)
    d["kind"] = muscle.activation.kind
    d["form"] = getattr(muscle.activation, "form", "")
    return d


def forces(l_ce, l_mtc, dl_mtc, q, P):
    """(F_MTC, v_CE, F_SEE, F_PEE, F_isom, F_CE, F_SDE) by MODEL.md §1.2-1.8."""
    lopt, fmax = P["l_ce_opt"], P["f_max"]
    rel = l_ce / lopt - 1.0
    if l_ce < lopt:
        f_isom = math.exp(-(abs(rel / P["delta_w_asc"]) ** P["nu_asc"]))
    else:
        f_isom = math.exp(-(abs(rel / P["delta_w_des"]) ** P["nu_des"]))
    l_pee0 = P["l_pee0_rel"] * lopt
    if l_ce < l_pee0:
        f_pee = 0.0
    else:
        f_pee = fmax * P["f_pee"] * ((l_ce - l_pee0) / (lopt * (1 + P["delta_w_des"]) - l_pee0)) ** P["nu_pee"]
    l_see = l_mtc - l_ce
    l0 = P["l_see0"]
    l_nll = (1 + P["delta_u_nll"]) * l0
    if l_see < l0:
        f_see = 0.0
    elif l_see < l_nll:
        f_see = P["delta_f_see0"] * ((l_see - l0) / (P["delta_u_nll"] * l0)) ** (P["delta_u_nll"] / P["delta_u_l"])
    else:
        f_see = P["delta_f_see0"] * (1 + (l_see - l_nll) / (P["delta_u_l"] * l0))
    a_rel = P["a_rel0"] * (1 + 3 * q) / 4
    if l_ce >= lopt:
        a_rel = a_rel * f_isom
    b_rel = P["b_rel0"] * (3 + 4 * q) / 7
    d_max = P["d_se"] * fmax * P["a_rel0"] / (lopt * P["b_rel0"])
    R = P["r_se"]

    def solve(a, b, sign):
        D0 = lopt * b * d_max * (R + (1 - R) * (q * f_isom + f_pee / fmax))
        C2 = d_max * (R - (a - f_pee / fmax) * (1 - R))
        C1 = -(C2 * dl_mtc + D0 + f_see - f_pee + fmax * a)
        C0 = D0 * dl_mtc + lopt * b * (f_see - f_pee - fmax * q * f_isom)
        disc = C1 * C1 - 4 * C2 * C0
        if disc < 0:
            return 0.0
        return (-C1 + sign * math.sqrt(disc)) / (2 * C2)

    a, b = a_rel, b_rel
    v = solve(a, b, -1.0)
    if v > 0 and P["eccentric"]:
        b = b_rel * (1 - P["f_e"]) / (P["s_e"] * (1 + a_rel / (q * f_isom)))
        a = -P["f_e"] * q * f_isom
        v = solve(a, b, +1.0)
    f_ce = fmax * ((q * f_isom + a) / (1 - v / (b * lopt)) - a)
    f_sde = d_max * ((1 - R) * (f_ce + f_pee) / fmax + R) * (dl_mtc - v)
    return f_see + f_sde, v, f_see, f_pee, f_isom, f_ce, f_sde


def rho(l_rel, P):
    return P["rho_c"] * l_rel * (P["l_rho"] - 1) / (P["l_rho"] - l_rel)


def activity_rate(q, sigma, l_ce, P):
    """dq/dt for Zajac (Eq 2.2) or the compact Hatze ODE (Eq 3.5)."""
    q0 = P["q0"]
    if P["kind"] == "zajac":
        tau, beta = P["tau"], P["beta"]
        return (sigma * (1 - q0) - sigma * (1 - beta) * (q - q0) - beta * (q - q0)) / (tau * (1 - q0))
    nu, m = P["nu"], P["m"]
    d = max(q - q0, 0.0)
    return (
        nu
        * m
        / (1 - q0)
        * (sigma * rho(l_ce / P["l_ce_opt"], P) * (1 - q) ** (1 + 1 / nu) * d ** (1 - 1 / nu) - (1 - q) * (q - q0))
    )


def isometric_rhs(t, y, P, l_mtc, stim):
    q, l_ce = y
    return [activity_rate(q, stim(t), l_ce, P), forces(l_ce, l_mtc, 0.0, q, P)[1]]


def passive_equilibrium(P, l_mtc, q):
    """l_CE with F_SEE = F_PEE + F_max q F_isom at fixed q (bisection, plain Python)."""
    lo, hi = 1e-9, l_mtc - P["l_see0"]

    def phi(l):
        r = forces(l, l_mtc, 0.0, q, P)
        return r[2] - r[3] - P["f_max"] * q * r[4]

    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if phi(mid) > 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def isometric(P, l_mtc, t_eval, t_on=0.1, t_off=1.1, t_end=1.6, rtol=1e-6, atol=1e-9, q_start=None, method="RK45"):
    """Isometric cycle with scipy.solve_ivp, integrated piecewise between the switches.

    Returns (Y, F) at t_eval (Y rows: q, l_CE).
    """
    q0 = P["q0"]
    q_init = q0 + 1e-12 if q_start is None else q_start
    y = [q_init, passive_equilibrium(P, l_mtc, q0)]
    Y = np.empty((2, t_eval.size))
    for a, b, s in [(0.0, t_on, 0.0), (t_on, t_off, 1.0), (t_off, t_end, 0.0)]:
        sol = solve_ivp(isometric_rhs, (a, b), y, args=(P, l_mtc, lambda t, s=s: s), rtol=rtol, atol=atol,
                        method=method, dense_output=True)  # fmt: skip
        sel = (t_eval >= a) & ((t_eval < b) | (b == t_end))
        Y[:, sel] = sol.sol(t_eval[sel])
        y = sol.y[:, -1]
    F = np.array([forces(Y[1, i], l_mtc, 0.0, Y[0, i], P)[0] for i in range(t_eval.size)])
    return Y, F


# ------------------------------------------------------------------------------------------
# all four contraction modes with solve_ivp events (MODEL.md §1.10)


def steady_q(P, sigma, l_ce):
    q0 = P["q0"]
    if P["kind"] == "zajac":
        b = P["beta"]
        return (sigma + b * q0 - b * sigma * q0) / (b + sigma - b * sigma)
    rs = (rho(l_ce / P["l_ce_opt"], P) * sigma) ** P["nu"]
    return (q0 + rs) / (1 + rs)


def equilibrium(P, l_mtc, sigma):
    """l_CE with Φ = 0 (Eq 2.13) by bisection, and q* there."""
    lo, hi = 1e-9, l_mtc - P["l_see0"]

    def phi(l):
        q = steady_q(P, sigma, l)
        r = forces(l, l_mtc, 0.0, q, P)
        return r[2] - r[3] - P["f_max"] * q * r[4]

    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if phi(mid) > 0:
            lo = mid
        else:
            hi = mid
    l = 0.5 * (lo + hi)
    return l, steady_q(P, sigma, l)


def inverted_hill(P, l_ce, l_mtc, q, f_ext):
    """(v_CE, v_MTC) with F_CE + F_PEE = F_ext and F_SEE + F_SDE = F_ext."""
    r = forces(l_ce, l_mtc, 0.0, q, P)
    f_see, f_pee, f_isom = r[2], r[3], r[4]
    lopt, fmax = P["l_ce_opt"], P["f_max"]
    a = P["a_rel0"] * (1 + 3 * q) / 4 * (f_isom if l_ce >= lopt else 1.0)
    b = P["b_rel0"] * (3 + 4 * q) / 7
    f = (f_ext - f_pee) / fmax
    v = b * lopt * (1 - (q * f_isom + a) / (f + a))
    if v > 0 and P["eccentric"]:
        be = b * (1 - P["f_e"]) / (P["s_e"] * (1 + a / (q * f_isom)))
        ae = -P["f_e"] * q * f_isom
        v = be * lopt * (1 - (q * f_isom + ae) / (f + ae))
    d_max = P["d_se"] * fmax * P["a_rel0"] / (lopt * P["b_rel0"])
    R = P["r_se"]
    return v, v + (f_ext - f_see) / (d_max * ((1 - R) * f_ext / fmax + R))


def run_mode(P, mode, l_mtc0, t_eval, *, stim, t_end, rtol=1e-10, atol=1e-14, q_start=None,
             load=None, mass=None, g=9.81, t_release=None, t_ramp=None, v_ramp=None):  # fmt: skip
    """F_MTC(t_eval) and l_MTC(t_eval) of one experiment.

    ``stim(t)`` is piecewise constant with its switch times in ``stim.switches``. Phases:
    clamp (l_MTC fixed), iso (F_MTC = load), ramp (v_MTC = v_ramp), free (mass).
    """
    sigma0 = stim(0.0)
    l_ce0, q_eq = equilibrium(P, l_mtc0, sigma0)
    q_init = q_eq if q_start is None else q_start
    y = np.array([q_init, l_ce0, l_mtc0, 0.0])
    phase = "clamp"
    t = 0.0
    times = sorted(set(list(stim.switches) + [x for x in (t_release, t_ramp) if x is not None]))
    F = np.full(t_eval.shape, np.nan)
    L = np.full(t_eval.shape, np.nan)

    def vm_of(ph, yy):
        if ph == "clamp":
            return 0.0
        if ph == "ramp":
            return v_ramp
        if ph == "free":
            return yy[3]
        return inverted_hill(P, yy[1], yy[2], yy[0], load)[1]

    def rhs(tt, yy, ph, s):
        q, l_ce, l_mtc, v_mtc = yy
        dq = activity_rate(q, s, l_ce, P)
        if ph == "iso":
            v, vm = inverted_hill(P, l_ce, l_mtc, q, load)
            return [dq, v, vm, 0.0]
        vm = vm_of(ph, yy)
        fm, v = forces(l_ce, l_mtc, vm, q, P)[:2]
        if ph == "free":
            return [dq, v, v_mtc, g - fm / mass]
        return [dq, v, vm, 0.0]

    def force_event(tt, yy, ph, s):
        return forces(yy[1], yy[2], vm_of(ph, yy), yy[0], P)[0] - (load if load is not None else mass * g)

    force_event.terminal, force_event.direction = True, 1

    def length_event(tt, yy, ph, s):
        return yy[2] - l_mtc0

    length_event.terminal, length_event.direction = True, 1

    while t < t_end - 1e-12:
        t_next = min([x for x in times if x > t + 1e-12] + [t_end])
        s = stim(0.5 * (t + t_next))
        events = []
        if phase == "clamp" and mode in ("isotonic", "concentric") and (mode != "isotonic" or t < t_ramp):
            events = [force_event]
        elif phase in ("iso", "ramp", "free") and mode != "quick_release":
            events = [length_event]
        sol = solve_ivp(rhs, (t, t_next), y, args=(phase, s), rtol=rtol, atol=atol, dense_output=True, events=events or None,
                        method="RK45")  # fmt: skip
        t_stop = sol.t[-1]
        sel = (t_eval >= t) & ((t_eval < t_stop) | ((t_stop >= t_end - 1e-12) & (t_eval <= t_end)))
        for i in np.flatnonzero(sel):
            yy = sol.sol(t_eval[i])
            F[i] = load if phase == "iso" else forces(yy[1], yy[2], vm_of(phase, yy), yy[0], P)[0]
            L[i] = yy[2]
        y = sol.y[:, -1].copy()
        t = t_stop
        if sol.status == 1:  # event
            if phase == "clamp":
                phase = "iso" if mode == "isotonic" else "free"
                y[3] = 0.0
            else:
                phase = "clamp"
                y[2], y[3] = l_mtc0, 0.0
            continue
        if mode == "isotonic" and t_ramp is not None and abs(t - t_ramp) < 1e-12:
            if y[2] < l_mtc0 * (1 - 1e-12):
                phase, y[3] = "ramp", v_ramp
            else:
                phase, y[2], y[3] = "clamp", l_mtc0, 0.0
        if mode == "quick_release" and t_release is not None and abs(t - t_release) < 1e-12:
            phase, y[3] = "free", 0.0
    return F, L


class PiecewiseStim:
    """σ(t) = values[i] on [switches[i-1], switches[i])."""

    def __init__(self, switches, values):
        self.switches = list(switches)
        self.values = list(values)

    def __call__(self, t):
        return self.values[int(np.searchsorted(self.switches, t, side="right"))]
