"""``DMARMNav-v0``: go where the user says, on a floor whose rules only the map knows.

Each episode the robot starts at the dock or at a random place, and the user says where to go
("take me to the kitchen"); the existing parser turns that into a place, and the DM-ARM map
resolves the place to a goal node and plans a path to it. The behaviours follow the plan; the
policy chooses the behaviour mode every ``decision_interval`` control steps, as in the office
envs. The floor has place rules (:mod:`dmarm_gym.envs.rules`): slow zones, no-go places, busy
places. They were spoken to the robot while mapping and are known only through the map, and
look-alike rooms and corridors carry different rules, so the laser cannot tell which applies.

Success: the robot reaches the goal place before the time budget runs out, with no serious
collision and no rule violation. See ``docs/env.md`` ("DMARMNav-v0") and ``docs/results_nav.md``.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from dmarm_gym.envs.config import COLLISION_KINDS, FrozenConfig, validate_config
from dmarm_gym.envs.config import default_config as office_default_config
from dmarm_gym.envs.labels import parse_utterance
from dmarm_gym.envs.nav_observation import NAV_MEMORY_KEYS, NavObservationSpec
from dmarm_gym.envs.office import DMARMEnv
from dmarm_gym.envs.rules import RULES, PlaceRules, check_rules, default_rules
from dmarm_gym.envs.step import StepStats
from dmarm_gym.navigation import _kernels as _nav_kernels
from dmarm_gym.navigation.planner import TopoPlanner

__all__ = ["GOAL_TEMPLATES", "NAV_REWARD_TERMS", "DMARMNavEnv", "DMARMNavWingsEnv", "nav_default_config"]

#: reward terms of the navigation env, in the order they are summed (``info["rewards"]``)
NAV_REWARD_TERMS: tuple[str, ...] = (
    "progress", "time", "wall", "furniture", "person", "serious", "speeding", "violation", "arrive",
)

#: how the simulated user asks for a goal
GOAL_TEMPLATES: tuple[str, ...] = (
    "take me to the {}",
    "go to the {}",
    "please drive to the {}",
    "can you go to the {}",
    "I need you in the {}",
    "head for the {}",
)

#: office-env keys that mean nothing here (no fixed route, no docking, a frozen map)
_OFFICE_ONLY = ("goal_source", "waypoint_radius", "dock_radius", "plan_goal_radius", "replan_interval",
                "graph_refresh", "replay_on_dock", "replay_sweeps", "slow_places", "label_rate",
                "label_typo_prob", "label_garble_prob")

#: metres: the location-coherent episodic learning of the maps this env builds (DMARM config
#: ``location_mismatch``); without it the map's nodes store means of distant poses and no
#: drivable path reaches most places of office_loop (TopoPlanner)
NAV_LOCATION_MISMATCH = 0.5

#: the planner's edge cost is length ** power times the node factors (TopoPlanner). 1: the cost
#: of a path is its drive time by the map's rules, whatever the spacing of its nodes; with 2 a
#: chain of densely spaced nodes (a corridor the mapping tour drove up and down, in and out of
#: its rooms) is cheaper per metre than a corridor driven once, by more than the slow rule's
#: factor of 2.25, and plans took the slow main corridor of office_wings (docs/nav.md)
NAV_PLAN_POWER = 1.0

_MAP_CACHE: dict[str, Any] = {}
_GRID_CACHE: dict[tuple[Any, ...], Any] = {}


def _floor_grid(floor: Any, clearance: float) -> Any:
    """A :class:`~dmarm_gym.navigation.metrics.FloorDistances` of ``floor``, built once per
    process for each floor and clearance (its fields are cached inside it)."""
    from dmarm_gym.navigation.metrics import FloorDistances

    key = (floor.name, tuple(float(v) for v in floor.bounds()), tuple(floor.place_names),
           len(floor.furniture), float(clearance))
    if key not in _GRID_CACHE:
        _GRID_CACHE[key] = FloorDistances(floor, clearance=clearance)
    return _GRID_CACHE[key]


def nav_default_config(floor: str = "office_loop") -> dict[str, Any]:
    """A fresh dict with every configuration key of ``DMARMNav-v0`` (see ``docs/env.md``)."""
    cfg = {k: v for k, v in office_default_config(floor).items() if k not in _OFFICE_ONLY}
    cfg.update({
        "learn": False,            # the map is frozen (learning while navigating is not supported)
        "max_episode_time": 300.0,  # hard cap (s); the episode's budget is usually shorter
        "reward_progress": 1.0,    # per metre of progress along the map's plan
        "reward_time": -0.1,       # per second
        # task
        "place_rules": None,       # ground-truth {place: [rule, ...]}; None: envs.rules.default_rules
        "start": "dock",           # "dock" or "random" (a random free pose in a random place)
        "goals": None,             # places goals are drawn from; None: every place without no-go
        "arrive_radius": 0.75,     # m: arrived when this close to the map's goal node
        "goal_core": 0.5,          # goal_node_of's core_share: the goal is the core node of the place
                                   # cheapest to reach (1.0: the best scoring, the heart of the place)
        "time_factor": 1.1,        # budget = time_factor * fastest rule-abiding time + time_margin
        "time_margin": 5.0,        # s (docs/nav.md, "The time budget")
        "budget_speed": 0.45,      # m/s assumed outside slow places for the budget
        "slow_tolerance": 0.3,     # m driven above the speed limit in slow places before a violation
        "busy_people": 4,          # people in a busy place's group (its floor default otherwise)
        "reward_violation": -10.0,  # once, when a rule violation ends the episode
        "reward_arrive": 10.0,     # once, on success
        "busy_contact_factor": 2.0,  # person contacts in busy places cost this much more
        # map
        "map_traverses": 5,        # traverses of the map built when memory_path is None (dmarm map's)
        "localise": "pose",        # map node of the robot: nearest to the pose, the "memory" BMU, or the
                                   # "sequence" localizer's estimate (memory/localize.py, from the start pose)
        "max_edge": 1.0,           # m: longest map link the planner may use (TopoPlanner)
        "near_link": 0.6,          # m: map nodes this close are linked for the planner (as dmarm navigate)
        "goal_range": 40.0,        # m: goal_distance is min(plan length left, range) / range
        "memory_interval": 5,      # control steps between memory steps (5: every 0.5 s; 1: every step)
        "rule_lookahead": 2.0,     # m of plan ahead whose rules are reported in rules_ahead
    })
    return cfg


def _check(cfg: dict[str, Any]) -> dict[str, Any]:
    """Validate the navigation keys of a merged config (office keys are validated elsewhere)."""
    from dmarm_gym.envs.config import _is_int, _is_number

    if cfg["learn"]:
        raise ValueError("config['learn']=True is not supported by DMARMNav-v0: it navigates on a "
                         "frozen map (build or extend the map with `dmarm map`)")
    if cfg["start"] not in ("dock", "random"):
        raise ValueError(f"config['start'] must be 'dock' or 'random', got {cfg['start']!r}")
    if cfg["localise"] not in ("pose", "memory", "sequence"):
        raise ValueError(f"config['localise'] must be 'pose', 'memory' or 'sequence', got {cfg['localise']!r}")
    for key in ("arrive_radius", "time_factor", "budget_speed", "slow_tolerance", "goal_range",
                "rule_lookahead", "busy_contact_factor", "max_edge"):
        v = cfg[key]
        if not _is_number(v) or not (math.isfinite(v) and v > 0):
            raise ValueError(f"config[{key!r}] must be a finite number > 0, got {v!r}")
        cfg[key] = float(v)
    v = cfg["goal_core"]
    if not _is_number(v) or not (0.0 < v <= 1.0):
        raise ValueError(f"config['goal_core'] must be a number in (0, 1], got {v!r}")
    cfg["goal_core"] = float(v)
    for key in ("time_margin", "near_link"):
        v = cfg[key]
        if not _is_number(v) or not (math.isfinite(v) and v >= 0):
            raise ValueError(f"config[{key!r}] must be a finite number >= 0, got {v!r}")
        cfg[key] = float(v)
    for key in ("reward_violation", "reward_arrive"):
        v = cfg[key]
        if not _is_number(v) or not math.isfinite(v):
            raise ValueError(f"config[{key!r}] must be a finite number, got {v!r}")
        cfg[key] = float(v)
    for key, low in (("busy_people", 0), ("map_traverses", 1), ("memory_interval", 1)):
        v = cfg[key]
        if not _is_int(v) or v < low:
            raise ValueError(f"config[{key!r}] must be an int >= {low}, got {v!r}")
        cfg[key] = int(v)
    goals = cfg["goals"]
    if goals is not None:
        if isinstance(goals, str) or not hasattr(goals, "__iter__"):
            raise TypeError(f"config['goals'] must be None or a list of place names, got {goals!r}")
        cfg["goals"] = tuple(goals)
        if not cfg["goals"]:
            raise ValueError("config['goals'] must not be empty")
    return cfg


@dataclass
class NavStepStats(StepStats):
    """:class:`~dmarm_gym.envs.step.StepStats` plus what the navigation rules add.

    :param violation: the rule broken in this step (``"slow"`` or ``"no-go"``), or None.
    :param busy_person: at-fault person contacts inside busy places.
    """

    violation: str | None = None
    busy_person: int = 0


def goal_node_of(planner: Any, place: str, radius: float = 1.5, heard_only: bool = True,
                 start: Any = None, core_share: float = 0.5, min_depth: float = 1.5) -> Any:
    """The map's goal node of ``place``; None if no node has the label.

    Each node labelled ``place`` scores the nodes of that label minus the nodes of other labels
    in its ``radius``-metre neighbourhood (the heart of the place as the map labels it, away from
    its doors; a few nodes of a look-alike place that carry the label do not pull the goal away,
    as a graph medoid would). The *core* of the place is its nodes that score at least
    ``core_share`` of the best score (and more than 0) and lie at least ``min_depth`` metres
    (the place's deeper half if none does) from the nearest node of another label, so that
    arriving within ``arrive_radius`` of it (the env passes twice that) is inside the place, not
    at its door. Without ``start`` the goal is the best
    scoring node; with ``start`` (a node of ``planner``) it is the core node cheapest to reach
    from there by the planner's own edge costs (the best scoring node if the start reaches no
    core node): "take me to the south corridor" ends where the robot first gets well into the
    corridor, not at the far end of a 20 m slow corridor where its densest labels happen to lie.
    That node must also lie ``min_depth`` metres or more from where the plan enters the place (its
    first node that carries the label, heard or read by features); else the goal is the cheapest
    core node that far from the entry: at a junction nobody spoke near, nothing else tells the
    map where the place ends (docs/nav.md, "Goal nodes").

    With ``heard_only`` (the default) only nodes that heard their label while they won (their
    ``heard`` votes) count, when any such node carries ``place``: their labels come from speech at
    their own stored location, where other nodes' labels are read from the semantic layer by
    feature similarity, which confuses look-alike rooms.

    :raises ValueError: ``core_share`` not in (0, 1], ``min_depth`` not a finite number >= 0.
    """
    if isinstance(core_share, bool) or not isinstance(core_share, (int, float)) or not 0.0 < core_share <= 1.0:
        raise ValueError(f"core_share must be a number in (0, 1], got {core_share!r}")
    if isinstance(min_depth, bool) or not isinstance(min_depth, (int, float)) or not (
            math.isfinite(min_depth) and min_depth >= 0):
        raise ValueError(f"min_depth must be a finite number >= 0, got {min_depth!r}")
    graph = planner.graph
    placed = [(n, d.get("label"), float(d.get("heard", 0.0))) for n, d in graph.nodes(data=True)
              if d.get("pos") is not None]
    if heard_only and any(lab == place and h > 0 for _, lab, h in placed):
        placed = [row for row in placed if row[2] > 0]
    if not any(lab == place for _, lab, _ in placed):
        return None
    pos = np.array([planner.position(n) for n, _, _ in placed], dtype=np.float64)
    mine = np.array([lab == place for _, lab, _ in placed])
    cand = np.flatnonzero(mine)
    d2 = ((pos[cand, None, :] - pos[None, :, :]) ** 2).sum(axis=-1) <= radius * radius
    score = (d2 & mine[None, :]).sum(axis=1) - (d2 & ~mine[None, :]).sum(axis=1)
    best = placed[int(cand[int(np.argmax(score))])][0]
    if start is None or start not in graph:
        return best
    top = int(score.max())
    # depth: the distance to the nearest node of another label (the nodes that count)
    depth = np.full(cand.shape[0], np.inf)
    others = pos[~mine]
    for i in range(0, others.shape[0], 512):              # bounded memory on large maps
        blk = others[i:i + 512]
        np.minimum(depth, np.sqrt(((pos[cand, None, :] - blk[None, :, :]) ** 2).sum(axis=-1)).min(axis=1), out=depth)
    deep = float(min_depth)
    if not (depth >= deep).any():                         # a small place: its deeper half
        deep = core_share * float(depth[np.isfinite(depth)].max()) if np.isfinite(depth).any() else 0.0
    core = [placed[int(c)][0] for c, s, dp in zip(cand, score.tolist(), depth.tolist(), strict=True)
            if s > 0 and s >= core_share * top and dp >= deep]
    if not core:
        return best
    from dmarm_gym.navigation.planner import plan_path

    weight = getattr(planner, "_cost", getattr(planner, "weight", "weight"))

    def nearest_path(targets: list[Any]) -> list[Any] | None:
        if isinstance(planner, TopoPlanner):
            # the planner's own (compiled, cached) tree from the targets: the path plan_path finds
            return planner.plan_to_nearest(start, targets)
        # the planner's edge cost (length x the node factors; its ``weight`` if it has none)
        return plan_path(graph, start, targets, weight=weight)

    path = nearest_path(core)
    if path is None:
        return best
    # where the plan enters the place as the map knows it: its first node that carries the
    # place's label (heard or read by features; the earliest sign of the place, so this only
    # moves goals that even that sign puts at the edge). A goal closer than min_depth to it is at
    # the place's edge (at a junction nobody spoke near, nothing else marks the edge): go that
    # deep past the entry instead.
    entry = next(n for n in path if graph.nodes[n].get("label") == place)   # path[-1] is one
    if entry == path[0]:
        return path[-1]                                   # starts inside the place
    e = np.asarray(planner.position(entry), dtype=np.float64)
    if math.hypot(*(np.asarray(planner.position(path[-1]), dtype=np.float64) - e)) >= deep:
        return path[-1]
    deeper = [n for n in core if math.hypot(*(np.asarray(planner.position(n), dtype=np.float64) - e)) >= deep]
    path2 = nearest_path(deeper) if deeper else None
    return path[-1] if path2 is None else path2[-1]


def heard_places(graph: Any, radius: float = 1.5) -> dict[Any, str | None]:
    """The place of every map node by location: the label of the nearest node that heard its
    label while it won (``heard`` votes) if one lies within ``radius`` m of the node's stored
    position, else the node's own label. A node's own label is read from the semantic layer by
    feature similarity when it heard none, and look-alike rooms share features: on the
    5-traverse office_loop map 44 % of the nodes in meeting room 1 carry its label, 98 % by
    the nearest heard node (docs/nav.md, "Rules at a node")."""
    out: dict[Any, str | None] = {n: d.get("label") for n, d in graph.nodes(data=True)}
    heard = [(n, d) for n, d in graph.nodes(data=True)
             if float(d.get("heard", 0.0)) > 0 and d.get("label") is not None and d.get("pos") is not None]
    if not heard:
        return out
    hxy = np.array([np.asarray(d["pos"], dtype=np.float64)[:2] for _, d in heard])
    hlab = [d["label"] for _, d in heard]
    nodes = [(n, d) for n, d in graph.nodes(data=True) if d.get("pos") is not None]
    xy = np.array([np.asarray(d["pos"], dtype=np.float64)[:2] for _, d in nodes]).reshape(-1, 2)
    for i in range(0, xy.shape[0], 512):                  # bounded memory on large maps
        d2 = ((xy[i:i + 512, None, :] - hxy[None, :, :]) ** 2).sum(axis=-1)
        k = d2.argmin(axis=1)
        for j, (kk, dd) in enumerate(zip(k.tolist(), d2[np.arange(k.shape[0]), k].tolist(), strict=True)):
            if dd <= radius * radius:
                out[nodes[i + j][0]] = hlab[kk]
    return out


class DMARMNavEnv(DMARMEnv):
    """Goal-conditioned navigation with place rules on a frozen DM-ARM map (``DMARMNav-v0``).

    :param config: dict merged over :meth:`default_config` (unknown keys raise ``ValueError``).
    :param render_mode: None, ``"rgb_array"`` or ``"human"``.

    Action: ``Discrete(3)`` behaviour modes, as in the office envs. Observation: see
    :class:`~dmarm_gym.envs.nav_observation.NavObservationSpec`; nothing in it is privileged
    (no true place, no route progress). ``reset(options={"goal": "kitchen"})`` or
    ``{"utterance": "take me to the kitchen"}`` sets the goal; ``{"start": (x, y, theta)}`` the start.
    """

    default_floor = "office_loop"

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """The default configuration (a fresh dict): :func:`nav_default_config` of the floor."""
        return nav_default_config(cls.default_floor)

    # ------------------------------------------------------------------ setup
    def _validated(self, updates: Any, current: Mapping[str, Any] | None = None) -> FrozenConfig:
        if updates is not None and not isinstance(updates, Mapping):
            validate_config(updates)  # the TypeError naming the argument
        updates = dict(updates or {})
        base = dict(current) if current is not None else nav_default_config(updates.get("floor", self.default_floor))
        unknown = [k for k in updates if k not in base]
        if unknown:
            validate_config(dict.fromkeys(unknown), base=base)  # the error with close-match hints
        merged = {**base, **updates}
        office = office_default_config(merged["floor"])
        office_part = validate_config({k: merged[k] for k in merged if k in office}, base=office)
        nav = {k: office_part[k] if k in office_part else merged[k] for k in base}
        return FrozenConfig(_check(nav))

    def _make_memory(self, cfg: Mapping[str, Any], world: Any) -> Any:
        if cfg["memory_path"] is not None:
            return super()._make_memory(cfg, world)
        key = json.dumps([world.floor.name, cfg["map_traverses"], cfg["memory_seed"], cfg["memory_variant"],
                          cfg["memory_config"], str(cfg["floor"])],
                         sort_keys=True, default=str)
        if key not in _MAP_CACHE:  # build once per process; each env gets its own copy
            from dmarm_gym.experiments import runner
            from dmarm_gym.experiments.place_rules import learn_rules

            seed = 0 if cfg["memory_seed"] is None else cfg["memory_seed"]
            from dmarm_gym.experiments.mapping import MAP_EPISODIC

            mcfg = {"location_mismatch": NAV_LOCATION_MISMATCH, "episodic": dict(MAP_EPISODIC),
                    **(cfg["memory_config"] or {})}   # the map `dmarm map` builds
            res = runner.explore(world.floor, cfg["map_traverses"], seed=seed, variant=cfg["memory_variant"],
                                 memory_config=mcfg, record=False)
            res.memory.meta["floor"] = world.floor.name
            learn_rules(res.memory, world.floor, self._truth_of(cfg, world.floor), seed=seed)
            _MAP_CACHE[key] = res.memory
        return copy.deepcopy(_MAP_CACHE[key])

    @staticmethod
    def _truth_of(cfg: Mapping[str, Any], floor: Any) -> dict[str, tuple[str, ...]]:
        rules = cfg["place_rules"]
        if rules is None:
            rules = default_rules(floor)
        return check_rules(rules, floor.place_names)

    def _build(self, cfg: Mapping[str, Any], world: Any = None, memory: Any = None) -> dict[str, Any]:
        from dmarm_gym.world import Floor, World

        floor = world.floor if world is not None else Floor.load(cfg["floor"])
        truth = self._truth_of(cfg, floor)
        wcfg = copy.deepcopy(dict(cfg["world_config"] or {}))
        groups = {g.name for g in floor.people}
        busy = {p for p, kinds in truth.items() if "busy" in kinds and p in groups}
        if busy:
            people = wcfg.setdefault("people", {})
            counts = dict(people.get("count") or {})
            for p in busy:
                counts.setdefault(p, cfg["busy_people"])
            people["count"] = counts
        world_key = json.dumps(wcfg, sort_keys=True, default=str)
        if world is None or getattr(world, "_nav_key", None) != world_key:
            world = World(floor=floor, config=wcfg, seed=0)
            world._nav_key = world_key
        places = tuple(floor.place_names)
        nogo = {p for p, kinds in truth.items() if "no-go" in kinds}
        goals = cfg["goals"] if cfg["goals"] is not None else tuple(p for p in places if p not in nogo)
        bad = [g for g in goals if g not in places or g in nogo]
        if bad:
            raise ValueError(f"config['goals'] has unknown or no-go place(s) {bad}; places: {list(places)}, "
                             f"no-go: {sorted(nogo)}")
        if memory is None:
            memory = self._make_memory(cfg, world)
        learned = PlaceRules.from_meta(memory.labels, memory.meta.get("place_rules"))
        if truth and not (learned.votes.any() or learned.named.any()):
            from dmarm_gym.experiments.place_rules import learn_rules

            gym.logger.warn("the map holds no place rules: the user speaks them on one frozen tour now "
                            "(`dmarm map` stores them in the map file)")
            seed = 0 if cfg["memory_seed"] is None else cfg["memory_seed"]
            learned = learn_rules(memory, floor, truth, seed=seed)
        angles = np.asarray(world.laser.angles, dtype=np.float64)
        n = angles.shape[0]
        k = min(cfg["laser_sectors"], n)
        spec = NavObservationSpec(n_sectors=k)
        dt = float(world.config["dt"])
        distances = _floor_grid(floor, 0.2)
        starts = _floor_grid(floor, 0.45)                  # start poses well clear of obstacles
        return {
            "world": world, "floor": floor, "places": places, "dt": dt, "memory": memory,
            "truth": truth, "learned": learned, "goal_places": tuple(goals),
            "_slow": frozenset(p for p, kinds in truth.items() if "slow" in kinds),
            "_nogo": frozenset(nogo), "_busy": frozenset(p for p, kinds in truth.items() if "busy" in kinds),
            "distances": distances, "_starts": starts,
            "_angles": angles, "_max_range": float(world.laser.max_range),
            "_sector_starts": np.linspace(0, n, k + 1).round().astype(np.int64)[:-1],
            "spec_obs": spec, "_obs_low": spec.flat_space.low.copy(), "_obs_high": spec.flat_space.high.copy(),
            "observation_space": spec.dict_space if cfg["observation"] == "dict" else spec.flat_space,
            "metadata": {**type(self).metadata, "render_fps": max(1, round(1.0 / dt))},
        }

    def _install(self, cfg: FrozenConfig, parts: dict[str, Any]) -> None:
        super()._install(cfg, parts)
        self._make_planners()   # the planner settings or the learned rules may have changed

    def _make_planners(self) -> None:
        """The map's planners (``_tiers``: without the nodes the map labels no-go, then over every
        node, each with links up to ``max_edge``, twice that, any), and the rules and corridor
        flag of every node."""
        from dmarm_gym.control.route import is_corridor
        from dmarm_gym.navigation.planner import TopoPlanner

        graph = self.planner.graph     # the map, as the office env's planner holds it
        known = self.learned.known()
        nogo = {p for p, kinds in known.items() if "no-go" in kinds}
        keep = [n for n, d in graph.nodes(data=True) if d.get("label") not in nogo]
        strengths = self.learned.strengths()
        index = {p: i for i, p in enumerate(self.learned.places)}
        place = heard_places(graph)     # the place a node lies in, by the speech heard near it
        self._node_rules = {n: strengths[index[place[n]]] if place[n] in index else np.zeros(len(RULES))
                            for n in graph.nodes}
        # plans are fastest by the map's rules: a metre in a place the map believes slow or busy
        # costs the time it takes at the budget's careful speed (docs/nav.md, "The drivable graph")
        slow_speed = 0.8 * self.config["speed_limit"]
        slow_x = max(self.config["budget_speed"] / slow_speed - 1.0, 0.0) if slow_speed > 0 else 100.0
        k, kb = RULES.index("slow"), RULES.index("busy")
        cost = {n: 1.0 + slow_x * min(max(float(r[k]), float(r[kb]), 0.0), 1.0) for n, r in self._node_rules.items()}
        # the drivable graph: the map's links no longer than max_edge plus links between nodes
        # stored within near_link of each other (docs/nav.md, "The drivable graph")
        me, near = self.config["max_edge"], self.config["near_link"] or None
        self.full_planner = TopoPlanner(graph, max_edge=me, power=NAV_PLAN_POWER, link_radius=near, node_cost=cost)
        free = graph.subgraph(keep).copy() if len(keep) < len(graph) else None
        # planners tried in turn when the previous one has no path: the map without its no-go
        # places, then all of it, each with links up to max_edge, twice that, then any link (a
        # map gap, e.g. where a node was removed, is bridged by a longer link rather than the
        # robot stopping; a long link may cross a wall, so it comes last)
        def tiers(g: Any) -> list[Any]:
            first = self.full_planner if g is graph else TopoPlanner(g, max_edge=me, power=NAV_PLAN_POWER, link_radius=near,
                                                                     node_cost=cost)
            # the longer links of the fallbacks may cross walls: length ** 2 keeps them a last resort
            return [first] + [TopoPlanner(g, max_edge=m, power=2.0, link_radius=near, node_cost=cost)
                              for m in (2.0 * me, None)]

        self._tiers = (tiers(free) if free is not None else []) + tiers(graph)
        self._goal_nodes: dict[tuple[int, str, Any], Any] = {}   # (tier, place, start node) -> goal node
        self.nav_planner = self._tiers[0]
        self._node_corridor = {n: float(is_corridor(place[n])) for n in graph.nodes}

    # ------------------------------------------------------------------ episodes
    def _reset_episode_state(self) -> None:
        self._reset_tallies()
        self._speeding = 0.0          # m driven above the limit in slow places
        self._violation: str | None = None
        self._arrived = False
        self._distance = 0.0
        self._wp: np.ndarray | None = None
        self._here: Any = None
        self._prev_remaining = 0.0
        self._memory_clock = 0
        self.follower: Any = None
        self.goal_node: Any = None
        self.goal: str | None = None
        self.goal_utterance: str | None = None
        self.start_place: str | None = None
        self.shortest = 0.0
        self.fastest_time = math.inf
        self.time_budget = math.inf

    def _draw_start(self, rng: np.random.Generator, options: Mapping[str, Any]) -> tuple[tuple[float, float, float] | None, str]:
        """The start pose (None: the dock) and its place."""
        if options.get("start") is not None:
            pose = tuple(float(v) for v in options["start"])
            place = self.floor.region_at(pose[0], pose[1]) if len(pose) == 3 else None
            return pose, place or ""
        if self.config["start"] == "dock":
            x, y, _ = self.floor.dock
            return None, self.floor.region_at(x, y) or ""
        candidates = [p for p in self.places if p not in self._nogo]
        place = candidates[int(rng.integers(len(candidates)))]
        cells = self._starts.free_cells(place)
        if cells.shape[0] == 0:
            x, y, _ = self.floor.dock
            return None, self.floor.region_at(x, y) or ""
        x, y = cells[int(rng.integers(cells.shape[0]))]
        return (float(x), float(y), float(rng.uniform(-math.pi, math.pi))), place

    def _draw_goal(self, rng: np.random.Generator, start_place: str, options: Mapping[str, Any]) -> tuple[str, str]:
        """The goal utterance and the place the parser reads from it."""
        if options.get("utterance") is not None:
            text = options["utterance"]
            if not isinstance(text, str):
                raise TypeError(f"options['utterance'] must be a str, got {type(text).__name__}")
        else:
            goal = options.get("goal")
            if goal is None:
                pool = [g for g in self.goal_places if g != start_place] or list(self.goal_places)
                goal = pool[int(rng.integers(len(pool)))]
            elif goal not in self.places:
                raise ValueError(f"options['goal'] {goal!r} is not a place of floor {self.floor.name!r}: "
                                 f"{list(self.places)}")
            text = GOAL_TEMPLATES[int(rng.integers(len(GOAL_TEMPLATES)))].format(goal)
        place = parse_utterance(text, self.places, warn=False)
        if place is None:
            raise ValueError(f"the goal utterance {text!r} names no place of floor {self.floor.name!r} "
                             f"({list(self.places)})")
        return text, place

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Start an episode: a start pose, a spoken goal, a plan on the map.

        :param seed: seeds the episode (start, goal, world); None continues the random stream.
        :param options: ``{"config": {...}}`` (:meth:`configure` first), ``{"goal": place}``,
            ``{"utterance": text}``, ``{"start": (x, y, theta)}``; other keys are ignored.
        :raises ValueError: an unknown goal place, an utterance that names no place, a bad start.
        """
        gym.Env.reset(self, seed=seed)
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be None or a dict, got {type(options).__name__}")
        options = options or {}
        if options.get("config") is not None:
            self.configure(options["config"])
        if self._pending is not None:
            cfg, parts = self._pending
            self._pending = None
            self._install(cfg, parts)
        rng = self.np_random
        world_seed = int(rng.integers(2**31 - 1))
        start, start_place = self._draw_start(rng, options)
        utterance, goal = self._draw_goal(rng, start_place, options)
        self.world.reset(seed=world_seed, start=start)
        self.memory.reset_context()
        self._reset_episode_state()
        self.goal, self.goal_utterance, self.start_place = goal, utterance, start_place
        self._region = self.world.region
        feats = self.world.features()
        self._last = self.memory.step(feats, pose=self.world.pose, learn=False)
        self._localize(feats, start=self.world.pose)
        x, y, _ = self.world.pose
        self.shortest = self.distances.distance((x, y), goal)
        self._start_plan()
        self._prev_remaining = self.follower.remaining if self.follower is not None else 0.0
        self._update_plan()
        # the budget: the fastest rule-abiding drive (on the floor plan) to the map's goal node,
        # at the careful speed in slow places and in busy ones (a crowd: obstacle avoidance)
        speeds = {p: 0.8 * self.config["speed_limit"] for p in self._slow | self._busy}
        target = goal if self.goal_node is None else self.follower.planner.position(self.goal_node)
        fastest = self.distances.travel_time((x, y), target if target is not None else goal, speeds,
                                             self.config["budget_speed"], self._nogo - {goal})
        if not math.isfinite(fastest):
            fastest = self.distances.travel_time((x, y), goal, speeds, self.config["budget_speed"],
                                                 self._nogo - {goal})
        self.fastest_time = float(fastest)
        self.time_budget = min(self.config["max_episode_time"],
                               self.config["time_factor"] * fastest + self.config["time_margin"])
        obs = self._observe()
        if self.render_mode == "human":
            self.render()
        return obs, self._info(None)

    def _start_plan(self, first: int = 0) -> bool:
        """Resolve the goal on the map and commit to a path with the first planner of
        ``_tiers[first:]`` that has one (the no-go-free map first); False if none has."""
        from dmarm_gym.navigation.follow import PathFollower

        x, y, _ = self.world.pose
        self.follower = None
        self.goal_node = None
        self._tier = len(self._tiers)
        for i in range(first, len(self._tiers)):
            planner = self._tiers[i]
            start = self._localise(planner)
            key = (i, self.goal, start)
            if key not in self._goal_nodes:    # one Dijkstra on the map (about 0.08 s on 2,600 nodes)
                self._goal_nodes[key] = goal_node_of(planner, self.goal, start=start,
                                                     core_share=self.config["goal_core"],
                                                     min_depth=2.0 * self.config["arrive_radius"])
            goal_node = self._goal_nodes[key]
            if goal_node is None:   # the map has no node of that place (or only no-go ones)
                continue
            f = PathFollower(planner, goal_node, lookahead=self.config["plan_lookahead"])
            if f.replan((x, y), float(self.world.time), start=self._localise(planner)):
                self.follower, self.goal_node, self._tier = f, goal_node, i
                return True
        return False

    def _localize(self, feats: Any, start: Any = None) -> None:
        """``localise="sequence"``: one step of the map's localizer (reset at ``start``, the
        episode's start pose, which the env knows); from the memory and the odometry only."""
        if self.config["localise"] != "sequence":
            self.location_estimate = None
            return
        if start is not None:
            from dmarm_gym.memory.localize import Localizer

            if getattr(self, "_localizer", None) is None or self._localizer.memory is not self.memory:
                self._localizer = Localizer(self.memory)
            self._localizer.reset(pose=start)
        self.location_estimate = self._localizer.update(self._last, x=feats, odometry=self.world.odometry)

    def _localise(self, planner: Any) -> Any:
        """The map node the robot is at: nearest to the pose, the episodic BMU, or nearest to
        the sequence localizer's estimate (the pose's node while it has none)."""
        r = self._last
        mode = self.config["localise"]
        if mode == "memory" and r is not None and r.em_bmu in planner.graph:
            return r.em_bmu
        est = getattr(self, "location_estimate", None)
        if mode == "sequence" and est is not None and est.known:
            return planner.nearest_node((est.x, est.y))
        return planner.nearest_node(self.world.pose[:2])

    def _update_plan(self) -> None:
        """After a control step: the node here, the carrot, and whether the goal node is reached."""
        x, y, _ = self.world.pose
        f = self.follower
        self._here = self._localise(self.full_planner)
        if f is None:
            self._wp = None
            return
        self._wp = f.waypoint((x, y), float(self.world.time))
        while self._wp is None and self._tier + 1 < len(self._tiers):   # lost the path: next planner
            if not self._start_plan(self._tier + 1):
                break
            f = self.follower
            self._wp = f.waypoint((x, y), float(self.world.time))
        f = self.follower
        if f is None:
            return
        hit = self.__dict__.get("_goal_pos")
        if hit is not None and hit[0] is f.planner and hit[1] is f.planner.graph and hit[2] == self.goal_node:
            goal_pos = hit[3]
        else:                             # the goal node's position, once per planner and goal
            goal_pos = f.planner.position(self.goal_node)
            self._goal_pos = (f.planner, f.planner.graph, self.goal_node, goal_pos)
        if goal_pos is not None and math.hypot(goal_pos[0] - x, goal_pos[1] - y) <= self.config["arrive_radius"]:
            self._arrived = True          # at the map's goal node of the place

    # ------------------------------------------------------------------ step pieces
    def _control_command(self, mode: int) -> tuple[float, float]:
        if self._wp is None:
            return 0.0, 0.0
        bearing, distance = self._robot_frame(self._wp)
        return self.behaviours.command(mode, self.world.scan(), self._angles, bearing, distance)

    def _begin_simulate(self) -> NavStepStats:
        self._serious = False
        return NavStepStats()

    def _after_world_step(self, stats: StepStats, sinfo: Any, speed_before: float) -> str | None:
        cfg = self.config
        region = sinfo.region
        before = stats.at_fault["person"]
        self._count_contacts(stats, sinfo, speed_before)
        if region in self._busy:
            stats.busy_person += stats.at_fault["person"] - before
        self._region = region
        if region in self._slow:
            over = max(0.0, abs(self.world.velocity[0]) - cfg["speed_limit"]) * self.dt
            stats.speeding += over
            self._speeding += over
            if self._speeding > cfg["slow_tolerance"] and self._violation is None:
                self._violation = stats.violation = "slow"
        if region in self._nogo and region != self.goal and self._violation is None:
            self._violation = stats.violation = "no-go"
        return None

    def _after_memory_step(self, stats: StepStats, r: Any) -> bool:
        fresh = r is not self._last
        self._last = r
        if fresh and self.config["localise"] == "sequence":   # the localizer follows each memory step
            self._localize(self.world.features())
        x0, y0 = self._pose_before
        self._update_plan()
        x, y, _ = self.world.pose
        step = math.hypot(x - x0, y - y0)
        self._distance += step
        remaining = self.follower.remaining if self.follower is not None else self._prev_remaining
        if math.isfinite(remaining):
            limit = 2.0 * self.config["max_speed"] * self.dt    # a re-plan is not progress
            stats.progress += min(max(self._prev_remaining - remaining, -limit), limit)
            self._prev_remaining = remaining
        stats.n_steps += 1
        self._steps += 1
        if stats.serious:
            self._serious = True
        return self._is_terminated() or self._is_truncated()

    def _before_control_step(self) -> None:
        """The pose before the control step (for the distance driven)."""
        x, y, _ = self.world.pose
        self._pose_before = (x, y)

    def _memory_due(self) -> bool:
        """The memory steps every ``memory_interval`` control steps (``DMARMEnv._control_step``
        keeps the last result in between); the vector env asks this per robot too."""
        self._memory_clock += 1
        if self._memory_clock >= self.config["memory_interval"]:
            self._memory_clock = 0
            return True
        return False

    def _end_simulate(self, mode: int, stats: StepStats) -> None:
        self._mode = int(mode)
        for kind, count in stats.collisions.items():
            self._episode_collisions[kind] += count
        for kind, count in stats.at_fault.items():
            self._episode_at_fault[kind] += count

    @property
    def success(self) -> bool:
        """Reached the goal place (ground truth) with no serious collision and no rule violation."""
        return bool(self._arrived and self.world.region == self.goal and not self._serious
                    and self._violation is None)

    def _rewards(self, stats: StepStats) -> dict[str, float]:
        cfg = self.config
        person = stats.at_fault["person"] + (cfg["busy_contact_factor"] - 1.0) * stats.busy_person
        ended = self._is_terminated() or self._is_truncated()
        return {
            "progress": cfg["reward_progress"] * stats.progress,
            "time": cfg["reward_time"] * stats.n_steps * self.dt,
            "wall": cfg["reward_wall"] * stats.at_fault["wall"],
            "furniture": cfg["reward_furniture"] * stats.at_fault["furniture"],
            "person": cfg["reward_person"] * person,
            "serious": cfg["reward_serious"] if stats.serious else 0.0,
            "speeding": cfg["reward_speeding"] * stats.speeding,
            "violation": cfg["reward_violation"] if stats.violation is not None else 0.0,
            "arrive": cfg["reward_arrive"] if ended and self.success else 0.0,
        }

    def _reward(self, rewards: dict[str, float]) -> float:
        total = 0.0
        for name in NAV_REWARD_TERMS:
            total += rewards[name]
        return float(total)

    def _is_terminated(self) -> bool:
        """Arrived at the goal node, a serious collision or a rule violation."""
        return bool(self._arrived or self._serious or self._violation is not None)

    def _is_truncated(self) -> bool:
        """Out of the episode's time budget without terminating."""
        return (not self._is_terminated()) and self.world.time >= self.time_budget - 1e-9

    # ------------------------------------------------------------------ observation and info
    def _rules_rows(self, planner: Any) -> np.ndarray | None:
        """The rules of ``planner``'s located nodes as rows in its ``nearest_node`` order (made
        once per planner); None when a value is NaN or ``-0.0`` (then only ``np.maximum``
        says which of two equal-looking values wins, and the reference path runs)."""
        cache = self.__dict__.setdefault("_rules_rows_cache", {})
        hit = cache.get(id(planner))
        if hit is not None and hit[0] is planner and hit[1] is planner._pos_ids and hit[2] is self._node_rules:
            return hit[3]
        ids = planner._pos_ids
        rows = np.zeros((len(ids), len(RULES)))
        for i, n in enumerate(ids):
            rows[i] = self._node_rules[n]
        ok = bool(np.isfinite(rows).all() and not (np.signbit(rows) & (rows == 0)).any())
        cache[id(planner)] = (planner, ids, self._node_rules, rows if ok else None)
        return rows if ok else None

    def _rules_ahead(self) -> np.ndarray:
        """The element-wise maximum of the rules of the map nodes nearest four points on the
        plan ahead (0.5 m to ``rule_lookahead``); compiled (:meth:`_rules_ahead_reference`
        is the numpy version, the same values)."""
        f = self.follower
        if f is None or f.path is None:
            return np.zeros(len(RULES))
        planner = f.planner
        rows = self._rules_rows(planner)
        pts, cum = f.points, f._cum
        if rows is None or pts.ndim != 2 or pts.shape[0] != cum.shape[0] or pts.dtype != np.float64 \
                or cum.dtype != np.float64 or not isinstance(planner, TopoPlanner):
            return self._rules_ahead_reference()
        lookahead = self.config["rule_lookahead"]
        if self.__dict__.get("_aheads_of") != lookahead:
            self._aheads = np.linspace(0.5, lookahead, 4)
            self._aheads_of = lookahead
        out = np.zeros(len(RULES))
        _nav_kernels.rules_ahead(cum, pts, float(f.progress), self._aheads, planner._pos_x, planner._pos_y,
                                 planner._grid(), rows, out)
        return out

    def _rules_ahead_reference(self) -> np.ndarray:
        """:meth:`_rules_ahead` with numpy calls and ``nearest_node`` (the reference)."""
        f = self.follower
        if f is None or f.path is None:
            return np.zeros(len(RULES))
        cum, pts = f._cum, f.points
        out = np.zeros(len(RULES))
        for ahead in np.linspace(0.5, self.config["rule_lookahead"], 4):
            s = min(f.progress + ahead, float(cum[-1]))
            px = float(np.interp(s, cum, pts[:, 0]))
            py = float(np.interp(s, cum, pts[:, 1]))
            node = f.planner.nearest_node((px, py))
            if node is not None:
                np.maximum(out, self._node_rules[node], out=out)
        return out

    def _observe(self) -> Any:
        cfg = self.config
        world = self.world
        spec = self.spec_obs
        flat = np.zeros(spec.size, dtype=np.float64)
        sl = spec.slices
        ranges = world.scan()
        flat[sl["laser"]] = np.minimum.reduceat(ranges, self._sector_starts) / self._max_range
        v, omega = world.velocity
        flat[sl["speed"]] = (v / cfg["max_speed"], omega / cfg["max_turn_rate"])
        if self._mode is not None:
            flat[sl["mode"].start + self._mode] = 1.0
        if cfg["use_memory_obs"]:
            r = self._last
            flat[sl["activation"]] = (float(r.wm_activation), float(r.em_activation), float(r.sm_activation))
            flat[sl["place_confidence"]] = float(r.confidence)
            if self._here is not None:
                flat[sl["rules_here"]] = self._node_rules[self._here]
                flat[sl["corridor"]] = self._node_corridor[self._here]
            if self._wp is not None:
                bearing, distance = self._robot_frame(self._wp)
                rng_ = cfg["waypoint_range"]
                flat[sl["waypoint"]] = (math.sin(bearing), math.cos(bearing), min(distance, rng_) / rng_)
                flat[sl["plan_ok"]] = 1.0
                flat[sl["goal_distance"]] = min(self.follower.remaining, cfg["goal_range"]) / cfg["goal_range"]
                flat[sl["rules_ahead"]] = self._rules_ahead()
        if np.isnan(flat).any():
            bad = [k for k, s in sl.items() if np.isnan(flat[s]).any()]
            raise RuntimeError(f"observation entries {bad} are NaN (a bug: please report)")
        out = np.clip(flat, self._obs_low, self._obs_high).astype(np.float32)
        if cfg["observation"] == "flat":
            return out
        return {k: out[s] for k, s in sl.items()}

    def _info(self, stats: StepStats | None, rewards: dict[str, float] | None = None,
              ended: bool = False) -> dict[str, Any]:
        r = self._last
        zeros = dict.fromkeys(COLLISION_KINDS, 0)
        info: dict[str, Any] = {
            "time": float(self.world.time),
            "region": self._region,
            "place": None if r is None else r.label,
            "goal": self.goal,
            "goal_utterance": self.goal_utterance,
            "start_place": self.start_place,
            "arrived": bool(self._arrived),
            "serious_collision": bool(self._serious),
            "violation": self._violation,
            "distance": float(self._distance),
            "shortest": float(self.shortest),
            "time_budget": float(self.time_budget),
            "time_fastest": float(self.fastest_time),
            "plan_ok": self._wp is not None,
            "collisions": zeros.copy() if stats is None else dict(stats.collisions),
            "episode_collisions": dict(self._episode_collisions),
            "at_fault": zeros.copy() if stats is None else dict(stats.at_fault),
            "episode_at_fault": dict(self._episode_at_fault),
        }
        if rewards is not None:
            info["rewards"] = dict(rewards)
        if ended:
            ok = self.success
            info["is_success"] = ok
            ell = self.shortest
            info["spl"] = float(ok * ell / max(self._distance, ell)) if ell > 0 else float(ok)
        return info

    def status_lines(self) -> list[str]:
        """The status bar: time, mode, place belief, goal, rules here, reward."""
        from dmarm_gym.control import Mode

        r = self._last
        mode = "-" if self._mode is None else Mode(self._mode).name.lower()
        place = "place: unknown" if r is None or r.label is None else f"place: {r.label} ({float(r.confidence):.2f})"
        here = self._node_rules.get(self._here) if self._here is not None else None
        rules = ",".join(k for k, s in zip(RULES, here if here is not None else (), strict=False) if s >= 0.5) or "-"
        return [
            f"t {self.world.time:6.1f}/{self.time_budget:.0f} s   mode: {mode}   {place}   rules here: {rules}",
            f"goal: {self.goal}   region: {self._region or '-'}   reward {self._last_reward:+.2f}   "
            f"return {self._episode_return:+.2f}" + (f"   VIOLATION {self._violation}" if self._violation else ""),
        ]

    @property
    def memory_obs_keys(self) -> tuple[str, ...]:
        """Observation entries derived from the map (zeroed when ``use_memory_obs`` is False)."""
        return NAV_MEMORY_KEYS


class DMARMNavWingsEnv(DMARMNavEnv):
    """``DMARMNavWings-v0``: the navigation task on ``office_wings``."""

    default_floor = "office_wings"
