"""Gymnasium environments of the simulated office robot with a DM-ARM semantic map.

``import dmarm_gym`` registers ``DMARMOffice-v0`` and ``DMARMOfficeB-v0``; both are also
reachable as ``gym.make("dmarm_gym:DMARMOffice-v0", config={...})`` without a prior import.
See ``docs/env.md``.
"""

from dmarm_gym.envs.config import default_config, validate_config
from dmarm_gym.envs.labels import UnrecognisedUtteranceWarning, UtteranceGenerator, parse_utterance
from dmarm_gym.envs.observation import MEMORY_KEYS, ObservationSpec
from dmarm_gym.envs.registration import ENV_IDS, register_envs

__all__ = [
    "ENV_IDS",
    "MEMORY_KEYS",
    "DMARMEnv",
    "DMARMOfficeBEnv",
    "DMARMOfficeEnv",
    "ObservationSpec",
    "UnrecognisedUtteranceWarning",
    "UtteranceGenerator",
    "default_config",
    "parse_utterance",
    "register_envs",
    "validate_config",
]


def __getattr__(name: str):  # the env classes import the world and memory: load them lazily
    if name in ("DMARMEnv", "DMARMOfficeEnv", "DMARMOfficeBEnv"):
        from dmarm_gym.envs import office

        return getattr(office, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
