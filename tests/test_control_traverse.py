"""The fuzzy route follower with the paper's region rules completes traverses of the office."""

from __future__ import annotations

import numpy as np

from dmarm_gym.control import RouteFollower, paper_switch, run_traverse
from dmarm_gym.world import World

#: Time limit: the route (73.7 m on "office") at 0.2 m/s, AVOID's cruising speed; a
#: traverse that needs longer has been stuck somewhere (observed: 218-245 s, limit 369 s).
LIMIT_SPEED = 0.2


def test_paper_switching_completes_at_least_9_of_10_traverses():
    results = []
    for seed in range(10):
        world = World("office", seed=seed)
        limit = RouteFollower(world).length / LIMIT_SPEED
        results.append(run_traverse(world, paper_switch, max_time=limit))
        if results[-1].success:
            x, y, th = world.pose
            dx, dy, dth = world.floor.dock
            assert np.hypot(x - dx, y - dy) <= 0.35 + 1e-9
            assert abs(np.remainder(th - dth + np.pi, 2 * np.pi) - np.pi) <= 0.35 + 1e-9
    length = RouteFollower(World("office", seed=0)).length
    ok = [r.success for r in results]
    assert sum(ok) >= 9, [(r.success, round(r.time), r.progress) for r in results]
    for r in results:
        assert r.mode_shares["AVOID"] > 0.3 and r.mode_shares["FAST"] > 0.2   # corridor is fast
        assert r.path_length > 0.95 * length or not r.success
