"""The policy interface shared by every behaviour-switching agent, and the simple baselines.

A policy maps one (unbatched) observation of a behaviour-switching env to a mode index
(``Mode.AVOID = 0``, ``Mode.WALL = 1``, ``Mode.FAST = 2``; see ``dmarm_gym.control``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

#: Mode names accepted on the command line, in ``Mode`` order (the contract's IntEnum values).
MODE_NAMES: tuple[str, ...] = ("avoid", "wall", "fast")


def mode_index(mode: str | int) -> int:
    """Return the integer mode for a mode name (``"avoid"``, ``"wall"``, ``"fast"``) or index.

    :param mode: a name from :data:`MODE_NAMES` (case-insensitive) or an index into it.
    :raises ValueError: if the name or index is unknown.
    """
    if isinstance(mode, (bool, np.bool_)):
        raise TypeError(f"mode must be a name or an int, got {type(mode).__name__}")
    if isinstance(mode, (int, np.integer)):
        if not 0 <= int(mode) < len(MODE_NAMES):
            raise ValueError(f"mode index {int(mode)} out of range 0..{len(MODE_NAMES) - 1}")
        return int(mode)
    if isinstance(mode, str):
        key = mode.strip().lower()
        if key not in MODE_NAMES:
            raise ValueError(f"unknown mode {mode!r}; known modes: {', '.join(MODE_NAMES)}")
        return MODE_NAMES.index(key)
    raise TypeError(f"mode must be a name or an int, got {type(mode).__name__}")


class Policy(ABC):
    """A behaviour-switching policy: ``predict(obs) -> mode``.

    Subclasses are stateless between episodes unless they override :meth:`reset`.
    """

    #: short name used in tables and plots
    name: str = "policy"

    @abstractmethod
    def predict(self, obs: Any, deterministic: bool = True) -> int:
        """Return the mode to run for one observation.

        :param obs: one observation of the env (not batched).
        :param deterministic: ignored by deterministic policies; SB3 policies sample if False.
        :return: the mode index (an ``int`` in ``range(n_modes)``).
        """

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode; ``seed`` re-seeds any internal random generator."""
        return None

    def bind(self, env: Any) -> Policy:
        """Adapt to the env the policy will run in (e.g. read its observation layout).

        :return: the policy itself.
        """
        return self

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


class FixedModePolicy(Policy):
    """Always the same mode (the paper's single-behaviour baselines).

    :param mode: mode name or index.
    """

    def __init__(self, mode: str | int) -> None:
        self.mode = mode_index(mode)
        self.name = f"fixed:{MODE_NAMES[self.mode]}"

    def predict(self, obs: Any, deterministic: bool = True) -> int:
        return self.mode


class RandomPolicy(Policy):
    """A uniformly random mode at every decision.

    :param n_modes: number of modes to draw from.
    :param seed: seed of the internal ``numpy.random.Generator``.
    """

    name = "random"

    def __init__(self, n_modes: int = len(MODE_NAMES), seed: int | None = None) -> None:
        if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)):
            raise TypeError(f"n_modes must be an int, got {type(n_modes).__name__}")
        if n_modes < 1:
            raise ValueError(f"n_modes must be >= 1, got {n_modes}")
        self.n_modes = int(n_modes)
        self._seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def predict(self, obs: Any, deterministic: bool = True) -> int:
        return int(self.rng.integers(self.n_modes))
