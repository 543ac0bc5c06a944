"""Your trials against the simulation: is a set of field trials a plausible draw from the simulated scenario?

A user's k trials (rosbag2 logs, ``tracksim.output.bag_log``) give one value of each of the paper's four metrics per
controller: y_e and θ_e mRMS and mSTD, eq. 72 over the k trials (``tracksim.core.metrics.summarize``, in the
scenario's metric window, against the scenario's path). The scenario is *replicated* N times with its own
variability: replication r has the root seed ``SeedSequence(root_seed, spawn_key=(index, r))`` (the scheme of
``tracksim field-check``, whose experiments are indices 0, 1, 2) and runs every selected controller k times in the
world drawn from that seed, exactly as ``tracksim run SCENARIO --seed SEED --runs k`` would. Each replication gives
the same four metrics; the trials' values are then judged against the N simulated ones with
``tracksim.core.scores``: percentile (PIT), inside the 5–95 % band or not, CRPS.

The simulated errors are measured the way the trials' are: by default from the navigation solution the controller
saw (``metrics_from="navigation"``: a field log's poses are its navigation solution, so an error the controller
follows is invisible in both), one sample per new fix, through the same code as a log
(``tracksim.output.bag_log.log_trajectory``); ``"truth"`` uses the true pose.

With ``starts`` (``tracksim compare --path-from-bag``) run i of every replication starts at trial i's first pose
(no jitter: the starts are known), and the path is the trials' logged path.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path as FsPath
from typing import Any

import numpy as np

#: The four metrics of a controller (the names of ``tracksim field-check``'s replications.csv).
METRICS = ("y_e_mrms_m", "y_e_mstd_m", "theta_e_mrms_rad", "theta_e_mstd_rad")
_SUMMARY_KEYS = ("cross_track_mrms_m", "cross_track_mstd_m", "heading_mrms_rad", "heading_mstd_rad")
REPLICATION_COLUMNS = ("replication", "seed", "controller", "runs", "finished", *METRICS)
COMPARE_COLUMNS = ("controller", "metric", "trials", "replications", "median", "p5", "p95", "inside", "pit", "crps",
                   "sharpness", "band_meaningful")


def replication_seed(root_seed: int, index: int, replication: int) -> int:
    """The 32-bit root seed of replication ``replication`` of study ``index`` under ``root_seed``."""
    return int(np.random.SeedSequence(root_seed, spawn_key=(index, replication)).generate_state(1)[0])


def metrics_of(trajectories: Sequence[Any], course: Any, window: Any) -> dict[str, float]:
    """The four metrics (eq. 72) over k trajectories with ``s_m``, ``cross_track_error_m``, ``heading_error_rad``."""
    from tracksim.core.metrics import summarize
    from tracksim.output.bag_log import as_result

    usable = [t for t in trajectories if len(t) >= 2]
    if not usable:
        return dict.fromkeys(METRICS, math.nan)
    row = summarize([as_result(t, index=i) for i, t in enumerate(usable)], course, window)
    return {metric: float(row[key]) for metric, key in zip(METRICS, _SUMMARY_KEYS, strict=True)}


def measured_trajectory(trajectory: Any, course: Any, metrics_from: str) -> Any:
    """A simulated run's trajectory as a log of it shows it: its navigation fixes (or true poses) with their errors
    to ``course`` (``tracksim.output.bag_log.log_trajectory``)."""
    from tracksim.output.bag_log import PoseLog, log_trajectory
    from tracksim.output.rosbag import fix_rows

    if metrics_from == "navigation":
        rows = fix_rows(trajectory.columns)
        columns = ("meas_x_m", "meas_y_m", "meas_yaw_rad")
    else:
        rows = np.arange(len(trajectory))
        columns = ("x_m", "y_m", "yaw_rad")
    x, y, yaw = (trajectory[c][rows] for c in columns)
    poses = PoseLog(topic="", msgtype="", frame_id="", time_s=trajectory["time_s"][rows], x_m=x, y_m=y, yaw_rad=yaw)
    return log_trajectory(poses, course)


def start_overrides(pose: Sequence[float]) -> dict[str, Any]:
    """Overrides that start every run at ``pose`` (x [m], y [m], yaw [rad]), without jitter."""
    return {"initial.pose": [float(v) for v in pose], "initial.offset_m": 0.0, "initial.heading_offset_rad": 0.0,
            "initial.jitter_position_m": 0.0, "initial.jitter_yaw_rad": 0.0}


def replicate(scenario: Any, seed: int, runs: int, *, controllers: Sequence[str] | None = None,
              replication: int = 0, metrics_from: str = "navigation", max_time_s: float | None = None,
              starts: Sequence[Sequence[float]] | None = None) -> list[dict[str, Any]]:
    """One replication: every selected controller ``runs`` times in the world of root seed ``seed``.

    Returns:
        One row per controller: :data:`REPLICATION_COLUMNS`.
    """
    from tracksim.execution.runner import RunTask, run_task, scenario_world, select_controllers
    from tracksim.scenario import with_overrides

    if metrics_from not in ("navigation", "truth"):
        raise ValueError(f"metrics_from: {metrics_from!r} must be 'navigation' or 'truth'")
    specs = select_controllers(scenario, controllers)
    scenarios = ([with_overrides(scenario, start_overrides(pose), source="compare: trial start") for pose in starts]
                 if starts is not None else [scenario] * runs)
    course = scenario_world(scenario, seed).course
    window = scenario.metrics
    rows = []
    for spec in specs:
        results = [run_task(RunTask(scenarios[i], spec.name, i, seed, max_time_s)) for i in range(runs)]
        measured = [measured_trajectory(r.trajectory, course, metrics_from) for r in results if len(r.trajectory) >= 2]
        rows.append({"replication": replication, "seed": seed, "controller": spec.name, "runs": len(results),
                     "finished": sum(r.ok for r in results), **metrics_of(measured, course, window)})
    return rows


def _replicate_task(task: tuple[Any, ...]) -> list[dict[str, Any]]:
    scenario, seed, runs, controllers, replication, metrics_from, max_time_s, starts = task
    return replicate(scenario, seed, runs, controllers=controllers, replication=replication,
                     metrics_from=metrics_from, max_time_s=max_time_s, starts=starts)


def judge(rows: Sequence[Mapping[str, Any]], observed: Mapping[str, Mapping[str, float]]) -> list[dict[str, Any]]:
    """Per controller and metric: the trials' value scored against the replications' (``tracksim.core.scores``).

    ``observed``: controller -> metric -> the trials' value. Returns rows of :data:`COMPARE_COLUMNS`.
    """
    from tracksim.core.scores import score

    out = []
    for controller, values in observed.items():
        mine = [r for r in rows if r["controller"] == controller]
        for metric in METRICS:
            sample = np.array([float(r[metric]) for r in mine], dtype=float)
            trial = float(values[metric])
            s = score(sample, trial)
            defined = s.samples >= 2 and math.isfinite(trial)
            out.append({"controller": controller, "metric": metric, "trials": trial, "replications": s.samples,
                        "median": s.median, "p5": s.band_low, "p95": s.band_high,
                        "inside": s.covered if defined else None, "pit": s.pit, "crps": s.crps,
                        "sharpness": s.sharpness, "band_meaningful": s.band_meaningful})
    return out


def figure_summary(cells: Sequence[Mapping[str, Any]], name: str, what: str) -> dict[str, Any]:
    """The judged cells in the layout ``tracksim.output.plots.plot_field_check`` draws (one row: ``name``)."""
    controllers: dict[str, dict[str, Any]] = {}
    for cell in cells:
        band = cell["inside"] is not None
        controllers.setdefault(cell["controller"], {})[cell["metric"]] = {
            "field": cell["trials"] if math.isfinite(cell["trials"]) else None,
            "median": cell["median"] if band else None, "p5": cell["p5"] if band else None,
            "p95": cell["p95"] if band else None, "inside": cell["inside"]}
    with_band = [c for c in cells if c["inside"] is not None]
    replications = max((int(c["replications"]) for c in cells), default=0)
    return {name: {"table": what, "replications": replications, "cells": controllers,
                   "inside": sum(bool(c["inside"]) for c in with_band), "cells_with_band": len(with_band)}}


def run_compare(scenario: Any, observed: Mapping[str, Mapping[str, float]], runs: int, replications: int,
                out_dir: str | FsPath, *, root_seed: int = 0, index: int = 0, jobs: int | None = None,
                metrics_from: str = "navigation", max_time_s: float | None = None,
                starts: Sequence[Sequence[float]] | None = None, progress: Any = None, what: str = "trials",
                plots: bool = True) -> dict[str, Any]:
    """Replicate ``scenario`` N times for the controllers of ``observed`` and judge the trials' values.

    Writes ``replications.csv`` (after every replication, atomically: an interrupt keeps what finished),
    ``compare.csv``, ``compare.json`` and ``compare.png`` to ``out_dir``.

    Returns:
        The JSON document: meta, the judged cells (:func:`judge`).
    """
    from tracksim.execution.pool import default_workers, run_parallel
    from tracksim.output.files import write_json, write_table_csv

    out = FsPath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    controllers = list(observed)
    tasks = [(scenario, replication_seed(root_seed, index, r), runs, controllers, r, metrics_from, max_time_s,
              starts) for r in range(replications)]
    rows: list[dict[str, Any]] = []
    wall_start = time.perf_counter()
    workers = max(1, min(jobs or default_workers(), len(tasks)))
    status = "done"
    try:
        for finished, (_, result) in enumerate(run_parallel(_replicate_task, tasks, workers=workers), start=1):
            rows.extend(result)
            rows.sort(key=lambda r: (r["replication"], controllers.index(r["controller"])))
            write_table_csv(out / "replications.csv", REPLICATION_COLUMNS, rows)
            if progress is not None:
                progress(f"replication {finished}/{len(tasks)} done")
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        cells = judge(rows, observed)
        write_table_csv(out / "compare.csv", COMPARE_COLUMNS, cells)
        document = {"meta": {"scenario": scenario.name, "root_seed": root_seed, "index": index,
                             "replications": replications, "runs": runs, "metrics_from": metrics_from,
                             "status": status, "jobs": workers,
                             "runs_finished": sum(int(r["finished"]) for r in rows),
                             "runs_total": sum(int(r["runs"]) for r in rows),
                             "wall_time_s": round(time.perf_counter() - wall_start, 3)},
                    "trials": {c: dict(v) for c, v in observed.items()}, "cells": cells}
        write_json(out / "compare.json", document)
        if plots and rows:
            from tracksim.output.plots import plot_field_check

            plot_field_check(figure_summary(cells, scenario.name, what), out / "compare.png",
                             title=f"{scenario.name}: simulated 5–95 % band (bar), median (tick), {what} (◆, red: "
                                   f"outside)")
    return document


def format_cells(cells: Sequence[Mapping[str, Any]]) -> str:
    """The judged cells as text, one line each."""
    def fmt(value: Any) -> str:
        return "   —  " if value is None or not math.isfinite(value) else f"{value:6.3f}"

    lines = []
    for c in cells:
        inside = {None: "no band", True: "inside", False: "OUTSIDE"}[c["inside"]]
        lines.append(f"  {c['controller']:8s} {c['metric']:17s} trials {fmt(c['trials'])}  median {fmt(c['median'])}"
                     f"  band [{fmt(c['p5'])}, {fmt(c['p95'])}]  PIT {fmt(c['pit'])}  CRPS {fmt(c['crps'])}  {inside}")
    return "\n".join(lines)
