"""One entry point for every log format."""

from __future__ import annotations

import os

from dmarm_gym.logs.base import LaserLog
from dmarm_gym.logs.carmen import read_carmen


def read_log(path: str | os.PathLike, scan_topic: str | None = None, pose_topic: str | None = None,
             odom_topic: str | None = None, **kwargs) -> LaserLog:
    """Read a CARMEN log or a ROS 1 / ROS 2 bag (see :func:`read_carmen`, ``bags.read_bag``).

    ``scan_topic`` / ``pose_topic`` / ``odom_topic`` apply to bags only (a ValueError for
    CARMEN logs).
    """
    from dmarm_gym.logs.bags import is_bag

    if not os.path.exists(path):
        raise FileNotFoundError(f"log {os.fspath(path)!r} does not exist")
    if is_bag(path):
        from dmarm_gym.logs.bags import read_bag

        return read_bag(path, scan_topic=scan_topic, pose_topic=pose_topic, odom_topic=odom_topic, **kwargs)
    if scan_topic is not None or pose_topic is not None or odom_topic is not None:
        raise ValueError("--scan-topic / --pose-topic / --odom-topic apply to ROS bags only; "
                         f"{os.fspath(path)!r} is read as a CARMEN log")
    return read_carmen(path, **kwargs)
