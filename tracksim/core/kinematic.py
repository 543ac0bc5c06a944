"""The ICR kinematic plant of the paper's simulation study (paper §2.1, eq. 1–2; Martínez et al. 2005).

State: pose (x [m], y [m], θ [rad]) in the world frame. Input: belt speeds (v_L, v_R) [m/s], held constant over
each call of :meth:`KinematicPlant.step` (zero-order hold, as a digital controller applies them). Parameters: the
track ICRs (y_L, y_R, x_c) [m] of the terrain condition (paper Table 2) and the gauge L [m].

Integrator: over a hold interval the body twist (v_x, v_y, ω) of eq. 1 is constant, so eq. 2 has the exact
solution of motion on a circular arc (the SE(2) exponential). The plant uses it directly: there is no step-size
error at any control rate, and ``step`` costs the same whatever its duration. The belt speeds are the commanded
ones (no drive lag): the paper's kinematic simulation has none.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import numpy.typing as npt
from pydantic import model_validator

from tracksim.core.config import Table, real, rule_error
from tracksim.core.drive_errors import DriveErrors
from tracksim.core.plant import PlantDiverged, PlantState
from tracksim_controllers.conventions import MIN_ICR_SPREAD_M, PAPER_GAUGE_M, icr_body_twist, wrap_angle

#: The track ICRs (y_L, y_R, x_c) [m] of the paper's simulated terrain conditions (Table 2).
TABLE2_CONDITIONS: dict[str, tuple[float, float, float]] = {
    "ideal": (1.0, -1.0, 0.0),
    "outward": (5.0, -5.0, 0.0),
    "forward": (1.0, -1.0, 0.3),
    "combined": (5.0, -3.0, -0.35),
}


class KinematicPlantConfig(Table):
    """The ICR kinematic model (paper §2.1, eq. 1–2) with fixed track ICRs (Table 2)."""

    kind: Literal["kinematic"] = "kinematic"
    """Plant kind: the ICR kinematic model."""
    y_left_m: real("[-100, 100] m") = 1.0
    """Left track ICR, body y [m] (paper eq. 1); must exceed y_right_m."""
    y_right_m: real("[-100, 100] m") = -1.0
    """Right track ICR, body y [m]."""
    x_c_m: real("[-100, 100] m") = 0.0
    """Longitudinal ICR position, body x [m]."""
    gauge_m: real("(0, 10] m") = 2.0
    """Track gauge the controllers split (v, ω) with [m]."""
    drive_errors: DriveErrors | None = None
    """Drive imperfections ([plant.drive_errors], the MuJoCo drive's model applied to the commands); unset = belt
    speeds exactly the commands. Drawn per run from the run seed."""

    @model_validator(mode="after")
    def _icrs_ordered(self) -> KinematicPlantConfig:
        if self.y_left_m - self.y_right_m < MIN_ICR_SPREAD_M:
            raise rule_error("y_left_m", self.y_left_m,
                             f"must be ≥ y_right_m + {MIN_ICR_SPREAD_M} = {self.y_right_m + MIN_ICR_SPREAD_M} "
                             "(left track ICR left of the right one)")
        return self


def integrate_constant_twist(
    pose: npt.NDArray[np.float64], v_x_mps: float, v_y_mps: float, omega_radps: float, duration_s: float
) -> npt.NDArray[np.float64]:
    """Exact pose after moving with a constant body twist for ``duration_s`` [s] (eq. 2 integrated)."""
    x, y, theta = pose
    dtheta = omega_radps * duration_s
    if abs(dtheta) < 1e-9:
        # Second-order series of sin(dθ)/dθ and (1 − cos dθ)/dθ avoids 0/0 on straights.
        a, b = 1.0 - dtheta * dtheta / 6.0, 0.5 * dtheta
    else:
        a, b = math.sin(dtheta) / dtheta, (1.0 - math.cos(dtheta)) / dtheta
    # Displacement in the initial body frame, then rotated into the world frame.
    dx_body = (a * v_x_mps - b * v_y_mps) * duration_s
    dy_body = (b * v_x_mps + a * v_y_mps) * duration_s
    c, s = math.cos(theta), math.sin(theta)
    return np.array([x + c * dx_body - s * dy_body, y + s * dx_body + c * dy_body, wrap_angle(theta + dtheta)])


class KinematicPlant:
    """Tracked vehicle whose motion follows fixed track ICRs (implements :class:`tracksim.core.plant.Plant`).

    Args:
        y_left_m: Lateral ICR of the left track [m] (ideal: +L/2).
        y_right_m: Lateral ICR of the right track [m] (ideal: −L/2).
        x_c_m: Longitudinal ICR of the vehicle [m] (ideal: 0).
        gauge_m: Track gauge L [m], reported to the closed loop for the track-speed split.
    """

    def __init__(
        self, y_left_m: float = 1.0, y_right_m: float = -1.0, x_c_m: float = 0.0, gauge_m: float = PAPER_GAUGE_M
    ) -> None:
        if y_left_m - y_right_m < MIN_ICR_SPREAD_M:
            raise ValueError(
                f"y_left_m - y_right_m must be >= {MIN_ICR_SPREAD_M} m, got {y_left_m} - {y_right_m}")
        if gauge_m <= 0:
            raise ValueError(f"gauge_m must be > 0, got {gauge_m}")
        self.icrs_m = (float(y_left_m), float(y_right_m), float(x_c_m))
        self._gauge_m = float(gauge_m)
        self._pose = np.zeros(3)
        self._twist = np.zeros(3)
        self._belts = (0.0, 0.0)
        self._time_s = 0.0

    @classmethod
    def from_config(cls, config: KinematicPlantConfig) -> KinematicPlant:
        """The plant of a ``[plant]`` table with ``kind = "kinematic"``."""
        return cls(config.y_left_m, config.y_right_m, config.x_c_m, config.gauge_m)

    @classmethod
    def for_condition(cls, condition: str, gauge_m: float = PAPER_GAUGE_M) -> KinematicPlant:
        """Plant for one of the paper's Table 2 conditions: ``ideal``, ``outward``, ``forward``, ``combined``."""
        if condition not in TABLE2_CONDITIONS:
            raise ValueError(f"unknown condition {condition!r}; choose one of {sorted(TABLE2_CONDITIONS)}")
        return cls(*TABLE2_CONDITIONS[condition], gauge_m=gauge_m)

    @property
    def gauge_m(self) -> float:
        return self._gauge_m

    def reset(self, pose: npt.ArrayLike) -> PlantState:
        self._pose = np.array(pose, dtype=float).reshape(3)
        self._pose[2] = wrap_angle(self._pose[2])
        self._twist = np.zeros(3)
        self._belts = (0.0, 0.0)
        self._time_s = 0.0
        return self.state()

    def step(self, v_left_mps: float, v_right_mps: float, duration_s: float) -> PlantState:
        if not (math.isfinite(v_left_mps) and math.isfinite(v_right_mps)):
            raise PlantDiverged(f"non-finite belt-speed command ({v_left_mps}, {v_right_mps})")
        v_x, v_y, omega = icr_body_twist(v_left_mps, v_right_mps, *self.icrs_m)
        self._pose = integrate_constant_twist(self._pose, v_x, v_y, omega, duration_s)
        self._twist = np.array([v_x, v_y, omega])
        self._belts = (float(v_left_mps), float(v_right_mps))
        self._time_s += duration_s
        return self.state()

    def state(self) -> PlantState:
        half = 0.5 * self._pose[2]
        return PlantState(
            time_s=self._time_s, pose=self._pose.copy(), twist=self._twist.copy(), belt_speeds_mps=self._belts,
            z_m=0.0, quat_wxyz=(math.cos(half), 0.0, 0.0, math.sin(half)),
        )
