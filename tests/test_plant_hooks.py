"""The plant's ids and its lifecycle hooks: every id a plant uses is the element of that name; the terrain layer's
settle phases decide whether the deformable soil is pressed and how fast it may sink, and end where they began."""

from __future__ import annotations

import numpy as np
import pytest

from tracksim.physics import terramechanics as S
from tracksim.physics.mujoco_plant import MujocoPlant, MujocoPlantConfig, MujocoPlantOptions
from tracksim.physics.vehicle import VEHICLE_NAMESCOPE


def _soft_plant() -> MujocoPlant:
    return MujocoPlant(None, MujocoPlantConfig(deformable=True),
                       options=MujocoPlantOptions(plane_material="dry-sand", settle_s=0.0))


def test_every_id_is_the_element_of_its_name() -> None:
    plant = MujocoPlant(None)
    m, ids, ns = plant.model, plant.ids, VEHICLE_NAMESCOPE
    n = plant.params.stations_per_track
    stations = [f"{side}{i}" for side in "LR" for i in range(n)]
    assert [m.geom(int(g)).name for g in ids.pad_geoms] == [f"{ns}/pad_{s}" for s in stations]
    assert [m.geom(int(g)).name for g in ids.roller_geoms] == [f"{ns}/roller_{e}{s}" for s in "LR" for e in "fr"]
    assert m.geom(ids.hull_geom).name == f"{ns}/hull_collision" and m.geom(ids.ground_geom).name == "ground"
    assert m.body(ids.chassis_body).name == f"{ns}/chassis"
    assert [m.actuator(int(a)).name for a in ids.resistance_actuators] == [f"{ns}/resist_{s}" for s in stations]
    sensor_of_adr = {int(m.sensor_adr[k]): m.sensor(k).name for k in range(m.nsensor)}
    assert [sensor_of_adr[int(a)] for a in ids.pad_load_sensors] == [f"{ns}/load_{s}" for s in stations]
    assert [sensor_of_adr[int(a)] for a in ids.roller_load_sensors] == [
        f"{ns}/load_roller_{e}{s}" for s in "LR" for e in "fr"]
    joint_of_qpos = {int(m.jnt_qposadr[j]): m.joint(j).name for j in range(m.njnt)}
    assert [joint_of_qpos[int(q)] for q in ids.suspension_qpos] == [f"{ns}/susp_{s}" for s in stations]
    # the free joint: its qpos holds the chassis position, its dofs the chassis velocity
    assert np.allclose(plant.data.qpos[ids.root_qpos:ids.root_qpos + 3], plant.data.xpos[ids.chassis_body])
    with pytest.raises(ValueError):
        ids.pad_geoms[0] = 0


def test_the_quasi_static_phase_bounds_the_sinkage_rate_and_restores_the_soil() -> None:
    grid = S.SoilGrid((3, 3), (0.0, 0.0), (0.1, 0.1), np.zeros((3, 3)), (S.BekkerSoil(1.0, 1e4, 1e6),),
                      width_m=0.5, lag_s=0.05, max_rate_mps=0.5)
    grid.begin_quasi_static(0.2, 0.1)
    assert (grid.lag_s, grid.max_rate_mps) == (0.2, 0.1)
    grid.begin_quasi_static(0.01, 1.0)       # never faster than the soil itself
    assert (grid.lag_s, grid.max_rate_mps) == (0.05, 0.5)
    grid.end_quasi_static()
    grid.end_quasi_static()                  # idempotent
    assert (grid.lag_s, grid.max_rate_mps) == (0.05, 0.5)


def test_the_rigid_settle_phase_presses_no_soil_and_the_sinking_phase_sinks_slowly() -> None:
    plant = _soft_plant()
    layer, deformation = plant.terrain_layer, plant.deformation
    assert deformation is not None
    grid = deformation.grid
    running = (grid.lag_s, grid.max_rate_mps)
    layer.begin_settle()
    plant.step(0.0, 0.0, 0.3)
    assert plant.station_loads_n().sum() > 0.5 * plant.params.total_mass_kg * 9.81   # standing on the soil
    assert float(grid.depth_m.max()) == 0.0                                            # ... which stays undisturbed
    layer.begin_sinking()
    assert (grid.lag_s, grid.max_rate_mps) == (max(running[0], S.SETTLE_LAG_S), min(running[1], S.SETTLE_MAX_RATE_MPS))
    plant.step(0.0, 0.0, 0.1)
    sunk = float(grid.depth_m.max())
    assert 0.0 < sunk <= S.SETTLE_MAX_RATE_MPS * 0.1 + 1e-12                          # at most the settle rate
    layer.end_settle()
    assert (grid.lag_s, grid.max_rate_mps) == running
