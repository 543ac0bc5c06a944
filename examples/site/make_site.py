"""Make the example site: a DEM in EPSG:4326, a land-cover raster in UTM 32N and a GeoJSON route, all from
surfaces you can check by hand.

The site origin is 59.9° N, 10.7° E (near Oslo). In the site frame (x east, y north [m], the azimuthal equidistant
plane of ``tracksim.core.geo``) the ground is

    h(x, y) = H0 + G·x + A·sin(2π x / Lx)·cos(2π y / Ly)

with H0 = 120 m (height above the DEM's datum at the origin), G = 0.03 (a 3 % grade eastwards), A = 0.4 m,
Lx = 60 m, Ly = 45 m: the DEM's pixel at (lon, lat) holds h of that point's site coordinates, so any height the
simulation reads can be checked against this formula (``tests/test_site.py`` does). Its pixels are 1e-5° square
(0.56 m east × 1.11 m north at this latitude); a few pixels far from the route are nodata (-9999) to show the fill.

Land cover (UTM zone 32N, EPSG:32632, 1 m pixels): class 1 (dry sand) west of x = 20 m, class 2 (concrete) east of it,
and class 9 (not in the scenario's classes: the base material) in a 10 m square around (−30, −25) m.

Route: a lazy S from the origin, 8 waypoints over about 110 m, as a GeoJSON LineString (RFC 7946 lon/lat).

Usage: ``python examples/site/make_site.py [DIR]`` (default: next to this script). Deterministic: the same files
every time.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

ORIGIN_LAT_DEG, ORIGIN_LON_DEG = 59.9, 10.7
H0_M, GRADE, AMPLITUDE_M, LX_M, LY_M = 120.0, 0.03, 0.4, 60.0, 45.0
NODATA = -9999.0
ROUTE_XY_M = [(0.0, 0.0), (15.0, 2.0), (30.0, 8.0), (42.0, 18.0), (50.0, 30.0), (62.0, 40.0), (78.0, 44.0),
              (95.0, 44.0)]


def height_m(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The analytic ground h(x, y) [m] above the DEM's datum at site coordinates (x, y) [m]."""
    return H0_M + GRADE * x + AMPLITUDE_M * np.sin(2 * math.pi * x / LX_M) * np.cos(2 * math.pi * y / LY_M)


def write_dem(path: Path, half_size_m: float = 160.0, pixel_deg: float = 1e-5) -> None:
    """The DEM: EPSG:4326, square pixels of ``pixel_deg``, covering ±``half_size_m`` around the origin."""
    import rasterio
    from affine import Affine

    from tracksim.core.geo import SiteFrame, metres_per_degree

    frame = SiteFrame(ORIGIN_LAT_DEG, ORIGIN_LON_DEG)
    east, north = metres_per_degree(ORIGIN_LAT_DEG)
    half_lon, half_lat = half_size_m / east, half_size_m / north
    cols, rows = int(2 * half_lon / pixel_deg), int(2 * half_lat / pixel_deg)
    west, top = ORIGIN_LON_DEG - 0.5 * cols * pixel_deg, ORIGIN_LAT_DEG + 0.5 * rows * pixel_deg
    transform = Affine(pixel_deg, 0.0, west, 0.0, -pixel_deg, top)
    lon = west + (np.arange(cols) + 0.5) * pixel_deg
    lat = top - (np.arange(rows) + 0.5) * pixel_deg
    lon_grid, lat_grid = np.meshgrid(lon, lat)
    x, y = frame.to_local(lon_grid, lat_grid)
    heights = height_m(x, y).astype(np.float32)
    heights[(np.hypot(x + 120.0, y - 120.0) < 4.0)] = NODATA  # a hole far from the route
    with rasterio.open(path, "w", driver="GTiff", width=cols, height=rows, count=1, dtype="float32",
                       crs="EPSG:4326", transform=transform, nodata=NODATA, tiled=True, blockxsize=256,
                       blockysize=256, compress="deflate") as dst:
        dst.write(heights, 1)


def write_landcover(path: Path, half_size_m: float = 150.0) -> None:
    """The land cover: EPSG:32632 (UTM 32N), 1 m pixels, classes 1 / 2 / 9 (see the module docstring)."""
    import rasterio
    from affine import Affine

    from tracksim.core.geo import SiteFrame

    frame = SiteFrame(ORIGIN_LAT_DEG, ORIGIN_LON_DEG)
    e0, n0 = frame.from_local([0.0], [0.0], "EPSG:32632")
    size = int(2 * half_size_m)
    west, top = math.floor(e0[0] - half_size_m), math.ceil(n0[0] + half_size_m)
    east = west + np.arange(size) + 0.5
    north = top - np.arange(size) - 0.5
    e_grid, n_grid = np.meshgrid(east, north)
    x, y = frame.to_local(e_grid, n_grid, "EPSG:32632")
    classes = np.where(x < 20.0, 1, 2).astype(np.uint8)
    classes[(np.abs(x + 30.0) < 5.0) & (np.abs(y + 25.0) < 5.0)] = 9
    with rasterio.open(path, "w", driver="GTiff", width=size, height=size, count=1, dtype="uint8",
                       crs="EPSG:32632", transform=Affine(1.0, 0.0, west, 0.0, -1.0, top)) as dst:
        dst.write(classes, 1)


def write_route(path: Path) -> None:
    """The route as a GeoJSON FeatureCollection with one LineString ([lon, lat], RFC 7946)."""
    from tracksim.core.geo import SiteFrame

    frame = SiteFrame(ORIGIN_LAT_DEG, ORIGIN_LON_DEG)
    x, y = np.array(ROUTE_XY_M).T
    lon, lat = frame.from_local(x, y)
    feature = {"type": "Feature", "properties": {"name": "example route"},
               "geometry": {"type": "LineString", "coordinates": [[round(a, 9), round(b, 9)] for a, b in
                                                                  zip(lon, lat, strict=True)]}}
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [feature]}, indent=1) + "\n")


def main(directory: Path) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    write_dem(directory / "dem.tif")
    write_landcover(directory / "landcover.tif")
    write_route(directory / "route.geojson")
    print(f"wrote {directory / 'dem.tif'}, {directory / 'landcover.tif'}, {directory / 'route.geojson'}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent)
