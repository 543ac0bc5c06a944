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
    ekf = DisturbanceEkf(DisturbanceEkfParams(integrator=integrator, **DIST_Q))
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
                       (DisturbanceEkf(DisturbanceEkfParams(**DIST_Q)), disturbance_q_table())):
        ekf.initialize((0.0, 0.0, 0.0))
        for dt in (0.02, 0.1, 0.02):
            ekf.P = np.zeros_like(ekf.P)
            ekf.predict_step((1.0, 1.3), dt)
            np.testing.assert_allclose(ekf.P, dt**2 * table, rtol=1e-12, atol=0.0)
