"""Fuzzy moving behaviours and the route follower.

- :class:`Mode` -- AVOID (obstacle avoidance), WALL (wall following), FAST (fast speed).
- :class:`Behaviours` -- ``command(mode, ranges, angles, goal_bearing, goal_distance)``.
- :class:`RouteFollower`, :func:`run_traverse`, :data:`PAPER_RULES` -- driving a floor's route.
"""

from dmarm_gym.control.behaviours import Behaviours, Mode, lookup_table, rulebase

__all__ = ["Behaviours", "Mode", "lookup_table", "rulebase"]
from dmarm_gym.control.route import (
    FAST_CLEARANCE,
    PAPER_RULES,
    RouteFollower,
    TraverseResult,
    paper_switch,
    run_traverse,
)

__all__ += ["FAST_CLEARANCE", "PAPER_RULES", "RouteFollower", "TraverseResult", "paper_switch",
            "run_traverse"]
