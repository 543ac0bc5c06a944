"""Real-time factors of the MuJoCo plant on a 256×256 heightfield of rough sand (issue 3, item 6).

* closed_loop_rtf: simulated / wall time of a full ``tracksim.sim.run_closed_loop`` (HBZ controller with its ICR
  EKF, paper-real tuning, at 50 Hz; noisy 50 Hz navigation sensor; recording) along the Figure-3-like path.
* physics_rtf: the same for ``MujocoPlant.step`` alone (MuJoCo + the numpy terrain layer), replaying that run's
  belt-speed commands open loop, so both figures cover the same manoeuvres.

Both are measured in one run on one core, ``--repeats`` times alternately (default 3); the reported figures are the
medians, because the 2-core CI/VM machines are shared and single measurements swing by 2x under load (all values
are kept in the JSON). Usage: ``python bench/realtime.py [--json FILE] [--repeats N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402

from tracksim import terrain as T  # noqa: E402
from tracksim.mujoco_plant import MujocoPlant  # noqa: E402


def rough_sand(seed: int = 0) -> T.Terrain:
    """256×256 vertices over 100 m × 100 m (0.39 m cells), 0.1 m amplitude, 4 m wavelength, dry sand."""
    return T.rough_course(np.random.default_rng(seed), half_size_m=50.0, resolution=256, amplitude_m=0.1,
                          wavelength_m=4.0, material="dry-sand")


def closed_loop_run(terrain: T.Terrain) -> tuple[float, float, str, np.ndarray, np.ndarray]:
    """One closed-loop run; returns (RTF, simulated time [s], status, start pose, commands (n, 2) [m/s])."""
    import controllers
    from tracksim.paths import figure3_path
    from tracksim.sensors import NavSensor, NavSensorConfig
    from tracksim.sim import LoopConfig, run_closed_loop

    path = figure3_path("arcs-r3")
    plant = MujocoPlant(terrain)
    controller = controllers.make("hbz", "paper-real")
    sensor = NavSensor(NavSensorConfig(), np.random.default_rng(0))
    pose = np.array(path.pose_at(0.0))
    start = time.perf_counter()
    result = run_closed_loop(plant, controller, path, sensor, pose, LoopConfig(timeout_s=150.0))
    wall = time.perf_counter() - start
    tr = result.trajectory
    commands = np.column_stack([tr["cmd_v_left_mps"], tr["cmd_v_right_mps"]])
    sim_time = len(commands) * LoopConfig().dt_s
    return sim_time / wall, sim_time, result.status, pose, commands


def physics_rtf(terrain: T.Terrain, pose: np.ndarray, commands: np.ndarray, dt_s: float = 0.02) -> float:
    """Replay the closed loop's belt-speed commands open loop: the same physics without controller, EKF, sensor."""
    plant = MujocoPlant(terrain)
    plant.reset(pose)
    start = time.perf_counter()
    for v_left, v_right in commands:
        plant.step(float(v_left), float(v_right), dt_s)
    return len(commands) * dt_s / (time.perf_counter() - start)


def follow_check() -> dict[str, float]:
    """Cross-track RMS [m] of each controller (paper-real, V_m = 1 m/s) on the Figure-3-like path, flat concrete,
    exact sensors: the issue's 3D-plant acceptance (< 0.3 m), for a quick look before the lead's test exists."""
    import controllers
    from tracksim.paths import figure3_path
    from tracksim.sensors import NavSensor, NavSensorConfig
    from tracksim.sim import LoopConfig, run_closed_loop

    path = figure3_path("arcs-r3")
    out = {}
    for name in controllers.CONTROLLER_NAMES:
        result = run_closed_loop(MujocoPlant(None, material="concrete"), controllers.make(name, "paper-real"), path,
                                 NavSensor(NavSensorConfig(noise=False), np.random.default_rng(0)),
                                 np.array(path.pose_at(0.0)), LoopConfig(timeout_s=200.0))
        errors = result.trajectory["cross_track_error_m"]
        out[name] = float(np.sqrt(np.mean(errors**2)))
        print(f"{name:6s} {result.status:9s} cross-track RMS {out[name]:.3f} m, max {np.abs(errors).max():.3f} m")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON")
    parser.add_argument("--repeats", type=int, default=3, help="alternate measurements; medians are reported")
    parser.add_argument("--follow-check", action="store_true",
                        help="also print each controller's cross-track RMS on flat concrete")
    args = parser.parse_args(argv)
    terrain = rough_sand()
    physics_runs, loop_runs = [], []
    for _ in range(max(1, args.repeats)):
        loop_runs.append(closed_loop_run(terrain))
        physics_runs.append(physics_rtf(terrain, loop_runs[-1][3], loop_runs[-1][4]))
    phys = float(np.median(physics_runs))
    loop = float(np.median([r[0] for r in loop_runs]))
    loop_sim_s, status = loop_runs[0][1], loop_runs[0][2]
    result = {"physics_rtf": phys, "closed_loop_rtf": loop, "closed_loop_over_physics": loop / phys,
              "physics_rtf_runs": physics_runs, "closed_loop_rtf_runs": [r[0] for r in loop_runs],
              "closed_loop_sim_s": loop_sim_s, "closed_loop_status": status,
              "terrain": repr(terrain), "controller": "hbz paper-real", "timestep_s": 0.002,
              "cpu_count": os.cpu_count(), "load_average": os.getloadavg()}
    print(f"physics RTF      {phys:6.1f}x  (the closed loop's commands replayed open loop)")
    print(f"closed-loop RTF  {loop:6.1f}x  ({loop_sim_s:.1f} s simulated, run {status}); ratio {loop / phys:.2f}")
    if args.follow_check:
        result["flat_concrete_cross_track_rms_m"] = follow_check()
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
