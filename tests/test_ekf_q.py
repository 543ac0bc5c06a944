"""Process noise of both EKFs: Γ = Δt·I (paper eq. 28, 62), so one prediction adds Δt²·Q_table to Φ P Φᵀ.

Each σ is different, so a Q entry put on the wrong state is caught, and two step sizes tell Δt² from Δt.
"""

from __future__ import annotations

import numpy as np
import pytest

from tracksim_controllers import disturbance_ekf, icr_ekf
from tracksim_controllers.disturbance_ekf import DisturbanceEkf, DisturbanceEkfParams
from tracksim_controllers.icr_ekf import IcrEkf, IcrEkfParams

ICR_Q = {"q_position_std_m": 0.3, "q_yaw_std_rad": 0.07, "q_icr_std_m": 0.02}
DIST_Q = {"q_position_std_m": 0.3, "q_yaw_std_rad": 0.07, "q_alpha_xy_std": 0.05, "q_alpha_yaw_std": 0.11,
          "q_beta_std": 0.013, "q_rate_std": 0.004}
NEVER_HELD = {"min_excitation_speed_mps": 0.0, "min_excitation_yaw_rate_radps": 0.0}


def icr_q_table() -> np.ndarray:
    q = ICR_Q
    return np.diag(np.square([q["q_position_std_m"]] * 2 + [q["q_yaw_std_rad"]] + [q["q_icr_std_m"]] * 3))


def disturbance_q_table() -> np.ndarray:
    q = DIST_Q
    stds = ([q["q_position_std_m"]] * 2 + [q["q_yaw_std_rad"]] + [q["q_alpha_xy_std"]] * 2 + [q["q_alpha_yaw_std"]]
            + [q["q_beta_std"]] * 3 + [q["q_rate_std"]] * 6)
    return np.diag(np.square(stds))


@pytest.mark.parametrize("dt", [0.02, 0.3])
def test_icr_ekf_adds_dt_squared_q_table(dt: float) -> None:
    ekf = IcrEkf(IcrEkfParams(**ICR_Q))
    ekf.initialize((1.0, 2.0, 0.3))
    ekf.x[3:, 0] = (2.0, -1.5, 0.2)
    prior_x, prior_p = ekf.x.copy(), ekf.P.copy()
    u = (1.0, 2.5)
    ekf.predict_step(u, dt)
    phi = icr_ekf.process_jacobian(prior_x, u, dt)
    np.testing.assert_allclose(ekf.P, phi @ prior_p @ phi.T + dt**2 * icr_q_table(), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("dt", [0.02, 0.3])
def test_icr_ekf_unexcited_adds_only_the_pose_block(dt: float) -> None:
    ekf = IcrEkf(IcrEkfParams(**ICR_Q))
    ekf.initialize((1.0, 2.0, 0.3))
    prior_x, prior_p = ekf.x.copy(), ekf.P.copy()
    u = (1.7, 1.7)
    ekf.predict_step(u, dt)
    phi = icr_ekf.process_jacobian(prior_x, u, dt)
    q = dt**2 * icr_q_table()
    q[3:, 3:] = 0.0
    np.testing.assert_allclose(ekf.P, phi @ prior_p @ phi.T + q, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("integrator", ["midpoint", "euler"])
@pytest.mark.parametrize("dt", [0.02, 0.3])
def test_disturbance_ekf_adds_dt_squared_q_table(dt: float, integrator: str) -> None:
    ekf = DisturbanceEkf(DisturbanceEkfParams(integrator=integrator, **DIST_Q, **NEVER_HELD))
    ekf.initialize((1.0, 2.0, 0.3))
    ekf.x[3:9, 0] = (0.8, 0.9, 0.4, 0.05, -0.02, 0.1)
    ekf.x[9:, 0] = (0.01, -0.02, 0.03, 0.0, 0.01, -0.01)
    prior_x, prior_p = ekf.x.copy(), ekf.P.copy()
    u = (1.5, 0.4)
    ekf.predict_step(u, dt)
    phi = disturbance_ekf.process_jacobian(prior_x, u, dt, integrator)
    np.testing.assert_allclose(ekf.F, phi)
    np.testing.assert_allclose(ekf.x, disturbance_ekf.process_model(prior_x, u, dt, integrator), rtol=1e-12)
    np.testing.assert_allclose(ekf.P, phi @ prior_p @ phi.T + dt**2 * disturbance_q_table(), rtol=1e-12,
                               atol=1e-15)


def test_q_is_cached_per_step_size_without_mixing_them() -> None:
    """Alternating step sizes: each prediction uses its own Δt² Q (the per-Δt cache must not leak)."""
    for ekf, table in ((IcrEkf(IcrEkfParams(**ICR_Q)), icr_q_table()),
                       (DisturbanceEkf(DisturbanceEkfParams(**DIST_Q, **NEVER_HELD)), disturbance_q_table())):
        ekf.initialize((0.0, 0.0, 0.0))
        for dt in (0.02, 0.1, 0.02):
            ekf.P = np.zeros_like(ekf.P)
            ekf.predict_step((1.0, 1.3), dt)
            np.testing.assert_allclose(ekf.P, dt**2 * table, rtol=1e-12, atol=0.0)


# ------------------------------------------------------------------ disturbance EKF: unexcited α's are held
def _drive(ekf: DisturbanceEkf, seconds: float, command, dt: float = 0.02) -> None:
    for k in range(int(round(seconds / dt))):
        ekf.predict_step(command(k * dt), dt)


def test_no_alpha_is_held_during_the_first_window() -> None:
    ekf = DisturbanceEkf()
    ekf.initialize((0.0, 0.0, 0.0))
    _drive(ekf, 0.9 * ekf.params.excitation_window_s, lambda t: (2.0, 0.0))
    assert ekf.held == (False, False, False)


def test_a_straight_at_constant_speed_holds_every_alpha() -> None:
    """v cos θ, v sin θ and ω constant: no α can be told from its β, so α and α̇ neither drift nor random-walk."""
    ekf = DisturbanceEkf()
    ekf.initialize((0.0, 0.0, 0.0))
    _drive(ekf, 3 * ekf.params.excitation_window_s, lambda t: (2.0, 0.0))
    assert ekf.held == (True, True, True)
    ekf.x[9:12, 0] = (0.1, -0.2, 0.3)  # rates of the α's
    prior_x, prior_p = ekf.x.copy(), ekf.P.copy()
    dt = 0.02
    ekf.predict_step((2.0, 0.0), dt)
    np.testing.assert_array_equal(ekf.x[3:6], prior_x[3:6])
    np.testing.assert_allclose(ekf.x[6:9, 0], prior_x[6:9, 0] + dt * prior_x[12:15, 0])  # β's still move
    phi = disturbance_ekf.process_jacobian(prior_x, (2.0, 0.0), dt, "midpoint", (True, True, True))
    q = dt**2 * np.array(ekf.q_table)
    for i in (3, 4, 5, 9, 10, 11):
        q[i, i] = 0.0
    np.testing.assert_allclose(ekf.P, phi @ prior_p @ phi.T + q, rtol=1e-12, atol=1e-18)
    assert np.all(phi[3:6, 9:12] == 0.0) and np.allclose(np.diag(phi[6:9, 12:15]), dt)


def test_turning_excites_every_alpha_and_straight_x_holds_only_alpha1_alpha2() -> None:
    """A weaving course excites all three; a straight with a zig-zagging yaw rate excites α3 only."""
    weaving = DisturbanceEkf()
    weaving.initialize((0.0, 0.0, 0.0))
    _drive(weaving, 10.0, lambda t: (2.0 + 0.5 * np.sin(0.7 * t), 1.0 * np.sin(1.3 * t)))
    assert weaving.held == (False, False, False)
    zigzag = DisturbanceEkf()
    zigzag.initialize((0.0, 0.0, 0.0))
    _drive(zigzag, 10.0, lambda t: (2.0, 0.3 if int(t / 0.1) % 2 else -0.3))  # ±0.006 rad heading wiggle
    assert zigzag.held == (True, True, False)


def test_held_model_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(3)
    x = np.concatenate([[1.0, 2.0, 0.4], 1.0 + 0.2 * rng.standard_normal(3), 0.1 * rng.standard_normal(9)])
    u, dt, held = (1.5, 0.4), 0.05, (True, False, True)
    jac = disturbance_ekf.process_jacobian(x, u, dt, "midpoint", held)
    step = 1e-6
    for j in range(15):
        dx = np.zeros(15)
        dx[j] = step
        col = (disturbance_ekf.process_model(x + dx, u, dt, "midpoint", held)
               - disturbance_ekf.process_model(x - dx, u, dt, "midpoint", held)).ravel() / (2 * step)
        np.testing.assert_allclose(jac[:, j], col, atol=1e-7)


def test_icr_jacobian_with_the_spread_frozen_matches_finite_differences_in_x_c() -> None:
    """|y_L − y_R| below the guard: D is frozen, and the x_c column is still the exact derivative (ω does not
    depend on x_c, v_y does)."""
    x = np.array([1.0, 2.0, 0.4, 0.05, -0.05, 0.3])
    u, dt, step = (1.0, 1.6), 0.05, 1e-6
    jac = icr_ekf.process_jacobian(x, u, dt)
    dx = np.zeros(6)
    dx[5] = step
    col = (icr_ekf.process_model(x + dx, u, dt) - icr_ekf.process_model(x - dx, u, dt)).ravel() / (2 * step)
    np.testing.assert_allclose(jac[:, 5], col, atol=1e-8)
