"""A scenario's site: the geographic origin, the route converted into the site frame, the DEM window and the
material map, resolved when the file is loaded so that every problem is a one-line error before anything runs.

Order (what each default depends on): the route file is read (:mod:`.routes`); the origin is ``[site]``, else the
route's first point if the route is geographic, else the centre of a geo-referenced DEM; the route is converted into
the site frame (:class:`tracksim.core.geo.SiteFrame`, the same transform as the DEM's); the terrain window is the
course's bounding box ± ``margin_m`` (or ``bounds``), centred on the origin (a :class:`tracksim.physics.terrain.Terrain`
is centred on the world origin) with ``cell_m`` spacing; the DEM is sampled on it
(:mod:`tracksim.physics.terrain.dem`) and its height at the origin becomes the frame's height offset. The sampled
grid is cached per process, so building the terrain after loading does not read the file again.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tracksim.core.geo import GEOGRAPHIC_CRS, GeoInputError, SiteFrame, crs_of

__all__ = ["SiteInfo", "resolve_site"]

#: Most height vertices per axis of the simulated grid (MuJoCo heightfields of this size compile in seconds).
MAX_GRID_VERTICES = 4096
#: Route points are checked against the DEM every this many metres of the course.
_ROUTE_CHECK_SPACING_M = 1.0


@dataclass(frozen=True)
class SiteInfo:
    """What a loaded scenario knows of its site (picklable, no arrays: the grids are rebuilt from the files).

    Attributes:
        frame: The site frame (origin, height offset), or None for a site without georeference (a plain grid
            without [site] and a route in metres).
        dem: The DEM's record for ``meta.json`` (file, sha256, crs, transform, window, cell_m, nodata_filled), or
            None without a DEM terrain.
        material_map: The material map's record (file, sha256, unknown-class cells), or None.
        grid: (half_size_x_m, half_size_y_m, ncol, nrow) of the simulated height grid, or None.
    """

    frame: SiteFrame | None
    dem: dict[str, Any] | None = None
    material_map: dict[str, Any] | None = None
    grid: tuple[float, float, int, int] | None = None
    _dem_args: tuple[Any, ...] | None = field(default=None, repr=False)
    _map_args: tuple[str, Any] | None = field(default=None, repr=False)

    def to_json(self) -> dict[str, Any]:
        """The ``"site"`` record of ``meta.json``."""
        record: dict[str, Any] = self.frame.to_json() if self.frame is not None else {"crs": None}
        if self.dem is not None:
            record["dem"] = self.dem
        if self.material_map is not None:
            record["material_map"] = self.material_map
        return record

    def dem_terrain(self, material: str) -> Any:
        """The DEM's terrain (heights relative to the origin's height, ``material`` everywhere)."""
        from tracksim.physics.terrain import Terrain

        heights, *_ = _dem_heights(*self._dem_args)  # type: ignore[misc]
        half_x, half_y, _, _ = self.grid  # type: ignore[misc]
        return Terrain(heights, half_x, half_y, (material,), np.zeros((1, 1), dtype=np.int16))

    def with_material_map(self, terrain: Any) -> Any:
        """``terrain`` with the material map painted over its materials (cells the map does not classify keep
        theirs)."""
        if self._map_args is None:
            return terrain
        from tracksim.physics.terrain.regions import _resample_materials

        index, xx, yy = _resample_materials(terrain, None)
        (map_names, map_index), _ = _map_indices(*self._map_args, xx, yy)
        names = list(terrain.material_names)
        names += [n for n in map_names if n not in names]
        lookup = np.array([names.index(n) for n in map_names] or [0], dtype=np.intp)
        new = np.where(map_index >= 0, lookup[np.maximum(map_index, 0)], index)
        return dataclasses.replace(terrain, material_names=tuple(names), material_index=new.astype(np.int16))


def _resolve_path(name: str, base_dir: Path) -> Path:
    return Path(name) if Path(name).is_absolute() else base_dir / name


def _geo_frame(site: Any, route: Any, dem: Any) -> SiteFrame | None:
    """The origin: [site], else a geographic route's first point, else a geo-referenced DEM's centre."""
    if site is not None:
        return SiteFrame(site.origin_lat_deg, site.origin_lon_deg)
    if route is not None and route.crs is not None:
        lon, lat = _to_lon_lat(route.points[0], route.crs)
        return SiteFrame(lat, lon)
    if dem is not None and dem.crs is not None:
        lon, lat = _to_lon_lat(dem.centre(), dem.crs)
        return SiteFrame(lat, lon)
    return None


def _to_lon_lat(point: tuple[float, float], crs: Any) -> tuple[float, float]:
    from pyproj import Transformer

    if crs_of(crs).equals(crs_of(GEOGRAPHIC_CRS)):
        return float(point[0]), float(point[1])
    lon, lat = Transformer.from_crs(crs_of(crs), crs_of(GEOGRAPHIC_CRS), always_xy=True).transform(*point)
    return float(lon), float(lat)


def resolve_site(spec: Any, base_dir: Path, route: Any) -> tuple[SiteInfo | None, Any]:
    """The site of a validated scenario ``spec`` and the waypoints in the site frame (None if the path has none
    from a file).

    Args:
        spec: The validated scenario (``schema.ScenarioFile``).
        base_dir: Directory the scenario's file names are relative to.
        route: The path's :class:`.routes.Route`, or None.

    Raises:
        GeoInputError: with ``key`` the dotted scenario key (``terrain.file``, ``path.file``, ``site``…).
    """
    from tracksim.physics.terrain import dem as dem_module

    terrain = spec.terrain if spec.terrain is not None and spec.terrain.kind == "dem" else None
    raster = None
    if terrain is not None:
        dem_keys = terrain
        raster = _prefixed("terrain", lambda: dem_module.open_raster(
            _resolve_path(dem_keys.file, base_dir), file_cell_m=dem_keys.file_cell_m,
            height_scale_m=dem_keys.height_scale_m))
    frame = _geo_frame(spec.site, route, raster)
    if (route is not None and route.crs is not None and terrain is not None and raster is not None
            and raster.crs is None and spec.site is None):
        raise GeoInputError("site", None, f"the DEM {terrain.file} is a plain grid without georeference: a route in "
                                          "geographic coordinates needs [site] origin_lat_deg/origin_lon_deg (the "
                                          "grid's centre)")
    waypoints = None
    if route is not None:
        if route.crs is None:
            waypoints = route.points
        else:
            assert frame is not None   # a route with a CRS has a site frame (_geo_frame)
            points = np.array(route.points)
            x, y = frame.to_local(points[:, 0], points[:, 1], crs=route.crs)
            waypoints = tuple(zip(x.tolist(), y.tolist(), strict=True))
        from tracksim.core.path_shapes import check_waypoints

        problem = check_waypoints(waypoints) if waypoints else "a path needs at least two distinct points (got 0)"
        if problem:
            raise GeoInputError("path.file", spec.path.file, problem)
    if terrain is None:
        return (SiteInfo(frame) if frame is not None else None), waypoints
    course = spec.path.course(waypoints)
    return _dem_site(spec, terrain, raster, frame, course, base_dir), waypoints


def _prefixed(table: str, action: Any) -> Any:
    try:
        return action()
    except GeoInputError as error:
        raise GeoInputError(f"{table}.{error.key}", error.value, error.message) from None


def _dem_site(spec: Any, terrain: Any, raster: Any, frame: SiteFrame | None, course: Any, base_dir: Path) -> SiteInfo:
    from tracksim.physics.terrain import dem as dem_module

    if terrain.bounds is not None:
        x0, y0, x1, y1 = terrain.bounds
    else:
        xy = course.points_xy
        (x0, y0), (x1, y1) = xy.min(axis=0) - terrain.margin_m, xy.max(axis=0) + terrain.margin_m
    cell = terrain.cell_m if terrain.cell_m is not None else raster.pixel_size_m
    half_x, half_y = max(abs(x0), abs(x1)), max(abs(y0), abs(y1))
    ncol, nrow = (int(math.ceil(2.0 * h / cell - 1e-9)) + 1 for h in (half_x, half_y))
    if max(ncol, nrow) > MAX_GRID_VERTICES:
        need = 2.0 * max(half_x, half_y) / (MAX_GRID_VERTICES - 1)
        raise GeoInputError("terrain.cell_m", cell, f"the window ±{half_x:.0f} × ±{half_y:.0f} m at {cell:g} m needs "
                                                    f"{ncol}×{nrow} vertices; at most {MAX_GRID_VERTICES} per axis: "
                                                    f"cell_m ≥ {need:.3g} m, a smaller margin_m or bounds")
    half_x, half_y = 0.5 * (ncol - 1) * cell, 0.5 * (nrow - 1) * cell
    s = np.arange(0.0, course.length_m, _ROUTE_CHECK_SPACING_M)
    route_xy = np.array([course.pose_at(float(v))[:2] for v in s] + [course.points_xy[-1]])
    path = _resolve_path(terrain.file, base_dir)
    stat = path.stat()
    dem_args = (str(path), stat.st_mtime_ns, stat.st_size, terrain.file_cell_m, terrain.height_scale_m, frame,
                half_x, half_y, ncol, nrow, route_xy.tobytes())
    heights, h0, window, filled = _prefixed("terrain", lambda: _dem_heights(*dem_args))
    if frame is not None:
        vertical = [c for c in (raster.crs.sub_crs_list if raster.crs is not None else []) if c.is_vertical]
        frame = dataclasses.replace(frame, height_offset_m=float(h0), height_datum=(
            vertical[0].name if vertical else "the DEM's own vertical datum (the file declares no vertical CRS)"))
    record = {"file": str(path), "sha256": dem_module.file_sha256(path),
              "crs": raster.crs.to_wkt() if raster.crs is not None else None,
              "transform": list(raster.forward), "shape": list(raster.shape), "window_rows_cols": list(window),
              "cell_m": cell, "half_size_m": [half_x, half_y], "vertices": [ncol, nrow],
              "height_at_origin_m": float(h0), "nodata_filled": filled,
              "resampling": "bilinear", "nodata_fill": "nearest valid pixel"}
    info = SiteInfo(frame, record, None, (half_x, half_y, ncol, nrow), dem_args)
    if terrain.material_map is not None:
        info = _with_map(info, terrain, frame, base_dir, half_x, half_y)
    return info


@functools.lru_cache(maxsize=2)
def _dem_heights(path: str, mtime_ns: int, size: int, file_cell_m: float | None, height_scale_m: float,
                 frame: SiteFrame | None, half_x: float, half_y: float, ncol: int, nrow: int,
                 route_bytes: bytes) -> tuple[np.ndarray, float, tuple[int, int, int, int], int]:
    """(heights relative to the origin [m] (nrow, ncol), height at the origin [m], window, nodata pixels filled)."""
    from tracksim.physics.terrain import dem as dem_module

    raster = dem_module.open_raster(path, file_cell_m=file_cell_m, height_scale_m=height_scale_m)
    route_xy = np.frombuffer(route_bytes).reshape(-1, 2)
    x, y = np.meshgrid(np.linspace(-half_x, half_x, ncol), np.linspace(-half_y, half_y, nrow))
    sampled = dem_module.sample_raster(raster, frame, x, y, route_xy_m=route_xy)
    origin = dem_module.sample_raster(raster, frame, np.zeros(1), np.zeros(1), key="origin")
    h0 = float(origin.values[0])
    heights = sampled.values - h0
    heights.setflags(write=False)
    return heights, h0, sampled.window, sampled.nodata_filled


def _with_map(info: SiteInfo, terrain: Any, frame: SiteFrame | None, base_dir: Path, half_x: float,
              half_y: float) -> SiteInfo:
    table = terrain.material_map
    path = _resolve_path(table.file, base_dir)
    if not path.is_file():
        raise GeoInputError("terrain.material_map.file", table.file, f"file not found ({path})")
    polygons = path.suffix.lower() in (".geojson", ".json")
    if polygons:
        features = _prefixed("terrain.material_map", lambda: _polygons(path, table, frame))
        args: tuple[str, Any] = ("polygons", features)
    else:
        from tracksim.physics.terrain import dem as dem_module

        raster = _prefixed("terrain.material_map", lambda: dem_module.open_raster(
            path, file_cell_m=table.file_cell_m, site_scaled=False))
        if raster.crs is not None and frame is None:
            raise GeoInputError("site", None, f"the material map {table.file} is geo-referenced but the site is not: "
                                              "give [site] origin_lat_deg/origin_lon_deg")
        classes = tuple(sorted((int(k), v) for k, v in table.classes.items()))
        args = ("raster", (str(path), table.file_cell_m, frame, classes))
    # the cell counts of the material grid the terrain will have (the height grid's unless material_resolution)
    from tracksim.physics.terrain.grid import _counts

    assert info.grid is not None   # the terrain's extent is known before its material map
    mcol, mrow = _counts(terrain.material_resolution) if terrain.material_resolution is not None else info.grid[2:]
    xx, yy = np.meshgrid(-half_x + (np.arange(mcol) + 0.5) * 2 * half_x / mcol,
                         -half_y + (np.arange(mrow) + 0.5) * 2 * half_y / mrow)
    (names, index), unknown = _prefixed("terrain.material_map", lambda: _map_indices(*args, xx, yy))
    from tracksim.physics.terrain import dem as dem_module

    counts = {name: int(np.sum(index == i)) for i, name in enumerate(names)}
    counts["(base or regions)"] = int(np.sum(index < 0))
    record = {"file": str(path), "sha256": dem_module.file_sha256(path), "kind": args[0], "cells": counts,
              "unknown_class_cells": unknown, "resampling": "nearest"}
    return dataclasses.replace(info, material_map=record, _map_args=args)


def _map_indices(kind: str, source: Any, xx: np.ndarray, yy: np.ndarray) -> tuple[tuple[list[str], np.ndarray], int]:
    """((names, index into names, −1 where the map gives no material), cells of an unknown class or nodata) of a
    material map at the cell centres (xx, yy) [m]."""
    from tracksim.physics.terrain import dem as dem_module

    if kind == "polygons":
        names = sorted({m for m, _ in source})
        return (names, dem_module.polygon_classes(list(source), xx, yy, names)), 0
    path, file_cell_m, frame, classes = source
    raster = dem_module.open_raster(path, file_cell_m=file_cell_m, site_scaled=False)
    sampled = dem_module.sample_raster(raster, frame, xx, yy, nearest=True)
    codes = dict(classes)
    names = sorted(set(codes.values()))
    index = np.full(xx.shape, -1, dtype=np.intp)
    for code, name in codes.items():
        index[sampled.values == code] = names.index(name)
    return (names, index), int((index < 0).sum())


def _polygons(path: Path, table: Any, frame: SiteFrame | None) -> tuple[tuple[str, tuple[np.ndarray, ...]], ...]:
    import json

    from tracksim.physics.materials import MATERIALS

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise GeoInputError("file", str(path), f"invalid JSON: {exc}") from None
    crs = table.crs or GEOGRAPHIC_CRS
    if frame is None:
        raise GeoInputError("file", str(path), "GeoJSON polygons need a geo-referenced site: give [site] "
                                               "origin_lat_deg/origin_lon_deg")
    features = data.get("features", [data]) if isinstance(data, dict) else []
    out = []
    for i, feature in enumerate(features):
        geometry = (feature or {}).get("geometry") or {}
        material = ((feature or {}).get("properties") or {}).get(table.property)
        kind = geometry.get("type")
        if kind not in ("Polygon", "MultiPolygon"):
            continue
        if material not in MATERIALS:
            raise GeoInputError("property", material, f"feature {i} of {path}: {table.property!r} must name a "
                                                      f"material ({', '.join(MATERIALS)})")
        polygons = geometry["coordinates"] if kind == "MultiPolygon" else [geometry["coordinates"]]
        for polygon in polygons:
            rings = []
            for ring in polygon:
                arr = np.asarray(ring, dtype=float)[:, :2]
                x, y = frame.to_local(arr[:, 0], arr[:, 1], crs=crs)
                rings.append(np.column_stack([x, y]))
            out.append((material, tuple(rings)))
    if not out:
        raise GeoInputError("file", str(path), "no Polygon or MultiPolygon feature")
    return tuple(out)
