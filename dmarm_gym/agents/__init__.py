"""Behaviour-switching policies: the paper's fuzzy switcher, fixed modes, random, SB3 models.

Every policy has ``predict(obs) -> mode`` and ``reset(seed)``; build one by name with
:func:`load_policy` (``"fuzzy"``, ``"random"``, ``"fixed:avoid"``, ``"ppo:PATH"``...).
"""

from dmarm_gym.agents.base import MODE_NAMES, FixedModePolicy, Policy, RandomPolicy, mode_index
from dmarm_gym.agents.fuzzy import FuzzyRuleBase, FuzzySwitcher, ObsLayout, SwitchInputs
from dmarm_gym.agents.registry import POLICY_SPECS, load_policy
from dmarm_gym.agents.sb3 import SB3Policy

__all__ = [
    "MODE_NAMES",
    "ObsLayout",
    "POLICY_SPECS",
    "FixedModePolicy",
    "FuzzyRuleBase",
    "FuzzySwitcher",
    "Policy",
    "RandomPolicy",
    "SB3Policy",
    "SwitchInputs",
    "load_policy",
    "mode_index",
]
