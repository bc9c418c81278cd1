"""Evidence for the task design: does the best mode depend on the place?

``python -m dmarm_gym.envs.design [--episodes 8] [--seed 1000] [--floor office]`` runs fixed-mode
policies and place rules (mode chosen from the true region) on the same seeds with a frozen,
empty map (so only the task is compared) and prints a markdown table of the mean return, time,
person contacts (all, and those the robot caused) and the share of episodes that docked.
If the task is designed as intended, the place rule "careful in slow places, fast elsewhere"
beats every fixed mode, and the reversed rule is worst.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["compare_policies", "main"]

Rule = Callable[[dict[str, Any]], int]


def _rules(slow: frozenset[str]) -> dict[str, Rule]:
    return {
        "fixed avoid": lambda info: 0,
        "fixed wall": lambda info: 1,
        "fixed fast": lambda info: 2,
        "place rule (avoid in slow places, fast elsewhere)": lambda info: 0 if info["region"] in slow else 2,
        "reversed rule (fast in slow places, avoid elsewhere)": lambda info: 2 if info["region"] in slow else 0,
    }


def compare_policies(
    episodes: int = 8, seed: int = 1000, floor: str = "office", config: dict[str, Any] | None = None
) -> dict[str, dict[str, float]]:
    """Mean and standard error of the return, mean episode time and person contacts per policy.

    :param episodes: episodes per policy (episode ``i`` is reset with ``seed + i``).
    :param seed: first episode seed.
    :param floor: ``"office"`` (``DMARMOffice-v0``) or ``"office_b"`` (``DMARMOfficeB-v0``).
    :param config: extra env config (``learn`` is forced to False).
    """
    from dmarm_gym.envs.office import DMARMOfficeBEnv, DMARMOfficeEnv

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    cls = {"office": DMARMOfficeEnv, "office_b": DMARMOfficeBEnv}.get(floor)
    if cls is None:
        raise ValueError(f"floor must be 'office' or 'office_b', got {floor!r}")
    env = cls(config={**(config or {}), "learn": False})
    out: dict[str, dict[str, float]] = {}
    for name, rule in _rules(frozenset(env.config["slow_places"])).items():
        returns, times, people, fault, docked = [], [], [], [], []
        for i in range(episodes):
            _, info = env.reset(seed=seed + i)
            total = 0.0
            while True:
                _, r, term, trunc, info = env.step(rule(info))
                total += r
                if term or trunc:
                    break
            returns.append(total)
            times.append(info["time"])
            people.append(info["episode_collisions"]["person"])
            fault.append(info["episode_at_fault"]["person"])
            docked.append(info["docked"])
        out[name] = {
            "return_mean": float(np.mean(returns)),
            "return_se": float(np.std(returns, ddof=1) / np.sqrt(episodes)) if episodes > 1 else 0.0,
            "time_mean": float(np.mean(times)),
            "person_contacts_mean": float(np.mean(people)),
            "person_at_fault_mean": float(np.mean(fault)),
            "docked_share": float(np.mean(docked)),
        }
    env.close()
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the comparison table."""
    parser = argparse.ArgumentParser(prog="python -m dmarm_gym.envs.design", description=__doc__)
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--floor", default="office", choices=("office", "office_b"))
    args = parser.parse_args(argv)
    res = compare_policies(args.episodes, args.seed, args.floor)
    print("| policy | return (± s.e.) | time s | person contacts | at fault | docked |")
    print("|---|---|---|---|---|---|")
    for name, r in res.items():
        print(f"| {name} | {r['return_mean']:.1f} ± {r['return_se']:.1f} | {r['time_mean']:.0f} | "
              f"{r['person_contacts_mean']:.1f} | {r['person_at_fault_mean']:.1f} | {r['docked_share']:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
