"""PathFollower behaviours found unpinned by the fifth mutation pass (``tools/mutation.py``).

Every expected value is worked out by hand on straight chains of nodes.
"""

from __future__ import annotations

import math

import networkx as nx
import pytest

from dmarm_gym.navigation.follow import PathFollower
from dmarm_gym.navigation.planner import TopoPlanner


def _chain(pts, goal, **kw) -> PathFollower:
    """A follower on the chain of nodes 0, 1, ... at ``pts`` (edges weighted by length)."""
    g = nx.Graph()
    for i, (x, y) in enumerate(pts):
        g.add_node(i, pos=(float(x), float(y)), label=None)
    for i in range(len(pts) - 1):
        g.add_edge(i, i + 1, weight=math.dist(pts[i], pts[i + 1]))
    return PathFollower(TopoPlanner(g), goal=goal, **kw)


def test_replan_without_a_time_starts_the_stall_clock_at_zero() -> None:
    f = _chain([(0, 0), (1, 0), (2, 0), (3, 0)], goal=3)
    assert f.replan((0.0, 0.0), start=0)
    f.waypoint((0.05, 0.0), time=7.5)      # 7.5 s since the plan at t = 0 (< 8 s): kept
    assert f.replans == 1
    g = _chain([(0, 0), (1, 0), (2, 0), (3, 0)], goal=3)
    assert g.replan((0.0, 0.0), start=0)
    g.waypoint((0.05, 0.0), time=8.2)      # 8.2 s since the plan at t = 0: re-planned
    assert g.replans == 2


def test_a_two_node_plan_joins_after_its_nearest_segment() -> None:
    f = _chain([(0, 0), (1, 0)], goal=1)
    assert f.replan((0.5, 0.0), start=0)
    # the plan 0 -> 1 has one segment, nearest to the robot: the path is robot -> node 1 only
    assert f.path == [0, 1]
    assert f.points.tolist() == [[0.5, 0.0], [1.0, 0.0]]
    assert f.remaining == pytest.approx(0.5)


def test_a_one_point_path_keeps_zero_progress() -> None:
    p = TopoPlanner(nx.Graph())
    p.graph.add_node(0, label=None)                              # the goal has no stored location
    p.update(p.graph)
    f = PathFollower(p, goal=0)
    assert f.replan((2.0, 3.0), start=0)
    assert f.points.tolist() == [[2.0, 3.0]]
    assert f.waypoint((2.0, 3.0), time=0.5).tolist() == [2.0, 3.0]
    assert f.progress == 0.0 and f.remaining == 0.0


def test_progress_at_the_very_end_of_the_path_stays_there() -> None:
    f = _chain([(0, 0), (1, 0), (2, 0), (3, 0)], goal=3)
    assert f.replan((0.0, 0.0), start=0)
    f.waypoint((3.5, 0.0), time=0.0)       # past the end: projected onto the end, s = 3
    assert f.progress == 3.0 and f.remaining == 0.0
    # progress at the last point: the robot is still projected onto the last segment
    assert f.waypoint((3.5, 0.0), time=0.1).tolist() == [3.0, 0.0]
    assert f.progress == 3.0 and f.replans == 1
    assert f.waypoint((2.5, 0.0), time=0.2).tolist() == [3.0, 0.0]   # no way back
    assert f.progress == 3.0


def test_two_nodes_at_one_stored_location_make_a_zero_length_segment() -> None:
    # nodes 1 and 2 share (1, 0): the plan's segment 1 -> 2 has length 0
    f = _chain([(0, 0), (1, 0), (1, 0), (2, 0), (3, 0)], goal=4)
    assert f.replan((0.5, 0.2), start=0)
    # nearest segment 0 -> 1 (0.2 m), the zero-length one is 0.54 m away: join after segment 0
    assert f.points.tolist() == [[0.5, 0.2], [1.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]
    first = math.hypot(0.5, 0.2)
    assert f.remaining == pytest.approx(first + 2.0)
    wp = f.waypoint((1.0, 0.0), time=0.0)
    # on (1, 0): the end of the first leg, progress = its length; the carrot 0.75 m further
    assert f.progress == pytest.approx(first) and f.remaining == pytest.approx(2.0)
    assert wp == pytest.approx([1.75, 0.0])
    f.waypoint((1.5, 0.1), time=1.0)
    assert f.progress == pytest.approx(first + 0.5) and f.replans == 1


def test_the_join_is_the_segment_nearest_to_the_robot_not_its_extension() -> None:
    # an L: (0, 0) -> (1, 0) -> (1, 1) -> (1, 2); the robot at (1.5, 0.4) is 0.64 m from the
    # first segment's end and 0.5 m from the second segment: join after the second
    f = _chain([(0, 0), (1, 0), (1, 1), (1, 2)], goal=3)
    assert f.replan((1.5, 0.4), start=0)
    assert f.points.tolist() == [[1.5, 0.4], [1.0, 1.0], [1.0, 2.0]]
    # a zigzag (0, 0) -> (2, 0) -> (2, 2) -> (4, 2): the robot at (1, 1.8) is 1.0 m from the
    # second segment and 1.02 m from the third's start (0.2 m from its backward extension)
    f = _chain([(0, 0), (2, 0), (2, 2), (4, 2)], goal=3, window=5.0)
    assert f.replan((1.0, 1.8), start=0)
    assert f.points.tolist() == [[1.0, 1.8], [2.0, 2.0], [4.0, 2.0]]


def test_the_robot_is_projected_only_from_the_segment_of_its_progress_on() -> None:
    f = _chain([(i, 0) for i in range(6)], goal=5)
    assert f.replan((0.0, 0.0), start=0)
    f.waypoint((2.0, 0.0), time=0.0)                 # progress 2 m: the segments from 2 -> 3 on
    assert f.progress == 2.0
    # (1, 1.2) is 1.2 m from the segment 1 -> 2 behind the progress, but 1.56 m from (2, 0): off the path
    f.waypoint((1.0, 1.2), time=0.1)
    assert f.replans == 2 and f.points[0].tolist() == [1.0, 1.2]


def test_a_failed_replan_while_following_leaves_no_path() -> None:
    f = _chain([(i, 0) for i in range(6)], goal=5)
    assert f.waypoint((0.0, 0.0), time=0.0) is not None
    g = f.planner.graph.copy()
    g.remove_edge(3, 4)
    f.planner.update(g)
    assert f.waypoint((3.0, 2.0), time=0.1) is None      # 2 m off: re-plan from node 3, cut off
    assert f.path is None and f.replans == 2 and f.remaining == math.inf


def test_a_robot_farther_than_the_lookahead_from_the_path_steers_to_the_next_point() -> None:
    f = _chain([(i, 0) for i in range(6)], goal=5)
    assert f.replan((0.0, 0.0), start=0)
    f.waypoint((1.0, 0.0), time=0.0)
    # 1 m beside the path at progress 1: the whole next segment is outside the 0.75 m circle,
    # so the carrot is that segment's end
    assert f.waypoint((1.0, 1.0), time=0.1).tolist() == [2.0, 0.0]
    assert f.progress == 1.0 and f.replans == 1


def test_the_same_geometry_away_from_the_origin() -> None:
    # a chain along x from (10, 5): the robot 0.1 m beside the middle of the second segment
    f = _chain([(10, 5), (11, 5), (12, 5), (13, 5)], goal=3)
    assert f.replan((11.5, 5.1), start=0)
    assert f.points.tolist() == [[11.5, 5.1], [12.0, 5.0], [13.0, 5.0]]
    f.waypoint((12.2, 5.3), time=0.0)
    # projected at (12.2, 5): the path robot -> (12, 5) is sqrt(0.26) long, then 0.2 m further
    assert f.progress == pytest.approx(math.sqrt(0.26) + 0.2)
    assert f.waypoint((12.2, 5.0), time=0.1) == pytest.approx([12.95, 5.0])
    # the same along y from (5, 10)
    f = _chain([(5, 10), (5, 11), (5, 12), (5, 13)], goal=3)
    assert f.replan((5.1, 11.5), start=0)
    assert f.points.tolist() == [[5.1, 11.5], [5.0, 12.0], [5.0, 13.0]]


def test_the_join_on_half_metre_segments() -> None:
    # map nodes 0.5 m apart (the usual spacing); the robot at (0.8, 0.1): 0.32 m from the first
    # segment's end, 0.1 m above the second, 0.22 m from the third's start: join after the second
    f = _chain([(0.5 * i, 0) for i in range(5)], goal=4)
    assert f.replan((0.8, 0.1), start=0)
    assert f.points.tolist() == [[0.8, 0.1], [1.0, 0.0], [1.5, 0.0], [2.0, 0.0]]
    f.waypoint((1.2, 0.0), time=0.0)
    # the leg robot -> (1, 0) is sqrt(0.05) long, then 0.2 m along the next half metre
    assert f.progress == pytest.approx(math.sqrt(0.05) + 0.2)


def test_a_next_segment_that_cuts_the_circle_from_outside_gives_its_end() -> None:
    f = _chain([(i, 0) for i in range(6)], goal=5)
    assert f.replan((0.0, 0.0), start=0)
    f.waypoint((1.0, 0.0), time=0.0)
    # at (1.5, 0.6) the segment (1, 0) -> (2, 0) starts and ends 0.78 m away, outside the
    # 0.75 m circle it cuts (0.6 m from the robot): the carrot is its end, not a crossing
    assert f.waypoint((1.5, 0.6), time=0.1).tolist() == [2.0, 0.0]
    assert f.progress == 1.5


def test_waypoint_without_a_time_is_at_time_zero() -> None:
    f = _chain([(0, 0), (1, 0), (2, 0), (3, 0)], goal=3)
    f.waypoint((0.0, 0.0))                 # plans and takes progress at t = 0
    f.waypoint((0.05, 0.0), time=7.5)      # 7.5 s later, no 0.1 m gain: kept (< 8 s)
    assert f.replans == 1
    f.waypoint((0.05, 0.0), time=8.1)
    assert f.replans == 2
