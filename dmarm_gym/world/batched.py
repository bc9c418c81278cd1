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
from dmarm_gym.world.people import People
from dmarm_gym.world.world import StepInfo, World

try:   # pymunk's cffi library: the C calls behind Body.velocity / Space.step (same results)
    from pymunk._chipmunk_cffi import lib as _cp
except ImportError:  # pragma: no cover - another pymunk layout: the wrappers are used
    _cp = None

__all__ = ["LaserBatch", "PeopleBatch", "advance_world", "cast_worlds", "step_worlds"]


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


def _direct(w: World) -> bool:
    """True if ``w`` can be advanced by :func:`advance_world`'s direct C calls."""
    return _cp is not None and type(w)._advance is World._advance


def advance_world(w: World, v: float, omega: float, people_vel: list | None = None) -> None:
    """``w._advance(v, omega)`` with pymunk's C calls made directly (the same values in the same
    order: bit-identical; ``tests/test_vector_env.py``). Worlds of a subclass that overrides
    ``_advance`` are advanced by their own method.

    :param people_vel: the people's velocities of this step, already computed (by
        :class:`PeopleBatch`, after the command was checked); None: computed here.
    """
    if not _direct(w):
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
        if people_vel is None:
            pc = cfg["people"]
            people_vel = people.velocities(w._people_pos, dt, w._pose[:2], cfg["robot"]["radius"],
                                           pc["yield_gap"]).tolist()
        for ctrl, ab in zip(ctrls, people_vel, strict=True):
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


#: the state arrays of ``People`` that :class:`PeopleBatch` stacks (and the people's arrays
#: become views of): those the kernels change and those they only read
_PEOPLE_STATE = ("target", "leg_time", "dwell", "_due")
_PEOPLE_CONST = ("speed", "radius", "attentive", "_reach", "_self_gap")


class PeopleBatch:
    """The people of a group of worlds stacked, so their step is one compiled call for all
    worlds (:func:`dmarm_gym.world._people_kernel.advance_timers_many` and
    ``desired_velocities_many``: per world the kernels of ``People.velocities``, the random
    choices in between drawn per world from its own generator; the same values bit for bit).

    The worlds' ``People`` arrays are made views of the stacked ones (restacked when a world's
    people are replaced, at its reset; ``People`` changes its arrays only in place).
    """

    def __init__(self) -> None:
        self._people: list[People] = []
        self._targets: list[np.ndarray] = []
        self._configs: list[dict] = []
        self._arrays: dict[str, np.ndarray] = {}

    @staticmethod
    def usable(worlds: Sequence[World]) -> bool:
        """True if every world computes its people's velocities with ``People.velocities``."""
        return all(type(w.people).velocities is People.velocities for w in worlds)

    def _bind(self, worlds: Sequence[World]) -> None:
        """Stack the worlds' people unless they are the ones stacked last time (the same
        ``People``, their ``target`` still the stacked view, the same world config)."""
        peoples = [w.people for w in worlds]
        if len(peoples) == len(self._people) and all(
                p is q and p.target is v and w.config is c
                for p, q, v, w, c in zip(peoples, self._people, self._targets, worlds, self._configs, strict=True)):
            return
        R = len(peoples)
        P = max(max(p.n for p in peoples), 1)
        shapes = {"target": (R, P, 2), "leg_time": (R, P), "dwell": (R, P), "_due": (R, P),
                  "speed": (R, P), "radius": (R, P), "attentive": (R, P), "_reach": (R, P, P),
                  "_self_gap": (R, P, P)}
        dtypes = {"_due": np.bool_, "attentive": np.bool_}
        arrays = {k: np.zeros(shape, dtype=dtypes.get(k, np.float64)) for k, shape in shapes.items()}
        for r, p in enumerate(peoples):
            c = p.n
            for name in _PEOPLE_STATE + _PEOPLE_CONST:
                a = arrays[name]
                view = a[r, :c, :c] if a.ndim == 3 and name.startswith("_") else a[r, :c]
                view[...] = getattr(p, name)
                setattr(p, name, view)
        self._people, self._arrays = peoples, arrays
        self._targets = [p.target for p in peoples]
        self._configs = [w.config for w in worlds]
        self._counts = np.array([p.n for p in peoples], dtype=np.int64)
        self._count_list = self._counts.tolist()
        self._dt = np.array([float(w.config["dt"]) for w in worlds])
        self._rr = np.array([float(w.config["robot"]["radius"]) for w in worlds])
        self._yg = np.array([float(w.config["people"]["yield_gap"]) for w in worlds])
        self._pos = np.zeros((R, P, 2))
        self._vel = np.zeros((R, P, 2))

    def velocities(self, worlds: Sequence[World]) -> list[list | None]:
        """Per world, ``w.people.velocities(w._people_pos, dt, w.pose[:2], robot radius,
        yield_gap).tolist()`` as :func:`advance_world` computes it (None: no people)."""
        from dmarm_gym.world import _people_kernel as _pk
        from dmarm_gym.world.people import ARRIVE_RADIUS

        self._bind(worlds)
        a = self._arrays
        counts = self._count_list
        pos = self._pos
        R = len(worlds)
        rx = np.empty(R)
        ry = np.empty(R)
        for r, w in enumerate(worlds):
            if counts[r]:
                pos[r, : counts[r]] = w._people_pos
            rx[r], ry[r] = w._pose[0], w._pose[1]
        n_due = np.zeros(R, dtype=np.int64)
        _pk.advance_timers_many(self._counts, a["target"], pos, self._dt, ARRIVE_RADIUS, a["leg_time"], a["dwell"],
                                a["_due"], n_due)
        if n_due.any():
            due = a["_due"]
            for r in np.flatnonzero(n_due).tolist():
                p = self._people[r]
                for i in due[r, : p.n].nonzero()[0].tolist():   # as People.velocities
                    p._next_goal(i, pos[r, i])
                    p.dwell[i] = p.rng.uniform(*p.groups[p.group[i]].dwell)
        vel = self._vel
        _pk.desired_velocities_many(self._counts, a["target"], pos, self._dt, ARRIVE_RADIUS, a["speed"], a["_reach"],
                                    a["_self_gap"], a["radius"], a["attentive"], rx, ry, self._rr, self._yg, vel)
        rows = vel.tolist()
        return [rows[r][:c] if c else None for r, c in enumerate(counts)]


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
                batch: LaserBatch | None = None, people: PeopleBatch | None = None) -> list[StepInfo]:
    """Step every world with its ``(v, omega)`` command and scan; return their step infos.

    :param batch: reused stacked laser data (see :func:`cast_worlds`).
    :param people: reused stacked people (:class:`PeopleBatch`): their velocities for all
        worlds in one compiled call; None: per world.
    :raises ValueError: if the lengths differ (and as :meth:`World.step` for bad commands).
    """
    if len(worlds) != len(commands):
        raise ValueError(f"{len(worlds)} worlds but {len(commands)} commands")
    if people is not None and len(worlds) > 1 and all(_direct(w) for w in worlds) and PeopleBatch.usable(worlds):
        for w, (v, omega) in zip(worlds, commands, strict=True):
            w.clip_command(v, omega)     # a bad command raises before any world changes
        vels = people.velocities(worlds)
        for w, (v, omega), pv in zip(worlds, commands, vels, strict=True):
            advance_world(w, v, omega, pv)
    else:
        for w, (v, omega) in zip(worlds, commands, strict=True):
            advance_world(w, v, omega)
    cast_worlds(worlds, batch)
    return [w._step_info() for w in worlds]
