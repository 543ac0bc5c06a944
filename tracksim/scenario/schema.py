"""The scenario file: every key with its type, range, unit, default and meaning (pydantic v2), assembled from the
tables of the modules that use them.

A scenario file (TOML) fully describes an experiment: the plant (the ICR kinematic model of paper §2.1, eq. 1–2,
with the ICRs of Table 2, or the MuJoCo tracked vehicle on a terrain), the reference path, the initial pose, the
controllers (each a preset of Appendix A plus overrides), the navigation sensors, the number of runs k with the root
seed, the stop condition and the window of the path over which the metrics of paper eq. 72 are computed (Table 5
uses x ≥ −20 m).

The models validate a parsed file (strict types, no unknown key, each number inside the interval written on its
field, ``kind``/``shape`` selecting the variant) and document it; the field docstrings are the descriptions of
``tracksim schema`` (JSON Schema) and of the README's scenario reference (:mod:`.reference`). :mod:`.load` reads
files into these models and formats errors; :mod:`.build` hands the tables to the runtime classes.

A table is declared once, beside the code that takes it, and is that code's configuration object:

==============================  ==========================================================================
``[plant]`` kind = "mujoco"     ``tracksim.physics.mujoco_plant.MujocoPlantConfig`` (taken by ``MujocoPlant``)
``[plant]`` kind = "kinematic"  ``tracksim.core.kinematic.KinematicPlantConfig`` (``KinematicPlant.from_config``)
``[plant.drive_errors]``        ``tracksim.core.drive_errors.DriveErrors`` (taken by ``TrackDrive``)
``[terrain]`` kinds             ``tracksim.physics.terrain.kinds`` (one class per kind: flat, fractal)
``[[terrain.features]]``        ``tracksim.physics.terrain.features`` (one class per feature, ``apply``)
``[[terrain.regions]]``         ``tracksim.physics.terrain.regions`` (one class per shape, ``mask``)
``[terrain.roughness]``         ``tracksim.physics.terrain.roughness.Roughness``
``[terrain.soil_variation]``    ``tracksim.physics.soil_variation.SoilVariation`` (taken by ``SoilField``)
``[materials.<name>]``          ``tracksim.physics.materials`` (generated from the ``Material`` fields)
``[path]`` shapes               ``tracksim.core.path_shapes`` (one class per shape, ``course``)
``[sensors]``                   ``tracksim.core.sensors.Sensors`` (taken by ``NavSensor``)
``[controllers.<name>]``        generated here from the controllers' parameter dataclasses
==============================  ==========================================================================

The unions (path shapes, terrain kinds, features, regions) collect the subclasses of their base class, so adding a
path shape, terrain kind, feature or region shape is one class in its module, and a material one registry entry;
nothing here changes. Ranges are one annotation, ``Within`` (``tracksim_controllers.params``), on pydantic tables
and on the controllers' parameter dataclasses alike.
"""

import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Annotated, Any, Literal, TypeAlias

from pydantic import (
    AfterValidator,
    ConfigDict,
    Field,
    create_model,
    model_validator,
)
from pydantic_core import PydanticCustomError

import tracksim_controllers as controllers
from tracksim.core.config import (
    NO_VALUE,
    Coordinate,
    Pose,
    Table,
    Text,
    Within,
    attribute_docs,
    integer,
    real,
    rule_error,
    tagged,
)
from tracksim.core.geo import Site
from tracksim.core.kinematic import KinematicPlantConfig
from tracksim.core.path_shapes import Path
from tracksim.core.sensors import Sensors
from tracksim.physics.materials import Materials
from tracksim.physics.mujoco_plant import MujocoPlantConfig
from tracksim.physics.terrain.kinds import TerrainTable
from tracksim.scenario.plugins import CLASS_REF
from tracksim_controllers.params import declared_types

__all__ = ["ScenarioFile", "Within", "real", "integer", "rule_error"]

# ---------------------------------------------------------------------------------------------------------------
# [plant]
# ---------------------------------------------------------------------------------------------------------------


if TYPE_CHECKING:   # what a validated [plant] is; pydantic's view is the tagged union below
    Plant: TypeAlias = KinematicPlantConfig | MujocoPlantConfig
else:
    Plant = tagged(KinematicPlantConfig, MujocoPlantConfig, selector="kind")

# ---------------------------------------------------------------------------------------------------------------
# [initial], [control], [stop], [metrics]
# ---------------------------------------------------------------------------------------------------------------


class Initial(Table):
    """Where each run starts: offset from the path start, or an absolute pose; optional per-run jitter."""

    offset_m: real("[-100, 100] m") = 0.0
    """Lateral offset from the path's start point [m], > 0 to the left (y_e > 0)."""
    heading_offset_rad: real("[-π, π] rad") = 0.0
    """Heading relative to the path's start tangent [rad]."""
    pose: Pose | None = None
    """Absolute start pose [x_m, y_m, yaw_rad]; excludes offset_m and heading_offset_rad."""
    jitter_position_m: real("[0, 10] m") = 0.0
    """Std dev of a per-run random start position perturbation [m]."""
    jitter_yaw_rad: real("[0, π] rad") = 0.0
    """Std dev of a per-run random start heading perturbation [rad]."""

    @model_validator(mode="after")
    def _pose_or_offsets(self) -> "Initial":
        if self.pose is not None and (self.offset_m != 0.0 or self.heading_offset_rad != 0.0):
            raise rule_error("pose", list(self.pose), "give either pose or offset_m/heading_offset_rad, not both")
        return self


class Control(Table):
    """Controller loop settings."""

    rate_hz: real("(0, 1000] Hz") = 50.0
    """Control rate [Hz]."""


class Stop(Table):
    """When a run ends; it also ends, as diverged, when it loses the path."""

    timeout_s: real("(0, 86400] s") = 300.0
    """Longest run [s]."""
    finish_tolerance_m: real("(0, 10] m") = 0.05
    """The run finishes when the closest path point is this close to the path end [m]."""
    max_cross_track_m: real("(0, 1000] m") = 10.0
    """Farther than this from the path the run is diverged [m]."""


class Metrics(Table):
    """Part of the path the metrics (paper eq. 72) cover; unset bounds are open (Table 5: x_min_m = -20)."""

    x_min_m: Coordinate | None = None
    """Path points with x ≥ this [m]."""
    x_max_m: Coordinate | None = None
    """Path points with x ≤ this [m]."""
    s_min_m: Coordinate | None = None
    """Path points with arc length ≥ this [m]."""
    s_max_m: Coordinate | None = None
    """Path points with arc length ≤ this [m]."""

    @model_validator(mode="after")
    def _ordered(self) -> "Metrics":
        for low, high in (("x_min_m", "x_max_m"), ("s_min_m", "s_max_m")):
            lo, hi = getattr(self, low), getattr(self, high)
            if lo is not None and hi is not None and not lo < hi:
                raise rule_error(high, hi, f"must be > metrics.{low} = {lo}")
        return self


# ---------------------------------------------------------------------------------------------------------------
# [controllers.<name>]: generated from the controllers' parameter dataclasses (their fields declare the ranges)
# ---------------------------------------------------------------------------------------------------------------


def _controller_table(name: str) -> type[Table]:
    fields: dict[str, Any] = {
        "preset": (Literal[tuple(controllers.PRESETS)], Field(description="Parameter preset (paper Appendix A).")),
    }
    for key, f in controllers.parameter_fields(name):
        owner = controllers.parameter_class(name, key)
        description = attribute_docs(owner).get(f.name, "") + " Unset = the preset's value."
        fields[key] = (declared_types(owner)[f.name] | None, Field(None, description=description.strip()))

    def _checked(self: Any) -> Any:
        # rules across parameters (a bound naming another field), with the preset's values filled in
        try:
            controllers.make_params(name, self.preset, self.overrides())
        except controllers.InvalidParameter as exc:
            raise rule_error(exc.key, exc.value, exc.rule) from None
        return self

    def overrides(self: Table) -> dict[str, Any]:
        """The parameters this table sets (everything but the preset)."""
        return self.model_dump(exclude_unset=True, exclude={"preset"})

    model = create_model(f"{name.capitalize()}Controller", __base__=Table, __module__=__name__,
                         __doc__=f"Controller {name!r}: a preset plus parameter overrides.",
                         __validators__=_validators(_checked=_checked), **fields)
    model.overrides = overrides  # type: ignore[attr-defined]
    globals()[model.__name__] = model  # importable by name, so that loaded scenarios pickle (process pools)
    return model


#: A controller's name (its table's): what summary rows, run files and recording entities are called.
CONTROLLER_NAME = r"^[A-Za-z_][A-Za-z0-9_-]*$"


def _class_ref(text: str) -> str:
    if not re.fullmatch(CLASS_REF, text):
        raise PydanticCustomError("class_ref", 'must be "module:Class" (e.g. "my_pkg.pure_pursuit:PurePursuit")')
    return text


class PluginController(Table):
    """A controller of your own, or an installed package's (``tracksim.scenario.plugins``): ``class`` names it,
    every other key is a keyword argument of its constructor (checked against its signature when the file is
    loaded)."""

    model_config = ConfigDict(extra="allow", frozen=True, use_attribute_docstrings=True)
    class_ref: Annotated[Text, AfterValidator(_class_ref), Field(json_schema_extra={"pattern": CLASS_REF})] | None \
        = Field(None, alias="class")
    """The class, "module:Class", importable from the working directory or sys.path; unset = the controller that
    an installed package registers under this table's name (entry-point group tracksim.controllers)."""

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data: Any) -> Any:  # every key is allowed: the constructor's signature decides
        return data

    def kwargs(self) -> dict[str, Any]:
        """The constructor's keyword arguments (every key but ``class``)."""
        return dict(self.model_extra or {})


class _ControllersTable(Table):
    model_config = ConfigDict(extra="allow", frozen=True, use_attribute_docstrings=True,
                              json_schema_extra={"propertyNames": {"pattern": CONTROLLER_NAME}})
    __pydantic_extra__: dict[str, PluginController] = Field(init=False)  # tables not named after a built-in

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data: Any) -> Any:
        if isinstance(data, dict):
            for key, value in data.items():
                if not re.fullmatch(CONTROLLER_NAME, key):
                    raise rule_error(key, value, "a controller name is letters, digits, '_' and '-', starting with "
                                                 "a letter or '_'")
        return data


def _validators(**rules: Callable[[Any], Any]) -> dict[str, Any]:
    """``create_model``'s ``__validators__``: each rule an after-validator of the whole table."""
    return {name: model_validator(mode="after")(rule) for name, rule in rules.items()}


def _controllers_table() -> type[Table]:
    _controller_fields: dict[str, Any] = {
        name: (_controller_table(name) | None, Field(None, description=f"Controller {name!r}."))
        for name in controllers.CONTROLLER_NAMES}

    def _at_least_one(self: Table) -> Table:
        if not self.model_fields_set:
            raise rule_error("", NO_VALUE, "at least one [controllers.<name>] table is needed")
        return self

    return create_model(
        "Controllers", __base__=_ControllersTable, __module__=__name__,
        __doc__="The controllers to run, one [controllers.<name>] table each, run in the order written: a built-in "
                "(a preset plus parameter overrides) or any other name (a plug-in controller: class = \"module:Class\" "
                "and its constructor's keyword arguments).",
        __validators__=_validators(_at_least_one=_at_least_one), **_controller_fields)


Controllers = _controllers_table()

# ---------------------------------------------------------------------------------------------------------------
# The file
# ---------------------------------------------------------------------------------------------------------------

#: Most runs k per controller: the runner keeps every run's trajectory in memory until the end.
MAX_RUNS = 1000


class ScenarioFile(Table):
    """A tracksim scenario file (TOML): one experiment, fully described."""

    name: Annotated[Text, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")]
    """Scenario name: letters, digits, '-', '_' or '.' (it names the output directory)."""
    description: Text = ""
    """One line shown by ``tracksim list``."""
    runs: integer(f"[1, {MAX_RUNS}]") = 1
    """Number of runs k per controller."""
    seed: integer("[0, 2^63)") = 0
    """Root seed (numpy SeedSequence); run i and the terrain get their own children."""
    plant: Plant
    """The vehicle model, chosen by kind."""
    site: Site | None = None
    """Geographic origin of the site frame ([site]); unset = the route's first point, else the DEM's centre."""
    terrain: TerrainTable | None = None
    """Ground of a mujoco plant (required there, not allowed for kinematic): base, features, regions."""
    materials: Materials | None = None
    """Changes to the materials of a mujoco plant, one [materials.<name>] table each."""
    path: Path
    """The reference path, chosen by shape."""
    initial: Initial = Field(default_factory=Initial)
    """Start of each run."""
    controllers: Controllers
    """The controllers to run."""
    sensors: Sensors = Field(default_factory=Sensors)
    """Navigation sensor."""
    control: Control = Field(default_factory=Control)
    """Control loop."""
    stop: Stop = Field(default_factory=Stop)
    """Stop condition."""
    metrics: Metrics = Field(default_factory=Metrics)
    """Window of the metrics."""

    @model_validator(mode="after")
    def _terrain_with_mujoco(self) -> "ScenarioFile":
        if self.plant.kind == "mujoco" and self.terrain is None:
            raise rule_error("terrain", NO_VALUE, 'required table is missing for plant kind "mujoco"')
        if self.plant.kind != "mujoco":
            for section in ("terrain", "materials"):
                if getattr(self, section) is not None:
                    raise rule_error(section, getattr(self, section).model_dump(exclude_unset=True, by_alias=True),
                                     'only a plant of kind "mujoco" has a terrain and materials')
        return self
