"""HillMyoElbowVec-v0: HillMyoElbow-v0's task in ``num_envs`` worlds of MuJoCo Warp (:class:`hillmj.warp.Batch`).

The same model, task, observation, reward and arguments as :class:`~hillmj.envs.myo.HillMyoElbowEnv`
(whose docstring has the tables), as a :class:`gymnasium.vector.VectorEnv` whose worlds are stepped
together by MuJoCo Warp on ``device``; needs ``hillmj[warp]`` and ``hillmj[myo]``::

    envs = gymnasium.make_vec("HillMyoElbowVec-v0", num_envs=256, device="cpu")

World i seeded with ``seed + i`` draws the targets the single environment seeded with ``seed + i``
draws, and runs its physics to float32's reach of it (tests/test_envs_warp.py). Every episode lasts
``duration``, and episodes end in all worlds at once (no termination): the step that ends them resets
them (autoreset mode ``SAME_STEP``), returning the new episodes' first observations, with the ended
ones' in ``info["final_obs"]`` and their info in ``info["final_info"]``. :class:`SB3VecEnv` adapts
the environment to stable-baselines3's ``VecEnv`` for its PPO.

Version history: v0, the first version.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space

from .base import checked_action
from .myo import HillMyoElbowEnv

__all__ = ["HillMyoElbowVecEnv", "SB3VecEnv"]


class HillMyoElbowVecEnv(gym.vector.VectorEnv):
    """HillMyoElbow-v0 in ``num_envs`` MuJoCo Warp worlds; see the module docstring.

    Args:
        num_envs: the number of worlds.
        device: the Warp device (default: Warp's default device).
        max_episode_steps: must equal ``duration / control_dt`` if given (the registered TimeLimit's
            100 steps by default): the episode's length is the task's ``duration``.
        **task: :class:`~hillmj.envs.myo.HillMyoElbowEnv`'s arguments (not ``render_mode``).
    """

    metadata: dict[str, Any] = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 16, *, device: str | None = None, max_episode_steps: int | None = None, **task):
        from hillmj.warp import Batch

        if task.get("render_mode") is not None:
            raise ValueError(f"render_mode = {task['render_mode']!r} is invalid here: expected None (no rendering)")
        #: the single environment whose model, task and spaces the worlds share
        self.task = HillMyoElbowEnv(**task)
        if max_episode_steps is not None and max_episode_steps != self.task.n_steps:
            raise ValueError(
                f"max_episode_steps = {max_episode_steps!r} is invalid: expected {self.task.n_steps} (duration / "
                "control_dt; give another duration instead)"
            )
        self.batch = Batch(self.task.model, num_envs, device=device)
        self.num_envs = self.batch.nworld
        self.single_observation_space = self.task.observation_space
        self.single_action_space = self.task.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        t = self.task
        self._target = np.zeros((self.num_envs, t.n_steps + 1 + t.n_lookahead))
        self._prev = np.zeros((self.num_envs, t.n_muscles))
        self._k = 0
        self._rngs = [seeding.np_random()[0] for _ in range(self.num_envs)]

    def _observe(self) -> np.ndarray:
        t = self.task
        qpos, qvel = self.batch.qpos, self.batch.qvel
        q = t.activity_of(self.batch.act[:, t._act_adr])
        return t.observation_of(
            qpos[:, t._qadr], qvel[:, t._vadr], self._k, self._target, q, -self.batch.actuator_force, self._prev
        )

    def _start(self) -> tuple[np.ndarray, dict]:
        """New episodes in every world: targets, mj_resetData, the elbow on the first target, rest start."""
        t = self.task
        descriptions = []
        for i, rng in enumerate(self._rngs):
            t.np_random = rng  # the single environment's target drawing, with world i's generator
            self._target[i], desc = t._draw_target()
            descriptions.append(desc)
        self.batch.reset()
        qpos = self.batch.qpos
        qpos[:, t._qadr] = self._target[:, 0]
        self.batch.qpos = qpos
        self.batch.forward()  # the Hill muscles start at rest there
        self._k = 0
        self._prev[:] = 0.0
        info = {
            "target": self._target[:, : t.n_steps + 1].copy(),
            "times": np.broadcast_to(t.times, (self.num_envs, len(t.times))).copy(),
            "target_description": np.array(descriptions, dtype=object),
        }
        return self._observe(), info

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """New episodes in every world; ``seed``: world i gets ``seed + i`` (or ``seed[i]``)."""
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, (int, np.integer)) else list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed has {len(seeds)} entries: expected one per world ({self.num_envs})")
            self._rngs = [seeding.np_random(int(s))[0] for s in seeds]
        return self._start()

    def step(self, actions):
        t = self.task
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, t.n_muscles):
            raise ValueError(f"actions of shape {a.shape} are invalid: expected ({self.num_envs}, {t.n_muscles})")
        a = np.stack([checked_action(row, t.n_muscles) for row in a])
        self.batch.ctrl = a
        self.batch.step(t.frame_skip)
        qpos = self.batch.qpos
        if not (np.isfinite(qpos).all() and np.isfinite(self.batch.act).all()):
            bad = np.flatnonzero(~(np.isfinite(qpos).all(axis=1) & np.isfinite(self.batch.act).all(axis=1)))
            raise RuntimeError(f"the Hill elbow diverged in worlds {bad.tolist()} at t = {self.batch.time[bad[0]]:g} s")
        self._k += 1
        angle = qpos[:, t._qadr].astype(float)
        err = angle - self._target[:, self._k]
        r_track, r_effort, r_smooth = t.reward_terms(err, a, self._prev)
        self._prev[:] = a
        q = t.activity_of(self.batch.act[:, t._act_adr])
        force = -self.batch.actuator_force.astype(float)
        extensors = t.extensors
        info = {
            "reward_tracking": r_track,
            "reward_effort": r_effort,
            "reward_smoothness": r_smooth,
            "time": np.full(self.num_envs, t.times[self._k]),
            "angle": angle,
            "measured": angle,
            "target": self._target[:, self._k].copy(),
            "sigma": a.copy(),
            "activity": q,
            "force": force,
            "co_contraction": np.minimum(q[:, extensors].mean(axis=1), q[:, ~extensors].mean(axis=1)),
        }
        obs = self._observe()
        reward = r_track + r_effort + r_smooth
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.full(self.num_envs, self._k >= t.n_steps)
        if truncated.all():
            final_obs, final_info = obs, info
            obs, info = self._start()
            info = {**info, "final_obs": final_obs, "final_info": final_info, "_final_obs": truncated.copy(),
                    "_final_info": truncated.copy()}  # fmt: skip
        return obs, reward, terminated, truncated, info


class SB3VecEnv:
    """A :class:`HillMyoElbowVecEnv` as stable-baselines3's ``VecEnv`` (its PPO, A2C, ...).

    Built on first use as a subclass of ``stable_baselines3.common.vec_env.VecEnv``, so that
    importing this module does not import stable-baselines3: ``SB3VecEnv(envs)`` returns that
    subclass's instance. Ended episodes are reported as SB3 expects: ``dones`` true, the new
    episode's observation returned, the ended one's in ``infos[i]["terminal_observation"]`` with
    ``infos[i]["TimeLimit.truncated"]``.
    """

    def __new__(cls, envs: HillMyoElbowVecEnv):
        from stable_baselines3.common.vec_env import VecEnv

        class _Adapter(VecEnv):
            def __init__(self, envs):
                self.envs = envs
                super().__init__(envs.num_envs, envs.single_observation_space, envs.single_action_space)
                self._actions = None
                self._seed = None

            def reset(self):
                obs, _ = self.envs.reset(seed=self._seed)
                self._seed = None
                return obs

            def step_async(self, actions):
                self._actions = np.clip(actions, 0.0, 1.0)

            def step_wait(self):
                obs, reward, terminated, truncated, info = self.envs.step(self._actions)
                dones = terminated | truncated
                infos = [{} for _ in range(self.num_envs)]
                if dones.any():
                    for i in np.flatnonzero(dones):
                        infos[i]["terminal_observation"] = info["final_obs"][i]
                        infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                return obs, reward.astype(np.float32), dones, infos

            def seed(self, seed=None):
                self._seed = seed
                return [None if seed is None else seed + i for i in range(self.num_envs)]

            def close(self):
                pass

            def get_attr(self, attr_name, indices=None):
                return [getattr(self.envs.task, attr_name) for _ in self._get_indices(indices)]

            def set_attr(self, attr_name, value, indices=None):
                raise AttributeError(f"{attr_name!r}: the worlds share one task; attributes cannot be set per world")

            def env_method(self, method_name, *args, indices=None, **kwargs):
                raise AttributeError(f"{method_name!r}: the worlds have no environment objects of their own")

            def env_is_wrapped(self, wrapper_class, indices=None):
                return [False for _ in self._get_indices(indices)]

        return _Adapter(envs)
