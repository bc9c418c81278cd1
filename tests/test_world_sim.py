"""World stepping: determinism, collisions by kind, odometry vs true pose, config errors."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

from dmarm_gym.world import Floor, World


def _box(dock: list[float], furniture: list[dict] | None = None,
         people: list[dict] | None = None, size: tuple[float, float] = (6.0, 4.0)) -> Floor:
    """An empty rectangular room (default 6 x 4 m) for controlled experiments."""
    w, h = size
    room = [[0, 0], [w, 0], [w, h], [0, h], [0, 0]]
    return Floor.from_dict({
        "name": "box",
        "walls": [{"points": room, "texture": 0}],
        "furniture": furniture or [],
        "regions": [{"name": "room", "polygon": room}],
        "dock": dock,
        "route": [[1.0, 2.0], [5.0, 2.0]],
        "people": people or [],
    }, source="box.json")


def _drive(world: World, n: int, v: float = 0.5, omega: float = 0.0) -> dict[str, int]:
    total = {"wall": 0, "furniture": 0, "person": 0}
    for _ in range(n):
        info = world.step(v, omega)
        for k, c in info.collisions.items():
            total[k] += c
    return total


def _trajectory(world: World, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    poses, people, scans = [], [], []
    for i in range(n):
        world.step(0.4, 0.6 * math.sin(0.05 * i))
        poses.append(world.pose)
        people.append(world.people_positions)
        scans.append(world.scan())
    return np.array(poses), np.array(people), np.array(scans)


def test_same_seed_same_people_and_scans() -> None:
    a = _trajectory(World("office", seed=7), 80)
    b = _trajectory(World("office", seed=7), 80)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    c = World("office", seed=8)
    people_c = _trajectory(c, 80)[1]
    assert people_c.shape != a[1].shape or not np.allclose(people_c, a[1])
    # reset(seed) on a used world reproduces a fresh world with that seed.
    c.reset(seed=7)
    d = _trajectory(c, 80)
    for x, y in zip(a, d, strict=True):
        np.testing.assert_array_equal(x, y)


def test_people_walk_within_speed_limits_and_stay_off_obstacles() -> None:
    world = World("office", seed=3)
    assert 3 <= sum(1 for g in world.people.group if g == 0) <= 6
    track = []
    for _ in range(300):
        world.step(0.0, 0.0)
        track.append(world.people_positions)
    track = np.array(track)
    speed = np.hypot(*np.diff(track, axis=0).transpose(2, 0, 1)) / 0.1
    assert speed.max() <= 1.2 + 1e-6
    assert speed.mean() > 0.1  # they do move
    for p in track[-1]:
        assert world.floor.region_at(*p) is not None
        assert not world.floor.inside_furniture(*p, world.furniture_offsets)


def test_study_people_step_into_the_aisle_from_behind_desks() -> None:
    world = World("office", seed=0, config={"people": {"count": {"study": 6, "corridor": 0,
                                                                   "rest": 0}}})
    track = []
    for _ in range(600):
        world.step(0.0, 0.0)
        track.append(world.people_positions)
    track = np.array(track)
    behind = (track[..., 1] < 1.4) | (track[..., 1] > 6.6)        # back lanes behind the desks
    aisle = (track[..., 1] > 3.3) & (track[..., 1] < 4.7)         # the robot's route
    assert behind.any() and aisle.any()
    # At least one person goes from behind a desk to the aisle within a minute.
    assert any(behind[:, i].any() and aisle[np.argmax(behind[:, i]):, i].any()
               for i in range(track.shape[1]))


def test_seed_moves_small_furniture_only() -> None:
    a, b = World("office", seed=1), World("office", seed=2)
    jitter = np.array([f.jitter > 0 for f in a.floor.furniture])
    assert np.all(a.furniture_offsets[~jitter] == 0.0)
    assert not np.allclose(a.furniture_offsets[jitter], b.furniture_offsets[jitter])
    assert np.abs(a.furniture_offsets).max() <= 0.1
    off = World("office", seed=1, config={"furniture_jitter": False}).furniture_offsets
    assert np.all(off == 0.0)


def test_wall_contact_counted_once_while_pushing() -> None:
    world = World(_box([1.0, 2.0, math.pi]), seed=0)
    total = _drive(world, 60)
    assert total == {"wall": 1, "furniture": 0, "person": 0}
    x = world.pose[0]
    assert 0.16 <= x <= 0.18  # resting against the wall, not through it
    assert abs(world.velocity[0]) < 0.05  # achieved speed is ~0 while pushing
    # Back off and hit it again: a second, new contact.
    _drive(world, 10, v=-0.1)
    assert _drive(world, 20)["wall"] == 1


def test_furniture_and_person_contacts_by_kind() -> None:
    desk = [{"name": "desk", "kind": "desk", "rect": [3.0, 2.0, 0.6, 1.2], "texture": 1}]
    world = World(_box([1.0, 2.0, 0.0], furniture=desk), seed=0)
    assert _drive(world, 60) == {"wall": 0, "furniture": 1, "person": 0}
    assert world.pose[0] == pytest.approx(3.0 - 0.3 - 0.17, abs=0.01)

    person = [{"name": "p", "count": [1, 1], "speed": [0.5, 0.5], "dwell": [1000, 1000],
               "goals": [[3.0, 2.0], [3.5, 2.0]]}]
    world = World(_box([1.0, 2.0, 0.0], people=person), seed=0)
    total = _drive(world, 60)
    assert total["person"] == 1 and total["wall"] == 0 and total["furniture"] == 0


def test_true_pose_is_exact_and_odometry_drifts() -> None:
    world = World("office", seed=0, config={"people": {"enabled": False}})
    x0, y0, _ = world.pose
    for _ in range(20):
        world.step(0.5, 0.0)
    x, y, th = world.pose
    # 2 s at 0.5 m/s, minus the one-substep motor lag (dt / substeps) when starting from rest.
    lag = 0.1 / world.config["substeps"]
    assert (x, y, th) == pytest.approx((x0 + 0.5 * (2.0 - lag), y0, 0.0), abs=1e-9)
    assert world.time == pytest.approx(2.0)
    assert world.velocity == pytest.approx((0.5, 0.0), abs=1e-9)
    err_short = math.dist(world.odometry[:2], world.pose[:2])
    assert err_short > 1e-4
    for i in range(200):
        world.step(0.3, 0.4 * math.sin(0.1 * i))
    err_long = math.dist(world.odometry[:2], world.pose[:2])
    assert err_long > err_short


def test_noise_free_odometry_tracks_the_true_pose() -> None:
    def odometry_error(odometry: dict) -> float:
        cfg = {"odometry": odometry, "people": {"enabled": False}}
        world = World(_box([10.0, 10.0, 0.0], size=(20.0, 20.0)), config=cfg, seed=0)
        for i in range(150):
            assert sum(world.step(0.3, 0.5 * math.sin(0.08 * i)).collisions.values()) == 0
        assert math.dist(world.pose[:2], (10.0, 10.0)) > 1.0
        return math.dist(world.odometry[:2], world.pose[:2])

    clean = odometry_error({"trans_noise": 0.0, "rot_noise": 0.0, "rot_per_m": 0.0})
    noisy = odometry_error({})
    # Without noise only the substep discretisation separates them (a few millimetres).
    assert clean < 5e-3
    assert noisy > 10 * clean


def test_turning_in_place_and_command_clipping() -> None:
    world = World("office", seed=0, config={"people": {"enabled": False}})
    assert world.clip_command(1.0, 9.0) == (0.5, 1.5)
    assert world.clip_command(0.01, 0.0) == (0.05, 0.0)
    assert world.clip_command(0.0, -9.0) == (0.0, -1.5)
    assert world.clip_command(-1.0, 0.0) == (-0.1, 0.0)
    x, y, _ = world.pose
    for _ in range(10):
        world.step(0.0, 1.0)
    assert world.pose == pytest.approx((x, y, 1.0), abs=1e-9)
    assert world.velocity == pytest.approx((0.0, 1.0), abs=1e-9)
    no_reverse = World("office", seed=0, config={"robot": {"v_reverse": 0.0}})
    assert no_reverse.clip_command(-0.3, 0.0) == (0.0, 0.0)


def test_bad_commands_raise_and_change_nothing() -> None:
    world = World("office", seed=0)
    pose, t = world.pose, world.time
    with pytest.raises(ValueError, match="v must be finite"):
        world.step(float("nan"), 0.0)
    with pytest.raises(ValueError, match="omega must be finite"):
        world.step(0.1, float("inf"))
    with pytest.raises(TypeError, match="v must be a real number"):
        world.step("fast", 0.0)  # type: ignore[arg-type]
    assert world.pose == pose and world.time == t


@pytest.mark.parametrize(
    ("config", "exc", "needle"),
    [
        ({"lazer": {}}, ValueError, "unknown config key 'lazer'"),
        ({"laser": {"beams": 10}}, ValueError, "unknown config key laser.'beams'"),
        ({"laser": {"n_beams": 1}}, ValueError, "laser.n_beams"),
        ({"laser": {"max_range": float("nan")}}, ValueError, "laser.max_range"),
        ({"laser": {"noise_std": "big"}}, TypeError, "laser.noise_std"),
        ({"substeps": 2.5}, ValueError, "substeps must be an integer"),
        ({"robot": {"v_min": 0.6}}, ValueError, "robot.v_min must be <= robot.v_max"),
        ({"people": {"count": {"kitchen": 2}}}, ValueError, "unknown people group 'kitchen'"),
        ({"people": {"count": {"study": -1}}}, ValueError, "people.count['study']"),
        ({"robot": 3}, TypeError, "config key 'robot' must be a dict"),
    ],
)
def test_bad_config_is_rejected(config: dict, exc: type, needle: str) -> None:
    with pytest.raises(exc) as err:
        World("office", config=config, seed=0)
    assert needle in str(err.value)


def test_default_config_is_a_copy_and_region_tracks_pose() -> None:
    cfg = World.default_config()
    cfg["laser"]["n_beams"] = 3
    assert World.default_config()["laser"]["n_beams"] == 180
    world = World("office", seed=0)
    assert world.region == "study area"
    assert world.scan().shape == world.laser.angles.shape == (180,)
    with pytest.raises(TypeError, match="seed"):
        world.reset(seed=1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="seed must be >= 0"):
        world.reset(seed=-3)
    assert world.region == "study area" and world.time == 0.0


def test_attentive_people_stop_in_front_of_the_robot() -> None:
    person = [{"name": "p", "count": [1, 1], "speed": [0.8, 0.8], "dwell": [0.5, 0.5],
               "goals": [[4.5, 2.0], [1.3, 2.0]]}]
    floor = _box([1.0, 2.0, 0.0], people=person)

    def run(people_cfg: dict) -> tuple[int, float]:
        world = World(floor, config={"people": people_cfg}, seed=0)
        hits, gap = 0, math.inf
        for _ in range(100):
            hits += world.step(0.0, 0.0).collisions["person"]
            gap = min(gap, float(np.hypot(*(world.people_positions[0] - world.pose[:2])))
                      - 0.22 - 0.17)
        return hits, gap

    hits, gap = run({"yield_gap": 0.0})
    assert hits >= 1 and gap < 0.01          # default: people walk into the robot
    hits, gap = run({"yield_gap": 0.3})
    assert hits == 0 and 0.2 < gap < 0.3     # they stop about 0.3 m short
    hits, _ = run({"yield_gap": 0.3, "attentive": 0.0})
    assert hits >= 1                         # inattentive people do not


@pytest.mark.parametrize("floor", ["office", "office_b"])
def test_compiled_people_velocities_equal_numpy_reference_bit_for_bit(floor: str) -> None:
    groups = Floor.load(floor).people
    counts = {g.name: max(0, min(len(g.goals) - 4, 8)) for g in groups}   # > 8 people: sums
    world = World(floor, config={"people": {"count": counts}}, seed=5)
    rng = np.random.default_rng(0)
    for t in range(300):
        world.step(0.3, float(rng.uniform(-1.0, 1.0)))
        people = world.people
        pos = world.people_positions
        if t % 3 == 0:                       # crowd them so that they push each other
            pos = pos + rng.normal(0.0, 0.3, pos.shape)
        robot = None if t % 7 == 0 else (world.pose[0] + rng.normal(0.0, 0.5), world.pose[1])
        a, b = copy.deepcopy(people), copy.deepcopy(people)
        gap = 0.5 if t % 5 else 0.0
        np.testing.assert_array_equal(a.velocities(pos, 0.1, robot, 0.17, gap),
                                      b.velocities_reference(pos, 0.1, robot, 0.17, gap))
        for key in ("leg_time", "dwell", "target", "goal"):
            np.testing.assert_array_equal(getattr(a, key), getattr(b, key))


@pytest.mark.parametrize("clone", ["pickle", "deepcopy"])
def test_copied_world_continues_identically(clone: str) -> None:
    world = World("office", seed=0)
    for _ in range(10):
        world.step(0.3, 0.1)
    other = pickle.loads(pickle.dumps(world)) if clone == "pickle" else copy.deepcopy(world)
    for i in range(40):
        a, b = world.step(0.4, 0.5 * math.sin(i / 5)), other.step(0.4, 0.5 * math.sin(i / 5))
        assert a == b
        assert world.pose == other.pose
        np.testing.assert_array_equal(world.scan(), other.scan())
        np.testing.assert_array_equal(world.people_positions, other.people_positions)

