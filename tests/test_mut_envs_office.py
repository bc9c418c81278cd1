"""``envs/office.py`` behaviour found unpinned by mutation samples (``tools/mutation.py``).

Scripted scenes as in ``test_env_scripted.py``: the world's step is replaced by a script of
contacts, speeds and regions, so every expected value is worked out by hand.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_env_scripted import KINDS, _script

from dmarm_gym.envs.office import DMARMOfficeEnv


def _env(**cfg) -> DMARMOfficeEnv:
    base = {"learn": False, "label_rate": 0.0, "decision_interval": 2, "terminate_on": ("person",),
            "slow_places": (), "goal_source": "route", "world_config": {"dt": 0.1}}
    base.update(cfg)
    return DMARMOfficeEnv(config=base)


@pytest.fixture()
def env():
    e = _env()
    yield e
    e.close()


def test_reset_info_reports_no_collision_before_and_after_a_serious_one(env, monkeypatch) -> None:
    _, info = env.reset(seed=0)
    assert info["serious_collision"] is False and info["docked"] is False
    assert info["progress"] == 0.0 and info["replayed"] == 0
    assert info["collisions"] == dict.fromkeys(KINDS, 0) == info["episode_collisions"]
    assert info["at_fault"] == dict.fromkeys(KINDS, 0) == info["episode_at_fault"]
    assert "rewards" not in info and "is_success" not in info
    # a serious person contact (robot at 1 m/s straight into the person's side) ends the episode
    x, y, _ = env.world.pose
    monkeypatch.setattr(type(env.world), "people_positions", property(lambda self: np.array([[x + 0.4, y]])))
    _script(env, monkeypatch, [{"contacts": {"person": 1}, "v": 0.0}, {}], v0=1.0)
    _, _, terminated, _, info = env.step(0)
    assert terminated and info["serious_collision"] is True
    monkeypatch.undo()
    _, info = env.reset(seed=1)                       # the next episode starts clean
    assert info["serious_collision"] is False
    assert info["episode_collisions"] == dict.fromkeys(KINDS, 0)


@pytest.mark.parametrize("how", ["terminated", "truncated"])
def test_a_step_after_a_real_end_warns_once(monkeypatch, how: str) -> None:
    import warnings

    e = _env(max_episode_time=0.2)                  # two control steps of 0.1 s: one env step
    try:
        e.reset(seed=0)
        if how == "terminated":                     # a serious person contact at 1 m/s
            x, y, _ = e.world.pose
            monkeypatch.setattr(type(e.world), "people_positions",
                                property(lambda self: np.array([[x + 0.4, y]])))
            _script(e, monkeypatch, [{"contacts": {"person": 1}}, {}, {}, {}], v0=1.0)
        else:
            _script(e, monkeypatch, [{}, {}, {}, {}])
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            _, _, terminated, truncated, _ = e.step(0)
        assert (terminated, truncated) == ((True, False) if how == "terminated" else (False, True))
        with pytest.warns(UserWarning, match=r"step\(\) called after the episode ended"):
            e.step(0)
        with warnings.catch_warnings():
            warnings.simplefilter("error")          # once only
            e.step(0)
    finally:
        monkeypatch.undo()
        e.close()


def _people(monkeypatch, env: DMARMOfficeEnv, *xy: tuple[float, float]) -> None:
    monkeypatch.setattr(type(env.world), "people_positions", property(lambda self: np.array(xy)))


def test_a_person_contact_is_blamed_from_the_nearest_person_and_the_heading(monkeypatch) -> None:
    import math

    e = _env(fault_speed=0.1, terminate_on=(), decision_interval=1)
    try:
        e.reset(seed=0)
        x, y, _ = e.world.pose
        # heading 0, the nearest person 0.30 m ahead, another 0.35 m behind: driving at
        # 0.5 m/s into the one ahead (impact +0.5 >= 0.1): the robot's fault
        _people(monkeypatch, e, (x + 0.3, y), (x - 0.35, y))
        _script(e, monkeypatch, [{"contacts": {"person": 1}, "v": 0.5, "pose": (x, y, 0.0)}], v0=0.5)
        e.world._pose = (x, y, 0.0)
        info = e.step(0)[-1]
        assert info["collisions"]["person"] == 1 and info["at_fault"]["person"] == 1
        # the nearest one behind (0.30 m), the farther one ahead: impact -0.5, not its fault
        _people(monkeypatch, e, (x + 0.35, y), (x - 0.3, y))
        _script(e, monkeypatch, [{"contacts": {"person": 1}, "v": 0.5, "pose": (x, y, 0.0)}], v0=0.5)
        info = e.step(0)[-1]
        assert info["collisions"]["person"] == 1 and info["at_fault"]["person"] == 0
        # heading +90 degrees, the person 0.4 m to the north: straight ahead, the robot's fault;
        # a person 0.4 m to the east is beside it (cos 90 degrees = 0 < 0.1): not its fault
        for person, fault in (((x, y + 0.4), 1), ((x + 0.4, y), 0), ((x, y - 0.4), 0)):
            _people(monkeypatch, e, person)
            _script(e, monkeypatch, [{"contacts": {"person": 1}, "v": 0.5, "pose": (x, y, math.pi / 2)}],
                    v0=0.5)
            e.world._pose = (x, y, math.pi / 2)
            info = e.step(0)[-1]
            assert info["at_fault"]["person"] == fault, person
        assert info["episode_collisions"]["person"] == 5 and info["episode_at_fault"]["person"] == 2
    finally:
        monkeypatch.undo()
        e.close()


def test_an_empty_action_array_is_not_a_mode(env) -> None:
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be a single mode, got array of shape \(0,\)"):
        env.step(np.array([], dtype=np.int64))
    with pytest.raises(ValueError, match=r"action must be a single mode, got array of shape \(2,\)"):
        env.step(np.array([0, 1]))
    assert env.step(np.array([[2]]))[-1]["time"] > 0.0     # one element of any shape is a mode
