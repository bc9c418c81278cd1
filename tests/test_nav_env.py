"""DMARMNav-v0: checkers, determinism, rules, success, SPL and reward terms, bad input."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import dmarm_gym  # noqa: F401  (registers the ids)
from dmarm_gym.envs.nav import NAV_REWARD_TERMS, DMARMNavEnv
from dmarm_gym.envs.nav_observation import NAV_MEMORY_KEYS

GOALS = ("west corridor", "south corridor", "meeting room 1")


@pytest.fixture(scope="module")
def nav_map(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small office_loop map: the first 60 s of the tour (lobby, west and south corridor,
    meeting room 1), with the rules spoken on the same stretch."""
    from dmarm_gym.experiments import runner
    from dmarm_gym.experiments.place_rules import learn_rules

    res = runner.explore("office_loop", 1, seed=0, max_steps=600, record=False,
                         memory_config={"location_mismatch": 0.5})
    learn_rules(res.memory, "office_loop", seed=0, max_steps=600)
    path = tmp_path_factory.mktemp("navmap") / "map.npz"
    res.memory.save(path)
    return path


def make(nav_map: Path, **config: object) -> DMARMNavEnv:
    return DMARMNavEnv(config={"memory_path": str(nav_map), "goals": GOALS, **config})


def run(env: DMARMNavEnv, policy, seed: int, options: dict | None = None, limit: int = 400):
    obs, info = env.reset(seed=seed, options=options)
    steps = []
    for _ in range(limit):
        obs, r, term, trunc, info = env.step(policy(env, obs))
        steps.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return info, steps


def oracle(env, obs) -> int:
    kinds = env.truth.get(env.world.region, ())
    return 0 if "slow" in kinds or "busy" in kinds else 2


def test_checkers_pass(nav_map: Path) -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("DMARMNav-v0", config={"memory_path": str(nav_map), "goals": GOALS})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=False)
    env.close()


def test_observation_holds_nothing_privileged_and_the_ablation_zeroes_the_map(nav_map: Path) -> None:
    env = make(nav_map)
    obs, info = env.reset(seed=3)
    assert set(obs) == {"activation", "corridor", "goal_distance", "laser", "mode", "place_confidence",
                        "plan_ok", "rules_ahead", "rules_here", "speed", "waypoint"}
    assert obs["plan_ok"][0] == 1.0 and obs["goal_distance"][0] > 0
    blind = make(nav_map, use_memory_obs=False)
    bobs, binfo = blind.reset(seed=3)
    for _ in range(5):
        obs, *_ = env.step(2)
        bobs, *_ = blind.step(2)
    for key in NAV_MEMORY_KEYS:
        assert not bobs[key].any(), key
    np.testing.assert_array_equal(obs["laser"], bobs["laser"])     # the same drive: only obs differ
    assert env.world.pose == blind.world.pose


def test_same_seed_same_episode(nav_map: Path) -> None:
    a, b = make(nav_map), make(nav_map)
    ia, sa = run(a, lambda e, o: 2 if e._steps % 3 else 0, seed=11, limit=60)
    ib, sb = run(b, lambda e, o: 2 if e._steps % 3 else 0, seed=11, limit=60)
    assert len(sa) == len(sb)
    for (oa, ra, *_), (ob, rb, *_) in zip(sa, sb, strict=True):
        assert ra == rb
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])
    assert ia["goal"] == ib["goal"] and ia["time"] == ib["time"]


def test_goal_comes_from_an_utterance_the_parser_reads(nav_map: Path) -> None:
    from dmarm_gym.envs.labels import parse_utterance

    env = make(nav_map)
    for seed in range(6):
        _, info = env.reset(seed=seed)
        assert info["goal"] in GOALS
        assert parse_utterance(info["goal_utterance"], env.places, warn=False) == info["goal"]
    _, info = env.reset(seed=0, options={"utterance": "could you take me to the sauth corridor"})
    assert info["goal"] == "south corridor"


def test_the_oracle_reaches_the_goal_with_success_spl_and_terms(nav_map: Path) -> None:
    env = make(nav_map)
    info, steps = run(env, oracle, seed=1, options={"goal": "west corridor"})
    obs, r, term, trunc, info = steps[-1]
    assert term and not trunc and info["is_success"] and info["arrived"]
    assert info["region"] == "west corridor" and info["violation"] is None
    assert 0 < info["spl"] <= 1 and info["spl"] == pytest.approx(
        info["shortest"] / max(info["distance"], info["shortest"]))
    assert info["rewards"]["arrive"] == env.config["reward_arrive"]
    for _, r, _, _, inf in steps:
        assert set(inf["rewards"]) == set(NAV_REWARD_TERMS)
        assert r == pytest.approx(sum(inf["rewards"].values()))
    assert "is_success" not in steps[0][4]                          # set at the end only


def test_speeding_in_a_slow_place_is_a_violation(nav_map: Path) -> None:
    env = make(nav_map)
    # start inside the south corridor (slow) heading east, always fast
    info, steps = run(env, lambda e, o: 2, seed=2, options={"start": (9.0, 5.0, 0.0), "goal": "meeting room 1"})
    obs, r, term, trunc, info = steps[-1]
    assert term and info["violation"] == "slow" and not info["is_success"]
    assert info["rewards"]["violation"] == env.config["reward_violation"]
    over = env._speeding
    assert env.config["slow_tolerance"] < over <= env.config["slow_tolerance"] + 0.5 * env.dt
    speeding = sum(s[4]["rewards"]["speeding"] for s in steps)
    assert speeding == pytest.approx(env.config["reward_speeding"] * over)


def test_careful_driving_in_a_slow_place_is_no_violation(nav_map: Path) -> None:
    env = make(nav_map)
    info, steps = run(env, lambda e, o: 0, seed=2, options={"start": (9.0, 5.0, 0.0), "goal": "meeting room 1"},
                      limit=40)
    assert all(s[4]["violation"] is None for s in steps)
    assert env._speeding <= env.config["slow_tolerance"]


def test_entering_a_no_go_place_is_a_violation(nav_map: Path) -> None:
    env = make(nav_map)
    info, steps = run(env, lambda e, o: 0, seed=0, options={"start": (27.5, 9.1, math.pi), "goal": "west corridor"})
    obs, r, term, trunc, info = steps[0]
    assert term and info["violation"] == "no-go" and not info["is_success"]


def test_busy_places_get_more_people(nav_map: Path) -> None:
    env = make(nav_map, busy_people=5)
    env.reset(seed=0)
    counts = env.world.config["people"]["count"]
    assert counts["kitchen"] == 5 and "lab" not in counts


@pytest.mark.parametrize("config, exc, match", [
    ({"learn": True}, ValueError, "frozen map"),
    ({"start": "anywhere"}, ValueError, "config\\['start'\\]"),
    ({"goals": ["attic"]}, ValueError, "unknown or no-go"),
    ({"goals": ["server room"]}, ValueError, "unknown or no-go"),
    ({"place_rules": {"attic": ["slow"]}}, ValueError, "unknown place 'attic'"),
    ({"memory_interval": 0}, ValueError, "memory_interval"),
    ({"slow_tolernce": 1.0}, ValueError, "did you mean 'slow_tolerance'"),
    ({"waypoint_radius": 1.0}, ValueError, "unknown config key"),        # an office-only key
])
def test_bad_config_names_the_key(nav_map: Path, config: dict, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        make(nav_map, **config)


def test_bad_reset_options(nav_map: Path) -> None:
    env = make(nav_map)
    with pytest.raises(ValueError, match="not a place of floor"):
        env.reset(seed=0, options={"goal": "attic"})
    with pytest.raises(ValueError, match="names no place"):
        env.reset(seed=0, options={"utterance": "take me home"})
    with pytest.raises(ValueError, match="outside every region"):
        env.reset(seed=0, options={"start": (-50.0, 0.0, 0.0)})


def test_rule_policies_read_the_map_entries() -> None:
    from dmarm_gym.agents.nav import MapRulePolicy, OraclePolicy, RegionRulePolicy
    from dmarm_gym.envs.nav_observation import NavObservationSpec

    spec = NavObservationSpec(8)
    obs = {k: np.zeros(v.shape, np.float32) for k, v in spec.dict_space.spaces.items()}
    assert MapRulePolicy().act(obs) == 2
    obs["rules_ahead"][0] = 0.8                       # slow just ahead
    assert MapRulePolicy().act(obs) == 0
    assert RegionRulePolicy().act(obs) == 0
    obs["rules_ahead"][0] = 0.0
    obs["corridor"][0] = 1.0
    assert RegionRulePolicy().act(obs) == 2
    obs["corridor"][0] = 0.0
    assert RegionRulePolicy().act(obs) == 0
    flat = np.concatenate([obs[k] for k in spec.keys])
    assert MapRulePolicy().act(flat) == 2
    with pytest.raises(RuntimeError, match="bind"):
        OraclePolicy().act(obs)


def test_benchmark_summary_and_paired_gap_by_hand() -> None:
    from dmarm_gym.experiments.nav_benchmark import NavEpisode, ppo_gap, summarise

    def ep(policy: str, seed: int, success: bool, dist: float = 10.0, fault: int = 0) -> NavEpisode:
        return NavEpisode(policy, "f", seed, "g", "s", success, 0.5 * success, 30.0, 60.0, dist, 5.0,
                          success, None if success else "slow", False, fault, 0.0)

    eps = [ep("ppo-map/s0", 1, True), ep("ppo-map/s1", 1, True), ep("ppo-map/s0", 2, True),
           ep("ppo-map/s1", 2, False), ep("ppo-nomap/s0", 1, False), ep("ppo-nomap/s1", 1, False),
           ep("ppo-nomap/s0", 2, True), ep("ppo-nomap/s1", 2, False, fault=2)]
    gap = ppo_gap(eps, ["f"])
    # episode 1: 1.0 - 0.0, episode 2: 0.5 - 0.5
    assert gap["pairs"] == 2 and gap["difference"]["mean"] == pytest.approx(0.5)
    assert gap["with_map"] == pytest.approx(0.75) and gap["without_map"] == pytest.approx(0.25)
    s = summarise(eps)["f"]
    assert s["ppo-nomap/s1"]["fault_per_100m"] == pytest.approx(100 * 2 / 20.0)
    assert s["ppo-map/s1"]["slow_violations"] == 1


def test_load_policy_knows_the_navigation_policies(nav_map: Path) -> None:
    from dmarm_gym.agents import load_policy
    from dmarm_gym.agents.nav import MapRulePolicy, OraclePolicy, RegionRulePolicy

    env = make(nav_map)
    assert isinstance(load_policy("map-rules"), MapRulePolicy)
    assert isinstance(load_policy("fuzzy-region=paper"), RegionRulePolicy)
    oracle_policy = load_policy("oracle", env=env)
    assert isinstance(oracle_policy, OraclePolicy)
    obs, _ = env.reset(seed=0, options={"start": (9.0, 5.0, 0.0), "goal": "meeting room 1"})
    assert oracle_policy.act(obs) == 0                      # in the slow south corridor


@pytest.mark.parametrize("interval, expected", [(1, 10), (5, 2), (3, 3)])
def test_the_memory_steps_every_memory_interval_control_steps(nav_map: Path, interval: int, expected: int) -> None:
    env = make(nav_map, memory_interval=interval, decision_interval=5)
    env.reset(seed=0, options={"goal": "meeting room 1"})
    calls = []
    step = env.memory.step
    env.memory.step = lambda *a, **k: calls.append(1) or step(*a, **k)
    env.step(0)
    env.step(0)                                      # 10 control steps
    assert len(calls) == expected


def test_plans_price_the_places_the_map_believes_slow(nav_map: Path) -> None:
    from dmarm_gym.envs.rules import RULES

    env = make(nav_map, speed_limit=0.25, budget_speed=0.45)
    env.reset(seed=0)
    k = RULES.index("slow")
    costs = env.full_planner.node_cost
    rules = env._node_rules
    slow = [n for n in rules if rules[n][k] > 0]
    assert slow and len(slow) < len(rules)          # the map believes some places slow, not all
    for n, r in rules.items():
        # 0.45 / (0.8 x 0.25) = 2.25: a metre at full slow strength costs 2.25 metres
        assert costs[n] == pytest.approx(1.0 + 1.25 * min(float(r[k]), 1.0))
    assert all(p.node_cost == costs for p in env._tiers)
    env.close()
    faster = make(nav_map, speed_limit=0.5625, budget_speed=0.45)   # 0.45 / 0.45: no extra cost
    faster.reset(seed=0)
    assert set(faster.full_planner.node_cost.values()) == {1.0}
    faster.close()
