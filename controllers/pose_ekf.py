"""What the two EKFs share: filterpy's EKF measured by navigation poses (paper eq. 27–29, 42–44, 58–60, 69–71).

Both filters observe z = (x [m], y [m], θ [rad]) with H = [I₃ 0] and white noise R = diag(σ_p², σ_p², σ_θ²), and
propagate a nonlinear process model f(x, u) with Jacobian Φ over a step Δt. On filterpy
(``design/controllers.md`` §8): :meth:`predict_x` sets ``self.F = Φ(x̂, u)`` and then ``self.x = f(x̂, u)``, so
``predict`` propagates P with the pre-update Jacobian; ``update`` gets (3, 1) measurements and a residual that
wraps the heading, and the heading state is wrapped after every step.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from filterpy.kalman import ExtendedKalmanFilter

from controllers.conventions import wrap_angle

DIM_Z = 3

#: f(x, u, dt) or Φ(x, u, dt) of a subclass's process model.
ProcessFunction = Callable[[np.ndarray, np.ndarray, float], np.ndarray]


def heading_residual(z: np.ndarray, hx: np.ndarray) -> np.ndarray:
    """z − h(x) with the heading component wrapped to (−π, π]."""
    residual = np.subtract(z, hx)
    residual[2, 0] = wrap_angle(float(residual[2, 0]))
    return residual


class PoseMeasuredEkf(ExtendedKalmanFilter):
    """Base of :class:`controllers.icr_ekf.IcrEkf` and :class:`controllers.disturbance_ekf.DisturbanceEkf`.

    Args:
        dim_x: State dimension (pose first: x, y, θ).
        r_position_std_m: Measurement noise σ of x and y [m].
        r_yaw_std_rad: Measurement noise σ of θ [rad].
        model: Process model f(x, u, dt) returning the (dim_x, 1) prediction.
        jacobian: Its Jacobian Φ(x, u, dt), shape (dim_x, dim_x).
    """

    def __init__(self, dim_x: int, r_position_std_m: float, r_yaw_std_rad: float, model: ProcessFunction,
                 jacobian: ProcessFunction) -> None:
        super().__init__(dim_x=dim_x, dim_z=DIM_Z, dim_u=2)
        self.R = np.diag([r_position_std_m**2, r_position_std_m**2, r_yaw_std_rad**2])
        self._measurement_matrix = np.hstack([np.eye(DIM_Z), np.zeros((DIM_Z, dim_x - DIM_Z))])
        self._model, self._jacobian = model, jacobian
        self._dt_s = 0.0

    def predict_x(self, u: npt.ArrayLike = 0) -> None:
        """filterpy hook: Φ at (x̂_{k−1}, u_{k−1}) into ``self.F``, then x̂ ← f(x̂, u)."""
        self.F = self._jacobian(self.x, u, self._dt_s)
        self.x = self._model(self.x, u, self._dt_s)

    def _propagate(self, u: npt.NDArray[np.float64], dt_s: float, q_increment: npt.NDArray[np.float64]) -> None:
        """One prediction over ``dt_s`` [s] with input ``u`` and covariance increment Q = ``q_increment``."""
        self._dt_s = float(dt_s)
        self.Q = q_increment
        self.predict(u=u)
        self._check_shapes()

    def update_pose(self, pose: npt.ArrayLike) -> None:
        """Measurement update with a navigation pose (x [m], y [m], θ [rad])."""
        z = np.asarray(pose, dtype=float).reshape(DIM_Z, 1)
        self.update(z, HJacobian=lambda _x: self._measurement_matrix, Hx=lambda x: x[:DIM_Z],
                    residual=heading_residual)
        self.x[2, 0] = wrap_angle(float(self.x[2, 0]))
        self._check_shapes()

    def _check_shapes(self) -> None:
        # filterpy broadcasts silently when shapes are off (a (3,) z turned x into (3, 3)): fail loudly instead.
        assert self.x.shape == (self.dim_x, 1) and self.P.shape == (self.dim_x, self.dim_x)
