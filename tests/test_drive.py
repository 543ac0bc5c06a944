"""The track drive's imperfections (``tracksim.physics.drive``): dead band and gain errors in closed form, their
statistics, and reproducibility from the generator. The lag and rate limit are tested in ``test_vehicle.py``."""

from __future__ import annotations

import dataclasses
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


# ---------------------------------------------------------------------------------------------- drive-force limit
LIMITED = DriveParams(max_speed_mps=5.0, max_accel_mps2=2.0, time_constant_s=0.2, max_force_n=6000.0,
                      belt_mass_kg=150.0)


def test_below_the_force_limit_the_drive_is_exactly_the_speed_law() -> None:
    free, limited = TrackDrive(LIMITED), TrackDrive(LIMITED)
    for k in range(40):
        cmd = (2.0 - 0.1 * k, -1.0 + 0.07 * k)
        # traction + slope·Δv + m_b·Δv/Δt stays under 6 kN: 5 kN at most, slope 1e4 N s/m, ramps of 0.04 m/s/step
        expected = free.update(*cmd, 0.02)
        assert limited.update(*cmd, 0.02, (5000.0, -4800.0), (1e4, 1e4)) == expected
        assert not limited.force_limited


def test_a_saturated_motor_decelerates_the_belt_at_the_force_balance() -> None:
    # Constant traction 9 kN (slope 0, a sliding contact) against a 6 kN motor: m_b dv/dt = 6 kN − 9 kN exactly.
    drive = TrackDrive(LIMITED)
    drive.reset(1.0, -1.0)
    dt = 0.002
    for step in range(1, 51):
        v_left, v_right = drive.update(1.0, -1.0, dt, (9000.0, -9000.0))
        assert drive.force_limited
        assert v_left == pytest.approx(1.0 - step * dt * 3000.0 / 150.0, abs=1e-12)
        assert v_right == pytest.approx(-v_left, abs=1e-12)            # reverse: the mirror image


def test_a_stiff_contact_settles_the_belt_where_the_traction_equals_the_limit_without_oscillating() -> None:
    """A sticking contact: F(v) = b (v − v₀) with b = 5·10⁵ N s/m (Δt b / m_b ≈ 7: an explicit Euler step of the
    belt's dynamics would oscillate and diverge). The linearly implicit update with the slope converges
    monotonically to F = F_max, i.e. v* = v₀ + F_max/b, and the motor holds it there."""
    b, v0, dt = 5e5, 0.2, 0.002
    drive = TrackDrive(LIMITED)
    drive.reset(1.0, 1.0)
    v_star = v0 + LIMITED.max_force_n / b
    previous = 1.0
    for _ in range(200):
        v = drive.speeds_mps[0]
        v_new, _ = drive.update(1.0, 1.0, dt, (b * (v - v0), b * (drive.speeds_mps[1] - v0)), (b, b))
        assert v_star - 1e-9 <= v_new <= previous + 1e-12                 # monotone, never below v*
        previous = v_new
    assert previous == pytest.approx(v_star, rel=1e-6)
    # the explicit step (no slope) overshoots below v* at once: the reason for the implicit form
    explicit = TrackDrive(LIMITED)
    explicit.reset(1.0, 1.0)
    v_explicit, _ = explicit.update(1.0, 1.0, dt, (b * (1.0 - v0),) * 2)
    assert v_explicit < v0


def test_the_speed_loop_does_not_wind_up_while_the_motor_is_saturated() -> None:
    # Stalled at 0.2 m/s by the limit, then released: the lag starts from 0.2 m/s, not from where an unlimited
    # speed loop would have got to (1 m/s).
    b = 1e6                                           # a sticking contact whose traction reaches F_max at 0.2 m/s
    v0 = 0.2 - LIMITED.max_force_n / b
    drive = TrackDrive(LIMITED)
    drive.reset(0.2, 0.2)
    for _ in range(100):
        v = drive.speeds_mps
        drive.update(1.0, 1.0, 0.002, (b * (v[0] - v0), b * (v[1] - v0)), (b, b))
        assert drive.force_limited
    v_held = drive.speeds_mps[0]
    assert v_held == pytest.approx(0.2, abs=1e-6)
    released = drive.update(1.0, 1.0, 0.1)
    assert released[0] == pytest.approx(lag_rate_limited_step(v_held, 1.0, 0.1, 0.2, 2.0), abs=1e-12)


def test_drive_params_reject_a_non_positive_force_limit_or_belt_mass() -> None:
    with pytest.raises(ValueError, match="max_force_n"):
        DriveParams(max_force_n=0.0)
    with pytest.raises(ValueError, match="belt_mass_kg"):
        DriveParams(belt_mass_kg=-1.0)
    assert DriveParams(max_force_n=math.inf).max_force_n == math.inf


def test_a_kinematic_plant_through_the_drive_errors_moves_as_the_erroneous_commands_say() -> None:
    """WithDriveErrors (the kinematic plant's drive errors): the plant receives exactly (1 + g_i)·u_i, or 0 inside
    the dead band, with the gain errors of the same Gauss–Markov process as TrackDrive's (same generator draws)."""
    from tracksim.core.drive_errors import WithDriveErrors
    from tracksim.core.kinematic import KinematicPlant, integrate_constant_twist
    from tracksim_controllers.conventions import icr_body_twist

    errors = DriveErrors(gain_error_sigma=0.02, gain_error_correlation_s=5.0, dead_band_mps=0.05)
    plant = WithDriveErrors(KinematicPlant(1.3, -1.3, 0.1), errors, np.random.default_rng(5))
    mirror = TrackDrive(DriveParams(), errors, np.random.default_rng(5))   # the same process, read for its g
    pose = np.array([1.0, 2.0, 0.3])
    plant.reset(pose)
    mirror.reset()
    for commands in ((1.0, 0.8), (0.04, 1.2), (-0.5, 0.5)):
        state = plant.step(*commands, 0.02)
        mirror.update(*commands, 0.02)
        g = mirror.gain_error
        applied = [0.0 if abs(u) < 0.05 else u * (1.0 + g[i]) for i, u in enumerate(commands)]
        assert state.belt_speeds_mps == pytest.approx(tuple(applied), abs=1e-15)
        pose = integrate_constant_twist(pose, *icr_body_twist(*applied, 1.3, -1.3, 0.1), 0.02)
        np.testing.assert_allclose(state.pose, pose, atol=1e-12)
    assert plant.gauge_m == 2.0


def test_plant_drive_time_constant_s_replaces_the_vehicles_drive_lag_and_nothing_else() -> None:
    from tracksim.physics import terrain as T
    from tracksim.scenario import SCENARIOS_DIR, load_scenario, with_overrides

    scenario = load_scenario(SCENARIOS_DIR / "sand-straight-2m.toml")
    ground = T.flat(half_size_m=(6.0, 4.0), resolution=(13, 9), material="dry-sand")
    shipped = scenario.build_plant(ground, rng=np.random.default_rng(0)).params
    slow = with_overrides(scenario, {"plant.drive_time_constant_s": 0.4}).build_plant(
        ground, rng=np.random.default_rng(0)).params
    assert shipped.drive.time_constant_s == 0.15 and slow.drive.time_constant_s == 0.4
    assert slow == dataclasses.replace(shipped, drive=dataclasses.replace(shipped.drive, time_constant_s=0.4))
