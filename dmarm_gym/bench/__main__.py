"""Command line of the benchmark suites: ``python -m dmarm_gym.bench memory [--json] [--quick]``."""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import sys

from dmarm_gym.bench import LONG_SUITES, SUITES


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m dmarm_gym.bench",
        description="Run dmarm-gym benchmarks and print a table (or JSON with --json).",
    )
    parser.add_argument("suite", choices=(*SUITES, *LONG_SUITES, "all"), help="which benchmark to run")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    soak = parser.add_argument_group("soak only")
    soak.add_argument("--steps", type=int, default=None, help="control steps (soak; default 100000)")
    soak.add_argument("--chunks", type=int, default=20, help="chunks the soak is reported in")
    soak.add_argument("--frozen", action="store_true", help="soak a frozen map (learn=False)")
    soak.add_argument("--jsonl", default=None, help="append one JSON line per soak chunk to this file")
    soak.add_argument("--seed", type=int, default=0, help="seed of the soak's first reset")
    soak.add_argument("--trim", action="store_true",
                      help="soak: call malloc_trim(0) after each chunk and record the RSS after it")
    args = parser.parse_args(argv)
    if args.suite not in LONG_SUITES and (args.steps is not None or args.frozen or args.jsonl or args.trim):
        parser.error("--steps, --frozen, --jsonl and --trim only apply to the soak suite")
    if args.steps is not None and args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    if args.chunks < 1:
        parser.error(f"--chunks must be >= 1, got {args.chunks}")

    names = SUITES if args.suite == "all" else (args.suite,)
    results: dict[str, dict] = {}
    for name in names:
        module = importlib.import_module(f"dmarm_gym.bench.{name}")
        if name in LONG_SUITES:
            results[name] = module.run(quick=args.quick, steps=args.steps, chunks=args.chunks,
                                       frozen=args.frozen, jsonl=args.jsonl, seed=args.seed, trim=args.trim,
                                       progress=None if args.json else sys.stderr)
        else:
            results[name] = module.run(quick=args.quick)
        if not args.json:
            print(f"## {name}  ({platform.processor() or platform.machine()}, python {platform.python_version()})")
            print(module.table(results[name]))
            print()
    if args.json:
        json.dump(results if len(names) > 1 else results[names[0]], sys.stdout, indent=2)
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
