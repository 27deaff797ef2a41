"""The MuJoCo rig as a stimulation-reconstruction engine: replay, ASM's fine model, OCP system.

Two objects put the rigs of :mod:`hillmj.mujoco` under :mod:`hillmj.reconstruction`:

* :class:`MujocoForwardModel` is a forward map σ samples on the recording grid -> rig output
  samples, with the call contract of :class:`~hillmj.reconstruction.ReferenceForwardModel`: the
  transducer force [N] of the isometric rig or the MTC length [m] on the pulley rig, starting
  at rest (the σ = 0 equilibrium at the experiment's length, whatever σ(t_0) is), σ linear
  between the samples. It is the ``engine=`` every reconstruction replays its σ on, and the
  ``fine=`` model of :func:`~hillmj.reconstruction.reconstruct_asm` (the engine is ASM's fine model
  when ``fine`` is not given).
* :class:`MujocoSystem` is the ``system=`` of :func:`~hillmj.reconstruction.reconstruct_ocp`: the
  adjoint OCP optimised through the rig. Its ``simulate`` runs the rig; its ``linearise`` runs
  the rig too and evaluates the reference model's analytic RK4 step Jacobians (those of
  :class:`~hillmj.reconstruction.MuscleSystem`) at the rig's states, read from MuJoCo at every sample.

The approximation of :class:`MujocoSystem`. J and every line-search value are the rig's own
(its residuals, replayed exactly). The gradient and the Gauss-Newton Hessian are those of the
discretised reference model linearised along the rig's trajectory, not derivatives of MuJoCo
(which has none for a plugin actuator). Where the rig follows the reference model, as the
ideal apparatus does to about 1e-6 of F_max, the Jacobians are those of the reference
trajectory up to that mismatch, so the gradient is the reference model's exact discrete-adjoint
gradient to about 1e-6 (relative) and the rig's J to about 2e-4 (the tests compare it with
finite differences of the rig's J). It stays a descent direction as long as the rig-reference
mismatch is small against the residual. When it is not (a realistic apparatus), Gauss-Newton
stops where the approximate direction no longer lowers the rig's J (message "no further
decrease along the Newton or gradient direction"), which is then not a stationary point of the
rig's J.

``linearise_along="reference"`` takes the Jacobians from the reference model's own trajectory
for the same σ instead: Gauss-Newton with the reference Jacobian and MuJoCo residuals. That is
the sounder choice where the rig's states are not states of the reference model. The isometric
rig's compliant transducer lets the MTC shorten by about 0.5 mm at 30 N while the reference
clamps l_MTC, so the rig's (a, l_CE) put at the clamped length stretch the tendon by that much,
and the Jacobians there belong to a force far from the rig's; Gauss-Newton along the rig then
stalls early (J 0.517 against 0.515 along the reference, synthetic Zajac recording). The
default ``"auto"`` therefore linearises along the reference for a compliant isometric
transducer and along the rig otherwise (the pulley rig's rope, hook and friction change l_MTC
and v_MTC, which are states of the reference lift).

Timing. MuJoCo holds ``ctrl`` constant over each step of length h (RK4 evaluates every stage
with it). By default (``hold="step_mean"``) each step gets the mean of the linear σ over it,
σ(t_n + h/2), which makes the hold second-order accurate: at h = 0.1 ms the replay agrees with
the reference model to 6e-7 F_max (isometric, RMS) against 1.4e-4 F_max with σ(t_n) at the
step start (``hold="step_start"``, :func:`hillmj.mujoco.run`'s plain convention, a lag of h/2).
The timestep must divide every sampling interval (500 Hz: 0.1, 0.2, 0.25, 0.4, 0.5, 1, 2 ms).

Only this module of :mod:`hillmj.reconstruction` imports MuJoCo.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..dynamics import CLAMPED
from ..equilibrium import find_equilibrium
from ..mujoco import IsometricRig, PulleyRig, Rig, apparatus_for, run
from ..params import Muscle
from ..protocols import Concentric, Isometric
from ..simulate import SimulationResult
from ..stimulation import Stimulation
from .errors import EngineError
from .muscle_ocp import CONCENTRIC, ISOMETRIC, PRESCRIBED, MuscleSystem, experiment_mode

__all__ = ["MujocoForwardModel", "MujocoSystem", "HOLDS", "LINEARISATIONS"]

HOLDS = ("step_mean", "step_start")
"""How σ (linear between samples) becomes MuJoCo's per-step ctrl: its mean over the step, or
its value at the step's start."""

LINEARISATIONS = ("auto", "rig", "reference")
"""Where :class:`MujocoSystem` evaluates the reference model's Jacobians: at the rig's states,
or along the reference model's own trajectory for the same σ; ``auto`` picks ``reference`` for
an isometric rig with a compliant transducer (its MTC length is not the reference's clamped
one) and ``rig`` otherwise."""

_GRID_TOL = 1e-9


def _grid(t) -> np.ndarray:
    try:
        t = np.array(t, dtype=float)
    except (TypeError, ValueError):
        raise EngineError("the time grid t is not numeric") from None
    if t.ndim != 1 or t.shape[0] < 2:
        raise EngineError(f"the time grid t must be one-dimensional with at least 2 samples, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise EngineError("the time grid t has non-finite samples")
    d = np.diff(t)
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0])
        raise EngineError(f"the time grid t must be strictly increasing: t[{i + 1}] = {t[i + 1]!r} s follows t[{i}]")
    t.setflags(write=False)
    return t


def _divisors(interval: float) -> str:
    """A few timesteps that divide ``interval``, in ms, for error messages."""
    out = []
    for k in (20, 10, 8, 5, 4, 2, 1):
        out.append(f"{interval / k * 1e3:.4g}")
    return ", ".join(out)


def _check_grid_on_steps(t: np.ndarray, h: float) -> None:
    k = (t - t[0]) / h
    off = np.abs(k - np.rint(k))
    bad = off > _GRID_TOL * np.maximum(1.0, np.abs(k))
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        d = float(t[i] - t[i - 1])
        raise EngineError(
            f"the MuJoCo timestep {h * 1e3:g} ms does not divide the sampling interval {d * 1e3:.6g} ms "
            f"(t[{i}] = {t[i]!r} s is not t[0] + k·h): choose a timestep that divides it, e.g. {_divisors(d)} ms"
        )


def _same_experiment(a, b, muscle: Muscle) -> bool:
    """Whether two protocols describe the same experiment (type, MTC length, mass, g)."""
    if type(a) is not type(b) or a.initial_length(muscle) != b.initial_length(muscle):
        return False
    return all(getattr(a, k, None) == getattr(b, k, None) for k in ("mass", "g"))


class MujocoForwardModel:
    """A MuJoCo rig as a forward map σ -> output, for replay and as ASM's fine model.

    The call contract of :class:`~hillmj.reconstruction.ReferenceForwardModel`: σ samples on the
    grid t, linear between the samples, clipped to [0, 1]; the experiment starts from the
    passive (σ = 0) equilibrium at its MTC length; the output is the isometric rig's
    transducer force F [N] (what a force transducer reads; the MTC force plus the inertia of
    the transducer's moving mass) or the MTC length l_MTC [m] of the concentric lift on the
    pulley rig. One rig (compiled model and data) is kept for all calls.

    Args:
        muscle: the muscle.
        protocol: ``hillmj.Isometric`` or ``hillmj.Concentric`` (its MTC length, mass, g; its
            stimulation is ignored).
        t: the recording grid [s].
        rig: a ready :class:`~hillmj.mujoco.IsometricRig` / :class:`~hillmj.mujoco.PulleyRig`
            of this muscle (then ``apparatus`` and ``timestep`` must be left at their
            defaults). Default: the protocol's rig built here.
        apparatus: ``"ideal"``, ``"realistic"`` or an apparatus object of the rig
            (:class:`~hillmj.mujoco.IsometricApparatus`, :class:`~hillmj.mujoco.PulleyApparatus`).
        timestep: MuJoCo timestep [s] (default: the rig's, 0.1 ms with RK4); it must divide
            every sampling interval.
        hold: ``"step_mean"`` (default) or ``"step_start"``; see the module docstring.

    Attributes:
        name: ``"mujoco"``. mode: ISOMETRIC (0) or CONCENTRIC (1). output_name:
        ``"force_N"`` or ``"l_mtc_m"``. n_calls: rig runs so far. wall_time_s: their total
        wall time [s]. rig: the rig. initial_state: (q, l_CE, l_MTC, v_MTC) of the start.

    Raises:
        EngineError: unsupported experiment, bad grid, a timestep that does not divide the
            sampling intervals, a rig of the wrong kind or of another muscle, an unknown hold.
    """

    name = "mujoco"

    def __init__(
        self,
        muscle: Muscle,
        protocol: Isometric | Concentric,
        t,
        *,
        rig: Rig | None = None,
        apparatus="ideal",
        timestep: float | None = None,
        hold: str = "step_mean",
    ):
        self.mode = experiment_mode(protocol)
        if self.mode == PRESCRIBED:
            raise EngineError(
                "the MuJoCo rigs have no servo that drives the MTC along a recorded length: replay a prescribed "
                "experiment on the reference engine"
            )
        self.muscle = muscle
        self.protocol = protocol
        self.t = _grid(t)
        if hold not in HOLDS:
            raise EngineError(f"hold = {hold!r} is invalid: expected one of {', '.join(HOLDS)}")
        self.hold = hold
        rig_type = IsometricRig if self.mode == ISOMETRIC else PulleyRig
        if rig is None:
            if isinstance(apparatus, str):
                try:
                    apparatus = apparatus_for(rig_type, apparatus)
                except ValueError as exc:
                    raise EngineError(str(exc)) from None
            elif not isinstance(apparatus, rig_type.apparatus_type):
                raise EngineError(
                    f"apparatus {apparatus!r} is invalid for the {rig_type.name} rig: expected 'ideal', 'realistic' "
                    f"or an apparatus object of type {rig_type.apparatus_type.__name__}"
                )
            if timestep is not None and not (isinstance(timestep, (int, float)) and math.isfinite(timestep)
                                             and timestep > 0):  # fmt: skip
                raise EngineError(f"timestep = {timestep!r} is invalid: expected a positive MuJoCo timestep in s")
            rig = rig_type(muscle, apparatus, timestep=timestep)
        else:
            if not isinstance(rig, rig_type):
                raise EngineError(
                    f"a {type(rig).__name__} cannot run {type(protocol).__name__}: expected a {rig_type.__name__}"
                )
            if timestep is not None or not (isinstance(apparatus, str) and apparatus == "ideal"):
                raise EngineError("pass either rig= or apparatus=/timestep= (they describe the same rig)")
            if rig.muscle() != muscle:
                raise EngineError("the rig's muscle differs from the muscle given: build the rig with this muscle")
        self.rig = rig
        _check_grid_on_steps(self.t, rig.timestep)
        self.output_name = "force_N" if self.mode == ISOMETRIC else "l_mtc_m"
        eq = find_equilibrium(muscle, protocol.initial_length(muscle), 0.0)
        protocol.check_start(muscle, eq.f_mtc)
        self.initial_state = np.array([eq.q, eq.l_ce, eq.l_mtc, 0.0])
        self.n_calls = 0
        self.wall_time_s = 0.0

    @property
    def timestep(self) -> float:
        """MuJoCo timestep h [s]."""
        return self.rig.timestep

    @property
    def apparatus(self):
        """The rig's apparatus setting."""
        return self.rig.apparatus

    def _sigma(self, sigma) -> np.ndarray:
        try:
            s = np.asarray(sigma, dtype=float)
        except (TypeError, ValueError):
            raise EngineError("σ is not numeric") from None
        if s.ndim == 2 and s.shape[1] == 1:
            s = s[:, 0]
        if s.shape != self.t.shape:
            raise EngineError(f"σ has shape {s.shape}, expected one sample per grid time {self.t.shape}")
        if not np.all(np.isfinite(s)):
            raise EngineError(f"σ has a non-finite sample at index {int(np.flatnonzero(~np.isfinite(s))[0])}")
        return np.clip(s, 0.0, 1.0)

    def simulate(self, sigma) -> SimulationResult:
        """The rig's full trajectory for σ samples on the grid, from the passive equilibrium.

        ``protocol`` and ``sigma`` of the result are the plain linear σ; ``extra["ctrl"]``
        holds the ctrl MuJoCo applied in the step starting at each sample.
        """
        s = self._sigma(sigma)
        t = self.t
        stim = Stimulation.samples(t, s, hold="linear")
        span = (float(t[0]), float(t[-1]))
        # σ(t + h/2) held over [t, t + h) is the mean of the linear σ over the step
        shift = 0.5 * self.rig.timestep if self.hold == "step_mean" else 0.0
        applied = stim if shift == 0.0 else Stimulation.samples(t - shift, s, hold="linear")
        protocol = dataclasses.replace(self.protocol, stimulation=applied, t_span=span)
        r = run(self.rig, protocol, t_eval=t, initial_sigma=0.0)
        self.n_calls += 1
        self.wall_time_s += r.stats.wall_time_s
        extra = {**r.extra, "ctrl": r.sigma, "hold": self.hold}
        return dataclasses.replace(
            r, sigma=s.copy(), protocol=dataclasses.replace(self.protocol, stimulation=stim, t_span=span), extra=extra
        )

    def output(self, result: SimulationResult) -> np.ndarray:
        """The measured output of a rig result: transducer force [N] or l_MTC [m]."""
        if self.mode == ISOMETRIC:
            return np.asarray(result.extra["transducer_force_N"], dtype=float)
        return np.asarray(result.l_MTC, dtype=float)

    def __call__(self, sigma) -> np.ndarray:
        return self.output(self.simulate(sigma))

    def replay(self, stimulation: Stimulation) -> np.ndarray:
        """The rig's output on the grid for an exact stimulation (e.g. a recording's known
        truth), held per MuJoCo step at its value at the step's start."""
        span = (float(self.t[0]), float(self.t[-1]))
        protocol = dataclasses.replace(self.protocol, stimulation=stimulation, t_span=span)
        r = run(self.rig, protocol, t_eval=self.t, initial_sigma=0.0)
        self.n_calls += 1
        self.wall_time_s += r.stats.wall_time_s
        return self.output(r)

    def __repr__(self) -> str:
        mode = "isometric" if self.mode == ISOMETRIC else "concentric"
        return (
            f"MujocoForwardModel({mode}, {self.rig.name} rig, timestep {self.timestep:g} s, {self.rig.integrator}, "
            f"{self.t.shape[0]} samples, hold {self.hold})"
        )


class MujocoSystem:
    """The adjoint OCP's system (``reconstruct_ocp(system=...)``) optimised through a MuJoCo rig.

    ``simulate(U)`` runs the rig (states: the activation state and l_CE, plus l_MTC and v_MTC
    for the lift, read from MuJoCo at the samples; output: the rig's transducer force or MTC
    length). ``linearise(U)`` runs the rig and returns the reference model's RK4 step
    Jacobians (:meth:`hillmj.reconstruction.MuscleSystem.linearise_along`) evaluated at those states
    (or along the reference model's own trajectory, ``linearise_along="reference"``), with the
    rig's output; ``adjoint`` and ``tangent`` are the reference model's sweeps over them. See
    the module docstring for what the gradient is.

    Args:
        muscle, protocol, t: as :class:`MujocoForwardModel`.
        rig, apparatus, timestep, hold: as :class:`MujocoForwardModel` (ignored with ``forward``).
        forward: an existing :class:`MujocoForwardModel` to run (e.g. the one also used as the
            engine, so that one rig serves both).
        linearise_along: ``"auto"`` (default), ``"rig"`` or ``"reference"``, see
            :data:`LINEARISATIONS`.

    Attributes:
        forward: the :class:`MujocoForwardModel`. reference: the
        :class:`~hillmj.reconstruction.MuscleSystem` whose Jacobians are used. t, n_controls,
        n_outputs, n_states, state_names, output_name, mode: the system interface.
        linearise_along_mode: ``"rig"`` or ``"reference"`` (``auto`` resolved).
        n_simulations, n_linearisations: calls so far.
    """

    def __init__(
        self,
        muscle: Muscle,
        protocol: Isometric | Concentric,
        t,
        *,
        rig: Rig | None = None,
        apparatus="ideal",
        timestep: float | None = None,
        hold: str = "step_mean",
        forward: MujocoForwardModel | None = None,
        linearise_along: str = "auto",
    ):
        if linearise_along not in LINEARISATIONS:
            raise EngineError(
                f"linearise_along = {linearise_along!r} is invalid: expected one of {', '.join(LINEARISATIONS)}"
            )
        if forward is None:
            forward = MujocoForwardModel(muscle, protocol, t, rig=rig, apparatus=apparatus, timestep=timestep,
                                         hold=hold)  # fmt: skip
        else:
            if not isinstance(forward, MujocoForwardModel):
                raise EngineError(f"forward must be a MujocoForwardModel, got {type(forward).__name__}")
            if forward.muscle != muscle or not _same_experiment(forward.protocol, protocol, muscle):
                raise EngineError("forward was built for another muscle or experiment")
            if forward.t.shape != np.shape(t) or not np.array_equal(forward.t, np.asarray(t, dtype=float)):
                raise EngineError("forward was built for another time grid")
        self.forward = forward
        self.reference = MuscleSystem(muscle, protocol, forward.t)
        if linearise_along == "auto":
            compliant = forward.mode == ISOMETRIC and forward.apparatus.transducer_stiffness is not None
            linearise_along = "reference" if compliant else "rig"
        self.linearise_along_mode = linearise_along
        self.t = self.reference.t
        self.mode = self.reference.mode
        self.n_controls = 1
        self.n_outputs = 1
        self.output_name = forward.output_name
        self.state_names = self.reference.state_names
        self.l_mtc = self.reference.l_mtc
        self.n_simulations = 0
        self.n_linearisations = 0

    @property
    def n_states(self) -> int:
        return self.reference.n_states

    def states(self, result: SimulationResult) -> np.ndarray:
        """The reference model's state X (N+1, n) read from a rig result.

        For the lift, samples with the mass on the table (phase CLAMPED) are put exactly on it
        (l_MTC = l_MTC,0, v_MTC = 0), so that the reference model's phase logic sees them there
        despite the contact's micrometre give.
        """
        cols = [result.activation_state, result.l_CE]
        if self.mode == CONCENTRIC:
            on = np.asarray(result.phase) == CLAMPED
            cols += [np.where(on, self.l_mtc, result.l_MTC), np.where(on, 0.0, result.v_MTC)]
        return np.ascontiguousarray(np.column_stack(cols), dtype=float)

    def _rig(self, U):
        r = self.forward.simulate(np.asarray(U, dtype=float).reshape(-1))
        return self.states(r), np.ascontiguousarray(self.forward.output(r)[:, None])

    def simulate(self, U) -> tuple[np.ndarray, np.ndarray]:
        """States X (N+1, n) and output Y (N+1, 1) of the rig for stimulation samples U."""
        self.n_simulations += 1
        return self._rig(U)

    def linearise(self, U):
        """Sweep buffers (X, Y, Φ, Γ_a, Γ_b, C, D): the rig's X and Y, the reference model's
        Jacobians along the rig's (or its own) trajectory."""
        self.n_linearisations += 1
        X, Y = self._rig(U)
        U = np.ascontiguousarray(np.asarray(U, dtype=float).reshape(-1, 1))
        if self.linearise_along_mode == "rig":
            _, _, PHI, GA, GB, OC, OD = self.reference.linearise_along(U, X)
        else:
            _, _, PHI, GA, GB, OC, OD = self.reference.linearise(U)
        return X, Y, PHI, GA, GB, OC, OD

    def adjoint(self, bufs, dJ_dY):
        return self.reference.adjoint(bufs, dJ_dY)

    def tangent(self, bufs, dU):
        return self.reference.tangent(bufs, dU)

    def __repr__(self) -> str:
        return f"MujocoSystem({self.forward!r}, linearised along the {self.linearise_along_mode})"
