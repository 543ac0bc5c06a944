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
band, whether the field value lies in the band, and the proper scores of ``tracksim.core.scores`` (PIT, CRPS,
sharpness; per experiment the mean CRPS per metric and the scaled CRPS, :func:`cell_summary`). Below
``MIN_REPLICATIONS_FOR_BAND`` replications a band is the range of a handful of values: :func:`band_warning`. The
gains, presets and controllers are the scenarios'.

Plants (:data:`PLANTS`): the 3D MuJoCo vehicle, or the baseline, the paper's ICR kinematic model with the field's
ICR estimates (:data:`FIELD_ICRS_M`, :func:`kinematic_variant`) and every non-terrain source of the 3D check (the
same navigation errors, start spread and drive errors, from the same seeds).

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

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from tracksim.core.metrics import as_navigated

#: The paper's field values, controller -> (y_e mRMS [m], y_e mSTD [m], θ_e mRMS [rad], θ_e mSTD [rad]).
TABLE4 = {"morin": (0.303, 0.149, 0.047, 0.033), "adrc": (0.255, 0.121, 0.030, 0.019),
          "hbz": (0.189, 0.061, 0.060, 0.023)}
TABLE5 = {"morin": (0.230, 0.045, 0.122, 0.026), "adrc": (0.173, 0.076, 0.100, 0.053),
          "hbz": (0.195, 0.046, 0.100, 0.030)}
METRICS = ("y_e_mrms_m", "y_e_mstd_m", "theta_e_mrms_rad", "theta_e_mstd_rad")
CSV_COLUMNS = ("plant", "experiment", "replication", "seed", "controller", *METRICS)
#: Columns of ``details.csv``: run outcomes, CPU time [s] of the controller's runs (plus an equal share of the
#: replication's set-up) and the EKF estimates and true fitted ICRs (medians over the second half of each run).
DETAIL_COLUMNS = ("plant", "experiment", "replication", "seed", "controller", "runs", "finished", "status", "cpu_s",
                  "icr_y_left_m", "icr_y_right_m", "alpha_3", "fit_icr_y_left_m", "fit_icr_y_right_m")
#: Columns of ``scores.csv``: one row per experiment, controller and metric (:func:`score_rows`).
SCORE_COLUMNS = ("plant", "experiment", "controller", "metric", "field", "n", "median", "p5", "p95", "inside", "pit",
                 "crps", "sharpness")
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

#: The plants a check runs on: the 3D MuJoCo vehicle on the varied terrain, or the paper's ICR kinematic model
#: (:func:`kinematic_variant`), the baseline the 3D simulation has to beat.
PLANTS = ("mujoco", "kinematic")
#: Track ICRs (y_L, y_R, x_c) [m] of the kinematic baseline: the field estimates. y_L ≈ 1.3 m, y_R ≈ −1.3 m are
#: where HBZ's ICR EKF settled on the sand in the straight-2m trial (paper §5.2 and Fig. 8; design note
#: controllers.md §9: "effective L = 2.6 m"). x_c is not reported (Fig. 8 shows only y_L and y_R): 0, the ideal.
#: ADRC's α̂3 ≈ 0.2 in the same trial (Fig. 7) would say ω is 0.2 of the command, not the 2/2.6 = 0.77 these
#: ICRs give; the two estimates disagree, and the ICRs are the model the kinematic plant has.
FIELD_ICRS_M = (1.3, -1.3, 0.0)
#: Scenario tables the kinematic plant does not have.
_TERRAIN_TABLES = ("terrain", "materials")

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


def kinematic_variant(scenario: Any, icrs_m: tuple[float, float, float] = FIELD_ICRS_M) -> Any:
    """``scenario`` on the ICR kinematic plant: the track ICRs ``icrs_m`` (y_L, y_R, x_c) [m], the controllers'
    split at the MuJoCo vehicle's gauge, the same ``[plant.drive_errors]``; no terrain (flat, rigid). Everything
    else (path, start spread, sensors and their errors, controllers, stop, metrics) is the scenario's."""
    from tracksim.scenario import with_overrides

    if scenario.plant.kind == "kinematic":
        return scenario
    drive_errors = scenario.data.get("plant", {}).get("drive_errors")
    table: dict[str, Any] = {"kind": "kinematic", "y_left_m": icrs_m[0], "y_right_m": icrs_m[1], "x_c_m": icrs_m[2],
                             "gauge_m": scenario.track_gauge_m}
    if drive_errors is not None:
        table["drive_errors"] = drive_errors
    return with_overrides(scenario, {"plant": table, "terrain": None, "materials": None},
                          source=f"{scenario.name} on the kinematic plant")


def _applicable(variability: Variability, plant: str) -> dict[str, Any]:
    """The overrides that apply to ``plant``: the kinematic plant has no terrain or materials, so their keys (the
    soil and roughness sources among them) are dropped."""
    if plant == "mujoco":
        return dict(variability)
    return {key: value for key, value in variability.items() if key.split(".")[0] not in _TERRAIN_TABLES}


def experiment_scenario(experiment: str, variability: Variability = {},  # noqa: B006 (read only)
                        plant: str = "mujoco") -> Any:
    """The shipped scenario of ``experiment`` on ``plant`` (:data:`PLANTS`; :func:`kinematic_variant`) with
    ``variability``'s overrides (validated by the schema)."""
    from tracksim.scenario import SCENARIOS_DIR, load_scenario, with_overrides

    if plant not in PLANTS:
        raise ValueError(f"plant: {plant!r} is unknown (choices: {', '.join(PLANTS)})")
    scenario = load_scenario(SCENARIOS_DIR / EXPERIMENTS[experiment].scenario_file)
    if plant == "kinematic":
        scenario = kinematic_variant(scenario)
    overrides = _applicable(variability, plant)
    return with_overrides(scenario, overrides, source=f"field-check {experiment}") if overrides else scenario


def variability_of(scenario: Any) -> dict[str, Any]:
    """The values of the variability keys (:data:`VARIABILITY_KEYS`) of a scenario, as the file would write them
    (for the kinematic plant, with its track ICRs under ``"plant"``)."""
    out: dict[str, Any] = {}
    if scenario.plant.kind == "kinematic":
        out["plant"] = {key: getattr(scenario.plant, key) for key in ("y_left_m", "y_right_m", "x_c_m", "gauge_m")}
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


def replicate(experiment: str, seed: int, variability: Variability = {}, *,  # noqa: B006 (read only)
              replication: int = 0, max_time_s: float | None = None,
              metrics_from: str = "navigation", plant: str = "mujoco") -> list[dict[str, Any]]:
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
        plant: ``"mujoco"`` or ``"kinematic"`` (:data:`PLANTS`).

    Returns:
        One row per controller: the ``replications.csv`` columns followed by the ``details.csv`` ones.
    """
    from tracksim.core.metrics import summarize
    from tracksim.execution.runner import RunTask, run_task, scenario_world

    if metrics_from not in ("navigation", "truth"):
        raise ValueError(f"metrics_from: {metrics_from!r} must be 'navigation' or 'truth'")
    cpu_start = time.thread_time()
    spec = EXPERIMENTS[experiment]
    scenario = experiment_scenario(experiment, variability, plant)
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
        row: dict[str, Any] = {"plant": plant, "experiment": experiment, "replication": replication, "seed": seed,
                               "controller": name}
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


def _replicate_task(task: tuple[str, int, int, dict[str, Any], float | None, str, str]) -> list[dict[str, Any]]:
    experiment, replication, seed, variability, max_time_s, metrics_from, plant = task
    return replicate(experiment, seed, variability, replication=replication, max_time_s=max_time_s,
                     metrics_from=metrics_from, plant=plant)


def field_tables() -> dict[str, dict[str, Any]]:
    """The field values the shipped experiments are judged against: experiment → {"table": its label,
    "values": controller → the four :data:`METRICS`} (experiments without field values have ``values`` None)."""
    return {name: {"table": spec.table, "values": spec.field_values} for name, spec in EXPERIMENTS.items()}


def _crps_scales(values: Mapping[str, Sequence[float]]) -> list[float]:
    """Per metric, the mean of its field values over the controllers: the unit a cell's CRPS is divided by so that
    the four metrics (two in m, two in rad) count alike in one number."""
    return [float(np.mean([abs(v[i]) for v in values.values()])) for i in range(len(METRICS))]


def band_warning(replications: int) -> str | None:
    """The warning a check with ``replications`` replications owes its reader, or None when its bands mean what
    they say (``tracksim.core.scores.MIN_REPLICATIONS_FOR_BAND``)."""
    from tracksim.core.scores import MIN_REPLICATIONS_FOR_BAND

    if replications >= MIN_REPLICATIONS_FOR_BAND:
        return None
    return (f"{replications} replication(s): below {MIN_REPLICATIONS_FOR_BAND} the 5–95 % band is the range of a "
            f"handful of values and covers a new draw with probability (N − 1)/(N + 1) = "
            f"{max(replications - 1, 0) / (replications + 1):.0%}, not 90 %: inside/OUTSIDE mean little; use "
            f"--replications {MIN_REPLICATIONS_FOR_BAND} or more (30 for the published check)")


def cell_summary(rows: Sequence[Mapping[str, Any]],
                 tables: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """Per experiment and controller and metric: the simulated distribution over the replications and how well it
    predicts the field value (``tracksim.core.scores``: median, 5–95 % band, inside, PIT, CRPS, sharpness); per
    experiment the coverage counts, the mean CRPS per metric and the scaled CRPS of all its cells.

    Args:
        rows: ``replications.csv`` rows (one plant).
        tables: Experiment → {"table": label, "values": controller → the four field values, or None}, as
            :func:`field_tables` (the default); the experiments are those of ``rows``, in this order.

    A cell has a band only with at least two finite values (else inside = None). ``mean_crps`` averages a metric's
    CRPS over the controllers [the metric's unit]; ``scaled_crps`` averages CRPS / scale over every cell, the scale
    of a metric being the mean of its field values over the controllers (:func:`_crps_scales`) [-]; it is the
    calibration's objective (``tools/field_calibrate.py``).
    """
    from tracksim.core.scores import score

    tables = field_tables() if tables is None else tables
    out: dict[str, Any] = {}
    names = list(tables) + [n for n in dict.fromkeys(r["experiment"] for r in rows) if n not in tables]
    for name in names:
        mine = [r for r in rows if r["experiment"] == name]
        if not mine:
            continue
        spec = tables.get(name, {"table": name, "values": None})
        field_values = spec["values"]
        scales = _crps_scales(field_values) if field_values else None
        cells: dict[str, Any] = {}
        inside_count, cell_count = 0, 0
        crps_by_metric: dict[str, list[float]] = {metric: [] for metric in METRICS}
        scaled: list[float] = []
        for controller in dict.fromkeys(r["controller"] for r in mine):
            values = [r for r in mine if r["controller"] == controller]
            cells[controller] = {}
            for i, metric in enumerate(METRICS):
                data = np.array([float(r[metric]) for r in values], dtype=float)
                data = data[np.isfinite(data)]
                field_value = None if field_values is None else field_values.get(controller, (None,) * 4)[i]
                cell: dict[str, Any] = {"field": field_value, "n": int(len(data)), "median": None, "p5": None,
                                        "p95": None, "inside": None, "pit": None, "crps": None, "sharpness": None}
                if len(data) >= 2:
                    result = score(data, math.nan if field_value is None else field_value)
                    cell |= {"median": result.median, "p5": result.band_low, "p95": result.band_high,
                             "sharpness": result.sharpness}
                    if field_value is not None:
                        cell |= {"inside": result.covered, "pit": result.pit, "crps": result.crps}
                        inside_count += result.covered
                        cell_count += 1
                        crps_by_metric[metric].append(result.crps)
                        scaled.append(result.crps / scales[i])  # type: ignore[index]
                cells[controller][metric] = cell
        entry: dict[str, Any] = {"table": spec["table"], "replications": len({r["replication"] for r in mine}),
                                 "cells": cells}
        if field_values is not None:
            entry["inside"] = inside_count
            entry["cells_with_band"] = cell_count
            entry["mean_crps"] = {metric: float(np.mean(v)) if v else None for metric, v in crps_by_metric.items()}
            entry["scaled_crps"] = float(np.mean(scaled)) if scaled else None
            entry["crps_scales"] = dict(zip(METRICS, scales, strict=True))  # type: ignore[arg-type]
            entry["y_e_mrms_within_30pct"] = {
                c: (None if cells[c]["y_e_mrms_m"]["median"] is None or c not in field_values else
                    bool(abs(field_values[c][0] - cells[c]["y_e_mrms_m"]["median"])
                         <= 0.3 * cells[c]["y_e_mrms_m"]["median"]))
                for c in cells}
        out[name] = entry
    return out


def run_field_check(out_dir: str | FsPath, replications: int, first_replication: int = 0, *,
                    experiments: Sequence[str] = tuple(EXPERIMENTS), variability: Variability = {},  # noqa: B006
                    root_seed: int = 0, jobs: int | None = None, max_time_s: float | None = None,
                    metrics_from: str = "navigation", backend: str = "local", progress: Any = None,
                    plots: bool = True, plant: str = "mujoco", threads: int = 1) -> dict[str, Any]:
    """Run replications ``first_replication`` … ``first_replication + replications − 1`` of each experiment on
    ``plant`` (:data:`PLANTS`) on ``jobs`` processes (default: all cores) of the sweep engine's pool
    (``tracksim.execution.pool``, ``backend`` ``"local"`` or ``"ray"``) and write ``replications.csv``,
    ``details.csv``, ``field_check.json``, ``scores.csv`` (the cells' scores) and ``field_check.png`` to
    ``out_dir``.

    The replication CSVs are rewritten (atomically) after every finished replication, so an interrupted check keeps
    what finished; the JSON, the scores and the figure are written at the end (also after an interrupt, from what
    finished).
    ``threads``: replications each process runs at once on threads (``tracksim.execution.pool``; same results).

    Returns:
        The JSON document (meta, variability, per-cell summary).
    """
    from tracksim.execution.pool import default_workers, run_parallel
    from tracksim.output.files import write_json, write_table_csv
    from tracksim.output.provenance import provenance

    variability = dict(variability)
    effective = {name: variability_of(experiment_scenario(name, variability, plant))  # validates
                 for name in experiments}
    out = FsPath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tasks = [(name, r, replication_seed(root_seed, name, r), variability, max_time_s, metrics_from, plant)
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
        warning = band_warning(replications)
        summary = cell_summary(rows)
        document = {
            "meta": {"plant": plant, "root_seed": root_seed, "first_replication": first_replication,
                     "replications": replications, "experiments": list(experiments), "metrics_from": metrics_from,
                     "max_time_s": max_time_s, "jobs": workers,
                     "status": status, "runs": sum(int(r["runs"]) for r in rows),
                     "runs_finished": sum(int(r["finished"]) for r in rows),
                     "wall_time_s": round(time.perf_counter() - wall_start, 3),
                     "cpu_s_per_replication": _cpu_per_replication(rows), **provenance()},
            "warnings": [warning] if warning else [],
            "variability": {"overrides": variability, "effective": effective},
            "summary": summary,
        }
        write_json(out / "field_check.json", document)
        write_table_csv(out / "scores.csv", SCORE_COLUMNS, score_rows(summary, plant))
        if plots and rows:
            from tracksim.output.plots import plot_field_check

            plot_field_check(document["summary"], out / "field_check.png")
    return document


def read_replications(path: str | FsPath) -> list[dict[str, Any]]:
    """The rows of a ``replications.csv`` with numbers as numbers (an empty metric is NaN; a file written before
    the ``plant`` column has ``plant`` "mujoco"), ready for :func:`cell_summary`."""
    import csv

    with FsPath(path).open(encoding="utf-8", newline="") as handle:
        rows = list(csv.DictReader(handle))
    out = []
    for row in rows:
        converted: dict[str, Any] = {"plant": row.get("plant") or "mujoco", **row}
        converted["replication"], converted["seed"] = int(row["replication"]), int(row["seed"])
        for metric in METRICS:
            converted[metric] = float(row[metric]) if row.get(metric) else math.nan
        out.append(converted)
    return out


#: The committed results of each plant's check, relative to the checkout (``make field-check`` writes them).
REFERENCE_DIRS = {"mujoco": "results/field-check", "kinematic": "results/field-check-kinematic"}


def reference_version_differences(plant: str, root: FsPath | None = None) -> list[str]:
    """[the reference ``field_check.json``, then one ``"name recorded → running"`` per differing version] against
    the committed check of ``plant`` (:data:`REFERENCE_DIRS` under ``root``, default the checkout); [] when the
    versions agree or there is no committed check (an installed package)."""
    import json

    from tracksim.output.provenance import version_differences

    base = FsPath(__file__).resolve().parents[2] if root is None else FsPath(root)
    file = base / REFERENCE_DIRS[plant] / "field_check.json"
    try:
        meta = json.loads(file.read_text(encoding="utf-8")).get("meta", {})
    except (OSError, ValueError):
        return []
    differences = version_differences(meta)
    return [REFERENCE_DIRS[plant] + "/field_check.json", *differences] if differences else []


def _cpu_per_replication(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Mean CPU time of one replication per experiment [s] (sum over its controllers)."""
    totals: dict[str, dict[int, float]] = {}
    for r in rows:
        totals.setdefault(r["experiment"], {}).setdefault(r["replication"], 0.0)
        totals[r["experiment"]][r["replication"]] += float(r["cpu_s"])
    return {name: round(float(np.mean(list(per.values()))), 2) for name, per in totals.items()}


def score_rows(summary: Mapping[str, Any], plant: str) -> list[dict[str, Any]]:
    """The cells of a :func:`cell_summary` as ``scores.csv`` rows (:data:`SCORE_COLUMNS`)."""
    return [{"plant": plant, "experiment": name, "controller": controller, "metric": metric} | {
                key: cell[key] for key in SCORE_COLUMNS[4:]}
            for name, entry in summary.items() for controller, cells in entry["cells"].items()
            for metric, cell in cells.items()]


def _fmt(value: Any, width: int = 6, digits: int = 3) -> str:
    return " " * (width - 2) + "— " if value is None else f"{value:{width}.{digits}f}"


def summary_line(name: str, entry: Mapping[str, Any], plant: str | None = None) -> str:
    """One line per plant and experiment: coverage and mean CRPS per metric (and the scaled CRPS)."""
    head = f"{plant + ' ' if plant else ''}{name} ({entry['table']}, {entry['replications']} replications)"
    if "inside" not in entry:
        return head + ": no field values"
    crps = ", ".join(f"{metric.removesuffix('_m').removesuffix('_rad')} {_fmt(value, 0, 4).strip()}"
                     for metric, value in entry["mean_crps"].items())
    return (f"{head}: {entry['inside']}/{entry['cells_with_band']} inside the 5–95 % band; mean CRPS {crps} "
            f"(m, m, rad, rad); scaled CRPS {_fmt(entry['scaled_crps'], 0, 3).strip()}")


def format_summary(summary: Mapping[str, Any], plant: str | None = None) -> str:
    """The score table as text: per experiment its summary line, then one line per cell (field value, median,
    band, inside, PIT, CRPS, sharpness)."""
    lines = []
    for name, entry in summary.items():
        lines.append(summary_line(name, entry, plant))
        for controller, metrics in entry["cells"].items():
            for metric, cell in metrics.items():
                inside = {None: "", True: "inside", False: "OUTSIDE"}[cell["inside"]]
                scores = "" if cell["pit"] is None else (f"  PIT {cell['pit']:4.2f}  CRPS {cell['crps']:7.4f}"
                                                         f"  sharpness {cell['sharpness']:6.3f}")
                lines.append(f"  {controller:6s} {metric:17s} field {_fmt(cell['field'])}  median "
                             f"{_fmt(cell['median'])}  band [{_fmt(cell['p5'])}, {_fmt(cell['p95'])}]  "
                             f"{inside:7s}{scores}")
    return "\n".join(lines)
