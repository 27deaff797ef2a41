"""The hillmj tracking environments (``HillIsometric-v0``, ``HillIsotonic-v0``, ...).

All share :class:`~hillmj.envs.base.HillTrackingEnv`: read its arguments below once.

Common arguments (keyword-only, with defaults):

=====================  =================  ===========================================================
argument               default            meaning
=====================  =================  ===========================================================
``preset``             "piglet_soleus"    muscle preset (:func:`hillmj.load_muscle`)
``activation``         "start"            activation variant (hatze, zajac, model1..model5b, ...)
``muscle_parameters``  None               dict of flat parameter overrides, e.g. {"f_max": 35.0}
``backend``            "mujoco"           "mujoco" (the MJCF rig) or "reference" (the hillmj model: faster,
                                          for cross-checks and quick training)
``rig``                "ideal"            MuJoCo apparatus: "ideal" (reproduces the reference) or "realistic"
``mujoco_timestep``    per task           MuJoCo timestep [s] (see hillmj.envs.mujoco_backend)
``target``             "generated"        "generated", a recording CSV path, or a Recording
``pattern``            None               stimulation pattern of generated targets (pulse, ramp,
                                          plateau, doublet, steps; None = random)
``max_level``          1.0                largest stimulation of generated targets
``target_noise``       0.0                std of measurement noise added to generated targets [N or m]
``observation_noise``  0.0                std of noise on the measured output in observations
``control_dt``         0.01               control interval [s] (σ is held over it)
``frame_skip``         None               MuJoCo steps per control interval (default control_dt/timestep)
``lookahead``          0.05               target window ahead of now [s] (covers the EMD, ~20-50 ms)
``error_history``      0                  past tracking errors observed (see below)
``duration``           per task           episode length [s] (a recording sets it)
``w_tracking``         1.0                weight of the squared normalised tracking error
``w_effort``           1e-3               weight of mean σ²
``w_smoothness``       1e-2               weight of mean (σ_k - σ_{k-1})²
``rtol``               1e-6               integrator tolerance of the reference backend
``render_mode``        None               None or "rgb_array"
``protocol_options``   None               task options (l_mtc_rel, load, mass, ...; see each task)
=====================  =================  ===========================================================

Reward (per step): ``reward_tracking + reward_effort + reward_smoothness`` with
``reward_tracking = -w_tracking·((y - ȳ)/s)²`` (s = F_max for force tasks, 0.1·l_MTC,ref for length
tasks), ``reward_effort = -w_effort·mean(σ²)`` and ``reward_smoothness = -w_smoothness·mean(Δσ²)``;
every term is also in ``info``.

Observation: each task's table below; with ``error_history = E > 0`` E entries follow it, the
tracking errors 100·(ȳ - y)/s of the last E control intervals, newest first (0 before the
episode's first steps): a misfit of 1 % of s is 1, so that feedback on noise-level errors needs
no large weights in the policy.

Start state: the passive (σ = 0) electro-mechanical equilibrium at the protocol's start length.
Episode end: ``terminated`` after the last control interval of the trajectory (the elapsed
fraction is observed, so the end is part of the task); never truncated by the environment.

Version history: v0 — initial release.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from hillmj.protocols import Concentric, Isometric, Isotonic, QuickRelease
from hillmj.stimulation import Stimulation
from hillmj.targets import random_stimulation

from .base import HillTrackingEnv

__all__ = ["HillIsometricEnv", "HillIsotonicEnv", "HillQuickReleaseEnv", "HillConcentricEnv", "HillAntagonistEnv"]


def _rel_length(env: HillTrackingEnv, m) -> float:
    return (m["l_MTC"] - env.protocol.initial_length(env.muscle)) / env.muscle.ce.l_ce_opt


def _rel_velocity(env: HillTrackingEnv, m) -> float:
    return m["v_MTC"] / (10.0 * env.muscle.ce.l_ce_opt)


class HillIsometricEnv(HillTrackingEnv):
    """Track a force with one Hill muscle clamped at a fixed MTC length (thesis Ch 4/7).

    ## Description
    The MTC is held between a fixed origin and a force transducer at ``l_mtc_rel``·l_MTC,ref.
    The agent sets the stimulation every ``control_dt`` so that F_MTC follows the target.

    ## Action space
    ``Box(0, 1, (1,), float32)``: stimulation σ of the muscle for the next control interval.

    ## Observation space
    ``Box(-100, 100, (5 + L,), float32)``, L = round(lookahead/control_dt):

    ===========  =====================================  ==========
    index        observation                            unit
    ===========  =====================================  ==========
    0            measured F_MTC / F_max                 -
    1            target F_MTC(t) / F_max                -
    2 … 1+L      target F_MTC(t + k·control_dt)/F_max   -
    2+L          l_MTC / l_MTC,ref - 1                  -
    3+L          elapsed fraction of the episode        -
    4+L          previous σ                             -
    ===========  =====================================  ==========

    ## Arguments
    Common arguments: see :mod:`hillmj.envs.tasks`. ``protocol_options``: ``l_mtc_rel``
    (default 1.0) or ``l_mtc`` [m], or ``l_mtc_rel_range=(lo, hi)`` to draw the length
    uniformly per episode (one policy for all thesis lengths). Default duration 1.6 s (the
    thesis' isometric cycle).
    """

    output: ClassVar[str] = "force"
    extra_names: ClassVar[tuple[str, ...]] = ("l_mtc_rel_minus_one",)
    default_duration: ClassVar[float] = 1.6

    def _make_protocol(self, t_span):
        opts = {"l_mtc_rel": 1.0, **self._options}
        self._range = opts.pop("l_mtc_rel_range", None)
        if self._range is not None:
            lo, hi = (float(x) for x in self._range)
            if not (0 < lo <= hi):
                raise ValueError(f"l_mtc_rel_range = {self._range!r} is invalid: expected (lo, hi) with 0 < lo <= hi")
            self._range = (lo, hi)
            opts["l_mtc_rel"] = 0.5 * (lo + hi)
        if self.recording is not None:
            if "l_mtc" in self.recording.meta and "l_mtc_rel" not in self._options:
                opts = {"l_mtc": float(self.recording.meta["l_mtc"])}
            elif "l_mtc_rel" in self.recording.meta and "l_mtc_rel" not in self._options:
                opts["l_mtc_rel"] = float(self.recording.meta["l_mtc_rel"])
        return Isometric(t_span=t_span, **opts)

    def _episode_protocol(self):
        if self._range is None:
            return self.protocol
        return dataclasses.replace(self.protocol, l_mtc_rel=float(self.np_random.uniform(*self._range)), l_mtc=None)

    def _extras(self, m):
        return (m["l_MTC"] / self.muscle.l_mtc_ref - 1.0,)


class HillIsotonicEnv(HillTrackingEnv):
    """Track a force against a servo lever with a set load (thesis Ch 5.1.2).

    ## Description
    A stop holds the initial length until F_MTC reaches ``load``; the MTC then shortens at
    F_MTC = load; from ``t_ramp`` the lever lengthens the MTC back to the stop at ``v_ramp``.

    ## Action space
    ``Box(0, 1, (1,), float32)``: stimulation σ.

    ## Observation space
    ``Box(-100, 100, (6 + L,), float32)``:

    ===========  ======================================  =============
    index        observation                             unit
    ===========  ======================================  =============
    0            measured F_MTC / F_max                  -
    1 … 1+L      target F_MTC(t + k·dt) / F_max          -
    2+L          (l_MTC - l_MTC,0) / l_CE,opt            -
    3+L          v_MTC / (10 l_CE,opt)                   s
    4+L          elapsed fraction                        -
    5+L          previous σ                              -
    ===========  ======================================  =============

    ## Arguments
    ``protocol_options``: ``load`` [N] (default 10), ``l_mtc_rel`` (1.0), ``t_ramp`` [s] (1.1),
    ``v_ramp`` [m/s] (0.05). Default duration 1.6 s.
    """

    output: ClassVar[str] = "force"
    extra_names: ClassVar[tuple[str, ...]] = ("l_mtc_rel_change", "v_mtc_rel")
    default_duration: ClassVar[float] = 1.6

    def _make_protocol(self, t_span):
        opts = {"load": 10.0, **self._options}
        return Isotonic(t_span=t_span, **opts)

    def _extras(self, m):
        return (_rel_length(self, m), _rel_velocity(self, m))


class HillQuickReleaseEnv(HillTrackingEnv):
    """Track the MTC length after a quick release against a hanging mass (thesis Ch 5.1.3).

    ## Description
    A clamp holds the MTC until ``t_release``; then the mass hangs freely from it
    (d²l_MTC/dt² = g - F_MTC/mass). The agent activates the muscle so that l_MTC (the mass
    position) follows the target.

    ## Action space
    ``Box(0, 1, (1,), float32)``: stimulation σ.

    ## Observation space
    ``Box(-100, 100, (6 + L,), float32)``:

    ===========  ==============================================  =====
    index        observation                                     unit
    ===========  ==============================================  =====
    0            measured (l_MTC - l_MTC,0) / (0.1 l_MTC,ref)     -
    1 … 1+L      target (l̄_MTC(t + k·dt) - l_MTC,0)/(0.1 l_ref)  -
    2+L          (l_MTC - l_MTC,0) / l_CE,opt                     -
    3+L          v_MTC / (10 l_CE,opt)                            s
    4+L          elapsed fraction                                 -
    5+L          previous σ                                       -
    ===========  ==============================================  =====

    ## Arguments
    ``protocol_options``: ``mass`` [kg] (0.6), ``l_mtc_rel`` (1.0), ``t_release`` [s] (0.2).
    Default duration 0.5 s.
    """

    output: ClassVar[str] = "length"
    extra_names: ClassVar[tuple[str, ...]] = ("l_mtc_rel_change", "v_mtc_rel")
    default_duration: ClassVar[float] = 0.5

    def _make_protocol(self, t_span):
        return QuickRelease(t_span=t_span, **self._options)

    def _extras(self, m):
        return (_rel_length(self, m), _rel_velocity(self, m))


class HillConcentricEnv(HillTrackingEnv):
    """Track the MTC length while lifting a mass from a table (thesis Ch 5.1.4, Ch 9).

    ## Description
    The mass rests on a table until F_MTC exceeds its weight; then it is lifted
    (d²l_MTC/dt² = g - F_MTC/mass) and the table stops it again on the way down.

    ## Action space
    ``Box(0, 1, (1,), float32)``: stimulation σ.

    ## Observation space
    as :class:`HillQuickReleaseEnv`.

    ## Arguments
    ``protocol_options``: ``mass`` [kg] (0.1), ``l_mtc_rel`` (0.97). Default duration 1.0 s.
    A recording target (``l_mtc_m`` column) sets the mass and length from its metadata.
    """

    output: ClassVar[str] = "length"
    extra_names: ClassVar[tuple[str, ...]] = ("l_mtc_rel_change", "v_mtc_rel")
    default_duration: ClassVar[float] = 1.0

    def _make_protocol(self, t_span):
        opts = dict(self._options)
        if self.recording is not None:
            for key in ("mass", "l_mtc_rel"):
                if key in self.recording.meta and key not in opts:
                    opts[key] = float(self.recording.meta[key])
        return Concentric(t_span=t_span, **opts)

    def _extras(self, m):
        return (_rel_length(self, m), _rel_velocity(self, m))


class HillAntagonistEnv(HillTrackingEnv):
    """Track an elbow angle with a flexor and an extensor Hill muscle (the antagonist rig).

    ## Description
    Two Hill muscles act on opposite sides of an elbow-like hinge carrying a forearm mass
    (``models/antagonist.xml``). The agent sets both stimulations; the elbow angle should
    follow the target. Co-contraction stiffens the joint: the same angle can be held with
    different pairs (σ_flexor, σ_extensor).

    Targets: a recording cannot be used (there is no recording format for angles); generated
    targets draw one stimulation pattern per muscle (levels up to ``max_level``, default 0.3,
    above the resting tone) and run them on the rig itself, because the reference model has no
    hinge: this task exists on the MuJoCo backend only (``backend="reference"`` is refused).

    ## Action space
    ``Box(0, 1, (2,), float32)``: σ of (flexor, extensor).

    ## Observation space
    ``Box(-100, 100, (5 + L,), float32)``:

    ===========  ======================================  =====
    index        observation                             unit
    ===========  ======================================  =====
    0            measured elbow angle                    rad
    1 … 1+L      target angle at t + k·dt                rad
    2+L          angular velocity / 10                   rad/s
    3+L          elapsed fraction                        -
    4+L … 5+L    previous σ (flexor, extensor)           -
    ===========  ======================================  =====

    Reward: as the common reward with the angle error in radians (scale 1 rad).

    ## Arguments
    Common arguments (``backend`` must be "mujoco"); ``tone`` (0.04): both muscles' resting
    stimulation at the start. Default duration 2.0 s, control interval 10 ms, MuJoCo RK4 at
    1 ms (0.26 mrad from 0.2 ms steps on the target of seed 2, the largest of seeds 0-2; tested).
    """

    output: ClassVar[str] = "angle"
    n_muscles: ClassVar[int] = 2
    extra_names: ClassVar[tuple[str, ...]] = ("angular_velocity_scaled",)
    default_duration: ClassVar[float] = 2.0

    def __init__(self, *, tone: float = 0.04, max_level: float = 0.3, **kwargs):
        if kwargs.get("backend", "mujoco") != "mujoco":
            raise ValueError(
                f"backend = {kwargs['backend']!r} is invalid for HillAntagonistEnv: the reference model has no hinge, "
                "so the antagonist task runs on the MuJoCo rig only (backend='mujoco')"
            )
        if not (0.0 <= float(tone) <= 1.0):
            raise ValueError(f"tone = {tone!r} is invalid: expected a stimulation in [0, 1]")
        if kwargs.get("target", "generated") != "generated":
            raise ValueError("target is invalid for HillAntagonistEnv: only generated targets exist for joint angles")
        self.tone = float(tone)
        # the rig's own muscles (models/antagonist.xml: mus01, f_max 1420 N on a 0.264 m path) unless
        # the caller chose one; a 6 cm piglet soleus on that path would start at 400 % tendon strain
        self.muscle_chosen = any(k in kwargs for k in ("preset", "activation", "muscle_parameters"))
        super().__init__(max_level=max_level, **kwargs)
        self.scale = 1.0

    def _make_protocol(self, t_span):
        return None

    def _make_backend(self):
        from .mujoco_backend import AntagonistBackend

        return AntagonistBackend(self, rig=self.rig, frame_skip=self.frame_skip, timestep=self.mujoco_timestep)

    def _measured_output(self, m):
        return m["angle"]

    def _normalise(self, y):
        return np.asarray(y)

    def _extras(self, m):
        return (m["angular_velocity"] / 10.0,)

    def _draw_target(self):
        times = self.times
        stims, sigmas, descs = [], [], []
        for _ in range(self.n_muscles):
            stim, desc = random_stimulation(
                self.np_random, (float(times[0]), float(times[-1])), self.pattern, self.max_level
            )
            # the pattern rides on the resting tone, within [0, 1]
            stim = Stimulation(stim.kind, stim.times, np.clip(stim.values + self.tone, 0.0, 1.0))
            stims.append(stim)
            sigmas.append(stim(times))
            descs.append(desc)
        values = self.backend.trajectory(stims, times)
        if self.target_noise:
            values = values + self.np_random.normal(0.0, self.target_noise, values.shape)
        full = np.empty(self.n_steps + 1 + self.n_lookahead)
        full[: self.n_steps + 1] = values
        full[self.n_steps + 1 :] = values[-1]
        return full, np.stack(sigmas, axis=1), "flexor " + descs[0] + "; extensor " + descs[1]
