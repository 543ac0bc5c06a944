"""Material regions painted onto a terrain's material map: half-plane, rectangle and disc (heights are kept).

Regions are rasterised at the centres of the cell-centred material grid, in order (later regions win), so a region
boundary is resolved to half a material cell; the paper's §6 open question, transitions between terrain types, is
built from them (:func:`tracksim.physics.terrain.transition`).

Each shape is one table, a scenario's ``[[terrain.regions]]`` entry, holding its keys and its ``mask(x, y)``.
**Adding a region shape is adding one** :class:`RegionShape` **subclass here**: the scenario schema's union
(:data:`Region`) collects every subclass, in the order they are defined.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import Literal

import numpy as np
import numpy.typing as npt
from pydantic import model_validator

from tracksim.core.config import XY, Angle, Table, rule_error, tagged
from tracksim.physics.materials import MaterialName
from tracksim.physics.terrain.grid import _MATERIAL_DTYPE, FloatArray, Length, Terrain, _along, _counts


class RegionShape(Table):
    """A ``[[terrain.regions]]`` shape: a subclass declares its ``shape`` literal, its keys (``material`` and the
    geometry) and :meth:`mask`."""

    material: MaterialName
    """Material painted in the region."""

    def mask(self, x: FloatArray, y: FloatArray) -> npt.NDArray[np.bool_]:
        """Whether points (x, y) [m] are inside (boundary included)."""
        raise NotImplementedError(f"region shape {self.shape!r} has no mask")  # type: ignore[attr-defined]


class HalfPlane(RegionShape):
    """Material on the side of a line: (p − point_xy_m)·(cos direction_rad, sin direction_rad) ≥ 0."""

    shape: Literal["half_plane"] = "half_plane"
    """Region shape: a half plane."""
    point_xy_m: XY
    """A point (x, y) on the boundary line [m]."""
    direction_rad: Angle = 0.0
    """Direction pointing into the region, from the world x axis [rad] (0: the side towards +x)."""

    @classmethod
    def x_at_least(cls, x_m: float, material: str) -> HalfPlane:
        """The region x >= x_m [m]."""
        return cls(material=material, point_xy_m=(x_m, 0.0))

    def mask(self, x: FloatArray, y: FloatArray) -> npt.NDArray[np.bool_]:
        px, py = self.point_xy_m
        return _along(x - px, y - py, self.direction_rad) >= 0.0


class Rectangle(RegionShape):
    """Material in the axis-aligned rectangle min_xy_m ≤ (x, y) ≤ max_xy_m."""

    shape: Literal["rectangle"] = "rectangle"
    """Region shape: an axis-aligned rectangle."""
    min_xy_m: XY
    """Lower corner (x, y) [m]."""
    max_xy_m: XY
    """Upper corner (x, y) [m], > min_xy_m on both axes."""

    @model_validator(mode="after")
    def _ordered(self) -> Rectangle:
        if not (self.max_xy_m[0] > self.min_xy_m[0] and self.max_xy_m[1] > self.min_xy_m[1]):
            raise rule_error("max_xy_m", list(self.max_xy_m),
                             f"must be > min_xy_m = {list(self.min_xy_m)} on both axes")
        return self

    def mask(self, x: FloatArray, y: FloatArray) -> npt.NDArray[np.bool_]:
        (x0, y0), (x1, y1) = self.min_xy_m, self.max_xy_m
        return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)


class Disc(RegionShape):
    """Material within radius_m of center_xy_m."""

    shape: Literal["disc"] = "disc"
    """Region shape: a disc."""
    center_xy_m: XY
    """Centre (x, y) [m]."""
    radius_m: Length
    """Radius [m]."""

    def mask(self, x: FloatArray, y: FloatArray) -> npt.NDArray[np.bool_]:
        cx, cy = self.center_xy_m
        return np.hypot(x - cx, y - cy) <= self.radius_m


#: A ``[[terrain.regions]]`` entry: one of the shapes above, chosen by its ``shape`` key.
Region = tagged(*RegionShape.__subclasses__(), selector="shape")


def _resample_materials(
    terrain: Terrain, material_resolution: int | tuple[int, int] | None
) -> tuple[npt.NDArray[np.intp], FloatArray, FloatArray]:
    """Material indices on a (possibly new) cell-centred grid, nearest-cell resampled, and the cell centres [m]."""
    if material_resolution is None:
        mrow, mcol = terrain.material_index.shape
        if (mrow, mcol) == (1, 1):  # a uniform map has no resolution worth keeping: use the height grid's
            mrow, mcol = terrain.heights_m.shape
    else:
        mcol, mrow = _counts(material_resolution)
    wx, wy = 2 * terrain.half_size_x_m / mcol, 2 * terrain.half_size_y_m / mrow
    x = -terrain.half_size_x_m + (np.arange(mcol) + 0.5) * wx
    y = -terrain.half_size_y_m + (np.arange(mrow) + 0.5) * wy
    xx, yy = np.meshgrid(x, y)
    return terrain.material_index_at(xx, yy), xx, yy


def uniform(terrain: Terrain, material: str, material_resolution: int | tuple[int, int] | None = None) -> Terrain:
    """The same heights with one material everywhere.

    Args:
        terrain: Terrain whose heights are kept.
        material: Material name.
        material_resolution: Material cells per axis, an int or (n_x, n_y); None gives a 1×1 grid.
    """
    mcol, mrow = (1, 1) if material_resolution is None else _counts(material_resolution)
    return dataclasses.replace(
        terrain, material_names=(material,), material_index=np.zeros((mrow, mcol), dtype=_MATERIAL_DTYPE)
    )


def with_material_regions(
    terrain: Terrain,
    regions: Iterable[RegionShape],
    material_resolution: int | tuple[int, int] | None = None,
) -> Terrain:
    """Paint regions onto the material map, in order (later regions win where they overlap).

    Args:
        terrain: Terrain to paint on (heights kept).
        regions: :class:`RegionShape` tables (:class:`HalfPlane`, :class:`Rectangle`, :class:`Disc`, …).
        material_resolution: Material cells per axis, an int or (n_x, n_y); None keeps the current grid, or takes
            the height grid's (ncol, nrow) if the current one is 1×1. A region boundary is placed to within half a
            material cell (cells are painted by their centres).
    """
    index, xx, yy = _resample_materials(terrain, material_resolution)
    names = list(terrain.material_names)
    for region in regions:
        if region.material not in names:
            names.append(region.material)
        index = np.where(region.mask(xx, yy), names.index(region.material), index)
    return dataclasses.replace(terrain, material_names=tuple(names), material_index=index)
