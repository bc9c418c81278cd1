"""The baseline policies follow SB3's predict(observation, state, episode_start, deterministic)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import dmarm_gym  # noqa: F401
from dmarm_gym.agents import FixedModePolicy, FuzzySwitcher, RandomPolicy, load_policy

SHORT = {"max_episode_time": 3.0}


def _venv(n: int, cfg: dict) -> DummyVecEnv:
    return DummyVecEnv([lambda: Monitor(gym.make("DMARMOffice-v0", config=cfg)) for _ in range(n)])


@pytest.mark.parametrize("policy", [FuzzySwitcher(), FixedModePolicy("fast"), RandomPolicy(seed=0)],
                         ids=["fuzzy", "fixed", "random"])
def test_evaluate_policy_takes_the_baselines(policy) -> None:
    env = Monitor(gym.make("DMARMOffice-v0", config=SHORT))
    mean, std = evaluate_policy(policy, env, n_eval_episodes=2)
    assert np.isfinite(mean) and np.isfinite(std)
    rewards, lengths = evaluate_policy(policy, _venv(2, SHORT), n_eval_episodes=2, return_episode_rewards=True)
    assert len(rewards) == 2 and lengths == [6, 6]   # 3 s of 0.5 s decisions


@pytest.mark.parametrize("observation", ["dict", "flat"])
def test_predict_batched_rows_match_single_decisions(observation) -> None:
    cfg = {**SHORT, "observation": observation}
    venv = _venv(3, cfg)
    venv.seed(4)
    obs = venv.reset()
    for _ in range(3):
        obs, *_ = venv.step(np.array([2, 0, 1]))
    fuzzy = load_policy("fuzzy", venv.envs[0]).bind(venv)
    actions, state = fuzzy.predict(obs, state=None, episode_start=np.zeros(3, bool), deterministic=True)
    assert actions.shape == (3,) and actions.dtype == np.int64 and state is None
    rows = [{k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i] for i in range(3)]
    assert actions.tolist() == [fuzzy.act(row) for row in rows]
    single, state = fuzzy.predict(rows[1])
    assert single.shape == () and int(single) == actions[1] and state is None
    fixed, _ = FixedModePolicy("wall").bind(venv).predict(obs)
    assert fixed.tolist() == [1, 1, 1]
    marker = (np.ones(2),)
    assert FixedModePolicy(0).predict(rows[0], state=marker)[1] is marker   # state passes through


def test_random_predict_is_seeded_and_batched() -> None:
    obs = np.zeros((5, 28), np.float32)
    a, _ = RandomPolicy(seed=3).predict(obs)
    b, _ = RandomPolicy(seed=3).predict(obs)
    assert a.shape == (5,) and a.tolist() == b.tolist() and set(a.tolist()) <= {0, 1, 2}
    one, _ = RandomPolicy(seed=3).predict(obs[0])
    assert one.shape == () and int(one) == RandomPolicy(seed=3).act(obs[0])


def test_bound_space_tells_batches_from_single_observations() -> None:
    env = gym.make("DMARMOffice-v0", config={"observation": "flat"})
    policy = FixedModePolicy("avoid").bind(env)
    assert policy.predict(np.zeros(28, np.float32))[0].shape == ()
    assert policy.predict(np.zeros((1, 28), np.float32))[0].shape == (1,)
    with pytest.raises(ValueError, match="matches neither"):
        policy.predict(np.zeros(27, np.float32))


@pytest.mark.parametrize("observation", ["dict", "flat"])
def test_load_policy_reads_the_native_vector_env(observation) -> None:
    """gym.make_vec gives the native DMARMVectorEnv; load_policy(spec, venv) reads its layout and
    single observation space (it raised TypeError "not a DM-ARM office env" for the fuzzy rule)."""
    cfg = {**SHORT, "observation": observation}
    venv = gym.make_vec("DMARMOffice-v0", num_envs=3, config=cfg)
    obs, _ = venv.reset(seed=4)
    for _ in range(3):
        obs, *_ = venv.step(np.array([2, 0, 1]))
    single = gym.make("DMARMOffice-v0", config=cfg)
    rows = [{k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i] for i in range(3)]
    for spec in ("fuzzy", "fixed:wall", "random"):
        policy = load_policy(spec, venv, seed=0)
        assert policy.observation_space == venv.single_observation_space
        actions, _ = policy.predict(obs)
        assert actions.shape == (3,)
        assert policy.predict(rows[0])[0].shape == ()          # one row: one mode
        if spec == "fuzzy":
            reference = load_policy("fuzzy", single)
            assert policy.layout.sector_angles == reference.layout.sector_angles
            assert actions.tolist() == [reference.act(row) for row in rows]
