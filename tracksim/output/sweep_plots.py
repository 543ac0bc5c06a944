"""Plots of a sweep's per-cell summary (``tracksim.experiments.sweep_results``), as PNG files.

- ``heatmap_<metric>.png``: the mean of ``metric`` over seeds on two axes, one row of panels per controller.
- ``ratio_<metric>.png``: mean(controller) / mean(baseline) on the same axes (< 1: the controller does better).
- ``phase_<metric>.png``: the phase diagram of the paired tests: where each controller is significantly better than
  the baseline, significantly worse, or not significantly different, with the mean difference in each cell.
- ``transitions.png``: per cell and controller, the peak cross-track error after a material boundary and the
  recovery time, with 95 % confidence intervals (sweeps whose course crosses a boundary).

Axes beyond the two plotted ones make one column of panels per combination of their values (at most
:data:`MAX_FACETS`; beyond that they are averaged, and the title says so). Axis values are categories.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path as FsPath
from typing import Any

import numpy as np

__all__ = ["plot_sweep", "MAX_FACETS"]

MAX_FACETS = 6
_VERDICT_COLORS = {"better": "#2a9d47", "n.s.": "#c9c9c9", "worse": "#d1495b"}


def _label(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _unique(values: Sequence[Any]) -> list[Any]:
    seen: list[Any] = []
    for v in values:
        if v not in seen:
            seen.append(v)
    return seen


def _layout(rows: Sequence[Mapping[str, Any]], axes: Sequence[str], all_axes: Sequence[str]):  # noqa: ANN202
    """(x values, y values, facet keys, facet combinations, averaged?) for the plotted axes."""
    x_key = axes[0]
    y_key = axes[1] if len(axes) > 1 else None
    xs = _unique([r[x_key] for r in rows])
    ys = _unique([r[y_key] for r in rows]) if y_key else [None]
    rest = [a for a in all_axes if a not in axes]
    facets = _unique([tuple(r[a] for a in rest) for r in rows]) if rest else [()]
    averaged = len(facets) > MAX_FACETS
    if averaged:
        facets = [()]
    return xs, ys, rest, facets, averaged


def _grid(rows: Sequence[Mapping[str, Any]], value_key: str, axes: Sequence[str], xs: list[Any], ys: list[Any],
          rest: Sequence[str], facet: tuple[Any, ...]) -> np.ndarray:
    """Mean of ``value_key`` per (y, x) over the rows of ``facet`` (all rows if ``facet`` is empty)."""
    sums = np.zeros((len(ys), len(xs)))
    counts = np.zeros((len(ys), len(xs)))
    for r in rows:
        if facet and tuple(r[a] for a in rest) != facet:
            continue
        value = r.get(value_key, math.nan)
        if not isinstance(value, int | float) or not math.isfinite(value):
            continue
        i = ys.index(r[axes[1]]) if len(axes) > 1 else 0
        j = xs.index(r[axes[0]])
        sums[i, j] += value
        counts[i, j] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def _facet_title(rest: Sequence[str], facet: tuple[Any, ...], averaged: bool) -> str:
    if averaged:
        return f"mean over {', '.join(rest)}"
    return ", ".join(f"{k} = {_label(v)}" for k, v in zip(rest, facet, strict=True))


def _panels(n_rows: int, n_cols: int, n_x: int, n_y: int):  # noqa: ANN202
    import matplotlib.pyplot as plt

    width = max(3.2, 0.9 * n_x + 1.8)
    height = max(2.4, 0.55 * n_y + 1.6)
    fig, axs = plt.subplots(n_rows, n_cols, figsize=(max(6.5, width * n_cols), height * n_rows + 0.6), squeeze=False,
                            constrained_layout=True)
    return fig, axs


def _decorate(ax: Any, xs: list[Any], ys: list[Any], axes: Sequence[str]) -> None:
    ax.set_xticks(range(len(xs)), [_label(x) for x in xs], rotation=30 if len(xs) > 6 else 0)
    ax.set_xlabel(axes[0])
    if len(axes) > 1:
        ax.set_yticks(range(len(ys)), [_label(y) for y in ys])
        ax.set_ylabel(axes[1])
    else:
        ax.set_yticks([])


def _annotate(ax: Any, grid: np.ndarray, fmt: str) -> None:
    for (i, j), value in np.ndenumerate(grid):
        if math.isfinite(value):
            ax.text(j, i, format(value, fmt), ha="center", va="center", fontsize=7)


def _heatmaps(out: FsPath, summary: Sequence[Mapping[str, Any]], axes: Sequence[str], all_axes: Sequence[str],
              metric: str, controllers: Sequence[str]) -> FsPath:
    import matplotlib.pyplot as plt

    xs, ys, rest, facets, averaged = _layout(summary, axes, all_axes)
    fig, axs = _panels(len(controllers), len(facets), len(xs), len(ys))
    grids = {(c, f): _grid([r for r in summary if r["controller"] == c], f"{metric}_mean", axes, xs, ys, rest, f)
             for c in controllers for f in facets}
    finite = np.concatenate([g[np.isfinite(g)] for g in grids.values()] or [np.zeros(0)])
    vmin, vmax = (float(finite.min()), float(finite.max())) if len(finite) else (0.0, 1.0)
    image = None
    for i, controller in enumerate(controllers):
        for j, facet in enumerate(facets):
            ax = axs[i, j]
            grid = grids[(controller, facet)]
            image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=vmin, vmax=vmax)
            _annotate(ax, grid, ".3g")
            _decorate(ax, xs, ys, axes)
            title = controller if not rest else f"{controller}: {_facet_title(rest, facet, averaged)}"
            ax.set_title(title, fontsize=9)
    if image is not None:
        fig.colorbar(image, ax=axs, label=f"{metric} (mean over seeds)", shrink=0.8)
    path = out / f"heatmap_{metric}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _ratios(out: FsPath, summary: Sequence[Mapping[str, Any]], axes: Sequence[str], all_axes: Sequence[str],
            metric: str, baseline: str, others: Sequence[str]) -> FsPath:
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    xs, ys, rest, facets, averaged = _layout(summary, axes, all_axes)
    fig, axs = _panels(len(others), len(facets), len(xs), len(ys))
    base_rows = [r for r in summary if r["controller"] == baseline]
    ratios = {}
    for other in others:
        other_rows = [r for r in summary if r["controller"] == other]
        for facet in facets:
            base = _grid(base_rows, f"{metric}_mean", axes, xs, ys, rest, facet)
            value = _grid(other_rows, f"{metric}_mean", axes, xs, ys, rest, facet)
            with np.errstate(invalid="ignore", divide="ignore"):
                ratios[(other, facet)] = np.where(base > 0, value / base, np.nan)
    finite = np.concatenate([g[np.isfinite(g) & (g > 0)] for g in ratios.values()] or [np.zeros(0)])
    spread = float(np.max(np.abs(np.log(finite)))) if len(finite) else 0.0
    spread = max(spread, math.log(1.05))
    norm = LogNorm(vmin=math.exp(-spread), vmax=math.exp(spread))
    image = None
    for i, other in enumerate(others):
        for j, facet in enumerate(facets):
            ax = axs[i, j]
            grid = ratios[(other, facet)]
            image = ax.imshow(np.where(grid > 0, grid, np.nan), origin="lower", aspect="auto", cmap="RdBu_r",
                              norm=norm)
            _annotate(ax, grid, ".2f")
            _decorate(ax, xs, ys, axes)
            title = f"{other} / {baseline}"
            ax.set_title(title if not rest else f"{title}: {_facet_title(rest, facet, averaged)}", fontsize=9)
    if image is not None:
        fig.colorbar(image, ax=axs, label=f"{metric}: ratio of means (< 1: better than {baseline})", shrink=0.8)
    path = out / f"ratio_{metric}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _phase(out: FsPath, comparison: Sequence[Mapping[str, Any]], axes: Sequence[str], all_axes: Sequence[str],
           metric: str, baseline: str, others: Sequence[str]) -> FsPath:
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    xs, ys, rest, facets, averaged = _layout(comparison, axes, all_axes)
    if averaged:  # a verdict cannot be averaged: one panel per facet regardless
        facets = _unique([tuple(r[a] for a in rest) for r in comparison])
    verdicts = list(_VERDICT_COLORS)
    cmap = ListedColormap([_VERDICT_COLORS[v] for v in verdicts])
    fig, axs = _panels(len(others), len(facets), len(xs), len(ys))
    for i, other in enumerate(others):
        for j, facet in enumerate(facets):
            ax = axs[i, j]
            code = np.full((len(ys), len(xs)), np.nan)
            for r in comparison:
                if r["controller"] != other or (rest and tuple(r[a] for a in rest) != facet):
                    continue
                yi = ys.index(r[axes[1]]) if len(axes) > 1 else 0
                xi = xs.index(r[axes[0]])
                code[yi, xi] = verdicts.index(r["verdict"])
                diff = r["mean_diff"]
                if math.isfinite(diff):
                    text = f"{diff:+.3g}\n[{r['ci_low']:+.2g}, {r['ci_high']:+.2g}]"
                    ax.text(xi, yi, text, ha="center", va="center", fontsize=6)
            ax.imshow(code, origin="lower", aspect="auto", cmap=cmap, vmin=-0.5, vmax=len(verdicts) - 0.5)
            _decorate(ax, xs, ys, axes)
            title = f"{other} vs {baseline}"
            ax.set_title(title if not rest else f"{title}: {_facet_title(rest, facet, False)}", fontsize=9)
    fig.legend(handles=[Patch(color=_VERDICT_COLORS[v], label=f"{v} than {baseline}" if v != "n.s." else
                              "no significant difference") for v in verdicts], loc="outside lower center", ncols=3,
               fontsize=8)
    fig.suptitle(f"{metric}: {baseline} − controller, mean over seeds [95 % CI]\npaired t-test over seeds, α = 0.05",
                 fontsize=9)
    path = out / f"phase_{metric}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _transitions(out: FsPath, summary: Sequence[Mapping[str, Any]], all_axes: Sequence[str],
                 controllers: Sequence[str]) -> FsPath:
    import matplotlib.pyplot as plt

    cells = _unique([r["cell"] for r in summary])
    labels = []
    for cell in cells:
        row = next(r for r in summary if r["cell"] == cell)
        labels.append("\n".join(f"{k.split('.')[-1]}={_label(row[k])}" for k in all_axes) or cell)
    fig, axs = plt.subplots(2, 1, figsize=(max(6.0, 1.1 * len(cells) + 2.0), 6.5), constrained_layout=True)
    width = 0.8 / max(len(controllers), 1)
    for ax, metric, unit in ((axs[0], "transition_peak_cross_track_m", "peak |y_e| after the boundary [m]"),
                             (axs[1], "transition_recovery_s", "recovery to |y_e| ≤ 0.1 m [s]")):
        for k, controller in enumerate(controllers):
            rows = {r["cell"]: r for r in summary if r["controller"] == controller}
            mean = np.array([rows[c].get(f"{metric}_mean", math.nan) if c in rows else math.nan for c in cells])
            low = np.array([rows[c].get(f"{metric}_ci_low", math.nan) if c in rows else math.nan for c in cells])
            high = np.array([rows[c].get(f"{metric}_ci_high", math.nan) if c in rows else math.nan for c in cells])
            err = np.vstack([np.where(np.isfinite(low), mean - low, 0.0),
                             np.where(np.isfinite(high), high - mean, 0.0)])
            x = np.arange(len(cells)) + (k - (len(controllers) - 1) / 2) * width
            ax.bar(x, np.nan_to_num(mean), width, yerr=err, capsize=2, label=controller)
            for xi, m in zip(x, mean, strict=True):
                if not math.isfinite(m):
                    ax.text(xi, 0.0, "n/a", ha="center", va="bottom", fontsize=6, rotation=90)
        ax.set_ylabel(unit)
        ax.set_xticks(range(len(cells)), labels, fontsize=7)
        ax.grid(axis="y", alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[0].set_title("terrain transitions: mean over seeds, 95 % CI (n/a: not recovered by the end of the stretch)",
                     fontsize=9)
    path = out / "transitions.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_sweep(out: FsPath, summary: Sequence[Mapping[str, Any]], comparison: Sequence[Mapping[str, Any]], *,
               axes: Sequence[str], all_axes: Sequence[str], metric: str, baseline: str | None,
               controllers: Sequence[str]) -> list[FsPath]:
    """Write the sweep's plots into ``out`` (see the module docstring); returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    written: list[FsPath] = []
    if not summary:
        return written
    if axes:
        written.append(_heatmaps(out, summary, axes, all_axes, metric, controllers))
        others = [c for c in controllers if c != baseline]
        if baseline is not None and others:
            written.append(_ratios(out, summary, axes, all_axes, metric, baseline, others))
            if comparison:
                written.append(_phase(out, comparison, axes, all_axes, metric, baseline, others))
    if any("transition_peak_cross_track_m_mean" in r for r in summary):
        written.append(_transitions(out, summary, all_axes, controllers))
    return written
