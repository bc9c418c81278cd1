"""Figures and Markdown tables of ``docs/results_rl.md`` from a ``dmarm eval`` folder and the
training runs it evaluated.

    python -m dmarm_gym.experiments.rl_figures --eval runs/eval \\
        --run "PPO + map, seed 0=runs/ppo-map-s0" --run "PPO, no map, seed 0=runs/ppo-nomap-s0@150000" \\
        --pair ppo-map-s0:ppo-nomap-s0 --out docs/figures

writes ``rl_eval.png`` (the evaluation's bar charts, error bars of counts stopping at zero) and
``rl_learning_curves.png`` (moving-mean training return against env steps, the fuzzy rule's
evaluation return as a dashed line), and prints the results table, the seed-paired differences
against ``--baseline`` and each ``--pair``. ``DIR@STEPS`` cuts a run's curve at ``STEPS`` (the
checkpoint that was evaluated when a run was stopped early).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dmarm_gym.training.evaluate import Episode, paired_comparison, plot_results
from dmarm_gym.training.plots import plot_learning_curves

#: seed-paired metrics of the doc's tables (``ret`` is the return)
DOC_METRICS: tuple[str, ...] = ("success", "time_s", "collisions_person", "fault_person", "ret")


def load_eval(folder: str | os.PathLike) -> tuple[list[dict[str, Any]], list[Episode]]:
    """Rows and episodes of ``folder/eval.json`` (written by ``dmarm eval``).

    :raises ValueError: if the file is missing or lacks ``rows`` / ``episodes``.
    """
    path = Path(folder, "eval.json")
    if not path.is_file():
        raise ValueError(f"no eval.json in {str(folder)!r} (run dmarm eval --out {folder})")
    data = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict) or "rows" not in data or "episodes" not in data:
        raise ValueError(f"{str(path)!r} has no 'rows' and 'episodes'")
    return list(data["rows"]), [Episode(**e) for e in data["episodes"]]


def parse_run(spec: str) -> tuple[str, Path, int | None]:
    """``LABEL=DIR`` or ``LABEL=DIR@STEPS`` -> ``(label, dir, steps or None)``.

    :raises ValueError: on a spec without ``=`` or a bad ``STEPS``.
    """
    label, sep, rest = spec.partition("=")
    if not sep or not label or not rest:
        raise ValueError(f"--run wants LABEL=DIR[@STEPS], got {spec!r}")
    folder, at, steps = rest.partition("@")
    if not at:
        return label, Path(folder), None
    if not steps.isdigit() or int(steps) < 1:
        raise ValueError(f"--run {spec!r}: STEPS must be a positive integer, got {steps!r}")
    return label, Path(folder), int(steps)


def _num(value: Any, digits: int) -> str:
    v = float(value)
    return "nan" if math.isnan(v) else f"{v:.{digits}f}"


def results_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown table of the evaluation rows (the columns of ``docs/results_rl.md``)."""
    out = ["| policy | success | traverse time s (std) | person contacts | of which at fault "
           "| furniture | path m | avoid / wall / fast | return (std) |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(
            f"| {r['policy']} | {_num(r['success_rate'], 2)} | {_num(r['time_s'], 1)} ({_num(r['time_s_std'], 1)}) "
            f"| {_num(r['collisions_person'], 2)} | {_num(r['fault_person'], 2)} "
            f"| {_num(r['collisions_furniture'], 2)} | {_num(r['path_length_m'], 1)} "
            f"| {_num(r['share_avoid'], 2)} / {_num(r['share_wall'], 2)} / {_num(r['share_fast'], 2)} "
            f"| {_num(r['return'], 1)} ({_num(r['return_std'], 1)}) |")
    return "\n".join(out)


def paired_table(episodes: Sequence[Episode], pairs: Sequence[tuple[str, str]],
                 metrics: Sequence[str] = DOC_METRICS) -> str:
    """Markdown table of seed-paired differences ``policy - reference`` (mean [95 % t interval])."""
    out = ["| policy - reference | " + " | ".join(metrics) + " |", "|---|" + "---|" * len(metrics)]
    for policy, reference in pairs:
        cmp = paired_comparison(episodes, policy, reference, metrics=metrics)
        cells = " | ".join(f"{c['mean']:+.2f} [{c['low']:+.2f}, {c['high']:+.2f}]" for c in cmp.values())
        out.append(f"| {policy} - {reference} | {cells} |")
    return "\n".join(out)


def make_figures(eval_dir: str | os.PathLike, runs: Sequence[str], out_dir: str | os.PathLike,
                 baseline: str = "fuzzy", window: int = 30) -> dict[str, Path]:
    """Write ``rl_eval.png`` and (with ``runs``) ``rl_learning_curves.png`` into ``out_dir``.

    :param runs: ``LABEL=DIR[@STEPS]`` specs of the training runs.
    :param baseline: policy whose mean evaluation return is drawn as the reference line.
    """
    rows, _ = load_eval(eval_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"eval": plot_results(rows, out / "rl_eval.png")}
    if runs:
        parsed = [parse_run(s) for s in runs]
        ref = {f"{r['policy']} (evaluation)": float(r["return"]) for r in rows if r["policy"] == baseline}
        paths["curves"] = plot_learning_curves(
            {label: folder for label, folder, _ in parsed}, out / "rl_learning_curves.png", window=window,
            reference=ref, max_steps={label: s for label, _, s in parsed if s is not None})
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: see the module docstring."""
    parser = argparse.ArgumentParser(prog="python -m dmarm_gym.experiments.rl_figures",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--eval", required=True, dest="eval_dir", help="dmarm eval output folder")
    parser.add_argument("--run", action="append", default=[], help="LABEL=DIR[@STEPS] (repeatable)")
    parser.add_argument("--baseline", default="fuzzy", help="reference policy (default: fuzzy)")
    parser.add_argument("--pair", action="append", default=[], help="POLICY:REFERENCE paired differences")
    parser.add_argument("--window", type=int, default=30, help="moving-mean window in episodes")
    parser.add_argument("--out", default="docs/figures", help="figure folder (default: docs/figures)")
    args = parser.parse_args(argv)
    try:
        pairs = []
        for spec in args.pair:
            a, sep, b = spec.partition(":")
            if not sep or not a or not b:
                raise ValueError(f"--pair wants POLICY:REFERENCE, got {spec!r}")
            pairs.append((a, b))
        for spec in args.run:
            parse_run(spec)
        rows, episodes = load_eval(args.eval_dir)
        vs_base = [(r["policy"], args.baseline) for r in rows if r["policy"] != args.baseline]
        print(results_table(rows), end="\n\n")
        print(paired_table(episodes, vs_base + pairs), end="\n\n")
        paths = make_figures(args.eval_dir, args.run, args.out, args.baseline, args.window)
    except ValueError as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
