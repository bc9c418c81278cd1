"""Teach a map the place rules by speech: one more tour of the floor, the user says the rules.

After ``dmarm map`` has built the map, the robot drives the floor's tour once more with the map
frozen while the simulated user states the true rules of the place it is in ("this is a quiet
zone", "the kitchen is busy now"; :class:`dmarm_gym.envs.rules.RuleSpeaker`). Each parsed rule
attaches to the place the utterance names, or else to the place the map believes the robot is
in (the semantic label of the map node nearest the robot's pose, as ``DMARMNav-v0`` localises), so a wrong belief puts the rule in the wrong
place, as it would on a robot. The votes go into ``memory.meta["place_rules"]`` and are saved
with the map.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from dmarm_gym.envs.rules import PlaceRules, RuleSpeaker, check_rules, default_rules

__all__ = ["learn_rules", "true_rules"]

#: rule utterances per second while the robot is in a place with rules
DEFAULT_RULE_RATE = 0.3


def true_rules(floor: Any, rules: Mapping[str, Sequence[str]] | None = None) -> dict[str, tuple[str, ...]]:
    """The ground-truth rules of ``floor`` (a :class:`~dmarm_gym.world.Floor`): ``rules`` if
    given (validated), else :func:`~dmarm_gym.envs.rules.default_rules`."""
    if rules is None:
        rules = default_rules(floor)
    return check_rules(rules, floor.place_names)


def learn_rules(memory: Any, floor: str | Any, rules: Mapping[str, Sequence[str]] | None = None,
                seed: int = 0, traverses: int = 1, rate: float = DEFAULT_RULE_RATE,
                max_steps: int | None = None) -> PlaceRules:
    """Drive ``traverses`` tours with ``memory`` frozen while the user speaks the rules; store
    the learned votes in ``memory.meta["place_rules"]`` (added to any votes already there).

    :param memory: a :class:`~dmarm_gym.memory.DMARM` whose labels are the floor's places.
    :param floor: floor name, JSON path or :class:`~dmarm_gym.world.Floor`.
    :param rules: ground truth ``{place: [rule, ...]}`` (default: :func:`true_rules`).
    :param seed: seed of the tour (world and speech).
    :return: the learned :class:`~dmarm_gym.envs.rules.PlaceRules`.
    :raises ValueError: unknown places or rules, or a memory whose labels differ from the floor's.
    """
    from dmarm_gym.experiments import runner
    from dmarm_gym.world import Floor

    fl = Floor.load(floor)
    truth = true_rules(fl, rules)
    if set(memory.labels) != set(fl.place_names):
        raise ValueError(f"the map's labels {list(memory.labels)} differ from the places of floor "
                         f"{fl.name!r}: {list(fl.place_names)}")
    from dmarm_gym.navigation.planner import TopoPlanner

    known = PlaceRules.from_meta(memory.labels, memory.meta.get("place_rules"))
    if known.rate != rate:
        known = PlaceRules(memory.labels, rate=rate)   # votes at another rate cannot be pooled
    speaker = RuleSpeaker(truth, rate=rate)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5275]))
    planner = TopoPlanner(memory.to_networkx())
    label = {n: d.get("label") for n, d in planner.graph.nodes(data=True)}
    dt = 0.1
    for s in runner.drive(fl, traverses, seed=seed, label_rate=0.0, max_steps=max_steps):
        if not isinstance(s, runner.Sample):
            continue
        node = planner.nearest_node(s.pose[:2])   # where the map puts the robot, as DMARMNav-v0 does
        believed = None if node is None else label[node]
        known.expose(believed, dt)
        text = speaker.maybe_utter(s.region, rng)
        if text is not None:
            known.hear(text, believed)
    memory.meta["place_rules"] = known.to_meta()
    return known
