"""Predictive check of the 3D simulator against the paper's field trials (Tisland et al. 2022, §4.2).

Each of the paper's three field experiments is *replicated* N times: one replication draws a new world from its
seed (fBm terrain, ISO 8608 roughness, soil fields, navigation errors, drive errors, start poses) and repeats the
experiment in it as the paper did, every controller k times on the same ground:

=============  ===============================  ==  ======================  ==================
experiment     scenario                          k   metric window           field values
=============  ===============================  ==  ======================  ==================
straight-1m    ``scenarios/sand-straight-1m``    5   whole path              Table 4
curved         ``scenarios/sand-curved``         3   x ≥ −20 m               Table 5
straight-2m    ``scenarios/sand-straight-2m``    1   whole path              none (Fig. 6–8)
=============  ===============================  ==  ======================  ==================

and computes the table's 12 numbers (per controller y_e and θ_e mRMS and mSTD, eq. 72 over its k runs). The errors
are those of the *navigation solution* by default (``metrics_from="navigation"``): the paper's field metrics can
only have come from the vehicle's own navigation log, so a navigation error that the controller follows is
invisible in them, as it is here; ``"truth"`` uses the true pose instead. Over the
replications each cell has a distribution; the check reports the field value, the simulated median and 5–95 %
band, and whether the field value lies in the band. The gains, presets and controllers are the scenarios'.

Seeds: replication r of experiment e has the seed ``SeedSequence(root_seed, spawn_key=(e, r))`` (e = 0, 1, 2 in
the order above); inside it everything follows the runner's scheme (``tracksim/execution/runner.py``: run seeds
``run_seeds(seed, k)``, start pose from the run seed's child 1, fBm terrain from the seed's child 2**20) and each
variability source has its own stream (``tracksim.core.seeding.source_rng``). :func:`replicate` is a pure function
of (experiment, seed, variability): a replication is reproduced from its seed alone, in any process.

The variability sources are scenario keys, each documented with its plausible range where it is modelled, each
switched off by the overrides of :data:`SOURCES` (the ablation): ``[sensors]`` GNSS/INS errors
(``tracksim/core/sensors.py``), ``[terrain.soil_variation]`` (``tracksim/physics/soil_variation.py``),
``[terrain.roughness]`` (ISO 8608, ``tracksim/physics/terrain/roughness.py``),
``[plant.drive_errors]`` (``tracksim/physics/drive.py``) and the
``[initial]`` start spread, which belongs to each experiment's description (straight-1m: 0.05 m and 0.02 rad,
curved: 0.3 m and 0.1 rad because its runs "did not start in the same initial position", straight-2m: one run).
The shipped scenarios carry the calibrated values (``tools/field_calibrate.py``); a check may override any key for
every experiment alike (``--set``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

import numpy as np

#: The paper's field values, controller -> (y_e mRMS [m], y_e mSTD [m], θ_e mRMS [rad], θ_e mSTD [rad]).
TABLE4 = {"morin": (0.303, 0.149, 0.047, 0.033), "adrc": (0.255, 0.121, 0.030, 0.019),
          "hbz": (0.189, 0.061, 0.060, 0.023)}
TABLE5 = {"morin": (0.230, 0.045, 0.122, 0.026), "adrc": (0.173, 0.076, 0.100, 0.053),
          "hbz": (0.195, 0.046, 0.100, 0.030)}
METRICS = ("y_e_mrms_m", "y_e_mstd_m", "theta_e_mrms_rad", "theta_e_mstd_rad")
CSV_COLUMNS = ("experiment", "replication", "seed", "controller", *METRICS)
#: Columns of ``details.csv``: run outcomes, CPU time [s] of the controller's runs (plus an equal share of the
#: replication's set-up) and the EKF estimates and true fitted ICRs (medians over the second half of each run).
DETAIL_COLUMNS = ("experiment", "replication", "seed", "controller", "runs", "finished", "status", "cpu_s",
                  "icr_y_left_m", "icr_y_right_m", "alpha_3", "fit_icr_y_left_m", "fit_icr_y_right_m")
_SUMMARY_KEYS = ("cross_track_mrms_m", "cross_track_mstd_m", "heading_mrms_rad", "heading_mstd_rad")


@dataclass(frozen=True)
class Experiment:
    """One of the paper's field experiments."""

    name: str
    scenario_file: str
    runs: int
    field_values: Mapping[str, tuple[float, float, float, float]] | None
    table: str


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (
    Experiment("straight-1m", "sand-straight-1m.toml", 5, TABLE4, "Table 4"),
    Experiment("curved", "sand-curved.toml", 3, TABLE5, "Table 5"),
    Experiment("straight-2m", "sand-straight-2m.toml", 1, None, "Fig. 6–8"),
)}
_EXPERIMENT_INDEX = {name: i for i, name in enumerate(EXPERIMENTS)}

#: Overrides (dotted scenario keys; None removes a table) that switch each variability source off: the ablation.
SOURCES: dict[str, dict[str, Any]] = {
    "nav": {"sensors.position_error_sigma_m": 0.0, "sensors.heading_bias_sigma_rad": 0.0,
            "sensors.heading_drift_sigma_rad": 0.0, "sensors.outage_rate_hz": 0.0},
    "soil": {"terrain.soil_variation": None},
    "roughness": {"terrain.roughness": None},
    "drive": {"plant.drive_errors": None},
    "start": {"initial.jitter_position_m": 0.0, "initial.jitter_yaw_rad": 0.0},
}
#: The scenario keys of the variability sources (reported in ``field_check.json``).
VARIABILITY_KEYS = ("sensors", "terrain.roughness", "terrain.soil_variation", "plant.drive_errors", "initial")

#: A variability: dotted overrides applied alike to every experiment's scenario ({} = the shipped scenarios' own,
#: which carry the calibrated values: ``tools/field_calibrate.py``).
Variability = Mapping[str, Any]
VARIABILITY_PRESETS: dict[str, dict[str, Any]] = {
    "scenario": {},
    "none": {key: value for off in SOURCES.values() for key, value in off.items()},
}


def without(variability: Variability, source: str) -> dict[str, Any]:
    """``variability`` with ``source`` (a key of :data:`SOURCES`) switched off."""
    if source not in SOURCES:
        raise ValueError(f"source: {source!r} is unknown (choices: {', '.join(SOURCES)})")
    return dict(variability) | SOURCES[source]


def replication_seed(root_seed: int, experiment: str, replication: int) -> int:
    """The 32-bit seed of replication ``replication`` of ``experiment`` under ``root_seed``."""
    sequence = np.random.SeedSequence(root_seed, spawn_key=(_EXPERIMENT_INDEX[experiment], replication))
    return int(sequence.generate_state(1)[0])


def experiment_scenario(experiment: str, variability: Variability = {}) -> Any:  # noqa: B006 (read only)
    """The shipped scenario of ``experiment`` with ``variability``'s overrides (validated by the schema)."""
    from tracksim.scenario import SCENARIOS_DIR, load_scenario, with_overrides

    scenario = load_scenario(SCENARIOS_DIR / EXPERIMENTS[experiment].scenario_file)
    return with_overrides(scenario, variability, source=f"field-check {experiment}") if variability else scenario


def variability_of(scenario: Any) -> dict[str, Any]:
    """The values of the variability keys (:data:`VARIABILITY_KEYS`) of a scenario, as the file would write them."""
    out: dict[str, Any] = {}
    for dotted in VARIABILITY_KEYS:
        node: Any = scenario.spec
        for part in dotted.split("."):
            node = getattr(node, part, None)
        out[dotted] = node.model_dump() if node is not None else None
    return out


def _finite_median(values: np.ndarray) -> float:
    values = values[np.isfinite(values)]
    return float(np.median(values)) if len(values) else math.nan


def _estimates(results: Sequence[Any]) -> dict[str, float]:
    """EKF estimates (medians over the second half of each run, where they have settled) and true fitted ICRs
    (medians over the samples where they are defined, |ω| ≥ 0.05 rad/s: on a straight, the turn-in), then medians
    over the runs."""
    out = {}
    for key, column, second_half in (("icr_y_left_m", "diag_icr_y_left_m", True),
                                     ("icr_y_right_m", "diag_icr_y_right_m", True),
                                     ("alpha_3", "diag_alpha_3", True),
                                     ("fit_icr_y_left_m", "icr_fit_y_left_m", False),
                                     ("fit_icr_y_right_m", "icr_fit_y_right_m", False)):
        per_run = [_finite_median(r.trajectory[column][len(r.trajectory) // 2 if second_half else 0:])
                   for r in results if len(r.trajectory) and column in r.trajectory]
        per_run = [v for v in per_run if math.isfinite(v)]
        out[key] = float(np.median(per_run)) if per_run else math.nan
    return out


def as_navigated(result: Any, path: Any) -> Any:
    """``result`` with its path errors (``s_m``, ``cross_track_error_m``, ``heading_error_rad``) recomputed from the
    measured pose columns, i.e. as the vehicle's navigation log shows them."""
    trajectory = result.trajectory
    if len(trajectory) == 0:
        return result
    s_hint = float(trajectory["s_m"][0])
    errors = np.empty((len(trajectory), 3))
    for i, (x, y, yaw) in enumerate(zip(trajectory["meas_x_m"], trajectory["meas_y_m"], trajectory["meas_yaw_rad"],
                                        strict=True)):
        s_hint, _, y_e, theta_e = path.errors(float(x), float(y), float(yaw), s_hint)
        errors[i] = s_hint, y_e, theta_e
    columns = dict(trajectory.columns) | {"s_m": errors[:, 0], "cross_track_error_m": errors[:, 1],
                                          "heading_error_rad": errors[:, 2]}
    return dataclasses.replace(result, trajectory=type(trajectory)(columns))


def replicate(experiment: str, seed: int, variability: Variability = {}, *,  # noqa: B006 (read only)
              replication: int = 0, max_time_s: float | None = None,
              metrics_from: str = "navigation") -> list[dict[str, Any]]:
    """One replication of ``experiment``: every controller k times in a world drawn from ``seed``.

    The runs are exactly those of ``tracksim run SCENARIO --seed SEED`` (``tracksim.execution.runner.run_task``)
    on the experiment's scenario with ``variability``'s overrides: a replication is reproduced from its seed alone.

    Args:
        experiment: A key of :data:`EXPERIMENTS`.
        seed: The replication's seed (:func:`replication_seed`), the scenario's root seed.
        variability: Overrides of the scenario's variability keys ({} = the scenario's own).
        replication: Index written into the rows.
        max_time_s: Cap on each run's simulated time [s] (shortens the check for tests).
        metrics_from: ``"navigation"`` (errors of the measured pose, as a field log has them) or ``"truth"``.

    Returns:
        One row per controller: the ``replications.csv`` columns followed by the ``details.csv`` ones.
    """
    from tracksim.core.metrics import summarize
    from tracksim.execution.runner import RunTask, run_task, scenario_world

    if metrics_from not in ("navigation", "truth"):
        raise ValueError(f"metrics_from: {metrics_from!r} must be 'navigation' or 'truth'")
    cpu_start = time.thread_time()
    spec = EXPERIMENTS[experiment]
    scenario = experiment_scenario(experiment, variability)
    path = scenario_world(scenario, seed).course
    by_controller: dict[str, list[Any]] = {c.name: [] for c in scenario.controllers}
    cpu_by_controller = dict.fromkeys(by_controller, 0.0)
    for run_index in range(spec.runs):
        for controller_spec in scenario.controllers:
            cpu_run = time.thread_time()
            result = run_task(RunTask(scenario, controller_spec.name, run_index, seed, max_time_s))
            by_controller[controller_spec.name].append(result)
            cpu_by_controller[controller_spec.name] += time.thread_time() - cpu_run
    rows = []
    for name, results in by_controller.items():
        if metrics_from == "navigation":
            results = [as_navigated(r, path) for r in results]
        with_data = [r for r in results if len(r.trajectory) >= 2]
        summary = summarize(with_data, path, scenario.metrics) if with_data else {}
        row: dict[str, Any] = {"experiment": experiment, "replication": replication, "seed": seed, "controller": name}
        for metric, key in zip(METRICS, _SUMMARY_KEYS, strict=True):
            row[metric] = float(summary.get(key, math.nan))
        row |= {"runs": len(results), "finished": sum(r.ok for r in results),
                "status": ", ".join(sorted({r.status for r in results})), "cpu_s": cpu_by_controller[name]}
        row |= _estimates(results)
        rows.append(row)
    shared_s = (time.thread_time() - cpu_start - sum(cpu_by_controller.values())) / len(rows)  # terrain, metrics
    for row in rows:
        row["cpu_s"] = round(row["cpu_s"] + shared_s, 3)
    return rows


def _replicate_task(task: tuple[str, int, int, dict[str, Any], float | None, str]) -> list[dict[str, Any]]:
    experiment, replication, seed, variability, max_time_s, metrics_from = task
    return replicate(experiment, seed, variability, replication=replication, max_time_s=max_time_s,
                     metrics_from=metrics_from)


def cell_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per experiment and controller and metric: field value, median, 5–95 % band, inside; plus coverage counts.

    The band is ``numpy.percentile`` (linear interpolation) of the finite replication values; a cell without at
    least two finite values has no band (inside = None).
    """
    out: dict[str, Any] = {}
    for name, spec in EXPERIMENTS.items():
        mine = [r for r in rows if r["experiment"] == name]
        if not mine:
            continue
        cells: dict[str, Any] = {}
        inside_count, cell_count = 0, 0
        for controller in dict.fromkeys(r["controller"] for r in mine):
            values = [r for r in mine if r["controller"] == controller]
            cells[controller] = {}
            for i, metric in enumerate(METRICS):
                data = np.array([float(r[metric]) for r in values], dtype=float)
                data = data[np.isfinite(data)]
                field_value = None if spec.field_values is None else spec.field_values.get(controller, (None,) * 4)[i]
                cell: dict[str, Any] = {"field": field_value, "n": int(len(data)), "median": None, "p5": None,
                                        "p95": None, "inside": None}
                if len(data) >= 2:
                    p5, median, p95 = (float(v) for v in np.percentile(data, [5.0, 50.0, 95.0]))
                    cell |= {"median": median, "p5": p5, "p95": p95}
                    if field_value is not None:
                        cell["inside"] = bool(p5 <= field_value <= p95)
                        inside_count += cell["inside"]
                        cell_count += 1
                cells[controller][metric] = cell
        entry: dict[str, Any] = {"table": spec.table, "replications": len({r["replication"] for r in mine}),
                                 "cells": cells}
        if spec.field_values is not None:
            entry["inside"] = inside_count
            entry["cells_with_band"] = cell_count
            entry["y_e_mrms_within_30pct"] = {
                c: (None if cells[c]["y_e_mrms_m"]["median"] is None or c not in spec.field_values else
                    bool(abs(spec.field_values[c][0] - cells[c]["y_e_mrms_m"]["median"])
                         <= 0.3 * cells[c]["y_e_mrms_m"]["median"]))
                for c in cells}
        out[name] = entry
    return out


def run_field_check(out_dir: str | FsPath, replications: int, first_replication: int = 0, *,
                    experiments: Sequence[str] = tuple(EXPERIMENTS), variability: Variability = {},  # noqa: B006
                    root_seed: int = 0, jobs: int | None = None, max_time_s: float | None = None,
                    metrics_from: str = "navigation", backend: str = "local", progress: Any = None,
                    plots: bool = True, threads: int = 1) -> dict[str, Any]:
    """Run replications ``first_replication`` … ``first_replication + replications − 1`` of each experiment on
    ``jobs`` processes (default: all cores) of the sweep engine's pool (``tracksim.execution.pool``,
    ``backend`` ``"local"`` or ``"ray"``) and write ``replications.csv``, ``details.csv``, ``field_check.json``
    and ``field_check.png`` to ``out_dir``.

    The CSVs are rewritten (atomically) after every finished replication, so an interrupted check keeps what
    finished; the JSON and the figure are written at the end (also after an interrupt, from what finished).
    ``threads``: replications each process runs at once on threads (``tracksim.execution.pool``; same results).

    Returns:
        The JSON document (meta, variability, per-cell summary).
    """
    from tracksim.execution.pool import default_workers, run_parallel
    from tracksim.output.files import write_json, write_table_csv

    variability = dict(variability)
    effective = {name: variability_of(experiment_scenario(name, variability)) for name in experiments}  # validates
    out = FsPath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tasks = [(name, r, replication_seed(root_seed, name, r), variability, max_time_s, metrics_from)
             for r in range(first_replication, first_replication + replications) for name in experiments]
    rows: list[dict[str, Any]] = []
    wall_start = time.perf_counter()
    status = "done"

    def save() -> None:
        ordered = sorted(rows, key=lambda r: (_EXPERIMENT_INDEX[r["experiment"]], r["replication"]))
        write_table_csv(out / "replications.csv", CSV_COLUMNS, ordered)
        write_table_csv(out / "details.csv", DETAIL_COLUMNS, ordered)

    workers = max(1, min(jobs or default_workers(), len(tasks)))
    try:
        for finished, (i, result) in enumerate(run_parallel(_replicate_task, tasks, workers=workers,
                                                            backend=backend, threads=threads), start=1):
            rows.extend(result)
            save()
            if progress is not None:
                progress(f"{tasks[i][0]} replication {tasks[i][1]} done ({finished}/{len(tasks)})")
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        document = {
            "meta": {"root_seed": root_seed, "first_replication": first_replication, "replications": replications,
                     "experiments": list(experiments), "metrics_from": metrics_from, "jobs": workers,
                     "status": status, "runs": sum(int(r["runs"]) for r in rows),
                     "runs_finished": sum(int(r["finished"]) for r in rows),
                     "wall_time_s": round(time.perf_counter() - wall_start, 3),
                     "cpu_s_per_replication": _cpu_per_replication(rows)},
            "variability": {"overrides": variability, "effective": effective},
            "summary": cell_summary(rows),
        }
        write_json(out / "field_check.json", document)
        if plots and rows:
            from tracksim.output.plots import plot_field_check

            plot_field_check(document["summary"], out / "field_check.png")
    return document


def _cpu_per_replication(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Mean CPU time of one replication per experiment [s] (sum over its controllers)."""
    totals: dict[str, dict[int, float]] = {}
    for r in rows:
        totals.setdefault(r["experiment"], {}).setdefault(r["replication"], 0.0)
        totals[r["experiment"]][r["replication"]] += float(r["cpu_s"])
    return {name: round(float(np.mean(list(per.values()))), 2) for name, per in totals.items()}


def format_summary(summary: Mapping[str, Any]) -> str:
    """The coverage table as text: one line per cell."""
    lines = []
    for name, entry in summary.items():
        head = f"{name} ({entry['table']}, {entry['replications']} replications)"
        if "inside" in entry:
            head += f": {entry['inside']}/{entry['cells_with_band']} field values inside the 5–95 % band"
        lines.append(head)
        for controller, metrics in entry["cells"].items():
            for metric, cell in metrics.items():
                def fmt(v: Any) -> str:
                    return "   —  " if v is None else f"{v:6.3f}"
                inside = {None: "", True: "inside", False: "OUTSIDE"}[cell["inside"]]
                lines.append(f"  {controller:6s} {metric:17s} field {fmt(cell['field'])}  median {fmt(cell['median'])}"
                             f"  band [{fmt(cell['p5'])}, {fmt(cell['p95'])}]  {inside}")
    return "\n".join(lines)
