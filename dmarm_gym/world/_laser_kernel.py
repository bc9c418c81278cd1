"""Compiled inner loop of :meth:`dmarm_gym.world.laser.Laser.cast` (numba, cached on disk).

A scan tests a few hundred (beam, object) pairs; written with numpy that is about forty
calls on arrays of a few hundred elements, so call overhead, not arithmetic, set the cost.
The transcendental functions (``arctan2``, ``arcsin``, ``cos``, ``sin``) stay in numpy,
whose implementations may differ from libm's in the last bit; everything here is
``+ - * /``, ``sqrt``, ``floor``/``ceil`` and ``%`` (``fmod``), which IEEE float64 rounds exactly
the same way everywhere (no ``fastmath``, so no fused multiply-adds or reordering). The
kernel therefore reproduces the numpy pair evaluation (``Laser.cast(..., reference=True)``) bit for
bit (``tests/test_world_laser.py`` checks this).
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, nogil=True, inline="always")
def _remainder(a, b):  # pragma: no cover - compiled
    """``np.remainder(a, b)``: numba's float ``%`` follows CPython (``fmod``, then shift the
    result to the sign of ``b``; zero gets ``b``'s sign), which is numpy's algorithm too."""
    return a % b


@njit(cache=True, nogil=True, error_model="numpy")
def cast_pairs(x, y, a0, ang, one_sided, cx, ex, ey, c_start, c_span, fx, fy, cc, obj_tex,
               dx, dy, inv_step, turn, best, tex):  # pragma: no cover - compiled
    """Nearest hit per beam over all (beam, object) pairs whose bearings overlap.

    :param ang: ``(2m,)`` world bearings of the segment starts, then of the segment ends.
    :param cx, ex, ey: per segment ``cross(a, e)``, ``e_x``, ``e_y``.
    :param c_start, c_span: per circle the first bearing (relative to the first beam, not
        yet wrapped) and the angular width; ``fx, fy`` sensor - centre, ``cc`` ``|f|^2 - r^2``.
    :param obj_tex: texture of every object, segments first.
    :param best, tex: per beam nearest distance (``inf``) and texture, updated in place.

    Pairs run in this order: each segment's run of beams before the full turn, then each
    segment's part past it (beams from 0), then the same for the circles; on equal
    distances the later pair's texture wins. Back faces of one-sided segments are skipped.
    """
    two_pi = 2.0 * math.pi
    m = ex.shape[0]
    q = fx.shape[0]
    nmax = dx.shape[0] - 1
    for part in range(4):
        circles = part >= 2
        wrapped = part % 2 == 1
        for k in range(q if circles else m):
            if circles:
                s = _remainder(c_start[k], two_pi) * inv_step
                e = c_span[k] * inv_step + s
                num = 0.0
            else:
                num = cx[k] - x * ey[k] + y * ex[k]
                if one_sided[k] and num >= 0.0:
                    continue                # the sensor is behind this face
                aa = ang[k] - a0
                d = (ang[m + k] - a0) - aa
                d += math.pi
                d = _remainder(d, two_pi)
                d -= math.pi                # signed angular span in (-pi, pi)
                s = _remainder(aa + (d if d < 0.0 else 0.0), two_pi) * inv_step
                e = abs(d) * inv_step + s
            if wrapped:
                lo = 0
                hi = math.floor(e - turn)
            else:
                lo = math.ceil(s)
                hi = math.floor(e)
            if hi > nmax:
                hi = nmax
            j = m + k if circles else k
            for b in range(lo, hi + 1):
                if circles:
                    bb = dx[b] * fx[k] + dy[b] * fy[k]
                    disc = bb * bb - cc[k]
                    t = -1.0 if disc < 0.0 else -bb - math.sqrt(disc)
                else:
                    t = num / (dx[b] * ey[k] - dy[b] * ex[k])
                if not t >= 0.0:
                    t = math.inf
                if t <= best[b]:
                    best[b] = t
                    tex[b] = obj_tex[j]


@njit(cache=True, nogil=True)
def scan_features(ranges, tex, starts, max_range, app_bins, out):  # pragma: no cover
    """Memory input of a scan into ``out``: per bin ``min(ranges[bin]) / max_range``, then the
    share of beams per texture id (``count / n_beams``; -1 = no hit counts nowhere), all
    clipped to [0, 1]. The same operations as ``minimum.reduceat``, ``bincount`` and the
    divisions of :meth:`World.features_reference`."""
    n = ranges.shape[0]
    bins = starts.shape[0]
    for k in range(bins):
        a = starts[k]
        b = starts[k + 1] if k + 1 < bins else n
        if b <= a:
            b = a + 1                        # reduceat: an empty slice yields ranges[a]
        r = ranges[a]
        for i in range(a + 1, b):
            if ranges[i] < r:
                r = ranges[i]
        out[k] = r / max_range
    if app_bins:
        for j in range(app_bins):
            out[bins + j] = 0.0
        for i in range(n):
            t = tex[i]
            if 0 <= t < app_bins:
                out[bins + t] += 1.0
        for j in range(app_bins):
            out[bins + j] = out[bins + j] / n
    for k in range(out.shape[0]):
        v = out[k]
        out[k] = 0.0 if v < 0.0 else 1.0 if v > 1.0 else v


@njit(cache=True, nogil=True)
def near_circles(x, y, centres, radii, max_range, out):  # pragma: no cover - compiled
    """Circles that can be hit and do not contain the sensor, compacted in order into the
    rows of ``out``: ``f_x, f_y, |f|^2, r^2`` with ``f = sensor - centre``.

    :return: their number ``q`` and their indices in ``out[4, :q]``.
    """
    q = 0
    for i in range(centres.shape[0]):
        fx = x - centres[i, 0]
        fy = y - centres[i, 1]
        ff = fx * fx + fy * fy
        r = radii[i]
        rr = r * r
        reach = max_range + r
        if ff > rr and ff < reach * reach:
            out[0, q] = fx
            out[1, q] = fy
            out[2, q] = ff
            out[3, q] = rr
            out[4, q] = i
            q += 1
    return q


@njit(cache=True, nogil=True)
def finish_scan(best, tex, rmax, noise, ranges):  # pragma: no cover - compiled
    """Ranges of a scan from the nearest hits: ``min(best, rmax)``, plus ``noise`` (if given)
    clipped to [0, rmax] on hits; beams past ``rmax`` read ``rmax`` with texture -1.

    :return: the shortest range.
    """
    noisy = noise.shape[0] > 0
    low = math.inf
    for b in range(best.shape[0]):
        d = best[b]
        if d > rmax:
            tex[b] = -1
            r = rmax
        else:
            r = d
            if noisy:
                r = r + noise[b]
                r = r if r > 0.0 else 0.0   # noise on a hit >= 0: never an exact -0.0
                r = r if r < rmax else rmax
        ranges[b] = r
        if r < low:
            low = r
    return low
