"""Localization on a frozen map of the simulated office: DM-ARM's episodic BMU, the sequence
filter (:mod:`dmarm_gym.memory.localize`) and the raw 1-NN reference, overall and per region.

``python -m dmarm_gym.experiments.localization [--quick] [--json]`` prints the table of
``docs/model.md`` ("Beyond the paper": sequence localization).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np

from dmarm_gym.experiments import runner


def record_odometry(floor: str, traverses: int, seed: int, label_rate: float = 0.0,
                    max_steps: int | None = None,
                    scans: list[np.ndarray] | None = None) -> tuple[runner.Stream, np.ndarray]:
    """:func:`runner.record` plus the world's noisy odometry pose ``(n, 3)`` at every sample
    (and, into ``scans`` when given, the raw ranges of every sample)."""
    from dmarm_gym.control import paper_switch

    rules = runner.region_rules()
    odo: list[np.ndarray] = []

    def switch(world: Any) -> Any:  # called once per sample, right after it is yielded
        odo.append(np.asarray(world.odometry, dtype=float))
        if scans is not None:
            scans.append(world.scan())
        return paper_switch(world, rules)

    rec = runner._Recorder(floor, seed)
    for item in runner.drive(floor, traverses, seed, label_rate, None, max_steps, switch=switch):
        if isinstance(item, runner.TraverseEnd):
            rec.info.append(item.info)
        else:
            rec.add(item.traverse, item.x, item.pose, item.region, item.label)
    stream = rec.finish()
    if scans is not None:
        del scans[len(stream):]
    return stream, np.asarray(odo)[: len(stream)]


def odometry_steps(odo: np.ndarray, traverse: np.ndarray | None = None) -> np.ndarray:
    """Distance travelled between consecutive odometry poses (0 at the first sample and at
    each traverse start)."""
    d = np.zeros(odo.shape[0])
    d[1:] = np.hypot(*np.diff(odo[:, :2], axis=0).T)
    if traverse is not None:
        d[1:][np.diff(traverse) != 0] = 0.0
    return d


def heading_robust(stream: runner.Stream, scans: np.ndarray) -> np.ndarray:
    """The sim input with its min-pooled range bins replaced by a range histogram
    (:class:`~dmarm_gym.world.scan_features.ScanFeatures` ``"hist"``; the texture histogram,
    already heading-robust, is kept)."""
    from dmarm_gym.world.scan_features import ScanFeatures
    from dmarm_gym.world.world import _DEFAULT_CONFIG

    laser, bins = _DEFAULT_CONFIG["laser"], int(_DEFAULT_CONFIG["features"]["range_bins"])
    hist = ScanFeatures(int(laser["n_beams"]), float(laser["max_range"]), kind="hist").batch(scans)
    return np.hstack([hist, stream.features[:, bins:]])


def _nn(X: np.ndarray, P: np.ndarray, Y: np.ndarray, chunk: int = 512) -> np.ndarray:
    xx = np.einsum("ij,ij->i", X, X)
    idx = np.concatenate([np.argmin(xx[None, :] - 2.0 * Y[a:a + chunk] @ X.T, axis=1)
                          for a in range(0, Y.shape[0], chunk)])
    return P[idx, :2]


def run_localizer(mem: Any, X: np.ndarray, odo: np.ndarray, start: Any = None, method: str = "auto",
                  **options: Any) -> tuple[np.ndarray, float]:
    """Frozen run of :class:`~dmarm_gym.memory.localize.Localizer` over ``X`` with odometry
    poses ``odo``: ``(n, 2)`` estimates (NaN unknown) and the mean seconds per update."""
    from dmarm_gym.memory.localize import Localizer

    loc = Localizer(mem, method=method, **options)
    loc.reset(pose=start)
    mem.reset_context()
    est = np.full((X.shape[0], 2), np.nan)
    spent = 0.0
    for i in range(X.shape[0]):
        r = mem.step(X[i], learn=False)
        t = time.perf_counter()
        e = loc.update(r, x=X[i], odometry=odo[i])
        spent += time.perf_counter() - t
        est[i] = (e.x, e.y)
    mem.reset_context()
    return est, spent / max(1, X.shape[0])


def paired_cost(mem: Any, X: np.ndarray, odo: np.ndarray, start: Any = None, method: str = "auto",
                steps: int = 1000) -> dict[str, float]:
    """Median seconds of a frozen memory step and of the :class:`Localizer` update after it,
    interleaved in one loop (a ratio that survives a noisy machine)."""
    from dmarm_gym.memory.localize import Localizer

    loc = Localizer(mem, method=method)
    loc.reset(pose=start)
    mem.reset_context()
    n = min(steps + 20, X.shape[0])
    a, b = [], []
    for i in range(n):
        t0 = time.perf_counter()
        r = mem.step(X[i], learn=False)
        t1 = time.perf_counter()
        loc.update(r, x=X[i], odometry=odo[i])
        if i >= 20:                       # warm-up: the model is built on the first update
            a.append(t1 - t0)
            b.append(time.perf_counter() - t1)
    mem.reset_context()
    step, upd = float(np.median(a)), float(np.median(b))
    return {"frozen_step_us": round(step * 1e6, 1), "update_us": round(upd * 1e6, 1),
            "ratio": round((step + upd) / step, 2)}


#: the maps of the experiment: (name, feature set, location_mismatch)
MAPS: tuple[tuple[str, str, float | None], ...] = (
    ("paper EML", "sim", None),
    ("location_mismatch=0.25 m", "sim", 0.25),
    ("location_mismatch=0.25 m, hist features", "hist", 0.25),
)


def run(seed: int = 0, train_traverses: int = 3, max_steps: int | None = None,
        maps: tuple[tuple[str, str, float | None], ...] = MAPS, progress: bool = False,
        global_seeds: int = 6) -> dict[str, Any]:
    """Learn ``train_traverses`` of the office (labels, poses, replay), freeze, localize an
    unseen traverse (new seed). Rows: method, loc at 0.1 / 0.25 / 0.5 / 1 m, per region 0.5 m.

    Methods per map: the episodic BMU, the graph filter with odometry, the particle filter
    started at the dock (the known start pose of every traverse) and without a start pose
    (global; on the location-coherent sim map also with particle seeds ``1 .. global_seeds-1``). References: raw 1-NN on the same features, and the share of test steps with a
    training pose within each radius (the ceiling of any estimate that returns a stored
    training location)."""
    from dmarm_gym.experiments.logs import localize, rates
    from dmarm_gym.world import Floor

    t0 = time.time()
    tr_scans: list[np.ndarray] = []
    te_scans: list[np.ndarray] = []
    train, _ = record_odometry("office", train_traverses, seed, label_rate=runner.DEFAULT_LABEL_RATE,
                               max_steps=max_steps, scans=tr_scans)
    test, odo = record_odometry("office", 1, seed + 10_000, max_steps=max_steps, scans=te_scans)
    floor = Floor.load("office")
    labels = tuple(floor.place_names)
    truth = test.poses[:, :2]
    dock = tuple(float(v) for v in floor.dock)  # every traverse starts docked
    reg = np.array([r if r is not None else "" for r in test.regions])
    disp = odometry_steps(odo, test.traverse)
    radii = (0.1, 0.25, 0.5, 1.0)
    feats = {"sim": (train.features, test.features),
             "hist": (heading_robust(train, np.asarray(tr_scans)), heading_robust(test, np.asarray(te_scans)))}
    rows = []

    def add(name: str, est: np.ndarray, neurons: int | None, us: float | None = None) -> None:
        row: dict[str, Any] = {"method": name, "episodic_neurons": neurons,
                               "us_per_update": None if us is None else round(us * 1e6, 1),
                               **rates(est, truth, radii=radii)}
        for g in labels:
            row[f"loc_0.5_{g}"] = rates(est, truth, reg == g, radii=(0.5,))["loc_0.5"]
        rows.append(row)
        if progress:
            print(f"  {name}: {row['loc_0.5']:.3f}", file=sys.stderr, flush=True)

    # ceiling: the nearest training pose to the true test pose (no estimator returning a
    # stored training location does better)
    P = train.poses[:, :2]
    near = np.concatenate([np.argmin(((truth[a:a + 512, None, :] - P[None]) ** 2).sum(-1), axis=1)
                           for a in range(0, truth.shape[0], 512)])
    add("ceiling: nearest training pose (oracle)", P[near], None)
    add("1-NN on raw features (reference)", _nn(feats["sim"][0], train.poses, feats["sim"][1]), None)
    add("1-NN on hist features (reference)", _nn(feats["hist"][0], train.poses, feats["hist"][1]), None)
    cost: dict[str, dict[str, dict[str, float]]] = {}
    for tag, fk, lm in maps:
        Xtr, Xte = feats[fk]
        stream = runner.Stream(train.floor, train.seed, Xtr, train.poses, train.regions, train.labels,
                               train.traverse, train.info)
        mem = runner.make_memory(labels, Xtr.shape[1], "soarin", seed, config={"location_mismatch": lm})
        runner.feed(stream, mem, replay=True, progress=progress)
        n_em = mem.n_neurons["episodic"]
        add(f"DM-ARM episodic BMU, {tag}", localize(mem, Xte, "bmu")[0], n_em)
        add(f"DM-ARM graph filter + odometry, {tag}",
            localize(mem, Xte, "filter", displacements=disp)[0], n_em)
        cost[tag] = {"particles": paired_cost(mem, Xte, odo, start=dock),
                     "graph": paired_cost(mem, Xte, odo, method="graph")}
        est, us = run_localizer(mem, Xte, odo, start=dock)
        add(f"DM-ARM particles from the dock, {tag}", est, n_em, us)
        est, us = run_localizer(mem, Xte, odo, method="particles")
        add(f"DM-ARM particles, no start pose, {tag}", est, n_em, us)
        if lm is not None and fk == "sim":   # global localization: the spread over particle seeds
            for ps in range(1, global_seeds):
                est, us = run_localizer(mem, Xte, odo, method="particles", particle_options={"seed": ps})
                add(f"DM-ARM particles, no start pose, particle seed {ps}, {tag}", est, n_em, us)
    return {"seed": seed, "train_steps": len(train), "test_steps": len(test), "rows": rows,
            "cost": cost,
            "seconds": round(time.time() - t0, 1)}


def _table(res: dict[str, Any]) -> str:
    from dmarm_gym.world import Floor

    regions = Floor.load("office").place_names
    head = ["method", "EM neurons", "0.1 m", "0.25 m", "0.5 m", "1 m", *(f"0.5 m {g}" for g in regions)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" + "---:|" * (len(head) - 1)]
    for r in res["rows"]:
        vals = [r["method"], "-" if r["episodic_neurons"] is None else str(r["episodic_neurons"]),
                *(f"{r[f'loc_{x:g}']:.3f}" for x in (0.1, 0.25, 0.5, 1.0)),
                *(f"{r[f'loc_0.5_{g}']:.3f}" for g in regions)]
        lines.append("| " + " | ".join(vals) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dmarm_gym.experiments.localization",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--traverses", type=int, default=3, help="learning traverses (default 3)")
    ap.add_argument("--quick", action="store_true", help="smoke run: 1 traverse, 400 steps")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--progress", action="store_true", help="rows on stderr as they come")
    a = ap.parse_args(argv)
    res = run(a.seed, 1 if a.quick else a.traverses, 400 if a.quick else None, progress=a.progress)
    print(json.dumps(res, indent=1) if a.json else _table(res)
          + "\n\nfrozen step + update / frozen step (medians, interleaved): "
          + "; ".join(f"{k}: particles {v['particles']['ratio']}x, graph {v['graph']['ratio']}x"
                      for k, v in res["cost"].items()) + f"\n{res['seconds']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
