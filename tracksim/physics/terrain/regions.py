"""Material regions painted onto a terrain's material map: half-plane, rectangle and disc (heights are kept).

Regions are rasterised at the centres of the cell-centred material grid, in order (later regions win), so a region
boundary is resolved to half a material cell; the paper's §6 open question, transitions between terrain types, is
built from them (:func:`tracksim.physics.terrain.transition`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from tracksim.physics.terrain.grid import _MATERIAL_DTYPE, FloatArray, Terrain, _along, _counts


@dataclass(frozen=True)
class HalfPlane:
    """Material where (p − point_xy_m)·(cos direction_rad, sin direction_rad) >= 0 (boundary included).

    Attributes:
        material: Material name.
        point_xy_m: A point (x, y) [m] on the boundary line.
        direction_rad: Direction [rad] from the world x axis pointing into the region.
    """

    material: str
    point_xy_m: tuple[float, float] = (0.0, 0.0)
    direction_rad: float = 0.0

    @classmethod
    def x_at_least(cls, x_m: float, material: str) -> HalfPlane:
        """The region x >= x_m [m]."""
        return cls(material, (x_m, 0.0), 0.0)

    def mask(self, x: FloatArray, y: FloatArray) -> npt.NDArray[np.bool_]:
        """Whether points (x, y) [m] are inside."""
        px, py = self.point_xy_m
        return _along(x - px, y - py, self.direction_rad) >= 0.0


@dataclass(frozen=True)
class Rectangle:
    """Material in the axis-aligned rectangle min_xy_m <= (x, y) <= max_xy_m [m] (boundary included)."""

    material: str
    min_xy_m: tuple[float, float]
    max_xy_m: tuple[float, float]

    def mask(self, x: FloatArray, y: FloatArray) -> npt.NDArray[np.bool_]:
        """Whether points (x, y) [m] are inside."""
        (x0, y0), (x1, y1) = self.min_xy_m, self.max_xy_m
        return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)


@dataclass(frozen=True)
class Disc:
    """Material within ``radius_m`` [m] of ``center_xy_m`` [m] (boundary included)."""

    material: str
    center_xy_m: tuple[float, float]
    radius_m: float

    def mask(self, x: FloatArray, y: FloatArray) -> npt.NDArray[np.bool_]:
        """Whether points (x, y) [m] are inside."""
        cx, cy = self.center_xy_m
        return np.hypot(x - cx, y - cy) <= self.radius_m


Region = HalfPlane | Rectangle | Disc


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
    regions: Iterable[Region],
    material_resolution: int | tuple[int, int] | None = None,
) -> Terrain:
    """Paint regions onto the material map, in order (later regions win where they overlap).

    Args:
        terrain: Terrain to paint on (heights kept).
        regions: :class:`HalfPlane`, :class:`Rectangle` or :class:`Disc` objects.
        material_resolution: Material cells per axis, an int or (n_x, n_y); None keeps the current grid, or takes
            the height grid's (ncol, nrow) if the current one is 1×1. A region boundary is placed to within half a
            material cell (cells are painted by their centres).
    """
    index, xx, yy = _resample_materials(terrain, material_resolution)
    names = list(terrain.material_names)
    for i, region in enumerate(regions):
        if not isinstance(region, Region):
            raise ValueError(f"regions[{i}]: {region!r} is not a HalfPlane, Rectangle or Disc")
        if region.material not in names:
            names.append(region.material)
        index = np.where(region.mask(xx, yy), names.index(region.material), index)
    return dataclasses.replace(terrain, material_names=tuple(names), material_index=index)
