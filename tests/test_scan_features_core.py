"""ScanFeatures' descriptors, weights and checks on scans small enough to work out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.world.scan_features import KINDS, ScanFeatures, bin_starts


def test_bin_starts_edges() -> None:
    assert bin_starts(5, 5).tolist() == [0, 1, 2, 3, 4]
    assert bin_starts(5, 1).tolist() == [0]
    assert bin_starts(10, 4).tolist() == [0, 2, 5, 8]          # linspace 0, 2.5, 5, 7.5 rounded half-even
    for bins in (0, 6):
        with pytest.raises(ValueError, match=r"bins must be in \[1, n_beams=5\]"):
            bin_starts(5, bins)


def test_histogram_shares_by_hand() -> None:
    # clip 8 m, 4 intervals of 2 m: 1 -> 0, 2 -> 1 (interval edges go up), 8 (= clip) -> last,
    # 12 (beyond max_range: no return, reads clip) -> last
    sf = ScanFeatures(4, 10.0, kind="hist", bins=4, clip=8.0, hist_bins=4)
    assert sf(np.array([1.0, 2.0, 8.0, 12.0])).tolist() == [0.25, 0.25, 0.0, 0.5]
    assert sf(np.array([7.99, 0.0, 3.9, 4.0])).tolist() == [0.25, 0.25, 0.25, 0.25]
    assert sf.dim == 4


def test_fft_magnitudes_by_hand() -> None:
    # profile p = r / clip = (0.5, 0.25, 0, 0): X1 = 0.5 - 0.25i, X2 = 0.5 - 0.25 = 0.25 (DC left out);
    # features |X_k| / n_beams * 4
    sf = ScanFeatures(4, 10.0, kind="fft", bins=4, clip=8.0)
    assert sf.fft_terms == 2                                   # default min(16, n_beams // 2)
    np.testing.assert_allclose(sf(np.array([4.0, 2.0, 0.0, 0.0])), [math.hypot(0.5, 0.25), 0.25])
    one = ScanFeatures(4, 10.0, kind="fft", bins=4, clip=8.0, fft_terms=1)
    np.testing.assert_allclose(one(np.array([4.0, 2.0, 0.0, 0.0])), [math.hypot(0.5, 0.25)])


def test_default_fft_terms() -> None:
    assert ScanFeatures(10, 8.0, bins=1).fft_terms == 5
    assert ScanFeatures(40, 8.0, bins=1).fft_terms == 16
    assert ScanFeatures(33, 8.0, bins=1).fft_terms == 16
    assert ScanFeatures(48, 8.0).bins == 48                    # the default bin count
    assert ScanFeatures(1, 8.0, bins=1).fft_terms == 1


def test_weights_scale_each_part_and_the_result_is_clipped() -> None:
    r = np.array([4.0, 2.0, 8.0, 6.0])
    sf = ScanFeatures(4, 10.0, kind="bins+hist", bins=2, clip=8.0, hist_bins=2, weights=[0.5, 3.0])
    # bins: min(4, 2) / 8, min(8, 6) / 8 -> x 0.5; hist (intervals of 4 m): 1 and 3 of 4 beams -> x 3,
    # the second clipped to 1
    assert sf(r).tolist() == [0.125, 0.375, 0.75, 1.0]
    assert sf.dim == 4 and sf.parts == ("bins", "hist")
    plain = ScanFeatures(4, 10.0, kind="hist+bins", bins=2, clip=8.0, hist_bins=2)
    assert plain.weights == [1.0, 1.0] and plain(r).tolist() == [0.25, 0.75, 0.25, 0.75]


def test_readings_at_the_range_limits() -> None:
    sf = ScanFeatures(4, 10.0, kind="bins", bins=4, clip=5.0, min_range=0.5)
    # 0.5 (= min_range) valid; 0.49 invalid; 7 (valid, beyond clip) caps at clip; 10 (= max_range) invalid
    assert sf(np.array([0.5, 0.49, 7.0, 10.0])).tolist() == [0.1, 1.0, 1.0, 1.0]
    zero = ScanFeatures(2, 10.0, bins=2)                       # min_range 0 keeps 0 m readings
    assert zero(np.array([0.0, 9.99])).tolist() == [0.0, pytest.approx(0.999)]
    assert zero.clip == 10.0                                   # clip defaults to max_range
    np.testing.assert_array_equal(sf.clean(np.array([[0.5, 0.49, 7.0, -np.inf]])), [[0.5, 5.0, 5.0, 5.0]])


def test_batch_is_row_by_row_and_shapes_are_checked() -> None:
    sf = ScanFeatures(4, 10.0, kind="bins+hist+fft", bins=2, hist_bins=3)
    R = np.array([[1.0, 2.0, 3.0, 4.0], [9.0, 0.5, np.nan, 5.0], [4.0, 4.0, 4.0, 4.0]])
    B = sf.batch(R)
    assert B.shape == (3, 2 + 3 + 2) == (3, sf.dim)
    for i in range(3):
        np.testing.assert_array_equal(B[i], sf(R[i]))
    with pytest.raises(ValueError, match=r"1-D \(one scan\).*use batch\(\)"):
        sf(R)
    with pytest.raises(ValueError, match=r"ranges must be \(n, 4\)"):
        sf.batch(R[0])
    with pytest.raises(ValueError, match="must have 4 beams"):
        sf.batch(np.ones((2, 5)))


def test_to_dict_round_trips() -> None:
    sf = ScanFeatures(12, 6.0, kind="hist+fft", bins=3, clip=4.0, min_range=0.2, hist_bins=5, fft_terms=4,
                      weights=[2.0, 0.5])
    d = sf.to_dict()
    assert d == {"n_beams": 12, "max_range": 6.0, "kind": "hist+fft", "bins": 3, "clip": 4.0, "min_range": 0.2,
                 "hist_bins": 5, "fft_terms": 4, "weights": [2.0, 0.5]}
    assert ScanFeatures(**d).to_dict() == d


@pytest.mark.parametrize(("kw", "match"), [
    ({"n_beams": 0}, "n_beams must be a positive integer"), ({"n_beams": True}, "n_beams"),
    ({"n_beams": 4.0}, "n_beams"),
    ({"max_range": 0.0}, "max_range must be a positive number"), ({"max_range": -1.0}, "max_range"),
    ({"max_range": float("inf")}, "max_range"), ({"max_range": float("nan")}, "max_range"),
    ({"clip": 0.0}, "clip must be a positive number"), ({"clip": float("inf")}, "clip"),
    ({"min_range": -0.1}, r"min_range must be in \[0, max_range\)"), ({"min_range": 8.0}, "min_range"),
    ({"min_range": float("nan")}, "min_range"),
    ({"kind": ""}, "kind must be one or more of"), ({"kind": 3}, "kind"), ({"kind": "bins+"}, "kind"),
    ({"bins": True}, r"bins must be an integer in \[1, 4\]"), ({"bins": 2.0}, "bins"), ({"bins": 5}, "bins"),
    ({"hist_bins": 0}, r"hist_bins must be an integer in \[1, 10000\]"), ({"hist_bins": 10_001}, "hist_bins"),
    ({"fft_terms": 0}, r"fft_terms must be an integer in \[1, 2\]"), ({"fft_terms": 3}, "fft_terms"),
    ({"weights": [0.0]}, "weights must be 1 positive numbers"), ({"weights": [-1.0]}, "weights"),
    ({"weights": [float("nan")]}, "weights"), ({"weights": [float("inf")]}, "weights"),
])
def test_each_setting_is_checked(kw: dict, match: str) -> None:
    args = {"n_beams": 4, "max_range": 8.0, "bins": 2, **kw}
    with pytest.raises(ValueError, match=match):
        ScanFeatures(**args)


def test_settings_at_their_limits_are_accepted() -> None:
    sf = ScanFeatures(4, 8.0, kind="+".join(KINDS), bins=4, hist_bins=10_000, fft_terms=2, min_range=7.99,
                      clip=1e-3, weights=[1e-9, 1.0, 5.0])
    assert sf.dim == 4 + 10_000 + 2 and sf.weights == [1e-9, 1.0, 5.0]
    assert ScanFeatures(1, 1e-6, bins=1).dim == 1
