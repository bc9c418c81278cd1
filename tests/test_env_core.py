"""The office env: registration, API checkers, determinism, memory lifecycle, ablation, reward."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import subprocess  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402

import gymnasium as gym  # noqa: E402
import networkx as nx  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gymnasium.utils.env_checker import check_env, check_step_determinism  # noqa: E402
from stable_baselines3.common.env_checker import check_env as sb3_check_env  # noqa: E402

import dmarm_gym  # noqa: E402, F401
from dmarm_gym.envs import ENV_IDS, MEMORY_KEYS, register_envs  # noqa: E402
from dmarm_gym.envs.labels import UnrecognisedUtteranceWarning  # noqa: E402
from dmarm_gym.envs.office import DMARMOfficeEnv  # noqa: E402

AVOID, WALL, FAST = 0, 1, 2


def rollout(env: gym.Env, seed: int, actions: list[int]) -> tuple[list, list[float]]:
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        observations.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return observations, rewards


def same_obs(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    return np.array_equal(a, b)


def test_make_without_prior_import_in_a_fresh_interpreter() -> None:
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'dmarm_gym' not in sys.modules\n"
        "for i in ('DMARMOffice-v0', 'DMARMOfficeB-v0'):\n"
        "    env = gym.make('dmarm_gym:' + i, config={'learn': False})\n"
        "    obs, info = env.reset(seed=0)\n"
        "    print(i, env.unwrapped.floor.name, len(obs['place_belief']))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "SDL_VIDEODRIVER": "dummy"})
    assert out.returncode == 0, out.stderr
    assert "DMARMOffice-v0 office 3" in out.stdout and "DMARMOfficeB-v0 office_b 3" in out.stdout


def test_registration_is_idempotent() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # re-registering would warn "Overriding environment"
        register_envs()
        register_envs()
    for env_id, entry in ENV_IDS.items():
        assert gym.spec(env_id).entry_point == entry


@pytest.mark.parametrize(("env_id", "observation"),
                         [("DMARMOffice-v0", "dict"), ("DMARMOffice-v0", "flat"), ("DMARMOfficeB-v0", "dict")])
def test_gymnasium_and_sb3_checkers_pass_without_warnings(env_id: str, observation: str) -> None:
    env = gym.make(env_id, config={"observation": observation})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped)
    env.close()


def test_step_determinism_with_frozen_memory() -> None:
    # the registered spec is flagged nondeterministic (a learning map persists across episodes);
    # with a frozen map the same seed reproduces the step exactly, which the checker asserts
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_step_determinism(DMARMOfficeEnv(config={"learn": False}))


@pytest.mark.parametrize("observation", ["dict", "flat"])
def test_fresh_memory_same_seed_same_episode(observation: str) -> None:
    cfg = {"observation": observation, "decision_interval": 2, "label_rate": 2.0}
    actions = [AVOID, FAST, WALL, FAST] * 15
    obs_a, rew_a = rollout(DMARMOfficeEnv(config=cfg), 3, actions)
    obs_b, rew_b = rollout(DMARMOfficeEnv(config=cfg), 3, actions)
    assert rew_a == rew_b
    assert all(same_obs(a, b) for a, b in zip(obs_a, obs_b, strict=True))
    obs_c, _ = rollout(DMARMOfficeEnv(config=cfg), 4, actions)
    assert not all(same_obs(a, c) for a, c in zip(obs_a, obs_c, strict=False))


def map_snapshot(memory) -> tuple:
    return memory.n_neurons, memory.to_networkx()


def test_frozen_memory_is_unchanged_and_reproducible(tmp_path) -> None:
    learner = DMARMOfficeEnv(config={"decision_interval": 2, "label_rate": 2.0})
    rollout(learner, 0, [FAST] * 80)
    path = tmp_path / "map.npz"
    learner.memory.save(path)
    env = DMARMOfficeEnv(config={"memory_path": str(path), "learn": False, "decision_interval": 2,
                                 "label_rate": 2.0})
    before_n, before_g = map_snapshot(env.memory)
    actions = [FAST, AVOID, WALL] * 30
    obs_a, rew_a = rollout(env, 11, actions)
    after_n, after_g = map_snapshot(env.memory)
    assert before_n == after_n and nx.utils.graphs_equal(before_g, after_g)
    assert before_g.nodes(data=True) == after_g.nodes(data=True)
    assert list(before_g.edges(data=True)) == list(after_g.edges(data=True))
    obs_b, rew_b = rollout(env, 11, actions)  # same instance, same seed, frozen map
    assert rew_a == rew_b and all(same_obs(a, b) for a, b in zip(obs_a, obs_b, strict=True))
    assert max(o["activation"][1] for o in obs_a) > 0.0  # the frozen map was actually used


def test_learning_memory_persists_across_episodes() -> None:
    env = DMARMOfficeEnv(config={"decision_interval": 2})
    rollout(env, 0, [FAST] * 40)
    n1 = env.memory.n_neurons["episodic"]
    assert n1 > 0
    rollout(env, 1, [FAST] * 40)  # reset keeps the map
    assert env.memory.n_neurons["episodic"] >= 1
    assert env.unwrapped.memory is env.memory and env.unwrapped.world is env.world


def test_full_traverse_docks_and_replays(monkeypatch, tmp_path) -> None:
    env = DMARMOfficeEnv(config={"label_rate": 1.0})
    calls = []
    real_replay = env.memory.replay

    def spy(sweeps: int = 1) -> int:
        calls.append(sweeps)
        return real_replay(sweeps=sweeps)

    monkeypatch.setattr(env.memory, "replay", spy)
    _, info = env.reset(seed=1000)
    total, progress, labels = 0.0, 0.0, []
    for _ in range(2000):
        action = FAST if info["region"] == "corridor" else AVOID
        _, r, term, trunc, info = env.step(action)
        total += r
        progress += info["progress"]
        if info["label"] is not None:
            labels.append((info["label"], info["region"]))
        if term or trunc:
            break
    assert term and not trunc and info["docked"] and not info["serious_collision"]
    assert calls == [1] and info["replayed"] > 0 and env.n_replays == 1
    # progress sums to the route length (less the reach radius of the first waypoint)
    assert progress == pytest.approx(env.route.total_length, abs=1.5)
    assert info["route_fraction"] == 1.0
    assert {lab for lab, _ in labels} == set(env.places)  # every place was named on the way
    # labels name the region (the region is read at the end of the decision, so allow boundaries)
    assert np.mean([lab == reg for lab, reg in labels]) > 0.9
    # second traverse on the learned (now frozen) map, steering by the map's plan
    path = tmp_path / "map.npz"
    env.memory.save(path)
    planned = DMARMOfficeEnv(config={"memory_path": str(path), "learn": False, "goal_source": "plan"})
    _, info = planned.reset(seed=1001)
    plan_ok, progress = [], 0.0
    for _ in range(120):  # one minute
        _, _, term, trunc, info = planned.step(AVOID)
        plan_ok.append(info["plan_ok"])
        progress += info["progress"]
        if term or trunc:
            break
    assert np.mean(plan_ok) > 0.5 and progress > 8.0


@pytest.mark.parametrize("cfg", [{"learn": False}, {"replay_on_dock": False}])
def test_no_replay_when_frozen_or_disabled(monkeypatch, cfg) -> None:
    env = DMARMOfficeEnv(config=cfg)
    monkeypatch.setattr(env.memory, "replay", lambda sweeps=1: pytest.fail("replay was called"))
    from dmarm_gym.envs.route import RouteTracker

    env.route = RouteTracker(np.array([[1.4, 4.0]]), env.floor.dock)  # a 1 m out-and-back route
    _, info = env.reset(seed=0)
    for _ in range(200):
        _, _, term, trunc, info = env.step(FAST)
        if term or trunc:
            break
    assert term and info["docked"] and info["replayed"] == 0


def test_ablation_zeroes_map_entries_only() -> None:
    cfg = {"decision_interval": 2, "label_rate": 3.0}
    with_map = DMARMOfficeEnv(config=cfg)
    without = DMARMOfficeEnv(config={**cfg, "use_memory_obs": False})
    assert with_map.observation_space == without.observation_space
    obs_m, _ = rollout(with_map, 5, [FAST] * 60)
    obs_n, _ = rollout(without, 5, [FAST] * 60)
    assert without.memory.n_neurons["episodic"] > 0  # the map still learns
    for o in obs_n:
        for k in MEMORY_KEYS:
            assert not o[k].any(), k
    assert any(o["place_belief"].any() for o in obs_m) and any(o["activation"].any() for o in obs_m)
    # everything not derived from the map is identical (same seed, same actions)
    for om, on in zip(obs_m, obs_n, strict=True):
        for k in ("laser", "speed", "mode", "progress"):
            np.testing.assert_array_equal(om[k], on[k])
        if not om["plan_ok"][0]:
            np.testing.assert_array_equal(om["waypoint"], on["waypoint"])


def test_observation_layout_and_bounds() -> None:
    env = DMARMOfficeEnv(config={"observation": "flat", "laser_sectors": 6, "label_rate": 3.0})
    spec = env.spec_obs
    assert env.observation_space.shape == (spec.size,)
    assert spec.dict_space["laser"].shape == (6,)
    obs, _ = env.reset(seed=0)
    for a in [FAST] * 30 + [AVOID] * 10:
        obs, *_ = env.step(a)
        assert env.observation_space.contains(obs)
    d = spec.unflatten(obs)
    np.testing.assert_array_equal(d["mode"], [1.0, 0.0, 0.0])  # last action: AVOID
    assert 0.0 < d["progress"][0] < 1.0
    assert abs(d["place_belief"].sum() - 1.0) < 1e-5 or not d["place_belief"].any()
    np.testing.assert_allclose(np.hypot(d["waypoint"][0], d["waypoint"][1]), 1.0, atol=1e-5)


def test_reward_terms() -> None:
    zero = {k: 0.0 for k in ("reward_progress", "reward_time", "reward_wall", "reward_furniture",
                             "reward_person", "reward_serious", "reward_speeding")}
    env = DMARMOfficeEnv(config={**zero, "reward_time": -1.0, "decision_interval": 4, "learn": False})
    env.reset(seed=0)
    _, r, *_ = env.step(FAST)
    assert r == pytest.approx(-0.4)  # 4 control steps of 0.1 s
    env = DMARMOfficeEnv(config={**zero, "reward_progress": 1.0, "learn": False})
    env.reset(seed=0)
    rewards, infos = [], []
    for _ in range(20):
        _, r, _, _, info = env.step(FAST)
        rewards.append(r)
        infos.append(info)
    assert sum(rewards) == pytest.approx(sum(i["progress"] for i in infos))
    assert sum(rewards) > 2.0  # metres along the route
    # a speed limit everywhere turns fast driving into a cost
    env = DMARMOfficeEnv(config={**zero, "reward_speeding": -1.0, "speed_limit": 0.0,
                                 "slow_places": ("study area", "corridor", "rest area"), "learn": False})
    env.reset(seed=0)
    _, r, *_ = env.step(FAST)
    assert r < 0.0


def test_bad_actions_and_step_before_reset() -> None:
    env = DMARMOfficeEnv(config={"learn": False})
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(3)
    with pytest.raises(TypeError, match="action"):
        env.step(1.5)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([0, 1]))
    env.step(np.int64(2))
    env.step(np.array([1]))


def test_unintelligible_utterances_warn_and_are_skipped() -> None:
    env = DMARMOfficeEnv(config={"label_rate": 5.0, "label_garble_prob": 1.0, "decision_interval": 2})
    env.reset(seed=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(40):
            obs, _, _, _, info = env.step(FAST)
            assert info["label"] is None
    assert any(issubclass(w.category, UnrecognisedUtteranceWarning) for w in caught)
    assert not obs["place_belief"].any()  # no label ever reached the memory


def test_impact_speed_blames_the_robot_only_when_it_drives_into_someone(monkeypatch) -> None:
    env = DMARMOfficeEnv(config={"learn": False})
    env.reset(seed=0)
    x, y, th = env.world.pose  # on the dock, facing +x (theta 0)
    assert th == pytest.approx(0.0)
    for person, expected in (((x + 0.4, y), 0.4), ((x - 0.4, y), -0.4), ((x, y + 0.4), 0.0)):
        monkeypatch.setattr(type(env.world), "people_positions",
                            property(lambda self, p=person: np.array([p])))
        assert env._impact_speed("person", 0.4) == pytest.approx(expected, abs=1e-9)
    assert env._impact_speed("wall", -0.2) == pytest.approx(0.2)


def test_design_comparison_runs_and_validates() -> None:
    from dmarm_gym.envs.design import compare_policies

    res = compare_policies(episodes=2, seed=0, config={"max_episode_time": 4.0})
    assert len(res) == 5
    for row in res.values():
        assert np.isfinite(row["return_mean"]) and row["time_mean"] == pytest.approx(4.0, abs=0.11)
    with pytest.raises(ValueError, match="floor"):
        compare_policies(episodes=1, floor="attic")
    with pytest.raises(ValueError, match="episodes"):
        compare_policies(episodes=0)
