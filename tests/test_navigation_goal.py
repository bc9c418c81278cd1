"""Goal nodes inside a place, proximity links, told-label evidence, tours that enter rooms."""

from __future__ import annotations

import copy

import networkx as nx
import numpy as np
import pytest

from dmarm_gym.navigation import TopoPlanner
from dmarm_gym.navigation.navigate import label_evidence
from dmarm_gym.world.floorgen import HANDMADE, LayoutError, build_floor


def room_off_corridor() -> nx.Graph:
    """A corridor along y = 0 (x = 0..10) and a room above x = 5 (y = 1..4), entered by one
    chain of nodes. The room's labelled nodes crowd at its door (y = 1.0..1.4, where a mapping
    route turns), and one node labelled "room" sits in the corridor below the door."""
    g = nx.Graph()
    for i in range(11):
        g.add_node(("c", i), pos=(float(i), 0.0), label="corridor")
    for a, b in zip(range(10), range(1, 11), strict=True):
        g.add_edge(("c", a), ("c", b), weight=1.0)
    ys = [1.0, 1.1, 1.2, 1.3, 1.4, 2.5, 3.5]
    prev = ("c", 5)
    for k, y in enumerate(ys):
        g.add_node(("r", k), pos=(5.0, y), label="room")
        g.add_edge(prev, ("r", k), weight=abs(y - g.nodes[prev]["pos"][1]))
        prev = ("r", k)
    g.add_node("stray", pos=(5.2, 0.3), label="room")            # read from a look-alike elsewhere
    g.add_edge("stray", ("c", 5), weight=0.36)
    return g


def test_place_goal_lies_deep_inside_the_place_not_at_its_medoid() -> None:
    planner = TopoPlanner(room_off_corridor())
    medoid = planner.graph.nodes[planner.place_centre("room")]["pos"]
    assert medoid[1] <= 1.4                                       # the medoid sits at the door
    goal = planner.place_goal("room")
    assert planner.graph.nodes[goal]["pos"][1] >= 2.5            # 1.5+ m from any corridor node
    # from a start, the cheapest of the deep-enough nodes (depth >= share * deepest)
    assert planner.place_goal("room", start=("c", 0), depth_share=0.6) == ("r", 5)
    assert planner.place_goal("room", start=("c", 0), depth_share=1.0) == ("r", 6)


def test_place_goal_trusts_told_nodes_over_read_labels() -> None:
    g = room_off_corridor()
    g.add_node(("r", 7), pos=(5.5, 3.0), label="corridor")    # read wrongly (from a look-alike)
    g.add_edge(("r", 6), ("r", 7), weight=0.71)
    planner = TopoPlanner(g)
    assert planner.graph.nodes[planner.place_goal("room")]["pos"][1] < 2.5   # the room looks shallow
    told = {("r", 6): "room", ("r", 0): "room", ("c", 2): "corridor", ("c", 5): "corridor"}
    assert planner.place_goal("room", evidence=told) == ("r", 6)
    # a told node of the place is the only kind of candidate: the stray and the door nodes are not
    assert planner.place_goal("room", start=("c", 5), evidence=told, depth_share=0.5) == ("r", 6)
    with pytest.raises(ValueError, match="depth_share"):
        planner.place_goal("room", depth_share=1.5)
    with pytest.raises(ValueError, match="unknown place"):
        planner.place_goal("kitchen")


def test_link_radius_joins_nearby_chains_only() -> None:
    g = nx.Graph()
    for i in range(4):                      # two driven chains that the map never joined
        g.add_node(("a", i), pos=(float(i), 0.0), label="x")
        g.add_node(("b", i), pos=(3.2 + i, 0.0), label="x")
    for i in range(3):
        g.add_edge(("a", i), ("a", i + 1), weight=1.0)
        g.add_edge(("b", i), ("b", i + 1), weight=1.0)
    assert TopoPlanner(g).plan_to_node(("a", 0), ("b", 3)) is None
    assert TopoPlanner(g, link_radius=0.1).plan_to_node(("a", 0), ("b", 3)) is None
    linked = TopoPlanner(g, link_radius=0.3)
    path = linked.plan_to_node(("a", 0), ("b", 3))
    assert path == [("a", 0), ("a", 1), ("a", 2), ("a", 3), ("b", 0), ("b", 1), ("b", 2), ("b", 3)]
    assert linked.graph.edges[("a", 3), ("b", 0)]["kind"] == "proximity"
    assert linked.graph.edges[("a", 3), ("b", 0)]["weight"] == pytest.approx(0.2)
    assert not g.has_edge(("a", 3), ("b", 0))                   # the caller's map is not changed
    for bad in (0.0, -1.0, float("nan"), True):
        with pytest.raises(ValueError, match="link_radius"):
            TopoPlanner(g, link_radius=bad)


class _Layer:
    def __init__(self, ids: list[int], votes: np.ndarray) -> None:
        self.ids, self._votes = np.array(ids), votes

    def extra(self, name: str) -> np.ndarray:
        if name != "votes":
            raise KeyError(name)
        return self._votes


class _NoVotes(_Layer):
    def extra(self, name: str) -> np.ndarray:
        raise KeyError(name)


class _Memory:
    labels = ("lab", "kitchen")

    def __init__(self, em: _Layer | None) -> None:
        self.em = em


def test_label_evidence_is_the_strict_majority_of_a_nodes_own_votes() -> None:
    votes = np.array([[3.0, 1.0, 0.0], [0.0, 2.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    ev = label_evidence(_Memory(_Layer([10, 11, 12, 13], votes)))
    assert ev == {10: "lab", 11: "kitchen"}                      # a tie (12) and no votes (13): none
    assert label_evidence(_Memory(None)) == {}
    assert label_evidence(_Memory(_NoVotes([1], votes[:1]))) == {}     # a map saved without votes


def test_tour_visit_lists_are_driven_in_order_and_checked() -> None:
    layout = copy.deepcopy(HANDMADE["office_loop"])
    room = next(p for p in layout["places"] if p["name"] == "server room")
    pts = room["visit"]
    assert isinstance(pts[0], list) and len(pts) >= 2             # the bundled tour loops in the room
    route = np.asarray(build_floor(layout)["route"])
    hits = [int(np.argmin(np.hypot(*(route - np.array(p)).T))) for p in pts]
    assert all(np.min(np.hypot(*(route - np.array(p)).T)) < 1e-9 for p in pts)
    assert hits == sorted(hits)                                    # in the order given
    room["visit"] = [[27.2, 8.0], [40.0, 9.0]]
    with pytest.raises(LayoutError, match=r"server room.*outside"):
        build_floor(layout)
    room["visit"] = [[27.2, 8.0], [27.2]]
    with pytest.raises(LayoutError, match="visit"):
        build_floor(layout)
    room["visit"] = []
    with pytest.raises(LayoutError, match="visit"):
        build_floor(layout)


def test_follower_at_the_end_of_its_path_steers_to_the_goal() -> None:
    from dmarm_gym.navigation.follow import PathFollower

    g = nx.Graph()
    for i in range(3):
        g.add_node(i, pos=(float(i), 0.0), label="x")
    g.add_edge(0, 1, weight=1.0)
    g.add_edge(1, 2, weight=1.0)
    f = PathFollower(TopoPlanner(g), goal=2, lookahead=0.75)
    f.waypoint((0.0, 0.0))
    f.waypoint((2.0, 0.0))                        # progress reaches the end of the path
    assert f.remaining == pytest.approx(0.0)
    wp = f.waypoint((2.0, 0.5), time=1.0)         # pushed aside there (a person): still the goal
    assert wp == pytest.approx([2.0, 0.0])


def test_dmarm_map_builds_location_coherent_maps_unless_told_otherwise() -> None:
    import argparse

    from dmarm_gym.experiments.mapping import MAP_LOCATION_MISMATCH, _location_mismatch

    assert _location_mismatch(argparse.Namespace(location_mismatch=None)) == MAP_LOCATION_MISMATCH
    assert _location_mismatch(argparse.Namespace()) == MAP_LOCATION_MISMATCH       # dmarm demo
    assert _location_mismatch(argparse.Namespace(location_mismatch=0.0)) is None    # the paper's layer
    assert _location_mismatch(argparse.Namespace(location_mismatch=1.25)) == 1.25
    for bad in (-0.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="--location-mismatch"):
            _location_mismatch(argparse.Namespace(location_mismatch=bad))


def test_build_map_gives_the_memory_its_location_mismatch(tmp_path, monkeypatch) -> None:
    from dmarm_gym.experiments import mapping, runner

    seen = []

    class Stop(Exception):
        pass

    def explore(*args, **kwargs):
        seen.append(kwargs.get("memory_config"))
        raise Stop

    monkeypatch.setattr(runner, "explore", explore)
    for lm in (mapping.MAP_LOCATION_MISMATCH, None, 2.0):
        with pytest.raises(Stop):
            mapping.build_map("office", 1, out=tmp_path / "m", progress=False, location_mismatch=lm)
    with pytest.raises(Stop):
        mapping.build_map("office", 1, out=tmp_path / "m", progress=False)
    assert seen == [{"location_mismatch": v, "episodic": {"probation_idle": None, "max_neurons": 4000}}
                    for v in (mapping.MAP_LOCATION_MISMATCH, None, 2.0, mapping.MAP_LOCATION_MISMATCH)]
