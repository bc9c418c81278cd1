"""Laser on tiny scenes with ranges computed by hand (both the compiled cast and the numpy
reference), and each parameter check with its own message."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.world.laser import Laser


def _wall(laser: Laser, a, b, tex: int = 3, one_sided: bool | None = None) -> None:
    laser.set_segments(np.array([a], float), np.array([b], float), np.array([tex]),
                       None if one_sided is None else np.array([one_sided]))


@pytest.fixture(params=[False, True], ids=["compiled", "reference"])
def reference(request) -> bool:
    return request.param


def test_a_wall_ahead_gives_d_over_cos_and_misses_beyond_max_range(reference: bool) -> None:
    laser = Laser(fov_deg=90.0, n_beams=5, max_range=2.5, noise_std=0.0)
    np.testing.assert_allclose(laser.angles, np.deg2rad([-45, -22.5, 0, 22.5, 45]))
    _wall(laser, (2.0, -5.0), (2.0, 5.0), tex=3)
    r, tex = laser.cast((0.0, 0.0, 0.0), reference=reference)
    c = 2.0 / math.cos(math.radians(22.5))
    np.testing.assert_allclose(r, [2.5, c, 2.0, c, 2.5], rtol=1e-12)
    np.testing.assert_array_equal(tex, [-1, 3, 3, 3, -1])
    assert laser.last_min_range == pytest.approx(2.0)


def test_the_sensor_heading_and_position_move_the_scan(reference: bool) -> None:
    laser = Laser(fov_deg=90.0, n_beams=3, max_range=5.0, noise_std=0.0)
    _wall(laser, (-5.0, 3.0), (5.0, 3.0), tex=1)          # a wall along y = 3
    r, _ = laser.cast((1.0, 1.0, math.pi / 2), reference=reference)
    np.testing.assert_allclose(r, [2.0 * math.sqrt(2), 2.0, 2.0 * math.sqrt(2)], rtol=1e-12)
    r, tex = laser.cast((1.0, 1.0, -math.pi / 2), reference=reference)   # facing away
    np.testing.assert_array_equal(r, [5.0, 5.0, 5.0])
    np.testing.assert_array_equal(tex, [-1, -1, -1])
    assert laser.last_min_range == 5.0


def test_a_person_in_front_of_the_wall_is_seen_with_its_texture(reference: bool) -> None:
    laser = Laser(fov_deg=90.0, n_beams=5, max_range=5.0, noise_std=0.0)
    _wall(laser, (2.0, -5.0), (2.0, 5.0), tex=3)
    r, tex = laser.cast((0.0, 0.0, 0.0), centres=np.array([[1.5, 0.0]]), radii=np.array([0.5]),
                        circle_tex=np.array([7]), reference=reference)
    # only the central beam passes within 0.5 of the centre (22.5 deg: 1.5 sin 22.5 = 0.57)
    c = 2.0 / math.cos(math.radians(22.5))
    np.testing.assert_allclose(r, [2.0 * math.sqrt(2), c, 1.0, c, 2.0 * math.sqrt(2)], rtol=1e-12)
    np.testing.assert_array_equal(tex, [3, 3, 7, 3, 3])


def test_circles_out_of_reach_or_around_the_sensor_are_ignored(reference: bool) -> None:
    laser = Laser(fov_deg=90.0, n_beams=3, max_range=2.0, noise_std=0.0)
    _wall(laser, (9.0, -1.0), (9.0, 1.0))
    far = laser.cast((0.0, 0.0, 0.0), centres=np.array([[2.6, 0.0]]), radii=np.array([0.5]),
                     circle_tex=np.array([7]), reference=reference)
    np.testing.assert_array_equal(far[0], [2.0, 2.0, 2.0])
    near = laser.cast((0.0, 0.0, 0.0), centres=np.array([[2.4, 0.0]]), radii=np.array([0.5]),
                      circle_tex=np.array([7]), reference=reference)
    assert near[0][1] == pytest.approx(1.9) and near[1][1] == 7
    inside = laser.cast((0.0, 0.0, 0.0), centres=np.array([[0.1, 0.0]]), radii=np.array([0.5]),
                        circle_tex=np.array([7]), reference=reference)
    np.testing.assert_array_equal(inside[1], [-1, -1, -1])


def test_back_faces_of_one_sided_segments_are_skipped(reference: bool) -> None:
    laser = Laser(fov_deg=90.0, n_beams=3, max_range=5.0, noise_std=0.0)
    _wall(laser, (2.0, -1.0), (2.0, 1.0), one_sided=True)     # sensor on its left: a back face
    r, tex = laser.cast((0.0, 0.0, 0.0), reference=reference)
    np.testing.assert_array_equal(tex, [-1, -1, -1])
    _wall(laser, (2.0, 1.0), (2.0, -1.0), one_sided=True)     # the front face
    r, tex = laser.cast((0.0, 0.0, 0.0), reference=reference)
    assert r[1] == pytest.approx(2.0) and tex[1] == 3
    _wall(laser, (2.0, -1.0), (2.0, 1.0), one_sided=False)    # two-sided: always seen
    assert laser.cast((0.0, 0.0, 0.0), reference=reference)[0][1] == pytest.approx(2.0)


def test_360_degree_scan_wraps_behind_the_robot(reference: bool) -> None:
    laser = Laser(fov_deg=360.0, n_beams=4, max_range=5.0, noise_std=0.0)
    np.testing.assert_allclose(laser.angles, [-math.pi, -math.pi / 2, 0.0, math.pi / 2])
    _wall(laser, (-2.0, -1.0), (-2.0, 1.0), tex=2)             # straddles the +-pi seam
    r, tex = laser.cast((0.0, 0.0, 0.0), reference=reference)
    np.testing.assert_allclose(r, [2.0, 5.0, 5.0, 5.0], rtol=1e-12)
    np.testing.assert_array_equal(tex, [2, -1, -1, -1])
    r, _ = laser.cast((0.0, 0.0, math.pi), reference=reference)   # now it is straight ahead
    np.testing.assert_allclose(r, [5.0, 5.0, 2.0, 5.0], rtol=1e-12)


def test_the_nearest_of_two_walls_wins(reference: bool) -> None:
    laser = Laser(fov_deg=10.0, n_beams=2, max_range=9.0, noise_std=0.0)
    laser.set_segments(np.array([[3.0, -1.0], [1.5, -1.0]]), np.array([[3.0, 1.0], [1.5, 1.0]]),
                       np.array([4, 5]))
    r, tex = laser.cast((0.0, 0.0, 0.0), reference=reference)
    np.testing.assert_allclose(r, 1.5 / math.cos(math.radians(5.0)), rtol=1e-12)
    np.testing.assert_array_equal(tex, [5, 5])


def test_noise_is_added_to_hits_clipped_and_misses_stay_at_max_range(reference: bool) -> None:
    laser = Laser(fov_deg=90.0, n_beams=5, max_range=2.5, noise_std=0.3)
    _wall(laser, (2.0, -5.0), (2.0, 5.0))
    r, _ = laser.cast((0.0, 0.0, 0.0), rng=np.random.default_rng(1), reference=reference)
    noise = np.random.default_rng(1).normal(0.0, 0.3, 5)
    c = 2.0 / math.cos(math.radians(22.5))
    clean = np.array([2.5, c, 2.0, c, 2.5])
    expect = np.clip(clean + noise, 0.0, 2.5)
    expect[[0, 4]] = 2.5
    np.testing.assert_allclose(r, expect, rtol=1e-12)


@pytest.mark.parametrize(("kw", "message"), [
    ({"fov_deg": 0.0}, "laser fov_deg must be in"), ({"fov_deg": 360.5}, "laser fov_deg must be in"),
    ({"n_beams": 1}, "laser n_beams must be an integer >= 2"),
    ({"n_beams": 3.0}, "laser n_beams must be an integer >= 2"),
    ({"max_range": 0.0}, "laser max_range must be in"), ({"max_range": -1.0}, "laser max_range must be in"),
    ({"max_range": 1000.0}, "laser max_range must be in"),
    ({"noise_std": -0.01}, "laser noise_std must be in"),
    ({"max_range": 0.5, "noise_std": 0.5}, "laser noise_std must be in"),
])
def test_each_laser_parameter_check_has_its_own_message(kw: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Laser(**kw)


def test_parameter_edges_that_are_accepted() -> None:
    assert Laser(fov_deg=360.0, n_beams=2, max_range=999.0, noise_std=0.0).n_beams == 2
    assert Laser(max_range=0.5, noise_std=0.49).max_range == 0.5
    assert Laser(n_beams=np.int64(3)).angles.shape == (3,)
    assert Laser(fov_deg=0.5, n_beams=2).angles[1] == pytest.approx(math.radians(0.25))


def test_bad_segments_poses_and_circles_are_rejected() -> None:
    laser = Laser(fov_deg=90.0, n_beams=3, max_range=5.0)
    with pytest.raises(ValueError, match="same number of segments"):
        laser.set_segments(np.zeros((2, 2)), np.ones((2, 2)), np.array([1]))
    with pytest.raises(ValueError, match="same number of segments"):
        laser.set_segments(np.zeros((2, 2)), np.ones((1, 2)), np.array([1, 1]))
    with pytest.raises(ValueError, match="finite"):
        laser.set_segments(np.array([[0.0, np.nan]]), np.ones((1, 2)), np.array([1]))
    with pytest.raises(ValueError, match="finite"):
        laser.set_segments(np.zeros((1, 2)), np.array([[np.inf, 0.0]]), np.array([1]))
    with pytest.raises(ValueError, match="non-zero length"):
        laser.set_segments(np.ones((1, 2)), np.ones((1, 2)), np.array([1]))
    with pytest.raises(ValueError, match="one flag per segment"):
        laser.set_segments(np.zeros((1, 2)), np.ones((1, 2)), np.array([1]), np.array([True, False]))
    with pytest.raises(ValueError, match="one flag per segment"):
        laser.set_segments(np.zeros((2, 2)), np.ones((2, 2)), np.array([1, 1]), np.array([True]))
    _wall(laser, (2.0, -1.0), (2.0, 1.0))
    for pose in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.0, 0.0, math.nan)):
        with pytest.raises(ValueError, match="pose must be finite"):
            laser.cast(pose)
    with pytest.raises(ValueError, match="centres must be"):
        laser.cast((0.0, 0.0, 0.0), centres=np.zeros((2, 2)), radii=np.ones(1), circle_tex=np.ones(2))
    with pytest.raises(ValueError, match="centres must be"):
        laser.cast((0.0, 0.0, 0.0), centres=np.zeros((1, 2)), radii=np.ones(1), circle_tex=np.ones(2))


def test_many_people_at_once_are_all_seen(reference: bool) -> None:
    laser = Laser(fov_deg=360.0, n_beams=72, max_range=5.0, noise_std=0.0)
    _wall(laser, (9.0, -1.0), (9.0, 1.0))
    ang = np.arange(24) * (2 * np.pi / 24)                     # 24 people on a 2 m circle
    centres = np.stack([2.0 * np.cos(ang), 2.0 * np.sin(ang)], axis=1)
    tex = np.arange(24) + 10
    r, t = laser.cast((0.0, 0.0, 0.0), centres=centres, radii=np.full(24, 0.2), circle_tex=tex,
                      reference=reference)
    beam_angles = np.arctan2(np.sin(laser.angles), np.cos(laser.angles))
    for k in range(24):                                      # the beam straight at person k
        i = int(np.argmin(np.abs(np.angle(np.exp(1j * (beam_angles - ang[k]))))))
        assert r[i] == pytest.approx(1.8) and t[i] == tex[k]


def test_a_noise_free_laser_draws_nothing_from_the_rng(reference: bool) -> None:
    # the world passes its own generator: a laser without noise must leave its stream alone
    laser = Laser(fov_deg=90.0, n_beams=5, max_range=2.5, noise_std=0.0)
    _wall(laser, (2.0, -5.0), (2.0, 5.0))
    rng = np.random.default_rng(4)
    r, _ = laser.cast((0.0, 0.0, 0.0), rng=rng, reference=reference)
    assert rng.random() == np.random.default_rng(4).random()
    assert r[2] == 2.0


def test_a_circle_wider_than_a_metre_within_range_is_seen(reference: bool) -> None:
    # radius 2 m, centre 4 m ahead: the surface is 2 m away (reach is max_range + radius, not a ratio)
    laser = Laser(fov_deg=10.0, n_beams=2, max_range=5.0, noise_std=0.0)
    r, tex = laser.cast((0.0, 0.0, 0.0), centres=np.array([[4.0, 0.0]]), radii=np.array([2.0]),
                        circle_tex=np.array([7]), reference=reference)
    c = 4.0 * math.cos(math.radians(5.0)) - math.sqrt(4.0 - (4.0 * math.sin(math.radians(5.0))) ** 2)
    np.testing.assert_allclose(r, [c, c], rtol=1e-12)
    np.testing.assert_array_equal(tex, [7, 7])
