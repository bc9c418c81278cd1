"""PathFollower's settings, thresholds and geometry on straight chains (distances by hand)."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from dmarm_gym.navigation.follow import PathFollower
from dmarm_gym.navigation.planner import TopoPlanner


def _line(n: int = 6) -> TopoPlanner:
    g = nx.Graph()
    for i in range(n):
        g.add_node(i, pos=(float(i), 0.0), label=None)
    for i in range(n - 1):
        g.add_edge(i, i + 1, weight=1.0)
    return TopoPlanner(g)


@pytest.mark.parametrize("name", ["lookahead", "window", "replan_distance", "stall_time"])
@pytest.mark.parametrize("bad", [0, -1.0, True, "1", math.inf, math.nan, None])
def test_each_setting_must_be_a_finite_positive_number(name: str, bad) -> None:
    with pytest.raises(ValueError, match=f"{name} must be a finite number > 0"):
        PathFollower(_line(), goal=5, **{name: bad})


def test_settings_are_kept_as_floats() -> None:
    f = PathFollower(_line(), goal=5, lookahead=1, window=1e-9, replan_distance=2, stall_time=3)
    assert (f.lookahead, f.window, f.replan_distance, f.stall_time) == (1.0, 1e-9, 2.0, 3.0)
    assert isinstance(f.lookahead, float)
    assert f.path is None and f.replans == 0 and f.progress == 0.0 and f.remaining == math.inf


def test_default_lookahead_and_remaining_along_a_line() -> None:
    f = PathFollower(_line(), goal=5)
    wp = f.waypoint((1.5, 0.0))
    assert wp == pytest.approx([2.25, 0.0])                   # 0.75 m ahead on the line
    assert f.remaining == pytest.approx(3.5) and f.progress == 0.0   # the path starts at the robot
    wp = f.waypoint((2.5, 0.0), time=1.0)
    assert f.progress == pytest.approx(1.0) and f.remaining == pytest.approx(2.5)
    assert wp == pytest.approx([3.25, 0.0])
    assert f.waypoint((4.6, 0.0), time=2.0) == pytest.approx([5.0, 0.0])   # less than 0.75 left: the end


def test_carrot_crosses_the_lookahead_circle_off_the_line() -> None:
    f = PathFollower(_line(), goal=5, lookahead=1.0)
    wp = f.waypoint((1.0, 0.6))
    # the path starts at the robot and joins at node 2 (after the nearest segment 1 -> 2): the carrot is
    # 1 m along the leg (1, 0.6) -> (2, 0), of length sqrt(1.36)
    u = 1.0 / math.sqrt(1.36)
    assert wp == pytest.approx([1.0 + u, 0.6 - 0.6 * u])
    wp = f.waypoint((2.0, 0.6), time=0.1)
    # on the line beyond node 2: the circle of radius 1 around (2, 0.6) meets y = 0 at 2 + sqrt(1 - 0.36)
    assert wp == pytest.approx([2.8, 0.0])


def test_default_replan_distance_is_one_and_a_half_metres() -> None:
    f = PathFollower(_line(), goal=5)
    f.waypoint((1.0, 0.0))
    f.waypoint((1.0, 1.45), time=0.1)                        # 1.45 m off the path: kept
    assert f.replans == 1
    f.waypoint((1.0, 1.55), time=0.2)                        # 1.55 m: re-planned
    assert f.replans == 2


def test_default_stall_time_is_eight_seconds_and_progress_must_grow_by_a_tenth() -> None:
    f = PathFollower(_line(), goal=5)
    f.waypoint((1.0, 0.0), time=0.0)
    f.waypoint((1.05, 0.0), time=4.0)                        # +0.05 m: not counted as progress
    f.waypoint((1.05, 0.0), time=7.9)
    assert f.replans == 1
    f.waypoint((1.05, 0.0), time=8.1)                        # 8.1 s since the last 0.1 m gain
    assert f.replans == 2
    f.waypoint((1.05, 0.0), time=8.2)
    f.waypoint((1.3, 0.0), time=9.0)                         # +0.25 m: progress, timer restarts
    f.waypoint((1.3, 0.0), time=16.9)
    assert f.replans == 2
    f.waypoint((1.3, 0.0), time=17.1)
    assert f.replans == 3


def test_replan_from_a_given_start_and_from_the_nearest_node() -> None:
    f = PathFollower(_line(), goal=5)
    assert f.replan((0.0, 0.0), start=3) is True
    assert f.path == [3, 4, 5] and f.replans == 1
    assert f.points[0].tolist() == [0.0, 0.0] and f.remaining == pytest.approx(5.0)
    assert f.replan((2.2, 0.0), start="nowhere") is True      # unknown start: nearest node
    assert f.path[0] == 2
    assert np.array_equal(f.points[-1], [5.0, 0.0])


def test_path_joins_after_the_segment_nearest_the_robot() -> None:
    f = PathFollower(_line(), goal=5)
    f.replan((2.6, 0.0))                                     # nearest node 3: the plan 3 -> 4 -> 5
    # the nearest segment is 3 -> 4, so the path is robot -> 4 -> 5 (node 3 itself is dropped)
    assert f.path == [3, 4, 5]
    assert f.points.tolist() == [[2.6, 0.0], [4.0, 0.0], [5.0, 0.0]]
    assert f.remaining == pytest.approx(2.4)


def test_unreachable_goal_clears_the_path() -> None:
    p = _line()
    p.graph.add_node(9, pos=(20.0, 0.0), label=None)
    f = PathFollower(p, goal=9)
    assert f.replan((0.0, 0.0)) is False
    assert f.path is None and f.points.shape == (0, 2) and f.remaining == math.inf and f.replans == 1


def test_progress_reaches_the_last_segment() -> None:
    f = PathFollower(_line(), goal=5)
    f.replan((0.0, 0.0), start=0)                 # path robot -> 1 -> 2 -> 3 -> 4 -> 5
    for t, x in enumerate((1.0, 2.0, 3.0, 4.0, 4.8)):
        f.waypoint((x, 0.0), time=float(t))
    assert f.progress == pytest.approx(4.8) and f.remaining == pytest.approx(0.2) and f.replans == 1


def test_progress_along_a_path_that_goes_up() -> None:
    g = nx.Graph()
    for i in range(5):
        g.add_node(i, pos=(2.0, 1.0 + i), label=None)           # x = 2, y = 1 .. 5
    for i in range(4):
        g.add_edge(i, i + 1, weight=1.0)
    f = PathFollower(TopoPlanner(g), goal=4)
    f.replan((2.0, 1.0), start=0)
    f.waypoint((2.1, 2.0), time=0.0)
    assert f.progress == pytest.approx(1.0)                     # projected onto x = 2
    wp = f.waypoint((2.0, 3.5), time=1.0)
    assert f.progress == pytest.approx(2.5) and wp == pytest.approx([2.0, 4.25])


def test_the_goal_node_itself_is_a_one_point_path() -> None:
    f = PathFollower(_line(), goal=0)
    wp = f.waypoint((0.2, 0.1))                                 # nearest node: the goal
    assert f.path == [0] and f.points.tolist() == [[0.2, 0.1], [0.0, 0.0]]
    assert wp.tolist() == [0.0, 0.0] and f.remaining == pytest.approx(math.hypot(0.2, 0.1))


def test_a_goal_without_a_stored_location_leaves_the_robot_as_the_path() -> None:
    p = _line()
    p.graph.add_node(9, label=None)                             # no "pos"
    p.graph.add_edge(0, 9, weight=1.0)
    f = PathFollower(p, goal=9)
    assert f.replan((0.3, 5.0), start=9) is True                # at the goal node already
    assert f.points.tolist() == [[0.3, 5.0]] and f.remaining == 0.0
    # the one-point path: the robot is on it (distance 0), so no re-plan; the carrot is the robot
    assert f.waypoint((0.3, 5.0)).tolist() == [0.3, 5.0] and f.replans == 1
