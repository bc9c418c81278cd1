"""Data-calibrated thresholds (memory/calibrate.py) on streams whose distances are known by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.memory import DMARM
from dmarm_gym.memory.calibrate import (
    DEFAULT_QUANTILES,
    calibrate_thresholds,
    consecutive_distances,
)


def _steps_stream() -> np.ndarray:
    # one dimension, steps 1, 2, ..., 6: squared distances 1, 4, 9, 16, 25, 36
    return np.concatenate([[0.0], np.cumsum(np.arange(1.0, 7.0))])[:, None]


def test_consecutive_distances_are_mean_squared_differences() -> None:
    X = [[0.0, 0.0], [1.0, 1.0], [1.0, 3.0]]          # diffs (1, 1), (0, 2): (1 + 1) / 2, (0 + 4) / 2
    assert consecutive_distances(X).tolist() == [1.0, 2.0]
    assert consecutive_distances([[0.0], [3.0]]).tolist() == [9.0]          # two samples suffice
    assert consecutive_distances(_steps_stream()).tolist() == [1.0, 4.0, 9.0, 16.0, 25.0, 36.0]


@pytest.mark.parametrize("X", [np.zeros(5), np.zeros((1, 3)), np.zeros((2, 2, 2))])
def test_consecutive_distances_need_a_2d_array_of_two_samples(X) -> None:
    with pytest.raises(ValueError, match="2-D array of at least 2 samples"):
        consecutive_distances(X)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_consecutive_distances_refuse_non_finite_samples(bad: float) -> None:
    with pytest.raises(ValueError, match="must be finite"):
        consecutive_distances([[0.0], [bad], [1.0]])


def test_default_quantiles_set_working_and_episodic_from_the_30th_percentile() -> None:
    assert DEFAULT_QUANTILES == {"working": 0.3, "episodic": 0.3}      # docs/model.md "Calibration"
    cfg = calibrate_thresholds(_steps_stream())
    # quantile 0.3 of (1, 4, 9, 16, 25, 36), linear: position 1.5 -> (4 + 9) / 2
    assert cfg["working"]["a_T"] == pytest.approx(math.exp(-6.5))
    assert cfg["episodic"]["a_T"] == pytest.approx(math.exp(-6.5))
    # a_reset keeps its ratio of distances to a_T: log(0.997) / log(0.999) of the default
    ratio = math.log(0.997) / math.log(0.999)
    assert cfg["episodic"]["a_reset"] == pytest.approx(math.exp(-6.5 * ratio))
    assert cfg["working"]["a_reset"] is None                      # no reset threshold: none made
    assert cfg["semantic"] == DMARM.default_config()["semantic"]   # labels drive it: untouched
    assert set(cfg) == set(DMARM.default_config())


def test_chosen_quantile_and_a_base_config() -> None:
    base = {"episodic": {"a_T": 0.5, "a_reset": 0.25}, "belief_k": 3}
    cfg = calibrate_thresholds(_steps_stream(), quantiles={"episodic": 0.5}, base=base)
    # median of the six distances: (9 + 16) / 2; the reset keeps log(0.25) / log(0.5) = 2
    assert cfg["episodic"]["a_T"] == pytest.approx(math.exp(-12.5))
    assert cfg["episodic"]["a_reset"] == pytest.approx(math.exp(-25.0))
    assert cfg["working"] == DMARM.default_config()["working"]    # not in quantiles: untouched
    assert cfg["belief_k"] == 3
    assert base == {"episodic": {"a_T": 0.5, "a_reset": 0.25}, "belief_k": 3}   # not modified


def test_a_still_stream_gets_the_smallest_distance_not_zero() -> None:
    cfg = calibrate_thresholds(np.ones((4, 3)), quantiles={"working": 0.5})
    assert -math.log(cfg["working"]["a_T"]) == pytest.approx(1e-9, rel=1e-6)


@pytest.mark.parametrize("old", [1.0, 0.0])
def test_no_reset_ratio_from_a_threshold_of_one_or_zero(old: float) -> None:
    # log(1) = 0 and log(0) = -inf give no ratio: a_reset is left as it was
    cfg = calibrate_thresholds(_steps_stream(), quantiles={"episodic": 0.5},
                               base={"episodic": {"a_T": old, "a_reset": 0.9}})
    assert cfg["episodic"]["a_reset"] == 0.9 and cfg["episodic"]["a_T"] == pytest.approx(math.exp(-12.5))


@pytest.mark.parametrize("q", [0.0, 1.0, -0.1, 1.5, True, "0.5", None])
def test_quantiles_outside_the_open_unit_interval_are_refused(q) -> None:
    with pytest.raises(ValueError, match=r"quantiles\['working'\] must be in \(0, 1\)"):
        calibrate_thresholds(_steps_stream(), quantiles={"working": q})


def test_quantiles_just_inside_the_interval_and_unknown_layers() -> None:
    lo = calibrate_thresholds(_steps_stream(), quantiles={"working": 1e-9})
    hi = calibrate_thresholds(_steps_stream(), quantiles={"working": 1 - 1e-9})
    assert lo["working"]["a_T"] == pytest.approx(math.exp(-1.0)) and hi["working"]["a_T"] == pytest.approx(math.exp(-36.0))
    with pytest.raises(ValueError, match="unknown layer 'motor'"):
        calibrate_thresholds(_steps_stream(), quantiles={"motor": 0.5})
