"""Navigation measurements: rate, noise, latency, dropouts, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracksim.core.kinematic import KinematicPlant
from tracksim.core.sensors import NavSensor, Sensors


def _drive(config, seed=0, steps=2000, dt=0.01):
    plant = KinematicPlant()
    state = plant.reset([0.0, 0.0, 0.0])
    sensor = NavSensor(config, np.random.default_rng(seed))
    out = []
    for _ in range(steps):
        out.append((state, sensor.observe(state)))
        state = plant.step(1.0, 1.2, dt)
    return out


def test_rate_holds_pose_between_samples():
    rows = _drive(Sensors(rate_hz=10.0, noise=False), steps=1000, dt=0.01)
    fresh = [obs.pose_is_new for _, obs in rows]
    assert sum(fresh) == 100  # 10 s at 10 Hz
    held = [obs.pose for _, obs in rows[1:10]]
    assert all(np.array_equal(h, rows[0][1].pose) for h in held)


def test_noise_statistics_match_config():
    cfg = Sensors(rate_hz=100.0, position_noise_m=0.05, yaw_noise_rad=math.radians(2.0))
    rows = _drive(cfg, steps=5000)
    err = np.array([obs.pose - st.pose for st, obs in rows])
    err[:, 2] = np.remainder(err[:, 2] + np.pi, 2 * np.pi) - np.pi
    assert err[:, 0].std() == pytest.approx(0.05, rel=0.05)
    assert err[:, 1].std() == pytest.approx(0.05, rel=0.05)
    assert err[:, 2].std() == pytest.approx(math.radians(2.0), rel=0.05)
    assert abs(err[:, 0].mean()) < 0.005


def test_latency_delivers_old_poses():
    rows = _drive(Sensors(rate_hz=100.0, latency_s=0.2, noise=False), steps=500)
    for k in range(100, 500, 37):
        state_then = rows[k - 20][0]  # 0.2 s earlier at 100 Hz
        assert rows[k][1].pose == pytest.approx(state_then.pose, abs=1e-9)


def test_dropouts_lose_the_configured_fraction():
    rows = _drive(Sensors(rate_hz=100.0, dropout_probability=0.3), steps=5000)
    assert np.mean([obs.pose_is_new for _, obs in rows]) == pytest.approx(0.7, abs=0.03)


def test_same_seed_same_measurements_and_different_seed_differs():
    a = _drive(Sensors(), seed=3, steps=200)
    b = _drive(Sensors(), seed=3, steps=200)
    c = _drive(Sensors(), seed=4, steps=200)
    assert all(np.array_equal(x[1].pose, y[1].pose) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x[1].pose, y[1].pose) for x, y in zip(a, c, strict=True))


def test_track_speeds_reported_or_absent():
    rows = _drive(Sensors(noise=False), steps=3)
    assert rows[2][1].track_speeds_mps == (1.0, 1.2)
    assert _drive(Sensors(track_speed_source="none"), steps=2)[1][1].track_speeds_mps is None



def test_the_gyro_scale_factor_error_adds_k_times_the_turned_angle_and_decays_with_the_gnss_aiding() -> None:
    """heading_scale_error_sigma: per run one k; per fix e ← φ e + k Δψ (φ = exp(−Δt/τ)); with a long τ the heading
    error is k times the angle turned since the start, so a turn and the turn back leave no error."""
    from tracksim.core.plant import PlantState
    from tracksim.core.sensors import NavSensor, Sensors

    def errors(correlation_s: float, yaws: list[float]) -> list[float]:
        config = Sensors(rate_hz=10.0, position_noise_m=0.0, yaw_noise_rad=0.0, heading_scale_error_sigma=0.01,
                                 heading_drift_correlation_s=correlation_s)
        sensor = NavSensor(config, np.random.default_rng(4))
        out = []
        for i, yaw in enumerate(yaws):
            state = PlantState(time_s=0.1 * i, pose=np.array([0.0, 0.0, yaw]), twist=np.zeros(3),
                               belt_speeds_mps=(0.0, 0.0))
            out.append(float(sensor.observe(state).pose[2]) - yaw)
        return out

    yaws = [0.0, 0.2, 0.5, 1.0, 1.5, 1.0, 0.0]
    slow = errors(1e5, yaws)
    k = slow[4] / 1.5
    assert 0.0 < abs(k) < 0.05
    np.testing.assert_allclose(slow, [k * y for y in yaws], atol=1e-6)
    fast = errors(0.5, yaws)                       # φ = exp(−0.2): the aiding pulls the error back
    phi, e, expected = math.exp(-0.1 / 0.5), 0.0, [0.0]
    for before, after in zip(yaws, yaws[1:], strict=False):
        e = phi * e + k * (after - before)
        expected.append(e)
    np.testing.assert_allclose(fast, expected, rtol=1e-5, atol=1e-12)   # k read from the slow run to 1e-6
