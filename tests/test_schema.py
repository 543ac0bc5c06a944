"""The scenario schema: terrain tables build what the builders build, its errors name the key, the value and the
rule, declared ranges hold for the shipped data, and no range is declared twice."""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from typing import Any

import numpy as np
import pytest
from test_scenario import MUJOCO

import tracksim_controllers as controllers
from tracksim.core import path_shapes
from tracksim.core.config import Within
from tracksim.physics import terrain as T
from tracksim.physics.materials import MATERIALS, Material, MaterialChanges
from tracksim.scenario import ScenarioError, load_scenario_data, schema
from tracksim_controllers.params import check_parameters, choices_of, interval_of

TERRAIN_TOML = """
[terrain]
kind = "fractal"
half_size_m = [20.0, 10.0]
resolution = [81, 41]
amplitude_m = 0.1
wavelength_m = 3.0
material = "dry-sand"

[[terrain.features]]
kind = "slope"
angle_rad = 0.1
start_x_m = 2.0
end_x_m = 8.0

[[terrain.features]]
kind = "bump"
height_m = 0.3
center_xy_m = [-5.0, 2.0]
radius_m = 1.5

[[terrain.regions]]
shape = "half_plane"
material = "loose-sand"
point_xy_m = [5.0, 0.0]
"""


def _with_terrain(table: dict[str, Any]) -> dict[str, Any]:
    data = copy.deepcopy(MUJOCO)
    data["terrain"] = table
    return data


def test_terrain_table_builds_the_same_terrain_as_the_builders() -> None:
    scenario = load_scenario_data(_with_terrain(tomllib.loads(TERRAIN_TOML)["terrain"]), "t.toml")
    built = scenario.build_terrain(np.random.default_rng(9))
    manual = T.fractal(np.random.default_rng(9), half_size_m=(20.0, 10.0), resolution=(81, 41), amplitude_m=0.1,
                       wavelength_m=3.0)
    manual = T.Slope(angle_rad=0.1, start_x_m=2.0, end_x_m=8.0).apply(manual)
    manual = T.Bump(height_m=0.3, center_xy_m=(-5.0, 2.0), radius_m=1.5).apply(manual)
    np.testing.assert_array_equal(built.heights_m, manual.heights_m)
    assert built.material_name_at(4.9, 0.0) == "dry-sand" and built.material_name_at(5.3, 0.0) == "loose-sand"


def test_terrain_kind_defaults() -> None:
    fractal = T.FractalTerrain(amplitude_m=0.1, wavelength_m=4.0)
    assert (fractal.resolution, fractal.material, fractal.roughness_beta) == (256, "dry-sand", 2.4)
    assert T.FlatTerrain().material == "concrete"


@pytest.mark.parametrize(("table", "fragments"), [
    ({"kind": "hills"}, ("terrain.kind", '"hills"', "flat, fractal")),
    ({"kind": "fractal", "amplitude_m": -0.3, "wavelength_m": 4.0}, ("terrain.amplitude_m", "-0.3", "[0, 100] m")),
    ({"kind": "fractal", "amplitude_m": 0.1, "wavelength_m": 0.1}, ("terrain.wavelength_m", "0.1", "on this grid")),
    ({"kind": "fractal", "amplitude_m": 0.1}, ("terrain.wavelength_m", "missing")),
    ({"kind": "fractal", "amplitude_m": 0.1, "wavelength_m": 4.0, "roughness_beta": 0.5},
     ("terrain.roughness_beta", "0.5", "(1, 6]")),
    ({"kind": "flat", "amplitude_m": 0.1}, ("terrain.amplitude_m", 'not used by kind = "flat"')),
    ({"kind": "flat", "half_size_m": 0.0}, ("terrain.half_size_m", "0.0", "(0, 1e4] m")),
    ({"kind": "flat", "half_size_m": [5.0, -1.0]}, ("terrain.half_size_m[1]", "-1.0", "(0, 1e4] m")),
    ({"kind": "flat", "resolution": 1}, ("terrain.resolution", "1", "[2, 4096]")),
    ({"kind": "flat", "material": "mud"}, ("terrain.material", '"mud"', "dry-sand")),
    ({"kind": "flat", "features": [{"kind": "bump", "height_m": 0.1, "center_xy_m": [0, 0], "radius_m": -1.0}]},
     ("terrain.features[0].radius_m", "-1.0", "(0, 1e4] m")),
    ({"kind": "flat", "features": [{"kind": "slope", "angle_rad": 0.1}]},
     ("terrain.features[0].start_x_m", "missing")),
    ({"kind": "flat", "features": [{"kind": "slope", "angle_rad": 2.0, "start_x_m": 0.0}]},
     ("terrain.features[0].angle_rad", "2.0", "(-π/2, π/2) rad")),
    ({"kind": "flat", "features": [{"kind": "slope", "angle_rad": 0.1, "start_x_m": 1.0, "end_x_m": 0.5}]},
     ("terrain.features[0].end_x_m", "0.5", "start_x_m = 1.0")),
    ({"kind": "flat", "features": [{"kind": "slope", "angle_rad": 0.1, "start_x_m": 0.0, "radius_m": 2.0}]},
     ("terrain.features[0].radius_m", 'not used by kind = "slope"')),
    ({"kind": "flat", "features": [{"kind": "ramp"}]}, ("terrain.features[0].kind", '"ramp"', "slope, step")),
    ({"kind": "flat", "features": [{"height_m": 1.0}]}, ("terrain.features[0].kind", "missing")),
    ({"kind": "flat", "regions": [{"shape": "disc", "material": "grass", "center_xy_m": [0, 0]}]},
     ("terrain.regions[0].radius_m", "missing")),
    ({"kind": "flat", "regions": [{"shape": "rectangle", "material": "grass", "min_xy_m": [0, 0],
                                   "max_xy_m": [1, -1]}]}, ("terrain.regions[0].max_xy_m", "[1.0, -1.0]")),
    ({"kind": "flat", "regions": [{"shape": "half_plane", "point_xy_m": [0, 0]}]},
     ("terrain.regions[0].material", "missing")),
    ({"kind": "flat", "regions": [{"shape": "disc", "material": "grass", "center_xy_m": [0, 0], "radius_m": 0.0}]},
     ("terrain.regions[0].radius_m", "0.0", "(0, 1e4] m")),
])
def test_terrain_errors_name_key_value_and_rule(table: dict[str, Any], fragments: tuple[str, ...]) -> None:
    with pytest.raises(ScenarioError) as error:
        load_scenario_data(_with_terrain(table), "t.toml")
    line = str(error.value)
    assert line.startswith("t.toml: ") and "\n" not in line
    for fragment in fragments:
        assert fragment in line, line


@pytest.mark.parametrize(("table", "key", "value", "fragment"), [
    ("sensors", "position_noise_m", -1.0, "[0, 100] m"),
    ("sensors", "track_speed_source", "gps", "measured, none"),
    ("controllers.adrc", "alpha_max", 0.05, "alpha_min = 0.1"),  # a bound naming another parameter
    ("controllers.adrc", "ekf_q_beta_std", -1.0, "[0, inf)"),
    ("controllers.adrc", "max_speed_mps", math.nan, "(0, inf] m/s"),
])
def test_declared_ranges_reach_the_file(table: str, key: str, value: Any, fragment: str) -> None:
    data = copy.deepcopy(MUJOCO)
    node = data
    for part in table.split("."):
        node = node.setdefault(part, {})
    node[key] = value
    with pytest.raises(ScenarioError) as error:
        load_scenario_data(data, "t.toml")
    assert f"{table}.{key}" in str(error.value) and fragment in str(error.value), str(error.value)


def test_infinite_limits_are_accepted_where_declared() -> None:
    data = copy.deepcopy(MUJOCO)
    data["controllers"]["adrc"]["max_speed_mps"] = math.inf
    scenario = load_scenario_data(data, "t.toml")
    assert scenario.controllers[0].build(2.0).params.max_speed_mps == math.inf


def test_registry_materials_satisfy_the_declared_ranges() -> None:
    for material in MATERIALS.values():
        check_parameters(material)
        MaterialChanges.model_validate({k: getattr(material, k) for k in MaterialChanges.model_fields})


def test_material_changes_are_generated_from_the_material_fields() -> None:
    """The [materials.<name>] keys are the Material fields with a declared range, carrying that range."""
    ranged = [f.name for f in dataclasses.fields(Material) if interval_of(Material, f.name) is not None]
    assert list(MaterialChanges.model_fields) == ranged == ["friction", "motion_resistance", "janosi_k_m",
                                                            "internal_friction_rad", "cohesion_pa"]
    for name in ranged:
        within = [m for m in MaterialChanges.model_fields[name].annotation.__args__[0].__metadata__
                  if isinstance(m, Within)]
        assert [w.interval for w in within] == [interval_of(Material, name)]
    with pytest.raises(ScenarioError, match=r"materials\.dry-sand\.friction: 3\.5 — must be in \[0, 3\]"):
        load_scenario_data({**copy.deepcopy(MUJOCO), "materials": {"dry-sand": {"friction": 3.5}}}, "t.toml")


def test_presets_satisfy_the_declared_parameter_ranges() -> None:
    for name in controllers.CONTROLLER_NAMES:
        for preset in controllers.PRESETS:
            builtin = controllers.BUILTINS[name]
            table = {"preset": preset, **controllers.presets.preset_values(builtin.params, builtin.presets, preset)}
            schema.Controllers.model_validate({name: table})


def test_controller_tables_are_generated_from_the_parameter_dataclasses() -> None:
    """A parameter's range is declared once, on its dataclass field's type; the schema's field is that type."""
    morin = schema.Controllers.model_fields["morin"].annotation.__args__[0]
    for key, f in controllers.parameter_fields("morin"):
        assert key in morin.model_fields
        interval = interval_of(controllers.MorinParams, f.name)
        if interval is not None:
            assert any(isinstance(m, Within) and m.interval is interval
                       for m in morin.model_fields[key].annotation.__args__[0].__metadata__)
    assert interval_of(controllers.MorinParams, "k2").text == "(0, inf) 1/m²"
    assert choices_of(controllers.MorinParams, "reference") == ("closest", "vehicle")


def _variants(union: Any) -> list[type]:
    """The models of a discriminated union of the schema."""
    from typing import get_args

    return [get_args(member)[0] for member in get_args(get_args(union)[0])]


@pytest.mark.parametrize(("base", "union", "method"), [
    (path_shapes.PathShape, path_shapes.Path, "course"), (T.TerrainFeature, T.Feature, "apply"),
    (T.RegionShape, T.Region, "mask"), (T.TerrainKind, T.TerrainTable, "surface")])
def test_one_class_per_path_shape_feature_region_shape_and_terrain_kind(base: type, union: Any, method: str) -> None:
    """Every subclass is in its union (defining the class is all it takes), and builds its object itself; the
    scenario file takes exactly that union."""
    subclasses = base.__subclasses__()
    assert _variants(union) == subclasses and len(subclasses) >= 2
    for cls in subclasses:
        assert getattr(cls, method) is not getattr(base, method), cls
    from typing import get_args

    in_file = {path_shapes.PathShape: [get_args(m)[0] for m in get_args(schema.ScenarioFile.model_fields["path"]
                                                                       .annotation)],
               T.TerrainKind: _variants(schema.ScenarioFile.model_fields["terrain"].annotation.__args__[0]),
               T.TerrainFeature: _variants(T.TerrainKind.model_fields["features"].annotation.__args__[0]),
               T.RegionShape: _variants(T.TerrainKind.model_fields["regions"].annotation.__args__[0])}
    assert in_file[base] == subclasses


def test_each_feature_adds_its_closed_form_profile() -> None:
    """Each feature's keys reach its profile: a key passed to the wrong place (height for depth) fails."""
    base = T.flat(10.0, 201)  # 0.1 m cells
    ramp = T.Slope(angle_rad=0.2, start_x_m=1.0, end_x_m=3.0).apply(base)
    assert ramp.height_at(2.0, 0.0) == pytest.approx(math.tan(0.2)) and ramp.height_at(5.0, 0.0) == pytest.approx(
        2.0 * math.tan(0.2)) and ramp.height_at(0.0, 0.0) == 0.0
    dip = T.Trench(depth_m=0.25, x_m=-3.0, width_m=1.0).apply(base)
    assert dip.height_at(-3.0, 0.0) == pytest.approx(-0.25) and dip.height_at(-2.4, 0.0) == 0.0
    pad = T.Pad(center_xy_m=(0.0, 0.0), radius_m=2.0, blend_m=0.0, height_m=0.4).apply(ramp)
    assert pad.height_at(1.5, 0.0) == pytest.approx(0.4) and pad.height_at(2.5, 0.0) == pytest.approx(
        1.5 * math.tan(0.2))


def test_each_path_shape_builds_its_course() -> None:
    """Lengths in closed form, so a key passed to the wrong argument (radius for turns, a dropped segment) fails."""
    pose = (1.0, 2.0, 0.5)
    straight = path_shapes.StraightPath(length_m=12.0, start=pose).course()
    assert straight.length_m == pytest.approx(12.0) and straight.pose_at(0.0) == pytest.approx(pose)
    half_circle = path_shapes.CirclePath(radius_m=3.0, turns=0.5, left=False).course()
    assert half_circle.length_m == pytest.approx(3.0 * math.pi, rel=1e-3)
    right_half = half_circle.pose_at(3.0 * math.pi * (1 - 1e-6))
    assert right_half[:2] == pytest.approx((0.0, -6.0), abs=1e-3)
    segments = path_shapes.SegmentsPath(segments=({"length_m": 10.0}, {"radius_m": 2.0, "angle_rad": math.pi / 2}))
    assert segments.course().length_m == pytest.approx(10.0 + math.pi, rel=1e-3)
    inline = path_shapes.WaypointsPath(points=((0.0, 0.0), (3.0, 4.0), (3.0, 10.0)), smooth=False)
    assert inline.course().length_m == pytest.approx(11.0, rel=1e-3)
    from_file = path_shapes.WaypointsPath(file="pts.csv", smooth=False)
    assert from_file.course(((0.0, 0.0), (0.0, 7.0))).length_m == pytest.approx(7.0, rel=1e-3)
    from tracksim.studies import reproduce

    sine = path_shapes.Figure3Path(variant="sine").course()
    assert sine.length_m == pytest.approx(reproduce.FIGURE3_PATHS["sine"]().length_m)
    assert path_shapes.CurvedPath().course().pose_at(0.0)[0] == pytest.approx(-40.0)
