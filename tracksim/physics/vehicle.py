"""The THEMIS-like tracked vehicle and its arena, built with ``dm_control.mjcf`` from one parameter set.

Model: a rigid chassis on a free joint carries, per track, a row of
``stations_per_track`` suspended contact stations (vertical slide joint with a spring-damper, a small sphere pad)
plus a front and a rear roller (idler/sprocket, cylinders raised ``roller_clearance_m`` above flat ground). The
belt is not a body: the pads' surface moves with MuJoCo's ``geom/surfacevel`` (linear, −V along body x: the belt
bottom runs backwards) and the rollers' with angular surfacevel (−V/r about their local z, which is −y_body).
Slip therefore comes from the contact constraints alone; there is no ICR, steering-efficiency or slip parameter.

The parameter set lives in ``models/themis/params.toml``; ``models/themis/README.md`` derives every number.

Naming (after attachment under the ``themis`` namescope): ``themis/chassis``, ``themis/pad_L0`` …
``themis/pad_R7``, ``themis/susp_L0`` …, ``themis/roller_fL``/``roller_rL``/``roller_fR``/``roller_rR``;
the ground geom is ``ground`` (a plane, or a heightfield ``terrain``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np
from dm_control import mjcf

from tracksim.physics.drive import DriveParams
from tracksim.physics.vehicle_file import VehicleFile

if TYPE_CHECKING:
    from tracksim.physics.terrain import Terrain

GRAVITY_MPS2 = 9.81
#: Ground speed at which a pad carrying the nominal load at f = 1 reaches its full motion resistance [m/s]
#: (the saturation speed of the resistance damper is f times this).
RESISTANCE_SATURATION_MPS = 0.01
#: The vehicle model's files: ``models/themis`` of the repository, installed as package data of ``tracksim.models``
#: (a directory on disk in an editable and in a wheel install alike).
MODEL_DIR = Path(cast("os.PathLike[str]", resources.files("tracksim.models"))) / "themis"
DEFAULT_PARAMS_FILE = MODEL_DIR / "params.toml"
VEHICLE_NAMESCOPE = "themis"

# Collision filter: vehicle geoms collide only with the ground, never with each other.
_VEHICLE_CONTYPE, _VEHICLE_CONAFFINITY = 2, 1
_GROUND_CONTYPE, _GROUND_CONAFFINITY = 1, 2


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class VehicleParams:
    """Geometry, mass and drive of a tracked vehicle (SI units; see ``models/themis/README.md``).

    Attributes:
        name: Parameter-set name.
        gauge_m: Track gauge, centre to centre [m].
        total_mass_kg: Vehicle mass including the station (pad) masses [kg].
        com_height_m: Centre of mass above flat ground at rest [m]; the chassis frame origin is the CoM.
        com_x_m: CoM ahead of the middle of the contact patch [m].
        hull_length_m, hull_width_m, hull_height_m: Hull box [m] (visual; the collision hull is as long as the
            track assembly).
        inertia_kgm2: Principal inertia (I_xx, I_yy, I_zz) of the whole vehicle about its CoM [kg m²].
        contact_length_m: Track ground-contact length [m]; the stations sit at the centres of equal segments.
        track_width_m: Track (belt) width [m]; sets the roller length.
        stations_per_track: Number of suspended contact stations per track.
        pad_radius_m, pad_mass_kg: Contact pad sphere radius [m] and the station's unsprung mass [kg].
        roller_radius_m, roller_clearance_m, roller_x_m: Idler/sprocket radius, height above flat ground at rest
            and longitudinal position ±x [m].
        static_deflection_m: Station spring deflection under the static load [m].
        damping_ratio: Station damping ratio against the sprung mass per station [-].
        travel_m: Station travel ± [m].
        drive: Track drive limits and lag.
        solref: Contact (timeconst [s], dampratio [-]).
        solimp: Contact impedance (d0, dwidth, width [m]).
        track_resistance: The track's internal/rolling resistance over load [-], used on deformable soil, where
            the soil's own resistance comes from the terrain state (on rigid ground the material's calibrated f_r
            carries the whole motion resistance).
        source_file: The parameter file it was read from (copied into a run's directory), or None.
    """

    name: str
    gauge_m: float
    total_mass_kg: float
    com_height_m: float
    com_x_m: float
    hull_length_m: float
    hull_width_m: float
    hull_height_m: float
    inertia_kgm2: tuple[float, float, float]
    contact_length_m: float
    track_width_m: float
    stations_per_track: int
    pad_radius_m: float
    pad_mass_kg: float
    roller_radius_m: float
    roller_clearance_m: float
    roller_x_m: float
    static_deflection_m: float
    damping_ratio: float
    travel_m: float
    drive: DriveParams = field(default_factory=DriveParams)
    solref: tuple[float, float] = (0.02, 1.0)
    solimp: tuple[float, float, float] = (0.0, 0.95, 0.001)
    track_resistance: float = 0.03
    source_file: str | None = None

    @property
    def hull_z_extent_m(self) -> tuple[float, float]:
        """(bottom, top) of the hull boxes relative to the chassis origin (the CoM) [m]: from the roller tops
        to the overall height."""
        return (-self.com_height_m + 2.0 * self.roller_radius_m + self.roller_clearance_m,
                -self.com_height_m + self.hull_height_m)

    def __post_init__(self) -> None:
        for name in ("gauge_m", "total_mass_kg", "com_height_m", "hull_length_m", "hull_width_m", "hull_height_m",
                     "contact_length_m", "track_width_m", "pad_radius_m", "pad_mass_kg", "roller_radius_m",
                     "static_deflection_m", "damping_ratio", "travel_m"):
            _positive(name, float(getattr(self, name)))
        if any(not (math.isfinite(i) and i > 0) for i in self.inertia_kgm2) or len(self.inertia_kgm2) != 3:
            raise ValueError(f"inertia_kgm2 must be three finite numbers > 0, got {self.inertia_kgm2!r}")
        if not (2 <= self.stations_per_track <= 20):
            raise ValueError(f"stations_per_track must be in [2, 20], got {self.stations_per_track!r}")
        if self.pad_radius_m >= 0.5 * self.station_pitch_m:
            raise ValueError(f"pad_radius_m={self.pad_radius_m} must be < half the station pitch "
                             f"{0.5 * self.station_pitch_m:.3f} m (pads would overlap)")
        if self.pad_radius_m >= self.com_height_m:
            raise ValueError(f"pad_radius_m={self.pad_radius_m} must be < com_height_m={self.com_height_m}")
        if self.roller_clearance_m < 0.0:
            raise ValueError(f"roller_clearance_m must be >= 0, got {self.roller_clearance_m!r}")
        if abs(self.com_x_m) >= 0.5 * self.contact_length_m:
            raise ValueError(f"com_x_m={self.com_x_m} must lie inside the contact patch ±{0.5 * self.contact_length_m}")
        if self.sprung_mass_kg <= 0.0:
            raise ValueError("total_mass_kg must exceed the pad masses (2 * stations_per_track * pad_mass_kg)")

    @property
    def n_pads(self) -> int:
        """Number of contact stations on both tracks."""
        return 2 * self.stations_per_track

    @property
    def station_pitch_m(self) -> float:
        """Distance between neighbouring stations [m]."""
        return self.contact_length_m / self.stations_per_track

    @property
    def station_x_m(self) -> np.ndarray:
        """Station x in the chassis frame, rear to front [m] (centres of equal contact segments)."""
        n = self.stations_per_track
        return -self.com_x_m + self.station_pitch_m * (np.arange(n) + 0.5) - 0.5 * self.contact_length_m

    @property
    def sprung_mass_kg(self) -> float:
        """Chassis mass (total minus pads) [kg]."""
        return self.total_mass_kg - self.n_pads * self.pad_mass_kg

    @property
    def station_stiffness_npm(self) -> float:
        """Station spring stiffness for ``static_deflection_m`` under the sprung weight share [N/m]."""
        return self.sprung_mass_kg * GRAVITY_MPS2 / self.n_pads / self.static_deflection_m

    @property
    def station_damping_nspm(self) -> float:
        """Station damping 2ζ√(k m_sprung/n) [N s/m]."""
        return 2.0 * self.damping_ratio * math.sqrt(self.station_stiffness_npm * self.sprung_mass_kg / self.n_pads)


def params_from_file(spec: VehicleFile, name: str, source_file: str | Path | None = None) -> VehicleParams:
    """The runtime parameters of a validated vehicle file (``name`` if the file sets none; ``source_file``
    recorded for the run directory)."""
    body, track, susp, drive, contact = spec.body, spec.track, spec.suspension, spec.drive, spec.contact
    return VehicleParams(
        name=spec.name or name, gauge_m=body.gauge_m, total_mass_kg=body.total_mass_kg,
        com_height_m=body.com_height_m, com_x_m=body.com_x_m, hull_length_m=body.hull_length_m,
        hull_width_m=body.hull_width_m, hull_height_m=body.hull_height_m, inertia_kgm2=spec.inertia_kgm2,
        contact_length_m=track.contact_length_m, track_width_m=track.track_width_m,
        stations_per_track=track.stations_per_track, pad_radius_m=track.pad_radius_m,
        pad_mass_kg=track.pad_mass_kg, roller_radius_m=track.roller_radius_m,
        roller_clearance_m=track.roller_clearance_m, roller_x_m=track.roller_x_m,
        static_deflection_m=susp.static_deflection_m, damping_ratio=susp.damping_ratio, travel_m=susp.travel_m,
        drive=DriveParams(max_speed_mps=drive.max_track_speed_mps, max_accel_mps2=drive.max_track_accel_mps2,
                          time_constant_s=drive.time_constant_s,
                          max_force_n=math.inf if drive.max_track_force_n is None else drive.max_track_force_n,
                          belt_mass_kg=(DriveParams.belt_mass_kg if drive.belt_mass_kg is None
                                        else drive.belt_mass_kg)),
        solref=(contact.solref_timeconst_s, contact.solref_dampratio), solimp=tuple(contact.solimp),
        track_resistance=track.track_resistance, source_file=None if source_file is None else str(source_file))


def load_params(path: str | Path = DEFAULT_PARAMS_FILE) -> VehicleParams:
    """Read a vehicle parameter file (:class:`tracksim.physics.vehicle_file.VehicleFile`: strict keys, ranges,
    derived inertia).

    Raises:
        OSError, tomllib.TOMLDecodeError, pydantic.ValidationError: an unreadable, invalid or out-of-range file.
    """
    import tomllib

    with open(path, "rb") as f:
        raw = tomllib.load(f)
    return params_from_file(VehicleFile.model_validate(raw), Path(path).stem, path)


#: The THEMIS-like parameter set of ``models/themis/params.toml``.
THEMIS = load_params()

SIDES = ("L", "R")


def pad_names(params: VehicleParams) -> list[str]:
    """Pad geom names (without namescope), left track rear to front, then right."""
    return [f"pad_{s}{i}" for s in SIDES for i in range(params.stations_per_track)]


def build_vehicle(params: VehicleParams = THEMIS) -> mjcf.RootElement:
    """The vehicle alone (no free joint: the arena attaches it with one)."""
    veh = mjcf.RootElement(model=VEHICLE_NAMESCOPE)
    veh.compiler.angle = "radian"
    veh.compiler.autolimits = True
    solimp = list(params.solimp)
    solref = list(params.solref)
    station = veh.default.add("default", dclass="station")
    station.joint.set_attributes(
        type="slide", axis=[0, 0, 1], range=[-params.travel_m, params.travel_m],
        stiffness=params.station_stiffness_npm, damping=params.station_damping_nspm,
        springref=-params.static_deflection_m, armature=1.0)
    track_geom = veh.default.add("default", dclass="track")
    # priority=1: the pad's friction (set per step from the material under it) wins over the ground's.
    track_geom.geom.set_attributes(condim=3, priority=1, solref=solref, solimp=solimp,
                                   contype=_VEHICLE_CONTYPE, conaffinity=_VEHICLE_CONAFFINITY,
                                   friction=[0.8, 0.005, 0.0001], rgba=[0.15, 0.15, 0.15, 1])

    chassis = veh.worldbody.add("body", name="chassis")
    chassis.add("inertial", pos=[0, 0, 0], mass=params.sprung_mass_kg, diaginertia=list(params.inertia_kgm2))
    hull_bottom, hull_top = params.hull_z_extent_m
    chassis.add("geom", name="hull", type="box", contype=0, conaffinity=0, group=1, mass=0,
                size=[0.5 * params.hull_length_m, 0.5 * params.hull_width_m, 0.5 * (hull_top - hull_bottom)],
                pos=[0, 0, 0.5 * (hull_top + hull_bottom)], rgba=[0.30, 0.38, 0.25, 1])
    # Collision hull: the body above the tracks, from the roller tops to the top, as long as the track assembly
    # (its front face flush with the idler's), so a step or obstacle higher than the idler meets the hull (not
    # driven) instead of the belt, and nothing passes through the vehicle. Friction: the material under it.
    collision_half_length = max(0.5 * params.hull_length_m, params.roller_x_m + params.roller_radius_m)
    chassis.add("geom", name="hull_collision", dclass="track", type="box", group=3, mass=0,
                size=[collision_half_length, 0.5 * params.hull_width_m, 0.5 * (hull_top - hull_bottom)],
                pos=[-params.com_x_m, 0, 0.5 * (hull_top + hull_bottom)], rgba=[0.30, 0.38, 0.25, 0.3])
    chassis.add("site", name="imu", pos=[0, 0, 0])
    half_gauge = 0.5 * params.gauge_m
    roller_z = -params.com_height_m + params.roller_radius_m + params.roller_clearance_m
    pad_z = -params.com_height_m + params.pad_radius_m
    # Rotation +90° about x: the cylinder axis (local z) points along −y_body (as in MuJoCo's treadmill.xml).
    roller_quat = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0, 0]
    for side, y in zip(SIDES, (half_gauge, -half_gauge), strict=True):
        for end, x in (("f", params.roller_x_m - params.com_x_m), ("r", -params.roller_x_m - params.com_x_m)):
            chassis.add("geom", name=f"roller_{end}{side}", dclass="track", type="cylinder",
                        size=[params.roller_radius_m, 0.5 * params.track_width_m], pos=[x, y, roller_z],
                        quat=roller_quat, mass=0, surfacevel=[0, 0, 0, 0, 0, 0], rgba=[0.35, 0.35, 0.35, 1])
            # Its normal load (touch sensor, in C): the terrain layer's cheap bound on what the belt can deliver.
            chassis.add("site", name=f"touch_roller_{end}{side}", type="cylinder", pos=[x, y, roller_z],
                        quat=roller_quat, size=[1.2 * params.roller_radius_m, 0.6 * params.track_width_m], group=4)
        for i, x in enumerate(params.station_x_m):
            body = chassis.add("body", name=f"st_{side}{i}", pos=[float(x), y, pad_z], childclass="station")
            body.add("joint", name=f"susp_{side}{i}")
            body.add("geom", name=f"pad_{side}{i}", dclass="track", type="sphere", size=[params.pad_radius_m],
                     mass=params.pad_mass_kg, surfacevel=[0, 0, 0, 0, 0, 0])
            # The touch sensor sums the normal force of every contact of the station inside this sphere: the pad
            # load, read in one array by the terrain layer instead of parsing the contact list.
            body.add("site", name=f"touch_{side}{i}", type="sphere", size=[1.5 * params.pad_radius_m], group=4)
            # The pad's ground contact point, axes of the chassis: the motion resistance acts here.
            body.add("site", name=f"ground_{side}{i}", pos=[0, 0, -params.pad_radius_m], size=[0.01], group=4)
    nominal_load = params.total_mass_kg * GRAVITY_MPS2 / params.n_pads
    for side in SIDES:
        for i in range(params.stations_per_track):
            veh.sensor.add("touch", name=f"load_{side}{i}", site=f"touch_{side}{i}")
    for side in SIDES:
        for end in ("f", "r"):
            veh.sensor.add("touch", name=f"load_roller_{end}{side}", site=f"touch_roller_{end}{side}")
    for side in SIDES:
        for i in range(params.stations_per_track):
            # Motion resistance as a saturated viscous force along chassis x at the contact point, F = −k v
            # clipped to ±F_max (F_max = f N, written by the terrain layer each period). implicitfast integrates
            # k implicitly, so it can be stiff: F reaches F_max at |v| = F_max/k (< 1 mm/s), and below that it holds
            # the vehicle still (static resistance) instead of fading like a smooth tanh(v/v0).
            veh.actuator.add("general", name=f"resist_{side}{i}", site=f"ground_{side}{i}", gear=[1, 0, 0, 0, 0, 0],
                             gainprm=[0], biastype="affine",
                             biasprm=[0, 0, -nominal_load / RESISTANCE_SATURATION_MPS],
                             forcelimited=True, forcerange=[-1e-9, 1e-9])
    return veh


@dataclass
class BuiltModel:
    """A compiled arena with the vehicle."""

    physics: mjcf.Physics
    mjcf_model: mjcf.RootElement
    params: VehicleParams
    hfield_id: int | None


def _z_range(terrain: Terrain, sink_room_m: float) -> tuple[float, float] | None:
    """hfield height range with ``sink_room_m`` [m] below the lowest point (None: the terrain's own range)."""
    if sink_room_m <= 0.0:
        return None
    heights = terrain.heights_m
    return float(heights.min()) - sink_room_m, float(heights.max())


def build_arena(params: VehicleParams = THEMIS, terrain: Terrain | None = None, *,
                timestep_s: float = 0.002, ground_rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.6, 1.0),
                sink_room_m: float = 0.0) -> mjcf.RootElement:
    """Arena MJCF: ground (plane if ``terrain`` is None, else the terrain heightfield) plus the vehicle.

    The heightfield asset gets its size here; its elevation data are written after compiling
    (:func:`build_physics`), which avoids a 65k-number XML attribute. ``sink_room_m`` [m] extends the
    heightfield's height range below the terrain's lowest point, so a deformable soil can be lowered there.
    """
    _positive("timestep_s", timestep_s)
    arena = mjcf.RootElement(model="tracksim_arena")
    arena.compiler.angle = "radian"
    arena.compiler.autolimits = True
    # tolerance 1e-6 instead of 1e-8: ~20 % faster, ICRs and drawbar slip unchanged to 1e-3 (README step 12).
    # Newton instead of CG: bare mj_step ×1.14 faster on the rough-sand bench (`bench/realtime.py`,
    # bare_mujoco_rtf_by_solver), ICRs and drawbar slip unchanged to 1e-4.
    # impratio 30: the friction rows' regularisation 30× below the normal's, so a parked vehicle does not creep on
    # MuJoCo's soft friction cone (20° dry sand: 8.4 mm/s at 1, 0.86 at 10, 0.33 at 30), at no measurable CPU
    # cost and with pivot ICRs and drawbar slip unchanged to 1e-4; noslip_iterations 2–5 stop it too but cost
    # 15–30 % of mj_step (README "The 3D plant").
    arena.option.set_attributes(timestep=timestep_s, integrator="implicitfast", cone="elliptic", solver="Newton",
                                iterations=50, tolerance=1e-6, impratio=30)
    arena.visual.get_children("global").set_attributes(offwidth=1280, offheight=720)
    arena.worldbody.add("light", pos=[0, 0, 20], dir=[0, 0, -1], directional=True)
    ground_common = dict(contype=_GROUND_CONTYPE, conaffinity=_GROUND_CONAFFINITY, condim=3, rgba=list(ground_rgba))
    if terrain is None:
        arena.worldbody.add("geom", name="ground", type="plane", size=[200, 200, 0.1], **ground_common)
    else:
        from tracksim.physics.terrain import hfield_arrays

        data01, size, z_offset = hfield_arrays(terrain, z_range_m=_z_range(terrain, sink_room_m))
        nrow, ncol = terrain.heights_m.shape
        hf = arena.asset.add("hfield", name="terrain", nrow=nrow, ncol=ncol, size=[float(s) for s in size])
        arena.worldbody.add("geom", name="ground", type="hfield", hfield=hf, pos=[0, 0, float(z_offset)],
                            **ground_common)
    frame = arena.worldbody.attach(build_vehicle(params))
    frame.add("freejoint", name="root")
    frame.pos = [0, 0, params.com_height_m]
    return arena


def build_physics(params: VehicleParams = THEMIS, terrain: Terrain | None = None, *,
                  timestep_s: float = 0.002, sink_room_m: float = 0.0) -> BuiltModel:
    """Compile the arena and load the terrain elevation into ``hfield_data`` (``sink_room_m``: :func:`build_arena`)."""
    arena = build_arena(params, terrain, timestep_s=timestep_s, sink_room_m=sink_room_m)
    physics = mjcf.Physics.from_mjcf_model(arena)
    hfield_id = None
    if terrain is not None:
        from tracksim.physics.terrain import hfield_arrays

        data01, _, _ = hfield_arrays(terrain, z_range_m=_z_range(terrain, sink_room_m))
        m = physics.model.ptr
        hfield_id = m.hfield("terrain").id
        adr = m.hfield_adr[hfield_id]
        n = m.hfield_nrow[hfield_id] * m.hfield_ncol[hfield_id]
        m.hfield_data[adr:adr + n] = np.asarray(data01, dtype=np.float32).ravel()
    return BuiltModel(physics=physics, mjcf_model=arena, params=params, hfield_id=hfield_id)


@dataclass(frozen=True)
class VisualGeom:
    """One geom of the vehicle as drawn, in the chassis frame (x forward, y left, z up; origin at the CoM).

    Attributes:
        name: Geom name in the vehicle model (``hull``, ``roller_fL``, ``pad_L0`` …).
        kind: ``"box"``, ``"cylinder"`` or ``"sphere"``.
        size: MuJoCo ``geom_size``: box half extents, (radius, half length) of a cylinder, (radius,) of a sphere [m].
        pos: Centre [m].
        quat_wxyz: Orientation (w, x, y, z); a cylinder's axis is its local z.
        rgba: Colour in [0, 1].
    """

    name: str
    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]


def visual_geoms(params: VehicleParams = THEMIS) -> list[VisualGeom]:
    """The hull, rollers and pads of :func:`build_vehicle` where the compiled model puts them (suspension at rest).

    The vehicle is compiled alone, so its chassis sits at the world origin and the world poses of the geoms are
    their chassis-frame poses.
    """
    import mujoco

    physics = mjcf.Physics.from_mjcf_model(build_vehicle(params))
    m, d = physics.model.ptr, physics.data.ptr
    mujoco.mj_forward(m, d)
    kinds = {int(mujoco.mjtGeom.mjGEOM_BOX): "box", int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
             int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere"}
    geoms = []
    for g in range(m.ngeom):
        kind = kinds.get(int(m.geom_type[g]))
        if kind is None:
            continue
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, d.geom_xmat[g])
        size = m.geom_size[g][:{"box": 3, "cylinder": 2, "sphere": 1}[kind]]
        geoms.append(VisualGeom(
            name=mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g).rsplit("/", 1)[-1], kind=kind,
            size=tuple(float(v) for v in size), pos=tuple(float(v) for v in d.geom_xpos[g]),  # type: ignore[arg-type]
            quat_wxyz=tuple(float(v) for v in quat), rgba=tuple(float(v) for v in m.geom_rgba[g])))  # type: ignore[arg-type]
    return geoms


def write_model_xml(path: str | Path = MODEL_DIR / "themis.xml", params: VehicleParams = THEMIS) -> Path:
    """Write the vehicle on a flat plane as a standalone MJCF file (for viewing, e.g. ``python -m mujoco.viewer``)."""
    arena = build_arena(params, None)
    xml = arena.to_xml_string()
    header = ("<!-- Generated by `python -m tracksim.physics.vehicle` from models/themis/params.toml; do not edit. "
              "Belt speed V: geom_surfacevel[pads, 0] = -V, geom_surfacevel[rollers, 5] = -V / roller_radius. -->\n")
    path = Path(path)
    path.write_text(header + xml)
    return path


if __name__ == "__main__":
    print(write_model_xml())
