"""HBZ: Lyapunov path following with the ICR kinematic model (Huskić, Buck, Zell 2017; paper eq. 8–16).

Per control step, with ICR estimates (ŷ_L, ŷ_R, x̂_c) from the 6-state ICR EKF (:mod:`.icr_ekf`) and the
measured yaw rate ω_m (after the authors' code: gerona, ``robotcontroller_kinematic_HBZ.cpp``)::

    x_e, y_e, θ_e = errors w.r.t. the virtual vehicle at arc length s
    ψ   = −θ_a tanh(y_e)                                       (eq. 14, forward driving: sgn(v) dropped)
    ψ̇   = (ψ − ψ_prev)/Δt,  d = wrap(θ_e − ψ)
    V   = ½(x_e² + y_e² + |sin d|/σ)                            (speed-law deviation measure)
    v   = eq. 15 (ω_m ≥ 0) or eq. 16 (ω_m < 0)
    ṡ   = max(0, v cos θ_e + x̂_c ω_m sin θ_e + k1 x_e)          (eq. 12)
    θ̇_e = ψ̇ + sign(sin d)/cos d · (−σ y_e v sin θ_e + σ y_e x̂_c ω_m cos θ_e − k2 d²)   (eq. 13)
    ω   = θ̇_e + ṡ c(s);   s ← s + ṡ Δt

Guards and choices:

* eq. 13's |sin d|/(sin d cos d) is written sign(sin d)/cos d and set to 0 when |sin d| < 1e-9 (no NaN at d = 0,
  e.g. starting exactly on the path); d is clipped to ±``max_heading_error_rad`` (< π/2) inside that term, so a
  vehicle facing away from the path still turns the right way instead of hitting cos d = 0.
* ω on the right-hand side of eq. 12, 13, 15, 16 is the **measured** yaw rate ``observation.yaw_rate_radps``.
* s is the integrated virtual vehicle of eq. 12 (not the closest point), s₀ = projection of the first pose,
  clamped ≥ 0; beyond the path's end the reference continues on the end tangent.
* ψ_prev starts at ψ(y_e0), so the first ψ̇ is 0.
* ω is distributed to the tracks with the ideal L/2 (paper §2.1), not with the ICR estimates: HBZ uses the ICRs only
  through x̂_c and the speed law. v is clipped to [0, ``max_speed_mps``] and ω to ±``max_yaw_rate_radps``.
* Errors use the measured pose ``observation.pose``.
* EKF: predicts every step with the previous interval's belt speeds (``ekf_input = "commanded"``: the ideal split of
  this controller's last command; ``"measured"``: ``observation.track_speeds_mps``), updates only when
  ``observation.pose_is_new``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated

from tracksim_controllers.conventions import PAPER_GAUGE_M, path_frame_errors, unicycle_to_tracks, wrap_angle
from tracksim_controllers.icr_ekf import IcrEkf, IcrEkfParams, guarded_spread
from tracksim_controllers.morin import initial_projection, reference_diagnostics, reference_pose
from tracksim_controllers.params import Within
from tracksim_controllers.types import Command, EkfInput, Observation, PathLike


@dataclass(frozen=True, slots=True, kw_only=True)
class HbzParams:
    """Gains, limits and EKF tuning of HBZ (paper Tables 7, 8; defaults = simulation column).

    Attributes:
        k1: Along-track gain of the virtual vehicle (eq. 12) [1/s] (≥ 0).
        k2: Heading gain (eq. 13) [1/s] (> 0).
        sigma: Weight σ of the heading term (eq. 13, V) [-] (> 0).
        theta_a_rad: Approach angle θ_a of eq. 14 [rad], in (0, π/2).
        max_track_speed_mps: V_m, maximum track speed of the speed law (eq. 15–16) [m/s].
        epsilon: Deviation threshold ε of the speed law [-] (> 0).
        alpha_left: Track-speed factor α_l (eq. 16) [-] (> 0).
        alpha_right: Track-speed factor α_r (eq. 15) [-] (> 0).
        max_heading_error_rad: |d| clip inside eq. 13's 1/cos d [rad], in (0, π/2).
        max_speed_mps: Upper limit of v [m/s].
        max_yaw_rate_radps: |ω| limit [rad/s].
        ekf_input: ``"commanded"`` or ``"measured"`` belt speeds for the EKF prediction.
        ekf: ICR EKF tuning (flat keys ``ekf_<field>``).
    """

    k1: Annotated[float, Within("[0, inf) 1/s")] = 1.0
    k2: Annotated[float, Within("(0, inf) 1/s")] = 100.0
    sigma: Annotated[float, Within("(0, inf)")] = 1.0
    theta_a_rad: Annotated[float, Within("(0, π/2) rad")] = math.pi / 4.0
    max_track_speed_mps: Annotated[float, Within("(0, inf) m/s")] = 5.0
    epsilon: Annotated[float, Within("(0, inf)")] = 0.15
    alpha_left: Annotated[float, Within("(0, inf)")] = 1.0
    alpha_right: Annotated[float, Within("(0, inf)")] = 1.0
    max_heading_error_rad: Annotated[float, Within("(0, π/2) rad")] = math.radians(80.0)
    max_speed_mps: Annotated[float, Within("(0, inf] m/s")] = 50.0
    max_yaw_rate_radps: Annotated[float, Within("(0, inf] rad/s")] = 50.0
    ekf_input: EkfInput = "commanded"
    ekf: IcrEkfParams = field(default_factory=IcrEkfParams)


def hbz_speed(
    lyapunov_value: float,
    measured_yaw_rate_radps: float,
    y_left_m: float,
    y_right_m: float,
    curvature_1pm: float,
    params: HbzParams,
) -> float:
    """Speed law eq. 15–16 [m/s] (the spread y_R − y_L is guarded away from 0)."""
    spread_rl = -guarded_spread(y_left_m, y_right_m)  # y_R − y_L
    v_max = params.max_track_speed_mps
    if measured_yaw_rate_radps >= 0.0:
        if lyapunov_value >= params.epsilon:
            return -params.alpha_right * y_left_m * v_max / spread_rl
        return params.alpha_right * v_max / (1.0 + abs(y_right_m * curvature_1pm))
    if lyapunov_value >= params.epsilon:
        return params.alpha_left * y_right_m * v_max / spread_rl
    return params.alpha_left * v_max / (1.0 + abs(y_left_m * curvature_1pm))


class HbzController:
    """HBZ path follower with its own ICR EKF (paper §2.2.2–2.2.3)."""

    name = "hbz"

    def __init__(self, params: HbzParams | None = None, gauge_m: float = PAPER_GAUGE_M) -> None:
        """
        Args:
            params: Gains, limits, EKF tuning; default = Tables 7–8 simulation column.
            gauge_m: Track gauge [m]: ideal split of ω and the EKF's default initial ICRs (±gauge/2).
        """
        self.params = params if params is not None else HbzParams()
        self.gauge_m = float(gauge_m)
        self.ekf = IcrEkf(self.params.ekf, gauge_m=self.gauge_m)
        self.reset()

    def reset(self) -> None:
        """Forget the virtual vehicle, ψ history and the EKF state."""
        self._s_m: float | None = None
        self._psi_prev_rad: float | None = None
        #: The previous step's command as track speeds (the EKF's input with ekf_input = "commanded"; set by the
        #: first ``compute``, which only initialises the EKF).
        self._last_track_speeds_mps: tuple[float, float] | None = None
        self.ekf.initialize((0.0, 0.0, 0.0))
        self._diag: dict[str, float] = {}

    def _run_ekf(self, observation: Observation, first: bool, dt_s: float) -> None:
        if first:
            self.ekf.initialize(observation.pose)
            return
        if self.params.ekf_input == "measured":
            if observation.track_speeds_mps is None:
                raise ValueError("hbz: ekf_input='measured' needs observation.track_speeds_mps (sensor has none)")
            u = observation.track_speeds_mps
        else:
            last = self._last_track_speeds_mps
            assert last is not None  # every compute after the first has set it
            u = last
        self.ekf.advance(u, dt_s, observation.pose, observation.pose_is_new)

    def compute(self, observation: Observation, path: PathLike, dt_s: float) -> Command:
        """Command for one control step.

        Args:
            observation: Measurements: pose for the errors and the EKF, yaw rate for eq. 12–16.
            path: Reference path.
            dt_s: Control period [s].
        """
        p = self.params
        x, y, yaw = map(float, observation.pose)
        first = self._s_m is None
        self._run_ekf(observation, first, dt_s)
        if self._s_m is None:
            self._s_m = max(0.0, initial_projection(path, x, y))
        y_left, y_right, x_c = self.ekf.icr
        omega_m = float(observation.yaw_rate_radps)

        x_r, y_r, yaw_r, curvature = reference_pose(path, self._s_m)
        x_e, y_e, theta_e = path_frame_errors(x, y, yaw, x_r, y_r, yaw_r)
        psi = -p.theta_a_rad * math.tanh(y_e)
        if self._psi_prev_rad is None:
            self._psi_prev_rad = psi
        psi_dot = (psi - self._psi_prev_rad) / dt_s
        d = wrap_angle(theta_e - psi)
        lyapunov = 0.5 * (x_e**2 + y_e**2 + abs(math.sin(d)) / p.sigma)

        v = hbz_speed(lyapunov, omega_m, y_left, y_right, curvature, p)
        v = min(max(v, 0.0), p.max_speed_mps)
        s_dot = max(0.0, v * math.cos(theta_e) + x_c * omega_m * math.sin(theta_e) + p.k1 * x_e)

        d_clipped = min(max(d, -p.max_heading_error_rad), p.max_heading_error_rad)
        sin_d = math.sin(d_clipped)
        # eq. 13's |sin d|/(sin d cos d) = sign(sin d)/cos d, whose sign is 0 at sin d = 0.
        tr = math.copysign(1.0, sin_d) / math.cos(d_clipped) if sin_d else 0.0
        theta_e_dot = psi_dot + tr * (
            -p.sigma * y_e * v * math.sin(theta_e)
            + p.sigma * y_e * x_c * omega_m * math.cos(theta_e)
            - p.k2 * d_clipped**2
        )
        omega = theta_e_dot + s_dot * curvature
        omega = min(max(omega, -p.max_yaw_rate_radps), p.max_yaw_rate_radps)

        self._diag = reference_diagnostics(self._s_m, (x_r, y_r, yaw_r, curvature), (x_e, y_e, theta_e)) | {
            "nominal_speed_mps": s_dot,
            "nominal_yaw_rate_radps": s_dot * curvature,
            "icr_y_left_m": y_left,
            "icr_y_right_m": y_right,
            "icr_x_c_m": x_c,
            "ekf_x_m": self.ekf.x.item(0),
            "ekf_y_m": self.ekf.x.item(1),
            "ekf_yaw_rad": self.ekf.x.item(2),
            "approach_angle_rad": psi,
            "lyapunov_value": lyapunov,
        }
        self._s_m += s_dot * dt_s                          # ṡ ≥ 0: the virtual vehicle never moves back
        self._psi_prev_rad = psi
        self._last_track_speeds_mps = unicycle_to_tracks(v, omega, self.gauge_m)
        return Command(speed_mps=v, yaw_rate_radps=omega)

    def diagnostics(self) -> dict[str, float]:
        """Virtual-vehicle reference, errors, ICR and pose estimates (``ekf_*``), ψ and V of the last step.

        ``nominal_speed_mps`` is the virtual vehicle's ṡ and ``nominal_yaw_rate_radps`` = ṡ c(s).
        """
        return dict(self._diag)
