"""Spatially varying soil: random fields of the material parameters with a correlation length.

Real sand is not one material: density, moisture, grain size and the ruts of earlier runs change its strength and
its resistance over metres. Geotechnical practice models such a property as a stationary random field (Vanmarcke,
*Random Fields: Analysis and Synthesis*, 1983; Fenton & Griffiths, *Risk Assessment in Geotechnical Engineering*,
2008, ch. 3). Here each varied parameter p(x, y) = p_material · f(x, y) with a lognormal factor

    f = exp(s g − s²/2),   s² = ln(1 + CV²),

so that f > 0, E[f] = 1 and the coefficient of variation of f is exactly CV; g is a zero-mean, unit-variance
Gaussian field with the squared-exponential correlation ρ(r) = exp(−(r/ℓ)²): ℓ (``correlation_length_m``) is the
distance at which the correlation of g has fallen to 1/e (Vanmarcke's scale of fluctuation of this model is √π ℓ).
g is white noise filtered in the Fourier domain by the square root of its spectral density
S(k) = π ℓ² exp(−k² ℓ²/4) (k [rad/m]), scaled so that its ensemble variance on the grid is exactly 1, on a grid
padded by 3ℓ on every side so that the periodic FFT does not correlate opposite edges.

Varied parameters (the MuJoCo plant multiplies them per pad, ``tracksim/physics/mujoco_plant.py``):

* the Coulomb friction μ (tanφ plus the cohesion term): ``friction_cv``. Plausible 0.03–0.10: the friction angle
  of sands has a coefficient of variation of about 5–15 % within a site (Phoon & Kulhawy, *Characterization of
  geotechnical variability*, Can. Geotech. J. 36, 1999, Table 6) [unverified transcription], tanφ's a little less
  at φ ≈ 30°.
* the motion resistance f_r: ``resistance_cv``. Plausible 0.1–0.3: f_r on sand follows sinkage, which follows
  density and moisture (Bekker k_φ and n change by tens of percent between loose and compacted or wet and dry
  sand, Wong, *Theory of Ground Vehicles*, Table 2.3) [estimate].
* correlation length ℓ: plausible 2–20 m. Horizontal scales of fluctuation of soil properties are reported from
  about 3 m to 80 m (Phoon & Kulhawy 1999) [unverified transcription]; a driven-over test area has patches of a
  few vehicle lengths (earlier ruts, wind-sorted sand), so the vehicle-scale end matters here [estimate].

Randomness only from the generator handed in (one per terrain, from the scenario seed).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from pydantic import model_validator

from tracksim.core.config import Table, real, rule_error

FloatArray = npt.NDArray[np.float64]


class SoilVariation(Table):
    """Spatially varying soil (``tracksim.physics.soil_variation``): lognormal random fields that multiply each
    material's friction μ and motion resistance f_r, with a squared-exponential correlation of length ℓ.

    Plausible (sources in ``tracksim.physics.soil_variation``): friction CV 0.03–0.10 (Phoon & Kulhawy 1999),
    resistance CV 0.1–0.3, ℓ 2–20 m. Drawn once per scenario from the root seed: every run drives over the same patches.
    """

    friction_cv: real("[0, 1]") = 0.0
    """Coefficient of variation of the friction factor [-]; 0 = uniform."""
    resistance_cv: real("[0, 1]") = 0.0
    """Coefficient of variation of the motion-resistance factor [-]; 0 = uniform."""
    correlation_length_m: real("[0.1, 1000] m") = 5.0
    """Correlation length ℓ [m]: the fields' correlation is 1/e at distance ℓ."""
    cell_m: real("[0.01, 500] m") = 0.5
    """Grid spacing of the fields [m]; at most ℓ/2, so that ℓ is resolved."""

    @model_validator(mode="after")
    def _cell_resolves_the_correlation(self) -> SoilVariation:
        if self.cell_m > 0.5 * self.correlation_length_m:
            raise rule_error("cell_m", self.cell_m, f"must be ≤ correlation_length_m / 2 = "
                                                    f"{0.5 * self.correlation_length_m:g} m")
        return self

    @property
    def active(self) -> bool:
        """Whether any parameter varies."""
        return self.friction_cv > 0.0 or self.resistance_cv > 0.0


def gaussian_field(rng: np.random.Generator, shape: tuple[int, int], cell_m: float,
                   correlation_length_m: float) -> FloatArray:
    """Zero-mean, unit-variance Gaussian field (rows → y, columns → x) with ρ(r) = exp(−(r/ℓ)²) (module docstring).

    Args:
        rng: Source of randomness.
        shape: (n_y, n_x) grid points.
        cell_m: Grid spacing [m].
        correlation_length_m: ℓ [m].
    """
    pad = int(math.ceil(3.0 * correlation_length_m / cell_m))
    n_y, n_x = shape[0] + 2 * pad, shape[1] + 2 * pad
    k_y = 2.0 * math.pi * np.fft.fftfreq(n_y, d=cell_m)[:, None]
    k_x = 2.0 * math.pi * np.fft.rfftfreq(n_x, d=cell_m)[None, :]
    gain = np.exp(-(k_x**2 + k_y**2) * correlation_length_m**2 / 8.0)  # √S up to a constant
    # Ensemble variance of irfft2(rfft2(w)·gain) for unit white w: the mean of gain² over the full spectrum
    # (the rfft half counts twice except its 0 and Nyquist columns).
    weights = np.full(gain.shape[1], 2.0)
    weights[0] = 1.0
    if n_x % 2 == 0:
        weights[-1] = 1.0
    variance = float(np.sum(gain**2 * weights[None, :]) / (n_x * n_y))
    noise = rng.standard_normal((n_y, n_x))
    field = np.fft.irfft2(np.fft.rfft2(noise) * gain, s=(n_y, n_x)) / math.sqrt(variance)
    return field[pad:pad + shape[0], pad:pad + shape[1]]


def lognormal_factor(gaussian: FloatArray, cv: float) -> FloatArray:
    """exp(s g − s²/2) with s² = ln(1 + cv²): mean 1 and coefficient of variation ``cv`` for unit-variance g."""
    s = math.sqrt(math.log1p(cv * cv))
    return np.exp(s * gaussian - 0.5 * s * s)


class SoilField:
    """Friction and motion-resistance factors over the rectangle [−half_x, half_x] × [−half_y, half_y].

    Args:
        variation: The field parameters.
        half_size_m: (half_x, half_y) of the covered rectangle [m] (the terrain's).
        rng: Source of randomness (friction field first, then resistance; each drawn only if its CV > 0).
    """

    def __init__(self, variation: SoilVariation, half_size_m: tuple[float, float], rng: np.random.Generator) -> None:
        self.variation = variation
        self.half_size_m = (float(half_size_m[0]), float(half_size_m[1]))
        cell = variation.cell_m
        shape = (int(math.ceil(2.0 * self.half_size_m[1] / cell)) + 1,
                 int(math.ceil(2.0 * self.half_size_m[0] / cell)) + 1)
        self.friction_factor = self._factor(rng, shape, variation.friction_cv)
        self.resistance_factor = self._factor(rng, shape, variation.resistance_cv)

    def _factor(self, rng: np.random.Generator, shape: tuple[int, int], cv: float) -> FloatArray:
        if cv == 0.0:
            return np.ones(shape)
        v = self.variation
        return lognormal_factor(gaussian_field(rng, shape, v.cell_m, v.correlation_length_m), cv)

    def factors_at(self, x: npt.ArrayLike, y: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(friction factor, resistance factor) at world (x, y) [m], nearest grid point (clamped to the edge)."""
        cell = self.variation.cell_m
        n_y, n_x = self.friction_factor.shape
        col = np.clip(np.rint((np.asarray(x, dtype=float) + self.half_size_m[0]) / cell), 0, n_x - 1).astype(np.intp)
        row = np.clip(np.rint((np.asarray(y, dtype=float) + self.half_size_m[1]) / cell), 0, n_y - 1).astype(np.intp)
        return self.friction_factor[row, col], self.resistance_factor[row, col]
