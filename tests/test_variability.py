"""Sources of field variability (issue 10): each does what its docstring says, measured on generated data."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracksim.core.plant import PlantState
from tracksim.core.seeding import SOURCE_SPAWN_KEYS, source_rng
from tracksim.core.sensors import NavSensor, Sensors
from tracksim.physics.drive import DriveErrors, DriveParams, TrackDrive
from tracksim.physics.soil_variation import SoilField, SoilVariation, gaussian_field
from tracksim.physics.terrain import ISO8608_GD_N0_M3, flat, iso8608_heights, with_iso8608_roughness


def _still(t: float) -> PlantState:
    return PlantState(time_s=t, pose=np.array([1.0, 2.0, 0.3]), twist=np.zeros(3), belt_speeds_mps=(0.0, 0.0))


def _errors(config: Sensors, n: int, seed: int = 0) -> np.ndarray:
    """Pose error (measured − true) of ``n`` consecutive fixes of a sensor watching a vehicle at rest."""
    sensor = NavSensor(config, np.random.default_rng(seed))
    dt = 1.0 / config.rate_hz
    truth = _still(0.0).pose
    return np.array([sensor.observe(_still(k * dt)).pose - truth for k in range(n)])


def _correlation_time(series: np.ndarray, dt: float) -> float:
    """Correlation time of a Gauss–Markov series from its lag-one autocorrelation φ = exp(−dt/τ)."""
    x = series - series.mean()
    phi = float(np.dot(x[:-1], x[1:]) / np.dot(x, x))
    return -dt / math.log(phi)


def test_gauss_markov_position_error_has_the_configured_sigma_and_correlation_time():
    cfg = Sensors(rate_hz=10.0, position_noise_m=0.0, yaw_noise_rad=0.0, position_error_sigma_m=0.2,
                          position_error_correlation_s=2.0)
    err = _errors(cfg, 20_000)  # 2000 s = 1000 τ
    for axis in (0, 1):
        assert err[:, axis].std() == pytest.approx(0.2, rel=0.08)
        assert _correlation_time(err[:, axis], 0.1) == pytest.approx(2.0, rel=0.1)
    # the autocorrelation at lag τ is 1/e (not only at lag one): an AR process with the wrong φ would miss it
    x = err[:, 0] - err[:, 0].mean()
    assert np.dot(x[:-20], x[20:]) / np.dot(x, x) == pytest.approx(math.exp(-1.0), abs=0.06)
    assert abs(np.corrcoef(err[:, 0], err[:, 1])[0, 1]) < 0.1  # independent axes


def test_field_errors_leave_the_white_noise_realisation_unchanged():
    plain = Sensors(rate_hz=10.0)
    with_errors = Sensors(rate_hz=10.0, position_error_sigma_m=0.3, heading_drift_sigma_rad=0.05)
    sensor = NavSensor(with_errors, np.random.default_rng(5))
    reference = NavSensor(plain, np.random.default_rng(5))
    for k in range(50):
        state = _still(0.1 * k)
        noisy = sensor.observe(state).pose
        field = sensor.field_error
        assert np.any(np.abs(field) > 0)
        np.testing.assert_allclose(noisy - field, reference.observe(state).pose, atol=1e-12)


def test_heading_bias_is_constant_within_a_run_and_has_the_configured_spread():
    cfg = Sensors(rate_hz=10.0, position_noise_m=0.0, yaw_noise_rad=0.0, heading_bias_sigma_rad=0.02)
    biases = []
    for seed in range(400):
        err = _errors(cfg, 20, seed)[:, 2]
        assert np.ptp(err) < 1e-12
        biases.append(err[0])
    assert np.std(biases) == pytest.approx(0.02, rel=0.1)


def test_heading_drift_is_gauss_markov():
    cfg = Sensors(rate_hz=10.0, position_noise_m=0.0, yaw_noise_rad=0.0, heading_drift_sigma_rad=0.01,
                          heading_drift_correlation_s=1.0)
    err = _errors(cfg, 20_000)[:, 2]
    assert err.std() == pytest.approx(0.01, rel=0.08)
    assert _correlation_time(err, 0.1) == pytest.approx(1.0, rel=0.1)


def test_outages_have_the_configured_rate_and_mean_length():
    rate_hz, mean_s, fix_hz = 0.1, 1.0, 10.0
    cfg = Sensors(rate_hz=fix_hz, outage_rate_hz=rate_hz, outage_mean_duration_s=mean_s)
    sensor = NavSensor(cfg, np.random.default_rng(1))
    fresh = np.array([sensor.observe(_still(k / fix_hz)).pose_is_new for k in range(50_000)])  # 5000 s
    lost = ~fresh
    starts = np.flatnonzero(lost[1:] & ~lost[:-1])
    lengths = np.diff(np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0])))[::2] / fix_hz
    assert len(starts) / (len(fresh) / fix_hz * (1.0 - lost.mean())) == pytest.approx(rate_hz, rel=0.15)
    # lengths are whole fix periods: a continuous Exp(mean) rounded up to the 0.1 s grid
    assert lengths.mean() == pytest.approx(mean_s + 0.5 / fix_hz, rel=0.12)
    # dropouts without outages are independent: no fix lost here
    assert NavSensor(Sensors(rate_hz=fix_hz), np.random.default_rng(1)).observe(_still(0.0)).pose_is_new


@pytest.mark.parametrize("key", ["position_error_correlation_s", "outage_mean_duration_s"])
def test_invalid_field_error_config_names_the_key(key):
    from test_scenario import KINEMATIC

    from tracksim.scenario import ScenarioError, load_scenario_data

    with pytest.raises(ScenarioError, match=rf"sensors\.{key}: 0\.0 — must be in \(0, "):
        load_scenario_data({**KINEMATIC, "sensors": {key: 0.0}}, "s.toml")


def test_soil_field_has_the_configured_correlation_length_and_variation():
    rng = np.random.default_rng(3)
    ell, cell = 3.0, 0.5
    fields = [gaussian_field(rng, (240, 240), cell, ell) for _ in range(4)]
    assert np.mean([f.var() for f in fields]) == pytest.approx(1.0, rel=0.1)
    lags = np.arange(0, 16)
    corr = np.mean([[np.mean(f[:, : 240 - k] * f[:, k:]) / f.var() for k in lags] for f in fields], axis=0)
    corr_1e = np.interp(1.0 / math.e, corr[::-1], lags[::-1]) * cell  # lag where ρ falls to 1/e (ρ decreasing)
    assert corr_1e == pytest.approx(ell, rel=0.1)
    # a squared exponential, not an exponential: ρ(ℓ/2) = e^(−1/4)
    assert np.interp(ell / 2 / cell, lags, corr) == pytest.approx(math.exp(-0.25), abs=0.05)

    soil = SoilField(SoilVariation(friction_cv=0.08, resistance_cv=0.25, correlation_length_m=2.0),
                     (40.0, 40.0), np.random.default_rng(4))
    for factor, cv in ((soil.friction_factor, 0.08), (soil.resistance_factor, 0.25)):
        assert factor.min() > 0
        assert factor.mean() == pytest.approx(1.0, abs=0.02)
        assert factor.std() / factor.mean() == pytest.approx(cv, rel=0.12)
    f_here, r_here = soil.factors_at(np.array([-40.0, 0.0]), np.array([-40.0, 0.0]))
    assert f_here[0] == soil.friction_factor[0, 0] and r_here[1] == soil.resistance_factor[80, 80]


def test_soil_field_off_is_uniform_and_draws_nothing():
    rng = np.random.default_rng(0)
    soil = SoilField(SoilVariation(), (5.0, 5.0), rng)
    assert np.all(soil.friction_factor == 1.0) and np.all(soil.resistance_factor == 1.0)
    assert rng.random() == np.random.default_rng(0).random()


@pytest.mark.parametrize("roughness_class", ["C", "F"])
def test_iso8608_terrain_profiles_have_the_class_spectrum(roughness_class):
    rng = np.random.default_rng(0)
    dx, n = 0.25, 512
    heights = iso8608_heights(rng, (n, n), (dx, dx), ISO8608_GD_N0_M3[roughness_class], longest_wavelength_m=50.0)
    spectra = []
    for profiles in (heights, heights.T):  # along x and along y: isotropic
        f = np.fft.rfft(profiles - profiles.mean(axis=1, keepdims=True), axis=1)
        spectra.append((2.0 * np.abs(f) ** 2 * dx / n)[:, 1:-1].mean(axis=0))  # one-sided periodogram [m³]
    n_cpm = np.fft.rfftfreq(n, dx)[1:-1]
    band = (n_cpm >= 0.04) & (n_cpm <= 0.5)  # above the 1/50 m cut, below Nyquist/4
    for psd in spectra:
        slope, intercept = np.polyfit(np.log(n_cpm[band] / 0.1), np.log(psd[band]), 1)
        assert slope == pytest.approx(-2.0, abs=0.1)
        assert math.exp(intercept) == pytest.approx(ISO8608_GD_N0_M3[roughness_class], rel=0.15)


def test_iso8608_roughness_is_added_to_the_terrain():
    base = flat(20.0, 81, "dry-sand")
    rough = with_iso8608_roughness(base, np.random.default_rng(2), "E", longest_wavelength_m=10.0)
    assert rough.material_names == base.material_names
    # σ² = ∫ G_d(n) dn from 1/λ_max to Nyquist = G_d(n0) n0² (λ_max − 1/n_Nyquist) for w = 2 (within sampling)
    expected = math.sqrt(ISO8608_GD_N0_M3["E"] * 0.01 * (10.0 - 2 * 0.5))
    assert rough.heights_m.std() == pytest.approx(expected, rel=0.35)
    with pytest.raises(ValueError, match="roughness_class"):
        with_iso8608_roughness(base, np.random.default_rng(2), "Z")


def test_drive_gain_error_scales_the_delivered_speed_and_is_gauss_markov():
    errors = DriveErrors(gain_error_sigma=0.03, gain_error_correlation_s=2.0)
    drive = TrackDrive(DriveParams(time_constant_s=0.05), errors, np.random.default_rng(0))
    drive.reset()
    gains, ratios = [], []
    for _ in range(100_000):  # 1000 s = 500 correlation times at 10 ms
        v_left, v_right = drive.update(1.0, -1.0, 0.01)
        gains.append(drive.gain_error)
        ratios.append(v_left)
    gains = np.array(gains)
    for side in (0, 1):
        assert gains[:, side].std() == pytest.approx(0.03, rel=0.12)
        assert _correlation_time(gains[:, side], 0.01) == pytest.approx(2.0, rel=0.15)
    # the belt follows (1 + g) × command through the lag (g changes slowly against τ = 0.05 s)
    delivered = np.array(ratios[1000:]) / (1.0 + gains[1000:, 0])
    assert delivered.mean() == pytest.approx(1.0, abs=1e-3)
    assert np.abs(delivered - 1.0).max() < 0.02
    with pytest.raises(ValueError, match="rng"):
        TrackDrive(None, errors, None)


def test_drive_dead_band_zeroes_small_commands_only():
    drive = TrackDrive(DriveParams(), DriveErrors(dead_band_mps=0.05))
    for _ in range(200):
        v_left, v_right = drive.update(0.04, 0.06, 0.01)
    assert v_left == 0.0
    assert v_right == pytest.approx(0.06, rel=1e-5)
    ideal = TrackDrive(DriveParams(), DriveErrors())  # off: no rng needed, same as no errors
    assert ideal.errors is None


def test_source_streams_are_distinct_and_reproducible():
    draws = {name: source_rng(7, name).random() for name in SOURCE_SPAWN_KEYS}
    assert len(set(draws.values())) == len(draws)
    assert draws["soil-field"] == source_rng(7, "soil-field").random()


def test_start_pose_spread_has_the_configured_sigma():
    from test_scenario import KINEMATIC

    from tracksim.core.paths import Course
    from tracksim.scenario import load_scenario_data

    data = {**KINEMATIC, "initial": {"offset_m": 1.0, "jitter_position_m": 0.3, "jitter_yaw_rad": 0.1}}
    spec = load_scenario_data(data, "jitter.toml")
    path = Course.straight(10.0)
    poses = np.array([spec.initial_pose(path, np.random.default_rng(s)) for s in range(2000)])
    nominal = spec.initial_pose(path, None)
    assert poses[:, :2].std(axis=0) == pytest.approx([0.3, 0.3], rel=0.08)
    assert poses[:, 2].std() == pytest.approx(0.1, rel=0.08)
    assert poses.mean(axis=0) == pytest.approx(nominal, abs=0.03)


@pytest.mark.slow
def test_mujoco_plant_applies_the_soil_factors_under_each_pad_and_the_drive_errors():
    from tracksim.physics.mujoco_plant import MujocoPlant, MujocoPlantConfig, MujocoPlantOptions
    from tracksim.physics.vehicle import THEMIS

    ground = flat(10.0, 21, "dry-sand")
    soil = SoilField(SoilVariation(friction_cv=0.1, resistance_cv=0.1, correlation_length_m=2.0), (10.0, 10.0),
                     np.random.default_rng(0))
    x_grid = np.linspace(-10.0, 10.0, soil.friction_factor.shape[1])[None, :]
    soil.friction_factor = np.where(x_grid < -0.25, 1.3, 1.0) * np.ones_like(soil.friction_factor)
    soil.resistance_factor = np.where(x_grid < -0.25, 0.5, 1.0) * np.ones_like(soil.resistance_factor)
    plain = MujocoPlant(ground, options=MujocoPlantOptions(janosi=False))
    varied = MujocoPlant(ground, MujocoPlantConfig(drive_errors=DriveErrors(dead_band_mps=0.3)), soil=soil,
                         options=MujocoPlantOptions(janosi=False))
    for plant in (plain, varied):
        plant.reset((0.0, 0.0, 0.0))  # three rear stations per side at x < −0.25 m (nearest soil grid point)
    rear = np.tile(THEMIS.station_x_m < -0.25, 2)
    np.testing.assert_allclose(varied.pad_friction[rear], 1.3 * plain.pad_friction[rear])
    np.testing.assert_allclose(varied.pad_friction[~rear], plain.pad_friction[~rear])
    np.testing.assert_allclose(varied.pad_motion_resistance[rear], 0.5 * plain.pad_motion_resistance[rear])
    for plant in (plain, varied):
        plant.step(0.2, 0.5, 0.5)
    assert varied.state().belt_speeds_mps[0] == 0.0 and plain.state().belt_speeds_mps[0] > 0.1


def test_navigation_field_errors_are_scenario_keys():
    from tracksim.scenario import SCENARIOS_DIR, ScenarioError, load_scenario, with_overrides
    from tracksim.studies.field_check import VARIABILITY_PRESETS

    shipped = load_scenario(SCENARIOS_DIR / "sand-straight-1m.toml")
    nav = with_overrides(shipped, {"sensors.position_error_sigma_m": 0.05, "sensors.outage_rate_hz": 0.01}
                         ).sensors
    assert (nav.position_error_sigma_m, nav.outage_rate_hz, nav.field_errors) == (0.05, 0.01, True)
    assert not with_overrides(shipped, VARIABILITY_PRESETS["none"]).sensors.field_errors
    with pytest.raises(ScenarioError, match="position_error_correlation_s"):
        with_overrides(shipped, {"sensors.position_error_correlation_s": -1.0})


def test_ground_and_drive_sources_reach_the_world_and_the_plant():
    """[terrain.roughness], [terrain.soil_variation] and [plant.drive_errors] of a scenario are what its runs get:
    roughness added to the base surface but not to the levelled start pad, the soil field drawn with the table's
    parameters, the drive's errors; each switched off by removing its table."""
    from tracksim.execution.runner import build_plant, scenario_world
    from tracksim.scenario import SCENARIOS_DIR, load_scenario, with_overrides
    from tracksim.studies.field_check import SOURCES

    shipped = load_scenario(SCENARIOS_DIR / "sand-straight-1m.toml")
    smooth = with_overrides(shipped, SOURCES["roughness"] | SOURCES["soil"] | SOURCES["drive"])
    rough_world, smooth_world = scenario_world(shipped, 5), scenario_world(smooth, 5)
    difference = rough_world.terrain.heights_m - smooth_world.terrain.heights_m
    assert np.std(difference) > 0.005  # class E: centimetres at vehicle scale
    t = rough_world.terrain
    x = np.linspace(-t.half_size_x_m, t.half_size_x_m, t.heights_m.shape[1])
    y = np.linspace(-t.half_size_y_m, t.half_size_y_m, t.heights_m.shape[0])
    on_pad = np.hypot(x[None, :] + 5.0, y[:, None] - 1.0) < 2.5  # the start pad of sand-straight-1m
    assert np.ptp(rough_world.terrain.heights_m[on_pad]) < 1e-9
    assert smooth_world.soil is None and rough_world.soil is not None
    table = shipped.spec.terrain.soil_variation
    assert (rough_world.soil.variation.friction_cv, rough_world.soil.variation.correlation_length_m) == (
        table.friction_cv, table.correlation_length_m)
    factor = rough_world.soil.friction_factor
    assert abs(np.std(factor) / np.mean(factor) - table.friction_cv) < 0.5 * table.friction_cv
    plant = build_plant(shipped, rough_world, run_seed=7)
    assert plant._drive.errors.dead_band_mps == shipped.spec.plant.drive_errors.dead_band_mps
    assert build_plant(smooth, smooth_world, run_seed=7)._drive.errors is None
