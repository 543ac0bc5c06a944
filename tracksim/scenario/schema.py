"""The scenario file, declared once: every key with its type, range, unit, default and meaning (pydantic v2).

A scenario file (TOML) fully describes an experiment: the plant (the ICR kinematic model of paper §2.1, eq. 1–2,
with the ICRs of Table 2, or the MuJoCo tracked vehicle on a terrain), the reference path, the initial pose, the
controllers (each a preset of Appendix A plus overrides), the navigation sensors, the number of runs k with the root
seed, the stop condition and the window of the path over which the metrics of paper eq. 72 are computed (Table 5
uses x ≥ −20 m).

The models below validate a parsed file (strict types, no unknown key, each number inside the interval written on
its field, ``kind``/``shape`` selecting the variant) and document it; the field docstrings are the descriptions of
``tracksim schema`` (JSON Schema) and of the README's scenario reference (:mod:`.schema_reference`).
:mod:`.load` reads files into these models and formats errors; :mod:`.build` turns them into plants, terrains,
controllers and sensors. **Adding a key is adding one field here** (with its range and docstring) and using it in
the builder. **Adding a path shape, terrain feature or region shape is adding one class here**: a subclass of
:class:`PathShape`, :class:`TerrainFeature` or :class:`RegionShape` that also builds its object (the course, the
terrain with the feature, the region); the unions (:data:`Path`, :data:`Feature`, :data:`Region`) collect the
subclasses, in the order they are defined.

Ranges are intervals as in mathematics with a unit, ``(0, 0.01] s`` (see ``tracksim_controllers.params.Interval``);
controller parameters are not repeated here: their tables are generated from the controllers' parameter
dataclasses, whose fields declare their ranges and choices.
"""

import dataclasses
import inspect
import math
import re
from typing import Annotated, Any, ClassVar, Literal, Union

from pydantic import (
    AfterValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    create_model,
    model_validator,
)
from pydantic_core import PydanticCustomError

import tracksim_controllers as controllers
from tracksim.core.config import (
    NO_VALUE,
    Boolean,
    Table,
    Text,
    Within,
    integer,
    per_axis,
    real,
    rule_error,
    tagged,
)
from tracksim.core.figure3 import DEFAULT_FIGURE3_PATH, FIGURE3_PATHS
from tracksim.physics.materials import MATERIALS
from tracksim.scenario.plugins import CLASS_REF
from tracksim_controllers.conventions import MIN_ICR_SPREAD_M
from tracksim_controllers.params import choices_of, interval_of

__all__ = ["ScenarioFile", "Within", "check_waypoints", "real", "integer", "rule_error"]

# ---------------------------------------------------------------------------------------------------------------
# Field types shared by several tables (the machinery, Table and real(), is tracksim.core.config)
# ---------------------------------------------------------------------------------------------------------------


#: Coordinates beyond this [m] are rejected (UTM northings are < 1e7 m); larger ones overflow the path maths.
MAX_COORDINATE_M = 1e7
#: Longest path [m]: the path is sampled every few centimetres, so this bounds its memory (about 1 GB at 1e5 m).
MAX_PATH_LENGTH_M = 1e5
#: Two waypoints closer than this [m] are the same point.
DISTINCT_POINT_TOLERANCE_M = 1e-9

Coordinate = real("[-1e7, 1e7] m")
#: A yaw beyond ±2π is almost certainly degrees written as radians.
Yaw = real("[-2π, 2π] rad")
Pose = tuple[Coordinate, Coordinate, Yaw]
XY = tuple[Coordinate, Coordinate]
MaterialName = Literal[tuple(MATERIALS)]  # type: ignore[valid-type]


# ---------------------------------------------------------------------------------------------------------------
# [plant]
# ---------------------------------------------------------------------------------------------------------------


class KinematicPlant(Table):
    """The ICR kinematic model (paper §2.1, eq. 1–2) with fixed track ICRs (Table 2)."""

    kind: Literal["kinematic"] = "kinematic"
    """Plant kind: the ICR kinematic model."""
    y_left_m: real("[-100, 100] m") = 1.0
    """Left track ICR, body y [m] (paper eq. 1); must exceed y_right_m."""
    y_right_m: real("[-100, 100] m") = -1.0
    """Right track ICR, body y [m]."""
    x_c_m: real("[-100, 100] m") = 0.0
    """Longitudinal ICR position, body x [m]."""
    gauge_m: real("(0, 10] m") = 2.0
    """Track gauge the controllers split (v, ω) with [m]."""

    @model_validator(mode="after")
    def _icrs_ordered(self) -> "KinematicPlant":
        if self.y_left_m - self.y_right_m < MIN_ICR_SPREAD_M:
            raise rule_error("y_left_m", self.y_left_m,
                             f"must be ≥ y_right_m + {MIN_ICR_SPREAD_M} = {self.y_right_m + MIN_ICR_SPREAD_M} "
                             "(left track ICR left of the right one)")
        return self


class DriveErrors(Table):
    """Drive imperfections of each track (``tracksim.physics.drive``): the belt speed is not exactly the commanded one.

    Plausible for a hydraulic or electric track drive under speed control (reasoning in the module's docstring):
    gain error σ 0.005–0.03 with a correlation time of seconds to a minute, dead band 0.02–0.1 m/s.
    """

    gain_error_sigma: real("[0, 0.5]") = 0.0
    """Stationary σ of each track's multiplicative belt-speed error g_i (a Gauss–Markov process) [-]; 0 = off."""
    gain_error_correlation_s: real("(0, 1e5] s") = 20.0
    """Correlation time of g_i [s]."""
    dead_band_mps: real("[0, 1] m/s") = 0.0
    """Belt-speed commands below this magnitude give zero belt speed [m/s]; 0 = off."""


class MujocoPlant(Table):
    """The MuJoCo tracked vehicle on the scenario's [terrain] (``tracksim.physics.mujoco_plant``)."""

    kind: Literal["mujoco"] = "mujoco"
    """Plant kind: the 3D MuJoCo tracked vehicle (needs a [terrain] table)."""
    vehicle: Text = "themis"
    """Vehicle: "themis", or a parameter file (layout of models/themis/params.toml), relative to the scenario."""
    timestep_s: real("(0, 0.01] s") = 0.002
    """MuJoCo physics time step [s]."""
    layer_period_s: real("(0, 0.1] s") = 0.01
    """Period of the terrain layer (drive, material under each pad, Janosi shear, motion resistance) [s]; rounded
    to whole physics steps."""
    friction_override: real("(0, 3]") | None = None
    """Replaces the material friction coefficient μ everywhere [-] (cohesion term dropped); unset = the materials'."""
    motion_resistance_override: real("[0, 1]") | None = None
    """Replaces the material motion resistance coefficient f_r everywhere [-]; unset = the materials'."""
    drive_errors: DriveErrors | None = None
    """Drive imperfections ([plant.drive_errors]); unset = an ideal drive. Drawn per run from the run seed."""
    deformable: Boolean = False
    """true: the soft materials (those with Bekker parameters: dry-sand, loose-sand, sandy-loam, snow) deform under
    the pads (Bekker–Wong sinkage, ruts, compaction and slip-sinkage, ``tracksim.physics.terramechanics``), with
    the vehicle's own track resistance instead of their f_r; firm materials stay rigid. false (default): rigid
    ground everywhere."""
    soil_cell_m: real("[0.01, 0.5] m") = 0.1
    """Vertex spacing of a deformable terrain [m] (the terrain is resampled to it; ``tracksim validate`` checks that
    sinkage and resistance have converged at 0.1 m). Used only with deformable = true."""
    ruts: Literal["fresh", "shared"] = "fresh"
    """With deformable = true: "fresh" (default): every run starts on undisturbed soil. "shared": the runs of one
    controller drive in run order over the ruts of its earlier runs (run i starts on the soil left by runs 0 … i−1
    of the same controller, as repeated field trials do); each controller has its own rutted terrain, so the
    controllers of run i still meet the same conditions, and those runs execute one after another in one worker,
    so the results do not depend on the number of workers. Ignored by ``tracksim sweep`` (each run fresh)."""


Plant = tagged(KinematicPlant, MujocoPlant, selector="kind")

# ---------------------------------------------------------------------------------------------------------------
# [terrain]: base surface, [[terrain.features]] (shape primitives), [[terrain.regions]] (material map)
# ---------------------------------------------------------------------------------------------------------------

MAX_RESOLUTION = 4096
Length = real("(0, 1e4] m")
HeightCounts = per_axis(integer(f"[2, {MAX_RESOLUTION}]"))
MaterialCounts = per_axis(integer(f"[1, {4 * MAX_RESOLUTION}]"))
Height = real("[-100, 100] m")
Direction = real("[-2π, 2π] rad")


class TerrainFeature(Table):
    """A ``[[terrain.features]]`` kind. Adding one is one subclass below: its ``kind`` literal, its keys (the keyword
    arguments of its builder) and ``builder``, the name of the ``tracksim.physics.terrain`` function that adds it to
    a terrain; the :data:`Feature` union collects every subclass."""

    #: The ``tracksim.physics.terrain`` function ``f(terrain, **keys) -> Terrain`` of this kind.
    builder: ClassVar[str]

    def apply(self, terrain: Any) -> Any:
        """``terrain`` (a ``tracksim.physics.terrain.Terrain``) with this feature added."""
        from tracksim.physics import terrain as terrain_module

        return getattr(terrain_module, self.builder)(terrain, **self.model_dump(exclude={"kind"}, exclude_none=True))


class Slope(TerrainFeature):
    """A ramp rising at angle_rad along direction_rad from start_x_m (to a plateau at end_x_m)."""

    builder = "with_slope"
    kind: Literal["slope"] = "slope"
    """Feature kind: a ramp (``tracksim.physics.terrain.with_slope``)."""
    angle_rad: real("(-π/2, π/2) rad")
    """Ramp angle [rad]; negative descends."""
    start_x_m: Coordinate
    """Start of the ramp along the direction [m]."""
    end_x_m: Coordinate | None = None
    """End of the ramp along the direction [m] (> start_x_m); unset = a ramp to the edge."""
    direction_rad: Direction = 0.0
    """Uphill direction from the world x axis [rad]."""

    @model_validator(mode="after")
    def _ends_after_start(self) -> "Slope":
        if self.end_x_m is not None and not self.end_x_m > self.start_x_m:
            raise rule_error("end_x_m", self.end_x_m, f"must be > start_x_m = {self.start_x_m}")
        return self


class Step(TerrainFeature):
    """A step of height_m where the coordinate along direction_rad reaches x_m."""

    builder = "with_step"
    kind: Literal["step"] = "step"
    """Feature kind: a step (``tracksim.physics.terrain.with_step``)."""
    height_m: Height
    """Step height [m]; negative steps down."""
    x_m: Coordinate
    """Step position along the direction [m]."""
    direction_rad: Direction = 0.0
    """Direction in which the step is climbed, from the world x axis [rad]."""
    transition_m: real("[0, 1e3] m") = 0.0
    """Width of a raised-cosine transition [m]; 0 = across one grid cell."""


class Bump(TerrainFeature):
    """A smooth round bump (raised cosine, zero slope at the rim)."""

    builder = "with_bump"
    kind: Literal["bump"] = "bump"
    """Feature kind: a bump (``tracksim.physics.terrain.with_bump``)."""
    height_m: Height
    """Bump height [m]; negative makes a dip."""
    center_xy_m: XY
    """Bump centre (x, y) [m]."""
    radius_m: Length
    """Footprint radius [m]."""


class Trench(TerrainFeature):
    """A straight ditch with a raised-cosine cross-section, crossed when driving along direction_rad."""

    builder = "with_trench"
    kind: Literal["trench"] = "trench"
    """Feature kind: a ditch (``tracksim.physics.terrain.with_trench``)."""
    depth_m: real("[0, 100] m")
    """Depth at the centre line [m]."""
    x_m: Coordinate
    """Centre line position along the direction [m]."""
    width_m: Length
    """Full width at the top [m]."""
    direction_rad: Direction = 0.0
    """Crossing direction from the world x axis [rad]."""


class Pad(TerrainFeature):
    """A level disc (e.g. the start area), blending back to the terrain over a ring of width blend_m."""

    builder = "with_flat_pad"
    kind: Literal["pad"] = "pad"
    """Feature kind: a level pad (``tracksim.physics.terrain.with_flat_pad``)."""
    center_xy_m: XY
    """Pad centre (x, y) [m]."""
    radius_m: Length
    """Radius of the level disc [m]."""
    blend_m: real("[0, 1e3] m") = 1.0
    """Width of the ring over which the pad blends into the terrain [m]."""
    height_m: Height | None = None
    """Pad height [m]; unset = the terrain height at the centre."""


Feature = tagged(*TerrainFeature.__subclasses__(), selector="kind")


class RegionShape(Table):
    """A ``[[terrain.regions]]`` shape. Adding one is one subclass below: its ``shape`` literal, its keys (the fields
    of its region class) and ``region_class``, the name of the ``tracksim.physics.terrain`` class with a
    ``mask(x, y)``; the :data:`Region` union collects every subclass."""

    #: The ``tracksim.physics.terrain`` region class of this shape, built from the keys.
    region_class: ClassVar[str]

    def region(self) -> Any:
        """The ``tracksim.physics.terrain`` region object (``material`` and a ``mask(x, y)``) of this table."""
        from tracksim.physics import terrain as terrain_module

        return getattr(terrain_module, self.region_class)(**self.model_dump(exclude={"shape"}))


class HalfPlane(RegionShape):
    """Material on the side of a line: (p − point_xy_m)·(cos direction_rad, sin direction_rad) ≥ 0."""

    region_class = "HalfPlane"
    shape: Literal["half_plane"] = "half_plane"
    """Region shape: a half plane."""
    material: MaterialName
    """Material painted in the region."""
    point_xy_m: XY
    """A point (x, y) on the boundary line [m]."""
    direction_rad: Direction = 0.0
    """Direction pointing into the region, from the world x axis [rad] (0: the side towards +x)."""


class Rectangle(RegionShape):
    """Material in the axis-aligned rectangle min_xy_m ≤ (x, y) ≤ max_xy_m."""

    region_class = "Rectangle"
    shape: Literal["rectangle"] = "rectangle"
    """Region shape: an axis-aligned rectangle."""
    material: MaterialName
    """Material painted in the region."""
    min_xy_m: XY
    """Lower corner (x, y) [m]."""
    max_xy_m: XY
    """Upper corner (x, y) [m], > min_xy_m on both axes."""

    @model_validator(mode="after")
    def _ordered(self) -> "Rectangle":
        if not (self.max_xy_m[0] > self.min_xy_m[0] and self.max_xy_m[1] > self.min_xy_m[1]):
            raise rule_error("max_xy_m", list(self.max_xy_m),
                             f"must be > min_xy_m = {list(self.min_xy_m)} on both axes")
        return self


class Disc(RegionShape):
    """Material within radius_m of center_xy_m."""

    region_class = "Disc"
    shape: Literal["disc"] = "disc"
    """Region shape: a disc."""
    material: MaterialName
    """Material painted in the region."""
    center_xy_m: XY
    """Centre (x, y) [m]."""
    radius_m: Length
    """Radius [m]."""


Region = tagged(*RegionShape.__subclasses__(), selector="shape")


class Roughness(Table):
    """Vehicle-scale roughness of ISO 8608 class A–H added to the base surface (``tracksim.physics.terrain``,
    ``with_iso8608_roughness``), before the features: a levelled start pad stays level.

    ISO 8608 classifies road profiles by G_d(n0), the displacement PSD at n0 = 0.1 cycles/m (class A 16·10⁻⁶ m³,
    ×4 per class). Off-road ground sits in its upper classes: D–E for a levelled sand test area, F–G for driven-over,
    uneven sand, H for rough tracks (reasoning; ISO 8608 itself covers roads).
    """

    iso8608_class: Literal["A", "B", "C", "D", "E", "F", "G", "H"]
    """ISO 8608 roughness class."""
    longest_wavelength_m: real("(0, 1e3] m") = 5.0
    """Longest wavelength kept [m]: longer ones are the course's shape (the fBm base), not vehicle-scale roughness."""


class SoilVariation(Table):
    """Spatially varying soil (``tracksim.physics.soil_variation``): lognormal random fields that multiply each
    material's friction μ and motion resistance f_r, with a squared-exponential correlation of length ℓ.

    Plausible (sources in ``tracksim.physics.soil_variation``): friction CV 0.03–0.10 (Phoon & Kulhawy 1999),
    resistance CV 0.1–0.3, ℓ 2–20 m. Drawn once per scenario from the root seed: every run drives over the same patches.
    """

    friction_cv: real("[0, 1]") = 0.0
    """Coefficient of variation of the friction factor [-]; 0 = uniform."""
    resistance_cv: real("[0, 1]") = 0.0
    """Coefficient of variation of the motion-resistance factor [-]; 0 = uniform."""
    correlation_length_m: real("[0.1, 1000] m") = 5.0
    """Correlation length ℓ [m]: the fields' correlation is 1/e at distance ℓ."""
    cell_m: real("[0.01, 500] m") = 0.5
    """Grid spacing of the fields [m]; at most ℓ/2, so that ℓ is resolved."""

    @model_validator(mode="after")
    def _cell_resolves_the_correlation(self) -> "SoilVariation":
        if self.cell_m > 0.5 * self.correlation_length_m:
            raise rule_error("cell_m", self.cell_m, f"must be ≤ correlation_length_m / 2 = "
                                                    f"{0.5 * self.correlation_length_m:g} m")
        return self


class _TerrainBase(Table):
    half_size_m: per_axis(Length) = 50.0
    """Half extent [m]: one number, or [x, y]; the terrain is centred on the world origin."""
    material_resolution: MaterialCounts | None = None
    """Material cells per axis, a number or [n_x, n_y]; unset = 1×1 without regions, else the height grid's."""
    features: tuple[Feature, ...] = ()
    """Shape primitives ([[terrain.features]]), added to the heights in order."""
    regions: tuple[Region, ...] = ()
    """Material regions ([[terrain.regions]]), painted over the base material in order (later ones win)."""
    roughness: Roughness | None = None
    """ISO 8608 roughness added to the base surface ([terrain.roughness]); unset = none."""
    soil_variation: SoilVariation | None = None
    """Random fields of the soil's friction and motion resistance ([terrain.soil_variation]); unset = uniform."""


class FlatTerrain(_TerrainBase):
    """Level ground at z = 0 (``tracksim.physics.terrain.flat``)."""

    kind: Literal["flat"] = "flat"
    """Terrain kind: level ground."""
    resolution: HeightCounts = 64
    """Height vertices per axis, a number or [n_x, n_y]."""
    material: MaterialName = "concrete"
    """Base material everywhere before the regions."""


class FractalTerrain(_TerrainBase):
    """Seeded spectral fractal heights with a dominant wavelength (``tracksim.physics.terrain.fractal``)."""

    kind: Literal["fractal"] = "fractal"
    """Terrain kind: fractal (fractional Brownian) heights from the scenario seed."""
    resolution: HeightCounts = 256
    """Height vertices per axis, a number or [n_x, n_y]."""
    material: MaterialName = "dry-sand"
    """Base material everywhere before the regions."""
    amplitude_m: real("[0, 100] m")
    """Equivalent sinusoid amplitude [m]: RMS height × √2."""
    wavelength_m: real("(0, 1e4] m")
    """Dominant (and longest) wavelength [m], between two grid cells and the grid's longer side."""
    roughness_beta: real("(1, 6]") = 2.4
    """Spectral exponent β of the PSD f^(−β) [-]; larger is smoother (2.2 rough, 2.6–3.0 rolling)."""

    @model_validator(mode="after")
    def _wavelength_fits_the_grid(self) -> "FractalTerrain":
        (half_x, half_y), (n_x, n_y) = _pair(self.half_size_m), _pair(self.resolution)
        dx, dy = 2 * half_x / (n_x - 1), 2 * half_y / (n_y - 1)
        low, high = 2.0 * max(dx, dy), max(n_x * dx, n_y * dy)  # Nyquist to the grid's FFT period
        if not low <= self.wavelength_m <= high:
            raise rule_error("wavelength_m", self.wavelength_m, f"must be in [{low:g}, {high:g}] m on this grid "
                                                                "(two cells to the grid's longer side)")
        return self


def _pair(value: Any) -> tuple[Any, Any]:
    return tuple(value) if isinstance(value, tuple) else (value, value)  # type: ignore[return-value]


Terrain = tagged(FlatTerrain, FractalTerrain, selector="kind")

# ---------------------------------------------------------------------------------------------------------------
# [materials.<name>]: changes to tracksim.physics.materials.MATERIALS
# ---------------------------------------------------------------------------------------------------------------


class MaterialChanges(Table):
    """Properties of one material that the scenario changes (unset keys keep the registry's value)."""

    friction: real("[0, 3]") | None = None
    """Coulomb friction coefficient μ of track on ground [-]."""
    motion_resistance: real("[0, 1]") | None = None
    """Motion resistance coefficient f_r [-] (resistance force / normal load)."""
    janosi_k_m: real("[1e-5, 1] m") | None = None
    """Janosi–Hanamoto shear deformation modulus K [m]."""
    internal_friction_rad: real("[0, π/2] rad") | None = None
    """Soil internal friction angle φ [rad] (informative)."""
    cohesion_pa: real("[0, 1e6] Pa") | None = None
    """Soil cohesion c [Pa]."""


Materials = create_model(
    "Materials", __base__=Table, __module__=__name__,
    __doc__="Changes to the materials of tracksim.physics.materials, by name.",
    **{re.sub(r"\W", "_", name): (MaterialChanges | None, Field(None, alias=name, description=m.source or name))
       for name, m in MATERIALS.items()})
Materials.unknown_key = "unknown material"

# ---------------------------------------------------------------------------------------------------------------
# [path]
# ---------------------------------------------------------------------------------------------------------------


class StraightSegment(Table):
    """A straight piece of a segments path."""

    length_m: real(f"(0, {MAX_PATH_LENGTH_M:g}] m")
    """Length [m]."""


class ArcSegment(Table):
    """An arc of a segments path; angle_rad > 0 turns left."""

    radius_m: real("(0, 1e4] m")
    """Radius [m]."""
    angle_rad: real("[-20π, 20π] rad")
    """Turned angle [rad], non-zero; > 0 turns left."""

    @model_validator(mode="after")
    def _turns(self) -> "ArcSegment":
        if self.angle_rad == 0.0:
            raise rule_error("angle_rad", self.angle_rad, "must be non-zero")
        return self


def _segment_kind(value: Any) -> str | None:
    if isinstance(value, dict):
        return "straight" if "length_m" in value else "arc" if "radius_m" in value or "angle_rad" in value else None
    return "straight" if isinstance(value, StraightSegment) else "arc" if isinstance(value, ArcSegment) else None


Segment = Annotated[
    Union[Annotated[StraightSegment, Tag("straight")], Annotated[ArcSegment, Tag("arc")]],  # noqa: UP007
    Discriminator(_segment_kind, custom_error_type="segment",
                  custom_error_message="a segment needs length_m (a straight) or radius_m and angle_rad (an arc)"),
]


class PathShape(Table):
    """A ``[path]`` shape. Adding one is one subclass below: its ``shape`` literal, its keys and :meth:`course`; the
    :data:`Path` union collects every subclass."""

    def course(self, waypoints: tuple[tuple[float, float], ...] | None = None) -> Any:
        """The ``tracksim.core.paths.Course`` of this table; ``waypoints`` are the points the loader read for it
        (the ``waypoints`` shape's file or inline points), else None."""
        raise NotImplementedError(f"path shape {self.shape!r} builds no course")  # type: ignore[attr-defined]


class Straight(PathShape):
    """A straight line."""

    shape: Literal["straight"] = "straight"
    """Path shape: a straight line."""
    length_m: real(f"(0, {MAX_PATH_LENGTH_M:g}] m") = 30.0
    """Length [m]."""
    start: Pose = (0.0, 0.0, 0.0)
    """Start pose [x_m, y_m, yaw_rad]."""

    def course(self, waypoints: Any = None) -> Any:
        from tracksim.core.paths import Course

        return Course.straight(self.length_m, start=self.start)


class Circle(PathShape):
    """A circle (or several turns of it)."""

    shape: Literal["circle"] = "circle"
    """Path shape: a circle."""
    radius_m: real("(0, 1e4] m") = 10.0
    """Radius [m]."""
    turns: real("(0, 100]") = 1.0
    """Number of turns [-]."""
    left: Boolean = True
    """Turn left (counter-clockwise)."""
    start: Pose = (0.0, 0.0, 0.0)
    """Start pose [x_m, y_m, yaw_rad]."""

    @model_validator(mode="after")
    def _not_too_long(self) -> "Circle":
        total = 2.0 * math.pi * self.radius_m * self.turns
        if total > MAX_PATH_LENGTH_M:
            raise rule_error("turns", self.turns, f"with radius_m = {self.radius_m:g} the circle is {total:.0f} m "
                                                  f"long; at most {MAX_PATH_LENGTH_M:g} m")
        return self

    def course(self, waypoints: Any = None) -> Any:
        from tracksim.core.paths import Course

        return Course.circle(self.radius_m, start=self.start, turns=self.turns, left=self.left)


class Segments(PathShape):
    """Straights and arcs joined in order."""

    shape: Literal["segments"] = "segments"
    """Path shape: straights ({length_m}) and arcs ({radius_m, angle_rad}) in order."""
    segments: Annotated[tuple[Segment, ...], Field(min_length=1)]
    """The pieces: {length_m = …} for a straight, {radius_m = …, angle_rad = …} for an arc."""
    start: Pose = (0.0, 0.0, 0.0)
    """Start pose [x_m, y_m, yaw_rad]."""

    @model_validator(mode="after")
    def _not_too_long(self) -> "Segments":
        total = sum(s.length_m if isinstance(s, StraightSegment) else s.radius_m * abs(s.angle_rad)
                    for s in self.segments)
        if total > MAX_PATH_LENGTH_M:
            raise rule_error("segments", [s.model_dump() for s in self.segments],
                             f"the segments add up to {total:.0f} m; at most {MAX_PATH_LENGTH_M:g} m")
        return self

    def course(self, waypoints: Any = None) -> Any:
        from tracksim.core import paths

        pieces = [paths.Straight(s.length_m) if isinstance(s, StraightSegment) else paths.Arc(s.radius_m, s.angle_rad)
                  for s in self.segments]
        return paths.Course.from_segments(pieces, start=self.start)


class Figure3(PathShape):
    """The paper's Fig. 3 course (Table 3), as reconstructed in ``tracksim.core.figure3``."""

    shape: Literal["figure3"] = "figure3"
    """Path shape: the Fig. 3 course."""
    variant: Literal[tuple(FIGURE3_PATHS)] | None = None  # type: ignore[valid-type]
    """Which reconstruction of the Fig. 3 course; unset = the one of the default Table 3 reconstruction."""

    def course(self, waypoints: Any = None) -> Any:
        return FIGURE3_PATHS[self.variant or DEFAULT_FIGURE3_PATH]()


class Curved(PathShape):
    """A curved course like the paper's Fig. 9 (``tracksim.core.paths.curved_course``), starting at x = −40 m."""

    shape: Literal["curved"] = "curved"
    """Path shape: the Fig. 9-like course."""

    def course(self, waypoints: Any = None) -> Any:
        from tracksim.core.paths import curved_course

        return curved_course()


def check_waypoints(points: Any) -> str | None:
    """What is wrong with waypoints (x [m], y [m]) for a path within memory, or None."""
    xy = [(float(x), float(y)) for x, y in points]
    if not any(math.hypot(x - xy[0][0], y - xy[0][1]) > DISTINCT_POINT_TOLERANCE_M for x, y in xy):
        return f"a path needs at least two distinct points (got {min(len(xy), 1)})"
    for i, (x, y) in enumerate(xy):
        if max(abs(x), abs(y)) > MAX_COORDINATE_M:
            return f"waypoint {i} = ({x:g}, {y:g}) m: x and y must be in [-1e7, 1e7] m"
    length = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(xy, xy[1:], strict=False))
    if length > MAX_PATH_LENGTH_M:
        return f"the waypoints span {length:.0f} m; at most {MAX_PATH_LENGTH_M:g} m"
    return None


class Waypoints(PathShape):
    """A path through waypoints, from a CSV file or inline."""

    shape: Literal["waypoints"] = "waypoints"
    """Path shape: through waypoints (exactly one of file or points)."""
    file: Text | None = None
    """CSV of the waypoints, relative to the scenario file: an optional header row, then columns x_m, y_m."""
    points: tuple[tuple[real(), real()], ...] | None = None
    """Inline waypoints [[x_m, y_m], …]."""
    smooth: Boolean = True
    """Interpolate with a cubic spline (else straight segments)."""
    spacing_m: real("(0, 1] m") = 0.05
    """Sample spacing of the interpolated path [m]."""

    @model_validator(mode="after")
    def _one_source(self) -> "Waypoints":
        if (self.file is None) == (self.points is None):
            raise rule_error("", dict(self.model_dump(exclude_none=True)), "waypoints need exactly one of 'file' or "
                                                                           "'points'")
        if self.points is not None:
            problem = check_waypoints(self.points) if self.points else "a path needs at least two distinct points " \
                                                                       "(got 0)"
            if problem:
                raise rule_error("points", [list(p) for p in self.points], problem)
        return self

    def course(self, waypoints: Any = None) -> Any:
        import numpy as np

        from tracksim.core.paths import Course

        points = self.points if waypoints is None else waypoints
        return Course.from_waypoints(np.asarray(points, dtype=float), smooth=self.smooth, spacing_m=self.spacing_m)


Path = tagged(*PathShape.__subclasses__(), selector="shape")

# ---------------------------------------------------------------------------------------------------------------
# [initial], [sensors], [control], [stop], [metrics]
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


class Sensors(Table):
    """The navigation sensor (``tracksim.core.sensors.NavSensor``): GNSS/INS-like pose samples, gyro, encoders."""

    rate_hz: real("(0, 1e4] Hz") = 50.0
    """Pose sample rate [Hz]; a faster control loop holds the last pose."""
    position_noise_m: real("[0, 100] m") = 0.01
    """σ of the x and y noise [m]."""
    yaw_noise_rad: real("[0, π] rad") = math.radians(1.0)
    """σ of the heading noise [rad]."""
    yaw_rate_noise_radps: real("[0, 10] rad/s") = 0.0
    """σ of the gyro noise [rad/s]."""
    latency_s: real("[0, 10] s") = 0.0
    """Delay from sampling to delivery [s]."""
    dropout_probability: real("[0, 1)") = 0.0
    """Probability that a pose sample is lost [-]."""
    track_speed_source: Literal["measured", "none"] = "measured"
    """"measured" (encoders report the actual belt speeds) or "none"."""
    track_speed_noise_mps: real("[0, 10] m/s") = 0.0
    """σ of the encoder noise [m/s]."""
    noise: Boolean = True
    """false makes every measurement exact (the paper's deterministic simulation)."""
    position_error_sigma_m: real("[0, 100] m") = 0.0
    """Stationary σ of the Gauss–Markov position error per axis [m] (0: off)."""
    position_error_correlation_s: real("(0, 1e5] s") = 60.0
    """Correlation time τ of the position error [s]."""
    heading_bias_sigma_rad: real("[0, π] rad") = 0.0
    """σ of the constant per-run heading bias [rad] (0: off)."""
    heading_drift_sigma_rad: real("[0, π] rad") = 0.0
    """Stationary σ of the Gauss–Markov heading drift [rad] (0: off)."""
    heading_drift_correlation_s: real("(0, 1e5] s") = 120.0
    """Correlation time of the heading drift [s]."""
    outage_rate_hz: real("[0, 100] Hz") = 0.0
    """Expected number of GNSS outages per second [1/s] (0: off)."""
    outage_mean_duration_s: real("(0, 1e4] s") = 1.0
    """Mean outage length [s]."""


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


def _attribute_docs(cls: type) -> dict[str, str]:
    """``name: text`` of the "Attributes:" section of a class docstring (continuation lines joined)."""
    docs: dict[str, str] = {}
    doc = inspect.getdoc(cls) or ""
    if "Attributes:" not in doc:
        return docs
    name = None
    for line in doc.split("Attributes:", 1)[1].splitlines():
        match = re.match(r"\s{4}(\w+): (.*)", line)
        if match:
            name, docs[match.group(1)] = match.group(1), match.group(2)
        elif name and line.startswith(" " * 8):
            docs[name] += " " + line.strip()
        elif line.strip():
            break
    return docs


def _parameter_type(f: dataclasses.Field) -> Any:
    """The pydantic type of a controller parameter from its dataclass field's declaration."""
    choices, interval = choices_of(f), interval_of(f)
    if choices is not None:
        return Literal[choices]
    return real(interval)


def _controller_table(name: str) -> type[Table]:
    fields: dict[str, Any] = {
        "preset": (Literal[tuple(controllers.PRESETS)], Field(description="Parameter preset (paper Appendix A).")),
    }
    for key, f in controllers.parameter_fields(name):
        owner = controllers.parameter_class(name, key)
        description = _attribute_docs(owner).get(f.name, "") + " Unset = the preset's value."
        fields[key] = (_parameter_type(f) | None, Field(None, description=description.strip()))

    def _checked(self: Table) -> Table:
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
                         __validators__={"_checked": model_validator(mode="after")(_checked)}, **fields)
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


def _controllers_table() -> type[Table]:
    def _at_least_one(self: Table) -> Table:
        if not self.model_fields_set:
            raise rule_error("", NO_VALUE, "at least one [controllers.<name>] table is needed")
        return self

    return create_model(
        "Controllers", __base__=_ControllersTable, __module__=__name__,
        __doc__="The controllers to run, one [controllers.<name>] table each, run in the order written: a built-in "
                "(a preset plus parameter overrides) or any other name (a plug-in controller: class = \"module:Class\" "
                "and its constructor's keyword arguments).",
        __validators__={"_at_least_one": model_validator(mode="after")(_at_least_one)},
        **{name: (_controller_table(name) | None, Field(None, description=f"Controller {name!r}."))
           for name in controllers.CONTROLLER_NAMES})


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
    terrain: Terrain | None = None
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
