"""Hand-worked checks of the office envs' observation layout and route bookkeeping.

``envs/observation.py`` and ``envs/route.py`` are small pure modules; these tests pin their
numbers (slices, bounds, lengths, reach radii) with values worked out by hand, so that
``tools/mutation.py`` can score them quickly.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from dmarm_gym.envs.observation import MEMORY_KEYS, ObservationSpec, dict_and_flat
from dmarm_gym.envs.route import RouteTracker

ROOT = Path(__file__).resolve().parents[1]

# ---------------------------------------------------------------- observation layout

#: key -> (flat slice, low, high) for n_places=4, n_sectors=5, worked out by hand from the
#: layout in docs/env.md: entries in sorted key order
_LAYOUT = {
    "activation": ((0, 3), [0, 0, 0], [1, 1, 1]),
    "laser": ((3, 8), [0] * 5, [1] * 5),
    "mode": ((8, 11), [0, 0, 0], [1, 1, 1]),
    "novelty": ((11, 14), [0, 0, 0], [1, 1, 1]),
    "place_belief": ((14, 18), [0] * 4, [1] * 4),
    "place_confidence": ((18, 19), [0], [1]),
    "plan_ok": ((19, 20), [0], [1]),
    "progress": ((20, 21), [0], [1]),
    "speed": ((21, 23), [-1, -1], [1, 1]),
    "waypoint": ((23, 26), [-1, -1, 0], [1, 1, 1]),
}


def test_layout_slices_and_bounds_by_hand() -> None:
    spec = ObservationSpec(n_places=4, n_sectors=5)
    assert spec.size == 26
    assert spec.keys == tuple(_LAYOUT)
    low, high = [], []
    for k, ((a, b), lo, hi) in _LAYOUT.items():
        assert spec.slices[k] == slice(a, b), k
        box = spec.dict_space[k]
        assert box.dtype == np.float32 and box.shape == (b - a,)
        np.testing.assert_array_equal(box.low, lo)
        np.testing.assert_array_equal(box.high, hi)
        low += lo
        high += hi
    np.testing.assert_array_equal(spec.flat_space.low, low)
    np.testing.assert_array_equal(spec.flat_space.high, high)
    assert spec.flat_space.dtype == np.float32 and spec.flat_space.shape == (26,)


@pytest.mark.parametrize("n_places, n_sectors", [(0, 5), (4, 0), (-1, 1), (1, -3)])
def test_layout_needs_a_place_and_a_sector(n_places: int, n_sectors: int) -> None:
    with pytest.raises(ValueError, match="n_places and n_sectors must be >= 1"):
        ObservationSpec(n_places, n_sectors)


def test_the_smallest_layout() -> None:
    spec = ObservationSpec(1, 1)
    assert spec.size == 3 + 1 + 3 + 3 + 1 + 1 + 1 + 1 + 2 + 3
    assert spec.slices["laser"] == slice(3, 4)
    assert spec.slices["place_belief"] == slice(10, 11)


def test_zeros_clip_flatten_unflatten() -> None:
    spec = ObservationSpec(4, 5)
    z = spec.zeros()
    assert set(z) == set(_LAYOUT)
    for k, ((a, b), _, _) in _LAYOUT.items():
        assert z[k].dtype == np.float32 and z[k].shape == (b - a,) and not z[k].any()
    obs = {k: np.full(b - a, 2.0) for k, ((a, b), _, _) in _LAYOUT.items()}
    obs["speed"] = np.array([-3.0, 0.25])
    obs["waypoint"] = np.array([[-0.5, -7.0, -0.1]])          # any shape with the right size
    c = spec.clip(obs)
    assert all(v.dtype == np.float32 for v in c.values())
    np.testing.assert_array_equal(c["laser"], [1.0] * 5)
    np.testing.assert_array_equal(c["speed"], [-1.0, 0.25])
    np.testing.assert_array_equal(c["waypoint"], [-0.5, -1.0, 0.0])
    flat = spec.flatten(c)
    assert flat.dtype == np.float32 and flat.shape == (26,)
    np.testing.assert_array_equal(flat[21:23], [-1.0, 0.25])
    np.testing.assert_array_equal(flat[23:26], [-0.5, -1.0, 0.0])
    np.testing.assert_array_equal(flat[:21], [1.0] * 21)
    back = spec.unflatten(flat)
    for k in _LAYOUT:
        np.testing.assert_array_equal(back[k], c[k])
    back["laser"][:] = 0.5                                     # copies, not views of flat
    assert flat[3] == 1.0


def test_clip_rejects_bad_entries_and_names_them() -> None:
    spec = ObservationSpec(2, 3)
    good = {k: np.zeros(v.shape) for k, v in spec.zeros().items()}
    assert spec.clip(good)["laser"].shape == (3,)
    missing = dict(good)
    del missing["plan_ok"]
    with pytest.raises(ValueError, match="observation keys"):
        spec.clip(missing)
    with pytest.raises(ValueError, match="observation keys"):
        spec.clip({**good, "extra": np.zeros(1)})
    with pytest.raises(ValueError, match=r"'laser' has shape \(4,\), expected \(3,\)"):
        spec.clip({**good, "laser": np.zeros(4)})
    with pytest.raises(ValueError, match="'mode' contains NaN"):
        spec.clip({**good, "mode": np.array([0.0, np.nan, 0.0])})
    with pytest.raises(ValueError, match="flat observation must have length 22, got 20"):
        spec.unflatten(np.zeros(20))
    assert spec.size == 22   # 3 + 3 sectors + 3 + 3 + 2 places + 1 + 1 + 1 + 2 + 3


def test_dict_and_flat_of_two_boxes() -> None:
    from gymnasium import spaces

    boxes = {"b": spaces.Box(-2.0, 3.0, (2,), np.float32), "a": spaces.Box(0.0, 1.0, (1,), np.float32)}
    d, keys, slices, flat = dict_and_flat(boxes)
    assert keys == ("a", "b")
    assert slices == {"a": slice(0, 1), "b": slice(1, 3)}
    np.testing.assert_array_equal(flat.low, [0.0, -2.0, -2.0])
    np.testing.assert_array_equal(flat.high, [1.0, 3.0, 3.0])
    assert isinstance(d, spaces.Dict)


def test_memory_keys_are_the_documented_map_entries() -> None:
    text = (ROOT / "docs" / "env.md").read_text(encoding="utf-8")
    para = text[text.index("**Ablation.**"):]
    para = para[:para.index("(`dmarm_gym.envs.MEMORY_KEYS`)")]
    assert set(MEMORY_KEYS) == set(re.findall(r"`(\w+)`", para)) - {"use_memory_obs"}
    assert len(MEMORY_KEYS) == 5


# ---------------------------------------------------------------- route bookkeeping


def test_route_targets_lengths_and_progress_by_hand() -> None:
    # (0, 0) -> (3, 0), then the dock (3, 4): legs 3 m and 4 m
    r = RouteTracker(np.array([[0.0, 0.0], [3.0, 0.0]]), (3.0, 4.0, 1.5))
    np.testing.assert_array_equal(r.targets, [[0, 0], [3, 0], [3, 4]])
    assert r.total_length == pytest.approx(7.0)
    assert r.radius == 0.5 and r.dock_radius == 0.4              # the defaults
    assert r.remaining(0.0, 1.0) == pytest.approx(8.0)           # 1 m to the first target + 7
    assert r.fraction_done(0.0, 1.0) == 0.0                      # clipped: more than the route left
    assert r.fraction_done(0.0, 0.0) == 0.0
    assert not r.update(0.3, 0.3)                                # 0.42 m from (0, 0): reached
    assert r.index == 1
    np.testing.assert_array_equal(r.target, [3.0, 0.0])
    assert r.remaining(1.0, 0.0) == pytest.approx(6.0)           # 2 m + the 4 m leg
    assert r.fraction_done(1.0, 0.0) == pytest.approx(1.0 / 7.0)
    assert r.remaining(3.0, -2.0) == pytest.approx(6.0)          # 2 m below (3, 0), + 4
    assert not r.update(2.6, 0.0)                                # 0.4 m from (3, 0): on to the dock
    assert r.index == 2
    assert r.remaining(3.0, 1.0) == pytest.approx(3.0)           # last target: no polyline left
    assert r.fraction_done(3.0, 1.0) == pytest.approx(4.0 / 7.0)
    assert not r.update(3.0, 3.55)                               # 0.45 m: outside the 0.4 m dock radius
    assert not r.done and r.index == 2
    assert r.update(3.0, 3.65)                                   # 0.35 m: docked
    assert r.done and r.index == 2
    assert r.remaining(0.0, 0.0) == 0.0
    assert r.fraction_done(0.0, 0.0) == 1.0
    assert r.update(50.0, 50.0)                                  # stays docked
    np.testing.assert_array_equal(r.target, [3.0, 4.0])
    r.reset()
    assert r.index == 0 and not r.done
    assert r.remaining(0.0, 1.0) == pytest.approx(8.0)


def test_reach_is_inclusive_at_the_radius() -> None:
    r = RouteTracker(np.array([[0.0, 0.0], [4.0, 0.0]]), (8.0, 0.0), radius=1.0, dock_radius=2.0)
    assert not r.update(1.0 + 1e-9, 0.0) and r.index == 0
    assert not r.update(1.0, 0.0) and r.index == 1               # exactly 1 m: reached
    assert not r.update(3.0, 0.0) and r.index == 2               # 1 m short of (4, 0)
    assert not r.update(6.0 - 1e-9, 0.0)
    assert r.update(6.0, 0.0)                                    # exactly the 2 m dock radius


def test_several_targets_reached_in_one_update() -> None:
    r = RouteTracker(np.array([[0.0, 0.0], [0.2, 0.0]]), (0.3, 0.0))
    assert r.update(0.1, 0.0)                                    # all three within reach
    assert r.done and r.index == 2


def test_the_dock_is_appended_unless_the_route_ends_there() -> None:
    on = RouteTracker(np.array([[0.0, 0.0], [2.0, 0.0]]), (2.0 + 1e-7, 0.0, 0.3))
    assert on.targets.shape == (2, 2) and on.total_length == pytest.approx(2.0)
    off = RouteTracker(np.array([[0.0, 0.0], [2.0, 0.0]]), (2.0 + 1e-5, 0.0))
    assert off.targets.shape == (3, 2)
    np.testing.assert_array_equal(off.targets[-1], [2.0 + 1e-5, 0.0])
    # the reach radius of the last target is the dock radius, also when the route ends there
    assert not on.update(0.0, 0.0) and on.index == 1
    assert not on.update(2.45, 0.0)                              # 0.45 m > 0.4
    assert on.update(2.35, 0.0)


def test_an_empty_route_is_the_dock_alone() -> None:
    r = RouteTracker(np.zeros((0, 2)), (1.0, 2.0))
    np.testing.assert_array_equal(r.targets, [[1.0, 2.0]])
    assert r.total_length == 0.0
    assert r.remaining(1.0, 4.0) == pytest.approx(2.0)
    assert r.fraction_done(1.0, 4.0) == 0.0                      # no length: 0 until docked
    assert r.update(1.0, 2.3)
    assert r.fraction_done(9.0, 9.0) == 1.0


def test_route_arguments_are_checked() -> None:
    with pytest.raises(ValueError, match="finite"):
        RouteTracker(np.array([[0.0, math.nan]]), (1.0, 1.0))
    with pytest.raises(ValueError, match="finite"):
        RouteTracker(np.array([[0.0, 0.0]]), (math.inf, 1.0))
    with pytest.raises(ValueError, match="radius and dock_radius must be > 0, got 0.0, 0.4"):
        RouteTracker(np.array([[0.0, 0.0]]), (1.0, 1.0), radius=0.0)
    with pytest.raises(ValueError, match="radius and dock_radius must be > 0"):
        RouteTracker(np.array([[0.0, 0.0]]), (1.0, 1.0), dock_radius=0.0)
    with pytest.raises(ValueError, match="radius and dock_radius must be > 0"):
        RouteTracker(np.array([[0.0, 0.0]]), (1.0, 1.0), radius=-1.0)
    small = RouteTracker(np.array([[0.0, 0.0]]), (1.0, 0.0), radius=1e-9, dock_radius=1e-9)
    assert small.radius == 1e-9
