"""Forgetting under the memory bounds: does floor A survive learning floor B?

``python -m dmarm_gym.experiments.forgetting [--only NAME ...] [--config NAME=JSON ...]
[--seed S] [--cache DIR] [--json]``

The forgetting experiment of ``dmarm reproduce`` (``reproduce.forgetting_experiment``) for
several DM-ARM *configurations* instead of several variants: learn 3 labelled traverses of
floor A (with a docked replay after each), test A on an unlabelled traverse of another world
seed with learning off, learn 3 traverses of floor B, test A again. All configurations see the
same recorded streams (``--cache DIR`` keeps them as ``.npz`` files between runs). One line per
configuration: place accuracy and localization (0.5 m) on A before and after B, and the
neurons per layer after B. ``docs/model.md`` ("Bounded growth", a second floor) has the table.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import numpy as np

#: named configurations (overrides of ``DMARM.default_config("soarin")``)
CONFIGS: dict[str, dict[str, Any] | None] = {
    "default": None,
    "EML irregular-first": {"episodic": {"eviction": "irregular-first"}},
    "WML/EML max_idle 30000": {"working": {"max_idle": 30_000}, "episodic": {"max_idle": 30_000}},
    "multi-floor (WML/EML max_idle 30000, EML irregular-first)": {
        "working": {"max_idle": 30_000}, "episodic": {"max_idle": 30_000, "eviction": "irregular-first"}},
    "WML/EML max_idle 20000, EML irregular-first": {
        "working": {"max_idle": 20_000}, "episodic": {"max_idle": 20_000, "eviction": "irregular-first"}},
    "replay budget 64": {"replay_budget": 64},
    "unbounded": {**{k: {"max_neurons": None, "max_idle": None, "probation_idle": None}
                     for k in ("working", "episodic", "semantic")}, "replay_budget": None},
}
FLOOR_A, FLOOR_B = "office", "office_b"
TRAVERSES_A = TRAVERSES_B = 3
LABEL_RATE = 0.04


def _save(stream: Any, path: str) -> None:
    np.savez(path, features=stream.features, poses=stream.poses, traverse=stream.traverse,
             regions=np.array([r or "" for r in stream.regions]),
             labels=np.array([lab or "" for lab in stream.labels]), info=json.dumps(stream.info))


def _load(path: str, floor: str, seed: int) -> Any:
    from dmarm_gym.experiments import runner

    with np.load(path, allow_pickle=False) as z:
        return runner.Stream(floor, seed, z["features"], z["poses"], [r or None for r in z["regions"].tolist()],
                             [lab or None for lab in z["labels"].tolist()], z["traverse"], json.loads(str(z["info"])))


def streams(seed: int = 0, cache: str | None = None) -> tuple[Any, Any, Any]:
    """The A-learning, B-learning and A-test streams (world seeds ``seed``, ``seed + 1``,
    ``seed + 10000``, as ``dmarm reproduce``), loaded from ``cache`` if there, else recorded."""
    from dmarm_gym.experiments import runner

    specs = (("a", FLOOR_A, TRAVERSES_A, seed, LABEL_RATE), ("b", FLOOR_B, TRAVERSES_B, seed + 1, LABEL_RATE),
             ("test", FLOOR_A, 1, seed + 10_000, 0.0))
    out = []
    for name, floor, n, s, rate in specs:
        path = os.path.join(cache, f"{name}.npz") if cache else None
        if path and os.path.exists(path):
            out.append(_load(path, floor, s))
            continue
        st = runner.record(floor, n, seed=s, label_rate=rate)
        if path:
            os.makedirs(cache, exist_ok=True)
            _save(st, path)
        out.append(st)
    return out[0], out[1], out[2]


def run(configs: dict[str, dict[str, Any] | None], seed: int = 0, cache: str | None = None) -> list[dict[str, Any]]:
    """Learn A, test A, learn B, test A for each named configuration; one row each."""
    from dmarm_gym.experiments import runner
    from dmarm_gym.world import Floor

    a, b, test = streams(seed, cache)
    labels = tuple(dict.fromkeys([*Floor.load(FLOOR_A).place_names, *Floor.load(FLOOR_B).place_names]))
    rows = []
    for name, cfg in configs.items():
        t0 = time.process_time()
        mem = runner.make_memory(labels, a.features.shape[1], "soarin", seed, cfg)
        runner.feed(a, mem, replay=True)
        before = runner.feed(test, mem, learn=False).metrics[0]
        runner.feed(b, mem, replay=True)
        after = runner.feed(test, mem, learn=False).metrics[0]
        rows.append({"name": name, "config": cfg, "seed": seed,
                     "acc_before": round(before.place_accuracy, 3), "acc_after": round(after.place_accuracy, 3),
                     "loc_before": round(before.localization[0.5], 3), "loc_after": round(after.localization[0.5], 3),
                     "neurons_after": dict(mem.n_neurons), "cpu_s": round(time.process_time() - t0, 1)})
    return rows


def _parse_config(text: str) -> tuple[str, dict[str, Any]]:
    name, sep, body = text.partition("=")
    if not sep or not name:
        raise ValueError(f"--config must be NAME=JSON, got {text!r}")
    try:
        cfg = json.loads(body)
    except json.JSONDecodeError as e:
        raise ValueError(f"--config {name}: not valid JSON ({e.msg})") from None
    if not isinstance(cfg, dict):
        raise ValueError(f"--config {name}: JSON must be an object, got {type(cfg).__name__}")
    return name, cfg


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dmarm_gym.experiments.forgetting", description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="*", default=None, help=f"named configurations ({', '.join(CONFIGS)})")
    ap.add_argument("--config", action="append", default=[], help="extra configuration NAME=JSON (repeatable)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cache", default=None, help="directory for the recorded streams")
    ap.add_argument("--json", action="store_true", help="print JSON lines only")
    args = ap.parse_args(argv)
    unknown = sorted(set(args.only or ()) - set(CONFIGS))
    if unknown:
        ap.error(f"unknown configuration(s) {unknown}; known: {list(CONFIGS)}")
    configs = {k: CONFIGS[k] for k in (args.only if args.only is not None else ([] if args.config else CONFIGS))}
    try:
        configs.update(_parse_config(c) for c in args.config)
    except ValueError as e:
        ap.error(str(e))
    if not configs:
        ap.error("no configuration to run")
    from dmarm_gym.memory import DMARM

    for name, cfg in configs.items():  # reject a bad configuration before recording anything
        try:
            DMARM(input_dim=4, config=cfg)
        except (TypeError, ValueError) as e:
            ap.error(f"configuration {name!r}: {e}")
    for row in run(configs, args.seed, args.cache):
        if args.json:
            print(json.dumps(row), flush=True)
        else:
            n = row["neurons_after"]
            print(f"{row['name']:<58} A after A {row['acc_before']:.3f}  after B {row['acc_after']:.3f}  "
                  f"loc after B {row['loc_after']:.3f}  WML/EML/SML {n['working']}/{n['episodic']}/{n['semantic']}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
