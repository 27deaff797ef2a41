"""Right-hand sides of the coupled activation-contraction dynamics and their Jacobians.

State vector (all contraction modes): ``y = (a, l_CE, l_MTC, v_MTC)`` where ``a`` is the
integrated activation variable (q for Zajac, u = (q-q0)^(1/ν) for Hatze's compact form, γ
for Hatze's gamma form; see :mod:`hillmj.kernels`), and the
MTC kinematics depend on the *phase* of the experiment:

=================  ==========================================================================
phase              MTC equations
=================  ==========================================================================
``CLAMPED``        dl_MTC/dt = 0, v_MTC = 0 (isometric; stop or table engaged)
``PRESCRIBED``     dl_MTC/dt = v_p (servo ramp at constant velocity)
``PATH``           dl_MTC/dt = v(t) of a given length trajectory l_MTC(t) (a recorded length)
``ISOTONIC``       F_MTC = F_ext; dl_MTC/dt from the inverted Hill law (index-1 form, MODEL.md §1.10)
``INERTIAL``       dl_MTC/dt = v_MTC, dv_MTC/dt = g - F_MTC/mass (hanging or lifted mass)
=================  ==========================================================================

``aux = (F_ext, mass, g, v_p)`` carries the phase constants; for ``PATH`` it continues with
the trajectory as piecewise cubic Hermite pieces (:func:`pack_path`, :func:`path_at`). Every
right-hand side takes the time t, which only ``PATH`` uses.

The Jacobian kernel returns derivatives with respect to the combined vector
``w = (a, l_CE, l_MTC, v_MTC, σ, MTC parameters (19), activation parameters (5))``; the
activation parameter slots are ``(q0, τ, β, -, -)`` for Zajac and ``(q0, ℓ_ρ, ρ_c, m, ν)`` for
Hatze, i.e. the order of :attr:`hillmj.params.Muscle.parameter_names`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from . import kernels as K
from .params import Muscle

__all__ = [
    "CLAMPED",
    "PRESCRIBED",
    "PATH",
    "ISOTONIC",
    "INERTIAL",
    "PHASE_NAMES",
    "Model",
    "Jacobian",
    "phase_rhs",
    "phase_jacobian",
    "isotonic_velocities",
    "pack_path",
    "path_at",
]

CLAMPED, PRESCRIBED, ISOTONIC, INERTIAL, PATH = 0, 1, 2, 3, 4
PHASE_NAMES = ("clamped", "prescribed", "isotonic", "inertial", "path")

AUX_F_EXT, AUX_MASS, AUX_G, AUX_V_P = 0, 1, 2, 3
N_AUX = 4
AUX_PATH_N = N_AUX  # number of Hermite pieces of a PATH trajectory; the knots and pieces follow


def pack_path(aux: np.ndarray, t: np.ndarray, l_mtc: np.ndarray, v_mtc: np.ndarray) -> np.ndarray:
    """``aux`` followed by the cubic Hermite interpolant of (t_k, l_k, v_k): n pieces, the n+1
    knots, then per piece (l_k, v_k, c2_k, c3_k) with l(t) = l_k + v_k s + c2_k s² + c3_k s³,
    s = t - t_k. It is C1: l and dl/dt are the given samples at every knot."""
    t = np.asarray(t, dtype=float)
    l_mtc = np.asarray(l_mtc, dtype=float)
    v_mtc = np.asarray(v_mtc, dtype=float)
    h = np.diff(t)
    dl = np.diff(l_mtc)
    c2 = (3.0 * dl / h - 2.0 * v_mtc[:-1] - v_mtc[1:]) / h
    c3 = (v_mtc[:-1] + v_mtc[1:] - 2.0 * dl / h) / (h * h)
    pieces = np.column_stack([l_mtc[:-1], v_mtc[:-1], c2, c3]).ravel()
    return np.concatenate([np.asarray(aux, dtype=float)[:N_AUX], [float(h.size)], t, pieces])


@njit(cache=True, error_model="numpy")
def path_at(t, aux):
    """(l_MTC, dl_MTC/dt) of the packed trajectory at time t (constant velocity continuation
    outside its knots)."""
    n = int(aux[AUX_PATH_N])
    knots = aux[AUX_PATH_N + 1 : AUX_PATH_N + 2 + n]
    base = AUX_PATH_N + 2 + n
    if t >= knots[n]:
        # the end of the last piece
        k = n - 1
        s = knots[n] - knots[k]
        c = base + 4 * k
        l_end = aux[c] + s * (aux[c + 1] + s * (aux[c + 2] + s * aux[c + 3]))
        v_end = aux[c + 1] + s * (2.0 * aux[c + 2] + 3.0 * s * aux[c + 3])
        return l_end + v_end * (t - knots[n]), v_end
    k = np.searchsorted(knots, t, side="right") - 1
    if k < 0:
        return aux[base] + aux[base + 1] * (t - knots[0]), aux[base + 1]
    s = t - knots[k]
    c = base + 4 * k
    return (aux[c] + s * (aux[c + 1] + s * (aux[c + 2] + s * aux[c + 3])),
            aux[c + 1] + s * (2.0 * aux[c + 2] + 3.0 * s * aux[c + 3]))  # fmt: skip


# status codes of the right-hand side (branch codes 0..2 come from the force law)
ST_OK = 0
ST_HATZE_POLE = 10  # l_CE/l_CE,opt reached the pole ℓ_ρ of ρ(l_rel)
ST_ISOTONIC_INFEASIBLE = 11  # the load exceeds what the inverted Hill law can carry
ST_NONFINITE = 12
STATUS_MESSAGES = {
    ST_HATZE_POLE: "l_CE/l_CE,opt reached the pole l_rho of Hatze's length dependency rho(l_rel)",
    ST_ISOTONIC_INFEASIBLE: "the isotonic load cannot be carried at this state (inverted Hill law has no finite velocity)",
    ST_NONFINITE: "a non-finite value appeared in the right-hand side",
}

# combined variable vector w
W_A, W_L_CE, W_L_MTC, W_V_MTC, W_SIGMA = 0, 1, 2, 3, 4
W_P = 5
N_ACT_PARAMS = 5
N_W = W_P + K.N_MTC + N_ACT_PARAMS
N_STATE = 4


@njit(cache=True, error_model="numpy")
def _check_pole(l_ce, l_opt, kind, a):
    return kind != K.ZAJAC and l_ce / l_opt >= a[K.L_RHO]


@njit(cache=True, error_model="numpy")
def isotonic_velocities(l_ce, l_mtc, q, p, f_ext):
    """(v_CE, v_MTC, ok) with F_MTC = F_ext, from the inverted Hill law (MODEL.md §1.10).

    v_CE = b l_opt (1 - (q F_isom + a)/((F_ext - F_PEE)/F_max + a)) with the concentric (a, b)
    or, if that is positive, the eccentric ones; then
    v_MTC = v_CE + (F_ext - F_SEE)/(d_SE,max((1-R_SE) F_ext/F_max + R_SE)).
    """
    r = K.force_law_full(l_ce, l_mtc, 0.0, q, p)
    f_see, f_pee, f_isom = r[K.FL_F_SEE], r[K.FL_F_PEE], r[K.FL_F_ISOM]
    qf, dse = r[K.FL_QF], r[K.FL_D_SE_MAX]
    f_max = p[K.F_MAX]
    l_opt = p[K.L_OPT]
    f = (f_ext - f_pee) / f_max
    a_rel, b_rel, a_e, b_e = K.hill_constants(q, f_isom, l_ce >= l_opt, p)
    if f + a_rel <= 0.0:
        return 0.0, 0.0, False
    v = b_rel * l_opt * (1.0 - (qf + a_rel) / (f + a_rel))
    if v > 0.0 and p[K.ECC_FLAG] > 0.5:
        if f + a_e >= 0.0:
            return 0.0, 0.0, False
        v = b_e * l_opt * (1.0 - (qf + a_e) / (f + a_e))
    r_se = p[K.R_SE]
    v_mtc = v + (f_ext - f_see) / (dse * ((1.0 - r_se) * f_ext / f_max + r_se))
    return v, v_mtc, True


@njit(cache=True, error_model="numpy")
def mtc_velocity(phase, t, y, q, p, aux):
    """(v_MTC, ok): the MTC velocity the phase imposes at time t and state y."""
    if phase == CLAMPED:
        return 0.0, True
    if phase == PRESCRIBED:
        return aux[AUX_V_P], True
    if phase == PATH:
        return path_at(t, aux)[1], True
    if phase == INERTIAL:
        return y[3], True
    v, v_mtc, ok = isotonic_velocities(y[1], y[2], q, p, aux[AUX_F_EXT])
    return v_mtc, ok


@njit(cache=True, error_model="numpy")
def phase_rhs(phase, t, y, sigma, p, kind, a, aux, dy):
    """Fill dy = dy/dt at time t for the phase; return a status (0 ok, force-law branch, or error >= 10).

    The return value is the force-law branch code (0, 1, 2) when all is well.
    """
    l_opt = p[K.L_OPT]
    l_ce = y[1]
    if _check_pole(l_ce, l_opt, kind, a):
        return ST_HATZE_POLE
    q = K.activity(y[0], l_ce, l_opt, kind, a)
    dy[0] = K.activation_rate(y[0], sigma, l_ce, l_opt, kind, a)
    if phase == ISOTONIC:
        v, v_mtc, ok = isotonic_velocities(l_ce, y[2], q, p, aux[AUX_F_EXT])
        if not ok:
            return ST_ISOTONIC_INFEASIBLE
        dy[1] = v
        dy[2] = v_mtc
        dy[3] = 0.0
        branch = K.BRANCH_ECCENTRIC if v > 0.0 else K.BRANCH_CONCENTRIC
    else:
        v_mtc, _ = mtc_velocity(phase, t, y, q, p, aux)
        r = K.force_law(l_ce, y[2], v_mtc, q, p)
        dy[1] = r[1]
        branch = r[7]
        if phase == INERTIAL:
            dy[2] = y[3]
            dy[3] = aux[AUX_G] - r[0] / aux[AUX_MASS]
        else:
            dy[2] = v_mtc
            dy[3] = 0.0
    for i in range(4):
        if not np.isfinite(dy[i]):
            return ST_NONFINITE
    return branch


@njit(cache=True, error_model="numpy")
def phase_jacobian(phase, t, y, sigma, p, kind, a, aux, dy, jac, out):
    """Right-hand side, its Jacobian and the force-law outputs with their gradients.

    Args:
        phase, t, y, sigma, p, kind, a, aux: as :func:`phase_rhs`.
        dy: (4,) receives dy/dt.
        jac: (4, N_W) receives d(dy/dt)/dw.
        out: (K.N_FORCE_OUT + 1, N_W + 1): row i < 7 holds the force-law output i in column 0
            and its gradient d/dw in columns 1.. ; the last row holds q and dq/dw.

    Returns:
        status as :func:`phase_rhs`.
    """
    status = phase_rhs(phase, t, y, sigma, p, kind, a, aux, dy)
    if status >= 10:
        return status
    l_opt = p[K.L_OPT]
    l_ce = y[1]
    # activation: rate and q with gradients wrt (state, sigma, l_ce, l_opt, act params)
    g_rate = np.zeros(K.N_ACT_IN)
    g_q = np.zeros(K.N_ACT_IN)
    rate, q = K.activation_gradient(y[0], sigma, l_ce, l_opt, kind, a, g_rate, g_q)
    dq = _act_to_w(g_q)
    drate = _act_to_w(g_rate)
    # force law at the phase's v_MTC
    v_mtc, _ = mtc_velocity(phase, t, y, q, p, aux)
    vals = np.empty(K.N_FORCE_OUT)
    gf = np.empty((K.N_FORCE_OUT, K.N_FORCE_IN))
    K.force_law_gradient(l_ce, y[2], v_mtc, q, p, vals, gf)
    dforce = np.zeros((K.N_FORCE_OUT, N_W))
    for i in range(K.N_FORCE_OUT):
        for j in range(N_W):
            dforce[i, j] = gf[i, K.IN_Q] * dq[j]
        dforce[i, W_L_CE] += gf[i, K.IN_L_CE]
        dforce[i, W_L_MTC] += gf[i, K.IN_L_MTC]
        for k in range(K.N_MTC):
            dforce[i, W_P + k] += gf[i, 4 + k]
        if phase == INERTIAL:
            dforce[i, W_V_MTC] += gf[i, K.IN_V_MTC]
    if phase == ISOTONIC:
        # F_MTC(l_CE, l_MTC, v_MTC, q) = F_ext defines v_MTC; implicit function theorem
        dfdv = gf[K.OUT_F_MTC, K.IN_V_MTC]
        dvm = -dforce[K.OUT_F_MTC, :] / dfdv
        for i in range(K.N_FORCE_OUT):
            dforce[i, :] += gf[i, K.IN_V_MTC] * dvm
    jac[:, :] = 0.0
    jac[0, :] = drate
    jac[1, :] = dforce[K.OUT_V_CE, :]
    if phase == INERTIAL:
        jac[2, W_V_MTC] = 1.0
        jac[3, :] = -dforce[K.OUT_F_MTC, :] / aux[AUX_MASS]
    elif phase == ISOTONIC:
        jac[2, :] = dvm
    for i in range(K.N_FORCE_OUT):
        out[i, 0] = vals[i]
        out[i, 1:] = dforce[i, :]
    out[K.N_FORCE_OUT, 0] = q
    out[K.N_FORCE_OUT, 1:] = dq
    return status


@njit(cache=True, error_model="numpy")
def _act_to_w(g):
    """Map an activation gradient (state, σ, l_CE, l_CE,opt, act params) onto w."""
    w = np.zeros(N_W)
    w[W_A] = g[K.IN_ACT_STATE]
    w[W_SIGMA] = g[K.IN_ACT_SIGMA]
    w[W_L_CE] = g[K.IN_ACT_L_CE]
    w[W_P + K.L_OPT] = g[K.IN_ACT_L_OPT]
    for k in range(N_ACT_PARAMS):
        w[W_P + K.N_MTC + k] = g[4 + k]
    return w


# ------------------------------------------------------------------------------------------
# Python-facing model object


@dataclass(frozen=True)
class Jacobian:
    """Derivatives of the right-hand side and of F_MTC at one state.

    Attributes:
        rhs: dy/dt, shape (4,).
        states: d(dy/dt)/dy, shape (4, 4), columns (a, l_CE, l_MTC, v_MTC).
        control: d(dy/dt)/dσ, shape (4,).
        params: d(dy/dt)/dλ, shape (4, n_params), columns :attr:`parameter_names`.
        f_mtc: F_MTC.
        f_mtc_states, f_mtc_control, f_mtc_params: gradients of F_MTC.
        q: activity and ``q_states``: dq/dy (differs from (1,0,0,0) for Hatze's gamma form).
        parameter_names: names of the parameter columns.
    """

    rhs: np.ndarray
    states: np.ndarray
    control: np.ndarray
    params: np.ndarray
    f_mtc: float
    f_mtc_states: np.ndarray
    f_mtc_control: float
    f_mtc_params: np.ndarray
    q: float
    q_states: np.ndarray
    parameter_names: tuple[str, ...]


class Model:
    """A muscle packed for the compiled kernels, with Python helpers for RHS and Jacobians.

    Example:
        >>> m = Model(load_muscle("piglet_soleus"))
        >>> jac = m.jacobian([0.5, 0.014, 0.0615, 0.0], sigma=1.0)
    """

    def __init__(self, muscle: Muscle):
        self.muscle = muscle
        self.p, self.kind, self.a = K.pack(muscle)
        self.parameter_names = muscle.parameter_names
        self._n_params = len(self.parameter_names)

    def aux(self, f_ext: float = 0.0, mass: float = 1.0, g: float = 9.81, v_p: float = 0.0) -> np.ndarray:
        """The phase constants array (F_ext [N], mass [kg], g [m/s^2], v_p [m/s])."""
        return np.array([f_ext, mass, g, v_p], dtype=float)

    def rhs(self, y, sigma: float, phase: int = CLAMPED, aux: np.ndarray | None = None, t: float = 0.0) -> np.ndarray:
        """dy/dt at state y for stimulation sigma (at time t, which only the PATH phase uses)."""
        dy = np.empty(N_STATE)
        status = phase_rhs(phase, float(t), np.asarray(y, float), float(sigma), self.p, self.kind, self.a,
                           self.aux() if aux is None else aux, dy)  # fmt: skip
        if status >= 10:
            raise FloatingPointError(STATUS_MESSAGES[status] + f" at y = {list(y)}")
        return dy

    def jacobian(
        self, y, sigma: float, phase: int = CLAMPED, aux: np.ndarray | None = None, t: float = 0.0
    ) -> Jacobian:
        """Analytic Jacobian of the right-hand side and F_MTC at state y (and time t, for PATH)."""
        dy = np.empty(N_STATE)
        jac = np.empty((N_STATE, N_W))
        out = np.empty((K.N_FORCE_OUT + 1, N_W + 1))
        status = phase_jacobian(phase, float(t), np.asarray(y, float), float(sigma), self.p, self.kind, self.a,
                                self.aux() if aux is None else aux, dy, jac, out)  # fmt: skip
        if status >= 10:
            raise FloatingPointError(STATUS_MESSAGES[status] + f" at y = {list(y)}")
        n = self._n_params
        sl = slice(W_P, W_P + n)
        f = out[K.OUT_F_MTC]
        qrow = out[K.N_FORCE_OUT]
        return Jacobian(
            rhs=dy,
            states=jac[:, :N_STATE].copy(),
            control=jac[:, W_SIGMA].copy(),
            params=jac[:, sl].copy(),
            f_mtc=float(f[0]),
            f_mtc_states=f[1 : 1 + N_STATE].copy(),
            f_mtc_control=float(f[1 + W_SIGMA]),
            f_mtc_params=f[1 + W_P : 1 + W_P + n].copy(),
            q=float(qrow[0]),
            q_states=qrow[1 : 1 + N_STATE].copy(),
            parameter_names=self.parameter_names,
        )
