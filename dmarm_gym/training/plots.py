"""Learning curves of ``dmarm train`` runs from their Monitor logs (``RUN/monitor/*.csv``)."""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np


def read_monitor(run_dir: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Episodes of a run in the order they ended: ``(env_steps_at_end, return, length)``.

    The env-step count is the cumulative sum of episode lengths over all copies, ordered by
    wall-clock end time (so it is approximate for vectorised runs).

    :raises ValueError: if the run has no monitor log or a log is malformed.
    """
    files = sorted(Path(run_dir, "monitor").glob("*.monitor.csv"))
    if not files:
        raise ValueError(f"no monitor logs in {str(Path(run_dir, 'monitor'))!r}")
    rows = []
    for f in files:
        with f.open(encoding="utf-8") as fh:
            lines = [ln for ln in fh if not ln.startswith("#")]
        for rec in csv.DictReader(lines):
            try:
                rows.append((float(rec["t"]), float(rec["r"]), int(rec["l"])))
            except (KeyError, ValueError) as exc:
                raise ValueError(f"malformed monitor log {str(f)!r}: {exc}") from None
    rows.sort()
    data = np.array(rows, dtype=np.float64).reshape(-1, 3)
    return np.cumsum(data[:, 2]), data[:, 1], data[:, 2]


def read_monitor_success(run_dir: str | os.PathLike) -> np.ndarray | None:
    """``is_success`` of every episode of a run (ordered as :func:`read_monitor`), or None if
    the logs have no such column (envs other than the office envs)."""
    files = sorted(Path(run_dir, "monitor").glob("*.monitor.csv"))
    rows = []
    for f in files:
        with f.open(encoding="utf-8") as fh:
            lines = [ln for ln in fh if not ln.startswith("#")]
        for rec in csv.DictReader(lines):
            if "is_success" not in rec:
                return None
            rows.append((float(rec["t"]), rec["is_success"].strip() == "True"))
    if not rows:
        return None
    rows.sort()
    return np.array([ok for _, ok in rows], dtype=bool)


def plot_learning_curves(runs: Mapping[str, str | os.PathLike], path: str | os.PathLike,
                         window: int = 20, reference: Mapping[str, float] | None = None,
                         max_steps: Mapping[str, int] | None = None) -> Path:
    """Plot the moving-average episode return of each run against env steps.

    :param runs: label -> run directory.
    :param window: moving-average window in episodes.
    :param reference: label -> a constant return to draw as a dashed line (e.g. the fuzzy switcher).
    :param max_steps: label -> last env step to draw (episodes ending after it are left out, e.g.
        those after the checkpoint that was evaluated).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for label, run in runs.items():
        steps, ret, _ = read_monitor(run)
        limit = (max_steps or {}).get(label)
        if limit is not None:
            keep = steps <= limit
            steps, ret = steps[keep], ret[keep]
        if len(ret) == 0:
            raise ValueError(f"run {label!r} has no finished episode to plot")
        w = min(window, len(ret))
        smooth = np.convolve(ret, np.ones(w) / w, mode="valid")
        ax.plot(steps[w - 1:], smooth, label=f"{label} ({len(ret)} episodes)")
    refs = dict(reference or {})
    if refs:
        # room above the highest reference line for its label (it sat on the axes' top edge)
        lo, hi = ax.get_ylim()
        lo, hi = min(lo, *refs.values()), max(hi, *refs.values())
        pad = 0.08 * (hi - lo if hi > lo else 1.0)
        ax.set_ylim(lo - pad, hi + pad)
    for label, value in refs.items():
        ax.axhline(value, ls="--", lw=1, color="grey")
        ax.annotate(label, (0.01, value), xycoords=("axes fraction", "data"), fontsize=8,
                    va="bottom", ha="left")
    ax.set_xlabel("env steps (decisions)")
    ax.set_ylabel(f"episode return ({window}-episode mean)")
    ax.legend(fontsize=8, loc="lower right")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path


__all__: Sequence[str] = ["plot_learning_curves", "read_monitor", "read_monitor_success"]
