"""Slip emerges from contact physics: ICRs vs Coulomb theory, invariances, terrain ordering, drawbar slip."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import pytest

from tracksim.physics.mujoco_plant import MujocoPlant, MujocoPlantOptions
from tracksim.physics.vehicle import GRAVITY_MPS2, THEMIS
from tracksim.studies.characterize import (
    characterize,
    format_report,
    parked_creep_mps,
    run_drawbar,
    run_manoeuvre,
    uphill_speed,
)

PIVOT = ((-1.0, 1.0),)
REPO = Path(__file__).resolve().parents[1]


@functools.cache
def _pivot(material: str, friction: float | None = None, motion_resistance: float | None = None,
           timestep_s: float | None = None) -> dict:
    return characterize(material, friction=friction, motion_resistance=motion_resistance, timestep_s=timestep_s,
                        manoeuvres=PIVOT, drawbar_fractions=())["manoeuvres"][0]


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


@pytest.mark.slow
def test_pivot_icrs_match_coulomb_theory_on_own_contacts_and_loads():
    r = _pivot("concrete", motion_resistance=0.0)
    t = r["theory"]
    assert _rel(r["y_left"], t["y_left"]) < 0.03
    assert _rel(r["y_right"], t["y_right"]) < 0.03
    # and slip is real: the ICRs lie outside the tracks (ideal would be ±B/2)
    assert r["y_left"] > 1.05 * THEMIS.gauge_m / 2 and r["y_right"] < -1.05 * THEMIS.gauge_m / 2
    assert abs(r["x_c"]) < 0.02


@pytest.mark.slow
def test_turn_icrs_match_steady_coulomb_theory_with_resistance():
    plant = MujocoPlant(None, options=MujocoPlantOptions(plane_material="dry-sand"))
    r = run_manoeuvre(plant, 0.0, 2.0)
    t = r["theory"]
    assert _rel(r["y_left"], t["y_left"]) < 0.03
    assert _rel(r["y_right"], t["y_right"]) < 0.03
    assert r["y_left"] < abs(r["y_right"])           # inner ICR moves in, outer moves out (Coulomb skid-steer theory)


@pytest.mark.slow
def test_pivot_icrs_do_not_depend_on_friction():
    low, high = _pivot("concrete", 0.4, 0.0), _pivot("concrete", 0.8, 0.0)
    assert _rel(low["y_left"], high["y_left"]) < 0.03
    assert _rel(low["y_right"], high["y_right"]) < 0.03


@pytest.mark.slow
def test_pivot_icrs_converge_in_timestep():
    fine, coarse = _pivot("concrete", None, 0.0, 0.001), _pivot("concrete", None, 0.0, 0.002)
    assert _rel(fine["y_left"], coarse["y_left"]) < 0.03
    assert _rel(fine["y_right"], coarse["y_right"]) < 0.03


@pytest.mark.slow
def test_pivot_is_mirror_symmetric():
    plant = MujocoPlant(None, options=MujocoPlantOptions(plane_material="dry-sand"))
    left, right = run_manoeuvre(plant, -1.0, 1.0), run_manoeuvre(plant, 1.0, -1.0)
    assert right["omega"] == pytest.approx(-left["omega"], rel=0.01)
    assert right["y_left"] == pytest.approx(-left["y_right"], rel=0.01)


@pytest.mark.slow
def test_terrain_moves_icrs_outward_and_dry_sand_matches_field_estimate():
    spread = {name: (_pivot(name)["y_left"], -_pivot(name)["y_right"])
              for name in ("concrete", "dry-sand", "loose-sand")}
    for side in (0, 1):
        assert spread["concrete"][side] < spread["dry-sand"][side] < spread["loose-sand"][side]
        assert abs(spread["dry-sand"][side] - 1.3) <= 0.15             # paper §3.2, Fig. 8 HBZ estimate


@pytest.mark.slow
def test_drawbar_slip_grows_with_load_as_janosi_predicts():
    plant = MujocoPlant(None, options=MujocoPlantOptions(plane_material="dry-sand"))
    weight = THEMIS.total_mass_kg * GRAVITY_MPS2
    runs = [run_drawbar(plant, 2.0, fraction * weight) for fraction in (0.1, 0.2, 0.3)]
    slips = [r["slip"] for r in runs]
    assert slips[0] < slips[1] < slips[2]
    for r in runs:
        assert r["slip"] == pytest.approx(r["slip_janosi"], rel=0.15)
    # Janosi slip is speed-independent (steady j = |u| s/V: i = u/V for any V)
    fast = run_drawbar(plant, 4.0, 0.2 * weight)
    assert fast["slip"] == pytest.approx(runs[1]["slip"], rel=0.1)


@pytest.mark.slow
def test_characterize_cli_writes_the_documented_json(tmp_path, capsys):
    import json

    from tracksim.cli import main as cli_main

    out = tmp_path / "c.json"
    assert cli_main(["characterize", "--material", "concrete", "--json", str(out), "--timestep", "0.002"]) == 0
    data = json.loads(out.read_text())
    assert data["gauge_m"] == THEMIS.gauge_m and data["contact_length_m"] == THEMIS.contact_length_m
    pairs = [(m["v_left"], m["v_right"]) for m in data["manoeuvres"]]
    assert pairs == [(-1.0, 1.0), (0.0, 2.0), (1.0, 2.0), (1.5, 1.5)]
    straight = data["manoeuvres"][3]
    assert straight["y_left"] is None and straight["omega"] == pytest.approx(0.0, abs=1e-3)
    for m in data["manoeuvres"][:3]:
        assert {"v_left", "v_right", "y_left", "y_right", "x_c", "omega"} <= set(m)
        assert m["y_left"] > 0 > m["y_right"]
    assert "concrete" in capsys.readouterr().out
    assert "null" in format_report(data)


def test_no_icr_or_slip_parameter_in_the_3d_plant():
    forbidden = ("icr", "steering_efficiency", "slip_ratio", "expansion")
    for file in sorted((REPO / "tracksim" / "physics").rglob("*.py")):
        name = file.name
        code = [line.split("#")[0] for line in file.read_text().splitlines()
                if not line.strip().startswith(("#", '"', "*"))]
        text = "\n".join(code).lower()
        for word in forbidden:
            assert f"{word}_" not in text and f"{word} =" not in text, f"{word!r} in {name}"


@pytest.mark.slow
def test_static_resistance_stalls_beyond_the_traction_limit_and_a_parked_vehicle_holds():
    # Dry sand: the traction limit is tan θ = μ − f_r (27.9°). Below it the vehicle climbs at about the belt speed;
    # above it the tracks spin and the resistance, which does not fade at zero speed, holds it (the smooth tanh
    # resistance let it crawl up at 2.2 cm/s). Parked at 20°, MuJoCo's soft friction cone must not let it creep.
    plant = MujocoPlant(None, options=MujocoPlantOptions(plane_material="dry-sand"))
    coeff = plant.material_coefficients
    limit = math.atan(coeff["friction"][0] - coeff["motion_resistance"][0])
    assert uphill_speed(plant, limit - math.radians(2.0), 1.0) > 0.8
    assert uphill_speed(plant, limit + math.radians(2.0), 1.0) < 0.005
    assert abs(parked_creep_mps(plant, math.radians(20.0))) < 1e-3


@pytest.mark.slow
def test_validate_cli_runs_a_reduced_suite_and_writes_the_documented_json(tmp_path, capsys):
    import json

    from tracksim.cli import main as cli_main

    out = tmp_path / "v.json"
    code = cli_main(["validate", "--material", "concrete", "--test", "pivot-icr", "--test", "parked-creep",
                     "--json", str(out), "--report", str(tmp_path / "report")])
    text = capsys.readouterr().out
    assert code == 0 and "PASS  pivot-icr" in text and "PASS  parked-creep" in text
    rows = json.loads(out.read_text())["tests"]
    assert [r["name"] for r in rows] == ["pivot-icr", "parked-creep"]
    for r in rows:
        assert set(r) >= {"name", "material", "inputs", "measured", "theory", "tolerance", "units", "passed"}
        assert r["material"] == "concrete" and r["passed"] is True
    assert set(rows[0]["inputs"]) == {"contact_length_m", "gauge_m", "mu", "motion_resistance"}
    assert abs(rows[0]["measured"] - rows[0]["theory"]) <= rows[0]["tolerance"]
    assert "| pivot-icr | concrete |" in (tmp_path / "report" / "validation.md").read_text()
    assert cli_main(["validate", "--material", "mud"]) == 2
