"""Plots of a sweep's per-cell summary (``tracksim.execution.sweep_results``), as PNG files.

- ``heatmap_<metric>.png``: the mean of ``metric`` over seeds on two axes, one row of panels per controller.
- ``ratio_<metric>.png``: mean(controller) / mean(baseline) on the same axes (< 1: the controller does better).
- ``phase_<metric>.png``: the phase diagram of the paired tests: where each controller is significantly better than
  the baseline, significantly worse, or not significantly different, with the mean difference in each cell.
- ``transitions.png``: per cell and controller, the peak cross-track error after a material boundary and the
  recovery time, with 95 % confidence intervals (sweeps whose course crosses a boundary).

Keys zipped together are one axis (labelled by their distinct values, ``concrete → dry-sand``). Axes beyond the two
plotted ones make one column of panels per combination of their values (at most :data:`MAX_FACETS`; beyond that
they are averaged, and the title says so). Axis values are categories.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path as FsPath
from typing import Any

import numpy as np

__all__ = ["plot_sweep", "MAX_FACETS"]

MAX_FACETS = 6
_VERDICT_COLORS = {"better": "#2a9d47", "n.s.": "#c9c9c9", "worse": "#d1495b", "n/a": "#ffffff"}
_VERDICT_LABELS = {"better": "better than {baseline}", "n.s.": "no significant difference",
                   "worse": "worse than {baseline}", "n/a": "fewer than 2 paired seeds"}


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


def _hashable(value: Any) -> Any:
    if isinstance(value, list | tuple):
        return tuple(_hashable(v) for v in value)
    if isinstance(value, Mapping):
        return tuple(sorted((k, _hashable(v)) for k, v in value.items()))
    return value


class _Group:
    """An axis of the plots: one sweep key, or keys zipped together (whose values always go together)."""

    def __init__(self, keys: Sequence[str]) -> None:
        self.keys = tuple(keys)

    def value(self, row: Mapping[str, Any]) -> tuple[Any, ...]:
        return tuple(_hashable(row[k]) for k in self.keys)

    def label(self, value: tuple[Any, ...]) -> str:
        """The distinct scalar values, joined by arrows (``concrete → dry-sand``); arrays and tables are left out."""
        scalars = _unique([v for v in value if not isinstance(v, tuple)])
        return " → ".join(_label(v) for v in scalars) or "…"

    @property
    def name(self) -> str:
        return self.keys[0] if len(self.keys) == 1 else f"{self.keys[0]} (+{len(self.keys) - 1} zipped)"


def _layout(rows: Sequence[Mapping[str, Any]], axes: Sequence[str], groups: Sequence[Sequence[str]]):  # noqa: ANN202
    """(x group, y group or None, x values, y values, other groups, facet combinations, averaged?)."""
    all_groups = [_Group(g) for g in groups]

    def group_of(key: str) -> _Group:
        return next(g for g in all_groups if key in g.keys)

    x = group_of(axes[0])
    y = group_of(axes[1]) if len(axes) > 1 else None
    xs = _unique([x.value(r) for r in rows])
    ys = _unique([y.value(r) for r in rows]) if y else [()]
    rest = [g for g in all_groups if g is not x and g is not y]
    facets = _unique([tuple(g.value(r) for g in rest) for r in rows]) if rest else [()]
    averaged = len(facets) > MAX_FACETS
    if averaged:
        facets = [()]
    return x, y, xs, ys, rest, facets, averaged


def _position(row: Mapping[str, Any], x: _Group, y: _Group | None, xs: list[Any], ys: list[Any]) -> tuple[int, int]:
    return (ys.index(y.value(row)) if y else 0), xs.index(x.value(row))


def _in_facet(row: Mapping[str, Any], rest: Sequence[_Group], facet: tuple[Any, ...]) -> bool:
    return not facet or tuple(g.value(row) for g in rest) == facet


def _grid(rows: Sequence[Mapping[str, Any]], value_key: str, layout: tuple[Any, ...],
          facet: tuple[Any, ...]) -> np.ndarray:
    """Mean of ``value_key`` per (y, x) over the rows of ``facet`` (all rows if ``facet`` is empty)."""
    x, y, xs, ys, rest, _, _ = layout
    sums = np.zeros((len(ys), len(xs)))
    counts = np.zeros((len(ys), len(xs)))
    for r in rows:
        value = r.get(value_key, math.nan)
        if not _in_facet(r, rest, facet) or not isinstance(value, int | float) or not math.isfinite(value):
            continue
        i, j = _position(r, x, y, xs, ys)
        sums[i, j] += value
        counts[i, j] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def _facet_title(rest: Sequence[_Group], facet: tuple[Any, ...], averaged: bool) -> str:
    if averaged:
        return f"mean over {', '.join(g.name for g in rest)}"
    return ", ".join(f"{g.keys[0]} = {g.label(v)}" for g, v in zip(rest, facet, strict=True))


def _panels(n_rows: int, n_cols: int, n_x: int, n_y: int):  # noqa: ANN202
    import matplotlib.pyplot as plt

    width = max(3.2, 0.9 * n_x + 1.8)
    height = max(2.4, 0.55 * n_y + 1.6)
    fig, axs = plt.subplots(n_rows, n_cols, figsize=(max(6.5, width * n_cols), height * n_rows + 0.6), squeeze=False,
                            constrained_layout=True)
    return fig, axs


def _decorate(ax: Any, layout: tuple[Any, ...]) -> None:
    x, y, xs, ys = layout[:4]
    ax.set_xticks(range(len(xs)), [x.label(v) for v in xs], rotation=30 if len(xs) > 4 else 0, fontsize=7)
    ax.set_xlabel(x.name, fontsize=8)
    if y is not None:
        ax.set_yticks(range(len(ys)), [y.label(v) for v in ys], fontsize=7)
        ax.set_ylabel(y.name, fontsize=8)
    else:
        ax.set_yticks([])


def _annotate(ax: Any, grid: np.ndarray, fmt: str) -> None:
    for (i, j), value in np.ndenumerate(grid):
        if math.isfinite(value):
            ax.text(j, i, format(value, fmt), ha="center", va="center", fontsize=7)


def _heatmaps(out: FsPath, summary: Sequence[Mapping[str, Any]], axes: Sequence[str],
              groups: Sequence[Sequence[str]], metric: str, controllers: Sequence[str]) -> FsPath:
    import matplotlib.pyplot as plt

    layout = _layout(summary, axes, groups)
    _, _, xs, ys, rest, facets, averaged = layout
    fig, axs = _panels(len(controllers), len(facets), len(xs), len(ys))
    grids = {(c, f): _grid([r for r in summary if r["controller"] == c], f"{metric}_mean", layout, f)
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
            _decorate(ax, layout)
            title = controller if not rest else f"{controller}: {_facet_title(rest, facet, averaged)}"
            ax.set_title(title, fontsize=8)
    if image is not None:
        fig.colorbar(image, ax=axs, label=f"{metric} (mean over seeds)", shrink=0.8)
    path = out / f"heatmap_{metric}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _ratios(out: FsPath, summary: Sequence[Mapping[str, Any]], axes: Sequence[str], groups: Sequence[Sequence[str]],
            metric: str, baseline: str, others: Sequence[str]) -> FsPath:
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    layout = _layout(summary, axes, groups)
    _, _, xs, ys, rest, facets, averaged = layout
    fig, axs = _panels(len(others), len(facets), len(xs), len(ys))
    base_rows = [r for r in summary if r["controller"] == baseline]
    ratios = {}
    for other in others:
        other_rows = [r for r in summary if r["controller"] == other]
        for facet in facets:
            base = _grid(base_rows, f"{metric}_mean", layout, facet)
            value = _grid(other_rows, f"{metric}_mean", layout, facet)
            with np.errstate(invalid="ignore", divide="ignore"):
                ratios[(other, facet)] = np.where(base > 0, value / base, np.nan)
    finite = np.concatenate([g[np.isfinite(g) & (g > 0)] for g in ratios.values()] or [np.zeros(0)])
    spread = max(float(np.max(np.abs(np.log(finite)))) if len(finite) else 0.0, math.log(1.05))
    norm = LogNorm(vmin=math.exp(-spread), vmax=math.exp(spread))
    image = None
    for i, other in enumerate(others):
        for j, facet in enumerate(facets):
            ax = axs[i, j]
            grid = ratios[(other, facet)]
            image = ax.imshow(np.where(grid > 0, grid, np.nan), origin="lower", aspect="auto", cmap="RdBu_r",
                              norm=norm)
            _annotate(ax, grid, ".2f")
            _decorate(ax, layout)
            title = f"{other} / {baseline}"
            ax.set_title(title if not rest else f"{title}: {_facet_title(rest, facet, averaged)}", fontsize=8)
    if image is not None:
        fig.colorbar(image, ax=axs, label=f"{metric}: ratio of means (< 1: better than {baseline})", shrink=0.8)
    path = out / f"ratio_{metric}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _phase(out: FsPath, comparison: Sequence[Mapping[str, Any]], axes: Sequence[str],
           groups: Sequence[Sequence[str]], metric: str, baseline: str, others: Sequence[str]) -> FsPath:
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    layout = _layout(comparison, axes, groups)
    x, y, xs, ys, rest, facets, averaged = layout
    if averaged:  # a verdict cannot be averaged: one panel per facet regardless
        facets = _unique([tuple(g.value(r) for g in rest) for r in comparison])
    verdicts = list(_VERDICT_COLORS)
    cmap = ListedColormap([_VERDICT_COLORS[v] for v in verdicts])
    fig, axs = _panels(len(others), len(facets), len(xs), len(ys))
    for i, other in enumerate(others):
        for j, facet in enumerate(facets):
            ax = axs[i, j]
            code = np.full((len(ys), len(xs)), np.nan)
            for r in comparison:
                if r["controller"] != other or not _in_facet(r, rest, facet):
                    continue
                yi, xi = _position(r, x, y, xs, ys)
                code[yi, xi] = verdicts.index(r["verdict"])
                diff = r["mean_diff"]
                if math.isfinite(diff):
                    text = f"{diff:+.3g}\n[{r['ci_low']:+.2g}, {r['ci_high']:+.2g}]"
                    ax.text(xi, yi, text, ha="center", va="center", fontsize=6)
            ax.imshow(code, origin="lower", aspect="auto", cmap=cmap, vmin=-0.5, vmax=len(verdicts) - 0.5)
            _decorate(ax, layout)
            title = f"{other} vs {baseline}"
            ax.set_title(title if not rest else f"{title}: {_facet_title(rest, facet, False)}", fontsize=8)
    fig.legend(handles=[Patch(facecolor=_VERDICT_COLORS[v], edgecolor="#888888",
                              label=_VERDICT_LABELS[v].format(baseline=baseline)) for v in verdicts],
               loc="outside lower center", ncols=2, fontsize=8)
    fig.suptitle(f"{metric}: {baseline} − controller, mean over seeds [95 % CI]\npaired t-test over seeds, α = 0.05",
                 fontsize=9)
    path = out / f"phase_{metric}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _transitions(out: FsPath, summary: Sequence[Mapping[str, Any]], groups: Sequence[Sequence[str]],
                 controllers: Sequence[str]) -> FsPath:
    import matplotlib.pyplot as plt

    cells = _unique([r["cell"] for r in summary])
    labels = []
    for cell in cells:
        row = next(r for r in summary if r["cell"] == cell)
        labels.append("\n".join(_Group(g).label(_Group(g).value(row)) for g in groups) or cell)
    fig, axs = plt.subplots(2, 1, figsize=(max(6.0, 1.0 * len(cells) + 2.0), 7.0), constrained_layout=True)
    width = 0.8 / max(len(controllers), 1)
    for ax, metric, unit in ((axs[0], "transition_peak_cross_track_m", "peak |y_e| after the boundary [m]"),
                             (axs[1], "transition_recovery_s", "recovery to |y_e| ≤ 0.1 m [s]")):
        for k, controller in enumerate(controllers):
            rows = {r["cell"]: r for r in summary if r["controller"] == controller}

            def column(suffix: str, rows: Mapping[str, Any] = rows, metric: str = metric) -> np.ndarray:
                return np.array([rows[c].get(f"{metric}_{suffix}", math.nan) if c in rows else math.nan
                                 for c in cells])

            mean, low, high = column("mean"), column("ci_low"), column("ci_high")
            err = np.vstack([np.where(np.isfinite(low), mean - low, 0.0),
                             np.where(np.isfinite(high), high - mean, 0.0)])
            x = np.arange(len(cells)) + (k - (len(controllers) - 1) / 2) * width
            ax.bar(x, np.nan_to_num(mean), width, yerr=err, capsize=2, label=controller)
            for xi, m in zip(x, mean, strict=True):
                if not math.isfinite(m):
                    ax.text(xi, 0.0, "n/a", ha="center", va="bottom", fontsize=6, rotation=90)
        ax.set_ylabel(unit, fontsize=8)
        ax.set_xticks(range(len(cells)), labels, fontsize=6)
        ax.grid(axis="y", alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[0].set_title("terrain transitions: mean over seeds with 95 % CI; n/a: not recovered by the end",
                     fontsize=9)
    path = out / "transitions.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_sweep(out: FsPath, summary: Sequence[Mapping[str, Any]], comparison: Sequence[Mapping[str, Any]], *,
               axes: Sequence[str], groups: Sequence[Sequence[str]], metric: str, baseline: str | None,
               controllers: Sequence[str]) -> list[FsPath]:
    """Write the sweep's plots into ``out`` (see the module docstring); returns the files written.

    Args:
        axes: The one or two keys to plot on x and y.
        groups: The sweep's axes as groups of keys that vary together (one key each, or a zipped group).
    """
    import matplotlib

    matplotlib.use("Agg")
    written: list[FsPath] = []
    if not summary:
        return written
    if axes:
        written.append(_heatmaps(out, summary, axes, groups, metric, controllers))
        others = [c for c in controllers if c != baseline]
        if baseline is not None and others:
            written.append(_ratios(out, summary, axes, groups, metric, baseline, others))
            if comparison:
                written.append(_phase(out, comparison, axes, groups, metric, baseline, others))
    if any("transition_peak_cross_track_m_mean" in r for r in summary):
        written.append(_transitions(out, summary, groups, controllers))
    return written
