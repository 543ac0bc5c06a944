"""Markdown tables of a finished field check (and its ablation) for the README, from the files the check wrote.

Usage::

    python tools/field_report.py results/field-check [--ablation results/field-check-ablation]

Prints, per experiment with field values, the coverage table (field value, simulated median, 5–95 % band, inside)
and, with ``--ablation DIR`` (directories ``DIR/without-SOURCE`` of ``tracksim field-check --without SOURCE``), each
cell's median with each source switched off next to the full check's on the same replications.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np

from tracksim.studies.field_check import EXPERIMENTS, METRICS

LABELS = {"y_e_mrms_m": "y_e mRMS [m]", "y_e_mstd_m": "y_e mSTD [m]", "theta_e_mrms_rad": "θ_e mRMS [rad]",
          "theta_e_mstd_rad": "θ_e mSTD [rad]"}


def coverage_tables(summary: dict) -> str:
    out = []
    for name, entry in summary.items():
        if "inside" not in entry:
            continue
        out.append(f"**{name}** ({entry['table']}, {entry['replications']} replications): {entry['inside']}/"
                   f"{entry['cells_with_band']} field values inside the simulated 5–95 % band\n")
        out.append("| controller | metric | field | sim median | sim 5–95 % | inside |")
        out.append("|---|---|---|---|---|---|")
        for controller, cells in entry["cells"].items():
            for metric in METRICS:
                c = cells[metric]
                out.append(f"| {controller} | {LABELS[metric]} | {c['field']:.3f} | {c['median']:.3f} | "
                           f"{c['p5']:.3f}–{c['p95']:.3f} | {'yes' if c['inside'] else '**no**'} |")
        within = entry["y_e_mrms_within_30pct"]
        out.append("\nField y_e mRMS within 30 % of the simulated median: "
                   + ", ".join(f"{c} {'yes' if ok else 'no'}" for c, ok in within.items()) + "\n")
    return "\n".join(out)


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
    args = parser.parse_args()
    document = json.loads((args.check / "field_check.json").read_text())
    print(coverage_tables(document["summary"]))
    if args.ablation is not None:
        print(ablation_table(args.check, args.ablation))


if __name__ == "__main__":
    main()
