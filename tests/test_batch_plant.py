"""Many vehicles per process: BatchPlant and the pool's threads give each vehicle the trajectory it has alone."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from tracksim.execution.pool import run_parallel
from tracksim.physics import terrain as T
from tracksim.physics.batch_plant import BatchPlant
from tracksim.physics.drive import DriveErrors
from tracksim.physics.mujoco_plant import MujocoPlant, MujocoPlantConfig


def _square(x: int) -> tuple[int, str]:
    return x * x, threading.current_thread().name


@pytest.mark.parametrize("workers", [1, 2])
def test_threaded_pool_returns_every_task_once_with_its_index(workers: int) -> None:
    out = dict(run_parallel(_square, list(range(11)), workers=workers, threads=3))
    assert sorted(out) == list(range(11))
    assert all(value == i * i for i, (value, _) in out.items())
    assert any(name.startswith("tracksim-run") for _, name in out.values())     # really on the pool's threads


def _plants(terrain: T.Terrain) -> list[MujocoPlant]:
    errors = DriveErrors(gain_error_sigma=0.02, gain_error_correlation_s=2.0)
    return [MujocoPlant(terrain, MujocoPlantConfig(drive_errors=errors), rng=np.random.default_rng(seed))
            for seed in range(3)]


def _commands(k: int) -> np.ndarray:
    return np.array([[1.0 + 0.3 * np.sin(0.1 * k + i), 1.0 + 0.3 * np.cos(0.07 * k - i)] for i in range(3)])


def _record(state: object) -> np.ndarray:
    return np.concatenate([state.pose, state.twist, state.belt_speeds_mps, [state.z_m]])  # type: ignore[attr-defined]


@pytest.mark.slow
def test_batched_vehicles_are_bit_identical_to_each_alone() -> None:
    terrain = T.rough_course(np.random.default_rng(7), half_size_m=15.0, resolution=61, amplitude_m=0.1,
                             wavelength_m=4.0, material="dry-sand")
    poses = np.array([[0.0, 0.0, 0.0], [-2.0, 3.0, 0.5], [2.0, -3.0, -0.4]])
    steps = 75                                                       # 1.5 s of each vehicle
    with BatchPlant(_plants(terrain), threads=3) as batch:
        batch.reset(poses)
        batched = []
        for k in range(steps):
            states, errors = batch.step(_commands(k), 0.02)
            assert errors == [None] * 3
            batched.append([_record(s) for s in states])
    alone = []
    for i, plant in enumerate(_plants(terrain)):
        plant.reset(poses[i])
        alone.append([_record(plant.step(*_commands(k)[i], 0.02)) for k in range(steps)])
    batched_by_vehicle = np.array(batched).transpose(1, 0, 2)
    assert np.array_equal(batched_by_vehicle, np.array(alone))          # bit for bit
    assert not np.array_equal(batched_by_vehicle[0], batched_by_vehicle[1])   # and the vehicles differ


@pytest.mark.slow
def test_threaded_runs_are_bit_identical_to_runs_alone() -> None:
    from tracksim.execution.runner import RunTask, run_task
    from tracksim.scenario.load import load_scenario

    scenario = load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "sand-straight-1m.toml")
    tasks = [RunTask(scenario, name, run_index, 0, max_time_s=2.0) for run_index in range(2)
             for name in scenario.controller_names]
    alone = [run_task(task) for task in tasks]
    threaded = dict(run_parallel(run_task, tasks, threads=3))
    for i, result in enumerate(alone):
        other = threaded[i]
        assert (other.controller, other.run_index, other.status) == (result.controller, result.run_index,
                                                                       result.status)
        assert result.trajectory.columns.keys() == other.trajectory.columns.keys()
        for column, values in result.trajectory.columns.items():
            assert np.array_equal(other.trajectory.columns[column], values, equal_nan=True), column
