"""What the two EKFs share: filterpy's EKF measured by navigation poses (paper eq. 27–29, 42–44, 58–60, 69–71).

Both filters observe z = (x [m], y [m], θ [rad]) with H = [I₃ 0] and white noise R = diag(σ_p², σ_p², σ_θ²), and
propagate a nonlinear process model f(x, u) with Jacobian Φ over a step Δt. On filterpy's ``ExtendedKalmanFilter``
(1.4.5 and 2.0 have the same EKF API): :meth:`predict_x` sets ``self.F = Φ(x̂, u)`` and then ``self.x = f(x̂, u)``, so
``predict`` propagates P with the pre-update Jacobian; ``update`` gets (3, 1) measurements and a residual that
wraps the heading, and the heading state is wrapped after every step.

Cost (``bench/realtime.py``: the EKF runs every control step): a subclass may hand in one function computing f and
Φ together (they share the kinematics), and :meth:`PoseMeasuredEkf.update_pose` is filterpy's ``update``
specialised to H = [I₃ 0]. Both give bit-identical results to the generic path (see the method docstrings).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import cast

import numpy as np
import numpy.typing as npt
import scipy.linalg
from filterpy.kalman import ExtendedKalmanFilter

from tracksim_controllers.conventions import wrap_angle

DIM_Z = 3

#: (f(x, u, dt), Φ(x, u, dt)) computed together by a subclass (one evaluation of the shared kinematics).
ModelAndJacobian = Callable[[np.ndarray, tuple[float, float], float], tuple[np.ndarray, np.ndarray]]


def as_input_pair(u: npt.ArrayLike) -> tuple[float, float]:
    """A two-component input (tuple, list or array of any shape with 2 elements) as two Python floats."""
    if isinstance(u, np.ndarray):
        first, second = np.ravel(u).tolist()
    else:
        first, second = cast("Sequence[float]", u)
    return float(first), float(second)


def heading_residual(z: np.ndarray, hx: np.ndarray) -> np.ndarray:
    """z − h(x) with the heading component wrapped to (−π, π]."""
    residual = np.subtract(z, hx)
    residual[2, :] = wrap_angle(residual.item(2))
    return residual


class PoseMeasuredEkf(ExtendedKalmanFilter):
    """Base of :class:`.icr_ekf.IcrEkf` and :class:`.disturbance_ekf.DisturbanceEkf`.

    Args:
        dim_x: State dimension (pose first: x, y, θ).
        r_position_std_m: Measurement noise σ of x and y [m].
        r_yaw_std_rad: Measurement noise σ of θ [rad].
        model_and_jacobian: The process model and its Jacobian in one call, (f(x, u, dt), Φ(x, u, dt)): the
            (dim_x, 1) prediction and the (dim_x, dim_x) Φ at the prior state.
    """

    #: filterpy's state estimate, covariance and state-transition Jacobian (typed here: filterpy has no types).
    x: npt.NDArray[np.float64]
    P: npt.NDArray[np.float64]
    F: npt.NDArray[np.float64]

    def __init__(self, dim_x: int, r_position_std_m: float, r_yaw_std_rad: float,
                 model_and_jacobian: ModelAndJacobian) -> None:
        super().__init__(dim_x=dim_x, dim_z=DIM_Z)
        self.R = np.diag([r_position_std_m**2, r_position_std_m**2, r_yaw_std_rad**2])
        # H = [I₃ 0] (update_pose uses it only in I − KH, where the product is the cheapest way to pad K).
        self._measurement_matrix = np.hstack([np.eye(DIM_Z), np.zeros((DIM_Z, dim_x - DIM_Z))])
        self._model_and_jacobian = model_and_jacobian
        self._dt_s = math.nan  # the step of the prediction under way: set by every _propagate before predict

    def predict_x(self, u: npt.ArrayLike) -> None:
        """filterpy hook: Φ at (x̂_{k−1}, u_{k−1}) into ``self.F`` and x̂ ← f(x̂, u), from one evaluation."""
        # filterpy hands on the input given to predict: _propagate's (v_L, v_R) or (v, ω) pair
        self.x, self.F = self._model_and_jacobian(self.x, cast("tuple[float, float]", u), self._dt_s)

    def predict_step(self, u: tuple[float, float], dt_s: float) -> None:
        """Propagate over ``dt_s`` [s] with the input ``u`` applied during that interval (per subclass)."""
        raise NotImplementedError

    def advance(self, u: tuple[float, float], dt_s: float, pose: npt.ArrayLike, pose_is_new: bool) -> None:
        """One control step as both controllers run their filter: predict every step, update on a new pose."""
        self.predict_step(u, dt_s)
        if pose_is_new:
            self.update_pose(pose)

    def _propagate(self, u: tuple[float, float], dt_s: float, q_increment: npt.NDArray[np.float64]) -> None:
        """One prediction over ``dt_s`` [s] with input ``u`` and covariance increment Q = ``q_increment``."""
        self._dt_s = float(dt_s)
        self.Q = q_increment
        self.predict(u=u)
        self._check_shapes()

    def update_pose(self, pose: npt.ArrayLike) -> None:
        """Measurement update with a navigation pose (x [m], y [m], θ [rad]).

        This is filterpy 2.0's ``ExtendedKalmanFilter.update(z, HJacobian=H, Hx=x[:3], residual=heading_residual)``
        written out for H = [I₃ 0], because the generic call spent more time in its bookkeeping (argument checks,
        two products with H, ``deepcopy(z)``) than in the filter maths. Same equations, same operands, same order —
        and therefore bit-identical results — as filterpy's::

            PHᵀ = P[:, :3]          (dot(P, Hᵀ) only selects columns: every other term is a product with 0)
            S   = PHᵀ[:3] + R       (= H P Hᵀ + R)
            K   = PHᵀ S⁻¹           (S⁻¹ by scipy.linalg.inv, as filterpy)
            y   = wrap(z − x[:3]),  x ← x + K y
            P   ← (I − KH) P (I − KH)ᵀ + K R Kᵀ    (Joseph form, as filterpy)

        It sets the attributes filterpy's ``update`` sets (``x, P, K, S, SI, y, z, x_post, P_post`` and clears the
        cached likelihoods), so the object stays a faithful filterpy filter; the heading state is then wrapped.
        """
        z = np.array(pose, dtype=float).reshape(DIM_Z, 1)  # a copy: filterpy stores deepcopy(z)
        R = self.R
        P = self.P
        pht = P[:, :DIM_Z].copy()
        S = pht[:DIM_Z] + R
        # check_finite=False skips scipy's validation pass; a non-finite S (a diverged filter) still takes the
        # checked call, so it raises the same ValueError as filterpy's update did.
        finite = math.isfinite(sum(S.ravel().tolist()))  # any inf/NaN makes the sum non-finite
        SI = scipy.linalg.inv(S, check_finite=False) if finite else scipy.linalg.inv(S)
        K = pht.dot(SI)
        self.S, self.SI, self.K = S, SI, K
        self.y = heading_residual(z, self.x[:DIM_Z])
        self.x = self.x + np.dot(K, self.y)
        i_kh = self._I - np.dot(K, self._measurement_matrix)
        self.P = np.dot(i_kh, P).dot(i_kh.T) + np.dot(K, R).dot(K.T)
        self._log_likelihood = None
        self._likelihood = None
        self._mahalanobis = None
        self.z = z
        self.x_post = self.x.copy()
        self.P_post = self.P.copy()
        self.x[2, :] = wrap_angle(self.x.item(2))
        self._check_shapes()

    def _check_shapes(self) -> None:
        # filterpy broadcasts silently when shapes are off (a (3,) z turned x into (3, 3)): fail loudly instead.
        assert self.x.shape == (self.dim_x, 1), self.x.shape
        assert self.P.shape == (self.dim_x, self.dim_x), self.P.shape
