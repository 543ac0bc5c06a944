"""A sweep's results: the tidy table, per-cell means with confidence intervals, and paired controller comparisons.

Results table: one row per (cell, controller, seed) with the cell's axis values (a column per dotted key), the run's
status and reason and its metrics (:data:`RUN_METRICS`, the names of ``summary.csv``; for
one run mRMS is the mean |e| along the path, paper eq. 72 with k = 1).

Summary: per (cell, controller) and metric, the mean over the seeds whose value is finite, and the 95 % confidence
interval of that mean from Student's t distribution, mean ± t₀.₉₇₅,ₙ₋₁ · s/√n (s the sample standard deviation);
no interval for n < 2.

Comparison: per cell, each controller against the baseline (``[report] baseline``, default the first controller),
paired over seeds (common random numbers: seed k of every controller sees the same noise, start and terrain):
d_k = metric(baseline, k) − metric(other, k); a two-sided paired t-test of mean d = 0 at α = 0.05, with the 95 %
confidence interval of the mean difference. Verdict "better" (the other controller's metric is significantly lower),
"worse" (significantly higher) or "n.s." (no significant difference; with a small n this is not a proof of
equality, which is why the interval is reported beside it), or "n/a" with fewer than two pairs. Identical values
(s = 0) are "n.s." with d = 0; a seed where either run has no finite value is left out of the pair.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path as FsPath
from typing import Any

import numpy as np

__all__ = ["ALPHA", "comparison_rows", "mean_ci", "metric_names", "results_rows", "summary_rows", "write_results"]

#: Significance level of the paired tests and 1 − the confidence of the intervals.
ALPHA = 0.05


#: Per-run metrics of the results table: the names of summary.csv (one run: mRMS = mean |e| along the path).
RUN_METRICS = ("cross_track_mrms_m", "heading_mrms_rad", "max_abs_cross_track_m", "time_to_finish_s")
#: Transition metrics (``tracksim.execution.sweep.transition_response``), present when the course crosses a
#: material boundary of the terrain.
TRANSITION_METRICS = ("transition_s_m", "transition_peak_cross_track_m", "transition_recovery_s")


def metric_names() -> tuple[str, ...]:
    return RUN_METRICS + TRANSITION_METRICS


def results_columns(axes: Sequence[str], records: Sequence[Mapping[str, Any]]) -> list[str]:
    """Columns of the results table: the metrics present in any record, in :func:`metric_names` order."""
    present = [m for m in metric_names() if any(m in r for r in records)]
    return ["cell", "controller", "seed", *axes, "status", "reason", "run_seed", *present]


def results_rows(sweep: Any, records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The tidy table's rows: each record with its cell's axis values, in the order of ``sweep_tasks``."""
    values = {cell.name: cell.values for cell in sweep.cells}
    return [{**{k: v for k, v in r.items()}, **values[r["cell"]]} for r in records]


def mean_ci(values: Sequence[float], alpha: float = ALPHA) -> tuple[int, float, float, float]:
    """(n, mean, low, high) of the finite ``values``: the (1 − alpha) t interval of the mean (NaN bounds if n < 2)."""
    from scipy import stats

    x = np.asarray([v for v in values if isinstance(v, int | float) and math.isfinite(v)], dtype=float)
    n = len(x)
    if n == 0:
        return 0, math.nan, math.nan, math.nan
    mean = float(x.mean())
    if n < 2:
        return n, mean, math.nan, math.nan
    half = float(stats.t.ppf(1.0 - alpha / 2.0, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return n, mean, mean - half, mean + half


def _groups(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], list[Mapping[str, Any]]]:
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["cell"], row["controller"]), []).append(row)
    return groups


def summary_rows(rows: Sequence[Mapping[str, Any]], axes: Sequence[str]) -> list[dict[str, Any]]:
    """Per (cell, controller): axis values, runs, finished, and ``<metric>_mean/_ci_low/_ci_high/_n``."""
    metrics = [m for m in metric_names() if any(m in r for r in rows)]
    out = []
    for (cell, controller), group in _groups(rows).items():
        row: dict[str, Any] = {"cell": cell, "controller": controller, **{a: group[0][a] for a in axes},
                               "runs": len(group), "finished": sum(r["status"] == "finished" for r in group)}
        for metric in metrics:
            n, mean, low, high = mean_ci([r.get(metric, math.nan) for r in group])
            row.update({f"{metric}_mean": mean, f"{metric}_ci_low": low, f"{metric}_ci_high": high,
                        f"{metric}_n": n})
        out.append(row)
    return out


def paired_test(baseline: Sequence[float], other: Sequence[float], alpha: float = ALPHA) -> dict[str, Any]:
    """Paired two-sided t-test of mean(baseline − other) = 0 over the pairs where both are finite."""
    from scipy import stats

    d = np.asarray([a - b for a, b in zip(baseline, other, strict=True) if math.isfinite(a) and math.isfinite(b)])
    n = len(d)
    result: dict[str, Any] = {"n": n, "mean_diff": math.nan, "ci_low": math.nan, "ci_high": math.nan,
                              "p_value": math.nan, "verdict": "n/a"}
    if n < 2:  # no test with fewer than two pairs
        return result
    mean, sd = float(d.mean()), float(d.std(ddof=1))
    result["mean_diff"] = mean
    if sd == 0.0:
        result.update(ci_low=mean, ci_high=mean, p_value=1.0 if mean == 0.0 else 0.0,
                      verdict="n.s." if mean == 0.0 else ("better" if mean > 0 else "worse"))
        return result
    half = float(stats.t.ppf(1.0 - alpha / 2.0, n - 1) * sd / math.sqrt(n))
    p = float(2.0 * stats.t.sf(abs(mean) / (sd / math.sqrt(n)), n - 1))
    verdict = "n.s." if p >= alpha else ("better" if mean > 0 else "worse")
    result.update(ci_low=mean - half, ci_high=mean + half, p_value=p, verdict=verdict)
    return result


def comparison_rows(rows: Sequence[Mapping[str, Any]], axes: Sequence[str], metric: str,
                    baseline: str) -> list[dict[str, Any]]:
    """Per cell and controller other than ``baseline``: the paired test of ``metric`` (lower is better)."""
    groups = _groups(rows)
    cells = list(dict.fromkeys(r["cell"] for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    out = []
    for cell in cells:
        base = {r["seed"]: r.get(metric, math.nan) for r in groups.get((cell, baseline), [])}
        for controller in controllers:
            if controller == baseline or (cell, controller) not in groups:
                continue
            group = groups[(cell, controller)]
            other = {r["seed"]: r.get(metric, math.nan) for r in group}
            seeds = sorted(set(base) & set(other))
            test = paired_test([base[s] for s in seeds], [other[s] for s in seeds])
            out.append({"cell": cell, "baseline": baseline, "controller": controller, "metric": metric,
                        **{a: group[0][a] for a in axes}, **test})
    return out


def write_results(out: FsPath, sweep: Any, records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Write results.parquet/.csv, summary.csv, comparison.csv and the plots; return what was written."""
    from tracksim.output.files import write_table
    from tracksim.output.sweep_plots import plot_sweep

    rows = results_rows(sweep, records)
    columns = results_columns(sweep.axes, rows)
    write_table(out / "results", columns, rows, parquet=True)
    summary = summary_rows(rows, sweep.axes)
    write_table(out / "summary", list(summary[0]) if summary else ["cell", "controller"], summary)
    report = sweep.report
    comparison = comparison_rows(rows, sweep.axes, report.metric, report.baseline) if len(sweep.controllers) > 1 \
        else []
    if comparison:
        write_table(out / "comparison", list(comparison[0]), comparison)
    plots = plot_sweep(out, summary, comparison, axes=report.axes, groups=sweep.groups, metric=report.metric,
                       baseline=report.baseline,
                       controllers=sweep.controllers)
    return {"rows": rows, "summary": summary, "comparison": comparison, "plots": plots}
