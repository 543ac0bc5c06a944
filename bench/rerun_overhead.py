"""Cost of Rerun logging: the same run with logging on ("save") versus off, in one process.

By default each repeat is one ``tracksim run`` of a shipped scenario through
:func:`tracksim.execution.runner.run_scenario`
(``scenarios/sand-straight-2m.toml``: the MuJoCo plant, one run of ``--controller``; rerun_mode "save" vs "off";
CSV/JSON writing in both) — what a user times. ``--kinematic-run`` times instead the worst case: one single short
run of the Table 3 reproduction on the kinematic ICR plant, the cheapest plant, so that the fixed cost of a log
session (≈ 14 ms) is largest relative to the run: open a :class:`tracksim.output.recording.RerunLog`, log the scene, run
the closed loop, log the run, close the log (flush + .rrd footer). On and off repeats are interleaved so
machine-load drifts hit both alike; one untimed warm-up of each comes first (imports, caches: the timed repeats are
the steady state of a process that has logged before, so the once-per-process conversion of the blueprint, ≈ 2 ms,
is not in them). The ratio is median(on) / median(off); acceptance: ≤ 1.2. Also reported: the median of the ratios
of each on repeat to the off repeat next to it, less sensitive to other load on a shared machine.

Run: ``.venv/bin/python bench/rerun_overhead.py [--json FILE] [--repeats 7] [--scenario FILE --max-time-s 20]
[--kinematic-run --controller hbz --condition combined]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path as FsPath

from tracksim.output.files import write_json
from tracksim.output.provenance import provenance
from tracksim.output.recording import RerunLog
from tracksim.studies.reproduce import (
    CONDITIONS,
    CONTROLLERS,
    DEFAULT_RECONSTRUCTION,
    FIGURE3_PATHS,
    RECONSTRUCTIONS,
    run_cell,
)


def one_repeat(mode: str, controller: str, condition: str, out_dir: FsPath) -> dict[str, float]:
    """Time one lifecycle; returns total, closed-loop and logging times [s] and the .rrd size [B]."""
    reconstruction = RECONSTRUCTIONS[DEFAULT_RECONSTRUCTION]
    path = FIGURE3_PATHS[reconstruction.path]()
    t0 = time.perf_counter()
    with RerunLog(mode, out_dir, recording_name=f"overhead {controller}/{condition}") as log:  # type: ignore[arg-type]
        log.log_scene(path)
        t_run0 = time.perf_counter()
        result = run_cell(controller, condition, reconstruction, runs=1, path=path)[0]
        t_run1 = time.perf_counter()
        log.log_run(result)
    t1 = time.perf_counter()
    rrd = out_dir / "recording.rrd"
    return {"total_s": t1 - t0, "run_s": t_run1 - t_run0, "log_s": (t1 - t0) - (t_run1 - t_run0),
            "samples": float(len(result.trajectory)), "sim_time_s": float(result.trajectory["time_s"][-1]),
            "rrd_bytes": float(rrd.stat().st_size) if rrd.exists() else 0.0}


def one_scenario_repeat(mode: str, scenario_file: FsPath, controller: str, max_time_s: float | None,
                        out_dir: FsPath) -> dict[str, float]:
    """Time one run of a scenario through the CLI's runner (CSV, meta and summary writing included)."""
    from tracksim.execution.runner import RunSpec, run_scenario
    from tracksim.output.sinks import standard_sinks
    from tracksim.scenario import load_scenario

    scenario = load_scenario(scenario_file)
    t0 = time.perf_counter()
    results = run_scenario(RunSpec(scenario, out_dir, outputs=standard_sinks(mode, plots=False),
                                   controllers=(controller,), runs=1, max_time_s=max_time_s, progress=False))
    t1 = time.perf_counter()
    rrd = out_dir / "recording.rrd"
    traj = results[0].trajectory
    return {"total_s": t1 - t0, "run_s": float("nan"), "log_s": float("nan"), "samples": float(len(traj)),
            "sim_time_s": float(traj["time_s"][-1]) if len(traj) else 0.0,
            "rrd_bytes": float(rrd.stat().st_size) if rrd.exists() else 0.0}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=FsPath, help="write {ratio, t_on_s, t_off_s, ...} to this file")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--controller", choices=CONTROLLERS, default="hbz")
    parser.add_argument("--condition", choices=CONDITIONS, default="combined")
    parser.add_argument("--scenario", type=FsPath, default=FsPath(__file__).resolve().parents[1] / "scenarios"
                        / "sand-straight-2m.toml", help="the scenario timed through tracksim.execution.runner")
    parser.add_argument("--kinematic-run", action="store_true",
                        help="time one short kinematic Table 3 run instead (the worst case)")
    parser.add_argument("--max-time-s", type=float, default=None, help="cap on the scenario's simulated time [s]")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    if args.kinematic_run:
        args.scenario = None

    def repeat(mode: str, out_dir: FsPath) -> dict[str, float]:
        if args.scenario is not None:
            return one_scenario_repeat(mode, args.scenario, args.controller, args.max_time_s, out_dir)
        return one_repeat(mode, args.controller, args.condition, out_dir)

    samples: dict[str, list[dict[str, float]]] = {"save": [], "off": []}
    with tempfile.TemporaryDirectory(prefix="tracksim-rerun-overhead-") as tmp:
        for mode in ("save", "off"):  # warm-up, untimed
            repeat(mode, FsPath(tmp) / f"warmup-{mode}")
        for k in range(args.repeats):
            order = ("save", "off") if k % 2 == 0 else ("off", "save")
            for mode in order:
                samples[mode].append(repeat(mode, FsPath(tmp) / f"{mode}{k}"))

    def median(mode: str, key: str) -> float:
        return statistics.median(s[key] for s in samples[mode])

    t_on, t_off = median("save", "total_s"), median("off", "total_s")
    # Each on repeat next to its off partner of the same k: load changes on a shared machine cancel in the ratio.
    paired = [on["total_s"] / off["total_s"] for on, off in zip(samples["save"], samples["off"], strict=True)]
    report = {
        "ratio": t_on / t_off,
        "ratio_paired_median": statistics.median(paired),
        "t_on_s": t_on,
        "t_off_s": t_off,
        "t_log_s": median("save", "log_s"),
        "t_on_all_s": [s["total_s"] for s in samples["save"]],
        "t_off_all_s": [s["total_s"] for s in samples["off"]],
        "rrd_bytes": median("save", "rrd_bytes"),
        "samples_per_run": median("save", "samples"),
        "sim_time_s": median("save", "sim_time_s"),
        "controller": args.controller,
        "repeats": args.repeats,
    }
    if args.scenario is None:
        report.update(condition=args.condition, reconstruction=DEFAULT_RECONSTRUCTION, plant="kinematic")
    else:
        report.update(scenario=str(args.scenario), max_time_s=args.max_time_s)
    what = f"{args.scenario}" if args.scenario is not None else f"{args.condition}"
    print(f"{args.controller}/{what}: {report['samples_per_run']:.0f} samples, "
          f"{report['sim_time_s']:.1f} s simulated, .rrd {report['rrd_bytes'] / 1e6:.2f} MB")
    print(f"logging on  : median {t_on:.3f} s  ({', '.join(f'{t:.3f}' for t in report['t_on_all_s'])})")
    print(f"logging off : median {t_off:.3f} s  ({', '.join(f'{t:.3f}' for t in report['t_off_all_s'])})")
    if args.scenario is None:
        print(f"logging part: median {report['t_log_s'] * 1e3:.1f} ms")
    print(f"ratio on/off: {report['ratio']:.3f}  (acceptance <= 1.2: {'ok' if report['ratio'] <= 1.2 else 'FAIL'}); "
          f"median of paired ratios {report['ratio_paired_median']:.3f}")
    if args.json is not None:
        write_json(args.json, report | {"provenance": provenance()})
    return 0 if report["ratio"] <= 1.2 else 1


if __name__ == "__main__":
    sys.exit(main())
