"""The localizers of ``memory/localize.py`` on tiny hand-made maps, values worked out by hand.

The maps are a stand-in episodic layer (weights, ids, stored locations, temporal links, edges)
behind the small read-only interface the localizers use, so every transition weight, likelihood
and posterior below follows from the equations of the module docstring.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from dmarm_gym.memory.dmarm import StepResult
from dmarm_gym.memory.localize import (
    Localizer,
    LocalizeResult,
    LocationEstimate,
    ParticleLocalizer,
    SequenceLocalizer,
)

_A_T = math.exp(-2.0)   # novelty distance -ln(a_T) = 2


class _EM:
    """The part of an episodic SOARIN layer the localizers read."""

    def __init__(self, W, loc=None, ids=None, links=(), edges=(), hdg=None, a_T=_A_T) -> None:
        self.set(W, loc, ids, links, edges, hdg)
        self.version = 0
        self.params = SimpleNamespace(a_T=a_T)

    def set(self, W, loc=None, ids=None, links=(), edges=(), hdg=None) -> None:
        self.weights = np.asarray(W, dtype=float)
        n = self.weights.shape[0]
        self.n = n
        self.ids = np.arange(n) if ids is None else np.asarray(ids, dtype=np.int64)
        self._row = {int(i): k for k, i in enumerate(self.ids)}
        if loc is None:
            loc = [None] * n
        self._loc = np.array([[0.0, 0.0] if p is None else p for p in loc], dtype=float).reshape(n, 2)
        self._loc_n = np.array([0.0 if p is None else 1.0 for p in loc])
        self._hdg = np.zeros((n, 2)) if hdg is None else np.asarray(hdg, dtype=float)
        self._links, self._edges = list(links), list(edges)

    def extra(self, name: str) -> np.ndarray:
        return {"loc": self._loc, "loc_n": self._loc_n, "hdg": self._hdg}[name]

    def temporal_links(self):
        return list(self._links)

    def edges(self):
        return list(self._edges)


class _Mem:
    """The part of a DMARM the localizers read (``step`` records its calls)."""

    def __init__(self, em: _EM) -> None:
        self.em = em
        self.n_steps = 0
        self.last_em_distances: np.ndarray | None = None
        self.input_dim = em.weights.shape[1]
        self.calls: list = []

    def step(self, x, learn=False, **kw):
        self.calls.append((np.asarray(x).tolist(), learn, kw))
        return "step-result"


def three(**kw) -> _Mem:
    """Neurons 4, 8, 15 stored at x = 0, 1, 3 (neuron 8 exactly one radius from neuron 4)."""
    kw.setdefault("ids", [4, 8, 15])
    kw.setdefault("loc", [(0.0, 0.0), (1.0, 0.0), (3.0, 0.0)])
    return _Mem(_EM(np.zeros((3, 2)), **kw))


def result(**kw) -> StepResult:
    base = dict(wm_bmu=0, em_bmu=0, sm_bmu=0, wm_activation=1.0, em_activation=1.0, sm_activation=1.0,
                wm_inserted=False, em_inserted=False, sm_inserted=False, label=None, confidence=0.0,
                label_belief=np.zeros(0), location=None, quantisation_error=0.0)
    base.update(kw)
    return StepResult(**base)


# ---------------------------------------------------------------------- SequenceLocalizer: settings
@pytest.mark.parametrize("key, val", [
    ("self_weight", -1.0), ("self_weight", math.inf), ("self_weight", True), ("self_weight", "1"),
    ("temporal_weight", -0.5), ("temporal_weight", math.nan), ("edge_weight", -1), ("edge_weight", False),
    ("reverse_weight", -0.1), ("reverse_weight", None),
    ("jump", -0.01), ("jump", 1.0), ("jump", "0.1"),
    ("sharpness", 0.0), ("sharpness", -1.0), ("sharpness", math.inf), ("sharpness", "1"),
    ("outlier", -0.1), ("outlier", 1.0), ("outlier", "0"),
    ("radius", 0.0), ("radius", -1.0), ("radius", math.inf), ("radius", "1"),
    ("scale", "mean"), ("observation", "bmu")])
def test_sequence_settings_are_checked_by_name(key: str, val) -> None:
    with pytest.raises(ValueError, match=key):
        SequenceLocalizer(three(), **{key: val})


def test_sequence_settings_at_their_edges_are_accepted() -> None:
    loc = SequenceLocalizer(three(), self_weight=0, temporal_weight=0, edge_weight=1, reverse_weight=0,
                            jump=0.0, outlier=0.0, sharpness=1e-9, radius=1e-9, scale="novelty", observation="em")
    assert (loc.self_weight, loc.temporal_weight, loc.edge_weight, loc.jump, loc.outlier) == (0.0, 0.0, 1.0, 0.0, 0.0)
    assert loc.scale == "novelty" and loc.observation == "em" and loc.belief is None
    SequenceLocalizer(three(), self_weight=0, temporal_weight=2, jump=0.999, outlier=0.999)
    SequenceLocalizer(three(), self_weight=0, temporal_weight=0, edge_weight=0.5)
    for kw in ({"self_weight": 0, "temporal_weight": 0, "edge_weight": 0},
               {"self_weight": 0, "temporal_weight": 0, "edge_weight": 0, "reverse_weight": 1.0}):
        with pytest.raises(ValueError, match=r"self_weight \+ temporal_weight \+ edge_weight"):
            SequenceLocalizer(three(), **kw)


# ---------------------------------------------------------------------- SequenceLocalizer: model
def test_time_based_prediction_follows_the_link_counts() -> None:
    """From neuron 4 (links to 8 once, to 15 three times, and a self link that is ignored), one
    step moves with probability temporal / (self + temporal) = 3/4, split 1 : 3."""
    mem = three(links=[(4, 8, 1), (4, 15, 3), (4, 4, 5)])
    loc = SequenceLocalizer(mem, self_weight=1.0, temporal_weight=3.0, jump=0.0)
    loc.rebuild()
    np.testing.assert_allclose(loc.predict(np.array([1.0, 0.0, 0.0])), [0.25, 0.1875, 0.5625])
    # neurons without outgoing links keep their mass (no reverse links by default)
    np.testing.assert_allclose(loc.predict(np.array([0.0, 1.0, 0.0])), [0.0, 1.0, 0.0])
    np.testing.assert_allclose(loc.predict(np.array([0.0, 0.0, 1.0])), [0.0, 0.0, 1.0])
    # the jump mass is spread uniformly on top
    jl = SequenceLocalizer(mem, self_weight=1.0, temporal_weight=3.0, jump=0.3)
    jl.rebuild()
    np.testing.assert_allclose(jl.predict(np.array([1.0, 0.0, 0.0])),
                               0.7 * np.array([0.25, 0.1875, 0.5625]) + 0.1)


def test_reverse_links_and_topological_edges_in_the_transition() -> None:
    mem = three(links=[(4, 8, 1), (4, 15, 3)])
    rev = SequenceLocalizer(mem, self_weight=1.0, temporal_weight=1.0, reverse_weight=0.5, jump=0.0)
    rev.rebuild()
    # 8 and 15 have one (reverse) link each, back to 4: half their mass moves there
    np.testing.assert_allclose(rev.predict(np.array([0.0, 1.0, 0.0])), [0.5, 0.5, 0.0])
    np.testing.assert_allclose(rev.predict(np.array([0.0, 0.0, 1.0])), [0.5, 0.0, 0.5])
    # from 4 the reverse links add nothing: 1/2 moves, split 1 : 3
    np.testing.assert_allclose(rev.predict(np.array([1.0, 0.0, 0.0])), [0.5, 0.125, 0.375])
    # edges 4-8 and 8-15 (degrees 1, 2, 1) beside the link 8 -> 15: from 8, temporal mass 1 to
    # 15 and edge mass 1 spread over its 2 edges, i.e. 0.25 to 4 and 0.75 to 15 of the moving half
    mem = three(links=[(8, 15, 1)], edges=[(4, 8, 0), (8, 15, 3)])
    both = SequenceLocalizer(mem, self_weight=1.0, temporal_weight=1.0, edge_weight=1.0, jump=0.0)
    both.rebuild()
    np.testing.assert_allclose(both.predict(np.array([0.0, 1.0, 0.0])), [0.125, 0.5, 0.375])
    # 4 has only its edge to 8 (weight edge / degree 1): all of its moving half goes there
    np.testing.assert_allclose(both.predict(np.array([1.0, 0.0, 0.0])), [0.5, 0.5, 0.0])
    # with temporal_weight = 0 the time-based model never moves (no move probability)
    still = SequenceLocalizer(mem, self_weight=1.0, temporal_weight=0.0, edge_weight=1.0, jump=0.0)
    still.rebuild()
    np.testing.assert_allclose(still.predict(np.array([0.0, 1.0, 0.0])), [0.0, 1.0, 0.0])


def chain() -> _Mem:
    """Neurons 0 -> 1 -> 2 stored one metre apart (the typical hop is 1 m)."""
    return _Mem(_EM(np.zeros((3, 2)), loc=[(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)], links=[(0, 1, 1), (1, 2, 1)]))


def test_odometry_prediction_moves_by_path_length_once_a_hop_is_covered() -> None:
    """Displacements accumulate until they cover the median hop (1 m); then the mass of neuron i
    goes to j with weight exp(-(G_ij - d)^2 / (2 sigma^2)), sigma = max(hop / 2, d / 4)."""
    loc = SequenceLocalizer(chain(), jump=0.0)
    loc.rebuild()
    b = np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(loc.predict(b, 0.4), b)       # 0.4 m < 1 hop: no move yet
    e = math.exp(-2.0)                                       # G = 0 and G = 2 are 2 sigma from d = 1
    np.testing.assert_allclose(loc.predict(b, 0.6), np.array([e, 1.0, e]) / (1 + 2 * e))
    np.testing.assert_allclose(loc.predict(b, 1.0), np.array([e, 1.0, e]) / (1 + 2 * e))  # exactly one hop
    # from neuron 1 only 1 (G = 0) and 2 (G = 1) are reachable forwards
    np.testing.assert_allclose(loc.predict(np.array([0.0, 1.0, 0.0]), 1.0), np.array([0.0, e, 1.0]) / (1 + e))
    # two metres: sigma = 0.5, G = 2 is the target, G = 1 two sigma short, G = 0 four
    w = np.exp(-0.5 * ((np.array([0.0, 1.0, 2.0]) - 2.0) / 0.5) ** 2)
    np.testing.assert_allclose(loc.predict(b, 2.0), w / w.sum())
    # the jump mass also while the odometry accumulates
    jl = SequenceLocalizer(chain(), jump=0.3)
    jl.rebuild()
    np.testing.assert_allclose(jl.predict(b, 0.1), 0.7 * b + 0.1)
    # reset forgets the accumulated distance
    loc.predict(b, 0.6)
    loc.reset()
    np.testing.assert_allclose(loc.predict(b, 0.6), b)
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(ValueError, match="displacement"):
            loc.predict(b, bad)
        with pytest.raises(ValueError, match="displacement"):
            loc.update(np.zeros(3), bad)


def test_hop_length_is_the_median_of_the_located_links() -> None:
    """Links of 0.5 m, 1 m and 4 m: the typical hop is 1 m, so 0.9 m do not move yet but
    1 m does (links to a neuron without a location count a typical hop)."""
    mem = _Mem(_EM(np.zeros((5, 2)), loc=[(0.0, 0.0), (0.5, 0.0), (1.5, 0.0), (5.5, 0.0), None],
                   links=[(0, 1, 1), (1, 2, 1), (2, 3, 1), (3, 4, 1)]))
    loc = SequenceLocalizer(mem, jump=0.0)
    loc.rebuild()
    b = np.array([0.0, 0.0, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(loc.predict(b, 0.9), b)
    out = loc.predict(b, 0.1)        # 1 m in all: from 3, G = 0 (itself) and G = 1 hop (to 4)
    e = math.exp(-2.0)
    np.testing.assert_allclose(out, np.array([0.0, 0.0, 0.0, e, 1.0]) / (1 + e))


# ---------------------------------------------------------------------- SequenceLocalizer: filtering
def test_first_update_is_the_normalised_likelihood() -> None:
    """T = [0.2, 1.2, 2.2]: T_min 0.2, median 1.2, scale = sharpness * 1; uniform prior."""
    loc = SequenceLocalizer(three(), sharpness=1.0)
    r = loc.update(np.array([0.2, 1.2, 2.2]))
    lik = np.exp(-np.array([0.0, 1.0, 2.0]))
    post = lik / lik.sum()
    np.testing.assert_allclose(loc.belief, post)
    assert isinstance(r, LocalizeResult) and r.neuron == 4
    np.testing.assert_array_equal(r.location, [0.0, 0.0])
    np.testing.assert_array_equal(r.bmu_location, [0.0, 0.0])
    # neuron 8 lies exactly one radius away and counts; neuron 15 (3 m) does not
    assert r.confidence == pytest.approx(post[0] + post[1])
    half = SequenceLocalizer(three(), sharpness=0.5)
    half.update(np.array([0.2, 1.2, 2.2]))
    lik = np.exp(-np.array([0.0, 2.0, 4.0]))
    np.testing.assert_allclose(half.belief, lik / lik.sum())


def test_observation_scale_median_of_four_and_of_a_long_layer() -> None:
    # four rows: the median is the upper middle value (index 2 of the partition): 3
    loc = SequenceLocalizer(_Mem(_EM(np.zeros((4, 1)))), sharpness=1.0)
    loc.update(np.array([7.0, 0.0, 3.0, 1.0]))
    lik = np.exp(-np.array([7.0, 0.0, 3.0, 1.0]) / 3.0)
    np.testing.assert_allclose(loc.belief, lik / lik.sum())
    # 300 rows: every second row (300 // 127 = 2) enters the median; the odd rows are huge
    T = np.arange(300, dtype=float)
    T[1::2] += 1e4
    loc = SequenceLocalizer(_Mem(_EM(np.zeros((300, 1)))), sharpness=1.0)
    loc.update(T)
    lik = np.exp(-T / 150.0)          # the median of 0, 2, ..., 298 (index 75) is 150
    np.testing.assert_allclose(loc.belief, lik / lik.sum())
    # all distances equal: the scale is floored, the likelihood is flat
    loc = SequenceLocalizer(three())
    loc.update(np.full(3, 0.7))
    np.testing.assert_allclose(loc.belief, np.full(3, 1 / 3))


def test_novelty_scale_and_outlier_floor() -> None:
    """``scale="novelty"``: s = sharpness * -ln(a_T) = 0.5 * 2 = 1 whatever the distances."""
    loc = SequenceLocalizer(three(), scale="novelty", sharpness=0.5)
    loc.update(np.array([0.0, 1.0, 5.0]))
    lik = np.exp(-np.array([0.0, 1.0, 5.0]))
    np.testing.assert_allclose(loc.belief, lik / lik.sum())
    out = SequenceLocalizer(three(), scale="novelty", sharpness=0.5, outlier=0.2)
    out.update(np.array([0.0, 1.0, 5.0]))
    lik = 0.8 * lik + 0.2
    np.testing.assert_allclose(out.belief, lik / lik.sum())


def test_second_update_multiplies_the_predicted_prior() -> None:
    mem = three(links=[(4, 8, 1), (4, 15, 3)])
    loc = SequenceLocalizer(mem, self_weight=1.0, temporal_weight=1.0, jump=0.0, sharpness=1.0)
    T = np.array([0.0, 1.0, 2.0])
    loc.update(T)
    b0 = loc.belief.copy()
    loc.update(T)
    lik = np.exp(-T)
    prior = np.array([0.5 * b0[0], b0[1] + 0.125 * b0[0], b0[2] + 0.375 * b0[0]])
    np.testing.assert_allclose(loc.belief, prior * lik / (prior * lik).sum())


def test_estimate_follows_the_posterior_not_the_single_step_match() -> None:
    """A start at neuron 15 and no links: the posterior stays there although neuron 4 matches best."""
    loc = SequenceLocalizer(three(), jump=0.0, sharpness=1.0)
    loc.reset(pose=(3.0, 0.5))
    np.testing.assert_allclose(loc.belief, [0.0, 0.0, 1.0])
    r = loc.update(np.array([0.0, 1.0, 2.0]))
    assert r.neuron == 15 and r.confidence == 1.0
    np.testing.assert_array_equal(r.location, [3.0, 0.0])
    np.testing.assert_array_equal(r.bmu_location, [0.0, 0.0])


def test_an_impossible_posterior_falls_back_to_the_likelihood() -> None:
    """The belief is all on neuron 8, whose likelihood underflows to 0: the posterior is the
    likelihood alone."""
    loc = SequenceLocalizer(three(), jump=0.0, sharpness=1.0)
    loc.reset(pose=(1.0, 0.9))            # 0.9 m from neuron 8, 1.35 m from neuron 4
    np.testing.assert_allclose(loc.belief, [0.0, 1.0, 0.0])
    T = np.array([0.0, 1e6, 1.0])         # median gap 1: lik(8) = exp(-1e6) = 0
    r = loc.update(T)
    lik = np.exp(-np.array([0.0, 1e6, 1.0]))
    np.testing.assert_allclose(loc.belief, lik / lik.sum())
    assert r.neuron == 4


def test_neurons_without_a_location() -> None:
    """The best neuron has no stored location: no estimate, confidence 0, its id; the
    confidence of a located one counts only located neighbours."""
    mem = three(loc=[None, (0.5, 0.0), (3.0, 0.0)])
    loc = SequenceLocalizer(mem, sharpness=1.0)
    r = loc.update(np.array([0.0, 1.0, 2.0]))
    assert r.location is None and r.confidence == 0.0 and r.neuron == 4 and r.bmu_location is None
    loc = SequenceLocalizer(mem, sharpness=1.0)
    r = loc.update(np.array([1.0, 0.0, 2.0]))   # best: neuron 8, whose 1 m holds no located other
    np.testing.assert_array_equal(r.location, [0.5, 0.0])
    assert r.confidence == pytest.approx(loc.belief[1])
    # a start pose near only the unlocated neuron's placeholder position finds nothing
    loc.reset(pose=(0.0, 0.0))
    assert loc.belief is not None                  # neuron 8 is 0.5 m away
    loc.reset(pose=(-0.9, 0.0))
    assert loc.belief is None


def test_reset_with_a_start_pose() -> None:
    loc = SequenceLocalizer(three())
    loc.reset(pose=(0.2, 0.0))                     # neurons 4 (0.2 m) and 8 (0.8 m) within 1 m
    np.testing.assert_allclose(loc.belief, [0.5, 0.5, 0.0])
    loc.reset(pose=(2.0, 0.0, 1.0))                # 8 and 15 are exactly 1 m away: both count
    np.testing.assert_allclose(loc.belief, [0.0, 0.5, 0.5])
    loc.reset(pose=np.array([10.0, 10.0]))         # nothing near: no belief (uniform prior)
    assert loc.belief is None
    loc.reset()
    assert loc.belief is None
    for bad in ((1.0,), (1.0, 2.0, 3.0, 4.0), (math.nan, 0.0), (0.0, math.inf), "ab", [[1.0], "x"]):
        with pytest.raises(ValueError, match="pose"):
            loc.reset(pose=bad)


def test_update_checks_and_the_empty_layer() -> None:
    loc = SequenceLocalizer(three())
    with pytest.raises(ValueError, match=r"T must have shape \(3,\)"):
        loc.update(np.zeros(2))
    with pytest.raises(ValueError, match="T must have shape"):
        loc.update(np.zeros((3, 1)))
    empty = SequenceLocalizer(_Mem(_EM(np.zeros((0, 2)))))
    r = empty.update(np.zeros(0))
    assert (r.location, r.confidence, r.neuron, r.bmu_location) == (None, 0.0, -1, None)


def test_distances_are_mean_squared_and_follow_a_changed_map() -> None:
    mem = _Mem(_EM([[0.0, 0.0], [1.0, 1.0], [3.0, 0.0]], loc=[(0, 0), (1, 0), (2, 0)]))
    loc = SequenceLocalizer(mem)
    np.testing.assert_allclose(loc.distances(np.array([1.0, 0.0])), [0.5, 0.5, 2.0])
    np.testing.assert_allclose(loc.distances(np.array([1.0, 1.0])), [1.0, 0.0, 2.5])
    mem.em.weights[1] = [5.0, 0.0]                 # a learning step (the step count moves)
    mem.n_steps += 1
    np.testing.assert_allclose(loc.distances(np.array([1.0, 0.0])), [0.5, 8.0, 2.0])


def test_rebuild_keeps_the_belief_by_neuron_id() -> None:
    mem = three()
    loc = SequenceLocalizer(mem, sharpness=1.0, jump=0.0)
    loc.update(np.array([0.0, 1.0, 2.0]))
    b = loc.belief.copy()
    # neuron 8 is removed and neuron 20 added at the end
    mem.em.set(np.zeros((3, 2)), loc=[(0.0, 0.0), (3.0, 0.0), (9.0, 0.0)], ids=[4, 15, 20])
    mem.em.version += 1
    loc.rebuild()
    kept = np.array([b[0], b[2], 0.0])
    np.testing.assert_allclose(loc.belief, kept / kept.sum())
    # a layout change is noticed by the next update without an explicit rebuild
    mem.em.set(np.zeros((2, 2)), loc=[(9.0, 0.0), (0.0, 0.0)], ids=[20, 4])
    mem.em.version += 1
    loc.update(np.array([5.0, 5.0]))               # flat likelihood: the kept belief, by id
    np.testing.assert_allclose(loc.belief, [0.0, 1.0])
    # no surviving neuron: the belief is dropped
    mem.em.set(np.zeros((1, 2)), loc=[(0.0, 0.0)], ids=[99])
    mem.em.version += 1
    loc.rebuild()
    assert loc.belief is None


def test_step_runs_the_memory_and_picks_the_observation() -> None:
    mem = _Mem(_EM([[0.0, 0.0], [1.0, 1.0], [3.0, 0.0]], loc=[(0, 0), (1, 0), (2, 0)]))
    loc = SequenceLocalizer(mem, sharpness=1.0)
    r, est = loc.step([1.0, 0.0], learn=True, pose=(1, 2))
    assert r == "step-result" and mem.calls == [([1.0, 0.0], True, {"pose": (1, 2)})]
    # T = [0.5, 0.5, 2]: the median gap is 0, the scale is floored: all on the two best
    np.testing.assert_allclose(loc.belief, [0.5, 0.5, 0.0])
    assert est.neuron == 0
    em = SequenceLocalizer(mem, observation="em", sharpness=1.0)
    _, est = em.step([1.0, 0.0])
    assert (est.location, est.confidence, est.neuron) == (None, 0.0, -1)   # no EML search yet
    mem.last_em_distances = np.array([3.0, 0.0, 1.0])
    _, est = em.step([1.0, 0.0])
    assert est.neuron == 1
    lik = np.exp(-np.array([3.0, 0.0, 1.0]))
    np.testing.assert_allclose(em.belief, lik / lik.sum())
    # distances of another layout (the step inserted a neuron): the raw input is used instead
    em.reset()
    mem.last_em_distances = np.array([0.0, 1.0])
    _, est = em.step([3.0, 0.0])
    assert est.neuron == 2


# ---------------------------------------------------------------------- Localizer
def test_localizer_methods_and_options() -> None:
    mem = three()
    with pytest.raises(ValueError, match="method"):
        Localizer(mem, method="kalman")
    auto = Localizer(mem, particle_options={"particles": 50, "seed": 3},
                     graph_options={"observation": "em", "sharpness": 2.0})
    assert auto._particles.n == 50 and auto._particles.seed == 3
    assert auto._graph is None             # "auto" is the particle filter, with or without a start
    auto.reset(pose=(0.0, 0.0))
    assert auto.filter is auto._particles
    auto.reset()
    assert auto.filter is auto._particles
    g = Localizer(mem, method="graph", graph_options={"observation": "em", "sharpness": 2.0})
    assert g._graph.sharpness == 2.0 and g._graph.observation == "input"
    assert g._particles is None and g.filter is g._graph
    g.reset(pose=(0.0, 0.0))
    assert g.filter is g._graph
    p = Localizer(mem, method="particles")
    assert p._graph is None and p.filter is p._particles
    p.reset()
    assert p.filter is p._particles


def test_localizer_update_hands_the_filter_distances_and_motion() -> None:
    mem = _Mem(_EM([[0.0, 0.0], [1.0, 1.0], [3.0, 0.0]], loc=[(0, 0), (1, 0), (2, 0)], ids=[0, 1, 2]))
    loc = Localizer(mem, method="graph")
    seen = []
    loc.filter.update = lambda T, motion: seen.append((np.asarray(T).tolist(), motion)) or \
        LocalizeResult(np.array([1.5, -2.0]), 0.25, 7)
    loc.reset()
    e = loc.update(result(em_bmu=0), x=[1.0, 0.0], odometry=(0.0, 0.0))    # em_bmu 0 is a neuron
    assert e == LocationEstimate(1.5, -2.0, 0.25, 7)
    assert seen[-1] == ([0.5, 0.5, 2.0], None)                    # first odometry: no displacement yet
    loc.update(result(em_bmu=0), x=[1.0, 0.0], odometry=(3.0, 4.0, 1.0))
    assert seen[-1][1] == pytest.approx(5.0)
    loc.update(result(em_bmu=0), x=[1.0, 0.0], odometry=None)     # lost odometry...
    loc.update(result(em_bmu=0), x=[1.0, 0.0], odometry=(6.0, 8.0))
    assert seen[-1][1] is None                                    # ...restarts the increments
    loc.reset()
    loc.update(result(em_bmu=0), x=[1.0, 0.0], odometry=(0.0, 0.0))
    assert seen[-1][1] is None                                    # reset forgets the last pose
    # without x: the step's own EML distances, checked against the step's BMU
    mem.last_em_distances = np.array([2.0, 0.5, 1.0])
    loc.update(result(em_bmu=1))
    assert seen[-1] == ([2.0, 0.5, 1.0], None)
    for bmu in (0, 2, 99):
        with pytest.raises(ValueError, match="latest step"):
            loc.update(result(em_bmu=bmu))
    mem.last_em_distances = np.array([2.0, 0.5])
    with pytest.raises(ValueError, match="latest step"):
        loc.update(result(em_bmu=1))
    mem.last_em_distances = None
    with pytest.raises(ValueError, match="latest step"):
        loc.update(result(em_bmu=1))
    n = len(seen)
    u = loc.update(result(em_bmu=-1), x=[1.0, 0.0])
    assert not u.known and u.neuron == -1 and u.confidence == 0.0 and len(seen) == n
    with pytest.raises(TypeError, match="StepResult"):
        loc.update(None)
    with pytest.raises(ValueError, match=r"x must be a finite \(2,\) vector"):
        loc.update(result(em_bmu=0), x=[1.0, 0.0, 0.0])
    for bad in ((1.0,), (0.0, 1.0, 2.0, 3.0), (math.inf, 0.0), "ab"):
        with pytest.raises(ValueError, match="odometry"):
            loc.update(result(em_bmu=0), x=[1.0, 0.0], odometry=bad)
    # an estimate without a location reads as NaN with the filter's neuron
    loc.filter.update = lambda T, motion: LocalizeResult(None, 0.9, 5)
    e = loc.update(result(em_bmu=0), x=[1.0, 0.0])
    assert math.isnan(e.x) and math.isnan(e.y) and e.confidence == 0.0 and e.neuron == 5


def test_localizer_gives_the_particle_filter_full_odometry_poses() -> None:
    mem = three()
    loc = Localizer(mem, method="particles")
    seen = []
    loc.filter.update = lambda T, motion: seen.append(motion) or LocalizeResult(np.array([0.0, 0.0]), 1.0, 4)
    loc.update(result(em_bmu=4), x=[0.0, 0.0], odometry=(1.0, 2.0, 3.0))
    np.testing.assert_array_equal(seen[-1], [1.0, 2.0, 3.0])
    loc.update(result(em_bmu=4), x=[0.0, 0.0])
    assert seen[-1] is None
    with pytest.raises(ValueError, match="odometry"):
        loc.update(result(em_bmu=4), x=[0.0, 0.0], odometry=(1.0, 2.0))
    empty = Localizer(_Mem(_EM(np.zeros((0, 2)))))
    assert not empty.update(result(em_bmu=0), x=[0.0, 0.0]).known


def test_location_estimate() -> None:
    e = LocationEstimate(1.0, -2.0, 0.5, 3)
    assert e.known and e.xy == (1.0, -2.0)
    a = e.as_array()
    assert a.dtype == np.float64 and a.tolist() == [1.0, -2.0, 0.5]
    for x, y in ((math.nan, 0.0), (0.0, math.nan), (math.inf, 0.0)):
        u = LocationEstimate(x, y, 0.0)
        assert not u.known and u.xy is None and u.neuron == -1


# ---------------------------------------------------------------------- ParticleLocalizer
@pytest.mark.parametrize("key, val", [
    ("particles", 1), ("particles", True), ("particles", 10.0), ("sharpness", 0.0), ("sharpness", -1.0),
    ("sharpness", math.inf), ("trans_noise", -0.1), ("trans_noise", math.nan), ("rot_noise", -1e-9),
    ("turn_per_m", -1.0), ("diffusion", -0.1), ("diffusion", True), ("match_sigma", 0.0), ("radius", 0.0),
    ("radius", "1"), ("cell", 0.0), ("cell", math.inf), ("outlier", 1.0), ("outlier", -0.1), ("outlier", True),
    ("inject", 1.0), ("inject", -0.1), ("inject", False), ("heading_tolerance", 0.0),
    ("heading_tolerance", 180.5), ("heading_tolerance", True), ("heading_tolerance", "90"),
    ("seed", 1.5), ("seed", True), ("seed", "0")])
def test_particle_settings_are_checked_by_name(key: str, val) -> None:
    with pytest.raises(ValueError, match=key):
        ParticleLocalizer(three(), **{key: val})


def test_particle_settings_at_their_edges_and_messages() -> None:
    p = ParticleLocalizer(three(), particles=np.int64(2), trans_noise=0, rot_noise=0.0, turn_per_m=0,
                          diffusion=0.0, outlier=0.0, inject=0.0, heading_tolerance=180.0, seed=np.int64(4))
    assert (p.n, p.seed, p.inject, p.outlier, p.heading_tolerance) == (2, 4, 0.0, 0.0, 180.0)
    assert p.particles is None
    with pytest.raises(ValueError, match="sharpness must be a finite number > 0"):
        ParticleLocalizer(three(), sharpness=0)
    with pytest.raises(ValueError, match="diffusion must be a finite number >= 0"):
        ParticleLocalizer(three(), diffusion=-1)
    with pytest.raises(ValueError, match=r"outlier must be in \[0, 1\)"):
        ParticleLocalizer(three(), outlier=2)
    for bad in ((1.0,), (0.0, 0.0, 0.0, 0.0), (math.nan, 0.0), "ab"):
        with pytest.raises(ValueError, match="pose"):
            p.reset(pose=bad)


def still(**kw) -> ParticleLocalizer:
    """A particle filter whose motion noise is only the fixed 1e-3 floor."""
    kw = {"particles": 400, "trans_noise": 0.0, "rot_noise": 0.0, "turn_per_m": 0.0, "diffusion": 0.0,
          "heading_tolerance": 180.0, "match_sigma": 50.0, **kw}
    return ParticleLocalizer(kw.pop("mem", None) or three(loc=[(0.0, 0.0), (2.0, 0.0), (4.0, 0.0)]), **kw)


def test_particles_start_at_a_known_pose_and_report_its_neuron() -> None:
    loc = still()
    loc.reset(pose=(2.1, 0.3, 0.5))
    r = loc.update(np.array([0.0, 1.0, 2.0]), odometry=(7.0, 7.0, 0.0))
    P = loc.particles
    assert P.shape == (400, 3)
    np.testing.assert_array_equal(P, np.tile([2.1, 0.3, 0.5], (400, 1)))
    np.testing.assert_allclose(r.location, [2.1, 0.3])
    assert r.neuron == 8 and r.confidence == pytest.approx(1.0)
    np.testing.assert_array_equal(r.bmu_location, [0.0, 0.0])     # the single-step best match
    P[:] = 0.0
    assert loc.particles[0, 0] == 2.1                              # a copy
    # a start without heading draws headings in [-pi, pi)
    loc.reset(pose=(2.1, 0.3))
    loc.update(np.array([0.0, 1.0, 2.0]))
    th = loc.particles[:, 2]
    assert th.min() >= -math.pi and th.max() < math.pi and th.std() > 1.0


def test_particles_move_by_the_odometry_increment_in_the_robot_frame() -> None:
    """The odometry frame is rotated against the map: only the increment in the robot frame
    (forward, lateral, turn) is applied to each particle, at its mid-way heading."""
    loc = still()
    loc.reset(pose=(2.05, 0.05, 0.0))
    T = np.array([1.0, 0.0, 2.0])
    loc.update(T, odometry=(5.0, 5.0, math.pi / 2))        # sets the reference pose only
    np.testing.assert_array_equal(loc.particles, np.tile([2.05, 0.05, 0.0], (400, 1)))
    loc.update(T, odometry=(5.0, 5.5, math.pi / 2))        # 0.5 m forward in the odometry frame
    np.testing.assert_allclose(loc.particles.mean(axis=0), [2.55, 0.05, 0.0], atol=5e-4)
    assert loc.particles[:, 0].std() == pytest.approx(1e-3, rel=0.2)   # the noise floor
    loc.update(T, odometry=(4.5, 5.5, math.pi / 2))        # 0.5 m to the robot's left
    np.testing.assert_allclose(loc.particles.mean(axis=0), [2.55, 0.55, 0.0], atol=5e-4)
    loc.update(T, odometry=(4.5, 5.5, 3.0))                # turn on the spot
    np.testing.assert_allclose(loc.particles.mean(axis=0), [2.55, 0.55, 3.0 - math.pi / 2], atol=5e-4)
    # a turn across the +-pi seam is the short way round (-3.0 -> 3.0 is -0.283 rad)
    loc.reset(pose=(2.05, 0.05, 0.0))
    loc.update(T, odometry=(0.0, 0.0, -3.0))
    loc.update(T, odometry=(0.0, 0.0, 3.0))
    assert loc.particles[:, 2].mean() == pytest.approx(6.0 - 2 * math.pi, abs=5e-4)
    # forward while turning a quarter: the move is taken at the mid-way heading (45 degrees)
    loc.reset(pose=(2.05, 0.05, 0.0))
    loc.update(T, odometry=(0.0, 0.0, 0.0))
    loc.update(T, odometry=(1.0, 0.0, math.pi / 2))
    c = math.cos(math.pi / 4)
    np.testing.assert_allclose(loc.particles.mean(axis=0), [2.05 + c, 0.05 + c, math.pi / 2], atol=5e-4)


def test_particle_motion_noise_scales_with_the_distance() -> None:
    loc = still(particles=4000, trans_noise=0.1, rot_noise=0.2, turn_per_m=0.05)
    loc.reset(pose=(2.05, 0.05, 0.0))
    T = np.array([1.0, 0.0, 2.0])
    loc.update(T, odometry=(0.0, 0.0, 0.0))
    loc.update(T, odometry=(2.0, 0.0, 0.0))   # 2 m forward: s.d. 0.1 * 2 + 1e-3 along and across
    P = loc.particles
    assert P[:, 0].std() == pytest.approx(0.201, rel=0.1)
    # across: the lateral noise plus the forward 2 m taken at half the heading noise (0.0505)
    assert P[:, 1].std() == pytest.approx(math.hypot(0.201, 2 * 0.0505), rel=0.1)
    assert P[:, 2].std() == pytest.approx(0.05 * 2 + 1e-3, rel=0.1)   # heading: turn_per_m * d
    loc.reset(pose=(2.05, 0.05, 0.0))
    loc.update(T, odometry=(0.0, 0.0, 0.0))
    loc.update(T, odometry=(0.0, 0.0, 1.0))   # 1 rad turn: rot_noise * 1 + 1e-3
    assert loc.particles[:, 2].std() == pytest.approx(0.201, rel=0.1)
    assert loc.particles[:, 0].std() == pytest.approx(1e-3, rel=0.2)


def test_particles_diffuse_without_odometry() -> None:
    loc = still(particles=4000, diffusion=0.2)
    loc.reset(pose=(2.05, 0.05, 0.0))
    T = np.array([1.0, 0.0, 2.0])
    loc.update(T)
    loc.update(T)
    P = loc.particles
    np.testing.assert_allclose(P.std(axis=0), [0.2, 0.2, 0.2], rtol=0.1)
    frozen = still(diffusion=0.0)
    frozen.reset(pose=(2.05, 0.05, 0.0))
    frozen.update(T)
    frozen.update(T)
    np.testing.assert_array_equal(frozen.particles, np.tile([2.05, 0.05, 0.0], (400, 1)))


def test_global_start_draws_particles_at_the_likely_neurons() -> None:
    """No start pose, ``init="observation"``: the particles are drawn around the located neurons in proportion to the
    likelihood (s.d. 0.15 m); here only neuron 15 is likely (exp(-1 / 0.02) for the others)."""
    loc = still(particles=2000, sharpness=0.02, init="observation", global_particles=None)
    loc.reset()
    r = loc.update(np.array([50.0, 50.0, 0.0]))
    P = loc.particles
    np.testing.assert_allclose(P[:, :2].mean(axis=0), [4.0, 0.0], atol=0.02)
    assert P[:, 0].std() == pytest.approx(0.15, rel=0.1)
    assert r.neuron == 15 and r.confidence == pytest.approx(1.0, abs=1e-3)
    np.testing.assert_allclose(r.location, [4.0, 0.0], atol=0.02)
    np.testing.assert_array_equal(r.bmu_location, [4.0, 0.0])
    # the same steps after reset give the same particles (re-seeded)
    loc.reset()
    loc.update(np.array([50.0, 50.0, 0.0]))
    np.testing.assert_array_equal(loc.particles, P)
    other = still(particles=2000, sharpness=0.02, seed=1, init="observation", global_particles=None)
    other.update(np.array([50.0, 50.0, 0.0]))
    assert not np.array_equal(other.particles, P)


def two_groups(sharpness: float, n_a: int) -> tuple[ParticleLocalizer, LocalizeResult]:
    """``n_a`` particles on neuron 4's cell, the rest on neuron 15's; then the view says 15."""
    loc = still(particles=400, outlier=0.0, inject=0.0, sharpness=sharpness)
    loc.reset(pose=(0.05, 0.05, 0.0))
    loc.update(np.array([0.0, 1.0, 1.0]))
    loc._p[n_a:, :2] = [4.05, 0.05]           # both groups 0.05 m off their neuron in x and y
    loc._w[:] = 1.0 / 400
    return loc, loc.update(np.array([1.0, 1.0, 0.0]))


def test_particle_weights_follow_the_view_and_the_estimate_their_mass() -> None:
    """The view's likelihood is 1 at neuron 15 and e = exp(-1 / 0.3) at neuron 4 (median gap 1).
    Equal groups: the effective sample size stays above half, nothing is resampled, and the
    estimate is the group on 15, with its mass 1 / (1 + e) as confidence."""
    loc, r = two_groups(0.3, 200)
    e = math.exp(-1.0 / 0.3)
    assert r.neuron == 15
    np.testing.assert_allclose(r.location, [4.05, 0.05])
    assert r.confidence == pytest.approx(1.0 / (1.0 + e), rel=1e-6)
    P = loc.particles
    np.testing.assert_array_equal(P[:200, :2], np.tile([0.05, 0.05], (200, 1)))   # not resampled
    # 300 on the unlikely neuron and a sharp view: the weights degenerate, all are resampled
    # onto the 100 that explain the view
    loc, r = two_groups(0.02, 300)
    np.testing.assert_array_equal(loc.particles[:, :2], np.tile([4.05, 0.05], (400, 1)))
    assert r.neuron == 15 and r.confidence == pytest.approx(1.0)
    # the outlier floor keeps weight on a view that does not fit anywhere
    loc = still(particles=400, outlier=0.5, inject=0.0, sharpness=0.02)
    loc.reset(pose=(0.05, 0.05, 0.0))
    loc.update(np.array([0.0, 1.0, 1.0]))
    loc._p[200:, :2] = [4.05, 0.05]
    loc._w[:] = 1.0 / 400
    r = loc.update(np.array([1.0, 1.0, 0.0]))
    assert r.confidence == pytest.approx(1.0 / 1.5, rel=1e-6)   # weights 1 and 0.5 per group


def test_particle_update_checks_and_the_empty_layer() -> None:
    loc = still()
    with pytest.raises(ValueError, match=r"T must have shape \(3,\)"):
        loc.update(np.zeros(4))
    with pytest.raises(ValueError, match="odometry"):
        loc.update(np.zeros(3), odometry=(0.0, 1.0))
    empty = ParticleLocalizer(_Mem(_EM(np.zeros((0, 2)))))
    r = empty.update(np.zeros(0), odometry=(1.0, 2.0, 3.0))
    assert (r.location, r.confidence, r.neuron, r.bmu_location) == (None, 0.0, -1, None)
    unlocated = ParticleLocalizer(three(loc=[None, None, None]))
    assert unlocated.update(np.zeros(3)).neuron == -1
    with pytest.raises(ValueError, match="odometry"):
        empty.update(np.zeros(0), odometry=(1.0, 2.0))
    mem = _Mem(_EM([[0.0, 0.0], [1.0, 1.0]], loc=[(0, 0), (1, 0)]))
    np.testing.assert_allclose(ParticleLocalizer(mem).distances(np.array([1.0, 0.0])), [0.5, 0.5])


def test_a_long_odometry_move_is_split_into_hops_along_the_chain() -> None:
    """4 m on a 1 m chain: two moves of d = 2 m (steps = ceil(4 / 2 hops)), each with weight
    exp(-(G - 2)^2 / (2 * 0.5^2)) over the neurons at most 4 hops ahead (G = 0 .. 4 m)."""
    n = 7
    mem = _Mem(_EM(np.zeros((n, 1)), loc=[(float(i), 0.0) for i in range(n)],
                   links=[(i, i + 1, 1) for i in range(n - 1)]))
    loc = SequenceLocalizer(mem, jump=0.0)
    loc.rebuild()
    M = np.zeros((n, n))
    for i in range(n):
        for j in range(i, min(i + 4, n - 1) + 1):
            M[i, j] = math.exp(-0.5 * ((j - i - 2.0) / 0.5) ** 2)
        M[i] /= M[i].sum()
    b = np.zeros(n)
    b[0] = 1.0
    np.testing.assert_allclose(loc.predict(b, 4.0), b @ M @ M, rtol=1e-9, atol=1e-15)


def _facing(hdg_b) -> ParticleLocalizer:
    """Neuron 4 at (0, 0) facing +x, neuron 8 at (0.3, 0) with mean heading ``hdg_b``."""
    mem = _Mem(_EM(np.zeros((2, 1)), ids=[4, 8], loc=[(0.0, 0.0), (0.3, 0.0)], hdg=[(1.0, 0.0), hdg_b]))
    return ParticleLocalizer(mem, particles=50, trans_noise=0.0, rot_noise=0.0, turn_per_m=0.0, diffusion=0.0,
                             heading_tolerance=75.0, match_sigma=50.0)


@pytest.mark.parametrize(("hdg_b", "theta", "neuron"), [
    ((-1.0, 0.0), 0.0, 4),                 # 8 faces the other way: the particle takes 4
    ((-1.0, 0.0), math.pi, 8),             # turned round: 8 again
    ((-1.0, 0.0), 2 * math.pi, 4),         # headings are taken modulo 2 pi
    ((-1.0, 0.0), -2 * math.pi, 4),
    ((-0.2, 0.0), 0.0, 8),                 # a mean heading shorter than 0.3 is unknown: any bin
    ((0.0, 1.0), 0.0, 8),                  # +y: 67.5 degrees from the heading bin's centre (22.5)
    ((0.0, -1.0), 0.0, 4),                 # -y: 112.5 degrees from it
])
def test_particles_look_up_the_nearest_neuron_facing_their_way(hdg_b, theta: float, neuron: int) -> None:
    loc = _facing(hdg_b)
    loc.reset(pose=(0.2, 0.0, theta))      # nearer to neuron 8
    r = loc.update(np.zeros(2))
    assert r.neuron == neuron


@pytest.mark.parametrize(("far", "gd"), [
    ((0.25, 12.25), 6.0 + math.hypot(0.75, 1.75)),     # above the top cell (0.25, 6.25), nearest: 15
    ((-10.25, 4.25), 8.5 + math.hypot(1.75, 0.25)),    # left of the first cell (-1.75, 4.25), nearest: 4
])
def test_particles_far_off_the_map_weigh_their_distance_to_it(far, gd: float) -> None:
    """Neurons at (0, 4), (1, 4), (1, 4.5): the lookup grid spans (-2, 2) .. (3, 6.5) in 0.5 m
    cells. 200 particles at (0.25, 4.25) (a cell centre 0.354 m from neuron 4), 200 far off
    the grid: those weigh exp(-gd^2 / (2 sigma^2)) with gd = their distance to the nearest cell
    plus that cell's distance to its nearest neuron."""
    mem = three(loc=[(0.0, 4.0), (1.0, 4.0), (1.0, 4.5)])
    loc = ParticleLocalizer(mem, particles=400, trans_noise=0.0, rot_noise=0.0, turn_per_m=0.0, diffusion=0.0,
                            heading_tolerance=180.0, match_sigma=3.0, outlier=0.0, inject=0.0, cell=0.5)
    loc.reset(pose=(0.25, 4.25, 0.0))
    loc.update(np.zeros(3))
    loc._p[200:, :2] = far
    loc._w[:] = 1.0 / 400
    r = loc.update(np.zeros(3))            # a flat view: only the distances weigh
    w_a = math.exp(-0.5 * (math.hypot(0.25, 0.25) / 3.0) ** 2)
    w_b = math.exp(-0.5 * (gd / 3.0) ** 2)
    assert r.neuron == 4
    np.testing.assert_allclose(r.location, [0.25, 4.25])
    assert r.confidence == pytest.approx(w_a / (w_a + w_b), rel=1e-9)


def _groups(inject, n_good: int, start: bool, outlier: float = 0.0) -> ParticleLocalizer:
    """``n_good`` of 100 particles on neuron 15's cell, the rest on neuron 4's; the view says
    15 (the likelihood elsewhere is exp(-1 / 0.02) = 0, i.e. the outlier floor)."""
    loc = still(particles=100, inject=inject, sharpness=0.02, outlier=outlier)
    loc.reset(pose=(0.05, 0.05, 0.0) if start else None)
    loc.update(np.array([0.0, 1.0, 1.0]))
    loc._p[:, :2] = [0.05, 0.05]
    loc._p[:n_good, :2] = [4.05, 0.05]
    loc._w[:] = 1.0 / 100
    loc.update(np.array([1.0, 1.0, 0.0]))
    return loc


def _on(loc: ParticleLocalizer, xy) -> int:
    return int((loc.particles[:, :2] == xy).all(axis=1).sum())


def test_injection_default_depends_on_the_start_pose() -> None:
    """``inject=None``: none after ``reset(pose)``, 2 % after ``reset()``; a resample (40 of 100
    explain the view: effective size 40 < 50) copies the good ones and draws the injected share
    from the observation model (near neuron 15, not on the copies' cell)."""
    loc = _groups(None, 40, start=True)
    assert _on(loc, [4.05, 0.05]) == 100
    loc = _groups(None, 40, start=False)
    assert _on(loc, [4.05, 0.05]) == 98
    drawn = loc.particles[~(loc.particles[:, :2] == [4.05, 0.05]).all(axis=1)]
    assert drawn.shape == (2, 3) and np.all(np.hypot(drawn[:, 0] - 4.0, drawn[:, 1]) < 1.0)
    loc = _groups(0.1, 40, start=True)     # an explicit share applies after reset(pose) too
    assert _on(loc, [4.05, 0.05]) == 90


def test_a_lost_filter_injects_although_the_weights_are_even() -> None:
    """All particles on neuron 4 while the view says 15: every weight is the outlier floor,
    even (no degeneracy), but the mean likelihood is under twice the floor: with injection
    the filter resamples and draws a share near 15; without it nothing moves."""
    loc = _groups(0.5, 0, start=False, outlier=0.02)
    assert _on(loc, [0.05, 0.05]) == 50
    assert np.all(np.hypot(loc.particles[50:, 0] - 4.0, loc.particles[50:, 1]) < 1.0)
    loc = _groups(0.0, 0, start=False, outlier=0.02)
    assert _on(loc, [0.05, 0.05]) == 100


def test_the_documented_defaults() -> None:
    doc = (Path(__file__).resolve().parents[1] / "docs" / "model.md").read_text(encoding="utf-8")
    flat = " ".join(doc.split())
    for phrase in ("within 75 degrees of the particle's", "a lookup grid at 0.1 m x 8 heading bins",
                   "times `exp(-d^2 / 2 (0.3 m)^2)`", "mixed with a 0.02 outlier floor",
                   "`s = 0.2 * (median T - T_min)`", "effective sample size drops under half",
                   "within 1 m of the neuron", "1,000 particles;", "noise s.d. 5 % of the distance and of the turn, plus 0.05 rad per metre",
                   "`scale=\"median\"`, default, `sharpness = 0.1`", "`reverse_weight` (default 0)",
                   "`edge_weight` (default 0)", "`jump` (default 0.001)", "posterior mass within `radius` (1 m)",
                   "no injection", "5,000 particles are spread evenly over the located neurons",
                   "only after 0.4 m of odometry since the last weighing"):
        assert phrase in flat, phrase
    p = ParticleLocalizer(three())
    assert (p.n, p.sharpness, p.outlier, p.inject, p.trans_noise, p.rot_noise, p.turn_per_m) == \
        (1000, 0.2, 0.02, 0.0, 0.05, 0.05, 0.05)
    assert (p.global_particles, p.min_travel, p.min_turn, p.init, p.estimate, p.unmapped) == \
        (5000, 0.4, 0.0, "map", "neurons", 0.0)
    assert (p.heading_tolerance, p.match_sigma, p.radius, p.cell, p.seed, p.diffusion) == (75.0, 0.3, 1.0, 0.1, 0, 0.05)
    g = SequenceLocalizer(three())
    assert (g.self_weight, g.temporal_weight, g.edge_weight, g.reverse_weight, g.jump) == (1.0, 1.0, 0.0, 0.0, 0.001)
    assert (g.sharpness, g.outlier, g.observation, g.radius, g.scale) == (0.1, 0.0, "input", 1.0, "median")
    assert Localizer(three()).method == "auto"
