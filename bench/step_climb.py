"""Which steps the MuJoCo vehicle climbs: step height × approach speed × material, one straight run each.

The terrain and the criterion of ``tests/test_mujoco_plant.py``: a step across the track at x = 3 m with a
near-vertical face (0.05 m cells: 85°), the vehicle reset at x = −1 m and driven straight at the commanded track
speed for 4 s + 8 m / speed; climbed = the chassis ends higher than com_height + step − 0.05 m. Each line also gives
the final x of the front of the track assembly (the face is at 3.0 m: below it the vehicle stopped at the face, not
through it), and the front idlers' contact with the step: the peak normal force of the left idler [kN] and how long
it carries more than 1 kN at the first touch [s] with the impulse of that touch [kN s] (the impact), and when an idler
first touches the edge's top [s].
The vehicle class is expected to stop at about its idler top (roller clearance + diameter = 0.49 m). Usage:
``python bench/step_climb.py [--material NAME]... [--speed MPS]... [--height M]... [--json FILE]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os

import mujoco
import numpy as np

os.environ.setdefault("MUJOCO_GL", "disable")

from tracksim.output.provenance import provenance
from tracksim.physics import terrain as T  # noqa: E402
from tracksim.physics.mujoco_plant import MujocoPlant  # noqa: E402
from tracksim.physics.vehicle import THEMIS, VehicleParams  # noqa: E402

FACE_X_M = 3.0


def climb(material: str, speed_mps: float, height_m: float, vehicle: VehicleParams = THEMIS
          ) -> dict[str, float | bool | str]:
    """One approach to a ``height_m`` [m] step on ``material`` at ``speed_mps`` [m/s]."""
    ter = T.Step(height_m=height_m, x_m=FACE_X_M).apply(
        T.flat(half_size_m=(15.0, 6.0), resolution=(601, 49), material=material))
    plant = MujocoPlant(ter, vehicle=vehicle)
    plant.reset((-1.0, 0.0, 0.0))
    m, d = plant.model, plant.data
    idlers = {m.geom("themis/roller_fL").id: 0, m.geom("themis/roller_fR").id: 1}
    period_s = 0.002                             # one physics step per call: the contacts of every step
    peak_n, loaded_s, impulse_ns, edge_s, first_touch_over = 0.0, 0.0, 0.0, None, False
    force = np.zeros(6)
    for _ in range(round((4.0 + 8.0 / speed_mps) / period_s)):
        state = plant.step(speed_mps, speed_mps, period_s)
        left_n, at_edge = 0.0, False
        for i in range(d.ncon):
            contact = d.contact[i]
            side = idlers.get(contact.geom1, idlers.get(contact.geom2))
            if side is None:
                continue
            mujoco.mj_contactForce(m, d, i, force)
            left_n += force[0] if side == 0 else 0.0
            at_edge = at_edge or contact.pos[2] > height_m - 0.02
        if left_n > 1e3 and not first_touch_over:
            loaded_s += period_s
            impulse_ns += left_n * period_s
            peak_n = max(peak_n, left_n)
        elif loaded_s > 0.0:
            first_touch_over = True
        if at_edge and edge_s is None:
            edge_s = state.time_s
    front = float(state.pose[0]) + THEMIS.roller_x_m + THEMIS.roller_radius_m
    return {"material": material, "speed_mps": speed_mps, "height_m": height_m,
            "climbed": bool(state.z_m > THEMIS.com_height_m + height_m - 0.05), "front_x_m": front,
            "z_m": float(state.z_m), "impact_peak_left_idler_kn": peak_n / 1e3, "impact_duration_s": loaded_s,
            "impact_impulse_left_idler_kns": impulse_ns / 1e3,
            "edge_contact_s": edge_s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--material", action="append", help="default: dry-sand")
    parser.add_argument("--speed", type=float, action="append", help="approach speed [m/s]; default 1 and 2")
    parser.add_argument("--height", type=float, action="append", help="step height [m]; default 0.45 … 0.6")
    parser.add_argument("--max-track-force", type=float, metavar="N",
                        help="the drive-force limit per track [N] (default: the vehicle's; inf: none)")
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    vehicle = THEMIS if args.max_track_force is None else dataclasses.replace(
        THEMIS, drive=dataclasses.replace(THEMIS.drive, max_force_n=args.max_track_force))
    print(f"drive-force limit {vehicle.drive.max_force_n:.0f} N per track")
    idler_top = THEMIS.roller_clearance_m + 2.0 * THEMIS.roller_radius_m
    print(f"idler top {idler_top:.2f} m above flat ground; face at x = {FACE_X_M} m")
    rows = []
    for material in args.material or ["dry-sand"]:
        for speed in args.speed or [1.0, 2.0]:
            for height in args.height or [0.45, 0.5, 0.55, 0.6]:
                row = climb(material, speed, height, vehicle)
                rows.append(row)
                edge = "never" if row["edge_contact_s"] is None else f"{row['edge_contact_s']:.2f} s"
                print(f"{material:12s} {speed:4.1f} m/s  step {height:.2f} m: "
                      f"{'climbed' if row['climbed'] else 'stopped'} (track front at x = {row['front_x_m']:.2f} m, "
                      f"z = {row['z_m']:.2f} m); left idler at first touch: peak "
                      f"{row['impact_peak_left_idler_kn']:.0f} kN, {row['impact_duration_s']:.3f} s over 1 kN, "
                      f"impulse {row['impact_impulse_left_idler_kns']:.2f} kN s; "
                      f"edge top touched: {edge}", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"idler_top_m": idler_top, "face_x_m": FACE_X_M,
                       "max_track_force_n": vehicle.drive.max_force_n, "runs": rows, "provenance": provenance()},
                      fh, indent=2)


if __name__ == "__main__":
    main()
