"""Arrivals of ``dmarm navigate`` with default options, on the maps ``dmarm map`` builds.

For each floor: build the map as the README does (``dmarm map --traverses 5``, seed 0), then
drive from the dock to every place on the map for each world seed, frozen map, default options
(``navigate`` with its CLI defaults). Prints a table (place x floor: arrivals / runs, SPL against
the shortest drivable path from the floor plan, median time) and writes ``arrivals.json`` and ``arrivals.md`` into ``--out``.

Run: ``python -m dmarm_gym.experiments.navigation --out out/nav`` (``--quick``: 3 seeds;
``--floors office office_b office_loop office_wings`` for every bundled floor, ``--jobs N``:
parallel processes, ``--reuse-maps``: keep the maps already in ``--out``, ``--resume``: also keep
the rows already measured). Rows are appended to ``arrivals.jsonl`` as they come.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["arrival_rows", "arrival_table", "main"]


def arrival_rows(map_path: str | Path, floor: str, seeds: Sequence[int], places: Sequence[str] | None = None,
                 max_time: float = 240.0, progress: bool = True,
                 on_row: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """One row per (place, seed): ``navigate`` from the dock of ``floor`` on the frozen map
    (``on_row`` is called with each row as it is measured)."""
    from dmarm_gym.agents.navigate import map_places, navigate
    from dmarm_gym.memory import DMARM
    from dmarm_gym.navigation.metrics import FloorDistances

    names = list(places) if places is not None else map_places(DMARM.load(map_path))
    geo = FloorDistances(floor)
    dock = geo.floor.dock[:2]
    rows = []
    for place in names:
        shortest = geo.distance(dock, place)
        for seed in seeds:
            r = navigate(map_path, place, floor=floor, seed=int(seed), max_time=max_time)
            rows.append({"floor": floor, "place": place, "seed": int(seed), "arrived": bool(r["arrived"]),
                         "in_place": bool(r["in_place"]), "reason": r["reason"], "time": float(r["time"]),
                         "distance": float(r["distance"]), "shortest": shortest,
                         "spl": (float(r["arrived"] and r["in_place"]) * shortest / max(shortest, r["distance"])
                                 if shortest > 0 else None),
                         "collisions": int(sum(r["collisions"].values()))})
            if on_row is not None:
                on_row(rows[-1])
            if progress:
                print(f"  {floor:>9} {place:>12} seed {seed:>3}: {r['reason']:>11} {r['time']:6.1f} s",
                      file=sys.stderr, flush=True)
    return rows


def arrival_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table: per floor and place, arrivals, arrivals in the true region, SPL (success =
    arrived in the true region; places that hold the dock have no SPL), median time."""
    lines = ["| floor | place | arrived | in the place (ground truth) | SPL | median time s | collisions |",
             "|---|---|---:|---:|---:|---:|---:|"]

    def mean_spl(sel: list[dict[str, Any]]) -> str:
        vals = [r["spl"] for r in sel if r.get("spl") is not None]
        return f"{statistics.fmean(vals):.2f}" if vals else "-"

    keys = sorted({(r["floor"], r["place"]) for r in rows})
    for floor, place in keys:
        sel = [r for r in rows if r["floor"] == floor and r["place"] == place]
        n = len(sel)
        arrived = sum(r["arrived"] for r in sel)
        inside = sum(r["in_place"] for r in sel)
        times = [r["time"] for r in sel if r["arrived"]]
        med = f"{statistics.median(times):.1f}" if times else "-"
        coll = sum(r["collisions"] for r in sel)
        lines.append(f"| {floor} | {place} | {arrived}/{n} | {inside}/{n} | {mean_spl(sel)} | {med} | {coll} |")
    total = len(rows)
    lines.append(f"| all | all | {sum(r['arrived'] for r in rows)}/{total} | "
                 f"{sum(r['in_place'] for r in rows)}/{total} | {mean_spl(rows)} | | "
                 f"{sum(r['collisions'] for r in rows)} |")
    return "\n".join(lines)


def _floor_map(floor: str, out: str, traverses: int, reuse: bool) -> str:
    """Build (or, with ``reuse``, keep) the README's map of ``floor`` in ``out/map-FLOOR``."""
    from dmarm_gym.experiments.mapping import build_map

    folder = Path(out) / f"map-{floor}"
    map_path = folder / "map.npz"
    if not (reuse and map_path.is_file()):
        map_path = build_map(floor, traverses, seed=0, out=folder, progress=False)["paths"]["map"]
    return str(map_path)


def _place_rows(map_path: str, floor: str, place: str, seeds: Sequence[int], out: str) -> list[dict[str, Any]]:
    """The rows of one place, each appended to ``out/arrivals.jsonl`` as it is measured."""
    log = Path(out) / "arrivals.jsonl"

    def append(row: dict[str, Any]) -> None:
        with log.open("a", encoding="utf-8") as fh:
            fh.write(json.dumps(row) + "\n")

    return arrival_rows(map_path, floor, seeds, places=[place], on_row=append) if seeds else []


def _pool_map(jobs: int, fn: Callable[..., Any], tasks: list[tuple[Any, ...]]) -> list[Any]:
    if jobs > 1 and len(tasks) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(min(jobs, len(tasks))) as pool:
            return list(pool.map(fn, *zip(*tasks, strict=True)))
    return [fn(*t) for t in tasks]


def main(argv: Sequence[str] | None = None) -> int:
    """Build the README's maps, run the arrivals, print and write the table."""
    from dmarm_gym.agents.navigate import map_places
    from dmarm_gym.memory import DMARM

    p = argparse.ArgumentParser(prog="python -m dmarm_gym.experiments.navigation", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="out/nav", help="output folder (default: out/nav)")
    p.add_argument("--floors", nargs="+", default=["office", "office_b"], help="floors (default: office office_b)")
    p.add_argument("--seeds", type=int, default=20, help="world seeds 0..N-1 per place (default: 20)")
    p.add_argument("--traverses", type=int, default=5, help="traverses of the mapping run (default: 5)")
    p.add_argument("--quick", action="store_true", help="3 seeds, for a smoke run")
    p.add_argument("--jobs", type=int, default=1,
                   help="parallel processes: one map per floor, then one place at a time each (default: 1)")
    p.add_argument("--reuse-maps", action="store_true", help="use the maps already in --out (map-FLOOR/map.npz)")
    p.add_argument("--resume", action="store_true",
                   help="keep the rows already in --out/arrivals.jsonl and measure only the missing ones")
    args = p.parse_args(argv)
    if args.seeds < 1 or args.traverses < 1 or args.jobs < 1:
        p.error("--seeds, --traverses and --jobs must be >= 1")
    seeds = list(range(3 if args.quick else args.seeds))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "arrivals.jsonl"
    done: list[dict[str, Any]] = []
    if args.resume and log.is_file():
        done = [json.loads(line) for line in log.read_text(encoding="utf-8").splitlines() if line.strip()]
    elif log.exists():
        log.unlink()
    t0 = time.perf_counter()
    maps = _pool_map(args.jobs, _floor_map, [(f, str(out), args.traverses, args.reuse_maps or args.resume)
                                             for f in args.floors])
    have = {(r["floor"], r["place"], r["seed"]) for r in done}
    # seeds in chunks of 5, every place's first chunk before any second: a cut-off run still
    # covers every place (and --resume completes it)
    places = [(m, f, place) for f, m in zip(args.floors, maps, strict=True) for place in map_places(DMARM.load(m))]
    chunks = [seeds[i:i + 5] for i in range(0, len(seeds), 5)]
    tasks = [(m, f, place, [s for s in chunk if (f, place, s) not in have], str(out))
             for chunk in chunks for m, f, place in places]
    rows = done + [r for part in _pool_map(args.jobs, _place_rows, tasks) for r in part]
    order = {f: i for i, f in enumerate(args.floors)}
    rows = sorted((r for r in rows if r["floor"] in order and r["seed"] in seeds),
                  key=lambda r: (order[r["floor"]], r["place"], r["seed"]))
    table = arrival_table(rows)
    print(table)
    (out / "arrivals.json").write_text(json.dumps({"argv": list(sys.argv[1:] if argv is None else argv),
                                                   "wall_seconds": time.perf_counter() - t0, "rows": rows},
                                                  indent=1), encoding="utf-8")
    (out / "arrivals.md").write_text(table + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
