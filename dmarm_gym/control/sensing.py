"""Laser summaries for the behaviours: sector minimum ranges and a wall-line estimate.

Angles are in the robot frame (radians, 0 = ahead, positive = left). Non-finite ranges
(``inf`` = no return) and ranges above ``cap`` count as ``cap``; NaN is rejected.
"""

from __future__ import annotations

import math

import numpy as np

from dmarm_gym.control import _kernels

#: Sector bounds in degrees, ``name: (low, high)``; beams with ``low <= angle < high``.
SECTORS: dict[str, tuple[float, float]] = {
    "right": (-115.0, -65.0),
    "front_right": (-65.0, -20.0),
    "front": (-20.0, 20.0),
    "front_left": (20.0, 65.0),
    "left": (65.0, 115.0),
}


def check_scan(ranges: np.ndarray, angles: np.ndarray, angles_ok: bool = False,
               values_ok: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Validate a scan: 1-D float arrays of equal length, no NaN, ranges >= 0, finite angles.

    :param angles_ok: skip the finiteness test of ``angles`` (the caller validated this beam
        layout before).
    :param values_ok: skip the ``ranges >= 0`` test (the caller makes it, e.g.
        ``SectorSummary(..., validate=True)``).
    """
    ranges = np.asarray(ranges, dtype=np.float64)
    angles = np.asarray(angles, dtype=np.float64)
    if ranges.ndim != 1 or ranges.size == 0:
        raise ValueError(f"ranges must be a non-empty 1-D array, got shape {ranges.shape}")
    if angles.shape != ranges.shape:
        raise ValueError(f"angles must have the shape of ranges {ranges.shape}, got {angles.shape}")
    if not values_ok and not (ranges >= 0).all():   # one pass; NaN fails the comparison too
        if np.isnan(ranges).any():
            raise ValueError("ranges contain NaN")
        raise ValueError("ranges must be >= 0")
    if not angles_ok and not np.isfinite(angles).all():
        raise ValueError("angles must be finite")
    return ranges, angles


class SectorSummary:
    """Minimum range per sector, with the sector masks cached per beam layout.

    :param cap: distances above this (and ``inf``) are reported as ``cap`` (m).
    :param sectors: ``{name: (low_deg, high_deg)}``; defaults to :data:`SECTORS`.
    """

    def __init__(self, cap: float = 3.0, sectors: dict[str, tuple[float, float]] | None = None
                 ) -> None:
        if not (isinstance(cap, (int, float)) and math.isfinite(cap) and cap > 0):
            raise ValueError(f"cap must be a positive finite number, got {cap!r}")
        self.cap = float(cap)
        self.sectors = dict(SECTORS if sectors is None else sectors)
        for name, (lo, hi) in self.sectors.items():
            if not hi > lo:
                raise ValueError(f"sector {name!r}: need low < high, got ({lo}, {hi})")
        self._key: bytes | None = None
        self._idx: dict[str, np.ndarray] = {}
        # Fast path when every sector is a non-empty run of consecutive beams: one
        # ``minimum.reduceat`` over ``[lo, hi)`` at the run boundaries ``starts`` (relative to
        # lo); sector k is the minimum of the pieces ``parts[k]``.
        self._runs: tuple[int, int, np.ndarray, list[tuple[str, list[int]]]] | None = None
        self.cos = self.sin = self.deg = np.zeros(0)   #: trig of the last beam layout
        self._windows: dict[tuple, tuple[bytes | None, np.ndarray]] = {}

    def _masks(self, angles: np.ndarray, key: bytes | None = None) -> dict[str, np.ndarray]:
        if key is None:
            key = angles.tobytes()
        if key != self._key:
            self.cos, self.sin = np.cos(angles), np.sin(angles)
            self.deg = np.degrees(np.arctan2(self.sin, self.cos))
            self._idx = {n: np.flatnonzero((self.deg >= lo) & (self.deg < hi))
                         for n, (lo, hi) in self.sectors.items()}
            self._runs = self._plan_runs(self._idx)
            self._key = key
        return self._idx

    def window_beams(self, side: str, window: tuple[float, float] = (40.0, 140.0)) -> np.ndarray:
        """Indices of the beams of the last layout inside ``window`` (degrees) on ``side``, as
        :func:`wall_estimate` selects them (cached per layout)."""
        key = (side, window)
        got = self._windows.get(key)
        if got is None or got[0] != self._key:
            deg = self.deg
            if side == "right":
                ix = np.flatnonzero((deg <= -window[0]) & (deg >= -window[1]))
            else:
                ix = np.flatnonzero((deg >= window[0]) & (deg <= window[1]))
            got = (self._key, ix)
            self._windows[key] = got
        return got[1]

    @staticmethod
    def _plan_runs(idx: dict[str, np.ndarray]
                   ) -> tuple[int, int, np.ndarray, list[tuple[str, list[int]]]] | None:
        spans = {}
        for name, ix in idx.items():
            if ix.size == 0 or ix[-1] - ix[0] + 1 != ix.size:
                return None                 # empty or not consecutive: generic path
            spans[name] = (int(ix[0]), int(ix[-1]) + 1)
        lo = min(a for a, _ in spans.values())
        hi = max(b for _, b in spans.values())
        cuts = sorted({a for a, _ in spans.values()} | {b for _, b in spans.values()} - {hi})
        parts = [(name, [k for k, c in enumerate(cuts) if a <= c < b])
                 for name, (a, b) in spans.items()]
        return lo, hi, np.array(cuts, dtype=np.intp) - lo, parts

    def __call__(self, ranges: np.ndarray, angles: np.ndarray, check: bool = True,
                 key: bytes | None = None, validate: bool = False) -> dict[str, float]:
        """``{sector: min range}``; a sector without beams reports ``cap``.

        :param key: ``angles.tobytes()`` if the caller has it (saves recomputing it).
        :param validate: with ``check=False``, still raise ``ValueError`` (as
            :func:`check_scan`) for NaN or negative ranges, tested in the same pass.
        """
        if check:
            ranges, angles = check_scan(ranges, angles)
        idx = self._masks(angles, key)
        cap = self.cap
        runs = self._runs
        if runs is not None:
            lo, hi, starts, parts = runs
            ranges = np.asarray(ranges, dtype=np.float64)
            mins_arr = np.empty(len(starts))
            if _kernels.piece_minima(ranges, lo, hi, starts, mins_arr):
                mins = mins_arr.tolist()
            else:                                   # NaN or negative ranges
                if validate:
                    check_scan(ranges, angles)      # raise the usual error
                mins = np.minimum.reduceat(ranges[lo:hi], starts).tolist()
            out = {}
            for name, ks in parts:
                v = mins[ks[0]] if len(ks) == 1 else min([mins[k] for k in ks])
                out[name] = v if v < cap else cap
            return out
        if validate:
            check_scan(ranges, angles)
        r = np.minimum(ranges, cap)
        out = {}
        for name, ix in idx.items():
            out[name] = float(r[ix].min()) if ix.size else cap
        return out


def wall_estimate(ranges: np.ndarray, angles: np.ndarray, side: str, cap: float = 3.0,
                  window: tuple[float, float] = (40.0, 140.0), min_points: int = 4,
                  trig: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                  candidates: np.ndarray | None = None) -> tuple[float, float] | None:
    """Fit a line to the returns on one side: ``(distance, heading)`` or ``None``.

    :param side: ``"left"`` or ``"right"``.
    :param window: absolute beam angles (degrees) on that side used for the fit.
    :param trig: optional precomputed ``(cos, sin, degrees)`` of ``angles``.
    :param candidates: optional indices (ascending) of the beams inside ``window`` on ``side``
        (:meth:`SectorSummary.window_beams`); saves the angle tests.
    :return: perpendicular distance (m) from the laser centre to the fitted line and the
        robot heading relative to the line (rad, in ``[-pi/2, pi/2]``, positive = turned
        away from the wall), or ``None`` with fewer than ``min_points`` returns below ``cap``.
    """
    if side not in ("left", "right"):
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    c, s, deg = trig if trig is not None else (np.cos(angles), np.sin(angles), np.degrees(angles))
    if candidates is not None:                # beams inside the window, ascending
        idx = candidates[ranges[candidates] < 0.98 * cap]
    elif side == "right":
        idx = np.flatnonzero((deg <= -window[0]) & (deg >= -window[1]) & (ranges < 0.98 * cap))
    else:
        idx = np.flatnonzero((deg >= window[0]) & (deg <= window[1]) & (ranges < 0.98 * cap))
    if idx.size < min_points:
        return None
    r = ranges[idx]
    px, py = r * c[idx], r * s[idx]
    mx, my = px.mean(), py.mean()
    dx, dy = px - mx, py - my
    sxx, syy, sxy = float(dx @ dx), float(dy @ dy), float(dx @ dy)
    phi = 0.5 * math.atan2(2.0 * sxy, sxx - syy)      # line direction in the robot frame
    if phi > math.pi / 2:
        phi -= math.pi
    elif phi < -math.pi / 2:
        phi += math.pi
    dist = abs(-math.sin(phi) * mx + math.cos(phi) * my)
    # Wall direction phi in the robot frame; robot heading relative to the wall is -phi.
    # Turning left (positive) moves away from a right wall, towards a left wall.
    heading = -phi if side == "right" else phi
    return dist, heading
