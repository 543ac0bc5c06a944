"""Ten-minute soak of the MuJoCo plant at 5 m/s over rough terrain (0.3 m amplitude) and a 15° ramp.

The vehicle circles (radius 35 m) on a 256×256 heightfield over 100 m × 100 m of dry sand with 0.3 m fractal
amplitude, crossing a 15° ramp up to a 5.4 m plateau and back down on every lap. Prints the largest chassis speed,
tilt and station velocity, and whether any NaN or divergence occurred. Usage: ``python bench/soak.py [--minutes M]``.
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402

from tracksim.core.plant import PlantDiverged  # noqa: E402
from tracksim.physics import terrain as T  # noqa: E402
from tracksim.physics.mujoco_plant import MujocoPlant  # noqa: E402
from tracksim_controllers.conventions import wrap_angle  # noqa: E402

RADIUS_M = 35.0
SPEED_MPS = 5.0


def soak_terrain(seed: int = 0) -> T.Terrain:
    ter = T.fractal(np.random.default_rng(seed), half_size_m=50.0, resolution=256, amplitude_m=0.3,
                    wavelength_m=8.0, material="dry-sand")
    # ramp across x = 10..30 m, plateau beyond
    ter = T.Slope(angle_rad=math.radians(15.0), start_x_m=10.0, end_x_m=30.0).apply(ter)
    return T.Pad(center_xy_m=(0.0, -RADIUS_M), radius_m=4.0, blend_m=2.0).apply(ter)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    args = parser.parse_args(argv)
    plant = MujocoPlant(soak_terrain())
    state = plant.reset((0.0, -RADIUS_M, 0.0))         # on the circle, heading counter-clockwise
    n = round(args.minutes * 60.0 / 0.02)
    max_speed = max_tilt = max_dof_speed = 0.0
    z_range = [math.inf, -math.inf]
    status = "ok"
    start = time.perf_counter()
    try:
        for _ in range(n):
            x, y, yaw = state.pose
            radius = math.hypot(x, y)
            tangent = math.atan2(y, x) + 0.5 * math.pi
            yaw_rate = SPEED_MPS / RADIUS_M + 0.3 * (radius - RADIUS_M) - 1.0 * wrap_angle(yaw - tangent)
            half = 0.5 * yaw_rate * plant.gauge_m
            state = plant.step(SPEED_MPS - half, SPEED_MPS + half, 0.02)
            max_speed = max(max_speed, float(np.linalg.norm(state.twist[:2])))
            max_dof_speed = max(max_dof_speed, float(np.abs(plant.data.qvel).max()))
            max_tilt = max(max_tilt, math.acos(min(1.0, float(plant.data.xmat[plant.chassis_body_id][8]))))
            z_range = [min(z_range[0], state.z_m), max(z_range[1], state.z_m)]
    except PlantDiverged as exc:
        status = f"diverged: {exc}"
    wall = time.perf_counter() - start
    finite = bool(np.all(np.isfinite(plant.data.qpos)) and np.all(np.isfinite(plant.data.qvel)))
    print(f"simulated {state.time_s:.1f} s in {wall:.1f} s wall (RTF {state.time_s / wall:.1f}x); status {status}")
    print(f"max planar speed {max_speed:.2f} m/s, max |qvel| {max_dof_speed:.2f}, max tilt "
          f"{math.degrees(max_tilt):.1f}°, CoM z in [{z_range[0]:.2f}, {z_range[1]:.2f}] m, finite state: {finite}")
    return 0 if status == "ok" and finite else 1


if __name__ == "__main__":
    raise SystemExit(main())
