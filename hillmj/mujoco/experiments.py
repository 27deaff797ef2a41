"""Running the thesis' protocols on the MuJoCo rigs; results in the reference model's format.

:func:`run` takes a rig (:mod:`hillmj.mujoco.rigs`) and a protocol object of
:mod:`hillmj.protocols` (:class:`hillmj.Isometric`, :class:`hillmj.Isotonic`,
:class:`hillmj.QuickRelease`, :class:`hillmj.Concentric`) or :class:`CoContraction`, sets the
experiment up exactly as the reference simulation does (the same initial length and
equilibrium, stimulation, load, mass and switching times) and steps MuJoCo, whose
``hillmj.muscle`` plugin evaluates the muscles. It returns a :class:`hillmj.SimulationResult` with ``engine="mujoco"``,
sampled at the same times as :func:`hillmj.simulate` would (``dt``/``t_eval``), so the two
engines can be compared column by column.

Timing: MuJoCo steps with a fixed timestep h. Sample times, stimulation switches and the
protocol's switching times (release, ramp) take effect at the step that starts at them;
sample times must be multiples of h from the start of the window (the defaults are), and
switching times that are not are applied at the first step after them.

What the experiment does on each rig (the "task"):

* :class:`IsometricTask` places the origin clamp at -l_MTC0 (with a compliant transducer,
  at its static deflection under the passive force) and applies σ(t).
* :class:`IsotonicTask` sets the load motor to F_ext with the lever on its stop; from
  t_ramp the load is off and the velocity servo, with a position loop closed here, moves
  the lever back to the stop at v_ramp.
* :class:`QuickReleaseTask` hangs the mass, closes the clamp, starts from the σ(t0)
  equilibrium and opens the clamp at t_release.
* :class:`ConcentricTask` puts the mass on the table (no clamp) and applies σ(t).
* :class:`CoContractionTask` applies one stimulation per muscle to the antagonist pair.
"""

from __future__ import annotations

import contextlib
import time as _time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import ClassVar

import mujoco
import numpy as np

from ..dynamics import CLAMPED, INERTIAL, ISOTONIC, PHASE_NAMES, PRESCRIBED
from ..equilibrium import find_equilibrium
from ..forces import invalid_state_reason, mtc_forces
from ..protocols import Concentric, Isometric, Isotonic, QuickRelease
from ..simulate import Event, SimulationError, SimulationResult, SolverStats, SolverStatus, output_grid
from ..stimulation import Stimulation
from .actuator import HillStateError
from .rigs import AntagonistRig, IsometricRig, LeverRig, PulleyRig, Rig

__all__ = [
    "run",
    "CoContraction",
    "Task",
    "IsometricTask",
    "IsotonicTask",
    "QuickReleaseTask",
    "ConcentricTask",
    "CoContractionTask",
    "task_for",
    "default_rig_for",
]


@dataclass(frozen=True)
class CoContraction:
    """Antagonist-pair experiment: one stimulation per muscle of the :class:`AntagonistRig`.

    The default: at a low tone (σ = 0.04) the forearm rests at -0.21 rad, where gravity and
    the two muscles balance; the flexor alone (σ = 0.12 from 0.3 s) flexes the elbow to about
    0.47 rad; with the extensor added (σ = 0.1 from 0.9 s) the pair co-contracts, the elbow
    returns to about 0.23 rad and is stiffer; from 1.5 s both relax and the forearm falls
    back against the joint limit. (Hatze's length dependency shows: the flexor's activity
    drops as it shortens at constant σ.)

    Attributes:
        stimulations: (muscle name, stimulation) pairs.
        initial_angle: elbow angle at the start [rad].
        t_span: window [s].
    """

    stimulations: tuple[tuple[str, Stimulation], ...] = (
        ("flexor", Stimulation.piecewise_constant([0.3, 1.5], [0.04, 0.12, 0.0])),
        ("extensor", Stimulation.piecewise_constant([0.9, 1.5], [0.04, 0.1, 0.0])),
    )
    initial_angle: float = -0.21
    t_span: tuple[float, float] = (0.0, 2.0)

    mode: ClassVar[str] = "co_contraction"

    def __post_init__(self) -> None:
        names = [n for n, _ in self.stimulations]
        if len(set(names)) != len(names):
            raise ValueError(f"CoContraction.stimulations names a muscle twice: {names}")
        for name, stim in self.stimulations:
            if not isinstance(stim, Stimulation):
                raise ValueError(f"CoContraction stimulation of {name!r} is invalid: expected a hillmj.Stimulation")
        t0, t1 = self.t_span
        if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
            raise ValueError(f"CoContraction.t_span = {self.t_span!r} is invalid: expected (t0, t1) with t1 > t0, in s")

    def get_stimulation(self, name: str | None = None) -> Stimulation:
        """The stimulation of muscle ``name`` (default: the first listed)."""
        if name is None:
            return self.stimulations[0][1]
        for n, s in self.stimulations:
            if n == name:
                return s
        return Stimulation.constant(0.0)

    def switch_times(self) -> tuple[float, ...]:
        return ()


# ------------------------------------------------------------------------------------------
# tasks


class Task:
    """How a protocol drives a rig: set-up, control before each step, phase read-out."""

    rig_type: ClassVar[type[Rig]] = Rig
    protocol_type: ClassVar[type] = object

    def __init__(self, rig: Rig, protocol, *, initial_sigma: float | None = None):
        self.rig = rig
        self.protocol = protocol
        self.muscle = rig.muscle()
        self.stimulation = protocol.get_stimulation()
        self.t0 = float(protocol.t_span[0])
        self._sigma: np.ndarray | None = None
        if initial_sigma is not None and not (np.isfinite(initial_sigma) and 0.0 <= initial_sigma <= 1.0):
            raise ValueError(f"initial_sigma = {initial_sigma!r} is invalid: expected a stimulation in [0, 1]")
        self.initial_sigma = None if initial_sigma is None else float(initial_sigma)
        # the stimulation of the starting equilibrium: σ(t0) unless given
        self.sigma0 = float(self.stimulation(self.t0)) if initial_sigma is None else float(initial_sigma)

    def schedule(self, t_steps: np.ndarray) -> None:
        """Precompute what depends on time only (σ at the start of every step)."""
        self._sigma = np.asarray(self.stimulation(t_steps), dtype=float)
        self._ctrl = self.rig.hill.ctrl_adr[0]

    def setup(self) -> None:
        raise NotImplementedError

    def control(self, n: int, t: float) -> None:
        """Set the controls of the step that starts at step index n, time t."""
        self.rig.data.ctrl[self._ctrl] = self._sigma[n]

    def phase(self, t: float) -> int:
        return CLAMPED

    def describe(self, t: float, before: int, after: int) -> str:
        return f"{PHASE_NAMES[before]} -> {PHASE_NAMES[after]}"

    # helpers
    def _equilibrium(self, l_mtc0: float, sigma: float):
        eq = find_equilibrium(self.muscle, l_mtc0, sigma)
        if hasattr(self.protocol, "check_start"):
            self.protocol.check_start(self.muscle, eq.f_mtc)
        return eq

    def _start_muscle(self, sigma: float) -> None:
        self.rig.set_stimulation(sigma)
        self.rig.hill.set_equilibrium(self.rig.data, sigma)


class IsometricTask(Task):
    rig_type = IsometricRig
    protocol_type = Isometric

    def setup(self) -> None:
        rig = self.rig
        l0 = self.protocol.initial_length(self.muscle)
        sigma0 = self.sigma0
        eq = self._equilibrium(l0, sigma0)
        j = rig.model.joint("transducer").id
        k = float(rig.model.jnt_stiffness[j])
        locked = bool(rig.data.eq_active[rig.model.equality("transducer_lock").id])
        # a compliant transducer starts at its static deflection under the passive force
        x_end = 0.0 if locked or k == 0.0 else -eq.f_mtc / k
        rig.place_origin(l0, x_end)
        rig.data.qpos[rig.model.jnt_qposadr[j]] = x_end
        self._start_muscle(sigma0)


class IsotonicTask(Task):
    rig_type = LeverRig
    protocol_type = Isotonic

    def setup(self) -> None:
        rig: LeverRig = self.rig  # type: ignore[assignment]
        p: Isotonic = self.protocol
        l0 = p.initial_length(self.muscle)
        sigma0 = self.sigma0
        self._equilibrium(l0, sigma0)
        rig.place_origin(l0, 0.0)
        rig.set_stop(0.6 * l0)
        rig.set_servo(False)
        rig.set_load(p.load)
        self._ramp_from: float | None = None
        h = rig.timestep
        tau = rig.apparatus.position_time_constant
        self._tau = 2.0 * h if tau is None else float(tau)
        self._start_muscle(sigma0)

    def _x_ref(self, t: float) -> float:
        assert self._ramp_from is not None
        return min(0.0, self._ramp_from + self.protocol.v_ramp * (t - self.protocol.t_ramp))

    def control(self, n: int, t: float) -> None:
        super().control(n, t)
        rig: LeverRig = self.rig  # type: ignore[assignment]
        p: Isotonic = self.protocol
        if t < p.t_ramp - 1e-12:
            return
        if self._ramp_from is None:
            self._ramp_from = rig.lever_position()
            rig.set_load(0.0)
        # position loop around the velocity servo: feed-forward ramp velocity plus the error
        x_ref = self._x_ref(t)
        v_ff = p.v_ramp if x_ref < 0.0 else 0.0
        rig.set_servo(True, v_ff + (x_ref - rig.lever_position()) / self._tau)

    def phase(self, t: float) -> int:
        rig: LeverRig = self.rig  # type: ignore[assignment]
        if self._ramp_from is None:
            return CLAMPED if rig.on_stop() else ISOTONIC
        return PRESCRIBED if self._x_ref(t) < 0.0 else CLAMPED

    def describe(self, t, before, after):
        if before == CLAMPED and after == ISOTONIC:
            return "F_MTC reached the load: isotonic shortening"
        if after == PRESCRIBED:
            return "ramp: lever lengthens the MTC"
        if after == CLAMPED:
            return "MTC back on the stop"
        return super().describe(t, before, after)


class _PulleyTask(Task):
    rig_type = PulleyRig

    def _setup_pulley(self, clamp: bool, table: bool) -> None:
        rig: PulleyRig = self.rig  # type: ignore[assignment]
        p = self.protocol
        l0 = p.initial_length(self.muscle)
        sigma0 = self.sigma0
        eq = self._equilibrium(l0, sigma0)
        rig.set_mass(p.mass)
        rig.set_table(table)
        rig.finish_setup()
        rig.reset()
        rig.data.time = self.t0
        rig.set_clamp(clamp)
        k = rig.rope_stiffness
        x_hook, z_mass = 0.0, 0.0
        if k is not None:
            if clamp:
                # the clamp holds the hook; the rope carries the hanging weight
                z_mass = -p.mass * p.g / k
            else:
                # the mass rests on the table; the rope carries the passive MTC force
                x_hook = -eq.f_mtc / k
        rig.place_origin(l0, x_hook)
        m, d = rig.model, rig.data
        d.qpos[m.jnt_qposadr[m.joint("hook").id]] = x_hook
        d.qpos[rig.mass_qpos] = z_mass
        self._start_muscle(sigma0)


class QuickReleaseTask(_PulleyTask):
    protocol_type = QuickRelease

    def setup(self) -> None:
        self._setup_pulley(clamp=True, table=False)

    def control(self, n: int, t: float) -> None:
        super().control(n, t)
        if t >= self.protocol.t_release - 1e-12:
            self.rig.set_clamp(False)  # type: ignore[attr-defined]

    def phase(self, t: float) -> int:
        return CLAMPED if t < self.protocol.t_release - 1e-12 else INERTIAL

    def describe(self, t, before, after):
        return "clamp released" if after == INERTIAL else super().describe(t, before, after)


class ConcentricTask(_PulleyTask):
    protocol_type = Concentric

    def setup(self) -> None:
        self._setup_pulley(clamp=False, table=True)

    def phase(self, t: float) -> int:
        return CLAMPED if self.rig.on_table() else INERTIAL  # type: ignore[attr-defined]

    def describe(self, t, before, after):
        if after == INERTIAL:
            return "lift-off: F_MTC exceeded the weight"
        if after == CLAMPED:
            return "touchdown on the table"
        return super().describe(t, before, after)


class CoContractionTask(Task):
    rig_type = AntagonistRig
    protocol_type = CoContraction

    def setup(self) -> None:
        rig: AntagonistRig = self.rig  # type: ignore[assignment]
        p: CoContraction = self.protocol
        unknown = sorted({n for n, _ in p.stimulations} - set(rig.muscle_names))
        if unknown:
            raise ValueError(
                f"CoContraction stimulates {unknown[0]!r}, which is not a muscle of the rig "
                f"(muscles: {', '.join(rig.muscle_names)})"
            )
        rig.set_elbow_angle(p.initial_angle)
        sig = {
            n: float(p.get_stimulation(n)(self.t0)) if self.initial_sigma is None else self.initial_sigma
            for n in rig.muscle_names
        }
        for n, s in sig.items():
            rig.set_stimulation(s, n)
        rig.hill.set_equilibrium(rig.data, sig)

    def schedule(self, t_steps: np.ndarray) -> None:
        rig = self.rig
        self._sigmas = [
            (int(rig.hill.ctrl_adr[rig.hill.index(n)]), np.asarray(self.protocol.get_stimulation(n)(t_steps), float))
            for n in rig.muscle_names
        ]

    def control(self, n: int, t: float) -> None:
        ctrl = self.rig.data.ctrl
        for adr, sig in self._sigmas:
            ctrl[adr] = sig[n]

    def phase(self, t: float) -> int:
        return INERTIAL


_TASKS: tuple[type[Task], ...] = (IsometricTask, IsotonicTask, QuickReleaseTask, ConcentricTask, CoContractionTask)


def task_for(rig: Rig, protocol, *, initial_sigma: float | None = None) -> Task:
    """The task that runs ``protocol`` on ``rig`` (``initial_sigma``: see :func:`run`)."""
    for cls in _TASKS:
        if isinstance(rig, cls.rig_type) and isinstance(protocol, cls.protocol_type):
            return cls(rig, protocol, initial_sigma=initial_sigma)
    supported = "; ".join(f"{c.rig_type.__name__}: {c.protocol_type.__name__}" for c in _TASKS)
    raise ValueError(f"protocol {type(protocol).__name__} cannot run on {type(rig).__name__} (supported: {supported})")


def default_rig_for(protocol) -> str:
    """Name of the rig that runs ``protocol`` (``isometric``, ``lever``, ``pulley``, ``antagonist``)."""
    for cls in _TASKS:
        if isinstance(protocol, cls.protocol_type):
            return cls.rig_type.name
    raise ValueError(f"no rig runs protocol {protocol!r}")


# ------------------------------------------------------------------------------------------
# the driver


@dataclass
class _Recording:
    n: int
    names: tuple[str, ...]
    state: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        for name in self.names:
            self.state[name] = np.full((self.n, 6), np.nan)  # act0, q, l_ce, l_mtc, v_mtc, sigma


@contextlib.contextmanager
def _captured_mujoco_warnings() -> Iterator[list[str]]:
    """Collect MuJoCo's warning texts instead of letting it print them and write MUJOCO_LOG.TXT."""
    messages: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: messages.append(str(msg).strip()))
    try:
        yield messages
    finally:
        mujoco.set_mju_user_warning(previous)


def _warnings(data: mujoco.MjData) -> list[str]:
    counts = np.asarray(data.warning.number)
    return [f"{mujoco.mjtWarning(k).name} ({int(c)}x)" for k, c in enumerate(counts) if c > 0]


def _check_start(rig: Rig, protocol) -> None:
    """The rest state every muscle starts from must be a muscle's (as in :func:`hillmj.simulate`)."""
    rig.forward()
    for name in rig.muscle_names:
        st = rig.muscle_state(name)
        reason = invalid_state_reason(rig.muscle(name), st.l_ce, st.l_mtc)
        if reason is not None:
            mode = getattr(protocol, "mode", type(protocol).__name__)
            raise ValueError(f"the initial state of muscle {name!r} of this {mode} protocol is outside the model's "
                             f"valid region: {reason}")  # fmt: skip


def run(
    rig: Rig,
    protocol,
    *,
    dt: float = 1e-3,
    t_eval=None,
    frame_times=None,
    on_frame: Callable[[Rig, float], None] | None = None,
    throw: bool = True,
    muscle: str | None = None,
    initial_sigma: float | None = None,
) -> SimulationResult:
    """Run a protocol on a MuJoCo rig.

    Args:
        rig: the rig (e.g. ``IsometricRig(muscle)``); its data are reset.
        protocol: a hillmj protocol object (or :class:`CoContraction` on the antagonist rig).
        dt: output interval [s] when ``t_eval`` is None (a multiple of the timestep).
        t_eval: sample times inside the protocol window (multiples of the timestep from t0).
        frame_times: times at which to call ``on_frame(rig, t)`` with the data up to date
            (for rendering); rounded to the step grid.
        on_frame: see ``frame_times``.
        throw: raise :class:`hillmj.SimulationError` on failure (default) instead of
            returning a truncated result with a failure status.
        muscle: whose trajectory the result holds (default: the first muscle); all muscles'
            results are in ``result.extra["muscles"]``.
        initial_sigma: the stimulation whose isometric equilibrium the muscle(s) start from
            (default σ(t0) of the protocol's stimulation, as :func:`hillmj.simulate`). The
            stimulation itself still follows the protocol from the first step; e.g. 0 starts
            at rest whatever σ(t0) is, as the stimulation reconstructions do (the counterpart
            of ``initial_state`` = the passive equilibrium in :func:`hillmj.simulate`).

    Returns:
        A :class:`hillmj.SimulationResult` with ``engine="mujoco"``; ``extra`` holds the rig
        readings per sample (``transducer_force_N``, positions), the rig and apparatus, the
        timestep and integrator, and for several muscles ``extra["muscles"]``.

    Raises:
        SimulationError: when a muscle became invalid (e.g. the timestep is too large; the
            message names the muscle and the time) or MuJoCo issued a warning.
        ValueError: when a muscle starts outside the model's valid region
            (:func:`hillmj.forces.invalid_state_reason`).
    """
    wall0 = _time.perf_counter()
    task = task_for(rig, protocol, initial_sigma=initial_sigma)
    t0, t1 = map(float, protocol.t_span)
    h = rig.timestep
    t_out = output_grid(protocol.t_span, t_eval, dt)
    steps_at = np.rint((t_out - t0) / h).astype(np.int64)
    off = np.abs(steps_at * h - (t_out - t0))
    if np.any(off > 1e-9 * max(1.0, abs(t1))):
        i = int(np.flatnonzero(off > 1e-9 * max(1.0, abs(t1)))[0])
        raise ValueError(
            f"sample time {t_out[i]!r} s is not on the MuJoCo step grid t0 + k*h with h = {h:g} s: "
            f"choose dt/t_eval as multiples of the timestep"
        )
    n_steps = int(np.rint((t1 - t0) / h))
    frames = (
        np.array([], dtype=np.int64)
        if frame_times is None
        else np.unique(np.clip(np.rint((np.asarray(frame_times, float) - t0) / h), 0, n_steps).astype(np.int64))
    )
    names = rig.muscle_names
    rec = _Recording(len(t_out), names)
    phases = np.full(len(t_out), -1, dtype=np.int8)
    events: list[Event] = []
    status, message = SolverStatus.SUCCESS, f"MuJoCo reached the end of the window ({n_steps} steps of {h:g} s)"
    failure: Exception | None = None
    i_out = 0
    i_frame = 0
    n_done = 0
    last_phase = None
    hint = f" (timestep {h:g} s, integrator {rig.integrator}; a smaller timestep may help)"
    task.schedule(t0 + h * np.arange(n_steps + 1))
    with _captured_mujoco_warnings() as mujoco_messages:
        rig.reset()
        rig.data.time = t0
        task.setup()
        rig.data.time = t0
        _check_start(rig, protocol)
        for n in range(n_steps + 1):
            t = t0 + n * h
            task.control(n, t)
            is_sample = i_out < len(t_out) and steps_at[i_out] == n
            is_frame = i_frame < len(frames) and frames[i_frame] == n
            if is_sample or is_frame:
                rig.forward()
                try:
                    rig.check(hint)
                except HillStateError as exc:
                    status, message, failure = SolverStatus.INVALID_STATE, str(exc), exc
                    break
                warn = _warnings(rig.data)
                if warn:
                    status = SolverStatus.INVALID_STATE
                    said = f" ({'; '.join(mujoco_messages)})" if mujoco_messages else ""
                    message = f"MuJoCo warned by t = {t:.6g} s: {', '.join(warn)}{said}{hint}"
                    break
                if is_sample:
                    for name in names:
                        st = rig.muscle_state(name)
                        rec.state[name][i_out] = (st.activation_state, st.q, st.l_ce, st.l_mtc, st.v_mtc, st.sigma)
                    for key, value in rig.extra().items():
                        rec.extra.setdefault(key, np.full(len(t_out), np.nan))[i_out] = value
                    ph = task.phase(t)
                    phases[i_out] = ph
                    if last_phase is not None and ph != last_phase:
                        events.append(
                            Event(t, task.describe(t, last_phase, ph), PHASE_NAMES[last_phase], PHASE_NAMES[ph])
                        )
                    last_phase = ph
                    i_out += 1
                if is_frame:
                    if on_frame is not None:
                        on_frame(rig, t)
                    i_frame += 1
            if n == n_steps:
                break
            mujoco.mj_step(rig.model, rig.data)
            n_done += 1
        counters = {name: rig.hill.counters(rig.data, name) for name in names}
    wall = _time.perf_counter() - wall0
    results = {}
    for name in names:
        results[name] = _result(
            rig, protocol, name, t_out[:i_out], rec.state[name][:i_out], phases[:i_out], rec.extra, i_out,
            tuple(events), status, message, counters[name], n_done, wall, h,
        )  # fmt: skip
    primary = muscle if muscle is not None else names[0]
    if primary not in results:
        raise KeyError(f"no muscle {primary!r} in the rig (muscles: {', '.join(names)})")
    result = results[primary]
    if len(names) > 1:
        result.extra["muscles"] = results
    if throw and status is not SolverStatus.SUCCESS:
        err = SimulationError(f"MuJoCo simulation of {protocol.mode} on the {rig.name} rig failed: {message}", result)
        raise err from failure
    return result


def _result(rig, protocol, name, t, state, phases, extra, n, events, status, message, counter, n_steps, wall, h):
    muscle = rig.muscle(name)
    if n:
        # q may exceed 1 by rounding (the plugin accepts up to 1 + 1e-6); mtc_forces wants (0, 1]
        forces = mtc_forces(muscle, state[:, 2], state[:, 3], state[:, 4], np.minimum(state[:, 1], 1.0))
        cols = (forces.F_MTC, forces.v_CE, forces.F_SEE, forces.F_PEE, forces.F_isom, forces.F_CE, forces.F_SDE)
        branch = forces.branch
    else:
        cols = tuple(np.empty(0) for _ in range(7))
        branch = np.empty(0, dtype=np.int8)
    stim = protocol.get_stimulation(name) if isinstance(protocol, CoContraction) else protocol.get_stimulation()
    info = {
        "rig": rig.name,
        "apparatus": rig.apparatus,
        "timestep_s": h,
        "integrator": rig.integrator,
        **{k: v[:n].copy() for k, v in extra.items()},
    }
    return SimulationResult(
        t=t.copy(),
        sigma=state[:, 5].copy() if n else np.asarray(stim(t), dtype=float),
        q=state[:, 1].copy(),
        activation_state=state[:, 0].copy(),
        l_CE=state[:, 2].copy(),
        v_CE=cols[1],
        l_MTC=state[:, 3].copy(),
        v_MTC=state[:, 4].copy(),
        F_MTC=cols[0],
        F_SEE=cols[2],
        F_PEE=cols[3],
        F_isom=cols[4],
        F_CE=cols[5],
        F_SDE=cols[6],
        branch=branch,
        phase=phases.copy(),
        events=events,
        status=status,
        message=message,
        stats=SolverStats(
            n_rhs=counter["evaluations"],
            n_steps=n_steps,
            n_rejected=0,
            n_no_real_root_steps=counter["no_real_root"],
            n_eccentric_steps=counter["eccentric"],
            wall_time_s=wall,
        ),
        muscle=muscle,
        protocol=protocol,
        engine="mujoco",
        extra=info,
    )
