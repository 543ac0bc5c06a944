"""Tables and figures of the curve-heading study (``scenarios/sweeps/curve-heading.toml``) for
``docs/results/curve-heading.md``, from a sweep directory (finished or not: the run records are read as they are).

Usage::

    python tools/curve_heading_report.py runs/curve-heading [--figures docs/figures]

Prints, per cell (one source changed from the shipped scenario) and controller, the number of seeds done, the
median over them of θ_e and y_e RMS (navigation errors, x ≥ −20 m) and their ratio to the shipped cell's
(``spline``) on the same seeds, beside the paper's Table 5 mRMS; writes ``curve_heading_theta.png`` (θ_e per cell
and controller, the field values as lines), ``curve_heading_ye.png`` (the same for y_e) and
``curve_heading_courses.png`` (the corner geometries).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from tracksim.studies.field_check import TABLE5

CONTROLLERS = ("morin", "adrc", "hbz")
METRICS = {"heading_mrms_rad": ("θ_e RMS [rad]", 2), "cross_track_mrms_m": ("y_e RMS [m]", 0)}


def read_records(directory: Path) -> tuple[list[dict], dict[str, str]]:
    """(every run record, cell → its description) of a sweep directory."""
    described = json.loads((directory / "sweep.json").read_text(encoding="utf-8"))
    names = {c["cell"]: c["values"].get("description", c["cell"]) for c in described["cells"]}
    records = []
    for file in sorted((directory / "runs").glob("*/*.json")):
        try:
            records.append(json.loads(file.read_text(encoding="utf-8")))
        except ValueError:
            continue
    return records, names


def table(records: list[dict], names: dict[str, str]) -> tuple[str, dict]:
    """The Markdown table and {(cell, controller, metric): (n, median, ratio to spline)}."""
    values: dict[tuple[str, str, str], dict[int, float]] = {}
    for r in records:
        for metric in METRICS:
            value = r.get(metric)
            if r.get("status") == "finished" and value is not None and math.isfinite(value):
                values.setdefault((r["cell"], r["controller"], metric), {})[r["seed"]] = float(value)
    base = next(cell for cell, name in names.items() if name == "spline")
    stats = {}
    lines = ["| source | controller | seeds | θ_e RMS [rad] | × spline | y_e RMS [m] | × spline |",
             "|---|---|---|---|---|---|---|"]
    for cell, name in names.items():
        for controller in CONTROLLERS:
            row = [name, controller]
            cells = []
            n = 0
            for metric in METRICS:
                mine = values.get((cell, controller, metric), {})
                ref = values.get((base, controller, metric), {})
                common = sorted(set(mine) & set(ref))
                n = len(mine)
                median = float(np.median(list(mine.values()))) if mine else math.nan
                ratio = float(np.median([mine[s] / ref[s] for s in common])) if common else math.nan
                stats[(cell, controller, metric)] = (n, median, ratio)
                cells += [f"{median:.3f}" if mine else "—", f"{ratio:.2f}" if common else "—"]
            if n:
                lines.append("| " + " | ".join(row + [str(n)] + cells) + " |")
    field = ", ".join(f"{c} θ_e {TABLE5[c][2]:.3f} rad, y_e {TABLE5[c][0]:.3f} m" for c in CONTROLLERS)
    lines.append(f"\nPaper Table 5 (mRMS over k = 3 field runs): {field}.")
    return "\n".join(lines), stats


def figures(stats: dict, names: dict[str, str], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tracksim.output.plots import _mpl_color

    written = []
    cells = list(names)
    for metric, (label, field_index) in METRICS.items():
        fig, ax = plt.subplots(figsize=(11, 4.2))
        width = 0.27
        for k, controller in enumerate(CONTROLLERS):
            medians = [stats.get((c, controller, metric), (0, math.nan, math.nan))[1] for c in cells]
            ax.bar(np.arange(len(cells)) + (k - 1) * width, medians, width, label=controller,
                   color=_mpl_color(controller), alpha=0.8)
            ax.axhline(TABLE5[controller][field_index], color=_mpl_color(controller), linestyle="--", linewidth=1)
        ax.set_xticks(range(len(cells)), [names[c] for c in cells], rotation=30, ha="right")
        ax.set_ylabel(f"median {label}")
        ax.set_title(f"Curved course, {label} (navigation, x ≥ −20 m); dashed: paper Table 5 mRMS")
        ax.legend()
        ax.grid(axis="y", alpha=0.3)
        fig.tight_layout()
        path = out / f"curve_heading_{'theta' if field_index == 2 else 'ye'}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    from tracksim.core.paths import curved_course

    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    for corners, radius, style in (("spline", 2.0, "-"), ("arcs", 0.5, ":"), ("arcs", 4.0, "-."),
                                   ("polyline", 2.0, "--")):
        course = curved_course(corners, radius)
        s = np.linspace(0.0, course.length_m, 2000)
        xy = np.array([course.pose_at(float(v))[:2] for v in s])
        ax.plot(xy[:, 0], xy[:, 1], style, label=corners if corners != "arcs" else f"arcs R = {radius:g} m")
    ax.axvline(-20.0, color="grey", linewidth=0.8)
    ax.set_xlim(-24, 4)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Corner geometries of the curved course (x ≥ −20 m scored)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "curve_heading_courses.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [*written, path]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path)
    parser.add_argument("--figures", type=Path, default=None, help="write the figures to this directory")
    args = parser.parse_args()
    records, names = read_records(args.sweep)
    text, stats = table(records, names)
    print(text)
    if args.figures is not None:
        args.figures.mkdir(parents=True, exist_ok=True)
        for path in figures(stats, names, args.figures):
            print(f"figure: {path}")


if __name__ == "__main__":
    main()
