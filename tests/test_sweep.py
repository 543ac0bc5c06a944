"""Sweeps: the file format, bit-identical results for any worker count and backend, restart after kill -9,
failure records, the statistics of the summary and comparison, and the transition metrics."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tracksim.cli import main as cli_main
from tracksim.execution import sweep as sweep_module
from tracksim.execution.sweep import load_sweep, run_sweep, sweep_tasks, transition_response, with_overrides
from tracksim.execution.sweep_results import mean_ci, paired_test, results_rows, summary_rows
from tracksim.scenario import ScenarioError

# A short kinematic course with a turn, noisy sensor and a jittered start: runs take milliseconds and differ by seed.
BASE = """
name = "kin"
runs = 1
seed = 3
[plant]
kind = "kinematic"
[path]
shape = "segments"
segments = [{length_m = 3.0}, {radius_m = 3.0, angle_rad = 1.5708}, {length_m = 2.0}]
[initial]
offset_m = 0.5
jitter_position_m = 0.1
[controllers.morin]
preset = "paper-sim"
reference_speed_mps = 2.0
[controllers.hbz]
preset = "paper-sim"
[sensors]
rate_hz = 20.0
position_noise_m = 0.02
[stop]
timeout_s = 20.0
"""

SWEEP = """
base = "base.toml"
seeds = 2
[set]
"stop.timeout_s" = 15.0
[axes]
"plant.y_left_m" = [1.0, 1.4]
"controllers.*.max_yaw_rate_radps" = [2.0, 50.0]
"""


def _files(tmp_path: Path, sweep: str = SWEEP) -> Path:
    (tmp_path / "base.toml").write_text(BASE)
    file = tmp_path / "sweep.toml"
    file.write_text(sweep)
    return file


def _table(out: Path) -> str:
    return (out / "results.csv").read_text()


def test_cells_are_the_grid_with_overrides_applied_and_wildcards_expanded(tmp_path: Path) -> None:
    sweep = load_sweep(_files(tmp_path))
    assert [c.name for c in sweep.cells] == ["c0000", "c0001", "c0002", "c0003"]
    assert sweep.axes == ("plant.y_left_m", "controllers.*.max_yaw_rate_radps")
    last = sweep.cells[3]
    assert last.values == {"plant.y_left_m": 1.4, "controllers.*.max_yaw_rate_radps": 50.0}
    assert last.scenario.plant.y_left_m == 1.4 and last.scenario.stop.timeout_s == 15.0
    limits = {c.name: c.overrides.get("max_yaw_rate_radps") for c in sweep.cells[2].scenario.controllers}
    assert limits == {"morin": 2.0, "hbz": 2.0}
    assert sweep.cells[0].scenario.plant.y_left_m == 1.0  # the base itself is not changed by a cell


def test_zipped_axis_and_latin_hypercube(tmp_path: Path) -> None:
    text = SWEEP[:SWEEP.index("[axes]")] + """
[zip.icr]
"plant.y_left_m" = [1.0, 1.2, 1.4]
"plant.y_right_m" = [-1.0, -1.2, -1.4]
[zip.gains]
"controllers.morin.k2" = [4.0, 6.0]
"controllers.hbz.k2" = [90.0, 110.0]
[sample]
kind = "lhs"
n = 5
seed = 1
ranges = { "sensors.position_noise_m" = [0.0, 0.05], "initial.offset_m" = [-1.0, 1.0] }
"""
    sweep = load_sweep(_files(tmp_path, text))
    assert len(sweep.cells) == 30
    assert {(c.values["controllers.morin.k2"], c.values["controllers.hbz.k2"]) for c in sweep.cells} == {
        (4.0, 90.0), (6.0, 110.0)}
    pairs = {(c.values["plant.y_left_m"], c.values["plant.y_right_m"]) for c in sweep.cells}
    assert pairs == {(1.0, -1.0), (1.2, -1.2), (1.4, -1.4)}
    noise = np.array([c.values["sensors.position_noise_m"] for c in sweep.cells[:5]])
    offset = np.array([c.values["initial.offset_m"] for c in sweep.cells[:5]])
    # Latin hypercube: each of the n equal strata of each range holds exactly one point.
    assert sorted(np.floor(noise / 0.05 * 5).astype(int)) == [0, 1, 2, 3, 4]
    assert sorted(np.floor((offset + 1.0) / 2.0 * 5).astype(int)) == [0, 1, 2, 3, 4]
    assert sweep.cells[0].scenario.sensors.position_noise_m == pytest.approx(noise[0])


@pytest.mark.parametrize(("axes", "expected"), [
    ('"plant.y_left_mm" = [1.0]', "sweep.toml: plant.y_left_mm: 1.0 — unknown key"),
    ('"plant.y_left_m" = [-500.0]', "sweep.toml: plant.y_left_m: -500.0 — must be in [-100, 100] m"),
    ('"plant.y_left_m" = 1.0', "sweep.toml: axes.plant.y_left_m: 1.0 — must be a non-empty array"),
    ('"plant.y_left_m" = []', "sweep.toml: axes.plant.y_left_m: [] — must be a non-empty array of values"),
    ('"controllers.adrc.k2" = [1.0]', "controller 'adrc' is not configured in the base scenario"),
])
def test_bad_input_is_one_line_naming_the_sweep_file_exit_2_before_anything_runs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], axes: str, expected: str) -> None:
    file, message = _sweep_error(tmp_path, capsys, f'base = "base.toml"\nseeds = 2\n[axes]\n{axes}\n')
    assert expected in message and message.startswith(str(file))


def _sweep_error(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str) -> tuple[Path, str]:
    """The sweep file of ``text`` and the one line ``tracksim sweep`` prints for it (exit 2, nothing written)."""
    file = _files(tmp_path, text)
    out = tmp_path / "out"
    assert cli_main(["sweep", str(file), "--out", str(out)]) == 2
    message = capsys.readouterr().err.strip()
    assert "\n" not in message and not out.exists(), message
    return file, message


_AXIS = '[axes]\n"plant.y_left_m" = [1.0]\n'
_RANGES = 'ranges = { "initial.offset_m" = [0.0, 1.0] }\n'


@pytest.mark.parametrize(("text", "expected"), [
    ('seeds = 2\nbasis = 1\n', "basis: 1 — unknown key; valid keys: base, controllers, seeds, vary_terrain, "
                                "max_time_s, metrics_from, set, axes, zip, sample, report"),
    ("seeds = 0\n", "seeds: 0 — must be in [1, 1000]"),
    ("seeds = 1001\n", "seeds: 1001 — must be in [1, 1000]"),
    ("seeds = true\n", "seeds: true — not an integer"),
    ("seeds = 1.5\n", "seeds: 1.5 — not an integer"),
    ("vary_terrain = 1\n", "vary_terrain: 1 — must be true or false"),
    ("max_time_s = -1.0\n", "max_time_s: -1.0 — must be in (0, inf) s"),
    ("max_time_s = inf\n", "max_time_s: inf — must be finite"),
    ('max_time_s = "60"\n', 'max_time_s: "60" — not a number'),
    ("controllers = []\n", "controllers: [] — must have at least 1 item(s), not 0"),
    ('controllers = ["morin", "morin"]\n', 'controllers: ["morin", "morin"] — names a controller twice'),
    ('controllers = "morin"\n', 'controllers: "morin" — must be an array'),
    ('controllers = ["pp"]\n', 'controllers: "pp" — not configured in this scenario'),
    ("set = 3\n", "set: 3 — must be a table"),
    ("axes = [1]\n", "axes: [1] — must be a table"),
    ('[zip]\n"plant.y_left_m" = [1.0, 1.2]\n"plant.y_right_m" = [-1.0]\n',
     "zip: {plant.y_left_m = 2, plant.y_right_m = 1} — zipped arrays must have equal lengths"),
    ('[zip.icr]\n"plant.y_left_m" = 1.0\n', "zip.icr.plant.y_left_m: 1.0 — must be a non-empty array of values"),
    ('[sample]\nkind = "sobol"\nn = 2\n' + _RANGES, 'sample.kind: "sobol" — must be one of lhs, random'),
    ("[sample]\n" + _RANGES, "sample.n: required key is missing"),
    ("[sample]\nn = 0\n" + _RANGES, "sample.n: 0 — must be in [1, 10000]"),
    ("[sample]\nn = 3\nseed = -1\n" + _RANGES, "sample.seed: -1 — must be in [0, 2^63)"),
    ("[sample]\nn = 3\nextra = 1\n" + _RANGES, "sample.extra: 1 — unknown key; valid keys: kind, n, seed, ranges"),
    ('[sample]\nn = 3\nranges = { "initial.offset_m" = [1.0, 0.0] }\n',
     "sample.ranges.initial.offset_m: [1.0, 0.0] — must be [low, high] with low < high"),
    ('[sample]\nn = 3\nranges = { "initial.offset_m" = [0.0, 1.0, 2.0] }\n',
     "sample.ranges.initial.offset_m: [0.0, 1.0, 2.0] — must be [low, high] with low < high"),
    ("[sample]\nn = 3\nranges = {}\n", "sample.ranges: {} — must have at least 1 item(s), not 0"),
    (_AXIS + '[report]\nmetric = "speed"\n', 'report.metric: "speed" — must be one of cross_track_mrms_m, '),
    (_AXIS + '[report]\naxes = ["seed"]\n', 'report.axes: ["seed"] — must be one or two of the sweep\'s axes: '
                                             "plant.y_left_m"),
    (_AXIS + '[report]\naxes = ["a", "b", "c"]\n', 'report.axes: ["a", "b", "c"] — must have at most 2 item(s)'),
    (_AXIS + '[report]\nbaseline = "adrc"\n', 'report.baseline: "adrc" — must be one of morin, hbz'),
    (_AXIS + '[report]\ncolour = "red"\n', 'report.colour: "red" — unknown key; valid keys: metric, axes, baseline'),
])
def test_every_bad_key_of_a_sweep_file_is_one_line_with_key_and_value(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, expected: str) -> None:
    file, message = _sweep_error(tmp_path, capsys, f'base = "base.toml"\n{text}')
    assert message.startswith(f"{file}: {expected}"), message


@pytest.mark.parametrize(("text", "expected"), [
    ("seeds = 1\n", "base: required key is missing"),
    ('base = ""\n', 'base: "" — must not be empty'),
    ("base = 3\n", "base: 3 — must be a string"),
    ('base = "nope.toml"\n', 'base: "nope.toml" — no such scenario file'),
])
def test_a_missing_or_bad_base_is_one_line(tmp_path: Path, text: str, expected: str) -> None:
    file = _files(tmp_path, text)
    with pytest.raises(ScenarioError) as error:
        load_sweep(file)
    assert str(error.value).startswith(f"{file}: {expected}")


def test_with_overrides_reports_the_source_and_leaves_the_scenario_alone(tmp_path: Path) -> None:
    sweep = load_sweep(_files(tmp_path))
    changed = with_overrides(sweep.base, {"controllers.hbz.k2": 2.5}, source="s.toml")
    assert dict(next(c for c in changed.controllers if c.name == "hbz").overrides)["k2"] == 2.5
    assert "k2" not in next(c for c in sweep.base.controllers if c.name == "hbz").overrides
    with pytest.raises(ScenarioError, match=r"^s\.toml: stop\.timeout_s: -1\.0 — must be in"):
        with_overrides(sweep.base, {"stop.timeout_s": -1.0}, source="s.toml")


def test_same_table_for_one_and_two_workers_and_a_restart_runs_only_what_is_missing(tmp_path: Path) -> None:
    sweep = load_sweep(_files(tmp_path))
    one, two = tmp_path / "one", tmp_path / "two"
    assert cli_main(["sweep", str(sweep.file), "--out", str(one), "--workers", "1"]) == 0
    assert cli_main(["sweep", str(sweep.file), "--out", str(two), "--workers", "2"]) == 0
    assert _table(one) == _table(two)
    rows = _table(one).splitlines()
    assert len(rows) == 1 + 4 * 2 * 2 and rows[0].startswith(
        "cell,controller,seed,plant.y_left_m,controllers.*.max_yaw_rate_radps,status,reason,run_seed,"
        "cross_track_mrms_m,heading_mrms_rad,max_abs_cross_track_m,time_to_finish_s")
    # seeds differ from each other, and each seed is the same for both controllers (common random numbers)
    records = run_sweep(sweep, one, progress=False)
    by_seed = {(r["cell"], r["seed"]): set() for r in records}
    for r in records:
        by_seed[(r["cell"], r["seed"])].add(r["run_seed"])
    assert all(len(s) == 1 for s in by_seed.values()) and len({r["run_seed"] for r in records}) == 2
    assert len({r["cross_track_mrms_m"] for r in records}) == len(records)
    # remove two records: a restart runs exactly those two
    (one / "runs" / "c0001" / "hbz-seed1.json").unlink()
    (one / "runs" / "c0003" / "morin-seed0.json").unlink()
    assert cli_main(["sweep", str(sweep.file), "--out", str(one), "--report-only"]) == 1  # 2 runs missing
    assert len(_table(one).splitlines()) == 1 + 14
    rerun: list[tuple[str, str, int]] = []
    run_sweep(sweep, one, progress=False, on_record=lambda r: rerun.append((r["cell"], r["controller"], r["seed"])))
    assert sorted(rerun) == [("c0001", "hbz", 1), ("c0003", "morin", 0)]
    assert cli_main(["sweep", str(sweep.file), "--out", str(one)]) == 0
    assert _table(one) == _table(two)


def test_runs_go_seed_major_so_an_unfinished_sweep_has_as_many_seeds_in_every_cell(tmp_path: Path) -> None:
    sweep = load_sweep(_files(tmp_path))
    done: list[tuple[int, str, str]] = []
    records = run_sweep(sweep, tmp_path / "out", progress=False,
                        on_record=lambda r: done.append((r["seed"], r["cell"], r["controller"])))
    order = {name: k for k, name in enumerate(sweep.controllers)}
    assert done == sorted(done, key=lambda d: (d[0], d[1], order[d[2]]))
    assert [d[0] for d in done[:8]] == [0] * 8           # every cell's seed 0 before any seed 1
    # the table stays cell-major whatever the order the runs were done in
    assert [(r["cell"], r["seed"]) for r in records] == sorted((r["cell"], r["seed"]) for r in records)


def test_another_sweep_in_the_same_out_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = _files(tmp_path, SWEEP.replace("seeds = 2", "seeds = 1").replace("[2.0, 50.0]", "[50.0]"))
    out = tmp_path / "out"
    assert cli_main(["sweep", str(file), "--out", str(out)]) == 0
    file.write_text(file.read_text().replace("[1.0, 1.4]", "[1.0, 1.2]"))
    capsys.readouterr()
    assert cli_main(["sweep", str(file), "--out", str(out)]) == 2
    assert "holds the runs of a different sweep" in capsys.readouterr().err


def test_a_failing_run_is_recorded_with_its_reason_and_the_exit_code_is_1(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Starting 0.5 m off the path, a 0.3 m divergence limit ends every run at once; a 0.9 m limit lets them finish.
    text = 'base = "base.toml"\nseeds = 1\ncontrollers = ["morin"]\n[axes]\n"stop.max_cross_track_m" = [0.3, 0.9]\n'
    out = tmp_path / "out"
    assert cli_main(["sweep", str(_files(tmp_path, text)), "--out", str(out)]) == 1
    import pyarrow.parquet as pq

    table = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["status"] for r in table] == ["diverged", "finished"]
    assert "cross-track" in table[0]["reason"] or "path" in table[0]["reason"]
    assert "c0000 morin seed 0: diverged" in capsys.readouterr().out


def test_confidence_interval_and_paired_test_match_their_closed_forms() -> None:
    from scipy import stats

    values = [1.0, 2.0, 4.0, 7.0]
    n, mean, low, high = mean_ci(values + [math.nan])
    half = stats.t.ppf(0.975, 3) * np.std(values, ddof=1) / 2.0
    assert (n, mean) == (4, 3.5) and low == pytest.approx(3.5 - half) and high == pytest.approx(3.5 + half)
    base = [0.30, 0.32, 0.29, 0.35, 0.31]
    other = [0.20, 0.25, 0.21, 0.30, 0.22]
    test = paired_test(base, other)
    assert test["p_value"] == pytest.approx(stats.ttest_rel(base, other).pvalue)
    assert test["verdict"] == "better" and test["ci_low"] > 0
    assert paired_test(other, base)["verdict"] == "worse"
    assert paired_test(base, [b + e for b, e in zip(base, [0.01, -0.01, 0.02, -0.02, 0.0], strict=True)])[
        "verdict"] == "n.s."


def test_summary_groups_by_cell_and_controller(tmp_path: Path) -> None:
    sweep = load_sweep(_files(tmp_path))
    records = [{"cell": c.name, "controller": k, "seed": s, "status": "finished", "cross_track_mrms_m": float(s)}
               for c in sweep.cells for s in range(3) for k in sweep.controllers]
    summary = summary_rows(results_rows(sweep, records), sweep.axes)
    assert len(summary) == 8 and all(r["cross_track_mrms_m_mean"] == 1.0 for r in summary)
    assert summary[1]["plant.y_left_m"] == 1.0 and summary[-1]["controllers.*.max_yaw_rate_radps"] == 50.0


def test_transition_response_peak_and_recovery() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    s = t.copy()  # 1 m/s along the path
    y = np.where(t < 4.0, 0.02, 0.0)
    y[(t >= 4.0) & (t <= 6.0)] = [0.3, 0.2, 0.15, 0.12, 0.05]  # boundary at s = 4 m
    peak, recovery = transition_response(t, s, y, boundary_s_m=4.0)
    assert peak == 0.3 and recovery == 2.0  # last sample outside 0.1 m at t = 5.5 s; inside from t = 6.0 s
    assert transition_response(t, s, y, boundary_s_m=20.0) == (pytest.approx(math.nan, nan_ok=True),) * 2
    never = np.where(t >= 4.0, 0.5, 0.0)
    assert math.isnan(transition_response(t, s, never, boundary_s_m=4.0)[1])
    assert transition_response(t, s, np.zeros_like(t), boundary_s_m=4.0) == (0.0, 0.0)


@pytest.mark.slow
def test_kill_9_mid_sweep_then_restart_recomputes_nothing_written(tmp_path: Path) -> None:
    text = SWEEP.replace("seeds = 2", "seeds = 4")
    file = _files(tmp_path, text)
    out, reference = tmp_path / "killed", tmp_path / "reference"
    command = [sys.executable, "-m", "tracksim", "sweep", str(file), "--out", str(out), "--workers", "2"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120.0
        while len(list((out / "runs").glob("*/*.json"))) < 4 and time.monotonic() < deadline:
            assert process.poll() is None, "the sweep ended before it could be killed"
            time.sleep(0.02)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the parent and its pool workers, at once
        process.wait()
    written = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/*.json")}
    assert 4 <= len(written) < 32
    assert all(sweep_module.read_record(p) is not None for p in written)  # atomic: no half-written record
    sweep = load_sweep(file)
    rerun: list[dict] = []
    run_sweep(sweep, out, workers=2, progress=False, on_record=rerun.append)
    assert len(rerun) == 32 - len(written)
    assert all(p.stat().st_mtime_ns == m for p, m in written.items())  # none of the written runs was redone
    assert cli_main(["sweep", str(file), "--out", str(out)]) == 0
    assert cli_main(["sweep", str(file), "--out", str(reference), "--workers", "1"]) == 0
    assert _table(out) == _table(reference)


@pytest.mark.slow
def test_ray_backend_gives_the_same_table_as_the_local_one(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="the ray backend needs the optional extra tracksim[ray]")
    file = _files(tmp_path, SWEEP.replace("seeds = 2", "seeds = 1"))
    local, ray_out = tmp_path / "local", tmp_path / "ray"
    assert cli_main(["sweep", str(file), "--out", str(local), "--workers", "1"]) == 0
    assert cli_main(["sweep", str(file), "--out", str(ray_out), "--backend", "ray", "--workers", "2"]) == 0
    assert _table(local) == _table(ray_out)


def test_run_with_two_workers_writes_the_same_files(tmp_path: Path) -> None:
    scenario = tmp_path / "base.toml"
    scenario.write_text(BASE.replace("runs = 1", "runs = 2"))
    outputs = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        assert cli_main(["run", str(scenario), "--out", str(out), "--rerun", "off", "--no-plots",
                         "--workers", workers]) == 0
        outputs.append(out)
    for name in ("summary.csv", "runs/index.csv", "runs/morin_run0.csv", "runs/hbz_run1.csv"):
        assert (outputs[0] / name).read_bytes() == (outputs[1] / name).read_bytes(), name


def test_a_runs_seed_depends_only_on_the_root_seed_and_its_index() -> None:
    from tracksim.core.seeding import run_seed, run_seeds

    assert [run_seed(7, i) for i in range(5)] == run_seeds(7, 5) == run_seeds(7, 9)[:5]
    assert run_seeds(7, 5) == [int(c.generate_state(1)[0]) for c in np.random.SeedSequence(7).spawn(5)]


def test_transition_boundary_is_where_the_course_enters_the_region() -> None:
    from tracksim.execution.sweep import region_boundaries_along

    sweep = load_sweep("transitions")  # a shipped sweep by name
    assert sweep.file == Path(__file__).resolve().parents[1] / "scenarios" / "sweeps" / "transitions.toml"
    # a restart may name the file differently: the output directory's identity does not change
    relative = os.path.relpath(sweep.file, Path.cwd())
    assert load_sweep(relative).describe() == sweep.describe()
    for cell in sweep.cells[:: len(sweep.cells) // 4]:
        path = cell.scenario.build_course()
        (boundary,) = region_boundaries_along(path, cell.scenario.terrain)
        x, _, _ = path.pose_at(boundary)
        assert abs(x) < 0.05  # the half plane x >= 0 of transitions-base.toml
        assert boundary == pytest.approx(15.0 if cell.values["description"] == "straight" else 6.0 + 8.0 * math.asin(
            0.75), abs=0.05)


def test_a_sweep_with_metrics_from_navigation_scores_the_errors_of_the_measured_pose(tmp_path: Path) -> None:
    """metrics_from = "navigation": each record's metrics are those of the run recomputed from its measured pose
    (tracksim.core.metrics.as_navigated), as the vehicle's log has them; the truth sweep's differ by the sensor's
    position error."""
    from tracksim.core.metrics import as_navigated, summarize
    from tracksim.execution.runner import run_task, scenario_world

    text = SWEEP.replace('base = "base.toml"', 'base = "base.toml"\nmetrics_from = "navigation"').replace(
        '[set]', '[set]\n"sensors.position_error_sigma_m" = 0.2\n"sensors.position_error_correlation_s" = 20.0')
    navigation = load_sweep(_files(tmp_path, text))
    assert navigation.metrics_from == "navigation" and navigation.describe()["metrics_from"] == "navigation"
    (tmp_path / "t").mkdir()
    truth = load_sweep(_files(tmp_path / "t", text.replace('metrics_from = "navigation"\n', "")))
    nav_records = run_sweep(navigation, tmp_path / "nav", progress=False)
    truth_records = run_sweep(truth, tmp_path / "truth", progress=False)
    task = next(t for t in sweep_tasks(navigation) if (t.cell, t.run.controller, t.seed) == ("c0000", "morin", 1))
    result = run_task(task.run)
    path = scenario_world(task.run.scenario, task.run.root_seed).course
    expected = summarize([as_navigated(result, path)], path, task.run.scenario.metrics)["cross_track_mrms_m"]
    record = next(r for r in nav_records if (r["cell"], r["controller"], r["seed"]) == ("c0000", "morin", 1))
    assert record["cross_track_mrms_m"] == expected
    other = next(r for r in truth_records if (r["cell"], r["controller"], r["seed"]) == ("c0000", "morin", 1))
    assert other["cross_track_mrms_m"] != expected
    with pytest.raises(ScenarioError, match="metrics_from"):
        load_sweep(_files(tmp_path, SWEEP.replace('base = "base.toml"', 'base = "base.toml"\nmetrics_from = "log"')))


def test_the_curve_heading_study_changes_one_source_per_cell_against_the_shipped_scenario() -> None:
    """Each cell of scenarios/sweeps/curve-heading.toml differs from the shipped sand-curved scenario in one source
    alone (its built course, the soil's turning resistance, the drive lag or the navigation errors), and the cell
    "spline" is the shipped scenario in effect; the study is scored on the navigation solution."""
    from tracksim.scenario import SCENARIOS_DIR, load_scenario

    def effect(scenario) -> dict:
        plant = scenario.spec.plant
        lag = plant.drive_time_constant_s or scenario.vehicle_params.drive.time_constant_s
        return {"course": scenario.build_course().points_xy.tobytes(), "soil": scenario.materials["dry-sand"],
                "drive": (plant.model_copy(update={"drive_time_constant_s": None}), lag),
                "sensors": scenario.spec.sensors}

    sweep = load_sweep(SCENARIOS_DIR / "sweeps" / "curve-heading.toml")
    shipped = effect(load_scenario(SCENARIOS_DIR / "sand-curved.toml"))
    assert sweep.metrics_from == "navigation" and len(sweep.cells) == 12
    expected = {"spline": set(), "janosi": {"soil"}, "drive": {"drive"}, "gyro": {"sensors"}, "latency": {"sensors"},
                "arcs": {"course"}, "polyline": {"course"}}
    for cell in sweep.cells:
        mine = effect(cell.scenario)
        changed = {key for key in mine if mine[key] != shipped[key]}
        assert changed == expected[cell.values["description"].split("-")[0]], (cell.values["description"], changed)
