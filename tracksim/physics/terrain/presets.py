"""Ready-made terrains used by the shipped scenarios: a material transition strip and an uneven sand course."""

from __future__ import annotations

import math

import numpy as np

from tracksim.physics.terrain.features import Pad
from tracksim.physics.terrain.grid import Terrain, _pair, flat
from tracksim.physics.terrain.regions import HalfPlane, uniform, with_material_regions
from tracksim.physics.terrain.roughness import fractal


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
    return with_material_regions(ground, [HalfPlane(material=after, point_xy_m=(x0_m, 0.0))])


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
        ground = Pad(center_xy_m=start_xy_m, radius_m=start_pad_radius_m, blend_m=2.0).apply(ground)
    return uniform(ground, material)
