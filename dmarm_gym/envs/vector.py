"""A native ``gymnasium.vector.VectorEnv`` of the office envs: N robots stepped in lockstep.

``gym.make_vec("DMARMOffice-v0", num_envs=N, vectorization_mode="vector_entry_point",
config={...})`` returns a :class:`DMARMVectorEnv`. It holds one :class:`~dmarm_gym.envs.office.DMARMEnv`
per robot and runs their control steps phase by phase (``DMARMEnv._begin_simulate``,
``_before_control_step``, ``_control_command``, ``_after_world_step``, ``_after_memory_step``,
``_intermediate_frame``, ``_end_simulate``, ``_step_result``: the pieces of ``DMARMEnv.step``),
so every observation, reward and info comes from the single env's own code. A subclass of
``DMARMEnv`` that changes these pieces gets its own behaviour here too (set ``env_class``); one
that overrides ``_control_step`` itself is stepped robot by robot with it (same results, no
batching), so per-step work belongs in ``_before_control_step`` and the pieces. Between the phases the world
steps (:func:`dmarm_gym.world.batched.step_worlds`: physics per robot, the laser of all robots in
one compiled call; the behaviour commands of the sector modes are batched too:
:func:`dmarm_gym.control.batched.commands`) and the memory steps: with a frozen map (``learn=False``) all robots share it
(:func:`dmarm_gym.memory.batched.shared_views`: one copy of the weights, own contexts) and the
working and episodic BMU searches of all robots are one matrix product per layer
(:func:`~dmarm_gym.memory.batched.frozen_step_batch`). With ``learn=True`` every robot has its
own map, learned and replayed as in the single env.

Autoreset: **same-step** (``metadata["autoreset_mode"] = AutoresetMode.SAME_STEP``): when a
robot's episode ends, ``step`` returns the first observation of its next episode, and
``infos["final_obs"]`` / ``infos["final_info"]`` (with their ``_final_obs`` masks) hold the last
observation and info of the episode that ended. The next episode starts with ``reset()`` without
a seed (the robot's random stream continues), exactly as a single env reset after its episode.

Each robot's trajectory, observations and rewards equal those of a single env with the same
config and seed, bit for bit (``tests/test_vector_env.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from dmarm_gym.envs.nav import DMARMNavEnv, DMARMNavWingsEnv
from dmarm_gym.envs.office import DMARMEnv, DMARMOfficeBEnv, DMARMOfficeEnv
from dmarm_gym.envs.vector_observation import leaf_array

__all__ = ["DMARMNavVectorEnv", "DMARMNavWingsVectorEnv", "DMARMOfficeBVectorEnv", "DMARMOfficeVectorEnv",
           "DMARMVectorEnv"]


class DMARMVectorEnv(VectorEnv):
    """``num_envs`` office robots in one process (see the module docstring).

    :param num_envs: number of robots (>= 1).
    :param config: the single env's config (the same for every robot; see ``docs/env.md``).
    :param render_mode: None or ``"rgb_array"`` (``render()`` returns one frame per robot).
    :param share_map: with ``learn=False``, give all robots one shared copy of the map (default);
        False keeps one copy per robot (same results, N times the memory, no batched search).
        ``share_map=True`` with ``learn=True`` raises ``ValueError``: a map shared while
        learning would see the robots' inputs interleaved, which no single env does.
    :param batch_world: step the people and cast the laser of all robots in compiled calls
        over all worlds (same values); False steps each world on its own.
    :param blas_threads: BLAS threads while stepping (None: leave the library's setting).
        One is fastest here: the matrix products are small and the machine is shared.
    :param threads: run the robots' semantic-layer searches (compiled, GIL released) on numba's
        threads (``NUMBA_NUM_THREADS``); the results are the same either way.
    :param array_results: observe all robots in one pass and build the infos as arrays
        (:mod:`dmarm_gym.envs.vector_observation`; the same values; with two robots or more);
        False observes and reports robot by robot with the single env's ``_observe`` and ``_info``.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.SAME_STEP}
    #: the single env class of each robot
    env_class: type[DMARMEnv] = DMARMEnv

    def __init__(
        self,
        num_envs: int = 1,
        config: dict[str, Any] | None = None,
        render_mode: str | None = None,
        share_map: bool | None = None,
        batch_world: bool = True,
        blas_threads: int | None = 1,
        threads: bool = False,
        array_results: bool = True,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if share_map is not None and not isinstance(share_map, bool):
            raise TypeError(f"share_map must be None or a bool, got {type(share_map).__name__}")
        if blas_threads is not None and (isinstance(blas_threads, bool) or not isinstance(blas_threads, int)
                                         or blas_threads < 1):
            raise ValueError(f"blas_threads must be None or an int >= 1, got {blas_threads!r}")
        first = self.env_class(config=config, render_mode=render_mode)
        learn = bool(first.config["learn"])
        if share_map is None:
            share_map = not learn
        if share_map and learn:
            raise ValueError(
                "share_map=True needs a frozen map (config['learn']=False); with learn=True every "
                "robot learns its own map (share_map=False or None)")
        self.share_map = bool(share_map)
        if self.share_map:
            from dmarm_gym.memory.batched import shared_views

            # the other robots are built on views of the first robot's map (the map file is
            # not loaded again, nor the map built again)
            views = shared_views(first.memory, int(num_envs))
            self.envs: list[DMARMEnv] = [first]
            self._share(first, first, views[0])
            for view in views[1:]:
                env = self.env_class(config=config, render_mode=render_mode, memory=view)
                self._share(env, first, view)
                self.envs.append(env)
        else:
            self.envs = [first] + [self.env_class(config=config, render_mode=render_mode)
                                   for _ in range(int(num_envs) - 1)]
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.config = first.config
        self.batch_world = bool(batch_world)
        self.threads = bool(threads)
        self.array_results = bool(array_results)
        self._obs_check: tuple[list[Any], bool] | None = None
        from dmarm_gym.world.batched import LaserBatch, PeopleBatch

        self._laser_batch = LaserBatch()
        self._people_batch = PeopleBatch()
        self._blas_threads = blas_threads
        self._blas_limit: Any = None
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._flat = isinstance(self.single_observation_space, spaces.Box)
        self.metadata = {**type(self).metadata, "render_fps": first.metadata["render_fps"]}
        self._needs_reset = True

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset every robot; ``seed`` is None, an int (robot ``i`` gets ``seed + i``) or one per robot."""
        obs, infos = self.reset_lists(seed=seed, options=options)
        return self._batch_obs(obs), self._batch_infos(infos)

    def reset_lists(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[list[Any], list[dict[str, Any]]]:
        """:meth:`reset` with per-robot lists ``(obs, infos)`` (used by the SB3 adapter)."""
        seeds = self._seeds(seed)
        if options and options.get("config") is not None:
            raise ValueError("options['config'] (configure) is not supported by the vector env: its robots "
                             "share one config and map; make a new vector env with the new config")
        obs, infos = [], []
        for env, s in zip(self.envs, seeds, strict=True):
            o, info = env.reset(seed=s, options=options)
            obs.append(o)
            infos.append(info)
        self._needs_reset = False
        return obs, infos

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every robot by one decision; same-step autoreset (see the module docstring)."""
        obs, rewards, terms, truncs, out, finals = self._step(actions, lists=False)
        for i, (final_obs, final_info) in finals.items():
            out = self._add_info(out, {"final_obs": final_obs, "final_info": final_info}, i)
        return obs, rewards, terms, truncs, out

    def step_lists(
        self, actions: Any
    ) -> tuple[list[Any], np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]], dict[int, tuple[Any, dict]]]:
        """:meth:`step` with per-robot lists: ``(obs, rewards, terminated, truncated, infos,
        finals)``; ``finals[i] = (final_obs, final_info)`` for robots whose episode ended (their
        ``obs[i]``/``infos[i]`` are already the reset's)."""
        obs, rewards, terms, truncs, infos, finals = self._step(actions, lists=True)
        return self._unbatch_obs(obs), rewards, terms, truncs, infos, finals

    def _step(self, actions: Any, lists: bool) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, Any,
                                                          dict[int, tuple[Any, dict]]]:
        """:meth:`step`'s work: ``(batched obs, rewards, terminated, truncated, infos, finals)``
        with ``infos`` a per-robot list if ``lists``, else in Gymnasium's vector form (without
        the finals). Used by :meth:`step`, :meth:`step_lists` and the SB3 adapter."""
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        modes = self._check_actions(actions)
        envs = self.envs
        accs = [env._begin_simulate() for env in envs]
        active = list(range(self.num_envs))
        interval = int(self.config["decision_interval"])
        self._limit_blas()
        for k in range(interval):
            active = self._control_step(active, modes, accs)
            if not active:
                break
            if k + 1 < interval:
                for i in active:
                    envs[i]._intermediate_frame()
        return self._results(modes, accs, lists)

    def _results(self, modes: list[int], accs: list[Any], lists: bool) -> tuple[Any, np.ndarray, np.ndarray,
                                                                                np.ndarray, Any, dict]:
        """End every robot's step (``DMARMEnv._end_simulate`` and ``_step_result``'s pieces),
        autoreset those whose episode ended, and batch. Robots of ``DMARMEnv._observe`` are
        observed together (:func:`~dmarm_gym.envs.vector_observation.observe_all`), and their
        infos built as arrays (:func:`~dmarm_gym.envs.vector_observation.infos_all`) when no
        episode ended and ``lists`` is False; the same values as robot by robot."""
        from dmarm_gym.envs import vector_observation as vo

        envs = self.envs
        n = self.num_envs
        for i, env in enumerate(envs):
            env._end_simulate(modes[i], accs[i])
        rewards = np.empty(n)
        terms = np.zeros(n, dtype=bool)
        truncs = np.zeros(n, dtype=bool)
        own_result = type(envs[0])._step_result is not DMARMEnv._step_result
        flat: np.ndarray | None = None
        rows: list[Any] = []
        progress: list[float] = []
        reward_terms: list[dict[str, float]] = []
        infos: list[dict[str, Any]] = []
        if own_result:   # a subclass's own _step_result: robot by robot
            for i, env in enumerate(envs):
                o, r, te, tr, info = env._step_result(accs[i])
                rows.append(o)
                infos.append(info)
                rewards[i], terms[i], truncs[i] = r, te, tr
        else:
            if self.array_results and n > 1 and self._observe_batchable(vo):   # one robot: its own path is cheaper
                flat, progress = vo.observe_all(envs)
            else:
                rows = [env._observe() for env in envs]
            for i, env in enumerate(envs):
                r, te, tr, terms_i = env._step_outcome(accs[i])
                rewards[i], terms[i], truncs[i] = r, te, tr
                reward_terms.append(terms_i)
        ended = np.flatnonzero(terms | truncs).tolist()
        batched_infos = None
        if not own_result:
            if (not lists and not ended and flat is not None and self.array_results
                    and vo.infos_batchable(envs, accs)):
                batched_infos = vo.infos_all(envs, accs, reward_terms, progress)
            if batched_infos is None:
                infos = [env._info(acc, rewards=rw, ended=bool(te or tr)) for env, acc, rw, te, tr
                         in zip(envs, accs, reward_terms, terms.tolist(), truncs.tolist(), strict=True)]
        finals: dict[int, tuple[Any, dict]] = {}
        for i in ended:
            env = envs[i]
            o = self._obs_row(flat, i) if flat is not None else rows[i]
            finals[i] = (o, infos[i])
            o, info = env.reset()
            infos[i] = info
            if flat is not None:
                self._set_obs_row(flat, i, o)
            else:
                rows[i] = o
        obs = self._from_flat(flat) if flat is not None else self._batch_obs(rows)
        if lists:
            return obs, rewards, terms, truncs, infos, finals
        return obs, rewards, terms, truncs, (batched_infos if batched_infos is not None
                                             else self._batch_infos(infos)), finals

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One ``rgb_array`` frame per robot (None without a render mode)."""
        if self.render_mode is None:
            return None
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs: Any) -> None:
        """Close every robot's env."""
        for env in self.envs:
            env.close()

    def _share(self, env: DMARMEnv, first: DMARMEnv, view: Any) -> None:
        """Give ``env`` the shared frozen map: its ``view`` (:func:`~dmarm_gym.memory.batched.shared_views`)
        and ``first``'s config, planner and plans. A vector env of a subclass whose envs keep more
        map-derived state (other planners) extends this."""
        env.config = first.config   # the same config (memory_path included)
        env.memory = view
        env.planner = first.planner   # the frozen map's graph, never rebuilt
        if hasattr(first, "_plan_cache"):
            env._plan_cache = first._plan_cache   # plans on that graph, shared too

    # ------------------------------------------------------------------ stepping
    def _batched(self) -> bool:
        """True if the robots' env class runs ``DMARMEnv._control_step`` (the phases this vector
        env batches); a class that overrides it is stepped robot by robot with its own method."""
        return type(self.envs[0])._control_step is DMARMEnv._control_step

    def _control_step(self, active: list[int], modes: list[int], accs: list[Any]) -> list[int]:
        """One control step of the robots in ``active``; return those whose env step goes on."""
        envs = self.envs
        if not self._batched():
            return [i for i in active if not envs[i]._control_step(modes[i], accs[i])]
        for i in active:
            envs[i]._before_control_step()
        cmds = self._commands(active, modes)
        worlds = [envs[i].world for i in active]
        speeds = [w.velocity[0] for w in worlds]
        if self.batch_world:
            from dmarm_gym.world.batched import step_worlds

            sinfos = step_worlds(worlds, cmds, self._laser_batch, self._people_batch)
        else:
            sinfos = [w.step(v, omega) for w, (v, omega) in zip(worlds, cmds, strict=True)]
        labels = [envs[i]._after_world_step(accs[i], si, sp)
                  for i, si, sp in zip(active, sinfos, speeds, strict=True)]
        due = [j for j, i in enumerate(active) if envs[i]._memory_due()]
        if len(due) == len(active):
            results = self._memory_steps(active, worlds, labels)
        else:   # robots whose memory does not step this control step keep their last result
            results = [envs[i]._last for i in active]
            if due:
                stepped = self._memory_steps([active[j] for j in due], [worlds[j] for j in due],
                                             [labels[j] for j in due])
                for j, r in zip(due, stepped, strict=True):
                    results[j] = r
        return [i for i, r in zip(active, results, strict=True) if not envs[i]._after_memory_step(accs[i], r)]

    def _commands(self, active: list[int], modes: list[int]) -> list[tuple[float, float]]:
        """``[envs[i]._control_command(modes[i]) for i in active]``: robots that keep
        ``DMARMEnv._control_command`` get their behaviour commands in one batched call
        (:func:`dmarm_gym.control.batched.commands`, the same values)."""
        envs = self.envs
        if len(active) < 2 or type(envs[active[0]])._control_command is not DMARMEnv._control_command:
            return [envs[i]._control_command(modes[i]) for i in active]
        from dmarm_gym.control.batched import commands

        goals = [envs[i]._steer_goal() for i in active]
        return commands([envs[i].behaviours for i in active], [modes[i] for i in active],
                        [envs[i].world._ranges for i in active], [envs[i]._angles for i in active],
                        [g[0] for g in goals], [g[1] for g in goals])

    def _memory_steps(self, ids: list[int], worlds: list[Any], labels: list[str | None]) -> list[Any]:
        """The memory step of robots ``ids`` (one batched search per layer on a shared map)."""
        envs = self.envs
        if self.share_map:
            from dmarm_gym.memory.batched import frozen_step_batch

            X = np.stack([w.features() for w in worlds])
            return frozen_step_batch([envs[i].memory for i in ids], X, threads=self.threads)
        learn = bool(self.config["learn"])
        return [envs[i].memory.step(w.features(), label=lab, pose=w.pose, learn=learn)
                for i, w, lab in zip(ids, worlds, labels, strict=True)]

    def _limit_blas(self) -> None:
        """Set the BLAS thread count once (threadpoolctl; re-entering it per step costs more
        than a step). The limit is process-wide and stays after the env is closed."""
        if self._blas_threads is not None and self._blas_limit is None:
            from threadpoolctl import threadpool_limits

            self._blas_limit = threadpool_limits(limits=self._blas_threads, user_api="blas")

    # ------------------------------------------------------------------ helpers
    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(n)]
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must have one entry per env ({n}), got {len(seeds)}")
            return [None if s is None else int(s) for s in seeds]
        raise TypeError(f"seed must be None, an int or a sequence of ints, got {type(seed).__name__}")

    def _check_actions(self, actions: Any) -> list[int]:
        a = np.asarray(actions)
        if a.shape != (self.num_envs,):
            a = a.reshape(-1) if a.size == self.num_envs else a
        if a.shape != (self.num_envs,):
            raise ValueError(f"actions must have shape ({self.num_envs},), got {np.shape(actions)}")
        if a.dtype.kind not in "iu":
            raise TypeError(f"actions must be integers, got dtype {a.dtype}")
        return [env._check_action(int(x)) for env, x in zip(self.envs, a.tolist(), strict=True)]

    def _observe_batchable(self, vo: Any) -> bool:
        """:func:`~dmarm_gym.envs.vector_observation.observe_batchable` of the robots, checked
        again only when a robot's observation layout objects were replaced (a new config)."""
        key = [e._sector_starts for e in self.envs] + [e.spec_obs for e in self.envs]
        got = self._obs_check
        if got is None or len(got[0]) != len(key) or any(a is not b for a, b in zip(got[0], key, strict=True)):
            got = (key, vo.observe_batchable(self.envs))
            self._obs_check = got
        return got[1]

    def _obs_row(self, flat: np.ndarray, i: int) -> Any:
        """Robot ``i``'s observation from the stacked flat ones (a copy, in the single env's form)."""
        row = flat[i].copy()
        if self._flat:
            return row
        return {k: row[s] for k, s in self.envs[0].spec_obs.slices.items()}

    def _set_obs_row(self, flat: np.ndarray, i: int, obs: Any) -> None:
        """Write a single env's observation into row ``i`` of the stacked flat ones."""
        if self._flat:
            flat[i] = obs
        else:
            for k, s in self.envs[0].spec_obs.slices.items():
                flat[i, s] = obs[k]

    def _from_flat(self, flat: np.ndarray) -> Any:
        """The batched observation from the stacked flat ones (Dict: one contiguous array per key)."""
        if self._flat:
            return flat
        return {k: np.ascontiguousarray(flat[:, s]) for k, s in self.envs[0].spec_obs.slices.items()}

    def _unbatch_obs(self, obs: Any) -> list[Any]:
        """The per-robot observations of a batched one (rows; Dict: one dict of rows per robot)."""
        if self._flat:
            return list(obs)
        return [{k: v[i] for k, v in obs.items()} for i in range(self.num_envs)]

    def _batch_obs(self, obs: list[Any]) -> Any:
        if self._flat:
            return np.stack(obs)
        return {k: np.stack([o[k] for o in obs]) for k in self.single_observation_space.spaces}

    def _batch_infos(self, infos: list[dict[str, Any]]) -> dict[str, Any]:
        """The infos in Gymnasium's vector form (``VectorEnv._add_info``: one array and one
        ``_key`` mask per key, dicts recursively), built key by key when all robots report the
        same keys (the env always does; ``_add_info`` per robot costs more than a step)."""
        stacked = _stack_infos(infos, self.num_envs)
        if stacked is not None:
            return stacked
        out: dict[str, Any] = {}
        for i, info in enumerate(infos):
            out = self._add_info(out, info, i)
        return out

    def memory_nbytes(self) -> int:
        """Bytes held by the robots' maps (a shared map counted once)."""
        seen: set[int] = set()
        total = 0
        for env in self.envs:
            for layer in (env.memory.wm, env.memory.em, env.memory.sm):
                key = id(layer._S)
                if key in seen:
                    total += layer.context.nbytes
                    continue
                seen.add(key)
                total += layer.nbytes()
        return int(total)


def _stack_infos(infos: list[dict[str, Any]], n: int) -> dict[str, Any] | None:
    """``_add_info`` over all ``infos`` at once, or None if their keys differ."""
    keys = list(infos[0])
    if any(list(info) != keys for info in infos[1:]):
        return None
    mask = np.ones(n, dtype=np.bool_)
    out: dict[str, Any] = {}
    for key in keys:
        vals = [info[key] for info in infos]
        v0 = vals[0]
        if isinstance(v0, dict):
            if not all(isinstance(v, dict) for v in vals):
                return None
            arr: Any = _stack_infos(vals, n)
            if arr is None:
                return None
        else:
            arr = leaf_array(vals, n)
        out[key] = arr
        out[f"_{key}"] = mask.copy()
    return out


class DMARMNavVectorEnv(DMARMVectorEnv):
    """Vector entry point of ``DMARMNav-v0`` (a frozen map: always shared).

    Each robot has its own goal, start, plan follower, planner tier and memory clock
    (``memory_interval``: robots whose memory does not step in a control step keep their last
    result, as the single env does); the map's planners (read-only graphs whose memoised
    shortest-path trees depend only on the graph and the goal node) and the per-node rules are
    shared, like the map itself.
    """

    env_class = DMARMNavEnv

    def _share(self, env: DMARMEnv, first: DMARMEnv, view: Any) -> None:
        super()._share(env, first, view)
        for name in ("learned", "full_planner", "nav_planner", "_tiers", "_node_rules", "_node_corridor"):
            setattr(env, name, getattr(first, name))


class DMARMNavWingsVectorEnv(DMARMNavVectorEnv):
    """Vector entry point of ``DMARMNavWings-v0``."""

    env_class = DMARMNavWingsEnv


class DMARMOfficeVectorEnv(DMARMVectorEnv):
    """Vector entry point of ``DMARMOffice-v0``."""

    env_class = DMARMOfficeEnv


class DMARMOfficeBVectorEnv(DMARMVectorEnv):
    """Vector entry point of ``DMARMOfficeB-v0``."""

    env_class = DMARMOfficeBEnv
