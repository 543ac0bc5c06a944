"""Deformable soil from scenario files: the [plant] keys, shared ruts run after run (the same for any number of
workers), firm materials rigid, and the deformed terrain and the pad contact forces in a real recording."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rerun.chunk import RrdReader
from test_scenario import MUJOCO, mutated, write

from tracksim.execution.runner import RunSpec, run_scenario
from tracksim.output.sinks import standard_sinks
from tracksim.physics.vehicle import GRAVITY_MPS2
from tracksim.scenario import ScenarioError, load_scenario

NS_PER_S = 1e9

#: Two controllers × two runs on 8 m of loose sand (about 8 cm of static sinkage under the THEMIS-like vehicle).
SOFT: dict[str, Any] = mutated(mutated(mutated(MUJOCO, "plant", {
    "kind": "mujoco", "vehicle": "themis", "timestep_s": 0.002, "deformable": True, "ruts": "shared"}),
    "terrain", {"kind": "flat", "half_size_m": [12.0, 6.0], "resolution": [49, 25], "material": "loose-sand"}),
    "controllers", {"adrc": {"preset": "paper-real"}, "hbz": {"preset": "paper-real"}})
SOFT = mutated(mutated(SOFT, "path", {"shape": "straight", "length_m": 8.0, "start": [-4.0, 0.0, 0.0]}),
               "runs", 2)
SOFT.pop("materials")


def _times_s(rrd: Path, entity: str) -> np.ndarray:
    """Times [s] at which ``entity`` or an entity under it was logged."""
    chunks = [c for c in RrdReader(rrd).stream().to_chunks()
              if (c.entity_path == entity or c.entity_path.startswith(entity + "/")) and not c.is_static]
    if not chunks:
        return np.zeros(0)
    return np.unique(np.concatenate([c.to_record_batch().column("sim_time").cast("int64").to_numpy()
                                     for c in chunks])) / NS_PER_S


def _rut_front_m(result: Any, when: int) -> float:
    """Largest x [m] of the vertices of the scene grid (flat, 0.5 m cells from x = −12 m) lowered by more than 2 cm
    in the terrain snapshot ``when`` of a run."""
    rows, cols = np.nonzero(result.terrain_updates[when][1] < -0.02)
    return -12.0 + 0.5 * float(cols.max()) if cols.size else -np.inf


def test_plant_keys_reach_the_plant_and_ranges_are_on_the_fields(tmp_path: Path) -> None:
    scenario = load_scenario(write(tmp_path, SOFT))
    plant = scenario.build_plant(scenario.build_terrain(np.random.default_rng(0)))
    assert plant.deformation is not None and plant.keep_ruts
    assert plant.deformation.grid.cell_m == pytest.approx((0.1, 0.1))
    fresh = load_scenario(write(tmp_path, mutated(SOFT, "plant.ruts", "fresh"), "fresh.toml"))
    assert not fresh.build_plant(fresh.build_terrain(np.random.default_rng(0))).keep_ruts
    # Firm ground stays rigid with deformable = true; the default is rigid everywhere.
    firm = load_scenario(write(tmp_path, mutated(SOFT, "terrain.material", "concrete"), "firm.toml"))
    assert firm.build_plant(firm.build_terrain(np.random.default_rng(0))).deformation is None
    rigid = load_scenario(write(tmp_path, mutated(SOFT, "plant.deformable", False), "rigid.toml"))
    assert rigid.build_plant(rigid.build_terrain(np.random.default_rng(0))).deformation is None
    for key, value in (("plant.soil_cell_m", 0.005), ("plant.ruts", "kept")):
        with pytest.raises(ScenarioError) as info:
            load_scenario(write(tmp_path, mutated(SOFT, key, value), "bad.toml"))
        assert key in str(info.value) and str(value) in str(info.value)


@pytest.mark.slow
def test_shared_ruts_carry_over_in_run_order_for_any_number_of_workers(tmp_path: Path) -> None:
    shared = load_scenario(write(tmp_path, SOFT, "shared.toml"))
    fresh = load_scenario(write(tmp_path, mutated(SOFT, "plant.ruts", "fresh"), "fresh.toml"))
    runs = {name: run_scenario(RunSpec(scenario, tmp_path / name, outputs=standard_sinks("off", plots=False),
                                       max_time_s=3.0, workers=workers, progress=False))
            for name, scenario, workers in (("shared", shared, 1), ("pooled", shared, 2), ("fresh", fresh, 1))}
    assert [(r.controller, r.run_index) for r in runs["shared"]] == [("adrc", 0), ("hbz", 0), ("adrc", 1),
                                                                     ("hbz", 1)]
    for one, pooled in zip(runs["shared"], runs["pooled"], strict=True):
        for column in ("x_m", "y_m", "z_m", "yaw_rad", "cmd_v_left_mps"):
            np.testing.assert_array_equal(one.trajectory[column], pooled.trajectory[column])
    for index in (0, 1):         # adrc, hbz: each controller's run 1 starts in the ruts of its own run 0
        first, second = runs["shared"][index], runs["shared"][index + 2]
        fresh_second = runs["fresh"][index + 2]
        assert first.status == second.status == "timeout"
        assert first.terrain_updates[0][0] == 0.0 and second.terrain_updates[0][0] == 0.0
        start = _rut_front_m(first, 0)          # the vehicle settled into the sand at the start
        assert start > -4.0 and _rut_front_m(fresh_second, 0) == start
        assert _rut_front_m(second, 0) >= _rut_front_m(first, -1) >= start + 0.5, (start, _rut_front_m(first, -1))
        # run 0 is the same whether the ruts are shared; run 1 is not (it drives in the ruts)
        np.testing.assert_array_equal(first.trajectory["x_m"], runs["fresh"][index].trajectory["x_m"])
        assert not np.array_equal(second.trajectory["z_m"], fresh_second.trajectory["z_m"])


@pytest.mark.slow
def test_recording_has_the_deformed_terrain_over_time_and_contact_arrows(tmp_path: Path) -> None:
    """Acceptance (issues 9, 14): the .rrd of a run on soft soil updates that run's terrain at several times, a
    rigid run's does not; with contacts on, the pad force arrows carry the vehicle's weight."""
    one_run = mutated(mutated(SOFT, "runs", 1), "controllers", {"adrc": {"preset": "paper-real"}})
    soft = load_scenario(write(tmp_path, one_run, "soft.toml"))
    rigid = load_scenario(write(tmp_path, mutated(one_run, "plant.deformable", False), "rigid.toml"))
    run_scenario(RunSpec(soft, tmp_path / "soft", outputs=standard_sinks("save", plots=False), max_time_s=2.5,
                         record_contacts=True, progress=False))
    run_scenario(RunSpec(rigid, tmp_path / "rigid", outputs=standard_sinks("save", plots=False), max_time_s=2.5,
                         progress=False))
    soft_rrd, rigid_rrd = tmp_path / "soft" / "recording.rrd", tmp_path / "rigid" / "recording.rrd"
    terrain = _times_s(soft_rrd, "/runs/adrc/run0/terrain")
    assert len(terrain) >= 3 and terrain[0] == 0.0 and terrain[-1] >= 2.0
    rigid_entities = {c.entity_path for c in RrdReader(rigid_rrd).stream().to_chunks()}
    assert "/runs/adrc/run0/vehicle" in rigid_entities
    assert not any(e.startswith("/runs/adrc/run0/terrain") or e.endswith("/contacts") for e in rigid_entities)
    # Contact arrows at 10 Hz; their vertical components add up to the weight once the vehicle rests.
    from tracksim.output.recording import CONTACT_ARROW_M_PER_N

    times = _times_s(soft_rrd, "/runs/adrc/run0/contacts")
    assert len(times) >= 20 and np.allclose(np.diff(times), 0.1, atol=0.021)
    chunks = [c for c in RrdReader(soft_rrd).stream().to_chunks() if c.entity_path == "/runs/adrc/run0/contacts"
              and not c.is_static]
    vectors = [np.asarray(v) for c in chunks for v in c.to_record_batch().column("Arrows3D:vectors").to_pylist()]
    weight = soft.vehicle_params.total_mass_kg * GRAVITY_MPS2
    assert vectors[0].shape[0] >= 12
    assert vectors[0][:, 2].sum() / CONTACT_ARROW_M_PER_N == pytest.approx(weight, rel=0.05)
