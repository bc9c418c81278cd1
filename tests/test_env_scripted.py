"""DMARMEnv bookkeeping on scripted scenes: the world's step is replaced by a script of
contacts, regions, speeds and poses, so every count, threshold and reward term has a
hand-computed answer. The memory is replaced by a fixed recognition result where the test is
about the env (planning, steering), and is a real K = 0 memory where it is about novelty.
"""

from __future__ import annotations

import math
from dataclasses import replace

import networkx as nx
import numpy as np
import pytest

from dmarm_gym.envs.office import DMARMOfficeEnv
from dmarm_gym.world.world import StepInfo

ZERO = {k: 0.0 for k in ("reward_progress", "reward_time", "reward_wall", "reward_furniture",
                         "reward_person", "reward_serious", "reward_speeding")}
KINDS = ("wall", "furniture", "person")


def _env(**cfg) -> DMARMOfficeEnv:
    # explicit values for every default the expected numbers below depend on
    base = {"learn": False, "label_rate": 0.0, "decision_interval": 4, "waypoint_range": 10.0,
            "laser_sectors": 8, "max_speed": 0.5, "max_turn_rate": 1.5, "terminate_on": ("person",),
            "slow_places": (), "goal_source": "route", "waypoint_radius": 0.5, "dock_radius": 0.4,
            "world_config": {"dt": 0.1}, **ZERO}
    base.update(cfg)
    return DMARMOfficeEnv(config=base)


def _script(env: DMARMOfficeEnv, monkeypatch, steps: list[dict], v0: float = 0.0) -> list[tuple]:
    """Replace ``env.world.step``: each entry gives ``contacts``, ``region``, ``v`` (speed after
    the step), ``omega`` and optionally ``pose``. Returns the behaviour commands' goal args."""
    world = env.world
    world._velocity = (v0, 0.0)
    it = iter(steps)
    region0 = world.region

    def step(v: float, omega: float) -> StepInfo:
        s = next(it)
        world.time += world.config["dt"]
        world._velocity = (s.get("v", 0.0), s.get("omega", 0.0))
        if "pose" in s:
            world._pose = s["pose"]
        contacts = dict.fromkeys(KINDS, 0)
        contacts.update(s.get("contacts", {}))
        return StepInfo(contacts, world.time, s.get("region", region0), 1.0)

    goals: list[tuple] = []
    real = env.behaviours.command

    def command(mode, ranges, angles, bearing, distance):
        goals.append((bearing, distance))
        return real(mode, ranges, angles, bearing, distance)

    monkeypatch.setattr(world, "step", step)
    monkeypatch.setattr(env.behaviours, "command", command)
    return goals


def _person_ahead(env: DMARMOfficeEnv, monkeypatch, dx: float = 0.4) -> None:
    x, y, _ = env.world.pose
    monkeypatch.setattr(type(env.world), "people_positions",
                        property(lambda self: np.array([[x + dx, y]])))


# ---------------------------------------------------------------- collisions and their costs
def test_contacts_are_counted_and_blamed_from_the_speed_before_the_step(monkeypatch) -> None:
    env = _env(fault_speed=0.1, reward_wall=-0.5, reward_furniture=-0.7, reward_person=-3.0)
    env.reset(seed=0)
    goals = _script(env, monkeypatch, [
        {"contacts": {"wall": 1}, "v": 0.05},        # hit at 0.2 (v0): at fault
        {"contacts": {"furniture": 2}, "v": 0.1},    # hit at 0.05 < fault_speed: not blamed
        {"contacts": {"wall": 1}, "v": 0.3},         # hit at exactly fault_speed: blamed
        {"contacts": {"furniture": 1}, "v": 0.0},    # hit at 0.3: blamed
    ], v0=0.2)
    _, reward, terminated, truncated, info = env.step(0)
    assert len(goals) == 4 and not (terminated or truncated)
    assert info["collisions"] == {"wall": 2, "furniture": 3, "person": 0}
    assert info["at_fault"] == {"wall": 2, "furniture": 1, "person": 0}
    assert reward == pytest.approx(2 * -0.5 + 1 * -0.7)
    assert info["episode_collisions"] == info["collisions"]
    assert info["episode_at_fault"] == info["at_fault"]


def test_episode_counts_add_up_over_decisions_and_restart_at_reset(monkeypatch) -> None:
    env = _env(decision_interval=1)
    env.reset(seed=0)
    _script(env, monkeypatch, [{"contacts": {"wall": 2}, "v": 0.2}, {"contacts": {"wall": 1, "furniture": 1}}],
            v0=0.2)
    env.step(0)
    _, _, _, _, info = env.step(0)
    assert info["collisions"] == {"wall": 1, "furniture": 1, "person": 0}
    assert info["episode_collisions"] == {"wall": 3, "furniture": 1, "person": 0}
    assert info["episode_at_fault"] == {"wall": 3, "furniture": 1, "person": 0}
    _, info = env.reset(seed=1)
    assert info["episode_collisions"] == dict.fromkeys(KINDS, 0)
    assert info["collisions"] == info["at_fault"] == dict.fromkeys(KINDS, 0)


def test_a_person_hit_at_serious_speed_ends_the_episode_with_the_serious_penalty(monkeypatch) -> None:
    env = _env(serious_speed=0.3, fault_speed=0.05, reward_person=-2.0, reward_serious=-10.0,
               reward_time=-1.0)
    env.reset(seed=0)
    _person_ahead(env, monkeypatch)
    goals = _script(env, monkeypatch, [
        {"contacts": {"person": 1}, "v": 0.3},    # at 0.29: blamed, not serious
        {"contacts": {"person": 1}, "v": 0.0},    # at 0.3 = serious_speed: ends the episode
        {}, {},
    ], v0=0.29)
    _, reward, terminated, truncated, info = env.step(2)
    assert terminated and not truncated and len(goals) == 2
    assert info["serious_collision"] is True
    assert info["collisions"]["person"] == 2 and info["at_fault"]["person"] == 2
    assert reward == pytest.approx(2 * -2.0 - 10.0 - 1.0 * 2 * 0.1)
    assert info["time"] == pytest.approx(0.2)


def test_slow_contacts_and_people_walking_into_the_robot_are_not_serious(monkeypatch) -> None:
    env = _env(serious_speed=0.3, fault_speed=0.05, reward_person=-2.0, reward_serious=-10.0)
    env.reset(seed=0)
    _person_ahead(env, monkeypatch, dx=-0.4)          # behind the robot: impact speed < 0
    _script(env, monkeypatch, [{"contacts": {"person": 1}, "v": 0.5}, {"contacts": {"person": 1}},
                               {}, {}], v0=0.5)
    _, reward, terminated, _, info = env.step(2)
    assert not terminated and info["serious_collision"] is False
    assert info["collisions"]["person"] == 2 and info["at_fault"]["person"] == 0
    assert reward == 0.0


@pytest.mark.parametrize(("terminate_on", "ends"), [(("person",), False), (("wall", "person"), True)])
def test_only_the_kinds_in_terminate_on_end_the_episode(monkeypatch, terminate_on, ends: bool) -> None:
    env = _env(terminate_on=terminate_on, serious_speed=0.3, reward_serious=-10.0, reward_wall=-1.0)
    env.reset(seed=0)
    _script(env, monkeypatch, [{"contacts": {"wall": 1}, "v": 0.4}, {}, {}, {}], v0=0.45)
    _, reward, terminated, _, info = env.step(2)
    assert terminated is ends and info["serious_collision"] is ends
    assert reward == pytest.approx(-1.0 - (10.0 if ends else 0.0))


def test_serious_speed_zero_makes_any_contact_serious(monkeypatch) -> None:
    env = _env(serious_speed=0.0, fault_speed=0.0)
    env.reset(seed=0)
    _person_ahead(env, monkeypatch)
    _script(env, monkeypatch, [{}, {"contacts": {"person": 1}}, {}, {}], v0=0.0)
    _, _, terminated, _, info = env.step(0)
    assert terminated and info["at_fault"]["person"] == 1


def test_speeding_penalty_is_excess_speed_times_time_in_slow_places(monkeypatch) -> None:
    env = _env(slow_places=("study area",), speed_limit=0.25, reward_speeding=-2.0)
    env.reset(seed=0)
    _script(env, monkeypatch, [
        {"region": "study area", "v": 0.45},       # 0.2 m/s over for 0.1 s
        {"region": "corridor", "v": 0.5},          # no limit there
        {"region": "study area", "v": -0.35},      # reversing counts by magnitude: 0.1 over
        {"region": "study area", "v": 0.2},        # under the limit
    ])
    _, reward, _, _, info = env.step(2)
    assert reward == pytest.approx(-2.0 * (0.2 + 0.1) * 0.1)
    assert info["region"] == "study area"


def test_time_cost_counts_control_steps_and_truncation_at_max_episode_time(monkeypatch) -> None:
    env = _env(reward_time=-0.2, decision_interval=5, max_episode_time=0.3)
    env.reset(seed=0)
    goals = _script(env, monkeypatch, [{}] * 5)
    _, reward, terminated, truncated, info = env.step(0)
    assert truncated and not terminated and len(goals) == 3
    assert reward == pytest.approx(-0.2 * 3 * 0.1)


def test_progress_reward_sums_to_the_route_length_when_the_route_is_driven(monkeypatch) -> None:
    env = _env(reward_progress=1.0, decision_interval=100)
    env.reset(seed=0)
    x, y, _ = env.world.pose
    start = env.route.remaining(x, y)
    targets = env.route.targets
    goals = _script(env, monkeypatch, [{"pose": (float(tx), float(ty), 0.0)} for tx, ty in targets])
    obs, reward, terminated, truncated, info = env.step(1)
    assert terminated and not truncated and info["docked"]
    assert len(goals) == len(targets)
    assert reward == pytest.approx(start) and info["progress"] == pytest.approx(start)
    assert info["route_fraction"] == 1.0 and obs["progress"][0] == 1.0
    assert info["replayed"] == 0                      # frozen memory: no replay


# ---------------------------------------------------------------- observation entries
def test_waypoint_speed_mode_and_laser_entries(monkeypatch) -> None:
    env = _env(waypoint_range=0.5, max_speed=0.5, max_turn_rate=1.5)
    obs, _ = env.reset(seed=0)
    x, y, th = env.world.pose                          # dock (0.45, 4, 0); first target (1, 4)
    tx, ty = env.route.target
    d = math.hypot(tx - x, ty - y)
    b = math.atan2(ty - y, tx - x) - th
    assert d > 0.5
    np.testing.assert_allclose(obs["waypoint"], [math.sin(b), math.cos(b), 1.0], atol=1e-6)
    env2 = _env(waypoint_range=10.0)
    obs, _ = env2.reset(seed=0)
    np.testing.assert_allclose(obs["waypoint"], [math.sin(b), math.cos(b), d / 10.0], atol=1e-6)
    ranges = env.world._ranges
    _script(env, monkeypatch, [{"v": 0.25, "omega": -0.75}] * 4)
    obs, *_ = env.step(1)
    np.testing.assert_allclose(obs["speed"], [0.5, -0.5])
    np.testing.assert_array_equal(obs["mode"], [0.0, 1.0, 0.0])
    n = ranges.shape[0]
    starts = np.linspace(0, n, 9).round().astype(int)
    expect = [ranges[a:b].min() / env.world.laser.max_range for a, b in zip(starts[:-1], starts[1:], strict=True)]
    np.testing.assert_allclose(obs["laser"], expect, rtol=1e-6)


def _fixed_memory(env: DMARMOfficeEnv, monkeypatch, em_bmu: int, location=None) -> None:
    env._last = None
    template = env.memory.step(env.world.features(), learn=False)
    fixed = replace(template, em_bmu=em_bmu, location=location)
    monkeypatch.setattr(env.memory, "step", lambda *a, **k: fixed)


def _lateral_path_graph() -> nx.Graph:
    # robot on the dock at (0.45, 4.0) facing +x; the path runs 1 m to its left, then to a node
    # 1 m from the first route target (1, 4)
    g = nx.Graph()
    for n, pos in ((0, (0.45, 5.0)), (1, (3.45, 5.0)), (2, (2.0, 4.0))):
        g.add_node(n, pos=pos, label=None)
    g.add_edge(0, 1, weight=3.0)
    g.add_edge(1, 2, weight=math.hypot(1.45, 1.0))
    return g


@pytest.mark.parametrize("goal_source", ["plan", "route"])
def test_planned_waypoint_is_observed_and_followed_under_goal_source_plan(monkeypatch, goal_source) -> None:
    env = _env(goal_source=goal_source, plan_lookahead=0.75, plan_goal_radius=1.0)
    _fixed_memory(env, monkeypatch, em_bmu=0)
    env.planner.update(_lateral_path_graph())
    obs, info = env.reset(seed=0)
    # carrot: 0.75 m along the path from the robot's projection (0.45, 5) -> (1.2, 5), which
    # is 1.25 m away at bearing atan2(1, 0.75): sin 0.8, cos 0.6
    assert info["plan_ok"] and obs["plan_ok"][0] == 1.0
    np.testing.assert_allclose(env._plan_wp, [1.2, 5.0])
    np.testing.assert_allclose(obs["waypoint"], [0.8, 0.6, 0.125], atol=1e-6)
    goals = _script(env, monkeypatch, [{}] * 4)
    env.step(0)
    want = (math.atan2(1.0, 0.75), 1.25) if goal_source == "plan" else (0.0, 0.55)
    for bearing, distance in goals:
        assert (bearing, distance) == (pytest.approx(want[0]), pytest.approx(want[1]))


def test_no_plan_when_no_node_lies_within_plan_goal_radius(monkeypatch) -> None:
    env = _env(goal_source="plan", plan_goal_radius=0.99)
    _fixed_memory(env, monkeypatch, em_bmu=0)
    env.planner.update(_lateral_path_graph())
    obs, info = env.reset(seed=0)
    assert not info["plan_ok"] and obs["plan_ok"][0] == 0.0
    np.testing.assert_allclose(obs["waypoint"], [0.0, 1.0, 0.055], atol=1e-6)   # the route target


def test_a_bmu_missing_from_the_graph_plans_from_the_node_nearest_its_location(monkeypatch) -> None:
    env = _env(goal_source="plan", plan_goal_radius=1.0)
    _fixed_memory(env, monkeypatch, em_bmu=99, location=np.array([0.5, 5.1]))
    env.planner.update(_lateral_path_graph())
    obs, info = env.reset(seed=0)
    assert info["plan_ok"]
    np.testing.assert_allclose(env._plan_wp, [1.2, 5.0])


def test_the_plan_heads_for_the_target_once_the_carrot_is_within_lookahead(monkeypatch) -> None:
    env = _env(goal_source="plan", plan_goal_radius=1.0, plan_lookahead=0.75)
    _fixed_memory(env, monkeypatch, em_bmu=0)
    g = nx.Graph()
    g.add_node(0, pos=(0.45, 4.0), label=None)
    g.add_node(1, pos=(1.2, 4.0), label=None)
    g.add_edge(0, 1, weight=0.75)
    env.planner.update(g)
    _, info = env.reset(seed=0)
    assert info["plan_ok"]
    np.testing.assert_allclose(env._plan_wp, env.route.target)


def test_ablation_never_plans(monkeypatch) -> None:
    env = _env(goal_source="plan", plan_goal_radius=1.0, use_memory_obs=False)
    _fixed_memory(env, monkeypatch, em_bmu=0)
    env.planner.update(_lateral_path_graph())
    obs, info = env.reset(seed=0)
    assert not info["plan_ok"] and env._plan_wp is None
    assert not obs["novelty"].any() and not obs["activation"].any()


def _k0_memory(a_T: float = 0.9) -> dict:
    layer = dict(K=0, threshold_rule="fixed", use_regularity=False, distance="gamma", a_T=a_T)
    return {"working": layer, "episodic": layer, "semantic": layer}


def test_novelty_is_the_share_of_insertions_and_restarts_at_zero_after_reset(monkeypatch) -> None:
    env = _env(learn=True, replay_on_dock=False, memory_config=_k0_memory())
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs["novelty"], [0.0, 0.0, 0.0])
    _script(env, monkeypatch, [{}] * 8)   # the robot stands still: the same input four times
    obs, _, _, _, info = env.step(0)
    # the first two inputs become neurons in every layer, the next two match them exactly
    np.testing.assert_allclose(obs["novelty"], [0.5, 0.5, 0.5])
    assert info["n_neurons"] == {"working": 2, "episodic": 2, "semantic": 2}
    obs, _ = env.reset(seed=1)             # a new traverse starts with no novelty
    np.testing.assert_array_equal(obs["novelty"], [0.0, 0.0, 0.0])
    assert not obs["mode"].any()
    obs, *_ = env.step(0)                  # the same view again: nothing new
    np.testing.assert_array_equal(obs["novelty"], [0.0, 0.0, 0.0])


# ---------------------------------------------------------------- setup checks and graph refresh
def test_env_setup_checks(tmp_path) -> None:
    from dmarm_gym.memory import DMARM

    with pytest.raises(ValueError, match=r"slow_places'\] has unknown place\(s\) \['kitchen'\]"):
        _env(slow_places=("kitchen",))
    with pytest.raises(ValueError, match="render_mode must be None or one of"):
        DMARMOfficeEnv(render_mode="ascii")
    with pytest.raises(ValueError, match="is not a file"):
        _env(memory_path=str(tmp_path / "missing.npz"))
    env = _env()
    dim, places = env.world.feature_dim, env.places
    DMARM(dim + 1, labels=places).save(tmp_path / "dim.npz")
    with pytest.raises(ValueError, match=f"input_dim={dim + 1}"):
        _env(memory_path=str(tmp_path / "dim.npz"))
    DMARM(dim, labels=places[:-1]).save(tmp_path / "lab.npz")
    with pytest.raises(ValueError, match="labels .* differ from the places"):
        _env(memory_path=str(tmp_path / "lab.npz"))
    good = DMARM(dim, labels=tuple(reversed(places)))
    good.step(np.full(dim, 0.5))
    good.save(tmp_path / "good.npz")
    loaded = _env(memory_path=str(tmp_path / "good.npz"))
    assert loaded.memory.n_neurons["working"] == 1
    with pytest.raises(TypeError, match="options must be None or a dict"):
        env.reset(seed=0, options=[1])


def test_render_without_a_mode_warns_and_returns_none() -> None:
    env = _env()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_flat_observation_is_the_dict_in_key_order() -> None:
    d, _ = _env().reset(seed=0)
    f, _ = _env(observation="flat").reset(seed=0)
    np.testing.assert_array_equal(f, np.concatenate([d[k] for k in sorted(d)]))


@pytest.mark.parametrize(("replan", "rebuilt"), [(0.35, True), (0.45, False)])
def test_the_graph_is_rebuilt_after_growth_only_once_replan_interval_has_passed(
        monkeypatch, replan: float, rebuilt: bool) -> None:
    env = _env(learn=True, replay_on_dock=False, memory_config=_k0_memory(0.99), replan_interval=replan,
               graph_refresh=100.0)
    env.reset(seed=0)
    _script(env, monkeypatch, [{}] * 8)
    env.step(0)                                     # two episodic neurons; first build
    assert env.planner.graph.number_of_nodes() == 2
    env.world._features = np.zeros(env.world.feature_dim)   # a new view: new neurons
    env.step(0)
    n_em = env.memory.n_neurons["episodic"]
    assert n_em > 2
    assert env.planner.graph.number_of_nodes() == (n_em if rebuilt else 2)


@pytest.mark.parametrize(("refresh", "rebuilt"), [(0.35, True), (0.45, False)])
def test_an_adapted_map_is_rebuilt_after_graph_refresh(monkeypatch, refresh: float, rebuilt: bool) -> None:
    env = _env(learn=True, replay_on_dock=False, memory_config=_k0_memory(), replan_interval=100.0,
               graph_refresh=refresh)
    env.reset(seed=0)
    _script(env, monkeypatch, [{}] * 8)
    env.step(0)
    version = env._graph_version
    env.step(0)                                     # no growth, only adaptation
    assert env._graph_version == version + (1 if rebuilt else 0)


def test_observation_entries_are_clipped_to_their_bounds_and_nan_is_a_bug(monkeypatch) -> None:
    env = _env()
    env.reset(seed=0)
    _script(env, monkeypatch, [{"v": 2.0, "omega": -9.0}] * 4 + [{"v": math.nan}] * 4)
    obs, *_ = env.step(0)
    np.testing.assert_array_equal(obs["speed"], [1.0, -1.0])
    with pytest.raises(RuntimeError, match=r"observation entries \['speed'\] are NaN"):
        env.step(0)


def test_person_contacts_with_nobody_around_count_the_robots_speed(monkeypatch) -> None:
    env = _env(fault_speed=0.1, serious_speed=0.3)
    env.reset(seed=0)
    monkeypatch.setattr(type(env.world), "people_positions", property(lambda self: np.zeros((0, 2))))
    _script(env, monkeypatch, [{"contacts": {"person": 1}, "v": -0.4}, {}, {}, {}], v0=-0.2)
    _, _, terminated, _, info = env.step(0)
    assert info["at_fault"]["person"] == 1 and not terminated      # |-0.2| >= 0.1, < 0.3


def test_action_forms_accepted_and_refused(monkeypatch) -> None:
    env = _env(decision_interval=1)
    env.reset(seed=0)
    _script(env, monkeypatch, [{}] * 10)
    for good, mode in ((0, 0), (2, 2), (np.int64(1), 1), (np.array([2]), 2), (np.array(0), 0)):
        obs, *_ = env.step(good)
        assert obs["mode"].argmax() == mode
    for bad, exc in ((3, ValueError), (-1, ValueError), (np.int64(-1), ValueError), (True, TypeError),
                     (np.bool_(True), TypeError), (1.0, TypeError), ("1", TypeError)):
        with pytest.raises(exc, match="action"):
            env.step(bad)


def test_steering_bearing_is_wrapped_into_minus_pi_pi(monkeypatch) -> None:
    env = _env(decision_interval=2)
    env.reset(seed=0)
    goals = _script(env, monkeypatch, [{"pose": (1.0, 3.0, -3.0)}, {"pose": (1.0, 3.0, -3.0)}])
    env.step(0)
    bearing, distance = goals[1]          # from (1, 3) heading -3 rad, the target (1, 4) is at +pi/2
    assert bearing == pytest.approx(math.pi / 2 + 3.0 - 2 * math.pi) and distance == pytest.approx(1.0)


def test_utterances_reach_info_and_the_memory(monkeypatch) -> None:
    env = _env(label_rate=10.0, label_typo_prob=0.0, decision_interval=10, learn=True,
               replay_on_dock=False, memory_config=_k0_memory())
    env.reset(seed=0)
    _script(env, monkeypatch, [{"region": "study area"}] * 10)
    _, _, _, _, info = env.step(0)
    assert info["label"] == "study area" and "study" in info["utterance"].lower()
    assert info["place"] == "study area"   # the belief the memory learned from the label


@pytest.mark.parametrize("sweeps", [1, 2])
def test_docking_while_learning_replays_and_rebuilds_the_graph(monkeypatch, sweeps: int) -> None:
    mem_cfg = {**_k0_memory(0.99), "replay_length": 3}
    env = _env(learn=True, replay_sweeps=sweeps, decision_interval=100, memory_config=mem_cfg,
               replan_interval=100.0, graph_refresh=100.0)
    env.reset(seed=0)
    targets = env.route.targets
    _script(env, monkeypatch, [{"pose": (float(tx), float(ty), 0.0)} for tx, ty in targets])
    n_f = env.world.feature_dim                      # a different view at every target
    feats = iter(np.linspace(0.0, 1.0, len(targets) * n_f).reshape(len(targets), n_f))
    monkeypatch.setattr(env.world, "features", lambda: next(feats, np.zeros(env.world.feature_dim)))
    _, _, terminated, _, info = env.step(2)
    assert terminated and info["docked"] and env.n_replays == 1
    n_em = env.memory.n_neurons["episodic"]
    starts = sum(1 for i in env.memory.em.ids if len(env.memory.replay_sequence(int(i))) >= 2)
    assert info["replayed"] == sweeps * starts and starts > 0
    assert env.planner.graph.number_of_nodes() == n_em


def test_rgb_render_draws_the_floor() -> None:
    env = DMARMOfficeEnv(config={"learn": False, "label_rate": 0.0}, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0
    env.close()
    env.close()


def test_step_before_reset_is_refused() -> None:
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        _env().step(0)


def test_no_plan_when_the_memory_does_not_recognise_the_view(monkeypatch) -> None:
    env = _env(goal_source="plan", plan_goal_radius=1.0)
    _fixed_memory(env, monkeypatch, em_bmu=-1, location=np.array([0.5, 5.1]))
    env.planner.update(_lateral_path_graph())
    obs, info = env.reset(seed=0)
    assert not info["plan_ok"] and env._plan_wp is None
    np.testing.assert_allclose(obs["waypoint"], [0.0, 1.0, 0.055], atol=1e-6)


def test_impact_speed_uses_the_nearest_person(monkeypatch) -> None:
    env = _env()
    env.reset(seed=0)                                  # robot at (0.45, 4.0) facing +x
    people = np.array([[2.2, 9.0], [0.85, 4.0]])       # far to the left; 0.4 m straight ahead
    monkeypatch.setattr(type(env.world), "people_positions", property(lambda self: people))
    assert env._impact_speed("person", 0.2) == pytest.approx(0.2)


def test_impact_speed_nearest_person_by_true_distance(monkeypatch) -> None:
    env = _env()
    env.reset(seed=0)                                  # robot at (0.45, 4.0) facing +x
    people = np.array([[0.45, 2.5], [1.45, 4.0]])      # 1.5 m to the right; 1.0 m ahead
    monkeypatch.setattr(type(env.world), "people_positions", property(lambda self: people))
    assert env._impact_speed("person", 0.3) == pytest.approx(0.3)


def test_world_seeds_come_from_the_31_bit_range(monkeypatch) -> None:
    env = _env()
    seeds: list[int] = []
    real = env.world.reset
    monkeypatch.setattr(env.world, "reset", lambda seed=None: (seeds.append(seed), real(seed=seed))[1])
    for s in range(12):
        env.reset(seed=s)
    assert len(set(seeds)) == 12 and max(seeds) > 2**24 and all(0 <= v < 2**31 - 1 for v in seeds)


def test_a_rebuilt_graph_is_not_rebuilt_again_at_reset(monkeypatch) -> None:
    env = _env(learn=True, replay_on_dock=False, memory_config=_k0_memory())
    env.reset(seed=0)
    _script(env, monkeypatch, [{}] * 4)
    v0 = env._graph_version
    env.step(0)                     # learning: the map changed; the first rebuild is due at once
    assert env._graph_version == v0 + 1
    calls: list[int] = []
    real = env.memory.to_networkx
    monkeypatch.setattr(env.memory, "to_networkx", lambda: calls.append(1) or real())
    env.reset(seed=1)               # nothing changed since that rebuild
    assert calls == [] and env._graph_version == v0 + 1


def test_a_dock_replay_that_finds_nothing_leaves_the_rebuild_to_the_next_reset(monkeypatch) -> None:
    env = _env(learn=True, memory_config=_k0_memory(), replan_interval=100.0, graph_refresh=100.0)
    env.reset(seed=0)
    _script(env, monkeypatch, [{}] * 8)
    env.step(0)                                   # the first rebuild is due at once
    version = env._graph_version
    env.route.done = True                         # docked: replay, which finds no sequence here
    monkeypatch.setattr(env.memory, "replay", lambda sweeps: 0)
    _, _, terminated, _, info = env.step(0)
    assert terminated and info["replayed"] == 0 and env._graph_version == version   # not due yet
    env.reset(seed=1)                             # the map changed while learning: rebuilt now
    assert env._graph_version == version + 1
