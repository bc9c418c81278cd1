"""Scan features for any laser: the simulator's bins, heading-robust descriptors, invalid readings."""

from __future__ import annotations

import numpy as np
import pytest

from dmarm_gym.world import World
from dmarm_gym.world.scan_features import ScanFeatures, bin_starts


def test_world_range_part_is_the_same_code() -> None:
    w = World(seed=1)
    for _ in range(8):
        w.step(0.4, 0.5)
    sf = ScanFeatures(w.laser.n_beams, w.laser.max_range, bins=w.config["features"]["range_bins"])
    assert np.array_equal(sf(w.scan()), w.features()[: sf.dim])


def test_invalid_readings_read_as_no_return() -> None:
    sf = ScanFeatures(6, max_range=10.0, kind="bins", bins=6, clip=5.0, min_range=0.1)
    f = sf(np.array([1.0, np.nan, np.inf, 12.0, 0.05, 2.5]))
    np.testing.assert_allclose(f, [0.2, 1.0, 1.0, 1.0, 1.0, 0.5])
    assert sf.batch(np.full((3, 6), np.nan)).shape == (3, 6)


def test_min_pooling_of_any_beam_count() -> None:
    sf = ScanFeatures(7, 8.0, bins=3)
    assert list(bin_starts(7, 3)) == [0, 2, 5]
    np.testing.assert_allclose(sf(np.array([8, 4, 2, 6, 8, 1, 8.0])), [0.5, 0.25, 0.125])


def test_histogram_and_fft_are_heading_robust_on_a_full_ring() -> None:
    rng = np.random.default_rng(0)
    r = rng.uniform(0.3, 6.0, 360)
    sf = ScanFeatures(360, 8.0, kind="bins+hist+fft", bins=36, clip=8.0)
    a, b = sf(r), sf(np.roll(r, 45))  # the robot turned 45 degrees on the spot
    np.testing.assert_allclose(a[36:], b[36:], atol=1e-12)        # histogram + FFT magnitudes
    assert not np.allclose(a[:36], b[:36])                         # the bins move
    assert sf.dim == 36 + 16 + 16 and a.min() >= 0 and a.max() <= 1
    np.testing.assert_allclose(a[36:52].sum(), 1.0)                # every beam in one interval


@pytest.mark.parametrize("kw, match", [
    ({"kind": "bins+nope"}, "kind"), ({"kind": "bins+bins"}, "kind"), ({"bins": 0}, "bins"),
    ({"bins": 11}, "bins"), ({"clip": -1.0}, "clip"), ({"min_range": 20.0}, "min_range"),
    ({"weights": [1.0, 2.0]}, "weights"), ({"fft_terms": 6}, "fft_terms"),
])
def test_bad_settings(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ScanFeatures(10, 8.0, **{"bins": 5, **kw})


def test_wrong_beam_count_is_an_error() -> None:
    with pytest.raises(ValueError, match="10 beams"):
        ScanFeatures(10, 8.0, bins=5)(np.ones(9))


def test_unused_bins_do_not_limit_the_beam_count() -> None:
    """A 6-beam laser with the log default (hist+fft): the unused 48 bins are no error."""
    sf = ScanFeatures(6, 8.0, kind="hist+fft", bins=48)
    assert sf(np.full(6, 2.0)).shape == (sf.dim,) and sf.dim == 16 + 3
    with pytest.raises(ValueError, match="bins must be"):
        ScanFeatures(6, 8.0, kind="bins+hist", bins=48)
