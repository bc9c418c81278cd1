"""Compiled pedestrian velocities for :meth:`dmarm_gym.world.people.People.velocities`.

With a handful of people every numpy call of the vectorised version works on a few
elements, so about thirty calls per step cost far more than the arithmetic. These kernels
do the same float64 operations in the same order (``+ - * /``, min/max, comparisons and
``hypot``, which numba and numpy both take from the C library), without ``fastmath``, so
the velocities are equal bit for bit to :meth:`People.velocities_reference`
(``tests/test_world_sim.py`` checks this). Random choices (next goals, dwell times) stay in
Python, between the two kernels.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, nogil=True)
def advance_timers(target, pos, dt, arrive, leg_time, dwell, due):  # pragma: no cover - compiled
    """Count down leg and dwell timers; ``due[i]`` when person ``i`` needs a new goal.

    :return: the number of people due.
    """
    n = pos.shape[0]
    k = 0
    for i in range(n):
        dist = math.hypot(target[i, 0] - pos[i, 0], target[i, 1] - pos[i, 1])
        leg_time[i] -= dt
        arrived = dist < arrive
        if arrived:
            dwell[i] -= dt
        due[i] = (dwell[i] if arrived else leg_time[i]) <= 0.0
        k += due[i]
    return k


@njit(cache=True, nogil=True)
def desired_velocities(target, pos, dt, arrive, speed, reach, self_gap, radius, attentive,
                       robot_x, robot_y, robot_radius, yield_gap, vel):  # pragma: no cover
    """Walk-to-goal velocities, the push apart and the yield to the robot, into ``vel``.

    ``robot_x`` NaN means no robot to yield to.
    """
    n = pos.shape[0]
    for i in range(n):
        tx = target[i, 0] - pos[i, 0]
        ty = target[i, 1] - pos[i, 1]
        dist = math.hypot(tx, ty)
        a = dist / dt
        scale = speed[i] if speed[i] < a else a          # np.minimum(speed, dist / dt)
        scale /= dist if dist > 1e-9 else 1e-9
        if dist < arrive:
            scale = 0.0
        vel[i, 0] = tx * scale
        vel[i, 1] = ty * scale
    if n > 1:
        push_any = False
        for i in range(n):
            for j in range(n):
                dd = math.hypot(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1]) + self_gap[i, j]
                if reach[i, j] - dd > 0.0:
                    push_any = True
        if push_any:
            gain = 0.25 / dt
            for i in range(n):
                sx = 0.0
                sy = 0.0
                for j in range(n):
                    ex = pos[i, 0] - pos[j, 0]
                    ey = pos[i, 1] - pos[j, 1]
                    dd = math.hypot(ex, ey) + self_gap[i, j]
                    gap = reach[i, j] - dd
                    push = gap / (dd if dd > 1e-6 else 1e-6) if gap > 0.0 else 0.0
                    if j == 0:                                  # numpy's sum: first term, then +
                        sx = ex * push
                        sy = ey * push
                    else:
                        sx += ex * push
                        sy += ey * push
                vel[i, 0] += sx * gain
                vel[i, 1] += sy * gain
            for i in range(n):
                sp = math.hypot(vel[i, 0], vel[i, 1])
                f = speed[i] / (sp if sp > 1e-12 else 1e-12)
                f = 1.0 if 1.0 < f else f                      # np.minimum(1.0, f)
                vel[i, 0] *= f
                vel[i, 1] *= f
    if not math.isnan(robot_x) and yield_gap > 0.0:
        for i in range(n):
            rx = robot_x - pos[i, 0]
            ry = robot_y - pos[i, 1]
            rd = math.hypot(rx, ry)
            vx = vel[i, 0]
            vy = vel[i, 1]
            ahead = (rx * vx + ry * vy) > 0.5 * rd * math.hypot(vx, vy)
            if attentive[i] and ahead and rd - radius[i] - robot_radius < yield_gap:
                vel[i, 0] = 0.0
                vel[i, 1] = 0.0


@njit(cache=True, nogil=True)
def advance_timers_many(counts, target, pos, dt, arrive, leg_time, dwell, due, n_due):  # pragma: no cover
    """:func:`advance_timers` for the people of many worlds: world ``r``'s ``counts[r]`` people
    are rows ``[r, :counts[r]]`` of the stacked arrays; ``n_due[r]`` gets its number due."""
    for r in range(counts.shape[0]):
        c = counts[r]
        n_due[r] = advance_timers(target[r, :c], pos[r, :c], dt[r], arrive, leg_time[r, :c], dwell[r, :c],
                                  due[r, :c]) if c else 0


@njit(cache=True, nogil=True)
def desired_velocities_many(counts, target, pos, dt, arrive, speed, reach, self_gap, radius, attentive,
                            robot_x, robot_y, robot_radius, yield_gap, vel):  # pragma: no cover
    """:func:`desired_velocities` for the people of many worlds (stacked as in
    :func:`advance_timers_many`; the robot, radius, gap and ``dt`` per world)."""
    for r in range(counts.shape[0]):
        c = counts[r]
        if c:
            desired_velocities(target[r, :c], pos[r, :c], dt[r], arrive, speed[r, :c], reach[r, :c, :c],
                               self_gap[r, :c, :c], radius[r, :c], attentive[r, :c], robot_x[r], robot_y[r],
                               robot_radius[r], yield_gap[r], vel[r, :c])
