"""Evaluation statistics on known data: the paired t interval against scipy, the summary row,
and run_episode's bookkeeping on a scripted fake env (no simulator)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from scipy import stats

from dmarm_gym.agents.base import Policy
from dmarm_gym.training import evaluate as ev
from dmarm_gym.training.evaluate import (
    Episode,
    format_comparison,
    paired_comparison,
    run_episode,
    summarise,
)


def _ep(policy: str, seed: int, success: bool = True, time_s: float = 10.0, person: int = 0,
        furniture: int = 0, fault_person: int = 0, modes: tuple[int, int, int] = (1, 1, 1),
        ret: float = 0.0) -> Episode:
    return Episode(policy, seed, success, time_s, person, furniture, 0, fault_person, 0, 0, 5.0,
                   list(modes), sum(modes), ret)


def _pair_data() -> list[Episode]:
    # person contacts: policy 3, 1, 4, 1, 5; baseline 1, 1, 1, 2, 0 -> d = 2, 0, 3, -1, 5
    mine = [3, 1, 4, 1, 5]
    base = [1, 1, 1, 2, 0]
    # times: both succeed on seeds 0, 2, 4 only (policy fails seed 1, baseline fails seed 3)
    t_mine = [10.0, 99.0, 13.0, 11.0, 20.0]
    t_base = [12.0, 12.0, 12.0, 99.0, 14.0]
    ok_mine = [True, False, True, True, True]
    ok_base = [True, True, True, False, True]
    eps = [_ep("p", s, ok_mine[s], t_mine[s], mine[s], fault_person=mine[s] - 1 if mine[s] else 0)
           for s in range(5)]
    eps += [_ep("b", s, ok_base[s], t_base[s], base[s], fault_person=0) for s in range(5)]
    eps.append(_ep("p", 7, True, 1.0, 100))   # an unpaired seed: ignored
    return eps


@pytest.mark.parametrize("confidence", [0.95, 0.8, 0.99])
def test_paired_interval_equals_scipy_t_interval(confidence: float) -> None:
    out = paired_comparison(_pair_data(), "p", "b", confidence=confidence)
    d = np.array([2.0, 0.0, 3.0, -1.0, 5.0])
    lo, hi = stats.t.interval(confidence, df=4, loc=d.mean(), scale=stats.sem(d))
    c = out["collisions_person"]
    assert c["n"] == 5
    assert c["mean"] == pytest.approx(1.8)
    assert (c["low"], c["high"]) == (pytest.approx(lo, rel=1e-12), pytest.approx(hi, rel=1e-12))
    # the half width by hand: t(1 - alpha/2, n - 1) * s / sqrt(n), s = sample std (ddof 1)
    s = math.sqrt(((d - 1.8) ** 2).sum() / 4)
    assert (c["high"] - c["low"]) / 2 == pytest.approx(stats.t.ppf(0.5 + confidence / 2, 4) * s / math.sqrt(5))


def test_paired_time_uses_only_seeds_both_policies_completed() -> None:
    out = paired_comparison(_pair_data(), "p", "b")
    t = out["time_s"]
    d = np.array([10.0 - 12.0, 13.0 - 12.0, 20.0 - 14.0])        # seeds 0, 2, 4
    assert t["n"] == 3 and t["mean"] == pytest.approx(d.mean())
    lo, hi = stats.t.interval(0.95, df=2, loc=d.mean(), scale=stats.sem(d))
    assert (t["low"], t["high"]) == (pytest.approx(lo), pytest.approx(hi))
    s = out["success"]                                           # all five seeds
    assert s["n"] == 5 and s["mean"] == pytest.approx((0 - 1 + 0 + 1 + 0) / 5)
    assert out["fault_person"]["mean"] == pytest.approx(np.mean([2, 0, 3, 0, 4]))
    assert out["collisions_furniture"] == {"mean": 0.0, "low": 0.0, "high": 0.0, "n": 5}


def test_paired_interval_degenerate_cases() -> None:
    one = [_ep("p", 0, person=3), _ep("b", 0, person=1)]
    c = paired_comparison(one, "p", "b")["collisions_person"]
    assert c == {"mean": 2.0, "low": 2.0, "high": 2.0, "n": 1}           # one pair: no spread
    none_ok = [_ep("p", 0, success=False), _ep("b", 0)]
    t = paired_comparison(none_ok, "p", "b")["time_s"]
    assert t["n"] == 0 and all(math.isnan(t[k]) for k in ("mean", "low", "high"))
    with pytest.raises(ValueError, match="no episodes of policy 'x'"):
        paired_comparison(one, "x", "b")
    with pytest.raises(ValueError, match="no episodes of policy 'y'"):
        paired_comparison(one, "p", "y")
    with pytest.raises(ValueError, match="share no episode seed"):
        paired_comparison([_ep("p", 0), _ep("b", 1)], "p", "b")


def test_format_comparison_lists_the_other_policies() -> None:
    from dmarm_gym.training.evaluate import EvalResult

    eps = _pair_data()
    res = EvalResult(rows=[{"policy": "p"}, {"policy": "b"}], episodes=eps, config={})
    text = format_comparison(res, "b")
    lines = text.splitlines()
    assert lines[0].startswith("paired differences vs b") and len(lines) == 3
    assert lines[2].startswith("p ") and "+1.80" in lines[2]


def test_summary_row_by_hand() -> None:
    eps = [_ep("p", 0, True, 10.0, person=1, furniture=2, fault_person=1, modes=(3, 1, 0), ret=2.0),
           _ep("p", 1, True, 14.0, person=0, furniture=0, modes=(0, 1, 3), ret=-1.0),
           _ep("p", 2, False, 30.0, person=5, furniture=1, fault_person=2, modes=(2, 0, 2), ret=-4.0)]
    row = summarise(eps)
    assert row["episodes"] == 3 and row["policy"] == "p"
    assert row["success_rate"] == pytest.approx(2 / 3)
    assert row["time_s"] == 12.0 and row["time_s_std"] == 2.0              # successes only
    assert row["episode_time_s"] == pytest.approx(18.0)
    assert row["collisions_person"] == 2.0 and row["collisions_furniture"] == 1.0
    assert row["collisions_person_std"] == pytest.approx(np.std([1, 0, 5]))
    assert row["fault_person"] == 1.0 and row["fault_wall"] == 0.0
    # mode shares over all decisions: avoid 5, wall 2, fast 5 of 12
    assert (row["share_avoid"], row["share_wall"], row["share_fast"]) == \
        (pytest.approx(5 / 12), pytest.approx(2 / 12), pytest.approx(5 / 12))
    assert row["return"] == -1.0 and row["return_std"] == pytest.approx(np.std([2.0, -1.0, -4.0]))
    assert row["path_length_m"] == 5.0 and row["path_length_m_std"] == 0.0
    zero = summarise([_ep("p", 0, modes=(0, 0, 0))])
    assert zero["share_avoid"] == zero["share_fast"] == 0.0


# ---------------------------------------------------------------- run_episode on a fake env
class _Pose:
    def __init__(self) -> None:
        self.pose = (0.0, 0.0, 0.0)


class _ScriptedEnv:
    """Steps through scripted (pose, info) pairs; rewards 1, 2, 3, ..."""

    def __init__(self, steps: list[tuple[tuple[float, float], dict[str, Any]]]) -> None:
        self.steps = steps
        self.world = _Pose()
        self.actions: list[int] = []
        self.reset_seeds: list[int] = []

    @property
    def unwrapped(self) -> _ScriptedEnv:
        return self

    def reset(self, seed: int | None = None):
        self.reset_seeds.append(seed)
        self.world.pose = (0.0, 0.0, 0.0)
        self.i = 0
        return 0, {}

    def step(self, action: int):
        self.actions.append(action)
        (x, y), info = self.steps[self.i]
        self.i += 1
        self.world.pose = (x, y, 0.0)
        done = self.i == len(self.steps)
        return self.i, float(self.i), done, False, info


class _FakePolicy(Policy):
    """A policy defined by ``mode_for(obs)``, for either Policy interface: ``predict`` returning
    an int (main) or ``act`` under an SB3-style ``predict`` (the agents rework)."""

    def mode_for(self, obs: Any) -> int:
        return 0

    def act(self, obs: Any, deterministic: bool = True) -> int:
        return self.mode_for(obs)

    if not hasattr(Policy, "act"):
        def predict(self, obs: Any, deterministic: bool = True) -> int:
            return self.mode_for(obs)


class _Scripted(_FakePolicy):
    name = "scripted"

    def __init__(self, actions: list[int]) -> None:
        self.actions = actions
        self.seeds: list[int | None] = []

    def reset(self, seed: int | None = None) -> None:
        self.seeds.append(seed)

    def mode_for(self, obs: Any) -> int:
        return self.actions[obs]


def _info(t: float, person: int = 0, wall: int = 0, fault: dict | None = None, **kw) -> dict:
    info = {"time": t, "collisions": {"person": person, "furniture": 0, "wall": wall}, **kw}
    if fault is not None:
        info["at_fault"] = fault
    return info


def test_run_episode_counts_modes_collisions_faults_path_and_return() -> None:
    env = _ScriptedEnv([
        ((3.0, 4.0), _info(0.5, person=1, fault={"person": 0, "furniture": 0, "wall": 0})),
        ((3.0, 4.0), _info(1.0, wall=2, fault={"person": 0, "furniture": 0, "wall": 1})),
        ((6.0, 8.0), _info(1.5, person=2, fault={"person": 1, "furniture": 0, "wall": 0})),
        ((6.0, 9.0), _info(2.0, fault={"person": 0, "furniture": 0, "wall": 0}, docked=True)),
    ])
    policy = _Scripted([2, 0, 2, 1])
    ep = run_episode(env, policy, seed=11)
    assert env.reset_seeds == [11] and policy.seeds == [11]
    assert env.actions == [2, 0, 2, 1]
    assert ep.mode_steps == [1, 1, 2] and ep.decisions == 4          # raw counts, not shares
    assert (ep.collisions_person, ep.collisions_wall, ep.collisions_furniture) == (3, 2, 0)
    assert (ep.fault_person, ep.fault_wall, ep.fault_furniture) == (1, 1, 0)
    assert ep.path_length_m == pytest.approx(5.0 + 5.0 + 1.0)
    assert ep.ret == 1.0 + 2.0 + 3.0 + 4.0
    assert ep.success is True and ep.time_s == 2.0
    assert (ep.policy, ep.seed) == ("scripted", 11)


def test_run_episode_without_at_fault_counts_every_contact_and_prefers_is_success() -> None:
    env = _ScriptedEnv([((1.0, 0.0), _info(0.1, person=2)),
                        ((1.0, 0.0), _info(0.2, person=1, docked=True, is_success=False,
                                           path_length=42.0))])
    ep = run_episode(env, _Scripted([0, 0, 0]), seed=0)
    assert ep.fault_person == ep.collisions_person == 3
    assert ep.success is False                 # is_success wins over docked
    assert ep.path_length_m == 42.0            # the env's own path length wins
    assert ep.mode_steps == [2, 0, 0]


@pytest.mark.parametrize("bad", [3, -1])
def test_run_episode_rejects_a_mode_out_of_range(bad: int) -> None:
    env = _ScriptedEnv([((0.0, 0.0), _info(0.1))])
    with pytest.raises(ValueError, match=rf"returned mode {bad}, not in 0\.\.2"):
        run_episode(env, _Scripted([bad]), seed=0)
    ep = run_episode(_ScriptedEnv([((0.0, 0.0), _info(0.1))]), _Scripted([2]), seed=0, n_modes=3)
    assert ep.mode_steps == [0, 0, 1]


# ---------------------------------------------------------------- evaluate() on a counting env
COUNT_ID = "H17Count-v0"


class _CountEnv(gym.Env):
    """Three steps per episode; person contacts = the action; records its config."""

    configs: list[dict] = []

    def __init__(self, config: dict | None = None) -> None:
        self.config = dict(config or {})
        _CountEnv.configs.append(self.config)
        self.observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
        self.action_space = spaces.Discrete(3)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action: int):
        self.t += 1
        info = {"time": 0.5 * self.t, "collisions": {"person": int(action), "wall": 0, "furniture": 0},
                "docked": self.t == 3}
        return np.zeros(1, np.float32), 1.0, self.t == 3, False, info


if COUNT_ID not in gym.registry:
    gym.register(COUNT_ID, entry_point=_CountEnv)


def test_evaluate_runs_every_policy_on_seeds_seed_to_seed_plus_episodes() -> None:
    _CountEnv.configs.clear()
    res = ev.evaluate(["fixed:avoid", "fixed:fast"], episodes=2, seed=5, env_id=COUNT_ID,
                      env_config={"laser_sectors": 4})
    assert [(e.policy, e.seed) for e in res.episodes] == [
        ("fixed:avoid", 5), ("fixed:avoid", 6), ("fixed:fast", 5), ("fixed:fast", 6)]
    rows = {r["policy"]: r for r in res.rows}
    assert rows["fixed:fast"]["collisions_person"] == 6.0 and rows["fixed:avoid"]["collisions_person"] == 0.0
    assert rows["fixed:fast"]["share_fast"] == 1.0 and rows["fixed:avoid"]["return"] == 3.0
    assert res.config["episodes"] == 2 and res.config["seed"] == 5
    assert res.config["policies"] == ["fixed:avoid", "fixed:fast"] and res.config["map"] is None
    assert len(res.config["source_sha256"]) == 64
    assert all(c == {"laser_sectors": 4} for c in _CountEnv.configs)


def test_a_policys_env_overrides_go_over_the_env_config() -> None:
    class Over(_FakePolicy):
        name = "over"
        env_overrides = {"use_memory_obs": False, "laser_sectors": 2}

    _CountEnv.configs.clear()
    ev.evaluate_policy(Over(), 1, 0, COUNT_ID, {"laser_sectors": 4, "x": 1})
    assert _CountEnv.configs[-1] == {"laser_sectors": 2, "x": 1, "use_memory_obs": False}


def test_a_model_trained_on_another_observation_space_is_refused() -> None:
    class Model:
        observation_space = spaces.Box(0.0, 1.0, (2,), np.float32)

    class Learned(_FakePolicy):
        name = "learned"
        model = Model()

    with pytest.raises(ValueError, match="'learned' was trained on observation space"):
        ev.evaluate([Learned()], episodes=1, env_id=COUNT_ID)
    Learned.model.observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
    assert len(ev.evaluate([Learned()], episodes=1, env_id=COUNT_ID).episodes) == 1


@pytest.mark.parametrize(("kw", "match"), [
    ({"episodes": 0}, "episodes must be an int >= 1"), ({"episodes": True}, "episodes must be"),
    ({"episodes": 1.0}, "episodes must be"), ({"seed": -1}, "seed must be a non-negative int"),
    ({"seed": True}, "seed must be"), ({"seed": 1.0}, "seed must be"),
    ({"workers": 0}, "workers must be an int >= 1"), ({"workers": True}, "workers must be"),
])
def test_evaluate_argument_checks(kw: dict, match: str) -> None:
    args = {"episodes": 1, "seed": 0, "workers": 1, **kw}
    with pytest.raises(ValueError, match=match):
        ev.evaluate(["fixed:avoid"], env_id=COUNT_ID, **args)


def test_evaluate_accepts_the_smallest_valid_arguments() -> None:
    res = ev.evaluate(["fixed:wall"], episodes=1, seed=0, workers=1, env_id=COUNT_ID)
    assert res.rows[0]["episodes"] == 1 and res.rows[0]["share_wall"] == 1.0


def test_format_table_widths_and_number_formats() -> None:
    row = {c: 0 for c in ev.COLUMNS}
    row.update(policy="p", success_rate=0.5, time_s=12.345, **{"return": -3.25})
    lines = ev.format_table([row, {**row, "policy": "longer-name"}]).splitlines()
    assert lines[0].split()[:3] == ["policy", "episodes", "success_rate"]
    assert "coll_person" in lines[0] and "%avoid" in lines[0]
    cells = lines[1].split()
    assert cells[0] == "p" and cells[2] == "0.50" and cells[3] == "12.35" and cells[-1] == "-3.2"
    assert lines[1].startswith("p" + " " * (len("longer-name") - 1) + "  ")
    assert all(len(line) == len(lines[0]) for line in lines)   # right-aligned columns


def test_write_results_with_a_baseline_and_without_plot(tmp_path) -> None:
    import json as _json

    res = ev.evaluate(["fixed:avoid", "fixed:fast"], episodes=2, seed=0, env_id=COUNT_ID)
    both = ev.write_results(res, tmp_path / "rev", plot=False, baseline="fixed:fast")
    assert list(_json.loads(open(both["json"]).read())["paired_vs"]["policies"]) == ["fixed:avoid"]
    paths = ev.write_results(res, tmp_path, plot=False, baseline="fixed:avoid")
    assert set(paths) == {"csv", "json"} and not (tmp_path / "eval.png").exists()
    assert not list(tmp_path.glob("*.tmp"))
    payload = _json.loads((tmp_path / "eval.json").read_text())
    assert payload["paired_vs"]["baseline"] == "fixed:avoid"
    cmp = payload["paired_vs"]["policies"]["fixed:fast"]
    assert list(payload["paired_vs"]["policies"]) == ["fixed:fast"]
    assert cmp["collisions_person"] == {"mean": 6.0, "low": 6.0, "high": 6.0, "n": 2}
    header = (tmp_path / "eval.csv").read_text().splitlines()[0].split(",")
    assert tuple(header[: len(ev.COLUMNS)]) == ev.COLUMNS
    assert header[len(ev.COLUMNS):] == sorted(header[len(ev.COLUMNS):])
    assert "paired_vs" not in _json.loads(
        (tmp_path / "b" / "eval.json").read_text() if ev.write_results(res, tmp_path / "b", plot=False)
        else "{}")


def test_write_results_plots_every_panel(tmp_path) -> None:
    res = ev.evaluate(["fixed:avoid", "fixed:fast"], episodes=1, seed=0, env_id=COUNT_ID)
    paths = ev.write_results(res, tmp_path)
    assert paths["png"] == str(tmp_path / "eval.png")
    assert (tmp_path / "eval.png").read_bytes()[:4] == b"\x89PNG"
    assert not (tmp_path / "eval.tmp.png").exists()


def test_unknown_policy_specs_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown policy"):
        ev.evaluate(["greedy"], episodes=1, env_id=COUNT_ID)
    with pytest.raises(ValueError, match="give at least one policy"):
        ev.evaluate([], episodes=1, env_id=COUNT_ID)
    with pytest.raises(ValueError, match=r"duplicate policy names \['fixed:avoid'\]"):
        ev.evaluate(["fixed:avoid", "fixed:avoid"], episodes=1, env_id=COUNT_ID)


def test_episode_defaults() -> None:
    e = Episode("p", 0, True, 1.0, 0, 0, 0, 0, 0, 0, 0.0)
    assert (e.mode_steps, e.decisions, e.ret) == ([], 0, 0.0)


def test_one_pair_gives_no_numpy_warning() -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = paired_comparison([_ep("p", 0, person=3), _ep("b", 0, person=1)], "p", "b")
    assert c["collisions_person"]["low"] == c["collisions_person"]["high"] == 2.0


def test_format_comparison_skips_only_the_baseline_row() -> None:
    from dmarm_gym.training.evaluate import EvalResult

    eps = _pair_data() + [_ep("q", s, person=2) for s in range(5)]
    res = EvalResult(rows=[{"policy": "b"}, {"policy": "p"}, {"policy": "q"}], episodes=eps, config={})
    lines = format_comparison(res, "b").splitlines()
    assert [ln.split()[0] for ln in lines[2:]] == ["p", "q"]


def test_write_results_creates_missing_folders(tmp_path) -> None:
    res = ev.evaluate(["fixed:avoid"], episodes=1, seed=0, env_id=COUNT_ID)
    paths = ev.write_results(res, tmp_path / "a" / "b", plot=False)
    assert (tmp_path / "a" / "b" / "eval.csv").is_file() and set(paths) == {"csv", "json"}


def test_plot_has_error_bars_except_on_the_success_rate(tmp_path, monkeypatch) -> None:
    import matplotlib.axes

    calls: list = []
    real = matplotlib.axes.Axes.bar

    def bar(self, x, height, *args, **kw):
        bottom = kw.get("bottom")                    # updated in place after the call: copy it
        calls.append((list(height), kw.get("yerr"), None if bottom is None else np.array(bottom)))
        return real(self, x, height, *args, **kw)

    monkeypatch.setattr(matplotlib.axes.Axes, "bar", bar)
    rows = [summarise([_ep("p", 0, True, 10.0, person=1, modes=(1, 2, 1)),
                       _ep("p", 1, False, 20.0, person=3, modes=(0, 0, 4))])]
    ev.plot_results(rows, tmp_path / "x.png")
    metrics = calls[:7]

    def spread(yerr) -> list[float]:                 # symmetric list or (2, n) lower/upper bars
        a = np.asarray(yerr, dtype=float)
        return (a.max(axis=0) if a.ndim == 2 else a).tolist()

    assert metrics[0][:2] == ([0.5], None)                           # success rate: no error bar
    assert metrics[1][0] == [10.0] and spread(metrics[1][1]) == [0.0]   # the one success's time
    assert metrics[2][0] == [2.0] and spread(metrics[2][1]) == [1.0]    # person contacts, std 1
    shares = calls[7:]
    assert [s[0] for s in shares] == [[1 / 8], [2 / 8], [5 / 8]]
    np.testing.assert_allclose([s[2][0] for s in shares], [0.0, 1 / 8, 3 / 8])


def test_the_eval_command_runs_writes_and_checks_its_baseline(tmp_path, capsys) -> None:
    import argparse

    parser = argparse.ArgumentParser()
    ev.add_arguments(parser)
    mapfile = tmp_path / "map.npz"
    mapfile.write_text("unused by the counting env")
    base = ["--policy", "fixed:avoid", "--policy", "fixed:fast", "--episodes", "2", "--map", str(mapfile),
            "--env", COUNT_ID, "--out", str(tmp_path / "ev"), "--no-plot"]
    assert ev.run(parser.parse_args([*base, "--baseline", "fixed:avoid"])) == 0
    out, err = capsys.readouterr()
    assert "fixed:fast" in out and "paired differences vs fixed:avoid" in out
    assert out.strip().splitlines()[-1] == "wrote " + ", ".join([str(tmp_path / "ev" / "eval.csv"),
                                                                 str(tmp_path / "ev" / "eval.json")])
    assert "fixed:avoid" in err                       # progress bars, one per policy
    assert ev.run(parser.parse_args([*base, "--no-progress"])) == 0
    out, err = capsys.readouterr()
    assert "fixed:avoid" not in err and "paired differences" not in out
    with pytest.raises(ValueError, match="--baseline 'fuzzy' is not one of the policies"):
        ev.run(parser.parse_args([*base, "--no-progress", "--baseline", "fuzzy"]))


# ---------------------------------------------------------------- issue 17, fresh-sample survivors
def test_summarise_refuses_no_episodes_and_mixed_policies() -> None:
    with pytest.raises(ValueError, match="episodes must not be empty"):
        summarise([])
    with pytest.raises(ValueError, match=r"episodes mix policies: \['a', 'b'\]"):
        summarise([_ep("b", 0), _ep("a", 1)])


def test_summary_time_is_nan_when_no_episode_succeeded() -> None:
    row = summarise([_ep("p", 0, False, 7.0), _ep("p", 1, False, 9.0)])
    assert math.isnan(row["time_s"]) and math.isnan(row["time_s_std"])
    assert row["episode_time_s"] == 8.0 and row["success_rate"] == 0.0


def test_run_episode_without_success_keys_is_a_failure() -> None:
    env = _ScriptedEnv([((0.0, 0.0), {"collisions": {}})])        # no is_success, docked, time
    ep = run_episode(env, _Scripted([1]), seed=0)
    assert ep.success is False and math.isnan(ep.time_s)
    assert (ep.collisions_person, ep.fault_person) == (0, 0)


def test_mean_interval_of_two_values_and_of_a_spread_below_one() -> None:
    # two values 1, 3: mean 2, s = sqrt(2), half width t(0.975, 1) * s / sqrt(2) = t(0.975, 1)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")                      # no numpy warning on two values either
        two = ev.mean_interval([1.0, 3.0])
        assert ev.mean_interval([2.0, 2.0])["high"] == 2.0
    half = stats.t.ppf(0.975, 1)
    assert two["n"] == 2 and two["mean"] == 2.0
    assert (two["low"], two["high"]) == (pytest.approx(2.0 - half), pytest.approx(2.0 + half))
    # 0.1, 0.2, 0.3: s = 0.1 < 1, still a non-zero width
    small = ev.mean_interval([0.1, 0.2, 0.3], confidence=0.9)
    half = stats.t.ppf(0.95, 2) * 0.1 / math.sqrt(3)
    assert small["high"] - small["low"] == pytest.approx(2 * half)
    # the success differences of _pair_data (0, -1, 0, 1, 0; s = sqrt(0.5)) get their interval too
    s = paired_comparison(_pair_data(), "p", "b")["success"]
    half = stats.t.ppf(0.975, 4) * math.sqrt(0.5) / math.sqrt(5)
    assert (s["low"], s["high"]) == (pytest.approx(-half), pytest.approx(half))


def test_format_comparison_column_layout() -> None:
    from dmarm_gym.training.evaluate import EvalResult

    eps = _pair_data()
    res = EvalResult(rows=[{"policy": "p"}, {"policy": "b"}], episodes=eps, config={})
    lines = format_comparison(res, "b").splitlines()
    # header: "policy" left-justified in 16, each metric right-justified in 26
    assert lines[1] == "policy" + " " * 10 + "".join(" " * (26 - len(k)) + k for k in ev.PAIRED_METRICS)
    d = np.array([2.0, 0.0, 3.0, -1.0, 5.0])
    lo, hi = stats.t.interval(0.95, df=4, loc=1.8, scale=stats.sem(d))
    cell = f"   +1.80 [{lo:+.2f},{hi:+.2f}]"
    assert lines[2].startswith("p" + " " * 15)
    cells = [lines[2][16 + 26 * i: 16 + 26 * (i + 1)] for i in range(len(ev.PAIRED_METRICS))]
    assert len(lines[2]) == 16 + 26 * len(ev.PAIRED_METRICS)
    assert cells[ev.PAIRED_METRICS.index("collisions_person")] == cell.rjust(26)


def test_source_digest_hashes_py_and_json_files_by_relative_path(tmp_path, monkeypatch) -> None:
    import hashlib

    root = tmp_path / "pkg"
    (root / "training").mkdir(parents=True)
    (root / "__pycache__").mkdir()
    files = {"training/evaluate.py": b"x = 1\n", "a.py": b"a\n", "data.json": b"{}", "notes.txt": b"skip",
             "__pycache__/c.py": b"skip"}
    for rel, data in files.items():
        (root / rel).write_bytes(data)
    monkeypatch.setattr(ev, "__file__", str(root / "training" / "evaluate.py"))
    h = hashlib.sha256()
    for rel in ("a.py", "data.json", "training/evaluate.py"):        # sorted paths, .py/.json only
        h.update(rel.encode())
        h.update(files[rel])
    assert ev.source_digest() == h.hexdigest()


class _InlinePool:
    """Stands in for ProcessPoolExecutor: runs the jobs here and records how it was made."""

    made: list[tuple[int, Any]] = []

    def __init__(self, n: int, mp_context: Any = None) -> None:
        _InlinePool.made.append((n, mp_context))

    def __enter__(self) -> _InlinePool:
        return self

    def __exit__(self, *exc: Any) -> None:
        return None

    def map(self, fn, jobs):
        return [fn(j) for j in jobs]


@pytest.mark.parametrize(("workers", "specs", "pool"), [
    (2, ["fixed:avoid", "fixed:fast", "fixed:wall"], 2),
    (5, ["fixed:avoid", "fixed:fast"], 2),
    (1, ["fixed:avoid", "fixed:fast"], None),          # one worker: in this process
    (3, ["fixed:fast"], None),                          # one policy: in this process
])
def test_parallel_evaluation_gives_the_same_episodes(monkeypatch, workers: int, specs: list[str],
                                                     pool: int | None) -> None:
    import concurrent.futures

    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", _InlinePool)
    _InlinePool.made.clear()
    res = ev.evaluate(specs, episodes=2, seed=3, env_id=COUNT_ID, workers=workers)
    assert [(e.policy, e.seed) for e in res.episodes] == [(s, k) for s in specs for k in (3, 4)]
    assert [r["policy"] for r in res.rows] == specs
    person = {"fixed:avoid": 0, "fixed:wall": 3, "fixed:fast": 6}       # action summed over 3 steps
    assert [e.collisions_person for e in res.episodes] == [person[s] for s in specs for _ in (3, 4)]
    if pool is None:
        assert _InlinePool.made == []
    else:
        assert [n for n, _ in _InlinePool.made] == [pool]
        assert _InlinePool.made[0][1].get_start_method() == "spawn"


def test_policy_objects_are_never_sent_to_worker_processes(monkeypatch) -> None:
    import concurrent.futures

    class Obj(_FakePolicy):
        name = "obj"

    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", _InlinePool)
    _InlinePool.made.clear()
    res = ev.evaluate([Obj(), "fixed:fast"], episodes=1, env_id=COUNT_ID, workers=2)
    assert _InlinePool.made == [] and [r["policy"] for r in res.rows] == ["obj", "fixed:fast"]


class _FilmEnv(_CountEnv):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        super().__init__(config)
        self.render_mode = render_mode


FILM_ID = "H17Film-v0"
if FILM_ID not in gym.registry:
    gym.register(FILM_ID, entry_point=_FilmEnv)


def test_record_videos_films_each_policy_with_its_overrides(tmp_path, monkeypatch) -> None:
    import dmarm_gym.envs.video as video

    filmed: list = []

    def fake_record(env, act, seed, path, max_steps=100_000):
        filmed.append((env.unwrapped.render_mode, dict(env.unwrapped.config), act(None), seed, Path(path)))
        return [], {}

    class Over(_FakePolicy):
        name = "my pol/1"
        env_overrides = {"laser_sectors": 2}

        def reset(self, seed: int | None = None) -> None:
            self.seen = seed

        def mode_for(self, obs: Any) -> int:
            return 1

    monkeypatch.setattr(video, "record_episode", fake_record)
    pol = Over()
    out = ev.record_videos([pol, "fixed:fast"], 7, tmp_path, env_id=FILM_ID, env_config={"x": 1})
    assert out == {"my pol/1": str(tmp_path / "my_pol_1.mp4"), "fixed:fast": str(tmp_path / "fixed_fast.mp4")}
    assert pol.seen == 7
    assert filmed == [("rgb_array", {"x": 1, "laser_sectors": 2}, 1, 7, tmp_path / "my_pol_1.mp4"),
                      ("rgb_array", {"x": 1}, 2, 7, tmp_path / "fixed_fast.mp4")]
    ev.record_videos(["fixed:wall"], 0, tmp_path, env_id=FILM_ID)      # no config, no overrides
    assert filmed[-1][1] == {}


def test_error_bars_by_hand() -> None:
    v = [2.0, 0.5, float("nan"), -1.0, 3.0]
    e = [1.0, 1.0, 3.0, 0.5, float("nan")]
    # lower bar: min(spread, max(value, 0)); NaN value or spread: no bar
    assert ev.error_bars(v, e, non_negative=True).tolist() == [[1.0, 0.5, 0.0, 0.0, 0.0],
                                                                [1.0, 1.0, 0.0, 0.5, 0.0]]
    assert ev.error_bars(v, e, non_negative=False).tolist() == [[1.0, 1.0, 0.0, 0.5, 0.0],
                                                                 [1.0, 1.0, 0.0, 0.5, 0.0]]


def test_plot_panels_titles_limits_and_tick_labels(tmp_path, monkeypatch) -> None:
    import matplotlib.figure

    figs: list = []
    real = matplotlib.figure.Figure.savefig

    def savefig(self, *a, **kw):
        figs.append(self)
        return real(self, *a, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    rows = [summarise([_ep("a", 0, True, 10.0, person=1, ret=-5.0)]),
            summarise([_ep("b", 0, True, 12.0, person=0, ret=-2.0)])]
    ev.plot_results(rows, tmp_path / "p.png")
    axes = figs[0].axes
    assert len(axes) == 8
    titles = [ax.get_title() for ax in axes]
    assert titles == ["success rate", "traverse time (s)", "contacts with people",
                      "people contacts the robot drove into", "collisions with furniture",
                      "path length (m)", "return", "share of time per mode"]
    for ax, key in zip(axes, ("success_rate", "time_s", "collisions_person", "fault_person",
                              "collisions_furniture", "path_length_m", "return"), strict=False):
        if key in ev.NON_NEGATIVE:
            assert ax.get_ylim()[0] == 0.0
        assert [t.get_text() for t in ax.get_xticklabels()] == ["a", "b"]
    assert axes[6].get_ylim()[0] < -5.0                  # negative returns are not cut off
    assert [t.get_text() for t in axes[7].get_legend().get_texts()] == list(ev.MODE_NAMES)
    assert [t.get_text() for t in axes[7].get_xticklabels()] == ["a", "b"]


def test_eval_command_defaults_are_the_documented_ones() -> None:
    import argparse

    from dmarm_gym.training.envs import DEFAULT_ENV_ID

    parser = argparse.ArgumentParser()
    ev.add_arguments(parser)
    a = parser.parse_args(["--policy", "fuzzy", "--map", "m.npz"])
    assert (a.policy, a.map, a.episodes, a.seed, a.out, a.env, a.env_config, a.workers, a.baseline) == \
        (["fuzzy"], "m.npz", 20, 0, "out/eval", DEFAULT_ENV_ID, None, 1, None)
    assert (a.no_plot, a.video, a.no_progress) == (False, False, False)
    with pytest.raises(SystemExit):
        parser.parse_args(["--map", "m.npz"])                 # --policy is required
    with pytest.raises(SystemExit):
        parser.parse_args(["--policy", "fuzzy"])              # --map is required


def test_the_eval_command_films_with_video(tmp_path, monkeypatch, capsys) -> None:
    import argparse

    calls: list = []

    def fake_videos(policies, seed, out_dir, map_path=None, env_id=None, env_config=None):
        calls.append((list(policies), seed, Path(out_dir), map_path, env_id, env_config))
        return {"fixed:avoid": str(Path(out_dir) / "fixed_avoid.mp4")}

    monkeypatch.setattr(ev, "record_videos", fake_videos)
    parser = argparse.ArgumentParser()
    ev.add_arguments(parser)
    mapfile = tmp_path / "map.npz"
    mapfile.write_text("unused by the counting env")
    args = parser.parse_args(["--policy", "fixed:avoid", "--episodes", "1", "--map", str(mapfile), "--seed", "4",
                              "--env", COUNT_ID, "--env-config", '{"a": 1}', "--out", str(tmp_path / "ev"),
                              "--no-plot", "--no-progress", "--video"])
    assert ev.run(args) == 0
    assert calls == [(["fixed:avoid"], 4, tmp_path / "ev" / "video", str(mapfile), COUNT_ID, {"a": 1})]
    assert capsys.readouterr().out.strip().endswith(str(tmp_path / "ev" / "video" / "fixed_avoid.mp4"))


def test_evaluate_policy_shows_no_progress_bar_by_default(capsys) -> None:
    from dmarm_gym.agents.registry import load_policy

    eps = ev.evaluate_policy(load_policy("fixed:wall"), 2, 0, COUNT_ID, None)
    assert [e.seed for e in eps] == [0, 1]
    assert capsys.readouterr().err == ""
    ev.evaluate_policy(load_policy("fixed:wall"), 1, 0, COUNT_ID, None, progress=True)
    assert "fixed:wall" in capsys.readouterr().err


def test_mean_interval_of_infinite_differences_is_infinite_not_nan() -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                      # inf - inf inside the spread
        c = ev.mean_interval([math.inf, math.inf, math.inf])
    assert c == {"mean": math.inf, "low": math.inf, "high": math.inf, "n": 3}
