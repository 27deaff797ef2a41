"""HillMyoElbow-v0: elbow pose tracking with six Hill muscles on MyoSuite's elbow model.

The model is MyoSuite's ``elbow/myoelbow_1dof6muscles.xml`` (the ``myo-sim`` package, extra
``hillmj[myo]``): one hinge (``r_elbow_flex``, 0-2.27 rad) driven by three triceps heads (TRIlong,
TRIlat, TRImed: extensors) and three flexors (BIClong, BICshort, BRA), Euler at 2 ms. With
``muscles="hill"`` (the default) its MuJoCo muscles are converted by :func:`hillmj.mujoco.conversion`
into ``hillmj.muscle`` actuators; ``muscles="native"`` keeps MuJoCo's own muscles, the same task
for a comparison of the two muscle models.

The agent sets the stimulation σ ∈ [0, 1] of every muscle each ``control_dt`` so that the elbow
angle follows a target trajectory: seeded per episode, a smooth (cosine-interpolated) path
through waypoints drawn uniformly from ``target_range`` every ``waypoint_dt``. The episode
starts at rest on the target's first angle (``mj_resetData``: the Hill plugin starts every
muscle at its passive equilibrium there).

=====================  =================  ===========================================================
argument               default            meaning
=====================  =================  ===========================================================
``muscles``            ``"hill"``         ``"hill"`` (converted) or ``"native"`` (MuJoCo's muscles)
``activation``         ``"hatze"``        Hill activation: ``"hatze"`` or ``"zajac"``
``control_dt``         0.02               control interval [s] (a multiple of the 2 ms timestep)
``duration``           2.0                episode length [s] (with another length, pass
                                          ``max_episode_steps`` = duration/control_dt to
                                          ``gymnasium.make``: the registered TimeLimit is 100 steps)
``waypoint_dt``        0.5                time between the target's waypoints [s]
``target_range``       (0.3, 2.0)         range of the waypoints [rad]
``lookahead``          0.1                target angles ahead in the observation [s]
``w_tracking``         1.0                weight of -(angle error / 1 rad)^2
``w_effort``           0.01               weight of -mean σ^2
``w_smoothness``       0.01               weight of -mean (Δσ)^2
``render_mode``        None               None or ``"rgb_array"``
=====================  =================  ===========================================================

Observation (float32; every entry O(1)): angle/rad, angular velocity/(10 rad/s), the target
angle now and ``L = round(lookahead/control_dt)`` intervals ahead, each muscle's activity q,
each muscle's force / its F_max, the elapsed fraction of the episode, the previous σ.
Reward: the sum of the three terms, each also in ``info`` with the angle (also as
``measured``, the tracked output's name in every hillmj environment), target, σ, the
activities and forces. The reset's ``info`` holds the target trajectory, its times and its
``target_description`` (the waypoints).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from hillmj.validation import nonnegative, positive

from .base import checked_action, warn_if_cut

__all__ = ["HillMyoElbowEnv", "myo_model_path", "target_trajectory", "MUSCLES"]

MUSCLES = ("hill", "native")
_MODEL = "elbow/myoelbow_1dof6muscles.xml"
_JOINT = "r_elbow_flex"
_EXTENSORS = ("TRIlong", "TRIlat", "TRImed")
#: the episode length Gymnasium's TimeLimit is registered with (the default duration / control_dt)
TIME_LIMIT = 100


def myo_model_path(relative: str = _MODEL) -> Path:
    """The path of a legacy MyoSuite model of the ``myo-sim`` package."""
    try:
        import myo_sim
    except ImportError:
        raise ImportError(
            "HillMyoElbow-v0 needs MyoSuite's models: pip install 'hillmj[myo]' (myo-sim==0.2.3)"
        ) from None
    return Path(myo_sim.__file__).parent / "models" / "legacy" / relative


@functools.cache
def _converted_xml(activation: str) -> tuple[str, tuple[float, ...]]:
    """The converted model's MJCF (valid from the source's directory) and the muscles' F_max."""
    from hillmj.mujoco import conversion

    conv = conversion(myo_model_path(), activation=activation)
    return conv.to_xml(), tuple(m.muscle.ce.f_max for m in conv.muscles)


def target_trajectory(
    rng: np.random.Generator,
    target_range: tuple[float, float],
    duration: float,
    waypoint_dt: float,
    control_dt: float,
    n_steps: int,
    n_lookahead: int,
) -> tuple[np.ndarray, str]:
    """The episode's target angles [rad] at every control step and ``n_lookahead`` beyond, and its
    description: a cosine-interpolated path through waypoints drawn from ``rng`` every ``waypoint_dt``."""
    lo, hi = target_range
    n_way = int(np.ceil(duration / waypoint_dt)) + 1
    way = rng.uniform(lo, hi, n_way)
    t = np.arange(n_steps + 1 + n_lookahead) * control_dt
    t = np.minimum(t, duration)  # hold the last angle beyond the episode
    seg = np.minimum((t / waypoint_dt).astype(int), n_way - 2)
    s = t / waypoint_dt - seg
    blend = 0.5 - 0.5 * np.cos(np.pi * s)
    desc = f"waypoints {', '.join(f'{w:.2f}' for w in way)} rad every {waypoint_dt:g} s"
    return way[seg] + (way[seg + 1] - way[seg]) * blend, desc


class HillMyoElbowEnv(gym.Env):
    """Elbow angle tracking with six muscles; see the module docstring for task and arguments."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        *,
        muscles: str = "hill",
        activation: str = "hatze",
        control_dt: float = 0.02,
        duration: float = 2.0,
        waypoint_dt: float = 0.5,
        target_range: tuple[float, float] = (0.3, 2.0),
        lookahead: float = 0.1,
        w_tracking: float = 1.0,
        w_effort: float = 0.01,
        w_smoothness: float = 0.01,
        render_mode: str | None = None,
    ):
        # what __setstate__ rebuilds a pickled or copied environment from
        self._arguments = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        if muscles not in MUSCLES:
            raise ValueError(f"muscles = {muscles!r} is invalid: expected one of {', '.join(MUSCLES)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r} is invalid: expected None or 'rgb_array'")
        path = myo_model_path()
        if muscles == "hill":
            xml, f_max = _converted_xml(activation)
            spec = mujoco.MjSpec.from_string(xml)
            spec.modelfiledir = str(path.parent)
            self.model = spec.compile()
            from hillmj.mujoco import HillMuscles

            hill = HillMuscles(self.model)
            names = [self.model.actuator(i).name for i in range(self.model.nu)]
            self._q0 = np.array([hill.muscle(n).activation.q0 for n in names])
            kind = hill.muscle(names[0]).activation_kind
            self._nu = np.array([hill.muscle(n).activation.nu for n in names]) if kind == "hatze" else None
            self._act_adr = np.asarray(hill.act_adr)[[hill.names.index(n) for n in names]]
        else:
            if activation not in ("hatze", "zajac"):
                raise ValueError(f"activation = {activation!r} is invalid: expected 'hatze' or 'zajac'")
            self.model = mujoco.MjModel.from_xml_path(str(path))
            _, f_max = _converted_xml("hatze")  # the same force scale for both muscle models
            self._act_adr = np.asarray(self.model.actuator_actadr)
        self.muscles, self.activation = muscles, activation
        self.data = mujoco.MjData(self.model)
        self.f_max = np.asarray(f_max, dtype=float)
        self.n_muscles = self.model.nu
        self.muscle_names = tuple(self.model.actuator(i).name for i in range(self.n_muscles))
        self.extensors = np.array([n in _EXTENSORS for n in self.muscle_names])
        # ids, not the model's named views (model.joint(...)): those cannot be pickled or deep-copied
        self._joint_id = int(self.model.joint(_JOINT).id)
        self._qadr = int(self.model.jnt_qposadr[self._joint_id])
        self._vadr = int(self.model.jnt_dofadr[self._joint_id])
        lo, hi = (float(x) for x in target_range)
        j_lo, j_hi = (float(x) for x in self.model.jnt_range[self._joint_id])
        if not (j_lo <= lo < hi <= j_hi):
            raise ValueError(
                f"target_range = {target_range!r} is invalid: expected lo < hi within the joint range "
                f"[{j_lo:g}, {j_hi:g}] rad"
            )
        self.target_range = (lo, hi)
        self.control_dt = positive(type(self).__name__, "control_dt", control_dt, "s")
        timestep = float(self.model.opt.timestep)
        self.frame_skip = int(round(self.control_dt / timestep))
        if self.frame_skip < 1 or abs(self.frame_skip * timestep - self.control_dt) > 1e-9:
            raise ValueError(
                f"control_dt = {control_dt!r} is invalid: expected a multiple of the model's timestep {timestep:g} s"
            )
        self.duration = positive(type(self).__name__, "duration", duration, "s")
        self.waypoint_dt = positive(type(self).__name__, "waypoint_dt", waypoint_dt, "s")
        self.n_steps = int(round(self.duration / self.control_dt))
        if self.n_steps < 2:
            raise ValueError(f"duration = {duration!r} is invalid: expected at least two control intervals")
        lookahead = nonnegative(type(self).__name__, "lookahead", lookahead, "s")
        self.n_lookahead = int(round(lookahead / self.control_dt))
        for name, w in (("w_tracking", w_tracking), ("w_effort", w_effort), ("w_smoothness", w_smoothness)):
            nonnegative(type(self).__name__, name, w, "reward weight")
        self.w_tracking, self.w_effort, self.w_smoothness = float(w_tracking), float(w_effort), float(w_smoothness)
        self.render_mode = render_mode
        #: the tracked output's scale [rad], as HillTrackingEnv.scale: the tracking reward's unit
        self.scale = 1.0
        self.times = self.control_dt * np.arange(self.n_steps + 1)
        n_obs = 2 + (1 + self.n_lookahead) + 2 * self.n_muscles + 1 + self.n_muscles
        self.observation_space = spaces.Box(-100.0, 100.0, shape=(n_obs,), dtype=np.float32)
        self.action_space = spaces.Box(0.0, 1.0, shape=(self.n_muscles,), dtype=np.float32)
        self._target = np.zeros(self.n_steps + 1 + self.n_lookahead)
        self._prev = np.zeros(self.n_muscles)
        self._k = 0
        self._renderer = None
        self._camera = None

    # -- the task ------------------------------------------------------------------------------

    def _draw_target(self) -> tuple[np.ndarray, str]:
        return target_trajectory(
            self.np_random,
            self.target_range,
            self.duration,
            self.waypoint_dt,
            self.control_dt,
            self.n_steps,
            self.n_lookahead,
        )

    def activities(self) -> np.ndarray:
        """Each muscle's activity q (Hill: from its activation state; native: MuJoCo's act)."""
        return self.activity_of(self.data.act[..., self._act_adr])

    def activity_of(self, state: np.ndarray) -> np.ndarray:
        """The activity q of activation states ``state`` (the muscles' last axis): Hill's compact
        Hatze q = q0 + min(u^nu, 1 - q0), Zajac's and the native muscles' the state itself."""
        if self.muscles == "native" or self._nu is None:
            return np.array(state, dtype=float)
        return np.minimum(self._q0 + np.maximum(state, 0.0) ** self._nu, 1.0)

    def reward_terms(self, err, a: np.ndarray, prev: np.ndarray) -> tuple:
        """The reward's terms (tracking, effort, smoothness) of angle error ``err`` [rad] and
        stimulations ``a`` after ``prev`` (the muscles' last axis; worlds before it, if any)."""
        r_track = -self.w_tracking * np.square(err)
        r_effort = -self.w_effort * np.mean(a * a, axis=-1)
        r_smooth = -self.w_smoothness * np.mean((a - prev) ** 2, axis=-1)
        return r_track, r_effort, r_smooth

    def observation_of(self, angle, velocity, k: int, target: np.ndarray, q, force, prev) -> np.ndarray:
        """The observation (module docstring) at control step ``k``: ``target`` the episode's angles,
        the rest per world (arrays with the worlds first, or one world's)."""
        angle = np.asarray(angle, dtype=float)
        window = target[..., k : k + 1 + self.n_lookahead]
        return np.concatenate(
            (
                angle[..., None],
                (np.asarray(velocity) / 10.0)[..., None],
                np.broadcast_to(window, (*angle.shape, window.shape[-1])),
                q,
                force / self.f_max,
                np.full((*angle.shape, 1), k / self.n_steps),
                prev,
            ),
            axis=-1,
        ).astype(np.float32)

    def forces(self) -> np.ndarray:
        """Each muscle's pulling force [N] (MuJoCo's actuator force is its negative)."""
        return -self.data.actuator_force.copy()

    def angle(self) -> float:
        return float(self.data.qpos[self._qadr])

    def _observe(self) -> np.ndarray:
        return self.observation_of(
            self.angle(),
            self.data.qvel[self._vadr],
            self._k,
            self._target,
            self.activities(),
            self.forces(),
            self._prev,
        )

    # -- gym API ---------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        warn_if_cut("HillMyoElbow-v0", self._k, TIME_LIMIT, self.n_steps)
        super().reset(seed=seed)
        self._target, desc = self._draw_target()
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qadr] = self._target[0]
        mujoco.mj_forward(self.model, self.data)  # the Hill muscles start at rest here
        self._k = 0
        self._prev[:] = 0.0
        info = {
            "target": self._target[: self.n_steps + 1].copy(),
            "times": self.times.copy(),
            "target_description": desc,
        }
        return self._observe(), info

    def step(self, action):
        a = checked_action(action, self.n_muscles)
        if self._k >= self.n_steps:
            raise RuntimeError("step() called after the episode ended; call reset()")
        self.data.ctrl[:] = a
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        if not (np.isfinite(self.data.qpos).all() and np.isfinite(self.data.act).all()):
            raise RuntimeError(f"the {self.muscles} elbow model diverged at t = {self.data.time:g} s")
        self._k += 1
        err = self.angle() - self._target[self._k]
        r_track, r_effort, r_smooth = (float(r) for r in self.reward_terms(err, a, self._prev))
        self._prev[:] = a
        q = self.activities()
        info = {
            "reward_tracking": r_track,
            "reward_effort": r_effort,
            "reward_smoothness": r_smooth,
            "time": float(self.times[self._k]),
            "angle": self.angle(),
            # the tracked output under the name all hillmj tracking environments give it
            "measured": self.angle(),
            "target": float(self._target[self._k]),
            "sigma": a.copy(),
            "activity": q,
            "force": self.forces(),
            # co-contraction: the activity both sides share (mean of each group, the smaller)
            "co_contraction": float(min(q[self.extensors].mean(), q[~self.extensors].mean())),
        }
        truncated = self._k >= self.n_steps
        return self._observe(), float(r_track + r_effort + r_smooth), False, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from hillmj.mujoco.video import offscreen_renderer

            self._renderer = offscreen_renderer(self.model, 480, 640)
            # a side view of the right arm, centred a little above the elbow (the model has no camera)
            self._camera = mujoco.MjvCamera()
            mujoco.mj_kinematics(self.model, self.data)
            self._camera.lookat[:] = self.data.xanchor[self._joint_id] + np.array([0.0, 0.0, 0.1])
            self._camera.distance, self._camera.azimuth, self._camera.elevation = 0.8, 0.0, -5.0
        self._renderer.update_scene(self.data, camera=self._camera)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- pickling and copying: rebuild the model, restore the physics state ---------------------

    def __getstate__(self) -> dict[str, Any]:
        # Neither MjModel nor MjData is kept: MjData's pickle copies the Hill plugin's per-instance
        # pointers (plugin_data) verbatim, so that a copy would share the original's and free them
        # a second time, and an MjModel names its plugins by their registration slot in this
        # process. A renderer owns a GL context; a copy makes its own at its first render().
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        physics = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, physics, spec)
        skip = ("model", "data", "_renderer", "_camera")
        return {"attributes": {k: v for k, v in self.__dict__.items() if k not in skip}, "physics": physics}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["attributes"]["_arguments"])
        self.__dict__.update(state["attributes"])
        mujoco.mj_setState(self.model, self.data, state["physics"], mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)
