"""ADRC: Morin's law on the ideal unicycle plus compensation of estimated disturbances (paper §2.2.4, eq. 45–49).

Model Ẋ = Â C U + B̂ with C = [[cos θ, 0], [sin θ, 0], [0, 1]] (eq. 48). The nominal U = (v, ω) comes from
:class:`tracksim_controllers.morin.MorinController`; the applied command solves Â C U′ + B̂ = C U with the pseudo-inverse
C⁺ = Cᵀ (CᵀC = I)::

    v′ = cos θ (v cos θ − β1)/α1 + sin θ (v sin θ − β2)/α2
    ω′ = (ω − β3)/α3

α̂, β̂ come from the 15-state disturbance EKF (:mod:`tracksim_controllers.disturbance_ekf`).

Guards and choices:

* α̂_i are clamped to [``alpha_min``, ``alpha_max``] before any division (α is unobservable without excitation and
  may random-walk to 0 or below; the real α3 ≈ 0.2, so alpha_min must stay below that, default 0.1). The EKF state
  itself is not clamped.
* θ in C is the measured heading (the same pose the errors use); v′ and ω′ are clipped to ±``max_speed_mps`` and
  ±``max_yaw_rate_radps`` (as are Morin's inner v, ω).
* The EKF input is the applied U′ (``ekf_input = "commanded"``) or the measured belt speeds converted with the ideal
  split, (v′, ω′) = ``tracks_to_unicycle(v_L, v_R)`` (``"measured"``). It predicts every control step with the previous
  interval's input and updates only when ``observation.pose_is_new``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Annotated

from tracksim_controllers.conventions import PAPER_GAUGE_M, tracks_to_unicycle
from tracksim_controllers.disturbance_ekf import DisturbanceEkf, DisturbanceEkfParams
from tracksim_controllers.morin import MorinController, MorinParams
from tracksim_controllers.params import Within
from tracksim_controllers.types import Command, EkfInput, Observation, PathLike


@dataclass(frozen=True, slots=True, kw_only=True)
class AdrcParams(MorinParams):
    """Inner Morin gains and limits (inherited from :class:`.morin.MorinParams`), compensation clamps and
    EKF tuning (paper Tables 6, 9; defaults = simulation column).

    ``max_speed_mps`` and ``max_yaw_rate_radps`` limit both Morin's (v, ω) and the compensated (v′, ω′).

    Attributes:
        alpha_min: Lower clamp of α̂_i before division [-], in (0, 1).
        alpha_max: Upper clamp of α̂_i [-] (> alpha_min).
        ekf_input: ``"commanded"`` (applied U′) or ``"measured"`` (belt speeds) for the EKF prediction.
        ekf: Disturbance EKF tuning (flat keys ``ekf_<field>``).
    """

    alpha_min: Annotated[float, Within("(0, 1)")] = 0.1
    alpha_max: Annotated[float, Within("(alpha_min, 1000]")] = 5.0
    ekf_input: EkfInput = "commanded"
    ekf: DisturbanceEkfParams = field(default_factory=DisturbanceEkfParams)

    def morin_params(self) -> MorinParams:
        """Parameters of the inner Morin law."""
        return MorinParams(**{f.name: getattr(self, f.name) for f in fields(MorinParams)})


def compensate(
    speed_mps: float,
    yaw_rate_radps: float,
    heading_rad: float,
    alpha: tuple[float, float, float],
    beta: tuple[float, float, float],
) -> tuple[float, float]:
    """U′ = Cᵀ Â⁻¹ (C U − B̂) (paper §2.2.4): (v′ [m/s], ω′ [rad/s]); α must already be clamped away from 0."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    v_prime = c * (speed_mps * c - beta[0]) / alpha[0] + s * (speed_mps * s - beta[1]) / alpha[1]
    omega_prime = (yaw_rate_radps - beta[2]) / alpha[2]
    return v_prime, omega_prime


class AdrcController:
    """ADRC path follower: inner Morin law, disturbance EKF, compensation (paper §2.2.4–2.2.5)."""

    name = "adrc"

    def __init__(self, params: AdrcParams | None = None, gauge_m: float = PAPER_GAUGE_M) -> None:
        """
        Args:
            params: Gains, limits, EKF tuning; default = Tables 6, 9 simulation column.
            gauge_m: Track gauge [m], to convert measured belt speeds to (v′, ω′).
        """
        self.params = params if params is not None else AdrcParams()
        self.gauge_m = float(gauge_m)
        self.inner = MorinController(self.params.morin_params())
        self.ekf = DisturbanceEkf(self.params.ekf)
        self.reset()

    def reset(self) -> None:
        """Forget the reference point and the EKF state."""
        self.inner.reset()
        self.ekf.initialize((0.0, 0.0, 0.0))
        self._started = False
        #: The previous step's compensated command (v′, ω′) (the EKF's input with ekf_input = "commanded"; set by the
        #: first ``compute``, which only initialises the EKF).
        self._last_command: tuple[float, float] | None = None
        self._diag: dict[str, float] = {}

    def _run_ekf(self, observation: Observation, dt_s: float) -> None:
        if not self._started:
            self.ekf.initialize(observation.pose)
            self._started = True
            return
        if self.params.ekf_input == "measured":
            if observation.track_speeds_mps is None:
                raise ValueError("adrc: ekf_input='measured' needs observation.track_speeds_mps (sensor has none)")
            u = tracks_to_unicycle(*observation.track_speeds_mps, gauge_m=self.gauge_m)
        else:
            last = self._last_command
            assert last is not None  # every compute after the first has set it
            u = last
        self.ekf.advance(u, dt_s, observation.pose, observation.pose_is_new)

    def compute(self, observation: Observation, path: PathLike, dt_s: float) -> Command:
        """Compensated command U′ for one control step.

        Args:
            observation: Measurements; errors and C use ``observation.pose``.
            path: Reference path.
            dt_s: Control period [s].
        """
        p = self.params
        self._run_ekf(observation, dt_s)
        nominal = self.inner.compute(observation, path, dt_s)
        alpha_raw = self.ekf.alpha
        beta = self.ekf.beta
        a1, a2, a3 = (min(max(a, p.alpha_min), p.alpha_max) for a in alpha_raw)
        alpha = (a1, a2, a3)
        v_prime, omega_prime = compensate(nominal.speed_mps, nominal.yaw_rate_radps, float(observation.pose[2]),
                                          alpha, beta)
        v_prime = min(max(v_prime, -p.max_speed_mps), p.max_speed_mps)
        omega_prime = min(max(omega_prime, -p.max_yaw_rate_radps), p.max_yaw_rate_radps)
        self._last_command = (v_prime, omega_prime)

        self._diag = self.inner.diagnostics()  # already a fresh dict
        self._diag.update({
            "uncompensated_speed_mps": nominal.speed_mps,
            "uncompensated_yaw_rate_radps": nominal.yaw_rate_radps,
            "ekf_x_m": self.ekf.x.item(0),
            "ekf_y_m": self.ekf.x.item(1),
            "ekf_yaw_rad": self.ekf.x.item(2),
            "alpha_1": alpha_raw[0],
            "alpha_2": alpha_raw[1],
            "alpha_3": alpha_raw[2],
            "beta_1": beta[0],
            "beta_2": beta[1],
            "beta_3": beta[2],
            "alpha_1_clamped": alpha[0],
            "alpha_2_clamped": alpha[1],
            "alpha_3_clamped": alpha[2],
        })
        return Command(speed_mps=v_prime, yaw_rate_radps=omega_prime)

    def diagnostics(self) -> dict[str, float]:
        """Inner Morin diagnostics plus Morin's U, the EKF's pose (``ekf_x_m``, ``ekf_y_m``, ``ekf_yaw_rad``), α̂
        (raw and clamped) and β̂ of the last step."""
        return dict(self._diag)
