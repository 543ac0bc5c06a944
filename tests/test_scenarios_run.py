"""Every shipped scenario runs (shortened), runs are deterministic, and a failing run stops only itself."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_scenario import KINEMATIC, mutated, write

from tracksim.execution.runner import RunSpec, run_scenario, summary_rows
from tracksim.output.sinks import standard_sinks
from tracksim.scenario import ControllerSpec, load_scenario, shipped_scenarios

#: Simulated seconds per run in the rot test: enough to start, settle and drive a few metres.
ROT_TEST_TIME_S = 3.0


@pytest.mark.parametrize("file", shipped_scenarios(), ids=lambda p: p.stem)
@pytest.mark.slow
def test_every_shipped_scenario_runs_shortened(file: Path, tmp_path: Path) -> None:
    scenario = load_scenario(file)
    results = run_scenario(RunSpec(scenario, tmp_path, outputs=standard_sinks("off", plots=False), runs=1,
                                   max_time_s=ROT_TEST_TIME_S, progress=False))
    assert [r.controller for r in results] == list(scenario.controller_names)
    for result in results:
        assert result.status in ("timeout", "finished"), f"{result.controller}: {result.status} {result.reason}"
        traj = result.trajectory
        assert len(traj) >= int(ROT_TEST_TIME_S * scenario.control.rate_hz) - 1
        assert traj["time_s"][-1] <= ROT_TEST_TIME_S
        for column in ("x_m", "y_m", "yaw_rad", "cross_track_error_m", "cmd_speed_mps"):
            assert np.all(np.isfinite(traj[column])), column
        # the vehicle moved forward along the path
        assert traj["s_m"][-1] > traj["s_m"][0] + 0.5
    assert (tmp_path / "summary.csv").exists() and (tmp_path / "meta.json").exists()
    assert len(list((tmp_path / "runs").glob("*_run0.csv"))) == len(scenario.controllers)


def _noisy_scenario(tmp_path: Path, name: str) -> Any:
    data = mutated(KINEMATIC, "initial", {"offset_m": 0.5, "jitter_position_m": 0.1, "jitter_yaw_rad": 0.05})
    data = mutated(data, "sensors", {"rate_hz": 10.0, "position_noise_m": 0.05, "noise": True})
    return load_scenario(write(tmp_path, data, name))


def test_same_seed_gives_identical_results_and_another_seed_differs(tmp_path: Path) -> None:
    scenario = _noisy_scenario(tmp_path, "noisy.toml")
    summaries = []
    for i, seed in enumerate((5, 5, 6)):
        out = tmp_path / f"out{i}"
        run_scenario(RunSpec(scenario, out, outputs=standard_sinks("off", plots=False), seed=seed, runs=2,
                             max_time_s=4.0, progress=False))
        summaries.append((out / "summary.csv").read_text(encoding="utf-8"))
        meta = json.loads((out / "meta.json").read_text(encoding="utf-8"))
        assert meta["seed"] == seed and len(set(meta["run_seeds"])) == 2
    assert summaries[0] == summaries[1]
    assert summaries[0] != summaries[2]


def test_runs_of_one_seed_differ_but_controllers_share_the_noise(tmp_path: Path) -> None:
    """Run i has its own seed; every controller of run i sees the same start pose (common random numbers)."""
    scenario = _noisy_scenario(tmp_path, "noisy.toml")
    results = run_scenario(RunSpec(scenario, tmp_path / "o", outputs=standard_sinks("off", plots=False), runs=2,
                                   max_time_s=1.0, progress=False))
    start = {(r.controller, r.run_index): r.trajectory["x_m"][0] for r in results}
    assert start[("morin", 0)] == start[("hbz", 0)]
    assert start[("morin", 0)] != start[("morin", 1)]
    assert {r.seed for r in results if r.run_index == 0} == {results[0].seed}


def test_a_failing_run_stops_only_itself(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = load_scenario(write(tmp_path, KINEMATIC))
    original = ControllerSpec.build
    built = {"hbz": 0}

    def flaky(self: ControllerSpec, gauge_m: float) -> Any:
        if self.name == "hbz":
            built["hbz"] += 1
            if built["hbz"] == 1:
                raise RuntimeError("simulated failure\nwith two lines")
        return original(self, gauge_m)

    monkeypatch.setattr(ControllerSpec, "build", flaky)
    results = run_scenario(RunSpec(scenario, tmp_path / "o", outputs=standard_sinks("save", plots=False), runs=2,
                                   progress=False))
    status = {(r.controller, r.run_index): r.status for r in results}
    assert status == {("morin", 0): "finished", ("hbz", 0): "error", ("morin", 1): "finished",
                      ("hbz", 1): "finished"}
    failed = next(r for r in results if r.status == "error")
    assert failed.reason == "RuntimeError: simulated failure with two lines"
    rows = {r["controller"]: r for r in summary_rows(results, scenario.build_course(), scenario.metrics)}
    assert rows["hbz"]["runs"] == 2 and rows["hbz"]["finished"] == 1
    assert math.isfinite(rows["hbz"]["cross_track_mrms_m"])
    assert "error" in rows["hbz"]["status"]
    assert (tmp_path / "o" / "runs" / "hbz_run1.csv").exists()
    index = (tmp_path / "o" / "runs" / "index.csv").read_text(encoding="utf-8")
    assert "simulated failure" in index


def test_a_diverging_run_is_reported_and_the_others_finish(tmp_path: Path) -> None:
    """Morin limited to 0.05 rad/s cannot follow a 3 m circle and loses the path; HBZ still finishes."""
    data = mutated(KINEMATIC, "path", {"shape": "circle", "radius_m": 3.0, "turns": 0.5})
    data = mutated(data, "controllers.morin.max_yaw_rate_radps", 0.05)
    data = mutated(data, "stop", {"timeout_s": 20.0, "max_cross_track_m": 2.0})
    scenario = load_scenario(write(tmp_path, data))
    results = run_scenario(RunSpec(scenario, tmp_path / "o", outputs=standard_sinks("off", plots=False), runs=1,
                                   progress=False))
    status = {r.controller: r.status for r in results}
    assert status == {"morin": "diverged", "hbz": "finished"}
    assert "lost the path" in next(r for r in results if r.controller == "morin").reason
    rows = {r["controller"]: r for r in summary_rows(results, scenario.build_course(), scenario.metrics)}
    assert rows["morin"]["finished"] == 0 and rows["hbz"]["finished"] == 1
    assert (tmp_path / "o" / "runs" / "morin_run0.csv").exists()


def test_ctrl_c_writes_what_finished_and_a_readable_rrd(tmp_path: Path) -> None:
    scenario = load_scenario(write(tmp_path, KINEMATIC))
    out = tmp_path / "o"
    finished: list[Any] = []

    def stop_after_two(result: Any) -> None:
        finished.append(result)
        if len(finished) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_scenario(RunSpec(scenario, out, outputs=standard_sinks("save"), runs=3,
                             progress=False), on_run=stop_after_two)
    summary = (out / "summary.csv").read_text(encoding="utf-8").splitlines()
    assert len(summary) == 1 + 2  # header + morin + hbz of run 0
    meta = json.loads((out / "meta.json").read_text(encoding="utf-8"))
    assert meta["status"] == "interrupted" and len(meta["results"]) == 2
    from rerun.chunk import RrdReader

    entities = {chunk.entity_path for chunk in RrdReader(out / "recording.rrd").stream().to_chunks()}
    assert any("morin" in e for e in entities) and any("hbz" in e for e in entities)


@pytest.mark.parametrize("controller", ["morin", "adrc", "hbz"])
def test_table3_scenario_matches_the_reproduction(tmp_path: Path, controller: str) -> None:
    """scenarios/table3-outward.toml is the same experiment as `tracksim reproduce table3` (default reconstruction)."""
    from tracksim.core.metrics import summarize
    from tracksim.studies import reproduce

    scenario = load_scenario(shipped_scenarios()[0].parent / "table3-outward.toml")
    ours = run_scenario(RunSpec(scenario, tmp_path, outputs=standard_sinks("off", plots=False),
                                controllers=tuple([controller]), runs=1, progress=False))
    rec = reproduce.RECONSTRUCTIONS[reproduce.DEFAULT_RECONSTRUCTION]
    theirs = reproduce.run_cell(controller, "outward", rec, runs=1)
    path = scenario.build_course()
    assert summarize(ours, path) == summarize(theirs, path)


def test_a_failing_plot_or_log_step_costs_no_results(tmp_path: Path, monkeypatch, capsys) -> None:
    """Output steps are best effort: a plotting or Rerun failure is one stderr line, the runs are all written."""
    import tracksim.output.plots
    from tracksim.output.recording import RerunLog

    def broken(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(tracksim.output.plots, "plot_all", broken)
    monkeypatch.setattr(RerunLog, "log_run", broken)
    scenario = load_scenario(shipped_scenarios()[0].parent / "table3-ideal.toml")
    results = run_scenario(RunSpec(scenario, tmp_path, outputs=standard_sinks("save"), runs=2, max_time_s=1.0,
                                   progress=False))
    assert len(results) == 6
    assert len((tmp_path / "summary.csv").read_text(encoding="utf-8").splitlines()) == 1 + 3
    err = capsys.readouterr().err
    assert "plots failed" in err and "rerun: logging" in err and "disk on fire" in err
