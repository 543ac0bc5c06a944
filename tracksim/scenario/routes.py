"""Route files of a ``[path] shape = "waypoints"``: GeoJSON, GPX and CSV, read into points and the CRS they are in.

* GeoJSON (RFC 7946): a ``LineString`` geometry, a Feature holding one, or a FeatureCollection with exactly one
  line (a ``MultiLineString`` of one line counts); coordinates ``[longitude, latitude]`` on WGS84 (the standard
  dropped the ``crs`` member: a file in another CRS needs ``path.crs``).
* GPX 1.0/1.1 (gpxpy): the first route's points, else the points of the first track's segments in order; always
  WGS84 ``lat``/``lon``.
* CSV: a header row naming the columns. ``lat_deg``, ``lon_deg`` (also ``lat``/``latitude``, ``lon``/``lng``/
  ``longitude``): WGS84 degrees. ``x_m``, ``y_m`` (also ``x``/``easting``, ``y``/``northing``): site metres, or
  coordinates in ``path.crs``. No header: two numeric columns x_m, y_m in site metres. A header naming neither
  pair is refused, so degrees are never read as metres.

The points come back with their CRS (None for site metres); :mod:`.load` converts them into the site frame with the
same transform as the DEM (:class:`tracksim.core.geo.SiteFrame`).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tracksim.core.geo import GEOGRAPHIC_CRS, GeoInputError

__all__ = ["Route", "read_route"]

_LAT = ("lat_deg", "lat", "latitude")
_LON = ("lon_deg", "lon", "lng", "long", "longitude")
_X = ("x_m", "x", "easting", "east_m")
_Y = ("y_m", "y", "northing", "north_m")


@dataclass(frozen=True)
class Route:
    """Points of a route file.

    Attributes:
        points: (x, y) pairs: (lon, lat) [deg] for a geographic file, else (x, y) in ``crs`` or site metres.
        crs: The points' CRS ("EPSG:4326" for lon/lat), or None for site-frame metres.
    """

    points: tuple[tuple[float, float], ...]
    crs: str | None


def read_route(path: Path, crs: str | None, key: str = "file") -> Route:
    """The route in ``path`` (.geojson/.json, .gpx or .csv; see the module docstring).

    Raises:
        GeoInputError: a missing or unreadable file, no line, no points, no coordinate columns, a bad number.
    """
    name = str(path)
    if not path.is_file():
        raise GeoInputError(key, name, "waypoint file not found" if not path.exists()
                            else "waypoint path is not a file")
    suffix = path.suffix.lower()
    default_crs: str | None
    try:
        if suffix in (".geojson", ".json"):
            points, default_crs = _geojson_points(path, key), GEOGRAPHIC_CRS
        elif suffix == ".gpx":
            if crs not in (None, GEOGRAPHIC_CRS):
                raise GeoInputError("crs", crs, "GPX is always WGS84 (EPSG:4326)")
            points, default_crs = _gpx_points(path, key), GEOGRAPHIC_CRS
        elif suffix == ".csv":
            points, geographic = _csv_points(path, key)
            default_crs = GEOGRAPHIC_CRS if geographic else None
            if geographic and crs not in (None, GEOGRAPHIC_CRS):
                raise GeoInputError("crs", crs, f"{name} has latitude/longitude columns (WGS84); crs must be unset")
        else:
            raise GeoInputError(key, name, "a route file is .geojson/.json, .gpx or .csv")
    except (OSError, UnicodeDecodeError) as exc:
        raise GeoInputError(key, name, f"cannot read: {exc}") from None
    for i, (a, b) in enumerate(points):
        if not (math.isfinite(a) and math.isfinite(b)):
            raise GeoInputError(key, name, f"point {i} is not finite")
    chosen = crs if crs is not None else default_crs
    if chosen == GEOGRAPHIC_CRS:
        for i, (lon, lat) in enumerate(points):
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                raise GeoInputError(key, name, f"point {i} (lon {lon:g}, lat {lat:g}) is not a WGS84 longitude/"
                                               "latitude; a file in another CRS needs path.crs")
    return Route(tuple(points), chosen)


def _geojson_points(path: Path, key: str) -> list[tuple[float, float]]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise GeoInputError(key, str(path), f"invalid JSON: {exc}") from None
    lines = list(_lines(data))
    if len(lines) != 1:
        raise GeoInputError(key, str(path), f"a GeoJSON route needs exactly one LineString, found {len(lines)}")
    try:
        points = [(float(c[0]), float(c[1])) for c in lines[0]]
    except (TypeError, ValueError, IndexError):
        raise GeoInputError(key, str(path), "a LineString's coordinates must be [lon, lat] numbers") from None
    if len(points) < 2:
        raise GeoInputError(key, str(path), f"the LineString has {len(points)} point(s); a route needs two")
    return points


def _lines(node: Any) -> Any:
    if not isinstance(node, dict):
        return
    kind = node.get("type")
    if kind == "LineString":
        yield node.get("coordinates") or []
    elif kind == "MultiLineString":
        yield from (node.get("coordinates") or [])
    elif kind == "Feature":
        yield from _lines(node.get("geometry"))
    elif kind == "FeatureCollection":
        for feature in node.get("features") or []:
            yield from _lines(feature)
    elif kind == "GeometryCollection":
        for geometry in node.get("geometries") or []:
            yield from _lines(geometry)


def _gpx_points(path: Path, key: str) -> list[tuple[float, float]]:
    import gpxpy
    import gpxpy.gpx

    try:
        with path.open(encoding="utf-8") as handle:
            gpx = gpxpy.parse(handle)
    except gpxpy.gpx.GPXException as exc:
        raise GeoInputError(key, str(path), f"invalid GPX: {' '.join(str(exc).split())}") from None
    for route in gpx.routes:
        if route.points:
            return [(p.longitude, p.latitude) for p in route.points]
    points = [(p.longitude, p.latitude) for track in gpx.tracks for segment in track.segments for p in segment.points]
    if not points:
        raise GeoInputError(key, str(path), "the GPX has no route or track points")
    return points


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _csv_points(path: Path, key: str) -> tuple[list[tuple[float, float]], bool]:
    """Points of a CSV and whether they are (lon, lat) (see the module docstring)."""
    rows = []
    with path.open(newline="", encoding="utf-8") as handle:
        for line_no, row in enumerate(csv.reader(handle), start=1):
            cells = [c.strip() for c in row]
            if any(cells) and not cells[0].startswith("#"):
                rows.append((line_no, cells))
    if not rows:
        raise GeoInputError(key, str(path), "a path needs at least two distinct points (got 0)")
    header = [c.lower() for c in rows[0][1]]
    first_numeric = len(header) >= 2 and all(_number(c) is not None for c in header[:2])
    if first_numeric:
        columns, geographic, data = (0, 1), False, rows
    else:
        def column(names: tuple[str, ...]) -> int | None:
            return next((header.index(n) for n in names if n in header), None)

        lat, lon, x, y = column(_LAT), column(_LON), column(_X), column(_Y)
        if lat is not None and lon is not None:
            columns, geographic = (lon, lat), True
        elif lat is not None or lon is not None:
            raise GeoInputError(key, str(path), f"the header {','.join(rows[0][1])!r} names only one of latitude "
                                                "and longitude (need lat_deg and lon_deg)")
        elif x is not None and y is not None:
            columns, geographic = (x, y), False
        else:
            raise GeoInputError(key, str(path), f"the header {','.join(rows[0][1])!r} names no coordinate columns: "
                                                "lat_deg, lon_deg (WGS84) or x_m, y_m")
        data = rows[1:]
    points = []
    for line_no, cells in data:
        try:
            points.append((float(cells[columns[0]]), float(cells[columns[1]])))
        except (ValueError, IndexError):
            raise GeoInputError(key, str(path), f"line {line_no}: expected numbers in the coordinate columns, got "
                                                f"{','.join(cells)!r}") from None
    return points, geographic
