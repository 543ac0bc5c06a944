"""Shape features added to a terrain's heights: ramp, step, bump, ditch and level pad (the material map is kept).

Each feature is a closed-form height profile along a direction or around a centre, sampled at the grid vertices;
the smooth ones use a C1 raised cosine so that the contact surface has no kink at their edges.

Each feature is one table, a scenario's ``[[terrain.features]]`` entry, holding its keys and :meth:`apply`, which
returns the terrain with the feature added: ``Slope(angle_rad=0.1, start_x_m=2.0).apply(terrain)``. **Adding a
terrain feature is adding one** :class:`TerrainFeature` **subclass here**: the scenario schema's union
(:data:`Feature`) collects every subclass, in the order they are defined.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import model_validator

from tracksim.core.config import XY, Angle, Coordinate, Table, real, rule_error, tagged
from tracksim.physics.terrain.grid import Height, Length, Terrain, _along, _raised_cosine, _vertex_xy


class TerrainFeature(Table):
    """A ``[[terrain.features]]`` kind: a subclass declares its ``kind`` literal, its keys and :meth:`apply`."""

    def apply(self, terrain: Terrain) -> Terrain:
        """``terrain`` with this feature added (a new terrain; the material map is kept)."""
        raise NotImplementedError(f"terrain feature {self.kind!r} adds nothing")  # type: ignore[attr-defined]


class Slope(TerrainFeature):
    """A ramp rising at angle_rad along direction_rad from start_x_m (to a plateau at end_x_m).

    With s = x·cos(direction_rad) + y·sin(direction_rad) [m], the added height is 0 for s ≤ start_x_m,
    tan(angle_rad)·(s − start_x_m) on the ramp and constant (a plateau) after s = end_x_m.
    """

    kind: Literal["slope"] = "slope"
    """Feature kind: a ramp."""
    angle_rad: real("(-π/2, π/2) rad")
    """Ramp angle [rad]; negative descends."""
    start_x_m: Coordinate
    """Start of the ramp along the direction [m]."""
    end_x_m: Coordinate | None = None
    """End of the ramp along the direction [m] (> start_x_m); unset = a ramp to the edge."""
    direction_rad: Angle = 0.0
    """Uphill direction from the world x axis [rad]."""

    @model_validator(mode="after")
    def _ends_after_start(self) -> Slope:
        if self.end_x_m is not None and not self.end_x_m > self.start_x_m:
            raise rule_error("end_x_m", self.end_x_m, f"must be > start_x_m = {self.start_x_m}")
        return self

    def apply(self, terrain: Terrain) -> Terrain:
        s = _along(*_vertex_xy(terrain), self.direction_rad)
        run = np.clip(s - self.start_x_m, 0.0, None if self.end_x_m is None else self.end_x_m - self.start_x_m)
        return terrain.with_heights(terrain.heights_m + math.tan(self.angle_rad) * run)


class Step(TerrainFeature):
    """A step of height_m where the coordinate along direction_rad reaches x_m.

    A heightfield cannot hold a vertical face: with transition_m = 0 the step rises across the one grid cell
    containing x_m (slope height/cell), otherwise as a raised cosine over [x_m − transition_m/2, x_m +
    transition_m/2].
    """

    kind: Literal["step"] = "step"
    """Feature kind: a step."""
    height_m: Height
    """Step height [m]; negative steps down."""
    x_m: Coordinate
    """Step position along the direction [m]."""
    direction_rad: Angle = 0.0
    """Direction in which the step is climbed, from the world x axis [rad]."""
    transition_m: real("[0, 1e3] m") = 0.0
    """Width of a raised-cosine transition [m]; 0 = across one grid cell."""

    def apply(self, terrain: Terrain) -> Terrain:
        s = _along(*_vertex_xy(terrain), self.direction_rad)
        if self.transition_m == 0.0:
            profile = (s >= self.x_m).astype(np.float64)
        else:
            profile = 1.0 - _raised_cosine((s - (self.x_m - 0.5 * self.transition_m)) / self.transition_m)
        return terrain.with_heights(terrain.heights_m + self.height_m * profile)


class Bump(TerrainFeature):
    """A smooth round bump (raised cosine, zero slope at the rim): height_m·(1 + cos(π r/radius_m))/2 for
    r < radius_m."""

    kind: Literal["bump"] = "bump"
    """Feature kind: a bump."""
    height_m: Height
    """Bump height [m]; negative makes a dip."""
    center_xy_m: XY
    """Bump centre (x, y) [m]."""
    radius_m: Length
    """Footprint radius [m]."""

    def apply(self, terrain: Terrain) -> Terrain:
        cx, cy = self.center_xy_m
        x, y = _vertex_xy(terrain)
        return terrain.with_heights(
            terrain.heights_m + self.height_m * _raised_cosine(np.hypot(x - cx, y - cy) / self.radius_m))


class Trench(TerrainFeature):
    """A straight ditch with a raised-cosine cross-section, crossed when driving along direction_rad: the added
    height is −depth_m·(1 + cos(2π (s − x_m)/width_m))/2 for |s − x_m| < width_m/2."""

    kind: Literal["trench"] = "trench"
    """Feature kind: a ditch."""
    depth_m: real("[0, 100] m")
    """Depth at the centre line [m]."""
    x_m: Coordinate
    """Centre line position along the direction [m]."""
    width_m: Length
    """Full width at the top [m]."""
    direction_rad: Angle = 0.0
    """Crossing direction from the world x axis [rad]."""

    def apply(self, terrain: Terrain) -> Terrain:
        s = _along(*_vertex_xy(terrain), self.direction_rad)
        return terrain.with_heights(
            terrain.heights_m - self.depth_m * _raised_cosine(np.abs(s - self.x_m) / (0.5 * self.width_m)))


class Pad(TerrainFeature):
    """A level disc (e.g. the start area), blending back to the terrain over a ring of width blend_m.

    Heights inside radius_m become height_m; between radius_m and radius_m + blend_m they move from height_m to the
    original heights along a raised cosine. Unlike the other features this replaces heights.
    """

    kind: Literal["pad"] = "pad"
    """Feature kind: a level pad."""
    center_xy_m: XY
    """Pad centre (x, y) [m]."""
    radius_m: Length
    """Radius of the level disc [m]."""
    blend_m: real("[0, 1e3] m") = 1.0
    """Width of the ring over which the pad blends into the terrain [m]."""
    height_m: Height | None = None
    """Pad height [m]; unset = the terrain height at the centre."""

    def apply(self, terrain: Terrain) -> Terrain:
        cx, cy = self.center_xy_m
        level = float(terrain.height_at(cx, cy)) if self.height_m is None else self.height_m
        x, y = _vertex_xy(terrain)
        r = np.hypot(x - cx, y - cy)
        weight = ((r <= self.radius_m).astype(np.float64) if self.blend_m == 0.0
                  else _raised_cosine((r - self.radius_m) / self.blend_m))
        return terrain.with_heights(weight * level + (1.0 - weight) * terrain.heights_m)


#: A ``[[terrain.features]]`` entry: one of the features above, chosen by its ``kind`` key.
Feature = tagged(*TerrainFeature.__subclasses__(), selector="kind")
