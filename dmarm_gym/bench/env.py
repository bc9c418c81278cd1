"""Environment benchmark: ``DMARMOffice-v0`` steps per second beside the world alone.

``python -m dmarm_gym.bench env [--quick] [--json]``. Also ``DMARMNav-v0`` rows: frozen office_loop
maps of 1 and 5 traverses (``--quick``: 1), the memory every control step and every 5.
Single process, memory learning on
(fresh map), the route driven with the paper's region rule (fast in the corridor, obstacle
avoidance elsewhere). Rates are in process CPU time (best of several repeats, so other jobs on a
shared machine disturb them less), with the wall-clock rate beside them. The fuzzy lookup
tables are built before timing. Target: >= 1,500 env steps/s at ``decision_interval=1``.
The vector env rows (N robots on a frozen map) come from :mod:`dmarm_gym.bench.vector`.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any

TARGET_ENV_STEPS_PER_S = 1500.0
"""Speed target of one env step at ``decision_interval=1`` (one control step), learning on."""


def _policy(info: dict[str, Any]) -> int:
    return 2 if info.get("region") == "corridor" else 0


def _time(fn: Callable[[], tuple[int, float, float]], repeats: int) -> tuple[float, float, int]:
    """Best (cpu, wall) seconds over ``repeats`` calls of ``fn``, which sets up, then times itself
    and returns ``(steps, cpu_seconds, wall_seconds)``."""
    best_cpu = best_wall = math.inf
    n = 0
    for _ in range(repeats):
        n, cpu, wall = fn()
        best_cpu, best_wall = min(best_cpu, cpu), min(best_wall, wall)
    return best_cpu, best_wall, n


def _env_run(
    interval: int, n_steps: int, breakdown: dict[str, float] | None = None
) -> Callable[[], tuple[int, float, float]]:
    from dmarm_gym.envs.office import DMARMOfficeEnv

    def run() -> tuple[int, float, float]:
        env = DMARMOfficeEnv(config={"decision_interval": interval})
        if breakdown is not None:
            _instrument(env, breakdown)
        _, info = env.reset(seed=0)
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(n_steps):
            _, _, term, trunc, info = env.step(_policy(info))
            if term or trunc:
                _, info = env.reset()
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        run.n_neurons = env.memory.n_neurons  # type: ignore[attr-defined]
        return n_steps, cpu, wall

    return run


#: traverses of the frozen office_loop maps of the DMARMNav-v0 rows: 1 (about 650 episodic
#: neurons) and the nav benchmark's 5 (about 2,600; the map ``dmarm map --traverses 5
#: --location-mismatch 0.5`` builds, with the rule tour), each built once before timing
NAV_TRAVERSES = (1, 5)


def _nav_run(n_steps: int, memory_interval: int = 1, traverses: int = 1) -> Callable[[], tuple[int, float, float]]:
    """``DMARMNav-v0`` at decision_interval=1 on a frozen ``traverses``-traverse map of
    office_loop (built before timing), modes from the map's rules (obstacle avoidance where
    they say slow)."""
    from dmarm_gym.envs.nav import DMARMNavEnv

    env = DMARMNavEnv(config={"decision_interval": 1, "map_traverses": traverses, "memory_interval": memory_interval})

    def run() -> tuple[int, float, float]:
        obs, _ = env.reset(seed=0)
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(n_steps):
            obs, _, term, trunc, _ = env.step(0 if max(obs["rules_here"][0], obs["rules_ahead"][0]) >= 0.5 else 2)
            if term or trunc:
                obs, _ = env.reset()
        return n_steps, time.process_time() - c0, time.perf_counter() - w0

    run.n_neurons = env.memory.n_neurons  # type: ignore[attr-defined]
    return run


def _instrument(env: Any, acc: dict[str, float]) -> None:
    """Wrap the world, memory, behaviour and map-graph calls to accumulate their CPU time."""

    def wrap(obj: Any, name: str, key: str) -> None:
        fn = getattr(obj, name)

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                acc[key] = acc.get(key, 0.0) + time.process_time() - t0

        setattr(obj, name, timed)

    wrap(env.world, "step", "world.step")
    wrap(env.world, "features", "world.features")
    wrap(env.memory, "step", "memory.step")
    wrap(env.memory, "to_networkx", "memory.to_networkx")
    wrap(env.behaviours, "command", "behaviours.command")
    wrap(env, "_observe", "env observation (+ planning)")


def _world_run(n_steps: int) -> Callable[[], tuple[int, float, float]]:
    from dmarm_gym.control import Behaviours
    from dmarm_gym.envs.route import RouteTracker
    from dmarm_gym.world import World

    def run() -> tuple[int, float, float]:
        world = World("office", seed=0)
        beh = Behaviours()
        route = RouteTracker(world.floor.route, world.floor.dock)
        angles = world.laser.angles
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(n_steps):
            x, y, th = world.pose
            t = route.target
            bearing = math.remainder(math.atan2(t[1] - y, t[0] - x) - th, 2 * math.pi)
            mode = 2 if world.region == "corridor" else 0
            world.step(*beh.command(mode, world.scan(), angles, bearing, math.hypot(t[0] - x, t[1] - y)))
            if route.update(world.pose[0], world.pose[1]):
                world.reset()
                route.reset()
        return n_steps, time.process_time() - c0, time.perf_counter() - w0

    return run


def run(quick: bool = False) -> dict[str, Any]:
    """Measure env and world step rates.

    :param quick: fewer steps and repeats (smoke run).
    :return: rates per row (steps/s in CPU and wall time), the target and a breakdown of the
        CPU time per env step at ``decision_interval=1``.
    """
    from dmarm_gym.control import Mode, lookup_table

    for mode in Mode:
        lookup_table(mode)  # build (or load) the fuzzy tables before timing
    n = 300 if quick else 2000
    repeats = 1 if quick else 3
    rows = []
    cpu, wall, steps = _time(_world_run(n), repeats)
    rows.append({"name": "world + behaviour", "interval": 1, "steps": steps,
                 "steps_per_s": steps / cpu, "steps_per_s_wall": steps / wall,
                 "control_steps_per_s": steps / cpu})
    for interval in (1, 5):
        k = n if interval == 1 else max(n // interval, 1)
        fn = _env_run(interval, k)
        cpu, wall, steps = _time(fn, repeats)
        rows.append({"name": f"env, learning, decision_interval={interval}", "interval": interval,
                     "steps": steps, "steps_per_s": steps / cpu, "steps_per_s_wall": steps / wall,
                     "control_steps_per_s": steps * interval / cpu,
                     "n_neurons": dict(fn.n_neurons)})  # type: ignore[attr-defined]
    office_rate = rows[1]["steps_per_s"]
    nav: dict[tuple[int, int], float] = {}
    for traverses in (NAV_TRAVERSES[:1] if quick else NAV_TRAVERSES):
        for mi in (1, 5):
            fn = _nav_run(n, mi, traverses)
            cpu, wall, steps = _time(fn, repeats)
            nav[traverses, mi] = steps / cpu
            rows.append({"name": f"DMARMNav-v0, {traverses}-traverse map, memory every {mi}", "interval": 1,
                         "steps": steps, "steps_per_s": steps / cpu, "steps_per_s_wall": steps / wall,
                         "control_steps_per_s": steps / cpu, "n_neurons": dict(fn.n_neurons),  # type: ignore[attr-defined]
                         "nav": {"traverses": traverses, "memory_interval": mi},
                         "ratio_to_office": steps / cpu / office_rate,
                         "ratio_to_1_traverse": steps / cpu / nav[1, mi] if (1, mi) in nav else None,
                         "meets_target": bool(steps / cpu >= TARGET_ENV_STEPS_PER_S)})
    acc: dict[str, float] = {}
    _time(_env_run(1, n, acc), 1)
    breakdown = {k: 1e3 * v / n for k, v in sorted(acc.items(), key=lambda kv: -kv[1])}
    env_rate = rows[1]["steps_per_s"]
    from dmarm_gym.bench import vector

    return {
        "vector": vector.run(quick=quick),
        "rows": rows,
        "target_env_steps_per_s": TARGET_ENV_STEPS_PER_S,
        "meets_target": bool(env_rate >= TARGET_ENV_STEPS_PER_S),
        "nav_meets_target": {r["name"]: r["meets_target"] for r in rows if "nav" in r},
        "breakdown_ms_per_step": breakdown,
        "loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "quick": bool(quick),
    }


def table(results: dict[str, Any]) -> str:
    """Format :func:`run`'s results as a text table."""
    lines = [
        f"{'row':48s} {'steps/s cpu':>12s} {'steps/s wall':>13s} {'control steps/s':>16s} {'/ office':>9s}",
        "-" * 102,
    ]
    for r in results["rows"]:
        ratio = f"{r['ratio_to_office']:9.2f}" if "ratio_to_office" in r else ""
        lines.append(f"{r['name']:48s} {r['steps_per_s']:12.0f} {r['steps_per_s_wall']:13.0f} "
                     f"{r['control_steps_per_s']:16.0f} {ratio}")
    target = results["target_env_steps_per_s"]
    verdict = "met" if results["meets_target"] else "NOT met"
    lines.append(f"target: >= {target:.0f} env steps/s at decision_interval=1 (office env: {verdict})")
    for name, ok in (results.get("nav_meets_target") or {}).items():
        lines.append(f"  {name}: {'met' if ok else 'NOT met'}")
    lines.append("CPU ms per env step at decision_interval=1, by part:")
    for k, v in results["breakdown_ms_per_step"].items():
        lines.append(f"  {k:40s} {v:7.3f}")
    for r in results["rows"][1:]:
        if r.get("n_neurons"):
            lines.append(f"map of {r['name']}: {r['n_neurons']}")
    if results.get("loadavg"):
        lines.append("load average: " + " ".join(f"{x:.2f}" for x in results["loadavg"]))
    if "vector" in results:
        from dmarm_gym.bench import vector

        lines += ["", vector.table(results["vector"])]
    return "\n".join(lines)
