"""Lasers and logs we do not have, made from the ones we do: variants of a CARMEN log run
through ``dmarm map --log`` and ``dmarm localize`` with their default options
(``docs/real_logs.md``, "Other lasers and logs").

A variant rewrites a log (other beam counts, fields of view, max ranges, invalid-reading
conventions, dropouts, scan rates, odometry) and writes it as a CARMEN file the way a logger
would (``FLASER`` for 180-degree lasers, ``ROBOTLASER1`` + ``ODOM`` otherwise; a
``robot_front_laser_max`` PARAM line); the commands then read that file like any other log::

    python -m dmarm_gym.experiments.logs_variants --log aces.log.gz --variant beams=361 \\
        --variant fov=120,maxrange=8,invalid=0 --json

Each run: ``dmarm map --log V --fraction 0.5 --out D`` then ``dmarm localize --map D/map.npz
--log V --skip-fraction 0.5 --reference --json`` (defaults otherwise); one JSON line per
(log, variant) on stdout (and ``--out FILE.jsonl``, appended as each finishes).

Variant terms (join with ``,``): ``beams=N`` (nearest-beam resampling over the same field of
view), ``fov=DEG`` (crop to the central DEG degrees; wider than the laser: the extra beams
are no return), ``maxrange=M`` (readings at or beyond M m are no return, the laser's max range
becomes M), ``invalid=0|nan|max`` (how no-return readings are written), ``dropout=P`` (share
P of the beams of each scan made no return at random), ``every=K`` (every K-th scan),
``repeat=K`` (K scans per logged interval, poses and odometry interpolated, each scan the
nearer logged scan's end points seen from the interpolated pose, 1 cm noise: a K-times
higher scan rate), ``noise=F`` (the odometry
fields: the corrected poses' increments with relative noise F, in another frame),
``truepos=F`` (a simulator-style log: the laser lines carry the noisy odometry of ``noise=F``
as the robot pose, the corrected poses are ``TRUEPOS`` lines), ``raw=F`` (an uncorrected log:
the noisy odometry is the only pose), ``bias=F`` (a systematic odometry error: translations
and turns scaled by 1 + F, plus 0.4 F rad of drift per metre; after ``noise``), ``odom=none`` (no odometry at all; ``ROBOTLASER1``
without ``ODOM``).
"""

from __future__ import annotations

import argparse
import contextlib
import gzip
import io
import json
import math
import resource
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from dmarm_gym.logs import LaserLog, read_log

TERMS = ("beams", "fov", "maxrange", "invalid", "dropout", "every", "repeat", "noise", "truepos",
         "raw", "bias", "odom")


def parse_variant(spec: str) -> dict[str, str]:
    """``"beams=361,invalid=0"`` -> ``{"beams": "361", "invalid": "0"}`` (``"base"``: none)."""
    out: dict[str, str] = {}
    if spec.strip() in ("", "base"):
        return out
    for term in spec.split(","):
        k, sep, v = term.strip().partition("=")
        if not sep or k not in TERMS:
            raise ValueError(f"variant term {term!r}: expected one of {', '.join(t + '=...' for t in TERMS)}")
        out[k] = v
    return out


def _noisy_odometry(poses: np.ndarray, noise: float, seed: int) -> np.ndarray:
    """The poses' increments with noise, integrated in another frame (offset 3, -2 m, 0.7 rad)."""
    from dmarm_gym.experiments.logs import perturb_odometry

    Q = perturb_odometry(poses, noise, seed=seed)
    c, s = math.cos(0.7), math.sin(0.7)
    x, y = Q[:, 0] - Q[0, 0], Q[:, 1] - Q[0, 1]
    out = np.column_stack([3.0 + c * x - s * y, -2.0 + s * x + c * y, Q[:, 2] + 0.7])
    out[:, 2] = (out[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return out


def _warp(R: np.ndarray, bad: np.ndarray, src: np.ndarray, dst: np.ndarray, ang: np.ndarray,
          mr: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Scans ``R`` taken at poses ``src`` as seen from poses ``dst``: each valid reading's end
    point moved into the new frame and binned into the nearest beam (the shortest wins, 1 cm
    noise); beams that receive no point are no return."""
    res = float(np.median(np.diff(ang)))
    out = np.full(R.shape, mr)
    got = np.zeros(R.shape, dtype=bool)
    for i in range(R.shape[0]):
        ok = ~bad[i]
        a = ang[ok] + src[i, 2]
        px = src[i, 0] + R[i, ok] * np.cos(a) - dst[i, 0]
        py = src[i, 1] + R[i, ok] * np.sin(a) - dst[i, 1]
        r = np.hypot(px, py) + 0.01 * rng.standard_normal(px.shape[0])
        b = np.rint((((np.arctan2(py, px) - dst[i, 2] - ang[0]) + np.pi) % (2 * np.pi) - np.pi) / res)
        b = b.astype(int)
        keep = (b >= 0) & (b < ang.size) & (r > 0.02) & (r < mr)
        np.minimum.at(out[i], b[keep], r[keep])
        got[i, b[keep]] = True
    return out, ~got


def make_variant(log: LaserLog, spec: str, seed: int = 1) -> tuple[LaserLog, dict[str, Any]]:
    """The log rewritten by ``spec`` and how to write it (``invalid``, ``truepos``, ``laser``)."""
    v = parse_variant(spec)
    rng = np.random.default_rng(seed)
    R = log.ranges.copy()
    bad = ~np.isfinite(R) | (R >= log.max_range) | (R < max(log.min_range, 1e-6))
    ang, mr = log.angles.copy(), log.max_range
    times, poses = log.times.copy(), log.poses.copy()
    odo = None if log.odometry is None else log.odometry.copy()
    res = float(np.median(np.diff(ang))) if ang.size > 1 else 0.0
    if "every" in v:
        k = int(v["every"])
        idx = np.arange(0, len(log), k)
        R, bad, times, poses = R[idx], bad[idx], times[idx], poses[idx]
        odo = None if odo is None else odo[idx]
    if "repeat" in v:
        k = int(v["repeat"])
        n = R.shape[0]
        f = np.arange((n - 1) * k + 1) / k
        i0 = np.minimum(np.floor(f).astype(int), n - 1)
        i1 = np.minimum(i0 + 1, n - 1)
        w = f - i0
        near = np.where(w < 0.5, i0, i1)
        times = times[i0] * (1 - w) + times[i1] * w

        def lerp(P: np.ndarray) -> np.ndarray:
            th = np.unwrap(P[:, 2])
            Q = P[i0] * (1 - w[:, None]) + P[i1] * w[:, None]
            Q[:, 2] = ((th[i0] * (1 - w) + th[i1] * w) + np.pi) % (2 * np.pi) - np.pi
            return Q

        new_poses = lerp(poses)
        R, bad = _warp(R[near], bad[near], poses[near], new_poses, ang, mr, rng)
        poses = new_poses
        odo = None if odo is None else lerp(odo)
    if "beams" in v:
        nb = int(v["beams"])
        fov = res * ang.size
        new = ang[0] + (np.arange(nb) + 0.5) * fov / nb - res / 2
        pick = np.clip(np.rint((new - ang[0]) / res).astype(int), 0, ang.size - 1)
        R, bad, ang = R[:, pick], bad[:, pick], new
        res = fov / nb
    if "fov" in v:
        half = math.radians(float(v["fov"])) / 2
        centre = 0.5 * (ang[0] + ang[-1])
        m = int(round(2 * half / res))
        new = centre + (np.arange(m) - (m - 1) / 2) * res
        pick = np.rint((new - ang[0]) / res).astype(int)
        inside = (pick >= 0) & (pick < ang.size)
        Rn = np.full((R.shape[0], m), mr)
        Rn[:, inside] = R[:, pick[inside]]
        bn = np.ones((R.shape[0], m), dtype=bool)
        bn[:, inside] = bad[:, pick[inside]]
        R, bad, ang = Rn, bn, new
    if "maxrange" in v:
        mr = float(v["maxrange"])
        bad = bad | (R >= mr)
    if "dropout" in v:
        bad = bad | (rng.random(R.shape) < float(v["dropout"]))
    how: dict[str, Any] = {"invalid": v.get("invalid", "max"), "truepos": None,
                           "laser": "FLASER" if abs(res * ang.size - math.pi) < 0.02 else "ROBOTLASER1"}
    if how["invalid"] not in ("0", "nan", "max"):
        raise ValueError(f"invalid must be 0, nan or max, got {how['invalid']!r}")
    R = np.where(bad, mr, np.minimum(R, mr - 1e-3))
    for key in ("noise", "truepos", "raw"):
        if key in v:
            noisy = _noisy_odometry(poses, float(v[key]), seed)
            if key == "noise":
                odo = noisy
            elif key == "truepos":
                how["truepos"], odo = poses, noisy
                poses = noisy
            else:
                odo, poses = noisy, noisy
    if "bias" in v:   # systematic odometry error: translation and turns (1 + F) x, 0.4 F rad/m drift
        if "truepos" in v or "raw" in v:
            raise ValueError("bias=F combines with noise=F only")
        from dmarm_gym.experiments.logs import correct_odometry

        F = float(v["bias"])
        odo = correct_odometry(poses if odo is None else odo, {"scale": 1 + F, "turn_scale": 1 + F, "drift": 0.4 * F})
    if v.get("odom") == "none":
        odo = None
        how["laser"] = "ROBOTLASER1"
    elif "odom" in v:
        raise ValueError(f"odom must be 'none', got {v['odom']!r}")
    out = LaserLog(times, R, ang, mr, poses, odo, 0.0, source=f"{log.source}[{spec}]")
    return out, how


def write_variant(log: LaserLog, how: dict[str, Any], path: str | Path) -> None:
    """Write ``log`` as a CARMEN file (gzipped if ``.gz``): invalid readings as ``how["invalid"]``,
    ``FLASER`` or ``ROBOTLASER1`` (+ ``ODOM`` lines), ``TRUEPOS`` lines if ``how["truepos"]``."""
    mr = log.max_range
    inv = {"0": "0", "nan": "nan", "max": f"{mr:.2f}"}[how["invalid"]]
    lines = ["# CARMEN log: a variant written by dmarm_gym.experiments.logs_variants",
             f"PARAM robot_front_laser_max {mr:g} nohost 0"]
    a = log.angles
    res = float(a[1] - a[0]) if a.size > 1 else 0.0
    tp = how.get("truepos")
    for i in range(len(log)):
        t = f"{log.times[i]:.6f}"
        r = " ".join(inv if x >= mr else f"{x:.3f}" for x in log.ranges[i])
        x, y, th = (f"{v:.6f}" for v in log.poses[i])
        if tp is not None:
            tx, ty, tth = (f"{v:.6f}" for v in tp[i])
            ox, oy, oth = (f"{v:.6f}" for v in log.odometry[i])
            lines.append(f"TRUEPOS {tx} {ty} {tth} {ox} {oy} {oth} {t} nohost {t}")
        if how["laser"] == "FLASER":
            o = log.odometry[i] if log.odometry is not None else log.poses[i]
            ox, oy, oth = (f"{v:.6f}" for v in o)
            lines.append(f"FLASER {log.n_beams} {r} {x} {y} {th} {ox} {oy} {oth} {t} nohost {t}")
        else:
            if log.odometry is not None:
                ox, oy, oth = (f"{v:.6f}" for v in log.odometry[i])
                lines.append(f"ODOM {ox} {oy} {oth} 0 0 0 {t} nohost {t}")
            lines.append(f"ROBOTLASER1 0 {a[0]:.6f} {res * a.size:.6f} {res:.6f} {mr:g} 0.01 0 "
                         f"{log.n_beams} {r} 0 {x} {y} {th} {x} {y} {th} 0 0 0 0 0 {t} nohost {t}")
    text = "\n".join(lines) + "\n"
    opener = gzip.open if str(path).endswith(".gz") else open
    with opener(path, "wt") as f:
        f.write(text)


def _cli(argv: list[str]) -> tuple[int, str, str]:
    from dmarm_gym import cli

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


def run_variant(log_path: str, spec: str, workdir: str | Path, seed: int = 1) -> dict[str, Any]:
    """Write the variant, map its first half, localize its second half (default options)."""
    t0 = resource.getrusage(resource.RUSAGE_SELF).ru_utime
    w = Path(workdir)
    w.mkdir(parents=True, exist_ok=True)
    vlog, how = make_variant(read_log(log_path), spec, seed=seed)
    vp = w / "variant.log.gz"
    write_variant(vlog, how, vp)
    row: dict[str, Any] = {"log": Path(log_path).name, "variant": spec, "scans": len(vlog),
                           "beams": vlog.n_beams, "fov_deg": round(math.degrees(vlog.fov), 1),
                           "max_range": vlog.max_range, "laser": how["laser"]}
    code, _, err = _cli(["map", "--log", str(vp), "--fraction", "0.5", "--out", str(w / "map")])
    if code != 0:
        row.update(error=err.strip().splitlines()[-1] if err.strip() else f"exit {code}", exit=code)
        return row
    summ = json.loads((w / "map" / "summary.json").read_text())
    row["neurons"] = summ["neurons"]
    code, out, err = _cli(["localize", "--map", str(w / "map" / "map.npz"), "--log", str(vp),
                           "--skip-fraction", "0.5", "--reference", "--json"])
    if code != 0:
        row.update(error=err.strip().splitlines()[-1] if err.strip() else f"exit {code}", exit=code)
        return row
    r = json.loads(out)
    notes = [ln for ln in err.splitlines() if ln.startswith("dmarm: note")]
    row.update(method=r["method"], revisits=r["revisits"], overall=r["overall"],
               on_revisits=r["on_revisits"], reference_1nn=r["reference_1nn"], notes=notes,
               cpu_s=round(resource.getrusage(resource.RUSAGE_SELF).ru_utime - t0, 1))
    return row


def main(argv: list[str] | None = None) -> int:
    """Entry point (``python -m dmarm_gym.experiments.logs_variants``)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--log", action="append", required=True, help="CARMEN log (repeat for several)")
    ap.add_argument("--variant", action="append", default=None,
                    help="variant spec, e.g. beams=361 or fov=120,invalid=0 (repeat; default: base)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the variant's noise")
    ap.add_argument("--out", default=None, help="append one JSON line per run to this file")
    ap.add_argument("--json", action="store_true", help="print JSON lines instead of a table")
    args = ap.parse_args(argv)
    specs = args.variant or ["base"]
    for s in specs:
        parse_variant(s)
    for lp in args.log:
        for s in specs:
            tmp = tempfile.mkdtemp(prefix="dmarm-variant-")
            try:
                row = run_variant(lp, s, tmp, seed=args.seed)
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
            if args.out:
                with open(args.out, "a", encoding="utf-8") as f:
                    f.write(json.dumps(row) + "\n")
            if args.json:
                print(json.dumps(row), flush=True)
            elif "error" in row:
                print(f"{row['log']} {s}: exit {row['exit']}: {row['error']}", flush=True)
            else:
                d, n = row["on_revisits"], row["reference_1nn"]["on_revisits"]
                print(f"{row['log']} {s}: {row['method']}, {row['revisits']} revisits, 1 m: "
                      f"DM-ARM {d['loc_1']:.3f} vs 1-NN {n['loc_1']:.3f}; overall "
                      f"{row['overall']['loc_1']:.3f} vs {row['reference_1nn']['overall']['loc_1']:.3f}"
                      f" ({row['cpu_s']} s CPU)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
