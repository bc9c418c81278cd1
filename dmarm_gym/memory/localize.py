"""Sequence localization over the episodic layer: a forward filter on the EML's temporal links.

Beyond the paper (``docs/model.md``, "Sequence localization"). The hidden state is the episodic
neuron the robot is at; the belief is a probability vector over the episodic rows.

* Transition model (built once per map layout, a sparse row-stochastic matrix): from neuron
  ``i`` the robot stays (``self_weight``), follows one of its temporal links (eq. 11) in
  proportion to the link counts (``temporal_weight``, both directions: a place may be revisited
  the other way round), or moves to a topological neighbour (``edge_weight``, uniform); a small
  ``jump`` mass is spread uniformly so the filter can recover from a wrong lock.
* Observation model: ``exp(-(T_j - T_min) / s)`` of the distances ``T_j`` from the current
  input to every episodic neuron, with ``s = sharpness * (median_j T_j - T_min)`` (scale-free:
  the same setting works for any feature scaling or threshold).
* Estimate: the stored location of the posterior's best neuron; ``confidence``: the posterior
  mass whose neurons lie within ``radius`` metres of that estimate.

Everything is a sparse mat-vec plus a few ``(n,)`` vector operations per step (deterministic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

OBSERVATIONS = ("em", "input")
SCALES = ("novelty", "median")


@dataclass
class LocalizeResult:
    """One filter step.

    :param location: ``(2,)`` estimated position, or ``None`` if the best neuron has none.
    :param confidence: posterior mass within ``radius`` of the estimate, in ``[0, 1]``.
    :param neuron: episodic id of the posterior's best neuron (-1 if the layer is empty).
    :param bmu_location: stored location of the single-step best match (no filtering).
    """

    location: np.ndarray | None
    confidence: float
    neuron: int
    bmu_location: np.ndarray | None = None


class SequenceLocalizer:
    """Forward filter over ``memory``'s episodic neurons (see the module docstring).

    :param memory: a :class:`~dmarm_gym.memory.DMARM` (read only; rebuilt when its layout or
        step count changes).
    :param self_weight / temporal_weight / edge_weight: transition mass of staying, following a
        temporal link, moving to a topological neighbour (normalised per neuron).
    :param jump: uniform transition mass (recovery from a wrong lock), in ``[0, 1)``.
    :param sharpness: observation scale relative to the median distance gap (> 0).
    :param observation: ``"em"``: the distances the EML search of :meth:`DMARM.step` computed
        (free; input = the working-memory BMU, with gamma context) or ``"input"``: plain mean
        squared distance from the raw input to the episodic weights (one extra search).
    :param radius: metres for the confidence.
    """

    def __init__(self, memory: Any, self_weight: float = 1.0, temporal_weight: float = 1.0,
                 edge_weight: float = 0.0, reverse_weight: float = 0.0, jump: float = 0.001,
                 sharpness: float = 0.1, outlier: float = 0.0, observation: str = "input",
                 radius: float = 1.0, scale: str = "median") -> None:
        for name, v in (("self_weight", self_weight), ("temporal_weight", temporal_weight),
                        ("edge_weight", edge_weight), ("reverse_weight", reverse_weight)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {v!r}")
        if self_weight + temporal_weight + edge_weight <= 0:
            raise ValueError("self_weight + temporal_weight + edge_weight must be > 0")
        if not (isinstance(jump, (int, float)) and 0.0 <= jump < 1.0):
            raise ValueError(f"jump must be in [0, 1), got {jump!r}")
        if not (isinstance(sharpness, (int, float)) and math.isfinite(sharpness) and sharpness > 0):
            raise ValueError(f"sharpness must be a number > 0, got {sharpness!r}")
        if not (isinstance(outlier, (int, float)) and 0.0 <= outlier < 1.0):
            raise ValueError(f"outlier must be in [0, 1), got {outlier!r}")
        if scale not in SCALES:
            raise ValueError(f"scale must be one of {SCALES}, got {scale!r}")
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")
        if not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius > 0):
            raise ValueError(f"radius must be a number > 0, got {radius!r}")
        self.memory = memory
        self.self_weight, self.temporal_weight, self.edge_weight = (
            float(self_weight), float(temporal_weight), float(edge_weight))
        self.reverse_weight = float(reverse_weight)
        self._move_prob = self.temporal_weight / (self.self_weight + self.temporal_weight) \
            if self.self_weight + self.temporal_weight > 0 else 0.0
        self.jump, self.sharpness, self.observation = float(jump), float(sharpness), observation
        self.outlier = float(outlier)
        self.scale = scale
        self.radius = float(radius)
        self._key: tuple | None = None
        self._ids = np.zeros(0, dtype=np.int64)
        self.belief: np.ndarray | None = None
        self._travel = 0.0  # odometry metres not yet turned into a move

    # ------------------------------------------------------------------ model
    def _layout_key(self) -> tuple:
        em = self.memory.em
        return (em.version, em.n, self.memory.n_steps)

    def rebuild(self) -> None:
        """Rebuild the transition model from the current map (keeps the belief by neuron id)."""
        em = self.memory.em
        n = em.n
        ids = em.ids.copy()
        row_of = em._row
        loc_n = em.extra("loc_n")
        self._loc = em.extra("loc").copy()
        self._has_loc = loc_n > 0
        src: list[np.ndarray] = []
        dst: list[np.ndarray] = []
        w: list[np.ndarray] = []
        tl = np.asarray(em.temporal_links(), dtype=np.int64).reshape(-1, 3)
        tl = tl[tl[:, 0] != tl[:, 1]]
        if tl.shape[0] and self.temporal_weight > 0:
            a = np.fromiter((row_of[int(i)] for i in tl[:, 0]), np.int64, tl.shape[0])
            b = np.fromiter((row_of[int(i)] for i in tl[:, 1]), np.int64, tl.shape[0])
            c = tl[:, 2].astype(float)
            src += [a, b]
            dst += [b, a]
            w += [self.temporal_weight * c, self.temporal_weight * self.reverse_weight * c]
        if self.edge_weight > 0:
            ed = np.asarray(em.edges(), dtype=np.int64).reshape(-1, 3)
            if ed.shape[0]:
                a = np.fromiter((row_of[int(i)] for i in ed[:, 0]), np.int64, ed.shape[0])
                b = np.fromiter((row_of[int(i)] for i in ed[:, 1]), np.int64, ed.shape[0])
                src += [a, b]
                dst += [b, a]
                deg = np.bincount(np.concatenate([a, b]), minlength=n).astype(float)
                w += [self.edge_weight / deg[a], self.edge_weight / deg[b]]
        if src:
            S, D, Wt = np.concatenate(src), np.concatenate(dst), np.concatenate(w)
            keep = Wt > 0
            S, D, Wt = S[keep], D[keep], Wt[keep]
        else:
            S = D = np.zeros(0, dtype=np.int64)
            Wt = np.zeros(0)
        tot = np.bincount(S, weights=Wt, minlength=n)
        self._src, self._dst = S, D
        self._w = Wt / np.where(tot > 0, tot, 1.0)[S]     # per-source move distribution
        hop = np.hypot(*(self._loc[D] - self._loc[S]).T) if S.size else np.zeros(0)
        known = self._has_loc[S] & self._has_loc[D]
        self._hop_med = float(np.median(hop[known & (hop > 0)])) if (known & (hop > 0)).any() else 1.0
        self._hop = np.where(known, np.maximum(hop, 1e-3), self._hop_med)
        self._reach = None  # geodesic reach along temporal links, built on the first odometry move
        self._reach_w: dict[int, np.ndarray] = {}
        self._near = None   # neurons within `radius` of each neuron, built on first use
        self._W = em.weights.copy()
        self._Wsq = np.einsum("ij,ij->i", self._W, self._W)
        old_ids, old = self._ids, self.belief
        self._ids = ids
        if old is not None and n:
            pos = {int(i): k for k, i in enumerate(old_ids.tolist())}
            b = np.zeros(n)
            for k, i in enumerate(ids.tolist()):
                j = pos.get(i)
                if j is not None:
                    b[k] = old[j]
            s = b.sum()
            self.belief = b / s if s > 0 else None
        else:
            self.belief = None
        self._key = self._layout_key()

    def _build_near(self) -> None:
        """CSR lists of the located neurons within ``radius`` of each located neuron."""
        n = self._ids.shape[0]
        has = np.flatnonzero(self._has_loc)
        P = self._loc[has]
        ptr = np.zeros(n + 1, dtype=np.int64)
        lists: list[np.ndarray] = [np.zeros(0, dtype=np.int64)] * n
        r2 = self.radius ** 2
        for a in range(0, has.shape[0], 512):
            blk = has[a:a + 512]
            D = ((self._loc[blk, None, :] - P[None, :, :]) ** 2).sum(axis=2)
            for k, row in enumerate(blk):
                lists[row] = has[D[k] <= r2]
        ptr[1:] = np.cumsum([x.shape[0] for x in lists])
        self._near = (ptr, np.concatenate(lists) if n else np.zeros(0, dtype=np.int64))

    def _build_reach(self) -> None:
        """Sparse path lengths ``G_ij <= 4 * hop`` along the directed temporal links (incl. i)."""
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import dijkstra

        n = self._ids.shape[0]
        fwd = self._w > 0
        S, D = self._src[fwd], self._dst[fwd]
        g = csr_matrix((self._hop[fwd], (S, D)), shape=(n, n))
        limit = 4.0 * self._hop_med
        src, dst, dist = [], [], []
        for a in range(0, n, 256):
            idx = np.arange(a, min(a + 256, n))
            M = dijkstra(g, directed=True, indices=idx, limit=limit)
            r, c = np.nonzero(np.isfinite(M))
            src.append(idx[r])
            dst.append(c)
            dist.append(M[r, c])
        self._reach = (np.concatenate(src), np.concatenate(dst), np.concatenate(dist))

    def predict(self, belief: np.ndarray, displacement: float | None = None) -> np.ndarray:
        """Transition step: the belief after moving ``displacement`` metres (odometry), or one
        step of the time-based model (move with probability ``temporal / (self + temporal)``)."""
        n = belief.shape[0]
        if displacement is None:
            steps, move = 1, self._move_prob * self._w
        else:
            d = float(displacement)
            if not (math.isfinite(d) and d >= 0):
                raise ValueError(f"displacement must be a finite number >= 0, got {displacement!r}")
            # odometry is accumulated until it covers a typical hop; then the mass of neuron i
            # goes to the neurons j whose path length along the temporal links matches it,
            # weight exp(-(G_ij - d)^2 / 2 sigma^2): no lag on dense chains and no smearing
            # along long ones (a fractional move every step would do both)
            self._travel += d
            if self._travel < self._hop_med:
                return (1.0 - self.jump) * belief + self.jump / n
            d, self._travel = self._travel, 0.0
            if self._reach is None:
                self._build_reach()
            src, dst, G = self._reach
            b = belief
            steps = max(1, math.ceil(d / (2.0 * self._hop_med)))
            q = round(d / steps / (0.02 * self._hop_med))  # move lengths on a 2 %-of-a-hop grid
            w = self._reach_w.get(q)
            if w is None:
                dd = q * 0.02 * self._hop_med
                sig = max(0.5 * self._hop_med, 0.25 * dd)
                w = np.exp(-0.5 * ((G - dd) / sig) ** 2)
                w /= np.bincount(src, weights=w, minlength=n)[src]
                if len(self._reach_w) >= 64:
                    self._reach_w.clear()
                self._reach_w[q] = w
            for _ in range(min(steps, 16)):
                b = np.bincount(dst, weights=w * b[src], minlength=n)
            return (1.0 - self.jump) * b + self.jump / n
        stay = 1.0 - np.bincount(self._src, weights=move, minlength=n)
        b = belief
        for _ in range(min(steps, 64)):
            b = stay * b + np.bincount(self._dst, weights=move * b[self._src], minlength=n)
        return (1.0 - self.jump) * b + self.jump / n

    def reset(self) -> None:
        """Forget the belief (new traverse / kidnapped robot); the model is kept."""
        self.belief = None
        self._travel = 0.0

    # ------------------------------------------------------------------ filtering
    def distances(self, x: np.ndarray) -> np.ndarray:
        """Observation distances ``(n,)`` of raw input ``x`` (``observation="input"``)."""
        if self._key != self._layout_key():
            self.rebuild()
        d = self._W.shape[1]
        return np.maximum(self._Wsq - 2.0 * (self._W @ x) + float(x @ x), 0.0) / d

    def update(self, T: np.ndarray, displacement: float | None = None) -> LocalizeResult:
        """One filter step from the distances ``T`` (``(n,)``, one per episodic row) and the
        distance travelled since the previous step (odometry, metres; ``None``: unknown)."""
        if displacement is not None:
            d = float(displacement)
            if not (math.isfinite(d) and d >= 0):
                raise ValueError(f"displacement must be a finite number >= 0, got {displacement!r}")
        if self._key != self._layout_key():
            self.rebuild()
        n = self._ids.shape[0]
        if n == 0:
            return LocalizeResult(None, 0.0, -1, None)
        T = np.asarray(T, dtype=float)
        if T.shape != (n,):
            raise ValueError(f"T must have shape ({n},) (one distance per episodic neuron), got {T.shape}")
        tmin = float(T.min())
        jb = int(np.argmin(T))
        if self.scale == "novelty":  # differences within the EML's novelty radius are "the same"
            scale = self.sharpness * max(-math.log(max(self.memory.em.params.a_T, 1e-300)), 1e-12)
        else:  # median of at most 127 evenly spaced rows (deterministic, O(1) per step)
            sub = T[:: max(1, n // 127)]
            scale = self.sharpness * max(float(np.partition(sub, sub.shape[0] // 2)[sub.shape[0] // 2]) - tmin, 1e-12)
        lik = np.exp(-(T - tmin) / scale)
        if self.outlier > 0:  # robust: a misleading scan (a person in view) cannot veto a place
            lik = (1.0 - self.outlier) * lik + self.outlier
        if self.belief is None:
            prior = np.full(n, 1.0 / n)
        else:
            prior = self.predict(self.belief, displacement)
        post = prior * lik
        s = float(post.sum())
        post = post / s if s > 0 and math.isfinite(s) else lik / lik.sum()
        self.belief = post
        k = int(np.argmax(post))
        loc = self._loc[k].copy() if self._has_loc[k] else None
        bmu_loc = self._loc[jb].copy() if self._has_loc[jb] else None
        if loc is None:
            return LocalizeResult(None, 0.0, int(self._ids[k]), bmu_loc)
        if self._near is None:
            self._build_near()
        ptr, idx = self._near
        conf = float(post[idx[ptr[k]:ptr[k + 1]]].sum())
        return LocalizeResult(loc, min(conf, 1.0), int(self._ids[k]), bmu_loc)

    def step(self, x: np.ndarray, displacement: float | None = None, learn: bool = False,
             **kwargs: Any) -> tuple[Any, LocalizeResult]:
        """``memory.step(x, learn=learn, **kwargs)`` then one filter step; returns both results."""
        r = self.memory.step(x, learn=learn, **kwargs)
        if self.observation == "input":
            T = self.distances(np.asarray(x, dtype=float))
        else:
            T = self.memory.last_em_distances
            if T is None:
                return r, LocalizeResult(None, 0.0, -1, None)
            if T.shape[0] != self.memory.em.n:  # the step inserted or removed episodic neurons
                T = self.distances(np.asarray(x, dtype=float))
        return r, self.update(T, displacement)


# ---------------------------------------------------------------------- per-step memory API
@dataclass(frozen=True)
class LocationEstimate:
    """Where the map believes the robot is after one step.

    :param x / y: estimated position in the map frame (metres); NaN when the map cannot say
        (empty episodic layer, or its best neuron has no stored location).
    :param confidence: posterior mass within the localizer's ``radius`` of ``(x, y)``, in
        ``[0, 1]`` (0 when unknown).
    :param neuron: episodic id of the posterior's best neuron (-1: none).
    """

    x: float
    y: float
    confidence: float
    neuron: int = -1

    @property
    def known(self) -> bool:
        """True when ``(x, y)`` is a position (not NaN)."""
        return math.isfinite(self.x) and math.isfinite(self.y)

    @property
    def xy(self) -> tuple[float, float] | None:
        """``(x, y)``, or ``None`` when unknown."""
        return (self.x, self.y) if self.known else None

    def as_array(self) -> np.ndarray:
        """``[x, y, confidence]`` as float64 (NaN position when unknown), e.g. for an observation."""
        return np.array([self.x, self.y, self.confidence], dtype=np.float64)


_UNKNOWN = LocationEstimate(math.nan, math.nan, 0.0, -1)


class Localizer:
    """The map as a localizer, one call per step: ``reset()`` / ``update(step_result, ...)``.

    Wraps :class:`SequenceLocalizer` (the forward filter over the episodic neurons) for callers
    that already run :meth:`DMARM.step` themselves (an env, ``dmarm navigate``)::

        loc = Localizer(mem)                          # mem: a (frozen) DMARM, read only
        loc.reset()                                   # at every episode start
        r = mem.step(x, learn=False)
        est = loc.update(r, x=x, odometry=world.odometry)
        est.x, est.y, est.confidence                  # NaN, NaN, 0.0 when unknown

    Deterministic (no randomness; the same steps give the same estimates). Meant for a frozen
    map: if the memory learns between calls the filter's model is rebuilt on the next call
    (correct, but an O(neurons + links) rebuild per learning step).

    :param memory: the :class:`~dmarm_gym.memory.DMARM` whose steps are passed to :meth:`update`.
    :param options: :class:`SequenceLocalizer` settings (``sharpness``, ``jump``, ``radius``, ...).
    """

    def __init__(self, memory: Any, **options: Any) -> None:
        options.pop("observation", None)  # chosen per call: from ``x`` when given
        self.filter = SequenceLocalizer(memory, **options)
        self.memory = memory
        self._odo: tuple[float, float] | None = None

    def reset(self) -> None:
        """Forget the belief and the last odometry pose (new episode, kidnapped robot)."""
        self.filter.reset()
        self._odo = None

    def update(self, step_result: Any, x: Any = None, odometry: Any = None) -> LocationEstimate:
        """One filter step for the memory step that returned ``step_result``.

        :param step_result: the :class:`~dmarm_gym.memory.StepResult` of the memory's latest
            :meth:`DMARM.step` (the call right before this one).
        :param x: the input that step was given. With it the observation model is the raw
            input's distance to every episodic weight (the measured better choice,
            ``docs/model.md``); without it, the distances of that step's own EML search.
        :param odometry: the robot's odometry pose ``(x, y[, theta])`` at this step (any frame:
            only the distance travelled since the previous call is used); ``None``: the
            time-based motion model.
        :raises TypeError: ``step_result`` is not a StepResult.
        :raises ValueError: bad ``x`` / ``odometry``, or ``step_result`` is not the memory's
            latest step.
        """
        from dmarm_gym.memory.dmarm import StepResult

        if not isinstance(step_result, StepResult):
            raise TypeError(f"step_result must be a StepResult (from DMARM.step), got {type(step_result).__name__}")
        disp = self._displacement(odometry)
        mem = self.memory
        if step_result.em_bmu < 0 or mem.em.n == 0:
            return _UNKNOWN
        if x is not None:
            xv = np.asarray(x, dtype=float)
            if xv.shape != (mem.input_dim,) or not np.isfinite(xv).all():
                raise ValueError(f"x must be a finite ({mem.input_dim},) vector, got shape {xv.shape}")
            T = self.filter.distances(xv)
        else:
            T = mem.last_em_distances
            row = mem.em._row.get(int(step_result.em_bmu))
            if T is None or row is None or T.shape[0] != mem.em.n or T[row] > T.min():
                raise ValueError("step_result is not the memory's latest step (pass x= to localize "
                                 "from the input instead)")
        r = self.filter.update(T, disp)
        if r.location is None:
            return LocationEstimate(math.nan, math.nan, 0.0, r.neuron)
        return LocationEstimate(float(r.location[0]), float(r.location[1]), float(r.confidence), r.neuron)

    def _displacement(self, odometry: Any) -> float | None:
        if odometry is None:
            self._odo = None
            return None
        try:
            o = np.asarray(odometry, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"odometry must be a pose (x, y[, theta]), got {odometry!r}") from None
        if o.shape[0] not in (2, 3) or not np.isfinite(o).all():
            raise ValueError(f"odometry must be a finite pose (x, y[, theta]), got {odometry!r}")
        prev, self._odo = self._odo, (float(o[0]), float(o[1]))
        return None if prev is None else math.hypot(o[0] - prev[0], o[1] - prev[1])
