"""Navigation metrics as the field reports them: success and SPL from the floor geometry.

SPL (success weighted by path length, Anderson et al. 2018, as Habitat reports it) of one
episode is ``S * l / max(p, l)``: ``S`` is 1 on success, ``l`` the shortest drivable path
from the start to the goal and ``p`` the length of the path the robot took. The shortest path
comes from the floor plan, never from the map: :class:`FloorDistances` rasterises the floor's
free space (inside a region, clear of walls and furniture by the robot's radius) on a grid and
runs Dijkstra from every cell of the goal region.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from typing import Any

import numpy as np

from dmarm_gym.world.geometry import grid_graph, point_segment_distance, points_in_polygon

__all__ = ["FloorDistances", "spl"]


def spl(success: Sequence[bool], shortest: Sequence[float], taken: Sequence[float]) -> float:
    """Mean SPL over episodes: ``mean(S_i * l_i / max(p_i, l_i))``.

    :param success: per episode, whether it succeeded.
    :param shortest: per episode, the shortest path length (m, > 0).
    :param taken: per episode, the length of the path taken (m, >= 0).
    :raises ValueError: on different lengths, no episodes, or a non-finite / non-positive
        shortest length.
    """
    s = np.asarray(success, dtype=bool)
    ell = np.asarray(shortest, dtype=np.float64)
    p = np.asarray(taken, dtype=np.float64)
    if not (s.shape == ell.shape == p.shape) or s.ndim != 1:
        raise ValueError(f"success, shortest and taken must be 1-D of one length, got {s.shape}, {ell.shape}, {p.shape}")
    if s.size == 0:
        raise ValueError("spl needs at least one episode")
    if not np.all(np.isfinite(ell)) or np.any(ell <= 0):
        raise ValueError("shortest path lengths must be finite and > 0")
    if not np.all(np.isfinite(p)) or np.any(p < 0):
        raise ValueError("taken path lengths must be finite and >= 0")
    return float(np.mean(s * ell / np.maximum(p, ell)))


class FloorDistances:
    """Shortest drivable distances to a floor's regions, on a grid over the free space.

    :param floor: a :class:`dmarm_gym.world.Floor` (or a bundled name / path).
    :param cell: grid cell size (m).
    :param clearance: cells closer than this to a wall or furniture edge are not drivable (m;
        the robot's radius is 0.17 m).
    """

    def __init__(self, floor: Any, cell: float = 0.1, clearance: float = 0.2) -> None:
        from dmarm_gym.world import Floor

        self.floor = Floor.load(floor)
        if not (isinstance(cell, (int, float)) and math.isfinite(cell) and 0.02 <= cell <= 1.0):
            raise ValueError(f"cell must be a number in [0.02, 1] m, got {cell!r}")
        if not (isinstance(clearance, (int, float)) and math.isfinite(clearance) and 0 <= clearance < 1.0):
            raise ValueError(f"clearance must be a number in [0, 1) m, got {clearance!r}")
        self.cell = float(cell)
        x0, y0, x1, y1 = self.floor.bounds()
        self._x0, self._y0 = x0, y0
        self._nx = max(1, int(math.ceil((x1 - x0) / cell)))
        self._ny = max(1, int(math.ceil((y1 - y0) / cell)))
        cx = x0 + (np.arange(self._nx) + 0.5) * cell
        cy = y0 + (np.arange(self._ny) + 0.5) * cell
        pts = np.stack(np.meshgrid(cx, cy, indexing="ij"), axis=-1).reshape(-1, 2)
        region = np.full(len(pts), -1, dtype=np.int64)
        for k, r in enumerate(self.floor.regions):
            inside = points_in_polygon(pts, r.polygon) & (region < 0)
            region[inside] = k
        free = region >= 0
        for f in self.floor.furniture:
            free &= ~points_in_polygon(pts, f.polygon)
        seg_a, seg_b = self.floor.static_segments()[:2]
        idx = np.flatnonzero(free)
        for k in range(0, len(idx), 4096):
            part = idx[k:k + 4096]
            near = point_segment_distance(pts[part], seg_a, seg_b).min(axis=1) < clearance
            free[part[near]] = False
        self._pts = pts
        self._region = region
        self._free = free
        self._graph = grid_graph(free.reshape(self._nx, self._ny), self.cell)
        self._fields: dict[str, np.ndarray] = {}

    def field(self, region: str) -> np.ndarray:
        """Distance (m) from every grid cell to the nearest drivable cell of ``region``
        (inf where unreachable), shape ``(nx * ny,)``.

        :raises ValueError: unknown region (lists the floor's places) or no drivable cell in it.
        """
        if region not in self._fields:
            from scipy.sparse.csgraph import dijkstra

            if region not in self.floor.place_names:
                raise ValueError(f"unknown place {region!r}; places of {self.floor.name!r}: "
                                 f"{list(self.floor.place_names)}")
            k = self.floor.place_names.index(region)
            goals = np.flatnonzero((self._region == k) & self._free)
            if goals.size == 0:
                raise ValueError(f"place {region!r} has no drivable cell at {self.cell} m")
            dist = dijkstra(self._graph, directed=False, indices=goals, min_only=True)
            self._fields[region] = np.asarray(dist, dtype=np.float64)
        return self._fields[region]

    def free_cells(self, region: str) -> np.ndarray:
        """Centres ``(n, 2)`` of the drivable cells inside ``region``.

        :raises ValueError: unknown region.
        """
        if region not in self.floor.place_names:
            raise ValueError(f"unknown place {region!r}; places of {self.floor.name!r}: "
                             f"{list(self.floor.place_names)}")
        k = self.floor.place_names.index(region)
        return self._pts[(self._region == k) & self._free].copy()

    def _cell(self, xy: Sequence[float]) -> int:
        x, y = float(xy[0]), float(xy[1])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"position must be finite, got {xy!r}")
        i = min(max(int((x - self._x0) // self.cell), 0), self._nx - 1)
        j = min(max(int((y - self._y0) // self.cell), 0), self._ny - 1)
        k = i * self._ny + j
        if self._free[k]:
            return k
        # a position next to an obstacle: the nearest drivable cell (the robot's centre can be
        # closer to a wall than the grid's clearance)
        free = np.flatnonzero(self._free)
        d = np.hypot(self._pts[free, 0] - x, self._pts[free, 1] - y)
        return int(free[int(np.argmin(d))])

    def distance(self, xy: Sequence[float], region: str) -> float:
        """Shortest drivable distance (m) from ``xy`` to ``region`` (0 inside it; inf if cut off)."""
        k = self._cell(xy)
        if self._region[k] >= 0 and self.floor.place_names[self._region[k]] == region:
            return 0.0
        return float(self.field(region)[k])

    def travel_time(self, xy: Sequence[float], region: str | Sequence[float], speeds: Mapping[str, float],
                    default_speed: float, blocked: Collection[str] = ()) -> float:
        """Shortest driving time (s) from ``xy`` to ``region`` (a place, or a point ``(x, y)``)
        when each place has its own speed.

        :param speeds: place -> speed (m/s) driven there (e.g. the speed limit of slow places).
        :param default_speed: speed (m/s) in every other place.
        :param blocked: places that may not be driven through (no-go); ``region`` itself and the
            start's place are never blocked.
        :return: seconds (0 inside ``region``; inf if cut off).
        :raises ValueError: unknown region or place, or a speed that is not finite and > 0.
        """
        from scipy.sparse import diags
        from scipy.sparse.csgraph import dijkstra

        names = self.floor.place_names
        point = None if isinstance(region, str) else self._cell(region)
        for p in (*speeds, *blocked, *((region,) if point is None else ())):
            if p not in names:
                raise ValueError(f"unknown place {p!r}; places of {self.floor.name!r}: {list(names)}")
        vals = [default_speed, *speeds.values()]
        if not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in vals):
            raise ValueError(f"speeds must be finite and > 0, got {vals}")
        k = self._cell(xy)
        if point is None and self._region[k] >= 0 and names[self._region[k]] == region:
            return 0.0
        if point is not None and point == k:
            return 0.0
        start_place = names[self._region[k]] if self._region[k] >= 0 else None
        goal_place = names[self._region[point]] if point is not None and self._region[point] >= 0 else region
        key = (region if point is None else point, tuple(sorted(speeds.items())), float(default_speed),
               tuple(sorted(set(blocked) - {goal_place, start_place})))
        cache = self.__dict__.setdefault("_time_fields", {})
        if key not in cache:
            slowness = np.full(len(self._pts), 1.0 / float(default_speed))
            for place, v in speeds.items():
                slowness[self._region == names.index(place)] = 1.0 / float(v)
            ok = self._free.copy()
            for place in key[3]:
                ok &= self._region != names.index(place)
            keep = diags(ok.astype(np.float64))
            g = keep @ self._graph @ keep                      # no edge into a blocked cell
            w = diags(slowness)
            graph = (w @ g + g @ w) * 0.5                      # edge time: mean slowness x length
            goals = np.array([point]) if point is not None else \
                np.flatnonzero((self._region == names.index(region)) & ok)
            if goals.size == 0:
                raise ValueError(f"place {region!r} has no drivable cell at {self.cell} m")
            cache[key] = np.asarray(dijkstra(graph.tocsr(), directed=False, indices=goals, min_only=True))
        return float(cache[key][k])
