"""The closed loop: plant → sensors → controller → track-speed split → plant.

The loop knows the plant only through :class:`tracksim.core.plant.Plant` (kinematic or MuJoCo) and the controller
only through :class:`tracksim_controllers.types.Controller`.
It runs at ``control_rate_hz``: each period it asks the sensor
for the measurements available now, asks the controller for (v, ω), distributes them to the tracks with the
ideal split v_L = v − ωL/2, v_R = v + ωL/2 (paper §2.1) and holds them on the plant for one period. Ground truth is
recorded beside the measurements but never reaches the controller.

Stop conditions: the closest path point reaches the end of the path (``finished``), ``timeout_s`` elapses
(``timeout``), the plant diverges or the vehicle is farther than ``max_cross_track_m`` from the path
(``diverged``), or the controller raises (``error``). None of these raise: the partial trajectory is returned.
KeyboardInterrupt is let through.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from tracksim.core.analysis import icr_per_sample
from tracksim.core.paths import Course
from tracksim.core.plant import Plant, PlantDiverged, PlantState
from tracksim.core.sensors import NavSensor
from tracksim.core.trajectory import STANDARD_COLUMNS, RunResult, Trajectory
from tracksim_controllers.types import Command, Controller, Observation


@dataclass(frozen=True, slots=True, kw_only=True)
class LoopConfig:
    """Closed-loop settings.

    Attributes:
        control_rate_hz: Controller and EKF rate [Hz] (gerona's HBZ ran at 50 Hz).
        timeout_s: Simulated time after which the run stops as ``timeout`` [s].
        finish_tolerance_m: The run finishes when the closest point is within this of the path end [m].
        max_cross_track_m: Farther than this from the path, the vehicle has lost it: ``diverged`` [m].
        projection_window_m: Forward search window of the closest-point projection [m].
        record_contacts: Keep the pad contact forces every :data:`CONTACT_LOG_PERIOD_S` for the recording
            (``RunResult.contacts``), from a plant that offers them (``pad_contact_forces``).
    """

    control_rate_hz: float = 50.0
    timeout_s: float = 300.0
    finish_tolerance_m: float = 0.05
    max_cross_track_m: float = 10.0
    projection_window_m: float = 5.0
    record_contacts: bool = False

    def __post_init__(self) -> None:
        for key in ("control_rate_hz", "timeout_s", "finish_tolerance_m", "max_cross_track_m", "projection_window_m"):
            if not getattr(self, key) > 0:
                raise ValueError(f"{key}: {getattr(self, key)!r} must be > 0")

    @property
    def dt_s(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate_hz


class _Recorder:
    """Collects one tuple per control step; columns are built once at the end (cheap in the hot loop).

    A row's fields are named in :attr:`ROW_COLUMNS`, next to :meth:`record` which writes them in that order; the
    trajectory is assembled by name, so the order of :data:`tracksim.core.trajectory.STANDARD_COLUMNS` (the order of
    the output files) is free.
    """

    ROW_COLUMNS: tuple[str, ...] = (
        "time_s", "x_m", "y_m", "yaw_rad", "z_m", "quat_w", "quat_x", "quat_y", "quat_z",
        "v_x_mps", "v_y_mps", "omega_radps", "belt_v_left_mps", "belt_v_right_mps",
        "meas_x_m", "meas_y_m", "meas_yaw_rad",
        "cmd_speed_mps", "cmd_yaw_rate_radps", "cmd_v_left_mps", "cmd_v_right_mps",
        "s_m", "cross_track_error_m", "heading_error_rad",
    )

    def __init__(self) -> None:
        self.rows: list[tuple[float, ...]] = []
        self.diag_rows: list[dict[str, float]] = []

    def record(self, state: PlantState, measured_pose: npt.NDArray[np.float64],
               command: tuple[float, float, float, float], errors: tuple[float, float, float],
               diagnostics: dict[str, float] | None) -> None:
        """One row: the true state, the measured pose, the command (v [m/s], ω [rad/s], v_L, v_R [m/s]) and the
        errors (s [m], y_e [m], θ_e [rad]) to the closest path point, in the order of :attr:`ROW_COLUMNS`."""
        x, y, yaw = state.pose
        q = state.quat_wxyz
        self.rows.append((state.time_s, x, y, yaw, state.z_m, q[0], q[1], q[2], q[3], *state.twist,
                          *state.belt_speeds_mps, *measured_pose, *command, *errors))
        self.diag_rows.append(diagnostics or {})

    def trajectory(self) -> Trajectory:
        data = np.array(self.rows, dtype=float).reshape(len(self.rows), len(self.ROW_COLUMNS))
        cols = {name: data[:, j].copy() for j, name in enumerate(self.ROW_COLUMNS)}
        cols["icr_fit_y_left_m"], cols["icr_fit_y_right_m"], cols["icr_fit_x_c_m"] = icr_per_sample(cols)
        keys = sorted(set().union(*self.diag_rows))
        cols |= {f"diag_{key}": column for key, column in zip(keys, _diag_columns(self.diag_rows, keys), strict=True)}
        return Trajectory({name: cols[name] for name in STANDARD_COLUMNS} | {
            k: v for k, v in cols.items() if k.startswith("diag_")})


def _diag_columns(rows: list[dict[str, float]], keys: list[str]) -> list[np.ndarray]:
    """One float column per key over the diagnostic dicts (NaN where a step lacks the key)."""
    if not keys:
        return []
    try:
        # Usual case, every step reports every key: one pass over the rows instead of one per key.
        getter = operator.itemgetter(*keys)
        table = np.array([getter(d) for d in rows], dtype=float).reshape(len(rows), len(keys))
    except KeyError:
        return [np.array([d.get(key, math.nan) for d in rows], dtype=float) for key in keys]
    return [table[:, j].copy() for j in range(len(keys))]


def _row_errors(path: Course, state: PlantState, s_hint: float, window: float) -> tuple[float, float, float]:
    x, y, yaw = state.pose
    s, _, y_e, th_e = path.errors(x, y, yaw, s_hint, window)
    return s, y_e, th_e


#: Period of the deformed-terrain snapshots a run keeps for the recording [s] (simulated time).
TERRAIN_LOG_PERIOD_S = 1.0
#: Period of the pad contact-force samples a run keeps when asked to (``LoopConfig.record_contacts``) [s].
CONTACT_LOG_PERIOD_S = 0.1


class ClosedLoop:
    """One run of the closed loop, one control step at a time: the per-step code of :func:`run_closed_loop` and of
    the Gymnasium environment (:mod:`tracksim.envs`), which differ only in who computes the command.

    After construction (and after each :meth:`apply`), :attr:`state` is the true state at the start of the next
    control step, :attr:`observation` what the sensor delivers then and :attr:`errors` = (s [m], y_e [m], θ_e [rad])
    to the closest path point. :meth:`apply` records that step's row with the command, checks the stop
    conditions at that state (see the module docstring), and unless the run stops holds the command on the plant
    for one control period. :attr:`status` is ``None`` while the run goes on.

    Args:
        plant: The vehicle (reset here to ``initial_pose``).
        path: The course.
        sensor: Navigation sensor (reset here).
        initial_pose: (x [m], y [m], yaw [rad]).
        config: Loop settings.
    """

    def __init__(self, plant: Plant, path: Course, sensor: NavSensor, initial_pose: npt.ArrayLike,
                 config: LoopConfig = LoopConfig()) -> None:
        self.plant, self.path, self.sensor, self.config = plant, path, sensor, config
        self.dt_s = config.dt_s
        self.gauge_m = plant.gauge_m
        self.max_steps = int(math.ceil(config.timeout_s / self.dt_s))
        self.steps = 0
        self.status: str | None = None
        self.reason = ""
        self.finish_time_s: float | None = None
        self._rec = _Recorder()
        self.terrain_updates: list[tuple[float, npt.NDArray[np.float64]]] = []
        # A plant on deformable soil offers its deformed heights (on the scene terrain's grid); logged about once
        # per simulated second (TERRAIN_LOG_PERIOD_S) for the recording.
        self._terrain_heights = getattr(plant, "terrain_heights_m", None)
        self._next_terrain_log_s = TERRAIN_LOG_PERIOD_S
        self._contact_forces = getattr(plant, "pad_contact_forces", None) if config.record_contacts else None
        self._contacts: tuple[list[float], list[npt.NDArray[np.float64]], list[npt.NDArray[np.float64]]] = \
            ([], [], [])
        self._next_contact_log_s = 0.0
        sensor.reset()
        self.state: PlantState = plant.reset(np.asarray(initial_pose, dtype=float))
        self._log_plant()
        x_m, y_m = self.state.pose[:2]
        self._s_hint = path.project_start(float(x_m), float(y_m), config.projection_window_m)
        self._observe()

    def _observe(self) -> None:
        self.errors = _row_errors(self.path, self.state, self._s_hint, self.config.projection_window_m)
        self._s_hint = self.errors[0]
        self.observation: Observation = self.sensor.observe(self.state)

    def ends_here(self) -> bool:
        """Whether the current state ends the run (finished or lost the path) whatever the command."""
        return self._end_at(self.errors[0], self.errors[1]) is not None

    def _end_at(self, s: float, y_e: float) -> str | None:
        """``"finished"`` or ``"lost"`` if the errors (s [m], y_e [m]) of a state end the run, else None."""
        if self.path.length_m - s <= self.config.finish_tolerance_m:
            return "finished"
        if abs(y_e) > self.config.max_cross_track_m or not math.isfinite(y_e):
            return "lost"
        return None

    def apply(self, command: Command | None, diagnostics: dict[str, float] | None = None) -> None:
        """Record the current step with ``command`` (None: no command, NaN in the row), check the stop
        conditions, and unless the run stops step the plant one control period and observe.

        Raises:
            RuntimeError: the run has already stopped.
        """
        if self.status is not None:
            raise RuntimeError(f"the run has stopped ({self.status})")
        state, (s, y_e, th_e), obs = self.state, self.errors, self.observation
        if command is None:
            speed = yaw_rate = v_left = v_right = math.nan
        else:
            speed, yaw_rate = command.speed_mps, command.yaw_rate_radps
            v_left, v_right = command.track_speeds(self.gauge_m)
        self._rec.record(state, obs.pose, (speed, yaw_rate, v_left, v_right), (s, y_e, th_e), diagnostics)
        end = self._end_at(s, y_e)
        if end == "finished":
            self.status, self.finish_time_s = "finished", state.time_s
        elif end == "lost":
            self.status = "diverged"
            self.reason = (f"lost the path: cross-track error {abs(y_e):.1f} m > max "
                           f"{self.config.max_cross_track_m:.1f} m at t = {state.time_s:.1f} s, "
                           f"s = {s:.1f} m of {self.path.length_m:.1f} m")
        elif not (math.isfinite(v_left) and math.isfinite(v_right)):
            self.status, self.reason = "diverged", f"non-finite command at t = {state.time_s:.2f} s"
        else:
            try:
                self.state = self.plant.step(v_left, v_right, self.dt_s)
            except PlantDiverged as exc:
                self.status, self.reason = "diverged", str(exc)
                return
            self.steps += 1
            self._log_plant()
            if self.steps >= self.max_steps:
                self.status, self.reason = "timeout", f"timeout after {self.config.timeout_s:g} s"
            else:
                self._observe()

    def _log_plant(self) -> None:
        """Keep the deformed terrain (at the start, where the soil may already carry ruts, then about every
        TERRAIN_LOG_PERIOD_S) and the contact forces (every CONTACT_LOG_PERIOD_S) for the recording."""
        t = self.state.time_s
        if self._terrain_heights is not None and (t >= self._next_terrain_log_s or self.steps == 0):
            if self.steps:
                self._next_terrain_log_s += TERRAIN_LOG_PERIOD_S
            heights = self._terrain_heights()
            if heights is not None:
                self.terrain_updates.append((t, heights))
        if self._contact_forces is not None and t >= self._next_contact_log_s - 1e-9:
            self._next_contact_log_s += CONTACT_LOG_PERIOD_S
            points, forces = self._contact_forces()
            times, all_points, all_forces = self._contacts
            times.append(t)
            all_points.append(points)
            all_forces.append(forces)

    def fail(self, exc: Exception) -> None:
        """End the run as ``error`` (a controller or plant raised)."""
        self.status, self.reason = "error", f"{type(exc).__name__}: {exc}"

    def result(self, controller: str, run_index: int = 0, seed: int = 0) -> RunResult:
        """The run so far as a :class:`RunResult` (status ``timeout`` if it has not stopped)."""
        status = self.status or "timeout"
        reason = self.reason if self.status else f"stopped after {self.steps * self.dt_s:g} s"
        return RunResult(controller=controller, run_index=run_index, seed=seed, status=status, reason=reason,
                         trajectory=self._rec.trajectory(), time_to_finish_s=self.finish_time_s,
                         terrain_updates=list(self.terrain_updates),
                         contacts=(np.array(self._contacts[0]), list(self._contacts[1]), list(self._contacts[2]))
                         if self._contact_forces is not None else None)


def run_closed_loop(
    plant: Plant,
    controller: Controller,
    path: Course,
    sensor: NavSensor,
    initial_pose: npt.ArrayLike,
    config: LoopConfig = LoopConfig(),
    *,
    run_index: int = 0,
    seed: int = 0,
    controller_name: str | None = None,
) -> RunResult:
    """Run one controller on one plant along ``path`` from ``initial_pose`` = (x [m], y [m], yaw [rad]).

    Returns:
        The run's :class:`RunResult`; its trajectory holds one row per control step (the state at the start of
        the step and the command applied during it).
    """
    name = controller_name or getattr(controller, "name", type(controller).__name__)
    controller.reset()
    loop = ClosedLoop(plant, path, sensor, initial_pose, config)
    try:
        # Bound methods hoisted out of the per-step loop (attribute look-ups are a visible share of it).
        # diagnostics() is optional for a plug-in controller: without it nothing extra is recorded.
        compute, apply, dt = controller.compute, loop.apply, loop.dt_s
        diagnostics = getattr(controller, "diagnostics", dict)
        while loop.status is None:
            apply(compute(loop.observation, path, dt), diagnostics())
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a bug or a numerical failure stops only this run
        loop.fail(exc)
    return loop.result(name, run_index, seed)
