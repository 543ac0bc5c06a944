"""Shape features added to a terrain's heights: ramp, step, bump, ditch and level pad (the material map is kept).

Each feature is a closed-form height profile along a direction or around a centre, sampled at the grid vertices;
the smooth ones use a C1 raised cosine so that the contact surface has no kink at their edges.
"""

from __future__ import annotations

import math

import numpy as np

from tracksim.physics.terrain.grid import Terrain, _along, _raised_cosine, _vertex_xy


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
