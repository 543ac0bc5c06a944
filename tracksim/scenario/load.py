"""Scenario files → validated :class:`.build.Scenario`: TOML and waypoint CSV reading, dotted-key overrides, and the
one conversion of validation errors into the line users see, ``file: key.path: value — reason``.

What a file may contain is declared in :mod:`.schema`; this module only reads, validates against it and resolves
what lies outside the file (the waypoint CSV, a vehicle parameter file, the material registry).
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path as FsPath
from typing import Any

from pydantic import BaseModel, ValidationError

from tracksim.core.path_shapes import WaypointsPath, check_waypoints
from tracksim.scenario import schema
from tracksim.scenario.build import ControllerSpec, Scenario

__all__ = ["ScenarioError", "apply_overrides", "check_option", "format_value", "load_scenario", "load_scenario_data",
           "read_scenario_header", "read_toml", "validate_data", "validation_error", "with_controllers",
           "with_overrides"]

_MISSING: Any = object()
VEHICLES = ("themis",)


def format_value(value: Any, limit: int = 60) -> str:
    """A value as it would be written in TOML, on one line, truncated to ``limit`` characters."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    elif isinstance(value, float):
        text = repr(value)
    elif isinstance(value, Mapping):
        text = "{" + ", ".join(f"{k} = {format_value(v, limit)}" for k, v in value.items()) + "}"
    elif isinstance(value, list | tuple):
        text = "[" + ", ".join(format_value(v, limit) for v in value) + "]"
    else:
        text = str(value)
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 1] + "…"


class ScenarioError(ValueError):
    """A scenario file is missing or invalid. ``str()`` is one line: ``file: key: value — message``.

    Attributes:
        file: The scenario file as given by the user (or the source of an override).
        key: Dotted key (``controllers.morin.k2``, ``path.start[2]``), or "" for the file as a whole.
        value: The offending value, or the module's ``_MISSING`` sentinel if there is none.
        message: What is wrong and what is allowed.
    """

    def __init__(self, file: str | FsPath, key: str, value: Any = _MISSING, message: str = "") -> None:
        self.file = str(file)
        # A TOML key may hold any character: escape the unprintable ones so the message stays one line.
        self.key = "".join(c if c.isprintable() else repr(c)[1:-1] for c in key)
        self.value = value
        self.message = " ".join(str(message).split())
        super().__init__(str(self))

    def __str__(self) -> str:
        head = ": ".join([self.file, self.key] if self.key else [self.file])
        if self.value is not _MISSING:
            return f"{head}: {format_value(self.value)} — {self.message}"
        return f"{head}: {self.message}"


# ---------------------------------------------------------------------------------------------------------------
# pydantic errors → one line
# ---------------------------------------------------------------------------------------------------------------


def _quoted(text: str) -> str:
    """``"'a', 'b'"`` or ``"'a' or 'b'"`` → ``"a, b"``."""
    return ", ".join(re.findall(r"'([^']*)'", text)) or text


_MESSAGES = {
    "missing": lambda ctx: "required key is missing",
    "union_tag_not_found": lambda ctx: "required key is missing",
    "union_tag_invalid": lambda ctx: f"must be one of {_quoted(ctx['expected_tags'])}",
    "literal_error": lambda ctx: f"must be one of {_quoted(ctx['expected'])}",
    "float_type": lambda ctx: "not a number",
    "int_type": lambda ctx: "not an integer",
    "bool_type": lambda ctx: "must be true or false",
    "string_type": lambda ctx: "must be a string",
    "finite_number": lambda ctx: "must be finite",
    "tuple_type": lambda ctx: "must be an array",
    "too_short": lambda ctx: f"must have at least {ctx['min_length']} item(s), not {ctx['actual_length']}",
    "too_long": lambda ctx: f"must have at most {ctx['max_length']} item(s), not {ctx['actual_length']}",
    "model_type": lambda ctx: "must be a table",
    "model_attributes_type": lambda ctx: "must be a table",
    "dict_type": lambda ctx: "must be a table",
    "string_pattern_mismatch": lambda ctx: f"must match {ctx['pattern']}",
    "string_too_short": lambda ctx: "must not be empty",
}


def _error_key(data: Any, loc: tuple[Any, ...]) -> tuple[list[Any], Any]:
    """The file's key path of an error location (union tags and branch names dropped) and the node there."""
    parts: list[Any] = []
    node = data
    for item in loc:
        if isinstance(node, dict) and isinstance(item, str) and item in node:
            node = node[item]
        elif isinstance(node, list) and isinstance(item, int) and 0 <= item < len(node):
            node = node[item]
        else:
            continue
        parts.append(item)
    return parts, node


def _dotted(parts: list[Any]) -> str:
    text = ""
    for part in parts:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def validation_error(file: str | FsPath, data: Any, error: ValidationError, prefix: str = "") -> ScenarioError:
    """The first error of ``error`` (``data`` of ``file`` validated against any table, a scenario's or a sweep's) as
    a :class:`ScenarioError` (``prefix``: the dotted key ``data`` sits at)."""
    first = error.errors(include_url=False)[0]
    kind, ctx = first["type"], first.get("ctx") or {}
    parts, node = _error_key(data, tuple(first["loc"]))
    value = first.get("input", _MISSING)
    message = None
    if kind == "missing" and isinstance(first["loc"][-1], int):  # a fixed-length array that is too short
        value, message = node, f"too few items (item {first['loc'][-1]} is missing)"
    elif kind == "missing":
        parts.append(first["loc"][-1])
        value = _MISSING
    elif kind == "union_tag_not_found":
        parts.append(_quoted(ctx["discriminator"]))
        value = _MISSING
    elif kind == "union_tag_invalid":
        parts.append(_quoted(ctx["discriminator"]))
        value = ctx["tag"]
    elif kind == "rule":
        if ctx["key"]:
            parts.append(ctx["key"])
        value = ctx.get("value", _MISSING)
    if message is None:
        message = ctx["message"] if kind == "rule" else _MESSAGES.get(kind, lambda c: first["msg"])(ctx)
    key = _dotted(parts)
    if prefix:
        key = f"{prefix}.{key}" if key and not key.startswith("[") else prefix + key
    return ScenarioError(file, key, value, message)


def validate_data(data: Any, file: str | FsPath) -> schema.ScenarioFile:
    """``data`` (a parsed scenario file) validated against :class:`.schema.ScenarioFile`.

    Raises:
        ScenarioError: the first problem, one line naming ``file``, the key and the value.
    """
    try:
        return schema.ScenarioFile.model_validate(data)
    except ValidationError as error:
        raise validation_error(file, data, error) from None


def check_option(model: type[BaseModel], key: str, value: Any) -> str | None:
    """What is wrong with ``value`` for field ``key`` of a schema model (for command-line options), or None."""
    from pydantic import TypeAdapter

    field = model.model_fields[key]
    annotation: Any = field.annotation if not field.metadata else _annotated(field)
    adapter = TypeAdapter(annotation)
    try:
        adapter.validate_python(value)
    except ValidationError as error:
        return validation_error("", value, error).message
    return None


def _annotated(field: Any) -> Any:
    from typing import Annotated

    return Annotated[(field.annotation, *field.metadata)]


# ---------------------------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------------------------


def read_toml(file: str, what: str = "scenario") -> dict[str, Any]:
    """The parsed TOML of ``file`` (a ``what`` file: "scenario", "sweep"); a missing, unreadable or invalid file is
    a one-line :class:`ScenarioError`."""
    fs_path = FsPath(file)
    if not fs_path.is_file():
        raise ScenarioError(file, "", message=f"{what} file not found" if not fs_path.exists() else "not a file")
    try:
        with fs_path.open("rb") as handle:
            return tomllib.load(handle)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(file, "", message=f"invalid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(file, "", message=f"cannot read: {exc}") from None


def read_scenario_header(path: str | FsPath) -> dict[str, Any]:
    """Parse a scenario file just enough for ``tracksim list``: name, description, plant kind, runs.

    Raises:
        ScenarioError: if the file is missing or is not valid TOML.
    """
    data = read_toml(str(path))
    plant = data["plant"] if isinstance(data.get("plant"), dict) else {}
    return {"name": data.get("name", FsPath(path).stem), "description": data.get("description", ""),
            "plant": plant.get("kind", "?"), "runs": data.get("runs", 1),
            "controllers": list(data["controllers"]) if isinstance(data.get("controllers"), dict) else []}


def _read_waypoint_csv(file: str, name: str, base_dir: FsPath) -> tuple[tuple[float, float], ...]:
    """Waypoints (x_m, y_m) from a CSV: an optional header row, then two numeric columns (more are ignored)."""
    csv_path = FsPath(name) if FsPath(name).is_absolute() else base_dir / name

    def fail(message: str) -> ScenarioError:
        return ScenarioError(file, "path.file", name, message)

    if not csv_path.is_file():
        raise fail(f"{'waypoint path is not a file' if csv_path.exists() else 'waypoint file not found'} ({csv_path})")
    points: list[tuple[float, float]] = []
    try:
        with csv_path.open(newline="", encoding="utf-8") as handle:
            for line_no, row in enumerate(csv.reader(handle), start=1):
                cells = [c.strip() for c in row]
                if not any(cells) or cells[0].startswith("#"):
                    continue
                try:
                    x, y = float(cells[0]), float(cells[1])
                except (ValueError, IndexError):
                    if not points and line_no == 1:
                        continue  # header row
                    raise fail(f"line {line_no} of {csv_path}: expected two numbers x_m, y_m, "
                               f"got {','.join(cells)!r}") from None
                if not (math.isfinite(x) and math.isfinite(y)):
                    raise fail(f"line {line_no} of {csv_path}: non-finite waypoint")
                points.append((x, y))
    except (OSError, UnicodeDecodeError) as exc:
        raise fail(f"cannot read {csv_path}: {exc}") from None
    problem = check_waypoints(points) if points else "a path needs at least two distinct points (got 0)"
    if problem:
        raise fail(problem)
    return tuple(points)


def _load_vehicle(file: str, name: str, base_dir: FsPath) -> Any:
    from tracksim.physics import vehicle as vehicle_module

    if name in VEHICLES:
        return vehicle_module.THEMIS
    params_file = FsPath(name) if FsPath(name).is_absolute() else base_dir / name
    if not params_file.is_file():
        raise ScenarioError(file, "plant.vehicle", name, f"must be {', '.join(VEHICLES)} or a vehicle parameter "
                                                         f"file (not found: {params_file})")
    return load_vehicle_file(params_file)


def load_vehicle_file(path: str | FsPath) -> Any:
    """The ``tracksim.physics.vehicle.VehicleParams`` of a vehicle parameter file
    (``tracksim.physics.vehicle_file``).

    Raises:
        ScenarioError: one line naming the vehicle file, the key and the value (unknown key, missing key, wrong
            type, out of range, a broken rule between keys, unreadable or invalid TOML).
    """
    from tracksim.physics.vehicle_file import VehicleFile

    data = read_toml(str(path), "vehicle")
    try:
        spec = VehicleFile.model_validate(data)
    except ValidationError as error:
        raise validation_error(path, data, error) from None
    from tracksim.physics.vehicle import params_from_file

    try:
        return params_from_file(spec, FsPath(path).stem, path)
    except ValueError as exc:  # a rule of the runtime class the file's schema does not state
        raise ScenarioError(path, "", message=str(exc)) from None


def _check_reachable_speeds(file: str, specs: Sequence[ControllerSpec], vehicle: Any) -> None:
    """A built-in controller whose reference speed (or HBZ's belt speed V_m) exceeds the drive's top belt speed is
    refused: the vehicle could never drive it."""
    import tracksim_controllers as controllers

    limit = float(vehicle.drive.max_speed_mps)
    source = vehicle.source_file or vehicle.name
    for spec in specs:
        if spec.class_ref is not None:
            continue
        assert spec.preset is not None   # a built-in controller has a preset
        params = controllers.make_params(spec.name, spec.preset, dict(spec.overrides))
        for key in ("reference_speed_mps", "max_track_speed_mps"):
            value = next((getattr(p, key) for p in _dataclasses_in(params) if hasattr(p, key)), None)
            if value is not None and value > limit:
                raise ScenarioError(file, f"controllers.{spec.name}.{key}", value,
                                    f"above the vehicle's top belt speed drive.max_track_speed_mps = {limit:g} m/s "
                                    f"({source})")


def _dataclasses_in(obj: Any) -> list[Any]:
    """``obj`` (a parameter dataclass) and the parameter dataclasses nested in it (an EKF's tuning)."""
    found = [obj]
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            found.extend(_dataclasses_in(value))
    return found


def data_files(scenario: Scenario) -> dict[str, FsPath]:
    """The files a scenario's results depend on besides itself, by the dotted key that names them: the waypoint
    CSV (``path.file``) and the vehicle parameter file (``plant.vehicle``; for a built-in vehicle its shipped file),
    resolved as the loader resolves them."""
    base_dir = scenario.file.parent
    files: dict[str, FsPath] = {}
    path_file = getattr(scenario.spec.path, "file", None)
    if path_file is not None:
        files["path.file"] = FsPath(path_file) if FsPath(path_file).is_absolute() else base_dir / path_file
    vehicle = getattr(scenario.spec.plant, "vehicle", None)
    if vehicle is not None:
        if vehicle in VEHICLES:
            from tracksim.physics.vehicle import DEFAULT_PARAMS_FILE

            files["plant.vehicle"] = FsPath(DEFAULT_PARAMS_FILE)
        else:
            files["plant.vehicle"] = FsPath(vehicle) if FsPath(vehicle).is_absolute() else base_dir / vehicle
    return files


def _materials(spec: schema.ScenarioFile) -> dict[str, Any]:
    """``tracksim.physics.materials.MATERIALS`` with the scenario's ``[materials.<name>]`` changes."""
    from tracksim.physics.materials import MATERIALS

    registry = dict(MATERIALS)
    changes: dict[str, dict[str, Any]] = (spec.materials.model_dump(by_alias=True, exclude_none=True)
                                          if spec.materials else {})
    for name, values in changes.items():
        registry[name] = MATERIALS[name].replace(**{k: v for k, v in values.items() if v is not None})
    return registry


def load_scenario_data(data: dict[str, Any], file: str | FsPath) -> Scenario:
    """A :class:`.build.Scenario` from parsed TOML ``data`` of ``file`` (files it names resolved next to it)."""
    file = str(file)
    spec = validate_data(data, file)
    base_dir = FsPath(file).parent
    waypoints, site = _waypoints_and_site(file, spec, base_dir)
    plant = spec.plant
    mujoco = plant.kind == "mujoco"
    if plant.kind == "mujoco":
        vehicle_params = _load_vehicle(file, plant.vehicle, base_dir)
        gauge_m = float(vehicle_params.gauge_m)
    else:
        vehicle_params, gauge_m = None, plant.gauge_m
    controller_specs = tuple(_controller_spec(file, name, spec.controllers, gauge_m) for name in data["controllers"])
    if vehicle_params is not None:
        _check_reachable_speeds(file, controller_specs, vehicle_params)
    scenario = Scenario(file=FsPath(file), spec=spec, data=copy.deepcopy(data), controllers=controller_specs,
                        waypoints=waypoints, vehicle_params=vehicle_params,
                        materials=_materials(spec) if mujoco else None, site=site)
    if mujoco:
        _check_start_on_terrain(file, scenario)
    return scenario


def _waypoints_and_site(file: str, spec: schema.ScenarioFile, base_dir: FsPath) -> tuple[Any, Any]:
    """The waypoints of a waypoints path in the site frame (None for other shapes) and the site
    (:func:`.site.resolve_site`; None for a site without georeference and without a DEM)."""
    from tracksim.core.geo import GeoInputError
    from tracksim.scenario import routes
    from tracksim.scenario.site import resolve_site

    route = None
    if isinstance(spec.path, WaypointsPath) and spec.path.file is not None:
        name = spec.path.file
        route_file = FsPath(name) if FsPath(name).is_absolute() else base_dir / name
        if route_file.suffix.lower() == ".csv" and spec.path.crs is None and _plain_csv(route_file):
            route = routes.Route(_read_waypoint_csv(file, name, base_dir), None)
        else:
            try:
                route = routes.read_route(route_file, spec.path.crs)
            except GeoInputError as error:
                raise ScenarioError(file, f"path.{error.key}", _MISSING if error.value is None else error.value,
                                    error.message) from None
    needs_site = route is not None or spec.site is not None or (spec.terrain is not None and spec.terrain.kind == "dem")
    if not needs_site:
        return (spec.path.points if isinstance(spec.path, WaypointsPath) else None), None
    try:
        site, waypoints = resolve_site(spec, base_dir, route)
    except GeoInputError as error:
        raise ScenarioError(file, error.key, _MISSING if error.value is None else error.value, error.message) from None
    except ValueError as error:  # pyproj: an unknown CRS
        raise ScenarioError(file, "path.crs" if spec.path.shape == "waypoints" else "site", None, str(error)) from None
    if waypoints is None and isinstance(spec.path, WaypointsPath):
        waypoints = spec.path.points
    return waypoints, site


def _plain_csv(path: FsPath) -> bool:
    """Whether a waypoint CSV is the plain x_m, y_m layout (no header, or a header naming x_m and y_m only)."""
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            for row in csv.reader(handle):
                cells = [c.strip().lower() for c in row]
                if not any(cells) or cells[0].startswith("#"):
                    continue
                try:
                    float(cells[0])
                    float(cells[1])
                    return True
                except (ValueError, IndexError):
                    return cells[:2] == ["x_m", "y_m"]
    except (OSError, UnicodeDecodeError):
        return True  # the plain reader reports the problem
    return True


def _check_start_on_terrain(file: str, scenario: Scenario) -> None:
    """A start pose off the terrain is a load-time error (the plant would refuse it when the run starts)."""
    terrain = scenario.spec.terrain
    if scenario.spec.initial.pose is not None:
        x, y = scenario.spec.initial.pose[:2]
        key, value = "initial.pose", list(scenario.spec.initial.pose)
    else:
        x, y, _ = scenario.build_course().pose_at(0.0)
        key, value = "path", None
    if scenario.site is not None and scenario.site.grid is not None:
        half_x, half_y = scenario.site.grid[:2]
    elif terrain is not None and terrain.kind != "dem":
        half_x, half_y = (terrain.half_size_m if isinstance(terrain.half_size_m, tuple)
                          else (terrain.half_size_m, terrain.half_size_m))
    else:
        return
    if abs(x) > half_x or abs(y) > half_y:
        raise ScenarioError(file, key, _MISSING if value is None else value,
                            f"the start ({x:.2f}, {y:.2f}) m is off the terrain (±{half_x:g} × ±{half_y:g} m)")


def _controller_spec(file: str, name: str, tables: Any, gauge_m: float) -> ControllerSpec:
    """The :class:`.build.ControllerSpec` of table ``controllers.<name>``; a plug-in is imported, checked and built
    once here (:func:`.plugins.trial_construct`), so that its problems are found before anything runs."""
    from tracksim.scenario import plugins

    builtins = type(tables).model_fields
    if name in builtins:
        table = getattr(tables, name)
        if table is None:  # only reachable from Python data: TOML has no null
            raise ScenarioError(file, f"controllers.{name}", None, "must be a table")
        return ControllerSpec(name=name, preset=table.preset, overrides=table.overrides())
    table = tables.model_extra[name]
    ref = table.class_ref
    if ref is None:
        installed = plugins.installed_controllers()
        if name not in installed:
            choices = ", ".join(installed) or "none is installed"
            raise ScenarioError(file, f"controllers.{name}", table.model_dump(by_alias=True, exclude_none=True),
                                f"not a built-in controller ({', '.join(builtins)}) nor an installed one "
                                f"({choices}); a controller of your own needs class = \"module:Class\"")
        ref = installed[name]
    search_path = plugins.search_path()
    try:
        plugins.trial_construct(ref, table.kwargs(), gauge_m, search_path)
    except plugins.PluginError as error:
        key = f"controllers.{name}.{error.key}" if error.key else f"controllers.{name}"
        raise ScenarioError(file, key, error.value, error.message) from None
    return ControllerSpec(name=name, overrides=table.kwargs(), class_ref=ref, search_path=search_path)


def load_scenario(path: str | FsPath) -> Scenario:
    """Load and validate a scenario file.

    Args:
        path: The TOML file. A waypoint CSV or vehicle file named in it is resolved relative to its directory.

    Raises:
        ScenarioError: on any problem (missing file, bad TOML, unknown key, wrong type, out-of-range value, unknown
            controller, preset or material, missing or degenerate waypoint file), as one line.
    """
    return load_scenario_data(read_toml(str(path)), path)


# ---------------------------------------------------------------------------------------------------------------
# Overrides by dotted key
# ---------------------------------------------------------------------------------------------------------------


def apply_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any], source: str) -> dict[str, Any]:
    """A deep copy of TOML-level scenario ``data`` with each dotted key of ``overrides`` set (not validated).

    ``"terrain.amplitude_m"`` sets key ``amplitude_m`` of table ``terrain``; missing tables are created
    (``"controllers.hbz.k2"`` on a scenario without hbz adds an hbz table, which then needs a preset);
    ``"path.start[2]"`` sets an element of an array; the value None removes a key (its default applies:
    ``{"terrain.roughness": None}`` switches the roughness off). Keys are split at dots, so a material name
    containing a dot cannot be addressed (none does).

    Raises:
        ScenarioError: naming ``source`` when a key walks into a value that is not a table or array.
    """
    result = copy.deepcopy(dict(data))
    for dotted, value in overrides.items():
        steps = _split_key(dotted, source)
        node: Any = result
        for i, step in enumerate(steps[:-1]):
            nxt = steps[i + 1]
            if isinstance(step, int):
                if not isinstance(node, list) or not -len(node) <= step < len(node):
                    raise ScenarioError(source, dotted, value, f"{_dotted(steps[:i])} has no element {step}")
                node = node[step]
                continue
            if not isinstance(node, dict):
                raise ScenarioError(source, dotted, value, f"{_dotted(steps[:i]) or 'the file'} is not a table")
            node = node.setdefault(step, [] if isinstance(nxt, int) else {})
        last = steps[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or not -len(node) <= last < len(node):
                raise ScenarioError(source, dotted, value, f"{_dotted(steps[:-1])} has no element {last}")
        elif not isinstance(node, dict):
            raise ScenarioError(source, dotted, value, f"{_dotted(steps[:-1])} is not a table")
        if value is None:
            if isinstance(last, int):
                raise ScenarioError(source, dotted, value, "an array element cannot be removed")
            node.pop(last, None)
            continue
        node[last] = copy.deepcopy(value)
    return result


def _split_key(dotted: str, source: str) -> list[Any]:
    steps: list[Any] = []
    for part in dotted.split("."):
        match = re.fullmatch(r"([^\[\]]+)((?:\[-?\d+\])*)", part)
        if match is None:
            raise ScenarioError(source, dotted, message="not a dotted key (e.g. terrain.amplitude_m, path.start[2])")
        steps.append(match.group(1))
        steps.extend(int(i) for i in re.findall(r"\[(-?\d+)\]", match.group(2)))
    return steps


def with_overrides(scenario: Scenario, overrides: Mapping[str, Any], source: str | FsPath | None = None) -> Scenario:
    """A new, validated scenario: ``scenario`` with dotted keys set, as if the file had said so.

    Example: ``with_overrides(s, {"terrain.amplitude_m": 0.1, "materials.dry-sand.friction": 0.5,
    "controllers.hbz.k2": 2.0}, source="sweep point 3")``. Values are TOML-level (numbers, strings, booleans,
    lists, tables); every key and value is validated by the schema like the file itself, and the waypoint CSV or
    vehicle file is resolved relative to the original file. ``scenario`` is unchanged (overrides compose: an
    overridden scenario's ``data`` holds its overrides). ``source`` (default: the scenario's file) names errors.
    On TOML-level data, before building anything: :func:`apply_overrides` then :func:`load_scenario_data`.

    Raises:
        ScenarioError: one line ``source: key: value — reason`` for an unknown key, a wrong type, an out-of-range
            value or a broken rule; the key is the dotted key as the file would have it.
    """
    source = str(scenario.file if source is None else source)
    data = apply_overrides(scenario.data, overrides, source)
    try:
        return load_scenario_data(data, scenario.file)
    except ScenarioError as error:
        if error.file != str(scenario.file):
            raise
        raise ScenarioError(source, error.key, error.value, error.message) from None


def with_controllers(scenario: Scenario, names: Sequence[str], source: str | FsPath) -> tuple[Scenario, list[str]]:
    """The scenario with the controllers ``names`` asks for added, and the names of its tables to run.

    Each name is a table of the scenario (``morin``, ``pp``), a ``"module:Class"`` (the table whose ``class`` it is,
    else a new table named after the class, ``PurePursuit``, with no keyword arguments) or the name of an installed
    plug-in (``tracksim.controllers`` entry points; a new table of that name if the scenario has none). New tables
    are validated like the file's (:func:`with_overrides`; errors name ``source``).

    Raises:
        ScenarioError: a name that is none of these, or a ``module:Class`` whose class name is already a table's.
    """
    from tracksim.scenario import plugins

    configured = list(scenario.controller_names)
    selected: list[str] = []
    added: dict[str, dict[str, Any]] = {}
    for name in names:
        if ":" in name:
            table = next((c.name for c in scenario.controllers if c.class_ref == name), None)
            if table is None:
                table = name.rpartition(":")[2].rpartition(".")[2]
                if added.get(table) != {"class": name}:
                    if table in configured:
                        raise ScenarioError(source, "controllers", name, f"would be added as table {table!r}, "
                                                                         f"which the scenario already has")
                    added[table] = {"class": name}
        elif name in configured:
            table = name
        elif name in plugins.installed_controllers():
            table, added[name] = name, {}
        else:
            installed = ", ".join(plugins.installed_controllers()) or "none"
            raise ScenarioError(source, "controllers", name, f"not configured in this scenario (it has "
                                                             f"{', '.join(configured)}), not an installed plug-in "
                                                             f"({installed}) and not a \"module:Class\"")
        if table not in configured:
            configured.append(table)
        if table not in selected:
            selected.append(table)
    if added:
        scenario = with_overrides(scenario, {f"controllers.{table}": value for table, value in added.items()}, source)
    return scenario, selected
