"""Issue acceptance: the three controllers, real-world tunings, follow the Figure-3-like course in the 3D plant.

The course is the Table 3 reconstruction (:func:`tracksim.studies.reproduce.figure3_path`), on flat concrete, with
the
navigation noise of Table 8; the controllers see only the simulated measurements.
"""

from __future__ import annotations

import numpy as np
import pytest

import tracksim_controllers as controllers
from tracksim.core.metrics import summarize
from tracksim.core.sensors import NavSensor, Sensors
from tracksim.core.sim import LoopConfig, run_closed_loop
from tracksim.physics import terrain
from tracksim.physics.mujoco_plant import MujocoPlant
from tracksim.studies.reproduce import figure3_path


@pytest.fixture(scope="module")
def concrete_plant():
    path = figure3_path()
    half = float(np.abs(path.points_xy).max()) + 10.0
    return path, MujocoPlant(terrain.flat(half_size_m=half, resolution=32, material="concrete"))


@pytest.mark.parametrize("name", controllers.CONTROLLER_NAMES)
@pytest.mark.slow
def test_paper_real_tuning_follows_the_figure3_course_on_concrete(concrete_plant, name):
    path, plant = concrete_plant
    result = run_closed_loop(
        plant, controllers.make(name, "paper-real"), path, NavSensor(Sensors(), np.random.default_rng(7)),
        path.pose_at(0.0), LoopConfig(timeout_s=150.0), controller_name=name)
    assert result.status == "finished", result.reason
    row = summarize([result], path)
    assert row["cross_track_mrms_m"] < 0.3
    # The tracks really slipped: the 3D plant is not the ideal unicycle (ICR spread > gauge while turning).
    fit = result.trajectory["icr_fit_y_left_m"] - result.trajectory["icr_fit_y_right_m"]
    assert np.nanmedian(fit) > plant.gauge_m * 1.05
