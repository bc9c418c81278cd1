"""The vector env's small surfaces: each argument check, seeds, actions, the infos in
Gymnasium's vector form (``_stack_infos`` against ``VectorEnv._add_info``), same-step autoreset
counts and the shared map's bytes (two office robots on a fresh map; no long runs)."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.vector import VectorEnv

from dmarm_gym.envs.vector import DMARMOfficeVectorEnv, DMARMVectorEnv, _stack_infos

CFG = {"learn": False, "label_rate": 0.0, "decision_interval": 2}


@pytest.fixture(scope="module")
def venv() -> DMARMOfficeVectorEnv:
    v = DMARMOfficeVectorEnv(2, config=CFG)
    yield v
    v.close()


@pytest.mark.parametrize(("kw", "exc", "match"), [
    ({"num_envs": 0}, ValueError, r"num_envs must be an int >= 1, got 0"),
    ({"num_envs": True}, ValueError, r"num_envs must be an int >= 1, got True"),
    ({"num_envs": 1.0}, ValueError, r"num_envs must be an int >= 1, got 1.0"),
    ({"render_mode": "human"}, ValueError, r"render_mode must be None or 'rgb_array', got 'human'"),
    ({"share_map": 1}, TypeError, r"share_map must be None or a bool, got int"),
    ({"blas_threads": 0}, ValueError, r"blas_threads must be None or an int >= 1, got 0"),
    ({"blas_threads": True}, ValueError, r"blas_threads must be None or an int >= 1, got True"),
    ({"blas_threads": 2.0}, ValueError, r"blas_threads must be None or an int >= 1, got 2.0"),
    ({"share_map": True, "config": {**CFG, "learn": True}}, ValueError, r"share_map=True needs a frozen map"),
])
def test_arguments_are_checked(kw: dict, exc: type, match: str) -> None:
    args = {"num_envs": 1, "config": CFG, **kw}
    with pytest.raises(exc, match=match):
        DMARMOfficeVectorEnv(**args)


def test_share_map_follows_learn_and_the_shared_map_is_counted_once() -> None:
    own = DMARMOfficeVectorEnv(np.int64(2), config={**CFG, "learn": True}, blas_threads=None)
    shared = DMARMOfficeVectorEnv(3, config=CFG)
    try:
        assert own.num_envs == 2 and type(own.num_envs) is int
        assert own.share_map is False and own.envs[0].memory is not own.envs[1].memory
        assert shared.share_map is True and shared.config is shared.envs[0].config
        first = shared.envs[0]
        for env in shared.envs[1:]:
            assert env.config is first.config and env.planner is first.planner
            assert env._plan_cache is first._plan_cache
            assert env.memory.wm._S is first.memory.wm._S                     # one copy of the weights
        m = first.memory
        per_map = sum(layer.nbytes() for layer in (m.wm, m.em, m.sm))
        contexts = sum(layer.context.nbytes for layer in (m.wm, m.em, m.sm))
        assert shared.memory_nbytes() == per_map + 2 * contexts
        o = own.envs[0].memory
        assert own.memory_nbytes() == 2 * sum(layer.nbytes() for layer in (o.wm, o.em, o.sm))
        assert shared.render() is None and shared.metadata["render_fps"] == first.metadata["render_fps"] == 10
    finally:
        own.close()
        shared.close()


def test_seeds(venv: DMARMOfficeVectorEnv) -> None:
    assert venv._seeds(None) == [None, None]
    assert venv._seeds(5) == [5, 6] and venv._seeds(np.int64(5)) == [5, 6]
    assert venv._seeds([3, None]) == [3, None] and venv._seeds(np.array([1, 2])) == [1, 2]
    assert venv._seeds((7, 9)) == [7, 9]
    with pytest.raises(ValueError, match=r"seed must have one entry per env \(2\), got 3"):
        venv._seeds([1, 2, 3])
    for bad in (True, "1", 1.5):
        with pytest.raises(TypeError, match="seed must be None, an int or a sequence of ints, got"):
            venv._seeds(bad)
    # robot i gets seed + i: the same first episode as a single env seeded so
    from dmarm_gym.envs.office import DMARMOfficeEnv

    obs, _ = venv.reset(seed=10)
    single = DMARMOfficeEnv(config=CFG)
    one, _ = single.reset(seed=11)
    np.testing.assert_array_equal(obs["laser"][1], one["laser"])
    single.close()


def test_actions_and_reset_options(venv: DMARMOfficeVectorEnv) -> None:
    venv.reset(seed=0)
    assert venv._check_actions([0, 2]) == [0, 2]
    assert venv._check_actions(np.array([[1], [2]])) == [1, 2]                 # (2, 1): reshaped
    assert venv._check_actions(np.array([1, 0], dtype=np.uint8)) == [1, 0]
    for bad in ([0], [0, 1, 2], np.zeros((2, 2), dtype=np.int64)):
        with pytest.raises(ValueError, match=r"actions must have shape \(2,\), got"):
            venv._check_actions(bad)
    with pytest.raises(TypeError, match="actions must be integers, got dtype bool"):
        venv._check_actions(np.array([True, False]))
    with pytest.raises(ValueError, match=r"options\['config'\] \(configure\) is not supported"):
        venv.reset(seed=0, options={"config": {"decision_interval": 3}})
    venv.reset(seed=0, options={"config": None})                             # None: no configure


def test_same_step_autoreset_returns_the_next_episode_and_the_final_info() -> None:
    v = DMARMOfficeVectorEnv(2, config={**CFG, "max_episode_time": 0.4})       # two decisions of 0.2 s
    try:
        v.reset(seed=0)
        _, rewards, terms, truncs, infos = v.step(np.array([0, 1]))
        assert not truncs.any() and not terms.any() and "final_info" not in infos
        assert rewards.shape == (2,) and rewards.dtype == np.float64
        np.testing.assert_allclose(infos["time"], [0.2, 0.2])
        obs, _, terms, truncs, infos = v.step(np.array([0, 1]))
        assert truncs.all() and not terms.any()
        assert infos["_final_info"].all() and infos["_final_obs"].all()
        np.testing.assert_allclose(infos["final_info"]["time"], [0.4, 0.4])
        np.testing.assert_allclose(infos["time"], [0.0, 0.0])                 # already the next episode
        assert (infos["final_info"]["is_success"] == [False, False]).all()
        np.testing.assert_array_equal(obs["mode"], np.zeros((2, 3), np.float32))
    finally:
        v.close()


def test_stacked_infos_equal_gymnasiums_add_info() -> None:
    infos = [{"n": 1, "x": 0.5, "ok": True, "arr": np.array([1.0, 2.0], np.float32), "s": "a", "none": None,
              "d": {"k": 2, "e": {"z": 1.5}}, "i64": np.int64(3)},
             {"n": 2, "x": 1.5, "ok": False, "arr": np.array([3.0, 4.0], np.float32), "s": "b", "none": None,
              "d": {"k": 4, "e": {"z": 2.5}}, "i64": np.int64(5)}]
    out = _stack_infos(infos, 2)
    ref: dict = {}
    base = VectorEnv.__new__(VectorEnv)
    base.num_envs = 2
    for i, info in enumerate(infos):
        ref = VectorEnv._add_info(base, ref, info, i)
    assert out.keys() == ref.keys()

    def same(a, b) -> None:
        if isinstance(a, dict):
            assert a.keys() == b.keys()
            for k in a:
                same(a[k], b[k])
        else:
            np.testing.assert_array_equal(a, b)
            assert a.dtype == b.dtype and a.shape == b.shape
    same(out, ref)
    assert out["n"].dtype == np.int64 and out["x"].dtype == np.float64 and out["ok"].dtype == np.bool_
    assert out["arr"].shape == (2, 2) and out["s"].dtype == object and list(out["s"]) == ["a", "b"]
    assert out["_n"].all() and out["d"]["_k"].all() and out["d"]["e"]["z"].tolist() == [1.5, 2.5]
    assert out["_n"] is not out["_x"]                                       # a mask of its own
    # keys that differ, or a dict beside a non-dict: None (the caller falls back to _add_info)
    assert _stack_infos([{"a": 1}, {"b": 1}], 2) is None
    assert _stack_infos([{"a": 1, "b": 2}, {"b": 2, "a": 1}], 2) is None
    assert _stack_infos([{"d": {"k": 1}}, {"d": 3}], 2) is None
    assert _stack_infos([{"d": {"k": 1}}, {"d": {"j": 1}}], 2) is None


def test_batch_infos_fall_back_to_add_info_when_keys_differ(venv: DMARMOfficeVectorEnv) -> None:
    out = venv._batch_infos([{"a": 1}, {"b": 2.0}])
    assert out["a"].tolist() == [1, 0] and out["_a"].tolist() == [True, False]
    assert out["b"].tolist() == [0.0, 2.0] and out["_b"].tolist() == [False, True]


def test_a_subclass_that_steps_itself_is_not_batched() -> None:
    from dmarm_gym.envs.office import DMARMOfficeEnv

    class Own(DMARMOfficeEnv):
        def _control_step(self, mode, stats):                # noqa: ANN001, ANN202
            return super()._control_step(mode, stats)

    class OwnVector(DMARMVectorEnv):
        env_class = Own

    v = OwnVector(1, config=CFG)
    assert v._batched() is False
    assert DMARMOfficeVectorEnv(1, config=CFG)._batched() is True
    v.close()


def test_worlds_stepped_one_by_one_give_the_batched_steps_and_flat_obs_stack() -> None:
    cfg = {**CFG, "observation": "flat"}
    a = DMARMOfficeVectorEnv(2, config=cfg, batch_world=False, render_mode="rgb_array")
    b = DMARMOfficeVectorEnv(2, config=cfg)
    try:
        oa, _ = a.reset(seed=3)
        ob, _ = b.reset(seed=3)
        assert oa.shape == (2, a.single_observation_space.shape[0]) and oa.dtype == np.float32
        np.testing.assert_array_equal(oa, ob)
        for act in ([2, 0], [1, 2]):
            oa, ra, *_ = a.step(np.array(act))
            ob, rb, *_ = b.step(np.array(act))
            np.testing.assert_array_equal(oa, ob)
            np.testing.assert_array_equal(ra, rb)
        frames = a.render()
        assert isinstance(frames, tuple) and len(frames) == 2
        assert frames[0].ndim == 3 and frames[0].shape[2] == 3 and frames[0].dtype == np.uint8
    finally:
        a.close()
        b.close()
