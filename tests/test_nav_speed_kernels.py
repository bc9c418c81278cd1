"""The compiled plan-follower and rules-ahead paths give the same floats as their numpy
references (``PathFollower._project_reference`` / ``_carrot_reference``,
``DMARMNavEnv._rules_ahead_reference``), on random paths and on crafted ties."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from dmarm_gym.envs.nav import DMARMNavEnv
from dmarm_gym.envs.rules import RULES
from dmarm_gym.navigation import _kernels as K
from dmarm_gym.navigation.follow import PathFollower
from dmarm_gym.navigation.planner import TopoPlanner


def _bits(v: float) -> bytes:
    return np.float64(v).tobytes()


def test_interp_kernel_is_np_interp_bit_for_bit() -> None:
    rng = np.random.default_rng(1)
    for _ in range(300):
        n = int(rng.integers(1, 12))
        steps = np.abs(rng.normal(size=n - 1)) * (rng.random(n - 1) > 0.25)   # repeated knots too
        xp = np.concatenate([[0.0], np.cumsum(steps)])
        fp = rng.normal(size=n) * 7.0
        xs = np.concatenate([rng.uniform(-1.0, xp[-1] + 1.0, 15), xp, [xp[-1], -0.0, 0.0]])
        for x in xs:
            assert _bits(K.interp(float(x), xp, fp)) == _bits(np.interp(x, xp, fp)), (x, xp, fp)
    # a knot repeated three times: numpy takes the last of them
    xp = np.array([0.0, 1.0, 1.0, 1.0, 2.0])
    fp = np.array([0.0, 5.0, 6.0, 7.0, 9.0])
    assert K.interp(1.0, xp, fp) == np.interp(1.0, xp, fp) == 7.0
    assert math.isnan(K.interp(math.nan, xp, fp))


def _follower_on(points: np.ndarray, progress: float, window: float = 3.0) -> PathFollower:
    g = nx.Graph()
    g.add_node(0, pos=(0.0, 0.0))
    f = PathFollower(TopoPlanner(g), 0, window=window)
    f.path = [0]
    f.points = np.asarray(points, dtype=np.float64)
    seg = np.hypot(*np.diff(f.points, axis=0).T)
    f._cum = np.concatenate([[0.0], np.cumsum(seg)])
    f.progress = progress
    return f


def _same_projection(f: PathFollower, x: float, y: float) -> None:
    fast, ref = f._project(x, y), f._project_reference(x, y)
    assert [_bits(v) for v in fast] == [_bits(v) for v in ref], (fast, ref)
    assert type(fast[0]) is type(ref[0]) is float


def test_projection_kernel_matches_numpy_on_random_jittering_paths() -> None:
    rng = np.random.default_rng(2)
    for _ in range(300):
        n = int(rng.integers(2, 40))
        pts = np.cumsum(rng.normal(0.3, 0.4, size=(n, 2)), axis=0)
        dup = rng.random(n) < 0.15                     # zero-length segments
        pts[1:][dup[1:]] = pts[:-1][dup[1:]]
        f = _follower_on(pts, 0.0, window=float(rng.uniform(0.5, 4.0)))
        for _ in range(6):
            f.progress = float(rng.uniform(0.0, f._cum[-1] * 1.1))
            x, y = pts[int(rng.integers(n))] + rng.normal(0, 0.5, size=2)
            _same_projection(f, float(x), float(y))


def test_projection_kernel_matches_numpy_on_ties_and_edges() -> None:
    # the robot equidistant from two parallel legs (a U-turn): the first segment wins
    u = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]])
    for x, y in ((1.0, 0.5), (2.0, 0.5), (0.5, 0.5), (3.0, 0.5)):
        _same_projection(_follower_on(u, 0.0, window=10.0), x, y)
    # progress at the end of the path, before its start, a single segment, all points equal
    _same_projection(_follower_on(u, 5.0), 0.0, 1.0)
    _same_projection(_follower_on(u, 0.0), -1.0, -1.0)
    _same_projection(_follower_on(np.array([[0.0, 0.0], [1.0, 0.0]]), 0.4), 0.5, 0.0)
    _same_projection(_follower_on(np.zeros((3, 2)), 0.0), 0.5, 0.5)
    # on the robot's own point: distance 0 (no -0.0 mix-up)
    _same_projection(_follower_on(u, 0.0), 1.0, 0.0)
    # one point: the numpy path (as before)
    f = _follower_on(np.array([[0.3, 0.5]]), 0.0)
    assert f._project(1.0, 1.0) == f._project_reference(1.0, 1.0)


def test_carrot_from_lists_matches_the_array_version() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(1, 30))
        pts = np.cumsum(rng.normal(0.2, 0.4, size=(n, 2)), axis=0)
        f = _follower_on(pts, 0.0) if n >= 2 else _follower_on(np.vstack([pts, pts]), 0.0)
        f.lookahead = float(rng.uniform(0.2, 1.5))
        for _ in range(4):
            f.progress = float(rng.uniform(0.0, f._cum[-1] + 0.5))
            x, y = (float(v) for v in f.points[int(rng.integers(len(f.points)))] + rng.normal(0, 0.3, size=2))
            a, b = f._carrot(x, y), f._carrot_reference(x, y)
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    # a new path (replan) is picked up: the lists follow the arrays they were made from
    f = _follower_on(np.array([[0.0, 0.0], [3.0, 0.0]]), 0.0)
    assert f._carrot(0.0, 0.0).tolist() == [0.75, 0.0]
    f.points = np.array([[0.0, 0.0], [0.0, 3.0]])
    assert f._carrot(0.0, 0.0).tolist() == [0.0, 0.75]


def _grid_env(rules_of: dict[int, np.ndarray], graph: nx.Graph, lookahead: float = 2.0) -> tuple[DMARMNavEnv, PathFollower]:
    env = object.__new__(DMARMNavEnv)             # only the attributes _rules_ahead reads
    planner = TopoPlanner(graph)
    f = PathFollower(planner, max(graph.nodes))
    env.follower = f
    env.config = {"rule_lookahead": lookahead}
    env._node_rules = rules_of
    return env, f


def _grid(n: int = 6) -> nx.Graph:
    g = nx.Graph()
    for i in range(n):
        for j in range(n):
            g.add_node(i * n + j, pos=(float(i), float(j)))
    for i in range(n):
        for j in range(n):
            if i + 1 < n:
                g.add_edge(i * n + j, (i + 1) * n + j, weight=1.0)
            if j + 1 < n:
                g.add_edge(i * n + j, i * n + j + 1, weight=1.0)
    return g


def test_rules_ahead_kernel_matches_the_reference_with_nearest_node_ties() -> None:
    g = _grid()
    rng = np.random.default_rng(4)
    rules = {n: np.where(rng.random(len(RULES)) < 0.4, rng.random(len(RULES)), 0.0) for n in g.nodes}
    env, f = _grid_env(rules, g)
    checked = 0
    for start in ((0.0, 0.0), (0.5, 0.5), (2.5, 0.0), (0.3, 2.5)):   # half-way points: equidistant nodes
        assert f.replan(start)
        for progress in np.linspace(0.0, f._cum[-1] + 1.0, 23):
            f.progress = float(progress)
            fast, ref = env._rules_ahead(), env._rules_ahead_reference()
            assert fast.dtype == ref.dtype and fast.tobytes() == ref.tobytes()
            checked += int(fast.any())
    assert checked > 10                           # the rules were not all zero
    for lookahead in (0.5, 0.7, 3.3):             # another lookahead: new sample points
        env.config = {"rule_lookahead": lookahead}
        f.progress = 1.25
        assert env._rules_ahead().tobytes() == env._rules_ahead_reference().tobytes()
    f.path = None
    assert env._rules_ahead().tolist() == [0.0] * len(RULES)


def test_rules_ahead_takes_the_reference_path_on_nan_or_negative_zero() -> None:
    g = _grid(3)
    for odd in (-0.0, math.nan):
        rules = {n: np.zeros(len(RULES)) for n in g.nodes}
        rules[4] = np.array([odd] + [0.5] * (len(RULES) - 1))
        env, f = _grid_env(rules, g)
        assert f.replan((0.0, 0.0))
        assert env._rules_rows(f.planner) is None
        a, b = env._rules_ahead(), env._rules_ahead_reference()
        assert a.tobytes() == b.tobytes()
    rules = {n: np.full(len(RULES), 0.25) for n in g.nodes}
    env, f = _grid_env(rules, g)
    assert env._rules_rows(f.planner) is not None
    env._node_rules = {n: np.full(len(RULES), 0.75) for n in g.nodes}   # new rules: new rows
    assert f.replan((0.0, 0.0))
    assert env._rules_ahead().tolist() == [0.75] * len(RULES)


def _linear(px: np.ndarray, py: np.ndarray, x: float, y: float) -> int:
    return int(np.argmin((px - x) ** 2 + (py - y) ** 2))      # the first on ties


def test_grid_nearest_node_is_the_linear_search_with_ties_and_far_queries() -> None:
    from dmarm_gym.navigation.planner import _node_grid

    rng = np.random.default_rng(6)
    lattice = np.array([(i * 0.5, j * 0.5) for i in range(12) for j in range(9)], dtype=np.float64)
    sets = [
        lattice,                                              # ties at every half-step query
        np.vstack([lattice, lattice[::7]]),                   # duplicated nodes: the first wins
        rng.uniform(-20, 30, size=(500, 2)),
        np.column_stack([np.linspace(0, 50, 200), np.zeros(200)]),   # a flat map: a strip of cells
        np.vstack([rng.normal(0, 0.3, size=(300, 2)), [[80.0, -40.0]]]),   # a far outlier
    ]
    for pts in sets:
        px, py = pts[:, 0].copy(), pts[:, 1].copy()
        grid = _node_grid(px, py)
        assert grid[5] > 0                                    # a grid is made
        lo, hi = pts.min(axis=0) - 10, pts.max(axis=0) + 10
        queries = [tuple(q) for q in rng.uniform(lo, hi, size=(400, 2))]
        queries += [(float(a) + 0.25, float(b) + 0.25) for a, b in pts[:60]]   # between nodes
        queries += [(float(a), float(b)) for a, b in pts[:30]] + [(1e6, -1e6), (-0.0, 0.0)]
        for x, y in queries:
            want = _linear(px, py, x, y)
            assert K.nearest_of(px, py, *grid, x, y) == want == K.nearest_point(px, py, x, y), (x, y)
    g = _grid()                                               # below _GRID_MIN_NODES: no grid
    planner = TopoPlanner(g)
    assert planner._grid()[5] == 0 and planner.nearest_node((1.2, 2.6)) == 1 * 6 + 3
    big = TopoPlanner(_grid(10))
    assert big._grid()[5] > 0
    for x, y in rng.uniform(-2, 11, size=(200, 2)):
        assert big.nearest_node((x, y)) == _linear(big._pos_x, big._pos_y, x, y)
    px, py = lattice[:, 0].copy(), lattice[:, 1].copy()
    assert K.grid_nearest(px, py, *_node_grid(px, py), math.nan, 1.0) == -1   # the caller's linear scan


def test_plan_to_nearest_is_plan_path_with_the_planners_cost_ties_included() -> None:
    from dmarm_gym.navigation.planner import plan_path

    g = _grid(7)                                      # unit weights: many equal-cost paths
    rng = np.random.default_rng(7)
    for cost in (None, {n: float(rng.choice([1.0, 2.0, 3.0])) for n in g.nodes}):
        planner = TopoPlanner(g, node_cost=cost, link_radius=1.5)
        goals = [45, 3, 24, 48]
        for start in g.nodes:
            want = plan_path(planner.graph, start, goals, weight=planner._cost)
            assert planner.plan_to_nearest(start, goals) == want
        assert planner.plan_to_nearest(0, [0]) == [0]
    h = g.copy()
    h.add_node("island", pos=(20.0, 20.0))
    planner = TopoPlanner(h)
    assert planner.plan_to_nearest("island", [0, 5]) is None
    with pytest.raises(ValueError, match="not in the map"):
        planner.plan_to_nearest("nowhere", [0])
    with pytest.raises(ValueError, match="at least one node"):
        planner.plan_to_nearest(0, [])
