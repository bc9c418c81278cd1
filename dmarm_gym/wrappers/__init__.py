"""DM-ARM as a memory wrapper for other Gymnasium environments.

:class:`DMARMWrapper` feeds every observation of a wrapped env to a :class:`dmarm_gym.memory.DMARM`
and adds what the memory recognised (label belief, layer activations, insertions, localized
position) to the observation. :mod:`dmarm_gym.wrappers.highway` has helpers for highway-env.
See ``docs/plugin.md``.
"""

from dmarm_gym.wrappers.memory_wrapper import DMARMWrapper
from dmarm_gym.wrappers.scaling import InputScaler

__all__ = ["DMARMWrapper", "InputScaler"]
