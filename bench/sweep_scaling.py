"""Parallel speed-up of ``tracksim sweep``: one sweep of MuJoCo runs with 1 worker and with 2, in one process.

The sweep: ``scenarios/sand-straight-2m.toml`` (the MuJoCo vehicle on uneven dry sand, three controllers) over two
initial offsets × ``--seeds`` seeds (default 2: 3 × 2 × 2 = 12 runs), each run capped at ``--max-time`` simulated
seconds (default 12 s). Each repeat runs the whole sweep into a fresh directory with 1 worker (in this process,
as ``--workers 1`` does) and with 2 (the process pool, its start-up included), in alternating order; the speed-up is
the median over repeats of wall(1 worker) / wall(2 workers) from adjacent measurements. The result tables of every
repeat are compared and must be identical (same cell, same seed → same numbers on any worker count).

Wall time is what a parallel speed-up is about, so unlike the other benches this one cannot use CPU time: on a
shared machine the figure is only as good as the idle cores it got. The load average before and after is printed
beside it; re-run on an idle machine for the figure of record. Usage:
``python bench/sweep_scaling.py [--seeds N] [--max-time S] [--repeats R] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

from tracksim.experiments.sweep import load_sweep, run_sweep  # noqa: E402
from tracksim.experiments.sweep_results import results_columns, results_rows  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def sweep_file(directory: Path, seeds: int, max_time_s: float) -> Path:
    file = directory / "scaling.toml"
    base = REPO / "scenarios" / "sand-straight-2m.toml"
    file.write_text(f'base = "{base}"\nseeds = {seeds}\nmax_time_s = {max_time_s}\n'
                    '[axes]\n"initial.offset_m" = [1.0, 2.0]\n')
    return file


def table(sweep, records) -> list[tuple]:  # noqa: ANN001
    rows = results_rows(sweep, records)
    columns = results_columns(sweep.axes, rows)
    return [tuple(repr(r.get(c)) for c in columns) for r in rows]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--max-time", type=float, default=12.0)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    load_before = os.getloadavg()
    walls: dict[int, list[float]] = {1: [], 2: []}
    tables = []
    with tempfile.TemporaryDirectory() as tmp:
        sweep = load_sweep(sweep_file(Path(tmp), args.seeds, args.max_time))
        n_runs = len(sweep.cells) * len(sweep.controllers) * sweep.seeds
        for repeat in range(args.repeats):
            for workers in ((1, 2) if repeat % 2 == 0 else (2, 1)):
                out = Path(tmp) / f"r{repeat}-w{workers}"
                start = time.perf_counter()
                records = run_sweep(sweep, out, workers=workers, progress=False)
                walls[workers].append(time.perf_counter() - start)
                tables.append(table(sweep, records))
                print(f"repeat {repeat}: {workers} worker(s): {walls[workers][-1]:.1f} s wall for {n_runs} runs",
                      flush=True)
    identical = all(t == tables[0] for t in tables)
    ratios = [w1 / w2 for w1, w2 in zip(walls[1], walls[2], strict=True)]
    result = {
        "runs": n_runs, "max_time_s": args.max_time, "wall_1_worker_s": walls[1], "wall_2_workers_s": walls[2],
        "speedup_2_workers": statistics.median(ratios), "speedups": ratios, "tables_identical": identical,
        "loadavg_before": load_before, "loadavg_after": os.getloadavg(), "cpus": os.cpu_count(),
    }
    print(f"speed-up with 2 workers: {result['speedup_2_workers']:.2f}× (median of {ratios}); "
          f"tables identical: {identical}; load average before {load_before[0]:.1f}, after "
          f"{result['loadavg_after'][0]:.1f} on {os.cpu_count()} CPUs")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
