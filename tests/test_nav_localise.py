"""DMARMNav-v0 with ``localise="sequence"``: the map's localizer (memory/localize.py) places the
robot on the map, and the observation's map entries follow its estimate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import dmarm_gym  # noqa: F401  (registers the ids)
from dmarm_gym.envs.nav import DMARMNavEnv

GOALS = ("west corridor", "south corridor", "meeting room 1")


@pytest.fixture(scope="module")
def nav_map(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The first 30 s of office_loop's tour (no rules spoken: the test needs places only)."""
    from dmarm_gym.experiments import runner

    res = runner.explore("office_loop", 1, seed=0, max_steps=300, record=False,
                         memory_config={"location_mismatch": 0.5})
    path = tmp_path_factory.mktemp("navmap") / "map.npz"
    res.memory.save(path)
    return path


def drive(env: DMARMNavEnv, seed: int, steps: int = 25) -> list[tuple[np.ndarray, np.ndarray, dict]]:
    obs, _ = env.reset(seed=seed, options={"goal": "meeting room 1"})
    out = []
    for _ in range(steps):
        est = env.location_estimate
        out.append((np.array([est.x, est.y, est.confidence]) if est is not None else None,
                    np.array(env.world.pose[:2]), obs))
        obs, _, term, trunc, _ = env.step(2)
        if term or trunc:
            break
    return out


def test_sequence_localise_tracks_the_robot_and_feeds_the_map_entries(nav_map: Path) -> None:
    env = DMARMNavEnv(config={"memory_path": str(nav_map), "goals": GOALS, "localise": "sequence",
                              "observation": "dict"})
    run = drive(env, seed=0)
    est = np.array([e for e, _, _ in run])
    truth = np.array([p for _, p, _ in run])
    assert np.isfinite(est).all() and ((est[:, 2] >= 0) & (est[:, 2] <= 1)).all()
    err = np.hypot(*(est[:, :2] - truth).T)
    assert np.mean(err <= 1.0) >= 0.8          # from the start pose, on the map's odometry
    # the observation's place entries are those of the map node nearest the estimate
    e = env.location_estimate
    node = env.full_planner.nearest_node((e.x, e.y))
    assert env._here == node
    obs = env._observe()
    np.testing.assert_allclose(obs["rules_here"], env._node_rules[node].astype(np.float32))
    # deterministic: the same seed gives the same estimates
    again = np.array([e for e, _, _ in drive(env, seed=0)])
    np.testing.assert_array_equal(est, again)


def test_default_localise_has_no_estimate_and_bad_values_are_named(nav_map: Path) -> None:
    env = DMARMNavEnv(config={"memory_path": str(nav_map), "goals": GOALS})
    env.reset(seed=0)
    assert env.location_estimate is None
    with pytest.raises(ValueError, match="sequence"):
        DMARMNavEnv(config={"memory_path": str(nav_map), "goals": GOALS, "localise": "kalman"})
