"""The closed loop: stop conditions, isolation of failures, what the controller sees."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracksim.core.kinematic import KinematicPlant
from tracksim.core.paths import Course
from tracksim.core.plant import PlantDiverged
from tracksim.core.sensors import NavSensor, Sensors
from tracksim.core.sim import LoopConfig, run_closed_loop
from tracksim_controllers.types import Command, Observation


class _PurePursuitStub:
    """A minimal controller for exercising the loop (not one of the paper's)."""

    name = "stub"

    def __init__(self, speed=2.0, fail_at_s=None):
        self.speed, self.fail_at_s, self.seen = speed, fail_at_s, []

    def reset(self):
        self.seen = []

    def compute(self, observation: Observation, path, dt_s):
        self.seen.append(observation)
        if self.fail_at_s is not None and observation.time_s >= self.fail_at_s:
            raise ZeroDivisionError("boom")
        x, y, yaw = observation.pose
        s = path.project(x, y, 0.0, 100.0)
        tx, ty, _ = path.pose_at(s + 2.0)
        alpha = math.atan2(ty - y, tx - x) - yaw
        return Command(self.speed, 2 * self.speed * math.sin(alpha) / 2.0)

    def diagnostics(self):
        return {"ref_s_m": 1.0}


_SHORT = LoopConfig(timeout_s=30.0)


def _loop(controller, plant=None, path=None, pose=(0.0, 1.0, 0.0), cfg=_SHORT, noise=False):
    sensor = NavSensor(Sensors(noise=noise), np.random.default_rng(0))
    return run_closed_loop(plant or KinematicPlant(), controller, path or Course.straight(20.0), sensor, pose, cfg)


def test_finishes_at_the_end_of_the_path_with_full_columns():
    res = _loop(_PurePursuitStub())
    assert res.status == "finished" and res.ok
    traj = res.trajectory
    assert traj["s_m"][-1] == pytest.approx(20.0, abs=0.1)
    assert res.time_to_finish_s == pytest.approx(traj["time_s"][-1])
    assert np.all(np.diff(traj["time_s"]) == pytest.approx(0.02))
    assert "diag_ref_s_m" in traj
    # Columns are consistent: the track split of the command, and y_e starts at the initial offset.
    assert traj["cmd_v_left_mps"] == pytest.approx(traj["cmd_speed_mps"] - traj["cmd_yaw_rate_radps"])
    assert traj["cross_track_error_m"][0] == pytest.approx(1.0)


def test_timeout_when_the_vehicle_does_not_move():
    res = _loop(_PurePursuitStub(speed=0.0), cfg=LoopConfig(timeout_s=1.0))
    assert res.status == "timeout" and res.time_to_finish_s is None
    assert len(res.trajectory) == 50


def test_controller_exception_stops_only_that_run():
    res = _loop(_PurePursuitStub(fail_at_s=1.0))
    assert res.status == "error" and "ZeroDivisionError" in res.reason
    assert res.trajectory["time_s"][-1] == pytest.approx(0.98)
    assert _loop(_PurePursuitStub()).ok


class _ExplodingPlant(KinematicPlant):
    def step(self, v_left_mps, v_right_mps, duration_s):
        if self.state().time_s > 0.5:
            raise PlantDiverged("rolled over (roll 75 deg)")
        return super().step(v_left_mps, v_right_mps, duration_s)


def test_plant_divergence_is_reported_with_reason():
    res = _loop(_PurePursuitStub(), plant=_ExplodingPlant())
    assert res.status == "diverged" and "rolled over" in res.reason


def test_losing_the_path_is_a_divergence():
    res = _loop(_PurePursuitStub(), pose=(0.0, 0.0, math.pi / 2), cfg=LoopConfig(max_cross_track_m=0.5))
    assert res.status == "diverged" and "lost the path" in res.reason


def test_controller_sees_measurements_not_truth():
    ctrl = _PurePursuitStub()
    res = _loop(ctrl, noise=True)
    meas = np.array([o.pose for o in ctrl.seen])
    truth = np.column_stack([res.trajectory["x_m"], res.trajectory["y_m"]])
    err = meas[:, :2] - truth
    assert 0.005 < err.std() < 0.02  # σ = 0.01 m of Table 8
    assert np.array_equal(meas[:, 0], res.trajectory["meas_x_m"])


class _LoggingStub(_PurePursuitStub):
    """The stub, keeping what it returned (the loop records it beside what it saw)."""

    def compute(self, observation, path, dt_s):
        command = super().compute(observation, path, dt_s)
        self.commands.append((command.speed_mps, command.yaw_rate_radps))
        return command

    def reset(self):
        super().reset()
        self.commands = []


def test_every_recorded_column_holds_what_it_names():
    """Each column against an independent source: the controller's own log (time, measurement, command), the
    kinematic plant's closed forms (belt speeds = the previous step's track split, flat ground, yaw quaternion), the
    track split and the inverse ICR kinematics. A field written into the wrong position of the row fails here."""
    from tracksim.core.trajectory import STANDARD_COLUMNS
    from tracksim_controllers.conventions import icr_from_twist

    ctrl = _LoggingStub()
    plant = KinematicPlant()
    traj = _loop(ctrl, plant=plant, path=Course.circle(8.0), pose=(0.0, 0.5, 0.0)).trajectory
    assert sorted(traj.names[: len(STANDARD_COLUMNS)]) == sorted(STANDARD_COLUMNS)
    seen = np.array([(o.time_s, *o.pose) for o in ctrl.seen])
    assert np.array_equal(traj["time_s"], seen[:, 0])
    for j, name in enumerate(("meas_x_m", "meas_y_m", "meas_yaw_rad"), start=1):
        assert np.array_equal(traj[name], seen[:, j])  # noise off: also the true pose
        assert traj[name] == pytest.approx(traj[("x_m", "y_m", "yaw_rad")[j - 1]])
    commands = np.array(ctrl.commands)
    assert np.array_equal(traj["cmd_speed_mps"], commands[:, 0])
    assert np.array_equal(traj["cmd_yaw_rate_radps"], commands[:, 1])
    half_gauge = plant.gauge_m / 2
    assert traj["cmd_v_right_mps"] == pytest.approx(commands[:, 0] + commands[:, 1] * half_gauge)
    assert traj["cmd_v_left_mps"] == pytest.approx(commands[:, 0] - commands[:, 1] * half_gauge)
    assert np.array_equal(traj["belt_v_left_mps"][1:], traj["cmd_v_left_mps"][:-1])
    assert np.array_equal(traj["belt_v_right_mps"][1:], traj["cmd_v_right_mps"][:-1])
    assert np.all(traj["z_m"] == 0.0) and np.all(traj["quat_x"] == 0.0) and np.all(traj["quat_y"] == 0.0)
    assert traj["quat_w"] == pytest.approx(np.cos(traj["yaw_rad"] / 2))
    assert traj["quat_z"] == pytest.approx(np.sin(traj["yaw_rad"] / 2))
    speed = np.hypot(np.diff(traj["x_m"]), np.diff(traj["y_m"])) / 0.02
    assert speed[5:] == pytest.approx(np.hypot(traj["v_x_mps"], traj["v_y_mps"])[6:], rel=1e-3)
    yaw_rate = np.diff(np.unwrap(traj["yaw_rad"])) / 0.02
    assert yaw_rate[5:] == pytest.approx(traj["omega_radps"][6:], rel=1e-6, abs=1e-9)
    assert np.all(np.diff(traj["s_m"]) > 0) and abs(traj["cross_track_error_m"][0]) == pytest.approx(0.5, abs=1e-4)
    turning = np.abs(traj["omega_radps"]) >= 0.05
    assert turning.sum() > len(traj) // 2
    for i in np.flatnonzero(turning):
        expected = icr_from_twist(traj["v_x_mps"][i], traj["v_y_mps"][i], traj["omega_radps"][i],
                                  traj["belt_v_left_mps"][i], traj["belt_v_right_mps"][i])
        assert (traj["icr_fit_y_left_m"][i], traj["icr_fit_y_right_m"][i], traj["icr_fit_x_c_m"][i]) == expected
    assert np.all(np.isnan(traj["icr_fit_x_c_m"][~turning]))
