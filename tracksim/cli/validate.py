"""``tracksim validate``: the physics validation suite of the MuJoCo plant (pass/fail per test, JSON, report)."""

from __future__ import annotations

import argparse

from tracksim.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    UsageError,
    check_json_target,
    vehicle_option,
    write_json_file,
)

HELP = "physics validation suite of the 3D plant against theory and literature"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--material", action="append", metavar="NAME",
                        help="run on this material only (repeatable; default: every material)")
    parser.add_argument("--test", action="append", metavar="NAME", help="run this test only (repeatable)")
    parser.add_argument("--vehicle", metavar="FILE", help="a vehicle parameter file to test (default: THEMIS)")
    parser.add_argument("--json", metavar="FILE", help="write the results as JSON")
    parser.add_argument("--report", metavar="DIR", help="write a Markdown report with figures into DIR")


def main(args: argparse.Namespace) -> int:
    from tracksim.physics.materials import MATERIALS
    from tracksim.studies import validate

    prog = "tracksim validate"
    check_json_target(args.json, prog)
    for name in args.material or ():
        if name not in MATERIALS:
            raise UsageError(f"{prog}: --material: {name!r} is unknown; choose one of {', '.join(MATERIALS)}")
    for name in args.test or ():
        if name not in validate.TESTS:
            raise UsageError(f"{prog}: --test: {name!r} is unknown; choose one of {', '.join(validate.TESTS)}")
    vehicle = vehicle_option(args.vehicle)
    rows = validate.run_suite(args.material, args.test, vehicle=vehicle)
    for row in rows:
        print(validate.format_line(row))
    passed = all(r.passed for r in rows)
    print(f"{sum(r.passed for r in rows)} of {len(rows)} tests pass")
    if args.json:
        write_json_file(args.json, validate.to_json(rows))
        print(f"json: {args.json}")
    if args.report:
        print(f"report: {validate.write_report(rows, args.report)}")
    return EXIT_OK if passed else EXIT_FAILED
