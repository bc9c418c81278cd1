"""Explore a floor for N traverses with DM-ARM, docking and replaying after each, then save the
map file, a picture of the semantic map and a per-traverse table (CSV and printed)."""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path
from typing import Any

from dmarm_gym.cliargs import (
    check_output_dir,
    check_output_file,
    fraction,
    non_negative_int,
    positive_int,
)

#: metres: ``dmarm map`` builds location-coherent episodic nodes (``config["location_mismatch"]``,
#: docs/model.md): a node stores where it won, not a mean of look-alike places, so paths on the
#: map stay in free space (``dmarm navigate``); None is the paper's episodic layer
MAP_LOCATION_MISMATCH: float = 0.5

#: the episodic layer of a map built for navigation keeps neurons that never became regular:
#: with the lifelong default (``probation_idle`` 2500 learning steps, issue #11) a room the tour
#: visits once per traverse (office_loop's meeting rooms, about 2,700 steps apart) loses the
#: neurons at its door between visits, and ``dmarm navigate`` could not reach either meeting room
#: (0/2 each; 2/2 with this setting, office_loop, world seeds 0-1), and has room for every
#: neuron of a 5-traverse tour: at the lifelong cap of 1,000 the least recently fired neurons go,
#: which on a generated floor were all of the place the tour visits first (its west corridor:
#: no node left; 5 traverses grow 2,615 episodic neurons on office_loop, 3,043 on generate_floor(11))
MAP_EPISODIC: dict[str, Any] = {"probation_idle": None, "max_neurons": 4000}

#: file names written into the output folder
MAP_FILE = "map.npz"
PICTURE_FILE = "semantic_map.png"
TABLE_FILE = "traverses.csv"


def add_arguments(parser: argparse.ArgumentParser, traverses: int = 3, out: str = "out/map",
                  logs: bool = True) -> None:
    """Register the options of ``dmarm map`` (also used by ``dmarm demo`` with other defaults)."""
    parser.add_argument("--floor", default="office", help="bundled floor name or floor JSON path (default: office)")
    parser.add_argument("--traverses", type=positive_int, default=traverses,
                        help=f"number of traverses (default: {traverses})")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="world and memory seed (default: 0)")
    parser.add_argument("--out", default=out, help=f"output folder (default: {out})")
    parser.add_argument("--variant", choices=("soarin", "gamma-gwr"), default="soarin",
                        help="memory layer type (default: soarin)")
    parser.add_argument("--label-rate", type=fraction, default=None,
                        help="share of steps that carry a text label (default: 0.04)")
    parser.add_argument("--no-replay", action="store_true", help="do not replay while docked")
    parser.add_argument("--max-steps", type=positive_int, default=None, help="step limit per traverse")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    parser.add_argument("--live", action="store_true",
                        help="show the map growing in a window while the robot drives")
    parser.add_argument("--live-every", type=int, default=5, metavar="N",
                        help="with --live: draw every N control steps (default: 5)")
    if logs:  # dmarm map --log FILE: a map from a real robot log (experiments/logs_cli.py)
        from dmarm_gym.experiments.logs_cli import add_map_arguments

        add_map_arguments(parser)


def format_table(metrics: list[Any]) -> str:
    """Human-readable per-traverse table (one row per :class:`TraverseMetrics`)."""
    head = f"{'trav':>4} {'steps':>6} {'time s':>7} {'coll':>4} {'WM':>5} {'EM':>5} {'SM':>5} " \
           f"{'MQE':>7} {'loc.1':>6} {'loc.5':>6} {'place':>6} {'done':>4}"
    lines = [head, "-" * len(head)]
    for m in metrics:
        lines.append(
            f"{m.traverse + 1:>4} {m.steps:>6} {m.sim_time:>7.1f} {m.collisions:>4} {m.neurons_working:>5} "
            f"{m.neurons_episodic:>5} {m.neurons_semantic:>5} {m.mqe:>7.4f} {m.localization[0.1]:>6.3f} "
            f"{m.localization[0.5]:>6.3f} {m.place_accuracy:>6.3f} {'yes' if m.completed else 'NO':>4}"
        )
    return "\n".join(lines)


def write_rows(path: str | Path, rows: list[dict[str, Any]]) -> None:
    """Write dict rows as CSV (columns from the first row), atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        if rows:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    tmp.replace(path)


class LiveView:
    """A window that shows the world and the growing map (``dmarm map --live``).

    :param every: draw every this many control steps; the map graph is rebuilt every
        ``4 * every`` steps (``memory.to_networkx`` is the costly part).
    :param mode: ``"human"`` (a window) or ``"rgb_array"`` (frames kept in :attr:`frames`).
    """

    def __init__(self, every: int = 5, mode: str = "human") -> None:
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"--live-every must be an int >= 1, got {every!r}")
        self.every, self.mode = every, mode
        self.steps = 0
        self.frames: list[Any] = []
        self._graph: Any = None
        self._world: Any = None

    def __call__(self, world: Any, memory: Any, r: Any) -> None:
        self.steps += 1
        self._world = world
        if self.steps % self.every:
            return
        if self._graph is None or self.steps % (4 * self.every) == 0:
            self._graph = memory.to_networkx()
        n = memory.n_neurons
        believed = "unknown" if r.label is None else f"{r.label} ({float(r.confidence):.2f})"
        status = [f"t {world.time:6.1f} s   region: {world.region or '-'}   place: {believed}",
                  f"neurons W/E/S {n['working']}/{n['episodic']}/{n['semantic']}   step {self.steps}"]
        frame = world.render(self.mode, self._graph, status=status)
        if frame is not None:
            self.frames.append(frame)

    def close(self) -> None:
        if self._world is not None:
            self._world.close()


def build_map(floor: str = "office", traverses: int = 3, seed: int = 0, variant: str = "soarin",
              out: str | Path = "out/map", label_rate: float | None = None, replay: bool = True,
              max_steps: int | None = None, progress: bool = True, title: str | None = None,
              live: Any = None, location_mismatch: float | None = MAP_LOCATION_MISMATCH,
              rules: bool = True) -> dict[str, Any]:
    """Explore, save the map, the picture and the table into ``out``.

    :param location_mismatch: the memory's ``config["location_mismatch"]`` (metres; None: off).
    :param rules: on a floor that has place rules (:func:`dmarm_gym.envs.rules.default_rules`),
        one more tour with the map frozen follows, on which the user speaks them
        (:func:`dmarm_gym.experiments.place_rules.learn_rules`); they are saved with the map.

    :return: dict with ``result`` (:class:`~dmarm_gym.experiments.runner.ExploreResult`) and the
        written ``paths`` (map, picture, table, summary).
    """
    from dmarm_gym.experiments import plots, runner
    from dmarm_gym.world import Floor

    out = check_output_dir(out, "out")   # before the work: a file, or a folder under a file
    for name in (MAP_FILE, PICTURE_FILE, TABLE_FILE, "summary.json"):
        check_output_file(out / name, "out")
    fl = Floor.load(floor)
    res = runner.explore(floor, traverses, seed=seed, variant=variant, replay=replay,
                         label_rate=runner.DEFAULT_LABEL_RATE if label_rate is None else label_rate,
                         progress=progress, max_steps=max_steps, record=False, live=live,
                         memory_config={"location_mismatch": location_mismatch, "episodic": dict(MAP_EPISODIC)})
    from dmarm_gym.envs.rules import default_rules

    if rules and default_rules(fl):
        from dmarm_gym.experiments.place_rules import learn_rules

        learn_rules(res.memory, fl, seed=seed, max_steps=max_steps)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"map": out / MAP_FILE, "picture": out / PICTURE_FILE, "table": out / TABLE_FILE,
             "summary": out / "summary.json"}
    res.memory.meta["floor"] = fl.name   # `dmarm navigate` refuses the map on another floor
    res.memory.save(paths["map"])
    last = res.metrics[-1]
    plots.save_semantic_map(
        paths["picture"], fl, res.memory.to_networkx(), res.memory.labels,
        title or (f"{variant} semantic map, {fl.name}, {traverses} traverse(s), seed {seed}: "
                  f"{last.neurons_episodic} episodic neurons"),
    )
    write_rows(paths["table"], [m.row() for m in res.metrics])
    summary = {"floor": fl.name, "traverses": traverses, "seed": seed, "variant": variant,
               "replay": replay, "location_mismatch": location_mismatch, "stream_digest": res.digest, "neurons": res.memory.n_neurons,
               "traverse_metrics": [m.row() for m in res.metrics]}
    paths["summary"].write_text(json.dumps(summary, indent=1, default=float), encoding="utf-8")
    return {"result": res, "paths": paths}


def _location_mismatch(args: argparse.Namespace) -> float | None:
    """``--location-mismatch`` (registered with the log options): None -> the simulated-floor
    default, 0 -> off.

    :raises ValueError: a negative or non-finite value.
    """
    lm = getattr(args, "location_mismatch", None)
    if lm is None:
        return MAP_LOCATION_MISMATCH
    if not (math.isfinite(lm) and lm >= 0):
        raise ValueError(f"--location-mismatch must be >= 0 metres, got {lm!r}")
    return float(lm) or None


def run(args: argparse.Namespace) -> int:
    """Entry point of ``dmarm map``."""
    if getattr(args, "log", None) is not None:
        from dmarm_gym.experiments.logs_cli import run_map

        return run_map(args)
    live = LiveView(args.live_every) if args.live else None
    try:
        out = build_map(args.floor, args.traverses, args.seed, args.variant, args.out, args.label_rate,
                        replay=not args.no_replay, max_steps=args.max_steps, progress=not args.quiet,
                        live=live, location_mismatch=_location_mismatch(args))
    finally:
        if live is not None:
            live.close()
    if not args.quiet:
        print(format_table(out["result"].metrics))
        for key, p in out["paths"].items():
            print(f"{key:>8}: {p}")
    return 0
