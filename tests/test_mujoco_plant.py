"""MujocoPlant: the Plant protocol, frames, drive, material map, divergence and a long stability run."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from tracksim.core.plant import PlantDiverged, PlantState
from tracksim.physics import terrain as T
from tracksim.physics.drive import TrackDrive
from tracksim.physics.materials import material
from tracksim.physics.mujoco_plant import MujocoPlant, MujocoPlantConfig, MujocoPlantOptions
from tracksim.physics.vehicle import THEMIS

DRY_SAND = MujocoPlantOptions(plane_material="dry-sand")



@pytest.fixture(scope="module")
def plane_plant() -> MujocoPlant:
    return MujocoPlant(None)


def test_reset_places_vehicle_at_pose_at_rest(plane_plant):
    state = plane_plant.reset((3.0, -2.0, 2.5))
    assert isinstance(state, PlantState)
    assert state.time_s == 0.0
    assert np.allclose(state.pose, (3.0, -2.0, 2.5), atol=1e-3)
    assert np.abs(state.twist).max() < 1e-3
    assert state.belt_speeds_mps == (0.0, 0.0)
    assert plane_plant.gauge_m == THEMIS.gauge_m


@pytest.mark.slow
def test_twist_is_in_the_yaw_aligned_frame_and_belt_speeds_follow_the_drive(plane_plant):
    yaw = 0.5 * math.pi
    plane_plant.reset((0.0, 0.0, yaw))
    state = plane_plant.step(1.5, 1.5, 4.0)
    assert state.twist[0] == pytest.approx(1.5, rel=0.01)
    assert abs(state.twist[1]) < 0.01 and abs(state.twist[2]) < 0.01
    assert state.pose[1] > 3.0 and abs(state.pose[0]) < 0.1            # it drove along +y
    drive = TrackDrive(THEMIS.drive)
    plane_plant.reset((0.0, 0.0, 0.0))
    for _ in range(10):
        state = plane_plant.step(2.0, -1.0, 0.02)
        expected = drive.update(2.0, -1.0, 0.02)
    assert state.belt_speeds_mps == pytest.approx(expected, abs=1e-12)
    assert state.time_s == pytest.approx(0.2)


@pytest.mark.slow
def test_left_turn_for_faster_right_track(plane_plant):
    plane_plant.reset((0.0, 0.0, 0.0))
    state = plane_plant.step(0.5, 1.5, 3.0)
    assert state.twist[2] > 0.2 and state.pose[1] > 0.0


def test_material_map_sets_each_station_from_the_material_under_it():
    ter = T.with_material_regions(T.flat(half_size_m=10.0, resolution=21, material="concrete"),
                                  [T.HalfPlane(material="loose-sand", point_xy_m=(0.0, 0.0), direction_rad=math.pi)],
                                  material_resolution=80)
    plant = MujocoPlant(ter, options=MujocoPlantOptions(janosi=False))
    plant.reset((0.0, 0.0, 0.0))                 # rear half on loose sand (x < 0), front half on concrete
    fr = plant.pad_motion_resistance
    rear = np.tile(THEMIS.station_x_m < 0, 2)
    assert np.allclose(fr[rear], material("loose-sand").motion_resistance)
    assert np.allclose(fr[~rear], material("concrete").motion_resistance)
    assert np.all(plant.pad_friction[rear] < plant.pad_friction[~rear])


def test_friction_and_resistance_overrides():
    plant = MujocoPlant(None, MujocoPlantConfig(friction_override=0.4, motion_resistance_override=0.0),
                        options=MujocoPlantOptions(plane_material="dry-sand", janosi=False))
    plant.step(1.0, 1.0, 0.1)
    assert np.allclose(plant.pad_friction, 0.4) and np.allclose(plant.pad_motion_resistance, 0.0)
    with pytest.raises(ValueError, match="mud"):
        MujocoPlant(T.flat(half_size_m=5.0, resolution=5), materials={"mud": material("grass").replace(name="mud")})


def test_contact_diagnostics(plane_plant):
    plane_plant.reset((1.0, 1.0, 0.0))
    points = plane_plant.contact_points()
    assert points.shape == (THEMIS.n_pads, 3)
    assert np.allclose(points[:, 2], 0.0, atol=0.01)                   # on the ground
    assert np.allclose(points[: THEMIS.stations_per_track, 1], 1.0 + THEMIS.gauge_m / 2, atol=0.01)


@pytest.mark.slow
def test_divergence_is_reported(plane_plant):
    plane_plant.reset((0.0, 0.0, 0.0))
    plane_plant.data.qvel[0] = np.nan
    with pytest.raises(PlantDiverged, match="non-finite"):
        plane_plant.step(0.0, 0.0, 0.02)
    plane_plant.reset((0.0, 0.0, 0.0))
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, np.array([1.0, 0.0, 0.0]), math.radians(100.0))
    plane_plant.data.qpos[3:7] = quat
    with pytest.raises(PlantDiverged, match="rolled over"):
        plane_plant.step(0.0, 0.0, 0.02)
    small = MujocoPlant(T.flat(half_size_m=8.0, resolution=9))
    with pytest.raises(PlantDiverged, match="off the terrain"):
        small.step(5.0, 5.0, 10.0)


@pytest.mark.slow
def test_60_s_at_5_mps_over_rough_terrain_and_up_a_15_degree_slope():
    # 340 m strip, 1 m cells (coarse, cheap), 0.3 m amplitude, a 15° ramp up 5.4 m at x = 0..20 m.
    ter = T.fractal(np.random.default_rng(1), half_size_m=(170.0, 15.0), resolution=(341, 31), amplitude_m=0.3,
                    wavelength_m=8.0, material="dry-sand")
    ter = T.Pad(center_xy_m=(-160.0, 0.0), radius_m=4.0, blend_m=2.0, height_m=0.0).apply(ter)
    ter = T.Slope(angle_rad=math.radians(15.0), start_x_m=0.0, end_x_m=20.0).apply(ter)
    plant = MujocoPlant(ter)
    state = plant.reset((-160.0, 0.0, 0.0))
    max_speed, max_tilt = 0.0, 0.0
    for _ in range(3000):                         # 60 s at 50 Hz; a heading/lateral P loop keeps it on the strip
        _, y, yaw = state.pose
        turn = 2.0 * (0.3 * y + 1.0 * yaw)
        state = plant.step(5.0 + turn, 5.0 - turn, 0.02)
        max_speed = max(max_speed, float(np.linalg.norm(plant.data.qvel[:3])))
        max_tilt = max(max_tilt, math.acos(min(1.0, plant.data.xmat[plant.chassis_body_id][8])))
    assert np.all(np.isfinite(plant.data.qpos))
    # crossed the rough part and climbed the ramp (x 0 … 20 m, 5.4 m up); the drive-force limit slows it on the
    # bumps its idlers hit at 5 m/s, so it gets about 50 m, not the 78 m of an unlimited (kinematic) belt
    assert state.pose[0] > 25.0 and state.z_m > 5.0
    assert max_speed < 7.0                                    # no explosion: never much above the belt speed
    assert math.degrees(max_tilt) < 40.0


@pytest.mark.slow
def test_works_in_the_closed_loop():
    import tracksim_controllers as controllers
    from tracksim.core.paths import Course
    from tracksim.core.sensors import NavSensor, Sensors
    from tracksim.core.sim import LoopConfig, run_closed_loop

    path = Course.straight(30.0)
    result = run_closed_loop(MujocoPlant(None), controllers.make("hbz", "paper-real"), path,
                             NavSensor(Sensors(noise=False), np.random.default_rng(0)),
                             np.array([0.0, 0.5, 0.0]), LoopConfig(timeout_s=60.0))
    assert result.status == "finished", result.reason
    assert abs(result.trajectory["cross_track_error_m"][-1]) < 0.1


@pytest.mark.slow
def test_climbs_a_step_on_its_driven_rollers():
    # 0.25 m step (one 0.125 m cell wide): only the front roller, whose surface moves with the belt, can take it.
    ter = T.Step(height_m=0.25, x_m=3.0).apply(T.flat(half_size_m=(15.0, 6.0), resolution=(121, 49)))
    plant = MujocoPlant(ter)
    plant.reset((-5.0, 0.0, 0.0))
    state = plant.step(2.0, 2.0, 8.0)
    assert state.pose[0] > 6.0
    assert state.z_m == pytest.approx(THEMIS.com_height_m + 0.25, abs=0.02)


@pytest.mark.slow
def test_time_is_exact_for_any_call_duration():
    # 300 calls of 1/30 s (a 30 Hz loop) are 10 s to within one physics step, whatever the layer period.
    plant = MujocoPlant(None)
    for _ in range(300):
        state = plant.step(1.0, 1.0, 1.0 / 30.0)
    assert abs(state.time_s - 10.0) <= 0.5 * plant.timestep_s + 1e-9
    # dt = 4 ms and a 50 Hz loop: 50 calls are 1 s (the 10 ms layer period is not a multiple of 4 ms).
    coarse = MujocoPlant(None, MujocoPlantConfig(timestep_s=0.004))
    times = [coarse.step(1.0, 1.0, 0.02).time_s for _ in range(50)]
    assert np.allclose(np.diff(times), 0.02, atol=1e-9) and times[-1] == pytest.approx(1.0, abs=1e-9)


def test_belts_follow_the_drive_over_the_simulated_time_and_splitting_a_call_changes_nothing(plane_plant):
    drive = TrackDrive(THEMIS.drive)
    plane_plant.reset((0.0, 0.0, 0.0))
    t_prev = 0.0
    for k in range(12):                       # calls ending inside layer periods, changing commands
        cmd = (2.0 - 0.3 * k, -1.0 + 0.2 * k)
        state = plane_plant.step(*cmd, 1.0 / 30.0)
        expected = drive.update(*cmd, state.time_s - t_prev)
        t_prev = state.time_s
        assert state.belt_speeds_mps == pytest.approx(expected, abs=1e-12)
    # The same 0.1 s as one call or as three 1/30 s calls: the layer holds its outputs over a split period.
    plane_plant.reset((0.0, 0.0, 0.0))
    one = plane_plant.step(1.5, 0.5, 0.1)
    plane_plant.reset((0.0, 0.0, 0.0))
    for _ in range(3):
        three = plane_plant.step(1.5, 0.5, 0.1 / 3.0)
    assert three.time_s == pytest.approx(one.time_s, abs=1e-12)
    assert np.allclose(three.pose, one.pose, atol=1e-9) and np.allclose(three.twist, one.twist, atol=1e-8)


@pytest.mark.slow
def test_a_step_well_above_the_idler_stops_the_vehicle_at_its_hull_and_a_low_step_is_climbed():
    # A near-vertical face (0.05 m cells: 85°). A step above the idler top (0.49 m) meets the collision hull, whose
    # front face is flush with the idler's: 0.7 m stops the vehicle at the face (before the hull, it drove through
    # such edges); 0.15 m is climbed on the driven idler. 0.55 m stops it at 1 and 2 m/s, on dry sand and on
    # concrete: the idler can only walk up the face on its friction, which the drive-force limit bounds (before
    # the limit, a kinematic belt pushed with any force: the 2 m/s impact kicked the nose over 0.55 m and concrete's
    # μ = 0.8 walked it up at 1 m/s; README "The 3D plant").
    for ground, height, speed, climbed in (("dry-sand", 0.15, 2.0, True), ("dry-sand", 0.7, 2.0, False),
                                           ("dry-sand", 0.55, 1.0, False), ("dry-sand", 0.55, 2.0, False),
                                           ("concrete", 0.55, 1.0, False)):
        ter = T.Step(height_m=height, x_m=3.0).apply(
            T.flat(half_size_m=(15.0, 6.0), resolution=(601, 49), material=ground))
        plant = MujocoPlant(ter)
        plant.reset((-1.0, 0.0, 0.0))
        state = plant.step(speed, speed, 4.0 + 2.0 / speed)
        assert (state.z_m > THEMIS.com_height_m + height - 0.05) == climbed, (ground, height, speed, state.z_m)
        if not climbed:
            assert abs(state.twist[0]) < 0.15 and state.z_m < THEMIS.com_height_m + 0.35
            # stopped at the face or with the idlers lifted onto its edge, never through it
            for idler in ("themis/roller_fL", "themis/roller_fR"):
                x, _, z = plant.data.geom_xpos[plant.model.geom(idler).id]
                assert x + THEMIS.roller_radius_m < 3.0 + 0.03 or z - THEMIS.roller_radius_m > height - 0.03, \
                    (ground, height, speed, x, z)


@pytest.mark.slow
def test_belt_traction_balances_the_motion_resistance_and_a_drawbar_pull():
    # Steady 1 m/s on flat dry sand: what the belts deliver is what the motion resistance takes (Σ F_resist), and
    # with a 3 kN drawbar pull that plus 3 kN; a wrong sign, direction or friction row breaks the balance.
    plant = MujocoPlant(None, options=DRY_SAND)
    plant.reset((0.0, 0.0, 0.0))
    plant.step(1.0, 1.0, 3.0)
    layer = plant.terrain_layer
    left, right = layer.belt_traction_n()
    assert left == pytest.approx(right, rel=1e-3)
    assert left + right == pytest.approx(-layer.resistance_forces_n().sum(), rel=5e-3)
    plant.drawbar_force_n = 3000.0
    plant.step(1.0, 1.0, 4.0)
    traction, resistance = [], []
    for _ in range(25):
        plant.step(1.0, 1.0, 0.02)
        traction.append(sum(layer.belt_traction_n()))
        resistance.append(-layer.resistance_forces_n().sum())
    assert np.mean(traction) == pytest.approx(3000.0 + np.mean(resistance), rel=5e-3)


@pytest.mark.slow
def test_below_the_drive_force_limit_the_plant_is_exactly_that_of_an_unlimited_drive():
    # Accelerating, turning and braking on flat dry sand stays below 6.4 kN per belt: the limit only watches.
    unlimited = dataclasses.replace(THEMIS, drive=dataclasses.replace(THEMIS.drive, max_force_n=math.inf))
    plants = [MujocoPlant(None, options=DRY_SAND), MujocoPlant(None, options=DRY_SAND, vehicle=unlimited)]
    states = [[], []]
    for plant, log in zip(plants, states, strict=True):
        plant.reset((0.0, 0.0, 0.0))
        for cmd in [(1.5, 1.5)] * 60 + [(1.8, 0.6)] * 60 + [(0.0, 0.0)] * 30:
            state = plant.step(*cmd, 0.02)
            log.append(np.concatenate([state.pose, state.twist, state.belt_speeds_mps]))
    assert THEMIS.drive.max_force_n == 6400.0
    assert np.array_equal(np.array(states[0]), np.array(states[1]))
