"""``dmarm map --log FILE`` and ``dmarm localize``: maps from real robot logs, localization
against the log's poses (CARMEN logs, ROS 1 / ROS 2 bags)."""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

REFERENCE_FILE = "reference.npz"


def add_log_arguments(parser: argparse.ArgumentParser) -> None:
    """``--log``, ``--scan-topic``, ``--pose-topic`` (shared by ``map`` and ``localize``)."""
    g = parser.add_argument_group("real robot logs")
    g.add_argument("--log", default=None, help="CARMEN log (.log, .log.gz) or ROS 1 / ROS 2 bag")
    g.add_argument("--scan-topic", default=None, help="bag: sensor_msgs/LaserScan topic (default: the only one)")
    g.add_argument("--pose-topic", default=None,
                   help="bag: nav_msgs/Odometry, PoseStamped or /tf topic (default: the only pose topic, else /tf)")
    g.add_argument("--odom-topic", default=None,
                   help="bag: nav_msgs/Odometry topic of the odometry (default: the only other "
                        "Odometry topic, else the pose topic if it is one, else TF's odom frame)")
    g.add_argument("--nan", choices=("max", "error"), default="max",
                   help="NaN ranges: max (default): no return (the ROS convention), with a note "
                        "naming the first one; error: refuse the log")
    g.add_argument("--odometry-noise", type=float, default=None,
                   help="replace the log's odometry by its poses' increments with this relative noise "
                        "(seed 0; for corrected logs whose odometry fields are the corrected poses)")


def add_map_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dmarm map --log``."""
    add_log_arguments(parser)
    g = parser.add_argument_group("map from a log (with --log)")
    g.add_argument("--fraction", type=float, default=1.0,
                   help="learn from the first FRACTION of the log's scans (default: 1)")
    g.add_argument("--features", default=None,
                   help="scan descriptor: bins, hist, fft or a '+' combination (default: docs/real_logs.md)")
    g.add_argument("--clip", type=float, default=None, help="range in metres that maps to 1 (default 5.6)")
    g.add_argument("--calibrate", action="store_true",
                   help="set a_T of the working / episodic layers from the log (calibrate_thresholds)")
    g.add_argument("--location-mismatch", type=float, default=None,
                   help="metres; default: the log default of docs/real_logs.md, 0.5 on a "
                        "simulated floor (0 = off)")


def _read(args: argparse.Namespace) -> Any:
    from dmarm_gym.errors import UserError
    from dmarm_gym.logs import NaNRangeError, read_log

    try:
        try:
            log = read_log(args.log, scan_topic=args.scan_topic, pose_topic=args.pose_topic,
                           odom_topic=args.odom_topic)
        except NaNRangeError as exc:
            what = str(exc).split(" (pass nan=")[0]
            if getattr(args, "nan", "max") == "error":
                raise ValueError(f"{what} (--nan max reads them as no return)") from None
            log = read_log(args.log, scan_topic=args.scan_topic, pose_topic=args.pose_topic,
                           odom_topic=args.odom_topic, nan="max")
            print(f"dmarm: note: {what} (first of them); NaN ranges read as no return "
                  "(--nan error refuses such logs)", file=sys.stderr)
    except ImportError as exc:       # a bag without the `logs` extra: a user error, one line
        raise UserError(str(exc)) from None
    noise = getattr(args, "odometry_noise", None)
    if noise is not None:
        from dmarm_gym.experiments.logs import perturb_odometry

        if not (math.isfinite(noise) and noise >= 0):
            raise ValueError(f"--odometry-noise must be >= 0, got {noise!r}")
        log.odometry = perturb_odometry(log.poses, noise)
    return log


def _check_fraction(name: str, v: float, lo_open: bool) -> None:
    ok = (0.0 < v <= 1.0) if lo_open else (0.0 <= v < 1.0)
    if not (math.isfinite(v) and ok):
        raise ValueError(f"{name} must be in {'(0, 1]' if lo_open else '[0, 1)'}, got {v!r}")


def run_map(args: argparse.Namespace) -> int:
    """``dmarm map --log FILE --out DIR``: learn a map from the log's scans and poses."""
    from dmarm_gym.cliargs import check_output_dir
    from dmarm_gym.experiments import logs as L

    # user errors raise (ValueError / OSError): cli.main prints one line and exits with 2
    _check_fraction("--fraction", args.fraction, True)
    lm = L.DEFAULT_LOCATION_MISMATCH if args.location_mismatch is None else args.location_mismatch
    if not (math.isfinite(lm) and lm >= 0):
        raise ValueError(f"--location-mismatch must be >= 0 metres, got {lm!r}")
    out = check_output_dir(args.out)
    log = _read(args)
    settings: dict[str, Any] = {}
    if args.features is not None:
        settings["kind"] = args.features
    if args.clip is not None:
        settings["clip"] = args.clip
    sf = L.make_features(log, settings)
    n = max(2, int(round(args.fraction * len(log))))
    X = sf.batch(log.ranges[:n])
    quiet = getattr(args, "quiet", False)

    def progress(i: int, total: int) -> None:
        if not quiet:
            print(f"\rmapping {log.source}: {i}/{total} scans", end="" if i < total else "\n",
                  file=sys.stderr, flush=True)

    mem = L.map_log(X, log.poses[:n], config={"location_mismatch": lm or None,
                                              "episodic": dict(L.LOG_EPISODIC)}, seed=args.seed,
                    calibrate=args.calibrate, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    mem.save(out / "map.npz")
    L.save_features(sf, out)
    np.savez(out / REFERENCE_FILE, features=X, poses=log.poses[:n])
    loc_opts = L.localizer_options(log.poses[:n], None if log.odometry is None else log.odometry[:n])
    (out / L.LOCALIZER_FILE).write_text(json.dumps(loc_opts, indent=1), encoding="utf-8")
    summary = {"log": str(args.log), "source": log.source, "scans": len(log), "learned_scans": n,
               "beams": log.n_beams, "max_range": log.max_range, "features": sf.to_dict(),
               "calibrated": args.calibrate, "location_mismatch": lm or None,
               "neurons": mem.n_neurons,
               "a_T": {k: mem.config[k]["a_T"] for k in ("working", "episodic", "semantic")}}
    (out / "summary.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    if not quiet:
        print(f"{n} scans -> neurons {mem.n_neurons}; wrote {out / 'map.npz'}, features.json, "
              f"{REFERENCE_FILE}, {L.LOCALIZER_FILE}, summary.json")
    return 0


def _no_nan(v: Any) -> Any:
    """``v`` with NaN floats as ``None`` (strict JSON: a rate over no scans is null)."""
    if isinstance(v, dict):
        return {k: _no_nan(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_no_nan(x) for x in v]
    return None if isinstance(v, float) and math.isnan(v) else v


def _learned_scans(map_path: Path, log_path: str, n: int) -> int:
    """Scans of ``log_path`` the map learned (its ``summary.json``: the same file, or the same
    name and scan count), else 0."""
    p = map_path.parent / "summary.json"
    try:
        s = json.loads(p.read_text(encoding="utf-8"))
        same = int(s["scans"]) == n and (Path(s["log"]).resolve() == Path(log_path).resolve()
                                         or Path(s["log"]).name == Path(log_path).name)
        k = int(s["learned_scans"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0
    return k if same and 0 < k <= n else 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``dmarm localize``."""
    parser.add_argument("--map", required=True, help="map.npz written by `dmarm map --log`")
    add_log_arguments(parser)
    parser.add_argument("--skip-fraction", type=float, default=None,
                        help="localize only the scans after the first SKIP share (e.g. 0.5 when the "
                             "map learned the first half); revisits are then judged against them. "
                             "Default: on the log the map was learned from (its summary.json), the "
                             "scans it did not learn; else 0")
    parser.add_argument("--method", choices=("auto", "filter", "bmu", "particles"), default="auto",
                        help="auto (default): the particle filter on the log's odometry with the "
                             "settings the map saved (localizer.json), the graph sequence filter "
                             "when the log has no odometry; filter: the graph filter; bmu: the "
                             "episodic BMU's stored location; particles: the particle filter")
    parser.add_argument("--start-known", action="store_true",
                        help="start the filter at the log's first scan's pose (with --skip-fraction "
                             "> 0 this is the default: the last skipped scan, which the map learned)")
    parser.add_argument("--global-start", action="store_true",
                        help="localize globally: no start pose, even after skipped (mapped) scans")
    parser.add_argument("--odometry", action="store_true",
                        help="filter with the log's odometry as motion model (default: time-based)")
    parser.add_argument("--reference", action="store_true",
                        help="also report the raw single-scan 1-NN on the map's training scans")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument("--out", default=None, help="CSV: time stamp, estimated x, y, confidence per scan")


def run(args: argparse.Namespace) -> int:
    """Entry point of ``dmarm localize``."""
    from dmarm_gym.cliargs import check_output_file
    from dmarm_gym.experiments import logs as L
    from dmarm_gym.memory import DMARM

    # user errors raise (ValueError / OSError): cli.main prints one line and exits with 2
    if args.log is None:
        raise ValueError("--log is required")
    if args.skip_fraction is not None:
        _check_fraction("--skip-fraction", args.skip_fraction, False)
    if args.out is not None:
        check_output_file(args.out, "--out")
    mem = DMARM.load(args.map)
    log = _read(args)
    sf = L.load_features(args.map, log)
    if sf.dim != mem.input_dim:
        raise ValueError(f"the map takes {mem.input_dim}-D input, features.json gives {sf.dim}-D")
    ref = None
    if args.reference:
        rp = Path(args.map).parent / REFERENCE_FILE
        if not rp.exists():
            raise ValueError(f"--reference needs {rp} (written by `dmarm map --log`)")
        with np.load(rp) as z:
            ref = (z["features"], z["poses"])
    if args.skip_fraction is not None:
        k = int(round(args.skip_fraction * len(log)))
    else:
        k = _learned_scans(Path(args.map), args.log, len(log))
        if k == len(log):
            k = 0
            print("dmarm: note: the map learned every scan of this log, so these rates measure "
                  "recall (map part of a log with `dmarm map --log L --fraction 0.5`)", file=sys.stderr)
        elif k:
            print(f"dmarm: note: the map learned the first {k} of this log's {len(log)} scans; "
                  f"localizing the other {len(log) - k} (--skip-fraction 0: all)", file=sys.stderr)
    X = sf.batch(log.ranges[k:])
    truth = log.poses[k:, :2]
    if args.odometry and log.odometry is None:
        raise ValueError(f"--odometry: {log.source} has no odometry")
    disp = L.odometry_steps(log)[k:] if args.odometry else None
    method = args.method
    if method == "auto":
        method = "particles" if log.odometry is not None else "filter"
    if method == "particles" and log.odometry is None:
        raise ValueError(f"--method particles: {log.source} has no odometry")
    if args.start_known and args.global_start:
        raise ValueError("--start-known and --global-start exclude each other")
    odo = log.odometry[k:] if method == "particles" else None
    # the start: the last mapped (skipped) scan's pose, which the map learned, by default
    known = not args.global_start and (k > 0 or args.start_known)
    s0 = max(k - 1, 0)
    start = tuple(float(v) for v in log.poses[s0]) if known else None
    start_odo = log.odometry[s0] if known and k > 0 and method == "particles" else None
    opts = None
    if method == "particles":
        lp = Path(args.map).parent / L.LOCALIZER_FILE
        opts = dict(L.LOG_PARTICLES)
        if lp.exists():
            try:
                saved = json.loads(lp.read_text())
            except (OSError, json.JSONDecodeError) as exc:
                raise ValueError(f"{lp}: unreadable localizer settings: {exc}") from None
            if not isinstance(saved, dict):
                raise ValueError(f"{lp}: localizer settings must be a JSON object")
            opts.update(saved)
        bias = opts.pop(L.BIAS_KEY, None)
        if bias is not None:   # the systematic odometry error fitted on the mapped scans
            fixed = L.correct_odometry(log.odometry, bias)
            odo = fixed[k:]
            start_odo = fixed[s0] if start_odo is not None else None
    est, conf = L.localize(mem, X, method, localizer=opts, displacements=disp, odometry=odo,
                           start=start, start_odometry=start_odo)
    if k > 0:
        rev = L.revisits(log.poses, k)
        rev_def = "scans within 1 m and 45 deg of a pose among the skipped scans"
    else:
        rev = L.near_map(mem, log.poses)
        rev_def = "scans within 1 m (and 45 deg when stored) of an episodic neuron"
    res: dict[str, Any] = {"log": str(args.log), "map": str(args.map), "scans": int(X.shape[0]),
                           "revisits": int(rev.sum()), "revisit_definition": rev_def,
                           "method": method, "odometry": disp is not None or odo is not None,
                           "start_known": start is not None,
                           "overall": L.rates(est, truth), "on_revisits": L.rates(est, truth, rev)}
    if ref is not None:
        e1 = L.nn_reference(ref[0], ref[1], X)
        res["reference_1nn"] = {"overall": L.rates(e1, truth), "on_revisits": L.rates(e1, truth, rev)}
    if args.out is not None:
        p = Path(args.out)
        p.parent.mkdir(parents=True, exist_ok=True)
        with p.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["time", "x", "y", "confidence"])
            for t, (x, y), c in zip(log.times[k:], est, conf, strict=True):
                w.writerow([repr(float(t)), "" if math.isnan(x) else f"{x:.4f}",
                            "" if math.isnan(y) else f"{y:.4f}", f"{c:.4f}"])
        res["csv"] = str(p)
    if args.json:
        print(json.dumps(_no_nan(res), indent=1, allow_nan=False))
    else:
        print(f"{res['scans']} scans, {res['revisits']} revisits ({rev_def}); method {method}"
              f"{' + odometry' if res['odometry'] else ''}")
        print(f"{'':>22} {'0.5 m':>7} {'1 m':>7} {'2 m':>7}")
        rows = [("DM-ARM overall", res["overall"]), ("DM-ARM on revisits", res["on_revisits"])]
        if ref is not None:
            rows += [("1-NN overall", res["reference_1nn"]["overall"]),
                     ("1-NN on revisits", res["reference_1nn"]["on_revisits"])]
        for name, r in rows:
            print(f"{name:>22} " + " ".join(f"{r[f'loc_{x:g}']:>7.3f}" for x in L.RADII))
    return 0
