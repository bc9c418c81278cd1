"""Step many worlds at once: physics per world, then the laser scans of all of them.

:func:`step_worlds` equals ``[w.step(v, omega) for w, (v, omega) in zip(worlds, commands)]``
bit for bit. pymunk keeps one space per world (it cannot be batched: its C solver is driven
per space), so each world runs its people, motors and physics (:func:`advance_world`: the
arithmetic of ``World._advance`` with pymunk's C functions called directly, skipping its
Python wrappers); the scans are then cast for all worlds together (:func:`cast_worlds`): the
numpy parts (beam directions, bearings of segment ends and people) on stacked arrays, the pair
loops in one compiled call (:mod:`dmarm_gym.world._laser_batch_kernel`), the noise from each
world's own generator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from dmarm_gym.world import _laser_batch_kernel as _bk
from dmarm_gym.world.world import StepInfo, World

try:   # pymunk's cffi library: the C calls behind Body.velocity / Space.step (same results)
    from pymunk._chipmunk_cffi import lib as _cp
except ImportError:  # pragma: no cover - another pymunk layout: the wrappers are used
    _cp = None

__all__ = ["LaserBatch", "advance_world", "cast_worlds", "step_worlds"]


def _space_step(space: object, h: float) -> None:
    """``space.step(h)``: ``cpSpaceStep`` directly when the wrapper has nothing else to do (no
    bodies to check, nothing queued to add or remove, no post-step callbacks), else the wrapper."""
    sp = space
    if (_cp is None or sp._bodies_to_check or sp._add_later or sp._remove_later   # type: ignore[attr-defined]
            or sp._post_step_callbacks or sp.threaded):                            # type: ignore[attr-defined]
        sp.step(h)                                                                 # type: ignore[attr-defined]
        return
    try:
        sp._locked = True                                                          # type: ignore[attr-defined]
        _cp.cpSpaceStep(sp._space, h)                                              # type: ignore[attr-defined]
        sp._removed_shapes.clear()                                                 # type: ignore[attr-defined]
    finally:
        sp._locked = False                                                         # type: ignore[attr-defined]
    if sp._add_later or sp._remove_later or sp._post_step_callbacks:               # type: ignore[attr-defined]
        raise RuntimeError("a pymunk callback queued changes during a direct space step (a bug: "
                           "use World._advance)")


def _space_steps(space: object, h: float, n: int) -> None:
    """``n`` x :func:`_space_step` (``space.step(h)``): the wrapper's conditions tested once,
    then again after every direct step (a collision callback may queue work)."""
    sp = space
    if (_cp is None or sp._bodies_to_check or sp._add_later or sp._remove_later   # type: ignore[attr-defined]
            or sp._post_step_callbacks or sp.threaded):                            # type: ignore[attr-defined]
        for _ in range(n):
            _space_step(sp, h)
        return
    step = _cp.cpSpaceStep
    handle = sp._space                                                             # type: ignore[attr-defined]
    removed = sp._removed_shapes                                                   # type: ignore[attr-defined]
    for _ in range(n):
        try:
            sp._locked = True                                                      # type: ignore[attr-defined]
            step(handle, h)
            removed.clear()
        finally:
            sp._locked = False                                                     # type: ignore[attr-defined]
        if sp._add_later or sp._remove_later or sp._post_step_callbacks:           # type: ignore[attr-defined]
            raise RuntimeError("a pymunk callback queued changes during a direct space step (a bug: "
                               "use World._advance)")


#: per world (by id): ``(its person body lists, controller handles, body handles)``, the lists
#: kept alive so the identity test cannot match new lists at a reused id
_HANDLES: dict[int, tuple] = {}


def _handles(w: World) -> tuple[list, list]:
    """The cffi handles of ``w``'s person controllers and bodies (cached while its lists stay)."""
    got = _HANDLES.get(id(w))
    if got is None or got[0] is not w._person_ctrls or got[1] is not w._person_bodies:
        if len(_HANDLES) >= 4096:
            _HANDLES.clear()
        got = (w._person_ctrls, w._person_bodies, [c._body for c in w._person_ctrls],
               [b._body for b in w._person_bodies])
        _HANDLES[id(w)] = got
    return got[2], got[3]


def advance_world(w: World, v: float, omega: float) -> None:
    """``w._advance(v, omega)`` with pymunk's C calls made directly (the same values in the same
    order: bit-identical; ``tests/test_vector_env.py``). Worlds of a subclass that overrides
    ``_advance`` are advanced by their own method."""
    if _cp is None or type(w)._advance is not World._advance:
        w._advance(v, omega)
        return
    v, omega = w.clip_command(v, omega)
    cfg = w.config
    dt = cfg["dt"]
    n_sub = int(cfg["substeps"])
    h = dt / n_sub
    contacts = w._contacts
    for k in contacts:
        contacts[k] = 0
    set_vel = _cp.cpBodySetVelocity
    people = w.people
    if people.n:
        ctrls, bodies = _handles(w)
        pc = cfg["people"]
        vel = people.velocities(w._people_pos, dt, w._pose[:2], cfg["robot"]["radius"], pc["yield_gap"])
        for ctrl, ab in zip(ctrls, vel.tolist(), strict=True):
            set_vel(ctrl, ab)
    body = w._body._body
    set_vel(w._robot_ctrl._body, w._chord_velocity(v, omega, dt))
    _cp.cpBodySetAngularVelocity(body, omega)
    _space_steps(w.space, h, n_sub)
    if people.n:
        get_pos = _cp.cpBodyGetPosition
        pts = []
        for pb in bodies:
            p = get_pos(pb)
            pts.append((p.x, p.y))
        w._people_pos = np.array(pts)
    p = _cp.cpBodyGetPosition(body)
    w._finish_step(p.x, p.y, _cp.cpBodyGetAngle(body), dt)


class LaserBatch:
    """Stacked static laser data of a group of worlds (rebuilt when a world's segments change).

    The worlds must share the laser layout (beams, range, noise) and the number of segments
    (one floor); :meth:`usable` says whether they do.
    """

    def __init__(self) -> None:
        self._key: list[np.ndarray] = []
        self._static: tuple[np.ndarray, ...] = ()

    @staticmethod
    def usable(worlds: Sequence[World]) -> bool:
        """True if the worlds' lasers can be cast together."""
        l0 = worlds[0].laser
        for w in worlds[1:]:
            la = w.laser
            if (la.n_beams != l0.n_beams or la.max_range != l0.max_range or la.noise_std != l0.noise_std
                    or la._m != l0._m or la._a0 != l0._a0 or la._inv_step != l0._inv_step
                    or la._turn != l0._turn or not np.array_equal(la.angles, l0.angles)):
                return False
        return True

    def static(self, worlds: Sequence[World]) -> tuple[np.ndarray, ...]:
        """``(end_x, end_y, one_sided, cx, ex, ey, seg_tex)``, each stacked over the worlds."""
        key = [w.laser._seg_cx for w in worlds]
        if len(key) != len(self._key) or any(a is not b for a, b in zip(key, self._key, strict=False)):
            lasers = [w.laser for w in worlds]
            self._static = tuple(np.stack([getattr(la, name) for la in lasers]) for name in (
                "_end_x", "_end_y", "_one_sided", "_seg_cx", "_seg_ex", "_seg_ey", "_seg_tex"))
            self._key = key
        return self._static


def cast_worlds(worlds: Sequence[World], batch: LaserBatch | None = None) -> None:
    """``w._scan()`` for every world (the same ranges, textures and noise draws), batched.

    :param batch: stacked static data reused between calls (a fresh one if None).
    """
    if not worlds:
        return
    if len(worlds) == 1 or not LaserBatch.usable(worlds):
        for w in worlds:
            w._scan()
        return
    poses = [w._pose for w in worlds]
    if not all(math.isfinite(p[0]) and math.isfinite(p[1]) and math.isfinite(p[2]) for p in poses):
        for w in worlds:
            w._scan()   # raises the laser's ValueError
        return
    batch = batch or LaserBatch()
    end_x, end_y, one_sided, cx, ex, ey, seg_tex = batch.static(worlds)
    l0 = worlds[0].laser
    R = len(worlds)
    n = l0.n_beams
    P = max(max(w.people.n for w in worlds), 1)
    xs = np.array([p[0] for p in poses])
    ys = np.array([p[1] for p in poses])
    ths = np.array([p[2] for p in poses])
    world_angles = l0.angles[None, :] + ths[:, None]
    dx, dy = np.cos(world_angles), np.sin(world_angles)
    a0s = ths + l0._a0
    ang = np.arctan2(end_y - ys[:, None], end_x - xs[:, None])
    centres = np.zeros((R, P, 2))
    radii = np.zeros((R, P))
    circle_tex = np.zeros((R, P), dtype=np.int64)
    counts = np.zeros(R, dtype=np.int64)
    for r, w in enumerate(worlds):
        k = w.people.n
        if k:
            centres[r, :k] = w._people_pos
            radii[r, :k] = w.people.radius
            circle_tex[r, :k] = w.people.texture
            counts[r] = k
    circ = np.empty((R, 5, P))
    q = np.empty(R, dtype=np.int64)
    _bk.near_circles_many(xs, ys, centres, radii, counts, l0.max_range, circ, q)
    fx, fy, ff, rr = circ[:, 0], circ[:, 1], circ[:, 2], circ[:, 3]
    half = np.arcsin(np.sqrt(rr / ff))
    c_start = np.arctan2(-fy, -fx) - a0s[:, None] - half
    c_span = 2.0 * half
    if l0.noise_std > 0.0:
        noise = np.stack([w._rng_laser.normal(0.0, w.laser.noise_std, n) for w in worlds])
    else:
        noise = np.zeros((R, 0))
    ranges = np.empty((R, n))
    tex = np.empty((R, n), dtype=np.int64)
    lows = np.empty(R)
    _bk.cast_many(xs, ys, a0s, ang, one_sided, cx, ex, ey, seg_tex, c_start, c_span, circ, q, circle_tex,
                  dx, dy, l0._inv_step, l0._turn, l0.max_range, noise, ranges, tex, lows)
    for r, w in enumerate(worlds):
        w._set_scan(ranges[r], tex[r])      # features' inputs too (people_filter)
        w.laser.last_min_range = float(lows[r])


def step_worlds(worlds: Sequence[World], commands: Sequence[tuple[float, float]],
                batch: LaserBatch | None = None) -> list[StepInfo]:
    """Step every world with its ``(v, omega)`` command and scan; return their step infos.

    :param batch: reused stacked laser data (see :func:`cast_worlds`).
    :raises ValueError: if the lengths differ (and as :meth:`World.step` for bad commands).
    """
    if len(worlds) != len(commands):
        raise ValueError(f"{len(worlds)} worlds but {len(commands)} commands")
    for w, (v, omega) in zip(worlds, commands, strict=True):
        advance_world(w, v, omega)
    cast_worlds(worlds, batch)
    return [w._step_info() for w in worlds]
