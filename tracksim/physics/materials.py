"""Terrain materials: Coulomb friction, motion resistance and Janosi–Hanamoto shear (Wong, *Theory of Ground
Vehicles*, ch. 2), and Bekker pressure–sinkage parameters for deformable soil.

How the MuJoCo plant uses a material under a contact station (``tracksim/mujoco_plant.py``):

* Coulomb friction: the pad's sliding friction is the material's ``friction`` μ plus a cohesion term
  c·A_pad/N_nominal (A_pad = station pitch × track width, N_nominal = static station load), i.e. the Mohr–Coulomb
  shear strength τ_max = c + σ tanφ written as a friction coefficient at the nominal pressure.
* Janosi–Hanamoto shear (Wong, *Theory of Ground Vehicles*, eq. 2.56): the available friction is modulated by the
  pad's shear displacement j, μ_pad = μ_eff [f₀ + (1 − f₀)(1 − exp(−j/K))], with K = ``janosi_k_m``.
* Motion resistance (compaction, bulldozing and the track's internal losses): a force f_r·N opposing each station's
  longitudinal ground speed (smoothed), with f_r = ``motion_resistance``.
* Soft soils carry Bekker–Wong parameters (``bekker``, :class:`tracksim.physics.terramechanics.BekkerSoil`: n,
  k_c, k_φ and the unloading–reloading stiffness k₀, A_u) for the deformable-terrain model of
  :mod:`tracksim.physics.terramechanics`; firm materials (``bekker`` None) are rigid.

Numbers and sources are in :data:`MATERIALS` (``source``) and ``models/themis/README.md``. The motion resistance
values are calibrated (README step 13), within the literature ranges where those exist.

**Adding a material is one entry in** :data:`MATERIALS`: the scenario schema's material names
(:data:`MaterialName`) and its ``[materials.<name>]`` tables (:data:`Materials`) are generated from the registry, and
the keys of such a table, with their ranges, from the :class:`Material` fields (:data:`MaterialChanges`).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import Field, create_model

from tracksim.core.config import Table, attribute_docs
from tracksim.physics.terramechanics import BekkerSoil
from tracksim_controllers.params import Within, declared_types, interval_of


@dataclass(frozen=True)
class Material:
    """Mechanical properties of one terrain material (SI units); the valid range of each property is declared once,
    on its field, and is both the range of a scenario's change (:data:`MaterialChanges`) and what the registry is
    tested against.

    Attributes:
        name: Registry name, e.g. ``"dry-sand"``.
        friction: Coulomb friction coefficient of track on ground μ [-] (tanφ for soils).
        motion_resistance: Motion resistance coefficient f_r [-] (resistance force / normal load).
        janosi_k_m: Janosi–Hanamoto shear deformation modulus K [m].
        internal_friction_rad: Soil internal friction angle φ [rad] (informative; ``friction`` is what is used).
        cohesion_pa: Soil cohesion c [Pa].
        rgb: Display colour (r, g, b) in [0, 1].
        source: Where the numbers come from.
        bekker: Bekker–Wong pressure–sinkage and repetitive-loading parameters of a soft soil; None = rigid.
    """

    name: str
    friction: Annotated[float, Within("[0, 3]")]
    motion_resistance: Annotated[float, Within("[0, 1]")]
    janosi_k_m: Annotated[float, Within("[1e-5, 1] m")]
    internal_friction_rad: Annotated[float, Within("[0, π/2] rad")]
    cohesion_pa: Annotated[float, Within("[0, 1e6] Pa")]
    rgb: tuple[float, float, float] = (0.6, 0.6, 0.6)
    source: str = ""
    bekker: BekkerSoil | None = None

    @property
    def deformable(self) -> bool:
        """True for a soft soil (one with Bekker parameters)."""
        return self.bekker is not None

    def replace(self, **changes: Any) -> Material:
        """A copy with some fields changed, e.g. ``m.replace(friction=0.4)`` (a scenario's changes are checked by
        its ``[materials.<name>]`` table, :data:`MaterialChanges`)."""
        return dataclasses.replace(self, **changes)


MATERIALS: dict[str, Material] = {
    m.name: m
    for m in (
        Material(
            name="concrete", friction=0.80, motion_resistance=0.03, janosi_k_m=0.005,
            internal_friction_rad=math.atan(0.80), cohesion_pa=0.0, rgb=(0.62, 0.62, 0.60),
            source="μ: rubber on dry concrete 0.7–0.9 (Wong, Theory of Ground Vehicles, Table 1.1 tyre peak values) "
                   "[unverified transcription]; f_r: rubber-track rolling + internal losses on hard ground 0.02–0.05 "
                   "(Wong ch. 3) [unverified range]; K: rubber pad shear compliance, estimate.",
        ),
        Material(
            name="packed-dirt", friction=0.70, motion_resistance=0.05, janosi_k_m=0.010,
            internal_friction_rad=math.atan(0.70), cohesion_pa=2.0e3, rgb=(0.55, 0.42, 0.30),
            source="φ ≈ 35° and c ≈ 2 kPa for compacted sandy loam/clayey soil (Wong Table 2.3 range, "
                   "as transcribed in public code tables) [unverified]; K = 0.01 m (Chrono SCM 'Mid'/M113 demo); "
                   "f_r 0.05 between hard ground and soft soil, estimate.",
        ),
        Material(
            name="grass", friction=0.55, motion_resistance=0.06, janosi_k_m=0.020,
            internal_friction_rad=math.atan(0.55), cohesion_pa=1.0e3, rgb=(0.30, 0.50, 0.22),
            source="μ 0.5–0.6 for rubber on dry turf (secondary sources) [unverified]; K ≈ 0.02 m, c ≈ 1 kPa "
                   "(sod-covered soil, estimate); f_r 0.06 estimate (sod over loam).",
        ),
        Material(
            name="dry-sand", friction=math.tan(math.radians(28.0)), motion_resistance=0.08, janosi_k_m=0.025,
            internal_friction_rad=math.radians(28.0), cohesion_pa=1.04e3, rgb=(0.80, 0.72, 0.50),
            source="φ = 28°, c = 1.04 kPa: Land Locomotion Lab dry sand (Wong Table 2.3, as transcribed in public "
                   "code tables); K ≈ 0.025 m typical for dry sand [unverified]; f_r calibrated so the pivot-turn "
                   "ICRs match the paper's field estimate |y| ≈ 1.3 m (README step 13); 0.05–0.1 is the realistic "
                   "range for total track resistance on sand [unverified estimate]. Bekker n = 1.1, "
                   "k_c = 0.99 kN/m^(n+1), k_φ = 1528.43 kN/m^(n+2): the same LLL dry-sand row of Wong Table 2.3; "
                   "unloading k₀ = 0, A_u = 503,000 kN/m⁴: Wong's repetitive-loading value "
                   "for LETE sand (Terramechanics and Off-Road Vehicle Engineering, ch. 2) [unverified "
                   "transcription].",
            bekker=BekkerSoil(n=1.1, k_c=0.99e3, k_phi=1528.43e3, unload_k0=0.0, unload_au=5.03e8),
        ),
        Material(
            name="loose-sand", friction=math.tan(math.radians(25.0)), motion_resistance=0.13, janosi_k_m=0.040,
            internal_friction_rad=math.radians(25.0), cohesion_pa=0.0, rgb=(0.88, 0.80, 0.58),
            source="φ ≈ 25°, c = 0 for loose dry sand (lower end of sand φ 25–35°) [unverified]; K ≈ 0.04 m "
                   "(softer than dry sand, estimate); f_r 0.13 within the 0.08–0.15 loose-sand range "
                   "[unverified range]: sinkage and bulldozing. Bekker n = 1.1, k_c = 0, "
                   "k_φ = 0.2 MN/m^(n+2): Chrono SCM's soft soil (SCMTerrain InitializeParametersAsSoft, "
                   "projectchrono/chrono), used here for loose dry sand [the assignment is an estimate]; unloading "
                   "A_u as for dry sand [unverified transcription].",
            bekker=BekkerSoil(n=1.1, k_c=0.0, k_phi=0.2e6, unload_k0=0.0, unload_au=5.03e8),
        ),
        Material(
            name="sandy-loam", friction=math.tan(math.radians(29.0)), motion_resistance=0.03, janosi_k_m=0.025,
            internal_friction_rad=math.radians(29.0), cohesion_pa=1.72e3, rgb=(0.55, 0.45, 0.33),
            source="Cohesive soft soil. Sandy loam at 15 % moisture, Land Locomotion Lab (Wong, Theory of Ground "
                   "Vehicles, Table 2.3, as transcribed in public code tables): n = 0.7, "
                   "k_c = 5.27 kN/m^(n+1), k_φ = 1515.04 kN/m^(n+2), c = 1.72 kPa, φ = 29°; unloading k₀ = 0, "
                   "A_u = 86,000 kN/m⁴: Wong's value for Rubicon sandy loam [unverified transcription]; "
                   "K = 0.025 m typical for sandy loam [estimate]; motion_resistance (used only where the terrain "
                   "is rigid) 0.03: the Bekker compaction at the THEMIS ground pressure (≈ 3e-4) is negligible.",
            bekker=BekkerSoil(n=0.7, k_c=5.27e3, k_phi=1515.04e3, unload_k0=0.0, unload_au=8.6e7),
        ),
        Material(
            name="snow", friction=math.tan(math.radians(19.7)), motion_resistance=0.064, janosi_k_m=0.03,
            internal_friction_rad=math.radians(19.7), cohesion_pa=1.03e3, rgb=(0.94, 0.95, 0.97),
            source="Snow (U.S.), Wong, Theory of Ground Vehicles, Table 2.3 (Bekker's data) [unverified "
                   "transcription]: n = 1.6, k_c = 4.37 kN/m^(n+1), k_φ = 196.72 kN/m^(n+2), c = 1.03 kPa, "
                   "φ = 19.7°; unloading k₀ = 0, A_u = 109,000 kN/m⁴: Wong's repetitive-loading value for "
                   "Petawawa snow [unverified transcription]; K = 0.03 m [estimate]; motion_resistance (used only "
                   "where the terrain is rigid) = 0.03 + the Bekker compaction R_c/W ≈ 0.034 at the THEMIS ground "
                   "pressure (13.3 kPa, z₀ ≈ 0.18 m).",
            bekker=BekkerSoil(n=1.6, k_c=4.37e3, k_phi=196.72e3, unload_k0=0.0, unload_au=1.09e8),
        ),
    )
}


def material(name: str) -> Material:
    """Look up a material by name.

    Raises:
        ValueError: unknown name (the message lists the valid names).
    """
    try:
        return MATERIALS[name]
    except KeyError:
        raise ValueError(f"unknown material {name!r}; valid names: {', '.join(MATERIALS)}") from None


#: A material's name, as a scenario file writes it.
MaterialName = Literal[tuple(MATERIALS)]


def _changes_table() -> type[Table]:
    """The ``[materials.<name>]`` table: every :class:`Material` field with a declared range, optional."""
    docs = attribute_docs(Material)
    fields: dict[str, Any] = {
        name: (annotation | None, Field(None, description=docs[name]))
        for name, annotation in declared_types(Material).items() if interval_of(Material, name) is not None}
    return create_model("MaterialChanges", __base__=Table, __module__=__name__, __doc__=(
        "Properties of one material that the scenario changes (unset keys keep the registry's value)."), **fields)


#: The keys of one ``[materials.<name>]`` table, generated from the :class:`Material` fields.
MaterialChanges = _changes_table()

#: The ``[materials]`` table: one optional :data:`MaterialChanges` per registry material, keyed by its name.
_material_fields: dict[str, Any] = {
    re.sub(r"\W", "_", name): (MaterialChanges | None, Field(None, alias=name, description=m.source or name))
    for name, m in MATERIALS.items()}
Materials = create_model("Materials", __base__=Table, __module__=__name__,
                         __doc__="Changes to the materials of tracksim.physics.materials, by name.", **_material_fields)
Materials.unknown_key = "unknown material"
