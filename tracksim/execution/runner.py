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
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import numpy.typing as npt

from tracksim.core import seeding
from tracksim.core.seeding import run_seeds
from tracksim.core.trajectory import STANDARD_COLUMNS, RunResult, Trajectory
from tracksim.output.files import write_json
from tracksim.output.provenance import provenance
from tracksim.output.sinks import OutputSink, RerunRecording, RunContext, RunStatus, standard_sinks, summary_rows
from tracksim.scenario import Scenario, ScenarioError, schema
from tracksim.scenario.build import ControllerSpec
from tracksim.scenario.load import check_option

if TYPE_CHECKING:
    from tracksim.core.geo import SiteFrame
    from tracksim.core.paths import Course
    from tracksim.core.plant import Plant
    from tracksim.core.sim import LoopConfig
    from tracksim.output.recording import VehicleGeometry
    from tracksim.physics.soil_variation import SoilField
    from tracksim.physics.terrain import Terrain

__all__ = ["RunChain", "RunSpec", "RunTask", "run_chain", "run_task", "shares_ruts", "World", "scenario_world",
           "run_scenario", "summary_rows", "select_controllers", "TERRAIN_SPAWN_KEY", "loop_config",
           "build_terrain", "build_plant", "initial_pose", "clear_caches"]

#: Spawn key of the terrain's SeedSequence child; run seeds use keys 0 … k−1.
TERRAIN_SPAWN_KEY = 2**20
_INITIAL_SPAWN_KEY = 1


def select_controllers(scenario: Scenario, names: Sequence[str] | None) -> list[ControllerSpec]:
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


def _empty_trajectory() -> Trajectory:
    return Trajectory({name: np.zeros(0) for name in STANDARD_COLUMNS})


def write_effective_scenario(scenario: Scenario, target: FsPath) -> None:
    """Write the scenario as it ran to ``target``: a copy of its file when nothing was overridden (comments kept),
    else its TOML data with every override (``--set``, a sweep cell) applied. Relative file names in it (waypoint
    CSV, vehicle file) are those of the original file's directory; ``meta.json`` names and hashes them."""
    import tomllib

    from tracksim.output.files import toml_text, write_text_atomic

    try:
        unchanged = tomllib.loads(scenario.file.read_text(encoding="utf-8")) == dict(scenario.data)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        unchanged = False
    if unchanged:
        shutil.copyfile(scenario.file, target)
        return
    write_text_atomic(target, toml_text(scenario.data, header=(
        f"The effective scenario of this run: {scenario.file} with the overrides applied.\n"
        f"Relative file names resolve against {scenario.file.parent}; meta.json holds their sha256.")))


def data_file_hashes(scenario: Scenario) -> dict[str, dict[str, str | None]]:
    """Each data file the scenario names (``tracksim.scenario.load.data_files``): its path and sha256."""
    import hashlib

    from tracksim.scenario.load import data_files

    out: dict[str, dict[str, str | None]] = {}
    for key, file in data_files(scenario).items():
        try:
            digest: str | None = hashlib.sha256(file.read_bytes()).hexdigest()
        except OSError:
            digest = None
        out[key] = {"path": str(file), "sha256": digest}
    return out


def _progress_bar(total: int, enabled: bool) -> Any:   # a tqdm bar (tqdm has no type information)
    from tracksim.execution.pool import progress_bar

    return progress_bar(total=total, unit="run", file=sys.stderr, disable=not (enabled and sys.stderr.isatty()),
                dynamic_ncols=True, leave=False)


def loop_config(scenario: Scenario, max_time_s: float | None = None) -> LoopConfig:
    """The scenario's :class:`tracksim.core.sim.LoopConfig`, its timeout capped at ``max_time_s`` [s] if given."""
    from tracksim.core.sim import LoopConfig

    timeout_s = scenario.stop.timeout_s if max_time_s is None else min(scenario.stop.timeout_s, max_time_s)
    return LoopConfig(control_rate_hz=scenario.control.rate_hz, timeout_s=timeout_s,
                      finish_tolerance_m=scenario.stop.finish_tolerance_m,
                      max_cross_track_m=scenario.stop.max_cross_track_m)


def build_terrain(scenario: Scenario, root_seed: int) -> Terrain | None:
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

    course: Course
    terrain: Terrain | None
    soil: SoilField | None


def build_plant(scenario: Scenario, world: World, run_seed: int) -> Plant:
    """A fresh plant for the run with seed ``run_seed`` in ``world`` (drive errors from the run's own stream)."""
    return scenario.build_plant(world.terrain, soil=world.soil, rng=seeding.source_rng(run_seed, "drive-errors"))


def initial_pose(scenario: Scenario, path: Course, run_seed: int) -> npt.NDArray[np.float64]:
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


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """What to run of a scenario, and where the results go.

    Attributes:
        scenario: A loaded scenario.
        out_dir: Output directory (created).
        outputs: Where the results go (:mod:`tracksim.output.sinks`; default: the CSV tables, the Rerun
            recording saved to ``out_dir/recording.rrd`` and the plots). ``meta.json`` and ``scenario.toml`` are
            always written.
        controllers: Subset of the scenario's controllers to run (default: all).
        runs: Number of runs k (default: the scenario's).
        seed: Root seed (default: the scenario's).
        max_time_s: Cap on the simulated time of each run [s] (shortens a scenario for tests).
        workers: Processes to run the runs in (``tracksim.execution.pool``); 1 runs them in this process.
            Results and files are the same for any number (with shared ruts, one controller's runs are one task).
        record_contacts: Keep the pad contact forces of each run for the recording (arrows under
            ``<run>/contacts``; :data:`tracksim.core.sim.CONTACT_LOG_PERIOD_S`).
        threads: Runs (chains) each process runs at once on threads (``tracksim.execution.pool``); same results.
        progress: Show a progress bar on stderr (only if it is a terminal).
    """

    scenario: Scenario
    out_dir: FsPath
    outputs: tuple[OutputSink, ...] | None = None
    controllers: tuple[str, ...] | None = None
    runs: int | None = None
    seed: int | None = None
    max_time_s: float | None = None
    workers: int = 1
    record_contacts: bool = False
    threads: int = 1
    progress: bool = True

    def sinks(self) -> tuple[OutputSink, ...]:
        """:attr:`outputs`, or the default sinks (new ones for each call)."""
        if self.outputs is not None:
            return self.outputs
        return standard_sinks()


def run_scenario(spec: RunSpec, on_run: Callable[[RunResult], None] | None = None) -> list[RunResult]:
    """Run every selected controller ``spec.runs`` times on the scenario; the results go to ``spec``'s outputs
    as each run finishes (in task order) and at the end.

    Args:
        spec: What to run and where the results go.
        on_run: Called with each result, in task order.

    Returns:
        The results in the order run (run-major: run 0 of every controller, then run 1, ...).

    Raises:
        ScenarioError: ``controllers`` names one the scenario does not configure, or ``runs``/``seed`` invalid.
        KeyboardInterrupt: after every output has written what finished.
    """
    from tracksim.execution.pool import run_parallel

    scenario = spec.scenario
    specs = select_controllers(scenario, spec.controllers)
    n_runs = scenario.runs if spec.runs is None else spec.runs
    root_seed = scenario.seed if spec.seed is None else spec.seed
    for key, value in (("runs", n_runs), ("seed", root_seed)):
        problem = check_option(schema.ScenarioFile, key, value)
        if problem:
            raise ScenarioError(scenario.file, key, value, problem)
    if spec.max_time_s is not None and not spec.max_time_s > 0:
        raise ValueError(f"max_time_s: {spec.max_time_s!r} must be > 0")
    out = FsPath(spec.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sinks = spec.sinks()
    path, terrain, _ = scenario_world(scenario, root_seed)
    meta = _meta(spec, specs, n_runs, root_seed, sinks)
    write_json(out / "meta.json", meta, fallback=repr)

    tasks = [RunTask(scenario, s.name, run_index, root_seed, spec.max_time_s, spec.record_contacts)
             for run_index in range(n_runs) for s in specs]
    # Shared ruts: each controller's runs are one chain, in run order (see ``RunChain``).
    chains = ([RunChain(tuple(t for t in tasks if t.controller == s.name)) for s in specs]
              if shares_ruts(scenario) else [RunChain((t,)) for t in tasks])
    position = {(t.controller, t.run_index): i for i, t in enumerate(tasks)}
    context = RunContext(out_dir=out, title=f"{scenario.name} (seed {root_seed})", course=path, terrain=terrain,
                         vehicle=vehicle_geometry(scenario), window=scenario.metrics,
                         controllers=tuple(s.name for s in specs), runs=n_runs, site=_site_frame(scenario))
    results: list[RunResult] = []
    # Results arrive in any order from a pool; they go to the outputs and are returned in task order, so the
    # recording and the summary do not depend on the number of workers.
    arrived: dict[int, RunResult] = {}
    wall_start = time.perf_counter()
    bar = _progress_bar(len(tasks), spec.progress)
    status: RunStatus = "failed"
    try:
        for sink in sinks:
            sink.begin(context)
        # An open Rerun recording (native threads, sockets) must not be inherited by forked workers.
        fork_ok = all(sink.fork_safe for sink in sinks)
        for _, chain_results in run_parallel(run_chain, chains, workers=spec.workers, fork_ok=fork_ok,
                                             threads=spec.threads):
            for result in chain_results:
                arrived[position[result.controller, result.run_index]] = result
                bar.set_description(f"{result.controller} run {result.run_index + 1}/{n_runs}")
                bar.update(1)
            while len(results) in arrived:
                ordered = arrived.pop(len(results))
                results.append(ordered)
                for sink in sinks:
                    sink.add_run(ordered)
                if on_run is not None:
                    on_run(ordered)
        status = "done"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        bar.close()
        _finish(sinks, results, arrived, status, meta, out, wall_start)
    return results


def _site_frame(scenario: Scenario) -> SiteFrame | None:
    """The site frame of a geo-referenced scenario, else None."""
    return scenario.site.frame if scenario.site is not None else None


def _copy_vehicle_file(scenario: Scenario, out: FsPath) -> dict[str, Any] | None:
    """Copy a MuJoCo plant's vehicle parameter file to ``out/vehicle.toml``; its record for ``meta.json``."""
    params = scenario.vehicle_params
    source_file = getattr(params, "source_file", None) if params is not None else None
    if params is None or source_file is None:
        return None
    from tracksim.physics.terrain.dem import file_sha256

    source = FsPath(source_file)
    shutil.copyfile(source, out / "vehicle.toml")
    return {"name": params.name, "file": str(source), "sha256": file_sha256(source), "copy": "vehicle.toml"}


def _meta(spec: RunSpec, specs: Sequence[ControllerSpec], n_runs: int, root_seed: int,
          sinks: Sequence[OutputSink]) -> dict[str, Any]:
    """The run's ``meta.json`` at its start (status ``running``); copies the scenario file beside it."""
    scenario = spec.scenario
    write_effective_scenario(scenario, FsPath(spec.out_dir) / "scenario.toml")
    rerun = next((sink.mode for sink in sinks if isinstance(sink, RerunRecording)), "off")
    vehicle_record = _copy_vehicle_file(scenario, FsPath(spec.out_dir))
    return {
        "scenario": scenario.name, "scenario_file": str(scenario.file), "description": scenario.description,
        "seed": root_seed, "run_seeds": run_seeds(root_seed, n_runs), "runs": n_runs,
        "controllers": [s.name for s in specs], "max_time_s": spec.max_time_s, "rerun": rerun,
        "outputs": [type(sink).__name__ for sink in sinks], **provenance(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "command": sys.argv, "status": "running",
        **{table: getattr(scenario.spec, table).model_dump(by_alias=True)
           for table in ("plant", "terrain", "path", "initial", "sensors") if getattr(scenario.spec, table)},
        "data_files": data_file_hashes(scenario), "loop": loop_config(scenario, spec.max_time_s),
        "metrics": scenario.metrics,
        **({"site": scenario.site.to_json()} if scenario.site is not None else {}),
        **({"vehicle": vehicle_record} if vehicle_record is not None else {}),
        "overrides": {s.name: {"preset": s.preset, **s.overrides} if s.class_ref is None else
                      {"class": s.class_ref, **s.overrides} for s in specs},
    }


def _finish(sinks: Sequence[OutputSink], results: list[RunResult], arrived: dict[int, RunResult],
            status: RunStatus, meta: dict[str, Any], out: FsPath, wall_start: float) -> None:
    """The end of a run however it ended: the runs that arrived out of order go to the outputs too, every output
    finishes, and ``meta.json`` records the status and every result."""
    for index in sorted(arrived):
        results.append(arrived.pop(index))
        for sink in sinks:
            sink.add_run(results[-1])
    for sink in sinks:
        sink.finish(results, status)
    meta.update(status=status, wall_time_s=round(time.perf_counter() - wall_start, 3),
                results=[{"controller": r.controller, "run_index": r.run_index, "seed": r.seed, "status": r.status,
                          "reason": r.reason, "time_to_finish_s": r.time_to_finish_s, "samples": len(r.trajectory)}
                         for r in results])
    write_json(out / "meta.json", meta, fallback=repr)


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
    return plant.kind == "mujoco" and plant.keep_ruts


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
    plant: Plant | None = None
    results = []
    for task in chain.tasks:
        result, plant = _run_on(task, plant)
        results.append(result)
    return results


def _run_on(task: RunTask, plant: Plant | None) -> tuple[RunResult, Plant | None]:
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
            from tracksim.physics.mujoco_plant import MujocoPlant

            assert isinstance(fresh, MujocoPlant) and isinstance(plant, MujocoPlant), "ruts need MuJoCo plants"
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
