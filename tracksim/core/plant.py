"""The plant interface shared by the kinematic and the MuJoCo vehicle.

The closed loop (:mod:`tracksim.core.sim`) only talks to this interface, so it does not know which plant it runs.
Inputs are belt-speed commands (v_L, v_R) [m/s]; outputs are the true state, kept apart from what the
controllers see (they get :mod:`tracksim.core.sensors` measurements only).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt


class PlantDiverged(RuntimeError):
    """The plant reached a non-physical state (NaN, rolled over, off the terrain); the message says which."""


@dataclass(frozen=True, slots=True)
class PlantState:
    """True state of the vehicle (ground truth, for logging and metrics only).

    Attributes:
        time_s: Simulation time [s].
        pose: (x [m], y [m], yaw [rad]) of the body frame origin in the world, projected on the ground plane.
        twist: Body-frame (v_x [m/s], v_y [m/s], ω_z [rad/s]).
        belt_speeds_mps: Actual belt speeds (v_L, v_R) [m/s] after the drive model.
        z_m: Height of the body origin [m] (0 for the kinematic plant).
        quat_wxyz: Body orientation quaternion (w, x, y, z) (yaw-only for the kinematic plant).
    """

    time_s: float
    pose: npt.NDArray[np.float64]
    twist: npt.NDArray[np.float64]
    belt_speeds_mps: tuple[float, float]
    z_m: float = 0.0
    quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


class Plant(Protocol):
    """A tracked vehicle driven by belt-speed commands."""

    @property
    def gauge_m(self) -> float:
        """Track gauge, centre to centre [m]."""
        ...

    def reset(self, pose: npt.NDArray[np.float64]) -> PlantState:
        """Place the vehicle at (x [m], y [m], yaw [rad]) at rest, time 0; return the state."""
        ...

    def step(self, v_left_mps: float, v_right_mps: float, duration_s: float) -> PlantState:
        """Hold the belt-speed command for ``duration_s`` [s] (one control period); return the new state.

        Raises:
            PlantDiverged: if the state became non-physical.
        """
        ...

    def state(self) -> PlantState:
        """Current true state."""
        ...
