"""Follow a planned topological path with progress that only moves forward.

Stored locations of episodic neurons are running means of the poses at which they won, so a
path through the map is a polyline that jitters: consecutive nodes can step back by a few
decimetres, and the node nearest the robot changes every few steps. Re-planning from the
nearest node on every control step (what :func:`navigate_to` did first) then makes the carrot
jump between paths that start by going backwards, and the robot dithers on the spot.

:class:`PathFollower` commits to one path and keeps an arc-length ``progress`` along it that
never decreases: each step it projects the robot only onto the stretch of the polyline just
ahead of the last progress, and steers to the first point beyond that whose straight-line
distance from the robot is at least the lookahead (classic pure pursuit), so back-steps of
the polyline shorter than the lookahead are skipped. It re-plans from the node nearest the
robot when the robot is farther than ``replan_distance`` from the path, or when progress has
not grown for ``stall_time`` seconds.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Hashable, Sequence

import numpy as np

from dmarm_gym.navigation import _kernels
from dmarm_gym.navigation.planner import TopoPlanner

__all__ = ["PathFollower"]


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


class PathFollower:
    """Pure pursuit along a committed path on a :class:`TopoPlanner`'s map.

    :param planner: the planner (its graph is the frozen or current map).
    :param goal: goal node id.
    :param lookahead: distance (m) from the robot to the carrot.
    :param window: how far (m of path) ahead of the last progress the robot is projected.
    :param replan_distance: re-plan when the robot is farther than this (m) from the path.
    :param stall_time: re-plan when progress has not grown by 0.1 m for this long (s).
    """

    def __init__(
        self,
        planner: TopoPlanner,
        goal: Hashable,
        lookahead: float = 0.75,
        window: float = 3.0,
        replan_distance: float = 1.5,
        stall_time: float = 8.0,
    ) -> None:
        if goal not in planner.graph:
            raise ValueError(f"goal node {goal!r} not in the map")
        self.planner = planner
        self.goal = goal
        self.lookahead = _positive("lookahead", lookahead)
        self.window = _positive("window", window)
        self.replan_distance = _positive("replan_distance", replan_distance)
        self.stall_time = _positive("stall_time", stall_time)
        self.path: list[Hashable] | None = None
        self.points = np.zeros((0, 2))
        self.progress = 0.0
        self.replans = 0
        self._cum = np.zeros(1)
        self._pts_src: np.ndarray | None = None      # the arrays _pts_list / _cums were made of
        self._pts_list: list[list[float]] = []
        self._cum_src: np.ndarray | None = None
        self._cums: list[float] = []
        self._best = -math.inf
        self._best_time = 0.0

    # -- planning ---------------------------------------------------------------------------
    def replan(self, position: Sequence[float], time: float = 0.0, start: Hashable | None = None) -> bool:
        """Plan from ``start`` (default: the node nearest ``position``); False if unreachable."""
        planner = self.planner
        if start is None or start not in planner.graph:
            start = planner.nearest_node(position)
        path = None if start is None else planner.plan_to_node(start, self.goal)
        self.replans += 1
        self._best, self._best_time = -math.inf, float(time)
        if path is None:
            self.path, self.points = None, np.zeros((0, 2))
            return False
        pts = planner.path_positions(path)
        goal_pos = planner.position(self.goal)
        if goal_pos is not None and (pts.shape[0] == 0 or not np.array_equal(pts[-1], goal_pos)):
            pts = np.vstack([pts, goal_pos])
        x, y = float(position[0]), float(position[1])
        if pts.shape[0] >= 2:
            # start at the robot and join the path after the segment nearest to it, so the path
            # has no leg back to a start node that lies behind the robot
            a, v = pts[:-1], np.diff(pts, axis=0)
            len2 = np.einsum("ij,ij->i", v, v)
            t = ((x - a[:, 0]) * v[:, 0] + (y - a[:, 1]) * v[:, 1]) / np.where(len2 > 0, len2, 1.0)
            np.clip(t, 0.0, 1.0, out=t)
            d = np.hypot(a[:, 0] + t * v[:, 0] - x, a[:, 1] + t * v[:, 1] - y)
            near = np.cumsum(np.hypot(v[:, 0], v[:, 1])) <= self.window + float(d[0])  # look near the start only
            near[0] = True
            k = int(np.argmin(np.where(near, d, np.inf)))
            pts = pts[k + 1:]
        self.path = list(path)
        self.points = np.vstack([[x, y], pts])
        seg = np.hypot(*np.diff(self.points, axis=0).T)
        self._cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.progress = 0.0
        return True

    # -- following --------------------------------------------------------------------------
    def _project(self, x: float, y: float) -> tuple[float, float]:
        """(arc length, distance) of the robot's projection on the path near the progress
        (compiled; :meth:`_project_reference` is the numpy version, the same floats)."""
        pts, cum = self.points, self._cum
        if pts.shape[0] >= 2 and pts.ndim == 2 and pts.dtype == np.float64 and cum.dtype == np.float64:
            s, d, k = _kernels.project(pts, cum, float(self.progress), float(self.window), float(x), float(y))
            if k >= 0:
                return max(s, self.progress), d
        return self._project_reference(x, y)

    def _project_reference(self, x: float, y: float) -> tuple[float, float]:
        """:meth:`_project` with numpy calls (the reference of the compiled version)."""
        pts, cum = self.points, self._cum
        if pts.shape[0] == 1:
            return 0.0, math.hypot(pts[0, 0] - x, pts[0, 1] - y)
        lo = max(int(np.searchsorted(cum, self.progress, side="right")) - 1, 0)
        hi = min(int(np.searchsorted(cum, self.progress + self.window, side="right")), len(pts) - 1)
        lo = min(lo, hi - 1)                 # progress at the end of the path: its last segment
        a = pts[lo:hi]
        v = pts[lo + 1:hi + 1] - a
        len2 = np.einsum("ij,ij->i", v, v)
        t = np.where(len2 > 0, ((x - a[:, 0]) * v[:, 0] + (y - a[:, 1]) * v[:, 1]) / np.where(len2 > 0, len2, 1.0), 0.0)
        np.clip(t, 0.0, 1.0, out=t)
        d = np.hypot(a[:, 0] + t * v[:, 0] - x, a[:, 1] + t * v[:, 1] - y)
        k = int(np.argmin(d))
        s = cum[lo + k] + t[k] * math.sqrt(len2[k])
        return max(float(s), self.progress), float(d[k])

    def _point_list(self) -> list[list[float]]:
        """``points`` as Python floats (the same doubles; float arithmetic on them rounds as
        numpy's does), made again when ``points`` is replaced."""
        if self._pts_src is not self.points:
            self._pts_list = self.points.tolist()
            self._pts_src = self.points
        return self._pts_list

    def _cum_list(self) -> list[float]:
        """``_cum`` as Python floats, made again when ``_cum`` is replaced."""
        if self._cum_src is not self._cum:
            self._cums = self._cum.tolist()
            self._cum_src = self._cum
        return self._cums

    def _carrot(self, x: float, y: float) -> np.ndarray:
        """First path point past the progress at least ``lookahead`` from (x, y) (else the end)."""
        L = self.lookahead
        pts = self._point_list()
        i = max(bisect.bisect_right(self._cum_list(), self.progress) - 1, 0)
        for j in range(i + 1, len(pts)):
            if math.hypot(pts[j][0] - x, pts[j][1] - y) >= L:
                # the crossing of the circle of radius L on segment j-1 -> j
                a, b = pts[j - 1], pts[j]
                dx, dy = b[0] - a[0], b[1] - a[1]
                fx, fy = a[0] - x, a[1] - y
                qa = dx * dx + dy * dy
                qb = 2.0 * (fx * dx + fy * dy)
                qc = fx * fx + fy * fy - L * L
                disc = qb * qb - 4.0 * qa * qc
                if qa > 0 and disc >= 0 and qc <= 0:
                    u = (-qb + math.sqrt(disc)) / (2.0 * qa)
                    u = min(max(u, 0.0), 1.0)
                    return np.array([a[0] + u * dx, a[1] + u * dy])
                return np.array(b)
        return np.array(pts[-1])

    def _carrot_reference(self, x: float, y: float) -> np.ndarray:
        """:meth:`_carrot` on the numpy arrays (the reference of the list version)."""
        pts, cum, L = self.points, self._cum, self.lookahead
        i = max(int(np.searchsorted(cum, self.progress, side="right")) - 1, 0)
        for j in range(i + 1, len(pts)):
            if math.hypot(pts[j, 0] - x, pts[j, 1] - y) >= L:
                a, b = pts[j - 1], pts[j]
                dx, dy = b[0] - a[0], b[1] - a[1]
                fx, fy = a[0] - x, a[1] - y
                qa = dx * dx + dy * dy
                qb = 2.0 * (fx * dx + fy * dy)
                qc = fx * fx + fy * fy - L * L
                disc = qb * qb - 4.0 * qa * qc
                if qa > 0 and disc >= 0 and qc <= 0:
                    u = (-qb + math.sqrt(disc)) / (2.0 * qa)
                    u = min(max(u, 0.0), 1.0)
                    return np.array([a[0] + u * dx, a[1] + u * dy])
                return b.copy()
        return pts[-1].copy()

    def waypoint(self, position: Sequence[float], time: float = 0.0) -> np.ndarray | None:
        """The carrot to steer to from ``position`` at simulated ``time`` (None: no path).

        Re-plans first when there is no path yet, the robot left the path or progress stalled.
        """
        x, y = float(position[0]), float(position[1])
        if self.path is None and not self.replan((x, y), time):
            return None
        s, off = self._project(x, y)
        if off > self.replan_distance or float(time) - self._best_time > self.stall_time:
            if not self.replan((x, y), time):
                return None
            s, off = self._project(x, y)
        self.progress = s
        if s > self._best + 0.1:
            self._best, self._best_time = s, float(time)
        return self._carrot(x, y)

    @property
    def remaining(self) -> float:
        """Path length (m) left after the progress."""
        return float(self._cum[-1] - self.progress) if self.path is not None else math.inf
