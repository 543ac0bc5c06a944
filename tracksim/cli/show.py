"""``tracksim show NAME``: a shipped scenario file's text, to copy and edit (``tracksim show rough > my.toml``)."""

from __future__ import annotations

import argparse

from tracksim.cli.common import EXIT_OK, shipped_scenario_file

HELP = "print a shipped scenario file (redirect it to a file to make your own)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", metavar="NAME", help="a scenario name of `tracksim list`")
    parser.add_argument("--path", action="store_true", help="print where the file is instead of its text")


def main(args: argparse.Namespace) -> int:
    file = shipped_scenario_file(args.name, "tracksim show")
    if args.path:
        print(file)
    else:
        print(file.read_text(encoding="utf-8"), end="")
    return EXIT_OK
