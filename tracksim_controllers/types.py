"""What controllers see and what they return.

Controllers see only :class:`Observation` (simulated navigation measurements and, optionally, measured belt
speeds), never the plant's true state. They return a :class:`Command` (v, ω), which the closed loop distributes
to the tracks with :func:`tracksim_controllers.conventions.unicycle_to_tracks`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from tracksim_controllers.conventions import PAPER_GAUGE_M, unicycle_to_tracks

#: Which track speeds an EKF is fed: the commanded ones or the encoders' measured ones.
EkfInput = Literal["commanded", "measured"]


class InvalidParameter(ValueError):
    """A controller or estimator parameter is outside its valid range.

    Attributes:
        key: The flat parameter key (``k2``, ``ekf_q_icr_std_m``), or "" if the problem is not one key's.
        value: The offending value.
        rule: What is allowed, e.g. ``must be in (0, inf)``.
    """

    def __init__(self, message: str, *, key: str = "", value: object = None, rule: str = "") -> None:
        super().__init__(message)
        self.key = key
        self.value = value
        self.rule = rule or message


@dataclass(frozen=True, slots=True)
class Observation:
    """One control step's measurements.

    Attributes:
        time_s: Controller time [s].
        pose: Latest navigation pose (x [m], y [m], yaw [rad]), held between samples. Shape (3,).
        pose_is_new: True when ``pose`` arrived since the previous control step (EKFs update only then).
        yaw_rate_radps: Latest measured yaw rate [rad/s].
        track_speeds_mps: Measured belt speeds (v_L, v_R) [m/s], or None if the vehicle has no encoders.
    """

    time_s: float
    pose: npt.NDArray[np.float64]
    pose_is_new: bool
    yaw_rate_radps: float
    track_speeds_mps: tuple[float, float] | None = None


@dataclass(frozen=True, slots=True)
class Command:
    """Unicycle command: speed v [m/s] and yaw rate ω [rad/s]."""

    speed_mps: float
    yaw_rate_radps: float

    def track_speeds(self, gauge_m: float = PAPER_GAUGE_M) -> tuple[float, float]:
        """(v_L, v_R) [m/s] with the paper's ideal split (§2.1)."""
        return unicycle_to_tracks(self.speed_mps, self.yaw_rate_radps, gauge_m)


@runtime_checkable
class PathLike(Protocol):
    """A reference path parameterised by arc length s [m] (implemented by :class:`tracksim.core.paths.Course`)."""

    @property
    def length_m(self) -> float: ...

    def pose_at(self, s_m: float) -> tuple[float, float, float]:
        """(x [m], y [m], tangent angle [rad]) at arc length ``s_m`` (clamped to [0, length])."""
        ...

    def curvature_at(self, s_m: float) -> float:
        """Signed curvature [1/m] at arc length ``s_m`` (> 0 turns left; paper eq. 11)."""
        ...

    def project(self, x_m: float, y_m: float, s_hint_m: float, window_m: float) -> float:
        """Arc length [m] of the closest path point, searched in [s_hint − window/4, s_hint + window]."""
        ...


def start_arc_length(path: PathLike, x_m: float, y_m: float, window_m: float = 5.0) -> float:
    """Arc length [m] of a vehicle at the start of a run: the closest point of the first ``window_m`` of the path,
    unless a point elsewhere is closer by more than ``window_m``/4 (a vehicle placed along the path).

    On a closed path (start = end), and where a figure eight passes its start again, the closest point of the whole
    path may lie at the end or on the other leg; the run still starts at s ≈ 0, and a vehicle up to ``window_m``/4
    behind the start point is behind it (the reach of ``project``'s backward search), not at the end.
    """
    s_start = path.project(x_m, y_m, 0.0, window_m)
    s_any = path.project(x_m, y_m, 0.0, path.length_m)  # searched over [−L/4, L]: the whole path
    if s_any == s_start:
        return s_start
    x_start, y_start, _ = path.pose_at(s_start)
    x_any, y_any, _ = path.pose_at(s_any)
    d_start, d_any = math.hypot(x_m - x_start, y_m - y_start), math.hypot(x_m - x_any, y_m - y_any)
    return s_start if d_start <= d_any + 0.25 * window_m else s_any


class Controller(Protocol):
    """A path-following controller: ``reset()`` then ``compute()`` once per control step."""

    name: str

    def reset(self) -> None:
        """Forget all internal state (reference point, filters); the next ``compute`` starts afresh."""
        ...

    def compute(self, observation: Observation, path: PathLike, dt_s: float) -> Command:
        """Command for this control step from the measurements and the path; ``dt_s`` is the control period [s]."""
        ...

    def diagnostics(self) -> dict[str, float]:
        """Internal signals for logging (reference arc length, EKF estimates, nominal command...). SI units.
        Optional: the closed loop records nothing extra for a controller without it."""
        ...
