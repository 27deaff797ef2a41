"""The muscle optimal control problem of thesis Ch 7 (Eqs 7.18-7.23) and Ch 9's concentric case.

Isometric (Eq 7.18/7.19): find σ(t) ∈ [0, 1] minimising
    J = ½∫(F_MTC - F̄_MTC)² dt + α/2 ∫σ² dt
subject to the activation dynamics (Zajac Eq 2.2 or Hatze Eq 7.7, in hillmj's integrated
activation variable), the CE dynamics dl_CE/dt = f2 (Eq 7.13) at fixed l_MTC and the output
F_MTC = f3 (Eq 7.3). The state is x = (a, l_CE). It starts from the passive (σ = 0)
equilibrium at l_MTC, as Algorithm 2 does (q(0) = q0, l_CE,0 from Eq 7.3).

Concentric (Ch 9.2.2): the measured output is l_MTC(t) of a muscle lifting a mass from a table.
The state is x = (a, l_CE, l_MTC, v_MTC); while the mass rests on the table (l_MTC = l_MTC,0)
and F_MTC <= m g the MTC is clamped, otherwise d²l_MTC/dt² = g - F_MTC/m (the core's INERTIAL
phase), and a step that ends below the table (l_MTC > l_MTC,0) is projected back onto it
(inelastic landing). The phase is chosen per step at its start node: at lift-off F_MTC = m g,
so the switch is continuous.

Prescribed (a recorded length, :class:`~hillmj.protocols.Prescribed`): the output is F_MTC as
in the isometric case, the state x = (a, l_CE), and the MTC follows the protocol's smoothed
trajectory: l_MTC(t) and v_MTC(t) are evaluated at every RK4 stage time (the core's PATH
phase), whatever the grid. The objective uses (l_MTC - l̄_MTC)/ℓ_scale with ℓ_scale = 0.1 mm by
default (a length transducer's resolution), so that α = 0.1 weighs 0.1 mm of length error as it
weighs 1 N of force error.

The co-state system of Eqs 7.22/7.23 is not coded by hand: the discrete adjoint of the RK4
scheme (:mod:`hillmj.control.ocp`) is built from the core's analytic Jacobians
(:func:`hillmj.dynamics.phase_jacobian`), so every ∂f/∂q, ∂f/∂l_CE, ∂f3/∂... of Eq 7.22 is the
tested core derivative, and the reduced gradient is that of the discretised J.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import dynamics as D
from .. import kernels as K
from ..control.ocp import InvalidStateError, adjoint_sweep, rk4_sweep, tangent_sweep
from ..equilibrium import find_equilibrium
from ..params import Muscle
from ..protocols import Concentric, Isometric, Prescribed, table_phase
from .errors import EngineError

__all__ = [
    "MuscleSystem",
    "ISOMETRIC",
    "CONCENTRIC",
    "PRESCRIBED",
    "MODE_NAMES",
    "DEFAULT_LENGTH_SCALE",
    "default_output_scale",
    "experiment_mode",
    "muscle_sweep",
]

ISOMETRIC, CONCENTRIC, PRESCRIBED = 0, 1, 2
MODE_NAMES = ("isometric", "concentric", "prescribed")
OUTPUT_NAMES = ("force_N", "l_mtc_m", "force_N")
"""The tracked recording column per mode: the force, except for a concentric lift's length."""
DEFAULT_LENGTH_SCALE = 1e-4
"""ℓ_scale [m] of the concentric tracking term ½∫((l_MTC - l̄_MTC)/ℓ_scale)² dt."""


def experiment_mode(protocol) -> int:
    """ISOMETRIC, CONCENTRIC or PRESCRIBED for a reconstruction's experiment; other protocols
    raise :class:`~hillmj.reconstruction.errors.EngineError` (no forward model runs them)."""
    if isinstance(protocol, Isometric):
        return ISOMETRIC
    if isinstance(protocol, Concentric):
        return CONCENTRIC
    if isinstance(protocol, Prescribed):
        return PRESCRIBED
    raise EngineError(
        f"experiment {type(protocol).__name__} is not supported: expected hillmj.Isometric (force recording), "
        "hillmj.Concentric (MTC length recording) or hillmj.Prescribed (force recording along a recorded length)"
    )


_COLS_ISO = np.array([D.W_A, D.W_L_CE], dtype=np.int64)
_COLS_CON = np.array([D.W_A, D.W_L_CE, D.W_L_MTC, D.W_V_MTC], dtype=np.int64)


@njit(cache=True, error_model="numpy")
def _stage(mode, phase, t, x, sigma, p, kind, a, aux, l_mtc, cols, y4, dy4, jac, out, dx, A, B, with_jac):
    """One right-hand-side evaluation at time t in the reduced state x; with Jacobians if
    ``with_jac``.

    ``out[OUT_F_MTC, 0]`` receives F_MTC either way (its gradient only with Jacobians).
    """
    n = x.shape[0]
    if mode == ISOMETRIC:
        y4[0], y4[1], y4[2], y4[3] = x[0], x[1], l_mtc, 0.0
    elif mode == PRESCRIBED:
        l_path, v_path = D.path_at(t, aux)
        y4[0], y4[1], y4[2], y4[3] = x[0], x[1], l_path, v_path
    else:
        for j in range(4):
            y4[j] = x[j]
    if with_jac:
        st = D.phase_jacobian(phase, t, y4, sigma, p, kind, a, aux, dy4, jac, out)
    else:
        st = D.phase_rhs(phase, t, y4, sigma, p, kind, a, aux, dy4)
        if st < 10:
            q = K.activity(y4[0], y4[1], p[K.L_OPT], kind, a)
            v_mtc = y4[3] if phase == D.INERTIAL or phase == D.PATH else 0.0
            out[K.OUT_F_MTC, 0] = K.force_law(y4[1], y4[2], v_mtc, q, p)[0]
    if st >= 10:
        return st
    for r in range(n):
        dx[r] = dy4[r]
        if with_jac:
            for c in range(n):
                A[r, c] = jac[r, cols[c]]
            B[r, 0] = jac[r, D.W_SIGMA]
    return st


@njit(cache=True, error_model="numpy")
def _output(mode, x, out, cols, y, C, D_, with_jac):
    """Output at a node from a stage-1 evaluation: F_MTC (isometric, prescribed) or l_MTC
    (concentric)."""
    n = x.shape[0]
    D_[0, 0] = 0.0
    if mode != CONCENTRIC:
        y[0] = out[K.OUT_F_MTC, 0]
        for c in range(n):
            C[0, c] = out[K.OUT_F_MTC, 1 + cols[c]] if with_jac else 0.0
    else:
        y[0] = x[2]
        for c in range(n):
            C[0, c] = 1.0 if c == 2 else 0.0


# The sweep's callbacks are inlined into muscle_sweep (which is cached): compiled separately,
# every call crossed a function boundary with the 17-element theta tuple, and the sweep ran
# 15-20 % slower than the hand-written one of dfbe0ea; inlined, within a few per cent.
@njit(inline="always")
def _node(t, x, u, theta, y, C, D_):
    """The sweep's output at a node, from the node's first-stage evaluation (kept in
    ``theta`` for :func:`_first_stage`): the phase of the step starting here is chosen by the
    Concentric protocol's table rule (the isometric MTC is always clamped), and F_MTC stored."""
    mode, node, p, kind, a, aux, l_mtc, cols, with_jac, y4, dy4, jac, out, dx0, A0, B0, F = theta
    i = node[0]
    node[0] += 1
    phase = D.PATH if mode == PRESCRIBED else D.CLAMPED
    st = _stage(mode, phase, t, x, u[0], p, kind, a, aux, l_mtc, cols, y4, dy4, jac, out, dx0, A0, B0, with_jac)
    if st >= 10:
        return st
    if mode == CONCENTRIC:
        phase = table_phase(x[2], x[3], out[K.OUT_F_MTC, 0], l_mtc, aux[D.AUX_MASS] * aux[D.AUX_G])
        if phase == D.INERTIAL:
            st = _stage(mode, phase, t, x, u[0], p, kind, a, aux, l_mtc, cols, y4, dy4, jac, out, dx0, A0, B0, with_jac)
            if st >= 10:
                return st
    node[1] = phase
    F[i] = out[K.OUT_F_MTC, 0]
    _output(mode, x, out, cols, y, C, D_, with_jac)
    return st


@njit(inline="always")
def _first_stage(t, x, u, theta, dx, A, B):
    """The first stage of the step from this node: evaluated by :func:`_node` already."""
    dx0, A0, B0 = theta[13], theta[14], theta[15]
    dx[:] = dx0
    A[:, :] = A0
    B[:, :] = B0
    return 0


@njit(inline="always")
def _later_stage(t, x, u, theta, dx, A, B):
    """Stages 2-4 of a step, in the phase chosen at its start node."""
    mode, node, p, kind, a, aux, l_mtc, cols, with_jac, y4, dy4, jac, out = theta[:13]
    return _stage(mode, node[1], t, x, u[0], p, kind, a, aux, l_mtc, cols, y4, dy4, jac, out, dx, A, B, with_jac)


@njit(inline="always")
def _land(x, theta, P):
    """Π: a lifted mass that would end a step below the table lands on it inelastically
    (l_MTC, v_MTC) = (l_MTC,0, 0), as the Concentric protocol's touchdown; identity otherwise."""
    mode, l_mtc = theta[0], theta[6]
    n = x.shape[0]
    for r in range(n):
        for c in range(n):
            P[r, c] = 1.0 if r == c else 0.0
    if mode == CONCENTRIC and x[2] > l_mtc:
        x[2] = l_mtc
        x[3] = 0.0
        P[2, 2] = 0.0
        P[3, 3] = 0.0


@njit(cache=True, error_model="numpy")
def muscle_sweep(mode, p, kind, a, aux, l_mtc, t, x0, U, X, Y, F, PHI, GA, GB, OC, OD, with_jac, along=False):
    """The RK4 forward sweep (:func:`hillmj.control.ocp.rk4_sweep`) of the muscle OCP, storing
    the condensed step Jacobians (the layout of :class:`hillmj.control.ocp.RK4System`). F
    receives F_MTC at the nodes. Returns (status, step).

    With ``along`` the states X are given (another model's trajectory, e.g. a MuJoCo rig's) and
    left unchanged: every step is taken and linearised from X[i] instead of from the previous
    step's result, and x0 is ignored.
    """
    n = x0.shape[0]
    cols = _COLS_CON if mode == CONCENTRIC else _COLS_ISO
    node = np.zeros(2, dtype=np.int64)  # the next node's index, the current step's phase
    work = (np.empty(4), np.empty(4), np.empty((4, D.N_W)), np.empty((K.N_FORCE_OUT + 1, D.N_W + 1)))
    first = (np.empty(n), np.empty((n, n)), np.empty((n, 1)))
    theta = (mode, node, p, kind, a, aux, l_mtc, cols, with_jac) + work + first + (F,)
    return rk4_sweep(_first_stage, _later_stage, _node, _land, theta, t, x0, U, X, Y, PHI, GA, GB, OC, OD,
                     with_jac, along)  # fmt: skip


class MuscleSystem:
    """The discretised muscle OCP (RK4 on the recording grid) with its discrete adjoint.

    Same interface as :class:`hillmj.control.ocp.RK4System` (``t``, ``n_controls``,
    ``n_outputs``, ``simulate``, ``linearise``, ``adjoint``), so it plugs into
    :class:`~hillmj.control.ocp.TrackingProblem`.

    Args:
        muscle: the muscle.
        protocol: :class:`~hillmj.protocols.Isometric` (output F_MTC [N]),
            :class:`~hillmj.protocols.Concentric` (output l_MTC [m]) or
            :class:`~hillmj.protocols.Prescribed` (output F_MTC [N]); only its MTC length (and
            mass, g, or length trajectory) are used, the stimulation is the control.
        t: the time grid [s] (the recording's), strictly increasing.
    """

    def __init__(self, muscle: Muscle, protocol: Isometric | Concentric | Prescribed, t):
        self.muscle = muscle
        self.protocol = protocol
        self.t = np.ascontiguousarray(t, dtype=float)
        if self.t.ndim != 1 or self.t.shape[0] < 2 or np.any(np.diff(self.t) <= 0):
            raise ValueError("MuscleSystem: t must be a strictly increasing grid of at least 2 times [s]")
        self.mode = experiment_mode(protocol)
        self.p, self.kind, self.a = K.pack(muscle)
        self.aux = np.ascontiguousarray(protocol.aux(muscle), dtype=float)
        self.l_mtc = float(protocol.initial_length(muscle))
        eq = find_equilibrium(muscle, self.l_mtc, 0.0)
        protocol.check_start(muscle, eq.f_mtc)
        self.equilibrium = eq
        y = eq.state
        self.x0 = np.ascontiguousarray(y if self.mode == CONCENTRIC else y[:2], dtype=float)
        self.n_controls = 1
        self.n_outputs = 1
        self.output_name = OUTPUT_NAMES[self.mode]
        self.state_names = ("activation_state", "l_ce_m") + (
            ("l_mtc_m", "v_mtc_m_per_s") if self.mode == CONCENTRIC else ()
        )

    @property
    def n_states(self) -> int:
        return int(self.x0.shape[0])

    def _run(self, U, with_jac: bool, X_along=None):
        U = np.asarray(U, dtype=float)
        if U.ndim == 1:
            U = U[:, None]
        N1 = self.t.shape[0]
        if U.shape != (N1, 1):
            raise ValueError(f"stimulation has shape {U.shape}, expected ({N1},) or ({N1}, 1)")
        U = np.ascontiguousarray(U)
        n = self.n_states
        nj = N1 - 1 if with_jac else 0
        if X_along is None:
            X = np.empty((N1, n))
        else:
            X = np.array(X_along, dtype=float, order="C")
            if X.shape != (N1, n) or not np.all(np.isfinite(X)):
                raise ValueError(f"states to linearise along must be {N1} x {n} finite numbers, got shape {X.shape}")
        Y = np.empty((N1, 1))
        F = np.empty(N1)
        PHI = np.empty((nj, n, n))
        GA = np.empty((nj, n, 1))
        GB = np.empty((nj, n, 1))
        OC = np.empty((N1, 1, n))
        OD = np.empty((N1, 1, 1))
        st, i = muscle_sweep(self.mode, self.p, self.kind, self.a, self.aux, self.l_mtc, self.t, self.x0, U,
                             X, Y, F, PHI, GA, GB, OC, OD, with_jac, X_along is not None)  # fmt: skip
        if st >= 10:
            msg = D.STATUS_MESSAGES.get(st, f"status {st}")
            raise InvalidStateError(f"muscle forward model failed in step {i} (t = {self.t[i]:.6g} s): {msg}")
        return X, Y, F, PHI, GA, GB, OC, OD

    def simulate(self, U) -> tuple[np.ndarray, np.ndarray]:
        """States X (N+1, n) and output Y (N+1, 1) for stimulation samples U."""
        X, Y, *_ = self._run(U, False)
        return X, Y

    def forces(self, U) -> np.ndarray:
        """F_MTC on the grid for stimulation samples U [N]."""
        return self._run(U, False)[2]

    def linearise(self, U):
        X, Y, F, PHI, GA, GB, OC, OD = self._run(U, True)
        return X, Y, PHI, GA, GB, OC, OD

    def linearise_along(self, U, X):
        """The sweep buffers of :meth:`linearise` along given states X (N+1, n) instead of this
        model's own trajectory.

        Φ_i, Γ_a,i, Γ_b,i are the Jacobians of one RK4 step of this model started at X[i] with
        σ_i, σ_i+1, and C_i that of its output at X[i] (the concentric phase of step i is
        chosen at X[i] as in :meth:`simulate`: on the table if l_MTC >= l_MTC,0 and v_MTC = 0
        and F_MTC <= m g). The returned Y is this model's output at X. Used to optimise through
        another model of the same muscle (:class:`hillmj.reconstruction.mujoco_engine.MujocoSystem`).
        """
        X, Y, F, PHI, GA, GB, OC, OD = self._run(U, True, X_along=X)
        return X, Y, PHI, GA, GB, OC, OD

    def adjoint(self, bufs, dJ_dY):
        X, Y, PHI, GA, GB, OC, OD = bufs
        G = np.empty((self.t.shape[0], 1))
        P = np.empty_like(X)
        adjoint_sweep(PHI, GA, GB, OC, OD, np.ascontiguousarray(dJ_dY, dtype=float), G, P)
        return G, P

    def tangent(self, bufs, dU):
        X, Y, PHI, GA, GB, OC, OD = bufs
        dY = np.empty((self.t.shape[0], 1))
        tangent_sweep(PHI, GA, GB, OC, OD, np.ascontiguousarray(dU, dtype=float).reshape(-1, 1), dY)
        return dY

    def activity(self, X: np.ndarray) -> np.ndarray:
        """q along states X (from the integrated activation variable)."""
        l_opt = self.p[K.L_OPT]
        return np.array([K.activity(float(x[0]), float(x[1]), l_opt, self.kind, self.a) for x in X])

    def __repr__(self) -> str:
        mode = MODE_NAMES[self.mode]
        return f"MuscleSystem({mode}, l_mtc={self.l_mtc:.6g} m, {self.t.shape[0]} nodes)"


def default_output_scale(mode: int) -> float:
    """Scale of the tracked output: 1 N for forces, ℓ_scale = 0.1 mm for lengths."""
    return DEFAULT_LENGTH_SCALE if mode == CONCENTRIC else 1.0
