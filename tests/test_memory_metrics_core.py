"""Map-quality metrics (memory/metrics.py) at their boundaries, values by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.memory import metrics


def test_quantisation_errors_checks() -> None:
    np.testing.assert_allclose(metrics.quantisation_errors([[1.0, 2.0, 2.0]], [[0.0, 0.0, 0.0]]), [3.0])
    assert metrics.quantisation_errors(np.zeros((0, 2)), np.zeros((0, 2))).shape == (0,)
    for X, W in ((np.zeros(3), np.zeros(3)), (np.zeros((2, 2)), np.zeros((2, 3))), (np.zeros((1, 1, 1)),) * 2):
        with pytest.raises(ValueError, match=r"inputs and bmu_weights must be equal \(n, d\) arrays"):
            metrics.quantisation_errors(X, W)
    for bad in ((np.array([[math.nan]]), np.zeros((1, 1))), (np.zeros((1, 1)), np.array([[math.inf]]))):
        with pytest.raises(ValueError, match="inputs and bmu_weights must be finite"):
            metrics.quantisation_errors(*bad)


def test_total_and_mean_of_nested_or_empty_errors() -> None:
    assert metrics.total_quantisation_error([[1.0, 2.0], [3.0, 4.5]]) == 10.5
    assert metrics.mean_quantisation_error([[1.0, 2.0], [3.0, 4.5]]) == pytest.approx(2.625)
    assert metrics.total_quantisation_error([]) == 0.0
    assert metrics.mean_quantisation_error([2.0]) == 2.0
    for fn in (metrics.total_quantisation_error, metrics.mean_quantisation_error):
        with pytest.raises(ValueError, match="errors must be finite"):
            fn([0.0, -math.inf])


def test_localization_rate_boundaries() -> None:
    truths = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    est = [(3.0, 4.0), (0.0, 5.0, 1.0), None]            # both exactly 5 m off, one unknown
    assert metrics.localization_rate(est, truths, 5.0) == pytest.approx(2 / 3)
    assert metrics.localization_rate(est, truths, 4.999) == 0.0
    assert metrics.localization_rate([(0.0, 0.0)], [[0.0, 0.0]], 0.0) == 1.0   # radius 0: exact only
    assert metrics.localization_rate([], np.zeros((0, 2)), 1.0) == 0.0
    assert metrics.localization_rate([None, None], truths[:2], math.pi) == 0.0
    for r in (-1e-9, math.inf, math.nan):
        with pytest.raises(ValueError, match="radius must be a finite number >= 0"):
            metrics.localization_rate(est, truths, r)
    for T in (np.zeros(3), np.zeros((3, 1)), np.zeros((3, 2, 1))):
        with pytest.raises(ValueError, match=r"truths must have shape \(n, 2\) or \(n, 3\)"):
            metrics.localization_rate(est, T, 1.0)
    with pytest.raises(ValueError, match="estimates has 2 entries for 3 truths"):
        metrics.localization_rate(est[:2], truths, 1.0)
    for bad in ((1.0,), (math.nan, 0.0), (0.0, math.inf)):
        with pytest.raises(ValueError, match=r"estimates\[1\] must be None or finite \(x, y\)"):
            metrics.localization_rate([None, bad, None], truths, 1.0)


def test_label_accuracy_boundaries() -> None:
    assert metrics.label_accuracy([], []) == 0.0
    assert metrics.label_accuracy(["a"], ["a"]) == 1.0
    assert metrics.label_accuracy([None], ["a"]) == 0.0
    assert metrics.label_accuracy(["a", "b", "c"], ["a", "b", "x"]) == pytest.approx(2 / 3)
    with pytest.raises(ValueError, match="pred has 2 entries for 1 truths"):
        metrics.label_accuracy(["a", "b"], ["a"])
