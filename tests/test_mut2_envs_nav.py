"""``envs/nav.py`` values found unpinned by the fifth mutation pass (``tools/mutation.py``)."""

from __future__ import annotations

from dmarm_gym.envs.nav import nav_default_config


def test_reward_defaults_are_the_ones_docs_nav_md_states() -> None:
    # docs/nav.md, "Reward": +1 per m of progress, -0.1 per s, at-fault wall / furniture / person
    # contacts -0.5, -0.5, -2 (busy places x2), serious collision -10, speeding -2 per m/s per s,
    # violation -10, arrival +10
    cfg = nav_default_config()
    assert {k: cfg[k] for k in ("reward_progress", "reward_time", "reward_wall", "reward_furniture",
                                "reward_person", "busy_contact_factor", "reward_serious", "reward_speeding",
                                "reward_violation", "reward_arrive")} == {
        "reward_progress": 1.0, "reward_time": -0.1, "reward_wall": -0.5, "reward_furniture": -0.5,
        "reward_person": -2.0, "busy_contact_factor": 2.0, "reward_serious": -10.0, "reward_speeding": -2.0,
        "reward_violation": -10.0, "reward_arrive": 10.0}


def test_goal_node_depth_counts_every_other_node_on_large_maps() -> None:
    import networkx as nx

    from dmarm_gym.envs.nav import goal_node_of
    from dmarm_gym.navigation.planner import TopoPlanner

    g = nx.Graph()
    g.add_node("S", pos=(0.0, 5.0), label=None)            # the start, 5 m above A
    g.add_node("A", pos=(0.0, 0.0), label="lab")
    g.add_node("B", pos=(10.0, 0.0), label="lab")
    g.add_edge("S", "B", weight=11.0)
    # 600 nodes of another place; o510, the 512th node not labelled "lab" (S first), the last of
    # the first block of 512 that the depth is computed in, lies 2 m from A, all others far away
    for i in range(600):
        g.add_node(f"o{i}", pos=(2.0, 0.0) if i == 510 else (100.0 + 0.1 * i, 100.0), label="hall")
    # the way to A enters the lab at E, 4 m before A (so A is deep enough past the entry); E is
    # 2.5 m from a hall node H, too shallow to be a goal itself (added last: o510 stays 512th)
    g.add_node("E", pos=(0.0, 4.0), label="lab")
    g.add_node("H", pos=(0.0, 6.5), label="hall")
    g.add_edge("S", "E", weight=1.0)
    g.add_edge("E", "A", weight=4.0)
    p = TopoPlanner(g)
    # A is only 2 m deep (< min_depth 3): the goal is B although A is cheaper to reach
    assert goal_node_of(p, "lab", start="S", min_depth=3.0) == "B"
    g.nodes["o510"]["pos"] = (100.0, 100.0)
    p.update(g)
    assert goal_node_of(p, "lab", start="S", min_depth=3.0) == "A"


def test_heard_places_take_the_nearest_heard_label_within_the_radius_only() -> None:
    import networkx as nx

    from dmarm_gym.envs.nav import heard_places

    g = nx.Graph()
    g.add_node("h1", pos=(0.0, 0.0), label="lab", heard=2.0)
    g.add_node("h2", pos=(4.0, 0.0), label="hall", heard=1.0)
    g.add_node("a", pos=(1.0, 0.0), label="hall")          # 1 m from h1: "lab"
    g.add_node("b", pos=(3.4, 0.0), label="lab")           # 0.6 m from h2: "hall"
    g.add_node("c", pos=(2.0, 5.0), label="lab")           # 5 m from both, past 1.5 m: its own label
    g.add_node("d", label="hall")                          # no location: its own label
    assert heard_places(g) == {"h1": "lab", "h2": "hall", "a": "lab", "b": "hall", "c": "lab", "d": "hall"}
    assert heard_places(g, radius=0.5)["a"] == "hall"      # 1 m is past 0.5 m
