"""Time series of one closed-loop run, and the run's outcome.

A :class:`Trajectory` is a set of equally long, named numpy columns sampled at the control rate. Column names
carry their unit. The standard columns (always present) are listed in :data:`STANDARD_COLUMNS`; controller
diagnostics appear as ``diag_<key>`` (keys of :meth:`tracksim_controllers.types.Controller.diagnostics`, e.g.
``diag_icr_y_left_m``, ``diag_alpha_3``), and ``icr_fit_*`` columns hold the track ICRs fitted from the true
twist and belt speeds (NaN while |ω| is too small to define them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

STANDARD_COLUMNS: tuple[str, ...] = (
    "time_s",
    # ground truth
    "x_m", "y_m", "yaw_rad", "z_m", "quat_w", "quat_x", "quat_y", "quat_z",
    "v_x_mps", "v_y_mps", "omega_radps",
    "belt_v_left_mps", "belt_v_right_mps",
    # what the controller saw
    "meas_x_m", "meas_y_m", "meas_yaw_rad",
    # what it commanded
    "cmd_speed_mps", "cmd_yaw_rate_radps", "cmd_v_left_mps", "cmd_v_right_mps",
    # errors to the closest path point (metrics use these for every controller)
    "s_m", "cross_track_error_m", "heading_error_rad",
    # ICRs fitted from ground truth (NaN when undefined)
    "icr_fit_y_left_m", "icr_fit_y_right_m", "icr_fit_x_c_m",
)


@dataclass
class Trajectory:
    """Named, equally long columns at the control rate (see module docstring)."""

    columns: dict[str, npt.NDArray[np.float64]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        lengths = {len(v) for v in self.columns.values()}
        if len(lengths) > 1:
            raise ValueError(f"trajectory columns differ in length: {sorted(lengths)}")

    def __getitem__(self, name: str) -> npt.NDArray[np.float64]:
        return self.columns[name]

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    @property
    def names(self) -> list[str]:
        return list(self.columns)

    def diagnostics(self) -> dict[str, npt.NDArray[np.float64]]:
        """Controller diagnostic columns, keyed without the ``diag_`` prefix."""
        return {k[5:]: v for k, v in self.columns.items() if k.startswith("diag_")}


@dataclass
class RunResult:
    """Outcome of one run of one controller.

    Attributes:
        controller: Controller name (``morin``, ``adrc``, ``hbz``).
        run_index: 0-based index of the run within its cell.
        seed: Seed of this run's random generator (entropy of its ``SeedSequence``).
        status: ``"finished"`` (reached the end of the path), ``"timeout"``, ``"diverged"`` or ``"error"``.
        reason: Human-readable reason for a non-finished status ("" otherwise).
        trajectory: The time series up to where the run stopped.
        time_to_finish_s: Time at which the end of the path was reached [s], or None.
        terrain_updates: (time [s], vertex heights (nrow, ncol) [m]) of a terrain that deforms during the run,
            on the scene terrain's grid; the Rerun log draws them (``RerunLog.log_terrain_update``).
        contacts: (times (T,) [s], T contact-point arrays (n_i, 3) [m], T force arrays (n_i, 3) [N]) of the pad
            contacts, if the plant recorded them; drawn as arrows (``RerunLog.log_contacts``).
    """

    controller: str
    run_index: int
    seed: int
    status: str
    reason: str
    trajectory: Trajectory
    time_to_finish_s: float | None = None
    terrain_updates: list[tuple[float, npt.NDArray[np.float64]]] = field(default_factory=list)
    contacts: tuple[Any, Any, Any] | None = None

    @property
    def ok(self) -> bool:
        return self.status == "finished"
