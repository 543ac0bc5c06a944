"""The track drive's imperfections (``tracksim.physics.drive``): dead band and gain errors in closed form, their
statistics, and reproducibility from the generator. The lag and rate limit are tested in ``test_vehicle.py``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracksim.physics.drive import DriveErrors, DriveParams, TrackDrive, lag_rate_limited_step

PARAMS = DriveParams(max_speed_mps=5.0, max_accel_mps2=2.0, time_constant_s=0.2)


def test_dead_band_zeroes_commands_below_it_on_both_signs_and_tracks_the_rest() -> None:
    drive = TrackDrive(PARAMS, DriveErrors(dead_band_mps=0.05))
    for cmd_left, cmd_right in ((0.04, -0.04), (0.06, -0.06), (0.05, -0.05)):
        drive.reset()
        v_left, v_right = drive.update(cmd_left, cmd_right, 0.3)
        for cmd, v in ((cmd_left, v_left), (cmd_right, v_right)):
            expected = 0.0 if abs(cmd) < 0.05 else lag_rate_limited_step(0.0, cmd, 0.3, 0.2, 2.0)
            assert v == pytest.approx(expected, abs=1e-15), (cmd, v)
    # from motion, a command inside the band decays the belt towards 0 (it is a command of 0, not a hold)
    drive.reset(1.0, 1.0)
    assert drive.update(0.01, 0.01, 0.3) == pytest.approx((lag_rate_limited_step(1.0, 0.0, 0.3, 0.2, 2.0),) * 2)


def test_gain_error_is_an_exactly_stepped_gauss_markov_process_scaling_the_command() -> None:
    """Against the process written here from its definition: g₀ ~ N(0, σ²) at reset, g ← φg + σ√(1 − φ²)·z with
    φ = exp(−Δt/τ_g), then the belt tracks clip((1 + g)·u) through the lag (the same generator draws, in order)."""
    sigma, tau_g = 0.02, 5.0
    drive = TrackDrive(PARAMS, DriveErrors(gain_error_sigma=sigma, gain_error_correlation_s=tau_g),
                       np.random.default_rng(3))
    mirror = np.random.default_rng(3)
    drive.reset()
    g = mirror.standard_normal(2) * sigma
    assert drive.gain_error == pytest.approx(tuple(g), abs=1e-15)
    v = np.zeros(2)
    for dt, commands in ((0.5, (1.0, -2.0)), (0.02, (4.99, -4.99)), (3.0, (0.3, 0.3))):
        phi = math.exp(-dt / tau_g)
        g = phi * g + sigma * math.sqrt(1.0 - phi * phi) * mirror.standard_normal(2)
        speeds = drive.update(*commands, dt)
        assert drive.gain_error == pytest.approx(tuple(g), abs=1e-15)
        for i, u in enumerate(commands):
            target = min(max(u * (1.0 + g[i]), -5.0), 5.0)  # the gain acts before the speed limit
            v[i] = lag_rate_limited_step(v[i], target, dt, 0.2, 2.0)
        assert speeds == pytest.approx(tuple(v), abs=1e-12)


def test_gain_errors_start_stationary_and_are_independent_between_the_tracks() -> None:
    sigma = 0.03
    drive = TrackDrive(PARAMS, DriveErrors(gain_error_sigma=sigma), np.random.default_rng(11))
    starts = []
    for _ in range(4000):
        drive.reset()
        starts.append(drive.gain_error)
    g = np.array(starts)
    assert g.mean(axis=0) == pytest.approx((0.0, 0.0), abs=4 * sigma / math.sqrt(len(g)))
    assert g.std(axis=0) == pytest.approx((sigma, sigma), rel=0.06)
    assert abs(np.corrcoef(g[:, 0], g[:, 1])[0, 1]) < 0.06  # 3.8 standard errors of r = 0


def test_the_same_generator_state_gives_the_same_drive_and_a_different_one_does_not() -> None:
    errors = DriveErrors(gain_error_sigma=0.02, gain_error_correlation_s=1.0, dead_band_mps=0.02)

    def belt_speeds(seed: int) -> list[tuple[float, float]]:
        drive = TrackDrive(PARAMS, errors, np.random.default_rng(seed))
        drive.reset()
        return [drive.update(1.5, 1.0, 0.1) for _ in range(50)]

    assert belt_speeds(5) == belt_speeds(5)
    assert belt_speeds(5) != belt_speeds(6)
    # errors switched off draw nothing and need no generator
    assert TrackDrive(PARAMS, DriveErrors(), None).errors is None
