"""DM-ARM's episodic bookkeeping on 1-D streams worked out by hand: the mean heading, the
location and heading mismatch rules at their boundaries, what a replay does to the
``fired`` / ``active_rests`` counters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dmarm_gym.memory import DMARM


def _cfg(**kw) -> dict:
    base = dict(K=0, threshold_rule="fixed", use_regularity=False, distance="gamma", a_T=0.9,
                gamma_b=0.5, gamma_n=0.1, psi=1.0, max_age=50)
    return base | kw


def _mem(**top) -> DMARM:
    return DMARM(1, labels=("A", "B"), config={"working": _cfg(), "episodic": _cfg(), "semantic": _cfg(), **top},
                 seed=0)


X0 = np.array([0.0])
X1 = np.array([1.0])


def _start(mem: DMARM, pose0: tuple) -> DMARM:
    """A layer's first two inputs always become neurons: episodic 0 (input 0, at ``pose0``)
    and 1 (input 1, far away); later inputs 0 update neuron 0."""
    r = mem.step(X0, pose=pose0)
    assert r.em_inserted and r.em_bmu == 0
    mem.step(X1, pose=(50.0, 50.0))
    return mem


def test_mean_heading_is_a_unit_vector_running_mean() -> None:
    mem = _start(_mem(), (0.0, 0.0, 0.0))                      # inserted: heading (1, 0)
    np.testing.assert_allclose(mem.em.extra("hdg")[0], [1.0, 0.0])
    mem.step(X0, pose=(0.0, 0.0, math.pi / 2))                 # count 2: half way to (0, 1)
    np.testing.assert_allclose(mem.em.extra("hdg")[0], [0.5, 0.5], atol=1e-15)
    mem.step(X0, pose=(0.0, 0.0, math.pi))                     # count 3: a third of the way to (-1, 0)
    np.testing.assert_allclose(mem.em.extra("hdg")[0], [0.0, 1.0 / 3.0], atol=1e-15)
    assert mem.em.extra("loc_n")[0] == 3.0 and mem.em.n == 2
    # a pose without heading moves the location only
    mem.step(X0, pose=(4.0, 0.0))
    np.testing.assert_allclose(mem.em.extra("hdg")[0], [0.0, 1.0 / 3.0], atol=1e-15)
    np.testing.assert_allclose(mem.em.extra("loc")[0], [1.0, 0.0])


def test_the_heading_count_follows_the_location_cap() -> None:
    mem = _start(_mem(location_cap=2), (0.0, 0.0, 0.0))
    mem.step(X0, pose=(0.0, 0.0, math.pi / 2))                 # (0.5, 0.5)
    mem.step(X0, pose=(0.0, 0.0, math.pi / 2))                 # capped count 2: half way again
    np.testing.assert_allclose(mem.em.extra("hdg")[0], [0.25, 0.75], atol=1e-15)


@pytest.mark.parametrize(("dist", "inserts"), [(1.0, False), (1.01, True)])
def test_location_mismatch_is_strictly_beyond_the_distance(dist: float, inserts: bool) -> None:
    mem = _start(_mem(location_mismatch=1.0), (0.0, 0.0))
    r = mem.step(X0, pose=(0.0, dist))
    assert r.em_inserted is inserts and mem.em.n == 2 + inserts
    np.testing.assert_allclose(r.location, [0.0, dist] if inserts else [0.0, dist / 2])
    if inserts:
        np.testing.assert_allclose(mem.em.extra("loc")[0], [0.0, 0.0])   # the old one stays put


@pytest.mark.parametrize(("deg", "inserts"), [(60.0, False), (-60.0, False), (61.0, True), (-61.0, True)])
def test_heading_mismatch_is_strictly_beyond_the_angle(deg: float, inserts: bool) -> None:
    mem = _start(_mem(heading_mismatch=60.0), (0.0, 0.0, 0.0))
    r = mem.step(X0, pose=(0.0, 0.0, math.radians(deg)))
    assert r.em_inserted is inserts
    if inserts:
        np.testing.assert_allclose(mem.em.extra("hdg")[2], [math.cos(math.radians(deg)), math.sin(math.radians(deg))])


def test_no_heading_mismatch_without_a_stored_heading_or_a_given_one() -> None:
    mem = _start(_mem(heading_mismatch=30.0), (0.0, 0.0))     # stored without heading: (0, 0)
    assert not mem.step(X0, pose=(0.0, 0.0, math.pi)).em_inserted
    mem = _start(_mem(heading_mismatch=30.0), (0.0, 0.0, 0.0))
    assert not mem.step(X0, pose=(0.0, 0.0)).em_inserted       # no heading given
    assert not mem.step(X0).em_inserted                        # no pose at all
    # the stored heading need not be a unit vector: (0, 1/3) points along +y
    mem = _start(_mem(heading_mismatch=30.0), (0.0, 0.0, 0.0))
    for th in (math.pi / 2, math.pi):
        mem.step(X0, pose=(0.0, 0.0, th))
    assert mem.em.n == 4                                       # 90 and 180 degrees are mismatches
    # 0 then 90 then 180 degrees, each within 140 degrees of the mean so far: the mean heading
    # is (0, 1/3), not a unit vector; the angle is measured from +y against its length
    def along_y() -> DMARM:
        m = _start(_mem(heading_mismatch=140.0), (0.0, 0.0, 0.0))
        for th in (math.pi / 2, math.pi):
            m.step(X0, pose=(0.0, 0.0, th))
        assert m.em.n == 2
        np.testing.assert_allclose(m.em.extra("hdg")[0], [0.0, 1.0 / 3.0], atol=1e-15)
        return m

    assert not along_y().step(X0, pose=(0.0, 0.0, math.radians(-40.0))).em_inserted   # 130 degrees off
    assert along_y().step(X0, pose=(0.0, 0.0, math.radians(-60.0))).em_inserted       # 150 degrees off


def _two_places(**top) -> DMARM:
    mem = _mem(replay_length=2, **top)
    for t in range(5):
        mem.step(np.array([float(t % 2)]), pose=(float(t % 2), 0.0))
    return mem


def test_a_replay_with_a_budget_clears_the_fired_marks() -> None:
    mem = _two_places(replay_budget=4)
    np.testing.assert_array_equal(mem.em.extra("fired"), [1.0, 1.0])
    assert mem.replay(sweeps=0) == 0
    np.testing.assert_array_equal(mem.em.extra("fired"), [1.0, 1.0])     # no sweep: nothing changes
    assert mem.replay(sweeps=1) == 2
    np.testing.assert_array_equal(mem.em.extra("fired"), [0.0, 0.0])
    # without a budget the marks are not used and stay
    mem = _two_places(replay_budget=None)
    assert mem.replay(sweeps=1) == 2
    np.testing.assert_array_equal(mem.em.extra("fired"), [1.0, 1.0])
    assert mem.replay(sweeps=3) == 6


def test_rest_pruning_counts_active_rests_only_on_a_real_replay() -> None:
    mem = _two_places(rest_pruning=True, replay_budget=None)
    mem.replay(sweeps=0)
    np.testing.assert_array_equal(mem.em.extra("active_rests"), [0.0, 0.0])
    np.testing.assert_array_equal(mem.em.extra("fired"), [1.0, 1.0])
    mem.replay(sweeps=1)
    np.testing.assert_array_equal(mem.em.extra("active_rests"), [1.0, 1.0])
    np.testing.assert_array_equal(mem.em.extra("fired"), [0.0, 0.0])
    for bad in (-1, True, 1.0, None):
        with pytest.raises(ValueError, match="sweeps must be an integer >= 0"):
            mem.replay(sweeps=bad)


@pytest.mark.parametrize(("labels", "width"), [((), 1), (("A",), 1), (("A", "B", "C"), 3)])
def test_label_count_arrays_have_one_column_per_label(labels: tuple, width: int) -> None:
    """Every layer keeps one vote column per label (one when there are none); a saved map
    stores them with that width."""
    mem = DMARM(1, labels=labels, seed=0)
    for v in (0.0, 1.0, 0.5):
        mem.step(np.array([v]), label=labels[0] if labels else None)
    for layer in (mem.wm, mem.em, mem.sm):
        assert layer.extra("votes").shape == (layer.n, width)
    if labels:   # only label 0 was given: the other columns stay empty
        for layer in (mem.wm, mem.em, mem.sm):
            v = layer.extra("votes")
            assert v[:, 0].sum() > 0 and not v[:, 1:].any()


def test_rest_pruning_never_takes_a_layer_below_two_neurons() -> None:
    # one neuron, fired on the first traverse only: still kept after the second rest
    mem = _mem(rest_pruning=True, replay_length=2)
    mem.step(X0)
    assert mem.em.n == 1
    mem.replay()
    mem.replay()
    assert mem.em.n == 1 and mem.em.extra("active_rests").tolist() == [1.0]
    # three one-off neurons: removed oldest id first down to the two-neuron floor
    mem = _mem(rest_pruning=True, replay_length=2)
    for v in (0.0, 1.0, 3.0):              # the third: a working neuron at 2.0, novel to the EML
        mem.step(np.array([v]))
    assert mem.em.n == 3
    mem.replay()
    assert mem.prune_at_rest() == [0]
    assert sorted(mem.em.ids.tolist()) == [1, 2] and mem.em.consistency_errors() == []


@pytest.mark.parametrize("label", ["A", "B"])
def test_an_unlabelled_semantic_bmu_is_no_label_mismatch(label: str) -> None:
    """A familiar input whose semantic BMU has no label yet: the BMU just takes the label (no
    insertion, whatever the label's index, under the default ``label_insertion="always"``)."""
    mem = _mem()
    assert mem.config["label_insertion"] == "always"
    mem.step(X0)
    mem.step(X1)                                   # two unlabelled neurons per layer
    r = mem.step(np.array([0.1]), label=label)
    assert not r.sm_inserted and r.sm_bmu == 0 and mem.sm.n == 2
    votes = mem.sm.extra("votes")[mem.sm.row_of(0)]
    assert votes[("A", "B").index(label)] > 0 and votes.sum() == votes[("A", "B").index(label)]
    # now labelled: the other label is a mismatch and inserts
    other = "B" if label == "A" else "A"
    assert mem.step(np.array([0.1]), label=other).sm_inserted
