"""Six-state EKF estimating the pose and the track ICRs (paper §2.2.3, eq. 17–44; Pentzer et al. 2014).

State x = [x [m], y [m], θ [rad], y_L [m], y_R [m], x_c [m]], input u = (v_L, v_R) [m/s], measurement
z = (x, y, θ) with H = [I₃ 0] (eq. 27, 29).

Process model (eq. 20–26): the ICR twist (eq. 20–22) with D = y_L − y_R, the configuration integrated by the
2nd-order Runge–Kutta midpoint rule θ_r = θ + ωΔt/2 (eq. 24–26), the ICRs as random walks (eq. 23).

Jacobian Φ (eq. 31–39): the paper's Φ14, Φ15, Φ24, Φ25 (eq. 33, 34, 36, 37) are wrong in their first term: with
d = v_L − v_R the derivative of the model is Φ14 = d(y_R cos θ + x_c sin θ)Δt/D², Φ15 = −d(y_L cos θ + x_c sin θ)Δt/D²,
Φ24 = d(y_R sin θ − x_c cos θ)Δt/D², Φ25 = −d(y_L sin θ − x_c cos θ)Δt/D², whereas the paper's first numerator
(v_L y_R − v_R y_L) is −v_x D (the authors' gerona ``extended_kalman_filter.cpp`` has the correct entries;
``tests/test_ekfs.py`` checks them and finite differences); this module uses the exact derivative of its own midpoint
model, i.e. the corrected entries evaluated at θ_r plus the O(Δt²) terms from ∂θ_r/∂(y_L, y_R).

Choices where the paper is silent:

* **Singular spread.** D is never used below ``conventions.MIN_ICR_SPREAD_M``: |D| is raised to that value with
  D's sign kept (D = 0 counts as positive, the paper's orientation y_L > y_R). In that region Φ is the Jacobian with
  D frozen.
* **Unobservable ICRs.** With |v_L − v_R| below ``min_excitation_mps`` (a straight line) y_L, y_R, x_c do not affect
  the motion; their random-walk noise is then not added, so P does not grow without bound on long straights.
* **Q.** Γ = Δt·I (eq. 28), so the covariance increment is ``Δt² · diag(q²)`` (filterpy adds Q as is).

Built on :class:`tracksim_controllers.pose_ekf.PoseMeasuredEkf` (filterpy's ``ExtendedKalmanFilter`` with pose
measurements and a heading-wrapping residual).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np
import numpy.typing as npt

from tracksim_controllers.conventions import MIN_ICR_SPREAD_M, PAPER_GAUGE_M, wrap_angle
from tracksim_controllers.params import Within
from tracksim_controllers.pose_ekf import PoseMeasuredEkf, as_input_pair

DIM_X = 6


@dataclass(frozen=True, slots=True, kw_only=True)
class IcrEkfParams:
    """Tuning of the ICR EKF (paper Table 8; defaults = simulation column).

    Attributes:
        r_position_std_m: Measurement noise σ of x and y [m].
        r_yaw_std_rad: Measurement noise σ of θ [rad].
        p0_position_std_m: Initial σ of x and y [m].
        p0_yaw_std_rad: Initial σ of θ [rad].
        p0_icr_std_m: Initial σ of y_L, y_R and x_c [m].
        q_position_std_m: Process noise σ of ẋ, ẏ [m/s] (Γ = Δt·I).
        q_yaw_std_rad: Process noise σ of θ̇ [rad/s].
        q_icr_std_m: Random-walk σ of the ICR rates [m/s].
        initial_y_left_m: Initial y_L [m]; None = +gauge/2 (the ideal ICR).
        initial_y_right_m: Initial y_R [m]; None = −gauge/2.
        initial_x_c_m: Initial x_c [m].
        min_excitation_mps: Below this |v_L − v_R| [m/s] the ICR random walk is not added (unobservable ICRs).
    """

    r_position_std_m: Annotated[float, Within("(0, inf) m")] = 0.01
    r_yaw_std_rad: Annotated[float, Within("(0, inf) rad")] = math.pi / 180.0
    p0_position_std_m: Annotated[float, Within("[0, inf) m")] = 0.01
    p0_yaw_std_rad: Annotated[float, Within("[0, inf) rad")] = math.pi / 180.0
    p0_icr_std_m: Annotated[float, Within("[0, inf) m")] = 0.01
    q_position_std_m: Annotated[float, Within("[0, inf) m/s")] = 0.1
    q_yaw_std_rad: Annotated[float, Within("[0, inf) rad/s")] = 5.0 * math.pi / 180.0
    q_icr_std_m: Annotated[float, Within("[0, inf) m/s")] = 0.1
    initial_y_left_m: Annotated[float, Within("[-50, 50] m")] | None = None
    initial_y_right_m: Annotated[float, Within("[-50, 50] m")] | None = None
    initial_x_c_m: Annotated[float, Within("[-20, 20] m")] = 0.0
    min_excitation_mps: Annotated[float, Within("[0, inf) m/s")] = 1e-3


def guarded_spread(y_left_m: float, y_right_m: float) -> float:
    """y_L − y_R [m] with |·| ≥ MIN_ICR_SPREAD_M, keeping its sign (a zero spread counts as positive)."""
    spread = y_left_m - y_right_m
    return math.copysign(max(abs(spread), MIN_ICR_SPREAD_M), spread) if spread else MIN_ICR_SPREAD_M


def _twist_terms(state: npt.ArrayLike, track_speeds_mps: npt.ArrayLike, dt_s: float) -> tuple[float, ...]:
    """The kinematics f and Φ share, in Python floats: (x, y, θ, y_L, y_R, x_c, v_L, v_R, D, v_L − v_R, v_x, v_y, ω,
    cos θ_r, sin θ_r) with the guarded spread D and the midpoint heading θ_r."""
    x, y, theta, y_left, y_right, x_c = np.asarray(state, dtype=float).reshape(DIM_X).tolist()
    v_left, v_right = as_input_pair(track_speeds_mps)
    spread = guarded_spread(y_left, y_right)
    diff = v_left - v_right
    v_x = (v_right * y_left - v_left * y_right) / spread
    v_y = diff * x_c / spread
    omega = -diff / spread
    theta_mid = theta + 0.5 * omega * dt_s
    return (x, y, theta, y_left, y_right, x_c, v_left, v_right, spread, diff, v_x, v_y, omega,
            math.cos(theta_mid), math.sin(theta_mid))


def _model_from_terms(terms: tuple[float, ...], dt_s: float) -> np.ndarray:
    x, y, theta, y_left, y_right, x_c, _, _, _, _, v_x, v_y, omega, c, s = terms
    return np.array([
        x + (v_x * c - v_y * s) * dt_s,
        y + (v_x * s + v_y * c) * dt_s,
        wrap_angle(theta + omega * dt_s),
        y_left,
        y_right,
        x_c,
    ]).reshape(DIM_X, 1)


_IDENTITY = np.eye(DIM_X)


def _jacobian_from_terms(terms: tuple[float, ...], dt_s: float) -> np.ndarray:
    _, _, _, y_left, y_right, x_c, v_left, v_right, spread, diff, v_x, v_y, _, c, s = terms
    frozen = abs(y_left - y_right) < MIN_ICR_SPREAD_M
    sq = spread * spread
    # Partial derivatives of (v_x, v_y, ω) with respect to (y_L, y_R), and of v_y with respect to x_c (x_c enters
    # v_y alone, eq. 1: ∂v_x/∂x_c = ∂ω/∂x_c = 0).
    dvy_c = diff / spread
    if frozen:
        dvx_l, dvx_r = v_right / spread, -v_left / spread
        dvy_l = dvy_r = dom_l = dom_r = 0.0
    else:
        dvx_l, dvx_r = diff * y_right / sq, -diff * y_left / sq
        dvy_l, dvy_r = -diff * x_c / sq, diff * x_c / sq
        dom_l, dom_r = diff / sq, -diff / sq
    dx_dtheta_mid = (-v_x * s - v_y * c) * dt_s
    dy_dtheta_mid = (v_x * c - v_y * s) * dt_s
    # Python floats set one by one into a copy of I (cheaper than building the array from lists).
    jac = _IDENTITY.copy()
    jac[0, 2] = dx_dtheta_mid
    jac[0, 3] = (dvx_l * c - dvy_l * s) * dt_s + dx_dtheta_mid * 0.5 * dt_s * dom_l
    jac[0, 4] = (dvx_r * c - dvy_r * s) * dt_s + dx_dtheta_mid * 0.5 * dt_s * dom_r
    jac[0, 5] = -dvy_c * s * dt_s
    jac[1, 2] = dy_dtheta_mid
    jac[1, 3] = (dvx_l * s + dvy_l * c) * dt_s + dy_dtheta_mid * 0.5 * dt_s * dom_l
    jac[1, 4] = (dvx_r * s + dvy_r * c) * dt_s + dy_dtheta_mid * 0.5 * dt_s * dom_r
    jac[1, 5] = dvy_c * c * dt_s
    jac[2, 3] = dom_l * dt_s
    jac[2, 4] = dom_r * dt_s
    return jac


def process_model(state: npt.NDArray[np.float64], track_speeds_mps: npt.ArrayLike, dt_s: float) -> np.ndarray:
    """f(x, u): one RK2-midpoint step of the ICR kinematics (eq. 23–26).

    Args:
        state: Shape (6,) or (6, 1).
        track_speeds_mps: (v_L, v_R) [m/s].
        dt_s: Step [s].

    Returns:
        The predicted state, shape (6, 1), heading wrapped to (−π, π].
    """
    return _model_from_terms(_twist_terms(state, track_speeds_mps, dt_s), dt_s)


def process_jacobian(state: npt.NDArray[np.float64], track_speeds_mps: npt.ArrayLike, dt_s: float) -> np.ndarray:
    """Φ = ∂f/∂xᵀ of :func:`process_model` (eq. 31 with the corrected eq. 33–37), shape (6, 6)."""
    return _jacobian_from_terms(_twist_terms(state, track_speeds_mps, dt_s), dt_s)


def process_model_and_jacobian(
    state: npt.NDArray[np.float64], track_speeds_mps: npt.ArrayLike, dt_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """(:func:`process_model`, :func:`process_jacobian`) from one evaluation of the shared kinematics."""
    terms = _twist_terms(state, track_speeds_mps, dt_s)
    return _model_from_terms(terms, dt_s), _jacobian_from_terms(terms, dt_s)


class IcrEkf(PoseMeasuredEkf):
    """The paper's ICR EKF on filterpy; call :meth:`initialize`, then :meth:`predict_step` / :meth:`update_pose`."""

    def __init__(self, params: IcrEkfParams | None = None, gauge_m: float = PAPER_GAUGE_M) -> None:
        """
        Args:
            params: Tuning (Table 8); default = simulation column.
            gauge_m: Track gauge [m], for the default initial ICRs (±gauge/2).
        """
        self.params = params if params is not None else IcrEkfParams()
        self.gauge_m = float(gauge_m)
        p = self.params
        super().__init__(DIM_X, p.r_position_std_m, p.r_yaw_std_rad, process_model_and_jacobian)
        self.q_table = np.diag([p.q_position_std_m**2, p.q_position_std_m**2, p.q_yaw_std_rad**2]
                               + [p.q_icr_std_m**2] * 3)
        self.q_table.setflags(write=False)  # the Q cache below is built from it
        self._q_cache: dict[tuple[float, bool], np.ndarray] = {}
        self.initialize(np.zeros(3))

    def initial_icr(self) -> tuple[float, float, float]:
        """(y_L, y_R, x_c) [m] the filter starts from."""
        p = self.params
        y_left = p.initial_y_left_m if p.initial_y_left_m is not None else 0.5 * self.gauge_m
        y_right = p.initial_y_right_m if p.initial_y_right_m is not None else -0.5 * self.gauge_m
        return y_left, y_right, p.initial_x_c_m

    def initialize(self, pose: npt.ArrayLike) -> None:
        """Reset to x̂₀ = [pose, initial ICRs], P₀ from the tuning (x₀ ~ N(x̂₀, P₀))."""
        pose = np.asarray(pose, dtype=float).reshape(3)
        p = self.params
        self.x = np.array([[pose[0]], [pose[1]], [wrap_angle(pose[2])], *([v] for v in self.initial_icr())])
        self.P = np.diag([p.p0_position_std_m**2, p.p0_position_std_m**2, p.p0_yaw_std_rad**2]
                         + [p.p0_icr_std_m**2] * 3)
        self.F = np.eye(DIM_X)
        self.Q = np.zeros((DIM_X, DIM_X))
        self._check_shapes()

    def predict_step(self, track_speeds_mps: tuple[float, float], dt_s: float) -> None:
        """Propagate over ``dt_s`` [s] with the belt speeds (v_L, v_R) [m/s] applied during that interval."""
        u = as_input_pair(track_speeds_mps)
        excited = not abs(u[0] - u[1]) < self.params.min_excitation_mps
        # dt is the same every step: Q is built once per (dt, excited) and shared read-only.
        key = (float(dt_s), excited)
        q = self._q_cache.get(key)
        if q is None:
            q = dt_s**2 * self.q_table
            if not excited:
                q[3:, 3:] = 0.0
            q.setflags(write=False)
            self._q_cache[key] = q
        self._propagate(u, dt_s, q)

    @property
    def icr(self) -> tuple[float, float, float]:
        """Current estimates (ŷ_L, ŷ_R, x̂_c) [m]."""
        y_left, y_right, x_c = self.x[3:].ravel().tolist()
        return y_left, y_right, x_c
