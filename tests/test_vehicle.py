"""The THEMIS-like MJCF model, its parameter set and the track drive model."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from tracksim.physics.drive import DriveParams, TrackDrive, lag_rate_limited_step
from tracksim.physics.materials import MATERIALS, material
from tracksim.physics.mujoco_plant import MujocoPlant
from tracksim.physics.vehicle import GRAVITY_MPS2, THEMIS, VehicleParams, build_physics, build_vehicle, pad_names


def test_parameter_set_is_the_papers_gauge_and_consistent():
    assert THEMIS.gauge_m == 2.0
    assert THEMIS.n_pads == 2 * THEMIS.stations_per_track
    x = THEMIS.station_x_m
    # equal contact segments covering exactly the contact length
    assert np.allclose(np.diff(x), THEMIS.station_pitch_m)
    assert x[-1] - x[0] + THEMIS.station_pitch_m == pytest.approx(THEMIS.contact_length_m)
    # spring gives the documented static deflection under the sprung weight share
    share = THEMIS.sprung_mass_kg * GRAVITY_MPS2 / THEMIS.n_pads
    assert share / THEMIS.station_stiffness_npm == pytest.approx(THEMIS.static_deflection_m)


def test_invalid_parameter_is_named():
    import dataclasses

    with pytest.raises(ValueError, match="pad_radius_m"):
        dataclasses.replace(THEMIS, pad_radius_m=0.2)
    with pytest.raises(ValueError, match="gauge_m"):
        dataclasses.replace(THEMIS, gauge_m=-1.0)


def test_model_compiles_without_warnings_and_has_the_documented_mass():
    built = build_physics(THEMIS, None)
    m, d = built.physics.model.ptr, built.physics.data.ptr
    for _ in range(200):
        mujoco.mj_step(m, d)
    assert all(w.number == 0 for w in d.warning)
    chassis = m.body("themis/chassis").id
    assert m.body_subtreemass[chassis] == pytest.approx(THEMIS.total_mass_kg)
    assert {f"themis/{n}" for n in pad_names(THEMIS)} <= {m.geom(i).name for i in range(m.ngeom)}
    assert "surfacevel" in build_vehicle(THEMIS).to_xml_string()


@pytest.mark.slow
def test_rests_stably_with_uniform_station_loads():
    plant = MujocoPlant(None)
    start = plant.state()
    loads = plant.station_loads_n()
    weight = THEMIS.total_mass_kg * GRAVITY_MPS2
    assert loads.sum() == pytest.approx(weight, rel=0.01)
    assert np.ptp(loads) / loads.mean() < 0.03          # near-uniform: springs, not the solver, split the load
    state = plant.step(0.0, 0.0, 2.0)
    assert np.linalg.norm(state.pose[:2] - start.pose[:2]) < 1e-3
    assert abs(state.z_m - start.z_m) < 2e-3
    assert np.abs(state.twist).max() < 1e-3
    assert all(w.number == 0 for w in plant.data.warning)


@pytest.mark.slow
def test_rests_on_a_slope_without_sliding():
    from tracksim.physics import terrain as T

    ter = T.Slope(angle_rad=math.radians(10.0), start_x_m=-10.0).apply(T.flat(half_size_m=10.0, resolution=41))
    plant = MujocoPlant(ter)
    start = plant.reset((0.0, 0.0, 0.0))
    state = plant.step(0.0, 0.0, 2.0)
    assert np.linalg.norm(state.pose[:2] - start.pose[:2]) < 0.02
    assert np.abs(state.twist).max() < 0.01


def test_drive_step_response_matches_closed_form():
    params = DriveParams(max_speed_mps=5.0, max_accel_mps2=2.0, time_constant_s=0.2)
    drive = TrackDrive(params)
    dt, u = 0.01, 3.0
    band = params.max_accel_mps2 * params.time_constant_s          # 0.4 m/s: error where the ramp ends
    t_ramp = (u - band) / params.max_accel_mps2
    for k in range(1, 301):
        v_left, v_right = drive.update(u, -10.0, dt)
        t = k * dt
        expected = params.max_accel_mps2 * t if t <= t_ramp else u - band * math.exp(-(t - t_ramp) / 0.2)
        assert v_left == pytest.approx(expected, abs=1e-9)
    # the right command (-10) is clipped to the -5 m/s speed limit: ramp to -4.6, then the lag
    t_ramp_right = (5.0 - band) / params.max_accel_mps2
    assert v_right == pytest.approx(-5.0 + band * math.exp(-(3.0 - t_ramp_right) / 0.2), abs=1e-9)
    # small steps: pure first-order lag
    assert lag_rate_limited_step(0.0, 0.1, 0.2, 0.2, 2.0) == pytest.approx(0.1 * (1 - math.exp(-1.0)))


def test_drive_update_does_not_depend_on_how_time_is_split():
    a, b = TrackDrive(), TrackDrive()
    a.update(2.0, -1.0, 0.7)
    for _ in range(70):
        b.update(2.0, -1.0, 0.01)
    assert np.allclose(a.speeds_mps, b.speeds_mps, atol=1e-12)


def test_drive_params_validated():
    with pytest.raises(ValueError, match="time_constant_s"):
        DriveParams(time_constant_s=0.0)


def test_material_registry():
    assert {"concrete", "packed-dirt", "grass", "dry-sand", "loose-sand"} <= set(MATERIALS)
    with pytest.raises(ValueError, match="dry-sand"):
        material("mud")
    assert material("concrete").replace(friction=0.4).friction == 0.4
    assert all(m.source for m in MATERIALS.values())


def test_vehicle_params_roundtrip_from_toml(tmp_path):
    from tracksim.physics.vehicle import DEFAULT_PARAMS_FILE, load_params

    text = DEFAULT_PARAMS_FILE.read_text().replace("stations_per_track = 8", "stations_per_track = 6")
    path = tmp_path / "p.toml"
    path.write_text(text)
    params = load_params(path)
    assert isinstance(params, VehicleParams) and params.stations_per_track == 6
    assert params.drive.max_speed_mps == THEMIS.drive.max_speed_mps
