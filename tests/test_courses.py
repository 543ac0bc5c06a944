"""Closed and self-crossing courses: every controller follows them in order and finishes after covering them.

A closed course starts on its own end point, and a figure eight passes its start (or itself) again half-way round:
a projection that took the globally closest point would finish a closed course at t = 0, or jump to the other
leg at the crossing. The runs use the ideal kinematic plant and noise-free measurements, so the cross-track error
is the controller's alone: a run that followed the course stays within a few centimetres of it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import tracksim_controllers as controllers
from tracksim.core.kinematic import KinematicPlant
from tracksim.core.metrics import summarize
from tracksim.core.paths import Arc, Course
from tracksim.core.sensors import NavSensor, Sensors
from tracksim.core.sim import LoopConfig, run_closed_loop


def _lemniscate(a_m: float = 12.0, n: int = 48) -> Course:
    """Bernoulli's lemniscate through ``n`` waypoints, closed (the last waypoint is the first), crossing itself at
    the origin twice: it starts at the tip (a, 0) heading +y."""
    t = np.linspace(0.0, 2.0 * math.pi, n + 1)
    scale = a_m / (1.0 + np.sin(t) ** 2)
    points = np.column_stack([scale * np.cos(t), scale * np.sin(t) * np.cos(t)])
    points[-1] = points[0]
    return Course.from_waypoints(points, smooth=True)


COURSES = {
    "circle": lambda: Course.circle(8.0),
    "two-circles": lambda: Course.from_segments([Arc(radius_m=6.0, angle_rad=2.0 * math.pi),
                                                 Arc(radius_m=6.0, angle_rad=-2.0 * math.pi)]),
    "lemniscate": _lemniscate,
}


@pytest.mark.parametrize("course", COURSES)
@pytest.mark.parametrize("name", controllers.CONTROLLER_NAMES)
def test_closed_and_self_crossing_courses_are_followed_to_the_end(course: str, name: str) -> None:
    path = COURSES[course]()
    x0, y0, yaw0 = path.pose_at(0.0)
    x1, y1, _ = path.pose_at(path.length_m)
    assert math.hypot(x1 - x0, y1 - y0) < 1e-6  # the course ends on its start point
    # The vehicle starts 0.3 m behind the start point and 0.2 m to its left: the closest point of the whole course
    # is then near its end, not its start.
    back_m, left_m = 0.3, 0.2
    start = (x0 - back_m * math.cos(yaw0) - left_m * math.sin(yaw0), y0 - back_m * math.sin(yaw0)
             + left_m * math.cos(yaw0), yaw0)
    sensor = NavSensor(Sensors(noise=False), np.random.default_rng(0))
    controller = controllers.make(name, "paper-sim")
    result = run_closed_loop(KinematicPlant(), controller, path, sensor, start, LoopConfig(timeout_s=200.0),
                             controller_name=name)
    assert result.status == "finished", result.reason
    s = result.trajectory["s_m"]
    # Covered in order: s starts at 0, never steps back by more than a sample and ends at the end.
    assert s[0] == 0.0 and s[-1] >= path.length_m - 0.05
    assert np.min(np.diff(s)) > -0.05
    speed = float(np.max(np.hypot(result.trajectory["v_x_mps"], result.trajectory["v_y_mps"])))
    assert result.time_to_finish_s >= path.length_m / speed * 0.99
    row = summarize([result], path)
    assert row["cross_track_mrms_m"] < 0.1, row


def test_the_curved_course_corners_spline_arcs_and_polyline() -> None:
    """corners = "spline" is the shipped course; "arcs" joins the same straight legs by tangent arcs of the given
    radius (|curvature| 1/R on them, 0 on the legs); "polyline" has straight legs only (zero curvature, the
    heading jumps at the corners). All pass through the same start and end waypoints."""
    from tracksim.core.paths import PathError, curved_course

    spline, arcs, polyline = curved_course(), curved_course("arcs", 1.5), curved_course("polyline")
    assert np.array_equal(spline.curvatures_per_m, curved_course("spline", 4.0).curvatures_per_m)
    kappa = np.abs(arcs.curvatures_per_m)
    assert kappa.max() == pytest.approx(1.0 / 1.5, rel=1e-6)
    assert np.all((kappa < 1e-9) | (np.abs(kappa - 1.0 / 1.5) < 1e-6))
    assert np.abs(polyline.curvatures_per_m).max() < 1e-9
    for course in (spline, arcs, polyline):
        np.testing.assert_allclose(course.pose_at(0.0)[:2], (-40.0, 0.0), atol=1e-9)
        np.testing.assert_allclose(course.pose_at(course.length_m)[:2], (-18.0, 8.0), atol=1e-6)
    # the arcs cut the corners: the course is shorter than the polyline through the waypoints
    assert arcs.length_m < polyline.length_m
    with pytest.raises(PathError, match="corners"):
        curved_course("bezier")
