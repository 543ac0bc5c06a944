"""A terrain for MuJoCo and Rerun: hfield arrays (:func:`hfield_arrays`) and a coloured triangle mesh
(:func:`terrain_mesh`).

The hfield arrays reproduce :meth:`Terrain.height_at` exactly at the vertices and, between them, on MuJoCo's own
triangle split; the mesh uses the same split, so what Rerun draws is what the vehicle touches.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from tracksim.physics.materials import MATERIALS
from tracksim.physics.terrain.grid import FloatArray, Terrain

MIN_ELEVATION_M = 1e-6
"""hfield elevation_z [m] used for a perfectly flat field (MuJoCo needs elevation_z > 0)."""

DEFAULT_BASE_THICKNESS_M = 1.0
"""hfield base_z [m]: thickness of the solid box under the lowest terrain point."""

_FLAT_RANGE_M = 1e-9  # height ranges below this are treated as perfectly flat


def hfield_arrays(
    terrain: Terrain,
    base_thickness_m: float = DEFAULT_BASE_THICKNESS_M,
    *,
    xml_row_order: bool = False,
    z_range_m: tuple[float, float] | None = None,
) -> tuple[npt.NDArray[np.float32], FloatArray, float]:
    """Arrays for a MuJoCo hfield whose surface equals :meth:`Terrain.height_at`.

    Use with ``nrow, ncol = terrain.heights_m.shape`` and the hfield geom at position (0, 0, geom_z_offset_m) with
    identity orientation. ``data01`` spans exactly [0, 1], so MuJoCo's compile-time normalisation leaves it
    unchanged. Three routes, each checked with ``mj_ray`` in ``tests/test_terrain.py``:

    * MjSpec: ``spec.add_hfield(name=..., nrow=nrow, ncol=ncol, size=size4, userdata=data01)``.
    * Run time, into a compiled model with the same nrow, ncol and half sizes: ``m.hfield_data[adr:adr +
      nrow*ncol] = data01`` and ``m.hfield_size[id] = size4``. MuJoCo does not normalise run-time writes, and in
      4.0.1 it ignores run-time changes of a world geom's ``geom_pos`` (``geom_xpos`` keeps the compiled value), so
      pass the compiled model's fixed ``z_range_m`` = (geom z, geom z + elevation_z) to express the heights
      relative to it.
    * XML / dm_control.mjcf: ``asset.add("hfield", ..., size=size4, elevation=data01)`` **with**
      ``xml_row_order=True``: MuJoCo 4.0.1 reads the ``elevation`` attribute top row first (its first listed row
      lands at +y, like a PNG), the reverse of ``userdata`` and ``m.hfield_data``. The XML text keeps ~6
      significant digits (~1e-6·elevation_z).

    Args:
        terrain: The terrain.
        base_thickness_m: base_z [m] (> 0): MuJoCo fills a solid box of this depth under the lowest point, i.e.
            z ∈ [min − base_z, min] in the world; 1 m by default, plenty below any contact.
        xml_row_order: Return data01 with its rows reversed, for the XML ``elevation`` attribute.
        z_range_m: World heights (low, high) [m] that data 0 and 1 stand for, instead of the terrain's (min, max);
            must contain every height. For run-time writes only: at compile time MuJoCo rescales data to [0, 1].

    Returns:
        (data01, size4, geom_z_offset_m): data01 (nrow·ncol,) float32 heights normalised to [0, 1], row-major (row 0
        at −y, or at +y with ``xml_row_order``); size4 [m] = [half_size_x_m, half_size_y_m, elevation_z, base_z] with
        elevation_z = max − min (or :data:`MIN_ELEVATION_M` for a perfectly flat field, whose data01 is then all
        zero); geom_z_offset_m = min height [m].
    """
    heights = terrain.heights_m
    if z_range_m is None:
        low = float(heights.min())
        elevation = float(heights.max()) - low
    else:
        low, high = z_range_m
        # a run-time write must fit the compiled hfield's range (a contract with the caller, not a config value)
        if not (low <= float(heights.min()) and high >= max(float(heights.max()), low + MIN_ELEVATION_M)):
            raise ValueError(f"z_range_m: ({low:g}, {high:g}) does not contain the heights "
                             f"[{heights.min():g}, {heights.max():g}] m")
        elevation = high - low
    if elevation <= _FLAT_RANGE_M:
        data01 = np.zeros(heights.size, dtype=np.float32)
        elevation = MIN_ELEVATION_M
    else:
        normalised = (heights - low) / elevation
        data01 = (normalised[::-1] if xml_row_order else normalised).astype(np.float32).ravel()
    size4 = np.array([terrain.half_size_x_m, terrain.half_size_y_m, elevation, base_thickness_m])
    return data01, size4, low


def _material_rgb(name: str, colors: Mapping[str, Sequence[float]] | None) -> np.ndarray:
    if colors is not None and name in colors:
        rgb = np.asarray(colors[name], dtype=np.float64)
        return rgb * 255.0 if rgb.max() <= 1.0 else rgb  # accept 0–1 floats (MuJoCo style) or 0–255
    if name in MATERIALS:
        return np.asarray(MATERIALS[name].rgb, dtype=np.float64) * 255.0
    hue = zlib.crc32(name.encode()) & 0xFFFFFF  # stable colour for names without one
    return np.array([(hue >> 16) & 255, (hue >> 8) & 255, hue & 255], dtype=np.float64)


def material_rgb(name: str) -> npt.NDArray[np.float64]:
    """The drawing colour (0–255 RGB) of a material, as :func:`terrain_mesh` uses it."""
    return _material_rgb(name, None)


def _strided(n: int, stride: int) -> npt.NDArray[np.intp]:
    idx = np.arange(0, n, stride)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def terrain_mesh(
    terrain: Terrain,
    stride: int = 1,
    colors: Mapping[str, Sequence[float]] | None = None,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32], npt.NDArray[np.uint8]]:
    """Triangle mesh of the terrain in world coordinates, for ``rerun.Mesh3D`` (no transform needed).

    Triangles follow MuJoCo's split of each cell (diagonal (row, col)–(row + 1, col + 1)) and wind counter-clockwise
    seen from above (normals up). With ``stride`` > 1 every stride-th vertex is kept, plus the last row and column so
    the mesh covers the whole rectangle. Vertex colours are the material colour (from ``colors``, else
    ``materials.MATERIALS[name].rgb`` in [0, 1], else a stable colour from the name) scaled by 0.85 at the
    lowest to 1.15 at the highest point.

    Args:
        terrain: The terrain.
        stride: Vertex decimation (>= 1).
        colors: Optional colour per material name, 0–255 or 0–1 RGB, overriding the defaults.

    Returns:
        (vertices (N, 3) float32 [m], triangles (M, 3) uint32, vertex_colors (N, 3) uint8) with
        M = 2·(nr − 1)·(nc − 1) for the nr × nc kept vertices.
    """
    nrow, ncol = terrain.heights_m.shape
    rows, cols = _strided(nrow, stride), _strided(ncol, stride)
    xs, ys = terrain.grid_xy()
    xx, yy = np.meshgrid(xs[cols], ys[rows])
    zz = terrain.heights_m[np.ix_(rows, cols)]
    vertices = np.stack([xx, yy, zz], axis=-1).reshape(-1, 3).astype(np.float32)

    nr, nc = zz.shape
    ids = np.arange(nr * nc, dtype=np.uint32).reshape(nr, nc)
    a, b, c, d = ids[:-1, :-1], ids[:-1, 1:], ids[1:, :-1], ids[1:, 1:]
    triangles = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])

    palette = np.stack([_material_rgb(name, colors) for name in terrain.material_names])
    base = palette[terrain.material_index_at(xx, yy)].reshape(-1, 3)
    span = float(zz.max() - zz.min())
    shade = 0.85 + 0.3 * ((zz - zz.min()) / span if span > 0 else np.full_like(zz, 0.5))
    vertex_colors = np.clip(base * shade.reshape(-1, 1), 0, 255).round().astype(np.uint8)
    return vertices, triangles, vertex_colors
