"""Tests of the Morin, HBZ and ADRC controllers and their registry: zero-error behaviour, signs, guards, parameter
validation, and closed-loop convergence on the ideal ICR plant."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import LeftCircle, StraightX

import tracksim_controllers as controllers
from tracksim_controllers import AdrcController, HbzController, InvalidParameter, MorinController, Observation
from tracksim_controllers.morin import MorinParams, morin_law


def obs(x: float, y: float, yaw: float, yaw_rate: float = 0.0, *, new: bool = True, t: float = 0.0,
        tracks: tuple[float, float] | None = None) -> Observation:
    return Observation(time_s=t, pose=np.array([x, y, yaw]), pose_is_new=new, yaw_rate_radps=yaw_rate,
                       track_speeds_mps=tracks)


DT = 0.02


# --------------------------------------------------------------------------- zero error, signs
def test_morin_zero_error_on_straight_gives_reference_speed_and_no_turn() -> None:
    ctl = controllers.make("morin")
    cmd = ctl.compute(obs(10.0, 0.0, 0.0), StraightX(), DT)
    assert cmd.speed_mps == pytest.approx(ctl.params.reference_speed_mps)
    assert cmd.yaw_rate_radps == pytest.approx(0.0, abs=1e-12)


def test_morin_zero_error_on_circle_gives_feed_forward_yaw_rate() -> None:
    path = LeftCircle(8.0)
    ctl = controllers.make("morin")
    x, y, yaw = path.pose_at(5.0)
    cmd = ctl.compute(obs(x, y, yaw), path, DT)
    v_r = ctl.params.reference_speed_mps
    assert cmd.speed_mps == pytest.approx(v_r, rel=1e-9)
    assert cmd.yaw_rate_radps == pytest.approx(v_r / 8.0, rel=1e-9)


@pytest.mark.parametrize("name", controllers.CONTROLLER_NAMES)
@pytest.mark.parametrize("offset_m", [0.5, -0.5])
def test_vehicle_left_of_path_turns_right_and_vice_versa(name: str, offset_m: float) -> None:
    ctl = controllers.make(name)
    cmd = ctl.compute(obs(10.0, offset_m, 0.0), StraightX(), DT)
    assert math.copysign(1.0, cmd.yaw_rate_radps) == -math.copysign(1.0, offset_m)
    assert ctl.diagnostics()["cross_track_error_m"] == pytest.approx(offset_m)


@pytest.mark.parametrize("name", controllers.CONTROLLER_NAMES)
@pytest.mark.parametrize("heading_rad", [0.3, -0.3])
def test_heading_error_alone_is_corrected(name: str, heading_rad: float) -> None:
    cmd = controllers.make(name).compute(obs(10.0, 0.0, heading_rad), StraightX(), DT)
    assert math.copysign(1.0, cmd.yaw_rate_radps) == -math.copysign(1.0, heading_rad)


def test_morin_law_matches_handbook_lyapunov_decrease() -> None:
    """V = ½(x_e² + y_e²) + tan²θ_e/(2k2) (Morin & Samson's Lyapunov function) decreases along the error dynamics at
    random errors."""
    rng = np.random.default_rng(0)
    k1, k2, k3, v_r = 1.0, 5.0, 4.0, 3.0
    for _ in range(200):
        x_e, y_e = rng.uniform(-2, 2, size=2)
        theta_e = rng.uniform(-1.3, 1.3)
        omega_r = rng.uniform(-1, 1)
        v, omega = morin_law(x_e, y_e, theta_e, v_r, omega_r, k1, k2, k3, math.radians(85))
        x_dot = v * math.cos(theta_e) - v_r + omega_r * y_e
        y_dot = v * math.sin(theta_e) - omega_r * x_e
        th_dot = omega - omega_r
        v_dot = x_e * x_dot + y_e * y_dot + math.tan(theta_e) / (k2 * math.cos(theta_e) ** 2) * th_dot
        expected = -k1 * v_r * (x_e + y_e * math.tan(theta_e)) ** 2 - k3 / k2 * v_r * math.tan(theta_e) ** 2
        assert v_dot == pytest.approx(expected, abs=1e-9)


def test_morin_vehicle_reference_regulates_the_gap() -> None:
    ctl = controllers.make("morin", overrides={"reference": "vehicle"})
    path = StraightX()
    ctl.compute(obs(10.0, 0.0, 0.0), path, DT)
    for _ in range(10):  # the reference vehicle drives on while the vehicle stays put: it must speed up
        cmd = ctl.compute(obs(10.0, 0.0, 0.0), path, DT)
    gap = ctl.diagnostics()["along_track_error_m"]
    assert gap == pytest.approx(-10 * DT * ctl.params.reference_speed_mps)
    assert cmd.speed_mps == pytest.approx(ctl.params.reference_speed_mps * (1 - ctl.params.k1 * gap))


def test_morin_closest_reference_never_moves_back() -> None:
    ctl = controllers.make("morin")
    path = StraightX()
    ctl.compute(obs(10.0, 0.0, 0.0), path, DT)
    ctl.compute(obs(9.5, 0.0, 0.0), path, DT)
    assert ctl.diagnostics()["ref_s_m"] == pytest.approx(10.0)


def test_morin_clips_heading_and_saturates() -> None:
    ctl = MorinController(MorinParams(max_speed_mps=6.0, max_yaw_rate_radps=0.7))
    cmd = ctl.compute(obs(10.0, 0.0, math.pi / 2), StraightX(), DT)  # tan and 1/cos would be infinite
    assert math.isfinite(cmd.speed_mps) and abs(cmd.speed_mps) <= 6.0
    assert cmd.yaw_rate_radps == pytest.approx(-0.7)


def test_hbz_on_path_gives_no_nan_and_no_turn() -> None:
    """Starting exactly on a straight: d = 0, where eq. 13's |sin d|/(sin d cos d) is 0/0."""
    ctl = controllers.make("hbz")
    for k in range(5):
        cmd = ctl.compute(obs(10.0 + k * 0.1, 0.0, 0.0, t=k * DT), StraightX(), DT)
        assert math.isfinite(cmd.speed_mps) and math.isfinite(cmd.yaw_rate_radps)
        assert cmd.yaw_rate_radps == 0.0
    # V = 0 < ε: v = α V_m / (1 + |y c|) = V_m on a straight.
    assert cmd.speed_mps == pytest.approx(ctl.params.max_track_speed_mps)


def test_hbz_speed_law_far_from_path_halves_the_track_speed() -> None:
    """V ≥ ε with the ideal ICRs: the inner track stops and the outer runs at V_m, so v = V_m/2 (eq. 15–16)."""
    ctl = controllers.make("hbz")
    cmd = ctl.compute(obs(10.0, 2.0, 0.0, yaw_rate=0.1), StraightX(), DT)
    assert cmd.speed_mps == pytest.approx(0.5 * ctl.params.max_track_speed_mps)


def test_hbz_facing_backwards_stays_finite() -> None:
    ctl = controllers.make("hbz")
    cmd = ctl.compute(obs(10.0, 0.5, math.pi - 1e-3), StraightX(), DT)
    # Left of the path facing −x: the short way to ψ = −θ_a tanh(0.5) is counter-clockwise (towards −y).
    assert math.isfinite(cmd.yaw_rate_radps) and cmd.yaw_rate_radps > 0


def test_adrc_with_nominal_estimates_equals_morin() -> None:
    path = LeftCircle(6.0)
    for pose in [(1.0, 0.3, 0.2), (2.0, -0.4, -0.1), (0.5, 0.0, 0.5)]:
        adrc, morin = controllers.make("adrc"), controllers.make("morin")
        a, m = adrc.compute(obs(*pose), path, DT), morin.compute(obs(*pose), path, DT)
        assert a.speed_mps == pytest.approx(m.speed_mps, rel=1e-12)
        assert a.yaw_rate_radps == pytest.approx(m.yaw_rate_radps, rel=1e-12)
        assert adrc.diagnostics()["alpha_3"] == 1.0 and adrc.diagnostics()["beta_3"] == 0.0


def test_adrc_compensates_estimated_disturbances() -> None:
    adrc = controllers.make("adrc")
    path = StraightX()
    adrc.compute(obs(10.0, 0.3, 0.1), path, DT)
    adrc.ekf.x[3:9, 0] = (0.5, 0.8, 0.25, 0.1, -0.2, 0.05)
    adrc.ekf.x[9:, 0] = 0.0
    cmd = adrc.compute(obs(10.1, 0.3, 0.1, new=False), path, DT)  # predict only: the estimates stay
    d = adrc.diagnostics()
    v, w, th = d["uncompensated_speed_mps"], d["uncompensated_yaw_rate_radps"], 0.1
    alpha, beta = (d["alpha_1"], d["alpha_2"], d["alpha_3"]), (d["beta_1"], d["beta_2"], d["beta_3"])
    expected_v = (math.cos(th) * (v * math.cos(th) - beta[0]) / alpha[0]
                  + math.sin(th) * (v * math.sin(th) - beta[1]) / alpha[1])
    assert cmd.speed_mps == pytest.approx(expected_v, rel=1e-9)
    assert cmd.yaw_rate_radps == pytest.approx((w - beta[2]) / alpha[2], rel=1e-9)
    # The compensated command makes the disturbed model reproduce the nominal yaw rate.
    assert alpha[2] * cmd.yaw_rate_radps + beta[2] == pytest.approx(w)


@pytest.mark.parametrize("alpha_3", [0.0, -0.5, 1e-12])
def test_adrc_never_divides_by_alpha_below_alpha_min(alpha_3: float) -> None:
    adrc = controllers.make("adrc", overrides={"alpha_min": 0.1})
    path = StraightX()
    adrc.compute(obs(10.0, 0.3, 0.0), path, DT)
    adrc.ekf.x[5, 0] = alpha_3
    adrc.ekf.x[8, 0] = 0.0
    adrc.ekf.x[9:, 0] = 0.0
    cmd = adrc.compute(obs(10.1, 0.3, 0.0, new=False), path, DT)
    d = adrc.diagnostics()
    assert d["alpha_3"] == pytest.approx(alpha_3) and d["alpha_3_clamped"] == 0.1
    assert math.isfinite(cmd.yaw_rate_radps)
    expected = min(max(d["uncompensated_yaw_rate_radps"] / 0.1, -50.0), 50.0)
    assert cmd.yaw_rate_radps == pytest.approx(expected)


def test_adrc_measured_input_uses_belt_speeds() -> None:
    adrc = controllers.make("adrc", overrides={"ekf_input": "measured"})
    path = StraightX()
    adrc.compute(obs(10.0, 0.0, 0.0, tracks=(0.0, 0.0)), path, DT)
    x_before = adrc.ekf.x.copy()
    adrc.compute(obs(10.0, 0.0, 0.0, new=False, tracks=(1.0, 3.0)), path, DT)  # v′ = 2, ω′ = 1 (L = 2)
    assert adrc.ekf.x[0, 0] - x_before[0, 0] == pytest.approx(2.0 * math.cos(0.5 * DT) * DT, rel=1e-9)
    assert adrc.ekf.x[2, 0] - x_before[2, 0] == pytest.approx(1.0 * DT)
    with pytest.raises(ValueError, match="track_speeds_mps"):
        adrc.compute(obs(10.0, 0.0, 0.0), path, DT)


def test_hbz_ekf_predicts_every_step_updates_only_on_new_pose() -> None:
    hbz = controllers.make("hbz")
    path = StraightX()
    hbz.compute(obs(10.0, 0.0, 0.0), path, DT)
    p_trace = np.trace(hbz.ekf.P[:3, :3])
    hbz.compute(obs(10.0, 0.0, 0.0, new=False), path, DT)
    assert np.trace(hbz.ekf.P[:3, :3]) > p_trace  # predicted, not updated
    p_trace = np.trace(hbz.ekf.P[:3, :3])
    hbz.compute(obs(10.1, 0.0, 0.0, new=True), path, DT)
    assert np.trace(hbz.ekf.P[:3, :3]) < p_trace


def test_reset_forgets_state() -> None:
    for name in controllers.CONTROLLER_NAMES:
        ctl = controllers.make(name)
        path = StraightX()
        first = ctl.compute(obs(10.0, 1.0, 0.2), path, DT)
        for k in range(20):
            ctl.compute(obs(12.0 + k, 0.5, 0.1, yaw_rate=0.2), path, DT)
        ctl.reset()
        again = ctl.compute(obs(10.0, 1.0, 0.2), path, DT)
        assert (again.speed_mps, again.yaw_rate_radps) == (first.speed_mps, first.yaw_rate_radps)


@pytest.mark.parametrize("name", controllers.CONTROLLER_NAMES)
def test_diagnostics_have_the_documented_keys(name: str) -> None:
    ctl = controllers.make(name)
    ctl.compute(obs(1.0, 0.2, 0.0), StraightX(), DT)
    keys = {"ref_s_m", "ref_x_m", "ref_y_m", "nominal_speed_mps", "nominal_yaw_rate_radps"}
    keys |= {"icr_y_left_m", "icr_y_right_m", "icr_x_c_m"} if name == "hbz" else set()
    keys |= {f"{p}_{i}" for p in ("alpha", "beta") for i in (1, 2, 3)} if name == "adrc" else set()
    diag = ctl.diagnostics()
    assert keys <= set(diag)
    assert all(isinstance(v, float) and math.isfinite(v) for v in diag.values())


# --------------------------------------------------------------------------- registry and validation
def test_registry_names_and_classes() -> None:
    classes = {"morin": MorinController, "adrc": AdrcController, "hbz": HbzController}
    for name in controllers.CONTROLLER_NAMES:
        for preset in controllers.PRESETS:
            ctl = controllers.make(name, preset)
            assert isinstance(ctl, classes[name]) and ctl.name == name


@pytest.mark.parametrize("name", controllers.CONTROLLER_NAMES)
def test_every_parameter_name_is_an_accepted_override(name: str) -> None:
    params = controllers.make_params(name, "paper-real")
    for key in controllers.parameter_names(name):
        value = getattr(params, key) if hasattr(params, key) else getattr(params.ekf, key[4:])
        if value is None:
            continue
        assert controllers.make_params(name, "paper-real", {key: value}) == params


def test_presets_follow_appendix_a() -> None:
    sim, real = controllers.make_params("hbz", "paper-sim"), controllers.make_params("hbz", "paper-real")
    assert (sim.k2, sim.max_track_speed_mps, sim.epsilon) == (100.0, 5.0, 0.15)
    assert (real.k2, real.max_track_speed_mps, real.epsilon) == (1.2, 1.0, 0.5)
    assert real.ekf.q_yaw_std_rad == pytest.approx(math.radians(15.0))
    adrc_real = controllers.make_params("adrc", "paper-real")
    assert adrc_real.ekf.p0_alpha_yaw_std == 0.2 and adrc_real.ekf.q_alpha_yaw_std == pytest.approx(math.radians(5))
    assert (adrc_real.k1, adrc_real.k2, adrc_real.k3) == (0.0, 0.1, 0.7)


@pytest.mark.parametrize(
    ("name", "preset", "overrides", "fragments"),
    [
        ("pid", "paper-sim", None, ["'pid'", "morin", "adrc", "hbz"]),
        ("morin", "paper-fast", None, ["'paper-fast'", "paper-sim", "paper-real"]),
        ("morin", "paper-sim", {"k4": 1.0}, ["'k4'", "1.0", "k1", "reference_speed_mps"]),
        ("morin", "paper-sim", {"k2": -1.0}, ["k2", "-1.0", "(0, inf)"]),
        ("morin", "paper-sim", {"reference": "nearest"}, ["reference", "'nearest'", "closest", "vehicle"]),
        ("adrc", "paper-sim", {"alpha_min": 0.0}, ["alpha_min", "0.0", "(0, 1)"]),
        ("adrc", "paper-sim", {"ekf_input": "both"}, ["ekf_input", "'both'", "commanded", "measured"]),
        ("hbz", "paper-sim", {"theta_a_rad": 2.0}, ["theta_a_rad", "2.0"]),
        ("hbz", "paper-sim", {"ekf_q_icr_std_m": -0.1}, ["ekf_q_icr_std_m", "-0.1", "[0, inf) m/s"]),
        ("hbz", "paper-sim", {"k1": "fast"}, ["k1", "'fast'"]),
    ],
)
def test_invalid_parameters_are_reported(name, preset, overrides, fragments) -> None:
    with pytest.raises(InvalidParameter) as info:
        controllers.make(name, preset, overrides)
    for fragment in fragments:
        assert fragment in str(info.value)


def test_integer_overrides_are_accepted() -> None:
    assert controllers.make_params("morin", overrides={"k2": 3}).k2 == 3.0


# --------------------------------------------------------------------------- closed loop (needs the lead's tracksim)
def _closed_loop(name: str, path, initial_pose, condition: str = "ideal", overrides=None):
    sim = pytest.importorskip("tracksim.core.sim")
    kinematic = pytest.importorskip("tracksim.core.kinematic")
    sensors = pytest.importorskip("tracksim.core.sensors")
    plant = kinematic.KinematicPlant.for_condition(condition)
    sensor = sensors.NavSensor(sensors.Sensors(noise=False), np.random.default_rng(0))
    return sim.run_closed_loop(plant, controllers.make(name, overrides=overrides), path, sensor, initial_pose,
                               sim.LoopConfig(timeout_s=60.0))


@pytest.mark.parametrize("name", controllers.CONTROLLER_NAMES)
@pytest.mark.parametrize("shape", ["straight", "circle"])
def test_converges_from_two_metre_offset(name: str, shape: str) -> None:
    paths = pytest.importorskip("tracksim.core.paths")
    if shape == "straight":
        path, start = paths.Course.straight(40.0), (0.0, 2.0, 0.0)
    else:
        path, start = paths.Course.circle(10.0, turns=1.0), (0.0, -2.0, 0.0)
    result = _closed_loop(name, path, start)
    assert result.status == "finished", result.reason
    y_e = result.trajectory["cross_track_error_m"]
    assert abs(y_e[0]) == pytest.approx(2.0, abs=1e-6)
    assert np.all(np.abs(y_e[-10:]) < 0.01)


@pytest.mark.parametrize("name", ["hbz", "adrc"])
def test_measured_and_commanded_ekf_input_agree_on_the_kinematic_plant(name: str) -> None:
    """The kinematic plant's belts follow the command exactly, so both EKF inputs give the same run."""
    paths = pytest.importorskip("tracksim.core.paths")
    path = paths.Course.circle(8.0, turns=0.5)
    runs = [_closed_loop(name, path, (0.0, 1.0, 0.0), "combined", {"ekf_input": mode})
            for mode in ("commanded", "measured")]
    assert runs[0].status == runs[1].status == "finished"
    np.testing.assert_allclose(runs[0].trajectory["cross_track_error_m"], runs[1].trajectory["cross_track_error_m"],
                               atol=1e-9)


def test_adrc_beats_morin_in_outward() -> None:
    """ADRC's α3 ≈ 0.2 compensation removes most of Morin's steady-state error on a circle (paper §5.1)."""
    paths = pytest.importorskip("tracksim.core.paths")
    path = paths.Course.circle(10.0, turns=1.0)
    errors = {}
    for name in ("morin", "adrc"):
        result = _closed_loop(name, path, (0.0, 0.0, 0.0), "outward")
        assert result.status == "finished", result.reason
        errors[name] = float(np.mean(np.abs(result.trajectory["cross_track_error_m"])))
    assert errors["adrc"] < 0.5 * errors["morin"]


def test_adrc_estimates_outward_alpha3_in_closed_loop() -> None:
    """Fed the applied U′, the EKF finds α3 = 0.2 on Outward (fed the nominal U it would settle near √0.2)."""
    paths = pytest.importorskip("tracksim.core.paths")
    s_course = paths.Course.from_segments(
        [paths.Arc(radius_m=8.0, angle_rad=math.pi / 2), paths.Arc(radius_m=8.0, angle_rad=-math.pi / 2)] * 3)
    result = _closed_loop("adrc", s_course, (0.0, 0.0, 0.0), "outward")
    assert result.status == "finished", result.reason
    alpha_3 = result.trajectory.diagnostics()["alpha_3"]
    np.testing.assert_allclose(alpha_3[len(alpha_3) // 2:], 0.2, atol=0.02)


class QuarterArc:
    """Left quarter circle of radius R from the origin heading +x to (R, R) heading +y (exact PathLike)."""

    radius_m = 4.0

    @property
    def length_m(self) -> float:
        return 0.5 * math.pi * self.radius_m

    def pose_at(self, s_m: float) -> tuple[float, float, float]:
        phi = min(max(s_m, 0.0), self.length_m) / self.radius_m
        return self.radius_m * math.sin(phi), self.radius_m * (1.0 - math.cos(phi)), phi

    def curvature_at(self, s_m: float) -> float:
        return 1.0 / self.radius_m


def test_morin_reference_beyond_the_ends_is_the_straight_extension() -> None:
    """Behind the start and past the end the reference continues along the end tangent with zero curvature
    (a vehicle that starts behind the path, or overshoots its end, is led onto the line, not to a clamped point)."""
    from tracksim_controllers.morin import reference_pose

    arc, r = QuarterArc(), QuarterArc.radius_m
    assert reference_pose(arc, arc.length_m + 2.0) == pytest.approx((r, r + 2.0, 0.5 * math.pi, 0.0))
    assert reference_pose(arc, -3.0) == pytest.approx((-3.0, 0.0, 0.0, 0.0))
    inside = 0.5 * arc.length_m
    assert reference_pose(arc, inside) == pytest.approx((*arc.pose_at(inside), 1.0 / r))
    assert reference_pose(StraightX(10.0), 12.5) == pytest.approx((12.5, 0.0, 0.0, 0.0))


def test_morin_projection_continues_beyond_both_ends() -> None:
    """The arc length of a vehicle behind the start is negative (its distance behind), past the end L + distance;
    inside, the plain closest point."""
    from tracksim_controllers.morin import closest_arc_length, initial_projection

    path = StraightX(10.0)
    assert initial_projection(path, -3.0, 0.5) == pytest.approx(-3.0)
    assert closest_arc_length(path, -2.0, -0.4, 0.0, 3.0) == pytest.approx(-2.0)
    assert closest_arc_length(path, -0.4, 0.3, 0.0, 3.0) == pytest.approx(-0.4)  # a little behind is behind too
    assert closest_arc_length(path, 13.0, 0.4, 10.0, 3.0) == pytest.approx(13.0)
    assert closest_arc_length(path, 5.0, 0.4, 5.0, 3.0) == pytest.approx(5.0)
    assert initial_projection(path, 0.0, 1.0) == pytest.approx(0.0)


def test_morin_starting_behind_the_path_drives_onto_it_along_the_extension() -> None:
    """Two metres behind the start, on the line: no turn, the reference speed, y_e = 0 and x_e = 0 (closest point
    on the extension)."""
    controller = MorinController(MorinParams(reference_speed_mps=1.0))
    command = controller.compute(Observation(0.0, np.array([-2.0, 0.0, 0.0]), True, 0.0), StraightX(10.0), 0.02)
    assert command.yaw_rate_radps == pytest.approx(0.0, abs=1e-12)
    assert command.speed_mps == pytest.approx(1.0)
    diag = controller.diagnostics()
    assert diag["ref_s_m"] == pytest.approx(-2.0) and diag["cross_track_error_m"] == pytest.approx(0.0)


def test_adrc_diagnostics_report_each_disturbance_estimate_and_its_clamp() -> None:
    """alpha_i / beta_i are the EKF's components in order, alpha_i_clamped the values the law divides by."""
    controller = AdrcController()
    path = StraightX(50.0)
    for k in range(30):
        pose = np.array([0.1 * k, 0.3 + 0.01 * k, 0.05], dtype=float)
        controller.compute(Observation(0.02 * k, pose, True, 0.2), path, 0.02)
    controller.ekf.x[3:6, 0] = [0.05, 1.7, 9.0]  # one below alpha_min, one inside, one above alpha_max
    controller.ekf.x[6:9, 0] = [0.1, -0.2, 0.3]
    controller.compute(Observation(0.6, np.array([3.0, 0.6, 0.05]), False, 0.2), path, 0.02)
    diag, p = controller.diagnostics(), controller.params
    alpha, beta = controller.ekf.alpha, controller.ekf.beta
    assert [diag[f"alpha_{i}"] for i in (1, 2, 3)] == pytest.approx(list(alpha))
    assert [diag[f"beta_{i}"] for i in (1, 2, 3)] == pytest.approx(list(beta))
    assert len(set(alpha)) == 3 and len(set(beta)) == 3
    assert [diag[f"alpha_{i}_clamped"] for i in (1, 2, 3)] == pytest.approx(
        [min(max(a, p.alpha_min), p.alpha_max) for a in alpha])


def test_start_arc_length_finds_a_vehicle_placed_near_the_end_of_an_open_path() -> None:
    """Placed 0.2 m before the end of a 10 m straight, the vehicle starts there (the whole-path search reaches the
    end), not at the end of the first 5 m window."""
    from tracksim_controllers.types import start_arc_length

    assert start_arc_length(StraightX(10.0), 9.8, 0.3) == pytest.approx(9.8)
    assert start_arc_length(StraightX(10.0), 1.5, 0.3) == pytest.approx(1.5)


def test_invalid_parameter_rule_defaults_to_the_message() -> None:
    error = InvalidParameter("k2: -1 must be > 0", key="k2", value=-1)
    assert (error.key, error.value, error.rule) == ("k2", -1, "k2: -1 must be > 0")
    assert InvalidParameter("x", rule="must be > 0").rule == "must be > 0"


def test_morin_reference_at_the_ends_and_just_behind_the_start() -> None:
    """At s = 0 and s = L exactly the reference is the path's own (its curvature: the arc's 1/R); 0.5 m behind the
    start it is the extension (zero curvature), not the clamped start point."""
    from tracksim_controllers.morin import reference_pose

    arc, r = QuarterArc(), QuarterArc.radius_m
    assert reference_pose(arc, arc.length_m) == pytest.approx((r, r, 0.5 * math.pi, 1.0 / r))
    assert reference_pose(arc, 0.0) == pytest.approx((0.0, 0.0, 0.0, 1.0 / r))
    assert reference_pose(arc, 0.4) == pytest.approx((*arc.pose_at(0.4), 1.0 / r))
    assert reference_pose(arc, -0.5) == pytest.approx((-0.5, 0.0, 0.0, 0.0))


def test_morin_projection_of_a_vehicle_at_an_end_is_the_end() -> None:
    """Level with an end (along-track distance 0) the arc length is the end itself, not moved along the extension."""
    from tracksim_controllers.morin import closest_arc_length

    path = StraightX(10.0)
    assert closest_arc_length(path, 10.0, 0.4, 10.0, 3.0) == 10.0
    assert closest_arc_length(path, 0.0, -0.4, 0.0, 3.0) == 0.0
    assert closest_arc_length(path, 10.5, 0.4, 10.0, 3.0) == pytest.approx(10.5)
    assert closest_arc_length(path, -0.5, 0.4, 0.0, 3.0) == pytest.approx(-0.5)


def test_morin_projection_hint_behind_the_start_searches_from_the_start() -> None:
    """A reference behind the start (s < 0) searches its window from s = 0: a vehicle 2.5 m along the path is found
    there (a window around the negative hint would end before it)."""
    from tracksim_controllers.morin import closest_arc_length

    assert closest_arc_length(StraightX(10.0), 2.5, 0.3, -5.0, 3.0) == pytest.approx(2.5)


def test_morin_default_window_keeps_the_reference_on_its_leg_of_a_hairpin() -> None:
    """A hairpin: 5 m along +x, a 1 m half circle, back along y = 2. A vehicle at (4, 1.2) is nearer the return leg
    (0.8 m, about 5 m further along the path) than its own (1.2 m); the default 3 m window does not jump there."""
    from tracksim.core.paths import Arc, Course, Straight
    from tracksim_controllers.morin import closest_arc_length

    hairpin = Course.from_segments(
        [Straight(length_m=5.0), Arc(radius_m=1.0, angle_rad=math.pi), Straight(length_m=5.0)])
    window = MorinParams().projection_window_m
    assert closest_arc_length(hairpin, 4.0, 1.2, 4.0, window) == pytest.approx(4.0, abs=0.02)
    return_leg = closest_arc_length(hairpin, 4.0, 1.2, 4.0, 2.5 * window)
    assert return_leg == pytest.approx(5.0 + math.pi + 1.0, abs=0.05)


@pytest.mark.parametrize("reference_speed", [1.5, -1.5])
def test_morin_law_in_reverse_uses_the_magnitude_of_the_reference_speed(reference_speed: float) -> None:
    """The Handbook law's gains scale with |v_r| (and w2's cross-track term with v_r itself): checked for reverse
    driving against the formula written out here."""
    from tracksim_controllers.morin import morin_law

    x_e, y_e, th_e, k1, k2, k3, w_r = 0.3, -0.4, 0.2, 0.9, 2.5, 1.7, 0.1
    v, omega = morin_law(x_e, y_e, th_e, reference_speed, w_r, k1, k2, k3, 1.4)
    w1 = -k1 * abs(reference_speed) * (x_e + y_e * math.tan(th_e))
    w2 = -k2 * reference_speed * y_e - k3 * abs(reference_speed) * math.tan(th_e)
    assert v == pytest.approx((reference_speed + w1) / math.cos(th_e), rel=1e-12)
    assert omega == pytest.approx(w2 * math.cos(th_e) ** 2 + w_r, rel=1e-12)


@pytest.mark.parametrize("name", ["adrc", "hbz"])
def test_reset_reinitialises_the_ekf_at_the_origin(name: str) -> None:
    """After a run moved the EKF's pose, reset() puts it back at (0, 0, 0) (the next compute starts it afresh; a
    user reading the filter between reset and that compute sees no stale state)."""
    controller = controllers.make(name, "paper-sim")
    path = StraightX(50.0)
    for k in range(30):
        controller.compute(Observation(0.02 * k, np.array([0.5 + 0.1 * k, 0.3 + 0.01 * k, 0.2]), True, 0.2), path,
                           0.02)
    assert np.abs(controller.ekf.x[:3, 0]).min() > 0.1
    controller.reset()
    np.testing.assert_array_equal(controller.ekf.x[:3, 0], [0.0, 0.0, 0.0])


@pytest.mark.parametrize("name", ["adrc", "hbz"])
def test_diagnostics_report_the_ekf_pose_estimate(name: str) -> None:
    """ekf_x_m, ekf_y_m, ekf_yaw_rad are the filter's x̂, ŷ, θ̂ (three different values here)."""
    controller = controllers.make(name, "paper-sim")
    path = StraightX(50.0)
    for k in range(5):
        controller.compute(Observation(0.02 * k, np.array([1.0 + 0.1 * k, 0.4, 0.25]), k % 2 == 0, 0.2), path, 0.02)
    diag = controller.diagnostics()
    estimate = controller.ekf.x.ravel()[:3]
    assert len(set(estimate.tolist())) == 3
    assert (diag["ekf_x_m"], diag["ekf_y_m"], diag["ekf_yaw_rad"]) == tuple(estimate.tolist())


def _diagonal_straight():
    """A 20 m straight from (3, 4) heading 0.6 rad (no coordinate of its points is 0), and its unit normal."""
    from tracksim.core.paths import Course

    return Course.straight(20.0, start=(3.0, 4.0, 0.6)), np.array([-math.sin(0.6), math.cos(0.6)])


@pytest.mark.parametrize(("along_m", "expected_m"), [(6.5, 5.0), (6.6, 6.6), (3.0, 3.0), (12.0, 12.0)])
def test_start_arc_length_prefers_the_first_window_unless_elsewhere_is_a_quarter_window_closer(
        along_m: float, expected_m: float) -> None:
    """0.3 m beside the straight at s = 6.5: the first 5 m window's closest point (s ≈ 5, 1.5 m away) is within a
    quarter window (1.25 m) of the true closest (0.3 m), so the run starts at 5; at s = 6.6 (1.6 m) it is not."""
    from tracksim_controllers.types import start_arc_length

    path, normal = _diagonal_straight()
    x, y = np.array(path.pose_at(along_m)[:2]) + 0.3 * normal
    # (the course's windowed projection reaches one 2 cm sample past the window: s = 5.02)
    assert start_arc_length(path, float(x), float(y), 5.0) == pytest.approx(expected_m, abs=0.05)


def test_start_arc_length_default_window_is_five_metres() -> None:
    """With the default window a vehicle 0.3 m beside s = 6 starts at s = 5 (within a quarter of 5 m)."""
    from tracksim_controllers.types import start_arc_length

    path, normal = _diagonal_straight()
    x, y = np.array(path.pose_at(6.0)[:2]) + 0.3 * normal
    assert start_arc_length(path, float(x), float(y)) == pytest.approx(5.0, abs=0.05)


def test_parameter_class_finds_the_dataclass_that_holds_each_flat_key() -> None:
    """ekf_* keys belong to the EKF's dataclass, except the controllers' own ekf_input."""
    from tracksim_controllers import parameter_class
    from tracksim_controllers.hbz import HbzParams
    from tracksim_controllers.icr_ekf import IcrEkfParams

    assert parameter_class("hbz", "ekf_r_position_std_m") is IcrEkfParams
    assert parameter_class("hbz", "ekf_input") is HbzParams
    assert parameter_class("hbz", "k1") is HbzParams


@pytest.mark.parametrize("key", ["ekf_no_such_field", "r_position_std_m"])
def test_an_ekf_field_is_reached_only_through_its_prefix(key: str) -> None:
    """``ekf_`` + an EKF field is an override; an unknown ekf_ key, or an EKF field without the prefix, is not."""
    with pytest.raises(InvalidParameter, match=key):
        controllers.make_params("hbz", "paper-sim", {key: 0.5})
    assert controllers.make_params("hbz", "paper-sim", {"ekf_r_position_std_m": 0.5}).ekf.r_position_std_m == 0.5
