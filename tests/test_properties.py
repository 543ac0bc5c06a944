"""Property-based tests (hypothesis) of the geometry: path projection, heading wrap-around, the track-speed split
and the ICR kinematics (paper eq. 1), over random inputs; and the scenario loader against randomly mutated shipped
files. Examples are bounded so the file costs a few seconds."""

from __future__ import annotations

import math
import tomllib

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tracksim.core.paths import Course
from tracksim.scenario import ScenarioError, load_scenario_data, shipped_scenarios
from tracksim_controllers.conventions import (
    icr_body_twist,
    icr_from_twist,
    path_frame_errors,
    tracks_to_unicycle,
    unicycle_to_tracks,
    wrap_angle,
    wrap_angles,
)

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)
angles = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False)


# ---------------------------------------------------------------------------------------------- random courses
@st.composite
def courses(draw: st.DrawFn, smooth: bool | None = None) -> Course:
    """A smooth spline or a polyline through 3–7 waypoints with 3–12 m legs turning by at most 150° (0 included:
    collinear waypoints)."""
    n = draw(st.integers(3, 7))
    heading = draw(st.floats(-math.pi, math.pi))
    pts = [np.zeros(2)]
    for _ in range(n - 1):
        length = draw(st.floats(3.0, 12.0))
        pts.append(pts[-1] + length * np.array([math.cos(heading), math.sin(heading)]))
        heading += draw(st.floats(-2.6, 2.6))
    smooth = draw(st.booleans()) if smooth is None else smooth
    return Course.from_waypoints(np.array(pts), smooth=smooth, spacing_m=0.05)


def _distance(course: Course, s: float, x: float, y: float) -> float:
    px, py, _ = course.pose_at(s)
    return math.hypot(px - x, py - y)


@FAST
@given(course=courses(), fraction=st.floats(0.0, 1.0))
def test_a_point_on_the_course_projects_onto_itself(course: Course, fraction: float) -> None:
    s = fraction * course.length_m
    x, y, _ = course.pose_at(s)
    s_found = course.project(x, y, s, 5.0)
    assert _distance(course, s_found, x, y) < 1e-6


@FAST
@given(course=courses(), fraction=st.floats(0.0, 1.0), offset=st.floats(-3.0, 3.0), turn=angles)
def test_projection_is_the_closest_point_of_its_window(course: Course, fraction: float, offset: float,
                                                       turn: float) -> None:
    """No sample of the searched window [s − w/4, s + w] is closer than the returned point."""
    s = fraction * course.length_m
    x0, y0, th = course.pose_at(s)
    x, y = x0 + offset * math.cos(th + turn), y0 + offset * math.sin(th + turn)
    window = 5.0
    s_found = course.project(x, y, s, window)
    assert -1e-9 <= s_found <= course.length_m + 1e-9
    d_found = _distance(course, s_found, x, y)
    in_window = (course.s_m >= s - window / 4) & (course.s_m <= s + window)
    d_samples = np.hypot(course.points_xy[in_window, 0] - x, course.points_xy[in_window, 1] - y)
    assert d_found <= d_samples.min() + 1e-9


@FAST
@given(course=courses(smooth=True), fraction=st.floats(0.05, 0.95), offset=st.floats(-0.5, 0.5))
def test_cross_track_error_is_the_signed_normal_offset(course: Course, fraction: float, offset: float) -> None:
    """On a smooth course, a point moved by ``offset`` along the left normal has y_e = offset (sign convention:
    left positive) and x_e = 0 at its foot point; another point is returned only if it is at least as close."""
    s = fraction * course.length_m
    assume(np.all(np.abs(course.curvatures_per_m) < 1.0))  # radius > 1 m: the offset stays inside it
    x0, y0, th = course.pose_at(s)
    x, y = x0 - offset * math.sin(th), y0 + offset * math.cos(th)
    s_found, x_e, y_e, _ = course.errors(x, y, th, s, 5.0)
    if abs(s_found - s) < 0.05:
        assert math.isclose(y_e, offset, abs_tol=2e-3)
        # The course is linear between 0.05 m samples: the heading there lags by up to 0.05·|c|, which tilts the
        # along-track axis at the offset point by that angle.
        assert abs(x_e) < 0.05 * float(np.max(np.abs(course.curvatures_per_m))) * abs(offset) + 1e-4
    else:
        assert _distance(course, s_found, x, y) <= abs(offset) + 1e-9


# ------------------------------------------------------------------------------------------------ wrap-around
@FAST
@given(a=angles, k=st.integers(-20, 20))
def test_wrap_angle_is_in_range_and_2pi_periodic(a: float, k: int) -> None:
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9) and math.isclose(math.sin(w), math.sin(a),
                                                                                 abs_tol=1e-9)
    assert math.isclose(abs(wrap_angle(w - wrap_angle(a + 2 * math.pi * k))), 0.0, abs_tol=1e-9)
    vectorised = float(wrap_angles(np.array([a]))[0])
    assert -math.pi < vectorised <= math.pi and abs(wrap_angle(vectorised - w)) < 1e-12


@FAST
@given(pose=st.tuples(finite, finite, angles), ref=st.tuples(finite, finite, angles), k=st.integers(-5, 5))
def test_path_frame_errors_ignore_whole_turns_and_preserve_distance(pose, ref, k: int) -> None:
    e = path_frame_errors(*pose, *ref)
    turned = path_frame_errors(pose[0], pose[1], pose[2] + 2 * math.pi * k, ref[0], ref[1],
                               ref[2] - 2 * math.pi * k)
    assert np.allclose(e[:2], turned[:2], atol=1e-9)
    assert abs(wrap_angle(e[2] - turned[2])) < 1e-9
    assert math.isclose(math.hypot(e[0], e[1]), math.hypot(pose[0] - ref[0], pose[1] - ref[1]), rel_tol=1e-9,
                        abs_tol=1e-9)
    # Rotating back: the reference frame's x axis is the reference heading.
    c, s = math.cos(ref[2]), math.sin(ref[2])
    assert math.isclose(ref[0] + c * e[0] - s * e[1], pose[0], abs_tol=1e-6)
    assert math.isclose(ref[1] + s * e[0] + c * e[1], pose[1], abs_tol=1e-6)


# ------------------------------------------------------------------------------ track-speed split, eq. 1 round trips
speeds = st.floats(-10.0, 10.0)
gauges = st.floats(0.5, 4.0)


@FAST
@given(v=speeds, w=speeds, gauge=gauges)
def test_track_split_round_trip_and_ideal_icr_twist(v: float, w: float, gauge: float) -> None:
    v_left, v_right = unicycle_to_tracks(v, w, gauge)
    back = tracks_to_unicycle(v_left, v_right, gauge)
    assert math.isclose(back[0], v, abs_tol=1e-9) and math.isclose(back[1], w, abs_tol=1e-9)
    assert math.isclose(v_right - v_left, w * gauge, abs_tol=1e-9)
    twist = icr_body_twist(v_left, v_right, gauge / 2, -gauge / 2, 0.0)  # the ideal ICRs reproduce (v, 0, ω)
    assert np.allclose(twist, (v, 0.0, w), atol=1e-9)


@FAST
@given(y_left=st.floats(0.2, 8.0), y_right=st.floats(-8.0, -0.2), x_c=st.floats(-1.0, 1.0), v=speeds,
       diff=st.floats(0.05, 5.0), sign=st.sampled_from([-1.0, 1.0]))
def test_icr_kinematics_round_trip(y_left: float, y_right: float, x_c: float, v: float, diff: float,
                                   sign: float) -> None:
    """eq. 1 and its inverse: the twist from (v_L, v_R) and the ICRs gives back the ICRs; each track's ground
    speed is v_x − ω y (the track ICR is where the body's velocity equals the belt's)."""
    v_left, v_right = v - sign * diff / 2, v + sign * diff / 2
    v_x, v_y, omega = icr_body_twist(v_left, v_right, y_left, y_right, x_c)
    assert math.isclose(v_left, v_x - omega * y_left, abs_tol=1e-9)
    assert math.isclose(v_right, v_x - omega * y_right, abs_tol=1e-9)
    assert math.isclose(v_y, -x_c * omega, abs_tol=1e-12)
    icr = icr_from_twist(v_x, v_y, omega, v_left, v_right)
    assert np.allclose(icr, (y_left, y_right, x_c), atol=1e-6)


def test_icr_inverse_is_undefined_on_a_straight() -> None:
    assert icr_from_twist(2.0, 0.0, 0.0, 2.0, 2.0) == (None, None, None)
    assert icr_from_twist(2.0, 0.0, 1e-3, 2.0, 2.0)[0] is not None


def test_projection_onto_a_pivot_between_collinear_legs() -> None:
    """A waypoint on a straight line (a corner that does not turn) is projected without dividing by zero."""
    course = Course.from_waypoints(np.array([[0.0, 0.0], [5.0, 0.0], [9.0, 0.0]]), smooth=False)
    s = course.project(5.0, 0.0, 5.0, 5.0)
    assert _distance(course, s, 5.0, 0.0) < 1e-9
    assert math.isclose(course.errors(5.0, 0.3, 0.0, 5.0, 5.0)[2], 0.3, abs_tol=1e-9)


# ------------------------------------------------------------------------- scenario loader against mutated files
_SCENARIO_FILES = sorted(shipped_scenarios())
_odd_values = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12), st.lists(st.integers(-3, 3), max_size=3), st.dictionaries(st.text(max_size=5),
                                                                                     st.integers(), max_size=2),
)


def _paths(data: object, prefix: tuple = ()) -> list[tuple]:
    """Every key path (dict keys and list indices) of a parsed TOML document."""
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else []
    for key, value in items:
        out.append((*prefix, key))
        out += _paths(value, (*prefix, key))
    return out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(file_index=st.integers(0, len(_SCENARIO_FILES) - 1), data=st.data())
def test_scenario_loader_never_raises_anything_but_a_one_line_scenario_error(file_index: int, data) -> None:
    """A shipped scenario with one key deleted, retyped or added: it loads, or fails with ``file: key: …`` in one
    line — never another exception (a traceback for the user)."""
    file = _SCENARIO_FILES[file_index]
    document = tomllib.loads(file.read_text())
    key_path = data.draw(st.sampled_from(_paths(document)))
    parent = document
    for key in key_path[:-1]:
        parent = parent[key]
    action = data.draw(st.sampled_from(["delete", "replace", "add"]))
    if action == "delete":
        del parent[key_path[-1]]
    elif action == "replace":
        parent[key_path[-1]] = data.draw(_odd_values)
    elif isinstance(parent, dict):
        parent[data.draw(st.text(min_size=1, max_size=8))] = data.draw(_odd_values)
    else:
        parent.append(data.draw(_odd_values))
    try:
        load_scenario_data(document, file)
    except ScenarioError as error:
        message = str(error)
        assert "\n" not in message and message.startswith(str(file)), message


def test_wrap_angle_maps_both_ends_of_the_circle_to_plus_pi() -> None:
    """(−π, π]: −π and π (and their 2π multiples) wrap to +π, scalar and vectorised alike."""
    for a in (-math.pi, math.pi, 3 * math.pi, -3 * math.pi):
        assert wrap_angle(a) == math.pi
    np.testing.assert_array_equal(wrap_angles(np.array([-math.pi, math.pi, 3 * math.pi, -3 * math.pi])),
                                  np.full(4, math.pi))
    np.testing.assert_allclose(wrap_angles(np.array([0.5, -0.5, 7.0])), [0.5, -0.5, 7.0 - 2 * math.pi],
                               rtol=0, atol=1e-15)
