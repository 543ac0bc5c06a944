"""Seeded heightfield terrain, shape primitives and material maps (pure numpy; no MuJoCo import).

The paper ran its field trials "in an uneven terrain consisting of mostly sand" (Tisland et al. 2022, §3.2, Fig. 4)
and asks how the controllers "handle transitions between different terrain types" (§6). This package builds such
ground: a :class:`Terrain` is a height grid plus a material grid over the same rectangle, centred on the world
origin. It has no equation of the paper; the vehicle (:mod:`.vehicle`) turns heights into a MuJoCo hfield
(:func:`hfield_arrays`) and material names into contact properties (:mod:`tracksim.physics.materials`), and the Rerun
logger draws it (:func:`terrain_mesh`).

Geometry (checked against ``mujoco.mj_ray`` in ``tests/test_terrain.py``):

* ``heights_m[row, col]`` is the vertex at x = −half_size_x_m + col·dx, y = −half_size_y_m + row·dy, with
  dx = 2·half_size_x_m/(ncol − 1) and dy = 2·half_size_y_m/(nrow − 1): MuJoCo's hfield layout (row → y, row 0 at
  −y; column → x).
* Between vertices the surface is MuJoCo's: two triangles per cell split along the diagonal from vertex (row, col) to
  (row + 1, col + 1) (``engine_ray.c`` and the collision prisms of ``mjc_ConvexHField`` use the same split). So
  :meth:`Terrain.height_at` is the piecewise-linear interpolant on those triangles, not a bilinear patch: bilinear
  differs from what the vehicle touches by up to |h00 − h10 − h01 + h11|/4 per cell (centimetres on rough sand).
* :func:`hfield_arrays` gives the MuJoCo arrays for the MjSpec ``userdata`` route, run-time writes to
  ``m.hfield_data`` and, with ``xml_row_order=True``, the XML/dm_control.mjcf ``elevation`` attribute, whose rows
  MuJoCo 4.0.1 reads in the opposite order (first row at +y).
* ``material_index[row, col]`` is a cell-centred grid over the same rectangle: cell (row, col) covers
  x ∈ [−half_size_x_m + col·wx, −half_size_x_m + (col + 1)·wx) with wx = 2·half_size_x_m/mcol (same in y), so a
  region boundary is resolved to half a material cell. Regions are rasterised at cell centres.

Outside the rectangle, heights and materials are those of the nearest edge point (use :meth:`Terrain.contains`).
Everything is immutable: builders and primitives return new terrains, randomness comes only from a passed
``numpy.random.Generator``.

Modules (everything public is re-exported here, so ``from tracksim.physics.terrain import ...`` names it):

* :mod:`.grid`: :class:`Terrain` (the grid, its surface and material lookups) and the level base :func:`flat`.
* :mod:`.kinds`: the scenario's terrain kinds (flat, fractal), each building its base surface, and how a
  ``[terrain]`` table becomes a terrain. A new terrain kind is one class there.
* :mod:`.roughness`: random heights, :func:`fractal` (fBm) and ISO 8608 roughness (``[terrain.roughness]``).
* :mod:`.features`: shape features added to the heights (ramp, step, bump, ditch, level pad), each a table with
  ``apply(terrain)``. A new feature is one class there.
* :mod:`.regions`: material regions (half-plane, rectangle, disc) painted onto the material map, each a table with
  ``mask(x, y)``. A new region shape is one class there.
* :mod:`.export`: MuJoCo hfield arrays and the Rerun triangle mesh.
* :mod:`.presets`: the ready-made terrains of the shipped scenarios.
* :mod:`.dem`: DEM and material-map rasters (GeoTIFF, plain grids) sampled onto a site's grid (imported on its
  own: it is not re-exported here).
"""

from tracksim.physics.terrain.export import (
    DEFAULT_BASE_THICKNESS_M,
    MIN_ELEVATION_M,
    hfield_arrays,
    material_rgb,
    terrain_mesh,
)
from tracksim.physics.terrain.features import Bump, Feature, Pad, Slope, Step, TerrainFeature, Trench
from tracksim.physics.terrain.grid import Terrain, flat
from tracksim.physics.terrain.kinds import FlatTerrain, FractalTerrain, TerrainKind, TerrainTable
from tracksim.physics.terrain.presets import rough_course, transition
from tracksim.physics.terrain.regions import (
    Disc,
    HalfPlane,
    Rectangle,
    Region,
    RegionShape,
    uniform,
    with_material_regions,
)
from tracksim.physics.terrain.roughness import (
    ISO8608_GD_N0_M3,
    ISO8608_N0_CPM,
    ISO8608_WAVINESS,
    Roughness,
    fractal,
    iso8608_heights,
    with_iso8608_roughness,
)

__all__ = [
    "material_rgb",
    "Bump",
    "Disc",
    "Feature",
    "FlatTerrain",
    "FractalTerrain",
    "HalfPlane",
    "Pad",
    "Rectangle",
    "Region",
    "RegionShape",
    "Roughness",
    "Slope",
    "Step",
    "Terrain",
    "TerrainFeature",
    "TerrainKind",
    "TerrainTable",
    "Trench",
    "flat",
    "fractal",
    "hfield_arrays",
    "rough_course",
    "terrain_mesh",
    "transition",
    "uniform",
    "with_iso8608_roughness",
    "iso8608_heights",
    "ISO8608_GD_N0_M3",
    "ISO8608_N0_CPM",
    "ISO8608_WAVINESS",
    "MIN_ELEVATION_M",
    "DEFAULT_BASE_THICKNESS_M",
    "with_material_regions",
]
