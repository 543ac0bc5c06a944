"""Deformable soil in the MuJoCo plant: Bekker sinkage and compaction resistance from measured loads, ruts that
MuJoCo collides with, repetitive loading, firm ground staying rigid, tracks that dig in, ruts in the run result."""

from __future__ import annotations

import numpy as np
import pytest

from tracksim.physics import terrain as T
from tracksim.physics import terramechanics as S
from tracksim.physics.materials import MATERIALS
from tracksim.physics.mujoco_plant import MujocoPlant, MujocoPlantConfig, MujocoPlantOptions

#: Soft materials deform under the pads.
SOFT = MujocoPlantConfig(deformable=True)


pytestmark = pytest.mark.slow


def _closed_forms(plant: MujocoPlant, material: str, loads_n: np.ndarray) -> tuple[float, float]:
    """Bekker static sinkage [m] and both tracks' compaction resistance [N] at the measured mean pressure."""
    p = plant.params
    soil = MATERIALS[material].bekker
    pressure = float(np.sum(loads_n)) / (2.0 * p.track_width_m * p.contact_length_m)
    z0 = float(S.static_sinkage_m(pressure, soil, p.track_width_m))
    resistance = 2.0 * float(S.compaction_resistance_n(0.5 * float(np.sum(loads_n)), soil, p.track_width_m,
                                                       p.contact_length_m))
    return z0, resistance


@pytest.mark.parametrize("material", ["dry-sand", "sandy-loam"])
def test_static_sinkage_and_compaction_resistance_meet_bekker(material: str) -> None:
    plant = MujocoPlant(None, SOFT, options=MujocoPlantOptions(plane_material=material, settle_s=2.0))
    rigid = MujocoPlant(None, options=MujocoPlantOptions(plane_material=material, settle_s=2.0))
    soil = plant.terrain_layer.soil
    z0, _ = _closed_forms(plant, material, soil.load_n)
    assert soil.sinkage_m.mean() == pytest.approx(z0, rel=0.10)
    assert soil.load_n.sum() == pytest.approx(plant.params.total_mass_kg * 9.81, rel=0.02)   # all on the pads
    # MuJoCo rests the vehicle in the rut: the chassis sits lower than on rigid ground by about the sinkage.
    assert rigid.state().z_m - plant.state().z_m == pytest.approx(soil.sinkage_m.mean(), rel=0.15, abs=5e-4)
    data = plant.model.hfield_data
    assert 0.0 <= data.min() and data.max() <= 1.0
    resistance, loads = [], []
    for i in range(700):                 # steady after leaving the start pit and the start-up slip (≈ 4 s)
        plant.step(1.0, 1.0, 0.01)
        if i >= 450:
            resistance.append(soil.resistance_soil_n.sum())
            loads.append(soil.load_n.copy())
    _, closed = _closed_forms(plant, material, np.mean(loads, axis=0))
    assert np.mean(resistance) == pytest.approx(closed, rel=0.20)
    # The rut stays behind the vehicle, under the tracks only.
    heights = plant.deformation.heights_m()
    x, y = plant.terrain.grid_xy()
    col = int(np.argmin(np.abs(x - 0.5)))
    under = heights[np.abs(y - 1.0) < 0.06, col]
    between = heights[np.abs(y) < 0.3, col]
    pressure = float(np.sum(loads[-1])) / (2.0 * plant.params.track_width_m * plant.params.contact_length_m)
    rut = float(S.rebound_depth_m(z0, pressure, MATERIALS[material].bekker))    # sandy loam springs back fully
    assert under.min() == pytest.approx(-rut, rel=0.3, abs=2e-4) and np.all(between == 0.0)


def test_second_pass_meets_less_resistance_and_firm_ground_stays_rigid() -> None:
    plant = MujocoPlant(None, MujocoPlantConfig(deformable=True, ruts="shared"),
                        options=MujocoPlantOptions(plane_material="dry-sand"))

    def pass_resistance() -> float:
        plant.reset(np.array([0.0, 0.0, 0.0]))
        soil = plant.terrain_layer.soil          # reset starts a new record
        out = []
        for i in range(400):
            plant.step(1.0, 1.0, 0.01)
            if i >= 150:
                out.append(soil.resistance_soil_n.sum())
        return float(np.mean(out))

    first = pass_resistance()
    second = pass_resistance()
    assert second < 0.5 * first
    concrete = MujocoPlant(None, SOFT, options=MujocoPlantOptions(plane_material="concrete"))
    assert concrete.deformation is None and concrete.terrain is None


def test_spinning_tracks_dig_in_while_the_vehicle_stalls() -> None:
    plant = MujocoPlant(None, SOFT, options=MujocoPlantOptions(plane_material="loose-sand", settle_s=2.0))
    static = plant.terrain_layer.soil.sinkage_m.mean()
    state = plant.state()
    sinkage, xs = [], []
    for _ in range(140):                    # 2.8 s, belts at 1.5 m/s, the chassis tethered to x = 0 (spring-damper)
        plant.drawbar_force_n = 2e5 * state.pose[0] + 4e4 * state.twist[0]
        state = plant.step(1.5, 1.5, 0.02)
        sinkage.append(plant.terrain_layer.soil.sinkage_m.mean())
        xs.append(state.pose[0])
    # Slip above 95 % all along (the belts travel 4.2 m), and the pads sink deeper and deeper.
    assert max(abs(x) for x in xs) < 0.05 * 1.5 * 2.8
    assert sinkage[-1] > max(1.3 * static, sinkage[50] + 0.015)


def test_run_result_carries_the_ruts_for_the_recording() -> None:
    from tracksim.core.paths import Course
    from tracksim.core.sensors import NavSensor, Sensors
    from tracksim.core.sim import LoopConfig, run_closed_loop
    from tracksim_controllers import make

    terrain = T.flat(half_size_m=(10.0, 5.0), resolution=(51, 26), material="dry-sand")
    plant = MujocoPlant(terrain, SOFT)
    course = Course.from_waypoints([(-4.0, 0.0), (2.0, 0.0)], smooth=False)
    result = run_closed_loop(plant, make("hbz", "paper-real"), course, NavSensor(Sensors(),
                                                                                 np.random.default_rng(0)),
                             np.array([-4.0, 0.0, 0.0]), LoopConfig(timeout_s=4.0))
    assert len(result.terrain_updates) >= 3
    times = [t for t, _ in result.terrain_updates]
    assert np.all(np.diff(times) > 0.5)
    last = result.terrain_updates[-1][1]
    assert last.shape == terrain.heights_m.shape and last.min() < -0.005


def test_at_half_slip_loose_sand_sinks_as_lyasko_predicts_and_deep_ruts_carry_no_roller() -> None:
    """50 % slip on loose sand (the validate test, shortened): each station sinks ≈ K_s(0.5) z₀(its pressure) = 2 z₀
    (the median over three realisations, start x ± 1 µm, of the median over the stations of measured / Lyasko within
    0.2 of 1: a statistic one run's rounding cannot flip); the vehicle rests in the deep rut on its pads alone (the
    idler and sprocket, as wide as the belt, do not wedge into its walls)."""
    from tracksim.studies.validate import slip_sinkage

    (row,) = slip_sinkage("loose-sand", run_s=6.0, start_offsets_m=(0.0, 1e-6, -1e-6))
    assert len(row.inputs["realization_ratios"]) == 3 and row.measured == np.median(row.inputs["realization_ratios"])
    assert row.inputs["slip"] == pytest.approx(0.5, abs=0.05) and row.inputs["slip_factor"] > 1.8
    assert row.theory == 1.0 and row.measured == pytest.approx(1.0, abs=0.2) and row.passed
    assert row.inputs["stations"] == 2 * MujocoPlant(T.flat(half_size_m=(6.0, 4.0), resolution=(13, 9),
                                                           material="loose-sand")).params.stations_per_track
    assert row.inputs["mean_sinkage_m"] > 1.8 * float(
        S.static_sinkage_m(row.inputs["pressure_pa"], MATERIALS["loose-sand"].bekker, row.inputs["width_m"]))
    snow = MujocoPlant(T.flat(half_size_m=(6.0, 4.0), resolution=(13, 9), material="snow"), SOFT)
    soil = snow.terrain_layer.soil
    weight = snow.params.total_mass_kg * 9.81
    z0 = float(S.static_sinkage_m(soil.load_n.sum() / (2 * snow.params.track_width_m * snow.params.contact_length_m),
                                  MATERIALS["snow"].bekker, snow.params.track_width_m))
    assert z0 > 0.15 and soil.sinkage_m.mean() == pytest.approx(z0, rel=0.05)
    assert soil.load_n.sum() == pytest.approx(weight, rel=0.02)
