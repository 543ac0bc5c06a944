"""Reference paths parameterised by arc length, and the errors of a pose relative to them.

A :class:`Course` is stored as dense samples at uniform arc-length spacing: position (x, y) [m], tangent angle θ_p
[rad] and signed curvature c [1/m] (paper eq. 11, with derivatives along the path parameter:
c = (x'y'' − y'x'')/(x'² + y'²)^{3/2}; c > 0 turns left). Paths come from straight/arc segments (exact
geometry), from waypoints through a cubic spline in chord length (smooth), or from waypoints as a polyline with
corners (curvature zero; at each corner the tangent turns in place over a tiny pivot of arc length).

Closest-point projection is searched in a forward window around a hint (the progress so far), so that a path which
comes back near itself (a figure eight, a return leg) is followed in order rather than jumping to the nearer leg.
A run starts at the start of its course (:meth:`Course.project_start`): on a closed course, whose start and end are
the same point, a vehicle there is at s = 0, not at the end, so it finishes only after covering the course.
Errors use the sign conventions of :mod:`tracksim_controllers.conventions` (y_e > 0: vehicle left of the path).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from pydantic import model_validator
from scipy.interpolate import CubicSpline

from tracksim.core.config import Table, real, rule_error
from tracksim_controllers.conventions import path_frame_errors, wrap_angle
from tracksim_controllers.types import start_arc_length

#: Arc length given to each polyline corner, in which the tangent turns in place [m].
PIVOT_LENGTH_M = 1e-3


class PathError(ValueError):
    """The path cannot be built from the given geometry."""


class Straight(Table):
    """A straight segment (a piece of a ``segments`` path, ``{length_m = …}``)."""

    length_m: real("(0, inf) m")
    """Length [m]."""


class Arc(Table):
    """A circular arc (a piece of a ``segments`` path, ``{radius_m = …, angle_rad = …}``); angle_rad > 0 turns
    left."""

    radius_m: real("(0, inf) m")
    """Radius [m]."""
    angle_rad: real("(-inf, inf) rad")
    """Turned angle [rad], non-zero; > 0 turns left."""

    @model_validator(mode="after")
    def _turns(self) -> Arc:
        if self.angle_rad == 0.0:
            raise rule_error("angle_rad", self.angle_rad, "must be non-zero")
        return self

    @property
    def length_m(self) -> float:
        """Arc length [m]."""
        return self.radius_m * abs(self.angle_rad)


class Course:
    """Arc-length parameterised planar path (implements :class:`tracksim_controllers.types.PathLike`).

    Args:
        s_m: Arc length of each sample [m], strictly increasing from 0. Shape (N,).
        xy_m: Sample positions [m]. Shape (N, 2).
        tangent_rad: Tangent angle of each sample, unwrapped [rad]. Shape (N,).
        curvature_per_m: Signed curvature of each sample [1/m]. Shape (N,).
    """

    def __init__(
        self,
        s_m: npt.NDArray[np.float64],
        xy_m: npt.NDArray[np.float64],
        tangent_rad: npt.NDArray[np.float64],
        curvature_per_m: npt.NDArray[np.float64],
    ) -> None:
        if len(s_m) < 2:
            raise PathError("a path needs at least two distinct points")
        self._s = np.asarray(s_m, dtype=float)
        self._xy = np.asarray(xy_m, dtype=float)
        self._theta = np.asarray(tangent_rad, dtype=float)
        self._c = np.asarray(curvature_per_m, dtype=float)
        if np.any(np.diff(self._s) <= 0):
            raise PathError("arc length must increase strictly")
        for arr in (self._s, self._xy, self._theta, self._c):
            arr.setflags(write=False)
        # Python lists for the scalar look-ups of the control loop: bisect and float maths beat numpy per element.
        self._s_list = self._s.tolist()
        self._x_list, self._y_list = self._xy[:, 0].tolist(), self._xy[:, 1].tolist()
        self._theta_list, self._c_list = self._theta.tolist(), self._c.tolist()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_segments(
        cls, segments: Sequence[Straight | Arc], start: tuple[float, float, float] = (0.0, 0.0, 0.0),
        spacing_m: float = 0.02,
    ) -> Course:
        """Exact geometry of consecutive straights and arcs from ``start`` = (x [m], y [m], heading [rad])."""
        if not segments:
            raise PathError("a path needs at least one segment")
        total = 0.0
        for seg in segments:
            total += seg.length_m
        n = max(2, int(math.ceil(total / spacing_m)) + 1)
        s = np.linspace(0.0, total, n)
        xy = np.empty((n, 2))
        theta = np.empty(n)
        curv = np.empty(n)
        x0, y0, th0 = start
        s0 = 0.0
        assigned = np.zeros(n, dtype=bool)
        for i, seg in enumerate(segments):
            length = seg.length_m
            last = i == len(segments) - 1
            mask = (s >= s0) & ((s <= s0 + length) if last else (s < s0 + length)) & ~assigned
            u = s[mask] - s0
            if isinstance(seg, Straight):
                xy[mask, 0] = x0 + u * math.cos(th0)
                xy[mask, 1] = y0 + u * math.sin(th0)
                theta[mask] = th0
                curv[mask] = 0.0
                x1, y1, th1 = x0 + length * math.cos(th0), y0 + length * math.sin(th0), th0
            else:
                k = math.copysign(1.0 / seg.radius_m, seg.angle_rad)
                th = th0 + k * u
                xy[mask, 0] = x0 + (np.sin(th) - math.sin(th0)) / k
                xy[mask, 1] = y0 - (np.cos(th) - math.cos(th0)) / k
                theta[mask] = th
                curv[mask] = k
                th1 = th0 + seg.angle_rad
                x1 = x0 + (math.sin(th1) - math.sin(th0)) / k
                y1 = y0 - (math.cos(th1) - math.cos(th0)) / k
            assigned |= mask
            x0, y0, th0, s0 = x1, y1, th1, s0 + length
        return cls(s, xy, theta, curv)

    @classmethod
    def from_waypoints(
        cls, points_xy: npt.ArrayLike, *, smooth: bool = True, spacing_m: float = 0.02, corner_radius_m: float = 0.0
    ) -> Course:
        """Course through waypoints [m]: a cubic spline in chord length (``smooth``) or a polyline with corners.

        With ``smooth=False`` and ``corner_radius_m`` > 0 each corner is rounded by a tangent arc of that radius
        (reduced where a leg is too short for it), so the path is straights and arcs.

        Raises:
            PathError: fewer than two distinct points.
        """
        pts = np.asarray(points_xy, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise PathError(f"waypoints must have shape (N, 2), got {pts.shape}")
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9
        pts = pts[keep]
        if len(pts) < 2:
            raise PathError("a path needs at least two distinct points")
        chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        if not smooth and corner_radius_m > 0 and len(pts) > 2:
            return cls._filleted(pts, corner_radius_m, spacing_m)
        if not smooth or len(pts) == 2:
            return cls._polyline(pts, spacing_m)
        # A closed list of waypoints (last = first) gets a periodic spline: the course closes with a continuous
        # tangent and curvature instead of a kink where it started.
        closed = len(pts) > 3 and bool(np.all(pts[-1] == pts[0]))
        spline = CubicSpline(chord, pts, bc_type="periodic" if closed else "not-a-knot")
        # Resample at uniform arc length: integrate |spline'| on a fine grid of the chord parameter.
        u_fine = np.linspace(0.0, chord[-1], max(2000, 20 * len(pts)))
        speed = np.linalg.norm(spline(u_fine, 1), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u_fine))])
        n = max(2, int(math.ceil(arc[-1] / spacing_m)) + 1)
        s = np.linspace(0.0, arc[-1], n)
        u = np.interp(s, arc, u_fine)
        d1, d2 = spline(u, 1), spline(u, 2)
        curvature = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.linalg.norm(d1, axis=1) ** 3  # eq. 11
        tangent = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
        return cls(s, spline(u), tangent, curvature)

    @classmethod
    def _polyline(cls, pts: npt.NDArray[np.float64], spacing_m: float) -> Course:
        """Straight legs joined at corners; each corner is a pivot of arc length ``PIVOT_LENGTH_M`` in which the
        tangent turns in place, so the closest point outside a corner gets the tangent whose normal points at the
        vehicle (the limit of a rounded corner) instead of the incoming leg's."""
        legs = np.diff(pts, axis=0)
        lengths = np.linalg.norm(legs, axis=1)
        headings = np.unwrap(np.arctan2(legs[:, 1], legs[:, 0]))
        s_parts, xy_parts, th_parts = [], [], []
        s0 = 0.0
        for i, (length, heading) in enumerate(zip(lengths, headings, strict=True)):
            n = max(1, int(math.ceil(length / spacing_m)))
            u = np.linspace(0.0, length, n + 1)
            if i > 0:
                u = u[1:]  # the leg's first point is the end of the previous pivot
                s0 += PIVOT_LENGTH_M
            s_parts.append(s0 + u)
            xy_parts.append(pts[i] + np.outer(u, legs[i] / length))
            th_parts.append(np.full(len(u), heading))
            s0 += length
            if i + 1 < len(lengths):  # pivot end: same point, outgoing heading
                s_parts.append(np.array([s0 + PIVOT_LENGTH_M]))
                xy_parts.append(pts[i + 1][None, :])
                th_parts.append(np.array([headings[i + 1]]))
        s_all = np.concatenate(s_parts)
        return cls(s_all, np.concatenate(xy_parts), np.concatenate(th_parts), np.zeros(len(s_all)))

    @classmethod
    def _filleted(cls, pts: npt.NDArray[np.float64], radius_m: float, spacing_m: float) -> Course:
        legs = np.diff(pts, axis=0)
        lengths = np.linalg.norm(legs, axis=1)
        headings = np.arctan2(legs[:, 1], legs[:, 0])
        turns = [wrap_angle(float(b - a)) for a, b in zip(headings[:-1], headings[1:], strict=True)]
        # Tangent length r·tan(|φ|/2) at each corner, limited to half of each adjacent leg.
        tangents = []
        for i, phi in enumerate(turns):
            limit = 0.5 * min(lengths[i], lengths[i + 1])
            tangents.append(min(radius_m * math.tan(abs(phi) / 2), limit))
        segments: list[Straight | Arc] = []
        for i, length in enumerate(lengths):
            cut = (tangents[i - 1] if i > 0 else 0.0) + (tangents[i] if i < len(turns) else 0.0)
            if length - cut > 1e-9:
                segments.append(Straight(length_m=float(length - cut)))
            if i < len(turns) and abs(turns[i]) > 1e-9:
                segments.append(Arc(radius_m=tangents[i] / math.tan(abs(turns[i]) / 2), angle_rad=turns[i]))
        return cls.from_segments(segments, (float(pts[0, 0]), float(pts[0, 1]), float(headings[0])), spacing_m)

    @classmethod
    def straight(cls, length_m: float, start: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Course:
        """A straight of ``length_m`` [m] from ``start``."""
        return cls.from_segments([Straight(length_m=length_m)], start)

    @classmethod
    def circle(
        cls, radius_m: float, start: tuple[float, float, float] = (0.0, 0.0, 0.0), turns: float = 1.0,
        left: bool = True,
    ) -> Course:
        """A circle of ``radius_m`` [m] starting tangent to ``start``, ``turns`` times round."""
        angle = 2.0 * math.pi * turns * (1.0 if left else -1.0)
        return cls.from_segments([Arc(radius_m=radius_m, angle_rad=angle)], start)

    # ------------------------------------------------------------------ queries
    @property
    def length_m(self) -> float:
        """Total arc length [m]."""
        return float(self._s[-1])

    @property
    def points_xy(self) -> npt.NDArray[np.float64]:
        """Dense samples (N, 2) [m], read-only."""
        return self._xy

    @property
    def s_m(self) -> npt.NDArray[np.float64]:
        """Arc length of each sample (N,) [m], read-only."""
        return self._s

    @property
    def curvatures_per_m(self) -> npt.NDArray[np.float64]:
        """Signed curvature of each sample (N,) [1/m], read-only."""
        return self._c

    def _locate(self, s_m: float) -> tuple[int, float]:
        s_list = self._s_list
        s = min(max(s_m, 0.0), s_list[-1])
        i = min(max(bisect.bisect_right(s_list, s) - 1, 0), len(s_list) - 2)
        return i, (s - s_list[i]) / (s_list[i + 1] - s_list[i])

    def pose_at(self, s_m: float) -> tuple[float, float, float]:
        """(x [m], y [m], tangent angle [rad] wrapped) at arc length ``s_m`` (clamped to the path)."""
        i, f = self._locate(s_m)
        xs, ys, th = self._x_list, self._y_list, self._theta_list
        return (xs[i] + f * (xs[i + 1] - xs[i]), ys[i] + f * (ys[i + 1] - ys[i]),
                wrap_angle(th[i] + f * (th[i + 1] - th[i])))

    def curvature_at(self, s_m: float) -> float:
        """Signed curvature [1/m] at ``s_m`` (nearest sample, so arc ends stay sharp)."""
        i, f = self._locate(s_m)
        return self._c_list[i + 1] if f > 0.5 else self._c_list[i]

    def project(self, x_m: float, y_m: float, s_hint_m: float, window_m: float = 5.0) -> float:
        """Arc length [m] of the closest point, searched in [s_hint − window/4, s_hint + window]."""
        lo = max(0, bisect.bisect_left(self._s_list, s_hint_m - 0.25 * window_m) - 1)
        hi = min(len(self._s_list), bisect.bisect_left(self._s_list, s_hint_m + window_m) + 1)
        if hi - lo < 2:
            lo, hi = max(0, min(lo, len(self._s) - 2)), max(hi, min(lo, len(self._s) - 2) + 2)
        seg = self._xy[lo:hi]
        d2 = (seg[:, 0] - x_m) ** 2 + (seg[:, 1] - y_m) ** 2
        k = int(np.argmin(d2)) + lo
        # Refine on the neighbouring sample intervals by orthogonal projection.
        s_list, xs, ys, th = self._s_list, self._x_list, self._y_list, self._theta_list
        best_s, best_d2 = s_list[k], float(d2[k - lo])
        # At a polyline corner two samples share the vertex (the pivot): argmin takes the first, so the outgoing
        # leg's first interval starts one sample later and is searched as well.
        starts = (k - 1, k, k + 1) if k + 1 < len(s_list) and xs[k + 1] == xs[k] and ys[k + 1] == ys[k] else (k - 1, k)
        for a in starts:
            if a < 0 or a + 1 >= len(s_list):
                continue
            px, py = xs[a], ys[a]
            dqx, dqy = xs[a + 1] - px, ys[a + 1] - py
            dq2 = dqx * dqx + dqy * dqy
            ds = s_list[a + 1] - s_list[a]
            if dq2 < 1e-18:
                # A polyline corner (pivot): take the tangent whose normal points at the vehicle, within the turn.
                th_in, th_out = th[a], th[a + 1]
                normal_side = math.copysign(math.pi / 2, th_out - th_in)
                th_vehicle = th_in + wrap_angle(math.atan2(y_m - py, x_m - px) + normal_side - th_in)
                # A waypoint between collinear legs is a pivot that does not turn: any t is the same point.
                t = 0.0 if th_out == th_in else min(max((th_vehicle - th_in) / (th_out - th_in), 0.0), 1.0)
                dd = (px - x_m) ** 2 + (py - y_m) ** 2
                if dd <= best_d2 + 1e-12:
                    best_s, best_d2 = s_list[a] + t * ds, dd
                continue
            t = min(max(((x_m - px) * dqx + (y_m - py) * dqy) / dq2, 0.0), 1.0)
            dd = (px + t * dqx - x_m) ** 2 + (py + t * dqy - y_m) ** 2
            if dd < best_d2:
                best_s, best_d2 = s_list[a] + t * ds, dd
        return best_s

    def project_global(self, x_m: float, y_m: float) -> float:
        """Arc length [m] of the globally closest point."""
        d2 = (self._xy[:, 0] - x_m) ** 2 + (self._xy[:, 1] - y_m) ** 2
        k = int(np.argmin(d2))
        return self.project(x_m, y_m, float(self._s[k]), window_m=4 * float(self._s[1] - self._s[0]))

    def project_start(self, x_m: float, y_m: float, window_m: float = 5.0) -> float:
        """Arc length [m] of a vehicle at the start of a run, near s = 0 on a closed or self-crossing course too
        (:func:`tracksim_controllers.types.start_arc_length`)."""
        return start_arc_length(self, x_m, y_m, window_m)

    def errors(
        self, x_m: float, y_m: float, yaw_rad: float, s_hint_m: float, window_m: float = 5.0
    ) -> tuple[float, float, float, float]:
        """(s [m], x_e [m], y_e [m], θ_e [rad]) of a pose relative to the closest path point."""
        s = self.project(x_m, y_m, s_hint_m, window_m)
        xr, yr, thr = self.pose_at(s)
        x_e, y_e, th_e = path_frame_errors(x_m, y_m, yaw_rad, xr, yr, thr)
        return s, x_e, y_e, th_e


# ---------------------------------------------------------------------- built-in courses
#: How the curved course joins its waypoints: a cubic spline through them, straight legs joined by tangent arcs,
#: or straight legs meeting at corners.
CURVED_CORNERS = ("spline", "arcs", "polyline")


def curved_course(corners: str = "spline", corner_radius_m: float = 2.0) -> Course:
    """A curved field course like the paper's Fig. 9: a long approach ending near x = 0, sharp corners, ~80 m.

    Starts at x = −40 m heading +x, so the paper's metric window x ≥ −20 m skips the first 20 m of approach.
    ``corners`` (:data:`CURVED_CORNERS`): ``"spline"`` (default) a cubic spline through the waypoints; ``"arcs"``
    the straight legs between them joined by tangent arcs of ``corner_radius_m`` [m] (the corners turn by
    27–48°, so a 4 m arc starts 1.7 m before the waypoint); ``"polyline"`` the straight legs with sharp corners.
    """
    if corners not in CURVED_CORNERS:
        raise PathError(f"corners: {corners!r} must be one of {', '.join(CURVED_CORNERS)}")
    waypoints = np.array([
        [-40.0, 0.0], [-20.0, 0.0], [-8.0, 0.0], [-2.0, 3.0], [0.0, 9.0], [-3.0, 15.0], [-10.0, 17.0],
        [-16.0, 14.0], [-18.0, 8.0],
    ])
    if corners == "spline":
        return Course.from_waypoints(waypoints, smooth=True)
    return Course.from_waypoints(waypoints, smooth=False, corner_radius_m=corner_radius_m if corners == "arcs" else 0.0)
