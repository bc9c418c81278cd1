"""Laser defaults against docs/world.md and the boundary cases of a cast: a hit at distance 0,
a hit exactly at max_range, segments and circles at the edges of the field of view, the
circle and segment arrays of several sizes (both the compiled cast and the numpy reference)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from dmarm_gym.world.laser import Laser


@pytest.fixture(params=[False, True], ids=["compiled", "reference"])
def reference(request) -> bool:
    return request.param


def _wall(laser: Laser, a, b, tex: int = 3) -> None:
    laser.set_segments(np.array([a], float), np.array([b], float), np.array([tex]))


def test_defaults_are_the_documented_ones() -> None:
    doc = (Path(__file__).resolve().parents[1] / "docs" / "world.md").read_text(encoding="utf-8")
    m = re.search(r"`world\.laser` is a `Laser\(([^)]*)\)`", doc)
    assert m is not None
    want = {k: float(v) for k, v in (kv.split("=") for kv in m.group(1).split(", "))}
    laser = Laser()
    assert set(want) == {"fov_deg", "n_beams", "max_range", "noise_std"}
    assert laser.n_beams == want["n_beams"] and laser.angles.shape == (int(want["n_beams"]),)
    assert laser.max_range == want["max_range"] and laser.noise_std == want["noise_std"]
    half = math.radians(want["fov_deg"]) / 2
    assert laser.angles[0] == pytest.approx(-half) and laser.angles[-1] == pytest.approx(half)


def test_a_hit_exactly_at_max_range_keeps_its_texture(reference: bool) -> None:
    laser = Laser(fov_deg=90.0, n_beams=3, max_range=2.0, noise_std=0.0)
    _wall(laser, (2.0, -5.0), (2.0, 5.0), tex=4)                 # exactly max_range ahead
    r, tex = laser.cast((0.0, 0.0, 0.0), reference=reference)
    np.testing.assert_array_equal(r, [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(tex, [-1, 4, -1])              # the side beams reach 2 sqrt 2
    assert laser.last_min_range == 2.0


def test_noise_at_the_edges_of_the_range_is_clipped(reference: bool) -> None:
    """Noisy hits are clipped to [0, max_range] and keep their texture; the beams' noise comes
    in beam order from the generator (seed 3: +1.02, -1.28, +0.21 at s.d. 0.5)."""
    laser = Laser(fov_deg=90.0, n_beams=3, max_range=2.0, noise_std=0.5)
    noise = np.random.default_rng(3).normal(0.0, 0.5, 3)
    assert noise[0] > 0.1 and noise[1] < -1.0 and noise[2] > 0.1
    _wall(laser, (0.1, -5.0), (0.1, 5.0), tex=4)
    r, tex = laser.cast((0.0, 0.0, 0.0), rng=np.random.default_rng(3), reference=reference)
    d = 0.1 * math.sqrt(2.0)
    np.testing.assert_allclose(r, [d + noise[0], 0.0, d + noise[2]], rtol=1e-12)
    assert tex.tolist() == [4, 4, 4] and laser.last_min_range == 0.0
    _wall(laser, (1.4, -5.0), (1.4, 5.0), tex=4)                 # side beams hit at 1.98 m
    r, tex = laser.cast((0.0, 0.0, 0.0), rng=np.random.default_rng(3), reference=reference)
    np.testing.assert_allclose(r, [2.0, 1.4 + noise[1], 2.0], rtol=1e-12)
    assert tex.tolist() == [4, 4, 4]
    assert laser.last_min_range == pytest.approx(1.4 + noise[1])


def test_objects_at_the_edge_of_the_field_of_view(reference: bool) -> None:
    """A segment across the first (or last) beam is hit by that beam only; one just past the
    last beam is not seen."""
    laser = Laser(fov_deg=90.0, n_beams=3, max_range=5.0, noise_std=0.0)
    _wall(laser, (1.0, -0.5), (1.0, -3.0), tex=2)                # -26.6 to -71.6 degrees
    r, tex = laser.cast((0.0, 0.0, 0.0), reference=reference)
    np.testing.assert_allclose(r, [math.sqrt(2.0), 5.0, 5.0], rtol=1e-12)
    assert tex.tolist() == [2, -1, -1]
    _wall(laser, (1.0, 3.0), (1.0, 0.5), tex=2)
    r, tex = laser.cast((0.0, 0.0, 0.0), reference=reference)
    np.testing.assert_allclose(r, [5.0, 5.0, math.sqrt(2.0)], rtol=1e-12)
    assert tex.tolist() == [-1, -1, 2]
    _wall(laser, (1.0, 1.01), (1.0, 3.0), tex=2)                 # 45.3 to 71.6 degrees
    r, tex = laser.cast((0.0, 0.0, 0.0), reference=reference)
    assert tex.tolist() == [-1, -1, -1] and r.tolist() == [5.0, 5.0, 5.0]


def test_several_people_and_walls_with_their_own_textures(reference: bool) -> None:
    """Three walls and two people of different textures in one cast, ranges by hand."""
    laser = Laser(fov_deg=180.0, n_beams=5, max_range=6.0, noise_std=0.0)   # beams every 45 deg
    laser.set_segments(np.array([[3.0, -9.0], [-9.0, 2.0], [-9.0, -4.0]]),
                       np.array([[3.0, 9.0], [9.0, 2.0], [9.0, -4.0]]), np.array([1, 2, 3]))
    centres = np.array([[1.0, 1.0], [0.0, -1.0]])
    r, tex = laser.cast((0.0, 0.0, 0.0), centres=centres, radii=np.array([0.25, 0.5]),
                        circle_tex=np.array([8, 9]), reference=reference)
    # -90: person 9 at 1 m (surface 0.5); -45: wall x = 3 at 3 sqrt 2 before wall y = -4 at 4 sqrt 2
    # (person 9 is sqrt(1/2) > 0.5 off that beam);
    # 0: wall x = 3; +45: person 8 at sqrt 2 (surface sqrt 2 - 0.25); +90: wall y = 2
    np.testing.assert_allclose(r, [0.5, 3.0 * math.sqrt(2.0), 3.0, math.sqrt(2.0) - 0.25, 2.0], rtol=1e-12)
    np.testing.assert_array_equal(tex, [9, 1, 1, 8, 2])
    # the same scene again with the people swapped in the arrays: same ranges, textures follow
    r2, tex2 = laser.cast((0.0, 0.0, 0.0), centres=centres[::-1].copy(), radii=np.array([0.5, 0.25]),
                          circle_tex=np.array([9, 8]), reference=reference)
    np.testing.assert_array_equal(r2, r)
    np.testing.assert_array_equal(tex2, tex)
    # and without people: the walls behind them
    r3, tex3 = laser.cast((0.0, 0.0, 0.0), reference=reference)
    np.testing.assert_allclose(r3, [4.0, 3.0 * math.sqrt(2.0), 3.0, 2.0 * math.sqrt(2.0), 2.0], rtol=1e-12)
    np.testing.assert_array_equal(tex3, [3, 1, 1, 2, 2])


def test_more_people_than_the_scratch_buffers_hold(reference: bool) -> None:
    """Twelve people (the buffers start at 8): every one is seen on its beam."""
    laser = Laser(fov_deg=360.0, n_beams=12, max_range=5.0, noise_std=0.0)   # beams every 30 deg
    _wall(laser, (9.0, -1.0), (9.0, 1.0))
    for k in (12, 3, 12):                                        # grow, then fewer, then again
        ang = laser.angles[:k]
        centres = np.stack([2.0 * np.cos(ang), 2.0 * np.sin(ang)], axis=1)
        r, tex = laser.cast((0.0, 0.0, 0.0), centres=centres, radii=np.full(k, 0.3),
                            circle_tex=np.arange(k) + 20, reference=reference)
        np.testing.assert_allclose(r[:k], 1.7, rtol=1e-12)
        np.testing.assert_array_equal(tex[:k], np.arange(k) + 20)
        assert (tex[k:] == -1).all() and (r[k:] == 5.0).all()
