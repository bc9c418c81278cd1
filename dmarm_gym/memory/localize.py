"""The map as a localizer (beyond the paper; ``docs/model.md``, "The map as a localizer").

* :class:`Localizer`: the per-step API (``reset(pose=None)`` / ``update(step_result, x,
  odometry) -> LocationEstimate``) for envs, ``dmarm navigate`` and the experiments; it runs
  one of the two filters below.
* :class:`ParticleLocalizer`: Monte Carlo localization on the episodic neurons' stored
  locations, with the odometry as motion model (tracks from a known start pose, localizes
  globally from particles spread over the map); :func:`motion_noise` fits its motion noise
  on mapping data.
* :class:`SequenceLocalizer`: a forward filter over the episodic neurons on the EML's temporal
  links (works without odometry):

  * Transition model (built once per map layout, a sparse row-stochastic matrix): from neuron
    ``i`` the robot stays (``self_weight``), follows one of its temporal links (eq. 11) in
    proportion to the link counts (``temporal_weight``; ``reverse_weight`` also backwards), or
    moves to a topological neighbour (``edge_weight``, uniform); a small ``jump`` mass is
    spread uniformly so the filter can recover from a wrong lock.
  * Observation model: ``exp(-(T_j - T_min) / s)`` of the distances ``T_j`` from the current
    input to every episodic neuron, with ``s = sharpness * (median_j T_j - T_min)``
    (scale-free: the same setting works for any feature scaling or threshold).
  * Estimate: the stored location of the posterior's best neuron; ``confidence``: the
    posterior mass whose neurons lie within ``radius`` metres of that estimate.

Everything is vectorised numpy per step and deterministic (the particle noise comes from a
seeded Generator, re-seeded at every reset).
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

    def reset(self, pose: Any = None) -> None:
        """Forget the belief (new traverse / kidnapped robot); the model is kept. With a known
        start ``pose`` ``(x, y[, ...])`` the belief starts on the neurons stored within
        ``radius`` of it (uniform if there are none)."""
        self.belief = None
        self._travel = 0.0
        if pose is None:
            return
        try:
            p = np.asarray(pose, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"pose must be (x, y[, theta]), got {pose!r}") from None
        if p.shape[0] not in (2, 3) or not np.isfinite(p).all():
            raise ValueError(f"pose must be a finite (x, y[, theta]), got {pose!r}")
        if self._key != self._layout_key():
            self.rebuild()
        near = self._has_loc & (np.hypot(self._loc[:, 0] - p[0], self._loc[:, 1] - p[1]) <= self.radius)
        if near.any():
            self.belief = near / near.sum()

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


METHODS = ("auto", "particles", "graph")
ESTIMATES = ("neurons", "particles")
INITS = ("observation", "map")


class Localizer:
    """The map as a localizer, one call per step: ``reset()`` / ``update(step_result, ...)``.

    For callers that already run :meth:`DMARM.step` themselves (an env, ``dmarm navigate``)::

        loc = Localizer(mem)                          # mem: a (frozen) DMARM, read only
        loc.reset(pose=dock)                          # every episode; pose: the start if known
        r = mem.step(x, learn=False)
        est = loc.update(r, x=x, odometry=world.odometry)
        est.x, est.y, est.confidence                  # NaN, NaN, 0.0 when unknown

    Methods: ``"particles"``: :class:`ParticleLocalizer`, Monte Carlo localization on the
    stored locations with the odometry as motion model (tracks through aliased corridors from
    a known start, and localizes globally from particles spread over the map); ``"graph"``:
    :class:`SequenceLocalizer`, the forward filter over the episodic neurons and their
    temporal links (works without odometry); ``"auto"`` (default): particles, with or without
    a start pose (measured better in both cases). ``docs/model.md`` has the measurements.

    Deterministic: the same steps after :meth:`reset` give the same estimates. Meant for a
    frozen map: if the memory learns between calls the model is rebuilt on the next call
    (correct, but an O(neurons + links) rebuild per learning step).

    :param memory: the :class:`~dmarm_gym.memory.DMARM` whose steps are passed to :meth:`update`.
    :param method: ``"auto"``, ``"particles"`` or ``"graph"``.
    :param particle_options: :class:`ParticleLocalizer` settings (``particles``, ``seed``, ...).
    :param graph_options: :class:`SequenceLocalizer` settings (``sharpness``, ``jump``, ...).
    """

    def __init__(self, memory: Any, method: str = "auto", particle_options: dict[str, Any] | None = None,
                 graph_options: dict[str, Any] | None = None) -> None:
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        self.memory, self.method = memory, method
        go = dict(graph_options or {})
        go.pop("observation", None)  # chosen per call: from ``x`` when given
        self._graph = SequenceLocalizer(memory, **go) if method == "graph" else None
        self._particles = ParticleLocalizer(memory, **(particle_options or {})) if method != "graph" else None
        self.filter: Any = self._graph if method == "graph" else self._particles
        self._odo: tuple[float, float] | None = None

    def reset(self, pose: Any = None) -> None:
        """New episode (or kidnapped robot): forget the belief and the last odometry pose.

        :param pose: the start pose ``(x, y[, theta])`` in the map frame when it is known (the
            dock); ``None``: global localization from the first observations.
        """
        self.filter.reset(pose)
        self._odo = None

    def update(self, step_result: Any, x: Any = None, odometry: Any = None) -> LocationEstimate:
        """One filter step for the memory step that returned ``step_result``.

        :param step_result: the :class:`~dmarm_gym.memory.StepResult` of the memory's latest
            :meth:`DMARM.step` (the call right before this one).
        :param x: the input that step was given. With it the observation model is the raw
            input's distance to every episodic weight (the measured better choice,
            ``docs/model.md``); without it, the distances of that step's own EML search.
        :param odometry: the robot's odometry pose ``(x, y, theta)`` at this step (any frame:
            only the increments are used; ``"graph"`` also takes ``(x, y)``); ``None``: no
            motion model (``"graph"``: time-based, ``"particles"``: random diffusion).
        :raises TypeError: ``step_result`` is not a StepResult.
        :raises ValueError: bad ``x`` / ``odometry``, or ``step_result`` is not the memory's
            latest step.
        """
        from dmarm_gym.memory.dmarm import StepResult

        if not isinstance(step_result, StepResult):
            raise TypeError(f"step_result must be a StepResult (from DMARM.step), got {type(step_result).__name__}")
        if self.filter is self._graph:
            motion: Any = self._displacement(odometry)
        else:
            motion = None if odometry is None else _pose3(odometry, "odometry")
        mem = self.memory
        if step_result.em_bmu < 0 or mem.em.n == 0:
            return _UNKNOWN
        if x is not None:
            xv = np.asarray(x, dtype=float)
            if xv.shape != (mem.input_dim,) or not np.isfinite(xv).all():
                raise ValueError(f"x must be a finite ({mem.input_dim},) vector, got shape {xv.shape}")
        if self.filter is self._particles and not self.filter.predict(motion):
            r = self.filter.update(None, motion)     # between weighings: no distances needed
        else:
            r = self.filter.update(self._distances(step_result, x), motion)
        if r.location is None:
            return LocationEstimate(math.nan, math.nan, 0.0, r.neuron)
        return LocationEstimate(float(r.location[0]), float(r.location[1]), float(r.confidence), r.neuron)

    def _distances(self, step_result: Any, x: Any) -> np.ndarray:
        mem = self.memory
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
        return T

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


# ---------------------------------------------------------------------- particle filter
class ParticleLocalizer:
    """Monte Carlo localization on the map's stored locations (beyond the paper).

    Particles are poses ``(x, y, theta)`` in the map frame. Each step they move by the
    odometry increment (in the robot frame, with noise), take the observation likelihood of
    the episodic neuron stored nearest to them (among those whose mean heading is within
    ``heading_tolerance`` of the particle's heading), and are resampled (systematic) when the
    effective sample size falls under half; ``inject`` of the resampled particles are drawn
    from the observation model alone (default none: injected look-alike places steal the
    belief; ``docs/model.md``). The views are weighed only after ``min_travel`` metres of
    odometry (consecutive views of a slow robot are not independent evidence; multiplying
    them makes the filter overconfident). Without a start pose, ``global_particles`` are
    spread over the located neurons (``init="map"``) and shrink to ``particles`` at the first
    resampling.

    The observation model is :class:`SequenceLocalizer`'s (``exp(-(T_j - T_min) / s)``, median
    scale); ``unmapped`` is the likelihood of a particle far from every stored location (0:
    the map is all there is; > 0: the robot may be off the map). Estimate (``"neurons"``): the
    weighted mean of the particles within ``radius`` of the neuron whose
    ``radius``-neighbourhood holds the most particle mass, or (``"particles"``) of the densest
    ``radius`` cluster of particles, on or off the map; confidence: that mass.

    Deterministic under ``seed`` (a numpy Generator, re-seeded by :meth:`reset`, so equal
    episodes give equal estimates). Vectorised: per step one ``(n_neurons, d)`` mat-vec and a
    few ``(particles,)`` operations; the lookup grid is built once per map layout.

    :param memory: a :class:`~dmarm_gym.memory.DMARM` (read only).
    :param particles: number of particles.
    :param sharpness: observation scale relative to the median distance gap (> 0).
    :param outlier: likelihood floor mixed in (a person in view cannot veto a place), [0, 1).
    :param inject: share of resampled particles drawn from the observation model, [0, 1);
        ``None``: 0 after :meth:`reset` with a pose, 0.02 without.
    :param unmapped: likelihood in ``[0, 1]`` of a particle far from every stored location.
    :param estimate: ``"neurons"`` or ``"particles"`` (see above).
    :param init: ``"map"`` (spread over the located neurons) or ``"observation"`` (drawn from
        the first view's likelihood): where the particles start without a start pose.
    :param global_particles: particles at a global start (``None``: ``particles``).
    :param min_travel / min_turn: metres / radians of odometry between weighings (0: every
        step; without odometry every step is weighed).
    :param trans_noise / rot_noise: noise s.d. per metre travelled / per radian turned.
    :param turn_per_m: heading noise s.d. (rad) per metre travelled.
    :param diffusion: position noise s.d. (m) per step when no odometry is given.
    :param heading_tolerance: degrees between a particle's heading and a neuron's mean heading.
    :param match_sigma: metres; a particle that far from its nearest neuron keeps ``e^-0.5``.
    :param radius: metres for the estimate and the confidence.
    :param cell: lookup grid resolution (m); coarsened automatically for very large maps.
    :param seed: seed of the particle noise.
    """

    def __init__(self, memory: Any, particles: int = 1000, sharpness: float = 0.2, outlier: float = 0.02,
                 inject: float | None = 0.0, trans_noise: float = 0.05, rot_noise: float = 0.05,
                 turn_per_m: float = 0.05, diffusion: float = 0.05, heading_tolerance: float = 75.0,
                 match_sigma: float = 0.3, radius: float = 1.0, cell: float = 0.1, seed: int = 0,
                 unmapped: float = 0.0, estimate: str = "neurons", init: str = "map",
                 global_particles: int | None = 5000, min_travel: float = 0.4,
                 min_turn: float = 0.0) -> None:
        if isinstance(particles, bool) or not isinstance(particles, (int, np.integer)) or particles < 2:
            raise ValueError(f"particles must be an integer >= 2, got {particles!r}")
        for name, v, lo_open in (("sharpness", sharpness, True), ("trans_noise", trans_noise, False),
                                 ("rot_noise", rot_noise, False), ("turn_per_m", turn_per_m, False),
                                 ("diffusion", diffusion, False), ("match_sigma", match_sigma, True),
                                 ("radius", radius, True), ("cell", cell, True)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or (lo_open and v == 0):
                raise ValueError(f"{name} must be a finite number {'>' if lo_open else '>='} 0, got {v!r}")
        for name, v in (("outlier", outlier), ("inject", 0.0 if inject is None else inject)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {v!r}")
        if isinstance(heading_tolerance, bool) or not isinstance(heading_tolerance, (int, float)) \
                or not 0.0 < heading_tolerance <= 180.0:
            raise ValueError(f"heading_tolerance must be in (0, 180] degrees, got {heading_tolerance!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ValueError(f"seed must be an integer, got {seed!r}")
        if isinstance(unmapped, bool) or not isinstance(unmapped, (int, float)) or not 0.0 <= unmapped <= 1.0:
            raise ValueError(f"unmapped must be in [0, 1], got {unmapped!r}")
        if estimate not in ESTIMATES:
            raise ValueError(f"estimate must be one of {ESTIMATES}, got {estimate!r}")
        self.memory = memory
        self.n = int(particles)
        if init not in INITS:
            raise ValueError(f"init must be one of {INITS}, got {init!r}")
        if global_particles is not None and (isinstance(global_particles, bool) or not isinstance(
                global_particles, (int, np.integer)) or global_particles < 2):
            raise ValueError(f"global_particles must be None or an integer >= 2, got {global_particles!r}")
        for name, v in (("min_travel", min_travel), ("min_turn", min_turn)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        self.min_travel, self.min_turn = float(min_travel), float(min_turn)
        self.unmapped, self.estimate, self.init = float(unmapped), estimate, init
        self.global_particles = None if global_particles is None else int(global_particles)
        self.sharpness, self.outlier = float(sharpness), float(outlier)
        self.inject = None if inject is None else float(inject)
        self.trans_noise, self.rot_noise, self.turn_per_m = float(trans_noise), float(rot_noise), float(turn_per_m)
        self.diffusion, self.match_sigma, self.radius = float(diffusion), float(match_sigma), float(radius)
        self.heading_tolerance, self.cell, self.seed = float(heading_tolerance), float(cell), int(seed)
        self._key: tuple | None = None
        self.reset()

    # ------------------------------------------------------------------ model
    def _layout_key(self) -> tuple:
        em = self.memory.em
        return (em.version, em.n, self.memory.n_steps)

    def rebuild(self) -> None:
        """Build the observation weights and the lookup grid from the map."""
        from scipy.spatial import cKDTree

        em = self.memory.em
        self._ids = em.ids.copy()
        self._W = em.weights.copy()
        self._Wsq = np.einsum("ij,ij->i", self._W, self._W)
        self._loc = em.extra("loc").copy()
        has = em.extra("loc_n") > 0
        self._located = np.flatnonzero(has)
        self._has = has
        hdg = em.extra("hdg")
        hn = np.hypot(hdg[:, 0], hdg[:, 1])
        self._hknown = has & (hn > 0.3)
        self._hdg = np.arctan2(hdg[:, 1], hdg[:, 0])
        self._key = self._layout_key()
        if self._located.size == 0:
            self._grid = None
            return
        L = self._loc[self._located]
        lo, hi = L.min(axis=0) - 2.0, L.max(axis=0) + 2.0
        cell = max(self.cell, math.sqrt(float(np.prod(hi - lo)) / 250_000.0))
        self._lo, self._c = lo, cell
        self._nx, self._ny = int(math.ceil((hi[0] - lo[0]) / cell)), int(math.ceil((hi[1] - lo[1]) / cell))
        gx = lo[0] + (np.arange(self._nx) + 0.5) * cell
        gy = lo[1] + (np.arange(self._ny) + 0.5) * cell
        G = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
        nb = 8
        self._grid = np.empty((nb, G.shape[0]), dtype=np.int64)
        self._gdist = np.empty((nb, G.shape[0]))
        cos_tol = math.cos(math.radians(self.heading_tolerance))
        for b in range(nb):
            th = -math.pi + (b + 0.5) * 2.0 * math.pi / nb
            ok = self._located[~self._hknown[self._located] | (np.cos(self._hdg[self._located] - th) >= cos_tol)]
            if ok.size == 0:
                ok = self._located
            d, k = cKDTree(self._loc[ok]).query(G)
            self._grid[b], self._gdist[b] = ok[k], d
        self._cells = G.shape[0]
        self._grid, self._gdist = self._grid.reshape(-1), self._gdist.reshape(-1)   # flat: one take

    def reset(self, pose: Any = None, odometry: Any = None) -> None:
        """New episode: re-seed; particles start at ``pose`` ``(x, y[, theta])`` when the start
        is known (e.g. the dock), else they are spread over the map (``init``). ``odometry``:
        the odometry pose at ``pose`` (then the first update moves the particles by the
        increment to it; ``None``: the first update's odometry is the start's)."""
        self._rng = np.random.default_rng(self.seed)
        self._p: np.ndarray | None = None
        self._w = np.full(self.n, 1.0 / self.n)
        self._odo: np.ndarray | None = None
        self._start = None
        self._since = self._turned = 0.0   # odometry since the last measurement update
        self._moved = False                # predict() already moved the particles
        self._last: LocalizeResult | None = None
        self._shift = (0.0, 0.0)
        self._odo0 = None if odometry is None else _pose3(odometry, "odometry")
        if pose is not None:
            try:
                s = np.asarray(pose, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise ValueError(f"pose must be (x, y[, theta]), got {pose!r}") from None
            if s.shape[0] not in (2, 3) or not np.isfinite(s).all():
                raise ValueError(f"pose must be a finite (x, y[, theta]), got {pose!r}")
            self._start = s

    def distances(self, x: np.ndarray) -> np.ndarray:
        """Mean squared distances ``(n,)`` of input ``x`` to every episodic weight."""
        if self._key != self._layout_key():
            self.rebuild()
        return np.maximum(self._Wsq - 2.0 * (self._W @ x) + float(x @ x), 0.0) / self._W.shape[1]

    def _likelihood(self, T: np.ndarray) -> np.ndarray:
        tmin = float(T.min())
        sub = T[:: max(1, T.shape[0] // 127)]
        scale = self.sharpness * max(float(np.partition(sub, sub.shape[0] // 2)[sub.shape[0] // 2]) - tmin, 1e-12)
        return np.exp(-(T - tmin) / scale)

    def _draw(self, lik: np.ndarray, k: int) -> np.ndarray:
        w = np.zeros_like(lik)
        w[self._located] = lik[self._located]
        w /= w.sum()
        j = np.minimum(np.searchsorted(np.cumsum(w), self._rng.random(k)), w.shape[0] - 1)
        th = np.where(self._hknown[j], self._hdg[j], self._rng.uniform(-math.pi, math.pi, k))
        return np.column_stack([self._loc[j] + self._rng.normal(0.0, 0.15, (k, 2)),
                                th + self._rng.normal(0.0, 0.2, k)])

    def _lookup(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = (P[:, :2] - self._lo) / self._c
        ix = q[:, 0].astype(np.int64)
        iy = q[:, 1].astype(np.int64)
        far = (q[:, 0] < 0) | (q[:, 1] < 0) | (ix >= self._nx) | (iy >= self._ny)
        b = np.floor(P[:, 2] * (4.0 / math.pi) + 4.0).astype(np.int64) % 8   # 8 heading bins from -pi
        if far.any():  # off the grid: the clipped cell, plus the distance to it
            np.clip(ix, 0, self._nx - 1, out=ix)
            np.clip(iy, 0, self._ny - 1, out=iy)
            c = b * self._cells + ix * self._ny + iy
            cx = self._lo[0] + (ix + 0.5) * self._c
            cy = self._lo[1] + (iy + 0.5) * self._c
            return self._grid.take(c), self._gdist.take(c) + np.where(far, np.hypot(P[:, 0] - cx, P[:, 1] - cy), 0.0)
        c = b * self._cells + ix * self._ny + iy
        return self._grid.take(c), self._gdist.take(c)

    def _spread(self, k: int) -> np.ndarray:
        """``k`` particles spread evenly over the located neurons (global start, ``init="map"``):
        position within ``radius / 2`` of the stored location, the stored mean heading when known."""
        L = self._located
        j = L[np.arange(k) % L.shape[0]]
        th = np.where(self._hknown[j], self._hdg[j] + self._rng.normal(0.0, 0.3, k),
                      self._rng.uniform(-math.pi, math.pi, k))
        return np.column_stack([self._loc[j] + self._rng.normal(0.0, 0.5 * self.radius, (k, 2)), th])

    def _move(self, odometry: Any) -> None:
        p, rng = self._p, self._rng
        k = p.shape[0]
        if odometry is None:
            self._odo = None
            if self.diffusion > 0:
                p[:, :2] += rng.normal(0.0, self.diffusion, (k, 2))
                p[:, 2] += rng.normal(0.0, self.diffusion, k)
            return
        o = _pose3(odometry, "odometry")
        prev, self._odo = self._odo, o
        if prev is None:
            return
        dx, dy = o[0] - prev[0], o[1] - prev[1]
        c, s = math.cos(prev[2]), math.sin(prev[2])
        fwd, lat = c * dx + s * dy, -s * dx + c * dy
        dth = math.remainder(o[2] - prev[2], 2.0 * math.pi)
        d = math.hypot(fwd, lat)
        self._since += d
        self._turned += abs(dth)
        sd = self.trans_noise * d + 1e-3
        z = rng.standard_normal((3, k))
        f = fwd + sd * z[0]
        lt = lat + sd * z[1]
        t = dth + (self.rot_noise * abs(dth) + self.turn_per_m * d + 1e-3) * z[2]
        th = p[:, 2] + 0.5 * t
        ct, st = np.cos(th), np.sin(th)
        dx, dy = ct * f - st * lt, st * f + ct * lt
        p[:, 0] += dx
        p[:, 1] += dy
        p[:, 2] += t
        if self._w.shape[0] == k:
            self._shift = (float(self._w @ dx), float(self._w @ dy))

    def _weighs(self, odometry: Any) -> bool:
        return not ((self.min_travel > 0 or self.min_turn > 0) and odometry is not None
                    and self._since < self.min_travel and (self.min_turn <= 0 or self._turned < self.min_turn))

    def predict(self, odometry: Any = None) -> bool:
        """Move the particles by the odometry now; True when the next :meth:`update` weighs the
        view (it then needs ``T``), False when it only carries the estimate along (``T`` may
        be ``None``: the caller can skip computing the distances)."""
        if self._key != self._layout_key():
            self.rebuild()
        if self._p is None or self._ids.shape[0] == 0 or self._grid is None:
            return True
        self._move(odometry)
        self._moved = True
        return self._weighs(odometry) or self._last is None

    def update(self, T: np.ndarray | None, odometry: Any = None) -> LocalizeResult:
        """One step from the distances ``T`` (one per episodic row) and the odometry pose
        ``(x, y, theta)`` (any frame; ``None``: random diffusion instead of motion). Between
        weighings the estimate moves with the particles' mean odometry displacement."""
        if self._key != self._layout_key():
            self.rebuild()
        n = self._ids.shape[0]
        if T is None and not (self._moved and self._last is not None and not self._weighs(odometry)):
            raise ValueError("T is required unless predict() returned False for this step")
        if T is not None:
            T = np.asarray(T, dtype=float)
            if T.shape != (n,):
                raise ValueError(f"T must have shape ({n},) (one distance per episodic neuron), got {T.shape}")
        if n == 0 or self._grid is None:
            self._moved = False
            if odometry is not None:
                self._odo = _pose3(odometry, "odometry")
            return LocalizeResult(None, 0.0, -1, None)
        if self._p is not None:
            if not self._moved:
                self._move(odometry)
            self._moved = False
            # consecutive views of a slow robot are one observation, not many independent ones:
            # weigh only after ``min_travel`` metres or ``min_turn`` radians (AMCL's update_min_d/a)
            if not self._weighs(odometry) and self._last is not None:
                e = self._last
                loc = None if e.location is None else e.location + np.asarray(self._shift)
                self._last = LocalizeResult(loc, e.confidence, e.neuron, e.bmu_location)
                return self._last
        lik = self._likelihood(T)
        if self._p is None:
            if self._start is not None:
                s = self._start
                th = s[2] if s.shape[0] == 3 else None
                self._p = np.column_stack([np.full(self.n, s[0]), np.full(self.n, s[1]),
                                           np.full(self.n, th) if th is not None
                                           else self._rng.uniform(-math.pi, math.pi, self.n)])
            else:
                k0 = self.global_particles or self.n
                self._p = self._spread(k0) if self.init == "map" else self._draw(lik, k0)
            self._w = np.full(self._p.shape[0], 1.0 / self._p.shape[0])
            if self._odo0 is not None and odometry is not None:
                self._odo = self._odo0
                self._move(odometry)
            elif odometry is not None:
                self._odo = _pose3(odometry, "odometry")
        self._since = self._turned = 0.0
        j, gd = self._lookup(self._p)
        g = np.exp(-0.5 * (gd / self.match_sigma) ** 2)
        pl = lik[j] * g
        if self.unmapped > 0:   # off the map the view says nothing: a neutral likelihood there
            pl += (1.0 - g) * self.unmapped
        pl = (1.0 - self.outlier) * pl + self.outlier
        w = self._w * pl
        s = float(w.sum())
        k = self._p.shape[0]
        self._w = w / s if s > 0 and math.isfinite(s) else np.full(k, 1.0 / k)
        # systematic resampling when the weights degenerate, or (with injection) when the
        # particles explain the view badly everywhere (lost: equal but low weights)
        inject = self.inject if self.inject is not None else (0.0 if self._start is not None else 0.02)
        # (a global start with more particles shrinks to ``particles`` at its first resampling)
        if 1.0 / float(self._w @ self._w) < 0.5 * k or (inject > 0 and float(pl.mean()) < 2.0 * self.outlier):
            k_inj = int(inject * self.n)
            m = self.n - k_inj
            u = (self._rng.random() + np.arange(m)) / m
            idx = np.minimum(np.searchsorted(np.cumsum(self._w), u), k - 1)
            self._p = np.vstack([self._p[idx], self._draw(lik, k_inj)]) if k_inj else self._p[idx]
            self._w = np.full(self.n, 1.0 / self.n)
            j, _ = self._lookup(self._p)
        self._last = self._estimate(T, j)
        return self._last

    def _estimate(self, T: np.ndarray, j: np.ndarray) -> LocalizeResult:
        """The estimate from the current particles (``j``: each particle's neuron)."""
        n = self._ids.shape[0]
        jb = int(np.argmin(T))
        bmu = self._loc[jb].copy() if self._has[jb] else None
        if self.estimate == "particles":
            return self._cluster_estimate(bmu)
        # the neuron whose radius-neighbourhood holds the most particle mass, among the 16
        # neurons with the most mass of their own (their neighbourhood mass from the particles)
        mass = np.bincount(j, weights=self._w, minlength=n)
        top = np.argpartition(mass, n - 16)[n - 16:] if n > 16 else np.arange(n)
        top = top[mass[top] > 0]
        d2 = (self._p[None, :, 0] - self._loc[top, 0, None]) ** 2 + (self._p[None, :, 1] - self._loc[top, 1, None]) ** 2
        inside = d2 <= self.radius ** 2
        c = int(np.argmax(inside @ self._w))
        k = int(top[c])
        near = inside[c]
        wn = self._w[near]
        tot = float(wn.sum())
        est = (self._p[near, :2] * wn[:, None]).sum(axis=0) / tot if tot > 0 else self._loc[k].copy()
        return LocalizeResult(est, min(tot, 1.0), int(self._ids[k]), bmu)

    def _cluster_estimate(self, bmu: np.ndarray | None) -> LocalizeResult:
        """The weighted mean of the particles within ``radius`` of the heaviest particle among
        the 16 with the most mass in their ``radius``-cell (a grid of ``radius`` cells), on or
        off the map; confidence: that mass."""
        P, w = self._p[:, :2], self._w
        c = np.floor(P / self.radius).astype(np.int64)
        key = c[:, 0] * 1_000_003 + c[:, 1]
        u, inv = np.unique(key, return_inverse=True)
        cm = np.bincount(inv, weights=w, minlength=u.shape[0])
        k = min(16, u.shape[0])
        best = np.argpartition(cm, u.shape[0] - k)[u.shape[0] - k:]
        # candidate centres: the heaviest particle of each of the heaviest cells
        cand = np.array([int(np.flatnonzero(inv == b)[np.argmax(w[inv == b])]) for b in best])
        d2 = ((P[None, :, :] - P[cand, None, :]) ** 2).sum(axis=2) <= self.radius ** 2
        m = d2 @ w
        i = int(np.argmax(m))
        near = d2[i]
        tot = float(w[near].sum())
        est = (P[near] * w[near, None]).sum(axis=0) / tot if tot > 0 else P[cand[i]].copy()
        L = self._loc[self._located]
        nearest = int(self._located[int(np.argmin(((L - est) ** 2).sum(axis=1)))])
        return LocalizeResult(est, min(tot, 1.0), int(self._ids[nearest]), bmu)

    @property
    def particles(self) -> np.ndarray | None:
        """``(particles, 3)`` poses (a copy), ``None`` before the first update."""
        return None if self._p is None else self._p.copy()


def _pose3(v: Any, name: str) -> np.ndarray:
    try:
        o = np.asarray(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pose (x, y, theta), got {v!r}") from None
    if o.shape[0] != 3 or not np.isfinite(o).all():
        raise ValueError(f"{name} must be a finite pose (x, y, theta), got {v!r}")
    return o


def _increments(P: np.ndarray) -> np.ndarray:
    """Robot-frame increments ``(n-1, 3)``: forward, lateral, turn between consecutive poses."""
    d = np.diff(P, axis=0)
    c, s = np.cos(P[:-1, 2]), np.sin(P[:-1, 2])
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1],
                            (d[:, 2] + np.pi) % (2.0 * np.pi) - np.pi])


def motion_noise(poses: Any, odometry: Any, floor: float = 0.01) -> dict[str, float]:
    """:class:`ParticleLocalizer` motion-noise settings fitted on mapping data: the log's known
    poses and its odometry over the same scans (both ``(n, 3)``, ``n >= 2``).

    ``trans_noise``: s.d. per metre of the difference between the odometry's and the poses'
    robot-frame increments; ``rot_noise`` / ``turn_per_m``: s.d. of the turn difference per
    radian turned plus metre travelled. Each at least ``floor`` (a perfect odometry would
    otherwise give a filter that cannot absorb any error).

    :raises ValueError: shapes differ, fewer than 2 poses, non-finite values, bad ``floor``.
    """
    P = np.asarray(poses, dtype=float)
    Q = np.asarray(odometry, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape != Q.shape or P.shape[0] < 2:
        raise ValueError(f"poses and odometry must both be (n, 3) with n >= 2, got {P.shape} and {Q.shape}")
    if not (np.isfinite(P).all() and np.isfinite(Q).all()):
        raise ValueError("poses and odometry must be finite")
    if isinstance(floor, bool) or not isinstance(floor, (int, float)) or not (math.isfinite(floor) and floor >= 0):
        raise ValueError(f"floor must be a finite number >= 0, got {floor!r}")
    a, b = _increments(P), _increments(Q)
    e = a - b
    e[:, 2] = (e[:, 2] + np.pi) % (2.0 * np.pi) - np.pi
    d2 = float((a[:, 0] ** 2 + a[:, 1] ** 2).sum())
    trans = math.sqrt(float((e[:, 0] ** 2 + e[:, 1] ** 2).sum()) / (2.0 * d2)) if d2 > 0 else 0.0
    r2 = float(((np.abs(a[:, 2]) + np.hypot(a[:, 0], a[:, 1])) ** 2).sum())
    rot = math.sqrt(float((e[:, 2] ** 2).sum()) / r2) if r2 > 0 else 0.0
    return {"trans_noise": max(trans, floor), "rot_noise": max(rot, floor), "turn_per_m": max(rot, floor)}
