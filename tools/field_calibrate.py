"""Calibration protocol of the field check: choose the variability on the straight experiments only,
then predict the curved one with nothing changed.

Protocol (every candidate inside the documented plausible ranges of its sources; no per-experiment values):

1. Candidates: dotted scenario overrides (:data:`LEVELS`), the same for every experiment: each source group
   (navigation errors; ground = soil fields + ISO 8608 roughness; drive errors) at the middle of its documented
   plausible range and, one group at a time, at its low and high end. Coordinate search: start from mid
   everywhere; for each group in turn keep the level that scores best; one pass (``--passes`` for more).
2. Score of a candidate, from ``straight-1m`` (Table 4) only: a proper score, the mean over the 12 Table 4 cells
   of the cell's CRPS (``tracksim.core.scores.crps``: the field value against the simulated replications) divided
   by its metric's scale (the mean Table 4 value of that metric, so that the two metrics in m and the two in rad
   count alike): the field check's ``scaled_crps`` (``tracksim.studies.field_check.cell_summary``); smaller is
   better. Unlike the count of cells inside a band, it does not reward spread: a wider band lowers the CRPS only
   where it moves probability towards the field value. The
   ``straight-2m`` experiment (Fig. 6–8) has no table to score; its EKF estimates (HBZ's ICRs, ADRC's α̂3) are in
   the field check's ``details.csv`` and ``--ekf-study`` (the variability sources are not meant to move them:
   they follow the soil's f_r, fixed in ``tracksim/physics/materials.py``).
3. Prediction: the chosen candidate runs ``curved`` (Table 5) once, with the same seeds scheme; nothing is changed
   after looking at it. The ablation runs the chosen candidate with each source off in turn on all experiments.
4. Everything is written to ``--out``: ``calibration.json`` (candidates, scores, choice, prediction, ablation) and
   each check's own directory.
5. The chosen values are written into the three shipped field scenarios (``scenarios/sand-*.toml``: their
   ``[sensors]`` error keys, ``[terrain.roughness]``, ``[terrain.soil_variation]``, ``[plant.drive_errors]``),
   which ``tracksim field-check`` and ``tracksim run`` then use by default.

``--ekf-study`` instead runs only ``straight-2m`` under a few navigation variants (latency, heading drift, none) and
prints what the simulated EKFs estimate.

Run: ``.venv/bin/python tools/field_calibrate.py --replications 8 --out runs/field-calibration`` (about 50 CPU
minutes; see the README); ``--replications 2 --max-time 5`` checks the machinery.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from tracksim.studies import field_check as fc


def _nav(sigma_m: float, correlation_s: float, bias_rad: float, drift_rad: float, outage_hz: float,
         outage_s: float) -> dict[str, Any]:
    return {"sensors.position_error_sigma_m": sigma_m, "sensors.position_error_correlation_s": correlation_s,
            "sensors.heading_bias_sigma_rad": bias_rad, "sensors.heading_drift_sigma_rad": drift_rad,
            "sensors.heading_drift_correlation_s": 60.0, "sensors.outage_rate_hz": outage_hz,
            "sensors.outage_mean_duration_s": outage_s}


def _ground(friction_cv: float, resistance_cv: float, length_m: float, iso_class: str) -> dict[str, Any]:
    return {"terrain.soil_variation": {"friction_cv": friction_cv, "resistance_cv": resistance_cv,
                                       "correlation_length_m": length_m},
            "terrain.roughness": {"iso8608_class": iso_class, "longest_wavelength_m": 5.0}}


def _drive(sigma: float, correlation_s: float, dead_band_mps: float) -> dict[str, Any]:
    return {"plant.drive_errors": {"gain_error_sigma": sigma, "gain_error_correlation_s": correlation_s,
                                   "dead_band_mps": dead_band_mps}}


#: Low / mid / high ends of each source group's plausible range (the sources' docstrings), as dotted scenario
#: overrides applied alike to every experiment. The start spread is not a knob: it is part of each experiment's
#: description (the paper's curved runs "did not start in the same initial position"; the straight ones started
#: at a set offset), written in its scenario file.
LEVELS: dict[str, dict[str, dict[str, Any]]] = {
    "nav": {"low": _nav(0.01, 10.0, 0.002, 0.002, 0.0, 1.0),
            "mid": _nav(0.05, 30.0, 0.005, 0.005, 1.0 / 120.0, 1.0),
            "high": _nav(0.1, 120.0, 0.01, 0.015, 1.0 / 60.0, 3.0)},
    "ground": {"low": _ground(0.03, 0.1, 2.0, "D"), "mid": _ground(0.07, 0.2, 5.0, "E"),
               "high": _ground(0.1, 0.3, 10.0, "F")},
    "drive": {"low": _drive(0.005, 5.0, 0.02), "mid": _drive(0.02, 20.0, 0.05), "high": _drive(0.03, 60.0, 0.1)},
}


def candidate(levels: dict[str, str]) -> dict[str, Any]:
    """The variability overrides with each group at the given level."""
    changes: dict[str, Any] = {}
    for group, level in levels.items():
        changes |= LEVELS[group][level]
    return changes


def score(summary: dict[str, Any], experiment: str = "straight-1m") -> float:
    """The calibration's objective: the scaled CRPS of one experiment's cells (module docstring; smaller is
    better; inf without scored cells)."""
    value = summary[experiment].get("scaled_crps")
    return math.inf if value is None else float(value)


def _check(out: Path, name: str, variability: dict[str, Any], experiments: list[str], args: argparse.Namespace) \
        -> dict[str, Any]:
    start = time.perf_counter()
    document = fc.run_field_check(out / name, args.replications, experiments=experiments, variability=variability,
                                  root_seed=args.seed, jobs=args.jobs, max_time_s=args.max_time)
    print(f"  {name}: {time.perf_counter() - start:.0f} s wall, CPU per replication "
          f"{document['meta']['cpu_s_per_replication']}", file=sys.stderr)
    return document


def _estimates(out: Path, name: str) -> dict[str, float]:
    """Medians over the straight-2m replications of the EKF estimates in ``details.csv``."""
    import csv

    with (out / name / "details.csv").open() as handle:
        rows = [r for r in csv.DictReader(handle) if r["experiment"] == "straight-2m"]
    result = {}
    for controller, key in (("hbz", "icr_y_left_m"), ("hbz", "icr_y_right_m"), ("adrc", "alpha_3"),
                            ("morin", "fit_icr_y_left_m"), ("morin", "fit_icr_y_right_m")):
        values = [float(r[key]) for r in rows if r["controller"] == controller and r[key]]
        result[f"{controller}.{key}"] = float(np.median(values)) if values else math.nan
    return result


def calibrate(args: argparse.Namespace) -> dict[str, Any]:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    levels = dict.fromkeys(LEVELS, "mid")
    tried: dict[str, Any] = {}

    def evaluate(levels: dict[str, str]) -> float:
        name = "-".join(f"{g}_{lv}" for g, lv in levels.items())
        if name not in tried:
            done = out / name / "field_check.json"
            document = json.loads(done.read_text()) if done.exists() else None
            if document is None or document["meta"]["replications"] != args.replications \
                    or document["meta"]["status"] != "done" \
                    or document["variability"]["overrides"] != candidate(levels):
                document = _check(out, name, candidate(levels), ["straight-1m"], args)
            entry = document["summary"]["straight-1m"]
            tried[name] = {"levels": dict(levels), "scaled_crps": score(document["summary"]),
                           "inside": entry.get("inside"), "mean_crps": entry.get("mean_crps")}
            print(f"  {name}: Table 4 scaled CRPS {tried[name]['scaled_crps']:.4f}, inside "
                  f"{tried[name]['inside']}/12", file=sys.stderr)
        return float(tried[name]["scaled_crps"])

    best = evaluate(levels)
    for _ in range(args.passes):
        for group in args.groups:
            for level in ("low", "high"):
                trial = levels | {group: level}
                result = evaluate(trial)
                if result < best:
                    best, levels = result, trial
    chosen = candidate(levels)
    print(f"chosen: {levels} (Table 4 scaled CRPS {best:.4f})", file=sys.stderr)
    prediction = _check(out, "prediction", chosen, ["curved"], args)["summary"] if args.prediction else {}
    ablation = {}
    if args.ablation:
        for source in fc.SOURCES:
            ablation[source] = _check(out, f"without-{source}", fc.without(chosen, source), list(fc.EXPERIMENTS),
                                      args)["summary"]
    report = {"objective": "scaled CRPS of Table 4 (straight-1m)", "replications": args.replications,
              "seed": args.seed, "chosen_levels": levels,
              "chosen": chosen, "candidates": tried, "prediction": prediction,
              "ablation": ablation}
    from tracksim.output.files import write_json
    from tracksim.output.provenance import provenance

    write_json(out / "calibration.json", report | provenance(), fallback=str)
    print(json.dumps(chosen, indent=2))
    if prediction:
        print(fc.format_summary(prediction))
    return report


def ekf_study(args: argparse.Namespace) -> None:
    """straight-2m only: what the EKFs estimate with the scenario's sensor, with every source off, with latency and
    with heading drift."""
    out = Path(args.out)
    variants = {
        "none": fc.VARIABILITY_PRESETS["none"],
        "scenario": fc.VARIABILITY_PRESETS["scenario"],
        "latency-0.2s": fc.VARIABILITY_PRESETS["none"] | {"sensors.latency_s": 0.2},
        "heading-drift-1deg": fc.VARIABILITY_PRESETS["none"] | {"sensors.heading_drift_sigma_rad": math.radians(1.0),
                                                               "sensors.heading_drift_correlation_s": 30.0},
        "dead-band-0.1": fc.VARIABILITY_PRESETS["none"] | _drive(0.0, 20.0, 0.1),
    }
    print(f"{'variant':20s} {'HBZ y_L':>8s} {'HBZ y_R':>8s} {'ADRC α3':>8s} {'true y_L':>8s} {'true y_R':>8s}")
    for name, variability in variants.items():
        _check(out, f"ekf-{name}", variability, ["straight-2m"], args)
        e = _estimates(out, f"ekf-{name}")
        print(f"{name:20s} {e['hbz.icr_y_left_m']:8.3f} {e['hbz.icr_y_right_m']:8.3f} {e['adrc.alpha_3']:8.3f} "
              f"{e['morin.fit_icr_y_left_m']:8.3f} {e['morin.fit_icr_y_right_m']:8.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replications", type=int, default=30)
    parser.add_argument("--out", required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--passes", type=int, default=1)
    parser.add_argument("--groups", nargs="+", choices=list(LEVELS), default=list(LEVELS),
                        help="source groups searched, in this order (default: all)")
    parser.add_argument("--max-time", type=float, default=None, help="cap on each run's simulated time [s]")
    parser.add_argument("--no-ablation", dest="ablation", action="store_false")
    parser.add_argument("--no-prediction", dest="prediction", action="store_false",
                        help="stop after choosing (predict with tracksim field-check once the scenarios carry it)")
    parser.add_argument("--ekf-study", action="store_true")
    args = parser.parse_args()
    if args.ekf_study:
        ekf_study(args)
    else:
        calibrate(args)


if __name__ == "__main__":
    main()
