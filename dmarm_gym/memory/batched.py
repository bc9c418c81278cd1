"""One frozen DM-ARM map shared by many robots, stepped for all of them at once.

A frozen map (``learn=False``) only reads its weights: what differs between robots is each
layer's gamma context and previous winner. :func:`shared_views` gives every robot a
:class:`~dmarm_gym.memory.DMARM` *view* that shares the map's arrays and edge tables but owns
its contexts, so the single-robot API (``step``, ``reset_context``, ``to_networkx``) keeps
working per robot. :func:`frozen_step_batch` then does ``view.step(x, pose=p, learn=False)``
for all views in one go: the working and episodic BMU searches become one float32 matrix
product per layer (``S32 @ Q.T`` for all robots, the rigorous float32 screen of
:func:`dmarm_gym.memory._kernels.gamma_search`) followed by the exact float64 re-ranking of the
rows that can win, per robot. The winners, their distances and every later value are those of
``view.step`` bit for bit: the screen's error bound holds for any summation order, so the
float32 products only choose which rows are re-ranked, never the result
(``tests/test_vector_env.py`` checks the equality). The semantic layer (cosine distance, whose
per-row distances feed the label belief) is searched per robot with the single-robot kernel.

The views' Gamma-distance layers keep the rows their readouts gather (``distances`` on the
labelled episodic rows, every step) between calls (:class:`_FrozenDistances`).

Views must stay frozen: learning through one would change the shared arrays under the others,
so :func:`frozen_step_batch` takes no ``learn`` flag and :class:`SharedMapError` is raised for
a view that was changed in place.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence

import numpy as np
from numba import njit, prange

from dmarm_gym.memory import _kernels as _k
from dmarm_gym.memory.dmarm import DMARM, StepResult, _check_dim, label_of
from dmarm_gym.memory.soarin import _U32, F32_MIN_ROWS, SOARIN, Match

__all__ = ["SharedMapError", "frozen_step_batch", "shared_views"]


class SharedMapError(RuntimeError):
    """A shared frozen map was modified (a view learned, or the base map changed size)."""


def shared_views(memory: DMARM, n: int) -> list[DMARM]:
    """``n`` views of ``memory`` for ``n`` robots: shared weights, own contexts.

    :param memory: the map (not modified; it must stay frozen while the views are used).
    :param n: number of views (>= 1).
    :raises ValueError: if ``n`` is not a positive int.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an int >= 1, got {n!r}")
    views = []
    caches: dict[str, dict] = {"wm": {}, "em": {}, "sm": {}}
    for _ in range(int(n)):
        v = copy.copy(memory)
        for name in ("wm", "em", "sm"):
            layer = copy.copy(getattr(memory, name))
            layer.context = np.zeros_like(layer.context)
            layer.prev_id = -1
            if not layer._gwr and layer.params.distance == "gamma":
                layer.distances = _FrozenDistances(layer, caches[name])   # type: ignore[method-assign]
            setattr(v, name, layer)
        v._belief_cache = None
        v._ep_cache = None
        v.rng = np.random.default_rng(0)   # replay only; views never replay
        views.append(v)
    return views


class _FrozenDistances:
    """``layer.distances(q, rows)`` of a frozen Gamma-distance layer with the gathered rows
    ``S[rows]`` kept between calls (shared by the views of one map): the readouts ask for the
    same rows (the labelled ones) at every step, and gathering them costs more than the sums.
    The sums are those of ``SOARIN.distances`` on the same contiguous array (bit-identical)."""

    def __init__(self, layer: SOARIN, cache: dict) -> None:
        self.layer = layer
        self.cache = cache

    #: ``(q, T, E)`` from the batched screen of the current step (:func:`frozen_step_batch`
    #: sets it around the readout when the readout only takes the argmin of these distances)
    hint: tuple[np.ndarray, np.ndarray, float] | None = None

    def __call__(self, q: np.ndarray, rows: np.ndarray) -> np.ndarray:
        layer = self.layer
        rows = np.asarray(rows, dtype=np.int64)
        T = np.empty(rows.size)
        if rows.size == 0:
            return T
        key = (layer.version, layer.n, rows.size)
        got = self.cache.get("rows")
        if got is None or got[0] != key or not (got[1] is rows or any(r is rows for r in got[3])
                                                 or np.array_equal(got[1], rows)):
            got = (key, rows, np.ascontiguousarray(layer._S[rows]), [])
            self.cache["rows"] = got
        elif got[1] is not rows and len(got[3]) < 64 and not any(r is rows for r in got[3]):
            got[3].append(rows)   # an equal array another view holds (its readout's cache): known now
        hint = self.hint
        if hint is not None and hint[0] is q:
            return _argmin_distances(got[2], q, hint[1], rows, hint[2])
        d = got[2] - q[None, :]
        T[:] = np.einsum("ij,ij->i", d, d)
        return T


#: relative gap below which two candidate rows count as tied in :func:`_nearest_kernel` (the
#: kernel's sequential sums and numpy's ``einsum`` differ by at most ~D * 1.1e-16 relative)
_TIE_RTOL = 1e-12


@njit(cache=True, nogil=True)
def _nearest_kernel(S, q, T_all, rows, E, rtol, out):  # pragma: no cover - compiled
    """``out[j] = T_all[rows[j]]`` (the screen's distances), then the exact squared distance of
    ``q`` to ``S[j]`` for every ``j`` the bound ``E`` cannot rule out. Returns False if two of
    those lie within ``rtol`` of each other (the argmin could then depend on the order of the
    sums: the caller redoes them as ``SOARIN.distances`` does)."""
    m = math.inf
    for j in range(rows.shape[0]):
        t = T_all[rows[j]]
        out[j] = t
        if t < m:
            m = t
    lim = m + 2.0 * E
    best = math.inf
    second = math.inf
    D = q.shape[0]
    for j in range(rows.shape[0]):
        if out[j] <= lim:
            t = 0.0
            for i in range(D):
                e = S[j, i] - q[i]
                t += e * e
            out[j] = t
            if t < best:
                second = best
                best = t
            elif t < second:
                second = t
    return not (second - best <= rtol * (1.0 + best))


def _argmin_distances(S: np.ndarray, q: np.ndarray, Ta_all: np.ndarray, rows: np.ndarray, E: float) -> np.ndarray:
    """Distances from ``q`` to the rows ``S`` (= ``layer._S[rows]``) whose argmin equals that of
    the exact ones (``SOARIN.distances``): exact sums for the rows the screen's bound cannot
    rule out, the screen's values ``Ta_all[rows]`` (``|Ta - T| <= E``) elsewhere. A row left out
    has ``Ta_j > min(Ta) + 2E >= min(T) + E``, so it is strictly farther than the exact
    minimum, which is always among the rows kept. Among those, the compiled sums decide unless
    two are within :data:`_TIE_RTOL`; then the rows kept are summed with ``einsum`` as
    ``SOARIN.distances`` sums them (bit for bit), so ties resolve as before: lowest first."""
    out = np.empty(rows.size)
    if _nearest_kernel(S, q, Ta_all, rows, E, _TIE_RTOL, out):
        return out
    Ta = Ta_all[rows]
    cand = np.flatnonzero(Ta <= Ta.min() + 2.0 * E)
    out = Ta.copy()
    d = S[cand] - q[None, :]
    out[cand] = np.einsum("ij,ij->i", d, d)
    return out


@njit(cache=True, nogil=True)
def _contexts(S, rows, K, d, scale, beta, gamma_rule, out):  # pragma: no cover - compiled
    """``out[r] = layer._context_from(S[rows[r]])`` for every robot ``r`` (the same kernels)."""
    for r in range(rows.shape[0]):
        if gamma_rule:
            _k.context_from_gamma(S[rows[r]], K, d, scale, beta, out[r])
        else:
            _k.context_from(S[rows[r]], K, d, scale, beta, out[r])


def _observe_all(layers: Sequence[SOARIN], matches: Sequence[Match]) -> list[int]:
    """``[layer.observe(m) for layer, m in zip(layers, matches)]`` for views of one layer, the
    contexts of all robots in one compiled call."""
    base = layers[0]
    if base.K == 0 or any(m.b < 0 for m in matches):
        return [layer.observe(m) for layer, m in zip(layers, matches, strict=True)]
    rows = np.array([m.b for m in matches], dtype=np.int64)
    out = np.empty((len(layers), base.K, base.dim))
    _contexts(base._S, rows, base.K, base.dim, base._scale_block, float(base.params.beta),
              base.params.context_rule == "gamma", out)
    ids = base._ids[rows].tolist()
    for r, layer in enumerate(layers):
        layer.context = out[r]
        layer.prev_id = ids[r]
    return ids


@njit(cache=True, nogil=True)
def _queries(X, contexts, scale, Q):  # pragma: no cover - compiled
    """``Q[r] = build_query(X[r], contexts[r], scale)`` for every robot ``r``."""
    for r in range(X.shape[0]):
        _k.build_query(X[r], contexts[r], scale, Q[r])


@njit(cache=True, nogil=True)
def _screened_bmus(S, S32, sq, n, Q, f32_err, out_b, out_s, out_tb, out_ok, out_T, out_E):  # pragma: no cover
    """:func:`_kernels.gamma_search` (``screen=True``) for every query row of ``Q`` at once.

    The float32 dots of all robots are one matrix product per block of ``CHUNK`` rows; the
    rows within the screen's bound are then re-ranked exactly per robot. ``out_T[r]`` gets the
    float32-accurate distances of every row, ``out_E[r]`` their error bound (``|out_T[r, j] -
    T_j| <= out_E[r]`` for the exact distance ``T_j``). ``out_ok[r]`` is False where float32
    could overflow (the caller falls back).
    """
    N, D = Q.shape
    sq_max = 0.0
    for j in range(n):
        if sq[j] > sq_max:
            sq_max = sq[j]
    Qt = np.ascontiguousarray(Q.astype(np.float32).T)        # (D, N)
    dots = np.empty((n, N), dtype=np.float32)
    for i in range(0, n, _k.CHUNK):
        j = min(i + _k.CHUNK, n)
        dots[i:j] = np.dot(S32[i:j], Qt)
    for r in range(N):
        q = Q[r]
        qq = 0.0
        for i in range(D):
            qq += q[i] * q[i]
        if not sq_max * qq < 1e60:
            out_ok[r] = False
            continue
        out_ok[r] = True
        T = out_T[r]
        for j in range(n):
            T[j] = -2.0 * np.float64(dots[j, r]) + sq[j] + qq
        E = f32_err * math.sqrt(sq_max * qq) + 1e-12 * (1.0 + qq + sq_max)
        out_E[r] = E
        b0, s0 = _k._two_smallest(T, n)
        lim = T[s0] + 2.0 * E
        b = -1
        s = -1
        tb = math.inf
        ts = math.inf
        for j in range(n):  # ascending rows: a strict < keeps the lowest row on ties
            if T[j] <= lim:
                t = 0.0
                for i in range(D):
                    e = S[j, i] - q[i]
                    t += e * e
                if t < tb:
                    b, s, tb, ts = j, b, t, tb
                elif t < ts:
                    s, ts = j, t
        out_b[r] = b
        out_s[r] = s
        out_tb[r] = tb


@njit(cache=True, nogil=True)
def _cosine_all(S, sq, bn, n, Q, B, printed, T, out_b, out_s, out_tb):  # pragma: no cover - compiled
    """:func:`_kernels.cosine_search` for every query row of ``Q`` (distances into ``T[r]``)."""
    for r in range(Q.shape[0]):
        b, s, tb = _k.cosine_search(S, sq, bn, n, Q[r], B, printed, T[r])
        out_b[r] = b
        out_s[r] = s
        out_tb[r] = tb


@njit(cache=True, nogil=True, parallel=True)
def _cosine_all_threads(S, sq, bn, n, Q, B, printed, T, out_b, out_s, out_tb):  # pragma: no cover
    """:func:`_cosine_all` with the robots spread over numba's threads (same results: each
    robot's search is the same sequential kernel)."""
    for r in prange(Q.shape[0]):
        b, s, tb = _k.cosine_search(S, sq, bn, n, Q[r], B, printed, T[r])
        out_b[r] = b
        out_s[r] = s
        out_tb[r] = tb


def _match_all_cosine(layers: Sequence[SOARIN], X: np.ndarray, threads: bool) -> list[Match]:
    """``[layer.match(x) for layer, x in zip(layers, X)]`` for a cosine-distance layer, in one
    compiled call (per robot the single search: the BLAS products are not batched, as their
    rounding depends on the number of columns)."""
    base = layers[0]
    N = len(layers)
    d, K, n = base.dim, base.K, base.n
    ctx = np.empty((N, K, d))
    for r, layer in enumerate(layers):
        ctx[r] = layer.context
    Q = np.empty((N, base._blocks * d))
    _queries(X, ctx, base._scale, Q)
    T = np.empty((N, n))
    b = np.empty(N, dtype=np.int64)
    s = np.empty(N, dtype=np.int64)
    tb = np.empty(N)
    fn = _cosine_all_threads if threads else _cosine_all
    fn(base._S, base._sq, base._bn, n, Q, base._blocks, base.params.distance == "cosine-printed", T, b, s, tb)
    out = []
    for r, layer in enumerate(layers):
        t = float(tb[r])
        out.append(Match(int(b[r]), int(s[r]), t, math.exp(-t), Q[r], layer.context, T[r]))
    return out


def _batchable(layer: SOARIN) -> bool:
    """The layer's ``match(x, exact=False)`` is the float32-screened Gamma search."""
    return not getattr(layer, "_gwr", False) and layer.params.distance == "gamma" and layer.n >= F32_MIN_ROWS


def _match_all(layers: Sequence[SOARIN], X: np.ndarray, hints: list | None = None) -> list[Match]:
    """``[layer.match(x, exact=False) for layer, x in zip(layers, X)]`` with one batched screen.

    All ``layers`` are views of one layer (same rows, own contexts). ``hints`` (if a list) gets,
    per layer, ``(q, T, E)``: the query, the screen's distances of every row and their error
    bound (None where the layer searched on its own), for :class:`_FrozenDistances`.
    """
    base = layers[0]
    N = len(layers)
    d = base.dim
    K = base.K
    ctx = np.empty((N, K, d))
    for r, layer in enumerate(layers):
        ctx[r] = layer.context
    Q = np.empty((N, base._blocks * d))
    _queries(X, ctx, base._scale, Q)
    b = np.empty(N, dtype=np.int64)
    s = np.empty(N, dtype=np.int64)
    tb = np.empty(N)
    ok = np.empty(N, dtype=np.bool_)
    n = base.n
    T = np.empty((N, n))
    E = np.empty(N)
    _screened_bmus(base._S, base._S32, base._sq, n, Q, base._f32_err, b, s, tb, ok, T, E)
    out = []
    for r, layer in enumerate(layers):
        if ok[r]:
            t = float(tb[r])
            q = Q[r]
            out.append(Match(int(b[r]), int(s[r]), t, math.exp(-t), q, layer.context, T[r]))
            if hints is not None:
                hints.append((q, T[r], float(E[r])))
        else:  # float32 could overflow: the layer's own (float64) search, as match() does
            out.append(layer.match(X[r], exact=False))
            if hints is not None:
                hints.append(None)
    return out


@njit(cache=True, nogil=True)
def _weight_nearest_all(W, W32, sqw, Q, f32_err, rtol, out_j, out_ok):  # pragma: no cover - compiled
    """Per query row ``Q[r]``: the row ``j`` of ``W`` nearest in squared Euclidean distance
    (``out_j[r]``), the argmin of ``einsum("ij,ij->i", W - q, W - q)``.

    A float32 matrix product screens all rows for all queries (``|Ta_j - T_j| <= E``, the bound
    of :func:`_screened_bmus` for ``d`` columns); the rows within ``min(Ta) + 2E`` plus a margin
    of ``2 * rtol * (1 + min(Ta) + E)`` are summed exactly (sequentially). Every row left out is
    then farther than the best kept one by more than ``rtol`` relative, and ``out_ok[r]`` is
    False (the caller sums as the single env does) when float32 could overflow or two kept rows
    lie within ``rtol`` of each other: numpy's sums (another order, at most ~``d * 1.1e-16``
    relative apart) could then pick the other row.
    """
    N, d = Q.shape
    m = W.shape[0]
    sq_max = 0.0
    for j in range(m):
        if sqw[j] > sq_max:
            sq_max = sqw[j]
    Qt = np.ascontiguousarray(Q.astype(np.float32).T)        # (d, N)
    dots = np.dot(W32, Qt)                                   # (m, N)
    Ta = np.empty(m)
    for r in range(N):
        q = Q[r]
        qq = 0.0
        for i in range(d):
            qq += q[i] * q[i]
        if not sq_max * qq < 1e60:
            out_ok[r] = False
            continue
        E = f32_err * math.sqrt(sq_max * qq) + 1e-12 * (1.0 + qq + sq_max)
        ma = math.inf
        for j in range(m):
            t = -2.0 * np.float64(dots[j, r]) + sqw[j] + qq
            Ta[j] = t
            if t < ma:
                ma = t
        lim = ma + 2.0 * E + 2.0 * rtol * (1.0 + abs(ma) + E)
        best = math.inf
        second = math.inf
        bj = -1
        for j in range(m):   # ascending rows: a strict < keeps the lowest row on ties
            if Ta[j] <= lim:
                t = 0.0
                for i in range(d):
                    e = W[j, i] - q[i]
                    t += e * e
                if t < best:
                    second = best
                    best = t
                    bj = j
                elif t < second:
                    second = t
        out_j[r] = bj
        out_ok[r] = bj >= 0 and not (second - best <= rtol * (1.0 + best))


#: weight-readout data of a frozen layer's labelled rows, by ``id(layer._S)``:
#: ``(S, key, W, W32, sqw)`` (``W = S[lab, :d]`` contiguous, its float32 copy, row norms)
_WEIGHT_ROWS: dict[int, tuple] = {}


def _weight_rows(layer: SOARIN, lab: np.ndarray, key: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(W, W32, sqw)`` of the labelled rows ``lab`` of a frozen ``layer`` (kept between steps)."""
    got = _WEIGHT_ROWS.get(id(layer._S))
    if got is None or got[0] is not layer._S or got[1] != key:
        W = np.ascontiguousarray(layer._S[lab, : layer.dim])
        got = (layer._S, key, W, W.astype(np.float32), np.einsum("ij,ij->i", W, W))
        if len(_WEIGHT_ROWS) >= 16:
            _WEIGHT_ROWS.clear()
        _WEIGHT_ROWS[id(layer._S)] = got
    return got[2], got[3], got[4]


def _nearest_by_weight_all(views: Sequence[DMARM], which: str, Q: np.ndarray) -> np.ndarray | None:
    """``[v._nearest_by_weight(layer, which, q) for v, q in zip(views, Q)]`` as one ``(N, L)``
    array (the layer ``wm`` or ``em`` of each view; ``Q[r]`` the view's scaled query), or None
    if the layer holds no label. Batched by :func:`_weight_nearest_all`; robots it cannot decide
    take the single env's code. The row sums and divisions are numpy's per row, as there."""
    base = views[0]
    layer = base.wm if which == "working" else base.em
    lab = base._labelled_rows(layer, which)
    if lab.size == 0:
        return None
    d = layer.dim
    W, W32, sqw = _weight_rows(layer, lab, (layer.version, base._label_version, layer.n, lab.size))
    N = len(views)
    Qd = np.ascontiguousarray(Q[:, :d])
    j = np.empty(N, dtype=np.int64)
    ok = np.empty(N, dtype=np.bool_)
    _weight_nearest_all(W, W32, sqw, Qd, 2.0 * 1.01 * (d + 2) * _U32 / (1.0 - (d + 2) * _U32), _TIE_RTOL, j, ok)
    L = len(base.labels)
    j[~ok] = 0
    rows = layer.extra("votes")[lab[j], :L]
    out = rows / rows.sum(axis=1, keepdims=True)
    if not ok.all():
        for r in np.flatnonzero(~ok).tolist():
            v = views[r]
            out[r] = v._nearest_by_weight(v.wm if which == "working" else v.em, which, Q[r])
    return out


#: readouts (``DMARM.config["readout"]``) that use a working or episodic layer's distances to
#: its labelled rows only through their argmin (``DMARM._own_or_nearest``), so the screen's
#: distances may stand in for rows that cannot be the nearest (:func:`_argmin_distances`)
_ARGMIN_READOUTS = frozenset({"working", "working-episodic", "working-and-episodic", "episodic-nearest",
                              "episodic-neighbourhood", "layers"})


def frozen_step_batch(views: Sequence[DMARM], X: np.ndarray, threads: bool = False) -> list[StepResult]:
    """``[v.step(x, learn=False) for v, x in zip(views, X)]``, batched (same results bit for bit).

    :param views: from :func:`shared_views` (all of one map).
    :param X: ``(len(views), input_dim)`` finite features.
    :param threads: run the per-robot semantic searches on numba's threads (same results).
    :raises ValueError: on a wrong shape or non-finite features.
    :raises SharedMapError: if the views do not share one unchanged map.
    """
    N = len(views)
    if N == 0:
        return []
    base = views[0]
    X = np.asarray(X, dtype=np.float64)
    if X.shape != (N, base.input_dim):
        raise ValueError(f"X must have shape ({N}, {base.input_dim}), got {X.shape}")
    for v in views:
        if v.wm._S is not base.wm._S or v.em._S is not base.em._S or v.sm._S is not base.sm._S \
                or (v.wm.n, v.em.n, v.sm.n) != (base.wm.n, base.em.n, base.sm.n):
            raise SharedMapError("frozen_step_batch needs views of one unchanged map (shared_views)")
    if N == 1 or not (_batchable(base.wm) and _batchable(base.em)):   # nothing to batch
        return [v.step(X[r], learn=False) for r, v in enumerate(views)]
    for r in range(N):
        _check_dim(X[r], base.input_dim)
    argmin_only = base.config["readout"] in _ARGMIN_READOUTS
    w_hints: list | None = [] if argmin_only else None
    e_hints: list | None = [] if argmin_only else None
    wm_layers = [v.wm for v in views]
    mw = _match_all(wm_layers, X, w_hints)
    w_ids = _observe_all(wm_layers, mw)
    wm = base.wm
    X_em = wm._S[[m.b for m in mw], : wm.dim] / wm._scale_block[0]   # rows of the winners' weights
    em_layers = [v.em for v in views]
    me = _match_all(em_layers, X_em, e_hints)
    em = base.em
    loc, loc_n = em.extra("loc"), em.extra("loc_n")
    e_ids = _observe_all(em_layers, me)
    for v, m in zip(views, me, strict=True):
        v.last_em_distances = m.T   # as DMARM.step (float32-accurate off the winners)
    e_rows = [m.b for m in me]
    X_sm = em._S[e_rows, : em.dim] / em._scale_block[0]
    sm_layers = [v.sm for v in views]
    if not getattr(base.sm, "_gwr", False) and base.sm.params.distance in ("cosine", "cosine-printed") and base.sm.n:
        mss = _match_all_cosine(sm_layers, X_sm, threads)
    else:
        mss = [layer.match(X_sm[r]) for r, layer in enumerate(sm_layers)]
    # the default readout: both weight-nearest searches batched over the robots
    weight_beliefs = None
    if base.config["readout"] == "working-weight-and-episodic" and len(base.labels):
        pw = _nearest_by_weight_all(views, "working", np.stack([m.q for m in mw]))
        pe = _nearest_by_weight_all(views, "episodic", np.stack([m.q for m in me]))
        both = pe if pw is None else pw if pe is None else (pw + pe) * 0.5
        weight_beliefs = [None] * N if both is None else list(both)
    parts = []
    for r, v in enumerate(views):
        e_row = e_rows[r]
        x_sm = X_sm[r]
        diff = X[r] - x_sm
        qe = math.sqrt(float(diff @ diff))
        location = loc[e_row].copy() if loc_n[e_row] > 0 else None
        ms = mss[r]
        if weight_beliefs is not None and weight_beliefs[r] is not None and ms.T is not None and e_row >= 0:
            belief = weight_beliefs[r]   # DMARM._belief's "working-weight-and-episodic" branch
        elif argmin_only:
            wd, ed = v.wm.distances, v.em.distances
            if isinstance(wd, _FrozenDistances) and isinstance(ed, _FrozenDistances):
                wd.hint, ed.hint = w_hints[r], e_hints[r]   # type: ignore[index]
                try:
                    belief = v._belief(ms.T, ms.b, e_row, me[r].q, wm.row_of(w_ids[r]), mw[r].q)
                finally:
                    wd.hint = ed.hint = None
            else:
                belief = v._belief(ms.T, ms.b, e_row, me[r].q, wm.row_of(w_ids[r]), mw[r].q)
        else:
            belief = v._belief(ms.T, ms.b, e_row, me[r].q, wm.row_of(w_ids[r]), mw[r].q)
        parts.append((belief, location, qe))
    s_ids = _observe_all(sm_layers, mss)   # after the readouts, as in DMARM.step (they read no context)
    out = []
    for r, (belief, location, qe) in enumerate(parts):
        lab_out, conf = label_of(views[r].labels, belief)
        out.append(StepResult(w_ids[r], e_ids[r], s_ids[r], mw[r].a_b, me[r].a_b, mss[r].a_b, False, False, False,
                              lab_out, conf, belief, location, qe, {}))
    return out
