"""The terrain kinds of a scenario's ``[terrain]`` table: each builds its base surface, then the shared keys add
roughness, features, the material map and its regions.

A kind is one :class:`TerrainKind` subclass: its ``kind`` literal, its own keys and :meth:`TerrainKind.surface`
(the base heights and material). **Adding a terrain kind is adding one class here**: the scenario schema's
``[terrain]`` union (:data:`TerrainTable`) collects every subclass, in the order they are defined. The keys every
kind shares (extent, features, regions, roughness, soil variation) are the base class's, and :meth:`TerrainKind.build`
turns a table into a :class:`~tracksim.physics.terrain.grid.Terrain` the same way for all of them:

    surface → + roughness ([terrain.roughness]) → + features in order → material map → regions in order
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import model_validator

from tracksim.core.config import Table, integer, per_axis, real, rule_error, tagged
from tracksim.physics.materials import MaterialName
from tracksim.physics.soil_variation import SoilVariation
from tracksim.physics.terrain.dem import DemKeys
from tracksim.physics.terrain.features import Feature
from tracksim.physics.terrain.grid import Length, Terrain, _counts, _pair, flat
from tracksim.physics.terrain.regions import Region, uniform, with_material_regions
from tracksim.physics.terrain.roughness import Roughness, fractal

__all__ = ["DemTerrain", "FlatTerrain", "FractalTerrain", "TerrainKind", "TerrainTable"]

#: Most height vertices per axis.
MAX_RESOLUTION = 4096
HeightCounts = per_axis(integer(f"[2, {MAX_RESOLUTION}]"))
MaterialCounts = per_axis(integer(f"[1, {4 * MAX_RESOLUTION}]"))


class TerrainKind(Table):
    """The keys every ``[terrain]`` kind has; a subclass adds its ``kind`` literal, its keys and :meth:`surface`."""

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

    def surface(self, rng: np.random.Generator) -> Terrain:
        """The base surface of this kind (heights and the base material), drawn from ``rng`` if it is random."""
        raise NotImplementedError(f"terrain kind {self.kind!r} builds no surface")  # type: ignore[attr-defined]

    def build(self, rng: np.random.Generator, roughness_rng: np.random.Generator | None = None,
              surface: Terrain | None = None) -> Terrain:
        """The terrain of this table: :meth:`surface` from ``rng`` (or ``surface`` if given), ``[terrain.roughness]``
        (if set) from ``roughness_rng``, then the features (which stay as designed) and the material map with its
        regions."""
        ground = self.surface(rng) if surface is None else surface
        if self.roughness is not None:
            if roughness_rng is None:
                raise ValueError("terrain.roughness is set: building the terrain needs a roughness_rng")
            ground = self.roughness.apply(ground, roughness_rng)
        for feature in self.features:
            ground = feature.apply(ground)
        # with regions and no material_resolution, painting the 1×1 map below takes the height grid's resolution
        ground = uniform(ground, self.material, self.material_resolution)  # type: ignore[attr-defined]
        if self.regions:
            ground = with_material_regions(ground, self.regions)
        return ground


class FlatTerrain(TerrainKind):
    """Level ground at z = 0 (``tracksim.physics.terrain.flat``)."""

    kind: Literal["flat"] = "flat"
    """Terrain kind: level ground."""
    resolution: HeightCounts = 64
    """Height vertices per axis, a number or [n_x, n_y]."""
    material: MaterialName = "concrete"
    """Base material everywhere before the regions."""

    def surface(self, rng: np.random.Generator) -> Terrain:
        return flat(self.half_size_m, self.resolution, self.material)


class FractalTerrain(TerrainKind):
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
    def _wavelength_fits_the_grid(self) -> FractalTerrain:
        (half_x, half_y), (n_x, n_y) = _pair(self.half_size_m), _counts(self.resolution)
        dx, dy = 2 * half_x / (n_x - 1), 2 * half_y / (n_y - 1)
        low, high = 2.0 * max(dx, dy), max(n_x * dx, n_y * dy)  # Nyquist to the grid's FFT period
        if not low <= self.wavelength_m <= high:
            raise rule_error("wavelength_m", self.wavelength_m, f"must be in [{low:g}, {high:g}] m on this grid "
                                                                "(two cells to the grid's longer side)")
        return self

    def surface(self, rng: np.random.Generator) -> Terrain:
        return fractal(rng, half_size_m=self.half_size_m, resolution=self.resolution, amplitude_m=self.amplitude_m,
                       wavelength_m=self.wavelength_m, roughness_beta=self.roughness_beta, material=self.material)


class DemTerrain(TerrainKind, DemKeys):
    """Heights from a digital elevation model (``tracksim.physics.terrain.dem``) in the site frame ([site]),
    relative to the DEM's height at the site origin; the extent is the route's bounding box ± margin_m, or bounds."""

    kind: Literal["dem"] = "dem"
    """Terrain kind: a DEM file (GeoTIFF or plain grid)."""
    half_size_m: None = None
    """Not used by a DEM terrain: its extent is the route's bounding box ± margin_m (or bounds)."""
    material: MaterialName = "dry-sand"
    """Base material everywhere before the regions and the material map."""

    @model_validator(mode="before")
    @classmethod
    def _no_half_size(cls, data: object) -> object:
        if isinstance(data, dict) and "half_size_m" in data:
            raise rule_error("half_size_m", data["half_size_m"], 'not used by kind = "dem": the extent is the '
                                                                 "route's bounding box ± margin_m, or bounds")
        return data

    def surface(self, rng: np.random.Generator) -> Terrain:
        raise TypeError("a DEM terrain's surface is its site's DEM window: build it with build_on_site(site, …) "
                        "(Scenario.build_terrain does)")

    def build_on_site(self, site: Any, rng: np.random.Generator,
                      roughness_rng: np.random.Generator | None = None) -> Terrain:
        """The terrain on the DEM window of ``site`` (a ``tracksim.scenario.site.SiteInfo``), with the shared keys
        applied as for every kind, then the material map painted over it."""
        return site.with_material_map(self.build(rng, roughness_rng, surface=site.dem_terrain(self.material)))


#: The ``[terrain]`` table: one of the kinds above, chosen by its ``kind`` key.
TerrainTable = tagged(*TerrainKind.__subclasses__(), selector="kind")
