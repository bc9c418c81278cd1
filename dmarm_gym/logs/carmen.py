"""CARMEN text logs: FLASER / ROBOTLASER1 scans, ODOM and TRUEPOS poses (gzipped or plain).

Line formats read (CARMEN 0.7 logger; other message types are skipped):

* ``FLASER n r_1 .. r_n x y theta odom_x odom_y odom_theta ipc_timestamp host logger_timestamp``
  (front laser, 180 degrees centred ahead: beam ``i`` at ``-pi/2 + i * res`` with
  ``res = pi / (n - 1)`` for odd ``n`` (181, 361 beams) and ``pi / n`` for even ``n``);
* ``ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode n r_1 .. r_n
  m rem_1 .. rem_m laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv fwd side
  turn_axis ipc_timestamp host logger_timestamp``;
* ``ODOM x y theta tv rv accel ipc_timestamp host logger_timestamp``;
* ``TRUEPOS x y theta odom_x odom_y odom_theta ipc_timestamp host logger_timestamp``.
"""

from __future__ import annotations

import gzip
import math
import os
import re
from pathlib import Path

import numpy as np

from dmarm_gym.logs.base import LaserLog, LogError, NaNRangeError, interpolate_poses

POSE_SOURCES = ("auto", "scan", "truepos", "odom")
NAN_POLICIES = ("error", "max")
_TAG = re.compile(r"^[A-Z][A-Z0-9_]*$")
_MAX_RANGE_PARAMS = ("robot_front_laser_max", "laser_front_laser_max_range", "laser_laser1_max_range")


def _open(path: str):
    with open(path, "rb") as f:
        gz = f.read(2) == b"\x1f\x8b"
    return gzip.open(path, "rt", errors="replace") if gz else open(path, errors="replace")


def _floats(tok: list[str], where: str, what: str) -> list[float]:
    try:
        return [float(t) for t in tok]
    except ValueError as exc:
        raise LogError(f"{where}: {what}: not a number ({exc})") from None


def read_carmen(path: str | os.PathLike, pose: str = "auto", max_range: float | None = None,
                nan: str = "error") -> LaserLog:
    """Read a CARMEN log into a :class:`LaserLog`.

    :param path: ``.log`` or ``.log.gz`` file.
    :param pose: pose of each scan: ``"scan"`` (the pose in the laser line: the corrected pose
        in a corrected log), ``"truepos"`` (TRUEPOS lines, interpolated at the scan times),
        ``"odom"`` (odometry) or ``"auto"`` (TRUEPOS if the log has any, else ``"scan"``).
        Odometry: the ``FLASER`` odometry fields (unless they never change while the pose
        does), else ``ODOM`` lines interpolated at the scan times, else (with TRUEPOS poses)
        the ``ROBOTLASER1`` lines' robot pose, else none.
    :param max_range: laser maximum range (m); ``None``: ROBOTLASER1's field, else a
        ``robot_front_laser_max``-like PARAM, else the largest reading of the log.
    :param nan: ``"error"`` (a NaN range is an error naming the line) or ``"max"`` (no return).
    :raises LogError: truncated or malformed lines, NaN ranges, no laser lines (the message
        names ``path:line``).
    """
    if pose not in POSE_SOURCES:
        raise ValueError(f"pose must be one of {POSE_SOURCES}, got {pose!r}")
    if nan not in NAN_POLICIES:
        raise ValueError(f"nan must be one of {NAN_POLICIES}, got {nan!r}")
    path = os.fspath(path)
    name = Path(path).name
    times: list[float] = []
    ranges: list[list[float]] = []
    scan_pose: list[list[float]] = []
    scan_odo: list[list[float] | None] = []
    odo_t: list[float] = []
    odo_p: list[list[float]] = []
    true_t: list[float] = []
    true_p: list[list[float]] = []
    angles: np.ndarray | None = None
    odo_before: list[int] = []     # ODOM / TRUEPOS lines above each scan (file order)
    true_before: list[int] = []
    line_max: list[float] = []
    params: dict[str, str] = {}
    try:
        f = _open(path)
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise LogError(f"{path}: cannot open: {exc}") from None
    with f:
        try:
            lines = list(f)
        except (OSError, EOFError) as exc:  # e.g. a truncated gzip stream
            raise LogError(f"{path}: unreadable (truncated or corrupt file?): {exc}") from None
    for lineno, line in enumerate(lines, 1):
        tok = line.split()
        if not tok or tok[0].startswith("#"):
            continue
        tag = tok[0]
        where = f"{name}:{lineno}"
        if not _TAG.match(tag):
            raise LogError(f"{where}: not a CARMEN message (line starts with {tag[:20]!r})")
        if tag == "PARAM":
            if len(tok) >= 3:
                params[tok[1]] = tok[2]
            continue
        if tag == "FLASER":
            if len(tok) < 2:
                raise LogError(f"{where}: FLASER line truncated (no beam count)")
            n = _beam_count(tok[1], where, "FLASER")
            need = 2 + n + 6 + 1
            if len(tok) < need:
                raise LogError(f"{where}: FLASER line truncated: {n} beams need at least {need} "
                               f"fields, got {len(tok)}")
            r = _floats(tok[2:2 + n], where, "FLASER ranges")
            rest = _floats(tok[2 + n:2 + n + 7], where, "FLASER pose / time stamp")
            res = math.pi / (n - 1) if n % 2 == 1 and n > 1 else math.pi / n
            ang = -math.pi / 2 + res * np.arange(n)
            pose_line, odo_line, t = rest[0:3], rest[3:6], rest[6]
        elif tag == "ROBOTLASER1":
            if len(tok) < 9:
                raise LogError(f"{where}: ROBOTLASER1 line truncated ({len(tok)} fields)")
            head = _floats(tok[2:8], where, "ROBOTLASER1 header")
            n = _beam_count(tok[8], where, "ROBOTLASER1")
            if len(tok) < 9 + n + 1:
                raise LogError(f"{where}: ROBOTLASER1 line truncated: {n} beams need at least "
                               f"{10 + n} fields, got {len(tok)}")
            r = _floats(tok[9:9 + n], where, "ROBOTLASER1 ranges")
            m = _beam_count(tok[9 + n], where, "ROBOTLASER1 remission")
            k = 10 + n + m
            if len(tok) < k + 12:
                raise LogError(f"{where}: ROBOTLASER1 line truncated: expected at least {k + 12} "
                               f"fields, got {len(tok)}")
            rest = _floats(tok[k:k + 12], where, "ROBOTLASER1 poses / time stamp")
            start, res = head[0], head[2]
            ang = start + res * np.arange(n)
            line_max.append(head[3])
            pose_line, odo_line, t = rest[3:6], None, rest[11]
        elif tag in ("ODOM", "TRUEPOS"):
            need = 8 if tag == "ODOM" else 8
            if len(tok) < need:
                raise LogError(f"{where}: {tag} line truncated: expected at least {need} fields, "
                               f"got {len(tok)}")
            v = _floats(tok[1:8], where, tag)
            if not all(math.isfinite(x) for x in v):
                raise LogError(f"{where}: {tag} has non-finite values")
            if tag == "ODOM":
                odo_t.append(v[6])
                odo_p.append(v[0:3])
            else:
                true_t.append(v[6])
                true_p.append(v[0:3])
            continue
        else:
            continue
        if angles is None:
            angles = ang
        elif angles.shape != ang.shape or not np.allclose(angles, ang):
            raise LogError(f"{where}: {tag} has {n} beams / other angles than the first scan "
                           f"({angles.shape[0]} beams); one laser per log is read")
        if any(math.isnan(x) for x in r):
            if nan == "error":
                raise NaNRangeError(f"{where}: {tag} has NaN ranges (pass nan='max' to read them as no return)")
        if not all(math.isfinite(x) for x in pose_line) or not math.isfinite(t):
            raise LogError(f"{where}: {tag} has a non-finite pose or time stamp")
        times.append(t)
        ranges.append(r)
        scan_pose.append(pose_line)
        scan_odo.append(odo_line)
        odo_before.append(len(odo_t))
        true_before.append(len(true_t))
    if not ranges:
        raise LogError(f"{path}: no FLASER or ROBOTLASER1 lines (not a CARMEN laser log?)")
    T = np.asarray(times)
    R = np.asarray(ranges, dtype=float)
    if nan == "max":
        R = np.where(np.isnan(R), np.inf, R)
    if max_range is None:
        if line_max:
            max_range = float(max(line_max))
        else:
            mr = next((params[p] for p in _MAX_RANGE_PARAMS if p in params), None)
            try:
                max_range = float(mr) if mr is not None else float(np.nanmax(R[np.isfinite(R)]))
            except ValueError:
                raise LogError(f"{path}: cannot tell the laser's max range; pass max_range") from None
    src = pose if pose != "auto" else ("truepos" if true_t else "scan")
    odometry = None
    if all(o is not None for o in scan_odo) and not _constant(scan_odo, scan_pose):
        odometry = np.asarray(scan_odo, dtype=float)
    elif odo_t:
        odometry = _at_scans(np.asarray(odo_t), np.asarray(odo_p), T, odo_before)
    elif src == "truepos":
        # ROBOTLASER1 without ODOM lines: with TRUEPOS as the truth, the laser lines' robot
        # pose is the robot's own (odometry) estimate
        odometry = np.asarray(scan_pose, dtype=float)
    if src == "scan":
        P = np.asarray(scan_pose, dtype=float)
    elif src == "truepos":
        if not true_t:
            raise LogError(f"{path}: pose='truepos' but the log has no TRUEPOS lines")
        P = _at_scans(np.asarray(true_t), np.asarray(true_p), T, true_before)
    else:
        if odometry is None:
            raise LogError(f"{path}: pose='odom' but the log has no odometry")
        P = odometry
    assert angles is not None
    return LaserLog(T, R, angles, max_range, P, odometry, 0.0, source=name)


def _at_scans(t: np.ndarray, P: np.ndarray, T: np.ndarray, before: list[int]) -> np.ndarray:
    """Poses ``P`` (stamped ``t``) at the scan times ``T``: interpolated when both sets of time
    stamps increase; else (stamps repeated, as when a logger printed them with too few digits)
    the last such line above each scan in the file (the first one for scans above them all)."""
    if np.all(np.diff(t) > 0) and np.all(np.diff(T) > 0):
        return interpolate_poses(t, P, T)
    return P[np.maximum(np.asarray(before, dtype=np.int64) - 1, 0)].copy()


def _constant(odo: list, poses: list) -> bool:
    """Odometry fields that never change while the pose does (a logger that left them 0)."""
    Q, P = np.asarray(odo, dtype=float), np.asarray(poses, dtype=float)
    return len(Q) > 1 and bool(np.all(Q == Q[0])) and not bool(np.all(P == P[0]))


def _beam_count(tok: str, where: str, tag: str) -> int:
    try:
        n = int(tok)
    except ValueError:
        raise LogError(f"{where}: {tag} beam count {tok!r} is not an integer") from None
    if n < 0 or n > 100_000:
        raise LogError(f"{where}: {tag} beam count {n} out of range")
    return n


def write_carmen(log: LaserLog, path: str | os.PathLike, host: str = "dmarm") -> None:
    """Write ``log`` as a CARMEN log (ROBOTLASER1 lines carry any field of view; plus ODOM
    lines when the log has odometry). ``.gz`` paths are gzipped. Floats are written with
    ``repr`` so :func:`read_carmen` (``pose="scan"``) reads the same arrays back."""
    path = os.fspath(path)
    a = log.angles
    res = float(a[1] - a[0]) if a.shape[0] > 1 else 0.0
    fov = res * a.shape[0]
    out = ["# CARMEN log written by dmarm_gym.logs.write_carmen",
           "# message formats defined: ODOM ROBOTLASER1"]
    for i in range(len(log)):
        t = repr(float(log.times[i]))
        x, y, th = (repr(float(v)) for v in log.poses[i])
        if log.odometry is not None:
            ox, oy, oth = (repr(float(v)) for v in log.odometry[i])
            out.append(f"ODOM {ox} {oy} {oth} 0 0 0 {t} {host} {t}")
        r = " ".join(repr(float(v)) for v in log.ranges[i])
        out.append(f"ROBOTLASER1 0 {float(a[0])!r} {fov!r} {res!r} {log.max_range!r} 0.01 0 "
                   f"{log.n_beams} {r} 0 {x} {y} {th} {x} {y} {th} 0 0 0 0 0 {t} {host} {t}")
    text = "\n".join(out) + "\n"
    if path.endswith(".gz"):
        with gzip.open(path, "wt") as f:
            f.write(text)
    else:
        with open(path, "w") as f:
            f.write(text)
