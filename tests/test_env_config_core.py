"""envs/config.py: the defaults against docs/env.md's tables, each check at its boundary, the
conversions validate_config makes, FrozenConfig, and the reward terms of envs/step.py by hand."""

from __future__ import annotations

import ast
import copy
import math
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

from dmarm_gym.envs.config import FLOOR_SLOW_PLACES, FrozenConfig, default_config, validate_config
from dmarm_gym.envs.step import REWARD_TERMS, StepStats, reward_terms, total_reward

DOCS = Path(__file__).resolve().parents[1] / "docs" / "env.md"


def _doc_defaults() -> dict:
    """key -> default from docs/env.md's configuration and reward tables."""
    out: dict = {}
    keys = set(default_config())
    for line in DOCS.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 2 or not cells[0].startswith("`"):
            continue
        names = [n for n in re.findall(r"`([a-z_]+)`", cells[0]) if n in keys and n != "slow_places"]
        if not names or cells[1].startswith("see") or " / " in cells[1]:
            continue
        text = cells[1].replace("`", "").replace(" each", "").replace(" m/s", "")
        try:
            values = ast.literal_eval("[" + text + "]")
        except (ValueError, SyntaxError):
            continue
        if len(values) == 1 and len(names) > 1:
            values = values * len(names)
        assert len(values) == len(names), line
        out.update(zip(names, values, strict=True))
    return out


def test_defaults_are_the_documented_ones() -> None:
    doc = _doc_defaults()
    cfg = default_config()
    missing = sorted(set(cfg) - set(doc) - {"floor", "slow_places"})
    assert missing == [], f"keys without a documented default: {missing}"
    for key, value in doc.items():
        assert cfg[key] == value and type(cfg[key]) is type(value), key
    assert cfg["floor"] == "office" and cfg["slow_places"] == ("study area", "rest area")
    assert default_config("office_b")["slow_places"] == ("lab", "kitchen")
    assert FLOOR_SLOW_PLACES == {"office": ("study area", "rest area"), "office_b": ("lab", "kitchen")}
    assert default_config("my_floor.json")["slow_places"] == ()


@pytest.mark.parametrize(("key", "value"), [
    ("waypoint_range", 1e-9), ("max_episode_time", 1e-9), ("serious_speed", 0.0), ("fault_speed", 0.0),
    ("speed_limit", 0.0), ("label_typo_prob", 0.0), ("label_typo_prob", 1.0), ("label_garble_prob", 1.0),
    ("label_rate", 0.0), ("label_rate", 10.0), ("reward_time", -1e300), ("laser_sectors", 1),
    ("replay_sweeps", 1), ("memory_seed", 0), ("memory_seed", None), ("decision_interval", np.int64(2)),
    ("max_speed", np.float32(0.25)), ("learn", np.bool_(False)), ("floor", Path("office")),
    ("terminate_on", ()), ("slow_places", ()), ("memory_path", Path("m.npz")),
])
def test_values_at_the_limits_are_accepted(key: str, value) -> None:
    assert validate_config({key: value})[key] == value


@pytest.mark.parametrize(("key", "value", "exc", "match"), [
    ("waypoint_range", 0.0, ValueError, "finite and > 0"), ("dock_radius", -0.1, ValueError, "finite and > 0"),
    ("graph_refresh", math.inf, ValueError, "finite and > 0"),
    ("fault_speed", -1e-9, ValueError, "finite and >= 0"), ("speed_limit", math.inf, ValueError, ">= 0"),
    ("label_garble_prob", -0.01, ValueError, r"in \[0, 1\]"), ("label_garble_prob", 1.01, ValueError, r"\[0, 1\]"),
    ("label_rate", 10.01, ValueError, r"in \[0, 10\] utterances/s"), ("label_rate", math.inf, ValueError, "label_rate"),
    ("label_rate", "1", TypeError, "label_rate'] must be a number"), ("label_rate", True, TypeError, "label_rate"),
    ("reward_wall", math.nan, ValueError, "must be finite"), ("reward_serious", None, TypeError, "must be a number"),
    ("max_speed", True, TypeError, "max_speed'] must be a number"),
    ("replay_sweeps", 0, ValueError, r"replay_sweeps'\] must be >= 1"), ("laser_sectors", 1.0, TypeError, "an int"),
    ("replay_on_dock", None, TypeError, "replay_on_dock'] must be a bool"),
    ("memory_seed", 1.0, ValueError, "memory_seed"), ("memory_seed", True, ValueError, "memory_seed"),
    ("floor", "", TypeError, "floor"), ("floor", 3, TypeError, "config\\['floor'\\] must be a floor name"),
    ("slow_places", ["lab", 3], TypeError, r"place names \(str\), got 3"), ("slow_places", 5, TypeError, "slow_places"),
    ("terminate_on", 5, TypeError, "terminate_on"), ("terminate_on", ["person", "cat"], ValueError, r"\['cat'\]"),
    ("observation", "Dict", ValueError, "observation"),
])
def test_each_value_check(key: str, value, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        validate_config({key: value})


def test_conversions_and_copies() -> None:
    world = {"people": 3}
    cfg = validate_config({"decision_interval": np.int64(3), "max_speed": 1, "learn": np.bool_(True),
                           "label_rate": 1, "terminate_on": ["wall", "person"], "slow_places": ["lab"],
                           "world_config": world, "memory_seed": np.int64(4)})
    assert type(cfg["decision_interval"]) is int and type(cfg["max_speed"]) is float
    assert type(cfg["learn"]) is bool and type(cfg["label_rate"]) is float and type(cfg["memory_seed"]) is int
    assert cfg["terminate_on"] == ("wall", "person") and cfg["slow_places"] == ("lab",)
    assert cfg["world_config"] == world and cfg["world_config"] is not world
    assert cfg["memory_config"] is None


def test_base_and_non_mapping_configs() -> None:
    base = default_config("office_b")
    assert validate_config({}, base=base)["slow_places"] == ("lab", "kitchen")
    assert validate_config(None, base=base)["floor"] == "office_b"
    with pytest.raises(TypeError, match="config must be a dict, got list"):
        validate_config([("learn", False)])
    with pytest.raises(ValueError, match=r"unknown config key\(s\): 'qqq'; known keys"):
        validate_config({"qqq": 1})


def test_frozen_config_refuses_every_change_and_copies_stay_frozen() -> None:
    fc = FrozenConfig({"a": 1, "b": [1]})
    for change in (lambda: fc.__setitem__("a", 2), lambda: fc.__delitem__("a"), lambda: fc.update(a=2),
                   lambda: fc.pop("a"), lambda: fc.popitem(), lambda: fc.setdefault("c", 1), fc.clear):
        with pytest.raises(TypeError, match="read-only.*configure"):
            change()
    with pytest.raises(TypeError, match="read-only"):
        fc |= {"a": 2}
    assert fc == {"a": 1, "b": [1]}
    for other in (copy.copy(fc), copy.deepcopy(fc), pickle.loads(pickle.dumps(fc))):
        assert type(other) is FrozenConfig and other == fc
    deep = copy.deepcopy(fc)
    assert deep["b"] is not fc["b"] and copy.copy(fc)["b"] is fc["b"]
    assert dict(fc) == {"a": 1, "b": [1]}


def test_step_stats_defaults_are_fresh_zeros() -> None:
    a, b = StepStats(), StepStats()
    assert (a.n_steps, a.progress, a.speeding, a.serious, a.label, a.utterance, a.replayed) == \
        (0, 0.0, 0.0, False, None, None, 0)
    assert a.collisions == a.at_fault == {"wall": 0, "furniture": 0, "person": 0} and a.inserted == [0, 0, 0]
    a.collisions["wall"] += 1
    a.inserted[0] += 1
    assert b.collisions["wall"] == 0 and b.inserted == [0, 0, 0] and a.at_fault["wall"] == 0


def test_reward_terms_by_hand() -> None:
    cfg = {"reward_progress": 2.0, "reward_time": -0.5, "reward_wall": -1.0, "reward_furniture": -3.0,
           "reward_person": -7.0, "reward_serious": -11.0, "reward_speeding": -4.0}
    st = StepStats(n_steps=4, progress=1.5, speeding=0.25, serious=True,
                   collisions={"wall": 9, "furniture": 9, "person": 9},
                   at_fault={"wall": 1, "furniture": 2, "person": 3})
    terms = reward_terms(st, cfg, dt=0.1)
    assert list(terms) == list(REWARD_TERMS) == ["progress", "time", "wall", "furniture", "person", "serious",
                                                 "speeding"]
    assert terms == {"progress": 3.0, "time": pytest.approx(-0.2), "wall": -1.0, "furniture": -6.0,
                     "person": -21.0, "serious": -11.0, "speeding": -1.0}
    assert reward_terms(StepStats(), cfg, dt=0.1)["serious"] == 0.0
    assert total_reward(terms) == pytest.approx(3.0 - 0.2 - 1.0 - 6.0 - 21.0 - 11.0 - 1.0)


def test_total_reward_sums_left_to_right_in_term_order() -> None:
    # float addition is not associative: 1e16 + 1 - 1e16 is 0 left to right, 1 in other orders
    terms = {"progress": 1e16, "time": 1.0, "wall": -1e16, "furniture": 0.0, "person": 0.0, "serious": 0.0,
             "speeding": 0.0}
    assert total_reward(terms) == 0.0
    terms = {"progress": 1.0, "time": 1e16, "wall": -1e16, "furniture": 0.0, "person": 0.0, "serious": 0.0,
             "speeding": 0.5}
    assert total_reward(terms) == 0.5 and type(total_reward(terms)) is float
