"""Simulated navigation measurements: what the controllers and EKFs see instead of the true state.

Model: a navigation solution (GNSS/INS-like) samples the true pose (x, y, θ) at ``rate_hz`` with additive white
Gaussian noise (default σ of the paper's Table 8 R: 0.01 m, 0.01 m, 1°), delivers each sample ``latency_s`` after
it was taken, and loses a sample with probability ``dropout_probability``. A gyro gives the yaw rate at every
control step (with its own noise), and track encoders give the belt speeds (optionally noisy), or nothing. All
randomness comes from the generator handed in (one per run, from the scenario seed).

Field errors of a GNSS/INS (all off by default; on top of the white noise, drawn from a child of the run's
generator, ``Generator.spawn``, so the white-noise realisation does not change when they are switched on):

* **Time-correlated position error**, per horizontal axis a first-order Gauss–Markov process (Gelb, *Applied
  Optimal Estimation*, 1974, §3.8; Brown & Hwang, *Introduction to Random Signals and Applied Kalman Filtering*,
  4th ed., §2.9): ė = −e/τ + w, stationary σ = ``position_error_sigma_m``, correlation time τ =
  ``position_error_correlation_s``, autocorrelation σ² exp(−|Δt|/τ). Sampled exactly at the fix instants,
  e_{k+1} = φ e_k + σ √(1 − φ²) n_k with φ = exp(−Δt/τ), starting from the stationary distribution. Plausible
  range: standalone/SBAS GNSS 0.3–2 m with τ of minutes (multipath, ionosphere), RTK-fixed 0.01–0.03 m with τ of
  tens of seconds, RTK-float 0.1–0.5 m (receiver datasheets; Kaplan & Hegarty, *Understanding GPS/GNSS*, 3rd ed.,
  ch. 11) [unverified ranges]. The paper gives only R = diag(0.01 m, 0.01 m, 1°)² (Table 8), i.e. an RTK-class
  solution, so 0.01–0.1 m with τ = 10–120 s is the plausible band here.
* **Heading bias and drift**: a constant per-run offset b ~ N(0, ``heading_bias_sigma_rad``²) (antenna-baseline or
  INS alignment error) plus a Gauss–Markov drift of stationary σ ``heading_drift_sigma_rad`` and correlation time
  ``heading_drift_correlation_s`` (the aided INS heading wanders and is pulled back by GNSS). Plausible range:
  dual-antenna GNSS heading 0.1–0.3° per metre of baseline → 0.1–0.5° for a 1–2 m baseline; a tactical-grade INS
  aided by single-antenna GNSS 0.5–2° while driving slowly (datasheets) [unverified ranges].
* **Outages**: runs of lost fixes (trees, the vehicle's own mast, RTK re-fix). They start as a Poisson process of
  rate ``outage_rate_hz`` [1/s] and last an exponential time of mean ``outage_mean_duration_s``; during one no
  sample is delivered (the controllers hold the last pose, the EKFs predict). Plausible range in open sand:
  one outage every few minutes, 0.5–5 s long (reasoning: open sky, short masks) [estimate].
* **Heading error in turns** (gyro scale-factor error): the INS integrates the gyro, whose scale factor is off by
  a per-run k ~ N(0, ``heading_scale_error_sigma``²), so each turn adds k times the turned angle to the heading
  error; the GNSS aiding pulls it back, a first-order decay with ``heading_drift_correlation_s``:
  e ← φ e + k Δψ per fix (φ = exp(−Δt/τ), Δψ the true heading change since the last fix). Plausible range:
  k 0.001–0.01 (0.1–1 %; MEMS IMU datasheets: industrial grade 0.1–0.5 %, consumer up to 1–2 %) [estimate], so
  a 90° corner adds at most about 0.016 rad.
* **Latency** is ``latency_s`` above (0.02–0.1 s for a GNSS/INS over ROS, reasoning: 10–20 Hz solution plus
  transport).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Literal

import numpy as np

from tracksim.core.config import Boolean, Table, real
from tracksim.core.plant import PlantState
from tracksim_controllers.conventions import wrap_angle
from tracksim_controllers.types import Observation


class Sensors(Table):
    """The navigation sensor (``tracksim.core.sensors.NavSensor``): GNSS/INS-like pose samples, gyro, encoders."""

    rate_hz: real("(0, 1e4] Hz") = 50.0
    """Pose sample rate [Hz]; a faster control loop holds the last pose."""
    position_noise_m: real("[0, 100] m") = 0.01
    """σ of the x and y noise [m]."""
    yaw_noise_rad: real("[0, π] rad") = math.radians(1.0)
    """σ of the heading noise [rad]."""
    yaw_rate_noise_radps: real("[0, 10] rad/s") = 0.0
    """σ of the gyro noise [rad/s]."""
    latency_s: real("[0, 10] s") = 0.0
    """Delay from sampling to delivery [s]."""
    dropout_probability: real("[0, 1)") = 0.0
    """Probability that a pose sample is lost [-]."""
    track_speed_source: Literal["measured", "none"] = "measured"
    """"measured" (encoders report the actual belt speeds) or "none"."""
    track_speed_noise_mps: real("[0, 10] m/s") = 0.0
    """σ of the encoder noise [m/s]."""
    noise: Boolean = True
    """false makes every measurement exact (the paper's deterministic simulation)."""
    position_error_sigma_m: real("[0, 100] m") = 0.0
    """Stationary σ of the Gauss–Markov position error per axis [m] (0: off)."""
    position_error_correlation_s: real("(0, 1e5] s") = 60.0
    """Correlation time τ of the position error [s]."""
    heading_bias_sigma_rad: real("[0, π] rad") = 0.0
    """σ of the constant per-run heading bias [rad] (0: off)."""
    heading_drift_sigma_rad: real("[0, π] rad") = 0.0
    """Stationary σ of the Gauss–Markov heading drift [rad] (0: off)."""
    heading_drift_correlation_s: real("(0, 1e5] s") = 120.0
    """Correlation time of the heading drift [s]."""
    outage_rate_hz: real("[0, 100] Hz") = 0.0
    """Expected number of GNSS outages per second [1/s] (0: off)."""
    outage_mean_duration_s: real("(0, 1e4] s") = 1.0
    """Mean outage length [s]."""
    heading_scale_error_sigma: real("[0, 0.1]") = 0.0
    """σ of the per-run gyro scale-factor error k of the INS heading [-] (0: off): each turn adds k times the
    turned angle to the heading error, which the GNSS aiding pulls back with heading_drift_correlation_s."""

    @property
    def field_errors(self) -> bool:
        """Whether any of the GNSS/INS field errors (module docstring) is on."""
        return self.noise and (self.position_error_sigma_m > 0 or self.heading_bias_sigma_rad > 0
                               or self.heading_drift_sigma_rad > 0 or self.outage_rate_hz > 0
                               or self.heading_scale_error_sigma > 0)


class NavSensor:
    """Turns true plant states into :class:`tracksim_controllers.types.Observation` (see module docstring).

    Args:
        config: Sensor parameters.
        rng: Random generator of this run.
    """

    def __init__(self, config: Sensors, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._errors = _FieldErrors(config, rng.spawn(1)[0]) if config.field_errors else None
        self.reset()

    def reset(self) -> None:
        """Forget queued samples (and draw new field errors); the first ``observe`` call takes a sample."""
        self._next_sample_s = 0.0
        self._pending: deque[tuple[float, np.ndarray]] = deque()
        self._held_pose: np.ndarray | None = None
        if self._errors is not None:
            self._errors.reset()

    @property
    def field_error(self) -> np.ndarray:
        """Current field error (e_x [m], e_y [m], e_θ [rad]) of the navigation solution (zeros if off)."""
        return np.zeros(3) if self._errors is None else self._errors.error.copy()

    def _noisy(self, sigma: float) -> float:
        return float(self._rng.normal(0.0, sigma)) if self.config.noise and sigma > 0 else 0.0

    def _sample_pose(self, state: PlantState) -> np.ndarray:
        x, y, yaw = state.pose
        cfg = self.config
        if self._errors is not None:
            x, y, yaw = state.pose + self._errors.error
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
            lost = cfg.dropout_probability > 0 and self._rng.random() < cfg.dropout_probability
            if self._errors is not None:
                lost = self._errors.advance(1.0 / cfg.rate_hz, float(state.pose[2])) or lost
            if not lost:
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


class _FieldErrors:
    """The GNSS/INS field errors of the module docstring, advanced once per fix instant."""

    def __init__(self, config: Sensors, rng: np.random.Generator) -> None:
        self._cfg = config
        self._rng = rng
        self.error = np.zeros(3)

    def reset(self) -> None:
        cfg, rng = self._cfg, self._rng
        self._position = rng.normal(0.0, 1.0, size=2) * cfg.position_error_sigma_m
        self._bias = float(rng.normal(0.0, cfg.heading_bias_sigma_rad)) if cfg.heading_bias_sigma_rad > 0 else 0.0
        self._drift = float(rng.normal(0.0, cfg.heading_drift_sigma_rad)) if cfg.heading_drift_sigma_rad > 0 else 0.0
        self._outage_left_s = 0.0
        self._started = False
        # drawn last, and only when on, so that the other errors' realisations do not depend on it
        self._scale = float(rng.normal(0.0, cfg.heading_scale_error_sigma)) if cfg.heading_scale_error_sigma > 0 \
            else 0.0
        self._turn_error = 0.0
        self._last_yaw: float | None = None
        self._update_error()

    def _update_error(self) -> None:
        self.error = np.array([self._position[0], self._position[1], self._bias + self._drift + self._turn_error])

    def advance(self, dt_s: float, yaw_rad: float = 0.0) -> bool:
        """Move the errors to the next fix instant ``dt_s`` later, where the true heading is ``yaw_rad`` [rad] (the
        first call keeps the initial draw); return whether that fix is lost to an outage."""
        cfg, rng = self._cfg, self._rng
        if self._scale != 0.0:
            if self._last_yaw is not None:
                self._turn_error = (math.exp(-dt_s / cfg.heading_drift_correlation_s) * self._turn_error
                                    + self._scale * wrap_angle(yaw_rad - self._last_yaw))
            self._last_yaw = yaw_rad
            self._update_error()
        if self._started:
            if cfg.position_error_sigma_m > 0:
                self._position = _gauss_markov_step(self._position, cfg.position_error_sigma_m,
                                                    cfg.position_error_correlation_s, dt_s, rng.standard_normal(2))
            if cfg.heading_drift_sigma_rad > 0:
                self._drift = float(_gauss_markov_step(self._drift, cfg.heading_drift_sigma_rad,
                                                       cfg.heading_drift_correlation_s, dt_s, rng.standard_normal()))
            self._update_error()
        self._started = True
        if cfg.outage_rate_hz <= 0:
            return False
        if self._outage_left_s > 0:
            self._outage_left_s -= dt_s
            return True
        if rng.random() < -math.expm1(-cfg.outage_rate_hz * dt_s):
            self._outage_left_s = float(rng.exponential(cfg.outage_mean_duration_s)) - dt_s
            return True
        return False


def _gauss_markov_step(value, sigma: float, correlation_s: float, dt_s: float, white):  # noqa: ANN001, ANN202
    """Exact step of a first-order Gauss–Markov process of stationary σ ``sigma`` and correlation time
    ``correlation_s`` over ``dt_s`` (``white``: standard normal draw of the value's shape)."""
    phi = math.exp(-dt_s / correlation_s)
    return phi * value + sigma * math.sqrt(1.0 - phi * phi) * white
