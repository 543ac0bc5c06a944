"""Pure pursuit: steer along the circular arc that joins the vehicle to a goal point on the path ahead.

R. C. Coulter, *Implementation of the Pure Pursuit Path Tracking Algorithm*, CMU-RI-TR-92-01, Carnegie Mellon
University, 1992. The goal point lies ``lookahead_m`` of arc length beyond the path point closest to the vehicle.
With (x_g, y_g) the goal point in the vehicle frame (x forward, y left) and l² = x_g² + y_g², the circular arc that
leaves the vehicle along its heading and passes through the goal point has curvature (Coulter's γ = 2x/l², his x
being the lateral offset)::

    γ = 2 y_g / l²,    v = speed_mps,    ω = v γ   (clipped to ±max_yaw_rate_radps)

Beyond the path's end the goal point continues on the end tangent, so the vehicle drives through the end instead of
circling it. The controller sees only the navigation measurements (``observation.pose``), never the true state.

This is a tracksim plug-in controller: a scenario names it with ``class = "pure_pursuit:PurePursuit"`` (this file
importable from the working directory) and its table's other keys are the constructor's keyword arguments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tracksim_controllers.types import Command, Observation, PathLike, start_arc_length


@dataclass(frozen=True, slots=True)
class PurePursuitGains:
    """Gains and limits of pure pursuit.

    Attributes:
        speed_mps: Forward speed v [m/s] (> 0).
        lookahead_m: Arc length from the closest path point to the goal point [m] (> 0).
        max_yaw_rate_radps: |ω| limit [rad/s] (> 0).
        projection_window_m: Forward search window of the closest-point projection [m] (> 0).
    """

    speed_mps: float
    lookahead_m: float
    max_yaw_rate_radps: float
    projection_window_m: float

    def __post_init__(self) -> None:
        for name in ("speed_mps", "lookahead_m", "max_yaw_rate_radps", "projection_window_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r} must be a finite number > 0")


class PurePursuit:
    """Pure pursuit (Coulter 1992) of a goal point ``lookahead_m`` ahead along the path, at constant speed."""

    name = "pure-pursuit"

    def __init__(self, speed_mps: float = 1.0, lookahead_m: float = 2.0, max_yaw_rate_radps: float = 1.5,
                 projection_window_m: float = 3.0) -> None:
        self.gains = PurePursuitGains(speed_mps, lookahead_m, max_yaw_rate_radps, projection_window_m)
        self.reset()

    def reset(self) -> None:
        """Forget the arc length of the closest point (the next step projects the pose anew)."""
        self._s_m: float | None = None
        self._curvature_per_m = 0.0

    def compute(self, observation: Observation, path: PathLike, dt_s: float) -> Command:
        """(v [m/s], ω [rad/s]) towards the goal point, from the measured pose."""
        g = self.gains
        x, y, yaw = (float(value) for value in observation.pose)
        if self._s_m is None:
            self._s_m = start_arc_length(path, x, y, g.projection_window_m)
        # The closest point never moves backwards: on a self-crossing path it stays on the leg being driven.
        self._s_m = max(self._s_m, path.project(x, y, self._s_m, g.projection_window_m))
        goal_s_m = self._s_m + g.lookahead_m
        gx, gy, end_yaw = path.pose_at(min(goal_s_m, path.length_m))
        beyond_m = goal_s_m - path.length_m
        if beyond_m > 0.0:  # continue on the end tangent
            gx, gy = gx + beyond_m * math.cos(end_yaw), gy + beyond_m * math.sin(end_yaw)
        dx, dy = gx - x, gy - y
        lateral_m = -math.sin(yaw) * dx + math.cos(yaw) * dy  # y_g: goal point in the vehicle frame, left > 0
        self._curvature_per_m = 2.0 * lateral_m / max(dx * dx + dy * dy, 1e-12)
        yaw_rate = min(max(g.speed_mps * self._curvature_per_m, -g.max_yaw_rate_radps), g.max_yaw_rate_radps)
        return Command(g.speed_mps, yaw_rate)

    def diagnostics(self) -> dict[str, float]:
        """Arc length of the closest point [m] and the commanded curvature γ [1/m] (before the ω clip)."""
        return {"ref_s_m": math.nan if self._s_m is None else self._s_m, "curvature_per_m": self._curvature_per_m}
