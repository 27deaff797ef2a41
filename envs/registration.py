"""Gymnasium registration of the hillmj environments (done when ``hillmj`` is imported)."""

from __future__ import annotations

ENV_IDS = {
    "HillIsometric-v0": "hillmj.envs.tasks:HillIsometricEnv",
    "HillIsotonic-v0": "hillmj.envs.tasks:HillIsotonicEnv",
    "HillQuickRelease-v0": "hillmj.envs.tasks:HillQuickReleaseEnv",
    "HillConcentric-v0": "hillmj.envs.tasks:HillConcentricEnv",
    "HillAntagonist-v0": "hillmj.envs.tasks:HillAntagonistEnv",
}


def register_envs() -> None:
    """Register every hillmj environment id with Gymnasium (idempotent)."""
    import gymnasium

    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)
