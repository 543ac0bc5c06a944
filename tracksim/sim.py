"""The closed loop: plant → sensors → controller → track-speed split → plant.

The loop knows the plant only through :class:`tracksim.plant.Plant` (kinematic or MuJoCo) and the controller
only through :class:`controllers.types.Controller`. It runs at ``control_rate_hz``: each period it asks the sensor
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
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from controllers.conventions import icr_from_twist
from controllers.types import Controller, PathLike
from tracksim.paths import Path
from tracksim.plant import Plant, PlantDiverged, PlantState
from tracksim.sensors import NavSensor
from tracksim.trajectory import STANDARD_COLUMNS, RunResult, Trajectory


@dataclass(frozen=True, slots=True, kw_only=True)
class LoopConfig:
    """Closed-loop settings.

    Attributes:
        control_rate_hz: Controller and EKF rate [Hz] (gerona's HBZ ran at 50 Hz).
        timeout_s: Simulated time after which the run stops as ``timeout`` [s].
        finish_tolerance_m: The run finishes when the closest point is within this of the path end [m].
        max_cross_track_m: Farther than this from the path, the vehicle has lost it: ``diverged`` [m].
        projection_window_m: Forward search window of the closest-point projection [m].
    """

    control_rate_hz: float = 50.0
    timeout_s: float = 300.0
    finish_tolerance_m: float = 0.05
    max_cross_track_m: float = 10.0
    projection_window_m: float = 5.0

    def __post_init__(self) -> None:
        for key in ("control_rate_hz", "timeout_s", "finish_tolerance_m", "max_cross_track_m", "projection_window_m"):
            if not getattr(self, key) > 0:
                raise ValueError(f"{key}: {getattr(self, key)!r} must be > 0")

    @property
    def dt_s(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate_hz


class _Recorder:
    """Collects one tuple per control step; columns are built once at the end (cheap in the hot loop)."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, ...]] = []
        self.diag_keys: list[str] = []
        self.diag_rows: list[dict[str, float]] = []

    def trajectory(self) -> Trajectory:
        cols: dict[str, npt.NDArray[np.float64]] = {}
        data = np.array(self.rows, dtype=float).reshape(len(self.rows), len(_ROW_COLUMNS))
        for j, name in enumerate(_ROW_COLUMNS):
            cols[name] = data[:, j].copy()
        fit = np.array([_fit_icr(r) for r in self.rows], dtype=float).reshape(len(self.rows), 3)
        cols["icr_fit_y_left_m"], cols["icr_fit_y_right_m"], cols["icr_fit_x_c_m"] = fit.T.copy()
        keys = sorted({k for d in self.diag_rows for k in d})
        for key in keys:
            cols[f"diag_{key}"] = np.array([d.get(key, math.nan) for d in self.diag_rows], dtype=float)
        return Trajectory({name: cols[name] for name in STANDARD_COLUMNS} | {
            k: v for k, v in cols.items() if k.startswith("diag_")})


_ROW_COLUMNS = tuple(c for c in STANDARD_COLUMNS if not c.startswith("icr_fit_"))
_IDX = {name: j for j, name in enumerate(_ROW_COLUMNS)}


def _fit_icr(row: tuple[float, ...]) -> tuple[float, float, float]:
    y_l, y_r, x_c = icr_from_twist(
        row[_IDX["v_x_mps"]], row[_IDX["v_y_mps"]], row[_IDX["omega_radps"]],
        row[_IDX["belt_v_left_mps"]], row[_IDX["belt_v_right_mps"]], min_omega_radps=0.05)
    return (math.nan, math.nan, math.nan) if y_l is None else (y_l, y_r, x_c)


def run_closed_loop(
    plant: Plant,
    controller: Controller,
    path: PathLike | Path,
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
    dt = config.dt_s
    controller.reset()
    sensor.reset()
    state: PlantState = plant.reset(np.asarray(initial_pose, dtype=float))
    gauge = plant.gauge_m
    rec = _Recorder()
    s_hint = path.project_global(*state.pose[:2]) if isinstance(path, Path) else 0.0
    status, reason, finish_time = "timeout", f"timeout after {config.timeout_s:g} s", None
    n_steps = int(math.ceil(config.timeout_s / dt))
    try:
        for _ in range(n_steps):
            x, y, yaw = state.pose
            s, _, y_e, th_e = path.errors(x, y, yaw, s_hint, config.projection_window_m)
            s_hint = s
            obs = sensor.observe(state)
            cmd = controller.compute(obs, path, dt)
            v_left, v_right = cmd.track_speeds(gauge)
            q = state.quat_wxyz
            rec.rows.append((
                state.time_s, x, y, yaw, state.z_m, q[0], q[1], q[2], q[3], *state.twist, *state.belt_speeds_mps,
                *obs.pose, cmd.speed_mps, cmd.yaw_rate_radps, v_left, v_right, s, y_e, th_e,
            ))
            rec.diag_rows.append(controller.diagnostics())
            if path.length_m - s <= config.finish_tolerance_m:
                status, reason, finish_time = "finished", "", state.time_s
                break
            if abs(y_e) > config.max_cross_track_m or not math.isfinite(y_e):
                status, reason = "diverged", f"lost the path: |y_e| = {abs(y_e):.1f} m at t = {state.time_s:.2f} s"
                break
            if not (math.isfinite(v_left) and math.isfinite(v_right)):
                status, reason = "diverged", f"non-finite command at t = {state.time_s:.2f} s"
                break
            state = plant.step(v_left, v_right, dt)
    except PlantDiverged as exc:
        status, reason = "diverged", str(exc)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a bug or a numerical failure stops only this run
        status, reason = "error", f"{type(exc).__name__}: {exc}"
    return RunResult(
        controller=name, run_index=run_index, seed=seed, status=status, reason=reason,
        trajectory=rec.trajectory(), time_to_finish_s=finish_time,
    )
