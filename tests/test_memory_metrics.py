"""Metrics and synthetic route streams."""

from __future__ import annotations

import numpy as np
import pytest

from dmarm_gym.memory import DMARM, metrics
from dmarm_gym.memory.streams import PLACES, place_at, route_arrays, route_stream


def test_quantisation_errors_total_and_mean() -> None:
    X = np.array([[0.0, 0.0], [1.0, 1.0]])
    W = np.array([[3.0, 4.0], [1.0, 1.0]])
    e = metrics.quantisation_errors(X, W)
    np.testing.assert_allclose(e, [5.0, 0.0])
    assert metrics.total_quantisation_error(e) == 5.0
    assert metrics.mean_quantisation_error(e) == 2.5
    assert metrics.mean_quantisation_error([]) == 0.0
    with pytest.raises(ValueError, match="equal"):
        metrics.quantisation_errors(X, W[:1])
    with pytest.raises(ValueError, match="finite"):
        metrics.total_quantisation_error([1.0, np.nan])


def test_localization_rate_counts_unknown_as_failure() -> None:
    truths = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    est = [np.array([0.005, 0.0]), np.array([1.2, 0.0]), None, (3.0, 0.3)]
    assert metrics.localization_rate(est, truths, 0.01) == 0.25
    assert metrics.localization_rate(est, truths, 0.25) == 0.5
    assert metrics.localization_rate(est, truths, 0.3) == 0.75
    with pytest.raises(ValueError, match="radius"):
        metrics.localization_rate(est, truths, -1.0)
    with pytest.raises(ValueError, match="3 entries for 4 truths"):
        metrics.localization_rate(est[:3], truths, 1.0)


def test_label_accuracy_and_neuron_counts() -> None:
    assert metrics.label_accuracy(["a", None, "b", "b"], ["a", "a", "b", "c"]) == 0.5
    with pytest.raises(ValueError, match="entries"):
        metrics.label_accuracy(["a"], ["a", "b"])
    mem = DMARM(2, seed=0)
    mem.step(np.zeros(2))
    assert metrics.neurons_per_layer(mem) == {"working": 1, "episodic": 1, "semantic": 1}


def test_route_stream_is_seeded_smooth_and_follows_the_route() -> None:
    X, L, P, T = route_arrays(2, 16, seed=4)
    X2, L2, P2, _ = route_arrays(2, 16, seed=4)
    np.testing.assert_array_equal(X, X2)
    assert not np.array_equal(X, route_arrays(2, 16, seed=5)[0])
    assert X.shape[1] == 16 and X.min() >= 0.0 and X.max() <= 1.0
    assert P.shape == (len(X), 3) and set(np.unique(T)) == {0, 1}
    one = L[: int(np.sum(T == 0))]
    # study -> corridor -> rest -> corridor -> study
    runs = [one[0]] + [b for a, b in zip(one, one[1:], strict=False) if a != b]
    assert runs == ["study area", "corridor", "rest area", "corridor", "study area"]
    assert all(place_at(x, y) == lab for (x, y, _), lab in zip(P, L, strict=True))
    # smooth in space: consecutive features inside a place are closer than random pairs
    same = np.array([a == b for a, b in zip(L[:-1], L[1:], strict=True)])
    d_next = np.linalg.norm(np.diff(X, axis=0), axis=1)[same].mean()
    rng = np.random.default_rng(0)
    i, j = rng.integers(0, len(X), (2, 500))
    assert d_next < 0.6 * np.linalg.norm(X[i] - X[j], axis=1).mean()
    # place-dependent structure: the place means differ clearly
    means = np.array([X[np.array(L) == p].mean(axis=0) for p in PLACES])
    assert np.linalg.norm(means[0] - means[1]) > 0.5
    first = next(route_stream(1, 16, seed=4))
    np.testing.assert_array_equal(first[0], X[0])
    assert first[1] == L[0]
    with pytest.raises(ValueError, match="n_traverses"):
        route_arrays(0, 16)
    with pytest.raises(ValueError, match="dim"):
        route_arrays(1, 0)
