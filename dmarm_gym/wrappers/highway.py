"""highway-env helpers for :class:`DMARMWrapper`: a lidar env factory, labels and poses.

highway-env's ``LidarObservation`` casts its beams in the *world* frame (beam 0 points along
the road's +x axis whatever the ego heading) and only sees vehicles and objects, never road
edges or lane markings. Its pattern therefore describes the traffic around the ego vehicle,
not the place on the road: the same pattern recurs kilometres apart. A DM-ARM memory fed with
it builds a map of traffic situations; the location an episodic neuron stores is an average
over many road positions, meaningful across the road (lane offset ``y``) at best, not along it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

#: Default speed band edges (m/s) and names for :class:`SpeedBand`.
SPEED_EDGES: tuple[float, ...] = (22.5, 27.5)
SPEED_NAMES: tuple[str, ...] = ("slow", "cruise", "fast")


def make_highway_lidar_env(
    cells: int = 16,
    maximum_range: float = 60.0,
    config: dict[str, Any] | None = None,
    env_id: str = "highway-fast-v0",
    render_mode: str | None = None,
) -> gym.Env:
    """Make a highway-env environment observed through ``LidarObservation``.

    :param cells: Number of lidar sectors (the observation is ``(cells, 2)``: distance and
        relative speed along the beam, both divided by ``maximum_range``).
    :param maximum_range: Lidar range in metres.
    :param config: Extra highway-env config merged over the observation config.
    :param env_id: A registered highway-env id.
    :param render_mode: Passed to ``gymnasium.make``.
    :return: The env made by ``gymnasium.make``.
    """
    import highway_env  # noqa: F401  (registers the highway-env ids)

    if isinstance(cells, bool) or not isinstance(cells, (int, np.integer)) or cells < 1:
        raise ValueError(f"cells must be a positive int, got {cells!r}")
    if not np.isfinite(maximum_range) or maximum_range <= 0:
        raise ValueError(f"maximum_range must be finite and positive, got {maximum_range!r}")
    full: dict[str, Any] = {
        "observation": {
            "type": "LidarObservation",
            "cells": int(cells),
            "maximum_range": float(maximum_range),
            "normalize": True,
        }
    }
    if config:
        if "observation" in config:
            raise ValueError("config must not override 'observation' (use cells/maximum_range)")
        full.update(config)
    return gym.make(env_id, config=full, render_mode=render_mode)


class SpeedBand:
    """Label function ``(obs, info) -> str``: the ego speed band, from ``info["speed"]``.

    :param edges: Increasing band edges in m/s (``len(names) - 1`` of them).
    :param names: Band names, slowest first; these are the memory's labels.
    """

    def __init__(
        self,
        edges: Sequence[float] = SPEED_EDGES,
        names: Sequence[str] = SPEED_NAMES,
    ) -> None:
        edges_arr = np.asarray(edges, dtype=np.float64).reshape(-1)
        names = tuple(names)
        if len(names) != edges_arr.size + 1:
            raise ValueError(
                f"SpeedBand needs len(names) == len(edges) + 1, got {len(names)} names and "
                f"{edges_arr.size} edges"
            )
        if not np.all(np.isfinite(edges_arr)) or np.any(np.diff(edges_arr) <= 0):
            raise ValueError(f"SpeedBand edges must be finite and increasing, got {edges!r}")
        if len(set(names)) != len(names) or not all(isinstance(n, str) for n in names):
            raise ValueError(f"SpeedBand names must be distinct strings, got {names!r}")
        self.edges = edges_arr
        self.names = names

    def __call__(self, obs: Any, info: dict) -> str | None:
        """The band of ``info["speed"]``, or ``None`` if the info has no finite speed."""
        speed = info.get("speed")
        if speed is None or not np.isfinite(speed):
            return None
        return self.names[int(np.searchsorted(self.edges, float(speed), side="right"))]


def ego_pose(env: gym.Env, obs: Any, info: dict) -> tuple[float, float, float]:
    """Pose function: the ego vehicle's ``(x, y, heading)`` in the road frame (metres, rad)."""
    vehicle = env.unwrapped.vehicle
    x, y = (float(v) for v in vehicle.position)
    return x, y, float(vehicle.heading)


def ego_lane(env: gym.Env) -> int:
    """Index of the lane the ego vehicle is in (0 = leftmost)."""
    return int(env.unwrapped.vehicle.lane_index[2])


def lidar_bounds(
    cells: int = 16, maximum_range: float = 60.0, max_relative_speed: float = 20.0
) -> tuple[np.ndarray, np.ndarray]:
    """``input_bounds`` for a normalised ``LidarObservation`` of ``cells`` sectors.

    The space declares ``[-1, 1]`` for both channels, but distances are in ``[0, 1]`` and
    relative speeds rarely exceed ``max_relative_speed`` m/s; these tighter bounds spread the
    memory input over its range.

    :return: ``(low, high)``, each of shape ``(2 * cells,)`` in the flattened (cell-major) order.
    """
    if max_relative_speed <= 0 or maximum_range <= 0:
        raise ValueError("maximum_range and max_relative_speed must be positive")
    v = min(float(max_relative_speed) / float(maximum_range), 1.0)
    low = np.tile([0.0, -v], int(cells))
    high = np.tile([1.0, v], int(cells))
    return low, high
