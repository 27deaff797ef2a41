"""Gymnasium registration of the hillmj environments (done when ``hillmj`` is imported)."""

from __future__ import annotations

ENV_IDS = {
    "HillIsometric-v0": "hillmj.envs.tasks:HillIsometricEnv",
    "HillIsotonic-v0": "hillmj.envs.tasks:HillIsotonicEnv",
    "HillQuickRelease-v0": "hillmj.envs.tasks:HillQuickReleaseEnv",
    "HillConcentric-v0": "hillmj.envs.tasks:HillConcentricEnv",
    "HillAntagonist-v0": "hillmj.envs.tasks:HillAntagonistEnv",
}

#: the episode length in steps Gymnasium's TimeLimit is registered with: the default duration at
#: the default 10 ms control interval (an episode of another length needs max_episode_steps)
TIME_LIMITS = {
    "HillIsometric-v0": 160,
    "HillIsotonic-v0": 160,
    "HillQuickRelease-v0": 50,
    "HillConcentric-v0": 100,
    "HillAntagonist-v0": 200,
}

#: environments on real musculoskeletal models (need the optional myo-sim models), with their
#: episode length in steps for Gymnasium's TimeLimit
MODEL_ENV_IDS = {
    "HillMyoElbow-v0": ("hillmj.envs.myo:HillMyoElbowEnv", 100),  # = hillmj.envs.myo.TIME_LIMIT
}

#: vector environments (gymnasium.make_vec(id, num_envs=...)), on MuJoCo Warp (need hillmj[warp] and
#: the myo-sim models), with their episode length in steps
VECTOR_ENV_IDS = {
    "HillMyoElbowVec-v0": ("hillmj.envs.myo_vec:HillMyoElbowVecEnv", 100),  # HillMyoElbow-v0's task
}


def register_envs() -> None:
    """Register every hillmj environment id with Gymnasium (idempotent)."""
    import gymnasium

    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=TIME_LIMITS[env_id])
    for env_id, (entry_point, steps) in MODEL_ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=steps)
    for env_id, (entry_point, steps) in VECTOR_ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, vector_entry_point=entry_point, max_episode_steps=steps)
