"""Maps from real robot logs and localization against the log's poses (``dmarm map --log``,
``dmarm localize``; the tables of ``docs/real_logs.md``)."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dmarm_gym.logs import LaserLog
from dmarm_gym.memory import DMARM
from dmarm_gym.memory.calibrate import calibrate_thresholds
from dmarm_gym.memory.localize import SequenceLocalizer
from dmarm_gym.world.scan_features import ScanFeatures

RADII = (0.5, 1.0, 2.0)
#: feature settings for real logs (docs/real_logs.md, chosen by measurement)
DEFAULT_FEATURES: dict[str, Any] = {"kind": "hist+fft", "bins": 48, "clip": 5.6}
FEATURES_FILE = "features.json"
#: metres: shorter readings of a log are invalid (lasers that write 0, or error codes under
#: 2 cm, for no return; the log's own ``min_range`` when larger)
LOG_MIN_RANGE = 0.02
#: metres of the location-coherent EML for log maps (docs/real_logs.md)
DEFAULT_LOCATION_MISMATCH = 0.5
#: the episodic layer of a log map keeps every place it learned: a log is one mapping run, and
#: with the lifelong bounds (a 1,000-neuron cap, neurons never regular removed after 2,500
#: idle steps) a long log loses its first places (docs/real_logs.md: the 10x-rate variant
#: of ACES hit the cap at 1,000 of its 2,196 mapped scans)
LOG_EPISODIC: dict[str, Any] = {"max_neurons": 50_000, "probation_idle": None, "max_idle": None}
LOCALIZER_FILE = "localizer.json"
#: key of ``localizer.json`` holding the odometry's systematic error (:func:`odometry_bias`)
BIAS_KEY = "odometry_bias"
#: share of the odometry's error variance a fitted bias must explain to be used
BIAS_GAIN = 0.1
#: particle-filter settings for logs (docs/real_logs.md); the motion noise is fitted on the
#: mapped part of the log (:func:`localizer_options`)
LOG_PARTICLES: dict[str, Any] = {"estimate": "particles", "unmapped": 0.05, "sharpness": 0.3,
                                 "min_travel": 0.4, "particles": 3000}


def localizer_options(poses: np.ndarray, odometry: np.ndarray | None, floor: float = 0.01,
                      calibrate: bool = True) -> dict[str, Any]:
    """:data:`LOG_PARTICLES` plus the motion noise fitted on the mapped scans' poses and
    odometry (:func:`~dmarm_gym.memory.localize.motion_noise`; none without odometry); with
    ``calibrate`` the odometry's systematic error first (:func:`odometry_bias`, kept when it
    explains at least :data:`BIAS_GAIN` of the error variance; saved under :data:`BIAS_KEY`:
    ``dmarm localize`` corrects the log's odometry with it)."""
    from dmarm_gym.memory.localize import motion_noise

    out = dict(LOG_PARTICLES)
    if odometry is not None and len(poses) >= 2:
        bias = odometry_bias(poses, odometry) if calibrate else None
        if bias is not None:
            fixed = correct_odometry(odometry, bias)
            e0, e1 = (sum(v ** 2 for k, v in motion_noise(poses, o, floor=0.0).items() if k != "turn_per_m")
                      for o in (odometry, fixed))
            # kept when it explains at least BIAS_GAIN of the odometry's error (zero-mean noise:
            # the fit is noise itself, and correcting by it only perturbs the path)
            if e0 > 0 and e1 <= (1.0 - BIAS_GAIN) * e0:
                odometry = fixed   # the noise left after the systematic error is taken out
                out[BIAS_KEY] = {k: round(v, 6) for k, v in bias.items()}
        out.update({k: round(v, 6) for k, v in motion_noise(poses, odometry, floor=floor).items()})
    return out


def make_features(log: LaserLog, settings: dict[str, Any] | None = None) -> ScanFeatures:
    """The :class:`ScanFeatures` of a log (``settings`` over :data:`DEFAULT_FEATURES`)."""
    s = dict(DEFAULT_FEATURES)
    s.update(settings or {})
    s.pop("n_beams", None)
    s.pop("max_range", None)
    mr = s.pop("min_range", max(log.min_range, LOG_MIN_RANGE))
    return ScanFeatures(log.n_beams, log.max_range, min_range=mr, **s)


def map_log(X: np.ndarray, poses: np.ndarray, config: dict[str, Any] | None = None,
            seed: int = 0, calibrate: bool | dict[str, float] = True,
            progress: Callable[[int, int], None] | None = None) -> DMARM:
    """Learn a DM-ARM map from features ``X`` with the log's poses (no labels).

    ``calibrate`` sets the working / episodic ``a_T`` from ``X`` first
    (:func:`~dmarm_gym.memory.calibrate.calibrate_thresholds`; a dict gives the quantiles).
    """
    if calibrate:
        q = calibrate if isinstance(calibrate, dict) else None
        cfg = calibrate_thresholds(X, quantiles=q, base=config)
    else:
        cfg = config
    mem = DMARM(X.shape[1], labels=(), config=cfg, seed=seed)
    n = X.shape[0]
    for i in range(n):
        mem.step(X[i], pose=tuple(poses[i, :2].tolist()), learn=True)
        if progress is not None and (i % 100 == 0 or i == n - 1):
            progress(i + 1, n)
    return mem


def localize(mem: DMARM, X: np.ndarray, method: str = "filter",
             localizer: dict[str, Any] | None = None,
             displacements: np.ndarray | None = None, odometry: np.ndarray | None = None,
             start: Any = None, start_odometry: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """Frozen run over ``X``: ``(n, 2)`` estimates (NaN when unknown) and ``(n,)`` confidences.

    ``method``: ``"filter"`` (:class:`SequenceLocalizer`; ``displacements``: ``(n,)`` metres
    travelled since the previous scan for its motion model, ``None``: time-based),
    ``"particles"`` (:class:`~dmarm_gym.memory.localize.ParticleLocalizer`; ``odometry``:
    ``(n, 3)`` odometry poses, required) or ``"bmu"`` (stored location of the episodic BMU
    of each step, confidence 1 when known). ``start``: the pose the filters start from when it
    is known (``None``: global localization); ``start_odometry``: the odometry pose there
    (particles: the first scan is then reached by the odometry increment from the start).
    """
    if method not in ("filter", "bmu", "particles"):
        raise ValueError(f"method must be 'filter', 'bmu' or 'particles', got {method!r}")
    if method == "particles" and (odometry is None or np.shape(odometry) != (X.shape[0], 3)):
        raise ValueError("method 'particles' needs (n, 3) odometry poses (a log with odometry)")
    mem.reset_context()
    n = X.shape[0]
    est = np.full((n, 2), np.nan)
    conf = np.zeros(n)
    if method == "particles":
        from dmarm_gym.memory.localize import ParticleLocalizer

        pf = ParticleLocalizer(mem, **(localizer or {}))
        pf.reset(start, odometry=start_odometry if start is not None else None)
        for i in range(n):
            mem.step(X[i], learn=False)
            lr = pf.update(pf.distances(X[i]), odometry[i])
            if lr.location is not None:
                est[i], conf[i] = lr.location, lr.confidence
        mem.reset_context()
        return est, conf
    loc = SequenceLocalizer(mem, **(localizer or {})) if method == "filter" else None
    if loc is not None:
        loc.reset(start)
    for i in range(n):
        if loc is None:
            r = mem.step(X[i], learn=False)
            if r.location is not None:
                est[i], conf[i] = r.location, 1.0
        else:
            _, lr = loc.step(X[i], None if displacements is None else float(displacements[i]))
            if lr.location is not None:
                est[i], conf[i] = lr.location, lr.confidence
    mem.reset_context()
    return est, conf


def correct_odometry(odometry: np.ndarray, bias: dict[str, float]) -> np.ndarray:
    """Odometry ``(n, 3)`` integrated again from its robot-frame increments, each scaled:
    translation by ``bias["scale"]``, turn by ``bias["turn_scale"]`` plus ``bias["drift"]``
    rad per metre (from its first pose; only increments matter to the filters)."""
    from dmarm_gym.memory.localize import _increments

    Q0 = np.asarray(odometry, dtype=float)
    try:
        k, kt, c = (float(bias[key]) for key in ("scale", "turn_scale", "drift"))
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"odometry bias must hold numbers scale, turn_scale, drift; got {bias!r}") from None
    if not all(math.isfinite(v) for v in (k, kt, c)):
        raise ValueError(f"odometry bias must be finite, got {bias!r}")
    b = _increments(Q0)
    d = np.hypot(b[:, 0], b[:, 1])
    f, lat, t = k * b[:, 0], k * b[:, 1], kt * b[:, 2] + c * d
    Q = np.zeros_like(Q0)
    Q[0] = Q0[0]
    for i in range(b.shape[0]):
        cs, sn = math.cos(Q[i, 2]), math.sin(Q[i, 2])
        Q[i + 1] = (Q[i, 0] + cs * f[i] - sn * lat[i], Q[i, 1] + sn * f[i] + cs * lat[i], Q[i, 2] + t[i])
    Q[:, 2] = (Q[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return Q


def odometry_bias(poses: np.ndarray, odometry: np.ndarray, min_travel: float = 2.0) -> dict[str, float] | None:
    """The odometry's systematic error on mapping data (known poses): least-squares factors
    with ``true translation ~ scale * odometry translation`` and ``true turn ~ turn_scale *
    odometry turn + drift * metres`` (:func:`correct_odometry` undoes them). ``None`` with
    under ``min_travel`` metres of odometry; factors clamped to [0.8, 1.25], drift to
    +-0.2 rad/m (a fit beyond is a log whose odometry is not the robot's)."""
    from dmarm_gym.memory.localize import _increments

    a, b = _increments(np.asarray(poses, dtype=float)), _increments(np.asarray(odometry, dtype=float))
    d = np.hypot(b[:, 0], b[:, 1])
    if float(d.sum()) < min_travel:
        return None
    k = float((a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]).sum() / max(float((d ** 2).sum()), 1e-12))
    if float(np.abs(b[:, 2]).sum()) >= 1.0:
        (kt, c), *_ = np.linalg.lstsq(np.column_stack([b[:, 2], d]), a[:, 2], rcond=None)
    else:
        kt, c = 1.0, float(((a[:, 2] - b[:, 2]) * d).sum() / max(float((d ** 2).sum()), 1e-12))
    return {"scale": float(np.clip(k, 0.8, 1.25)), "turn_scale": float(np.clip(kt, 0.8, 1.25)),
            "drift": float(np.clip(c, -0.2, 0.2))}


def perturb_odometry(poses: np.ndarray, noise: float, seed: int = 0) -> np.ndarray:
    """Odometry ``(n, 3)`` integrated from ``poses``' robot-frame increments with noise: s.d.
    ``noise`` of the distance (forward and lateral) and of the turn, plus ``0.4 * noise`` rad
    per metre (for logs whose odometry fields hold the corrected poses; docs/real_logs.md)."""
    from dmarm_gym.memory.localize import _increments

    if not (math.isfinite(noise) and noise >= 0):
        raise ValueError(f"odometry noise must be a finite number >= 0, got {noise!r}")
    P = np.asarray(poses, dtype=float)
    rng = np.random.default_rng(seed)
    a = _increments(P)
    d = np.hypot(a[:, 0], a[:, 1])
    z = rng.standard_normal((a.shape[0], 3))
    f = a[:, 0] * (1.0 + noise * z[:, 0])
    lat = a[:, 1] + noise * d * z[:, 1]
    t = a[:, 2] + (noise * np.abs(a[:, 2]) + 0.4 * noise * d) * z[:, 2]
    Q = np.zeros_like(P)
    Q[0] = P[0]
    for i in range(a.shape[0]):
        c, s_ = math.cos(Q[i, 2]), math.sin(Q[i, 2])
        Q[i + 1] = (Q[i, 0] + c * f[i] - s_ * lat[i], Q[i, 1] + s_ * f[i] + c * lat[i], Q[i, 2] + t[i])
    return Q


def odometry_steps(log: LaserLog) -> np.ndarray:
    """Metres travelled since the previous scan, from the log's odometry (else its poses)."""
    P = log.odometry if log.odometry is not None else log.poses
    d = np.zeros(len(log))
    d[1:] = np.hypot(*np.diff(P[:, :2], axis=0).T)
    return d


#: rows per block of the pairwise computations below (bounded memory on long logs)
CHUNK = 1024


def nn_reference(X_train: np.ndarray, P_train: np.ndarray, X_test: np.ndarray,
                 chunk: int = CHUNK) -> np.ndarray:
    """Raw single-scan 1-NN: each test scan takes the pose of the nearest training feature."""
    xx = np.einsum("ij,ij->i", X_train, X_train)
    nn = np.empty(X_test.shape[0], dtype=np.int64)
    for a in range(0, X_test.shape[0], chunk):
        nn[a:a + chunk] = np.argmin(xx[None, :] - 2.0 * X_test[a:a + chunk] @ X_train.T, axis=1)
    return P_train[nn, :2].copy()


def revisits(poses: np.ndarray, split: int, radius: float = 1.0,
             angle: float = math.pi / 4) -> np.ndarray:
    """Mask over scans ``split:`` that revisit a place of scans ``:split`` (a first-part pose
    within ``radius`` metres and ``angle`` radians of heading)."""
    A, B = poses[:split], poses[split:]
    out = np.zeros(B.shape[0], dtype=bool)
    if A.shape[0] == 0 or B.shape[0] == 0:
        return out
    for a in range(0, B.shape[0], CHUNK):
        b = B[a:a + CHUNK]
        d = np.hypot(b[:, None, 0] - A[None, :, 0], b[:, None, 1] - A[None, :, 1])
        dth = np.abs((b[:, None, 2] - A[None, :, 2] + np.pi) % (2 * np.pi) - np.pi)
        out[a:a + CHUNK] = ((d <= radius) & (dth <= angle)).any(axis=1)
    return out


def near_map(mem: DMARM, poses: np.ndarray, radius: float = 1.0,
             angle: float = math.pi / 4) -> np.ndarray:
    """Mask of poses within ``radius`` of an episodic neuron's stored location (and within
    ``angle`` of its stored heading when it has one)."""
    em = mem.em
    has = em.extra("loc_n") > 0
    loc, hdg = em.extra("loc")[has], em.extra("hdg")[has]
    if loc.shape[0] == 0:
        return np.zeros(poses.shape[0], dtype=bool)
    hn = np.hypot(hdg[:, 0], hdg[:, 1])
    out = np.zeros(poses.shape[0], dtype=bool)
    for a in range(0, poses.shape[0], CHUNK):
        q = poses[a:a + CHUNK]
        d = np.hypot(q[:, None, 0] - loc[None, :, 0], q[:, None, 1] - loc[None, :, 1])
        c = np.cos(q[:, 2])[:, None] * hdg[None, :, 0] + np.sin(q[:, 2])[:, None] * hdg[None, :, 1]
        ok_h = (hn[None, :] == 0) | (c >= math.cos(angle) * hn[None, :])
        out[a:a + CHUNK] = ((d <= radius) & ok_h).any(axis=1)
    return out


def rates(est: np.ndarray, truth: np.ndarray, mask: np.ndarray | None = None,
          radii: Sequence[float] = RADII) -> dict[str, float]:
    """Share of (masked) scans whose estimate lies within each radius of the truth."""
    err = np.hypot(est[:, 0] - truth[:, 0], est[:, 1] - truth[:, 1])
    err = np.where(np.isnan(err), np.inf, err)
    if mask is not None:
        err = err[mask]
    if err.size == 0:
        return {f"loc_{r:g}": float("nan") for r in radii}
    return {f"loc_{r:g}": float(np.mean(err <= r)) for r in radii}


@dataclass
class SplitResult:
    """One learn-first-half / localize-second-half evaluation of a log."""

    rows: list[dict[str, Any]]
    neurons: dict[str, int]
    n_train: int
    n_test: int
    n_revisits: int


def evaluate_split(log: LaserLog, features: dict[str, Any] | None = None,
                   config: dict[str, Any] | None = None, calibrate: bool | dict[str, float] = True,
                   localizer: dict[str, Any] | None = None, seed: int = 0,
                   methods: Sequence[str] = ("bmu", "filter", "filter+odometry", "1-NN",
                                             "1-NN default features")) -> SplitResult:
    """Learn on the first half of ``log`` (poses known), freeze, localize the second half.

    Methods: ``"bmu"`` (episodic BMU's stored location), ``"filter"`` (sequence filter, time
    model), ``"filter+odometry"`` (motion from the log's odometry), ``"1-NN"`` (raw single-scan
    nearest neighbour on the same features), ``"1-NN default features"`` (on
    :data:`DEFAULT_FEATURES`, the issue's reference).
    """
    sf = make_features(log, features)
    X = sf.batch(log.ranges)
    h = len(log) // 2
    mem = map_log(X[:h], log.poses[:h], config=config, seed=seed, calibrate=calibrate)
    truth = log.poses[h:, :2]
    rev = revisits(log.poses, h)
    rows = []
    for m in methods:
        if m == "1-NN":
            est = nn_reference(X[:h], log.poses[:h], X[h:])
        elif m == "1-NN default features":
            X0 = make_features(log, {}).batch(log.ranges)
            est = nn_reference(X0[:h], log.poses[:h], X0[h:])
        elif m == "filter+odometry":
            est, _ = localize(mem, X[h:], "filter", localizer, displacements=odometry_steps(log)[h:])
        else:
            est, _ = localize(mem, X[h:], m, localizer)
        rows.append({"method": m, **{f"all_{k}": v for k, v in rates(est, truth).items()},
                     **{f"rev_{k}": v for k, v in rates(est, truth, rev).items()}})
    return SplitResult(rows, mem.n_neurons, h, len(log) - h, int(rev.sum()))


def save_features(sf: ScanFeatures, directory: str | Path) -> Path:
    """Write the feature settings beside a map (``features.json``)."""
    p = Path(directory) / FEATURES_FILE
    p.write_text(json.dumps(sf.to_dict(), indent=1))
    return p


def load_features(map_path: str | Path, log: LaserLog) -> ScanFeatures:
    """The feature settings saved beside ``map_path`` (defaults if there is no file)."""
    p = Path(map_path).parent / FEATURES_FILE
    if not p.exists():
        return make_features(log)
    try:
        d = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{p}: unreadable feature settings: {exc}") from None
    if not isinstance(d, dict):
        raise ValueError(f"{p}: feature settings must be a JSON object")
    if int(d.get("n_beams", log.n_beams)) != log.n_beams:
        raise ValueError(f"the map was built from {d['n_beams']}-beam scans; the log has "
                         f"{log.n_beams} beams")
    d.pop("n_beams", None)
    mr = d.pop("max_range", log.max_range)
    try:
        return ScanFeatures(log.n_beams, float(mr), **d)
    except TypeError as exc:
        raise ValueError(f"{p}: bad feature settings: {exc}") from None
