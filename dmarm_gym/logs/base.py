"""The in-memory form of a 2-D laser log."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class LogError(ValueError):
    """A log file that cannot be read: the message names the file and the line or topic."""


class NaNRangeError(LogError):
    """NaN ranges in a log read with ``nan="error"`` (the message names the first line / message)."""


@dataclass
class LaserLog:
    """Laser scans with the robot pose at each scan.

    :param times: ``(n,)`` time stamps of the scans (s, as written in the log).
    :param ranges: ``(n, beams)`` ranges in metres as logged: invalid readings are kept as the
        log wrote them (max range, 0, inf); ``dmarm_gym.world.scan_features`` maps them.
    :param angles: ``(beams,)`` beam angles in the robot frame (rad, counter-clockwise).
    :param max_range: the laser's maximum range (m); readings at or beyond it are no return.
    :param poses: ``(n, 3)`` pose ``(x, y, theta)`` of each scan (corrected / true pose).
    :param odometry: ``(n, 3)`` odometry pose at each scan, or ``None``.
    :param min_range: readings below it are invalid (ROS ``range_min``; CARMEN: 0).
    :param source: where it came from (file name, topics), for messages.
    """

    times: np.ndarray
    ranges: np.ndarray
    angles: np.ndarray
    max_range: float
    poses: np.ndarray
    odometry: np.ndarray | None = None
    min_range: float = 0.0
    source: str = "<log>"

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float).reshape(-1)
        self.ranges = np.asarray(self.ranges, dtype=float)
        self.angles = np.asarray(self.angles, dtype=float).reshape(-1)
        self.poses = np.asarray(self.poses, dtype=float)
        n = self.times.shape[0]
        if self.ranges.ndim != 2 or self.ranges.shape[0] != n:
            raise LogError(f"{self.source}: ranges must be (n={n}, beams), got {self.ranges.shape}")
        if self.angles.shape != (self.ranges.shape[1],):
            raise LogError(f"{self.source}: {self.angles.shape[0]} beam angles for "
                           f"{self.ranges.shape[1]} beams")
        if self.poses.shape != (n, 3):
            raise LogError(f"{self.source}: poses must be (n={n}, 3), got {self.poses.shape}")
        if not np.isfinite(self.poses).all():
            raise LogError(f"{self.source}: non-finite poses")
        if self.odometry is not None:
            self.odometry = np.asarray(self.odometry, dtype=float)
            if self.odometry.shape != (n, 3):
                raise LogError(f"{self.source}: odometry must be (n={n}, 3), got {self.odometry.shape}")
        if not (np.isfinite(self.max_range) and self.max_range > 0):
            raise LogError(f"{self.source}: max_range must be a positive number, got {self.max_range!r}")
        self.max_range = float(self.max_range)
        self.min_range = float(self.min_range)

    def __len__(self) -> int:
        return int(self.times.shape[0])

    @property
    def n_beams(self) -> int:
        """Beams per scan."""
        return int(self.ranges.shape[1])

    @property
    def fov(self) -> float:
        """Field of view (rad): first to last beam plus one beam spacing."""
        if self.n_beams < 2:
            return 0.0
        return float(abs(self.angles[-1] - self.angles[0]) * self.n_beams / (self.n_beams - 1))

    def subset(self, index: np.ndarray | slice) -> LaserLog:
        """The scans at ``index`` (a copy)."""
        odo = None if self.odometry is None else self.odometry[index].copy()
        return LaserLog(self.times[index].copy(), self.ranges[index].copy(), self.angles.copy(),
                        self.max_range, self.poses[index].copy(), odo, self.min_range, self.source)


def interpolate_poses(t_src: np.ndarray, poses: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Poses at times ``t`` by linear interpolation of ``(x, y)`` and of unwrapped ``theta``
    (clamped to the first / last pose outside the source's time span)."""
    order = np.argsort(t_src, kind="stable")
    ts, P = t_src[order], poses[order]
    th = np.unwrap(P[:, 2])
    out = np.empty((t.shape[0], 3))
    out[:, 0] = np.interp(t, ts, P[:, 0])
    out[:, 1] = np.interp(t, ts, P[:, 1])
    out[:, 2] = (np.interp(t, ts, th) + np.pi) % (2 * np.pi) - np.pi
    return out
