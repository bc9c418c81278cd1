"""DM-ARM: working -> episodic -> semantic SOARIN layers, replay, labels, map export, save/load."""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np
from numba import njit

from dmarm_gym.memory import _kernels as _k
from dmarm_gym.memory.soarin import MAX_ABS_INPUT, SOARIN, LayerParams, check_input_range

FORMAT_NAME = "dmarm-gym-memory"
FORMAT_VERSION = 1
LAYERS = ("working", "episodic", "semantic")
VARIANTS = ("soarin", "gamma-gwr")
LABEL_INSERTION = ("and", "mismatch", "always")
#: label readouts (docs/model.md, "Label readout"; the default is "working-weight-and-episodic")
READOUTS = ("nearest", "neighbourhood", "votes", "episodic", "episodic-nearest", "episodic-knn",
            "episodic-neighbourhood", "working", "working-episodic", "working-and-episodic", "layers",
            "working-weight", "working-bmu-weight", "working-weight-and-episodic")


@dataclass
class StepResult:
    """What one :meth:`DMARM.step` saw and did.

    BMU ids are the neurons that represent the input after the step (the new neuron when the
    layer inserted); activations are ``exp(-T_b)`` of the best match found before learning.
    ``label``/``confidence``/``label_belief`` are the semantic prediction made before this
    step's learning. ``location`` is the stored location of the episodic BMU (or ``None``).
    """

    wm_bmu: int
    em_bmu: int
    sm_bmu: int
    wm_activation: float
    em_activation: float
    sm_activation: float
    wm_inserted: bool
    em_inserted: bool
    sm_inserted: bool
    label: str | None
    confidence: float
    label_belief: np.ndarray
    location: np.ndarray | None
    quantisation_error: float
    removed: dict[str, list[int]] = field(default_factory=dict)


def matched_a_T(a_T: float, input_dim: int) -> float:
    """Gamma-GWR (``distance="gwr"``) threshold with the same insertion distance as ``a_T``
    under the averaged squared distance of eq. 2 when every block is off by the same vector:
    ``T_gwr = ||D||`` and ``T = ||D||^2 / d``, so ``a_gwr = exp(-sqrt(-d ln a_T))``."""
    return math.exp(-math.sqrt(-int(input_dim) * math.log(a_T)))


#: Gamma-GWR in DM-ARM: learning steps per epoch and edge age limit (docs/model.md)
GWR_EPOCH_STEPS = 1000
GWR_MAX_AGE = 5000


#: SOARIN's default bounds per layer: capacity cap and removal by inactivity (learning steps);
#: episodic neurons that never became regular go after 2,500 idle steps (about one office traverse)
SOARIN_BOUNDS: dict[str, dict[str, int]] = {
    "working": {"max_neurons": 6000, "max_idle": 10_000},
    "episodic": {"max_neurons": 1000, "max_idle": 10_000, "probation_idle": 2500},
    "semantic": {"max_neurons": 750, "max_idle": 20_000},
}
#: SOARIN's default replay budget (sequences per docked replay)
SOARIN_REPLAY_BUDGET = 128


def _layer_defaults(variant: str, input_dim: int = 64) -> dict[str, dict[str, Any]]:
    """Per-layer parameter defaults of a variant (see docs/model.md for the choice)."""
    if variant == "gamma-gwr":
        # the published rules in every layer (WML too: GWR inserts only from habituated BMUs);
        # thresholds matched to SOARIN's .999 / .999 / .997 for this input dimension
        kw = dict(epoch_steps=GWR_EPOCH_STEPS, max_age=GWR_MAX_AGE)
        wm = LayerParams.gamma_gwr(a_T=matched_a_T(0.999, input_dim), **kw)
        em = LayerParams.gamma_gwr(a_T=matched_a_T(0.999, input_dim), **kw)
        sm = LayerParams.gamma_gwr(a_T=matched_a_T(0.997, input_dim), **kw)
    else:
        # WML: the EML -> WML feedback resets rho_wm to the baseline a_T (no lower R1 reset):
        # on the world stream the lower reset cost 7-12% TQE (docs/model.md, "World stream")
        # bounded lifelong learning (docs/model.md, "Bounded growth"): removal by inactivity
        # (10,000 / 20,000 learning steps, about 4 / 8 office traverses) and a capacity cap
        wm = LayerParams(a_T=0.999, threshold_rule="r1", a_reset=None, **SOARIN_BOUNDS["working"])
        em = LayerParams(a_T=0.999, threshold_rule="r1", a_reset=0.997, use_regularity=True,
                         **SOARIN_BOUNDS["episodic"])
        sm = LayerParams(a_T=0.997, threshold_rule="r1", a_reset=0.995, use_regularity=True,
                         distance="cosine", psi=0.001, max_age=500, **SOARIN_BOUNDS["semantic"])
    return {"working": wm.to_dict(), "episodic": em.to_dict(), "semantic": sm.to_dict()}


#: per-neuron arrays added after format version 1 was fixed: files without them still load
_OPTIONAL_EXTRAS = frozenset({"fired", "active_rests", "hdg", "last_win", ("episodic", "votes"),
                              ("working", "votes")})


#: squared-norm bound of the fast input check: ``x @ x <= this`` implies ``|x_i| <= MAX_ABS_INPUT``
_MAX_SQ = MAX_ABS_INPUT * MAX_ABS_INPUT


def _real_array(x: Any, name: str, what: str) -> np.ndarray:
    """``x`` as a float64 array; strings, complex and object input raise ``TypeError``."""
    if isinstance(x, (str, bytes)) or x is None:
        raise TypeError(f"{name} must be {what}, got {type(x).__name__}")
    try:
        raw = x if isinstance(x, np.ndarray) else np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be {what}: {exc}") from None
    if raw.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be {what} (real numbers), got dtype {raw.dtype}")
    return raw.astype(float, copy=False)


def add_label_vote(votes: np.ndarray, index: int) -> None:
    """The label rule on one neuron's vote counts (in place): every count decays by 0.1 (not
    below 0), then the heard label ``index`` gains 1."""
    votes -= 0.1
    np.maximum(votes, 0.0, out=votes)
    votes[index] += 1.0


def label_of(labels: tuple[str, ...], belief: np.ndarray) -> tuple[str | None, float]:
    """``(label, confidence)`` of a belief vector: its largest entry (first on ties), or
    ``(None, 0.0)`` when the belief is all zeros."""
    bl = belief.tolist()
    if sum(bl) > 0:
        conf = max(bl)
        return labels[bl.index(conf)], conf
    return None, 0.0


def _weight_distances(layer: SOARIN, q: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances from the input block of the scaled query ``q`` to the weight
    blocks of ``rows`` (the readouts' "nearest by weight"; a row's value does not depend on
    the other rows)."""
    diff = layer._S[rows, :layer.dim] - q[:layer.dim]  # block 0 of a row is the weight times one constant
    return np.einsum("ij,ij->i", diff, diff)


#: labelled rows from which the readouts screen before the exact distances (below: all exact)
_SCREEN_MIN_ROWS = 64


def _first_nearest(lab: np.ndarray, approx: np.ndarray, slack: float,
                   exact: Any) -> int:
    """The row of ``lab`` with the smallest ``exact(rows)`` value, the first in ``lab`` order
    on ties, as ``lab[argmin(exact(lab))]``, from ``approx``: values within ``slack`` of the
    exact ones. Only the rows within ``2 * slack`` of the smallest approximation can be (or
    tie with) the nearest; they keep their ``lab`` order, so the first nearest among them is
    the first nearest of all."""
    cand = lab[approx <= approx.min() + 2.0 * slack]
    if cand.size == 1:
        return int(cand[0])
    return int(cand[int(np.argmin(exact(cand)))])


def _nearest_by_weight_row(layer: SOARIN, lab: np.ndarray, q: np.ndarray) -> int:
    """``lab[argmin(_weight_distances(layer, q, lab))]`` without the distances of every row:
    ``||w_j||^2 - 2 w_j.q + ||q||^2`` from the layer's cached block norms and compiled dot
    products screen the rows (float64 rounding of those terms is below 1e-13 of their sum; the
    slack allows 1e-10), then the few rows that can be nearest get the exact distances."""
    if lab.size < _SCREEN_MIN_ROWS:
        return int(lab[int(np.argmin(_weight_distances(layer, q, lab)))])
    d = layer.dim
    q0 = np.ascontiguousarray(q[:d])
    qq = float(q0 @ q0)
    approx, bmax = _weight_screen(layer._S, layer._bn, lab, q0)
    slack = 1e-10 * (bmax + qq + 2.0 * math.sqrt(bmax * qq)) + 1e-300
    return _first_nearest(lab, approx, slack, lambda rows: _weight_distances(layer, q, rows))


@njit(cache=True, nogil=True)
def _weight_screen(S, bn, lab, q0):  # pragma: no cover - compiled
    """``(||w_j||^2 - 2 w_j.q0 for j in lab, max ||w_j||^2)`` (``bn[:, 0]``: the weights'
    squared norms), without the constant ``||q0||^2``."""
    d = q0.shape[0]
    out = np.empty(lab.shape[0])
    bmax = 0.0
    for k in range(lab.shape[0]):
        j = lab[k]
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        a3 = 0.0
        i = 0
        while i + 4 <= d:
            a0 += S[j, i] * q0[i]
            a1 += S[j, i + 1] * q0[i + 1]
            a2 += S[j, i + 2] * q0[i + 2]
            a3 += S[j, i + 3] * q0[i + 3]
            i += 4
        while i < d:
            a0 += S[j, i] * q0[i]
            i += 1
        b = bn[j, 0]
        out[k] = b - 2.0 * ((a0 + a1) + (a2 + a3))
        if b > bmax:
            bmax = b
    return out, bmax


def _nearest_by_distance_row(layer: SOARIN, lab: np.ndarray, q: np.ndarray, T: np.ndarray | None) -> int:
    """``lab[argmin(layer.distances(q, lab))]``; with ``T``, the distances of every row that the
    layer's BMU search for this ``q`` wrote (:meth:`SOARIN.match` of a Gamma-distance layer
    that has not changed since), only the rows that can be nearest get the exact distances.

    The search's values are exact but for rows it screened in float32, which are off by at
    most its bound ``E = f32_err * sqrt(max ||S_j||^2 * ||q||^2) + 1e-12 (1 + ...)``
    (``memory._kernels.gamma_search``); the slack is twice that."""
    if T is None or T.shape[0] != layer.n or layer._gwr or layer.params.distance != "gamma" \
            or lab.size < _SCREEN_MIN_ROWS:
        return int(lab[int(np.argmin(layer.distances(q, lab)))])
    qq = float(q @ q)
    sq_max = float(layer._sq[:layer.n].max())
    slack = 2.0 * (layer._f32_err * math.sqrt(sq_max * qq) + 1e-12 * (1.0 + qq + sq_max))
    return _first_nearest(lab, T[lab], slack, lambda rows: layer.distances(q, rows))


def _check_dim(x: Any, dim: int, name: str = "x") -> np.ndarray:
    if type(x) is np.ndarray and x.dtype == np.float64:  # the common case: no conversion
        a = x
    else:
        a = _real_array(x, name, f"an array of {dim} floats")
    if a.shape != (dim,):
        raise ValueError(f"{name} must have shape ({dim},), got {a.shape}")
    # x.x within bound implies finite entries of bounded size (NaN/inf propagate); else the full
    # check. vdot: no floating-point warning when the square overflows to inf
    if not float(np.vdot(a, a)) <= _MAX_SQ:
        check_input_range(a, name)
    return a


class DMARM:
    """Declarative Memory Adaptive Recurrent Model (WML -> EML -> SML).

    :param input_dim: length of the feature vectors (expected roughly in ``[0, 1]``).
    :param labels: fixed vocabulary of place labels.
    :param config: dict merged over :meth:`default_config` (unknown keys raise ``ValueError``).
    :param variant: ``"soarin"`` (DM-ARM) or ``"gamma-gwr"`` (the same code as the paper's
        baseline: fixed thresholds, GWR habituation, plain Gamma distance, no ``psi``).
    :param seed: seed of the internal ``numpy.random.Generator`` (replay order).
    """

    def __init__(self, input_dim: int, labels: Sequence[str] = (), config: dict | None = None,
                 variant: str = "soarin", seed: int | None = None) -> None:
        if isinstance(input_dim, bool) or not isinstance(input_dim, (int, np.integer)) or input_dim < 1:
            raise ValueError(f"input_dim must be a positive integer, got {input_dim!r}")
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        if isinstance(labels, str):
            raise TypeError("labels must be a sequence of strings, not a single string")
        labels = tuple(labels)
        for lab in labels:
            if not isinstance(lab, str):
                raise TypeError(f"labels must be strings, got {type(lab).__name__} {lab!r}")
        if len(set(labels)) != len(labels):
            raise ValueError(f"labels must be unique, got {labels}")
        self.input_dim = int(input_dim)
        self.labels: tuple[str, ...] = labels
        self._label_index = {lab: i for i, lab in enumerate(labels)}
        self.variant = variant
        self.config = self._merge_config(config, variant, self.input_dim)
        self.rng = np.random.default_rng(seed)
        cap = int(self.config["capacity"])
        self.wm = SOARIN(self.input_dim, LayerParams.from_dict(self.config["working"]), cap)
        self.em = SOARIN(self.input_dim, LayerParams.from_dict(self.config["episodic"]), cap,
                         temporal=True)
        self.sm = SOARIN(self.input_dim, LayerParams.from_dict(self.config["semantic"]), cap)
        self.em.register_extra("loc", (2,), 0.0)
        self.em.register_extra("loc_n", (), 0.0)
        self.em.register_extra("fired", (), 0.0)         # won (or was born) since the last rest
        self.em.register_extra("active_rests", (), 0.0)  # rests at which ``fired`` was set
        self.em.register_extra("hdg", (2,), 0.0)         # mean heading (cos, sin); 0: unknown
        self.sm.register_extra("votes", (max(len(labels), 1),), 0.0)
        self.em.register_extra("votes", (max(len(labels), 1),), 0.0)  # readout="episodic"
        self.wm.register_extra("votes", (max(len(labels), 1),), 0.0)  # readout="working"
        self.n_steps = 0
        self.last_em_distances: np.ndarray | None = None
        self.meta: dict[str, Any] = {}  # saved with the map, e.g. {"floor": "office"}
        self._label_version = 0
        self._belief_cache: tuple | None = None
        self._ep_cache: tuple | None = None
        self._wm_cache: tuple | None = None
        self._belief_scale = max(-math.log(max(self.sm.params.a_T, 1e-300)), 1e-12)

    # ------------------------------------------------------------------ config
    @staticmethod
    def default_config(variant: str = "soarin", input_dim: int = 64) -> dict[str, Any]:
        """Default configuration of a variant (a fresh dict).

        :param input_dim: feature dimension; Gamma-GWR's thresholds depend on it
            (:func:`matched_a_T`), SOARIN's do not.
        """
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        cfg: dict[str, Any] = _layer_defaults(variant, input_dim)
        cfg.update({
            "belief_k": 1,          # labelled semantic neurons read for the label belief
            # how the belief is read (READOUTS; docs/model.md, "Label readout"): the default
            # "working-weight-and-episodic" averages the working and the episodic layer's answers
            # (each the labelled neuron whose weight is nearest to the layer's input; contexts
            # do not enter); "nearest" is the paper's (the nearest labelled semantic neuron(s))
            "readout": "working-weight-and-episodic",
            "location_cap": 20,     # running-mean count cap of stored locations
            "replay_length": None,  # None: K_sm + K_em + 1 (eqs. 13-14)
            "capacity": 64,         # initial rows per layer (grows by doubling)
            # labelled SML insertion: "and" novelty AND wrong label (+ regularity); "mismatch": a
            # wrong label alone is novel (+ regularity); "always": a wrong label always inserts
            "label_insertion": "always",
            # after each replay, remove episodic neurons that fired during exactly one traverse
            # and not at all during the next: one-off inputs (a person passing) are forgotten
            "rest_pruning": False,
            # sequences per docked replay (None: one from every episodic neuron); starts are
            # drawn from the episodic neurons that fired since the previous replay
            "replay_budget": SOARIN_REPLAY_BUDGET if variant == "soarin" else None,
            # metres: an episodic BMU whose stored location is farther than this from the known
            # pose is a mismatch and a new neuron is inserted there (None: off, the paper)
            "location_mismatch": None,
            # degrees: also a mismatch when the pose's heading differs from the BMU's mean
            # heading by more than this (None: off; needs poses with theta)
            "heading_mismatch": None,
        })
        return cfg

    @classmethod
    def _merge_config(cls, config: dict | None, variant: str, input_dim: int = 64) -> dict[str, Any]:
        cfg = cls.default_config(variant, input_dim)
        if config is None:
            return cfg
        if not isinstance(config, dict):
            raise TypeError(f"config must be a dict, got {type(config).__name__}")
        unknown = sorted(set(config) - set(cfg))
        if unknown:
            raise ValueError(f"unknown config key(s) {unknown}; known: {sorted(cfg)}")
        for k, v in config.items():
            if k in LAYERS:
                if not isinstance(v, dict):
                    raise TypeError(f"config[{k!r}] must be a dict, got {type(v).__name__}")
                bad = sorted(set(v) - set(cfg[k]))
                if bad:
                    raise ValueError(f"unknown config key(s) {bad} in config[{k!r}]; known: {sorted(cfg[k])}")
                cfg[k].update(v)
            else:
                cfg[k] = v
        for k in LAYERS:  # validates
            LayerParams.from_dict(cfg[k])
        if cfg["readout"] not in READOUTS:
            raise ValueError(f"config['readout'] must be one of {READOUTS}, got {cfg['readout']!r}")
        bk = cfg["belief_k"]
        if isinstance(bk, bool) or not isinstance(bk, (int, np.integer)) or bk < 1:
            raise ValueError(f"config['belief_k'] must be an integer >= 1, got {bk!r}")
        lc = cfg["location_cap"]
        if isinstance(lc, bool) or not isinstance(lc, (int, np.integer)) or lc < 1:
            raise ValueError(f"config['location_cap'] must be an integer >= 1, got {lc!r}")
        rl = cfg["replay_length"]
        if rl is not None and (isinstance(rl, bool) or not isinstance(rl, (int, np.integer)) or rl < 1):
            raise ValueError(f"config['replay_length'] must be None or an integer >= 1, got {rl!r}")
        if cfg["label_insertion"] not in LABEL_INSERTION:
            raise ValueError(f"config['label_insertion'] must be one of {LABEL_INSERTION}, "
                             f"got {cfg['label_insertion']!r}")
        if not isinstance(cfg["rest_pruning"], (bool, np.bool_)):
            raise TypeError(f"config['rest_pruning'] must be a bool, got {type(cfg['rest_pruning']).__name__}")
        rb = cfg["replay_budget"]
        if rb is not None and (isinstance(rb, bool) or not isinstance(rb, (int, np.integer)) or rb < 1):
            raise ValueError(f"config['replay_budget'] must be None or an integer >= 1, got {rb!r}")
        lm = cfg["location_mismatch"]
        if lm is not None and (isinstance(lm, bool) or not isinstance(lm, (int, float, np.integer, np.floating))
                               or not math.isfinite(lm) or lm <= 0):
            raise ValueError(f"config['location_mismatch'] must be None or a number > 0 (metres), got {lm!r}")
        hm = cfg["heading_mismatch"]
        if hm is not None and (isinstance(hm, bool) or not isinstance(hm, (int, float, np.integer, np.floating))
                               or not 0 < hm < 180):
            raise ValueError(f"config['heading_mismatch'] must be None or degrees in (0, 180), got {hm!r}")
        cap = cfg["capacity"]
        if isinstance(cap, bool) or not isinstance(cap, (int, np.integer)) or cap < 2:
            raise ValueError(f"config['capacity'] must be an integer >= 2, got {cap!r}")
        return cfg

    # ------------------------------------------------------------------ helpers
    def _label_id(self, label: Any) -> int:
        if label is None:
            return -1
        if not isinstance(label, str):
            raise TypeError(f"label must be None or a str, got {type(label).__name__} {label!r}")
        try:
            return self._label_index[label]
        except KeyError:
            raise ValueError(f"unknown label {label!r}; known labels: {list(self.labels)}") from None

    def _check_pose(self, pose: Any) -> tuple[float, float] | None:
        if pose is None:
            return None
        if type(pose) in (tuple, list) and len(pose) in (2, 3) and all(
                type(v) in (float, int) for v in pose):  # the common case: plain numbers
            if not all(math.isfinite(v) for v in pose):
                raise ValueError("pose must be finite (found NaN or inf)")
            return float(pose[0]), float(pose[1])
        p = _real_array(pose, "pose", "None or (x, y[, theta]) floats")
        if p.ndim != 1 or p.shape[0] not in (2, 3):
            raise ValueError(f"pose must be (x, y) or (x, y, theta), got shape {p.shape}")
        if not np.isfinite(p).all():
            raise ValueError("pose must be finite (found NaN or inf)")
        return float(p[0]), float(p[1])

    def _labelled_rows(self, layer: SOARIN, which: str) -> np.ndarray:
        """Rows of ``layer`` with label counts (cached until its rows or any counts change)."""
        key = (layer.version, self._label_version, layer.n)
        cache = self._ep_cache if which == "episodic" else self._wm_cache
        if cache is None or cache[0] != key:
            cache = (key, np.flatnonzero(layer.extra("votes")[:, :len(self.labels)].sum(axis=1) > 0))
            if which == "episodic":
                self._ep_cache = cache
            else:
                self._wm_cache = cache
        return cache[1]

    def _own_or_nearest(self, layer: SOARIN, which: str, row: int, q: np.ndarray | None,
                        T: np.ndarray | None = None) -> np.ndarray | None:
        """Normalised label counts of ``row`` of ``layer``; if it has none, those of the labelled
        neuron nearest to the query ``q`` (the layer's distance); ``None`` if nothing is labelled.
        ``T``: the distances the layer's BMU search for ``q`` wrote, if the layer is unchanged
        since (they screen the labelled neurons; the same neuron as without)."""
        L = len(self.labels)
        ev = layer.extra("votes")[:, :L]
        if row >= 0:
            v = ev[row]
            tot = float(v.sum())
            if tot > 0:
                return v / tot
        if q is None:
            return None
        lab = self._labelled_rows(layer, which)
        if lab.size == 0:
            return None
        v = ev[_nearest_by_distance_row(layer, lab, q, T)]
        return v / v.sum()

    def _nearest_by_weight(self, layer: SOARIN, which: str, q: np.ndarray | None) -> np.ndarray | None:
        """Normalised label counts of the labelled neuron of ``layer`` whose weight is nearest
        (squared Euclidean) to the input block of the scaled query ``q``: the gamma contexts
        do not enter; ``None`` if nothing is labelled."""
        if q is None:
            return None
        lab = self._labelled_rows(layer, which)
        if lab.size == 0:
            return None
        v = layer.extra("votes")[_nearest_by_weight_row(layer, lab, q), :len(self.labels)]
        return v / v.sum()

    def _episodic_knn(self, q: np.ndarray | None) -> np.ndarray | None:
        """``belief_k`` nearest labelled episodic neurons, normalised counts weighted
        ``exp(-(T_j - T_min) / -ln(a_T))`` (EML threshold); ``None`` if nothing is labelled."""
        if q is None:
            return None
        em = self.em
        lab = self._labelled_rows(em, "episodic")
        if lab.size == 0:
            return None
        T = em.distances(q, lab)
        k = min(int(self.config["belief_k"]), lab.size)
        near = np.argpartition(T, k - 1)[:k] if k < lab.size else np.arange(lab.size)
        t = T[near]
        scale = max(-math.log(max(em.params.a_T, 1e-300)), 1e-12)
        w = np.exp(-(t - t.min()) / scale)
        ev = em.extra("votes")[lab[near], :len(self.labels)]
        out = w @ (ev / ev.sum(axis=1, keepdims=True))
        return out / out.sum()

    def _episodic_neighbourhood(self, e_row: int) -> np.ndarray | None:
        """Summed raw label counts of the episodic BMU and its topological neighbours."""
        em = self.em
        nb = [e_row] + [em.row_of(k) for k in em.adj[em.id_of(e_row)]]
        v = em.extra("votes")[nb, :len(self.labels)].sum(axis=0)
        tot = float(v.sum())
        return v / tot if tot > 0 else None

    def _belief(self, T: np.ndarray | None, b: int = -1, e_row: int = -1,
                e_q: np.ndarray | None = None, w_row: int = -1,
                w_q: np.ndarray | None = None, e_T: np.ndarray | None = None,
                w_T: np.ndarray | None = None) -> np.ndarray:
        """Label belief of ``config["readout"]`` (docs/model.md, "Label readout").

        ``"nearest"`` (the paper's): the labelled semantic neurons nearest to the input (``T``:
        semantic distances); neurons that never received a label are skipped, the
        ``belief_k`` nearest labelled ones vote with their normalised label rows, weighted by
        ``exp(-(T_j - T_min) / -ln(a_T))``. ``"neighbourhood"``: the semantic BMU ``b`` and its
        topological neighbours; ``"votes"``: raw rows; ``"episodic"``: the episodic BMU
        ``e_row``'s own counts; ``"episodic-nearest"``: those, or else the counts of the
        labelled episodic neuron nearest to the episodic query ``e_q``; ``"episodic-knn"``,
        ``"episodic-neighbourhood"``; ``"working"``: the working BMU ``w_row``'s counts, or
        else the nearest labelled working neuron's (query ``w_q``); ``"working-episodic"``,
        ``"working-and-episodic"`` (the mean of ``working`` and ``episodic-nearest``),
        ``"layers"`` (also the semantic ``nearest``); ``"working-weight"``: the labelled working
        neuron whose weight is nearest to the input (contexts ignored), ``"working-bmu-weight"``
        (the working BMU's counts first) and ``"working-weight-and-episodic"`` (the default:
        the mean of ``working-weight`` and the same rule in the episodic layer, whose input is
        the working BMU's weight). Each falls back to the semantic ``nearest`` while its layers
        hold no label. ``e_T``/``w_T``: the episodic / working BMU searches' distances for
        ``e_q``/``w_q`` when those layers have not changed since (a frozen step): the nearest
        labelled neurons are then found from them (the same neurons, fewer distances).
        """
        L = len(self.labels)
        if T is None or L == 0:
            return np.zeros(L)
        mode = self.config["readout"]
        if mode in ("episodic-knn", "episodic-neighbourhood", "working", "working-episodic",
                    "working-and-episodic", "layers", "working-weight", "working-bmu-weight",
                    "working-weight-and-episodic") and e_row >= 0:
            out = None
            if mode == "working-weight":  # the labelled working neuron nearest to the input
                out = self._nearest_by_weight(self.wm, "working", w_q)
            elif mode == "working-bmu-weight":  # the working BMU's own counts, else working-weight
                out = self._own_or_nearest(self.wm, "working", w_row, None)
                if out is None:
                    out = self._nearest_by_weight(self.wm, "working", w_q)
            elif mode == "working-weight-and-episodic":  # mean of working-weight and the episodic
                # layer's weight-nearest labelled neuron to the working BMU's weight
                pw = self._nearest_by_weight(self.wm, "working", w_q)
                pe = self._nearest_by_weight(self.em, "episodic", e_q)
                out = pe if pw is None else pw if pe is None else (pw + pe) * 0.5
            elif mode == "episodic-knn":
                out = self._episodic_knn(e_q)
            elif mode == "episodic-neighbourhood":
                out = self._episodic_neighbourhood(e_row)
                if out is None:
                    out = self._own_or_nearest(self.em, "episodic", e_row, e_q, e_T)
            elif mode == "working":
                out = self._own_or_nearest(self.wm, "working", w_row, w_q, w_T)
            elif mode == "working-episodic":  # the working BMU's own counts, else episodic-nearest
                out = self._own_or_nearest(self.wm, "working", w_row, None)
                if out is None:
                    out = self._own_or_nearest(self.em, "episodic", e_row, e_q, e_T)
            elif mode == "working-and-episodic":  # mean of the working and episodic-nearest beliefs
                pw = self._own_or_nearest(self.wm, "working", w_row, w_q, w_T)
                pe = self._own_or_nearest(self.em, "episodic", e_row, e_q, e_T)
                out = pe if pw is None else pw if pe is None else (pw + pe) * 0.5
            else:  # "layers": mean of the working, episodic and semantic nearest-labelled beliefs
                parts = [p for p in (self._own_or_nearest(self.wm, "working", w_row, w_q, w_T),
                                     self._own_or_nearest(self.em, "episodic", e_row, e_q, e_T)) if p is not None]
                saved = self.config["readout"]
                self.config["readout"] = "nearest"
                try:
                    sv = self._belief(T, b)
                finally:
                    self.config["readout"] = saved
                if sv.sum() > 0:
                    parts.append(sv)
                out = np.mean(parts, axis=0) if parts else None
            if out is not None:
                return out
        if mode in ("episodic", "episodic-nearest") and e_row >= 0:
            ev = self.em.extra("votes")[:, :L]
            v = ev[e_row]
            tot = float(v.sum())
            if tot > 0:
                return v / tot
            if mode == "episodic-nearest" and e_q is not None:
                key = (self.em.version, self._label_version, self.em.n)
                if self._ep_cache is None or self._ep_cache[0] != key:
                    self._ep_cache = (key, np.flatnonzero(ev.sum(axis=1) > 0))
                lab = self._ep_cache[1]
                if lab.size:
                    v = ev[_nearest_by_distance_row(self.em, lab, e_q, e_T)]
                    return v / v.sum()
        elif mode == "neighbourhood" and b >= 0:
            sm = self.sm
            nb = [b] + [sm.row_of(k) for k in sm.adj[sm.id_of(b)]]
            votes = sm.extra("votes")[nb, :L]
            tot = votes.sum(axis=1)
            lab = tot > 0
            if lab.any():
                t = T[nb][lab]
                w = np.exp(-(t - t.min()) / self._belief_scale)
                out = w @ (votes[lab] / tot[lab, None])
                return out / out.sum()
        key = (self.sm.version, self._label_version, self.sm.n)
        if self._belief_cache is None or self._belief_cache[0] != key:
            votes = self.sm.extra("votes")[:, :L]
            tot = votes.sum(axis=1)
            rows = np.flatnonzero(tot > 0)
            self._belief_cache = (key, rows, votes[rows] / tot[rows, None])
        _, rows, nv = self._belief_cache
        if rows.size == 0:
            return np.zeros(L)
        k = min(int(self.config["belief_k"]), rows.size)
        if k == 1:  # the default: the nearest labelled neuron's normalised row (weight exp(0))
            v = nv[_k.argmin_at(T, rows)]
            return v / v.sum()
        Tl = T[rows]
        near = np.argpartition(Tl, k - 1)[:k] if k < rows.size else slice(None)
        t = Tl[near]
        # a neuron farther than the nearest by the layer's novelty distance -ln(a_T) weighs 1/e
        w = np.exp(-(t - t.min()) / self._belief_scale)
        if mode == "votes":
            out = w @ self.sm.extra("votes")[rows[near], :L]
        else:
            out = w @ nv[near]
        return out / out.sum()

    def _bmu_label(self, row: int) -> int:
        if row < 0 or not self.labels:
            return -1
        # a few non-negative floats: Python beats numpy calls (index(max) is argmax's first max)
        v = self.sm.extra("votes")[row, : len(self.labels)].tolist()
        return v.index(max(v)) if sum(v) > 0 else -1

    # ------------------------------------------------------------------ API
    @property
    def n_neurons(self) -> dict[str, int]:
        """Neurons per layer."""
        return {"working": self.wm.n, "episodic": self.em.n, "semantic": self.sm.n}

    def consistency_errors(self) -> list[str]:
        """Health check: problems in any layer or in the per-neuron memory data (empty: healthy).

        Each entry names the layer and field (``"episodic: r (regularity) has values outside
        [0, 1]"``). :meth:`load` rejects a file whose memory fails this check.
        """
        err = [f"{name}: {e}" for name, layer in zip(LAYERS, (self.wm, self.em, self.sm), strict=True)
               for e in layer.consistency_errors()]
        for name, layer, key in (("episodic", self.em, "loc_n"), ("episodic", self.em, "fired"),
                                 ("episodic", self.em, "active_rests"), ("semantic", self.sm, "votes")):
            a = layer.extra(key)
            if a.size and not np.all(a >= 0.0):  # NaN fails too
                err.append(f"{name}: x_{key} has negative or NaN values")
        if isinstance(self.n_steps, bool) or not isinstance(self.n_steps, int) or self.n_steps < 0:
            err.append(f"n_steps must be an integer >= 0, got {self.n_steps!r}")
        return err

    def reset_context(self) -> None:
        """New traverse: clear the gamma contexts and previous BMUs of all layers (map kept)."""
        for layer in (self.wm, self.em, self.sm):
            layer.reset_context()

    def end_epoch(self) -> dict[str, list[int]]:
        """End an epoch now in every layer with ``edge_rule="gwr"`` (Gamma-GWR): remove edges
        older than ``max_age`` and neurons without edges (:meth:`SOARIN.end_epoch`). Layers with
        ``epoch_steps > 0`` also do this by themselves every ``epoch_steps`` learning steps.

        :return: removed neuron ids per layer.
        """
        return {name: layer.end_epoch() for name, layer in zip(LAYERS, (self.wm, self.em, self.sm),
                                                               strict=True)}

    def step(self, x: Any, label: str | None = None, pose: Any = None, learn: bool = True) -> StepResult:
        """Process one feature vector through WML -> EML -> SML.

        :param x: ``(input_dim,)`` finite features.
        :param label: ``None`` (the usual case) or one of :attr:`labels`.
        :param pose: ``None`` or the true pose ``(x, y[, theta])`` (updates stored locations).
        :param learn: ``False`` freezes the map (only contexts / previous BMUs advance).
        """
        x = _check_dim(x, self.input_dim)
        if learn is not True and learn is not False:
            if not isinstance(learn, np.bool_):
                raise TypeError(f"learn must be a bool, got {type(learn).__name__} {learn!r}")
            learn = bool(learn)
        li = self._label_id(label)
        p = self._check_pose(pose)
        removed: dict[str, list[int]] = {}
        # working memory
        wm, em, sm = self.wm, self.em, self.sm
        mw = wm.match(x, exact=False)
        if learn:
            w_id, w_ins, removed["working"] = wm.adapt(mw)
        else:
            w_id, w_ins = wm.observe(mw), False
        if w_id < 0:
            return self._empty_result(mw.a_b)
        x_em = wm.weight(wm.row_of(w_id))
        # episodic memory
        me = em.match(x_em, exact=False, reuse=not learn)
        self.last_em_distances = me.T  # for memory.localize.SequenceLocalizer (no copy)
        prev_em = em.prev_id
        if learn:
            b_loc = None
            if me.b >= 0 and em.extra("loc_n")[me.b] > 0:
                b_loc = tuple(em.extra("loc")[me.b].tolist())
            # location-coherent EML (docs/model.md): a BMU stored far from the known pose, or
            # facing another way, is a mismatch and the input becomes a new neuron
            th = float(pose[2]) if p is not None and len(pose) == 3 else None
            lm, hm = self.config["location_mismatch"], self.config["heading_mismatch"]
            far = (lm is not None and p is not None and b_loc is not None
                   and math.hypot(p[0] - b_loc[0], p[1] - b_loc[1]) > lm)
            if hm is not None and th is not None and not far and me.b >= 0:
                hx, hy = em.extra("hdg")[me.b].tolist()
                far = (hx or hy) and math.cos(th) * hx + math.sin(th) * hy < math.cos(math.radians(hm)) * math.hypot(hx, hy)
            e_id, e_ins, removed["episodic"] = em.adapt(me, force_insert=bool(far))
            if e_ins:
                wm.reset_threshold()  # EML -> WML feedback
            em.link(prev_em, e_id)
            e_row = em.row_of(e_id)
            # views taken after adapt: the layer may have grown
            loc, loc_n = em.extra("loc"), em.extra("loc_n")
            em.extra("fired")[e_row] = 1.0
            if e_ins:
                src = p if p is not None else b_loc
                if src is not None:
                    loc[e_row], loc_n[e_row] = src, 1.0
                if th is not None:
                    em.extra("hdg")[e_row] = (math.cos(th), math.sin(th))
            elif p is not None:
                c = min(loc_n[e_row].item() + 1.0, float(self.config["location_cap"]))
                lx, ly = loc[e_row].tolist()   # two floats: Python arithmetic, same IEEE results
                loc[e_row] = (lx + (p[0] - lx) / c, ly + (p[1] - ly) / c)
                loc_n[e_row] = c
                if th is not None:  # mean heading direction (unit-vector running mean)
                    hd = em.extra("hdg")
                    hx, hy = hd[e_row].tolist()
                    hd[e_row] = (hx + (math.cos(th) - hx) / c, hy + (math.sin(th) - hy) / c)
        else:
            e_id, e_ins = em.observe(me), False
            if e_id < 0:  # frozen with an empty episodic layer
                res = self._empty_result(mw.a_b)
                res.wm_bmu = w_id
                return res
            e_row = em.row_of(e_id)
            loc, loc_n = em.extra("loc"), em.extra("loc_n")
        x_sm = em.weight(e_row)
        diff = x - x_sm
        qe = math.sqrt(float(diff @ diff))
        location = loc[e_row].copy() if loc_n[e_row] > 0 else None
        # semantic memory
        ms = sm.match(x_sm, reuse=not learn)
        # frozen: the working and episodic layers are as their searches saw them
        belief = self._belief(ms.T, ms.b, e_row, me.q, wm.row_of(w_id), mw.q,
                              None if learn else me.T, None if learn else mw.T)
        if learn:
            pred = self._bmu_label(ms.b)
            allow = li < 0 or pred != li
            rate = sm.params.psi if (li >= 0 and pred == li) else 1.0
            mode = self.config["label_insertion"]
            wrong = li >= 0 and pred >= 0 and pred != li  # an unlabelled BMU just gets the label
            s_id, s_ins, removed["semantic"] = sm.adapt(
                ms, allow_insert=allow, rate=rate, force_novel=wrong and mode == "mismatch",
                force_insert=wrong and mode == "always")
            if li >= 0:
                self._label_version += 1
                add_label_vote(sm.extra("votes")[sm.row_of(s_id)], li)
                add_label_vote(em.extra("votes")[em.row_of(e_id)], li)  # same rule, episodic winner
                add_label_vote(wm.extra("votes")[wm.row_of(w_id)], li)  # and working winner
        else:
            s_id, s_ins = sm.observe(ms), False
        if learn:
            self.n_steps += 1
        lab_out, conf = label_of(self.labels, belief)
        return StepResult(w_id, e_id, s_id, mw.a_b, me.a_b, ms.a_b, w_ins, e_ins, s_ins,
                          lab_out, conf, belief, location, qe, removed)

    def _empty_result(self, a: float) -> StepResult:
        return StepResult(-1, -1, -1, a, 0.0, 0.0, False, False, False, None, 0.0,
                          np.zeros(len(self.labels)), None, math.inf, {})

    def forget_labels(self, semantic_ids: Iterable[int]) -> None:
        """Clear the label associations of the given semantic neurons (they become unlabelled)."""
        ids = [int(i) for i in semantic_ids]
        for i in ids:
            if i not in self.sm._row:
                raise ValueError(f"{i} is not a live semantic neuron id")
        votes = self.sm.extra("votes")
        for i in ids:
            votes[self.sm.row_of(i)] = 0.0
        self._label_version += 1

    def replay_sequence(self, start: int, length: int | None = None) -> list[int]:
        """Episodic ids ``u(0)=start, u(i)=argmax_n P[u(i-1), n]`` (eqs. 12-14).

        The sequence ends early at a neuron without outgoing temporal links.
        """
        if int(start) not in self.em._row:
            raise ValueError(f"start {start!r} is not a live episodic neuron id")
        L = length if length is not None else self._replay_length()
        seq = [int(start)]
        while len(seq) < L:
            nxt = self.em.next_of(seq[-1])
            if nxt < 0:
                break
            seq.append(nxt)
        return seq

    def _replay_length(self) -> int:
        rl = self.config["replay_length"]
        return int(rl) if rl is not None else self.sm.K + self.em.K + 1

    def replay(self, sweeps: int = 1) -> int:
        """Rest-time consolidation: replay sequences from every episodic neuron train EML and SML.

        Each sequence's first element only primes the contexts (frozen); the rest are learned
        with no labels, poses or temporal-link updates. The EML only updates (its own weights
        are replayed, so an insertion would duplicate a neuron); the SML learns normally.
        Contexts are cleared afterwards.

        :return: number of sequences replayed.
        """
        if isinstance(sweeps, bool) or not isinstance(sweeps, (int, np.integer)) or sweeps < 0:
            raise ValueError(f"sweeps must be an integer >= 0, got {sweeps!r}")
        count = 0
        em, sm = self.em, self.sm
        for _ in range(int(sweeps)):
            starts = self._replay_starts()
            for j in starts:
                if int(j) not in em._row:
                    continue
                seq = self.replay_sequence(int(j))
                if len(seq) < 2:
                    continue
                X = [em.weight(em.row_of(u)) for u in seq]
                em.reset_context()
                sm.reset_context()
                for t, xe in enumerate(X):
                    me = em.match(xe, exact=False)
                    if t == 0:
                        e_id = em.observe(me)
                    else:
                        e_id, _, _ = em.adapt(me, allow_insert=False, touch=False)
                    ms = sm.match(em.weight(em.row_of(e_id)))
                    if t == 0:
                        sm.observe(ms)
                    else:
                        sm.adapt(ms, touch=False)
                count += 1
        if self.config["rest_pruning"] and sweeps > 0:
            self.prune_at_rest()
        elif self.config["replay_budget"] is not None and sweeps > 0:
            em.extra("fired")[:] = 0.0  # the next replay starts from what fires from now on
        self.reset_context()
        return count

    def _replay_starts(self) -> np.ndarray:
        """Episodic ids the sequences of one sweep start from, in replay order.

        ``replay_budget=None``: every neuron, in a random order. Otherwise at most
        ``replay_budget`` neurons drawn without replacement from those that fired since the
        previous replay (all neurons if none did), so a dock's replay costs at most the budget.
        """
        em = self.em
        budget = self.config["replay_budget"]
        if budget is None:
            return em.ids[self.rng.permutation(em.n)]
        pool = np.flatnonzero(em.extra("fired") > 0.0)
        if pool.size == 0:
            pool = np.arange(em.n)
        if pool.size > budget:
            pool = self.rng.choice(pool, size=int(budget), replace=False)
        else:
            pool = pool[self.rng.permutation(pool.size)]
        return em.ids[pool]

    def prune_at_rest(self) -> list[int]:
        """Rest-time forgetting of one-off episodic neurons (``config["rest_pruning"]``).

        Each call ends a "traverse": a neuron that fired (won or was inserted in :meth:`step`,
        replay does not count) since the previous call gains one active rest. A neuron with
        exactly one active rest that did not fire since the previous call (it was used during
        one traverse and never again during the next) is removed with its edges, temporal
        links and stored location. Places seen on two traverses are kept for good.

        :return: ids of the removed episodic neurons.
        """
        em = self.em
        fired, act = em.extra("fired"), em.extra("active_rests")
        drop = (act == 1.0) & (fired == 0.0)
        act += fired
        fired[:] = 0.0
        removed: list[int] = []
        for nid in em.ids[drop].tolist():
            if nid in em._row and em.n > 2:
                removed.extend(em.remove_neuron(nid, cascade=True))
        return removed

    # ------------------------------------------------------------------ sklearn style
    def partial_fit(self, X: Any, labels: Iterable[str | None] | None = None,
                    poses: Any = None) -> DMARM:
        """Learn from a sequence of samples (rows of ``X``) in order; return ``self``."""
        X = self._check_X(X)
        labs = [None] * len(X) if labels is None else list(labels)
        if len(labs) != len(X):
            raise ValueError(f"labels has {len(labs)} entries for {len(X)} samples")
        for lab in labs:
            self._label_id(lab)
        P = [None] * len(X) if poses is None else list(poses)
        if len(P) != len(X):
            raise ValueError(f"poses has {len(P)} entries for {len(X)} samples")
        P = [self._check_pose(p) for p in P]  # validate everything before learning anything
        for xi, lab, pi in zip(X, labs, P, strict=True):
            self.step(xi, label=lab, pose=pi, learn=True)
        return self

    def _check_X(self, X: Any) -> np.ndarray:
        A = _real_array(X, "X", "a 2-D array of floats")
        if A.ndim != 2 or A.shape[1] != self.input_dim:
            raise ValueError(f"X must have shape (n, {self.input_dim}), got {A.shape}")
        check_input_range(A, "X")
        return A

    def predict(self, X: Any) -> list[str | None]:
        """Place labels of a consecutive sequence ``X`` (frozen; contexts restored afterwards)."""
        X = self._check_X(X)
        saved = [(layer.context.copy(), layer.prev_id) for layer in (self.wm, self.em, self.sm)]
        try:
            return [self.step(x, learn=False).label for x in X]
        finally:
            for layer, (c, pid) in zip((self.wm, self.em, self.sm), saved, strict=True):
                layer.context, layer.prev_id = c, pid

    def score(self, X: Any, labels: Sequence[str]) -> float:
        """Place-label accuracy of :meth:`predict` on ``X`` (no learning)."""
        labels = list(labels)
        for lab in labels:
            if lab is None:
                raise ValueError("score needs a label for every sample (found None)")
            self._label_id(lab)
        pred = self.predict(X)
        if len(pred) != len(labels):
            raise ValueError(f"labels has {len(labels)} entries for {len(pred)} samples")
        return float(np.mean([p == t for p, t in zip(pred, labels, strict=True)])) if pred else 0.0

    # ------------------------------------------------------------------ map export
    def to_networkx(self) -> nx.Graph:
        """Episodic map: nodes with ``pos``, ``label``, ``confidence``, ``region`` and ``heard``
        (the sum of its own label votes, from labels heard while it won; 0.0 when its label is read
        from the semantic layer); topology and temporal edges (``kind``, ``weight`` in metres or
        1.0, temporal ``count``)."""
        g = nx.Graph()
        em, sm = self.em, self.sm
        ids = em.ids
        loc, loc_n = em.extra("loc"), em.extra("loc_n")
        W = em.weights
        region = np.full(em.n, -1, dtype=np.int64)
        lab_of = [None] * em.n
        conf = np.zeros(em.n)
        heard = em.extra("votes")[:, : len(self.labels)].sum(1) if self.labels else np.zeros(em.n)
        if sm.n and em.n:
            Ws = sm.weights
            D = ((W ** 2).sum(1)[:, None] - 2.0 * W @ Ws.T + (Ws ** 2).sum(1)[None, :])
            region = sm.ids[np.argmin(D, axis=1)]
            if self.labels:
                votes = sm.extra("votes")[:, : len(self.labels)]
                tot = votes.sum(1)
                lab = np.flatnonzero(tot > 0)
                if lab.size:
                    j = lab[np.argmin(D[:, lab], axis=1)]
                    nv = votes[j] / tot[j, None]
                    if self.config["readout"] not in ("nearest", "votes", "neighbourhood"):  # own counts first
                        ev = em.extra("votes")[:, : len(self.labels)]
                        own = heard > 0
                        nv[own] = ev[own] / heard[own, None]
                    best = np.argmax(nv, axis=1)
                    conf = nv[np.arange(em.n), best]
                    lab_of = [self.labels[b] for b in best]
        # Python lists: per-element numpy scalar access costs more than the graph building
        rows = zip(ids.tolist(), loc.tolist(), (loc_n > 0).tolist(), lab_of, conf.tolist(),
                   region.tolist(), heard.tolist(), strict=True)
        for nid, xy, has_loc, lab_r, conf_r, region_r, heard_r in rows:
            g.add_node(nid, pos=tuple(xy) if has_loc else None, label=lab_r, confidence=conf_r,
                       region=region_r, heard=heard_r)

        def dist(a: int, b: int) -> float:
            pa, pb = g.nodes[a]["pos"], g.nodes[b]["pos"]
            if pa is None or pb is None:
                return 1.0
            return float(math.hypot(pa[0] - pb[0], pa[1] - pb[1]))

        for a, b, _age in em.edges():
            g.add_edge(a, b, kind="topology", weight=dist(a, b), count=0)
        for a, b, c in em.temporal_links():
            if a == b:
                continue
            if g.has_edge(a, b):
                e = g.edges[a, b]
                e["count"] += c
                if e["kind"] == "topology":
                    e["kind"] = "both"
            else:
                g.add_edge(a, b, kind="temporal", weight=dist(a, b), count=c)
        return g

    # ------------------------------------------------------------------ save / load
    def save(self, path: str | os.PathLike) -> None:
        """Write the whole memory to one ``.npz`` file atomically and durably (:mod:`.io`).

        ``self.meta`` (a JSON-friendly dict, e.g. ``{"floor": "office"}``) is stored with it.
        """
        from dmarm_gym.memory import io as _io

        _io.save(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike, max_bytes: int | None = None) -> DMARM:
        """Read a file written by :meth:`save`; validates it before and after reading (:mod:`.io`).

        :param max_bytes: memory cap of the load (default ``io.MAX_LOAD_BYTES``, 4 GiB).
        :raises FileNotFoundError: no such file.
        :raises dmarm_gym.errors.MapFormatError: (a ``ValueError``) any problem with the file.
        """
        from dmarm_gym.memory import io as _io

        return _io.load(cls, path, _io.MAX_LOAD_BYTES if max_bytes is None else max_bytes)

    def copy(self) -> DMARM:
        """Deep copy of the memory."""
        return copy.deepcopy(self)
