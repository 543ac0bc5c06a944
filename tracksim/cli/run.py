"""``tracksim run SCENARIO``: every controller of a scenario file × k runs.

Prints the summary table (mRMS/mSTD of y_e and θ_e, paper eq. 72; max |y_e|; time to finish), the reason of
every run that did not finish, then where the results, the ``.rrd`` and the plots are. Exit code 0 when every run
finished, 1 when any run diverged, timed out or raised (the lines above the paths say which and why).
"""

from __future__ import annotations

import argparse
import shutil
import socket
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, cast

from tracksim.cli.common import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    UsageError,
    err,
    parse_overrides,
    runs_option,
    scenario_argument,
    schema_option,
    seed_option,
    workers_option,
)

if TYPE_CHECKING:
    from tracksim.output.recording import RerunMode
    from tracksim.output.sinks import OutputSink

HELP = "run a scenario file: its controllers × k runs"
RERUN_MODES = ("save", "spawn", "connect", "off")
#: Where ``--rerun connect`` streams without a URL (the Rerun viewer's default gRPC proxy).
DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"


def add_arguments(run: argparse.ArgumentParser) -> None:
    run.add_argument("scenario", metavar="SCENARIO",
                     help="a shipped scenario's name (see tracksim list) or a scenario file (TOML)")
    run.add_argument("--controllers", nargs="+", metavar="NAME",
                     help="the scenario's controllers to run (space or comma separated); a module:Class or an "
                          "installed plug-in's name that the file lacks is added with no keyword arguments")
    run.add_argument("--runs", type=runs_option, metavar="K", help="number of runs per controller")
    run.add_argument("--seed", type=seed_option, metavar="S", help="root seed")
    run.add_argument("--out", metavar="DIR", help="output directory (default runs/<scenario>-<YYYYmmdd-HHMMSS>)")
    run.add_argument("--rerun", nargs="+", metavar="MODE", default=["save"],
                     help="save (default: DIR/recording.rrd) | spawn | connect [URL] | off")
    run.add_argument("--max-time", type=schema_option(float, "Stop", "timeout_s"), metavar="SECONDS",
                     help="cap the simulated time of each run [s] (quick looks)")
    run.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    run.add_argument("--overwrite", action="store_true",
                     help="clear a non-empty --out directory first (without it, a non-empty one is refused)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                     help="override a scenario key by its dotted name, e.g. terrain.amplitude_m=0.1 (repeatable; "
                          "the value is read as TOML, else as a string)")
    run.add_argument("--workers", type=workers_option, default=1, metavar="N",
                     help="processes to run the runs in (default 1: in this process); same results for any N")
    run.add_argument("--output", action="append", default=[], metavar="NAME",
                     help="also write this output (repeatable; tracksim.output.sinks.OUTPUT_SINKS: csv, rerun, "
                          "plots and any added there)")
    run.add_argument("--threads", type=workers_option, default=1, metavar="T",
                     help="runs each process runs at once on threads (default 1); same results for any T")
    run.add_argument("--rosbag", action="store_true",
                     help="also write each run as a rosbag2 bag (DIR/rosbag/; options: tracksim export rosbag)")
    run.add_argument("--contacts", action="store_true",
                     help="record the pad contact forces of a mujoco plant as arrows (<run>/contacts, 10 Hz)")


def _parse_rerun(values: Sequence[str]) -> tuple[RerunMode, str | None]:
    given, rest = values[0], list(values[1:])
    if given not in RERUN_MODES:
        raise UsageError(f"tracksim run: --rerun: {given!r} must be one of {', '.join(RERUN_MODES)}")
    mode = cast("RerunMode", given)
    if mode == "connect":
        if len(rest) > 1:
            raise UsageError(f"tracksim run: --rerun connect takes at most one URL, got {' '.join(rest)}")
        return mode, rest[0] if rest else None
    if rest:
        raise UsageError(f"tracksim run: --rerun {mode} takes no argument, got {' '.join(rest)}")
    return mode, None


def _split_names(values: Sequence[str] | None) -> list[str] | None:
    if not values:
        return None
    names = [n.strip() for v in values for n in v.split(",") if n.strip()]
    if not names:
        raise UsageError("tracksim run: --controllers: no controller named")
    return names


def main(args: argparse.Namespace) -> int:
    from tracksim.execution.runner import RunSpec, run_scenario, select_controllers, summary_rows
    from tracksim.output.files import format_summary_table
    from tracksim.scenario import load_scenario, with_controllers, with_overrides

    rerun_mode, rerun_url = _parse_rerun(args.rerun)
    names = _split_names(args.controllers)
    scenario = load_scenario(scenario_argument(args.scenario, "tracksim run"))
    if names:  # before --set, so that --set can change a controller that --controllers adds
        scenario, names = with_controllers(scenario, names, source=f"{scenario.file} (--controllers)")
    if args.overrides:
        scenario = with_overrides(scenario, parse_overrides(args.overrides, "tracksim run"),
                                  source=f"{scenario.file} (--set)")
    specs = select_controllers(scenario, names)  # raises ScenarioError before anything is written
    if args.out == "":
        raise UsageError("tracksim run: --out: '' is not a directory name")
    out_dir = FsPath(args.out) if args.out else FsPath("runs") / f"{scenario.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    if rerun_mode == "connect":
        _check_viewer(rerun_url)
    _make_out_dir(out_dir, args.overwrite)
    err(f"tracksim: {scenario.name}: {len(specs)} controller(s) × {args.runs or scenario.runs} run(s) → {out_dir}")
    try:
        spec = RunSpec(scenario, out_dir, outputs=_outputs(rerun_mode, rerun_url, args.no_plots, args.output),
                       controllers=tuple(names) if names else None, runs=args.runs, seed=args.seed,
                       max_time_s=args.max_time, workers=args.workers, record_contacts=args.contacts,
                       threads=args.threads)
        results = run_scenario(spec)
    except KeyboardInterrupt:
        err(f"tracksim: interrupted; the finished runs are in {out_dir} ({', '.join(_written(out_dir))})")
        return EXIT_INTERRUPTED
    print(format_summary_table(summary_rows(results, scenario.build_course(), scenario.metrics)))
    bags_failed = args.rosbag and not _export_bags(out_dir, scenario, results)
    unfinished = [r for r in results if r.status != "finished"]
    for r in unfinished:
        print(f"  {r.controller} run {r.run_index}: {r.status}: {r.reason}")
    print(f"summary: {out_dir / 'summary.csv'}")
    rrd = out_dir / "recording.rrd"
    if rerun_mode != "off" and rrd.exists():
        print(f"rerun:   {rrd}  (view with: rerun {rrd})")
    pngs = sorted(out_dir.glob("*.png"))
    if pngs:
        print("plots:   " + ", ".join(str(p) for p in pngs))
    print(f"results: {out_dir}")  # last, so scripts can take the run directory from the final line
    if unfinished:
        counts = Counter(r.status for r in unfinished)
        which = ", ".join(f"{n} {status}" for status, n in sorted(counts.items()))
        err(f"tracksim: {len(unfinished)} of {len(results)} run(s) did not finish ({which}); the reasons are above "
            f"and in {out_dir / 'runs' / 'index.csv'}")
        return EXIT_FAILED
    return EXIT_FAILED if bags_failed else EXIT_OK


def _export_bags(out_dir: FsPath, scenario: object, results: Sequence[object]) -> bool:
    """Export the run directory's runs as bags (after the runs, whose files are kept whatever happens here)."""
    from tracksim.cli.export import export

    try:
        bags = export(str(out_dir), None, "jazzy", "mcap", [], "tracksim run --rosbag", scenario=scenario,
                      results=results)
    except UsageError as exc:
        err(f"{exc}; the runs' CSV and summary are kept")
        return False
    print(f"rosbag:  {out_dir / 'rosbag'} ({len(bags)} bag(s))")
    return True


def _outputs(rerun_mode: RerunMode, rerun_url: str | None, no_plots: bool,
             extra: Sequence[str]) -> tuple[OutputSink, ...]:
    """The sinks of ``--rerun``, ``--no-plots`` and ``--output``: the CSV tables always, the recording unless
    ``--rerun off``, the plots unless ``--no-plots``, then each extra sink by its name."""
    from tracksim.output.sinks import OUTPUT_SINKS, standard_sinks

    sinks = list(standard_sinks(rerun_mode, rerun_url, plots=not no_plots))
    chosen = {type(sink) for sink in sinks}
    for name in extra:
        if name not in OUTPUT_SINKS:
            raise UsageError(f"tracksim run: --output: {name!r} must be one of {', '.join(OUTPUT_SINKS)}")
        if OUTPUT_SINKS[name] not in chosen:
            sinks.append(OUTPUT_SINKS[name]())
            chosen.add(OUTPUT_SINKS[name])
    return tuple(sinks)


def _written(out_dir: FsPath) -> list[str]:
    """The result files that exist in ``out_dir`` (what an interrupted run left)."""
    names = [name for name in ("summary.csv", "recording.rrd") if (out_dir / name).exists()]
    return names + sorted(p.name for p in out_dir.glob("*.png"))


def _check_viewer(url: str | None) -> None:
    """Fail fast, in one line, when no Rerun viewer listens at ``url`` (the SDK would retry for many seconds)."""
    from urllib.parse import urlsplit

    target = url or DEFAULT_VIEWER_URL
    parts = urlsplit(target.replace("rerun+", "", 1))
    host, port = parts.hostname or "127.0.0.1", parts.port or 9876
    try:
        with socket.create_connection((host, port), timeout=2.0):
            pass
    except OSError as exc:
        raise UsageError(f"tracksim run: --rerun connect: no Rerun viewer at {target} ({exc.strerror or exc}); "
                         f"start one with `rerun`, or use --rerun save") from None


def _make_out_dir(out_dir: FsPath, overwrite: bool) -> None:
    """Create the run directory up front, so a bad ``--out`` is a one-line usage error, not a traceback later; a
    non-empty one is refused (old and new run files would mix) unless ``overwrite``, which clears it."""
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"tracksim run: --out: {str(out_dir)!r} exists and is not a directory")
    if out_dir.is_dir() and any(out_dir.iterdir()):
        if not overwrite:
            raise UsageError(f"tracksim run: --out: {str(out_dir)!r} is not empty; choose another directory or add "
                             f"--overwrite to clear it")
        for entry in out_dir.iterdir():
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"tracksim run: --out: {str(out_dir)!r}: cannot create it ({exc.strerror or exc})") from None
