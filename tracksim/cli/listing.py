"""``tracksim list``: the shipped scenarios, one line each (name, plant, k, controllers, description)."""

from __future__ import annotations

import argparse

from tracksim.cli.common import EXIT_FAILED, EXIT_OK, err

HELP = "list the shipped scenarios"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--path", action="store_true",
                        help="print each scenario's file instead of its description (to copy and edit)")


def main(args: argparse.Namespace) -> int:
    from tracksim.scenario import SCENARIOS_DIR, ScenarioError, read_scenario_header, shipped_scenarios

    files = shipped_scenarios()
    if not files:
        err(f"tracksim list: no scenarios in {SCENARIOS_DIR}")
        return EXIT_FAILED
    width = max(len(f.stem) for f in files)
    for file in files:
        if args.path:
            print(f"{file.stem:<{width}}  {file}")
            continue
        try:
            head = read_scenario_header(file)
        except ScenarioError as exc:
            print(f"{file.stem:<{width}}  (invalid: {exc})")
            continue
        ctrl = ",".join(head["controllers"])
        description = " ".join(str(head["description"]).split())  # a multi-line TOML string stays on one line
        print(f"{file.stem:<{width}}  {head['plant']!s:<9}  k={head['runs']!s:<2}  {ctrl:<15}  {description}")
    return EXIT_OK
