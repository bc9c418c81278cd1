"""Benchmark of the fuzzy behaviours: ``python -m dmarm_gym.control.bench [--quick] [--json]``.

Measures lookup-table build time, ``Behaviours.command`` cost, scikit-fuzzy's own cost and
the accuracy of the fast evaluation against scikit-fuzzy. Exposes ``run(quick) -> dict`` and
``table(results) -> str`` like the suites of :mod:`dmarm_gym.bench`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings

import numpy as np

from dmarm_gym.control.behaviours import _TABLES, TABLE_REFINE, Behaviours, Mode, rulebase
from dmarm_gym.control.fuzzy import LookupTable


def _scan(n: int = 180, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A corridor-like synthetic scan: walls 0.5 m right and 1.5 m left, 240 deg field."""
    angles = np.radians(np.linspace(-120.0, 120.0, n))
    s = np.sin(angles)
    with np.errstate(divide="ignore"):
        r = np.where(s < 0, -0.5 / s, np.where(s > 0, 1.5 / s, np.inf))
    r = np.where(r <= 5.6, r, np.inf)
    return r + np.random.default_rng(seed).normal(0, 0.01, n), angles


def _best_us(fn, n: int, repeats: int = 5) -> float:
    """Best-of-``repeats`` mean CPU cost of ``fn()`` in microseconds (robust to a noisy machine)."""
    fn()
    best = float("inf")
    for _ in range(repeats):
        t = time.process_time()
        for _ in range(n // repeats):
            fn()
        best = min(best, (time.process_time() - t) / (n // repeats))
    return best * 1e6


def run(quick: bool = False) -> dict:
    """Measured figures per mode (times in seconds unless the key says otherwise).

    Build times are CPU seconds with the disk cache bypassed; per-call costs are best-of-5
    CPU time (``time.process_time``).
    """
    from skfuzzy import control as ctrl

    n_sk = 20 if quick else 100
    n_table = 2000 if quick else 20000
    n_calls = 2000 if quick else 20000
    rng = np.random.default_rng(0)
    ranges, angles = _scan()
    beh = Behaviours()
    out: dict = {}
    for mode in Mode:
        rb = rulebase(mode)
        t = time.process_time()
        tab = LookupTable(rb, refine=TABLE_REFINE[rb.name])
        build = time.process_time() - t
        _TABLES[mode] = tab            # command() below uses this fresh table
        cmd_us = _best_us(lambda m=mode: beh.command(m, ranges, angles, 0.1, 3.0), n_calls)
        lut_us = _best_us(lambda t=tab: t(0.3, 0.5, 1.0, 0.1, 3.0), n_calls)
        lo = np.array([v.low for v in rb.inputs])
        hi = np.array([v.high for v in rb.inputs])
        xs = lo + (hi - lo) * rng.random((n_sk, len(lo)))
        sim = ctrl.ControlSystemSimulation(rb.to_skfuzzy())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            t = time.process_time()
            ref = np.array([rb.skfuzzy_compute(xi, sim) for xi in xs])
            sk_ms = (time.process_time() - t) / n_sk * 1e3
        vec_err = np.abs(rb.evaluate(xs) - ref)
        tab_sk = np.abs(tab.batch(xs) - ref)
        xt = lo + (hi - lo) * rng.random((n_table, len(lo)))
        tab_err = np.abs(tab.batch(xt) - rb.evaluate(xt))
        out[mode.name] = {
            "rules": len(rb.rules), "grid_points": tab.size, "build_s": build,
            "command_us": cmd_us, "table_lookup_us": lut_us, "skfuzzy_compute_ms": sk_ms,
            "n_skfuzzy": n_sk, "vectorised_vs_skfuzzy_max": vec_err.max(axis=0).tolist(),
            "table_vs_skfuzzy_mean": tab_sk.mean(axis=0).tolist(),
            "table_vs_skfuzzy_max": tab_sk.max(axis=0).tolist(),
            "n_table": n_table, "table_err_mean": tab_err.mean(axis=0).tolist(),
            "table_err_p99": np.quantile(tab_err, 0.99, axis=0).tolist(),
            "table_err_max": tab_err.max(axis=0).tolist(),
        }
    return out


def table(results: dict) -> str:
    """Human-readable table of :func:`run` results."""
    head = ("mode  | rules | grid    | build s | command us | lookup us | skfuzzy ms | "
            "vec-sk max (v, w) | table-sk mean (v, w) | table err p99 (v, w) | table err max (v, w)")
    lines = [head, "-" * len(head)]
    for m, r in results.items():
        def f(k: str, r: dict = r) -> str:
            return "{:.4f}, {:.4f}".format(*r[k])

        lines.append(f"{m:5s} | {r['rules']:5d} | {r['grid_points']:7d} | {r['build_s']:7.2f} | "
                     f"{r['command_us']:10.1f} | {r['table_lookup_us']:9.1f} | "
                     f"{r['skfuzzy_compute_ms']:10.1f} | {f('vectorised_vs_skfuzzy_max'):17s} | "
                     f"{f('table_vs_skfuzzy_mean'):20s} | {f('table_err_p99'):19s} | "
                     f"{f('table_err_max')}")
    return "\n".join(lines)


def traverses(seeds: range = range(10)) -> dict:
    """Paper switching on "office": one traverse per seed (limit: route length / 0.2 m/s)."""
    from dmarm_gym.control.route import RouteFollower, paper_switch, run_traverse
    from dmarm_gym.world import World

    rows = []
    for seed in seeds:
        world = World("office", seed=seed)
        limit = RouteFollower(world).length / 0.2
        t = time.process_time()
        r = run_traverse(world, paper_switch, max_time=limit)
        rows.append({"seed": seed, "success": r.success, "time": r.time, "limit": limit,
                     "collisions": r.collisions, "path_length": r.path_length,
                     "mode_shares": r.mode_shares, "cpu_s": time.process_time() - t})
    return {"rows": rows}


def traverse_table(res: dict) -> str:
    """Table of :func:`traverses`."""
    lines = ["seed | ok | time s | limit s | wall/furn/person | path m | AVOID/WALL/FAST | cpu s"]
    for r in res["rows"]:
        c, m = r["collisions"], r["mode_shares"]
        lines.append(f"{r['seed']:4d} | {'y' if r['success'] else 'n':2s} | {r['time']:6.1f} | "
                     f"{r['limit']:7.1f} | {c['wall']}/{c['furniture']}/{c['person']:<10d} | "
                     f"{r['path_length']:6.1f} | {m['AVOID']:.2f}/{m['WALL']:.2f}/{m['FAST']:.2f}"
                     f"    | {r['cpu_s']:.1f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command line: print the table (or JSON)."""
    p = argparse.ArgumentParser(prog="python -m dmarm_gym.control.bench", description=__doc__)
    p.add_argument("--quick", action="store_true", help="fewer samples")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--traverse", action="store_true",
                   help="also drive 10 office traverses with the paper's region rules")
    a = p.parse_args(argv)
    res = run(quick=a.quick)
    if a.traverse:
        trav = traverses()
        if a.json:
            res = {"behaviours": res, "traverses": trav}
        else:
            print(traverse_table(trav))
            print()
    if a.json:
        json.dump(res, sys.stdout, indent=2)
        print()
    else:
        print(table(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
