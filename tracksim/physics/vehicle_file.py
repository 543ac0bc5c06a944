"""The vehicle parameter file (TOML, layout of ``models/themis/params.toml``), declared once like the scenario file:
every key with its type, range, unit, default and meaning; unknown keys refused; derived quantities filled in.

Sections: ``[body]`` (gauge, mass, centre of mass, hull box, inertia), ``[track]`` (contact length, belt width,
stations and pads, rollers, track resistance), ``[suspension]``, ``[drive]``
(:class:`tracksim.physics.drive.DriveParams`) and ``[contact]`` (MuJoCo solref/solimp).
:func:`tracksim.physics.vehicle.params_from_file` gives the runtime :class:`tracksim.physics.vehicle.VehicleParams`.

Derived quantity: an unset ``body.inertia_kgm2`` is that of a uniform solid cuboid of the total mass with edges
hull_length_m (x) × gauge_m (y) × hull_height_m (z) about its centre, I_xx = m(b² + c²)/12, I_yy = m(a² + c²)/12,
I_zz = m(a² + b²)/12 for edges a, b, c along x, y, z (the rectangular prism of J. L. Meriam and L. G. Kraige,
*Engineering Mechanics: Dynamics*, Appendix B, Table B/4). The width is the gauge, the track centres, as in
``models/themis/README.md`` step [5], whose box of 2.4 × 2.0 × 1.1 m and 1630 kg gives its (708, 947, 1326) kg m².

Validation errors are pydantic ``ValidationError``s; ``tracksim.scenario.load`` turns them into the one line
``file: key: value — reason``.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from tracksim.core.config import Table, Text, integer, real, rule_error

__all__ = ["VehicleFile", "box_inertia_kgm2"]

_Positive = real("(0, 1e6]")


def box_inertia_kgm2(mass_kg: float, length_m: float, width_m: float, height_m: float) -> tuple[float, float, float]:
    """Principal inertia (I_xx, I_yy, I_zz) [kg m²] of a uniform solid cuboid about its centre (module docstring)."""
    return (mass_kg * (width_m**2 + height_m**2) / 12.0, mass_kg * (length_m**2 + height_m**2) / 12.0,
            mass_kg * (length_m**2 + width_m**2) / 12.0)


class Body(Table):
    """Gauge, mass, centre of mass and the hull box."""

    gauge_m: real("(0, 20] m")
    """Track gauge, centre to centre [m]; the controllers split (v, ω) with it."""
    total_mass_kg: real("(0, 1e6] kg")
    """Vehicle mass including the station (pad) masses [kg]."""
    com_height_m: real("(0, 10] m")
    """Centre of mass above flat ground at rest [m]; the chassis frame origin is the CoM."""
    com_x_m: real("[-10, 10] m") = 0.0
    """CoM ahead of the middle of the contact patch [m]; inside ±contact_length_m / 2."""
    hull_length_m: real("(0, 50] m")
    """Hull length [m] (the collision hull is at least as long as the track assembly)."""
    hull_width_m: real("(0, 20] m")
    """Hull width between the tracks [m] (visual)."""
    hull_height_m: real("(0, 20] m")
    """Overall height [m]."""
    inertia_kgm2: tuple[real("(0, 1e9] kg m²"), real("(0, 1e9] kg m²"), real("(0, 1e9] kg m²")] | None = None
    """Principal inertia (I_xx, I_yy, I_zz) about the CoM [kg m²]; unset = a uniform solid box of the total mass,
    hull_length_m × gauge_m × hull_height_m, I = m(b² + c²)/12 (Meriam & Kraige, Table B/4)."""


class Track(Table):
    """Contact patch, stations and pads, idler/sprocket rollers."""

    contact_length_m: real("(0, 50] m")
    """Track ground-contact length [m]; the stations sit at the centres of equal segments."""
    track_width_m: real("(0, 5] m")
    """Belt width [m]; sets the roller length."""
    stations_per_track: integer("[2, 20]")
    """Number of suspended contact stations per track."""
    pad_radius_m: real("(0, 2] m")
    """Contact pad sphere radius [m]; below half the station pitch and the CoM height."""
    pad_mass_kg: real("(0, 1e4] kg")
    """Unsprung mass of one station [kg]."""
    roller_radius_m: real("(0, 2] m")
    """Idler/sprocket radius [m]."""
    roller_clearance_m: real("[0, 2] m")
    """Rollers' height above flat ground at rest [m]: they touch only steps and obstacles."""
    roller_x_m: real("(0, 25] m")
    """Longitudinal position ±x of the rollers [m]."""
    track_resistance: real("[0, 1]") = 0.03
    """The track's internal/rolling resistance over load [-], used on deformable soil."""


class Suspension(Table):
    """The station springs and dampers."""

    static_deflection_m: real("(0, 1] m")
    """Station spring deflection under the static load [m] (sets the stiffness)."""
    damping_ratio: real("(0, 10]")
    """Station damping ratio against the sprung mass per station [-]."""
    travel_m: real("(0, 2] m")
    """Station travel ± [m]."""


class Drive(Table):
    """The track drives (``tracksim.physics.drive``)."""

    max_track_speed_mps: real("(0, 100] m/s")
    """Top belt speed [m/s]; a controller whose reference speed exceeds it is refused when the scenario loads."""
    max_track_accel_mps2: real("(0, 100] m/s²")
    """Belt acceleration limit [m/s²]."""
    time_constant_s: real("[0, 10] s")
    """First-order lag of the speed loop [s]."""
    max_track_force_n: real("(0, 1e8] N") | None = None
    """Drive-force limit per track [N]; unset = unlimited."""
    belt_mass_kg: real("(0, 1e5] kg") | None = None
    """Belt, wheels and rotor mass reflected to the belt [kg]; unset = the drive model's default."""


class Contact(Table):
    """MuJoCo contact softness of the pads and rollers."""

    solref_timeconst_s: real("(0, 1] s") = 0.02
    """solref time constant [s]."""
    solref_dampratio: real("(0, 10]") = 1.0
    """solref damping ratio [-]."""
    solimp: tuple[real("[0, 1)"), real("[0, 1)"), real("(0, 1] m")] = (0.0, 0.95, 0.001)
    """solimp (d0, dwidth, width [m]); d0 = 0 avoids hopping."""


class VehicleFile(Table):
    """A vehicle parameter file (TOML): geometry, mass, suspension, drive and contact of a tracked vehicle."""

    name: Text = ""
    """Parameter-set name; unset = the file's stem."""
    body: Body
    """Gauge, mass, centre of mass, hull box and inertia ([body])."""
    track: Track
    """Contact patch, stations and pads, rollers ([track])."""
    suspension: Suspension
    """Station springs and dampers ([suspension])."""
    drive: Drive
    """Track drive limits and lag ([drive])."""
    contact: Contact = Field(default_factory=Contact)
    """MuJoCo contact softness of the pads and rollers ([contact])."""

    @model_validator(mode="after")
    def _consistent(self) -> VehicleFile:
        body, track = self.body, self.track
        pitch = track.contact_length_m / track.stations_per_track
        if track.pad_radius_m >= 0.5 * pitch:
            raise rule_error("track.pad_radius_m", track.pad_radius_m,
                             f"must be < half the station pitch contact_length_m / stations_per_track / 2 = "
                             f"{0.5 * pitch:.4g} m (pads would overlap)")
        if track.pad_radius_m >= body.com_height_m:
            raise rule_error("track.pad_radius_m", track.pad_radius_m, f"must be < body.com_height_m = "
                                                                       f"{body.com_height_m:g} m")
        if abs(body.com_x_m) >= 0.5 * track.contact_length_m:
            raise rule_error("body.com_x_m", body.com_x_m, f"must lie inside the contact patch ±"
                                                           f"{0.5 * track.contact_length_m:g} m")
        pads = 2 * track.stations_per_track * track.pad_mass_kg
        if body.total_mass_kg <= pads:
            raise rule_error("body.total_mass_kg", body.total_mass_kg,
                             f"must exceed the pad masses 2 × stations_per_track × pad_mass_kg = {pads:g} kg")
        return self

    @property
    def inertia_kgm2(self) -> tuple[float, float, float]:
        """The given inertia, or the box's (module docstring) [kg m²]."""
        if self.body.inertia_kgm2 is not None:
            return tuple(float(v) for v in self.body.inertia_kgm2)  # type: ignore[return-value]
        return box_inertia_kgm2(self.body.total_mass_kg, self.body.hull_length_m, self.body.gauge_m,
                                self.body.hull_height_m)
