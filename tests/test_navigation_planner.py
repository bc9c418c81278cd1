"""Planning on hand-built topological maps (no memory or world needed)."""

from __future__ import annotations

import random

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dmarm_gym.navigation import TopoPlanner, plan_path, waypoint_along
from dmarm_gym.navigation.planner import shortest_path_tree


def corridor_map() -> nx.Graph:
    """Study (0-2) -- corridor (3-5) -- rest (6, 7); a long shortcut 0-7 of 20 m."""
    g = nx.Graph()
    labels = ["study area"] * 3 + ["corridor"] * 3 + ["rest area"] * 2
    for i, lab in enumerate(labels):
        g.add_node(i, pos=(float(i), 0.0), label=lab, confidence=1.0)
    for i in range(7):
        g.add_edge(i, i + 1, weight=1.0, kind="topology", count=1)
    g.add_edge(0, 7, weight=20.0, kind="topology", count=0)
    g.add_node(8, pos=None, label=None, confidence=0.0)  # isolated, no location
    return g


def test_plan_path_prefers_short_total_length() -> None:
    g = corridor_map()
    assert plan_path(g, 0, 7) == list(range(8))
    g.edges[0, 7]["weight"] = 2.0
    assert plan_path(g, 0, 7) == [0, 7]


def test_plan_path_to_nearest_of_several_goals() -> None:
    g = corridor_map()
    assert plan_path(g, 4, [0, 6]) == [4, 5, 6]
    assert plan_path(g, 2, {0, 6}) == [2, 1, 0]
    assert plan_path(g, 3, 3) == [3]


def test_plan_path_unreachable_and_bad_nodes() -> None:
    g = corridor_map()
    assert plan_path(g, 8, 0) is None
    with pytest.raises(ValueError, match="start_node"):
        plan_path(g, 99, 0)
    with pytest.raises(ValueError, match="goal"):
        plan_path(g, 0, 99)
    with pytest.raises(ValueError, match="goal"):
        plan_path(g, 0, [])
    with pytest.raises(TypeError, match="networkx"):
        plan_path({0: [1]}, 0, 1)  # type: ignore[arg-type]
    g.edges[0, 1]["weight"] = float("nan")
    with pytest.raises(ValueError, match="weight"):
        plan_path(g, 0, 7)


def test_planner_places_and_unknown_place() -> None:
    planner = TopoPlanner(corridor_map())
    assert planner.places == ("corridor", "rest area", "study area")
    assert planner.plan_to_place(1, "rest area") == [1, 2, 3, 4, 5, 6]
    with pytest.raises(ValueError, match=r"kitchen.*corridor.*rest area.*study area"):
        planner.plan_to_place(1, "kitchen")
    with pytest.raises(ValueError, match="start node"):
        planner.plan_to_place(42, "corridor")


def test_planner_to_position_and_waypoints() -> None:
    planner = TopoPlanner(corridor_map())
    assert planner.nearest_node((5.2, 0.4)) == 5
    path = planner.plan_to_position(0, (5.2, 0.4))
    assert path == [0, 1, 2, 3, 4, 5]
    assert planner.path_length(path) == pytest.approx(5.0)
    wp = planner.next_waypoint(path, (0.1, 0.3), lookahead=1.5)
    np.testing.assert_allclose(wp, (1.6, 0.0))  # projection 0.1 plus 1.5 m along the path
    np.testing.assert_allclose(planner.next_waypoint(path, (4.2, 0.0), lookahead=1.5), (5.0, 0.0))


def test_waypoint_skips_path_nodes_behind_the_robot() -> None:
    # map locations are averages: a path can start at a node behind the robot and then jump ahead
    points = np.array([[9.5, 0.0], [9.0, 0.0], [15.0, 0.0], [16.0, 0.0]])
    for x in (9.6, 9.75, 9.9, 10.5):
        wp = waypoint_along(points, (x, 0.1), lookahead=0.75)
        assert wp[0] == pytest.approx(x + 0.75)
    # far from the path: project on its nearest point (9.0) and look ahead from there
    np.testing.assert_allclose(waypoint_along(points, (0.0, 0.0), 0.75), (9.75, 0.0))
    np.testing.assert_allclose(waypoint_along(points[:1], (0.0, 0.0), 0.75), (9.5, 0.0))
    assert waypoint_along(np.zeros((0, 2)), (0.0, 0.0)) is None
    # zero-length segments (two nodes at the same place) are harmless
    dup = np.array([[0.0, 0.0], [0.0, 0.0], [2.0, 0.0]])
    np.testing.assert_allclose(waypoint_along(dup, (0.0, 0.0), 1.0), (1.0, 0.0))


def test_squared_costs_prefer_short_hops_and_max_edge_drops_long_edges() -> None:
    g = corridor_map()
    g.edges[0, 7]["weight"] = 6.5  # a shortcut shorter than the 7 m chain
    assert TopoPlanner(g).plan_to_node(0, 7) == [0, 7]
    assert TopoPlanner(g, power=2.0).plan_to_node(0, 7) == list(range(8))  # 7 < 6.5 ** 2
    assert TopoPlanner(g, max_edge=3.0).plan_to_node(0, 7) == list(range(8))
    assert TopoPlanner(g, max_edge=0.5).plan_to_node(0, 7) is None
    with pytest.raises(ValueError, match="power"):
        TopoPlanner(g, power=0.0)
    with pytest.raises(ValueError, match="max_edge"):
        TopoPlanner(g, max_edge=-1.0)


def test_place_centre_is_the_medoid() -> None:
    planner = TopoPlanner(corridor_map())
    assert planner.place_centre("corridor") == 4
    assert planner.place_centre("study area") == 1
    with pytest.raises(ValueError, match="unknown place"):
        planner.place_centre("kitchen")
    with pytest.raises(ValueError, match="position"):
        planner.nearest_node((np.nan, 0.0))
    with pytest.raises(ValueError, match="position"):
        planner.nearest_node((1.0,))


def test_planner_update_drops_stale_trees() -> None:
    g = corridor_map()
    planner = TopoPlanner(g)
    assert planner.plan_to_place(0, "rest area") == [0, 1, 2, 3, 4, 5, 6]
    g2 = g.copy()
    g2.remove_edge(2, 3)
    planner.update(g2)
    assert planner.plan_to_place(0, "rest area") == [0, 7]


def test_empty_map_has_no_places() -> None:
    planner = TopoPlanner(nx.Graph())
    assert planner.places == ()
    assert planner.nearest_node((0.0, 0.0)) is None
    with pytest.raises(ValueError, match="places on the map: \\[\\]"):
        planner.nodes_of("corridor")


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=2, max_value=25), st.integers(min_value=0, max_value=10_000))
def test_plan_path_matches_networkx(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    g = nx.gnp_random_graph(n, 0.3, seed=seed)
    for a, b in g.edges:
        g.edges[a, b]["weight"] = float(rng.uniform(0.1, 5.0))
    start, goal = int(rng.integers(n)), int(rng.integers(n))
    path = plan_path(g, start, goal)
    if nx.has_path(g, start, goal):
        expected = nx.shortest_path_length(g, start, goal, weight="weight")
        assert path is not None and path[0] == start and path[-1] == goal
        assert nx.path_weight(g, path, "weight") == pytest.approx(expected)
    else:
        assert path is None


@pytest.mark.parametrize("bad", [(np.nan, 0.0), (1.0,), "here"])
def test_malformed_node_positions_are_rejected(bad) -> None:
    g = corridor_map()
    g.nodes[3]["pos"] = bad
    with pytest.raises(ValueError, match="node 3"):
        TopoPlanner(g)


def test_shortest_path_tree_matches_networkx_multi_source_dijkstra() -> None:
    rng = random.Random(0)
    for trial in range(150):
        n = rng.randint(1, 60)
        g = nx.gnm_random_graph(n, rng.randint(0, 3 * n), seed=trial)
        for a, b in g.edges:   # ties (equal and zero weights), ints, and a missing weight
            g.edges[a, b]["weight"] = rng.choice([1.0, 0.5, 0.0, 2, rng.random()])
        if g.number_of_edges():
            del g.edges[next(iter(g.edges))]["weight"]
        goals = rng.sample(list(g.nodes), rng.randint(1, min(3, n)))
        dist, paths = nx.multi_source_dijkstra(g, goals, weight=lambda u, v, d: float(d.get("weight", 1.0)))
        ref = {node: (p[-2] if len(p) > 1 else None) for node, p in paths.items()}
        got_dist, got_hop = shortest_path_tree(g, goals)
        assert got_dist == dist and list(got_dist) == list(dist)
        assert got_hop == ref


def test_carrot_kernel_matches_numpy_nearest_segment_search() -> None:
    from dmarm_gym.navigation import _kernels
    from dmarm_gym.navigation.planner import Polyline, _nearest_segment_reference

    rng = np.random.default_rng(0)
    for trial in range(400):
        k = int(rng.integers(2, 60))
        pts = np.cumsum(rng.normal(0.0, 0.3, (k, 2)), axis=0)
        if trial % 5 == 0:                   # a repeated point: a zero-length segment
            pts[rng.integers(k)] = pts[rng.integers(k)]
        line = Polyline(pts)
        for j in range(6):
            x, y = (pts[rng.integers(k)] + (0.0 if j % 2 else rng.normal(0.0, 0.5, 2))).tolist()
            got = _kernels.nearest_segment(line._ax, line._ay, line._vx, line._vy, line._len2, x, y)
            assert got == _nearest_segment_reference(line, x, y)
