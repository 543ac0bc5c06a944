"""Morin: tracking of a reference vehicle with unicycle kinematics (Morin & Samson, Handbook §34.4.2; paper eq. 3–4).

The paper prints only the ω part (eq. 3–4); the full law, with the k1 speed term, is the Handbook's (§34.4.2)::

    z1 = x_e,  z2 = y_e,  z3 = tan θ_e
    w1 = −k1 |v_r| (z1 + z2 z3)
    w2 = −k2 v_r z2 − k3 |v_r| z3                 (eq. 3)
    v  = (v_r + w1) / cos θ_e
    ω  = w2 cos² θ_e + ω_r,   ω_r = v_r c(s_r)    (eq. 4)

V = ½(x_e² + y_e²) + tan²θ_e/(2 k2) gives V̇ = −k1|v_r|(x_e + y_e tan θ_e)² − (k3/k2)|v_r| tan²θ_e ≤ 0 for
|θ_e| < π/2.

Choices where the paper is silent:

* **Reference point** (``reference``): ``"closest"`` — the closest path point, found by a forward-windowed
  projection that never moves backwards (x_e ≈ 0, ω_r = v_r c(s*)); ``"vehicle"`` — a reference vehicle
  s_r(t) = s₀ + v_r t, so k1 regulates the along-track gap. Either way s₀ is the projection of the first pose on the
  whole path. Beyond the path's ends the reference continues on the end tangents (straight extension, c = 0).
* With ``"closest"`` the law gets x_e = 0: the reference moves with the vehicle, so there is no along-track gap
  to regulate, and the only non-zero x_e of an orthogonal projection is the artefact outside a polyline corner
  (the closest point sticks to the vertex), which through k1 would stall the vehicle there.
* **Errors** are computed from the measured navigation pose ``observation.pose`` (what the vehicle's controller
  sees), not from an EKF estimate.
* **Limits:** θ_e is clipped to ±``max_heading_error_rad`` (< π/2) in tan and cos so the law stays bounded when the
  vehicle faces away from the path; then v is clipped to ±``max_speed_mps`` and ω to ±``max_yaw_rate_radps``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

from tracksim_controllers.conventions import PAPER_GAUGE_M, path_frame_errors
from tracksim_controllers.params import Within
from tracksim_controllers.types import Command, Observation, PathLike, start_arc_length


@dataclass(frozen=True, slots=True, kw_only=True)
class MorinParams:
    """Gains and limits of the Morin law (paper Table 6; defaults = simulation column).

    Attributes:
        k1: Along-track gain [1/m] (≥ 0).
        k2: Cross-track gain [1/m²] (> 0).
        k3: Heading gain [1/m] (> 0).
        reference_speed_mps: Nominal speed v_r of the reference vehicle [m/s] (> 0, forward driving).
        reference: ``"closest"`` (projection) or ``"vehicle"`` (s_r = ∫v_r dt).
        max_heading_error_rad: |θ_e| clip inside tan/cos [rad], in (0, π/2).
        max_speed_mps: |v| limit [m/s].
        max_yaw_rate_radps: |ω| limit [rad/s].
        projection_window_m: Forward search window of the closest-point projection [m].
    """

    k1: Annotated[float, Within("[0, inf) 1/m")] = 1.0
    k2: Annotated[float, Within("(0, inf) 1/m²")] = 5.0
    k3: Annotated[float, Within("(0, inf) 1/m")] = 4.0
    reference_speed_mps: Annotated[float, Within("(0, inf) m/s")] = 5.0
    reference: Literal["closest", "vehicle"] = "closest"
    max_heading_error_rad: Annotated[float, Within("(0, π/2) rad")] = math.radians(80.0)
    max_speed_mps: Annotated[float, Within("(0, inf] m/s")] = 50.0
    max_yaw_rate_radps: Annotated[float, Within("(0, inf] rad/s")] = 50.0
    projection_window_m: Annotated[float, Within("(0, inf) m")] = 3.0


#: How close [m] to an end of the path a projection counts as that end (:func:`_extended`).
_END_TOLERANCE_M = 1e-9


def reference_pose(path: PathLike, s_m: float) -> tuple[float, float, float, float]:
    """(x [m], y [m], tangent [rad], curvature [1/m]) at arc length ``s_m``, extended straight beyond both ends."""
    length = path.length_m
    if 0.0 <= s_m <= length:
        x, y, yaw = path.pose_at(s_m)
        return x, y, yaw, path.curvature_at(s_m)
    end = min(max(s_m, 0.0), length)
    x, y, yaw = path.pose_at(end)
    beyond = s_m - end
    return x + beyond * math.cos(yaw), y + beyond * math.sin(yaw), yaw, 0.0


def reference_diagnostics(
    s_m: float, reference: tuple[float, float, float, float], errors: tuple[float, float, float]
) -> dict[str, float]:
    """Diagnostics of a reference point: arc length [m], (x, y, tangent, curvature) and the errors to it."""
    x_r, y_r, yaw_r, curvature = reference
    x_e, y_e, theta_e = errors
    return {
        "ref_s_m": s_m, "ref_x_m": x_r, "ref_y_m": y_r, "ref_yaw_rad": yaw_r, "ref_curvature_1pm": curvature,
        "along_track_error_m": x_e, "cross_track_error_m": y_e, "heading_error_rad": theta_e,
    }


def initial_projection(path: PathLike, x_m: float, y_m: float) -> float:
    """Arc length [m] of the vehicle at the start of a run (start of every controller's reference): near the path's
    start even on a closed or self-crossing path (:func:`.types.start_arc_length`); behind it, the extension's s < 0."""
    return _extended(path, x_m, y_m, start_arc_length(path, x_m, y_m))


def closest_arc_length(path: PathLike, x_m: float, y_m: float, s_hint_m: float, window_m: float) -> float:
    """Closest-point arc length [m] searched around ``s_hint_m``; beyond the path's ends, the extension's s."""
    return _extended(path, x_m, y_m, path.project(x_m, y_m, min(max(s_hint_m, 0.0), path.length_m), window_m))


def _extended(path: PathLike, x_m: float, y_m: float, s: float) -> float:
    """``s`` continued along the straight extension of the path where the closest point is one of its ends, by the
    vehicle's along-track distance from that end.

    An end is the closest point only if the vehicle lies beyond it (along ≥ 0 at the end, ≤ 0 at the start: the
    first-order condition of a minimum at the boundary), so ``s + along`` moves onto the extension and never back
    into the path. A projection onto an end sample interval can miss the end by a rounding error, hence the
    tolerance."""
    if _END_TOLERANCE_M < s < path.length_m - _END_TOLERANCE_M:
        return s
    x_r, y_r, yaw_r = path.pose_at(s)
    along, _, _ = path_frame_errors(x_m, y_m, yaw_r, x_r, y_r, yaw_r)
    return s + along


def morin_law(
    along_track_error_m: float,
    cross_track_error_m: float,
    heading_error_rad: float,
    reference_speed_mps: float,
    reference_yaw_rate_radps: float,
    k1: float,
    k2: float,
    k3: float,
    max_heading_error_rad: float,
) -> tuple[float, float]:
    """The Handbook §34.4.2 law: (v [m/s], ω [rad/s]) from the errors in the reference frame (no saturation)."""
    theta_e = min(max(heading_error_rad, -max_heading_error_rad), max_heading_error_rad)
    tan_e = math.tan(theta_e)
    cos_e = math.cos(theta_e)
    w1 = -k1 * abs(reference_speed_mps) * (along_track_error_m + cross_track_error_m * tan_e)
    w2 = -k2 * reference_speed_mps * cross_track_error_m - k3 * abs(reference_speed_mps) * tan_e
    return (reference_speed_mps + w1) / cos_e, w2 * cos_e**2 + reference_yaw_rate_radps


def _clip(value: float, limit: float) -> float:
    return min(max(value, -limit), limit)


class MorinController:
    """Morin path follower (paper §2.2.1); ``compute`` returns the saturated (v, ω)."""

    name = "morin"

    def __init__(self, params: MorinParams | None = None, gauge_m: float = PAPER_GAUGE_M) -> None:
        """
        Args:
            params: Gains and limits; default = Table 6 simulation column.
            gauge_m: Track gauge [m] (unused by the law; kept for a uniform constructor).
        """
        self.params = params if params is not None else MorinParams()
        self.gauge_m = float(gauge_m)
        self.reset()

    def reset(self) -> None:
        """Forget the reference point; the next ``compute`` projects the pose on the whole path."""
        self._s_m: float | None = None
        self._diag: dict[str, float] = {}

    def _reference_arc_length(self, observation: Observation, path: PathLike, dt_s: float) -> float:
        x, y = float(observation.pose[0]), float(observation.pose[1])
        p = self.params
        if self._s_m is None:
            return initial_projection(path, x, y)
        if p.reference == "vehicle":
            return self._s_m + p.reference_speed_mps * dt_s
        # Forward-only: a closed or self-approaching path must not pull the reference back.
        return max(self._s_m, closest_arc_length(path, x, y, self._s_m, p.projection_window_m))

    def compute(self, observation: Observation, path: PathLike, dt_s: float) -> Command:
        """Command for one control step.

        Args:
            observation: Measurements; the errors use ``observation.pose``.
            path: Reference path.
            dt_s: Control period [s].
        """
        p = self.params
        x, y, yaw = map(float, observation.pose)
        self._s_m = self._reference_arc_length(observation, path, dt_s)
        x_r, y_r, yaw_r, curvature = reference_pose(path, self._s_m)
        x_e, y_e, theta_e = path_frame_errors(x, y, yaw, x_r, y_r, yaw_r)
        v_r = p.reference_speed_mps
        omega_r = v_r * curvature
        # The closest point moves with the vehicle: there is no along-track gap to regulate. Its x_e is 0 by
        # construction except where the projection is degenerate (outside a polyline corner, where the closest
        # point sticks to the vertex), and feeding that artefact to the k1 term stalls the vehicle at the corner.
        along_track_for_law = 0.0 if p.reference == "closest" else x_e
        v, omega = morin_law(along_track_for_law, y_e, theta_e, v_r, omega_r, p.k1, p.k2, p.k3,
                             p.max_heading_error_rad)
        v, omega = _clip(v, p.max_speed_mps), _clip(omega, p.max_yaw_rate_radps)
        self._diag = reference_diagnostics(self._s_m, (x_r, y_r, yaw_r, curvature), (x_e, y_e, theta_e)) | {
            "nominal_speed_mps": v_r,
            "nominal_yaw_rate_radps": omega_r,
        }
        return Command(speed_mps=v, yaw_rate_radps=omega)

    def diagnostics(self) -> dict[str, float]:
        """Reference point, errors w.r.t. it, and the reference vehicle's (v_r, ω_r) of the last step."""
        return dict(self._diag)
