"""``envs/registration.py``, ``envs/video.py`` and ``envs/design.py`` on scripted fakes.

The fifth mutation pass added these modules to ``tools/mutation.py``; their older tests drive
the real office env (seconds per run), so these pin the same behaviour on fakes whose right
answer is known by hand.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

from dmarm_gym.envs import design, video
from dmarm_gym.envs.registration import ENV_IDS, VECTOR_ENTRY_POINTS, register_envs


# -- registration -----------------------------------------------------------------------------
def test_register_envs_restores_every_missing_id_with_its_entry_points() -> None:
    register_envs()
    ids = list(ENV_IDS)
    saved = {i: gym.envs.registration.registry.pop(i) for i in ids[1:]}   # all but the first
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")        # the first id is there: no "Overriding" warning
            register_envs()
        for env_id in ids:
            spec = gym.spec(env_id)
            assert spec.entry_point == ENV_IDS[env_id]
            assert spec.vector_entry_point == VECTOR_ENTRY_POINTS[env_id]
            assert spec.nondeterministic is True
    finally:
        for env_id, spec in saved.items():
            gym.envs.registration.registry[env_id] = spec


# -- video ------------------------------------------------------------------------------------
class _Base:
    """A fake rgb_array env: frame k is a 1x1 image of value k; an episode lasts ``n`` steps."""

    metadata = {"render_fps": 10}

    def __init__(self, n: int = 3, render_mode: str | None = "rgb_array") -> None:
        self.render_mode = render_mode
        self.n, self.t, self.k = n, 0, 0
        self._frame_sink = None
        self.seeds: list[int] = []
        self.actions: list[int] = []

    def render(self) -> np.ndarray:
        self.k += 1
        return np.full((1, 1, 3), self.k, dtype=np.uint8)

    def reset(self, seed: int):
        self.seeds.append(seed)
        self.t = 0
        return 0, {"t": 0}

    def step(self, action: int):
        self.actions.append(action)
        if self._frame_sink is not None:          # one frame between decisions
            self._frame_sink(self.render())
        self.t += 1
        return self.t, 0.0, self.t >= self.n, False, {"t": self.t}


class _Wrapped:
    def __init__(self, base: _Base) -> None:
        self.unwrapped = base

    def __getattr__(self, name):
        return getattr(self.unwrapped, name)


def test_recorder_needs_rgb_array_and_takes_the_fps_of_the_base_env() -> None:
    with pytest.raises(ValueError, match="rgb_array"):
        video.ControlRateRecorder(_Base(render_mode="human"))
    rec = video.ControlRateRecorder(_Wrapped(_Base()))
    assert rec.fps == 10.0 and isinstance(rec.fps, float) and rec.frames == []


def test_record_episode_films_every_frame_until_the_end_then_detaches() -> None:
    base = _Base(n=3)
    frames, info = video.record_episode(_Wrapped(base), lambda obs: obs + 7, seed=5, path=None)
    # reset frame, then per step: the env's frame between decisions and the captured one
    assert [int(f[0, 0, 0]) for f in frames] == [1, 2, 3, 4, 5, 6, 7]
    assert info == {"t": 3} and base.seeds == [5] and base.actions == [7, 8, 9]
    assert base._frame_sink is None


def test_record_episode_stops_at_max_steps_and_saves(monkeypatch, tmp_path) -> None:
    import dmarm_gym.world.video as wv

    saved = []
    monkeypatch.setattr(wv, "write_video", lambda frames, path, fps: saved.append((len(frames), path, fps)))
    base = _Base(n=100)
    frames, info = video.record_episode(base, lambda obs: 0, seed=1, path=tmp_path / "a.mp4", max_steps=2)
    assert len(frames) == 1 + 2 * 2 and info == {"t": 2}
    assert saved == [(5, tmp_path / "a.mp4", 10.0)]


# -- design -----------------------------------------------------------------------------------
class _FakeOffice:
    """Episodes of ``episode_len`` steps in region "kitchen" (slow) or "hall"; the reward of a
    step is the action, contacts: one per episode in mode 2, at fault when also in a slow place."""

    episode_len = 2

    def __init__(self, config: dict) -> None:
        self.config = {"slow_places": ["kitchen"], **config}
        self.made_with = config
        self.closed = False

    def reset(self, seed: int):
        self.seed, self.steps = seed, 0
        self.region = "kitchen" if seed % 2 == 0 else "hall"
        return None, self._info(0, 0)

    def _info(self, person: int, fault: int) -> dict:
        return {"region": self.region, "time": 0.1 * self.steps,
                "episode_collisions": {"person": person}, "episode_at_fault": {"person": fault},
                "docked": self.steps == self.episode_len and self.region == "hall"}

    def step(self, action: int):
        self.steps += 1
        done = self.steps >= self.episode_len
        person = int(action == 2)
        fault = int(action == 2 and self.region == "kitchen")
        return None, float(action), done, False, self._info(person, fault)

    def close(self) -> None:
        self.closed = True


def test_compare_policies_by_hand_on_a_fake_office(monkeypatch) -> None:
    import dmarm_gym.envs.office as office

    made = []

    class Office(_FakeOffice):
        def __init__(self, config):
            super().__init__(config)
            made.append(self)

    monkeypatch.setattr(office, "DMARMOfficeEnv", Office)
    res = design.compare_policies(episodes=2, seed=10, config={"learn": True, "x": 1})
    assert made[0].made_with == {"learn": False, "x": 1} and made[0].closed
    assert list(res) == ["fixed avoid", "fixed wall", "fixed fast",
                         "place rule (avoid in slow places, fast elsewhere)",
                         "reversed rule (fast in slow places, avoid elsewhere)"]
    # seeds 10 (kitchen) and 11 (hall), two steps each; a step's reward is the action
    assert res["fixed avoid"] == {"return_mean": 0.0, "return_se": 0.0, "time_mean": 0.2,
                                  "person_contacts_mean": 0.0, "person_at_fault_mean": 0.0,
                                  "docked_share": 0.5}
    assert res["fixed wall"]["return_mean"] == 2.0 and res["fixed wall"]["return_se"] == 0.0
    fast = res["fixed fast"]
    assert fast["return_mean"] == 4.0 and fast["person_contacts_mean"] == 1.0
    assert fast["person_at_fault_mean"] == 0.5             # at fault in the kitchen only
    # place rule: 0 + 0 in the kitchen, 2 + 2 in the hall -> returns 0 and 4
    rule = res["place rule (avoid in slow places, fast elsewhere)"]
    assert rule["return_mean"] == 2.0
    assert rule["return_se"] == pytest.approx(np.std([0.0, 4.0], ddof=1) / np.sqrt(2))   # = 2
    assert rule["return_se"] == pytest.approx(2.0)
    assert rule["person_contacts_mean"] == 0.5 and rule["person_at_fault_mean"] == 0.0
    rev = res["reversed rule (fast in slow places, avoid elsewhere)"]
    assert rev["return_mean"] == 2.0 and rev["person_at_fault_mean"] == 0.5
    one = design.compare_policies(episodes=1, seed=11)
    assert one["fixed wall"]["return_se"] == 0.0 and one["fixed wall"]["docked_share"] == 1.0


def test_compare_policies_floor_b_and_bad_arguments(monkeypatch) -> None:
    import dmarm_gym.envs.office as office

    monkeypatch.setattr(office, "DMARMOfficeBEnv", _FakeOffice)
    monkeypatch.setattr(office, "DMARMOfficeEnv", None)      # must not be used for office_b
    assert design.compare_policies(episodes=1, seed=0, floor="office_b")["fixed fast"]["return_mean"] == 4.0
    with pytest.raises(ValueError, match="episodes must be >= 1, got 0"):
        design.compare_policies(episodes=0)
    with pytest.raises(ValueError, match="floor must be 'office' or 'office_b', got 'attic'"):
        design.compare_policies(episodes=1, floor="attic")


def test_design_main_prints_one_row_per_policy(monkeypatch, capsys) -> None:
    calls = []

    def fake(episodes, seed, floor):
        calls.append((episodes, seed, floor))
        return {"p": {"return_mean": 1.25, "return_se": 0.5, "time_mean": 12.4, "person_contacts_mean": 0.25,
                      "person_at_fault_mean": 0.0, "docked_share": 0.5}}

    monkeypatch.setattr(design, "compare_policies", fake)
    assert design.main([]) == 0
    assert design.main(["--episodes", "3", "--seed", "7", "--floor", "office_b"]) == 0
    assert calls == [(8, 1000, "office"), (3, 7, "office_b")]
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("| policy | return")
    assert out[2] == "| p | 1.2 ± 0.5 | 12 | 0.2 | 0.0 | 0.50 |"


# -- the package's lazy env classes -----------------------------------------------------------
def test_env_classes_load_lazily_and_unknown_names_raise() -> None:
    import dmarm_gym.envs as envs
    from dmarm_gym.envs import office

    assert envs.DMARMOfficeEnv is office.DMARMOfficeEnv
    assert envs.DMARMOfficeBEnv is office.DMARMOfficeBEnv and envs.DMARMEnv is office.DMARMEnv
    with pytest.raises(AttributeError, match="module 'dmarm_gym.envs' has no attribute 'Nope'"):
        envs.Nope  # noqa: B018


class _Endless:
    """A fake env whose episodes never end (frames are one shared array: cheap)."""

    metadata = {"render_fps": 10}
    render_mode = "rgb_array"
    frame = np.zeros((1, 1, 3), dtype=np.uint8)

    def __init__(self) -> None:
        self.steps = 0

    def render(self) -> np.ndarray:
        return self.frame

    def reset(self, seed: int):
        return 0, {}

    def step(self, action: int):
        self.steps += 1
        return 0, 0.0, False, False, {}


def test_record_episode_stops_an_endless_episode_after_100000_steps() -> None:
    env = _Endless()
    frames, info = video.record_episode(env, lambda obs: 0, seed=0, path=None)
    assert env.steps == 100_000 and len(frames) == 100_001 and info == {}


@pytest.mark.parametrize("mode", [None, "human", "rgb_array_list", "ansi"])
def test_recorder_refuses_every_other_render_mode(mode) -> None:
    with pytest.raises(ValueError, match="recording needs an env made with render_mode='rgb_array'"):
        video.ControlRateRecorder(_Base(render_mode=mode))


def test_compare_policies_defaults_are_eight_episodes_from_seed_1000_on_the_office(monkeypatch) -> None:
    import dmarm_gym.envs.office as office

    seeds = []

    class Office(_FakeOffice):
        def reset(self, seed):
            seeds.append(seed)
            return super().reset(seed)

    monkeypatch.setattr(office, "DMARMOfficeEnv", Office)
    monkeypatch.setattr(office, "DMARMOfficeBEnv", None)
    res = design.compare_policies()
    assert seeds == list(range(1000, 1008)) * 5                 # the same 8 seeds for each of 5 policies
    assert res["fixed fast"]["docked_share"] == 0.5             # seeds 1001, 1003, ... are "hall"


def test_compare_policies_standard_error_on_three_episodes(monkeypatch) -> None:
    import dmarm_gym.envs.office as office

    monkeypatch.setattr(office, "DMARMOfficeEnv", _FakeOffice)
    rule = design.compare_policies(episodes=3, seed=10)["place rule (avoid in slow places, fast elsewhere)"]
    # seeds 10, 11, 12: kitchen, hall, kitchen -> returns 0, 4, 0; sample s.d. sqrt(16/3), s.e. 4/3
    assert rule["return_mean"] == pytest.approx(4 / 3)
    assert rule["return_se"] == pytest.approx(4 / 3)
    assert rule["docked_share"] == pytest.approx(1 / 3)


@pytest.mark.filterwarnings("ignore:'dmarm_gym.envs.design' found in sys.modules:RuntimeWarning")
def test_design_runs_as_a_script(monkeypatch, capsys) -> None:
    import runpy
    import sys

    import dmarm_gym.envs.office as office

    monkeypatch.setattr(office, "DMARMOfficeEnv", _FakeOffice)
    monkeypatch.setattr(sys, "argv", ["design", "--episodes", "1", "--seed", "11"])
    with pytest.raises(SystemExit) as exc:
        runpy.run_module("dmarm_gym.envs.design", run_name="__main__")
    assert exc.value.code == 0
    rows = capsys.readouterr().out.splitlines()
    assert len(rows) == 2 + 5 and rows[4] == "| fixed fast | 4.0 ± 0.0 | 0 | 1.0 | 0.0 | 1.00 |"
