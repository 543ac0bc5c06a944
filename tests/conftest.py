"""Shared test helpers: exact stub paths for controller unit tests, a sampled path and a mesh terrain for the plots
and the recording, synthetic trajectories with every standard column; and the rule that a test stepping MuJoCo for
a simulated second or more carries ``@pytest.mark.slow`` (so ``pytest -m 'not slow'`` is a quick loop;
``make test`` runs everything).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

#: Simulated MuJoCo time [s] from which a test counts as MuJoCo-heavy and must be marked slow.
MUJOCO_HEAVY_S = 1.0


# ---------------------------------------------------------------------------------------------------------------
# Exact paths (the PathLike protocol of tracksim_controllers: length_m, pose_at, curvature_at, project)


class StraightX:
    """y = 0, heading 0, from x = 0 to ``length_m`` (exact PathLike for unit tests)."""

    def __init__(self, length_m: float = 100.0) -> None:
        self._length = length_m

    @property
    def length_m(self) -> float:
        return self._length

    def pose_at(self, s_m: float) -> tuple[float, float, float]:
        return min(max(s_m, 0.0), self._length), 0.0, 0.0

    def curvature_at(self, s_m: float) -> float:
        return 0.0

    def project(self, x_m: float, y_m: float, s_hint_m: float, window_m: float) -> float:
        return min(max(x_m, max(0.0, s_hint_m - window_m / 4)), min(self._length, s_hint_m + window_m))


class LeftCircle:
    """Counter-clockwise circle of ``radius_m`` centred at (0, R), starting at the origin heading +x (exact
    geometry; the yaw is wrapped to (−π, π])."""

    def __init__(self, radius_m: float = 10.0) -> None:
        self.radius_m = radius_m

    @property
    def length_m(self) -> float:
        return 2 * math.pi * self.radius_m

    def pose_at(self, s_m: float) -> tuple[float, float, float]:
        from tracksim_controllers.conventions import wrap_angle

        phi = min(max(s_m, 0.0), self.length_m) / self.radius_m
        r = self.radius_m
        return r * math.sin(phi), r - r * math.cos(phi), wrap_angle(phi)

    def curvature_at(self, s_m: float) -> float:
        return 1.0 / self.radius_m

    def project(self, x_m: float, y_m: float, s_hint_m: float, window_m: float) -> float:
        phi = math.atan2(x_m, self.radius_m - y_m) % (2 * math.pi)
        s = phi * self.radius_m
        lo, hi = s_hint_m - window_m / 4, s_hint_m + window_m
        while s < lo:
            s += self.length_m
        while s > hi and s - self.length_m >= lo:
            s -= self.length_m
        return min(max(s, 0.0), self.length_m)


# ---------------------------------------------------------------------------------------------------------------
# What the plots and the recording draw: a sampled path, a mesh terrain, runs


class SampledPath:
    """The part of a course the plots and the recording read: ``length_m`` and ``points_xy`` (y = f(x), x from 0 to
    ``length_m``, ``n`` samples)."""

    def __init__(self, length_m: float = 10.0, y_of_x: Callable[[np.ndarray], np.ndarray] | None = None,
                 n: int = 51) -> None:
        x = np.linspace(0.0, length_m, n)
        self.length_m = length_m
        self.points_xy = np.column_stack([x, np.zeros(n) if y_of_x is None else y_of_x(x)])


def mesh_terrain(xs: np.ndarray, ys: np.ndarray, z_of_xy: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 split_x_m: float, colors: tuple[tuple[int, int, int], tuple[int, int, int]],
                 triangles: bool = True) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """A terrain as (vertices (N, 3) [m], triangles (M, 3) or None, vertex colours (N, 3) uint8): heights z(x, y) on
    the grid ``xs`` × ``ys``, two triangles per cell, ``colors[1]`` where x > ``split_x_m`` and ``colors[0]``
    elsewhere (two materials)."""
    grid_x, grid_y = np.meshgrid(xs, ys)
    vertices = np.column_stack([grid_x.ravel(), grid_y.ravel(), z_of_xy(grid_x, grid_y).ravel()])
    rgb = np.where(grid_x.ravel()[:, None] > split_x_m, colors[1], colors[0]).astype(np.uint8)
    if not triangles:
        return vertices, None, rgb
    idx = np.arange(len(vertices)).reshape(len(ys), len(xs))
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    faces = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return vertices.astype(np.float32), faces.astype(np.uint32), rgb


def synthetic_trajectory(n: int, fill: Callable[[int], np.ndarray] | None = None, **columns: Any) -> Any:
    """A :class:`tracksim.core.trajectory.Trajectory` of ``n`` rows with every standard column (``fill(n)``, zeros
    by default) and the given columns on top."""
    from tracksim.core.trajectory import STANDARD_COLUMNS, Trajectory

    cols = {c: (np.zeros(n) if fill is None else fill(n)) for c in STANDARD_COLUMNS}
    cols.update({k: np.asarray(v, dtype=float) for k, v in columns.items()})
    return Trajectory(cols)


# ---------------------------------------------------------------------------------------------------------------
# MuJoCo-heavy tests are marked slow


@pytest.fixture(autouse=True)
def _mujoco_heavy_tests_are_marked_slow(request: pytest.FixtureRequest,
                                        monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Count the simulated time of every ``MujocoPlant.step`` in the test; from :data:`MUJOCO_HEAVY_S` on, a test
    without the ``slow`` marker fails (simulated, not wall-clock, time: the same on any machine)."""
    from tracksim.physics.mujoco_plant import MujocoPlant

    simulated_s = [0.0]
    step = MujocoPlant.step

    def counted(self: Any, v_left_mps: float, v_right_mps: float, duration_s: float) -> Any:
        simulated_s[0] += duration_s
        return step(self, v_left_mps, v_right_mps, duration_s)

    monkeypatch.setattr(MujocoPlant, "step", counted)
    yield
    if simulated_s[0] >= MUJOCO_HEAVY_S and request.node.get_closest_marker("slow") is None:
        pytest.fail(f"{request.node.nodeid} steps MuJoCo for {simulated_s[0]:.1f} s of simulated time: mark it "
                    f"@pytest.mark.slow (tests/conftest.py: MUJOCO_HEAVY_S = {MUJOCO_HEAVY_S:g} s)", pytrace=False)
