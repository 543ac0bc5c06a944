"""Run a loaded scenario: every selected controller × k runs, results written as each run finishes.

Randomness: run i of the scenario gets the seed ``tracksim.core.seeding.run_seeds(seed, k)[i]`` (children of
``np.random.SeedSequence(seed)``), the same for every controller, so the controllers of one run see the same
sensor-noise realisation and the same start perturbation (common random numbers) and a run can be replayed
from the seed in its results. The terrain is built once per scenario from its own child of the root seed (the
runs repeat one course, as in the paper's field tests). Same seed → bit-identical results.

Failure isolation: a run whose plant diverges or whose controller raises ends as ``diverged``/``error`` with the
reason (``tracksim.core.sim.run_closed_loop``); an exception while building a run is caught here the same way. The
other runs go on. On KeyboardInterrupt the summary of the finished runs is written, the Rerun recording is
closed (a readable ``.rrd``) and the interrupt is re-raised.

Output directory::

    meta.json           scenario file, seed, runs, controllers, git hash, versions, per-run status
    scenario.toml       copy of the scenario file
    summary.csv         one row per controller (tracksim.core.metrics.summarize over the metric window, eq. 72)
    runs/*.csv          time series of each run; runs/index.csv: status and reason of each run
    recording.rrd       Rerun recording (unless rerun is off)
    *.png               plots (tracksim.output.plots)
"""

from __future__ import annotations

import dataclasses
import pickle
import platform
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from tracksim.core import seeding
from tracksim.core.seeding import run_seeds
from tracksim.core.trajectory import STANDARD_COLUMNS, RunResult, Trajectory
from tracksim.output.files import (
    write_json,
    write_run_csv,
    write_runs_index,
    write_summary,
    write_trajectories_geojson,
)
from tracksim.scenario import Scenario, ScenarioError, schema
from tracksim.scenario.load import check_option

if TYPE_CHECKING:
    from tracksim.output.recording import VehicleGeometry

__all__ = ["RunChain", "RunTask", "run_chain", "run_task", "shares_ruts", "World", "scenario_world",
           "run_scenario", "summary_rows", "select_controllers", "TERRAIN_SPAWN_KEY", "loop_config",
           "build_terrain", "build_plant", "initial_pose", "clear_caches"]

#: Spawn key of the terrain's SeedSequence child; run seeds use keys 0 … k−1.
TERRAIN_SPAWN_KEY = 2**20
_INITIAL_SPAWN_KEY = 1


def select_controllers(scenario: Scenario, names: Sequence[str] | None) -> list[Any]:
    """The scenario's controller specs, restricted to ``names`` (in the scenario's order) if given.

    Raises:
        ScenarioError: a name that the scenario does not configure.
    """
    if not names:
        return list(scenario.controllers)
    configured = scenario.controller_names
    for name in names:
        if name not in configured:
            raise ScenarioError(scenario.file, "controllers", name,
                                f"not configured in this scenario; it has {', '.join(configured)}")
    return [c for c in scenario.controllers if c.name in names]


def summary_rows(results: Sequence[RunResult], path: Any, window: Any = None) -> list[dict[str, Any]]:
    """One :func:`tracksim.core.metrics.summarize` row per controller, in order of first appearance."""
    from tracksim.core.metrics import summarize

    by_controller: dict[str, list[RunResult]] = {}
    for result in results:
        by_controller.setdefault(result.controller, []).append(result)
    rows = []
    for group in by_controller.values():
        with_data = [r for r in group if len(r.trajectory) >= 2]
        if with_data:
            row = summarize(with_data, path, window)
            row["runs"] = len(group)
            row["status"] = ", ".join(sorted({r.status for r in group}))
        else:
            row = {"controller": group[0].controller, "runs": len(group), "finished": 0,
                   "status": ", ".join(sorted({r.status for r in group}))}
        rows.append(row)
    return rows


def _empty_trajectory() -> Trajectory:
    return Trajectory({name: np.zeros(0) for name in STANDARD_COLUMNS})


def git_hash() -> str | None:
    """The checkout's commit, ``-dirty`` with uncommitted changes to tracked files; None outside git."""
    repo = FsPath(__file__).resolve().parents[2]
    try:
        out = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True, timeout=5, check=False)
    return out.stdout.strip() + ("-dirty" if dirty.returncode == 0 and dirty.stdout.strip() else "")


def _versions() -> dict[str, str]:
    from importlib import metadata

    versions = {"python": platform.python_version()}
    for package in ("tracksim", "numpy", "scipy", "mujoco", "dm-control", "filterpy", "rerun-sdk", "matplotlib"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            continue
    return versions


def _progress_bar(total: int, enabled: bool) -> Any:
    from tracksim.execution.pool import progress_bar

    return progress_bar(total=total, unit="run", file=sys.stderr, disable=not (enabled and sys.stderr.isatty()),
                dynamic_ncols=True, leave=False)


def loop_config(scenario: Scenario, max_time_s: float | None = None) -> Any:
    """The scenario's :class:`tracksim.core.sim.LoopConfig`, its timeout capped at ``max_time_s`` [s] if given."""
    from tracksim.core.sim import LoopConfig

    timeout_s = scenario.stop.timeout_s if max_time_s is None else min(scenario.stop.timeout_s, max_time_s)
    return LoopConfig(control_rate_hz=scenario.control.rate_hz, timeout_s=timeout_s,
                      finish_tolerance_m=scenario.stop.finish_tolerance_m,
                      max_cross_track_m=scenario.stop.max_cross_track_m)


def build_terrain(scenario: Scenario, root_seed: int) -> Any:
    """The scenario's terrain (the same for every run): heights from the root seed's own SeedSequence child, ISO 8608
    roughness from the ``roughness`` source stream."""
    return scenario.build_terrain(
        np.random.default_rng(np.random.SeedSequence(root_seed, spawn_key=(TERRAIN_SPAWN_KEY,))),
        seeding.source_rng(root_seed, "roughness"))


class World(NamedTuple):
    """What every run of a scenario under one root seed shares.

    Attributes:
        course: The reference path (``tracksim.core.paths.Course``).
        terrain: The terrain (MuJoCo), else None.
        soil: The soil random field of ``[terrain.soil_variation]``
            (``tracksim.physics.soil_variation.SoilField``), else None.
    """

    course: Any
    terrain: Any
    soil: Any


def build_plant(scenario: Scenario, world: World, run_seed: int) -> Any:
    """A fresh plant for the run with seed ``run_seed`` in ``world`` (drive errors from the run's own stream)."""
    return scenario.build_plant(world.terrain, soil=world.soil, rng=seeding.source_rng(run_seed, "drive-errors"))


def initial_pose(scenario: Scenario, path: Any, run_seed: int) -> np.ndarray:
    """Start pose (x [m], y [m], yaw [rad]) of the run with seed ``run_seed`` (its own SeedSequence child)."""
    return scenario.initial_pose(
        path, np.random.default_rng(np.random.SeedSequence(run_seed, spawn_key=(_INITIAL_SPAWN_KEY,))))


def vehicle_geometry(scenario: Scenario) -> VehicleGeometry:
    """What to draw of the vehicle in Rerun: the MuJoCo vehicle's geoms, or the default boxes at the gauge."""
    from tracksim.output.recording import VehicleGeometry
    from tracksim.physics.vehicle import visual_geoms

    p = scenario.vehicle_params
    if p is None:
        return VehicleGeometry(gauge_m=scenario.track_gauge_m)
    hull_bottom, hull_top = p.hull_z_extent_m
    return VehicleGeometry(
        hull_half_size_m=(0.5 * p.hull_length_m, 0.5 * p.hull_width_m, 0.5 * (hull_top - hull_bottom)),
        hull_center_z_m=0.5 * (hull_top + hull_bottom),
        track_half_length_m=0.5 * p.contact_length_m + p.roller_radius_m, track_half_width_m=0.5 * p.track_width_m,
        track_half_height_m=p.roller_radius_m, track_center_z_m=-p.com_height_m + p.roller_radius_m,
        gauge_m=p.gauge_m, parts=tuple(visual_geoms(p)))


def run_scenario(
    scenario: Scenario,
    out_dir: str | FsPath,
    rerun_mode: str = "save",
    controllers: Sequence[str] | None = None,
    runs: int | None = None,
    seed: int | None = None,
    progress: bool = True,
    max_time_s: float | None = None,
    *,
    rerun_url: str | None = None,
    plots: bool = True,
    on_run: Callable[[RunResult], None] | None = None,
    workers: int = 1,
    record_contacts: bool = False,
    threads: int = 1,
) -> list[RunResult]:
    """Run every selected controller ``runs`` times on the scenario and write the results to ``out_dir``.

    Args:
        scenario: A loaded scenario.
        out_dir: Output directory (created).
        rerun_mode: ``"save"``, ``"spawn"``, ``"connect"`` or ``"off"`` (see ``tracksim.output.recording.RerunLog``).
        controllers: Subset of the scenario's controllers to run (default: all).
        runs: Number of runs k (default: the scenario's).
        seed: Root seed (default: the scenario's).
        progress: Show a progress bar on stderr (only if it is a terminal).
        max_time_s: Cap on the simulated time of each run [s] (shortens a scenario for tests).
        rerun_url: gRPC URL for ``rerun_mode="connect"``.
        plots: Write the PNG plots at the end.
        on_run: Called with each result, in task order.
        workers: Processes to run the runs in (``tracksim.execution.pool``); 1 runs them in this process.
            Results and files are the same for any number (with shared ruts, one controller's runs are one task).
        record_contacts: Keep the pad contact forces of each run for the recording (arrows under
            ``<run>/contacts``; :data:`tracksim.core.sim.CONTACT_LOG_PERIOD_S`).
        threads: Runs (chains) each process runs at once on threads (``tracksim.execution.pool``); same results.

    Returns:
        The results in the order run (run-major: run 0 of every controller, then run 1, ...).

    Raises:
        ScenarioError: ``controllers`` names one the scenario does not configure, or ``runs``/``seed`` invalid.
        KeyboardInterrupt: after writing what finished.
    """
    from tracksim.execution.pool import run_parallel
    from tracksim.output.recording import RerunLog

    specs = select_controllers(scenario, controllers)
    n_runs = scenario.runs if runs is None else runs
    root_seed = scenario.seed if seed is None else seed
    for key, value in (("runs", n_runs), ("seed", root_seed)):
        problem = check_option(schema.ScenarioFile, key, value)
        if problem:
            raise ScenarioError(scenario.file, key, value, problem)
    if max_time_s is not None and not max_time_s > 0:
        raise ValueError(f"max_time_s: {max_time_s!r} must be > 0")
    out = FsPath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    loop = loop_config(scenario, max_time_s)

    path, terrain, _ = scenario_world(scenario, root_seed)
    seeds = run_seeds(root_seed, n_runs)

    if scenario.file.is_file():
        shutil.copyfile(scenario.file, out / "scenario.toml")
    vehicle_record = _copy_vehicle_file(scenario, out)
    meta: dict[str, Any] = {
        "scenario": scenario.name, "scenario_file": str(scenario.file), "description": scenario.description,
        "seed": root_seed, "run_seeds": seeds, "runs": n_runs, "controllers": [s.name for s in specs],
        "max_time_s": max_time_s, "rerun": rerun_mode, "git": git_hash(), "versions": _versions(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "command": sys.argv, "status": "running",
        **{table: getattr(scenario.spec, table).model_dump(by_alias=True)
           for table in ("plant", "terrain", "path", "initial", "sensors") if getattr(scenario.spec, table)},
        "loop": loop, "metrics": scenario.metrics,
        **({"site": scenario.site.to_json()} if scenario.site is not None else {}),
        **({"vehicle": vehicle_record} if vehicle_record is not None else {}),
        "overrides": {s.name: {"preset": s.preset, **s.overrides} if s.class_ref is None else
                      {"class": s.class_ref, **s.overrides} for s in specs},
    }
    write_json(out / "meta.json", meta, fallback=repr)

    results: list[RunResult] = []
    wall_start = time.perf_counter()
    recording_name = f"{scenario.name} (seed {root_seed})"
    tasks = [RunTask(scenario, spec.name, run_index, root_seed, max_time_s, record_contacts)
             for run_index in range(n_runs) for spec in specs]
    # Shared ruts: each controller's runs are one chain, in run order (see ``RunChain``).
    chains = ([RunChain(tuple(t for t in tasks if t.controller == spec.name)) for spec in specs]
              if shares_ruts(scenario) else [RunChain((t,)) for t in tasks])
    position = {(t.controller, t.run_index): i for i, t in enumerate(tasks)}
    with RerunLog(rerun_mode, out, rerun_url, recording_name=recording_name) as log:  # type: ignore[arg-type]
        bar = _progress_bar(len(tasks), progress)
        # Results arrive in any order from a pool; they are logged and returned in task order, so the recording
        # and the summary do not depend on the number of workers.
        arrived: dict[int, RunResult] = {}
        try:
            log.log_scene(path, terrain, vehicle_geometry(scenario))
            # An open Rerun recording (native threads, sockets) must not be inherited by forked workers.
            for _, chain_results in run_parallel(run_chain, chains, workers=workers, fork_ok=rerun_mode == "off",
                                                 threads=threads):
                for result in chain_results:
                    write_run_csv(out, result, site=_site_frame(scenario))
                    arrived[position[result.controller, result.run_index]] = result
                    bar.set_description(f"{result.controller} run {result.run_index + 1}/{n_runs}")
                    bar.update(1)
                while len(results) in arrived:
                    ordered = arrived.pop(len(results))
                    results.append(ordered)
                    _best_effort(f"rerun: logging {ordered.controller} run {ordered.run_index}", log.log_run,
                                 ordered)
                    if on_run is not None:
                        on_run(ordered)
        except KeyboardInterrupt:
            bar.close()
            results.extend(arrived[i] for i in sorted(arrived))
            _finish(out, meta, results, path, scenario, "interrupted", wall_start, expected=(specs, n_runs))
            if plots and results:
                from tracksim.output.plots import plot_all

                _best_effort("plots", plot_all, out, results, path, terrain=terrain, window=scenario.metrics)
            raise
        bar.close()
    _finish(out, meta, results, path, scenario, "done", wall_start)
    if plots and results:
        from tracksim.output.plots import plot_all

        _best_effort("plots", plot_all, out, results, path, terrain=terrain, window=scenario.metrics)
    return results


def _site_frame(scenario: Scenario) -> Any:
    """The ``tracksim.core.geo.SiteFrame`` of a geo-referenced scenario, else None."""
    return scenario.site.frame if scenario.site is not None else None


def _copy_vehicle_file(scenario: Scenario, out: FsPath) -> dict[str, Any] | None:
    """Copy a MuJoCo plant's vehicle parameter file to ``out/vehicle.toml``; its record for ``meta.json``."""
    params = scenario.vehicle_params
    if params is None or getattr(params, "source_file", None) is None:
        return None
    from tracksim.physics.terrain.dem import file_sha256

    source = FsPath(params.source_file)
    shutil.copyfile(source, out / "vehicle.toml")
    return {"name": params.name, "file": str(source), "sha256": file_sha256(source), "copy": "vehicle.toml"}


def _best_effort(what: str, function: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
    """Run an output step whose failure must not cost the runs: report it in one line on stderr and go on."""
    try:
        function(*args, **kwargs)
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        print(f"tracksim: {what} failed ({type(exc).__name__}: {exc}); the runs' CSV and summary are kept",
              file=sys.stderr)


@dataclasses.dataclass(frozen=True)
class RunTask:
    """One (controller, run) of a scenario: all a worker process needs to run it, and picklable.

    The task carries the declarative scenario only; the terrain, the MuJoCo model, the controller and the sensor
    are built from it where the task runs, so no MuJoCo object crosses a process boundary.

    Attributes:
        scenario: The loaded scenario.
        controller: Name of one of its controllers.
        run_index: Run i; its seed is ``tracksim.core.seeding.run_seed(root_seed, i)``, whatever the number of runs.
        root_seed: Root seed (the terrain's and the runs').
        max_time_s: Cap on the simulated time [s], or None.
        record_contacts: Keep the pad contact forces for the recording (``RunResult.contacts``).
    """

    scenario: Scenario
    controller: str
    run_index: int
    root_seed: int
    max_time_s: float | None = None
    record_contacts: bool = False


@dataclasses.dataclass(frozen=True)
class RunChain:
    """Runs executed one after another in one process (a picklable task of the pool).

    With shared ruts (``plant.ruts = "shared"``, :func:`shares_ruts`) a chain holds one controller's runs in run
    order and the deformed soil is carried from run to run (:func:`run_chain`), so run i drives over the ruts of
    runs 0 … i−1 whichever worker executes the chain; otherwise each chain is a single run.
    """

    tasks: tuple[RunTask, ...]


def shares_ruts(scenario: Scenario) -> bool:
    """Whether the runs of one controller share a rutted terrain (a MuJoCo plant with deformable, shared ruts)."""
    plant = scenario.spec.plant
    return plant.kind == "mujoco" and plant.deformable and plant.ruts == "shared"


# The world of the last scenario built in this process: a worker runs many tasks of one scenario.
_WORLD_CACHE: dict[bytes, World] = {}


def scenario_world(scenario: Scenario, root_seed: int) -> World:
    """The scenario's course, terrain (None for the kinematic plant) and soil field under ``root_seed``: the terrain
    from the seed's own child (spawn key :data:`TERRAIN_SPAWN_KEY`), roughness and soil field from their source
    streams (``tracksim.core.seeding.source_rng``). Cached for the last (scenario, seed) of this process."""
    key = pickle.dumps((scenario, root_seed))
    world = _WORLD_CACHE.get(key)
    if world is None:
        terrain = build_terrain(scenario, root_seed)
        soil = (scenario.build_soil_field(terrain, seeding.source_rng(root_seed, "soil-field"))
                if terrain is not None else None)
        world = World(scenario.build_course(), terrain, soil)
        # Runs on threads (pool ``threads``) may build other worlds meanwhile: this one is returned, not re-read.
        _WORLD_CACHE.clear()
        _WORLD_CACHE[key] = world
    return world


def clear_caches() -> None:
    """Forget this process's built courses, terrains and compiled models (a benchmark's cold start)."""
    from tracksim.physics.mujoco_plant import clear_compiled_models

    _WORLD_CACHE.clear()
    clear_compiled_models()


def run_task(task: RunTask) -> RunResult:
    """Run one task on a fresh plant; anything but KeyboardInterrupt ends only this run, as ``error`` with the
    reason."""
    return _run_on(task, None)[0]


def run_chain(chain: RunChain) -> list[RunResult]:
    """Run the tasks of a chain in order; with shared ruts each run's plant takes over the soil the previous run's
    plant left (``MujocoPlant.carry_ruts``), everything else of the run is its own (drive errors, sensor)."""
    plant, results = None, []
    for task in chain.tasks:
        result, plant = _run_on(task, plant)
        results.append(result)
    return results


def _run_on(task: RunTask, plant: Any) -> tuple[RunResult, Any]:
    """One run on a new plant, which takes over the ruts of ``plant`` (the previous run's, None for the first) if
    the scenario shares them; returns the result and the plant whose soil the next run starts from."""
    from tracksim.core.sim import run_closed_loop

    scenario = task.scenario
    run_seed = seeding.run_seed(task.root_seed, task.run_index)
    try:
        spec = next(c for c in scenario.controllers if c.name == task.controller)
        world = scenario_world(scenario, task.root_seed)
        path = world.course
        start_pose = initial_pose(scenario, path, run_seed)
        fresh = build_plant(scenario, world, run_seed)
        if plant is not None and shares_ruts(scenario):
            fresh.carry_ruts(plant)
        plant = fresh
        controller = spec.build(plant.gauge_m)
        sensor = scenario.build_sensor(np.random.default_rng(run_seed))
        config = dataclasses.replace(loop_config(scenario, task.max_time_s), record_contacts=task.record_contacts)
        return run_closed_loop(plant, controller, path, sensor, start_pose, config, run_index=task.run_index,
                               seed=run_seed, controller_name=spec.name), plant
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a failure to build or run stops only this run
        reason = " ".join(f"{type(exc).__name__}: {exc}".split())
        return RunResult(controller=task.controller, run_index=task.run_index, seed=run_seed, status="error",
                         reason=reason, trajectory=_empty_trajectory()), plant


def _finish(out: FsPath, meta: dict[str, Any], results: list[RunResult], path: Any, scenario: Scenario,
            status: str, wall_start: float, expected: tuple[Sequence[Any], int] | None = None) -> None:
    """Write the summary, the run index and the metadata; ``expected`` = (controller specs, runs each) marks the
    rows of the controllers whose runs an interrupt cut short as ``interrupted``."""
    rows = summary_rows(results, path, scenario.metrics) if results else []
    if expected is not None:
        specs, n_runs = expected
        by_name = {row["controller"]: row for row in rows}
        for spec in specs:
            row = by_name.get(spec.name)
            if row is None:
                rows.append({"controller": spec.name, "runs": 0, "finished": 0, "status": "interrupted"})
            elif row["runs"] < n_runs:
                row["status"] = f"{row['status']}, interrupted"
    write_summary(out, rows)
    write_runs_index(out, results)
    if _site_frame(scenario) is not None:
        write_trajectories_geojson(out, results, _site_frame(scenario), path.points_xy)
    meta.update(status=status, wall_time_s=round(time.perf_counter() - wall_start, 3),
                results=[{"controller": r.controller, "run_index": r.run_index, "seed": r.seed, "status": r.status,
                          "reason": r.reason, "time_to_finish_s": r.time_to_finish_s, "samples": len(r.trajectory)}
                         for r in results])
    write_json(out / "meta.json", meta, fallback=repr)
