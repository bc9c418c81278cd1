"""Gymnasium environments: choose the robot's behaviour mode from DM-ARM's semantic map.

One episode is one traverse of the floor's route (study -> corridor -> rest -> back to the
dock). Every control step (0.1 s) the chosen fuzzy behaviour drives the robot, the world steps,
and the DM-ARM memory is fed ``world.features()``, the true pose and, sparsely, a place label
parsed from a simulated speech-to-text utterance. The memory persists across episodes
(continual learning) and is consolidated by replay when the robot docks.

See ``docs/env.md`` for the observation entries, the reward and the configuration keys.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from dmarm_gym.envs.config import (
    COLLISION_KINDS,
    FLOOR_SLOW_PLACES,
    FrozenConfig,
    default_config,
    validate_config,
)
from dmarm_gym.envs.labels import UtteranceGenerator, parse_utterance
from dmarm_gym.envs.observation import MEMORY_KEYS, ObservationSpec
from dmarm_gym.envs.route import RouteTracker
from dmarm_gym.envs.step import StepStats, reward_terms, total_reward
from dmarm_gym.navigation.planner import Polyline, TopoPlanner

__all__ = ["DMARMEnv", "DMARMOfficeBEnv", "DMARMOfficeEnv"]

_TWO_PI = 2.0 * math.pi
#: path locations searched for the pure-pursuit carrot (the path starts near the robot)
_PLAN_WINDOW = 48
#: plans kept by ``_plan`` (keyed by graph version, start node and route target; cleared when full)
_PLAN_CACHE_SIZE = 4096


def _wrap(angle: float) -> float:
    return (angle + math.pi) % _TWO_PI - math.pi


class DMARMEnv(gym.Env):
    """Behaviour switching on an office floor with a continually learned DM-ARM map.

    :param config: dict merged over :meth:`default_config` (unknown keys raise ``ValueError``).
    :param render_mode: None, ``"rgb_array"`` or ``"human"``.
    :param memory: a map to use instead of the one the config builds or loads (not copied;
        the vector env gives each robot a view of its shared frozen map this way).

    Action: ``Discrete(3)``, a :class:`dmarm_gym.control.Mode` (0 obstacle avoidance,
    1 wall following, 2 fast speed) held for ``decision_interval`` control steps.
    Attributes ``memory`` (:class:`dmarm_gym.memory.DMARM`) and ``world``
    (:class:`dmarm_gym.world.World`) are public.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}
    #: floor used when the config does not name one
    default_floor = "office"

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """The default configuration of this environment (a fresh dict):
        :func:`dmarm_gym.envs.config.default_config` for :attr:`default_floor`."""
        return default_config(cls.default_floor)

    def __init__(self, config: dict[str, Any] | None = None, render_mode: str | None = None, *,
                 memory: Any = None) -> None:
        from dmarm_gym.control import Behaviours, Mode

        cfg = self._validated(config)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self._modes = tuple(Mode)
        self.behaviours = Behaviours()
        self.action_space = spaces.Discrete(len(self._modes))
        self._pending: tuple[FrozenConfig, dict[str, Any]] | None = None
        self._video: Any = None     # a RecordVideo fed at the control rate (set_record_video_wrapper)
        self._frame_sink: Any = None  # a callable given every frame between decisions (dmarm_gym.viewer)
        self._clock: Any = None     # throttles the human view to render_fps
        if memory is not None:
            from dmarm_gym.memory import DMARM

            if not isinstance(memory, DMARM):
                raise TypeError(f"memory must be None or a DMARM, got {type(memory).__name__}")
        parts = self._build(cfg, memory=memory)
        if memory is not None:
            self._check_memory(memory, parts["world"], "memory")
        self._install(cfg, parts)
        self.n_replays = 0
        self._last = None
        self._region: str | None = None
        self._reset_episode_state()

    # ------------------------------------------------------------------ setup
    def _validated(self, updates: Any, current: Mapping[str, Any] | None = None) -> FrozenConfig:
        """``updates`` merged over ``current`` (None: the defaults) and validated, read-only.

        A new ``floor`` without ``slow_places`` takes that floor's default slow places.
        """
        if updates is not None and not isinstance(updates, Mapping):
            validate_config(updates)  # raises the TypeError naming the argument
        updates = dict(updates or {})
        if current is None:
            base = default_config(updates.get("floor", self.default_floor))
        else:
            base = dict(current)
            if "floor" in updates and "slow_places" not in updates:
                base["slow_places"] = FLOOR_SLOW_PLACES.get(str(updates["floor"]), ())
        return FrozenConfig(validate_config(updates, base=base))

    def _build(self, cfg: Mapping[str, Any], world: Any = None, memory: Any = None) -> dict[str, Any]:
        """Everything the config determines, as attributes to install (world and memory are
        built unless given). Raises the config's errors before anything is changed."""
        from dmarm_gym.world import World

        if world is None:
            world = World(floor=cfg["floor"], config=cfg["world_config"], seed=0)
        floor = world.floor
        places: tuple[str, ...] = tuple(floor.place_names)
        dt = float(world.config["dt"])
        unknown = [p for p in cfg["slow_places"] if p not in places]
        if unknown:
            raise ValueError(
                f"config['slow_places'] has unknown place(s) {unknown}; floor "
                f"{floor.name!r} has {list(places)}"
            )
        if memory is None:
            memory = self._make_memory(cfg, world)
        angles = np.asarray(world.laser.angles, dtype=np.float64)
        n = angles.shape[0]
        k = min(cfg["laser_sectors"], n)
        spec = ObservationSpec(n_places=len(memory.labels), n_sectors=k)
        sl = spec.slices
        return {
            "world": world,
            "floor": floor,
            "places": places,
            "dt": dt,
            "_slow": frozenset(cfg["slow_places"]),
            "memory": memory,
            "_angles": angles,
            "_max_range": float(world.laser.max_range),
            "_sector_starts": np.linspace(0, n, k + 1).round().astype(np.int64)[:-1],
            "spec_obs": spec,
            "_obs_zero": {key: [0.0] * (sl[key].stop - sl[key].start) for key in spec.keys},
            "_obs_low": spec.flat_space.low.copy(),
            "_obs_high": spec.flat_space.high.copy(),
            "observation_space": spec.dict_space if cfg["observation"] == "dict" else spec.flat_space,
            "metadata": {**type(self).metadata, "render_fps": max(1, round(1.0 / dt))},  # control rate
            "route": RouteTracker(floor.route, floor.dock, cfg["waypoint_radius"], cfg["dock_radius"]),
            "speaker": UtteranceGenerator(
                places, cfg["label_rate"], dt, cfg["label_typo_prob"], cfg["label_garble_prob"]
            ),
        }

    def _install(self, cfg: FrozenConfig, parts: dict[str, Any]) -> None:
        """Make ``cfg`` and the pieces :meth:`_build` made from it current."""
        old_world = getattr(self, "world", None)
        new_memory = parts["memory"] is not getattr(self, "memory", None)
        self.config = cfg
        for name, value in parts.items():
            setattr(self, name, value)
        if old_world is not None and old_world is not self.world:
            old_world.close()
        self._plan_cache: dict[tuple, Polyline | None] = {}   # the config (plan_goal_radius) may differ
        if new_memory:
            self.planner = TopoPlanner(self.memory.to_networkx())
            self._graph_time = -math.inf
            self._graph_version = getattr(self, "_graph_version", -1) + 1
            self._graph_n_em = -1
            self._plan_key: tuple | None = None
            self._plan_path: Polyline | None = None
            self._graph_dirty = False

    def configure(self, config: Mapping[str, Any]) -> None:
        """Change the config (highway-env's ``configure``): validated now, applied at the next
        ``reset``, where the observation and action spaces are rebuilt.

        Updates accumulate until that reset. New ``floor`` / ``world_config`` values replace the
        world, new ``memory_*`` values (or a new floor) replace the map; other keys keep both.
        The world and the map are built here, so a bad floor or map file raises now.

        :raises TypeError: if ``config`` is not a dict or a value has the wrong type.
        :raises ValueError: on unknown keys or bad values (the message names the key).
        """
        current = self._pending[0] if self._pending is not None else self.config
        cfg = self._validated(config, current=current)
        new_world = any(cfg[k] != self.config[k] for k in ("floor", "world_config"))
        new_memory = new_world or any(
            cfg[k] != self.config[k] for k in ("memory_path", "memory_config", "memory_variant", "memory_seed")
        )
        parts = self._build(cfg, world=None if new_world else self.world,
                            memory=None if new_memory else self.memory)
        if self._pending is not None and self._pending[1]["world"] is not self.world \
                and self._pending[1]["world"] is not parts["world"]:
            self._pending[1]["world"].close()
        self._pending = (cfg, parts)

    @property
    def pending_config(self) -> dict[str, Any] | None:
        """The config :meth:`configure` set for the next reset (None: nothing pending)."""
        return None if self._pending is None else dict(self._pending[0])

    def _make_memory(self, cfg: Mapping[str, Any], world: Any) -> Any:
        from dmarm_gym.memory import DMARM

        path = cfg["memory_path"]
        places = tuple(world.floor.place_names)
        if path is None:
            memory = DMARM(
                input_dim=world.feature_dim,
                labels=places,
                config=cfg["memory_config"],
                variant=cfg["memory_variant"],
                seed=cfg["memory_seed"],
            )
            memory.meta["floor"] = world.floor.name  # saved with the map (navigate checks it)
            return memory
        if not os.path.isfile(path):
            raise ValueError(f"config['memory_path'] {os.fspath(path)!r} is not a file")
        memory = DMARM.load(path)
        self._check_memory(memory, world, "config['memory_path']: the saved map")
        return memory

    @staticmethod
    def _check_memory(memory: Any, world: Any, what: str) -> None:
        """Raise if ``memory`` does not fit ``world``'s features and places (``what`` names it)."""
        from dmarm_gym.memory import DMARM

        if not isinstance(memory, DMARM):
            raise TypeError(f"{what} must be a DMARM, got {type(memory).__name__}")
        if memory.input_dim != world.feature_dim:
            raise ValueError(
                f"{what} has input_dim={memory.input_dim} but floor "
                f"{world.floor.name!r} produces {world.feature_dim} features"
            )
        places = tuple(world.floor.place_names)
        if set(memory.labels) != set(places):
            raise ValueError(
                f"{what}'s labels {list(memory.labels)} differ from "
                f"the places of floor {world.floor.name!r}: {list(places)}"
            )

    def _reset_tallies(self) -> None:
        """The per-episode state every DM-ARM env keeps: flags, return, mode, counts."""
        self._episode_over = False  # terminated or truncated was returned (step-after-end guard)
        self._episode_return = 0.0
        self._last_reward = 0.0
        self._serious = False
        self._mode: int | None = None
        self._steps = 0
        self._inserted = [0.0, 0.0, 0.0]
        self._episode_collisions = dict.fromkeys(COLLISION_KINDS, 0)
        self._episode_at_fault = dict.fromkeys(COLLISION_KINDS, 0)

    def _reset_episode_state(self) -> None:
        self._reset_tallies()
        self._replayed_at_dock = False
        self._prev_remaining = self.route.remaining(*self.world.pose[:2])
        self._plan_ok = False
        self._plan_wp: np.ndarray | None = None

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Start a traverse: robot on the dock, people re-spawned; the map is kept.

        :param seed: seeds the episode (world, utterances); None continues the random stream.
        :param options: None or a dict; ``{"config": {...}}`` is :meth:`configure` before the
            reset (highway-env's convention). Other keys are ignored.
        """
        super().reset(seed=seed)
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be None or a dict, got {type(options).__name__}")
        if options and options.get("config") is not None:
            self.configure(options["config"])
        if self._pending is not None:
            cfg, parts = self._pending
            self._pending = None
            self._install(cfg, parts)
        self.world.reset(seed=int(self.np_random.integers(2**31 - 1)))
        self.memory.reset_context()
        self.route.reset()
        self.route.update(*self.world.pose[:2])
        self._reset_episode_state()
        self._region = self.world.region
        # recognise the dock view without learning, so the first observation reflects the map
        self._last = self.memory.step(self.world.features(), pose=self.world.pose, learn=False)
        self._refresh_graph(force=self._graph_dirty)
        obs = self._observe()
        if self.render_mode == "human":
            self.render()
        return obs, self._info(None)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Hold the chosen mode for ``decision_interval`` control steps.

        The shape of highway-env's ``AbstractEnv.step``: :meth:`_simulate` runs the control
        steps, then :meth:`_observe`, :meth:`_rewards` / :meth:`_reward`,
        :meth:`_is_terminated`, :meth:`_is_truncated` and :meth:`_info` read the result.

        :param action: an int in ``{0, 1, 2}`` (a :class:`dmarm_gym.control.Mode`).
        :return: ``(obs, reward, terminated, truncated, info)``.
        """
        if self._last is None:
            raise RuntimeError("call reset() before step()")
        mode = self._check_action(action)
        if self._episode_over and not getattr(self, "_warned_after_end", False):
            gym.logger.warn(  # Gymnasium's convention: undefined behaviour, warn once; no second replay
                "step() called after the episode ended (terminated or truncated); call reset() first")
            self._warned_after_end = True
        stats = self._simulate(mode)
        return self._step_result(stats)

    def _step_result(self, stats: StepStats) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Observation, reward, flags and info of the step :meth:`_simulate` ran."""
        obs = self._observe()
        reward, terminated, truncated, rewards = self._step_outcome(stats)
        info = self._info(stats, rewards=rewards, ended=terminated or truncated)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _step_outcome(self, stats: StepStats) -> tuple[float, bool, bool, dict[str, float]]:
        """The step's reward, flags and reward terms, after :meth:`_observe` (it updates the
        return and the end-of-episode flag; the vector env calls it after observing all robots)."""
        rewards = self._rewards(stats)
        reward = self._reward(rewards)
        self._last_reward = reward
        self._episode_return += reward
        terminated = self._is_terminated()
        truncated = self._is_truncated()
        self._episode_over = self._episode_over or terminated or truncated
        return reward, terminated, truncated, rewards

    # ------------------------------------------------------------------ step pieces
    def _control_step(self, mode: int, stats: StepStats) -> bool:
        """One control step (0.1 s): behaviour, world, utterance, memory, route; adds to ``stats``.

        Runs in phases (:meth:`_control_command`, :meth:`_after_world_step`,
        :meth:`_after_memory_step`) so that the vector env (``dmarm_gym.envs.vector``) can step
        the worlds and maps of many robots in lockstep between them.

        :return: True if the episode ended (terminated or truncated).
        """
        self._before_control_step()
        world = self.world
        v, omega = self._control_command(mode)
        speed_before = world.velocity[0]
        sinfo = world.step(v, omega)
        label = self._after_world_step(stats, sinfo, speed_before)
        if self._memory_due():
            r = self.memory.step(world.features(), label=label, pose=world.pose, learn=self.config["learn"])
        else:
            r = self._last
        return self._after_memory_step(stats, r)

    def _before_control_step(self) -> None:
        """Hook at the start of every control step (the vector env calls it too): nothing here."""

    def _memory_due(self) -> bool:
        """Whether the memory steps in this control step (called once per control step, after
        the world step; the vector env calls it too). Here: always; when False the step's
        memory result is the previous one (``_last``)."""
        return True

    def _control_command(self, mode: int) -> tuple[float, float]:
        """The behaviour's (v, omega) for the current scan and goal."""
        bearing, distance = self._steer_goal()
        return self.behaviours.command(mode, self.world.scan(), self._angles, bearing, distance)

    def _count_contacts(self, stats: StepStats, sinfo: Any, speed_before: float) -> None:
        """Add one world step's contacts to ``stats``: all of them, those the robot drove into
        (impact >= ``fault_speed``) and whether one was serious."""
        cfg = self.config
        for kind, count in sinfo.collisions.items():
            if count:
                stats.collisions[kind] = stats.collisions.get(kind, 0) + int(count)
                impact = self._impact_speed(kind, speed_before)
                if impact >= cfg["fault_speed"]:
                    stats.at_fault[kind] = stats.at_fault.get(kind, 0) + int(count)
                if kind in cfg["terminate_on"] and impact >= cfg["serious_speed"]:
                    stats.serious = True

    def _after_world_step(self, stats: StepStats, sinfo: Any, speed_before: float) -> str | None:
        """Contacts, speeding and the utterance of one world step; return the parsed label."""
        cfg = self.config
        world = self.world
        self._count_contacts(stats, sinfo, speed_before)
        self._region = sinfo.region
        if sinfo.region in self._slow:
            stats.speeding += max(0.0, abs(world.velocity[0]) - cfg["speed_limit"]) * self.dt
        utterance = self.speaker.maybe_utter(sinfo.region, self.np_random)
        label = None
        if utterance is not None:
            label = parse_utterance(utterance, self.places)
            stats.utterance = utterance
            if label is not None:
                stats.label = label
        return label

    def _after_memory_step(self, stats: StepStats, r: Any) -> bool:
        """The memory's result and the route progress of one control step; True if the episode
        ended (terminated or truncated)."""
        self._last = r
        stats.inserted[0] += r.wm_inserted
        stats.inserted[1] += r.em_inserted
        stats.inserted[2] += r.sm_inserted
        pose = self.world.pose
        route = self.route
        route.update(pose[0], pose[1])
        remaining = route.remaining(pose[0], pose[1])
        stats.progress += self._prev_remaining - remaining
        self._prev_remaining = remaining
        stats.n_steps += 1
        self._steps += 1
        if stats.serious:
            self._serious = True
        return self._is_terminated() or self._is_truncated()

    def _simulate(self, mode: int) -> StepStats:
        """Run ``mode`` for up to ``decision_interval`` control steps, then update the episode
        state: tallies, novelty shares, replay at the dock, the planner's graph.

        Stops early when the episode terminates (docked, serious collision) or is truncated.
        """
        stats = self._begin_simulate()
        n = self.config["decision_interval"]
        for i in range(n):
            if self._control_step(mode, stats):
                break
            if i + 1 < n:
                self._intermediate_frame()
        self._end_simulate(mode, stats)
        return stats

    def _begin_simulate(self) -> StepStats:
        """Fresh totals for the control steps of one env step."""
        self._serious = False
        return StepStats()

    def _end_simulate(self, mode: int, stats: StepStats) -> None:
        """After the control steps: tallies, novelty shares, replay at the dock, the graph."""
        cfg = self.config
        learn = cfg["learn"]
        if learn:  # edges and stored locations change even without insertions
            self._graph_dirty = True
        n = stats.n_steps
        self._inserted = [stats.inserted[0] / n, stats.inserted[1] / n, stats.inserted[2] / n]  # shares
        self._mode = int(mode)
        for kind, count in stats.collisions.items():
            self._episode_collisions[kind] += count
        for kind, count in stats.at_fault.items():
            self._episode_at_fault[kind] += count
        if self.route.done and learn and cfg["replay_on_dock"] and not self._replayed_at_dock:
            stats.replayed = int(self.memory.replay(sweeps=cfg["replay_sweeps"]))
            self._replayed_at_dock = True  # once per episode, even if stepped after the end
            self.n_replays += 1
            self._graph_dirty = True
        self._refresh_graph(force=stats.replayed > 0)

    def _rewards(self, stats: StepStats) -> dict[str, float]:
        """The weighted reward terms of the step (``info["rewards"]``; they sum to the reward)."""
        return reward_terms(stats, self.config, self.dt)

    def _reward(self, rewards: dict[str, float]) -> float:
        """The step's reward: the sum of the terms of :meth:`_rewards`."""
        return total_reward(rewards)

    def _is_terminated(self) -> bool:
        """Docked, or a serious collision in the last step."""
        return bool(self.route.done or self._serious)

    def _is_truncated(self) -> bool:
        """Out of time (``max_episode_time``) without terminating."""
        return (not self._is_terminated()) and self.world.time >= self.config["max_episode_time"] - 1e-9

    def render(self) -> np.ndarray | None:
        """Draw the floor with the memory graph overlaid and a status bar below it (time, mode,
        place belief, goal, neurons, reward); ``rgb_array``: (H, W, 3) uint8.

        ``"human"`` shows every control step, throttled to ``metadata["render_fps"]`` (the
        control rate, real time). Rendering reads the state only: episodes are the same with
        or without it.
        """
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to the constructor")
            return None
        frame = self.world.render(mode=self.render_mode, memory_graph=self.planner.graph,
                                  status=self.status_lines())
        if self.render_mode == "human":
            if self._clock is None:
                import pygame

                self._clock = pygame.time.Clock()
            self._clock.tick(self.metadata["render_fps"])
        return frame

    def status_lines(self) -> list[str]:
        """The status bar's text: time, mode, place belief, goal, neurons, reward."""
        from dmarm_gym.control import Mode

        r = self._last
        mode = "-" if self._mode is None else Mode(self._mode).name.lower()
        if r is None or r.label is None:
            place = "place: unknown"
        else:
            place = f"place: {r.label} ({float(r.confidence):.2f})"
        route = self.route
        goal_region = self.floor.region_at(*route.target[:2]) or "dock"
        goal = "docked" if route.done else f"goal: waypoint {route.index + 1}/{len(route.targets)} ({goal_region})"
        if self._plan_ok:
            goal += ", map plan"
        n = self.memory.n_neurons
        return [
            f"t {self.world.time:6.1f} s   mode: {mode}   {place}   region: {self._region or '-'}",
            f"{goal}   neurons W/E/S {n['working']}/{n['episodic']}/{n['semantic']}   "
            f"reward {self._last_reward:+.2f}   return {self._episode_return:+.2f}",
        ]

    def set_record_video_wrapper(self, wrapper: Any) -> None:
        """Feed ``wrapper`` (a ``gymnasium.wrappers.RecordVideo`` around this env) one frame per
        control step, at the control rate, as highway-env does; without it RecordVideo gets
        one frame per decision."""
        self._video = wrapper
        wrapper.frames_per_sec = self.metadata["render_fps"]

    def _intermediate_frame(self) -> None:
        """A frame between the decisions: the human view, or a frame for the video recorder."""
        if self.render_mode == "human":
            self.render()
        elif self._video is not None and getattr(self._video, "recording", False):
            self._video._capture_frame()
        elif self._frame_sink is not None:
            self._frame_sink(self.render())

    def close(self) -> None:
        """Close the render window (safe to call twice)."""
        self.world.close()

    # ------------------------------------------------------------------ helpers
    def _check_action(self, action: Any) -> int:
        if type(action) is int and 0 <= action < len(self._modes):
            return action
        if isinstance(action, np.ndarray):
            if action.size != 1:
                raise ValueError(f"action must be a single mode, got array of shape {action.shape}")
            action = action.reshape(()).item()
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            raise TypeError(f"action must be an int in [0, {len(self._modes) - 1}], got {action!r}")
        if not 0 <= int(action) < len(self._modes):
            raise ValueError(f"action must be in [0, {len(self._modes) - 1}], got {action}")
        return int(action)

    def _impact_speed(self, kind: str, speed: float) -> float:
        """The robot's own speed towards what it hit (m/s): its forward speed times the cosine of
        the bearing of the nearest person (for "person" contacts; walls/furniture: the speed).

        A person walking into the back or side of the robot, or into a robot that stands still,
        gives an impact speed <= 0: such contacts are counted but not the robot's fault.
        """
        if kind != "person":
            return abs(speed)
        people = self.world.people_positions
        if people.shape[0] == 0:
            return abs(speed)
        x, y, th = self.world.pose
        i = int(np.argmin((people[:, 0] - x) ** 2 + (people[:, 1] - y) ** 2))
        bearing = math.atan2(people[i, 1] - y, people[i, 0] - x) - th
        return float(speed * math.cos(bearing))

    def _robot_frame(self, target: np.ndarray) -> tuple[float, float]:
        x, y, th = self.world.pose
        dx, dy = float(target[0]) - x, float(target[1]) - y
        return _wrap(math.atan2(dy, dx) - th), math.hypot(dx, dy)

    def _steer_goal(self) -> tuple[float, float]:
        if self.config["goal_source"] == "plan" and self._plan_ok and self._plan_wp is not None:
            return self._robot_frame(self._plan_wp)
        return self._robot_frame(self.route.target)

    def _refresh_graph(self, force: bool = False) -> None:
        """Rebuild the planner's graph (``memory.to_networkx()`` is costly on large maps).

        Rebuilt when the episodic layer gained or lost neurons and ``replan_interval`` has
        passed, or when it only adapted (edges, stored locations) and ``graph_refresh`` has passed.
        """
        if not (force or self._graph_dirty):
            return
        now = self.world.time
        age = now - self._graph_time
        n_em = self.memory.n_neurons["episodic"]
        grown = n_em != self._graph_n_em
        if force or (grown and age >= self.config["replan_interval"]) or age >= self.config["graph_refresh"]:
            self.planner.update(self.memory.to_networkx())
            self._graph_time = now
            self._graph_n_em = n_em
            self._graph_version += 1
            self._graph_dirty = False

    def _plan(self) -> None:
        """Plan from the current episodic node towards the route target (sets ``_plan_*``).

        The path is cached per (graph version, start node, route target); each call then only
        walks the path for the next waypoint.
        """
        self._plan_ok, self._plan_wp = False, None
        r = self._last
        planner = self.planner
        if r is None or r.em_bmu < 0 or not planner.graph.number_of_nodes():
            return
        x, y, _ = self.world.pose
        start = r.em_bmu
        if start not in planner.graph:  # inserted after the last graph rebuild
            start = planner.nearest_node(r.location if r.location is not None else (x, y))
        key = (self._graph_version, start, self.route.index)
        if key != self._plan_key:
            self._plan_key = key
            cache = self._plan_cache     # paths by key (shared by the robots of a vector env)
            if key in cache:
                self._plan_path = cache[key]
            else:
                self._plan_path = None
                target = self.route.target
                goal = planner.nearest_node(target)
                goal_pos = None if goal is None else planner.position(goal)
                # plan only if the map has learned the place the route goes to
                if goal_pos is not None and math.hypot(*(goal_pos - target)) <= self.config["plan_goal_radius"]:
                    path = planner.plan_to_position(start, target)
                    points = None if path is None else planner.path_positions(path)[:_PLAN_WINDOW]
                    if points is not None and points.shape[0]:
                        self._plan_path = Polyline(points)
                if len(cache) >= _PLAN_CACHE_SIZE or (cache and next(iter(cache))[0] != key[0]):
                    cache.clear()          # full, or plans of an older graph
                cache[key] = self._plan_path
        line = self._plan_path
        if line is None:
            return
        lookahead = self.config["plan_lookahead"]
        wp = line.carrot(x, y, lookahead)
        if math.hypot(wp[0] - x, wp[1] - y) <= lookahead:
            wp = np.array(self.route.target, dtype=np.float64)  # at the goal node: head for the target
        self._plan_ok, self._plan_wp = True, wp

    def _waypoint_entry(self, target: np.ndarray) -> list[float]:
        bearing, distance = self._robot_frame(target)
        rng = self.config["waypoint_range"]
        return [math.sin(bearing), math.cos(bearing), min(distance, rng) / rng]

    def _observe(self) -> Any:
        # The entries are gathered as Python floats in key order and converted to float32 once
        # (the same rounding as assigning them into a float32 array).
        cfg = self.config
        world = self.world
        spec = self.spec_obs
        parts: dict[str, list[float]] = self._obs_zero.copy()
        ranges = world.scan()
        parts["laser"] = (np.minimum.reduceat(ranges, self._sector_starts) / self._max_range).tolist()
        v, omega = world.velocity
        parts["speed"] = [v / cfg["max_speed"], omega / cfg["max_turn_rate"]]
        if self._mode is not None:
            mode = [0.0] * len(self._modes)
            mode[self._mode] = 1.0
            parts["mode"] = mode
        x, y, _ = world.pose
        parts["progress"] = [self.route.fraction_done(x, y)]
        if cfg["use_memory_obs"]:
            r = self._last
            self._plan()
            parts["place_belief"] = np.asarray(r.label_belief, dtype=np.float64).tolist()
            parts["place_confidence"] = [float(r.confidence)]
            parts["activation"] = [float(r.wm_activation), float(r.em_activation), float(r.sm_activation)]
            parts["novelty"] = list(self._inserted)
            parts["plan_ok"] = [float(self._plan_ok)]
        else:
            self._plan_ok, self._plan_wp = False, None
        parts["waypoint"] = self._waypoint_entry(self._plan_wp if self._plan_ok else self.route.target)
        values: list[float] = []
        for k in spec.keys:
            values += parts[k]
        if len(values) != spec.size:
            raise RuntimeError(f"observation has {len(values)} values, expected {spec.size} (a bug)")
        flat = np.array(values, dtype=np.float32)
        total = sum(values)                         # NaN if any value is NaN (or inf - inf)
        if total != total and np.isnan(flat).any():
            sl = spec.slices
            bad = [k for k, s in sl.items() if np.isnan(flat[s]).any()]
            raise RuntimeError(f"observation entries {bad} are NaN (a bug: please report)")
        np.maximum(flat, self._obs_low, out=flat)   # np.clip without its wrapper cost
        np.minimum(flat, self._obs_high, out=flat)
        if cfg["observation"] == "flat":
            return flat
        return {k: flat[s] for k, s in spec.slices.items()}

    def _info(
        self, stats: StepStats | None, rewards: dict[str, float] | None = None, ended: bool = False
    ) -> dict[str, Any]:
        """The info dict; ``stats`` None after reset. ``is_success`` (docked) is set when the
        episode ends, ``rewards`` (the reward terms) after every step."""
        x, y, _ = self.world.pose
        zeros = dict.fromkeys(COLLISION_KINDS, 0)
        info = {
            "time": float(self.world.time),
            "region": self._region,
            "place": None if self._last is None else self._last.label,
            "docked": bool(self.route.done),
            "serious_collision": bool(self._serious),
            "route_fraction": self.route.fraction_done(x, y),
            "progress": 0.0 if stats is None else float(stats.progress),
            "collisions": zeros.copy() if stats is None else dict(stats.collisions),
            "episode_collisions": dict(self._episode_collisions),
            "at_fault": zeros.copy() if stats is None else dict(stats.at_fault),
            "episode_at_fault": dict(self._episode_at_fault),
            "plan_ok": bool(self._plan_ok),
            "utterance": None if stats is None else stats.utterance,
            "label": None if stats is None else stats.label,
            "replayed": 0 if stats is None else int(stats.replayed),
            "n_neurons": dict(self.memory.n_neurons),
        }
        if rewards is not None:
            info["rewards"] = dict(rewards)
        if ended:
            info["is_success"] = bool(self.route.done)
        return info

    @property
    def memory_obs_keys(self) -> tuple[str, ...]:
        """Observation entries derived from the map (zeroed when ``use_memory_obs`` is False)."""
        return MEMORY_KEYS


class DMARMOfficeEnv(DMARMEnv):
    """``DMARMOffice-v0``: the paper's office floor (study area, corridor, rest area)."""

    default_floor = "office"


class DMARMOfficeBEnv(DMARMEnv):
    """``DMARMOfficeB-v0``: the second floor ``office_b`` (lab, hallway, kitchen)."""

    default_floor = "office_b"
