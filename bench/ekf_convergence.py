"""How fast the two EKFs find the paper's Table 2 parameters (measurement, not a test).

1. ICR EKF (6 states) on the Outward and Combined ICR plants driven open loop with varied belt speeds (the
   excitation of ``tests/test_ekfs.py``), σ = 0.01 m / 1° pose noise at 50 Hz: mean estimate over 5 s windows,
   paper-sim tuning (P0(ICR) = 0.01² m²) versus an uninformative prior (P0(ICR) = 2² m²).
2. Disturbance EKF inside ADRC, closed loop on an Outward S-course: α̂3 fed the applied U′ versus the nominal U.

Run: ``.venv/bin/python bench/ekf_convergence.py`` (about 3 s).
"""

from __future__ import annotations

import math

import numpy as np

import tracksim_controllers as controllers
from tracksim.core.kinematic import TABLE2_CONDITIONS, KinematicPlant
from tracksim.core.paths import Arc, Course
from tracksim.core.sensors import NavSensor, Sensors
from tracksim.core.sim import LoopConfig, run_closed_loop
from tracksim_controllers.conventions import icr_body_twist, unicycle_to_tracks
from tracksim_controllers.icr_ekf import IcrEkf, IcrEkfParams

DT_S = 0.02


def _tracks(t: float) -> tuple[float, float]:
    v = 2.0 + math.sin(0.31 * t)
    return unicycle_to_tracks(v, 1.2 * math.sin(0.53 * t) + 0.4 * math.sin(1.7 * t))


def icr_convergence(condition: str, p0_icr_std_m: float, duration_s: float = 120.0) -> list[tuple[float, tuple]]:
    icrs = TABLE2_CONDITIONS[condition]
    rng = np.random.default_rng(7)
    ekf = IcrEkf(IcrEkfParams(p0_icr_std_m=p0_icr_std_m))
    pose = np.zeros(3)
    ekf.initialize(pose)
    history = []
    for k in range(int(duration_s / DT_S)):
        u = _tracks(k * DT_S)
        v_x, v_y, w = icr_body_twist(*u, *icrs)
        for _ in range(10):
            c, s = math.cos(pose[2]), math.sin(pose[2])
            pose = pose + DT_S / 10 * np.array([v_x * c - v_y * s, v_x * s + v_y * c, w])
        ekf.predict_step(u, DT_S)
        ekf.update_pose(pose + rng.normal(0.0, [0.01, 0.01, math.radians(1.0)]))
        history.append(ekf.icr)
    history = np.array(history)
    window = int(5.0 / DT_S)
    return [(t, tuple(round(float(v), 3) for v in history[int(t / DT_S) - window:int(t / DT_S)].mean(axis=0)))
            for t in (10, 20, 40, 60, 120) if t <= duration_s]


def adrc_alpha3(feed: str) -> float:
    ctl = controllers.make("adrc")
    if feed == "nominal":  # the mistake disturbance_ekf's docstring warns of: the EKF sees Morin's U, not U′
        original = ctl.compute

        def compute(observation, path, dt_s):
            command = original(observation, path, dt_s)
            d = ctl.diagnostics()
            ctl._last_command = (d["uncompensated_speed_mps"], d["uncompensated_yaw_rate_radps"])
            return command

        ctl.compute = compute
    path = Course.from_segments(
        [Arc(radius_m=8.0, angle_rad=math.pi / 2), Arc(radius_m=8.0, angle_rad=-math.pi / 2)] * 3)
    result = run_closed_loop(KinematicPlant.for_condition("outward"), ctl, path,
                             NavSensor(Sensors(noise=False), np.random.default_rng(0)), (0.0, 0.0, 0.0),
                             LoopConfig(timeout_s=60.0))
    alpha_3 = result.trajectory.diagnostics()["alpha_3"]
    return float(np.mean(alpha_3[len(alpha_3) // 2:]))


def main() -> None:
    for condition in ("outward", "combined"):
        print(f"ICR EKF, {condition} {TABLE2_CONDITIONS[condition]}:")
        for p0 in (0.01, 2.0):
            print(f"  P0(ICR) = {p0}^2:", "  ".join(f"t={t}s {est}" for t, est in icr_convergence(condition, p0)))
    for feed in ("applied", "nominal"):
        print(f"ADRC on Outward S-course, EKF fed the {feed} command: mean alpha_3 (second half) = "
              f"{adrc_alpha3(feed):.3f}")


if __name__ == "__main__":
    main()
