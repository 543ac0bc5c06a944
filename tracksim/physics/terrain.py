"""Seeded heightfield terrain, shape primitives and material maps (pure numpy; no MuJoCo import).

The paper ran its field trials "in an uneven terrain consisting of mostly sand" (Tisland et al. 2022, §3.2, Fig. 4)
and asks how the controllers "handle transitions between different terrain types" (§6). This module builds such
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
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "MATERIAL_COLORS_RGB",
    "material_rgb",
    "Disc",
    "HalfPlane",
    "Rectangle",
    "Region",
    "Terrain",
    "flat",
    "fractal",
    "hfield_arrays",
    "rough_course",
    "terrain_mesh",
    "transition",
    "uniform",
    "with_bump",
    "with_flat_pad",
    "with_iso8608_roughness",
    "iso8608_heights",
    "ISO8608_GD_N0_M3",
    "with_material_regions",
    "with_slope",
    "with_step",
    "with_trench",
]

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike

MATERIAL_COLORS_RGB: dict[str, tuple[int, int, int]] = {
    "concrete": (150, 150, 148),
    "packed-dirt": (128, 98, 66),
    "grass": (84, 132, 58),
    "dry-sand": (214, 188, 132),
    "loose-sand": (236, 214, 162),
}
"""Fallback display colour per material name (sRGB 0–255) for :func:`terrain_mesh` when neither its ``colors``
argument nor ``tracksim.physics.materials`` gives one."""

MIN_ELEVATION_M = 1e-6
"""hfield elevation_z [m] used for a perfectly flat field (MuJoCo needs elevation_z > 0)."""

DEFAULT_BASE_THICKNESS_M = 1.0
"""hfield base_z [m]: thickness of the solid box under the lowest terrain point."""

_FLAT_RANGE_M = 1e-9  # height ranges below this are treated as perfectly flat
_MATERIAL_DTYPE = np.int16


@functools.cache
def _material_registry() -> Mapping[str, Any]:
    """``tracksim.physics.materials.MATERIALS`` (name → Material) if that module defines it, else {}."""
    try:
        materials = importlib.import_module("tracksim.physics.materials")
    except ImportError:
        return {}
    registry = getattr(materials, "MATERIALS", None)
    return registry if isinstance(registry, Mapping) else {}


# ---------------------------------------------------------------------------------------------------------------
# Per-axis arguments (values are validated once, by the scenario schema; these only convert)


def _pair(value: Any) -> tuple[float, float]:
    """A number or an (x, y) pair as (x, y); a number means the same value on both axes."""
    if isinstance(value, Sequence | np.ndarray) and not isinstance(value, str):
        x, y = value
        return float(x), float(y)
    return float(value), float(value)


def _counts(value: Any) -> tuple[int, int]:
    """An int or an (n_x, n_y) pair as (n_x, n_y)."""
    if isinstance(value, Sequence | np.ndarray) and not isinstance(value, str):
        n_x, n_y = value
        return int(n_x), int(n_y)
    return int(value), int(value)


# ---------------------------------------------------------------------------------------------------------------
# Terrain


@dataclass(frozen=True, eq=False)
class Terrain:
    """Heights and materials over the rectangle [−half_size_x_m, half_size_x_m] × [−half_size_y_m, half_size_y_m].

    Attributes:
        heights_m: (nrow, ncol) vertex heights [m], nrow, ncol >= 2; MuJoCo hfield layout (row → y, row 0 at
            −half_size_y_m; column → x). Stored read-only as float64.
        half_size_x_m: Half extent along x [m].
        half_size_y_m: Half extent along y [m].
        material_names: Names indexed by ``material_index`` (names of ``tracksim.physics.materials.MATERIALS``).
        material_index: (mrow, mcol) cell-centred indices into ``material_names`` over the same rectangle; its
            resolution is independent of the heights'. Stored read-only.
    """

    heights_m: FloatArray
    half_size_x_m: float
    half_size_y_m: float
    material_names: tuple[str, ...]
    material_index: npt.NDArray[np.integer]

    def __post_init__(self) -> None:
        heights = np.array(self.heights_m, dtype=np.float64, order="C", copy=True)
        if heights.ndim != 2 or heights.shape[0] < 2 or heights.shape[1] < 2:
            raise ValueError(f"heights_m: shape {heights.shape} is invalid (must be (nrow, ncol) with both >= 2)")
        if not np.all(np.isfinite(heights)):
            raise ValueError("heights_m: contains non-finite values (must all be finite)")
        heights.setflags(write=False)
        object.__setattr__(self, "heights_m", heights)
        for key in ("half_size_x_m", "half_size_y_m"):
            object.__setattr__(self, key, float(getattr(self, key)))

        names = tuple(self.material_names)
        if not names:
            raise ValueError("material_names: is empty (must name at least one material)")
        if len(set(names)) != len(names):
            raise ValueError(f"material_names: {list(names)} has duplicates (must be unique)")
        object.__setattr__(self, "material_names", names)

        index = np.asarray(self.material_index)
        if index.ndim != 2 or index.shape[0] < 1 or index.shape[1] < 1:
            raise ValueError(f"material_index: shape {index.shape} is invalid (must be (mrow, mcol) with both >= 1)")
        if not np.issubdtype(index.dtype, np.integer):
            raise ValueError(f"material_index: dtype {index.dtype} is invalid (must be an integer type)")
        if index.min() < 0 or index.max() >= len(names):
            raise ValueError(
                f"material_index: values in [{index.min()}, {index.max()}] are out of range "
                f"(must be in [0, {len(names) - 1}])"
            )
        index = np.array(index, dtype=_MATERIAL_DTYPE, order="C", copy=True)
        index.setflags(write=False)
        object.__setattr__(self, "material_index", index)

    # -- geometry ------------------------------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        """(nrow, ncol) of the height grid."""
        return self.heights_m.shape  # type: ignore[return-value]

    @property
    def cell_size_m(self) -> tuple[float, float]:
        """Height-grid spacing (dx, dy) [m]."""
        nrow, ncol = self.heights_m.shape
        return 2.0 * self.half_size_x_m / (ncol - 1), 2.0 * self.half_size_y_m / (nrow - 1)

    @property
    def material_cell_size_m(self) -> tuple[float, float]:
        """Material-grid cell size (wx, wy) [m]."""
        mrow, mcol = self.material_index.shape
        return 2.0 * self.half_size_x_m / mcol, 2.0 * self.half_size_y_m / mrow

    def grid_xy(self) -> tuple[FloatArray, FloatArray]:
        """Vertex coordinates: (x (ncol,), y (nrow,)) [m]."""
        nrow, ncol = self.heights_m.shape
        return (
            np.linspace(-self.half_size_x_m, self.half_size_x_m, ncol),
            np.linspace(-self.half_size_y_m, self.half_size_y_m, nrow),
        )

    def _locate(self, x: ArrayLike, y: ArrayLike) -> tuple[Any, ...]:
        """In-cell fractions (u along x, v along y, in [0, 1]; NaN for NaN input) and the cell's corner heights
        (h00, h10 = +x neighbour, h01 = +y neighbour, h11) of points clamped to the grid."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        nrow, ncol = self.heights_m.shape
        dx, dy = self.cell_size_m
        fx = np.clip((x + self.half_size_x_m) / dx, 0.0, ncol - 1)
        fy = np.clip((y + self.half_size_y_m) / dy, 0.0, nrow - 1)
        # NaN points index cell 0 but keep NaN fractions, so results are NaN rather than an IndexError
        col = np.minimum(np.floor(np.nan_to_num(fx)).astype(np.intp), ncol - 2)
        row = np.minimum(np.floor(np.nan_to_num(fy)).astype(np.intp), nrow - 2)
        h = self.heights_m
        return (
            fx - col,
            fy - row,
            h[row, col],
            h[row, col + 1],
            h[row + 1, col],
            h[row + 1, col + 1],
        )

    def height_at(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Surface height [m] at world (x, y) [m], the surface MuJoCo collides with (vectorised, broadcasting).

        Piecewise linear on the two triangles of each cell split along the (row, col)–(row + 1, col + 1) diagonal,
        as MuJoCo does; exact at vertices. Points outside the rectangle get the height of the nearest edge point.
        """
        u, v, h00, h10, h01, h11 = self._locate(x, y)
        lower = u >= v  # triangle (row, col), (row, col + 1), (row + 1, col + 1)
        return np.where(
            lower,
            h00 + u * (h10 - h00) + v * (h11 - h10),
            h00 + v * (h01 - h00) + u * (h11 - h01),
        )

    def gradient_at(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Surface slope (dz/dx, dz/dy) [m/m] at world (x, y) [m] (vectorised).

        The exact derivative of :meth:`height_at`: constant on each triangle (on a shared edge, the triangle that
        :meth:`height_at` uses). Outside the rectangle it returns the slope of the nearest edge triangle.
        """
        u, v, h00, h10, h01, h11 = self._locate(x, y)
        dx, dy = self.cell_size_m
        lower = u >= v
        unknown = np.isnan(u) | np.isnan(v)
        dzdx = np.where(unknown, np.nan, np.where(lower, h10 - h00, h11 - h01) / dx)
        dzdy = np.where(unknown, np.nan, np.where(lower, h11 - h10, h01 - h00) / dy)
        return dzdx, dzdy

    def normal_at(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Upward unit surface normal (..., 3) at world (x, y) [m]."""
        dzdx, dzdy = self.gradient_at(x, y)
        normal = np.stack([-dzdx, -dzdy, np.ones_like(dzdx)], axis=-1)
        return normal / np.linalg.norm(normal, axis=-1, keepdims=True)

    def material_index_at(self, x: ArrayLike, y: ArrayLike) -> npt.NDArray[np.intp]:
        """Index into ``material_names`` of the material cell containing world (x, y) [m] (vectorised)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        mrow, mcol = self.material_index.shape
        wx, wy = self.material_cell_size_m
        fx = np.clip(np.nan_to_num((x + self.half_size_x_m) / wx), 0.0, mcol - 1)
        fy = np.clip(np.nan_to_num((y + self.half_size_y_m) / wy), 0.0, mrow - 1)
        col, row = np.floor(fx).astype(np.intp), np.floor(fy).astype(np.intp)
        return self.material_index[row, col].astype(np.intp)

    def material_name_at(self, x: float, y: float) -> str:
        """Material name at one world point (x, y) [m]."""
        return self.material_names[int(self.material_index_at(x, y))]

    def contains(self, x: ArrayLike, y: ArrayLike, margin_m: float = 0.0) -> npt.NDArray[np.bool_]:
        """Whether world (x, y) [m] lies inside the rectangle shrunk by ``margin_m`` [m] on every side."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        return (np.abs(x) <= self.half_size_x_m - margin_m) & (np.abs(y) <= self.half_size_y_m - margin_m)

    def with_heights(self, heights_m: ArrayLike) -> Terrain:
        """A copy with new vertex heights [m] of the same shape (materials kept)."""
        heights_m = np.asarray(heights_m, dtype=np.float64)
        if heights_m.shape != self.heights_m.shape:
            raise ValueError(f"heights_m: shape {heights_m.shape} is invalid (must be {self.heights_m.shape})")
        return dataclasses.replace(self, heights_m=heights_m)

    def __repr__(self) -> str:
        nrow, ncol = self.heights_m.shape
        return (
            f"Terrain({2 * self.half_size_x_m:g} m x {2 * self.half_size_y_m:g} m, heights {nrow}x{ncol} in "
            f"[{self.heights_m.min():.3g}, {self.heights_m.max():.3g}] m, materials "
            f"{self.material_index.shape[0]}x{self.material_index.shape[1]} {list(self.material_names)})"
        )


def _vertex_xy(terrain: Terrain) -> tuple[FloatArray, FloatArray]:
    """Vertex coordinate grids (X, Y), each (nrow, ncol) [m]."""
    xs, ys = terrain.grid_xy()
    return np.meshgrid(xs, ys)


def _along(x: FloatArray, y: FloatArray, direction_rad: float) -> FloatArray:
    """Coordinate [m] along the unit vector at ``direction_rad`` from the world x axis."""
    return x * math.cos(direction_rad) + y * math.sin(direction_rad)


def _raised_cosine(t: FloatArray) -> FloatArray:
    """1 at t <= 0, 0 at t >= 1, C1-smooth in between."""
    t = np.clip(t, 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * t))


# ---------------------------------------------------------------------------------------------------------------
# Base builders


def flat(
    half_size_m: float | tuple[float, float] = 50.0,
    resolution: int | tuple[int, int] = 64,
    material: str = "concrete",
) -> Terrain:
    """Level terrain at z = 0.

    Args:
        half_size_m: Half extent [m], a float or (x, y).
        resolution: Vertices per axis, an int or (n_x, n_y); each in [2, 4096].
        material: Material of the whole terrain.

    Returns:
        The terrain, with a 1×1 material grid.
    """
    half_x, half_y = _pair(half_size_m)
    n_x, n_y = _counts(resolution)
    return Terrain(np.zeros((n_y, n_x)), half_x, half_y, (material,), np.zeros((1, 1), dtype=_MATERIAL_DTYPE))


def fractal(
    rng: np.random.Generator,
    *,
    half_size_m: float | tuple[float, float] = 50.0,
    resolution: int | tuple[int, int] = 256,
    amplitude_m: float,
    wavelength_m: float,
    roughness_beta: float = 2.4,
    material: str = "dry-sand",
) -> Terrain:
    """Spectral fractional-Brownian-motion terrain with a dominant feature size.

    White Gaussian noise is filtered in the Fourier domain (``np.fft.rfft2``) by an amplitude spectrum f^(−β/2),
    i.e. a power spectral density ∝ f^(−β) (f the radial spatial frequency [1/m]), with every component of
    wavelength longer than ``wavelength_m`` (f < 1/wavelength_m) removed. The radially summed power then falls
    as f^(1−β) from its maximum at 1/wavelength_m, so ``wavelength_m`` is the dominant feature size (crest to crest)
    and there are no longer hills. β ≈ 2.2 is rough, 2.6–3.0 rolling (``apis.md`` §4). The field is periodic over the
    FFT grid (n·cell) and has zero mean.

    **Amplitude meaning:** the heights are scaled so that their RMS (about the zero mean) is exactly
    ``amplitude_m / √2``, the RMS of a sinusoid of amplitude ``amplitude_m``. The field is Gaussian, so its extremes
    go further: on a 256² grid (λ = 4 m over 100 m) the highest and lowest points lay 3.8–5.2 × RMS from the mean
    over 20 seeds.

    Args:
        rng: Source of randomness (the only one); the same generator state gives the same terrain.
        half_size_m: Half extent [m], a float or (x, y).
        resolution: Vertices per axis, an int or (n_x, n_y); each in [2, 4096].
        amplitude_m: Equivalent sinusoid amplitude [m] (>= 0): RMS height × √2.
        wavelength_m: Dominant (and longest) wavelength [m], between two cells and the grid's longer side.
        roughness_beta: Spectral exponent β of the PSD f^(−β), in (1, 6]; larger is smoother.
        material: Material of the whole terrain.

    Returns:
        The terrain, with a 1×1 material grid.
    """
    half_x, half_y = _pair(half_size_m)
    n_x, n_y = _counts(resolution)
    dx, dy = 2 * half_x / (n_x - 1), 2 * half_y / (n_y - 1)
    # Draw the noise even for amplitude 0 so that a generator advances the same way whatever the amplitude.
    noise = rng.standard_normal((n_y, n_x))
    freq = np.hypot(np.fft.fftfreq(n_y, d=dy)[:, None], np.fft.rfftfreq(n_x, d=dx)[None, :])
    passband = freq >= (1.0 - 1e-9) / wavelength_m
    gain = np.zeros_like(freq)
    gain[passband] = freq[passband] ** (-0.5 * roughness_beta)
    heights = np.fft.irfft2(np.fft.rfft2(noise) * gain, s=(n_y, n_x))
    heights -= heights.mean()
    rms = float(np.sqrt(np.mean(heights**2)))
    if amplitude_m == 0.0 or rms == 0.0:
        heights = np.zeros((n_y, n_x))
    else:
        heights *= amplitude_m / math.sqrt(2.0) / rms
    return Terrain(heights, half_x, half_y, (material,), np.zeros((1, 1), dtype=_MATERIAL_DTYPE))


#: ISO 8608 road-roughness classes: geometric-mean displacement PSD G_d(n0) at n0 = 0.1 cycles/m [m³]
#: (ISO 8608:2016, Table C.1; class boundaries are a factor 4 apart, classes A–H = 16·4^i × 10⁻⁶ m³).
ISO8608_GD_N0_M3: dict[str, float] = {c: 16e-6 * 4.0**i for i, c in enumerate("ABCDEFGH")}
#: ISO 8608 reference spatial frequency n0 [cycles/m] and the waviness w of its PSD.
ISO8608_N0_CPM = 0.1
ISO8608_WAVINESS = 2.0


def iso8608_heights(
    rng: np.random.Generator,
    shape: tuple[int, int],
    cell_size_m: tuple[float, float],
    gd_n0_m3: float,
    *,
    longest_wavelength_m: float = 20.0,
) -> FloatArray:
    """Isotropic Gaussian heights (rows → y, columns → x) whose profile along any line has an ISO 8608 spectrum.

    ISO 8608 specifies the one-sided displacement PSD of a *profile*, G_d(n) = G_d(n0)(n/n0)^(−w) with
    n0 = 0.1 cycles/m and w = 2 (n [cycles/m]). The isotropic surface whose every straight profile has that
    spectrum has the two-sided 2D PSD S₂(ν) = G_d(n0) n0² / (4 ν³) (ν = |(n_x, n_y)|): integrating S₂ over n_y
    gives the two-sided profile PSD G_d(n0) n0² n⁻² ∫(1 + u²)^(−3/2) du / 4 = G_d(n0) n0² n⁻² / 2, i.e.
    G_d(n) one-sided. Unit white noise on a grid of cells dx·dy has the two-sided PSD dx·dy, so the noise is
    filtered by √(S₂/(dx dy)). Wavelengths longer than ``longest_wavelength_m`` (ν below its inverse) are removed:
    they are the course's shape, not roughness at vehicle scale, and without the cut the variance diverges as n → 0.
    Profile spectra are exact for 1/longest_wavelength_m ≤ n well below the Nyquist frequency (near it, the n_y
    integral is cut by the grid and the profile PSD falls short: about 2.5 % at 1/4 of Nyquist, 20 % at 3/4).
    The field is periodic over the grid and has zero mean.

    Args:
        rng: Source of randomness.
        shape: (n_y, n_x) vertices.
        cell_size_m: (dx, dy) [m].
        gd_n0_m3: G_d(n0) [m³], e.g. ``ISO8608_GD_N0_M3["E"]``.
        longest_wavelength_m: Longest wavelength kept [m].
    """
    n_y, n_x = shape
    dx, dy = cell_size_m
    nu = np.hypot(np.fft.fftfreq(n_y, d=dy)[:, None], np.fft.rfftfreq(n_x, d=dx)[None, :])
    keep = nu >= (1.0 - 1e-9) / longest_wavelength_m
    psd = np.zeros_like(nu)
    psd[keep] = gd_n0_m3 * ISO8608_N0_CPM**ISO8608_WAVINESS / (4.0 * nu[keep] ** (ISO8608_WAVINESS + 1.0))
    noise = rng.standard_normal((n_y, n_x))
    return np.fft.irfft2(np.fft.rfft2(noise) * np.sqrt(psd / (dx * dy)), s=(n_y, n_x))


def with_iso8608_roughness(
    terrain: Terrain,
    rng: np.random.Generator,
    roughness_class: str,
    *,
    longest_wavelength_m: float = 20.0,
) -> Terrain:
    """``terrain`` with ISO 8608 roughness of class A–H added to its heights (:func:`iso8608_heights`).

    Classes for the ground under a slow tracked vehicle (reasoning; ISO 8608 classifies roads, off-road surfaces are
    usually placed in its upper classes): D–E for a levelled sand test area, F–G for driven-over, uneven sand,
    H for rough tracks. The fBm of :func:`fractal` describes the longer undulation; this adds the vehicle-scale
    content (0.5–5 m wavelengths) with a spectrum a user can name.
    """
    dx, dy = terrain.cell_size_m
    # field-check's variability options, not scenario keys: checked here, where they are used
    if roughness_class not in ISO8608_GD_N0_M3:
        raise ValueError(f"roughness_class: {roughness_class!r} is not a valid choice "
                         f"(choices: {', '.join(ISO8608_GD_N0_M3)})")
    low, high = 2.0 * max(dx, dy), 2.0 * max(terrain.half_size_x_m, terrain.half_size_y_m)
    if not low <= longest_wavelength_m <= high:
        raise ValueError(f"longest_wavelength_m: {longest_wavelength_m:g} is out of range "
                         f"(must be in [{low:g}, {high:g}])")
    added = iso8608_heights(rng, terrain.shape, (dx, dy), ISO8608_GD_N0_M3[roughness_class],
                            longest_wavelength_m=longest_wavelength_m)
    return terrain.with_heights(terrain.heights_m + added)


# ---------------------------------------------------------------------------------------------------------------
# Shape primitives (added to the heights; the material map is untouched)


def with_slope(
    terrain: Terrain,
    angle_rad: float,
    start_x_m: float,
    end_x_m: float | None = None,
    direction_rad: float = 0.0,
) -> Terrain:
    """Add a ramp rising at ``angle_rad`` along ``direction_rad``.

    With s = x·cos(direction_rad) + y·sin(direction_rad) [m], the added height is 0 for s <= start_x_m,
    tan(angle_rad)·(s − start_x_m) on the ramp and constant (a plateau) after s = end_x_m.

    Args:
        terrain: Terrain to add to.
        angle_rad: Ramp angle [rad] in (−π/2, π/2); negative descends.
        start_x_m: Start of the ramp along the direction [m].
        end_x_m: End of the ramp along the direction [m] (> start_x_m), or None for a ramp to the edge.
        direction_rad: Uphill direction [rad] from the world x axis (0: rising towards +x).
    """
    s = _along(*_vertex_xy(terrain), direction_rad)
    run = np.clip(s - start_x_m, 0.0, None if end_x_m is None else end_x_m - start_x_m)
    return terrain.with_heights(terrain.heights_m + math.tan(angle_rad) * run)


def with_step(
    terrain: Terrain,
    height_m: float,
    x_m: float,
    direction_rad: float = 0.0,
    transition_m: float = 0.0,
) -> Terrain:
    """Add a step of ``height_m`` where s = x·cos(direction_rad) + y·sin(direction_rad) >= x_m.

    A heightfield cannot hold a vertical face: with ``transition_m`` = 0 the step rises across the one grid cell
    containing x_m (slope height/cell), otherwise as a raised-cosine over [x_m − transition_m/2, x_m +
    transition_m/2].

    Args:
        terrain: Terrain to add to.
        height_m: Step height [m]; negative steps down.
        x_m: Step position along the direction [m].
        direction_rad: Direction [rad] from the world x axis in which the step is climbed.
        transition_m: Width of a smooth transition [m] (>= 0).
    """
    s = _along(*_vertex_xy(terrain), direction_rad)
    if transition_m == 0.0:
        profile = (s >= x_m).astype(np.float64)
    else:
        profile = 1.0 - _raised_cosine((s - (x_m - 0.5 * transition_m)) / transition_m)
    return terrain.with_heights(terrain.heights_m + height_m * profile)


def with_bump(
    terrain: Terrain,
    height_m: float,
    center_xy_m: tuple[float, float],
    radius_m: float,
) -> Terrain:
    """Add a smooth round bump: height_m·(1 + cos(π r/radius_m))/2 for r < radius_m (C1, zero slope at the rim).

    Args:
        terrain: Terrain to add to.
        height_m: Bump height [m]; negative makes a dip.
        center_xy_m: Bump centre (x, y) [m].
        radius_m: Footprint radius [m] (> 0).
    """
    cx, cy = center_xy_m
    x, y = _vertex_xy(terrain)
    return terrain.with_heights(terrain.heights_m + height_m * _raised_cosine(np.hypot(x - cx, y - cy) / radius_m))


def with_trench(
    terrain: Terrain,
    depth_m: float,
    x_m: float,
    width_m: float,
    direction_rad: float = 0.0,
) -> Terrain:
    """Cut a straight ditch with a raised-cosine cross-section, perpendicular to ``direction_rad``.

    The added height is −depth_m·(1 + cos(2π (s − x_m)/width_m))/2 for |s − x_m| < width_m/2, with
    s = x·cos(direction_rad) + y·sin(direction_rad): a vehicle driving along ``direction_rad`` crosses it.

    Args:
        terrain: Terrain to add to.
        depth_m: Depth at the centre line [m] (>= 0).
        x_m: Centre line position along the direction [m].
        width_m: Full width at the top [m] (> 0).
        direction_rad: Crossing direction [rad] from the world x axis.
    """
    s = _along(*_vertex_xy(terrain), direction_rad)
    return terrain.with_heights(terrain.heights_m - depth_m * _raised_cosine(np.abs(s - x_m) / (0.5 * width_m)))


def with_flat_pad(
    terrain: Terrain,
    center_xy_m: tuple[float, float],
    radius_m: float,
    blend_m: float = 1.0,
    height_m: float | None = None,
) -> Terrain:
    """Level a disc (e.g. a start area), blending back to the terrain over a ring of width ``blend_m``.

    Heights inside ``radius_m`` become ``height_m``; between radius_m and radius_m + blend_m they move from
    ``height_m`` to the original heights along a raised cosine. Unlike the other primitives this replaces heights.

    Args:
        terrain: Terrain to edit.
        center_xy_m: Pad centre (x, y) [m].
        radius_m: Radius of the level part [m] (> 0).
        blend_m: Width of the blend ring [m] (>= 0).
        height_m: Pad height [m]; None uses the terrain height at the centre.
    """
    cx, cy = center_xy_m
    level = float(terrain.height_at(cx, cy)) if height_m is None else height_m
    x, y = _vertex_xy(terrain)
    r = np.hypot(x - cx, y - cy)
    weight = (r <= radius_m).astype(np.float64) if blend_m == 0.0 else _raised_cosine((r - radius_m) / blend_m)
    return terrain.with_heights(weight * level + (1.0 - weight) * terrain.heights_m)


# ---------------------------------------------------------------------------------------------------------------
# Material regions


@dataclass(frozen=True)
class HalfPlane:
    """Material where (p − point_xy_m)·(cos direction_rad, sin direction_rad) >= 0 (boundary included).

    Attributes:
        material: Material name.
        point_xy_m: A point (x, y) [m] on the boundary line.
        direction_rad: Direction [rad] from the world x axis pointing into the region.
    """

    material: str
    point_xy_m: tuple[float, float] = (0.0, 0.0)
    direction_rad: float = 0.0

    @classmethod
    def x_at_least(cls, x_m: float, material: str) -> HalfPlane:
        """The region x >= x_m [m]."""
        return cls(material, (x_m, 0.0), 0.0)

    def mask(self, x: FloatArray, y: FloatArray) -> npt.NDArray[np.bool_]:
        """Whether points (x, y) [m] are inside."""
        px, py = self.point_xy_m
        return _along(x - px, y - py, self.direction_rad) >= 0.0


@dataclass(frozen=True)
class Rectangle:
    """Material in the axis-aligned rectangle min_xy_m <= (x, y) <= max_xy_m [m] (boundary included)."""

    material: str
    min_xy_m: tuple[float, float]
    max_xy_m: tuple[float, float]

    def mask(self, x: FloatArray, y: FloatArray) -> npt.NDArray[np.bool_]:
        """Whether points (x, y) [m] are inside."""
        (x0, y0), (x1, y1) = self.min_xy_m, self.max_xy_m
        return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)


@dataclass(frozen=True)
class Disc:
    """Material within ``radius_m`` [m] of ``center_xy_m`` [m] (boundary included)."""

    material: str
    center_xy_m: tuple[float, float]
    radius_m: float

    def mask(self, x: FloatArray, y: FloatArray) -> npt.NDArray[np.bool_]:
        """Whether points (x, y) [m] are inside."""
        cx, cy = self.center_xy_m
        return np.hypot(x - cx, y - cy) <= self.radius_m


Region = HalfPlane | Rectangle | Disc


def _resample_materials(
    terrain: Terrain, material_resolution: int | tuple[int, int] | None
) -> tuple[npt.NDArray[np.intp], FloatArray, FloatArray]:
    """Material indices on a (possibly new) cell-centred grid, nearest-cell resampled, and the cell centres [m]."""
    if material_resolution is None:
        mrow, mcol = terrain.material_index.shape
        if (mrow, mcol) == (1, 1):  # a uniform map has no resolution worth keeping: use the height grid's
            mrow, mcol = terrain.heights_m.shape
    else:
        mcol, mrow = _counts(material_resolution)
    wx, wy = 2 * terrain.half_size_x_m / mcol, 2 * terrain.half_size_y_m / mrow
    x = -terrain.half_size_x_m + (np.arange(mcol) + 0.5) * wx
    y = -terrain.half_size_y_m + (np.arange(mrow) + 0.5) * wy
    xx, yy = np.meshgrid(x, y)
    return terrain.material_index_at(xx, yy), xx, yy


def uniform(terrain: Terrain, material: str, material_resolution: int | tuple[int, int] | None = None) -> Terrain:
    """The same heights with one material everywhere.

    Args:
        terrain: Terrain whose heights are kept.
        material: Material name.
        material_resolution: Material cells per axis, an int or (n_x, n_y); None gives a 1×1 grid.
    """
    mcol, mrow = (1, 1) if material_resolution is None else _counts(material_resolution)
    return dataclasses.replace(
        terrain, material_names=(material,), material_index=np.zeros((mrow, mcol), dtype=_MATERIAL_DTYPE)
    )


def with_material_regions(
    terrain: Terrain,
    regions: Iterable[Region],
    material_resolution: int | tuple[int, int] | None = None,
) -> Terrain:
    """Paint regions onto the material map, in order (later regions win where they overlap).

    Args:
        terrain: Terrain to paint on (heights kept).
        regions: :class:`HalfPlane`, :class:`Rectangle` or :class:`Disc` objects.
        material_resolution: Material cells per axis, an int or (n_x, n_y); None keeps the current grid, or takes
            the height grid's (ncol, nrow) if the current one is 1×1. A region boundary is placed to within half a
            material cell (cells are painted by their centres).
    """
    index, xx, yy = _resample_materials(terrain, material_resolution)
    names = list(terrain.material_names)
    for i, region in enumerate(regions):
        if not isinstance(region, Region):
            raise ValueError(f"regions[{i}]: {region!r} is not a HalfPlane, Rectangle or Disc")
        if region.material not in names:
            names.append(region.material)
        index = np.where(region.mask(xx, yy), names.index(region.material), index)
    return dataclasses.replace(terrain, material_names=tuple(names), material_index=index)


# ---------------------------------------------------------------------------------------------------------------
# MuJoCo and Rerun glue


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
        at −y, or at +y with ``xml_row_order``); size4 = [half_size_x_m, half_size_y_m, elevation_z, base_z] [m] with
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
    rgb01 = getattr(_material_registry().get(name), "rgb", None)
    if rgb01 is not None:
        return np.asarray(rgb01, dtype=np.float64) * 255.0
    if name in MATERIAL_COLORS_RGB:
        return np.asarray(MATERIAL_COLORS_RGB[name], dtype=np.float64)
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
    ``materials.MATERIALS[name].rgb`` in [0, 1], else :data:`MATERIAL_COLORS_RGB`) scaled by 0.85 at the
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


# ---------------------------------------------------------------------------------------------------------------
# Presets used by scenarios


def _cells_for(length_m: float, cell_m: float) -> int:
    return max(1, math.ceil(length_m / cell_m))


def transition(
    x0_m: float = 0.0,
    *,
    half_size_m: float | tuple[float, float] = (50.0, 10.0),
    resolution: int | tuple[int, int] = (64, 16),
    before: str = "concrete",
    after: str = "loose-sand",
    material_cell_m: float = 0.05,
) -> Terrain:
    """A flat strip: ``before`` for x < x0_m, ``after`` for x >= x0_m (the paper's §6 open question).

    Args:
        x0_m: Boundary position [m].
        half_size_m: Half extent [m], a float or (x, y).
        resolution: Height vertices per axis (the strip is flat, so few are needed).
        before: Material for x < x0_m.
        after: Material for x >= x0_m.
        material_cell_m: Material cell length along x [m] (> 0); the boundary lies within half of it of x0_m.
    """
    half_x, _ = _pair(half_size_m)
    ground = uniform(flat(half_size_m, resolution, before), before, (_cells_for(2 * half_x, material_cell_m), 1))
    return with_material_regions(ground, [HalfPlane(after, point_xy_m=(x0_m, 0.0))])


def rough_course(
    rng: np.random.Generator,
    *,
    half_size_m: float | tuple[float, float] = 50.0,
    resolution: int | tuple[int, int] = 256,
    amplitude_m: float = 0.1,
    wavelength_m: float = 4.0,
    roughness_beta: float = 2.4,
    material: str = "dry-sand",
    start_xy_m: tuple[float, float] = (0.0, 0.0),
    start_pad_radius_m: float = 3.0,
) -> Terrain:
    """Uneven sand like the paper's field trials (§3.2, Fig. 4), levelled around the start.

    Args:
        rng: Source of the fractal's randomness.
        half_size_m: Half extent [m], a float or (x, y).
        resolution: Height vertices per axis (256 over 100 m: 0.39 m cells).
        amplitude_m: Fractal amplitude [m] (RMS × √2).
        wavelength_m: Dominant bump wavelength [m].
        roughness_beta: PSD exponent.
        material: Material everywhere.
        start_xy_m: Centre of the level start pad (x, y) [m].
        start_pad_radius_m: Radius of the level start pad [m] (0 disables it); blends back over 2 m.
    """
    ground = fractal(rng, half_size_m=half_size_m, resolution=resolution, amplitude_m=amplitude_m,
                     wavelength_m=wavelength_m, roughness_beta=roughness_beta, material=material)
    if start_pad_radius_m > 0:
        ground = with_flat_pad(ground, center_xy_m=start_xy_m, radius_m=start_pad_radius_m, blend_m=2.0)
    return uniform(ground, material)
