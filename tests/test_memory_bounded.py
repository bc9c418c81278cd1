"""Bounded lifelong learning: capacity cap with eviction, removal by inactivity, replay budget."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dmarm_gym.memory import DMARM
from dmarm_gym.memory.soarin import IDLE_CHECK, SOARIN, LayerParams

LABELS = ("a", "b", "c")


def _check(mem: DMARM, caps: dict[str, int | None]) -> None:
    for name, layer in zip(("working", "episodic", "semantic"), (mem.wm, mem.em, mem.sm), strict=True):
        assert layer.consistency_errors() == [], name
        if caps.get(name) is not None:
            assert layer.n <= caps[name], name
        for a, _ in layer._extras.values():
            assert a.shape[0] == layer.capacity
        last = layer.extra("last_win")
        assert np.all(last <= layer.clock) and np.all(last >= 0)
        assert layer.prev_id == -1 or layer.prev_id in layer._row
    assert mem.em.extra("loc").shape == (mem.em.n, 2)
    assert mem.sm.extra("votes").shape == (mem.sm.n, len(LABELS))
    g = mem.to_networkx()
    assert set(g.nodes) == set(mem.em.ids.tolist())


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(ops=st.lists(st.tuples(st.integers(0, 5), st.integers(0, 10**6)), min_size=1, max_size=80),
       cap=st.one_of(st.none(), st.integers(3, 8)), idle=st.one_of(st.none(), st.integers(1, 40)),
       budget=st.one_of(st.none(), st.integers(1, 4)), probation=st.one_of(st.none(), st.integers(1, 40)),
       eviction=st.sampled_from(["lru", "irregular-first"]))
def test_structures_stay_consistent_through_evictions_and_idle_removal(ops, cap, idle, budget,
                                                                      probation, eviction) -> None:
    layer = {"a_T": 0.95, "max_age": 4, "max_neurons": cap, "max_idle": idle, "probation_idle": probation,
             "eviction": eviction}
    cfg = {"working": dict(layer), "episodic": dict(layer), "semantic": dict(layer), "replay_budget": budget}
    mem = DMARM(3, labels=LABELS, config=cfg, seed=0)
    caps = dict.fromkeys(("working", "episodic", "semantic"), cap)
    for op, v in ops:
        rng = np.random.default_rng(v)
        if op <= 2:
            locs = dict(zip(mem.em.ids.tolist(), mem.em.extra("loc").tolist(), strict=True))
            votes = dict(zip(mem.sm.ids.tolist(), mem.sm.extra("votes").tolist(), strict=True))
            r = mem.step(rng.random(3), label=LABELS[v % 3] if op == 1 else None,
                         pose=rng.random(2) if op != 2 else None)
            assert r.em_bmu in mem.em._row and r.wm_bmu in mem.wm._row and r.sm_bmu in mem.sm._row
            # evictions move rows: every other survivor keeps its own stored location and votes
            for nid, xy in zip(mem.em.ids.tolist(), mem.em.extra("loc").tolist(), strict=True):
                if nid != r.em_bmu and nid in locs:
                    assert xy == locs[nid]
            for nid, row in zip(mem.sm.ids.tolist(), mem.sm.extra("votes").tolist(), strict=True):
                if nid != r.sm_bmu and nid in votes:
                    assert row == votes[nid]
        elif op == 3:
            mem.step(rng.random(3), learn=False)
        elif op == 4:
            n = mem.replay()
            if budget is not None:
                assert n <= budget
        else:
            layer_ = (mem.wm, mem.em, mem.sm)[v % 3]
            layer_.prune_idle(max_idle=v % 7 + 1)
        _check(mem, caps)


def _layer(cap: int | None = None, idle: int | None = None) -> SOARIN:
    return SOARIN(2, LayerParams(K=0, a_T=0.999, max_age=1000, max_neurons=cap, max_idle=idle))


def _points(k: int) -> np.ndarray:
    """``k`` well-separated 2-D inputs (every one novel to a layer with a_T .999)."""
    return np.stack([np.linspace(0.0, 1.0, k), np.linspace(1.0, 0.0, k) ** 2], axis=1)


def test_cap_evicts_the_least_recently_fired_neuron_and_never_the_bmu_or_second() -> None:
    layer = _layer(cap=5)
    P = _points(12)
    for x in P[:5]:
        layer.step(x)
    assert layer.n == 5
    # re-fire neurons 0..3 (ids in insertion order): id 4 is now the least recently fired
    for x in P[:4]:
        w, _, ins = layer.step(x)
        assert not ins
    last = dict(zip(layer.ids.tolist(), layer.extra("last_win").tolist(), strict=True))
    oldest = min(last, key=last.get)
    m = layer.match(P[11])
    b_id, s_id = layer.id_of(m.b), layer.id_of(m.s)
    winner, inserted, removed = layer.adapt(m)
    assert inserted and layer.n <= 5
    assert b_id not in removed and s_id not in removed
    expected = oldest if oldest not in (b_id, s_id) else None
    if expected is not None:
        assert removed[0] == expected
    assert winner in layer._row and layer.consistency_errors() == []


def test_irregular_first_eviction_spares_regular_neurons() -> None:
    P = _points(12)
    for rule in ("lru", "irregular-first"):
        layer = SOARIN(2, LayerParams(K=0, a_T=0.999, max_age=1000, max_neurons=6, eviction=rule))
        for x in P[:6]:
            layer.step(x)
        first = layer.id_of(layer.match(P[0]).b)
        for _ in range(30):  # the first neuron becomes regular ...
            layer.step(P[0])
        for x in P[1:6]:  # ... and is then the least recently fired one
            layer.step(x)
        r = dict(zip(layer.ids.tolist(), layer.regularity.tolist(), strict=True))
        assert r[first] < layer.params.r_T
        m = layer.match(P[11])
        protect = {layer.id_of(m.b), layer.id_of(m.s)}
        assert first not in protect
        _, inserted, removed = layer.adapt(m)
        assert inserted and layer.n <= 6 and layer.consistency_errors() == []
        if rule == "lru":
            assert removed[0] == first
        else:
            assert first in layer._row and r[removed[0]] >= layer.params.r_T


def test_cap_keeps_a_long_stream_bounded() -> None:
    layer = _layer(cap=20)
    rng = np.random.default_rng(0)
    for x in rng.random((2000, 2)):
        layer.step(x)
        assert layer.n <= 20
    assert layer.consistency_errors() == []
    assert layer.next_id > 100  # it did keep inserting (and evicting)


def test_idle_neurons_are_removed_and_recently_fired_ones_kept() -> None:
    layer = _layer(idle=200)
    P = _points(6)
    for x in P:
        layer.step(x)
    early = set(layer.ids.tolist())
    recent: list[int] = []
    for _ in range(200):  # only the ends of the line are seen now
        recent += [layer.step(P[0])[0], layer.step(P[-1])[0]]
    alive = set(layer.ids.tolist())
    assert set(recent[-20:]) <= alive
    assert early - alive  # idle ones went
    last = layer.extra("last_win")
    stale = set(layer.ids[layer.clock - last > 200 + IDLE_CHECK].tolist())
    # only the second BMU of the latest step may be older (the step just connected it)
    assert stale <= {layer.id_of(layer.match(P[-1]).s)}
    assert layer.consistency_errors() == []


def test_probation_removes_idle_irregular_neurons_and_keeps_idle_regular_ones() -> None:
    layer = SOARIN(2, LayerParams(K=0, a_T=0.999, max_age=1000, probation_idle=100))
    P = _points(8)
    for x in P:
        layer.step(x)
    for _ in range(30):  # P[2] and its neighbours become regular (r < r_T); the rest fire once
        layer.step(P[2])
    r = dict(zip(layer.ids.tolist(), layer.regularity.tolist(), strict=True))
    regular = {k for k, v in r.items() if v < layer.params.r_T}
    irregular = set(r) - regular
    assert regular and irregular
    for _ in range(300):  # now only the two ends fire: everything else idles
        layer.step(P[0])
        layer.step(P[-1])
    alive = set(layer.ids.tolist())
    # irregular neurons idle for the probation time went; regular ones (idle as long) stayed
    gone_irregular = {k for k in irregular if k not in alive}
    assert gone_irregular
    assert regular <= alive
    assert all(layer._r[layer.row_of(k)] < layer.params.r_T or layer.clock - layer.extra("last_win")[
        layer.row_of(k)] <= 100 + IDLE_CHECK or k in {layer.id_of(layer.match(P[-1]).s)} for k in alive)
    assert layer.consistency_errors() == []
    # without the rule, the same stream removes nothing
    plain = _layer()
    for x in P:
        plain.step(x)
    for _ in range(30):
        plain.step(P[2])
    for _ in range(300):
        plain.step(P[0])
        plain.step(P[-1])
    assert plain.n >= 8


def test_unbounded_defaults_keep_every_neuron() -> None:
    layer = _layer()
    P = _points(6)
    for x in P:
        layer.step(x)
    for _ in range(400):
        layer.step(P[0])
    assert layer.n >= 6


def test_replay_budget_bounds_sequences_and_starts_from_recent_neurons() -> None:
    rng = np.random.default_rng(1)
    X = rng.random((600, 4))
    mem = DMARM(4, seed=0, config={"replay_budget": 10})
    for x in X[:300]:
        mem.step(x)
    assert mem.em.n > 10
    assert mem.replay() <= 10
    fired_before = mem.em.extra("fired").copy()
    assert not fired_before.any()  # reset by the replay
    # a second rest with nothing new: falls back to all neurons, still within the budget
    assert 0 < mem.replay() <= 10
    full = DMARM(4, seed=0)
    for x in X[:300]:
        full.step(x)
    assert full.replay() > 10  # without a budget: one sequence per episodic neuron (those with links)


def test_replay_does_not_count_as_firing() -> None:
    mem = DMARM(4, seed=0, config={"replay_budget": 50})
    for x in np.random.default_rng(2).random((200, 4)):
        mem.step(x)
    before = [(layer.clock, layer.extra("last_win").copy()) for layer in (mem.em, mem.sm)]
    mem.replay()
    for layer, (clock, last) in zip((mem.em, mem.sm), before, strict=True):
        assert layer.clock == clock
        assert np.array_equal(layer.extra("last_win")[: last.shape[0]], last)


def test_bounded_memory_continues_identically_after_save_load(tmp_path) -> None:
    cfg = {"working": {"max_neurons": 30, "max_idle": 150}, "episodic": {"max_neurons": 20, "max_idle": 150},
           "semantic": {"max_neurons": 10}, "replay_budget": 5}
    rng = np.random.default_rng(3)
    X = rng.random((700, 4))
    mem = DMARM(4, labels=LABELS, seed=0, config=cfg)
    for i, x in enumerate(X[:400]):
        mem.step(x, label=LABELS[i % 3] if i % 10 == 0 else None, pose=(i * 0.01, 0.0))
    mem.replay()
    mem.save(tmp_path / "m.npz")
    other = DMARM.load(tmp_path / "m.npz")
    for a in (mem, other):
        for x in X[400:]:
            a.step(x, pose=(0.0, 0.0))
        a.replay()
    for la, lb in zip((mem.wm, mem.em, mem.sm), (other.wm, other.em, other.sm), strict=True):
        assert la.clock == lb.clock and la.ids.tolist() == lb.ids.tolist()
        assert np.array_equal(la._S[: la.n], lb._S[: lb.n])
        assert np.array_equal(la.extra("last_win"), lb.extra("last_win"))


def test_bad_bound_parameters_raise_naming_them() -> None:
    with pytest.raises(ValueError, match="max_neurons"):
        LayerParams(max_neurons=2)
    with pytest.raises(ValueError, match="max_idle"):
        LayerParams(max_idle=0)
    with pytest.raises(ValueError, match="max_neurons"):
        LayerParams(max_neurons=True)
    with pytest.raises(ValueError, match="probation_idle"):
        LayerParams(probation_idle=0)
    with pytest.raises(ValueError, match="probation_idle"):
        LayerParams(probation_idle=2.5)
    with pytest.raises(ValueError, match="eviction"):
        LayerParams(eviction="random")
    with pytest.raises(ValueError, match="replay_budget"):
        DMARM(4, config={"replay_budget": 0})


def test_gamma_gwr_defaults_stay_unbounded() -> None:
    cfg = DMARM.default_config("gamma-gwr")
    assert cfg["replay_budget"] is None
    for name in ("working", "episodic", "semantic"):
        assert cfg[name]["max_neurons"] is None and cfg[name]["max_idle"] is None
