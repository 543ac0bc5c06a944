"""Result figures (matplotlib, Agg backend, PNG): the paper's Fig. 5/10, Fig. 9 and Fig. 7/8 for tracksim runs.

- :func:`plot_cross_track`: cross-track error y_e along the path arc length s, one panel per controller, every run
  (paper Fig. 5 for simulation, Fig. 10 for the curved course).
- :func:`plot_xy`: driven XY paths over the terrain (heights with a colour bar, materials with a legend), equal
  axes, framed around the course (Fig. 9).
- :func:`plot_estimates`: EKF estimates over time for every run: HBZ's track ICRs (y_ICRl, y_ICRr, x_ICR, paper
  eq. 1–2) beside the ICRs fitted from ground truth (Fig. 8; smoothed, and only where the motion makes them
  observable: :func:`tracksim.core.analysis.icr_fit`), ADRC's disturbance states α_i, β_i (eq. 45–47, Fig. 7).

Every figure marks the metrics window (the part of the path that ``summary.csv`` covers: grey outside it) and the
material boundaries the course crosses. Figures are sized for print: 3.5 in (one journal column) wide at 8 pt,
written at 200 dpi. Runs are told apart by line style (solid, dashed, dotted, dash-dot) within a controller's
colour. Each ``figure_*`` function returns the matplotlib Figure (tests inspect it), each ``plot_*`` function
writes it and returns the PNG path, or None when there is nothing to draw; none raises for empty or one-sample
trajectories. Files are written atomically.

:func:`controller_color` is the one colour table shared with the Rerun log (:mod:`tracksim.output.recording`), so a
controller has the same colour everywhere. matplotlib is imported lazily, on first plot.
"""

from __future__ import annotations

import contextlib
import zlib
from collections import defaultdict
from collections.abc import Iterator, Sequence
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from tracksim.core.analysis import icr_fit
from tracksim.core.trajectory import RunResult
from tracksim.output.files import atomic_output

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from tracksim.core.metrics import MetricWindow
    from tracksim.core.paths import Course
    from tracksim.physics.terrain import Terrain

# matplotlib's tab10, as 8-bit RGB; the paper's three controllers get fixed entries.
_TAB10: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)
_FIXED_COLORS = {"morin": 0, "hbz": 1, "adrc": 2}
_DPI = 200
#: One journal column [in]; the figures are drawn at this width, so their 8 pt text prints at 8 pt.
COLUMN_WIDTH_IN = 3.5
_STYLE = {
    "font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "legend.fontsize": 7, "xtick.labelsize": 7,
    "ytick.labelsize": 7, "lines.linewidth": 1.0, "legend.handlelength": 2.6, "legend.borderaxespad": 0.3,
    "axes.titlelocation": "left",
}
#: Line style of run k (cycled): runs of one controller share its colour.
RUN_LINESTYLES = ("-", (0, (5, 2)), (0, (1, 1.5)), (0, (6, 2, 1, 2)))
#: Labels (``Artist.get_label``) of the markers, for tests and legends.
WINDOW_LABEL = "outside the metrics window"
BOUNDARY_LABEL = "material boundary"
_OUTSIDE_COLOR = "0.88"
# The path outside the window in the XY figure: a colour no controller has, visible on grey terrain.
_OUTSIDE_PATH_COLOR = "tab:purple"
_BOUNDARY_STYLE: dict[str, Any] = {"color": "0.15", "lw": 0.8, "ls": (0, (4, 1, 1, 1))}

def controller_color(controller: str) -> tuple[int, int, int]:
    """RGB colour (0–255) of a controller: fixed for morin/hbz/adrc, a stable hash for any other name."""
    key = controller.lower()
    if key in _FIXED_COLORS:
        return _TAB10[_FIXED_COLORS[key]]
    return _TAB10[3 + zlib.crc32(key.encode()) % (len(_TAB10) - 3)]


def _mpl_color(controller: str) -> tuple[float, float, float]:
    r, g, b = controller_color(controller)
    return (r / 255.0, g / 255.0, b / 255.0)


def run_linestyle(run_index: int) -> Any:
    """Line style of run ``run_index`` (:data:`RUN_LINESTYLES`, cycled)."""
    return RUN_LINESTYLES[run_index % len(RUN_LINESTYLES)]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


@contextlib.contextmanager
def _style() -> Iterator[Any]:
    plt = _pyplot()
    with plt.rc_context(_STYLE):
        yield plt


def _save(fig: Figure | None, out_png: FsPath | str) -> FsPath | None:
    if fig is None:
        return None
    out = FsPath(out_png)
    plt = _pyplot()
    try:
        with atomic_output(out) as tmp:
            fig.savefig(tmp, dpi=_DPI, format="png")
    finally:
        plt.close(fig)
    return out


def _saved(fig: Figure, out_png: FsPath | str) -> FsPath:
    """:func:`_save` of a figure that exists."""
    saved = _save(fig, out_png)
    assert saved is not None
    return saved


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


def _drawn(result: RunResult, name: str) -> np.ndarray:
    """:func:`_column` of a run known to have it."""
    values = _column(result, name)
    assert values is not None, f"{name} is drawn only where it has data"
    return values


def _status_suffix(result: RunResult) -> str:
    return "" if result.status == "finished" else f" ({result.status})"


# ---------------------------------------------------------------------------------------------- path markers


def window_intervals(path: Course | None, window: MetricWindow | None) -> list[tuple[float, float]]:
    """Arc-length intervals [m] of the path *outside* the metrics window (``tracksim.core.metrics.MetricWindow``:
    path points with x in [x_min_m, x_max_m] and s in [s_min_m, s_max_m]); [] without a window."""
    if path is None or window is None or not hasattr(path, "s_m"):
        return []
    s = np.asarray(path.s_m, dtype=np.float64)
    x = np.asarray(path.points_xy, dtype=np.float64)[:, 0]
    inside = np.ones(len(s), dtype=bool)
    for value, test in ((getattr(window, "x_min_m", None), lambda v: x >= v),
                        (getattr(window, "x_max_m", None), lambda v: x <= v),
                        (getattr(window, "s_min_m", None), lambda v: s >= v),
                        (getattr(window, "s_max_m", None), lambda v: s <= v)):
        if value is not None:
            inside &= test(value)
    return [(float(s[a]), float(s[b])) for a, b in _runs_of(~inside)]


def _runs_of(mask: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(first, last) indices of each run of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def material_boundaries(path: Course | None, terrain: Terrain | None) -> list[tuple[float, str, str]]:
    """(s [m], material before, material after) where the path crosses from one terrain material to another."""
    if path is None or terrain is None or not hasattr(terrain, "material_index_at") or not hasattr(path, "s_m"):
        return []
    names = terrain.material_names
    if len(names) < 2:
        return []
    s = np.asarray(path.s_m, dtype=np.float64)
    xy = np.asarray(path.points_xy, dtype=np.float64)
    index = np.asarray(terrain.material_index_at(xy[:, 0], xy[:, 1]))
    change = np.flatnonzero(index[1:] != index[:-1])
    return [(0.5 * (s[i] + s[i + 1]), names[index[i]], names[index[i + 1]]) for i in change]


def _mark_s_axis(ax: Any, outside: list[tuple[float, float]], boundaries: list[tuple[float, str, str]],
                 label_boundaries: bool) -> None:
    for k, (a, b) in enumerate(outside):
        ax.axvspan(a, b, color=_OUTSIDE_COLOR, zorder=0, lw=0, label=WINDOW_LABEL if k == 0 else None)
    for k, (s, before, after) in enumerate(boundaries):
        ax.axvline(s, zorder=1, label=BOUNDARY_LABEL if k == 0 else None, **_BOUNDARY_STYLE)
        if label_boundaries:
            ax.annotate(f"{before} → {after}", (s, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -2),
                        textcoords="offset points", ha="left", va="top", fontsize=6)


# ---------------------------------------------------------------------------------------------- cross-track


def figure_cross_track(results: Sequence[RunResult], path_length_m: float | None, path: Course | None = None,
                       window: Any = None, terrain: Any = None) -> Figure | None:
    """Cross-track error y_e [m] along the arc length s [m], one panel per controller, every run (Fig. 5/10);
    the metrics window and material boundaries marked. Falls back to time [s] for runs without ``s_m``."""
    groups = {c: [r for r in runs if _column(r, "cross_track_error_m") is not None]
              for c, runs in _by_controller(results).items()}
    groups = {c: runs for c, runs in groups.items() if runs}
    if not groups:
        return None
    uses_time = any(_column(r, "s_m") is None for runs in groups.values() for r in runs)
    outside = [] if uses_time else window_intervals(path, window)
    boundaries = [] if uses_time else material_boundaries(path, terrain)
    with _style() as plt:
        fig, axes = plt.subplots(len(groups), 1, sharex=True, sharey=True, squeeze=False, layout="constrained",
                                 figsize=(COLUMN_WIDTH_IN, 0.8 + 1.3 * len(groups)))
        for k, (ax, (controller, runs)) in enumerate(zip(axes[:, 0], groups.items(), strict=True)):
            color = _mpl_color(controller)
            for r in runs:
                y_e = _column(r, "cross_track_error_m")
                s = _column(r, "time_s" if uses_time else "s_m")
                if s is None or y_e is None:
                    continue
                ax.plot(s, y_e, color=color, ls=run_linestyle(r.run_index), label=f"run {r.run_index}"
                        f"{_status_suffix(r)}")
            ax.axhline(0.0, color="0.4", lw=0.5)
            _mark_s_axis(ax, outside, boundaries, label_boundaries=k == 0)
            ax.set_ylabel("y_e [m]")
            stopped = [f"run {r.run_index} {r.status}" for r in runs if r.status != "finished"]
            ax.set_title(controller + (f" ({', '.join(stopped)})" if stopped else ""))
            ax.grid(True, alpha=0.3, lw=0.5)
        indices = sorted({r.run_index for runs in groups.values() for r in runs})
        fig.legend(handles=_style_handles(indices, boundary=bool(boundaries), window=bool(outside)),
                   loc="outside upper center", ncol=3, fontsize=6, frameon=False)
        axes[-1, 0].set_xlabel("time [s]" if uses_time else "arc length s [m]")
        if path_length_m is not None and not uses_time:
            axes[-1, 0].set_xlim(0.0, path_length_m)
    return fig


def plot_cross_track(results: Sequence[RunResult], path_length_m: float | None, out_png: FsPath | str,
                     path: Course | None = None, window: MetricWindow | None = None,
                     terrain: Terrain | None = None) -> FsPath | None:
    """Write :func:`figure_cross_track`; returns the PNG path, or None if no run has a cross-track error."""
    return _save(figure_cross_track(results, path_length_m, path, window, terrain), out_png)


# ---------------------------------------------------------------------------------------------- XY


def _height_grid(terrain: Terrain | None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(xs, ys, z (len(ys), len(xs))) of a Terrain or a regular-grid (V, T[, C]) tuple, at most ~512 per side."""
    if terrain is None:
        return None
    if isinstance(terrain, tuple | list):
        v = np.asarray(terrain[0], dtype=np.float64)
        xs, ys = np.unique(v[:, 0]), np.unique(v[:, 1])
        if len(xs) < 2 or len(ys) < 2 or len(xs) * len(ys) != len(v):
            return None
        order = np.lexsort((v[:, 0], v[:, 1]))
        return xs, ys, v[order, 2].reshape(len(ys), len(xs))
    heights = np.asarray(terrain.heights_m, dtype=np.float64)
    stride = max(1, -(-max(heights.shape) // 512))
    xs, ys = terrain.grid_xy()
    return np.asarray(xs)[::stride], np.asarray(ys)[::stride], heights[::stride, ::stride]


def _draw_terrain(fig: Any, ax: Any, terrain: Terrain | None) -> list[Any]:
    """Heights as an image with a colour bar; materials (a Terrain's) as hatched regions; returns the material
    legend entries."""
    grid = _height_grid(terrain)
    if grid is None:
        return []
    xs, ys, z = grid
    extent = (xs[0], xs[-1], ys[0], ys[-1])
    if float(np.ptp(z)) > 1e-3:
        image = ax.imshow(z, origin="lower", extent=extent, cmap="bone", alpha=0.7, zorder=0,
                          interpolation="bilinear", aspect="equal")
        bar = fig.colorbar(image, ax=ax, location="right", shrink=0.6, aspect=20, pad=0.02)
        bar.set_label("terrain height [m]")
    names = getattr(terrain, "material_names", None)
    if not names:
        return []
    from matplotlib.patches import Patch

    from tracksim.physics.terrain import material_rgb

    colors = [tuple(material_rgb(name) / 255.0) for name in names]
    handles = []
    if len(names) == 1:
        handles.append(Patch(facecolor=colors[0], edgecolor="0.3", label=f"{names[0]} (everywhere)"))
    else:
        assert terrain is not None   # it has several materials
        gx, gy = np.meshgrid(xs, ys)
        index = np.asarray(terrain.material_index_at(gx, gy))
        hatches = ("", "////", "....", "\\\\\\\\", "xx", "oo")
        levels = np.arange(len(names) + 1) - 0.5
        ax.contourf(xs, ys, index, levels=levels, colors=colors, alpha=0.55, zorder=0.5)
        hatch = ax.contourf(xs, ys, index, levels=levels, colors="none", zorder=0.6,
                            hatches=[hatches[i % len(hatches)] for i in range(len(names))])
        for collection in getattr(hatch, "collections", [hatch]):
            collection.set_edgecolor("0.35")
            collection.set_linewidth(0.0)
        ax.contour(xs, ys, index, levels=levels[1:-1], zorder=0.7, colors=_BOUNDARY_STYLE["color"],
                   linewidths=_BOUNDARY_STYLE["lw"], linestyles="-")
        handles += [Patch(facecolor=colors[i], edgecolor="0.3", hatch=hatches[i % len(hatches)], alpha=0.8,
                          label=name) for i, name in enumerate(names)]
    return handles


def figure_xy(results: Sequence[RunResult], path: Course | None, terrain: Terrain | None = None,
              window: MetricWindow | None = None) -> Figure | None:
    """Driven XY paths of every run over the reference path and the terrain (Fig. 9), equal axes, framed around
    the course; the path outside the metrics window is grey."""
    drawable = [r for r in results if _column(r, "x_m") is not None and _column(r, "y_m") is not None]
    path_xy = np.asarray(path.points_xy, dtype=np.float64) if path is not None else np.zeros((0, 2))
    if not drawable and len(path_xy) < 2:
        return None
    with _style() as plt:
        fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, 3.0), layout="constrained")
        materials = _draw_terrain(fig, ax, terrain)
        if len(path_xy) >= 2:
            ax.plot(path_xy[:, 0], path_xy[:, 1], color="k", lw=0.9, ls="--", label="reference path", zorder=2)
            ax.plot(*path_xy[0], marker="o", color="k", ms=3, zorder=4)
            s = np.asarray(path.s_m, dtype=np.float64) if path is not None and hasattr(path, "s_m") else None
            for k, (a, b) in enumerate(window_intervals(path, window)):
                assert s is not None
                seg = path_xy[(s >= a) & (s <= b)]
                ax.plot(seg[:, 0], seg[:, 1], color=_OUTSIDE_PATH_COLOR, lw=4.0, alpha=0.35, solid_capstyle="butt",
                        zorder=3.5,
                        label=WINDOW_LABEL if k == 0 else None)
                for edge in (a, b):  # where the window begins or ends, unless at a path end
                    if 0.0 < edge < float(s[-1]):
                        point = path_xy[int(np.argmin(np.abs(s - edge)))]
                        ax.plot(*point, marker="o", ms=4, color=_OUTSIDE_PATH_COLOR, zorder=6)
                        ax.annotate(f"window edge, s = {edge:.0f} m", point, xytext=(0, 6), textcoords="offset points",
                                    ha="center", fontsize=6, zorder=6,
                                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})
        for r in sorted(drawable, key=lambda r: (r.controller, r.run_index)):
            x, y = _column(r, "x_m"), _column(r, "y_m")
            assert x is not None and y is not None
            color = _mpl_color(r.controller)
            ax.plot(x, y, color=color, lw=0.9, ls=run_linestyle(r.run_index), zorder=3,
                    label=f"{r.controller} run {r.run_index}")
            if r.status != "finished":
                finite = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
                if len(finite):
                    ax.plot(x[finite[-1]], y[finite[-1]], marker="x", color=color, ms=5, mew=1.2, zorder=5)
        # Frame the path and the runs, not the whole terrain (a course is often much smaller than its field).
        shown = [path_xy] + [np.column_stack([_drawn(r, "x_m"), _drawn(r, "y_m")]) for r in drawable]
        pts = np.concatenate([p for p in shown if len(p)])
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts):
            margin = 0.05 * float(np.ptp(pts, axis=0).max()) + 1.0
            ax.set_xlim(pts[:, 0].min() - margin, pts[:, 0].max() + margin)
            ax.set_ylim(pts[:, 1].min() - margin, pts[:, 1].max() + margin)
            # Figure height from the course's aspect, so an elongated course leaves no empty bands.
            aspect = (np.ptp(pts[:, 1]) + 2 * margin) / (np.ptp(pts[:, 0]) + 2 * margin)
            fig.set_size_inches(COLUMN_WIDTH_IN, float(np.clip(0.8 * COLUMN_WIDTH_IN * aspect + 1.5, 2.4, 5.0)))
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title("Driven paths (× = stopped before the end)")
        ax.grid(True, alpha=0.3, lw=0.5)
        fig.legend(handles=_xy_handles(drawable, len(path_xy) >= 2, window_intervals(path, window), materials),
                   loc="outside lower center", ncol=3, fontsize=6, frameon=False)
    return fig


def _xy_handles(drawable: Sequence[RunResult], has_path: bool, outside: list[tuple[float, float]],
                materials: list[Any]) -> list[Any]:
    """Legend of the XY figure: controllers (colour), runs (line style), path, window, materials."""
    from matplotlib.lines import Line2D

    handles: list[Any] = [Line2D([], [], color=_mpl_color(c), label=c)
                          for c in dict.fromkeys(r.controller for r in drawable)]
    handles += _style_handles(sorted({r.run_index for r in drawable}))
    if has_path:
        handles.append(Line2D([], [], color="k", lw=0.9, ls="--", label="reference path"))
    if outside:
        handles.append(Line2D([], [], color=_OUTSIDE_PATH_COLOR, lw=4.0, alpha=0.35, label=WINDOW_LABEL))
    return handles + [h for h in materials]


def plot_xy(results: Sequence[RunResult], path: Course | None, out_png: FsPath | str, terrain: Terrain | None = None,
            window: MetricWindow | None = None) -> FsPath | None:
    """Write :func:`figure_xy`; returns the PNG path, or None if there is neither a path nor a run with positions."""
    return _save(figure_xy(results, path, terrain, window), out_png)


# ---------------------------------------------------------------------------------------------- estimates


_ICR_SERIES = (("icr_y_left_m", "y_ICRl [m]"), ("icr_y_right_m", "y_ICRr [m]"), ("icr_x_c_m", "x_ICR [m]"))
_ADRC_SERIES = (("alpha", "α_i [-]", ("α1", "α2", "α3")), ("beta", "β_i [m/s, rad/s]", ("β1", "β2", "β3")))


def _estimate_panels(runs: list[RunResult]) -> list[tuple[str, str, list[tuple[RunResult, str, str | None, int]]]]:
    """Panels (title, y label, [(run, EKF column, key of the fit from truth or None, colour index)]) of one
    controller's runs."""
    panels = []
    for key, label in _ICR_SERIES:
        series: list[tuple[RunResult, str, str | None, int]] = [
            (r, f"diag_{key}", key, 0) for r in runs if _column(r, f"diag_{key}") is not None]
        if series:
            panels.append((f"ICR EKF: {label.split()[0]}", label, series))
    for name, label, names in _ADRC_SERIES:
        series = [(r, f"diag_{name}_{i}", None, i - 1) for r in runs for i in (1, 2, 3)
                  if _column(r, f"diag_{name}_{i}") is not None]
        if series:
            panels.append((f"disturbance EKF: {', '.join(names)}", label, series))
    return panels


def figure_estimates(results: Sequence[RunResult], terrain: Terrain | None = None) -> Figure | None:
    """EKF estimates over time of every run (Fig. 7 for ADRC α/β, Fig. 8 for HBZ ICRs): one panel per estimated
    quantity and controller, one line style per run; HBZ's ICRs beside the fit from ground truth where it is
    observable (:func:`tracksim.core.analysis.icr_fit`, thin black, in the run's style); the times at which a run
    crosses a material boundary marked."""
    chosen = []
    for controller, runs in _by_controller(results).items():
        runs = [r for r in runs if _column(r, "time_s") is not None]
        for panel in _estimate_panels(runs):
            chosen.append((controller, panel))
    if not chosen:
        return None
    with _style() as plt:
        fig, axes = plt.subplots(len(chosen), 1, squeeze=False, sharex=True, layout="constrained",
                                 figsize=(COLUMN_WIDTH_IN, 0.7 + 1.25 * len(chosen)))
        palette = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        fits = {id(r): icr_fit(r.trajectory) for r in results}
        run_indices: set[int] = set()
        any_fit = any_boundary = False
        for ax, (controller, (title, ylabel, series)) in zip(axes[:, 0], chosen, strict=True):
            base = _mpl_color(controller)
            indices = sorted({i for _, _, _, i in series})
            for r, column, fit_key, color_index in series:
                run_indices.add(r.run_index)
                t, values = _column(r, "time_s"), _column(r, column)
                assert t is not None and values is not None
                color = base if len(indices) == 1 else palette[color_index % len(palette)]
                ax.plot(t, values, color=color, ls=run_linestyle(r.run_index),
                        label=f"run {r.run_index}" if len(indices) == 1 else _ADRC_NAME[column])
                fit = fits[id(r)].get(fit_key) if fit_key is not None else None
                if fit is not None and np.any(np.isfinite(fit)):
                    any_fit = True
                    ax.plot(t, fit, color="k", lw=0.7, ls=run_linestyle(r.run_index), label="fit from truth")
                for crossing in _boundary_times(r, terrain):
                    any_boundary = True
                    ax.axvline(crossing, zorder=1, label=BOUNDARY_LABEL, **_BOUNDARY_STYLE)
            ax.set_title(f"{controller}, {title}")
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3, lw=0.5)
            if len(indices) > 1:  # which colour is which component; the run styles are in the figure legend
                from matplotlib.lines import Line2D

                names = {i: _ADRC_NAME[column] for _, column, _, i in series}
                ax.legend(handles=[Line2D([], [], color=palette[i % len(palette)], label=names[i]) for i in indices],
                          ncol=len(indices), loc="best", fontsize=6, framealpha=0.8)
        fig.legend(handles=_style_handles(sorted(run_indices), any_fit, any_boundary), loc="outside upper center",
                   ncol=3, fontsize=6, frameon=False)
        axes[-1, 0].set_xlabel("time [s]")
    return fig


def _style_handles(run_indices: Sequence[int], fit: bool = False, boundary: bool = False,
                   window: bool = False) -> list[Any]:
    """Legend entries shared by every panel: the run line styles (grey), and the markers in use."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Any] = [Line2D([], [], color="0.35", ls=run_linestyle(k), label=f"run {k}") for k in run_indices]
    if fit:
        handles.append(Line2D([], [], color="k", lw=0.7, label="fit from truth"))
    if window:
        handles.append(Patch(color=_OUTSIDE_COLOR, label=WINDOW_LABEL))
    if boundary:
        handles.append(Line2D([], [], label=BOUNDARY_LABEL, **_BOUNDARY_STYLE))
    return handles


_ADRC_NAME = {f"diag_{name}_{i}": f"{symbol}{i}" for name, symbol in (("alpha", "α"), ("beta", "β"))
              for i in (1, 2, 3)}


def _boundary_times(r: RunResult, terrain: Terrain | None) -> list[float]:
    """Times [s] at which run ``r``'s true position passes from one terrain material to another."""
    if terrain is None or not hasattr(terrain, "material_index_at") or len(terrain.material_names) < 2:
        return []
    x, y, t = _column(r, "x_m"), _column(r, "y_m"), _column(r, "time_s")
    if x is None or y is None or t is None:
        return []
    index = np.asarray(terrain.material_index_at(x, y))
    return [float(t[i + 1]) for i in np.flatnonzero(index[1:] != index[:-1])]


def plot_estimates(results: Sequence[RunResult], out_png: FsPath | str,
                   terrain: Terrain | None = None) -> FsPath | None:
    """Write :func:`figure_estimates`; returns the PNG path, or None if no run has estimator diagnostics."""
    return _save(figure_estimates(results, terrain), out_png)


def plot_field_check(summary: Any, out_png: FsPath | str, title: str | None = None) -> FsPath:
    """The field check's figure: per experiment (rows) and metric (columns) each controller's simulated 5–95 % band
    (bar), median (tick) and the paper's field value (diamond: black inside the band, red outside); ``title``
    replaces the suptitle (``tracksim compare``: the user's trials instead of the paper's values)."""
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
    fig.suptitle(title or "Field check: simulated 5–95 % band (bar), median (tick), paper's field value (◆, red: "
                          "outside)", fontsize=10)
    fig.tight_layout()
    return _saved(fig, out_png)


def plot_all(out_dir: FsPath | str, results: Sequence[RunResult], path: Course | None, terrain: Terrain | None = None,
             window: MetricWindow | None = None) -> list[FsPath]:
    """Write every figure that has data into ``out_dir``; return the written files.

    Files: ``cross_track.png``, ``xy.png``, ``estimates.png``. ``window`` is the scenario's metrics window
    (``tracksim.core.metrics.MetricWindow``).
    """
    out = FsPath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    length = float(path.length_m) if path is not None and hasattr(path, "length_m") else None
    written = [
        plot_cross_track(results, length, out / "cross_track.png", path=path, window=window, terrain=terrain),
        plot_xy(results, path, out / "xy.png", terrain=terrain, window=window),
        plot_estimates(results, out / "estimates.png", terrain=terrain),
    ]
    return [p for p in written if p is not None]


def plot_series(series: dict[str, Any], out_png: FsPath | str) -> FsPath:
    """One validation figure: a simulated series against theory (``tracksim validate``).

    ``series``: ``x``, ``sim`` and optionally ``theory`` (same length, or None), ``vline`` (an x to mark, e.g. a
    theoretical limit), ``xlabel``, ``ylabel``, ``title``.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    ax.plot(series["x"], series["sim"], "o-", color="tab:blue", label="simulation")
    if series.get("theory") is not None:
        ax.plot(series["x"], series["theory"], "s--", color="tab:orange", label="theory")
    if series.get("vline") is not None:
        ax.axvline(series["vline"], color="tab:orange", linestyle="--", label="theory limit")
    ax.set_xlabel(series.get("xlabel", ""))
    ax.set_ylabel(series.get("ylabel", ""))
    ax.set_title(series.get("title", ""), fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _saved(fig, out_png)
