"""The field check: replications reproducible from their seed, the band/coverage logic and the scores, the
kinematic baseline, the CLI."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from tracksim.cli import main
from tracksim.studies import field_check as fc


def _rows(values, experiment="straight-1m", controller="morin"):
    return [{"experiment": experiment, "replication": i, "seed": i, "controller": controller,
             "y_e_mrms_m": v, "y_e_mstd_m": v, "theta_e_mrms_rad": v, "theta_e_mstd_rad": np.nan, "cpu_s": 1.0}
            for i, v in enumerate(values)]


def test_cell_summary_band_median_inside_and_coverage():
    values = np.linspace(0.0, 1.0, 101)  # percentiles are exact: p5 = 0.05, median = 0.5, p95 = 0.95
    summary = fc.cell_summary(_rows(values))["straight-1m"]
    cell = summary["cells"]["morin"]["y_e_mrms_m"]
    assert (cell["p5"], cell["median"], cell["p95"]) == pytest.approx((0.05, 0.5, 0.95))
    assert cell["field"] == fc.TABLE4["morin"][0] and cell["inside"] is True
    outside = fc.cell_summary(_rows(values * 0.1))["straight-1m"]  # band [0.005, 0.095]: 0.303 and 0.149 outside
    assert outside["cells"]["morin"]["y_e_mrms_m"]["inside"] is False
    assert outside["cells"]["morin"]["theta_e_mrms_rad"]["inside"] is True  # 0.047 in [0.005, 0.095]
    assert outside["cells"]["morin"]["theta_e_mstd_rad"]["inside"] is None  # no finite values: no band
    assert (outside["inside"], outside["cells_with_band"]) == (1, 3)
    # field 0.303 within 30 % of the median 0.05? no; of 0.5? |0.303 - 0.5| = 0.197 > 0.15: no
    assert summary["y_e_mrms_within_30pct"]["morin"] is False
    near = fc.cell_summary(_rows(np.full(5, 0.28)))["straight-1m"]
    assert near["y_e_mrms_within_30pct"]["morin"] is True
    no_field = fc.cell_summary(_rows(values, experiment="straight-2m"))["straight-2m"]
    assert "inside" not in no_field and no_field["cells"]["morin"]["y_e_mrms_m"]["inside"] is None


def test_replication_seeds_are_distinct_and_stable():
    seeds = {fc.replication_seed(0, e, r) for e in fc.EXPERIMENTS for r in range(20)}
    assert len(seeds) == 60
    assert fc.replication_seed(0, "curved", 3) == fc.replication_seed(0, "curved", 3)
    assert fc.replication_seed(1, "curved", 3) != fc.replication_seed(0, "curved", 3)


def test_without_switches_each_source_off_in_the_built_scenario():
    on = fc.experiment_scenario("straight-1m")
    assert on.spec.terrain.roughness is not None and on.spec.terrain.soil_variation is not None
    assert on.spec.plant.drive_errors is not None and on.spec.sensors.position_error_sigma_m > 0
    assert on.spec.initial.jitter_position_m > 0
    off = {source: fc.experiment_scenario("straight-1m", fc.without({}, source)) for source in fc.SOURCES}
    assert off["roughness"].spec.terrain.roughness is None and off["roughness"].spec.terrain.soil_variation
    assert off["soil"].spec.terrain.soil_variation is None and off["soil"].spec.terrain.roughness
    assert off["drive"].spec.plant.drive_errors is None
    nav = off["nav"].spec.sensors
    assert (nav.position_error_sigma_m, nav.heading_bias_sigma_rad, nav.heading_drift_sigma_rad,
            nav.outage_rate_hz) == (0.0, 0.0, 0.0, 0.0)
    assert nav.position_noise_m == on.spec.sensors.position_noise_m  # white noise is the sensor, not a source
    assert (off["start"].spec.initial.jitter_position_m, off["start"].spec.initial.jitter_yaw_rad) == (0.0, 0.0)
    none = fc.experiment_scenario("straight-1m", fc.VARIABILITY_PRESETS["none"])
    assert none.spec.terrain.roughness is None and none.spec.plant.drive_errors is None
    with pytest.raises(ValueError, match="source"):
        fc.without({}, "weather")


@pytest.mark.slow
def test_a_replication_is_a_pure_function_of_its_seed_and_equals_tracksim_run(tmp_path):
    from tracksim.execution.runner import RunSpec, run_scenario
    from tracksim.output.sinks import standard_sinks

    a = fc.replicate("straight-2m", 11, max_time_s=2.0, metrics_from="truth")
    b = fc.replicate("straight-2m", 11, max_time_s=2.0, metrics_from="truth")
    c = fc.replicate("straight-2m", 12, max_time_s=2.0, metrics_from="truth")
    strip = [{k: v for k, v in row.items() if k != "cpu_s"} for row in a]
    assert strip == [{k: v for k, v in row.items() if k != "cpu_s"} for row in b]
    assert [r["y_e_mrms_m"] for r in a] != [r["y_e_mrms_m"] for r in c]
    assert [r["controller"] for r in a] == ["morin", "adrc", "hbz"]
    # the replication is `tracksim run SCENARIO --seed 11`: same runs, same metrics
    results = run_scenario(RunSpec(fc.experiment_scenario("straight-2m"), tmp_path,
                                   outputs=standard_sinks("off", plots=False), seed=11, max_time_s=2.0, progress=False))
    from tracksim.execution.runner import summary_rows

    rows = summary_rows(results, results and fc.experiment_scenario("straight-2m").build_course(),
                        fc.experiment_scenario("straight-2m").metrics)
    assert [r["cross_track_mrms_m"] for r in rows] == [r["y_e_mrms_m"] for r in a]
    # the variability changes the run: with every source off the same seed gives other numbers
    d = fc.replicate("straight-2m", 11, fc.VARIABILITY_PRESETS["none"], max_time_s=2.0, metrics_from="truth")
    assert [r["theta_e_mrms_rad"] for r in a] != [r["theta_e_mrms_rad"] for r in d]


@pytest.mark.slow
def test_cli_writes_the_replications_csv_with_the_issue_columns(tmp_path, capsys):
    code = main(["field-check", "--replications", "1", "--first-replication", "4", "--experiments", "straight-2m",
                 "--max-time", "1", "--jobs", "1", "--out", str(tmp_path / "fc")])
    assert code == 1  # runs cut at 1 s do not finish: exit 1, the rows are written
    with (tmp_path / "fc" / "replications.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == fc.CSV_COLUMNS
    assert {r["replication"] for r in rows} == {"4"}
    assert rows[0]["seed"] == str(fc.replication_seed(0, "straight-2m", 4))
    assert (tmp_path / "fc" / "field_check.json").is_file() and (tmp_path / "fc" / "field_check.png").is_file()
    assert "CPU time per replication" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [["--replications", "0"], ["--without", "weather"], ["--experiments", "zigzag"]])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv):
    assert main(["field-check", "--out", str(tmp_path / "x"), *argv]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_as_navigated_measures_the_errors_of_the_measured_pose():
    from conftest import synthetic_trajectory

    from tracksim.core.paths import Course
    from tracksim.core.trajectory import RunResult

    path = Course.straight(10.0)
    n = 50
    x = np.linspace(0.0, 9.0, n)
    trajectory = synthetic_trajectory(n, x_m=x, y_m=np.full(n, 0.2), s_m=x, cross_track_error_m=np.full(n, 0.2),
                                      meas_x_m=x, meas_y_m=np.full(n, 0.5), meas_yaw_rad=np.full(n, 0.1))
    result = RunResult(controller="morin", run_index=0, seed=0, status="finished", reason="", trajectory=trajectory)
    navigated = fc.as_navigated(result, path).trajectory
    np.testing.assert_allclose(navigated["cross_track_error_m"], 0.5, atol=1e-9)
    np.testing.assert_allclose(navigated["heading_error_rad"], 0.1, atol=1e-9)
    np.testing.assert_allclose(navigated["s_m"], x, atol=1e-6)
    assert np.all(result.trajectory["cross_track_error_m"] == 0.2)  # the original is untouched


def test_cli_bad_set_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "fc"
    code = main(["field-check", "--set", "terrain.roughness.iso8608_class=Z", "--replications", "1", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "terrain.roughness.iso8608_class" in err and '"Z"' in err
    assert not out.exists()


def test_cells_carry_pit_crps_and_sharpness_of_the_scores_module_and_the_scaled_crps_averages_them():
    from tracksim.core.scores import crps, pit

    rng = np.random.default_rng(0)
    values = rng.normal(0.3, 0.05, 40)
    summary = fc.cell_summary(_rows(values))["straight-1m"]
    cell = summary["cells"]["morin"]["y_e_mrms_m"]
    assert cell["pit"] == pit(values, 0.303) and cell["crps"] == crps(values, 0.303)
    assert cell["sharpness"] == pytest.approx(cell["p95"] - cell["p5"])
    # one controller: each metric's mean CRPS is its cell's; the scaled CRPS divides by the metric's mean Table 4
    # value over the three controllers
    assert summary["mean_crps"]["y_e_mrms_m"] == cell["crps"] and summary["mean_crps"]["theta_e_mstd_rad"] is None
    scales = [np.mean([fc.TABLE4[c][i] for c in fc.TABLE4]) for i in range(3)]
    scaled = [crps(values, fc.TABLE4["morin"][i]) / scales[i] for i in range(3)]
    assert summary["scaled_crps"] == pytest.approx(np.mean(scaled), rel=1e-12)
    # a point mass at the field value scores 0; moved by d it scores |d| (the CRPS of a point mass)
    exact = [{**r, "y_e_mrms_m": 0.303, "y_e_mstd_m": 0.149, "theta_e_mrms_rad": 0.047} for r in _rows(values)]
    assert fc.cell_summary(exact)["straight-1m"]["scaled_crps"] == pytest.approx(0.0, abs=1e-12)
    moved = [{**r, "y_e_mrms_m": 0.403} for r in exact]
    assert fc.cell_summary(moved)["straight-1m"]["mean_crps"]["y_e_mrms_m"] == pytest.approx(0.1, abs=1e-12)


def test_field_values_come_from_the_table_handed_in():
    rows = _rows(np.linspace(0.1, 0.2, 30), experiment="bag-1")
    tables = {"bag-1": {"table": "my log", "values": {"morin": (0.15, 0.15, 0.15, 0.15)}}}
    entry = fc.cell_summary(rows, tables)["bag-1"]
    assert entry["table"] == "my log" and entry["cells"]["morin"]["y_e_mrms_m"]["pit"] == pytest.approx(0.5, abs=0.04)
    assert entry["inside"] == 3


def test_the_band_warning_starts_below_the_replications_a_band_needs():
    from tracksim.core.scores import MIN_REPLICATIONS_FOR_BAND

    assert fc.band_warning(MIN_REPLICATIONS_FOR_BAND) is None and fc.band_warning(30) is None
    warning = fc.band_warning(2)
    assert str(MIN_REPLICATIONS_FOR_BAND) in warning and "33%" in warning      # (2 − 1)/(2 + 1)


def test_the_calibration_objective_is_the_scaled_crps_of_table_4_and_prefers_sharp_and_right():
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("field_calibrate",
                                                  Path(__file__).parents[1] / "tools" / "field_calibrate.py")
    calibrate = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(calibrate)

    def rows(spread):
        rng = np.random.default_rng(1)
        return [{"experiment": "straight-1m", "replication": i, "seed": i, "controller": c,
                 **{m: v * (1.0 + spread * rng.standard_normal())
                    for m, v in zip(fc.METRICS, fc.TABLE4[c], strict=True)}}
                for i in range(30) for c in fc.TABLE4]

    sharp, vague = (calibrate.score(fc.cell_summary(rows(s))) for s in (0.05, 0.5))
    assert sharp < vague
    # a wide band covers every cell, a sharp one fewer: the count of cells inside would have chosen the vague one
    assert fc.cell_summary(rows(0.5))["straight-1m"]["inside"] >= fc.cell_summary(rows(0.05))["straight-1m"]["inside"]
    assert sharp == fc.cell_summary(rows(0.05))["straight-1m"]["scaled_crps"]


def test_the_kinematic_variant_has_the_field_icrs_and_every_non_terrain_source_of_the_3d_check():
    mujoco = fc.experiment_scenario("curved")
    kinematic = fc.experiment_scenario("curved", plant="kinematic")
    plant = kinematic.spec.plant
    assert (plant.kind, plant.y_left_m, plant.y_right_m, plant.x_c_m) == ("kinematic", *fc.FIELD_ICRS_M)
    assert plant.gauge_m == mujoco.track_gauge_m and kinematic.spec.terrain is None
    assert plant.drive_errors == mujoco.spec.plant.drive_errors
    for table in ("sensors", "initial", "path", "stop", "metrics", "control"):
        assert getattr(kinematic.spec, table) == getattr(mujoco.spec, table), table
    # the ablation of a terrain source is void there; the others act
    off = fc.experiment_scenario("curved", fc.without(fc.without({}, "roughness"), "drive"), plant="kinematic")
    assert off.spec.plant.drive_errors is None and off.spec.terrain is None
    with pytest.raises(ValueError, match="plant"):
        fc.experiment_scenario("curved", plant="wheeled")


def test_a_kinematic_replication_writes_its_plant_and_moves_with_the_drive_errors():
    a = fc.replicate("straight-2m", 3, max_time_s=4.0, plant="kinematic")
    assert {r["plant"] for r in a} == {"kinematic"} and [r["controller"] for r in a] == ["morin", "adrc", "hbz"]
    b = fc.replicate("straight-2m", 3, {"plant.drive_errors.gain_error_sigma": 0.03}, max_time_s=4.0,
                     plant="kinematic")
    assert [r["y_e_mrms_m"] for r in a] != [r["y_e_mrms_m"] for r in b]
    again = fc.replicate("straight-2m", 3, max_time_s=4.0, plant="kinematic")
    assert [{k: v for k, v in r.items() if k != "cpu_s"} for r in again] == \
        [{k: v for k, v in r.items() if k != "cpu_s"} for r in a]


def test_cli_kinematic_check_records_plant_versions_and_the_band_warning(tmp_path, capsys):
    import json

    out = tmp_path / "fc"
    code = main(["field-check", "--plant", "kinematic", "--replications", "2", "--experiments", "straight-1m",
                 "--max-time", "3", "--jobs", "1", "--out", str(out)])
    assert code == 1                                     # runs cut at 3 s do not finish
    with (out / "replications.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == fc.CSV_COLUMNS and {r["plant"] for r in rows} == {"kinematic"}
    document = json.loads((out / "field_check.json").read_text())
    assert document["meta"]["plant"] == "kinematic" and document["warnings"] == [fc.band_warning(2)]
    assert {"python", "numpy", "mujoco", "dm-control"} <= set(document["meta"]["versions"])
    assert document["meta"]["platform"] and "git" in document["meta"]
    assert document["variability"]["effective"]["straight-1m"]["plant"]["y_left_m"] == 1.3
    with (out / "scores.csv").open() as handle:
        scores = list(csv.DictReader(handle))
    assert tuple(scores[0]) == fc.SCORE_COLUMNS and len(scores) == 12
    cell = document["summary"]["straight-1m"]["cells"]["hbz"]["theta_e_mrms_rad"]
    row = next(r for r in scores if (r["controller"], r["metric"]) == ("hbz", "theta_e_mrms_rad"))
    assert row["plant"] == "kinematic" and float(row["crps"]) == cell["crps"] and float(row["pit"]) == cell["pit"]
    captured = capsys.readouterr()
    assert "PIT" in captured.out and "CRPS" in captured.out and "scaled CRPS" in captured.out
    assert "warning" in captured.err and "below 19" in captured.err
