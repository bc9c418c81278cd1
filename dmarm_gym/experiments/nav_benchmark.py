"""The navigation benchmark: does the semantic map decide the outcome? (``docs/results_nav.md``)

``python -m dmarm_gym.experiments.nav_benchmark --out runs/nav [--quick]`` does all of it and
can be re-run to resume (maps, models and episode files that exist are kept):

1. builds the map of each training floor (``dmarm map --traverses T --seed 0``: the floor's
   tour, then one more tour on which the user speaks the place rules) and of a held-out
   generated floor (:func:`dmarm_gym.world.floorgen.generate_floor`);
2. trains PPO on ``DMARMNav-v0`` over the training floors, with the map in the observation and
   without it (the same network, the map entries zeroed), for each training seed;
3. evaluates every policy (random, the fixed modes, the paper's region rule on the map's place,
   the map's rules, PPO with and without the map, the oracle) on the same episodes, whose seeds
   were not used in training, on every floor; the held-out floor measures generalization;
4. writes ``OUT/episodes.jsonl``, ``OUT/summary.json``, ``OUT/results_nav.md`` and plots.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["NavEpisode", "main", "run_episode"]

TRAIN_FLOORS: tuple[str, ...] = ("office_loop", "office_wings")
#: seed of the held-out generated floor
HELDOUT_SEED = 11
#: first evaluation episode seed (training resets never use these)
EVAL_SEED = 100_000
#: env settings of every run, written out so the runs do not change with the env's defaults:
#: the memory steps once per decision (0.5 s); links between map nodes within 0.6 m (the env's
#: default, as `dmarm navigate`; the runs up to commit 4ce2d83 pinned 0.4 m, which left gaps in
#: a 3-traverse map of generate_floor(11)'s north corridor: the oracle timed out on its north
#: and south corridors 10 of 10 times at 0.4 m, 4 of 4 arrived at 0.6 m; docs/nav.md)
BENCH_CONFIG: dict[str, Any] = {"memory_interval": 5, "near_link": 0.6}


@dataclass
class NavEpisode:
    """One evaluation episode of one policy."""

    policy: str
    floor: str
    seed: int
    goal: str
    start: str
    success: bool
    spl: float
    time_s: float
    budget_s: float
    distance_m: float
    shortest_m: float
    arrived: bool
    violation: str | None
    serious: bool
    fault_contacts: int
    ret: float


def run_episode(env: Any, policy: Any, seed: int, floor: str) -> NavEpisode:
    """Run ``policy`` for one episode of ``env`` (a DMARMNav env) reset with ``seed``."""
    obs, info = env.reset(seed=seed)
    policy.reset(seed=seed)
    ret = 0.0
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, r, term, trunc, info = env.step(int(np.asarray(action).reshape(())))
        ret += float(r)
        if term or trunc:
            break
    return NavEpisode(
        policy=policy.name, floor=floor, seed=int(seed), goal=info["goal"], start=info["start_place"],
        success=bool(info["is_success"]), spl=float(info["spl"]), time_s=float(info["time"]),
        budget_s=float(info["time_budget"]), distance_m=float(info["distance"]),
        shortest_m=float(info["shortest"]), arrived=bool(info["arrived"]), violation=info["violation"],
        serious=bool(info["serious_collision"]), fault_contacts=int(sum(info["episode_at_fault"].values())),
        ret=ret,
    )


# ------------------------------------------------------------------------------- maps
def build_floor_map(out: Path, floor: str, traverses: int, progress: bool = False) -> Path:
    """``dmarm map --floor FLOOR --traverses T --seed 0 --location-mismatch 0.5 --out
    OUT/maps/NAME`` (kept if present): the map with its spoken place rules."""
    from dmarm_gym.envs.nav import NAV_LOCATION_MISMATCH
    from dmarm_gym.experiments.mapping import MAP_FILE, build_map
    from dmarm_gym.experiments.place_rules import learn_rules
    from dmarm_gym.memory import DMARM
    from dmarm_gym.world import Floor

    name = Floor.load(floor).name
    folder = out / "maps" / name
    path = folder / MAP_FILE
    if not path.exists():
        build_map(floor, traverses, seed=0, out=folder, progress=progress,
                  location_mismatch=NAV_LOCATION_MISMATCH)
    mem = DMARM.load(path)
    if not mem.meta.get("place_rules"):      # a map from before rules were spoken: add them
        learn_rules(mem, floor, seed=0)
        mem.save(path)
    return path


def heldout_floor(out: Path, seed: int = HELDOUT_SEED) -> Path:
    """Write the generated held-out floor's JSON (kept if present) and return its path."""
    from dmarm_gym.world.floorgen import generate_floor

    path = out / "floors" / f"generated-{seed}.json"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        doc = generate_floor(seed)
        doc["name"] = f"generated-{seed}"
        path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def make_env(floor: str, map_path: Path, use_map: bool = True, **config: Any) -> Any:
    """A ``DMARMNav-v0`` env on ``floor`` with the saved map (frozen)."""
    from dmarm_gym.envs.nav import DMARMNavEnv

    return DMARMNavEnv(config={"floor": floor, "memory_path": str(map_path), "use_memory_obs": use_map,
                               **BENCH_CONFIG, **config})


# ------------------------------------------------------------------------------- training
def train_ppo(out: Path, floors: Sequence[tuple[str, Path]], seed: int, use_map: bool, timesteps: int,
              n_envs: int = 4, log: Callable[[str], None] = print) -> Path:
    """Train PPO (``training/algos.json`` settings) on the floors, envs spread over them;
    checkpoints every 10k steps, resumes from the last one. Returns the model path."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from dmarm_gym.training.algos import make_model, merge_config

    torch.set_num_threads(1)
    tag = f"ppo-{'map' if use_map else 'nomap'}-s{seed}"
    folder = out / "models" / tag
    final = folder / "model.zip"
    if final.exists():
        return final
    folder.mkdir(parents=True, exist_ok=True)

    def factory(i: int) -> Callable[[], Any]:
        floor, map_path = floors[i % len(floors)]
        return lambda: Monitor(make_env(floor, map_path, use_map), str(folder / f"monitor-{i}"),
                               info_keywords=("is_success",))

    venv = DummyVecEnv([factory(i) for i in range(n_envs)])
    venv.seed(seed)
    checkpoints = sorted(folder.glob("ckpt_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1]))
    cfg = merge_config("ppo")
    if checkpoints:
        model = PPO.load(checkpoints[-1], env=venv, device="cpu")
        done = int(checkpoints[-1].stem.split("_")[1])
        log(f"{tag}: resuming at {done} steps")
    else:
        model = make_model("ppo", venv, cfg["model"], seed=seed)
        done = 0
    t0 = time.time()
    model.learn(total_timesteps=max(0, timesteps - done), reset_num_timesteps=done == 0,
                callback=CheckpointCallback(max(10_000 // n_envs, 1), str(folder), name_prefix="ckpt"))
    model.save(final)
    log(f"{tag}: trained {timesteps} steps in {time.time() - t0:.0f} s")
    venv.close()
    return final


# ------------------------------------------------------------------------------- evaluation
def policies_for(env: Any, models: dict[str, list[Path]]) -> list[tuple[Any, bool]]:
    """(policy, uses_map_obs) pairs to evaluate on ``env``'s floor."""
    from dmarm_gym.agents.base import FixedModePolicy, RandomPolicy
    from dmarm_gym.agents.nav import MapRulePolicy, OraclePolicy, RegionRulePolicy
    from dmarm_gym.agents.sb3 import SB3Policy

    out: list[tuple[Any, bool]] = [
        (RandomPolicy(seed=0), True),
        (FixedModePolicy("avoid"), True),
        (FixedModePolicy("fast"), True),
        (FixedModePolicy("wall"), True),
        (RegionRulePolicy().bind(env), True),
        (MapRulePolicy().bind(env), True),
        (OraclePolicy().bind(env), True),
    ]
    for tag, paths in models.items():
        for p in paths:
            pol = SB3Policy.load("ppo", str(p))
            pol.name = f"{tag}/{p.parent.name.rsplit('-', 1)[1]}"
            out.append((pol, tag == "ppo-map"))
    return out


def evaluate_floor(out: Path, floor: str, map_path: Path, models: dict[str, list[Path]], episodes: int,
                   log: Callable[[str], None] = print) -> list[NavEpisode]:
    """Every policy on the same ``episodes`` seeds of ``floor``; resumes from ``OUT/episodes/``."""
    from dmarm_gym.world import Floor

    name = Floor.load(floor).name
    path = out / "episodes" / f"{name}.jsonl"
    path.parent.mkdir(parents=True, exist_ok=True)
    done: dict[tuple[str, int], NavEpisode] = {}
    if path.exists():
        for line in path.read_text(encoding="utf-8").splitlines():
            if line.strip():
                e = NavEpisode(**json.loads(line))
                done[(e.policy, e.seed)] = e
    envs = {True: make_env(floor, map_path, True), False: make_env(floor, map_path, False)}
    seeds = [EVAL_SEED + i for i in range(episodes)]
    with path.open("a", encoding="utf-8") as fh:
        for policy, uses_map in policies_for(envs[True], models):
            env = envs[uses_map]
            if hasattr(policy, "bind"):
                policy.bind(env)
            t0 = time.time()
            for s in seeds:
                if (policy.name, s) in done:
                    continue
                e = run_episode(env, policy, s, name)
                done[(policy.name, s)] = e
                fh.write(json.dumps(asdict(e)) + "\n")
                fh.flush()
            ok = np.mean([done[(policy.name, s)].success for s in seeds])
            log(f"{name}: {policy.name:>22s} success {ok:.2f} ({time.time() - t0:.0f} s)")
    for env in envs.values():
        env.close()
    return [done[k] for k in sorted(done, key=lambda k: (k[0], k[1])) if k[1] in seeds]


# ------------------------------------------------------------------------------- report
def _interval(values: Sequence[float]) -> dict[str, float]:
    from dmarm_gym.training.evaluate import mean_interval

    return mean_interval(values)


def summarise(episodes: Sequence[NavEpisode]) -> dict[str, dict[str, Any]]:
    """Per floor and policy: success, SPL, time, violations, at-fault contacts per 100 m."""
    out: dict[str, dict[str, Any]] = {}
    for floor in sorted({e.floor for e in episodes}):
        rows: dict[str, Any] = {}
        for pol in sorted({e.policy for e in episodes if e.floor == floor}):
            es = [e for e in episodes if e.floor == floor and e.policy == pol]
            dist = sum(e.distance_m for e in es)
            ok = [e for e in es if e.success]
            rows[pol] = {
                "episodes": len(es),
                "success": _interval([float(e.success) for e in es]),
                "spl": float(np.mean([e.spl for e in es])),
                "time_s": float(np.mean([e.time_s for e in ok])) if ok else math.nan,
                "violations": int(sum(e.violation is not None for e in es)),
                "slow_violations": int(sum(e.violation == "slow" for e in es)),
                "timeouts": int(sum((not e.arrived) and e.violation is None and not e.serious for e in es)),
                "serious": int(sum(e.serious for e in es)),
                "fault_per_100m": 100.0 * sum(e.fault_contacts for e in es) / dist if dist > 0 else math.nan,
            }
        out[floor] = rows
    return out


def ppo_gap(episodes: Sequence[NavEpisode], floors: Sequence[str]) -> dict[str, Any]:
    """PPO with the map minus PPO without it, success paired by (floor, episode seed); each
    side's success of an episode is its mean over training seeds."""
    def per_episode(prefix: str) -> dict[tuple[str, int], float]:
        acc: dict[tuple[str, int], list[float]] = {}
        for e in episodes:
            if e.floor in floors and e.policy.startswith(prefix + "/"):
                acc.setdefault((e.floor, e.seed), []).append(float(e.success))
        return {k: float(np.mean(v)) for k, v in acc.items()}

    a, b = per_episode("ppo-map"), per_episode("ppo-nomap")
    keys = sorted(set(a) & set(b))
    diff = _interval([a[k] - b[k] for k in keys])
    return {"pairs": len(keys), "difference": diff,
            "with_map": float(np.mean([a[k] for k in keys])) if keys else math.nan,
            "without_map": float(np.mean([b[k] for k in keys])) if keys else math.nan}


#: order of the policies in tables and plots (PPO seeds are pooled under their prefix)
ORDER: tuple[str, ...] = ("random", "fixed:avoid", "fixed:wall", "fixed:fast", "fuzzy-region", "map-rules",
                          "ppo-nomap", "ppo-map", "oracle")


def pooled(episodes: Sequence[NavEpisode], floor: str, name: str) -> dict[str, float]:
    """Success of ``name`` on ``floor``: for PPO the mean over training seeds with a 95 %
    interval over the seeds' success rates; for the others over episodes."""
    es = [e for e in episodes if e.floor == floor and (e.policy == name or e.policy.startswith(name + "/"))]
    seeds = sorted({e.policy for e in es})
    if name.startswith("ppo") and len(seeds) > 1:
        return _interval([float(np.mean([e.success for e in es if e.policy == p])) for p in seeds])
    return _interval([float(e.success) for e in es])


def plot(episodes: Sequence[NavEpisode], floors: Sequence[str], path: Path) -> Path:
    """Success per policy and floor (PPO pooled over training seeds, interval over seeds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in ORDER if any(e.policy == n or e.policy.startswith(n + "/") for e in episodes)]
    fig, ax = plt.subplots(figsize=(9.5, 4.4), constrained_layout=True)
    width = 0.8 / max(len(floors), 1)
    x = np.arange(len(names))
    for j, floor in enumerate(floors):
        st = [pooled(episodes, floor, n) for n in names]
        m = np.array([r["mean"] for r in st])
        lo = np.clip(np.array([r["low"] for r in st]), 0, 1)
        hi = np.clip(np.array([r["high"] for r in st]), 0, 1)
        ax.bar(x + (j - (len(floors) - 1) / 2) * width, m, width,
               yerr=np.vstack([np.clip(m - lo, 0, None), np.clip(hi - m, 0, None)]), capsize=2, label=floor)
    ax.set_xticks(x)
    ax.set_xticklabels(names, rotation=25, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title("DMARMNav-v0: success (95 % interval: over episodes; PPO: over training seeds)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_training(models: Path | Sequence[Path], path: Path, window: int = 50) -> Path | None:
    """Training success (running mean over ``window`` episodes) against steps, per PPO run;
    with several model folders (a run resumed into another output folder), a run's monitor
    files are joined in the order of the folders."""
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folders = [models] if isinstance(models, Path) else list(models)
    names = sorted({p.name for m in folders for p in m.glob("ppo-*") if p.is_dir()})
    if not names:
        return None
    fig, ax = plt.subplots(figsize=(7.5, 4.0), constrained_layout=True)
    for name in names:
        rows = []
        for m in folders:
            part = []
            for f in (m / name).glob("monitor-*.monitor.csv"):
                lines = f.read_text(encoding="utf-8").splitlines()[1:]
                part += [(float(r["t"]), int(r["l"]), r["is_success"] == "True") for r in csv.DictReader(lines)]
            rows += sorted(part)
        if not rows:
            continue
        run = Path(name)
        steps = np.cumsum([r[1] for r in rows])
        ok = np.array([r[2] for r in rows], dtype=np.float64)
        k = min(window, len(ok))
        smooth = np.convolve(ok, np.ones(k) / k, mode="valid")
        ax.plot(steps[k - 1:], smooth, color="tab:blue" if "-map-" in run.name else "tab:orange",
                label=run.name, alpha=0.8)
    ax.set_xlabel("training steps (decisions, 4 envs)")
    ax.set_ylabel(f"training success (last {window} episodes)")
    ax.set_ylim(0, 1)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title("PPO on DMARMNav-v0: with the map (blue) and without (orange)", fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_report(out: Path, episodes: Sequence[NavEpisode], train_floors: Sequence[str], heldout: str,
                 meta: dict[str, Any]) -> Path:
    """``OUT/summary.json``, ``OUT/results_nav.md`` (tables) and ``OUT/nav_success.png``."""
    summary = summarise(episodes)
    gap = ppo_gap(episodes, train_floors)
    gen = {}
    for tag in ("ppo-map", "map-rules"):
        def rate(floors: Sequence[str], tag: str = tag) -> float:
            es = [e for e in episodes if e.floor in floors and (e.policy == tag or e.policy.startswith(tag + "/"))]
            return float(np.mean([e.success for e in es])) if es else math.nan
        train, held = rate(train_floors), rate([heldout])
        gen[tag] = {"train": train, "heldout": held, "kept": held / train if train > 0 else math.nan}
    (out / "summary.json").write_text(json.dumps({"meta": meta, "summary": summary, "ppo_gap": gap,
                                                  "generalization": gen}, indent=1, default=float), encoding="utf-8")
    plot(episodes, list(summary), out / "nav_success.png")
    plot_training(out / "models", out / "nav_training.png")
    lines = [f"Command: `{meta['command']}` at commit `{meta['commit']}`, {meta['date']}.", ""]
    for floor, rows in summary.items():
        lines += [f"### {floor}", "",
                  "| policy | episodes | success (95 % CI) | SPL | time s (successes) | slow violations | "
                  "timeouts | serious | at-fault contacts / 100 m |",
                  "|---|---:|---|---:|---:|---:|---:|---:|---:|"]
        for pol, r in rows.items():
            s = r["success"]
            lines.append(f"| {pol} | {r['episodes']} | {s['mean']:.2f} ({max(s['low'], 0):.2f}-{min(s['high'], 1):.2f}) | "
                         f"{r['spl']:.2f} | {r['time_s']:.1f} | {r['slow_violations']} | {r['timeouts']} | "
                         f"{r['serious']} | {r['fault_per_100m']:.2f} |")
        lines.append("")
    lines += ["### Success per policy, PPO pooled over training seeds", "",
              "| policy | " + " | ".join(summary) + " |", "|---|" + "---|" * len(summary)]
    for name in ORDER:
        cells = []
        for floor in summary:
            r = pooled(episodes, floor, name)
            cells.append("-" if r["n"] == 0 else f"{r['mean']:.2f} ({max(r['low'], 0):.2f}-{min(r['high'], 1):.2f})")
        if any(c != "-" for c in cells):
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("")
    d = gap["difference"]
    lines += ["### PPO with the map minus PPO without it (training floors)", "",
              f"{gap['pairs']} episodes paired by (floor, seed), success averaged over training seeds: "
              f"with map {gap['with_map']:.2f}, without {gap['without_map']:.2f}, difference "
              f"{d['mean']:+.2f} (95 % CI {d['low']:+.2f} to {d['high']:+.2f}).", "",
              "### Generalization to the held-out generated floor", "",
              "| policy | success on training floors | on the held-out floor | kept |", "|---|---:|---:|---:|"]
    for tag, g in gen.items():
        lines.append(f"| {tag} | {g['train']:.2f} | {g['heldout']:.2f} | {g['kept']:.2f} |")
    path = out / "results_nav.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _commit() -> str:
    import subprocess

    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True, cwd=Path(__file__).parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    """Run (or resume) the benchmark."""
    import sys

    from dmarm_gym.cliargs import non_negative_int, positive_int

    parser = argparse.ArgumentParser(prog="python -m dmarm_gym.experiments.nav_benchmark", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="runs/nav", help="output folder (default: runs/nav)")
    parser.add_argument("--floors", nargs="+", default=list(TRAIN_FLOORS), help="training floors")
    parser.add_argument("--traverses", type=positive_int, default=5, help="map traverses (default: 5)")
    parser.add_argument("--train-seeds", type=non_negative_int, default=3, help="PPO seeds per variant (default: 3)")
    parser.add_argument("--timesteps", type=positive_int, default=60_000, help="PPO steps per run (default: 60000)")
    parser.add_argument("--episodes", type=positive_int, default=40, help="evaluation episodes per floor (default: 40)")
    parser.add_argument("--heldout-seed", type=non_negative_int, default=HELDOUT_SEED)
    parser.add_argument("--quick", action="store_true", help="a smoke run: 1 traverse, 1 seed, 512 steps, 3 episodes")
    parser.add_argument("--stage", choices=("all", "maps", "train", "eval", "report"), default="all",
                        help="run one stage only (to spread training runs over processes; default: all)")
    parser.add_argument("--only", nargs=2, metavar=("SEED", "VARIANT"), default=None,
                        help="with --stage train: one run, VARIANT 'map' or 'nomap'")
    parser.add_argument("--eval-floor", default=None, help="with --stage eval: one floor only")
    parser.add_argument("--no-ppo", action="store_true", help="with --stage eval: the rule policies only")
    args = parser.parse_args(argv)
    if args.quick:
        args.traverses, args.train_seeds, args.timesteps, args.episodes = 1, 1, 512, 3
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = print
    maps = [(f, build_floor_map(out, f, args.traverses)) for f in args.floors]
    held = heldout_floor(out, args.heldout_seed)
    held_map = build_floor_map(out, str(held), args.traverses)
    log("maps: " + ", ".join(str(p) for _, p in maps) + f", held-out {held_map}")
    if args.stage == "maps":
        return 0
    models: dict[str, list[Path]] = {"ppo-map": [], "ppo-nomap": []}
    if args.stage == "train" and args.only is not None:
        seed, variant = int(args.only[0]), args.only[1]
        if variant not in ("map", "nomap"):
            raise SystemExit(f"--only VARIANT must be 'map' or 'nomap', got {variant!r}")
        train_ppo(out, maps, seed, variant == "map", args.timesteps, log=log)
        return 0
    if args.stage in ("all", "train", "eval", "report") and not (args.stage == "eval" and args.no_ppo):
        for seed in range(args.train_seeds):
            for use_map in (True, False):
                if args.stage in ("eval", "report"):
                    path = out / "models" / f"ppo-{'map' if use_map else 'nomap'}-s{seed}" / "model.zip"
                    if not path.exists():
                        raise SystemExit(f"{path} is missing: run --stage train first")
                else:
                    path = train_ppo(out, maps, seed, use_map, args.timesteps, log=log)
                models["ppo-map" if use_map else "ppo-nomap"].append(path)
    if args.stage == "train":
        return 0
    from dmarm_gym.world import Floor

    episodes: list[NavEpisode] = []
    for floor, map_path in [*maps, (str(held), held_map)]:
        if args.eval_floor is not None and Floor.load(floor).name != args.eval_floor:
            continue
        episodes += evaluate_floor(out, floor, map_path, models, args.episodes, log=log)
    if args.stage == "eval":
        return 0

    meta = {"command": "python -m dmarm_gym.experiments.nav_benchmark " + " ".join(sys.argv[1:] if argv is None else argv),
            "commit": _commit(), "date": time.strftime("%Y-%m-%d"), "traverses": args.traverses,
            "train_seeds": args.train_seeds, "timesteps": args.timesteps, "episodes": args.episodes}
    report = write_report(out, episodes, [Floor.load(f).name for f, _ in maps], Floor.load(str(held)).name, meta)
    log(report.read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
