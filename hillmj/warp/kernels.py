"""The Hill muscle as Warp kernels: one thread per world x muscle, float64 inside the engine's float32.

This is the third implementation of the model's equations, after hillmj/kernels.py (numba) and the
C plugin (hillmj/mujoco/plugin/hill_model.h, hill_muscle.c), which it follows operation by operation:
the force law of both tendon forms (thesis Eqs 7.3-7.13), Zajac and both Hatze activation dynamics
(Eq 2.2/3.1, 3.2-3.5), the rest start (the isometric equilibrium of Eq 2.13 by a grid scan and
Brent's method, or the slack rest state) and the freezing of invalid states. It computes in float64
(see :data:`real`) but reads and writes the engine's float32 arrays, so it agrees with the plugin to
float32's reach, not bit for bit (tests/test_warp.py holds every world to the plugin stepped by C
MuJoCo).

Per muscle k the kernels read one row of ``prm`` (float64, :data:`N_PRM` columns: the 27 of
:meth:`hillmj.mujoco.HillMuscles.parameter_table`, then the parameter-only subexpressions of the
plugin's ``hm_derive``/``hm_act_derive`` and the control range) and one row of ``ids`` (int,
:data:`N_IDS` columns: kinds, tendon form, power kinds and the actuator's addresses), both built by
:func:`hillmj.warp.batch.muscle_tables`.
"""

from __future__ import annotations

import warp as wp

# prm columns: hillmj.kernels.pack's p (0-19) and a (20-24), l_mtc_ref, initial_sigma (the
# parameter table), then the derived quantities (hill_model.h hm_derived, hm_act_derived)
L_SEE0, DU_NLL, DF_SEE0, DU_L = 0, 1, 2, 3
F_PEE, L_PEE0_REL, NU_PEE = 4, 5, 6
DW_ASC, DW_DES, NU_ASC, NU_DES, F_MAX, L_OPT = 7, 8, 9, 10, 11, 12
A_REL0, B_REL0, D_SE, R_SE, S_E, F_E, ECC_FLAG = 13, 14, 15, 16, 17, 18, 19
A0 = 20  # a[0] = q0 at column 20: a[j] at A0 + j
Q0, TAU, BETA = A0 + 0, A0 + 1, A0 + 2
L_RHO, RHO_C, M_HATZE, NU_HATZE = A0 + 1, A0 + 2, A0 + 3, A0 + 4
INITIAL_SIGMA = 26
N_TABLE = 27
(D_L_PEE0, D_PEE_SPAN, D_L_NLL, D_SEE_TOE, D_NU_SEE, D_SEE_LIN, D_D_SE_MAX, D_F_PEE_MAX, D_A_REL_4, D_ONE_R_SE,
 D_L_SEE_RIGID, D_ONE_Q0, D_M_Q0, D_W_EXP, D_U_MAX, D_ZAJAC_DEN, CTRL_LO, CTRL_HI) = range(N_TABLE, N_TABLE + 18)  # fmt: skip
N_PRM = N_TABLE + 18

# ids columns
(I_KIND, I_RIGID, I_ECC, I_POW_DES, I_POW_ASC, I_POW_PEE, I_POW_SEE, I_POW_NU, I_POW_W,
 I_ACTUATOR, I_ACT_ADR, I_ACT_NUM, I_CTRL_ADR, I_CTRL_LIMITED, I_DISABLED) = range(15)  # fmt: skip
N_IDS = 15

# hill_model.h's kinds and codes (the same numbers)
ZAJAC, HATZE_COMPACT, HATZE_GAMMA = 0, 1, 2
POW_3, POW_4, POW_2_5, POW_2, POW_1_5, POW_4_3, POW_GENERAL = range(7)
CONCENTRIC, ECCENTRIC, NO_REAL_ROOT = 0, 1, 2
# hill_muscle.c's status codes (STATUS_TEXT there, hillmj.mujoco.plugin.STATUS_TEXT)
ST_OK, ST_NONFINITE_STATE, ST_CE_LENGTH, ST_HATZE_POLE, ST_ACTIVATION_RANGE, ST_NONFINITE_OUTPUT, ST_NO_EQUILIBRIUM = (
    range(7)
)

_ZAJAC = wp.constant(ZAJAC)
_HATZE_COMPACT = wp.constant(HATZE_COMPACT)
_HATZE_GAMMA = wp.constant(HATZE_GAMMA)
_POW_3, _POW_4, _POW_2_5 = wp.constant(POW_3), wp.constant(POW_4), wp.constant(POW_2_5)
_POW_2, _POW_1_5, _POW_4_3 = wp.constant(POW_2), wp.constant(POW_1_5), wp.constant(POW_4_3)
# hill_muscle.c Q_TOLERANCE: q > 1 by less is integration error, not an invalid state
_Q_TOLERANCE = wp.constant(wp.float64(1.0e-6))
_QF_ECC_MIN = wp.constant(wp.float64(1.0e-12))  # kernels.QF_ECC_MIN
_EPS = wp.constant(wp.float64(2.220446049250313e-16))  # for Brent's tolerance, as hill_model.c's

# the muscle's arithmetic: float64, as the plugin's, so that the muscle adds no rounding of its own to
# the engine's float32 (whose tendon lengths, off C MuJoCo's by about 1e-7 m, are what a stiff tendon
# feels: tests/test_warp.py); the rest start's Brent iteration keeps the plugin's 1e-15 tolerance.
# The states and the engine's arrays stay float32 (storing the states in float32 costs about 1e-5 of
# the force).
real = wp.float64


@wp.func
def power(x: real, e: real, kind: int) -> real:
    """x^e for x >= 0 with the products the plugin uses for the presets' exponents (hm_power)."""
    if kind == _POW_3:
        return x * x * x
    if kind == _POW_4:
        y = x * x
        return y * y
    if kind == _POW_2_5:
        return x * x * wp.sqrt(x)
    if kind == _POW_2:
        return x * x
    if kind == _POW_1_5:
        return x * wp.sqrt(x)
    if kind == _POW_4_3:
        return x * wp.cbrt(x)
    return wp.pow(x, e)


@wp.func
def isometric_force(l_rel: real, l_ce: real, prm: wp.array2d[real], ids: wp.array2d[int], k: int):
    """F_isom (Eq real(7.4)) and whether the descending limb applies (hm_isometric_force)."""
    x = l_rel - real(1.0)
    if l_ce >= prm[k, L_OPT]:
        return wp.exp(-power(wp.abs(x / prm[k, DW_DES]), prm[k, NU_DES], ids[k, I_POW_DES])), True
    return wp.exp(-power(wp.abs(x / prm[k, DW_ASC]), prm[k, NU_ASC], ids[k, I_POW_ASC])), False


@wp.func
def pee_force(l_ce: real, prm: wp.array2d[real], ids: wp.array2d[int], k: int) -> real:
    """F_PEE, Eq real(7.10) (hm_pee_force)."""
    if not (l_ce >= prm[k, D_L_PEE0]):
        return real(0.0)
    r = (l_ce - prm[k, D_L_PEE0]) / prm[k, D_PEE_SPAN]
    return prm[k, D_F_PEE_MAX] * power(r, prm[k, NU_PEE], ids[k, I_POW_PEE])


@wp.func
def see_force(l_see: real, prm: wp.array2d[real], ids: wp.array2d[int], k: int) -> real:
    """F_SEE, Eq real(7.11): slack, non-linear toe or linear."""
    l_see0 = prm[k, L_SEE0]
    if l_see <= l_see0:
        return real(0.0)
    if l_see < prm[k, D_L_NLL]:
        return prm[k, DF_SEE0] * power((l_see - l_see0) / prm[k, D_SEE_TOE], prm[k, D_NU_SEE], ids[k, I_POW_SEE])
    return prm[k, DF_SEE0] * (real(1.0) + (l_see - prm[k, D_L_NLL]) / prm[k, D_SEE_LIN])


@wp.func
def hill_constants(q: real, f_isom: real, desc: bool, prm: wp.array2d[real], k: int):
    """The concentric a_rel, b_rel (Eq real(7.8), real(7.9))."""
    a_rel = prm[k, D_A_REL_4] * (real(1.0) + real(3.0) * q)
    if desc:
        a_rel = a_rel * f_isom
    return a_rel, prm[k, B_REL0] * (real(3.0) + real(4.0) * q) / real(7.0)


@wp.func
def eccentric_constants(a_rel: real, b_rel: real, qf: real, prm: wp.array2d[real], k: int):
    """The eccentric a, b from the concentric ones (Eq real(7.8), real(7.9) with S_e, F_e; hm_eccentric_constants)."""
    qf_e = wp.max(qf, _QF_ECC_MIN)
    b = b_rel * (real(1.0) - prm[k, F_E]) / (prm[k, S_E] * (real(1.0) + a_rel / qf_e))
    return -prm[k, F_E] * qf, b


@wp.func
def balance(a: real, b: real, qf: real, fpn: real, f_see: real, f_pee: real, v_mtc: real,
            prm: wp.array2d[real], k: int):  # fmt: skip
    """c2, c1, c0 of the force balance for v_CE (Eq real(2.11)/real(7.13); hm_balance)."""
    l_opt = prm[k, L_OPT]
    f_max = prm[k, F_MAX]
    d_se_max = prm[k, D_D_SE_MAX]
    r_se = prm[k, R_SE]
    one_r_se = prm[k, D_ONE_R_SE]
    d0 = l_opt * b * d_se_max * (r_se + one_r_se * (qf + fpn))
    c2 = d_se_max * (r_se - (a - fpn) * one_r_se)
    c1 = -(c2 * v_mtc + d0 + f_see - f_pee + f_max * a)
    c0 = d0 * v_mtc + l_opt * b * (f_see - f_pee - f_max * qf)
    return c2, c1, c0


@wp.func
def quadratic_root(c2: real, c1: real, c0: real, plus: bool):
    """The root of c2 v^2 + c1 v + c0 with the sign of the square root given by plus, in the form
    that avoids cancellation (hm_quadratic_root); (0, False) for a negative discriminant."""
    disc = c1 * c1 - real(4.0) * c2 * c0
    if disc < real(0.0):
        return real(0.0), False
    s = wp.sqrt(disc)
    if plus:
        if c1 > real(0.0):
            return real(2.0) * c0 / (-c1 - s), True
        return (-c1 + s) / (real(2.0) * c2), True
    if c1 < real(0.0):
        return real(2.0) * c0 / (-c1 + s), True
    return (-c1 - s) / (real(2.0) * c2), True


@wp.func
def ce_force(a: real, b: real, qf: real, v: real, prm: wp.array2d[real], k: int) -> real:
    """F_CE at v_CE = v with the branch's Hill constants (Eq real(7.5))."""
    return prm[k, F_MAX] * ((qf + a) / (real(1.0) - v / (b * prm[k, L_OPT])) - a)


@wp.func
def force_law(l_rel: real, l_ce: real, l_mtc: real, v_mtc: real, q: real, prm: wp.array2d[real],
              ids: wp.array2d[int], k: int):  # fmt: skip
    """The elastic tendon's force law (hm_force_law_inline): F_MTC, v_CE and the branch."""
    f_max = prm[k, F_MAX]
    f_isom, desc = isometric_force(l_rel, l_ce, prm, ids, k)
    f_pee = pee_force(l_ce, prm, ids, k)
    f_see = see_force(l_mtc - l_ce, prm, ids, k)
    a_rel, b_rel = hill_constants(q, f_isom, desc, prm, k)
    qf = q * f_isom
    fpn = f_pee / f_max
    a = a_rel
    b = b_rel
    c2, c1, c0 = balance(a, b, qf, fpn, f_see, f_pee, v_mtc, prm, k)
    v, ok = quadratic_root(c2, c1, c0, False)
    branch = wp.where(ok, CONCENTRIC, NO_REAL_ROOT)
    if v > real(0.0) and ids[k, I_ECC] != 0:
        # the eccentric constants and the physical +sqrt root (never "the root nearest 0")
        a, b = eccentric_constants(a_rel, b_rel, qf, prm, k)
        c2, c1, c0 = balance(a, b, qf, fpn, f_see, f_pee, v_mtc, prm, k)
        v, ok = quadratic_root(c2, c1, c0, True)
        branch = wp.where(ok, ECCENTRIC, NO_REAL_ROOT)
    f_ce = ce_force(a, b, qf, v, prm, k)
    f_sde = prm[k, D_D_SE_MAX] * (prm[k, D_ONE_R_SE] * (f_ce + f_pee) / f_max + prm[k, R_SE]) * (v_mtc - v)
    return f_see + f_sde, v, branch


@wp.func
def rigid_force_law(l_rel: real, l_ce: real, v_mtc: real, q: real, prm: wp.array2d[real],
                    ids: wp.array2d[int], k: int):  # fmt: skip
    """The rigid tendon's force law (hm_force_law_rigid_inline): F_MTC = F_CE(v_MTC) + F_PEE, with
    F_CE floored at 0 where the path shortens faster than the CE can, and dF_MTC/dv_MTC."""
    f_isom, desc = isometric_force(l_rel, l_ce, prm, ids, k)
    f_pee = pee_force(l_ce, prm, ids, k)
    a_rel, b_rel = hill_constants(q, f_isom, desc, prm, k)
    qf = q * f_isom
    a = a_rel
    b = b_rel
    ecc = v_mtc >= real(0.0) and ids[k, I_ECC] != 0
    if ecc:
        a, b = eccentric_constants(a_rel, b_rel, qf, prm, k)
    f_ce = ce_force(a, b, qf, v_mtc, prm, k)
    bl = b * prm[k, L_OPT]
    den = real(1.0) - v_mtc / bl
    df_dv = real(0.0)
    if f_ce > real(0.0):
        df_dv = prm[k, F_MAX] * (qf + a) / (bl * den * den)
    f_ce = wp.max(f_ce, real(0.0))
    return f_ce + f_pee, df_dv


@wp.func
def rho(l_rel: real, prm: wp.array2d[real], k: int) -> real:
    """Hatze's length dependency rho(l_rel), Eq real(3.4)."""
    return prm[k, RHO_C] * l_rel * (prm[k, L_RHO] - real(1.0)) / (prm[k, L_RHO] - l_rel)


@wp.func
def compact_power(state: real, prm: wp.array2d[real], ids: wp.array2d[int], k: int) -> real:
    """u^nu of the compact Hatze form (0 for u <= 0)."""
    if state > real(0.0):
        return power(state, prm[k, NU_HATZE], ids[k, I_POW_NU])
    return real(0.0)


@wp.func
def activity(state: real, l_rel: real, un: real, prm: wp.array2d[real], ids: wp.array2d[int], k: int) -> real:
    """q from the activation variable (hm_activity_inline); un = compact_power(state)."""
    kind = ids[k, I_KIND]
    if kind == _ZAJAC:
        return state
    if kind == _HATZE_COMPACT:
        return prm[k, Q0] + wp.min(un, prm[k, D_ONE_Q0])
    rg = real(0.0)
    if state > real(0.0):
        rg = wp.pow(rho(l_rel, prm, k) * state, prm[k, NU_HATZE])
    return (prm[k, Q0] + rg) / (real(1.0) + rg)


@wp.func
def activation_rate(state: real, sigma: real, l_rel: real, un: real, prm: wp.array2d[real],
                    ids: wp.array2d[int], k: int) -> real:  # fmt: skip
    """The activation variable's rate (hm_activation_rate_inline)."""
    kind = ids[k, I_KIND]
    if kind == _ZAJAC:
        d = state - prm[k, Q0]
        beta = prm[k, BETA]
        return (sigma * prm[k, D_ONE_Q0] - sigma * (real(1.0) - beta) * d - beta * d) / prm[k, D_ZAJAC_DEN]
    if kind == _HATZE_GAMMA:
        return prm[k, M_HATZE] * (sigma - state)
    u = wp.max(state, real(0.0))
    w = prm[k, D_ONE_Q0] - un
    # beyond q = 1, where only an integrator's step can take u, relax u back to the bound (as the plugin)
    if not (w > real(0.0)):
        return -prm[k, M_HATZE] * (u - prm[k, D_U_MAX])
    return prm[k, D_M_Q0] * (sigma * rho(l_rel, prm, k) * power(w, prm[k, D_W_EXP], ids[k, I_POW_W]) - w * u)


@wp.func
def steady_activation(sigma: real, l_ce: real, prm: wp.array2d[real], ids: wp.array2d[int], k: int):
    """The activation variable and q* at constant sigma (Eq real(2.3), real(2.6); hm_steady_activation)."""
    q0 = prm[k, Q0]
    kind = ids[k, I_KIND]
    if kind == _ZAJAC:
        beta = prm[k, BETA]
        q = (sigma + beta * q0 - beta * sigma * q0) / (beta + sigma - beta * sigma)
        return q, q
    rs = real(0.0)
    if sigma > real(0.0):
        rs = wp.pow(rho(l_ce / prm[k, L_OPT], prm, k) * sigma, prm[k, NU_HATZE])
    q = (q0 + rs) / (real(1.0) + rs)
    if kind == _HATZE_GAMMA:
        return sigma, q
    return wp.pow(q - q0, real(1.0) / prm[k, NU_HATZE]), q


@wp.func
def equilibrium_residual(l_ce: real, l_mtc: real, sigma: real, prm: wp.array2d[real], ids: wp.array2d[int],
                         k: int) -> real:  # fmt: skip
    """Phi(l_CE) = F_SEE - F_PEE - F_max q* F_isom (Eq real(2.13); hm_equilibrium_residual). At v = 0 these
    forces do not depend on the force-velocity relation, so the law's root is not needed."""
    l_rel = l_ce / prm[k, L_OPT]
    if ids[k, I_KIND] != _ZAJAC and l_rel >= prm[k, L_RHO]:
        return real(-1.0e308)
    state, q = steady_activation(sigma, l_ce, prm, ids, k)
    f_isom, desc = isometric_force(l_rel, l_ce, prm, ids, k)
    return see_force(l_mtc - l_ce, prm, ids, k) - pee_force(l_ce, prm, ids, k) - prm[k, F_MAX] * q * f_isom


@wp.func
def brent(lo: real, hi: real, f_lo: real, f_hi: real, l_mtc: real, sigma: real, prm: wp.array2d[real],
          ids: wp.array2d[int], k: int) -> real:  # fmt: skip
    """Brent's method for Phi = 0 on [lo, hi] with f_lo f_hi < 0 (hill_model.c brent, xtol 1e-15)."""
    xa = lo
    xb = hi
    fa = f_lo
    fb = f_hi
    xc = xa
    fc = fa
    d = xb - xa
    e = xb - xa
    for _it in range(200):
        if fb * fc > real(0.0):
            xc = xa
            fc = fa
            d = xb - xa
            e = d
        if wp.abs(fc) < wp.abs(fb):
            xa = xb
            xb = xc
            xc = xa
            fa = fb
            fb = fc
            fc = fa
        tol = real(2.0) * _EPS * wp.abs(xb) + real(0.5e-15)
        m = real(0.5) * (xc - xb)
        if wp.abs(m) <= tol or fb == real(0.0):
            return xb
        if wp.abs(e) >= tol and wp.abs(fa) > wp.abs(fb):
            s = fb / fa
            pp = real(0.0)
            qq = real(0.0)
            if xa == xc:
                pp = real(2.0) * m * s
                qq = real(1.0) - s
            else:
                qa = fa / fc
                r = fb / fc
                pp = s * (real(2.0) * m * qa * (qa - r) - (xb - xa) * (r - real(1.0)))
                qq = (qa - real(1.0)) * (r - real(1.0)) * (s - real(1.0))
            if pp > real(0.0):
                qq = -qq
            else:
                pp = -pp
            if real(2.0) * pp < wp.min(real(3.0) * m * qq - wp.abs(tol * qq), wp.abs(e * qq)):
                e = d
                d = pp / qq
            else:
                d = m
                e = m
        else:
            d = m
            e = m
        xa = xb
        fa = fb
        if wp.abs(d) > tol:
            xb = xb + d
        elif m > real(0.0):
            xb = xb + tol
        else:
            xb = xb - tol
        fb = equilibrium_residual(xb, l_mtc, sigma, prm, ids, k)
    return xb


@wp.func
def grid_point(lo: real, hi: real, n: int, i: int) -> real:
    """Point i of numpy.linspace(lo, hi, n)."""
    if i == n - 1:
        return hi
    return real(i) * ((hi - lo) / real(n - 1)) + lo


@wp.func
def lowest_stable_root(lo: real, hi: real, n: int, l_mtc: real, sigma: real, prm: wp.array2d[real],
                       ids: wp.array2d[int], k: int):  # fmt: skip
    """The lowest falling sign change of Phi on linspace(lo, hi, n), refined (hill_model.c)."""
    x_prev = real(0.0)
    f_prev = real(0.0)
    have_prev = wp.bool(False)  # a dynamic variable (Warp)
    for i in range(n):
        x = grid_point(lo, hi, n, i)
        f = equilibrium_residual(x, l_mtc, sigma, prm, ids, k)
        if f != real(0.0):
            if have_prev and f_prev > real(0.0) and not (f > real(0.0)):
                return brent(x_prev, x, f_prev, f, l_mtc, sigma, prm, ids, k), True
            x_prev = x
            f_prev = f
            have_prev = True
    return real(0.0), False


@wp.func
def equilibrium(l_mtc: real, sigma: real, prm: wp.array2d[real], ids: wp.array2d[int], k: int):
    """The stable isometric equilibrium's l_CE at l_MTC and sigma (hm_equilibrium), and whether one exists."""
    hi = l_mtc - prm[k, L_SEE0]
    if not (hi > real(0.0)):
        return real(0.0), False
    if ids[k, I_KIND] != _ZAJAC and sigma > real(0.0):
        pole = prm[k, L_OPT] * prm[k, L_RHO]
        if hi >= pole:
            hi = pole * (real(1.0) - real(1.0e-9))
    lo = hi * real(1.0e-6)
    prev = equilibrium_residual(lo, l_mtc, sigma, prm, ids, k)
    if not (prev > real(0.0)):
        return real(0.0), False
    # a strictly falling Phi on the coarse grid has its one root there; otherwise scan finely
    n = wp.int32(129)  # a dynamic variable (Warp)
    for i in range(1, 129):
        cur = equilibrium_residual(grid_point(lo, hi, 129, i), l_mtc, sigma, prm, ids, k)
        if not (cur < prev):
            n = 4096
            break
        prev = cur
    return lowest_stable_root(lo, hi, n, l_mtc, sigma, prm, ids, k)


@wp.func
def stimulation(ctrl: wp.array2d[float], w: int, prm: wp.array2d[real], ids: wp.array2d[int], k: int,
                clamp_ctrl: bool) -> real:  # fmt: skip
    """sigma: ctrl clipped to ctrlrange (if limited) and to [0, 1]; 0 for a non-finite ctrl, as MuJoCo does."""
    s = real(ctrl[w, ids[k, I_CTRL_ADR]])
    if not wp.isfinite(s):
        return real(0.0)
    if clamp_ctrl and ids[k, I_CTRL_LIMITED] != 0:
        s = wp.clamp(s, prm[k, CTRL_LO], prm[k, CTRL_HI])
    return wp.clamp(s, real(0.0), real(1.0))


@wp.func
def state_code(state: real, l_ce: real, l_rel: real, l_mtc: real, v_mtc: real, q: real,
               prm: wp.array2d[real], ids: wp.array2d[int], k: int) -> int:  # fmt: skip
    """What makes a state invalid (hill_muscle.c state_code), ST_OK if nothing does."""
    if not (wp.isfinite(state) and wp.isfinite(l_ce) and wp.isfinite(l_mtc) and wp.isfinite(v_mtc)):
        return ST_NONFINITE_STATE
    if l_ce <= real(0.0):
        return ST_CE_LENGTH
    kind = ids[k, I_KIND]
    if kind != _ZAJAC and l_rel >= prm[k, L_RHO]:
        return ST_HATZE_POLE
    if kind == _HATZE_COMPACT:
        if state < -_Q_TOLERANCE:
            return ST_ACTIVATION_RANGE
        return ST_OK
    if not (q >= real(0.0) and q <= real(1.0) + _Q_TOLERANCE) or (kind != _ZAJAC and state < -_Q_TOLERANCE):
        return ST_ACTIVATION_RANGE
    return ST_OK


@wp.kernel
def evaluate(
    prm: wp.array2d[real],
    ids: wp.array2d[int],
    timestep: real,
    clamp_ctrl: bool,
    ctrl: wp.array2d[float],
    actuator_length: wp.array2d[float],
    actuator_velocity: wp.array2d[float],
    act: wp.array2d[float],
    act_dot: wp.array2d[float],
    actuator_force: wp.array2d[float],
    status: wp.array2d[int],
):
    """One muscle of one world at the engine's actuation stage (float64 inside, float32 in and out): the rest start where l_CE = 0, the
    force law, the rates of (activation, l_CE) into act_dot, a rigid tendon's damping into act[2],
    -F_MTC into actuator_force; an invalid state frozen (zero rates and force) and its code recorded
    in status (the first one only), as the plugin does (hill_muscle.c prepare, finish)."""
    w, k = wp.tid()
    i = ids[k, I_ACTUATOR]
    adr = ids[k, I_ACT_ADR]
    rigid = ids[k, I_RIGID] != 0
    l_mtc = real(actuator_length[w, i])
    v_mtc = real(actuator_velocity[w, i])
    sigma = stimulation(ctrl, w, prm, ids, k, clamp_ctrl)
    if act[w, adr + 1] == 0.0:
        # the rest start after a reset (hill_muscle.c prepare)
        sigma0 = prm[k, INITIAL_SIGMA]
        l_rest = l_mtc - prm[k, D_L_SEE_RIGID]
        found = True
        if not rigid:
            l_rest, found = equilibrium(l_mtc, sigma0, prm, ids, k)
            if not found and l_mtc > real(0.0) and wp.isfinite(l_mtc):
                # the slack rest state: an unloaded fibre at its slack length, no longer than the path
                l_rest = wp.min(prm[k, D_L_PEE0], l_mtc)
                found = True
        if not found:
            if status[w, k] == ST_OK:
                status[w, k] = ST_NO_EQUILIBRIUM
            act_dot[w, adr] = 0.0
            act_dot[w, adr + 1] = 0.0
            actuator_force[w, i] = 0.0
            return
        state0, q0 = steady_activation(sigma0, l_rest, prm, ids, k)
        act[w, adr] = float(state0)
        act[w, adr + 1] = float(l_rest)
    state = real(act[w, adr])
    l_ce_state = real(act[w, adr + 1])
    l_ce = l_ce_state
    if rigid:
        # a rigid tendon's CE is where the path puts it; act[1] only follows it
        l_ce = l_mtc - prm[k, D_L_SEE_RIGID]
    l_rel = l_ce / prm[k, L_OPT]
    un = real(0.0)
    q = real(0.0)
    finite = wp.isfinite(state) and wp.isfinite(l_ce)
    if finite:
        if ids[k, I_KIND] == _HATZE_COMPACT:
            un = compact_power(state, prm, ids, k)
        q = activity(state, l_rel, un, prm, ids, k)
    code = state_code(state, l_ce, l_rel, l_mtc, v_mtc, q, prm, ids, k)
    f_mtc = real(0.0)
    v_ce = real(0.0)
    rate = real(0.0)
    df_dv = real(0.0)
    if code == ST_OK:
        if rigid:
            f_mtc, df_dv = rigid_force_law(l_rel, l_ce, v_mtc, q, prm, ids, k)
            # act[1] follows the path: v_CE = v_MTC plus what the last step left between them
            v_ce = v_mtc + (l_ce - l_ce_state) / timestep
        else:
            f_mtc, v_ce, branch = force_law(l_rel, l_ce, l_mtc, v_mtc, q, prm, ids, k)
            # the collapsed tendon and the step limiter (hill_muscle.c finish)
            gap = l_mtc - l_ce
            stretch = gap - prm[k, L_SEE0]
            if gap <= real(0.0):
                v_cap = v_mtc + gap / timestep
                if v_ce >= v_cap:
                    v_ce = v_cap
                    f_mtc = real(0.0)
            else:
                v_pos = wp.max(v_mtc, real(0.0))
                take = wp.where(stretch > real(0.0), stretch, gap)
                if v_ce > v_pos and not ((v_ce - v_pos) * timestep < real(0.5) * take):
                    v_ce = wp.min(v_ce, v_pos + take / timestep)
        rate = activation_rate(state, sigma, l_rel, un, prm, ids, k)
        if not (wp.isfinite(f_mtc) and wp.isfinite(v_ce) and wp.isfinite(rate)):
            code = ST_NONFINITE_OUTPUT
            f_mtc = real(0.0)
            v_ce = real(0.0)
            rate = real(0.0)
            df_dv = real(0.0)
    if code != ST_OK and status[w, k] == ST_OK:
        status[w, k] = code
    act_dot[w, adr] = float(rate)
    act_dot[w, adr + 1] = float(v_ce)
    if ids[k, I_ACT_NUM] == 3:
        # the damping MuJoCo's implicit integrators read through the affine gain "0 0 -1": written, not integrated
        act[w, adr + 2] = float(df_dv)
        act_dot[w, adr + 2] = 0.0
    if ids[k, I_DISABLED] != 0:
        f_mtc = real(0.0)
    actuator_force[w, i] = float(-f_mtc)


@wp.kernel
def integrate(
    ids: wp.array2d[int],
    timestep: float,
    act_dot: wp.array2d[float],
    act: wp.array2d[float],
):
    """(activation, l_CE) += h (their rates): MuJoCo's Euler step of dyntype="user" states
    (mj_advance), which mujoco_warp leaves to the actuator's owner."""
    w, k = wp.tid()
    adr = ids[k, I_ACT_ADR]
    act[w, adr] = act[w, adr] + act_dot[w, adr] * timestep
    act[w, adr + 1] = act[w, adr + 1] + act_dot[w, adr + 1] * timestep
