"""``tracksim metrics BAG``: the paper's per-run metrics of a robot's rosbag2 log (any ROS 2 stack's).

Poses from ``--pose-topic`` (nav_msgs/Odometry, geometry_msgs/PoseStamped or PoseWithCovarianceStamped), the path
from ``--path-topic`` (nav_msgs/Path) or ``--path FILE`` (a scenario TOML, whose path and metric window are used as
``tracksim run`` builds them, or a CSV of x_m, y_m points read as a polyline); errors and metrics as ``tracksim
run`` computes them (``tracksim.output.bag_log``). ``--json`` writes ``cross_track_rms_m``, ``heading_rms_rad``,
``max_abs_cross_track_m``, ``duration_s``, ``samples``, ``path_length_m`` (RMS over every pose in the window) and
the ``summary.csv`` keys of eq. 72 over this one run. A bad log is one line and exit code 2; nothing is written.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path as FsPath
from typing import Any

from tracksim.cli.common import EXIT_OK, UsageError, check_json_target, err, option_type

HELP = "metrics of a rosbag2 log (poses against a path), as tracksim run computes them"
#: Keys of the JSON file, in order: the per-run RMS metrics, then eq. 72 over the one run.
JSON_KEYS = ("cross_track_rms_m", "heading_rms_rad", "max_abs_cross_track_m", "duration_s", "samples",
             "path_length_m", "cross_track_mrms_m", "cross_track_mstd_m", "heading_mrms_rad", "heading_mstd_rad")
_WINDOW_KEYS = ("x_min_m", "x_max_m", "s_min_m", "s_max_m")
_positive = option_type(float, lambda value: None if value > 0 and math.isfinite(value) else "a finite number > 0")


def add_log_arguments(parser: argparse.ArgumentParser, *, path_file: bool = True) -> None:
    """The options that say how to read a log (shared with ``tracksim compare``, whose path is the scenario's or,
    with ``--path-from-bag``, the bags': no ``--path FILE`` there, and no path option required)."""
    from tracksim.output.rosbag import DISTROS

    parser.add_argument("--pose-topic", required=True, metavar="TOPIC",
                        help="poses: nav_msgs/Odometry, geometry_msgs/PoseStamped or PoseWithCovarianceStamped")
    source = parser.add_mutually_exclusive_group(required=path_file)
    source.add_argument("--path-topic", metavar="TOPIC", help="the path: a nav_msgs/Path topic (its first message)")
    if path_file:
        source.add_argument("--path", metavar="FILE",
                            help="the path: a scenario file (.toml) or x_m,y_m points (.csv)")
    parser.add_argument("--window", nargs="+", default=[], metavar="KEY=VALUE",
                        help=f"metric window, keys of [metrics]: {', '.join(_WINDOW_KEYS)} (default: the scenario's "
                             f"[metrics] with --path FILE.toml, else the whole path)")
    parser.add_argument("--distro", choices=list(DISTROS), default="jazzy",
                        help="message definitions for a bag that carries none (sqlite3 bags of Humble)")
    parser.add_argument("--max-gap", type=_positive, default=10.0, metavar="SECONDS",
                        help="a longer gap between poses is a time jump and an error (default 10 s)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", metavar="BAG", help="a rosbag2 directory (MCAP or sqlite3) or an .mcap file")
    add_log_arguments(parser)
    parser.add_argument("--json", metavar="FILE", help="write the metrics as JSON")


def parse_window(pairs: list[str], default: Any, prog: str) -> Any:
    """``--window KEY=VALUE ...`` as a :class:`tracksim.core.metrics.MetricWindow` (validated as the scenario's
    [metrics] table), or ``default`` without any."""
    from pydantic import ValidationError

    from tracksim.core.metrics import MetricWindow
    from tracksim.scenario import schema

    if not pairs:
        return default
    values: dict[str, float] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or key not in _WINDOW_KEYS:
            raise UsageError(f"{prog}: --window: {pair!r} is not KEY=VALUE with KEY one of {', '.join(_WINDOW_KEYS)}")
        try:
            values[key] = float(text)
        except ValueError:
            raise UsageError(f"{prog}: --window: {key}: {text!r} is not a number") from None
    try:
        table = schema.Metrics.model_validate(values)
    except ValidationError as exc:
        raise UsageError(f"{prog}: --window: {' '.join(pairs)}: {exc.errors()[0]['msg']}") from None
    return MetricWindow(**table.model_dump())


def path_file_course(file: str, prog: str) -> tuple[Any, Any]:
    """(course, metric window or None) of ``--path FILE``: a scenario's path and [metrics], or a CSV polyline."""
    from tracksim.output.bag_log import course_from_points
    from tracksim.scenario import load_scenario
    from tracksim.scenario.load import _read_waypoint_csv

    path = FsPath(file)
    if path.suffix == ".toml":
        scenario = load_scenario(path)
        return scenario.build_course(), scenario.metrics
    if path.suffix == ".csv":
        points = _read_waypoint_csv(str(path), str(path.resolve()), path.parent)
        return course_from_points(points), None
    raise UsageError(f"{prog}: --path: {file!r} must be a scenario file (.toml) or a CSV of x_m,y_m points (.csv)")


def format_metrics(metrics: dict[str, Any]) -> str:
    lines = []
    for key in JSON_KEYS:
        value = metrics[key]
        lines.append(f"  {key:22s} {value}" if isinstance(value, int) else f"  {key:22s} {value:.6g}")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    from tracksim.output.bag_log import BagError, log_metrics, read_log
    from tracksim.output.files import write_json

    prog = "tracksim metrics"
    check_json_target(args.json, prog)
    course, default_window = path_file_course(args.path, prog) if args.path else (None, None)
    window = parse_window(args.window, default_window, prog)
    try:
        log = read_log(args.bag, args.pose_topic, path_topic=args.path_topic, course=course, distro=args.distro,
                       max_gap_s=args.max_gap)
    except BagError as exc:
        raise UsageError(f"{prog}: {exc}") from None
    metrics = log_metrics(log.trajectory, log.course, window)
    metrics = {key: metrics[key] for key in JSON_KEYS}
    if log.path is not None and log.path.replanned:
        err(f"{prog}: {args.path_topic}: {log.path.messages} messages, {log.path.replanned} of them a different "
            f"(replanned) path; the metrics use the first")
    if metrics["samples"] == 0:
        raise UsageError(f"{prog}: {args.bag}: no pose of {args.pose_topic} lies in the metric window")
    print(f"{args.bag}: {args.pose_topic} ({log.poses.msgtype}, frame {log.poses.frame_id or '?'}) against "
          f"{args.path_topic or args.path}")
    print(format_metrics(metrics))
    if args.json:
        write_json(args.json, metrics)
        print(f"json: {args.json}")
    return EXIT_OK
