"""Path geometry: arc length, curvature (eq. 11), projection and error signs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracksim.core.paths import PIVOT_LENGTH_M, Arc, Course, PathError, Straight, curved_course
from tracksim_controllers.conventions import wrap_angle


def test_circle_length_curvature_and_pose():
    p = Course.circle(5.0)
    assert p.length_m == pytest.approx(2 * math.pi * 5.0, rel=1e-9)
    assert p.curvature_at(3.0) == pytest.approx(0.2)
    x, y, th = p.pose_at(p.length_m / 4)  # a quarter turn left from (0, 0) heading +x
    assert (x, y, th) == pytest.approx((5.0, 5.0, math.pi / 2), abs=1e-4)
    right = Course.circle(5.0, left=False)
    assert right.curvature_at(1.0) == pytest.approx(-0.2)
    assert right.pose_at(right.length_m / 4)[1] == pytest.approx(-5.0, abs=1e-4)


def test_segments_join_continuously():
    p = Course.from_segments([Straight(length_m=4.0), Arc(radius_m=2.0, angle_rad=math.pi / 2), Straight(length_m=3.0),
                              Arc(radius_m=1.5, angle_rad=-math.pi)])
    steps = np.linalg.norm(np.diff(p.points_xy, axis=0), axis=1)
    assert steps.max() < 1.5 * (p.s_m[1] - p.s_m[0])
    assert p.length_m == pytest.approx(4 + math.pi + 3 + 1.5 * math.pi, rel=1e-9)
    end = p.pose_at(p.length_m)
    assert end[2] == pytest.approx(-math.pi / 2, abs=1e-9)


def test_spline_curvature_matches_eq11_and_heading_rate():
    """Spline through points on a circle: c ≈ 1/R, and c = dθ/ds along the path."""
    radius = 8.0
    a = np.linspace(0, 1.5 * math.pi, 40)
    p = Course.from_waypoints(np.column_stack([radius * np.sin(a), radius * (1 - np.cos(a))]))
    mid = p.s_m[(p.s_m > 3) & (p.s_m < p.length_m - 3)]
    c = np.array([p.curvature_at(s) for s in mid])
    assert np.allclose(c, 1 / radius, rtol=0.01)
    th = np.unwrap([p.pose_at(s)[2] for s in mid])
    assert np.allclose(np.gradient(th, mid), c, rtol=0.02)


def test_error_signs_follow_conventions():
    p = Course.straight(20.0)
    s, x_e, y_e, th_e = p.errors(5.0, 1.0, 0.2, s_hint_m=0.0)
    assert s == pytest.approx(5.0)
    assert x_e == pytest.approx(0.0, abs=1e-12)
    assert y_e == pytest.approx(1.0)  # left of the path: y_e > 0
    assert th_e == pytest.approx(0.2)
    assert p.errors(5.0, -1.0, 0.0, 0.0)[2] == pytest.approx(-1.0)
    # On a path heading +y, a vehicle at +x is to the right.
    q = Course.straight(10.0, start=(0.0, 0.0, math.pi / 2))
    assert q.errors(1.0, 4.0, math.pi / 2, 0.0)[2] == pytest.approx(-1.0)


def test_forward_window_follows_a_path_that_comes_back():
    """A hairpin: the return leg passes closer than the leg being driven; the windowed search keeps order."""
    p = Course.from_segments([Straight(length_m=20.0), Arc(radius_m=0.75, angle_rad=math.pi), Straight(length_m=20.0)])
    x, y = 10.0, 0.8  # 0.8 m from leg 1 (y = 0), 0.7 m from leg 2 (y = 1.5)
    assert p.project(x, y, s_hint_m=9.0, window_m=5.0) == pytest.approx(10.0, abs=1e-6)
    assert p.project_global(x, y) > 20.0  # the global closest point is on the return leg


def test_projection_refines_between_samples():
    p = Course.straight(10.0)
    s = p.project(3.3337, 0.5, 3.0)
    assert s == pytest.approx(3.3337, abs=1e-9)


def test_polyline_has_corners():
    p = Course.from_waypoints([[0, 0], [10, 0], [10, 10]], smooth=False)
    assert p.length_m == pytest.approx(20.0 + PIVOT_LENGTH_M)
    assert p.pose_at(9.9)[2] == pytest.approx(0.0)
    assert p.pose_at(10.1)[2] == pytest.approx(math.pi / 2)
    assert np.all(p.curvatures_per_m == 0)


@pytest.mark.parametrize("xy,y_e", [((12.0, 0.0), -2.0), ((11.5, -1.5), -math.hypot(1.5, 1.5)), ((10.0, -3.0), -3.0)])
def test_outside_a_polyline_corner_the_error_is_the_distance_to_the_vertex(xy, y_e):
    """Outside a left corner every point projects on the vertex; its frame turns so the vehicle is abeam."""
    p = Course.from_waypoints([[0, 0], [10, 0], [10, 10]], smooth=False)
    s, x_e, err, _ = p.errors(*xy, 0.0, s_hint_m=8.0)
    assert s == pytest.approx(10.0, abs=2 * PIVOT_LENGTH_M)
    assert x_e == pytest.approx(0.0, abs=1e-9)
    assert err == pytest.approx(y_e)


@pytest.mark.parametrize("pts", [[[0, 0]], [[1, 1], [1, 1], [1, 1]], np.zeros((0, 2))])
def test_fewer_than_two_distinct_points_is_an_error(pts):
    with pytest.raises(PathError, match="two distinct points"):
        Course.from_waypoints(pts)


def test_curved_course_starts_before_metric_window():
    p = curved_course()
    assert p.pose_at(0.0)[0] < -20.0
    assert p.length_m > 50.0


def test_a_run_starts_at_the_start_of_a_closed_course():
    """On a circle that ends on its start point the globally closest point of a vehicle just behind the start is at
    the end; the run's start projection puts it at s = 0 (behind it), while a vehicle placed along the course is
    projected where it is."""
    p = Course.circle(8.0)
    assert p.project_global(-0.3, 0.0) > p.length_m - 0.5
    assert p.project_start(-0.3, 0.0) == 0.0
    assert p.project_start(0.3, 0.0) == pytest.approx(0.3, abs=1e-3)
    x, y, _ = p.pose_at(20.0)
    assert p.project_start(x, y) == pytest.approx(20.0, abs=1e-3)


def test_closed_waypoints_close_with_a_continuous_tangent():
    t = np.linspace(0.0, 2.0 * math.pi, 13)
    points = np.column_stack([5.0 * np.cos(t), 5.0 * np.sin(t)])
    points[-1] = points[0]
    p = Course.from_waypoints(points)
    assert wrap_angle(p.pose_at(p.length_m)[2] - p.pose_at(0.0)[2]) == pytest.approx(0.0, abs=1e-9)
    assert p.curvature_at(0.0) == pytest.approx(p.curvature_at(p.length_m), rel=1e-6)
    assert p.curvature_at(0.0) == pytest.approx(0.2, rel=0.03)
