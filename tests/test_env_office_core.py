"""DMARMEnv's small surfaces: the status bar text, reset options, pending configs, the warnings
for render without a mode and for stepping after the end (no slow runs: one env, a few steps)."""

from __future__ import annotations

import warnings
from dataclasses import replace

import pytest

from dmarm_gym.envs.office import DMARMOfficeEnv


@pytest.fixture(scope="module")
def env() -> DMARMOfficeEnv:
    e = DMARMOfficeEnv(config={"learn": False, "label_rate": 0.0, "decision_interval": 2})
    yield e
    e.close()


def test_status_lines_after_reset_and_with_a_mode_a_place_and_a_plan(env: DMARMOfficeEnv) -> None:
    env.reset(seed=0)
    n = env.memory.n_neurons
    goal_region = env.floor.region_at(*env.route.target[:2]) or "dock"
    assert env._last.label is None                                      # a fresh map knows no place
    assert env.status_lines() == [
        f"t    0.0 s   mode: -   place: unknown   region: {env.world.region}",
        f"goal: waypoint 1/{len(env.route.targets)} ({goal_region})   "
        f"neurons W/E/S {n['working']}/{n['episodic']}/{n['semantic']}   reward +0.00   return +0.00",
    ]
    env._mode = 2
    env._last = replace(env._last, label="corridor", confidence=0.876)
    env._plan_ok = True
    env._last_reward, env._episode_return = -1.5, 3.25
    env._region = None
    env.route.index = 2
    line0, line1 = env.status_lines()
    assert line0 == "t    0.0 s   mode: fast   place: corridor (0.88)   region: -"
    assert line1.startswith(f"goal: waypoint 3/{len(env.route.targets)} (")
    assert ", map plan   neurons" in line1 and line1.endswith("reward -1.50   return +3.25")
    env._mode = 0
    env.route.done = True
    assert "   mode: avoid   " in env.status_lines()[0]
    assert env.status_lines()[1].startswith("docked, map plan   neurons")
    env._plan_ok = False
    assert env.status_lines()[1].startswith("docked   neurons")


def test_render_without_a_render_mode_warns_and_returns_none(env: DMARMOfficeEnv) -> None:
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render\\(\\) called without a render_mode"):
        assert env.render() is None


def test_reset_options(env: DMARMOfficeEnv) -> None:
    with pytest.raises(TypeError, match="options must be None or a dict, got list"):
        env.reset(seed=0, options=[("config", {})])
    env.reset(seed=0, options={"other": 1, "config": None})           # other keys ignored
    assert env.config["decision_interval"] == 2
    env.reset(seed=0, options={"config": {"decision_interval": 3}})
    assert env.config["decision_interval"] == 3 and env.pending_config is None
    env.reset(seed=0, options={"config": {"decision_interval": 2}})
    assert env.config["decision_interval"] == 2


def test_pending_config_until_the_next_reset(env: DMARMOfficeEnv) -> None:
    env.reset(seed=0)
    assert env.pending_config is None
    with pytest.raises(TypeError, match="config must be a dict, got list"):
        env.configure([("decision_interval", 3)])
    env.configure({"decision_interval": 3})
    env.configure({"laser_sectors": 4})                                 # updates accumulate
    pending = env.pending_config
    assert pending["decision_interval"] == 3 and pending["laser_sectors"] == 4
    pending["decision_interval"] = 9                                    # a copy
    assert env.pending_config["decision_interval"] == 3 and env.config["decision_interval"] == 2
    env.reset(seed=0)
    assert env.pending_config is None and env.config["laser_sectors"] == 4
    env.reset(seed=0, options={"config": {"decision_interval": 2, "laser_sectors": 8}})


def test_a_new_floor_brings_its_slow_places_unless_they_are_given() -> None:
    e = DMARMOfficeEnv(config={"learn": False, "label_rate": 0.0})
    try:
        e.configure({"floor": "office_b"})
        assert e.pending_config["slow_places"] == ("lab", "kitchen")
        e.configure({"floor": "office", "slow_places": ("corridor",)})
        assert e.pending_config["slow_places"] == ("corridor",)
        assert e.config["slow_places"] == ("study area", "rest area")
        assert DMARMOfficeEnv(config={"floor": "office_b"}).config["slow_places"] == ("lab", "kitchen")
    finally:
        e.close()


def test_stepping_after_the_end_warns_once(env: DMARMOfficeEnv) -> None:
    env.reset(seed=0)
    env._warned_after_end = False
    env._episode_over = True
    with pytest.warns(UserWarning, match=r"step\(\) called after the episode ended"):
        env.step(0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.step(0)
    env.reset(seed=0)
    assert env._episode_over is False


def test_memory_obs_keys_are_the_map_entries(env: DMARMOfficeEnv) -> None:
    from dmarm_gym.envs.observation import MEMORY_KEYS

    assert env.memory_obs_keys == MEMORY_KEYS
    assert set(MEMORY_KEYS) <= set(env.observation_space.spaces)


def test_replay_only_when_docked_learning_and_enabled(env: DMARMOfficeEnv) -> None:
    env.reset(seed=0)
    n0 = env.n_replays
    env.step(0)                                     # not docked
    assert env.n_replays == n0
    env.route.done = True                           # docked, but the map is frozen (learn=False)
    _, _, terminated, _, info = env.step(0)
    assert terminated and info["replayed"] == 0 and env.n_replays == n0
    for replay_on_dock, expect in ((False, 0), (True, 1)):
        e = DMARMOfficeEnv(config={"label_rate": 0.0, "decision_interval": 2, "replay_on_dock": replay_on_dock})
        try:
            e.reset(seed=0)
            e.step(0)
            assert e.n_replays == 0                 # learning, not docked yet
            e.route.done = True
            e.step(0)
            assert e.n_replays == expect
        finally:
            e.close()


def test_action_checks_name_the_range_and_accept_each_integer_form(env: DMARMOfficeEnv) -> None:
    import numpy as np

    env.reset(seed=0)
    for bad in (3, -1, np.int64(3), np.array([-1])):
        with pytest.raises(ValueError, match=r"action must be in \[0, 2\], got -?\d"):
            env.step(bad)
    for bad in (1.0, True, np.bool_(False), "1", None, np.array([0.5])):
        with pytest.raises(TypeError, match=r"action must be an int in \[0, 2\], got"):
            env.step(bad)
    with pytest.raises(ValueError, match=r"action must be a single mode, got array of shape \(2, 1\)"):
        env.step(np.zeros((2, 1), dtype=np.int64))
    for good, mode in ((0, 0), (2, 2), (np.int32(1), 1), (np.array(2), 2), (np.array([[0]]), 0)):
        env.step(good)
        assert env._mode == mode


def test_the_old_world_is_closed_only_when_a_new_one_replaces_it() -> None:
    e = DMARMOfficeEnv(config={"learn": False, "label_rate": 0.0, "decision_interval": 2})
    try:
        e.reset(seed=0)
        old = e.world
        closed: list[object] = []
        old.close = lambda: closed.append(old)
        e.reset(seed=0, options={"config": {"decision_interval": 3}})      # same world
        assert e.world is old and closed == []
        e.reset(seed=0, options={"config": {"world_config": {"dt": 0.1, "people": {"count": {}}}}})
        assert e.world is not old and closed == [old]
    finally:
        e.close()


def test_frames_between_decisions_go_to_a_recording_video_or_the_frame_sink() -> None:
    import types

    e = DMARMOfficeEnv(config={"learn": False, "label_rate": 0.0, "decision_interval": 4}, render_mode="rgb_array")
    try:
        e.reset(seed=0)
        captured: list[int] = []
        video = types.SimpleNamespace(recording=False, frames_per_sec=None,
                                      _capture_frame=lambda: captured.append(1))
        e.set_record_video_wrapper(video)
        assert video.frames_per_sec == e.metadata["render_fps"] == 10
        e.step(0)
        assert captured == []                               # not recording: nothing
        video.recording = True
        e.step(0)
        assert len(captured) == 3                           # the 3 control steps between decisions
        e._video = None
        sink: list = []
        e._frame_sink = sink.append
        e.step(0)
        assert len(sink) == 3 and sink[0].ndim == 3 and len(captured) == 3
    finally:
        e.close()
