"""Rule-based policies for the navigation env (``DMARMNav-v0``).

* :class:`MapRulePolicy` reads the rules of the map's place from the observation: obstacle
  avoidance where the map says "slow" or "busy" (here or on the plan just ahead), fast speed
  elsewhere.
* :class:`RegionRulePolicy` is the paper's region rule on the map's place (fast in corridors,
  obstacle avoidance in rooms), with the map's slow rules on top.
* :class:`OraclePolicy` knows the true place and the true rules (the ceiling; it reads the env,
  so it is an evaluation device, not a robot policy).

All follow :class:`~dmarm_gym.agents.base.Policy` (``act`` and SB3's ``predict``) and accept
the Dict or the flat observation.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dmarm_gym.agents.base import Policy
from dmarm_gym.envs.rules import RULES

__all__ = ["MapRulePolicy", "OraclePolicy", "RegionRulePolicy"]

_AVOID, _FAST = 0, 2
_SLOW, _BUSY = RULES.index("slow"), RULES.index("busy")


class _NavObsPolicy(Policy):
    """Reads named entries of a navigation observation (Dict, or flat with the env's layout)."""

    def __init__(self, threshold: float = 0.5) -> None:
        if not (0.0 < float(threshold) <= 1.0):
            raise ValueError(f"threshold must be in (0, 1], got {threshold!r}")
        self.threshold = float(threshold)
        self._slices: dict[str, slice] | None = None

    def bind(self, env: Any) -> Policy:
        super().bind(env)
        base = getattr(env, "unwrapped", env)
        spec = getattr(base, "spec_obs", None)
        if spec is not None:
            self._slices = dict(spec.slices)
        return self

    def _entry(self, obs: Any, key: str) -> np.ndarray:
        if isinstance(obs, dict):
            if key not in obs:
                raise ValueError(f"observation has no entry {key!r}: not a DMARMNav-v0 observation")
            return np.asarray(obs[key])
        if self._slices is None:
            from dmarm_gym.envs.nav_observation import NavObservationSpec

            self._slices = dict(NavObservationSpec(8).slices)
        arr = np.asarray(obs).reshape(-1)
        return arr[self._slices[key]]


class MapRulePolicy(_NavObsPolicy):
    """Obstacle avoidance where the map's rules say slow or busy (here or just ahead), else fast."""

    name = "map-rules"

    def act(self, obs: Any, deterministic: bool = True) -> int:
        here, ahead = self._entry(obs, "rules_here"), self._entry(obs, "rules_ahead")
        careful = max(here[_SLOW], ahead[_SLOW], here[_BUSY]) >= self.threshold
        return _AVOID if careful else _FAST


class RegionRulePolicy(_NavObsPolicy):
    """The paper's region rule on the map's place (corridor: fast, room: avoid) plus the map's
    slow rules."""

    name = "fuzzy-region"

    def act(self, obs: Any, deterministic: bool = True) -> int:
        here, ahead = self._entry(obs, "rules_here"), self._entry(obs, "rules_ahead")
        if max(here[_SLOW], ahead[_SLOW]) >= self.threshold:
            return _AVOID
        return _FAST if float(self._entry(obs, "corridor")[0]) >= 0.5 else _AVOID


class OraclePolicy(Policy):
    """Knows the true place and rules: obstacle avoidance in slow and busy places, else fast.

    It reads ``env.unwrapped.world.region`` and the env's true rules, so it must be bound to a
    single (not vector) env with :meth:`bind` before use.
    """

    name = "oracle"

    def __init__(self) -> None:
        self._env: Any = None

    def bind(self, env: Any) -> Policy:
        super().bind(env)
        base = getattr(env, "unwrapped", env)
        if not hasattr(base, "truth") or not hasattr(base, "world"):
            raise TypeError(f"the oracle needs a single DMARMNav env, got {type(env).__name__}")
        self._env = base
        return self

    def act(self, obs: Any, deterministic: bool = True) -> int:
        if self._env is None:
            raise RuntimeError("bind(env) the oracle to its env before act()")
        region = self._env.world.region
        kinds = self._env.truth.get(region, ()) if region is not None else ()
        return _AVOID if ("slow" in kinds or "busy" in kinds) else _FAST
