"""Env configuration: defaults, unknown keys, bad values, memory files."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym  # noqa: E402
import networkx as nx  # noqa: E402
import pytest  # noqa: E402

import dmarm_gym  # noqa: E402, F401
from dmarm_gym.envs import default_config, validate_config  # noqa: E402
from dmarm_gym.envs.office import DMARMOfficeBEnv, DMARMOfficeEnv  # noqa: E402
from dmarm_gym.memory import DMARM  # noqa: E402


def test_defaults_validate_and_are_fresh() -> None:
    a, b = default_config(), default_config()
    assert a == b and a is not b
    assert validate_config(None) == validate_config({})
    assert validate_config({"decision_interval": 3})["decision_interval"] == 3
    assert DMARMOfficeEnv.default_config()["floor"] == "office"
    assert DMARMOfficeBEnv.default_config()["floor"] == "office_b"
    assert set(DMARMOfficeBEnv.default_config()["slow_places"]) == {"lab", "kitchen"}


def test_unknown_key_is_named_with_a_hint() -> None:
    with pytest.raises(ValueError, match=r"'decision_intervall'.*did you mean 'decision_interval'"):
        validate_config({"decision_intervall": 5})
    with pytest.raises(ValueError, match="'zzz'"):
        gym.make("DMARMOffice-v0", config={"zzz": 1})


@pytest.mark.parametrize(
    ("key", "value", "exc"),
    [
        ("observation", "image", ValueError),
        ("decision_interval", 0, ValueError),
        ("decision_interval", 2.5, TypeError),
        ("laser_sectors", True, TypeError),
        ("use_memory_obs", "yes", TypeError),
        ("learn", 1, TypeError),
        ("label_rate", -0.1, ValueError),
        ("label_rate", float("nan"), ValueError),
        ("label_typo_prob", 1.5, ValueError),
        ("reward_time", float("inf"), ValueError),
        ("reward_person", "a lot", TypeError),
        ("max_episode_time", 0.0, ValueError),
        ("waypoint_range", float("nan"), ValueError),
        ("serious_speed", -1.0, ValueError),
        ("terminate_on", ("lava",), ValueError),
        ("terminate_on", "person", TypeError),
        ("goal_source", "oracle", ValueError),
        ("memory_variant", "lstm", ValueError),
        ("memory_seed", -3, ValueError),
        ("memory_config", [1, 2], TypeError),
        ("world_config", "fast", TypeError),
        ("memory_path", 42, TypeError),
        ("slow_places", "study area", TypeError),
    ],
)
def test_bad_values_are_rejected_naming_the_key(key: str, value: object, exc: type) -> None:
    with pytest.raises(exc, match=key):
        validate_config({key: value})


def test_config_must_be_a_dict() -> None:
    with pytest.raises(TypeError, match="config must be a dict"):
        validate_config([("learn", False)])  # type: ignore[arg-type]


def test_env_level_checks() -> None:
    with pytest.raises(ValueError, match="slow_places.*kitchen"):
        DMARMOfficeEnv(config={"slow_places": ("kitchen",)})
    with pytest.raises(ValueError, match="render_mode"):
        DMARMOfficeEnv(render_mode="ascii")
    with pytest.raises(ValueError, match="memory_path"):
        DMARMOfficeEnv(config={"memory_path": "/nonexistent/map.npz"})
    with pytest.raises(ValueError, match="people"):  # the world validates its own config
        DMARMOfficeEnv(config={"world_config": {"people": {"count": {"nobody": 1}}}})


def test_memory_file_must_fit_the_floor(tmp_path) -> None:
    env = DMARMOfficeEnv(config={"learn": False})
    dim, labels = env.world.feature_dim, env.memory.labels
    wrong_labels = DMARM(input_dim=dim, labels=("lab", "hallway", "kitchen"), seed=0)
    p1 = tmp_path / "labels.npz"
    wrong_labels.save(p1)
    with pytest.raises(ValueError, match="labels"):
        DMARMOfficeEnv(config={"memory_path": str(p1)})
    wrong_dim = DMARM(input_dim=dim + 1, labels=labels, seed=0)
    p2 = tmp_path / "dim.npz"
    wrong_dim.save(p2)
    with pytest.raises(ValueError, match="input_dim"):
        DMARMOfficeEnv(config={"memory_path": str(p2)})
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"not a map")
    with pytest.raises(ValueError):
        DMARMOfficeEnv(config={"memory_path": str(corrupt)})


def test_saved_map_is_loaded(tmp_path) -> None:
    env = DMARMOfficeEnv(config={"decision_interval": 2})
    env.reset(seed=0)
    for _ in range(40):
        env.step(0)
    path = tmp_path / "map.npz"
    env.memory.save(path)
    loaded = DMARMOfficeEnv(config={"memory_path": str(path), "learn": False})
    assert loaded.memory.n_neurons == env.memory.n_neurons
    assert loaded.memory.n_neurons["episodic"] > 0
    assert nx.utils.graphs_equal(loaded.memory.to_networkx(), env.memory.to_networkx())
    obs, _ = loaded.reset(seed=0)
    assert obs["activation"][0] > 0.0  # the first observation already reflects the loaded map
