"""The vectorised laser agrees with pymunk's own ray queries; features are well formed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.world import LASER_FILTER, Laser, World


def _free_poses(world: World, n: int, rng: np.random.Generator) -> list[tuple[float, float, float]]:
    """Random poses inside regions, outside furniture and at least 0.3 m from every person."""
    x0, y0, x1, y1 = world.floor.bounds()
    people = world.people_positions
    out = []
    while len(out) < n:
        x, y = rng.uniform([x0, y0], [x1, y1])
        if world.floor.region_at(x, y) is None:
            continue
        if world.floor.inside_furniture(x, y, world.furniture_offsets):
            continue
        if len(people) and np.hypot(*(people - [x, y]).T).min() < 0.3:
            continue
        out.append((float(x), float(y), float(rng.uniform(-math.pi, math.pi))))
    return out


def _pymunk_ranges(world: World, pose: tuple[float, float, float]) -> np.ndarray:
    x, y, th = pose
    r = world.laser.max_range
    out = []
    for a in world.laser.angles:
        end = (x + r * math.cos(th + a), y + r * math.sin(th + a))
        q = world.space.segment_query_first((x, y), end, 0.0, LASER_FILTER)
        out.append(r if q is None else q.alpha * r)
    return np.array(out)


@pytest.mark.parametrize(
    ("floor", "laser"),
    [("office", {}), ("office_b", {}), ("office", {"fov_deg": 360.0, "n_beams": 90}),
     ("office", {"fov_deg": 60.0, "n_beams": 31, "max_range": 2.0})],
)
def test_laser_matches_pymunk_segment_query_first(floor: str, laser: dict) -> None:
    bins = min(48, laser.get("n_beams", 180))
    world = World(floor, config={"laser": laser, "features": {"range_bins": bins}}, seed=4)
    for _ in range(20):  # let the people walk somewhere
        world.step(0.0, 0.0)
    rng = np.random.default_rng(11)
    poses = _free_poses(world, 40, rng)
    people = world.people_positions
    for pose in poses:
        ours, _ = world.laser.cast(pose, people, world.people.radius, world.people.texture)
        ref = _pymunk_ranges(world, pose)
        np.testing.assert_allclose(ours, ref, atol=1e-6, err_msg=f"pose {pose}")


def test_laser_sees_people_and_reports_their_texture() -> None:
    laser = Laser(fov_deg=90.0, n_beams=9, max_range=5.0, noise_std=0.0)
    laser.set_segments(np.array([[4.0, -5.0]]), np.array([[4.0, 5.0]]), np.array([3]))
    ranges, tex = laser.cast((0.0, 0.0, 0.0), np.array([[2.0, 0.0]]), np.array([0.25]),
                             np.array([15]))
    mid = 4
    assert ranges[mid] == pytest.approx(1.75)
    assert tex[mid] == 15
    # The outermost beams (45 deg) miss the person and hit the wall at 4 / cos(45 deg).
    assert ranges[0] == pytest.approx(4.0 * math.sqrt(2.0), rel=1e-9) or ranges[0] == 5.0
    assert ranges[0] == 5.0 and tex[0] == -1  # 5.66 m is beyond max_range
    assert ranges[2] == pytest.approx(4.0 / math.cos(math.radians(22.5)))
    assert tex[2] == 3


def test_noise_is_gaussian_finite_and_clipped() -> None:
    laser = Laser(fov_deg=240.0, n_beams=180, max_range=5.6, noise_std=0.05)
    laser.set_segments(np.array([[1.0, -50.0]]), np.array([[1.0, 50.0]]), np.array([0]))
    rng = np.random.default_rng(0)
    clean, _ = laser.cast((0.0, 0.0, 0.0))
    hits = clean < 5.6
    errs = []
    for _ in range(50):
        noisy, _ = laser.cast((0.0, 0.0, 0.0), rng=rng)
        assert np.isfinite(noisy).all() and noisy.min() >= 0.0 and noisy.max() <= 5.6
        assert np.all(noisy[~hits] == 5.6)
        errs.append(noisy[hits] - clean[hits])
    errs = np.concatenate(errs)
    assert abs(errs.mean()) < 0.01
    assert 0.04 < errs.std() < 0.06


def test_laser_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError, match="fov_deg"):
        Laser(fov_deg=0.0)
    with pytest.raises(ValueError, match="n_beams"):
        Laser(n_beams=1)
    with pytest.raises(ValueError, match="max_range"):
        Laser(max_range=float("nan"))
    with pytest.raises(ValueError, match="noise_std"):
        Laser(noise_std=-0.1)
    laser = Laser()
    with pytest.raises(ValueError, match="finite"):
        laser.set_segments(np.array([[0.0, np.inf]]), np.array([[1.0, 1.0]]), np.array([0]))
    with pytest.raises(ValueError, match="non-zero length"):
        laser.set_segments(np.array([[1.0, 1.0]]), np.array([[1.0, 1.0]]), np.array([0]))
    with pytest.raises(ValueError, match="pose must be finite"):
        laser.cast((0.0, float("nan"), 0.0))
    with pytest.raises(ValueError, match="centres must be"):
        laser.cast((0.0, 0.0, 0.0), np.zeros((2, 2)), np.ones(3), np.zeros(2, dtype=int))
    # Nothing to hit: every beam returns max_range and no texture.
    ranges, tex = Laser(n_beams=5, noise_std=0.0).cast((0.0, 0.0, 0.0))
    assert np.all(ranges == 5.6) and np.all(tex == -1)


def test_features_layout_and_range() -> None:
    world = World("office", seed=0)
    f = world.features()
    assert f.shape == (64,) and world.feature_dim == 64
    assert np.isfinite(f).all() and f.min() >= 0.0 and f.max() <= 1.0
    scan, tex = world.scan(), world.scan_textures()
    edges = np.linspace(0, len(scan), 49).round().astype(int)
    pooled = [scan[a:b].min() / world.laser.max_range for a, b in zip(edges[:-1], edges[1:], strict=True)]
    np.testing.assert_allclose(f[:48], pooled)
    assert f[48:].sum() == pytest.approx(np.count_nonzero(tex >= 0) / len(scan))
    for t in range(16):
        assert f[48 + t] == pytest.approx(np.count_nonzero(tex == t) / len(scan))


def test_features_differ_between_places() -> None:
    world = World("office", seed=0, config={"people": {"enabled": False}})
    study = world.features()[48:]
    for _ in range(240):  # 0.5 m/s for 24 s: 12 m east of the dock, inside the corridor
        world.step(0.5, 0.0)
    assert world.region == "corridor"
    corridor = world.features()[48:]
    assert np.argmax(corridor) == 3 and corridor[3] > 0.5  # corridor wall texture
    assert study[3] < corridor[3] and study[0] > corridor[0]


def test_feature_config() -> None:
    w = World("office", seed=0, config={"features": {"range_bins": 24, "appearance": False}})
    assert w.feature_dim == 24 and w.features().shape == (24,)
    with pytest.raises(ValueError, match="features.range_bins"):
        World("office", config={"features": {"range_bins": 500}})
    with pytest.raises(ValueError, match="appearance_bins=8 is too small for texture id 15"):
        World("office", config={"features": {"appearance_bins": 8}})


def _brute_force(pose, a, b, centres, radii, angles, rmax):
    """Dense reference: every beam against every segment and circle."""
    x, y, th = pose
    d = np.stack([np.cos(angles + th), np.sin(angles + th)], axis=1)
    out = np.full(len(angles), rmax)
    for i, (dx, dy) in enumerate(d):
        best = np.inf
        for p, q in zip(a, b, strict=True):
            e = q - p
            den = dx * e[1] - dy * e[0]
            if den == 0.0:
                continue
            w = p - (x, y)
            t = (w[0] * e[1] - w[1] * e[0]) / den
            u = (w[0] * dy - w[1] * dx) / den
            if t >= 0.0 and 0.0 <= u <= 1.0:
                best = min(best, t)
        for c, r in zip(centres, radii, strict=True):
            f = np.array([x, y]) - c
            bb = dx * f[0] + dy * f[1]
            disc = bb * bb - (f @ f - r * r)
            if f @ f > r * r and disc >= 0.0 and -bb - math.sqrt(disc) >= 0.0:
                best = min(best, -bb - math.sqrt(disc))
        out[i] = min(best, rmax)
    return out


@pytest.mark.parametrize("fov", [240.0, 360.0, 90.0])
def test_laser_matches_brute_force_on_random_segment_soups(fov: float) -> None:
    rng = np.random.default_rng(5)
    laser = Laser(fov_deg=fov, n_beams=37, max_range=4.0, noise_std=0.0)
    for _ in range(15):
        a = rng.uniform(-5, 5, (12, 2))
        b = a + rng.uniform(-3, 3, (12, 2))
        laser.set_segments(a, b, np.arange(12) % 16)
        centres = rng.uniform(-4, 4, (3, 2))
        radii = rng.uniform(0.1, 0.5, 3)
        pose = (float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)),
                float(rng.uniform(-math.pi, math.pi)))
        ours, tex = laser.cast(pose, centres, radii, np.array([15, 15, 15]))
        ref = _brute_force(pose, a, b, centres, radii, laser.angles, 4.0)
        np.testing.assert_allclose(ours, ref, atol=1e-9)
        assert np.all((tex >= 0) == (ref < 4.0))


@pytest.mark.parametrize(
    ("floor", "laser"),
    [("office", {}), ("office_b", {}), ("office", {"fov_deg": 360.0, "n_beams": 90}),
     ("office", {"fov_deg": 60.0, "n_beams": 31, "max_range": 2.0})],
)
def test_compiled_cast_equals_numpy_reference_bit_for_bit(floor: str, laser: dict) -> None:
    bins = min(48, laser.get("n_beams", 180))
    world = World(floor, config={"laser": laser, "features": {"range_bins": bins}}, seed=2)
    rng = np.random.default_rng(3)
    x0, y0, x1, y1 = world.floor.bounds()
    for i in range(400):
        if i % 20 == 0:
            world.step(0.3, float(rng.uniform(-1.0, 1.0)))
        # anywhere, also inside furniture or people (back faces, circles around the sensor)
        pose = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)), float(rng.uniform(-4, 4)))
        people = world.people_positions + rng.normal(0.0, 0.5, world.people_positions.shape) * (i % 2)
        args = (pose, people, world.people.radius, world.people.texture)
        ranges, tex = world.laser.cast(*args, rng=np.random.default_rng(i))
        low = world.laser.last_min_range
        ref_ranges, ref_tex = world.laser.cast(*args, rng=np.random.default_rng(i), reference=True)
        np.testing.assert_array_equal(ranges, ref_ranges)
        np.testing.assert_array_equal(tex, ref_tex)
        assert low == world.laser.last_min_range == ref_ranges.min()


def test_compiled_cast_equals_reference_on_segment_soups_without_people() -> None:
    rng = np.random.default_rng(8)
    laser = Laser(fov_deg=270.0, n_beams=61, max_range=4.0, noise_std=0.0)
    for _ in range(30):
        a = rng.uniform(-5, 5, (10, 2))
        b = a + rng.uniform(-3, 3, (10, 2))
        laser.set_segments(a, b, np.arange(10), one_sided=rng.random(10) < 0.5)
        pose = (float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(-4, 4)))
        for centres in (None, np.zeros((0, 2))):
            got = laser.cast(pose, centres, np.zeros(0), np.zeros(0, dtype=np.int64))
            ref = laser.cast(pose, centres, np.zeros(0), np.zeros(0, dtype=np.int64), reference=True)
            np.testing.assert_array_equal(got[0], ref[0])
            np.testing.assert_array_equal(got[1], ref[1])


@pytest.mark.parametrize("config", [
    {}, {"laser": {"n_beams": 91}, "features": {"range_bins": 91, "appearance_bins": 20}},
    {"features": {"appearance": False, "range_bins": 7}}, {"laser": {"noise_std": 0.0}},
])
def test_compiled_features_equal_numpy_reference_bit_for_bit(config: dict) -> None:
    world = World("office", config=config, seed=1)
    rng = np.random.default_rng(0)
    for _ in range(150):
        world.step(0.4, float(rng.uniform(-1.5, 1.5)))
        got, ref = world.features(), world.features_reference()
        assert got.tobytes() == ref.tobytes()
