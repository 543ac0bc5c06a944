"""Tests of the ICR EKF (paper eq. 17–44) and the disturbance EKF (eq. 50–71): Jacobians, filterpy wiring,
guards, and convergence to the true parameters on the ICR kinematic plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracksim_controllers import disturbance_ekf, icr_ekf
from tracksim_controllers.conventions import MIN_ICR_SPREAD_M, icr_body_twist, unicycle_to_tracks, wrap_angle
from tracksim_controllers.disturbance_ekf import DisturbanceEkf, DisturbanceEkfParams
from tracksim_controllers.icr_ekf import IcrEkf, IcrEkfParams


def _central_differences(f, x: np.ndarray, step: float = 1e-6) -> np.ndarray:
    x = x.astype(float)
    n = x.size
    jac = np.zeros((n, n))
    for j in range(n):
        dx = np.zeros(n)
        dx[j] = step
        plus, minus = f(x + dx).ravel(), f(x - dx).ravel()
        diff = plus - minus
        diff[2] = wrap_angle(diff[2])  # heading row
        jac[:, j] = diff / (2 * step)
    return jac


@pytest.mark.parametrize("seed", range(8))
def test_icr_jacobian_matches_finite_differences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    y_left = rng.uniform(0.5, 5.0)
    y_right = -rng.uniform(0.5, 5.0)
    state = np.array([rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-math.pi, math.pi),
                      y_left, y_right, rng.uniform(-0.5, 0.5)])
    u = rng.uniform(-3.0, 5.0, size=2)
    dt = rng.choice([0.02, 0.1, 0.3])
    analytic = icr_ekf.process_jacobian(state, u, dt)
    numeric = _central_differences(lambda s: icr_ekf.process_model(s, u, dt), state)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-8)


def test_icr_jacobian_has_the_corrected_paper_entries() -> None:
    """At small Δt the Φ14, Φ15, Φ24, Φ25 of the icr_ekf docstring (not the paper's eq. 33–37) hold to O(Δt²)."""
    y_left, y_right, x_c, theta = 2.0, -1.5, 0.3, 0.7
    v_left, v_right = 1.0, 3.0
    dt = 1e-4
    jac = icr_ekf.process_jacobian(np.array([0, 0, theta, y_left, y_right, x_c]), (v_left, v_right), dt)
    d, spread = v_left - v_right, y_left - y_right
    c, s = math.cos(theta), math.sin(theta)
    expected = {
        (0, 3): d * (y_right * c + x_c * s) * dt / spread**2,
        (0, 4): -d * (y_left * c + x_c * s) * dt / spread**2,
        (1, 3): d * (y_right * s - x_c * c) * dt / spread**2,
        (1, 4): -d * (y_left * s - x_c * c) * dt / spread**2,
    }
    for (i, j), value in expected.items():
        assert jac[i, j] == pytest.approx(value, rel=1e-3)
    paper_phi14 = ((v_left * y_right - v_right * y_left) * c + d * x_c * s) * dt / spread**2
    assert abs(jac[0, 3] - paper_phi14) > 0.1 * abs(paper_phi14)


@pytest.mark.parametrize("integrator", ["midpoint", "euler"])
@pytest.mark.parametrize("seed", range(6))
def test_disturbance_jacobian_matches_finite_differences(integrator: str, seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    state = rng.normal(size=15)
    state[2] = rng.uniform(-math.pi, math.pi)
    state[3:6] = rng.uniform(0.1, 2.0, size=3)
    u = np.array([rng.uniform(-2, 6), rng.uniform(-2, 2)])
    dt = rng.choice([0.02, 0.1, 0.3])
    analytic = disturbance_ekf.process_jacobian(state, u, dt, integrator)
    numeric = _central_differences(lambda s: disturbance_ekf.process_model(s, u, dt, integrator), state)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-8)


def test_euler_jacobian_is_paper_eq66() -> None:
    """With the Euler model the Jacobian is eq. 66 as printed (a, b, c, d at θ_{k−1}, Φ(3,9) = Δt)."""
    state = np.zeros(15)
    state[2], state[3:6] = 0.4, (0.9, 1.1, 0.5)
    v, omega, dt = 2.0, 0.3, 0.05
    jac = disturbance_ekf.process_jacobian(state, (v, omega), dt, "euler")
    assert jac[0, 2] == pytest.approx(-0.9 * v * math.sin(0.4) * dt)
    assert jac[0, 3] == pytest.approx(v * math.cos(0.4) * dt)
    assert jac[1, 2] == pytest.approx(1.1 * v * math.cos(0.4) * dt)
    assert jac[1, 4] == pytest.approx(v * math.sin(0.4) * dt)
    assert jac[2, 5] == pytest.approx(omega * dt)
    assert jac[2, 8] == pytest.approx(dt)
    assert np.allclose(np.diag(jac[3:9, 9:15]), dt)


def test_predict_sets_F_at_prior_state_and_scales_Q() -> None:
    ekf = IcrEkf()
    ekf.initialize((1.0, 2.0, 0.3))
    ekf.x[3:, 0] = (2.0, -1.5, 0.2)
    prior_x, prior_p = ekf.x.copy(), ekf.P.copy()
    u, dt = (1.0, 2.5), 0.05
    ekf.predict_step(u, dt)
    phi = icr_ekf.process_jacobian(prior_x, u, dt)
    np.testing.assert_allclose(ekf.F, phi)
    np.testing.assert_allclose(ekf.x, icr_ekf.process_model(prior_x, u, dt))
    np.testing.assert_allclose(ekf.P, phi @ prior_p @ phi.T + dt**2 * ekf.q_table)
    assert ekf.x.shape == (6, 1)


def test_icr_random_walk_frozen_on_straights() -> None:
    ekf = IcrEkf()
    ekf.initialize((0.0, 0.0, 0.0))
    p_icr = ekf.P[3:, 3:].copy()
    ekf.predict_step((2.0, 2.0), 0.02)
    np.testing.assert_allclose(ekf.P[3:, 3:], p_icr)
    ekf.predict_step((1.0, 2.0), 0.02)
    assert np.all(np.diag(ekf.P[3:, 3:]) > np.diag(p_icr))


@pytest.mark.parametrize("filter_cls", [IcrEkf, DisturbanceEkf])
def test_heading_residual_wraps(filter_cls) -> None:
    ekf = filter_cls()
    ekf.initialize((0.0, 0.0, math.pi - 0.01))
    ekf.update_pose(np.array([0.0, 0.0, -math.pi + 0.01]))  # 0.02 rad away across the ±π cut
    assert ekf.x.shape == (ekf.dim_x, 1)
    heading = float(ekf.x[2, 0])
    assert abs(wrap_angle(heading - math.pi)) < 0.02
    assert abs(heading) <= math.pi


@pytest.mark.parametrize("spread", [0.0, 1e-9, -1e-9, 0.05])
def test_icr_prediction_finite_when_spread_vanishes(spread: float) -> None:
    ekf = IcrEkf()
    ekf.initialize((0.0, 0.0, 0.0))
    ekf.x[3, 0], ekf.x[4, 0] = 0.3 + spread / 2, 0.3 - spread / 2
    for _ in range(50):
        ekf.predict_step((0.5, 2.0), 0.02)
        ekf.update_pose((0.01, 0.0, 0.0))
    assert np.all(np.isfinite(ekf.x)) and np.all(np.isfinite(ekf.P))
    assert abs(icr_ekf.guarded_spread(0.3, 0.3)) == MIN_ICR_SPREAD_M
    assert icr_ekf.guarded_spread(0.3, 0.3 + 1e-6) == -MIN_ICR_SPREAD_M  # sign kept


def _varied_track_speeds(t: float) -> tuple[float, float]:
    """Belt speeds with changing sum and difference (ICRs observable)."""
    v = 2.0 + 1.0 * math.sin(0.31 * t)
    omega_cmd = 1.2 * math.sin(0.53 * t) + 0.4 * math.sin(1.7 * t)
    return unicycle_to_tracks(v, omega_cmd)


def _truth_step(pose: np.ndarray, v_left: float, v_right: float, icrs, dt: float, substeps: int = 10) -> np.ndarray:
    v_x, v_y, omega = icr_body_twist(v_left, v_right, *icrs)
    h = dt / substeps
    for _ in range(substeps):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        pose = pose + h * np.array([v_x * c - v_y * s, v_x * s + v_y * c, omega])
    return pose


@pytest.mark.parametrize("icrs", [(5.0, -5.0, 0.0), (5.0, -3.0, -0.35)], ids=["outward", "combined"])
def test_icr_ekf_converges_to_true_icrs(icrs) -> None:
    rng = np.random.default_rng(7)
    dt = 0.02
    # Paper-sim Q, but an honest prior on the unknown terrain (paper-sim P0 = 0.01² m² needs ~100 s to get there).
    ekf = IcrEkf(IcrEkfParams(p0_icr_std_m=2.0))  # starts at the ideal ICRs (1, -1, 0)
    pose = np.array([0.0, 0.0, 0.0])
    ekf.initialize(pose)
    estimates = []
    for k in range(3000):
        u = _varied_track_speeds(k * dt)
        pose = _truth_step(pose, *u, icrs, dt)
        ekf.predict_step(u, dt)
        z = pose + np.array([rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, math.radians(1.0))])
        ekf.update_pose(z)
        estimates.append(ekf.icr)
    final = np.mean(estimates[-500:], axis=0)  # average out the residual measurement-noise wander
    np.testing.assert_allclose(final, icrs, atol=0.1)
    assert abs(estimates[-1][0] - estimates[-1][1] - (icrs[0] - icrs[1])) < 0.3


def test_disturbance_ekf_alpha3_converges_under_outward() -> None:
    """Outward (5, −5, 0) with the ideal split turns at ω′/5 and drives at v′: α3 = 0.2, the rest nominal."""
    rng = np.random.default_rng(3)
    dt = 0.02
    ekf = DisturbanceEkf(DisturbanceEkfParams())
    pose = np.array([0.0, 0.0, 0.0])
    ekf.initialize(pose)
    alpha_3 = []
    for k in range(3000):
        t = k * dt
        command = (2.0 + math.sin(0.3 * t), 1.5 * math.sin(0.5 * t) + 0.5 * math.sin(1.3 * t))
        pose = _truth_step(pose, *unicycle_to_tracks(*command), (5.0, -5.0, 0.0), dt)
        ekf.predict_step(command, dt)
        z = pose + np.array([rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, math.radians(1.0))])
        ekf.update_pose(z)
        alpha_3.append(ekf.alpha[2])
    assert abs(np.mean(alpha_3[-250:]) - 0.2) < 0.03
    assert np.all(np.isfinite(ekf.x))


def test_disturbance_ekf_initial_state_and_shapes() -> None:
    ekf = DisturbanceEkf()
    ekf.initialize(np.array([1.0, 2.0, 3.0]))
    assert ekf.x.shape == (15, 1)
    assert ekf.alpha == (1.0, 1.0, 1.0) and ekf.beta == (0.0, 0.0, 0.0)
    ekf.predict_step((1.0, 0.2), 0.02)
    ekf.update_pose([1.02, 2.0, 3.0])
    assert ekf.x.shape == (15, 1) and ekf.P.shape == (15, 15)
    np.testing.assert_allclose(ekf.P, ekf.P.T, atol=1e-15)


@pytest.mark.parametrize("filter_cls", [IcrEkf, DisturbanceEkf])
def test_update_pose_equals_filterpys_generic_update(filter_cls) -> None:
    """The H = [I₃ 0] specialisation of update_pose gives bit for bit filterpy's generic update."""
    from filterpy.kalman import ExtendedKalmanFilter

    from tracksim_controllers.pose_ekf import heading_residual

    rng = np.random.default_rng(11)
    fast, generic = filter_cls(), filter_cls()
    for ekf in (fast, generic):
        ekf.initialize((1.0, -2.0, 3.1))
    h = np.hstack([np.eye(3), np.zeros((3, fast.dim_x - 3))])
    for k in range(40):
        u = (1.0 + 0.5 * math.sin(0.3 * k), 1.5 + 0.4 * math.cos(0.2 * k))
        z = np.array([1.0 + 0.05 * k, -2.0 + 0.01 * k, wrap_angle(3.1 + 0.02 * k)]) + rng.normal(0.0, 0.01, 3)
        fast.predict_step(u, 0.02)
        generic.predict_step(u, 0.02)
        fast.update_pose(z)
        ExtendedKalmanFilter.update(generic, z.reshape(3, 1), HJacobian=lambda _x: h, Hx=lambda x: x[:3],
                                    residual=heading_residual)
        generic.x[2, 0] = wrap_angle(float(generic.x[2, 0]))
        for name in ("x", "P", "K", "S", "SI", "y", "z", "x_post", "P_post"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(generic, name), err_msg=name)


def test_update_pose_rejects_a_non_finite_covariance_like_filterpy() -> None:
    ekf = IcrEkf()
    ekf.P[0, 1] = ekf.P[1, 0] = math.nan
    with pytest.raises(ValueError, match="infs or NaNs"):
        ekf.update_pose((0.0, 0.0, 0.0))


@pytest.mark.parametrize("integrator", ["midpoint", "euler"])
def test_model_and_jacobian_in_one_call_match_the_separate_functions(integrator: str) -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        state6 = np.array([*rng.normal(size=3), rng.uniform(0.05, 3.0), -rng.uniform(-0.05, 3.0), rng.normal()])
        u = tuple(rng.uniform(-2.0, 4.0, size=2))
        f, jac = icr_ekf.process_model_and_jacobian(state6.reshape(6, 1), u, 0.02)
        np.testing.assert_array_equal(f, icr_ekf.process_model(state6, np.array(u), 0.02))
        np.testing.assert_array_equal(jac, icr_ekf.process_jacobian(state6, u, 0.02))
        state15 = rng.normal(size=15)
        f, jac = disturbance_ekf.process_model_and_jacobian(state15, u, 0.05, integrator)
        np.testing.assert_array_equal(f, disturbance_ekf.process_model(state15, u, 0.05, integrator))
        column = state15.reshape(15, 1)
        np.testing.assert_array_equal(jac, disturbance_ekf.process_jacobian(column, u, 0.05, integrator))
        jac[0, 0] = 7.0  # a fresh array each call: the cached Δt template is not shared
        assert disturbance_ekf.process_jacobian(state15, u, 0.05, integrator)[0, 0] == 1.0


def test_guarded_spread_floors_at_twenty_centimetres_keeping_the_sign() -> None:
    """|y_L − y_R| below the documented 0.2 m is raised to 0.2 m with its sign; a zero spread counts as positive."""
    from tracksim_controllers.icr_ekf import guarded_spread

    assert guarded_spread(0.05, -0.05) == pytest.approx(0.2, rel=1e-15)
    assert guarded_spread(-0.05, 0.05) == pytest.approx(-0.2, rel=1e-15)
    assert guarded_spread(0.7, 0.7) == pytest.approx(0.2, rel=1e-15)
    assert guarded_spread(0.3, 0.0) == 0.3
    assert guarded_spread(-1.0, 1.0) == -2.0


@pytest.mark.parametrize(("y_left", "y_right"), [(0.05, -0.05), (0.3, 0.36), (-0.4, -0.31)])
def test_icr_jacobian_matches_finite_differences_below_the_spread_floor(y_left: float, y_right: float) -> None:
    """|y_L − y_R| < 0.2 m: the model divides by the constant floor ±0.2 m, and Φ is that model's derivative (v_x, v_y
    linear in y_L, y_R, x_c; ω constant), not the one of the free spread."""
    state = np.array([1.0, -2.0, 0.4, y_left, y_right, 0.3])
    u, dt = np.array([0.4, 1.1]), 0.1
    analytic = icr_ekf.process_jacobian(state, u, dt)
    numeric = _central_differences(lambda s: icr_ekf.process_model(s, u, dt), state, step=1e-7)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-9)
    assert np.abs(analytic[:3, 3:]).max() > 0.01


@pytest.mark.parametrize(("y_left", "y_right"), [(0.05, 0.5), (0.5, 0.05), (0.1, -0.1)])
def test_icr_jacobian_of_a_free_spread_with_an_icr_near_the_centreline(y_left: float, y_right: float) -> None:
    """Spread ≥ 0.2 m (one ICR within 0.2 m of the centreline, or a spread of exactly 0.2 m): the free-spread
    derivative. One-sided differences on the free side of the floor (at exactly 0.2 m the floor is a kink)."""
    state = np.array([1.0, -2.0, 0.4, y_left, y_right, 0.3])
    u, dt, h = np.array([0.4, 1.1]), 0.1, 1e-7
    analytic = icr_ekf.process_jacobian(state, u, dt)
    sign = 1.0 if y_left > y_right else -1.0       # moving y_L this way (y_R the other) widens the spread
    for j, direction in ((3, sign), (4, -sign)):
        moved = state.copy()
        moved[j] += direction * h
        numeric = (icr_ekf.process_model(moved, u, dt) - icr_ekf.process_model(state, u, dt)).ravel() / (direction * h)
        np.testing.assert_allclose(analytic[:, j], numeric, rtol=1e-5, atol=1e-8)


def test_icr_random_walk_starts_above_the_documented_one_millimetre_per_second() -> None:
    """min_excitation_mps defaults to 1 mm/s: |v_L − v_R| = 1.5 mm/s excites the ICRs, 0.5 mm/s does not."""
    for difference, excited in ((1.5e-3, True), (1e-3, True), (0.5e-3, False)):
        ekf = IcrEkf()
        ekf.initialize((0.0, 0.0, 0.0))
        before = np.diag(ekf.P[3:, 3:]).copy()
        ekf.predict_step((0.0, difference), 0.02)             # exactly the threshold at 1e-3: "below" it is not
        assert bool(np.all(np.diag(ekf.P[3:, 3:]) > before)) == excited


@pytest.mark.parametrize("filter_cls", [IcrEkf, DisturbanceEkf])
def test_initialize_puts_the_estimate_at_the_given_pose_with_the_heading_wrapped(filter_cls) -> None:
    ekf = filter_cls()
    ekf.initialize((1.5, -2.25, 0.5 + 2 * math.pi))
    assert ekf.x[:3, 0].tolist() == pytest.approx([1.5, -2.25, 0.5], rel=1e-15)


def _excitation_after(seconds: float, speed_of_t, yaw_rate_of_t=lambda t: 0.0, heading: float = 0.0,
                      dt: float = 0.02) -> tuple[bool, bool, bool]:
    """Which α's the disturbance EKF holds after ``seconds`` of commands (v(t), ω(t)) from a start at ``heading``."""
    ekf = DisturbanceEkf()
    ekf.initialize((0.0, 0.0, heading))
    for k in range(round(seconds / dt)):
        ekf.predict_step((speed_of_t(k * dt), yaw_rate_of_t(k * dt)), dt)
    return ekf.held


def test_disturbance_ekf_holds_nothing_before_one_two_second_window_of_motion() -> None:
    """excitation_window_s defaults to 2 s: a straight at constant speed holds no α for 1.9 s, then α1, α2 and α3
    (no σ in any regressor: v cos θ is constant)."""
    assert _excitation_after(1.9, lambda t: 1.0) == (False, False, False)
    assert _excitation_after(2.1, lambda t: 1.0) == (True, True, True)


def test_disturbance_ekf_excitation_threshold_is_a_tenth_of_a_metre_per_second() -> None:
    """min_excitation_speed_mps defaults to 0.1 m/s: speed swinging by ±0.21 m/s along +x (running σ of v cos θ
    ≈ 0.15 m/s) excites α1; ±0.07 m/s (σ ≈ 0.05 m/s) does not. α2 (v sin θ = 0) and α3 (ω = 0) stay held."""
    assert _excitation_after(10.0, lambda t: 1.0 + 0.21 * math.sin(4 * math.pi * t)) == (False, True, True)
    assert _excitation_after(10.0, lambda t: 1.0 + 0.07 * math.sin(4 * math.pi * t)) == (True, True, True)


def _swing(amplitude: float, stop_s: float = math.inf):
    """v(t) = 1 + amplitude sin(4πt) [m/s] until ``stop_s``, then 1 m/s."""
    return lambda t: 1.0 + (amplitude * math.sin(4 * math.pi * t) if t < stop_s else 0.0)


def test_disturbance_ekf_excitation_builds_up_and_is_forgotten_over_the_window() -> None:
    """The running variance starts at 0 and forgets with τ = 2 s: just after the first window (2.1 s) a ±0.21 m/s
    swing already excites α1; 1 s after the swing stops α1 is still excited, 5 s after it is held again."""
    assert _excitation_after(2.1, _swing(0.21)) == (False, True, True)
    assert _excitation_after(7.0, _swing(0.21, stop_s=6.0)) == (False, True, True)
    assert _excitation_after(11.0, _swing(0.21, stop_s=6.0)) == (True, True, True)


def test_disturbance_ekf_excitation_uses_the_heading_of_the_estimate() -> None:
    """Heading north (θ = π/2) the speed swing is in v sin θ: α2 is excited, α1 (v cos θ ≈ 0) held."""
    assert _excitation_after(10.0, _swing(0.21), heading=0.5 * math.pi) == (True, False, True)


def test_disturbance_ekf_yaw_rate_threshold_is_five_hundredths_of_a_radian_per_second() -> None:
    """min_excitation_yaw_rate_radps defaults to 0.05 rad/s: ω swinging by ±0.1 rad/s (σ ≈ 0.07) excites α3, by
    ±0.035 rad/s (σ ≈ 0.025) it does not. The heading barely moves, so α1 and α2 stay held."""
    def omega(amplitude):
        return lambda t: amplitude * math.sin(4 * math.pi * t)

    assert _excitation_after(10.0, lambda t: 1.0, omega(0.1)) == (True, True, False)
    assert _excitation_after(10.0, lambda t: 1.0, omega(0.035)) == (True, True, True)


@pytest.mark.parametrize(("heading", "yaw_swing", "held"), [(0.5 * math.pi, 0.0, (True, False, True)),
                                                             (0.0, 0.12, (True, True, False))])
def test_disturbance_ekf_running_variance_of_every_regressor_starts_at_zero(heading, yaw_swing, held) -> None:
    """Just after the first window (2.1 s) a swing in v sin θ (heading north) or in ω already shows as excitation:
    the running variance of α2's and α3's regressors starts from 0, as α1's (the test above)."""
    speed = _swing(0.21) if yaw_swing == 0.0 else (lambda t: 1.0)
    assert _excitation_after(2.1, speed, lambda t: yaw_swing * math.sin(4 * math.pi * t), heading=heading) == held


def test_disturbance_ekf_judges_excitation_from_a_full_window_and_never_holds_at_a_zero_threshold() -> None:
    """Four 0.5 s steps make exactly the 2 s window: from then on a constant-speed straight holds every α; a
    threshold of 0 ("0 = never held") holds none, even with no variance at all."""
    def held_after(steps: int, **params: float) -> tuple[bool, bool, bool]:
        ekf = DisturbanceEkf(DisturbanceEkfParams(**params))
        ekf.initialize((0.0, 0.0, 0.0))
        for _ in range(steps):
            ekf.predict_step((1.0, 0.0), 0.5)
        return ekf.held

    assert held_after(3) == (False, False, False)
    assert held_after(4) == (True, True, True)
    assert held_after(4, min_excitation_speed_mps=0.0, min_excitation_yaw_rate_radps=0.0) == (False, False, False)
