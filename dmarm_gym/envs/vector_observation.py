"""Observations and infos of many office robots at once (the vector env's step results).

:func:`observe_all` equals ``np.stack([env._observe() for env in envs])`` (flat observations)
bit for bit, and :func:`infos_all` equals the Gymnasium vector form of ``[env._info(...) for
env in envs]`` (what ``DMARMVectorEnv._batch_infos`` makes of them), without building a
dict per robot. They reproduce :meth:`DMARMEnv._observe` and :meth:`DMARMEnv._info` value by
value: what is computed per robot there with Python floats (the route fraction, the plan and
its waypoint, the memory's readings) is still computed per robot with the same calls; what is
the same float operation on every robot (the laser sector minima and their division, the
conversion to float32, the NaN check and the clip to the bounds) is done once on the stacked
arrays (``tests/test_vector_env_results.py``).

Both are used only for envs whose class keeps ``DMARMEnv._observe`` / ``DMARMEnv._info``
(:func:`observe_batchable`, :func:`infos_batchable`); others are observed robot by robot.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from dmarm_gym.envs.config import COLLISION_KINDS
from dmarm_gym.envs.office import DMARMEnv
from dmarm_gym.envs.step import StepStats

__all__ = ["infos_all", "infos_batchable", "leaf_array", "observe_all", "observe_batchable"]

_KINDS: list[str] = list(COLLISION_KINDS)


def observe_batchable(envs: Sequence[DMARMEnv]) -> bool:
    """True if :func:`observe_all` reproduces ``env._observe()`` for every env of ``envs``:
    they run ``DMARMEnv._observe`` and share the observation layout (sizes, laser sectors, range)."""
    e0 = envs[0]
    if type(e0)._observe is not DMARMEnv._observe:
        return False
    size, k = e0.spec_obs.size, e0.spec_obs.slices["laser"]
    for e in envs[1:]:
        if type(e)._observe is not DMARMEnv._observe or e.spec_obs.size != size \
                or e.spec_obs.slices["laser"] != k or e._max_range != e0._max_range \
                or not (e._sector_starts is e0._sector_starts or np.array_equal(e._sector_starts, e0._sector_starts)):
            return False
    return True


def observe_all(envs: Sequence[DMARMEnv]) -> tuple[np.ndarray, list[float]]:
    """``(flat, progress)``: ``flat[i]`` is ``envs[i]._observe()`` in its flat form (float32,
    clipped; the same side effects: each robot's plan is updated), ``progress[i]`` the route
    fraction it holds (``info["route_fraction"]`` of the same state).

    The caller checks :func:`observe_batchable` first.

    :raises RuntimeError: if an entry is NaN (as ``_observe``, naming the entries of the
        first robot that has one).
    """
    e0 = envs[0]
    spec = e0.spec_obs
    sl = spec.slices
    n = len(envs)
    laser_sl = sl["laser"]
    n_modes = len(e0._modes)
    L = sl["place_belief"].stop - sl["place_belief"].start
    z3 = [0.0, 0.0, 0.0]
    zl = [0.0] * L
    ranges = np.stack([e.world._ranges for e in envs])    # world.scan() without its copy
    laser = np.minimum.reduceat(ranges, e0._sector_starts, axis=1) / e0._max_range
    rows: list[list[float]] = []
    progress: list[float] = []
    for e in envs:
        cfg = e.config
        world = e.world
        v, omega = world.velocity
        if e._mode is not None:
            mode = [0.0] * n_modes
            mode[e._mode] = 1.0
        else:
            mode = z3 if n_modes == 3 else [0.0] * n_modes
        x, y, _ = world.pose
        prog = e.route.fraction_done(x, y)
        progress.append(prog)
        if cfg["use_memory_obs"]:
            r = e._last
            e._plan()
            act = [float(r.wm_activation), float(r.em_activation), float(r.sm_activation)]
            belief = np.asarray(r.label_belief, dtype=np.float64).tolist()
            conf = float(r.confidence)
            nov = list(e._inserted)
            plan_ok = float(e._plan_ok)
        else:
            e._plan_ok, e._plan_wp = False, None
            act, belief, conf, nov, plan_ok = z3, zl, 0.0, z3, 0.0
        wp = e._waypoint_entry(e._plan_wp if e._plan_ok else e.route.target)
        # the keys in order, laser left out: activation, mode, novelty, place_belief,
        # place_confidence, plan_ok, progress, speed, waypoint
        rows.append(act + mode + nov + belief + [conf, plan_ok, prog, v / cfg["max_speed"],
                                                 omega / cfg["max_turn_rate"]] + wp)
    flat64 = np.empty((n, spec.size))
    flat64[:, laser_sl] = laser
    rest = np.array(rows, dtype=np.float64)
    if rest.shape != (n, spec.size - (laser_sl.stop - laser_sl.start)):
        raise RuntimeError(f"observation rows have shape {rest.shape}, expected "
                           f"({n}, {spec.size - (laser_sl.stop - laser_sl.start)}) (a bug)")
    flat64[:, : laser_sl.start] = rest[:, : laser_sl.start]
    flat64[:, laser_sl.stop:] = rest[:, laser_sl.start:]
    flat = flat64.astype(np.float32)
    if np.isnan(flat).any():
        i = int(np.flatnonzero(np.isnan(flat).any(axis=1))[0])
        bad = [k for k, s in sl.items() if np.isnan(flat[i, s]).any()]
        raise RuntimeError(f"observation entries {bad} are NaN (a bug: please report)")
    np.maximum(flat, e0._obs_low, out=flat)   # as _observe: np.clip without its wrapper
    np.minimum(flat, e0._obs_high, out=flat)
    return flat, progress


def leaf_array(vals: list[Any], n: int) -> np.ndarray:
    """One info key's values over the robots as Gymnasium's ``VectorEnv._add_info`` stores them
    when every robot has the key: an array of the first value's type (int, float, bool, numpy
    scalar), or an object array."""
    v0 = vals[0]
    if type(v0) in (int, float, bool) or isinstance(v0, np.number):
        return np.array(vals, dtype=type(v0))
    if isinstance(v0, np.ndarray):
        return np.stack(vals).astype(v0.dtype, copy=False)
    arr = np.empty(n, dtype=object)
    for i, v in enumerate(vals):
        arr[i] = v
    return arr


def infos_batchable(envs: Sequence[DMARMEnv], stats: Sequence[StepStats]) -> bool:
    """True if :func:`infos_all` reproduces the robots' infos: they run ``DMARMEnv._info`` and
    every count dict has the standard collision kinds (in order)."""
    if any(type(e)._info is not DMARMEnv._info for e in envs):
        return False
    for e, s in zip(envs, stats, strict=True):
        if list(s.collisions) != _KINDS or list(s.at_fault) != _KINDS \
                or list(e._episode_collisions) != _KINDS or list(e._episode_at_fault) != _KINDS:
            return False
    return True


def infos_all(envs: Sequence[DMARMEnv], stats: Sequence[StepStats], rewards: Sequence[dict[str, float]],
              progress: Sequence[float]) -> dict[str, Any] | None:
    """The vector form (``_key`` masks, nested dicts) of ``[env._info(s, rewards=r, ended=False)]``
    for robots none of whose episodes ended in the step; ``progress`` is the route fraction of
    each robot (:func:`observe_all`'s). None if the robots' reward terms (or map sizes) have
    different keys (the caller then batches per-robot infos). The caller checks
    :func:`infos_batchable` first."""
    n = len(envs)
    mask = np.ones(n, dtype=np.bool_)
    out: dict[str, Any] = {}

    def put(d: dict[str, Any], key: str, vals: list[Any]) -> None:
        d[key] = leaf_array(vals, n)
        d["_" + key] = mask.copy()

    def counts(key: str, dicts: list[dict[str, Any]]) -> bool:
        keys = list(dicts[0])
        if any(list(d) != keys for d in dicts[1:]):
            return False
        sub: dict[str, Any] = {}
        for k in keys:
            put(sub, k, [d[k] for d in dicts])
        out[key] = sub
        out["_" + key] = mask.copy()
        return True

    worlds = [e.world for e in envs]
    put(out, "time", [float(w.time) for w in worlds])
    put(out, "region", [e._region for e in envs])
    put(out, "place", [None if e._last is None else e._last.label for e in envs])
    put(out, "docked", [bool(e.route.done) for e in envs])
    put(out, "serious_collision", [bool(e._serious) for e in envs])
    put(out, "route_fraction", list(progress))
    put(out, "progress", [float(s.progress) for s in stats])
    counts("collisions", [s.collisions for s in stats])   # the kinds checked by infos_batchable
    counts("episode_collisions", [e._episode_collisions for e in envs])
    counts("at_fault", [s.at_fault for s in stats])
    counts("episode_at_fault", [e._episode_at_fault for e in envs])
    put(out, "plan_ok", [bool(e._plan_ok) for e in envs])
    put(out, "utterance", [s.utterance for s in stats])
    put(out, "label", [s.label for s in stats])
    put(out, "replayed", [int(s.replayed) for s in stats])
    if not counts("n_neurons", [e.memory.n_neurons for e in envs]) or not counts("rewards", list(rewards)):
        return None
    return out
