"""Build a small semantic map: drive the robot twice around the office floor with the paper's
region rules, learn with DM-ARM (replay at the dock), and write the map file, a picture of the
semantic map, a rendered top-down view of the world with the map drawn in, and a per-traverse
table to the output folder."""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``dmarm demo`` (those of ``dmarm map`` with demo defaults)."""
    from dmarm_gym.experiments import mapping

    mapping.add_arguments(parser, traverses=2, out="out/demo", logs=False)


def write_world_view(floor: str, seed: int, graph: object, out: Path) -> Path:
    """Render the world (robot on the dock, people) with the memory graph drawn in, as a PNG."""
    import matplotlib.image as mpimg

    from dmarm_gym.world import World

    world = World(floor=floor, seed=seed)
    try:
        img = world.render(mode="rgb_array", memory_graph=graph)
    finally:
        world.close()
    path = Path(out) / "world_view.png"
    tmp = path.with_name(path.name + ".tmp.png")
    mpimg.imsave(tmp, img)
    tmp.replace(path)
    return path


def run(args: argparse.Namespace) -> int:
    """Entry point of ``dmarm demo``."""
    from dmarm_gym.experiments import mapping

    t0 = time.perf_counter()
    live = mapping.LiveView(args.live_every) if args.live else None
    try:
        out = mapping.build_map(args.floor, args.traverses, args.seed, args.variant, args.out, args.label_rate,
                                replay=not args.no_replay, max_steps=args.max_steps, progress=not args.quiet,
                                live=live)
    finally:
        if live is not None:
            live.close()
    view = write_world_view(args.floor, args.seed, out["result"].memory.to_networkx(), out["paths"]["picture"].parent)
    if not args.quiet:
        print(mapping.format_table(out["result"].metrics))
        print(f"semantic map picture: {out['paths']['picture']}")
        print(f"world view with the map: {view}")
        print(f"map file (DMARM.load): {out['paths']['map']}")
        print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0
