"""Command line of the benchmark suites: ``python -m dmarm_gym.bench memory [--json] [--quick]``."""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import sys

from dmarm_gym.bench import SUITES


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m dmarm_gym.bench",
        description="Run dmarm-gym benchmarks and print a table (or JSON with --json).",
    )
    parser.add_argument("suite", choices=(*SUITES, "all"), help="which benchmark to run")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    args = parser.parse_args(argv)

    names = SUITES if args.suite == "all" else (args.suite,)
    results: dict[str, dict] = {}
    for name in names:
        module = importlib.import_module(f"dmarm_gym.bench.{name}")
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
