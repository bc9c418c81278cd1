"""Label readouts of DM-ARM (``config["readout"]``): what each reads, and that labels are kept."""

from __future__ import annotations

import numpy as np
import pytest

from dmarm_gym.memory import DMARM
from dmarm_gym.memory.dmarm import READOUTS

PATS = {"a": np.array([0.9, 0.1, 0.8, 0.2]), "b": np.array([0.1, 0.9, 0.2, 0.8])}


def _rooms(rng: np.random.Generator, n: int = 60):
    for t in range(n):
        room = "ab"[(t // 15) % 2]
        yield np.clip(PATS[room] + rng.normal(0, 0.02, 4), 0, 1), room


@pytest.mark.parametrize("readout", READOUTS)
@pytest.mark.parametrize("variant", ["soarin", "gamma-gwr"])
def test_every_readout_tells_two_labelled_rooms_apart(readout: str, variant: str) -> None:
    rng = np.random.default_rng(0)
    mem = DMARM(4, labels=("a", "b"), config={"readout": readout, "belief_k": 3}, variant=variant, seed=0)
    for _ in range(2):
        mem.reset_context()
        for x, room in _rooms(rng):
            mem.step(x, label=room)
    mem.reset_context()
    hits = [mem.step(x, learn=False).label == room for x, room in _rooms(rng)]
    # gamma-gwr's gamma memory carries the previous room's context a few steps past each switch
    assert np.mean(hits) >= (0.95 if variant == "soarin" else 0.9)


def test_episodic_readout_reads_the_episodic_winners_own_counts() -> None:
    mem = DMARM(4, labels=("a", "b"), config={"readout": "episodic"}, seed=0)
    rng = np.random.default_rng(1)
    for x, room in _rooms(rng, 30):
        mem.step(x, label=room)
    x = PATS["a"]
    r = mem.step(x, learn=False)
    votes = mem.em.extra("votes")[mem.em.row_of(r.em_bmu), :2]
    assert votes.sum() > 0  # labelled steps also wrote the episodic winner's counts
    np.testing.assert_allclose(r.label_belief, votes / votes.sum())
    # an episodic BMU without counts falls back to the semantic layer's nearest labelled neuron
    mem.em.extra("votes")[:] = 0.0
    r2 = mem.step(x, learn=False)
    ref = DMARM.copy(mem)
    ref.config["readout"] = "nearest"
    assert r2.label == "a"
    np.testing.assert_allclose(r2.label_belief, ref.step(x, learn=False).label_belief)


def test_episodic_nearest_falls_back_to_the_nearest_labelled_episodic_neuron() -> None:
    mem = DMARM(4, labels=("a", "b"), config={"readout": "episodic-nearest"}, seed=0)
    rng = np.random.default_rng(1)
    for x, room in _rooms(rng, 30):
        mem.step(x, label=room)
    ev = mem.em.extra("votes")
    x = PATS["b"]
    saved = [(layer.context.copy(), layer.prev_id) for layer in (mem.wm, mem.em, mem.sm)]
    e = mem.em.row_of(mem.step(x, learn=False).em_bmu)
    for layer, (c, pid) in zip((mem.wm, mem.em, mem.sm), saved, strict=True):
        layer.context, layer.prev_id = c, pid
    ev[e] = 0.0  # the BMU has no counts: the nearest labelled episodic neuron answers
    lab = np.flatnonzero(ev[:, :2].sum(1) > 0)
    mem._label_version += 1
    q = mem.em.match(mem.wm.weight(mem.wm.match(x).b)).q
    nearest = lab[int(np.argmin(mem.em.distances(q, lab)))]
    r = mem.step(x, learn=False)
    np.testing.assert_allclose(r.label_belief, ev[nearest, :2] / ev[nearest, :2].sum())


def test_layer_distances_agree_with_the_search() -> None:
    from dmarm_gym.memory import SOARIN, LayerParams

    rng = np.random.default_rng(0)
    for params in (LayerParams(), LayerParams.gamma_gwr(), LayerParams(distance="cosine")):
        layer = SOARIN(3, params)
        for _ in range(6):
            layer.add_neuron(rng.uniform(size=(3, 3)))
        m = layer.match(rng.uniform(size=3))
        rows = np.array([4, 1, 3])
        np.testing.assert_allclose(layer.distances(m.q, rows), m.T[rows], rtol=1e-9, atol=1e-12)


def test_neighbourhood_readout_reads_the_semantic_bmu_and_its_neighbours_only() -> None:
    mem = DMARM(4, labels=("a", "b"), config={"readout": "neighbourhood"}, seed=0)
    rng = np.random.default_rng(2)
    for _ in range(2):
        for x, room in _rooms(rng):
            mem.step(x, label=room)
    x = PATS["a"]
    saved = [(layer.context.copy(), layer.prev_id) for layer in (mem.wm, mem.em, mem.sm)]
    e = mem.step(x, learn=False).em_bmu
    for layer, (c, pid) in zip((mem.wm, mem.em, mem.sm), saved, strict=True):
        layer.context, layer.prev_id = c, pid
    sm = mem.sm
    b = sm.match(mem.em.weight(mem.em.row_of(e))).b
    votes = sm.extra("votes")
    far = max(range(sm.n), key=lambda r: float(np.sum((sm.weight(r) - sm.weight(b)) ** 2)))
    votes[b] = 0.0
    for k in sm.adj[sm.id_of(b)]:
        votes[sm.row_of(k)] = 0.0
    sm.add_edge(sm.id_of(b), sm.id_of(far))
    votes[far] = [0.0, 3.0]  # the only labelled neuron of the neighbourhood says "b"
    mem._label_version += 1
    r = mem.step(x, learn=False)
    assert r.label == "b"
    np.testing.assert_allclose(r.label_belief, [0.0, 1.0])


def test_unknown_readout_is_rejected() -> None:
    with pytest.raises(ValueError, match="readout"):
        DMARM(4, config={"readout": "magic"})


def _trained(readout: str, seed: int = 1, **cfg) -> DMARM:
    mem = DMARM(4, labels=("a", "b"), config={"readout": readout, **cfg}, seed=0)
    rng = np.random.default_rng(seed)
    for _ in range(2):
        mem.reset_context()
        for x, room in _rooms(rng, 30):
            mem.step(x, label=room)
    mem.reset_context()
    return mem


def _frozen_belief(mem: DMARM, x: np.ndarray, readout: str | None = None) -> np.ndarray:
    """The belief of one frozen step with ``readout``, state (contexts) restored afterwards."""
    saved = [(layer.context.copy(), layer.prev_id) for layer in (mem.wm, mem.em, mem.sm)]
    old = mem.config["readout"]
    if readout is not None:
        mem.config["readout"] = readout
    try:
        return mem.step(x, learn=False).label_belief
    finally:
        mem.config["readout"] = old
        for layer, (c, pid) in zip((mem.wm, mem.em, mem.sm), saved, strict=True):
            layer.context, layer.prev_id = c, pid


def test_working_readout_reads_the_working_bmu_then_its_nearest_labelled_neuron() -> None:
    mem = _trained("working")
    wv = mem.wm.extra("votes")[:, :2]
    assert wv.sum() > 0  # labelled steps write the working winner's counts too
    x = PATS["a"]
    b = mem.wm.match(x, exact=False).b
    wv[:] = 0.0
    wv[b] = [3.0, 1.0]
    mem._label_version += 1
    np.testing.assert_allclose(_frozen_belief(mem, x), [0.75, 0.25])
    # the BMU unlabelled: the labelled working neuron nearest to the query answers, however far
    q = mem.wm.match(x, exact=False).q
    T = mem.wm.distances(q, np.arange(mem.wm.n))
    order = [int(r) for r in np.argsort(T) if r != b]
    near, far = order[0], order[-1]
    wv[:] = 0.0
    wv[near], wv[far] = [0.0, 2.0], [5.0, 0.0]
    mem._label_version += 1
    np.testing.assert_allclose(_frozen_belief(mem, x), [0.0, 1.0])


def test_working_episodic_falls_back_to_episodic_nearest_when_the_working_bmu_is_unlabelled() -> None:
    mem = _trained("working-episodic")
    x = PATS["b"]
    b = mem.wm.match(x, exact=False).b
    wv = mem.wm.extra("votes")
    wv[b, :2] = [0.0, 4.0]
    mem._label_version += 1
    np.testing.assert_allclose(_frozen_belief(mem, x), [0.0, 1.0])
    wv[:] = 0.0
    mem._label_version += 1
    ep = _frozen_belief(mem, x, "episodic-nearest")
    assert ep.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(_frozen_belief(mem, x), ep)


def test_episodic_knn_weighs_the_k_nearest_labelled_episodic_neurons() -> None:
    mem = _trained("episodic-knn", belief_k=2)
    x = PATS["a"]
    q = mem.em.match(mem.wm.weight(mem.wm.match(x, exact=False).b), exact=False).q
    T = mem.em.distances(q, np.arange(mem.em.n))
    r1, r2, r3 = (int(r) for r in np.argsort(T)[:3])
    ev = mem.em.extra("votes")
    ev[:] = 0.0
    ev[r1, :2], ev[r2, :2], ev[r3, :2] = [1.0, 1.0], [0.0, 3.0], [9.0, 0.0]  # r3: not among the 2
    mem._label_version += 1
    s = -np.log(mem.em.params.a_T)
    w = np.exp(-(np.array([T[r1], T[r2]]) - T[r1]) / s)
    expect = w[0] * np.array([0.5, 0.5]) + w[1] * np.array([0.0, 1.0])
    np.testing.assert_allclose(_frozen_belief(mem, x), expect / expect.sum(), rtol=1e-9)


def test_episodic_neighbourhood_sums_the_raw_counts_of_the_bmu_and_its_neighbours() -> None:
    mem = _trained("episodic-neighbourhood")
    x = PATS["a"]
    e = mem.em.row_of(mem.step(x, learn=False).em_bmu)
    mem.reset_context()  # the contexts _trained left (a frozen step from there picks the same BMU)
    ev = mem.em.extra("votes")
    ev[:] = 0.0
    nb = [mem.em.row_of(k) for k in mem.em.adj[mem.em.id_of(e)]]
    assert nb  # the BMU has topological neighbours after two passes
    ev[e, :2] = [1.0, 0.0]
    ev[nb[0], :2] = [0.0, 3.0]
    mem._label_version += 1
    np.testing.assert_allclose(_frozen_belief(mem, x), [0.25, 0.75])


def test_layers_readout_is_the_mean_of_the_three_layer_beliefs() -> None:
    mem = _trained("layers")
    for x in PATS.values():
        parts = [_frozen_belief(mem, x, m) for m in ("working", "episodic-nearest", "nearest")]
        np.testing.assert_allclose(_frozen_belief(mem, x), np.mean(parts, axis=0))


def test_file_without_working_counts_loads_and_reads_labels_from_the_episodic_layer(tmp_path) -> None:
    mem = _trained("working-and-episodic")
    mem.save(tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as z:
        arrays = {k: z[k] for k in z.files if k != "working__x_votes"}
    np.savez(tmp_path / "old.npz", **arrays)  # written before the working layer kept counts
    old = DMARM.load(tmp_path / "old.npz")
    assert not old.wm.extra("votes").any() and old.em.extra("votes").any()
    for x in PATS.values():  # the working part is missing: the episodic-nearest belief answers
        np.testing.assert_allclose(_frozen_belief(old, x), _frozen_belief(old, x, "episodic-nearest"))


def test_working_and_episodic_is_the_mean_of_the_working_and_episodic_nearest_beliefs() -> None:
    mem = _trained("working-and-episodic")
    x = PATS["a"]
    b = mem.wm.match(x, exact=False).b
    wv = mem.wm.extra("votes")
    wv[b, :2] = [0.0, 2.0]  # the working layer says "b" for sure, the episodic layer "a"
    mem._label_version += 1
    w, e = _frozen_belief(mem, x, "working"), _frozen_belief(mem, x, "episodic-nearest")
    np.testing.assert_allclose(w, [0.0, 1.0])
    assert e[0] > e[1]
    np.testing.assert_allclose(_frozen_belief(mem, x), (w + e) / 2)


def _label_rows(layer, rows_votes: dict[int, list[float]]) -> None:
    v = layer.extra("votes")
    v[:] = 0.0
    for r, c in rows_votes.items():
        v[r, :2] = c


def test_working_weight_reads_the_labelled_neuron_nearest_to_the_input_not_to_the_context() -> None:
    mem = _trained("working-weight")
    x = PATS["a"]
    W, C = mem.wm.weights, mem.wm.contexts
    order = [int(r) for r in np.argsort(((W - x) ** 2).sum(1))]
    near = order[0]
    # another neuron that wins the layer's own distance once the context is its stored context
    for alt in order[1:]:
        mem.wm.context[:] = C[alt]
        T = mem.wm.distances(mem.wm.match(x, exact=False).q, np.array([near, alt]))
        if T[1] < T[0]:
            break
    else:
        pytest.fail("no neuron wins by context")
    _label_rows(mem.wm, {near: [0.0, 2.0], alt: [3.0, 1.0]})
    mem._label_version += 1
    assert mem.wm.match(x, exact=False).b != near
    np.testing.assert_allclose(_frozen_belief(mem, x), [0.0, 1.0])  # the weight decides
    assert _frozen_belief(mem, x, "working")[0] > 0.5  # the context-weighted readout follows alt
    mem.wm.context[:] = 0.0  # another context: the same answer
    np.testing.assert_allclose(_frozen_belief(mem, x), [0.0, 1.0])


def test_working_bmu_weight_prefers_the_working_bmus_own_counts() -> None:
    mem = _trained("working-bmu-weight")
    x = PATS["b"]
    b = mem.wm.match(x, exact=False).b
    W = mem.wm.weights
    other = [int(r) for r in np.argsort(((W - x) ** 2).sum(1)) if r != b]
    _label_rows(mem.wm, {b: [1.0, 3.0], other[0]: [2.0, 0.0]})
    mem._label_version += 1
    np.testing.assert_allclose(_frozen_belief(mem, x), [0.25, 0.75])
    _label_rows(mem.wm, {other[0]: [2.0, 0.0], other[-1]: [0.0, 1.0]})  # BMU unlabelled
    mem._label_version += 1
    np.testing.assert_allclose(_frozen_belief(mem, x), [1.0, 0.0])


def test_working_weight_and_episodic_is_the_mean_of_two_weight_nearest_beliefs() -> None:
    mem = _trained("working-weight-and-episodic")
    x = PATS["a"]
    wb = mem.wm.match(x, exact=False).b
    xe = mem.wm.weight(wb)  # what the episodic layer receives
    Wm, We = mem.wm.weights, mem.em.weights
    wn = int(np.argmin(((Wm - x) ** 2).sum(1)))
    en = [int(r) for r in np.argsort(((We - xe) ** 2).sum(1))]
    _label_rows(mem.wm, {wn: [0.0, 1.0]})
    _label_rows(mem.em, {en[0]: [3.0, 1.0], en[-1]: [0.0, 5.0]})
    mem._label_version += 1
    np.testing.assert_allclose(_frozen_belief(mem, x), [0.375, 0.625])
    mem.wm.extra("votes")[:] = 0.0  # no working labels (e.g. all removed): the episodic half answers
    mem._label_version += 1
    np.testing.assert_allclose(_frozen_belief(mem, x), [0.75, 0.25])
