"""`dmarm map --log` and `dmarm localize` on small logs the test writes itself."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from dmarm_gym.cli import main
from dmarm_gym.logs import LaserLog, write_carmen
from dmarm_gym.world import World


@pytest.fixture(scope="module")
def loop_log(tmp_path_factory) -> tuple[str, LaserLog]:
    """Two laps of a small loop in the office: the second lap revisits the first."""
    w = World(seed=5, config={"people": {"enabled": False}})
    T, R, P, Od = [], [], [], []
    for i in range(100):
        w.step(0.4, 0.5 if (i // 15) % 2 else -0.5)
        if i % 2 == 0:
            T.append(w.time)
            R.append(w.scan())
            P.append(w.pose)
            Od.append(w.odometry)
    half = len(T)
    log = LaserLog(np.r_[T, np.array(T) + 100.0], np.vstack([R, R]), w.laser.angles, w.laser.max_range,
                   np.vstack([P, P]), np.vstack([Od, Od]), source="loop")
    assert len(log) == 2 * half
    p = tmp_path_factory.mktemp("logs") / "loop.log.gz"
    write_carmen(log, p)
    return str(p), log


@pytest.fixture(scope="module")
def built_map(loop_log, tmp_path_factory):
    out = tmp_path_factory.mktemp("map")
    assert main(["map", "--log", loop_log[0], "--fraction", "0.5", "--out", str(out), "--quiet"]) == 0
    return out


def test_map_and_localize_a_log(loop_log, built_map, tmp_path, capsys) -> None:
    path, log = loop_log
    out = built_map
    for f in ("map.npz", "features.json", "reference.npz", "summary.json"):
        assert (out / f).exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["learned_scans"] == len(log) // 2 and summary["neurons"]["episodic"] > 1
    csv_path = tmp_path / "est.csv"
    assert main(["localize", "--map", str(out / "map.npz"), "--log", path, "--skip-fraction", "0.5",
                 "--reference", "--json", "--out", str(csv_path)]) == 0
    res = json.loads(capsys.readouterr().out)
    n = len(log) - len(log) // 2
    assert res["scans"] == n and res["revisits"] == n   # the second lap repeats the first exactly
    # the second lap's scans are the first lap's: the 1-NN reference is exact, and the map
    # (which learned those scans with their poses) localizes most of them within 1 m
    assert res["reference_1nn"]["on_revisits"]["loc_0.5"] == 1.0
    assert res["on_revisits"]["loc_1"] >= 0.5
    assert set(res["overall"]) == {"loc_0.5", "loc_1", "loc_2"}
    rows = list(csv.reader(csv_path.open()))
    assert rows[0] == ["time", "x", "y", "confidence"] and len(rows) == n + 1
    t0 = float(rows[1][0])
    assert t0 == pytest.approx(log.times[len(log) // 2])
    assert all(0.0 <= float(r[3]) <= 1.0 for r in rows[1:])
    # table output, BMU method, odometry motion model
    assert main(["localize", "--map", str(out / "map.npz"), "--log", path, "--method", "bmu"]) == 0
    assert "DM-ARM on revisits" in capsys.readouterr().out
    assert main(["localize", "--map", str(out / "map.npz"), "--log", path, "--odometry", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["odometry"] is True


def test_localize_a_log_with_the_particle_filter(loop_log, built_map, capsys) -> None:
    """``--method particles --start-known``: tracks the log from its first pose on the
    log's odometry; the particle filter refuses to run without odometry."""
    from dmarm_gym.experiments import logs as L
    from dmarm_gym.memory import DMARM

    path, log = loop_log
    m = str(built_map / "map.npz")
    assert main(["localize", "--map", m, "--log", path, "--method", "particles", "--start-known", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["start_known"] is True and res["odometry"] is True
    assert res["on_revisits"]["loc_1"] >= 0.8
    mem = DMARM.load(m)
    X = L.load_features(m, log).batch(log.ranges[:5])
    with pytest.raises(ValueError, match="odometry"):
        L.localize(mem, X, "particles")
    with pytest.raises(ValueError, match="method"):
        L.localize(mem, X, "kalman")


def test_the_default_is_the_particle_filter_from_the_last_mapped_pose(loop_log, built_map, capsys) -> None:
    """``dmarm localize`` after a map of the skipped part: particles on the log's odometry with
    the map's localizer.json (motion noise fitted on the mapped scans), from the last mapped
    pose; ``--odometry-noise`` replaces the odometry, which the map's fit then sees."""
    from dmarm_gym.experiments import logs as L

    path, log = loop_log
    m = str(built_map / "map.npz")
    from dmarm_gym.memory.localize import motion_noise

    saved = json.loads((built_map / L.LOCALIZER_FILE).read_text())
    from dmarm_gym.memory import DMARM

    em = DMARM.load(m).config["episodic"]            # a log map keeps every place it learned
    assert em["probation_idle"] is None and em["max_idle"] is None and em["max_neurons"] >= 50_000
    h = len(log) // 2
    assert saved["estimate"] == "particles"             # fitted on the mapped half's odometry
    assert saved["trans_noise"] == pytest.approx(motion_noise(log.poses[:h], log.odometry[:h])["trans_noise"], abs=1e-5)
    assert main(["localize", "--map", m, "--log", path, "--skip-fraction", "0.5", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["method"] == "particles" and res["start_known"] is True and res["odometry"] is True
    assert res["on_revisits"]["loc_0.5"] >= 0.9
    assert main(["localize", "--map", m, "--log", path, "--skip-fraction", "0.5", "--global-start", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["start_known"] is False
    assert main(["localize", "--map", m, "--log", path, "--start-known", "--global-start"]) == 2
    assert "exclude each other" in capsys.readouterr().err
    Q = L.perturb_odometry(log.poses, 0.05, seed=0)
    assert Q.shape == log.poses.shape and np.allclose(Q[0], log.poses[0])
    assert 0.01 < np.abs(Q - log.poses)[:, :2].max() < 5.0
    np.testing.assert_array_equal(Q, L.perturb_odometry(log.poses, 0.05, seed=0))
    fitted = L.localizer_options(log.poses, Q)
    assert fitted["trans_noise"] > 0.02                          # the fit sees the noise
    assert L.localizer_options(log.poses, log.poses)["trans_noise"] == 0.01   # exact: the floor


def test_on_its_own_log_localize_skips_the_learned_scans_by_default(loop_log, built_map, capsys) -> None:
    path, log = loop_log
    m = str(built_map / "map.npz")
    assert main(["localize", "--map", m, "--log", path, "--reference", "--json"]) == 0
    out = capsys.readouterr()
    assert f"learned the first {len(log) // 2} of this log's {len(log)} scans" in out.err
    assert main(["localize", "--map", m, "--log", path, "--reference", "--json", "--skip-fraction", "0.5"]) == 0
    explicit = json.loads(capsys.readouterr().out)
    assert json.loads(out.out) == explicit and explicit["scans"] == len(log) - len(log) // 2
    assert main(["localize", "--map", m, "--log", path, "--json", "--skip-fraction", "0"]) == 0
    assert json.loads(capsys.readouterr().out)["scans"] == len(log)
    far = log.subset(slice(None))
    far.poses[:, 0] += 1000.0                    # nowhere near the map: no revisits
    p = built_map.parent / "far.log"
    write_carmen(far, p)
    assert main(["localize", "--map", m, "--log", str(p), "--json"]) == 0
    res = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"non-JSON {c}"))
    assert res["revisits"] == 0 and res["on_revisits"]["loc_1"] is None


def test_a_biased_odometry_is_calibrated_on_the_mapped_half(loop_log, tmp_path, capsys) -> None:
    """Odometry 8 % long with 0.03 rad/m of drift: `dmarm map --log` fits it on the mapped half
    (localizer.json) and `dmarm localize` corrects the log's odometry with it."""
    from dmarm_gym.experiments import logs as L

    _, log = loop_log
    bad = log.subset(slice(None))
    bad.odometry = L.correct_odometry(log.odometry, {"scale": 1.08, "turn_scale": 1.08, "drift": 0.03})
    p = tmp_path / "biased.log"
    write_carmen(bad, p)
    out = tmp_path / "bm"
    assert main(["map", "--log", str(p), "--fraction", "0.5", "--out", str(out), "--quiet"]) == 0
    saved = json.loads((out / L.LOCALIZER_FILE).read_text())
    assert saved[L.BIAS_KEY]["scale"] == pytest.approx(1 / 1.08, abs=0.01)
    assert main(["localize", "--map", str(out / "map.npz"), "--log", str(p), "--json"]) == 0
    fixed = json.loads(capsys.readouterr().out)["on_revisits"]["loc_0.5"]
    del saved[L.BIAS_KEY]
    (out / L.LOCALIZER_FILE).write_text(json.dumps(saved))
    assert main(["localize", "--map", str(out / "map.npz"), "--log", str(p), "--json"]) == 0
    assert fixed > json.loads(capsys.readouterr().out)["on_revisits"]["loc_0.5"]


def test_nan_ranges_are_no_return_with_a_note_or_refused(loop_log, built_map, tmp_path, capsys) -> None:
    """NaN readings (ROS's invalid-reading convention) are read as no return by default, with a
    note naming the first line; ``--nan error`` refuses the log in one line, exit 2."""
    from dmarm_gym.logs import read_log

    path, log = loop_log
    bad = log.subset(slice(None))
    bad.ranges[len(log) - 3, 5:9] = np.nan
    p = tmp_path / "nan.log"
    write_carmen(bad, p)
    line = 2 + 2 * (len(log) - 3) + 2            # two header lines, ODOM + ROBOTLASER1 per scan
    m = str(built_map / "map.npz")
    assert main(["localize", "--map", m, "--log", str(p), "--skip-fraction", "0.5", "--json"]) == 0
    out = capsys.readouterr()
    assert f"nan.log:{line}: ROBOTLASER1 has NaN ranges" in out.err and "no return" in out.err
    clean = log.subset(slice(None))
    clean.ranges[len(log) - 3, 5:9] = np.inf
    q = tmp_path / "inf.log"
    write_carmen(clean, q)
    assert main(["localize", "--map", m, "--log", str(q), "--skip-fraction", "0.5", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["on_revisits"] == json.loads(out.out)["on_revisits"]
    assert np.isinf(read_log(p, nan="max").ranges[len(log) - 3, 5])
    assert main(["localize", "--map", m, "--log", str(p), "--nan", "error"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"dmarm: error: nan.log:{line}: ROBOTLASER1 has NaN ranges") and "\n" not in err


def test_zero_readings_of_a_log_are_no_return() -> None:
    """Lasers that write 0 (or error codes under 2 cm) for no return: log features read them as
    the max range does."""
    from dmarm_gym.experiments import logs as L

    R = np.array([[1.0, 2.0, 30.0, 3.0, 0.5, 4.0], [1.0, 2.0, 0.0, 3.0, 0.5, 0.004]])
    log = LaserLog([0.0, 1.0], R, np.linspace(-1.0, 1.0, 6), 30.0, np.zeros((2, 3)))
    X = L.make_features(log).batch(R)
    np.testing.assert_allclose(X[1], L.make_features(log).batch(np.array([[1.0, 2.0, 30.0, 3.0, 0.5, 30.0]]))[0])
    assert not np.allclose(X[0], X[1])
    np.testing.assert_allclose(L.make_features(log, {"min_range": 0.0}).clean(R)[1, 2], 0.0)


@pytest.mark.parametrize("argv, match", [
    (["localize", "--map", "MAP", "--log", "nope.log"], "does not exist"),
    (["localize", "--map", "MAP", "--log", "LOG", "--skip-fraction", "1.5"], "--skip-fraction"),
    (["localize", "--map", "MAP", "--log", "LOG", "--scan-topic", "/scan"], "ROS bags only"),
    (["localize", "--map", "MAP"], "--log is required"),
    (["map", "--log", "LOG", "--fraction", "0", "--out", "OUT"], "--fraction"),
    (["map", "--log", "LOG", "--features", "bogus", "--out", "OUT"], "kind"),
])
def test_user_errors_exit_2_with_one_line(loop_log, built_map, tmp_path, capsys, argv, match) -> None:
    path, _ = loop_log
    out = built_map if any(a == "MAP" for a in argv) else tmp_path / "m"
    argv = [{"MAP": str(out / "map.npz"), "LOG": path, "OUT": str(out),
             "nope.log": str(tmp_path / "nope.log")}.get(a, a) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("dmarm: error:") and match in err and "\n" not in err


def test_map_from_a_bag(loop_log, tmp_path, capsys) -> None:
    pytest.importorskip("rosbags")
    from dmarm_gym.logs.bags import write_bag

    _, log = loop_log
    bag = tmp_path / "loop2"
    write_bag(log.subset(slice(0, 40)), bag, ros=2)
    out = tmp_path / "bm"
    assert main(["map", "--log", str(bag), "--scan-topic", "/scan", "--pose-topic", "/odom",
                 "--out", str(out), "--quiet"]) == 0
    assert main(["map", "--log", str(bag), "--scan-topic", "/nope", "--out", str(out), "--quiet"]) == 2
    assert "scan topic '/nope' not in the bag" in capsys.readouterr().err
    assert math.isfinite(json.loads((out / "summary.json").read_text())["max_range"])
