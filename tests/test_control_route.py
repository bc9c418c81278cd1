"""Route follower and behaviours in the simulated office (dmarm_gym.world)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.control import (
    PAPER_RULES,
    Behaviours,
    Mode,
    RouteFollower,
    paper_switch,
    run_traverse,
)
from dmarm_gym.world import World

QUIET = {"people": {"count": {"study": 0, "corridor": 0, "rest": 0}}}


def _drive(world, follower, beh, mode_for, until, max_time):
    """Step with ``mode_for(world)`` until ``until(world)`` or ``max_time``; yield each step."""
    angles = world.laser.angles
    while world.time < max_time and not until(world) and not follower.update():
        mode = mode_for(world)
        v, w = beh.command(mode, world.scan(), angles, *follower.goal())
        info = world.step(v, w)
        yield mode, info


def test_paper_rules_as_data():
    assert PAPER_RULES["study area"] == (Mode.AVOID,)
    assert set(PAPER_RULES["corridor"]) == {Mode.WALL, Mode.FAST}
    assert PAPER_RULES["rest area"] == (Mode.AVOID,)
    with pytest.raises(TypeError):
        PAPER_RULES["corridor"] = (Mode.AVOID,)   # read-only


def test_follower_goal_progress_and_validation():
    world = World("office", config=QUIET, seed=0)
    f = RouteFollower(world)
    x, y, th = world.pose
    gx, gy = world.floor.route[0]
    b, d = f.goal()
    assert d == pytest.approx(math.hypot(gx - x, gy - y))
    assert b == pytest.approx(math.remainder(math.atan2(gy - y, gx - x) - th, 2 * math.pi))
    assert f.progress == 0.0 and not f.update()
    seen = [f.progress]
    for _ in _drive(world, f, Behaviours(), lambda w: Mode.AVOID, lambda w: w.pose[0] > 6.0, 60):
        seen.append(f.progress)
    assert f.index >= 2 and 5.0 < seen[-1] < 7.0
    assert 0 < f.progress_fraction < 0.2
    assert np.all(np.diff(seen) > -0.05)          # progress only grows (up to wobble)
    for kw in ({"reach_radius": 0.0}, {"dock_radius": -1.0}, {"dock_heading_tol": math.nan}):
        with pytest.raises(ValueError):
            RouteFollower(world, **kw)


def test_wall_following_holds_its_band_along_the_corridor():
    """WALL mode in the corridor keeps the robot 0.5 m (reference) from a wall, +-0.2 m."""
    for seed in (0, 1):
        world = World("office", config=QUIET, seed=seed)
        f = RouteFollower(world)
        beh = Behaviours(wall_side="nearest", wall_distance=0.5)
        dist = []
        mode_for = lambda w: Mode.WALL if w.region == "corridor" else Mode.AVOID  # noqa: E731
        for mode, _ in _drive(world, f, beh, mode_for, lambda w: w.pose[0] > 31.0, 200):
            x, y, _ = world.pose
            if mode == Mode.WALL and x > 10.0:     # after the entry turn
                dist.append(min(y - 3.0, 5.0 - y))   # corridor walls at y = 3 and y = 5
        dist = np.array(dist)
        assert len(dist) > 300                       # > 30 s of wall following, 21 m
        assert dist.min() >= 0.3 and dist.max() <= 0.7, (dist.min(), dist.max())
        assert abs(dist.mean() - 0.5) < 0.1


def _study_collisions(mode: Mode, seeds, **people) -> list[int]:
    """Contacts per seed on the outbound study-area leg (dock to x = 7.9 m), 6 people."""
    out = []
    for seed in seeds:
        cfg = {"people": {"count": {"study": 6, "corridor": 0, "rest": 0}, **people}}
        world = World("office", config=cfg, seed=seed)
        f = RouteFollower(world)
        n = 0
        for _, info in _drive(world, f, Behaviours(), lambda w, m=mode: m,
                              lambda w: w.pose[0] > 7.9, 120):
            n += sum(info.collisions.values())
        out.append(n)
    return out


def test_avoid_collides_less_than_fast_in_the_study_area():
    """With the world's default people (who stop for a robot they see ahead, 0.5 m), the
    careful AVOID mode is hit less than FAST on the same seeds."""
    seeds = range(10)
    avoid, fast = _study_collisions(Mode.AVOID, seeds), _study_collisions(Mode.FAST, seeds)
    assert sum(avoid) < sum(fast), (avoid, fast)


def test_run_traverse_reports_consistent_numbers_and_is_deterministic():
    res = [run_traverse(World("office", seed=3), paper_switch, max_time=30.0) for _ in range(2)]
    r = res[0]
    assert not r.success and r.time == pytest.approx(30.0) and r.steps == 300
    assert sum(r.mode_shares.values()) == pytest.approx(1.0)
    assert r.mode_shares["AVOID"] == 1.0               # 30 s never leave the study area
    assert 3.0 < r.path_length < 15.0 and 0 < r.progress <= r.path_length + 0.5
    assert set(r.collisions) == {"wall", "furniture", "person"}
    assert (r.time, r.path_length, r.collisions, r.modes) == (
        res[1].time, res[1].path_length, res[1].collisions, res[1].modes)
    with pytest.raises(ValueError, match="max_time"):
        run_traverse(World("office", seed=0), paper_switch, max_time=-1.0)
