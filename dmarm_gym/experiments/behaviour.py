"""Behaviour switching: traverse time and collisions of the paper's region switcher against each
fixed mode, over the same seeds (the control module's ``run_traverse``)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

#: fixed policies compared with the switchers
FIXED_MODES: tuple[str, ...] = ("AVOID", "WALL", "FAST")


class _PredictedPlace:
    """Looks like a world to ``paper_switch`` but reports the memory's predicted place."""

    def __init__(self, world: Any) -> None:
        self._world = world
        self.region: str | None = None
        self.laser = world.laser

    def scan(self) -> Any:
        return self._world.scan()


def region_switch() -> Callable[[Any], Any]:
    """The paper's region rules on the ground-truth region."""
    from dmarm_gym.control import paper_switch
    from dmarm_gym.experiments.runner import region_rules

    rules = region_rules()
    return lambda world: paper_switch(world, rules)


def memory_switch(memory: Any) -> Callable[[Any], Any]:
    """The paper's region rules on the place predicted by a (frozen) DM-ARM map each step."""
    from dmarm_gym.control import paper_switch
    from dmarm_gym.experiments.runner import region_rules

    rules = region_rules()
    proxy: _PredictedPlace | None = None

    def switch(world: Any) -> Any:
        nonlocal proxy
        if proxy is None or proxy._world is not world:
            proxy = _PredictedPlace(world)
        proxy.region = memory.step(world.features(), pose=None, learn=False).label
        return paper_switch(proxy, rules)

    return switch


def fixed_switch(mode: str) -> Callable[[Any], Any]:
    """Always the same behaviour mode (``"AVOID"``, ``"WALL"`` or ``"FAST"``)."""
    from dmarm_gym.control import Mode

    if mode not in FIXED_MODES:
        raise ValueError(f"mode must be one of {FIXED_MODES}, got {mode!r}")
    m = Mode[mode]
    return lambda world: m


def compare(floor: str, seeds: Sequence[int], max_steps: int | None = None, memory: Any = None,
            world_config: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """One traverse per policy and seed; each seed gives every policy the same world.

    :param floor: floor name or JSON path.
    :param seeds: world seeds (people placements, noise).
    :param max_steps: step limit per traverse (default: the runner's).
    :param memory: a learnt DM-ARM; adds the policy ``"rules on DM-ARM place"`` (map frozen).
    :param world_config: overrides of ``World.default_config()``.
    :return: one row per (policy, seed): time, collisions, completed, path length, mode shares.
    """
    from dmarm_gym.control import run_traverse
    from dmarm_gym.experiments.runner import DEFAULT_MAX_STEPS
    from dmarm_gym.world import World

    if not seeds:
        raise ValueError("seeds must not be empty")
    policies: dict[str, Callable[[], Callable[[Any], Any]]] = {"rules on true place": region_switch}
    if memory is not None:
        policies["rules on DM-ARM place"] = lambda: memory_switch(memory)
    for m in FIXED_MODES:
        policies[f"fixed {m}"] = lambda m=m: fixed_switch(m)
    world = World(floor=floor, config=world_config, seed=int(seeds[0]))
    dt = float(world.config["dt"])
    max_time = dt * int(max_steps or DEFAULT_MAX_STEPS)
    rows = []
    for seed in seeds:
        for name, make in policies.items():
            world.reset(seed=int(seed))
            if memory is not None:
                memory.reset_context()
            r = run_traverse(world, make(), max_time=max_time)
            rows.append({
                "policy": name, "seed": int(seed), "completed": bool(r.success), "sim_time": r.time,
                "collisions": r.n_collisions, **{f"coll_{k}": v for k, v in r.collisions.items()},
                "path_length": r.path_length, "progress": r.progress,
                **{f"share_{k}": v for k, v in r.mode_shares.items()},
            })
    return rows
