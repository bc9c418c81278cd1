"""``memory/streams.py`` by hand: the place boundaries, the route's waypoints and point counts,
the feature ranges per place, the wobble's size and the argument checks."""

from __future__ import annotations

import numpy as np
import pytest

from dmarm_gym.memory.streams import PLACES, place_at, route_arrays, route_stream

#: the route's waypoints (docstring of the module: study x < 4, corridor x < 14, rest beyond)
WAY = np.array([[1.0, 1.0], [3.0, 2.5], [4.0, 2.0], [14.0, 2.0], [15.5, 3.0], [17.0, 1.5]])


def test_place_boundaries() -> None:
    assert PLACES == ("study area", "corridor", "rest area")
    assert place_at(3.999, 0.0) == "study area" and place_at(-5.0, 9.0) == "study area"
    assert place_at(4.0, 0.0) == "corridor" and place_at(13.999, 2.0) == "corridor"
    assert place_at(14.0, 0.0) == "rest area" and place_at(99.0, -3.0) == "rest area"


def test_one_point_per_waypoint_with_a_long_step_there_and_back() -> None:
    # step_m longer than every segment: one point per segment, the waypoints, then back
    X, L, P, T = route_arrays(1, 3, seed=2, step_m=100.0, noise=0.0)
    path = np.vstack([WAY, WAY[-2::-1]])
    assert P.shape == (11, 3) and X.shape == (11, 3) and T.tolist() == [0] * 11
    wobble = P[:, :2] - path
    assert np.abs(wobble).max() < 0.05 and np.abs(wobble).max() > 0.0   # 0.1 x a cumsum of N(0, 0.03)
    assert L == [place_at(x, y) for x, y in P[:, :2]]
    # the heading points along the route: east on the corridor (both ways), first leg north-east
    assert abs(P[3, 2]) < 0.2 and abs(abs(P[8, 2]) - np.pi) < 0.2
    assert 0.3 < P[0, 2] < 1.2


def test_point_counts_follow_the_step_length() -> None:
    # segment lengths 2.5, 1.118, 10, 1.803, 2.121 m: ceil(len / 1.0) = 3, 2, 10, 2, 3 points,
    # plus the start: 21 out, 20 back; two traverses
    X, L, P, T = route_arrays(2, 4, seed=0, step_m=1.0)
    assert len(X) == len(L) == len(P) == 82
    assert T.tolist() == [0] * 41 + [1] * 41
    assert np.abs(P[20, :2] - WAY[-1]).max() < 0.05 and np.abs(P[40, :2] - WAY[0]).max() < 0.05
    assert np.abs(P[3, :2] - WAY[1]).max() < 0.05 and np.abs(P[15, :2] - WAY[3]).max() < 0.05


def test_noise_free_features_stay_within_their_place_amplitude() -> None:
    X, L, _, _ = route_arrays(1, 40, seed=3, step_m=0.05, noise=0.0)
    labs = np.array(L)
    for place, amp in zip(PLACES, (0.2, 0.12, 0.16), strict=True):
        rows = X[labs == place]
        spread = rows.max(axis=0) - rows.min(axis=0)
        assert spread.max() <= 2 * amp + 1e-12
        assert spread.max() > 0.5 * amp            # the sine does vary along the route
    # offsets in [0.25, 0.75] and amplitudes <= 0.2: never clipped without noise
    assert X.min() >= 0.05 - 1e-12 and X.max() <= 0.95 + 1e-12
    assert 0.0 < X.min() and X.max() < 1.0
    Xn, _, _, _ = route_arrays(1, 40, seed=3, step_m=0.05, noise=0.5)
    assert Xn.min() == 0.0 and Xn.max() == 1.0          # noisy features are clipped to [0, 1]
    diff = np.abs(Xn - X)
    assert 0.1 < diff.mean() < 0.6


def test_seed_none_draws_and_the_stream_equals_the_arrays() -> None:
    a = route_arrays(1, 3, seed=None, step_m=2.0)[0]
    b = route_arrays(1, 3, seed=None, step_m=2.0)[0]
    assert not np.array_equal(a, b)
    X, L, P, _ = route_arrays(1, 3, seed=8, step_m=2.0, noise=0.1)
    got = list(route_stream(1, 3, seed=8, step_m=2.0, noise=0.1))
    assert len(got) == len(X)
    for (x, lab, pose), xr, lr, pr in zip(got, X, L, P, strict=True):
        np.testing.assert_array_equal(x, xr)
        np.testing.assert_array_equal(pose, pr)
        assert lab == lr


@pytest.mark.parametrize("kw,match", [
    ({"n_traverses": 0}, "n_traverses must be an integer >= 1, got 0"),
    ({"n_traverses": True}, "n_traverses must be an integer >= 1, got True"),
    ({"n_traverses": 1.0}, "n_traverses must be an integer >= 1"),
    ({"dim": 0}, "dim must be an integer >= 1, got 0"),
    ({"dim": False}, "dim must be an integer >= 1"),
    ({"dim": 2.0}, "dim must be an integer >= 1"),
    ({"step_m": 0.0}, "step_m must be > 0, got 0.0"),
    ({"step_m": -1.0}, "step_m must be > 0"),
    ({"step_m": float("inf")}, "step_m must be > 0"),
    ({"noise": -0.1}, "noise must be >= 0, got -0.1"),
    ({"noise": float("nan")}, "noise must be >= 0"),
])
def test_bad_arguments_name_themselves(kw: dict, match: str) -> None:
    args = {"n_traverses": 1, "dim": 3, "step_m": 2.0, "noise": 0.0, **kw}
    with pytest.raises(ValueError, match=match):
        route_arrays(**args)


def test_the_smallest_valid_arguments() -> None:
    X, L, P, T = route_arrays(np.int64(1), np.int64(1), seed=0, step_m=1e9, noise=0.0)
    assert X.shape == (11, 1) and P.shape == (11, 3)


def test_defaults_are_one_traverse_of_64_features_seed_0_5_cm_steps_2_percent_noise() -> None:
    X, L, P, T = route_arrays()
    X2, L2, P2, T2 = route_arrays(1, 64, seed=0, step_m=0.05, noise=0.02)
    assert X.shape[1] == 64 and set(T.tolist()) == {0}
    np.testing.assert_array_equal(X, X2)
    np.testing.assert_array_equal(P, P2)
    assert L == L2
    assert not np.array_equal(X, route_arrays(1, 64, seed=0, step_m=0.05, noise=0.03)[0])
    assert len(X) != len(route_arrays(1, 64, seed=0, step_m=0.06, noise=0.02)[0])
    first = next(route_stream())
    np.testing.assert_array_equal(first[0], X[0])
    np.testing.assert_array_equal(first[2], P[0])


def test_noise_free_features_are_the_documented_fourier_structure() -> None:
    # the recipe: per place k an offset in [0.25, 0.75], spatial frequency (1.2, 0.25, 0.6)[k],
    # amplitude (0.2, 0.12, 0.16)[k], random 2-D frequencies and phases in [0, 2 pi), all drawn
    # once from the seed in that order; f = offset + amp * sin(scale * (freq . p) + phase)
    dim, seed = 6, 11
    X, L, P, _ = route_arrays(1, dim, seed=seed, step_m=0.5, noise=0.0)
    rng = np.random.default_rng(seed)
    offsets = rng.uniform(0.25, 0.75, size=(3, dim))
    freqs = rng.normal(size=(3, dim, 2))
    phases = rng.uniform(0, 2 * np.pi, size=(3, dim))
    scale, amp = (1.2, 0.25, 0.6), (0.2, 0.12, 0.16)
    for x, lab, (px, py, _) in zip(X, L, P, strict=True):
        k = PLACES.index(lab)
        want = offsets[k] + amp[k] * np.sin(scale[k] * (freqs[k] @ np.array([px, py])) + phases[k])
        np.testing.assert_allclose(x, want, rtol=0, atol=1e-12)
    # the heading is the direction of the (wobbly) path
    np.testing.assert_allclose(P[:, 2], np.arctan2(np.gradient(P[:, 1]), np.gradient(P[:, 0])), atol=1e-12)
