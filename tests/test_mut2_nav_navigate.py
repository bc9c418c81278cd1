"""``navigate_to`` on a scripted point robot and a hand-made map (no simulator, no learned map).

The robot of :class:`_World` turns exactly to the commanded bearing and drives 0.05 m per
0.1 s step (the fake behaviours command 0.5 m/s towards the carrot), so every distance, step
count and mode below follows by hand from the map's geometry.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest

import dmarm_gym.control as control
from dmarm_gym.navigation.navigate import label_evidence, navigate_to


class _World:
    def __init__(self, x: float = 0.0, y: float = 0.0, th: float = 0.0, person_every: int = 0) -> None:
        self.pose = (x, y, th)
        self.time = 0.0
        self.config = {"dt": 0.1}
        self.laser = SimpleNamespace(angles=np.linspace(-1.0, 1.0, 5))
        self.person_every = person_every
        self.n = 0

    def scan(self) -> np.ndarray:
        return np.full(5, 4.0)

    def features(self) -> np.ndarray:
        return np.zeros(3)

    @property
    def region(self) -> str:
        return "lab" if self.pose[0] > 1.5 else "corridor"

    def step(self, v: float, omega: float):
        x, y, th = self.pose
        th += omega * 0.1
        self.pose = (x + v * 0.1 * math.cos(th), y + v * 0.1 * math.sin(th), th)
        self.time += 0.1
        self.n += 1
        hit = int(self.person_every > 0 and self.n % self.person_every == 0)
        return SimpleNamespace(collisions={"person": hit, "door": 2 * hit})


class _Behaviours:
    calls: list[tuple[int, float, float]] = []

    def command(self, mode, ranges, angles, bearing, dist):
        _Behaviours.calls.append((int(mode), float(bearing), float(dist)))
        return 0.5, bearing / 0.1


@pytest.fixture(autouse=True)
def fake_behaviours(monkeypatch):
    _Behaviours.calls = []
    monkeypatch.setattr(control, "Behaviours", _Behaviours)


def _graph(xs, labels, extra=()) -> nx.Graph:
    g = nx.Graph()
    for i, (x, lab) in enumerate(zip(xs, labels, strict=True)):
        g.add_node(i, pos=(float(x), 0.0), label=lab)
    for i in range(len(xs) - 1):
        g.add_edge(i, i + 1, weight=float(xs[i + 1] - xs[i]))
    for a, b, w in extra:
        g.add_edge(a, b, weight=w)
    return g


class _Memory:
    def __init__(self, graph: nx.Graph, bmu=None) -> None:
        self.graph = graph
        self.bmu = bmu
        self.steps = []
        self.reads = []

    def to_networkx(self) -> nx.Graph:
        self.reads.append(len(self.steps))      # how many memory steps came before this read
        return self.graph

    def step(self, x, pose=None, learn=False):
        self.steps.append(learn)
        return SimpleNamespace(em_bmu=self.bmu, label="corridor", confidence=0.5)


LINE = ([0, 1, 2, 3, 4], ["corridor", "corridor", "lab", "lab", "dock"])


def test_drives_along_the_path_and_arrives_within_the_radius() -> None:
    world = _World(person_every=10)
    mem = _Memory(_graph(*LINE))
    res = navigate_to(world, mem, "dock", goal="nearest", arrive_radius=0.72, modes={"lab": 1},
                      max_edge=None, link_radius=None)
    # 0.05 m a step along x: the goal node (4, 0) is within 0.72 m after 66 steps (x = 3.3)
    assert res["arrived"] is True and res["reason"] == "arrived"
    assert res["steps"] == 66 and res["time"] == pytest.approx(6.6)
    assert res["distance"] == pytest.approx(3.3) and res["final_pose"] == pytest.approx((3.3, 0.0, 0.0))
    assert res["path_nodes"] == [0, 1, 2, 3, 4] and res["goal_node"] == 4 and res["region"] == "lab"
    assert res["collisions"] == {"wall": 0, "furniture": 0, "person": 6, "door": 12}
    assert mem.steps == []                         # pose localisation on a frozen map: no memory step
    modes = [m for m, _, _ in _Behaviours.calls]
    assert len(modes) == 66
    # nearest node 0 or 1 (corridor: fast, mode 2) while x < 1.5, then 2 or 3 (lab: mode 1, as told)
    assert set(modes[:29]) == {2} and set(modes[31:]) == {1}
    bearing, dist = _Behaviours.calls[0][1:]
    assert bearing == pytest.approx(0.0) and dist == pytest.approx(0.75)   # the carrot, 0.75 m ahead


def test_places_it_does_not_name_are_avoided_slowly_and_time_runs_out() -> None:
    world = _World()
    res = navigate_to(world, _Memory(_graph(*LINE)), "dock", max_time=1.0, goal="nearest", lookahead=0.5,
                      max_edge=None)
    assert res["arrived"] is False and res["reason"] == "timeout"
    assert res["steps"] == 10 and res["time"] == pytest.approx(1.0) and res["distance"] == pytest.approx(0.5)
    assert res["collisions"] == {"wall": 0, "furniture": 0, "person": 0, "door": 0}
    assert [m for m, _, _ in _Behaviours.calls] == [2] * 10
    assert _Behaviours.calls[0][2] == pytest.approx(0.5)
    world = _World(x=2.0)
    navigate_to(world, _Memory(_graph(*LINE)), "dock", max_time=0.3, goal="nearest", max_edge=None)
    assert [m for m, _, _ in _Behaviours.calls[10:]] == [0, 0, 0]   # "lab" not in modes: avoid


def test_a_robot_at_the_goal_has_arrived_at_once() -> None:
    res = navigate_to(_World(x=3.5), _Memory(_graph(*LINE)), "dock", goal="nearest", max_edge=None)
    assert res["arrived"] and res["steps"] == 0 and res["time"] == 0.0 and res["distance"] == 0.0
    assert res["goal_node"] == 4 and res["path_nodes"] == [3, 4] and _Behaviours.calls == []


def test_unreachable_places_and_maps_without_locations() -> None:
    g = _graph(*LINE)
    g.remove_edge(3, 4)
    res = navigate_to(_World(), _Memory(g), "dock", goal="nearest")
    assert res["arrived"] is False and res["reason"] == "unreachable"
    assert res["path_nodes"] == [] and res["goal_node"] is None and res["steps"] == 0
    h = nx.Graph()
    h.add_node(0, label="dock")
    res = navigate_to(_World(), _Memory(h), "dock")
    assert res["reason"] == "unreachable" and res["time"] == 0.0


def test_a_gap_is_bridged_by_edges_twice_the_bound_before_any_edge() -> None:
    # chain 0-1-2-3 with a 1.5 m gap (3.5 m in all) and a 2.9 m shortcut 0-3: with max_edge 1
    # there is no path, with edges up to 2 m the chain, only with any edge the shortcut
    g = _graph([0.0, 1.0, 2.5, 3.5], ["corridor", "corridor", "lab", "dock"], extra=[(0, 3, 2.9)])
    res = navigate_to(_World(), _Memory(g), "dock", goal="nearest", max_edge=1.0, power=1.0, max_time=0.2)
    assert res["path_nodes"] == [0, 1, 2, 3]
    res = navigate_to(_World(), _Memory(g), "dock", goal="nearest", max_edge=None, power=1.0, max_time=0.2)
    assert res["path_nodes"] == [0, 3]
    # the default power 2 prefers the chain (1 + 2.25 + 1 < 2.9 ** 2) even with any edge
    res = navigate_to(_World(), _Memory(g), "dock", goal="nearest", max_edge=None, max_time=0.2)
    assert res["path_nodes"] == [0, 1, 2, 3]


def test_goal_centre_and_inside_pick_the_place_node() -> None:
    xs, labels = [0, 1, 2, 3, 4, 5, 6], ["corridor", "lab", "lab", "lab", "lab", "lab", "corridor"]
    common = {"max_time": 0.1, "max_edge": None, "link_radius": None}
    assert navigate_to(_World(), _Memory(_graph(xs, labels)), "lab", goal="nearest", **common)["goal_node"] == 1
    # medoid of x = 1..5: 3
    assert navigate_to(_World(), _Memory(_graph(xs, labels)), "lab", goal="centre", **common)["goal_node"] == 3
    # depths 1, 2, 3, 2, 1; depth_share 0.75 of the deepest: only node 3 (depth 3 >= 2.25)
    assert navigate_to(_World(), _Memory(_graph(xs, labels)), "lab", **common)["goal_node"] == 3
    # share 0.5: nodes 2, 3, 4 (depth >= 1.5), the cheapest from node 0 is node 2
    assert navigate_to(_World(), _Memory(_graph(xs, labels)), "lab", depth_share=0.5, **common)["goal_node"] == 2


def test_memory_localisation_learning_and_the_step_callback() -> None:
    g = _graph(*LINE)
    mem = _Memory(g, bmu=2)                      # the memory says: node 2 (x = 2)
    seen = []
    res = navigate_to(_World(), mem, "dock", goal="nearest", localise="memory", max_time=0.3,
                      max_edge=None, learn=True, replan_interval=0.15, on_step=seen.append)
    assert mem.steps == [True, True, True]
    # the map is read at the start and again once 0.15 s have passed since: at t = 0.2 s
    assert mem.reads == [0, 3]
    # planned from the BMU's node 2, not the nearest node 0
    assert res["path_nodes"] == [2, 3, 4]
    assert [s["mode"] for s in seen] == [0, 0, 0]          # node 2 is "lab": avoid
    assert seen[0]["place"] == "corridor" and seen[0]["confidence"] == 0.5 and seen[0]["goal"] == "dock"
    assert seen[0]["goal_node"] == 4 and seen[2]["distance"] == pytest.approx(0.15)
    mem = _Memory(g, bmu="elsewhere")            # a BMU not on the map: the pose's node
    res = navigate_to(_World(), mem, "dock", goal="nearest", localise="memory", max_time=0.1, max_edge=None)
    assert res["path_nodes"] == [0, 1, 2, 3, 4] and mem.steps == [False]


def test_bad_arguments_are_refused_by_name() -> None:
    mem = _Memory(_graph(*LINE))
    with pytest.raises(ValueError, match="localise must be 'pose', 'memory' or 'sequence', got 'gps'"):
        navigate_to(_World(), mem, "dock", localise="gps")
    for name in ("max_time", "arrive_radius", "lookahead"):
        for bad in (0, -1.0, math.inf, True):
            with pytest.raises(ValueError, match=f"{name} must be a finite number > 0"):
                navigate_to(_World(), mem, "dock", **{name: bad})
    with pytest.raises(ValueError, match="goal must be one of 'inside', 'centre', 'nearest', got 'far'"):
        navigate_to(_World(), mem, "dock", goal="far")
    with pytest.raises(ValueError, match=r"unknown place 'kitchen'.*'corridor', 'dock', 'lab'"):
        navigate_to(_World(), mem, "kitchen")
    with pytest.raises(TypeError, match="env_or_world must be a World or an env with a .world, got object"):
        navigate_to(object(), mem, "dock")
    env = SimpleNamespace(unwrapped=SimpleNamespace(world=_World(x=3.6)))
    assert navigate_to(env, mem, "dock", goal="nearest")["arrived"]


def test_label_evidence_needs_a_strict_majority_of_positive_votes() -> None:
    class Layer:
        ids = np.array([5, 6, 7])

        def extra(self, name):
            assert name == "votes"
            return np.array([[2.0, 1.0, 9.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])

    mem = SimpleNamespace(em=Layer(), labels=("lab", "dock"))
    # the third column is not a label: node 5 has 2 of 3 votes for "lab", node 6 1 of 1
    assert label_evidence(mem) == {5: "lab", 6: "lab"}
    assert label_evidence(SimpleNamespace(em=Layer(), labels=())) == {}
    assert label_evidence(SimpleNamespace(labels=("lab",))) == {}


def test_the_bearing_is_to_the_carrot_relative_to_the_heading() -> None:
    g = nx.Graph()
    for i in range(5):
        g.add_node(i, pos=(1.0, float(i)), label="corridor" if i < 4 else "dock")   # x = 1, y = 0 .. 4
    for i in range(4):
        g.add_edge(i, i + 1, weight=1.0)
    res = navigate_to(_World(x=1.0), _Memory(g), "dock", goal="nearest", arrive_radius=0.72, max_edge=None)
    # heading 0 (along +x), the carrot 0.75 m up at (1, 0.75): turn left by pi / 2, then straight on
    assert _Behaviours.calls[0][1] == pytest.approx(math.pi / 2)
    assert all(abs(b) < 1e-9 for _, b, _ in _Behaviours.calls[1:])
    assert res["arrived"] and res["steps"] == 66 and res["final_pose"] == pytest.approx((1.0, 3.3, math.pi / 2))
    res = navigate_to(_World(x=1.0, y=4.0, th=math.pi), _Memory(g), "corridor", goal="nearest", max_time=0.1,
                      arrive_radius=0.1, max_edge=None)
    # at (1, 4) heading -x, the carrot is down: atan2 -pi / 2 minus the heading pi, wrapped: +pi / 2
    assert res["goal_node"] == 3 and _Behaviours.calls[-1][1] == pytest.approx(math.pi / 2)
