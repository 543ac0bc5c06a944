"""eq. 72 metrics: hand-computed example, alignment on arc length, windows."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import synthetic_trajectory

from tracksim.core.metrics import MetricWindow, arc_length_grid, mrms_mstd, summarize
from tracksim.core.paths import Course
from tracksim.core.trajectory import RunResult


def test_eq72_hand_computed():
    # k = 2 runs, n = 2 points. RMS per point: sqrt(5), sqrt(10); deviations from the mean are ±1 everywhere.
    mrms, mstd = mrms_mstd([[1.0, 2.0], [3.0, 4.0]])
    assert mrms == pytest.approx((math.sqrt(5) + math.sqrt(10)) / 2)
    assert mstd == pytest.approx(1.0)


def test_identical_runs_give_mean_abs_error_and_zero_std():
    e = np.array([0.1, -0.3, 0.2, 0.0])
    mrms, mstd = mrms_mstd(np.tile(e, (5, 1)))
    assert mrms == pytest.approx(np.mean(np.abs(e)))
    assert mstd == pytest.approx(0.0, abs=1e-15)


def _run(s, y_e, name="morin", ok=True):
    trajectory = synthetic_trajectory(len(s), s_m=s, cross_track_error_m=y_e, time_s=np.arange(len(s)) * 0.1)
    return RunResult(name, 0, 0, "finished" if ok else "diverged", "", trajectory, 1.0 if ok else None)


def test_runs_are_aligned_on_arc_length_not_time():
    """The same error profile y_e(s) = 0.1 sin(s) driven at two speeds gives identical runs on arc length."""
    path = Course.straight(10.0)
    slow = np.linspace(0, 10, 2001)
    fast = np.linspace(0, 10, 301)
    row = summarize([_run(slow, 0.1 * np.sin(slow)), _run(fast, 0.1 * np.sin(fast))], path)
    assert row["cross_track_mstd_m"] == pytest.approx(0.0, abs=1e-4)
    grid = np.arange(0, 10, 0.05)
    assert row["cross_track_mrms_m"] == pytest.approx(np.mean(np.abs(0.1 * np.sin(grid))), rel=1e-3)


def test_window_on_x_and_max_error():
    path = Course.straight(40.0, start=(-40.0, 0.0, 0.0))
    s = np.linspace(0, 40, 801)
    y = np.where(s < 20, 1.0, 0.1)  # large error before x = -20 m, small after
    row = summarize([_run(s, y)], path, MetricWindow(x_min_m=-20.0))
    assert row["cross_track_mrms_m"] == pytest.approx(0.1)
    assert row["max_abs_cross_track_m"] == pytest.approx(0.1)
    assert summarize([_run(s, y)], path)["max_abs_cross_track_m"] == pytest.approx(1.0)


def test_backtracking_samples_are_ignored_and_diverged_runs_counted():
    path = Course.straight(10.0)
    s = np.array([0.0, 1.0, 2.0, 1.5, 3.0, 10.0])
    grid = arc_length_grid([_run(s, np.zeros(6)).trajectory], path)
    assert grid[0] == 0.0 and grid[-1] < 10.0
    row = summarize([_run(s, np.zeros(6)), _run(s[:3], np.ones(3), ok=False)], path)
    assert row["runs"] == 2 and row["finished"] == 1
    assert row["max_abs_cross_track_m"] == 1.0


def test_two_samples_are_enough_for_a_grid_and_one_is_not():
    """A run of two samples spans an arc-length interval (linear interpolation), one sample does not."""
    path = Course.straight(10.0)
    two = _run(np.array([0.0, 1.0]), np.array([0.2, 0.2]))
    assert len(arc_length_grid([two.trajectory], path)) == 20
    assert summarize([two], path)["cross_track_mrms_m"] == pytest.approx(0.2)
    one = _run(np.array([0.5]), np.array([0.2]))
    assert len(arc_length_grid([one.trajectory], path)) == 0
