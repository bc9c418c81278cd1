"""Build any policy from a short spec string: ``load_policy("fuzzy" | "fixed:avoid" | "ppo:PATH")``."""

from __future__ import annotations

from typing import Any

from dmarm_gym.agents.base import MODE_NAMES, FixedModePolicy, Policy, RandomPolicy
from dmarm_gym.agents.fuzzy import FuzzySwitcher
from dmarm_gym.agents.sb3 import SB3_ALGOS, SB3Policy

#: spec forms accepted by :func:`load_policy`
POLICY_SPECS: tuple[str, ...] = (
    "fuzzy",
    "random",
    "map-rules",
    "fuzzy-region",
    "oracle",
    *(f"fixed:{m}" for m in MODE_NAMES),
    *(f"{a}:PATH" for a in SB3_ALGOS),
)


def load_policy(spec: str, env: Any = None, seed: int | None = None) -> Policy:
    """Return the policy named by ``spec``.

    :param spec: ``"fuzzy"``, ``"random"``, ``"fixed:<avoid|wall|fast>"``, the navigation env's
        ``"map-rules"``, ``"fuzzy-region"`` and ``"oracle"`` (:mod:`dmarm_gym.agents.nav`), or
        ``"<ppo|a2c|dqn>:<path to model .zip>"``; an optional ``"=NAME"`` suffix renames the
        policy in tables (``"ppo:runs/a/model.zip=ppo-nomap"``).
    :param env: the env the policy will run in; the fuzzy switcher reads its observation
        layout (place labels, laser sectors) from it. None: ``DMARMOffice-v0`` defaults.
    :param seed: seed of the random policy.
    :raises ValueError: on an unknown spec (the message lists the known forms) or a bad path.
    """
    if not isinstance(spec, str):
        raise TypeError(f"policy spec must be a str, got {type(spec).__name__}")
    text, _, rename = spec.strip().partition("=")
    kind, sep, arg = text.partition(":")
    kind = kind.strip().lower()
    policy: Policy
    if kind == "fuzzy" and not sep:
        policy = FuzzySwitcher() if env is None else FuzzySwitcher.from_env(env)
    elif kind in ("map-rules", "fuzzy-region", "oracle") and not sep:
        from dmarm_gym.agents.nav import MapRulePolicy, OraclePolicy, RegionRulePolicy

        policy = {"map-rules": MapRulePolicy, "fuzzy-region": RegionRulePolicy, "oracle": OraclePolicy}[kind]()
        if env is not None:
            policy.bind(env)
    elif kind == "random" and not sep:
        policy = RandomPolicy(n_modes=len(MODE_NAMES), seed=seed)
    elif kind == "fixed" and sep:
        try:
            policy = FixedModePolicy(arg.strip())
        except ValueError as exc:
            raise ValueError(f"bad policy spec {spec!r}: {exc}") from None
    elif kind in SB3_ALGOS and sep and arg.strip():
        policy = SB3Policy.load(kind, arg.strip())
    else:
        raise ValueError(f"unknown policy {spec!r}; known: {', '.join(POLICY_SPECS)}")
    if env is not None and isinstance(policy, (RandomPolicy, FixedModePolicy)):
        policy.bind(env)                  # its observation space tells a batch from one observation
    if rename.strip():
        policy.name = rename.strip()
    return policy
