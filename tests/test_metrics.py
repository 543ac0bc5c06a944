"""eq. 72 metrics: hand-computed example, alignment on arc length, windows."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import StraightX, synthetic_trajectory

from tracksim.core.metrics import MetricWindow, aligned, arc_length_grid, mrms_mstd, summarize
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


def test_eq72_on_three_runs_of_four_points():
    """Non-square (k = 3, n = 4), so averaging over the wrong axis changes the value: per point RMS and population
    standard deviation over the runs, then the mean over the points, written out here."""
    e = np.array([[0.1, -0.4, 0.3, 0.0], [0.5, 0.2, -0.1, 0.3], [-0.2, 0.1, 0.6, -0.3]])
    rms = [math.sqrt(sum(e[i, j] ** 2 for i in range(3)) / 3) for j in range(4)]
    std = [math.sqrt(sum((e[i, j] - e[:, j].sum() / 3) ** 2 for i in range(3)) / 3) for j in range(4)]
    mrms, mstd = mrms_mstd(e)
    assert mrms == pytest.approx(sum(rms) / 4, rel=1e-12)
    assert mstd == pytest.approx(sum(std) / 4, rel=1e-12)
    assert mrms_mstd([[0.25]]) == (0.25, 0.0)


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((0, 3)), np.zeros((2, 0)), np.zeros((2, 2, 2))])
def test_eq72_rejects_anything_but_a_non_empty_k_by_n_array(bad):
    with pytest.raises(ValueError, match="shape"):
        mrms_mstd(bad)


def test_grid_is_where_every_run_has_data_and_inside_the_arc_length_window():
    """Runs covering s ∈ [0, 8] and [2, 10] share [2, 8); an s window [3, 6] narrows it; no runs, no grid."""
    path = StraightX(20.0)
    a, b = _run(np.linspace(0.0, 8.0, 81), np.zeros(81)), _run(np.linspace(2.0, 10.0, 81), np.zeros(81))
    grid = arc_length_grid([a.trajectory, b.trajectory], path, spacing_m=0.5)
    assert grid.tolist() == pytest.approx(np.arange(2.0, 8.0, 0.5).tolist())
    window = MetricWindow(s_min_m=3.0, s_max_m=6.0)
    assert arc_length_grid([a.trajectory, b.trajectory], path, window, spacing_m=0.5).tolist() == pytest.approx(
        [3.0, 3.5, 4.0, 4.5, 5.0, 5.5])
    assert len(arc_length_grid([], path)) == 0


def test_x_window_keeps_path_points_on_its_bounds():
    """x ∈ [2, 5] on a path along +x (x = s exactly): both bounds are inside the window."""
    path = StraightX(20.0)
    run = _run(np.linspace(0.0, 10.0, 101), np.zeros(101))
    grid = arc_length_grid([run.trajectory], path, MetricWindow(x_min_m=2.0, x_max_m=5.0), spacing_m=0.5)
    assert grid.tolist() == [2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0]
    assert arc_length_grid([run.trajectory], path, MetricWindow(x_max_m=5.0), spacing_m=0.5)[0] == 0.0


def test_backtracking_and_repeated_samples_do_not_enter_the_alignment():
    """A sample at an arc length already reached (a step back, or a stop at the same s) is dropped: the resampled
    error between s = 1 and 2 interpolates those two samples only."""
    back = _run(np.array([0.0, 1.0, 2.0, 1.5, 3.0]), np.array([0.0, 0.0, 1.0, 5.0, 1.0]))
    stop = _run(np.array([0.0, 1.0, 1.0, 2.0, 3.0]), np.array([0.0, 0.0, 9.0, 1.0, 1.0]))
    for run in (back, stop):
        assert aligned([run.trajectory], "cross_track_error_m", np.array([1.5, 1.75]))[0].tolist() == [0.5, 0.75]


def test_metrics_use_the_finished_runs_and_max_error_every_run():
    """mRMS from the finished run only (the diverged one's large error is left out); max |y_e| from both, over
    every sample of a run when there is no window (also beyond where the other run ends)."""
    path = StraightX(20.0)
    s = np.linspace(0.0, 10.0, 101)
    finished = _run(s, np.full(101, 0.1))
    diverged = _run(s[:51], np.full(51, 2.0), ok=False)
    row = summarize([finished, diverged], path)
    assert row["cross_track_mrms_m"] == pytest.approx(0.1)
    assert row["max_abs_cross_track_m"] == 2.0
    late = _run(s, np.where(s > 9.0, 0.7, 0.1))
    assert summarize([late, diverged], path)["max_abs_cross_track_m"] == 2.0
    assert summarize([late, _run(s[:51], np.full(51, 0.2))], path)["max_abs_cross_track_m"] == 0.7


def test_max_error_in_a_window_includes_its_first_and_last_grid_point():
    """With a window, max |y_e| covers the samples with s from the grid's first to its last point, both included."""
    path = StraightX(20.0)
    window = MetricWindow(s_min_m=2.0, s_max_m=6.01)
    grid = arc_length_grid([_run(np.linspace(0.0, 10.0, 11), np.zeros(11)).trajectory], path, window)
    s = np.array([0.0, 1.0, grid[0], 4.0, grid[-1], 8.0, 10.0])
    for at in (2, 4):                                         # the error peak at the first, then at the last point
        y = np.full(len(s), 0.1)
        y[at], y[0], y[-1] = 0.9, 5.0, 5.0                    # outside the window: larger still, not counted
        assert summarize([_run(s, y)], path, window)["max_abs_cross_track_m"] == 0.9


def test_summarize_takes_the_runs_of_one_controller():
    s = np.linspace(0.0, 10.0, 11)
    with pytest.raises(ValueError, match="one controller"):
        summarize([_run(s, np.zeros(11)), _run(s, np.zeros(11), name="hbz")], StraightX(20.0))
    with pytest.raises(ValueError, match="one controller"):
        summarize([], StraightX(20.0))
    assert summarize([_run(s, np.zeros(11), name="hbz")], StraightX(20.0))["controller"] == "hbz"
