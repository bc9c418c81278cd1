"""A cheap pedestrian model: people walk between mutually visible goal points of their group.

Each person walks straight to a goal at its own speed, dwells there for a random time, then
picks a random goal visible from it (links are precomputed when the floor loads, with a
person's radius of clearance). A short-range push keeps people apart; contacts with walls,
furniture and the robot are left to the physics. A leg that takes far too long (blocked)
is abandoned for the next goal. The per-step update is a compiled loop over people
(``_people_kernel``; the numpy version is kept as ``People.velocities_reference``).
"""

from __future__ import annotations

import math

import numpy as np

from dmarm_gym.world import _people_kernel
from dmarm_gym.world.floor import Floor

ARRIVE_RADIUS = 0.15
"""A person has reached its goal within this distance (m)."""

PUSH_RANGE = 0.15
"""Extra gap beyond the sum of two radii over which people push each other apart (m)."""


class People:
    """State and desired velocities of all pedestrians of a floor.

    :param floor: the floor whose ``people`` groups are spawned.
    :param rng: generator used for spawning and for every later random choice.
    :param counts: optional {group name: count} overriding the floor's count ranges.
    :param avoid: (x, y) point spawns keep clear of (the robot's dock), with ``avoid_radius``.
    :param attentive: probability that a person yields to the robot (see :meth:`velocities`).
    """

    def __init__(self, floor: Floor, rng: np.random.Generator,
                 counts: dict[str, int] | None = None,
                 avoid: tuple[float, float] | None = None, avoid_radius: float = 1.0,
                 attentive: float = 1.0) -> None:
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
        # Who looks where they walk (yields to a robot in front); drawn only when some are
        # inattentive, so the default (all attentive) leaves the random stream unchanged.
        self.attentive = (rng.random(self.n) < attentive if attentive < 1.0
                          else np.ones(self.n, dtype=bool))
        self.leg_time = np.zeros(self.n)
        self._reach = self.radius[:, None] + self.radius[None, :] + PUSH_RANGE
        self._self_gap = np.eye(self.n) * 1e9
        self._due = np.zeros(self.n, dtype=bool)

    def _next_goal(self, i: int, pos: np.ndarray) -> None:
        g = self.groups[self.group[i]]
        links = g.links[self.goal[i]]
        if not len(links):
            self.rng.choice(links)   # raises numpy's error for an empty choice, as before
        # rng.choice(links) is links[rng.integers(0, len(links))] (numpy's Generator.choice with
        # replace and no p draws exactly that), without its conversion and checks
        k = int(links[int(self.rng.integers(0, len(links)))])
        self.goal[i] = k
        self.target[i] = g.goals[k]
        d = g.goals[k] - pos
        dist = float(np.hypot(d[0], d[1]))
        self.leg_time[i] = 2.0 * dist / self.speed[i] + 3.0

    def velocities(self, pos: np.ndarray, dt: float, robot: tuple[float, float] | None = None,
                   robot_radius: float = 0.17, yield_gap: float = 0.0) -> np.ndarray:
        """Advance timers by ``dt`` and return the desired (n, 2) velocities at ``pos``.

        Compiled (``_people_kernel``); equal bit for bit to :meth:`velocities_reference`,
        whose docstring describes the model.
        """
        if self.n == 0:
            return np.zeros((0, 2))
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        dt = float(dt)
        due = self._due
        if _people_kernel.advance_timers(self.target, pos, dt, ARRIVE_RADIUS, self.leg_time,
                                         self.dwell, due):
            for i in due.nonzero()[0].tolist():
                self._next_goal(i, pos[i])
                self.dwell[i] = self.rng.uniform(*self.groups[self.group[i]].dwell)
        vel = np.empty((self.n, 2))
        rx, ry = (math.nan, math.nan) if robot is None else (float(robot[0]), float(robot[1]))
        _people_kernel.desired_velocities(
            self.target, pos, dt, ARRIVE_RADIUS, self.speed, self._reach, self._self_gap,
            self.radius, self.attentive, rx, ry, float(robot_radius), float(yield_gap), vel)
        return vel

    def velocities_reference(self, pos: np.ndarray, dt: float,
                             robot: tuple[float, float] | None = None,
                             robot_radius: float = 0.17, yield_gap: float = 0.0) -> np.ndarray:
        """Advance timers by ``dt`` and return the desired (n, 2) velocities at ``pos``.

        Walls and furniture need no steering term: every goal link keeps a person's radius of
        clearance, and the physics (contacts) handles the rest.

        :param robot: robot position; with ``yield_gap > 0`` a person whose walking direction
            points within 60 degrees of the robot stops while the gap between them is below
            ``yield_gap`` metres, if the person is attentive (people see a robot in front of
            them, not beside or behind; inattentive ones walk on).
        """
        if self.n == 0:
            return np.zeros((0, 2))
        to = self.target - pos
        dist = np.hypot(to[:, 0], to[:, 1])
        self.leg_time -= dt
        arrived = dist < ARRIVE_RADIUS
        np.subtract(self.dwell, dt, out=self.dwell, where=arrived)
        # Dwell over at the goal, or the leg is taking far too long: next goal.
        done = (np.where(arrived, self.dwell, self.leg_time) <= 0.0).nonzero()[0]
        if len(done):
            for i in done.tolist():
                self._next_goal(i, pos[i])
                self.dwell[i] = self.rng.uniform(*self.groups[self.group[i]].dwell)
            to = self.target - pos
            dist = np.hypot(to[:, 0], to[:, 1])
            arrived = dist < ARRIVE_RADIUS
        # Walk at the person's speed, slowing down to stop on the goal.
        scale = np.minimum(self.speed, dist / dt)
        scale /= np.maximum(dist, 1e-9)
        scale[arrived] = 0.0
        vel = to * scale[:, None]
        if self.n > 1:
            # Close the overlap with any neighbour closer than radius + radius + PUSH_RANGE
            # within about four steps.
            diff = pos[:, None, :] - pos[None, :, :]
            dd = np.hypot(diff[..., 0], diff[..., 1])
            dd += self._self_gap
            gap = self._reach - dd
            if gap.max() > 0.0:
                push = np.where(gap > 0.0, gap / np.maximum(dd, 1e-6), 0.0)
                vel += (diff * push[..., None]).sum(axis=1) * (0.25 / dt)
                speed = np.hypot(vel[:, 0], vel[:, 1])
                vel *= np.minimum(1.0, self.speed / np.maximum(speed, 1e-12))[:, None]
        if robot is not None and yield_gap > 0.0:
            rx = robot[0] - pos[:, 0]
            ry = robot[1] - pos[:, 1]
            rd = np.hypot(rx, ry)
            vx, vy = vel[:, 0], vel[:, 1]
            ahead = (rx * vx + ry * vy) > 0.5 * rd * np.hypot(vx, vy)
            ahead &= self.attentive
            ahead &= rd - self.radius - robot_radius < yield_gap
            vel[ahead] = 0.0
        return vel
