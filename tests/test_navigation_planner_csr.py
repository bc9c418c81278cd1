"""The planner's compiled search (CSR arrays, indexed heap) gives the Python search's trees:
the same distances, hops and key order, on hand-built graphs and on planner graphs."""

from __future__ import annotations

import random

import networkx as nx
import numpy as np
import pytest

from dmarm_gym.navigation import _kernels
from dmarm_gym.navigation.planner import TopoPlanner, _csr_of, _tree_from_csr, shortest_path_tree


def same_tree(a: tuple[dict, dict], b: tuple[dict, dict]) -> bool:
    return (a == b and list(a[0]) == list(b[0]) and list(a[1]) == list(b[1])
            and [type(v) for v in a[0].values()] == [type(v) for v in b[0].values()])


def test_compiled_tree_matches_the_python_search_on_random_graphs_with_ties() -> None:
    rng = random.Random(1)
    for trial in range(200):
        n = rng.randint(1, 50)
        g = nx.gnm_random_graph(n, rng.randint(0, 3 * n), seed=trial, directed=trial % 7 == 0)
        for a, b in g.edges:   # equal and zero weights make ties; ints and a missing weight
            g.edges[a, b]["weight"] = rng.choice([1.0, 0.5, 0.0, 2, 1.0, rng.random()])
        if g.number_of_edges():
            del g.edges[next(iter(g.edges))]["weight"]
        goals = [rng.choice(list(g.nodes)) for _ in range(rng.randint(1, 4))]   # repeats too
        csr = _csr_of(g, "weight")
        assert csr is not None
        assert same_tree(_tree_from_csr(csr, goals), shortest_path_tree(g, goals)), trial


def test_planner_trees_match_the_python_search_on_a_geometric_map() -> None:
    rng = np.random.default_rng(3)
    xy = np.round(rng.uniform(0.0, 6.0, (150, 2)), 1)          # rounded: equal lengths and costs
    g = nx.Graph()
    for i, p in enumerate(xy):
        g.add_node(i, pos=tuple(p.tolist()), label=f"p{i % 4}")
    for i in range(150):
        for j in rng.choice(150, 4, replace=False).tolist():
            if i != j:
                g.add_edge(i, j, weight=float(np.hypot(*(xy[i] - xy[j]))))
    cost = {i: 1.0 + (i % 3) for i in range(150)}
    for kw in ({}, {"max_edge": 1.5, "power": 2.0, "link_radius": 0.6, "node_cost": cost}):
        p = TopoPlanner(g, **kw)
        for goal in [0, 17, [3, 4, 5]]:
            goals = goal if isinstance(goal, list) else [goal]
            assert same_tree(p._tree(("t", str(goal)), goals), shortest_path_tree(p.graph, goals, p._cost))
        for place in p.places:
            assert p.plan_to_place(7, place) == (
                None if 7 not in (t := shortest_path_tree(p.graph, p.nodes_of(place), p._cost))[0]
                else _follow_ref(t[1], 7))


def _follow_ref(hop: dict, start: object) -> list:
    path = [start]
    while hop[path[-1]] is not None:
        path.append(hop[path[-1]])
    return path


def test_a_bad_weight_falls_back_to_the_python_search_and_its_errors() -> None:
    g = nx.Graph()
    g.add_edge(0, 1, weight=1.0)
    g.add_edge(2, 3, weight="far")                             # unreachable from 0: no error
    g.add_nodes_from([(n, {"pos": (float(n), 0.0)}) for n in g])
    assert _csr_of(g, "weight") is None
    p = TopoPlanner(g)
    assert p.plan_to_node(1, 0) == [1, 0]
    with pytest.raises(ValueError, match="must be a number"):
        p.plan_to_node(3, 2)
    m = nx.MultiGraph([(0, 1)])
    assert _csr_of(m, "weight") is None


def test_nearest_point_kernel_matches_the_numpy_sums() -> None:
    rng = np.random.default_rng(0)
    for trial in range(300):
        k = int(rng.integers(1, 80))
        xy = np.round(rng.normal(0.0, 3.0, (k, 2)), 1 if trial % 2 else 6)
        if trial % 3 == 0:
            xy[rng.integers(k)] = xy[rng.integers(k)]            # a repeated location: a tie
        x, y = (xy[rng.integers(k)] + (0.0 if trial % 4 else rng.normal(0.0, 0.2, 2))).tolist()
        ref = int((((xy - np.array([x, y])) ** 2).sum(axis=1)).argmin())
        d2 = xy[:, 0] - x
        d2 *= d2
        dy = xy[:, 1] - y
        dy *= dy
        d2 += dy
        assert ref == int(d2.argmin()) == _kernels.nearest_point(xy[:, 0].copy(), xy[:, 1].copy(), x, y)
