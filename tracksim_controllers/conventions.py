"""Sign conventions and the ICR kinematics, written once and used everywhere.

Frames:

* World frame: x, y, yaw counter-clockwise (ENU-style). Body frame: x forward, y left.
* Errors of a pose relative to a reference point (x_r, y_r, θ_r) on the path:
  ``x_e`` along-track, ``y_e`` cross-track (**y_e > 0: vehicle LEFT of the path**), ``θ_e = wrap(θ − θ_r)``.
* Signed curvature c > 0 is a left turn.
* Track-speed split of every controller (paper §2.1): v_L = v − ωL/2, v_R = v + ωL/2.
* Track ICR kinematics (paper eq. 1, eq. 20–22): v_x = (v_R y_L − v_L y_R)/(y_L − y_R),
  v_y = (v_L − v_R) x_c/(y_L − y_R), ω = −(v_L − v_R)/(y_L − y_R). The ideal ICRs are (L/2, −L/2, 0).
* Inverse (Martínez et al. 2005): y_L = (v_x − v_L)/ω, y_R = (v_x − v_R)/ω, x_c = −v_y/ω.

All quantities SI: metres, seconds, radians.
"""

from __future__ import annotations

import math

import numpy as np

#: Track gauge of the paper's THEMIS (centre to centre) [m] (paper §2.1).
PAPER_GAUGE_M = 2.0

#: Below this |y_L − y_R| [m] the ICR model is singular; callers keep the spread above it.
MIN_ICR_SPREAD_M = 0.2


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to (−π, π] [rad]."""
    wrapped = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def wrap_angles(angle_rad: np.ndarray) -> np.ndarray:
    """Vectorised :func:`wrap_angle` for arrays [rad]."""
    # remainder ∈ [0, 2π), so π − remainder ∈ (−π, π]: the half-open end comes out right without a fix-up.
    return np.pi - np.remainder(np.pi - np.asarray(angle_rad, dtype=float), 2.0 * np.pi)


def path_frame_errors(
    x_m: float, y_m: float, yaw_rad: float, x_ref_m: float, y_ref_m: float, yaw_ref_rad: float
) -> tuple[float, float, float]:
    """Errors of a pose in the frame of a reference point.

    Returns:
        (x_e [m] along-track, y_e [m] cross-track, positive when the vehicle is left of the path,
        θ_e [rad] = wrap(yaw − yaw_ref)).
    """
    dx, dy = x_m - x_ref_m, y_m - y_ref_m
    c, s = math.cos(yaw_ref_rad), math.sin(yaw_ref_rad)
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(yaw_rad - yaw_ref_rad)


def unicycle_to_tracks(speed_mps: float, yaw_rate_radps: float, gauge_m: float = PAPER_GAUGE_M) -> tuple[float, float]:
    """Distribute (v [m/s], ω [rad/s]) to (v_L, v_R) [m/s] with the ideal ICRs (paper §2.1)."""
    half = 0.5 * yaw_rate_radps * gauge_m
    return speed_mps - half, speed_mps + half


def tracks_to_unicycle(v_left_mps: float, v_right_mps: float, gauge_m: float = PAPER_GAUGE_M) -> tuple[float, float]:
    """Inverse of :func:`unicycle_to_tracks`: (v_L, v_R) [m/s] to (v [m/s], ω [rad/s])."""
    return 0.5 * (v_left_mps + v_right_mps), (v_right_mps - v_left_mps) / gauge_m


def icr_body_twist(
    v_left_mps: float, v_right_mps: float, y_left_m: float, y_right_m: float, x_c_m: float
) -> tuple[float, float, float]:
    """Body twist (v_x [m/s], v_y [m/s], ω [rad/s]) from track speeds and track ICRs (paper eq. 1)."""
    spread = y_left_m - y_right_m
    v_x = (v_right_mps * y_left_m - v_left_mps * y_right_m) / spread
    v_y = (v_left_mps - v_right_mps) * x_c_m / spread
    omega = -(v_left_mps - v_right_mps) / spread
    return v_x, v_y, omega


def icr_from_twist(
    v_x_mps: float, v_y_mps: float, omega_radps: float, v_left_mps: float, v_right_mps: float,
    min_omega_radps: float = 1e-3,
) -> tuple[float | None, float | None, float | None]:
    """Track ICRs (y_L, y_R, x_c) [m] that explain a body twist for given belt speeds (inverse of eq. 1).

    Returns ``(None, None, None)`` when |ω| < ``min_omega_radps``: the ICRs are undefined on a straight line.
    """
    if abs(omega_radps) < min_omega_radps:
        return None, None, None
    return (v_x_mps - v_left_mps) / omega_radps, (v_x_mps - v_right_mps) / omega_radps, -v_y_mps / omega_radps
