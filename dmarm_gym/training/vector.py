"""stable-baselines3 ``VecEnv`` over the native vector env (:class:`dmarm_gym.envs.vector.DMARMVectorEnv`).

SB3 wants same-step autoreset, ``dones = terminated | truncated``, a list of per-env info dicts
with ``terminal_observation`` and ``TimeLimit.truncated``, and seeds through ``seed()`` before
``reset()``: :class:`SB3VectorEnv` gives exactly that (what ``DummyVecEnv`` gives for N single
envs, with the same episodes), reading the vector env's batched observations and per-robot infos
(``DMARMVectorEnv._step(actions, lists=True)``) so no Gymnasium info batching is paid.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

__all__ = ["SB3VectorEnv"]


class SB3VectorEnv(VecEnv):
    """Adapt a :class:`~dmarm_gym.envs.vector.DMARMVectorEnv` to SB3's ``VecEnv`` API.

    :param venv: the vector env (its ``metadata["autoreset_mode"]`` must be same-step).
    :raises ValueError: if ``venv`` does not autoreset in the same step.
    """

    def __init__(self, venv: Any) -> None:
        from gymnasium.vector import AutoresetMode

        if venv.metadata.get("autoreset_mode") != AutoresetMode.SAME_STEP:
            raise ValueError("SB3VectorEnv needs a vector env with same-step autoreset, got "
                             f"{venv.metadata.get('autoreset_mode')!r}")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> Any:
        seeds = list(self._seeds)
        options = self._options[0] if self._options and all(o == self._options[0] for o in self._options) else None
        obs, self.reset_infos = self.venv.reset_lists(
            seed=seeds if any(s is not None for s in seeds) else None, options=options or None)
        self._reset_seeds()
        self._reset_options()
        return self.venv._batch_obs(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.num_envs).astype(np.int64, copy=False)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must be called before step_wait()")
        obs, rewards, terms, truncs, infos, finals = self.venv._step(self._actions, lists=True)
        self._actions = None
        for i, info in enumerate(infos):
            if i in finals:
                final_obs, final_info = finals[i]
                self.reset_infos[i] = info
                info = dict(final_info)
                info["terminal_observation"] = final_obs
                infos[i] = info
            info["TimeLimit.truncated"] = bool(truncs[i] and not terms[i])
        return obs, rewards.astype(np.float32), terms | truncs, infos

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return [None] * self.num_envs if frames is None else list(frames)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.venv.envs[i], attr_name) for i in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for i in self._indices(indices):
            setattr(self.venv.envs[i], attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        return [getattr(self.venv.envs[i], method_name)(*method_args, **method_kwargs)
                for i in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [isinstance(self.venv.envs[i], wrapper_class) for i in self._indices(indices)]

    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        return list(self._get_indices(indices))
