"""Tests for tracksim.physics.terrain: MuJoCo hfield layout, fractal statistics, primitives, materials, mesh, specs."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from tracksim.physics import terrain as T


def _compile_hfield(terrain: T.Terrain) -> tuple[mujoco.MjModel, mujoco.MjData]:
    data01, size4, z_offset = T.hfield_arrays(terrain)
    nrow, ncol = terrain.heights_m.shape
    spec = mujoco.MjSpec()
    spec.add_hfield(name="terrain", nrow=nrow, ncol=ncol, size=size4.tolist(), userdata=data01.tolist())
    spec.worldbody.add_geom(
        name="ground", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="terrain", pos=[0.0, 0.0, z_offset]
    )
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _ray_heights(model: mujoco.MjModel, data: mujoco.MjData, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    geom_id = np.zeros(1, dtype=np.int32)
    top_m = 100.0
    down = np.array([0.0, 0.0, -1.0])
    out = np.empty(len(x))
    for i, (xi, yi) in enumerate(zip(x, y, strict=True)):
        distance = mujoco.mj_ray(model, data, np.array([xi, yi, top_m]), down, None, 1, -1, geom_id)
        assert distance >= 0, f"ray missed the hfield at ({xi}, {yi})"
        out[i] = top_m - distance
    return out


@pytest.fixture(scope="module")
def rough() -> T.Terrain:
    """Non-square extent and grid, so a transposed or flipped layout cannot pass."""
    terrain = T.fractal(
        np.random.default_rng(11), half_size_m=(6.0, 4.0), resolution=(33, 21), amplitude_m=0.4, wavelength_m=1.5
    )
    return T.Slope(angle_rad=0.15, start_x_m=-2.0, end_x_m=3.0, direction_rad=0.7).apply(terrain)


# --- MuJoCo layout ------------------------------------------------------------------------------------------------


def test_height_at_matches_mujoco_hfield_surface(rough: T.Terrain) -> None:
    model, data = _compile_hfield(rough)
    rng = np.random.default_rng(0)
    x = rng.uniform(-rough.half_size_x_m, rough.half_size_x_m, 400)
    y = rng.uniform(-rough.half_size_y_m, rough.half_size_y_m, 400)
    # plus vertices and cell-diagonal points, where a wrong triangulation or off-by-one shows most
    xs, ys = rough.grid_xy()
    dx, dy = rough.cell_size_m
    x = np.concatenate([x, xs[[0, 5, -1]], xs[3:8] + 0.3 * dx])
    y = np.concatenate([y, ys[[0, 7, -1]], ys[2:7] + 0.7 * dy])
    error = _ray_heights(model, data, x, y) - rough.height_at(x, y)
    assert np.max(np.abs(error)) < 1e-3
    assert np.max(np.abs(error)) < 1e-5  # float32 storage in MuJoCo is the only difference


def test_bilinear_would_not_match_mujoco(rough: T.Terrain) -> None:
    """Guards the choice of triangle interpolation: the two differ by centimetres on this terrain."""
    u = v = np.array([0.25])
    nrow, ncol = rough.heights_m.shape
    xs, ys = rough.grid_xy()
    dx, dy = rough.cell_size_m
    h = rough.heights_m
    row, col = np.meshgrid(np.arange(nrow - 1), np.arange(ncol - 1), indexing="ij")
    bilinear = (h[row, col] * (1 - u) * (1 - v) + h[row, col + 1] * u * (1 - v) + h[row + 1, col] * (1 - u) * v) + h[
        row + 1, col + 1
    ] * u * v
    surface = rough.height_at(xs[col] + u * dx, ys[row] + v * dy)
    assert np.max(np.abs(bilinear - surface)) > 5e-3


def test_height_at_matches_dm_control_mjcf_hfield(rough: T.Terrain) -> None:
    """The XML ``elevation`` route (what dm_control.mjcf writes) needs the rows reversed."""
    from dm_control import mjcf

    nrow, ncol = rough.heights_m.shape
    rng = np.random.default_rng(1)
    x = rng.uniform(-rough.half_size_x_m, rough.half_size_x_m, 200)
    y = rng.uniform(-rough.half_size_y_m, rough.half_size_y_m, 200)
    errors = {}
    for xml_row_order in (True, False):
        data01, size4, z_offset = T.hfield_arrays(rough, xml_row_order=xml_row_order)
        root = mjcf.RootElement()
        root.asset.add("hfield", name="terrain", nrow=nrow, ncol=ncol, size=size4, elevation=data01)
        root.worldbody.add("geom", name="ground", type="hfield", hfield="terrain", pos=[0.0, 0.0, z_offset])
        physics = mjcf.Physics.from_mjcf_model(root)
        heights = _ray_heights(physics.model.ptr, physics.data.ptr, x, y)
        errors[xml_row_order] = np.max(np.abs(heights - rough.height_at(x, y)))
    assert errors[True] < 1e-3  # ~6 significant digits in the XML text
    assert errors[False] > 0.05  # userdata order in XML puts the terrain upside down in y


def test_runtime_hfield_write_matches(rough: T.Terrain) -> None:
    """Writing data01 into m.hfield_data of an already compiled model (no normalisation by MuJoCo)."""
    placeholder = T.Step(height_m=-2.0, x_m=-100.0).apply(T.flat((rough.half_size_x_m, rough.half_size_y_m), (33, 21)))
    model, data = _compile_hfield(placeholder)  # a level field at -2 m: the geom sits at z = -2 for good
    z_range = (-2.0, 1.5)
    data01, size4, z_offset = T.hfield_arrays(rough, z_range_m=z_range)
    assert z_offset == -2.0 and size4[2] == pytest.approx(3.5)
    hfield_id = model.hfield("terrain").id
    adr = model.hfield_adr[hfield_id]
    model.hfield_data[adr : adr + data01.size] = data01
    model.hfield_size[hfield_id] = size4
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(2)
    x, y = rng.uniform(-5.9, 5.9, 100), rng.uniform(-3.9, 3.9, 100)
    np.testing.assert_allclose(_ray_heights(model, data, x, y), rough.height_at(x, y), atol=1e-5)


def test_hfield_z_range_must_contain_the_heights(rough: T.Terrain) -> None:
    with pytest.raises(ValueError, match=r"z_range_m: \(-2, 0\.1\) does not contain the heights"):
        T.hfield_arrays(rough, z_range_m=(-2.0, 0.1))


def test_flat_field_at_nonzero_level_in_mujoco() -> None:
    # the step is behind the terrain: a level field at 0.5 m
    level = T.Step(height_m=0.5, x_m=-10.0).apply(T.flat(3.0, 5))
    data01, size4, z_offset = T.hfield_arrays(level)
    assert size4[2] > 0 and np.all(data01 == 0) and z_offset == pytest.approx(0.5)
    model, data = _compile_hfield(level)
    x = np.array([-2.9, 0.0, 1.3])
    np.testing.assert_allclose(_ray_heights(model, data, x, -x / 2), 0.5, atol=1e-9)


def test_hfield_arrays_normalisation(rough: T.Terrain) -> None:
    data01, size4, z_offset = T.hfield_arrays(rough, base_thickness_m=0.7)
    assert data01.dtype == np.float32 and data01.shape == (rough.heights_m.size,)
    assert data01.min() == 0.0 and data01.max() == 1.0
    np.testing.assert_allclose(size4, [6.0, 4.0, np.ptp(rough.heights_m), 0.7])
    assert z_offset == rough.heights_m.min()
    np.testing.assert_allclose(data01.reshape(rough.heights_m.shape) * size4[2] + z_offset, rough.heights_m, atol=1e-6)


# --- interpolation and gradient ----------------------------------------------------------------------------------


def test_height_at_exact_on_vertices_and_clamped_outside(rough: T.Terrain) -> None:
    xs, ys = rough.grid_xy()
    xx, yy = np.meshgrid(xs, ys)
    np.testing.assert_allclose(rough.height_at(xx, yy), rough.heights_m, atol=1e-12)
    assert rough.height_at(100.0, 0.0) == pytest.approx(float(rough.height_at(rough.half_size_x_m, 0.0)))
    assert rough.height_at(np.zeros((2, 3)), 1.0).shape == (2, 3)
    assert np.isnan(rough.height_at(np.nan, 0.0)) and np.isnan(rough.gradient_at(0.0, np.nan)[1])
    assert not rough.contains(6.1, 0.0) and rough.contains(5.9, -3.9) and not rough.contains(5.9, 0.0, margin_m=0.2)


def test_gradient_matches_finite_differences(rough: T.Terrain) -> None:
    rng = np.random.default_rng(3)
    dx, dy = rough.cell_size_m
    x = rng.uniform(-5.5, 5.5, 300)
    y = rng.uniform(-3.5, 3.5, 300)
    u = ((x + rough.half_size_x_m) / dx) % 1.0
    v = ((y + rough.half_size_y_m) / dy) % 1.0
    step = 1e-5
    # keep points whose finite-difference stencil stays inside one triangle
    inside = (np.minimum.reduce([u, v, 1 - u, 1 - v]) > 1e-3) & (np.abs(u - v) > 1e-3)
    x, y = x[inside], y[inside]
    dzdx, dzdy = rough.gradient_at(x, y)
    fd_x = (rough.height_at(x + step, y) - rough.height_at(x - step, y)) / (2 * step)
    fd_y = (rough.height_at(x, y + step) - rough.height_at(x, y - step)) / (2 * step)
    np.testing.assert_allclose(dzdx, fd_x, atol=1e-6)
    np.testing.assert_allclose(dzdy, fd_y, atol=1e-6)
    normal = rough.normal_at(x, y)
    np.testing.assert_allclose(normal[:, 0] / normal[:, 2], -dzdx, atol=1e-12)


# --- fractal statistics ------------------------------------------------------------------------------------------


def test_fractal_is_deterministic_per_seed() -> None:
    kwargs = dict(half_size_m=20.0, resolution=64, amplitude_m=0.1, wavelength_m=4.0)
    a = T.fractal(np.random.default_rng(5), **kwargs)
    b = T.fractal(np.random.default_rng(5), **kwargs)
    c = T.fractal(np.random.default_rng(6), **kwargs)
    np.testing.assert_array_equal(a.heights_m, b.heights_m)
    assert np.max(np.abs(a.heights_m - c.heights_m)) > 0.05
    # the amplitude only scales: same seed, same shape
    d = T.fractal(np.random.default_rng(5), **{**kwargs, "amplitude_m": 0.3})
    np.testing.assert_allclose(d.heights_m, 3.0 * a.heights_m, atol=1e-12)


@pytest.mark.parametrize("amplitude_m", [0.05, 0.4])
def test_fractal_amplitude_is_rms_times_sqrt2(amplitude_m: float) -> None:
    terrain = T.fractal(
        np.random.default_rng(1), half_size_m=30.0, resolution=96, amplitude_m=amplitude_m, wavelength_m=5.0
    )
    heights = terrain.heights_m
    assert abs(heights.mean()) < 1e-12
    assert math.sqrt(2.0) * heights.std() == pytest.approx(amplitude_m, rel=1e-9)


def _radial_power(terrain: T.Terrain, edges: np.ndarray) -> np.ndarray:
    nrow, ncol = terrain.heights_m.shape
    dx, dy = terrain.cell_size_m
    power = np.abs(np.fft.fft2(terrain.heights_m)) ** 2
    freq = np.hypot(np.fft.fftfreq(nrow, d=dy)[:, None], np.fft.fftfreq(ncol, d=dx)[None, :])
    return np.histogram(freq, bins=edges, weights=power)[0]


@pytest.mark.parametrize(("wavelength_m", "beta"), [(3.0, 2.4), (8.0, 2.2), (5.0, 3.0)])
def test_fractal_dominant_wavelength(wavelength_m: float, beta: float) -> None:
    terrain = T.fractal(
        np.random.default_rng(2),
        half_size_m=50.0,
        resolution=256,
        amplitude_m=0.2,
        wavelength_m=wavelength_m,
        roughness_beta=beta,
    )
    cutoff = 1.0 / wavelength_m
    edges = cutoff * (1 - 1e-9) * (1.0 + 0.25 * np.arange(-3, 9))  # rings of equal width in frequency
    power = _radial_power(terrain, edges)
    assert power[:3].sum() < 1e-20 * power.sum()  # nothing longer than the wavelength
    assert int(np.argmax(power)) == 3  # most power in [1/λ, 1.25/λ): the dominant feature size is λ
    expected_ratio = (2.125 / 1.125) ** (1.0 - beta)  # ring power ∝ f^(1−β)
    assert power[7] / power[3] == pytest.approx(expected_ratio, rel=0.3)


def test_fractal_beta_controls_roughness() -> None:
    kwargs = dict(half_size_m=20.0, resolution=128, amplitude_m=0.2, wavelength_m=4.0)
    slopes = []
    for beta in (2.0, 4.0):
        terrain = T.fractal(np.random.default_rng(4), roughness_beta=beta, **kwargs)
        slopes.append(np.std(np.diff(terrain.heights_m, axis=1)))
    # same RMS height, but smaller β keeps more short-wavelength energy: steeper (expected ratio ≈ 1.7)
    assert slopes[0] > 1.4 * slopes[1]


# --- primitives --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("direction_rad", [0.0, math.pi / 2, math.radians(30.0), math.pi])
def test_slope_angle_from_gradient(direction_rad: float) -> None:
    angle = math.radians(12.0)
    terrain = T.Slope(angle_rad=angle, start_x_m=-5.0, end_x_m=5.0, direction_rad=direction_rad).apply(
        T.flat(20.0, 81))
    ux, uy = math.cos(direction_rad), math.sin(direction_rad)
    dzdx, dzdy = terrain.gradient_at(0.3 * ux - 0.1 * uy, 0.3 * uy + 0.1 * ux)
    assert math.atan(math.hypot(dzdx, dzdy)) == pytest.approx(angle, abs=1e-9)
    assert math.atan2(dzdy, dzdx) == pytest.approx(math.atan2(uy, ux), abs=1e-9)
    before = terrain.height_at(-8.0 * ux, -8.0 * uy)
    after = terrain.height_at(8.0 * ux, 8.0 * uy)
    assert before == pytest.approx(0.0, abs=1e-12)
    assert after - before == pytest.approx(10.0 * math.tan(angle), abs=1e-9)
    assert np.hypot(*terrain.gradient_at(9.0 * ux + 0.05, 9.0 * uy + 0.05)) == pytest.approx(0.0, abs=1e-9)


def test_step_bump_trench_pad() -> None:
    base = T.flat(10.0, 201)  # 0.1 m cells
    step = T.Step(height_m=0.2, x_m=1.05).apply(base)
    assert step.height_at(0.9, 0.0) == 0.0 and step.height_at(1.2, 3.0) == pytest.approx(0.2)
    smooth = T.Step(height_m=0.2, x_m=1.0, transition_m=2.0).apply(base)
    assert smooth.height_at(1.0, 0.0) == pytest.approx(0.1) and smooth.height_at(2.0, 0.0) == pytest.approx(0.2)

    bump = T.Bump(height_m=0.3, center_xy_m=(2.0, -1.0), radius_m=1.5).apply(base)
    assert bump.height_at(2.0, -1.0) == pytest.approx(0.3)
    assert bump.height_at(2.0 + 0.75 * math.cos(1.0), -1.0 + 0.75 * math.sin(1.0)) == pytest.approx(0.15, abs=3e-3)
    assert bump.height_at(2.0, 0.6) == 0.0 and bump.height_at(3.6, -1.0) == 0.0

    trench = T.Trench(depth_m=0.25, x_m=-3.0, width_m=1.0).apply(base)
    assert trench.height_at(-3.0, 4.0) == pytest.approx(-0.25)
    assert trench.height_at(-2.4, 0.0) == 0.0 and trench.height_at(-3.6, 0.0) == 0.0

    hilly = T.fractal(np.random.default_rng(0), half_size_m=10.0, resolution=101, amplitude_m=0.3, wavelength_m=3.0)
    pad = T.Pad(center_xy_m=(1.0, 1.0), radius_m=2.0, blend_m=1.0, height_m=0.05).apply(hilly)
    angles = np.linspace(0, 2 * np.pi, 50)
    np.testing.assert_allclose(pad.height_at(1 + 1.7 * np.cos(angles), 1 + 1.7 * np.sin(angles)), 0.05, atol=1e-12)
    # level and untouched a cell diagonal (0.28 m) away from the pad's edges
    far = pad.height_at(1 + 3.3 * np.cos(angles), 1 + 3.3 * np.sin(angles))
    np.testing.assert_allclose(far, hilly.height_at(1 + 3.3 * np.cos(angles), 1 + 3.3 * np.sin(angles)), atol=1e-12)


# --- materials ---------------------------------------------------------------------------------------------------


def test_transition_boundary_within_half_a_material_cell() -> None:
    for x0 in (3.0, 3.013, -12.37):
        terrain = T.transition(x0)
        wx, _ = terrain.material_cell_size_m
        x = np.linspace(x0 - 2.0, x0 + 2.0, 4001)
        names = np.array(terrain.material_names)[terrain.material_index_at(x, 0.3)]
        assert np.all(names[x < x0 - wx / 2] == "concrete")
        assert np.all(names[x >= x0 + wx / 2] == "loose-sand")
        assert terrain.material_name_at(x0 - 0.5, 9.9) == "concrete"
        assert terrain.material_name_at(x0 + 0.5, -9.9) == "loose-sand"
        assert np.all(terrain.heights_m == 0.0)
    aligned = T.transition(3.0)  # 3.0 is a material cell boundary (0.05 m cells from -50 m): exact
    assert aligned.material_name_at(3.0 + 1e-9, 0.0) == "loose-sand"
    assert aligned.material_name_at(3.0 - 1e-9, 0.0) == "concrete"


def test_regions_paint_in_order_and_lookup_is_vectorised() -> None:
    regions = [
        T.HalfPlane(material="grass", point_xy_m=(0.0, 1.0), direction_rad=math.pi / 2),  # y >= 1
        T.Rectangle(material="packed-dirt", min_xy_m=(-2.0, -2.0), max_xy_m=(2.0, 2.0)),
        T.Disc(material="loose-sand", center_xy_m=(2.0, 2.0), radius_m=1.0),
    ]
    terrain = T.with_material_regions(T.flat(5.0, 11), regions, material_resolution=200)
    assert terrain.material_index.shape == (200, 200)
    points = {
        (0.0, -4.0): "concrete",
        (-4.0, 4.0): "grass",
        (-1.0, 1.5): "packed-dirt",
        (1.0, -1.0): "packed-dirt",
        (2.5, 2.5): "loose-sand",
        (2.7, 1.5): "loose-sand",
        (4.0, 4.0): "grass",
    }
    for (x, y), name in points.items():
        assert terrain.material_name_at(x, y) == name, (x, y)
    xy = np.array(list(points))
    index = terrain.material_index_at(xy[:, 0], xy[:, 1])
    assert [terrain.material_names[i] for i in index] == list(points.values())
    assert T.uniform(terrain, "grass").material_name_at(2.5, 2.5) == "grass"
    # painting a uniform (1x1) map uses the height grid, not one cell
    half = T.with_material_regions(T.flat(5.0, 11), [T.HalfPlane.x_at_least(0.0, "grass")])
    assert half.material_index.shape == (11, 11)
    assert half.material_name_at(-1.0, 0.0) == "concrete" and half.material_name_at(1.0, 0.0) == "grass"


# --- mesh --------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("stride", "nr", "nc"), [(1, 21, 33), (3, 8, 12)])  # stride 3: rows 0, 3, ..., 18, 20
def test_mesh_counts_orientation_and_colours(rough: T.Terrain, stride: int, nr: int, nc: int) -> None:
    painted = T.with_material_regions(rough, [T.HalfPlane.x_at_least(0.0, "loose-sand")], material_resolution=64)
    vertices, triangles, colors = T.terrain_mesh(painted, stride=stride)
    assert vertices.shape == (nr * nc, 3) and vertices.dtype == np.float32
    assert triangles.shape == (2 * (nr - 1) * (nc - 1), 3) and triangles.dtype == np.uint32
    assert colors.shape == (nr * nc, 3) and colors.dtype == np.uint8
    assert triangles.max() == nr * nc - 1
    # the mesh spans the whole terrain and lies on its surface
    np.testing.assert_allclose(vertices[:, :2].min(0), [-6.0, -4.0])
    np.testing.assert_allclose(vertices[:, :2].max(0), [6.0, 4.0])
    np.testing.assert_allclose(vertices[:, 2], painted.height_at(vertices[:, 0], vertices[:, 1]), atol=1e-6)
    # counter-clockwise from above: normals point up
    a, b, c = (vertices[triangles[:, k]].astype(np.float64) for k in range(3))
    assert np.all(np.cross(b - a, c - a)[:, 2] > 0)
    # sand is lighter than concrete, and the colours argument overrides
    left, right = vertices[:, 0] < -0.5, vertices[:, 0] > 0.5
    assert colors[right].astype(float).mean() > colors[left].astype(float).mean() + 20
    _, _, red = T.terrain_mesh(painted, stride=stride, colors={"loose-sand": (1.0, 0.0, 0.0)})
    assert np.all(red[right, 1:] == 0) and np.all(red[right, 0] >= 0.85 * 255 - 1)
    np.testing.assert_array_equal(red[left], colors[left])


def test_mesh_triangles_follow_mujoco_diagonal() -> None:
    """A ridge along one diagonal of a single cell shows which diagonal the mesh uses."""
    heights = np.array([[1.0, 0.0], [0.0, 1.0]])  # (0,0) and (1,1) high
    terrain = T.Terrain(heights, 1.0, 1.0, ("concrete",), np.zeros((1, 1), dtype=int))
    vertices, triangles, _ = T.terrain_mesh(terrain)
    centroids = vertices[triangles].mean(axis=1)
    # MuJoCo's triangles both contain the high diagonal: each centroid is at height 2/3
    np.testing.assert_allclose(centroids[:, 2], 2.0 / 3.0, atol=1e-6)
    np.testing.assert_allclose(terrain.height_at(centroids[:, 0], centroids[:, 1]), 2.0 / 3.0, atol=1e-6)


def test_rough_course_is_level_at_the_start_and_seeded() -> None:
    a = T.rough_course(np.random.default_rng(3), half_size_m=20.0, resolution=101)
    b = T.rough_course(np.random.default_rng(3), half_size_m=20.0, resolution=101)
    np.testing.assert_array_equal(a.heights_m, b.heights_m)
    angles = np.linspace(0, 2 * np.pi, 40)
    rim = a.height_at(2.3 * np.cos(angles), 2.3 * np.sin(angles))  # a cell diagonal inside the pad
    np.testing.assert_allclose(rim, a.height_at(0.0, 0.0), atol=1e-12)
    assert np.ptp(a.heights_m) > 0.2
    assert a.material_name_at(10.0, 10.0) == "dry-sand"


def test_terrain_is_immutable_and_validated() -> None:
    terrain = T.flat(2.0, 3)
    with pytest.raises(ValueError):
        terrain.heights_m[0, 0] = 1.0
    with pytest.raises(ValueError, match="material_index"):
        T.Terrain(np.zeros((3, 3)), 1.0, 1.0, ("concrete",), np.ones((2, 2), dtype=int))
    with pytest.raises(ValueError, match="heights_m"):
        T.Terrain(np.zeros((1, 3)), 1.0, 1.0, ("concrete",), np.zeros((1, 1), dtype=int))
