"""Observation layout of the goal-conditioned navigation env (``DMARMNav-v0``).

The same keys and sizes on every floor (no per-floor one-hot of places), so a policy trained on
one floor runs on another. Entries are 1-D ``float32`` Boxes; the flat form concatenates them in
the ``Dict`` space's sorted key order, as :class:`dmarm_gym.envs.observation.ObservationSpec`.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from dmarm_gym.envs.observation import dict_and_flat
from dmarm_gym.envs.rules import RULES

__all__ = ["NAV_MEMORY_KEYS", "NavObservationSpec"]

#: entries that come from the DM-ARM map (its plan, rules, belief); ``use_memory_obs=False``
#: zeroes them, which is the no-map ablation (the robot still drives along the map's plan)
NAV_MEMORY_KEYS: tuple[str, ...] = (
    "activation", "corridor", "goal_distance", "place_confidence", "plan_ok",
    "rules_ahead", "rules_here", "waypoint",
)


class NavObservationSpec:
    """Shapes, bounds and flattening of the navigation observation.

    :param n_sectors: number of laser sectors.
    """

    def __init__(self, n_sectors: int) -> None:
        if n_sectors < 1:
            raise ValueError(f"n_sectors must be >= 1, got {n_sectors}")
        n_rules = len(RULES)
        layout: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
            "activation": ((0.0,) * 3, (1.0,) * 3),            # WM / EM / SM BMU activation
            "corridor": ((0.0,), (1.0,)),                       # the map's place is corridor-like
            "goal_distance": ((0.0,), (1.0,)),                  # plan length left / goal_range
            "laser": ((0.0,) * n_sectors, (1.0,) * n_sectors),  # sector minima / max range
            "mode": ((0.0,) * 3, (1.0,) * 3),                   # last mode, one-hot
            "place_confidence": ((0.0,), (1.0,)),               # semantic readout confidence
            "plan_ok": ((0.0,), (1.0,)),                        # the map has a path to the goal
            "rules_ahead": ((0.0,) * n_rules, (1.0,) * n_rules),  # rules of the plan ahead
            "rules_here": ((0.0,) * n_rules, (1.0,) * n_rules),   # rules of the map's place here
            "speed": ((-1.0, -1.0), (1.0, 1.0)),                # odometry v, omega (normalised)
            "waypoint": ((-1.0, -1.0, 0.0), (1.0, 1.0, 1.0)),   # plan carrot: sin, cos, distance
        }
        boxes = {k: spaces.Box(np.array(lo, np.float32), np.array(hi, np.float32), dtype=np.float32)
                 for k, (lo, hi) in layout.items()}
        self.dict_space, self.keys, self.slices, self.flat_space = dict_and_flat(boxes)
        self.size = self.flat_space.shape[0]
