"""Reading a robot's rosbag2 log (any ROS 2 stack's, or an export of tracksim's) back into the paper's per-run metrics.

A log gives poses (``nav_msgs/Odometry``, ``geometry_msgs/PoseStamped`` or ``PoseWithCovarianceStamped``) and
perhaps a path (``nav_msgs/Path``). Both storages (MCAP and sqlite3, a bag directory or a bare ``.mcap`` file) and
the message definitions of Humble, Jazzy and Kilted are read by ``rosbags.highlevel.AnyReader``, with the
definitions the bag carries or, where it carries none (sqlite3 bags of Humble), those of ``distro``.

The errors of each pose to the path are computed as the closed loop computes them for ``tracksim run``
(``tracksim.core.sim``): the first pose is placed on the path by ``Course.project_start``, every later one by the
closest-point projection in a window ahead of the previous one (``LoopConfig.projection_window_m``), with the sign
conventions of ``tracksim_controllers.conventions`` (y_e > 0 left of the path, θ_e = wrap(θ − θ_path)). The metrics
are then those of ``tracksim.core.metrics``: eq. 72 over the log's samples and the per-run RMS of
:func:`tracksim.core.metrics.run_metrics`, in the same metric window.

Paths: a path topic's first message with at least two distinct points is the path; the messages after it are
counted, and those that differ from it (a replanned path) are reported, not used. A path is read as the polyline
through its distinct positions (``Course.from_waypoints(..., smooth=False)``): a planner's path is dense, and its
orientations are often unset. Timestamps are the messages' header stamps (the log time where a stamp is zero).

Bad logs raise :class:`BagError` with one line naming the bag, the topic and what is wrong: not a bag, a missing topic
(with the topics the bag has and their types), a topic of another type, an empty topic, a truncated or corrupt file,
timestamps that go back or jump (where), a path in another frame than the poses, a path of fewer than two distinct
points.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

import numpy as np
import numpy.typing as npt

from tracksim.core.trajectory import RunResult, Trajectory

POSE_TYPES = ("nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/PoseWithCovarianceStamped")
PATH_TYPE = "nav_msgs/msg/Path"
#: A gap between consecutive poses longer than this is a time jump [s] (a clock reset, a bag spliced from two).
DEFAULT_MAX_GAP_S = 10.0


class BagError(Exception):
    """A log that cannot be read as asked: one line naming the bag, the topic and the problem."""


@dataclass(frozen=True)
class PoseLog:
    """The poses of one topic.

    Attributes:
        topic: The topic.
        msgtype: Its message type.
        frame_id: The poses' header frame (the first message's).
        time_s: Header stamps [s], non-decreasing.
        x_m, y_m: Position [m].
        yaw_rad: Heading from the orientation quaternion [rad].
    """

    topic: str
    msgtype: str
    frame_id: str
    time_s: npt.NDArray[np.float64]
    x_m: npt.NDArray[np.float64]
    y_m: npt.NDArray[np.float64]
    yaw_rad: npt.NDArray[np.float64]


@dataclass(frozen=True)
class PathLog:
    """A path read from a topic.

    Attributes:
        course: The path (``tracksim.core.paths.Course``).
        frame_id: Its header frame.
        messages: Messages on the topic.
        replanned: Messages after the first used one whose points differ from it.
    """

    course: Any
    frame_id: str
    messages: int
    replanned: int


class Bag:
    """An open log (a context manager): its topics and typed message streams.

    Args:
        path: A rosbag2 directory (``metadata.yaml`` + storage files) or a bare ``.mcap`` file.
        distro: Message definitions for a bag that carries none (humble, jazzy or kilted).

    Raises:
        BagError: not a bag, or a corrupt one.
    """

    def __init__(self, path: str | FsPath, distro: str = "jazzy") -> None:
        from rosbags.highlevel import AnyReader

        from tracksim.output.rosbag import typestore

        self.path = FsPath(path)
        if not self.path.exists():
            raise BagError(f"{self.path}: no such file or directory")
        if self.path.is_dir() and not (self.path / "metadata.yaml").is_file():
            raise BagError(f"{self.path}: not a rosbag2 directory (no metadata.yaml)")
        if self.path.is_file() and self.path.suffix != ".mcap":
            raise BagError(f"{self.path}: not a bag (a rosbag2 directory or an .mcap file)")
        try:
            self._reader = AnyReader([self.path], default_typestore=typestore(distro))
            self._reader.open()
        except Exception as exc:  # rosbags raises its own errors, and struct/yaml/sqlite ones on corrupt files
            raise BagError(f"{self.path}: not a readable bag, or a truncated or corrupt one ({_reason(exc)})") from None

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._reader.close()

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> message type."""
        return {c.topic: c.msgtype for c in self._reader.connections}

    def _listing(self) -> str:
        return ", ".join(f"{topic} ({msgtype})" for topic, msgtype in sorted(self.topics.items())) or "none"

    def raw_messages(self, topic: str, types: Sequence[str]) -> Iterator[tuple[int, bytes]]:
        """(log time [ns], CDR bytes) of ``topic`` in log order.

        Raises:
            BagError: no such topic (the message lists the bag's), a type not in ``types``, a corrupt file.
        """
        connections = [c for c in self._reader.connections if c.topic == topic]
        if not connections:
            raise BagError(f"{self.path}: no topic {topic}; it has {self._listing()}")
        msgtype = connections[0].msgtype
        if msgtype not in types:
            raise BagError(f"{self.path}: topic {topic} is {msgtype}, expected {' or '.join(types)}")
        try:
            for _, log_time_ns, raw in self._reader.messages(connections=connections):
                yield log_time_ns, raw
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f"{self.path}: topic {topic}: the log is truncated or corrupt ({_reason(exc)})") from None

    def deserialize(self, raw: bytes, msgtype: str) -> Any:
        """A message object from its CDR bytes (:class:`BagError` if they do not decode)."""
        try:
            return self._reader.deserialize(raw, msgtype)
        except Exception as exc:
            raise BagError(f"{self.path}: a {msgtype} message is corrupt ({_reason(exc)})") from None

    def messages(self, topic: str, types: Sequence[str]) -> Iterator[tuple[int, Any]]:
        """(log time [ns], message) of ``topic`` in log order (see :meth:`raw_messages`)."""
        msgtype = self.topics.get(topic, "")
        for log_time_ns, raw in self.raw_messages(topic, types):
            yield log_time_ns, self.deserialize(raw, msgtype)


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."


def _pose_fields(raw: bytes | memoryview, strings: int) -> tuple[int, int, float, float, float, float, float, float]:
    """(sec, nanosec, x, y, qx, qy, qz, qw) of a CDR-serialised stamped pose whose header is followed by ``strings``
    − 1 more strings before the pose (Odometry: its child_frame_id): the fixed CDR layout of these three messages,
    read without building message objects (a one-hour 50 Hz log has 180 000 of them)."""
    endian = "<" if raw[1] == 1 else ">"
    sec, nanosec = struct.unpack_from(endian + "iI", raw, 4)
    offset = 12
    for _ in range(strings):
        offset += ((4 - (offset - 4) % 4) % 4)
        (length,) = struct.unpack_from(endian + "I", raw, offset)
        offset += 4 + length
    offset += (8 - (offset - 4) % 8) % 8  # float64 alignment, counted from the end of the encapsulation header
    x, y, _, qx, qy, qz, qw = struct.unpack_from(endian + "7d", raw, offset)
    return sec, nanosec, x, y, qx, qy, qz, qw


#: Strings before the pose in each pose type (header.frame_id, and Odometry's child_frame_id).
_STRINGS_BEFORE_POSE = {"nav_msgs/msg/Odometry": 2, "geometry_msgs/msg/PoseStamped": 1,
                        "geometry_msgs/msg/PoseWithCovarianceStamped": 1}


def read_poses(bag: Bag, topic: str, max_gap_s: float = DEFAULT_MAX_GAP_S) -> PoseLog:
    """The poses of ``topic`` (Odometry, PoseStamped or PoseWithCovarianceStamped).

    The first message is deserialised by rosbags (its frame), every message's pose read from its CDR bytes
    (:func:`_pose_fields`; tests check both readings agree).

    Raises:
        BagError: see :meth:`Bag.messages`; an empty topic; a stamp earlier than the one before; a gap longer than
            ``max_gap_s`` [s].
    """
    rows: list[tuple[float, float, float, float]] = []
    msgtype = bag.topics.get(topic, "")
    frame = ""
    for log_time_ns, raw in bag.raw_messages(topic, POSE_TYPES):
        if not rows:
            frame = bag.deserialize(raw, msgtype).header.frame_id
        try:
            sec, nanosec, x, y, qx, qy, qz, qw = _pose_fields(raw, _STRINGS_BEFORE_POSE[msgtype])
        except struct.error:
            raise BagError(f"{bag.path}: topic {topic}: message {len(rows)} is truncated or corrupt") from None
        t_ns = log_time_ns if sec == 0 and nanosec == 0 else sec * 1_000_000_000 + nanosec
        rows.append((t_ns * 1e-9, x, y, math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))))
    if not rows:
        raise BagError(f"{bag.path}: topic {topic} has no messages")
    data = np.array(rows, dtype=float)
    t = data[:, 0]
    steps = np.diff(t)
    back = np.flatnonzero(steps < 0)
    if len(back):
        i = int(back[0]) + 1
        raise BagError(f"{bag.path}: topic {topic}: timestamps go back at message {i} (t = {t[i]:.9f} s after "
                       f"{t[i - 1]:.9f} s)")
    jump = np.flatnonzero(steps > max_gap_s)
    if len(jump):
        i = int(jump[0]) + 1
        raise BagError(f"{bag.path}: topic {topic}: time jumps by {steps[i - 1]:.3f} s at message {i} (t = "
                       f"{t[i - 1]:.3f} s -> {t[i]:.3f} s; more than {max_gap_s:g} s between poses)")
    if not np.all(np.isfinite(data)):
        i = int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0])
        raise BagError(f"{bag.path}: topic {topic}: message {i} has a non-finite pose")
    return PoseLog(topic=topic, msgtype=msgtype, frame_id=frame, time_s=t, x_m=data[:, 1], y_m=data[:, 2],
                   yaw_rad=data[:, 3])


#: Longest segment of a logged path's course [m]: longer ones get points in between (the tangent then turns only
#: within this distance of a vertex, as at a corner of the polyline).
PATH_SPACING_M = 0.02


def course_from_points(points_xy: npt.ArrayLike, spacing_m: float = PATH_SPACING_M) -> Any:
    """The course of a logged path: the polyline through its distinct points, parameterised by its length.

    Segments longer than ``spacing_m`` get evenly spaced points in between; the tangent is the segment's heading
    inside a segment and the mean of the two headings at a vertex. (The scenario's polyline,
    ``Course.from_waypoints(smooth=False)``, gives every vertex a pivot of 1 mm of arc length, which on a planner's
    path of thousands of points would add metres to its length.)

    Raises:
        ValueError: fewer than two distinct points.
    """
    from tracksim.core.paths import Course, PathError

    pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    if len(pts):
        pts = pts[np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])]
    if len(pts) < 2:
        raise PathError(f"a path needs at least two distinct points (got {len(pts)})")
    legs = np.diff(pts, axis=0)
    lengths = np.linalg.norm(legs, axis=1)
    headings = np.unwrap(np.arctan2(legs[:, 1], legs[:, 0]))
    xy, theta = [pts[:1]], [headings[:1]]
    for i, (length, heading) in enumerate(zip(lengths, headings, strict=True)):
        n = max(1, int(math.ceil(length / spacing_m)))
        u = np.arange(1, n + 1) / n
        xy.append(pts[i] + np.outer(u, legs[i]))
        end = heading if i + 1 == len(lengths) else 0.5 * (heading + headings[i + 1])
        theta.append(np.concatenate([np.full(n - 1, heading), [end]]))
    xy_all, theta_all = np.concatenate(xy), np.concatenate(theta)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy_all, axis=0), axis=1))])
    return Course(s, xy_all, theta_all, np.gradient(theta_all, s))


def _distinct(points: npt.NDArray[np.float64]) -> int:
    if len(points) == 0:
        return 0
    return 1 + int(np.count_nonzero(np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9))


def read_path(bag: Bag, topic: str) -> PathLog:
    """The path of ``topic`` (module docstring: the first message with two distinct points; replans counted).

    Raises:
        BagError: see :meth:`Bag.messages`; an empty topic; no message with two distinct points.
    """
    first: npt.NDArray[np.float64] | None = None
    frame, messages, replanned, best = "", 0, 0, 0
    for _, msg in bag.messages(topic, (PATH_TYPE,)):
        messages += 1
        points = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses], dtype=float).reshape(-1, 2)
        if first is None:
            best = max(best, _distinct(points))
            if _distinct(points) >= 2 and np.all(np.isfinite(points)):
                first, frame = points, msg.header.frame_id
        elif points.shape != first.shape or not np.array_equal(points, first):
            replanned += 1
    if messages == 0:
        raise BagError(f"{bag.path}: topic {topic} has no messages")
    if first is None:
        raise BagError(f"{bag.path}: topic {topic}: no path with at least two distinct points (the most any of its "
                       f"{messages} message(s) has is {best})")
    return PathLog(course=course_from_points(first), frame_id=frame, messages=messages, replanned=replanned)


def check_frames(bag: Bag, poses: PoseLog, path_frame: str, path_topic: str) -> None:
    """Raise :class:`BagError` when the path and the poses are given in different frames (both named)."""
    if poses.frame_id and path_frame and poses.frame_id != path_frame:
        raise BagError(f"{bag.path}: the poses ({poses.topic}) are in frame {poses.frame_id!r} but the path "
                       f"({path_topic}) is in frame {path_frame!r}; log both in one frame")


def log_trajectory(poses: PoseLog, course: Any) -> Trajectory:
    """The logged poses with their errors to ``course`` (module docstring): the columns ``time_s``, ``x_m``,
    ``y_m``, ``yaw_rad``, ``s_m``, ``cross_track_error_m``, ``heading_error_rad``."""
    from tracksim.core.sim import LoopConfig

    window = LoopConfig().projection_window_m
    xs, ys, yaws = poses.x_m.tolist(), poses.y_m.tolist(), poses.yaw_rad.tolist()
    errors = np.empty((len(xs), 3))
    s_hint = course.project_start(xs[0], ys[0], window)
    error_of = course.errors
    for i, (x, y, yaw) in enumerate(zip(xs, ys, yaws, strict=True)):
        s_hint, _, y_e, th_e = error_of(x, y, yaw, s_hint, window)
        errors[i] = s_hint, y_e, th_e
    return Trajectory({"time_s": poses.time_s.copy(), "x_m": poses.x_m.copy(), "y_m": poses.y_m.copy(),
                       "yaw_rad": poses.yaw_rad.copy(), "s_m": errors[:, 0], "cross_track_error_m": errors[:, 1],
                       "heading_error_rad": errors[:, 2]})


def as_result(trajectory: Trajectory, name: str = "log", index: int = 0) -> RunResult:
    """A logged trajectory as a finished run (what :func:`tracksim.core.metrics.summarize` takes)."""
    return RunResult(controller=name, run_index=index, seed=0, status="finished", reason="", trajectory=trajectory)


def log_metrics(trajectory: Trajectory, course: Any, window: Any = None) -> dict[str, float | int]:
    """The per-run metrics of a logged trajectory: the keys of ``tracksim metrics --json``
    (:func:`tracksim.core.metrics.run_metrics`) and eq. 72 over this one run (the ``summary.csv`` keys)."""
    from tracksim.core.metrics import run_metrics, summarize

    row = summarize([as_result(trajectory)], course, window)
    out: dict[str, float | int] = dict(run_metrics(trajectory, course, window))
    for key in ("cross_track_mrms_m", "cross_track_mstd_m", "heading_mrms_rad", "heading_mstd_rad"):
        out[key] = float(row[key])
    return out


@dataclass(frozen=True)
class Log:
    """One log read against a path.

    Attributes:
        bag: The bag's path.
        poses: The poses read.
        course: The path the errors are measured to.
        path: The path topic read (None when the course was given).
        trajectory: :func:`log_trajectory` of the poses.
    """

    bag: FsPath
    poses: PoseLog
    course: Any
    path: PathLog | None
    trajectory: Trajectory


def read_log(bag_path: str | FsPath, pose_topic: str, *, path_topic: str | None = None, course: Any = None,
             distro: str = "jazzy", max_gap_s: float = DEFAULT_MAX_GAP_S) -> Log:
    """The poses of ``pose_topic`` measured against ``course``, or against the path of ``path_topic``.

    Raises:
        BagError: see :func:`read_poses`, :func:`read_path`, :func:`check_frames`.
        ValueError: neither or both of ``path_topic`` and ``course``.
    """
    if (path_topic is None) == (course is None):
        raise ValueError("give exactly one of path_topic and course")
    with Bag(bag_path, distro) as bag:
        poses = read_poses(bag, pose_topic, max_gap_s)
        path = None
        if path_topic is not None:
            path = read_path(bag, path_topic)
            check_frames(bag, poses, path.frame_id, path_topic)
            course = path.course
        return Log(bag=bag.path, poses=poses, course=course, path=path, trajectory=log_trajectory(poses, course))
