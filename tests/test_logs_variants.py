"""experiments.logs_variants: the log variants of docs/real_logs.md read back as written."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.experiments import logs as L
from dmarm_gym.experiments.logs_variants import make_variant, parse_variant, write_variant
from dmarm_gym.logs import LaserLog, read_log


@pytest.fixture()
def log() -> LaserLog:
    rng = np.random.default_rng(0)
    n, b = 12, 181
    t = np.arange(n, dtype=float)
    poses = np.column_stack([0.5 * t, 0.1 * t, 0.05 * t])
    R = rng.uniform(0.5, 7.0, (n, b))
    R[:, :10] = 50.0                                # no return, written as the max range
    return LaserLog(t, R, np.linspace(-math.pi / 2, math.pi / 2, b), 50.0, poses, poses.copy())


def test_a_combined_variant_reads_back(log: LaserLog, tmp_path) -> None:
    v, how = make_variant(log, "every=2,beams=90,fov=270,maxrange=5,invalid=0,truepos=0.05")
    assert how["laser"] == "ROBOTLASER1" and v.max_range == 5.0 and len(v) == 6
    assert math.degrees(v.fov) == pytest.approx(270.0, abs=2.5) and 130 <= v.n_beams <= 136
    p = tmp_path / "v.log.gz"
    write_variant(v, how, p)
    back = read_log(p)
    assert back.n_beams == v.n_beams and back.max_range == 5.0
    np.testing.assert_allclose(back.poses, log.poses[::2], atol=1e-5)          # TRUEPOS: the truth
    assert np.abs(back.odometry - back.poses).max() > 0.05                      # the noisy odometry
    assert (back.ranges == 0).any()                                             # invalid as 0 ...
    sf = L.make_features(back)
    np.testing.assert_array_equal(sf.clean(back.ranges) == sf.clip, (back.ranges == 0) | (back.ranges >= 5.0))


def test_flaser_variant_and_nan_convention(log: LaserLog, tmp_path) -> None:
    v, how = make_variant(log, "invalid=nan,noise=0.05")
    assert how["laser"] == "FLASER"
    p = tmp_path / "f.log"
    write_variant(v, how, p)
    back = read_log(p, nan="max")
    assert np.isinf(back.ranges[:, :10]).all() and back.n_beams == 181
    np.testing.assert_allclose(back.poses, log.poses, atol=1e-5)


@pytest.mark.parametrize("spec", ["beams", "colour=3", "invalid=7", "odom=yes"])
def test_bad_terms(log: LaserLog, spec: str) -> None:
    with pytest.raises(ValueError):
        make_variant(log, spec) if "=" in spec and spec.split("=")[0] in ("invalid", "odom") else parse_variant(spec)


def test_pairwise_measures_in_blocks_equal_one_block(monkeypatch) -> None:
    """Long logs: the 1-NN reference and the revisit mask work in row blocks (bounded memory)."""
    rng = np.random.default_rng(1)
    X, P = rng.random((50, 6)), np.column_stack([rng.uniform(0, 5, (50, 2)), rng.uniform(-3, 3, 50)])
    whole = L.nn_reference(X[:30], P[:30], X[30:], chunk=1000), L.revisits(P, 30)
    monkeypatch.setattr(L, "CHUNK", 3)
    np.testing.assert_array_equal(L.nn_reference(X[:30], P[:30], X[30:], chunk=3), whole[0])
    np.testing.assert_array_equal(L.revisits(P, 30), whole[1])
    assert whole[1].any() and not whole[1].all()


def test_odometry_bias_is_fitted_on_the_mapped_scans_and_undone(log: LaserLog) -> None:
    """A systematic odometry error (3 % scale, 0.012 rad/m drift): fitted on known poses and
    corrected, the odometry's increments are the poses' again."""
    from dmarm_gym.memory.localize import _increments

    P = np.column_stack([np.cumsum(np.full(40, 0.8)), np.sin(np.arange(40) / 4.0), np.cos(np.arange(40) / 3.0)])
    bias = {"scale": 1.03, "turn_scale": 1.03, "drift": 0.012}
    Q = L.correct_odometry(P, bias)
    assert np.abs(_increments(Q) - _increments(P)).max() > 0.01
    fit = L.odometry_bias(P, Q)
    assert fit["scale"] == pytest.approx(1 / 1.03, abs=1e-6) and fit["turn_scale"] == pytest.approx(1 / 1.03, abs=1e-3)
    np.testing.assert_allclose(_increments(L.correct_odometry(Q, fit)), _increments(P), atol=1e-3)
    assert L.odometry_bias(P[:3], Q[:3]) is None                           # too little travel to fit
    assert L.odometry_bias(P, P) == pytest.approx({"scale": 1.0, "turn_scale": 1.0, "drift": 0.0}, abs=1e-12)
    opts = L.localizer_options(P, Q)
    assert opts[L.BIAS_KEY]["scale"] == pytest.approx(1 / 1.03, abs=1e-5)
    assert opts["trans_noise"] < L.localizer_options(P, Q, calibrate=False)["trans_noise"]
    assert L.BIAS_KEY not in L.localizer_options(P, L.perturb_odometry(P, 0.05, seed=0))   # noise, no bias
    assert L.BIAS_KEY not in L.localizer_options(P, P)                                     # exact odometry
    with pytest.raises(ValueError, match="scale, turn_scale, drift"):
        L.correct_odometry(P, {"scale": 1.0})
