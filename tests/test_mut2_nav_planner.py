"""TopoPlanner behaviours found unpinned by the fifth mutation pass (``tools/mutation.py``).

The planner's compiled search (CSR arrays) must give the same answers and the same refusals as
the Python search of :func:`plan_path`; values are worked out by hand on small chains.
"""

from __future__ import annotations

import math

import networkx as nx
import pytest

from dmarm_gym.navigation.planner import TopoPlanner


def _line(n: int = 4, step: float = 1.0) -> nx.Graph:
    g = nx.Graph()
    for i in range(n):
        g.add_node(i, pos=(i * step, 0.0), label=None)
    for i in range(n - 1):
        g.add_edge(i, i + 1, weight=step)
    return g


@pytest.mark.parametrize("w", [-1.0, math.inf, math.nan, "heavy", None])
def test_the_planner_refuses_a_bad_weight_on_its_path(w) -> None:
    g = _line()
    g.edges[1, 2]["weight"] = w
    p = TopoPlanner(g)
    with pytest.raises(ValueError, match="edge attribute 'weight' must be"):
        p.plan_to_node(0, 3)


@pytest.mark.parametrize("w", [-1.0, math.inf, "heavy", None])
def test_a_bad_weight_the_search_never_reaches_does_not_matter(w) -> None:
    g = _line()
    g.add_edge(10, 11, weight=w)                  # a separate component
    g.nodes[10]["pos"], g.nodes[11]["pos"] = (9.0, 9.0), (9.0, 10.0)
    p = TopoPlanner(g)
    assert p.plan_to_node(0, 3) == [0, 1, 2, 3]
    assert p.plan_to_node(10, 3) is None


def test_weights_given_as_ints_and_numeric_strings_are_lengths() -> None:
    g = _line()
    g.edges[0, 1]["weight"] = 3                   # an int
    g.edges[1, 2]["weight"] = "0.5"               # a numeric string: float("0.5")
    g.add_edge(0, 2, weight=3.4)                  # 3 + 0.5 = 3.5 > 3.4: the shortcut wins
    p = TopoPlanner(g)
    assert p.plan_to_node(0, 3) == [0, 2, 3]
    g.edges[0, 2]["weight"] = 3.6                 # now the chain wins
    p.update(g)
    assert p.plan_to_node(0, 3) == [0, 1, 2, 3]


def test_a_power_below_one_prefers_few_long_edges() -> None:
    g = nx.Graph()
    for i in range(5):
        g.add_node(i, pos=(0.25 * i, 0.0), label=None)
    for i in range(4):
        g.add_edge(i, i + 1, weight=0.25)
    g.add_edge(0, 4, weight=1.1)
    # length costs: the chain 1.0 < 1.1; with power 0.5: 4 * 0.5 = 2 > sqrt(1.1) = 1.05
    assert TopoPlanner(g).plan_to_node(0, 4) == [0, 1, 2, 3, 4]
    assert TopoPlanner(g, power=0.5).plan_to_node(0, 4) == [0, 4]
    assert TopoPlanner(g, power=2.0).plan_to_node(0, 4) == [0, 1, 2, 3, 4]


def _linked(nodes: dict, radius: float = 0.5) -> TopoPlanner:
    g = nx.Graph()
    for n, xy in nodes.items():
        g.add_node(n, pos=xy, label=None)
    return TopoPlanner(g, link_radius=radius)


def test_proximity_links_are_found_for_every_node_in_the_sweep() -> None:
    # A and B are 0.32 m apart; D lies between them in x, 5 m away (the sweep runs along x)
    p = _linked({"A": (0.0, 0.0), "D": (0.1, 5.0), "B": (0.3, 0.1)})
    assert {frozenset(e) for e in p.graph.edges} == {frozenset("AB")}
    assert p.graph.edges["A", "B"]["weight"] == pytest.approx(math.hypot(0.3, 0.1))
    assert p.plan_to_node("A", "B") == ["A", "B"] and p.plan_to_node("A", "D") is None
    # H on the far left has no partner within 0.5 m: the sweep goes on past it (E, F: 0.3 m apart)
    p = _linked({"H": (-5.0, 0.0), "A": (0.0, 0.0), "D": (0.1, 2.0), "B": (0.3, 0.1),
                 "E": (6.0, 1.0), "F": (6.3, 1.0)})
    assert {frozenset(e) for e in p.graph.edges} == {frozenset("AB"), frozenset("EF")}
    assert p.graph.edges["E", "F"]["kind"] == "proximity"


def test_waypoint_along_and_next_waypoint_default_to_a_lookahead_of_0_75() -> None:
    import numpy as np

    from dmarm_gym.navigation.planner import waypoint_along

    pts = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    assert waypoint_along(pts, (0.5, 0.1)).tolist() == pytest.approx([1.25, 0.0])
    assert waypoint_along(pts, (1.8, 0.0)).tolist() == pytest.approx([2.0, 0.55])    # round the corner
    p = TopoPlanner(_line())
    assert p.next_waypoint([0, 1, 2, 3], (1.0, 0.2)).tolist() == pytest.approx([1.75, 0.0])


def test_a_map_whose_every_weight_is_infinite_is_refused() -> None:
    g = _line(3)
    for e in g.edges:
        g.edges[e]["weight"] = math.inf
    with pytest.raises(ValueError, match="edge attribute 'weight' must be finite and >= 0, got inf"):
        TopoPlanner(g).plan_to_node(0, 2)
