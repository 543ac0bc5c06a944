"""Track drive model: commanded belt speeds (v_L, v_R) to actual belt speeds.

Per side, the commanded speed u is clipped to ±``max_speed_mps``; the belt speed v follows it with a first-order
lag of time constant τ whose rate is limited to ±``max_accel_mps2``:

    dv/dt = clip((clip(u, −v_max, v_max) − v)/τ, −a_max, a_max)

For a command held over a step the update is exact (closed form), so the result does not depend on how the
interval is split: while |u − v| > a_max τ the belt ramps at a_max, then the error decays as exp(−t/τ).
The actual belt speeds are what the plant reports as the "measured track speeds" (encoders) for the EKFs.

State: belt speeds (v_L, v_R) [m/s]. Input: commanded (v_L, v_R) [m/s]. Parameters: :class:`DriveParams`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DriveParams:
    """Limits and lag of one track drive (both sides alike).

    Attributes:
        max_speed_mps: Belt speed limit [m/s].
        max_accel_mps2: Belt acceleration limit [m/s²].
        time_constant_s: First-order lag time constant τ [s].
    """

    max_speed_mps: float = 5.56
    max_accel_mps2: float = 2.0
    time_constant_s: float = 0.15

    def __post_init__(self) -> None:
        for name in ("max_speed_mps", "max_accel_mps2", "time_constant_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"DriveParams.{name} must be a finite number > 0, got {value!r}")


def lag_rate_limited_step(v: float, target: float, dt: float, time_constant_s: float, max_accel: float) -> float:
    """Exact belt speed after ``dt`` [s] under a held ``target`` [m/s] (rate-limited first-order lag)."""
    error = target - v
    ramp_band = max_accel * time_constant_s
    if abs(error) > ramp_band:
        ramp_time = (abs(error) - ramp_band) / max_accel
        direction = math.copysign(1.0, error)
        if dt <= ramp_time:
            return v + direction * max_accel * dt
        error = direction * ramp_band
        dt -= ramp_time
    return target - error * math.exp(-dt / time_constant_s)


class TrackDrive:
    """Both track drives of a vehicle (see module docstring)."""

    def __init__(self, params: DriveParams | None = None) -> None:
        self.params = params if params is not None else DriveParams()
        self._speeds = np.zeros(2)

    def reset(self, v_left_mps: float = 0.0, v_right_mps: float = 0.0) -> None:
        """Set the belt speeds [m/s] (clipped to the speed limit)."""
        limit = self.params.max_speed_mps
        self._speeds[:] = np.clip([v_left_mps, v_right_mps], -limit, limit)

    @property
    def speeds_mps(self) -> tuple[float, float]:
        """Actual belt speeds (v_L, v_R) [m/s]."""
        return float(self._speeds[0]), float(self._speeds[1])

    def update(self, cmd_left_mps: float, cmd_right_mps: float, dt_s: float) -> tuple[float, float]:
        """Advance by ``dt_s`` [s] under held commands [m/s]; return the new belt speeds [m/s]."""
        p = self.params
        if not (dt_s >= 0.0):
            raise ValueError(f"dt_s must be >= 0, got {dt_s!r}")
        for i, cmd in enumerate((cmd_left_mps, cmd_right_mps)):
            if not math.isfinite(cmd):
                raise ValueError(f"track speed command must be finite, got {cmd!r}")
            target = min(max(cmd, -p.max_speed_mps), p.max_speed_mps)
            self._speeds[i] = lag_rate_limited_step(float(self._speeds[i]), target, dt_s, p.time_constant_s,
                                                    p.max_accel_mps2)
        return self.speeds_mps
