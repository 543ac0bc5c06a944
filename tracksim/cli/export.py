"""``tracksim export rosbag RUN_DIR``: a run directory's runs as rosbag2 bags (``tracksim.execution.bags``)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from tracksim.cli.common import EXIT_OK, UsageError

HELP = "export a run directory: rosbag2 bags (one per run) for ros2 bag, Foxglove, PlotJuggler"


def add_bag_arguments(parser: argparse.ArgumentParser, prefix: str = "") -> None:
    """The export's options (``prefix`` = ``"rosbag-"`` where they sit beside other options, as in tracksim run)."""
    from tracksim.output.rosbag import DISTROS, STORAGES

    parser.add_argument(f"--{prefix}distro", choices=list(DISTROS), default="jazzy",
                        help="message definitions written (default jazzy)")
    parser.add_argument(f"--{prefix}storage", choices=list(STORAGES), default="mcap",
                        help="storage plug-in (default mcap; sqlite3 for older tools)")
    parser.add_argument(f"--{prefix}remap", nargs="+", default=[], metavar="FROM:=TO",
                        help="rename topics or frames, ROS-style (/cmd_vel:=/cmd_vel_nav odom:=world)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("format", choices=["rosbag"], help="what to export to")
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a directory written by tracksim run")
    parser.add_argument("--out", metavar="DIR", help="where the bags go (default RUN_DIR/rosbag)")
    add_bag_arguments(parser)


def bag_names(remaps: list[str], prog: str):  # noqa: ANN201 - a BagNames
    from tracksim.output.rosbag import BagNames

    mapping = {}
    for pair in remaps:
        old, sep, new = pair.partition(":=")
        if not sep or not old or not new:
            raise UsageError(f"{prog}: --remap: {pair!r} is not FROM:=TO")
        mapping[old] = new
    try:
        return BagNames().remapped(mapping)
    except ValueError as exc:
        raise UsageError(f"{prog}: --remap: {exc}") from None


def export(run_dir: str, out: str | None, distro: str, storage: str, remaps: list[str], prog: str,
           scenario: object = None, results: Sequence[object] = ()) -> list:
    """Export with one-line errors; returns the bag directories."""
    from tracksim.execution.bags import ExportError, export_run_dir

    names = bag_names(remaps, prog)
    try:
        return export_run_dir(run_dir, out_dir=out, names=names, distro=distro, storage=storage, scenario=scenario,
                              results=results)
    except ExportError as exc:
        raise UsageError(f"{prog}: {exc}") from None


def main(args: argparse.Namespace) -> int:
    bags = export(args.run_dir, args.out, args.distro, args.storage, args.remap, "tracksim export rosbag")
    for bag in bags:
        print(f"rosbag:  {bag}")
    return EXIT_OK
