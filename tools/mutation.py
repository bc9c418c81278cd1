"""Mutation testing of dmarm-gym's core modules (``make mutation``), on cosmic-ray's engine.

cosmic-ray (a maintained mutation tool) supplies the mutation operators and the code that
applies one mutation to a module's source (``cosmic_ray.mutating.mutate_code``). This driver
adds what the project needs around it:

* it mutates a scratch copy of the working tree (never the checkout), so an interrupted run
  leaves nothing behind and the numba kernels stay compiled (their cache is warmed by one
  unmutated baseline run per copy);
* each module runs only its own test files (``MODULES`` below), with ``pytest -x``, one fresh
  interpreter per mutant; a mutant is *killed* if the tests fail or time out;
* ``--sample N --seed S`` draws N mutation *sites* (source positions) per module with a seeded
  ``numpy`` Generator and one of the mutants of each site; ``--sample 0`` runs every mutant of
  every site;
* mutants listed in ``tools/mutation_equivalents.tsv`` (reviewed, one-line reason each) are
  left out of the score; the score is ``killed / (killed + survived)`` of the others.

Usage (from the repository root, with the shared venv's python)::

    python tools/mutation.py                           # all modules, 40 sites each, seed 0
    python tools/mutation.py --module memory/dmarm.py --sample 0   # every mutant of one module
    python tools/mutation.py --survivors               # also print each surviving mutant

Results stream to ``out/mutation/<module>.jsonl`` (one line per mutant) as they come.
"""

from __future__ import annotations

import argparse
import difflib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import parso.python.tree
from cosmic_ray.ast import ast_nodes, get_ast
from cosmic_ray.mutating import mutate_code
from cosmic_ray.operators.operator import Example, Operator
from cosmic_ray.plugins import get_operator, operator_names

ROOT = Path(__file__).resolve().parents[1]
EQUIVALENTS = ROOT / "tools" / "mutation_equivalents.tsv"

#: core module (under dmarm_gym/) -> the test files that exercise it
MODULES: dict[str, tuple[str, ...]] = {
    "memory/soarin.py": ("tests/test_memory_core.py", "tests/test_memory_soarin_core.py", "tests/test_memory_soarin_rules.py",
                         "tests/test_memory_soarin.py", "tests/test_mut2_memory_soarin.py",
                         "tests/test_memory_bounded.py", "tests/test_memory_gwr.py"),
    "memory/dmarm.py": ("tests/test_memory_core.py", "tests/test_memory_dmarm_core.py", "tests/test_memory_dmarm_steps.py",
                        "tests/test_memory_dmarm.py",
                        *(f"tests/test_memory_bounded.py::{t}" for t in (
                            "test_replay_budget_bounds_sequences_and_starts_from_recent_neurons",
                            "test_replay_does_not_count_as_firing", "test_unbounded_defaults_keep_every_neuron",
                            "test_bounded_memory_continues_identically_after_save_load",
                            "test_gamma_gwr_defaults_stay_unbounded")),
                        "tests/test_memory_io.py", "tests/test_memory_localize.py", "tests/test_memory_readout.py",
                        "tests/test_memory_readout_screen.py", "tests/test_memory_gwr.py",
                        "tests/test_mut2_memory_dmarm.py"),
    "memory/io.py": ("tests/test_memory_core.py", "tests/test_memory_io_core.py", "tests/test_memory_io_edges.py",
                     "tests/test_memory_io.py",
                     "tests/test_memory_hostile.py", "tests/test_mut_memory_io.py", "tests/test_mut2_memory_io.py"),
    "memory/localize.py": ("tests/test_memory_localize_core.py", "tests/test_memory_localize.py",
                           "tests/test_mut_memory_localize.py", "tests/test_mut2_memory_localize.py"),
    "world/laser.py": ("tests/test_world_laser_core.py", "tests/test_world_laser_edges.py", "tests/test_world_laser.py"),
    # test_env_core.py's slow end-to-end tests (fresh interpreter, env checkers, full traverses)
    # are left out: a surviving mutant would cost minutes each
    "envs/office.py": ("tests/test_env_scripted.py", "tests/test_mut_envs_office.py", "tests/test_mut2_envs_office.py", "tests/test_env_office_core.py", "tests/test_env_configure.py",
                       *(f"tests/test_env_core.py::{t}" for t in (
                           "test_bad_actions_and_step_before_reset", "test_observation_layout_and_bounds",
                           "test_ablation_zeroes_map_entries_only", "test_reward_terms",
                           "test_step_determinism_with_frozen_memory",
                           "test_impact_speed_blames_the_robot_only_when_it_drives_into_someone")),
                       "tests/test_env_step.py::test_is_success_is_set_at_episode_end_only",
                       "tests/test_env_viewer.py::test_render_fps_is_the_control_rate_on_class_and_instance",
                       "tests/test_env_viewer.py::test_human_view_is_throttled_to_the_control_rate"),
    # test_training_loop.py imports stable-baselines3/torch and trains: its evaluation tests
    # are end-to-end versions of test_training_stats.py's
    "training/evaluate.py": ("tests/test_training_stats.py",),
    "navigation/planner.py": ("tests/test_navigation_planner_core.py", "tests/test_navigation_planner.py",
                              "tests/test_mut_navigation.py", "tests/test_mut2_nav_planner.py"),
    "navigation/follow.py": ("tests/test_navigation_follow_core.py", "tests/test_navigation_follow.py",
                             "tests/test_mut_navigation.py", "tests/test_mut2_nav_follow.py"),
    # navigate_to on a scripted point robot and a hand-made map; test_navigation_navigate.py
    # learns a map in the simulator first (minutes per mutant here): left out
    "navigation/navigate.py": ("tests/test_mut2_nav_navigate.py",
                               "tests/test_navigation_goal.py::test_label_evidence_is_the_strict_majority_of_a_nodes_own_votes"),
    "envs/design.py": ("tests/test_mut2_envs_small.py",),
    "envs/video.py": ("tests/test_mut2_envs_small.py",),
    "envs/__init__.py": ("tests/test_mut2_envs_small.py",),
    "envs/registration.py": ("tests/test_mut2_envs_small.py", "tests/test_env_core.py::test_registration_is_idempotent"),
    "navigation/metrics.py": ("tests/test_navigation_metrics_core.py", "tests/test_navigation_metrics.py",
                              "tests/test_mut_navigation.py", "tests/test_mut2_nav_metrics.py"),
    "memory/calibrate.py": ("tests/test_memory_calibrate.py", "tests/test_memory_localize.py"),
    "memory/metrics.py": ("tests/test_memory_metrics_core.py", "tests/test_memory_metrics.py",
                          "tests/test_mut2_memory_metrics.py"),
    "world/scan_features.py": ("tests/test_scan_features_core.py", "tests/test_scan_features.py"),
    # the vector env's shared frozen map on hand-built maps (test_vector_env.py's env-level
    # tests drive the simulator first: minutes per mutant); its numba kernels recompile per mutant
    "memory/batched.py": ("tests/test_mut2_memory_batched.py", *(f"tests/test_vector_env.py::{t}" for t in (
        "test_screened_nearest_rows_give_the_exact_argmin_with_ties_and_near_ties",
        "test_batched_weight_readout_gives_the_einsum_argmin_with_ties_and_near_ties"))),
    "memory/streams.py": ("tests/test_memory_metrics.py", "tests/test_mut2_memory_streams.py"),
    # all numba kernels: every mutant recompiles the module's kernels (tests check them against
    # numpy formulas)
    "memory/_kernels.py": ("tests/test_memory_kernels.py", "tests/test_memory_core.py"),
    "envs/config.py": ("tests/test_env_config_core.py", "tests/test_env_config.py"),
    "envs/observation.py": ("tests/test_mut_envs_layout.py", "tests/test_env_office_core.py", "tests/test_mut2_envs_layout.py"),
    "envs/route.py": ("tests/test_mut_envs_layout.py", "tests/test_env_step.py"),
    "envs/labels.py": ("tests/test_env_labels.py", "tests/test_mut2_envs_labels.py"),
    "envs/step.py": ("tests/test_env_config_core.py", "tests/test_env_step.py", "tests/test_env_scripted.py"),
    # the navigation env on scripted scenes with a hand-made map; test_nav_env.py builds a real
    # map first (minutes per mutant on this machine): left out
    "envs/nav.py": ("tests/test_nav_scripted.py", "tests/test_nav_rules.py::test_goal_node_is_the_heart_of_the_label",
                    "tests/test_nav_rules.py::test_goal_node_counts_only_nodes_that_heard_their_label",
                    "tests/test_mut_envs_nav.py", "tests/test_mut2_envs_nav.py"),
    "envs/nav_observation.py": tuple(f"tests/test_nav_scripted.py::{t}" for t in (
        "test_nav_observation_layout_bounds_and_flat_order", "test_flat_observation_and_the_no_map_ablation",
        "test_the_plan_and_the_map_entries_at_reset")),
    "envs/rules.py": ("tests/test_nav_rules_core.py", "tests/test_nav_rules.py", "tests/test_mut_envs_rules.py",
                      *(f"tests/test_nav_scripted.py::{t}" for t in (
                          "test_the_plan_and_the_map_entries_at_reset", "test_contacts_at_fault_and_busy_places_cost_more",
                          "test_speeding_in_a_slow_place_becomes_a_violation_past_the_tolerance",
                          "test_entering_a_no_go_place_is_a_violation_unless_it_is_the_goal",
                          "test_a_learned_no_go_place_is_planned_round_when_the_map_can",
                          "test_a_map_whose_rules_were_all_named_needs_no_new_tour",
                          "test_a_map_without_rules_hears_them_on_one_frozen_tour"))),
    # the PPO comparison trains: left out (minutes per surviving mutant)
    "envs/vector.py": ("tests/test_vector_env_core.py", *(f"tests/test_vector_env.py::{t}" for t in (
        "test_frozen_shared_map_matches_single_envs", "test_learning_robots_have_own_maps_and_match_single_envs",
        "test_make_vec_returns_the_native_env_with_same_step_autoreset", "test_shared_map_is_held_once",
        "test_sb3_adapter_gives_dummy_vec_env_episodes"))),
}

_ARITH = ("Add", "Sub", "Mul", "Div", "FloorDiv", "Mod", "Pow")
_CMP = ("Eq", "NotEq", "Lt", "LtE", "Gt", "GtE")


def _wanted(name: str) -> bool:
    """The cosmic-ray operators used: operator swaps among arithmetic operators (no bit or
    shift operators: on floats they only raise TypeError), comparison flips, ``is``/``is not``,
    sign and ``not`` removal, boolean and keyword swaps, constants +-1, empty loops, exception
    handler types."""
    op = name.split("/", 1)[1]
    if op.startswith("ReplaceBinaryOperator_"):
        a, b = op.split("_")[1:]
        return a in _ARITH and b in _ARITH
    if op.startswith("ReplaceComparisonOperator_"):
        a, b = op.split("_")[1:]
        return (a in _CMP and b in _CMP) or {a, b} == {"Is", "IsNot"}
    return op in {
        "ReplaceUnaryOperator_USub_UAdd", "ReplaceUnaryOperator_Delete_USub",
        "ReplaceUnaryOperator_Delete_Not", "AddNot", "ReplaceTrueWithFalse",
        "ReplaceFalseWithTrue", "ReplaceAndWithOr", "ReplaceOrWithAnd",
        "ReplaceBreakWithContinue", "ReplaceContinueWithBreak", "ExceptionReplacer",
        "NumberReplacer", "ZeroIterationForLoop",
    }


class RemoveRaise(Operator):
    """Replace a ``raise`` statement by ``pass`` (a removed validation check)."""

    def mutation_positions(self, node):  # noqa: D102 - cosmic-ray's Operator interface
        if isinstance(node, parso.python.tree.PythonNode) and node.type == "raise_stmt" \
                and len(node.children) > 1:
            yield (node.start_pos, node.end_pos)
        elif isinstance(node, parso.python.tree.KeywordStatement) and node.type == "raise_stmt" \
                and len(node.children) > 1:
            yield (node.start_pos, node.end_pos)

    def mutate(self, node, index):  # noqa: D102
        return parso.python.tree.Keyword("pass", node.start_pos, prefix=node.get_first_leaf().prefix)

    @classmethod
    def examples(cls):  # noqa: D102
        return (Example("if x:\n    raise ValueError('x')\n", "if x:\n    pass\n"),)


def operators() -> dict[str, Operator]:
    """Name -> operator instance of every operator used."""
    ops = {n: get_operator(n)() for n in operator_names() if _wanted(n)}
    ops["dmarm/RemoveRaise"] = RemoveRaise()
    return ops


@dataclass
class Mutant:
    module: str
    operator: str
    occurrence: int
    line: int          # 1-based line of the mutated code
    col: int           # column of the mutation from the line's first non-blank character
    before: str        # the original line, stripped


    def apply(self, source: str) -> tuple[str | None, str]:
        """The mutated module (None if the mutation changes nothing) and its changed line(s)."""
        try:
            code = mutate_code(source, operators()[self.operator], self.occurrence)
        except (AttributeError, IndexError, TypeError, ValueError):
            # cosmic-ray's ExceptionReplacer fails on dotted names (``except zipfile.BadZipFile``)
            return None, ""
        if code is None or code == source:
            return None, ""
        new = code.splitlines()
        changed = [ln for tag, _, _, j1, j2 in
                   difflib.SequenceMatcher(a=source.splitlines(), b=new, autojunk=False).get_opcodes()
                   if tag != "equal" for ln in new[j1:j2]]
        return code, " / ".join(s.strip() for s in changed) or "(removed)"


def _skip_lines(source: str) -> set[int]:
    """Lines marked ``# pragma: no mutate``."""
    return {i + 1 for i, text in enumerate(source.splitlines()) if "pragma: no mutate" in text}


def enumerate_mutants(module: str, source: str) -> list[list[Mutant]]:
    """Every mutant of ``module``, grouped by site (source position and operator family)."""
    lines = source.splitlines()
    skip = _skip_lines(source)
    tree = get_ast(source)
    nodes = list(ast_nodes(tree))
    sites: dict[tuple, list[Mutant]] = {}
    for name, op in operators().items():
        positions = [p for node in nodes for p in op.mutation_positions(node)]
        for occ, (start, _end) in enumerate(positions):
            if start[0] in skip:
                continue
            text = lines[start[0] - 1]
            indent = len(text) - len(text.lstrip())
            m = Mutant(module, name, occ, start[0], start[1] - indent, text.strip())
            sites.setdefault((start, name.split("_")[0]), []).append(m)
    return [sites[k] for k in sorted(sites, key=lambda k: (k[0], k[1]))]


def load_equivalents(path: Path = EQUIVALENTS) -> dict[tuple[str, str, str, str], str]:
    """Reviewed equivalent mutants: (module, operator, original line, mutated line) -> reason."""
    out: dict[tuple[str, str, str, str], str] = {}
    if not path.exists():
        return out
    for n, raw in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if not raw.strip() or raw.startswith("#"):
            continue
        parts = raw.split("\t")
        if len(parts) != 5 or not parts[4].strip():
            raise ValueError(f"{path}:{n}: expected module, operator, original line, mutated line, "
                             "reason (tab-separated)")
        module, op, before, after, reason = parts
        out[(module, op, before.strip(), after.strip())] = reason.strip()
    return out


def _repeat_index(source: str, line: int) -> int:
    """1-based count of the lines up to ``line`` whose stripped text equals that line's."""
    lines = source.splitlines()
    text = lines[line - 1].strip()
    return sum(1 for t in lines[:line] if t.strip() == text)


def equivalent_reason(equivalents: dict, module: str, operator: str, before: str, after: str,
                      repeat: int | None = None) -> str | None:
    """The reviewed reason if this mutant is listed as equivalent, else None.

    An entry whose original line ends in ``  #k`` matches only the k-th line of the module with
    that text (for a line that appears several times, equivalent at one place only)."""
    if repeat is not None:
        reason = equivalents.get((module, operator, f"{before}  #{repeat}", after))
        if reason is not None:
            return reason
    return equivalents.get((module, operator, before, after))


def sample_sites(sites: list[list[Mutant]], n: int, rng: np.random.Generator) -> list[Mutant]:
    """``n`` sites drawn without replacement and one mutant of each (all mutants if ``n == 0``)."""
    if n <= 0:
        return [m for site in sites for m in site]
    pick = rng.choice(len(sites), size=min(n, len(sites)), replace=False)
    return [sites[i][int(rng.integers(len(sites[i])))] for i in sorted(pick)]


def _copy_tree(dst: Path) -> None:
    ignore = shutil.ignore_patterns(".git", "__pycache__", "out", "runs", ".venv", "mutants",
                                    "*.egg-info", ".pytest_cache", ".ruff_cache")
    for name in ("dmarm_gym", "tests", "docs"):   # docs: tests check code against them
        shutil.copytree(ROOT / name, dst / name, ignore=ignore)
    for name in ("pyproject.toml", "conftest.py"):
        if (ROOT / name).exists():
            shutil.copy2(ROOT / name, dst / name)


_HEAVY = ("numpy", "numba", "scipy.stats", "networkx", "gymnasium", "gymnasium.spaces", "pymunk",
          "pygame", "skfuzzy", "matplotlib.pyplot", "hypothesis", "pytest", "parso")


def _preload() -> None:
    """Import the heavy third-party packages once, so forked test runs start warm.

    Nothing of ``dmarm_gym`` is imported here: each forked child imports it from the scratch
    copy, i.e. with the mutated module.
    """
    import importlib

    os.environ.setdefault("MPLBACKEND", "Agg")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    for name in _HEAVY:
        try:
            importlib.import_module(name)
        except ImportError:
            pass
    try:   # initialise numba's compiler here, not in every child (~2.5 s per mutant under load)
        from numba import njit

        njit(lambda v: v + 1.0)(1.0)
    except ImportError:
        pass
    assert not any(m == "dmarm_gym" or m.startswith("dmarm_gym.") for m in sys.modules)


def _pytest_args(tests: list[str]) -> list[str]:
    return ["-x", "-q", "-p", "no:cacheprovider", "--no-header", "-o", "addopts=", *tests]


def _child_env(work: Path, bytecode: bool) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(work), SDL_VIDEODRIVER="dummy", MPLBACKEND="Agg")
    if not bytecode:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _run_forked(work: Path, tests: list[str], timeout: float | None, bytecode: bool) -> tuple[str, float]:
    """One pytest run in a child forked from this (warm) process."""
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:  # child: never returns
        rc = 70
        try:
            os.environ.clear()
            os.environ.update(_child_env(work, bytecode))
            sys.dont_write_bytecode = not bytecode
            os.chdir(work)
            sys.path.insert(0, str(work))
            fd = os.open(os.devnull, os.O_WRONLY)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            import pytest

            rc = int(pytest.main(_pytest_args(tests)))
        finally:
            os._exit(rc)
    deadline = None if timeout is None else t0 + timeout
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if deadline is not None and time.perf_counter() > deadline:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
            return "timeout", time.perf_counter() - t0
        time.sleep(0.02)
    dt = time.perf_counter() - t0
    rc = os.waitstatus_to_exitcode(status)
    return ("survived" if rc == 0 else "killed"), dt


def _run_subprocess(work: Path, tests: list[str], timeout: float | None, bytecode: bool) -> tuple[str, float]:
    """One pytest run in a fresh interpreter (``--no-fork``)."""
    t0 = time.perf_counter()
    try:
        r = subprocess.run([sys.executable, "-m", "pytest", *_pytest_args(tests)], cwd=work,
                           env=_child_env(work, bytecode), capture_output=True, text=True,
                           timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0
    # any failure counts as caught: test failures (1), errors at collection/import (2-4),
    # crashes (signals), no test collected (5)
    return ("survived" if r.returncode == 0 else "killed"), time.perf_counter() - t0


_RUNNER = {"fork": _run_forked, "subprocess": _run_subprocess}


def run_module(module: str, sample: int, seed: int, out_dir: Path, survivors: bool,
               equivalents: dict, runner: str = "fork", only: set | None = None) -> dict[str, object]:
    """Mutate one module; return its summary row (results streamed to ``out_dir``)."""
    src_path = ROOT / "dmarm_gym" / module
    if not src_path.exists():
        print(f"{module}: not in this tree, skipped", flush=True)
        return {"module": module, "skipped": True}
    tests = [t for t in MODULES[module] if (ROOT / t.split("::")[0]).exists()]
    source = src_path.read_text(encoding="utf-8")
    sites = enumerate_mutants(module, source)
    rng = np.random.default_rng([seed, sum(module.encode())])
    chosen = sample_sites(sites, sample, rng)
    if only is not None:   # --rerun: the mutants recorded as survivors, whatever the sample
        chosen = [m for site in sites for m in site if (m.operator, m.occurrence, m.before) in only]
    out_dir.mkdir(parents=True, exist_ok=True)
    log = out_dir / (module.replace("/", "__").removesuffix(".py") + ".jsonl")
    counts = {"killed": 0, "survived": 0, "timeout": 0, "equivalent": 0, "equivalent_killed": 0}
    with tempfile.TemporaryDirectory(prefix="dmarm-mutation-") as tmp:
        work = Path(tmp)
        _copy_tree(work)
        target = work / "dmarm_gym" / module
        run = _RUNNER[runner]
        outcome, base_t = run(work, tests, None, True)   # also warms the numba caches
        if outcome != "survived":
            r = subprocess.run([sys.executable, "-m", "pytest", *_pytest_args(tests)], cwd=work,
                               env=_child_env(work, True), capture_output=True, text=True)
            raise RuntimeError(f"{module}: the unmutated tests fail ({' '.join(tests)}):\n"
                               + "\n".join((r.stdout + r.stderr).splitlines()[-30:]))
        _, base_t = run(work, tests, None, True)
        timeout = 3.0 * base_t + 10.0
        for pyc in (target.parent / "__pycache__").glob(target.stem + ".*.pyc"):
            pyc.unlink()
        print(f"{module}: {sum(len(s) for s in sites)} mutants at {len(sites)} sites, running "
              f"{len(chosen)} (tests {base_t:.1f} s: {' '.join(tests)})", flush=True)
        with log.open("w", encoding="utf-8") as f:
            for i, m in enumerate(chosen, 1):
                code, after = m.apply(source)
                if code is None:
                    print(f"  {module}:{m.line} {m.operator}: no mutant (nothing changes, or cosmic-ray "
                          "cannot apply it): skipped", flush=True)
                    continue
                target.write_text(code, encoding="utf-8")
                try:
                    outcome, dt = run(work, tests, timeout, False)
                    if outcome == "timeout":
                        # on a loaded machine a run can exceed the limit without looping: a
                        # timeout counts only if it also happens with three times the limit
                        outcome, dt2 = run(work, tests, 3.0 * timeout, False)
                        dt += dt2
                finally:
                    target.write_text(source, encoding="utf-8")
                # identified by its code, not its line number: edits elsewhere keep entries valid
                dup = _repeat_index(source, m.line)
                reason = equivalent_reason(equivalents, module, m.operator, m.before, after, dup)
                if reason is not None:
                    counts["equivalent" if outcome == "survived" else "equivalent_killed"] += 1
                else:
                    counts[outcome] += 1
                rec = {"module": module, "operator": m.operator, "occurrence": m.occurrence,
                       "line": m.line, "col": m.col, "before": m.before, "after": after,
                       "repeat": dup, "outcome": outcome, "equivalent": reason, "seconds": round(dt, 2)}
                f.write(json.dumps(rec) + "\n")
                f.flush()
                if survivors and outcome == "survived" and reason is None:
                    print(f"  SURVIVED {module}:{m.line} {m.operator}\n    - {m.before}\n    + {after}",
                          flush=True)
                if i % 10 == 0:
                    print(f"  {module}: {i}/{len(chosen)}", flush=True)
    caught = counts["killed"] + counts["timeout"]
    scored = caught + counts["survived"]
    return {"module": module, "sites": len(sites), "mutants": sum(len(s) for s in sites),
            "run": len(chosen), **counts, "score": caught / scored if scored else float("nan")}


def score_interval(caught: int, scored: int, level: float = 0.95) -> tuple[float, float]:
    """Clopper-Pearson (exact binomial) interval of the kill rate ``caught / scored``."""
    from scipy.stats import beta

    if scored <= 0:
        return float("nan"), float("nan")
    a = (1.0 - level) / 2.0
    lo = 0.0 if caught == 0 else float(beta.ppf(a, caught, scored - caught + 1))
    hi = 1.0 if caught == scored else float(beta.ppf(1.0 - a, caught + 1, scored - caught))
    return lo, hi


def format_table(rows: list[dict]) -> str:
    """Per-module table (Markdown), with the score's 95 % Clopper-Pearson interval."""
    head = ("| module | sites | mutants run | killed | timeout | survived | equivalent | score | 95 % interval |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    lines = [head]
    for r in rows:
        if r.get("skipped"):
            lines.append(f"| {r['module']} | - | - | - | - | - | - | not present | - |")
            continue
        eq = str(r["equivalent"]) + (f" (+{r['equivalent_killed']} killed)" if r["equivalent_killed"] else "")
        caught = r["killed"] + r["timeout"]
        lo, hi = score_interval(caught, caught + r["survived"])
        lines.append(f"| {r['module']} | {r['sites']} | {r['run']} | {r['killed']} | {r['timeout']} | "
                     f"{r['survived']} | {eq} | {100 * r['score']:.0f} % | {100 * lo:.0f}-{100 * hi:.0f} % |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command line entry point."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--module", action="append", choices=sorted(MODULES),
                   help="module under dmarm_gym/ (repeatable; default: all core modules)")
    p.add_argument("--sample", type=int, default=40,
                   help="mutation sites drawn per module (0 = every mutant; default 40)")
    p.add_argument("--seed", type=int, default=0, help="seed of the site sample (default 0)")
    p.add_argument("--out", default=str(ROOT / "out" / "mutation"), help="JSONL output directory")
    p.add_argument("--survivors", action="store_true", help="print every surviving mutant")
    p.add_argument("--list", action="store_true", help="only count the mutants per module")
    p.add_argument("--rerun", metavar="JSONL", nargs="+",
                   help="run again only the surviving (and timed-out) mutants recorded in these result files")
    p.add_argument("--score", metavar="JSONL", nargs="+",
                   help="print the table of earlier result files against the current equivalents file")
    p.add_argument("--stub", metavar="JSONL", nargs="+",
                   help="print equivalents-file lines (reason to fill in) for the survivors in result files")
    p.add_argument("--no-fork", action="store_true",
                   help="run each mutant's tests in a fresh interpreter (slower; default: fork a warm one)")
    args = p.parse_args(argv)
    if args.sample < 0:
        p.error("--sample must be >= 0")
    modules = args.module or list(MODULES)
    if args.score:
        eq = load_equivalents()
        table: dict[str, dict] = {}
        for name in args.score:
            for raw in Path(name).read_text(encoding="utf-8").splitlines():
                r = json.loads(raw)
                row = table.setdefault(r["module"], {"module": r["module"], "sites": "-", "run": 0, "killed": 0,
                                                     "timeout": 0, "survived": 0, "equivalent": 0,
                                                     "equivalent_killed": 0})
                row["run"] += 1
                repeat = r.get("repeat")
                if repeat is None:   # records from before the "repeat" field: from the current source
                    src = (ROOT / "dmarm_gym" / r["module"]).read_text(encoding="utf-8").splitlines()
                    if 0 < r["line"] <= len(src) and src[r["line"] - 1].strip() == r["before"]:
                        repeat = _repeat_index("\n".join(src), r["line"])
                if equivalent_reason(eq, r["module"], r["operator"], r["before"], r["after"], repeat):
                    row["equivalent" if r["outcome"] == "survived" else "equivalent_killed"] += 1
                else:
                    row[r["outcome"]] += 1
        for row in table.values():
            scored = row["killed"] + row["timeout"] + row["survived"]
            row["score"] = (row["killed"] + row["timeout"]) / scored if scored else float("nan")
        print(format_table(list(table.values())))
        return 0
    if args.stub:
        for name in args.stub:
            for raw in Path(name).read_text(encoding="utf-8").splitlines():
                r = json.loads(raw)
                if r["outcome"] == "survived" and not r["equivalent"]:
                    print("\t".join([r["module"], r["operator"], r["before"], r["after"], "REASON"]))
        return 0
    if args.list:
        for module in modules:
            path = ROOT / "dmarm_gym" / module
            if path.exists():
                sites = enumerate_mutants(module, path.read_text(encoding="utf-8"))
                print(f"{module}: {sum(len(s) for s in sites)} mutants at {len(sites)} sites")
        return 0
    equivalents = load_equivalents()
    runner = "subprocess" if args.no_fork or not hasattr(os, "fork") else "fork"
    if runner == "fork":
        _preload()
    only: dict[str, set] | None = None
    if args.rerun:
        only = {}
        for name in args.rerun:
            for raw in Path(name).read_text(encoding="utf-8").splitlines():
                r = json.loads(raw)
                if r["outcome"] in ("survived", "timeout"):
                    only.setdefault(r["module"], set()).add((r["operator"], r["occurrence"], r["before"]))
        modules = [m for m in modules if m in only]
    rows = [run_module(m, args.sample, args.seed, Path(args.out), args.survivors, equivalents, runner,
                       None if only is None else only[m])
            for m in modules]
    print()
    if args.rerun:
        print("survivors of " + " ".join(args.rerun) + " run again")
    else:
        print(f"sample {args.sample or 'all'} sites per module, seed {args.seed}")
    print(format_table(rows))
    (Path(args.out) / "summary.json").write_text(json.dumps(
        {"sample": args.sample, "seed": args.seed, "rows": rows}, indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
