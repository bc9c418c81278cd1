"""Place rules from speech, the drivable map graph, travel times and the goal node (no env)."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from dmarm_gym.envs.rules import (
    RULES,
    PlaceRules,
    RuleSpeaker,
    check_rules,
    default_rules,
    parse_rule,
)
from dmarm_gym.world import Floor

PLACES = ("lobby", "kitchen", "meeting room 1", "meeting room 2", "south corridor")


@pytest.mark.parametrize("text, expected", [
    ("this is a quiet zone", ("slow", None)),
    ("Slow down here!", ("slow", None)),
    ("please drive slowly here", ("slow", None)),
    ("keep out of here", ("no-go", None)),
    ("Do not enter here.", ("no-go", None)),
    ("no robots allowed in here", ("no-go", None)),
    ("the kitchen is busy now", ("busy", "kitchen")),
    ("careful, the kitchn is crowded", ("busy", "kitchen")),       # a typo in the place
    ("slow down in the meeting room 2", ("slow", "meeting room 2")),
    ("this is no longer a quiet zone", (None, None)),                # negated
    ("the kitchen is not busy", (None, None)),
    ("slow down, it is crowded here", (None, None)),                 # two rules: ambiguous
    ("take me to the kitchen", (None, None)),                        # a goal, not a rule
    ("", (None, None)),
])
def test_parse_rule(text: str, expected: tuple) -> None:
    assert parse_rule(text, PLACES) == expected


def test_parse_rule_rejects_non_text() -> None:
    with pytest.raises(TypeError, match="text must be a str"):
        parse_rule(3, PLACES)  # type: ignore[arg-type]


def test_speaker_utterances_parse_back_to_the_true_rule() -> None:
    truth = {"kitchen": ("busy",), "south corridor": ("slow",), "lobby": ("no-go",)}
    speaker = RuleSpeaker(truth, rate=10.0, dt=0.1, name_prob=0.5)
    rng = np.random.default_rng(0)
    heard = 0
    for region in ["kitchen", "south corridor", "lobby", "meeting room 1", None] * 40:
        text = speaker.maybe_utter(region, rng)
        if region not in truth:
            assert text is None                       # places without rules stay silent
            continue
        if text is None:
            continue
        heard += 1
        rule, place = parse_rule(text, PLACES)
        assert rule == truth[region][0], text
        assert place in (None, region), text
    assert heard > 50


def test_place_rules_strength_is_votes_over_expected_votes() -> None:
    k = PlaceRules(PLACES, rate=0.5)
    k.expose("south corridor", 20.0)                 # 10 expected votes
    k.expose("meeting room 1", 4.0)                  # 2 expected, floored at MIN_VOTES = 3
    for _ in range(8):
        assert k.hear("slow down here", "south corridor") == ("slow", "south corridor")
    k.hear("this is a quiet zone", "meeting room 1")
    assert k.hear("the kitchen is busy now", "lobby") == ("busy", "kitchen")   # named: not the belief
    assert k.hear("hello", "lobby") is None
    s = k.strengths()
    i = {p: j for j, p in enumerate(PLACES)}
    assert s[i["south corridor"], RULES.index("slow")] == pytest.approx(0.8)
    assert s[i["meeting room 1"], RULES.index("slow")] == pytest.approx(1 / 3)
    assert s[i["kitchen"], RULES.index("busy")] == 1.0
    assert s[i["lobby"]].sum() == 0.0
    assert k.known() == {"south corridor": ("slow",), "kitchen": ("busy",)}
    back = PlaceRules.from_meta(PLACES, k.to_meta())
    np.testing.assert_array_equal(back.strengths(), s)


@pytest.mark.parametrize("meta, match", [
    ({"votes": {"attic": {"slow": 1}}}, "unknown place 'attic'"),
    ({"votes": {"lobby": {"fast": 1}}}, "unknown rule 'fast'"),
    ({"votes": {"lobby": {"slow": -1}}}, "must be a number >= 0"),
    ({"exposure": {"lobby": float("nan")}}, "must be a number >= 0"),
    ({"rate": 0}, "rate must be"),
    ({"colour": 1}, "unknown key"),
    ([1, 2], "must be an object"),
])
def test_place_rules_from_bad_meta(meta: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PlaceRules.from_meta(PLACES, meta)


def test_check_rules_names_the_problem() -> None:
    assert check_rules({"kitchen": ["busy"]}, PLACES) == {"kitchen": ("busy",)}
    with pytest.raises(ValueError, match="unknown place 'attic'"):
        check_rules({"attic": ["slow"]}, PLACES)
    with pytest.raises(ValueError, match="unknown rule"):
        check_rules({"kitchen": ["loud"]}, PLACES)
    with pytest.raises(TypeError, match="must be a list of rules"):
        check_rules({"kitchen": "busy"}, PLACES)


def test_default_rules_give_look_alikes_different_rules() -> None:
    loop = default_rules(Floor.load("office_loop"))
    assert loop["meeting room 1"] == ("slow",) and "meeting room 2" not in loop
    assert loop["south corridor"] == ("slow",) and "north corridor" not in loop
    assert default_rules(Floor.load("office")) == {}


def test_drivable_graph_drops_long_links_and_links_near_nodes() -> None:
    """The navigation env's planner graph (TopoPlanner with max_edge and link_radius)."""
    from dmarm_gym.navigation.planner import TopoPlanner

    g = nx.Graph()
    g.add_node(0, pos=(0.0, 0.0))
    g.add_node(1, pos=(0.8, 0.0))
    g.add_node(2, pos=(5.0, 0.0))      # a look-alike 5 m away, linked by the map
    g.add_node(3, pos=(1.1, 0.0))      # near node 1, not linked by the map
    g.add_node(4, pos=None)
    g.add_edge(0, 1, weight=0.8)
    g.add_edge(0, 2, weight=5.0)
    h = TopoPlanner(g, max_edge=1.0, power=2.0, link_radius=0.4).graph
    assert set(map(frozenset, h.edges())) == {frozenset((0, 1)), frozenset((1, 3))}
    assert h.edges[1, 3]["weight"] == pytest.approx(0.3)
    assert g.has_edge(0, 2)            # the input is not changed


def test_travel_time_with_slow_and_blocked_places() -> None:
    from dmarm_gym.navigation.metrics import FloorDistances

    fd = FloorDistances("office_loop")
    start = (1.0, 9.0)                                      # lobby
    d = fd.distance(start, "kitchen")
    t = fd.travel_time(start, "kitchen", {}, 0.5)
    assert t == pytest.approx(d / 0.5, rel=1e-9)           # one speed: distance / speed
    slow = fd.travel_time(start, "kitchen", {"south corridor": 0.1}, 0.5)
    assert slow > t                                        # slower or round the ring
    east = fd.travel_time(start, "east corridor", {}, 0.5)
    around = fd.travel_time(start, "east corridor", {}, 0.5, blocked=("south corridor",))
    assert math.isfinite(around) and around >= east        # the north way round
    assert fd.travel_time(start, "east corridor", {}, 0.5, blocked=("south corridor", "north corridor")) == math.inf
    assert fd.travel_time(start, "kitchen", {}, 0.5, blocked=("south corridor",)) == math.inf  # its only door
    assert fd.travel_time(start, "lobby", {}, 0.5) == 0.0
    point = fd.travel_time(start, (21.0, 2.0), {}, 0.5)     # a point in the kitchen
    assert point >= t
    with pytest.raises(ValueError, match="unknown place"):
        fd.travel_time(start, "attic", {}, 0.5)
    with pytest.raises(ValueError, match="speeds must be finite"):
        fd.travel_time(start, "kitchen", {"lab": 0.0}, 0.5)


def test_goal_node_is_the_heart_of_the_label() -> None:
    from dmarm_gym.envs.nav import goal_node_of
    from dmarm_gym.navigation.planner import TopoPlanner

    g = nx.Graph()
    # five "kitchen" nodes in a cluster round (10, 0), one stray "kitchen" node at the door
    # among corridor nodes, and a corridor chain
    for i, (x, y) in enumerate([(10, 0), (10.5, 0), (9.5, 0), (10, 0.5), (10, -0.5)]):
        g.add_node(i, pos=(float(x), float(y)), label="kitchen")
    g.add_node(5, pos=(7.0, 0.0), label="kitchen")
    for j, x in enumerate([6.0, 6.5, 7.5, 8.0]):
        g.add_node(10 + j, pos=(x, 0.0), label="corridor")
    nodes = list(g.nodes)
    for a, b in zip(nodes[:-1], nodes[1:], strict=True):
        g.add_edge(a, b, weight=1.0)
    planner = TopoPlanner(g)
    assert goal_node_of(planner, "kitchen") == 0
    assert goal_node_of(planner, "attic") is None


def test_goal_node_counts_only_nodes_that_heard_their_label() -> None:
    from dmarm_gym.envs.nav import goal_node_of
    from dmarm_gym.navigation.planner import TopoPlanner

    g = nx.Graph()
    # the look-alike room round (0, 0): six nodes whose "kitchen" label is read from features;
    # the kitchen round (10, 0): three nodes that heard "kitchen" (10 between 11 and 13, 1.2 m
    # from each, 2.4 m apart) and one that did not
    for i, (x, y) in enumerate([(0, 0), (0.5, 0), (-0.5, 0), (0, 0.5), (0, -0.5), (0.3, 0.3)]):
        g.add_node(i, pos=(float(x), float(y)), label="kitchen", heard=0.0)
    for i, (x, y, h) in enumerate([(10, 0, 1.0), (11.2, 0, 0.9), (10.6, 0.2, 0.0), (8.8, 0, 2.0)]):
        g.add_node(10 + i, pos=(float(x), float(y)), label="kitchen", heard=h)
    planner = TopoPlanner(g)
    assert goal_node_of(planner, "kitchen", heard_only=False) == 0       # the bigger cluster
    assert goal_node_of(planner, "kitchen") == 10          # the heard node that sees both others
    g.nodes[10]["heard"] = g.nodes[11]["heard"] = g.nodes[13]["heard"] = 0.0
    assert goal_node_of(planner, "kitchen") == 0           # nobody heard it: every labelled node counts


def test_goal_node_from_a_start_is_the_nearest_core_node_of_a_long_place() -> None:
    """A 20 m corridor whose heard labels lie in three clusters; the densest at the far end. From
    the near end the goal is the near cluster (inside the place), not the far end."""
    from dmarm_gym.envs.nav import goal_node_of
    from dmarm_gym.navigation.planner import TopoPlanner

    g = nx.Graph()
    for i in range(41):                                   # the corridor chain, 0.5 m apart, unheard
        g.add_node(i, pos=(0.5 * i, 0.0), label="south corridor", heard=0.0)
        if i:
            g.add_edge(i - 1, i, weight=0.5)
    clusters = {100: (3.0, 4), 200: (10.0, 5), 300: (18.0, 6)}    # heard nodes: centre, count
    for base, (cx, k) in clusters.items():
        for j in range(k):
            n = base + j
            g.add_node(n, pos=(cx + 0.1 * j, 0.2), label="south corridor", heard=1.0)
            g.add_edge(n, int(round((cx + 0.1 * j) / 0.5)), weight=0.2)
    g.add_node(900, pos=(-0.5, 0.0), label="lobby", heard=1.0)      # a heard node of another place
    g.add_edge(900, 0, weight=0.5)
    for j in range(21):                                   # the rooms beside it, behind a wall
        g.add_node(500 + j, pos=(float(j), -2.0), label="meeting room", heard=1.0)
    for j, xy in enumerate([(0.9, 0.5), (1.0, 0.5)]):    # heard at the door: 1.5-1.6 m from the lobby's
        g.add_node(800 + j, pos=xy, label="south corridor", heard=1.0)
        g.add_edge(800 + j, 2, weight=0.5)
    planner = TopoPlanner(g)
    assert goal_node_of(planner, "south corridor") in range(300, 306)          # no start: the heart
    near = goal_node_of(planner, "south corridor", start=900)
    assert near in range(100, 104)                        # the near cluster scores 4 >= 0.5 x 6
    # the door nodes are core by score at a share of 0.1 but not 2 m deep; at 1.5 m one is, but
    # it lies 1.12 m past where the plan enters the corridor (chain node 0 at x = 0, labelled
    # south corridor by features), so the goal goes 1.5 m past the entry: the near cluster (3 m)
    assert goal_node_of(planner, "south corridor", start=900, core_share=0.1, min_depth=2.0) in range(100, 104)
    assert goal_node_of(planner, "south corridor", start=900, core_share=0.1, min_depth=1.5) in range(100, 104)
    assert goal_node_of(planner, "south corridor", start=900, core_share=0.1, min_depth=1.1) == 801   # 1.12 >= 1.1
    with pytest.raises(ValueError, match="min_depth"):
        goal_node_of(planner, "south corridor", start=900, min_depth=-1.0)
    assert goal_node_of(planner, "south corridor", start=900, core_share=1.0) in range(300, 306)
    g.add_node(901, pos=(50.0, 0.0), label="lobby")       # reaches no node: the heart
    assert goal_node_of(TopoPlanner(g), "south corridor", start=901) in range(300, 306)
    for bad in (0.0, 1.5, True, "0.5"):
        with pytest.raises(ValueError, match="core_share"):
            goal_node_of(planner, "south corridor", start=900, core_share=bad)


def test_plans_are_fastest_whatever_the_node_spacing() -> None:
    """Two routes from A to B: 10 m through a slow corridor whose nodes are 0.1 m apart, 16 m
    round a fast one with nodes 1 m apart. At the budget's speeds (0.45 m/s, slow 0.2 m/s) the
    fast one takes 36 s, the slow one 50 s: the env's plan takes the fast one."""
    import types

    from dmarm_gym.envs.nav import DMARMNavEnv

    g = nx.Graph()
    g.add_node("A", pos=(0.0, 0.0), label="lobby")
    g.add_node("B", pos=(10.0, 0.0), label="lobby")
    slow = [f"s{i}" for i in range(1, 100)]
    for i, n in enumerate(slow, start=1):
        g.add_node(n, pos=(0.1 * i, 0.0), label="south corridor")
    fast_xy = [(0.0, 1.0), (0.0, 2.0), (0.0, 3.0)] + [(float(x), 3.0) for x in range(1, 11)] + [(10.0, 2.0), (10.0, 1.0)]
    fast = [f"f{i}" for i in range(len(fast_xy))]
    for n, xy in zip(fast, fast_xy, strict=True):
        g.add_node(n, pos=xy, label="north corridor")
    for chain in (["A", *slow, "B"], ["A", *fast, "B"]):
        for a, b in zip(chain[:-1], chain[1:], strict=True):
            pa, pb = np.array(g.nodes[a]["pos"]), np.array(g.nodes[b]["pos"])
            g.add_edge(a, b, weight=float(np.hypot(*(pa - pb))))
    places = ("lobby", "south corridor", "north corridor")
    strengths = np.zeros((3, 3))
    strengths[1, 0] = 1.0                                 # the map: the south corridor is slow
    learned = types.SimpleNamespace(places=places, strengths=lambda: strengths,
                                    known=lambda: {"south corridor": ("slow",)})
    fake = types.SimpleNamespace(planner=types.SimpleNamespace(graph=g), learned=learned,
                                 config={"speed_limit": 0.25, "budget_speed": 0.45, "max_edge": 1.0,
                                         "near_link": 0.4})
    DMARMNavEnv._make_planners(fake)
    path = fake.full_planner.plan_to_node("A", "B")
    assert set(path) & set(fast) and not set(path) & set(slow)


def test_node_rules_follow_the_speech_heard_nearby() -> None:
    """Look-alike rooms: a node in meeting room 1 whose own (feature) label says meeting room 2
    gets meeting room 1's slow rule from the heard node 0.5 m away; a node 3 m from any heard
    node keeps its own label's rules; the corridor flag follows the same place."""
    import types

    from dmarm_gym.envs.nav import DMARMNavEnv, heard_places

    g = nx.Graph()
    g.add_node("h1", pos=(0.0, 0.0), label="meeting room 1", heard=2.0)
    g.add_node("a", pos=(0.5, 0.0), label="meeting room 2")          # in room 1, mislabelled
    g.add_node("h2", pos=(5.0, 0.0), label="meeting room 2", heard=1.0)
    g.add_node("b", pos=(5.0, 3.0), label="meeting room 1")          # 3 m from any heard node
    g.add_node("c", pos=(4.6, 0.0), label="south corridor")          # in room 2 by its speech
    g.add_node("n", pos=None, label="south corridor")
    for a, b in (("h1", "a"), ("a", "c"), ("c", "h2"), ("h2", "b")):
        g.add_edge(a, b, weight=1.0)
    assert heard_places(g) == {"h1": "meeting room 1", "a": "meeting room 1", "h2": "meeting room 2",
                               "b": "meeting room 1", "c": "meeting room 2", "n": "south corridor"}
    places = ("meeting room 1", "meeting room 2", "south corridor")
    strengths = np.zeros((3, 3))
    strengths[0, 0] = 1.0                                 # meeting room 1 is slow
    learned = types.SimpleNamespace(places=places, strengths=lambda: strengths, known=lambda: {})
    fake = types.SimpleNamespace(planner=types.SimpleNamespace(graph=g), learned=learned,
                                 config={"speed_limit": 0.25, "budget_speed": 0.45, "max_edge": 1.0,
                                         "near_link": 0.0})
    DMARMNavEnv._make_planners(fake)
    assert fake._node_rules["a"][0] == 1.0 and fake._node_rules["b"][0] == 1.0
    assert fake._node_rules["c"][0] == 0.0 and fake._node_corridor["c"] == 0.0
    assert fake._node_corridor["n"] == 1.0


def test_goal_node_is_min_depth_past_where_the_plan_enters_the_place() -> None:
    """generate_floor(11)'s west corridor: nobody spoke near its junction with the north
    corridor, so its northmost heard node (1 cm inside it) passed the depth rule and a robot
    arriving within arrive_radius stopped in the north corridor. The goal now lies min_depth past
    the plan's first node of the place (heard, or labelled by features)."""
    from dmarm_gym.envs.nav import goal_node_of
    from dmarm_gym.navigation.planner import TopoPlanner

    g = nx.Graph()
    # the north corridor, y = 11, from x = 6 to x = 1: unheard, labelled by features as other
    # corridors (none "west corridor"); the start is a heard north-corridor node 4 m from the junction
    for i in range(11):
        g.add_node(i, pos=(6.0 - 0.5 * i, 11.0), label="south corridor" if i % 2 else "north corridor", heard=0.0)
        if i:
            g.add_edge(i - 1, i, weight=0.5)
    g.add_node(50, pos=(6.5, 11.0), label="north corridor", heard=1.0)
    g.add_edge(50, 0, weight=0.5)
    # the west corridor, x = 1, from y = 10 down to y = 6.5: every node heard its label
    for j in range(8):
        g.add_node(100 + j, pos=(1.0, 10.0 - 0.5 * j), label="west corridor", heard=1.0)
        g.add_edge(100 + j, 100 + j - 1 if j else 10, weight=0.5)
    planner = TopoPlanner(g)
    # without the entry rule the goal would be node 100 (y = 10): the nearest heard west-corridor
    # node (score 4 >= 0.5 x the top 7; 5.5 m from the heard north-corridor node, so "deep")
    goal = goal_node_of(planner, "west corridor", start=50)
    assert goal == 103                                    # y = 8.5: 1.5 m past the entry at y = 10
    assert goal_node_of(planner, "west corridor", start=50, min_depth=0.5) == 101      # y = 9.5
    # a feature-labelled west-corridor node earlier on the plan counts as the entry: 2 m before
    # node 100, the old goal is deep enough past it and stays
    g.nodes[6]["label"] = "west corridor"                  # (3.0, 11.0), 2.24 m from node 100
    assert goal_node_of(TopoPlanner(g), "west corridor", start=50) == 100
    # a start inside the place: the goal is the nearest core node, as before
    assert goal_node_of(planner, "west corridor", start=101) == 101
