"""Behaviour modes and their fast fuzzy evaluation: ``Behaviours.command``."""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
from enum import IntEnum
from numbers import Integral, Real
from pathlib import Path

import numpy as np

from dmarm_gym.control import rulebases
from dmarm_gym.control.fuzzy import LookupTable, RuleBase
from dmarm_gym.control.sensing import SectorSummary, check_scan, wall_estimate


class Mode(IntEnum):
    """Moving behaviours of the paper."""

    AVOID = 0  #: obstacle avoidance (slow, careful)
    WALL = 1   #: wall following
    FAST = 2   #: fast-speed moving


#: Grid refinement per rule base (extra points between MF breakpoints, per input).
TABLE_REFINE: dict[str, dict[str, int]] = {
    "avoid": {"goal_distance": 0, "left": 2, "right": 2},
    "fast": {"goal_distance": 0, "left": 2, "right": 2},
    "wall": {"goal_distance": 0},
}

#: Environment variable naming the table cache folder; empty or "0" disables the cache.
CACHE_ENV = "DMARM_GYM_CACHE"
_CACHE_VERSION = 1

_RULEBASES = {Mode.AVOID: rulebases.avoid_rulebase, Mode.WALL: rulebases.wall_rulebase,
              Mode.FAST: rulebases.fast_rulebase}
_TABLES: dict[Mode, LookupTable] = {}   # built lazily, once per process


def rulebase(mode: Mode | int) -> RuleBase:
    """The rule base of ``mode`` (a fresh object)."""
    return _RULEBASES[_check_mode(mode)]()


def cache_dir() -> Path | None:
    """Folder of cached tables: ``$DMARM_GYM_CACHE`` or ``~/.cache/dmarm_gym``; None if off."""
    env = os.environ.get(CACHE_ENV)
    if env is not None:
        return None if env in ("", "0") else Path(env)
    return Path.home() / ".cache" / "dmarm_gym"


def _cache_file(rb: RuleBase, refine: dict[str, int]) -> Path | None:
    folder = cache_dir()
    if folder is None:
        return None
    key = repr((_CACHE_VERSION, rb.inputs, rb.outputs, rb.rules, sorted(refine.items())))
    return folder / f"table_{rb.name}_{hashlib.sha256(key.encode()).hexdigest()[:16]}.npz"


def _load_or_build(rb: RuleBase, refine: dict[str, int]) -> LookupTable:
    path = _cache_file(rb, refine)
    if path is not None and path.is_file():
        try:
            with np.load(path) as z:
                n = len(rb.inputs)
                return LookupTable.from_arrays(rb, [z[f"axis{i}"] for i in range(n)], z["values"])
        except (OSError, ValueError, KeyError):
            pass                            # corrupt or stale: rebuild and overwrite
    table = LookupTable(rb, refine=refine)
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, values=table.values, **{f"axis{i}": a for i, a in enumerate(table.axes)})
            os.replace(tmp, path)           # atomic: readers never see a half-written file
        except OSError:
            pass                            # read-only home: the table still works in memory
    return table


def lookup_table(mode: Mode | int) -> LookupTable:
    """The process-wide lookup table of ``mode``.

    Built on first use (~1-3 s per mode) and cached on disk (see :func:`cache_dir`).
    """
    mode = _check_mode(mode)
    if mode not in _TABLES:
        rb = _RULEBASES[mode]()
        _TABLES[mode] = _load_or_build(rb, TABLE_REFINE[rb.name])
    return _TABLES[mode]


_MODE_OF_INT = tuple(Mode)


def _check_mode(mode: object) -> Mode:
    if type(mode) is Mode:
        return mode
    if type(mode) is int and 0 <= mode < len(_MODE_OF_INT):
        return _MODE_OF_INT[mode]
    if isinstance(mode, bool) or not isinstance(mode, Integral):
        raise TypeError(f"mode must be a Mode or int, got {type(mode).__name__}")
    try:
        return Mode(int(mode))
    except ValueError:
        raise ValueError(f"mode must be one of {[m.value for m in Mode]}, got {mode!r}") from None


def _check_real(name: str, x: object) -> float:
    if type(x) is float and math.isfinite(x):
        return x
    if isinstance(x, bool) or not isinstance(x, (Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {type(x).__name__}")
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x}")
    return x


class Behaviours:
    """Fuzzy obstacle avoidance, wall following and fast speed, each blended with goal seeking.

    Each mode is a Mamdani rule base (:mod:`dmarm_gym.control.rulebases`) defined with
    scikit-fuzzy and evaluated through a precomputed lookup table.

    :param wall_side: ``"nearest"`` (follow the nearer wall), ``"left"`` or ``"right"``.
    :param wall_distance: reference distance (m, laser centre to wall) for wall following.
    :param range_cap: ranges above this count as free space (m).
    """

    def __init__(self, wall_side: str = "nearest", wall_distance: float = 0.5,
                 range_cap: float = rulebases.RANGE_CAP) -> None:
        if wall_side not in ("nearest", "left", "right"):
            raise ValueError(f"wall_side must be 'nearest', 'left' or 'right', got {wall_side!r}")
        wall_distance = _check_real("wall_distance", wall_distance)
        if not 0.1 <= wall_distance <= 2.0:
            raise ValueError(f"wall_distance must be in [0.1, 2.0] m, got {wall_distance}")
        range_cap = _check_real("range_cap", range_cap)
        if range_cap <= 0:
            raise ValueError(f"range_cap must be > 0, got {range_cap}")
        self.wall_side = wall_side
        self.wall_distance = wall_distance
        self.sectors = SectorSummary(cap=range_cap)
        self.last_side: str | None = None   #: wall followed at the last WALL command
        self._angles_ok: bytes | None = None   # tobytes() of the last validated beam layout

    def inputs(self, mode: Mode | int, ranges: np.ndarray, angles: np.ndarray,
               goal_bearing: float, goal_distance: float) -> tuple[tuple[float, ...], float]:
        """Crisp rule-base inputs for ``mode`` and the output sign (-1 when mirrored)."""
        mode = _check_mode(mode)
        key = angles.tobytes() if type(angles) is np.ndarray and angles.dtype == np.float64 else None
        # A known beam layout: shapes here, ranges >= 0 in the sector pass (same errors, as
        # the angles are known to be finite); otherwise the full check first.
        known = key is not None and key == self._angles_ok
        ranges, angles = check_scan(ranges, angles, angles_ok=known, values_ok=known)
        if key is None:
            key = angles.tobytes()
        self._angles_ok = key
        s = self.sectors(ranges, angles, check=False, key=key, validate=True)
        b = math.remainder(_check_real("goal_bearing", goal_bearing), 2 * math.pi)
        d = _check_real("goal_distance", goal_distance)
        if d < 0:
            raise ValueError(f"goal_distance must be >= 0, got {d}")
        if mode != Mode.WALL:
            left = min(s["front_left"], s["left"])
            right = min(s["front_right"], s["right"])
            return (s["front"], left, right, b, d), 1.0
        side = self.wall_side
        if side == "nearest":
            side = "left" if s["left"] < s["right"] else "right"
        self.last_side = side
        sec = self.sectors
        est = wall_estimate(ranges, angles, side, cap=sec.cap, trig=(sec.cos, sec.sin, sec.deg),
                            candidates=sec.window_beams(side))
        if est is None:                       # no wall in sight: "far", parallel
            err, heading = 0.6, 0.0
        else:
            err, heading = est[0] - self.wall_distance, est[1]
        sign = 1.0 if side == "right" else -1.0
        return (err, heading, s["front"], sign * b, d), sign

    def command(self, mode: Mode | int, ranges: np.ndarray, angles: np.ndarray,
                goal_bearing: float, goal_distance: float) -> tuple[float, float]:
        """Velocity command of ``mode`` for one laser scan and the current goal.

        :param mode: a :class:`Mode`.
        :param ranges: ``(n,)`` laser ranges (m); ``inf`` = no return.
        :param angles: ``(n,)`` beam angles in the robot frame (rad).
        :param goal_bearing: bearing of the goal in the robot frame (rad, left positive).
        :param goal_distance: distance to the goal (m, >= 0).
        :return: ``(v, omega)``: v in [0.05, 0.5] m/s, omega in [-1.5, 1.5] rad/s.
        """
        x, sign = self.inputs(mode, ranges, angles, goal_bearing, goal_distance)
        v, omega = lookup_table(mode).interpolate(x)
        return float(v), float(sign * omega)
