"""Compiled adaptive integration of the phase dynamics (Dormand-Prince 5(4), dense output).

:func:`dopri5_segment` is the one Dormand-Prince core, with the right-hand side passed in:
:func:`integrate_segment` advances the states ``y`` through one experimental phase with it,
and :mod:`hillmj.sensitivity.local` the states with their forward sensitivities. It never steps
across a stimulation breakpoint (so piecewise-constant stimulation is integrated exactly
piece by piece and piecewise-linear stimulation knot by knot), writes dense output at the
requested sample times, and stops at the first sign change of the phase's event function
(located on the continuous extension to ~1e-13 s). The Python driver in
:mod:`hillmj.simulate` (:class:`~hillmj.simulate.ProtocolRun`) applies phase transitions
between segments.

Stimulation encoding (see :class:`hillmj.stimulation.Stimulation`):

* ``kind == 0`` piecewise constant: breakpoints ``t[0..n-1]``, values ``v[0..n]``;
  σ = v[i] on [t[i-1], t[i]).
* ``kind == 1`` piecewise linear: knots ``t[0..n-1]`` with values ``v[0..n-1]``, constant
  outside.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import kernels as K
from .dynamics import N_STATE, mtc_velocity, phase_rhs

SIG_CONSTANT, SIG_LINEAR = 0, 1

# event kinds of a phase
EV_NONE, EV_FORCE_ABOVE, EV_LENGTH_ABOVE = 0, 1, 2

# integrator status
OK, EVENT, STEP_TOO_SMALL, MAX_STEPS, RHS_ERROR = 0, 1, 2, 3, 4
STATUS_TEXT = {
    OK: "reached the end of the interval",
    EVENT: "stopped at an event",
    STEP_TOO_SMALL: "step size fell below the minimum (the state may be singular or the tolerance too tight)",
    MAX_STEPS: "exceeded the maximum number of steps",
    RHS_ERROR: "the right-hand side reported an invalid state",
}

# statistics slots
S_RHS, S_STEPS, S_REJECTED, S_NO_REAL_ROOT, S_ECCENTRIC_STEPS = 0, 1, 2, 3, 4
N_STATS = 5

# velocities below this are treated as zero when looking for the concentric/eccentric kink [m/s]
V_KINK_TINY = 1e-12

# Dormand & Prince (1980) tableau and Hairer's continuous extension
C2, C3, C4, C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63, A64, A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
B1, B3, B4, B5, B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
E1, E3, E4, E5, E6, E7 = -71.0 / 57600.0, 71.0 / 16695.0, -71.0 / 1920.0, 17253.0 / 339200.0, -22.0 / 525.0, 1.0 / 40.0
DENSE = np.array(
    [
        [1.0, -8048581381.0 / 2820520608.0, 8663915743.0 / 2820520608.0, -12715105075.0 / 11282082432.0],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 131558114200.0 / 32700410799.0, -68118460800.0 / 10900136933.0, 87487479700.0 / 32700410799.0],
        [0.0, -1754552775.0 / 470086768.0, 14199869525.0 / 1410260304.0, -10690763975.0 / 1880347072.0],
        [0.0, 127303824393.0 / 49829197408.0, -318862633887.0 / 49829197408.0, 701980252875.0 / 199316789632.0],
        [0.0, -282668133.0 / 205662961.0, 2019193451.0 / 616988883.0, -1453857185.0 / 822651844.0],
        [0.0, 40617522.0 / 29380423.0, -110615467.0 / 29380423.0, 69997945.0 / 29380423.0],
    ]
)


@njit(cache=True, error_model="numpy")
def stimulation_value(t, piece, kind, st, sv):
    """σ(t) within piece ``piece`` (the interval between breakpoints piece-1 and piece)."""
    if kind == SIG_CONSTANT:
        return sv[piece]
    n = st.shape[0]
    if piece == 0:
        return sv[0]
    if piece >= n:
        return sv[n - 1]
    t0, t1 = st[piece - 1], st[piece]
    w = (t - t0) / (t1 - t0)
    return sv[piece - 1] + w * (sv[piece] - sv[piece - 1])


@njit(cache=True, error_model="numpy")
def piece_of(t, st):
    """Index of the stimulation piece containing t (right-continuous)."""
    return np.searchsorted(st, t, side="right")


@njit(cache=True, error_model="numpy")
def event_value(ev_kind, ev_level, phase, t, y, p, kind, a, aux):
    if ev_kind == EV_FORCE_ABOVE:
        q = K.activity(y[0], y[1], p[K.L_OPT], kind, a)
        v_mtc, _ = mtc_velocity(phase, t, y, q, p, aux)
        return K.force_law(y[1], y[2], v_mtc, q, p)[0] - ev_level
    if ev_kind == EV_LENGTH_ABOVE:
        return y[2] - ev_level
    return -1.0


@njit(cache=True, error_model="numpy")
def _dense(y0, h, k, theta, out):
    # y(t0 + θh) = y0 + h Σ_i k_i (P_i0 θ + P_i1 θ^2 + P_i2 θ^3 + P_i3 θ^4)
    t1 = theta
    t2 = t1 * theta
    t3 = t2 * theta
    t4 = t3 * theta
    for j in range(y0.shape[0]):
        s = 0.0
        for i in range(7):
            s += k[i, j] * (DENSE[i, 0] * t1 + DENSE[i, 1] * t2 + DENSE[i, 2] * t3 + DENSE[i, 3] * t4)
        out[j] = y0[j] + h * s


@njit(cache=True, error_model="numpy")
def _error_norm(y0, y1, err, rtol, atol):
    s = 0.0
    n = y0.shape[0]
    for j in range(n):
        sc = atol[j] + rtol * max(abs(y0[j]), abs(y1[j]))
        e = err[j] / sc
        s += e * e
    return math.sqrt(s / n)


@njit(inline="always")
def _kink_fraction(y, h, k, t, piece, sig_kind, sig_t, sig_v, phase, p, kind, a, aux, v0, v1, dy):
    """Where in a step (as a fraction of h) dl_CE/dt changes sign: the far end of the bracket
    found by Illinois regula falsi on the continuous extension (40 iterations at most)."""
    lo, hi = 0.0, 1.0
    g_lo, g_hi = v0, v1
    probe = np.empty(y.shape[0])
    for _ in range(40):
        th = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        if not (lo < th < hi):
            th = 0.5 * (lo + hi)
        _dense(y, h, k, th, probe)
        ts = t + th * h
        phase_rhs(phase, ts, probe, stimulation_value(ts, piece, sig_kind, sig_t, sig_v), p, kind, a, aux, dy)
        g_m = dy[1]
        if (g_m > 0.0) == (v1 > 0.0):
            hi, g_hi = th, g_m
            g_lo *= 0.5
        else:
            lo, g_lo = th, g_m
            g_hi *= 0.5
        if hi - lo < 1e-7:
            break
    return hi


@njit(inline="always")
def _event_fraction(y, t, h, k, phase, p, kind, a, aux, ev_kind, ev_level, g_old, g_new):
    """Where in a step (as a fraction of h) the event function rises through 0: the far end of
    the bracket found by Illinois regula falsi on the continuous extension, to ~1e-13 s."""
    lo, hi = 0.0, 1.0
    g_lo, g_hi = g_old, g_new
    probe = np.empty(y.shape[0])
    for _ in range(200):
        th = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        if not (lo < th < hi):
            th = 0.5 * (lo + hi)
        _dense(y, h, k, th, probe)
        g_m = event_value(ev_kind, ev_level, phase, t + th * h, probe, p, kind, a, aux)
        if g_m >= 0.0:
            hi, g_hi = th, g_m
            g_lo *= 0.5
        else:
            lo, g_lo = th, g_m
            g_hi *= 0.5
        if (hi - lo) * h < 1e-13:
            break
    return hi


@njit(inline="always")
def dopri5_segment(
    rhs, rhs_aux, phase, t0, t1, y0, h, sig_kind, sig_t, sig_v, p, kind, a, aux,
    ev_kind, ev_level, t_out, i_out, y_out, rtol, atol, h_max, max_steps, stats,
):  # fmt: skip
    """The one adaptive Dormand-Prince 5(4) core: advance y from t0 towards t1 in one phase.

    ``rhs(phase, t, y, sigma, p, kind, a, rhs_aux, dy) -> status`` is the right-hand side
    integrated: the phase dynamics themselves (:func:`hillmj.dynamics.phase_rhs` with
    ``rhs_aux = aux``, ``y`` the 4 states) or the states with their forward sensitivities
    (:mod:`hillmj.sensitivity.local`, ``y`` the augmented state, ``rhs_aux`` what that needs
    besides). ``phase_rhs`` is passed as it is, not wrapped: through a wrapper, even one inlined,
    the compiled phase dynamics ran 30 % slower. The first four components of ``y`` are
    always the states (a, l_CE, l_MTC, v_MTC): the concentric/eccentric kink and the phase's
    event function are located on them.

    The step never crosses a stimulation breakpoint; samples y(t_out[i]) for t0 <= t_out[i] <
    t_stop are written to ``y_out[i]`` from index ``i_out``; t_stop is t1, or the time of the
    first rising sign change of the event function. The function is inlined into each
    (cached) caller, which fixes ``rhs`` at compile time.

    Returns:
        (status, t_stop, y_stop, i_out_next, h_next, rhs_status)
    """
    n = y0.shape[0]
    y = y0.copy()
    t = t0
    k = np.empty((7, n))
    ytmp = np.empty(n)
    ynew = np.empty(n)
    err = np.empty(n)
    dy = np.empty(n)
    dy_kink = np.empty(N_STATE)
    n_out = t_out.shape[0]
    # samples at the segment start
    while i_out < n_out and t_out[i_out] <= t0:
        if t_out[i_out] >= t0 - 1e-15:
            y_out[i_out, :] = y
        i_out += 1
    nb = sig_t.shape[0]
    piece = piece_of(t, sig_t)
    need_k1 = True
    g_old = event_value(ev_kind, ev_level, phase, t, y, p, kind, a, aux)
    span = t1 - t0
    h_min = 1e-14 * max(abs(t0), abs(t1), 1.0)
    if h <= 0.0:
        h = min(1e-4, span)
    steps = 0
    kink_retry = False
    while t < t1:
        if steps >= max_steps:
            return MAX_STEPS, t, y, i_out, h, 0
        # stop at the next stimulation breakpoint or the segment end
        t_lim = t1
        if piece < nb and sig_t[piece] < t_lim:
            t_lim = sig_t[piece]
        if t_lim - t <= h_min:
            # reached a breakpoint: move into the next piece
            t = t_lim
            if t >= t1:
                break
            piece += 1
            need_k1 = True
            continue
        h = min(h, h_max, t_lim - t)
        # σ for this step: constant pieces use the piece value, linear pieces interpolate
        if need_k1:
            s1 = stimulation_value(t, piece, sig_kind, sig_t, sig_v)
            st = rhs(phase, t, y, s1, p, kind, a, rhs_aux, dy)
            stats[S_RHS] += 1
            if st >= 10:
                return RHS_ERROR, t, y, i_out, h, st
            k[0, :] = dy
            need_k1 = False
        # stages 2..7
        for j in range(n):
            ytmp[j] = y[j] + h * A21 * k[0, j]
        st = rhs(
            phase,
            t + C2 * h,
            ytmp,
            stimulation_value(t + C2 * h, piece, sig_kind, sig_t, sig_v),
            p,
            kind,
            a,
            rhs_aux,
            dy,
        )
        k[1, :] = dy
        bad = st >= 10
        for j in range(n):
            ytmp[j] = y[j] + h * (A31 * k[0, j] + A32 * k[1, j])
        st = rhs(
            phase,
            t + C3 * h,
            ytmp,
            stimulation_value(t + C3 * h, piece, sig_kind, sig_t, sig_v),
            p,
            kind,
            a,
            rhs_aux,
            dy,
        )
        k[2, :] = dy
        bad = bad or st >= 10
        for j in range(n):
            ytmp[j] = y[j] + h * (A41 * k[0, j] + A42 * k[1, j] + A43 * k[2, j])
        st = rhs(
            phase,
            t + C4 * h,
            ytmp,
            stimulation_value(t + C4 * h, piece, sig_kind, sig_t, sig_v),
            p,
            kind,
            a,
            rhs_aux,
            dy,
        )
        k[3, :] = dy
        bad = bad or st >= 10
        for j in range(n):
            ytmp[j] = y[j] + h * (A51 * k[0, j] + A52 * k[1, j] + A53 * k[2, j] + A54 * k[3, j])
        st = rhs(
            phase,
            t + C5 * h,
            ytmp,
            stimulation_value(t + C5 * h, piece, sig_kind, sig_t, sig_v),
            p,
            kind,
            a,
            rhs_aux,
            dy,
        )
        k[4, :] = dy
        bad = bad or st >= 10
        for j in range(n):
            ytmp[j] = y[j] + h * (A61 * k[0, j] + A62 * k[1, j] + A63 * k[2, j] + A64 * k[3, j] + A65 * k[4, j])
        st = rhs(phase, t + h, ytmp, stimulation_value(t + h, piece, sig_kind, sig_t, sig_v), p, kind, a, rhs_aux, dy)
        k[5, :] = dy
        bad = bad or st >= 10
        for j in range(n):
            ynew[j] = y[j] + h * (B1 * k[0, j] + B3 * k[2, j] + B4 * k[3, j] + B5 * k[4, j] + B6 * k[5, j])
        st7 = rhs(phase, t + h, ynew, stimulation_value(t + h, piece, sig_kind, sig_t, sig_v), p, kind, a, rhs_aux, dy)
        k[6, :] = dy
        stats[S_RHS] += 6
        bad = bad or st7 >= 10
        if bad:
            # an invalid stage: retry smaller, give up below h_min
            h *= 0.25
            stats[S_REJECTED] += 1
            if h < h_min:
                return RHS_ERROR, t, y, i_out, h, st7 if st7 >= 10 else st
            continue
        for j in range(n):
            err[j] = h * (E1 * k[0, j] + E3 * k[2, j] + E4 * k[3, j] + E5 * k[4, j] + E6 * k[5, j] + E7 * k[6, j])
        en = _error_norm(y, ynew, err, rtol, atol)
        if en > 1.0:
            stats[S_REJECTED] += 1
            h *= max(0.2, 0.9 * en**-0.2)
            if h < h_min:
                return STEP_TOO_SMALL, t, y, i_out, h, 0
            continue
        # The force-velocity relation has a kink at v_CE = 0 (slope ratio S_e): a step across it
        # loses the method's order (and J_y of the sensitivity equations jumps there). Retry the
        # step so it ends just past the located kink.
        v0, v1 = k[0, 1], k[6, 1]
        if not kink_retry and v0 * v1 < 0.0 and abs(v0) > V_KINK_TINY and abs(v1) > V_KINK_TINY:
            hi = _kink_fraction(y, h, k, t, piece, sig_kind, sig_t, sig_v, phase, p, kind, a, aux, v0, v1, dy_kink)
            stats[S_RHS] += 40
            if hi < 0.999:
                h = hi * h * (1.0 + 1e-6)
                kink_retry = True
                continue
        kink_retry = False
        steps += 1
        stats[S_STEPS] += 1
        if st7 == K.BRANCH_NO_REAL_ROOT:
            stats[S_NO_REAL_ROOT] += 1
        elif st7 == K.BRANCH_ECCENTRIC:
            stats[S_ECCENTRIC_STEPS] += 1
        t_new = t + h
        if t_lim - t_new <= h_min:
            t_new = t_lim
        # event detection on the accepted step
        g_new = event_value(ev_kind, ev_level, phase, t + h, ynew, p, kind, a, aux)
        if ev_kind != EV_NONE and g_old < 0.0 and g_new >= 0.0:
            hi = _event_fraction(y, t, h, k, phase, p, kind, a, aux, ev_kind, ev_level, g_old, g_new)
            t_ev = t + hi * h
            while i_out < n_out and t_out[i_out] < t_ev:
                _dense(y, h, k, (t_out[i_out] - t) / h, ytmp)
                y_out[i_out, :] = ytmp
                i_out += 1
            _dense(y, h, k, hi, ytmp)
            return EVENT, t_ev, ytmp.copy(), i_out, h, 0
        # dense output for samples inside (t, t_new)
        while i_out < n_out and t_out[i_out] < t_new:
            _dense(y, h, k, (t_out[i_out] - t) / h, ytmp)
            y_out[i_out, :] = ytmp
            i_out += 1
        y[:] = ynew
        k[0, :] = k[6, :]
        t = t_new
        g_old = g_new
        fac = 0.9 * en**-0.2 if en > 1e-10 else 10.0
        h *= min(10.0, max(0.2, fac))
    return OK, t, y, i_out, h, 0


@njit(cache=True, error_model="numpy")
def integrate_segment(
    phase, t0, t1, y0, h, sig_kind, sig_t, sig_v, p, kind, a, aux,
    ev_kind, ev_level, t_out, i_out, y_out, rtol, atol, h_max, max_steps, stats,
):  # fmt: skip
    """Advance the states y = (a, l_CE, l_MTC, v_MTC) from t0 towards t1 in one phase
    (:func:`dopri5_segment` with the phase dynamics :func:`hillmj.dynamics.phase_rhs`).

    Returns:
        (status, t_stop, y_stop, i_out_next, h_next, rhs_status)
    """
    return dopri5_segment(
        phase_rhs, aux, phase, t0, t1, y0, h, sig_kind, sig_t, sig_v, p, kind, a, aux,
        ev_kind, ev_level, t_out, i_out, y_out, rtol, atol, h_max, max_steps, stats,
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def evaluate_outputs(phase, t_out, y_out, p, kind, a, aux, out):
    """Force-law outputs along stored states of one phase at the times ``t_out``.

    out columns: q, v_MTC, F_MTC, v_CE, F_SEE, F_PEE, F_isom, F_CE, F_SDE, branch.
    """
    for i in range(y_out.shape[0]):
        y = y_out[i]
        q = K.activity(y[0], y[1], p[K.L_OPT], kind, a)
        v_mtc, ok = mtc_velocity(phase, t_out[i], y, q, p, aux)
        r = K.force_law(y[1], y[2], v_mtc, q, p)
        out[i, 0] = q
        out[i, 1] = v_mtc
        out[i, 2], out[i, 3], out[i, 4], out[i, 5] = r[0], r[1], r[2], r[3]
        out[i, 6], out[i, 7], out[i, 8] = r[4], r[5], r[6]
        out[i, 9] = r[7] if ok else -1
