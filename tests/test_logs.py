"""Real-log readers: CARMEN and ROS 1 / ROS 2 bags, written by the tests themselves."""

from __future__ import annotations

import gzip
import math

import numpy as np
import pytest

from dmarm_gym.logs import LaserLog, LogError, read_carmen, read_log, write_carmen
from dmarm_gym.world import World


@pytest.fixture(scope="module")
def sim_log() -> LaserLog:
    """A short simulated traverse (true pose, noisy odometry, 180 beams over 240 degrees)."""
    w = World(seed=3)
    T, R, P, Od = [], [], [], []
    for i in range(25):
        w.step(0.4, 0.3 * math.sin(i / 5))
        T.append(w.time)
        R.append(w.scan())
        P.append(w.pose)
        Od.append(w.odometry)
    return LaserLog(np.array(T), np.array(R), w.laser.angles, w.laser.max_range, np.array(P),
                    np.array(Od), source="sim")


def assert_same(a: LaserLog, b: LaserLog, atol: float = 0.0) -> None:
    assert len(a) == len(b) and a.n_beams == b.n_beams
    np.testing.assert_allclose(b.times, a.times, atol=atol)
    np.testing.assert_allclose(b.ranges, a.ranges, atol=atol)
    np.testing.assert_allclose(b.angles, a.angles, atol=max(atol, 1e-9))
    np.testing.assert_allclose(b.poses, a.poses, atol=max(atol, 1e-12))
    assert b.max_range == pytest.approx(a.max_range)


@pytest.mark.parametrize("name", ["sim.log", "sim.log.gz"])
def test_carmen_round_trip(sim_log: LaserLog, tmp_path, name: str) -> None:
    p = tmp_path / name
    write_carmen(sim_log, p)
    if name.endswith(".gz"):
        assert gzip.open(p, "rt").readline().startswith("#")
    back = read_log(p)
    assert_same(sim_log, back)
    np.testing.assert_allclose(back.odometry, sim_log.odometry)  # ODOM lines, interpolated at scans


def flaser(r: list[float], pose=(1.0, 2.0, 0.5), odo=(0.0, 0.0, 0.0), t=1.5) -> str:
    return (f"FLASER {len(r)} " + " ".join(map(str, r))
            + f" {pose[0]} {pose[1]} {pose[2]} {odo[0]} {odo[1]} {odo[2]} {t} host {t}")


def test_flaser_fields_and_angles(tmp_path) -> None:
    p = tmp_path / "a.log"
    p.write_text("# c\nPARAM robot_front_laser_max 8.0 0 h 0\n"
                 + flaser([1.0, 2.0, 3.0], t=1.0) + "\n"
                 + "ODOM 0 0 0 0 0 0 1.2 h 1.2\n" + flaser([4.0, 5.0, 6.0], (3.0, 4.0, -1.0), t=2.0) + "\n"
                 + "NEFF 3 0 0\n")
    log = read_carmen(p)
    assert len(log) == 2 and log.n_beams == 3 and log.max_range == 8.0
    np.testing.assert_allclose(log.angles, [-math.pi / 2, 0.0, math.pi / 2])  # odd count: ends included
    np.testing.assert_allclose(log.poses[1], [3.0, 4.0, -1.0])
    np.testing.assert_allclose(log.times, [1.0, 2.0])


def test_truepos_is_interpolated_at_scan_times(tmp_path) -> None:
    p = tmp_path / "t.log"
    p.write_text(flaser([1.0, 1.0], t=1.0) + "\n" + "TRUEPOS 0 0 0 0 0 0 0.0 h 0\n"
                 + "TRUEPOS 2 4 0.2 0 0 0 2.0 h 0\n" + flaser([1.0, 1.0], t=1.5) + "\n")
    log = read_carmen(p)  # "auto": TRUEPOS wins over the laser line's pose
    np.testing.assert_allclose(log.poses[:, :2], [[1.0, 2.0], [1.5, 3.0]])
    assert read_carmen(p, pose="scan").poses[0, 0] == 1.0


@pytest.mark.parametrize("text, match", [
    ("FLASER 3 1.0 2.0 3.0 1 2 0.5 0 0 0\n", r"a\.log:1: FLASER line truncated"),
    ("# ok\n" + "FLASER 3 1.0 nan 3.0 1 2 0.5 0 0 0 1.0 h 1.0\n", r"a\.log:2: FLASER has NaN ranges"),
    ("FLASER 3 1.0 x 3.0 1 2 0.5 0 0 0 1.0 h 1.0\n", r"a\.log:1: FLASER ranges: not a number"),
    ("PARAM a b\nODOM 0 0 0 0 0 0 1 h 1\n", r"no FLASER or ROBOTLASER1 lines"),
    ("hello world\n", r"a\.log:1: not a CARMEN message"),
    ("FLASER 2 1 1 0 0 0 0 0 0 1 h 1\nFLASER 3 1 1 1 0 0 0 0 0 0 2 h 2\n", r"a\.log:2: FLASER has 3 beams"),
    ("ODOM 0 0\n", r"a\.log:1: ODOM line truncated"),
])
def test_bad_carmen_logs_name_the_line(tmp_path, text: str, match: str) -> None:
    p = tmp_path / "a.log"
    p.write_text(text)
    with pytest.raises(LogError, match=match):
        read_carmen(p)


def test_robotlaser1_with_truepos_and_no_odom_lines_has_the_laser_pose_as_odometry(tmp_path) -> None:
    """A simulator-style log: TRUEPOS is the truth, the ROBOTLASER1 robot pose the odometry."""
    def rl1(pose, t):
        x, y, th = pose
        return (f"ROBOTLASER1 0 -1.5 3.0 1.0 8.0 0.01 0 3 1 2 3 0 {x} {y} {th} {x} {y} {th} "
                f"0 0 0 0 0 {t} h {t}")
    p = tmp_path / "s.log"
    p.write_text("TRUEPOS 0 0 0 0 0 0 0.0 h 0\n" + rl1((5.0, 5.0, 1.0), 1.0) + "\n"
                 + "TRUEPOS 2 4 0.2 0 0 0 2.0 h 0\n" + rl1((6.0, 5.5, 1.1), 2.0) + "\n")
    log = read_carmen(p)
    np.testing.assert_allclose(log.poses[:, :2], [[1.0, 2.0], [2.0, 4.0]])
    np.testing.assert_allclose(log.odometry, [[5.0, 5.0, 1.0], [6.0, 5.5, 1.1]])
    assert read_carmen(p, pose="scan").odometry is None        # the laser pose is the pose there


def test_flaser_odometry_fields_left_at_zero_are_no_odometry(tmp_path) -> None:
    p = tmp_path / "z.log"
    p.write_text(flaser([1.0, 1.0], (1.0, 2.0, 0.5), t=1.0) + "\n" + flaser([1.0, 1.0], (2.0, 2.0, 0.5), t=2.0) + "\n")
    assert read_carmen(p).odometry is None
    p.write_text(p.read_text() + "ODOM 0 0 0 0 0 0 1.0 h 1\nODOM 1 0 0 0 0 0 2.0 h 2\n")
    np.testing.assert_allclose(read_carmen(p).odometry, [[0, 0, 0], [1, 0, 0]])   # ODOM lines instead


def test_repeated_time_stamps_take_truepos_and_odom_in_file_order(tmp_path) -> None:
    """Stamps printed with too few digits (all equal): the pose lines above each scan count."""
    p = tmp_path / "t.log"
    p.write_text("TRUEPOS 1 2 0.1 0 0 0 1e9 h 1e9\nODOM 5 5 0 0 0 0 1e9 h 1e9\n"
                 + flaser([1.0, 1.0], t=1e9) + "\n" + "TRUEPOS 3 4 0.2 0 0 0 1e9 h 1e9\n"
                 + flaser([1.0, 1.0], t=1e9) + "\n")
    log = read_carmen(p)
    np.testing.assert_allclose(log.poses, [[1, 2, 0.1], [3, 4, 0.2]])


def test_nan_policy_max_reads_no_return(tmp_path) -> None:
    p = tmp_path / "n.log"
    p.write_text(flaser([1.0, float("nan"), 3.0]) + "\n")
    assert np.isinf(read_carmen(p, nan="max").ranges[0, 1])


def test_truncated_gzip_is_a_clear_error(sim_log: LaserLog, tmp_path) -> None:
    p = tmp_path / "c.log.gz"
    write_carmen(sim_log, p)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(LogError, match="truncated or corrupt"):
        read_carmen(p)


def test_topics_are_for_bags_only(sim_log: LaserLog, tmp_path) -> None:
    p = tmp_path / "a.log"
    write_carmen(sim_log, p)
    with pytest.raises(ValueError, match="ROS bags only"):
        read_log(p, scan_topic="/scan")
    with pytest.raises(FileNotFoundError):
        read_log(tmp_path / "missing.log")


# ---------------------------------------------------------------------------- bags
rosbags = pytest.importorskip("rosbags")
from dmarm_gym.logs.bags import read_bag, write_bag  # noqa: E402


@pytest.mark.parametrize("ros, pose_as", [(1, "odom"), (2, "odom"), (1, "tf"), (2, "tf")])
def test_bag_round_trip(sim_log: LaserLog, tmp_path, ros: int, pose_as: str) -> None:
    p = tmp_path / ("s.bag" if ros == 1 else "s2")
    write_bag(sim_log, p, ros=ros, pose_as=pose_as)
    back = read_log(p)
    assert_same(sim_log, back, atol=1e-5)  # float32 ranges, ns stamps, quaternion yaw
    assert "/scan" in back.source
    # the robot's odometry: the Odometry pose topic itself, or TF's odom -> base_link edge
    np.testing.assert_allclose(back.odometry, back.poses, atol=1e-9)


def test_bag_errors_name_the_topic(sim_log: LaserLog, tmp_path) -> None:
    p = tmp_path / "s.bag"
    write_bag(sim_log, p, ros=1)
    with pytest.raises(LogError, match=r"scan topic '/laser' not in the bag.*/scan"):
        read_bag(p, scan_topic="/laser")
    with pytest.raises(LogError, match=r"scan topic '/odom' has message type nav_msgs/msg/Odometry"):
        read_bag(p, scan_topic="/odom")
    with pytest.raises(LogError, match=r"pose topic '/scan' has message type sensor_msgs/msg/LaserScan"):
        read_bag(p, pose_topic="/scan")
    q = tmp_path / "tf.bag"
    write_bag(sim_log, q, ros=1, pose_as="tf")
    with pytest.raises(LogError, match=r"no transform with child frame 'base_footprint'"):
        read_bag(q, base_frame="base_footprint")
    with pytest.raises(LogError, match="not a readable ROS bag"):
        (tmp_path / "junk.bag").write_bytes(b"not a bag")
        read_bag(tmp_path / "junk.bag")


def test_bag_nan_ranges_are_an_error(sim_log: LaserLog, tmp_path) -> None:
    bad = sim_log.subset(slice(0, 5))
    bad.ranges[3, 7] = np.nan
    p = tmp_path / "n.bag"
    write_bag(bad, p, ros=1)
    with pytest.raises(LogError, match=r"/scan message 3 has NaN ranges"):
        read_bag(p)
    assert np.isinf(read_bag(p, nan="max").ranges[3, 7])
