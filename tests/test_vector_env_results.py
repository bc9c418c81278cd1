"""The vector env's batched step results (``dmarm_gym.envs.vector_observation``): observations
and infos of all robots at once equal those built robot by robot with the single env's
``_observe`` and ``_info`` (``array_results=False``), key order and dtypes included."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from dmarm_gym.envs import vector_observation as vo  # noqa: E402
from dmarm_gym.envs.vector import DMARMOfficeVectorEnv  # noqa: E402


def _same(a, b, where: str = "") -> None:
    """Equal as the vector env's outputs: dict keys in the same order, arrays of equal dtype,
    shape and values (object arrays element by element)."""
    if isinstance(a, (tuple, list)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, where
        if a.dtype == object:
            for x, y in zip(a.tolist(), b.tolist(), strict=True):
                _same(x, y, where)
        else:
            np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert type(a) is type(b) and a == b, where


@pytest.mark.parametrize("cfg", [
    {"learn": True, "observation": "flat", "decision_interval": 1, "max_episode_time": 0.9,
     "goal_source": "plan"},
    {"learn": True, "observation": "dict", "decision_interval": 2, "max_episode_time": 1.6},
    {"learn": False, "observation": "flat", "decision_interval": 3, "max_episode_time": 1.5,
     "use_memory_obs": False},
], ids=["flat-plan", "dict-learn", "flat-no-memory-obs"])
def test_batched_results_equal_the_robot_by_robot_ones(cfg: dict) -> None:
    fast = DMARMOfficeVectorEnv(3, config=cfg)
    slow = DMARMOfficeVectorEnv(3, config=cfg, array_results=False)
    calls = {"obs": 0, "infos": 0}
    real_obs, real_infos = vo.observe_all, vo.infos_all

    def count_obs(*a, **k):  # noqa: ANN002, ANN003, ANN202
        calls["obs"] += 1
        return real_obs(*a, **k)

    def count_infos(*a, **k):  # noqa: ANN002, ANN003, ANN202
        calls["infos"] += 1
        return real_infos(*a, **k)

    vo.observe_all, vo.infos_all = count_obs, count_infos
    try:
        _same(fast.reset(seed=5), slow.reset(seed=5))
        actions = np.random.default_rng(3).integers(0, 3, (12, 3))
        ends = quiet = 0
        for t, a in enumerate(actions):
            got, want = fast.step(a), slow.step(a)
            _same(got, want, f"step {t}")
            ended = int((got[2] | got[3]).sum())
            ends += ended
            quiet += ended == 0
            # the per-robot lists (the SB3 adapter's) agree too
            lf, lw = fast._step(a, lists=True), slow._step(a, lists=True)
            _same(lf[0], lw[0])
            _same(lf[1:4], lw[1:4])
            ends += int((lf[2] | lf[3]).sum())
            for x, y in zip(lf[4], lw[4], strict=True):
                _same(x, y)
            assert lf[5].keys() == lw[5].keys()
            for i in lf[5]:
                _same(lf[5][i][0], lw[5][i][0])
                _same(lf[5][i][1], lw[5][i][1])
        assert ends >= 3                       # every robot's episode ended and was reset
        # every step observed at once; infos as arrays in step() unless an episode ended
        assert calls["obs"] == 24 and calls["infos"] == quiet > 0
    finally:
        vo.observe_all, vo.infos_all = real_obs, real_infos
        fast.close()
        slow.close()


def test_a_nan_entry_raises_as_the_single_env_does() -> None:
    cfg = {"learn": False, "observation": "flat", "decision_interval": 1}
    v = DMARMOfficeVectorEnv(2, config=cfg)
    try:
        v.reset(seed=0)
        w = v.envs[1].world
        w._velocity = (float("nan"), 0.0)
        with pytest.raises(RuntimeError, match=r"observation entries \['speed'\] are NaN") as got:
            vo.observe_all(v.envs)
        with pytest.raises(RuntimeError) as want:
            v.envs[1]._observe()
        assert str(got.value) == str(want.value)
    finally:
        v.close()


def test_observation_layouts_that_differ_are_not_batched() -> None:
    v = DMARMOfficeVectorEnv(2, config={"learn": False})
    try:
        assert vo.observe_batchable(v.envs) and v._observe_batchable(vo)
        v.envs[1]._sector_starts = v.envs[1]._sector_starts + 1
        assert not vo.observe_batchable(v.envs)
        assert not v._observe_batchable(vo)        # the vector env's cached check sees it too
    finally:
        v.close()


def test_people_of_all_worlds_stepped_at_once_equal_each_worlds_own_step() -> None:
    """``step_worlds`` with a ``PeopleBatch`` (the people of all worlds in one compiled call,
    their arrays views of stacked ones) leaves every world as ``World.step`` does: poses,
    people, their timers and goals, random streams; across resets (new people, other counts)
    and a world without people."""
    from dmarm_gym.world import World
    from dmarm_gym.world.batched import LaserBatch, PeopleBatch, step_worlds

    cfgs = [{}, {"people": {"enabled": False}}, {"people": {"count": {"study": 6, "corridor": 1}}}, {}]
    batched = [World("office", seed=s, config=c) for s, c in enumerate(cfgs)]
    ref = [World("office", seed=s, config=c) for s, c in enumerate(cfgs)]
    assert len({w.people.n for w in batched}) >= 3
    rng = np.random.default_rng(4)
    people, laser = PeopleBatch(), LaserBatch()
    new_goals = 0
    for t in range(150):
        if t in (60, 110):      # a reset replaces a world's people (the batch rebinds)
            batched[3].reset(seed=10 + t)
            ref[3].reset(seed=10 + t)
        cmds = [(float(rng.uniform(0.0, 0.5)), float(rng.uniform(-1.0, 1.0))) for _ in batched]
        goals = [w.people.goal.copy() for w in ref]
        infos = step_worlds(batched, cmds, laser, people)
        want = [w.step(v, om) for w, (v, om) in zip(ref, cmds, strict=True)]
        for a, b, ia, ib, g in zip(batched, ref, infos, want, goals, strict=True):
            assert a.pose == b.pose and a.odometry == b.odometry and ia == ib
            np.testing.assert_array_equal(a.people_positions, b.people_positions)
            for name in ("target", "leg_time", "dwell", "goal"):
                np.testing.assert_array_equal(getattr(a.people, name), getattr(b.people, name))
            np.testing.assert_array_equal(a.scan(), b.scan())
            new_goals += int((b.people.goal != g).sum()) if b.people.n else 0
    assert new_goals > 0                          # people reached goals and drew new ones
    assert batched[1].people.n == 0
    assert people._people[3] is batched[3].people     # bound to the world's current people
    with pytest.raises(TypeError, match="v must be a real number"):
        step_worlds(batched, [(0.1, 0.0), ("x", 0.0), (0.1, 0.0), (0.1, 0.0)], laser, people)
    np.testing.assert_array_equal(batched[0].people.leg_time, ref[0].people.leg_time)   # nothing advanced


def test_next_goal_draws_what_generator_choice_draws() -> None:
    """``People._next_goal`` draws ``links[rng.integers(0, len(links))]``: the goals and the
    random stream of ``rng.choice(links)``, which it replaced."""
    import copy

    from dmarm_gym.world import World

    p = World("office", seed=2).people
    ref_rng = copy.deepcopy(p.rng)
    pos = p.start_positions.copy()
    for t in range(300):
        i = t % p.n
        g = p.groups[p.group[i]]
        want = int(ref_rng.choice(g.links[p.goal[i]]))
        p._next_goal(i, pos[i])
        assert p.goal[i] == want
        np.testing.assert_array_equal(p.target[i], g.goals[want])
    assert p.rng.bit_generator.state == ref_rng.bit_generator.state
