"""ICR kinematic plant (eq. 1–2) against closed forms and an independent integrator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracksim.core.kinematic import TABLE2_CONDITIONS, KinematicPlant, integrate_constant_twist
from tracksim_controllers.conventions import icr_body_twist, icr_from_twist, unicycle_to_tracks


def _rk4(pose, twist, duration, n=4000):
    def f(p):
        c, s = math.cos(p[2]), math.sin(p[2])
        return np.array([c * twist[0] - s * twist[1], s * twist[0] + c * twist[1], twist[2]])
    p = np.array(pose, float)
    h = duration / n
    for _ in range(n):
        k1 = f(p); k2 = f(p + h / 2 * k1); k3 = f(p + h / 2 * k2); k4 = f(p + h * k3)  # noqa: E702
        p = p + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return p


@pytest.mark.parametrize("twist", [(2.0, 0.0, 0.5), (1.5, -0.3, -1.2), (3.0, 0.4, 0.0), (0.0, 0.0, 2.0)])
def test_constant_twist_matches_rk4(twist):
    pose0 = (1.0, -2.0, 0.7)
    exact = integrate_constant_twist(np.array(pose0), *twist, 2.5)
    ref = _rk4(pose0, twist, 2.5)
    assert exact[:2] == pytest.approx(ref[:2], abs=1e-8)
    assert math.remainder(exact[2] - ref[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_ideal_plant_drives_the_closed_form_circle():
    """v = 2 m/s, ω = 0.5 rad/s from the origin: a circle of radius 4 m centred at (0, 4)."""
    plant = KinematicPlant()
    plant.reset([0.0, 0.0, 0.0])
    v_l, v_r = unicycle_to_tracks(2.0, 0.5)
    for _ in range(100):
        st = plant.step(v_l, v_r, 0.03)
    t = 3.0
    assert st.pose == pytest.approx([4 * math.sin(0.5 * t), 4 - 4 * math.cos(0.5 * t), 0.5 * t], abs=1e-9)
    assert st.twist == pytest.approx([2.0, 0.0, 0.5])


def test_outward_scales_yaw_rate_and_forward_adds_side_slip():
    v_l, v_r = unicycle_to_tracks(2.0, 1.0)
    _, _, w_out = icr_body_twist(v_l, v_r, *TABLE2_CONDITIONS["outward"])
    assert w_out == pytest.approx(1.0 / 5)
    _, v_y, w = icr_body_twist(v_l, v_r, *TABLE2_CONDITIONS["forward"])
    assert v_y == pytest.approx(-0.3 * w)  # ICR ahead of the centre: the body slides outward at the rear


@pytest.mark.parametrize("condition", list(TABLE2_CONDITIONS))
def test_icr_inverse_round_trip(condition):
    icr = TABLE2_CONDITIONS[condition]
    for v_l, v_r in [(1.0, 3.0), (-1.0, 1.0), (2.5, 0.5)]:
        twist = icr_body_twist(v_l, v_r, *icr)
        assert icr_from_twist(*twist, v_l, v_r) == pytest.approx(icr)
    assert icr_from_twist(*icr_body_twist(2.0, 2.0, *icr), 2.0, 2.0) == (None, None, None)


def test_plant_step_is_independent_of_how_time_is_split():
    a, b = KinematicPlant.for_condition("combined"), KinematicPlant.for_condition("combined")
    a.reset([0, 0, 0]); b.reset([0, 0, 0])  # noqa: E702
    a.step(0.5, 2.0, 1.0)
    for _ in range(10):
        b.step(0.5, 2.0, 0.1)
    assert a.state().pose == pytest.approx(b.state().pose, abs=1e-12)


def test_rejects_singular_icrs():
    with pytest.raises(ValueError, match="y_left_m - y_right_m"):
        KinematicPlant(0.05, -0.05)
