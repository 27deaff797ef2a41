"""Compiled scalar kernels of the MTC force law and the activation dynamics.

These are the Python implementation of the model's equations: everything in Python
(vectorised force evaluation, ODE right-hand sides, the compiled integrator, sensitivities,
adjoints) calls them. The MuJoCo plugin ``hillmj.muscle`` runs without Python and has a C
twin of them (``hillmj/mujoco/plugin/hill_model.c``), which the tests hold to these to 1e-12.
They are numba ``njit`` functions on plain floats and float64 parameter arrays, so they can be
called from other compiled code without Python overhead.

Layout of the packed parameter arrays (see :func:`pack`):

* MTC array ``p`` (length ``N_MTC + 1``): the 19 parameters of
  :data:`hillmj.params.MTC_PARAMETER_NAMES` in that order, then a 0/1 flag for the eccentric
  branch.
* activation array ``a`` (length ``N_ACT``): ``q0`` followed by ``tau, beta`` (Zajac) or
  ``l_rho, rho_c, m, nu`` (Hatze); ``kind`` is one of :data:`ZAJAC`,
  :data:`HATZE_COMPACT`, :data:`HATZE_GAMMA`.

Every value kernel has a gradient companion that calls it for the values and branch
decisions and adds the analytic derivatives (chain rule through the thesis' equations), so a
branch is decided in one place only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .params import HatzeActivation, Muscle, ZajacActivation

# ------------------------------------------------------------------------------------------
# parameter indices (order of hillmj.params.MTC_PARAMETER_NAMES)

L_SEE0, DU_NLL, DF_SEE0, DU_L = 0, 1, 2, 3
F_PEE, L_PEE0_REL, NU_PEE = 4, 5, 6
DW_ASC, DW_DES, NU_ASC, NU_DES, F_MAX, L_OPT = 7, 8, 9, 10, 11, 12
A_REL0, B_REL0 = 13, 14
D_SE, R_SE = 15, 16
S_E, F_E = 17, 18
N_MTC = 19
ECC_FLAG = 19

# activation kinds and indices
ZAJAC, HATZE_COMPACT, HATZE_GAMMA = 0, 1, 2
Q0 = 0
TAU, BETA = 1, 2
L_RHO, RHO_C, M_HATZE, NU_HATZE = 1, 2, 3, 4
N_ACT = 5

# force-law inputs for gradients: states first, then the MTC parameters
IN_L_CE, IN_L_MTC, IN_V_MTC, IN_Q = 0, 1, 2, 3
N_FORCE_IN = 4 + N_MTC

# force-law outputs
OUT_F_MTC, OUT_V_CE, OUT_F_SEE, OUT_F_PEE, OUT_F_ISOM, OUT_F_CE, OUT_F_SDE = range(7)
N_FORCE_OUT = 7

# slots of the tuple returned by force_law_full
(FL_F_MTC, FL_V_CE, FL_F_SEE, FL_F_PEE, FL_F_ISOM, FL_F_CE, FL_F_SDE, FL_BRANCH, FL_ECC, FL_DESC, FL_PEE_ON,
 FL_SEE_REGIME, FL_A, FL_B, FL_QF, FL_FPN, FL_D_SE_MAX, FL_D0, FL_C2, FL_C1, FL_C0) = range(21)  # fmt: skip

# branch codes reported by the force law
BRANCH_CONCENTRIC = 0
BRANCH_ECCENTRIC = 1
BRANCH_NO_REAL_ROOT = 2  # negative discriminant: v_CE set to 0 (as in the Haeufle code)
BRANCH_NAMES = ("concentric", "eccentric", "no_real_root")

# q·F_isom is floored in the eccentric Hill constant b_rel,e = b_rel(1-F_e)/(S_e(1+a_rel/(qF_isom)))
# because F_isom underflows towards zero at very short l_CE.
QF_ECC_MIN = 1e-12


def pack(muscle: Muscle, *, rigid: bool = False) -> tuple[np.ndarray, int, np.ndarray]:
    """Pack a :class:`~hillmj.params.Muscle` into ``(p, kind, a)`` arrays for the kernels.

    The arrays carry no tendon form: every kernel but :func:`rigid_force_law` is the elastic
    tendon's, so a muscle with ``tendon="rigid"`` is packed only for callers that say they evaluate
    it as one (``rigid=True``), and is an error for the rest (the simulations and analyses).
    """
    if muscle.tendon == "rigid" and not rigid:
        raise ValueError(
            f"muscle {muscle.name!r} has tendon = 'rigid', which the reference model's simulations, equilibria and "
            "analyses do not integrate (they are the elastic tendon's, Eq 7.11): expected tendon = 'elastic'; the "
            "rigid form runs in MuJoCo (hillmj.muscle) and in hillmj.rigid_tendon_forces"
        )
    p = np.empty(N_MTC + 1)
    p[L_SEE0] = muscle.see.l_see0
    p[DU_NLL] = muscle.see.delta_u_nll
    p[DF_SEE0] = muscle.see.delta_f_see0
    p[DU_L] = muscle.see.delta_u_l
    p[F_PEE] = muscle.pee.f_pee
    p[L_PEE0_REL] = muscle.pee.l_pee0_rel
    p[NU_PEE] = muscle.pee.nu_pee
    ce = muscle.ce
    p[DW_ASC], p[DW_DES], p[NU_ASC], p[NU_DES] = ce.delta_w_asc, ce.delta_w_des, ce.nu_asc, ce.nu_des
    p[F_MAX], p[L_OPT], p[A_REL0], p[B_REL0] = ce.f_max, ce.l_ce_opt, ce.a_rel0, ce.b_rel0
    p[D_SE], p[R_SE] = muscle.sde.d_se, muscle.sde.r_se
    p[S_E], p[F_E] = ce.s_e, ce.f_e
    p[ECC_FLAG] = 1.0 if ce.eccentric else 0.0
    a = np.zeros(N_ACT)
    act = muscle.activation
    a[Q0] = act.q0
    if isinstance(act, ZajacActivation):
        kind = ZAJAC
        a[TAU], a[BETA] = act.tau, act.beta
    else:
        assert isinstance(act, HatzeActivation)
        kind = HATZE_COMPACT if act.form == "compact" else HATZE_GAMMA
        a[L_RHO], a[RHO_C], a[M_HATZE], a[NU_HATZE] = act.l_rho, act.rho_c, act.m, act.nu
    return p, kind, a


# ------------------------------------------------------------------------------------------
# force law: values


@njit(cache=True, error_model="numpy", inline="always")
def power(x, e):
    """x**e for x >= 0, with multiplications for the exponents the presets use.

    A float power costs tens of nanoseconds; the presets' exponents (ν_asc 4, ν_des 3 or 1.5,
    ν_PEE and ν_SEE 2.5, ν 3) are exact or within rounding of small integers and halves,
    which a multiplication and a square root give to machine precision.
    """
    if e == 3.0:
        return x * x * x
    if e == 4.0:
        y = x * x
        return y * y
    if abs(e - 2.5) <= 1e-14:
        return x * x * math.sqrt(x)
    if e == 2.0:
        return x * x
    if abs(e - 1.5) <= 1e-14:
        return x * math.sqrt(x)
    return x**e


@njit(cache=True, error_model="numpy")
def _quadratic_root(c2, c1, c0, plus):
    """Root of c2 v^2 + c1 v + c0 = 0 with the sign of sqrt given by ``plus``.

    Returns (v, ok). ok is False for a negative discriminant. The algebraically equal
    form 2c0/(-c1 ∓ sqrt) is used where it avoids cancellation (and where c2 -> 0).
    """
    disc = c1 * c1 - 4.0 * c2 * c0
    if disc < 0.0:
        return 0.0, False
    s = math.sqrt(disc)
    if plus:
        # (-c1 + s)/(2 c2); cancellation when c1 > 0
        if c1 > 0.0:
            return 2.0 * c0 / (-c1 - s), True
        return (-c1 + s) / (2.0 * c2), True
    # (-c1 - s)/(2 c2); cancellation when c1 < 0
    if c1 < 0.0:
        return 2.0 * c0 / (-c1 + s), True
    return (-c1 - s) / (2.0 * c2), True


@njit(cache=True, error_model="numpy")
def isometric_force(l_ce, p):
    """F_isom(l_CE) (Eq 7.4) and whether the descending limb applies (l_CE >= l_CE,opt)."""
    x = l_ce / p[L_OPT] - 1.0
    if l_ce >= p[L_OPT]:
        return math.exp(-power(abs(x / p[DW_DES]), p[NU_DES])), True
    return math.exp(-power(abs(x / p[DW_ASC]), p[NU_ASC])), False


@njit(cache=True, error_model="numpy")
def hill_constants(q, f_isom, desc, p):
    """Concentric (a_rel, b_rel) (Eq 7.8, 7.9) and eccentric (a_rel,e, b_rel,e)."""
    a_rel = p[A_REL0] * 0.25 * (1.0 + 3.0 * q)
    if desc:
        a_rel *= f_isom
    b_rel = p[B_REL0] * (3.0 + 4.0 * q) / 7.0
    qf = q * f_isom
    qf_e = max(qf, QF_ECC_MIN)
    b_e = b_rel * (1.0 - p[F_E]) / (p[S_E] * (1.0 + a_rel / qf_e))
    a_e = -p[F_E] * qf
    return a_rel, b_rel, a_e, b_e


@njit(cache=True, error_model="numpy")
def ce_force(l_ce, v_ce, q, p):
    """F_CE(l_CE, dl_CE/dt, q) of Eq 7.5: concentric hyperbola for v < 0, eccentric for v >= 0."""
    f_isom, desc = isometric_force(l_ce, p)
    a_rel, b_rel, a_e, b_e = hill_constants(q, f_isom, desc, p)
    a, b = a_rel, b_rel
    if v_ce >= 0.0 and p[ECC_FLAG] > 0.5:
        a, b = a_e, b_e
    return p[F_MAX] * ((q * f_isom + a) / (1.0 - v_ce / (b * p[L_OPT])) - a)


@njit(cache=True, error_model="numpy")
def pee_force(l_ce, p):
    """F_PEE(l_CE) (Eq 7.10) and whether the PEE is stretched (l_CE >= l_PEE,0)."""
    l_opt = p[L_OPT]
    l_pee0 = p[L_PEE0_REL] * l_opt
    if l_ce >= l_pee0:
        r = (l_ce - l_pee0) / (l_opt * (1.0 + p[DW_DES] - p[L_PEE0_REL]))
        return p[F_MAX] * p[F_PEE] * power(r, p[NU_PEE]), True
    return 0.0, False


@njit(cache=True, error_model="numpy")
def force_law_full(l_ce, l_mtc, v_mtc, q, p):
    """The MTC force law (thesis Eqs 7.3-7.13, Haeufle et al. 2014) with its intermediates.

    Returns a tuple (slots ``FL_*``)
    ``(F_MTC, v_CE, F_SEE, F_PEE, F_isom, F_CE, F_SDE, branch, ecc,
    desc, pee_on, see_regime, a, b, qf, fpn, d_se_max, D0, C2, C1, C0)``
    where ``ecc`` tells whether the eccentric Hill constants were used, ``desc`` the F_isom
    limb (l_CE >= l_CE,opt), ``pee_on`` whether l_CE >= l_PEE,0, ``see_regime`` is 0 (slack),
    1 (non-linear) or 2 (linear), and ``a, b, D0, C2, C1, C0`` are those of the branch used.
    """
    l_opt = p[L_OPT]
    f_max = p[F_MAX]
    f_isom, desc = isometric_force(l_ce, p)
    f_pee, pee_on = pee_force(l_ce, p)
    # SEE, Eq 7.11 with argument l_SEE = l_MTC - l_CE
    l_see = l_mtc - l_ce
    l_see0 = p[L_SEE0]
    l_nll = (1.0 + p[DU_NLL]) * l_see0
    if l_see <= l_see0:
        see_regime = 0
        f_see = 0.0
    elif l_see < l_nll:
        see_regime = 1
        f_see = p[DF_SEE0] * power((l_see - l_see0) / (p[DU_NLL] * l_see0), p[DU_NLL] / p[DU_L])
    else:
        see_regime = 2
        f_see = p[DF_SEE0] * (1.0 + (l_see - l_nll) / (p[DU_L] * l_see0))
    a_rel, b_rel, a_e, b_e = hill_constants(q, f_isom, desc, p)
    d_se_max = p[D_SE] * f_max * p[A_REL0] / (l_opt * p[B_REL0])
    r_se = p[R_SE]
    qf = q * f_isom
    fpn = f_pee / f_max

    # CE velocity from the quadratic force balance (Eq 2.11/7.13), concentric (-sqrt) root
    a = a_rel
    b = b_rel
    d0 = l_opt * b * d_se_max * (r_se + (1.0 - r_se) * (qf + fpn))
    c2 = d_se_max * (r_se - (a - fpn) * (1.0 - r_se))
    c1 = -(c2 * v_mtc + d0 + f_see - f_pee + f_max * a)
    c0 = d0 * v_mtc + l_opt * b * (f_see - f_pee - f_max * qf)
    v, ok = _quadratic_root(c2, c1, c0, False)
    branch = BRANCH_CONCENTRIC if ok else BRANCH_NO_REAL_ROOT
    ecc = v > 0.0 and p[ECC_FLAG] > 0.5
    if ecc:
        # eccentric re-solve with the physical +sqrt root (never "the root nearest 0")
        a = a_e
        b = b_e
        d0 = l_opt * b * d_se_max * (r_se + (1.0 - r_se) * (qf + fpn))
        c2 = d_se_max * (r_se - (a - fpn) * (1.0 - r_se))
        c1 = -(c2 * v_mtc + d0 + f_see - f_pee + f_max * a)
        c0 = d0 * v_mtc + l_opt * b * (f_see - f_pee - f_max * qf)
        v, ok = _quadratic_root(c2, c1, c0, True)
        branch = BRANCH_ECCENTRIC if ok else BRANCH_NO_REAL_ROOT
    # CE force with the branch's Hill constants (Eq 7.5), SDE (Eq 7.12), MTC (Eq 7.3)
    f_ce = f_max * ((qf + a) / (1.0 - v / (b * l_opt)) - a)
    f_sde = d_se_max * ((1.0 - r_se) * (f_ce + f_pee) / f_max + r_se) * (v_mtc - v)
    f_mtc = f_see + f_sde
    return (
        f_mtc, v, f_see, f_pee, f_isom, f_ce, f_sde, branch, ecc,
        desc, pee_on, see_regime, a, b, qf, fpn, d_se_max, d0, c2, c1, c0,
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def force_law(l_ce, l_mtc, v_mtc, q, p):
    """``(F_MTC, v_CE, F_SEE, F_PEE, F_isom, F_CE, F_SDE, branch)`` at one state."""
    r = force_law_full(l_ce, l_mtc, v_mtc, q, p)
    return r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7]


@njit(cache=True, error_model="numpy")
def rigid_force_law(l_mtc, v_mtc, q, l_see_rigid, p):
    """The rigid-tendon form of the MTC: ``(F_MTC, v_CE, F_SEE, F_PEE, F_isom, F_CE, F_SDE, branch)``.

    The SEE is held at ``l_see_rigid`` = l_SEE(F_max) (:attr:`hillmj.params.Muscle.l_see_loaded`),
    so l_CE = l_MTC - l_SEE and v_CE = v_MTC; the SDE, in parallel with a tendon that does not
    stretch, carries no force (F_SDE = 0), and the force balance F_MTC = F_CE + F_PEE = F_SEE
    (Eq 7.3) needs no quadratic: F_CE is Eq 7.5's explicit F(v), the concentric hyperbola for
    v < 0 and the eccentric one for v >= 0 (the eccentric branch must be on: the concentric
    hyperbola has a pole at v = b_rel l_CE,opt). Where the path shortens faster than the CE can
    (Eq 7.5 below zero), an elastic tendon would go slack: F_CE = 0 there.
    """
    l_ce = l_mtc - l_see_rigid
    f_isom, _ = isometric_force(l_ce, p)
    f_pee, _ = pee_force(l_ce, p)
    f_ce = max(ce_force(l_ce, v_mtc, q, p), 0.0)
    branch = BRANCH_ECCENTRIC if v_mtc >= 0.0 and p[ECC_FLAG] > 0.5 else BRANCH_CONCENTRIC
    f_see = f_ce + f_pee
    return f_see, v_mtc, f_see, f_pee, f_isom, f_ce, 0.0, branch


# ------------------------------------------------------------------------------------------
# force law: analytic gradient


@njit(cache=True, error_model="numpy")
def force_law_gradient(l_ce, l_mtc, v_mtc, q, p, out, grad):
    """Force law values and their analytic gradient.

    Args:
        l_ce, l_mtc, v_mtc, q: state.
        p: packed MTC parameters.
        out: array (N_FORCE_OUT,) receiving F_MTC, v_CE, F_SEE, F_PEE, F_isom, F_CE, F_SDE.
        grad: array (N_FORCE_OUT, N_FORCE_IN) receiving d out[i]/d z[j] with
            z = (l_ce, l_mtc, v_mtc, q, p[0], ..., p[N_MTC-1]).

    Returns:
        The branch code. Derivatives are those of the branch actually used; where the
        discriminant is negative (v_CE := 0) the velocity gradient is zero.
    """
    (f_mtc, v, f_see, f_pee, f_isom, f_ce, f_sde, branch, ecc,
     desc, pee_on, see_regime, a, b, qf, fpn, dse, d0, c2, c1, c0) = force_law_full(l_ce, l_mtc, v_mtc, q, p)  # fmt: skip
    out[OUT_F_MTC], out[OUT_V_CE], out[OUT_F_SEE], out[OUT_F_PEE] = f_mtc, v, f_see, f_pee
    out[OUT_F_ISOM], out[OUT_F_CE], out[OUT_F_SDE] = f_isom, f_ce, f_sde
    n = N_FORCE_IN
    P0 = 4  # offset of the parameters in z
    l_opt = p[L_OPT]
    f_max = p[F_MAX]
    r_se = p[R_SE]

    # F_isom
    g_fi = np.zeros(n)
    x = l_ce / l_opt - 1.0
    if desc:
        w, nu, iw, inu = p[DW_DES], p[NU_DES], DW_DES, NU_DES
    else:
        w, nu, iw, inu = p[DW_ASC], p[NU_ASC], DW_ASC, NU_ASC
    u = abs(x) / w
    if u > 0.0:
        sgn = 1.0 if x > 0.0 else -1.0
        dfi_du = -f_isom * nu * u ** (nu - 1.0)
        g_fi[IN_L_CE] = dfi_du * sgn / (w * l_opt)
        g_fi[P0 + L_OPT] = dfi_du * sgn * (-l_ce / (l_opt * l_opt)) / w
        g_fi[P0 + iw] = dfi_du * (-u / w)
        g_fi[P0 + inu] = -f_isom * u**nu * math.log(u)

    # F_PEE
    g_fp = np.zeros(n)
    if pee_on:
        l0r = p[L_PEE0_REL]
        span = 1.0 + p[DW_DES] - l0r
        den = l_opt * span
        r = (l_ce - l0r * l_opt) / den
        if r > 0.0:
            nup = p[NU_PEE]
            df_dr = f_max * p[F_PEE] * nup * r ** (nup - 1.0)
            g_fp[IN_L_CE] = df_dr / den
            g_fp[P0 + L_OPT] = df_dr * (-l0r - r * span) / den
            g_fp[P0 + L_PEE0_REL] = df_dr * l_opt * (r - 1.0) / den
            g_fp[P0 + DW_DES] = df_dr * (-r * l_opt) / den
            g_fp[P0 + F_MAX] = p[F_PEE] * r**nup
            g_fp[P0 + F_PEE] = f_max * r**nup
            g_fp[P0 + NU_PEE] = f_pee * math.log(r)

    # F_SEE (argument l_SEE = l_MTC - l_CE)
    g_fs = np.zeros(n)
    l_see = l_mtc - l_ce
    ls0 = p[L_SEE0]
    du_nll = p[DU_NLL]
    du_l = p[DU_L]
    if see_regime == 1:
        s = (l_see - ls0) / (du_nll * ls0)
        nus = du_nll / du_l
        df_ds = p[DF_SEE0] * nus * s ** (nus - 1.0)
        dfs_dlsee = df_ds / (du_nll * ls0)
        g_fs[IN_L_MTC] = dfs_dlsee
        g_fs[IN_L_CE] = -dfs_dlsee
        g_fs[P0 + L_SEE0] = df_ds * (-(s + 1.0 / du_nll) / ls0)
        lns = math.log(s)
        g_fs[P0 + DU_NLL] = df_ds * (-s / du_nll) + f_see * lns / du_l
        g_fs[P0 + DU_L] = f_see * lns * (-du_nll / (du_l * du_l))
        g_fs[P0 + DF_SEE0] = s**nus
    elif see_regime == 2:
        wl = l_see / (du_l * ls0) - (1.0 + du_nll) / du_l
        dfs_dlsee = p[DF_SEE0] / (du_l * ls0)
        g_fs[IN_L_MTC] = dfs_dlsee
        g_fs[IN_L_CE] = -dfs_dlsee
        g_fs[P0 + L_SEE0] = p[DF_SEE0] * (-l_see / (du_l * ls0 * ls0))
        g_fs[P0 + DU_NLL] = p[DF_SEE0] * (-1.0 / du_l)
        g_fs[P0 + DU_L] = p[DF_SEE0] * (-wl / du_l)
        g_fs[P0 + DF_SEE0] = 1.0 + wl

    # concentric Hill constants
    a_rel0 = p[A_REL0]
    fac = 0.25 * (1.0 + 3.0 * q)
    g_arel = np.zeros(n)
    if desc:
        a_rel = a_rel0 * fac * f_isom
        g_arel[:] = a_rel0 * fac * g_fi
        g_arel[IN_Q] += a_rel0 * 0.75 * f_isom
        g_arel[P0 + A_REL0] += fac * f_isom
    else:
        a_rel = a_rel0 * fac
        g_arel[IN_Q] = a_rel0 * 0.75
        g_arel[P0 + A_REL0] = fac
    b_rel = p[B_REL0] * (3.0 + 4.0 * q) / 7.0
    g_brel = np.zeros(n)
    g_brel[IN_Q] = p[B_REL0] * 4.0 / 7.0
    g_brel[P0 + B_REL0] = (3.0 + 4.0 * q) / 7.0

    # q F_isom and F_PEE/F_max
    g_qf = q * g_fi
    g_qf[IN_Q] += f_isom
    g_fpn = g_fp / f_max
    g_fpn[P0 + F_MAX] -= fpn / f_max

    # d_SE,max = D_SE F_max a_rel0 / (l_opt b_rel0)
    g_dse = np.zeros(n)
    denom = l_opt * p[B_REL0]
    g_dse[P0 + D_SE] = f_max * a_rel0 / denom
    g_dse[P0 + F_MAX] = p[D_SE] * a_rel0 / denom
    g_dse[P0 + A_REL0] = p[D_SE] * f_max / denom
    g_dse[P0 + L_OPT] = -dse / l_opt
    g_dse[P0 + B_REL0] = -dse / p[B_REL0]

    # Hill constants of the branch used
    if ecc:
        f_e = p[F_E]
        g_a = -f_e * g_qf
        g_a[P0 + F_E] -= qf
        qf_e = max(qf, QF_ECC_MIN)
        g_qfe = g_qf if qf > QF_ECC_MIN else np.zeros(n)
        # b = b_rel (1-F_e) qf_e / (S_e (qf_e + a_rel))
        num = b_rel * (1.0 - f_e) * qf_e
        g_num = (1.0 - f_e) * qf_e * g_brel + b_rel * (1.0 - f_e) * g_qfe
        g_num[P0 + F_E] -= b_rel * qf_e
        dn = p[S_E] * (qf_e + a_rel)
        g_dn = p[S_E] * (g_qfe + g_arel)
        g_dn[P0 + S_E] += qf_e + a_rel
        g_b = (g_num - (num / dn) * g_dn) / dn
    else:
        g_a = g_arel
        g_b = g_brel

    # quadratic coefficients
    s1 = r_se + (1.0 - r_se) * (qf + fpn)
    g_s1 = (1.0 - r_se) * (g_qf + g_fpn)
    g_s1[P0 + R_SE] += 1.0 - (qf + fpn)
    g_d0 = (
        b * dse * s1 * _unit(n, P0 + L_OPT) + l_opt * dse * s1 * g_b + l_opt * b * s1 * g_dse + l_opt * b * dse * g_s1
    )
    t2 = r_se - (a - fpn) * (1.0 - r_se)
    g_t2 = -(1.0 - r_se) * (g_a - g_fpn)
    g_t2[P0 + R_SE] += 1.0 + (a - fpn)
    g_c2 = t2 * g_dse + dse * g_t2
    g_c1 = -(v_mtc * g_c2 + g_d0 + g_fs - g_fp + f_max * g_a)
    g_c1[IN_V_MTC] -= c2
    g_c1[P0 + F_MAX] -= a
    h = f_see - f_pee - f_max * qf
    g_h = g_fs - g_fp - f_max * g_qf
    g_h[P0 + F_MAX] -= qf
    g_c0 = v_mtc * g_d0 + l_opt * h * g_b + l_opt * b * g_h
    g_c0[IN_V_MTC] += d0
    g_c0[P0 + L_OPT] += b * h

    # implicit differentiation of C2 v^2 + C1 v + C0 = 0
    if branch == BRANCH_NO_REAL_ROOT:
        g_v = np.zeros(n)
    else:
        g_v = -(v * v * g_c2 + v * g_c1 + g_c0) / (2.0 * c2 * v + c1)

    # F_CE = F_max((qf + a)/(1 - v/(b l_opt)) - a)
    bl = b * l_opt
    den = 1.0 - v / bl
    g_bl = l_opt * g_b
    g_bl[P0 + L_OPT] += b
    g_den = -(g_v - (v / bl) * g_bl) / bl
    xx = qf + a
    g_x = g_qf + g_a
    g_fce = f_max * ((g_x * den - xx * g_den) / (den * den) - g_a)
    g_fce[P0 + F_MAX] += xx / den - a

    # F_SDE = d_SE,max K (v_mtc - v),  K = (1-R)(F_CE+F_PEE)/F_max + R
    kk = (1.0 - r_se) * (f_ce + f_pee) / f_max + r_se
    g_k = (1.0 - r_se) * (g_fce + g_fp) / f_max
    g_k[P0 + F_MAX] -= (1.0 - r_se) * (f_ce + f_pee) / (f_max * f_max)
    g_k[P0 + R_SE] += 1.0 - (f_ce + f_pee) / f_max
    dv = v_mtc - v
    g_dv = -g_v
    g_dv[IN_V_MTC] += 1.0
    g_fsde = kk * dv * g_dse + dse * dv * g_k + dse * kk * g_dv

    grad[OUT_F_MTC, :] = g_fs + g_fsde
    grad[OUT_V_CE, :] = g_v
    grad[OUT_F_SEE, :] = g_fs
    grad[OUT_F_PEE, :] = g_fp
    grad[OUT_F_ISOM, :] = g_fi
    grad[OUT_F_CE, :] = g_fce
    grad[OUT_F_SDE, :] = g_fsde
    return branch


@njit(cache=True, error_model="numpy")
def _unit(n, i):
    e = np.zeros(n)
    e[i] = 1.0
    return e


# ------------------------------------------------------------------------------------------
# activation dynamics
#
# Integrated activation variable ("state"):
#   Zajac          q
#   Hatze compact  u = (q - q0)^(1/ν), so q = q0 + u^ν. In u the compact ODE (Eq 3.5) reads
#                  du/dt = m/(1-q0)·[σρ(1-q)^(1+1/ν) - (1-q)·u], which is Lipschitz at u = 0:
#                  the semi-stable point q = q0 no longer freezes a stimulated muscle, and
#                  the solution leaving it is the one the γ form gives (q-q0 ∝ t^ν).
#   Hatze gamma    γ (Eq 3.2), q = q_H(γ, l_rel) (Eq 3.3)


@njit(cache=True, error_model="numpy")
def rho(l_rel, a):
    """Hatze length dependency ρ(l_rel) = ρ_c·l_rel(ℓ_ρ-1)/(ℓ_ρ-l_rel) (Eq 3.4, Fig 7.7)."""
    return a[RHO_C] * l_rel * (a[L_RHO] - 1.0) / (a[L_RHO] - l_rel)


@njit(cache=True, error_model="numpy")
def activity(state, l_ce, l_opt, kind, a):
    """Muscle activity q from the integrated activation variable."""
    if kind == ZAJAC:
        return state
    if kind == HATZE_COMPACT:
        return a[Q0] + (power(state, a[NU_HATZE]) if state > 0.0 else 0.0)
    rg = (rho(l_ce / l_opt, a) * state) ** a[NU_HATZE] if state > 0.0 else 0.0
    return (a[Q0] + rg) / (1.0 + rg)


@njit(cache=True, error_model="numpy")
def state_from_activity(q, l_ce, l_opt, kind, a):
    """Inverse of :func:`activity`: the activation variable giving activity q (q0 <= q < 1)."""
    if kind == ZAJAC:
        return q
    d = max(q - a[Q0], 0.0)
    if kind == HATZE_COMPACT:
        return d ** (1.0 / a[NU_HATZE])
    # (ργ)^ν = (q - q0)/(1 - q)
    return (d / (1.0 - q)) ** (1.0 / a[NU_HATZE]) / rho(l_ce / l_opt, a)


@njit(cache=True, error_model="numpy")
def activation_rate(state, sigma, l_ce, l_opt, kind, a):
    """Time derivative of the activation variable.

    Zajac: dq/dt of Eq 2.2/3.1. Hatze compact: du/dt, equivalent to Eq 2.5/3.5 for q > q0.
    Hatze gamma: dγ/dt = m(σ - γ) (Eq 3.2).
    """
    q0 = a[Q0]
    if kind == ZAJAC:
        tau, beta = a[TAU], a[BETA]
        d = state - q0
        return (sigma * (1.0 - q0) - sigma * (1.0 - beta) * d - beta * d) / (tau * (1.0 - q0))
    if kind == HATZE_GAMMA:
        return a[M_HATZE] * (sigma - state)
    nu = a[NU_HATZE]
    u = max(state, 0.0)
    w = max(1.0 - q0 - power(u, nu), 0.0)
    return a[M_HATZE] / (1.0 - q0) * (sigma * rho(l_ce / l_opt, a) * w ** (1.0 + 1.0 / nu) - w * u)


@njit(cache=True, error_model="numpy")
def compact_rate_q(q, sigma, l_rel, a):
    """Right-hand side of the compact Hatze ODE in q itself (Eq 2.5/3.5), for analyses.

    dq/dt = νm/(1-q0)·[σρ(1-q)^(1+1/ν)(q-q0)^(1-1/ν) - (1-q)(q-q0)], with (q-q0) guarded at 0.
    """
    q0, nu = a[Q0], a[NU_HATZE]
    d = max(q - q0, 0.0)
    one_q = max(1.0 - q, 0.0)
    grow = sigma * rho(l_rel, a) * one_q ** (1.0 + 1.0 / nu) * d ** (1.0 - 1.0 / nu)
    return nu * a[M_HATZE] / (1.0 - q0) * (grow - (1.0 - q) * (q - q0))


# activation gradient inputs: state, sigma, l_ce, l_opt, then the activation parameters
IN_ACT_STATE, IN_ACT_SIGMA, IN_ACT_L_CE, IN_ACT_L_OPT = 0, 1, 2, 3
N_ACT_IN = 4 + 5  # q0 + four kind-specific parameters


@njit(cache=True, error_model="numpy")
def _pow_deriv(u, nu):
    # d(u^nu)/du = nu u^(nu-1), with its limit at u = 0
    if u > 0.0:
        return nu * u ** (nu - 1.0)
    if nu > 1.0:
        return 0.0
    if nu == 1.0:
        return 1.0
    return np.inf


@njit(cache=True, error_model="numpy")
def activation_gradient(state, sigma, l_ce, l_opt, kind, a, grad_rate, grad_q):
    """Activation rate and activity with analytic gradients.

    Gradients are with respect to z = (state, σ, l_CE, l_CE,opt, a[0], ..., a[4]) where
    a[0] = q0 and a[1..4] are (τ, β, -, -) for Zajac or (ℓ_ρ, ρ_c, m, ν) for Hatze.

    Returns (rate, q) and fills ``grad_rate`` and ``grad_q`` (length N_ACT_IN).
    """
    grad_rate[:] = 0.0
    grad_q[:] = 0.0
    P0 = 4
    rate = activation_rate(state, sigma, l_ce, l_opt, kind, a)
    q = activity(state, l_ce, l_opt, kind, a)
    q0 = a[Q0]
    if kind == ZAJAC:
        tau, beta = a[TAU], a[BETA]
        d = state - q0
        k = tau * (1.0 - q0)
        num = sigma * (1.0 - q0) - (sigma * (1.0 - beta) + beta) * d
        grad_rate[IN_ACT_STATE] = -(beta + sigma - beta * sigma) / k
        grad_rate[IN_ACT_SIGMA] = ((1.0 - q0) - (1.0 - beta) * d) / k
        grad_rate[P0 + Q0] = (-sigma + sigma * (1.0 - beta) + beta) / k + num / (tau * (1.0 - q0) ** 2)
        grad_rate[P0 + TAU] = -rate / tau
        grad_rate[P0 + BETA] = -(1.0 - sigma) * d / k
        grad_q[IN_ACT_STATE] = 1.0
        return rate, q
    l_rel = l_ce / l_opt
    lr = a[L_RHO]
    rc = a[RHO_C]
    nu, m = a[NU_HATZE], a[M_HATZE]
    rh = rho(l_rel, a)
    drho_dlrel = rc * (lr - 1.0) * lr / ((lr - l_rel) ** 2)
    drho_dlr = rc * l_rel * (1.0 - l_rel) / ((lr - l_rel) ** 2)
    drho_drc = rh / rc
    if kind == HATZE_GAMMA:
        grad_rate[IN_ACT_STATE] = -m
        grad_rate[IN_ACT_SIGMA] = m
        grad_rate[P0 + M_HATZE] = sigma - state
        if state > 0.0:
            y = rh * state
            yn = y**nu
            dq_dyn = (1.0 - q0) / ((1.0 + yn) ** 2)
            dyn_dy = nu * y ** (nu - 1.0)
            dq_drho = dq_dyn * dyn_dy * state
            grad_q[IN_ACT_STATE] = dq_dyn * dyn_dy * rh
            grad_q[IN_ACT_L_CE] = dq_drho * drho_dlrel / l_opt
            grad_q[IN_ACT_L_OPT] = dq_drho * drho_dlrel * (-l_ce / (l_opt * l_opt))
            grad_q[P0 + L_RHO] = dq_drho * drho_dlr
            grad_q[P0 + RHO_C] = dq_drho * drho_drc
            grad_q[P0 + NU_HATZE] = dq_dyn * yn * math.log(y)
            grad_q[P0 + Q0] = 1.0 / (1.0 + yn)
        else:
            grad_q[P0 + Q0] = 1.0
        return rate, q
    # Hatze compact form in u = (q - q0)^(1/ν)
    u = max(state, 0.0)
    un = u**nu
    ln_u = math.log(u) if u > 0.0 else 0.0
    du_n = _pow_deriv(u, nu)  # d(u^ν)/du
    grad_q[IN_ACT_STATE] = du_n
    grad_q[P0 + Q0] = 1.0
    grad_q[P0 + NU_HATZE] = un * ln_u
    pre = m / (1.0 - q0)
    w = 1.0 - q0 - un
    if w <= 0.0:
        return rate, q
    ww = w ** (1.0 / nu)
    A = ww * w  # w^(1+1/ν)
    dA_dw = (1.0 + 1.0 / nu) * ww
    sr = sigma * rh
    # d rate/d u with dw/du = -d(u^ν)/du
    grad_rate[IN_ACT_STATE] = pre * (sr * dA_dw * (-du_n) - (-du_n * u + w))
    grad_rate[IN_ACT_SIGMA] = pre * rh * A
    drate_drho = pre * sigma * A
    grad_rate[IN_ACT_L_CE] = drate_drho * drho_dlrel / l_opt
    grad_rate[IN_ACT_L_OPT] = drate_drho * drho_dlrel * (-l_ce / (l_opt * l_opt))
    grad_rate[P0 + L_RHO] = drate_drho * drho_dlr
    grad_rate[P0 + RHO_C] = drate_drho * drho_drc
    grad_rate[P0 + M_HATZE] = rate / m
    # q0: prefactor and dw/dq0 = -1
    grad_rate[P0 + Q0] = rate / (1.0 - q0) + pre * (sr * dA_dw * (-1.0) + u)
    # ν: A = w^(1+1/ν) with w depending on ν through u^ν
    dw_dnu = -un * ln_u
    dA_dnu = A * math.log(w) * (-1.0 / (nu * nu)) + dA_dw * dw_dnu
    grad_rate[P0 + NU_HATZE] = pre * (sr * dA_dnu - u * dw_dnu)
    return rate, q


@njit(cache=True, error_model="numpy")
def steady_activation(sigma, l_ce, l_opt, kind, a):
    """(state*, q*) of the activation dynamics at constant σ (Eq 2.3, 2.6; γ* = σ)."""
    q0 = a[Q0]
    if kind == ZAJAC:
        beta = a[BETA]
        q = (sigma + beta * q0 - beta * sigma * q0) / (beta + sigma - beta * sigma)
        return q, q
    rs = (rho(l_ce / l_opt, a) * sigma) ** a[NU_HATZE] if sigma > 0.0 else 0.0
    q = (q0 + rs) / (1.0 + rs)
    if kind == HATZE_GAMMA:
        return sigma, q
    return (q - q0) ** (1.0 / a[NU_HATZE]), q


@njit(cache=True, error_model="numpy")
def equilibrium_residual(l_ce, l_mtc, sigma, p, kind, a):
    """Φ(l_CE) = F_SEE - F_PEE - F_max q*(l_CE, σ) F_isom (Eq 2.13); v_CE = 0 iff Φ = 0."""
    if kind != ZAJAC and l_ce / p[L_OPT] >= a[L_RHO]:
        return -np.inf
    _, q = steady_activation(sigma, l_ce, p[L_OPT], kind, a)
    r = force_law_full(l_ce, l_mtc, 0.0, q, p)
    return r[FL_F_SEE] - r[FL_F_PEE] - p[F_MAX] * q * r[FL_F_ISOM]


@njit(cache=True, error_model="numpy")
def equilibrium_residuals(l_ce, l_mtc, sigma, p, kind, a, out):
    """Φ at an array of CE lengths."""
    for i in range(l_ce.shape[0]):
        out[i] = equilibrium_residual(l_ce[i], l_mtc, sigma, p, kind, a)


@njit(cache=True, error_model="numpy")
def _brent_equilibrium(lo, hi, f_lo, f_hi, l_mtc, sigma, p, kind, a, xtol):
    """Brent's method for Φ(l_CE) = 0 on a bracket [lo, hi] with f_lo·f_hi < 0."""
    xa, xb = lo, hi
    fa, fb = f_lo, f_hi
    xc, fc = xa, fa
    d = e = xb - xa
    for _ in range(200):
        if fb * fc > 0.0:
            xc, fc = xa, fa
            d = e = xb - xa
        if abs(fc) < abs(fb):
            xa, xb, xc = xb, xc, xb
            fa, fb, fc = fb, fc, fb
        tol = 2.0 * 2.220446049250313e-16 * abs(xb) + 0.5 * xtol
        m = 0.5 * (xc - xb)
        if abs(m) <= tol or fb == 0.0:
            return xb
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if xa == xc:
                pp = 2.0 * m * s
                qq = 1.0 - s
            else:
                qa = fa / fc
                r = fb / fc
                pp = s * (2.0 * m * qa * (qa - r) - (xb - xa) * (r - 1.0))
                qq = (qa - 1.0) * (r - 1.0) * (s - 1.0)
            if pp > 0.0:
                qq = -qq
            else:
                pp = -pp
            if 2.0 * pp < min(3.0 * m * qq - abs(tol * qq), abs(e * qq)):
                e = d
                d = pp / qq
            else:
                d = m
                e = m
        else:
            d = m
            e = m
        xa, fa = xb, fb
        if abs(d) > tol:
            xb += d
        else:
            xb += tol if m > 0.0 else -tol
        fb = equilibrium_residual(xb, l_mtc, sigma, p, kind, a)
    return xb


@njit(cache=True, error_model="numpy")
def equilibrium_roots(grid, l_mtc, sigma, p, kind, a, xtol, roots, stable):
    """All roots of Φ bracketed by sign changes on ``grid``; returns their number.

    ``roots``/``stable`` receive the roots (ascending) and whether Φ falls through them.
    """
    n = grid.shape[0]
    phi = np.empty(n)
    for i in range(n):
        phi[i] = equilibrium_residual(grid[i], l_mtc, sigma, p, kind, a)
    count = 0
    i_prev = -1
    for i in range(n):
        if phi[i] == 0.0:
            continue
        if i_prev >= 0 and (phi[i_prev] > 0.0) != (phi[i] > 0.0):
            if count < roots.shape[0]:
                roots[count] = _brent_equilibrium(
                    grid[i_prev], grid[i], phi[i_prev], phi[i], l_mtc, sigma, p, kind, a, xtol
                )
                stable[count] = phi[i_prev] > 0.0
            count += 1
        i_prev = i
    return count


@njit(cache=True, error_model="numpy")
def residuals_monotone(grid, l_mtc, sigma, p, kind, a):
    """Whether Φ is strictly decreasing on the samples (then its root is unique there)."""
    prev = equilibrium_residual(grid[0], l_mtc, sigma, p, kind, a)
    for i in range(1, grid.shape[0]):
        cur = equilibrium_residual(grid[i], l_mtc, sigma, p, kind, a)
        if not cur < prev:
            return False
        prev = cur
    return True
