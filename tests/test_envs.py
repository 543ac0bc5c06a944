"""The Gymnasium environment: API conformance, seeding, the reward it documents, and that driving a built-in
controller through it reproduces ``tracksim run`` (same per-step code, same seeds)."""

from __future__ import annotations

import importlib.util
import math
import os
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from test_scenario import KINEMATIC, mutated, write

import tracksim.envs
from tracksim.core.seeding import run_seeds
from tracksim.execution.runner import RunSpec, run_scenario, summary_rows
from tracksim.output.sinks import standard_sinks
from tracksim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _noisy_curved(tmp_path: Path) -> Path:
    """Kinematic, curved, noisy, delayed sensor with dropouts, jittered starts: every seeded path is exercised."""
    data = mutated(KINEMATIC, "path", {"shape": "figure3", "variant": "sine"})
    data = mutated(data, "initial", {"offset_m": 0.3, "jitter_position_m": 0.1, "jitter_yaw_rad": 0.05})
    data = mutated(data, "sensors", {"rate_hz": 10.0, "position_noise_m": 0.02, "latency_s": 0.04,
                                     "dropout_probability": 0.2, "yaw_rate_noise_radps": 0.01, "noise": True})
    data = mutated(data, "controllers", {"morin": {"preset": "paper-sim"}, "adrc": {"preset": "paper-sim"},
                                         "hbz": {"preset": "paper-sim"}})
    return write(tmp_path, data, "noisy-curved.toml")


def _check(env: gym.Env) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    return [str(w.message) for w in caught]


def test_make_registers_the_id_and_check_env_passes_on_a_kinematic_scenario() -> None:
    assert tracksim.envs.ENV_ID in gym.registry
    env = gym.make("tracksim/PathFollow-v0", scenario="table3-ideal", max_time_s=1.0)
    messages = _check(env.unwrapped)
    # Only the advisory notes on unnormalised / unbounded Boxes, no failed check.
    assert all("recommend" in m or "infinity" in m for m in messages), messages


@pytest.mark.slow
def test_check_env_passes_on_a_mujoco_scenario() -> None:
    env = gym.make("tracksim/PathFollow-v0", scenario="transition", max_time_s=0.2)
    messages = _check(env.unwrapped)
    assert all("recommend" in m or "infinity" in m for m in messages), messages
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs) and info["status"] is None


def test_seeded_resets_reproduce_and_differ(tmp_path: Path) -> None:
    env = gym.make("tracksim/PathFollow-v0", scenario=_noisy_curved(tmp_path), max_time_s=1.0)
    first = [env.reset(seed=7)[0], env.reset()[0], env.reset()[0]]
    again = [env.reset(seed=7)[0], env.reset()[0], env.reset()[0]]
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    # jittered start poses and noise: different run seeds give different first observations
    assert not np.array_equal(first[0], first[1]) and not np.array_equal(first[1], first[2])


def test_reward_is_progress_minus_the_error_integrals_and_tracks_actions_reach_the_belts(tmp_path: Path) -> None:
    env = gym.make("tracksim/PathFollow-v0", scenario=_noisy_curved(tmp_path), action_type="tracks",
                   max_time_s=2.0, cross_track_weight=2.0, heading_weight=0.7)
    _, info = env.reset(seed=1)
    s0, rewards, actions, done = info["s_m"], [], [], False
    while not done:
        action = np.array([1.0, 1.4]) + 0.1 * math.sin(len(actions))
        _, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        actions.append(action)
        done = terminated or truncated
    assert info["status"] == "timeout" and truncated and not terminated
    traj = env.unwrapped.episode_result().trajectory
    np.testing.assert_allclose(traj["cmd_v_left_mps"], [a[0] for a in actions], rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj["cmd_v_right_mps"], [a[1] for a in actions], rtol=0, atol=1e-12)
    # Σ r = Δs over the episode − dt Σ (w_y |y_e| + w_θ |θ_e|) at the states after each step (rows 1 … n−1, then
    # the final state, which the trajectory does not hold after a timeout).
    dt = env.unwrapped.loop.dt_s
    y_e = np.append(traj["cross_track_error_m"][1:], info["cross_track_error_m"])
    th_e = np.append(traj["heading_error_rad"][1:], info["heading_error_rad"])
    expected = (info["s_m"] - s0) - dt * np.sum(2.0 * np.abs(y_e) + 0.7 * np.abs(th_e))
    assert sum(rewards) == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert traj["s_m"][-1] > traj["s_m"][0] + 1.0


def test_lost_path_terminates_with_the_penalty(tmp_path: Path) -> None:
    env = gym.make("tracksim/PathFollow-v0", scenario=_noisy_curved(tmp_path), divergence_penalty=50.0)
    env.reset(seed=2)
    for _ in range(5000):
        _, reward, terminated, truncated, info = env.step([3.0, 0.0])  # straight on, off the sine course
        if terminated or truncated:
            break
    assert terminated and info["status"] == "diverged" and "lost the path" in info["reason"]
    assert reward < -40.0


def _example() -> Any:
    spec = importlib.util.spec_from_file_location("gym_builtin_controller", ROOT / "examples" /
                                                  "gym_builtin_controller.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_example_through_the_env_matches_tracksim_run(tmp_path: Path) -> None:
    file = _noisy_curved(tmp_path)
    scenario = load_scenario(file)
    expected = run_scenario(RunSpec(scenario, tmp_path / "run", outputs=standard_sinks("off", plots=False), runs=2,
                                    seed=11, max_time_s=6.0, progress=False))
    got, rows = _example().run_through_env(str(file), runs=2, seed=11, max_time_s=6.0)
    assert [(r.controller, r.run_index, r.seed, r.status) for r in got] == [
        (r.controller, r.run_index, r.seed, r.status) for r in expected]
    assert [r.seed for r in got][::3] == run_seeds(11, 2)
    for a, b in zip(got, expected, strict=True):
        for column in ("time_s", "x_m", "y_m", "yaw_rad", "meas_x_m", "s_m", "cross_track_error_m",
                       "heading_error_rad"):
            np.testing.assert_allclose(a.trajectory[column], b.trajectory[column], rtol=0, atol=1e-9)
    reference = summary_rows(expected, scenario.build_course(), scenario.metrics)
    assert len(rows) == len(reference) == 3
    for row, ref in zip(rows, reference, strict=True):
        assert row.keys() == ref.keys()
        for key, value in ref.items():
            if isinstance(value, float):
                assert row[key] == pytest.approx(value, rel=0, abs=1e-9, nan_ok=True), key
            else:
                assert row[key] == value, key


_RENDER = """
import sys
import gymnasium as gym
import numpy as np
import tracksim.envs
env = gym.make("tracksim/PathFollow-v0", scenario="transition", render_mode="rgb_array", max_time_s=0.1,
               render_width=160, render_height=120)
env.reset(seed=0)
try:
    frame = env.render()
except gym.error.DependencyNotInstalled as exc:
    print(exc)
    sys.exit(77)
assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8, (frame.shape, frame.dtype)
assert frame.std() > 5.0, frame.std()
print("ok")
"""


@pytest.mark.slow
def test_rgb_array_rendering_where_a_gl_backend_exists() -> None:
    out = subprocess.run([sys.executable, "-c", _RENDER], env={**os.environ, "MUJOCO_GL": "egl"},
                         capture_output=True, text=True, timeout=300, check=False)
    if out.returncode == 77:
        pytest.skip(f"no EGL backend here: {out.stdout.strip()}")
    assert out.returncode == 0, out.stderr[-2000:]


def test_render_needs_a_gl_backend_and_a_mujoco_plant() -> None:
    with pytest.raises(ValueError, match="needs a MuJoCo plant"):
        gym.make("tracksim/PathFollow-v0", scenario="table3-ideal", render_mode="rgb_array")
