"""Compiled multilinear interpolation for :class:`dmarm_gym.control.fuzzy.LookupTable`.

One behaviour command reads a 2 x ... x 2 corner block of the table and contracts it axis
by axis; in Python that is a few hundred interpreted operations. The kernel does the same
float64 operations in the same order (clip, binary search, ``a + t * (b - a)`` with the
first axis contracted first; no ``fastmath``), so it returns exactly what
:meth:`LookupTable.interpolate_reference` returns (``tests/test_control_fuzzy.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def interpolate(x, axes, offsets, values, strides, n_out):  # pragma: no cover - compiled
    """Interpolated outputs at ``x``.

    :param axes: all grid axes concatenated; axis ``k`` is ``axes[offsets[k]:offsets[k+1]]``.
    :param values: the table values, flattened in C order (output index last).
    :param strides: element stride of each input axis in ``values``.
    :return: ``(n_out,)`` array.
    """
    d = x.shape[0]
    base = 0
    ts = np.empty(d)
    for k in range(d):
        lo_i = offsets[k]
        n = offsets[k + 1] - lo_i
        lo = axes[lo_i]
        hi = axes[lo_i + n - 1]
        xi = x[k]
        xi = lo if xi < lo else hi if xi > hi else xi
        # bisect.bisect_right(axis, xi) - 1
        a, b = 0, n
        while a < b:
            mid = (a + b) // 2
            if xi < axes[lo_i + mid]:
                b = mid
            else:
                a = mid + 1
        i = a - 1
        if i >= n - 1:
            i = n - 2
        a0 = axes[lo_i + i]
        a1 = axes[lo_i + i + 1]
        ts[k] = (xi - a0) / (a1 - a0)
        base += i * strides[k]
    m = 1 << d
    vals = np.empty(m * n_out)
    for c in range(m):                       # corners in C order: last input axis fastest
        off = base
        for k in range(d):
            if (c >> (d - 1 - k)) & 1:
                off += strides[k]
        for o in range(n_out):
            vals[c * n_out + o] = values[off + o]
    size = m * n_out
    for k in range(d):                       # first axis first: halves are its 0 / 1 corners
        h = size // 2
        t = ts[k]
        for p in range(h):
            va = vals[p]
            vals[p] = va + t * (vals[h + p] - va)
        size = h
    return vals[:n_out].copy()


@njit(cache=True, nogil=True)
def piece_minima(ranges, lo, hi, starts, out):  # pragma: no cover - compiled
    """``out[k] = min(ranges[lo + starts[k] : lo + starts[k + 1]])`` (the last piece ends at
    ``hi``), as ``np.minimum.reduceat(ranges[lo:hi], starts)`` for increasing ``starts``.

    :return: True if every range (the whole array) is >= 0 (False also for NaN).
    """
    for i in range(ranges.shape[0]):
        if not ranges[i] >= 0.0:
            return False
    m = starts.shape[0]
    for k in range(m):
        a = lo + starts[k]
        b = lo + starts[k + 1] if k + 1 < m else hi
        r = ranges[a]
        for i in range(a + 1, b):
            if ranges[i] < r:
                r = ranges[i]
        out[k] = r
    return True
