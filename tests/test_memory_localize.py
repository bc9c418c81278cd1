"""Location-coherent episodic learning, the sequence filter and data-calibrated thresholds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.memory import DMARM
from dmarm_gym.memory.calibrate import calibrate_thresholds, consecutive_distances
from dmarm_gym.memory.localize import SequenceLocalizer


def corridor(seed: int, n: int = 240, step: float = 0.1, dim: int = 8):
    """A 1-D route whose two ends look distinct and whose long middle looks the same."""
    rng = np.random.default_rng(seed)
    x = np.arange(n) * step
    L = x[-1]
    F = np.full((n, dim), 0.5)
    ends = (x < 3.0) | (x > L - 3.0)
    F[ends, 0] = x[ends] / L
    F[ends, 1] = 1.0 - (x[ends] % 1.0)
    F[ends, 2] = (x[ends] % 0.5) * 2.0
    F += rng.normal(0, 0.01, F.shape)
    poses = np.stack([x, np.zeros(n), np.zeros(n)], axis=1)
    return np.clip(F, 0, 1), poses


def learn(F: np.ndarray, P: np.ndarray, traverses: int = 2, **cfg) -> DMARM:
    mem = DMARM(F.shape[1], config=cfg or None, seed=0)
    for _ in range(traverses):
        mem.reset_context()
        for f, p in zip(F, P, strict=True):
            mem.step(f, pose=tuple(p))
    return mem


def test_location_mismatch_inserts_where_the_bmu_is_stored_far_away() -> None:
    x = np.full(4, 0.5)
    for lm, expect in ((None, False), (1.0, True)):
        mem = DMARM(4, config={"location_mismatch": lm}, seed=0)
        for _ in range(4):
            mem.step(x, pose=(0.0, 0.0))
        r = mem.step(x, pose=(5.0, 0.0))  # same view, another place
        assert r.em_inserted is expect
        if expect:
            np.testing.assert_allclose(r.location, [5.0, 0.0])
        else:
            assert r.location[0] < 2.0  # the paper's EML: a running mean between the places


def test_heading_mismatch_splits_opposite_directions() -> None:
    x = np.full(4, 0.5)
    for hm, expect in ((None, False), (60.0, True)):
        mem = DMARM(4, config={"heading_mismatch": hm}, seed=0)
        for _ in range(4):
            mem.step(x, pose=(0.0, 0.0, 0.0))
        assert mem.step(x, pose=(0.0, 0.0, math.pi)).em_inserted is expect


@pytest.mark.parametrize("key, val", [("location_mismatch", 0.0), ("location_mismatch", "1"),
                                      ("location_mismatch", math.inf), ("heading_mismatch", 180.0),
                                      ("heading_mismatch", True)])
def test_bad_mismatch_config(key: str, val) -> None:
    with pytest.raises(ValueError, match=key):
        DMARM(4, config={key: val})


def run_filter(mem: DMARM, F: np.ndarray, P: np.ndarray, **kw) -> tuple[np.ndarray, np.ndarray]:
    loc = SequenceLocalizer(mem, **kw)
    mem.reset_context()
    est, conf = [], []
    disp = np.r_[0.0, np.hypot(*np.diff(P[:, :2], axis=0).T)]
    for f, d in zip(F, disp, strict=True):
        _, r = loc.step(f, float(d))
        est.append(r.location)
        conf.append(r.confidence)
    return np.array(est), np.array(conf)


def test_filter_localizes_an_aliased_corridor_the_bmu_cannot() -> None:
    F, P = corridor(0)
    mem = learn(F, P, location_mismatch=0.25)
    Ft, Pt = corridor(1)                 # unseen traverse: new noise
    # novelty scale: in a long aliased stretch most neurons look alike, and the default median
    # scale would turn noise-level differences into evidence (docs/model.md)
    est, conf = run_filter(mem, Ft, Pt, scale="novelty", sharpness=1.0)
    ok_f = np.hypot(*(est - Pt[:, :2]).T) <= 0.5
    mem.reset_context()
    bmu = np.array([mem.step(f, learn=False).location for f in Ft])
    ok_b = np.hypot(*(bmu - Pt[:, :2]).T) <= 0.5
    middle = (Pt[:, 0] > 5) & (Pt[:, 0] < Pt[-1, 0] - 5)
    assert ok_f[middle].mean() > ok_b[middle].mean() + 0.3
    assert ok_f.mean() > ok_b.mean()
    assert ((conf >= 0) & (conf <= 1)).all()
    again, conf2 = run_filter(mem, Ft, Pt, scale="novelty", sharpness=1.0)                  # deterministic
    assert np.array_equal(est, again) and np.array_equal(conf, conf2)


def test_filter_api_errors_and_rebuild() -> None:
    F, P = corridor(0, n=60)
    mem = learn(F, P, traverses=1, location_mismatch=0.5)
    loc = SequenceLocalizer(mem)
    with pytest.raises(ValueError, match="T must have shape"):
        loc.update(np.zeros(mem.em.n + 1))
    with pytest.raises(ValueError, match="displacement"):
        loc.update(np.zeros(mem.em.n), displacement=-1.0)
    for kw in ({"jump": 1.0}, {"sharpness": 0}, {"observation": "x"}, {"self_weight": -1},
               {"outlier": 1.0}, {"radius": 0}):
        with pytest.raises(ValueError):
            SequenceLocalizer(mem, **kw)
    loc.update(np.zeros(mem.em.n))
    n0 = mem.em.n
    mem.step(np.full(F.shape[1], 0.99), pose=(100.0, 0.0))   # the map grows: the model follows
    assert mem.em.n > n0
    r = loc.update(np.zeros(mem.em.n))
    assert loc.belief.shape == (mem.em.n,) and r.neuron in mem.em.ids
    empty = SequenceLocalizer(DMARM(3))
    assert empty.update(np.zeros(0)).neuron == -1


def test_calibrated_thresholds_follow_the_stream() -> None:
    rng = np.random.default_rng(0)
    X = np.cumsum(rng.normal(0, 0.05, (200, 6)), axis=0)
    d = consecutive_distances(X)
    cfg = calibrate_thresholds(X, quantiles={"working": 0.5, "episodic": 0.2})
    assert cfg["working"]["a_T"] == pytest.approx(math.exp(-np.quantile(d, 0.5)))
    assert cfg["episodic"]["a_T"] == pytest.approx(math.exp(-np.quantile(d, 0.2)))
    assert cfg["semantic"] == DMARM.default_config()["semantic"]
    # the reset keeps its distance ratio to a_T
    base = DMARM.default_config()["episodic"]
    ratio = math.log(base["a_reset"]) / math.log(base["a_T"])
    assert math.log(cfg["episodic"]["a_reset"]) / math.log(cfg["episodic"]["a_T"]) == pytest.approx(ratio)
    DMARM(6, config=cfg)  # a valid config
    # a higher quantile: looser thresholds, fewer working neurons
    mem0 = DMARM(6, config=calibrate_thresholds(X, quantiles={"working": 0.05, "episodic": 0.05}), seed=0)
    mem1 = DMARM(6, config=calibrate_thresholds(X, quantiles={"working": 0.5, "episodic": 0.5}), seed=0)
    for x in X:
        mem0.step(x)
        mem1.step(x)
    assert mem1.n_neurons["working"] < mem0.n_neurons["working"]
    for bad in ({"working": 0.0}, {"motor": 0.5}, {"episodic": True}):
        with pytest.raises(ValueError):
            calibrate_thresholds(X, quantiles=bad)
    with pytest.raises(ValueError, match="at least 2"):
        calibrate_thresholds(X[:1])


def test_em_observation_reuses_the_step_search_and_survives_learning() -> None:
    F, P = corridor(0, n=80)
    mem = learn(F, P, traverses=1, location_mismatch=0.25)
    loc = SequenceLocalizer(mem, observation="em")
    mem.reset_context()
    r, est = loc.step(F[5])
    assert mem.last_em_distances.shape == (mem.em.n,) and est.neuron in mem.em.ids
    n0 = mem.em.n
    _, est = loc.step(np.full(F.shape[1], 0.97), learn=True, pose=(50.0, 0.0))  # inserts
    assert mem.em.n > n0 and loc.belief.shape == (mem.em.n,)


def run_localizer(mem: DMARM, F: np.ndarray, P: np.ndarray, use_x: bool = True, start: bool = True,
                  episodes: int = 2, **kw):
    """The per-step API as an env would use it: memory step, then ``update(step_result)``; the
    odometry is the true pose in another frame (rotated and shifted)."""
    from dmarm_gym.memory.localize import Localizer

    a = 0.7
    c, s = math.cos(a), math.sin(a)
    odo = np.column_stack([c * P[:, 0] - s * P[:, 1] + 3.0, s * P[:, 0] + c * P[:, 1] - 1.0, P[:, 2] + a])
    loc = Localizer(mem, **kw)
    out = []
    for _ in range(episodes):              # two episodes: reset() must give the same estimates
        loc.reset(pose=P[0] if start else None)
        mem.reset_context()
        ep = []
        for f, o in zip(F, odo, strict=True):
            r = mem.step(f, learn=False)
            ep.append(loc.update(r, x=f if use_x else None, odometry=o))
        out.append(ep)
    return out


@pytest.mark.parametrize("method, kw", [("auto", {}), ("particles", {}),
                                        ("graph", {"graph_options": {"scale": "novelty", "sharpness": 1.0}})])
def test_localizer_api_tracks_the_aliased_corridor_deterministically(method: str, kw: dict) -> None:
    F, P = corridor(0)
    mem = learn(F, P, location_mismatch=0.25)
    Ft, Pt = corridor(1)
    first, second = run_localizer(mem, Ft, Pt, method=method, **kw)
    assert type(first[0]).__name__ == "LocationEstimate"
    assert [e.as_array().tolist() for e in first] == [e.as_array().tolist() for e in second]
    est = np.array([e.as_array() for e in first])
    ok = np.hypot(*(est[:, :2] - Pt[:, :2]).T) <= 0.5
    middle = (Pt[:, 0] > 5) & (Pt[:, 0] < Pt[-1, 0] - 5)
    mem.reset_context()
    bmu = np.array([mem.step(f, learn=False).location for f in Ft])
    ok_b = np.hypot(*(bmu - Pt[:, :2]).T) <= 0.5
    assert ok[middle].mean() > ok_b[middle].mean() + 0.3   # odometry carries it through the middle
    assert ok.mean() > 0.8
    assert all(e.known and 0.0 <= e.confidence <= 1.0 and e.neuron in mem.em.ids for e in first)


def test_graph_localizer_is_the_sequence_filter_with_odometry_distances() -> None:
    F, P = corridor(0)
    mem = learn(F, P, location_mismatch=0.25)
    Ft, Pt = corridor(1)
    first, = run_localizer(mem, Ft, Pt, start=False, episodes=1, method="graph",
                           graph_options={"scale": "novelty", "sharpness": 1.0})
    disp = np.r_[0.0, np.hypot(*np.diff(Pt[:, :2], axis=0).T)]
    mem.reset_context()
    seq = SequenceLocalizer(mem, scale="novelty", sharpness=1.0)
    ref = np.array([seq.step(f, float(d) if i else None)[1].location
                    for i, (f, d) in enumerate(zip(Ft, disp, strict=True))])
    np.testing.assert_allclose(np.array([e.as_array()[:2] for e in first]), ref)


def test_particles_need_the_start_or_the_observations() -> None:
    """Global localization (no start pose) re-finds the robot where the view is distinctive
    again after the aliased middle (where injected look-alikes compete: docs/model.md); a wrong
    start pose is recovered from only when injection is on."""
    from dmarm_gym.memory.localize import ParticleLocalizer

    F, P = corridor(0)
    mem = learn(F, P, location_mismatch=0.25)
    Ft, Pt = corridor(1)
    glob = np.array([e.as_array() for e in run_localizer(mem, Ft, Pt, start=False, episodes=1, method="particles")[0]])
    err = np.hypot(*(glob[:, :2] - Pt[:, :2]).T)
    assert (err[Pt[:, 0] > Pt[-1, 0] - 3.0] <= 0.5).mean() > 0.8
    loc = ParticleLocalizer(mem, particles=500)
    for inject, expect in ((0.0, False), (0.02, True)):
        loc.inject = inject
        loc.reset(pose=(20.0, 0.0, 0.0))          # told the wrong end
        mem.reset_context()
        e = [abs(loc.update(loc.distances(f), p).location[0] - p[0]) for f, p in zip(Ft, Pt, strict=True)]
        assert bool(np.mean(np.array(e[-40:]) <= 0.5) > 0.8) is expect
    for kw in ({"particles": 1}, {"sharpness": 0}, {"inject": 1.0}, {"heading_tolerance": 0}, {"seed": 1.5},
               {"radius": -1}):
        with pytest.raises(ValueError):
            ParticleLocalizer(mem, **kw)
    with pytest.raises(ValueError, match="pose"):
        loc.reset(pose=(1.0,))
    loc.reset()
    with pytest.raises(ValueError, match="odometry"):
        loc.update(loc.distances(Ft[0]), odometry=(1.0, 2.0))


def test_localizer_without_x_uses_the_steps_own_search_and_checks_it() -> None:
    from dmarm_gym.memory.localize import Localizer, LocationEstimate

    F, P = corridor(0, n=80)
    mem = learn(F, P, traverses=1, location_mismatch=0.25)
    with pytest.raises(ValueError, match="method"):
        Localizer(mem, method="kalman")
    loc = Localizer(mem)
    mem.reset_context()
    r0 = mem.step(F[5], learn=False)
    e = loc.update(r0)                               # observation: the step's EML distances
    assert e.known and e.neuron in mem.em.ids and isinstance(e, LocationEstimate)
    r1 = mem.step(F[70], learn=False)
    assert r1.em_bmu != r0.em_bmu                    # r0 is no longer the latest step
    with pytest.raises(ValueError, match="latest step"):
        loc.update(r0)
    with pytest.raises(TypeError, match="StepResult"):
        loc.update({"em_bmu": 1})
    with pytest.raises(ValueError, match="x must be"):
        loc.update(r1, x=np.zeros(F.shape[1] + 1))
    with pytest.raises(ValueError, match="x must be"):
        loc.update(r1, x=np.full(F.shape[1], np.nan))
    for bad in ((1.0,), (0.0, math.nan), "abc"):
        with pytest.raises(ValueError, match="odometry"):
            loc.update(r1, x=F[70], odometry=bad)
    # an empty map cannot say where the robot is
    empty = DMARM(F.shape[1])
    u = Localizer(empty).update(empty.step(F[0], learn=False), x=F[0])
    assert not u.known and u.xy is None and u.confidence == 0.0 and u.neuron == -1
    assert np.isnan(u.as_array()[:2]).all()


def test_motion_noise_is_fitted_from_poses_and_odometry() -> None:
    from dmarm_gym.memory.localize import _increments, motion_noise

    rng = np.random.default_rng(0)
    n = 400
    th = np.cumsum(rng.normal(0.0, 0.1, n))
    P = np.column_stack([np.cumsum(0.5 * np.cos(th)), np.cumsum(0.5 * np.sin(th)), th])
    assert motion_noise(P, P) == {"trans_noise": 0.01, "rot_noise": 0.01, "turn_per_m": 0.01}
    a = _increments(P)
    a[:, :2] *= 1.0 + 0.1 * rng.standard_normal((n - 1, 1))        # 10 % of the distance
    Q = np.zeros_like(P)
    Q[0] = P[0]
    for i, (f, lat, t) in enumerate(a):
        c, s = math.cos(Q[i, 2]), math.sin(Q[i, 2])
        Q[i + 1] = (Q[i, 0] + c * f - s * lat, Q[i, 1] + s * f + c * lat, Q[i, 2] + t)
    fit = motion_noise(P, Q, floor=0.0)
    assert 0.04 < fit["trans_noise"] < 0.12 and fit["rot_noise"] < 1e-6
    with pytest.raises(ValueError, match="n, 3"):
        motion_noise(P[:, :2], Q[:, :2])
    with pytest.raises(ValueError, match="floor"):
        motion_noise(P, Q, floor=-1.0)


def test_particles_weigh_the_view_only_every_min_travel() -> None:
    """Between weighings the estimate moves with the odometry and no distances are needed;
    a weighing step refuses to run without them. ``reset(pose, odometry)`` reaches the
    first step by the odometry increment from the start."""
    from dmarm_gym.memory.localize import ParticleLocalizer

    F, P = corridor(0)
    mem = learn(F, P, location_mismatch=0.25)
    loc = ParticleLocalizer(mem, min_travel=0.95)
    loc.reset(pose=P[0])
    mem.reset_context()
    first = loc.update(loc.distances(F[0]), P[0])
    assert loc.predict(P[1]) is False                 # < 0.95 m since the start: carried along
    e = loc.update(None, P[1])
    np.testing.assert_allclose(e.location, first.location + (P[1, :2] - P[0, :2]), atol=0.05)
    k = next(i for i in range(2, len(P)) if np.hypot(*(P[i, :2] - P[0, :2])) > 0.95)
    for i in range(2, k):
        assert loc.predict(P[i]) is False
        loc.update(None, P[i])
    assert loc.predict(P[k]) is True
    with pytest.raises(ValueError, match="T is required"):
        loc.update(None, P[k])
    assert loc.update(loc.distances(F[k]), P[k]).location is not None
    # the start pose one step back, with its odometry: the first update moves by the increment
    loc2 = ParticleLocalizer(mem)
    loc2.reset(pose=P[0], odometry=P[0])
    e2 = loc2.update(loc2.distances(F[5]), P[5])
    assert np.hypot(*(e2.location - P[5, :2])) < 0.3
