"""Drive the simulated robot to a named place using a saved semantic map.

Loads the map (``dmarm map`` / ``DMARM.save``), puts the robot on the floor's dock, localises
it on the map (the node nearest its pose, or the episodic BMU with ``--localise memory``),
plans the shortest path on the topological map to a node well inside the place (``--goal
centre``: its central node, ``--goal nearest``: its nearest labelled node) with
``dmarm_gym.navigation`` and follows it with the fuzzy behaviours. Prints whether it arrived (exit code 0) or not (exit code 1) and the true
region at the end. Unknown place names list the known ones.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dmarm_gym.agents.base import MODE_NAMES, mode_index
from dmarm_gym.cliargs import check_output_file, non_negative_int, positive_float


def map_places(memory: Any) -> list[str]:
    """Place names that label at least one node of ``memory``'s topological map."""
    graph = memory.to_networkx()
    return sorted({d.get("label") for _, d in graph.nodes(data=True) if d.get("label")})


def check_place(memory: Any, place: str) -> str:
    """Return ``place`` if some map node carries that label.

    :raises ValueError: naming the unknown place and listing the known ones.
    """
    if not isinstance(place, str):
        raise TypeError(f"place must be a str, got {type(place).__name__}")
    known = map_places(memory)
    if place not in known:
        raise ValueError(f"unknown place {place!r}; places on this map: {', '.join(known) or '(none)'}")
    return place


def navigate(
    map_path: str | os.PathLike,
    place: str,
    floor: str = "office",
    seed: int = 0,
    max_time: float = 240.0,
    modes: Mapping[str, str | int] | None = None,
    world_config: Mapping[str, Any] | None = None,
    goal: str = "inside",
    localise: str = "pose",
    video: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """Drive from the dock of ``floor`` to ``place`` on the frozen map in ``map_path``.

    :param map_path: a saved :class:`dmarm_gym.memory.DMARM` map.
    :param place: destination place name (a label on the map).
    :param floor: floor the map was built on (bundled name or JSON path).
    :param seed: seed of the world (people).
    :param max_time: give up after this many simulated seconds.
    :param modes: place name -> mode name/index for the behaviours (places it does not name:
        fast in corridor-like places, obstacle avoidance elsewhere).
    :param goal: ``"inside"`` drives to the nearest node well inside the place (see
        :meth:`dmarm_gym.navigation.TopoPlanner.place_goal`), ``"centre"`` to the place's most
        central node, ``"nearest"`` to the nearest node with the label (may stop at the
        place's border).
    :param localise: ``"pose"`` (map node nearest the true pose, the role SLAM plays in the
        paper) or ``"memory"`` (the episodic BMU).
    :param video: write the drive, one frame per control step with a status bar, to this
        file (mp4, or gif by suffix); the result gets ``video``.
    :return: the result of :func:`dmarm_gym.navigation.navigate_to` plus ``place``, ``map``
        and ``in_place`` (ground truth: the true region at the end is ``place``).
    :raises ValueError: unknown place (lists the known ones), missing or corrupt map file.

    ``localise="sequence"`` localises with the map's own localizer
    (:class:`dmarm_gym.memory.localize.Localizer`): started at the dock, then only the
    world's odometry and the memory.
    """
    from dmarm_gym.memory import DMARM
    from dmarm_gym.navigation import navigate_to
    from dmarm_gym.world import Floor, World

    path = Path(map_path)
    if not path.is_file():
        raise ValueError(f"map file not found: {str(map_path)!r}")
    if goal not in ("inside", "centre", "nearest"):
        raise ValueError(f"goal must be 'inside', 'centre' or 'nearest', got {goal!r}")
    if localise not in ("pose", "memory", "sequence"):
        raise ValueError(f"localise must be 'pose', 'memory' or 'sequence', got {localise!r}")
    floor_obj = Floor.load(floor)
    memory = DMARM.load(path)
    recorded = memory.meta.get("floor")   # maps saved before the field existed record none
    if recorded is not None and recorded != floor_obj.name:
        raise ValueError(f"map {str(map_path)!r} was built on floor {recorded!r}, not on {floor_obj.name!r} "
                         f"(pass --floor {recorded})")
    check_place(memory, place)
    mode_map = None if modes is None else {str(k): mode_index(v) for k, v in modes.items()}
    world = World(floor=floor_obj, config=None if world_config is None else dict(world_config), seed=seed)
    try:
        world.reset(seed=seed)
        memory.reset_context()
        frames: list[Any] = []
        on_step = None
        if video is not None:
            graph = memory.to_networkx()
            frames.append(world.render("rgb_array", graph, status=[f"t {world.time:6.1f} s   to: {place}", ""]))

            def on_step(state: dict[str, Any]) -> None:
                believed = "unknown" if state["place"] is None else f"{state['place']} ({state['confidence']:.2f})"
                frames.append(world.render("rgb_array", state["graph"], status=[
                    f"t {world.time:6.1f} s   mode: {MODE_NAMES[state['mode']]}   place: {believed}   "
                    f"region: {world.region or '-'}",
                    f"goal: {state['goal']} (node {state['goal_node']})   driven {state['distance']:.1f} m   "
                    f"episodic neurons {memory.n_neurons['episodic']}"]))
        result = navigate_to(world, memory, place, max_time=max_time, learn=False, modes=mode_map,
                             goal=goal, localise=localise, on_step=on_step)
        if video is not None:
            from dmarm_gym.world.video import write_video

            result["video"] = str(write_video(frames, video, fps=1.0 / float(world.config["dt"])))
    finally:
        world.close()
    result.update(place=place, map=str(path), goal=goal, in_place=result["region"] == place)
    return result


def _parse_modes(items: list[str]) -> dict[str, str] | None:
    if not items:
        return None
    out = {}
    for item in items:
        place, sep, mode = item.rpartition("=")
        if not sep or not place:
            raise ValueError(f"--mode expects PLACE=MODE, got {item!r}")
        mode_index(mode)
        out[place] = mode
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the ``dmarm navigate`` options."""
    parser.add_argument("--to", required=True, metavar="PLACE", help='destination place name, e.g. "rest area"')
    parser.add_argument("--map", required=True, metavar="FILE", help="saved map (dmarm map / DMARM.save)")
    parser.add_argument("--floor", default="office", help="floor the map was built on (default: office)")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="seed of the world (default: 0)")
    parser.add_argument("--max-time", type=positive_float, default=240.0,
                        help="give up after this many seconds (default: 240)")
    parser.add_argument("--mode", action="append", default=[], metavar="PLACE=MODE",
                        help=f"behaviour per place, MODE in {', '.join(MODE_NAMES)} (repeatable)")
    parser.add_argument("--goal", choices=("inside", "centre", "nearest"), default="inside",
                        help="drive to the nearest node well inside the place, to its central node or to "
                             "its nearest labelled node (default: inside)")
    parser.add_argument("--localise", choices=("pose", "memory", "sequence"), default="pose",
                        help="localise on the node nearest the true pose, on the episodic BMU or with the "
                             "map's localizer from the dock on odometry (default: pose)")
    parser.add_argument("--json", default=None, metavar="FILE", help="also write the result as JSON")
    parser.add_argument("--video", default=None, metavar="FILE",
                        help="film the drive at the control rate with a status bar (mp4; .gif by suffix)")


def run(args: argparse.Namespace) -> int:
    """Run ``dmarm navigate``; exit code 0 if the robot arrived, 1 otherwise."""
    if not (math.isfinite(args.max_time) and args.max_time > 0):
        raise ValueError(f"--max-time must be finite and > 0, got {args.max_time}")
    if args.json:   # before driving: a folder, or a path under a file
        check_output_file(args.json, "--json")
    if args.video:
        check_output_file(args.video, "--video")
    modes = _parse_modes(args.mode)
    result = navigate(args.map, args.to, floor=args.floor, seed=args.seed, max_time=args.max_time,
                      modes=modes, goal=args.goal, localise=args.localise, video=args.video)
    verdict = "arrived at" if result["arrived"] else f"did not reach ({result['reason']})"
    print(
        f"{verdict} {args.to!r} in {result['time']:.1f} s, {result['distance']:.1f} m driven, "
        f"{len(result['path_nodes'])} nodes planned, collisions {result['collisions']}, "
        f"ended in region {result['region']!r} (ground truth)"
    )
    if result.get("video"):
        print(f"video: {result['video']}")
    if args.json:
        target = Path(args.json)
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(target.name + ".tmp")
        tmp.write_text(json.dumps(result, indent=2, default=str), encoding="utf-8")
        os.replace(tmp, target)
    return 0 if result["arrived"] else 1
