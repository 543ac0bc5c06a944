"""``tracksim sweep FILE.toml``: a base scenario over a grid of dotted-key values × controllers × seeds.

Runs what is missing in ``--out`` (a restart after a kill runs only the runs without a record), on every core or on
Ray, then writes the results table, the per-cell summary, the paired comparisons and the plots
(``tracksim.execution.sweep``, ``tracksim.execution.sweep_results``). Exit 0 when every run finished, 1 when
any did not (listed, and in the table's ``status``/``reason``), 2 for bad input, 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path as FsPath

from tracksim.cli.common import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, UsageError, err, workers_option

HELP = "run a sweep file: a scenario over dotted-key axes × controllers × seeds, on all cores or Ray"
#: Failed runs listed on the terminal; the rest are in the results table.
_LISTED_FAILURES = 20


def add_arguments(sweep: argparse.ArgumentParser) -> None:
    from tracksim.execution.pool import BACKENDS

    sweep.add_argument("file", metavar="FILE.toml",
                       help="sweep file, e.g. scenarios/sweeps/roughness.toml, or a shipped one's name (roughness)")
    sweep.add_argument("--workers", type=workers_option, metavar="N",
                       help="processes (local) or CPUs (local Ray); default: every core of this machine")
    sweep.add_argument("--threads", type=workers_option, default=1, metavar="T",
                       help="runs each local process runs at once on threads (default 1; same results)")
    sweep.add_argument("--backend", choices=BACKENDS, default="local", help="local process pool (default) or ray")
    sweep.add_argument("--address", metavar="ADDR", help="address of an existing Ray cluster (with --backend ray)")
    sweep.add_argument("--out", metavar="DIR",
                       help="output directory (default runs/sweep-<file>-<YYYYmmdd-HHMMSS>); give the same DIR "
                            "again to finish an interrupted sweep")
    sweep.add_argument("--report-only", action="store_true",
                       help="run nothing: write the table, summary and plots of the runs already in --out")


def main(args: argparse.Namespace) -> int:
    from tracksim.execution.pool import BackendError, default_workers
    from tracksim.execution.sweep import SweepOutputError, load_sweep, records_from_other_commits, run_sweep
    from tracksim.execution.sweep_results import write_results

    if args.address and args.backend != "ray":
        raise UsageError("tracksim sweep: --address needs --backend ray")
    if args.report_only and not args.out:
        raise UsageError("tracksim sweep: --report-only needs --out DIR (the sweep's output directory)")
    if args.out == "":
        raise UsageError("tracksim sweep: --out: '' is not a directory name")
    sweep = load_sweep(args.file)  # every cell validated: a bad key or value exits 2 before anything runs
    out = FsPath(args.out) if args.out else FsPath("runs") / f"sweep-{sweep.file.stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    if out.exists() and not out.is_dir():
        raise UsageError(f"tracksim sweep: --out: {str(out)!r} exists and is not a directory")
    if args.report_only and not (out / "sweep.json").is_file():
        raise UsageError(f"tracksim sweep: --report-only: {str(out)!r} holds no sweep (no sweep.json)")
    workers = args.workers or default_workers()
    total = len(sweep.cells) * len(sweep.controllers) * sweep.seeds
    err(f"tracksim: sweep {sweep.file.name}: {len(sweep.cells)} cell(s) × {len(sweep.controllers)} controller(s) × "
        f"{sweep.seeds} seed(s) = {total} run(s), {args.backend} backend, {workers} worker(s) → {out}")
    try:
        records = run_sweep(sweep, out, workers=workers, threads=args.threads, backend=args.backend,
                            address=args.address, run_missing=not args.report_only)
    except SweepOutputError as exc:
        raise UsageError(f"tracksim sweep: --out: {exc}") from None
    except BackendError as exc:
        raise UsageError(f"tracksim sweep: --backend {args.backend}: {exc}") from None
    except KeyboardInterrupt:
        err(f"tracksim: interrupted; the finished runs are in {out / 'runs'}; run the same command again to "
            f"finish the sweep")
        return EXIT_INTERRUPTED
    written = write_results(out, sweep, records)
    failed = [r for r in records if r["status"] != "finished"]
    missing = total - len(records)
    print(f"runs:    {len(records)} ({len(records) - len(failed)} finished, {len(failed)} not)"
          + (f"; {missing} not run yet (--report-only)" if missing else ""))
    other = records_from_other_commits(records)
    if other:
        err(f"tracksim: warning: {other} of the {len(records)} runs were computed at another or an unknown commit "
            f"than this checkout's (the git key of their records)")
    for r in failed[:_LISTED_FAILURES]:
        print(f"  {r['cell']} {r['controller']} seed {r['seed']}: {r['status']}: {r['reason']}")
    if len(failed) > _LISTED_FAILURES:
        print(f"  … and {len(failed) - _LISTED_FAILURES} more (status column of results.csv)")
    print(f"table:   {out / 'results.parquet'}, {out / 'results.csv'}")
    print(f"summary: {out / 'summary.csv'}" + (f", {out / 'comparison.csv'}" if written["comparison"] else ""))
    if written["plots"]:
        print("plots:   " + ", ".join(str(p) for p in written["plots"]))
    print(f"results: {out}")
    return EXIT_FAILED if failed or missing else EXIT_OK
