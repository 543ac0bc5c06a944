"""The reference-path shapes of a scenario's ``[path]`` table, each a table that builds its own course.

A shape is one :class:`PathShape` subclass: its ``shape`` literal, its keys (with their ranges and docstrings) and
:meth:`PathShape.course`, which returns the :class:`tracksim.core.paths.Course`. **Adding a path shape is adding one
class here**: the scenario schema's ``[path]`` union (:data:`Path`) collects every subclass, in the order they are
defined, and the README's scenario reference is generated from it. A ``segments`` path is made of the course's own
segments, :class:`tracksim.core.paths.Straight` and :class:`tracksim.core.paths.Arc`.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import Discriminator, Field, Tag, model_validator

from tracksim.core.config import MAX_COORDINATE_M, Boolean, Pose, Table, Text, real, rule_error, tagged
from tracksim.core.figure3 import DEFAULT_FIGURE3_PATH, FIGURE3_PATHS
from tracksim.core.paths import Arc, Course, Straight, curved_course

__all__ = ["MAX_PATH_LENGTH_M", "CirclePath", "CurvedPath", "Figure3Path", "Path", "PathShape", "SegmentsPath",
           "StraightPath", "WaypointsPath", "check_waypoints"]

#: Longest path [m]: the path is sampled every few centimetres, so this bounds its memory (about 1 GB at 1e5 m).
MAX_PATH_LENGTH_M = 1e5
#: Two waypoints closer than this [m] are the same point.
DISTINCT_POINT_TOLERANCE_M = 1e-9


class PathShape(Table):
    """A ``[path]`` shape: a subclass declares its ``shape`` literal, its keys and :meth:`course`."""

    def course(self, waypoints: tuple[tuple[float, float], ...] | None = None) -> Course:
        """The course of this table; ``waypoints`` are the points the loader read for it (the ``waypoints``
        shape's file or inline points), else None."""
        raise NotImplementedError(f"path shape {self.shape!r} builds no course")  # type: ignore[attr-defined]


class StraightPath(PathShape):
    """A straight line."""

    shape: Literal["straight"] = "straight"
    """Path shape: a straight line."""
    length_m: real(f"(0, {MAX_PATH_LENGTH_M:g}] m") = 30.0
    """Length [m]."""
    start: Pose = (0.0, 0.0, 0.0)
    """Start pose [x_m, y_m, yaw_rad]."""

    def course(self, waypoints: Any = None) -> Course:
        return Course.straight(self.length_m, start=self.start)


class CirclePath(PathShape):
    """A circle (or several turns of it)."""

    shape: Literal["circle"] = "circle"
    """Path shape: a circle."""
    radius_m: real("(0, 1e4] m") = 10.0
    """Radius [m]."""
    turns: real("(0, 100]") = 1.0
    """Number of turns [-]."""
    left: Boolean = True
    """Turn left (counter-clockwise)."""
    start: Pose = (0.0, 0.0, 0.0)
    """Start pose [x_m, y_m, yaw_rad]."""

    @model_validator(mode="after")
    def _not_too_long(self) -> CirclePath:
        total = 2.0 * math.pi * self.radius_m * self.turns
        if total > MAX_PATH_LENGTH_M:
            raise rule_error("turns", self.turns, f"with radius_m = {self.radius_m:g} the circle is {total:.0f} m "
                                                  f"long; at most {MAX_PATH_LENGTH_M:g} m")
        return self

    def course(self, waypoints: Any = None) -> Course:
        return Course.circle(self.radius_m, start=self.start, turns=self.turns, left=self.left)


def _segment_kind(value: Any) -> str | None:
    if isinstance(value, dict):
        return "straight" if "length_m" in value else "arc" if "radius_m" in value or "angle_rad" in value else None
    return "straight" if isinstance(value, Straight) else "arc" if isinstance(value, Arc) else None


Segment = Annotated[
    Union[Annotated[Straight, Tag("straight")], Annotated[Arc, Tag("arc")]],  # noqa: UP007
    Discriminator(_segment_kind, custom_error_type="segment",
                  custom_error_message="a segment needs length_m (a straight) or radius_m and angle_rad (an arc)"),
]


class SegmentsPath(PathShape):
    """Straights and arcs joined in order."""

    shape: Literal["segments"] = "segments"
    """Path shape: straights ({length_m}) and arcs ({radius_m, angle_rad}) in order."""
    segments: Annotated[tuple[Segment, ...], Field(min_length=1)]
    """The pieces: {length_m = …} for a straight, {radius_m = …, angle_rad = …} for an arc; together at most
    1e5 m long."""
    start: Pose = (0.0, 0.0, 0.0)
    """Start pose [x_m, y_m, yaw_rad]."""

    @model_validator(mode="after")
    def _not_too_long(self) -> SegmentsPath:
        total = sum(s.length_m for s in self.segments)
        if not total <= MAX_PATH_LENGTH_M:
            raise rule_error("segments", [s.model_dump() for s in self.segments],
                             f"the segments add up to {total:.0f} m; at most {MAX_PATH_LENGTH_M:g} m")
        return self

    def course(self, waypoints: Any = None) -> Course:
        return Course.from_segments(self.segments, start=self.start)


class Figure3Path(PathShape):
    """The paper's Fig. 3 course (Table 3), as reconstructed in ``tracksim.core.figure3``."""

    shape: Literal["figure3"] = "figure3"
    """Path shape: the Fig. 3 course."""
    variant: Literal[tuple(FIGURE3_PATHS)] | None = None
    """Which reconstruction of the Fig. 3 course; unset = the one of the default Table 3 reconstruction."""

    def course(self, waypoints: Any = None) -> Course:
        return FIGURE3_PATHS[self.variant or DEFAULT_FIGURE3_PATH]()


class CurvedPath(PathShape):
    """A curved course like the paper's Fig. 9 (``tracksim.core.paths.curved_course``), starting at x = −40 m."""

    shape: Literal["curved"] = "curved"
    """Path shape: the Fig. 9-like course."""
    corners: Literal["spline", "arcs", "polyline"] = "spline"
    """How the legs between its waypoints join: a cubic spline through them, tangent arcs of corner_radius_m, or
    sharp corners."""
    corner_radius_m: real("[0.1, 10] m") = 2.0
    """Radius of the corner arcs [m] (corners = "arcs" only)."""

    def course(self, waypoints: Any = None) -> Course:
        return curved_course(self.corners, self.corner_radius_m)


def check_waypoints(points: Any) -> str | None:
    """What is wrong with waypoints (x [m], y [m]) for a path within memory, or None."""
    xy = [(float(x), float(y)) for x, y in points]
    if not any(math.hypot(x - xy[0][0], y - xy[0][1]) > DISTINCT_POINT_TOLERANCE_M for x, y in xy):
        return f"a path needs at least two distinct points (got {min(len(xy), 1)})"
    for i, (x, y) in enumerate(xy):
        if max(abs(x), abs(y)) > MAX_COORDINATE_M:
            return f"waypoint {i} = ({x:g}, {y:g}) m: x and y must be in [-1e7, 1e7] m"
    length = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(xy, xy[1:], strict=False))
    if length > MAX_PATH_LENGTH_M:
        return f"the waypoints span {length:.0f} m; at most {MAX_PATH_LENGTH_M:g} m"
    return None


class WaypointsPath(PathShape):
    """A path through waypoints, from a CSV file or inline."""

    shape: Literal["waypoints"] = "waypoints"
    """Path shape: through waypoints (exactly one of file or points)."""
    file: Text | None = None
    """The waypoints' file, relative to the scenario file: GeoJSON (.geojson/.json, one LineString, WGS84 lon/lat),
    GPX (.gpx, a route or track) or CSV (.csv: columns lat_deg, lon_deg in WGS84 degrees, or x_m, y_m in metres;
    without a header, two numeric columns x_m, y_m). Geographic points are converted into the site frame ([site])."""
    crs: Text | None = None
    """CRS of the file's coordinates when they are not WGS84 lon/lat nor site metres (e.g. "EPSG:32632" for UTM
    32N x_m, y_m columns or GeoJSON coordinates); unset = EPSG:4326 for GeoJSON/GPX and lat/lon CSV columns."""
    points: tuple[tuple[real(), real()], ...] | None = None
    """Inline waypoints [[x_m, y_m], …]."""
    smooth: Boolean = True
    """Interpolate with a cubic spline (else straight segments)."""
    spacing_m: real("(0, 1] m") = 0.05
    """Sample spacing of the interpolated path [m]."""

    @model_validator(mode="after")
    def _one_source(self) -> WaypointsPath:
        if (self.file is None) == (self.points is None):
            raise rule_error("", dict(self.model_dump(exclude_none=True)), "waypoints need exactly one of 'file' or "
                                                                           "'points'")
        if self.points is not None:
            problem = check_waypoints(self.points) if self.points else "a path needs at least two distinct points " \
                                                                       "(got 0)"
            if problem:
                raise rule_error("points", [list(p) for p in self.points], problem)
        return self

    def course(self, waypoints: Any = None) -> Course:
        points = self.points if waypoints is None else waypoints
        return Course.from_waypoints(np.asarray(points, dtype=float), smooth=self.smooth, spacing_m=self.spacing_m)


#: The ``[path]`` table: one of the shapes above, chosen by its ``shape`` key.
Path = tagged(*PathShape.__subclasses__(), selector="shape")
