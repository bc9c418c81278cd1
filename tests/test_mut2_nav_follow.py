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
