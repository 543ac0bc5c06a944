"""The terrain grid: heights and materials over one rectangle, and the surface MuJoCo collides with.

A :class:`Terrain` is a height grid plus a material grid over the same rectangle, centred on the world origin
(geometry in the package docstring, :mod:`tracksim.physics.terrain`). This module holds the grid itself, its
piecewise-linear surface on MuJoCo's triangle split, the per-axis argument conversions shared by the builders, and
the level base builder :func:`flat`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from tracksim.core.config import real

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike

_MATERIAL_DTYPE = np.int16

#: A terrain length: an extent, a radius, a width [m].
Length = real("(0, 1e4] m")
#: A terrain height or height change [m].
Height = real("[-100, 100] m")

# ---------------------------------------------------------------------------------------------------------------
# Per-axis arguments (values are validated once, by the scenario schema; these only convert)


def _pair(value: Any) -> tuple[float, float]:
    """A number or an (x, y) pair as (x, y); a number means the same value on both axes."""
    if isinstance(value, Sequence | np.ndarray) and not isinstance(value, str):
        x, y = value
        return float(x), float(y)
    return float(value), float(value)


def _counts(value: Any) -> tuple[int, int]:
    """An int or an (n_x, n_y) pair as (n_x, n_y)."""
    if isinstance(value, Sequence | np.ndarray) and not isinstance(value, str):
        n_x, n_y = value
        return int(n_x), int(n_y)
    return int(value), int(value)


# ---------------------------------------------------------------------------------------------------------------
# Terrain


@dataclass(frozen=True, eq=False)
class Terrain:
    """Heights and materials over the rectangle [−half_size_x_m, half_size_x_m] × [−half_size_y_m, half_size_y_m].

    Attributes:
        heights_m: (nrow, ncol) vertex heights [m], nrow, ncol >= 2; MuJoCo hfield layout (row → y, row 0 at
            −half_size_y_m; column → x). Stored read-only as float64.
        half_size_x_m: Half extent along x [m].
        half_size_y_m: Half extent along y [m].
        material_names: Names indexed by ``material_index`` (names of ``tracksim.physics.materials.MATERIALS``).
        material_index: (mrow, mcol) cell-centred indices into ``material_names`` over the same rectangle; its
            resolution is independent of the heights'. Stored read-only.
    """

    heights_m: FloatArray
    half_size_x_m: float
    half_size_y_m: float
    material_names: tuple[str, ...]
    material_index: npt.NDArray[np.integer]

    def __post_init__(self) -> None:
        heights = np.array(self.heights_m, dtype=np.float64, order="C", copy=True)
        if heights.ndim != 2 or heights.shape[0] < 2 or heights.shape[1] < 2:
            raise ValueError(f"heights_m: shape {heights.shape} is invalid (must be (nrow, ncol) with both >= 2)")
        if not np.all(np.isfinite(heights)):
            raise ValueError("heights_m: contains non-finite values (must all be finite)")
        heights.setflags(write=False)
        object.__setattr__(self, "heights_m", heights)
        for key in ("half_size_x_m", "half_size_y_m"):
            object.__setattr__(self, key, float(getattr(self, key)))

        names = tuple(self.material_names)
        if not names:
            raise ValueError("material_names: is empty (must name at least one material)")
        if len(set(names)) != len(names):
            raise ValueError(f"material_names: {list(names)} has duplicates (must be unique)")
        object.__setattr__(self, "material_names", names)

        index = np.asarray(self.material_index)
        if index.ndim != 2 or index.shape[0] < 1 or index.shape[1] < 1:
            raise ValueError(f"material_index: shape {index.shape} is invalid (must be (mrow, mcol) with both >= 1)")
        if not np.issubdtype(index.dtype, np.integer):
            raise ValueError(f"material_index: dtype {index.dtype} is invalid (must be an integer type)")
        if index.min() < 0 or index.max() >= len(names):
            raise ValueError(
                f"material_index: values in [{index.min()}, {index.max()}] are out of range "
                f"(must be in [0, {len(names) - 1}])"
            )
        index = np.array(index, dtype=_MATERIAL_DTYPE, order="C", copy=True)
        index.setflags(write=False)
        object.__setattr__(self, "material_index", index)

    # -- geometry ------------------------------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        """(nrow, ncol) of the height grid."""
        return self.heights_m.shape

    @property
    def cell_size_m(self) -> tuple[float, float]:
        """Height-grid spacing (dx, dy) [m]."""
        nrow, ncol = self.heights_m.shape
        return 2.0 * self.half_size_x_m / (ncol - 1), 2.0 * self.half_size_y_m / (nrow - 1)

    @property
    def material_cell_size_m(self) -> tuple[float, float]:
        """Material-grid cell size (wx, wy) [m]."""
        mrow, mcol = self.material_index.shape
        return 2.0 * self.half_size_x_m / mcol, 2.0 * self.half_size_y_m / mrow

    def grid_xy(self) -> tuple[FloatArray, FloatArray]:
        """Vertex coordinates: (x (ncol,), y (nrow,)) [m]."""
        nrow, ncol = self.heights_m.shape
        return (
            np.linspace(-self.half_size_x_m, self.half_size_x_m, ncol),
            np.linspace(-self.half_size_y_m, self.half_size_y_m, nrow),
        )

    def _locate(self, x: ArrayLike, y: ArrayLike) -> tuple[Any, ...]:
        """In-cell fractions (u along x, v along y, in [0, 1]; NaN for NaN input) and the cell's corner heights
        (h00, h10 = +x neighbour, h01 = +y neighbour, h11) of points clamped to the grid."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        nrow, ncol = self.heights_m.shape
        dx, dy = self.cell_size_m
        fx = np.clip((x + self.half_size_x_m) / dx, 0.0, ncol - 1)
        fy = np.clip((y + self.half_size_y_m) / dy, 0.0, nrow - 1)
        # NaN points index cell 0 but keep NaN fractions, so results are NaN rather than an IndexError
        col = np.minimum(np.floor(np.nan_to_num(fx)).astype(np.intp), ncol - 2)
        row = np.minimum(np.floor(np.nan_to_num(fy)).astype(np.intp), nrow - 2)
        h = self.heights_m
        return (
            fx - col,
            fy - row,
            h[row, col],
            h[row, col + 1],
            h[row + 1, col],
            h[row + 1, col + 1],
        )

    def height_at(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Surface height [m] at world (x, y) [m], the surface MuJoCo collides with (vectorised, broadcasting).

        Piecewise linear on the two triangles of each cell split along the (row, col)–(row + 1, col + 1) diagonal,
        as MuJoCo does; exact at vertices. Points outside the rectangle get the height of the nearest edge point.
        """
        u, v, h00, h10, h01, h11 = self._locate(x, y)
        lower = u >= v  # triangle (row, col), (row, col + 1), (row + 1, col + 1)
        return np.where(
            lower,
            h00 + u * (h10 - h00) + v * (h11 - h10),
            h00 + v * (h01 - h00) + u * (h11 - h01),
        )

    def gradient_at(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Surface slope (dz/dx, dz/dy) [m/m] at world (x, y) [m] (vectorised).

        The exact derivative of :meth:`height_at`: constant on each triangle (on a shared edge, the triangle that
        :meth:`height_at` uses). Outside the rectangle it returns the slope of the nearest edge triangle.
        """
        u, v, h00, h10, h01, h11 = self._locate(x, y)
        dx, dy = self.cell_size_m
        lower = u >= v
        unknown = np.isnan(u) | np.isnan(v)
        dzdx = np.where(unknown, np.nan, np.where(lower, h10 - h00, h11 - h01) / dx)
        dzdy = np.where(unknown, np.nan, np.where(lower, h11 - h10, h01 - h00) / dy)
        return dzdx, dzdy

    def normal_at(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Upward unit surface normal (..., 3) at world (x, y) [m]."""
        dzdx, dzdy = self.gradient_at(x, y)
        normal = np.stack([-dzdx, -dzdy, np.ones_like(dzdx)], axis=-1)
        return normal / np.linalg.norm(normal, axis=-1, keepdims=True)

    def material_index_at(self, x: ArrayLike, y: ArrayLike) -> npt.NDArray[np.intp]:
        """Index into ``material_names`` of the material cell containing world (x, y) [m] (vectorised)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        mrow, mcol = self.material_index.shape
        wx, wy = self.material_cell_size_m
        fx = np.clip(np.nan_to_num((x + self.half_size_x_m) / wx), 0.0, mcol - 1)
        fy = np.clip(np.nan_to_num((y + self.half_size_y_m) / wy), 0.0, mrow - 1)
        col, row = np.floor(fx).astype(np.intp), np.floor(fy).astype(np.intp)
        return self.material_index[row, col].astype(np.intp)

    def material_name_at(self, x: float, y: float) -> str:
        """Material name at one world point (x, y) [m]."""
        return self.material_names[int(self.material_index_at(x, y))]

    def contains(self, x: ArrayLike, y: ArrayLike, margin_m: float = 0.0) -> npt.NDArray[np.bool_]:
        """Whether world (x, y) [m] lies inside the rectangle shrunk by ``margin_m`` [m] on every side."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        return (np.abs(x) <= self.half_size_x_m - margin_m) & (np.abs(y) <= self.half_size_y_m - margin_m)

    def with_heights(self, heights_m: ArrayLike) -> Terrain:
        """A copy with new vertex heights [m] of the same shape (materials kept)."""
        heights_m = np.asarray(heights_m, dtype=np.float64)
        if heights_m.shape != self.heights_m.shape:
            raise ValueError(f"heights_m: shape {heights_m.shape} is invalid (must be {self.heights_m.shape})")
        return dataclasses.replace(self, heights_m=heights_m)

    def __repr__(self) -> str:
        nrow, ncol = self.heights_m.shape
        return (
            f"Terrain({2 * self.half_size_x_m:g} m x {2 * self.half_size_y_m:g} m, heights {nrow}x{ncol} in "
            f"[{self.heights_m.min():.3g}, {self.heights_m.max():.3g}] m, materials "
            f"{self.material_index.shape[0]}x{self.material_index.shape[1]} {list(self.material_names)})"
        )


def _vertex_xy(terrain: Terrain) -> tuple[FloatArray, FloatArray]:
    """Vertex coordinate grids (X, Y), each (nrow, ncol) [m]."""
    xs, ys = terrain.grid_xy()
    return np.meshgrid(xs, ys)


def _along(x: FloatArray, y: FloatArray, direction_rad: float) -> FloatArray:
    """Coordinate [m] along the unit vector at ``direction_rad`` from the world x axis."""
    return x * math.cos(direction_rad) + y * math.sin(direction_rad)


def _raised_cosine(t: FloatArray) -> FloatArray:
    """1 at t <= 0, 0 at t >= 1, C1-smooth in between."""
    t = np.clip(t, 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * t))


# ---------------------------------------------------------------------------------------------------------------
# Base builders


def flat(
    half_size_m: float | tuple[float, float] = 50.0,
    resolution: int | tuple[int, int] = 64,
    material: str = "concrete",
) -> Terrain:
    """Level terrain at z = 0.

    Args:
        half_size_m: Half extent [m], a float or (x, y).
        resolution: Vertices per axis, an int or (n_x, n_y); each in [2, 4096].
        material: Material of the whole terrain.

    Returns:
        The terrain, with a 1×1 material grid.
    """
    half_x, half_y = _pair(half_size_m)
    n_x, n_y = _counts(resolution)
    return Terrain(np.zeros((n_y, n_x)), half_x, half_y, (material,), np.zeros((1, 1), dtype=_MATERIAL_DTYPE))
