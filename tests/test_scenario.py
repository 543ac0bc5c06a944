"""Scenario loader: every shipped file loads; every kind of bad input gives one line naming file, key and value.

Bad input is checked through the command line (``tracksim.cli.main(["run", FILE])``): exit code 2, exactly one
line on stderr containing the file, the key and the value, and no traceback.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tracksim import cli
from tracksim.scenario import (
    SCENARIOS_DIR,
    Scenario,
    ScenarioError,
    format_value,
    load_scenario,
    shipped_scenarios,
)

# --------------------------------------------------------------------------------------------- a tiny TOML writer


def _toml_value(value: Any) -> str:
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return format_value(value, limit=10_000)


def _toml_key(key: str) -> str:
    return key if all(c.isalnum() or c in "-_" for c in key) else f'"{key}"'


def dump_toml(data: dict[str, Any]) -> str:
    """TOML text for nested dicts of scalars, lists and (inline) tables — enough for these tests."""
    lines: list[str] = []

    def table(prefix: str, body: dict[str, Any]) -> None:
        scalars = {k: v for k, v in body.items() if not isinstance(v, dict)}
        tables = {k: v for k, v in body.items() if isinstance(v, dict)}
        if prefix and (scalars or not tables):
            lines.append(f"[{prefix}]")
        lines.extend(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in scalars.items())
        for k, v in tables.items():
            table(f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k), v)

    table("", data)
    return "\n".join(lines) + "\n"


KINEMATIC: dict[str, Any] = {
    "name": "tiny",
    "description": "short straight on the ideal kinematic plant",
    "runs": 2,
    "seed": 3,
    "plant": {"kind": "kinematic", "y_left_m": 1.0, "y_right_m": -1.0, "x_c_m": 0.0, "gauge_m": 2.0},
    "path": {"shape": "straight", "length_m": 6.0},
    "initial": {"offset_m": 0.5},
    "controllers": {"morin": {"preset": "paper-sim", "k2": 5.0}, "hbz": {"preset": "paper-sim"}},
    "sensors": {"rate_hz": 50.0, "noise": True},
    "control": {"rate_hz": 50.0},
    "stop": {"timeout_s": 10.0},
    "metrics": {"s_min_m": 1.0},
}

MUJOCO: dict[str, Any] = {
    "name": "tiny-3d",
    "plant": {"kind": "mujoco", "vehicle": "themis", "timestep_s": 0.002},
    "terrain": {"kind": "flat", "half_size_m": 20.0, "material": "dry-sand",
                "regions": [{"shape": "half_plane", "material": "concrete", "point_xy_m": [5.0, 0.0]}]},
    "materials": {"dry-sand": {"motion_resistance": 0.1}},
    "path": {"shape": "straight", "length_m": 10.0},
    "controllers": {"adrc": {"preset": "paper-real"}},
}


def write(tmp_path: Path, data: dict[str, Any], name: str = "scenario.toml") -> Path:
    file = tmp_path / name
    file.write_text(dump_toml(data), encoding="utf-8")
    return file


def mutated(base: dict[str, Any], dotted: str, value: Any) -> dict[str, Any]:
    """Copy of ``base`` with ``dotted`` set to ``value`` (``DELETE`` removes it)."""
    data = copy.deepcopy(base)
    *parents, last = dotted.split(".")
    node = data
    for key in parents:
        node = node.setdefault(key, {})
    if value is DELETE:
        node.pop(last, None)
    else:
        node[last] = value
    return data


DELETE = object()


def run_cli(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    code = cli.main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_one_line_error(err: str, *fragments: str) -> str:
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got {lines!r}"
    for fragment in fragments:
        assert fragment in lines[0], f"{fragment!r} not in {lines[0]!r}"
    return lines[0]


# --------------------------------------------------------------------------------------------- valid input


def test_the_required_scenarios_are_shipped() -> None:
    names = {p.stem for p in shipped_scenarios()}
    required = {"table3-ideal", "table3-outward", "table3-forward", "table3-combined", "sand-straight-2m",
                "sand-straight-1m", "sand-curved", "transition", "rough"}
    assert required <= names


@pytest.mark.parametrize("file", shipped_scenarios(), ids=lambda p: p.stem)
def test_every_shipped_scenario_loads(file: Path) -> None:
    scenario = load_scenario(file)
    assert isinstance(scenario, Scenario)
    assert scenario.name == file.stem  # the name is what `tracksim list` and the output dir show
    assert scenario.description
    assert scenario.controllers
    path = scenario.build_course()
    assert path.length_m > 1.0


def test_paper_conditions_and_field_experiments_are_encoded() -> None:
    """Table 2 ICRs, the field offsets and k, and Table 5's window, as the paper gives them."""
    icrs = {"ideal": (1.0, -1.0, 0.0), "outward": (5.0, -5.0, 0.0), "forward": (1.0, -1.0, 0.3),
            "combined": (5.0, -3.0, -0.35)}
    for condition, expected in icrs.items():
        plant = load_scenario(SCENARIOS_DIR / f"table3-{condition}.toml").plant
        assert (plant.y_left_m, plant.y_right_m, plant.x_c_m) == expected
    straight2 = load_scenario(SCENARIOS_DIR / "sand-straight-2m.toml")
    straight1 = load_scenario(SCENARIOS_DIR / "sand-straight-1m.toml")
    curved = load_scenario(SCENARIOS_DIR / "sand-curved.toml")
    assert (straight2.initial.offset_m, straight2.runs, straight2.path.length_m) == (2.0, 1, 30.0)
    assert (straight1.initial.offset_m, straight1.runs) == (1.0, 5)
    assert curved.runs == 3 and curved.metrics.x_min_m == -20.0
    for scenario in (straight2, straight1, curved):
        assert scenario.plant.kind == "mujoco"
        assert {c.preset for c in scenario.controllers} == {"paper-real"}
    transition = load_scenario(SCENARIOS_DIR / "transition.toml")
    assert transition.terrain.material == "concrete"
    assert [r.material for r in transition.terrain.regions] == ["loose-sand"]


def test_initial_offset_puts_the_vehicle_left_of_the_path(tmp_path: Path) -> None:
    data = mutated(KINEMATIC, "path", {"shape": "straight", "length_m": 5.0, "start": [1.0, 2.0, 0.7]})
    scenario = load_scenario(write(tmp_path, data))
    path = scenario.build_course()
    x, y, yaw = scenario.initial_pose(path)
    s, x_e, y_e, th_e = path.errors(x, y, yaw, 0.0, 1.0)
    assert y_e == pytest.approx(0.5, abs=1e-9) and x_e == pytest.approx(0.0, abs=1e-9)
    assert th_e == pytest.approx(0.0, abs=1e-9)
    # offset along the left normal of the start tangent (yaw 0.7 rad)
    assert (x, y) == pytest.approx((1.0 - 0.5 * math.sin(0.7), 2.0 + 0.5 * math.cos(0.7)))


def test_waypoint_csv_is_read_relative_to_the_scenario_file(tmp_path: Path) -> None:
    sub = tmp_path / "courses"
    sub.mkdir()
    (sub / "course.csv").write_text("x_m,y_m\n0,0\n5,0\n10,2\n15,2\n", encoding="utf-8")
    data = mutated(KINEMATIC, "path", {"shape": "waypoints", "file": "courses/course.csv", "smooth": True})
    scenario = load_scenario(write(tmp_path, data))
    assert scenario.waypoints == ((0.0, 0.0), (5.0, 0.0), (10.0, 2.0), (15.0, 2.0))
    path = scenario.build_course()
    assert path.pose_at(path.length_m)[:2] == pytest.approx((15.0, 2.0), abs=1e-6)


def test_segments_path_matches_its_geometry(tmp_path: Path) -> None:
    data = mutated(KINEMATIC, "path", {"shape": "segments", "start": [0.0, 0.0, 0.0],
                                        "segments": [{"length_m": 4.0}, {"radius_m": 2.0, "angle_rad": math.pi / 2}]})
    path = load_scenario(write(tmp_path, data)).build_course()
    assert path.length_m == pytest.approx(4.0 + math.pi, rel=1e-6)
    assert path.pose_at(path.length_m) == pytest.approx((6.0, 2.0, math.pi / 2), abs=1e-6)


def test_mujoco_scenario_validates_terrain_and_material_changes(tmp_path: Path) -> None:
    scenario = load_scenario(write(tmp_path, MUJOCO))
    assert scenario.materials["dry-sand"].motion_resistance == 0.1
    assert scenario.materials["concrete"].motion_resistance != 0.1
    assert scenario.track_gauge_m > 0
    terrain = scenario.build_terrain(np.random.default_rng(0))
    assert terrain.material_name_at(10.0, 0.0) == "concrete"
    assert terrain.material_name_at(-10.0, 0.0) == "dry-sand"


def test_scenario_error_is_one_line() -> None:
    error = ScenarioError("scenarios/x.toml", "controllers.morin.k2", -1.0, "must be\n > 0")
    assert str(error) == "scenarios/x.toml: controllers.morin.k2: -1.0 — must be > 0"


# --------------------------------------------------------------------------------------------- bad input

# (case id, base, dotted key to change, new value, fragments the one-line error must contain)
BAD_INPUT: list[tuple[str, dict[str, Any], str, Any, tuple[str, ...]]] = [
    # unknown keys, at every level
    ("unknown-top", KINEMATIC, "colour", "red", ("colour", '"red"', "unknown key")),
    ("unknown-plant", KINEMATIC, "plant.y_left", 1.5, ("plant.y_left", "1.5", "y_left_m")),
    ("unknown-plant-kind-specific", KINEMATIC, "plant.timestep_s", 0.001, ("plant.timestep_s", "0.001")),
    ("unknown-path", KINEMATIC, "path.radius_m", 3.0, ("path.radius_m", "3.0")),
    ("unknown-initial", KINEMATIC, "initial.offset", 1.0, ("initial.offset", "1.0")),
    ("unknown-controller-key", KINEMATIC, "controllers.morin.k9", 1.0, ("controllers.morin.k9", "1.0")),
    ("unknown-sensors", KINEMATIC, "sensors.rate", 10.0, ("sensors.rate", "10.0")),
    ("unknown-control", KINEMATIC, "control.period_s", 0.02, ("control.period_s", "0.02")),
    ("unknown-stop", KINEMATIC, "stop.at_end", True, ("stop.at_end", "true")),
    ("unknown-metrics", KINEMATIC, "metrics.x_from", -20.0, ("metrics.x_from", "-20.0")),
    ("unknown-terrain", MUJOCO, "terrain.colour", "sand", ("terrain.colour", "unknown key")),
    ("unknown-terrain-region", MUJOCO, "terrain.regions",
     [{"shape": "half_plane", "material": "concrete", "point_xy_m": [5.0, 0.0], "size": 2.0}],
     ("terrain.regions[0].size", "unknown key")),
    ("unknown-material-key", MUJOCO, "materials.dry-sand.colour", 1.0, ("materials.dry-sand.colour", "1.0")),
    ("terrain-on-kinematic", KINEMATIC, "terrain", {"kind": "flat"}, ("terrain", "mujoco")),
    # wrong types
    ("type-runs", KINEMATIC, "runs", "five", ("runs", '"five"', "integer")),
    ("type-runs-float", KINEMATIC, "runs", 2.5, ("runs", "2.5", "integer")),
    ("type-icr", KINEMATIC, "plant.y_left_m", "wide", ("plant.y_left_m", '"wide"', "number")),
    ("type-length-bool", KINEMATIC, "path.length_m", True, ("path.length_m", "true", "number")),
    ("type-noise", KINEMATIC, "sensors.noise", 1, ("sensors.noise", "1", "true or false")),
    ("type-pose-length", KINEMATIC, "initial.pose", [1.0, 2.0], ("initial.pose", "[1.0, 2.0]")),
    ("type-timeout", KINEMATIC, "stop.timeout_s", "long", ("stop.timeout_s", '"long"')),
    ("type-table", KINEMATIC, "sensors", 5, ("sensors", "5", "table")),
    ("type-kind", KINEMATIC, "plant.kind", "bicycle", ("plant.kind", '"bicycle"', "kinematic")),
    ("type-shape", KINEMATIC, "path.shape", "spiral", ("path.shape", '"spiral"', "straight")),
    ("type-override", KINEMATIC, "controllers.morin.k2", "big", ("controllers.morin.k2", "big")),
    ("type-terrain", MUJOCO, "terrain.half_size_m", "big", ("terrain.half_size_m", "big", "not a number")),
    ("terrain-key-of-other-kind", MUJOCO, "terrain.amplitude_m", 0.25, ("terrain.amplitude_m", "0.25", "not used")),
    # out of range
    ("range-runs", KINEMATIC, "runs", 0, ("runs", "0", "[1, 1000]")),
    ("range-seed", KINEMATIC, "seed", -1, ("seed", "-1")),
    ("range-length", KINEMATIC, "path.length_m", -3.0, ("path.length_m", "-3.0")),
    ("range-icr-order", KINEMATIC, "plant.y_left_m", -2.0, ("plant.y_left_m", "-2.0")),
    ("range-gauge", KINEMATIC, "plant.gauge_m", 0.0, ("plant.gauge_m", "0.0")),
    ("range-sensor-rate", KINEMATIC, "sensors.rate_hz", 0.0, ("sensors.rate_hz", "0.0")),
    ("range-dropout", KINEMATIC, "sensors.dropout_probability", 1.5, ("sensors.dropout_probability", "1.5")),
    ("range-control-rate", KINEMATIC, "control.rate_hz", -50.0, ("control.rate_hz", "-50.0")),
    ("range-timeout", KINEMATIC, "stop.timeout_s", -1.0, ("stop.timeout_s", "-1.0")),
    ("range-window", KINEMATIC, "metrics", {"x_min_m": 5.0, "x_max_m": -5.0}, ("metrics.x_max_m", "-5.0")),
    ("range-gain", KINEMATIC, "controllers.morin.k2", -1.0, ("controllers.morin.k2", "-1.0")),
    ("range-jitter", KINEMATIC, "initial.jitter_position_m", -0.1, ("initial.jitter_position_m", "-0.1")),
    ("range-timestep", MUJOCO, "plant.timestep_s", 0.5, ("plant.timestep_s", "0.5")),
    ("range-layer-period", MUJOCO, "plant.layer_period_s", 0.0, ("plant.layer_period_s", "0.0", "(0, 0.1] s")),
    ("range-terrain", MUJOCO, "terrain.half_size_m", -5.0, ("terrain.half_size_m", "-5")),
    ("range-material", MUJOCO, "materials.dry-sand.friction", -0.3, ("materials.dry-sand", "-0.3")),
    ("range-friction-override", MUJOCO, "plant.friction_override", 0.0, ("plant.friction_override", "0.0")),
    # names that must exist
    ("unknown-controller", KINEMATIC, "controllers.pid", {"preset": "paper-sim"}, ("controllers.pid", "morin")),
    ("unknown-preset", KINEMATIC, "controllers.morin.preset", "fast", ("controllers.morin.preset", '"fast"')),
    ("missing-preset", KINEMATIC, "controllers.hbz", {"k1": 1.0}, ("controllers.hbz.preset", "missing")),
    ("bad-choice-override", KINEMATIC, "controllers.morin.reference", "nearest",
     ("controllers.morin.reference", "nearest")),
    ("no-controllers", KINEMATIC, "controllers", {}, ("controllers", "at least one")),
    ("unknown-terrain-material", MUJOCO, "terrain.material", "lava", ("terrain.material", "lava")),
    ("unknown-region-material", MUJOCO, "terrain.regions",
     [{"shape": "half_plane", "material": "ice", "point_xy_m": [5.0, 0.0]}], ("terrain.regions[0].material", "ice")),
    ("unknown-material-table", MUJOCO, "materials.lava", {"friction": 0.5}, ("materials.lava", "unknown material")),
    ("unknown-vehicle", MUJOCO, "plant.vehicle", "tank.toml", ("plant.vehicle", '"tank.toml"', "not found")),
    ("unknown-fig3-variant", KINEMATIC, "path", {"shape": "figure3", "variant": "arcs-r9"},
     ("path.variant", '"arcs-r9"')),
    # required keys
    ("missing-path", KINEMATIC, "path", DELETE, ("path", "missing")),
    ("missing-name", KINEMATIC, "name", DELETE, ("name", "missing")),
    ("missing-kind", KINEMATIC, "plant.kind", DELETE, ("plant.kind", "missing")),
    ("missing-terrain", MUJOCO, "terrain", DELETE, ("terrain", "missing")),
    ("bad-name", KINEMATIC, "name", "my run/1", ("name", '"my run/1"')),
    # paths with fewer than two distinct points
    ("points-one", KINEMATIC, "path", {"shape": "waypoints", "points": [[1.0, 2.0]]},
     ("path.points", "[[1.0, 2.0]]", "two distinct")),
    ("points-repeated", KINEMATIC, "path", {"shape": "waypoints", "points": [[1.0, 2.0], [1.0, 2.0], [1.0, 2.0]]},
     ("path.points", "two distinct")),
    ("points-and-file", KINEMATIC, "path", {"shape": "waypoints", "points": [[0, 0], [1, 0]], "file": "a.csv"},
     ("path", "exactly one")),
    ("points-wrong-shape", KINEMATIC, "path", {"shape": "waypoints", "points": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]},
     ("path.points[0]", "[0.0, 0.0, 0.0]")),
    ("missing-csv", KINEMATIC, "path", {"shape": "waypoints", "file": "nope.csv"},
     ("path.file", '"nope.csv"', "not found")),
    # non-finite and absurd numbers: rejected at the key, never a traceback or a failed run later
    ("nan-in-optional-tuple", KINEMATIC, "initial.pose", [0.0, math.nan, 0.0], ("initial.pose[1]", "nan", "finite")),
    ("nan-in-optional-number", MUJOCO, "plant.friction_override", math.nan, ("plant.friction_override", "finite")),
    ("range-icr-huge", KINEMATIC, "plant.x_c_m", 1e300, ("plant.x_c_m", "1e+300", "[-100, 100] m")),
    ("range-start-yaw-degrees", KINEMATIC, "path.start", [0.0, 0.0, 90.0], ("path.start[2]", "90.0", "2π")),
    ("range-waypoint-huge", KINEMATIC, "path", {"shape": "waypoints", "points": [[0.0, 0.0], [1e300, 1.0]]},
     ("path.points", "waypoint 1", "[-1e7, 1e7] m")),
    ("range-waypoints-too-long", KINEMATIC, "path", {"shape": "waypoints", "points": [[0.0, 0.0], [2e5, 0.0]]},
     ("path.points", "200000 m")),
    ("range-circle-too-long", KINEMATIC, "path", {"shape": "circle", "radius_m": 1e4, "turns": 50.0},
     ("path.turns", "50.0", "at most")),
    ("segment-empty-table", KINEMATIC, "path", {"shape": "segments", "segments": [{}]},
     ("path.segments[0]", "length_m", "radius_m")),
    ("segment-arc-without-angle", KINEMATIC, "path", {"shape": "segments", "segments": [{"radius_m": 3.0}]},
     ("path.segments[0].angle_rad", "missing")),
]


@pytest.mark.parametrize(("base", "key", "value", "fragments"), [c[1:] for c in BAD_INPUT],
                         ids=[c[0] for c in BAD_INPUT])
def test_bad_input_gives_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], base: dict[str, Any],
                                         key: str, value: Any, fragments: tuple[str, ...]) -> None:
    file = write(tmp_path, mutated(base, key, value))
    code, out, err = run_cli(capsys, ["run", str(file), "--rerun", "off", "--out", str(tmp_path / "out")])
    assert code == 2
    assert_one_line_error(err, str(file), *fragments)
    assert not (tmp_path / "out").exists()  # nothing runs on bad input
    with pytest.raises(ScenarioError):
        load_scenario(file)


def test_missing_scenario_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = tmp_path / "nowhere" / "x.toml"
    code, _, err = run_cli(capsys, ["run", str(file)])
    assert code == 2
    assert_one_line_error(err, str(file), "not found")


def test_invalid_toml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = tmp_path / "broken.toml"
    file.write_text('name = "x"\n[plant\nkind = 1\n', encoding="utf-8")
    code, _, err = run_cli(capsys, ["run", str(file)])
    assert code == 2
    assert_one_line_error(err, str(file), "invalid TOML", "line 2")


@pytest.mark.parametrize(("content", "fragments"), [
    ("x_m,y_m\n1.0,1.0\n1.0,1.0\n", ("two distinct", "(got 1)")),
    ("x_m,y_m\n3.0,4.0\n", ("two distinct", "(got 1)")),
    ("0,0\n1e300,0\n", ("waypoint 1", "[-1e7, 1e7] m")),
    ("x_m,y_m\n", ("two distinct", "(got 0)")),
    ("x_m,y_m\n0,0\n1,oops\n", ("line 3", "oops")),
    ("x_m,y_m\n0,0\n1\n", ("line 3",)),
])
def test_bad_waypoint_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str,
                          fragments: tuple[str, ...]) -> None:
    (tmp_path / "pts.csv").write_text(content, encoding="utf-8")
    file = write(tmp_path, mutated(KINEMATIC, "path", {"shape": "waypoints", "file": "pts.csv"}))
    code, _, err = run_cli(capsys, ["run", str(file)])
    assert code == 2
    assert_one_line_error(err, str(file), "path.file", '"pts.csv"', *fragments)
