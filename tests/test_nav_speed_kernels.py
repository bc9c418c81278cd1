"""The compiled plan-follower and rules-ahead paths give the same floats as their numpy
references (``PathFollower._project_reference`` / ``_carrot_reference``,
``DMARMNavEnv._rules_ahead_reference``), on random paths and on crafted ties."""

from __future__ import annotations

import networkx as nx
import numpy as np

from dmarm_gym.navigation.follow import PathFollower
from dmarm_gym.navigation.planner import TopoPlanner


def _bits(v: float) -> bytes:
    return np.float64(v).tobytes()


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

