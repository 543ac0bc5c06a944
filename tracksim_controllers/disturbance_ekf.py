"""Fifteen-state EKF estimating the ADRC disturbances (paper §2.2.5, eq. 45–71; Sebastian & Ben-Tzvi 2019).

State x = [x, y, θ, α1, α2, α3, β1, β2, β3, α̇1, α̇2, α̇3, β̇1, β̇2, β̇3] (SI: m, rad, m/s, rad/s and their rates),
input u = (v′ [m/s], ω′ [rad/s]), the command actually applied after compensation (feeding the
nominal U instead makes α̂ converge to √α). Measurement z = (x, y, θ), H = [I₃ 0].

Process model (eq. 45–47, 50–56): ẋ = α1 v cos θ + β1, ẏ = α2 v sin θ + β2, θ̇ = α3 ω + β3, disturbances with
constant rates, rates as random walks. The paper is inconsistent on the heading used in ẋ, ẏ: eq. 50–51 use a
midpoint θ_r (eq. 57, with the bare ω) while eq. 61 and the Jacobian eq. 66 use θ_{k−1}. Choice (``integrator``):

* ``"midpoint"`` (default): θ_r = θ + (α3 ω + β3)Δt/2, the consistent RK2 midpoint of the disturbed model; the
  Jacobian is exact, i.e. eq. 66's a, b, c, d at θ_r plus the O(Δt²) ∂θ_r/∂(α3, β3) terms.
* ``"euler"``: eq. 61 exactly; the Jacobian is eq. 66 (Φ(3,9) = Δt, the garbled entry).

Q: Γ = Δt·I (eq. 62), so the covariance increment is ``Δt² · diag(q²)``.

**Unexcited α's are held** (a choice; the paper is silent). α_i enters the pose only through its regressor
φ = (v cos θ, v sin θ, ω)_i, always together with β_i: ẋ = α1 φ1 + β1. While φ_i is constant (a straight at
constant speed; ω ≈ 0 for α3) α_i cannot be told from β_i, and the random walk of α_i and α̇_i grows the
covariance without bound along that direction (an integrated random walk: P grows as t³) while the estimate drifts
along it (``bench/ekf_health.py`` without the hold: α̂1 → 5, β̂1 → −20 m/s and a largest eigenvalue of P of 22
after one simulated hour on a straight). So, as the ICR
EKF does for its ICRs at v_L ≈ v_R, the filter holds α_i and α̇_i — α_i is not advanced by α̇_i and neither gets
process noise — while the running standard deviation of φ_i over ``excitation_window_s`` (an exponential window) is
below ``min_excitation_speed_mps`` (α1, α2) or ``min_excitation_yaw_rate_radps`` (α3). β_i keeps its random walk
and absorbs what changes; the measurement update is unchanged. Nothing is held during the first window (no evidence
yet), and on the Table 3 course, which always turns, nothing is held at all (Table 3 is bit-identical).
Zero thresholds give the paper's filter.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Annotated, Literal, cast

import numpy as np
import numpy.typing as npt

from tracksim_controllers.conventions import wrap_angle
from tracksim_controllers.params import Within
from tracksim_controllers.pose_ekf import PoseMeasuredEkf, as_input_pair

DIM_X = 15
ALPHA = slice(3, 6)
BETA = slice(6, 9)


@dataclass(frozen=True, slots=True, kw_only=True)
class DisturbanceEkfParams:
    """Tuning of the disturbance EKF (paper Table 9; defaults = simulation column).

    Attributes:
        r_position_std_m: Measurement noise σ of x, y [m].
        r_yaw_std_rad: Measurement noise σ of θ [rad].
        p0_position_std_m: Initial σ of x, y [m].
        p0_yaw_std_rad: Initial σ of θ [rad].
        p0_alpha_xy_std: Initial σ of α1, α2 [-].
        p0_alpha_yaw_std: Initial σ of α3 [-].
        p0_beta_std: Initial σ of β1, β2 [m/s] and β3 [rad/s].
        p0_rate_std: Initial σ of the six rates α̇, β̇ [1/s, m/s², rad/s²].
        q_position_std_m: Process noise σ on ẋ, ẏ [m/s].
        q_yaw_std_rad: Process noise σ on θ̇ [rad/s].
        q_alpha_xy_std: Process noise σ on α̇1, α̇2 [1/s].
        q_alpha_yaw_std: Process noise σ on α̇3 [1/s].
        q_beta_std: Process noise σ on β̇ [m/s², rad/s²].
        q_rate_std: Process noise σ on the rates' derivatives.
        integrator: ``"midpoint"`` (RK2, eq. 50–51) or ``"euler"`` (eq. 61).
        excitation_window_s: Time constant τ of the running standard deviation of each α's regressor [s].
        min_excitation_speed_mps: Below this running σ of v cos θ (α1) or v sin θ (α2) [m/s] that α is held.
        min_excitation_yaw_rate_radps: Below this running σ of ω (α3) [rad/s] α3 is held. 0 = never held.
    """

    r_position_std_m: Annotated[float, Within("(0, inf) m")] = 0.01
    r_yaw_std_rad: Annotated[float, Within("(0, inf) rad")] = math.pi / 180.0
    p0_position_std_m: Annotated[float, Within("[0, inf) m")] = 0.01
    p0_yaw_std_rad: Annotated[float, Within("[0, inf) rad")] = math.pi / 180.0
    p0_alpha_xy_std: Annotated[float, Within("[0, inf)")] = 0.1
    p0_alpha_yaw_std: Annotated[float, Within("[0, inf)")] = 0.1
    p0_beta_std: Annotated[float, Within("[0, inf)")] = 0.1
    p0_rate_std: Annotated[float, Within("[0, inf)")] = 0.1
    q_position_std_m: Annotated[float, Within("[0, inf) m/s")] = 0.1
    q_yaw_std_rad: Annotated[float, Within("[0, inf) rad/s")] = 5.0 * math.pi / 180.0
    q_alpha_xy_std: Annotated[float, Within("[0, inf) 1/s")] = 0.1
    q_alpha_yaw_std: Annotated[float, Within("[0, inf) 1/s")] = 0.1
    q_beta_std: Annotated[float, Within("[0, inf)")] = 0.1
    q_rate_std: Annotated[float, Within("[0, inf)")] = 0.1
    integrator: Literal["midpoint", "euler"] = "midpoint"
    excitation_window_s: Annotated[float, Within("(0, inf) s")] = 2.0
    min_excitation_speed_mps: Annotated[float, Within("[0, inf) m/s")] = 0.1
    min_excitation_yaw_rate_radps: Annotated[float, Within("[0, inf) rad/s")] = 0.05


def _heading_for_translation(theta: float, alpha_3: float, beta_3: float, omega: float, dt_s: float,
                             integrator: str) -> float:
    if integrator == "euler":
        return theta
    return theta + 0.5 * (alpha_3 * omega + beta_3) * dt_s


#: No α held: the paper's model.
NONE_HELD = (False, False, False)


def _model_from_list(st: list[float], v: float, omega: float, dt_s: float, theta_r: float,
                     held: tuple[bool, bool, bool] = NONE_HELD) -> np.ndarray:
    # Scalar code, term for term the former array expressions, so f is bit-identical.
    nxt = [
        st[0] + (st[3] * v * math.cos(theta_r) + st[6]) * dt_s,
        st[1] + (st[4] * v * math.sin(theta_r) + st[7]) * dt_s,
        wrap_angle(st[2] + (st[5] * omega + st[8]) * dt_s),
    ]
    # Disturbances with constant rates; a held α keeps its value.
    nxt += [a if is_held else a + rate * dt_s for a, rate, is_held in zip(st[3:6], st[9:12], held, strict=True)]
    nxt += [b + rate * dt_s for b, rate in zip(st[6:9], st[12:], strict=True)]
    nxt += st[9:]
    return np.array(nxt).reshape(DIM_X, 1)


@functools.lru_cache(maxsize=8)
def _jacobian_template(dt_s: float) -> np.ndarray:
    """Φ's entries that depend on Δt only (read-only; copied per call)."""
    jac = np.eye(DIM_X)
    jac[0, 6] = jac[1, 7] = jac[2, 8] = dt_s
    jac[3:9, 9:] = np.eye(6) * dt_s
    jac.setflags(write=False)
    return jac


def _jacobian_from_list(st: list[float], v: float, omega: float, dt_s: float, theta_r: float,
                        integrator: str, held: tuple[bool, bool, bool] = NONE_HELD) -> np.ndarray:
    c, s = math.cos(theta_r), math.sin(theta_r)
    jac = _jacobian_template(float(dt_s)).copy()
    for i, is_held in enumerate(held):
        if is_held:
            jac[3 + i, 9 + i] = 0.0
    a = -st[3] * v * s * dt_s  # ∂x⁺/∂θ_r
    c_entry = st[4] * v * c * dt_s  # ∂y⁺/∂θ_r
    jac[0, 2] = a
    jac[0, 3] = v * c * dt_s  # b
    jac[1, 2] = c_entry
    jac[1, 4] = v * s * dt_s  # d
    jac[2, 5] = omega * dt_s
    if integrator == "midpoint":
        # θ_r depends on α3 and β3 through the half step.
        jac[0, 5] = a * 0.5 * omega * dt_s
        jac[0, 8] = a * 0.5 * dt_s
        jac[1, 5] = c_entry * 0.5 * omega * dt_s
        jac[1, 8] = c_entry * 0.5 * dt_s
    return jac


def _unpack(state: npt.ArrayLike, command: npt.ArrayLike, dt_s: float,
            integrator: str) -> tuple[list[float], float, float, float]:
    """(state as Python floats, v′, ω′, θ_r)."""
    st = np.asarray(state, dtype=float).reshape(DIM_X).tolist()
    v, omega = as_input_pair(command)
    return st, v, omega, _heading_for_translation(st[2], st[5], st[8], omega, dt_s, integrator)


def process_model(state: npt.NDArray[np.float64], command: npt.ArrayLike, dt_s: float,
                  integrator: str = "midpoint", held: tuple[bool, bool, bool] = NONE_HELD) -> np.ndarray:
    """f(x, u) of eq. 50–56 / 61 for u = (v′ [m/s], ω′ [rad/s]); returns shape (15, 1), heading wrapped.

    ``held[i]``: α_{i+1} is held (not advanced by its rate) over this step.
    """
    st, v, omega, theta_r = _unpack(state, command, dt_s, integrator)
    return _model_from_list(st, v, omega, dt_s, theta_r, held)


def process_jacobian(state: npt.NDArray[np.float64], command: npt.ArrayLike, dt_s: float,
                     integrator: str = "midpoint", held: tuple[bool, bool, bool] = NONE_HELD) -> np.ndarray:
    """Φ = ∂f/∂xᵀ of :func:`process_model` (eq. 66), shape (15, 15)."""
    st, v, omega, theta_r = _unpack(state, command, dt_s, integrator)
    return _jacobian_from_list(st, v, omega, dt_s, theta_r, integrator, held)


def process_model_and_jacobian(state: npt.NDArray[np.float64], command: npt.ArrayLike, dt_s: float,
                               integrator: str = "midpoint",
                               held: tuple[bool, bool, bool] = NONE_HELD) -> tuple[np.ndarray, np.ndarray]:
    """(:func:`process_model`, :func:`process_jacobian`) from one unpacking of the state and θ_r."""
    st, v, omega, theta_r = _unpack(state, command, dt_s, integrator)
    return (_model_from_list(st, v, omega, dt_s, theta_r, held),
            _jacobian_from_list(st, v, omega, dt_s, theta_r, integrator, held))


class DisturbanceEkf(PoseMeasuredEkf):
    """The paper's disturbance EKF on filterpy; :meth:`initialize`, then :meth:`predict_step` / :meth:`update_pose`."""

    def __init__(self, params: DisturbanceEkfParams | None = None) -> None:
        """
        Args:
            params: Tuning (Table 9); default = simulation column.
        """
        self.params = params if params is not None else DisturbanceEkfParams()
        p = self.params
        integrator = p.integrator
        super().__init__(DIM_X, p.r_position_std_m, p.r_yaw_std_rad,
                         lambda x, u, dt: process_model_and_jacobian(x, u, dt, integrator, self.held))
        self.q_table = np.diag(
            [p.q_position_std_m**2, p.q_position_std_m**2, p.q_yaw_std_rad**2]
            + [p.q_alpha_xy_std**2] * 2 + [p.q_alpha_yaw_std**2]
            + [p.q_beta_std**2] * 3 + [p.q_rate_std**2] * 6
        )
        self.q_table.setflags(write=False)  # the Q cache below is built from it
        self._q_cache: dict[tuple[float, tuple[bool, bool, bool]], np.ndarray] = {}
        self.initialize(np.zeros(3))

    def initialize(self, pose: npt.ArrayLike) -> None:
        """Reset to x̂₀ = [pose, α = 1, β = 0, rates 0] and P₀ from the tuning."""
        pose = np.asarray(pose, dtype=float).reshape(3)
        p = self.params
        x = np.zeros(DIM_X)
        x[:3] = (pose[0], pose[1], wrap_angle(pose[2]))
        x[ALPHA] = 1.0
        self.x = x.reshape(DIM_X, 1)
        self.P = np.diag(
            [p.p0_position_std_m**2, p.p0_position_std_m**2, p.p0_yaw_std_rad**2]
            + [p.p0_alpha_xy_std**2] * 2 + [p.p0_alpha_yaw_std**2]
            + [p.p0_beta_std**2] * 3 + [p.p0_rate_std**2] * 6
        )
        self.F = np.eye(DIM_X)
        self.Q = np.zeros((DIM_X, DIM_X))
        #: Running mean and variance of the regressors (v cos θ, v sin θ, ω); None before the first prediction.
        self._regressor_mean: list[float] | None = None
        self._regressor_var = [0.0, 0.0, 0.0]
        self._observed_s = 0.0
        self.held: tuple[bool, bool, bool] = NONE_HELD
        self._check_shapes()

    def _update_excitation(self, v: float, omega: float, dt_s: float) -> tuple[bool, bool, bool]:
        """Which α's the recent motion does not excite: running σ of the regressor below its threshold."""
        p = self.params
        theta = self.x.item(2)
        phi = (v * math.cos(theta), v * math.sin(theta), omega)
        if self._regressor_mean is None:
            self._regressor_mean = list(phi)
        else:
            a = dt_s / max(p.excitation_window_s, dt_s)  # ≤ 1: a window shorter than the step keeps the last φ
            for i in range(3):
                delta = phi[i] - self._regressor_mean[i]
                self._regressor_mean[i] += a * delta
                self._regressor_var[i] = (1.0 - a) * (self._regressor_var[i] + a * delta * delta)
        self._observed_s += dt_s
        if self._observed_s < p.excitation_window_s:
            return NONE_HELD  # less than one window of motion seen: no evidence of a lack of excitation yet
        limits = (p.min_excitation_speed_mps, p.min_excitation_speed_mps, p.min_excitation_yaw_rate_radps)
        return cast("tuple[bool, bool, bool]",
                    tuple(var < limit * limit for var, limit in zip(self._regressor_var, limits, strict=True)))

    def predict_step(self, command: tuple[float, float], dt_s: float) -> None:
        """Propagate over ``dt_s`` [s] with the applied (v′ [m/s], ω′ [rad/s]) of that interval."""
        u = as_input_pair(command)
        self.held = self._update_excitation(u[0], u[1], dt_s)
        # dt is the same every step: Q is built once per (dt, held) and shared read-only.
        key = (float(dt_s), self.held)
        q = self._q_cache.get(key)
        if q is None:
            q = dt_s**2 * self.q_table
            for i, is_held in enumerate(self.held):
                if is_held:  # neither α_i nor its rate random-walks
                    q[3 + i, 3 + i] = q[9 + i, 9 + i] = 0.0
            q.setflags(write=False)
            self._q_cache[key] = q
        self._propagate(u, dt_s, q)

    @property
    def alpha(self) -> tuple[float, float, float]:
        """Estimates (α̂1, α̂2, α̂3) [-], unclamped."""
        return cast("tuple[float, float, float]", tuple(self.x.ravel()[ALPHA].tolist()))

    @property
    def beta(self) -> tuple[float, float, float]:
        """Estimates (β̂1 [m/s], β̂2 [m/s], β̂3 [rad/s])."""
        return cast("tuple[float, float, float]", tuple(self.x.ravel()[BETA].tolist()))
