"""Drive imperfections of tracked vehicles: the belt speed a drive settles at is not exactly the commanded one.

Any plant's tracks can be driven through them: the MuJoCo vehicle's drive (``tracksim.physics.drive.TrackDrive``)
applies them before its lag, and :class:`WithDriveErrors` puts them in front of any other plant (the ICR kinematic
plant, whose belt speeds are the commands), so both plants meet the same drive-error model.

The imperfections (:class:`DriveErrors`, a scenario's ``[plant.drive_errors]`` table, taken as it is; off by
default; field variability, not a property of the vehicle):

* **Belt-speed tracking error**: per track, the speed the drive settles at is (1 + g_i) times the command, g_i a
  first-order Gauss–Markov process (stationary σ ``gain_error_sigma``, correlation time ``gain_error_correlation_s``,
  stepped exactly every update, starting from its stationary distribution; left and right independent). Causes:
  the effective sprocket radius changes with track tension, sag and grouser engagement, and a speed loop closed
  on the motor, not the belt, does not see it. Plausible range σ 0.005–0.03 (reasoning: a 1–3 % effective-radius
  change of a rubber track; left/right mismatch of the same order), correlation 5–60 s (tension and soil change
  over metres to tens of metres) [estimate].
* **Dead band**: a command with |u| < ``dead_band_mps`` gives zero belt speed (static friction of motor and
  gearbox, controller threshold); above it the command is tracked. Plausible 0.02–0.1 m/s, 0.5–2 % of the
  5.56 m/s top speed (reasoning: typical motor-controller deadbands of 1–2 % of full scale) [estimate].

Randomness only from the generator handed in (one per run).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from tracksim.core.config import Table, real
from tracksim.core.plant import Plant, PlantState

__all__ = ["DriveErrors", "DriveImperfections", "WithDriveErrors"]


class DriveErrors(Table):
    """Drive imperfections of each track (``tracksim.core.drive_errors``): the belt speed is not exactly the
    commanded one.

    Plausible for a hydraulic or electric track drive under speed control (reasoning in the module's docstring):
    gain error σ 0.005–0.03 with a correlation time of seconds to a minute, dead band 0.02–0.1 m/s.
    """

    gain_error_sigma: real("[0, 0.5]") = 0.0
    """Stationary σ of each track's multiplicative belt-speed error g_i (a Gauss–Markov process) [-]; 0 = off."""
    gain_error_correlation_s: real("(0, 1e5] s") = 20.0
    """Correlation time of g_i [s]."""
    dead_band_mps: real("[0, 1] m/s") = 0.0
    """Belt-speed commands below this magnitude give zero belt speed [m/s]; 0 = off."""

    @property
    def active(self) -> bool:
        """Whether any imperfection is on."""
        return self.gain_error_sigma > 0.0 or self.dead_band_mps > 0.0


class DriveImperfections:
    """The drive imperfections of both tracks (:class:`DriveErrors`, module docstring): the Gauss–Markov gain errors,
    stepped exactly over any interval, and the dead band, applied to a command. Shared by :class:`TrackDrive` and
    :class:`WithDriveErrors`.

    Args:
        errors: The imperfections.
        rng: Generator of the gain errors (required if ``errors.gain_error_sigma`` > 0).
    """

    def __init__(self, errors: DriveErrors, rng: np.random.Generator | None) -> None:
        if errors.gain_error_sigma > 0.0 and rng is None:
            raise ValueError("rng: None is invalid with gain_error_sigma > 0 (must be a numpy.random.Generator)")
        self.errors = errors
        self._rng = rng
        self._gain_error = np.zeros(2)

    @property
    def gain_error(self) -> tuple[float, float]:
        """Current multiplicative belt-speed errors (g_L, g_R) [-]."""
        return float(self._gain_error[0]), float(self._gain_error[1])

    def reset(self) -> None:
        """Draw new gain errors from their stationary distribution."""
        if self.errors.gain_error_sigma > 0.0:
            self._gain_error = self._rng.standard_normal(2) * self.errors.gain_error_sigma  # type: ignore[union-attr]

    def advance(self, dt_s: float) -> None:
        """Step the gain errors by ``dt_s`` [s] (exact discretisation of the Gauss–Markov process)."""
        errors = self.errors
        if errors.gain_error_sigma > 0.0 and dt_s > 0.0:
            phi = math.exp(-dt_s / errors.gain_error_correlation_s)
            self._gain_error = (phi * self._gain_error + errors.gain_error_sigma * math.sqrt(1.0 - phi * phi)
                                * self._rng.standard_normal(2))  # type: ignore[union-attr]

    def apply(self, side: int, cmd_mps: float) -> float:
        """The speed the drive of track ``side`` (0 left, 1 right) settles at under the command ``cmd_mps`` [m/s]."""
        return 0.0 if abs(cmd_mps) < self.errors.dead_band_mps else cmd_mps * (1.0 + self._gain_error[side])


class WithDriveErrors:
    """A plant driven through the drive imperfections (implements :class:`tracksim.core.plant.Plant`): each
    belt-speed command goes through the dead band and the gain error (:class:`DriveImperfections`) before it reaches
    ``plant``, whose belt speeds (the "measured track speeds" of the EKFs) are then the erroneous ones. Gives the
    kinematic plant, whose belts are the commands, the same drive-error model as the MuJoCo vehicle's drive.

    Args:
        plant: The plant driven.
        errors: The imperfections.
        rng: Generator of the gain errors (required if ``errors.gain_error_sigma`` > 0).
    """

    def __init__(self, plant: Plant, errors: DriveErrors, rng: np.random.Generator | None) -> None:
        self.plant = plant
        self.imperfections = DriveImperfections(errors, rng)

    @property
    def gauge_m(self) -> float:
        return float(self.plant.gauge_m)

    def reset(self, pose: npt.NDArray[np.float64]) -> PlantState:
        self.imperfections.reset()
        return self.plant.reset(pose)

    def step(self, v_left_mps: float, v_right_mps: float, duration_s: float) -> PlantState:
        self.imperfections.advance(duration_s)
        if not (math.isfinite(v_left_mps) and math.isfinite(v_right_mps)):
            return self.plant.step(v_left_mps, v_right_mps, duration_s)   # the plant reports the divergence
        return self.plant.step(self.imperfections.apply(0, v_left_mps), self.imperfections.apply(1, v_right_mps),
                               duration_s)

    def state(self) -> PlantState:
        return self.plant.state()
