"""World benchmark: steps per second and the laser against pymunk's own ray queries.

``python -m dmarm_gym.bench world [--quick] [--json]``. Single process, 180 beams, default
config. Rates are measured in process CPU time (``time.process_time``), best of several
repeats, so other jobs on a shared machine disturb them less; the wall-clock rate of world
steps and the load average are reported beside them. Target: >= 3,000 world steps/s.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from dmarm_gym.world import LASER_FILTER, World

TARGET_STEPS_PER_S = 3000.0
"""The speed target for one world step (physics substeps + laser + behaviour)."""


def _best_rate(fn: Callable[[int], Any], n: int, repeats: int,
               clock: Callable[[], float] = time.process_time) -> float:
    """Best calls per second of ``fn(i)`` over ``repeats`` runs of ``n`` calls."""
    best = math.inf
    for _ in range(repeats):
        t0 = clock()
        for i in range(n):
            fn(i)
        best = min(best, clock() - t0)
    return n / max(best, 1e-9)


def _wander(world: World, n: int) -> list[tuple[float, float]]:
    rng = np.random.default_rng(0)
    return [(0.3, float(w)) for w in rng.uniform(-0.6, 0.6, n)]


def _poses(floor: str, n: int) -> tuple[World, list[tuple[float, float, float]]]:
    """A world and ``n`` poses visited while following the route (or wandering)."""
    world = World(floor, seed=0)
    poses = []
    try:
        from dmarm_gym.control import Behaviours, Mode, RouteFollower

        beh, fol = Behaviours(), RouteFollower(world)
        for _ in range(n):
            b, d = fol.goal()
            mode = Mode.FAST if world.region == "corridor" else Mode.AVOID
            world.step(*beh.command(mode, world.scan(), world.laser.angles, b, d))
            fol.update()
            poses.append(world.pose)
    except ImportError:  # pragma: no cover - control not available
        for v, w in _wander(world, n):
            world.step(v, w)
            poses.append(world.pose)
    return world, poses


def _bench_floor(floor: str, quick: bool) -> dict[str, Any]:
    n = 400 if quick else 3000
    repeats = 2 if quick else 5
    out: dict[str, Any] = {"floor": floor}

    # 1. world.step alone (physics substeps + people + laser + odometry), wandering.
    world = World(floor, seed=0)
    cmds = _wander(world, n)

    def run_step(i: int) -> None:
        world.step(*cmds[i])

    out["world_steps_per_s"] = _best_rate(run_step, n, repeats)
    out["world_steps_per_s_wall"] = _best_rate(run_step, n, repeats, time.perf_counter)

    # 2. world.step + Behaviours.command (+ route goal), the loop an agent runs.
    try:
        from dmarm_gym.control import Behaviours, Mode, RouteFollower
    except ImportError:  # pragma: no cover - control not available
        out["behaviour_steps_per_s"] = None
    else:
        world = World(floor, seed=0)
        beh, fol = Behaviours(), RouteFollower(world)
        angles = world.laser.angles

        def run_beh(i: int) -> None:
            b, d = fol.goal()
            mode = Mode.FAST if world.region == "corridor" else Mode.AVOID
            world.step(*beh.command(mode, world.scan(), angles, b, d))
            if fol.update():
                world.reset()
                fol.__init__(world)  # a fresh traverse

        out["behaviour_steps_per_s"] = _best_rate(run_beh, n, repeats)
        out["behaviour_us"] = 1e6 / out["behaviour_steps_per_s"] - 1e6 / out["world_steps_per_s"]

    # 3. The laser alone vs pymunk's segment_query_first, at the same route poses.
    world, poses = _poses(floor, 200 if quick else 600)
    laser, people = world.laser, world.people
    pos = world.people_positions
    rng = np.random.default_rng(0)
    k = len(poses)
    out["laser_us"] = 1e6 / _best_rate(
        lambda i: laser.cast(poses[i % k], pos, people.radius, people.texture, rng), k, repeats)
    rmax = laser.max_range
    space = world.space

    def pymunk_scan(i: int) -> None:
        x, y, th = poses[i % k]
        for a in laser.angles:
            space.segment_query_first((x, y), (x + rmax * math.cos(th + a),
                                               y + rmax * math.sin(th + a)), 0.0, LASER_FILTER)

    kp = max(20, k // 5)
    out["pymunk_180_queries_us"] = 1e6 / _best_rate(pymunk_scan, kp, repeats)
    # Same answers? (noise-free ranges, max abs difference over the sampled poses; poses
    # that now lie inside a person, who has walked there since, are skipped)
    err = 0.0
    for p in poses[:: max(1, k // 20)]:
        if len(pos) and np.any(np.hypot(*(pos - p[:2]).T) <= people.radius):
            continue
        ours, _ = laser.cast(p, pos, people.radius, people.texture)
        ref = []
        for a in laser.angles:
            q = space.segment_query_first((p[0], p[1]), (p[0] + rmax * math.cos(p[2] + a),
                                                         p[1] + rmax * math.sin(p[2] + a)),
                                          0.0, LASER_FILTER)
            ref.append(rmax if q is None else q.alpha * rmax)
        err = max(err, float(np.abs(ours - np.array(ref)).max()))
    out["laser_max_abs_diff_m"] = err

    # 4. Pieces: 4 physics substeps, features().
    world = World(floor, seed=0)
    h = world.config["dt"] / world.config["substeps"]
    sub = int(world.config["substeps"])
    out["physics_us"] = 1e6 / _best_rate(lambda i: [world.space.step(h) for _ in range(sub)],
                                         n, repeats)

    def feats(i: int) -> None:
        world._features = None  # noqa: SLF001 - time the computation, not the cache
        world.features()

    out["features_us"] = 1e6 / _best_rate(feats, n, repeats)
    out["people"] = int(world.people.n)
    return out


def run(quick: bool = False) -> dict[str, Any]:
    """Measure both bundled floors; returns the figures (see :func:`table`)."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return {
        "target_steps_per_s": TARGET_STEPS_PER_S,
        "load_average_1min": load,
        "cpus": os.cpu_count(),
        "quick": bool(quick),
        "floors": [_bench_floor(f, quick) for f in ("office", "office_b")],
    }


def table(results: dict[str, Any]) -> str:
    """A plain-text table of :func:`run`'s results."""
    target = results["target_steps_per_s"]
    lines = [
        f"load average {results['load_average_1min']:.2f} on {results['cpus']} cpus; "
        f"CPU time, best of repeats; target {target:,.0f} steps/s",
        "",
        "| floor    | people | world steps/s | (wall clock) | + behaviour steps/s | behaviour us "
        "| laser us | pymunk 180 queries us | laser vs pymunk max diff m | physics us "
        "| features us |",
        "|----------|-------:|--------------:|-------------:|--------------------:|-------------:"
        "|---------:|----------------------:|---------------------------:|-----------:"
        "|------------:|",
    ]
    for r in results["floors"]:
        beh = r.get("behaviour_steps_per_s")
        beh_s = "not measured" if beh is None else f"{beh:,.0f}{'' if beh >= target else ' (!)'}"
        beh_us = "-" if beh is None else f"{r['behaviour_us']:.0f}"
        ws = r["world_steps_per_s"]
        lines.append(
            f"| {r['floor']:<8} | {r['people']:>6} | {ws:>10,.0f}{'' if ws >= target else ' (!)':>3} "
            f"| {r['world_steps_per_s_wall']:>12,.0f} | {beh_s:>19} | {beh_us:>12} | {r['laser_us']:>8.0f} "
            f"| {r['pymunk_180_queries_us']:>21.0f} | {r['laser_max_abs_diff_m']:>26.1e} "
            f"| {r['physics_us']:>10.0f} | {r['features_us']:>11.0f} |")
    lines.append("")
    lines.append("(!) marks a figure below the target. world = physics substeps + people + laser + odometry; "
                 "behaviour = Behaviours.command + RouteFollower goal.")
    return "\n".join(lines)
