"""Real-time factors of the MuJoCo plant on a 256×256 heightfield of rough sand.

* closed_loop_rtf: simulated / wall time of a full ``tracksim.core.sim.run_closed_loop`` (HBZ controller with its ICR
  EKF, paper-real tuning, at 50 Hz; the sand scenarios' 10 Hz navigation sensor; recording) along the
  Figure-3-like path.
* physics_rtf: the same for ``MujocoPlant.step`` alone (MuJoCo + the numpy terrain layer), replaying that run's
  belt-speed commands open loop, so both figures cover the same manoeuvres.
* bare_mujoco_rtf: the limit: the same compiled model (same solver options) stepped by ``mj_step`` alone, the
  commands written straight to the belts' surfacevel (no drive, no terrain layer, no divergence check), with the
  contact parameters the layer would write held at nominal values (pads at the material's μ_eff, each station's
  resistance actuator at its static share of the motion resistance), so that it steps the same physics: the
  vehicle drives the course (``bare_distance_m`` next to ``closed_loop_distance_m``). ``bare_floor_friction_rtf``
  is the figure reported before, whose pads kept the settle's unsheared Janosi friction (0.1 μ_eff): that vehicle
  does not move (``bare_floor_friction_distance_m``): a sliding vehicle, an easier problem for the solver.
* closed_loop_mj_step_share: the share of a closed loop's CPU time spent inside ``mj_step`` (one more run per
  repeat, with ``mj_step`` timed): the same limit without choosing contact parameters for a bare model. That run
  also gives its ``mj_step``'s CPU time per physics step and solver iterations (``closed_loop_mj_step_us_per_step``,
  ``closed_loop_solver_iterations``), next to the bare model's (``bare_mujoco_us_per_step``,
  ``bare_solver_iterations``): how much dearer the closed loop's own physics is than the bare model's.
  Those iteration counts sample the last physics step of each call (a layer period's last step in the closed loop);
  ``plant_iterations_per_step`` and ``bare_iterations_per_step`` count every physics step instead (untimed replays
  of the same commands, with and without the terrain layer): whether the layer's rewrites of friction and force
  ranges every period spoil the solver's warm start shows in their ratio (``iterations_ratio``).
* bare_mujoco_rtf_by_solver: bare_mujoco_rtf with each of MuJoCo's CG and Newton solvers, for the solver choice.

With ``--deformable`` the sand deforms (``MujocoPlantConfig(deformable=True)``: the 256² terrain resampled to 0.1 m soil
cells, 1001² vertices): the JSON says ``"terrain_deformable": true`` and adds, from the physics replay, the share of
its CPU time spent in the soil update (``deformation_share``) and the replay's RTF on the same terrain kept rigid
(``rigid_physics_rtf``, same commands, same run), so the cost of deformation is a ratio within one run;
``soil_kernel`` says which implementation of the soil update ran (``TRACKSIM_SOIL_KERNEL=numpy`` runs the numpy
reference instead of the compiled kernel).

The drive-force limit's cost: each repeat also runs the closed loop with an unlimited (kinematic) drive, so
``drive_limit_cost`` = 1 − closed loop / unlimited closed loop is a ratio within one run (the two runs differ a little
in their paths as well); ``drive_limited_steps`` counts the physics steps of the closed loop in which the limit
acted (the belts' own dynamics, two extra ``mj_forward`` each).

Both are measured in one run on one core, ``--repeats`` times alternately (default 5). Times are this process's
CPU time (``time.process_time``: everything here is single-threaded and does no I/O, so on an idle core it equals
wall time, and other processes on the shared 2-core machines do not distort it); wall-clock factors are in the JSON
too. The ratio is the median over repeats of each closed loop against the physics replay next to it; the reported
factors are medians; closed_loop_over_bare is the median per-repeat ratio of the closed loop to the bare model.
The terrain layer runs the compiled kernel (``--layer-kernel numpy``: the numpy reference; ``layer_kernel`` in the
JSON). Usage: ``python bench/realtime.py [--json FILE] [--repeats N] [--deformable] [--layer-kernel K]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import time
from collections.abc import Callable

os.environ.setdefault("MUJOCO_GL", "disable")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import tracksim_controllers as controllers  # noqa: E402  (imported here so that no repeat pays for imports)
from tracksim.core.sensors import NavSensor, Sensors  # noqa: E402
from tracksim.core.sim import LoopConfig, run_closed_loop  # noqa: E402
from tracksim.output.provenance import provenance  # noqa: E402
from tracksim.physics import terrain as T  # noqa: E402
from tracksim.physics import terrain_layer, terramechanics  # noqa: E402
from tracksim.physics.mujoco_plant import MujocoPlant, MujocoPlantConfig  # noqa: E402
from tracksim.physics.vehicle import GRAVITY_MPS2, THEMIS, VehicleParams  # noqa: E402
from tracksim.studies.reproduce import figure3_path  # noqa: E402

#: The terrain layer the bench measures unless told otherwise (``--layer-kernel``).
COMPILED_IF_BUILT = "compiled" if terrain_layer._terrain_layer_kernel is not None else "numpy"

#: THEMIS with a kinematic drive (no force limit): the reference of the drive-force limit's cost.
UNLIMITED = dataclasses.replace(THEMIS, drive=dataclasses.replace(THEMIS.drive, max_force_n=math.inf))

#: The navigation sensor of the shipped sand scenarios (scenarios/sand-*.toml): GNSS/INS at 10 Hz, Table 8 noise,
#: 20 ms latency, measured belt speeds. The controller and its EKF run at 50 Hz and update on each fix.
SAND_NAV_SENSOR_KW = dict(rate_hz=10.0, position_noise_m=0.01, yaw_noise_rad=0.01745, yaw_rate_noise_radps=0.005,
                          latency_s=0.02, track_speed_source="measured", track_speed_noise_mps=0.01)


def rough_sand(seed: int = 0) -> T.Terrain:
    """256×256 vertices over 100 m × 100 m (0.39 m cells), 0.1 m amplitude, 4 m wavelength, dry sand."""
    return T.rough_course(np.random.default_rng(seed), half_size_m=50.0, resolution=256, amplitude_m=0.1,
                          wavelength_m=4.0, material="dry-sand")


def closed_loop_run(terrain: T.Terrain, deformable: bool = False, vehicle: VehicleParams = THEMIS
                    ) -> tuple[float, float, float, str, np.ndarray, np.ndarray, int, float]:
    """One closed-loop run; returns (CPU RTF, wall RTF, simulated time [s], status, start pose, commands (n, 2),
    physics steps under the drive-force limit, distance from start to end [m])."""
    path = figure3_path()
    plant = MujocoPlant(terrain, MujocoPlantConfig(deformable=deformable), vehicle=vehicle)
    controller = controllers.make("hbz", "paper-real")
    sensor = NavSensor(Sensors(**SAND_NAV_SENSOR_KW), np.random.default_rng(0))
    pose = np.array(path.pose_at(0.0))
    start, start_cpu = time.perf_counter(), time.process_time()
    result = run_closed_loop(plant, controller, path, sensor, pose, LoopConfig(timeout_s=150.0))
    cpu, wall = time.process_time() - start_cpu, time.perf_counter() - start
    tr = result.trajectory
    commands = np.column_stack([tr["cmd_v_left_mps"], tr["cmd_v_right_mps"]])
    sim_time = len(commands) * LoopConfig().dt_s
    distance = float(np.hypot(tr["x_m"][-1] - pose[0], tr["y_m"][-1] - pose[1]))
    return (sim_time / cpu, sim_time / wall, sim_time, result.status, pose, commands, plant.drive_limited_steps,
            distance)


def _timed(function: Callable[..., object]) -> tuple[Callable[..., object], list[float]]:
    """``function`` wrapped to add the CPU time [s] of each call to the single element of the returned list."""
    spent = [0.0]

    def timed(*args: object, **kwargs: object) -> object:
        t0 = time.process_time()
        try:
            return function(*args, **kwargs)
        finally:
            spent[0] += time.process_time() - t0

    return timed, spent


def closed_loop_mj_step_share(terrain: T.Terrain, deformable: bool = False) -> tuple[float, float, float]:
    """Share of a closed-loop run's CPU time spent inside ``mj_step`` (an extra, instrumented run): the closed loop
    over the speed of its own MuJoCo steps, a limit that needs no choice of contact parameters for a bare model.

    Returns (share, CPU time of its ``mj_step`` per physics step [s], mean solver iterations of the last physics step
    of each ``mj_step`` call)."""
    step = mujoco.mj_step
    totals = {"cpu_s": 0.0, "steps": 0, "calls": 0, "iterations": 0}

    def counted(m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        t0 = time.process_time()
        step(m, d, nstep=nstep)
        totals["cpu_s"] += time.process_time() - t0
        totals["steps"] += nstep
        totals["calls"] += 1
        totals["iterations"] += int(d.solver_niter[0])

    mujoco.mj_step = counted
    try:
        rtf, _, sim_s = closed_loop_run(terrain, deformable)[:3]
    finally:
        mujoco.mj_step = step
    return (totals["cpu_s"] / (sim_s / rtf), totals["cpu_s"] / totals["steps"],
            totals["iterations"] / totals["calls"])


def physics_rtf(terrain: T.Terrain, pose: np.ndarray, commands: np.ndarray, dt_s: float = 0.02,
                deformable: bool = False) -> tuple[float, float, float]:
    """Replay the closed loop's belt-speed commands open loop: the same physics without controller, EKF, sensor.

    Returns (CPU RTF, wall RTF, share of the CPU time in the deformable soil's update, 0 on rigid ground)."""
    plant = MujocoPlant(terrain, MujocoPlantConfig(deformable=deformable))
    plant.reset(pose)
    soil_cpu = [0.0]
    if plant.deformation is not None:
        plant.deformation.press, soil_cpu = _timed(plant.deformation.press)  # type: ignore[method-assign]
    start, start_cpu = time.perf_counter(), time.process_time()
    for v_left, v_right in commands:
        plant.step(float(v_left), float(v_right), dt_s)
    cpu, wall = time.process_time() - start_cpu, time.perf_counter() - start
    return len(commands) * dt_s / cpu, len(commands) * dt_s / wall, soil_cpu[0] / cpu


def bare_mujoco_rtf(terrain: T.Terrain, pose: np.ndarray, commands: np.ndarray, dt_s: float = 0.02,
                    solver: str | None = None, deformable: bool = False, nominal_contacts: bool = True
                    ) -> tuple[float, float, float]:
    """CPU RTF of ``mj_step`` alone on the plant's compiled model, the commands held as belt speeds for ``dt_s``
    (deformable: the same model, its heightfield at the soil cells, not deforming), the distance the chassis
    travelled [m] and the mean solver iterations of the last physics step of each ``mj_step`` call.

    ``nominal_contacts``: the contact parameters the terrain layer would otherwise write are held at their nominal
    values, as a plain MuJoCo track model would have them: every pad at the material's μ_eff, every station's
    resistance actuator limited to its static share of the motion resistance, (f_track + f_r) W / n_pads. Without
    it (the figure reported before) the pads keep the friction the settle left, the Janosi floor 0.1 μ_eff of an
    unsheared belt: the vehicle slides on almost frictionless pads and does not move, which is not the cost of
    the physics the closed loop steps."""
    plant = MujocoPlant(terrain, MujocoPlantConfig(deformable=deformable))
    if solver is not None:
        plant.model.opt.solver = getattr(mujoco.mjtSolver, f"mjSOL_{solver.upper()}")
    plant.reset(pose)
    m, d, belts = plant.model, plant.data, plant.terrain_layer.set_belt_speeds
    if nominal_contacts:
        _nominal_contacts(plant)
    nstep = round(dt_s / plant.timestep_s)
    start_xy = plant.state().pose[:2]
    iterations = 0
    start_cpu = time.process_time()
    for v_left, v_right in commands:
        belts(float(v_left), float(v_right))
        mujoco.mj_step(m, d, nstep=nstep)
        iterations += d.solver_niter[0]
    rtf = len(commands) * dt_s / (time.process_time() - start_cpu)
    return rtf, float(np.hypot(*(plant.state().pose[:2] - start_xy))), float(iterations) / len(commands)


def iterations_per_step(terrain: T.Terrain, pose: np.ndarray, commands: np.ndarray, *, layer: bool,
                        deformable: bool = False, dt_s: float = 0.02) -> float:
    """Mean solver iterations over every physics step of a replay of ``commands`` (untimed): through the plant
    (``layer``: the terrain layer and the drive every period) or on the bare model with nominal contacts."""
    step = mujoco.mj_step
    count = [0, 0]

    def every(m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        for _ in range(nstep):
            step(m, d)
            count[0] += int(d.solver_niter[0])
            count[1] += 1

    mujoco.mj_step = every
    try:
        if layer:
            plant = MujocoPlant(terrain, MujocoPlantConfig(deformable=deformable))
            plant.reset(pose)
            count[:] = [0, 0]
            for v_left, v_right in commands:
                plant.step(float(v_left), float(v_right), dt_s)
        else:
            plant = MujocoPlant(terrain, MujocoPlantConfig(deformable=deformable))
            plant.reset(pose)
            _nominal_contacts(plant)
            count[:] = [0, 0]
            nstep = round(dt_s / plant.timestep_s)
            for v_left, v_right in commands:
                plant.terrain_layer.set_belt_speeds(float(v_left), float(v_right))
                every(plant.model, plant.data, nstep)
    finally:
        mujoco.mj_step = step
    return count[0] / count[1]


def _nominal_contacts(plant: MujocoPlant) -> None:
    """Every pad at the material's μ_eff, every resistance actuator at its static share (bare_mujoco_rtf)."""
    m, layer = plant.model, plant.terrain_layer
    coefficients = plant.material_coefficients
    mu, f_r = float(coefficients["friction"][0]), float(coefficients["motion_resistance"][0])
    m.geom_friction[plant.pad_geom_ids, 0] = mu
    share_n = (layer.track_resistance + f_r) * plant.params.total_mass_kg * GRAVITY_MPS2 / layer.n_pads
    m.actuator_forcerange[layer.resistance_actuator_ids] = (-share_n, share_n)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON")
    parser.add_argument("--repeats", type=int, default=5, help="alternate measurements; medians are reported")
    parser.add_argument("--layer-kernel", choices=terrain_layer.KERNELS, default=COMPILED_IF_BUILT,
                        help="the terrain layer's implementation (default: compiled where built; numpy: the reference)")
    parser.add_argument("--deformable", action="store_true",
                        help="the sand deforms (0.1 m soil cells); adds the deformation's cost to the JSON")
    args = parser.parse_args(argv)
    terrain_layer.DEFAULT_KERNEL = args.layer_kernel       # every plant below is built with it
    terrain = rough_sand()
    deformable = bool(args.deformable)
    physics_runs, loop_runs, bare_runs, rigid_runs, unlimited_runs = [], [], [], [], []
    floor_runs: list[float] = []
    mj_step_shares: list[tuple[float, float, float]] = []
    bare_distance, floor_distance, bare_iterations = [], [], []
    by_solver: dict[str, list[float]] = {"CG": [], "Newton": []}
    every_step: list[tuple[float, float]] = []
    for _ in range(max(1, args.repeats)):
        loop_runs.append(closed_loop_run(terrain, deformable))
        mj_step_shares.append(closed_loop_mj_step_share(terrain, deformable))
        unlimited_runs.append(closed_loop_run(terrain, deformable, UNLIMITED)[0])
        pose, commands = loop_runs[-1][4], loop_runs[-1][5]
        physics_runs.append(physics_rtf(terrain, pose, commands, deformable=deformable))
        rtf, distance, iterations = bare_mujoco_rtf(terrain, pose, commands, deformable=deformable)
        bare_runs.append(rtf)
        bare_distance.append(distance)
        bare_iterations.append(iterations)
        rtf, distance, _ = bare_mujoco_rtf(terrain, pose, commands, deformable=deformable, nominal_contacts=False)
        floor_runs.append(rtf)
        floor_distance.append(distance)
        every_step.append((iterations_per_step(terrain, pose, commands, layer=True, deformable=deformable),
                           iterations_per_step(terrain, pose, commands, layer=False, deformable=deformable)))
        if deformable:
            rigid_runs.append(physics_rtf(terrain, pose, commands)[0])
        for solver, runs in by_solver.items():
            runs.append(bare_mujoco_rtf(terrain, pose, commands, solver=solver, deformable=deformable)[0])
    phys = float(np.median([p[0] for p in physics_runs]))
    loop = float(np.median([r[0] for r in loop_runs]))
    bare = float(np.median(bare_runs))
    reference = MujocoPlant(None)
    timestep_s = reference.timestep_s
    ratio = float(np.median([r[0] / p[0] for r, p in zip(loop_runs, physics_runs, strict=True)]))
    over_bare = float(np.median([r[0] / b for r, b in zip(loop_runs, bare_runs, strict=True)]))
    loop_sim_s, status = loop_runs[0][2], loop_runs[0][3]
    result = {"physics_rtf": phys, "closed_loop_rtf": loop, "closed_loop_over_physics": ratio,
              "bare_mujoco_rtf": bare, "closed_loop_over_bare": over_bare, "bare_mujoco_rtf_runs": bare_runs,
              "closed_loop_over_bare_runs": [r[0] / b for r, b in zip(loop_runs, bare_runs, strict=True)],
              "bare_contacts": "nominal: pads at mu_eff, resistance actuators at their static share",
              "bare_distance_m": float(np.median(bare_distance)),
              "closed_loop_distance_m": float(np.median([r[7] for r in loop_runs])),
              "bare_floor_friction_rtf": float(np.median(floor_runs)), "bare_floor_friction_rtf_runs": floor_runs,
              "bare_floor_friction_distance_m": float(np.median(floor_distance)),
              "closed_loop_mj_step_share": float(np.median([s[0] for s in mj_step_shares])),
              "closed_loop_mj_step_share_runs": [s[0] for s in mj_step_shares],
              # Per physics step: the closed loop's own mj_step against the bare model's (same steps, other states).
              "closed_loop_mj_step_us_per_step": 1e6 * float(np.median([s[1] for s in mj_step_shares])),
              "bare_mujoco_us_per_step": 1e6 * timestep_s / bare,
              "closed_loop_solver_iterations": float(np.median([s[2] for s in mj_step_shares])),
              "bare_solver_iterations": float(np.median(bare_iterations)),
              "plant_iterations_per_step": float(np.median([e[0] for e in every_step])),
              "bare_iterations_per_step": float(np.median([e[1] for e in every_step])),
              "iterations_ratio": float(np.median([e[0] / e[1] for e in every_step])),
              "closed_loop_over_bare_floor_friction": float(np.median(
                  [r[0] / b for r, b in zip(loop_runs, floor_runs, strict=True)])),
              "bare_mujoco_rtf_by_solver": {k: float(np.median(v)) for k, v in by_solver.items()},
              "bare_mujoco_rtf_by_solver_runs": by_solver,
              "physics_rtf_runs": [p[0] for p in physics_runs], "closed_loop_rtf_runs": [r[0] for r in loop_runs],
              "physics_rtf_wall_runs": [p[1] for p in physics_runs],
              "closed_loop_rtf_wall_runs": [r[1] for r in loop_runs],
              "closed_loop_sim_s": loop_sim_s, "closed_loop_status": status,
              "max_track_force_n": THEMIS.drive.max_force_n, "drive_limited_steps": loop_runs[0][6],
              "unlimited_closed_loop_rtf": float(np.median(unlimited_runs)), "unlimited_closed_loop_rtf_runs":
              unlimited_runs, "drive_limit_cost": float(np.median([1.0 - r[0] / u for r, u in zip(
                  loop_runs, unlimited_runs, strict=True)])),
              "terrain": repr(terrain), "controller": "hbz paper-real", "timestep_s": timestep_s,
              "solver": mujoco.mjtSolver(reference.model.opt.solver).name,
              "layer_kernel": args.layer_kernel, "cpu_count": os.cpu_count(), "load_average": os.getloadavg(),
              "terrain_deformable": deformable}
    if deformable:
        share = float(np.median([p[2] for p in physics_runs]))
        rigid = float(np.median(rigid_runs))
        result |= {"soil_cell_m": 0.1, "soil_kernel": terramechanics.DEFAULT_KERNEL, "deformation_share": share,
                   "deformation_share_runs": [p[2] for p in physics_runs],
                   "rigid_physics_rtf": rigid, "rigid_physics_rtf_runs": rigid_runs,
                   "physics_over_rigid": float(np.median([p[0] / r for p, r in zip(physics_runs, rigid_runs,
                                                                                     strict=True)]))}
    print(f"physics RTF      {phys:6.1f}x  (the closed loop's commands replayed open loop)")
    print(f"closed-loop RTF  {loop:6.1f}x  ({loop_sim_s:.1f} s simulated, run {status}); ratio {ratio:.2f}")
    print(f"bare mj_step RTF {bare:6.1f}x  (same model, no Python layer, nominal contacts); closed loop / bare "
          f"{over_bare:.2f}")
    print(f"  start-to-end distance: closed loop {result['closed_loop_distance_m']:.1f} m, bare "
          f"{result['bare_distance_m']:.1f} m; with the settle's floor friction (the earlier figure) "
          f"{result['bare_floor_friction_rtf']:.1f}x, {result['bare_floor_friction_distance_m']:.1f} m")
    print(f"  share of the closed loop's CPU inside mj_step {result['closed_loop_mj_step_share']:.2f} (an "
          f"instrumented run); per physics step its mj_step {result['closed_loop_mj_step_us_per_step']:.0f} us "
          f"({result['closed_loop_solver_iterations']:.2f} solver iterations), bare "
          f"{result['bare_mujoco_us_per_step']:.0f} us ({result['bare_solver_iterations']:.2f})")
    print(f"  solver iterations over every physics step: through the plant {result['plant_iterations_per_step']:.2f}, "
          f"bare {result['bare_iterations_per_step']:.2f} (ratio {result['iterations_ratio']:.2f})")
    print(f"drive-force limit: acted in {loop_runs[0][6]} physics steps; closed loop with an unlimited drive "
          f"{result['unlimited_closed_loop_rtf']:.1f}x, so the limit costs {100 * result['drive_limit_cost']:.1f} %")
    by_solver_text = ", ".join(f"{k} {v:.1f}x" for k, v in result["bare_mujoco_rtf_by_solver"].items())
    print(f"bare mj_step by solver: {by_solver_text}")
    print(f"(CPU time; wall clock: physics {np.median(result['physics_rtf_wall_runs']):.1f}x, closed loop "
          f"{np.median(result['closed_loop_rtf_wall_runs']):.1f}x)")
    if deformable:
        print(f"deformable sand ({result['soil_kernel']} soil kernel): soil update "
              f"{100 * result['deformation_share']:.0f} % of the physics replay's CPU; "
              f"rigid replay {result['rigid_physics_rtf']:.1f}x (deformable / rigid "
              f"{result['physics_over_rigid']:.2f})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result | {"provenance": provenance()}, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
