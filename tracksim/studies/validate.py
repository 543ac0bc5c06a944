"""The physics validation suite of the MuJoCo plant: each test against theory or literature, pass/fail.

A registry (:data:`TESTS`) maps a test name to a :class:`ValidationTest`: which materials it runs on and a
function that runs it on one material and returns :class:`TestResult` rows. A new test (e.g. a soil test of
sinkage or compaction resistance) is one new entry. The experiments reuse
:mod:`tracksim.studies.characterize` (steady manoeuvres, drawbar runs, slopes, the Coulomb and
Janosi–Hanamoto predictions).

Tests (SI units; angles of slopes in degrees, as quoted):

* ``pivot-icr`` (each material): left-track ICR y [m] of a (−1, 1) m/s pivot turn against the quasi-static Coulomb
  balance on the model's own contact points, loads and friction (:mod:`.characterize`; Wong ch. 7); 2 %.
* ``drawbar-slip`` (soils): straight-line slip at D/W = 0.1, 0.2, 0.3 at 2 m/s against Janosi–Hanamoto on the
  measured loads (Wong, *Theory of Ground Vehicles*, §2.5), after 8 s at the pull; 10 % of the prediction, at least
  0.05 percentage points (1 mm/s at 2 m/s) (the prediction assumes the steady shear profile j = i·s; the simulated
  patch is 8 discrete pads).
* ``gradeability`` (each material): steepest slope [deg, 1° resolution] climbed at 1 m/s commanded against the
  traction limit tan θ = μ_eff − f (f: total resistance / weight measured on the flat at 1 m/s); must lie in
  [θ_limit − 1.5°, θ_limit] (the climb criterion is 10 % of the commanded speed, reached just below the limit).
* ``parked-creep`` (each material): speed [m/s] of the vehicle parked on a 20° slope at zero belt speed; 1 mm/s.
* ``side-slope`` (dry sand, 10° and 20°): sideslip per metre travelled at 1 m/s across the slope (heading held)
  against the Janosi–Hanamoto balance of the pads' shear forces with the downhill weight and the resistance; 20 %
  (the balance assumes no yaw moment and one belt speed).
* ``turning-resistance`` (dry sand): coefficient of lateral resistance μ_t = 4 M_r/(W l) (M_r: moment of the pads'
  lateral ground forces about the CoM, l: contact length) from pivot to R/B ≥ 10 against Kitano's empirical
  μ_max/(0.925 + 0.15 R/B) (Wong, *Theory of Ground Vehicles*, §4.2) with μ_max fitted to the turn with the inner
  track stopped (R/B ≈ 0.55). The misfit is reported; the pass criteria are what can be justified: μ_t ≤ μ_eff
  (the full Coulomb moment μ W l/4 bounds it) at every R/B, and μ_t decreasing as R/B grows beyond the fit point,
  the trend Kitano's data and the Janosi shear theory share (Kitano's constants come from other vehicles and soils,
  so the values are not a criterion).
* ``timestep-convergence`` (dry sand): the pivot ICR and the drawbar slip at D/W = 0.2 at dt = 1 ms against
  dt = 2 ms; 1 % for the ICR, 5 % for the slip (a small number, 1.2 %, so 5 % is 0.06 percentage points).

Soil tests, on deformable soil (``MujocoPlantConfig(deformable=True)``, :mod:`tracksim.physics.terramechanics`), a flat
24 m × 8 m field of the material at the plant's 0.1 m soil cells; ``pressure_pa`` is the mean track ground pressure
from the measured pad loads, load / (2 × track width × contact length):

* ``static-sinkage`` (each soft material): mean pad sinkage [m] at rest on fresh soil against Bekker's
  z₀ = (p/(k_c/b + k_φ))^{1/n} (Wong, *Theory of Ground Vehicles*, eq. 2.46); 10 %.
* ``compaction-resistance`` (dry sand, loose sand, sandy loam): steady soil resistance of both tracks [N] at 1 m/s on
  fresh soil (from 4.5 s to 7 s; the track's own resistance excluded) against Bekker's
  R_c = 2 b (k_c/b + k_φ) z₀^{n+1}/(n + 1) at the measured loads; 20 %. Not on snow: its large compaction resistance
  pitches the vehicle (rear stations ≈ 1.14×, front 0.88× the mean load), and the rut takes the depth of the most
  loaded stations, so the soil resistance is ≈ 1.3–1.5× the closed form at the mean pressure (which assumes a
  uniform pressure).
* ``multipass-resistance`` (each soft material): soil resistance of a second straight pass in the ruts of the first
  over the first pass's; below 1. The model's closed form for a second pass at the same pressure (re-compressing
  the elastic rebound, p_u²/(2 k_u) over ∫₀^z₀ p dz; Wong's repetitive loading) is reported; the simulated ratio is
  larger on the sands, where the second pass still deepens the rut where the loads vary along the track.
* ``slip-sinkage`` (loose sand): pad sinkage at 50 % slip (belts at 1 m/s, a drawbar pull that holds the vehicle
  at 0.5 m/s, averaged over the last 2 s of 8 s) against Lyasko's K_s(i) z₀ (K_s = (1 + i)/(1 − 0.5 i)) at the
  measured slip, **per station at its own pressure** (its mean load over its footprint, track width × station
  pitch), so that the pitch of the loaded vehicle (front and rear stations carry different loads) is not read as
  an error; per run the median over the stations of measured / Lyasko. A vehicle digging in is chaotic (a 1e-15
  change of the pressures moves one run's figure by up to 0.09), so the criterion is on the **median over five
  realisations** whose start differs by micrometres (:data:`SLIP_SINKAGE_START_OFFSETS_M`): within 0.2 of 1. The
  previous protocol's figure (one run's mean sinkage against Lyasko at the mean pressure) is reported beside it
  in the inputs (``mean_sinkage_m``, ``mean_pressure_lyasko_m``).
* ``deformable-pivot-icr`` (dry sand): mean |y_ICR| of a (−1, 1) m/s pivot turn on deformable soil (the soil's
  compaction resistance plus the vehicle's track resistance instead of the calibrated f_r) against the paper's field
  estimate 1.3 m; ± 0.15 m.
* ``soil-convergence`` (dry and loose sand): static sinkage and compaction resistance at dt = 1 ms against 2 ms,
  at 0.05 m soil cells against 0.1 m, and with the soil updated every 20 ms (``MujocoPlantOptions(soil_period_s=0.02)``,
  half the soil's cost) against every 10 ms; 10 %.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from scipy.optimize import least_squares

from tracksim.physics import terrain as T
from tracksim.physics import terramechanics as S
from tracksim.physics.materials import MATERIALS
from tracksim.physics.mujoco_plant import JANOSI_FLOOR_FRACTION, MujocoPlant, MujocoPlantConfig, MujocoPlantOptions
from tracksim.physics.vehicle import GRAVITY_MPS2
from tracksim.studies import characterize as ch

#: Settling time of a drawbar run [s]: near the traction limit the shear state needs several seconds to settle
#: (loose sand at D/W = 0.3: slip 43 % after 3 s, 13.2 % after 8 s against the steady prediction 13.3 %).
DRAWBAR_SPIN_UP_S = 8.0
#: Materials that are not soils (no drawbar-slip test: their Janosi K is a rubber pad compliance).
HARD_GROUND = frozenset({"concrete"})


@dataclass
class TestResult:
    """One pass/fail line of the suite (the JSON row).

    Attributes:
        name: Test name (a key of :data:`TESTS`).
        material: Material name.
        inputs: The test's inputs (SI units).
        measured: Measured value.
        theory: Theory or reference value (None where there is none).
        tolerance: Allowed |measured − theory| in ``units`` (None: the criterion is not a tolerance; see ``criterion``).
        units: Units of measured, theory and tolerance.
        passed: Whether the criterion holds.
        criterion: The pass criterion in words.
        plot: Optional series for the report's figure of this test: {"x": [...], "sim": [...], "theory": [...],
            "xlabel", "ylabel"} (not in the JSON).
    """

    name: str
    material: str
    inputs: dict[str, Any]
    measured: float
    theory: float | None
    tolerance: float | None
    units: str
    passed: bool
    criterion: str = ""
    plot: dict[str, Any] | None = field(default=None, repr=False)

    def to_json(self) -> dict[str, Any]:
        row = asdict(self)
        row.pop("plot")
        return row


@dataclass(frozen=True)
class ValidationTest:
    """A registry entry: the materials it applies to and the function that runs it on one material."""

    description: str
    applies_to: Callable[[str], bool]
    run: Callable[[str], list[TestResult]]


def _within(measured: float, theory: float, tolerance: float) -> bool:
    return bool(abs(measured - theory) <= tolerance)


#: The vehicle the suite runs on while :func:`run_suite` runs (``vehicle=``); empty = THEMIS, the plant's default.
_SUITE_VEHICLE: dict[str, Any] = {}


def _plant(material: str, timestep_s: float = 0.002) -> MujocoPlant:
    return MujocoPlant(None, MujocoPlantConfig(timestep_s=timestep_s),
                       options=MujocoPlantOptions(plane_material=material), **_SUITE_VEHICLE)


def _mu_fr(plant: MujocoPlant) -> tuple[float, float]:
    coeff = plant.material_coefficients
    return float(coeff["friction"][0]), float(coeff["motion_resistance"][0])


# ---------------------------------------------------------------------------------------------------- the tests
def pivot_icr(material: str) -> list[TestResult]:
    plant = _plant(material)
    mu, fr = _mu_fr(plant)
    r = ch.run_manoeuvre(plant, -1.0, 1.0)
    theory = float(r["theory"]["y_left"])
    tol = 0.02 * abs(theory)
    return [TestResult("pivot-icr", material, {"contact_length_m": plant.params.contact_length_m,
                                                "gauge_m": plant.gauge_m, "mu": mu, "motion_resistance": fr},
                       float(r["y_left"]), theory, tol, "m", _within(r["y_left"], theory, tol),
                       "within 2 % of the Coulomb balance on the model's own pads and loads")]


def drawbar_slip(material: str, timestep_s: float = 0.002) -> list[TestResult]:
    plant = _plant(material, timestep_s=timestep_s)
    mu, fr = _mu_fr(plant)
    weight = plant.params.total_mass_kg * GRAVITY_MPS2
    rows, sims, theories = [], [], []
    fractions = ch.DEFAULT_DRAWBAR_FRACTIONS
    for fraction in fractions:
        run = ch.run_drawbar(plant, 2.0, fraction * weight, spin_up_s=DRAWBAR_SPIN_UP_S)
        tol = max(0.1 * run["slip_janosi"], 5e-4)
        sims.append(run["slip"])
        theories.append(run["slip_janosi"])
        rows.append(TestResult("drawbar-slip", material, {
            "drawbar_over_weight": fraction, "speed_mps": 2.0, "mu": mu,
            "janosi_k_m": float(plant.material_coefficients["janosi_k_m"][0]), "motion_resistance": fr},
            run["slip"], run["slip_janosi"], tol, "-", _within(run["slip"], run["slip_janosi"], tol),
            "within 10 % (at least 0.05 percentage points) of Janosi–Hanamoto on the measured loads"))
    rows[-1].plot = {"x": list(fractions), "sim": sims, "theory": theories, "xlabel": "drawbar pull D/W [-]",
                     "ylabel": "slip [-]", "title": f"drawbar slip, {material}"}
    return rows


def flat_resistance_coefficient(plant: MujocoPlant, speed_mps: float = 1.0) -> float:
    """Total motion resistance / weight [-] on the flat at a steady ``speed_mps`` (the resistance actuators)."""
    plant.reset(np.zeros(3))
    plant.step(speed_mps, speed_mps, 3.0)
    forces = plant.terrain_layer.resistance_forces_n()
    return float(-forces.sum() / (plant.params.total_mass_kg * GRAVITY_MPS2))


def gradeability(material: str) -> list[TestResult]:
    plant = _plant(material)
    mu, _ = _mu_fr(plant)
    f = flat_resistance_coefficient(plant)
    theory = math.degrees(math.atan(mu - f))
    measured, tried = ch.gradeability_deg(plant, 1.0)
    degs = sorted(tried)
    return [TestResult("gradeability", material, {"mu_eff": mu, "resistance_coefficient": f, "speed_mps": 1.0},
                       float(measured), theory, 1.5, "deg", theory - 1.5 <= measured <= theory,
                       "in [θ_limit − 1.5°, θ_limit], θ_limit = atan(μ_eff − f), climbed = uphill speed ≥ 10 % of "
                       "the command",
                       plot={"x": degs, "sim": [max(tried[d], -1.0) for d in degs], "theory": None, "vline": theory,
                             "xlabel": "slope [deg]", "ylabel": "uphill speed [m/s]",
                             "title": f"gradeability at 1 m/s, {material}"})]


def parked_creep(material: str) -> list[TestResult]:
    plant = _plant(material)
    mu, fr = _mu_fr(plant)
    creep = ch.parked_creep_mps(plant, math.radians(20.0))
    return [TestResult("parked-creep", material, {"slope_deg": 20.0, "mu": mu, "motion_resistance": fr},
                       creep, 0.0, 1e-3, "m/s", _within(creep, 0.0, 1e-3), "below 1 mm/s")]


def _side_slope_theory(plant: MujocoPlant, loads: np.ndarray, slope_rad: float, speed_mps: float) -> float:
    """Sideslip v_y/v_x [-] at which the pads' Janosi–Hanamoto shear forces balance the downhill weight and the
    resistance in steady straight motion across a slope (shear j_i = |u| s_i/V along the slip u = (v_x − V, v_y))."""
    p = plant.params
    mu, fr = _mu_fr(plant)
    k = float(plant.material_coefficients["janosi_k_m"][0])
    behind = 0.5 * p.contact_length_m - np.tile(p.station_x_m + p.com_x_m, 2)
    weight = p.total_mass_kg * GRAVITY_MPS2
    f0 = JANOSI_FLOOR_FRACTION

    def residual(s: np.ndarray) -> np.ndarray:
        u_x, u_y = s[0] * speed_mps, s[1] * speed_mps
        u = math.hypot(u_x, u_y) + 1e-12
        grip = mu * loads * (1.0 - (1.0 - f0) * np.exp(-u * behind / (speed_mps * k)))
        fx, fy = -(grip * u_x / u).sum(), -(grip * u_y / u).sum()
        return np.array([fx - fr * loads.sum(), fy - weight * math.sin(slope_rad)]) / weight

    sol = least_squares(residual, np.array([-0.01, -0.01]), xtol=1e-14, ftol=1e-14, gtol=1e-14)
    slip_x, slip_y = sol.x
    return float(-slip_y / (1.0 + slip_x))


def side_slope(material: str) -> list[TestResult]:
    rows = []
    for deg in (10.0, 20.0):
        plant = _plant(material)
        speed = 1.0
        with ch.slope(plant, side_rad=math.radians(deg)):
            state = plant.reset(np.zeros(3))
            twists, loads = [], []
            for k in range(250):                    # 5 s at 50 Hz, heading held by the belt difference
                turn = -2.0 * state.pose[2]
                state = plant.step(speed - turn, speed + turn, 0.02)
                if k >= 150:
                    twists.append(state.twist)
                    loads.append(plant.station_loads_n())
        v_x, v_y, _ = np.mean(twists, axis=0)
        measured = float(-v_y / v_x)
        theory = _side_slope_theory(plant, np.mean(loads, axis=0), math.radians(deg), speed)
        tol = 0.2 * abs(theory)
        rows.append(TestResult("side-slope", material, {"slope_deg": deg, "speed_mps": speed,
                                                        "mu": _mu_fr(plant)[0], "motion_resistance": _mu_fr(plant)[1]},
                               measured, theory, tol, "m/m", _within(measured, theory, tol),
                               "within 20 % of the Janosi–Hanamoto lateral shear balance"))
    return rows


def _lateral_resistance_moment(plant: MujocoPlant) -> float:
    """|Σ x_i F_y,i| [N m]: moment about the CoM of the lateral (chassis y) ground forces on the vehicle."""
    m, d = plant.model, plant.data
    rot = d.xmat[plant.chassis_body_id].reshape(3, 3)
    com = d.xipos[plant.chassis_body_id]
    ground = m.geom("ground").id
    wrench = np.zeros(6)
    moment = 0.0
    for i in range(d.ncon):
        con = d.contact[i]
        if ground not in (con.geom1, con.geom2) or con.efc_address < 0:
            continue
        mujoco.mj_contactForce(m, d, i, wrench)
        force = con.frame.reshape(3, 3).T @ wrench[:3]         # on geom2, world frame
        if con.geom1 != ground:
            force = -force
        arm = rot.T @ (con.pos - com)
        moment += arm[0] * (rot.T @ force)[1]
    return abs(moment)


def turning_resistance(material: str) -> list[TestResult]:
    plant = _plant(material)
    p = plant.params
    weight = p.total_mass_kg * GRAVITY_MPS2
    points = []
    for v_inner, v_outer in ((-1.0, 1.0), (0.0, 2.0), (1.0, 2.0), (1.5, 2.0), (1.75, 2.0), (1.85, 2.0)):
        plant.reset(np.zeros(3))
        plant.step(v_inner, v_outer, 3.0)
        moments, twists = [], []
        for _ in range(10):
            twists.append(plant.step(v_inner, v_outer, 0.1).twist)
            moments.append(_lateral_resistance_moment(plant))
        v_x, _, omega = np.mean(twists, axis=0)
        r_over_b = abs(v_x / omega) / p.gauge_m
        points.append((r_over_b, 4.0 * float(np.mean(moments)) / (weight * p.contact_length_m)))
    mu_eff = _mu_fr(plant)[0]
    r_fit, mu_fit = points[1]
    mu_max = mu_fit * (0.925 + 0.15 * r_fit)
    rows = []
    for k, (r_over_b, mu_t) in enumerate(points):
        kitano = mu_max / (0.925 + 0.15 * r_over_b)
        passed = mu_t <= mu_eff and (k < 2 or mu_t < points[k - 1][1])
        rows.append(TestResult("turning-resistance", material, {"r_over_b": r_over_b, "mu_max": mu_max,
                                                                "mu_eff": mu_eff,
                                                                "contact_length_m": p.contact_length_m},
                               mu_t, kitano, None, "-", bool(passed),
                               "μ_t ≤ μ_eff at every R/B and decreasing in R/B beyond the fit point R/B ≈ 0.55 "
                               "(the Kitano value is reported, with μ_max fitted there)"))
    xs = [pt[0] for pt in points]
    rows[-1].plot = {"x": xs, "sim": [pt[1] for pt in points],
                     "theory": [mu_max / (0.925 + 0.15 * x) for x in xs], "xlabel": "R/B [-]",
                     "ylabel": "μ_t [-]",
                     "title": f"turning resistance, {material} (Kitano fitted at R/B ≈ 0.55)"}
    return rows


def timestep_convergence(material: str) -> list[TestResult]:
    icr = {dt: ch.run_manoeuvre(_plant(material, timestep_s=dt), -1.0, 1.0)["y_left"] for dt in (0.001, 0.002)}
    weight_fraction = 0.2
    slip = {}
    for dt in (0.001, 0.002):
        plant = _plant(material, timestep_s=dt)
        slip[dt] = ch.run_drawbar(plant, 2.0, weight_fraction * plant.params.total_mass_kg * GRAVITY_MPS2)["slip"]
    inputs = {"timesteps_s": [0.001, 0.002]}
    return [
        TestResult("timestep-convergence", material, {**inputs, "quantity": "pivot y_left"}, icr[0.001],
                   icr[0.002], 0.01 * abs(icr[0.002]), "m", _within(icr[0.001], icr[0.002], 0.01 * abs(icr[0.002])),
                   "pivot ICR at dt = 1 ms within 1 % of dt = 2 ms"),
        TestResult("timestep-convergence", material, {**inputs, "quantity": "drawbar slip",
                                                      "drawbar_over_weight": weight_fraction},
                   slip[0.001], slip[0.002], 0.05 * abs(slip[0.002]), "-",
                   _within(slip[0.001], slip[0.002], 0.05 * abs(slip[0.002])),
                   "drawbar slip at dt = 1 ms within 5 % of dt = 2 ms"),
    ]


# ---------------------------------------------------------------------------------------------------- soil tests
#: The soil tests' ground: flat soft soil 24 m × 8 m (the plant resamples it to its soil cell).
SOIL_FIELD_HALF_M = (12.0, 4.0)
#: Start of the straight runs [m] (7 s at 1 m/s end at x = 0 m, inside the field).
SOIL_START_X_M = -9.0
#: Straight runs on fresh soil: 1 m/s, averaged after the start pit and the start-up slip.
SOIL_SPEED_MPS = 1.0
SOIL_RUN_S = 7.0
SOIL_AVERAGE_FROM_S = 4.5


def _soil_plant(material: str, config: MujocoPlantConfig | None = None,
                options: MujocoPlantOptions | None = None) -> MujocoPlant:
    terrain = T.flat(half_size_m=SOIL_FIELD_HALF_M, resolution=(25, 9), material=material)
    deformable = (config or MujocoPlantConfig()).model_copy(update={"deformable": True})
    return MujocoPlant(terrain, deformable, options=options, **_SUITE_VEHICLE)


def _bekker(material: str) -> S.BekkerSoil:
    """The Bekker parameters of a soft material (the soil tests run on soft materials only)."""
    soil = MATERIALS[material].bekker
    assert soil is not None, f"{material} is not a soft material"
    return soil


def _bekker_inputs(plant: MujocoPlant, material: str, loads_n: np.ndarray) -> dict[str, float]:
    p = plant.params
    soil = _bekker(material)
    return {"pressure_pa": float(np.sum(loads_n)) / (2.0 * p.track_width_m * p.contact_length_m),
            "bekker_n": soil.n, "bekker_kc": soil.k_c, "bekker_kphi": soil.k_phi, "width_m": p.track_width_m,
            "contact_length_m": p.contact_length_m}


def _static(plant: MujocoPlant, material: str) -> tuple[float, float, dict[str, float]]:
    """(mean pad sinkage [m], Bekker's [m], inputs) of the vehicle at rest on fresh soil."""
    plant.reset(np.array([SOIL_START_X_M, 0.0, 0.0]))
    soil = plant.terrain_layer.soil
    inputs = _bekker_inputs(plant, material, soil.load_n)
    theory = float(S.static_sinkage_m(inputs["pressure_pa"], _bekker(material), inputs["width_m"]))
    return float(soil.sinkage_m.mean()), theory, inputs


def _straight_resistance(plant: MujocoPlant, material: str, start_x_m: float = SOIL_START_X_M,
                         run_s: float = SOIL_RUN_S, average_from_s: float = SOIL_AVERAGE_FROM_S
                         ) -> tuple[float, float, dict[str, float]]:
    """(steady soil resistance of both tracks [N], Bekker's compaction resistance [N], inputs) at 1 m/s."""
    plant.reset(np.array([start_x_m, 0.0, 0.0]))
    soil = plant.terrain_layer.soil
    resistance, loads = [], []
    period = 0.02
    for i in range(round(run_s / period)):
        plant.step(SOIL_SPEED_MPS, SOIL_SPEED_MPS, period)
        if (i + 1) * period > average_from_s:
            resistance.append(float(soil.resistance_soil_n.sum()))
            loads.append(soil.load_n.copy())
    mean_loads = np.mean(loads, axis=0)
    inputs = _bekker_inputs(plant, material, mean_loads)
    p = plant.params
    theory = 2.0 * float(S.compaction_resistance_n(0.5 * float(mean_loads.sum()), _bekker(material),
                                                   p.track_width_m, p.contact_length_m))
    return float(np.mean(resistance)), theory, {**inputs, "speed_mps": SOIL_SPEED_MPS}


def _against_closed_form(name: str, material: str, outcome: tuple[float, float, dict[str, float]],
                         relative_tolerance: float, units: str, criterion: str) -> list[TestResult]:
    """One result: ``outcome`` = (measured, closed form, inputs) within ``relative_tolerance`` of the closed form."""
    measured, theory, inputs = outcome
    tol = relative_tolerance * theory
    return [TestResult(name, material, inputs, measured, theory, tol, units, _within(measured, theory, tol), criterion)]


def static_sinkage(material: str) -> list[TestResult]:
    return _against_closed_form("static-sinkage", material, _static(_soil_plant(material), material), 0.1, "m",
                                "mean pad sinkage at rest within 10 % of Bekker's (p/(k_c/b + k_φ))^(1/n) at the "
                                "measured mean track pressure")


def compaction_resistance(material: str) -> list[TestResult]:
    return _against_closed_form("compaction-resistance", material,
                                _straight_resistance(_soil_plant(material), material), 0.2, "N",
                                "steady soil resistance of both tracks at 1 m/s on fresh soil within 20 % of Bekker's "
                                "2 b (k_c/b + k_φ) z₀^(n+1)/(n + 1) at the measured loads")


def multipass_resistance(material: str) -> list[TestResult]:
    plant = _soil_plant(material, MujocoPlantConfig(ruts="shared"))
    first, _, inputs = _straight_resistance(plant, material)
    second, _, _ = _straight_resistance(plant, material)
    soil = _bekker(material)
    z0 = float(S.static_sinkage_m(inputs["pressure_pa"], soil, inputs["width_m"]))
    # Closed form of the model: a second pass at the same pressure re-compresses the elastic rebound p_u/k_u,
    # ∫ along the reload line = p_u²/(2 k_u), against the virgin work k z₀^(n+1)/(n + 1) of the first pass.
    p_u = inputs["pressure_pa"]
    k_u = float(S.unload_stiffness(z0, p_u, soil))
    theory = (p_u * p_u / (2.0 * k_u)) / float(S.compaction_work_per_area(0.0, z0, 0.0, 0.0, soil, inputs["width_m"]))
    ratio = second / first
    return [TestResult("multipass-resistance", material, {**inputs, "unload_k0": soil.unload_k0,
                                                          "unload_au": soil.unload_au, "first_pass_n": first},
                       ratio, theory, None, "-", ratio < 1.0,
                       "second-pass / first-pass soil resistance in the same ruts below 1 (the theory column is "
                       "the repetitive-loading closed form p_u²/(2 k_u) / ∫₀^z₀ p dz, reported)")]


#: Start-x perturbations [m] of the slip-sinkage realisations: micrometres, far below anything physical, enough to
#: change the rounding of every contact and soil update (a vehicle digging in at 50 % slip is chaotic: such a
#: change moves one run's sinkage ratio by up to 0.1, ``bench/soil_sensitivity.py``).
SLIP_SINKAGE_START_OFFSETS_M = (0.0, 1e-6, -1e-6, 2e-6, -2e-6)


def _slip_sinkage_run(material: str, start_x_m: float, target_slip: float, belt_mps: float, run_s: float,
                      average_s: float) -> dict[str, Any]:
    """One 50 %-slip run: slip, the stations' sinkage / Lyasko at their own pressure, and the mean figures."""
    plant = _soil_plant(material)
    state = plant.reset(np.array([start_x_m, 0.0, 0.0]))
    soil = plant.terrain_layer.soil
    period, target_v = 0.02, (1.0 - target_slip) * belt_mps
    pull, sinkage, station_sinkages, speeds, loads = 0.0, [], [], [], []
    gain = 2.0e4        # [N per m/s per s]: the pull integrates the speed error, holding v at (1 − i) V
    for k in range(round(run_s / period)):
        pull = max(0.0, pull + gain * (state.twist[0] - target_v) * period)
        plant.drawbar_force_n = pull
        state = plant.step(belt_mps, belt_mps, period)
        if (k + 1) * period > run_s - average_s:
            sinkage.append(float(soil.sinkage_m.mean()))
            station_sinkages.append(soil.sinkage_m.copy())
            speeds.append(state.twist[0])
            loads.append(soil.load_n.copy())
    plant.drawbar_force_n = 0.0
    slip = 1.0 - float(np.mean(speeds)) / belt_mps
    station_loads = np.mean(loads, axis=0)
    inputs = _bekker_inputs(plant, material, station_loads)
    bekker = _bekker(material)
    station_pressure = station_loads / (plant.params.track_width_m * plant.params.station_pitch_m)
    ratios = np.mean(station_sinkages, axis=0) / S.static_sinkage_m(station_pressure, bekker, inputs["width_m"],
                                                                     slip=slip)
    return {"inputs": inputs, "slip": slip, "ratios": ratios, "mean_sinkage_m": float(np.mean(sinkage)),
            "mean_pressure_lyasko_m": float(S.static_sinkage_m(inputs["pressure_pa"], bekker, inputs["width_m"],
                                                               slip=slip))}


def slip_sinkage(material: str, target_slip: float = 0.5, belt_mps: float = 1.0, run_s: float = 8.0,
                 average_s: float = 2.0, start_offsets_m: Sequence[float] = SLIP_SINKAGE_START_OFFSETS_M
                 ) -> list[TestResult]:
    """Sinkage at 50 % slip against Lyasko (module docstring): per realisation (start x shifted by each of
    ``start_offsets_m``) the median over the stations of sinkage / Lyasko at the station's own pressure; the
    criterion on the median over the realisations. The first realisation's mean-pressure figure is reported."""
    runs = [_slip_sinkage_run(material, SOIL_START_X_M + dx, target_slip, belt_mps, run_s, average_s)
            for dx in start_offsets_m]
    per_run = [float(np.median(run["ratios"])) for run in runs]
    measured = float(np.median(per_run))
    first = runs[0]
    return [TestResult("slip-sinkage", material,
                       {**first["inputs"], "slip": first["slip"], "model": "Lyasko K_s = (1 + i)/(1 − 0.5 i)",
                        "slip_factor": float(S.slip_sinkage_factor(first["slip"])),
                        "stations": int(len(first["ratios"])), "realization_ratios": per_run,
                        "station_ratio_min": float(first["ratios"].min()),
                        "station_ratio_max": float(first["ratios"].max()),
                        "mean_sinkage_m": first["mean_sinkage_m"],
                        "mean_pressure_lyasko_m": first["mean_pressure_lyasko_m"]},
                       measured, 1.0, 0.2, "-", _within(measured, 1.0, 0.2),
                       f"median over {len(runs)} realisations (start x ± µm) of the median over the stations of "
                       "the pad sinkage / Lyasko's K_s(i) z₀ at the station's own pressure within 0.2 of 1 (the "
                       "mean sinkage against Lyasko at the mean pressure, the previous figure, in the inputs)")]


#: The paper's field estimate of the pivot-turn track ICR on dry sand, |y_ICR| [m], and the band it must stay in.
FIELD_PIVOT_ICR_M = 1.3
FIELD_PIVOT_ICR_BAND_M = 0.15


def deformable_pivot_icr(material: str) -> list[TestResult]:
    plant = _soil_plant(material)
    r = ch.run_manoeuvre(plant, -1.0, 1.0)
    measured = 0.5 * (abs(float(r["y_left"])) + abs(float(r["y_right"])))
    return [TestResult("deformable-pivot-icr", material, {"v_left_mps": -1.0, "v_right_mps": 1.0,
                                                          "track_resistance": plant.params.track_resistance,
                                                          "mean_sinkage_m": float(
                                                              plant.terrain_layer.soil.sinkage_m.mean())},
                       measured, FIELD_PIVOT_ICR_M, FIELD_PIVOT_ICR_BAND_M, "m",
                       _within(measured, FIELD_PIVOT_ICR_M, FIELD_PIVOT_ICR_BAND_M),
                       "mean |y_ICR| of a (−1, 1) m/s pivot turn on deformable soil within the paper's field value "
                       "1.3 ± 0.15 m (the dry-sand calibration holds with the soil deforming)")]


def soil_convergence(material: str) -> list[TestResult]:
    base = _soil_plant(material)
    reference = (_static(base, material)[0], _straight_resistance(base, material)[0])
    rows = []
    variants = (("dt", MujocoPlantConfig(timestep_s=0.001), None, {"timesteps_s": [0.001, 0.002]}),
                ("cell", MujocoPlantConfig(soil_cell_m=0.05), None, {"soil_cells_m": [0.05, 0.1]}),
                ("soil period", None, MujocoPlantOptions(soil_period_s=0.02), {"soil_periods_s": [0.02, 0.01]}))
    for what, config, options, inputs in variants:
        plant = _soil_plant(material, config, options)
        values = (_static(plant, material)[0], _straight_resistance(plant, material)[0])
        for quantity, units, value, ref in zip(("static sinkage", "compaction resistance"), ("m", "N"), values,
                                               reference, strict=True):
            tol = 0.1 * abs(ref)
            label = {"dt": "dt = 1 ms vs 2 ms", "cell": "cell 0.05 m vs 0.1 m",
                     "soil period": "soil update every 20 ms vs 10 ms"}[what]
            rows.append(TestResult("soil-convergence", material, {**inputs, "quantity": f"{quantity}, {what}"},
                                   value, ref, tol, units, _within(value, ref, tol),
                                   f"{quantity} at {label} within 10 %"))
    return rows


def _every(_: str) -> bool:
    return True


def _soil(name: str) -> bool:
    return name not in HARD_GROUND


def _only(*names: str) -> Callable[[str], bool]:
    return lambda name: name in names


def _soft(name: str) -> bool:
    return MATERIALS[name].deformable


#: The suite: test name -> entry (run in this order).
TESTS: dict[str, ValidationTest] = {
    "pivot-icr": ValidationTest("pivot-turn ICR vs Coulomb theory", _every, pivot_icr),
    "drawbar-slip": ValidationTest("drawbar pull–slip vs Janosi–Hanamoto", _soil, drawbar_slip),
    "gradeability": ValidationTest("steepest slope climbed at 1 m/s vs the traction limit", _every, gradeability),
    "parked-creep": ValidationTest("parked on 20° at zero belt speed", _every, parked_creep),
    "side-slope": ValidationTest("sideslip across 10° and 20° slopes vs Janosi–Hanamoto", _only("dry-sand"),
                                 side_slope),
    "turning-resistance": ValidationTest("μ_t vs R/B against Kitano", _only("dry-sand"), turning_resistance),
    "timestep-convergence": ValidationTest("pivot ICR and drawbar slip at dt 1 vs 2 ms", _only("dry-sand"),
                                           timestep_convergence),
    "static-sinkage": ValidationTest("sinkage at rest on deformable soil vs Bekker", _soft, static_sinkage),
    "compaction-resistance": ValidationTest("soil resistance at 1 m/s on fresh deformable soil vs Bekker",
                                            _only("dry-sand", "loose-sand", "sandy-loam"), compaction_resistance),
    "multipass-resistance": ValidationTest("second-pass / first-pass soil resistance in the same ruts", _soft,
                                           multipass_resistance),
    "slip-sinkage": ValidationTest("sinkage at 50 % slip vs Lyasko", _only("loose-sand"), slip_sinkage),
    "deformable-pivot-icr": ValidationTest("pivot-turn ICR on deformable dry sand vs the field value",
                                           _only("dry-sand"), deformable_pivot_icr),
    "soil-convergence": ValidationTest("sinkage and compaction resistance at dt 1 vs 2 ms and halved cells",
                                       _only("dry-sand", "loose-sand"), soil_convergence),
}


def run_suite(materials: Sequence[str] | None = None, tests: Iterable[str] | None = None,
              progress: Callable[[str], None] | None = None, vehicle: Any = None) -> list[TestResult]:
    """Run the suite: every test of ``tests`` (default all) on every material of ``materials`` (default all) that
    it applies to. A test that applies only to materials outside the selection is skipped. ``vehicle``: the
    ``VehicleParams`` to test (default THEMIS); the theory values come from its own pads, loads and mass."""
    _SUITE_VEHICLE.clear()
    if vehicle is not None:
        _SUITE_VEHICLE["vehicle"] = vehicle
    try:
        return _run_suite(materials, tests, progress)
    finally:
        _SUITE_VEHICLE.clear()


def _run_suite(materials: Sequence[str] | None, tests: Iterable[str] | None,
               progress: Callable[[str], None] | None) -> list[TestResult]:
    chosen = list(MATERIALS) if not materials else list(materials)
    rows: list[TestResult] = []
    for name in (list(TESTS) if tests is None else list(tests)):
        entry = TESTS[name]
        for material in chosen:
            if entry.applies_to(material):
                start = time.process_time()
                new = entry.run(material)
                rows.extend(new)
                if progress is not None:
                    progress(f"{name} {material}: {time.process_time() - start:.1f} s CPU")
    return rows


def format_line(row: TestResult) -> str:
    """One pass/fail line."""
    theory = "—" if row.theory is None else f"{row.theory:.4g}"
    tol = "" if row.tolerance is None else f" ± {row.tolerance:.2g}"
    detail = ", ".join(f"{k}={_fmt(v)}" for k, v in row.inputs.items() if k in _LINE_INPUTS)
    return (f"{'PASS' if row.passed else 'FAIL'}  {row.name:21s} {row.material:12s} measured {row.measured:.4g} "
            f"theory {theory}{tol} {row.units}" + (f"  ({detail})" if detail else ""))


_LINE_INPUTS = ("drawbar_over_weight", "slope_deg", "r_over_b", "quantity")


def _fmt(value: Any) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def to_json(rows: Sequence[TestResult]) -> dict[str, Any]:
    from tracksim.output.provenance import provenance

    return {"tests": [row.to_json() for row in rows], "passed": all(r.passed for r in rows), "provenance": provenance()}


def write_report(rows: Sequence[TestResult], directory: Path | str) -> Path:
    """Markdown report with a table of every test and a figure for each test that has a series; returns its path."""
    from tracksim.output.files import write_text_atomic
    from tracksim.output.plots import plot_series

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    lines = ["# tracksim validate: physics validation of the MuJoCo plant", "",
             f"{sum(r.passed for r in rows)} of {len(rows)} tests pass. Theory, criteria and sources: "
             "`tracksim/studies/validate.py` (module docstring).", "",
             "| test | material | inputs | measured | theory | tolerance | units | result |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        inputs = ", ".join(f"{k} = {_fmt(v)}" for k, v in r.inputs.items())
        theory = "—" if r.theory is None else f"{r.theory:.4g}"
        tol = "—" if r.tolerance is None else f"{r.tolerance:.2g}"
        lines.append(f"| {r.name} | {r.material} | {inputs} | {r.measured:.4g} | {theory} | {tol} | {r.units} | "
                     f"{'pass' if r.passed else '**FAIL**'} |")
    lines += ["", "Criteria:", ""]
    for name in dict.fromkeys(r.name for r in rows):
        criterion = next(r.criterion for r in rows if r.name == name)
        lines.append(f"- `{name}`: {criterion}.")
    figures = [r for r in rows if r.plot]
    if figures:
        lines += ["", "## Figures", ""]
    for r in figures:
        assert r.plot is not None
        png = plot_series(r.plot, out / f"{r.name}-{r.material}.png")
        lines += [f"![{r.plot['title']}]({png.name})", ""]
    return write_text_atomic(out / "validation.md", "\n".join(lines) + "\n")
