"""Health of the two EKFs over long closed-loop runs: consistency, covariance and clamps.

Each EKF runs inside its controller (the ICR EKF inside HBZ, the disturbance EKF inside ADRC), paper-sim tuning,
on the ICR kinematic plant (``tracksim/core/kinematic.py``) under each Table 2 condition, with the navigation
noise of Table 8 (σ = 0.01 m, 1° at 50 Hz, the filters' own R), on three long courses:

* ``straight``: one straight line (the ICRs and the α's are not excited);
* ``curved``: 8 m half-circles alternating left and right (always turning);
* ``mixed``: 30–120 m straights joined by 6–10 m quarter turns both ways (the Combined trouble case).

Reported per run, over the samples after the first minute (the transient of the initial estimates):

* ``nis``: mean normalised innovation squared yᵀS⁻¹y (3 dof; per-sample 95 % χ² band [0.22, 9.35]);
* ``nees``: ICR EKF only, mean normalised estimation error squared (6 dof, truth = plant pose and Table 2 ICRs;
  per-sample 95 % χ² band [1.24, 14.45]) and ``nees_in``, the fraction of samples inside that band;
* ``eig_min``, ``eig_max``: extreme eigenvalues of P over the run (sampled every second), ``cond``: the largest
  condition number, ``eig_end``: the largest eigenvalue at the end; ``sym``: largest ‖P − Pᵀ‖/‖P‖;
* ``clamp``: ADRC only, fraction of steps with any α̂_i outside [alpha_min, alpha_max] (the α clamp active);
* ``nan``: any non-finite value in x̂ or P; ``spd``: P symmetric positive definite at every sample;
* the final estimates (ICRs, or α̂ and β̂).

Usage: ``python bench/ekf_health.py [--minutes 60] [--jobs 2] [--ekf icr|disturbance] [--json out.json]``.
The default is 5 simulated minutes per run (24 runs, about 4 min of CPU); the acceptance figures use
``--minutes 60``. Runs are independent processes (``--jobs``).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import sys
import time

import numpy as np

import tracksim_controllers as controllers
from tracksim.core.kinematic import TABLE2_CONDITIONS, KinematicPlant
from tracksim.core.paths import Arc, Course, Straight
from tracksim.core.sensors import NavSensor, Sensors
from tracksim.output.provenance import provenance
from tracksim_controllers.conventions import wrap_angle

DT_S = 0.02
SPEED_BOUND_MPS = 5.2  # HBZ's V_m and ADRC's v_r are 5 m/s: the course must outlast the run
WARMUP_S = 60.0
EIG_EVERY = 50  # steps between eigenvalue samples (1 s)
NIS_BAND = (0.2158, 9.348)  # χ²₃ 2.5 % and 97.5 %
NEES_BAND = (1.2373, 14.449)  # χ²₆ 2.5 % and 97.5 %

_CURVED_CYCLE = [Arc(radius_m=8.0, angle_rad=math.pi), Arc(radius_m=8.0, angle_rad=-math.pi)]
_MIXED_CYCLE = [Straight(length_m=80.0), Arc(radius_m=8.0, angle_rad=math.pi / 2), Straight(length_m=40.0),
                Arc(radius_m=8.0, angle_rad=-math.pi / 2), Straight(length_m=120.0),
                Arc(radius_m=6.0, angle_rad=-math.pi / 2), Straight(length_m=30.0),
                Arc(radius_m=10.0, angle_rad=math.pi / 2)]
COURSES = ("straight", "curved", "mixed")
EKFS = {"icr": "hbz", "disturbance": "adrc"}


def build_course(name: str, length_m: float) -> Course:
    """A course of at least ``length_m`` [m] (0.1 m samples: chord error < 0.2 mm on the 6 m arcs)."""
    if name == "straight":
        return Course.from_segments([Straight(length_m=length_m)], spacing_m=0.1)
    cycle = _CURVED_CYCLE if name == "curved" else _MIXED_CYCLE
    cycle_length = sum(s.length_m if isinstance(s, Straight) else s.radius_m * abs(s.angle_rad) for s in cycle)
    return Course.from_segments(cycle * int(math.ceil(length_m / cycle_length)), spacing_m=0.1)


def run(ekf_name: str, course_name: str, condition: str, minutes: float, seed: int = 0) -> dict[str, object]:
    """One closed-loop run; returns the health figures of its EKF."""
    duration_s = 60.0 * minutes
    course = build_course(course_name, SPEED_BOUND_MPS * duration_s + 50.0)
    controller = controllers.make(EKFS[ekf_name], "paper-sim")
    ekf = controller.ekf
    plant = KinematicPlant.for_condition(condition)
    sensor = NavSensor(Sensors(), np.random.default_rng(seed))
    state = plant.reset(np.zeros(3))
    true_icr = np.array(TABLE2_CONDITIONS[condition])
    params = controller.params
    n_steps = int(round(duration_s / DT_S))
    warmup = int(round(WARMUP_S / DT_S))
    nis, nees = [], []
    clamped = 0
    eig_min, eig_max, cond, sym = math.inf, 0.0, 0.0, 0.0
    nan, spd = False, True
    max_abs_y_e = 0.0
    s_hint = 0.0
    start = time.process_time()
    for k in range(n_steps):
        obs = sensor.observe(state)
        cmd = controller.compute(obs, course, DT_S)
        x, P = ekf.x, ekf.P
        if not (np.isfinite(x).all() and np.isfinite(P).all()):
            nan = True
            break
        after_warmup = k >= warmup
        if after_warmup and obs.pose_is_new and k > 0:
            y = ekf.y
            nis.append((y.T @ ekf.SI @ y).item())
            if ekf_name == "icr":
                err = x[:, 0] - np.concatenate([state.pose, true_icr])
                err[2] = wrap_angle(float(err[2]))
                nees.append(float(err @ np.linalg.solve(P, err)))
        if ekf_name == "disturbance" and after_warmup:
            alpha = ekf.x[3:6, 0]
            clamped += bool(np.any(alpha < params.alpha_min) or np.any(alpha > params.alpha_max))
        if k % EIG_EVERY == 0 or k == n_steps - 1:
            sym = max(sym, float(np.linalg.norm(P - P.T) / np.linalg.norm(P)))
            eig = np.linalg.eigvalsh(0.5 * (P + P.T))
            spd &= bool(eig[0] > 0.0)
            eig_min, eig_max = min(eig_min, float(eig[0])), max(eig_max, float(eig[-1]))
            cond = max(cond, float(eig[-1] / eig[0]) if eig[0] > 0 else math.inf)
            eig_end = float(eig[-1])
        v_left, v_right = cmd.track_speeds(plant.gauge_m)
        state = plant.step(v_left, v_right, DT_S)
        if k % EIG_EVERY == 0:
            s_hint, _, y_e, _ = course.errors(*state.pose, s_hint, 12.0)
            max_abs_y_e = max(max_abs_y_e, abs(y_e))
    row: dict[str, object] = {
        "ekf": ekf_name, "course": course_name, "condition": condition, "minutes": minutes,
        "nan": nan, "spd": spd, "sym": sym, "eig_min": eig_min, "eig_max": eig_max, "eig_end": eig_end,
        "cond": cond, "nis": float(np.mean(nis)) if nis else math.nan,
        "nis_in": float(np.mean([NIS_BAND[0] <= v <= NIS_BAND[1] for v in nis])) if nis else math.nan,
        "max_abs_y_e_m": max_abs_y_e, "cpu_s": round(time.process_time() - start, 1),
    }
    if ekf_name == "icr":
        row["nees"] = float(np.mean(nees)) if nees else math.nan
        row["nees_in"] = float(np.mean([NEES_BAND[0] <= v <= NEES_BAND[1] for v in nees])) if nees else math.nan
        row["estimate"] = [round(v, 3) for v in ekf.icr]
    else:
        row["clamp"] = clamped / max(1, n_steps - warmup)
        row["estimate"] = [round(v, 3) for v in (*ekf.alpha, *ekf.beta)]
    return row


def _run_star(args: tuple) -> dict[str, object]:
    return run(*args)


def format_table(rows: list[dict[str, object]]) -> str:
    head = (f"{'ekf':12s}{'course':9s}{'condition':10s}{'nan':>4s}{'spd':>4s}{'eig_min':>10s}{'eig_max':>10s}"
            f"{'eig_end':>10s}{'cond':>10s}{'nis':>7s}{'nees':>8s}{'nees_in':>8s}{'clamp':>7s}{'|y_e|max':>9s}"
            "  estimate")
    lines = [head]
    for r in rows:
        nees = f"{r['nees']:8.2f}{r['nees_in']:8.2f}" if "nees" in r else f"{'':8s}{'':8s}"
        clamp = f"{r['clamp']:7.3f}" if "clamp" in r else f"{'':7s}"
        lines.append(
            f"{r['ekf']:12s}{r['course']:9s}{r['condition']:10s}{'Y' if r['nan'] else '-':>4s}"
            f"{'Y' if r['spd'] else 'N':>4s}{r['eig_min']:10.2e}{r['eig_max']:10.2e}{r['eig_end']:10.2e}"
            f"{r['cond']:10.1e}{r['nis']:7.2f}{nees}{clamp}{r['max_abs_y_e_m']:9.3f}  {r['estimate']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=5.0, help="simulated minutes per run (default 5)")
    parser.add_argument("--jobs", type=int, default=1, help="parallel processes (default 1)")
    parser.add_argument("--ekf", choices=sorted(EKFS), nargs="*", default=sorted(EKFS))
    parser.add_argument("--courses", choices=COURSES, nargs="*", default=list(COURSES))
    parser.add_argument("--conditions", choices=sorted(TABLE2_CONDITIONS), nargs="*", default=list(TABLE2_CONDITIONS))
    parser.add_argument("--json", default=None, help="write the rows to this file")
    args = parser.parse_args(argv)
    if not args.minutes > 0 or not args.jobs >= 1:
        print(f"ekf_health: --minutes {args.minutes} --jobs {args.jobs} — both must be positive", file=sys.stderr)
        return 2
    tasks = [(e, c, k, args.minutes) for e in args.ekf for c in args.courses for k in args.conditions]
    start = time.monotonic()
    if args.jobs == 1:
        rows = [run(*t) for t in tasks]
    else:
        with multiprocessing.get_context("fork").Pool(args.jobs) as pool:
            rows = pool.map(_run_star, tasks, chunksize=1)
    print(format_table(rows))
    print(f"{len(rows)} runs of {args.minutes:g} simulated min, {sum(r['cpu_s'] for r in rows):.0f} s CPU, "
          f"{time.monotonic() - start:.0f} s wall")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "provenance": provenance()}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
