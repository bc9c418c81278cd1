"""Planner checks and small cases with answers by hand: edge weights, goals, max_edge and power,
positions, path lengths, the polyline carrot."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from dmarm_gym.navigation import TopoPlanner, plan_path, waypoint_along
from dmarm_gym.navigation.planner import Polyline, shortest_path_tree


def _line(n: int = 4, step: float = 1.0) -> nx.Graph:
    g = nx.Graph()
    for i in range(n):
        g.add_node(i, pos=(step * i, 0.0), label="a" if i < 2 else "b")
    for i in range(n - 1):
        g.add_edge(i, i + 1, weight=step)
    return g


@pytest.mark.parametrize("w", ["heavy", -1.0, math.inf, math.nan, None])
def test_bad_edge_weights_are_rejected(w) -> None:
    g = _line()
    g.edges[1, 2]["weight"] = w
    with pytest.raises(ValueError, match="edge attribute 'weight' must be"):
        plan_path(g, 0, 3)


def test_weights_may_be_ints_zero_or_missing() -> None:
    g = _line()
    g.edges[0, 1]["weight"] = 0
    del g.edges[1, 2]["weight"]                      # missing: 1.0
    g.edges[2, 3]["weight"] = np.float32(2.0)
    dist, hop = shortest_path_tree(g, [3])
    assert dist == {3: 0, 2: 2.0, 1: 3.0, 0: 3.0}
    assert hop == {3: None, 2: 3, 1: 2, 0: 1}
    assert plan_path(g, 0, 3) == [0, 1, 2, 3]


def test_goal_forms_and_goal_errors() -> None:
    g = _line()
    assert plan_path(g, 1, (3, 0)) == [1, 0]
    assert plan_path(g, 2, frozenset({0, 3})) == [2, 3]
    assert plan_path(g, 3, 3) == [3]
    with pytest.raises(ValueError, match="goal must name at least one node"):
        plan_path(g, 0, [])
    with pytest.raises(ValueError, match=r"goal node\(s\) \[9\] not in the graph"):
        plan_path(g, 0, [3, 9])
    with pytest.raises(ValueError, match="start_node 9 not in the graph"):
        plan_path(g, 9, 0)
    with pytest.raises(TypeError, match="graph must be a networkx.Graph"):
        plan_path({0: {}}, 0, 0)                      # type: ignore[arg-type]
    g.add_node(7, pos=(9.0, 9.0), label=None)
    assert plan_path(g, 7, 0) is None


def test_ties_go_to_the_goal_pushed_first() -> None:
    g = _line(3)
    dist, hop = shortest_path_tree(g, [0, 2])
    assert dist[1] == 1.0 and hop[1] == 0


def test_planner_argument_checks() -> None:
    g = _line()
    for bad in (0, -1.0, True, "2"):
        with pytest.raises(ValueError, match="max_edge must be None or a number > 0"):
            TopoPlanner(g, max_edge=bad)
    for bad in (0.0, 4.5, True, "1"):
        with pytest.raises(ValueError, match=r"power must be a number in \(0, 4\]"):
            TopoPlanner(g, power=bad)
    assert TopoPlanner(g, power=4).power == 4.0 and TopoPlanner(g, max_edge=1).max_edge == 1.0


def test_max_edge_keeps_edges_of_exactly_that_length_and_power_changes_costs() -> None:
    g = _line(3, step=2.0)
    g.add_edge(0, 2, weight=3.9)                     # a shortcut a bit shorter than 2 + 2
    assert TopoPlanner(g).plan_to_node(0, 2) == [0, 2]
    assert TopoPlanner(g, max_edge=3.8).plan_to_node(0, 2) == [0, 1, 2]
    assert TopoPlanner(g, max_edge=3.9).plan_to_node(0, 2) == [0, 2]
    assert TopoPlanner(g, max_edge=2.0).plan_to_node(0, 2) == [0, 1, 2]   # 2.0 edges are kept
    # squared costs: 2^2 + 2^2 = 8 < 3.9^2 = 15.2
    sq = TopoPlanner(g, power=2.0)
    assert sq.plan_to_node(0, 2) == [0, 1, 2]
    assert sq.path_length([0, 1, 2]) == 4.0          # lengths stay metres
    assert g.edges[0, 2].get("_planner_cost") is None   # the caller's graph is not touched
    assert g.has_edge(0, 2) and TopoPlanner(g, max_edge=1.0).graph.number_of_edges() == 0


def test_node_cost_makes_plans_fastest_not_shortest() -> None:
    # 0-1-2 (short: 2 m through node 1) and 0-3-4-2 (4 m round the other side)
    g = nx.Graph()
    for n, xy in {0: (0, 0), 1: (1, 0), 2: (2, 0), 3: (0, 1), 4: (2, 1)}.items():
        g.add_node(n, pos=(float(xy[0]), float(xy[1])))
    g.add_edges_from([(0, 1, {"weight": 1.0}), (1, 2, {"weight": 1.0}), (0, 3, {"weight": 1.0}),
                      (3, 4, {"weight": 2.0}), (4, 2, {"weight": 1.0})])
    assert TopoPlanner(g).plan_to_node(0, 2) == [0, 1, 2]
    # node 1 3.5x as slow: each of its edges costs 1 x (1 + 3.5) / 2 = 2.25, 4.5 > 4.0 round
    slow = TopoPlanner(g, node_cost={1: 3.5})
    assert slow.plan_to_node(0, 2) == [0, 3, 4, 2]
    assert slow.path_length([0, 1, 2]) == 2.0                    # lengths stay metres
    assert TopoPlanner(g, node_cost={1: 2.5}).plan_to_node(0, 2) == [0, 1, 2]   # 3.5 < 4.0
    # with power 2 the factor multiplies the squared length: 2 x 1 x 2.25 = 4.5 < 1 + 4 + 1 = 6
    assert TopoPlanner(g, power=2.0, node_cost={1: 3.5}).plan_to_node(0, 2) == [0, 1, 2]
    assert "_planner_cost" not in g.edges[0, 1]
    for bad in (0.0, -1.0, math.nan, math.inf, True, "2"):
        with pytest.raises(ValueError, match=r"node_cost\[1\] must be a finite number > 0"):
            TopoPlanner(g, node_cost={1: bad})
    with pytest.raises(TypeError, match="node_cost must be a mapping"):
        TopoPlanner(g, node_cost=[2.0])


def test_positions_nearest_nodes_and_path_geometry() -> None:
    g = _line()
    g.add_node(9, pos=None, label="b")
    g.add_edge(3, 9, weight=1.0)
    p = TopoPlanner(g)
    assert p.places == ("a", "b") and p.nodes_of("b") == [2, 3, 9]
    assert p.nearest_node((2.4, 5.0)) == 2 and p.nearest_node(np.array([2.6, -1.0])) == 3
    assert p.nearest_node([0.2, 0.0, 1.0]) == 0
    np.testing.assert_array_equal(p.position(1), [1.0, 0.0])
    assert p.position(9) is None
    with pytest.raises(ValueError, match="node 42 not in the map"):
        p.position(42)
    np.testing.assert_array_equal(p.path_positions([0, 3, 9]), [[0.0, 0.0], [3.0, 0.0]])
    assert p.path_positions([9]).shape == (0, 2)
    assert p.path_length([0, 1, 2, 3, 9]) == 4.0 and p.path_length([2]) == 0.0
    assert p.plan_to_position(0, (2.9, 0.2)) == [0, 1, 2, 3]
    np.testing.assert_allclose(p.next_waypoint([0, 1, 2, 3], (0.5, 1.0), lookahead=1.0), [1.5, 0.0])
    with pytest.raises(ValueError, match="goal node 42 not in the map"):
        p.plan_to_node(0, 42)
    with pytest.raises(ValueError, match="start node 42 not in the map"):
        p.plan_to_place(42, "a")
    with pytest.raises(TypeError, match="place must be a str"):
        p.nodes_of(1)                                 # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"position must be finite"):
        p.nearest_node((math.nan, 0.0))
    with pytest.raises(ValueError, match=r"position must have at least \(x, y\)"):
        p.nearest_node((1.0,))
    empty = TopoPlanner(nx.Graph())
    assert empty.nearest_node((0.0, 0.0)) is None and empty.plan_to_position(0, (0.0, 0.0)) is None


def test_place_centre_without_locations_is_any_node_of_the_place() -> None:
    g = nx.Graph()
    g.add_node(5, pos=None, label="x")
    g.add_node(6, pos=None, label="x")
    assert TopoPlanner(g).place_centre("x") == 5
    g.add_node(7, pos=(0.0, 0.0), label="x")
    g.add_node(8, pos=(1.0, 0.0), label="x")
    g.add_node(9, pos=(5.0, 0.0), label="x")
    assert TopoPlanner(g).place_centre("x") == 8     # sums of distances: 6, 5, 9


def test_plan_to_place_uses_the_nearest_node_of_the_place_and_caches_per_goal() -> None:
    g = _line(5)
    g.nodes[4]["label"] = "a"
    p = TopoPlanner(g)
    assert p.plan_to_place(3, "a") == [3, 4]
    assert p.plan_to_place(2, "a") in ([2, 1], [2, 3, 4])
    assert ("place", "a") in p._trees
    p.update(_line(2))
    assert p._trees == {} and p.plan_to_place(1, "a") == [1]


def test_polyline_carrot_cases() -> None:
    line = Polyline(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]))
    assert line.length == 4.0
    np.testing.assert_allclose(line.carrot(0.5, 0.3, 1.0), [1.5, 0.0])
    np.testing.assert_allclose(line.carrot(1.8, 0.0, 1.0), [2.0, 0.8])      # around the corner
    np.testing.assert_allclose(line.carrot(0.0, 0.0, 10.0), [2.0, 2.0])     # past the end
    np.testing.assert_allclose(line.carrot(1.0, -1.0, -3.0), [1.0, 0.0])    # negative lookahead: 0
    np.testing.assert_allclose(line.carrot(-5.0, 0.0, 0.5), [0.5, 0.0])     # before the start
    dup = Polyline(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]))           # a zero-length segment
    np.testing.assert_allclose(dup.carrot(0.0, 0.0, 0.5), [0.5, 0.0])
    one = Polyline(np.array([[3.0, 4.0]]))
    np.testing.assert_array_equal(one.carrot(0.0, 0.0, 1.0), [3.0, 4.0])
    with pytest.raises(ValueError, match="at least one point"):
        Polyline(np.zeros((0, 2)))
    with pytest.raises(ValueError, match="points must be finite"):
        Polyline(np.array([[0.0, np.nan]]))
    assert waypoint_along(np.zeros((0, 2)), (0.0, 0.0)) is None
    np.testing.assert_allclose(waypoint_along([[0.0, 0.0], [4.0, 0.0]], (1.0, 2.0), 0.5), [1.5, 0.0])


def test_update_rejects_malformed_positions_naming_the_node() -> None:
    g = _line()
    g.nodes[2]["pos"] = (1.0, math.inf)
    with pytest.raises(ValueError, match=r"pos of node 2 must be a finite \(x, y\)"):
        TopoPlanner(g)
    g.nodes[2]["pos"] = (1.0,)
    with pytest.raises(ValueError, match="pos of node 2"):
        TopoPlanner(g)
    flat = _line(2)
    for n in flat:
        flat.nodes[n]["pos"] = (float(n),)          # every node with one coordinate only
    with pytest.raises(ValueError, match=r"pos of node 0 must be a finite \(x, y\)"):
        TopoPlanner(flat)
    # extra coordinates are ignored, also when other nodes have only (x, y) (this raised
    # StopIteration) or when the extra coordinate is not finite
    for pos in ((1.0, 2.0, 3.0), (1.0, 2.0, math.nan)):
        g.nodes[2]["pos"] = pos
        p = TopoPlanner(g)
        np.testing.assert_array_equal(p.position(2), [1.0, 2.0])
        assert p.nearest_node((1.1, 2.1)) == 2


def test_place_centre_is_the_medoid_in_two_dimensions() -> None:
    g = nx.Graph()
    for n, pos in enumerate(((0.0, 0.0), (0.0, 1.0), (0.0, 5.0), (3.0, 1.0))):
        g.add_node(n, pos=pos, label="x")
    # sums of distances: 1 + 5 + 3.16 = 9.16, 1 + 4 + 3 = 8, 5 + 4 + 5 = 14, 3.16 + 3 + 5 = 11.2
    assert TopoPlanner(g).place_centre("x") == 1


def test_polyline_carrot_on_segments_shorter_than_a_metre() -> None:
    # 0.5 m segments: the projection of (0.25, 0.1) is half way along the first, s = 0.25
    line = Polyline(np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.0, 0.25]]))
    np.testing.assert_allclose(line.carrot(0.25, 0.1, 0.1), [0.35, 0.0])
    np.testing.assert_allclose(line.carrot(0.75, -0.2, 0.3), [1.0, 0.05])      # s = 0.75 + 0.3, round the corner
    np.testing.assert_allclose(line.carrot(1.1, 0.125, 0.05), [1.0, 0.175])   # on the 0.25 m segment
    assert line.length == pytest.approx(1.25)


def test_plain_float_pairs_lists_and_arrays_give_the_same_nearest_node() -> None:
    from dmarm_gym.navigation.planner import TopoPlanner

    g = nx.Graph()
    g.add_node("a", pos=(0.0, 0.0))
    g.add_node("b", pos=(2.0, 1.0))
    planner = TopoPlanner(g)
    for p in ((1.6, 0.9), [1.6, 0.9], np.array([1.6, 0.9]), np.array([1.6, 0.9], dtype=np.float32), (1, 1),
              (1.6, 0.9, 3.0)):
        assert planner.nearest_node(p) == "b", p
    for bad in ((math.nan, 0.0), [0.0, math.inf], (1.0,)):
        with pytest.raises(ValueError, match="position must"):
            planner.nearest_node(bad)


def test_link_radius_and_depth_share_checks() -> None:
    g = _line()
    for bad in (0, 0.0, -1.0, math.inf, math.nan, True, "1"):
        with pytest.raises(ValueError, match="link_radius must be None or a finite number > 0"):
            TopoPlanner(g, link_radius=bad)
    assert TopoPlanner(g, link_radius=1).link_radius == 1.0 and TopoPlanner(g).link_radius is None
    planner = TopoPlanner(_rooms())
    for bad in (-0.01, 1.01, math.nan, True, "0.5", None):
        with pytest.raises(ValueError, match=r"depth_share must be a number in \[0, 1\]"):
            planner.place_goal("room", depth_share=bad)
    assert planner.place_goal("room", depth_share=0) in planner.nodes_of("room")
    assert planner.place_goal("room", depth_share=1) == "r3"


def _rooms() -> nx.Graph:
    # a corridor c0..c2 along y = 0 and a room r0..r3 going up from c2: r3 is deepest
    g = nx.Graph()
    pts = {"c0": (0.0, 0.0), "c1": (1.0, 0.0), "c2": (2.0, 0.0),
           "r0": (2.0, 1.0), "r1": (2.0, 2.0), "r2": (2.0, 3.0), "r3": (2.0, 4.0)}
    for n, p in pts.items():
        g.add_node(n, pos=p, label="room" if n[0] == "r" else "corridor")
    for a, b in (("c0", "c1"), ("c1", "c2"), ("c2", "r0"), ("r0", "r1"), ("r1", "r2"), ("r2", "r3")):
        g.add_edge(a, b, weight=1.0)
    return g


def test_place_goal_is_the_cheapest_node_deep_enough() -> None:
    planner = TopoPlanner(_rooms())
    # depths (to the nearest corridor node c2): r0 1, r1 2, r2 3, r3 4
    assert planner.place_goal("room") == "r3"                               # no start: the deepest
    assert planner.place_goal("room", start="c0") == "r1"                   # depth >= 2, nearest to c0
    assert planner.place_goal("room", start="c0", depth_share=0.76) == "r3"
    assert planner.place_goal("room", start="c0", depth_share=0.75) == "r2"  # depth 3 >= 0.75 * 4
    assert planner.place_goal("room", start="nowhere") == "r3"
    # evidence: only r1 was told "room", and c1 "corridor": only evidence counts
    assert planner.place_goal("room", start="c0", evidence={"r1": "room", "c1": "corridor"}) == "r1"
    # corridor depths (to r0): c2 1, c1 1.41, c0 2.24: c1 and c0 are deep enough, c1 is nearer r3
    assert planner.place_goal("corridor", start="r3") == "c1"
    g = _rooms()
    g.add_node("island", pos=(9.0, 9.0), label="room")                      # unreachable, deepest
    planner = TopoPlanner(g)
    assert planner.place_goal("room", start="c0", depth_share=1.0) == "island"
    assert planner.place_goal("room", start="c0", depth_share=0.5) == "island"   # depth 11.4: the only deep one
    assert planner.place_goal("room", start="c0", depth_share=0.1) == "r1"       # >= 1.14: r1 is the nearest
    g = nx.Graph()
    g.add_node("a", pos=None, label="room")
    g.add_node("b", pos=None, label="room")
    assert TopoPlanner(g).place_goal("room") == "a"                          # none located: the first


def test_proximity_links_join_close_nodes_the_map_leaves_apart() -> None:
    g = nx.Graph()
    for n, p in {"a": (0.0, 0.0), "b": (0.5, 0.0), "c": (0.5, 0.59), "d": (3.0, 0.0), "e": (3.0, 0.6)}.items():
        g.add_node(n, pos=p)
    g.add_node("none", pos=None)
    g.add_edge("a", "d", weight=3.0, kind="topology")
    planner = TopoPlanner(g, link_radius=0.6)
    links = {frozenset(e): d for *e, d in planner.graph.edges(data=True) if d.get("kind") == "proximity"}
    # closer than 0.6: a-b (0.5), b-c (0.59); a-c is 0.77, d-e exactly 0.6 (not closer)
    assert set(links) == {frozenset("ab"), frozenset("bc")}
    assert links[frozenset("ab")]["weight"] == pytest.approx(0.5) and links[frozenset("ab")]["count"] == 0
    assert planner.graph.edges["a", "d"]["kind"] == "topology"               # the map's edge kept
    assert g.number_of_edges() == 1                                         # the input is not changed
    assert planner.plan_to_node("c", "d") == ["c", "b", "a", "d"]
    assert planner.path_length(["c", "b", "a", "d"]) == pytest.approx(0.59 + 0.5 + 3.0)


def test_waypoint_along_a_path_in_y() -> None:
    pts = np.array([[1.0, 0.0], [1.0, 4.0]])
    np.testing.assert_allclose(waypoint_along(pts, (1.5, 2.0), 0.5), [1.0, 2.5])
    np.testing.assert_allclose(waypoint_along(pts, [0.0, 3.8], 1.0), [1.0, 4.0])
    planner = TopoPlanner(_rooms())
    np.testing.assert_allclose(planner.next_waypoint(["c2", "r0", "r1"], (2.2, 0.5), 1.0), [2.0, 1.5])
    with pytest.raises(ValueError, match="node 'x' not in the map"):
        planner.position("x")
    with pytest.raises(ValueError, match="goal node 'x' not in the map"):
        planner.plan_to_node("c0", "x")
    with pytest.raises(ValueError, match="start node 'x' not in the map"):
        planner.plan_to_node("x", "c0")
    with pytest.raises(TypeError, match="place must be a str, got int"):
        planner.nodes_of(3)
