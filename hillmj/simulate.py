"""Simulation of the thesis' contraction modes with the reference model.

:func:`simulate` runs a protocol (:mod:`hillmj.protocols`) from its electro-mechanical
equilibrium with the compiled Dormand-Prince integrator, phase by phase: stimulation
switches are integration breakpoints, phase changes (the load is reached, the mass lifts off
or lands, the clamp opens, the ramp starts) are located events, never tiny fixed steps. It
returns a frozen :class:`SimulationResult` with a status and a readable message; by default a
failure raises :class:`SimulationError` naming the time and cause instead of handing NaNs on.
"""

from __future__ import annotations

import bisect
import enum
import time
from dataclasses import dataclass, field

import numpy as np

from . import kernels as K
from .dynamics import N_STATE, PHASE_NAMES, STATUS_MESSAGES
from .equilibrium import find_equilibrium
from .forces import invalid_state_reason
from .integrate import (
    EV_FORCE_ABOVE,
    EVENT,
    N_STATS,
    OK,
    RHS_ERROR,
    S_ECCENTRIC_STEPS,
    S_NO_REAL_ROOT,
    S_REJECTED,
    S_RHS,
    S_STEPS,
    STATUS_TEXT,
    STEP_TOO_SMALL,
    evaluate_outputs,
    event_value,
    integrate_segment,
)
from .params import Muscle
from .protocols import Protocol, make_protocol
from .stimulation import Stimulation

__all__ = [
    "simulate",
    "ProtocolRun",
    "SimulationResult",
    "SimulationError",
    "SolverStatus",
    "SolverStats",
    "Event",
    "ENGINES",
]

ENGINES = ("reference", "mujoco")
"""What can run an experiment, as :attr:`SimulationResult.engine` names it: hillmj's reference
model (:func:`simulate`) or its MuJoCo rigs (:func:`hillmj.mujoco.run`)."""


class SolverStatus(enum.Enum):
    """Outcome of a simulation."""

    SUCCESS = "success"
    STEP_TOO_SMALL = "step_too_small"
    MAX_STEPS = "max_steps"
    INVALID_STATE = "invalid_state"
    EVENT_LIMIT = "event_limit"


class SimulationError(RuntimeError):
    """A simulation failed; ``result`` holds the trajectory up to the failure."""

    def __init__(self, message: str, result: SimulationResult):
        super().__init__(message)
        self.result = result


@dataclass(frozen=True)
class Event:
    """A phase change during a simulation."""

    t: float
    description: str
    phase_before: str
    phase_after: str


@dataclass(frozen=True)
class SolverStats:
    """Work counters of the integrator."""

    n_rhs: int
    n_steps: int
    n_rejected: int
    n_no_real_root_steps: int
    n_eccentric_steps: int
    wall_time_s: float


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Trajectory of a contraction experiment, sampled at ``t``.

    Attributes (arrays of the sample length unless noted; SI units):
        t: time [s].
        sigma: stimulation σ [-].
        q: activity [-].
        activation_state: the integrated activation variable: q (Zajac), u = (q-q0)^(1/ν)
            (Hatze compact) or γ (Hatze gamma form) [-].
        l_CE, v_CE: CE length [m] and velocity [m/s].
        l_MTC, v_MTC: MTC length [m] and velocity [m/s].
        F_MTC, F_SEE, F_PEE, F_CE, F_SDE: forces [N]; F_isom [-].
        branch: force-law branch per sample (0 concentric, 1 eccentric, 2 no real root).
        phase: phase per sample (index into :data:`hillmj.dynamics.PHASE_NAMES`).
        events: phase changes.
        status, message: outcome.
        stats: integrator work.
        muscle, protocol: what was simulated.
        engine: ``"reference"`` (this module) or ``"mujoco"``.
    """

    t: np.ndarray
    sigma: np.ndarray
    q: np.ndarray
    activation_state: np.ndarray
    l_CE: np.ndarray
    v_CE: np.ndarray
    l_MTC: np.ndarray
    v_MTC: np.ndarray
    F_MTC: np.ndarray
    F_SEE: np.ndarray
    F_PEE: np.ndarray
    F_isom: np.ndarray
    F_CE: np.ndarray
    F_SDE: np.ndarray
    branch: np.ndarray
    phase: np.ndarray
    events: tuple[Event, ...]
    status: SolverStatus
    message: str
    stats: SolverStats
    muscle: Muscle
    protocol: Protocol
    engine: str = "reference"
    extra: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status is SolverStatus.SUCCESS

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def columns(self) -> dict[str, np.ndarray]:
        """Named columns with units, in CSV order (``force_N`` is F_MTC, as in recordings)."""
        return {
            "time_s": self.t,
            "sigma": self.sigma,
            "q": self.q,
            "activation_state": self.activation_state,
            "l_ce_m": self.l_CE,
            "v_ce_m_per_s": self.v_CE,
            "l_mtc_m": self.l_MTC,
            "v_mtc_m_per_s": self.v_MTC,
            "force_N": self.F_MTC,
            "f_see_N": self.F_SEE,
            "f_pee_N": self.F_PEE,
            "f_isom": self.F_isom,
            "f_ce_N": self.F_CE,
            "f_sde_N": self.F_SDE,
            "branch": self.branch,
            "phase": self.phase,
        }


def output_grid(t_span: tuple[float, float], t_eval, dt: float) -> np.ndarray:
    """The sample times of a simulation: ``t_eval`` (validated) or every ``dt`` over ``t_span``."""
    t0, t1 = float(t_span[0]), float(t_span[1])
    if t_eval is None:
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt = {dt!r} is invalid: expected a positive output interval in s")
        n = int(np.floor((t1 - t0) / dt + 1e-9)) + 1
        grid = t0 + dt * np.arange(n)
        if t1 - grid[-1] > 1e-12 * max(1.0, abs(t1)):
            grid = np.append(grid, t1)
        grid[-1] = min(grid[-1], t1)
        return grid
    grid = np.asarray(t_eval, dtype=float)
    if grid.ndim != 1 or grid.size == 0:
        raise ValueError(f"t_eval must be a non-empty 1-D array, got shape {grid.shape}")
    if not np.all(np.isfinite(grid)):
        raise ValueError("t_eval contains NaN or infinite times")
    if np.any(np.diff(grid) <= 0):
        i = int(np.flatnonzero(np.diff(grid) <= 0)[0])
        raise ValueError(
            f"t_eval must be strictly increasing: t_eval[{i}] = {grid[i]!r} >= t_eval[{i + 1}] = {grid[i + 1]!r}"
        )
    if grid[0] < t0 or grid[-1] > t1:
        raise ValueError(f"t_eval spans [{grid[0]:g}, {grid[-1]:g}] s, outside the protocol window [{t0:g}, {t1:g}] s")
    return grid


class ProtocolRun:
    """Integration of a protocol's phase machine that can be advanced piece by piece.

    :func:`simulate` advances one run to the end of the window in one call; the Gymnasium
    environments advance it one control interval at a time with a constant stimulation.
    Phase changes (events, scheduled switches) are applied in :meth:`advance`, so both uses
    share one driver.

    Args: as :func:`simulate` (``initial_state`` is (q, l_CE, l_MTC, v_MTC)); ``initial_sigma``
        is the stimulation of the starting equilibrium (default σ(t0) of the protocol's
        stimulation).
    """

    def __init__(
        self,
        muscle: Muscle,
        protocol: Protocol,
        *,
        rtol: float = 1e-8,
        atol: np.ndarray | None = None,
        max_step: float = np.inf,
        max_steps: int = 1_000_000,
        max_events: int = 200,
        initial_state=None,
        initial_sigma: float | None = None,
    ):
        if not (np.isfinite(rtol) and 0 < rtol < 1):
            raise ValueError(f"rtol = {rtol!r} is invalid: expected a relative tolerance in (0, 1)")
        self.muscle = muscle
        self.protocol = protocol
        self.p, self.kind, self.a = K.pack(muscle)
        l_opt = muscle.ce.l_ce_opt
        if atol is None:
            self.atol = rtol * np.array([muscle.activation.q0, l_opt, l_opt, l_opt * muscle.ce.b_rel0])
        else:
            self.atol = np.broadcast_to(np.asarray(atol, dtype=float), (N_STATE,)).copy()
            if not np.all(np.isfinite(self.atol) & (self.atol > 0)):
                raise ValueError(f"atol = {atol!r} is invalid: expected positive absolute tolerances")
        self.rtol = float(rtol)
        self.h_max = float(max_step)
        self.max_steps = int(max_steps)
        self.max_events = int(max_events)
        self.aux = protocol.aux(muscle)
        self.l_mtc0 = protocol.initial_length(muscle)
        t0, self.t_end = map(float, protocol.t_span)
        if initial_state is None:
            sigma0 = float(protocol.get_stimulation()(t0)) if initial_sigma is None else float(initial_sigma)
            eq = find_equilibrium(muscle, self.l_mtc0, sigma0)
            y = eq.state
            protocol.check_start(muscle, eq.f_mtc)
        else:
            y = np.asarray(initial_state, dtype=float).copy()
            if y.shape != (N_STATE,) or not np.all(np.isfinite(y)):
                raise ValueError(
                    f"initial_state = {initial_state!r} is invalid: expected 4 finite numbers (q, l_CE, l_MTC, v_MTC)"
                )
            q0 = muscle.activation.q0
            if not (q0 <= y[0] <= 1.0):
                raise ValueError(
                    f"initial_state q = {float(y[0])!r} is invalid: expected an activity in [q0, 1] = [{q0:g}, 1]"
                )
            y[0] = K.state_from_activity(y[0], y[1], l_opt, self.kind, self.a)
        # the protocol's own start must be a muscle's; a caller's initial_state may be any state
        # of positive tendon length (phase portraits start far from equilibrium on purpose)
        reason = invalid_state_reason(muscle, float(y[1]), float(y[2]), strain=initial_state is None)
        if reason is not None:
            raise ValueError(
                f"the initial state of this {protocol.mode} protocol is outside the model's valid region: {reason}"
            )
        self.t = t0
        self.y = y
        self.phase = protocol.initial_phase
        self.events: list[Event] = []
        self.stats = np.zeros(N_STATS, dtype=np.int64)
        self.status = SolverStatus.SUCCESS
        self.message = "integration reached the end of the window"
        self._switches = sorted(ts for ts in protocol.switch_times() if t0 < ts < self.t_end)
        # a recorded length has a switch at every sample: look them up by bisection
        self._switch_set = frozenset(self._switches)
        self._h = 0.0
        self._no_out = np.empty(0)
        self._no_y = np.empty((0, N_STATE))

    @property
    def failed(self) -> bool:
        return self.status is not SolverStatus.SUCCESS

    def _phase_change(self, new_phase: int, y: np.ndarray, desc: str) -> None:
        self.events.append(Event(self.t, desc, PHASE_NAMES[self.phase], PHASE_NAMES[new_phase]))
        self.phase = new_phase
        self.y = y
        if len(self.events) > self.max_events:
            self.status = SolverStatus.EVENT_LIMIT
            self.message = f"more than {self.max_events} phase changes by t = {self.t:.6g} s"

    def advance(self, t_target: float, stim_code: int, stim_t: np.ndarray, stim_v: np.ndarray,
                t_out: np.ndarray | None = None, y_out: np.ndarray | None = None,
                phase_out: np.ndarray | None = None, i_out: int = 0) -> int:  # fmt: skip
        """Integrate to ``t_target`` under the given stimulation encoding.

        Samples at ``t_out`` (if given) in [t, t_target) go to ``y_out``/``phase_out`` from
        index ``i_out``; returns the next sample index. On failure :attr:`status` and
        :attr:`message` say why and the run stays at the failure time.

        This is the one phase/event driver: a subclass changes what is integrated
        (:meth:`_segment`) and how the state jumps at events and scheduled switches
        (:meth:`_on_event`, :meth:`_on_switch`), e.g. the forward sensitivities of
        :mod:`hillmj.sensitivity.local`.
        """
        if self.failed:
            return i_out
        if t_out is None:
            t_out, y_out, phase_out = self._no_out, self._no_y, None
        p, kind, a, aux, l_mtc0 = self.p, self.kind, self.a, self.aux, self.l_mtc0
        protocol = self.protocol
        while self.t < t_target:
            t = self.t
            k = bisect.bisect_right(self._switches, t + 1e-15)
            t_next = min(self._switches[k] if k < len(self._switches) else self.t_end, t_target)
            ev_kind, ev_level = protocol.event(self.phase, t, l_mtc0)
            if (
                ev_kind == EV_FORCE_ABOVE
                and event_value(ev_kind, ev_level, self.phase, t, self.y, p, kind, a, aux) >= 0.0
            ):
                # already past the threshold when the phase starts: switch at once
                self._on_event(ev_kind, located=False)
                if self.failed:
                    return i_out
                continue
            i_start = i_out
            st, t_stop, y_stop, i_out, self._h, rhs_st = self._segment(
                t, t_next, stim_code, stim_t, stim_v, ev_kind, ev_level, t_out, i_out, y_out
            )
            if phase_out is not None:
                phase_out[i_start:i_out] = self.phase
            self.y = np.asarray(y_stop, dtype=float)
            self.t = float(t_stop)
            if st == EVENT:
                self._on_event(ev_kind, located=True)
                if self.failed:
                    return i_out
                continue
            if st != OK:
                self.status = {RHS_ERROR: SolverStatus.INVALID_STATE, STEP_TOO_SMALL: SolverStatus.STEP_TOO_SMALL}.get(
                    st, SolverStatus.MAX_STEPS
                )
                detail = STATUS_MESSAGES.get(rhs_st, "") if st == RHS_ERROR else ""
                y = self.y
                self.message = (
                    f"{STATUS_TEXT[st]} at t = {self.t:.6g} s"
                    + (f": {detail}" if detail else "")
                    + f" (state a = {y[0]:.6g}, l_CE = {y[1]:.6g} m, l_MTC = {y[2]:.6g} m, v_MTC = {y[3]:.6g} m/s)"
                )
                return i_out
            if self.t in self._switch_set:
                self._on_switch()
                self._h = 0.0
        return i_out

    def sample_window(self, stim: Stimulation, t_out: np.ndarray, phase_dtype=np.int8):
        """Advance to the end of the window, sampling at ``t_out``.

        Returns ``(y_out, phase_out, n)``: the state (all of :attr:`y`, NaN where not reached)
        and the phase at every sample, and the number of samples reached, all of them unless
        the run failed (samples at the very end hold the end state).
        """
        n_out = t_out.shape[0]
        y_out = np.full((n_out, self.y.shape[0]), np.nan)
        phase_out = np.full(n_out, -1, dtype=phase_dtype)
        i_out = self.advance(self.t_end, stim.code, stim.times, stim.values, t_out, y_out, phase_out, 0)
        if not self.failed and i_out < n_out:
            # the last sample is the end state
            y_out[i_out:] = self.y
            phase_out[i_out:] = self.phase
            i_out = n_out
        return y_out, phase_out, i_out

    def _segment(self, t, t_next, stim_code, stim_t, stim_v, ev_kind, ev_level, t_out, i_out, y_out):
        """Integrate the state from t towards t_next in the current phase (the compiled core)."""
        return integrate_segment(
            self.phase, t, t_next, self.y, self._h, stim_code, stim_t, stim_v, self.p, self.kind, self.a, self.aux,
            ev_kind, ev_level, t_out, i_out, y_out, self.rtol, self.atol, self.h_max, self.max_steps, self.stats,
        )  # fmt: skip

    def _on_event(self, ev_kind: int, located: bool) -> None:
        """The protocol's phase change at a state event (``located`` by the integrator, or
        already true as the phase starts)."""
        self._phase_change(*self.protocol.on_event(self.phase, self.y, self.l_mtc0))

    def _on_switch(self) -> None:
        """The protocol's scheduled switch (release, ramp) at the current time."""
        new_phase, y, desc = self.protocol.at_time(self.t, self.phase, self.y, self.l_mtc0)
        if new_phase != self.phase or desc:
            self._phase_change(new_phase, y, desc)
        self.phase, self.y = new_phase, y

    def outputs(self, y: np.ndarray | None = None, phase: int | None = None) -> np.ndarray:
        """(q, v_MTC, F_MTC, v_CE, F_SEE, F_PEE, F_isom, F_CE, F_SDE, branch) at the current state."""
        out = np.empty((1, 10))
        yy = (self.y if y is None else y).reshape(1, N_STATE)
        evaluate_outputs(self.phase if phase is None else phase, np.array([self.t]), np.ascontiguousarray(yy), self.p,
                         self.kind, self.a, self.aux, out)  # fmt: skip
        return out[0]


def simulate(
    muscle: Muscle,
    mode: str | Protocol = "isometric",
    /,
    *,
    t_eval=None,
    dt: float = 1e-3,
    rtol: float = 1e-8,
    atol: np.ndarray | None = None,
    max_step: float = np.inf,
    max_steps: int = 1_000_000,
    max_events: int = 200,
    initial_state=None,
    throw: bool = True,
    **options,
) -> SimulationResult:
    """Simulate a contraction experiment with the reference model.

    Args:
        muscle: the muscle (e.g. from :func:`hillmj.load_muscle`).
        mode: a protocol object (:class:`~hillmj.protocols.Isometric`, ...,
            :class:`~hillmj.protocols.Prescribed` for a given length trajectory) or a mode name
            ``"isometric"``, ``"isotonic"``, ``"quick_release"``, ``"concentric"``,
            ``"prescribed"``; with a name, ``options`` are the protocol's fields
            (``l_mtc_rel=0.9``, ``load=8.0``, ``mass=0.4``, ``time=t, l_mtc=l`` for prescribed,
            ``stimulation=Stimulation.pulse(...)``, ``t_span=(0, 1.6)``, ...).
        t_eval: sample times inside the protocol window (default: every ``dt``).
        dt: output interval if ``t_eval`` is None [s].
        rtol: relative tolerance of the adaptive integrator.
        atol: absolute tolerances of (a, l_CE, l_MTC, v_MTC); default ``rtol`` times
            (q0, l_CE,opt, l_CE,opt, l_CE,opt·b_rel,0): the activation is resolved relative to
            its resting value, so q stays at or above q0 to within rtol·q0.
        max_step: largest step [s].
        max_steps: step budget.
        max_events: phase-change budget (guards against chattering contact).
        initial_state: (q, l_CE, l_MTC, v_MTC) instead of the equilibrium at σ(t0); q is
            the activity (converted to the integrated activation variable).
        throw: raise :class:`SimulationError` on failure (default) instead of returning a
            result with a failure status, truncated at the failure time.

    Returns:
        A :class:`SimulationResult`.
    """
    wall0 = time.perf_counter()
    if not isinstance(muscle, Muscle):
        hint = f" (hillmj.load_muscle({muscle!r}) makes one from a preset name)" if isinstance(muscle, str) else ""
        raise TypeError(f"muscle = {muscle!r} is invalid: expected a hillmj.Muscle{hint}")
    if not isinstance(mode, (str, Protocol)):
        raise TypeError(f"mode = {mode!r} is invalid: expected a protocol object or a mode name")
    if not isinstance(mode, str) and options:
        raise ValueError(f"options {sorted(options)} given together with a protocol object; set them on the protocol")
    protocol = mode if not isinstance(mode, str) else make_protocol(mode, **options)
    stim: Stimulation = protocol.get_stimulation()
    t_out = output_grid(protocol.t_span, t_eval, dt)
    run = ProtocolRun(muscle, protocol, rtol=rtol, atol=atol, max_step=max_step, max_steps=max_steps,
                      max_events=max_events, initial_state=initial_state)  # fmt: skip
    y_out, phase_out, i_out = run.sample_window(stim, t_out)
    t_res = t_out[:i_out]
    y_res = y_out[:i_out]
    ph = phase_out[:i_out]
    out = np.empty((i_out, 10))
    for ph_code in np.unique(ph):
        mask = ph == ph_code
        tmp = np.empty((int(mask.sum()), 10))
        evaluate_outputs(int(ph_code), np.ascontiguousarray(t_res[mask]), np.ascontiguousarray(y_res[mask]), run.p,
                         run.kind, run.a, run.aux, tmp)  # fmt: skip
        out[mask] = tmp
    stats = run.stats
    result = SimulationResult(
        t=t_res,
        sigma=np.asarray(stim(t_res), dtype=float),
        q=out[:, 0],
        activation_state=y_res[:, 0].copy(),
        l_CE=y_res[:, 1].copy(),
        v_CE=out[:, 3],
        l_MTC=y_res[:, 2].copy(),
        v_MTC=out[:, 1],
        F_MTC=out[:, 2],
        F_SEE=out[:, 4],
        F_PEE=out[:, 5],
        F_isom=out[:, 6],
        F_CE=out[:, 7],
        F_SDE=out[:, 8],
        branch=out[:, 9].astype(np.int8),
        phase=ph.copy(),
        events=tuple(run.events),
        status=run.status,
        message=run.message,
        stats=SolverStats(
            n_rhs=int(stats[S_RHS]),
            n_steps=int(stats[S_STEPS]),
            n_rejected=int(stats[S_REJECTED]),
            n_no_real_root_steps=int(stats[S_NO_REAL_ROOT]),
            n_eccentric_steps=int(stats[S_ECCENTRIC_STEPS]),
            wall_time_s=time.perf_counter() - wall0,
        ),
        muscle=muscle,
        protocol=protocol,
    )
    if throw and run.failed:
        raise SimulationError(f"simulation of {protocol.mode} failed: {run.message}", result)
    return result
    return result
