"""Idempotent registration of the office environments with gymnasium (no heavy imports)."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

#: registered id -> entry point (``gym.make("dmarm_gym:<id>")`` imports ``dmarm_gym`` first)
ENV_IDS: dict[str, str] = {
    "DMARMOffice-v0": "dmarm_gym.envs.office:DMARMOfficeEnv",
    "DMARMOfficeB-v0": "dmarm_gym.envs.office:DMARMOfficeBEnv",
}


def register_envs() -> None:
    """Register every id in :data:`ENV_IDS` that is not registered yet (safe to call repeatedly).

    The specs are flagged ``nondeterministic=True`` because, with the default ``learn=True``, the
    map persists across episodes: the same seed on the same instance meets a different memory.
    A fresh instance, or ``learn=False``, reproduces episodes exactly for the same seed.
    """
    for env_id, entry_point in ENV_IDS.items():
        if env_id in registry:
            continue
        register(id=env_id, entry_point=entry_point, nondeterministic=True)
