"""Behaviour commands of many robots at once (the vector env's behaviour phase).

:func:`commands` equals ``[b.command(m, r, angles, bearing, distance) for ...]`` bit for bit. For
the modes that read only sector minima (``AVOID``, ``FAST``), the robots of one mode are
evaluated in one compiled call (:func:`_sector_commands`): the sector minima of
:class:`~dmarm_gym.control.sensing.SectorSummary`'s run path (the same pieces, the same
comparisons as Python's ``min``), the rule-base inputs and the table interpolation of
:func:`dmarm_gym.control._kernels.interpolate`. ``WALL`` (a line fit per robot), a beam layout
that is not the first robot's, or any input the single path would reject goes through
:meth:`Behaviours.command` itself (so errors are raised as there).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from dmarm_gym.control import _kernels
from dmarm_gym.control.behaviours import Behaviours, Mode, lookup_table

__all__ = ["commands"]

#: the rule-base inputs' sectors, in the order :func:`_sector_commands` reads them
_SECTOR_ORDER = ("front", "front_left", "left", "front_right", "right")


@njit(cache=True, nogil=True)
def _sector_commands(R, rows, lo, hi, starts, pieces, cap, bearing, distance,
                     axes, offsets, values, strides, n_out, out, ok):  # pragma: no cover - compiled
    """For every robot ``r`` of ``rows``: the command of a sector-minima mode at ``R[rows[r]]``.

    ``pieces[s]`` lists the run pieces of sector ``s`` (order :data:`_SECTOR_ORDER`, -1 padded);
    ``out[r] = (v, omega)``; ``ok[r]`` False where a range is negative or NaN (the caller then
    lets the single path raise).
    """
    mins = np.empty(starts.shape[0])
    sv = np.empty(5)
    x = np.empty(5)
    for r in range(rows.shape[0]):
        if not _kernels.piece_minima(R[rows[r]], lo, hi, starts, mins):
            ok[r] = False
            continue
        ok[r] = True
        for s in range(5):
            v = mins[pieces[s, 0]]
            for k in range(1, pieces.shape[1]):
                p = pieces[s, k]
                if p < 0:
                    break
                if mins[p] < v:          # Python's min: the first of equal values
                    v = mins[p]
            sv[s] = v if v < cap else cap
        x[0] = sv[0]
        x[1] = sv[2] if sv[2] < sv[1] else sv[1]   # min(front_left, left)
        x[2] = sv[4] if sv[4] < sv[3] else sv[3]   # min(front_right, right)
        x[3] = bearing[r]
        x[4] = distance[r]
        o = _kernels.interpolate(x, axes, offsets, values, strides, n_out)
        out[r, 0] = o[0]
        out[r, 1] = o[1]


def _layout(beh: Behaviours) -> tuple | None:
    """``(lo, hi, starts, pieces)`` of ``beh``'s sector runs, or None (no run path known yet)."""
    runs = beh.sectors._runs
    if runs is None:
        return None
    lo, hi, starts, parts = runs
    by_name = dict(parts)
    if set(by_name) != set(_SECTOR_ORDER):
        return None
    width = max(len(ks) for ks in by_name.values())
    pieces = np.full((5, width), -1, dtype=np.int64)
    for s, name in enumerate(_SECTOR_ORDER):
        ks = by_name[name]
        pieces[s, : len(ks)] = ks
    return int(lo), int(hi), np.ascontiguousarray(starts, dtype=np.int64), pieces


#: per ``SectorSummary`` (by id): ``(its _runs, layout, signature)`` (the runs kept alive, so
#: the identity test cannot match a new object at a reused id)
_LAYOUT_OF: dict[int, tuple] = {}


def _layout_of(beh: Behaviours) -> tuple[tuple | None, tuple | None]:
    """``(layout, signature)`` of ``beh``'s current sector runs (cached per runs object)."""
    sec = beh.sectors
    got = _LAYOUT_OF.get(id(sec))
    if got is None or got[0] is not sec._runs:
        lay = _layout(beh)
        sig = None if lay is None else (lay[0], lay[1], lay[2].tobytes(), lay[3].tobytes(), float(sec.cap))
        if len(_LAYOUT_OF) >= 4096:
            _LAYOUT_OF.clear()
        got = (sec._runs, lay, sig)
        _LAYOUT_OF[id(sec)] = got
    return got[1], got[2]


def commands(behaviours: Sequence[Behaviours], modes: Sequence[int], ranges: Sequence[np.ndarray],
             angles: Sequence[np.ndarray], bearings: Sequence[float],
             distances: Sequence[float]) -> list[tuple[float, float]]:
    """``[b.command(m, r, a, g, d) for b, m, r, a, g, d in zip(...)]`` (bit for bit).

    :param ranges: each robot's scan, ``angles`` its beam layout (read, not modified).
    """
    n = len(behaviours)
    out: list[tuple[float, float] | None] = [None] * n
    groups: dict[tuple, list[int]] = {}
    layouts: dict[tuple, tuple] = {}
    for i in range(n):
        beh, mode = behaviours[i], modes[i]
        b, d, a = bearings[i], distances[i], angles[i]
        key = a.tobytes() if type(a) is np.ndarray and a.dtype == np.float64 else None
        sig = None
        if (key is not None and type(beh) is Behaviours and type(mode) is int and mode != Mode.WALL
                and 0 <= mode < 3 and beh._angles_ok == key and beh.sectors._key == key
                and type(b) is float and type(d) is float and math.isfinite(b) and math.isfinite(d)
                and d >= 0.0 and ranges[i].shape == a.shape):
            lay, sig = _layout_of(beh)
        if sig is None:
            out[i] = beh.command(mode, ranges[i], a, b, d)
        else:
            g = (mode, sig)
            groups.setdefault(g, []).append(i)
            layouts.setdefault(g, lay)
    if groups:
        order = [i for ids in groups.values() for i in ids]
        R = np.stack([np.asarray(ranges[i], dtype=np.float64) for i in order])
        two_pi = 2 * math.pi
        start = 0
        for g, ids in groups.items():
            mode = g[0]
            lo, hi, starts, pieces = layouts[g]
            table = lookup_table(mode)
            rows = np.arange(start, start + len(ids), dtype=np.int64)
            start += len(ids)
            if table._n_out != 2:   # not a (v, omega) table: the single path says what is wrong
                for i in ids:
                    out[i] = behaviours[i].command(modes[i], ranges[i], angles[i], bearings[i], distances[i])
                continue
            bear = np.array([math.remainder(bearings[i], two_pi) for i in ids])
            dist = np.array([distances[i] for i in ids])
            vo = np.empty((len(ids), 2))
            ok = np.empty(len(ids), dtype=np.bool_)
            _sector_commands(R, rows, lo, hi, starts, pieces, g[1][4], bear, dist, table._flat_axes,
                             table._offsets, table._flat_values, table._strides, table._n_out, vo, ok)
            vals = vo.tolist()
            for k, i in enumerate(ids):
                if ok[k]:
                    v, omega = vals[k]
                    out[i] = (v, 1.0 * omega)
                else:   # the single path raises its ValueError
                    out[i] = behaviours[i].command(modes[i], ranges[i], angles[i], bearings[i], distances[i])
    return out  # type: ignore[return-value]
