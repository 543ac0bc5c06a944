"""``tracksim reproduce table3``: the paper's Table 3 beside tracksim's."""

from __future__ import annotations

import argparse
import sys

from tracksim.cli.common import (
    EXIT_OK,
    UsageError,
    check_json_target,
    progress_callback,
    runs_option,
    seed_option,
    write_json_file,
)

HELP = "reproduce the paper's simulation results"


def add_arguments(rep: argparse.ArgumentParser) -> None:
    rep.add_argument("what", choices=["table3"], help="what to reproduce")
    rep.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    rep.add_argument("--noise", action="store_true", help="measurement noise of Table 8 (σ 0.01 m, 1°), seeded")
    rep.add_argument("--runs", type=runs_option, default=5, metavar="K", help="runs per cell (default 5)")
    rep.add_argument("--seed", type=seed_option, default=0, metavar="S", help="root seed (default 0)")
    rep.add_argument("--reconstruction", metavar="NAME|all",
                     help="which reconstruction of the unknowns (default: the chosen one); 'all' compares them")


def main(args: argparse.Namespace) -> int:
    from tracksim.studies import reproduce

    check_json_target(args.json, "tracksim reproduce")
    name = args.reconstruction
    if name is not None and name != "all" and name not in reproduce.RECONSTRUCTIONS:
        raise UsageError(f"tracksim reproduce: --reconstruction: {name!r} is unknown; choose one of "
                         f"{', '.join(reproduce.RECONSTRUCTIONS)} or all")
    progress = progress_callback()
    if name == "all":
        text = reproduce.compare_reconstructions(noise=args.noise, runs=args.runs, seed=args.seed, progress=progress)
        if progress:
            print("\r\x1b[K", end="", file=sys.stderr)
        print(text)
        if args.json:
            per = {n: reproduce.table3(n, noise=args.noise, runs=args.runs, seed=args.seed).to_json_dict()
                   for n in reproduce.RECONSTRUCTIONS}
            write_json_file(args.json, per)
            print(f"json: {args.json}")
        return EXIT_OK
    result = reproduce.table3(name or reproduce.DEFAULT_RECONSTRUCTION, noise=args.noise, runs=args.runs,
                              seed=args.seed, progress=progress)
    if progress:
        print("\r\x1b[K", end="", file=sys.stderr)
    print(result.format_table())
    if args.json:
        write_json_file(args.json, result.to_json_dict())
        print(f"json: {args.json}")
    return EXIT_OK
