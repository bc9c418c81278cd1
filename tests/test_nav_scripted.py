"""DMARMNav-v0 bookkeeping on scripted scenes, with numbers worked out by hand.

The map is a hand-made chain of nodes on ``office_loop`` (a stand-in memory with a fixed
recognition result and learned rules set directly), and the world's step is replaced by a
script of poses, speeds, regions and contacts (as ``test_env_scripted.py`` does for the office
env). So the plan, the observation entries, every reward term, the violation rules, arrival,
success, SPL and the time budget have answers that follow from the scene.

The chain (metres; office_loop: lobby x < 4, west corridor x 4..6 / y 6..12, south corridor
y 4..6, dock (0.6, 9)):

    0 (1, 9) -- 1 (2, 9) -- 2 (3, 9)          lobby
    3 (5, 9) -- 4 (5, 8) -- 5 (5, 7)          west corridor
    6 (5, 5) -- 7 (6, 5) -- 8 (7, 5)          south corridor

edges between consecutive ids, weight = length. Goal nodes (``goal_node_of``, radius 1.5 m,
``goal_core`` 1.0: the best scoring node): west corridor -> 4 (three west nodes within 1.5 m),
south corridor -> 7. With the default ``goal_core`` 0.5 every node of the two corridors is core
(scores 2-3, at least 2 m from a node of another place), and the goal is the nearest core node
at least 1.5 m past where the plan enters the place (nodes 3 and 6): 5 and 8.
"""

from __future__ import annotations

import math
import types

import networkx as nx
import numpy as np
import pytest

from dmarm_gym.envs.nav import NAV_REWARD_TERMS, DMARMNavEnv, _check, nav_default_config
from dmarm_gym.envs.rules import RULES, PlaceRules
from dmarm_gym.world.world import StepInfo

PLACES = ("lobby", "south corridor", "north corridor", "west corridor", "east corridor", "meeting room 1",
          "meeting room 2", "kitchen", "lab", "library", "server room")
NODES = {0: ((1.0, 9.0), "lobby"), 1: ((2.0, 9.0), "lobby"), 2: ((3.0, 9.0), "lobby"),
         3: ((5.0, 9.0), "west corridor"), 4: ((5.0, 8.0), "west corridor"), 5: ((5.0, 7.0), "west corridor"),
         6: ((5.0, 5.0), "south corridor"), 7: ((6.0, 5.0), "south corridor"), 8: ((7.0, 5.0), "south corridor")}
CHAIN = [(i, i + 1) for i in range(8)]
KINDS = ("wall", "furniture", "person")
ZERO = {k: 0.0 for k in ("reward_progress", "reward_time", "reward_wall", "reward_furniture", "reward_person",
                         "reward_serious", "reward_speeding", "reward_violation", "reward_arrive")}
#: learned rules (votes; >= 3 votes with no exposure is strength 1): the lobby half slow, the
#: south corridor slow, the kitchen busy
VOTES = {"lobby": {"slow": 1.5}, "south corridor": {"slow": 3.0}, "kitchen": {"busy": 3.0}}


class _Memory:
    """The map: a fixed graph, learned rules and one recognition result for every step."""

    def __init__(self, edges: list[tuple[int, int]], votes: dict, em_bmu: int = 0) -> None:
        self.labels = PLACES
        self.meta = {"place_rules": {"rate": 0.3, "votes": votes}}
        self.edges = edges
        self.calls = 0
        self.result = types.SimpleNamespace(wm_activation=0.25, em_activation=0.5, sm_activation=0.75,
                                            confidence=0.625, label="lobby", em_bmu=em_bmu, location=None)

    def to_networkx(self) -> nx.Graph:
        g = nx.Graph()
        for n, (pos, label) in NODES.items():
            g.add_node(n, pos=pos, label=label)
        for a, b in self.edges:
            g.add_edge(a, b, weight=math.dist(NODES[a][0], NODES[b][0]))
        return g

    def reset_context(self) -> None:
        pass

    def step(self, *args, **kwargs):
        self.calls += 1
        return self.result


def _env(monkeypatch, edges=CHAIN, votes=VOTES, em_bmu: int = 0, **cfg) -> DMARMNavEnv:
    memory = _Memory(edges, votes, em_bmu)
    monkeypatch.setattr(DMARMNavEnv, "_make_memory", lambda self, c, w: memory)
    # explicit values for every setting the numbers below depend on
    base = {"goals": ("west corridor", "south corridor"), "decision_interval": 1, "memory_interval": 1,
            "max_speed": 0.5, "max_turn_rate": 1.5, "speed_limit": 0.25, "fault_speed": 0.05,
            "serious_speed": 0.3, "terminate_on": ("person",), "max_edge": 2.5, "near_link": 0.0,
            "plan_lookahead": 0.75, "waypoint_range": 10.0, "goal_range": 40.0, "arrive_radius": 0.75,
            "rule_lookahead": 2.0, "slow_tolerance": 0.3, "time_factor": 1.2, "time_margin": 10.0, "goal_core": 1.0,
            "max_episode_time": 300.0, "laser_sectors": 8, "world_config": {"dt": 0.1}, **ZERO}
    base.update(cfg)
    return DMARMNavEnv(config=base)


def _script(env: DMARMNavEnv, monkeypatch, steps: list[dict]) -> list[tuple[float, float]]:
    """Replace ``env.world.step``: each entry gives ``pose``, ``v`` (speed after the step),
    ``region`` (default: the region of the pose) and ``contacts``. Returns the commands."""
    world = env.world
    it = iter(steps)
    commands: list[tuple[float, float]] = []

    def step(v: float, omega: float) -> StepInfo:
        commands.append((v, omega))
        s = next(it)
        world.time += world.config["dt"]
        world._velocity = (s.get("v", 0.0), s.get("omega", 0.0))
        if "pose" in s:
            world._pose = s["pose"]
        contacts = dict.fromkeys(KINDS, 0)
        contacts.update(s.get("contacts", {}))
        return StepInfo(contacts, world.time, s.get("region", world.region), 1.0)

    monkeypatch.setattr(world, "step", step)
    return commands


def _person_ahead(env: DMARMNavEnv, monkeypatch) -> None:
    monkeypatch.setattr(type(env.world), "people_positions",
                        property(lambda self: np.array([[self.pose[0] + 0.4, self.pose[1]]])))


# ---------------------------------------------------------------- plan and observation
def test_the_plan_and_the_map_entries_at_reset(monkeypatch) -> None:
    env = _env(monkeypatch)
    obs, info = env.reset(seed=0, options={"goal": "west corridor", "start": (0.6, 9.0, math.pi / 6)})
    assert env.goal_node == 4 and env.follower.path == [0, 1, 2, 3, 4]
    # from the robot, joined after segment 0 -> 1: 1.4 + 1 + 2 + 1 m
    assert env.follower.remaining == pytest.approx(5.4)
    assert obs["goal_distance"][0] == pytest.approx(5.4 / 40.0)
    assert obs["plan_ok"][0] == 1.0 and info["plan_ok"] is True
    # the carrot 0.75 m ahead on y = 9 is straight east: bearing -30 degrees from the heading
    np.testing.assert_allclose(obs["waypoint"], [-0.5, math.sqrt(3) / 2, 0.075], atol=1e-6)
    # node here: 0 (lobby, learned slow at strength 1.5 / 3); the plan ahead stays in the lobby
    np.testing.assert_allclose(obs["rules_here"], [0.5, 0.0, 0.0])
    np.testing.assert_allclose(obs["rules_ahead"], [0.5, 0.0, 0.0])
    assert obs["corridor"][0] == 0.0
    np.testing.assert_allclose(obs["activation"], [0.25, 0.5, 0.75])
    assert obs["place_confidence"][0] == 0.625
    assert not obs["mode"].any() and not obs["speed"].any()
    assert info["region"] == "lobby" and info["start_place"] == "lobby" and info["place"] == "lobby"
    assert info["goal"] == "west corridor" and "west corridor" in info["goal_utterance"]
    assert info["distance"] == 0.0 and info["arrived"] is False and info["violation"] is None
    assert "rewards" not in info and "is_success" not in info


def test_rules_ahead_look_rule_lookahead_metres_down_the_plan(monkeypatch) -> None:
    env = _env(monkeypatch)
    # at (5, 7.4) in the west corridor: node here 5, plan 5 -> 6 -> 7 joined as (5, 7.4), (5, 5), (6, 5);
    # the points 0.5, 1, 1.5, 2 m ahead are nearest to nodes 5, 5, 6, 6: the south corridor's slow
    obs, _ = env.reset(seed=0, options={"goal": "south corridor", "start": (5.0, 7.4, -math.pi / 2)})
    assert env.goal_node == 7 and env.follower.path == [5, 6, 7]
    assert env.follower.remaining == pytest.approx(3.4)
    np.testing.assert_allclose(obs["rules_ahead"], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(obs["rules_here"], [0.0, 0.0, 0.0])
    assert obs["corridor"][0] == 1.0
    np.testing.assert_allclose(obs["waypoint"], [0.0, 1.0, 0.075], atol=1e-6)   # straight ahead (south)
    # looking only 1 m ahead sees the west corridor alone
    short = _env(monkeypatch, rule_lookahead=1.0)
    obs, _ = short.reset(seed=0, options={"goal": "south corridor", "start": (5.0, 7.4, -math.pi / 2)})
    np.testing.assert_allclose(obs["rules_ahead"], [0.0, 0.0, 0.0])


def test_goal_distance_and_waypoint_distance_saturate_at_their_ranges(monkeypatch) -> None:
    env = _env(monkeypatch, goal_range=4.0, waypoint_range=0.5)
    obs, _ = env.reset(seed=0, options={"goal": "west corridor"})
    assert obs["goal_distance"][0] == 1.0                   # min(5.4, 4) / 4
    assert obs["waypoint"][2] == 1.0                        # min(0.75, 0.5) / 0.5
    env = _env(monkeypatch, goal_range=10.8, waypoint_range=1.5)
    obs, _ = env.reset(seed=0, options={"goal": "west corridor"})
    assert obs["goal_distance"][0] == pytest.approx(0.5)
    assert obs["waypoint"][2] == pytest.approx(0.5)


def test_localise_memory_reads_the_map_node_of_the_bmu(monkeypatch) -> None:
    # the memory recognises node 6 (south corridor) while the robot stands at the dock
    env = _env(monkeypatch, em_bmu=6, localise="memory")
    obs, _ = env.reset(seed=0, options={"goal": "south corridor"})
    np.testing.assert_allclose(obs["rules_here"], [1.0, 0.0, 0.0])
    assert obs["corridor"][0] == 1.0
    assert env.follower.path == [6, 7]
    # by the pose it is node 0, in the lobby
    env = _env(monkeypatch, em_bmu=6, localise="pose")
    obs, _ = env.reset(seed=0, options={"goal": "south corridor"})
    np.testing.assert_allclose(obs["rules_here"], [0.5, 0.0, 0.0])
    assert env.follower.path == [0, 1, 2, 3, 4, 5, 6, 7]
    # a BMU that is not on the map: the pose
    env = _env(monkeypatch, em_bmu=99, localise="memory")
    obs, _ = env.reset(seed=0, options={"goal": "south corridor"})
    np.testing.assert_allclose(obs["rules_here"], [0.5, 0.0, 0.0])


def test_no_node_of_the_goal_means_no_plan_and_a_standing_robot(monkeypatch) -> None:
    env = _env(monkeypatch, goals=("kitchen",))            # no node carries the label
    obs, info = env.reset(seed=0)
    assert info["goal"] == "kitchen" and env.follower is None and info["plan_ok"] is False
    for key in ("waypoint", "plan_ok", "goal_distance", "rules_ahead"):
        assert not obs[key].any(), key
    np.testing.assert_allclose(obs["rules_here"], [0.5, 0.0, 0.0])   # the node here is still known
    commands = _script(env, monkeypatch, [{"pose": (0.6, 9.0, 0.0)}])
    _, _, _, _, info = env.step(2)
    assert commands == [(0.0, 0.0)] and info["plan_ok"] is False


def test_a_learned_no_go_place_is_planned_round_when_the_map_can(monkeypatch) -> None:
    votes = {**VOTES, "west corridor": {"no-go": 3.0}}
    # a long link 2 -> 6 (4.47 m) bridges the lobby and the south corridor
    env = _env(monkeypatch, edges=[*CHAIN, (2, 6)], votes=votes)
    env.reset(seed=0, options={"goal": "south corridor"})
    assert env.follower.path == [0, 1, 2, 6, 7]           # not through the no-go west corridor
    assert env.follower.remaining == pytest.approx(1.4 + 1.0 + math.hypot(2.0, 4.0) + 1.0)
    # the map's no-go nodes are only dropped from the first planners: without the bridge the
    # plan goes through them
    env = _env(monkeypatch, votes=votes)
    env.reset(seed=0, options={"goal": "south corridor"})
    assert env.follower.path == [0, 1, 2, 3, 4, 5, 6, 7]
    # and without the rule the bridge (longer than max_edge) is not used
    env = _env(monkeypatch, edges=[*CHAIN, (2, 6)])
    env.reset(seed=0, options={"goal": "south corridor"})
    assert env.follower.path == [0, 1, 2, 3, 4, 5, 6, 7]


def test_links_longer_than_max_edge_are_used_only_when_nothing_shorter_connects(monkeypatch) -> None:
    # the 2 m links 2 -> 3 and 5 -> 6 exceed max_edge = 1.5: the planner with twice that has them
    env = _env(monkeypatch, max_edge=1.5)
    env.reset(seed=0, options={"goal": "west corridor"})
    assert env.follower.path == [0, 1, 2, 3, 4]
    assert env.follower.planner.max_edge == 3.0
    env = _env(monkeypatch, max_edge=0.9)            # only "any link" plans: 1 m links are too long
    env.reset(seed=0, options={"goal": "west corridor"})
    assert env.follower.path == [0, 1, 2, 3, 4] and env.follower.planner.max_edge is None
    env = _env(monkeypatch)
    env.reset(seed=0, options={"goal": "west corridor"})
    assert env.follower.planner is env.full_planner and env.full_planner.max_edge == 2.5


# ---------------------------------------------------------------- rewards and counts
def test_progress_is_plan_length_gained_capped_at_twice_the_top_speed(monkeypatch) -> None:
    env = _env(monkeypatch, reward_progress=2.0, reward_time=-1.0, decision_interval=3)
    env.reset(seed=0, options={"goal": "west corridor"})
    _script(env, monkeypatch, [{"pose": (0.65, 9.0, 0.0)},    # +0.05 m of plan
                               {"pose": (0.95, 9.0, 0.0)},    # +0.3 m: capped at 2 * 0.5 * 0.1
                               {"pose": (0.95, 9.0, 0.0)}])   # none
    _, reward, term, trunc, info = env.step(0)
    assert not (term or trunc)
    assert info["rewards"]["progress"] == pytest.approx(2.0 * (0.05 + 0.1))
    assert info["rewards"]["time"] == pytest.approx(-1.0 * 3 * 0.1)
    assert reward == pytest.approx(0.3 - 0.3)
    assert set(info["rewards"]) == set(NAV_REWARD_TERMS)
    assert info["distance"] == pytest.approx(0.35)
    assert info["time"] == pytest.approx(0.3)
    assert env.follower.remaining == pytest.approx(5.05)


def test_a_replan_backwards_is_a_capped_loss(monkeypatch) -> None:
    env = _env(monkeypatch, reward_progress=1.0)
    env.reset(seed=0, options={"goal": "south corridor", "start": (5.0, 7.4, -math.pi / 2)})
    assert env.follower.remaining == pytest.approx(3.4)
    # far off the path (more than 1.5 m): re-plan from node 0, 9 m of plan left: -0.1 at most
    _script(env, monkeypatch, [{"pose": (1.0, 9.1, 0.0)}])
    _, _, _, _, info = env.step(0)
    assert env.follower.path == [0, 1, 2, 3, 4, 5, 6, 7]
    assert info["rewards"]["progress"] == pytest.approx(-0.1)


def test_contacts_at_fault_and_busy_places_cost_more(monkeypatch) -> None:
    env = _env(monkeypatch, reward_wall=-0.5, reward_furniture=-0.25, reward_person=-1.0,
               busy_contact_factor=3.0, decision_interval=4)
    env.reset(seed=0, options={"goal": "west corridor"})
    _person_ahead(env, monkeypatch)
    env.world._velocity = (0.1, 0.0)
    p = (0.6, 9.0, 0.0)
    _script(env, monkeypatch, [
        {"pose": p, "v": 0.1, "region": "kitchen", "contacts": {"person": 2, "wall": 1}},   # at 0.1: at fault
        {"pose": p, "v": 0.04, "region": "lobby", "contacts": {"person": 1}},               # at 0.1: at fault
        {"pose": p, "v": 0.1, "region": "kitchen", "contacts": {"person": 1, "furniture": 1}},  # at 0.04: not
        {"pose": p, "v": 0.0, "region": "lobby", "contacts": {"furniture": 2}},             # at 0.1: at fault
    ])
    _, reward, term, _, info = env.step(0)
    assert not term
    assert info["collisions"] == {"wall": 1, "furniture": 3, "person": 4}
    assert info["at_fault"] == {"wall": 1, "furniture": 2, "person": 3}
    # person: 3 at fault, 2 of them in the busy kitchen counted (3 - 1) times more
    assert info["rewards"]["person"] == pytest.approx(-1.0 * (3 + 2 * 2))
    assert info["rewards"]["wall"] == pytest.approx(-0.5)
    assert info["rewards"]["furniture"] == pytest.approx(-0.5)
    assert reward == pytest.approx(-7.0 - 0.5 - 0.5)
    assert info["episode_collisions"] == info["collisions"] and info["episode_at_fault"] == info["at_fault"]
    _script(env, monkeypatch, [{"pose": p, "v": 0.1, "region": "lobby", "contacts": {"wall": 1}}] + [{"pose": p}] * 3)
    _, _, _, _, info = env.step(0)
    assert info["collisions"] == {"wall": 1, "furniture": 0, "person": 0}
    assert info["episode_collisions"] == {"wall": 2, "furniture": 3, "person": 4}
    assert info["episode_at_fault"] == {"wall": 1, "furniture": 2, "person": 3}   # hit at 0.0
    _, info = env.reset(seed=1, options={"goal": "west corridor"})
    assert info["episode_collisions"] == dict.fromkeys(KINDS, 0)


def test_a_serious_collision_ends_the_episode_without_success(monkeypatch) -> None:
    env = _env(monkeypatch, reward_serious=-10.0, reward_person=-1.0, reward_arrive=5.0, decision_interval=3)
    env.reset(seed=0, options={"goal": "west corridor"})
    _person_ahead(env, monkeypatch)
    env.world._velocity = (0.29, 0.0)
    _script(env, monkeypatch, [{"pose": (0.7, 9.0, 0.0), "v": 0.3, "contacts": {"person": 1}},   # at 0.29
                               {"pose": (0.8, 9.0, 0.0), "v": 0.3, "contacts": {"person": 1}},   # at 0.3
                               {}])
    _, reward, term, trunc, info = env.step(0)
    assert term and not trunc and info["serious_collision"] is True
    assert info["time"] == pytest.approx(0.2)                       # stopped after the second step
    assert info["rewards"]["serious"] == -10.0 and info["rewards"]["arrive"] == 0.0
    assert info["is_success"] is False and info["spl"] == 0.0
    assert reward == pytest.approx(-10.0 - 2.0)


# ---------------------------------------------------------------- the rules
def test_speeding_in_a_slow_place_becomes_a_violation_past_the_tolerance(monkeypatch) -> None:
    # 0.5 m/s over the 0.25 limit for 0.1 s: 0.05 m over per step; the tolerance is 0.05
    env = _env(monkeypatch, speed_limit=0.25, slow_tolerance=0.05, reward_speeding=-2.0,
               reward_violation=-7.0, decision_interval=3)
    env.reset(seed=0, options={"goal": "west corridor", "start": (9.0, 5.0, 0.0)})
    assert env.start_place == "south corridor"
    _script(env, monkeypatch, [{"pose": (9.0, 5.0, 0.0), "v": 0.75},     # 0.05: not past the tolerance
                               {"pose": (9.0, 5.0, 0.0), "v": -0.75},    # 0.10: backwards counts too
                               {}])
    _, reward, term, _, info = env.step(0)
    assert term and info["violation"] == "slow" and info["time"] == pytest.approx(0.2)
    assert info["rewards"]["speeding"] == pytest.approx(-2.0 * 0.1)
    assert info["rewards"]["violation"] == -7.0
    assert info["is_success"] is False
    assert reward == pytest.approx(-0.2 - 7.0)
    assert "VIOLATION slow" in env.status_lines()[1]


def test_speed_limit_applies_only_in_the_true_slow_places(monkeypatch) -> None:
    # the lobby's learned "slow" is the map's belief; the ground truth has no rule there
    env = _env(monkeypatch, speed_limit=0.25, slow_tolerance=0.05, reward_speeding=-2.0, decision_interval=2)
    env.reset(seed=0, options={"goal": "west corridor"})
    _script(env, monkeypatch, [{"pose": (0.6, 9.0, 0.0), "v": 0.5}, {"pose": (0.6, 9.0, 0.0), "v": 0.25}])
    _, _, term, _, info = env.step(0)
    assert not term and info["violation"] is None and info["rewards"]["speeding"] == 0.0
    # ground truth given in the config: now the lobby is slow
    env = _env(monkeypatch, speed_limit=0.25, slow_tolerance=0.05, reward_speeding=-2.0, decision_interval=2,
               place_rules={"lobby": ["slow"]})
    env.reset(seed=0, options={"goal": "west corridor"})
    _script(env, monkeypatch, [{"pose": (0.6, 9.0, 0.0), "v": 0.5}, {"pose": (0.6, 9.0, 0.0), "v": 0.25}])
    _, _, term, _, info = env.step(0)
    assert not term and info["rewards"]["speeding"] == pytest.approx(-2.0 * 0.025)   # at the limit: none


def test_entering_a_no_go_place_is_a_violation_unless_it_is_the_goal(monkeypatch) -> None:
    env = _env(monkeypatch, reward_violation=-7.0, decision_interval=2)
    env.reset(seed=0, options={"goal": "west corridor", "start": (25.0, 9.0, 0.0)})
    _script(env, monkeypatch, [{"pose": (26.5, 9.0, 0.0)}, {}])            # into the server room
    _, reward, term, _, info = env.step(0)
    assert term and info["violation"] == "no-go" and info["region"] == "server room"
    assert info["time"] == pytest.approx(0.1) and reward == -7.0
    env = _env(monkeypatch, reward_violation=-7.0, decision_interval=2)
    env.reset(seed=0, options={"goal": "server room", "start": (25.0, 9.0, 0.0)})
    _script(env, monkeypatch, [{"pose": (26.5, 9.0, 0.0)}, {"pose": (26.6, 9.0, 0.0)}])
    _, reward, term, _, info = env.step(0)
    assert not term and info["violation"] is None and reward == 0.0


# ---------------------------------------------------------------- arrival, success, SPL, time
def test_arriving_within_arrive_radius_of_the_goal_node_is_success(monkeypatch) -> None:
    env = _env(monkeypatch, reward_arrive=5.0, decision_interval=3)
    env.reset(seed=0, options={"goal": "west corridor"})
    shortest = env.shortest
    assert 3.4 <= shortest < 3.7                   # the floor plan: the dock to x = 4 (a 0.1 m grid)
    _script(env, monkeypatch, [{"pose": (3.0, 9.0, 0.0)},
                               {"pose": (5.0, 8.76, 0.0)},      # 0.76 m from node 4: not yet
                               {"pose": (5.0, 8.75, 0.0)}])     # 0.75 m: arrived
    _, reward, term, trunc, info = env.step(0)
    assert term and not trunc and info["arrived"] and info["is_success"] is True
    assert info["rewards"]["arrive"] == 5.0 and reward == 5.0
    taken = 2.4 + math.hypot(2.0, 0.24) + 0.01
    assert info["distance"] == pytest.approx(taken)
    assert info["spl"] == pytest.approx(shortest / taken)


def test_arriving_near_the_goal_node_outside_the_goal_place_is_no_success(monkeypatch) -> None:
    env = _env(monkeypatch, arrive_radius=1.5, reward_arrive=5.0)
    env.reset(seed=0, options={"goal": "west corridor"})
    _script(env, monkeypatch, [{"pose": (3.8, 8.3, 0.0)}])              # 1.24 m from node 4, in the lobby
    _, reward, term, _, info = env.step(0)
    assert term and info["arrived"] and info["region"] == "lobby"
    assert info["is_success"] is False and info["spl"] == 0.0 and reward == 0.0


def test_the_time_budget_truncates(monkeypatch) -> None:
    env = _env(monkeypatch, time_factor=1e-9, time_margin=0.25)
    _, info = env.reset(seed=0, options={"goal": "west corridor"})
    assert info["time_budget"] == pytest.approx(0.25, abs=1e-6)
    _script(env, monkeypatch, [{"pose": (0.6, 9.0, 0.0)}] * 3)
    assert env.step(0)[3] is False and env.step(0)[3] is False
    _, _, term, trunc, info = env.step(0)
    assert trunc and not term and info["is_success"] is False and info["time"] == pytest.approx(0.3)
    # max_episode_time caps the budget
    env = _env(monkeypatch, max_episode_time=0.2)
    _, info = env.reset(seed=0, options={"goal": "west corridor"})
    assert info["time_budget"] == pytest.approx(0.2)


def test_the_budget_is_the_fastest_rule_abiding_drive_times_the_factor_plus_the_margin(monkeypatch) -> None:
    env = _env(monkeypatch, time_factor=2.0, time_margin=5.0, speed_limit=0.2, budget_speed=0.4)
    _, info = env.reset(seed=0, options={"goal": "south corridor"})
    # to the goal node 7 (6, 5), the true slow places at 0.8 * 0.16 m/s, the no-go server room avoided
    slow = {"meeting room 1": 0.16, "south corridor": 0.16}
    fastest = env.distances.travel_time((0.6, 9.0), (6.0, 5.0), slow, 0.4, {"server room"})
    assert math.isfinite(fastest) and fastest > 0
    assert info["time_budget"] == pytest.approx(2.0 * fastest + 5.0)
    # a different margin only shifts it
    env = _env(monkeypatch, time_factor=2.0, time_margin=0.0, speed_limit=0.2, budget_speed=0.4)
    _, info0 = env.reset(seed=0, options={"goal": "south corridor"})
    assert info0["time_budget"] == pytest.approx(info["time_budget"] - 5.0)


def test_the_memory_steps_every_memory_interval_control_steps(monkeypatch) -> None:
    env = _env(monkeypatch, memory_interval=3, decision_interval=4)
    env.reset(seed=0, options={"goal": "west corridor"})
    calls = env.memory.calls
    _script(env, monkeypatch, [{"pose": (0.6, 9.0, 0.0)}] * 8)
    env.step(0)
    env.step(0)                                                # 8 control steps: memory at 3 and 6
    assert env.memory.calls - calls == 2


def test_a_map_whose_rules_were_all_named_needs_no_new_tour(monkeypatch, recwarn) -> None:
    # "the south corridor is a quiet zone": firm evidence, stored under "named", no votes
    named = {"rate": 0.3, "named": {"south corridor": {"slow": 1.0}}}
    memory = _Memory(CHAIN, {})
    memory.meta = {"place_rules": named}
    monkeypatch.setattr(DMARMNavEnv, "_make_memory", lambda self, c, w: memory)
    env = DMARMNavEnv(config={"goals": ("south corridor",), "max_edge": 2.5, "near_link": 0.0})
    assert not [w for w in recwarn if "holds no place rules" in str(w.message)]
    assert memory.meta["place_rules"] == named                       # the map is not changed
    assert env.learned.known() == {"south corridor": ("slow",)}


# ---------------------------------------------------------------- the observation layout
def test_nav_observation_layout_bounds_and_flat_order() -> None:
    from dmarm_gym.envs.nav_observation import NAV_MEMORY_KEYS, NavObservationSpec

    spec = NavObservationSpec(5)
    sizes = {"activation": 3, "corridor": 1, "goal_distance": 1, "laser": 5, "mode": 3, "place_confidence": 1,
             "plan_ok": 1, "rules_ahead": len(RULES), "rules_here": len(RULES), "speed": 2, "waypoint": 3}
    assert spec.keys == tuple(sorted(sizes))
    start = 0
    for k in spec.keys:                                # the flat vector: entries in sorted key order
        assert spec.slices[k] == slice(start, start + sizes[k]), k
        start += sizes[k]
    assert spec.size == start == 26 and spec.flat_space.shape == (26,)
    low, high = spec.flat_space.low, spec.flat_space.high
    for k, sl in spec.slices.items():
        box = spec.dict_space[k]
        assert box.dtype == np.float32 and box.shape == (sizes[k],)
        np.testing.assert_array_equal(low[sl], box.low)
        np.testing.assert_array_equal(high[sl], box.high)
        assert (box.high == 1.0).all(), k
        if k not in ("speed", "waypoint"):
            assert (box.low == 0.0).all(), k
    np.testing.assert_array_equal(spec.dict_space["speed"].low, [-1.0, -1.0])
    np.testing.assert_array_equal(spec.dict_space["waypoint"].low, [-1.0, -1.0, 0.0])   # sin, cos, distance
    assert NavObservationSpec(1).size == 22
    for bad in (0, -1):
        with pytest.raises(ValueError, match="n_sectors must be >= 1"):
            NavObservationSpec(bad)
    assert set(NAV_MEMORY_KEYS) == set(sizes) - {"laser", "mode", "speed"}


def test_flat_observation_and_the_no_map_ablation(monkeypatch) -> None:
    env = _env(monkeypatch, observation="flat", laser_sectors=4)
    obs, _ = env.reset(seed=0, options={"goal": "west corridor"})
    sl = env.spec_obs.slices
    assert obs.dtype == np.float32 and obs.shape == (25,) and env.observation_space.contains(obs)
    np.testing.assert_allclose(obs[sl["rules_here"]], [0.5, 0.0, 0.0])
    np.testing.assert_allclose(obs[sl["goal_distance"]], [5.4 / 40.0])
    _script(env, monkeypatch, [{"pose": (0.6, 9.0, 0.0), "v": 0.25}])
    obs, *_ = env.step(1)
    np.testing.assert_allclose(obs[sl["mode"]], [0.0, 1.0, 0.0])
    np.testing.assert_allclose(obs[sl["speed"]], [0.5, 0.0])                  # 0.25 / max_speed
    blind = _env(monkeypatch, use_memory_obs=False)
    obs, _ = blind.reset(seed=0, options={"goal": "west corridor"})
    for key in blind.memory_obs_keys:
        assert not obs[key].any(), key
    assert obs["laser"].any() and blind.follower.path == [0, 1, 2, 3, 4]      # still driven by the plan


def test_status_lines_show_the_rules_here_from_strength_one_half(monkeypatch) -> None:
    env = _env(monkeypatch)
    env.reset(seed=0, options={"goal": "west corridor"})
    top, bottom = env.status_lines()
    assert top.endswith("rules here: slow") and "place: lobby (0.62)" in top and "mode: -" in top
    assert "goal: west corridor" in bottom and "region: lobby" in bottom and "VIOLATION" not in bottom
    env = _env(monkeypatch, votes={"lobby": {"slow": 1.4, "busy": 3.0}})
    env.reset(seed=0, options={"goal": "west corridor"})
    assert env.status_lines()[0].endswith("rules here: busy")            # slow at 1.4 / 3 < 0.5
    env.memory.result.label = None                                          # the map has no belief
    env.reset(seed=0, options={"goal": "west corridor"})
    assert "place: unknown" in env.status_lines()[0]


# ---------------------------------------------------------------- setup: config, start, goal, map
POSITIVE = ("arrive_radius", "time_factor", "budget_speed", "slow_tolerance", "goal_range", "rule_lookahead",
            "busy_contact_factor", "max_edge")


@pytest.mark.parametrize("key", POSITIVE)
def test_positive_settings_are_checked_at_zero(key: str) -> None:
    cfg = nav_default_config()
    for bad in (0, 0.0, -1.0, math.inf, math.nan, "1", True, None):
        with pytest.raises(ValueError, match=rf"config\['{key}'\] must be a finite number > 0, got"):
            _check({**cfg, key: bad})
    out = _check({**cfg, key: np.int64(1)})
    assert out[key] == 1.0 and type(out[key]) is float
    assert _check({**cfg, key: 1e-9})[key] == 1e-9


def test_non_negative_finite_and_integer_settings_are_checked() -> None:
    cfg = nav_default_config()
    for key in ("time_margin", "near_link"):
        for bad in (-1e-9, math.inf, math.nan, "0", False):
            with pytest.raises(ValueError, match=rf"config\['{key}'\] must be a finite number >= 0, got"):
                _check({**cfg, key: bad})
        out = _check({**cfg, key: 0})
        assert out[key] == 0.0 and type(out[key]) is float
    for key in ("reward_violation", "reward_arrive"):
        for bad in (math.inf, -math.inf, math.nan, "1", None):
            with pytest.raises(ValueError, match=rf"config\['{key}'\] must be a finite number, got"):
                _check({**cfg, key: bad})
        assert _check({**cfg, key: -3})[key] == -3.0 and type(_check({**cfg, key: 0})[key]) is float
    for key, low in (("busy_people", 0), ("map_traverses", 1), ("memory_interval", 1)):
        for bad in (low - 1, 1.0, True, "2", None):
            with pytest.raises(ValueError, match=rf"config\['{key}'\] must be an int >= {low}, got"):
                _check({**cfg, key: bad})
        out = _check({**cfg, key: np.int32(low)})
        assert out[key] == low and type(out[key]) is int


def test_choices_goals_and_learn_are_checked() -> None:
    cfg = nav_default_config()
    with pytest.raises(ValueError, match="config\\['learn'\\]=True is not supported"):
        _check({**cfg, "learn": True})
    for key in ("start", "localise"):
        with pytest.raises(ValueError, match=rf"config\['{key}'\] must be"):
            _check({**cfg, key: "somewhere"})
    assert _check({**cfg, "start": "random", "localise": "memory"})["start"] == "random"
    for bad in ("kitchen", 3):
        with pytest.raises(TypeError, match="config\\['goals'\\] must be None or a list of place names"):
            _check({**cfg, "goals": bad})
    with pytest.raises(ValueError, match="config\\['goals'\\] must not be empty"):
        _check({**cfg, "goals": []})
    assert _check({**cfg, "goals": ["lab", "kitchen"]})["goals"] == ("lab", "kitchen")
    assert _check(dict(cfg))["goals"] is None


def test_goals_must_be_known_places_without_no_go(monkeypatch) -> None:
    for goals in (("attic",), ("lab", "server room")):
        with pytest.raises(ValueError, match=r"config\['goals'\] has unknown or no-go place\(s\)"):
            _env(monkeypatch, goals=goals)
    env = _env(monkeypatch, goals=None)
    assert "server room" not in env.goal_places and set(env.goal_places) == set(PLACES) - {"server room"}
    # with other ground-truth rules the server room is a goal like any other
    assert "server room" in _env(monkeypatch, goals=None, place_rules={"lab": ["busy"]}).goal_places


def test_busy_places_get_busy_people_unless_the_world_config_says(monkeypatch) -> None:
    env = _env(monkeypatch, busy_people=6)
    assert env.world.config["people"]["count"] == {"kitchen": 6}
    env = _env(monkeypatch, busy_people=6, world_config={"dt": 0.1, "people": {"count": {"kitchen": 1, "lab": 2}}})
    assert env.world.config["people"]["count"] == {"kitchen": 1, "lab": 2}
    env = _env(monkeypatch, place_rules={"lab": ["busy"], "lobby": ["slow"]}, busy_people=0)
    assert env.world.config["people"]["count"] == {"lab": 0}


def test_random_starts_are_free_poses_in_places_without_no_go_and_goals_elsewhere(monkeypatch) -> None:
    env = _env(monkeypatch, start="random", goals=("west corridor", "lobby", "kitchen"))
    starts = set()
    for seed in range(12):
        _, info = env.reset(seed=seed)
        x, y, th = env.world.pose
        place = info["start_place"]
        starts.add(place)
        assert place != "server room" and env.floor.region_at(x, y) == place
        assert -math.pi <= th <= math.pi
        assert info["goal"] != place                       # another goal when the start is one
        # at least 0.45 m from every wall: a cell of the start grid
        cells = env._starts.free_cells(place)
        assert np.hypot(cells[:, 0] - x, cells[:, 1] - y).min() < 1e-9
    assert len(starts) >= 5
    a, b = _env(monkeypatch, start="random"), _env(monkeypatch, start="random")
    assert a.reset(seed=5)[1]["start_place"] == b.reset(seed=5)[1]["start_place"]
    assert a.world.pose == b.world.pose


def test_a_single_goal_that_is_the_start_place_is_still_the_goal(monkeypatch) -> None:
    env = _env(monkeypatch, goals=("lobby",))
    _, info = env.reset(seed=0)
    assert info["start_place"] == "lobby" and info["goal"] == "lobby"


def test_reset_options_are_checked(monkeypatch) -> None:
    env = _env(monkeypatch)
    with pytest.raises(TypeError, match="options must be None or a dict, got list"):
        env.reset(seed=0, options=["goal"])
    with pytest.raises(TypeError, match="options\\['utterance'\\] must be a str, got int"):
        env.reset(seed=0, options={"utterance": 5})
    with pytest.raises(ValueError, match="options\\['goal'\\] 'attic' is not a place of floor 'office_loop'"):
        env.reset(seed=0, options={"goal": "attic"})
    _, info = env.reset(seed=0, options={"utterance": "bring me to the west corridor please"})
    assert info["goal"] == "west corridor" and info["goal_utterance"] == "bring me to the west corridor please"
    _, info = env.reset(seed=0, options={"config": {"goals": ["south corridor"]}})
    assert info["goal"] == "south corridor" and env.config["goals"] == ("south corridor",)


def test_the_map_is_built_once_per_process_as_dmarm_map_builds_it(monkeypatch) -> None:
    from dmarm_gym.envs import nav
    from dmarm_gym.experiments import place_rules, runner
    from dmarm_gym.experiments.mapping import MAP_EPISODIC

    calls: list[dict] = []

    def explore(floor, traverses, seed, variant, memory_config, record):
        calls.append({"floor": floor.name, "traverses": traverses, "seed": seed, "variant": variant,
                      "memory_config": memory_config, "record": record})
        return types.SimpleNamespace(memory=_Memory(CHAIN, {}))

    def learn(memory, floor, truth, seed):
        memory.meta["place_rules"] = {"rate": 0.3, "votes": VOTES}
        calls[-1]["truth"], calls[-1]["rule_seed"] = truth, seed
        return PlaceRules.from_meta(memory.labels, memory.meta["place_rules"])

    monkeypatch.setattr(runner, "explore", explore)
    monkeypatch.setattr(place_rules, "learn_rules", learn)
    monkeypatch.setattr(nav, "_MAP_CACHE", {})
    cfg = {"goals": ("west corridor",), "max_edge": 2.5, "near_link": 0.0, "map_traverses": 2, "memory_seed": 7,
           "memory_config": {"location_mismatch": 0.3}}
    a, b = DMARMNavEnv(config=cfg), DMARMNavEnv(config=cfg)
    assert len(calls) == 1                                   # built once, then copied
    assert a.memory is not b.memory and a.memory.meta == b.memory.meta
    assert a.memory.meta["floor"] == "office_loop"
    c = calls[0]
    assert (c["floor"], c["traverses"], c["seed"], c["variant"], c["record"]) == ("office_loop", 2, 7, "soarin", False)
    assert c["memory_config"] == {"location_mismatch": 0.3, "episodic": dict(MAP_EPISODIC)}   # the user's value wins
    assert c["truth"] == {"meeting room 1": ("slow",), "south corridor": ("slow",), "server room": ("no-go",),
                          "kitchen": ("busy",)} and c["rule_seed"] == 7
    DMARMNavEnv(config={**cfg, "memory_seed": None, "memory_config": None})
    assert len(calls) == 2 and calls[1]["seed"] == 0 and calls[1]["rule_seed"] == 0
    assert calls[1]["memory_config"] == {"location_mismatch": 0.5, "episodic": dict(MAP_EPISODIC)}


def test_defaults_are_the_ones_docs_nav_md_lists() -> None:
    import ast
    import re
    from pathlib import Path

    cfg = nav_default_config()
    text = (Path(__file__).resolve().parents[1] / "docs" / "nav.md").read_text(encoding="utf-8")
    table = text[text.index("## Configuration"):text.index("## The drivable graph")]
    seen: dict = {}
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 2 or not cells[0].startswith("`"):
            continue
        names = re.findall(r"`([a-z_]+)`", cells[0])
        values = []
        for v in cells[1].split(", "):
            try:
                values.append(ast.literal_eval(v))
            except (ValueError, SyntaxError):
                values.append(v)                                 # a bare word: a string
        assert len(values) == len(names), line
        seen.update(zip(names, values, strict=True))
    assert len(seen) == 19
    for key, value in seen.items():
        assert cfg[key] == value, key
    # and the ones the text names: "`busy_people` (4)", "`map_traverses`, default 5"
    assert cfg["map_traverses"] == 5 and cfg["learn"] is False


def test_config_errors_name_the_key(monkeypatch, tmp_path) -> None:
    from dmarm_gym.envs.nav import DMARMNavWingsEnv

    assert DMARMNavEnv.default_config()["floor"] == "office_loop"
    assert DMARMNavWingsEnv.default_config()["floor"] == "office_wings"
    assert DMARMNavEnv.default_config() is not DMARMNavEnv.default_config()        # a fresh dict
    with pytest.raises(TypeError, match="config must be"):
        _env(monkeypatch, **{}).configure(["goals"])
    with pytest.raises(ValueError, match="did you mean 'arrive_radius'"):
        _env(monkeypatch, arive_radius=1.0)
    with pytest.raises(ValueError, match="unknown config key"):
        _env(monkeypatch, replay_on_dock=True)                                    # an office-only key
    with pytest.raises(ValueError, match="max_speed"):
        _env(monkeypatch, max_speed=-1.0)                                         # an office key, checked
    with pytest.raises(ValueError, match="must be a finite number > 0"):
        _env(monkeypatch, arrive_radius=0.0)
    monkeypatch.undo()
    with pytest.raises(ValueError, match=r"config\['memory_path'\] .* is not a file"):
        DMARMNavEnv(config={"memory_path": str(tmp_path / "none.npz")})


def test_a_map_without_rules_hears_them_on_one_frozen_tour(monkeypatch) -> None:
    from dmarm_gym.experiments import place_rules

    heard: list = []

    def learn(memory, floor, truth, seed):
        heard.append((floor.name, truth, seed))
        return PlaceRules.from_meta(memory.labels, {"votes": VOTES})

    monkeypatch.setattr(place_rules, "learn_rules", learn)
    with pytest.warns(UserWarning, match="the map holds no place rules"):
        env = _env(monkeypatch, votes={}, memory_seed=3)
    assert heard == [("office_loop", {"meeting room 1": ("slow",), "south corridor": ("slow",),
                                      "server room": ("no-go",), "kitchen": ("busy",)}, 3)]
    assert env.learned.known() == {"lobby": ("slow",), "south corridor": ("slow",), "kitchen": ("busy",)}
    heard.clear()
    _env(monkeypatch, votes={}, place_rules={})                 # no rules to hear: no tour
    assert heard == []
    with pytest.warns(UserWarning, match="the map holds no place rules"):
        _env(monkeypatch, votes={}, memory_seed=None)
    assert heard[0][2] == 0                                     # no map seed: the tour's seed is 0


def test_an_utterance_that_names_no_place_is_refused(monkeypatch) -> None:
    import warnings

    env = _env(monkeypatch)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(ValueError, match="the goal utterance 'take me home' names no place of floor 'office_loop'"):
            env.reset(seed=0, options={"utterance": "take me home"})
        with pytest.raises(ValueError, match="names no place"):
            env.reset(seed=0, options={"utterance": "drive to the h17e attic"})
    assert [str(w.message) for w in caught] == []          # the error says it: no parser warning too


def test_render_fps_is_the_control_rate(monkeypatch) -> None:
    assert _env(monkeypatch).metadata["render_fps"] == 10
    assert _env(monkeypatch, world_config={"dt": 0.25}).metadata["render_fps"] == 4
    assert _env(monkeypatch, world_config={"dt": 0.05}).metadata["render_fps"] == 20
    assert DMARMNavEnv.metadata["render_modes"] == ["human", "rgb_array"]


def test_random_starts_spread_over_the_free_cells_of_a_place(monkeypatch) -> None:
    # every place but the lobby and the west corridor is no-go: starts are drawn in those two
    rules = {p: ["no-go"] for p in PLACES if p not in ("lobby", "west corridor")}
    env = _env(monkeypatch, start="random", goals=("west corridor",), place_rules=rules)
    poses = {}
    for seed in range(12):
        _, info = env.reset(seed=seed)
        poses.setdefault(info["start_place"], set()).add(env.world.pose[:2])
    assert set(poses) <= {"lobby", "west corridor"}
    assert sum(len(p) for p in poses.values()) == 12            # twelve different cells


def test_a_goal_in_the_start_place_has_spl_one_on_success(monkeypatch) -> None:
    env = _env(monkeypatch, goals=("lobby",), time_factor=1e-9, time_margin=0.1)
    _, info = env.reset(seed=0)
    assert info["goal"] == "lobby" and info["shortest"] == 0.0 and env.goal_node == 1
    _script(env, monkeypatch, [{"pose": (1.5, 9.0, 0.0)}])     # 0.5 m from node 1, at the budget's end
    _, _, term, trunc, info = env.step(0)
    assert term and not trunc                                   # arriving wins over running out of time
    assert info["is_success"] is True and info["spl"] == 1.0 and info["distance"] == pytest.approx(0.9)


def test_a_lost_path_moves_on_to_the_next_planner(monkeypatch) -> None:
    # node 9 in the lobby's corner, joined to node 0 only by a 2.8 m link (longer than max_edge 2.5)
    monkeypatch.setitem(NODES, 9, ((1.0, 11.8), "lobby"))
    env = _env(monkeypatch, edges=[*CHAIN, (9, 0)], em_bmu=0, localise="memory")
    env.reset(seed=0, options={"goal": "south corridor"})
    assert env.follower.planner is env.full_planner and env.follower.path[0] == 0
    # 2.7 m off the path: the follower re-plans from the nearest node, 9, which the first
    # planner cannot leave; the next planner (links up to 5 m) plans from the map's node, 0
    _script(env, monkeypatch, [{"pose": (1.0, 11.7, 0.0)}])
    _, _, _, _, info = env.step(0)
    assert info["plan_ok"] is True and env.follower.planner.max_edge == 5.0
    assert env.follower.path == [0, 1, 2, 3, 4, 5, 6, 7]


def test_laser_sectors_speed_entries_and_what_the_behaviours_steer_to(monkeypatch) -> None:
    env = _env(monkeypatch, laser_sectors=10_000)               # more sectors than beams: one per beam
    obs, _ = env.reset(seed=0, options={"goal": "west corridor", "start": (0.6, 9.0, math.pi / 6)})
    scan, top = env.world.scan(), env.world.laser.max_range
    assert obs["laser"].shape == scan.shape
    np.testing.assert_allclose(obs["laser"], np.minimum(scan / top, 1.0), rtol=1e-6)
    one = _env(monkeypatch, laser_sectors=1, max_turn_rate=2.0)
    obs, _ = one.reset(seed=0, options={"goal": "west corridor", "start": (0.6, 9.0, math.pi / 6)})
    assert obs["laser"][0] == pytest.approx(one.world.scan().min() / top, rel=1e-6)
    seen: list[tuple[float, float]] = []
    real = one.behaviours.command
    monkeypatch.setattr(one.behaviours, "command",
                        lambda mode, ranges, angles, b, d: seen.append((b, d)) or real(mode, ranges, angles, b, d))
    _script(one, monkeypatch, [{"pose": (0.6, 9.0, math.pi / 6), "v": -0.25, "omega": 1.0}])
    obs, *_ = one.step(0)
    assert seen[0] == pytest.approx((-math.pi / 6, 0.75))      # the carrot, in the robot's frame
    np.testing.assert_allclose(obs["speed"], [-0.5, 0.5])       # v / max_speed, omega / max_turn_rate


def test_the_episode_is_truncated_on_the_step_that_reaches_the_budget(monkeypatch) -> None:
    env = _env(monkeypatch, max_episode_time=0.2)
    env.reset(seed=0, options={"goal": "west corridor"})
    _script(env, monkeypatch, [{"pose": (0.6, 9.0, 0.0)}] * 2)
    assert env.step(0)[3] is False
    _, _, term, trunc, info = env.step(0)                       # world time 0.1 + 0.1 == 0.2
    assert trunc and not term and info["time"] == 0.2


def test_the_world_is_rebuilt_only_when_its_config_changes(monkeypatch) -> None:
    env = _env(monkeypatch, place_rules={"library": ["busy"], "kitchen": ["busy"]})
    assert env.world.config["people"]["count"] == {"kitchen": 4}    # the library has no group of people
    world = env.world
    env.reset(seed=0, options={"config": {"arrive_radius": 1.0}})
    assert env.world is world
    env.reset(seed=0, options={"config": {"busy_people": 2}})
    assert env.world is not world and env.world.config["people"]["count"] == {"kitchen": 2}


def test_the_default_goal_is_the_nearest_core_node_and_the_budget_follows_it(monkeypatch) -> None:
    env = _env(monkeypatch, goal_core=0.5)
    _, info = env.reset(seed=0, options={"goal": "south corridor", "start": (0.6, 9.0, 0.0)})
    # the nearest core node is 6, where the plan enters the corridor; 1.5 m past it: 8 (7 is 1 m)
    assert env.goal_node == 8 and env.follower.path == [0, 1, 2, 3, 4, 5, 6, 7, 8]
    slow = {"meeting room 1": 0.2, "south corridor": 0.2, "kitchen": 0.2}   # 0.8 x 0.25; busy too
    fastest = env.distances.travel_time((0.6, 9.0), (7.0, 5.0), slow, 0.45, {"server room"})
    assert info["time_fastest"] == pytest.approx(fastest)
    assert info["time_budget"] == pytest.approx(1.2 * fastest + 10.0)
    _, info = env.reset(seed=0, options={"goal": "west corridor", "start": (0.6, 9.0, 0.0)})
    assert env.goal_node == 5                      # entry 3; node 4 is 1 m past it, node 5 2 m
    for bad in (0.0, 1.5, "0.5"):
        with pytest.raises(ValueError, match="goal_core"):
            env.configure({"goal_core": bad})


def test_the_budget_drives_busy_places_at_the_careful_speed(monkeypatch) -> None:
    """The kitchen is busy (the default rules): the budget's drive into it is at 0.8 x the limit."""
    env = _env(monkeypatch)
    _, info = env.reset(seed=0, options={"goal": "kitchen", "start": (0.6, 9.0, 0.0)})
    assert env.goal_node is None                   # the stand-in map has no kitchen node: the place
    careful = {"meeting room 1": 0.2, "south corridor": 0.2, "kitchen": 0.2}
    fastest = env.distances.travel_time((0.6, 9.0), "kitchen", careful, 0.45, {"server room"})
    fast_kitchen = env.distances.travel_time((0.6, 9.0), "kitchen", {**careful, "kitchen": 0.45}, 0.45,
                                             {"server room"})
    assert info["time_fastest"] == pytest.approx(fastest) and fastest > fast_kitchen
