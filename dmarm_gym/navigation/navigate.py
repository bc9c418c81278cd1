"""Drive the simulated robot to a named place using DM-ARM's topological map.

Backs ``dmarm navigate --to "rest area"``: localise on the map (the node nearest the pose, or
the episodic BMU), plan on ``memory.to_networkx()`` to a node well inside the place, and follow
the path's stored locations with the fuzzy behaviours until the robot is near the goal node.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from dmarm_gym.navigation.follow import PathFollower
from dmarm_gym.navigation.planner import TopoPlanner

__all__ = ["label_evidence", "navigate_to"]

#: ``goal`` values of :func:`navigate_to`
GOALS = ("inside", "centre", "nearest")


def label_evidence(memory: Any) -> dict[Any, str]:
    """Episodic node id -> the place it was told most often (its own label votes).

    These are the nodes that were BMU when the user named the place, so their label is
    evidence rather than read from the nearest look-alike in feature space. Empty for a
    memory without per-node votes (maps saved before they existed).
    """
    em = getattr(memory, "em", None)
    labels = tuple(getattr(memory, "labels", ()) or ())
    if em is None or not labels:
        return {}
    try:
        votes = np.asarray(em.extra("votes"))[:, : len(labels)]
    except (KeyError, ValueError, AttributeError):
        return {}
    ids = np.asarray(em.ids).tolist()
    total = votes.sum(axis=1)
    best = votes.argmax(axis=1)
    top = votes.max(axis=1)
    return {nid: labels[int(b)] for nid, t, b, m in zip(ids, total.tolist(), best.tolist(), top.tolist(), strict=True)
            if t > 0 and m > t / 2}           # a strict majority of the node's own votes


def _world_of(env_or_world: Any) -> Any:
    base = getattr(env_or_world, "unwrapped", env_or_world)
    world = getattr(base, "world", base)
    for attr in ("step", "scan", "features", "pose", "laser"):
        if not hasattr(world, attr):
            raise TypeError(
                f"env_or_world must be a World or an env with a .world, got {type(env_or_world).__name__}"
            )
    return world


def _sequence_localizer(memory: Any, start: Any) -> Any:
    """``localise="sequence"``: a :class:`~dmarm_gym.memory.localize.Localizer` over
    ``memory`` started at the pose the drive starts from (the dock in ``dmarm navigate``);
    every step the start node is the map node nearest its estimate, from the memory and the
    world's odometry only (the episodic BMU / the pose's node while it has no estimate)."""
    from dmarm_gym.memory.localize import Localizer

    loc = Localizer(memory)
    loc.reset(pose=start)
    return loc


def navigate_to(
    env_or_world: Any,
    memory: Any,
    place: str,
    max_time: float = 120.0,
    *,
    arrive_radius: float = 0.75,
    lookahead: float = 0.75,
    learn: bool = False,
    modes: Mapping[str, int] | None = None,
    replan_interval: float = 1.0,
    goal: str = "inside",
    max_edge: float | None = 1.0,
    power: float = 2.0,
    localise: str = "pose",
    on_step: Callable[[dict[str, Any]], None] | None = None,
    link_radius: float | None = 0.6,
    depth_share: float = 0.75,
) -> dict[str, Any]:
    """Drive from the robot's current pose to the place ``place`` on the memory's map.

    Every control step the robot is localised on the map (the node nearest its pose, the role
    SLAM plays in the paper, or the memory's episodic BMU, which aliases look-alike places such
    as corridor stretches), the planner gives the
    shortest path to the goal node of ``place`` (``goal``: ``"inside"``, see
    :meth:`TopoPlanner.place_goal`; its most central node; or the nearest node labelled
    ``place``), with edge costs ``length ** power`` over edges no longer than ``max_edge`` plus
    links between nodes closer than ``link_radius`` (then edges up to ``2 * max_edge``, then
    all edges, if that leaves no path), and the behaviours steer towards the first stored
    location on the path farther than ``lookahead``. The mode is chosen from the
    current node's label (``modes``; places it does not name: fast speed in corridor-like
    places, see :func:`dmarm_gym.control.route.is_corridor`, obstacle avoidance elsewhere).

    :param env_or_world: a :class:`dmarm_gym.world.World` or an env exposing ``.world``.
    :param memory: a :class:`dmarm_gym.memory.DMARM` whose map has nodes labelled ``place``.
    :param place: the destination's place name.
    :param max_time: give up after this many simulated seconds.
    :param arrive_radius: arrived when the true position is this close to the goal node (m).
    :param lookahead: waypoint lookahead along the path (m).
    :param learn: let the memory learn while driving (default: frozen map).
    :param modes: place name -> :class:`dmarm_gym.control.Mode` (int).
    :param replan_interval: seconds between graph rebuilds when ``learn`` is True.
    :param goal: ``"inside"`` (the cheapest node told ``place`` whose depth is at least
        ``depth_share`` of the deepest's), ``"centre"`` (the place's medoid node) or
        ``"nearest"`` (nearest labelled node).
    :param max_edge: longest edge (m) a path may use first; None: any.
    :param power: plan with edge costs ``length ** power`` (2: prefer chains of short edges).
    :param localise: ``"pose"`` (node nearest the true pose) or ``"memory"`` (episodic BMU).
    :param link_radius: join nodes stored closer than this (m; None: the map's edges only).
    :param depth_share: with ``goal="inside"``, see :meth:`TopoPlanner.place_goal`.
    :param on_step: called after every control step with ``mode``, ``place`` and
        ``confidence`` (the map's belief), ``goal``, ``goal_node``, ``graph`` and ``distance``.
    :return: dict with ``arrived`` (bool), ``time`` (s spent), ``path_nodes`` (first plan),
        ``goal_node``, ``distance`` (m driven), ``final_pose``, ``region`` (ground truth at
        the end), ``collisions`` (counts by kind) and ``reason`` ("arrived", "timeout" or
        "unreachable").
    :raises ValueError: unknown place (lists the places on the map), bad ``max_time`` or
        ``localise`` (also ``"sequence"``: the map's own localizer, :func:`_sequence_localizer`).
    """
    from dmarm_gym.control import Behaviours, Mode
    from dmarm_gym.control.route import is_corridor

    world = _world_of(env_or_world)
    if localise not in ("pose", "memory", "sequence"):
        raise ValueError(f"localise must be 'pose', 'memory' or 'sequence', got {localise!r}")
    seq = _sequence_localizer(memory, world.pose) if localise == "sequence" else None
    localise = "memory" if seq is not None else localise  # the memory steps; seq sets the node
    for name, val in (("max_time", max_time), ("arrive_radius", arrive_radius), ("lookahead", lookahead)):
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) or val <= 0:
            raise ValueError(f"{name} must be a finite number > 0, got {val!r}")
    if goal not in GOALS:
        raise ValueError(f"goal must be one of {', '.join(map(repr, GOALS))}, got {goal!r}")
    if localise not in ("pose", "memory"):
        raise ValueError(f"localise must be 'pose' or 'memory', got {localise!r}")
    graph = memory.to_networkx()
    # plan on short edges first; a map gap (a door the nodes do not span) is bridged by edges up
    # to twice as long, and only then by any edge (a long topology edge may cross a wall)
    bounds = [max_edge] if max_edge is None else [max_edge, 2.0 * max_edge, None]
    planners = [TopoPlanner(graph, max_edge=m, power=power, link_radius=link_radius) for m in bounds]
    planner = planners[0]
    planner.nodes_of(place)  # raises ValueError listing the known places
    evidence = label_evidence(memory) if goal == "inside" else {}
    mode_of: dict[str, int] = {} if modes is None else {str(k): int(Mode(int(v))) for k, v in modes.items()}
    behaviours = Behaviours()
    angles = np.asarray(world.laser.angles, dtype=np.float64)
    dt = float(world.config["dt"]) if hasattr(world, "config") else 0.1
    collisions: dict[str, int] = {"wall": 0, "furniture": 0, "person": 0}
    t0 = float(world.time)
    last_graph = t0
    first_path: list | None = None
    goal_node = None
    follower: PathFollower | None = None
    distance = 0.0
    reason = "timeout"
    arrived = False
    use_memory = learn or localise != "pose" or on_step is not None
    while float(world.time) - t0 < max_time - 1e-9:
        x, y, th = world.pose
        now = float(world.time) - t0
        # pose localisation on a frozen map reads nothing from the memory's step: skip it
        r = memory.step(world.features(), pose=world.pose, learn=learn) if use_memory else None
        if learn and float(world.time) - last_graph >= replan_interval:
            graph = memory.to_networkx()
            for pl in planners:
                pl.update(graph)
            last_graph = float(world.time)
            follower = None                       # new map: plan again on it
        here = r.em_bmu if r is not None and localise == "memory" and r.em_bmu in planner.graph \
            else planner.nearest_node((x, y))
        if here is None:
            reason = "unreachable"
            break
        if seq is not None:  # localise="sequence" (see _sequence_localizer)
            est = seq.update(r, x=world.features(), odometry=world.odometry).xy
            here = planner.nearest_node(est) if est is not None else here
        if follower is None:
            for pl in planners:
                target = (pl.place_centre(place) if goal == "centre" else
                          pl.place_goal(place, start=here, evidence=evidence, depth_share=depth_share) if goal == "inside" else None)
                if target is None:
                    path = pl.plan_to_place(here, place)
                    target = None if path is None else path[-1]
                follower = PathFollower(pl, target, lookahead=lookahead) if target is not None else None
                if follower is not None and follower.replan((x, y), now, start=here):
                    break
                follower = None
            if follower is None:
                reason = "unreachable"
                break
            if first_path is None:
                first_path = list(follower.path or [])
        goal_node = follower.goal
        goal_pos = follower.planner.position(goal_node)
        if goal_pos is not None and math.hypot(goal_pos[0] - x, goal_pos[1] - y) <= arrive_radius:
            arrived, reason = True, "arrived"
            break
        wp = follower.waypoint((x, y), now)
        if wp is None:
            reason = "unreachable"
            break
        bearing = math.remainder(math.atan2(wp[1] - y, wp[0] - x) - th, 2 * math.pi)
        dist = math.hypot(wp[0] - x, wp[1] - y)
        node_label = planner.graph.nodes[here].get("label")
        mode = mode_of.get(node_label, int(Mode.FAST) if is_corridor(node_label) else int(Mode.AVOID))
        v, omega = behaviours.command(mode, world.scan(), angles, bearing, dist)
        info = world.step(v, omega)
        for kind, count in info.collisions.items():
            collisions[kind] = collisions.get(kind, 0) + int(count)
        nx_, ny_, _ = world.pose
        distance += math.hypot(nx_ - x, ny_ - y)
        if on_step is not None and r is not None:  # e.g. a video frame per step (dmarm navigate --video)
            on_step({"mode": mode, "place": r.label, "confidence": float(r.confidence), "goal": place,
                     "goal_node": goal_node, "graph": planner.graph, "distance": distance})
    return {
        "arrived": arrived,
        "reason": reason,
        "time": float(world.time) - t0,
        "steps": int(round((float(world.time) - t0) / dt)),
        "path_nodes": first_path or [],
        "goal_node": goal_node,
        "distance": distance,
        "final_pose": tuple(float(v) for v in world.pose),
        "region": world.region,
        "collisions": collisions,
    }
