"""Throughput of the MuJoCo plant: vehicles per process, field-check runs per core-minute, and mj_step's own cost.

Four parts, one run (ratios within it are what a loaded machine can give; rerun on an idle one for the record):

* **layer**: the terrain layer's cost per period with each implementation (``TerrainLayer.use_kernel``: the compiled
  kernel and the numpy reference; ``update`` and ``belt_traction_n`` at one driving state, CPU µs per call), and the
  rigid closed loop of ``bench/realtime.py`` (HBZ, 30 s simulated) with each, alternating, ``--repeats`` times:
  CPU real-time factor and the share of the loop's CPU inside ``mj_step``, medians.
* **batch**: :class:`tracksim.physics.batch_plant.BatchPlant` with N = 1, 4, 16, 64 vehicles (own plants on the
  256² rough sand of ``bench/realtime.py``, different turning commands), on min(N, cores) threads, for
  ``--vehicle-seconds`` of simulated time in total per N (so each N does the same work). ``steps_per_cpu_s``:
  physics steps (all vehicles) per CPU second of this process (all its threads): per core; ``steps_per_wall_s``
  beside it. ``bare_steps_per_cpu_s``: one vehicle's model stepped by bare ``mj_step`` (no layer, no drive; the
  nominal contacts of the realtime bench's bare model, a steady turn): the per-core limit.
* **field check**: replications of the field-check experiments (``tracksim.studies.field_check``, every run capped
  at ``--max-time`` simulated seconds) with 1 process, with the process pool (2 workers), with batching (1 process,
  2 threads) and with both (2 workers × 2 threads); ``runs_per_core_minute`` = runs / (wall minutes × cores
  used), ``runs_per_cpu_minute`` = runs / CPU minutes (this process and its workers), and the results of every
  configuration compared with the first (they must be identical). ``host_ceiling`` beside it: 2 × wall(one) /
  wall(two at once) of the same bare ``mj_step`` work in two forked processes and in two threads of one process
  (2.0 on two idle cores).
* **mj_step profile**: the bare model (the realtime bench's nominal contacts) replaying the closed loop's belt
  commands, with MuJoCo's timers (``mjcb_time`` = ``time.perf_counter``: a Python callback, so the shares include
  its cost, about the same in every part): collision (broad + narrow phase), constraint construction, solver and
  the rest of ``mj_step``, contacts and constraint rows per step, solver iterations per step; then the leaner
  contact models, each measured against the current one in the same run (CPU time per step, same commands):
  no roller/hull contacts with the ground, pad ``margin`` 0 (and ``gap`` 0), multi-CCD off, and a heightfield at
  half the resolution (0.78 m cells instead of 0.39 m; the same relief). These are measurements only: a variant
  changes the physics where it matters (rollers on steps, ground under the pads) and is adopted only if
  ``tracksim validate`` keeps every test within its tolerance.

Usage: ``python bench/throughput.py [--json FILE] [--vehicle-seconds S] [--replications R] [--max-time S]
[--parts layer,batch,field,profile] [--repeats N]``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import threading
import time
from typing import Any

os.environ.setdefault("MUJOCO_GL", "disable")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import realtime  # noqa: E402  (bench/realtime.py: the terrain, the closed loop and its bare model)

from tracksim.execution.pool import run_parallel  # noqa: E402
from tracksim.physics import terrain as T  # noqa: E402
from tracksim.physics import terrain_layer  # noqa: E402
from tracksim.physics.batch_plant import BatchPlant  # noqa: E402
from tracksim.physics.mujoco_plant import MujocoPlant  # noqa: E402

BATCH_SIZES = (1, 4, 16, 64)


def _cpu_s() -> float:
    """CPU time of this process (all threads) and its finished children [s]."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


# ---------------------------------------------------------------------------------------------------- layer
def layer_costs(terrain: T.Terrain, calls: int = 5000) -> dict[str, dict[str, float]]:
    plant = MujocoPlant(terrain)
    plant.reset(np.zeros(3))
    for _ in range(25):
        plant.step(1.0, 1.3, 0.02)
    layer, out = plant.terrain_layer, {}
    for kernel in ("numpy", "compiled"):
        layer.use_kernel(kernel)
        cpu = time.process_time()
        for _ in range(calls):
            layer.update(1.0, 1.3, 0.01)
        update_us = 1e6 * (time.process_time() - cpu) / calls
        cpu = time.process_time()
        for _ in range(calls):
            layer.belt_traction_n()
        out[kernel] = {"update_us": update_us, "belt_traction_us": 1e6 * (time.process_time() - cpu) / calls}
    return out


def closed_loop_by_kernel(terrain: T.Terrain, kernel: str, timeout_s: float = 30.0) -> tuple[float, float]:
    """(CPU RTF, mj_step share) of the realtime bench's closed loop with the layer's ``kernel``."""
    import tracksim_controllers as controllers
    from tracksim.core.sensors import NavSensor, NavSensorConfig
    from tracksim.core.sim import LoopConfig, run_closed_loop

    path = realtime.figure3_path()
    plant = MujocoPlant(terrain)
    plant.terrain_layer.use_kernel(kernel)
    sensor = NavSensor(NavSensorConfig(**realtime.SAND_NAV_SENSOR_KW), np.random.default_rng(0))
    step, spent = mujoco.mj_step, [0.0]

    def counted(m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        t0 = time.process_time()
        step(m, d, nstep=nstep)
        spent[0] += time.process_time() - t0

    mujoco.mj_step = counted
    try:
        cpu = time.process_time()
        result = run_closed_loop(plant, controllers.make("hbz", "paper-real"), path, sensor,
                                 np.array(path.pose_at(0.0)), LoopConfig(timeout_s=timeout_s))
        cpu = time.process_time() - cpu
    finally:
        mujoco.mj_step = step
    return len(result.trajectory) * LoopConfig().dt_s / cpu, spent[0] / cpu


# ---------------------------------------------------------------------------------------------------- batch
def batch_throughput(terrain: T.Terrain, n: int, vehicle_seconds: float, dt_s: float = 0.02) -> dict[str, float]:
    plants = [MujocoPlant(terrain) for _ in range(n)]
    periods = max(1, round(vehicle_seconds / n / dt_s))
    rng = np.random.default_rng(n)
    poses = np.column_stack([rng.uniform(-20, 20, n), rng.uniform(-20, 20, n), rng.uniform(-3, 3, n)])
    threads = min(n, os.cpu_count() or 1)
    with BatchPlant(plants, threads=threads) as batch:
        batch.reset(poses)
        base = rng.uniform(0.6, 1.4, (n, 1))
        turn = rng.uniform(-0.3, 0.3, (n, 1))
        cpu, wall = _cpu_s(), time.perf_counter()
        for k in range(periods):
            batch.step(np.hstack([base - turn * np.cos(0.05 * k), base + turn * np.cos(0.05 * k)]), dt_s)
        cpu, wall = _cpu_s() - cpu, time.perf_counter() - wall
    steps = n * periods * round(dt_s / plants[0].timestep_s)
    return {"vehicles": n, "threads": threads, "steps": steps, "steps_per_cpu_s": steps / cpu,
            "steps_per_wall_s": steps / wall}


def bare_steps_per_cpu_s(terrain: T.Terrain, steps: int = 5000) -> float:
    plant = MujocoPlant(terrain)
    plant.reset(np.zeros(3))
    realtime._nominal_contacts(plant)
    plant.terrain_layer.set_belt_speeds(1.0, 1.2)
    cpu = _cpu_s()
    mujoco.mj_step(plant.model, plant.data, nstep=steps)
    return steps / (_cpu_s() - cpu)


# ---------------------------------------------------------------------------------------------------- field check
def field_check_rate(replications: int, max_time_s: float, workers: int, threads: int) -> dict[str, Any]:
    from tracksim.execution.runner import clear_caches
    from tracksim.studies import field_check as fc

    clear_caches()
    tasks = [(name, r, fc.replication_seed(0, name, r), {}, max_time_s, "navigation")
             for r in range(replications) for name in fc.EXPERIMENTS]
    cpu, wall = _cpu_s(), time.perf_counter()
    rows = [None] * len(tasks)
    for i, result in run_parallel(fc._replicate_task, tasks, workers=workers, threads=threads):
        rows[i] = result
    cpu, wall = _cpu_s() - cpu, time.perf_counter() - wall
    runs = sum(int(row["runs"]) for result in rows for row in result)  # type: ignore[union-attr]
    cores = min(os.cpu_count() or 1, workers * threads)
    metrics = [[row[m] for m in fc.METRICS] for result in rows for row in result]  # type: ignore[union-attr]
    return {"workers": workers, "threads": threads, "runs": runs, "wall_s": wall, "cpu_s": cpu,
            "runs_per_core_minute": runs / (wall / 60.0 * cores), "runs_per_cpu_minute": runs / (cpu / 60.0),
            "runs_per_wall_minute": runs / (wall / 60.0), "metrics": metrics}


_barrier: Any = None


def _bare_span(n_steps: int) -> tuple[float, float]:
    plant = MujocoPlant(realtime.rough_sand())
    plant.reset(np.zeros(3))
    plant.terrain_layer.set_belt_speeds(1.0, 1.0)
    _barrier.wait()
    start = time.perf_counter()
    mujoco.mj_step(plant.model, plant.data, nstep=n_steps)
    return start, time.perf_counter()


def host_ceiling(n_steps: int) -> dict[str, float]:
    """2 × wall(one) / wall(two at once) of bare ``mj_step`` work, in forked processes and in threads."""
    global _barrier
    context = multiprocessing.get_context("fork")
    out = {}
    walls = {}
    for processes in (1, 2):
        _barrier = context.Barrier(processes)
        with context.Pool(processes) as pool:
            spans = pool.map(_bare_span, [n_steps] * processes)
        walls[processes] = max(e for _, e in spans) - min(s for s, _ in spans)
    out["processes"] = 2.0 * walls[1] / walls[2]
    for count in (1, 2):
        _barrier = threading.Barrier(count)
        spans: list[tuple[float, float]] = []

        def one(out: list[tuple[float, float]] = spans) -> None:
            out.append(_bare_span(n_steps))

        workers = [threading.Thread(target=one) for _ in range(count)]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        walls[count] = max(e for _, e in spans) - min(s for s, _ in spans)
    out["threads"] = 2.0 * walls[1] / walls[2]
    return out


# ---------------------------------------------------------------------------------------------------- mj_step profile
TIMERS = {"collision": ("mjTIMER_POS_COLLISION",), "constraint_make": ("mjTIMER_POS_MAKE", "mjTIMER_POS_PROJECT"),
          "solver": ("mjTIMER_CONSTRAINT",)}


def _variant(plant: MujocoPlant, name: str) -> None:
    m = plant.model
    pads = plant.pad_geom_ids
    if name == "no roller/hull ground contacts":
        for g in range(m.ngeom):
            if g not in set(pads.tolist()) and m.geom_bodyid[g] != 0:
                m.geom_contype[g] = m.geom_conaffinity[g] = 0
    elif name == "pad margin/gap 0":
        m.geom_margin[pads] = 0.0
        m.geom_gap[pads] = 0.0
    elif name == "multi-CCD off":
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_MULTICCD)


def profile_replay(terrain: T.Terrain, pose: np.ndarray, commands: np.ndarray, variant: str = "current",
                   timers: bool = True, dt_s: float = 0.02) -> dict[str, float]:
    plant = MujocoPlant(terrain)
    _variant(plant, variant)
    plant.reset(pose)
    realtime._nominal_contacts(plant)
    m, d, belts = plant.model, plant.data, plant.terrain_layer.set_belt_speeds
    nstep = round(dt_s / plant.timestep_s)
    for timer in d.timer:
        timer.duration, timer.number = 0.0, 0
    contacts = rows = iterations = steps = 0
    cpu = time.process_time()
    for v_left, v_right in commands:
        belts(float(v_left), float(v_right))
        for _ in range(nstep):
            mujoco.mj_step(m, d)
            contacts += d.ncon
            rows += d.nefc
            iterations += int(d.solver_niter[0])
            steps += 1
    cpu = time.process_time() - cpu
    out = {"variant": variant, "us_per_step": 1e6 * cpu / steps, "contacts_per_step": contacts / steps,
           "constraint_rows_per_step": rows / steps, "solver_iterations_per_step": iterations / steps,
           "distance_m": float(np.hypot(*(plant.state().pose[:2] - pose[:2])))}
    if timers:
        total = d.timer[mujoco.mjtTimer.mjTIMER_STEP].duration
        shares = {key: sum(d.timer[getattr(mujoco.mjtTimer, t)].duration for t in names) / total
                  for key, names in TIMERS.items()}
        shares["rest"] = 1.0 - sum(shares.values())
        out |= {f"{key}_share": value for key, value in shares.items()}
    return out


def mj_step_profile(commands_s: float) -> dict[str, Any]:
    terrain = realtime.rough_sand()
    _, _, _, _, pose, commands, _, _ = realtime.closed_loop_run(terrain)
    commands = commands[: round(commands_s / 0.02)]
    mujoco.set_mjcb_time(time.perf_counter)
    try:
        timed = profile_replay(terrain, pose, commands)
    finally:
        mujoco.set_mjcb_time(None)
    coarse = T.rough_course(np.random.default_rng(0), half_size_m=50.0, resolution=128, amplitude_m=0.1,
                            wavelength_m=4.0, material="dry-sand")
    variants = []
    for name in ("current", "no roller/hull ground contacts", "pad margin/gap 0", "multi-CCD off"):
        variants.append(profile_replay(terrain, pose, commands, name, timers=False))
    variants.append(profile_replay(coarse, pose, commands, timers=False) | {"variant": "heightfield 128² (0.78 m)"})
    base = variants[0]["us_per_step"]
    for v in variants:
        v["cost_vs_current"] = v["us_per_step"] / base
    return {"timers": timed, "variants": variants}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--vehicle-seconds", type=float, default=64.0,
                        help="simulated vehicle-seconds per batch size (default 64)")
    parser.add_argument("--replications", type=int, default=1, help="field-check replications (default 1)")
    parser.add_argument("--max-time", type=float, default=20.0, help="cap on each field-check run [s] (default 20)")
    parser.add_argument("--profile-s", type=float, default=30.0, help="commands replayed in the profile [s]")
    parser.add_argument("--parts", default="layer,batch,field,profile")
    parser.add_argument("--repeats", type=int, default=3, help="alternating closed loops per kernel (layer part)")
    args = parser.parse_args(argv)
    terrain_layer.DEFAULT_KERNEL = realtime.COMPILED_IF_BUILT    # the batch, field and profile parts
    parts = set(args.parts.split(","))
    result: dict[str, Any] = {"cpu_count": os.cpu_count(), "load_average_start": os.getloadavg()}
    terrain = realtime.rough_sand()
    if "layer" in parts:
        result["layer_us"] = layer_costs(terrain)
        loops: dict[str, list[tuple[float, float]]] = {"numpy": [], "compiled": []}
        for _ in range(max(1, args.repeats)):
            for kernel in loops:
                loops[kernel].append(closed_loop_by_kernel(terrain, kernel))
        result["closed_loop_by_kernel"] = {k: {"rtf": float(np.median([r for r, _ in v])),
                                               "mj_step_share": float(np.median([s for _, s in v])), "runs": v}
                                           for k, v in loops.items()}
        result["compiled_over_numpy_rtf"] = float(np.median([c[0] / n[0] for c, n in zip(
            loops["compiled"], loops["numpy"], strict=True)]))
        for kernel, cost in result["layer_us"].items():
            loop = result["closed_loop_by_kernel"][kernel]
            print(f"terrain layer, {kernel:8s}: update {cost['update_us']:5.1f} us, belt traction "
                  f"{cost['belt_traction_us']:5.1f} us per call; closed loop {loop['rtf']:.1f}x real time, "
                  f"mj_step {loop['mj_step_share']:.2f} of its CPU")
        print(f"  closed loop compiled / numpy: {result['compiled_over_numpy_rtf']:.2f}")
    if "batch" in parts:
        result["bare_steps_per_cpu_s"] = bare_steps_per_cpu_s(terrain)
        result["batch"] = [batch_throughput(terrain, n, args.vehicle_seconds) for n in BATCH_SIZES]
        print(f"bare mj_step, one vehicle: {result['bare_steps_per_cpu_s']:.0f} steps per CPU second")
        for row in result["batch"]:
            print(f"BatchPlant N = {row['vehicles']:2d} ({row['threads']} threads): {row['steps_per_cpu_s']:7.0f} "
                  f"steps per CPU second (per core), {row['steps_per_wall_s']:7.0f} per wall second")
    if "field" in parts:
        configs = [(1, 1), (2, 1), (1, 2), (2, 2)]
        result["field_check"] = [field_check_rate(args.replications, args.max_time, w, t) for w, t in configs]
        first = np.array(result["field_check"][0]["metrics"], dtype=float)
        result["field_check_identical"] = all(np.array_equal(np.array(r["metrics"], dtype=float), first,
                                                             equal_nan=True) for r in result["field_check"])
        result["host_ceiling"] = host_ceiling(20000)
        labels = {(1, 1): "1 process", (2, 1): "pool, 2 processes", (1, 2): "batching, 1 process × 2 threads",
                  (2, 2): "pool × batching, 2 × 2"}
        for row in result["field_check"]:
            label = labels[row["workers"], row["threads"]]
            print(f"field check ({row['runs']} runs of <= {args.max_time:g} s), {label}"
                  f": {row['runs_per_core_minute']:.1f} runs per core-minute, {row['runs_per_cpu_minute']:.1f} per "
                  f"CPU minute, {row['runs_per_wall_minute']:.1f} per wall minute")
        print(f"  results identical in every configuration: {result['field_check_identical']}; host ceiling for "
              f"two: {result['host_ceiling']['processes']:.2f}x with processes, "
              f"{result['host_ceiling']['threads']:.2f}x with threads")
    if "profile" in parts:
        result["mj_step_profile"] = mj_step_profile(args.profile_s)
        t = result["mj_step_profile"]["timers"]
        print(f"mj_step of this vehicle (bare, {args.profile_s:g} s of the closed loop's commands): "
              f"collision {100 * t['collision_share']:.0f} %, constraint construction "
              f"{100 * t['constraint_make_share']:.0f} %, solver {100 * t['solver_share']:.0f} %, rest "
              f"{100 * t['rest_share']:.0f} %; {t['contacts_per_step']:.1f} contacts, "
              f"{t['constraint_rows_per_step']:.0f} constraint rows, {t['solver_iterations_per_step']:.2f} solver "
              f"iterations per step")
        for v in result["mj_step_profile"]["variants"]:
            print(f"  {v['variant']:32s} {v['us_per_step']:6.1f} us/step ({v['cost_vs_current']:.2f} of current), "
                  f"{v['contacts_per_step']:.1f} contacts/step, {v['solver_iterations_per_step']:.2f} iterations, "
                  f"drove {v['distance_m']:.1f} m")
    result["load_average_end"] = os.getloadavg()
    print(f"(load average {result['load_average_start'][0]:.1f} at the start, {result['load_average_end'][0]:.1f} "
          f"at the end, {result['cpu_count']} CPUs)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
