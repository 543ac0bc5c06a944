"""Scenario files: one TOML file fully describes an experiment, loaded strictly into frozen dataclasses.

A scenario names the plant (the ICR kinematic model of paper §2.1, eq. 1–2, with its ICRs as in Table 2, or the
MuJoCo tracked vehicle on a terrain), the reference path, the initial pose, the controllers (each a preset plus
overrides), the navigation sensors, the number of runs k and the root seed, the stop condition and the window of
the path over which the metrics of paper eq. 72 are computed (Table 5 uses x ≥ −20 m).

Layout (every key is optional unless marked; units are in the key names)::

    name = "sand-curved"                # required
    description = "..."
    runs = 3                            # k, ≥ 1
    seed = 0                            # root of np.random.SeedSequence, ≥ 0

    [plant]
    kind = "kinematic"                  # required: "kinematic" | "mujoco"
    y_left_m = 1.0                      # kinematic: track ICRs (paper eq. 1) and gauge
    y_right_m = -1.0
    x_c_m = 0.0
    gauge_m = 2.0
    # mujoco: vehicle = "themis" (or a parameter file), timestep_s, layer_period_s, friction_override,
    #         motion_resistance_override

    [terrain]                           # mujoco only: tracksim.physics.terrain.TerrainSpec.from_dict (heights, material
    kind = "fractal"                    # map: material = base, [[terrain.regions]] painted in order, and
    amplitude_m = 0.1                   # [[terrain.features]])
    [materials.dry-sand]                # mujoco only: change properties of a material of tracksim.physics.materials
    motion_resistance = 0.1

    [path]
    shape = "straight"                  # required: straight | circle | segments | figure3 | curved | waypoints
    length_m = 30.0                     # straight; circle: radius_m, turns, left; both: start = [x_m, y_m, yaw_rad]
    # segments: segments = [{length_m = 10.0}, {radius_m = 8.0, angle_rad = 1.5708}, ...], start
    # waypoints: file = "course.csv" (relative to this file; columns x_m, y_m) or points = [[x, y], ...];
    #            smooth = true, spacing_m = 0.05

    [initial]
    offset_m = 2.0                      # lateral offset from the path start, > 0 = left; or pose = [x, y, yaw]
    heading_offset_rad = 0.0
    jitter_position_m = 0.0             # per-run random start perturbation (std dev)
    jitter_yaw_rad = 0.0

    [controllers.morin]                 # one table per controller, any subset, in the order run
    preset = "paper-real"               # required
    k2 = 0.1                            # overrides, any parameter of the controller

    [sensors]                           # fields of NavSensorConfig (rate_hz, position_noise_m, ...)
    [control]
    rate_hz = 50.0                      # controller rate
    [stop]
    timeout_s = 300.0                   # the run also stops at the path end (finished) or when it loses the path
    finish_tolerance_m = 0.05
    max_cross_track_m = 10.0
    [metrics]                           # window of eq. 72 (tracksim.core.metrics.MetricWindow): x_min_m, x_max_m,
    x_min_m = -20.0                     # s_min_m, s_max_m

Every error is a :class:`ScenarioError` whose ``str()`` is one line naming the file, the key and the value.
Foreign configuration dataclasses (``TerrainSpec``, ``NavSensorConfig``) are checked field by field from their
type hints, so a key they do not have is an unknown key here too.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import re
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path as FsPath
from typing import Any, Literal

import numpy as np
from tracksim_controllers.conventions import MIN_ICR_SPREAD_M

from tracksim.core.metrics import MetricWindow
from tracksim.core.sensors import NavSensorConfig

__all__ = [
    "ControllerSpec",
    "InitialSpec",
    "MetricWindow",
    "PathSpec",
    "PlantSpec",
    "Scenario",
    "ScenarioError",
    "SensorSpec",
    "StopSpec",
    "load_scenario",
    "load_scenario_data",
    "read_scenario_header",
    "shipped_scenario",
    "shipped_scenarios",
    "SCENARIOS_DIR",
    "MAX_RUNS",
    "RUNS_INTERVAL",
    "SEED_INTERVAL",
]

#: The shipped scenarios: ``scenarios/`` of the repository, installed as package data of ``tracksim.scenarios`` (a
#: directory on disk in an editable and in a wheel install alike).
SCENARIOS_DIR = FsPath(resources.files("tracksim.scenarios"))

_MISSING: Any = object()
PATH_SHAPES = ("straight", "circle", "segments", "figure3", "curved", "waypoints")
PLANT_KINDS = ("kinematic", "mujoco")
VEHICLES = ("themis",)
#: Two waypoints closer than this [m] are the same point.
DISTINCT_POINT_TOLERANCE_M = 1e-9
#: Most runs k per controller: the runner keeps every run's trajectory in memory until the end.
MAX_RUNS = 1000
#: Longest path [m]: the path is sampled every few centimetres, so this bounds its memory (about 1 GB at 1e5 m).
MAX_PATH_LENGTH_M = 1e5
#: Coordinates beyond this [m] are rejected (UTM northings are < 1e7 m); larger ones overflow the path maths.
MAX_COORDINATE_M = 1e7
_COORDINATE = "[-1e7, 1e7] m"  # ±MAX_COORDINATE_M


# ---------------------------------------------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------------------------------------------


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
        file: The scenario file as given by the user.
        key: Dotted key (``tracksim_controllers.morin.k2``), or "" for the file as a whole.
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
        parts = [self.file]
        if self.key:
            parts.append(self.key)
        head = ": ".join(parts)
        if self.value is not _MISSING:
            return f"{head}: {format_value(self.value)} — {self.message}"
        return f"{head}: {self.message}"


class _FieldError(ValueError):
    """Raised by our own ``__post_init__`` checks, naming the field, so the loader can point at the key.

    ``field_name`` may carry an index (``start[2]``) or be "" for the table as a whole; ``value`` may be
    ``_MISSING`` (a required key that is absent).
    """

    def __init__(self, field_name: str, value: Any, message: str) -> None:
        self.field_name = field_name
        self.value = value
        self.message = message
        super().__init__(f"{field_name or 'table'}: {message}")


def _require(condition: bool, field_name: str, value: Any, message: str) -> None:
    if not condition:
        raise _FieldError(field_name, value, message)


# ---------------------------------------------------------------------------------------------------------------
# Declared ranges: a field's interval is written once, beside its default, and is also its error message
# ---------------------------------------------------------------------------------------------------------------

_INTERVAL = re.compile(r"([\[(])\s*([^,]+?)\s*,\s*([^\]\)]+?)\s*([\])])\s*(.*)")


def _interval_bound(text: str) -> float:
    """``"1e5"``, ``"2^63"``, ``"-π"`` or ``"20π"`` as a number."""
    if "^" in text:
        base, exponent = text.split("^")
        return float(base) ** float(exponent)
    if text.endswith("π"):
        factor = text[:-1]
        return (-1.0 if factor == "-" else float(factor or 1.0)) * math.pi
    return float(text)


class _Interval:
    """An interval such as ``(0, 1e5] m``: its text (also shown in messages) and its bounds."""

    def __init__(self, text: str) -> None:
        match = _INTERVAL.fullmatch(text)
        if match is None:
            raise ValueError(f"bad interval {text!r}")  # a typo in this module, caught at import
        opening, low, high, closing, _unit = match.groups()
        self.text = text
        self._low, self._high = _interval_bound(low), _interval_bound(high)
        self._low_closed, self._high_closed = opening == "[", closing == "]"

    def __contains__(self, value: float) -> bool:
        above = value >= self._low if self._low_closed else value > self._low
        below = value <= self._high if self._high_closed else value < self._high
        return above and below


def _within(default: Any, *intervals: str) -> Any:
    """A dataclass field whose value must lie in ``intervals`` (one per element of a tuple), checked by
    :func:`_check_intervals`; ``None`` is not checked."""
    return field(default=default, metadata={"intervals": tuple(_Interval(t) for t in intervals)})


def _check_intervals(spec: Any) -> None:
    """Raise :class:`_FieldError` for the first field of ``spec`` outside its declared interval."""
    for f in dataclasses.fields(spec):
        intervals = f.metadata.get("intervals")
        value = getattr(spec, f.name)
        if not intervals or value is None:
            continue
        if isinstance(value, tuple):
            for i, (item, interval) in enumerate(zip(value, intervals, strict=True)):
                _require(item in interval, f"{f.name}[{i}]", item, f"must be in {interval.text}")
        else:
            _require(value in intervals[0], f.name, value, f"must be in {intervals[0].text}")


#: Valid k and root seed, for the file's ``runs``/``seed`` and the command line's ``--runs``/``--seed``.
RUNS_INTERVAL = _Interval(f"[1, {MAX_RUNS}]")
SEED_INTERVAL = _Interval("[0, 2^63)")
# A yaw beyond ±2π is almost certainly degrees written as radians.
_POSE = (_COORDINATE, _COORDINATE, "[-2π, 2π] rad")


# ---------------------------------------------------------------------------------------------------------------
# Spec dataclasses
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlantSpec:
    """The vehicle model.

    Attributes:
        kind: ``"kinematic"`` (ICR model, paper eq. 1–2) or ``"mujoco"`` (tracked vehicle on a heightfield).
        y_left_m: Left track ICR, body y [m] (kinematic; Table 2).
        y_right_m: Right track ICR, body y [m] (kinematic).
        x_c_m: Longitudinal ICR position [m] (kinematic).
        gauge_m: Track gauge used to split (v, ω) into belt speeds [m] (kinematic; MuJoCo: the vehicle's).
        vehicle: MuJoCo vehicle: ``"themis"`` or a parameter file (layout of ``models/themis/params.toml``).
        timestep_s: MuJoCo physics time step [s].
        layer_period_s: Period of the MuJoCo plant's terrain layer (drive, material under each pad, Janosi shear,
            motion resistance) [s]; rounded to whole physics steps (``timestep_s`` = every step).
        friction_override: Replaces the material friction coefficient μ everywhere (MuJoCo), or None.
        motion_resistance_override: Replaces the material motion resistance coefficient f_r (MuJoCo), or None.
        terrain: ``tracksim.physics.terrain.TerrainSpec`` (heights and material map) for MuJoCo, None for kinematic.
        materials: Material registry (``tracksim.physics.materials.MATERIALS`` with the scenario's ``[materials]``
            changes) for MuJoCo, None for kinematic.
        vehicle_params: The loaded ``tracksim.physics.vehicle.VehicleParams`` for MuJoCo, None for kinematic.
    """

    kind: Literal["kinematic", "mujoco"]
    y_left_m: float = _within(1.0, "[-100, 100] m")
    y_right_m: float = _within(-1.0, "[-100, 100] m")
    x_c_m: float = _within(0.0, "[-100, 100] m")
    gauge_m: float = _within(2.0, "(0, 10] m")
    vehicle: str = "themis"
    timestep_s: float = _within(0.002, "(0, 0.01] s")
    layer_period_s: float = _within(0.01, "(0, 0.1] s")
    friction_override: float | None = _within(None, "(0, 3]")
    motion_resistance_override: float | None = _within(None, "[0, 1]")
    terrain: Any = None
    materials: Any = None
    vehicle_params: Any = None

    def __post_init__(self) -> None:
        _require(self.kind in PLANT_KINDS, "kind", self.kind, f"must be one of {', '.join(PLANT_KINDS)}")
        _check_intervals(self)
        _require(self.y_left_m - self.y_right_m >= MIN_ICR_SPREAD_M, "y_left_m", self.y_left_m,
                 f"must be ≥ y_right_m + {MIN_ICR_SPREAD_M} = {self.y_right_m + MIN_ICR_SPREAD_M} "
                 "(left track ICR left of the right one)")

    @property
    def track_gauge_m(self) -> float:
        """Gauge the controllers split (v, ω) with [m]: the vehicle's for MuJoCo, ``gauge_m`` for kinematic."""
        return float(self.vehicle_params.gauge_m) if self.vehicle_params is not None else self.gauge_m

    def build(self, terrain: Any = None, **field_variability: Any) -> Any:
        """A fresh plant (``tracksim.core.plant.Plant``); ``terrain`` is the built terrain for MuJoCo.

        ``field_variability``: the MuJoCo plant's ``soil``, ``drive_errors`` and ``rng`` (issue 10 sources).
        """
        if self.kind == "kinematic":
            from tracksim.core.kinematic import KinematicPlant

            return KinematicPlant(y_left_m=self.y_left_m, y_right_m=self.y_right_m, x_c_m=self.x_c_m,
                                  gauge_m=self.gauge_m)
        from tracksim.physics.mujoco_plant import MujocoPlant

        return MujocoPlant(terrain, vehicle=self.vehicle_params, timestep_s=self.timestep_s,
                           layer_period_s=self.layer_period_s,
                           friction_override=self.friction_override,
                           motion_resistance_override=self.motion_resistance_override, materials=self.materials,
                           **field_variability)

    def build_terrain(self, rng: np.random.Generator) -> Any:
        """The terrain for a MuJoCo plant (``tracksim.physics.terrain.build``), None for the kinematic plant."""
        if self.kind != "mujoco" or self.terrain is None:
            return None
        from tracksim.physics.terrain import build

        return build(self.terrain, rng)


@dataclass(frozen=True)
class SegmentSpec:
    """One piece of a ``segments`` path: a straight (``length_m``) or an arc (``radius_m``, ``angle_rad``)."""

    length_m: float | None = _within(None, f"(0, {MAX_PATH_LENGTH_M:g}] m")
    radius_m: float | None = _within(None, "(0, 1e4] m")
    angle_rad: float | None = _within(None, "[-20π, 20π] rad")

    def __post_init__(self) -> None:
        if self.length_m is not None:
            _require(self.radius_m is None and self.angle_rad is None, "length_m", self.length_m,
                     "a segment is either a straight (length_m) or an arc (radius_m, angle_rad)")
        elif self.radius_m is None and self.angle_rad is None:
            raise _FieldError("", _MISSING, "a segment needs length_m (straight) or radius_m and angle_rad (arc)")
        else:
            for name in ("radius_m", "angle_rad"):
                _require(getattr(self, name) is not None, name, _MISSING, "required key is missing for an arc")
            _require(self.angle_rad != 0.0, "angle_rad", self.angle_rad, "must be non-zero")
        _check_intervals(self)

    @property
    def arc_length_m(self) -> float:
        """Length of the segment along the path [m]."""
        return self.length_m if self.length_m is not None else self.radius_m * abs(self.angle_rad)  # type: ignore

    def build(self) -> Any:
        """The segment (``tracksim.core.paths.Straight`` or ``Arc``)."""
        from tracksim.core.paths import Arc, Straight

        if self.length_m is not None:
            return Straight(self.length_m)
        return Arc(self.radius_m, self.angle_rad)


@dataclass(frozen=True)
class PathSpec:
    """The reference path.

    Attributes:
        shape: ``straight``, ``circle``, ``segments`` (straights and arcs), ``figure3`` (the paper's Fig. 3
            course, reconstructed), ``curved`` (a course like Fig. 9) or ``waypoints``.
        length_m: Length of a straight [m].
        radius_m: Radius of a circle [m].
        turns: Number of turns of a circle.
        left: Circle turns left (counter-clockwise).
        segments: For ``segments``: ``{length_m}`` (a straight) or ``{radius_m, angle_rad}`` (an arc, angle > 0
            turns left) tables, in order.
        start: Start pose (x [m], y [m], yaw [rad]) of a straight, circle or segments path.
        variant: Which reconstruction of the Fig. 3 course (``reproduce.FIGURE3_PATHS``); None = the one
            of the default Table 3 reconstruction.
        file: Waypoint CSV as written in the scenario (resolved relative to the scenario file), or None.
        points: The waypoints (x [m], y [m]) read from ``file`` or given inline.
        smooth: Interpolate waypoints with a cubic spline (else straight segments).
        spacing_m: Sample spacing of the interpolated path [m].
    """

    shape: Literal["straight", "circle", "segments", "figure3", "curved", "waypoints"]
    length_m: float = _within(30.0, f"(0, {MAX_PATH_LENGTH_M:g}] m")
    radius_m: float = _within(10.0, "(0, 1e4] m")
    turns: float = _within(1.0, "(0, 100]")
    left: bool = True
    segments: tuple[SegmentSpec, ...] = ()
    start: tuple[float, float, float] = _within((0.0, 0.0, 0.0), *_POSE)
    variant: str | None = None
    file: str | None = None
    points: tuple[tuple[float, float], ...] | None = None
    smooth: bool = True
    spacing_m: float = _within(0.05, "(0, 1] m")

    def __post_init__(self) -> None:
        _require(self.shape in PATH_SHAPES, "shape", self.shape, f"must be one of {', '.join(PATH_SHAPES)}")
        _check_intervals(self)
        if self.shape == "segments":
            _require(len(self.segments) > 0, "segments", list(self.segments), "needs at least one segment")
            total = sum(s.arc_length_m for s in self.segments)
            _require(total <= MAX_PATH_LENGTH_M, "segments", list(self.segments),
                     f"the segments add up to {total:.0f} m; at most {MAX_PATH_LENGTH_M:g} m")
        if self.shape == "circle":
            total = 2.0 * math.pi * self.radius_m * self.turns
            _require(total <= MAX_PATH_LENGTH_M, "turns", self.turns,
                     f"with radius_m = {self.radius_m:g} the circle is {total:.0f} m long; "
                     f"at most {MAX_PATH_LENGTH_M:g} m")

    def build(self) -> Any:
        """The path (``tracksim.core.paths.Course``)."""
        from tracksim.core import paths

        if self.shape == "straight":
            return paths.Course.straight(self.length_m, start=self.start)
        if self.shape == "circle":
            return paths.Course.circle(self.radius_m, start=self.start, turns=self.turns, left=self.left)
        if self.shape == "segments":
            return paths.Course.from_segments([s.build() for s in self.segments], start=self.start)
        if self.shape == "figure3":
            from tracksim.experiments import reproduce

            variant = self.variant or reproduce.RECONSTRUCTIONS[reproduce.DEFAULT_RECONSTRUCTION].path
            return reproduce.FIGURE3_PATHS[variant]()
        if self.shape == "curved":
            return paths.curved_course()
        assert self.points is not None
        return paths.Course.from_waypoints(np.asarray(self.points, dtype=float), smooth=self.smooth,
                                         spacing_m=self.spacing_m)


@dataclass(frozen=True)
class InitialSpec:
    """Where each run starts.

    Attributes:
        offset_m: Lateral offset from the path's start point [m], > 0 to the left (y_e > 0).
        heading_offset_rad: Heading relative to the path's start tangent [rad].
        pose: Absolute start pose (x [m], y [m], yaw [rad]); excludes ``offset_m``/``heading_offset_rad``.
        jitter_position_m: Std dev of a per-run random start position perturbation [m].
        jitter_yaw_rad: Std dev of a per-run random start heading perturbation [rad].
    """

    offset_m: float = _within(0.0, "[-100, 100] m")
    heading_offset_rad: float = _within(0.0, "[-π, π] rad")
    pose: tuple[float, float, float] | None = _within(None, *_POSE)
    jitter_position_m: float = _within(0.0, "[0, 10] m")
    jitter_yaw_rad: float = _within(0.0, "[0, π] rad")

    def __post_init__(self) -> None:
        _check_intervals(self)
        if self.pose is not None:
            _require(self.offset_m == 0.0 and self.heading_offset_rad == 0.0, "pose", list(self.pose),
                     "give either pose or offset_m/heading_offset_rad, not both")

    def pose_for(self, path: Any, rng: np.random.Generator | None = None) -> np.ndarray:
        """Start pose (x [m], y [m], yaw [rad]) on ``path``, perturbed with ``rng`` if jitter is set."""
        if self.pose is not None:
            pose = np.array(self.pose, dtype=float)
        else:
            x0, y0, yaw0 = path.pose_at(0.0)
            # Offset along the start normal (left = +90°), so y_e(0) = offset_m with conventions.py signs.
            pose = np.array([x0 - self.offset_m * math.sin(yaw0), y0 + self.offset_m * math.cos(yaw0),
                             yaw0 + self.heading_offset_rad])
        if rng is not None and (self.jitter_position_m > 0.0 or self.jitter_yaw_rad > 0.0):
            pose[:2] += rng.normal(0.0, self.jitter_position_m, size=2)
            pose[2] += rng.normal(0.0, self.jitter_yaw_rad)
        return pose


@dataclass(frozen=True)
class ControllerSpec:
    """One controller to run: its registry name, a preset and parameter overrides."""

    name: str
    preset: str
    overrides: Mapping[str, Any] = field(default_factory=dict)

    def build(self, gauge_m: float) -> Any:
        """A fresh controller (``tracksim_controllers.make``) splitting (v, ω) with track gauge ``gauge_m`` [m]."""
        import tracksim_controllers as controllers

        return controllers.make(self.name, self.preset, dict(self.overrides), gauge_m)


@dataclass(frozen=True)
class SensorSpec:
    """The navigation sensor: a validated ``tracksim.core.sensors.NavSensorConfig``."""

    nav: Any

    def build(self, rng: np.random.Generator) -> Any:
        """A fresh ``tracksim.core.sensors.NavSensor`` drawing its noise from ``rng``."""
        from tracksim.core.sensors import NavSensor

        return NavSensor(self.nav, rng)


@dataclass(frozen=True)
class ControlSpec:
    """Controller loop settings.

    Attributes:
        rate_hz: Control rate [Hz].
    """

    rate_hz: float = _within(50.0, "(0, 1000] Hz")

    def __post_init__(self) -> None:
        _check_intervals(self)


@dataclass(frozen=True)
class StopSpec:
    """When a run ends (the run also ends, as ``diverged``, when it loses the path).

    Attributes:
        timeout_s: Longest run [s].
        finish_tolerance_m: The run finishes when the closest path point is this close to the path end [m].
        max_cross_track_m: Farther than this from the path the run is ``diverged`` [m].
    """

    timeout_s: float = _within(300.0, "(0, 86400] s")
    finish_tolerance_m: float = _within(0.05, "(0, 10] m")
    max_cross_track_m: float = _within(10.0, "(0, 1000] m")

    def __post_init__(self) -> None:
        _check_intervals(self)


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario (see the module docstring for the file layout)."""

    file: FsPath
    name: str
    description: str
    plant: PlantSpec
    path: PathSpec
    initial: InitialSpec
    controllers: tuple[ControllerSpec, ...]
    sensors: SensorSpec
    control: ControlSpec
    stop: StopSpec
    metrics: MetricWindow
    runs: int = 1
    seed: int = 0

    @property
    def controller_names(self) -> tuple[str, ...]:
        """The configured controllers, in the order they run."""
        return tuple(c.name for c in self.controllers)


# ---------------------------------------------------------------------------------------------------------------
# Strict, type-hint driven construction of dataclasses from TOML tables
# ---------------------------------------------------------------------------------------------------------------


def _type_name(annotation: Any) -> str:
    origin = typing.get_origin(annotation)
    if annotation is float:
        return "a number"
    if annotation is int:
        return "an integer"
    if annotation is bool:
        return "true or false"
    if annotation is str:
        return "a string"
    if origin is Literal:
        return "one of " + ", ".join(format_value(a) for a in typing.get_args(annotation))
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(annotation) if a is not type(None))
    if origin in (tuple, list):
        args = typing.get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"an array of {_type_name(args[0])}"
        if args:
            return f"an array of {len(args)} ({', '.join(_type_name(a) for a in args)})"
        return "an array"
    if dataclasses.is_dataclass(annotation) or origin in (dict, Mapping):
        return "a table"
    return getattr(annotation, "__name__", str(annotation))


class _Coerce:
    """Checks a TOML value against a type hint and converts it (lists → tuples, ints → floats)."""

    def __init__(self, file: str) -> None:
        self.file = file

    def fail(self, key: str, value: Any, message: str) -> ScenarioError:
        return ScenarioError(self.file, key, value, message)

    def value(self, value: Any, annotation: Any, key: str) -> Any:
        origin = typing.get_origin(annotation)
        if annotation is Any or annotation is object:
            return value
        if annotation is float:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise self.fail(key, value, "must be a number")
            if not math.isfinite(value):
                raise self.fail(key, value, "must be finite")
            return float(value)
        if annotation is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.fail(key, value, "must be an integer")
            return value
        if annotation is bool or annotation is str:
            if not isinstance(value, annotation):
                raise self.fail(key, value, f"must be {_type_name(annotation)}")
            return value
        if origin is Literal:
            if value not in typing.get_args(annotation) or type(value) is not type(typing.get_args(annotation)[0]):
                raise self.fail(key, value, f"must be {_type_name(annotation)}")
            return value
        if origin in (typing.Union, types.UnionType):
            options = [a for a in typing.get_args(annotation) if a is not type(None)]
            if len(options) == 1:  # Optional[X]: X's own message ("must be finite", "pose[1]") is the precise one
                return self.value(value, options[0], key)
            for option in options:
                try:
                    return self.value(value, option, key)
                except ScenarioError:
                    continue
            raise self.fail(key, value, f"must be {_type_name(annotation)}")
        if origin in (tuple, list):
            if not isinstance(value, list):
                raise self.fail(key, value, f"must be {_type_name(annotation)}")
            args = typing.get_args(annotation)
            if len(args) == 2 and args[1] is Ellipsis:
                items = [self.value(v, args[0], f"{key}[{i}]") for i, v in enumerate(value)]
            elif args:
                if len(value) != len(args):
                    raise self.fail(key, value, f"must be {_type_name(annotation)}")
                items = [self.value(v, a, f"{key}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True))]
            else:
                items = list(value)
            return tuple(items) if origin is tuple else items
        if origin in (dict, Mapping):
            if not isinstance(value, dict):
                raise self.fail(key, value, "must be a table")
            args = typing.get_args(annotation)
            value_type = args[1] if len(args) == 2 else Any
            return {k: self.value(v, value_type, f"{key}.{k}") for k, v in value.items()}
        if isinstance(annotation, type) and dataclasses.is_dataclass(annotation):
            return self.dataclass(annotation, value, key)
        # An annotation we do not know how to check (e.g. a numpy array): accept as-is, the dataclass checks it.
        return value

    def dataclass(self, cls: type, table: Any, key: str, extra: Mapping[str, Any] | None = None) -> Any:
        """Build ``cls`` from ``table``: unknown keys, missing required keys and wrong types are errors."""
        if not isinstance(table, dict):
            raise self.fail(key, table, "must be a table")
        hints = typing.get_type_hints(cls)
        fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
        _check_keys(self.file, key, table, fields)
        kwargs: dict[str, Any] = {}
        for name, value in table.items():
            kwargs[name] = self.value(value, hints.get(name, Any), _join(key, name))
        kwargs.update(extra or {})
        for name, f in fields.items():
            if name not in kwargs and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ScenarioError(self.file, _join(key, name), message="required key is missing")
        try:
            return cls(**kwargs)
        except _FieldError as exc:
            raise self.fail(_join(key, exc.field_name), exc.value, exc.message) from None
        except (ValueError, TypeError) as exc:
            raise _foreign_error(self.file, key, table, exc) from None


def _join(key: str, name: str) -> str:
    """``key.name``; an index (``[2]``) or an empty name (the table itself) attaches without a dot."""
    if not key or not name:
        return key or name
    return f"{key}{name}" if name.startswith("[") else f"{key}.{name}"


def _check_keys(file: str, key: str, table: Mapping[str, Any], allowed: Mapping[str, Any] | set[str]) -> None:
    for name, value in table.items():
        if name not in allowed:
            raise ScenarioError(file, _join(key, name), value,
                                f"unknown key; valid keys{' in [' + key + ']' if key else ''}: "
                                f"{', '.join(sorted(allowed)) or '(none)'}")


def _foreign_error(file: str, key: str, table: Mapping[str, Any], exc: Exception) -> ScenarioError:
    """Wrap a ValueError from another module's validation, pointing at the key its message names."""
    message = str(exc) or type(exc).__name__
    for name in sorted(table, key=len, reverse=True):
        if re.search(rf"(?<![\w.]){re.escape(name)}(?!\w)", message):
            # Messages that open with "name: value …" or "name=value …" already show the value.
            prefix = re.match(rf"{re.escape(name)}\s*(:\s*|=)", message)
            if prefix:
                return ScenarioError(file, _join(key, name), message=message[prefix.end():])
            return ScenarioError(file, _join(key, name), table[name], message)
    return ScenarioError(file, key, message=message)


# ---------------------------------------------------------------------------------------------------------------
# The loader
# ---------------------------------------------------------------------------------------------------------------

_TOP_KEYS = {"name", "description", "runs", "seed", "plant", "terrain", "materials", "path", "initial",
             "controllers", "sensors", "control", "stop", "metrics"}
_PLANT_KEYS = {
    "kinematic": {"kind", "y_left_m", "y_right_m", "x_c_m", "gauge_m"},
    "mujoco": {"kind", "vehicle", "timestep_s", "layer_period_s", "friction_override", "motion_resistance_override"},
}
_PATH_KEYS = {
    "straight": {"shape", "length_m", "start"},
    "circle": {"shape", "radius_m", "turns", "left", "start"},
    "segments": {"shape", "segments", "start"},
    "figure3": {"shape", "variant"},
    "curved": {"shape"},
    "waypoints": {"shape", "file", "points", "smooth", "spacing_m"},
}


def read_scenario_header(path: str | FsPath) -> dict[str, Any]:
    """Parse a scenario file just enough for ``tracksim list``: name, description, plant kind, runs.

    Raises:
        ScenarioError: if the file is missing or is not valid TOML.
    """
    data = _read_toml(str(path))
    plant = data.get("plant") if isinstance(data.get("plant"), dict) else {}
    return {"name": data.get("name", FsPath(path).stem), "description": data.get("description", ""),
            "plant": plant.get("kind", "?"), "runs": data.get("runs", 1),
            "controllers": list(data["controllers"]) if isinstance(data.get("controllers"), dict) else []}


def shipped_scenarios() -> list[FsPath]:
    """The scenario files shipped in ``scenarios/``, sorted by name."""
    return sorted(SCENARIOS_DIR.glob("*.toml"))


def shipped_scenario(name: str) -> FsPath | None:
    """The shipped scenario file called ``name`` (its file name without ``.toml``), or None."""
    return next((file for file in shipped_scenarios() if file.stem == name), None)


def _read_toml(file: str) -> dict[str, Any]:
    fs_path = FsPath(file)
    if not fs_path.is_file():
        raise ScenarioError(file, "", message="scenario file not found" if not fs_path.exists() else "not a file")
    try:
        with fs_path.open("rb") as handle:
            return tomllib.load(handle)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(file, "", message=f"invalid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(file, "", message=f"cannot read: {exc}") from None


def load_scenario(path: str | FsPath) -> Scenario:
    """Load and validate a scenario file.

    Args:
        path: The TOML file. A waypoint CSV named in it is resolved relative to its directory.

    Returns:
        The validated :class:`Scenario`.

    Raises:
        ScenarioError: on any problem (missing file, bad TOML, unknown key, wrong type, out-of-range value,
            unknown controller or preset, bad override, missing or degenerate waypoint file).
    """
    return load_scenario_data(_read_toml(str(path)), path)


def load_scenario_data(data: Mapping[str, Any], path: str | FsPath) -> Scenario:
    """Validate the parsed TOML ``data`` of the scenario file ``path`` (named in errors; relative file names in
    it resolve from its directory): :func:`load_scenario` after reading the file."""
    file = str(path)
    coerce = _Coerce(file)
    _check_keys(file, "", data, _TOP_KEYS)
    for required in ("name", "plant", "path", "controllers"):
        if required not in data:
            raise ScenarioError(file, required, message="required key is missing")

    name = coerce.value(data["name"], str, "name")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
        raise ScenarioError(file, "name", name, "must be letters, digits, '-', '_' or '.' (it names the output dir)")
    description = coerce.value(data.get("description", ""), str, "description")
    runs = coerce.value(data.get("runs", 1), int, "runs")
    if runs not in RUNS_INTERVAL:
        raise ScenarioError(file, "runs", runs, f"must be in {RUNS_INTERVAL.text}")
    seed = coerce.value(data.get("seed", 0), int, "seed")
    if seed not in SEED_INTERVAL:
        raise ScenarioError(file, "seed", seed, f"must be in {SEED_INTERVAL.text}")

    plant = _load_plant(coerce, data, FsPath(file).parent)
    path_spec = _load_path(coerce, data["path"], FsPath(file).parent)
    initial = coerce.dataclass(InitialSpec, data.get("initial", {}), "initial")
    controller_specs = _load_controllers(coerce, data["controllers"], plant)
    sensors = SensorSpec(coerce.dataclass(NavSensorConfig, data.get("sensors", {}), "sensors"))
    control = coerce.dataclass(ControlSpec, data.get("control", {}), "control")
    stop = coerce.dataclass(StopSpec, data.get("stop", {}), "stop")
    metrics = coerce.dataclass(MetricWindow, data.get("metrics", {}), "metrics")
    for low, high in (("x_min_m", "x_max_m"), ("s_min_m", "s_max_m")):
        lo, hi = getattr(metrics, low), getattr(metrics, high)
        if lo is not None and hi is not None and not lo < hi:
            raise ScenarioError(file, f"metrics.{high}", hi, f"must be > metrics.{low} = {lo}")
    return Scenario(file=FsPath(file), name=name, description=description, plant=plant, path=path_spec,
                    initial=initial, controllers=controller_specs, sensors=sensors, control=control, stop=stop,
                    metrics=metrics, runs=runs, seed=seed)


def _load_plant(coerce: _Coerce, data: Mapping[str, Any], base_dir: FsPath) -> PlantSpec:
    table = data["plant"]
    if not isinstance(table, dict):
        raise coerce.fail("plant", table, "must be a table")
    if "kind" not in table:
        raise ScenarioError(coerce.file, "plant.kind", message=f"required key is missing ({', '.join(PLANT_KINDS)})")
    kind = coerce.value(table["kind"], Literal["kinematic", "mujoco"], "plant.kind")
    _check_keys(coerce.file, "plant", table, _PLANT_KEYS[kind])
    extra: dict[str, Any] = {}
    if kind == "kinematic":
        for section in ("terrain", "materials"):
            if section in data:
                raise coerce.fail(section, data[section], 'only a plant of kind "mujoco" has a terrain and materials')
    else:
        if "terrain" not in data:
            raise ScenarioError(coerce.file, "terrain", message='required table is missing for plant kind "mujoco"')
        extra["materials"] = _load_materials(coerce, data.get("materials", {}))
        extra["terrain"] = _load_terrain(coerce, data["terrain"])
        extra["vehicle_params"] = _load_vehicle(coerce, table.get("vehicle", "themis"), base_dir)
    return coerce.dataclass(PlantSpec, table, "plant", extra=extra)


def _load_terrain(coerce: _Coerce, table: Any) -> Any:
    """``[terrain]`` through ``TerrainSpec.from_dict``, whose messages already read ``terrain.<key>: <value> …``."""
    from tracksim.physics.terrain import TerrainSpec

    if not isinstance(table, dict):
        raise coerce.fail("terrain", table, "must be a table")
    try:
        return TerrainSpec.from_dict(table)
    except (ValueError, TypeError) as exc:
        message = " ".join(str(exc).split())
        if not message.startswith("terrain"):
            message = f"terrain: {message}"
        match = re.match(r"(terrain(?:\.\w+|\[\d+\])*)([^:]*):\s*(.*)", message)
        if match:
            value = _lookup_dotted(table, match.group(1).removeprefix("terrain"))
            if value is not _MISSING and not _shows_value(match.group(3), value):
                raise ScenarioError(coerce.file, match.group(1) + match.group(2), value, match.group(3)) from None
        raise ScenarioError(coerce.file, "", message=message) from None


def _lookup_dotted(table: Any, dotted: str) -> Any:
    """``table`` walked along ``.key`` and ``[i]`` steps, or ``_MISSING``."""
    node = table
    for name, index in re.findall(r"\.(\w+)|\[(\d+)\]", dotted):
        if name and isinstance(node, dict) and name in node:
            node = node[name]
        elif index and isinstance(node, list) and int(index) < len(node):
            node = node[int(index)]
        else:
            return _MISSING
    return node


def _shows_value(message: str, value: Any) -> bool:
    """Whether ``message`` already quotes ``value`` (so we do not print it twice)."""
    forms = {str(value), repr(value), format_value(value)}
    if isinstance(value, float):
        forms.add(f"{value:g}")
    if isinstance(value, list):
        forms.add(str(list(value)))
    return any(form in message for form in forms)


#: Material fields a scenario may change (``[materials.<name>]``).
_MATERIAL_KEYS = ("friction", "motion_resistance", "janosi_k_m", "internal_friction_rad", "cohesion_pa")


def _load_materials(coerce: _Coerce, table: Any) -> dict[str, Any]:
    """``tracksim.physics.materials.MATERIALS`` with the changes of ``[materials.<name>]`` tables."""
    from tracksim.physics.materials import MATERIALS

    if not isinstance(table, dict):
        raise coerce.fail("materials", table, "must be a table of [materials.<name>] tables")
    registry = dict(MATERIALS)
    for name, changes in table.items():
        key = f"materials.{name}"
        if name not in MATERIALS:
            raise coerce.fail(key, changes, f"unknown material; known: {', '.join(MATERIALS)}")
        if not isinstance(changes, dict):
            raise coerce.fail(key, changes, "must be a table of material properties")
        _check_keys(coerce.file, key, changes, set(_MATERIAL_KEYS))
        values = {k: coerce.value(v, float, f"{key}.{k}") for k, v in changes.items()}
        try:
            registry[name] = MATERIALS[name].replace(**values)
        except (ValueError, TypeError) as exc:
            raise _foreign_error(coerce.file, key, changes, exc) from None
    return registry


def _load_vehicle(coerce: _Coerce, value: Any, base_dir: FsPath) -> Any:
    from tracksim.physics import vehicle as vehicle_module

    name = coerce.value(value, str, "plant.vehicle")
    if name in VEHICLES:
        return vehicle_module.THEMIS
    file = FsPath(name) if FsPath(name).is_absolute() else base_dir / name
    if not file.is_file():
        raise coerce.fail("plant.vehicle", name, f"must be {', '.join(VEHICLES)} or a vehicle parameter file "
                                                 f"(not found: {file})")
    try:
        return vehicle_module.load_params(file)
    except (OSError, tomllib.TOMLDecodeError, KeyError, ValueError, TypeError) as exc:
        raise coerce.fail("plant.vehicle", name, f"invalid vehicle parameter file {file}: "
                                                 f"{type(exc).__name__}: {exc}") from None


def _load_path(coerce: _Coerce, table: Any, base_dir: FsPath) -> PathSpec:
    if not isinstance(table, dict):
        raise coerce.fail("path", table, "must be a table")
    if "shape" not in table:
        raise ScenarioError(coerce.file, "path.shape", message=f"required key is missing ({', '.join(PATH_SHAPES)})")
    shape = coerce.value(table["shape"], typing.get_type_hints(PathSpec)["shape"], "path.shape")
    _check_keys(coerce.file, "path", table, _PATH_KEYS[shape])
    extra: dict[str, Any] = {}
    if shape == "waypoints":
        if ("file" in table) == ("points" in table):
            raise ScenarioError(coerce.file, "path", message="waypoints need exactly one of 'file' or 'points'")
        if "file" in table:
            key, value = "path.file", coerce.value(table["file"], str, "path.file")
            points = _read_waypoint_csv(coerce, value, base_dir)
        else:
            key, value = "path.points", table["points"]
            points = coerce.value(value, tuple[tuple[float, float], ...], key)
        _check_waypoints(coerce, key, value, np.asarray(points, dtype=float).reshape(-1, 2))
        extra["points"] = tuple((float(x), float(y)) for x, y in points)
    if "variant" in table:
        from tracksim.experiments.reproduce import FIGURE3_PATHS

        variant = coerce.value(table["variant"], str, "path.variant")
        if variant not in FIGURE3_PATHS:
            raise coerce.fail("path.variant", variant, f"unknown Fig. 3 variant; known: {', '.join(FIGURE3_PATHS)}")
    fields = {k: v for k, v in table.items() if k not in extra}
    return coerce.dataclass(PathSpec, fields, "path", extra=extra)


def _check_waypoints(coerce: _Coerce, key: str, value: Any, xy: np.ndarray) -> None:
    """Waypoints that ``tracksim.core.paths.Course.from_waypoints`` can build, within memory: else ScenarioError."""
    # Two distinct points are enough for a path; all points equal to the first means there is only one.
    if len(xy) == 0 or not np.any(np.hypot(*(xy - xy[0]).T) > DISTINCT_POINT_TOLERANCE_M):
        raise coerce.fail(key, value, f"a path needs at least two distinct points (got {min(len(xy), 1)})")
    far = np.flatnonzero(np.abs(xy).max(axis=1) > MAX_COORDINATE_M)
    if len(far):
        raise coerce.fail(key, value, f"waypoint {far[0]} = ({xy[far[0], 0]:g}, {xy[far[0], 1]:g}) m: "
                                      f"x and y must be in {_COORDINATE}")
    length = float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))
    if length > MAX_PATH_LENGTH_M:
        raise coerce.fail(key, value, f"the waypoints span {length:.0f} m; at most {MAX_PATH_LENGTH_M:g} m")


def _read_waypoint_csv(coerce: _Coerce, name: str, base_dir: FsPath) -> list[tuple[float, float]]:
    """Waypoints (x_m, y_m) from a CSV: an optional header row, then two numeric columns (more are ignored)."""
    csv_path = FsPath(name) if FsPath(name).is_absolute() else base_dir / name
    if not csv_path.is_file():
        problem = "waypoint path is not a file" if csv_path.exists() else "waypoint file not found"
        raise coerce.fail("path.file", name, f"{problem} ({csv_path})")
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
                    raise coerce.fail("path.file", name,
                                      f"line {line_no} of {csv_path}: expected two numbers x_m, y_m, "
                                      f"got {','.join(cells)!r}") from None
                if not (math.isfinite(x) and math.isfinite(y)):
                    raise coerce.fail("path.file", name, f"line {line_no} of {csv_path}: non-finite waypoint")
                points.append((x, y))
    except (OSError, UnicodeDecodeError) as exc:
        raise coerce.fail("path.file", name, f"cannot read {csv_path}: {exc}") from None
    return points


def _load_controllers(coerce: _Coerce, table: Any, plant: PlantSpec) -> tuple[ControllerSpec, ...]:
    import tracksim_controllers as controllers

    if not isinstance(table, dict):
        raise coerce.fail("controllers", table, "must be a table of [controllers.<name>] tables")
    if not table:
        raise ScenarioError(coerce.file, "controllers", message="at least one [controllers.<name>] table is needed")
    presets = ", ".join(controllers.PRESETS)
    specs = []
    for name, entry in table.items():
        key = f"controllers.{name}"
        if name not in controllers.CONTROLLER_NAMES:
            raise coerce.fail(key, entry, f"unknown controller {name!r}; known: "
                                          f"{', '.join(controllers.CONTROLLER_NAMES)}")
        if not isinstance(entry, dict):
            raise coerce.fail(key, entry, "must be a table with 'preset' and parameter overrides")
        if "preset" not in entry:
            raise ScenarioError(coerce.file, f"{key}.preset", message=f"required key is missing; presets: {presets}")
        preset = coerce.value(entry["preset"], str, f"{key}.preset")
        if preset not in controllers.PRESETS:
            raise coerce.fail(f"{key}.preset", preset, f"unknown preset; presets of {name}: {presets}")
        _check_keys(coerce.file, key, entry, {"preset", *controllers.parameter_names(name)})
        overrides = {k: v for k, v in entry.items() if k != "preset"}
        for k, v in overrides.items():
            if isinstance(v, dict):
                raise coerce.fail(f"{key}.{k}", v, "must be a value, not a table")
        spec = ControllerSpec(name=name, preset=preset, overrides=overrides)
        try:  # the controllers check their own parameters (types and ranges) when built
            spec.build(plant.track_gauge_m)
        except (ValueError, TypeError) as exc:
            raise _foreign_error(coerce.file, key, overrides, exc) from None
        specs.append(spec)
    return tuple(specs)
