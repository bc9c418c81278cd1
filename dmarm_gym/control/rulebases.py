"""The three behaviour rule bases (obstacle avoidance, wall following, fast speed) as data.

Conventions: distances in metres from the laser centre; bearings in radians in the robot
frame, positive = goal to the left; ``omega`` positive = turn left (counter-clockwise).
Wall following is written for a wall on the *right*; the left-wall case mirrors inputs
and output (see :class:`dmarm_gym.control.Behaviours`).
"""

from __future__ import annotations

import math

from dmarm_gym.control.fuzzy import Rule, RuleBase, Term, Variable

PI = math.pi
V_MIN, V_MAX = 0.05, 0.5          # paper: 0.05 .. 0.5 m/s
OMEGA_MAX = 1.5                    # rad/s
RANGE_CAP = 3.0                    # sector distances are clipped to this (m)


def _var(name: str, low: float, high: float, n: int, **terms: tuple) -> Variable:
    return Variable(name, low, high, n,
                    tuple(Term(k, "tri" if len(p) == 3 else "trap", tuple(p)) for k, p in terms.items()))


def _bearing() -> Variable:
    return _var("bearing", -PI, PI, 361,
                NB=(-PI, -PI, -1.2, -0.5), NS=(-1.0, -0.45, 0.0), Z=(-0.25, 0.0, 0.25),
                PS=(0.0, 0.45, 1.0), PB=(0.5, 1.2, PI, PI), ahead=(-1.0, -0.5, 0.5, 1.0))


def _goal_distance() -> Variable:
    return _var("goal_distance", 0.0, RANGE_CAP, 301, near=(0.0, 0.0, 0.15, 0.5),
                far=(0.15, 0.5, RANGE_CAP, RANGE_CAP))


def _side(name: str) -> Variable:
    return _var(name, 0.0, RANGE_CAP, 301, near=(0.0, 0.0, 0.3, 0.55),
                far=(0.3, 0.55, RANGE_CAP, RANGE_CAP))


def _front() -> Variable:
    return _var("front", 0.0, RANGE_CAP, 301, near=(0.0, 0.0, 0.35, 0.6),
                mid=(0.35, 0.75, 1.2), far=(0.8, 1.4, RANGE_CAP, RANGE_CAP))


def _v() -> Variable:
    return _var("v", V_MIN, V_MAX, 91, stop=(V_MIN, V_MIN, 0.1), slow=(0.06, 0.13, 0.2),
                medium=(0.15, 0.25, 0.35), fast=(0.3, 0.4, 0.47), top=(0.42, 0.48, V_MAX, V_MAX))


def _omega() -> Variable:
    return _var("omega", -OMEGA_MAX, OMEGA_MAX, 121, NB=(-1.5, -1.5, -1.0, -0.4),
                NS=(-0.9, -0.45, 0.0), Z=(-0.2, 0.0, 0.2), PS=(0.0, 0.45, 0.9),
                PB=(0.4, 1.0, 1.5, 1.5))


def R(then: dict, **when: str) -> Rule:
    """Shorthand: ``R({"v": "slow"}, front="near")``."""
    return Rule(dict(when), dict(then))


_SEEK = {"NB": "NB", "NS": "NS", "Z": "Z", "PS": "PS", "PB": "PB"}


def avoid_rulebase() -> RuleBase:
    """Obstacle avoidance: slow and careful (v <= ~0.25 m/s), steer to the freer side."""
    rules = [
        R({"v": "stop"}, front="near"),
        R({"v": "slow"}, front="mid", bearing="ahead", goal_distance="far"),
        R({"v": "medium"}, front="far", left="far", right="far", bearing="ahead",
          goal_distance="far"),
        R({"v": "slow"}, front="far", left="near", bearing="ahead", goal_distance="far"),
        R({"v": "slow"}, front="far", right="near", bearing="ahead", goal_distance="far"),
        R({"v": "stop"}, goal_distance="near"),
        R({"v": "stop"}, bearing="NB"),
        R({"v": "stop"}, bearing="PB"),
    ]
    # Goal seeking where the way ahead is clear; a side obstacle nudges away from it.
    for b, o in _SEEK.items():
        rules.append(R({"omega": o}, front="far", left="far", right="far", bearing=b))
    rules += [
        R({"omega": "NS"}, front="far", left="near", right="far"),
        R({"omega": "PS"}, front="far", left="far", right="near"),
        R({"omega": "Z"}, front="far", left="near", right="near"),
        # Blocked or closing ahead: turn to the free side, towards the goal if both are free.
        R({"omega": "PB"}, front="near", left="far", right="near"),
        R({"omega": "NB"}, front="near", left="near", right="far"),
        R({"omega": "PS"}, front="mid", left="far", right="near"),
        R({"omega": "NS"}, front="mid", left="near", right="far"),
    ]
    for side in ("near", "far"):
        for b, o in (("PB", "PB"), ("PS", "PB"), ("Z", "PS"), ("NS", "NB"), ("NB", "NB")):
            # Blocked with no freer side: towards the goal; dead ahead: a gentle left turn.
            rules.append(R({"omega": o}, front="near", left=side, right=side, bearing=b))
    for b, o in (("NB", "NB"), ("NS", "NS"), ("Z", "Z"), ("PS", "PS"), ("PB", "PB")):
        rules.append(R({"omega": o}, front="mid", left="far", right="far", bearing=b))
        rules.append(R({"omega": o}, front="mid", left="near", right="near", bearing=b))
    return RuleBase("avoid", (_front(), _side("left"), _side("right"), _bearing(),
                              _goal_distance()), (_v(), _omega()), tuple(rules))


def fast_rulebase() -> RuleBase:
    """Fast-speed moving: near 0.5 m/s when the way is clear, goal seeking, keep off the sides."""
    rules = [
        R({"v": "top"}, front="far", left="far", right="far", bearing="ahead",
          goal_distance="far"),
        R({"v": "fast"}, front="far", left="near", bearing="ahead", goal_distance="far"),
        R({"v": "fast"}, front="far", right="near", bearing="ahead", goal_distance="far"),
        R({"v": "medium"}, front="mid", bearing="ahead", goal_distance="far"),
        R({"v": "stop"}, front="near"),
        R({"v": "stop"}, goal_distance="near"),
        R({"v": "stop"}, bearing="NB"),
        R({"v": "stop"}, bearing="PB"),
    ]
    for b, o in _SEEK.items():
        rules.append(R({"omega": o}, front="far", bearing=b))
        rules.append(R({"omega": o}, front="mid", left="far", right="far", bearing=b))
    rules += [
        R({"omega": "NS"}, left="near", right="far"),
        R({"omega": "PS"}, left="far", right="near"),
        R({"omega": "PB"}, front="near", left="far", right="near"),
        R({"omega": "NB"}, front="near", left="near", right="far"),
        R({"omega": "PS"}, front="mid", left="far", right="near"),
        R({"omega": "NS"}, front="mid", left="near", right="far"),
    ]
    for side in ("near", "far"):
        rules.append(R({"omega": "PS"}, front="near", left=side, right=side, bearing="Z"))
        for b in ("PS", "PB"):
            rules.append(R({"omega": "PB"}, front="near", left=side, right=side, bearing=b))
        for b in ("NS", "NB"):
            rules.append(R({"omega": "NB"}, front="near", left=side, right=side, bearing=b))
    for b, o in _SEEK.items():
        rules.append(R({"omega": o}, front="mid", left="near", right="near", bearing=b))
    return RuleBase("fast", (_front(), _side("left"), _side("right"), _bearing(),
                             _goal_distance()), (_v(), _omega()), tuple(rules))


def wall_rulebase() -> RuleBase:
    """Right-wall following blended with goal seeking.

    Inputs: ``side_error`` = wall distance minus the reference (m, positive = too far),
    ``heading`` = robot heading relative to the wall line (rad, positive = turned away
    from the wall), ``front``, ``bearing``, ``goal_distance``.
    """
    side_error = _var("side_error", -0.6, 0.6, 241, close=(-0.6, -0.6, -0.25, 0.0),
                      ok=(-0.2, 0.0, 0.2), far=(0.0, 0.25, 0.6, 0.6))
    heading = _var("heading", -0.8, 0.8, 321, toward=(-0.8, -0.8, -0.35, 0.0),
                   parallel=(-0.2, 0.0, 0.2), away=(0.0, 0.35, 0.8, 0.8))
    rules = [
        R({"v": "fast"}, front="far", side_error="ok", heading="parallel", bearing="ahead",
          goal_distance="far"),
        R({"v": "medium"}, front="far", side_error="close", bearing="ahead", goal_distance="far"),
        R({"v": "medium"}, front="far", side_error="far", bearing="ahead", goal_distance="far"),
        R({"v": "medium"}, front="far", heading="toward", bearing="ahead", goal_distance="far"),
        R({"v": "medium"}, front="far", heading="away", bearing="ahead", goal_distance="far"),
        R({"v": "slow"}, front="mid", bearing="ahead", goal_distance="far"),
        R({"v": "stop"}, front="near"),
        R({"v": "stop"}, goal_distance="near"),
        R({"v": "stop"}, bearing="NB"),
        R({"v": "stop"}, bearing="PB"),
    ]
    # PD-like wall tracking (rows: side error, columns: heading).
    table = {("close", "toward"): "PB", ("close", "parallel"): "PS", ("close", "away"): "Z",
             ("ok", "toward"): "PS", ("ok", "parallel"): "Z", ("ok", "away"): "NS",
             ("far", "toward"): "Z", ("far", "parallel"): "NS", ("far", "away"): "NB"}
    for (e, h), o in table.items():
        rules.append(R({"omega": o}, side_error=e, heading=h, bearing="ahead"))
    rules += [
        # The waypoint is well off the wall line (corridor end, turn): seek it.
        R({"omega": "NB"}, bearing="NB"),
        R({"omega": "PB"}, bearing="PB"),
        # Obstacle ahead: turn away from the wall (left).
        R({"omega": "PB"}, front="near"),
    ]
    return RuleBase("wall", (side_error, heading, _front(), _bearing(), _goal_distance()),
                    (_v(), _omega()), tuple(rules))
