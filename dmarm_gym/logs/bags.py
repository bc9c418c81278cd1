"""ROS 1 / ROS 2 bags through ``rosbags`` (optional extra ``logs``): LaserScan + a pose source.

The pose of a scan comes from ``nav_msgs/Odometry``, ``geometry_msgs/PoseStamped`` or
``PoseWithCovarianceStamped`` messages, or from TF (``tf2_msgs/TFMessage`` on ``/tf``): the
transforms from ``world_frame`` to ``base_frame`` (a chain such as map -> odom -> base_link is
composed), each interpolated at the scan's header time stamp.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from dmarm_gym.logs.base import LaserLog, LogError, NaNRangeError, interpolate_poses

SCAN_TYPE = "sensor_msgs/msg/LaserScan"
POSE_TYPES = ("nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped",
              "geometry_msgs/msg/PoseWithCovarianceStamped")
TF_TYPE = "tf2_msgs/msg/TFMessage"


def _rosbags() -> Any:
    try:
        import rosbags.highlevel  # noqa: F401
        import rosbags.typesys  # noqa: F401
    except ImportError:  # pragma: no cover - depends on the install
        raise ImportError("reading ROS bags needs the 'rosbags' package: "
                          "pip install 'dmarm-gym[logs]'") from None
    import rosbags

    return rosbags


def is_bag(path: str | os.PathLike) -> bool:
    """A ROS 1 ``.bag``, a ROS 2 bag directory (``metadata.yaml``) or a ``.db3`` / ``.mcap``."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").exists()
    return p.suffix in (".bag", ".db3", ".mcap")


def _stamp(header: Any) -> float:
    s = header.stamp
    return float(s.sec) + 1e-9 * float(s.nanosec)


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def read_bag(path: str | os.PathLike, scan_topic: str | None = None, pose_topic: str | None = None,
             base_frame: str = "base_link", world_frame: str | None = None,
             nan: str = "error", odom_topic: str | None = None) -> LaserLog:
    """Read LaserScan messages and the pose at each scan from a ROS 1 or ROS 2 bag.

    :param scan_topic: LaserScan topic; ``None``: the bag's only LaserScan topic.
    :param pose_topic: an Odometry / PoseStamped / PoseWithCovarianceStamped topic, or a TF
        topic (``/tf``); ``None``: the only pose-typed topic, else ``/tf``.
    :param base_frame: TF child frame of the robot. ``world_frame``: TF root (``None``: the
        frame at the top of ``base_frame``'s chain).
    :param nan: ``"error"`` (NaN ranges are an error naming topic and message) or ``"max"``.
    :param odom_topic: the ``nav_msgs/Odometry`` topic of the robot's odometry; ``None``: the
        only Odometry topic besides ``pose_topic``, else ``pose_topic`` itself when it is one
        (its poses are the odometry), else with TF the transform from an ``odom`` frame in the
        chain down to ``base_frame``, else none.
    :raises LogError: missing topics, wrong message types, NaN ranges, no messages.
    """
    if nan not in ("error", "max"):
        raise ValueError(f"nan must be 'error' or 'max', got {nan!r}")
    rb = _rosbags()
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    name = path.name
    if not path.exists():
        raise FileNotFoundError(str(path))
    try:
        reader = rb.highlevel.AnyReader([path], default_typestore=get_typestore(Stores.LATEST))
        reader.open()
    except Exception as exc:  # rosbags raises its own error types for corrupt bags
        raise LogError(f"{name}: not a readable ROS bag: {exc}") from None
    try:
        topics = {c.topic: c.msgtype for c in reader.connections}
        listing = ", ".join(f"{t} ({m})" for t, m in sorted(topics.items())) or "none"
        if scan_topic is None:
            scans = [t for t, m in topics.items() if m == SCAN_TYPE]
            if len(scans) != 1:
                raise LogError(f"{name}: {len(scans)} LaserScan topics; pass --scan-topic "
                               f"(topics: {listing})")
            scan_topic = scans[0]
        if scan_topic not in topics:
            raise LogError(f"{name}: scan topic {scan_topic!r} not in the bag (topics: {listing})")
        if topics[scan_topic] != SCAN_TYPE:
            raise LogError(f"{name}: scan topic {scan_topic!r} has message type "
                           f"{topics[scan_topic]}, expected {SCAN_TYPE}")
        if pose_topic is None:
            poses_t = [t for t, m in topics.items() if m in POSE_TYPES]
            if len(poses_t) == 1:
                pose_topic = poses_t[0]
            elif not poses_t and "/tf" in topics:
                pose_topic = "/tf"
            else:
                raise LogError(f"{name}: cannot choose a pose topic ({len(poses_t)} pose topics); "
                               f"pass --pose-topic (topics: {listing})")
        if pose_topic not in topics:
            raise LogError(f"{name}: pose topic {pose_topic!r} not in the bag (topics: {listing})")
        ptype = topics[pose_topic]
        if ptype not in POSE_TYPES and ptype != TF_TYPE:
            raise LogError(f"{name}: pose topic {pose_topic!r} has message type {ptype}, expected "
                           f"one of {(*POSE_TYPES, TF_TYPE)}")
        odo_types = ("nav_msgs/msg/Odometry",)
        if odom_topic is None:
            others = [t for t, m in topics.items() if m in odo_types and t != pose_topic]
            if len(others) == 1:
                odom_topic = others[0]
            elif ptype in odo_types:
                odom_topic = pose_topic
        elif odom_topic not in topics or topics[odom_topic] not in odo_types:
            raise LogError(f"{name}: odometry topic {odom_topic!r} is not a nav_msgs/Odometry "
                           f"topic of the bag (topics: {listing})")
        otimes: list[float] = []
        oposes: list[tuple[float, float, float]] = []
        times, ranges = [], []
        angles = None
        max_range = min_range = None
        ptimes, pposes = [], []
        tf: dict[tuple[str, str], list[tuple[float, float, float, float]]] = {}
        conns = [c for c in reader.connections if c.topic in (scan_topic, pose_topic, odom_topic)]
        k = 0
        for conn, _t, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == scan_topic:
                r = np.asarray(msg.ranges, dtype=float)
                if nan == "error" and np.isnan(r).any():
                    raise NaNRangeError(f"{name}: {scan_topic} message {k} has NaN ranges "
                                   f"(pass nan='max' to read them as no return)")
                a = msg.angle_min + msg.angle_increment * np.arange(r.shape[0])
                if angles is None:
                    angles, max_range, min_range = a, float(msg.range_max), float(msg.range_min)
                elif a.shape != angles.shape or not np.allclose(a, angles):
                    raise LogError(f"{name}: {scan_topic} message {k} has {r.shape[0]} beams / "
                                   f"other angles than the first ({angles.shape[0]})")
                times.append(_stamp(msg.header))
                ranges.append(np.where(np.isnan(r), np.inf, r))
                k += 1
            elif ptype == TF_TYPE:
                for tr in msg.transforms:
                    v, q = tr.transform.translation, tr.transform.rotation
                    tf.setdefault((tr.header.frame_id.lstrip("/"), tr.child_frame_id.lstrip("/")),
                                  []).append((_stamp(tr.header), v.x, v.y, _yaw(q)))
            else:
                p = msg.pose.pose if conn.msgtype != "geometry_msgs/msg/PoseStamped" else msg.pose
                pq = (p.position.x, p.position.y, _yaw(p.orientation))
                if conn.topic == odom_topic:
                    otimes.append(_stamp(msg.header))
                    oposes.append(pq)
                if conn.topic == pose_topic:
                    ptimes.append(_stamp(msg.header))
                    pposes.append(pq)
    finally:
        reader.close()
    if not times:
        raise LogError(f"{name}: no messages on scan topic {scan_topic!r}")
    T = np.asarray(times)
    if ptype == TF_TYPE:
        P = _tf_poses(tf, T, base_frame, world_frame, f"{name}: {pose_topic}")
    else:
        if not ptimes:
            raise LogError(f"{name}: no messages on pose topic {pose_topic!r}")
        P = interpolate_poses(np.asarray(ptimes), np.asarray(pposes), T)
    odo = None
    if odom_topic is not None and otimes:
        odo = interpolate_poses(np.asarray(otimes), np.asarray(oposes), T)
    elif odom_topic is None and ptype == TF_TYPE and "odom" in {f for e in tf for f in e} and world_frame != "odom":
        try:
            odo = _tf_poses(tf, T, base_frame, "odom", f"{name}: {pose_topic}")
        except LogError:
            odo = None
    assert angles is not None and max_range is not None
    return LaserLog(T, np.asarray(ranges), angles, max_range, P, odo, min_range or 0.0,
                    source=f"{name} [{scan_topic}, {pose_topic}]")


def _tf_poses(tf: dict, T: np.ndarray, base: str, world: str | None, where: str) -> np.ndarray:
    parent = {c: p for (p, c) in tf}
    if base not in parent:
        raise LogError(f"{where}: no transform with child frame {base!r} "
                       f"(frames: {sorted({f for e in tf for f in e})})")
    chain = [base]
    while chain[-1] in parent and chain[-1] != world and len(chain) < 64:
        chain.append(parent[chain[-1]])
    if world is not None and chain[-1] != world:
        raise LogError(f"{where}: frame {base!r} does not lead to {world!r} (chain {chain})")
    out = np.zeros((T.shape[0], 3))
    for child, par in zip(chain[:-1], chain[1:], strict=True):  # compose from the root down: out = par * child
        s = np.asarray(tf[(par, child)])
        e = interpolate_poses(s[:, 0], s[:, 1:], T)
        c, sn = np.cos(e[:, 2]), np.sin(e[:, 2])
        # the edge is expressed in `par`; pose of base in par = edge * (pose of base in child)
        x = e[:, 0] + c * out[:, 0] - sn * out[:, 1]
        y = e[:, 1] + sn * out[:, 0] + c * out[:, 1]
        out = np.stack([x, y, (e[:, 2] + out[:, 2] + np.pi) % (2 * np.pi) - np.pi], axis=1)
    return out


def write_bag(log: LaserLog, path: str | os.PathLike, ros: int = 2, scan_topic: str = "/scan",
              pose_topic: str = "/odom", pose_as: str = "odom") -> None:
    """Write ``log`` as a ROS 1 ``.bag`` (``ros=1``) or a ROS 2 bag directory (``ros=2``):
    LaserScan on ``scan_topic`` plus the poses as Odometry on ``pose_topic`` (``pose_as="odom"``)
    or as TF ``map -> odom -> base_link`` on ``/tf`` (``pose_as="tf"``; ``odom`` is identity)."""
    if ros not in (1, 2):
        raise ValueError(f"ros must be 1 or 2, got {ros!r}")
    if pose_as not in ("odom", "tf"):
        raise ValueError(f"pose_as must be 'odom' or 'tf', got {pose_as!r}")
    _rosbags()
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.ROS2_HUMBLE)
    if TF_TYPE not in ts.fielddefs:  # the ROS 1 store has no tf2_msgs: the same definition
        ts.register({TF_TYPE: get_typestore(Stores.ROS2_HUMBLE).fielddefs[TF_TYPE]})
    ty = ts.types
    if ros == 1:
        from rosbags.rosbag1 import Writer

        writer = Writer(Path(path))
        ser = ts.serialize_ros1
    else:
        from rosbags.rosbag2 import Writer

        writer = Writer(Path(path), version=8)
        ser = ts.serialize_cdr

    def header(t: float, frame: str) -> Any:
        sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
        stamp = ty["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
        if ros == 1:
            return ty["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return ty["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def quat(th: float) -> Any:
        return ty["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))

    Vec3, Pt = ty["geometry_msgs/msg/Vector3"], ty["geometry_msgs/msg/Point"]
    a = log.angles
    inc = float(a[1] - a[0]) if a.shape[0] > 1 else 0.0
    with writer:
        c_scan = writer.add_connection(scan_topic, SCAN_TYPE, typestore=ts)
        ptopic = "/tf" if pose_as == "tf" else pose_topic
        ptype = TF_TYPE if pose_as == "tf" else "nav_msgs/msg/Odometry"
        c_pose = writer.add_connection(ptopic, ptype, typestore=ts)
        for i in range(len(log)):
            t = float(log.times[i])
            ns = int(round(t * 1e9))
            x, y, th = (float(v) for v in log.poses[i])
            if pose_as == "odom":
                pose = ty["geometry_msgs/msg/Pose"](position=Pt(x=x, y=y, z=0.0), orientation=quat(th))
                twist = ty["geometry_msgs/msg/Twist"](linear=Vec3(x=0.0, y=0.0, z=0.0),
                                                      angular=Vec3(x=0.0, y=0.0, z=0.0))
                msg = ty["nav_msgs/msg/Odometry"](
                    header=header(t, "map"), child_frame_id="base_link",
                    pose=ty["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                    twist=ty["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))
            else:
                def tr(parent: str, child: str, px: float, py: float, pth: float, t: float = t) -> Any:
                    return ty["geometry_msgs/msg/TransformStamped"](
                        header=header(t, parent), child_frame_id=child,
                        transform=ty["geometry_msgs/msg/Transform"](
                            translation=Vec3(x=px, y=py, z=0.0), rotation=quat(pth)))
                msg = ty[TF_TYPE](transforms=[tr("map", "odom", 0.0, 0.0, 0.0),
                                              tr("odom", "base_link", x, y, th)])
            writer.write(c_pose, ns, ser(msg, ptype))
            scan = ty[SCAN_TYPE](
                header=header(t, "laser"), angle_min=float(a[0]), angle_max=float(a[-1]),
                angle_increment=inc, time_increment=0.0, scan_time=0.0,
                range_min=float(log.min_range), range_max=float(log.max_range),
                ranges=np.asarray(log.ranges[i], dtype=np.float32),
                intensities=np.zeros(0, dtype=np.float32))
            writer.write(c_scan, ns, ser(scan, SCAN_TYPE))
