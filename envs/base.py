"""The common machinery of the hillmj tracking environments.

An episode is one trajectory: the agent chooses the stimulation σ ∈ [0, 1] of each muscle for
each control interval so that the rig's measured output follows a target trajectory. The
target comes from a recording (CSV of the reconstruction workflow) or from a seeded generator
of plausible stimulation patterns pushed through the reference model, optionally with
measurement noise; a generated target knows the stimulation that produced it
(``info["target_sigma"]`` at reset), which is what the RL baseline is scored against.

Subclasses set the protocol (rig and experiment), the tracked output and the observation
extras; see :mod:`hillmj.envs.tasks` for the concrete environments and their documentation.
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import hillmj
from hillmj.params import Muscle
from hillmj.protocols import Protocol
from hillmj.recordings import Recording, read_recording
from hillmj.simulate import simulate
from hillmj.targets import PATTERNS, random_stimulation
from hillmj.validation import nonnegative, positive

from .backends import Backend, ReferenceBackend

__all__ = ["HillTrackingEnv", "BACKENDS"]

BACKENDS = ("reference", "mujoco")
OBS_BOUND = 100.0


def checked_action(action, n_muscles: int) -> np.ndarray:
    """An action as σ per muscle: the right shape, finite, in [0, 1] up to float32 round-off."""
    a = np.asarray(action, dtype=float).reshape(-1)
    if a.shape != (n_muscles,):
        raise ValueError(f"action has shape {np.shape(action)}, expected ({n_muscles},)")
    if not np.all(np.isfinite(a)) or a.min() < -1e-6 or a.max() > 1 + 1e-6:
        raise ValueError(f"action {a.tolist()} is invalid: expected stimulations in [0, 1]")
    return np.minimum(np.maximum(a, 0.0), 1.0)  # only float32 round-off is removed here


def warn_if_cut(name: str, k: int, limit: int, n_steps: int) -> None:
    """Warn at a reset after exactly the registered TimeLimit of a longer episode.

    Gymnasium's TimeLimit cut the episode short (the environment cannot see the wrapper): say so
    instead of letting a caller train on parts of episodes.
    """
    if k == limit < n_steps:
        warnings.warn(
            f"{name} episode reset after {limit} of its {n_steps} steps: Gymnasium's TimeLimit is registered at "
            f"{limit}; pass max_episode_steps={n_steps} to gymnasium.make",
            stacklevel=3,
        )


class HillTrackingEnv(gym.Env):
    """Base class; see the subclasses' docstrings for the task, spaces and arguments."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}
    output: ClassVar[str] = "force"  # "force" or "length": what is tracked
    n_muscles: ClassVar[int] = 1
    default_duration: ClassVar[float] = 1.6
    #: names of extra observation entries after the common ones (see _extras)
    extra_names: ClassVar[tuple[str, ...]] = ()

    def __init__(
        self,
        *,
        preset: str = "piglet_soleus",
        activation: str = "start",
        muscle_parameters: dict[str, float] | None = None,
        backend: str = "mujoco",
        rig: str = "ideal",
        mujoco_timestep: float | None = None,
        target: str | Path | Recording = "generated",
        pattern: str | None = None,
        max_level: float = 1.0,
        target_noise: float = 0.0,
        observation_noise: float = 0.0,
        control_dt: float = 0.01,
        frame_skip: int | None = None,
        lookahead: float = 0.05,
        error_history: int = 0,
        duration: float | None = None,
        w_tracking: float = 1.0,
        w_effort: float = 1e-3,
        w_smoothness: float = 1e-2,
        rtol: float = 1e-6,
        render_mode: str | None = None,
        protocol_options: dict[str, Any] | None = None,
    ):
        if backend not in BACKENDS:
            raise ValueError(f"backend = {backend!r} is invalid: expected one of {', '.join(BACKENDS)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r} is invalid: expected None or 'rgb_array'")
        if render_mode == "rgb_array" and backend != "mujoco":
            raise ValueError(
                "render_mode = 'rgb_array' needs backend = 'mujoco': the reference model has no scene to render"
            )
        if pattern is not None and pattern not in PATTERNS:
            raise ValueError(f"pattern = {pattern!r} is invalid: expected None or one of {', '.join(PATTERNS)}")
        self.control_dt = positive(type(self).__name__, "control_dt", control_dt, "s")
        self.lookahead = nonnegative(type(self).__name__, "lookahead", lookahead, "s")
        if isinstance(error_history, bool) or not isinstance(error_history, (int, np.integer)) or error_history < 0:
            raise ValueError(
                f"error_history = {error_history!r} is invalid: expected a whole number of past control intervals >= 0"
            )
        self.error_history = int(error_history)
        self.target_noise = nonnegative(type(self).__name__, "target_noise", target_noise, "output units (N or m)")
        self.observation_noise = nonnegative(
            type(self).__name__, "observation_noise", observation_noise, "output units (N or m)"
        )
        for name, w in (("w_tracking", w_tracking), ("w_effort", w_effort), ("w_smoothness", w_smoothness)):
            nonnegative(type(self).__name__, name, w, "reward weight units")
        if not (0.0 < float(max_level) <= 1.0):
            raise ValueError(f"max_level = {max_level!r} is invalid: expected a stimulation level in (0, 1]")
        self.w_tracking, self.w_effort, self.w_smoothness = float(w_tracking), float(w_effort), float(w_smoothness)
        self.backend_name = backend
        self.rig = rig
        self.render_mode = render_mode
        self.pattern = pattern
        self.max_level = float(max_level)
        self.rtol = float(rtol)
        self.frame_skip = frame_skip
        self.mujoco_timestep = mujoco_timestep
        self.muscle: Muscle = hillmj.load_muscle(preset, activation=activation, **(muscle_parameters or {}))
        self._options = dict(protocol_options or {})
        # a recording fixes the target (and the window); otherwise targets are generated per episode
        self.recording: Recording | None = None
        if isinstance(target, Recording):
            self.recording = target
        elif isinstance(target, (str, Path)) and str(target) != "generated":
            self.recording = read_recording(target)
        elif str(target) != "generated":
            raise ValueError(f"target = {target!r} is invalid: expected 'generated', a recording path or a Recording")
        if self.recording is not None:
            self._check_recording(self.recording)
            t0, t1 = float(self.recording.t[0]), float(self.recording.t[-1])
        else:
            t0, t1 = 0.0, float(duration) if duration is not None else self.default_duration
        if duration is not None and self.recording is not None and abs(float(duration) - (t1 - t0)) > 1e-9:
            raise ValueError(
                f"duration = {duration!r} conflicts with the recording's span {t1 - t0:g} s; omit duration"
            )
        positive(type(self).__name__, "duration", t1 - t0, "s")
        self.n_steps = int(round((t1 - t0) / self.control_dt))
        if self.n_steps < 2:
            raise ValueError(
                f"control_dt = {control_dt!r} is invalid: expected at most half the episode duration {t1 - t0:g} s"
            )
        self.times = t0 + self.control_dt * np.arange(self.n_steps + 1)
        self.n_lookahead = int(round(self.lookahead / self.control_dt))
        self.protocol: Protocol = self._make_protocol((t0, float(self.times[-1])))
        self.scale = {"force": self.muscle.ce.f_max, "length": 0.1 * self.muscle.l_mtc_ref}.get(self.output, 1.0)
        n_obs = 1 + (1 + self.n_lookahead) + len(self.extra_names) + 1 + self.n_muscles + self.error_history
        # every entry is normalised to O(1); the bound only guards against a broken simulation
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(n_obs,), dtype=np.float32)
        self.action_space = spaces.Box(0.0, 1.0, shape=(self.n_muscles,), dtype=np.float32)
        self.backend: Backend = self._make_backend()
        self._obs = np.zeros(n_obs, dtype=np.float32)
        self._target = np.zeros(self.n_steps + 1 + self.n_lookahead)
        self._target_sigma: np.ndarray | None = None
        self._prev = np.zeros(self.n_muscles)
        self._errors = np.zeros(self.error_history)  # newest first, in % of the task scale
        self._k = 0

    # -- hooks for subclasses ----------------------------------------------------------------

    def _make_protocol(self, t_span: tuple[float, float]) -> Protocol:  # pragma: no cover - abstract
        raise NotImplementedError

    def _extras(self, m: dict[str, float]) -> tuple[float, ...]:
        return ()

    def _episode_protocol(self) -> Protocol:
        """The protocol of the next episode (tasks with randomised set-ups override this)."""
        return self.protocol

    def _measured_output(self, m: dict[str, float]) -> float:
        return m["F_MTC"] if self.output == "force" else m["l_MTC"]

    def _make_backend(self) -> Backend:
        if self.backend_name == "reference":
            return ReferenceBackend(self.muscle, self.protocol, rtol=self.rtol)
        from .mujoco_backend import MujocoBackend

        return MujocoBackend(self, rig=self.rig, frame_skip=self.frame_skip, timestep=self.mujoco_timestep)

    def _check_recording(self, rec: Recording) -> None:
        col = "force_N" if self.output == "force" else "l_mtc_m"
        if (rec.force if self.output == "force" else rec.l_mtc) is None:
            raise ValueError(
                f"target recording {rec.source or ''} has no {col} column, which {type(self).__name__} tracks"
            )

    # -- targets -------------------------------------------------------------------------------

    def _draw_target(self) -> tuple[np.ndarray, np.ndarray | None, str]:
        times = self.times
        n_total = self.n_steps + 1 + self.n_lookahead
        if self.recording is not None:
            rec = self.recording
            values = np.interp(times, rec.t, self.recording.output())
            sigma = np.interp(times, rec.t, rec.sigma) if rec.sigma is not None else None
            desc = f"recording {rec.source}"
        else:
            stim, desc = random_stimulation(
                self.np_random, (float(times[0]), float(times[-1])), self.pattern, self.max_level
            )
            proto = dataclasses.replace(self.protocol, stimulation=stim)
            res = simulate(self.muscle, proto, t_eval=times, rtol=1e-8)
            values = res.F_MTC if self.output == "force" else res.l_MTC
            sigma = res.sigma
            if self.target_noise:
                values = values + self.np_random.normal(0.0, self.target_noise, values.shape)
        full = np.empty(n_total)
        full[: self.n_steps + 1] = values
        full[self.n_steps + 1 :] = values[-1]  # hold the last value beyond the episode
        return full, sigma, desc

    # -- gym API --------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        # the registered TimeLimit (registration.TIME_LIMITS): the default duration at 10 ms
        warn_if_cut(type(self).__name__, self._k, int(round(self.default_duration / 0.01)), self.n_steps)
        super().reset(seed=seed)
        protocol = self._episode_protocol()
        if protocol is not self.protocol:
            self.protocol = protocol
            self.backend = self._make_backend()
        self._target, self._target_sigma, desc = self._draw_target()
        self.backend.reset()
        self._k = 0
        self._prev[:] = 0.0
        self._errors[:] = 0.0
        m = self.backend.measure()
        info = {"target_description": desc, "target_sigma": self._target_sigma, "times": self.times.copy()}
        return self._observe(m), info

    def step(self, action):
        a = checked_action(action, self.n_muscles)
        if self._k >= self.n_steps:
            raise RuntimeError("step() called after the episode ended; call reset()")
        self._k += 1
        self.backend.step(a, float(self.times[self._k]))
        m = self.backend.measure()
        err = (self._measured_output(m) - self._target[self._k]) / self.scale
        r_track = -self.w_tracking * err * err
        r_effort = -self.w_effort * float(np.mean(a * a))
        r_smooth = -self.w_smoothness * float(np.mean((a - self._prev) ** 2))
        self._prev[:] = a
        if self.error_history:
            self._errors[1:] = self._errors[:-1]
            self._errors[0] = -100.0 * err
        reward = r_track + r_effort + r_smooth
        terminated = self._k >= self.n_steps
        info = {
            "reward_tracking": r_track,
            "reward_effort": r_effort,
            "reward_smoothness": r_smooth,
            "time": float(self.times[self._k]),
            "target": float(self._target[self._k]),
            "measured": float(self._measured_output(m)),
            "sigma": a.copy(),
        }
        return self._observe(m), float(reward), bool(terminated), False, info

    def _observe(self, m: dict[str, float]) -> np.ndarray:
        k = self._k
        y = self._measured_output(m)
        if self.observation_noise:
            y = y + self.np_random.normal(0.0, self.observation_noise)
        obs = self._obs
        obs[0] = self._normalise(y)
        window = self._target[k : k + 1 + self.n_lookahead]
        obs[1 : 2 + self.n_lookahead] = self._normalise(window)
        j = 2 + self.n_lookahead
        extras = self._extras(m)
        obs[j : j + len(extras)] = extras
        j += len(extras)
        obs[j] = k / self.n_steps
        obs[j + 1 : j + 1 + self.n_muscles] = self._prev
        j += 1 + self.n_muscles
        # an error of 1 % of the scale is 1 here: the policy sees noise-level misfits without a large gain
        obs[j : j + self.error_history] = np.clip(self._errors, -OBS_BOUND, OBS_BOUND)
        return obs.copy()

    def _normalise(self, y):
        if self.output == "force":
            return np.asarray(y) / self.scale
        return (np.asarray(y) - self.protocol.initial_length(self.muscle)) / self.scale

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self.backend.render()

    def close(self):
        self.backend.close()
