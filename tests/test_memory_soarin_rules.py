"""SOARIN rule defaults against docs/model.md, and the removal bookkeeping of small layers
(orphaned neighbours, the two-neuron floor), on layers built neuron by neuron."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from dmarm_gym.memory import DMARM
from dmarm_gym.memory.soarin import F32_MIN_ROWS, SOARIN, LayerParams

DOC = Path(__file__).resolve().parents[1] / "docs" / "model.md"


def _rule_fields() -> dict[str, object]:
    """The "New rule fields (SOARIN defaults)" sentence of docs/model.md, parsed."""
    text = DOC.read_text(encoding="utf-8").split("New rule fields (SOARIN defaults):", 1)[1].split("\n\n", 1)[0]
    out: dict[str, object] = {}
    for name, raw in re.findall(r"`(\w+)=([^`]+)`", text):
        out[name] = {"True": True, "False": False}.get(raw, raw.strip('"') if raw.startswith('"') else None)
        if out[name] is None:
            out[name] = int(raw)
    return out


def test_rule_field_defaults_are_the_documented_ones() -> None:
    doc = _rule_fields()
    assert set(doc) == {"context_rule", "context_source", "habituate_inserts", "habituate_first",
                        "edge_rule", "epoch_steps"}
    cfg = DMARM.default_config("soarin")
    for name, value in doc.items():
        assert getattr(LayerParams(), name) == value, name
        for layer in ("working", "episodic", "semantic"):
            assert cfg[layer][name] == value, (layer, name)


def _star(n_leaves: int) -> SOARIN:
    """Neuron 0 in the middle, leaves 1..n connected to it only; 0 idle, the leaves fresh."""
    layer = SOARIN(1, LayerParams(K=0, a_T=0.9, max_age=1000))
    for v in range(n_leaves + 1):
        layer.add_neuron(np.full((1, 1), float(v)))
    for leaf in range(1, n_leaves + 1):
        layer.add_edge(0, leaf)
    layer.clock = 10
    layer.extra("last_win")[:] = 10.0
    layer.extra("last_win")[0] = 0.0
    return layer


def _edges(layer: SOARIN) -> set[tuple[int, int]]:
    return {(a, b) for a, b, _ in layer.edges()}


def test_removal_takes_orphans_but_a_layer_keeps_two_connected_neurons() -> None:
    # 0 - 1, 0 - 2: removing 0 leaves 1 and 2 without edges and only two neurons: the pair is
    # re-connected instead of removed
    layer = _star(2)
    assert layer.prune_idle(max_idle=5) == [0]
    assert sorted(layer.ids.tolist()) == [1, 2] and _edges(layer) == {(1, 2)}
    assert layer.consistency_errors() == []
    # three leaves: the first orphan looked at (the last neighbour, 3) goes while three
    # neurons are left, the next one (2) is re-connected to the other survivor
    layer = _star(3)
    assert layer.prune_idle(max_idle=5) == [0, 3]
    assert sorted(layer.ids.tolist()) == [1, 2] and _edges(layer) == {(1, 2)}
    # a protected orphan is neither removed nor looked at: the others go down to the floor
    layer = _star(3)
    assert layer.prune_idle(max_idle=5, protect=(3,)) == [0, 2]
    assert sorted(layer.ids.tolist()) == [1, 3] and _edges(layer) == {(1, 3)}
    assert layer.consistency_errors() == []


def test_idle_removal_boundaries() -> None:
    # last firing exactly max_idle steps ago is not idle yet; one more step is
    layer = _star(2)
    layer.extra("last_win")[0] = 5.0
    assert layer.prune_idle(max_idle=5) == []
    layer.extra("last_win")[0] = 4.0
    assert layer.prune_idle(max_idle=5) == [0]
    # a two-neuron layer is never pruned; without any limit nothing is checked
    pair = SOARIN(1, LayerParams(K=0, a_T=0.9))
    pair.add_neuron(np.zeros((1, 1)))
    pair.add_neuron(np.ones((1, 1)))
    pair.clock = 100
    assert pair.prune_idle(max_idle=1) == [] and pair.n == 2
    assert _star(2).prune_idle() == []            # params.max_idle None, no probation


# ---------------------------------------------------------------------- value ranges of a layer
def _pair(K: int = 1, edge_rule: str = "bmu") -> SOARIN:
    layer = SOARIN(2, LayerParams(K=K, a_T=0.5, threshold_rule="fixed", edge_rule=edge_rule), capacity=4)
    a = layer.add_neuron(np.full((K + 1, 2), 0.25))
    b = layer.add_neuron(np.full((K + 1, 2), 0.75))
    layer.add_edge(a, b)
    return layer


def _errors_after(corrupt, **kw) -> list[str]:
    layer = _pair(**kw)
    assert layer.consistency_errors() == []
    corrupt(layer)
    return layer.consistency_errors()


def _set(attr: str, value):
    def fn(L):
        setattr(L, attr, value)
    return fn


def _regularity(value: float):
    def fn(L):
        L._r[0] = value
    return fn


def test_threshold_range_ends() -> None:
    for rho in (0.0, 1.0):
        assert _errors_after(_set("rho", rho)) == []
    for rho in (-1e-12, 1.0 + 1e-12):
        assert _errors_after(_set("rho", rho)) == [f"rho (activation threshold) must be in [0, 1], got {rho!r}"]
    assert "rho (activation threshold) must be in [0, 1], got nan" in _errors_after(_set("rho", math.nan))


def test_regularity_range_ends() -> None:
    assert _errors_after(_regularity(0.0)) == []
    assert _errors_after(_regularity(1e300)) == []
    for r in (-1e-12, -1.0, math.inf, math.nan):
        assert "r (regularity) has negative or non-finite values" in _errors_after(_regularity(r)), r


def test_weight_magnitude_and_cached_norms() -> None:
    def big(L):
        L._S[1, 0] = 1e13 * L._scale[0]
        L._S32[1, 0] = L._S[1, 0]
        L._set_norms(np.array([1]))
    errs = _errors_after(big)
    assert any(e.startswith("S (weights/contexts) has non-finite values or magnitudes beyond 1e+12") for e in errs)

    def raw(v):   # the limit is on the raw weight, not on the scaled row (scale 0.60 here)
        def fn(L):
            assert L._scale[0] < 0.9
            L._S[1, 0] = v * L._scale[0]
            L._S32[1, 0] = L._S[1, 0]
            L._set_norms(np.array([1]))
        return fn
    assert not any(e.startswith("S (weights") for e in _errors_after(raw(0.99e12)))
    assert any(e.startswith("S (weights") for e in _errors_after(raw(1.05e12)))

    def stale_inf(L):
        L._sq[0] = math.inf
    assert "cached squared norms are non-finite (weights too large)" in _errors_after(stale_inf)

    def block_inf(L):
        L._bn[1, 1] = math.inf
    assert "cached squared norms are non-finite (weights too large)" in _errors_after(block_inf)


def test_context_shape_and_magnitude() -> None:
    assert _errors_after(_set("context", np.zeros((2, 2)))) == ["context must have shape (1, 2), got (2, 2)"]
    assert _errors_after(_set("context", np.zeros((1, 3)))) == ["context must have shape (1, 2), got (1, 3)"]
    assert _errors_after(_set("context", np.full((1, 2), 1e12))) == []
    for v in (1.0001e12, -1e13):
        assert _errors_after(_set("context", np.full((1, 2), v))) == [
            "context has non-finite values or magnitudes beyond 1e+12"]
    assert _errors_after(_set("context", np.zeros((0, 2))), K=0) == []


def test_negative_edge_ages_under_both_edge_rules() -> None:
    def age(v):
        def fn(L):
            L.adj[0][1] = L.adj[1][0] = v
        return fn
    assert _errors_after(age(0)) == []
    assert "edges: negative edge age" in _errors_after(age(-1))
    # "gwr" edges store the clock of their last reset: a stamp after the clock is negative
    gw = dict(edge_rule="gwr")
    assert _errors_after(lambda L: (setattr(L, "clock", 5), age(5)(L)), **gw) == []
    assert "edges: negative edge age" in _errors_after(lambda L: (setattr(L, "clock", 5), age(6)(L)), **gw)


def test_next_id_and_prev_id() -> None:
    assert _errors_after(_set("next_id", 2)) == []
    assert _errors_after(_set("next_id", 1)) == ["next_id 1 is not above every live id (max 1)"]
    for prev in (-1, 0, 1):
        assert _errors_after(_set("prev_id", prev)) == []
    for prev in (-2, 2):
        assert _errors_after(_set("prev_id", prev)) == [f"prev_id {prev} is neither -1 nor a live neuron"]


# ---------------------------------------------------------------------- edge pruning on a 1-D line
def _line(max_age: int = 2, **kw) -> SOARIN:
    """Neurons 0 at 0.0, 1 at 1.0, 2 at 5.0; edges 0-1 and 0-2 (2 hangs on 0 only)."""
    params = dict(K=0, a_T=0.9, threshold_rule="fixed", gamma_b=0.5, gamma_n=0.1, max_age=max_age) | kw
    layer = SOARIN(1, LayerParams(**params))
    for v in (0.0, 1.0, 5.0):
        layer.add_neuron(np.full((1, 1), v))
    layer.add_edge(0, 1)
    layer.add_edge(0, 2)
    return layer


def test_a_neuron_whose_last_edge_grows_too_old_goes_with_it() -> None:
    layer = _line(max_age=2)
    for _ in range(2):
        assert layer.adapt(layer.match(np.array([0.0])))[2] == []     # 0-2 ages 1, 2
    winner, inserted, removed = layer.adapt(layer.match(np.array([0.0])))   # age 3 > 2
    assert (winner, inserted, removed) == (0, False, [2])
    assert sorted(layer.ids.tolist()) == [0, 1] and layer.edges() == [(0, 1, 0)]
    assert layer.consistency_errors() == []


def test_end_epoch_only_acts_under_the_gwr_edge_rule() -> None:
    layer = _line(max_age=1)
    layer.adj[0][2] = layer.adj[2][0] = 50                     # far beyond max_age
    assert layer.end_epoch() == [] and layer.n == 3 and layer.adj[0][2] == 50
    gwr = _line(max_age=1, edge_rule="gwr")
    gwr.clock = 10                                             # edges stamped at clock 0: age 10
    gwr.add_edge(0, 1)                                         # 0-1 re-stamped now: age 0
    assert gwr.end_epoch(remove_isolated=False) == [] and gwr.n == 3
    assert gwr.edges() == [(0, 1, 0)]
    assert gwr.end_epoch() == [2] and sorted(gwr.ids.tolist()) == [0, 1]


def test_idle_removal_runs_every_64_learning_steps() -> None:
    """docs/model.md: "every 64 learning steps" neurons idle for more than ``max_idle`` go.
    Inputs alternate between neurons 0 and 1; neuron 2 never fires."""
    doc = DOC.read_text(encoding="utf-8")
    assert "Removal by inactivity (`max_idle`): every 64 learning steps" in doc
    layer = _line(max_age=1000, max_idle=5, gamma_n=0.0)   # neuron 2 stays at 5.0, never second
    for t in range(63):
        assert layer.adapt(layer.match(np.array([float(t % 2)])))[2] == []
    assert layer.n == 3 and layer.clock == 63
    assert layer.adapt(layer.match(np.array([1.0])))[2] == [2]
    assert sorted(layer.ids.tolist()) == [0, 1]


@pytest.mark.parametrize(("dim", "K"), [(3, 0), (2, 1)])
def test_the_float32_screen_keeps_the_exact_winners_of_large_near_ties(dim: int, K: int) -> None:
    """300 rows within 1e-3 of one vector of norm ~1000: the float32 dots are off by ~1e-1,
    far more than the distances differ (~1e-6). The screened search (``exact=False``) must
    still return the BMU and second BMU of the exact distances ``||q - S_j||^2``."""
    rng = np.random.default_rng(3)
    layer = SOARIN(dim, LayerParams(K=K, a_T=0.5, threshold_rule="fixed"), capacity=512)
    v = rng.uniform(-1000.0, 1000.0, (K + 1, dim))
    for _ in range(300):
        layer.add_neuron(v + rng.normal(0.0, 1e-3, (K + 1, dim)))
    assert layer.n >= F32_MIN_ROWS
    for _ in range(30):
        layer.context = v[1:] + rng.normal(0.0, 1e-3, (K, dim))
        m = layer.match(v[0] + rng.normal(0.0, 1e-3, dim), exact=False)
        d = ((layer._S[: layer.n] - m.q) ** 2).sum(axis=1)
        order = np.argsort(d, kind="stable")
        assert (m.b, m.s) == (order[0], order[1])
        assert m.T_b == d[order[0]]


def _five(edges: list[tuple[int, int]], idle: tuple[int, ...]) -> SOARIN:
    layer = SOARIN(1, LayerParams(K=0, a_T=0.9, max_age=1000))
    for v in range(5):
        layer.add_neuron(np.full((1, 1), float(v)))
    for a, b in edges:
        layer.add_edge(a, b)
    layer.clock = 10
    layer.extra("last_win")[:] = 10.0
    layer.extra("last_win")[list(idle)] = 0.0
    return layer


def test_every_orphan_of_a_victim_is_looked_at() -> None:
    # removing 1 leaves 0 (still on 4) and 2 (alone): 0 is looked at first and kept, 2 goes
    layer = _five([(1, 2), (1, 0), (3, 4), (0, 4)], idle=(1, 3))
    assert layer.prune_idle(max_idle=5) == [1, 2, 3]
    assert sorted(layer.ids.tolist()) == [0, 4] and layer.edges() == [(0, 4, 0)]


def test_a_victim_already_gone_as_an_orphan_does_not_stop_the_others() -> None:
    # victims 1, 2, 3 (oldest first by row); 2 goes as 1's orphan, then 3 is still removed
    layer = _five([(1, 0), (1, 2), (3, 4), (0, 4)], idle=(1, 2, 3))
    assert layer.prune_idle(max_idle=5) == [1, 2, 3]
    assert sorted(layer.ids.tolist()) == [0, 4] and layer.consistency_errors() == []
