"""Tests of the Rerun log: write .rrd files from synthetic runs and read them back with rerun.chunk.RrdReader."""

from __future__ import annotations

import logging
import shutil
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from tracksim.core.trajectory import STANDARD_COLUMNS, RunResult, Trajectory
from tracksim.output.recording import GroundHeight, RerunLog, VehicleGeometry, wxyz_to_xyzw, yaw_to_xyzw

NS_PER_S = 1_000_000_000


class _Path:
    """Minimal path object: straight line along x."""

    def __init__(self, length_m: float = 10.0) -> None:
        self.length_m = length_m
        self.points_xy = np.column_stack([np.linspace(0.0, length_m, 51), np.zeros(51)])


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
    xs, ys = np.linspace(-5.0, 20.0, 26), np.linspace(-6.0, 6.0, 13)
    grid_x, grid_y = np.meshgrid(xs, ys)
    z = offset_m + slope_x * grid_x + slope_y * grid_y
    vertices = np.column_stack([grid_x.ravel(), grid_y.ravel(), z.ravel()]).astype(np.float32)
    idx = np.arange(len(vertices)).reshape(len(ys), len(xs))
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    triangles = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3),
                                np.stack([a, d, c], -1).reshape(-1, 3)]).astype(np.uint32)
    colors = np.where(grid_x.ravel()[:, None] > 5.0, [200, 180, 120], [90, 140, 60]).astype(np.uint8)
    return vertices, triangles, colors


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
    assert len(reader.blueprints()) == 1
    reader.store()  # needs the footer written by close()
    entities = {c.entity_path for c in reader.stream().to_chunks()}
    expected = {"/world", "/world/terrain", "/world/path", "/events", "/events/hbz", "/events/adrc"}
    for r in results:
        run = f"{r.controller}/run{r.run_index}"
        expected |= {f"/world/vehicle/{run}", f"/world/vehicle/{run}/hull", f"/world/vehicle/{run}/track_left",
                     f"/world/vehicle/{run}/track_right", f"/world/trails/{run}", f"/world/reference/{run}",
                     f"/plots/cross_track/{run}", f"/plots/heading_error/{run}", f"/plots/speed/{run}",
                     f"/plots/yaw_rate/{run}", f"/plots/belt_speed/{run}", f"/plots/icr/{run}"}
    expected |= {"/plots/alpha_beta/adrc/run0", "/plots/alpha_beta/adrc/run1"}
    assert expected <= entities, sorted(expected - entities)
    assert not any(e.startswith("/plots/alpha_beta/hbz") for e in entities)  # hbz has no α/β columns
    names = [v for c in _chunks(rrd, "/__properties") for n in c.to_record_batch().schema.names
             if n == "RecordingInfo:name" for v in c.to_record_batch().column(n).to_pylist()]
    assert names == [["test-session"]]


def test_runs_keep_their_own_time_range_and_values(two_by_two: tuple[Path, list[RunResult]]) -> None:
    rrd, results = two_by_two
    for r in results:
        run = f"{r.controller}/run{r.run_index}"
        t = r.trajectory["time_s"]
        for entity in (f"/world/vehicle/{run}", f"/plots/cross_track/{run}"):
            times = _sim_times_s(rrd, entity)
            assert len(times) == len(t)
            np.testing.assert_allclose(times, t, atol=1e-9)
        scalars = np.asarray(_column(rrd, f"/plots/cross_track/{run}", "Scalars:scalars"), dtype=float).ravel()
        np.testing.assert_allclose(np.sort(scalars), np.sort(r.trajectory["cross_track_error_m"]), rtol=1e-12)
        trail_times = _sim_times_s(rrd, f"/world/trails/{run}")
        assert trail_times[0] > t[0] and trail_times[-1] == pytest.approx(t[-1])


def test_vehicle_pose_is_xyzw_and_translation_matches(two_by_two: tuple[Path, list[RunResult]]) -> None:
    rrd, results = two_by_two
    r = results[0]
    entity = f"/world/vehicle/{r.controller}/run{r.run_index}"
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
    segments = np.asarray([s[0] for s in _column(rrd, "/world/trails/hbz/run0", "LineStrips3D:strips")])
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
        (chunk,) = _chunks(rrd, f"/plots/cross_track/{run}", static=True)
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
    assert len(_sim_times_s(tmp_path / "recording.rrd", "/world/vehicle/morin/run0")) == 200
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
    trans = np.asarray([p[0] for p in _column(rrd, "/world/vehicle/morin/run0", "Transform3D:translation")])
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
    server = subprocess.Popen([exe, "--bind", "127.0.0.1", "--port", str(port), "--save", str(received)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={"CI": "true", "PATH": ""})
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
        server.terminate()
        server.wait(timeout=10)
    local_times = _sim_times_s(tmp_path / "local" / "recording.rrd", "/world/vehicle/adrc/run0")
    assert len(local_times) == 30
    remote = {c.entity_path for c in RrdReader(received).stream().to_chunks()}
    assert "/world/vehicle/adrc/run0" in remote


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

    ground = tt.with_slope(tt.flat(half_size_m=(15.0, 8.0), resolution=(61, 33)), 0.1, start_x_m=0.0)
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


def _blueprint_views(rrd: Path) -> set[tuple[str, str, str]]:
    """(class, display name, origin) of every view in the file's blueprint store."""
    reader = RrdReader(rrd)
    (store,) = reader.blueprints()
    views = set()
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:class_identifier" in batch.schema.names:
            views.add((batch.column("ViewBlueprint:class_identifier").to_pylist()[0][0],
                       batch.column("ViewBlueprint:display_name").to_pylist()[0][0],
                       batch.column("ViewBlueprint:space_origin").to_pylist()[0][0]))
    return views


def test_every_recording_of_a_process_gets_the_full_blueprint(tmp_path: Path) -> None:
    # The blueprint is converted once per process and replayed: the second file must have it too, complete.
    for k in range(2):
        with RerunLog("save", tmp_path / f"s{k}") as log:
            log.log_event("x", "info", 0.0)
    views = [_blueprint_views(tmp_path / f"s{k}" / "recording.rrd") for k in range(2)]
    assert views[0] == views[1]
    classes = sorted(c for c, _, _ in views[0])
    assert classes == ["3D", "TextLog"] + ["TimeSeries"] * 8
    assert ("3D", "3D", "/world") in views[0] and ("TextLog", "events", "/events") in views[0]
    assert {o for c, _, o in views[0] if c == "TimeSeries"} >= {"/plots/cross_track", "/plots/belt_speed",
                                                                  "/plots/icr", "/plots/diag"}


def test_other_diagnostics_are_named_series_of_one_entity(tmp_path: Path) -> None:
    run = synthetic_run("morin", 0, n=50)
    t = run.trajectory["time_s"]
    run.trajectory.columns.update(diag_lyapunov_value=np.exp(-t), diag_ref_s_m=1.5 * t,
                                  diag_unused=np.full(len(t), np.nan))
    with RerunLog("save", tmp_path) as log:
        log.log_run(run)
    rrd = tmp_path / "recording.rrd"
    (style,) = _chunks(rrd, "/plots/diag/morin/run0", static=True)
    assert style.to_record_batch().column("SeriesLines:names").to_pylist()[0] == [
        "morin run0 lyapunov_value", "morin run0 ref_s_m"]  # all-NaN columns are left out
    (data,) = _chunks(rrd, "/plots/diag/morin/run0", static=False)
    batch = data.to_record_batch()
    order = np.argsort(batch.column("sim_time").cast("int64").to_numpy())
    values = np.asarray(batch.column("Scalars:scalars").to_pylist())[order]
    np.testing.assert_allclose(values, np.column_stack([np.exp(-t), 1.5 * t]), rtol=1e-12)


def test_sim_time_is_rounded_to_the_nanosecond(tmp_path: Path) -> None:
    run = synthetic_run("morin", 0, n=250, dt_s=0.02)  # 205 * 0.02 * 1e9 = 4_099_999_999.99…: truncation loses 1 ns
    with RerunLog("save", tmp_path) as log:
        log.log_run(run)
    chunk = _chunks(tmp_path / "recording.rrd", "/world/vehicle/morin/run0", static=False)[0]
    ns = np.sort(chunk.to_record_batch().column("sim_time").cast("int64").to_numpy())
    np.testing.assert_array_equal(ns, np.arange(250) * 20_000_000)
