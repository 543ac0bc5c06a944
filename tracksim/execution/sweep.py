"""Sweeps: one base scenario, what varies by the scenario's dotted keys, and every (cell, controller, seed) run once.

A sweep file (TOML)::

    base = "sand-straight-2m.toml"          # relative to the sweep file, or the name of a shipped scenario
    controllers = ["morin", "adrc", "hbz"]   # optional: default = the base scenario's
    seeds = 5                                # runs per cell and controller
    vary_terrain = false                     # true: seed k also draws a new terrain (see below)
    max_time_s = 60.0                        # optional cap on each run's simulated time [s]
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
from typing import Any

import numpy as np

from tracksim.core import seeding
from tracksim.execution.runner import RunTask, git_hash, run_task, scenario_world
from tracksim.execution.sweep_results import RUN_METRICS, metric_names
from tracksim.scenario import (
    SCENARIOS_DIR,
    Scenario,
    ScenarioError,
    load_scenario,
    with_controllers,
    with_overrides,
)
from tracksim.scenario.load import read_toml

__all__ = ["Cell", "Sweep", "SweepTask", "load_sweep", "run_sweep", "run_sweep_task", "with_overrides",
           "RUN_METRICS", "MAX_CELLS"]

_SWEEP_KEYS = ("base", "controllers", "seeds", "vary_terrain", "max_time_s", "set", "axes", "zip", "sample",
               "report")
_MISSING_VALUE: Any = ScenarioError("", "").value  # the loader's "no value to show"
_SAMPLE_KEYS = ("kind", "n", "seed", "ranges")
_REPORT_KEYS = ("metric", "axes", "baseline")
SAMPLE_KINDS = ("lhs", "random")
#: Most cells × controllers × seeds in one sweep (one record file each).
MAX_RUNS_PER_SWEEP = 100_000
MAX_CELLS = 10_000
MAX_SEEDS = 1000
#: A run has recovered from a transition once |y_e| stays within this [m].
RECOVERY_TOLERANCE_M = 0.1


# ---------------------------------------------------------------------------------------------------------------
# Overrides by dotted key
# ---------------------------------------------------------------------------------------------------------------

# The one implementation lives with the loader; sweeps use it (and re-export it for their callers).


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


@dataclass(frozen=True)
class Report:
    """What the sweep's plots show: ``metric`` over two ``axes``, other controllers against ``baseline``."""

    metric: str = "cross_track_mrms_m"
    axes: tuple[str, ...] = ()
    baseline: str | None = None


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
                "vary_terrain": self.vary_terrain, "max_time_s": self.max_time_s, "axes": list(self.axes),
                "groups": [list(g) for g in self.groups],
                "cells": [{"cell": c.name, "values": c.values, "overrides": c.overrides} for c in self.cells]}


def _resolve_base(file: str, value: Any) -> FsPath:
    if not isinstance(value, str) or not value:
        raise ScenarioError(file, "base", value, "must be a scenario file name")
    for candidate in (FsPath(file).parent / value, SCENARIOS_DIR / value, SCENARIOS_DIR / f"{value}.toml"):
        if candidate.is_file():
            return candidate
    raise ScenarioError(file, "base", value, "no such scenario file (relative to the sweep file) or shipped scenario")


def _value_list(file: str, key: str, values: Any) -> list[Any]:
    if not isinstance(values, list) or not values:
        raise ScenarioError(file, key, values, "must be a non-empty array of values")
    return values


def _expand(key: str, base: Scenario) -> list[str]:
    """``controllers.*.<param>`` → one key per controller of the base scenario; other keys as they are."""
    if key.startswith("controllers.*."):
        return [f"controllers.{name}.{key.removeprefix('controllers.*.')}" for name in base.controller_names]
    return [key]


def _check_table(file: str, name: str, table: Any, known: Sequence[str]) -> None:
    if not isinstance(table, dict):
        raise ScenarioError(file, name, table, "must be a table")
    for key in table:
        if key not in known:
            raise ScenarioError(file, f"{name}.{key}", table[key], f"unknown key; known: {', '.join(known)}")


def _sample_axis(file: str, table: Any) -> tuple[list[str], list[tuple[Any, ...]]]:
    """Keys and points of the ``[sample]`` axis (a Latin hypercube or uniform random points over ranges)."""
    _check_table(file, "sample", table, _SAMPLE_KEYS)
    kind = table.get("kind", "lhs")
    if kind not in SAMPLE_KINDS:
        raise ScenarioError(file, "sample.kind", kind, f"must be one of {', '.join(SAMPLE_KINDS)}")
    n = table.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_CELLS:
        raise ScenarioError(file, "sample.n", n if n is not None else "(missing)",
                            f"must be an integer in [1, {MAX_CELLS}]")
    seed = table.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(file, "sample.seed", seed, "must be an integer ≥ 0")
    ranges = table.get("ranges")
    if not isinstance(ranges, dict) or not ranges:
        raise ScenarioError(file, "sample.ranges", ranges if ranges is not None else "(missing)",
                            'must be a table {"dotted.key" = [low, high], ...}')
    lows, highs = [], []
    for key, bounds in ranges.items():
        ok = (isinstance(bounds, list) and len(bounds) == 2
              and all(isinstance(b, int | float) and not isinstance(b, bool) and math.isfinite(b) for b in bounds)
              and bounds[0] < bounds[1])
        if not ok:
            raise ScenarioError(file, f"sample.ranges.{key}", bounds, "must be [low, high] with low < high")
        lows.append(float(bounds[0]))
        highs.append(float(bounds[1]))
    rng = np.random.default_rng(seed)
    d = len(lows)
    if kind == "lhs":  # one point in each of n equal strata per dimension, strata paired at random (McKay 1979)
        unit = (np.stack([rng.permutation(n) for _ in range(d)], axis=1) + rng.random((n, d))) / n
    else:
        unit = rng.random((n, d))
    points = np.asarray(lows) + unit * (np.asarray(highs) - np.asarray(lows))
    return list(ranges), [tuple(float(v) for v in row) for row in points]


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
    for key in data:
        if key not in _SWEEP_KEYS:
            raise ScenarioError(file, key, data[key], f"unknown key; known: {', '.join(_SWEEP_KEYS)}")
    if "base" not in data:
        raise ScenarioError(file, "base", message="required key is missing (the base scenario file)")
    base_file = _resolve_base(file, data["base"])
    try:
        base = load_scenario(base_file)
    except ScenarioError as exc:
        raise ScenarioError(file, f"base ({exc.file})", exc.value, f"{exc.key}: {exc.message}" if exc.key
                            else exc.message) from None

    seeds = data.get("seeds", 1)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_SEEDS:
        raise ScenarioError(file, "seeds", seeds, f"must be an integer in [1, {MAX_SEEDS}]")
    vary_terrain = data.get("vary_terrain", False)
    if not isinstance(vary_terrain, bool):
        raise ScenarioError(file, "vary_terrain", vary_terrain, "must be true or false")
    max_time_s = data.get("max_time_s")
    if max_time_s is not None and (isinstance(max_time_s, bool) or not isinstance(max_time_s, int | float)
                                   or not 0 < max_time_s < math.inf):
        raise ScenarioError(file, "max_time_s", max_time_s, "must be a finite number > 0 [s]")
    controllers = data.get("controllers", list(base.controller_names))
    if not isinstance(controllers, list) or not controllers or not all(isinstance(c, str) for c in controllers):
        raise ScenarioError(file, "controllers", controllers, "must be a non-empty array of controller names")
    if len(set(controllers)) != len(controllers):
        raise ScenarioError(file, "controllers", controllers, "names a controller twice")
    # a "module:Class" or an installed plug-in that the base scenario lacks is added to it, as by `run --controllers`
    base, controllers = with_controllers(base, controllers, source=file)

    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        raise ScenarioError(file, "set", fixed, 'must be a table {"dotted.key" = value, ...}')
    # Each axis: the keys it sets (one, or several zipped) and its points (a tuple of values per point).
    axes: list[tuple[list[str], list[tuple[Any, ...]]]] = []
    grid = data.get("axes", {})
    if not isinstance(grid, dict):
        raise ScenarioError(file, "axes", grid, 'must be a table {"dotted.key" = [values], ...}')
    for key, values in grid.items():
        axes.append(([key], [(v,) for v in _value_list(file, f"axes.{key}", values)]))
    zipped = data.get("zip", {})
    if not isinstance(zipped, dict):
        raise ScenarioError(file, "zip", zipped, 'must be a table {"dotted.key" = [values], ...}')
    groups = zipped if zipped and all(isinstance(v, dict) for v in zipped.values()) else {"": zipped}
    for group, table in groups.items():
        if not table:
            continue
        where = f"zip.{group}" if group else "zip"
        lists = {key: _value_list(file, f"{where}.{key}", values) for key, values in table.items()}
        lengths = {len(v) for v in lists.values()}
        if len(lengths) > 1:
            raise ScenarioError(file, where, {k: len(v) for k, v in lists.items()},
                                "zipped arrays must have equal lengths")
        axes.append((list(lists), list(zip(*lists.values(), strict=True))))
    if "sample" in data:
        axes.append(_sample_axis(file, data["sample"]))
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
    if n_cells > MAX_CELLS or n_cells * seeds * len(controllers) > MAX_RUNS_PER_SWEEP:
        raise ScenarioError(file, "axes", n_cells, f"too many cells × seeds × controllers "
                                                   f"(at most {MAX_CELLS} cells, {MAX_RUNS_PER_SWEEP} runs)")

    cells = []
    for index, combination in enumerate(itertools.product(*(points for _, points in axes))):
        values = {key: value for (keys, _), point in zip(axes, combination, strict=True)
                  for key, value in zip(keys, point, strict=True)}
        overrides = {expanded: value for key, value in {**fixed, **values}.items()
                     for expanded in _expand(key, base)}
        cells.append(Cell(index, values, overrides, with_overrides(base, overrides, source=file)))
    report = _load_report(file, data.get("report", {}), axis_keys, controllers)
    return Sweep(file=FsPath(file), base=base, controllers=tuple(controllers), seeds=seeds, vary_terrain=vary_terrain,
                 max_time_s=None if max_time_s is None else float(max_time_s), axes=tuple(axis_keys),
                 cells=tuple(cells), report=report, groups=tuple(tuple(keys) for keys, _ in axes))


def _load_report(file: str, table: Any, axis_keys: Sequence[str], controllers: Sequence[str]) -> Report:
    _check_table(file, "report", table, _REPORT_KEYS)
    metric = table.get("metric", "cross_track_mrms_m")
    if metric not in metric_names():
        raise ScenarioError(file, "report.metric", metric, f"must be one of {', '.join(metric_names())}")
    axes = table.get("axes", list(axis_keys[:2]))
    if not isinstance(axes, list) or len(axes) > 2 or any(a not in axis_keys for a in axes):
        raise ScenarioError(file, "report.axes", axes, f"must be one or two of the sweep's axes: "
                                                       f"{', '.join(axis_keys) or '(none)'}")
    baseline = table.get("baseline", controllers[0])
    if baseline not in controllers:
        raise ScenarioError(file, "report.baseline", baseline, f"must be one of {', '.join(controllers)}")
    return Report(metric=metric, axes=tuple(axes), baseline=baseline)


# ---------------------------------------------------------------------------------------------------------------
# One run of a sweep (in a worker)
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepTask:
    """One (cell, controller, seed): picklable; the worker builds everything from ``run``."""

    cell: str
    seed: int
    run: RunTask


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
    from tracksim.core.metrics import summarize

    result = run_task(task.run)
    scenario = task.run.scenario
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
                                               sweep.root_seed(seed), sweep.max_time_s))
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
              run_missing: bool = True) -> list[dict[str, Any]]:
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
    commit = git_hash()
    bar = progress_bar(total=len(tasks), initial=len(tasks) - len(missing), unit="run", file=sys.stderr,
                       dynamic_ncols=True, disable=not (progress and sys.stderr.isatty()), smoothing=0.1)
    try:
        for i, record in run_parallel(run_sweep_task, [tasks[i] for i in missing], workers=workers,
                                      backend=backend, address=address):
            task = tasks[missing[i]]
            record["git"] = commit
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
