"""``memory/batched.py`` on small hand-built maps (no simulator): the argument checks, the views'
own state, and ``frozen_step_batch`` equal to every view's own ``step(x, learn=False)`` for each
branch (default readout, an argmin readout, a readout over all distances, a Gamma semantic
layer, a layer without context, too small layers, one robot, stored locations and none)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from dmarm_gym.memory import DMARM
from dmarm_gym.memory import batched as mb
from dmarm_gym.memory.batched import SharedMapError, frozen_step_batch, shared_views
from dmarm_gym.memory.soarin import F32_MIN_ROWS

LABELS = ("a", "b", "c")
DIM = 5


def _map(readout: str = "working-weight-and-episodic", rows: tuple[int, int, int] = (F32_MIN_ROWS + 6, F32_MIN_ROWS + 3, 9),
         semantic: dict | None = None, working: dict | None = None, labels: tuple[str, ...] = LABELS) -> DMARM:
    """A frozen map with ``rows`` neurons per layer: random weights, chained by edges and
    temporal links, every episodic neuron but every 4th with a stored location, votes spread
    over the labels."""
    cfg: dict = {"readout": readout}
    if semantic:
        cfg["semantic"] = semantic
    if working:
        cfg["working"] = working
    mem = DMARM(DIM, labels, config=cfg, seed=0)
    rng = np.random.default_rng(7)
    for layer, n in zip((mem.wm, mem.em, mem.sm), rows, strict=True):
        prev = -1
        for _ in range(n):
            nid = layer.add_neuron(rng.random((layer.K + 1, DIM)))
            if prev >= 0:
                layer.add_edge(nid, prev)
                layer.link(prev, nid)
            prev = nid
    if labels:
        L = len(labels)
        mem.em.extra("loc")[:] = rng.random((mem.em.n, 2)) * 10.0
        mem.em.extra("loc_n")[:] = 1.0
        mem.em.extra("loc_n")[::4] = 0.0                  # unknown locations
        mem.sm.extra("votes")[np.arange(mem.sm.n), np.arange(mem.sm.n) % L] = 1.0
        mem.em.extra("votes")[::5, 0] = 1.0
        mem.em.extra("votes")[2::5, 1] = 2.0
        mem.wm.extra("votes")[::4, 1] = 1.0
        mem.wm.extra("votes")[1::4, 2] = 3.0
        mem.wm.extra("votes")[1::8, 0] = 1.0                  # a mixed vote row
    return mem


def _same(g, w) -> None:
    assert (g.wm_bmu, g.em_bmu, g.sm_bmu) == (w.wm_bmu, w.em_bmu, w.sm_bmu)
    assert (g.wm_activation, g.em_activation, g.sm_activation) == (w.wm_activation, w.em_activation, w.sm_activation)
    assert (g.wm_inserted, g.em_inserted, g.sm_inserted) == (w.wm_inserted, w.em_inserted, w.sm_inserted)
    assert (g.label, g.confidence, g.quantisation_error) == (w.label, w.confidence, w.quantisation_error)
    np.testing.assert_array_equal(g.label_belief, w.label_belief)
    if w.location is None:
        assert g.location is None
    else:
        np.testing.assert_array_equal(g.location, w.location)
    assert g.removed == w.removed


def _compare(mem: DMARM, n: int = 3, steps: int = 5, seed: int = 1, near: bool = True) -> list:
    """Steps ``n`` batched views and ``n`` single views of ``mem`` on the same inputs; returns
    the batched results (every one checked against its single twin, contexts too)."""
    a, b = shared_views(mem, n), shared_views(mem, n)
    rng = np.random.default_rng(seed)
    rows = mem.wm.n
    out = []
    for t in range(steps):
        # near stored working weights (so winners are clear) or anywhere in [0, 1]
        X = (mem.wm._S[rng.integers(rows, size=n), :DIM] / mem.wm._scale_block[0] + 0.02 * rng.standard_normal((n, DIM))
             if near and t % 2 == 0 else rng.random((n, DIM)))
        got = frozen_step_batch(a, X)
        want = [v.step(X[i], learn=False) for i, v in enumerate(b)]
        assert len(got) == n
        for g, w in zip(got, want, strict=True):
            _same(g, w)
        for va, vb in zip(a, b, strict=True):
            for name in ("wm", "em", "sm"):
                la, lb = getattr(va, name), getattr(vb, name)
                np.testing.assert_array_equal(la.context, lb.context)
                assert la.prev_id == lb.prev_id
        out.append(got)
    assert mem.wm.prev_id == mem.em.prev_id == mem.sm.prev_id == -1   # the base map is untouched
    assert not mem.wm.context.any() and not mem.em.context.any()
    return out


@pytest.mark.parametrize("n", [0, -1, True, 1.5, "2", None])
def test_shared_views_reject_a_bad_count(n) -> None:
    with pytest.raises(ValueError, match="n must be an int >= 1"):
        shared_views(_map(rows=(3, 3, 3)), n)


def test_views_share_the_weights_and_own_fresh_contexts() -> None:
    mem = _map(rows=(4, 4, 4))
    mem.wm.context[:] = 1.0                      # a dirty base context: views start from zero
    mem.em.prev_id = 2
    views = shared_views(mem, np.int64(2))
    assert len(views) == 2 and views[0] is not views[1] and views[0] is not mem
    for v in views:
        for name in ("wm", "em", "sm"):
            layer, base = getattr(v, name), getattr(mem, name)
            assert layer is not base and layer._S is base._S
            assert layer.context.shape == base.context.shape and not layer.context.any()
            assert layer.context is not base.context and layer.prev_id == -1
        assert isinstance(v.wm.distances, mb._FrozenDistances) and isinstance(v.em.distances, mb._FrozenDistances)
        assert not isinstance(v.sm.distances, mb._FrozenDistances)       # cosine: the layer's own
        assert v._belief_cache is None and v._ep_cache is None
    assert views[0].wm.context is not views[1].wm.context
    assert views[0].wm.distances.cache is views[1].wm.distances.cache    # one cache per layer of the map
    assert views[0].wm.distances.cache is not views[0].em.distances.cache
    assert mem.wm.context.all() and mem.em.prev_id == 2                  # the base is not reset
    np.testing.assert_array_equal(views[0].rng.random(3), np.random.default_rng(0).random(3))


def test_frozen_distances_equal_the_layers_and_empty_rows() -> None:
    mem = _map(rows=(12, 10, 4))
    v = shared_views(mem, 1)[0]
    rng = np.random.default_rng(3)
    q = rng.random(mem.em._blocks * DIM)
    for rows in (np.array([3, 1, 7]), np.array([3, 1, 7]), np.arange(10), [0, 9]):
        got = v.em.distances(q, rows)
        d = mem.em._S[np.asarray(rows)] - q
        np.testing.assert_array_equal(got, np.einsum("ij,ij->i", d, d))
    assert v.em.distances(q, np.array([], dtype=np.int64)).shape == (0,)
    # a second array of equal rows is remembered, a different one replaces the gathered rows
    cache = v.em.distances.cache
    r1, r2 = np.array([2, 4]), np.array([2, 4])
    v.em.distances(q, r1)
    v.em.distances(q, r2)
    assert cache["rows"][1] is r1 and any(r is r2 for r in cache["rows"][3])
    v.em.distances(q, np.array([5, 4]))
    np.testing.assert_array_equal(cache["rows"][1], [5, 4])
    np.testing.assert_array_equal(cache["rows"][2], mem.em._S[[5, 4]])


def test_frozen_step_batch_checks_its_arguments() -> None:
    mem = _map()
    a = shared_views(mem, 2)
    assert frozen_step_batch([], np.zeros((0, DIM))) == []
    with pytest.raises(ValueError, match=r"X must have shape \(2, 5\)"):
        frozen_step_batch(a, np.zeros((3, DIM)))
    with pytest.raises(ValueError, match="shape"):
        frozen_step_batch(a, np.zeros((2, DIM + 1)))
    with pytest.raises(ValueError):
        frozen_step_batch(a, np.full((2, DIM), np.nan))
    other = shared_views(_map(), 1)[0]
    with pytest.raises(SharedMapError, match="one unchanged map"):
        frozen_step_batch([a[0], other], np.zeros((2, DIM)))
    for name in ("wm", "em", "sm"):
        views = shared_views(mem, 2)
        layer = copy.copy(getattr(views[1], name))
        layer.n -= 1                                  # same arrays, another size
        setattr(views[1], name, layer)
        with pytest.raises(SharedMapError):
            frozen_step_batch(views, np.zeros((2, DIM)))
        layer.n += 1
        layer._S = layer._S.copy()                    # same size, other arrays
        with pytest.raises(SharedMapError):
            frozen_step_batch(views, np.zeros((2, DIM)))


@pytest.mark.parametrize("readout", ["working-weight-and-episodic", "episodic-nearest", "nearest", "votes",
                                     "working-weight", "working", "layers"])
def test_batched_steps_equal_the_views_own_steps(readout: str) -> None:
    _compare(_map(readout))


def test_locations_known_and_unknown_are_those_of_the_episodic_winner() -> None:
    mem = _map()
    got = [r for step in _compare(mem, n=4, steps=6) for r in step]
    known = [r for r in got if r.location is not None]
    assert known and len(known) < len(got)       # both cases were stepped
    for r in got:
        row = mem.em.row_of(r.em_bmu)
        if mem.em.extra("loc_n")[row] > 0:
            np.testing.assert_array_equal(r.location, mem.em.extra("loc")[row])
        else:
            assert r.location is None


def test_a_gamma_semantic_layer_and_a_context_free_working_layer() -> None:
    _compare(_map(semantic={"distance": "gamma"}))
    _compare(_map(semantic={"distance": "cosine-printed"}))
    _compare(_map("episodic-nearest", working={"K": 0}))


def test_too_small_layers_and_one_robot_take_the_single_steps(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = {"n": 0}
    real = mb._match_all

    def counted(*a, **k):
        calls["n"] += 1
        return real(*a, **k)

    monkeypatch.setattr(mb, "_match_all", counted)
    _compare(_map(rows=(F32_MIN_ROWS - 1, F32_MIN_ROWS + 3, 9)), steps=2)
    _compare(_map(rows=(F32_MIN_ROWS + 3, F32_MIN_ROWS - 1, 9)), steps=2)
    _compare(_map(), n=1, steps=2)
    assert calls["n"] == 0
    _compare(_map(rows=(F32_MIN_ROWS, F32_MIN_ROWS, 9)), steps=1)    # exactly F32_MIN_ROWS: batched
    assert calls["n"] == 2                                           # working and episodic


def test_a_map_without_labels_reads_no_label() -> None:
    mem = _map(labels=())
    for step in _compare(mem, steps=2):
        for r in step:
            assert r.label is None and r.confidence == 0.0


def test_observe_all_contexts_and_ids_match_observe() -> None:
    mem = _map()
    a, b = shared_views(mem, 3), shared_views(mem, 3)
    rng = np.random.default_rng(5)
    X = rng.random((3, DIM))
    ma = [v.wm.match(X[i], exact=False) for i, v in enumerate(a)]
    mb_ = [v.wm.match(X[i], exact=False) for i, v in enumerate(b)]
    ids = mb._observe_all([v.wm for v in a], ma)
    assert ids == [v.wm.observe(m) for v, m in zip(b, mb_, strict=True)]
    for va, vb in zip(a, b, strict=True):
        np.testing.assert_array_equal(va.wm.context, vb.wm.context)
        assert va.wm.prev_id == vb.wm.prev_id
    assert len(set(ids)) > 1 or ids[0] == mem.wm._ids[ma[0].b]


def test_weight_rows_cache_keeps_at_most_16_maps() -> None:
    mb._WEIGHT_ROWS.clear()
    maps = [_map(rows=(4, 4, 3)) for _ in range(17)]
    lab = np.array([0, 2])
    for i, m in enumerate(maps):
        W, W32, sqw = mb._weight_rows(m.wm, lab, ("k", i))
        np.testing.assert_array_equal(W, m.wm._S[lab, :DIM])
        assert W32.dtype == np.float32
        np.testing.assert_allclose(sqw, (W * W).sum(axis=1), rtol=1e-14)
    assert len(mb._WEIGHT_ROWS) == 1           # cleared when the 17th arrived
    W, _, _ = mb._weight_rows(maps[-1].wm, lab, ("k", 16))
    assert W is mb._WEIGHT_ROWS[id(maps[-1].wm._S)][2]          # same key: kept
    W2, _, _ = mb._weight_rows(maps[-1].wm, np.array([1]), ("k", 99))
    np.testing.assert_array_equal(W2, maps[-1].wm._S[[1], :DIM])   # new key: gathered again
    mb._WEIGHT_ROWS.clear()


@pytest.mark.parametrize("E", [0.3, 1.5, 40.0])
def test_screened_argmin_keeps_the_nearest_row_at_the_worst_case_of_the_bound(E: float) -> None:
    # exact squared distances 10 and 10 + E / 10 from q = 0; the screen is off by +E on the
    # nearest row and by -E on the other (|Ta - T| <= E, the contract): the nearest row's
    # screened value is min(Ta) + 2E - E / 10, inside the limit min(Ta) + 2E only just
    S = np.zeros((3, 4))
    S[0, 0] = np.sqrt(10.0)
    S[1, 1] = np.sqrt(10.0 + E / 10)
    S[2, 2] = np.sqrt(10.0 + 6 * E)              # far: left out (its screened value stays)
    q = np.zeros(4)
    exact = (S * S).sum(axis=1)
    Ta = exact + np.array([E, -E, 0.0])
    got = mb._argmin_distances(S, q, Ta, np.arange(3), E)
    assert int(np.argmin(got)) == 0
    np.testing.assert_allclose(got[:2], exact[:2], rtol=1e-15)
    assert got[2] == Ta[2]
    # a near tie (within _TIE_RTOL) between the kept rows: the einsum fallback, same argmin
    S[1, 1] = np.sqrt(10.0) * (1 + 1e-14)
    exact = (S * S).sum(axis=1)
    Ta = exact + np.array([E, -E, 0.0])
    got = mb._argmin_distances(S, q, Ta, np.arange(3), E)
    assert int(np.argmin(got)) == 0 and got[2] == Ta[2]
    np.testing.assert_array_equal(got[:2], np.einsum("ij,ij->i", S[:2], S[:2]))


def test_weight_nearest_hands_back_overflowing_queries_and_still_decides_the_others() -> None:
    from dmarm_gym.memory.soarin import _U32

    W = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    Q = np.array([[1e31, 0.0], [0.9, 0.1], [1e31, 1e31], [0.1, 0.8]])   # rows 0, 2: float32 would overflow
    j = np.full(4, -7, dtype=np.int64)
    ok = np.zeros(4, dtype=np.bool_)
    err = 2.0 * 1.01 * 4 * _U32 / (1.0 - 4 * _U32)
    mb._weight_nearest_all(W, W.astype(np.float32), (W * W).sum(axis=1), Q, err, mb._TIE_RTOL, j, ok)
    assert ok.tolist() == [False, True, False, True]
    assert j[1] == 1 and j[3] == 2


def test_a_weight_tie_away_from_the_first_labelled_row_takes_the_single_readout() -> None:
    # working rows 4 and 8 identical and labelled "c" (row 0, the first labelled row, says "b"):
    # the batched screen hands the tie back, and the single readout's answer (row 4) is used
    mem = _map()
    wm = mem.wm
    wm._S[8] = wm._S[4]
    wm._S32[8] = wm._S32[4]
    wm._set_norms(np.array([8]))
    votes = wm.extra("votes")
    votes[4] = votes[8] = (0.0, 0.0, 5.0)
    assert votes[0].tolist() == [0.0, 1.0, 0.0]
    mem._label_version += 1
    x = wm._S[4, :DIM] / wm._scale_block[0]
    a, b = shared_views(mem, 2), shared_views(mem, 2)
    X = np.stack([x, np.clip(x + 0.3, 0.0, 1.0)])
    for _ in range(2):
        got = frozen_step_batch(a, X)
        want = [v.step(X[i], learn=False) for i, v in enumerate(b)]
        for g, w in zip(got, want, strict=True):
            _same(g, w)
    pw = mb._nearest_by_weight_all(a, "working", np.stack([x * wm._scale_block[0], x * wm._scale_block[0]]))
    np.testing.assert_array_equal(pw, [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])


def test_a_near_tie_followed_by_a_farther_kept_row_is_re_summed_as_soarin_distances() -> None:
    # rows 0 and 1 tie to ~1e-15 relative, row 2 is farther but inside the screen's limit: the
    # kernel must still see the tie (second = row 1, not row 2) and hand the sums to einsum,
    # whose rounding (another summation order than the kernel's) the readouts reproduce
    rng = np.random.default_rng(12)
    hits = 0
    for _ in range(20):
        S = rng.random((3, 64))
        S[1] = S[0]
        S[1, 7] += 1e-13
        q = rng.random(64)
        S[2] = q + 1.2 * (S[0] - q)              # farther from q than row 0, in the same direction
        d = S - q
        exact = np.einsum("ij,ij->i", d, d)
        E = 50.0                                  # every row within the limit
        got = mb._argmin_distances(np.ascontiguousarray(S), q, exact.copy(), np.arange(3), E)
        np.testing.assert_array_equal(got, exact)
        seq = [sum(float(v) * float(v) for v in row) for row in d]
        hits += any(a != b for a, b in zip(seq, exact, strict=True))
    assert hits > 0                               # the two summation orders do differ here


def test_the_batched_weight_screen_gets_a_rigorous_float32_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    # the screen is exact only if its bound is at least 2 gamma_{d+2} = 2 (d+2) u / (1 - (d+2) u)
    # (u = 2**-24; d columns of weights): a smaller one passes every near-tie test we can build
    seen: list[float] = []
    real = mb._weight_nearest_all

    def spy(W, W32, sqw, Q, f32_err, *rest):
        seen.append(f32_err)
        return real(W, W32, sqw, Q, f32_err, *rest)

    monkeypatch.setattr(mb, "_weight_nearest_all", spy)
    _compare(_map(), steps=1)
    u = 2.0 ** -24
    gamma = (DIM + 2) * u / (1.0 - (DIM + 2) * u)
    assert seen and all(2.0 * gamma <= e < 1e-4 for e in seen)
