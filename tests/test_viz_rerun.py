"""Tests of the Rerun log: write .rrd files from synthetic runs and read them back with rerun.chunk.RrdReader."""

from __future__ import annotations

import logging
import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import SampledPath, mesh_terrain, synthetic_trajectory
from rerun.chunk import RrdReader

from tracksim.core.trajectory import STANDARD_COLUMNS, RunResult, Trajectory
from tracksim.output.recording import GroundHeight, RerunLog, VehicleGeometry, wxyz_to_xyzw, yaw_to_xyzw

NS_PER_S = 1_000_000_000


_Path = SampledPath  # a straight line along x


def synthetic_run(controller: str, run_index: int, n: int = 400, dt_s: float = 0.02, z_m: float = 0.4,
                  status: str = "finished", reason: str = "") -> RunResult:
    """A run with every standard column, a tilted attitude, and controller-specific diagnostics."""
    t = np.arange(n) * dt_s
    yaw = 0.4 * np.sin(0.5 * t) + 0.1 * run_index
    roll = 0.05 * np.sin(t)
    # q = q_yaw * q_roll (w, x, y, z): a genuinely 3D rotation, so a wrong component order shows.
    cy, sy, cr, sr = np.cos(yaw / 2), np.sin(yaw / 2), np.cos(roll / 2), np.sin(roll / 2)
    cols = {c: np.zeros(n) for c in STANDARD_COLUMNS}
    cols.update(
        time_s=t, x_m=1.5 * t, y_m=0.3 * np.sin(t) + run_index, z_m=np.full(n, z_m) + 0.01 * t, yaw_rad=yaw,
        quat_w=cy * cr, quat_x=cy * sr, quat_y=sy * sr, quat_z=sy * cr,
        s_m=1.5 * t, cross_track_error_m=0.3 * np.sin(t) + run_index, heading_error_rad=0.1 * np.cos(t),
        cmd_speed_mps=np.full(n, 1.5), v_x_mps=np.full(n, 1.45),
        icr_fit_y_left_m=np.where(t > 1.0, 1.3, np.nan), icr_fit_y_right_m=np.where(t > 1.0, -1.3, np.nan),
        icr_fit_x_c_m=np.where(t > 1.0, 0.02, np.nan),
        diag_ref_x_m=1.5 * t + 1.0, diag_ref_y_m=np.zeros(n), diag_nominal_speed_mps=np.full(n, 1.5),
    )
    if controller == "hbz":
        cols.update(diag_icr_y_left_m=1.0 + 0.3 * (1 - np.exp(-t)), diag_icr_y_right_m=-1.0 - 0.3 * (1 - np.exp(-t)),
                    diag_icr_x_c_m=np.zeros(n))
    if controller == "adrc":
        for i in (1, 2, 3):
            cols[f"diag_alpha_{i}"] = 0.1 * i * (1 - np.exp(-t))
            cols[f"diag_beta_{i}"] = 0.01 * i * t
    return RunResult(controller, run_index, 100 + run_index, status, reason, Trajectory(cols),
                     float(t[-1]) if status == "finished" else None)


def _grid_terrain(slope_x: float = 0.1, slope_y: float = -0.05, offset_m: float = 0.2):
    return mesh_terrain(np.linspace(-5.0, 20.0, 26), np.linspace(-6.0, 6.0, 13),
                        lambda x, y: offset_m + slope_x * x + slope_y * y, 5.0, ((90, 140, 60), (200, 180, 120)))


def _chunks(rrd: Path, entity: str, *, static: bool | None = None):
    out = [c for c in RrdReader(rrd).stream().to_chunks() if c.entity_path == entity]
    return [c for c in out if static is None or c.is_static == static]


def _column(rrd: Path, entity: str, name: str) -> list:
    values: list = []
    for c in _chunks(rrd, entity, static=False):
        values.extend(c.to_record_batch().column(name).to_pylist())
    return values


def _sim_times_s(rrd: Path, entity: str) -> np.ndarray:
    ns = [c.to_record_batch().column("sim_time").cast("int64").to_numpy() for c in _chunks(rrd, entity, static=False)]
    return np.sort(np.concatenate(ns).astype(np.float64)) / NS_PER_S


@pytest.fixture(scope="module")
def two_by_two(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[RunResult]]:
    out = tmp_path_factory.mktemp("rrd")
    results = [synthetic_run(c, k, n=300 + 50 * k, status="finished" if k == 0 else "diverged",
                             reason="" if k == 0 else "cross-track error 10.2 m > 10 m")
               for c in ("hbz", "adrc") for k in (0, 1)]
    with RerunLog("save", out, recording_name="test-session") as log:
        log.log_scene(_Path(), terrain=_grid_terrain(), vehicle=VehicleGeometry())
        for r in results:
            log.log_run(r)
        log.log_event("all done", "info", 7.0)
    return out / "recording.rrd", results


def test_save_writes_expected_entities_and_metadata(two_by_two: tuple[Path, list[RunResult]]) -> None:
    rrd, results = two_by_two
    reader = RrdReader(rrd)
    assert reader.recordings()[0].application_id == "tracksim"
    assert len(reader.blueprints()) == 2  # the layout for a live viewer, then the one with the runs
    reader.store()  # needs the footer written by close()
    entities = {c.entity_path for c in reader.stream().to_chunks()}
    expected = {"/", "/world/terrain", "/world/path", "/events", "/events/hbz", "/events/adrc"}
    for r in results:
        run = f"{r.controller}/run{r.run_index}"
        expected |= {f"/runs/{run}/vehicle", f"/runs/{run}/vehicle/hull", f"/runs/{run}/vehicle/track_left",
                     f"/runs/{run}/vehicle/track_right", f"/runs/{run}/trail", f"/runs/{run}/reference",
                     f"/runs/{run}/plots/cross_track", f"/runs/{run}/plots/heading_error", f"/runs/{run}/plots/speed",
                     f"/runs/{run}/plots/yaw_rate", f"/runs/{run}/plots/belt_speed"}
        if r.controller == "hbz":  # the EKF's ICRs; ω ≡ 0 here, so no fit from truth for the others
            expected.add(f"/runs/{run}/plots/icr")
    expected |= {"/runs/adrc/run0/plots/alpha_beta", "/runs/adrc/run1/plots/alpha_beta"}
    assert expected <= entities, sorted(expected - entities)
    # hbz has no α/β columns
    assert not any(e.endswith("/plots/alpha_beta") and e.startswith("/runs/hbz") for e in entities)
    names = [v for c in _chunks(rrd, "/__properties") for n in c.to_record_batch().schema.names
             if n == "RecordingInfo:name" for v in c.to_record_batch().column(n).to_pylist()]
    assert names == [["test-session"]]


def test_runs_keep_their_own_time_range_and_values(two_by_two: tuple[Path, list[RunResult]]) -> None:
    rrd, results = two_by_two
    for r in results:
        run = f"{r.controller}/run{r.run_index}"
        t = r.trajectory["time_s"]
        for entity in (f"/runs/{run}/vehicle", f"/runs/{run}/plots/cross_track"):
            times = _sim_times_s(rrd, entity)
            assert len(times) == len(t)
            np.testing.assert_allclose(times, t, atol=1e-9)
        scalars = np.asarray(_column(rrd, f"/runs/{run}/plots/cross_track", "Scalars:scalars"), dtype=float).ravel()
        np.testing.assert_allclose(np.sort(scalars), np.sort(r.trajectory["cross_track_error_m"]), rtol=1e-12)
        trail_times = _sim_times_s(rrd, f"/runs/{run}/trail")
        assert trail_times[0] > t[0] and trail_times[-1] == pytest.approx(t[-1])


def test_vehicle_pose_is_xyzw_and_translation_matches(two_by_two: tuple[Path, list[RunResult]]) -> None:
    rrd, results = two_by_two
    r = results[0]
    entity = f"/runs/{r.controller}/run{r.run_index}/vehicle"
    chunk = _chunks(rrd, entity, static=False)[0].to_record_batch()
    order = np.argsort(chunk.column("sim_time").cast("int64").to_numpy())
    quat = np.asarray([q[0] for q in chunk.column("Transform3D:quaternion").to_pylist()])[order]
    trans = np.asarray([p[0] for p in chunk.column("Transform3D:translation").to_pylist()])[order]
    traj = r.trajectory
    wxyz = np.column_stack([traj["quat_w"], traj["quat_x"], traj["quat_y"], traj["quat_z"]])
    np.testing.assert_allclose(quat, wxyz[:, [1, 2, 3, 0]], atol=1e-6)
    np.testing.assert_allclose(trans, np.column_stack([traj["x_m"], traj["y_m"], traj["z_m"]]), atol=1e-5)


def test_path_and_trail_lie_on_the_terrain(two_by_two: tuple[Path, list[RunResult]]) -> None:
    rrd, _ = two_by_two
    strip = np.asarray(_chunks(rrd, "/world/path")[0].to_record_batch().column("LineStrips3D:strips")
                       .to_pylist()[0][0])
    np.testing.assert_allclose(strip[:, 2], 0.2 + 0.1 * strip[:, 0] - 0.05 * strip[:, 1] + 0.05, atol=1e-5)
    segments = np.asarray([s[0] for s in _column(rrd, "/runs/hbz/run0/trail", "LineStrips3D:strips")])
    pts = segments.reshape(-1, 3)
    np.testing.assert_allclose(pts[:, 2], 0.2 + 0.1 * pts[:, 0] - 0.05 * pts[:, 1] + 0.05, atol=1e-4)
    # consecutive segments join: the trail is continuous
    ends, starts = segments[:-1, 1], segments[1:, 0]
    assert np.isin(np.round(starts, 5), np.round(ends, 5)).all()


def test_events_carry_status_and_reason(two_by_two: tuple[Path, list[RunResult]]) -> None:
    rrd, _ = two_by_two
    texts = [t[0] for t in _column(rrd, "/events/hbz", "TextLog:text")]
    levels = [lv[0] for lv in _column(rrd, "/events/hbz", "TextLog:level")]
    assert any("run1: diverged" in t and "10.2 m" in t for t in texts)
    assert levels.count("ERROR") == 1 and levels.count("INFO") == 3
    assert [t[0] for t in _column(rrd, "/events", "TextLog:text")] == ["all done"]


def test_series_styles_are_static_with_one_colour_per_controller(two_by_two: tuple[Path, list[RunResult]]) -> None:
    rrd, _ = two_by_two
    colors = {}
    for run in ("hbz/run0", "hbz/run1", "adrc/run0"):
        (chunk,) = _chunks(rrd, f"/runs/{run}/plots/cross_track", static=True)
        colors[run] = chunk.to_record_batch().column("SeriesLines:colors").to_pylist()[0][0]
    assert colors["hbz/run0"] == colors["hbz/run1"] != colors["adrc/run0"]


def test_off_mode_writes_nothing(tmp_path: Path) -> None:
    with RerunLog("off", tmp_path) as log:
        assert not log.enabled
        log.log_scene(_Path(), terrain=_grid_terrain())
        log.log_run(synthetic_run("morin", 0, n=50))
        log.log_event("x", "warn", 0.0)
    assert list(tmp_path.iterdir()) == []


def test_close_after_interrupt_leaves_readable_file(tmp_path: Path) -> None:
    log = RerunLog("save", tmp_path)
    with pytest.raises(KeyboardInterrupt):
        try:
            log.log_scene(_Path())
            log.log_run(synthetic_run("morin", 0, n=200))
            raise KeyboardInterrupt
        finally:
            log.close()
    log.close()  # idempotent
    reader = RrdReader(tmp_path / "recording.rrd")
    reader.store()
    assert len(_sim_times_s(tmp_path / "recording.rrd", "/runs/morin/run0/vehicle")) == 200
    with pytest.raises(RuntimeError, match="closed"):
        log.log_event("late", "info", 0.0)


def test_empty_and_planar_runs(tmp_path: Path) -> None:
    empty = RunResult("morin", 3, 0, "error", "controller raised", Trajectory({c: np.zeros(0) for c in
                                                                                STANDARD_COLUMNS}))
    planar = synthetic_run("morin", 0, n=20, z_m=0.0)
    planar.trajectory.columns["z_m"][:] = 0.0
    geometry = VehicleGeometry(track_half_height_m=0.25)
    with RerunLog("save", tmp_path) as log:
        log.log_scene(_Path(), vehicle=geometry)
        log.log_run(empty)
        log.log_run(planar)
    rrd = tmp_path / "recording.rrd"
    assert any("controller raised" in t[0] for t in _column(rrd, "/events/morin", "TextLog:text"))
    trans = np.asarray([p[0] for p in _column(rrd, "/runs/morin/run0/vehicle", "Transform3D:translation")])
    np.testing.assert_allclose(trans[:, 2], 0.25)  # planar plant: tracks stand on z = 0


def test_spawn_without_display_falls_back_to_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                  caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with caplog.at_level(logging.WARNING, logger="tracksim.output.recording"):
        with RerunLog("spawn", tmp_path) as log:
            log.log_event("hello", "info", 1.0)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "\n" not in warnings[0] and "DISPLAY" in warnings[0]
    assert [t[0] for t in _column(tmp_path / "recording.rrd", "/events", "TextLog:text")] == ["hello"]


def test_invalid_arguments() -> None:
    with pytest.raises(ValueError, match="mode"):
        RerunLog("show", None)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="out_dir"):
        RerunLog("save", None)
    with pytest.raises(ValueError, match="gauge_m"):
        VehicleGeometry(gauge_m=0.0)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.skipif(shutil.which("rerun") is None and not (Path(__file__).parents[1] / ".venv/bin/rerun").exists(),
                    reason="rerun CLI not installed")
@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_connect_streams_to_viewer_and_saves(tmp_path: Path) -> None:
    exe = shutil.which("rerun") or str(Path(__file__).parents[1] / ".venv/bin/rerun")
    port = _free_port()
    received = tmp_path / "received.rrd"
    # its own session: the rerun entry point runs the viewer binary as a child, which the group kill below reaches
    server = subprocess.Popen([exe, "--bind", "127.0.0.1", "--port", str(port), "--save", str(received)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={"CI": "true", "PATH": ""},
                              start_new_session=True)
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.1)
        else:
            pytest.fail("rerun receiver did not start")
        with RerunLog("connect", tmp_path / "local", url=f"rerun+http://127.0.0.1:{port}/proxy") as log:
            log.log_run(synthetic_run("adrc", 0, n=30))
        time.sleep(0.5)
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)
    local_times = _sim_times_s(tmp_path / "local" / "recording.rrd", "/runs/adrc/run0/vehicle")
    assert len(local_times) == 30
    remote = {c.entity_path for c in RrdReader(received).stream().to_chunks()}
    assert "/runs/adrc/run0/vehicle" in remote


def test_quaternion_helpers_and_ground_height() -> None:
    np.testing.assert_allclose(wxyz_to_xyzw([1.0, 0.0, 0.0, 0.0]), [0.0, 0.0, 0.0, 1.0])
    q = yaw_to_xyzw([np.pi / 2])[0]
    np.testing.assert_allclose(q, [0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)
    vertices, _, _ = _grid_terrain(0.3, 0.2, -1.0)
    ground = GroundHeight(vertices)
    x, y = np.array([-4.3, 0.17, 12.9]), np.array([5.5, -2.2, 0.01])
    np.testing.assert_allclose(ground(x, y), -1.0 + 0.3 * x + 0.2 * y, atol=1e-5)
    scattered = GroundHeight(vertices[::3])  # not a full grid: nearest vertex
    assert scattered(np.array([vertices[3, 0]]), np.array([vertices[3, 1]]))[0] == pytest.approx(vertices[3, 2])


def test_real_terrain_mesh_and_exact_surface(tmp_path: Path) -> None:
    from tracksim.physics import terrain as tt

    ground = tt.Slope(angle_rad=0.1, start_x_m=0.0).apply(tt.flat(half_size_m=(15.0, 8.0), resolution=(61, 33)))
    with RerunLog("save", tmp_path) as log:
        log.log_scene(_Path(), terrain=ground)
    rrd = tmp_path / "recording.rrd"
    (mesh,) = _chunks(rrd, "/world/terrain", static=True)
    batch = mesh.to_record_batch()
    assert len(batch.column("Mesh3D:vertex_positions").to_pylist()[0]) == 61 * 33
    assert len(batch.column("Mesh3D:vertex_colors").to_pylist()[0]) == 61 * 33
    strip = np.asarray(_chunks(rrd, "/world/path")[0].to_record_batch().column("LineStrips3D:strips")
                       .to_pylist()[0][0])
    np.testing.assert_allclose(strip[:, 2], ground.height_at(strip[:, 0], strip[:, 1]) + 0.05, atol=1e-5)
    assert np.ptp(strip[:, 2]) > 0.5  # the path climbs the ramp


def _blueprint_views(rrd: Path) -> dict[str, tuple[str, str, tuple[str, ...]]]:
    """View entity -> (class, display name, content query) of the file's blueprint stores (the layout sent at the
    start for a live viewer, and the one with the runs sent at the end and made active)."""
    reader = RrdReader(rrd)
    views: dict[str, dict[str, object]] = {}
    for chunk in (c for store in reader.blueprints() for c in reader.stream(store=store).to_chunks()):
        batch = chunk.to_record_batch()
        path = chunk.entity_path.removesuffix("/ViewContents")
        names = batch.schema.names
        if "ViewBlueprint:class_identifier" in names:
            views.setdefault(path, {}).update(
                cls=batch.column("ViewBlueprint:class_identifier").to_pylist()[0][0],
                name=batch.column("ViewBlueprint:display_name").to_pylist()[0][0])
        if "ViewContents:query" in names:
            views.setdefault(path, {})["query"] = tuple(batch.column("ViewContents:query").to_pylist()[0])
    return {p: (v["cls"], v["name"], v.get("query", ())) for p, v in views.items() if "cls" in v}  # type: ignore


def test_every_recording_of_a_process_gets_the_full_blueprint(tmp_path: Path) -> None:
    # The blueprint is converted once per process and replayed: the second file must have it too, complete.
    for k in range(2):
        with RerunLog("save", tmp_path / f"s{k}") as log:
            log.log_event("x", "info", 0.0)
    views = [sorted(_blueprint_views(tmp_path / f"s{k}" / "recording.rrd").values()) for k in range(2)]
    assert views[0] == views[1]
    assert [(c, n) for c, n, _ in views[0]] == [("3D", "3D"), ("TextLog", "events"), ("TimeSeries", "all series")]
    assert len(RrdReader(tmp_path / "s0" / "recording.rrd").blueprints()) == 1  # no runs: no run layout


def test_blueprint_has_a_3d_tab_per_run_and_per_seed(two_by_two: tuple[Path, list[RunResult]]) -> None:
    rrd, results = two_by_two
    views = _blueprint_views(rrd)
    spatial = {name: query for cls, name, query in views.values() if cls == "3D" and name != "3D"}
    assert set(spatial) == {"hbz run0", "hbz run1", "adrc run0", "adrc run1", "run0: all controllers",
                            "run1: all controllers"}
    for r in results:
        root = f"/runs/{r.controller}/run{r.run_index}"
        query = spatial[f"{r.controller} run{r.run_index}"]
        # the scene and this run only, without its time series
        assert "+ /world/**" in query and f"+ {root}/**" in query and f"- {root}/plots/**" in query
        assert [q for q in query if q.startswith("+ /runs/")] == [f"+ {root}/**"]
    assert [q for q in spatial["run1: all controllers"] if q.startswith("+ /runs/")] == [
        "+ /runs/hbz/run1/**", "+ /runs/adrc/run1/**"]
    series = {name: query for cls, name, query in views.values() if cls == "TimeSeries" and name != "all series"}
    assert set(series["cross-track error y_e [m]"]) == {f"+ /runs/{r.controller}/run{r.run_index}/plots/cross_track"
                                                        for r in results}
    assert {"track slip [-]", "EKF pose error", "navigation fix age [s]", "ICR estimate vs fit [m]"} <= set(series)


def test_other_diagnostics_are_named_series_of_one_entity(tmp_path: Path) -> None:
    run = synthetic_run("morin", 0, n=50)
    t = run.trajectory["time_s"]
    run.trajectory.columns.update(diag_lyapunov_value=np.exp(-t), diag_ref_s_m=1.5 * t,
                                  diag_unused=np.full(len(t), np.nan))
    with RerunLog("save", tmp_path) as log:
        log.log_run(run)
    rrd = tmp_path / "recording.rrd"
    (style,) = _chunks(rrd, "/runs/morin/run0/plots/diag", static=True)
    assert style.to_record_batch().column("SeriesLines:names").to_pylist()[0] == [
        "morin run0 lyapunov_value", "morin run0 ref_s_m"]  # all-NaN columns are left out
    (data,) = _chunks(rrd, "/runs/morin/run0/plots/diag", static=False)
    batch = data.to_record_batch()
    order = np.argsort(batch.column("sim_time").cast("int64").to_numpy())
    values = np.asarray(batch.column("Scalars:scalars").to_pylist())[order]
    np.testing.assert_allclose(values, np.column_stack([np.exp(-t), 1.5 * t]), rtol=1e-12)


def test_sim_time_is_rounded_to_the_nanosecond(tmp_path: Path) -> None:
    run = synthetic_run("morin", 0, n=250, dt_s=0.02)  # 205 * 0.02 * 1e9 = 4_099_999_999.99…: truncation loses 1 ns
    with RerunLog("save", tmp_path) as log:
        log.log_run(run)
    chunk = _chunks(tmp_path / "recording.rrd", "/runs/morin/run0/vehicle", static=False)[0]
    ns = np.sort(chunk.to_record_batch().column("sim_time").cast("int64").to_numpy())
    np.testing.assert_array_equal(ns, np.arange(250) * 20_000_000)


def _with_sensor_and_ekf(run: RunResult, dropout: slice = slice(20, 35)) -> RunResult:
    """Fixes at 10 Hz (every 5th row) held in between, none in ``dropout`` (rows), and an EKF pose estimate."""
    traj = run.trajectory.columns
    n = len(traj["time_s"])
    held = np.arange(n) // 5 * 5
    lost = (held >= dropout.start) & (held < dropout.stop)
    held[lost] = dropout.start - 5
    traj["meas_x_m"] = traj["x_m"][held] + 0.01
    traj["meas_y_m"] = traj["y_m"][held] - 0.02
    traj["meas_yaw_rad"] = traj["yaw_rad"][held]
    traj["diag_ekf_x_m"] = traj["x_m"] + 0.03
    traj["diag_ekf_y_m"] = traj["y_m"] - 0.04
    traj["diag_ekf_yaw_rad"] = traj["yaw_rad"] + 0.05
    return run


def test_measurements_arrive_as_points_with_dropouts_as_gaps_and_estimates_as_poses(tmp_path: Path) -> None:
    run = _with_sensor_and_ekf(synthetic_run("hbz", 0, n=100))
    t = run.trajectory["time_s"]
    with RerunLog("save", tmp_path) as log:
        log.log_run(run)
    rrd = tmp_path / "recording.rrd"
    fixes = np.setdiff1d(np.arange(0, 100, 5), np.arange(20, 35, 5))
    np.testing.assert_allclose(_sim_times_s(rrd, "/runs/hbz/run0/measurement"), t[fixes], atol=1e-9)
    points = np.asarray([p[0] for p in _column(rrd, "/runs/hbz/run0/measurement", "Points3D:positions")])
    np.testing.assert_allclose(points[:, :2], np.column_stack([run.trajectory["x_m"][fixes] + 0.01,
                                                                run.trajectory["y_m"][fixes] - 0.02]), atol=1e-5)
    # the age of the held fix grows through the dropout: 0.3 s lost + 0.08 s to the next sample
    age = np.asarray(_column(rrd, "/runs/hbz/run0/plots/fix_age", "Scalars:scalars"), dtype=float).ravel()
    assert age.max() == pytest.approx(t[34] - t[15], abs=1e-9)
    error = np.asarray(_column(rrd, "/runs/hbz/run0/plots/estimate_error", "Scalars:scalars"), dtype=float)
    np.testing.assert_allclose(error, np.tile([0.03, -0.04, 0.05], (100, 1)), atol=1e-9)
    pose = np.asarray([p[0] for p in _column(rrd, "/runs/hbz/run0/estimate", "Transform3D:translation")])
    np.testing.assert_allclose(pose[:, 0], run.trajectory["x_m"] + 0.03, atol=1e-5)


def test_track_slip_is_belt_minus_ground_speed_over_belt_speed() -> None:
    from tracksim.core.analysis import track_slip

    trajectory = synthetic_trajectory(3, v_x_mps=[1.0, 1.0, 0.0], omega_radps=[0.0, 0.5, 0.0],
                                      belt_v_left_mps=[1.25, 1.0, 0.01], belt_v_right_mps=[1.0, 2.0, 0.0])
    left, right = track_slip(trajectory, gauge_m=2.0)
    # row 1: ground under the left track 1 − 0.5 = 0.5 m/s, right 1.5 m/s
    np.testing.assert_allclose(left[:2], [0.2, 0.5])
    np.testing.assert_allclose(right[:2], [0.0, 0.25])
    assert np.isnan(left[2]) and np.isnan(right[2])  # belts (nearly) at rest: undefined


def test_vehicle_is_drawn_from_the_mjcf_geoms(tmp_path: Path) -> None:
    from tracksim.physics.vehicle import THEMIS, visual_geoms

    parts = tuple(visual_geoms(THEMIS))
    with RerunLog("save", tmp_path) as log:
        log.log_scene(_Path(), vehicle=VehicleGeometry(gauge_m=THEMIS.gauge_m, parts=parts))
        log.log_run(synthetic_run("morin", 0, n=20))
    rrd = tmp_path / "recording.rrd"
    (pads,) = _chunks(rrd, "/runs/morin/run0/vehicle/pads", static=True)
    centers = np.asarray(pads.to_record_batch().column("Ellipsoids3D:centers").to_pylist()[0])
    assert len(centers) == 2 * THEMIS.stations_per_track
    assert set(np.round(centers[:, 1], 6)) == {THEMIS.gauge_m / 2, -THEMIS.gauge_m / 2}
    (rollers,) = _chunks(rrd, "/runs/morin/run0/vehicle/rollers", static=True)
    assert len(rollers.to_record_batch().column("Cylinders3D:centers").to_pylist()[0]) == 4
    (belts,) = _chunks(rrd, "/runs/morin/run0/vehicle/belts", static=True)
    loops = [np.asarray(loop) for loop in belts.to_record_batch().column("LineStrips3D:strips").to_pylist()[0]]
    assert len(loops) == 2
    pad_bottom = min(p.pos[2] - p.size[0] for p in parts if p.kind == "sphere")
    roller_front = max(p.pos[0] + p.size[0] for p in parts if p.kind == "cylinder")
    for loop in loops:  # closed, wrapped around the pads' bottoms and the front rollers
        np.testing.assert_allclose(loop[0], loop[-1])
        assert loop[:, 2].min() == pytest.approx(pad_bottom, abs=0.01)
        assert loop[:, 0].max() == pytest.approx(roller_front, abs=0.01)


def test_terrain_update_hook_logs_the_deformed_heights_and_hides_the_shared_terrain(tmp_path: Path) -> None:
    from tracksim.output.recording import TERRAIN_TILE_SIDE
    from tracksim.physics.terrain import flat

    terrain = flat(half_size_m=(34.5, 5.0), resolution=(70, 11), material="dry-sand")   # 1 m cells
    rut = np.zeros_like(terrain.heights_m)
    rut[5, 4:12] = -0.07  # a rut along y = 0, x ∈ [−30.5, −23.5] m: in the first of three tiles along x
    with RerunLog("save", tmp_path) as log:
        log.log_scene(_Path(), terrain=terrain, terrain_stride=1)
        log.log_run(synthetic_run("hbz", 0, n=50))
        run = synthetic_run("adrc", 0, n=50)
        run.terrain_updates.append((0.5, rut))
        log.log_run(run)
        with pytest.raises(ValueError, match="shape"):
            log.log_terrain_update("adrc", 0, 0.6, rut[:, :5])
    rrd = tmp_path / "recording.rrd"
    side = TERRAIN_TILE_SIDE
    tiles = {"0_0": slice(0, side), "0_1": slice(side - 1, 2 * side - 1), "0_2": slice(2 * side - 2, 70)}
    # Only the changed tile is logged again; every tile starts from the undeformed heights at t = 0.
    assert _sim_times_s(rrd, "/runs/adrc/run0/terrain/0_0").tolist() == [0.0, 0.5]
    assert _sim_times_s(rrd, "/runs/adrc/run0/terrain/0_2").tolist() == [0.0]
    first, deformed = (np.asarray(v) for v in _column(rrd, "/runs/adrc/run0/terrain/0_0",
                                                      "Mesh3D:vertex_positions"))
    assert np.all(first[:, 2] == 0.0)
    np.testing.assert_allclose(deformed[:, 2], rut[:, tiles["0_0"]].ravel(), atol=1e-6)  # row-major tile vertices
    # The tiles share their edge columns and together hold every cell's two triangles once.
    triangles = 0
    for name, cols in tiles.items():
        (static,) = _chunks(rrd, f"/runs/adrc/run0/terrain/{name}", static=True)
        (tri,) = static.to_record_batch().column("Mesh3D:triangle_indices").to_pylist()
        (xyz,) = _column(rrd, f"/runs/adrc/run0/terrain/{name}", "Mesh3D:vertex_positions")[:1]
        np.testing.assert_allclose(np.asarray(xyz)[:, 0].reshape(11, -1)[0], terrain.grid_xy()[0][cols])
        triangles += len(tri)
    assert triangles == 2 * 10 * 69
    assert not [c for c in RrdReader(rrd).stream().to_chunks() if c.entity_path.startswith("/runs/hbz/run0/terrain")]
    spatial = {name: query for cls, name, query in _blueprint_views(rrd).values() if cls == "3D"}
    assert "- /world/terrain" in spatial["adrc run0"] and "- /world/terrain" not in spatial["hbz run0"]


def test_contact_forces_are_arrows_per_sample(tmp_path: Path) -> None:
    from tracksim.output.recording import CONTACT_ARROW_M_PER_N

    points = [np.zeros((2, 3)), np.ones((3, 3))]
    forces = [np.tile([0.0, 0.0, 1000.0], (2, 1)), np.tile([100.0, 0.0, 2000.0], (3, 1))]
    with RerunLog("save", tmp_path) as log:
        log.log_contacts("morin", 0, [0.0, 0.1], points, forces)
    vectors = _column(tmp_path / "recording.rrd", "/runs/morin/run0/contacts", "Arrows3D:vectors")
    assert [len(v) for v in vectors] == [2, 3]
    np.testing.assert_allclose(vectors[1][0], np.array([100.0, 0.0, 2000.0]) * CONTACT_ARROW_M_PER_N, rtol=1e-6)


def test_a_scenario_recording_has_truth_measurement_estimate_and_a_tab_per_run(tmp_path: Path) -> None:
    """Acceptance (issue 14): read back a real session and find each run's entities and its 3D tab."""
    from test_scenario import KINEMATIC, mutated, write

    from tracksim.execution.runner import RunSpec, run_scenario
    from tracksim.output.sinks import standard_sinks
    from tracksim.scenario import load_scenario

    data = mutated(KINEMATIC, "controllers", {"morin": {"preset": "paper-sim"}, "adrc": {"preset": "paper-sim"},
                                              "hbz": {"preset": "paper-sim"}})
    data = mutated(data, "sensors", {"rate_hz": 10.0, "dropout_probability": 0.3, "noise": True})
    data = mutated(data, "path", {"shape": "straight", "length_m": 40.0})
    scenario = load_scenario(write(tmp_path, data))
    results = run_scenario(RunSpec(scenario, tmp_path / "out", outputs=standard_sinks("save", plots=False), runs=2,
                                   max_time_s=2.0, progress=False))
    rrd = tmp_path / "out" / "recording.rrd"
    entities = {c.entity_path for c in RrdReader(rrd).stream().to_chunks()}
    spatial = {name: query for cls, name, query in _blueprint_views(rrd).values() if cls == "3D"}
    for r in results:
        root = f"/runs/{r.controller}/run{r.run_index}"
        assert {f"{root}/vehicle", f"{root}/measurement", f"{root}/plots/slip", f"{root}/plots/fix_age"} <= entities
        assert (f"{root}/estimate" in entities) == (r.controller != "morin")  # Morin has no EKF
        assert f"+ {root}/**" in spatial[f"{r.controller} run{r.run_index}"]
        # dropouts: fewer fixes than the 21 samples of 2 s at 10 Hz
        assert 5 < len(_sim_times_s(rrd, f"{root}/measurement")) < 21
    assert {"run0: all controllers", "run1: all controllers"} <= set(spatial)
