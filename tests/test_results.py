"""Tests of result files (CSV/JSON round trips, atomic writes, summary table) and of the PNG figures."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
from conftest import SampledPath, mesh_terrain, synthetic_trajectory

from tracksim.core.analysis import icr_fit
from tracksim.core.trajectory import STANDARD_COLUMNS, RunResult, Trajectory
from tracksim.output import files as results
from tracksim.output import plots


def _Path() -> SampledPath:  # noqa: N802 - the sine course every plot here draws
    return SampledPath(20.0, lambda x: 2.0 * np.sin(x / 5.0), n=201)


def _run(controller: str, run_index: int, n: int = 300, seed: int = 7) -> RunResult:
    rng = np.random.default_rng(seed + run_index)
    t = np.arange(n) * 0.02
    cols = {c: rng.normal(size=n) for c in STANDARD_COLUMNS}
    cols.update(time_s=t, s_m=t * 1.5, x_m=t * 1.5, y_m=2.0 * np.sin(t * 1.5 / 5.0) + 0.5 * np.exp(-t),
                cross_track_error_m=0.5 * np.exp(-t) * np.cos(3 * t))
    cols["icr_fit_y_left_m"] = np.where(t > 1.0, 1.3 + 0.01 * rng.normal(size=n), np.nan)
    if controller == "hbz":
        cols.update(diag_icr_y_left_m=1.0 + 0.3 * (1 - np.exp(-t)), diag_icr_y_right_m=-1.0 - 0.3 * (1 - np.exp(-t)))
    if controller == "adrc":
        cols.update({f"diag_alpha_{i}": 0.1 * i * (1 - np.exp(-t)) for i in (1, 2, 3)})
        cols.update({f"diag_beta_{i}": 0.01 * i * t for i in (1, 2, 3)})
    return RunResult(controller, run_index, seed + run_index, "finished", "", Trajectory(cols), float(t[-1]))


def _summary_rows() -> list[dict]:
    return [
        {"controller": "morin", "runs": 5, "finished": 5, "cross_track_mrms_m": 0.123456, "cross_track_mstd_m": 0.01,
         "heading_mrms_rad": 0.0456, "heading_mstd_rad": 0.002, "max_abs_cross_track_m": 1.9,
         "mean_time_to_finish_s": 123.456},
        {"controller": "hbz", "runs": 5, "finished": 3, "cross_track_mrms_m": float("nan"), "cross_track_mstd_m": None,
         "heading_mrms_rad": np.float64(0.5), "heading_mstd_rad": 0.1, "max_abs_cross_track_m": 10.25,
         "mean_time_to_finish_s": None, "note": "two diverged"},
    ]


# ---------------------------------------------------------------------------------------------- CSV / JSON


def test_run_csv_round_trip_exact_at_17_digits(tmp_path: Path) -> None:
    run = _run("hbz", 2)
    path = results.write_run_csv(tmp_path, run, significant_digits=17)
    assert path == tmp_path / "runs" / "hbz_run2.csv"
    back = results.read_run_csv(path)
    names = list(back)
    assert names[: len(STANDARD_COLUMNS)] == list(STANDARD_COLUMNS)
    assert set(names) == set(run.trajectory.names)
    for name in names:
        np.testing.assert_array_equal(back[name], run.trajectory[name])  # NaN compares equal here


def test_run_csv_default_precision_and_header(tmp_path: Path) -> None:
    run = _run("adrc", 0, n=50)
    path = results.write_run_csv(tmp_path, run)
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = list(reader)
    assert len(rows) == 50 and all(len(r) == len(header) for r in rows)
    assert "diag_alpha_1" in header and "time_s" == header[0]
    back = np.genfromtxt(path, delimiter=",", names=True)
    np.testing.assert_allclose(back["diag_beta_3"], run.trajectory["diag_beta_3"], rtol=1e-9, atol=1e-300)


def test_empty_trajectory_csv_has_header_only(tmp_path: Path) -> None:
    run = RunResult("morin", 0, 0, "error", "boom", synthetic_trajectory(0))
    path = results.write_run_csv(tmp_path, run)
    assert path.read_text().strip().split(",") == list(STANDARD_COLUMNS)
    assert all(len(v) == 0 for v in results.read_run_csv(path).values())


def test_runs_index(tmp_path: Path) -> None:
    runs = [_run("morin", 0, n=10), _run("morin", 1, n=12)]
    path = results.write_runs_index(tmp_path, runs)
    rows = list(csv.DictReader(open(path, newline="")))
    assert [r["file"] for r in rows] == ["morin_run0.csv", "morin_run1.csv"]
    assert [int(r["samples"]) for r in rows] == [10, 12]


def test_summary_csv_round_trip(tmp_path: Path) -> None:
    rows = _summary_rows()
    path = results.write_summary(tmp_path, rows)
    assert path == tmp_path / "summary.csv"
    back = results.read_summary(path)
    assert list(back[0])[: len(results.SUMMARY_COLUMNS)] == list(results.SUMMARY_COLUMNS)
    assert list(back[0])[-1] == "note"
    assert float(back[0]["cross_track_mrms_m"]) == rows[0]["cross_track_mrms_m"]
    assert back[1]["cross_track_mrms_m"] == "" and back[1]["mean_time_to_finish_s"] == ""
    assert back[1]["note"] == "two diverged" and back[0]["note"] == ""


def test_format_summary_table_alignment() -> None:
    table = results.format_summary_table(_summary_rows())
    lines = table.splitlines()
    assert len(lines) == 5
    assert "y_e mRMS" in lines[0] and "θ_e mRMS" in lines[0] and "t_finish" in lines[0]
    assert "[m]" in lines[1] and "[rad]" in lines[1] and "[s]" in lines[1]
    assert set(lines[2]) <= {"-", " "}
    # numbers are right-aligned: each numeric cell ends where its header ends
    header_end = lines[0].index("y_e mRMS") + len("y_e mRMS")
    assert lines[1][:header_end].endswith("[m]")
    assert lines[3][:header_end].endswith("0.1235")
    assert lines[4][:header_end].endswith("–")
    assert lines[3].startswith("morin") and lines[4].startswith("hbz  ")
    assert "123.46" in lines[3]
    assert max(map(len, lines)) <= 100
    assert results.format_summary_table([]) == "(no results)"


def test_write_json_strict_and_converts_numpy(tmp_path: Path) -> None:
    obj = {"a": np.float64(1.5), "b": np.arange(3), "c": float("nan"), "d": (np.int64(2), Path("x/y")),
           "e": {"inf": math.inf}}
    path = results.write_json(tmp_path / "sub" / "out.json", obj)
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": 1.5, "b": [0, 1, 2], "c": None, "d": [2, "x/y"], "e": {"inf": None}}


def test_atomic_write_keeps_old_file_on_interrupt(tmp_path: Path) -> None:
    target = tmp_path / "summary.csv"
    target.write_text("old\n")
    with pytest.raises(KeyboardInterrupt):
        with results.atomic_output(target) as tmp:
            tmp.write_text("half a fi")
            raise KeyboardInterrupt
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.csv"]  # temp file removed


# ---------------------------------------------------------------------------------------------- plots


def _assert_png(path: Path | None, min_width: int = 400) -> np.ndarray:
    assert path is not None and path.exists() and path.stat().st_size > 5000
    image = mpimg.imread(path)
    assert image.ndim == 3 and image.shape[1] >= min_width
    assert np.ptp(image[..., :3]) > 0.5  # not a blank canvas
    return image


def _grid_terrain():
    return mesh_terrain(np.linspace(-2.0, 22.0, 49), np.linspace(-6.0, 6.0, 25),
                        lambda x, y: 0.3 * np.sin(x / 3.0) * np.cos(y / 4.0), 10.0, ((100, 150, 70), (214, 190, 130)),
                        triangles=False)


@pytest.fixture(scope="module")
def runs() -> list[RunResult]:
    return [_run(c, k) for c in ("morin", "hbz", "adrc") for k in (0, 1)]


def test_plot_cross_track(tmp_path: Path, runs: list[RunResult]) -> None:
    image = _assert_png(plots.plot_cross_track(runs, 20.0, tmp_path / "ct.png"))
    assert image.shape[0] > image.shape[1] * 0.6  # three stacked panels


def test_plot_xy_with_terrain_and_equal_axes(tmp_path: Path, runs: list[RunResult]) -> None:
    _assert_png(plots.plot_xy(runs, _Path(), tmp_path / "xy.png", terrain=_grid_terrain()))
    _assert_png(plots.plot_xy(runs, _Path(), tmp_path / "xy_flat.png"))


def test_plot_estimates_has_hbz_and_adrc_panels(tmp_path: Path, runs: list[RunResult]) -> None:
    _assert_png(plots.plot_estimates(runs, tmp_path / "est.png"))
    fig = plots.figure_estimates(runs)
    titles = [ax.get_title(loc="left") for ax in fig.axes]
    # HBZ: one panel per estimated ICR coordinate (this run has y_ICRl, y_ICRr); ADRC: α and β
    assert titles == ["hbz, ICR EKF: y_ICRl", "hbz, ICR EKF: y_ICRr", "adrc, disturbance EKF: α1, α2, α3",
                      "adrc, disturbance EKF: β1, β2, β3"]
    # every run in every panel: the lines of each run index carry its line style
    for ax in fig.axes:
        styles = {line.get_linestyle() for line in ax.get_lines()}
        assert len(styles) == 2, ax.get_title(loc="left")  # runs 0 and 1
    assert len(fig.axes[2].get_lines()) == 3 * 2  # α1..α3 × 2 runs
    assert plots.plot_estimates([r for r in runs if r.controller == "morin"], tmp_path / "none.png") is None
    assert not (tmp_path / "none.png").exists()


def _turning_run(omega: np.ndarray, y_left: float, y_right: float, x_c: float, noise: float) -> RunResult:
    n = len(omega)
    rng = np.random.default_rng(3)
    v_x = np.full(n, 1.0)
    trajectory = synthetic_trajectory(
        n, time_s=np.arange(n) * 0.02, v_x_mps=v_x, omega_radps=omega, v_y_mps=-x_c * omega + noise *
        rng.normal(size=n), belt_v_left_mps=v_x - y_left * omega + noise * rng.normal(size=n),
        belt_v_right_mps=v_x - y_right * omega + noise * rng.normal(size=n))
    return RunResult("hbz", 0, 0, "finished", "", trajectory)


def test_icr_fit_from_truth_recovers_the_icrs_where_turning_and_is_blank_on_straights() -> None:
    # 10 s straight, 10 s turn at 0.3 rad/s, 10 s straight; eq. 1–2 with (y_L, y_R, x_c) = (1.2, −1.3, 0.1) m
    omega = np.concatenate([np.zeros(500), np.full(500, 0.3), np.zeros(500)])
    fit = icr_fit(_turning_run(omega, 1.2, -1.3, 0.1, noise=0.01).trajectory)
    turning = slice(600, 900)
    np.testing.assert_allclose(fit["icr_y_left_m"][turning], 1.2, atol=0.02)
    np.testing.assert_allclose(fit["icr_y_right_m"][turning], -1.3, atol=0.02)
    np.testing.assert_allclose(fit["icr_x_c_m"][turning], 0.1, atol=0.02)
    for values in fit.values():
        assert np.all(np.isnan(values[:400])) and np.all(np.isnan(values[1100:]))  # not observable
    # the per-sample quotient (the icr_fit_* columns) is noise where ω is small; the window is not
    wiggle = np.concatenate([np.zeros(500), 0.3 * np.sin(np.arange(1000) * 0.02)])
    smooth = icr_fit(_turning_run(wiggle, 1.2, -1.3, 0.1, noise=0.01).trajectory)["icr_y_left_m"]
    shown = np.isfinite(smooth)
    assert shown.sum() > 300 and np.nanmax(np.abs(smooth - 1.2)) < 0.1


class _Window:
    x_min_m, x_max_m, s_min_m, s_max_m = 5.0, None, None, None


def test_cross_track_marks_the_metrics_window_and_material_boundaries(runs: list[RunResult]) -> None:
    from tracksim.physics import terrain as tt

    path = _Path()
    path.s_m = np.linspace(0.0, 20.0, 201)  # type: ignore[attr-defined]
    ground = tt.with_material_regions(tt.flat(half_size_m=(30.0, 10.0), resolution=(16, 8)),
                                      [tt.HalfPlane(material="loose-sand", point_xy_m=(12.0, 0.0))],
                                      material_resolution=(240, 1))
    fig = plots.figure_cross_track(runs, 20.0, path, _Window(), ground)
    assert [ax.get_title(loc="left") for ax in fig.axes] == ["morin", "hbz", "adrc"]
    for ax in fig.axes:
        assert {line.get_linestyle() for line in ax.get_lines() if line.get_label().startswith("run")} == {
            "-", "--"}  # both runs, each in its own style
        (span,) = [p for p in ax.patches if p.get_label() == plots.WINDOW_LABEL]
        x0, x1 = span.get_x(), span.get_x() + span.get_width()
        assert x0 == 0.0 and x1 == pytest.approx(5.0, abs=0.11)  # outside: x < 5 m, i.e. s < 5 m here
        (boundary,) = [line for line in ax.get_lines() if line.get_label() == plots.BOUNDARY_LABEL]
        assert boundary.get_xdata()[0] == pytest.approx(12.0, abs=0.2)
    assert any("loose-sand" in t.get_text() for t in fig.axes[0].texts)


def test_xy_has_a_height_colour_bar_a_material_legend_and_frames_the_course(runs: list[RunResult]) -> None:
    from tracksim.physics import terrain as tt

    ground = tt.Slope(angle_rad=0.1, start_x_m=5.0).apply(tt.flat(half_size_m=(80.0, 40.0), resolution=(81, 41)))
    fig = plots.figure_xy(runs, _Path(), terrain=ground)
    ax, bar = fig.axes
    assert bar.get_ylabel() == "terrain height [m]"
    labels = [t.get_text() for legend in fig.legends for t in legend.get_texts()]
    assert {"morin", "hbz", "adrc", "run 0", "run 1", "reference path", "concrete (everywhere)"} <= set(labels)
    # framed around the course (x 0–20 m, |y| <= 2.5 m), not the 160 m × 80 m field
    assert ax.get_xlim()[0] > -5.0 and ax.get_xlim()[1] < 25.0


def test_plots_tolerate_missing_columns_and_short_runs(tmp_path: Path) -> None:
    empty = RunResult("morin", 0, 0, "error", "x", Trajectory({}))
    one = RunResult("hbz", 0, 0, "diverged", "y", Trajectory({"time_s": np.zeros(1), "x_m": np.zeros(1),
                                                                  "y_m": np.zeros(1), "diag_icr_y_left_m": np.ones(1),
                                                                  "cross_track_error_m": np.zeros(1)}))
    assert plots.plot_cross_track([empty], 10.0, tmp_path / "a.png") is None
    assert plots.plot_cross_track([empty, one], None, tmp_path / "b.png") is not None  # falls back to time
    assert plots.plot_xy([empty], None, tmp_path / "c.png") is None
    assert plots.plot_xy([empty, one], _Path(), tmp_path / "d.png") is not None
    assert plots.plot_estimates([one], tmp_path / "e.png") is not None
    written = plots.plot_all(tmp_path / "all", [empty], _Path())
    assert [p.name for p in written] == ["xy.png"]  # only the path can be drawn


def test_plot_all_with_a_terrain_object(tmp_path: Path, runs: list[RunResult]) -> None:
    from tracksim.physics import terrain as tt

    ground = tt.Slope(angle_rad=0.1, start_x_m=5.0).apply(tt.flat(half_size_m=(15.0, 8.0), resolution=(61, 33)))
    assert plots.plot_xy(runs, _Path(), tmp_path / "xy_terrain.png", terrain=ground) is not None


def test_plot_all(tmp_path: Path, runs: list[RunResult]) -> None:
    written = plots.plot_all(tmp_path, runs, _Path(), terrain=_grid_terrain())
    assert [p.name for p in written] == ["cross_track.png", "xy.png", "estimates.png"]
    for p in written:
        _assert_png(p)


def test_controller_colours_are_distinct_and_stable() -> None:
    fixed = {plots.controller_color(c) for c in ("morin", "hbz", "adrc")}
    assert len(fixed) == 3
    assert plots.controller_color("my_ctrl") == plots.controller_color("my_ctrl")
    assert plots.controller_color("my_ctrl") not in fixed


def test_atomic_files_get_normal_permissions(tmp_path: Path) -> None:
    import os

    umask = os.umask(0)
    os.umask(umask)
    path = results.write_json(tmp_path / "x.json", {"a": 1})
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
