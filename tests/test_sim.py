"""The closed loop: stop conditions, isolation of failures, what the controller sees."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tracksim_controllers.types import Command, Observation

from tracksim.core.kinematic import KinematicPlant
from tracksim.core.paths import Course
from tracksim.core.plant import PlantDiverged
from tracksim.core.sensors import NavSensor, NavSensorConfig
from tracksim.core.sim import LoopConfig, run_closed_loop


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
    sensor = NavSensor(NavSensorConfig(noise=noise), np.random.default_rng(0))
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
