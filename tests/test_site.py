"""Sites: DEM terrain (GeoTIFF in UTM and EPSG:4326, plain grids), material maps, geographic routes, results on the
map, and the one-line errors of bad site input. Checked against the analytic surface the files are written from
and against pyproj's geodesic (``Geod``), which does not go through the site frame's projection."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pyproj import Geod, Transformer
from test_scenario import KINEMATIC, assert_one_line_error, run_cli, write

from tracksim.core.geo import SiteFrame, window_scale_error
from tracksim.output.files import read_run_csv
from tracksim.scenario import ScenarioError
from tracksim.scenario.load import load_scenario

REPO = Path(__file__).resolve().parent.parent
LAT0, LON0 = 59.9, 10.7
GEOD = Geod(ellps="WGS84")
_spec = importlib.util.spec_from_file_location("make_site", REPO / "examples" / "site" / "make_site.py")
make_site = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_site)  # type: ignore[union-attr]


def geodesic_xy(lon: Any, lat: Any) -> tuple[np.ndarray, np.ndarray]:
    """Site (x east, y north) of lon/lat by the azimuthal equidistant definition: distance and azimuth of the
    geodesic from the origin (independent of the PROJ string the site frame uses)."""
    azimuth, _, distance = GEOD.inv(np.full(np.shape(lon), LON0), np.full(np.shape(lat), LAT0), lon, lat)
    a = np.radians(azimuth)
    return distance * np.sin(a), distance * np.cos(a)


def write_geotiff(path: Path, crs: str, height: Any, half_size_m: float = 80.0, pixel_m: float = 0.5,
                  nodata_disc: tuple[float, float, float] | None = None, dtype: str = "float32") -> None:
    """A GeoTIFF in ``crs`` whose pixel centres hold ``height(x, y)`` of their site coordinates."""
    import rasterio
    from affine import Affine

    from tracksim.core.geo import metres_per_degree

    frame = SiteFrame(LAT0, LON0)
    cx, cy = frame.from_local([0.0], [0.0], crs)
    if crs == "EPSG:4326":
        east, north = metres_per_degree(LAT0)
        px, py = pixel_m / east, pixel_m / north
    else:
        px = py = pixel_m
    cols, rows = int(2 * half_size_m / pixel_m), int(2 * half_size_m / pixel_m)
    west, top = cx[0] - 0.5 * cols * px, cy[0] + 0.5 * rows * py
    gx, gy = np.meshgrid(west + (np.arange(cols) + 0.5) * px, top - (np.arange(rows) + 0.5) * py)
    x, y = frame.to_local(gx, gy, crs)
    values = height(x, y).astype(dtype)
    if nodata_disc is not None:
        hx, hy, r = nodata_disc
        values[np.hypot(x - hx, y - hy) < r] = -9999
    with rasterio.open(path, "w", driver="GTiff", width=cols, height=rows, count=1, dtype=dtype, crs=crs,
                       transform=Affine(px, 0.0, west, 0.0, -py, top), nodata=-9999) as dst:
        dst.write(values, 1)


def write_route(path: Path, xy: list[tuple[float, float]]) -> None:
    lon, lat = SiteFrame(LAT0, LON0).from_local(*np.array(xy).T)
    path.write_text(json.dumps({"type": "LineString", "coordinates": np.column_stack([lon, lat]).tolist()}))


def dem_scenario(tmp_path: Path, dem: str = "dem.tif", route: str = "route.geojson", **terrain: Any) -> dict:
    return {**KINEMATIC, "plant": {"kind": "mujoco"}, "initial": {}, "controllers": {"morin": {"preset": "paper-real"}},
            "site": {"origin_lat_deg": LAT0, "origin_lon_deg": LON0},
            "terrain": {"kind": "dem", "file": dem, "cell_m": 0.25, "margin_m": 10.0, **terrain},
            "path": {"shape": "waypoints", "file": route}}


def surface(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return make_site.height_m(x, y)


def bilinear_bound(px: float, py: float) -> float:
    """Largest error of bilinear interpolation of :func:`surface` on px × py pixels: (px² |h_xx| + py² |h_yy|)/8."""
    a, kx, ky = make_site.AMPLITUDE_M, 2 * math.pi / make_site.LX_M, 2 * math.pi / make_site.LY_M
    return (px**2 * a * kx**2 + py**2 * a * ky**2) / 8.0


# ------------------------------------------------------------------------------------------------ the frame


def test_site_frame_is_the_geodesic_azimuthal_equidistant_plane_and_its_error_over_5_km_is_below_1e7() -> None:
    frame = SiteFrame(LAT0, LON0)
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-2000, 2000, 50), rng.uniform(-2000, 2000, 50)
    lon, lat = frame.from_local(x, y)
    gx, gy = geodesic_xy(lon, lat)
    assert np.max(np.hypot(gx - x, gy - y)) < 1e-6
    assert window_scale_error(frame, 2500.0) < 1e-7  # planar vs geodesic distances within a 5 km window
    # UTM at this site (zone 32, 1.7° east of its central meridian) is off by far more: its scale factor
    utm = Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True)
    e, n = utm.transform(lon, lat)
    planar, _ = np.hypot(np.diff(e), np.diff(n)), None
    _, _, geodesic = GEOD.inv(lon[:-1], lat[:-1], lon[1:], lat[1:])
    assert np.max(np.abs(planar / geodesic - 1)) > 1e-4


# ------------------------------------------------------------------------------------------------ DEM heights


@pytest.mark.parametrize("crs", ["EPSG:32632", "EPSG:4326"])
def test_dem_heights_match_the_analytic_surface_within_the_interpolation_error(tmp_path: Path, crs: str) -> None:
    write_geotiff(tmp_path / "dem.tif", crs, surface)
    write_route(tmp_path / "route.geojson", [(-20.0, -10.0), (20.0, 15.0)])
    scenario = load_scenario(write(tmp_path, dem_scenario(tmp_path)))
    terrain = scenario.build_terrain(np.random.default_rng(0))
    h0 = scenario.site.frame.height_offset_m
    assert h0 == pytest.approx(surface(np.zeros(1), np.zeros(1))[0], abs=bilinear_bound(0.5, 0.5))
    rng = np.random.default_rng(2)
    x, y = rng.uniform(-25, 25, 400), rng.uniform(-20, 20, 400)
    error = np.abs(terrain.height_at(x, y) + h0 - surface(x, y))
    # DEM pixels (0.5 m) bilinear, then the simulated 0.25 m grid's triangles (at most twice bilinear's bound)
    assert error.max() < 1.1 * (bilinear_bound(0.5, 0.5) + 2 * bilinear_bound(0.25, 0.25))
    # a half-pixel shift would be off by |∇h|·0.25 m ≈ 1 cm: the bound is about 0.4 mm
    assert bilinear_bound(0.5, 0.5) + 2 * bilinear_bound(0.25, 0.25) < 1e-3
    assert scenario.site.dem["window_rows_cols"][1] - scenario.site.dem["window_rows_cols"][0] < 320


def test_plain_grids_npy_csv_png_give_the_same_terrain(tmp_path: Path) -> None:
    from PIL import Image

    cell = 0.5
    n = 161
    x = (np.arange(n) - (n - 1) / 2) * cell
    gx, gy = np.meshgrid(x, x[::-1])  # row 0 north
    heights = 0.05 * gx + 0.02 * gy + 3.0
    np.save(tmp_path / "dem.npy", heights)
    np.savetxt(tmp_path / "dem.csv", heights, delimiter=",")
    Image.fromarray(np.round(heights / 0.001).astype(np.uint16)).save(tmp_path / "dem.png")
    (tmp_path / "route.csv").write_text("x_m,y_m\n-10,0\n10,5\n")
    results = {}
    for name, extra in (("dem.npy", {}), ("dem.csv", {}), ("dem.png", {"height_scale_m": 0.001})):
        data = dem_scenario(tmp_path, dem=name, route="route.csv", file_cell_m=cell, **extra)
        data.pop("site")
        scenario = load_scenario(write(tmp_path, data))
        assert scenario.site.frame is None  # no georeference
        terrain = scenario.build_terrain(np.random.default_rng(0))
        results[name] = terrain.height_at(np.array([-10.0, 7.3]), np.array([2.0, -4.1]))
        # a plane: relative to the centre's height, h = 0.05 x + 0.02 y exactly
        np.testing.assert_allclose(results[name], [0.05 * -10 + 0.02 * 2, 0.05 * 7.3 - 0.02 * 4.1], atol=1e-3)


def test_only_the_window_around_the_route_is_read_and_nodata_is_filled_and_counted(tmp_path: Path) -> None:
    write_geotiff(tmp_path / "dem.tif", "EPSG:32632", lambda x, y: 0.1 * x, half_size_m=100.0,
                  nodata_disc=(5.0, 0.0, 1.0))
    write_route(tmp_path / "route.geojson", [(0.0, 0.0), (10.0, 0.0)])
    scenario = load_scenario(write(tmp_path, dem_scenario(tmp_path, margin_m=5.0)))
    r0, r1, c0, c1 = scenario.site.dem["window_rows_cols"]
    assert (r1 - r0) * (c1 - c0) < 0.1 * 400 * 400
    holes = scenario.site.dem["nodata_filled"]
    assert 8 <= holes <= 16  # π r² / (0.5 m)² ≈ 12.6 pixels
    terrain = scenario.build_terrain(np.random.default_rng(0))
    inside = terrain.height_at(np.array([5.0]), np.array([0.0]))[0]
    assert 0.1 * 4.0 - 0.05 <= inside <= 0.1 * 6.0 + 0.05  # the nearest valid pixel's value, from the rim


def test_material_map_raster_in_another_crs_with_unknown_classes_and_geojson_polygons(tmp_path: Path) -> None:
    make_site.write_landcover(tmp_path / "landcover.tif")
    write_geotiff(tmp_path / "dem.tif", "EPSG:4326", surface)
    write_route(tmp_path / "route.geojson", [(-40.0, -25.0), (40.0, 10.0)])
    data = dem_scenario(tmp_path, material="sandy-loam",
                        material_map={"file": "landcover.tif", "classes": {"1": "dry-sand", "2": "concrete"}})
    scenario = load_scenario(write(tmp_path, data))
    terrain = scenario.build_terrain(np.random.default_rng(0))
    assert terrain.material_name_at(0.0, 0.0) == "dry-sand"
    assert terrain.material_name_at(30.0, 0.0) == "concrete"
    assert terrain.material_name_at(-30.0, -25.0) == "sandy-loam"  # class 9: not in classes, the base
    unknown = scenario.site.material_map["unknown_class_cells"]
    assert unknown == pytest.approx(100.0 / 0.25**2, rel=0.1)  # the 10 m × 10 m square at 0.25 m cells
    lon, lat = SiteFrame(LAT0, LON0).from_local(np.array([0, 10, 10, 0, 0.0]), np.array([0, 0, 10, 10, 0.0]))
    (tmp_path / "cover.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"surface": "snow"},
         "geometry": {"type": "Polygon", "coordinates": [np.column_stack([lon, lat]).tolist()]}}]}))
    data["terrain"]["material_map"] = {"file": "cover.geojson", "property": "surface"}
    terrain = load_scenario(write(tmp_path, data)).build_terrain(np.random.default_rng(0))
    assert terrain.material_name_at(5.0, 5.0) == "snow"
    assert terrain.material_name_at(-5.0, 5.0) == "sandy-loam"


# ------------------------------------------------------------------------------------------------ routes


def test_geojson_gpx_and_csv_routes_convert_to_within_1_cm_of_the_geodesic(tmp_path: Path) -> None:
    lon = LON0 + np.array([0.0, 4e-4, 9e-4, 1.3e-3])
    lat = LAT0 + np.array([0.0, 2e-4, 1e-4, 6e-4])
    expected = np.column_stack(geodesic_xy(lon, lat))
    (tmp_path / "r.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "LineString",
                                                           "coordinates": np.column_stack([lon, lat]).tolist()}}]}))
    gpx = "".join(f'<trkpt lat="{float(b)!r}" lon="{float(a)!r}"/>' for a, b in zip(lon, lat, strict=True))
    (tmp_path / "r.gpx").write_text(f'<?xml version="1.0"?><gpx version="1.1" creator="t" '
                                    f'xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>{gpx}</trkseg></trk></gpx>')
    (tmp_path / "r.csv").write_text("lat_deg,lon_deg\n" + "".join(f"{float(b)!r},{float(a)!r}\n"
                                                                  for a, b in zip(lon, lat, strict=True)))
    utm = Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True)
    e, n = utm.transform(lon, lat)
    (tmp_path / "utm.csv").write_text("x_m,y_m\n" + "".join(f"{float(a)!r},{float(b)!r}\n"
                                                            for a, b in zip(e, n, strict=True)))
    for name, crs in (("r.geojson", None), ("r.gpx", None), ("r.csv", None), ("utm.csv", "EPSG:32632")):
        data = {**KINEMATIC, "path": {"shape": "waypoints", "file": name, "smooth": False, **({"crs": crs} if crs
                                                                                              else {})}}
        scenario = load_scenario(write(tmp_path, data))
        assert scenario.site.frame.origin_lat_deg == pytest.approx(LAT0, abs=1e-9)  # the first point
        np.testing.assert_allclose(np.array(scenario.waypoints), expected, atol=0.01)


def test_trajectory_lat_lon_written_back_converts_to_the_driven_xy_within_1_cm(tmp_path: Path,
                                                                               capsys: pytest.CaptureFixture) -> None:
    write_route(tmp_path / "route.geojson", [(0.0, 0.0), (6.0, 1.0)])
    data = {**KINEMATIC, "runs": 1, "initial": {}, "path": {"shape": "waypoints", "file": "route.geojson"}}
    code, _, err = run_cli(capsys, ["run", str(write(tmp_path, data)), "--out", str(tmp_path / "out"),
                                    "--rerun", "off", "--no-plots"])
    assert code == 0, err
    run = read_run_csv(tmp_path / "out" / "runs" / "morin_run0.csv")
    for prefix, xkey, ykey in (("", "x_m", "y_m"), ("meas_", "meas_x_m", "meas_y_m")):
        gx, gy = geodesic_xy(run[f"{prefix}lon_deg"], run[f"{prefix}lat_deg"])
        assert np.max(np.hypot(gx - run[xkey], gy - run[ykey])) < 0.01
    meta = json.loads((tmp_path / "out" / "meta.json").read_text())
    assert meta["site"]["origin_lat_deg"] == pytest.approx(LAT0) and "aeqd" in meta["site"]["crs"]
    geo = json.loads((tmp_path / "out" / "trajectories.geojson").read_text())
    driven = [f for f in geo["features"] if f["properties"]["role"] == "driven"]
    assert len(driven) == 2 and driven[0]["geometry"]["type"] == "LineString"
    lon, lat = np.array(driven[0]["geometry"]["coordinates"]).T
    gx, gy = geodesic_xy(lon, lat)
    assert np.max(np.hypot(gx - run["x_m"], gy - run["y_m"])) < 0.01


def test_a_csv_with_a_latitude_header_is_never_read_as_metres(tmp_path: Path) -> None:
    (tmp_path / "w.csv").write_text("lat,lon\n59.90,10.70\n59.901,10.701\n")
    scenario = load_scenario(write(tmp_path, {**KINEMATIC, "path": {"shape": "waypoints", "file": "w.csv"}}))
    end = np.array(scenario.waypoints[-1])
    assert 100 < np.hypot(*end) < 150  # 0.001° north and east: about 111 m and 56 m, not 0.001 m


# ------------------------------------------------------------------------------------------------ bad input


def _bad(tmp_path: Path, capsys: pytest.CaptureFixture, data: dict, *fragments: str) -> None:
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, ["run", str(write(tmp_path, data)), "--out", str(out), "--rerun", "off"])
    assert code == 2
    assert_one_line_error(err, *fragments)
    assert not out.exists()  # nothing half-written


def test_bad_site_input_is_one_line_exit_2_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    write_geotiff(tmp_path / "dem.tif", "EPSG:32632", surface, half_size_m=40.0)
    write_route(tmp_path / "route.geojson", [(0.0, 0.0), (20.0, 0.0)])
    base = dem_scenario(tmp_path)
    # no CRS and no spacing
    np.save(tmp_path / "grid.npy", np.zeros((50, 50)))
    _bad(tmp_path, capsys, dem_scenario(tmp_path, dem="grid.npy"), "terrain.file_cell_m", "no CRS")
    # a geographic route over a plain grid without a site origin
    data = dem_scenario(tmp_path, dem="grid.npy", file_cell_m=1.0)
    data.pop("site")
    _bad(tmp_path, capsys, data, "site", "origin_lat_deg")
    # a route outside the DEM, by how much
    write_route(tmp_path / "far.geojson", [(0.0, 0.0), (70.0, 0.0)])
    _bad(tmp_path, capsys, dem_scenario(tmp_path, route="far.geojson"), "terrain.file", "30.", "m outside")
    # only nodata under the route
    write_geotiff(tmp_path / "holes.tif", "EPSG:32632", lambda x, y: x * 0 - 9999.0, half_size_m=40.0)
    _bad(tmp_path, capsys, dem_scenario(tmp_path, dem="holes.tif"), "terrain.file", "only nodata")
    # a corrupt and a truncated file
    (tmp_path / "corrupt.tif").write_bytes(b"II*\x00garbage" * 10)
    _bad(tmp_path, capsys, dem_scenario(tmp_path, dem="corrupt.tif"), "terrain.file", "cannot read")
    blob = (tmp_path / "dem.tif").read_bytes()
    (tmp_path / "cut.tif").write_bytes(blob[: len(blob) // 2])
    _bad(tmp_path, capsys, dem_scenario(tmp_path, dem="cut.tif"), "terrain.file", "cannot read")
    # a window too large for the cell size
    _bad(tmp_path, capsys, {**base, "terrain": {**base["terrain"], "cell_m": 0.01, "margin_m": 15.0}},
         "terrain.cell_m", "at most 4096")
    # a GeoJSON without a line, a GPX without points, a CSV without coordinate columns
    (tmp_path / "point.geojson").write_text(json.dumps({"type": "Point", "coordinates": [LON0, LAT0]}))
    _bad(tmp_path, capsys, dem_scenario(tmp_path, route="point.geojson"), "path.file", "exactly one LineString")
    (tmp_path / "empty.gpx").write_text('<?xml version="1.0"?><gpx version="1.1" creator="t"></gpx>')
    _bad(tmp_path, capsys, dem_scenario(tmp_path, route="empty.gpx"), "path.file", "no route or track points")
    (tmp_path / "cols.csv").write_text("name,speed\na,1\nb,2\n")
    _bad(tmp_path, capsys, dem_scenario(tmp_path, route="cols.csv"), "path.file", "lat_deg, lon_deg")


def test_a_start_pose_off_the_terrain_is_found_at_load_time(tmp_path: Path) -> None:
    write_geotiff(tmp_path / "dem.tif", "EPSG:32632", surface, half_size_m=40.0)
    write_route(tmp_path / "route.geojson", [(0.0, 0.0), (20.0, 0.0)])
    with pytest.raises(ScenarioError, match=r"initial.pose.*off the terrain"):
        load_scenario(write(tmp_path, {**dem_scenario(tmp_path), "initial": {"pose": [35.0, 0.0, 0.0]}}))


# ------------------------------------------------------------------------------------------------ physics on a DEM


@pytest.mark.slow
def test_a_dem_of_a_20_degree_plane_climbs_and_parks_as_the_analytic_slope(tmp_path: Path) -> None:
    from tracksim.physics import terrain as T
    from tracksim.physics.mujoco_plant import MujocoPlant
    from tracksim.studies import characterize as ch

    grade = math.tan(math.radians(20.0))
    write_geotiff(tmp_path / "dem.tif", "EPSG:32632", lambda x, y: grade * x, half_size_m=30.0)
    write_route(tmp_path / "route.geojson", [(-12.0, 0.0), (12.0, 0.0)])
    scenario = load_scenario(write(tmp_path, dem_scenario(tmp_path, margin_m=8.0, cell_m=0.25,
                                                           material="concrete")))
    dem = scenario.build_terrain(np.random.default_rng(0))
    analytic = T.Slope(angle_rad=math.radians(20.0), start_x_m=-dem.half_size_x_m).apply(
        T.flat((dem.half_size_x_m, dem.half_size_y_m), dem.shape[::-1], "concrete"))
    analytic = analytic.with_heights(analytic.heights_m - analytic.height_at(np.zeros(1), np.zeros(1))[0])
    np.testing.assert_allclose(dem.heights_m, analytic.heights_m, atol=1e-4)
    results = {}
    for name, terrain in (("dem", dem), ("analytic", analytic)):
        plant = MujocoPlant(terrain)
        results[name] = (ch.uphill_speed(plant, 0.0, 1.0), ch.parked_creep_mps(plant, 0.0))
    (climb_dem, creep_dem), (climb_ref, creep_ref) = results["dem"], results["analytic"]
    print(f"20° plane: uphill speed at 1 m/s DEM {climb_dem:.4f} vs slope feature {climb_ref:.4f} m/s; parked creep "
          f"DEM {creep_dem:.2e} vs {creep_ref:.2e} m/s")
    assert climb_dem == pytest.approx(climb_ref, rel=0.02)
    assert abs(creep_dem - creep_ref) <= 0.02 * max(abs(creep_ref), 1e-3)
    assert abs(creep_dem) < 1e-3


def test_a_window_of_more_file_pixels_than_the_limit_is_refused_naming_it(tmp_path: Path,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    from tracksim.physics.terrain import dem

    write_geotiff(tmp_path / "dem.tif", "EPSG:32632", surface, half_size_m=40.0)
    write_route(tmp_path / "route.geojson", [(0.0, 0.0), (20.0, 0.0)])
    monkeypatch.setattr(dem, "MAX_WINDOW_PIXELS", 1000)
    with pytest.raises(ScenarioError, match=r"terrain\.file: .* file pixels; at most 1e\+03"):
        load_scenario(write(tmp_path, dem_scenario(tmp_path)))
