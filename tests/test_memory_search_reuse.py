"""Frozen searches reuse the result of a search for the same scaled query on the unchanged
layer (``SOARIN.match(reuse=True)``, used by ``DMARM.step(learn=False)``): the same results as
searching again, and nothing stale after the layer changes."""

from __future__ import annotations

import numpy as np

from dmarm_gym.memory import _kernels as K
from dmarm_gym.memory.dmarm import DMARM
from dmarm_gym.memory.soarin import SOARIN, LayerParams


def _same(a, b) -> None:
    assert (a.b, a.s) == (b.b, b.s)
    assert np.float64(a.T_b).tobytes() == np.float64(b.T_b).tobytes() and a.a_b == b.a_b
    assert a.q.tobytes() == b.q.tobytes() and a.T.tobytes() == b.T.tobytes()
    assert np.array_equal(a.context, b.context)


def _trained(distance: str = "gamma") -> tuple[SOARIN, np.random.Generator]:
    rng = np.random.default_rng(0)
    layer = SOARIN(6, LayerParams(distance=distance))
    for x in rng.random((300, 6)):
        layer.adapt(layer.match(x))
    return layer, rng


def test_reused_searches_equal_fresh_ones_and_follow_every_change() -> None:
    for distance in ("gamma", "cosine"):
        layer, rng = _trained(distance)
        xs = rng.random((5, 6))
        for exact in (True, False):
            for x in list(xs) + list(xs[::-1]):          # repeats: hits
                _same(layer.match(x, exact, reuse=True), layer.match(x, exact))
        x = xs[0]
        hit = layer.match(x, reuse=True)
        hit.T[:] = -1.0                                   # the caller's copy, not the stored one
        _same(layer.match(x, reuse=True), layer.match(x))
        layer.adapt(layer.match(x))                       # learning moves rows: searched again
        _same(layer.match(x, reuse=True), layer.match(x))
        row = layer.match(x).b
        layer._S[row] *= 0.5                              # a direct change, then its norms
        layer._set_norms(row)
        _same(layer.match(x, reuse=True), layer.match(x))
        layer.remove_neuron(int(layer._ids[row]))
        _same(layer.match(x, reuse=True), layer.match(x))
        layer.context = layer.context + 0.25             # another context: another query
        _same(layer.match(x, reuse=True), layer.match(x))
        assert len(layer._memo) <= 8


def test_memo_keeps_the_last_eight_queries() -> None:
    layer, rng = _trained()
    xs = rng.random((10, 6))
    for x in xs:
        layer.match(x, reuse=True)
    assert len(layer._memo) == 8
    queries = {k[0] for k in layer._memo}
    q = np.empty(layer._blocks * layer.dim)
    for x, kept in zip(xs, [False, False] + [True] * 8, strict=True):
        K.build_query(x, layer.context, layer._scale, q)
        assert (q.tobytes() in queries) is kept


def test_frozen_dmarm_steps_equal_with_and_without_reuse(monkeypatch) -> None:
    rng = np.random.default_rng(5)
    mem = DMARM(input_dim=8, labels=("a", "b"), seed=0)
    walk = np.clip(np.cumsum(rng.normal(0, 0.05, size=(400, 8)), axis=0) + 0.5, 0, 1)
    for i, x in enumerate(walk):
        mem.step(x, label=("a", "b")[i // 100 % 2] if i % 7 == 0 else None, pose=(i * 0.05, 0.0))
    seq = [walk[i] for i in rng.integers(0, 400, 60) for _ in range(5)]   # each input 5 times
    def run() -> list:
        mem.reset_context()
        out = []
        for x in seq:
            r = mem.step(x, learn=False)
            out.append((r.wm_bmu, r.em_bmu, r.sm_bmu, r.wm_activation, r.em_activation, r.sm_activation,
                        r.label, r.confidence, r.label_belief.tobytes(), r.quantisation_error,
                        mem.last_em_distances.tobytes()))
        return out

    searches = []
    search = SOARIN._search
    monkeypatch.setattr(SOARIN, "_search", lambda self, *a: searches.append(self) or search(self, *a))
    fast = run()
    assert mem.wm._memo == {}                                 # working queries do not repeat
    for layer in (mem.em, mem.sm):                            # 300 searches asked, fewer done
        assert 0 < sum(s is layer for s in searches) < 240
    orig = SOARIN.match
    monkeypatch.setattr(SOARIN, "match", lambda self, x, exact=True, reuse=False: orig(self, x, exact))
    assert run() == fast
