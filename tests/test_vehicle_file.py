"""The vehicle parameter file through the schema: strict keys, ranges, one-line errors, the derived box inertia,
the copy and hash in the run directory, the drive's speed limit at load time, and validate/characterize on it."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import pytest
from test_scenario import MUJOCO, assert_one_line_error, run_cli, write

from tracksim.physics.vehicle import DEFAULT_PARAMS_FILE, THEMIS
from tracksim.physics.vehicle_file import box_inertia_kgm2
from tracksim.scenario import ScenarioError
from tracksim.scenario.load import load_scenario, load_vehicle_file

REPO = Path(__file__).resolve().parent.parent
SMALL = REPO / "examples" / "vehicle" / "small-ugv.toml"


def edited(tmp_path: Path, pattern: str, replacement: str, source: Path = DEFAULT_PARAMS_FILE) -> Path:
    text, n = re.subn(pattern, replacement, source.read_text(), flags=re.M)
    assert n == 1, pattern
    out = tmp_path / "vehicle.toml"
    out.write_text(text)
    return out


def test_the_themis_file_reads_as_before_and_the_box_inertia_reproduces_its_documented_values(tmp_path: Path) -> None:
    assert THEMIS.inertia_kgm2 == (708.0, 947.0, 1326.0) and THEMIS.gauge_m == 2.0 and THEMIS.stations_per_track == 8
    derived = load_vehicle_file(edited(tmp_path, r"^inertia_kgm2 = .*$", ""))
    # models/themis/README.md step [5]: a uniform 2.4 × 2.0 × 1.1 m box of 1630 kg
    assert derived.inertia_kgm2 == pytest.approx((708.0, 947.0, 1326.0), rel=1e-3)
    # the formula itself: a cube of side a has I = m a² / 6 about every axis; a thin rod m L² / 12 about y and z
    assert box_inertia_kgm2(6.0, 1.0, 1.0, 1.0) == pytest.approx((1.0, 1.0, 1.0))
    assert box_inertia_kgm2(12.0, 2.0, 1e-9, 1e-9) == pytest.approx((0.0, 4.0, 4.0), abs=1e-12)


@pytest.mark.parametrize(("pattern", "replacement", "fragments"), [
    (r"^pad_radius_m = 0.12", "pad_radius_mm = 0.12", ("track.pad_radius_mm", "unknown key", "pad_radius_m")),
    (r"^total_mass_kg = 1630.0", "", ("body.total_mass_kg", "required key is missing")),
    (r"^gauge_m = 2.0", "gauge_m = -2.0", ("body.gauge_m", "-2.0", "must be in (0, 20]")),
    (r"^gauge_m = 2.0", 'gauge_m = "2"', ("body.gauge_m", "not a number")),
    (r"^pad_radius_m = 0.12", "pad_radius_m = 0.2", ("track.pad_radius_m", "half the station pitch")),
    (r"^stations_per_track = 8", "stations_per_track = 8.5", ("track.stations_per_track", "not an integer")),
])
def test_a_bad_vehicle_file_is_one_line_naming_the_file_and_key_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], pattern: str, replacement: str,
        fragments: tuple[str, ...]) -> None:
    path = edited(tmp_path, pattern, replacement)
    with pytest.raises(ScenarioError):
        load_vehicle_file(path)
    for argv in (["validate", "--vehicle", str(path), "--test", "pivot-icr", "--material", "concrete"],
                 ["characterize", "--material", "concrete", "--vehicle", str(path)],
                 ["run", str(write(tmp_path, {**MUJOCO, "plant": {"kind": "mujoco", "vehicle": "vehicle.toml"}})),
                  "--out", str(tmp_path / "out"), "--rerun", "off"]):
        code, _, err = run_cli(capsys, argv)
        assert code == 2
        assert_one_line_error(err, str(path), *fragments)
    assert not (tmp_path / "out").exists()


def test_a_controller_faster_than_the_drive_is_refused_at_load_time(tmp_path: Path) -> None:
    data = {**MUJOCO, "plant": {"kind": "mujoco", "vehicle": str(SMALL)},
            "controllers": {"morin": {"preset": "paper-real", "reference_speed_mps": 3.5}}}
    with pytest.raises(ScenarioError, match=r"controllers\.morin\.reference_speed_mps: 3\.5 — above the vehicle's "
                                            r"top belt speed drive\.max_track_speed_mps = 3 m/s"):
        load_scenario(write(tmp_path, data))
    data["controllers"]["morin"]["reference_speed_mps"] = 2.5
    assert load_scenario(write(tmp_path, data)).vehicle_params.gauge_m == 1.5


@pytest.mark.slow
def test_the_vehicle_file_is_copied_into_the_run_and_hashed(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    data = {**MUJOCO, "runs": 1, "plant": {"kind": "mujoco", "vehicle": str(SMALL)},
            "controllers": {"morin": {"preset": "paper-real"}}}
    code, _, err = run_cli(capsys, ["run", str(write(tmp_path, data)), "--out", str(tmp_path / "out"),
                                    "--rerun", "off", "--no-plots", "--max-time", "0.5"])
    assert code in (0, 1), err
    meta = json.loads((tmp_path / "out" / "meta.json").read_text())
    assert meta["vehicle"]["sha256"] == hashlib.sha256(SMALL.read_bytes()).hexdigest()
    assert (tmp_path / "out" / "vehicle.toml").read_bytes() == SMALL.read_bytes()


@pytest.mark.slow
def test_validate_and_characterize_use_the_vehicle_files_own_parameters(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture) -> None:
    from tracksim.studies import characterize, validate

    small = load_vehicle_file(SMALL)
    rows = {name: validate.run_suite(["concrete"], ["pivot-icr"], vehicle=vehicle)[0]
            for name, vehicle in (("small", small), ("themis", None))}
    assert rows["small"].inputs["gauge_m"] == 1.5 and rows["themis"].inputs["gauge_m"] == 2.0
    assert rows["small"].theory != pytest.approx(rows["themis"].theory, rel=0.05)
    assert rows["small"].passed
    report = characterize.characterize("concrete", manoeuvres=[(-1.0, 1.0)], drawbar_fractions=(), vehicle=small)
    assert report["gauge_m"] == 1.5 and report["contact_length_m"] == 1.6
    code, out, _ = run_cli(capsys, ["validate", "--vehicle", str(SMALL), "--test", "pivot-icr", "--material",
                                    "concrete"])
    assert code == 0 and "1 of 1 tests pass" in out
