"""PPO training throughput: ``DMARMOffice-v0`` (frozen map) beside ``CartPole-v1``.

Measures env steps per second of ``PPO.learn`` with the ``algos.json`` PPO defaults for
the native vector env and DummyVecEnv at several env counts, beside CartPole-v1 with the same
settings and number of envs (the ratio is issue 12's target);
``python -m dmarm_gym.bench train [--quick]``. The map is the file named by
``$DMARM_BENCH_MAP``, else ``out/map/map.npz`` if it exists, else one traverse is explored
first (not timed).

Two ceilings are measured beside them: ``null:DMARMOffice-v0`` is PPO on an env with the office
env's observation and action spaces that costs nothing to step (a fixed observation, episodes of
:data:`NULL_EPISODE` steps), so its rate is what PPO and SB3 alone reach on this observation;
``DMARMOffice-v0 flat`` is the office env with ``observation="flat"`` (one Box, MlpPolicy)
instead of the default Dict (MultiInputPolicy).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

import gymnasium as gym

#: (env, vec_env, n_envs) combinations measured: CartPole beside the office env with the same
#: number of envs, through the native vector env ("vector") and SB3's DummyVecEnv
CASES: tuple[tuple[str, str, int], ...] = (
    ("CartPole-v1", "dummy", 1),
    ("DMARMOffice-v0", "dummy", 1),
    ("CartPole-v1", "dummy", 4),
    ("DMARMOffice-v0", "dummy", 4),
    ("DMARMOffice-v0", "vector", 4),
    ("null:DMARMOffice-v0", "dummy", 4),
    ("CartPole-v1", "dummy", 16),
    ("DMARMOffice-v0", "vector", 16),
    ("DMARMOffice-v0 flat", "vector", 16),
    ("null:DMARMOffice-v0", "dummy", 16),
)
#: episode length (steps) of the null env (the office env's episodes are a few hundred steps)
NULL_EPISODE = 300
#: target of issue 12: PPO steps/s of the office env with the vector env over CartPole-v1's
TARGET_RATIO = 0.5


def _bench_map(tmp: str) -> str:
    env_path = os.environ.get("DMARM_BENCH_MAP")
    if env_path:
        return env_path
    default = Path("out/map/map.npz")
    if default.is_file():
        return str(default)
    from dmarm_gym.experiments.mapping import build_map

    return str(build_map("office", traverses=1, seed=0, out=tmp, progress=False)["paths"]["map"])


class NullEnv(gym.Env):
    """A Gymnasium env with given spaces that costs nothing to step: a fixed observation,
    reward 0, truncated every :data:`NULL_EPISODE` steps (PPO's ceiling on these spaces)."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        self.observation_space = observation_space
        self.action_space = action_space
        observation_space.seed(0)
        self._obs = observation_space.sample()
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        self._t = 0
        return self._obs, {}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        self._t += 1
        return self._obs, 0.0, False, self._t >= NULL_EPISODE, {}


def _null_vec_env(env_id: str, n_envs: int) -> Any:
    """DummyVecEnv of ``n_envs`` :class:`NullEnv` with the spaces of ``env_id`` (its default config)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    import dmarm_gym.envs  # noqa: F401  (registers the DM-ARM ids)

    probe = gym.make(env_id)
    obs_space, act_space = probe.observation_space, probe.action_space
    probe.close()
    venv = DummyVecEnv([lambda: NullEnv(obs_space, act_space) for _ in range(n_envs)])
    venv.seed(0)
    return VecMonitor(venv)


def _measure(env_id: str, vec_env: str, n_envs: int, steps: int, map_path: str | None) -> dict[str, Any]:
    from dmarm_gym.training.algos import make_model, merge_config
    from dmarm_gym.training.envs import env_config_for, make_vec_env

    cfg = merge_config("ppo", {"n_envs": n_envs, "vec_env": vec_env})
    if env_id.startswith("null:"):
        venv = _null_vec_env(env_id[len("null:"):], n_envs)
    else:
        name, _, variant = env_id.partition(" ")
        env_cfg = env_config_for(map_path, {"observation": "flat"} if variant == "flat" else None) \
            if name.startswith("DMARM") else None
        venv = make_vec_env(name, env_cfg, n_envs, seed=0, vec_env=vec_env)
    try:
        model = make_model("ppo", venv, cfg["model"], seed=0)
        # one rollout + update first, so start-up (worker spawn, first graph build) is not timed
        model.learn(total_timesteps=cfg["model"]["n_steps"] * n_envs)
        start, cpu0 = time.perf_counter(), time.process_time()
        model.learn(total_timesteps=steps, reset_num_timesteps=False)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
        done = model.num_timesteps - cfg["model"]["n_steps"] * n_envs
    finally:
        venv.close()
    return {"env": env_id, "vec_env": vec_env, "n_envs": n_envs, "steps": int(done),
            "seconds": wall, "steps_per_s": done / wall, "cpu_seconds": cpu, "steps_per_s_cpu": done / cpu}


def run(quick: bool = False, torch_threads: int = 1) -> dict[str, Any]:
    """Measure PPO steps/s for every case in :data:`CASES` (``quick``: fewer steps).

    :param torch_threads: ``torch.set_num_threads`` during the run (``dmarm train``'s default is 1).
    """
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    try:
        return _run(quick)
    finally:
        torch.set_num_threads(previous)


def _run(quick: bool) -> dict[str, Any]:
    import torch

    steps = 2048 if quick else 8192
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        map_path = _bench_map(tmp)
        for env_id, vec_env, n_envs in CASES:
            rows.append(_measure(env_id, vec_env, n_envs, steps, map_path))
    cart = {r["n_envs"]: r for r in rows if r["env"] == "CartPole-v1"}
    for r in rows:
        if r["env"] != "CartPole-v1" and r["n_envs"] in cart:
            c = cart[r["n_envs"]]
            r["ratio_to_cartpole"] = r["steps_per_s"] / c["steps_per_s"]
            r["ratio_to_cartpole_cpu"] = r["steps_per_s_cpu"] / c["steps_per_s_cpu"]
    vec = [r for r in rows if r["env"] == "DMARMOffice-v0" and r["vec_env"] == "vector" and "ratio_to_cartpole" in r]
    return {"steps": steps, "map": map_path, "torch_threads": torch.get_num_threads(),
            "cpus": os.cpu_count(), "rows": rows, "target_ratio": TARGET_RATIO,
            # judged on CPU time: on a shared machine wall-clock ratios of cases run minutes apart
            # mostly measure the other jobs
            "meets_target": bool(vec) and all(r["ratio_to_cartpole_cpu"] >= TARGET_RATIO for r in vec),
            "loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def table(results: dict[str, Any]) -> str:
    """The measurements as a text table."""
    lines = [
        f"PPO (algos.json defaults), {results['steps']} timed steps per case, "
        f"{results['cpus']} CPUs, torch threads {results['torch_threads']}",
        f"{'env':<22} {'vec_env':<8} {'n_envs':>6} {'steps/s':>9} {'seconds':>8} {'x CartPole':>10} "
        f"{'steps/s cpu':>12} {'x CartPole cpu':>14}",
    ]
    for r in results["rows"]:
        ratio = f"{r['ratio_to_cartpole']:10.2f}" if "ratio_to_cartpole" in r else f"{'':10s}"
        ratio_cpu = f"{r['ratio_to_cartpole_cpu']:14.2f}" if "ratio_to_cartpole_cpu" in r else f"{'':14s}"
        cpu = f"{r['steps_per_s_cpu']:12.1f}" if "steps_per_s_cpu" in r else f"{'':12s}"
        lines.append(f"{r['env']:<22} {r['vec_env']:<8} {r['n_envs']:>6} {r['steps_per_s']:>9.1f} "
                     f"{r['seconds']:>8.1f} {ratio} {cpu} {ratio_cpu}")
    if "target_ratio" in results:
        verdict = "met" if results["meets_target"] else "NOT met"
        lines.append(f"target: office env with the vector env >= {results['target_ratio']:.0%} of CartPole-v1's "
                     f"PPO steps/s (CPU time) at the same n_envs ({verdict})")
    if results.get("loadavg"):
        lines.append("load average: " + " ".join(f"{x:.2f}" for x in results["loadavg"]))
    return "\n".join(lines)
