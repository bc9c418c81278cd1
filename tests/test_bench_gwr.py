"""bench gwr: threshold mapping, label thinning and one single-layer row (needs scikit-learn)."""

from __future__ import annotations

import math

import pytest

from dmarm_gym.bench import gwr
from dmarm_gym.memory.dmarm import matched_a_T

pytest.importorskip("sklearn")


def test_threshold_maps_are_inverse() -> None:
    for a in (0.35, 0.85, 0.999):
        assert math.isclose(matched_a_T(gwr.soarin_a_T(a, 64), 64), a, rel_tol=1e-12)


def test_few_labels_keeps_that_many_per_class() -> None:
    y = ["a"] * 10 + ["b"] * 3
    kept = gwr.few_labels(y, 5, seed=1)
    assert sum(v == "a" for v in kept) == 5 and sum(v == "b" for v in kept) == 3
    assert all(v is None or v == t for v, t in zip(kept, y, strict=True))


def test_iris_row_of_the_faithful_layer() -> None:
    data = gwr.load("iris")
    assert data[0].shape == (100, 4) and len(data[3]) == 50
    r = gwr.run_layer("gamma-gwr", 0.85, data, 1, gwr.few_labels(data[1], 5))
    assert 5 <= r["final"] <= r["neurons"] <= 100
    assert len(r["atqe"]) == 1 and r["qe"] > 0
    assert r["label_acc"] >= r["label_acc_bmu"] and r["label_acc"] > 0.6  # 3 classes: chance 1/3


def test_curve_point_interpolates_gamma_gwr_at_soarins_neurons_and_tqe() -> None:
    res = {"g": {"episodic": [50, 100], "tqe": [500, 600, 400]},   # (100, 1000) over the last 2
           "g2": {"episodic": [90, 200], "tqe": [9, 500, 300]},    # (200, 800)
           "s": {"episodic": [80, 150], "tqe": [0, 450, 400]}}     # (150, 850): 50 below the line
    p = gwr.curve_point(res, "s", ("g", "g2"), late=2)
    assert p["curve"] == [(100, 1000), (200, 800)] and p["soarin"] == (150, 850)
    assert p["tqe_gwr_at_n"] == pytest.approx(900.0) and p["n_gwr_at_tqe"] == pytest.approx(175.0)
    assert p["below_curve"] and p["tqe_vs_curve"] == pytest.approx(850 / 900 - 1)
    assert p["neurons_vs_default"] == pytest.approx(0.5) and p["tqe_last_vs_default"] == 0.0
    assert not p["n_extrapolated"] and not p["tqe_extrapolated"]
    res["s"]["tqe"] = [0, 600, 400]                                # (150, 1000): above the line
    assert not gwr.curve_point(res, "s", ("g", "g2"), late=2)["below_curve"]


def test_mean_ci_is_the_t_interval_over_seeds() -> None:
    assert gwr.mean_ci([0.5]) == (0.5, 0.0)
    m, h = gwr.mean_ci([1.0, 2.0, 3.0])
    assert m == 2.0 and h == pytest.approx(4.303 * 1.0 / math.sqrt(3))


def test_study_summary_pairs_each_readout_with_the_single_layer_of_the_same_seed() -> None:
    rows = [{"data": "iris", "a_T": 0.85, "epochs": 1, "seed": s, "model": "gamma-gwr", "label_acc": b}
            for s, b in ((0, 0.8), (1, 0.6))]
    rows += [{"data": "iris", "a_T": 0.85, "epochs": 1, "seed": s, "model": "dmarm-soarin", "label_acc": a,
              "readouts": {"x k1": a}} for s, a in ((1, 0.7), (0, 0.8))]
    s = next(r for r in gwr.study_summary(rows) if r["readout"] == "x k1")
    assert s["seeds"] == 2 and s["acc"][0] == pytest.approx(0.75)
    assert s["diff"][0] == pytest.approx(0.05) and s["worst"] == pytest.approx(0.0)


def test_cli_names_a_missing_input_file(capsys, tmp_path) -> None:
    with pytest.raises(SystemExit) as e:
        gwr.main(["--from", str(tmp_path / "none.jsonl")])
    assert e.value.code == 2 and "--from" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        gwr.main(["--curve", "route", "--seeds", "0", "--logs", str(tmp_path / "r{seed}.log")])
    assert e.value.code == 2 and "r0.log" in capsys.readouterr().err


def test_cli_score_names_a_bad_readout(capsys) -> None:
    for bad in ("magic", "working-weight:0", "nearest:x"):
        with pytest.raises(SystemExit) as e:
            gwr.main(["--readouts", "--score", bad])
        assert e.value.code == 2 and "--score" in capsys.readouterr().err


def test_readout_scores_scores_only_the_readouts_asked_for() -> None:
    from dmarm_gym.memory import DMARM

    data = gwr.load("iris")
    labels = gwr.few_labels(data[1], 5)
    mem = DMARM(4, labels=("0", "1", "2"), seed=0)
    for x, lab in zip(data[0], labels, strict=True):
        mem.step(x, label=lab)
    mem.config["readout"] = "nearest"
    acc, scores, _ = gwr.readout_scores(mem, data[2], data[3], (("working-weight", 1), ("episodic-knn", 3)))
    assert sorted(scores) == ["episodic-knn k3", "working-weight k1"]
    assert mem.config["readout"] == "nearest" and mem.config["belief_k"] == 1  # restored
    assert acc == pytest.approx(mem.score(data[2], data[3]))
    mem.config["readout"] = "working-weight"
    assert scores["working-weight k1"] == pytest.approx(mem.score(data[2], data[3]))


def test_label_propagation_along_edges_reads_the_graph_not_the_distance() -> None:
    import numpy as np

    from dmarm_gym.memory import SOARIN, LayerParams

    layer = SOARIN(2, LayerParams(K=0))
    ids = [layer.add_neuron(np.array([[float(i), 0.0]])) for i in range(5)]
    for a, b in ((0, 1), (1, 2), (2, 3)):  # a chain 0-1-2-3, neuron 4 isolated
        layer.add_edge(ids[a], ids[b])
    nv = np.zeros((5, 2))
    nv[0], nv[3] = [1.0, 0.0], [0.0, 1.0]
    labelled = nv.sum(1) > 0
    H = gwr._harmonic(layer, nv, labelled)
    np.testing.assert_allclose(H[1], [2 / 3, 1 / 3], atol=1e-9)  # harmonic on a chain: linear
    np.testing.assert_allclose(H[2], [1 / 3, 2 / 3], atol=1e-9)
    np.testing.assert_allclose(H[[0, 3]], nv[[0, 3]])  # labelled neurons keep their counts
    assert H[4].sum() == 0  # not connected: nothing reaches it
    np.testing.assert_allclose(gwr._hop_nearest(layer, 1, nv, labelled), [1.0, 0.0])
    np.testing.assert_allclose(gwr._hop_nearest(layer, 2, nv, labelled), [0.0, 1.0])
    assert gwr._hop_nearest(layer, 4, nv, labelled) is None
