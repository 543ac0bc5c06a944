"""The compiled terrain layer (``tracksim/physics/_terrain_layer_kernel.c``) against its numpy reference.

Each check puts one plant in a state (driving, turning, reversing, a stopped belt, on a material map with a random
soil field, on deformable soil), runs one layer period with each implementation from exactly the same mjModel/mjData
and shear state, and compares everything the period writes: pad friction, roller and hull friction, belt
surfacevel, resistance limits, the belt-capacity flag and every per-pad soil quantity, to rounding (1e-12 relative:
the kernel and numpy differ only in summation order and in how exp is evaluated); the belts' traction from the
contact forces likewise, on pads and on a roller against a step.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tracksim.physics import terrain as T
from tracksim.physics import terrain_layer
from tracksim.physics.mujoco_plant import MujocoPlant, MujocoPlantConfig, MujocoPlantOptions
from tracksim.physics.soil_variation import SoilField, SoilVariation

pytestmark = pytest.mark.skipif(terrain_layer._terrain_layer_kernel is None, reason="compiled layer not built")

FIELDS = ("material_index", "resistance_coefficient", "load_n", "ground_speed_mps", "slip_speed_mps", "shear_m",
          "friction", "resistance_internal_n", "resistance_soil_n", "sinkage_m", "compaction_n")


def _snapshot(plant: MujocoPlant) -> dict[str, np.ndarray]:
    layer, m = plant.terrain_layer, plant.model
    soil = layer.soil
    out = {name: np.array(getattr(soil, name), dtype=float) for name in FIELDS}
    out |= {"slip_x": soil.slip_mps[0].copy(), "slip_y": soil.slip_mps[1].copy(),
            "geom_friction": m.geom_friction.copy(), "surfacevel": m.geom_surfacevel.copy(),
            "forcerange": m.actuator_forcerange.copy(), "xfrc": plant.data.xfrc_applied.copy(),
            "exceeds": np.array([float(layer.traction_may_exceed_limit)])}
    return out


def _one_period_each_way(plant: MujocoPlant, v_left: float, v_right: float, dt_s: float, drawbar_n: float = 0.0
                         ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """One layer period with the compiled kernel and one with numpy, from the same state."""
    layer, m = plant.terrain_layer, plant.model
    saved = (m.geom_friction.copy(), m.geom_surfacevel.copy(), m.actuator_forcerange.copy(),
             dataclasses.replace(layer.soil), layer.soil.shear_m.copy(), layer._slip_eff.copy(),
             layer._soil_phase, layer._soil_dt_s, layer._compaction.copy())
    deformed = None if plant.deformation is None else plant.deformation.grid.depth_m.copy()
    default, results = layer.kernel, []
    for kernel in ("compiled", "numpy"):
        friction, surfacevel, forcerange, soil, shear, slip_eff, phase, soil_dt, compaction = saved
        m.geom_friction[:], m.geom_surfacevel[:], m.actuator_forcerange[:] = friction, surfacevel, forcerange
        layer.soil = dataclasses.replace(soil, shear_m=shear.copy())
        layer._slip_eff[:], layer._soil_phase, layer._soil_dt_s = slip_eff, phase, soil_dt
        layer._compaction[:] = compaction
        if deformed is not None:
            plant.deformation.grid.depth_m[:] = deformed
        layer.use_kernel(kernel)
        layer.update(v_left, v_right, dt_s, drawbar_n)
        results.append(_snapshot(plant))
    layer.use_kernel(default)
    return results[0], results[1]


def _assert_same(compiled: dict[str, np.ndarray], reference: dict[str, np.ndarray]) -> None:
    for key, value in reference.items():
        np.testing.assert_allclose(compiled[key], value, rtol=1e-12, atol=1e-12, err_msg=key)


def _drive(plant: MujocoPlant, v_left: float, v_right: float, seconds: float) -> None:
    for _ in range(round(seconds / 0.02)):
        plant.step(v_left, v_right, 0.02)


@pytest.fixture(scope="module")
def rough_plant() -> MujocoPlant:
    terrain = T.rough_course(np.random.default_rng(3), half_size_m=15.0, resolution=61, amplitude_m=0.1,
                             wavelength_m=4.0, material="dry-sand")
    return MujocoPlant(terrain)


@pytest.mark.parametrize(("v_left", "v_right", "dt_s"), [(1.0, 1.5, 0.01), (-0.8, -0.5, 0.01), (0.0, 1.2, 0.01),
                                                         (0.0, 0.0, 0.01), (1.0, 1.0, 0.0)])
def test_uniform_rigid_period_matches_numpy(rough_plant: MujocoPlant, v_left: float, v_right: float,
                                            dt_s: float) -> None:
    rough_plant.reset(np.zeros(3))
    _drive(rough_plant, 1.0, 1.6, 0.8)         # turning: every pad slips, shear built up
    compiled, reference = _one_period_each_way(rough_plant, v_left, v_right, dt_s, drawbar_n=300.0)
    assert np.any(reference["shear_m"] > 0.0) and np.any(reference["slip_speed_mps"] > 0.01)
    _assert_same(compiled, reference)


def test_material_map_and_soil_field_match_numpy() -> None:
    terrain = T.rough_course(np.random.default_rng(4), half_size_m=15.0, resolution=61, amplitude_m=0.1,
                             wavelength_m=4.0, material="dry-sand")
    index = np.zeros((30, 30), dtype=np.int16)
    index[:, 15:] = 1              # loose sand on the right half: the vehicle straddles it
    terrain = dataclasses.replace(terrain, material_index=index, material_names=("dry-sand", "loose-sand"))
    soil = SoilField(SoilVariation(friction_cv=0.1, resistance_cv=0.2, correlation_length_m=1.0),
                     (terrain.half_size_x_m, terrain.half_size_y_m), np.random.default_rng(5))
    plant = MujocoPlant(terrain, soil=soil)
    plant.reset(np.array([-1.0, 0.0, 0.0]))
    _drive(plant, 1.0, 1.0, 0.8)
    compiled, reference = _one_period_each_way(plant, 1.2, 1.0, 0.01)
    assert len(np.unique(reference["friction"])) > 4            # the soil field varies under the pads
    assert len(np.unique(reference["material_index"])) == 2     # both materials under the vehicle
    _assert_same(compiled, reference)


@pytest.mark.slow
def test_deformable_period_matches_numpy() -> None:
    plant = MujocoPlant(None, MujocoPlantConfig(deformable=True), options=MujocoPlantOptions(plane_material="dry-sand"))
    plant.reset(np.zeros(3))
    _drive(plant, 1.0, 1.2, 0.5)
    compiled, reference = _one_period_each_way(plant, 1.0, 1.2, 0.01)
    assert np.all(reference["compaction_n"] > 0.0)
    _assert_same(compiled, reference)


def test_janosi_off_matches_numpy() -> None:
    plant = MujocoPlant(None, options=MujocoPlantOptions(plane_material="dry-sand", janosi=False))
    plant.reset(np.zeros(3))
    _drive(plant, 1.0, 0.5, 0.5)
    compiled, reference = _one_period_each_way(plant, 1.0, 0.5, 0.01)
    _assert_same(compiled, reference)


def test_unknown_kernel_is_refused(rough_plant: MujocoPlant) -> None:
    with pytest.raises(ValueError, match="terrain layer kernel 'fortran'"):
        rough_plant.terrain_layer.use_kernel("fortran")


def _traction_each_way(plant: MujocoPlant) -> tuple[tuple[float, float], tuple[float, float]]:
    layer = plant.terrain_layer
    layer.use_kernel("compiled")
    compiled = layer.belt_traction_n()
    layer.use_kernel("numpy")
    reference = layer.belt_traction_n()
    layer.use_kernel(terrain_layer.DEFAULT_KERNEL)
    return compiled, reference


def test_belt_traction_matches_numpy_on_pads_and_on_a_roller_against_a_step() -> None:
    terrain = T.Step(height_m=0.25, x_m=3.0).apply(T.flat(half_size_m=(15.0, 6.0), resolution=(121, 49),
                                                        material="dry-sand"))
    plant = MujocoPlant(terrain)
    plant.reset(np.array([1.5, 0.0, 0.0]))
    _drive(plant, 1.0, 1.0, 0.5)
    d, layer = plant.data, plant.terrain_layer
    geoms = d.contact.geom[: d.ncon].ravel()
    assert np.any(layer._belt_is_roller[layer._belt_of_geom[geoms][layer._belt_of_geom[geoms] >= 0]])  # a roller
    compiled, reference = _traction_each_way(plant)
    assert abs(reference[0]) > 100.0 and abs(reference[1]) > 100.0
    np.testing.assert_allclose(compiled, reference, rtol=1e-12)
    layer.use_kernel("compiled")
    base, slope = layer.belt_traction_slope()            # mj_forward at the same state: the same forces
    layer.use_kernel("numpy")
    base_ref, slope_ref = layer.belt_traction_slope()
    layer.use_kernel(terrain_layer.DEFAULT_KERNEL)
    np.testing.assert_allclose(base, base_ref, rtol=1e-9)
    np.testing.assert_allclose(slope, slope_ref, rtol=1e-6)
