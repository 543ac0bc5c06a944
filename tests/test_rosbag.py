"""rosbag2 out and in: export round trip to the run's summary, hand-made bags of every distro and storage, an
independent MCAP reader, geo-referenced fixes, bad logs (one line, exit 2, nothing written), and compare."""

from __future__ import annotations

import copy
import csv
import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_scenario import assert_one_line_error, run_cli, write

from tracksim.output.files import read_run_csv

# A kinematic run far enough from the origin (the Fig. 9 course starts at x = -40 m) that 10-digit CSV values and
# full-precision ones differ, with 10 Hz fixes and dropouts (gaps on /odometry/filtered).
SCENARIO: dict[str, Any] = {
    "name": "bag-trip", "runs": 2, "seed": 11,
    "plant": {"kind": "kinematic", "y_left_m": 1.0, "y_right_m": -1.0, "x_c_m": 0.0, "gauge_m": 2.0},
    "path": {"shape": "curved"},
    "initial": {"offset_m": 0.5, "jitter_position_m": 0.2, "jitter_yaw_rad": 0.05},
    "controllers": {"morin": {"preset": "paper-real"}, "hbz": {"preset": "paper-real"},
                    "adrc": {"preset": "paper-real"}},
    "sensors": {"rate_hz": 10.0, "dropout_probability": 0.2, "position_noise_m": 0.02},
    "stop": {"timeout_s": 12.0},
    "metrics": {"x_min_m": -35.0},
}
JSON_KEYS = {"cross_track_rms_m", "heading_rms_rad", "max_abs_cross_track_m", "duration_s", "samples",
             "path_length_m", "cross_track_mrms_m", "cross_track_mstd_m", "heading_mrms_rad", "heading_mstd_rad"}


def _run(tmp: Path, capsys: pytest.CaptureFixture[str], data: dict[str, Any], name: str, *extra: str) -> Path:
    file = write(tmp, data, f"{name}.toml")
    out = tmp / name
    code, _, err = run_cli(capsys, ["run", str(file), "--out", str(out), "--rerun", "off", "--no-plots", "--rosbag",
                                    *extra])
    assert code in (0, 1) and "Traceback" not in err, err  # 1: the runs time out on purpose (a short run)
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Run directories: k = 1 and k = 2 of SCENARIO, with bags from `run --rosbag`."""
    tmp = tmp_path_factory.mktemp("bags")
    capsys = _NoCapture()
    one = copy.deepcopy(SCENARIO) | {"runs": 1}
    return {"k1": _run(tmp, capsys, one, "k1"), "k2": _run(tmp, capsys, SCENARIO, "k2"), "tmp": tmp}


class _NoCapture:
    """capsys for a module fixture (pytest's is function-scoped): the CLI's output is not checked there."""

    def readouterr(self) -> Any:
        class Captured:
            out = err = ""
        return Captured()


def _summary(run_dir: Path) -> dict[str, dict[str, str]]:
    with (run_dir / "summary.csv").open(encoding="utf-8") as f:
        return {row["controller"]: row for row in csv.DictReader(f)}


# ------------------------------------------------------------------------------------------ round trip (item 4)


def test_exported_run_read_back_gives_its_summary_metrics(runs: dict[str, Path], tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    run_dir = runs["k1"]
    summary = _summary(run_dir)
    for controller in ("morin", "hbz"):
        target = tmp_path / f"{controller}.json"
        code, out, err = run_cli(capsys, ["metrics", str(run_dir / "rosbag" / f"{controller}_run0"), "--pose-topic",
                                          "/ground_truth/odom", "--path", str(run_dir / "scenario.toml"), "--json",
                                          str(target)])
        assert code == 0, err
        metrics = json.loads(target.read_text())
        assert set(metrics) == JSON_KEYS
        for key in ("cross_track_mrms_m", "heading_mrms_rad", "max_abs_cross_track_m"):
            assert metrics[key] == pytest.approx(float(summary[controller][key]), abs=1e-9), key
        assert metrics["cross_track_mstd_m"] == 0.0  # one run
        data = read_run_csv(run_dir / "runs" / f"{controller}_run0.csv")
        inside = data["s_m"] >= 0  # the window x >= -35 m: the course starts at x = -40 m, heading +x
        rows = np.flatnonzero(inside)
        assert metrics["samples"] <= len(data["time_s"]) and metrics["samples"] > 0.5 * len(rows)
        assert metrics["cross_track_rms_m"] >= metrics["cross_track_mrms_m"]  # RMS ≥ mean |e| (Jensen)


def test_k_bags_give_the_summary_of_k_runs(runs: dict[str, Path]) -> None:
    from tracksim.output.bag_log import read_log
    from tracksim.scenario import load_scenario
    from tracksim.studies.compare import metrics_of

    run_dir = runs["k2"]
    scenario = load_scenario(run_dir / "scenario.toml")
    course = scenario.build_course()
    summary = _summary(run_dir)
    for controller in ("morin", "hbz"):
        logs = [read_log(run_dir / "rosbag" / f"{controller}_run{i}", "/ground_truth/odom", course=course)
                for i in (0, 1)]
        metrics = metrics_of([log.trajectory for log in logs], course, scenario.metrics)
        for metric, key in (("y_e_mrms_m", "cross_track_mrms_m"), ("y_e_mstd_m", "cross_track_mstd_m"),
                            ("theta_e_mrms_rad", "heading_mrms_rad"), ("theta_e_mstd_rad", "heading_mstd_rad")):
            assert metrics[metric] == pytest.approx(float(summary[controller][key]), abs=1e-9), (controller, key)
        assert metrics["y_e_mstd_m"] > 1e-4  # two different runs: a nonzero spread


def test_logged_path_gives_the_scenario_paths_metrics_closely(runs: dict[str, Path], tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    """/plan holds the course's samples: read as a polyline, its length and the metrics stay close to the course's
    (not equal: the polyline's arc length is the chord length of the samples)."""
    bag = runs["k1"] / "rosbag" / "morin_run0"
    results = {}
    for name, source in (("plan", ["--path-topic", "/plan"]), ("file", ["--path", str(runs["k1"] / "scenario.toml")])):
        target = tmp_path / f"{name}.json"
        code, _, err = run_cli(capsys, ["metrics", str(bag), "--pose-topic", "/ground_truth/odom", *source,
                                        "--window", "x_min_m=-35", "--json", str(target)])
        assert code == 0, err
        results[name] = json.loads(target.read_text())
    assert results["plan"]["path_length_m"] == pytest.approx(results["file"]["path_length_m"], rel=1e-4)
    assert results["plan"]["max_abs_cross_track_m"] == pytest.approx(results["file"]["max_abs_cross_track_m"],
                                                                     abs=1e-4)
    assert results["plan"]["cross_track_mrms_m"] == pytest.approx(results["file"]["cross_track_mrms_m"], rel=1e-2)


# --------------------------------------------------------------------------------- hand-made bags (item 4)


def _header(store: Any, t_s: float, frame: str) -> Any:
    ns = int(round(t_s * 1e9))
    return store.types["std_msgs/msg/Header"](stamp=store.types["builtin_interfaces/msg/Time"](
        sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=frame)


def _pose(store: Any, x: float, y: float, yaw: float) -> Any:
    t = store.types
    return t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                       orientation=t["geometry_msgs/msg/Quaternion"](
                                           x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))


def _pose_message(store: Any, msgtype: str, t_s: float, frame: str, x: float, y: float, yaw: float) -> Any:
    t = store.types
    pose = _pose(store, x, y, yaw)
    if msgtype == "geometry_msgs/msg/PoseStamped":
        return t[msgtype](header=_header(store, t_s, frame), pose=pose)
    with_cov = t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36))
    if msgtype == "geometry_msgs/msg/PoseWithCovarianceStamped":
        return t[msgtype](header=_header(store, t_s, frame), pose=with_cov)
    twist = t["geometry_msgs/msg/TwistWithCovariance"](twist=t["geometry_msgs/msg/Twist"](
        linear=t["geometry_msgs/msg/Vector3"](x=1.0, y=0.0, z=0.0),
        angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)), covariance=np.zeros(36))
    return t[msgtype](header=_header(store, t_s, frame), child_frame_id="base_link", pose=with_cov, twist=twist)


def _path_message(store: Any, points: list[tuple[float, float]], frame: str) -> Any:
    t = store.types
    poses = [t["geometry_msgs/msg/PoseStamped"](header=_header(store, 0.0, frame), pose=_pose(store, x, y, 0.0))
             for x, y in points]
    return t["nav_msgs/msg/Path"](header=_header(store, 0.0, frame), poses=poses)


def make_bag(path: Path, *, distro: str = "jazzy", storage: str = "mcap", pose_type: str = "nav_msgs/msg/Odometry",
             times: Any = None, poses: Any = None, pose_frame: str = "odom", path_points: Any = None,
             path_frame: str = "odom", replans: int = 0, empty_topic: bool = False) -> Path:
    """A bag written with rosbags directly (not tracksim's writer): /odom poses and a /plan path."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore({"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY,
                           "kilted": Stores.ROS2_KILTED}[distro])
    times = np.arange(0.0, 20.0, 0.02) if times is None else np.asarray(times)
    if poses is None:  # 0.5 m left of the x axis, heading 0.1 rad: y_e = 0.5, θ_e = 0.1 throughout
        poses = [(float(t), 0.5, 0.1) for t in times]
    path_points = [(-1.0, 0.0), (10.0, 0.0), (30.0, 0.0)] if path_points is None else path_points
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=8, storage_plugin=plugin) as writer:
        plan = writer.add_connection("/plan", "nav_msgs/msg/Path", typestore=store)
        writer.write(plan, 0, store.serialize_cdr(_path_message(store, path_points, path_frame), "nav_msgs/msg/Path"))
        for i in range(replans):
            moved = [(x, y + 1.0 + i) for x, y in path_points]
            writer.write(plan, 1000 + i, store.serialize_cdr(_path_message(store, moved, path_frame),
                                                             "nav_msgs/msg/Path"))
        odom = writer.add_connection("/odom", pose_type, typestore=store)
        # logged in the order written (a recorder's receive time), whatever the header stamps say
        log_times = np.maximum.accumulate(times) if len(times) else times
        for t, log_t, (x, y, yaw) in zip(times, log_times, poses, strict=True):
            message = _pose_message(store, pose_type, float(t), pose_frame, x, y, yaw)
            writer.write(odom, int(round(float(log_t) * 1e9)), store.serialize_cdr(message, pose_type))
        cmd = writer.add_connection("/cmd_vel", "geometry_msgs/msg/TwistStamped", typestore=store)
        if not empty_topic:
            twist = store.types["geometry_msgs/msg/TwistStamped"](header=_header(store, 0.0, "base_link"),
                                                                   twist=store.types["geometry_msgs/msg/Twist"](
                linear=store.types["geometry_msgs/msg/Vector3"](x=1.0, y=0.0, z=0.0),
                angular=store.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)))
            writer.write(cmd, 0, store.serialize_cdr(twist, "geometry_msgs/msg/TwistStamped"))
        del cmd
    return path


@pytest.mark.parametrize("distro", ["humble", "jazzy", "kilted"])
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
@pytest.mark.parametrize("pose_type", ["nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped",
                                       "geometry_msgs/msg/PoseWithCovarianceStamped"])
def test_hand_made_bag_gives_the_closed_form_metrics(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                     distro: str, storage: str, pose_type: str) -> None:
    bag = make_bag(tmp_path / "bag", distro=distro, storage=storage, pose_type=pose_type, replans=1)
    target = tmp_path / "m.json"
    code, out, err = run_cli(capsys, ["metrics", str(bag), "--pose-topic", "/odom", "--path-topic", "/plan",
                                      "--distro", distro, "--json", str(target)])
    assert code == 0, err
    assert "replanned" in err and "the metrics use the first" in err  # the second /plan message moved the path
    m = json.loads(target.read_text())
    assert m["cross_track_rms_m"] == pytest.approx(0.5, abs=1e-12)  # y_e = +0.5 (left: positive)
    assert m["heading_rms_rad"] == pytest.approx(0.1, abs=1e-12)
    assert m["max_abs_cross_track_m"] == pytest.approx(0.5, abs=1e-12)
    assert m["cross_track_mrms_m"] == pytest.approx(0.5, abs=1e-12) and m["cross_track_mstd_m"] == 0.0
    assert m["samples"] == 1000 and m["duration_s"] == pytest.approx(19.98, abs=1e-9)
    assert m["path_length_m"] == pytest.approx(31.0, abs=1e-9)


def test_errors_have_the_conventions_signs(tmp_path: Path) -> None:
    """Right of the path and turned clockwise: y_e < 0 and θ_e < 0 (tracksim_controllers.conventions)."""
    from tracksim.output.bag_log import read_log

    times = np.arange(0.0, 5.0, 0.1)
    bag = make_bag(tmp_path / "bag", times=times, poses=[(float(t), -0.3, -0.2) for t in times])
    log = read_log(bag, "/odom", path_topic="/plan")
    assert np.allclose(log.trajectory["cross_track_error_m"], -0.3)
    assert np.allclose(log.trajectory["heading_error_rad"], -0.2)
    assert np.allclose(log.trajectory["s_m"], times + 1.0)  # the path starts at x = -1 m


# ------------------------------------------------------------------------------- independent reader (item 4)


def _decoded(mcap_file: Path, topic: str) -> list[tuple[Any, Any]]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(message, decoded) for _, _, message, decoded in reader.iter_decoded_messages(topics=[topic])]


def test_independent_reader_decodes_the_run_csv_poses(runs: dict[str, Path], tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    run_dir = runs["k2"]
    code, out, err = run_cli(capsys, ["export", "rosbag", str(run_dir), "--out", str(tmp_path / "bags")])
    assert code == 0, err
    data = read_run_csv(run_dir / "runs" / "hbz_run1.csv")
    mcap_file = tmp_path / "bags" / "hbz_run1" / "hbz_run1.mcap"
    odom = _decoded(mcap_file, "/ground_truth/odom")
    assert len(odom) == len(data["time_s"])
    got = np.array([(m.log_time * 1e-9, d.pose.pose.position.x, d.pose.pose.position.y, d.pose.pose.position.z,
                     d.pose.pose.orientation.w, d.pose.pose.orientation.z, d.twist.twist.angular.z,
                     d.header.stamp.sec + d.header.stamp.nanosec * 1e-9) for m, d in odom])
    expected = np.column_stack([data[c] for c in ("time_s", "x_m", "y_m", "z_m", "quat_w", "quat_z",
                                                  "omega_radps", "time_s")])
    np.testing.assert_allclose(got[:, 1:7], expected[:, 1:7], rtol=0, atol=0)  # the CSV's float64 values exactly
    np.testing.assert_allclose(got[:, [0, 7]], expected[:, [0, 7]], rtol=0, atol=1e-9)  # simulated time, ns
    assert {d.header.frame_id for _, d in odom} == {"odom"} and {d.child_frame_id for _, d in odom} == {"base_link"}
    # the navigation solution: one message per new fix, gaps where fixes were lost (10 Hz, 20 % dropouts)
    nav = _decoded(mcap_file, "/odometry/filtered")
    fixes = 1 + np.count_nonzero(np.diff(data["meas_x_m"]) != 0)
    assert len(nav) == fixes and 0.5 * 10 * data["time_s"][-1] < fixes < 0.95 * 10 * data["time_s"][-1]
    np.testing.assert_array_equal(sorted({d.pose.pose.position.x for _, d in nav}), sorted(set(data["meas_x_m"])))
    # the tracking error: base_link in the closest point's frame; y = y_e
    errors = _decoded(mcap_file, "/tracking_error")
    np.testing.assert_array_equal([d.pose.position.y for _, d in errors], data["cross_track_error_m"])
    yaw = [2 * math.atan2(d.pose.orientation.z, d.pose.orientation.w) for _, d in errors]
    np.testing.assert_allclose(yaw, data["heading_error_rad"], atol=1e-12)
    # the ICR estimates of HBZ's EKF as points in base_link
    icr = _decoded(mcap_file, "/estimator/icr_left")
    finite = np.isfinite(data["diag_icr_y_left_m"])
    np.testing.assert_array_equal([d.point.y for _, d in icr], data["diag_icr_y_left_m"][finite])
    # /plan is latched (transient local) and once
    meta = (tmp_path / "bags" / "hbz_run1" / "metadata.yaml").read_text()
    plan_block = meta[meta.index("name: /plan"):][:600]
    assert "durability: 1" in plan_block  # rmw: TRANSIENT_LOCAL
    assert len(_decoded(mcap_file, "/plan")) == 1
    assert "generator: tracksim" in meta and "controller: hbz" in meta


def test_navsatfix_only_for_a_georeferenced_site(runs: dict[str, Path], tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    run_dir = tmp_path / "run"
    shutil.copytree(runs["k1"], run_dir, ignore=shutil.ignore_patterns("rosbag"))
    assert "/gnss/fix" not in (runs["k1"] / "rosbag" / "morin_run0" / "metadata.yaml").read_text()
    meta = json.loads((run_dir / "meta.json").read_text())
    lat0, lon0 = 59.9, 10.7
    meta["site"] = {"origin_lat_deg": lat0, "origin_lon_deg": lon0, "crs": "local"}
    (run_dir / "meta.json").write_text(json.dumps(meta))
    code, _, err = run_cli(capsys, ["export", "rosbag", str(run_dir)])
    assert code == 0, err
    data = read_run_csv(run_dir / "runs" / "morin_run0.csv")
    fixes = _decoded(run_dir / "rosbag" / "morin_run0" / "morin_run0.mcap", "/gnss/fix")
    assert len(fixes) == 1 + np.count_nonzero(np.diff(data["meas_x_m"]) != 0)
    # WGS84 radii of curvature at the origin: metres per radian north (M) and east (N cos φ)
    a, e2 = 6378137.0, 6.69437999014e-3
    phi = math.radians(lat0)
    m_radius = a * (1 - e2) / (1 - e2 * math.sin(phi) ** 2) ** 1.5
    n_radius = a / math.sqrt(1 - e2 * math.sin(phi) ** 2)
    x_meas = sorted(set(data["meas_x_m"].tolist()), key=data["meas_x_m"].tolist().index)
    first = fixes[0][1]
    east = math.radians(first.longitude - lon0) * n_radius * math.cos(phi)
    north = math.radians(first.latitude - lat0) * m_radius
    # over 40 m the tangent plane and the first-order radii agree to well below a millimetre
    assert east == pytest.approx(x_meas[0], abs=1e-3) and north == pytest.approx(data["meas_y_m"][0], abs=1e-3)


def test_remap_renames_topics_and_frames(runs: dict[str, Path], tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, ["export", "rosbag", str(runs["k1"]), "--out", str(tmp_path / "b"), "--remap",
                                    "/cmd_vel:=/cmd_vel_nav", "odom:=world", "--storage", "sqlite3"])
    assert code == 0, err
    meta = (tmp_path / "b" / "morin_run0" / "metadata.yaml").read_text()
    assert "name: /cmd_vel_nav" in meta and "name: /cmd_vel\n" not in meta and "sqlite3" in meta
    from tracksim.output.bag_log import Bag, read_poses

    with Bag(tmp_path / "b" / "morin_run0") as bag:
        assert read_poses(bag, "/ground_truth/odom").frame_id == "world"
    code, _, err = run_cli(capsys, ["export", "rosbag", str(runs["k1"]), "--out", str(tmp_path / "c"), "--remap",
                                    "/nope:=/x"])
    assert code == 2
    assert_one_line_error(err, "'/nope' is not a topic or frame")
    assert not (tmp_path / "c").exists()


# ------------------------------------------------------------------------------------------ bad logs (item 5)


def _truncated(tmp: Path, runs: dict[str, Path]) -> Path:
    bag = tmp / "bag"
    shutil.copytree(runs["k1"] / "rosbag" / "morin_run0", bag)
    mcap_file = bag / "morin_run0.mcap"
    mcap_file.write_bytes(mcap_file.read_bytes()[: mcap_file.stat().st_size // 2])
    return bag


def _corrupt(tmp: Path, runs: dict[str, Path]) -> Path:
    bag = tmp / "bag"
    shutil.copytree(runs["k1"] / "rosbag" / "morin_run0", bag)
    mcap_file = bag / "morin_run0.mcap"
    raw = bytearray(mcap_file.read_bytes())
    raw[len(raw) // 3: len(raw) // 3 + 4096] = b"\xff" * 4096
    mcap_file.write_bytes(bytes(raw))
    return bag


def _not_a_bag(tmp: Path, runs: dict[str, Path]) -> Path:
    (tmp / "notes").mkdir()
    (tmp / "notes" / "readme.txt").write_text("hello")
    return tmp / "notes"


def _text_file(tmp: Path, runs: dict[str, Path]) -> Path:
    (tmp / "log.mcap").write_text("not an mcap file at all")
    return tmp / "log.mcap"


BAD = {
    "not a bag": (_not_a_bag, ["--path-topic", "/plan"], "/odom", ["not a rosbag2 directory (no metadata.yaml)"]),
    "not an mcap": (_text_file, ["--path-topic", "/plan"], "/odom", ["not a readable bag"]),
    "missing topic": (lambda tmp, r: make_bag(tmp / "b"), ["--path-topic", "/plan"], "/gps/odom",
                      ["no topic /gps/odom", "it has /cmd_vel (geometry_msgs/msg/TwistStamped)",
                       "/odom (nav_msgs/msg/Odometry)", "/plan (nav_msgs/msg/Path)"]),
    "wrong pose type": (lambda tmp, r: make_bag(tmp / "b"), ["--path-topic", "/plan"], "/cmd_vel",
                        ["topic /cmd_vel is geometry_msgs/msg/TwistStamped, expected nav_msgs/msg/Odometry or"]),
    "wrong path type": (lambda tmp, r: make_bag(tmp / "b"), ["--path-topic", "/odom"], "/odom",
                        ["topic /odom is nav_msgs/msg/Odometry, expected nav_msgs/msg/Path"]),
    "empty topic": (lambda tmp, r: make_bag(tmp / "b", empty_topic=True), ["--path-topic", "/plan"], "/cmd_vel",
                    ["expected nav_msgs/msg/Odometry"]),
    "empty pose topic": (lambda tmp, r: make_bag(tmp / "b", times=[], poses=[]), ["--path-topic", "/plan"], "/odom",
                         ["topic /odom has no messages"]),
    "truncated mcap": (_truncated, ["--path-topic", "/plan"], "/ground_truth/odom", ["truncated or corrupt"]),
    "corrupt mcap": (_corrupt, ["--path-topic", "/plan"], "/ground_truth/odom", ["corrupt"]),
    "time goes back": (lambda tmp, r: make_bag(tmp / "b", times=[0.0, 0.1, 0.2, 0.15, 0.3],
                                               poses=[(x, 0.0, 0.0) for x in (0, 1, 2, 3, 4)]),
                       ["--path-topic", "/plan"], "/odom", ["timestamps go back at message 3", "0.150000000 s"]),
    "time jump": (lambda tmp, r: make_bag(tmp / "b", times=[0.0, 0.1, 0.2, 500.2, 500.3],
                                          poses=[(x, 0.0, 0.0) for x in (0, 1, 2, 3, 4)]),
                  ["--path-topic", "/plan"], "/odom", ["time jumps by 500.000 s at message 3"]),
    "frames differ": (lambda tmp, r: make_bag(tmp / "b", path_frame="map"), ["--path-topic", "/plan"], "/odom",
                      ["in frame 'odom' but the path (/plan) is in frame 'map'"]),
    "one-point path": (lambda tmp, r: make_bag(tmp / "b", path_points=[(3.0, 1.0)] * 4), ["--path-topic", "/plan"],
                       "/odom", ["/plan: no path with at least two distinct points", "has is 1"]),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_log_is_one_line_exit_2_and_writes_nothing(case: str, runs: dict[str, Path], tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    make, source, pose_topic, fragments = BAD[case]
    bag = make(tmp_path, runs)
    target = tmp_path / "metrics.json"
    code, out, err = run_cli(capsys, ["metrics", str(bag), "--pose-topic", pose_topic, *source, "--json",
                                      str(target)])
    assert code == 2, (out, err)
    line = assert_one_line_error(err, str(bag), *fragments)
    assert len(line) < 400
    assert not target.exists() and not list(tmp_path.glob(".metrics.json*"))


def test_export_of_a_directory_that_is_no_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, ["export", "rosbag", str(tmp_path)])
    assert code == 2
    assert_one_line_error(err, "not a run directory (no meta.json)")
    assert not (tmp_path / "rosbag").exists()


def test_interrupted_export_leaves_no_bag(runs: dict[str, Path], tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    from tracksim.execution.bags import export_run_dir
    from tracksim.output import rosbag

    original = rosbag._write_rows

    def interrupted(*args: Any) -> None:
        original(*args)
        raise KeyboardInterrupt

    monkeypatch.setattr(rosbag, "_write_rows", interrupted)
    with pytest.raises(KeyboardInterrupt):
        export_run_dir(runs["k1"], out_dir=tmp_path / "bags")
    assert not (tmp_path / "bags").exists() or not any((tmp_path / "bags").iterdir())


# ------------------------------------------------------------------------------------------------- compare


def test_compare_places_the_scenarios_own_runs_on_their_replication(tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """Trials that *are* replication 0 (its seed, k runs, exported, read from /odometry/filtered) have exactly the
    metrics the compare computes for replication 0: sim and log go through the same code."""
    from tracksim.studies.compare import COMPARE_COLUMNS, replication_seed

    data = copy.deepcopy(SCENARIO)
    data["controllers"] = {"morin": {"preset": "paper-real"}}
    data["stop"] = {"timeout_s": 8.0}
    file = write(tmp_path, data, "s.toml")
    seed = replication_seed(0, 0, 0)
    run_dir = _run(tmp_path, capsys, data, "trials", "--seed", str(seed))
    bags = [str(run_dir / "rosbag" / f"morin_run{i}") for i in (0, 1)]
    code, out, err = run_cli(capsys, ["compare", str(file), *bags, "--pose-topic", "/odometry/filtered",
                                      "--replications", "3", "--out", str(tmp_path / "cmp"), "--jobs", "1"])
    assert code in (0, 1) and "Traceback" not in err, err
    with open(tmp_path / "cmp" / "replications.csv", encoding="utf-8") as f:
        replications = list(csv.DictReader(f))
    with open(tmp_path / "cmp" / "compare.csv", encoding="utf-8") as f:
        cells = list(csv.DictReader(f))
    assert list(cells[0]) == list(COMPARE_COLUMNS) and len(cells) == 4 and len(replications) == 3
    first = next(r for r in replications if r["replication"] == "0")
    assert int(first["seed"]) == seed
    for cell in cells:
        assert float(cell["trials"]) == pytest.approx(float(first[cell["metric"]]), abs=1e-9), cell["metric"]
        values = sorted(float(r[cell["metric"]]) for r in replications)
        below = sum(v < float(cell["trials"]) - 1e-9 for v in values)
        # equal to replication 0 up to rounding (yaw through a quaternion): below it, a tie, or above it
        assert 3 * float(cell["pit"]) - below in (0.0, 0.5, 1.0)
    assert (tmp_path / "cmp" / "compare.png").stat().st_size > 0
    assert code == (0 if all(c["inside"] == "True" for c in cells) else 1)


@pytest.mark.parametrize("distro", ["humble", "jazzy", "kilted"])
def test_packed_messages_are_the_type_stores_cdr(runs: dict[str, Path], tmp_path: Path, distro: str) -> None:
    """The exporter packs the per-step messages itself: the first messages of every topic decode with rosbags'
    type store of the distro and re-encode to the same bytes (the layouts are those of the message definitions)."""
    from itertools import islice

    from rosbags.highlevel import AnyReader

    from tracksim.output.rosbag import BagSource, typestore, write_bag
    from tracksim.scenario import load_scenario

    course = load_scenario(runs["k2"] / "scenario.toml").build_course()
    sensors = json.loads((runs["k2"] / "meta.json").read_text())["sensors"]
    store = typestore(distro)
    topics = set()
    for controller in ("adrc", "hbz"):
        source = BagSource(columns=read_run_csv(runs["k2"] / "runs" / f"{controller}_run1.csv"), course=course,
                           sensors=sensors, site={"origin_lat_deg": -33.9, "origin_lon_deg": 18.4})
        bag = write_bag(tmp_path / controller, source, distro=distro)
        with AnyReader([bag], default_typestore=store) as reader:
            for connection in reader.connections:
                topics.add(connection.topic)
                for _, _, raw in islice(reader.messages(connections=[connection]), 30):
                    message = store.deserialize_cdr(raw, connection.msgtype)
                    assert bytes(store.serialize_cdr(message, connection.msgtype)) == bytes(raw), connection.topic
    assert {"/tf", "/ground_truth/odom", "/odometry/filtered", "/gnss/fix", "/imu/data", "/cmd_vel",
            "/tracks/command", "/tracks/speed", "/plan", "/tracking_error", "/estimator/icr_left",
            "/estimator/icr_right", "/estimator/pose", "/estimator/alpha", "/estimator/beta"} <= topics


def test_bag_info_lists_what_metadata_yaml_holds(runs: dict[str, Path]) -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("bag_info", Path(__file__).resolve().parents[1] / "tools" /
                                                  "bag_info.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    bag = runs["k1"] / "rosbag" / "adrc_run0"
    text = module.info(bag)
    data = read_run_csv(runs["k1"] / "runs" / "adrc_run0.csv")
    duration_ns = round(data["time_s"][-1] * 1e9)
    assert f"Duration:          {duration_ns // 10**9}.{duration_ns % 10**9:09d}s" in text
    assert f"Topic: /ground_truth/odom | Type: nav_msgs/msg/Odometry | Count: {len(data['time_s'])} |" in text
    assert "Topic: /estimator/alpha | Type: geometry_msgs/msg/Vector3Stamped" in text
    assert "Storage id:        mcap" in text


def test_a_window_the_log_never_reaches_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = make_bag(tmp_path / "b")
    (tmp_path / "line.csv").write_text("x_m,y_m\n-1,0\n10,0\n30,0\n")
    target = tmp_path / "m.json"
    code, _, err = run_cli(capsys, ["metrics", str(bag), "--pose-topic", "/odom", "--path", str(tmp_path / "line.csv"),
                                    "--window", "x_min_m=50", "--json", str(target)])
    assert code == 2 and not target.exists()
    assert_one_line_error(err, "no pose of /odom lies in the metric window")
    code, _, err = run_cli(capsys, ["metrics", str(bag), "--pose-topic", "/odom", "--path", str(tmp_path / "line.csv"),
                                    "--window", "x_min_m=5", "--json", str(target)])
    assert code == 0, err
    metrics = json.loads(target.read_text())
    # the poses run along x from 0 to 19.98 m at 0.02 m per sample: x >= 5 m leaves the samples from x = 5 m on
    assert metrics["samples"] == pytest.approx(1000 - 250, abs=3) and metrics["cross_track_rms_m"] == pytest.approx(0.5)


def test_compare_path_and_starts_from_the_bags(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from tracksim.scenario import load_scenario, with_overrides
    from tracksim.studies.compare import start_overrides

    data = copy.deepcopy(SCENARIO)
    data["controllers"] = {"morin": {"preset": "paper-real"}}
    data["metrics"] = {}
    file = write(tmp_path, data, "s.toml")
    bags = [str(make_bag(tmp_path / f"b{i}", times=np.arange(0.0, 6.0, 0.1),
                         poses=[(float(t), 0.5 - 0.1 * i, 0.1) for t in np.arange(0.0, 6.0, 0.1)]))
            for i in range(2)]
    code, out, err = run_cli(capsys, ["compare", str(file), *bags, "--pose-topic", "/odom", "--path-topic", "/plan",
                                      "--path-from-bag", "--replications", "2", "--max-time", "3", "--jobs", "1",
                                      "--out", str(tmp_path / "cmp")])
    assert code in (0, 1) and "Traceback" not in err, err
    document = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    # the trials against the bags' straight path: y_e = 0.5 and 0.4 throughout -> mRMS = sqrt((0.5² + 0.4²)/2),
    # mSTD = 0.05 (eq. 72)
    assert document["trials"]["morin"]["y_e_mrms_m"] == pytest.approx(math.sqrt(0.205), abs=1e-9)
    assert document["trials"]["morin"]["y_e_mstd_m"] == pytest.approx(0.05, abs=1e-9)
    scenario = with_overrides(load_scenario(file), start_overrides((0.0, 0.4, 0.1)))
    assert np.allclose(scenario.initial_pose(scenario.build_course(), np.random.default_rng(0)), (0.0, 0.4, 0.1))
    code, _, err = run_cli(capsys, ["compare", str(file), *bags, "--pose-topic", "/odom", "--path-from-bag",
                                    "--replications", "2"])
    assert code == 2
    assert_one_line_error(err, "--path-from-bag needs --path-topic")
