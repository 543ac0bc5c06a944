"""``tracksim compare SCENARIO BAG...``: your k trials (rosbag2 logs) against N replications of the scenario.

Each bag is read as ``tracksim metrics`` reads it (``--pose-topic``, the scenario's path, or the bags' logged path
with ``--path-from-bag`` and ``--path-topic``); the trials' y_e/θ_e mRMS/mSTD (eq. 72 over the k bags) are judged
per controller of the scenario against N replications of it with k runs each (``tracksim.studies.compare``): PIT,
inside the 5–95 % band, CRPS. Writes ``compare.csv``, ``replications.csv``, ``compare.json``, ``compare.png``.
Exit code 0 when every trial value lies inside its band, 1 when one does not.
"""

from __future__ import annotations

import argparse

from tracksim.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    UsageError,
    err,
    option_type,
    progress_callback,
    scenario_argument,
    schema_option,
    seed_option,
)
from tracksim.cli.metrics import add_log_arguments, parse_window

HELP = "judge your trials (rosbag2 logs) against N replications of a scenario: percentile, band, CRPS"
_count = option_type(int, lambda value: None if 2 <= value <= 10_000 else "in [2, 10000]")
_jobs = option_type(int, lambda value: None if 1 <= value <= 1024 else "in [1, 1024]")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario's name or a scenario file (TOML)")
    parser.add_argument("bags", nargs="+", metavar="BAG", help="the trials: rosbag2 directories or .mcap files")
    parser.add_argument("--replications", type=_count, required=True, metavar="N",
                        help="replications of the scenario (19 or more for a meaningful 5-95 %% band)")
    parser.add_argument("--out", metavar="DIR", help="output directory (default compare/<scenario>-<time>)")
    parser.add_argument("--path-from-bag", action="store_true",
                        help="take the path (--path-topic) and each run's start from the bags")
    parser.add_argument("--controllers", nargs="+", metavar="NAME",
                        help="the scenario's controllers to judge the trials against (default: all)")
    parser.add_argument("--seed", type=seed_option, default=0, metavar="S", help="root seed (default 0)")
    parser.add_argument("--jobs", type=_jobs, default=None, metavar="J", help="processes (default: all cores)")
    parser.add_argument("--metrics-from", choices=["navigation", "truth"], default="navigation",
                        help="simulated errors of the navigation solution, as a log has them (default), or of the "
                             "true pose")
    parser.add_argument("--max-time", type=schema_option(float, "Stop", "timeout_s"), default=None,
                        metavar="SECONDS", help="cap on each simulated run's time [s] (smoke tests)")
    add_log_arguments(parser, path_file=False)


def main(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from tracksim.output.bag_log import BagError, read_log
    from tracksim.scenario import load_scenario, with_overrides
    from tracksim.studies import compare

    prog = "tracksim compare"
    scenario = load_scenario(scenario_argument(args.scenario, prog))
    if args.path_from_bag and not args.path_topic:
        raise UsageError(f"{prog}: --path-from-bag needs --path-topic (the bags' nav_msgs/Path topic)")
    from tracksim.execution.runner import select_controllers

    names = [s.name for s in select_controllers(scenario, args.controllers)]
    try:
        starts = None
        if args.path_from_bag:
            first = read_log(args.bags[0], args.pose_topic, path_topic=args.path_topic, distro=args.distro,
                             max_gap_s=args.max_gap)
            points = first.course.points_xy
            scenario = with_overrides(scenario, {"path": {"shape": "waypoints", "smooth": False,
                                                          "points": [[float(x), float(y)] for x, y in points]}},
                                      source=f"{args.bags[0]} ({args.path_topic})")
        course = scenario.build_course()
        logs = [read_log(bag, args.pose_topic, course=course, distro=args.distro, max_gap_s=args.max_gap)
                for bag in args.bags]
        if args.path_from_bag:
            starts = [(float(log.poses.x_m[0]), float(log.poses.y_m[0]), float(log.poses.yaw_rad[0]))
                      for log in logs]
    except BagError as exc:
        raise UsageError(f"{prog}: {exc}") from None
    if args.window:  # the scenario's [metrics] with these keys set: for the trials and the replications alike
        parse_window(args.window, None, prog)  # one-line errors for bad keys and values
        scenario = with_overrides(scenario, {f"metrics.{pair.partition('=')[0]}": float(pair.partition("=")[2])
                                             for pair in args.window}, source=f"{prog} --window")
    window = scenario.metrics
    trial_metrics = compare.metrics_of([log.trajectory for log in logs], course, window)
    out = Path(args.out) if args.out else Path("compare") / f"{scenario.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    if out.exists() and not out.is_dir():
        raise UsageError(f"{prog}: --out: {str(out)!r} exists and is not a directory")
    from tracksim.core.scores import MIN_REPLICATIONS_FOR_BAND

    if args.replications < MIN_REPLICATIONS_FOR_BAND:
        err(f"{prog}: note: with N = {args.replications} < {MIN_REPLICATIONS_FOR_BAND} replications the 5-95 % band "
            f"is the range of a handful of values and says little")
    k = len(logs)
    document = compare.run_compare(scenario, dict.fromkeys(names, trial_metrics), k, args.replications, out,
                                   root_seed=args.seed, jobs=args.jobs, metrics_from=args.metrics_from,
                                   max_time_s=args.max_time, starts=starts, progress=progress_callback(),
                                   what=f"your {k} trial(s)")
    print()
    print(f"{scenario.name}: {k} trial(s) against {args.replications} replication(s) of {k} run(s) per controller")
    print(compare.format_cells(document["cells"]))
    print(f"results: {out / 'compare.csv'}, {out / 'replications.csv'}, {out / 'compare.json'}, "
          f"{out / 'compare.png'}")
    meta = document["meta"]
    if meta["runs_finished"] < meta["runs_total"]:
        err(f"{prog}: {meta['runs_total'] - meta['runs_finished']} of {meta['runs_total']} simulated run(s) did not "
            f"finish (their metrics cover what they drove)")
    outside = [c for c in document["cells"] if c["inside"] is not True]
    if outside:
        err(f"{prog}: {len(outside)} of {len(document['cells'])} trial value(s) outside the simulated 5-95 % band "
            f"(or without one)")
        return EXIT_FAILED
    return EXIT_OK
