"""Markdown tables of a finished field check (its scores, its ablation, the kinematic baseline beside it) for the
docs, from the files the checks wrote.

Usage::

    python tools/field_report.py results/field-check [--ablation results/field-check-ablation]
                                 [--baseline results/field-check-kinematic] [--first N]

Prints, per experiment with field values, the score table (field value, simulated median, 5–95 % band, inside,
PIT, CRPS, sharpness: ``tracksim.core.scores``); with ``--ablation DIR`` (directories ``DIR/without-SOURCE`` of
``tracksim field-check --without SOURCE``), each cell's median with each source switched off next to the full
check's on the same replications; with ``--baseline DIR`` (another check, e.g. ``--plant kinematic``), both
checks side by side per cell in coverage and CRPS, and per experiment their coverage, mean CRPS per metric and
scaled CRPS, and in how many cells each has the lower CRPS.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np

from tracksim.studies.field_check import EXPERIMENTS, METRICS, cell_summary, read_replications

LABELS = {"y_e_mrms_m": "y_e mRMS [m]", "y_e_mstd_m": "y_e mSTD [m]", "theta_e_mrms_rad": "θ_e mRMS [rad]",
          "theta_e_mstd_rad": "θ_e mSTD [rad]"}


def coverage_tables(summary: dict) -> str:
    out = []
    for name, entry in summary.items():
        if "inside" not in entry:
            continue
        out.append(f"**{name}** ({entry['table']}, {entry['replications']} replications): {entry['inside']}/"
                   f"{entry['cells_with_band']} field values inside the simulated 5–95 % band\n")
        out.append("| controller | metric | field | sim median | sim 5–95 % | inside | PIT | CRPS | sharpness |")
        out.append("|---|---|---|---|---|---|---|---|---|")
        for controller, cells in entry["cells"].items():
            for metric in METRICS:
                c = cells[metric]
                out.append(f"| {controller} | {LABELS[metric]} | {c['field']:.3f} | {c['median']:.3f} | "
                           f"{c['p5']:.3f}–{c['p95']:.3f} | {'yes' if c['inside'] else '**no**'} | "
                           f"{_num(c.get('pit'), 2)} | {_num(c.get('crps'), 4)} | {_num(c.get('sharpness'), 3)} |")
        if entry.get("scaled_crps") is not None:
            out.append("\nMean CRPS: " + ", ".join(f"{LABELS[m]} {_num(v, 4)}" for m, v in entry["mean_crps"].items())
                       + f"; scaled CRPS {entry['scaled_crps']:.3f}\n")
        within = entry["y_e_mrms_within_30pct"]
        out.append("\nField y_e mRMS within 30 % of the simulated median: "
                   + ", ".join(f"{c} {'yes' if ok else 'no'}" for c, ok in within.items()) + "\n")
    return "\n".join(out)


def _num(value: float | None, digits: int) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _plant(document: dict, default: str) -> str:
    return str(document.get("meta", {}).get("plant", default))


def baseline_table(document: dict, baseline: dict) -> str:
    """The check ``document`` beside ``baseline`` (both ``field_check.json``): per experiment with field values and
    per cell each one's median, band, inside and CRPS, then a line each of coverage, mean CRPS and scaled CRPS."""
    first, second = _plant(document, "mujoco"), _plant(baseline, "baseline")
    out = []
    for name, entry in document["summary"].items():
        other = baseline["summary"].get(name)
        if "inside" not in entry or other is None or "inside" not in other:
            continue
        out.append(f"**{name}** ({entry['table']}; {first} {entry['replications']}, {second} "
                   f"{other['replications']} replications)\n")
        out.append(f"| controller | metric | field | {first} median (5–95 %) | inside | CRPS | {second} median "
                   f"(5–95 %) | inside | CRPS |")
        out.append("|---|---|---|---|---|---|---|---|---|")
        lower, higher = 0, 0
        for controller, cells in entry["cells"].items():
            for metric in METRICS:
                a, b = cells[metric], other["cells"].get(controller, {}).get(metric)
                if b is None or a.get("crps") is None or b.get("crps") is None:
                    continue
                lower += a["crps"] < b["crps"]
                higher += a["crps"] > b["crps"]
                out.append(f"| {controller} | {LABELS[metric]} | {a['field']:.3f} | {a['median']:.3f} "
                           f"({a['p5']:.3f}–{a['p95']:.3f}) | {'yes' if a['inside'] else '**no**'} | "
                           f"{a['crps']:.4f} | {b['median']:.3f} ({b['p5']:.3f}–{b['p95']:.3f}) | "
                           f"{'yes' if b['inside'] else '**no**'} | {b['crps']:.4f} |")
        out.append("")
        out.append(f"| {name} | {first} | {second} |")
        out.append("|---|---|---|")
        out.append(f"| inside the 5–95 % band | {entry['inside']}/{entry['cells_with_band']} | "
                   f"{other['inside']}/{other['cells_with_band']} |")
        for metric in METRICS:
            out.append(f"| mean CRPS, {LABELS[metric]} | {_num(entry['mean_crps'][metric], 4)} | "
                       f"{_num(other['mean_crps'][metric], 4)} |")
        out.append(f"| scaled CRPS (all cells) | {_num(entry['scaled_crps'], 3)} | {_num(other['scaled_crps'], 3)} |")
        out.append(f"| cells with the lower CRPS | {lower}/{entry['cells_with_band']} | "
                   f"{higher}/{entry['cells_with_band']} |\n")
    return "\n".join(out)


def _scored(directory: Path, first: int | None = None) -> dict:
    """The check's ``field_check.json`` with its summary scored afresh from its ``replications.csv``
    (``cell_summary``), so that a check written before the scores existed gets them too, and a check stopped by a
    kill (its CSVs are written after every replication, the JSON at the end) is scored from what it finished.
    ``first``: only replications 0 … first − 1 (checks compared at the same N, on the same seeds)."""
    rows = [r for r in read_replications(directory / "replications.csv") if first is None or r["replication"] < first]
    file = directory / "field_check.json"
    document = json.loads(file.read_text()) if file.is_file() else {"meta": {"plant": rows[0]["plant"] if rows
                                                                             else "mujoco"}}
    document["summary"] = cell_summary(rows)
    return document


def _rows(directory: Path) -> list[dict]:
    with (directory / "replications.csv").open() as handle:
        return list(csv.DictReader(handle))


def _median(rows: list[dict], experiment: str, controller: str, metric: str) -> str:
    values = [float(r[metric]) for r in rows if r["experiment"] == experiment and r["controller"] == controller
              and math.isfinite(float(r[metric]))]
    return f"{np.median(values):.3f}" if values else "—"


def ablation_table(full_dir: Path, ablation_dir: Path) -> str:
    """Medians of the y_e mRMS, y_e mSTD and θ_e mRMS cells: the full check on the ablation's replications versus
    each source off (common random numbers: the same seeds)."""
    variants = sorted(p for p in ablation_dir.glob("without-*") if (p / "replications.csv").exists())
    if not variants:
        return ""
    first = _rows(variants[0])
    replications = {r["replication"] for r in first}
    full = [r for r in _rows(full_dir) if r["replication"] in replications]
    experiments = [e for e in EXPERIMENTS if any(r["experiment"] == e for r in first)]
    header = "| experiment | controller | metric | all sources | " + " | ".join(
        f"without {p.name.removeprefix('without-')}" for p in variants) + " |"
    out = [f"Medians over {len(replications)} replications (the first ones of the full check, same seeds):\n",
           header, "|" + "---|" * (4 + len(variants))]
    data = {p: _rows(p) for p in variants}
    for experiment in experiments:
        for controller in ("morin", "adrc", "hbz"):
            for metric in ("y_e_mrms_m", "y_e_mstd_m", "theta_e_mrms_rad"):
                cells = [_median(rows, experiment, controller, metric) for rows in [full, *data.values()]]
                out.append(f"| {experiment} | {controller} | {LABELS[metric]} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("check", type=Path)
    parser.add_argument("--ablation", type=Path, default=None)
    parser.add_argument("--baseline", type=Path, default=None,
                        help="another check's directory (e.g. the kinematic plant's) to compare with")
    parser.add_argument("--first", type=int, default=None, metavar="N",
                        help="score only replications 0 … N−1 of each check (compare checks at the same N)")
    args = parser.parse_args()
    document = _scored(args.check, args.first)
    print(coverage_tables(document["summary"]))
    if args.ablation is not None:
        print(ablation_table(args.check, args.ablation))
    if args.baseline is not None:
        print(baseline_table(document, _scored(args.baseline, args.first)))


if __name__ == "__main__":
    main()
