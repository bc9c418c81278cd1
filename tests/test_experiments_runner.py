"""The experiments' runner on a synthetic stream (no world): feeding, metrics, digests, plots."""

from __future__ import annotations

import numpy as np
import pytest

from dmarm_gym.experiments import plots, runner
from dmarm_gym.memory.streams import PLACES, route_arrays


def _stream(n_traverses: int = 2, seed: int = 0, label_rate: float = 0.05) -> runner.Stream:
    X, labs, P, T = route_arrays(n_traverses, 16, seed, step_m=0.1)
    rng = np.random.default_rng(seed)
    labels = [lab if rng.random() < label_rate else None for lab in labs]
    info = [{"sim_time": float(np.sum(T == t)) / 10, "collisions": t, "completed": True} for t in range(n_traverses)]
    return runner.Stream("synthetic", seed, X, P, list(labs), labels, T, info)


def test_feed_metrics_per_traverse_are_consistent() -> None:
    s = _stream(2)
    mem = runner.make_memory(PLACES, 16, "soarin", 0)
    res = runner.feed(s, mem)
    assert [m.traverse for m in res.metrics] == [0, 1]
    for m, sl in zip(res.metrics, s.traverse_slices(), strict=True):
        assert m.steps == sl.stop - sl.start
        assert m.labelled == sum(lab is not None for lab in s.labels[sl])
        assert m.collisions == s.info[m.traverse]["collisions"]
        assert np.isfinite(m.tqe) and m.tqe > 0
        assert m.mqe == pytest.approx(m.tqe / m.steps)
        rates = [m.localization[r] for r in runner.RADII]
        assert all(0.0 <= a <= 1.0 for a in rates)
        assert rates == sorted(rates)  # a larger radius can only localise more steps
        assert 0.0 <= m.place_accuracy <= 1.0
        assert m.replayed > 0
    assert res.metrics[-1].episodic_after_replay == mem.n_neurons["episodic"] > 0


def test_without_replay_counts_are_the_memory_counts() -> None:
    mem = runner.make_memory(PLACES, 16, "soarin", 0)
    m = runner.feed(_stream(1), mem, replay=False).metrics[-1]
    assert m.replayed == 0
    n = mem.n_neurons
    assert (m.neurons_working, m.neurons_episodic, m.neurons_semantic) == (n["working"], n["episodic"], n["semantic"])
    assert m.episodic_after_replay == n["episodic"]


def test_feed_localization_matches_memory_metrics_function() -> None:
    from dmarm_gym.memory.metrics import localization_rate

    s = _stream(1)
    mem = runner.make_memory(PLACES, 16, "soarin", 0)
    runner.feed(s, mem)  # learn, then evaluate frozen and compare with the memory's metric
    est = [mem.step(x, pose=None, learn=False).location for x in s.features]
    mem.reset_context()
    m = runner.feed(s, mem, learn=False).metrics[0]
    for r in runner.RADII:
        assert m.localization[r] == pytest.approx(localization_rate(est, s.poses, r))


def test_learning_off_changes_nothing_and_replay_is_skipped() -> None:
    s = _stream(1)
    mem = runner.make_memory(PLACES, 16, "soarin", 0)
    runner.feed(s, mem)
    before = mem.n_neurons
    res = runner.feed(s, mem, learn=False)
    assert mem.n_neurons == before
    m = res.metrics[0]
    assert m.replayed == 0 and m.inserted_episodic == 0
    assert m.localization_recognised == m.localization  # frozen: no step is an insertion


def test_both_variants_see_the_identical_stream_and_digest_tracks_content() -> None:
    s = _stream(1)
    d = {v: runner.feed(s, runner.make_memory(PLACES, 16, v, 0)).digest for v in ("soarin", "gamma-gwr")}
    assert d["soarin"] == d["gamma-gwr"] == s.digest()
    s.labels[5] = "corridor" if s.labels[5] is None else None
    assert s.digest() != d["soarin"]


def test_feed_is_deterministic_under_a_seed() -> None:
    rows = [[m.row() for m in runner.feed(_stream(2), runner.make_memory(PLACES, 16, "soarin", 3)).metrics]
            for _ in range(2)]
    assert rows[0] == rows[1]


def test_use_labels_false_sends_no_label() -> None:
    s = _stream(1, label_rate=0.5)
    m = runner.feed(s, runner.make_memory(PLACES, 16, "soarin", 0), use_labels=False).metrics[0]
    assert m.labelled == 0
    assert m.place_accuracy == 0.0  # never told a label: it cannot name a place


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"traverses": 0}, ValueError, "traverses"),
        ({"traverses": 1.5}, TypeError, "traverses"),
        ({"label_rate": 1.5}, ValueError, "label_rate"),
        ({"label_rate": float("nan")}, ValueError, "label_rate"),
        ({"replay_sweeps": 0}, ValueError, "replay_sweeps"),
        ({"max_steps": 0}, ValueError, "max_steps"),
    ],
)
def test_explore_rejects_bad_parameters(kwargs: dict, exc: type, match: str) -> None:
    args = {"traverses": 1, **kwargs}
    with pytest.raises(exc, match=match):
        runner.explore("office", **args)


def test_make_memory_and_feed_reject_bad_input() -> None:
    with pytest.raises(ValueError, match="variant"):
        runner.make_memory(PLACES, 16, "som")
    with pytest.raises(TypeError, match="stream"):
        runner.feed([1, 2, 3], runner.make_memory(PLACES, 16))


def test_semantic_map_picture_is_not_blank(tmp_path) -> None:
    import matplotlib.image as mpimg

    from dmarm_gym.world import Floor

    s = _stream(1)
    mem = runner.make_memory(PLACES, 16, "soarin", 0)
    runner.feed(s, mem)
    path = tmp_path / "map.png"
    counts = plots.save_semantic_map(path, Floor.load("office"), mem.to_networkx(), PLACES, "t")
    assert sum(counts.values()) == sum(1 for _, d in mem.to_networkx().nodes(data=True) if d["pos"] is not None)
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img[..., :3].std() > 0.05


def test_nearest_neighbour_reference() -> None:
    s = _stream(1)
    same = runner.nearest_neighbour_reference(s, s)
    assert all(same[f"loc_{r:g}"] == 1.0 for r in runner.RADII) and same["place_accuracy"] == 1.0
    other = _stream(1, seed=1)  # another traverse: features differ, so some lookups miss
    ref = runner.nearest_neighbour_reference(s, other)
    rates = [ref[f"loc_{r:g}"] for r in runner.RADII]
    assert rates == sorted(rates) and rates[0] < 1.0
    with pytest.raises(ValueError, match="dims"):
        bad = runner.Stream("x", 0, s.features[:, :8], s.poses, s.regions, s.labels, s.traverse, s.info)
        runner.nearest_neighbour_reference(s, bad)


def test_localization_by_region_covers_the_regions_and_averages_to_the_total() -> None:
    s = _stream(1)
    mem = runner.make_memory(PLACES, 16, "soarin", 0)
    m = runner.feed(s, mem).metrics[0]
    assert set(m.localization_by_region) == set(PLACES)
    n = {g: s.regions.count(g) for g in PLACES}
    weighted = sum(m.localization_by_region[g] * n[g] for g in PLACES) / sum(n.values())
    assert weighted == pytest.approx(m.localization[0.5])  # every synthetic step lies in a region
    assert "localization_by_region" not in m.row()
