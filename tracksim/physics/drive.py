"""Track drive model: commanded belt speeds (v_L, v_R) to actual belt speeds.

Per side, the commanded speed u is clipped to ±``max_speed_mps``; the belt speed v follows it with a first-order
lag of time constant τ whose rate is limited to ±``max_accel_mps2``:

    dv/dt = clip((clip(u, −v_max, v_max) − v)/τ, −a_max, a_max)

For a command held over a step the update is exact (closed form), so the result does not depend on how the
interval is split: while |u − v| > a_max τ the belt ramps at a_max, then the error decays as exp(−t/τ).
The actual belt speeds are what the plant reports as the "measured track speeds" (encoders) for the EKFs.

**Drive-force limit** (a torque-limited motor; ``max_force_n`` F_max per track, ``belt_mass_kg`` m_b the belt's and
drivetrain's inertia reflected to the belt): the speed law above is what the drive's speed loop asks for; the
motor delivers it only while the force that takes, F_m = F(v_lag) + m_b (v_lag − v)/Δt, is within ±F_max, where
F(v) is the traction the ground and obstacles take from the belt at belt speed v (the plant measures it from the
contact forces, with its slope b = ∂F/∂v, by evaluating MuJoCo's constraint forces at v and at v + δ). Beyond it
the motor saturates and the belt obeys its own dynamics, m_b dv/dt = ±F_max − F(v), integrated linearly implicitly,
v⁺ = v + Δt (±F_max − F(v))/(m_b + Δt b): the traction of a sticking contact rises steeply with belt speed (b of
order 10⁵–10⁶ N s/m), which an explicit step would turn into an oscillation. So a belt that meets more resistance
than its motor can give slows down and stalls instead of pushing with any force it needs (a kinematic belt would).
The speed loop does not wind up: the lag continues from the actual speed. Below the limit the update is exactly
the speed law (the limit changes nothing).

State: belt speeds (v_L, v_R) [m/s]. Input: commanded (v_L, v_R) [m/s]. Parameters: :class:`DriveParams`.

Drive imperfections (``tracksim.core.drive_errors``: belt-speed gain errors and a dead band, a scenario's
``[plant.drive_errors]``) act on the command before the lag.

Randomness only from the generator handed in (one per run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np

from tracksim.core.drive_errors import DriveErrors, DriveImperfections
from tracksim_controllers.params import Within, check_parameters


@dataclass(frozen=True)
class DriveParams:
    """Limits and lag of one track drive (both sides alike); part of the vehicle's parameters.

    Attributes:
        max_speed_mps: Belt speed limit [m/s].
        max_accel_mps2: Belt acceleration limit [m/s²].
        time_constant_s: First-order lag time constant τ [s].
        max_force_n: Largest tractive force the motor can put through one belt, F_max [N] (inf: no limit).
        belt_mass_kg: Inertia of one belt and its drivetrain reflected to the belt, m_b [kg].
    """

    max_speed_mps: Annotated[float, Within("(0, inf) m/s")] = 5.56
    max_accel_mps2: Annotated[float, Within("(0, inf) m/s²")] = 2.0
    time_constant_s: Annotated[float, Within("(0, inf) s")] = 0.15
    max_force_n: Annotated[float, Within("(0, inf] N")] = math.inf
    belt_mass_kg: Annotated[float, Within("(0, inf) kg")] = 150.0

    def __post_init__(self) -> None:
        # built in code and from vehicle parameter files, not from a scenario table: check the declared ranges
        check_parameters(self)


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
    """Both track drives of a vehicle (see module docstring).

    Args:
        params: Limits and lag.
        errors: Drive imperfections (None: none).
        rng: Generator of the gain errors (required if ``errors.gain_error_sigma`` > 0).
    """

    def __init__(self, params: DriveParams | None = None, errors: DriveErrors | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.params = params if params is not None else DriveParams()
        self._imperfections = DriveImperfections(errors, rng) if errors is not None and errors.active else None
        self.errors = self._imperfections.errors if self._imperfections is not None else None
        self._speeds = [0.0, 0.0]        # a list: two floats read and written every layer period
        #: Whether the last update saturated the motor on either track (the drive-force limit acted).
        self.force_limited = False

    def reset(self, v_left_mps: float = 0.0, v_right_mps: float = 0.0) -> None:
        """Set the belt speeds [m/s] (clipped to the speed limit) and draw new gain errors."""
        limit = self.params.max_speed_mps
        self._speeds = [min(max(float(v), -limit), limit) for v in (v_left_mps, v_right_mps)]
        self.force_limited = False
        if self._imperfections is not None:
            self._imperfections.reset()

    @property
    def gain_error(self) -> tuple[float, float]:
        """Current multiplicative belt-speed errors (g_L, g_R) [-]."""
        return self._imperfections.gain_error if self._imperfections is not None else (0.0, 0.0)

    @property
    def speeds_mps(self) -> tuple[float, float]:
        """Actual belt speeds (v_L, v_R) [m/s]."""
        return self._speeds[0], self._speeds[1]

    def update(self, cmd_left_mps: float, cmd_right_mps: float, dt_s: float,
               traction_n: tuple[float, float] | None = None,
               traction_slope_nspm: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float]:
        """Advance by ``dt_s`` [s] under held commands [m/s]; return the new belt speeds [m/s].

        ``traction_n``: the force (F_L, F_R) [N] each belt delivers to the ground and obstacles at its present
        speed (positive: driving the vehicle forward), for the drive-force limit; None: the limit is not checked
        (the caller knows it cannot act). ``traction_slope_nspm``: ∂F/∂v of each belt [N s/m] (module docstring)."""
        p = self.params
        if not (dt_s >= 0.0):
            raise ValueError(f"dt_s must be >= 0, got {dt_s!r}")
        imperfections = self._imperfections
        limited = False
        if imperfections is not None:
            imperfections.advance(dt_s)
        speeds = self._speeds
        for i, cmd in enumerate((cmd_left_mps, cmd_right_mps)):
            if not math.isfinite(cmd):
                raise ValueError(f"track speed command must be finite, got {cmd!r}")
            if imperfections is not None:
                cmd = imperfections.apply(i, cmd)
            target = min(max(cmd, -p.max_speed_mps), p.max_speed_mps)
            before = speeds[i]
            after = lag_rate_limited_step(before, target, dt_s, p.time_constant_s, p.max_accel_mps2)
            if traction_n is not None and dt_s > 0.0:
                slope = max(traction_slope_nspm[i], 0.0)
                motor_n = traction_n[i] + slope * (after - before) + p.belt_mass_kg * (after - before) / dt_s
                if abs(motor_n) > p.max_force_n:
                    after = before + dt_s * (math.copysign(p.max_force_n, motor_n) - traction_n[i]) / (
                        p.belt_mass_kg + dt_s * slope)
                    limited = True
            speeds[i] = after
        self.force_limited = limited
        return speeds[0], speeds[1]
