"""Route bookkeeping for the office environments: current waypoint, docking, remaining length."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["RouteTracker"]


class RouteTracker:
    """Track progress along a floor's route (study -> corridor -> rest -> back to the dock).

    The target list is the route's waypoints followed by the dock position (unless the route
    already ends there). A waypoint counts as reached within ``radius``; the last one (the dock)
    within ``dock_radius``. The remaining length is the distance to the current target plus the
    polyline length from there to the end, so its decrease is progress in metres.

    :param route: ``(n, 2)`` waypoints.
    :param dock: dock pose ``(x, y[, theta])``.
    :param radius: reach radius of intermediate waypoints (m).
    :param dock_radius: reach radius of the final target (m).
    """

    def __init__(
        self, route: np.ndarray, dock: Sequence[float], radius: float = 0.5, dock_radius: float = 0.4
    ) -> None:
        pts = np.asarray(route, dtype=np.float64).reshape(-1, 2)
        dock_xy = np.asarray(dock, dtype=np.float64).reshape(-1)[:2]
        if pts.shape[0] == 0 or np.linalg.norm(pts[-1] - dock_xy) > 1e-6:
            pts = np.vstack([pts, dock_xy])
        if not np.all(np.isfinite(pts)):
            raise ValueError("route and dock must be finite")
        if radius <= 0 or dock_radius <= 0:
            raise ValueError(f"radius and dock_radius must be > 0, got {radius}, {dock_radius}")
        self.targets = pts
        self.radius = float(radius)
        self.dock_radius = float(dock_radius)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        # suffix[i] = polyline length from target i to the last target
        self._suffix = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
        # Python floats for the per-step queries (numpy scalars cost more than the math).
        self._xy = [tuple(p) for p in pts.tolist()]
        self._suffix_list = self._suffix.tolist()
        self._total = float(self._suffix[0])
        self.reset()

    @property
    def total_length(self) -> float:
        """Polyline length from the first target to the dock (m)."""
        return self._total

    def reset(self) -> None:
        """Start again at the first target."""
        self.index = 0
        self.done = False

    @property
    def target(self) -> np.ndarray:
        """Current target (x, y) (the dock once done)."""
        return self.targets[self.index]

    def _reach(self, i: int) -> float:
        return self.dock_radius if i == len(self.targets) - 1 else self.radius

    def update(self, x: float, y: float) -> bool:
        """Advance past every target reached from (x, y); return True once the dock is reached."""
        while not self.done:
            tx, ty = self._xy[self.index]
            if math.hypot(tx - x, ty - y) > self._reach(self.index):
                break
            if self.index == len(self.targets) - 1:
                self.done = True
            else:
                self.index += 1
        return self.done

    def remaining(self, x: float, y: float) -> float:
        """Distance still to travel along the route from (x, y) (m); 0 once docked."""
        if self.done:
            return 0.0
        tx, ty = self._xy[self.index]
        return math.hypot(tx - x, ty - y) + self._suffix_list[self.index]

    def fraction_done(self, x: float, y: float) -> float:
        """Share of the route completed, in [0, 1]."""
        total = self._total
        if total <= 0.0:
            return 1.0 if self.done else 0.0
        return float(min(max(1.0 - self.remaining(x, y) / total, 0.0), 1.0))
