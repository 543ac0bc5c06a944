"""rosbag2 logs of tracksim runs: one bag directory per run (``metadata.yaml`` + MCAP or sqlite3 storage), written
with the pure-Python ``rosbags`` package and the standard ROS 2 message definitions of Humble, Jazzy or Kilted, so
that ``ros2 bag``, Foxglove and PlotJuggler open a simulated run like a field log. No ROS installation is used.

Frames follow REP 105 and axes REP 103: the world frame ``odom`` (x east, y north, z up: the scenario's x, y, z)
and the body frame ``base_link`` (x forward, y left, z up). A simulator knows the truth, so ``odom → base_link`` on
``/tf`` is the *true* pose (the frame does not drift here); what the controller saw is a separate topic
(``/odometry/filtered``). Timestamps are simulated time from 0 (header stamps and log times alike).

Topics (names and frames are fields of :class:`BagNames`, the one place they are set):

======================  ===============================  =======================================================
topic                   type                             content
======================  ===============================  =======================================================
/tf                     tf2_msgs/TFMessage               odom → base_link (true pose, 3D), odom → path_reference
                                                         (the closest path point, z = 0), every control step
/ground_truth/odom      nav_msgs/Odometry                true pose and body twist (v_x, v_y, ω) in base_link
/odometry/filtered      nav_msgs/Odometry                the navigation solution the controller saw, one message
                                                         per new fix (gaps where fixes were lost); covariance
                                                         from the scenario's [sensors] σ
/gnss/fix               sensor_msgs/NavSatFix            the same fixes in WGS84, only when the run's meta.json
                                                         geo-references the site (``site`` with an origin; the
                                                         site's local plane, ``tracksim.core.geo.SiteFrame``)
/imu/data               sensor_msgs/Imu                  yaw rate (the true ω_z; orientation and acceleration
                                                         marked unavailable, covariance[0] = −1)
/cmd_vel                geometry_msgs/TwistStamped       commanded (v, ω) in base_link
/tracks/command         sensor_msgs/JointState           commanded belt speeds of left_track, right_track [m/s]
/tracks/speed           sensor_msgs/JointState           belt speeds of the tracks [m/s]
/plan                   nav_msgs/Path                    the course (its dense samples, yaw = tangent), once,
                                                         transient-local ("latched")
/tracking_error         geometry_msgs/PoseStamped        base_link's pose in path_reference: position.x = x_e,
                                                         position.y = y_e (> 0 left), yaw = θ_e
/estimator/icr_left     geometry_msgs/PointStamped       ICR EKF's left/right ICR (x_c, y_L|y_R, 0) in base_link
/estimator/icr_right
/estimator/alpha        geometry_msgs/Vector3Stamped     disturbance EKF's gains (α1, α2, α3) [-]
/estimator/beta         geometry_msgs/TwistStamped       disturbance EKF's offsets (β1, β2 [m/s] in odom, β3
                                                         [rad/s])
/estimator/pose         geometry_msgs/PoseStamped        a controller's pose EKF estimate in odom
/terrain                sensor_msgs/PointCloud2          the terrain's height-grid vertices (x, y, z float32) in
                                                         odom, once, transient-local
======================  ===============================  =======================================================

Why these messages where the issue left the choice:

* Tracking errors as a ``PoseStamped`` of the vehicle in the frame of the closest path point: its position and
  yaw *are* (x_e, y_e, θ_e) with the signs of REP 103 (y > 0 left, yaw > 0 counter-clockwise), the convention of
  ``tracksim_controllers.conventions``, and ``/tf`` carries that frame, so a viewer can resolve it. Nav2's FollowPath
  feedback (Jazzy: ``distance_to_goal``, ``speed``) has no tracking error, and ``nav2_msgs`` is in no standard type
  store (``ros2 bag play`` would need Nav2 installed).
* Terrain as a ``PointCloud2`` of the height-grid vertices: RViz and Foxglove draw it without plug-ins, and it keeps
  every vertex height in float32 (the ``grid_map_msgs/GridMap`` an elevation map would use is not a core message;
  ``nav_msgs/OccupancyGrid`` holds int8 occupancy, not heights).
* Track speeds as ``JointState`` (velocity in m/s of the belt, as a prismatic joint's): what ros2_control's
  controllers publish for drive joints, plotted by joint name.
* ICRs as points in base_link (they are points), the disturbance offsets as a twist (they are velocities).

Bags are written to a temporary directory beside the target and renamed into place, so an interrupt leaves either
no bag or a whole one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import shutil
import struct
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

#: ROS 2 distributions whose message definitions a bag is written or read with -> rosbags type store name.
DISTROS = {"humble": "ROS2_HUMBLE", "jazzy": "ROS2_JAZZY", "kilted": "ROS2_KILTED"}
#: Storage plug-ins -> file suffix.
STORAGES = {"mcap": ".mcap", "sqlite3": ".db3"}
#: rosbag2 metadata version written (rosbags writes 8, the version of Jazzy, and 9).
BAG_VERSION: Literal[8] = 8


@dataclass(frozen=True)
class BagNames:
    """Topic names and frame ids of an exported bag (the module docstring says what each carries)."""

    tf: str = "/tf"
    ground_truth: str = "/ground_truth/odom"
    navigation: str = "/odometry/filtered"
    gnss: str = "/gnss/fix"
    imu: str = "/imu/data"
    cmd_vel: str = "/cmd_vel"
    track_command: str = "/tracks/command"
    track_speed: str = "/tracks/speed"
    plan: str = "/plan"
    tracking_error: str = "/tracking_error"
    icr_left: str = "/estimator/icr_left"
    icr_right: str = "/estimator/icr_right"
    disturbance_gain: str = "/estimator/alpha"
    disturbance_offset: str = "/estimator/beta"
    estimator_pose: str = "/estimator/pose"
    terrain: str = "/terrain"
    world_frame: str = "odom"
    base_frame: str = "base_link"
    reference_frame: str = "path_reference"
    left_track_joint: str = "left_track"
    right_track_joint: str = "right_track"

    def remapped(self, mapping: Mapping[str, str]) -> BagNames:
        """These names with every name equal to a key of ``mapping`` replaced by its value (ROS-style remapping:
        ``{"/cmd_vel": "/cmd_vel_nav", "odom": "world"}``).

        Raises:
            ValueError: a key that is none of the names.
        """
        current = dataclasses.asdict(self)
        unknown = [k for k in mapping if k not in current.values()]
        if unknown:
            raise ValueError(f"{unknown[0]!r} is not a topic or frame of the export (they are "
                             f"{', '.join(sorted(set(current.values())))})")
        return BagNames(**{field: mapping.get(value, value) for field, value in current.items()})


#: The names of the module docstring.
DEFAULT_NAMES = BagNames()


def typestore(distro: str) -> Any:
    """The rosbags type store of a ROS 2 distribution (a key of :data:`DISTROS`)."""
    from rosbags.typesys import Stores, get_typestore

    if distro not in DISTROS:
        raise ValueError(f"distro: {distro!r} must be one of {', '.join(DISTROS)}")
    return get_typestore(getattr(Stores, DISTROS[distro]))


def yaw_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw_rad`` about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw_rad), math.cos(0.5 * yaw_rad)


def stamp_ns(time_s: float) -> int:
    """Simulated time [s] as integer nanoseconds."""
    return int(round(time_s * 1e9))



@contextlib.contextmanager
def atomic_directory(target: FsPath | str) -> Iterator[FsPath]:
    """Yield a path (not yet existing) in a fresh temporary directory beside ``target``; on success move it to
    ``target`` (replacing an existing directory there), on any exit by exception remove it and leave ``target`` as it
    was."""
    final = FsPath(target)
    final.parent.mkdir(parents=True, exist_ok=True)
    scratch = FsPath(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent))
    try:
        yield scratch / final.name
        old = None
        if final.exists():
            old = scratch / ".replaced"
            os.replace(final, old)
        os.replace(scratch / final.name, final)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def fix_lat_lon_alt(site: Mapping[str, Any] | None, x_m: npt.ArrayLike, y_m: npt.ArrayLike,
                    z_m: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(latitude [deg], longitude [deg], altitude [m]) on WGS84 of site-frame points, for a run whose ``meta.json``
    ``site`` record has an origin (``origin_lat_deg``, ``origin_lon_deg``; ``height_offset_m`` the height of z = 0),
    through the site's own local plane (``tracksim.core.geo.SiteFrame``); None for a site without an origin."""
    if not site or site.get("origin_lat_deg") is None or site.get("origin_lon_deg") is None:
        return None
    from tracksim.core.geo import SiteFrame

    frame = SiteFrame(float(site["origin_lat_deg"]), float(site["origin_lon_deg"]))
    lat, lon = frame.lat_lon(x_m, y_m)
    return lat, lon, float(site.get("height_offset_m") or 0.0) + np.asarray(z_m, dtype=float)


@dataclass(frozen=True)
class BagSource:
    """What a bag of one run is written from.

    Attributes:
        columns: The run's trajectory columns (``runs/<controller>_run<k>.csv``; units in the names).
        course: The reference path (``tracksim.core.paths.Course``), or None (no /plan, /tracking_error).
        terrain: The terrain (``heights_m`` and ``grid_xy()`` of ``tracksim.physics.terrain.Terrain``), or None.
        sensors: The run's ``[sensors]`` table (``meta.json``): noise σ for the navigation covariance.
        site: The run's geo-reference (``meta.json`` ``site``), or None (no /gnss/fix).
        custom_data: Strings stored in ``metadata.yaml`` (``custom_data``): controller, run, seed, scenario.
    """

    columns: Mapping[str, npt.NDArray[np.float64]]
    course: Any = None
    terrain: Any = None
    sensors: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    site: Mapping[str, Any] | None = None
    custom_data: Mapping[str, str] = dataclasses.field(default_factory=dict)


class _Messages:
    """Message constructors of one type store (for the messages written once: the path and the terrain)."""

    def __init__(self, store: Any, names: BagNames) -> None:
        t = store.types
        self.store, self.names = store, names
        self.Time, self.Header = t["builtin_interfaces/msg/Time"], t["std_msgs/msg/Header"]
        self.Point, self.Quaternion, self.Vector3 = (t["geometry_msgs/msg/Point"], t["geometry_msgs/msg/Quaternion"],
                                                     t["geometry_msgs/msg/Vector3"])
        self.Pose = t["geometry_msgs/msg/Pose"]
        self.t = t

    def header(self, time_s: float, frame: str) -> Any:
        ns = stamp_ns(time_s)
        return self.Header(stamp=self.Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=frame)

    def pose(self, x: float, y: float, z: float, quat_xyzw: Sequence[float]) -> Any:
        return self.Pose(position=self.Point(x=x, y=y, z=z), orientation=self.Quaternion(
            x=quat_xyzw[0], y=quat_xyzw[1], z=quat_xyzw[2], w=quat_xyzw[3]))


_COV_UNKNOWN = 1e6  # variance of a pose or twist component the solution does not estimate


def _covariance(diagonal: Sequence[float]) -> npt.NDArray[np.float64]:
    cov = np.zeros(36)
    cov[::7] = diagonal
    return cov


def write_bag(target: FsPath | str, source: BagSource, *, names: BagNames = DEFAULT_NAMES, distro: str = "jazzy",
              storage: str = "mcap") -> FsPath:
    """Write the rosbag2 directory ``target`` of one run (module docstring), atomically.

    Returns:
        The bag directory.
    """
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.rosbag2 import StoragePlugin, Writer

    if storage not in STORAGES:
        raise ValueError(f"storage: {storage!r} must be one of {', '.join(STORAGES)}")
    store = typestore(distro)
    m = _Messages(store, names)
    c = source.columns
    n_rows = len(c["time_s"])
    forever = QosTime(sec=2147483647, nsec=4294967295)
    latched = [Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, forever, forever,
                   QosLiveliness.AUTOMATIC, forever, False)]
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with atomic_directory(target) as scratch:
        writer = Writer(scratch, version=BAG_VERSION, storage_plugin=plugin)
        writer.open()
        try:
            for key, value in source.custom_data.items():
                writer.set_custom_data(key, str(value))
            connections: dict[str, Any] = {}

            def emit(topic: str, msgtype: str, time_s: float, message: Any, qos: Sequence[Any] = ()) -> None:
                """Write ``message`` (a message object, or its CDR bytes) on ``topic`` at ``time_s`` [s]."""
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, msgtype, typestore=store,
                                                               offered_qos_profiles=qos)
                data = message if isinstance(message, bytes) else store.serialize_cdr(message, msgtype)
                writer.write(connections[topic], stamp_ns(time_s), data)

            t0 = float(c["time_s"][0]) if n_rows else 0.0
            if source.course is not None:
                emit(names.plan, "nav_msgs/msg/Path", t0, _path_message(m, source.course, t0), latched)
            if source.terrain is not None:
                emit(names.terrain, "sensor_msgs/msg/PointCloud2", t0, _terrain_message(m, source.terrain, t0),
                     latched)
            _write_rows(m, source, emit)
        except BaseException:
            writer.close()
            raise
        writer.close()
    return FsPath(target)


def _path_message(m: _Messages, course: Any, time_s: float) -> Any:
    """The course's dense samples as a Path (orientation = the tangent at each sample)."""
    frame = m.names.world_frame
    PoseStamped = m.t["geometry_msgs/msg/PoseStamped"]
    header = m.header(time_s, frame)
    poses = []
    for s, (x, y) in zip(course.s_m.tolist(), course.points_xy.tolist(), strict=True):
        poses.append(PoseStamped(header=header, pose=m.pose(x, y, 0.0, yaw_quaternion(course.pose_at(s)[2]))))
    return m.t["nav_msgs/msg/Path"](header=header, poses=poses)


def _terrain_message(m: _Messages, terrain: Any, time_s: float) -> Any:
    """The height grid's vertices as an unorganised cloud of (x, y, z) float32 points in the world frame."""
    PointField = m.t["sensor_msgs/msg/PointField"]
    xs, ys = terrain.grid_xy()
    gx, gy = np.meshgrid(xs, ys)  # (nrow, ncol), the heights' layout
    points = np.column_stack([gx.ravel(), gy.ravel(), np.asarray(terrain.heights_m).ravel()]).astype("<f4")
    fields = [PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1)
              for i, name in enumerate("xyz")]
    return m.t["sensor_msgs/msg/PointCloud2"](
        header=m.header(time_s, m.names.world_frame), height=1, width=len(points), fields=fields,
        is_bigendian=False, point_step=12, row_step=12 * len(points), data=points.view(np.uint8).ravel(),
        is_dense=True)


def fix_rows(c: Mapping[str, npt.NDArray[np.float64]]) -> npt.NDArray[np.intp]:
    """Rows at which the controller got a new navigation fix: the first, and every row whose measured pose differs
    from the previous row's (the sensor holds the last fix between fixes and through dropouts)."""
    meas = np.column_stack([c["meas_x_m"], c["meas_y_m"], c["meas_yaw_rad"]])
    if len(meas) == 0:
        return np.zeros(0, dtype=np.intp)
    changed = np.any(meas[1:] != meas[:-1], axis=1)
    return np.concatenate([[0], 1 + np.flatnonzero(changed)])


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE: the encoding of ROS 2's rmw (XCDR1)


class _Layout:
    """The little-endian CDR layout of one stamped message whose strings are fixed (the frames of one topic): a
    compiled struct of the header stamp(s), the constant bytes and the doubles, with the alignment padding of the
    CDR rules (each primitive aligned to its size, counted from the end of the encapsulation header). The per-step
    messages have such fixed layouts, so they are packed in one call instead of building message objects for
    rosbags to serialise (tests check the bytes against rosbags' serialisation with each distro's type store)."""

    def __init__(self) -> None:
        self._fmt = ["<"]
        self._size = 0
        self._slots: list[tuple[int, Any]] = []  # (0, None) stamp, (1, bytes) constant, (2, n) doubles
        self._struct: struct.Struct | None = None

    def _align(self, size: int) -> None:
        pad = -self._size % size
        if pad:
            self._fmt.append(f"{pad}x")
            self._size += pad

    def _constant(self, data: bytes) -> None:
        self._fmt.append(f"{len(data)}s")
        self._slots.append((1, data))
        self._size += len(data)

    def stamp(self) -> _Layout:
        self._align(4)
        self._fmt.append("iI")
        self._slots.append((0, None))
        self._size += 8
        return self

    def header(self, frame: str) -> _Layout:
        return self.stamp().string(frame)

    def uint32(self, value: int) -> _Layout:
        self._align(4)
        self._constant(struct.pack("<I", value))
        return self

    def string(self, text: str) -> _Layout:
        data = text.encode()
        return self.uint32(len(data) + 1)._add(data + b"\x00")

    def _add(self, data: bytes) -> _Layout:
        self._constant(data)
        return self

    def doubles(self, count: int) -> _Layout:
        self._align(8)
        self._fmt.append(f"{count}d")
        self._slots.append((2, count))
        self._size += 8 * count
        return self

    def pack(self, time_s: float, values: Sequence[float]) -> bytes:
        """The message at ``time_s`` [s] (every stamp) with ``values``: all its doubles in order."""
        if self._struct is None:
            self._struct = struct.Struct("".join(self._fmt))
        ns = stamp_ns(time_s)
        sec, nanosec = ns // 1_000_000_000, ns % 1_000_000_000
        args: list[Any] = []
        used = 0
        for kind, item in self._slots:
            if kind == 0:
                args += (sec, nanosec)
            elif kind == 1:
                args.append(item)
            else:
                args.extend(values[used:used + item])
                used += item
        return _ENCAPSULATION + self._struct.pack(*args)


def _navigation_variances(sensors: Mapping[str, Any]) -> tuple[float, float]:
    """Variances of the navigation solution's position per axis [m²] and heading [rad²] from the run's [sensors]
    (white noise plus the slowly varying errors; 0 for an exact sensor)."""
    if not bool(sensors.get("noise", True)):
        return 0.0, 0.0
    var_xy = float(sensors.get("position_noise_m", 0.0)) ** 2 + float(sensors.get("position_error_sigma_m", 0.0)) ** 2
    var_yaw = (float(sensors.get("yaw_noise_rad", 0.0)) ** 2 + float(sensors.get("heading_bias_sigma_rad", 0.0)) ** 2
               + float(sensors.get("heading_drift_sigma_rad", 0.0)) ** 2)
    return var_xy, var_yaw


def _row_layouts(names: BagNames, with_reference: bool) -> tuple[_Layout, ...]:
    """The CDR layouts of the per-step messages (:func:`_write_rows` unpacks them in this order)."""
    world, base, ref = names.world_frame, names.base_frame, names.reference_frame

    def stamped(frame: str, doubles: int, *strings: str) -> _Layout:
        layout = _Layout().header(frame)
        for text in strings:
            layout.string(text)
        return layout.doubles(doubles)

    if with_reference:
        tf_layout = _Layout().uint32(2).header(world).string(base).doubles(7).header(world).string(ref).doubles(7)
    else:
        tf_layout = _Layout().uint32(1).header(world).string(base).doubles(7)
    odometry = stamped(world, 7 + 36 + 6 + 36, base)
    imu = stamped(base, 4 + 9 + 3 + 9 + 3 + 9)
    twist_base, twist_world = stamped(base, 6), stamped(world, 6)
    point_base, vector_world = stamped(base, 3), stamped(world, 3)
    pose_ref, pose_world = stamped(ref, 7), stamped(world, 7)
    joint_state = _Layout().header(base).uint32(2).string(names.left_track_joint).string(names.right_track_joint)
    joint_state = joint_state.uint32(0).uint32(2).doubles(2).uint32(0)  # position [], velocity [v_L, v_R], effort []
    gnss = _Layout().header(base)._add(struct.pack("<bxH", 2, 1))  # NavSatStatus: STATUS_GBAS_FIX, SERVICE_GPS
    gnss = gnss.doubles(3 + 9)._add(struct.pack("<B", 2))  # position_covariance_type: COVARIANCE_TYPE_DIAGONAL_KNOWN
    return (tf_layout, odometry, imu, twist_base, twist_world, point_base, vector_world, pose_ref, pose_world,
            joint_state, gnss)


def _write_rows(m: _Messages, source: BagSource, emit: Callable[..., None]) -> None:
    """Every per-step message of the run, in time order (CDR bytes, :class:`_Layout`)."""
    names, c = m.names, source.columns
    var_xy, var_yaw = _navigation_variances(source.sensors or {})
    nav_pose_cov = _covariance([var_xy, var_xy, _COV_UNKNOWN, _COV_UNKNOWN, _COV_UNKNOWN, var_yaw]).tolist()
    unknown_twist_cov = _covariance([_COV_UNKNOWN] * 6).tolist()
    zero36, zero9 = [0.0] * 36, [0.0] * 9
    unavailable9 = [-1.0] + [0.0] * 8  # sensor_msgs/Imu: covariance[0] = -1 marks the field as not provided
    fix_list = fix_rows(c)
    geodetic = fix_lat_lon_alt(source.site, c["meas_x_m"][fix_list], c["meas_y_m"][fix_list], c["z_m"][fix_list])
    fix_geodetic = ({int(row): (float(geodetic[0][k]), float(geodetic[1][k]), float(geodetic[2][k]))
                     for k, row in enumerate(fix_list)} if geodetic is not None else {})
    gnss_cov = [var_xy, 0, 0, 0, var_xy, 0, 0, 0, _COV_UNKNOWN]
    fixes = set(fix_list.tolist())
    course = source.course
    with_reference = course is not None and "s_m" in c

    (tf_layout, odometry, imu, twist_base, twist_world, point_base, vector_world, pose_ref, pose_world, joint_state,
     gnss) = _row_layouts(names, with_reference)

    def col(name: str) -> Any:   # a list of floats, None where the run has no such column (checked before use)
        return c[name].tolist() if name in c else None

    time_s, x, y, z = col("time_s"), col("x_m"), col("y_m"), col("z_m")
    qw, qx, qy, qz = col("quat_w"), col("quat_x"), col("quat_y"), col("quat_z")
    yaw_col = col("yaw_rad")
    vx, vy, wz = col("v_x_mps"), col("v_y_mps"), col("omega_radps")
    belt_l, belt_r = col("belt_v_left_mps"), col("belt_v_right_mps")
    mx, my, myaw = col("meas_x_m"), col("meas_y_m"), col("meas_yaw_rad")
    cmd_v, cmd_w = col("cmd_speed_mps"), col("cmd_yaw_rate_radps")
    cmd_l, cmd_r = col("cmd_v_left_mps"), col("cmd_v_right_mps")
    s_col, ye, the = col("s_m"), col("cross_track_error_m"), col("heading_error_rad")
    icr_l, icr_r, icr_x = col("diag_icr_y_left_m"), col("diag_icr_y_right_m"), col("diag_icr_x_c_m")
    alpha = [col(f"diag_alpha_{i}") for i in (1, 2, 3)]
    beta = [col(f"diag_beta_{i}") for i in (1, 2, 3)]
    ekf = [col("diag_ekf_x_m"), col("diag_ekf_y_m"), col("diag_ekf_yaw_rad")]
    assert time_s is not None and x is not None and y is not None and z is not None
    for i, now in enumerate(time_s):
        quat = (qx[i], qy[i], qz[i], qw[i]) if qw is not None else yaw_quaternion(yaw_col[i])
        true_pose = (x[i], y[i], z[i], *quat)
        if with_reference:
            rx, ry, ryaw = course.pose_at(s_col[i])
            along = math.cos(ryaw) * (x[i] - rx) + math.sin(ryaw) * (y[i] - ry)
            emit(names.tf, "tf2_msgs/msg/TFMessage", now, tf_layout.pack(
                now, (*true_pose, rx, ry, 0.0, *yaw_quaternion(ryaw))))
        else:
            emit(names.tf, "tf2_msgs/msg/TFMessage", now, tf_layout.pack(now, true_pose))
        emit(names.ground_truth, "nav_msgs/msg/Odometry", now, odometry.pack(
            now, (*true_pose, *zero36, vx[i], vy[i], 0.0, 0.0, 0.0, wz[i], *zero36)))
        emit(names.imu, "sensor_msgs/msg/Imu", now, imu.pack(
            now, (0.0, 0.0, 0.0, 1.0, *unavailable9, 0.0, 0.0, wz[i], *zero9, 0.0, 0.0, 0.0, *unavailable9)))
        if i in fixes:
            emit(names.navigation, "nav_msgs/msg/Odometry", now, odometry.pack(
                now, (mx[i], my[i], 0.0, *yaw_quaternion(myaw[i]), *nav_pose_cov, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                      *unknown_twist_cov)))
            if i in fix_geodetic:
                emit(names.gnss, "sensor_msgs/msg/NavSatFix", now, gnss.pack(now, (*fix_geodetic[i], *gnss_cov)))
        if cmd_v is not None and _finite(cmd_v[i], cmd_w[i]):
            emit(names.cmd_vel, "geometry_msgs/msg/TwistStamped", now, twist_base.pack(
                now, (cmd_v[i], 0.0, 0.0, 0.0, 0.0, cmd_w[i])))
            emit(names.track_command, "sensor_msgs/msg/JointState", now, joint_state.pack(now, (cmd_l[i], cmd_r[i])))
        emit(names.track_speed, "sensor_msgs/msg/JointState", now, joint_state.pack(now, (belt_l[i], belt_r[i])))
        if with_reference and ye is not None:
            emit(names.tracking_error, "geometry_msgs/msg/PoseStamped", now, pose_ref.pack(
                now, (along, ye[i], 0.0, *yaw_quaternion(the[i]))))
        if icr_l is not None and _finite(icr_l[i], icr_r[i], icr_x[i]):
            for topic, y_icr in ((names.icr_left, icr_l[i]), (names.icr_right, icr_r[i])):
                emit(topic, "geometry_msgs/msg/PointStamped", now, point_base.pack(now, (icr_x[i], y_icr, 0.0)))
        if alpha[0] is not None and _finite(*(a[i] for a in alpha)):
            emit(names.disturbance_gain, "geometry_msgs/msg/Vector3Stamped", now, vector_world.pack(
                now, (alpha[0][i], alpha[1][i], alpha[2][i])))
        if beta[0] is not None and _finite(*(b[i] for b in beta)):
            emit(names.disturbance_offset, "geometry_msgs/msg/TwistStamped", now, twist_world.pack(
                now, (beta[0][i], beta[1][i], 0.0, 0.0, 0.0, beta[2][i])))
        if ekf[0] is not None and _finite(*(e[i] for e in ekf)):
            emit(names.estimator_pose, "geometry_msgs/msg/PoseStamped", now, pose_world.pack(
                now, (ekf[0][i], ekf[1][i], 0.0, *yaw_quaternion(ekf[2][i]))))
