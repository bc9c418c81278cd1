"""Soak benchmark smoke test: the chunk rows, the summary checks and the JSON lines file."""

from __future__ import annotations

import json

import pytest

from dmarm_gym.bench import soak
from dmarm_gym.bench.__main__ import main


def test_soak_smoke_rows_summary_and_jsonl(tmp_path) -> None:
    path = tmp_path / "soak.jsonl"
    res = soak.run(steps=300, chunks=3, jsonl=str(path), trim=True)
    rows = res["rows"]
    assert [r["env_steps"] for r in rows] == [20, 40, 60]
    for r in rows:
        assert set(r["neurons"]) == {"working", "episodic", "semantic"}
        assert r["neurons"]["working"] > 0 and r["ms_per_env_step"] > 0 and r["rss_mb"] > 0
        assert r["longest_step_ms"] >= r["ms_per_env_step"]
        assert r["nan"] == 0
        assert r["replay_cpu_s_max"] >= 0.0 and r["rss_trimmed_mb"] > 0 and r["ref_cpu_ms"] > 0
        if soak.malloc_stats() is not None:  # glibc
            assert r["malloc_in_use_mb"] > 0 and r["malloc_free_mb"] >= 0
    assert rows[-1]["neurons"]["episodic"] >= rows[0]["neurons"]["episodic"]
    s = res["summary"]
    assert {"step_ratio", "replay_cpu_max_1s", "replay_wall_max_1s", "rss_growth_50mb", "no_nan"} <= set(s["checks"])
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    assert [x["kind"] for x in lines] == ["start"] + ["chunk"] * 3 + ["summary"]
    assert lines[0]["settings"] == res["settings"]
    part = soak.summarize_jsonl(str(path))  # what a cut-off run's chunk lines give
    assert part["chunks"] == 3 and part["neurons_end"] == rows[-1]["neurons"]
    assert part["replays"] == s["replays"] and part["replay_cpu_s_max"] == pytest.approx(s["replay_cpu_s_max"])
    assert part["checks"]["no_nan"] and part["rss_end_mb"] == rows[-1]["rss_mb"]
    assert lines[-1]["neurons_end"] == rows[-1]["neurons"]
    assert "control st" in soak.table(res) and "rep CPU" in soak.table(res)
    assert s["replays_over_1s_wall"] <= s["replays"] and s["replays_over_1s_cpu"] <= s["replays"]
    assert len(res["replay_sequences_per_dock"]) == len(res["replay_cpu_s_per_dock"]) == s["replays"]
    assert res["per_traverse"] == [t for r in rows for t in r["per_traverse"]]
    assert len(res["per_traverse"]) == rows[-1]["traverses"]


def test_window_difference_interval() -> None:
    same = [(90, 100, 50, 100)] * 5
    d = soak.window_difference(same, same, 2)
    assert d == {"diff": 0.0, "ci_lo": 0.0, "ci_hi": 0.0}
    noisy = [(90, 100, 40 + 5 * k, 100) for k in range(5)]  # localization 0.40-0.60, mean 0.50
    d = soak.window_difference(noisy, same, 2, seed=1)
    assert d["diff"] == pytest.approx(0.0) and d["ci_lo"] < 0.0 < d["ci_hi"]
    worse = [(90, 100, 30, 100)] * 5
    d = soak.window_difference(worse, noisy, 2, seed=1)
    assert d["diff"] == pytest.approx(-0.2) and d["ci_hi"] < 0.0
    assert soak.window_difference(worse, noisy, 0)["diff"] == pytest.approx(0.0)
    assert soak.window_difference([], same, 2) is None


def test_soak_cli_rejects_bad_arguments(capsys) -> None:
    with pytest.raises(SystemExit) as e:
        main(["soak", "--steps", "0"])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["memory", "--steps", "10"])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["memory", "--trim"])
    assert e.value.code == 2
    assert "soak" in capsys.readouterr().err


def test_episodic_trend() -> None:
    flat = [800 + (37 * k) % 41 - 20 for k in range(40)]  # fluctuates, no trend
    t = soak.episodic_trend(flat)
    assert abs(t["per5"]) < 0.02 and t["ci_lo"] < 0.0 < t["ci_hi"] and t["traverses"] == 20
    growing = [500 + 10 * k for k in range(40)]  # +50 per five traverses; second half's mean 795
    assert soak.episodic_trend(growing)["per5"] == pytest.approx(50 / 795)
    assert soak.episodic_trend([1, 2, 3]) is None


def _chunk(k: int, cpu_ms: float, ref_ms: float | None) -> dict:
    row = {"kind": "chunk", "chunk": k, "control_steps": 5000 * (k + 1), "env_steps": 1000 * (k + 1),
           "traverses": k + 1, "neurons": {"working": 10, "episodic": 5, "semantic": 2},
           "ms_per_env_step": 4 * cpu_ms, "cpu_ms_per_env_step": cpu_ms, "replays": 1,
           "replay_cpu_s_max": 0.1, "replay_cpu_s_total": 0.1, "replay_s_max": 0.2, "rss_mb": 100.0,
           "nan": 0, "loadavg": 1.0, "per_traverse": []}
    if ref_ms is not None:
        row["ref_cpu_ms"] = ref_ms
    return row


def test_yardstick_ratio_removes_a_load_that_slows_step_and_yardstick_alike(tmp_path) -> None:
    # ten chunks; from chunk 5 on the machine is loaded: both the env step's CPU time and the
    # yardstick's double, so the raw CPU ratio is 2 and the ratio in yardstick units is 1
    path = tmp_path / "s.jsonl"
    rows = [_chunk(k, 3.0 if k < 5 else 6.0, 20.0 if k < 5 else 40.0) for k in range(10)]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    s = soak.summarize_jsonl(str(path))
    assert s["cpu_step_ratio"] == pytest.approx(2.0)
    assert s["cpu_ref_10_20"] == pytest.approx(3.0 / 20.0) and s["cpu_ref_step_ratio"] == pytest.approx(1.0)
    assert not s["checks"]["cpu_step_ratio"] and s["checks"]["cpu_ref_step_ratio"]
    # a step that really got slower (2.4x) at an unchanged yardstick fails both checks
    rows = [_chunk(k, 3.0 if k < 5 else 7.2, 20.0) for k in range(10)]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    s = soak.summarize_jsonl(str(path))
    assert s["cpu_ref_step_ratio"] == pytest.approx(2.4) and not s["checks"]["cpu_ref_step_ratio"]
    # runs recorded before the yardstick: no ratio, no check
    rows = [_chunk(k, 3.0, None) for k in range(10)]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    s = soak.summarize_jsonl(str(path))
    assert s["cpu_ref_step_ratio"] is None and "cpu_ref_step_ratio" not in s["checks"]
