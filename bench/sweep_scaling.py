"""Parallel speed-up of ``tracksim sweep``: one sweep of MuJoCo runs with 1 worker and with 2, in one process.

The sweep: ``scenarios/sand-straight-2m.toml`` (the MuJoCo vehicle on uneven dry sand, three controllers) over two
initial offsets × ``--seeds`` seeds (default 2: 3 × 2 × 2 = 12 runs), each run capped at ``--max-time`` simulated
seconds (default 30 s: the 30 m course at about 1 m/s). The study sweeps' runs are 20–50 s of simulated time
(`scenarios/sweeps/`: 30–35 m courses at 0.7 and 1.4 m/s), so 30 s is a typical run, not a short one. Each repeat
runs the whole sweep into a fresh directory with 1 worker (in this process, as ``--workers 1`` does) and with 2
(the process pool, its start-up included), in alternating order, each from a cold start (the per-process caches of
courses, terrains and compiled models emptied first); the speed-up is the median over repeats of
wall(1 worker) / wall(2 workers) from adjacent measurements. The result tables of every repeat are compared and
must be identical (same cell, same seed → same numbers on any worker count).

Wall time is what a parallel speed-up is about: on a shared machine the figure is only as good as the idle cores it
got. The load average before and after is printed beside it, and, as a figure other users' load does not change,
the CPU time each way (this process plus its workers): ``cpu_bound_speedup`` = 2 × CPU(1 worker) / CPU(2 workers)
is the speed-up two idle cores would give if the runs split evenly (what the pool costs in extra CPU: its start-up,
pickling, the parent's bookkeeping). ``worker_start_s`` is the wall time for a pool of 2 workers to start and import
what a run needs, per start method (``fork`` from this process, which has imported it, against a ``forkserver``
with and without the preloaded imports: what a pool would cost per sweep without the fork). Re-run on an idle machine
for the wall figure of record.

The limit: what two workers can give on this machine at all. Adjacent to each pair of sweep measurements, the
same compiled vehicle model is stepped by bare ``mj_step`` (no Python layer, nothing shared) for ``--ceiling-steps``
steps in one forked process, then in two at once; ``host_ceiling_speedup`` = 2 × wall(one) / wall(both) is the
speed-up of perfectly parallel MuJoCo work on these cores (2.0 on two idle physical cores; less where the
virtual CPUs slow each other down), and ``efficiency_vs_host`` = the sweep's speed-up / that ceiling. Usage:
``python bench/sweep_scaling.py [--seeds N] [--max-time S] [--repeats R] [--ceiling-steps N] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import mujoco  # noqa: E402

from tracksim.execution.runner import build_plant, clear_caches, initial_pose, scenario_world  # noqa: E402
from tracksim.execution.sweep import load_sweep, run_sweep  # noqa: E402
from tracksim.execution.sweep_results import results_columns, results_rows  # noqa: E402
from tracksim.output.provenance import provenance
from tracksim.scenario.load import load_scenario  # noqa: E402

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
    parser.add_argument("--max-time", type=float, default=30.0)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--ceiling-steps", type=int, default=40000,
                        help="mj_step calls per process in the host-ceiling measurement (default 40000)")
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    load_before = os.getloadavg()
    walls: dict[int, list[float]] = {1: [], 2: []}
    cpus: dict[int, list[float]] = {1: [], 2: []}
    tables = []
    ceilings: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        sweep = load_sweep(sweep_file(Path(tmp), args.seeds, args.max_time))
        n_runs = len(sweep.cells) * len(sweep.controllers) * sweep.seeds
        for repeat in range(args.repeats):
            ceilings.append(host_ceiling_speedup(args.ceiling_steps))
            print(f"repeat {repeat}: host ceiling (bare mj_step, 2 processes): {ceilings[-1]:.2f}×", flush=True)
            for workers in ((1, 2) if repeat % 2 == 0 else (2, 1)):
                out = Path(tmp) / f"r{repeat}-w{workers}"
                clear_caches()
                cpu_start = _cpu_s()
                start = time.perf_counter()
                records = run_sweep(sweep, out, workers=workers, progress=False)
                walls[workers].append(time.perf_counter() - start)
                cpus[workers].append(_cpu_s() - cpu_start)
                tables.append(table(sweep, records))
                print(f"repeat {repeat}: {workers} worker(s): {walls[workers][-1]:.1f} s wall, "
                      f"{cpus[workers][-1]:.1f} s CPU for {n_runs} runs (load {os.getloadavg()[0]:.1f})", flush=True)
    identical = all(t == tables[0] for t in tables)
    start_up = worker_start_s()
    print("pool of 2 workers started and imports done: " + ", ".join(f"{k} {v:.2f} s" for k, v in start_up.items()))
    ratios = [w1 / w2 for w1, w2 in zip(walls[1], walls[2], strict=True)]
    cpu_bound = [2.0 * c1 / c2 for c1, c2 in zip(cpus[1], cpus[2], strict=True)]
    result = {
        "runs": n_runs, "max_time_s": args.max_time, "wall_1_worker_s": walls[1], "wall_2_workers_s": walls[2],
        "cpu_1_worker_s": cpus[1], "cpu_2_workers_s": cpus[2],
        "speedup_2_workers": statistics.median(ratios), "speedups": ratios,
        "cpu_bound_speedup": statistics.median(cpu_bound), "tables_identical": identical,
        "host_ceiling_speedup": statistics.median(ceilings), "host_ceiling_speedups": ceilings,
        "efficiency_vs_host": statistics.median(ratios) / statistics.median(ceilings),
        "worker_start_s": start_up,
        "loadavg_before": load_before, "loadavg_after": os.getloadavg(), "cpus": os.cpu_count(),
    }
    print(f"speed-up with 2 workers: {result['speedup_2_workers']:.2f}× wall (median of "
          f"{[round(r, 3) for r in ratios]}), {result['cpu_bound_speedup']:.2f}× from CPU time; host ceiling "
          f"{result['host_ceiling_speedup']:.2f}× (median of {[round(c, 3) for c in ceilings]}), so "
          f"{result['efficiency_vs_host']:.0%} of it; "
          f"tables identical: {identical}; load average before {load_before[0]:.1f}, after "
          f"{result['loadavg_after'][0]:.1f} on {os.cpu_count()} CPUs")
    if args.json:
        Path(args.json).write_text(json.dumps(result | {"provenance": provenance()}, indent=2) + "\n")


_barrier = None  # the ceiling's start line, inherited by the forked processes


def _bare_steps(n_steps: int) -> tuple[float, float]:
    """Step the sweep's compiled vehicle model ``n_steps`` times by bare ``mj_step`` once every process is ready;
    returns (start, end) on the system-wide monotonic clock [s]."""
    scenario = load_scenario(REPO / "scenarios" / "sand-straight-2m.toml")
    world = scenario_world(scenario, scenario.seed)
    plant = build_plant(scenario, world, scenario.seed)
    plant.reset(initial_pose(scenario, world.course, scenario.seed))
    plant.terrain_layer.set_belt_speeds(1.0, 1.0)
    _barrier.wait()  # type: ignore[attr-defined]
    start = time.perf_counter()
    mujoco.mj_step(plant.model, plant.data, nstep=n_steps)
    return start, time.perf_counter()


def host_ceiling_speedup(n_steps: int) -> float:
    """2 × wall(one process) / wall(two at once) of the same bare ``mj_step`` work: this machine's parallel limit."""
    import multiprocessing

    global _barrier
    context = multiprocessing.get_context("fork")
    walls = {}
    for processes in (1, 2):
        _barrier = context.Barrier(processes)
        with context.Pool(processes) as pool:
            spans = pool.map(_bare_steps, [n_steps] * processes)
        walls[processes] = max(end for _, end in spans) - min(start for start, _ in spans)
    return 2.0 * walls[1] / walls[2]


def _import_run_modules(_: int) -> int:
    import tracksim.core.sim  # noqa: F401
    import tracksim.execution.sweep  # noqa: F401
    import tracksim.physics.mujoco_plant  # noqa: F401

    return os.getpid()


def worker_start_s() -> dict[str, float]:
    """Wall time [s] of starting 2 workers that import the run modules, per start method."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from tracksim.execution.pool import PRELOAD

    times = {}
    for label, method, preload in (("fork", "fork", False), ("forkserver+preload", "forkserver", True),
                                   ("forkserver", "forkserver", False)):
        context = multiprocessing.get_context(method)
        context.set_forkserver_preload(list(PRELOAD) if preload else [])
        start = time.perf_counter()
        with ProcessPoolExecutor(2, mp_context=context) as pool:
            list(pool.map(_import_run_modules, range(2)))
        times[label] = time.perf_counter() - start
        if method == "forkserver":  # a fresh server for the next variant
            from multiprocessing import forkserver
            forkserver._forkserver._stop()  # type: ignore[attr-defined]
    return times


def _cpu_s() -> float:
    """CPU time [s] of this process and of its finished child processes (the pool's workers, once shut down)."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


if __name__ == "__main__":
    main()
