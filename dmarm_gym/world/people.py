"""A cheap pedestrian model: people walk between mutually visible goal points of their group.

Each person walks straight to a goal at its own speed, dwells there for a random time, then
picks a random goal visible from it (the floor file precomputes the links). A short-range
push away from walls, furniture and other people keeps them off obstacles when the physics
(robot contacts) knocks them off their line. Everything is vectorised over people.
"""

from __future__ import annotations

import numpy as np

from dmarm_gym.world.floor import Floor
from dmarm_gym.world.geometry import point_segment_distance

ARRIVE_RADIUS = 0.15
"""A person has reached its goal within this distance (m)."""

PUSH_RANGE = 0.15
"""Extra distance beyond a person's radius over which obstacles push it away (m)."""


class People:
    """State and desired velocities of all pedestrians of a floor.

    :param floor: the floor whose ``people`` groups are spawned.
    :param rng: generator used for spawning and for every later random choice.
    :param counts: optional {group name: count} overriding the floor's count ranges.
    :param avoid: (x, y) point spawns keep clear of (the robot's dock), with ``avoid_radius``.
    """

    def __init__(self, floor: Floor, rng: np.random.Generator,
                 counts: dict[str, int] | None = None,
                 avoid: tuple[float, float] | None = None, avoid_radius: float = 1.0) -> None:
        self.rng = rng
        self.groups = floor.people
        group, goal, speed = [], [], []
        for gi, g in enumerate(self.groups):
            n = counts[g.name] if counts and g.name in counts else int(
                rng.integers(g.count[0], g.count[1] + 1))
            ok = np.arange(len(g.goals))
            if avoid is not None:
                far = np.hypot(g.goals[:, 0] - avoid[0], g.goals[:, 1] - avoid[1]) > avoid_radius
                ok = ok[far]
            if n > len(ok):
                raise ValueError(f"people group {g.name!r}: {n} people but only {len(ok)} "
                                 f"free goal points to spawn them on")
            start = rng.choice(ok, size=n, replace=False)
            group += [gi] * n
            goal += [int(s) for s in start]
            speed += list(rng.uniform(g.speed[0], g.speed[1], n))
        self.n = len(group)
        self.group = np.array(group, dtype=np.int64)
        self.radius = np.array([self.groups[g].radius for g in group], dtype=np.float64)
        self.texture = np.array([self.groups[g].texture for g in group], dtype=np.int64)
        self.speed = np.array(speed, dtype=np.float64)
        self.goal = np.array(goal, dtype=np.int64)
        self.start_positions = np.array(
            [self.groups[g].goals[k] for g, k in zip(group, goal, strict=True)], dtype=np.float64
        ).reshape(self.n, 2)
        # Start dwelling for a random part of the dwell range so people do not move in step.
        self.dwell = np.array([rng.uniform(*self.groups[g].dwell) for g in group])
        self.target = self.start_positions.copy()
        self.leg_time = np.zeros(self.n)

    def _next_goal(self, i: int, pos: np.ndarray) -> None:
        g = self.groups[self.group[i]]
        k = int(self.rng.choice(g.links[self.goal[i]]))
        self.goal[i] = k
        self.target[i] = g.goals[k]
        dist = float(np.hypot(*(g.goals[k] - pos)))
        self.leg_time[i] = 2.0 * dist / self.speed[i] + 3.0

    def velocities(self, pos: np.ndarray, dt: float, seg_a: np.ndarray,
                   seg_b: np.ndarray) -> np.ndarray:
        """Advance timers by ``dt`` and return the desired (n, 2) velocities at ``pos``."""
        if self.n == 0:
            return np.zeros((0, 2))
        to = self.target - pos
        dist = np.hypot(to[:, 0], to[:, 1])
        self.leg_time -= dt
        arrived = dist < ARRIVE_RADIUS
        self.dwell = np.where(arrived, self.dwell - dt, self.dwell)
        for i in np.flatnonzero((arrived & (self.dwell <= 0.0)) | (~arrived & (self.leg_time < 0))):
            self._next_goal(int(i), pos[i])
            self.dwell[i] = self.rng.uniform(*self.groups[self.group[i]].dwell)
        to = self.target - pos
        dist = np.hypot(to[:, 0], to[:, 1])
        walking = dist >= ARRIVE_RADIUS
        scale = np.where(walking, np.minimum(self.speed, dist / dt) / np.maximum(dist, 1e-9), 0.0)
        vel = to * scale[:, None]
        # Push away from static obstacles closer than radius + PUSH_RANGE.
        d = point_segment_distance(pos, seg_a, seg_b)
        near = d < (self.radius + PUSH_RANGE)[:, None]
        if near.any():
            for i, j in zip(*np.nonzero(near), strict=True):
                e = seg_b[j] - seg_a[j]
                s = np.clip(np.dot(pos[i] - seg_a[j], e) / np.dot(e, e), 0.0, 1.0)
                away = pos[i] - (seg_a[j] + s * e)
                vel[i] += away / max(d[i, j], 1e-6) * (self.radius[i] + PUSH_RANGE - d[i, j]) / dt * 0.5
        if self.n > 1:
            diff = pos[:, None, :] - pos[None, :, :]
            dd = np.hypot(diff[..., 0], diff[..., 1]) + np.eye(self.n) * 1e9
            gap = self.radius[:, None] + self.radius[None, :] + PUSH_RANGE - dd
            push = np.where(gap > 0.0, gap / np.maximum(dd, 1e-6), 0.0)
            vel += (diff * push[..., None]).sum(axis=1) * 0.5 / dt * 0.5
        speed = np.hypot(vel[:, 0], vel[:, 1])
        cap = np.maximum(self.speed, 1e-9)
        vel *= np.minimum(1.0, cap / np.maximum(speed, 1e-12))[:, None]
        return vel
