"""Path-following metrics over repeated runs (paper eq. 72).

For k runs and n points along the path,

    mRMS = (1/n) Σ_j sqrt((1/k) Σ_i e(i, j)²),   ē(j) = (1/k) Σ_i e(i, j),
    mSTD = (1/n) Σ_j sqrt((1/k) Σ_i (e(i, j) − ē(j))²)      (population standard deviation),

for e = y_e (cross-track [m]) or θ_e (heading [rad]). Runs are aligned on the arc length of the closest path
point: every run is resampled on a common grid of path points, so runs of different speed or duration compare
point by point. y_e is always measured to the closest path point, for every controller (HBZ's own reference is
its virtual vehicle, which is not where the error is). For identical deterministic runs mRMS is the mean |e|
along the path and mSTD is 0.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from tracksim.core.trajectory import RunResult, Trajectory
from tracksim_controllers.types import PathLike

if TYPE_CHECKING:
    from tracksim.core.paths import Course


def mrms_mstd(errors: npt.ArrayLike) -> tuple[float, float]:
    """eq. 72 on errors already aligned point by point: shape (k runs, n points). Returns (mRMS, mSTD)."""
    e = np.asarray(errors, dtype=float)
    if e.ndim != 2 or e.size == 0:
        raise ValueError(f"errors must have shape (k, n) with k, n >= 1, got {e.shape}")
    rms = np.sqrt(np.mean(e**2, axis=0))
    std = np.sqrt(np.mean((e - e.mean(axis=0)) ** 2, axis=0))
    return float(rms.mean()), float(std.mean())


@dataclass(frozen=True, slots=True, kw_only=True)
class MetricWindow:
    """Part of the path the metrics cover: path points with x in [x_min_m, x_max_m] and s in [s_min_m, s_max_m].

    ``None`` leaves a bound open. The paper's Table 5 uses x ≥ −20 m (``x_min_m=-20``).
    """

    x_min_m: float | None = None
    x_max_m: float | None = None
    s_min_m: float | None = None
    s_max_m: float | None = None


def _monotone(trajectory: Trajectory) -> npt.NDArray[np.bool_]:
    """Mask of samples where the closest-point arc length reaches a new maximum (drops back-and-forth)."""
    s = trajectory["s_m"]
    prev_max = np.maximum.accumulate(np.concatenate([[-np.inf], s[:-1]]))  # (1,) for an empty run: broadcasts
    return s > prev_max


def arc_length_grid(
    trajectories: Sequence[Trajectory], path: PathLike, window: MetricWindow | None = None, spacing_m: float = 0.05
) -> npt.NDArray[np.float64]:
    """Common arc-length grid [m]: where every run has data, inside ``window``, every ``spacing_m``."""
    if not trajectories or not all(len(t) for t in trajectories):
        return np.zeros(0)
    lo = max(float(t["s_m"][_monotone(t)][0]) for t in trajectories)
    hi = min(float(t["s_m"][_monotone(t)][-1]) for t in trajectories)
    w = window or MetricWindow()
    if w.s_min_m is not None:
        lo = max(lo, w.s_min_m)
    if w.s_max_m is not None:
        hi = min(hi, w.s_max_m)
    # Empty where the runs share no arc length (hi <= lo; a run of one sample spans none).
    grid = np.arange(lo, hi, spacing_m)
    if w.x_min_m is not None:
        grid = grid[_path_x(path, grid) >= w.x_min_m]
    if w.x_max_m is not None:
        grid = grid[_path_x(path, grid) <= w.x_max_m]
    return grid


def _path_x(path: PathLike, s_m: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """x [m] of the path points at arc lengths ``s_m``."""
    return np.array([path.pose_at(s)[0] for s in s_m])


def aligned(trajectories: Sequence[Trajectory], column: str, grid: npt.NDArray[np.float64]) -> np.ndarray:
    """``column`` of every run resampled on the arc-length ``grid``: shape (k, len(grid))."""
    out = np.empty((len(trajectories), len(grid)))
    for i, t in enumerate(trajectories):
        m = _monotone(t)
        out[i] = np.interp(grid, t["s_m"][m], t[column][m])
    return out


def window_mask(trajectory: Trajectory, grid: npt.NDArray[np.float64], window: MetricWindow | None) -> np.ndarray:
    """The samples of a run inside the metric window: every sample without a window (or when the runs share no
    grid), else those whose closest-point arc length lies within the grid's span."""
    mask = np.ones(len(trajectory), dtype=bool)
    if window is not None and len(grid):
        mask = (trajectory["s_m"] >= grid[0]) & (trajectory["s_m"] <= grid[-1])
    return mask


def run_metrics(trajectory: Trajectory, path: PathLike, window: MetricWindow | None = None) -> dict[str, float | int]:
    """Per-run metrics over every sample of one run in the metric window (:func:`window_mask` on the run's own
    :func:`arc_length_grid`): RMS of y_e [m] and θ_e [rad], max |y_e| [m], the samples' time span [s], their number,
    and the path's length [m]. NaN (0 samples) where no sample lies in the window."""
    grid = arc_length_grid([trajectory], path, window)
    empty = len(trajectory) == 0 or (window is not None and not len(grid))  # a window the run never reaches
    mask = np.zeros(len(trajectory), dtype=bool) if empty else window_mask(trajectory, grid, window)
    y_e, th_e, t = (trajectory[c][mask] for c in ("cross_track_error_m", "heading_error_rad", "time_s"))
    nan = math.nan
    return {
        "cross_track_rms_m": float(np.sqrt(np.mean(y_e**2))) if len(y_e) else nan,
        "heading_rms_rad": float(np.sqrt(np.mean(th_e**2))) if len(th_e) else nan,
        "max_abs_cross_track_m": float(np.max(np.abs(y_e))) if len(y_e) else nan,
        "duration_s": float(t[-1] - t[0]) if len(t) else nan,
        "samples": int(len(t)),
        "path_length_m": float(path.length_m),
    }


def summarize(
    results: Sequence[RunResult], path: PathLike, window: MetricWindow | None = None
) -> dict[str, float | int | str]:
    """Metrics of one controller's runs: the row of ``summary.csv``.

    mRMS/mSTD use the finished runs (all runs if none finished); max |y_e| and the run counts use every run.
    """
    controllers = {r.controller for r in results}
    if len(controllers) != 1:
        raise ValueError(f"summarize takes the runs of one controller, got {sorted(controllers) or 'none'}")
    used = [r for r in results if r.ok] or list(results)
    trajs = [r.trajectory for r in used]
    grid = arc_length_grid(trajs, path, window)
    nan = math.nan
    row: dict[str, float | int | str] = {
        "controller": controllers.pop(),
        "runs": len(results),
        "finished": sum(r.ok for r in results),
        "cross_track_mrms_m": nan, "cross_track_mstd_m": nan, "heading_mrms_rad": nan, "heading_mstd_rad": nan,
    }
    if len(grid):
        row["cross_track_mrms_m"], row["cross_track_mstd_m"] = mrms_mstd(aligned(trajs, "cross_track_error_m", grid))
        row["heading_mrms_rad"], row["heading_mstd_rad"] = mrms_mstd(aligned(trajs, "heading_error_rad", grid))
    in_window = []
    for r in results:
        t = r.trajectory
        mask = window_mask(t, grid, window)
        if mask.any():
            in_window.append(float(np.max(np.abs(t["cross_track_error_m"][mask]))))
    row["max_abs_cross_track_m"] = max(in_window) if in_window else nan
    finish = [r.time_to_finish_s for r in results if r.time_to_finish_s is not None]
    row["mean_time_to_finish_s"] = float(np.mean(finish)) if finish else nan
    row["status"] = ", ".join(sorted({r.status for r in results}))
    return row


def as_navigated(result: RunResult, path: Course) -> RunResult:
    """``result`` with its path errors (``s_m``, ``cross_track_error_m``, ``heading_error_rad``) recomputed from the
    measured pose columns, i.e. as the vehicle's navigation log shows them."""
    trajectory = result.trajectory
    if len(trajectory) == 0:
        return result
    s_hint = float(trajectory["s_m"][0])
    errors = np.empty((len(trajectory), 3))
    for i, (x, y, yaw) in enumerate(zip(trajectory["meas_x_m"], trajectory["meas_y_m"], trajectory["meas_yaw_rad"],
                                        strict=True)):
        s_hint, _, y_e, theta_e = path.errors(float(x), float(y), float(yaw), s_hint)
        errors[i] = s_hint, y_e, theta_e
    columns = dict(trajectory.columns) | {"s_m": errors[:, 0], "cross_track_error_m": errors[:, 1],
                                          "heading_error_rad": errors[:, 2]}
    return dataclasses.replace(result, trajectory=type(trajectory)(columns))
