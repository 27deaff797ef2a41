"""Gymnasium registration of the hillmj environments (done when ``hillmj`` is imported)."""

from __future__ import annotations

ENV_IDS = {
    "HillIsometric-v0": "hillmj.envs.tasks:HillIsometricEnv",
    "HillIsotonic-v0": "hillmj.envs.tasks:HillIsotonicEnv",
    "HillQuickRelease-v0": "hillmj.envs.tasks:HillQuickReleaseEnv",
    "HillConcentric-v0": "hillmj.envs.tasks:HillConcentricEnv",
    "HillAntagonist-v0": "hillmj.envs.tasks:HillAntagonistEnv",
}

#: environments on real musculoskeletal models (need the optional myo-sim models), with their
#: episode length in steps for Gymnasium's TimeLimit
MODEL_ENV_IDS = {
    "HillMyoElbow-v0": ("hillmj.envs.myo:HillMyoElbowEnv", 100),  # = hillmj.envs.myo.TIME_LIMIT
}


def register_envs() -> None:
    """Register every hillmj environment id with Gymnasium (idempotent)."""
    import gymnasium

    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)
    for env_id, (entry_point, steps) in MODEL_ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=steps)
