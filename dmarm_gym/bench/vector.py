"""Vector env rows of ``bench env``: control steps/s of N robots against N, memory per robot.

Frozen map (``learn=False``) of about 500 episodic neurons: ``$DMARM_BENCH_MAP`` if set, else
three traverses of ``office`` explored first (not timed, about a minute). Every row runs at
``decision_interval=1`` with the region rule of ``bench env`` for all robots, so control
steps = env steps. Rates are summed over the robots, in process CPU time (best of repeats) and
wall-clock time. Two references are measured in the same run: one single env, and 16 single
envs with a map each stepped in turn (what DummyVecEnv does; slower per robot than one env,
as 16 maps do not stay in the caches). Also: the per-robot compiled floor (:func:`floors`),
the split of a 16-robot step into its parts (:func:`phases`) and, with ``$DMARM_BENCH_NAV_MAP``
(a ``DMARMNav-v0`` map), the nav vector env against single nav envs (:func:`nav_pair`).
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from typing import Any

#: numbers of robots measured
NS: tuple[int, ...] = (1, 4, 16, 64)
#: target of issue 12: control steps/s summed over 16 robots
TARGET_16 = 20_000.0


def bench_map(tmp: str, traverses: int = 3) -> str:
    """``$DMARM_BENCH_MAP``, else a map explored for ``traverses`` traverses of ``office`` into ``tmp``."""
    env_path = os.environ.get("DMARM_BENCH_MAP")
    if env_path:
        return env_path
    from dmarm_gym.experiments.mapping import build_map

    return str(build_map("office", traverses=traverses, seed=0, out=tmp, progress=False)["paths"]["map"])


def _modes(venv: Any) -> Any:
    import numpy as np

    return np.array([2 if env._region == "corridor" else 0 for env in venv.envs], dtype=np.int64)


class _VectorCase:
    """A vector env of ``n`` robots stepped ``steps`` times per timing (robots step together)."""

    def __init__(self, cfg: dict[str, Any], n: int, robot_steps: int, **kwargs: Any) -> None:
        from dmarm_gym.envs.vector import DMARMOfficeVectorEnv

        self.n = n
        self.steps = max(robot_steps // n, 5)
        self.venv = DMARMOfficeVectorEnv(n, config=cfg, **kwargs)
        self.venv.reset(seed=0)
        for _ in range(3):
            self.venv.step(_modes(self.venv))

    def time(self) -> tuple[float, float, int]:
        venv = self.venv
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(self.steps):
            venv.step(_modes(venv))
        return time.process_time() - c0, time.perf_counter() - w0, self.steps * self.n


class _SingleCase:
    """One ``DMARMOfficeEnv`` (reset when its episode ends)."""

    def __init__(self, cfg: dict[str, Any], robot_steps: int) -> None:
        from dmarm_gym.envs.office import DMARMOfficeEnv

        self.n = 1
        self.steps = robot_steps
        self.env = DMARMOfficeEnv(config=cfg)
        _, self.info = self.env.reset(seed=0)

    def time(self) -> tuple[float, float, int]:
        env, info = self.env, self.info
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(self.steps):
            _, _, te, tr, info = env.step(2 if info.get("region") == "corridor" else 0)
            if te or tr:
                _, info = env.reset()
        self.info = info
        return time.process_time() - c0, time.perf_counter() - w0, self.steps


class _SinglesCase:
    """``n`` single envs, each with its own copy of the map, stepped in turn (what SB3's
    DummyVecEnv does with ``n`` copies)."""

    def __init__(self, cfg: dict[str, Any], n: int, robot_steps: int) -> None:
        self.n = n
        self.envs = [_SingleCase(cfg, 1) for _ in range(n)]
        for i, case in enumerate(self.envs):
            _, case.info = case.env.reset(seed=i)
        self.steps = max(robot_steps // n, 5)

    def time(self) -> tuple[float, float, int]:
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(self.steps):
            for case in self.envs:
                env = case.env
                _, _, te, tr, case.info = env.step(2 if case.info.get("region") == "corridor" else 0)
                if te or tr:
                    _, case.info = env.reset()
        return time.process_time() - c0, time.perf_counter() - w0, self.steps * self.n


def _sm_inputs(venv: Any) -> Any:
    """Semantic-layer inputs for every robot: rows of the episodic weights (as the step feeds it)."""
    em = venv.envs[0].memory.em
    rows = [min(max(int(env._last.em_bmu), 0), em.n - 1) for env in venv.envs]
    return em._S[rows, : em.dim] / em._scale_block[0]


def floors(cfg: dict[str, Any], n: int = 16, repeats: int = 200) -> dict[str, float]:
    """Per-robot cost (us, CPU time) of the parts of a control step that the vector env cannot
    make cheaper without changing its results, timed alone on an ``n``-robot vector env (a
    separate one: timing them advances its worlds and random streams):

    - ``pymunk``: one world's ``space.step`` x ``substeps`` (pymunk's C solver; one space per
      world, and fewer substeps would change the trajectories);
    - ``laser``: :func:`dmarm_gym.world.batched.cast_worlds` over the ``n`` worlds (already one
      compiled call), per robot;
    - ``screen``: the float32 matrix products of the working and episodic layers' batched BMU
      screen (``S32 @ Q.T`` for all robots; the exact re-ranking and everything else excluded);
    - ``semantic``: the semantic layer's cosine search per robot (the single env's kernel; its
      BLAS products are not batched, as their rounding depends on the number of columns).

    ``sum`` is their total: with one core per robot step the target of 20,000 steps/s at 16
    robots on 2 cores allows 100 us per robot step (50 us on one core).
    """
    import numpy as np

    from dmarm_gym.envs.vector import DMARMOfficeVectorEnv
    from dmarm_gym.memory.batched import _match_all_cosine
    from dmarm_gym.world.batched import cast_worlds

    venv = DMARMOfficeVectorEnv(n, config=cfg)
    venv.reset(seed=0)
    for _ in range(5):
        venv.step(_modes(venv))
    worlds = [env.world for env in venv.envs]
    pc = time.process_time
    w = worlds[0]
    sub = int(w.config["substeps"])
    h = float(w.config["dt"]) / sub
    cast_worlds(worlds, venv._laser_batch)    # warm: compiled code and caches
    _match_all_cosine([env.memory.sm for env in venv.envs], _sm_inputs(venv), False)
    t = pc()
    for _ in range(repeats):
        for _k in range(sub):
            w.space.step(h)
    out = {"pymunk": (pc() - t) / repeats}
    t = pc()
    for _ in range(repeats):
        cast_worlds(worlds, venv._laser_batch)
    out["laser"] = (pc() - t) / repeats / n
    mem = venv.envs[0].memory
    t_screen = 0.0
    for layer in (mem.wm, mem.em):
        S32 = layer._S32[: layer.n]
        Qt = np.ascontiguousarray(np.random.default_rng(0).random((n, S32.shape[1])).astype(np.float32).T)
        t = pc()
        for _ in range(repeats):
            np.dot(S32, Qt)
        t_screen += (pc() - t) / repeats / n
    out["screen"] = t_screen
    views = [env.memory for env in venv.envs]
    X_sm = _sm_inputs(venv)
    t = pc()
    for _ in range(repeats):
        _match_all_cosine([v.sm for v in views], X_sm, False)
    out["semantic"] = (pc() - t) / repeats / n
    venv.close()
    us = {k: v * 1e6 for k, v in out.items()}
    us["sum"] = sum(us.values())
    return us


#: (module or class path, attribute, phase name) timed by :func:`phases`
_PHASES: tuple[tuple[str, str, str], ...] = (
    ("dmarm_gym.memory.batched", "frozen_step_batch", "memory: total"),
    ("dmarm_gym.memory.batched", "_match_all", "memory: working + episodic screens"),
    ("dmarm_gym.memory.batched", "_match_all_cosine", "memory: semantic search"),
    ("dmarm_gym.memory.dmarm:DMARM", "_belief", "memory: label readout (per robot)"),
    ("dmarm_gym.memory.batched", "_nearest_by_weight_all", "memory: label readout (batched)"),
    ("dmarm_gym.world.batched", "advance_world", "world: people, motors, pymunk"),
    ("dmarm_gym.world.batched:PeopleBatch", "velocities", "world: people (all worlds at once)"),
    ("dmarm_gym.world.batched", "cast_worlds", "world: laser"),
    ("dmarm_gym.world.world:World", "features", "world: features"),
    ("dmarm_gym.world.world:World", "_step_info", "world: step info"),
    ("dmarm_gym.envs.vector_observation", "observe_all", "env: observation (all robots)"),
    ("dmarm_gym.envs.office:DMARMEnv", "_observe", "env: observation (per robot)"),
    ("dmarm_gym.envs.office:DMARMEnv", "_step_outcome", "env: rewards, flags"),
    ("dmarm_gym.envs.vector_observation", "infos_all", "env: infos (arrays)"),
    ("dmarm_gym.envs.office:DMARMEnv", "_info", "env: infos (per robot)"),
    ("dmarm_gym.envs.vector:DMARMVectorEnv", "_commands", "env: behaviour commands"),
    ("dmarm_gym.envs.office:DMARMEnv", "_after_world_step", "env: contacts, utterance"),
    ("dmarm_gym.envs.office:DMARMEnv", "_after_memory_step", "env: route"),
    ("dmarm_gym.envs.office:DMARMEnv", "_end_simulate", "env: end of step (plan, tallies)"),
    ("dmarm_gym.envs.vector:DMARMVectorEnv", "_batch_infos", "vector: batch infos"),
    ("dmarm_gym.envs.vector:DMARMVectorEnv", "_batch_obs", "vector: batch observations"),
)


def phases(cfg: dict[str, Any], n: int = 16, robot_steps: int = 1600) -> dict[str, Any]:
    """CPU time (us per robot control step) of the parts of an ``n``-robot vector env step,
    from process-time counters wrapped around each part of :data:`_PHASES` (restored after;
    nested parts: ``memory: total`` holds the other memory rows). ``total`` is the whole
    ``step`` with the counters on (they add about 1 us per call)."""
    import importlib

    from dmarm_gym.envs.vector import DMARMOfficeVectorEnv

    pc = time.process_time
    acc: dict[str, float] = {}
    saved = []
    for where, attr, key in _PHASES:
        mod, _, cls = where.partition(":")
        owner: Any = importlib.import_module(mod)
        if cls:
            owner = getattr(owner, cls)
        fn = owner.__dict__[attr] if cls else getattr(owner, attr)
        saved.append((owner, attr, fn))
        acc[key] = 0.0

        def timed(*args: Any, _fn: Any = fn, _key: str = key, **kwargs: Any) -> Any:
            t = pc()
            try:
                return _fn(*args, **kwargs)
            finally:
                acc[_key] += pc() - t

        setattr(owner, attr, timed)
    try:
        venv = DMARMOfficeVectorEnv(n, config=cfg)
        venv.reset(seed=0)
        for _ in range(10):
            venv.step(_modes(venv))
        for k in acc:
            acc[k] = 0.0
        steps = max(robot_steps // n, 10)
        t = pc()
        for _ in range(steps):
            venv.step(_modes(venv))
        total = pc() - t
        venv.close()
    finally:
        for owner, attr, fn in saved:
            setattr(owner, attr, fn)
    scale = 1e6 / (steps * n)
    out = {k: v * scale for k, v in acc.items()}
    out["total"] = total * scale
    return out


def step_us(n: int = 16, steps: int = 80, rounds: int = 3, path: str | None = None) -> float:
    """CPU us per robot control step of an ``n``-robot vector env (``bench vector``'s config and
    modes, after 10 warm-up steps; best of ``rounds`` timings of ``steps`` steps). For paired
    comparisons of two checkouts: run it in both at the same time, several rounds, and compare
    the ratios (``$DMARM_BENCH_MAP`` or ``path`` names the map; without either, an empty map)."""
    from dmarm_gym.envs.vector import DMARMOfficeVectorEnv

    path = path or os.environ.get("DMARM_BENCH_MAP")
    cfg: dict[str, Any] = {"decision_interval": 1, "learn": False, "observation": "flat"}
    if path:
        cfg["memory_path"] = path
    venv = DMARMOfficeVectorEnv(n, config=cfg)
    try:
        venv.reset(seed=0)
        for _ in range(10):
            venv.step(_modes(venv))
        best = math.inf
        for _ in range(rounds):
            t = time.process_time()
            for _ in range(steps):
                venv.step(_modes(venv))
            best = min(best, time.process_time() - t)
    finally:
        venv.close()
    return best / (steps * n) * 1e6


def nav_pair(path: str, n: int = 16, memory_interval: int = 1, steps: int = 25, repeats: int = 6) -> dict[str, Any]:
    """``DMARMNav-v0`` on the map ``path``: control steps/s (CPU) of its vector env of ``n``
    robots against ``n`` single nav envs stepped in turn, rounds interleaved, best of ``repeats``
    (``decision_interval=1``, random starts, random modes)."""
    import numpy as np

    from dmarm_gym.envs.nav import DMARMNavEnv
    from dmarm_gym.envs.vector import DMARMNavVectorEnv

    cfg = {"memory_path": path, "decision_interval": 1, "memory_interval": memory_interval,
           "observation": "flat", "start": "random"}
    venv = DMARMNavVectorEnv(n, config=cfg)
    venv.reset(seed=0)
    singles = [DMARMNavEnv(config=cfg) for _ in range(n)]
    for i, env in enumerate(singles):
        env.reset(seed=i)
    rng = np.random.default_rng(0)

    def vector() -> None:
        for _ in range(steps):
            venv.step(rng.integers(0, 3, n))

    def single() -> None:
        for _ in range(steps):
            for env in singles:
                _, _, te, tr, _ = env.step(int(rng.integers(0, 3)))
                if te or tr:
                    env.reset()

    best = {"vector": math.inf, "singles": math.inf}
    for r in range(repeats):
        order = (("vector", vector), ("singles", single)) if r % 2 else (("singles", single), ("vector", vector))
        for name, fn in order:
            t = time.process_time()
            fn()
            best[name] = min(best[name], time.process_time() - t)
    venv.close()
    rate = {k: steps * n / v for k, v in best.items()}
    return {"robots": n, "memory_interval": memory_interval, "vector_steps_per_s": rate["vector"],
            "singles_steps_per_s": rate["singles"], "ratio": rate["vector"] / rate["singles"]}


_MEMORY_SCRIPT = """
import gc, json, os, sys
from dmarm_gym.envs.vector import DMARMOfficeVectorEnv
def rss():
    with open('/proc/self/statm') as fh:
        return int(fh.read().split()[1]) * os.sysconf('SC_PAGE_SIZE')
cfg = json.loads(sys.argv[1]); n = int(sys.argv[2]); share = sys.argv[3] == '1'
one = DMARMOfficeVectorEnv(1, config=cfg, share_map=share); one.reset(seed=0)
gc.collect(); r0 = rss()
many = DMARMOfficeVectorEnv(n, config=cfg, share_map=share); many.reset(seed=0)
gc.collect(); r1 = rss()
print(json.dumps({"rss_per_robot_bytes": (r1 - r0) / n, "map_bytes_per_robot": many.memory_nbytes() / n,
                  "map_bytes_total": many.memory_nbytes()}))
"""


def _memory_per_robot(cfg: dict[str, Any], n: int) -> dict[str, Any]:
    """Per robot, in a fresh interpreter: the RSS growth when building an ``n``-robot vector env
    (after a 1-robot one), with the shared map and with one map per robot, and the map bytes."""
    import json
    import subprocess
    import sys

    out: dict[str, Any] = {"robots": n}
    for share in (True, False):
        try:
            proc = subprocess.run([sys.executable, "-c", _MEMORY_SCRIPT, json.dumps(cfg), str(n), str(int(share))],
                                  capture_output=True, text=True, timeout=900, check=True)
            got = json.loads(proc.stdout.strip().splitlines()[-1])
        except subprocess.CalledProcessError as exc:
            tail = (exc.stderr or "").strip().splitlines()
            got = {"error": tail[-1] if tail else f"exit status {exc.returncode}"}
        except (subprocess.SubprocessError, OSError, ValueError, IndexError) as exc:
            got = {"error": f"{type(exc).__name__}: {exc}"}
        out["shared" if share else "own"] = got
    return out


def run(quick: bool = False, ns: tuple[int, ...] | None = None) -> dict[str, Any]:
    """Measure the vector env at every N of ``ns`` (default :data:`NS`; ``quick``: 1 and 4)
    beside one single env; the cases are timed in turn, ``repeats`` rounds, best round each."""
    from dmarm_gym.control import Mode, lookup_table
    from dmarm_gym.memory import DMARM

    for mode in Mode:
        lookup_table(mode)
    ns = ns or ((1, 4) if quick else NS)
    robot_steps = 200 if quick else 2000
    repeats = 1 if quick else 3
    with tempfile.TemporaryDirectory() as tmp:
        path = bench_map(tmp, traverses=1 if quick else 3)
        neurons = DMARM.load(path).n_neurons
        cfg = {"decision_interval": 1, "memory_path": path, "learn": False, "observation": "flat"}
        cases: list[tuple[str, Any]] = [("single", _SingleCase(cfg, robot_steps))]
        cases += [(f"vector {n}", _VectorCase(cfg, n, robot_steps)) for n in ns]
        if 16 in ns:
            cases.append(("16 single envs in turn", _SinglesCase(cfg, 16, robot_steps)))
            cases.append(("vector 16, threads", _VectorCase(cfg, 16, robot_steps, threads=True)))
            cases.append(("vector 16, no world batch", _VectorCase(cfg, 16, robot_steps, batch_world=False)))
        best: dict[str, list[float]] = {name: [math.inf, math.inf, 0] for name, _ in cases}
        for _ in range(repeats):
            for name, case in cases:
                cpu, wall, steps = case.time()
                b = best[name]
                b[0], b[1], b[2] = min(b[0], cpu), min(b[1], wall), steps
        mem = _memory_per_robot(cfg, 4 if quick else 16)
        floor_us = floors(cfg, 4 if quick else 16, repeats=20 if quick else 200)
        phase_us = phases(cfg, 4 if quick else 16, robot_steps=200 if quick else 1600)
        nav_path = os.environ.get("DMARM_BENCH_NAV_MAP")
        nav = [nav_pair(nav_path, 4 if quick else 16, mi, steps=5 if quick else 25, repeats=1 if quick else 6)
               for mi in (1, 5)] if nav_path else []
    rows = []
    for name, case in cases:
        cpu, wall, steps = best[name]
        rows.append({"name": name, "n": case.n, "steps": int(steps), "steps_per_s": steps / cpu,
                     "steps_per_s_wall": steps / wall})
    single = rows[0]
    for r in rows:
        r["speedup_vs_single"] = r["steps_per_s"] / single["steps_per_s"]
    at16 = next((r for r in rows if r["name"] == "vector 16"), None)
    return {
        "single": single, "rows": rows[1:], "map_neurons": neurons, "memory": mem,
        "floor_us_per_robot_step": floor_us, "floor_robots": 4 if quick else 16,
        "phases_us_per_robot_step": phase_us, "nav": nav,
        "target_16_steps_per_s": TARGET_16,
        "meets_target_16": None if at16 is None else bool(at16["steps_per_s"] >= TARGET_16),
        "loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


def table(results: dict[str, Any]) -> str:
    """Format :func:`run`'s results."""
    s = results["single"]
    lines = [f"vector env, frozen map {results['map_neurons']}, decision_interval=1, control steps/s "
             f"summed over robots (cases timed in turn, best of rounds)",
             f"{'case':<26s} {'steps/s cpu':>12s} {'steps/s wall':>13s} {'x single':>9s}",
             f"{'single env':<26s} {s['steps_per_s']:12.0f} {s['steps_per_s_wall']:13.0f} {1.0:9.2f}"]
    for r in results["rows"]:
        lines.append(f"{r['name']:<26s} {r['steps_per_s']:12.0f} {r['steps_per_s_wall']:13.0f} "
                     f"{r['speedup_vs_single']:9.2f}")
    m = results["memory"]
    for kind in ("shared", "own"):
        got = m.get(kind, {})
        if "error" in got or not got:
            lines.append(f"memory per robot ({kind} map): not measured ({got.get('error', 'no result')})")
        else:
            lines.append(f"memory per robot, {m['robots']} robots, {kind} map: RSS {got['rss_per_robot_bytes'] / 1e6:.2f} MB; "
                         f"maps {got['map_bytes_total'] / 1e6:.2f} MB in all ({got['map_bytes_per_robot'] / 1e6:.2f} MB "
                         f"per robot)")
    f = results.get("floor_us_per_robot_step")
    if f:
        lines.append(f"per-robot floor ({results['floor_robots']} robots, us per control step, CPU): "
                     + ", ".join(f"{k} {v:.1f}" for k, v in f.items())
                     + f" -> at most {1e6 / f['sum']:.0f} steps/s per core from these alone")
    ph = results.get("phases_us_per_robot_step")
    if ph:
        tot = ph["total"]
        lines.append(f"phases ({results['floor_robots']} robots, us per robot control step, CPU, {tot:.0f} in all):")
        for k, v in sorted(ph.items(), key=lambda kv: -kv[1]):
            if k != "total":
                lines.append(f"  {k:<38s} {v:7.1f}  {100 * v / tot:5.1f} %")
    for nv in results.get("nav") or []:
        lines.append(f"DMARMNav-v0, {nv['robots']} robots, memory every {nv['memory_interval']}: vector "
                     f"{nv['vector_steps_per_s']:.0f} vs single envs in turn {nv['singles_steps_per_s']:.0f} "
                     f"control steps/s ({nv['ratio']:.2f}x)")
    if results["meets_target_16"] is not None:
        verdict = "met" if results["meets_target_16"] else "NOT met"
        lines.append(f"target: >= {results['target_16_steps_per_s']:.0f} control steps/s at 16 robots ({verdict})")
    if results.get("loadavg"):
        lines.append("load average: " + " ".join(f"{x:.2f}" for x in results["loadavg"]))
    return "\n".join(lines)
