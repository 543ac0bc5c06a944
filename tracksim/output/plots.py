"""Result figures (matplotlib, Agg backend, PNG): the paper's Fig. 5/10, Fig. 9 and Fig. 7/8 for tracksim runs.

- :func:`plot_cross_track`: cross-track error y_e along the path arc length s, one panel per controller, every run
  (paper Fig. 5 for simulation, Fig. 10 for the curved course).
- :func:`plot_xy`: driven XY paths over the terrain (coloured by material, height contours), equal axes (Fig. 9).
- :func:`plot_estimates`: EKF estimates over time: HBZ's track ICRs (y_ICRl, y_ICRr, x_ICR, paper eq. 1–2) beside
  the ICRs fitted from ground truth (Fig. 8), ADRC's disturbance states α_i, β_i (eq. 45–47, Fig. 7).

Every function skips panels whose columns are missing, never raises for empty or one-sample trajectories, and
returns the written PNG path or None when there is nothing to draw. Files are written atomically.

:func:`controller_color` is the one colour table shared with the Rerun log (:mod:`tracksim.output.recording`), so a
controller has the same colour everywhere. matplotlib is imported lazily, on first plot.
"""

from __future__ import annotations

import zlib
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

from tracksim.core.trajectory import RunResult
from tracksim.output.files import atomic_output

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# matplotlib's tab10, as 8-bit RGB; the paper's three controllers get fixed entries.
_TAB10: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)
_FIXED_COLORS = {"morin": 0, "hbz": 1, "adrc": 2}
_DPI = 120


def controller_color(controller: str) -> tuple[int, int, int]:
    """RGB colour (0–255) of a controller: fixed for morin/hbz/adrc, a stable hash for any other name."""
    key = controller.lower()
    if key in _FIXED_COLORS:
        return _TAB10[_FIXED_COLORS[key]]
    return _TAB10[3 + zlib.crc32(key.encode()) % (len(_TAB10) - 3)]


def _mpl_color(controller: str) -> tuple[float, float, float]:
    r, g, b = controller_color(controller)
    return (r / 255.0, g / 255.0, b / 255.0)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Figure, out_png: FsPath | str) -> FsPath:
    out = FsPath(out_png)
    plt = _pyplot()
    try:
        with atomic_output(out) as tmp:
            fig.savefig(tmp, dpi=_DPI, format="png")
    finally:
        plt.close(fig)
    return out


def _by_controller(results: Sequence[RunResult]) -> dict[str, list[RunResult]]:
    groups: dict[str, list[RunResult]] = defaultdict(list)
    for r in results:
        groups[r.controller].append(r)
    for runs in groups.values():
        runs.sort(key=lambda r: r.run_index)
    return dict(groups)


def _column(result: RunResult, name: str) -> np.ndarray | None:
    traj = result.trajectory
    if name not in traj or len(traj) == 0:
        return None
    values = np.asarray(traj[name], dtype=np.float64)
    return values if np.any(np.isfinite(values)) else None


def _status_suffix(result: RunResult) -> str:
    return "" if result.status == "finished" else f" ({result.status})"


# ---------------------------------------------------------------------------------------------- cross-track


def plot_cross_track(
    results: Sequence[RunResult], path_length_m: float | None, out_png: FsPath | str
) -> FsPath | None:
    """Cross-track error y_e [m] along the arc length s [m], one panel per controller, all runs (Fig. 5/10).

    Falls back to time [s] on the x axis for runs without an ``s_m`` column.

    Args:
        results: Runs of one or more controllers.
        path_length_m: Path length [m] (x-axis limit and end marker), or None.
        out_png: Output file.

    Returns:
        The PNG path, or None if no run has a cross-track error column with data.
    """
    groups = {c: [r for r in runs if _column(r, "cross_track_error_m") is not None]
              for c, runs in _by_controller(results).items()}
    groups = {c: runs for c, runs in groups.items() if runs}
    if not groups:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(len(groups), 1, sharex=True, sharey=True, squeeze=False,
                             figsize=(8.0, 1.2 + 2.0 * len(groups)))
    uses_time = False
    for ax, (controller, runs) in zip(axes[:, 0], groups.items(), strict=True):
        color = _mpl_color(controller)
        for i, r in enumerate(runs):
            y_e = _column(r, "cross_track_error_m")
            s = _column(r, "s_m")
            if s is None:
                s = _column(r, "time_s")
                uses_time = True
            if s is None or y_e is None:
                continue
            ax.plot(s, y_e, color=color, lw=1.2, alpha=1.0 if i == 0 else 0.55,
                    label=f"run {r.run_index}{_status_suffix(r)}")
        ax.axhline(0.0, color="0.3", lw=0.7)
        if path_length_m is not None and not uses_time:
            ax.axvline(path_length_m, color="0.3", lw=0.7, ls=":")
        ax.set_ylabel("y_e [m]")
        ax.set_title(controller, loc="left", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=min(len(runs), 5), loc="upper right")
    axes[-1, 0].set_xlabel("time [s]" if uses_time else "arc length s [m]")
    if path_length_m is not None and not uses_time:
        axes[-1, 0].set_xlim(0.0, path_length_m)
    fig.suptitle("Cross-track error along the path")
    fig.tight_layout()
    return _save(fig, out_png)


# ---------------------------------------------------------------------------------------------- XY


def _terrain_arrays(terrain: Any) -> tuple[np.ndarray, np.ndarray | None] | None:
    """(vertices (N, 3), colours (N, 3) uint8 or None) from a Terrain or a (V, T[, C]) tuple."""
    if terrain is None:
        return None
    if isinstance(terrain, tuple | list):
        vertices = np.asarray(terrain[0], dtype=np.float64)
        colors = np.asarray(terrain[2], dtype=np.uint8) if len(terrain) >= 3 and terrain[2] is not None else None
        return vertices, colors
    from tracksim.physics.terrain import terrain_mesh

    # An image of at most ~512 pixels per side is plenty for a figure.
    stride = max(1, -(-max(np.shape(getattr(terrain, "heights_m", np.zeros((2, 2))))) // 512))
    vertices, _, colors = terrain_mesh(terrain, stride)
    return np.asarray(vertices, dtype=np.float64), np.asarray(colors, dtype=np.uint8)


def _draw_terrain(ax: Any, terrain: Any) -> None:
    arrays = _terrain_arrays(terrain)
    if arrays is None:
        return
    vertices, colors = arrays
    xs, ys = np.unique(vertices[:, 0]), np.unique(vertices[:, 1])
    if len(xs) >= 2 and len(ys) >= 2 and len(xs) * len(ys) == len(vertices):
        order = np.lexsort((vertices[:, 0], vertices[:, 1]))  # rows = y ascending, columns = x ascending
        z = vertices[order, 2].reshape(len(ys), len(xs))
        extent = (xs[0], xs[-1], ys[0], ys[-1])
        if colors is not None:
            image = colors[order].reshape(len(ys), len(xs), 3)
            ax.imshow(image, origin="lower", extent=extent, interpolation="nearest", alpha=0.75, zorder=0)
        else:
            ax.imshow(z, origin="lower", extent=extent, cmap="terrain", alpha=0.75, zorder=0)
        if np.ptp(z) > 1e-6:
            cs = ax.contour(xs, ys, z, levels=8, colors="0.25", linewidths=0.5, alpha=0.6, zorder=1)
            ax.clabel(cs, fontsize=6, fmt="%.1f m")
    else:
        c = colors / 255.0 if colors is not None else vertices[:, 2]
        ax.scatter(vertices[:, 0], vertices[:, 1], c=c, s=2, marker="s", linewidths=0, alpha=0.6, zorder=0)


def plot_xy(results: Sequence[RunResult], path: Any, out_png: FsPath | str, terrain: Any = None) -> FsPath | None:
    """Driven XY paths of all runs over the reference path and the terrain (Fig. 9), equal axes.

    Args:
        results: Runs of one or more controllers.
        path: Reference path with ``.points_xy`` (M, 2) [m], or None.
        out_png: Output file.
        terrain: A :class:`tracksim.physics.terrain.Terrain`, a (vertices, triangles[, colours]) tuple, or None.

    Returns:
        The PNG path, or None if there is neither a path nor a run with positions.
    """
    drawable = [r for r in results if _column(r, "x_m") is not None and _column(r, "y_m") is not None]
    path_xy = np.asarray(path.points_xy, dtype=np.float64) if path is not None else np.zeros((0, 2))
    if not drawable and len(path_xy) < 2:
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 7.0))
    _draw_terrain(ax, terrain)
    if len(path_xy) >= 2:
        ax.plot(path_xy[:, 0], path_xy[:, 1], color="k", lw=1.2, ls="--", label="reference path", zorder=2)
        ax.plot(*path_xy[0], marker="o", color="k", ms=5, zorder=4)
    labelled: set[str] = set()
    for r in sorted(drawable, key=lambda r: (r.controller, r.run_index)):
        x, y = _column(r, "x_m"), _column(r, "y_m")
        assert x is not None and y is not None
        color = _mpl_color(r.controller)
        label = None if r.controller in labelled else r.controller
        labelled.add(r.controller)
        ax.plot(x, y, color=color, lw=1.3, alpha=0.85, label=label, zorder=3)
        if r.status != "finished":
            finite = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
            if len(finite):
                ax.plot(x[finite[-1]], y[finite[-1]], marker="x", color=color, ms=8, mew=2, zorder=5)
    # Frame the path and the runs, not the whole terrain (a course is often much smaller than its field).
    shown = [path_xy] + [np.column_stack([_column(r, "x_m"), _column(r, "y_m")]) for r in drawable]
    pts = np.concatenate([p for p in shown if len(p)])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts):
        margin = 0.1 * float(np.ptp(pts, axis=0).max()) + 2.0
        ax.set_xlim(pts[:, 0].min() - margin, pts[:, 0].max() + margin)
        ax.set_ylim(pts[:, 1].min() - margin, pts[:, 1].max() + margin)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Driven paths (× = run stopped before the end)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return _save(fig, out_png)


# ---------------------------------------------------------------------------------------------- estimates

_ICR_SERIES = (("icr_y_left_m", "y_ICRl"), ("icr_y_right_m", "y_ICRr"), ("icr_x_c_m", "x_ICR"))


# (column, legend label, line style, colour index)
_Series = tuple[str, str, str, int]
_Panel = tuple[str, str, list[_Series]]


def _estimate_panels(r: RunResult) -> list[_Panel]:
    """Panels (title, y label, series) available in one run."""
    panels: list[_Panel] = []
    icr: list[_Series] = []
    for j, (key, label) in enumerate(_ICR_SERIES):
        if _column(r, f"diag_{key}") is not None:
            icr.append((f"diag_{key}", f"{label} EKF", "-", j))
            # An EKF estimate and its ground-truth fit share a colour; the fit is dotted.
            if _column(r, f"icr_fit_{key[4:]}") is not None:
                icr.append((f"icr_fit_{key[4:]}", f"{label} fit from truth", ":", j))
    if icr:
        panels.append(("ICR estimates", "ICR coordinate [m]", icr))
    # ADRC model (paper eq. 45–47): ẋ = α1 v cosθ + β1, ẏ = α2 v sinθ + β2, θ̇ = α3 ω + β3.
    for name, title, ylabel, units in (
        ("alpha", "input gains α_i", "α [-]", ("", "", "")),
        ("beta", "offsets β_i", "β [m/s], β3 [rad/s]", (" [m/s]", " [m/s]", " [rad/s]")),
    ):
        columns = [(f"diag_{name}_{i}", i) for i in (1, 2, 3)]
        series = [(col, f"{name}_{i}{units[i - 1]}", "-", i - 1) for col, i in columns if _column(r, col) is not None]
        if series:
            panels.append((f"ADRC {title}", ylabel, series))
    return panels


def plot_estimates(
    results: Sequence[RunResult], out_png: FsPath | str, run_index: int | None = None
) -> FsPath | None:
    """EKF estimates over time for one run per controller (Fig. 7 for ADRC α/β, Fig. 8 for HBZ ICRs).

    Args:
        results: Runs of one or more controllers; controllers without estimate columns are skipped.
        out_png: Output file.
        run_index: Run to show per controller (default: the lowest index that has estimates).

    Returns:
        The PNG path, or None if no run has estimator diagnostics.
    """
    chosen: list[tuple[RunResult, list[_Panel]]] = []
    for runs in _by_controller(results).values():
        for r in runs:
            if run_index is not None and r.run_index != run_index:
                continue
            panels = _estimate_panels(r)
            if panels and _column(r, "time_s") is not None:
                chosen.append((r, panels))
                break
    n_panels = sum(len(p) for _, p in chosen)
    if n_panels == 0:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(n_panels, 1, squeeze=False, sharex=True, figsize=(8.0, 1.0 + 2.3 * n_panels))
    k = 0
    for r, panels in chosen:
        t = _column(r, "time_s")
        assert t is not None
        for title, ylabel, series in panels:
            ax = axes[k, 0]
            k += 1
            cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
            for col, label, style, color_index in series:
                values = _column(r, col)
                assert values is not None
                ax.plot(t, values, ls=style, color=cycle[color_index % len(cycle)], lw=1.4 if style == "-" else 1.2,
                        label=label)
            ax.set_title(f"{r.controller} run {r.run_index}: {title}", loc="left", fontsize=10)
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, ncol=2, loc="best")
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    return _save(fig, out_png)


def plot_field_check(summary: Any, out_png: FsPath | str) -> FsPath:
    """The field check's figure: per experiment (rows) and metric (columns) each controller's simulated 5–95 % band
    (bar), median (tick) and the paper's field value (diamond: black inside the band, red outside)."""
    plt = _pyplot()
    metrics = ("y_e_mrms_m", "y_e_mstd_m", "theta_e_mrms_rad", "theta_e_mstd_rad")
    titles = ("y_e mRMS [m]", "y_e mSTD [m]", "θ_e mRMS [rad]", "θ_e mSTD [rad]")
    names = list(summary)
    fig, axes = plt.subplots(len(names), len(metrics), figsize=(13, 2.4 * len(names) + 0.6), squeeze=False)
    for row, name in enumerate(names):
        entry = summary[name]
        controllers = list(entry["cells"])
        for col, metric in enumerate(metrics):
            ax = axes[row][col]
            for y, controller in enumerate(controllers):
                cell = entry["cells"][controller][metric]
                color = _mpl_color(controller)
                if cell["p5"] is not None:
                    ax.plot([cell["p5"], cell["p95"]], [y, y], color=color, linewidth=6, alpha=0.45,
                            solid_capstyle="butt")
                    ax.plot([cell["median"]], [y], marker="|", markersize=14, color=color)
                if cell["field"] is not None:
                    ax.plot([cell["field"]], [y], marker="D", markersize=6,
                            color="red" if cell["inside"] is False else "black")
            ax.set_yticks(range(len(controllers)), controllers)
            ax.set_ylim(-0.6, len(controllers) - 0.4)
            ax.set_xlim(left=0.0)
            ax.grid(axis="x", alpha=0.3)
            if row == 0:
                ax.set_title(titles[col], fontsize=10)
            if col == 0:
                inside = f", {entry['inside']}/{entry['cells_with_band']} inside" if "inside" in entry else ""
                ax.set_ylabel(f"{name}\n{entry['table']}, N = {entry['replications']}{inside}", fontsize=9)
    fig.suptitle("Field check: simulated 5–95 % band (bar), median (tick), paper's field value (◆, red: outside)",
                 fontsize=10)
    fig.tight_layout()
    return _save(fig, out_png)


def plot_all(out_dir: FsPath | str, results: Sequence[RunResult], path: Any, terrain: Any = None) -> list[FsPath]:
    """Write every figure that has data into ``out_dir``; return the written files.

    Files: ``cross_track.png``, ``xy.png``, ``estimates.png``.
    """
    out = FsPath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    length = float(path.length_m) if path is not None and hasattr(path, "length_m") else None
    written = [
        plot_cross_track(results, length, out / "cross_track.png"),
        plot_xy(results, path, out / "xy.png", terrain=terrain),
        plot_estimates(results, out / "estimates.png"),
    ]
    return [p for p in written if p is not None]
