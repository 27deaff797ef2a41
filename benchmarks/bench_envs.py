"""Environment throughput: steps per second of the tracking environments.

Single process: ``env.step`` with random actions through ``gymnasium.make`` (with its
default wrappers), episodes reset as they end. Vectorised: ``hillmj.rl.make_vec_env`` with two
environments, in-process (DummyVecEnv, Monitor-wrapped) or one worker process each
(SubprocVecEnv), steps counted over both.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import hillmj  # noqa: F401

ENVS = ("HillIsometric-v0", "HillConcentric-v0")


def _backends():
    out = ["reference"]
    try:
        import hillmj.envs.mujoco_backend  # noqa: F401

        out.append("mujoco")
    except ImportError:
        pass
    return out


def _single(env_id: str, backend: str | None, n: int = 20_000, **kwargs) -> float:
    env = gym.make(env_id, **({"backend": backend} if backend else {}), **kwargs)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(0, 1, (n,) + env.action_space.shape).astype(np.float32)
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    dt = time.perf_counter() - t0
    env.close()
    return n / dt


def _vectorised(env_id: str, backend: str, vec_env: str, n_envs: int = 2, n: int = 20_000) -> float:
    from hillmj.rl import make_vec_env

    venv = make_vec_env(env_id, n_envs=n_envs, seed=0, env_kwargs={"backend": backend}, vec_env=vec_env)
    venv.reset()
    rng = np.random.default_rng(0)
    steps = n // n_envs
    t0 = time.perf_counter()
    for _ in range(steps):
        venv.step(rng.uniform(0, 1, (n_envs, 1)).astype(np.float32))
    dt = time.perf_counter() - t0
    venv.close()
    return steps * n_envs / dt


def run() -> list[str]:
    rows = ["### Environments: steps per second (control interval 10 ms)", "",
            "| environment | backend | single process | DummyVecEnv × 2 | SubprocVecEnv × 2 |",
            "|---|---|---|---|---|"]  # fmt: skip
    for env_id in ENVS:
        for backend in _backends():
            single, dummy, subproc = (
                _single(env_id, backend),
                _vectorised(env_id, backend, "dummy"),
                _vectorised(env_id, backend, "subproc"),
            )
            rows.append(f"| {env_id} | {backend} | {single:,.0f} | {dummy:,.0f} | {subproc:,.0f} |")
    try:
        import myo_sim  # noqa: F401
    except ImportError:
        return rows
    rows += ["", "HillMyoElbow-v0 (control interval 20 ms = 10 MuJoCo steps of 2 ms, six muscles), single process:", "",
             "| environment | muscles | single process |", "|---|---|---|"]  # fmt: skip
    for muscles in ("hill", "native"):
        rows.append(f"| HillMyoElbow-v0 | {muscles} | {_single('HillMyoElbow-v0', None, muscles=muscles):,.0f} |")
    return rows


if __name__ == "__main__":
    print("\n".join(run()))
