"""stable-baselines3 models behind the :class:`~dmarm_gym.agents.base.Policy` interface."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dmarm_gym.agents.base import Policy

#: algorithm name -> stable-baselines3 class name
SB3_ALGOS: dict[str, str] = {"ppo": "PPO", "a2c": "A2C", "dqn": "DQN"}


def sb3_class(algo: str) -> type:
    """The stable-baselines3 class for ``algo`` (``"ppo"``, ``"a2c"``, ``"dqn"``).

    :raises ValueError: if ``algo`` is unknown.
    """
    key = algo.strip().lower()
    if key not in SB3_ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; known: {', '.join(SB3_ALGOS)}")
    import stable_baselines3

    return getattr(stable_baselines3, SB3_ALGOS[key])


class SB3Policy(Policy):
    """A trained stable-baselines3 model as a policy.

    :param model: a ``BaseAlgorithm`` (``PPO``, ``A2C``, ``DQN``...).
    :param name: name in tables (default: the algorithm's name).
    """

    def __init__(self, model: Any, name: str | None = None) -> None:
        self.model = model
        self.name = name or type(model).__name__.lower()

    @classmethod
    def load(cls, algo: str, path: str | Path, name: str | None = None) -> SB3Policy:
        """Load a model saved by ``model.save(path)`` (``.zip`` added if missing).

        :raises ValueError: if the file does not exist or is not a model of ``algo``.
        """
        p = Path(path)
        if not p.exists() and p.suffix != ".zip" and p.with_name(p.name + ".zip").exists():
            p = p.with_name(p.name + ".zip")
        if not p.is_file():
            raise ValueError(f"model file not found: {str(path)!r}")
        klass = sb3_class(algo)
        try:
            model = klass.load(str(p), device="cpu")
        except Exception as exc:  # corrupt zip, wrong algorithm, version mismatch
            raise ValueError(f"cannot load {algo} model from {str(p)!r}: {exc}") from exc
        return cls(model, name=name or f"{algo.lower()}:{p.stem}")

    def predict(self, obs: Any, deterministic: bool = True) -> int:
        action, _ = self.model.predict(obs, deterministic=deterministic)
        return int(np.asarray(action).reshape(-1)[0])

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.model.set_random_seed(seed)
