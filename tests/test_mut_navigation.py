"""``navigation/`` values found unpinned by mutation samples (``tools/mutation.py``)."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from dmarm_gym.navigation.planner import TopoPlanner


def _chain() -> nx.Graph:
    g = nx.Graph()
    for i, x in enumerate((0.0, 1.0, 2.0, 4.0)):
        g.add_node(i, pos=(x, 0.0))
    g.add_edge(0, 1)                 # no weight attribute: 1 per edge
    g.add_edge(1, 2)
    g.add_edge(2, 3, weight=2.0)
    return g


def test_an_edge_without_a_weight_counts_one() -> None:
    p = TopoPlanner(_chain())
    path = p.plan_to_node(0, 3)
    assert path == [0, 1, 2, 3]
    assert p.path_length(path) == pytest.approx(1.0 + 1.0 + 2.0)
    assert p.path_length([0, 1]) == pytest.approx(1.0)
    g = _chain()
    g.add_edge(0, 3)                 # one unweighted hop beats 4 along the chain
    assert TopoPlanner(g).plan_to_node(0, 3) == [0, 3]


def test_a_pose_array_is_a_position() -> None:
    p = TopoPlanner(_chain())
    # (x, y, theta) arrays and (x, y) arrays of any dtype name the same nearest node
    assert p.nearest_node(np.array([3.9, 0.2, 1.5])) == 3
    assert p.nearest_node(np.array([1.1, -0.3])) == 1
    assert p.nearest_node(np.array([2, 0])) == 2
    assert p.nearest_node(np.array([0.2, 0.1], dtype=np.float32)) == 0
    assert p.nearest_node((2.9, 0.0, 0.0)) == 2


def _follower_line(xs, goal, **kw):
    from dmarm_gym.navigation.follow import PathFollower

    g = nx.Graph()
    for i, x in enumerate(xs):
        g.add_node(i, pos=(float(x), 0.0), label=None)
    for i in range(len(xs) - 1):
        g.add_edge(i, i + 1, weight=float(xs[i + 1] - xs[i]))
    return PathFollower(TopoPlanner(g), goal=goal, **kw)


def test_progress_on_two_metre_segments() -> None:
    f = _follower_line([0.0, 2.0, 4.0, 6.0], goal=3)
    f.replan((3.0, 0.0), start=1)           # joins after the 2-4 segment: robot, 4, 6
    assert f.points.tolist() == [[3.0, 0.0], [4.0, 0.0], [6.0, 0.0]]
    f.waypoint((3.0, 0.0), time=0.0)
    assert f.remaining == pytest.approx(3.0)
    f.waypoint((5.0, 0.2), time=1.0)        # half way along the 2 m segment 4 -> 6
    assert f.progress == pytest.approx(1.0 + 0.5 * 2.0)
    assert f.remaining == pytest.approx(1.0)


def test_carrot_on_segments_shorter_than_the_lookahead() -> None:
    # 0.1 m segments: the lookahead circle (0.75 m) crosses the segment 0.7 -> 0.8 half way
    f = _follower_line([0.1 * i for i in range(11)], goal=10)
    f.replan((0.0, 0.0), start=0)
    wp = f.waypoint((0.0, 0.0), time=0.0)
    assert wp == pytest.approx([0.75, 0.0])
    wp = f.waypoint((0.32, 0.0), time=1.0)  # no path point 0.75 m from 0.32 (that is 1.07): the end
    assert wp == pytest.approx([1.0, 0.0])


def test_a_one_point_path_is_left_when_the_robot_is_far_from_it() -> None:
    from dmarm_gym.navigation.follow import PathFollower

    p = TopoPlanner(nx.Graph([(0, 9)]))
    p.graph.nodes[0]["pos"] = (0.0, 0.0)
    f = PathFollower(p, goal=9)                 # the goal has no stored location
    assert f.replan((0.3, 0.5), start=9) is True
    assert f.points.tolist() == [[0.3, 0.5]]
    f.waypoint((0.3, 1.5), time=0.0)            # 1.0 m from the path's one point: kept
    assert f.replans == 1
    f.waypoint((0.3, 2.5), time=0.0)            # 2.0 m > replan_distance 1.5: re-planned
    assert f.replans == 2


def test_free_cells_of_each_place_by_hand() -> None:
    from test_navigation_metrics_core import _three_rooms

    from dmarm_gym.navigation.metrics import FloorDistances

    floor = _three_rooms()                  # left [0, 4], mid [4, 6], right [6, 10], y in [0, 2]
    fd = FloorDistances(floor, cell=0.5, clearance=0.0)
    cells = {p: fd.free_cells(p) for p in ("left", "mid", "right")}
    # cell centres 0.25, 0.75, ...: 8 x 4 cells left and right, 4 x 4 in the middle
    assert {p: len(c) for p, c in cells.items()} == {"left": 32, "mid": 16, "right": 32}
    for p, c in cells.items():
        assert all(floor.region_at(float(x), float(y)) == p for x, y in c), p
    np.testing.assert_allclose(sorted(set(cells["mid"][:, 0].tolist())), [4.25, 4.75, 5.25, 5.75])
    with pytest.raises(ValueError, match="unknown place 'attic'"):
        fd.free_cells("attic")


def test_replan_joins_the_nearest_segment_on_two_metre_segments() -> None:
    f = _follower_line([0.0, 2.0, 4.0, 6.0], goal=3)
    f.replan((3.0, 0.5), start=0)            # 0.5 m above the 2-4 segment, 1.1 m from the others
    assert f.points.tolist() == [[3.0, 0.5], [4.0, 0.0], [6.0, 0.0]]


def test_replan_looks_for_the_join_within_the_window_along_a_path_in_y() -> None:
    from dmarm_gym.navigation.follow import PathFollower

    g = nx.Graph()
    for i in range(6):
        g.add_node(i, pos=(0.0, float(i)), label=None)          # x = 0, y = 0 .. 5
    for i in range(5):
        g.add_edge(i, i + 1, weight=1.0)
    # robot at (0.1, 4.5), 3.5 m from the first segment: the join is looked for among the
    # segments that end within window + 3.5 m along the path
    f = PathFollower(TopoPlanner(g), goal=5, window=0.5)
    f.replan((0.1, 4.5), start=0)            # ends at 1, 2, 3, 4 m <= 4.0: the nearest is 3-4
    assert f.points.tolist() == [[0.1, 4.5], [0.0, 4.0], [0.0, 5.0]]
    f = PathFollower(TopoPlanner(g), goal=5, window=1.5)
    f.replan((0.1, 4.5), start=0)            # 5 m <= 5.0: segment 4-5, 0.1 m away, is in
    assert f.points.tolist() == [[0.1, 4.5], [0.0, 5.0]]

def test_a_robot_behind_the_path_start_is_off_the_path() -> None:
    f = _follower_line([0.0, 1.0, 2.0, 3.0], goal=3)
    f.replan((0.0, 0.0), start=0)
    f.waypoint((-1.0, 0.0), time=0.0)        # 1 m behind the start: kept (<= 1.5 m)
    assert f.replans == 1 and f.progress == 0.0
    f.waypoint((-2.0, 0.0), time=0.0)        # 2 m behind the start: off the path, re-planned
    assert f.replans == 2


def test_progress_near_the_end_of_a_segment_along_y() -> None:
    from dmarm_gym.navigation.follow import PathFollower

    g = nx.Graph()
    for i in range(6):
        g.add_node(i, pos=(0.0, float(i)), label=None)
    for i in range(5):
        g.add_edge(i, i + 1, weight=1.0)
    f = PathFollower(TopoPlanner(g), goal=5)
    f.replan((0.0, 0.0), start=0)
    f.waypoint((0.0, 2.9), time=0.0)         # 0.9 of the way along segment 2-3: 2.9 m, not 3
    assert f.progress == pytest.approx(2.9) and f.remaining == pytest.approx(2.1)
    f.waypoint((0.3, 3.2), time=1.0)         # 0.3 m beside the path at 3.2 m
    assert f.progress == pytest.approx(3.2) and f.replans == 1


def test_a_one_value_position_array_is_refused_by_name() -> None:
    p = TopoPlanner(_chain())
    with pytest.raises(ValueError, match=r"position must have at least \(x, y\), got shape \(1,\)"):
        p.nearest_node(np.array([1.0]))
    with pytest.raises(ValueError, match="position must be finite"):
        p.nearest_node(np.array([1.0, np.nan]))
