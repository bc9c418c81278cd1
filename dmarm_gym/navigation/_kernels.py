"""Compiled nearest-segment search of :meth:`dmarm_gym.navigation.planner.Polyline.carrot`.

The pure-pursuit carrot projects the robot on every segment of a ~50-point path each step;
with numpy that is a dozen calls on tiny arrays. The kernel does the same float64
operations in the same order (no ``fastmath``), so the carrot is unchanged bit for bit
(``tests/test_navigation_planner.py`` compares it with the numpy formulas).
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, nogil=True)
def nearest_segment(ax, ay, vx, vy, len2, x, y):  # pragma: no cover - compiled
    """``(i, t_i)``: the last segment within 1e-12 m^2 of the nearest one to ``(x, y)`` and
    the clipped projection parameter on it."""
    n = ax.shape[0]
    best = math.inf
    for k in range(n):
        t = ((x - ax[k]) * vx[k] + (y - ay[k]) * vy[k]) / len2[k]
        t = t if t > 0.0 else 0.0
        t = t if t < 1.0 else 1.0
        dx = ax[k] + t * vx[k] - x
        dy = ay[k] + t * vy[k] - y
        d2 = dx * dx + dy * dy
        if d2 < best:
            best = d2
    lim = best + 1e-12
    for k in range(n - 1, -1, -1):
        t = ((x - ax[k]) * vx[k] + (y - ay[k]) * vy[k]) / len2[k]
        t = t if t > 0.0 else 0.0
        t = t if t < 1.0 else 1.0
        dx = ax[k] + t * vx[k] - x
        dy = ay[k] + t * vy[k] - y
        if dx * dx + dy * dy <= lim:
            return k, t
    return n - 1, 0.0      # unreachable for finite input
