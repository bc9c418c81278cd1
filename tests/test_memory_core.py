"""DM-ARM and SOARIN behaviours pinned with hand-computed values on tiny, explicit streams.

Every memory here uses an explicit config (K = 0 contexts, fixed thresholds, no habituation
rule, plain Gamma distance), so the expected numbers follow from eqs. 5-11 and 18-19 by hand
and do not depend on the package's tuned defaults.
"""

from __future__ import annotations

import json
import math
import re
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dmarm_gym.memory import DMARM, SOARIN, LayerParams

LABELS = ("A", "B")


def _layer_cfg(**kw) -> dict:
    base = dict(K=0, threshold_rule="fixed", use_regularity=False, distance="gamma", a_T=0.9,
                gamma_b=0.5, gamma_n=0.1, psi=1.0, max_age=50, tau_b=0.3, tau_n=0.1, kappa=1.05)
    base.update(kw)
    return base


def _mem(mode: str = "always", sm: dict | None = None, wm: dict | None = None,
         em: dict | None = None, **cfg) -> DMARM:
    config = {"working": _layer_cfg(**(wm or {})), "episodic": _layer_cfg(**(em or {})),
              "semantic": _layer_cfg(**(sm or {})), "label_insertion": mode, **cfg}
    return DMARM(1, labels=LABELS, config=config, seed=0)


def _x(v: float) -> np.ndarray:
    return np.array([v])


def _votes(mem: DMARM) -> dict[int, list[float]]:
    v = mem.sm.extra("votes")
    return {int(i): [round(float(a), 10) for a in v[mem.sm.row_of(i)]] for i in mem.sm.ids}


# ---------------------------------------------------------------- semantic labelled learning
def test_a_repeated_correctly_labelled_input_creates_two_semantic_neurons_only() -> None:
    mem = _mem()
    inserted = [mem.step(_x(0.3), label="A").sm_inserted for _ in range(20)]
    # the first two inputs become neurons (initialisation); the input then matches exactly
    # (a = 1) and its label is right: nothing is novel, nothing is wrong
    assert inserted == [True, True] + [False] * 18
    assert mem.n_neurons == {"working": 2, "episodic": 2, "semantic": 2}
    # votes: each labelled step decays the winner's row by 0.1 (floored at 0), then adds 1 to
    # the label; neuron 0 (the first row wins ties) won the 18 steps after initialisation
    assert _votes(mem) == {0: [1.0 + 18 * 0.9, 0.0], 1: [1.0, 0.0]}
    assert mem.n_steps == 20


@pytest.mark.parametrize(("first", "wrong"), [("B", "A"), ("A", "B")])
def test_a_wrong_label_inserts_a_semantic_neuron_whatever_its_index(first: str, wrong: str) -> None:
    mem = _mem("always")
    for _ in range(3):
        assert mem.step(_x(0.3), label=first).label in (None, first)
    assert mem.sm.n == 2
    r = mem.step(_x(0.3), label=wrong)
    assert r.sm_inserted and mem.sm.n == 3
    assert r.label == first          # predicted before learning
    li = LABELS.index(wrong)
    assert _votes(mem)[r.sm_bmu] == [1.0 if i == li else 0.0 for i in range(2)]
    # the old neurons keep their votes: 0 has 1 + 0.9 (init + step 3), 1 has 1
    fi = LABELS.index(first)
    assert _votes(mem)[0][fi] == pytest.approx(1.9) and _votes(mem)[1][fi] == 1.0


@pytest.mark.parametrize(("mode", "inserts"), [("always", True), ("mismatch", True), ("and", False)])
def test_wrong_label_on_a_familiar_input_per_label_insertion_mode(mode: str, inserts: bool) -> None:
    mem = _mem(mode)
    for _ in range(3):
        mem.step(_x(0.3), label="B")
    r = mem.step(_x(0.3), label="A")          # label index 0 against a "B" neuron
    assert r.sm_inserted is inserts
    assert mem.sm.n == (3 if inserts else 2)
    if not inserts:                           # "and": the BMU just relearns: decay, then +1
        assert _votes(mem)[0] == [1.0, pytest.approx(1.8)]


def test_mismatch_mode_still_needs_habituation_when_the_rule_is_on() -> None:
    mem = _mem("mismatch", sm={"use_regularity": True, "r_T": 0.1})
    for _ in range(3):
        mem.step(_x(0.3), label="B")
    # regularity of the BMU is 0.5 after one update (1 + 0.5 (1.05 * 0 - 1)): not < r_T
    assert not mem.step(_x(0.3), label="A").sm_inserted


@pytest.mark.parametrize(("label", "mode", "inserts"), [
    (None, "and", True), ("A", "and", False), ("B", "and", True),
    (None, "always", True), ("A", "always", False), ("B", "always", True),
    ("A", "mismatch", False), ("B", "mismatch", True),
])
def test_novel_semantic_input_inserts_unless_its_label_is_already_right(label, mode, inserts) -> None:
    mem = _mem(mode, sm={"a_T": 0.99})
    mem.step(_x(0.0), label="A")
    mem.step(_x(0.0), label="A")
    r = mem.step(_x(1.0), label=label)
    # WML inserts 0.5 (0.5 * (1 + 0)), EML inserts 0.25, the SML sees 0.25: T = 0.0625,
    # a = exp(-T) = 0.939 < 0.99, so the input is novel for the semantic layer
    assert (r.wm_inserted, r.em_inserted) == (True, True)
    assert mem.wm.weight(mem.wm.row_of(r.wm_bmu))[0] == pytest.approx(0.5)
    assert mem.em.weight(mem.em.row_of(r.em_bmu))[0] == pytest.approx(0.25)
    assert r.sm_activation == pytest.approx(math.exp(-0.0625))
    assert r.sm_inserted is inserts
    if inserts:
        assert mem.sm.weight(mem.sm.row_of(r.sm_bmu))[0] == pytest.approx(0.125)


@pytest.mark.parametrize(("label", "rate"), [("A", 0.2), (None, 1.0), ("B", 1.0)])
def test_psi_scales_learning_only_for_correctly_labelled_inputs(label: str | None, rate: float) -> None:
    mem = _mem("and", sm={"psi": 0.2})
    mem.step(_x(0.0), label="A")
    mem.step(_x(0.0), label="A")
    r = mem.step(_x(0.05), label=label)
    assert not (r.wm_inserted or r.em_inserted or r.sm_inserted)
    # WML BMU (row 0, r = 1): 0 + 0.5 * 0.05; EML: 0.5 * 0.025; SML: gamma * rate * 0.0125
    assert mem.wm.weight(0)[0] == pytest.approx(0.025)
    assert mem.wm.weight(1)[0] == pytest.approx(0.1 * 0.05)       # neighbour: gamma_n
    assert mem.em.weight(0)[0] == pytest.approx(0.0125)
    assert mem.sm.weight(0)[0] == pytest.approx(0.5 * rate * 0.0125)
    assert mem.sm.weight(1)[0] == pytest.approx(0.1 * rate * 0.0125)
    assert r.quantisation_error == pytest.approx(0.05 - 0.0125)


def test_label_belief_and_confidence_follow_the_nearest_labelled_neuron() -> None:
    mem = _mem()
    for _ in range(3):
        mem.step(_x(0.3), label="B")
    r = mem.step(_x(0.3))
    np.testing.assert_allclose(r.label_belief, [0.0, 1.0])
    assert (r.label, r.confidence) == ("B", 1.0)
    mem.step(_x(0.3), label="A")   # inserts neuron 2, voting A
    mem.forget_labels([0, 1])
    assert _votes(mem) == {0: [0.0, 0.0], 1: [0.0, 0.0], 2: [1.0, 0.0]}
    mem.forget_labels([])
    assert _votes(mem)[2] == [1.0, 0.0]


# ---------------------------------------------------------------- temporal links and replay
def _alternating(steps: int, **cfg) -> DMARM:
    mem = _mem(**cfg)
    for t in range(steps):
        mem.step(_x(float(t % 2)), pose=(float(t % 2), 0.0))
    return mem


def test_temporal_link_counts_and_the_map_export() -> None:
    mem = _alternating(5)          # a b a b a: episodic ids 0 (a) and 1 (b)
    assert mem.em.n == 2
    assert sorted(mem.em.temporal_links()) == [(0, 1, 2), (1, 0, 2)]
    assert mem.em.next_of(0) == 1 and mem.em.next_of(1) == 0
    g = mem.to_networkx()
    e = g.edges[0, 1]
    assert (e["kind"], e["count"]) == ("both", 4)
    assert e["weight"] == pytest.approx(1.0)    # stored locations (0, 0) and (1, 0)
    assert g.nodes[0]["pos"] == (0.0, 0.0) and g.nodes[1]["pos"] == (1.0, 0.0)
    mem.em.link(0, 1)
    assert dict(mem.em.t_out[0]) == {1: 3}


def test_stored_location_is_a_running_mean_capped_at_location_cap() -> None:
    mem = _mem(location_cap=2)
    mem.step(_x(0.0), pose=(0.0, 0.0))
    mem.step(_x(1.0), pose=(1.0, 0.0))
    r = mem.step(_x(0.0), pose=(2.0, 4.0))            # count 2: mean of (0, 0) and (2, 4)
    np.testing.assert_allclose(r.location, [1.0, 2.0])  # the BMU's location after the update
    np.testing.assert_allclose(mem.em.extra("loc")[0], [1.0, 2.0])
    mem.step(_x(0.0), pose=(3.0, 2.0))                # capped at 2: moves half way
    np.testing.assert_allclose(mem.em.extra("loc")[0], [2.0, 2.0])
    assert mem.em.extra("loc_n")[0] == 2.0


def test_replay_follows_links_through_neuron_id_0() -> None:
    mem = _alternating(5, replay_length=4)
    assert mem.replay_sequence(1) == [1, 0, 1, 0]
    assert mem.replay_sequence(0, length=3) == [0, 1, 0]
    assert mem.replay_sequence(1, length=1) == [1]
    assert mem.replay(sweeps=2) == 4     # two sequences per sweep, both longer than 1
    assert mem.replay(sweeps=0) == 0
    assert mem.wm.prev_id == mem.em.prev_id == mem.sm.prev_id == -1   # contexts cleared


def test_replay_sequence_ends_at_a_neuron_without_successor() -> None:
    mem = _mem(replay_length=5)
    for v in (0.0, 1.0):
        mem.step(_x(v))
    assert mem.replay_sequence(0) == [0, 1]   # 1 has no outgoing link
    assert mem.replay_sequence(1) == [1]
    assert mem.replay(sweeps=1) == 1


# ---------------------------------------------------------------- SOARIN internals
def _two_neuron_layer(K: int = 1, temporal: bool = True) -> SOARIN:
    layer = SOARIN(2, LayerParams(K=K, a_T=0.0, threshold_rule="fixed"), capacity=4, temporal=temporal)
    a = layer.add_neuron(np.arange(2 * (K + 1), dtype=float).reshape(K + 1, 2) / 10)
    b = layer.add_neuron(np.ones((K + 1, 2)))
    layer.add_edge(a, b)
    layer.link(a, b)
    return layer


def test_contexts_and_weights_are_the_raw_vectors() -> None:
    layer = _two_neuron_layer(K=2)
    assert layer.contexts.shape == (2, 2, 2)
    np.testing.assert_allclose(layer.contexts[0], [[0.2, 0.3], [0.4, 0.5]])
    np.testing.assert_allclose(layer.contexts[1], np.ones((2, 2)))
    np.testing.assert_allclose(layer.weights, [[0.0, 0.1], [1.0, 1.0]])
    assert SOARIN(3, LayerParams(K=0)).contexts.shape == (0, 0, 3)


def test_nbytes_counts_the_arrays_and_grows_with_links_and_extras() -> None:
    layer = _two_neuron_layer(K=1)
    cap, width = 4, 2 * 2
    # per row: S (float64) and its float32 mirror, 2 block norms, row norm, regularity, id
    per_row = width * (8 + 4) + 2 * 8 + 8 + 8 + 8
    per_row += sum(a[0].nbytes for a, _ in layer._extras.values())   # extras the layer keeps itself
    base = layer.nbytes()
    assert cap * per_row < base < cap * per_row + 4000
    layer.register_extra("loc", (2,))
    assert layer.nbytes() - base == cap * 2 * 8
    before = layer.nbytes()
    layer._grow()                        # doubles every array, leaves the containers alone
    assert layer.nbytes() - before == cap * (per_row + 2 * 8)
    before = layer.nbytes()
    layer.link(1, 0)                     # a new dict for neuron 1's successors, one more int
    assert layer.nbytes() - before >= sys.getsizeof({}) + 28
    before = layer.nbytes()
    layer.add_edge(0, 1, age=3)          # no new container or key
    assert layer.nbytes() == before


def test_link_ignores_missing_or_negative_ids() -> None:
    layer = _two_neuron_layer()
    layer.link(-1, 0)
    layer.link(0, 7)
    layer.link(7, 0)
    assert layer.temporal_links() == [(0, 1, 1)]
    layer.link(1, 0)
    assert layer.t_in[0] == {1} and layer.t_in[1] == {0}


def _corruptions():
    def dup_ids(L):
        L._ids[1] = L._ids[0]

    def ids_beyond_n(L):
        L._ids[L.n] = 9

    def row_map(L):
        L._row[0] = 1

    def edge_keys(L):
        L.adj[9] = {}

    def asym_edge(L):
        L.adj[0][1] = 5

    def dangling_link(L):
        L.t_out[0][9] = 1

    def zero_count(L):
        L.t_out[0][1] = 0

    def reverse_index(L):
        L.t_in.setdefault(0, set()).add(1)

    def nan_weight(L):
        L._S[0, 0] = np.nan

    def nan_extra(L):
        L.register_extra("e")
        L._extras["e"][0][0] = np.nan

    def mirror(L):
        L._S32[0, 0] += 1.0

    def stale(L):
        L._bn[0, 0] += 1.0

    def isolated(L):
        L.remove_edge(0, 1)

    def nan_rho(L):
        L.rho = math.nan

    def nan_context(L):
        L.context = np.full_like(L.context, np.inf)

    return [
        (dup_ids, "not unique"), (ids_beyond_n, "rows beyond n"), (row_map, "id -> row map"),
        (edge_keys, "edge table keys"), (asym_edge, "edge 0-1 is dangling, asymmetric"),
        (dangling_link, "temporal link 0->9"), (zero_count, "temporal link 0->1"),
        (reverse_index, "reverse temporal index 1->0"), (nan_weight, "non-finite weights"),
        (nan_extra, "non-finite values in extra 'e'"), (mirror, "float32 search mirror"),
        (stale, "cached norms are stale"), (isolated, "isolated neuron"),
        (nan_rho, r"non-finite threshold|rho \(threshold\) or context is non-finite"),
        (nan_context, r"non-finite threshold or context|rho \(threshold\) or context is non-finite"),
    ]


@pytest.mark.parametrize(("corrupt", "message"), _corruptions(), ids=lambda v: getattr(v, "__name__", ""))
def test_consistency_errors_name_each_corruption(corrupt, message: str) -> None:
    layer = _two_neuron_layer(K=1)
    assert layer.consistency_errors() == []
    corrupt(layer)
    errors = layer.consistency_errors()
    assert any(message in e or re.search(message, e) for e in errors), errors


def test_negative_live_id_is_reported() -> None:
    layer = _two_neuron_layer()
    layer._ids[0] = -1
    assert any("not unique and non-negative" in e for e in layer.consistency_errors())


@pytest.mark.parametrize("margin", [-0.1, 1.0, 1.5, math.nan, math.inf])
def test_margin_outside_0_1_is_rejected(margin: float) -> None:
    with pytest.raises(ValueError, match="margin must be in"):
        LayerParams(margin=margin)


def test_margin_edges_are_accepted_and_the_margin_delays_r2_insertion() -> None:
    assert LayerParams(margin=0.0).margin == 0.0
    assert LayerParams(margin=0.999).margin == 0.999

    def inserts(margin: float) -> bool:
        layer = SOARIN(1, LayerParams(K=0, a_T=0.9, threshold_rule="r2", margin=margin))
        a = layer.add_neuron(np.array([[0.0]]))
        b = layer.add_neuron(np.array([[1.0]]))
        layer.add_edge(a, b)
        layer._r[0] = 0.5
        # a_b = exp(-0.2**2) = 0.9608 < rho = 0.99 is a candidate; R2 inserts only if
        # a_b < 0.5 a_b + 0.5 rho - margin, i.e. margin < (0.99 - 0.9608) / 2 = 0.0146
        layer.rho = 0.99
        _, ins, _ = layer.adapt(layer.match(np.array([0.2])))
        return ins

    assert inserts(0.0) and inserts(0.014)
    assert not inserts(0.015)


def test_reset_value_uses_a_reset_only_under_r1() -> None:
    assert LayerParams(a_T=0.99, threshold_rule="r1", a_reset=0.9).reset_value == 0.9
    assert LayerParams(a_T=0.99, threshold_rule="r1").reset_value == 0.99
    assert LayerParams(a_T=0.99, threshold_rule="r2", a_reset=0.9).reset_value == 0.99
    assert LayerParams(a_T=0.99, threshold_rule="fixed", a_reset=0.9).reset_value == 0.99


# ---------------------------------------------------------------- map file checks
@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> tuple[Path, dict[str, np.ndarray]]:
    mem = _alternating(5)
    mem.step(_x(0.5), label="A")
    path = tmp_path_factory.mktemp("map") / "m.npz"
    mem.save(path)
    with np.load(path) as z:
        return path, {k: z[k] for k in z.files}


def _write(tmp_path: Path, arrays: dict[str, np.ndarray]) -> Path:
    p = tmp_path / "bad.npz"
    np.savez(p, **arrays)
    return p


def _edit_header(arrays: dict, fn) -> dict:
    h = json.loads(str(arrays["header"]))
    fn(h)
    return {**arrays, "header": np.array(json.dumps(h))}


def test_the_crafted_map_loads_unchanged(saved, tmp_path: Path) -> None:
    path, arrays = saved
    m = DMARM.load(_write(tmp_path, dict(arrays)))
    assert m.n_neurons == DMARM.load(path).n_neurons
    assert sorted(m.em.temporal_links()) == sorted(DMARM.load(path).em.temporal_links())


def _bad_cases():
    def edges_shape(a):
        a["episodic__edges"] = a["episodic__edges"][:, :2].copy()

    def tlinks_shape(a):
        a["episodic__tlinks"] = a["episodic__tlinks"].reshape(-1)[:6].reshape(2, 3, 1).copy()

    def tlinks_cols(a):
        a["episodic__tlinks"] = np.zeros((2, 4), dtype=np.int64)

    def duplicate_ids(a):
        ids = a["episodic__ids"].copy()
        ids[1] = ids[0]
        a["episodic__ids"] = ids

    def negative_id(a):
        ids = a["episodic__ids"].copy()
        ids[0] = -1
        a["episodic__ids"] = ids

    def id_at_next_id(a):
        h = json.loads(str(a["header"]))
        ids = a["episodic__ids"].copy()
        ids[-1] = h["layers"]["episodic"]["next_id"]
        a["episodic__ids"] = ids

    def edge_to_missing(a):
        e = a["episodic__edges"].copy()
        e[0, 1] = 999
        a["episodic__edges"] = e

    def edge_from_missing(a):
        e = a["episodic__edges"].copy()
        e[0, 0] = 999
        a["episodic__edges"] = e

    def link_to_missing(a):
        t = a["episodic__tlinks"].copy()
        t[0, 1] = 999
        a["episodic__tlinks"] = t

    def link_from_missing(a):
        t = a["episodic__tlinks"].copy()
        t[0, 0] = 999
        a["episodic__tlinks"] = t

    def link_count_zero(a):
        t = a["episodic__tlinks"].copy()
        t[0, 2] = 0
        a["episodic__tlinks"] = t

    def adj_order(a):
        a.update(_edit_header(a, lambda h: h["layers"]["episodic"]["adj_order"].pop()))

    def nan_weights(a):
        s = a["semantic__S"].copy()
        s[0, 0] = np.nan
        a["semantic__S"] = s

    def inf_context(a):
        c = a["working__context"].copy()
        a["working__context"] = np.full((1, 1), np.inf) if c.size else c
        if not c.size:
            a["working__r"] = np.full_like(a["working__r"], np.inf)

    return [
        (edges_shape, r"edges.*\(m, 3\)"), (tlinks_shape, r"tlinks.*\(m, 3\)"),
        (tlinks_cols, r"tlinks.*\(m, 3\)"),
        (duplicate_ids, r"(invalid|duplicate) neuron ids"), (negative_id, r"invalid neuron ids|next_id"),
        (id_at_next_id, r"invalid neuron ids|next_id"), (edge_to_missing, r"edge.*missing neuron"),
        (edge_from_missing, r"edge.*missing neuron"), (link_to_missing, r"temporal link.*missing neuron"),
        (link_from_missing, r"temporal link.*missing neuron"), (link_count_zero, r"temporal link"),
        (adj_order, r"edge table does not match"), (nan_weights, r"semantic.S: non-finite"),
        (inf_context, r"working.(context|r): non-finite"),
    ]


@pytest.mark.parametrize(("corrupt", "message"), _bad_cases(), ids=lambda v: getattr(v, "__name__", ""))
def test_each_map_file_check_rejects_a_crafted_file(saved, tmp_path: Path, corrupt, message: str) -> None:
    _, arrays = saved
    bad = dict(arrays)
    corrupt(bad)
    with pytest.raises(ValueError, match=message):
        DMARM.load(_write(tmp_path, bad))


# ---------------------------------------------------------------- SOARIN rules at their edges
def _pair(K: int = 0, **kw) -> SOARIN:
    """Neurons 0 at 0.0 and 1 at 1.0 (1-D), connected; explicit parameters."""
    base = dict(K=K, a_T=0.9, threshold_rule="fixed", gamma_b=0.5, gamma_n=0.1, max_age=3)
    base.update(kw)
    layer = SOARIN(1, LayerParams(**base))
    a = layer.add_neuron(np.zeros((K + 1, 1)))
    b = layer.add_neuron(np.ones((K + 1, 1)))
    layer.add_edge(a, b)
    return layer


def _match(layer: SOARIN, x: float, a_b: float | None = None):
    m = layer.match(np.array([x]))
    if a_b is not None:
        m = replace(m, a_b=a_b)
    return m


def test_novelty_is_strictly_below_the_threshold() -> None:
    layer = _pair()
    layer.rho = 0.75
    _, ins, _ = layer.adapt(_match(layer, 0.3, a_b=0.75))
    assert not ins
    _, ins, _ = layer.adapt(_match(layer, 0.3, a_b=0.7499))
    assert ins and layer.n == 3


def test_r2_insertion_is_strict_at_the_margin_boundary() -> None:
    # a_b < (1 - r) a_b + r rho - margin with r = 0.5, rho = 0.75, a_b = 0.5: 0.5 < 0.625 - m
    def inserts(margin: float) -> bool:
        layer = _pair(threshold_rule="r2", margin=margin)
        layer._r[0] = 0.5
        layer.rho = 0.75
        return layer.adapt(_match(layer, 0.3, a_b=0.5))[1]

    assert inserts(0.0) and inserts(0.1249)
    assert not inserts(0.125)


def test_habituation_rule_needs_regularity_strictly_below_r_T() -> None:
    for r_b, expect in ((0.25, False), (0.2499, True)):
        layer = _pair(use_regularity=True, r_T=0.25)
        layer._r[0] = r_b
        assert layer.adapt(_match(layer, 0.3, a_b=0.1))[1] is expect


def test_outside_conditions_on_insertion() -> None:
    layer = _pair()
    assert not layer.adapt(_match(layer, 0.3, a_b=0.1), allow_insert=False)[1]
    layer = _pair()
    assert layer.adapt(_match(layer, 0.3, a_b=1.0), force_novel=True)[1]
    layer = _pair(use_regularity=True, r_T=0.1)
    assert not layer.adapt(_match(layer, 0.3, a_b=1.0), force_novel=True)[1]   # r = 1
    layer = _pair(use_regularity=True, r_T=0.1)
    assert layer.adapt(_match(layer, 0.3, a_b=1.0), force_insert=True, allow_insert=False)[1]


def test_rate_scales_both_learning_rates_and_the_threshold_rules() -> None:
    layer = _pair()
    _, ins, _ = layer.adapt(_match(layer, 0.2), rate=0.5)     # a = exp(-0.04) > 0.9: update
    assert not ins
    assert layer.weight(0)[0] == pytest.approx(0.5 * 0.5 * 0.2)
    assert layer.weight(1)[0] == pytest.approx(1.0 + 0.5 * 0.1 * (0.2 - 1.0))
    # eq. 9 readings after an update with a_b = 0.5 and r_b = 0.5, rho = 0.8:
    for rule, expect in (("fixed", 0.8), ("literal", 0.825), ("r1", 0.825), ("r2", 0.8)):
        layer = _pair(threshold_rule=rule, a_T=0.9)
        layer._r[0] = 0.5
        layer.rho = 0.8
        layer.adapt(_match(layer, 0.3, a_b=0.85))   # not novel under every rule
        assert layer.rho == pytest.approx(expect)        # (1 - r) a_b + r rho = 0.825
    layer = _pair(threshold_rule="r1", a_T=0.7)
    layer._r[0] = 0.5
    layer.rho = 0.8
    layer.adapt(_match(layer, 0.3, a_b=0.85))
    assert layer.rho == 0.7                          # R1 caps at a_T; "literal" does not
    layer = _pair(threshold_rule="literal", a_T=0.7)
    layer._r[0] = 0.5
    layer.rho = 0.8
    layer.adapt(_match(layer, 0.3, a_b=0.85))
    assert layer.rho == pytest.approx(0.825)


def test_edges_age_and_are_removed_only_beyond_max_age() -> None:
    layer = _pair(max_age=2)
    c = layer.add_neuron(np.array([[5.0]]))
    layer.add_edge(0, c)
    layer.add_edge(c, 1)
    for age in (1, 2):
        layer.adapt(_match(layer, 0.0))             # BMU 0, second 1: 0-1 refreshed, 0-c ages
        assert layer.adj[0][c] == layer.adj[c][0] == age
    layer.adapt(_match(layer, 0.0))
    assert c not in layer.adj[0] and layer.n == 3    # c keeps its edge to 1
    assert layer.adj[0] == {1: 0}
    assert layer.edges() == [(0, 1, 0), (1, 2, 0)]


def test_soarin_construction_and_small_helpers() -> None:
    with pytest.raises(TypeError, match="params must be LayerParams"):
        SOARIN(2, {"K": 1})                          # type: ignore[arg-type]
    for dim in (0, True, 1.5):
        with pytest.raises(ValueError, match="dim must be a positive integer"):
            SOARIN(dim)                              # type: ignore[arg-type]
    assert SOARIN(1, capacity=0).capacity == 2
    assert SOARIN(1).temporal is False and SOARIN(1, temporal=True).temporal is True
    layer = _pair()
    assert layer.id_of(-1) == -1 and layer.id_of(1) == 1
    with pytest.raises(KeyError):
        layer.row_of(5)
    with pytest.raises(ValueError, match="vectors must be finite"):
        layer.add_neuron(np.array([[np.nan]]))
    layer.add_edge(0, 0)
    assert 0 not in layer.adj[0]
    layer.remove_edge(0, 1)
    layer.remove_edge(0, 1)                          # absent: no error
    assert layer.edges() == []
    assert SOARIN(1).observe(SOARIN(1).match(np.array([0.0]))) == -1
    w, a, ins = _pair().step(np.array([0.0]), learn=False)
    assert (w, a, ins) == (0, 1.0, False)
    layer = _pair()
    layer.rho = 0.1
    layer.reset_threshold()
    assert layer.rho == 0.9
    layer.context = np.ones((0, 1))
    layer.prev_id = 1
    layer.reset_context()
    assert layer.prev_id == -1 and layer.context.shape == (0, 1)


def test_next_of_picks_the_most_frequent_successor_and_the_smallest_id_on_ties() -> None:
    layer = SOARIN(1, LayerParams(K=0), temporal=True)
    for v in range(4):
        layer.add_neuron(np.array([[float(v)]]))
    layer.link(0, 3)
    layer.link(0, 2)
    assert layer.next_of(0) == 2
    layer.link(0, 3)
    assert layer.next_of(0) == 3
    assert layer.next_of(1) == -1
    removed = layer.remove_neuron(3, cascade=False)
    assert removed == [3] and layer.next_of(0) == 2 and 3 not in layer.t_in


@pytest.mark.parametrize(("kw", "exc", "match"), [
    ({"K": True}, ValueError, "K must be"), ({"beta": True}, TypeError, "beta must be a number"),
    ({"a_T": 1.01}, ValueError, "a_T must be in"), ({"psi": -0.01}, ValueError, "psi must be in"),
    ({"r_T": math.inf}, ValueError, "r_T must be in"), ({"tau_n": 2.0}, ValueError, "tau_n must be in"),
    ({"a_reset": 1.01}, ValueError, "a_reset must be"), ({"a_reset": -0.01}, ValueError, "a_reset must be"),
    ({"kappa": math.inf}, ValueError, "kappa must be > 1"), ({"kappa": math.nan}, ValueError, "kappa"),
    ({"max_age": True}, ValueError, "max_age must be"), ({"max_age": 2.0}, ValueError, "max_age must be"),
    ({"distance": "euclid"}, ValueError, "distance must be one of"),
    ({"K": 1, "alphas": (1.0, math.nan)}, ValueError, "alphas must be finite"),
    ({"K": 1, "alphas": (1.0, 0.0)}, ValueError, "alphas must be finite and > 0"),
    ({"K": 1, "alphas": (1.0, 1.0, 1.0)}, ValueError, "alphas must have K\\+1=2"),
])
def test_each_layer_parameter_check(kw: dict, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        LayerParams(**kw)


def test_layer_parameter_edges_that_are_accepted() -> None:
    for name in ("beta", "a_T", "r_T", "gamma_b", "gamma_n", "tau_b", "tau_n", "psi"):
        for v in (0.0, 1.0, 0, 1):
            assert getattr(LayerParams(**{name: v}), name) == v
    assert LayerParams(a_reset=0.0).a_reset == 0.0 and LayerParams(a_reset=1.0).a_reset == 1.0
    assert LayerParams(K=0, max_age=1, kappa=1.0001).K == 0
    p = LayerParams(K=1, alphas=[2, 1])
    assert p.alphas == (2.0, 1.0) and isinstance(p.alphas[0], float)
    np.testing.assert_allclose(p.alpha, [2.0, 1.0])
    np.testing.assert_allclose(LayerParams(K=0).alpha, [1.0])
    assert p.to_dict()["alphas"] == [2.0, 1.0] and LayerParams().to_dict()["alphas"] is None
    with pytest.raises(TypeError, match="must be a dict"):
        LayerParams.from_dict([("K", 1)])            # type: ignore[arg-type]
    g = LayerParams.gamma_gwr(a_T=0.5, psi=0.5)     # the preset's own rules are h13's to define
    assert (g.a_T, g.psi) == (0.5, 0.5)


def test_removal_moves_the_last_row_with_everything_it_carries() -> None:
    layer = SOARIN(1, LayerParams(K=1, a_T=0.0), temporal=True)
    layer.register_extra("e", (), -1.0)
    for v in (1.0, 2.0, 3.0):
        nid = layer.add_neuron(np.array([[v], [10 * v]]))
        layer.extra("e")[layer.row_of(nid)] = 100 * v
    layer._r[:3] = [0.9, 0.8, 0.7]
    layer.add_edge(0, 1)
    layer.add_edge(1, 2)
    layer.link(2, 1)
    layer.prev_id = 0
    assert layer.remove_neuron(0) == [0]
    assert layer.ids.tolist() == [2, 1] and layer.row_of(2) == 0
    np.testing.assert_allclose(layer.vectors(0), [[3.0], [30.0]])
    np.testing.assert_allclose(layer.regularity, [0.7, 0.8])
    np.testing.assert_allclose(layer.extra("e"), [300.0, 200.0])
    assert layer._ids[2] == -1 and layer.prev_id == -1
    assert layer.temporal_links() == [(2, 1, 1)]
    assert layer.consistency_errors() == []
    nid = layer.add_neuron(np.zeros((2, 1)))
    assert nid == 3 and layer.extra("e")[layer.row_of(nid)] == -1.0     # a new row gets the fill
    assert layer.remove_neuron(1) == [1, 2]          # 2 lost its only edge; 3 is no neighbour
    assert layer.ids.tolist() == [3] and layer.temporal_links() == []


# ---------------------------------------------------------------- DMARM configuration and API checks
@pytest.mark.parametrize(("config", "exc", "match"), [
    ({"belief_k": 0}, ValueError, r"config\['belief_k'\] must be an integer >= 1"),
    ({"belief_k": True}, ValueError, "belief_k"), ({"belief_k": 1.5}, ValueError, "belief_k"),
    ({"location_cap": 0}, ValueError, r"config\['location_cap'\] must be an integer >= 1"),
    ({"location_cap": True}, ValueError, "location_cap"), ({"location_cap": 2.0}, ValueError, "location_cap"),
    ({"replay_length": 0}, ValueError, r"config\['replay_length'\] must be None or an integer >= 1"),
    ({"replay_length": True}, ValueError, "replay_length"), ({"replay_length": 2.5}, ValueError, "replay_length"),
    ({"label_insertion": "sometimes"}, ValueError, r"config\['label_insertion'\] must be one of"),
    ({"rest_pruning": 1}, TypeError, r"config\['rest_pruning'\] must be a bool"),
    ({"capacity": 1}, ValueError, r"config\['capacity'\] must be an integer >= 2"),
    ({"capacity": True}, ValueError, "capacity"), ({"capacity": 8.0}, ValueError, "capacity"),
    ({"working": [("K", 1)]}, TypeError, r"config\['working'\] must be a dict"),
    ({"semantic": {"psi": 2.0}}, ValueError, "psi must be in"),
])
def test_each_dmarm_config_check(config: dict, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        DMARM(2, config=config)


def test_dmarm_config_edges_and_constructor_checks() -> None:
    m = DMARM(2, config={"belief_k": 1, "location_cap": 1, "replay_length": 1, "capacity": 2,
                         "rest_pruning": np.bool_(True), "label_insertion": "and"})
    assert m.config["replay_length"] == 1 and m.wm.capacity == 2
    assert DMARM(2, config={"replay_length": None}).config["replay_length"] is None
    assert m.config["working"] == DMARM.default_config()["working"]   # untouched layers: defaults
    with pytest.raises(TypeError, match="config must be a dict"):
        DMARM(2, config=[("belief_k", 1)])                  # type: ignore[arg-type]
    for dim in (0, True, 2.0):
        with pytest.raises(ValueError, match="input_dim must be a positive integer"):
            DMARM(dim)                                      # type: ignore[arg-type]
    with pytest.raises(TypeError, match="not a single string"):
        DMARM(2, labels="ab")
    with pytest.raises(ValueError, match="variant must be one of"):
        DMARM.default_config("gwr")
    assert DMARM.default_config() is not DMARM.default_config()
    assert DMARM(2, labels=["a", "b"]).labels == ("a", "b")


def test_replay_length_defaults_to_k_sm_plus_k_em_plus_one() -> None:
    cfg = {"working": _layer_cfg(K=1), "episodic": _layer_cfg(K=2), "semantic": _layer_cfg(K=1)}
    mem = DMARM(1, config=cfg)
    for t in range(6):
        mem.step(_x(float(t % 2)))
    assert len(mem.replay_sequence(0)) == 1 + 2 + 1
    assert len(mem.replay_sequence(0, length=2)) == 2


def test_poses_in_every_accepted_form_and_the_rejected_ones() -> None:
    mem = _mem()
    for pose in ((1, 2), [1.0, 2.0, 0.5], np.array([1.0, 2.0]), np.array([1.0, 2.0, 3.0]), (np.float32(1), 2)):
        assert mem._check_pose(pose) == (1.0, 2.0)
    for pose in ((1.0, 2.0, 3.0, 4.0), np.zeros((2, 2)), np.zeros(1)):
        with pytest.raises(ValueError, match=r"pose must be \(x, y\) or \(x, y, theta\)"):
            mem._check_pose(pose)
    assert mem._check_pose(None) is None


def test_frozen_steps_on_an_empty_memory_report_nothing() -> None:
    mem = _mem()
    r = mem.step(_x(0.2), learn=False)
    assert (r.wm_bmu, r.em_bmu, r.sm_bmu) == (-1, -1, -1)
    assert r.quantisation_error == math.inf and r.label is None and r.location is None
    assert (r.wm_inserted, r.em_inserted, r.sm_inserted) == (False, False, False)
    np.testing.assert_array_equal(r.label_belief, [0.0, 0.0])
    assert mem.n_steps == 0 and mem.n_neurons == {"working": 0, "episodic": 0, "semantic": 0}


def test_predict_score_and_partial_fit_on_two_labelled_places() -> None:
    mem = _mem()
    X = np.array([[0.0], [1.0], [0.0], [1.0]])
    assert mem.partial_fit(X, labels=["A", "B", "A", "B"], poses=[(0, 0), (1, 0), (0, 0), (1, 0)]) is mem
    assert mem.n_steps == 4
    contexts = [(layer.context.copy(), layer.prev_id) for layer in (mem.wm, mem.em, mem.sm)]
    assert mem.predict(np.array([[0.0], [1.0], [0.0]])) == ["A", "B", "A"]
    assert [(layer.context.tolist(), layer.prev_id) for layer in (mem.wm, mem.em, mem.sm)] == \
        [(c.tolist(), p) for c, p in contexts]
    assert mem.score(np.array([[0.0], [1.0]]), ["A", "B"]) == 1.0
    assert mem.score(np.array([[0.0], [1.0]]), ["B", "B"]) == 0.5
    assert mem.score(np.array([[1.0], [0.0]]), ["A", "B"]) == 0.0      # predicted B, A
    assert mem.score(np.zeros((0, 1)), []) == 0.0
    with pytest.raises(ValueError, match="score needs a label for every sample"):
        mem.score(X[:2], ["A", None])
    with pytest.raises(ValueError, match="labels has 1 entries for 2 samples"):
        mem.score(X[:2], ["A"])
    with pytest.raises(ValueError, match="unknown label"):
        mem.score(X[:2], ["A", "C"])
    with pytest.raises(ValueError, match="poses has 1 entries for 4 samples"):
        mem.partial_fit(X, poses=[(0, 0)])
    with pytest.raises(ValueError, match="unknown label"):
        mem.partial_fit(X, labels=["A", "B", "A", "C"])
    assert mem.n_steps == 4                          # nothing learned from the rejected calls
    with pytest.raises(TypeError, match="X must be a 2-D array of floats"):
        mem.predict([["a"]])
    with pytest.raises(ValueError, match="X must be finite"):
        mem.predict(np.array([[np.nan]]))
    with pytest.raises(ValueError, match="is not a live semantic neuron id"):
        mem.forget_labels([0, 42])
    assert _votes(mem)[0][0] > 0                     # validated before clearing any
    with pytest.raises(ValueError, match="start 9 is not a live episodic neuron id"):
        mem.replay_sequence(9)
    for bad in (True, 1.0, -1):
        with pytest.raises(ValueError, match="sweeps must be an integer >= 0"):
            mem.replay(bad)                          # type: ignore[arg-type]


def test_copy_is_deep() -> None:
    mem = _alternating(5)
    dup = mem.copy()
    dup.step(_x(0.5), label="A")
    assert mem.n_steps == 5 and dup.n_steps == 6
    assert mem.sm.n != dup.sm.n or not np.array_equal(mem.sm.weights, dup.sm.weights)


def test_save_load_keeps_every_header_field(tmp_path: Path) -> None:
    mem = _alternating(5, replay_length=3)
    mem.rng.random()                                  # advance the replay generator
    mem.save(tmp_path / "m.npz")
    back = DMARM.load(tmp_path / "m.npz")
    assert (back.input_dim, back.labels, back.variant, back.n_steps) == (1, LABELS, "soarin", 5)
    assert back.config == mem.config
    assert back.rng.random() == mem.rng.random()
    for a, b in zip((mem.wm, mem.em, mem.sm), (back.wm, back.em, back.sm), strict=True):
        assert (a.next_id, a.rho, a.prev_id) == (b.next_id, b.rho, b.prev_id)
        assert a.adj == b.adj and a.temporal_links() == b.temporal_links()
        np.testing.assert_array_equal(a.weights, b.weights)
        np.testing.assert_array_equal(a.regularity, b.regularity)
        assert b.consistency_errors() == []
    np.testing.assert_array_equal(back.em.extra("loc"), mem.em.extra("loc"))


def test_check_dim_names_non_array_inputs() -> None:
    mem = _mem()
    for bad in (None, b"ab", "ab"):
        with pytest.raises(TypeError, match="x must be"):
            mem.step(bad)                            # type: ignore[arg-type]
    assert mem.n_steps == 0


def _doc_value(text: str):
    text = text.strip()
    if text in ("None", "True", "False"):
        return {"None": None, "True": True, "False": False}[text]
    if re.fullmatch(r"\d{1,3}(,\d{3})+", text):         # 10,000
        text = text.replace(",", "")
    try:
        return int(text) if text.isdigit() else float(text)
    except ValueError:
        return text


def test_soarin_defaults_are_the_ones_documented_in_model_md() -> None:
    """docs/model.md's parameter table is the reference for the published defaults."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "model.md").read_text(encoding="utf-8")
    section = doc.split('## Parameters and defaults (`DMARM.default_config("soarin")`)', 1)[1]
    section = section.split("\n## ", 1)[0]
    cfg = DMARM.default_config("soarin")
    rows = 0
    for line in section.splitlines():
        m = re.match(r"\| `([\w`, ]+)` \|[^|]*\|([^|]*)\|([^|]*)\|([^|]*)\|$", line)
        if not m:
            continue
        names = [n.strip(" `") for n in m.group(1).split(",")]
        for layer, cell in zip(("working", "episodic", "semantic"), m.groups()[1:], strict=True):
            values = [_doc_value(v) for v in cell.split(", ")] if len(names) > 1 else [_doc_value(cell)]
            for name, value in zip(names, values, strict=True):
                assert cfg[layer][name] == value, (layer, name)
                rows += 1
    assert rows >= 3 * 16
    top = re.findall(r"`(\w+) = ([^`(]+)`", section.split("Top level:", 1)[1].split("\n\n", 1)[0])
    assert len(top) >= 6
    for name, value in top:
        assert cfg[name] == _doc_value(value.strip().strip('"')), name


def test_frozen_steps_on_a_learned_memory_recognise_without_learning() -> None:
    mem = _alternating(4)
    for _ in range(3):
        mem.step(_x(0.0), label="A")
    snapshot = (mem.n_neurons, mem.n_steps, mem.wm.weights.copy(), mem.em.temporal_links(), _votes(mem))
    r = mem.step(_x(1.0), label="B", pose=(5.0, 5.0), learn=False)
    assert (r.wm_inserted, r.em_inserted, r.sm_inserted) == (False, False, False)
    assert (r.wm_bmu, r.em_bmu) == (1, 1) and r.removed == {}
    np.testing.assert_allclose(r.location, [1.0, 0.0])          # stored, not the given pose
    assert r.quantisation_error == pytest.approx(abs(1.0 - mem.em.weight(mem.em.row_of(1))[0]))
    after = (mem.n_neurons, mem.n_steps, mem.wm.weights, mem.em.temporal_links(), _votes(mem))
    assert after[0] == snapshot[0] and after[1] == snapshot[1] and after[3:] == snapshot[3:]
    np.testing.assert_array_equal(after[2], snapshot[2])
    assert mem.em.prev_id == 1                                   # the context still advances


def test_a_new_episodic_neuron_without_pose_inherits_its_bmus_location() -> None:
    mem = _mem()
    mem.step(_x(0.0), pose=(3.0, 4.0))
    mem.step(_x(0.1), pose=(5.0, 6.0))
    r = mem.step(_x(1.0))                            # novel in every layer, no pose
    assert r.em_inserted
    np.testing.assert_allclose(r.location, [5.0, 6.0])          # BMU: the neuron at 0.1
    assert mem.em.extra("loc_n")[mem.em.row_of(r.em_bmu)] == 1.0
    r2 = mem.step(_x(0.0))                           # an update without pose keeps the location
    np.testing.assert_allclose(r2.location, [3.0, 4.0])
    assert mem.em.extra("loc_n")[0] == 1.0
    bare = _mem()
    bare.step(_x(0.0))
    bare.step(_x(0.1))
    assert bare.step(_x(1.0)).location is None       # nothing to inherit


def test_map_export_nodes_carry_label_confidence_region_and_skip_self_links() -> None:
    mem = _alternating(4)
    mem.step(_x(0.0), label="A")
    mem.em.link(0, 0)                                # a self link is not an edge of the map
    g = mem.to_networkx()
    assert sorted(g.nodes) == [0, 1] and not g.has_edge(0, 0)
    assert g.nodes[0]["label"] == "A" and g.nodes[0]["confidence"] == 1.0
    assert g.nodes[0]["heard"] == 1.0 and g.nodes[1]["heard"] == 0.0   # 1 only reads its label
    assert g.nodes[1]["label"] == "A"
    sm_w = mem.sm.weights[:, 0]
    for n in (0, 1):
        w = mem.em.weight(mem.em.row_of(n))[0]
        assert g.nodes[n]["region"] == int(mem.sm.ids[np.argmin((sm_w - w) ** 2)])
    unlabelled = _alternating(2).to_networkx()
    assert unlabelled.nodes[0]["label"] is None and unlabelled.nodes[0]["confidence"] == 0.0
    assert unlabelled.edges[0, 1]["kind"] == "both" and unlabelled.edges[0, 1]["count"] == 1
    nopos = _mem()
    nopos.step(_x(0.0))
    nopos.step(_x(1.0))
    e = nopos.to_networkx().edges[0, 1]
    assert e["weight"] == 1.0 and nopos.to_networkx().nodes[0]["pos"] is None


def test_layer_params_are_immutable_and_hashable() -> None:
    import dataclasses

    p = LayerParams(K=1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.K = 3                                      # type: ignore[misc]
    assert hash(p) == hash(LayerParams(K=1)) and {p: 1}[LayerParams(K=1)] == 1


def test_an_empty_layer_matches_nothing() -> None:
    m = SOARIN(2, LayerParams(K=1)).match(np.zeros(2))
    assert (m.b, m.s, m.T_b, m.a_b, m.T) == (-1, -1, math.inf, 0.0, None)
    one = SOARIN(2, LayerParams(K=0))
    one.add_neuron(np.zeros((1, 2)))
    m = one.match(np.zeros(2))
    assert (m.b, m.s) == (0, -1)                     # a second BMU needs two neurons


def test_replay_learns_from_every_element_after_the_priming_one() -> None:
    mem = _alternating(5, replay_length=3)         # sequences [0, 1, 0] and [1, 0, 1]
    r_em, r_sm = mem.em.regularity.copy(), mem.sm.regularity.copy()

    def eq10(r: float, tau: float) -> float:
        return r + tau * (1.05 * (1.0 - r) - 1.0)

    assert mem.replay(sweeps=1) == 2
    # 2 learning steps per sequence, 4 in all: each neuron is the BMU twice (tau_b = 0.3) and
    # the BMU's neighbour twice (tau_n = 0.1); eq. 10 steps commute, so the order does not matter
    for before, after in ((r_em, mem.em.regularity), (r_sm, mem.sm.regularity)):
        np.testing.assert_allclose(after, [eq10(eq10(eq10(eq10(r, 0.3), 0.3), 0.1), 0.1) for r in before])
    assert mem.n_neurons == {"working": 2, "episodic": 2, "semantic": 2}   # replay never inserts here


def test_a_replay_sequence_always_holds_its_start() -> None:
    mem = _alternating(5)
    assert mem.replay_sequence(0, length=1) == [0]
    assert mem.replay_sequence(0, length=0) == [0]   # a cycle 0 -> 1 -> 0 does not run on


def _same_neurons(mem: DMARM, values: tuple[float, ...]) -> None:
    """The same 1-D neurons, chained by edges, in all three layers."""
    for layer in (mem.wm, mem.em, mem.sm):
        ids = [layer.add_neuron(np.array([[v]])) for v in values]
        for a, b in zip(ids[:-1], ids[1:], strict=True):
            layer.add_edge(a, b)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_belief_weighs_the_k_nearest_labelled_semantic_neurons(k: int) -> None:
    cfg = {"belief_k": k}
    if "readout" in DMARM.default_config():   # a readout option added later: this is "nearest"
        cfg["readout"] = "nearest"
    mem = _mem(**cfg)
    _same_neurons(mem, (0.0, 0.2, 1.0))
    votes = mem.sm.extra("votes")
    votes[0] = [2.0, 0.0]                           # A
    votes[1] = [0.0, 1.0]                           # B
    votes[2] = [0.0, 3.0]                           # B
    mem._label_version += 1
    r = mem.step(_x(0.0), learn=False)
    # T = (0 - s_j)^2 = 0, 0.04, 1; weights exp(-(T - T_min) / -ln(a_T)) of the k nearest
    scale = -math.log(0.9)
    w = np.exp(-np.array([0.0, 0.04, 1.0]) / scale)[:k]
    rows = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])[:k]
    expect = w @ rows / (w @ rows).sum()
    np.testing.assert_allclose(r.label_belief, expect, rtol=1e-12)
    assert r.label == "A" and r.confidence == pytest.approx(expect[0])


def test_removing_a_neuron_clears_it_from_its_successors_reverse_index() -> None:
    layer = _two_neuron_layer(K=0)                   # link 0 -> 1
    layer.link(1, 0)
    layer.remove_neuron(0, cascade=False)
    assert layer.t_in.get(1, set()) == set() and layer.t_out.get(1, {}) == {}
    assert not any("temporal" in e for e in layer.consistency_errors())


def test_r2_mixes_the_activation_and_the_threshold_by_the_regularity() -> None:
    # r = 0.25: candidate inserts iff a < 0.75 a + 0.25 rho - m, i.e. a < rho - 4 m
    def inserts(a_b: float, margin: float) -> bool:
        layer = _pair(threshold_rule="r2", margin=margin)
        layer._r[0] = 0.25
        layer.rho = 0.8
        return layer.adapt(_match(layer, 0.3, a_b=a_b))[1]

    assert inserts(0.7, 0.01)                        # 0.7 < 0.76
    assert not inserts(0.7, 0.03)                    # 0.7 >= 0.68


def test_a_temporal_two_cycle_without_a_topology_edge_stays_temporal() -> None:
    mem = _alternating(2)
    assert mem.em.add_neuron(np.array([[0.5]])) == 2  # a third episodic neuron, joined to 1 only
    mem.em.add_edge(1, 2)
    mem.em.link(0, 2)
    mem.em.link(2, 0)
    e = mem.to_networkx().edges[0, 2]
    assert (e["kind"], e["count"]) == ("temporal", 2)
