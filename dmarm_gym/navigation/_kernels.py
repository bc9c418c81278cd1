"""Compiled inner loops of the navigation code: the nearest-segment search of
:meth:`dmarm_gym.navigation.planner.Polyline.carrot`, the nearest node (a scan, or a uniform
grid on large maps), the planner's Dijkstra, and the plan follower's and the nav env's per-step
pieces (:func:`project`, :func:`interp`, :func:`rules_ahead`).

With numpy each of these is a dozen calls on tiny arrays. The kernels do the same float64
operations in the same order (no ``fastmath``), so the results are unchanged bit for bit
(``tests/test_navigation_planner.py``, ``tests/test_navigation_planner_csr.py`` and
``tests/test_nav_speed_kernels.py`` compare them with the numpy / Python versions).
"""

from __future__ import annotations

import math

import numpy as np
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


@njit(cache=True, nogil=True)
def nearest_point(px, py, x, y):  # pragma: no cover - compiled
    """Index of the point ``(px[i], py[i])`` nearest ``(x, y)`` (the first on ties): the sums
    ``(px - x)**2 + (py - y)**2`` of :meth:`TopoPlanner.nearest_node`, rounded the same way."""
    best = 0
    bd = math.inf
    for i in range(px.shape[0]):
        dx = px[i] - x
        dy = py[i] - y
        d2 = dx * dx + dy * dy
        if d2 < bd:
            bd = d2
            best = i
    return best


@njit(cache=True, nogil=True)
def _before(kd, kc, a, b):  # pragma: no cover - compiled
    """Node ``a``'s key ``(distance, push number)`` is smaller than node ``b``'s."""
    return kd[a] < kd[b] or (kd[a] == kd[b] and kc[a] < kc[b])


@njit(cache=True, nogil=True)
def _sift_up(heap, pos, kd, kc, i):  # pragma: no cover - compiled
    v = heap[i]
    while i > 0:
        p = (i - 1) >> 1
        u = heap[p]
        if not _before(kd, kc, v, u):
            break
        heap[i] = u
        pos[u] = i
        i = p
    heap[i] = v
    pos[v] = i


@njit(cache=True, nogil=True)
def _sift_down(heap, pos, kd, kc, i, size):  # pragma: no cover - compiled
    v = heap[i]
    while True:
        a = 2 * i + 1
        if a >= size:
            break
        b = a + 1
        m = b if b < size and _before(kd, kc, heap[b], heap[a]) else a
        u = heap[m]
        if not _before(kd, kc, u, v):
            break
        heap[i] = u
        pos[u] = i
        i = m
    heap[i] = v
    pos[v] = i


@njit(cache=True, nogil=True)
def dijkstra(indptr, indices, weights, sources):  # pragma: no cover - compiled
    """Multi-source Dijkstra on a CSR graph, step for step the heap algorithm of
    :func:`dmarm_gym.navigation.planner.shortest_path_tree`.

    That search pushes ``(distance, push number, node)`` on every improvement and skips stale
    entries; here each node waiting has one entry keyed by its latest ``(distance, push
    number)`` (an indexed heap with decrease-key). The keys are unique and an improvement
    always lowers a node's key, so the nodes are settled in the same order; a node's
    distance is ``d + w`` of the settled node that first gave it its smallest tentative
    distance (strict ``<``), its hop that node.

    :return: ``(order, dist, hop, n_settled)``: ``order[:n_settled]`` the nodes in the order
        they were settled, ``dist`` and ``hop`` (-1: a source or unreached) indexed by node.
    """
    n = indptr.shape[0] - 1
    kd = np.full(n, np.inf)          # tentative distance (the search's ``seen``)
    kc = np.zeros(n, np.int64)       # push number of that distance
    pos = np.full(n, -1, np.int64)   # place in the heap (-1: not waiting)
    done = np.zeros(n, np.bool_)
    hop = np.full(n, -1, np.int64)
    order = np.empty(n, np.int64)
    dist = np.full(n, np.inf)
    heap = np.empty(n, np.int64)
    size = 0
    pushes = 0
    for g in sources:
        if pos[g] < 0 and not kd[g] == 0.0:   # a repeated source: its first push wins
            kd[g] = 0.0
            kc[g] = pushes
            heap[size] = g
            size += 1
            _sift_up(heap, pos, kd, kc, size - 1)
        pushes += 1
    settled = 0
    while size > 0:
        v = heap[0]
        size -= 1
        pos[v] = -1
        if size > 0:
            heap[0] = heap[size]
            _sift_down(heap, pos, kd, kc, 0, size)
        d = kd[v]
        done[v] = True
        dist[v] = d
        order[settled] = v
        settled += 1
        for k in range(indptr[v], indptr[v + 1]):
            u = indices[k]
            vu = d + weights[k]
            if not done[u] and vu < kd[u]:
                kd[u] = vu
                kc[u] = pushes
                pushes += 1
                hop[u] = v
                if pos[u] < 0:
                    heap[size] = u
                    size += 1
                    _sift_up(heap, pos, kd, kc, size - 1)
                else:
                    _sift_up(heap, pos, kd, kc, pos[u])
    return order, dist, hop, settled


@njit(cache=True, nogil=True)
def interp(x, xp, fp):  # pragma: no cover - compiled
    """``np.interp(x, xp, fp)`` for one ``x`` and a non-decreasing ``xp`` (numpy's rules: the
    last ``j`` with ``xp[j] <= x``, ``fp[0]`` / ``fp[-1]`` outside, ``fp[j]`` on a knot, else
    ``slope * (x - xp[j]) + fp[j]`` with the other end if that is NaN), the same operations."""
    n = xp.shape[0]
    if x != x:
        return x
    if x < xp[0]:
        return fp[0]
    if x > xp[n - 1]:
        return fp[n - 1]
    lo = 0
    hi = n
    while hi - lo > 1:                    # the last j with xp[j] <= x
        m = (lo + hi) >> 1
        if xp[m] <= x:
            lo = m
        else:
            hi = m
    j = lo
    if j == n - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    r = slope * (x - xp[j]) + fp[j]
    if r != r:
        r = slope * (x - xp[j + 1]) + fp[j + 1]
        if r != r and fp[j] == fp[j + 1]:
            r = fp[j]
    return r


@njit(cache=True, nogil=True)
def rules_ahead(cum, pts, progress, aheads, px, py, grid, rules, out):  # pragma: no cover - compiled
    """``DMARMNavEnv._rules_ahead``: for each arc length ``progress + a`` (``a`` in ``aheads``,
    at most the path's length) the path point there (``np.interp`` of ``pts`` over ``cum``),
    its nearest map node (:func:`nearest_of` with the planner's ``grid``) and the element-wise maximum of those nodes'
    rows of ``rules`` into ``out`` (zeros first). ``rules`` must hold no NaN and no ``-0.0``
    (then ``>`` is ``np.maximum``). Nothing when there are no nodes."""
    for r in range(out.shape[0]):
        out[r] = 0.0
    if px.shape[0] == 0:
        return
    last = cum[cum.shape[0] - 1]
    for i in range(aheads.shape[0]):
        s = progress + aheads[i]
        if last < s:                      # min(progress + ahead, cum[-1])
            s = last
        cs, ci, x0, y0, h, nx, ny = grid
        k = nearest_of(px, py, cs, ci, x0, y0, h, nx, ny, interp(s, cum, pts[:, 0]), interp(s, cum, pts[:, 1]))
        for r in range(out.shape[0]):
            v = rules[k, r]
            if v > out[r]:
                out[r] = v


@njit(cache=True, nogil=True)
def project(pts, cum, progress, window, x, y):  # pragma: no cover - compiled
    """:meth:`dmarm_gym.navigation.follow.PathFollower._project` for a path of 2 or more
    points: ``(s, d, k)`` (``k``: the segment; -1 if there is none) of the robot's projection on the segments within ``window`` of arc
    length after ``progress``, the same float64 operations as the numpy version (``hypot`` is
    the C library's, as ``np.hypot``; first on ties)."""
    n = pts.shape[0]
    m = cum.shape[0]
    lo = 0                                # searchsorted(cum, progress, "right") - 1
    while lo < m and cum[lo] <= progress:
        lo += 1
    lo = max(lo - 1, 0)
    end = progress + window
    hi = 0                                # searchsorted(cum, progress + window, "right")
    while hi < m and cum[hi] <= end:
        hi += 1
    hi = min(hi, n - 1)
    lo = min(lo, hi - 1)
    best_d = math.inf
    best_t = 0.0
    best_l = 0.0
    best_k = -1
    for k in range(lo, hi):
        ax = pts[k, 0]
        ay = pts[k, 1]
        vx = pts[k + 1, 0] - ax
        vy = pts[k + 1, 1] - ay
        len2 = vx * vx + vy * vy
        if len2 > 0:
            t = ((x - ax) * vx + (y - ay) * vy) / len2
        else:
            t = 0.0
        t = t if t > 0.0 else 0.0         # np.clip(t, 0, 1)
        t = t if t < 1.0 else 1.0
        d = math.hypot(ax + t * vx - x, ay + t * vy - y)
        # np.argmin: the first NaN, else the first minimum
        if best_k < 0 or (best_d == best_d and (d != d or d < best_d)):
            best_d, best_t, best_l, best_k = d, t, len2, k
    if best_k < 0:                        # no segment (the caller takes the numpy path)
        return 0.0, math.inf, -1
    s = cum[best_k] + best_t * math.sqrt(best_l)
    return s, best_d, best_k


@njit(cache=True, nogil=True)
def grid_nearest(px, py, cell_start, cell_items, x0, y0, h, nx, ny, x, y):  # pragma: no cover
    """:func:`nearest_point` from a uniform grid of cell size ``h`` (cells row by row,
    ``cell_items[cell_start[c]:cell_start[c + 1]]`` the points binned into cell ``c``): the
    rings of cells around the query's cell until every unvisited point must be farther than
    the best found, the same sums and the first index on ties; -1 for a non-finite query.

    A point or the query binned one cell off (rounding at a cell edge) is allowed for: after
    ring ``r`` an unvisited point lies at least ``(r - 2) h`` away, and the search stops once
    the best squared distance (with a relative margin of 1e-9) is below that squared."""
    fx = (x - x0) / h
    fy = (y - y0) / h
    if not (math.isfinite(fx) and math.isfinite(fy)):
        return -1
    fx = min(max(fx, 0.0), nx - 1.0)
    fy = min(max(fy, 0.0), ny - 1.0)
    cx = int(math.floor(fx))
    cy = int(math.floor(fy))
    rmax = max(max(cx, nx - 1 - cx), max(cy, ny - 1 - cy))
    best = -1
    bd = math.inf
    for r in range(rmax + 1):
        for i in range(cx - r, cx + r + 1):
            if i < 0 or i >= nx:
                continue
            edge = i == cx - r or i == cx + r
            step = 1 if edge else 2 * r
            j = cy - r
            while j <= cy + r:
                if 0 <= j < ny:
                    c = i * ny + j
                    for t in range(cell_start[c], cell_start[c + 1]):
                        k = cell_items[t]
                        dx = px[k] - x
                        dy = py[k] - y
                        d2 = dx * dx + dy * dy
                        if d2 < bd or (d2 == bd and k < best):
                            bd = d2
                            best = k
                j += step
        if r >= 3:
            lim = (r - 2) * h
            if bd * (1.0 + 1e-9) + 1e-300 < lim * lim:
                break
    return best


@njit(cache=True, nogil=True)
def nearest_of(px, py, cell_start, cell_items, x0, y0, h, nx, ny, x, y):  # pragma: no cover
    """:func:`grid_nearest` if there is a grid (``nx > 0``), else (or when it finds none)
    :func:`nearest_point`: the same index either way."""
    if nx > 0:
        k = grid_nearest(px, py, cell_start, cell_items, x0, y0, h, nx, ny, x, y)
        if k >= 0:
            return k
    return nearest_point(px, py, x, y)
