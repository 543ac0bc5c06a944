"""Simulated navigation measurements: what the controllers and EKFs see instead of the true state.

Model: a navigation solution (GNSS/INS-like) samples the true pose (x, y, θ) at ``rate_hz`` with additive white
Gaussian noise (default σ of the paper's Table 8 R: 0.01 m, 0.01 m, 1°), delivers each sample ``latency_s`` after
it was taken, and loses a sample with probability ``dropout_probability``. A gyro gives the yaw rate at every
control step (with its own noise), and track encoders give the belt speeds (optionally noisy), or nothing. All
randomness comes from the generator handed in (one per run, from the scenario seed).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Literal

import numpy as np
from tracksim_controllers.conventions import wrap_angle
from tracksim_controllers.types import Observation

from tracksim.core.plant import PlantState


@dataclass(frozen=True, slots=True, kw_only=True)
class NavSensorConfig:
    """Navigation-sensor parameters.

    Attributes:
        rate_hz: Pose sample rate [Hz]; a control loop faster than this holds the last pose.
        position_noise_m: σ of the x and y noise [m].
        yaw_noise_rad: σ of the heading noise [rad].
        yaw_rate_noise_radps: σ of the gyro noise [rad/s].
        latency_s: Delay from sampling to delivery [s].
        dropout_probability: Probability that a pose sample is lost [-].
        track_speed_source: ``"measured"`` (encoders report the actual belt speeds) or ``"none"``.
        track_speed_noise_mps: σ of the encoder noise [m/s].
        noise: False makes every measurement exact (the paper's deterministic simulation).
    """

    rate_hz: float = 50.0
    position_noise_m: float = 0.01
    yaw_noise_rad: float = math.radians(1.0)
    yaw_rate_noise_radps: float = 0.0
    latency_s: float = 0.0
    dropout_probability: float = 0.0
    track_speed_source: Literal["measured", "none"] = "measured"
    track_speed_noise_mps: float = 0.0
    noise: bool = True

    def __post_init__(self) -> None:
        rules = {
            "rate_hz": (self.rate_hz > 0, "must be > 0"),
            "position_noise_m": (self.position_noise_m >= 0, "must be >= 0"),
            "yaw_noise_rad": (self.yaw_noise_rad >= 0, "must be >= 0"),
            "yaw_rate_noise_radps": (self.yaw_rate_noise_radps >= 0, "must be >= 0"),
            "latency_s": (self.latency_s >= 0, "must be >= 0"),
            "dropout_probability": (0 <= self.dropout_probability < 1, "must be in [0, 1)"),
            "track_speed_noise_mps": (self.track_speed_noise_mps >= 0, "must be >= 0"),
        }
        for key, (ok, rule) in rules.items():
            if not ok:
                raise ValueError(f"{key}: {getattr(self, key)!r} is out of range ({rule})")
        if self.track_speed_source not in ("measured", "none"):
            raise ValueError(f"track_speed_source: {self.track_speed_source!r} must be 'measured' or 'none'")


class NavSensor:
    """Turns true plant states into :class:`tracksim_controllers.types.Observation` (see module docstring).

    Args:
        config: Sensor parameters.
        rng: Random generator of this run.
    """

    def __init__(self, config: NavSensorConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self.reset()

    def reset(self) -> None:
        """Forget queued samples; the first ``observe`` call takes a sample."""
        self._next_sample_s = 0.0
        self._pending: deque[tuple[float, np.ndarray]] = deque()
        self._held_pose: np.ndarray | None = None

    def _noisy(self, sigma: float) -> float:
        return float(self._rng.normal(0.0, sigma)) if self.config.noise and sigma > 0 else 0.0

    def _sample_pose(self, state: PlantState) -> np.ndarray:
        x, y, yaw = state.pose
        cfg = self.config
        return np.array([
            x + self._noisy(cfg.position_noise_m),
            y + self._noisy(cfg.position_noise_m),
            wrap_angle(yaw + self._noisy(cfg.yaw_noise_rad)),
        ])

    def observe(self, state: PlantState) -> Observation:
        """Measurements available at ``state.time_s`` (call once per control step, time increasing)."""
        cfg = self.config
        t = state.time_s
        # Sample instants are a fixed grid; a tiny tolerance keeps float drift from skipping one.
        while t + 1e-9 >= self._next_sample_s:
            if not (cfg.dropout_probability > 0 and self._rng.random() < cfg.dropout_probability):
                self._pending.append((self._next_sample_s + cfg.latency_s, self._sample_pose(state)))
            self._next_sample_s += 1.0 / cfg.rate_hz
        fresh = False
        while self._pending and self._pending[0][0] <= t + 1e-9:
            self._held_pose = self._pending.popleft()[1]
            fresh = True
        if self._held_pose is None:
            # Nothing delivered yet (latency or a lost first sample): start from the first fix taken.
            self._held_pose = self._pending.popleft()[1] if self._pending else self._sample_pose(state)
            fresh = True
        tracks = None
        if cfg.track_speed_source == "measured":
            v_left, v_right = state.belt_speeds_mps
            tracks = (v_left + self._noisy(cfg.track_speed_noise_mps), v_right + self._noisy(cfg.track_speed_noise_mps))
        return Observation(
            time_s=t,
            pose=self._held_pose.copy(),
            pose_is_new=fresh,
            yaw_rate_radps=float(state.twist[2]) + self._noisy(cfg.yaw_rate_noise_radps),
            track_speeds_mps=tracks,
        )
