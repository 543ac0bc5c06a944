"""HBZ term by term (paper eq. 12–16) with non-ideal ICRs and x_c ≠ 0, against an evaluation written here from the
paper's equations.

The gains are all different from 1 and from each other (σ ≠ 1, α_l ≠ α_r, k1 ≠ k2...), so a swapped gain, a σ
multiplied instead of divided or a dropped factor changes the result. Each case is chosen so that every term it
checks is non-negligible (asserted), and the cases cover both branches of eq. 15/16 (V ≥ ε and V < ε, ω_m ≥ 0 and
ω_m < 0). ω on the right-hand side is the *measured* yaw rate of the observation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import LeftCircle, StraightX

from tracksim_controllers import HbzController, Observation
from tracksim_controllers.hbz import HbzParams, hbz_speed
from tracksim_controllers.icr_ekf import IcrEkfParams

DT = 0.02


def params(**icr: float) -> HbzParams:
    return HbzParams(k1=0.7, k2=3.0, sigma=0.6, theta_a_rad=0.6, max_track_speed_mps=4.0, epsilon=0.15,
                     alpha_left=0.9, alpha_right=0.8, ekf=IcrEkfParams(**icr))


ICR = {"initial_y_left_m": 3.0, "initial_y_right_m": -1.6, "initial_x_c_m": 0.4}


def reference_terms(pose, omega_m, s, psi_prev, icr, path, p: HbzParams) -> dict[str, float]:
    """eq. 12–16 evaluated directly from the paper (|sin d|/(sin d cos d) as printed; valid for d ≠ 0)."""
    y_l, y_r, x_c = icr
    x_r, y_r_ref, th_r = path.pose_at(s)
    c = path.curvature_at(s)
    dx, dy = pose[0] - x_r, pose[1] - y_r_ref
    x_e = math.cos(th_r) * dx + math.sin(th_r) * dy
    y_e = -math.sin(th_r) * dx + math.cos(th_r) * dy
    th_e = math.atan2(math.sin(pose[2] - th_r), math.cos(pose[2] - th_r))
    psi = -p.theta_a_rad * math.tanh(y_e)
    psi_dot = 0.0 if psi_prev is None else (psi - psi_prev) / DT
    d = math.atan2(math.sin(th_e - psi), math.cos(th_e - psi))
    lyap = 0.5 * (x_e * x_e + y_e * y_e + abs(math.sin(d)) / p.sigma)
    vm = p.max_track_speed_mps
    if omega_m >= 0:  # eq. 15
        v = -p.alpha_right * y_l * vm / (y_r - y_l) if lyap >= p.epsilon else p.alpha_right * vm / (1 + abs(y_r * c))
    else:  # eq. 16
        v = p.alpha_left * y_r * vm / (y_r - y_l) if lyap >= p.epsilon else p.alpha_left * vm / (1 + abs(y_l * c))
    s_dot_terms = {"v_cos": v * math.cos(th_e), "xc_omega_sin": x_c * omega_m * math.sin(th_e), "k1_xe": p.k1 * x_e}
    s_dot = sum(s_dot_terms.values())
    tr = abs(math.sin(d)) / (math.sin(d) * math.cos(d))
    heading_terms = {
        "sigma_ye_v_sin": -p.sigma * y_e * v * math.sin(th_e),
        "sigma_ye_xc_omega_cos": p.sigma * y_e * x_c * omega_m * math.cos(th_e),
        "k2_d2": -p.k2 * d * d,
    }
    theta_e_dot = psi_dot + tr * sum(heading_terms.values())
    return {"v": v, "lyapunov": lyap, "psi": psi, "psi_dot": psi_dot, "s_dot": s_dot, "curvature": c,
            "omega": theta_e_dot + s_dot * c, "s_next": s + s_dot * DT, **s_dot_terms, **heading_terms}


def obs(pose, omega_m: float, new: bool = True) -> Observation:
    return Observation(time_s=0.0, pose=np.array(pose, dtype=float), pose_is_new=new, yaw_rate_radps=omega_m)


# (pose, measured yaw rate, expected branch): near the path V < ε, far from it V ≥ ε; both signs of ω_m.
CASES = {
    "near, turning left (eq. 15, V < eps)": ((0.9, 0.02, 0.28), 0.8, "15-small"),
    "near, turning right (eq. 16, V < eps)": ((0.9, 0.02, 0.28), -0.7, "16-small"),
    "far, turning left (eq. 15, V >= eps)": ((0.8, -0.6, 0.2), 0.9, "15-large"),
    "far, turning right (eq. 16, V >= eps)": ((0.8, 0.7, 0.6), -1.1, "16-large"),
}


@pytest.mark.parametrize("case", CASES)
def test_first_step_every_term_against_the_paper(case: str) -> None:
    pose, omega_m, branch = CASES[case]
    path, p = LeftCircle(5.0), params(**ICR)
    ctl = HbzController(p)
    cmd = ctl.compute(obs(pose, omega_m), path, DT)
    s0 = path.project(pose[0], pose[1], 0.0, 0.0)
    ref = reference_terms(pose, omega_m, s0, None, (3.0, -1.6, 0.4), path, p)
    assert (ref["lyapunov"] >= p.epsilon) == branch.endswith("large")
    # Every checked term matters in this case (a mutant that drops one must move the result).
    for key in ("v_cos", "xc_omega_sin", "sigma_ye_v_sin", "sigma_ye_xc_omega_cos", "k2_d2"):
        assert abs(ref[key]) > 1e-3, key
    assert cmd.speed_mps == pytest.approx(ref["v"], rel=1e-12)
    assert cmd.yaw_rate_radps == pytest.approx(ref["omega"], rel=1e-12)
    diag = ctl.diagnostics()
    assert diag["lyapunov_value"] == pytest.approx(ref["lyapunov"], rel=1e-12)
    assert diag["nominal_speed_mps"] == pytest.approx(ref["s_dot"], rel=1e-12)
    assert diag["approach_angle_rad"] == pytest.approx(ref["psi"], rel=1e-12)
    assert (diag["icr_y_left_m"], diag["icr_y_right_m"], diag["icr_x_c_m"]) == (3.0, -1.6, 0.4)


@pytest.mark.parametrize("case", CASES)
def test_second_step_includes_psi_dot_and_the_integrated_virtual_vehicle(case: str) -> None:
    """Step 2 (no pose update, so the ICR estimates stay put): ψ̇ is a finite difference and s advanced by ṡΔt."""
    pose, omega_m, _ = CASES[case]
    path, p = LeftCircle(5.0), params(**ICR)
    ctl = HbzController(p)
    ctl.compute(obs(pose, omega_m), path, DT)
    s0 = path.project(pose[0], pose[1], 0.0, 0.0)
    first = reference_terms(pose, omega_m, s0, None, (3.0, -1.6, 0.4), path, p)
    pose2 = (pose[0] + 0.05, pose[1] + 0.03, pose[2] + 0.02)
    cmd = ctl.compute(obs(pose2, 1.3 * omega_m, new=False), path, DT)
    ref = reference_terms(pose2, 1.3 * omega_m, first["s_next"], first["psi"], ctl.ekf.icr, path, p)
    assert abs(ref["psi_dot"]) > 1e-2
    np.testing.assert_allclose(ctl.ekf.icr, (3.0, -1.6, 0.4), rtol=1e-12)
    assert ctl.diagnostics()["ref_s_m"] == pytest.approx(first["s_next"], rel=1e-12)
    assert cmd.speed_mps == pytest.approx(ref["v"], rel=1e-12)
    assert cmd.yaw_rate_radps == pytest.approx(ref["omega"], rel=1e-12)
    # Off the reference point (x_e ≠ 0): V weighs x_e squared.
    assert abs(ctl.diagnostics()["along_track_error_m"]) > 1e-3
    assert ctl.diagnostics()["lyapunov_value"] == pytest.approx(ref["lyapunov"], rel=1e-12)


def test_the_measured_yaw_rate_is_used_not_the_command() -> None:
    """Same pose and state, different measured ω: the output follows the reference evaluated with ω_m."""
    path, p = LeftCircle(5.0), params(**ICR)
    pose = (0.9, 0.02, 0.5)
    s0 = path.project(pose[0], pose[1], 0.0, 0.0)
    outputs = []
    for omega_m in (0.3, 1.7):
        ctl = HbzController(p)
        previous = ctl.compute(obs(pose, 0.5), path, DT)  # a command very different from both ω_m below
        ctl2 = HbzController(p)
        ctl2.compute(obs(pose, 0.5), path, DT)
        cmd = ctl2.compute(obs(pose, omega_m, new=False), path, DT)
        first = reference_terms(pose, 0.5, s0, None, (3.0, -1.6, 0.4), path, p)
        ref = reference_terms(pose, omega_m, first["s_next"], first["psi"], (3.0, -1.6, 0.4), path, p)
        assert cmd.yaw_rate_radps == pytest.approx(ref["omega"], rel=1e-12)
        assert abs(previous.yaw_rate_radps - omega_m) > 0.1
        outputs.append(cmd.yaw_rate_radps)
    assert abs(outputs[0] - outputs[1]) > 1e-2


@pytest.mark.parametrize("omega_m", [0.5, -0.5])
@pytest.mark.parametrize("far", [False, True])
def test_speed_law_depends_on_the_icr_estimates(omega_m: float, far: bool) -> None:
    """eq. 15–16 with two different ICR estimates: v follows the formula of the branch, and moves with ŷ_L, ŷ_R."""
    p = params()
    lyap = 0.4 if far else 0.05
    c = 0.3
    speeds = []
    for y_l, y_r in ((3.0, -1.6), (1.2, -4.0)):
        v = hbz_speed(lyap, omega_m, y_l, y_r, c, p)
        vm = p.max_track_speed_mps
        if omega_m >= 0:
            expected = p.alpha_right * y_l * vm / (y_l - y_r) if far else p.alpha_right * vm / (1 + abs(y_r * c))
        else:
            expected = p.alpha_left * (-y_r) * vm / (y_l - y_r) if far else p.alpha_left * vm / (1 + abs(y_l * c))
        assert v == pytest.approx(expected, rel=1e-12)
        speeds.append(v)
    assert abs(speeds[0] - speeds[1]) > 0.1


def test_speed_law_branch_boundaries() -> None:
    """V = ε exactly takes the V ≥ ε branch; ω_m = 0 takes eq. 15."""
    p = params()
    assert hbz_speed(p.epsilon, 0.0, 3.0, -1.6, 0.3, p) == pytest.approx(p.alpha_right * 3.0 * 4.0 / 4.6)
    below = math.nextafter(p.epsilon, 0.0)
    assert hbz_speed(below, 0.0, 3.0, -1.6, 0.3, p) == pytest.approx(p.alpha_right * 4.0 / (1 + 1.6 * 0.3))
    assert hbz_speed(below, -1e-12, 3.0, -1.6, 0.3, p) == pytest.approx(p.alpha_left * 4.0 / (1 + 3.0 * 0.3))


def test_speed_law_in_the_controller_uses_the_ekf_icrs() -> None:
    """The same pose with two initial ICR estimates: the commanded v is eq. 15 with each estimate."""
    path = LeftCircle(5.0)
    pose = (0.8, -0.6, 0.2)
    for icr in ((3.0, -1.6, 0.0), (1.1, -2.5, 0.0)):
        p = params(initial_y_left_m=icr[0], initial_y_right_m=icr[1], initial_x_c_m=icr[2])
        cmd = HbzController(p).compute(obs(pose, 0.4), path, DT)
        assert cmd.speed_mps == pytest.approx(p.alpha_right * icr[0] * 4.0 / (icr[0] - icr[1]), rel=1e-12)


def test_heading_error_beyond_the_clip_uses_the_clipped_d() -> None:
    """|d| > max_heading_error_rad: eq. 13 uses d clipped to the limit in 1/cos d and d² (stays finite)."""
    path, p = LeftCircle(5.0), params(**ICR)
    pose = (0.9, 0.02, 0.5 + 1.6)
    ctl = HbzController(p)
    cmd = ctl.compute(obs(pose, 0.8), path, DT)
    s0 = path.project(pose[0], pose[1], 0.0, 0.0)
    ref = reference_terms(pose, 0.8, s0, None, (3.0, -1.6, 0.4), path, p)
    d_clip = p.max_heading_error_rad
    heading = ref["sigma_ye_v_sin"] + ref["sigma_ye_xc_omega_cos"] - p.k2 * d_clip**2
    assert ref["s_dot"] < 0.0  # facing away: eq. 12's ṡ is clamped at 0, so only the heading term remains
    assert cmd.yaw_rate_radps == pytest.approx(heading / math.cos(d_clip), rel=1e-12)
    assert ctl.diagnostics()["nominal_speed_mps"] == 0.0


def test_speed_law_boundary_on_the_right_turn_branch() -> None:
    """eq. 16 (ω_m < 0) with V = ε exactly takes its V ≥ ε formula as well."""
    p = params()
    far = p.alpha_left * 1.6 * 4.0 / 4.6
    assert hbz_speed(p.epsilon, -0.5, 3.0, -1.6, 0.3, p) == pytest.approx(far, rel=1e-12)
    near = p.alpha_left * 4.0 / (1 + 3.0 * 0.3)
    assert hbz_speed(math.nextafter(p.epsilon, 0.0), -0.5, 3.0, -1.6, 0.3, p) == pytest.approx(near, rel=1e-12)


def test_heading_factor_is_zero_where_sin_d_is_zero() -> None:
    """d = θ_e − ψ = 0 exactly with y_e ≠ 0: eq. 13's sign(sin d) is 0, so θ̇_e = ψ̇ and ω = ṡ c only."""
    p = params(**ICR)
    y_e = 0.3
    yaw = -p.theta_a_rad * math.tanh(y_e)               # θ_e = ψ on a path along +x
    ctl = HbzController(p)
    cmd = ctl.compute(obs((2.0, y_e, yaw), 0.6), StraightX(), DT)
    # The bracket of eq. 13 is far from 0 here, so a factor other than 0 would show.
    bracket = -p.sigma * y_e * cmd.speed_mps * math.sin(yaw) + p.sigma * y_e * 0.4 * 0.6 * math.cos(yaw)
    assert abs(bracket) > 0.05
    assert cmd.yaw_rate_radps == 0.0


def test_starting_behind_the_path_the_virtual_vehicle_starts_at_its_beginning() -> None:
    """A vehicle 2 m behind the start projects to s < 0 on the extension; HBZ's virtual vehicle starts at s = 0."""
    ctl = HbzController(params(**ICR))
    ctl.compute(obs((-2.0, 0.1, 0.0), 0.0), StraightX(), DT)
    assert ctl.diagnostics()["ref_s_m"] == 0.0



def test_a_negative_speed_of_the_law_is_clamped_to_zero() -> None:
    """ICR estimates both right of the centreline (ŷ_L = −0.5, ŷ_R = −1.6 m) make eq. 15 negative (−1.45 m/s here);
    the command is clamped to 0, never reversed."""
    p = params(initial_y_left_m=-0.5, initial_y_right_m=-1.6, initial_x_c_m=0.4)
    pose, omega_m, _ = CASES["far, turning left (eq. 15, V >= eps)"]
    ctl = HbzController(p)
    cmd = ctl.compute(obs(pose, omega_m), LeftCircle(5.0), DT)
    assert hbz_speed(ctl.diagnostics()["lyapunov_value"], omega_m, -0.5, -1.6, 0.2, p) < -1.0
    assert cmd.speed_mps == 0.0
