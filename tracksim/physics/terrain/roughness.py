"""Random ground: spectral fractal heights and ISO 8608 roughness (pure numpy; randomness only from a passed
``numpy.random.Generator``).

:func:`fractal` is fractional Brownian motion with a dominant wavelength (the paper's "uneven terrain consisting of
mostly sand", Tisland et al. 2022, §3.2, Fig. 4); :func:`iso8608_heights` adds vehicle-scale roughness with the
displacement spectrum of ISO 8608:2016 (road-roughness classes A–H); :class:`Roughness` is a scenario's
``[terrain.roughness]`` table, which adds it.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from tracksim.core.config import Table, real
from tracksim.physics.terrain.grid import _MATERIAL_DTYPE, FloatArray, Terrain, _counts, _pair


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
    and there are no longer hills. β ≈ 2.2 is rough, 2.6–3.0 rolling hills (values of the
    procedural-terrain practice this follows, not measured ground). The field is periodic over the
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


class Roughness(Table):
    """Vehicle-scale roughness of ISO 8608 class A–H added to the base surface
    (``tracksim.physics.terrain.with_iso8608_roughness``), before the features: a levelled start pad stays level.

    ISO 8608 classifies road profiles by G_d(n0), the displacement PSD at n0 = 0.1 cycles/m (class A 16·10⁻⁶ m³,
    ×4 per class). Off-road ground sits in its upper classes: D–E for a levelled sand test area, F–G for driven-over,
    uneven sand, H for rough tracks (reasoning; ISO 8608 itself covers roads).
    """

    iso8608_class: Literal["A", "B", "C", "D", "E", "F", "G", "H"]
    """ISO 8608 roughness class."""
    longest_wavelength_m: real("(0, 1e3] m") = 5.0
    """Longest wavelength kept [m]: longer ones are the course's shape (the fBm base), not vehicle-scale roughness."""

    def apply(self, terrain: Terrain, rng: np.random.Generator) -> Terrain:
        """``terrain`` with this roughness added, drawn from ``rng``."""
        return with_iso8608_roughness(terrain, rng, self.iso8608_class,
                                      longest_wavelength_m=self.longest_wavelength_m)
