"""Soak benchmark: a learning ``DMARMOffice-v0`` driven for a long time with a fixed policy.

``python -m dmarm_gym.bench soak --steps N [--chunks C] [--frozen] [--jsonl PATH] [--json] [--quick]``

``N`` counts *control* steps (0.1 s of simulated time each); the env holds each action for
``decision_interval`` (default 5) control steps, so the run makes ``N / 5`` env steps. The policy
is the paper's region rule on the true region (fast speed in the corridor, obstacle avoidance
elsewhere), so the route and the sensor stream do not depend on the map. Per chunk the run
records: neurons per layer, traverses, mean and longest env step (wall ms; a docked replay
falls in the step that docks), replays with their CPU and wall seconds and sequences (CPU
time is the replay's own cost; wall time adds the machine's other load), RSS, NaN
count (memory arrays and observations), place accuracy (the map's place prediction against
the true region, over in-region env steps) and localization (the episodic BMU's stored location
within 0.5 m of the true pose; ``loc_recognised`` only over steps without an episodic insertion),
and one record per finished traverse (episodic neurons, place and localization hits and counts).

``--frozen`` first learns a map for two traverses, saves it, and soaks an env that loads it with
``learn=False`` (the map cannot grow, so RSS must stay flat). ``--jsonl PATH`` appends one JSON
line per chunk as it completes (partial results survive a cut-off) and a final summary line.

The summary checks the targets of issue 11: neurons bounded and levelling off (episodic growth
over the second half of the run, and over the last five traverses: the count at the end of each
traverse, so it does not depend on where a chunk ends), mean env step
over the last 10 % within 1.5x of the mean over 10-20 %, no docked replay over 1 s of CPU (and,
separately, of wall time), RSS growth after warm-up (the first 10 % of the run) under 50 MB, no
NaN, and place accuracy and localization over the last 5 traverses no worse than over traverses
6-10 (point estimates), plus the last 10 % of the traverses minus traverses 6-10 with a 95 %
bootstrap interval over traverses (``*_not_worse_95ci``: the interval reaches 0 or above).
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import tempfile
import time
from typing import IO, Any

import numpy as np

DEFAULT_STEPS = 100_000
"""Control steps of a default (non-quick) run."""
QUICK_STEPS = 3_000
"""Control steps of ``--quick``."""
TARGET_STEP_RATIO = 1.5
TARGET_REPLAY_S = 1.0
TARGET_RSS_MB = 50.0
LOC_RADIUS = 0.5
REF_SHAPE = (1000, 64)
"""The yardstick's array: a map's worth of rows of a feature vector's width."""


def reference_cpu_ms(reps: int = 3) -> float:
    """CPU milliseconds of a fixed workload shaped like a memory step, the median of ``reps`` runs.

    The workload is 200 nearest-row searches with an update of the winner over a fixed
    ``REF_SHAPE`` array. The soak times it at the end of every chunk: on a shared machine the CPU
    time of the same work grows with the other load (shared caches and SMT siblings), so the env
    step's CPU time divided by this yardstick compares chunks that ran at different loads.
    """
    rng = np.random.default_rng(0)
    base = rng.random(REF_SHAPE)
    xs = rng.random((200, REF_SHAPE[1]))
    times = []
    for _ in range(reps):
        w = base.copy()
        c0 = time.process_time()
        for x in xs:
            d = w - x
            j = int(np.argmin(np.einsum("ij,ij->i", d, d)))
            w[j] += 0.05 * (x - w[j])
        times.append(1e3 * (time.process_time() - c0))
    return float(np.median(times))


def _policy(region: str | None) -> int:
    return 2 if region == "corridor" else 0


def rss_mb() -> float:
    """Resident set size of this process in MB (``/proc/self/statm``; peak RSS elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError, IndexError):  # pragma: no cover - non-Linux
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3


class _Mallinfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                     "fsmblks", "uordblks", "fordblks", "keepcost")]


def _libc() -> Any:
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallinfo2.restype = _Mallinfo2
        libc.malloc_trim.argtypes = [ctypes.c_size_t]
        return libc
    except (OSError, AttributeError):  # not glibc >= 2.33
        return None


_LIBC = _libc()


def malloc_stats() -> dict[str, float] | None:
    """The C allocator's view (glibc ``mallinfo2``): MB in use (heap + mmapped chunks) and MB
    free but still held by the heap (fragmentation or not yet returned). ``None`` off glibc."""
    if _LIBC is None:
        return None
    m = _LIBC.mallinfo2()
    return {"malloc_in_use_mb": (m.uordblks + m.hblkhd) / 1e6, "malloc_free_mb": m.fordblks / 1e6}


def malloc_trim() -> bool:
    """Ask glibc to return free heap memory to the system (``malloc_trim(0)``); False off glibc."""
    return bool(_LIBC is not None and _LIBC.malloc_trim(0) >= 0)


def nan_count(memory: Any) -> int:
    """Non-finite values in the memory's weights, regularities, extras and thresholds."""
    bad = 0
    for layer in (memory.wm, memory.em, memory.sm):
        n = layer.n
        bad += int(n * layer._S.shape[1] - np.isfinite(layer._S[:n]).sum())
        bad += int(n - np.isfinite(layer._r[:n]).sum())
        for name in layer._extras:
            a = layer.extra(name)
            bad += int(a.size - np.isfinite(a).sum())
        bad += int(not math.isfinite(layer.rho)) + int(layer.context.size - np.isfinite(layer.context).sum())
    return bad


def _make_env(frozen: bool, memory_config: dict | None, seed: int, decision_interval: int) -> tuple[Any, str | None]:
    from dmarm_gym.envs.office import DMARMOfficeEnv

    cfg: dict[str, Any] = {"decision_interval": decision_interval, "memory_config": memory_config}
    if not frozen:
        return DMARMOfficeEnv(config=cfg), None
    learner = DMARMOfficeEnv(config=cfg)
    _, info = learner.reset(seed=seed)
    docked = 0
    while docked < 2:
        _, _, term, trunc, info = learner.step(_policy(info["region"]))
        if term or trunc:
            docked += 1
            _, info = learner.reset()
    fd, path = tempfile.mkstemp(prefix="dmarm-soak-", suffix=".npz")
    os.close(fd)
    learner.memory.save(path)
    learner.close()
    frozen_cfg = {"decision_interval": decision_interval, "memory_path": path, "learn": False}
    return DMARMOfficeEnv(config=frozen_cfg), path


def run(quick: bool = False, steps: int | None = None, chunks: int = 20, frozen: bool = False,
        jsonl: str | None = None, seed: int = 0, memory_config: dict | None = None,
        decision_interval: int = 5, progress: IO[str] | None = None, trim: bool = False) -> dict[str, Any]:
    """Drive the env for ``steps`` control steps and measure it chunk by chunk.

    :param quick: a short smoke run (``QUICK_STEPS``) unless ``steps`` is given.
    :param steps: control steps (default ``DEFAULT_STEPS``).
    :param chunks: number of chunks the run is reported in (>= 1).
    :param frozen: soak a frozen map (learned for two traverses first) instead of a learning one.
    :param jsonl: append one JSON line per chunk (and the summary) to this file as they come.
    :param seed: seed of the first ``env.reset``.
    :param memory_config: ``config`` of the fresh DM-ARM memory (None: the defaults).
    :param decision_interval: control steps per env step.
    :param progress: stream to print one line per chunk to (None: silent).
    :param trim: at the end of each chunk call glibc's ``malloc_trim(0)`` and also record the
        RSS after it (``rss_trimmed_mb``): separates memory the allocator holds free from memory
        in use (``malloc_in_use_mb`` / ``malloc_free_mb`` are recorded on glibc either way).
    :return: settings, one row per chunk and the target checks (``summary``).
    """
    steps = int(steps if steps is not None else (QUICK_STEPS if quick else DEFAULT_STEPS))
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    if isinstance(chunks, bool) or not isinstance(chunks, int) or chunks < 1:
        raise ValueError(f"chunks must be an integer >= 1, got {chunks!r}")
    n_env = max(1, steps // decision_interval)
    chunks = min(chunks, n_env)
    bounds = np.linspace(0, n_env, chunks + 1).round().astype(int)
    env, tmp = _make_env(frozen, memory_config, seed, decision_interval)
    out_f = open(jsonl, "a") if jsonl else None  # noqa: SIM115 - closed in finally
    try:
        return _soak(env, n_env, bounds, frozen, seed, decision_interval, out_f, progress,
                     memory_config, quick, trim)
    finally:
        env.close()
        if out_f is not None:
            out_f.close()
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def _soak(env: Any, n_env: int, bounds: np.ndarray, frozen: bool, seed: int, interval: int,
          out_f: IO[str] | None, progress: IO[str] | None, memory_config: dict | None,
          quick: bool, trim: bool = False) -> dict[str, Any]:
    from dmarm_gym import __version__ as version

    memory = env.memory
    replay_times: list[float] = []
    replay_cpu: list[float] = []
    replay_seqs: list[int] = []
    inner_replay = memory.replay

    def timed_replay(*args: Any, **kwargs: Any) -> int:
        t0, c0 = time.perf_counter(), time.process_time()
        n = -1
        try:
            n = inner_replay(*args, **kwargs)
            return n
        finally:
            replay_times.append(time.perf_counter() - t0)
            replay_cpu.append(time.process_time() - c0)
            replay_seqs.append(int(n))

    memory.replay = timed_replay  # instance attribute: the env calls memory.replay at the dock
    commit = _git_commit()  # at the start: the code that runs
    settings = {"control_steps": n_env * interval, "env_steps": n_env, "decision_interval": interval,
                "frozen": frozen, "seed": seed, "memory_config": memory_config, "quick": quick,
                "trim": trim, "version": version, "commit": commit}
    if out_f is not None:  # lets summarize_jsonl read a run that was cut off
        out_f.write(json.dumps({"kind": "start", "settings": settings}) + "\n")
        out_f.flush()
    step_ms = np.zeros(n_env)
    obs, info = env.reset(seed=seed)
    traverses = 0
    episode_acc: list[tuple[int, int, int, int]] = []  # per finished traverse: acc hits, n, loc hits, n
    episode_em: list[int] = []  # episodic neurons at the end of each traverse (after its docked replay)
    per_traverse: list[dict[str, int]] = []  # one record per finished traverse (JSON lines and result)
    ep = [0, 0, 0, 0]
    rows: list[dict[str, Any]] = []
    nan_obs = 0
    t_start = time.perf_counter()
    c_start = time.process_time()
    if progress is not None:
        print(HEADER, file=progress, flush=True)
    for c in range(len(bounds) - 1):
        lo, hi = int(bounds[c]), int(bounds[c + 1])
        acc = [0, 0, 0, 0, 0, 0]  # place hits, in-region steps, loc hits, steps with a location, recog hits, recog n
        n_replay0 = len(replay_times)
        trav0 = traverses
        per_trav0 = len(per_traverse)
        cpu0 = time.process_time()
        for i in range(lo, hi):
            t0 = time.perf_counter()
            obs, _, term, trunc, info = env.step(_policy(info["region"]))
            step_ms[i] = 1e3 * (time.perf_counter() - t0)
            flat = obs if isinstance(obs, np.ndarray) else np.concatenate([np.ravel(v) for v in obs.values()])
            nan_obs += int(flat.size - np.isfinite(flat).sum())
            region = info["region"]
            if region is not None:
                hit = int(info["place"] == region)
                acc[0] += hit
                acc[1] += 1
                ep[0] += hit
                ep[1] += 1
            r = env._last
            if r is not None and r.location is not None:
                x, y, _ = env.world.pose
                ok = int(math.hypot(r.location[0] - x, r.location[1] - y) <= LOC_RADIUS)
                acc[2] += ok
                acc[3] += 1
                ep[2] += ok
                ep[3] += 1
                if not r.em_inserted:
                    acc[4] += ok
                    acc[5] += 1
            if term or trunc:
                traverses += 1
                episode_acc.append(tuple(ep))
                episode_em.append(memory.n_neurons["episodic"])
                per_traverse.append({"traverse": traverses, "control_steps": (i + 1) * interval,
                                     "episodic": episode_em[-1], "place_hits": ep[0], "place_n": ep[1],
                                     "loc_hits": ep[2], "loc_n": ep[3]})
                ep = [0, 0, 0, 0]
                obs, info = env.reset()
        cpu_chunk = time.process_time() - cpu0
        ref_ms = reference_cpu_ms()
        rt, rc = replay_times[n_replay0:], replay_cpu[n_replay0:]
        seg = step_ms[lo:hi]
        row = {
            "chunk": c, "control_steps": hi * interval, "env_steps": hi, "traverses": traverses,
            "traverses_in_chunk": traverses - trav0, "neurons": dict(memory.n_neurons),
            "ms_per_env_step": float(seg.mean()) if seg.size else 0.0,
            "cpu_ms_per_env_step": 1e3 * cpu_chunk / max(hi - lo, 1),
            "ref_cpu_ms": ref_ms,
            "longest_step_ms": float(seg.max()) if seg.size else 0.0,
            "replays": len(rt), "replay_s_total": float(sum(rt)), "replay_s_max": float(max(rt, default=0.0)),
            "replay_cpu_s_max": float(max(rc, default=0.0)), "replay_cpu_s_total": float(sum(rc)),
            "replay_sequences_max": max(replay_seqs[n_replay0:], default=0),
            "rss_mb": rss_mb(), **(malloc_stats() or {}), "nan": nan_count(memory) + nan_obs,
            "place_accuracy": acc[0] / acc[1] if acc[1] else None,
            "localization": acc[2] / acc[3] if acc[3] else None,
            "loc_recognised": acc[4] / acc[5] if acc[5] else None,
            "wall_s": time.perf_counter() - t_start,
            "loadavg": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
            "per_traverse": per_traverse[per_trav0:],
        }
        if trim:  # what RSS would be if the allocator returned its free memory now
            malloc_trim()
            row["rss_trimmed_mb"] = rss_mb()
        rows.append(row)
        if out_f is not None:
            out_f.write(json.dumps({"kind": "chunk", **row}) + "\n")
            out_f.flush()
        if progress is not None:
            print(_row_line(row), file=progress, flush=True)
    summary = _summary(rows, step_ms, replay_times, episode_acc, frozen, replay_cpu, episode_em, seed,
                       replay_seqs)
    res = {
        "settings": settings,
        "rows": rows, "summary": summary,
        "wall_s": time.perf_counter() - t_start, "cpu_s": time.process_time() - c_start,
        "replay_s_per_dock": [round(x, 4) for x in replay_times],
        "replay_cpu_s_per_dock": [round(x, 4) for x in replay_cpu],
        "replay_sequences_per_dock": replay_seqs,
        "per_traverse": per_traverse,
    }
    if out_f is not None:
        out_f.write(json.dumps({"kind": "summary", "settings": res["settings"], **summary}) + "\n")
        out_f.flush()
    return res


def _git_commit() -> str | None:
    import subprocess

    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             cwd=os.path.dirname(os.path.abspath(__file__)), timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def _window_mean(step_ms: np.ndarray, a: float, b: float) -> float:
    n = step_ms.shape[0]
    lo, hi = int(a * n), max(int(b * n), int(a * n) + 1)
    return float(step_ms[lo:hi].mean())


def _pooled(eps: list[tuple[int, int, int, int]], k: int) -> float | None:
    """Pooled rate of field pair (``k``, ``k + 1``) over traverse records ``eps``."""
    n = sum(e[k + 1] for e in eps)
    return sum(e[k] for e in eps) / n if n else None


def window_difference(end: list[tuple[int, int, int, int]], ref: list[tuple[int, int, int, int]], k: int,
                      seed: int = 0, resamples: int = 2000) -> dict[str, float] | None:
    """Pooled rate of window ``end`` minus that of window ``ref`` (field pair ``k``: 0 place
    accuracy, 2 localization) with a 95 % bootstrap interval, traverses resampled with
    replacement within each window (seeded): how far apart two windows of traverses are
    beyond the traverse-to-traverse noise."""
    a, b = np.asarray(end, dtype=float), np.asarray(ref, dtype=float)
    if a.size == 0 or b.size == 0 or a[:, k + 1].sum() == 0 or b[:, k + 1].sum() == 0:
        return None
    rng = np.random.default_rng(seed)
    ia = rng.integers(0, len(a), size=(resamples, len(a)))
    ib = rng.integers(0, len(b), size=(resamples, len(b)))
    with np.errstate(invalid="ignore", divide="ignore"):
        da = a[ia, k].sum(1) / a[ia, k + 1].sum(1)
        db = b[ib, k].sum(1) / b[ib, k + 1].sum(1)
    d = (da - db)[np.isfinite(da - db)]
    point = a[:, k].sum() / a[:, k + 1].sum() - b[:, k].sum() / b[:, k + 1].sum()
    lo, hi = np.percentile(d, [2.5, 97.5]) if d.size else (math.nan, math.nan)
    return {"diff": float(point), "ci_lo": float(lo), "ci_hi": float(hi)}


def episodic_trend(em: list[int]) -> dict[str, float] | None:
    """Least-squares growth of the episodic count over the second half of the traverses, per
    five traverses and as a share of that half's mean count, with a 95 % interval from the
    slope's standard error (treats traverses as independent). A level layer that fluctuates
    from one traverse to the next has a trend near 0 even where two single counts differ."""
    y = np.asarray(em[len(em) // 2:], dtype=float)
    if y.size < 5 or y.mean() <= 0:
        return None
    x = np.arange(y.size, dtype=float)
    slope, icpt = np.polyfit(x, y, 1)
    resid = y - (slope * x + icpt)
    se = math.sqrt(float(resid @ resid) / (y.size - 2) / float(((x - x.mean()) ** 2).sum()))
    k = 5.0 / y.mean()
    return {"per5": float(slope * k), "ci_lo": float((slope - 1.96 * se) * k), "ci_hi": float((slope + 1.96 * se) * k),
            "traverses": int(y.size), "mean": float(y.mean())}


def _yardstick_ratio(rows: list[dict[str, Any]]) -> dict[str, float | None]:
    """The step-time ratio (last 10 % over 10-20 %) of CPU ms per env step in units of the
    chunk's yardstick (:func:`reference_cpu_ms`); None for runs recorded without it."""
    total = rows[-1]["env_steps"]

    def mean(a: float, b: float) -> float | None:
        sel = [r["cpu_ms_per_env_step"] / r["ref_cpu_ms"] for r in rows
               if a * total < r["env_steps"] <= b * total + 1e-9 and r.get("ref_cpu_ms")]
        return sum(sel) / len(sel) if sel else None

    a, b = mean(0.1, 0.2), mean(0.9, 1.0)
    return {"cpu_ref_10_20": a, "cpu_ref_last_10": b, "cpu_ref_step_ratio": b / a if a and b is not None else None}


def _summary(rows: list[dict[str, Any]], step_ms: np.ndarray, replay_times: list[float],
             episode_acc: list[tuple[int, int, int, int]], frozen: bool,
             replay_cpu: list[float], episode_em: list[int] | None = None, seed: int = 0,
             replay_seqs: list[int] | None = None) -> dict[str, Any]:
    first = next((r for r in rows if r["control_steps"] >= 0.1 * rows[-1]["control_steps"]), rows[0])
    half = rows[max(0, len(rows) // 2 - 1)]
    end = rows[-1]
    em_half, em_end = half["neurons"]["episodic"], end["neurons"]["episodic"]
    s = {
        "neurons_end": end["neurons"],
        "neurons_max": {k: max(r["neurons"][k] for r in rows) for k in end["neurons"]},
        "episodic_growth_second_half": (em_end - em_half) / em_end if em_end else 0.0,
        "ms_10_20": _window_mean(step_ms, 0.1, 0.2),
        "ms_last_10": _window_mean(step_ms, 0.9, 1.0),
        "replay_s_max": float(max(replay_times, default=0.0)),
        "replay_cpu_s_max": float(max(replay_cpu, default=0.0)),
        "replay_s_median": float(np.median(replay_times)) if replay_times else 0.0,
        "replay_cpu_s_median": float(np.median(replay_cpu)) if replay_cpu else 0.0,
        "replays_over_1s_wall": sum(t > TARGET_REPLAY_S for t in replay_times),
        "replays_over_1s_cpu": sum(t > TARGET_REPLAY_S for t in replay_cpu),
        "replay_sequences_max": max(replay_seqs or [], default=0),
        "replays": len(replay_times),
        "rss_after_warmup_mb": first["rss_mb"],
        "rss_end_mb": end["rss_mb"],
        "rss_max_mb": max(r["rss_mb"] for r in rows if r["control_steps"] >= first["control_steps"]),
        "rss_growth_mb": max(r["rss_mb"] for r in rows if r["control_steps"] >= first["control_steps"]) - first["rss_mb"],
        "nan": end["nan"],
        "traverses": end["traverses"],
    }
    s["step_ratio"] = s["ms_last_10"] / s["ms_10_20"] if s["ms_10_20"] > 0 else math.inf
    # the same ratio in CPU time (per chunk; wall time on a shared machine follows the load)
    total = rows[-1]["env_steps"]

    def cpu_mean(a: float, b: float) -> float | None:
        sel = [r["cpu_ms_per_env_step"] for r in rows if a * total < r["env_steps"] <= b * total + 1e-9]
        return sum(sel) / len(sel) if sel else None

    c1, c2 = cpu_mean(0.1, 0.2), cpu_mean(0.9, 1.0)
    s["cpu_ms_10_20"], s["cpu_ms_last_10"] = c1, c2
    s["cpu_step_ratio"] = c2 / c1 if c1 and c2 is not None else None
    s.update(_yardstick_ratio(rows))

    if len(episode_acc) >= 15:
        ref = episode_acc[5:10]
        tail = episode_acc[-max(5, len(episode_acc) // 10):]  # the last 10 % of the traverses (at least 5)
        s["acc_tr6_10"], s["loc_tr6_10"] = _pooled(ref, 0), _pooled(ref, 2)
        s["acc_last5"], s["loc_last5"] = _pooled(episode_acc[-5:], 0), _pooled(episode_acc[-5:], 2)
        s["last10pc_traverses"] = len(tail)
        s["acc_last10pc"], s["loc_last10pc"] = _pooled(tail, 0), _pooled(tail, 2)
        # end minus traverses 6-10 with 95 % bootstrap intervals over traverses
        s["acc_last5_minus_tr6_10"] = window_difference(episode_acc[-5:], ref, 0, seed)
        s["loc_last5_minus_tr6_10"] = window_difference(episode_acc[-5:], ref, 2, seed)
        s["acc_last10pc_minus_tr6_10"] = window_difference(tail, ref, 0, seed)
        s["loc_last10pc_minus_tr6_10"] = window_difference(tail, ref, 2, seed)
    checks = {
        "step_ratio": s["step_ratio"] <= TARGET_STEP_RATIO,
        "cpu_step_ratio": s["cpu_step_ratio"] is not None and s["cpu_step_ratio"] <= TARGET_STEP_RATIO,
        # the replay's own cost is its CPU time; wall time adds whatever else the machine runs
        "replay_cpu_max_1s": s["replay_cpu_s_max"] <= TARGET_REPLAY_S,
        "replay_wall_max_1s": s["replay_s_max"] <= TARGET_REPLAY_S,
        "rss_growth_50mb": s["rss_growth_mb"] < TARGET_RSS_MB,
        "no_nan": s["nan"] == 0,
    }
    em = episode_em or []
    if len(em) >= 10:  # issue 11: the last five traverses add < 5 % of the episodic layer
        s["episodic_last5_growth"] = (em[-1] - em[-6]) / em[-1] if em[-1] else 0.0
        s["episodic_last_traverses"] = em[-10:]
        s["episodic_trend_second_half"] = episodic_trend(em)
    if not frozen:
        checks["episodic_levels_off"] = s["episodic_growth_second_half"] < 0.05
    checks.update(_level_and_kept_checks(s, frozen))
    s["checks"] = checks
    return s


def _level_and_kept_checks(s: dict[str, Any], frozen: bool) -> dict[str, bool]:
    """The checks both summaries make from their figures: the episodic layer levels off (per
    traverse), place accuracy and localization kept, and the yardstick step ratio."""
    checks = {}
    if not frozen and "episodic_last5_growth" in s:
        checks["episodic_last5_under_5pc"] = s["episodic_last5_growth"] < 0.05
        if s["episodic_trend_second_half"] is not None:  # robust to traverse-to-traverse noise
            checks["episodic_trend_under_5pc"] = s["episodic_trend_second_half"]["per5"] < 0.05
    if s.get("acc_last5") is not None and s.get("acc_tr6_10") is not None:
        checks["place_acc_kept"] = s["acc_last5"] >= s["acc_tr6_10"]  # by the letter: point estimates
        checks["loc_kept"] = (s["loc_last5"] or 0.0) >= (s["loc_tr6_10"] or 0.0)
        for key, name in (("acc", "place_acc"), ("loc", "loc")):  # not shown worse: 0 inside or below the interval
            d = s[f"{key}_last10pc_minus_tr6_10"]
            if d is not None:
                checks[f"{name}_not_worse_95ci"] = d["ci_hi"] >= 0.0
    if s["cpu_ref_step_ratio"] is not None:  # the CPU ratio in units of the load-sensitive yardstick
        checks["cpu_ref_step_ratio"] = s["cpu_ref_step_ratio"] <= TARGET_STEP_RATIO
    return checks


def summarize_jsonl(path: str, frozen: bool | None = None) -> dict[str, Any]:
    """Target checks of the last run in a ``--jsonl`` file from its chunk lines alone, so a run
    cut off before its summary can still be read. Step times are chunk means (chunks have equal
    env steps), replays per chunk (longest, total); needs the per-traverse records.

    :param frozen: override the run's ``frozen`` setting (read from its start line if any).
    """
    with open(path) as f:
        lines = [json.loads(x) for x in f if x.strip()]
    starts = [i for i, x in enumerate(lines) if x.get("kind") == "start"]
    settings = lines[starts[-1]]["settings"] if starts else {}
    rows = [x for x in lines[starts[-1] if starts else 0:] if x.get("kind") == "chunk"]
    if not rows:
        raise ValueError(f"{path}: no chunk lines")
    frozen = bool(settings.get("frozen", False)) if frozen is None else frozen
    total = rows[-1]["env_steps"]

    def mean(key: str, a: float, b: float) -> float | None:
        sel = [r[key] for r in rows if a * total < r["env_steps"] <= b * total + 1e-9]
        return sum(sel) / len(sel) if sel else None

    first = next(r for r in rows if r["control_steps"] >= 0.1 * rows[-1]["control_steps"])
    after = [r for r in rows if r["control_steps"] >= first["control_steps"]]
    eps = [(t["place_hits"], t["place_n"], t["loc_hits"], t["loc_n"]) for r in rows for t in r.get("per_traverse", [])]
    em = [t["episodic"] for r in rows for t in r.get("per_traverse", [])]
    n_rep = sum(r["replays"] for r in rows)
    s: dict[str, Any] = {
        "settings": settings, "chunks": len(rows), "control_steps": rows[-1]["control_steps"],
        "traverses": rows[-1]["traverses"], "neurons_end": rows[-1]["neurons"],
        "neurons_max": {k: max(r["neurons"][k] for r in rows) for k in rows[-1]["neurons"]},
        "ms_10_20": mean("ms_per_env_step", 0.1, 0.2), "ms_last_10": mean("ms_per_env_step", 0.9, 1.0),
        "cpu_ms_10_20": mean("cpu_ms_per_env_step", 0.1, 0.2),
        "cpu_ms_last_10": mean("cpu_ms_per_env_step", 0.9, 1.0),
        "replays": n_rep, "replay_cpu_s_max": max(r["replay_cpu_s_max"] for r in rows),
        "replay_cpu_s_mean": sum(r.get("replay_cpu_s_total", 0.0) for r in rows) / n_rep if n_rep else 0.0,
        "replay_s_max": max(r["replay_s_max"] for r in rows),
        "replay_sequences_max": max(r.get("replay_sequences_max", 0) for r in rows),
        "rss_after_warmup_mb": first["rss_mb"], "rss_max_mb": max(r["rss_mb"] for r in after),
        "rss_end_mb": rows[-1]["rss_mb"], "nan": max(r["nan"] for r in rows),
        "load_range": [min(r["loadavg"] or 0.0 for r in rows), max(r["loadavg"] or 0.0 for r in rows)],
    }
    s["rss_growth_mb"] = s["rss_max_mb"] - s["rss_after_warmup_mb"]
    for w in ("", "cpu_"):
        a, b = s[f"{w}ms_10_20"], s[f"{w}ms_last_10"]
        s[f"{w}step_ratio"] = b / a if a and b is not None else None
    s.update(_yardstick_ratio(rows))
    if len(em) >= 10:
        s["episodic_last5_growth"] = (em[-1] - em[-6]) / em[-1] if em[-1] else 0.0
        s["episodic_per_traverse_range_second_half"] = [min(em[len(em) // 2:]), max(em[len(em) // 2:])]
        h = len(em) // 2
        s["episodic_mean_first_second_half"] = [float(np.mean(em[:h])), float(np.mean(em[h:]))]
        s["episodic_trend_second_half"] = episodic_trend(em)
    if len(eps) >= 15:
        ref, tail = eps[5:10], eps[-max(5, len(eps) // 10):]
        s["last10pc_traverses"] = len(tail)
        for k, key in ((0, "acc"), (2, "loc")):
            s[f"{key}_tr6_10"], s[f"{key}_last5"], s[f"{key}_last10pc"] = (
                _pooled(ref, k), _pooled(eps[-5:], k), _pooled(tail, k))
            s[f"{key}_last5_minus_tr6_10"] = window_difference(eps[-5:], ref, k, settings.get("seed", 0))
            s[f"{key}_last10pc_minus_tr6_10"] = window_difference(tail, ref, k, settings.get("seed", 0))
    checks = {
        "cpu_step_ratio": s["cpu_step_ratio"] is not None and s["cpu_step_ratio"] <= TARGET_STEP_RATIO,
        "step_ratio": s["step_ratio"] is not None and s["step_ratio"] <= TARGET_STEP_RATIO,
        "replay_cpu_max_1s": s["replay_cpu_s_max"] <= TARGET_REPLAY_S,
        "replay_wall_max_1s": s["replay_s_max"] <= TARGET_REPLAY_S,
        "rss_growth_50mb": s["rss_growth_mb"] < TARGET_RSS_MB, "no_nan": s["nan"] == 0,
    }
    checks.update(_level_and_kept_checks(s, frozen))
    s["checks"] = checks
    return s


def _row_line(r: dict[str, Any]) -> str:
    n = r["neurons"]
    acc = "-" if r["place_accuracy"] is None else f"{r['place_accuracy']:.3f}"
    loc = "-" if r["localization"] is None else f"{r['localization']:.3f}"
    return (f"{r['control_steps']:>10,d} {r['traverses']:>5d} {n['working']:>6d} {n['episodic']:>6d} "
            f"{n['semantic']:>5d} {r['ms_per_env_step']:>8.2f} {r['longest_step_ms']:>9.1f} "
            f"{r['replays']:>3d} {r['replay_s_max']:>7.3f} {r['replay_cpu_s_max']:>7.3f} {r['rss_mb']:>7.1f} "
            f"{r['nan']:>4d} {acc:>6s} {loc:>6s}")


HEADER = (f"{'control st':>10s} {'trav':>5s} {'WML':>6s} {'EML':>6s} {'SML':>5s} {'ms/step':>8s} "
          f"{'longest ms':>9s} {'rep':>3s} {'rep wall':>7s} {'rep CPU':>7s} {'RSS MB':>7s} {'NaN':>4s} {'acc':>6s} "
          f"{'loc':>6s}")


def table(results: dict[str, Any]) -> str:
    """Format :func:`run`'s results as a text table with the target checks."""
    st = results["settings"]
    lines = [f"soak: {st['control_steps']:,d} control steps, decision_interval {st['decision_interval']}, "
             f"{'frozen map' if st['frozen'] else 'learning'}, seed {st['seed']}, commit {st['commit']}",
             HEADER, "-" * len(HEADER)]
    lines += [_row_line(r) for r in results["rows"]]
    s = results["summary"]
    lines.append(f"mean env step ms: 10-20 % {s['ms_10_20']:.2f}, last 10 % {s['ms_last_10']:.2f} "
                 f"(ratio {s['step_ratio']:.2f}; CPU ratio "
                 f"{'-' if s['cpu_step_ratio'] is None else format(s['cpu_step_ratio'], '.2f')}; in yardstick units "
                 f"{'-' if s['cpu_ref_step_ratio'] is None else format(s['cpu_ref_step_ratio'], '.2f')})")
    lines.append(f"replay over {s['replays']} docks (at most {s.get('replay_sequences_max', 0)} sequences): "
                 f"CPU longest {s.get('replay_cpu_s_max', 0.0):.3f} s, median {s.get('replay_cpu_s_median', 0.0):.3f} s, "
                 f"{s.get('replays_over_1s_cpu', 0)} over 1 s; wall longest {s['replay_s_max']:.3f} s, median "
                 f"{s.get('replay_s_median', 0.0):.3f} s, {s.get('replays_over_1s_wall', 0)} over 1 s "
                 f"(wall includes the machine's other load)")
    lines.append(f"RSS {s['rss_after_warmup_mb']:.1f} -> {s['rss_end_mb']:.1f} MB "
                 f"(+{s['rss_growth_mb']:.1f}); NaN {s['nan']}; episodic growth over the second half "
                 f"{100 * s['episodic_growth_second_half']:.1f} %"
                 + (f", over the last five traverses {100 * s['episodic_last5_growth']:.1f} %"
                    if "episodic_last5_growth" in s else "")
                 + (f", trend over the second half {100 * t['per5']:+.1f} % per five traverses "
                    f"[{100 * t['ci_lo']:+.1f}, {100 * t['ci_hi']:+.1f}]"
                    if (t := s.get("episodic_trend_second_half")) else ""))
    if "acc_last5" in s:
        lines.append(f"place acc traverses 6-10 {s['acc_tr6_10']:.3f}, last 5 {s['acc_last5']:.3f}; "
                     f"localization 6-10 {s['loc_tr6_10']:.3f}, last 5 {s['loc_last5']:.3f}")
        parts = []
        for key, what in (("acc", "place acc"), ("loc", "localization")):
            d = s[f"{key}_last10pc_minus_tr6_10"]
            if d is not None:
                parts.append(f"{what} {d['diff']:+.3f} [{d['ci_lo']:+.3f}, {d['ci_hi']:+.3f}]")
        if parts:
            lines.append(f"last {s['last10pc_traverses']} traverses minus traverses 6-10 (95 % bootstrap "
                         f"interval over traverses): " + ", ".join(parts))
    lines.append("checks: " + ", ".join(f"{k} {'ok' if v else 'FAIL'}" for k, v in s["checks"].items()))
    lines.append(f"wall {results['wall_s']:.0f} s, CPU {results['cpu_s']:.0f} s")
    return "\n".join(lines)


if __name__ == "__main__":  # python -m dmarm_gym.bench.soak summarize PATH [--frozen]
    import sys

    args = sys.argv[1:]
    if len(args) < 2 or args[0] != "summarize" or any(a.startswith("-") and a != "--frozen" for a in args[1:]):
        print("usage: python -m dmarm_gym.bench.soak summarize PATH [--frozen]", file=sys.stderr)
        raise SystemExit(2)
    try:
        out = summarize_jsonl(next(a for a in args[1:] if a != "--frozen"), frozen=True if "--frozen" in args else None)
    except (OSError, ValueError, KeyError, StopIteration) as e:
        print(f"soak summarize: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    print(json.dumps(out, indent=1))
