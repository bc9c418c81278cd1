"""``memory/dmarm.py`` gaps of the seed-411 sample, by hand: the weight screen's unrolled sums
for every remainder of the dimension modulo 4, and the episodic k-NN readout of a map whose
episodic layer holds no label yet (the semantic layer's answer)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dmarm_gym.memory.dmarm as D
from dmarm_gym.memory import DMARM


@pytest.mark.parametrize("d", [1, 2, 3, 4, 5, 6, 7, 11])
def test_weight_screen_sums_exactly_the_first_d_columns(d: int) -> None:
    # rows of (K + 1) * d columns: the weight block, then context columns that must not enter;
    # q0 is a view into a longer buffer whose entries past d are junk that must not be read
    rng = np.random.default_rng(d)
    S = rng.random((9, 3 * d))
    S[:, d:] = 1e6
    bn = np.zeros((9, 3))
    bn[:, 0] = (S[:, :d] ** 2).sum(axis=1)
    buf = np.full(d + 8, 1e9)
    buf[:d] = rng.random(d)
    q0 = buf[:d]
    lab = np.array([8, 0, 3, 5], dtype=np.int64)
    approx, bmax = D._weight_screen(S, bn, lab, q0)
    np.testing.assert_allclose(approx, bn[lab, 0] - 2.0 * S[lab, :d] @ q0, rtol=1e-12, atol=1e-12)
    assert bmax == bn[lab, 0].max()


def test_episodic_knn_without_labelled_episodic_neurons_reads_the_semantic_layer() -> None:
    mem = DMARM(3, labels=("a", "b"), config={"readout": "episodic-knn"}, seed=0)
    for layer in (mem.wm, mem.em, mem.sm):
        for v in ((0.1, 0.2, 0.3), (0.8, 0.7, 0.9)):
            layer.add_neuron(np.tile(v, (layer.K + 1, 1)))
    mem.sm.extra("votes")[1] = (0.0, 2.0)            # only the semantic neuron near (0.8, 0.7, 0.9): "b"
    assert mem._labelled_rows(mem.em, "episodic").size == 0
    r = mem.step(np.array([0.75, 0.7, 0.85]), learn=False)
    assert r.em_bmu >= 0
    assert r.label == "b" and r.confidence == 1.0
    np.testing.assert_array_equal(r.label_belief, [0.0, 1.0])
    # once an episodic neuron is labelled, the k-NN reads it (belief_k = 1: the nearest one)
    mem.em.extra("votes")[0] = (3.0, 0.0)
    mem._label_version += 1                          # (direct edits of the counts: new cache key)
    mem.reset_context()
    r = mem.step(np.array([0.75, 0.7, 0.85]), learn=False)
    assert r.label == "a"


def test_a_frozen_step_with_an_empty_episodic_layer_reports_the_working_winner_only() -> None:
    mem = DMARM(3, labels=("a",), seed=0)
    for v in ((0.1, 0.2, 0.3), (0.8, 0.7, 0.9)):
        mem.wm.add_neuron(np.tile(v, (mem.wm.K + 1, 1)))
    assert mem.em.n == 0
    r = mem.step(np.array([0.8, 0.7, 0.9]), learn=False)
    assert r.wm_bmu == int(mem.wm._ids[1]) and r.em_bmu == -1 and r.sm_bmu == -1
    assert r.label is None and r.location is None and r.confidence == 0.0
    assert r.quantisation_error == math.inf and r.em_activation == 0.0 and r.sm_activation == 0.0
    assert 0.0 < r.wm_activation < 1.0               # the working match is kept (contexts differ)
    assert not (r.wm_inserted or r.em_inserted or r.sm_inserted)
    assert (mem.wm.n, mem.em.n, mem.sm.n) == (2, 0, 0) and mem.n_steps == 0


def test_episodic_nearest_sees_a_neuron_labelled_after_the_last_readout() -> None:
    # episodic rows at 0.1 ("a"), 0.9 (unlabelled, the BMU) and 0.8 (labelled "b" later): the
    # readout falls back to the nearest labelled episodic neuron, first row 0, then row 2
    mem = DMARM(3, labels=("a", "b"), config={"readout": "episodic-nearest"}, seed=0)

    def block(v: float, layer) -> np.ndarray:
        out = np.zeros((layer.K + 1, 3))
        out[0] = v                                    # the weight; zero contexts
        return out

    mem.wm.add_neuron(block(0.9, mem.wm))
    for v in (0.1, 0.9, 0.8):
        mem.em.add_neuron(block(v, mem.em))
    mem.sm.add_neuron(block(0.5, mem.sm))
    mem.em.extra("votes")[0] = (1.0, 0.0)
    mem._label_version += 1
    x = np.full(3, 0.9)
    r = mem.step(x, learn=False)
    assert r.em_bmu == int(mem.em._ids[1]) and r.label == "a"
    mem.em.extra("votes")[2] = (0.0, 1.0)
    mem._label_version += 1                           # (what a labelled learning step does)
    mem.reset_context()
    r = mem.step(x, learn=False)
    assert r.em_bmu == int(mem.em._ids[1]) and r.label == "b"
