"""Sweeps: one base scenario, what varies by the scenario's dotted keys, and every (cell, controller, seed) run once.

A sweep file (TOML)::

    base = "sand-straight-2m.toml"          # relative to the sweep file, or the name of a shipped scenario
    controllers = ["morin", "adrc", "hbz"]   # optional: default = the base scenario's
    seeds = 5                                # runs per cell and controller
    vary_terrain = false                     # true: seed k also draws a new terrain (see below)
    max_time_s = 60.0                        # optional cap on each run's simulated time [s]
    metrics_from = "truth"                   # or "navigation": the errors of the measured pose, as a log has them
    [set]                                    # fixed overrides of the base scenario
    "stop.timeout_s" = 60.0
    [axes]                                   # full grid over these (a list of values each)
    "terrain.amplitude_m" = [0.0, 0.1, 0.2]
    "controllers.*.reference_speed_mps" = [0.5, 1.0]   # * = every controller of the base scenario
    [zip]                                    # one more axis: these lists vary together (equal lengths);
    "materials.dry-sand.friction" = [0.4, 0.6]            # or several, as named tables [zip.soil], [zip.speed]
    "materials.dry-sand.motion_resistance" = [0.15, 0.08]
    [sample]                                 # one more axis: n points of a Latin hypercube (or "random")
    kind = "lhs"                             # over the ranges [low, high] of each key, drawn from seed
    n = 8
    seed = 0
    ranges = { "sensors.position_noise_m" = [0.0, 0.05] }
    [report]                                 # what the plots show (all optional)
    metric = "cross_track_mrms_m"
    axes = ["terrain.amplitude_m", "controllers.*.reference_speed_mps"]
    baseline = "morin"

The cells are the product of the grid axes, the zipped axes and the sampled axis, numbered in that order
(``c0000``, ``c0001``, …). Every cell's scenario is the base with ``[set]`` and the cell's values applied through
:func:`tracksim.scenario.with_overrides`, and all cells are validated before anything runs: a bad key
or value is the loader's one-line error naming the sweep file (exit 2).

Seeds (common random numbers): seed k of every cell and controller is run k of the base scenario's root seed
(``tracksim.core.seeding.run_seed``): the same sensor noise and start perturbation for every controller and cell,
and the same terrain realisation for every seed, as the runs of ``tracksim run``. With ``vary_terrain = true``,
seed k instead uses the root seed ``run_seed(base seed, k)`` (run 0 of it), so the terrain is redrawn per seed too,
still the same for every controller and cell. A run's result depends only on (cell, controller, seed): not on the
backend, the number of workers or the order of scheduling.

Output directory::

    sweep.toml, sweep.json   the sweep file, and its cells (checked on a restart: another sweep is refused)
    runs/<cell>/<controller>-seed<k>.json   one record per finished run (written atomically when it finishes)
    results.parquet, results.csv            one row per (cell, controller, seed): tracksim.execution.sweep_results
    summary.csv, comparison.csv, *.png      per-cell means with 95 % confidence intervals, paired tests, plots

The runs are done seed-major (seed 0 of every cell first, then seed 1, …), so an unfinished sweep has as many
seeds in one cell as in the next. A restart with the same ``--out`` runs only the (cell, controller, seed) whose
record is missing; a run that fails
(``diverged``, ``timeout``, ``error``) is a record like any other, with its reason.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, Field, ValidationError, model_validator
from pydantic_core import PydanticCustomError

from tracksim.core import seeding
from tracksim.core.config import Boolean, Table, Text, integer, real, rule_error
from tracksim.execution.runner import RunTask, run_task, scenario_world
from tracksim.execution.sweep_results import RUN_METRICS, metric_names
from tracksim.output.provenance import git_hash, provenance
from tracksim.scenario import (
    SCENARIOS_DIR,
    Scenario,
    ScenarioError,
    load_scenario,
    with_controllers,
    with_overrides,
)
from tracksim.scenario.load import read_toml, validation_error

__all__ = ["Cell", "Sweep", "SweepFile", "SweepTask", "load_sweep", "run_sweep", "run_sweep_task", "with_overrides",
           "RUN_METRICS", "MAX_CELLS"]

_MISSING_VALUE: Any = ScenarioError("", "").value  # the loader's "no value to show"
SAMPLE_KINDS = ("lhs", "random")
#: Most cells × controllers × seeds in one sweep (one record file each).
MAX_RUNS_PER_SWEEP = 100_000
MAX_CELLS = 10_000
MAX_SEEDS = 1000
#: A run has recovered from a transition once |y_e| stays within this [m].
RECOVERY_TOLERANCE_M = 0.1


# ---------------------------------------------------------------------------------------------------------------
# The sweep file
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Cell:
    """One point of the sweep: its axis values and the validated scenario they give."""

    index: int
    values: dict[str, Any]
    overrides: dict[str, Any]
    scenario: Scenario

    @property
    def name(self) -> str:
        return f"c{self.index:04d}"


def _value_list(value: Any) -> Any:
    if not isinstance(value, list) or not value:
        raise rule_error("", value, "must be a non-empty array of values")
    return value


def _bounds(value: Any) -> Any:
    ok = (isinstance(value, list | tuple) and len(value) == 2
          and all(isinstance(b, int | float) and not isinstance(b, bool) and math.isfinite(b) for b in value)
          and value[0] < value[1])
    if not ok:
        raise rule_error("", value, "must be [low, high] with low < high")
    return value


#: The values of one axis: a non-empty array (each value is checked by the scenario schema, cell by cell).
ValueList = Annotated[list[Any], BeforeValidator(_value_list)]
#: A sampled range [low, high] of one key.
Bounds = Annotated[tuple[float, float], BeforeValidator(_bounds)]
#: A dotted scenario key ("terrain.amplitude_m", "controllers.*.k2").
DottedKey = Annotated[str, Field(min_length=1)]


class Sample(Table):
    """The ``[sample]`` axis: n points over the ranges of some keys, a Latin hypercube (McKay 1979) or uniform."""

    kind: Literal[SAMPLE_KINDS] = "lhs"
    """"lhs": one point in each of n equal strata per key, strata paired at random; "random": uniform points."""
    n: integer(f"[1, {MAX_CELLS}]")
    """Number of points [-]."""
    seed: integer("[0, 2^63)") = 0
    """Seed of the points (numpy default_rng)."""
    ranges: Annotated[dict[DottedKey, Bounds], Field(min_length=1)]
    """{"dotted.key" = [low, high], …}."""


class Report(Table):
    """The ``[report]`` table: what the sweep's plots show, ``metric`` over one or two ``axes``, the other
    controllers against ``baseline``."""

    metric: Literal[metric_names()] = "cross_track_mrms_m"
    """Metric of the plots and the paired comparison."""
    axes: Annotated[tuple[Text, ...], Field(max_length=2)] | None = None
    """One or two of the sweep's axes; unset = its first two."""
    baseline: Text | None = None
    """The controller the others are compared with; unset = the first."""


class SweepFile(Table):
    """A sweep file (TOML), as the module docstring shows it."""

    base: Annotated[Text, Field(min_length=1)]
    """The base scenario: a file relative to the sweep file, or the name of a shipped scenario."""
    controllers: Annotated[tuple[Text, ...], Field(min_length=1)] | None = None
    """The controllers to run (a table of the base, a "module:Class" or an installed plug-in); unset = the base's."""
    seeds: integer(f"[1, {MAX_SEEDS}]") = 1
    """Runs per cell and controller."""
    vary_terrain: Boolean = False
    """true: seed k also draws a new terrain (root seed run_seed(base seed, k))."""
    max_time_s: real("(0, inf) s") | None = None
    """Cap on each run's simulated time [s]; unset = the scenario's stop.timeout_s."""
    metrics_from: Literal["truth", "navigation"] = "truth"
    """Errors of the true pose, or of the measured one ("navigation", as the vehicle's log has them)."""
    fixed: dict[DottedKey, Any] = Field(default_factory=dict, alias="set")
    """Fixed overrides of the base scenario, {"dotted.key" = value, …}."""
    axes: dict[DottedKey, ValueList] = Field(default_factory=dict)
    """The full grid over these keys, {"dotted.key" = [values], …}."""
    zipped: dict[DottedKey, Any] = Field(default_factory=dict, alias="zip")
    """One more axis whose arrays vary together (equal lengths), or several as named tables [zip.<name>]."""
    sample: Sample | None = None
    """One more axis of sampled points."""
    report: Report = Field(default_factory=Report)
    """What the plots show."""

    @model_validator(mode="after")
    def _zip_groups(self) -> SweepFile:
        for group, table in self.zip_groups().items():
            where = f"zip.{group}" if group else "zip"
            for key, values in table.items():
                _check_rule(f"{where}.{key}", values, _value_list)
            lengths = {len(v) for v in table.values()}
            if len(lengths) > 1:
                raise rule_error(where, {k: len(v) for k, v in table.items()}, "zipped arrays must have equal lengths")
        if self.controllers is not None and len(set(self.controllers)) != len(self.controllers):
            raise rule_error("controllers", list(self.controllers), "names a controller twice")
        return self

    def zip_groups(self) -> dict[str, dict[str, Any]]:
        """The zipped axes by group name ("" for a plain [zip] table of arrays)."""
        zipped = self.zipped
        if zipped and all(isinstance(v, dict) for v in zipped.values()):
            return {group: table for group, table in zipped.items() if table}
        return {"": zipped} if zipped else {}


def _check_rule(key: str, value: Any, check: Callable[[Any], Any]) -> None:
    """``check(value)``, its rule error reported at ``key`` (relative to the sweep file)."""
    try:
        check(value)
    except PydanticCustomError as error:
        raise rule_error(key, value, error.context["message"]) from None  # type: ignore[index]


@dataclass(frozen=True)
class Sweep:
    """A loaded, validated sweep file (see the module docstring)."""

    file: FsPath
    base: Scenario
    controllers: tuple[str, ...]
    seeds: int
    vary_terrain: bool
    max_time_s: float | None
    axes: tuple[str, ...]
    cells: tuple[Cell, ...]
    report: Report = field(default_factory=Report)
    groups: tuple[tuple[str, ...], ...] = ()
    metrics_from: str = "truth"

    def root_seed(self, seed: int) -> int:
        """Root seed of seed index ``seed`` (the base's, or one per seed with ``vary_terrain``)."""
        return seeding.run_seed(self.base.seed, seed) if self.vary_terrain else self.base.seed

    def run_index(self, seed: int) -> int:
        """Run index within the root seed of seed index ``seed``."""
        return 0 if self.vary_terrain else seed

    def describe(self) -> dict[str, Any]:
        """What identifies the sweep's runs (written to ``sweep.json``, compared on a restart)."""
        base = os.path.relpath(self.base.file.resolve(), self.file.resolve().parent)  # however the files were named
        return {"base": base, "controllers": list(self.controllers), "seeds": self.seeds,
                "vary_terrain": self.vary_terrain, "max_time_s": self.max_time_s,
                **({"metrics_from": self.metrics_from} if self.metrics_from != "truth" else {}),
                "axes": list(self.axes),
                "groups": [list(g) for g in self.groups],
                "cells": [{"cell": c.name, "values": c.values, "overrides": c.overrides} for c in self.cells]}


def _resolve_base(file: str, value: str) -> FsPath:
    for candidate in (FsPath(file).parent / value, SCENARIOS_DIR / value, SCENARIOS_DIR / f"{value}.toml"):
        if candidate.is_file():
            return candidate
    raise ScenarioError(file, "base", value, "no such scenario file (relative to the sweep file) or shipped scenario")


def _expand(key: str, base: Scenario) -> list[str]:
    """``controllers.*.<param>`` → one key per controller of the base scenario; other keys as they are."""
    if key.startswith("controllers.*."):
        return [f"controllers.{name}.{key.removeprefix('controllers.*.')}" for name in base.controller_names]
    return [key]


def _sample_axis(sample: Sample) -> tuple[list[str], list[tuple[Any, ...]]]:
    """Keys and points of the ``[sample]`` axis (a Latin hypercube or uniform random points over ranges)."""
    n, lows, highs = sample.n, [b[0] for b in sample.ranges.values()], [b[1] for b in sample.ranges.values()]
    rng = np.random.default_rng(sample.seed)
    d = len(lows)
    if sample.kind == "lhs":  # one point in each of n equal strata per dimension, strata paired at random (McKay 1979)
        unit = (np.stack([rng.permutation(n) for _ in range(d)], axis=1) + rng.random((n, d))) / n
    else:
        unit = rng.random((n, d))
    points = np.asarray(lows) + unit * (np.asarray(highs) - np.asarray(lows))
    return list(sample.ranges), [tuple(float(v) for v in row) for row in points]


def validate_sweep_data(data: Any, file: str) -> SweepFile:
    """``data`` (a parsed sweep file) validated against :class:`SweepFile`.

    Raises:
        ScenarioError: the first problem, one line naming ``file``, the key and the value.
    """
    try:
        return SweepFile.model_validate(data)
    except ValidationError as error:
        raise validation_error(file, data, error) from None


def load_sweep(path: str | FsPath) -> Sweep:
    """Load a sweep file (or a shipped one, ``scenarios/sweeps/<name>.toml``, by name) and validate every cell.

    Raises:
        ScenarioError: one line naming the sweep file, the key and the value.
    """
    file = str(path)
    shipped = SCENARIOS_DIR / "sweeps" / f"{path}.toml"
    if not FsPath(file).exists() and shipped.is_file():  # a shipped sweep by name: "roughness"
        file = str(shipped)
    data = read_toml(file, "sweep")
    spec = validate_sweep_data(data, file)
    base_file = _resolve_base(file, spec.base)
    try:
        base = load_scenario(base_file)
    except ScenarioError as exc:
        raise ScenarioError(file, f"base ({exc.file})", exc.value, f"{exc.key}: {exc.message}" if exc.key
                            else exc.message) from None
    # a "module:Class" or an installed plug-in that the base scenario lacks is added to it, as by `run --controllers`
    base, controllers = with_controllers(base, list(spec.controllers or base.controller_names), source=file)

    fixed = spec.fixed
    # Each axis: the keys it sets (one, or several zipped) and its points (a tuple of values per point).
    axes: list[tuple[list[str], list[tuple[Any, ...]]]] = [([key], [(v,) for v in values])
                                                           for key, values in spec.axes.items()]
    axes += [(list(table), list(zip(*table.values(), strict=True))) for table in spec.zip_groups().values()]
    if spec.sample is not None:
        axes.append(_sample_axis(spec.sample))
    axis_keys = [key for keys, _ in axes for key in keys]
    for section, keys in (("set", list(fixed)), ("axes", axis_keys)):
        for key in keys:
            controller = key.split(".")[1] if key.startswith("controllers.") and key.count(".") >= 2 else None
            if controller not in (None, "*") and controller not in base.controller_names:
                raise ScenarioError(file, f"{section}.{key}", fixed.get(key, _MISSING_VALUE),
                                    f"controller {controller!r} is not configured in the base scenario "
                                    f"{base_file.name}; it has {', '.join(base.controller_names)}")
    for key in axis_keys:
        if key in fixed:
            raise ScenarioError(file, f"set.{key}", fixed[key], "is also an axis")
    if len(set(axis_keys)) != len(axis_keys):
        raise ScenarioError(file, "axes", axis_keys, "a key is varied twice")
    n_cells = math.prod(len(points) for _, points in axes)
    if n_cells > MAX_CELLS or n_cells * spec.seeds * len(controllers) > MAX_RUNS_PER_SWEEP:
        raise ScenarioError(file, "axes", n_cells, f"too many cells × seeds × controllers "
                                                   f"(at most {MAX_CELLS} cells, {MAX_RUNS_PER_SWEEP} runs)")

    cells = []
    for index, combination in enumerate(itertools.product(*(points for _, points in axes))):
        values = {key: value for (keys, _), point in zip(axes, combination, strict=True)
                  for key, value in zip(keys, point, strict=True)}
        overrides = {expanded: value for key, value in {**fixed, **values}.items()
                     for expanded in _expand(key, base)}
        cells.append(Cell(index, values, overrides, with_overrides(base, overrides, source=file)))
    report = _resolve_report(file, spec.report, axis_keys, controllers)
    return Sweep(file=FsPath(file), base=base, controllers=tuple(controllers), seeds=spec.seeds,
                 vary_terrain=spec.vary_terrain, max_time_s=spec.max_time_s, metrics_from=spec.metrics_from,
                 axes=tuple(axis_keys),
                 cells=tuple(cells), report=report, groups=tuple(tuple(keys) for keys, _ in axes))


def _resolve_report(file: str, report: Report, axis_keys: Sequence[str], controllers: Sequence[str]) -> Report:
    """``[report]`` with its defaults taken from the sweep (its first two axes, its first controller), checked
    against them."""
    axes = report.axes if report.axes is not None else tuple(axis_keys[:2])
    if any(a not in axis_keys for a in axes):
        raise ScenarioError(file, "report.axes", list(axes), f"must be one or two of the sweep's axes: "
                                                             f"{', '.join(axis_keys) or '(none)'}")
    baseline = report.baseline if report.baseline is not None else controllers[0]
    if baseline not in controllers:
        raise ScenarioError(file, "report.baseline", baseline, f"must be one of {', '.join(controllers)}")
    return report.model_copy(update={"axes": axes, "baseline": baseline})


# ---------------------------------------------------------------------------------------------------------------
# One run of a sweep (in a worker)
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepTask:
    """One (cell, controller, seed): picklable; the worker builds everything from ``run``."""

    cell: str
    seed: int
    run: RunTask
    metrics_from: str = "truth"


def region_boundaries_along(path: Any, terrain_spec: Any) -> np.ndarray:
    """Arc lengths [m] where the course enters or leaves one of the terrain's material regions, sorted (empty
    without regions). Taken from the regions' geometry, so a region of the base material still marks a boundary
    (the no-transition reference of a transition study)."""
    regions = getattr(terrain_spec, "regions", ()) if terrain_spec is not None else ()
    xy, s = path.points_xy, path.s_m
    found: list[float] = []
    for region in regions:
        inside = region.mask(xy[:, 0], xy[:, 1]).astype(np.int8)
        changes = np.flatnonzero(np.diff(inside) != 0)
        found.extend(0.5 * (s[changes] + s[changes + 1]))
    return np.sort(np.asarray(found, dtype=float))


def transition_response(time_s: np.ndarray, s_m: np.ndarray, cross_track_m: np.ndarray, boundary_s_m: float,
                        end_s_m: float = math.inf, tolerance_m: float = RECOVERY_TOLERANCE_M) -> tuple[float, float]:
    """Peak |y_e| [m] after the vehicle reaches ``boundary_s_m`` (until ``end_s_m``, the next boundary), and the
    recovery time [s]: from that moment until |y_e| stays within ``tolerance_m`` for the rest of that stretch
    (0 if it never leaves it; NaN if it is outside at the stretch's last sample, or the boundary is never reached).
    """
    reached = np.flatnonzero(s_m >= boundary_s_m)
    if len(reached) == 0:
        return math.nan, math.nan
    start = int(reached[0])
    beyond = np.flatnonzero(s_m[start:] >= end_s_m)
    stop = start + int(beyond[0]) if len(beyond) else len(s_m)
    error = np.abs(cross_track_m[start:stop])
    peak = float(np.max(error))
    outside = np.flatnonzero(error > tolerance_m)
    if len(outside) == 0:
        return peak, 0.0
    last = int(outside[-1])
    if last == len(error) - 1:
        return peak, math.nan
    return peak, float(time_s[start + last + 1] - time_s[start])


def run_sweep_task(task: SweepTask) -> dict[str, Any]:
    """Run one (cell, controller, seed) and reduce it to its record (status, reason, metrics)."""
    from tracksim.core.metrics import as_navigated, summarize

    result = run_task(task.run)
    scenario = task.run.scenario
    if task.metrics_from == "navigation" and len(result.trajectory):
        result = as_navigated(result, scenario_world(scenario, task.run.root_seed).course)
    record: dict[str, Any] = {"cell": task.cell, "controller": result.controller, "seed": task.seed,
                              "run_seed": result.seed, "status": result.status, "reason": result.reason}
    metrics = dict.fromkeys(RUN_METRICS, math.nan)
    trajectory = result.trajectory
    if len(trajectory) >= 2:
        path = scenario_world(scenario, task.run.root_seed).course
        row = summarize([result], path, scenario.metrics)
        for name in ("cross_track_mrms_m", "heading_mrms_rad", "max_abs_cross_track_m"):
            metrics[name] = float(row[name])
        boundaries = region_boundaries_along(path, scenario.terrain)
        if len(boundaries):
            end = float(boundaries[1]) if len(boundaries) > 1 else math.inf
            peak, recovery = transition_response(trajectory["time_s"], trajectory["s_m"],
                                                 trajectory["cross_track_error_m"], float(boundaries[0]), end)
            metrics.update(transition_s_m=float(boundaries[0]), transition_peak_cross_track_m=peak,
                           transition_recovery_s=recovery)
    if result.time_to_finish_s is not None:
        metrics["time_to_finish_s"] = float(result.time_to_finish_s)
    record.update(metrics)
    return record


# ---------------------------------------------------------------------------------------------------------------
# Running a sweep
# ---------------------------------------------------------------------------------------------------------------


class SweepOutputError(ValueError):
    """``--out`` holds the runs of a different sweep."""


def record_path(out: FsPath, cell: str, controller: str, seed: int) -> FsPath:
    return out / "runs" / cell / f"{controller}-seed{seed}.json"


def read_record(path: FsPath) -> dict[str, Any] | None:
    """A run's record, or None if it is missing or unreadable (then the run is done again)."""
    try:
        with path.open(encoding="utf-8") as handle:
            record = json.load(handle)
    except (OSError, ValueError):
        return None
    return {k: (math.nan if v is None and k not in ("reason",) else v) for k, v in record.items()}


def sweep_tasks(sweep: Sweep) -> list[SweepTask]:
    """Every (cell, controller, seed), cell-major, then seed, then controller (the table's order)."""
    return [SweepTask(cell.name, seed, RunTask(cell.scenario, controller, sweep.run_index(seed),
                                               sweep.root_seed(seed), sweep.max_time_s), sweep.metrics_from)
            for cell in sweep.cells for seed in range(sweep.seeds) for controller in sweep.controllers]


def prepare_output(sweep: Sweep, out: FsPath) -> None:
    """Create ``out`` with ``sweep.toml`` and ``sweep.json``, or check that it holds this same sweep.

    Raises:
        SweepOutputError: ``out`` holds another sweep's runs.
    """
    from tracksim.output.files import write_json, write_text_atomic

    described = json.loads(json.dumps(sweep.describe(), default=_json_default))
    existing = out / "sweep.json"
    if existing.exists():
        try:
            previous = json.loads(existing.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            previous = None
        if previous != described:
            raise SweepOutputError(f"{out}: holds the runs of a different sweep (its sweep.json differs from "
                                   f"{sweep.file}); choose another --out")
    elif (out / "runs").exists():
        raise SweepOutputError(f"{out}: has a runs/ directory but no sweep.json; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "sweep.toml", sweep.file.read_text(encoding="utf-8"))
    write_json(existing, described)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


def run_sweep(sweep: Sweep, out: str | FsPath, *, workers: int = 1, backend: str = "local",
              address: str | None = None, progress: bool = True,
              on_record: Callable[[dict[str, Any]], None] | None = None,
              run_missing: bool = True, threads: int = 1) -> list[dict[str, Any]]:
    """Run what is missing of ``sweep`` into ``out`` and return every record, in table order.

    Each record also names the commit it was computed at (``git``), so that a sweep continued after the code
    changed can say so (:func:`records_from_other_commits`).

    Args:
        sweep: A loaded sweep.
        out: Output directory; records already in it are kept and not run again.
        workers: Processes (local) or CPUs of the local Ray instance.
        backend: ``"local"`` or ``"ray"`` (``tracksim.execution.pool``).
        address: An existing Ray cluster.
        progress: A progress bar on stderr when it is a terminal (runs done / total, ETA).
        on_record: Called with each newly written record.
        run_missing: False: run nothing, return the records already written (a look at an unfinished sweep).
        threads: Runs each local process runs at once on threads (``tracksim.execution.pool``; same results).

    Raises:
        SweepOutputError: ``out`` holds another sweep.
        BackendError: the backend cannot be used.
    """
    from tracksim.execution.pool import progress_bar, run_parallel
    from tracksim.output.files import write_json

    out_dir = FsPath(out)
    prepare_output(sweep, out_dir)
    tasks = sweep_tasks(sweep)
    records: list[dict[str, Any] | None] = []
    for task in tasks:
        records.append(read_record(record_path(out_dir, task.cell, task.run.controller, task.seed)))
    missing = [i for i, record in enumerate(records) if record is None] if run_missing else []
    # Run seed-major (seed 0 of every cell and controller, then seed 1, ...): a sweep stopped early has the same
    # number of seeds in every cell, so its table and plots (--report-only) cover the whole design.
    missing.sort(key=lambda i: (tasks[i].seed, i))
    produced_by = provenance()
    bar = progress_bar(total=len(tasks), initial=len(tasks) - len(missing), unit="run", file=sys.stderr,
                       dynamic_ncols=True, disable=not (progress and sys.stderr.isatty()), smoothing=0.1)
    try:
        for i, record in run_parallel(run_sweep_task, [tasks[i] for i in missing], workers=workers,
                                      backend=backend, address=address, threads=threads):
            task = tasks[missing[i]]
            record |= produced_by
            write_json(record_path(out_dir, task.cell, task.run.controller, task.seed), record)
            records[missing[i]] = read_record(record_path(out_dir, task.cell, task.run.controller, task.seed))
            if on_record is not None:
                on_record(record)
            bar.update(1)
    finally:
        bar.close()
    return [r for r in records if r is not None]


def records_from_other_commits(records: Sequence[Mapping[str, Any]]) -> int:
    """How many records were computed at another (or an unknown) commit than this checkout's."""
    commit = git_hash()
    return sum(r.get("git") != commit for r in records)
