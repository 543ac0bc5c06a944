"""Slip characterisation of the MuJoCo vehicle, and the Coulomb skid-steer theory to compare it with.

Drives constant belt-speed manoeuvres (v_L, v_R) on flat ground of one material, averages the steady body twist
(yaw-aligned ground-plane frame, :mod:`tracksim.physics.mujoco_plant`) and fits the track ICRs from the true motion
(Martínez et al. 2005; ``tracksim_controllers.conventions.icr_from_twist``, inverse of paper eq. 1):
y_L = (v_x − v_L)/ω, y_R = (v_x − v_R)/ω, x_c = −v_y/ω. Longitudinal slip per track: i = 1 − (v_x − ω y_track)/V.

Theory (the quasi-static Coulomb theory of skid steering, Wong, *Theory of Ground Vehicles*, ch. 7, here on the
model's own contact points instead of a uniform pressure): the steady Coulomb skid-steer balance on those points,
measured normal loads N_i and per-pad friction μ_i, with the model's motion resistance, solved for (v_x, v_y, ω)
with ``scipy.optimize.least_squares``:

    Σ_i [−μ_i N_i û_i − clip(k v_i,x, −f_r,i N_i, f_r,i N_i) x̂] = m (−ω v_y, ω v_x),   Σ_i (r_i × F_i)_z = 0,

where u_i = (v_x − ω y_i − V_i, v_y + ω x_i) is the belt–ground slip velocity at pad i and k the plant's
resistance damping (``tracksim/physics/vehicle.py``). The right side is the steady centripetal force (zero in a
pivot turn, so there the prediction is purely quasi-static).

CLI: ``tracksim characterize --material dry-sand [--json out.json] [--friction MU] [--motion-resistance F]
[--timestep S]`` (:mod:`tracksim.cli.characterize`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np
from scipy.optimize import brentq, least_squares

from tracksim.core.plant import PlantDiverged
from tracksim.physics.materials import Material, material
from tracksim.physics.mujoco_plant import JANOSI_FLOOR_FRACTION, MujocoPlant, MujocoPlantConfig, MujocoPlantOptions
from tracksim.physics.vehicle import GRAVITY_MPS2, RESISTANCE_SATURATION_MPS, THEMIS, VehicleParams
from tracksim_controllers.conventions import icr_from_twist

#: Default manoeuvres (v_L, v_R) [m/s]: pivot, inner track stopped, gentle turn, straight.
DEFAULT_MANOEUVRES: tuple[tuple[float, float], ...] = ((-1.0, 1.0), (0.0, 2.0), (1.0, 2.0), (1.5, 1.5))
#: Default drawbar pulls as fractions of the vehicle weight [-].
DEFAULT_DRAWBAR_FRACTIONS: tuple[float, ...] = (0.1, 0.2, 0.3)
#: Below this |ω| [rad/s] the ICRs are reported as null.
MIN_OMEGA_RADPS = 1e-3


def coulomb_twist(pad_xy_m: np.ndarray, belt_mps: np.ndarray, loads_n: np.ndarray, friction: np.ndarray,
                  motion_resistance: np.ndarray, mass_kg: float = 0.0,
                  start: tuple[float, float, float] | None = None) -> np.ndarray:
    """Steady twist (v_x [m/s], v_y [m/s], ω [rad/s]) of the Coulomb skid-steer balance (module docstring).

    Args:
        pad_xy_m: (n, 2) contact points relative to the CoM in the yaw-aligned ground frame [m].
        belt_mps: (n,) belt speed at each pad [m/s].
        loads_n: (n,) normal loads [N].
        friction: (n,) Coulomb μ per pad [-].
        motion_resistance: (n,) f_r per pad [-].
        mass_kg: Vehicle mass for the steady centripetal term [kg] (0: quasi-static).
        start: Initial guess; by default several are tried and the lowest cost kept.
    """
    x, y = pad_xy_m[:, 0], pad_xy_m[:, 1]
    weight = float(np.sum(loads_n))
    grip = friction * loads_n
    drag = motion_resistance * loads_n
    gauge = float(np.ptp(y)) if np.ptp(y) > 0 else 1.0
    damping = weight / len(loads_n) / RESISTANCE_SATURATION_MPS

    def residual(s: np.ndarray) -> np.ndarray:
        vx, vy, wz = s
        ux = vx - wz * y - belt_mps
        uy = vy + wz * x
        norm = np.hypot(ux, uy) + 1e-9
        fx = -grip * ux / norm - np.clip(damping * (vx - wz * y), -drag, drag)
        fy = -grip * uy / norm
        return np.array([fx.sum() + mass_kg * wz * vy, fy.sum() - mass_kg * wz * vx,
                         (x * fy - y * fx).sum() / gauge]) / weight

    v_left = float(np.mean(belt_mps[y > 0])) if np.any(y > 0) else 0.0
    v_right = float(np.mean(belt_mps[y <= 0])) if np.any(y <= 0) else 0.0
    starts = [start] if start is not None else [
        (0.5 * (v_left + v_right), 0.0, (v_right - v_left) / gauge * f) for f in (0.9, 0.6, 0.3)]
    best = None
    for s0 in starts:
        sol = least_squares(residual, np.asarray(s0, dtype=float), xtol=1e-12, ftol=1e-12, gtol=1e-12)
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    return best.x


def run_manoeuvre(plant: MujocoPlant, v_left: float, v_right: float, *, spin_up_s: float = 2.5,
                  average_s: float = 2.0, sample_s: float = 0.1) -> dict[str, Any]:
    """Drive one constant manoeuvre from rest; return the averaged steady quantities and the theory beside them."""
    plant.reset(np.zeros(3))
    plant.step(v_left, v_right, spin_up_s)
    twists, loads, points, mus, frs = [], [], [], [], []
    n_samples = max(1, round(average_s / sample_s))
    for _ in range(n_samples):
        state = plant.step(v_left, v_right, sample_s)
        twists.append(state.twist)
        loads.append(plant.station_loads_n())
        x, y, yaw = state.pose
        com = plant.data.xipos[plant.chassis_body_id]
        c, s = math.cos(yaw), math.sin(yaw)
        pts = plant.contact_points()
        rel = pts[:, :2] - com[:2]
        points.append(np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]]))
        mus.append(plant.pad_friction)
        frs.append(plant.pad_motion_resistance)
    twist = np.mean(twists, axis=0)
    belt = np.asarray(plant.state().belt_speeds_mps)
    v_x, v_y, omega = (float(v) for v in twist)
    y_left, y_right, x_c = icr_from_twist(v_x, v_y, omega, belt[0], belt[1], min_omega_radps=MIN_OMEGA_RADPS)
    loads_mean = np.mean(loads, axis=0)
    with np.errstate(invalid="ignore"):
        pts_mean = np.nanmean(np.array(points), axis=0)
    loaded = np.isfinite(pts_mean[:, 0]) & (loads_mean > 1.0)
    theory = coulomb_twist(pts_mean[loaded], plant.pad_belt_speeds_mps()[loaded], loads_mean[loaded],
                           np.mean(mus, axis=0)[loaded], np.mean(frs, axis=0)[loaded],
                           mass_kg=plant.params.total_mass_kg)
    t_yl, t_yr, t_xc = icr_from_twist(float(theory[0]), float(theory[1]), float(theory[2]), belt[0], belt[1],
                                      min_omega_radps=MIN_OMEGA_RADPS)
    half = 0.5 * plant.gauge_m

    def slip(v_track: float, y_track: float) -> float | None:
        return None if abs(v_track) < 1e-3 else 1.0 - (v_x - omega * y_track) / v_track

    return {
        "v_left": float(v_left), "v_right": float(v_right),
        "y_left": _opt(y_left), "y_right": _opt(y_right), "x_c": _opt(x_c), "omega": omega,
        "v_x": v_x, "v_y": v_y,
        "slip_left": _opt(slip(belt[0], half)), "slip_right": _opt(slip(belt[1], -half)),
        "station_loads_n": [float(v) for v in loads_mean],
        "theory": {"y_left": _opt(t_yl), "y_right": _opt(t_yr), "x_c": _opt(t_xc),
                   "v_x": float(theory[0]), "v_y": float(theory[1]), "omega": float(theory[2])},
    }


def janosi_drawbar_slip(drawbar_n: float, loads_n: np.ndarray, behind_edge_m: np.ndarray, friction: float,
                        janosi_k_m: float, motion_resistance: float,
                        floor_fraction: float = JANOSI_FLOOR_FRACTION) -> float:
    """Straight-line slip i [-] at which the Janosi–Hanamoto traction of the pads balances a drawbar pull.

    In steady straight motion pad i has shear displacement j_i = i·s_i (Wong, Theory of Ground Vehicles §2.5),
    so Σ_i μ N_i [f₀ + (1 − f₀)(1 − exp(−i s_i/K))] = D + f_r Σ N_i, solved for i (``brentq``).

    Args:
        drawbar_n: Drawbar pull D [N].
        loads_n: Station normal loads [N] (measured, so the load transfer is included).
        behind_edge_m: Distance of each station behind the leading edge of its contact patch s_i [m].
        friction: Coulomb μ (with cohesion term) [-].
        janosi_k_m: Shear deformation modulus K [m].
        motion_resistance: f_r [-].
        floor_fraction: f₀, the friction fraction at zero shear (as in the plant).
    """
    need = drawbar_n + motion_resistance * float(np.sum(loads_n))

    def excess(i: float) -> float:
        shear = 1.0 - np.exp(-i * behind_edge_m / janosi_k_m)
        return float(np.sum(friction * loads_n * (floor_fraction + (1.0 - floor_fraction) * shear))) - need

    if excess(0.0) >= 0.0:
        return 0.0
    if excess(1.0) < 0.0:
        return 1.0
    return float(brentq(excess, 0.0, 1.0, xtol=1e-10))


def run_drawbar(plant: MujocoPlant, speed_mps: float, drawbar_n: float, *, spin_up_s: float = 3.0,
                average_s: float = 1.0, sample_s: float = 0.1) -> dict[str, float]:
    """Drive straight at ``speed_mps`` against a drawbar pull; return the measured slip and the Janosi prediction."""
    plant.drawbar_force_n = drawbar_n
    try:
        plant.reset(np.zeros(3))
        plant.step(speed_mps, speed_mps, spin_up_s)
        v_x, loads = [], []
        for _ in range(max(1, round(average_s / sample_s))):
            v_x.append(plant.step(speed_mps, speed_mps, sample_s).twist[0])
            loads.append(plant.station_loads_n())
    finally:
        plant.drawbar_force_n = 0.0
    p = plant.params
    station_x = np.tile(p.station_x_m + p.com_x_m, 2)
    behind = 0.5 * p.contact_length_m - np.sign(speed_mps) * station_x
    coeff = plant.material_coefficients
    predicted = janosi_drawbar_slip(drawbar_n, np.mean(loads, axis=0), behind, float(coeff["friction"][0]),
                                    float(coeff["janosi_k_m"][0]), float(coeff["motion_resistance"][0]))
    return {"speed_mps": speed_mps, "drawbar_n": drawbar_n, "slip": 1.0 - float(np.mean(v_x)) / speed_mps,
            "slip_janosi": predicted}


@contextmanager
def slope(plant: MujocoPlant, uphill_rad: float = 0.0, side_rad: float = 0.0) -> Iterator[MujocoPlant]:
    """Turn the plant's flat plane into a uniform slope by tilting gravity: ground rising by ``uphill_rad`` along
    +x (a vehicle at yaw 0 faces uphill) or by ``side_rad`` along +y (its left side up). Restored on exit."""
    gravity = plant.model.opt.gravity
    saved = gravity.copy()
    g = float(np.linalg.norm(saved))
    gravity[:] = (-g * math.sin(uphill_rad) * math.cos(side_rad), -g * math.sin(side_rad),
                  -g * math.cos(uphill_rad) * math.cos(side_rad))
    try:
        yield plant
    finally:
        gravity[:] = saved


def uphill_speed(plant: MujocoPlant, slope_rad: float, speed_mps: float, *, spin_up_s: float = 5.0,
                 average_s: float = 2.0) -> float:
    """Mean uphill speed [m/s] after ``spin_up_s`` from rest on a slope, both belts commanded ``speed_mps``."""
    with slope(plant, uphill_rad=slope_rad):
        plant.reset(np.zeros(3))
        plant.step(speed_mps, speed_mps, spin_up_s)
        x0 = plant.state().pose[0]
        x1 = plant.step(speed_mps, speed_mps, average_s).pose[0]
    return (x1 - x0) / average_s


#: A slope counts as climbed if the mean uphill speed is at least this fraction of the commanded speed.
CLIMB_SPEED_FRACTION = 0.1


def gradeability_deg(plant: MujocoPlant, speed_mps: float = 1.0, max_deg: int = 45) -> tuple[int, dict[int, float]]:
    """Steepest slope [deg, whole degrees] climbed at ``speed_mps`` commanded (bisection; climbing is monotone in
    the slope), and the uphill speed [m/s] of every slope tried."""
    tried: dict[int, float] = {}

    def climbs(deg: int) -> bool:
        try:
            tried[deg] = uphill_speed(plant, math.radians(deg), speed_mps)
        except PlantDiverged:                # slid down so fast that the plant gave up: not climbed
            tried[deg] = -math.inf
        return tried[deg] >= CLIMB_SPEED_FRACTION * speed_mps

    lo, hi = 0, max_deg + 1                 # climbs(lo) holds, climbs(hi) is taken to fail
    if climbs(max_deg):
        return max_deg, tried
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if climbs(mid) else (lo, mid)
    return lo, tried


def parked_creep_mps(plant: MujocoPlant, slope_rad: float, *, settle_s: float = 2.0, average_s: float = 3.0) -> float:
    """Downhill speed [m/s] of the vehicle parked (zero belt speed) facing uphill, averaged after ``settle_s``."""
    with slope(plant, uphill_rad=slope_rad):
        plant.reset(np.zeros(3))
        x0 = plant.step(0.0, 0.0, settle_s).pose[0]
        x1 = plant.step(0.0, 0.0, average_s).pose[0]
    return (x0 - x1) / average_s


def characterize(material: str, friction: float | None = None, motion_resistance: float | None = None,
                 timestep_s: float | None = None,
                 manoeuvres: Sequence[tuple[float, float]] = DEFAULT_MANOEUVRES,
                 drawbar_fractions: Sequence[float] = DEFAULT_DRAWBAR_FRACTIONS, drawbar_speed_mps: float = 2.0,
                 options: MujocoPlantOptions | None = None, vehicle: VehicleParams = THEMIS) -> dict:
    """Slip characterisation on flat ground of ``material`` (structure: module docstring and README).

    Args:
        material: Material name (:data:`tracksim.physics.materials.MATERIALS`).
        friction: Override the Coulomb μ [-].
        motion_resistance: Override f_r [-] (0 turns it off).
        timestep_s: Physics step [s] (default 0.002).
        manoeuvres: (v_L, v_R) pairs [m/s].
        drawbar_fractions: Drawbar pulls D/W [-] for straight-line slip runs at ``drawbar_speed_mps`` [m/s]
            (Janosi–Hanamoto prediction beside each; empty to skip).
        options: The plant's settings no scenario sets (e.g. ``janosi=False``); its plane material is ``material``.
        vehicle: The vehicle's parameters (default THEMIS).

    Returns:
        ``{"material", "friction", "motion_resistance", "timestep_s", "gauge_m", "contact_length_m",
        "manoeuvres": [{"v_left", "v_right", "y_left", "y_right", "x_c", "omega", "v_x", "v_y", "slip_left",
        "slip_right", "station_loads_n", "theory": {...}}], "drawbar": [{"drawbar_over_weight", "speed_mps",
        "drawbar_n", "slip", "slip_janosi"}]}``, SI units, None where ω ≈ 0.
    """
    mat = _material(material)
    dt = 0.002 if timestep_s is None else float(timestep_s)
    config = MujocoPlantConfig(timestep_s=dt, friction_override=friction, motion_resistance_override=motion_resistance)
    options = (options or MujocoPlantOptions()).model_copy(update={"plane_material": mat.name})
    plant = MujocoPlant(None, config, options=options, vehicle=vehicle)
    results = [run_manoeuvre(plant, vl, vr) for vl, vr in manoeuvres]
    weight = plant.params.total_mass_kg * GRAVITY_MPS2
    drawbar = []
    for fraction in drawbar_fractions:
        run = run_drawbar(plant, drawbar_speed_mps, fraction * weight)
        drawbar.append({"drawbar_over_weight": float(fraction), **run})
    return {
        "material": mat.name,
        "friction": float(plant.material_coefficients["friction"][0]),
        "motion_resistance": float(plant.material_coefficients["motion_resistance"][0]),
        "timestep_s": dt,
        "gauge_m": plant.gauge_m,
        "contact_length_m": plant.params.contact_length_m,
        "manoeuvres": results,
        "drawbar": drawbar,
    }


def format_report(result: dict) -> str:
    """Human-readable table of a :func:`characterize` result."""
    def f(v: float | None, fmt: str = "7.3f") -> str:
        return " " * (int(fmt.split(".")[0]) - 4) + "null" if v is None else format(v, fmt)

    lines = [f"material {result['material']}: μ = {result['friction']:.3f}, f_r = {result['motion_resistance']:.3f}, "
             f"dt = {result['timestep_s'] * 1e3:.1f} ms, gauge {result['gauge_m']:.2f} m, "
             f"contact length {result['contact_length_m']:.2f} m",
             "  v_L    v_R  |    v_x     v_y   omega |    y_L     y_R     x_c | slip_L  slip_R | "
             "theory y_L   y_R     x_c"]
    for r in result["manoeuvres"]:
        t = r["theory"]
        lines.append(f"{r['v_left']:5.2f} {r['v_right']:6.2f} | {r['v_x']:6.3f} {r['v_y']:7.3f} {r['omega']:7.3f} | "
                     f"{f(r['y_left'])} {f(r['y_right'])} {f(r['x_c'])} | {f(r['slip_left'], '6.3f')} "
                     f"{f(r['slip_right'], '7.3f')} |  {f(t['y_left'])} {f(t['y_right'])} {f(t['x_c'])}")
    if result.get("drawbar"):
        lines.append("straight-line drawbar slip:  D/W   slip   Janosi–Hanamoto")
        for r in result["drawbar"]:
            lines.append(f"{'':28s}{r['drawbar_over_weight']:4.2f} {r['slip']:6.4f}  {r['slip_janosi']:6.4f}")
    return "\n".join(lines)


def _opt(value: float | None) -> float | None:
    return None if value is None else float(value)


def _material(name: str) -> Material:
    return material(name)

