"""The native vector env: the same episodes as single envs, bit for bit, and its API."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gymnasium.vector import AutoresetMode  # noqa: E402

import dmarm_gym  # noqa: E402, F401
from dmarm_gym.envs.office import DMARMOfficeEnv  # noqa: E402
from dmarm_gym.envs.vector import DMARMOfficeVectorEnv  # noqa: E402
from dmarm_gym.memory import DMARM  # noqa: E402
from dmarm_gym.memory.batched import SharedMapError, frozen_step_batch, shared_views  # noqa: E402
from dmarm_gym.memory.soarin import F32_MIN_ROWS  # noqa: E402


@pytest.fixture(scope="module")
def big_map(tmp_path_factory: pytest.TempPathFactory) -> str:
    """A saved map whose working and episodic layers are large enough for the batched float32
    screen: neurons near features seen on a short drive, chained by edges and temporal links,
    with stored locations and labelled semantic neurons."""
    env = DMARMOfficeEnv(config={"learn": False, "decision_interval": 5})
    env.reset(seed=0)
    feats, poses = [], []
    for t in range(40):
        env.step(2 if t % 3 else 0)
        feats.append(env.world.features())
        poses.append(env.world.pose[:2])
    mem = DMARM(input_dim=env.world.feature_dim, labels=env.places, seed=0)
    rng = np.random.default_rng(0)
    for layer, n in ((mem.wm, F32_MIN_ROWS + 40), (mem.em, F32_MIN_ROWS + 20), (mem.sm, 24)):
        prev = -1
        for j in range(n):
            v = feats[j % len(feats)] + 0.03 * rng.standard_normal((layer.K + 1, mem.input_dim))
            nid = layer.add_neuron(np.clip(v, 0.0, 1.0))
            if prev >= 0:
                layer.add_edge(nid, prev)
                layer.link(prev, nid)
            prev = nid
    mem.em.extra("loc")[:] = [poses[j % len(poses)] for j in range(mem.em.n)]
    mem.em.extra("loc_n")[:] = 1.0
    votes = mem.sm.extra("votes")
    votes[np.arange(mem.sm.n), np.arange(mem.sm.n) % len(env.places)] = 1.0
    ev = mem.em.extra("votes")           # some labelled episodic neurons: the episodic readouts
    ev[::5, 0] = 1.0
    ev[2::5, 1] = 1.0
    wv = mem.wm.extra("votes")           # and labelled working neurons: the default readout's half
    wv[::4, 1] = 1.0
    wv[1::4, 2] = 1.0
    path = str(tmp_path_factory.mktemp("map") / "map.npz")
    mem.save(path)
    return path


def _singles_run(cfg: dict, seeds: list[int], actions: np.ndarray) -> list[list[tuple]]:
    """Per robot, per step: (obs, reward, terminated, truncated, pose) of a single env that is
    reset (without a seed) when its episode ends, as the vector env's same-step autoreset."""
    out = []
    for i, seed in enumerate(seeds):
        env = DMARMOfficeEnv(config=cfg)
        obs, _ = env.reset(seed=seed)
        rows = [(obs, None, None, None, env.world.pose)]
        for a in actions[:, i]:
            obs, r, te, tr, _ = env.step(int(a))
            final = obs
            if te or tr:
                obs, _ = env.reset()
            rows.append((obs, r, te, tr, env.world.pose, final))
        out.append(rows)
    return out


def _assert_obs_equal(a, b) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
    else:
        np.testing.assert_array_equal(a, b)


def _row(obs, i):
    return {k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i]


@pytest.mark.parametrize("obs_kind,goal", [("flat", "route"), ("dict", "plan")])
def test_frozen_shared_map_matches_single_envs(big_map: str, obs_kind: str, goal: str) -> None:
    cfg = {"memory_path": big_map, "learn": False, "decision_interval": 3, "max_episode_time": 4.0,
           "observation": obs_kind, "goal_source": goal}
    seeds = [3, 8, 21]
    steps = 20   # 4 s episodes of 0.3 s steps: every robot is autoreset once
    actions = np.random.default_rng(0).integers(0, 3, (steps, len(seeds)))
    venv = DMARMOfficeVectorEnv(len(seeds), config=cfg)
    assert venv.share_map and venv.envs[1].memory.em._S is venv.envs[0].memory.em._S
    ref = _singles_run(cfg, seeds, actions)
    obs, _ = venv.reset(seed=seeds)
    for i in range(len(seeds)):
        _assert_obs_equal(_row(obs, i), ref[i][0][0])
    ends = 0
    for t in range(steps):
        obs, rew, term, trunc, infos = venv.step(actions[t])
        for i in range(len(seeds)):
            r_obs, r_rew, r_te, r_tr, r_pose, r_final = ref[i][t + 1]
            _assert_obs_equal(_row(obs, i), r_obs)
            assert (rew[i], term[i], trunc[i]) == (r_rew, r_te, r_tr)
            assert venv.envs[i].world.pose == r_pose
            if r_te or r_tr:
                ends += 1
                assert infos["_final_obs"][i]
                _assert_obs_equal(infos["final_obs"][i], r_final)
    assert ends >= len(seeds)
    venv.close()


def test_learning_robots_have_own_maps_and_match_single_envs() -> None:
    cfg = {"learn": True, "decision_interval": 5, "max_episode_time": 3.0, "observation": "flat"}
    seeds = [1, 2]
    actions = np.random.default_rng(1).integers(0, 3, (9, 2))
    venv = DMARMOfficeVectorEnv(2, config=cfg)
    assert not venv.share_map and venv.envs[0].memory is not venv.envs[1].memory
    ref = _singles_run(cfg, seeds, actions)
    venv.reset(seed=seeds)
    for t in range(len(actions)):
        obs, rew, term, trunc, _ = venv.step(actions[t])
        for i in range(2):
            np.testing.assert_array_equal(obs[i], ref[i][t + 1][0])
            assert rew[i] == ref[i][t + 1][1]
    # the maps learned different inputs: they differ
    a, b = (e.memory.wm.n for e in venv.envs)
    assert a > 2 and b > 2
    with pytest.raises(ValueError, match="share_map=True needs a frozen map"):
        DMARMOfficeVectorEnv(2, config=cfg, share_map=True)


@pytest.mark.parametrize("threads", [False, True])
def test_frozen_step_batch_equals_view_steps(big_map: str, threads: bool) -> None:
    mem = DMARM.load(big_map)
    a, b = shared_views(mem, 4), shared_views(mem, 4)
    rng = np.random.default_rng(2)
    base = rng.random(mem.input_dim)
    for _ in range(6):
        X = np.clip(base + 0.05 * rng.standard_normal((4, mem.input_dim)), 0.0, 1.0)
        got = frozen_step_batch(a, X, threads=threads)
        want = [v.step(X[i], learn=False) for i, v in enumerate(b)]
        for g, w in zip(got, want, strict=True):
            assert (g.wm_bmu, g.em_bmu, g.sm_bmu, g.label) == (w.wm_bmu, w.em_bmu, w.sm_bmu, w.label)
            assert (g.wm_activation, g.em_activation, g.sm_activation) == (
                w.wm_activation, w.em_activation, w.sm_activation)
            assert g.quantisation_error == w.quantisation_error and g.confidence == w.confidence
            np.testing.assert_array_equal(g.label_belief, w.label_belief)
    for va, vb in zip(a, b, strict=True):
        for layer in ("wm", "em", "sm"):
            np.testing.assert_array_equal(getattr(va, layer).context, getattr(vb, layer).context)
    assert mem.wm.prev_id == -1 and not mem.wm.context.any()   # the base map is untouched
    with pytest.raises(ValueError, match="shape"):
        frozen_step_batch(a, np.zeros((3, mem.input_dim)))
    with pytest.raises(SharedMapError):
        frozen_step_batch([a[0], shared_views(DMARM.load(big_map), 1)[0]], np.zeros((2, mem.input_dim)))


def test_make_vec_returns_the_native_env_with_same_step_autoreset() -> None:
    cfg = {"learn": False, "max_episode_time": 1.0}
    venv = gym.make_vec("dmarm_gym:DMARMOffice-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        config=cfg)
    try:
        assert isinstance(venv, DMARMOfficeVectorEnv)
        assert venv.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
        obs, infos = venv.reset(seed=4)
        assert obs["laser"].shape == (2, 8) and infos["_time"].all()
        assert venv.observation_space.contains(obs)
        with pytest.raises(ValueError, match="actions"):
            venv.step(np.zeros(3, dtype=np.int64))
        with pytest.raises(TypeError, match="integers"):
            venv.step(np.zeros(2))
        with pytest.raises(ValueError, match="action must be in"):
            venv.step(np.array([0, 5]))
    finally:
        venv.close()
    b = gym.make_vec("dmarm_gym:DMARMOfficeB-v0", num_envs=1, vectorization_mode="vector_entry_point",
                     config=cfg)
    assert b.envs[0].floor.name == "office_b"
    with pytest.raises(ValueError, match="num_envs"):
        DMARMOfficeVectorEnv(0)
    with pytest.raises(RuntimeError, match="reset"):
        DMARMOfficeVectorEnv(1, config=cfg).step(np.zeros(1, dtype=np.int64))


def test_shared_map_is_held_once(big_map: str) -> None:
    cfg = {"memory_path": big_map, "learn": False}
    shared = DMARMOfficeVectorEnv(3, config=cfg)
    own = DMARMOfficeVectorEnv(3, config=cfg, share_map=False)
    one = own.envs[0].memory
    per_map = sum(layer.nbytes() for layer in (one.wm, one.em, one.sm))
    assert own.memory_nbytes() == 3 * per_map
    assert per_map <= shared.memory_nbytes() < per_map + 3 * 4096


def test_sb3_adapter_gives_dummy_vec_env_episodes(big_map: str) -> None:
    from dmarm_gym.training.envs import env_config_for, make_vec_env

    cfg = env_config_for(big_map, {"observation": "flat", "max_episode_time": 2.0, "decision_interval": 4})
    a = make_vec_env("DMARMOffice-v0", cfg, 2, 5, "vector")
    b = make_vec_env("DMARMOffice-v0", cfg, 2, 5, "dummy")
    np.testing.assert_array_equal(a.reset(), b.reset())
    ends = 0
    rng = np.random.default_rng(3)
    for _ in range(8):
        act = rng.integers(0, 3, 2)
        oa, ra, da, ia = a.step(act)
        ob, rb, db, ib = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(da, db)
        for x, y in zip(ia, ib, strict=True):
            assert ("terminal_observation" in x) == ("terminal_observation" in y)
            if "terminal_observation" in y:
                ends += 1
                np.testing.assert_array_equal(x["terminal_observation"], y["terminal_observation"])
                assert x["TimeLimit.truncated"] == y["TimeLimit.truncated"]
                assert x["episode"]["l"] == y["episode"]["l"]
    assert ends == 2
    with pytest.raises(ValueError, match="vector entry point"):
        make_vec_env("CartPole-v1", None, 1, 0, "vector")
    a.close()
    b.close()


def test_ppo_trains_the_same_on_the_vector_env_as_on_dummy_vec_env(big_map: str) -> None:
    import torch

    from dmarm_gym.training.algos import make_model, merge_config
    from dmarm_gym.training.envs import env_config_for, make_vec_env

    cfg = env_config_for(big_map, {"max_episode_time": 2.0, "decision_interval": 4})
    model_cfg = merge_config("ppo", {"model": {"n_steps": 8, "batch_size": 8, "n_epochs": 1}})["model"]
    params = []
    for kind in ("vector", "dummy"):
        venv = make_vec_env("DMARMOffice-v0", cfg, 2, 7, kind)
        model = make_model("ppo", venv, model_cfg, seed=7)
        model.learn(32)
        params.append(torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach().clone())
        venv.close()
    assert torch.equal(params[0], params[1])


def test_batched_world_step_gives_the_single_worlds_features_with_the_people_filter() -> None:
    from dmarm_gym.world import World
    from dmarm_gym.world.batched import step_worlds

    cfg = {"features": {"people_filter": True}, "people": {"count": {"study": 6}}}
    batched = [World("office", config=cfg, seed=s) for s in (0, 1)]
    single = [World("office", config=cfg, seed=s) for s in (0, 1)]
    filtered = 0
    for t in range(200):
        cmds = [(0.3, 0.2 * ((t % 7) - 3)), (0.25, -0.1)]
        step_worlds(batched, cmds)
        for w, (v, om) in zip(single, cmds, strict=True):
            w.step(v, om)
        for a, b in zip(batched, single, strict=True):
            np.testing.assert_array_equal(a.scan(), b.scan())
            np.testing.assert_array_equal(a.features(), b.features())
            filtered += int(np.any(a._feat_ranges != a._ranges))
    assert filtered > 0       # the filter replaced some person beams: the case is exercised


def test_advance_world_with_direct_pymunk_calls_equals_world_advance() -> None:
    """``advance_world`` (pymunk's C calls made directly) leaves every world as ``_advance``
    does, contacts included; a space with queued work takes the wrapper's ``step``."""
    from dmarm_gym.world import World
    from dmarm_gym.world.batched import advance_world

    rng = np.random.default_rng(3)
    direct = [World("office", seed=s) for s in (0, 1)]
    ref = [World("office", seed=s) for s in (0, 1)]
    contacts = 0
    for t in range(200):
        cmds = [(float(rng.uniform(-0.1, 0.6)), float(rng.uniform(-1.5, 1.5))) for _ in direct]
        if t == 100:   # queued work: the direct step must hand over to Space.step
            for w in (*direct, *ref):
                w.space.add_post_step_callback(lambda space, key: None, "probe")
        for a, b, (v, om) in zip(direct, ref, cmds, strict=True):
            advance_world(a, v, om)
            b._advance(v, om)
            assert a.pose == b.pose and a.velocity == b.velocity and a.odometry == b.odometry
            assert a.time == b.time and a._contacts == b._contacts
            np.testing.assert_array_equal(a.people_positions, b.people_positions)
            contacts += sum(a._contacts.values())
    assert contacts > 0         # the collision callbacks ran under the direct steps


class _HookEnv(DMARMOfficeEnv):
    """Per-step work in the ``_before_control_step`` hook: the vector env batches it."""

    def _before_control_step(self) -> None:
        self._pose_before = self.world.pose[:2]

    def _after_memory_step(self, stats, r) -> bool:
        import math

        x0, y0 = self._pose_before
        x, y, _ = self.world.pose
        self.travelled = getattr(self, "travelled", 0.0) + math.hypot(x - x0, y - y0)
        return super()._after_memory_step(stats, r)


class _OverrideEnv(_HookEnv):
    """The same work in an override of ``_control_step``: the vector env steps it robot by robot."""

    def _before_control_step(self) -> None:
        pass

    def _control_step(self, mode, stats) -> bool:
        self._pose_before = self.world.pose[:2]
        return super()._control_step(mode, stats)


@pytest.mark.parametrize("cls", [_HookEnv, _OverrideEnv])
def test_a_subclass_with_its_own_step_pieces_matches_its_single_envs(cls) -> None:
    from dmarm_gym.envs.vector import DMARMVectorEnv

    vcls = type("V", (DMARMVectorEnv,), {"env_class": cls})
    cfg = {"learn": False, "decision_interval": 2, "observation": "flat"}
    venv = vcls(2, config=cfg)
    assert venv._batched() is (cls is _HookEnv)
    actions = np.random.default_rng(0).integers(0, 3, (12, 2))
    obs, _ = venv.reset(seed=[4, 9])
    singles = [cls(config=cfg) for _ in range(2)]
    single_obs = [env.reset(seed=s)[0] for env, s in zip(singles, (4, 9), strict=True)]
    for i in range(2):
        np.testing.assert_array_equal(obs[i], single_obs[i])
    for a in actions:
        obs, rew, _, _, _ = venv.step(a)
        for i, env in enumerate(singles):
            o, r, te, tr, _ = env.step(int(a[i]))
            if te or tr:
                o, _ = env.reset()
            np.testing.assert_array_equal(obs[i], o)
            assert rew[i] == r
    for i, env in enumerate(singles):
        assert venv.envs[i].travelled == env.travelled > 0.0


def test_bench_train_null_env_has_the_office_spaces_and_truncates() -> None:
    from dmarm_gym.bench.train import NULL_EPISODE, _null_vec_env

    venv = _null_vec_env("DMARMOffice-v0", 2)
    office = gym.make("DMARMOffice-v0")
    try:
        assert venv.observation_space == office.observation_space
        assert venv.action_space == office.action_space
        obs = venv.reset()
        assert office.observation_space.contains({k: v[0] for k, v in obs.items()})
        for t in range(NULL_EPISODE):
            _, rewards, dones, infos = venv.step(np.zeros(2, dtype=np.int64))
            assert (rewards == 0).all() and dones.all() == (t == NULL_EPISODE - 1)
        assert infos[0]["TimeLimit.truncated"] and infos[0]["episode"]["l"] == NULL_EPISODE
    finally:
        venv.close()
        office.close()


NAV_GOALS = ("west corridor", "south corridor", "meeting room 1")


@pytest.fixture(scope="module")
def nav_map(tmp_path_factory: pytest.TempPathFactory) -> str:
    """A small office_loop map (the first 45 s of the tour, rules spoken on the same stretch)."""
    from dmarm_gym.experiments import runner
    from dmarm_gym.experiments.place_rules import learn_rules

    res = runner.explore("office_loop", 1, seed=0, max_steps=450, record=False,
                         memory_config={"location_mismatch": 0.5})
    learn_rules(res.memory, "office_loop", seed=0, max_steps=450)
    path = str(tmp_path_factory.mktemp("navmap") / "map.npz")
    res.memory.save(path)
    return path


@pytest.mark.parametrize("memory_interval", [1, 4])
def test_nav_vector_env_matches_single_nav_envs(nav_map: str, memory_interval: int) -> None:
    from dmarm_gym.envs.nav import DMARMNavEnv
    from dmarm_gym.envs.vector import DMARMNavVectorEnv

    cfg = {"memory_path": nav_map, "goals": NAV_GOALS, "start": "random", "decision_interval": 3,
           "max_episode_time": 8.0, "time_margin": 1.0, "time_factor": 0.3,
           "memory_interval": memory_interval}
    seeds = [3, 8, 21]
    steps = 30   # 9 s of 0.3 s steps: every robot's episode ends at least once
    actions = np.random.default_rng(0).integers(0, 3, (steps, len(seeds)))
    venv = gym.make_vec("dmarm_gym:DMARMNav-v0", num_envs=len(seeds), vectorization_mode="vector_entry_point",
                        config=cfg)
    assert isinstance(venv, DMARMNavVectorEnv) and venv._batched() and venv.share_map
    a, b = venv.envs[0], venv.envs[1]
    assert b.memory.em._S is a.memory.em._S and b._tiers is a._tiers
    singles = [DMARMNavEnv(config=cfg) for _ in seeds]
    obs, _ = venv.reset(seed=seeds)
    for i, (env, s) in enumerate(zip(singles, seeds, strict=True)):
        _assert_obs_equal(_row(obs, i), env.reset(seed=s)[0])
    assert len({env.goal for env in venv.envs}) > 1       # own goals and plans
    assert venv.envs[0].follower is not venv.envs[1].follower
    ends = 0
    clocks_differ = False
    for t in range(steps):
        obs, rew, term, trunc, infos = venv.step(actions[t])
        for i, env in enumerate(singles):
            o, r, te, tr, info = env.step(int(actions[t, i]))
            assert (rew[i], term[i], trunc[i]) == (r, te, tr)
            if te or tr:
                ends += 1
                assert infos["_final_obs"][i] and infos["final_info"]["goal"][i] == info["goal"]
                _assert_obs_equal(infos["final_obs"][i], o)
                o, _ = env.reset()
            _assert_obs_equal(_row(obs, i), o)
            assert venv.envs[i].world.pose == env.world.pose
            assert venv.envs[i].goal == env.goal and venv.envs[i]._memory_clock == env._memory_clock
        clocks_differ |= len({env._memory_clock for env in venv.envs}) > 1
    assert ends >= len(seeds)
    assert clocks_differ is (memory_interval > 1)   # robots whose memory skips a step were mixed in
    venv.close()


def test_nav_wings_vector_entry_point_and_the_memory_argument(big_map: str) -> None:
    from dmarm_gym.envs.nav import DMARMNavWingsEnv
    from dmarm_gym.envs.vector import DMARMNavWingsVectorEnv

    spec = gym.spec("DMARMNavWings-v0")
    assert spec.vector_entry_point == "dmarm_gym.envs.vector:DMARMNavWingsVectorEnv"
    assert DMARMNavWingsVectorEnv.env_class is DMARMNavWingsEnv
    mem = DMARM.load(big_map)
    env = DMARMOfficeEnv(config={"learn": False}, memory=mem)
    assert env.memory is mem
    with pytest.raises(TypeError, match="memory must be None or a DMARM"):
        DMARMOfficeEnv(memory="map.npz")
    with pytest.raises(ValueError, match="memory's labels"):
        gym.make("dmarm_gym:DMARMOfficeB-v0", memory=mem)


def test_screened_nearest_rows_give_the_exact_argmin_with_ties_and_near_ties() -> None:
    from dmarm_gym.memory.batched import _argmin_distances

    rng = np.random.default_rng(4)
    S = rng.random((60, 24))
    S[17] = S[5]            # an exact tie: the lower row must win, as np.argmin does
    S[40] = S[33] * (1 + 1e-15)   # a near tie
    hits = {"tie": 0}
    for t in range(300):
        q = S[[5, 33, int(rng.integers(60))][t % 3]] + 10.0 ** -rng.integers(1, 8) * rng.standard_normal(24)
        d = S - q
        exact = np.einsum("ij,ij->i", d, d)
        E = 1e-3 * float(rng.random())
        Ta = exact + rng.uniform(-E, E, exact.size)     # any screen within its bound
        rows = np.arange(60)
        got = _argmin_distances(np.ascontiguousarray(S), q, Ta, rows, E)
        assert int(np.argmin(got)) == int(np.argmin(exact))
        hits["tie"] += int(np.argmin(exact)) in (5, 33)
    assert hits["tie"] > 100


def test_batched_weight_readout_gives_the_einsum_argmin_with_ties_and_near_ties() -> None:
    from dmarm_gym.memory.batched import _TIE_RTOL, _weight_nearest_all
    from dmarm_gym.memory.soarin import _U32

    rng = np.random.default_rng(5)
    W = rng.random((300, 64))
    W[17] = W[5]                   # an exact tie: the lower row must win, as np.argmin does
    W[40] = W[33] * (1 + 1e-15)    # a near tie: must be left to the caller (or decided right)
    centres = [5, 33, 100]
    Q = np.stack([W[centres[t % 3]] + 10.0 ** -rng.integers(1, 9) * rng.standard_normal(64) for t in range(240)])
    Q[7] = W[5]                    # a query on a row
    j = np.empty(len(Q), dtype=np.int64)
    ok = np.empty(len(Q), dtype=np.bool_)
    err = 2.0 * 1.01 * 66 * _U32 / (1.0 - 66 * _U32)
    _weight_nearest_all(W, W.astype(np.float32), np.einsum("ij,ij->i", W, W), Q, err, _TIE_RTOL, j, ok)
    for r in range(len(Q)):
        d = W - Q[r]
        want = int(np.argmin(np.einsum("ij,ij->i", d, d)))
        if ok[r]:
            assert j[r] == want
        else:                      # only near ties are handed back
            assert want in (5, 17, 33, 40)
    assert not ok[7]               # the exact tie 5 / 17 is handed back
    assert ok[2::3].all()          # queries near row 100 (no tie) are all decided here


def test_bench_phases_time_the_parts_and_restore_them() -> None:
    import dmarm_gym.envs.vector_observation as vo
    import dmarm_gym.memory.batched as mb
    import dmarm_gym.world.batched as wb
    from dmarm_gym.bench.vector import phases
    from dmarm_gym.envs.office import DMARMEnv

    before = (mb.frozen_step_batch, wb.cast_worlds, DMARMEnv.__dict__["_step_outcome"], vo.observe_all)
    got = phases({"learn": False, "decision_interval": 1, "observation": "flat"}, n=2, robot_steps=20)
    assert (mb.frozen_step_batch, wb.cast_worlds, DMARMEnv.__dict__["_step_outcome"], vo.observe_all) == before
    assert got["total"] > 0 and got["world: laser"] > 0 and got["env: observation (all robots)"] > 0
    assert got["env: infos (arrays)"] > 0 and got["env: rewards, flags"] > 0
    top = [k for k in got if k != "total" and not (k.startswith("memory: ") and k != "memory: total")]
    assert sum(got[k] for k in top) <= got["total"]


def test_bench_step_us_times_a_vector_env_step() -> None:
    from dmarm_gym.bench.vector import step_us

    got = step_us(n=2, steps=3, rounds=1, path=None)
    assert 0.0 < got < 1e6

