"""DMARMNav-v0 episodes are the same with the fast paths (compiled plans, screened readouts)
as with the reference ones (the Python search, the old readout formulas)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import dmarm_gym.memory.dmarm as D
import dmarm_gym.navigation.planner as P
from dmarm_gym.envs.nav import DMARMNavEnv


@pytest.fixture(scope="module")
def small_map(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from dmarm_gym.experiments import runner
    from dmarm_gym.experiments.place_rules import learn_rules

    res = runner.explore("office_loop", 1, seed=0, max_steps=250, record=False,
                         memory_config={"location_mismatch": 0.5})
    learn_rules(res.memory, "office_loop", seed=0, max_steps=250)
    path = tmp_path_factory.mktemp("speedmap") / "map.npz"
    res.memory.save(path)
    return path


def episode(env: DMARMNavEnv, seed: int) -> list:
    for planner in env._tiers:               # plan afresh
        planner._trees.clear()
        planner._csr = False
    obs, info = env.reset(seed=seed)
    out = [(obs, info["place"])]
    for t in range(150):
        obs, r, term, trunc, info = env.step(2 if t % 40 < 30 else 0)
        out.append((obs, r, term, trunc, info["place"], info["plan_ok"]))
        if term or trunc:
            break
    return out


def test_fast_and_reference_paths_give_the_same_episode(small_map: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    env = DMARMNavEnv(config={"memory_path": str(small_map), "memory_interval": 1, "goals": ("west corridor",)})
    monkeypatch.setattr(D, "_SCREEN_MIN_ROWS", 2)          # screen the small map's layers too
    runs = {}
    for readout in ("working-weight-and-episodic", "working-and-episodic"):
        env.memory.config["readout"] = readout
        runs[readout, "fast"] = episode(env, 3)
    monkeypatch.setattr(P, "_csr_of", lambda graph, weight: None)
    monkeypatch.setattr(D, "_nearest_by_weight_row", lambda layer, lab, q: int(
        lab[int(np.argmin(np.einsum("ij,ij->i", d := layer._S[lab, :layer.dim] - q[:layer.dim], d)))]))
    monkeypatch.setattr(D, "_nearest_by_distance_row", lambda layer, lab, q, T: int(
        lab[int(np.argmin(layer.distances(q, lab)))]))
    for readout in ("working-weight-and-episodic", "working-and-episodic"):
        env.memory.config["readout"] = readout
        fast, ref = runs[readout, "fast"], episode(env, 3)
        assert len(fast) == len(ref) > 20
        for a, b in zip(fast, ref, strict=True):
            assert all(np.array_equal(a[0][k], b[0][k]) for k in a[0])
            assert a[1:] == b[1:]
