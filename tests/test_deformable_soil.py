"""Soil model (tracksim.physics.terramechanics) against Bekker–Wong closed forms: static sinkage, compaction work and
resistance, plastic ruts, repetitive loading, Lyasko slip-sinkage, grid-resolution independence."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from scipy.integrate import quad

from tracksim.physics import terramechanics as S
from tracksim.physics.materials import MATERIALS

SOFT = [name for name, m in MATERIALS.items() if m.deformable]
WIDTH_M, PITCH_M, LENGTH_M = 0.3, 0.25, 2.0
LOAD_N = 1630.0 * 9.81 / 2.0          # one track of the THEMIS-like vehicle
PRESSURE_PA = LOAD_N / (WIDTH_M * LENGTH_M)
STATIONS_X_M = (np.arange(8) + 0.5) * PITCH_M - 0.5 * LENGTH_M
#: Both implementations of the grid update run the closed-form tests (the compiled one is built by the install:
#: test_the_compiled_kernel_is_built).
KERNELS = [k for k in S.KERNELS if k != "compiled" or S._terramechanics_kernel is not None]


def _grid(soil: S.BekkerSoil, cell_m: float = 0.1, half_x_m: float = 8.0, lag_s: float = 0.05,
          max_rate_mps: float = 1.0, rigid_x_above_m: float | None = None, kernel: str = S.DEFAULT_KERNEL
          ) -> S.SoilGrid:
    ncol, nrow = round(2 * half_x_m / cell_m) + 1, round(2.0 / cell_m) + 1
    index = np.zeros((nrow, ncol), dtype=int)
    if rigid_x_above_m is not None:
        index[:, -half_x_m + np.arange(ncol) * cell_m > rigid_x_above_m] = -1
    return S.SoilGrid((nrow, ncol), (-half_x_m, -1.0), (cell_m, cell_m), index, (soil,), width_m=WIDTH_M,
                      lag_s=lag_s, max_rate_mps=max_rate_mps, kernel=kernel)


def _press(grid: S.SoilGrid, x_m: float, pressure_pa: float = PRESSURE_PA, slip: float = 0.0,
           dt_s: float = 0.01, direction: float = 1.0) -> S.PressResult:
    centres = np.column_stack([x_m + STATIONS_X_M, np.full(8, 0.03)])
    return grid.press(centres, np.tile([1.0, 0.0], (8, 1)), np.full(8, pressure_pa), np.full(8, slip),
                      np.full(8, direction), dt_s, length_m=PITCH_M)


def _drive(grid: S.SoilGrid, speed_mps: float = 1.0, dt_s: float = 0.01, slip: float = 0.0,
           window_m: tuple[float, float] = (-2.0, 2.0)) -> tuple[float, float, float]:
    """One track from x = −5 to 5 m; means over the window of (resistance [N], sinkage [m], work per metre [N])."""
    x, res, sink, work0, x0 = -5.0, [], [], None, None
    while x < 5.0:
        r = _press(grid, x, slip=slip, dt_s=dt_s)
        if window_m[0] <= x <= window_m[1]:
            if work0 is None:
                work0, x0 = grid.work_j, x
            res.append(float(r.resistance_n.sum()))
            sink.append(float(r.depth_m.mean()))
        x += speed_mps * dt_s
    return float(np.mean(res)), float(np.mean(sink)), (grid.work_j - work0) / (x - speed_mps * dt_s - x0)


@pytest.mark.parametrize("name", SOFT)
def test_virgin_curve_closed_forms(name: str) -> None:
    soil = MATERIALS[name].bekker
    k = soil.k_c / WIDTH_M + soil.k_phi
    z0 = float(S.static_sinkage_m(PRESSURE_PA, soil, WIDTH_M))
    assert z0 == pytest.approx((PRESSURE_PA / k) ** (1.0 / soil.n), rel=1e-12)
    assert float(S.virgin_pressure_pa(z0, soil, WIDTH_M)) == pytest.approx(PRESSURE_PA, rel=1e-12)
    # ∫ p dz by quadrature of the pressure–sinkage law, against the closed form used by the grid.
    numeric, _ = quad(lambda z: float(S.virgin_pressure_pa(z, soil, WIDTH_M)), 0.0, z0)
    closed = float(S.compaction_work_per_area(0.0, z0, 0.0, 0.0, soil, WIDTH_M))
    assert closed == pytest.approx(numeric, rel=1e-8)
    assert float(S.compaction_resistance_n(LOAD_N, soil, WIDTH_M, LENGTH_M)) == pytest.approx(
        WIDTH_M * k * z0 ** (soil.n + 1) / (soil.n + 1), rel=1e-12)


def test_lyasko_slip_sinkage_factor() -> None:
    assert S.slip_sinkage_factor([0.0, 0.5, 1.0, 2.0, -1.0]).tolist() == [1.0, 2.0, 4.0, 4.0, 1.0]
    soil = MATERIALS["loose-sand"].bekker
    assert float(S.static_sinkage_m(PRESSURE_PA, soil, WIDTH_M, slip=0.5)) == pytest.approx(
        2.0 * float(S.static_sinkage_m(PRESSURE_PA, soil, WIDTH_M)), rel=1e-12)


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("name", SOFT)
def test_static_sinkage_on_the_grid_and_rut_stays(name: str, kernel: str) -> None:
    soil = MATERIALS[name].bekker
    grid = _grid(soil, half_x_m=3.0, kernel=kernel)
    z0 = float(S.static_sinkage_m(PRESSURE_PA, soil, WIDTH_M))
    depths = [float(_press(grid, 0.0).depth_m.mean()) for _ in range(100)]   # 1 s at rest, lag 0.05 s
    assert np.all(np.diff(depths) >= 0.0)                                   # soil only compacts
    assert depths[0] < 0.5 * z0 and np.diff(depths).max() <= 0.01 * 1.0 + 1e-12   # lagged and rate-limited
    assert depths[-1] == pytest.approx(z0, rel=1e-6)
    # A lighter load on the same spot does not lift the soil above the elastic line, nor compact it further.
    lighter = float(_press(grid, 0.0, pressure_pa=0.5 * PRESSURE_PA).depth_m.mean())
    assert lighter <= z0 and grid.z_u_m.max() == pytest.approx(z0, rel=1e-6)
    # Unloaded (the track moves away), the rut springs back only by p_u/k_u (Wong's unloading line).
    _press(grid, 30.0)
    rut = grid.depth_grid()[grid.shape[0] // 2 + 0, grid.shape[1] // 2]
    k_u = max(soil.unload_k0 + soil.unload_au * z0, PRESSURE_PA / z0)
    assert rut == pytest.approx(max(z0 - PRESSURE_PA / k_u, 0.0), rel=1e-6, abs=1e-12)


@pytest.mark.parametrize("kernel", KERNELS)
def test_rigid_vertices_never_deform(kernel: str) -> None:
    grid = _grid(MATERIALS["loose-sand"].bekker, rigid_x_above_m=0.0, kernel=kernel)
    _drive(grid)
    depth = grid.depth_grid()
    x = -8.0 + np.arange(grid.shape[1]) * 0.1
    assert np.all(depth[:, x > 0.0] == 0.0) and depth[:, x < -1.0].max() > 0.05


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("name", SOFT)
@pytest.mark.parametrize("cell_m", [0.1, 0.05])
def test_moving_track_meets_bekker_compaction_resistance(name: str, cell_m: float, kernel: str) -> None:
    soil = MATERIALS[name].bekker
    grid = _grid(soil, cell_m=cell_m, kernel=kernel)
    resistance, sinkage, work_per_m = _drive(grid)
    closed = float(S.compaction_resistance_n(LOAD_N, soil, WIDTH_M, LENGTH_M))
    assert resistance == pytest.approx(closed, rel=0.01)                   # force from the terrain state
    assert work_per_m == pytest.approx(closed, rel=0.02)                   # energy actually spent on the grid
    z0 = float(S.static_sinkage_m(PRESSURE_PA, soil, WIDTH_M))
    assert sinkage == pytest.approx(z0, rel=0.05)                           # front pad still sinking (lag)
    rut = grid.depth_grid()[:, grid.shape[1] // 2]
    assert rut.max() == pytest.approx(float(S.rebound_depth_m(z0, PRESSURE_PA, soil)), rel=1e-3)


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("name", SOFT)
def test_second_pass_meets_the_reload_resistance(name: str, kernel: str) -> None:
    soil = MATERIALS[name].bekker
    grid = _grid(soil, kernel=kernel)
    first, _, _ = _drive(grid)
    second, _, _ = _drive(grid)
    z0 = float(S.static_sinkage_m(PRESSURE_PA, soil, WIDTH_M))
    k_u = max(soil.unload_k0 + soil.unload_au * z0, PRESSURE_PA / z0)
    rebound = min(PRESSURE_PA / k_u, z0)
    # Reload along Wong's line from the sprung-back surface to z_u: a triangle (or trapezoid if it rebounds fully).
    reload_per_area = rebound * (PRESSURE_PA - 0.5 * k_u * rebound)
    assert second == pytest.approx(WIDTH_M * reload_per_area, rel=0.02)
    assert second < first


@pytest.mark.parametrize("kernel", KERNELS)
def test_slip_sinkage_on_the_grid(kernel: str) -> None:
    soil = MATERIALS["loose-sand"].bekker
    z0 = float(S.static_sinkage_m(PRESSURE_PA, soil, WIDTH_M))
    slipping = _grid(soil, kernel=kernel)
    resistance, sinkage, _ = _drive(slipping, slip=0.5)
    assert sinkage == pytest.approx(2.0 * z0, rel=0.05)                     # lagged mean over the track
    # Softer virgin curve p = k (z/K_s)^n: the compaction work grows with K_s (here by K_s = 2 exactly for n = 1.1).
    rolling = float(S.compaction_resistance_n(LOAD_N, soil, WIDTH_M, LENGTH_M))
    assert resistance == pytest.approx(2.0 * rolling, rel=0.01)
    # A track spinning in place digs in over time, to K_s(1) = 4 times the static sinkage.
    spinning = _grid(soil, half_x_m=3.0, kernel=kernel)
    depth = [float(_press(spinning, 0.0, slip=1.0).depth_m.mean()) for _ in range(200)]
    assert np.all(np.diff(depth) >= 0.0) and depth[2] < 2.0 * z0
    assert depth[-1] == pytest.approx(4.0 * z0, rel=1e-4)


def test_reload_never_costs_more_than_virgin_loading() -> None:
    # Small sinkage with k0 = 0: Wong's line would lie above the secant; the secant slope caps it (module docstring).
    soil = MATERIALS["sandy-loam"].bekker
    z0 = float(S.static_sinkage_m(PRESSURE_PA, soil, WIDTH_M))
    virgin = float(S.compaction_work_per_area(0.0, z0, 0.0, 0.0, soil, WIDTH_M))
    rebound = float(S.rebound_depth_m(z0, PRESSURE_PA, soil))
    reload = float(S.compaction_work_per_area(rebound, z0, z0, PRESSURE_PA, soil, WIDTH_M))
    assert 0.0 <= rebound < z0 and 0.0 < reload < virgin
    assert math.isfinite(float(S.unload_stiffness(0.0, 0.0, soil)))


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="n="):
        S.BekkerSoil(n=0.0, k_c=0.0, k_phi=1e6)
    with pytest.raises(ValueError, match="both be 0"):
        S.BekkerSoil(n=1.0, k_c=0.0, k_phi=1e6, unload_k0=0.0, unload_au=0.0)
    with pytest.raises(ValueError, match="must be > 0"):
        S.BekkerSoil(n=1.0, k_c=-1e6, k_phi=1e3).modulus(0.3)


@pytest.mark.parametrize("kernel", KERNELS)
def test_heightfield_gets_the_soil_depth_dilated_by_one_vertex_on_soft_ground_only(kernel: str) -> None:
    """The collision surface written to hfield_data: (base − depth' − low)/elevation, where depth' on a soft vertex
    is the largest depth of it and its four neighbours (the grid's edge counts itself) and on a rigid vertex its
    own; a partial write (a box) changes the same values as a full one. Checked against a loop written here."""
    from tracksim.physics.terrain import Terrain

    nrow, ncol = 7, 9
    rng = np.random.default_rng(3)
    # Cell-centred material map (4 × 4 cells): loose sand, with a rigid block in one corner.
    material = np.zeros((4, 4), dtype=int)
    material[:2, 2:] = 1
    terrain = Terrain(rng.uniform(0.0, 0.2, (nrow, ncol)), 4.0, 3.0, ("loose-sand", "concrete"), material)
    data = np.zeros(nrow * ncol, dtype=np.float32)
    soft_soil = MATERIALS["loose-sand"].bekker
    deform = S.DeformableTerrain(terrain, (soft_soil, None), data, low_m=-1.0, elevation_m=2.0, width_m=0.3,
                                 kernel=kernel)
    grid, soft = np.zeros((nrow, ncol)), deform.grid._soft.reshape(nrow, ncol)
    assert soft.any() and not soft.all()

    def expected_data() -> np.ndarray:
        out = np.empty((nrow, ncol))
        for r in range(nrow):
            for c in range(ncol):
                near = [grid[r, c], grid[max(r - 1, 0), c], grid[min(r + 1, nrow - 1), c],
                        grid[r, max(c - 1, 0)], grid[r, min(c + 1, ncol - 1)]]
                collision = max(near) if soft[r, c] else grid[r, c]
                out[r, c] = (terrain.heights_m[r, c] - collision + 1.0) / 2.0
        return out

    grid[:] = rng.uniform(0.0, 0.3, (nrow, ncol))
    deform.grid.depth_m[:] = grid.ravel()
    deform._write_all()
    np.testing.assert_allclose(data.reshape(nrow, ncol), expected_data(), rtol=0, atol=1e-7)
    # A box (rows 2–4, columns 3–6) is written with the ring around it; one deep vertex just outside each side of
    # that ring must reach into it.
    grid[:] = 0.0
    for r, c in ((0, 3), (6, 5), (3, 1), (3, 8)):
        assert soft[r, c]
        grid[r, c] = 0.3
    deform.grid.depth_m[:] = grid.ravel()
    data[:] = 0.0
    deform._write((2, 4, 3, 6))
    np.testing.assert_allclose(data.reshape(nrow, ncol)[1:6, 2:8], expected_data()[1:6, 2:8], rtol=0, atol=1e-7)


def test_the_compiled_kernel_is_built() -> None:
    """The install builds it (setup.py) and grids use it by default; a wrong or unavailable kernel is refused."""
    assert S._terramechanics_kernel is not None
    assert S.DEFAULT_KERNEL == (os.environ.get("TRACKSIM_SOIL_KERNEL") or "compiled")
    assert _grid(MATERIALS["loose-sand"].bekker, half_x_m=1.0).kernel == S.DEFAULT_KERNEL
    with pytest.raises(ValueError, match="soil kernel 'fortran'"):
        _grid(MATERIALS["loose-sand"].bekker, half_x_m=1.0, kernel="fortran")


def _random_footprints(rng: np.random.Generator, step: int, on_lattice: bool = False) -> dict[str, object]:
    """Two tracks of 8 footprints driving along x while turning through every heading, with random pressures (some
    0: off the ground), slips beyond [0, 1], some moving backwards, extended end stations; over soft soil, a rigid
    strip and the grid's edge. ``on_lattice``: centres on multiples of 1/16 m and headings along the axes, so that on
    a grid of 0.125 m cells vertices lie exactly on footprint edges (the half-open interval's ties)."""
    x = -4.3 + step * 0.02 + np.r_[STATIONS_X_M, STATIONS_X_M]
    y = np.r_[np.full(8, -0.45), np.full(8, 0.45)] + 0.05 * np.sin(0.1 * step)
    heading = 0.015 * step
    if on_lattice:
        x, y, heading = np.round(x * 16.0) / 16.0, np.round(y * 16.0) / 16.0, 0.5 * math.pi * (step % 4)
    pressure = rng.uniform(0.0, 3e4, 16)
    pressure[rng.random(16) < 0.15] = 0.0
    extend = np.zeros((16, 2))
    extend[[0, 8], 0], extend[[7, 15], 1] = 0.3, 0.2
    unit = [round(math.cos(heading)), round(math.sin(heading))] if on_lattice else [math.cos(heading),
                                                                                    math.sin(heading)]
    # Now and then headings that are not unit vectors (or none at all): the reference's candidates are a square
    # stencil, whatever the footprint's shape comes out as.
    length = 0.0 if step % 211 == 0 else 0.6 if step % 37 == 0 else 1.0
    return dict(center_xy_m=np.column_stack([x, y]), heading_xy=length * np.tile(unit, (16, 1)).astype(float),
                pressure_pa=pressure, slip=rng.uniform(-0.2, 1.2, 16),
                direction=np.where(rng.random(16) < 0.85, 1.0, -1.0), dt_s=0.01, length_m=PITCH_M, extend_m=extend)


@pytest.mark.parametrize("on_lattice", [False, True])
def test_compiled_kernel_matches_the_numpy_reference(on_lattice: bool) -> None:
    """Every update of a drive over fresh soil, its own ruts (a second pass) and the grid's edge: per-footprint
    sinkage and resistance, the soil state, the loaded vertices, the changed box and the work agree to rounding
    (module docstring: numpy's SIMD pow is not the C library's); on the lattice, with vertices exactly on the edges
    of footprints and of the strips ahead and behind them. Stripes of two soils (different n, k, unloading) and a
    rigid one lie across the path."""
    soils = (MATERIALS["loose-sand"].bekker, MATERIALS["sandy-loam"].bekker)
    cell_m = 0.125 if on_lattice else 0.1
    ncol, nrow = round(8.0 / cell_m) + 1, round(2.0 / cell_m) + 1
    x = -4.0 + np.arange(ncol) * cell_m
    index = np.tile(np.where(x > 2.5, -1, (np.floor(x / 0.35) % 2).astype(int)), (nrow, 1))
    grids = {kernel: S.SoilGrid((nrow, ncol), (-4.0, -1.0), (cell_m, cell_m), index, soils, width_m=WIDTH_M,
                                max_rate_mps=1.0, kernel=kernel) for kernel in ("compiled", "numpy")}
    rng = np.random.default_rng(7)
    for step in range(2 * 420):
        if step == 300:                    # the plant settles with another lag and rate, and then goes back
            for grid in grids.values():
                grid.lag_s, grid.max_rate_mps = 0.2, 0.05
        if step == 360:
            for grid in grids.values():
                grid.lag_s, grid.max_rate_mps = 0.05, 1.0
        inputs = _random_footprints(rng, step % 420, on_lattice)
        compiled, reference = (grids[k].press(**inputs) for k in ("compiled", "numpy"))
        assert compiled.changed_box == reference.changed_box, step
        np.testing.assert_allclose(compiled.depth_m, reference.depth_m, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(compiled.resistance_n, reference.resistance_n, rtol=1e-10, atol=1e-9)
        assert compiled.work_j == pytest.approx(reference.work_j, rel=1e-12, abs=1e-12)
        a, b = grids["compiled"], grids["numpy"]
        assert np.array_equal(np.sort(a._loaded), np.sort(b._loaded)), step
    for name in ("depth_m", "z_u_m", "p_u_pa"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-15)
    assert a.depth_m.max() > 0.05 and a.work_j == pytest.approx(b.work_j, rel=1e-12)
    assert a.depth_grid()[:, -1].max() == 0.0                 # the rigid strip stayed rigid


@pytest.mark.parametrize("kernel", KERNELS)
def test_recorded_heights_are_pooled_again_only_where_the_soil_changed(kernel: str) -> None:
    """heights_on after several updates (re-pooling only near changed soil) equals pooling the whole grid."""
    from tracksim.physics.terrain import Terrain

    rng = np.random.default_rng(5)
    nrow, ncol = 21, 81
    terrain = Terrain(rng.uniform(0.0, 0.05, (nrow, ncol)), 4.0, 1.0, ("loose-sand",), np.zeros((1, 1), dtype=int))
    data = np.zeros(nrow * ncol, dtype=np.float32)
    deform = S.DeformableTerrain(terrain, (MATERIALS["loose-sand"].bekker,), data, low_m=-1.0, elevation_m=2.0,
                                 width_m=WIDTH_M, kernel=kernel)
    shape = (6, 17)

    def pooled_everywhere() -> np.ndarray:
        """Each coarse vertex: its height less the deepest depth among the fine vertices nearest to it (ties: the
        later coarse vertex), over the whole grid."""
        rows = np.rint(np.linspace(0, nrow - 1, shape[0])).astype(int)
        cols = np.rint(np.linspace(0, ncol - 1, shape[1])).astype(int)

        def owner(fine: int, coarse: np.ndarray) -> int:
            distance = np.abs(coarse - fine)
            return int(np.flatnonzero(distance == distance.min())[-1])

        deepest = np.zeros(shape)
        depth = deform.grid.depth_grid()
        for r in range(nrow):
            for c in range(ncol):
                i, j = owner(r, rows), owner(c, cols)
                deepest[i, j] = max(deepest[i, j], depth[r, c])
        return terrain.heights_m[np.ix_(rows, cols)] - deepest

    np.testing.assert_array_equal(deform.heights_on(shape), terrain.heights_m[
        np.ix_(np.rint(np.linspace(0, nrow - 1, shape[0])).astype(int),
               np.rint(np.linspace(0, ncol - 1, shape[1])).astype(int))])
    for step in range(60):
        inputs = _random_footprints(rng, step)
        inputs["center_xy_m"] = inputs["center_xy_m"] * [0.5, 0.5] + [6.0 + 0.01 * step - 4.0, 0.0]
        deform.press(**inputs)
        if step % 7 == 0:
            np.testing.assert_allclose(deform.heights_on(shape), pooled_everywhere(), rtol=0, atol=1e-15)
    assert deform.grid.depth_m.max() > 0.02
    np.testing.assert_allclose(deform.heights_on(shape), pooled_everywhere(), rtol=0, atol=1e-15)
    deform.reset()
    np.testing.assert_allclose(deform.heights_on(shape), pooled_everywhere(), rtol=0, atol=1e-15)
