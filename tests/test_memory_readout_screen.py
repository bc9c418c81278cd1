"""The frozen readouts find the nearest labelled working / episodic neuron from screens (the
BMU search's distances, compiled weight dots) and give the old formulas' beliefs bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import dmarm_gym.memory.dmarm as D
from dmarm_gym.memory import DMARM

LABELS = tuple("abcdef")


def old_weight_row(layer, lab, q):       # the readouts' formulas before the screens
    diff = layer._S[lab, :layer.dim] - q[:layer.dim]
    return int(lab[int(np.argmin(np.einsum("ij,ij->i", diff, diff)))])


def old_distance_row(layer, lab, q, T):
    return int(lab[int(np.argmin(layer.distances(q, lab)))])


@pytest.fixture(scope="module")
def memory() -> DMARM:
    rng = np.random.default_rng(0)
    mem = DMARM(16, labels=LABELS, seed=0)
    centres = rng.uniform(0.1, 0.9, (40, 16))
    for t in range(350):
        x = np.clip(centres[(t // 12) % 40] + rng.normal(0.0, 0.2, 16), 0.0, 1.0)
        mem.step(x, label=LABELS[(t // 12) % 6] if t % 3 == 0 else None)
    for layer in (mem.wm, mem.em):          # exact ties: copies of labelled neurons
        votes = layer.extra("votes")
        for row in np.flatnonzero(votes.sum(axis=1) > 0)[:5].tolist():
            new = layer.row_of(layer.add_neuron(layer.vectors(row)))
            votes = layer.extra("votes")
            votes[new] = votes[row][::-1]
    mem._label_version += 1
    return mem


def stream(mem: DMARM, n: int = 150) -> list[np.ndarray]:
    rng = np.random.default_rng(5)
    out = []
    for t in range(n):
        layer = (mem.wm, mem.em)[t % 2]
        w = layer.weight(int(rng.integers(layer.n)))
        out.append(np.clip(w + (0.0 if t % 3 == 0 else rng.normal(0.0, 0.01 * (t % 5), 16)), 0.0, 1.0))
    return out


@pytest.mark.parametrize("readout", ["working-weight-and-episodic", "working-and-episodic", "episodic-nearest",
                                     "working", "working-weight", "working-episodic", "layers"])
def test_screened_readouts_give_the_old_beliefs(memory: DMARM, readout: str,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(D, "_SCREEN_MIN_ROWS", 16)     # the small episodic layer is screened too
    assert min(memory._labelled_rows(memory.wm, "working").size,
               memory._labelled_rows(memory.em, "episodic").size) >= D._SCREEN_MIN_ROWS
    assert memory.wm.n >= 256                # the working search screens in float32
    xs = stream(memory)
    screened = []
    real = D._first_nearest

    def spy(lab, approx, slack, exact):
        row = real(lab, approx, slack, exact)
        screened.append(int((approx <= approx.min() + 2.0 * slack).sum()) < lab.size)
        return row

    results = {}
    for mode in ("new", "old"):
        m = memory.copy()
        m.config["readout"] = readout
        m.reset_context()
        with monkeypatch.context() as mp:
            if mode == "old":
                mp.setattr(D, "_nearest_by_weight_row", old_weight_row)
                mp.setattr(D, "_nearest_by_distance_row", old_distance_row)
            else:
                mp.setattr(D, "_first_nearest", spy)
            results[mode] = [m.step(x, learn=False) for x in xs]
    assert screened and all(screened)        # the screens ran and left rows out
    for a, b in zip(results["new"], results["old"], strict=True):
        assert np.array_equal(a.label_belief, b.label_belief)
        assert (a.label, a.confidence) == (b.label, b.confidence)


def test_learning_steps_do_not_reuse_the_search_distances(memory: DMARM,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    seen = []
    real = D._nearest_by_distance_row
    monkeypatch.setattr(D, "_nearest_by_distance_row",
                        lambda layer, lab, q, T: seen.append(T is None) or real(layer, lab, q, T))
    m = memory.copy()
    m.config["readout"] = "working-and-episodic"
    for x in stream(m, 40):
        m.step(x)
    assert seen and all(seen)                # the layers changed after their searches
