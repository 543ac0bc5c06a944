"""Site loading benchmark: building the terrain of a large GeoTIFF for a short route, and the run cost per simulated
second against the file's size.

Makes (in a temporary directory, or ``--dir``) GeoTIFFs of 1000² and 4000² pixels at 0.25 m in UTM 32N (a 250 m and
a 1 km square; float32, 256² tiles, deflate) holding an analytic surface, and one 200 m route through the centre. Then,
each in a fresh process so that the peak resident memory is the build's own:

1. loading the scenario and building its terrain at 0.25 m cells (``Scenario.build_terrain``): wall time and peak
   RSS (``resource.getrusage``; includes the interpreter and the imported libraries) — target < 5 s and < 1 GB;
2. ``tracksim run`` of the same course for ``--sim-s`` simulated seconds (MuJoCo, one controller): CPU seconds of
   the whole process per simulated second, on both files (the window and so the simulated grid are the same: the
   cost must not grow with the file);
3. the site frame's projection error over the window (``tracksim.core.geo.window_scale_error``).

Usage: ``python bench/site_load.py [--sim-s 10] [--dir DIR]``. Timings depend on the machine's load: compare the
ratios of one invocation.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ORIGIN_LAT_DEG, ORIGIN_LON_DEG = 59.9, 10.7
PIXEL_M = 0.25
CRS = "EPSG:32632"


def write_dem(path: Path, size: int) -> None:
    """A size² GeoTIFF centred on the site origin: h = 0.02 x + 0.3 sin(x / 7) cos(y / 5) [m] in UTM metres from
    the centre, written block by block (never whole in memory)."""
    import rasterio
    from affine import Affine
    from rasterio.windows import Window

    from tracksim.core.geo import SiteFrame

    e0, n0 = SiteFrame(ORIGIN_LAT_DEG, ORIGIN_LON_DEG).from_local([0.0], [0.0], CRS)
    west, top = e0[0] - 0.5 * size * PIXEL_M, n0[0] + 0.5 * size * PIXEL_M
    with rasterio.open(path, "w", driver="GTiff", width=size, height=size, count=1, dtype="float32", crs=CRS,
                       transform=Affine(PIXEL_M, 0.0, west, 0.0, -PIXEL_M, top), tiled=True, blockxsize=256,
                       blockysize=256, compress="deflate", nodata=-9999.0) as dst:
        block = 500
        for r in range(0, size, block):
            rows = min(block, size - r)
            y = 0.5 * size * PIXEL_M - (r + np.arange(rows) + 0.5) * PIXEL_M
            x = -0.5 * size * PIXEL_M + (np.arange(size) + 0.5) * PIXEL_M
            gx, gy = np.meshgrid(x, y)
            h = 0.02 * gx + 0.3 * np.sin(gx / 7.0) * np.cos(gy / 5.0)
            dst.write(h.astype(np.float32), 1, window=Window(0, r, size, rows))


def write_scenario(directory: Path, dem: Path, route: Path) -> Path:
    text = f"""name = "site-bench"
[plant]
kind = "mujoco"
[site]
origin_lat_deg = {ORIGIN_LAT_DEG}
origin_lon_deg = {ORIGIN_LON_DEG}
[terrain]
kind = "dem"
file = "{dem.name}"
cell_m = {PIXEL_M}
[path]
shape = "waypoints"
file = "{route.name}"
[controllers.morin]
preset = "paper-real"
"""
    path = directory / f"{dem.stem}.toml"
    path.write_text(text)
    return path


def write_route(path: Path) -> None:
    """A 200 m route through the origin: a gentle S from (−95, 0) to (95, 0) m (GeoJSON lon/lat)."""
    from tracksim.core.geo import SiteFrame

    s = np.linspace(0.0, 1.0, 11)
    x, y = 190.0 * s - 95.0, 20.0 * np.sin(2 * math.pi * s)
    lon, lat = SiteFrame(ORIGIN_LAT_DEG, ORIGIN_LON_DEG).from_local(x, y)
    path.write_text(json.dumps({"type": "LineString", "coordinates": np.column_stack([lon, lat]).tolist()}))


def child_build(scenario: str) -> None:
    """In a fresh process: load and build the terrain; print JSON (wall time, peak RSS, grid)."""
    start, cpu_start = time.perf_counter(), time.process_time()
    from tracksim.scenario.load import load_scenario

    loaded = load_scenario(scenario)
    terrain = loaded.build_terrain(np.random.default_rng(0))
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    from tracksim.core.geo import window_scale_error

    half = max(terrain.half_size_x_m, terrain.half_size_y_m)
    print(json.dumps({"wall_s": wall, "cpu_s": cpu, "peak_rss_mb": peak_mb, "grid": list(terrain.shape),
                      "half_size_m": [terrain.half_size_x_m, terrain.half_size_y_m],
                      "window": loaded.site.dem["window_rows_cols"],
                      "projection_error": window_scale_error(loaded.site.frame, half)}))


def run_cost(scenario: Path, sim_s: float, out: Path) -> float:
    """CPU seconds per simulated second of ``tracksim run`` (the whole process) over ``sim_s``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-m", "tracksim", "run", str(scenario), "--out", str(out), "--overwrite",
                    "--rerun", "off", "--no-plots", "--max-time", str(sim_s)], check=False,
                   env={**os.environ, "MUJOCO_GL": "disable"}, capture_output=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime) / sim_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sim-s", type=float, default=10.0, help="simulated seconds of each run")
    parser.add_argument("--dir", help="where to write the files (default: a temporary directory)")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child_build(args.child)
        return
    directory = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="site-bench-"))
    directory.mkdir(parents=True, exist_ok=True)
    route = directory / "route.geojson"
    write_route(route)
    rows = {}
    for size in (1000, 4000):
        dem = directory / f"dem{size}.tif"
        if not dem.exists():
            write_dem(dem, size)
        scenario = write_scenario(directory, dem, route)
        out = subprocess.run([sys.executable, __file__, "--child", str(scenario)], capture_output=True, text=True,
                             check=True)
        build = json.loads(out.stdout)
        cost = run_cost(scenario, args.sim_s, directory / f"run{size}")
        rows[size] = {**build, "cpu_s_per_sim_s": cost, "file_mb": dem.stat().st_size / 2**20}
        print(f"DEM {size}² ({size * PIXEL_M:.0f} m square, {rows[size]['file_mb']:.0f} MB): terrain "
              f"{build['grid'][1]}×{build['grid'][0]} at {PIXEL_M} m built in {build['wall_s']:.2f} s "
              f"({build['cpu_s']:.2f} CPU s, imports included), peak RSS "
              f"{build['peak_rss_mb']:.0f} MB; run {cost:.2f} CPU s per simulated s; projection error over the "
              f"window {build['projection_error']:.1e}")
    print(f"run cost ratio 4000² / 1000²: {rows[4000]['cpu_s_per_sim_s'] / rows[1000]['cpu_s_per_sim_s']:.3f}")


if __name__ == "__main__":
    main()
