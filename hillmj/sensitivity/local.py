"""Local sensitivities of the MTC model along a contraction experiment (thesis Eqs 3.9-3.14, 4.3-4.5).

Forward sensitivities S = dy/dλ of the states y = (a, l_CE, l_MTC, v_MTC) obey (Eq 3.9)

    dS/dt = J_y S + J_λ,

with J_y, J_λ the analytic Jacobians of :func:`hillmj.dynamics.phase_jacobian`; the output
sensitivities follow from Eq 4.5, dF/dλ = ∂F/∂y·S + ∂F/∂λ (the same for q and the other
force-law outputs). The augmented system (4 + 4·n_λ equations) is integrated by a compiled
Dormand-Prince 5(4) with the tableau and continuous extension of :mod:`hillmj.integrate`,
error control on the states *and* the sensitivities, the stimulation switches as
breakpoints, and every step across the concentric/eccentric kink of F_CE(v) (a jump of J_y)
retried so that it ends just past the located kink.

Across the experiment's phase changes:

* stimulation switches and scheduled phase changes (release, ramp) happen at fixed times:
  S⁺ = Δ_y S⁻, where Δ is the protocol's reset map (e.g. v_MTC := 0) and Δ_y its Jacobian;
* state events (the force reaches the load, lift-off, touchdown) at t_e(λ) with event
  function g: dt_e/dλ = -(g_y S⁻ + g_λ)/(g_y f⁻), and the jump condition
  S⁺ = Δ_y S⁻ + (Δ_y f⁻ - f⁺)·dt_e/dλ.

Initial state: the protocol's electro-mechanical equilibrium depends on the parameters
(MODEL.md §3 item 3, §4H). With ``initial="equilibrium"`` (default) its sensitivity is
recomputed by the implicit function theorem on the rest conditions da/dt = 0, dl_CE/dt = 0:
[∂f/∂(a, l_CE)]·S0 = -∂f/∂λ (at v_CE = 0 both branches of the force law give the same S0
because both are proportional to Φ of Eq 2.13). ``initial="fixed"`` holds the physical initial
state (the literal S(0) = 0 of Eq 3.9; MODEL.md §4H shows that static entries then explode,
which is why the thesis' values need the recomputed equilibrium). Initial conditions themselves can be parameters (Eq 3.12): ``"q_init"`` and
``"l_ce_init"`` start with a unit sensitivity (only with a fixed initial state).

:func:`finite_difference_sensitivities` computes the same quantities by central differences
of any simulator (the reference model by default); it is the verification of the forward
sensitivities and the route by which other engines (e.g. a MuJoCo rig, whose transducer force
is all one sees) are compared with the reference.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from numba import njit

from .. import dynamics as D
from .. import integrate as I
from .. import kernels as K
from ..equilibrium import find_equilibrium
from ..params import Muscle
from ..protocols import Protocol, make_protocol
from ..simulate import ProtocolRun, SimulationResult, SolverStats, SolverStatus, output_grid, simulate
from ..stimulation import Stimulation

__all__ = [
    "LocalSensitivity",
    "OUTPUT_NAMES",
    "INITIAL_CONDITION_NAMES",
    "forward_sensitivities",
    "finite_difference_sensitivities",
    "second_order_sensitivities",
    "resolve_parameters",
    "Simulator",
]

OUTPUT_NAMES = ("q", "l_CE", "l_MTC", "v_MTC", "F_MTC", "v_CE", "F_SEE", "F_PEE", "F_CE", "F_SDE")
"""Quantities whose sensitivities are reported (states first, then force-law outputs)."""

INITIAL_CONDITION_NAMES = ("q_init", "l_ce_init")
"""Initial conditions usable as parameters (Eq 3.12): activity q(t0) and CE length l_CE(t0)."""

# force-law output rows of phase_jacobian's ``out`` array, in OUTPUT_NAMES order after the states
_FORCE_ROWS = (K.OUT_F_MTC, K.OUT_V_CE, K.OUT_F_SEE, K.OUT_F_PEE, K.OUT_F_CE, K.OUT_F_SDE)
_Q_ROW = K.N_FORCE_OUT
_FORCE_ROWS_C = np.array(_FORCE_ROWS, dtype=np.int64)

# a parameter column index < 0 marks an initial-condition parameter (no inhomogeneous term)
_NO_COLUMN = -1


@njit(cache=True, error_model="numpy")
def _augmented_rhs(phase, t, z, sigma, p, kind, a, aux, cols, dz, dy, jac, out):
    """dz/dt of z = (y, S) with S[k, j] = dy_k/dλ_j stored row-major after the 4 states."""
    status = D.phase_jacobian(phase, t, z, sigma, p, kind, a, aux, dy, jac, out)
    if status >= 10:
        return status
    n_s = cols.shape[0]
    for k in range(4):
        dz[k] = dy[k]
    for k in range(4):
        for j in range(n_s):
            s = jac[k, cols[j]] if cols[j] >= 0 else 0.0
            for m in range(4):
                s += jac[k, m] * z[4 + m * n_s + j]
            dz[4 + k * n_s + j] = s
    return status


@njit(inline="always")
def _sensitivity_rhs(phase, t, z, sigma, p, kind, a, work, dz):
    aux, cols, dy, jac, out = work
    return _augmented_rhs(phase, t, z, sigma, p, kind, a, aux, cols, dz, dy, jac, out)


@njit(cache=True, error_model="numpy")
def _sensitivity_segment(
    phase, t0, t1, z0, h, sig_kind, sig_t, sig_v, p, kind, a, aux, cols,
    ev_kind, ev_level, t_out, i_out, z_out, rtol, atol, h_max, max_steps, stats,
):  # fmt: skip
    """Advance the augmented state z = (y, S) from t0 towards t1 within one phase: the core's
    Dormand-Prince segment (:func:`hillmj.integrate.dopri5_segment`) with the sensitivity
    equations as right-hand side, error control on all of z.

    Returns:
        (status, t_stop, z_stop, i_out_next, h_next, rhs_status)
    """
    work = (aux, cols, np.empty(4), np.empty((4, D.N_W)), np.empty((K.N_FORCE_OUT + 1, D.N_W + 1)))
    return I.dopri5_segment(
        _sensitivity_rhs, work, phase, t0, t1, z0, h, sig_kind, sig_t, sig_v, p, kind, a, aux,
        ev_kind, ev_level, t_out, i_out, z_out, rtol, atol, h_max, max_steps, stats,
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def _point(phase, t, z, sigma, p, kind, a, aux, cols, dz):
    """dz/dt and the output rows (values and d/dw) at one augmented state at time t."""
    dy = np.empty(4)
    jac = np.empty((4, D.N_W))
    out = np.empty((K.N_FORCE_OUT + 1, D.N_W + 1))
    st = _augmented_rhs(phase, t, z, sigma, p, kind, a, aux, cols, dz, dy, jac, out)
    return st, jac, out


@njit(cache=True, error_model="numpy")
def _outputs_along(phase, t, sigma, z_out, p, kind, a, aux, cols, values, sens):
    """Values (n_t, 10) and sensitivities (n_t, 10, n_s) of :data:`OUTPUT_NAMES` at stored states.

    Returns the number of samples at which the right-hand side was invalid (left as NaN).
    """
    n_s = cols.shape[0]
    dz = np.empty(z_out.shape[1])
    bad = 0
    for i in range(z_out.shape[0]):
        z = z_out[i]
        st, jac, out = _point(phase[i], t[i], z, sigma[i], p, kind, a, aux, cols, dz)
        if st >= 10:
            values[i, :] = np.nan
            sens[i, :, :] = np.nan
            bad += 1
            continue
        # q is the activity (not the integrated variable); v_MTC = dl_MTC/dt in every phase
        # (a state only while inertial), so its sensitivity is d/dt of that of l_MTC
        values[i, 0] = out[_Q_ROW, 0]
        values[i, 1] = z[1]
        values[i, 2] = z[2]
        values[i, 3] = dz[2]
        for r in range(6):
            values[i, 4 + r] = out[_FORCE_ROWS_C[r], 0]
        for j in range(n_s):
            sens[i, 1, j] = z[4 + n_s + j]
            sens[i, 2, j] = z[4 + 2 * n_s + j]
            sens[i, 3, j] = dz[4 + 2 * n_s + j]
            s = out[_Q_ROW, 1 + cols[j]] if cols[j] >= 0 else 0.0
            for m in range(4):
                s += out[_Q_ROW, 1 + m] * z[4 + m * n_s + j]
            sens[i, 0, j] = s
            for r in range(6):
                row = _FORCE_ROWS_C[r]
                s = out[row, 1 + cols[j]] if cols[j] >= 0 else 0.0
                for m in range(4):
                    s += out[row, 1 + m] * z[4 + m * n_s + j]
                sens[i, 4 + r, j] = s
    return bad


# ----------------------------------------------------------------------------------------------
# result object


@dataclass(frozen=True, eq=False)
class LocalSensitivity:
    """Sensitivities of the states and outputs of one experiment with respect to parameters.

    Attributes:
        t: sample times [s].
        parameter_names: the parameters λ_j (flat names of :class:`~hillmj.params.Muscle`, or
            :data:`INITIAL_CONDITION_NAMES`).
        parameter_values: their nominal values (the λ_j of the normalisation, Eq 3.13).
        values: output name -> values y(t) (arrays of shape (n_t,)); see :data:`OUTPUT_NAMES`.
        sensitivities: output name -> S = dy/dλ, shape (n_t, n_λ) [unit of y per unit of λ].
        method: ``"forward"`` (sensitivity equations) or ``"central_difference"``.
        initial: ``"equilibrium"`` (initial state recomputed with λ) or ``"fixed"``.
        event_times: times of the state events [s].
        event_time_sensitivities: dt_e/dλ per state event, shape (n_events, n_λ) [s per unit
            of λ] (forward method only; empty otherwise).
        trajectory: the nominal simulation (``None`` when a simulator only returns forces).
        engine: which simulator produced the numbers (``"reference"``, ``"mujoco"``, ...).
    """

    t: np.ndarray
    parameter_names: tuple[str, ...]
    parameter_values: np.ndarray
    values: Mapping[str, np.ndarray]
    sensitivities: Mapping[str, np.ndarray]
    method: str
    initial: str
    event_times: np.ndarray = field(default_factory=lambda: np.empty(0))
    event_time_sensitivities: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    trajectory: SimulationResult | None = None
    engine: str = "reference"

    def _check_output(self, output: str) -> None:
        if output not in self.sensitivities:
            raise ValueError(f"output {output!r} is not available: expected one of {', '.join(self.sensitivities)}")

    def sensitivity(self, output: str = "F_MTC", parameter: str | None = None) -> np.ndarray:
        """S = dy/dλ of ``output``: shape (n_t, n_λ), or (n_t,) for one ``parameter``."""
        self._check_output(output)
        s = self.sensitivities[output]
        if parameter is None:
            return s
        return s[:, self._index(parameter)]

    def _index(self, parameter: str) -> int:
        if parameter not in self.parameter_names:
            raise ValueError(
                f"parameter {parameter!r} was not part of this analysis: expected one of {', '.join(self.parameter_names)}"
            )
        return self.parameter_names.index(parameter)

    def normalised(self, output: str = "F_MTC", *, floor: float = 0.0) -> np.ndarray:
        """Relative sensitivity S̃ = S·λ/y(t) (Eq 3.13), shape (n_t, n_λ).

        Samples with |y(t)| <= ``floor`` are NaN: there the normalisation divides by (almost)
        zero and S̃ is unbounded (e.g. a slack SEE in a quick release, MODEL.md §4I).
        """
        self._check_output(output)
        y = self.values[output]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = self.sensitivities[output] * self.parameter_values[None, :] / y[:, None]
        s[np.abs(y) <= floor, :] = np.nan
        return s

    def linf(self, output: str = "F_MTC", *, floor: float = 0.0) -> np.ndarray:
        """max_t |S̃(t)| per parameter (the L∞ norm of Tables 5.2-5.5), shape (n_λ,)."""
        s = np.abs(self.normalised(output, floor=floor))
        if np.all(np.isnan(s)):
            return np.full(s.shape[1], np.nan)
        return np.nanmax(s, axis=0)

    def as_columns(self, output: str = "F_MTC", *, normalised: bool = True, floor: float = 0.0) -> dict:
        """CSV columns: time and one sensitivity column per parameter."""
        s = self.normalised(output, floor=floor) if normalised else self.sensitivity(output)
        cols = {"time_s": self.t, output: self.values[output]}
        prefix = "S_norm_" if normalised else "S_"
        cols.update({f"{prefix}{n}": s[:, j] for j, n in enumerate(self.parameter_names)})
        return cols


# ----------------------------------------------------------------------------------------------
# parameter handling


def resolve_parameters(muscle: Muscle, parameters: str | Sequence[str] | None) -> tuple[str, ...]:
    """Validated parameter names: ``None`` or ``"all"`` is every parameter of the muscle.

    Also accepts a group name of :data:`hillmj.params.PARAMETER_GROUPS` (``"Hatze"``, ``"SEE"``,
    ...) as an element, and the initial conditions :data:`INITIAL_CONDITION_NAMES`.

    Raises:
        ValueError: for an empty subset, an unknown or a repeated name.
    """
    from ..params import PARAMETER_GROUPS

    if parameters is None or parameters == "all":
        return muscle.parameter_names
    if isinstance(parameters, str):
        parameters = [parameters]
    names: list[str] = []
    for item in parameters:
        expanded = PARAMETER_GROUPS.get(item, (item,))
        for name in expanded:
            if name not in muscle.parameter_names and name not in INITIAL_CONDITION_NAMES:
                raise ValueError(
                    f"unknown parameter name {name!r} for a muscle with {muscle.activation_kind} activation: expected "
                    f"one of {', '.join(muscle.parameter_names + INITIAL_CONDITION_NAMES)} or a group "
                    f"({', '.join(PARAMETER_GROUPS)})"
                )
            if name in names:
                raise ValueError(f"parameter {name!r} is given twice")
            names.append(name)
    if not names:
        raise ValueError("empty parameter subset: name at least one parameter")
    return tuple(names)


def _columns(muscle: Muscle, names: tuple[str, ...]) -> np.ndarray:
    order = muscle.parameter_names
    return np.array([D.W_P + order.index(n) if n in order else _NO_COLUMN for n in names], dtype=np.int64)


def _protocol(mode, options) -> Protocol:
    if isinstance(mode, str):
        return make_protocol(mode, **options)
    if options:
        raise ValueError(f"options {sorted(options)} given together with a protocol object; set them on the protocol")
    return mode


# ----------------------------------------------------------------------------------------------
# forward sensitivities


class _SensitivityRun(ProtocolRun):
    """The core's phase/event driver (:class:`hillmj.simulate.ProtocolRun`) advancing the
    augmented state z = (y, S): the sensitivity equations between events, and the jump
    conditions of the module docstring at state events and scheduled switches."""

    def __init__(self, muscle: Muscle, protocol: Protocol, names: tuple[str, ...], *, initial: str,
                 sensitivity_error_control: bool, initial_state, **options):  # fmt: skip
        # the core's set-up: equilibrium (or the given state), tolerances, phase
        super().__init__(muscle, protocol, initial_state=initial_state, **options)
        p, kind, a, aux, phase, y0 = self.p, self.kind, self.a, self.aux, self.phase, self.y.copy()
        self.stimulation = protocol.get_stimulation()
        self.cols = cols = _columns(muscle, names)
        n_s = len(names)
        self.parameter_values = values = np.array([_nominal(muscle, n, initial_state) for n in names], dtype=float)
        # the initial state's sensitivity
        sigma0 = float(self.stimulation(self.t))
        if initial == "equilibrium":
            s0 = _equilibrium_sensitivity(phase, self.t, y0, sigma0, p, kind, a, aux, cols)
        else:
            s0 = _fixed_state_sensitivity(phase, self.t, y0, sigma0, p, kind, a, aux, cols)
        for j, n in enumerate(names):
            if n == "l_ce_init":
                s0[1, j] = 1.0
            elif n == "q_init":
                # the integrated variable is u = (q - q0)^(1/ν) for Hatze's compact form: du/dq
                dq_da = _dq_dstate(y0, p, kind, a)
                if not (np.isfinite(dq_da) and dq_da > 0):
                    raise ValueError(
                        f"the sensitivity to the initial activity q_init = {values[j]!r} is undefined: Hatze's compact "
                        "ODE is not Lipschitz at q = q0 (start above q0, e.g. q_init = 1.1 q0)"
                    )
                s0[0, j] = 1.0 / dq_da
        self.y = np.concatenate([y0, s0.ravel()])
        atol_y = self.atol
        scale = np.maximum(np.abs(values), 1e-300)
        atol_s = atol_y[:, None] / scale[None, :] if sensitivity_error_control else np.full((4, n_s), np.inf)
        self.atol = np.concatenate([atol_y, atol_s.ravel()])
        self.event_times: list[float] = []
        self.event_sensitivities: list[np.ndarray] = []
        self._last_dt = np.zeros(n_s)

    def _segment(self, t, t_next, stim_code, stim_t, stim_v, ev_kind, ev_level, t_out, i_out, y_out):
        return _sensitivity_segment(
            self.phase, t, t_next, self.y, self._h, stim_code, stim_t, stim_v, self.p, self.kind, self.a, self.aux,
            self.cols, ev_kind, ev_level, t_out, i_out, y_out, self.rtol, self.atol, self.h_max, self.max_steps,
            self.stats,
        )  # fmt: skip

    def _on_event(self, ev_kind: int, located: bool) -> None:
        # a located event at t_e(λ) moves with the parameters; one that is already true as the
        # phase starts coincides with the previous event and inherits its dt_e/dλ
        sigma = float(self.stimulation(self.t))
        args = (self.p, self.kind, self.a, self.aux, self.cols)
        dt_dl = _event_time_sensitivity(ev_kind, self.phase, self.t, self.y, sigma, *args) if located else self._last_dt
        z, phase, desc = _apply_event(self.protocol, self.phase, self.y, self.t, sigma, *args, self.l_mtc0, dt_dl)
        if located:
            self._last_dt = dt_dl
            self.event_times.append(self.t)
            self.event_sensitivities.append(dt_dl)
        self._phase_change(phase, z, desc)

    def _on_switch(self) -> None:
        # fixed time, so S⁺ = Δ_y S⁻
        t, phase, z, l_mtc0, protocol = self.t, self.phase, self.y, self.l_mtc0, self.protocol
        n_s = self.cols.shape[0]
        new_phase, y_new, desc = protocol.at_time(t, phase, z[:4].copy(), l_mtc0)
        reset = _reset_jacobian(lambda y: protocol.at_time(t, phase, y, l_mtc0)[1], z[:4])
        z = np.concatenate([y_new, (reset @ z[4:].reshape(4, n_s)).ravel()])
        if new_phase != phase or desc:
            self._phase_change(new_phase, z, desc)
        self.phase, self.y = new_phase, z


def forward_sensitivities(
    muscle: Muscle,
    mode: str | Protocol = "isometric",
    parameters: str | Sequence[str] | None = None,
    /,
    *,
    initial: str = "equilibrium",
    t_eval=None,
    dt: float = 1e-3,
    rtol: float = 1e-8,
    atol: np.ndarray | None = None,
    sensitivity_error_control: bool = True,
    max_step: float = np.inf,
    max_steps: int = 1_000_000,
    max_events: int = 200,
    initial_state=None,
    **options,
) -> LocalSensitivity:
    """First-order sensitivities of all states and outputs by the forward sensitivity equations.

    Args:
        muscle: the muscle.
        mode: a protocol object or a mode name with ``options`` as for :func:`hillmj.simulate`.
        parameters: names (see :func:`resolve_parameters`); default all parameters.
        initial: ``"equilibrium"``: the initial state is the protocol's equilibrium, recomputed
            with the parameters (its sensitivity by the implicit function theorem);
            ``"fixed"``: the physical state (q, l_CE, l_MTC, v_MTC) is held, S(0) = 0 as in
            Eq 3.9 as printed (the integrated activation variable moves with q0, ν where the
            activity map depends on them; a state at rest at q = q0 stays at rest). With
            ``initial_state`` given the state is fixed, and only ``"fixed"`` is valid.
        t_eval, dt: sample times or interval [s], as :func:`hillmj.simulate`.
        rtol: relative tolerance of the adaptive integrator.
        atol: absolute tolerances of the four states (default as :func:`hillmj.simulate`); a
            sensitivity dy_k/dλ_j gets atol_k/|λ_j|, i.e. the normalised sensitivity is
            controlled to the state's tolerance.
        sensitivity_error_control: include the sensitivities in the step-size control
            (default). If False only the states are controlled: 20 % faster, but at an
            equilibrium the states' error estimate vanishes, the step grows regardless of the
            sensitivity equations, and S loses accuracy (or, with loose tolerances, stability).
        max_step, max_steps, max_events: integrator limits.
        initial_state: (q, l_CE, l_MTC, v_MTC) instead of the equilibrium (q is the activity).

    Returns:
        :class:`LocalSensitivity` with ``method="forward"``.

    Raises:
        ValueError: for bad parameter names, an initial-condition parameter with a recomputed
            equilibrium, or invalid options.
        hillmj.SimulationError: if the integration fails.
    """
    from ..simulate import SimulationError

    wall0 = time.perf_counter()
    protocol = _protocol(mode, options)
    names = resolve_parameters(muscle, parameters)
    if initial not in ("equilibrium", "fixed"):
        raise ValueError(f"initial = {initial!r} is invalid: expected 'equilibrium' or 'fixed'")
    if initial_state is not None and initial == "equilibrium":
        raise ValueError("initial_state fixes the initial state: pass initial='fixed' together with it")
    ic = [n for n in names if n in INITIAL_CONDITION_NAMES]
    if ic and initial == "equilibrium":
        raise ValueError(
            f"initial-condition parameters {ic} need a fixed initial state (initial='fixed'): with a recomputed "
            "equilibrium the initial state is not free"
        )
    if not (np.isfinite(rtol) and 0 < rtol < 1):
        raise ValueError(f"rtol = {rtol!r} is invalid: expected a relative tolerance in (0, 1)")
    stim: Stimulation = protocol.get_stimulation()
    t_out = output_grid(protocol.t_span, t_eval, dt)
    run = _SensitivityRun(muscle, protocol, names, initial=initial, sensitivity_error_control=sensitivity_error_control,
                          rtol=rtol, atol=atol, max_step=max_step, max_steps=max_steps, max_events=max_events,
                          initial_state=initial_state)  # fmt: skip
    p, kind, a, aux, cols, n_s = run.p, run.kind, run.a, run.aux, run.cols, len(names)
    z_out, phase_out, i_out = run.sample_window(stim, t_out, phase_dtype=np.int64)
    status, message, events, stats, values = run.status, run.message, run.events, run.stats, run.parameter_values
    ev_times, ev_sens = run.event_times, run.event_sensitivities
    n_ok = i_out
    t_res = t_out[:n_ok]
    sig = np.asarray(stim(t_res), dtype=float)
    vals = np.empty((n_ok, len(OUTPUT_NAMES)))
    sens = np.empty((n_ok, len(OUTPUT_NAMES), n_s))
    _outputs_along(phase_out[:n_ok], t_res, sig, np.ascontiguousarray(z_out[:n_ok]), p, kind, a, aux, cols, vals, sens)
    trajectory = _trajectory(
        t_res, sig, z_out[:n_ok, :4], phase_out[:n_ok], vals, p, kind, a, aux, events, status, message,
        stats, time.perf_counter() - wall0, muscle, protocol,
    )  # fmt: skip
    result = LocalSensitivity(
        t=t_res,
        parameter_names=names,
        parameter_values=values,
        values=MappingProxyType({n: vals[:, i].copy() for i, n in enumerate(OUTPUT_NAMES)}),
        sensitivities=MappingProxyType({n: sens[:, i, :].copy() for i, n in enumerate(OUTPUT_NAMES)}),
        method="forward",
        initial=initial,
        event_times=np.array(ev_times),
        event_time_sensitivities=np.array(ev_sens).reshape(len(ev_sens), n_s),
        trajectory=trajectory,
    )
    if status is not SolverStatus.SUCCESS:
        raise SimulationError(f"sensitivity integration of {protocol.mode} failed: {message}", trajectory)
    return result


def _nominal(muscle: Muscle, name: str, initial_state) -> float:
    if name == "q_init":
        return float(initial_state[0]) if initial_state is not None else math.nan
    if name == "l_ce_init":
        return float(initial_state[1]) if initial_state is not None else math.nan
    return muscle.get(name)


def _dq_dstate(y, p, kind, a) -> float:
    if kind == K.ZAJAC:
        return 1.0
    g_rate = np.zeros(K.N_ACT_IN)
    g_q = np.zeros(K.N_ACT_IN)
    K.activation_gradient(y[0], 0.0, y[1], p[K.L_OPT], kind, a, g_rate, g_q)
    return float(g_q[K.IN_ACT_STATE])


def _equilibrium_sensitivity(phase, t, y0, sigma, p, kind, a, aux, cols) -> np.ndarray:
    """dy0/dλ of the rest state: [∂(da/dt, dl_CE/dt)/∂(a, l_CE)]·S0 = -∂(da/dt, dl_CE/dt)/∂λ."""
    n_s = cols.shape[0]
    dz = np.empty(4 + 4 * n_s)
    z = np.concatenate([y0, np.zeros(4 * n_s)])
    st, jac, _ = _point(phase, t, z, sigma, p, kind, a, aux, cols, dz)
    if st >= 10:
        raise FloatingPointError(D.STATUS_MESSAGES[st] + f" at the initial state {list(y0)}")
    block = jac[:2, :2]
    rhs = np.zeros((2, n_s))
    for j, c in enumerate(cols):
        if c >= 0:
            rhs[:, j] = -jac[:2, c]
    s0 = np.zeros((4, n_s))
    s0[:2] = np.linalg.solve(block, rhs)
    return s0


def _fixed_state_sensitivity(phase, t, y0, sigma, p, kind, a, aux, cols) -> np.ndarray:
    """S(0) of a fixed physical initial state: l_CE, l_MTC, v_MTC and the activity q held.

    The integrated activation variable a depends on parameters through q = q(a, λ) (Hatze:
    q = q0 + u^ν, or q_H(γ, l_rel)), so holding q gives S_a(0) = -(∂q/∂λ)/(∂q/∂a). A state at
    the resting activity q = q0 stays at rest instead, q(0) = q0(λ) (for Hatze ∂q/∂a vanishes
    there, so nothing else is defined).

    Note that a fixed state *at an equilibrium* sits on the kink of F_CE(v) at v_CE = 0: the
    perturbed trajectory leaves it concentrically for one sign of dλ and eccentrically for the
    other, so S is one-sided there (central differences average the two sides).
    """
    n_s = cols.shape[0]
    dz = np.empty(4 + 4 * n_s)
    z = np.concatenate([y0, np.zeros(4 * n_s)])
    st, _, out = _point(phase, t, z, sigma, p, kind, a, aux, cols, dz)
    if st >= 10:
        raise FloatingPointError(D.STATUS_MESSAGES[st] + f" at the initial state {list(y0)}")
    s0 = np.zeros((4, n_s))
    dq_da = out[_Q_ROW, 1]
    at_rest = out[_Q_ROW, 0] <= a[K.Q0]
    if dq_da > 0.0:
        for j, c in enumerate(cols):
            if c >= 0:
                target = 1.0 if (at_rest and c == D.W_P + K.N_MTC + K.Q0) else 0.0
                s0[0, j] = (target - out[_Q_ROW, 1 + c]) / dq_da
    return s0


def _event_time_sensitivity(ev_kind, phase, t, z, sigma, p, kind, a, aux, cols) -> np.ndarray:
    """dt_e/dλ = -(g_y S + g_λ)/(g_y f) at a state event at time t."""
    n_s = cols.shape[0]
    dz = np.empty(z.shape[0])
    st, jac, out = _point(phase, t, z, sigma, p, kind, a, aux, cols, dz)
    s = z[4:].reshape(4, n_s)
    if ev_kind == I.EV_FORCE_ABOVE:
        g_y = out[K.OUT_F_MTC, 1:5]
        g_l = np.array([out[K.OUT_F_MTC, 1 + c] if c >= 0 else 0.0 for c in cols])
    else:  # EV_LENGTH_ABOVE: g = l_MTC - level
        g_y = np.array([0.0, 0.0, 1.0, 0.0])
        g_l = np.zeros(n_s)
    rate = float(g_y @ dz[:4])
    if rate == 0.0:
        return np.full(n_s, np.nan)  # grazing event: its time is not differentiable
    return -(g_y @ s + g_l) / rate


def _reset_jacobian(reset: Callable[[np.ndarray], np.ndarray], y: np.ndarray) -> np.ndarray:
    """Jacobian Δ_y of a protocol's reset map by one-sided differences.

    The protocols' resets set coordinates to constants (v_MTC := 0, l_MTC := l_MTC0) or keep
    them, i.e. they are affine, for which the difference quotient is exact up to rounding; a
    small step keeps the probe on the same side of any length condition inside the reset.
    """
    base = np.asarray(reset(y.copy()), dtype=float)
    jac = np.zeros((4, 4))
    for k in range(4):
        step = 1e-7 * max(abs(y[k]), 1e-3)
        yp = y.copy()
        yp[k] += step
        jac[:, k] = (np.asarray(reset(yp), dtype=float) - base) / step
    return jac


def _apply_event(protocol, phase, z, t, sigma, p, kind, a, aux, cols, l_mtc0, dt_dl):
    """Phase change at a state event with the jump S⁺ = Δ_y S⁻ + (Δ_y f⁻ - f⁺)·dt_e/dλ."""
    n_s = cols.shape[0]
    y = z[:4].copy()
    new_phase, y_new, desc = protocol.on_event(phase, y.copy(), l_mtc0)
    reset = _reset_jacobian(lambda yy: protocol.on_event(phase, yy, l_mtc0)[1], y)
    f_before = np.empty(z.shape[0])
    _point(phase, t, z, sigma, p, kind, a, aux, cols, f_before)
    z_new = np.concatenate([np.asarray(y_new, float), np.zeros(4 * n_s)])
    f_after = np.empty(z.shape[0])
    _point(new_phase, t, z_new, sigma, p, kind, a, aux, cols, f_after)
    jump = reset @ f_before[:4] - f_after[:4]
    s_new = reset @ z[4:].reshape(4, n_s) + np.outer(jump, np.nan_to_num(dt_dl))
    z_new[4:] = s_new.ravel()
    return z_new, new_phase, desc


def _trajectory(t, sig, y, phase, vals, p, kind, a, aux, events, status, message, stats, wall, muscle, protocol):
    """The nominal trajectory as a :class:`~hillmj.SimulationResult` (for plots and portraits)."""
    ix = {n: i for i, n in enumerate(OUTPUT_NAMES)}
    f_isom = np.array([K.isometric_force(l, p)[0] for l in y[:, 1]]) if len(t) else np.empty(0)
    branch = np.array(
        [K.force_law(y[i, 1], y[i, 2], vals[i, ix["v_MTC"]], vals[i, ix["q"]], p)[7] for i in range(len(t))],
        dtype=np.int8,
    )
    return SimulationResult(
        t=t,
        sigma=sig,
        q=vals[:, ix["q"]].copy(),
        activation_state=y[:, 0].copy(),
        l_CE=y[:, 1].copy(),
        v_CE=vals[:, ix["v_CE"]].copy(),
        l_MTC=y[:, 2].copy(),
        v_MTC=vals[:, ix["v_MTC"]].copy(),
        F_MTC=vals[:, ix["F_MTC"]].copy(),
        F_SEE=vals[:, ix["F_SEE"]].copy(),
        F_PEE=vals[:, ix["F_PEE"]].copy(),
        F_isom=f_isom,
        F_CE=vals[:, ix["F_CE"]].copy(),
        F_SDE=vals[:, ix["F_SDE"]].copy(),
        branch=branch,
        phase=phase.astype(np.int8),
        events=tuple(events),
        status=status,
        message=message,
        stats=SolverStats(
            n_rhs=int(stats[I.S_RHS]),
            n_steps=int(stats[I.S_STEPS]),
            n_rejected=int(stats[I.S_REJECTED]),
            n_no_real_root_steps=0,
            n_eccentric_steps=0,
            wall_time_s=wall,
        ),
        muscle=muscle,
        protocol=protocol,
    )


# ----------------------------------------------------------------------------------------------
# finite differences (verification, and the route for other engines)

Simulator = Callable[[Muscle, Protocol, np.ndarray, object], Mapping[str, np.ndarray]]
"""``simulator(muscle, protocol, t_eval, initial_state)`` -> output name -> values at t_eval.

``initial_state`` is ``None`` (start from the protocol's equilibrium for these parameters) or
the fixed (q, l_CE, l_MTC, v_MTC) to start from. A simulator returns at least ``"F_MTC"``."""


def reference_simulator(rtol: float = 1e-12) -> Simulator:
    """A :data:`Simulator` running :func:`hillmj.simulate` (all of :data:`OUTPUT_NAMES`)."""

    def run(muscle, protocol, t_eval, initial_state):
        r = simulate(muscle, protocol, t_eval=t_eval, rtol=rtol, initial_state=initial_state)
        return {n: getattr(r, n) for n in OUTPUT_NAMES}

    return run


def finite_difference_sensitivities(
    muscle: Muscle,
    mode: str | Protocol = "isometric",
    parameters: str | Sequence[str] | None = None,
    /,
    *,
    initial: str = "equilibrium",
    rel_step: float = 1e-5,
    t_eval=None,
    dt: float = 1e-3,
    initial_state=None,
    simulator: Simulator | None = None,
    engine: str = "reference",
    **options,
) -> LocalSensitivity:
    """Sensitivities by central differences, S_j ≈ (y(λ_j(1+h)) - y(λ_j(1-h)))/(2hλ_j).

    Args:
        muscle, mode, parameters, options: as :func:`forward_sensitivities` (no initial
            conditions as parameters).
        initial: ``"equilibrium"`` (each perturbed run starts from its own equilibrium) or
            ``"fixed"`` (all runs start from ``initial_state``, by default the nominal
            equilibrium state; a state at q = q0 stays at rest, as in
            :func:`forward_sensitivities`).
        initial_state: (q, l_CE, l_MTC, v_MTC) for ``initial="fixed"``.
        rel_step: relative step h.
        t_eval, dt: sample times.
        simulator: a :data:`Simulator` (default :func:`reference_simulator`); a MuJoCo rig can
            be passed here to obtain its sensitivities of the transducer force.
        engine: label stored in the result.

    Returns:
        :class:`LocalSensitivity` with ``method="central_difference"``, for the outputs the
        simulator returns.
    """
    protocol = _protocol(mode, options)
    names = resolve_parameters(muscle, parameters)
    ic = [n for n in names if n in INITIAL_CONDITION_NAMES]
    if ic:
        raise ValueError(f"initial-condition parameters {ic} are not supported by finite differences")
    if initial not in ("equilibrium", "fixed"):
        raise ValueError(f"initial = {initial!r} is invalid: expected 'equilibrium' or 'fixed'")
    if not (np.isfinite(rel_step) and 0 < rel_step < 0.5):
        raise ValueError(f"rel_step = {rel_step!r} is invalid: expected a relative step in (0, 0.5)")
    sim = simulator if simulator is not None else reference_simulator()
    t_out = output_grid(protocol.t_span, t_eval, dt)
    start = None
    at_rest = False
    if initial_state is not None and initial != "fixed":
        raise ValueError("initial_state fixes the initial state: pass initial='fixed' together with it")
    if initial == "fixed":
        if initial_state is None:
            eq = find_equilibrium(muscle, protocol.initial_length(muscle), float(protocol.get_stimulation()(t_out[0])))
            start = (eq.q, eq.l_ce, eq.l_mtc, 0.0)
        else:
            start = tuple(float(x) for x in initial_state)
        # a state at the basic activity stays at rest: q(0) follows q0 (as forward_sensitivities)
        at_rest = start[0] <= muscle.activation.q0

    def fixed_start(m: Muscle):
        if start is None or not at_rest:
            return start
        return (m.activation.q0,) + start[1:]

    nominal = sim(muscle, protocol, t_out, start)
    values = np.array([muscle.get(n) for n in names])
    sens = {n: np.empty((t_out.shape[0], len(names))) for n in nominal}
    for j, name in enumerate(names):
        step = rel_step * abs(values[j]) if values[j] != 0 else rel_step
        m_up = muscle.with_parameters(**{name: values[j] + step})
        m_down = muscle.with_parameters(**{name: values[j] - step})
        up = sim(m_up, protocol, t_out, fixed_start(m_up))
        down = sim(m_down, protocol, t_out, fixed_start(m_down))
        for n in nominal:
            sens[n][:, j] = (np.asarray(up[n]) - np.asarray(down[n])) / (2.0 * step)
    return LocalSensitivity(
        t=t_out,
        parameter_names=names,
        parameter_values=values,
        values=MappingProxyType({n: np.asarray(v, float) for n, v in nominal.items()}),
        sensitivities=MappingProxyType(sens),
        method="central_difference",
        initial=initial,
        engine=engine,
    )


def second_order_sensitivities(
    muscle: Muscle,
    mode: str | Protocol = "isometric",
    parameters: str | Sequence[str] | None = None,
    /,
    *,
    output: str = "F_MTC",
    rel_step: float = 1e-4,
    normalised: bool = True,
    **kwargs,
) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """Second-order sensitivities R_ij = d²y/dλ_i dλ_j of one output (Eq 3.10, 3.14).

    Central differences of the forward (analytic) first-order sensitivities:
    R_ij ≈ (S_j(λ_i(1+h)) - S_j(λ_i(1-h)))/(2hλ_i), symmetrised. The full model's force law
    has no analytic second derivatives; the activation ODEs alone do
    (:mod:`hillmj.sensitivity.activation`, Eq 3.11).

    Returns:
        ``(t, R, names)`` with R of shape (n_t, n_λ, n_λ): R̃_ij = R_ij λ_iλ_j/y(t) if
        ``normalised`` (Eq 3.14).
    """
    protocol = _protocol(mode, {})
    names = resolve_parameters(muscle, parameters)
    base = forward_sensitivities(muscle, protocol, names, **kwargs)
    lam = base.parameter_values
    r = np.empty((base.t.shape[0], len(names), len(names)))
    for i, name in enumerate(names):
        step = rel_step * abs(lam[i])
        up = forward_sensitivities(muscle.with_parameters(**{name: lam[i] + step}), protocol, names, **kwargs)
        down = forward_sensitivities(muscle.with_parameters(**{name: lam[i] - step}), protocol, names, **kwargs)
        r[:, i, :] = (up.sensitivity(output) - down.sensitivity(output)) / (2.0 * step)
    r = 0.5 * (r + np.swapaxes(r, 1, 2))
    if normalised:
        with np.errstate(divide="ignore", invalid="ignore"):
            r = r * lam[None, :, None] * lam[None, None, :] / base.values[output][:, None, None]
    return base.t, r, names
