"""Rerun (rerun-sdk 0.41) streaming of the scene, closed-loop runs and events; the only module importing rerun.

What is logged (world frame RIGHT_HAND_Z_UP, one ``sim_time`` duration timeline, every run starting at 0 s); every
run has its own subtree ``/runs/<controller>/run<k>`` (``<run>`` below):

==============================================  =============================================================
``/world/terrain``                              static Mesh3D coloured by material (if a terrain is given)
``/world/path``                                 static LineStrips3D of the reference path, lifted onto terrain
``<run>/vehicle``                               Transform3D of the true pose over time; static children: the
                                                MJCF's hull, rollers, pads and belt outlines
                                                (:func:`tracksim.physics.vehicle.visual_geoms`), or boxes
``<run>/measurement``                           Points3D of each navigation fix when it arrives (a lost or
                                                delayed fix is a gap in the dotted trail)
``<run>/estimate``                              Transform3D of the EKF's pose estimate (``diag_ekf_*``) with a
                                                static arrow child
``<run>/reference``                             Transform3D of the controller's reference point (paper §3,
                                                ``diag_ref_x_m``/``diag_ref_y_m``) with a static point child
``<run>/trail``                                 one LineStrips3D segment per time step (the trail grows)
``<run>/contacts``                              Arrows3D of the pad contact forces (if the run carries them)
``<run>/terrain/<i>_<j>``                       the deformed terrain, if the soil deforms, in tiles
                                                (:meth:`RerunLog.log_terrain_update`)
``<run>/plots/<quantity>``                      Scalars: cross_track, heading_error, speed, yaw_rate,
                                                belt_speed (commanded and actual), slip (per track), icr (EKF
                                                estimate beside the fit from truth, paper eq. 1–2), alpha_beta
                                                (ADRC states, eq. 45–47), estimate_error (EKF − truth),
                                                fix_age (time since the last navigation fix), diag (all other
                                                ``diag_*`` columns, one series each)
``/events[/<controller>]``                      TextLog: run start / end / divergence with reason
==============================================  =============================================================

Everything per run goes out with ``send_columns`` (a few ms for a 300 s run at 50 Hz), never row by row. The
blueprint written when the log closes (:func:`runs_blueprint`) has one 3D tab per run (the scene and that run
only, the eye following its vehicle from behind the course's start) and one per run index with every controller
(the same seed: controllers compared on the same noise; the eye on the whole course), and time-series views that
overlay every run on the runs' time range, without legends over the curves. Series styles (``SeriesLines`` names and
colours, one colour per controller) are static.

Transforms are always resolved "latest at" the time cursor, also in a view with a visible time range, which is
why the vehicles and reference points are transforms with static geometry while the trails are temporal segments.
"""

from __future__ import annotations

import functools
import logging
import os
import shutil
import sys
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from tracksim.core.analysis import icr_fit, track_slip
from tracksim.core.trajectory import RunResult, Trajectory
from tracksim.output.files import safe_name
from tracksim.output.plots import controller_color

if TYPE_CHECKING:
    import rerun as rr

    from tracksim.core.paths import Course
    from tracksim.physics.terrain import Terrain

#: A terrain given as a mesh: (vertices (V, 3) [m], triangles (T, 3)[, vertex colours (V, 3) 8-bit RGB]).
MeshArrays = tuple[npt.ArrayLike, ...]

logger = logging.getLogger(__name__)

RerunMode = Literal["save", "spawn", "connect", "off"]
RRD_FILE_NAME = "recording.rrd"
TIMELINE = "sim_time"
# Terrain meshes are decimated to at most this many vertices per side (~260k vertices, a few MB in the .rrd).
MAX_MESH_SIDE = 512

# Lift drawn lines slightly above the ground so the terrain mesh does not hide them [m].
_LINE_LIFT_M = 0.05
_PATH_COLOR = (255, 200, 0)
_TRACK_COLOR = (60, 60, 60)
_LEVELS = {"trace": "TRACE", "debug": "DEBUG", "info": "INFO", "warn": "WARN", "warning": "WARN",
           "error": "ERROR", "critical": "CRITICAL"}

# (entity group, [(column, series label)]); a group is logged when any of its columns is present and finite.
RUNS_ROOT = "/runs"

_SERIES_GROUPS: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ("cross_track", (("cross_track_error_m", "y_e [m]"),)),
    ("heading_error", (("heading_error_rad", "θ_e [rad]"),)),
    ("speed", (("cmd_speed_mps", "v cmd [m/s]"), ("v_x_mps", "v_x true [m/s]"),
               ("diag_nominal_speed_mps", "v nominal [m/s]"))),
    ("yaw_rate", (("cmd_yaw_rate_radps", "ω cmd [rad/s]"), ("omega_radps", "ω true [rad/s]"),
                  ("diag_nominal_yaw_rate_radps", "ω nominal [rad/s]"))),
    ("belt_speed", (("cmd_v_left_mps", "v_L cmd [m/s]"), ("cmd_v_right_mps", "v_R cmd [m/s]"),
                    ("belt_v_left_mps", "v_L actual [m/s]"), ("belt_v_right_mps", "v_R actual [m/s]"))),
    ("icr", (("diag_icr_y_left_m", "y_ICRl EKF [m]"), ("diag_icr_y_right_m", "y_ICRr EKF [m]"),
             ("diag_icr_x_c_m", "x_ICR EKF [m]"), ("icr_fit_y_left_m", "y_ICRl fit [m]"),
             ("icr_fit_y_right_m", "y_ICRr fit [m]"), ("icr_fit_x_c_m", "x_ICR fit [m]"))),
    ("slip", (("slip_left", "slip L [-]"), ("slip_right", "slip R [-]"))),
    ("alpha_beta", (("diag_alpha_1", "α1 [-]"), ("diag_alpha_2", "α2 [-]"), ("diag_alpha_3", "α3 [-]"),
                    ("diag_beta_1", "β1 [m/s]"), ("diag_beta_2", "β2 [m/s]"), ("diag_beta_3", "β3 [rad/s]"))),
    ("estimate_error", (("ekf_error_x_m", "x̂ − x [m]"), ("ekf_error_y_m", "ŷ − y [m]"),
                        ("ekf_error_yaw_rad", "θ̂ − θ [rad]"))),
    ("fix_age", (("fix_age_s", "time since fix [s]"),)),
)
#: Series groups in the order of the time-series tabs, with their titles.
_SERIES_TITLES = {
    "speed": "speed [m/s]", "yaw_rate": "yaw rate [rad/s]", "belt_speed": "belt speeds [m/s]",
    "slip": "track slip [-]", "icr": "ICR estimate vs fit [m]", "alpha_beta": "ADRC α/β",
    "estimate_error": "EKF pose error", "fix_age": "navigation fix age [s]", "diag": "other diagnostics",
}
_GROUPED_COLUMNS = {col for _, cols in _SERIES_GROUPS for col, _ in cols}
# Diagnostics drawn in the 3D view rather than as time series.
_SPATIAL_DIAGNOSTICS = {"diag_ref_x_m", "diag_ref_y_m", "diag_ekf_x_m", "diag_ekf_y_m", "diag_ekf_yaw_rad"}
_MEASUREMENT_COLOR = (230, 40, 200)
_ESTIMATE_COLOR = (0, 200, 230)
_CONTACT_COLOR = (255, 120, 0)
#: Contact-force arrows are drawn this long per newton [m/N] (1 m per 2 kN).
CONTACT_ARROW_M_PER_N = 5e-4
#: The deformed terrain of a run is drawn in tiles of at most this many vertices per side
#: (:meth:`RerunLog.log_terrain_update`).
TERRAIN_TILE_SIDE = 32


@dataclass(frozen=True)
class VehicleGeometry:
    """Boxes drawn for the vehicle, in the body frame (x forward, y left, z up; origin at the hull centre).

    Attributes:
        hull_half_size_m: Hull box half extents (x, y, z) [m].
        track_half_length_m: Half length of each track box [m].
        track_half_width_m: Half width of each track box [m].
        gauge_m: Track centre-to-centre distance [m]; tracks are drawn at y = ±gauge/2.
        track_half_height_m: Half height of each track box [m]. Planar plants (z ≡ 0) are drawn lifted by this
            so the tracks stand on the ground.
        track_center_z_m: Height of the track box centres above the body origin [m].
        hull_center_z_m: Height of the hull box centre above the body origin [m].
        parts: The vehicle model's geoms (:class:`tracksim.physics.vehicle.VisualGeom`: ``kind``, ``size``,
            ``pos``, ``quat_wxyz``, ``rgba``); when given they are drawn instead of the three boxes, with a belt
            outline around each side's rollers and pads.
    """

    hull_half_size_m: tuple[float, float, float] = (1.2, 0.6, 0.3)
    track_half_length_m: float = 1.1
    track_half_width_m: float = 0.175
    gauge_m: float = 2.0
    track_half_height_m: float = 0.3
    track_center_z_m: float = 0.0
    hull_center_z_m: float = 0.0
    parts: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        if len(self.hull_half_size_m) != 3 or not all(h > 0 for h in self.hull_half_size_m):
            raise ValueError(f"hull_half_size_m: {self.hull_half_size_m!r} must be three values > 0")
        for key in ("track_half_length_m", "track_half_width_m", "gauge_m", "track_half_height_m"):
            if not getattr(self, key) > 0:
                raise ValueError(f"{key}: {getattr(self, key)!r} must be > 0")


def entity_name(controller: str) -> str:
    """Controller name usable as one entity-path part (:func:`tracksim.output.files.safe_name`)."""
    return safe_name(controller)


def run_entity(controller: str, run_index: int) -> str:
    """Entity-path suffix of one run: ``<controller>/run<k>``."""
    return f"{entity_name(controller)}/run{run_index}"


def run_root(controller: str, run_index: int) -> str:
    """Root of one run's entity subtree: ``/runs/<controller>/run<k>``."""
    return f"{RUNS_ROOT}/{run_entity(controller, run_index)}"


def belt_outline(parts: Sequence[Any], side_y_sign: float, samples: int = 16) -> npt.NDArray[np.float64]:
    """Closed loop (N, 3) around one side's rollers and pads in the body x–z plane: the belt as drawn [m].

    The convex hull of the circles of the rollers (cylinders) and pads (spheres) whose centre has y of sign
    ``side_y_sign``, at the mean y of those parts.
    """
    from scipy.spatial import ConvexHull

    circles = [(p.pos, p.size[0]) for p in parts if p.kind in ("cylinder", "sphere") and p.pos[1] * side_y_sign > 0]
    if not circles:
        return np.zeros((0, 3))
    angles = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    xz = np.concatenate([np.column_stack([c[0] + r * np.cos(angles), c[2] + r * np.sin(angles)]) for c, r in circles])
    loop = xz[ConvexHull(xz).vertices]
    loop = np.vstack([loop, loop[:1]])
    y = float(np.mean([c[1] for c, _ in circles]))
    return np.column_stack([loop[:, 0], np.full(len(loop), y), loop[:, 1]])


def new_fix_rows(traj: Trajectory) -> npt.NDArray[np.bool_]:
    """Rows at which a new navigation pose arrived (the held measurement changed; row 0 always)."""
    meas = np.column_stack([traj["meas_x_m"], traj["meas_y_m"], traj["meas_yaw_rad"]])
    if len(meas) == 0:
        return np.zeros(0, dtype=bool)
    return np.concatenate([[True], np.any(meas[1:] != meas[:-1], axis=1)])


def wxyz_to_xyzw(quat_wxyz: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Reorder quaternions from MuJoCo's (w, x, y, z) to Rerun's (x, y, z, w); works on (..., 4)."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return q[..., [1, 2, 3, 0]]


def yaw_to_xyzw(yaw_rad: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Quaternions (x, y, z, w) of rotations by ``yaw_rad`` [rad] about +z; shape (N, 4)."""
    half = 0.5 * np.asarray(yaw_rad, dtype=np.float64)
    zeros = np.zeros_like(half)
    return np.stack([zeros, zeros, np.sin(half), np.cos(half)], axis=-1)


def triangle_vertex_normals(vertices: npt.ArrayLike, triangles: npt.ArrayLike) -> npt.NDArray[np.float32]:
    """Area-weighted unit vertex normals of a triangle mesh; shape (N, 3)."""
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    face = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    normals = np.zeros_like(v)
    for corner in range(3):
        np.add.at(normals, t[:, corner], face)
    norm = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(norm > 0, normals / np.where(norm > 0, norm, 1.0), np.array([0.0, 0.0, 1.0]))
    return normals.astype(np.float32)


class GroundHeight:
    """Ground height z(x, y) [m] sampled from terrain mesh vertices (bilinear on a regular grid, else nearest)."""

    def __init__(self, vertices: npt.ArrayLike) -> None:
        v = np.asarray(vertices, dtype=np.float64)
        self._grid = None
        self._tree = None
        xs, ys = np.unique(v[:, 0]), np.unique(v[:, 1])
        if len(xs) >= 2 and len(ys) >= 2 and len(xs) * len(ys) == len(v):
            from scipy.interpolate import RegularGridInterpolator

            order = np.lexsort((v[:, 0], v[:, 1]))  # row-major: y slow, x fast
            z = v[order, 2].reshape(len(ys), len(xs))
            self._grid = RegularGridInterpolator((ys, xs), z, bounds_error=False, fill_value=None)
        else:
            from scipy.spatial import cKDTree

            self._tree = cKDTree(v[:, :2])
            self._z = v[:, 2]

    def __call__(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Heights [m] at the points (x_m, y_m) [m]."""
        x = np.asarray(x_m, dtype=np.float64)
        y = np.asarray(y_m, dtype=np.float64)
        if self._grid is not None:
            return np.asarray(self._grid(np.stack([y, x], axis=-1)), dtype=np.float64)
        assert self._tree is not None   # the mesh case
        _, idx = self._tree.query(np.stack([x, y], axis=-1))
        return self._z[idx]


def auto_stride(terrain: Any, max_vertices_per_side: int = MAX_MESH_SIDE) -> int:
    """Smallest grid stride that keeps a Terrain's drawn mesh within ``max_vertices_per_side`` per side."""
    shape = getattr(terrain, "heights_m", np.zeros((2, 2))).shape
    return max(1, -(-max(shape) // max_vertices_per_side))


def _terrain_arrays(terrain: Any, stride: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(vertices, triangles, vertex colours or None) from a Terrain or a (V, T[, C]) tuple."""
    if terrain is None:
        raise ValueError("terrain: None")
    if isinstance(terrain, tuple | list):
        if len(terrain) not in (2, 3):
            raise ValueError(f"terrain: tuple of {len(terrain)} arrays, expected (vertices, triangles[, colors])")
        colors = np.asarray(terrain[2], dtype=np.uint8) if len(terrain) == 3 and terrain[2] is not None else None
        return np.asarray(terrain[0], dtype=np.float32), np.asarray(terrain[1], dtype=np.uint32), colors
    from tracksim.physics.terrain import terrain_mesh

    vertices, triangles, colors = terrain_mesh(terrain, stride if stride is not None else auto_stride(terrain))
    return np.asarray(vertices, np.float32), np.asarray(triangles, np.uint32), np.asarray(colors, np.uint8)


def _strided_count(n: int, stride: int) -> int:
    """Vertices per axis that ``terrain_mesh`` keeps of ``n`` at ``stride`` (every stride-th, plus the last)."""
    return len(range(0, n, stride)) + (1 if (n - 1) % stride else 0)


def _tiles(nrow: int, ncol: int, side: int) -> list[tuple[str, slice, slice]]:
    """Tiles ("i_j", row slice, column slice) of at most ``side`` vertices per side covering an nrow × ncol vertex
    grid; neighbouring tiles share their edge row or column, so the tiled mesh has no gaps."""
    step = side - 1
    return [(f"{i}_{j}", slice(r0, min(r0 + side, nrow)), slice(c0, min(c0 + side, ncol)))
            for i, r0 in enumerate(range(0, max(nrow - 1, 1), step))
            for j, c0 in enumerate(range(0, max(ncol - 1, 1), step))]


def _grid_triangles(nrow: int, ncol: int) -> npt.NDArray[np.uint32]:
    """Triangles of a row-major nrow × ncol vertex grid, split and wound as ``terrain_mesh`` does."""
    ids = np.arange(nrow * ncol, dtype=np.uint32).reshape(nrow, ncol)
    a, b, c, d = ids[:-1, :-1], ids[:-1, 1:], ids[1:, :-1], ids[1:, 1:]
    return np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])


def _shade(rgb: tuple[int, int, int], index: int, count: int) -> list[int]:
    """Distinct shades of one controller colour for the series of one entity (darker → lighter)."""
    if count <= 1:
        return list(rgb)
    f = -0.45 + 0.9 * index / (count - 1)  # < 0 darkens, > 0 lightens
    c = np.asarray(rgb, dtype=np.float64)
    out = c + (255.0 - c) * f if f > 0 else c * (1.0 + f)
    return [int(round(v)) for v in np.clip(out, 0, 255)]


def _packed(rgb: Sequence[int]) -> int:
    """0xRRGGBBAA (opaque): Rerun converts packed colours much faster than lists."""
    r, g, b = (int(c) for c in rgb[:3])
    return (r << 24) | (g << 16) | (b << 8) | 0xFF


def _duration_index(t_s: npt.ArrayLike) -> np.ndarray:
    """Times [s] as ``timedelta64[ns]``, rounded (Rerun's float path truncates: 4.1 s -> 4 099 999 999 ns)."""
    return np.rint(np.asarray(t_s, dtype=np.float64) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _component_batches(entity: Any) -> list[Any]:
    """What ``rr.log`` extracts from an archetype or an iterable of component batches (Arrow-converted)."""
    as_batches = getattr(entity, "as_component_batches", None)
    return list(as_batches()) if as_batches is not None else list(entity)


class _RecordedBlueprint:
    """A blueprint converted to Arrow once, replayed into the blueprint store of every new recording.

    Building the default blueprint's ~30 archetypes costs ≈ 2 ms of Python per recording, the largest part of
    opening a log; the converted component batches are immutable and can be logged again as they are. This relies on
    the "BlueprintLike" protocol of rerun 0.41 (``to_blueprint()`` returning an object whose ``_log_to_stream(stream)``
    calls ``stream.log``); :func:`_session_blueprint` falls back to the plain blueprint if that changes.
    """

    def __init__(self, blueprint: Any) -> None:
        self._calls: list[tuple[str, list[Any], bool]] = []
        blueprint.to_blueprint()._log_to_stream(self)

    def log(self, entity_path: str, entity: Any, *extra: Any, static: bool = False) -> None:
        """Record one ``stream.log`` call of the blueprint (same argument handling as ``rr.log``)."""
        batches = _component_batches(entity)
        for more in extra:
            batches.extend(_component_batches(more))
        self._calls.append((entity_path, batches, static))

    def to_blueprint(self) -> _RecordedBlueprint:
        return self

    def _log_to_stream(self, stream: Any) -> None:
        for entity_path, batches, static in self._calls:
            stream.log(entity_path, batches, static=static)


_RECORDED_BLUEPRINT: _RecordedBlueprint | None = None
# Static archetypes already converted to Arrow, by value (see RerunLog._static); a few entries per controller colour.
_STATIC_BATCHES: dict[tuple[Any, ...], list[Any]] = {}


def _session_blueprint() -> Any:
    """The default blueprint for a new recording: recorded once per process, else built afresh."""
    global _RECORDED_BLUEPRINT  # noqa: PLW0603 - a per-process cache of immutable Arrow data
    if _RECORDED_BLUEPRINT is None:
        try:
            _RECORDED_BLUEPRINT = _RecordedBlueprint(default_blueprint())
        except Exception as exc:  # noqa: BLE001 - a changed rerun internal must not stop logging
            logger.debug("rerun: cannot pre-convert the blueprint (%s); building it per recording", exc)
            return default_blueprint()
    return _RECORDED_BLUEPRINT


def _decimate_by_distance(xyz: np.ndarray, min_spacing_m: float) -> np.ndarray:
    """Indices of samples at least ``min_spacing_m`` apart along the trail (first and last always kept)."""
    n = len(xyz)
    if n <= 2 or min_spacing_m <= 0:
        return np.arange(n)
    step = np.linalg.norm(np.diff(xyz[:, :2], axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(step)])
    bins = np.floor(arc / min_spacing_m).astype(np.int64)
    keep = np.flatnonzero(np.diff(bins, prepend=-1) > 0)
    if keep[-1] != n - 1:
        keep = np.append(keep, n - 1)
    return keep


class RerunLog:
    """A Rerun recording of one tracksim session (context manager).

    Args:
        mode: ``"save"`` writes ``out_dir/recording.rrd``; ``"spawn"`` starts a viewer and also saves (falls back to
            saving only, with a one-line warning, when no display or viewer is available); ``"connect"`` streams
            to ``url`` over gRPC and also saves; ``"off"`` does nothing and imports nothing.
        out_dir: Directory of the ``.rrd`` file (created). Required for ``"save"``; optional for the others.
        url: gRPC URL for ``"connect"`` (default ``rerun+http://127.0.0.1:9876/proxy``).
        application_id: Rerun application id.
        recording_name: Human-readable recording name shown by the viewer.
        recording_id: Stable recording id (default: a fresh UUID), lets files of one session be merged.
        trail_spacing_m: Minimum spacing of trail vertices [m]; trails are decimated by distance.
        spawn_port: Port of the spawned viewer.

    Raises:
        ValueError: Unknown mode, or ``"save"`` without ``out_dir``.
    """

    def __init__(
        self,
        mode: RerunMode,
        out_dir: FsPath | str | None,
        url: str | None = None,
        application_id: str = "tracksim",
        recording_name: str = "tracksim",
        *,
        recording_id: str | None = None,
        trail_spacing_m: float = 0.05,
        spawn_port: int = 9876,
    ) -> None:
        if mode not in ("save", "spawn", "connect", "off"):
            raise ValueError(f"mode: {mode!r} must be one of 'save', 'spawn', 'connect', 'off'")
        if mode == "save" and out_dir is None:
            raise ValueError("out_dir: None, but mode 'save' needs a directory for recording.rrd")
        if trail_spacing_m < 0:
            raise ValueError(f"trail_spacing_m: {trail_spacing_m!r} must be >= 0")
        self.mode: RerunMode = mode
        self.application_id = application_id
        self.trail_spacing_m = float(trail_spacing_m)
        self.rrd_path: FsPath | None = None
        self.sinks: list[str] = []
        self._vehicle = VehicleGeometry()
        self._ground: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
        self._closed = False
        self._terrain: Any = None
        self._terrain_stride: int | None = None
        # (controller, run index) of every logged run, and the runs with a deformed terrain, for the blueprint.
        self._runs: list[tuple[str, int]] = []
        self._deformed: set[tuple[str, int]] = set()
        # Where the 3D views look (the course, from log_scene) and the longest run [s] (the plots' time range).
        self._view: CourseView | None = None
        self._end_time_s = 0.0
        # The last logged deformed-terrain vertices of each run (its tiles are logged again only where they change).
        self._terrain_last: dict[tuple[str, int], np.ndarray] = {}
        self._rr: Any = None
        self._rec: rr.RecordingStream | None = None
        if mode == "off":
            return

        # No analytics opt-in prompt: the SDK starts a spawned viewer with RERUN_APP_ONLY=true itself, and
        # nothing here runs the interactive CLI. (Setting RERUN_APP_ONLY in *this* process breaks `import rerun`
        # in 0.41: ImportError from rerun_bindings.)
        import rerun as rr_module

        self._rr = rr_module
        self._rec = rr_module.RecordingStream(application_id, recording_id=recording_id or uuid.uuid4().hex)
        blueprint = _session_blueprint()
        if out_dir is not None:
            FsPath(out_dir).mkdir(parents=True, exist_ok=True)
            self.rrd_path = FsPath(out_dir) / RRD_FILE_NAME
        self._open_sinks(mode, url, blueprint, spawn_port)
        self._rec.send_recording_name(recording_name)
        # At the root: the 3D views show /world and /runs together.
        self._rec.log("/", rr_module.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    # ------------------------------------------------------------------ sinks

    def _open_sinks(self, mode: RerunMode, url: str | None, blueprint: Any, spawn_port: int) -> None:
        rr_module, rec = self._rr, self._rec
        assert rec is not None
        if mode == "spawn":
            viewer_url = self._try_spawn(spawn_port)
            if viewer_url is None:
                if self.rrd_path is None:
                    # Nothing to save into: keep logging a no-op rather than buffering in memory forever.
                    self.mode = "off"
                    rec.disconnect()
                    self._rec = None
                    return
            else:
                url = viewer_url
        sinks: list[Any] = []
        if self.rrd_path is not None:
            sinks.append(rr_module.FileSink(str(self.rrd_path)))
            self.sinks.append(f"file:{self.rrd_path}")
        if url is not None or mode == "connect":
            sinks.append(rr_module.GrpcSink(url))
            self.sinks.append(f"grpc:{url or 'default'}")
        rec.set_sinks(*sinks, default_blueprint=blueprint)

    def _try_spawn(self, port: int) -> str | None:
        """Start a viewer; return its gRPC URL, or None (with a one-line warning) if that cannot work here."""
        reason = ""
        if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            reason = "no DISPLAY or WAYLAND_DISPLAY"
        exe = shutil.which("rerun") or str(FsPath(sys.executable).with_name("rerun"))
        if not reason and not FsPath(exe).exists():
            reason = "no rerun executable"
        if not reason:
            try:
                self._rr.spawn(port=port, connect=False, executable_path=exe, recording=self._rec)
                return f"rerun+http://127.0.0.1:{port}/proxy"
            except Exception as exc:  # noqa: BLE001 - any failure means: fall back to the file
                reason = f"{type(exc).__name__}: {exc}".splitlines()[0]
        target = f"saving to {self.rrd_path}" if self.rrd_path else "logging off (no out_dir)"
        logger.warning("rerun: cannot spawn a viewer (%s); %s", reason, target)
        return None

    # ------------------------------------------------------------------ context manager / lifetime

    @property
    def enabled(self) -> bool:
        """True while logging goes somewhere (not ``"off"``, not closed)."""
        return self._rec is not None and not self._closed

    def __enter__(self) -> RerunLog:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        """Flush and finalise all sinks (writes the .rrd footer). Idempotent; safe in ``finally:``."""
        if self._closed:
            return
        self._closed = True
        if self._rec is None:
            return
        try:
            if self._runs:
                self._rec.send_blueprint(runs_blueprint(self._runs, self._deformed, view=self._view,
                                                        end_time_s=self._end_time_s or None), make_active=True,
                                         make_default=True)
            self._rec.flush(timeout_sec=10.0)
        except Exception as exc:  # noqa: BLE001 - still finalise the file
            logger.warning("rerun: flush failed (%s)", exc)
        finally:
            self._rec.disconnect()

    def _active(self) -> bool:
        """False in mode "off" (calls are no-ops); raises once closed, so late logging is not silently lost."""
        if self._closed:
            raise RuntimeError("RerunLog is closed")
        return self._rec is not None

    def _require(self) -> tuple[Any, Any]:
        return self._rr, self._rec

    # ------------------------------------------------------------------ scene

    def log_scene(
        self,
        path: Course,
        terrain: Terrain | MeshArrays | None = None,
        vehicle: VehicleGeometry | None = None,
        *,
        terrain_stride: int | None = None,
    ) -> None:
        """Log the static scene: terrain mesh, reference path, and the vehicle geometry used by later runs.

        Args:
            path: Reference path with ``.points_xy`` (M, 2) [m].
            terrain: A :class:`tracksim.physics.terrain.Terrain`, or a tuple (vertices (N, 3) [m], triangles (M, 3),
                vertex colours (N, 3) uint8 or None), or None (flat ground at z = 0).
            vehicle: Geometry of the drawn vehicle boxes (default :class:`VehicleGeometry`).
            terrain_stride: Grid stride of a Terrain's mesh (default: :func:`auto_stride`). Lines are lifted onto
                the exact surface (``Terrain.height_at``) whatever the stride.
        """
        if vehicle is not None:
            self._vehicle = vehicle
        if terrain is not None:
            self._terrain, self._terrain_stride = terrain, terrain_stride
            vertices, triangles, colors = _terrain_arrays(terrain, terrain_stride)
            self._ground = terrain.height_at if hasattr(terrain, "height_at") else GroundHeight(vertices)
        if not self._active():
            return
        rr_module, rec = self._require()
        if terrain is not None:
            rec.log(
                "/world/terrain",
                rr_module.Mesh3D(
                    vertex_positions=vertices,
                    triangle_indices=triangles,
                    vertex_normals=triangle_vertex_normals(vertices, triangles),
                    vertex_colors=colors,
                    albedo_factor=None if colors is not None else [150, 130, 100],
                ),
                static=True,
            )
        xy = np.asarray(path.points_xy, dtype=np.float64)
        if len(xy) >= 2:
            self._view = CourseView.of(self._lift(xy))
            rec.log(
                "/world/path",
                rr_module.LineStrips3D([self._lift(xy)], radii=0.04, colors=[_PATH_COLOR], labels=["path"]),
                static=True,
            )

    def _ground_z(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self._ground is None:
            return np.zeros_like(np.asarray(x, dtype=np.float64))
        return np.asarray(self._ground(x, y), dtype=np.float64)

    def _lift(self, xy: np.ndarray) -> np.ndarray:
        """(N, 3) points on the ground (terrain or z = 0) plus a small lift [m]."""
        return np.column_stack([xy[:, 0], xy[:, 1], self._ground_z(xy[:, 0], xy[:, 1]) + _LINE_LIFT_M])

    # ------------------------------------------------------------------ runs

    def log_run(self, result: RunResult, *, events: bool = True) -> None:
        """Log one run columnar: vehicle pose, reference point, trail, time series, and start/end events.

        Args:
            result: The run (any trajectory length, including empty).
            events: Also log "run start" and "run end (status, reason)" to ``/events/<controller>``.
        """
        if not self._active():
            return
        rr_module, rec = self._require()
        traj = result.trajectory
        name = run_entity(result.controller, result.run_index)
        root = run_root(result.controller, result.run_index)
        if (result.controller, result.run_index) not in self._runs:
            self._runs.append((result.controller, result.run_index))
        color = controller_color(result.controller)
        n = len(traj)
        t = np.asarray(traj["time_s"], dtype=np.float64) if "time_s" in traj else np.zeros(n)
        if n:
            self._end_time_s = max(self._end_time_s, float(t[-1]))
        # One time column for every entity whose rows are all finite (the usual case): converted once.
        index = [rr_module.TimeColumn(TIMELINE, duration=_duration_index(t))]
        if n and all(c in traj for c in ("x_m", "y_m")):
            self._log_vehicle(rr_module, rec, root, color, traj, t, index)
            self._log_trail(rr_module, rec, root, color, traj, t)
        if n:
            self._log_reference(rr_module, rec, root, color, traj, t, index)
            self._log_measurement(rr_module, rec, root, traj, t)
            self._log_estimate(rr_module, rec, root, traj, t, index)
            self._log_series(rr_module, rec, result, root, color, self._derived_columns(traj), index)
        for time_s, heights_m in result.terrain_updates:
            self.log_terrain_update(result.controller, result.run_index, time_s, heights_m)
        contacts = result.contacts
        if contacts is not None:
            self.log_contacts(result.controller, result.run_index, *contacts)
        if events:
            text = f"{name}: {result.status}"
            if result.time_to_finish_s is not None:
                text += f" at {result.time_to_finish_s:.2f} s"
            if result.reason:
                text += f" ({result.reason})"
            level = "info" if result.status == "finished" else ("warn" if result.status == "timeout" else "error")
            # Start and end in one send_columns call (two rows), as two log_event calls would write them.
            self._send_events(entity_name(result.controller),
                              [float(t[0]) if n else 0.0, float(t[-1]) if n else 0.0],
                              [f"{name}: start (seed {result.seed})", text], ["info", level])

    def _derived_columns(self, traj: Trajectory) -> Trajectory:
        """``traj`` plus the series computed for the log: per-track slip, EKF pose error, time since the last fix,
        and the windowed ICR fit from truth (:func:`tracksim.core.analysis.icr_fit`)."""
        cols = dict(traj.columns)
        # The ICRs fitted from truth over a window, where observable, instead of the per-sample quotient.
        cols |= {f"icr_fit_{key[4:]}": values for key, values in icr_fit(traj).items()}
        if all(c in traj for c in ("v_x_mps", "omega_radps", "belt_v_left_mps", "belt_v_right_mps")):
            cols["slip_left"], cols["slip_right"] = track_slip(traj, self._vehicle.gauge_m)
        if all(c in traj for c in ("diag_ekf_x_m", "diag_ekf_y_m", "diag_ekf_yaw_rad", "x_m", "y_m", "yaw_rad")):
            cols["ekf_error_x_m"] = traj["diag_ekf_x_m"] - traj["x_m"]
            cols["ekf_error_y_m"] = traj["diag_ekf_y_m"] - traj["y_m"]
            cols["ekf_error_yaw_rad"] = np.angle(np.exp(1j * (traj["diag_ekf_yaw_rad"] - traj["yaw_rad"])))
        if all(c in traj for c in ("meas_x_m", "meas_y_m", "meas_yaw_rad", "time_s")):
            t = np.asarray(traj["time_s"], float)
            last_fix = np.maximum.accumulate(np.where(new_fix_rows(traj), np.arange(len(t)), 0))
            cols["fix_age_s"] = t - t[last_fix]
        return Trajectory(cols)

    def _log_measurement(self, rr_module: Any, rec: Any, root: str, traj: Trajectory, t: np.ndarray) -> None:
        """Each navigation fix as a point at its arrival time; the 3D view keeps the points up to the cursor."""
        if not all(c in traj for c in ("meas_x_m", "meas_y_m", "meas_yaw_rad")):
            return
        rows = new_fix_rows(traj) & np.isfinite(traj["meas_x_m"]) & np.isfinite(traj["meas_y_m"])
        if not rows.any():
            return
        xy = np.column_stack([traj["meas_x_m"][rows], traj["meas_y_m"][rows]])
        entity = f"{root}/measurement"
        rec.log(entity, self._static(("measurement",), lambda: rr_module.Points3D.from_fields(
            colors=[_MEASUREMENT_COLOR], radii=[0.06])), static=True)
        rec.send_columns(entity, indexes=[rr_module.TimeColumn(TIMELINE, duration=_duration_index(t[rows]))],
                         columns=rr_module.Points3D.columns(positions=self._lift(xy) + [0.0, 0.0, 0.02]))

    def _log_estimate(self, rr_module: Any, rec: Any, root: str, traj: Trajectory, t: np.ndarray,
                      index: list[Any]) -> None:
        """The EKF's pose estimate as a moving arrow (pose-measured EKFs: HBZ's ICR EKF, ADRC's disturbance EKF)."""
        if not all(c in traj for c in ("diag_ekf_x_m", "diag_ekf_y_m", "diag_ekf_yaw_rad")):
            return
        pose = np.column_stack([traj["diag_ekf_x_m"], traj["diag_ekf_y_m"], traj["diag_ekf_yaw_rad"]])
        finite = np.all(np.isfinite(pose), axis=1)
        if not finite.any():
            return
        entity = f"{root}/estimate"
        rec.send_columns(entity, indexes=self._rows(rr_module, t, finite, index),
                         columns=rr_module.Transform3D.columns(translation=self._lift(pose[finite, :2]),
                                                               quaternion=yaw_to_xyzw(pose[finite, 2])))
        rec.log(f"{entity}/arrow", self._static(("estimate",), lambda: rr_module.Arrows3D(
            origins=[[0.0, 0.0, 0.05]], vectors=[[1.5, 0.0, 0.0]], radii=[0.04], colors=[_ESTIMATE_COLOR],
            labels=["EKF"])), static=True)

    def log_contacts(self, controller: str, run_index: int, times_s: npt.ArrayLike, points_m: Sequence[Any],
                     forces_n: Sequence[Any]) -> None:
        """Pad contact forces of one run as arrows at their contact points (world frame).

        Args:
            controller, run_index: The run.
            times_s: (T,) sample times [s].
            points_m: T arrays (n_i, 3) of contact points [m].
            forces_n: T arrays (n_i, 3) of contact forces on the vehicle [N]; drawn at
                :data:`CONTACT_ARROW_M_PER_N`.
        """
        if not self._active():
            return
        rr_module, rec = self._require()
        counts = np.array([len(p) for p in points_m], dtype=np.int64)
        if counts.sum() == 0:
            return
        origins = np.concatenate([np.asarray(p, float).reshape(-1, 3) for p in points_m])
        vectors = np.concatenate([np.asarray(f, float).reshape(-1, 3) for f in forces_n]) * CONTACT_ARROW_M_PER_N
        entity = f"{run_root(controller, run_index)}/contacts"
        rec.log(entity, self._static(("contacts",), lambda: rr_module.Arrows3D.from_fields(
            colors=[_CONTACT_COLOR], radii=[0.02])), static=True)
        rec.send_columns(entity, indexes=[rr_module.TimeColumn(TIMELINE, duration=_duration_index(times_s))],
                         columns=rr_module.Arrows3D.columns(origins=origins, vectors=vectors).partition(lengths=counts))

    def log_terrain_update(self, controller: str, run_index: int, time_s: float, heights_m: npt.ArrayLike) -> None:
        """The terrain of one run after the soil deformed, at ``time_s`` [s] (the hook of a deformable terrain).

        ``heights_m`` (nrow, ncol) [m] are the vertex heights on the grid of the scene's terrain (the
        ``heights_m`` layout of :class:`tracksim.physics.terrain.Terrain`). The run's terrain is the decimated mesh
        cut into tiles of at most :data:`TERRAIN_TILE_SIDE` vertices per side that share their edges,
        ``<run>/terrain/<i>_<j>`` (tile row i along y, column j along x); triangles and colours are static, the
        vertex positions temporal: every tile at the run's first update (and the undeformed heights at t = 0 if
        that update is later), then only the tiles whose heights changed since the run's previous update. That
        run's 3D views hide the shared undeformed terrain. A changed tile costs 12 bytes per vertex (12 kB at 32²):
        call this about once per simulated second, not every step.

        Raises:
            ValueError: no terrain in the scene (:meth:`log_scene`) or heights of another shape.
        """
        if not self._active():
            return
        if self._terrain is None or not hasattr(self._terrain, "heights_m"):
            raise ValueError("log_terrain_update: the scene has no grid terrain (call log_scene with a Terrain first)")
        heights = np.asarray(heights_m, dtype=np.float64)
        if heights.shape != self._terrain.heights_m.shape:
            raise ValueError(f"heights_m: shape {heights.shape}, the terrain grid is {self._terrain.heights_m.shape}")
        import dataclasses

        rr_module, rec = self._require()
        root = f"{run_root(controller, run_index)}/terrain"
        stride = self._terrain_stride if self._terrain_stride is not None else auto_stride(self._terrain)
        nrow, ncol = heights.shape
        shape = (_strided_count(nrow, stride), _strided_count(ncol, stride))
        vertices = _terrain_arrays(dataclasses.replace(self._terrain, heights_m=heights), stride)[0].reshape(
            *shape, 3)
        key = (controller, run_index)
        tiles = _tiles(*shape, TERRAIN_TILE_SIDE)
        previous = self._terrain_last.get(key)
        if previous is None:
            self._deformed.add(key)
            base, _, colors = _terrain_arrays(self._terrain, stride)
            assert colors is not None   # a Terrain's vertices have colours
            base, colors = base.reshape(*shape, 3), colors.reshape(*shape, 3)
            for name, rows, cols in tiles:
                tile = base[rows, cols]
                rec.log(f"{root}/{name}", rr_module.Mesh3D.from_fields(
                    triangle_indices=_grid_triangles(*tile.shape[:2]), vertex_colors=colors[rows, cols].reshape(-1, 3)),
                    static=True)
            if time_s > 0.0:        # a run that starts on rutted soil logs its own t = 0 heights
                rec.set_time(TIMELINE, duration=np.timedelta64(0, "ns"))
                for name, rows, cols in tiles:
                    rec.log(f"{root}/{name}", rr_module.Mesh3D.from_fields(
                        vertex_positions=base[rows, cols].reshape(-1, 3)))
                previous = base
        rec.set_time(TIMELINE, duration=_duration_index([time_s])[0])
        for name, rows, cols in tiles:
            if previous is None or not np.array_equal(vertices[rows, cols, 2], previous[rows, cols, 2]):
                rec.log(f"{root}/{name}", rr_module.Mesh3D.from_fields(
                    vertex_positions=vertices[rows, cols].reshape(-1, 3)))
        rec.reset_time()
        self._terrain_last[key] = vertices

    @staticmethod
    def _static(key: tuple[Any, ...], make: Callable[[], Any]) -> list[Any]:
        """Arrow batches of a static archetype, converted once per key and process (a controller's style, a geometry).

        Converting a small archetype costs 0.05–0.15 ms of Python, more than logging the converted batches again.
        """
        batches = _STATIC_BATCHES.get(key)
        if batches is None:
            batches = _STATIC_BATCHES[key] = _component_batches(make())
        return batches

    def _rows(self, rr_module: Any, t: np.ndarray, finite: np.ndarray, index: list[Any]) -> list[Any]:
        """The time column of the finite rows: the shared one when every row is finite."""
        return index if finite.all() else [rr_module.TimeColumn(TIMELINE, duration=_duration_index(t[finite]))]

    def _pose_xyz_quat(self, traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
        x, y = np.asarray(traj["x_m"], np.float64), np.asarray(traj["y_m"], np.float64)
        z = np.asarray(traj["z_m"], np.float64) if "z_m" in traj else np.zeros_like(x)
        if not np.any(z):  # planar plant: stand the tracks on the ground
            z = self._ground_z(x, y) + self._vehicle.track_half_height_m - self._vehicle.track_center_z_m
        quat = None
        if all(c in traj for c in ("quat_w", "quat_x", "quat_y", "quat_z")):
            # MuJoCo order (w, x, y, z) -> Rerun order (x, y, z, w).
            xyzw = np.column_stack([traj["quat_x"], traj["quat_y"], traj["quat_z"], traj["quat_w"]])
            norms = np.linalg.norm(xyzw, axis=1)
            if np.all(np.isfinite(norms)) and np.all(norms > 0.5):
                quat = xyzw / norms[:, None]
        if quat is None:
            yaw = np.asarray(traj["yaw_rad"], np.float64) if "yaw_rad" in traj else np.zeros_like(x)
            quat = yaw_to_xyzw(yaw)
        return np.column_stack([x, y, z]), quat

    def _log_vehicle(self, rr_module: Any, rec: Any, root: str, color: tuple[int, int, int], traj: Trajectory,
                     t: np.ndarray, index: list[Any]) -> None:
        base = f"{root}/vehicle"
        pos, quat = self._pose_xyz_quat(traj)
        finite = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(quat), axis=1)
        rec.send_columns(
            base,
            indexes=self._rows(rr_module, t, finite, index),
            columns=rr_module.Transform3D.columns(translation=pos[finite], quaternion=quat[finite]),
        )
        g = self._vehicle
        solid = rr_module.components.FillMode.Solid
        if g.parts:
            for entity, make in self._part_archetypes(rr_module, g, color).items():
                rec.log(f"{base}/{entity}", self._static(("part", entity, g, color), make), static=True)
            return
        rec.log(f"{base}/hull", self._static(("hull", g, color), lambda: rr_module.Boxes3D(
            half_sizes=[g.hull_half_size_m], centers=[[0.0, 0.0, g.hull_center_z_m]], colors=[color],
            fill_mode=solid)), static=True)
        half = [g.track_half_length_m, g.track_half_width_m, g.track_half_height_m]
        for side, sign in (("left", 1.0), ("right", -1.0)):
            rec.log(f"{base}/track_{side}", self._static(("track", g, side), functools.partial(
                rr_module.Boxes3D, half_sizes=[half], centers=[[0.0, sign * g.gauge_m / 2, g.track_center_z_m]],
                colors=[_TRACK_COLOR], fill_mode=solid)), static=True)

    @staticmethod
    def _part_archetypes(rr_module: Any, g: VehicleGeometry, color: tuple[int, int, int]) -> dict[str, Any]:
        """Factories of the static archetypes drawing the model's geoms: hull (in the controller's colour),
        rollers, pads and the belt outlines."""
        def rgb(part: Any) -> list[int]:
            return [int(round(255 * c)) for c in part.rgba[:3]]

        boxes = [p for p in g.parts if p.kind == "box"]
        cylinders = [p for p in g.parts if p.kind == "cylinder"]
        spheres = [p for p in g.parts if p.kind == "sphere"]
        solid = rr_module.components.FillMode.Solid
        out: dict[str, Any] = {}
        if boxes:
            out["hull"] = lambda: rr_module.Boxes3D(
                half_sizes=[p.size for p in boxes], centers=[p.pos for p in boxes],
                quaternions=[wxyz_to_xyzw(p.quat_wxyz) for p in boxes], colors=[color] * len(boxes), fill_mode=solid)
        if cylinders:
            out["rollers"] = lambda: rr_module.Cylinders3D(
                lengths=[2.0 * p.size[1] for p in cylinders], radii=[p.size[0] for p in cylinders],
                centers=[p.pos for p in cylinders], quaternions=[wxyz_to_xyzw(p.quat_wxyz) for p in cylinders],
                colors=[rgb(p) for p in cylinders], fill_mode=solid)
        if spheres:
            out["pads"] = lambda: rr_module.Ellipsoids3D(
                half_sizes=[[p.size[0]] * 3 for p in spheres], centers=[p.pos for p in spheres],
                colors=[rgb(p) for p in spheres], fill_mode=solid)
        loops = [belt_outline(g.parts, sign) for sign in (1.0, -1.0)]
        loops = [loop for loop in loops if len(loop)]
        if loops:
            out["belts"] = lambda: rr_module.LineStrips3D(loops, radii=[0.025], colors=[_TRACK_COLOR])
        return out

    def _log_trail(self, rr_module: Any, rec: Any, root: str, color: tuple[int, int, int], traj: Trajectory,
                   t: np.ndarray) -> None:
        xy = np.column_stack([traj["x_m"], traj["y_m"]]).astype(np.float64)
        z = np.asarray(traj["z_m"], np.float64) if "z_m" in traj else np.zeros(len(xy))
        finite = np.all(np.isfinite(xy), axis=1) & np.isfinite(z)
        xy, z, tf = xy[finite], z[finite], t[finite]
        if len(xy) < 2:
            return
        pts = self._lift(xy)
        if self._ground is None and np.any(z):
            # 3D plant without a known terrain: draw the trail under the tracks instead of at z = 0.
            g = self._vehicle
            pts[:, 2] = z - g.track_half_height_m + g.track_center_z_m + _LINE_LIFT_M
        keep = _decimate_by_distance(pts, self.trail_spacing_m)
        if len(keep) < 2:
            return
        segments = np.stack([pts[keep[:-1]], pts[keep[1:]]], axis=1)
        entity = f"{root}/trail"
        rec.log(entity, self._static(("trail", color), lambda: rr_module.LineStrips3D.from_fields(
            colors=[color], radii=[0.03])), static=True)
        rec.send_columns(entity, indexes=[rr_module.TimeColumn(TIMELINE, duration=_duration_index(tf[keep[1:]]))],
                         columns=rr_module.LineStrips3D.columns(strips=segments))

    def _log_reference(self, rr_module: Any, rec: Any, root: str, color: tuple[int, int, int], traj: Trajectory,
                       t: np.ndarray, index: list[Any]) -> None:
        if not ("diag_ref_x_m" in traj and "diag_ref_y_m" in traj):
            return
        xy = np.column_stack([traj["diag_ref_x_m"], traj["diag_ref_y_m"]]).astype(np.float64)
        finite = np.all(np.isfinite(xy), axis=1)
        if not np.any(finite):
            return
        base = f"{root}/reference"
        rec.send_columns(base, indexes=self._rows(rr_module, t, finite, index),
                         columns=rr_module.Transform3D.columns(translation=self._lift(xy[finite])))
        rec.log(f"{base}/point", self._static(("reference", color), lambda: rr_module.Points3D(
            [[0.0, 0.0, 0.0]], radii=[0.12], colors=[_shade(color, 2, 2)])), static=True)

    def _log_series(self, rr_module: Any, rec: Any, result: RunResult, root: str, color: tuple[int, int, int],
                    traj: Trajectory, index: list[Any]) -> None:
        label = f"{result.controller} run{result.run_index}"
        groups: list[tuple[str, list[tuple[str, str]]]] = []
        for group, cols in _SERIES_GROUPS:
            present = [(c, lab) for c, lab in cols if c in traj and np.any(np.isfinite(traj[c]))]
            if present:
                groups.append((f"{root}/plots/{group}", present))
        # The remaining diagnostics share one view anyway, so they share one entity too: one series each (their
        # legend toggles them) rather than an entity each, which would cost two chunks per diagnostic and run.
        other = [(col, col[5:]) for col in traj.names
                 if col.startswith("diag_") and col not in _GROUPED_COLUMNS and col not in _SPATIAL_DIAGNOSTICS
                 and np.any(np.isfinite(traj[col]))]
        if other:
            groups.append((f"{root}/plots/diag", other))
        for entity, present in groups:
            k = len(present)
            # Colours and widths depend only on the controller and the series count: converted once per process.
            style = self._static(("series", color, k), functools.partial(
                rr_module.SeriesLines.from_fields,
                colors=np.array([_packed(_shade(color, i, k)) for i in range(k)], np.uint32),
                widths=np.full(k, 1.5, np.float32)))
            labels = [f"{label} {lab}" for _, lab in present]
            names = _component_batches(rr_module.SeriesLines.from_fields(names=labels))
            rec.log(entity, names + style, static=True)
            values = (np.column_stack([traj[c] for c, _ in present]) if k > 1
                      else np.asarray(traj[present[0][0]]))
            rec.send_columns(entity, indexes=index,
                             columns=rr_module.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))

    # ------------------------------------------------------------------ events

    def log_event(self, text: str, level: str, time_s: float, controller: str | None = None) -> None:
        """Log a text event at ``time_s`` [s] on ``/events`` (or ``/events/<controller>``).

        Args:
            text: Message.
            level: ``"debug"``, ``"info"``, ``"warn"``, ``"error"`` (case-insensitive) or a Rerun level name.
            time_s: Simulation time of the event [s].
            controller: Controller the event belongs to, if any.
        """
        if not self._active():
            return
        self._send_events(None if controller is None else entity_name(controller), [float(time_s)], [text], [level])

    def _send_events(self, entity_part: str | None, times_s: Sequence[float], texts: Sequence[str],
                     levels: Sequence[str]) -> None:
        """TextLog rows at ``times_s`` [s] on ``/events`` or ``/events/<entity_part>``, in one call."""
        rr_module, rec = self._require()
        entity = "/events" if entity_part is None else f"/events/{entity_part}"
        rr_levels = [_LEVELS.get(level.lower(), level.upper()) for level in levels]
        rec.send_columns(entity, indexes=[rr_module.TimeColumn(TIMELINE, duration=_duration_index(times_s))],
                         columns=rr_module.TextLog.columns(text=list(texts), level=rr_levels))


@dataclass(frozen=True)
class CourseView:
    """Where the 3D views of the blueprint look: the course's start (the eye behind it, looking along the first
    tangent) and its bounding box [m].

    Attributes:
        start_m: First path point (x, y, z) [m].
        heading_rad: Direction of the path's first metre [rad].
        low_m, high_m: Corners (x, y, z) of the path's bounding box [m].
    """

    start_m: tuple[float, float, float]
    heading_rad: float
    low_m: tuple[float, float, float]
    high_m: tuple[float, float, float]

    @classmethod
    def of(cls, points_m: npt.ArrayLike) -> CourseView:
        """The view of a path given as (N, 3) points on the ground [m]."""
        p = np.asarray(points_m, dtype=np.float64)
        far = np.flatnonzero(np.hypot(*(p[:, :2] - p[0, :2]).T) >= 1.0)
        ahead = p[far[0]] if far.size else p[-1]
        heading = float(np.arctan2(ahead[1] - p[0, 1], ahead[0] - p[0, 0]))
        return cls(tuple(map(float, p[0])), heading, tuple(map(float, p.min(axis=0))),  # type: ignore[arg-type]
                   tuple(map(float, p.max(axis=0))))  # type: ignore[arg-type]

    def chase_eye(self, distance_m: float = 12.0, height_m: float = 6.0) -> tuple[list[float], list[float]]:
        """(eye position, look target) [m]: behind the start along the first tangent, looking at the start."""
        x, y, z = self.start_m
        back = (x - distance_m * np.cos(self.heading_rad), y - distance_m * np.sin(self.heading_rad))
        return [float(back[0]), float(back[1]), z + height_m], [x, y, z]

    def overview_eye(self) -> tuple[list[float], list[float]]:
        """(eye position, look target) [m]: the whole course from the south (−y), 50° above the horizon, far enough
        that its longer side fits a 3D view's field of view."""
        low, high = np.array(self.low_m), np.array(self.high_m)
        centre = 0.5 * (low + high)
        span = max(float(np.max(high[:2] - low[:2])), 10.0)
        distance = 1.4 * span
        eye = centre + distance * np.array([0.0, -np.cos(np.radians(50.0)), np.sin(np.radians(50.0))])
        return [float(v) for v in eye], [float(v) for v in centre]


def _eye(rrb: Any, position_target: tuple[list[float], list[float]] | None, tracking: str | None = None) -> Any:
    if position_target is None and tracking is None:
        return None
    position, target = position_target if position_target is not None else (None, None)
    return rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=position, look_target=target, eye_up=[0, 0, 1],
                             tracking_entity=tracking)


def _up_to_cursor() -> Any:
    import rerun.blueprint as rrb

    return rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                                end=rrb.TimeRangeBoundary.cursor_relative())


def default_blueprint() -> Any:
    """The layout before any run is known (a live viewer): 3D scene | every series | event log."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/", name="3D", time_ranges=_up_to_cursor(),
                              contents=["+ /world/**", f"+ {RUNS_ROOT}/**", f"- {RUNS_ROOT}/*/*/plots/**"]),
            rrb.Vertical(rrb.TimeSeriesView(origin=RUNS_ROOT, name="all series"),
                         rrb.TextLogView(origin="/events", name="events"), row_shares=[3, 1]),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def run_view_contents(runs: Sequence[tuple[str, int]], deformed: set[tuple[str, int]] | frozenset = frozenset()
                      ) -> list[str]:
    """Query of a 3D view showing the scene and these runs only (without their series; without the undeformed
    terrain if one of them deforms it)."""
    contents = ["+ /world/**"]
    for controller, k in runs:
        root = run_root(controller, k)
        contents += [f"+ {root}/**", f"- {root}/plots/**"]
    if any(run in deformed for run in runs):
        contents.append("- /world/terrain")
    return contents


def runs_blueprint(runs: Sequence[tuple[str, int]], deformed: set[tuple[str, int]] | frozenset = frozenset(),
                   *, view: CourseView | None = None, end_time_s: float | None = None, active_tab: int = 0) -> Any:
    """The layout of a finished session: 3D tabs, one per run and one per run index with every controller (the
    same seed), beside time-series views overlaying every run, over the event log.

    What it frames: a run's tab keeps its eye on that run's vehicle (``EyeControls3D.tracking_entity``), starting
    behind the course's start; a tab of every controller looks at the whole course; the plots open on the runs'
    time range, 0 … ``end_time_s``, without legends over the curves (each series is named on hover and coloured
    by its controller, as in 3D).

    Args:
        runs: (controller, run index) of each logged run, in order.
        deformed: The runs with a deformed terrain of their own.
        view: Where the course is (:class:`CourseView`), else the viewer's default eye.
        end_time_s: End of the longest run [s], else the viewer's default time range.
        active_tab: The 3D tab shown first (runs first, then the run indices with every controller).
    """
    import rerun.blueprint as rrb

    chase = view.chase_eye() if view is not None else None
    overview = view.overview_eye() if view is not None else None
    views = [rrb.Spatial3DView(origin="/", name=f"{c} run{k}", time_ranges=_up_to_cursor(),
                               contents=run_view_contents([(c, k)], deformed),
                               eye_controls=_eye(rrb, chase, f"{run_root(c, k)}/vehicle")) for c, k in runs]
    indices = sorted({k for _, k in runs})
    controllers = list(dict.fromkeys(c for c, _ in runs))
    if len(controllers) > 1:
        views += [rrb.Spatial3DView(origin="/", name=f"run{k}: all controllers", time_ranges=_up_to_cursor(),
                                    contents=run_view_contents([(c, j) for c, j in runs if j == k], deformed),
                                    eye_controls=_eye(rrb, overview))
                  for k in indices]
    axis_x = None
    if end_time_s is not None and end_time_s > 0:
        axis_x = rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
                                                       end=rrb.TimeRangeBoundary.absolute(seconds=end_time_s)))

    def series(group: str, title: str) -> Any:
        return rrb.TimeSeriesView(origin=RUNS_ROOT, name=title,
                                  contents=[f"+ {run_root(c, k)}/plots/{group}" for c, k in runs],
                                  axis_x=axis_x, plot_legend=rrb.PlotLegend(visible=False))

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Tabs(*views, active_tab=min(max(active_tab, 0), len(views) - 1)),
            rrb.Vertical(
                series("cross_track", "cross-track error y_e [m]"),
                series("heading_error", "heading error θ_e [rad]"),
                rrb.Tabs(*[series(group, title) for group, title in _SERIES_TITLES.items()]),
                rrb.TextLogView(origin="/events", name="events"),
                row_shares=[2, 2, 2, 1],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )
