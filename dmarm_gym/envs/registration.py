"""Idempotent registration of the office environments with gymnasium (no heavy imports)."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

#: registered id -> entry point (``gym.make("dmarm_gym:<id>")`` imports ``dmarm_gym`` first)
ENV_IDS: dict[str, str] = {
    "DMARMOffice-v0": "dmarm_gym.envs.office:DMARMOfficeEnv",
    "DMARMOfficeB-v0": "dmarm_gym.envs.office:DMARMOfficeBEnv",
    "DMARMNav-v0": "dmarm_gym.envs.nav:DMARMNavEnv",
    "DMARMNavWings-v0": "dmarm_gym.envs.nav:DMARMNavWingsEnv",
}

#: registered id -> vector entry point (``gym.make_vec(id, num_envs=N,
#: vectorization_mode="vector_entry_point")``; see ``dmarm_gym.envs.vector``)
VECTOR_ENTRY_POINTS: dict[str, str] = {
    "DMARMOffice-v0": "dmarm_gym.envs.vector:DMARMOfficeVectorEnv",
    "DMARMOfficeB-v0": "dmarm_gym.envs.vector:DMARMOfficeBVectorEnv",
    "DMARMNav-v0": "dmarm_gym.envs.vector:DMARMNavVectorEnv",
    "DMARMNavWings-v0": "dmarm_gym.envs.vector:DMARMNavWingsVectorEnv",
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
        register(id=env_id, entry_point=entry_point, vector_entry_point=VECTOR_ENTRY_POINTS.get(env_id),
                 nondeterministic=True)
