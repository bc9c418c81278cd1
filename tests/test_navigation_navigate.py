"""Driving to a named place on a map learned by the office env."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import pytest  # noqa: E402

from dmarm_gym.envs.office import DMARMOfficeEnv  # noqa: E402
from dmarm_gym.navigation import TopoPlanner, navigate_to  # noqa: E402


@pytest.fixture(scope="module")
def mapped_env():
    """An env whose memory learned one full traverse (labels every ~1 s)."""
    env = DMARMOfficeEnv(config={"label_rate": 1.0})
    _, info = env.reset(seed=1000)
    for _ in range(2000):
        _, _, term, trunc, info = env.step(2 if info["region"] == "corridor" else 0)
        if term or trunc:
            break
    assert info["docked"]
    env.configure({"learn": False})  # applied at the resets of the tests
    return env


def test_map_knows_the_places(mapped_env) -> None:
    planner = TopoPlanner(mapped_env.memory.to_networkx())
    assert set(planner.places) == set(mapped_env.places)


@pytest.mark.parametrize("place", ["corridor", "rest area"])
def test_navigate_to_a_named_place(mapped_env, place: str) -> None:
    mapped_env.reset(seed=7)
    before = mapped_env.memory.n_neurons
    result = navigate_to(mapped_env, mapped_env.memory, place, max_time=150.0)
    assert result["arrived"], result
    assert result["reason"] == "arrived"
    assert result["region"] == place  # ground truth agrees with the map's label
    assert 0.0 < result["time"] <= 150.0 and result["distance"] > 1.0
    assert len(result["path_nodes"]) >= 2
    assert mapped_env.memory.n_neurons == before  # the map is frozen by default


def test_navigate_gives_up_at_max_time(mapped_env) -> None:
    mapped_env.reset(seed=8)
    result = navigate_to(mapped_env, mapped_env.memory, "rest area", max_time=2.0)
    assert not result["arrived"] and result["reason"] == "timeout"
    assert result["time"] == pytest.approx(2.0, abs=0.11)


def test_navigate_rejects_unknown_places_and_bad_arguments(mapped_env) -> None:
    with pytest.raises(ValueError, match=r"'kitchen'.*corridor"):
        navigate_to(mapped_env, mapped_env.memory, "kitchen")
    with pytest.raises(ValueError, match="max_time"):
        navigate_to(mapped_env, mapped_env.memory, "corridor", max_time=-1.0)
    with pytest.raises(TypeError, match="World"):
        navigate_to(object(), mapped_env.memory, "corridor")


def test_navigate_localised_by_the_sequence_filter(mapped_env) -> None:
    """``localise="sequence"``: the filter's estimate picks the start node; the frozen map
    still gets the robot there, and a bad option names the choices."""
    mapped_env.reset(seed=7)
    before = mapped_env.memory.n_neurons
    result = navigate_to(mapped_env, mapped_env.memory, "corridor", max_time=150.0, localise="sequence")
    assert result["arrived"] and result["region"] == "corridor", result
    assert mapped_env.memory.n_neurons == before
    with pytest.raises(ValueError, match="'sequence'"):
        navigate_to(mapped_env, mapped_env.memory, "corridor", localise="particle")
