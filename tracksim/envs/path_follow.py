"""``tracksim/PathFollow-v0``: follow a scenario's course with a tracked vehicle, as a Gymnasium environment.

The environment is the closed loop of :mod:`tracksim.core.sim` with the controller taken out: each ``step`` is one
control period of :class:`tracksim.core.sim.ClosedLoop` (the same per-step code as ``tracksim run``), so a
built-in controller driven through the environment reproduces ``tracksim run`` for the same run seed
(``examples/gym_builtin_controller.py``). The plant, course, sensors, stop conditions and terrain are the
scenario's (:mod:`tracksim.scenario`); the seeding follows :mod:`tracksim.execution.runner`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path as FsPath
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from tracksim.core.sim import ClosedLoop
from tracksim.core.trajectory import RunResult
from tracksim.execution.runner import build_plant, initial_pose, loop_config, scenario_world
from tracksim.scenario import Scenario, load_scenario, shipped_scenario
from tracksim_controllers.types import Command, Observation

ACTION_TYPES = ("unicycle", "tracks")

#: Names of the observation vector's entries, in order (units in the class docstring).
OBSERVATION_NAMES = (
    "meas_x_m", "meas_y_m", "meas_yaw_rad", "pose_is_new", "meas_yaw_rate_radps",
    "meas_belt_v_left_mps", "meas_belt_v_right_mps",
    "meas_cross_track_error_m", "meas_heading_error_rad", "path_curvature_per_m", "remaining_length_m",
)


def resolve_scenario(scenario: str | os.PathLike[str] | Scenario) -> Scenario:
    """A loaded scenario from a :class:`Scenario`, a file, or the name of a shipped one (``sand-curved``)."""
    if isinstance(scenario, Scenario):
        return scenario
    file = FsPath(scenario)
    if not file.exists() and file.suffix == "" and len(file.parts) == 1:
        file = shipped_scenario(file.name) or file
    return load_scenario(file)


class PathFollowEnv(gym.Env[npt.NDArray[np.float64], npt.NDArray[np.float64]]):
    """Drive a tracked vehicle along a scenario's course from its navigation measurements.

    ## Description
    One episode is one run of a tracksim scenario (``scenarios/*.toml``): the vehicle starts at the scenario's
    (seeded, perturbed) start pose and must follow the course to its end. The plant is the scenario's: the ICR
    kinematic model or the MuJoCo tracked vehicle on its terrain. Each step holds the action for one control
    period ``1/control.rate_hz`` (20 ms in the shipped scenarios). The agent sees only what the built-in
    controllers see (the noisy, delayed, possibly dropped navigation pose, the gyro and the track encoders) plus
    path-relative errors computed from that measured pose; rewards and termination use the ground truth, as the
    metrics of ``tracksim run`` do.

    ## Action Space
    ``Box(2,)``, float64, clipped to the bounds:

    - ``action_type="unicycle"`` (default): (v [m/s], ω [rad/s]) in [−max_speed_mps, max_speed_mps] ×
      [−max_yaw_rate_radps, max_yaw_rate_radps], split to the tracks as v_L = v − ωB/2, v_R = v + ωB/2 (paper §2.1,
      B the track gauge), as for the built-in controllers.
    - ``action_type="tracks"``: (v_L, v_R) [m/s], each in [−max_speed_mps, max_speed_mps].

    ## Observation Space
    ``Box(11,)``, float64, unbounded; entry i is :data:`OBSERVATION_NAMES` [i]:

    | i | observation | unit |
    |---|---|---|
    | 0, 1 | measured position x̂, ŷ (held between samples) | m |
    | 2 | measured heading θ̂ | rad |
    | 3 | 1 if that pose arrived since the previous step, else 0 | – |
    | 4 | measured yaw rate | rad/s |
    | 5, 6 | measured belt speeds v_L, v_R (0 if the scenario has no encoders) | m/s |
    | 7 | cross-track error of the measured pose to the closest path point (> 0 left of the path) | m |
    | 8 | heading error of the measured pose to the path tangent there | rad |
    | 9 | path curvature at that point (> 0 turns left) | 1/m |
    | 10 | path length remaining from that point | m |

    :attr:`controller_observation` holds the same measurements as a
    :class:`tracksim_controllers.types.Observation` (what the built-in controllers take). ``info["s_m"]``,
    ``info["cross_track_error_m"]`` and ``info["heading_error_rad"]`` hold the true errors, ``info["time_s"]`` the
    time, ``info["status"]`` the outcome (None while running; then ``finished``, ``diverged`` or ``timeout``),
    ``info["reason"]`` why, and ``info["run_seed"]`` the episode's seed.

    ## Rewards
    Per step, with the true errors at the new state and Δs the advance of the closest path point [m]:

        r = Δs − dt·(cross_track_weight·|y_e| + heading_weight·|θ_e|)   [− divergence_penalty if it diverged]

    so following the path at speed earns about its length and the error terms are integrals over time
    (defaults: 1 /m·s, 0.5 /rad·s, penalty 10).

    ## Episode End
    - Terminated: the closest path point reaches the end of the course (``finished``), the vehicle is farther than
      ``stop.max_cross_track_m`` from the path, or the plant diverges (``diverged``).
    - Truncated: ``stop.timeout_s`` (or ``max_time_s``) of simulated time elapsed (``timeout``).

    ## Arguments
    - ``scenario``: name of a shipped scenario (``"sand-curved"``), a scenario file, or a loaded :class:`Scenario`.
    - ``action_type``: ``"unicycle"`` or ``"tracks"`` (see above).
    - ``max_speed_mps`` [m/s], ``max_yaw_rate_radps`` [rad/s]: action bounds (defaults 3 m/s, 1.5 rad/s: the
      real-world tuning's limits).
    - ``cross_track_weight``, ``heading_weight``, ``divergence_penalty``: reward terms.
    - ``max_time_s``: cap on the episode's simulated time [s] (the scenario's timeout otherwise).
    - ``root_seed``: seed of the terrain (default: the scenario's ``seed``, as ``tracksim run``).
    - ``render_mode``: None or ``"rgb_array"`` (MuJoCo plants, needs ``MUJOCO_GL=egl`` or ``osmesa`` set before
      tracksim is imported); ``render_width``, ``render_height`` [px].

    Seeding: ``reset(seed=S)`` runs the episode with run seed S exactly as ``tracksim run`` runs a run whose seed
    is S (sensor noise from ``default_rng(S)``, start pose from its own child of S); for run i of a scenario,
    S = ``tracksim.core.seeding.run_seeds(scenario.seed, k)[i]``. ``reset()`` without a seed draws the run seed
    from the environment's ``np_random``. Each reset builds a fresh plant, as ``tracksim run`` does per run.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        scenario: str | os.PathLike[str] | Scenario,
        action_type: str = "unicycle",
        max_speed_mps: float = 3.0,
        max_yaw_rate_radps: float = 1.5,
        cross_track_weight: float = 1.0,
        heading_weight: float = 0.5,
        divergence_penalty: float = 10.0,
        max_time_s: float | None = None,
        root_seed: int | None = None,
        render_mode: str | None = None,
        render_width: int = 640,
        render_height: int = 480,
    ) -> None:
        if action_type not in ACTION_TYPES:
            raise ValueError(f"action_type: {action_type!r} must be one of {', '.join(ACTION_TYPES)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r} must be None or 'rgb_array'")
        for key, value in (("max_speed_mps", max_speed_mps), ("max_yaw_rate_radps", max_yaw_rate_radps)):
            if not value > 0:
                raise ValueError(f"{key}: {value!r} must be > 0")
        self.scenario = resolve_scenario(scenario)
        if render_mode is not None and self.scenario.plant.kind != "mujoco":
            raise ValueError(f"render_mode: {render_mode!r} needs a MuJoCo plant; {self.scenario.name} is "
                             f"{self.scenario.plant.kind}")
        self.action_type = action_type
        self.weights = (cross_track_weight, heading_weight, divergence_penalty)
        self.render_mode = render_mode
        self._render_size = (render_height, render_width)
        self.world = scenario_world(self.scenario, self.scenario.seed if root_seed is None else root_seed)
        self.course, self.terrain = self.world.course, self.world.terrain
        self.loop_config = loop_config(self.scenario, max_time_s)
        limits = [max_speed_mps, max_yaw_rate_radps if action_type == "unicycle" else max_speed_mps]
        self._action_low, self._action_high = -np.array(limits), np.array(limits)
        self.action_space = spaces.Box(self._action_low, self._action_high, dtype=np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(len(OBSERVATION_NAMES),), dtype=np.float64)
        self.loop: ClosedLoop | None = None
        self.run_seed: int | None = None
        self._meas_s_hint = 0.0
        self._renderer: Any = None

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[npt.NDArray[np.float64], dict[str, Any]]:
        super().reset(seed=seed)
        self.run_seed = int(seed) if seed is not None else int(self.np_random.integers(0, 2**32))
        plant = build_plant(self.scenario, self.world, self.run_seed)
        sensor = self.scenario.build_sensor(np.random.default_rng(self.run_seed))
        start = initial_pose(self.scenario, self.course, self.run_seed)
        self.loop = ClosedLoop(plant, self.course, sensor, start, self.loop_config)
        self._meas_s_hint = self.loop.errors[0]
        self._close_renderer()
        return self._observation(), self._info()

    def step(self, action: npt.ArrayLike) -> tuple[npt.NDArray[np.float64], float, bool, bool, dict[str, Any]]:
        loop = self.loop
        if loop is None:
            raise RuntimeError("call reset() before step()")
        a = np.clip(np.asarray(action, dtype=float).reshape(2), self._action_low, self._action_high)
        if self.action_type == "unicycle":
            command = Command(float(a[0]), float(a[1]))
        else:  # the inverse of the ideal split, so that the loop's split gives back (v_L, v_R)
            command = Command(0.5 * (a[0] + a[1]), (a[1] - a[0]) / loop.gauge_m)
        s_before = loop.errors[0]
        loop.apply(command)
        if loop.status is None and loop.ends_here():
            loop.apply(None)  # record the final state, as the loop does, with no command
        s, y_e, th_e = loop.errors
        w_y, w_th, penalty = self.weights
        reward = (s - s_before) - loop.dt_s * (w_y * abs(y_e) + w_th * abs(th_e))
        if loop.status == "diverged":
            reward -= penalty
        reward = float(reward) if math.isfinite(reward) else -float(penalty)
        terminated = loop.status in ("finished", "diverged")
        truncated = loop.status == "timeout"
        return self._observation(), reward, terminated, truncated, self._info()

    def render(self) -> npt.NDArray[np.uint8] | None:
        """An RGB frame (H, W, 3) from a camera tracking the hull, or None without ``render_mode``.

        Raises:
            gymnasium.error.DependencyNotInstalled: no offscreen OpenGL backend (set ``MUJOCO_GL=egl`` or
                ``osmesa`` before importing tracksim).
        """
        if self.render_mode is None or self.loop is None:
            return None
        import mujoco

        from tracksim.physics.mujoco_plant import MujocoPlant

        plant = self.loop.plant
        assert isinstance(plant, MujocoPlant), "render_mode needs a MuJoCo plant (checked in __init__)"
        if self._renderer is None:
            backend = os.environ.get("MUJOCO_GL", "")
            if backend not in ("egl", "osmesa"):
                raise gym.error.DependencyNotInstalled(
                    f"render_mode='rgb_array' needs MUJOCO_GL=egl or osmesa set before importing tracksim "
                    f"(MUJOCO_GL={backend!r})")
            height, width = self._render_size
            model = plant.model
            model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
            model.vis.global_.offheight = max(model.vis.global_.offheight, height)
            try:
                self._renderer = mujoco.Renderer(model, height=height, width=width)
            except Exception as exc:  # no usable GL context: a missing library, not a bug here
                raise gym.error.DependencyNotInstalled(f"MuJoCo offscreen renderer ({backend}): {exc}") from exc
            self._camera = mujoco.MjvCamera()
            self._camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            self._camera.trackbodyid = plant.chassis_body_id
            self._camera.distance, self._camera.elevation, self._camera.azimuth = 9.0, -25.0, 200.0
        self._renderer.update_scene(plant.data, camera=self._camera)
        return self._renderer.render()

    def close(self) -> None:
        self._close_renderer()
        super().close()

    # ------------------------------------------------------------------ results
    @property
    def controller_observation(self) -> Observation:
        """The current measurements as the built-in controllers take them (the same as the observation vector's
        entries 0–6, with the time and ``None`` for missing encoders)."""
        if self.loop is None:
            raise RuntimeError("call reset() first")
        return self.loop.observation

    def episode_result(self, controller: str = "env", run_index: int = 0) -> RunResult:
        """The episode so far as a :class:`tracksim.core.trajectory.RunResult` (for the metrics of
        :func:`tracksim.core.metrics.summarize`); one row per step, like ``tracksim run``'s ``runs/*.csv``."""
        if self.loop is None or self.run_seed is None:
            raise RuntimeError("call reset() first")
        return self.loop.result(controller, run_index, self.run_seed)

    # ------------------------------------------------------------------ helpers
    def _observation(self) -> npt.NDArray[np.float64]:
        assert self.loop is not None
        obs = self.loop.observation
        x, y, yaw = (float(v) for v in obs.pose)
        s, _, y_e, th_e = self.course.errors(x, y, yaw, self._meas_s_hint, self.loop.config.projection_window_m)
        self._meas_s_hint = s
        tracks = obs.track_speeds_mps or (0.0, 0.0)
        return np.array([x, y, yaw, float(obs.pose_is_new), obs.yaw_rate_radps, tracks[0], tracks[1], y_e, th_e,
                         self.course.curvature_at(s), self.course.length_m - s], dtype=np.float64)

    def _info(self) -> dict[str, Any]:
        assert self.loop is not None
        s, y_e, th_e = self.loop.errors
        return {"time_s": self.loop.state.time_s, "s_m": s, "cross_track_error_m": y_e,
                "heading_error_rad": th_e, "status": self.loop.status, "reason": self.loop.reason,
                "run_seed": self.run_seed}

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
