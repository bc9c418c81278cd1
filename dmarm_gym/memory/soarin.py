"""One SOARIN layer (eqs. 1-10 of the DM-ARM paper) and its Gamma-GWR configuration.

Storage: the weight and the K contexts of a neuron form one row of a preallocated
``(capacity, (K+1)*d)`` array, each block pre-scaled by ``sqrt(alpha_i / d)`` so that the
distance of eq. 2 (averaged over the input dimensions, see ``docs/model.md``) is
``||q||^2 - 2 q.S_j + ||S_j||^2`` for the scaled query ``q``: one mat-vec per BMU search.
Rows are kept compact (a removal moves the last row into the hole); users see stable
neuron ids (``ids``), never row numbers. Capacity grows by doubling.

Fast search (``match(x, exact=False)``, used by :class:`~dmarm_gym.memory.DMARM`): a float32
mirror of the rows is screened first (half the memory traffic), with a rigorous bound on the
float32 error; only the rows that can still be the BMU or second BMU are recomputed in float64
(as ``||q - S_j||^2``, which is also more accurate than the expanded form of the full search),
so ``b`` and ``s`` are those of the full search up to float64 rounding and ``T_b`` agrees with it
to ~1e-15 of ``||q||^2 + ||S_b||^2``. The result depends on no BLAS kernel's summation order.

The numeric inner loops (search, update, context, norms) are compiled numba kernels in
:mod:`dmarm_gym.memory._kernels`; the first use compiles them (a few seconds, cached on disk).
Edges and temporal links stay in Python dicts: they change a few entries per step.
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from dmarm_gym.memory import _kernels as _k

THRESHOLD_RULES = ("fixed", "literal", "r1", "r2")
DISTANCES = ("gamma", "cosine", "cosine-printed", "gwr")
CONTEXT_RULES = ("printed", "gamma")
EDGE_RULES = ("bmu", "gwr")
EVICTION_RULES = ("lru", "irregular-first")


# Gamma-distance layers at least this large use the float32 screen when ``exact=False``.
F32_MIN_ROWS = 256
#: learning steps between two checks of ``LayerParams.max_idle`` (removal by inactivity)
IDLE_CHECK = 64
#: largest accepted input magnitude. Features are expected roughly in [0, 1]; weights and
#: contexts are convex combinations of inputs, so this bounds every stored value. At 1e12 every
#: squared distance, squared norm and norm product stays finite (even in the float32 mirror);
#: around 1e154 the squared distances overflow to inf and the layer stops working.
MAX_ABS_INPUT = 1e12
_U32 = float(np.finfo(np.float32).eps) / 2  # unit roundoff of float32


def check_input_range(a: np.ndarray, name: str = "x") -> None:
    """Raise ``ValueError`` naming ``name`` if ``a`` has NaN/inf or entries beyond ``MAX_ABS_INPUT``."""
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    if a.size and float(np.abs(a).max()) > MAX_ABS_INPUT:
        raise ValueError(f"{name} has entries of magnitude up to {float(np.abs(a).max()):.3g}, beyond "
                         f"{MAX_ABS_INPUT:g} (features are expected roughly in [0, 1]; squared "
                         f"distances would lose all meaning or overflow)")


@dataclass(frozen=True)
class LayerParams:
    """Parameters of one SOARIN layer.

    :param K: number of gamma context vectors (``K >= 0``).
    :param beta: context mixing factor of eq. 3, in ``[0, 1]``.
    :param alphas: weights ``alpha_0..alpha_K`` of eq. 2 (positive); ``None`` gives the
        published Gamma-GWR weights ``exp(-i) / sum_h exp(-h)``.
    :param a_T: baseline activation threshold (``a = exp(-T)``, ``T`` averaged over dims).
    :param threshold_rule: reading of eq. 9: ``"fixed"`` (Gamma-GWR), ``"literal"``,
        ``"r1"`` (tracking threshold, lower reset after insertion) or ``"r2"`` (second chance).
    :param a_reset: value the threshold resets to after an insertion under ``"r1"``
        (``None``: ``a_T``).
    :param margin: R2 margin: a candidate mismatch inserts only if ``a_b < rho' - margin``.
    :param use_regularity: also require ``r_b < r_T`` to insert (GWR habituation condition).
    :param r_T: regularity (habituation) threshold for insertion.
    :param gamma_b: learning rate of the BMU (eqs. 7-8).
    :param gamma_n: learning rate of the BMU's topological neighbours.
    :param tau_b: regularity decay rate of the BMU (eq. 10).
    :param tau_n: regularity decay rate of the neighbours.
    :param kappa: ``lambda`` of eq. 10 (``> 1``; regularity decays towards ``1 - 1/kappa``).
    :param max_age: edges older than this are removed (``edge_rule`` says what "older" means).
    :param distance: ``"gamma"`` (eq. 2), ``"cosine"`` (eq. 16 read as Gamma distance times
        ``exp(-mean cosine)``), ``"cosine-printed"`` (eq. 16 as printed:
        ``exp(-(1 - cos_w + sum_k cos_k))``) or ``"gwr"`` (the gwr-tb Gamma-GWR reference:
        ``T = ||sum_k alpha_k (x_k - w_k)||``, Euclidean, not averaged over dimensions, so
        ``a_T`` has the reference's meaning).
    :param psi: learning factor applied when a labelled input is predicted correctly (eqs. 18-19).
    :param context_rule: reading of eq. 3: ``"printed"`` (``E_k = beta w_b + (1 - beta)
        e_{b,k-1}``, ``e_{b,0} = w_b``: beta has no effect at k = 1) or ``"gamma"`` (the gamma
        memory of Gamma-GWR: ``E_k = beta e_{b,k} + (1 - beta) e_{b,k-1}``; the two initial
        neurons' contexts equal their weight, as in gwr-tb).
    :param habituate_inserts: also apply eq. 10 to the BMU and its neighbours on an insertion
        step (``False``: on update steps only, as in GWR).
    :param edge_rule: ``"bmu"``: the BMU's edges age by one per learning step and are pruned at
        once; ``"gwr"`` (Gamma-GWR): every edge ages by one per learning step, the BMU is
        connected to the second BMU before the neighbours adapt, and edges older than
        ``max_age`` and then neurons without edges are removed at the end of an epoch.
    :param epoch_steps: with ``edge_rule="gwr"``: learning steps per epoch (``0``: an epoch
        ends only when :meth:`SOARIN.end_epoch` is called).
    :param context_source: whose vectors eq. 3 reads after an insertion step: ``"winner"``
        (the new neuron) or ``"bmu"`` (the BMU before the insertion, as gwr-tb does).
    :param habituate_first: the BMU's counter decays (eq. 10) before its own update, which then
        uses the new value (gwr-tb); ``False``: the update uses the value before this step.
    :param max_neurons: capacity cap (``None``: unbounded). An insertion into a full layer
        first evicts a neuron (``eviction``; ties: lowest row), never the BMU or the
        second BMU; neighbours left without edges go with it.
    :param max_idle: removal by inactivity (``None``: off). A neuron that has not fired (won,
        or been inserted) during the last ``max_idle`` learning steps of its layer is removed
        with its edges, links and extras; the check runs every ``IDLE_CHECK`` steps.
    :param probation_idle: removal of neurons that never became regular (``None``: off). A
        neuron whose regularity is still at least ``r_T`` (it was not habituated: it fired a
        few times only) and that has not fired during the last ``probation_idle`` learning
        steps is removed like an idle one (one-off inputs, e.g. a person passing, go early;
        neurons that became regular wait for ``max_idle`` or the cap). Checked every
        ``IDLE_CHECK`` steps.
    :param eviction: which neuron a full layer evicts: ``"lru"`` the least recently fired;
        ``"irregular-first"`` the least recently fired of those still irregular (``r >= r_T``),
        and the least recently fired regular one only when every other neuron is regular.
    """

    K: int = 2
    beta: float = 0.7
    alphas: tuple[float, ...] | None = None
    a_T: float = 0.99
    threshold_rule: str = "r1"
    a_reset: float | None = None
    margin: float = 0.0
    use_regularity: bool = False
    r_T: float = 0.1
    gamma_b: float = 0.1
    gamma_n: float = 0.01
    tau_b: float = 0.3
    tau_n: float = 0.1
    kappa: float = 1.05
    max_age: int = 50
    distance: str = "gamma"
    psi: float = 1.0
    context_rule: str = "printed"
    habituate_inserts: bool = True
    edge_rule: str = "bmu"
    epoch_steps: int = 0
    context_source: str = "winner"
    habituate_first: bool = False
    max_neurons: int | None = None
    max_idle: int | None = None
    probation_idle: int | None = None
    eviction: str = "lru"

    def __post_init__(self) -> None:
        if isinstance(self.K, bool) or not isinstance(self.K, (int, np.integer)) or self.K < 0:
            raise ValueError(f"K must be an integer >= 0, got {self.K!r}")
        for name in ("beta", "a_T", "r_T", "gamma_b", "gamma_n", "tau_b", "tau_n", "psi"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise TypeError(f"{name} must be a number, got {type(v).__name__}")
            if not (0.0 <= float(v) <= 1.0) or not math.isfinite(float(v)):
                raise ValueError(f"{name} must be in [0, 1], got {v!r}")
        if self.a_reset is not None and not (0.0 <= float(self.a_reset) <= 1.0):
            raise ValueError(f"a_reset must be None or in [0, 1], got {self.a_reset!r}")
        if not (math.isfinite(float(self.margin)) and 0.0 <= float(self.margin) < 1.0):
            raise ValueError(f"margin must be in [0, 1), got {self.margin!r}")
        if not (math.isfinite(float(self.kappa)) and float(self.kappa) > 1.0):
            raise ValueError(f"kappa must be > 1, got {self.kappa!r}")
        if isinstance(self.max_age, bool) or not isinstance(self.max_age, (int, np.integer)) or self.max_age < 1:
            raise ValueError(f"max_age must be an integer >= 1, got {self.max_age!r}")
        if self.max_neurons is not None and (isinstance(self.max_neurons, bool) or not isinstance(
                self.max_neurons, (int, np.integer)) or self.max_neurons < 3):
            raise ValueError(f"max_neurons must be None or an integer >= 3, got {self.max_neurons!r}")
        if self.max_idle is not None and (isinstance(self.max_idle, bool) or not isinstance(
                self.max_idle, (int, np.integer)) or self.max_idle < 1):
            raise ValueError(f"max_idle must be None or an integer >= 1, got {self.max_idle!r}")
        pi = self.probation_idle
        if pi is not None and (isinstance(pi, bool) or not isinstance(pi, (int, np.integer)) or pi < 1):
            raise ValueError(f"probation_idle must be None or an integer >= 1, got {pi!r}")
        if self.eviction not in EVICTION_RULES:
            raise ValueError(f"eviction must be one of {EVICTION_RULES}, got {self.eviction!r}")
        if self.distance not in DISTANCES:
            raise ValueError(f"distance must be one of {DISTANCES}, got {self.distance!r}")
        if self.threshold_rule not in THRESHOLD_RULES:
            raise ValueError(f"threshold_rule must be one of {THRESHOLD_RULES}, got {self.threshold_rule!r}")
        if self.context_rule not in CONTEXT_RULES:
            raise ValueError(f"context_rule must be one of {CONTEXT_RULES}, got {self.context_rule!r}")
        if self.edge_rule not in EDGE_RULES:
            raise ValueError(f"edge_rule must be one of {EDGE_RULES}, got {self.edge_rule!r}")
        for name in ("habituate_inserts", "habituate_first"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise TypeError(f"{name} must be a bool, got {type(getattr(self, name)).__name__}")
        if self.context_source not in ("winner", "bmu"):
            raise ValueError(f"context_source must be 'winner' or 'bmu', got {self.context_source!r}")
        es = self.epoch_steps
        if isinstance(es, bool) or not isinstance(es, (int, np.integer)) or es < 0:
            raise ValueError(f"epoch_steps must be an integer >= 0, got {es!r}")
        if self.alphas is not None:
            a = np.asarray(self.alphas, dtype=float)
            if a.shape != (self.K + 1,):
                raise ValueError(f"alphas must have K+1={self.K + 1} entries, got {a.shape}")
            if not np.all(np.isfinite(a)) or np.any(a <= 0):
                raise ValueError(f"alphas must be finite and > 0, got {self.alphas!r}")
            object.__setattr__(self, "alphas", tuple(float(v) for v in a))

    @property
    def alpha(self) -> np.ndarray:
        """The ``K+1`` distance weights ``alpha_0..alpha_K``."""
        if self.alphas is not None:
            return np.asarray(self.alphas, dtype=float)
        e = np.exp(-np.arange(self.K + 1, dtype=float))
        return e / e.sum()

    @property
    def reset_value(self) -> float:
        """Threshold value after an insertion or an external reset."""
        if self.threshold_rule == "r1" and self.a_reset is not None:
            return float(self.a_reset)
        return float(self.a_T)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (JSON-friendly)."""
        d = asdict(self)
        if d["alphas"] is not None:
            d["alphas"] = list(d["alphas"])
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> LayerParams:
        """Build from a dict; unknown keys raise ``ValueError``."""
        if not isinstance(d, dict):
            raise TypeError(f"layer parameters must be a dict, got {type(d).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown layer parameter(s) {unknown}; known: {sorted(known)}")
        d = dict(d)
        if d.get("alphas") is not None:
            d["alphas"] = tuple(d["alphas"])
        return cls(**d)

    @classmethod
    def gamma_gwr(cls, **overrides: Any) -> LayerParams:
        """Preset of the published Gamma-GWR [11] (Parisi et al. 2017, gwr-tb reference rules).

        Fixed threshold; insertion needs ``r_b < r_T``; the reference's distance and activation
        (``distance="gwr"``); eq. 3 as a gamma memory; habituation on update steps only; every
        edge ages each step, pruning at epoch ends, ``max_age = 600`` (the reference's value).
        Not copied from the reference: no cap on the number of neurons and no self-loops on the
        two initial neurons (both are bugs of the reference; the paper has neither).
        """
        base = dict(threshold_rule="fixed", use_regularity=True, distance="gwr", psi=1.0,
                    context_rule="gamma", habituate_inserts=False, edge_rule="gwr", max_age=600,
                    context_source="bmu", habituate_first=True)
        base.update(overrides)
        return cls(**base)


@dataclass
class Match:
    """Result of a BMU search (no state changed).

    :param b: row of the BMU (-1 if the layer is empty); ``s`` the second BMU (-1 if none).
    :param T_b: distance of the BMU; ``a_b = exp(-T_b)``.
    :param q: scaled query row; ``context``: raw ``(K, d)`` global context used.
    :param T: distances to all live rows (``None`` if empty).
    """

    b: int
    s: int
    T_b: float
    a_b: float
    q: np.ndarray
    context: np.ndarray
    T: np.ndarray | None


class SOARIN:
    """A self-organising adaptive recurrent incremental network layer.

    :param dim: input dimension ``d``.
    :param params: layer parameters.
    :param capacity: initial row capacity (grows by doubling).
    :param temporal: keep directed temporal links (eq. 11) between consecutive winners.
    """

    def __init__(self, dim: int, params: LayerParams | None = None, capacity: int = 64,
                 temporal: bool = False) -> None:
        if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim < 1:
            raise ValueError(f"dim must be a positive integer, got {dim!r}")
        self.dim = int(dim)
        self.params = params if params is not None else LayerParams()
        if not isinstance(self.params, LayerParams):
            raise TypeError(f"params must be LayerParams, got {type(self.params).__name__}")
        K, d = self.params.K, self.dim
        self.K = K
        self._blocks = K + 1
        alpha = self.params.alpha
        self._scale_block = np.sqrt(alpha / d)                     # (K+1,)
        self._scale = np.repeat(self._scale_block, d)               # ((K+1)d,)
        self._scale_ctx = self._scale_block[:K, None].copy()        # (K, 1): eq. 3 reads blocks 0..K-1
        self._ctx_len = K * d
        self._scale_w, self._scale_c = self._scale[:d].copy(), self._scale[d:].copy()
        cap = max(int(capacity), 2)
        self._S = np.zeros((cap, self._blocks * d))
        self._S32 = np.zeros((cap, self._blocks * d), dtype=np.float32)  # float32 mirror of _S
        # float32 screen: |T_approx - T| <= _f32_err * ||q|| * max_j ||S_j|| (see _kernels.gamma_search)
        self._f32_err = 2.0 * 1.01 * (self._blocks * d + 2) * _U32 / (1.0 - (self._blocks * d + 2) * _U32)
        self._bn = np.zeros((cap, self._blocks))                    # squared block norms
        self._sq = np.zeros(cap)                                   # squared row norms
        self._r = np.ones(cap)                                     # regularity
        self._ids = np.full(cap, -1, dtype=np.int64)
        self._gwr = self.params.distance == "gwr"
        self._coef = np.sqrt(alpha * d)                             # scaled block -> alpha_k * raw
        self._vn = np.zeros(cap)                                    # "gwr": ||sum_k alpha_k w_k||^2
        self._edge_gwr = self.params.edge_rule == "gwr"
        self._row: dict[int, int] = {}
        self._extras: dict[str, tuple[np.ndarray, float]] = {}
        self.n = 0
        self.version = 0  # bumped on every insertion/removal (row layout change)
        self._mut = 0     # bumped whenever rows or norms may change in place (adapt, _set_norms)
        self._memo: dict[tuple[bytes, bool, str], tuple[int, int, float, np.ndarray]] = {}
        self._memo_state: tuple[Any, ...] | None = None
        self.next_id = 0
        self.adj: dict[int, dict[int, int]] = {}
        self.temporal = bool(temporal)
        self.t_out: dict[int, dict[int, int]] = {}
        self.t_in: dict[int, set[int]] = {}
        self.rho = float(self.params.a_T)
        self.context = np.zeros((K, d))
        self.prev_id = -1
        # learning steps: adapt(..., touch=True) calls (replay passes touch=False and does not
        # count), except that "gwr" edge layers count every call (their edges store the clock of
        # their last reset and age during replay too)
        self.clock = 0
        self.register_extra("last_win", (), 0.0)  # clock of the neuron's last firing

    # ------------------------------------------------------------------ storage
    def register_extra(self, name: str, tail: tuple[int, ...] = (), fill: float = 0.0) -> None:
        """Add a per-neuron array ``(capacity, *tail)`` kept consistent through removals."""
        self._extras[name] = (np.full((self._S.shape[0], *tail), fill, dtype=float), float(fill))

    def extra(self, name: str) -> np.ndarray:
        """Live view ``(n, *tail)`` of a per-neuron extra array."""
        return self._extras[name][0][: self.n]

    def _grow(self) -> None:
        cap = self._S.shape[0] * 2

        def grown(a: np.ndarray, fill: float) -> np.ndarray:
            out = np.full((cap, *a.shape[1:]), fill, dtype=a.dtype)
            out[: a.shape[0]] = a
            return out

        self._S = grown(self._S, 0.0)
        self._S32 = grown(self._S32, 0.0)
        self._bn = grown(self._bn, 0.0)
        self._sq = grown(self._sq, 0.0)
        self._r = grown(self._r, 1.0)
        self._vn = grown(self._vn, 0.0)
        self._ids = grown(self._ids, -1)
        for k, (a, fill) in list(self._extras.items()):
            self._extras[k] = (grown(a, fill), fill)

    @property
    def capacity(self) -> int:
        """Number of preallocated rows."""
        return int(self._S.shape[0])

    @property
    def ids(self) -> np.ndarray:
        """Stable ids of the live neurons, in row order (copy)."""
        return self._ids[: self.n].copy()

    def row_of(self, nid: int) -> int:
        """Row of a neuron id (``KeyError`` if not alive)."""
        return self._row[int(nid)]

    def id_of(self, row: int) -> int:
        """Stable id of a live row (-1 for -1)."""
        return -1 if row < 0 else int(self._ids[row])

    @property
    def regularity(self) -> np.ndarray:
        """Regularity counters ``r_j`` of the live neurons (copy)."""
        return self._r[: self.n].copy()

    def vectors(self, row: int) -> np.ndarray:
        """Raw ``(K+1, d)`` weight and contexts of one row."""
        return self._S[row].reshape(self._blocks, self.dim) / self._scale_block[:, None]

    def weight(self, row: int) -> np.ndarray:
        """Raw weight ``w`` of one row."""
        return self._S[row, : self.dim] / self._scale_block[0]

    @property
    def weights(self) -> np.ndarray:
        """Raw weights ``(n, d)`` of the live neurons."""
        return self._S[: self.n, : self.dim] / self._scale_block[0]

    @property
    def contexts(self) -> np.ndarray:
        """Raw contexts ``(n, K, d)`` of the live neurons."""
        v = self._S[: self.n].reshape(self.n, self._blocks, self.dim) / self._scale_block[None, :, None]
        return v[:, 1:]

    def _set_norms(self, rows: np.ndarray | int) -> None:
        self._mut += 1
        rows = np.atleast_1d(np.asarray(rows, dtype=np.int64))
        _k.set_norms(self._S, rows, self._bn, self._sq, self._blocks, self.dim)
        if self._gwr:
            _k.gwr_norms(self._S, rows, self._coef, self._blocks, self.dim, self._vn)

    def add_neuron(self, vectors: np.ndarray, regularity: float = 1.0) -> int:
        """Append a neuron from raw ``(K+1, d)`` vectors; return its new stable id."""
        v = np.asarray(vectors, dtype=float)
        if v.shape != (self._blocks, self.dim):
            raise ValueError(f"vectors must have shape {(self._blocks, self.dim)}, got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("vectors must be finite")
        return self._append((v * self._scale_block[:, None]).ravel(), regularity)

    def _append(self, scaled_row: np.ndarray, regularity: float = 1.0) -> int:
        if self.n == self._S.shape[0]:
            self._grow()
        row = self.n
        self._S[row] = scaled_row
        self._S32[row] = self._S[row]
        self._set_norms(row)
        self._r[row] = regularity
        nid = self.next_id
        self.next_id += 1
        self._ids[row] = nid
        self._row[nid] = row
        self.version += 1
        for a, fill in self._extras.values():
            a[row] = fill
        self._extras["last_win"][0][row] = self.clock  # born = fired now
        self.adj[nid] = {}
        self.n += 1
        return nid

    def add_edge(self, a: int, b: int, age: int = 0) -> None:
        """Create (or reset the age of) the undirected edge between ids ``a`` and ``b``.

        With ``edge_rule="gwr"`` the table stores the clock of the last reset (``clock - age``),
        so aging every edge each step costs nothing; :meth:`edges` reports ages.
        """
        if a == b:
            return
        v = self.clock - age if self._edge_gwr else age
        self.adj[a][b] = v
        self.adj[b][a] = v

    def remove_edge(self, a: int, b: int) -> None:
        """Remove the edge between ids ``a`` and ``b`` if present."""
        self.adj[a].pop(b, None)
        self.adj[b].pop(a, None)

    def remove_neuron(self, nid: int, cascade: bool = True) -> list[int]:
        """Remove neuron ``nid`` with its edges and temporal links (row order compacts).

        :param cascade: also remove neighbours left without edges.
        :return: ids removed (``nid`` first).
        """
        nid = int(nid)
        if nid not in self._row:
            raise ValueError(f"neuron id {nid} is not alive")
        nbrs = list(self.adj[nid])
        self._remove_one(nid)
        removed = [nid]
        if cascade:
            for m in nbrs:
                if m in self._row and not self.adj[m]:
                    removed.extend(self.remove_neuron(m, cascade=True))
        return removed

    def _remove_one(self, nid: int) -> None:
        self.version += 1
        row = self._row.pop(nid)
        for m in self.adj.pop(nid):
            self.adj[m].pop(nid, None)
        if self.temporal:
            for m in self.t_out.pop(nid, {}):
                self.t_in[m].discard(nid)
            for m in self.t_in.pop(nid, set()):
                self.t_out[m].pop(nid, None)
        last = self.n - 1
        if row != last:
            self._S[row] = self._S[last]
            self._S32[row] = self._S32[last]
            self._bn[row] = self._bn[last]
            self._sq[row] = self._sq[last]
            self._r[row] = self._r[last]
            self._vn[row] = self._vn[last]
            moved = int(self._ids[last])
            self._ids[row] = moved
            self._row[moved] = row
            for a, _ in self._extras.values():
                a[row] = a[last]
        self._ids[last] = -1
        self.n -= 1
        if self.prev_id == nid:
            self.prev_id = -1

    def link(self, prev: int, nxt: int) -> None:
        """Reinforce the directed temporal link ``prev -> nxt`` by one (eq. 11)."""
        if prev < 0 or nxt < 0 or prev not in self._row or nxt not in self._row:
            return
        out = self.t_out.setdefault(prev, {})
        out[nxt] = out.get(nxt, 0) + 1
        self.t_in.setdefault(nxt, set()).add(prev)

    def next_of(self, nid: int) -> int:
        """Most frequent successor of ``nid`` (eq. 12), -1 if none (ties: smallest id)."""
        out = self.t_out.get(int(nid))
        if not out:
            return -1
        best = max(out.values())
        return min(k for k, v in out.items() if v == best)

    # ------------------------------------------------------------------ learning
    def reset_context(self) -> None:
        """Clear the gamma context and the previous winner (keeps the map)."""
        self.context = np.zeros((self.K, self.dim))
        self.prev_id = -1

    def reset_threshold(self) -> None:
        """Reset the adaptive threshold to its baseline (mismatch / EML feedback)."""
        self.rho = self.params.reset_value

    def _context_after(self, row: int) -> np.ndarray:
        """Eq. 3: the context the next step sees if ``row`` is the winner now."""
        return self._context_from(self._S[row])

    def _context_from(self, scaled_row: np.ndarray) -> np.ndarray:
        """Eq. 3 from a stored (scaled) row (``context_rule`` picks the reading)."""
        if self.K == 0:
            return self.context
        out = np.empty((self.K, self.dim))
        if self.params.context_rule == "gamma":
            _k.context_from_gamma(scaled_row, self.K, self.dim, self._scale_block,
                                  float(self.params.beta), out)
        else:
            _k.context_from(scaled_row, self.K, self.dim, self._scale_block, float(self.params.beta), out)
        return out

    def match(self, x: np.ndarray, exact: bool = True, reuse: bool = False) -> Match:
        """Find the BMU and second BMU of input ``x`` under the current context (eqs. 1-2).

        :param x: ``(dim,)`` input (not validated here; :meth:`step` validates).
        :param exact: compute every distance in float64. ``False`` screens Gamma-distance
            layers of ``F32_MIN_ROWS`` rows or more in float32 and re-ranks the rows that can
            win in float64: ``b``, ``s`` and ``T_b`` are float64-accurate, ``T`` of the other
            rows only float32-accurate (relative error ~1e-6).
        :param reuse: a frozen caller (``DMARM.step`` with ``learn=False``): a search for the
            same scaled query (the same bytes) on the unchanged layer returns the stored
            result of the last 8 such searches (a copy of its ``T``) instead of searching
            again. The episodic and semantic queries of a frozen map repeat whenever the BMUs
            that make them (the working BMU's weight, the previous BMU's context) do.
        """
        q = np.empty(self._blocks * self.dim)
        _k.build_query(x, self.context, self._scale, q)
        n = self.n
        if n == 0:
            return Match(-1, -1, math.inf, 0.0, q, self.context, None)
        if reuse:
            st = self._memo_state
            if st is None or st[0] != self.version or st[1] != self._mut or st[2] != n \
                    or st[3] is not self._S or st[4] is not self._row:
                self._memo.clear()
                self._memo_state = (self.version, self._mut, n, self._S, self._row)
            key = (q.tobytes(), bool(exact or n < F32_MIN_ROWS), self.params.distance)
            hit = self._memo.pop(key, None)
            if hit is None:
                m = self._search(q, n, exact)
                hit = (m.b, m.s, m.T_b, m.T.copy())
                if len(self._memo) >= 8:
                    del self._memo[next(iter(self._memo))]
                self._memo[key] = hit
                return m
            self._memo[key] = hit        # the most recent last
            b, s, T_b, T = hit
            return Match(b, s, T_b, math.exp(-T_b), q, self.context, T.copy())
        return self._search(q, n, exact)

    def _search(self, q: np.ndarray, n: int, exact: bool) -> Match:
        """:meth:`match` for the scaled query ``q`` on the ``n`` live rows."""
        T = np.empty(n)
        if self._gwr:
            b, s, T_b = _k.gwr_search(self._S, self._vn, n, q, self._coef, self._blocks, T)
        elif self.params.distance != "gamma":
            b, s, T_b = _k.cosine_search(self._S, self._sq, self._bn, n, q, self._blocks,
                                         self.params.distance == "cosine-printed", T)
        else:
            b, s, T_b, ok = _k.gamma_search(self._S, self._S32, self._sq, n, q, self._f32_err,
                                            not exact and n >= F32_MIN_ROWS, T)
            if not ok:  # float32 could overflow: the float64 search
                b, s, T_b, ok = _k.gamma_search(self._S, self._S32, self._sq, n, q, self._f32_err, False, T)
        return Match(b, s, T_b, math.exp(-T_b), q, self.context, T)

    def distances(self, q: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The layer's distance from a scaled query ``q`` (``Match.q``) to the given rows."""
        rows = np.asarray(rows, dtype=np.int64)
        T = np.empty(rows.size)
        if rows.size == 0:
            return T
        S = np.ascontiguousarray(self._S[rows])
        if self._gwr:
            _k.gwr_search(S, np.ascontiguousarray(self._vn[rows]), rows.size, q, self._coef, self._blocks, T)
        elif self.params.distance != "gamma":
            _k.cosine_search(S, np.ascontiguousarray(self._sq[rows]), np.ascontiguousarray(self._bn[rows]),
                             rows.size, q, self._blocks, self.params.distance == "cosine-printed", T)
        else:
            d = S - q[None, :]
            T[:] = np.einsum("ij,ij->i", d, d)
        return T

    def adapt(self, m: Match, allow_insert: bool = True, rate: float = 1.0,
              force_novel: bool = False, force_insert: bool = False,
              touch: bool = True) -> tuple[int, bool, list[int]]:
        """Learn from a match: insert (eqs. 5-6) or update (eqs. 7-8), edges, regularity, eq. 9.

        :param m: the match returned by :meth:`match` for this input (same state).
        :param allow_insert: extra insertion condition from outside (e.g. label mismatch).
        :param rate: extra factor on the learning rates (``psi`` of eqs. 18-19).
        :param force_novel: treat the input as novel whatever its activation (label mismatch
            under ``label_insertion="mismatch"``); the regularity condition still applies.
        :param force_insert: insert whatever the activation and regularity (``"always"``).
        :param touch: record this step as a use of the winner and advance the layer's clock
            (``max_neurons`` eviction and ``max_idle`` removal read it); replay passes ``False``.
        :return: (winner id, inserted, removed ids). The winner is the new neuron on insertion.
        """
        self._mut += 1
        p = self.params
        q = m.q
        if self._edge_gwr:
            self.clock += 1  # "gwr" edges: every edge ages by one per learning step
        if self.n < 2:  # initialisation: the first two inputs become neurons
            b_id = self.id_of(m.b)
            row = q.copy()
            if p.context_rule == "gamma":  # gwr-tb: an initial neuron's contexts equal its weight
                row = (np.tile(q[: self.dim] / self._scale_block[0], self._blocks) * self._scale)
            nid = self._append(row)
            if b_id >= 0:
                self.add_edge(nid, b_id)
            self._finish(self._row[nid])
            if touch and not self._edge_gwr:
                self.clock += 1
            return nid, True, []
        b, s = m.b, m.s
        b_id, s_id = int(self._ids[b]), int(self._ids[s])
        a_b, r_b = m.a_b, float(self._r[b])
        novel = a_b < self.rho
        if novel and p.threshold_rule == "r2":
            novel = a_b < (1.0 - r_b) * a_b + r_b * self.rho - p.margin
        insert = force_insert or ((novel or force_novel) and allow_insert
                                  and (not p.use_regularity or r_b < p.r_T))
        row_of = self._row
        gwr_edges = self._edge_gwr
        if gwr_edges and not insert:  # GWR: connect b-s first, so s adapts as a neighbour
            self.add_edge(b_id, s_id)
        removed: list[int] = []
        if insert and p.max_neurons is not None and self.n >= p.max_neurons:
            removed += self._evict(self.n - p.max_neurons + 1, (b_id, s_id))
            b, s = row_of[b_id], row_of[s_id]
        rows = np.array([b] + [row_of[k] for k in self.adj[b_id]], dtype=np.int64)  # BMU first
        ctx_b = None
        if insert:
            if p.context_source == "bmu":
                ctx_b = self._context_from(self._S[b])
            nid = self._append(0.5 * (q + self._S[b]))
            self.remove_edge(b_id, s_id)
            winner = nid
        else:
            nid = -1
            winner = b_id
            ctx_b = self._context_from(self._S[b])  # eq. 3 uses the BMU's vectors before its update
        # eqs. 7-8 (BMU gamma_b, neighbours gamma_n, scaled by r_j) unless inserting; eq. 10 on
        # every step, or on update steps only (habituate_inserts=False)
        if not insert or p.habituate_inserts:
            g_b = float(p.gamma_b * rate)
            if p.habituate_first and r_b > 0.0:  # the kernel scales by the old r_b: pass the ratio
                g_b *= (r_b + p.tau_b * (p.kappa * (1.0 - r_b) - 1.0)) / r_b
            _k.update(self._S, self._S32, self._bn, self._sq, self._r, rows, q, g_b,
                      float(p.gamma_n * rate), float(p.tau_b), float(p.tau_n), float(p.kappa), not insert,
                      self._blocks, self.dim)
            if self._gwr and not insert:
                _k.gwr_norms(self._S, rows, self._coef, self._blocks, self.dim, self._vn)
        # threshold (eq. 9 reading)
        if insert:
            self.rho = p.reset_value
        elif p.threshold_rule == "literal":
            self.rho = (1.0 - r_b) * a_b + r_b * self.rho
        elif p.threshold_rule == "r1":
            self.rho = min(p.a_T, (1.0 - r_b) * a_b + r_b * self.rho)
        if gwr_edges:  # ages are implicit (clock - stamp); pruning waits for the epoch end
            if insert:
                self.add_edge(nid, b_id)
                self.add_edge(nid, s_id)
        else:
            # edges: age the BMU's edges, connect b-s (or N-b, N-s), prune
            eb = self.adj[b_id]
            for k in eb:
                eb[k] += 1
                self.adj[k][b_id] = eb[k]
            if insert:
                self.add_edge(nid, b_id)
                self.add_edge(nid, s_id)
            else:
                self.add_edge(b_id, s_id)
            old = [k for k, age in eb.items() if age > p.max_age]
            for k in old:
                self.remove_edge(b_id, k)
                if not self.adj[k]:
                    self._remove_one(k)
                    removed.append(k)
        if ctx_b is None:
            self._finish(self._row[winner])
        else:
            self.context, self.prev_id = ctx_b, winner
        if touch:
            self._extras["last_win"][0][self._row[winner]] = self.clock
            if not gwr_edges:  # "gwr" layers advance their clock at the start of every call
                self.clock += 1
            if (p.max_idle is not None or p.probation_idle is not None) and self.clock % IDLE_CHECK == 0:
                removed += self.prune_idle(protect=(winner, b_id, s_id))
        if gwr_edges and p.epoch_steps and self.clock % p.epoch_steps == 0:
            removed.extend(self.end_epoch())
        return winner, insert, removed

    def end_epoch(self, remove_isolated: bool = True) -> list[int]:
        """End of an epoch under ``edge_rule="gwr"``: remove every edge older than ``max_age``
        (steps since it was last set), then every neuron without edges. Other edge rules prune
        as they go: nothing to do. The context and previous winner are kept.

        :param remove_isolated: ``False`` keeps neurons without edges (they can win and be
            reconnected), as gwr-tb does between the epochs of one batch training run; a
            stream has no end of training, so the default removes them at every epoch end.
        :return: ids of the removed neurons.
        """
        if not self._edge_gwr:
            return []
        lim, now = self.params.max_age, self.clock
        old = [(a, b) for a, nb in self.adj.items() for b, st in nb.items() if a < b and now - st > lim]
        for a, b in old:
            self.remove_edge(a, b)
        if not remove_isolated:
            return []
        removed = [k for k, nb in self.adj.items() if not nb]
        for k in removed:
            self._remove_one(k)
        return removed

    # ------------------------------------------------------------------ bounded growth
    def _remove_with_orphans(self, victims: list[int], protect: tuple[int, ...]) -> list[int]:
        """Remove ``victims``, then neighbours left without edges (never the ``protect`` ids)."""
        removed: list[int] = []
        keep = set(protect)
        for nid in victims:
            if nid not in self._row:
                continue
            nbrs = list(self.adj[nid])
            self._remove_one(nid)
            removed.append(nid)
            stack = [m for m in nbrs if m not in keep]
            while stack:
                m = stack.pop()
                if m not in self._row or self.adj[m]:
                    continue
                if self.n > 2:
                    self._remove_one(m)
                    removed.append(m)
                else:  # a layer keeps two neurons: re-connect the pair instead
                    other = next((k for k in self._row if k != m), None)
                    if other is not None:
                        self.add_edge(m, other)
        return removed

    def _evict(self, count: int, protect: tuple[int, ...]) -> list[int]:
        """Capacity eviction: remove ``count`` neurons (not ``protect``) in ``params.eviction`` order."""
        last = self._extras["last_win"][0][: self.n].copy()
        if self.params.eviction == "irregular-first":  # regular neurons rank after every irregular one
            last[self._r[: self.n] < self.params.r_T] += self.clock + 1.0
        for nid in protect:
            if nid in self._row:
                last[self._row[nid]] = math.inf
        count = min(count, self.n - len(protect))
        if count <= 0:
            return []
        rows = [int(np.argmin(last))] if count == 1 else np.argsort(last, kind="stable")[:count]
        return self._remove_with_orphans([int(self._ids[r]) for r in rows], protect)

    def prune_idle(self, max_idle: int | None = None, protect: tuple[int, ...] = ()) -> list[int]:
        """Removal by inactivity: neurons whose last firing is more than ``max_idle`` learning
        steps ago (default ``params.max_idle``), and neurons still irregular (``r >= r_T``) idle
        for more than ``params.probation_idle``, go with their edges, links and extras;
        neighbours left without edges follow. Keeps at least two neurons and the ``protect`` ids.

        :return: ids removed.
        """
        limit = self.params.max_idle if max_idle is None else max_idle
        probation = self.params.probation_idle
        if (limit is None and probation is None) or self.n <= 2:
            return []
        last = self._extras["last_win"][0][: self.n]
        idle = np.zeros(self.n, dtype=bool) if limit is None else last < self.clock - limit
        if probation is not None:  # never became regular and idle for the probation time
            idle |= (self._r[: self.n] >= self.params.r_T) & (last < self.clock - probation)
        rows = np.flatnonzero(idle)
        if rows.size == 0:
            return []
        keep = set(protect)
        # oldest first, and never empty the layer below two neurons
        rows = rows[np.argsort(last[rows], kind="stable")][: max(self.n - 2, 0)]
        victims = [int(self._ids[r]) for r in rows if int(self._ids[r]) not in keep]
        return self._remove_with_orphans(victims, protect)

    def _finish(self, winner_row: int) -> None:
        self.context = self._context_after(winner_row)
        self.prev_id = int(self._ids[winner_row])

    def observe(self, m: Match) -> int:
        """Frozen step: advance the context from the BMU without learning; return its id."""
        if m.b < 0:
            return -1
        self.context = self._context_after(m.b)
        self.prev_id = int(self._ids[m.b])
        return self.prev_id

    def step(self, x: np.ndarray, learn: bool = True) -> tuple[int, float, bool]:
        """Convenience: match and (optionally) learn one input; return (winner id, a_b, inserted)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.dim,):
            raise ValueError(f"x must have shape ({self.dim},), got {x.shape}")
        check_input_range(x, "x")
        m = self.match(x)
        if not learn:
            return self.observe(m), m.a_b, False
        w, ins, _ = self.adapt(m)
        return w, m.a_b, ins

    def edges(self) -> list[tuple[int, int, int]]:
        """Undirected edges as ``(id_a, id_b, age)`` with ``id_a < id_b``."""
        if self._edge_gwr:
            now = self.clock
            return [(a, b, now - st) for a, nb in self.adj.items() for b, st in nb.items() if a < b]
        return [(a, b, age) for a, nb in self.adj.items() for b, age in nb.items() if a < b]

    def temporal_links(self) -> list[tuple[int, int, int]]:
        """Directed temporal links as ``(prev_id, next_id, count)``."""
        return [(a, b, c) for a, out in self.t_out.items() for b, c in out.items()]

    def consistency_errors(self) -> list[str]:
        """Problems with the neuron-indexed structures (empty list when consistent)."""
        err: list[str] = []
        n = self.n
        ids = self._ids[:n]
        if len(set(ids.tolist())) != n or np.any(ids < 0):
            err.append("ids of live rows are not unique and non-negative")
        if np.any(self._ids[n:] != -1):
            err.append("rows beyond n carry ids")
        if self._row != {int(i): k for k, i in enumerate(ids)}:
            err.append("id -> row map disagrees with the id array")
        live = set(self._row)
        if set(self.adj) != live:
            err.append("edge table keys differ from live neurons")
        for a, nb in self.adj.items():
            for b, age in nb.items():
                if b not in live or self.adj.get(b, {}).get(a) != age or a == b:
                    err.append(f"edge {a}-{b} is dangling, asymmetric or a loop")
        for a, out in self.t_out.items():
            for b, c in out.items():
                if a not in live or b not in live or c < 1 or a not in self.t_in.get(b, set()):
                    err.append(f"temporal link {a}->{b} is dangling or inconsistent")
        for b, ins in self.t_in.items():
            for a in ins:
                if b not in self.t_out.get(a, {}):
                    err.append(f"reverse temporal index {a}->{b} has no link")
        if not np.all(np.isfinite(self._S[:n])) or not np.all(np.isfinite(self._r[:n])):
            err.append("non-finite weights or regularity")
        for k, (a, _) in self._extras.items():
            if not np.all(np.isfinite(a[:n])):
                err.append(f"non-finite values in extra {k!r}")
        with np.errstate(over="ignore"):  # rows beyond float32 range are flagged by _range_errors
            mirror_ok = np.array_equal(self._S32[:n], self._S[:n].astype(np.float32))
        if not mirror_ok:
            err.append("float32 search mirror differs from the rows")
        blk = self._S[:n].reshape(n, self._blocks, self.dim)
        if n and not np.allclose(self._bn[:n], np.einsum("rkd,rkd->rk", blk, blk)):
            err.append("cached norms are stale")
        if n >= 2 and not self._edge_gwr and any(not nb for nb in self.adj.values()):
            err.append("isolated neuron left in the layer")
        if not math.isfinite(self.rho) or not np.all(np.isfinite(self.context)):
            err.append("rho (threshold) or context is non-finite")
        err.extend(self._range_errors())
        return err

    def _range_errors(self) -> list[str]:
        """Values outside their meaningful range (the checks ``DMARM.load`` also applies)."""
        err: list[str] = []
        n = self.n
        if not 0.0 <= self.rho <= 1.0:  # NaN fails too
            err.append(f"rho (activation threshold) must be in [0, 1], got {self.rho!r}")
        r = self._r[:n]
        if n and not (np.all(r >= 0.0) and np.all(np.isfinite(r))):
            err.append("r (regularity) has negative or non-finite values")
        if n and not np.all(np.abs(self._S[:n] / self._scale) <= MAX_ABS_INPUT):
            err.append(f"S (weights/contexts) has non-finite values or magnitudes beyond {MAX_ABS_INPUT:g}")
        if n and not (np.all(np.isfinite(self._sq[:n])) and np.all(np.isfinite(self._bn[:n]))):
            err.append("cached squared norms are non-finite (weights too large)")
        if self.context.shape != (self.K, self.dim):
            err.append(f"context must have shape {(self.K, self.dim)}, got {self.context.shape}")
        elif not np.all(np.abs(self.context) <= MAX_ABS_INPUT):
            err.append(f"context has non-finite values or magnitudes beyond {MAX_ABS_INPUT:g}")
        now = self.clock if self._edge_gwr else 0  # "gwr" edges store stamps: age = clock - stamp
        if any((now - v if self._edge_gwr else v) < 0 for nb in self.adj.values() for v in nb.values()):
            err.append("edges: negative edge age")
        if n and int(self._ids[:n].max()) >= self.next_id:
            err.append(f"next_id {self.next_id} is not above every live id (max {int(self._ids[:n].max())})")
        if self.prev_id != -1 and self.prev_id not in self._row:
            err.append(f"prev_id {self.prev_id} is neither -1 nor a live neuron")
        return err

    def nbytes(self) -> int:
        """Bytes held by this layer: allocated arrays plus edge/link containers (``sys.getsizeof``)."""
        arr = self._S.nbytes + self._S32.nbytes + self._bn.nbytes + self._sq.nbytes + self._r.nbytes + self._ids.nbytes
        arr += sum(a.nbytes for a, _ in self._extras.values())
        cont = sys.getsizeof(self._row) + sys.getsizeof(self.adj) + sys.getsizeof(self.t_out)
        cont += sys.getsizeof(self.t_in)
        cont += sum(sys.getsizeof(v) for v in self.adj.values())
        cont += sum(sys.getsizeof(v) for v in self.t_out.values())
        cont += sum(sys.getsizeof(v) for v in self.t_in.values())
        n_int = len(self._row) + sum(len(v) for v in self.t_out.values())  # int objects > 256
        return int(arr + cont + 28 * n_int)
