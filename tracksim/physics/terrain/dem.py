"""Terrain from a digital elevation model and materials from a classified map: raster files sampled onto the
simulated grid of a site (:class:`tracksim.core.geo.SiteFrame`).

Sources: a GeoTIFF (read with rasterio; any CRS with a geotransform, e.g. UTM, a national grid or EPSG:4326 as most
public DEMs come) or a plain grid without georeference (``.npy``, ``.csv``, 16-bit ``.png``), whose spacing
``file_cell_m`` the user gives and whose centre is the site origin (row 0 the north edge, as in an image).

Resampling in one step: every vertex of the simulated grid (site frame, spacing ``cell_m``) is transformed into
the file's CRS (pyproj, :meth:`SiteFrame.from_local`), located in the file's pixel grid through the inverse
geotransform (rasterio's affine maps pixel corners; a pixel's value sits at its centre, +0.5) and interpolated:
bilinear between the four surrounding pixel centres for heights, the nearest pixel for classes. Only the window
of pixels those vertices touch (plus one pixel) is read (``rasterio.windows.Window``; a ``.npy`` is memory-mapped),
so a file far larger than memory is never read whole.

Nodata (the file's nodata value, or non-finite values) is filled with the value of the nearest valid pixel of the
window (Euclidean distance in pixels, ``scipy.ndimage.distance_transform_edt``); the filled pixels are counted in
the run's ``meta.json``. Problems (no CRS and no spacing, a route outside the file, only nodata, a corrupt file, a
window too large) are :class:`tracksim.core.geo.GeoInputError` naming the key.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
import numpy.typing as npt
from pydantic import model_validator

from tracksim.core.config import Table, Text, real, rule_error
from tracksim.core.geo import GeoInputError, SiteFrame, crs_of, metres_per_degree
from tracksim.physics.materials import MaterialName

__all__ = ["DemKeys", "MAX_WINDOW_PIXELS", "MaterialMap", "RasterFile", "SampledRaster", "file_sha256",
           "open_raster", "polygon_classes", "sample_raster"]

#: Most file pixels one window may hold (float32: 200 MB); a larger window needs a coarser file or a smaller area.
MAX_WINDOW_PIXELS = 50_000_000
PLAIN_SUFFIXES = (".npy", ".csv", ".png")
GEOTIFF_SUFFIXES = (".tif", ".tiff", ".gtiff")


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@dataclass(frozen=True)
class RasterFile:
    """An opened raster: its CRS, pixel grid and a window reader.

    Attributes:
        path: The file.
        crs: Its ``pyproj.CRS``; None for a plain grid (then its coordinates are the site frame's).
        shape: (rows, cols) of pixels.
        inverse: Coefficients (a, b, c, d, e, f) with col = a·X + b·Y + c, row = d·X + e·Y + f at pixel corners,
            (X, Y) in the file's CRS.
        forward: The geotransform (pixel corner (col, row) → (X, Y)) as the same six coefficients.
        pixel_size_m: Approximate pixel size [m] (for messages and default cell sizes).
        nodata: The nodata value, or None.
        read: ``read(row0, row1, col0, col1)`` → float array of those pixels, NaN where nodata.
    """

    path: Path
    crs: Any
    shape: tuple[int, int]
    inverse: tuple[float, ...]
    forward: tuple[float, ...]
    pixel_size_m: float
    nodata: float | None
    read: Any = field(repr=False)

    def centre(self) -> tuple[float, float]:
        """Centre of the file's extent in its CRS."""
        a, b, c, d, e, f = self.forward
        col, row = 0.5 * self.shape[1], 0.5 * self.shape[0]
        return a * col + b * row + c, d * col + e * row + f

    def pixel_of(self, x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]
                 ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Fractional (row, col) of the pixel centres at (x, y) in the file's CRS (0 = the first pixel's centre)."""
        a, b, c, d, e, f = self.inverse
        return d * x + e * y + f - 0.5, a * x + b * y + c - 0.5


def _masked(values: npt.NDArray[Any], nodata: float | None, scale: float = 1.0) -> npt.NDArray[np.float32]:
    out = np.asarray(values, dtype=np.float32) * np.float32(scale)
    bad = ~np.isfinite(out)
    if nodata is not None and math.isfinite(nodata):
        bad |= np.asarray(values) == nodata
    out[bad] = np.nan
    return out


def open_raster(path: str | Path, *, file_cell_m: float | None = None, height_scale_m: float = 1.0,
                key: str = "file", site_scaled: bool = True) -> RasterFile:
    """Open a GeoTIFF or a plain grid (see the module docstring).

    Args:
        path: The file.
        file_cell_m: Pixel spacing of a file without a CRS [m] (required there).
        height_scale_m: Metres per count of a 16-bit PNG (and a factor on any plain grid's values) [m].
        key: The scenario key named in errors.
        site_scaled: Apply ``height_scale_m`` (heights); False for class maps.

    Raises:
        GeoInputError: a missing, corrupt or unsupported file, or a file without CRS and without ``file_cell_m``.
    """
    path = Path(path)
    name = str(path)
    if not path.is_file():
        raise GeoInputError(key, name, "file not found" if not path.exists() else "not a file")
    suffix = path.suffix.lower()
    if suffix in GEOTIFF_SUFFIXES:
        return _open_geotiff(path, file_cell_m, key)
    if suffix not in PLAIN_SUFFIXES:
        raise GeoInputError(key, name, f"unsupported raster type {suffix!r}: a GeoTIFF ({', '.join(GEOTIFF_SUFFIXES)})"
                                       f" or a plain grid ({', '.join(PLAIN_SUFFIXES)})")
    try:
        if suffix == ".npy":
            grid = np.load(path, mmap_mode="r", allow_pickle=False)
        elif suffix == ".csv":
            grid = np.loadtxt(path, delimiter=",", dtype=np.float64, ndmin=2)
        else:
            from PIL import Image

            with Image.open(path) as image:
                grid = np.array(image)
    except Exception as exc:  # numpy, Pillow: any failure to parse is a corrupt file
        raise GeoInputError(key, name, f"cannot read the grid ({type(exc).__name__}: {exc})") from None
    if grid.ndim != 2 or min(grid.shape) < 2:
        raise GeoInputError(key, name, f"a grid must be 2-D with at least 2×2 values, not shape {grid.shape}")
    if file_cell_m is None:
        raise GeoInputError("file_cell_m", None, f"{name} has no CRS and no spacing: give file_cell_m (the "
                                                  "grid's spacing [m])")
    scale = height_scale_m if site_scaled else 1.0
    rows, cols = grid.shape
    # plain grid: centred on the site origin, row 0 at the north edge; (X, Y) are site metres
    forward = (file_cell_m, 0.0, -0.5 * cols * file_cell_m, 0.0, -file_cell_m, 0.5 * rows * file_cell_m)
    inverse = (1.0 / file_cell_m, 0.0, 0.5 * cols, 0.0, -1.0 / file_cell_m, 0.5 * rows)
    return RasterFile(path, None, (rows, cols), inverse, forward, float(file_cell_m), None,
                      lambda r0, r1, c0, c1: _masked(grid[r0:r1, c0:c1], None, scale))


def _open_geotiff(path: Path, file_cell_m: float | None, key: str) -> RasterFile:
    import rasterio
    from rasterio.errors import RasterioIOError
    from rasterio.windows import Window

    try:
        src = rasterio.open(path)
        transform, shape, nodata, crs = src.transform, (src.height, src.width), src.nodata, src.crs
    except (RasterioIOError, OSError) as exc:
        raise GeoInputError(key, str(path), f"cannot read the GeoTIFF ({' '.join(str(exc).split())})") from None
    if transform.is_identity or crs is None:
        src.close()
        if crs is None and (file_cell_m is None or not transform.is_identity):
            raise GeoInputError(key, str(path), "the GeoTIFF has no CRS: give it one (e.g. gdal_edit.py -a_srs) "
                                                "or, for a local grid, drop its geotransform and give file_cell_m")
        raise GeoInputError(key, str(path), "the GeoTIFF has a CRS but no geotransform")
    pyproj_crs = crs_of(crs.to_wkt())
    pixel = math.sqrt(abs(transform.a * transform.e - transform.b * transform.d))
    if pyproj_crs.is_geographic:
        inverse_t = ~transform
        lat = transform.d * 0.5 * shape[1] + transform.e * 0.5 * shape[0] + transform.f
        east, north = metres_per_degree(lat)
        pixel = math.sqrt(abs(transform.a) * east * abs(transform.e) * north)
    else:
        inverse_t = ~transform
        pixel *= float(pyproj_crs.axis_info[0].unit_conversion_factor) if pyproj_crs.axis_info else 1.0

    def read(r0: int, r1: int, c0: int, c1: int) -> npt.NDArray[np.float32]:
        try:
            with rasterio.open(path) as handle:
                return _masked(handle.read(1, window=Window(c0, r0, c1 - c0, r1 - r0)), nodata)
        except (RasterioIOError, OSError) as exc:  # a truncated file fails only when its blocks are read
            raise GeoInputError(key, str(path), f"cannot read the GeoTIFF's pixels "
                                                f"({' '.join(str(exc).split())})") from None

    src.close()
    coeff = tuple(float(v) for v in (inverse_t.a, inverse_t.b, inverse_t.c, inverse_t.d, inverse_t.e, inverse_t.f))
    forward = tuple(float(v) for v in (transform.a, transform.b, transform.c, transform.d, transform.e, transform.f))
    return RasterFile(path, pyproj_crs, shape, coeff, forward, pixel, None if nodata is None else float(nodata), read)


@dataclass(frozen=True)
class SampledRaster:
    """A raster sampled onto site-frame points.

    Attributes:
        values: The values at the points (heights [m] or class codes), nodata filled.
        window: (row0, row1, col0, col1) of the file's pixels read.
        nodata_filled: Pixels of the window that were nodata and got their nearest valid pixel's value.
    """

    values: npt.NDArray[np.float64]
    window: tuple[int, int, int, int]
    nodata_filled: int


def _file_xy(raster: RasterFile, frame: SiteFrame | None, x_m: npt.NDArray[np.float64],
             y_m: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    if raster.crs is None:
        return x_m, y_m
    if frame is None:
        raise GeoInputError("origin_lat_deg", None, f"{raster.path} is geo-referenced: the site needs an origin")
    return frame.from_local(x_m, y_m, raster.crs)


def _outside_by_m(raster: RasterFile, rows: npt.NDArray[np.float64], cols: npt.NDArray[np.float64]) -> float:
    """How far [m] the farthest of the fractional pixel positions lies outside the file's pixel centres."""
    n_rows, n_cols = raster.shape
    over = max(float(-rows.min()), float(rows.max()) - (n_rows - 1), float(-cols.min()),
               float(cols.max()) - (n_cols - 1))
    return over * raster.pixel_size_m


def sample_raster(raster: RasterFile, frame: SiteFrame | None, x_m: npt.NDArray[np.float64],
                  y_m: npt.NDArray[np.float64], *, nearest: bool = False, key: str = "file",
                  route_xy_m: npt.NDArray[np.float64] | None = None) -> SampledRaster:
    """The raster at site-frame points (x_m, y_m) [m] (any equal shapes): bilinear, or the nearest pixel.

    Raises:
        GeoInputError: the route (``route_xy_m``, (n, 2)) or the points lie outside the file (by how much), the
            window exceeds :data:`MAX_WINDOW_PIXELS`, or it holds only nodata.
    """
    shape = np.shape(x_m)
    fx, fy = _file_xy(raster, frame, np.ravel(x_m), np.ravel(y_m))
    rows, cols = raster.pixel_of(fx, fy)
    tolerance = 1e-6
    if route_xy_m is not None and len(route_xy_m):
        rx, ry = _file_xy(raster, frame, route_xy_m[:, 0], route_xy_m[:, 1])
        r_rows, r_cols = raster.pixel_of(rx, ry)
        outside = _outside_by_m(raster, r_rows, r_cols)
        if outside > tolerance * raster.pixel_size_m:
            raise GeoInputError(key, str(raster.path), f"the route lies up to {outside:.1f} m outside the file's "
                                                       "extent (its pixel centres)")
    outside = _outside_by_m(raster, rows, cols)
    if outside > tolerance * raster.pixel_size_m:
        raise GeoInputError(key, str(raster.path), f"the terrain window extends {outside:.1f} m beyond the file's "
                                                   "extent: reduce margin_m or give bounds inside the file")
    n_rows, n_cols = raster.shape
    rows, cols = np.clip(rows, 0, n_rows - 1), np.clip(cols, 0, n_cols - 1)
    r0, r1 = int(np.floor(rows.min())), min(int(np.floor(rows.max())) + 2, n_rows)
    c0, c1 = int(np.floor(cols.min())), min(int(np.floor(cols.max())) + 2, n_cols)
    pixels = (r1 - r0) * (c1 - c0)
    if pixels > MAX_WINDOW_PIXELS:
        raise GeoInputError(key, str(raster.path), f"the window needs {r1 - r0}×{c1 - c0} = {pixels:.3g} file "
                                                   f"pixels; at most {MAX_WINDOW_PIXELS:.0e} (a coarser file, a "
                                                   "smaller margin_m or bounds)")
    block = raster.read(r0, r1, c0, c1)
    missing = np.isnan(block)
    filled = int(missing.sum())
    if filled == block.size:
        raise GeoInputError(key, str(raster.path), "only nodata under the route (every pixel of the window)")
    if filled:
        from scipy.ndimage import distance_transform_edt

        nearest_index = distance_transform_edt(missing, return_distances=False, return_indices=True)
        block = block[tuple(nearest_index)]
    lr, lc = rows - r0, cols - c0
    if nearest:
        values = block[np.rint(lr).astype(np.intp), np.rint(lc).astype(np.intp)].astype(np.float64)
    else:
        from scipy.ndimage import map_coordinates

        values = map_coordinates(block.astype(np.float64), [lr, lc], order=1, mode="nearest")
    return SampledRaster(values.reshape(shape), (r0, r1, c0, c1), filled)


def polygon_classes(features: list[tuple[str, list[npt.NDArray[np.float64]]]], x_m: npt.NDArray[np.float64],
                    y_m: npt.NDArray[np.float64], materials: list[str]) -> npt.NDArray[np.intp]:
    """Index into ``materials`` at points (x_m, y_m) painted by polygons: ``features`` is (material, rings) with
    site-frame rings ((n, 2) arrays, the first the outer boundary, the others holes); later features win; points
    in none get −1."""
    from matplotlib.path import Path as PolygonPath

    points = np.column_stack([np.ravel(x_m), np.ravel(y_m)])
    index = np.full(points.shape[0], -1, dtype=np.intp)
    for material, rings in features:
        inside = PolygonPath(rings[0]).contains_points(points)
        for hole in rings[1:]:
            inside &= ~PolygonPath(hole).contains_points(points)
        index[inside] = materials.index(material)
    return index.reshape(np.shape(x_m))


# ---------------------------------------------------------------------------------------------------------------
# The scenario keys ([terrain] kind = "dem" and [terrain.material_map]); the schema joins them to the terrain union


if TYPE_CHECKING:   # mypy cannot evaluate real(); a coordinate is a float
    _Coordinate: TypeAlias = float
else:
    _Coordinate = real("[-1e7, 1e7] m")


class MaterialMap(Table):
    """Materials from a map (``[terrain.material_map]``): a classified raster (GeoTIFF in any CRS, or a plain grid;
    nearest pixel) with ``classes``, or GeoJSON polygons whose ``property`` names the material. Painted over the
    base material and the [[terrain.regions]]; cells of an unknown class, of nodata or outside every polygon keep the
    base material (counted in the run's meta.json)."""

    file: Text
    """The map, relative to the scenario file: .tif/.tiff (classes), .npy/.csv/.png (classes, a plain grid centred
    on the site origin), or .geojson/.json (polygons)."""
    classes: dict[Text, MaterialName] = {}
    """Raster class code → material, e.g. { 1 = "dry-sand", 2 = "concrete" } (a raster map needs at least one)."""
    property: Text = "material"
    """GeoJSON: the feature property holding the material name."""
    crs: Text | None = None
    """GeoJSON: CRS of the polygons (e.g. "EPSG:32632"); unset = WGS84 lon/lat (RFC 7946)."""
    file_cell_m: real("(0, 1e4] m") | None = None
    """Pixel spacing of a plain grid (no CRS) [m]."""

    @model_validator(mode="after")
    def _classes_for_rasters(self) -> MaterialMap:
        polygons = self.file.lower().endswith((".geojson", ".json"))
        if not polygons and not self.classes:
            raise rule_error("classes", {}, "a classified raster needs classes = { <code> = \"<material>\", … }")
        for code in self.classes:
            try:
                int(code)
            except ValueError:
                raise rule_error(f"classes.{code}", self.classes[code], "class codes are integers") from None
        return self


class DemKeys(Table):
    """The keys of ``[terrain] kind = "dem"``: heights from a digital elevation model
    (``tracksim.physics.terrain.dem``); the terrain covers the route's bounding box plus margin_m (or bounds),
    centred on the site origin."""

    file: Text
    """The DEM, relative to the scenario file: a GeoTIFF (.tif/.tiff, any CRS with a geotransform; a geographic one
    such as EPSG:4326 is reprojected to the site frame) or a plain grid (.npy, .csv, 16-bit .png) with file_cell_m,
    centred on the site origin, row 0 at the north edge."""
    file_cell_m: real("(0, 1e4] m") | None = None
    """Pixel spacing of a plain grid (a file without CRS) [m]; required there."""
    height_scale_m: real("(0, 1e3] m") = 1.0
    """Metres per count of a plain grid (a 16-bit PNG: e.g. 0.01 for centimetres) [m]."""
    cell_m: real("[0.01, 1e3] m") | None = None
    """Vertex spacing of the simulated grid after resampling (bilinear heights, nearest classes) [m]; unset = the
    file's pixel size."""
    margin_m: real("[0, 1e4] m") = 20.0
    """Margin around the route's bounding box [m] (ignored with bounds)."""
    bounds: tuple[_Coordinate, _Coordinate, _Coordinate, _Coordinate] | None = None
    """[x_min_m, y_min_m, x_max_m, y_max_m] in the site frame; unset = the route's bounding box ± margin_m. The
    terrain is centred on the site origin, so it covers ±max(|x|) × ±max(|y|) of these."""
    material_map: MaterialMap | None = None
    """Materials from a map ([terrain.material_map]); unset = the base material and the regions."""

    @model_validator(mode="after")
    def _ordered_bounds(self) -> DemKeys:
        if self.bounds is not None and not (self.bounds[2] > self.bounds[0] and self.bounds[3] > self.bounds[1]):
            raise rule_error("bounds", list(self.bounds), "must be [x_min, y_min, x_max, y_max] with max > min")
        return self
