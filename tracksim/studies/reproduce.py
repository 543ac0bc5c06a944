"""Reproduction of the paper's simulation study (Table 3): three controllers × four ICR conditions × k runs.

What is fixed by the paper: the ICR kinematic plant (eq. 1–2) with the ICRs of Table 2, the ideal track-speed
split with L = 2 m, the simulation gains and filter tunings of Appendix A (preset ``paper-sim``), k = 5 runs per
cell and the cross-track mRMS/mSTD of eq. 72.

What the paper leaves open is chosen by a :class:`Reconstruction`: the course
of Figure 3 ("large curvatures", left and right turns), the reference speed v_r, the control period and how
Morin's reference point is chosen. Several plausible reconstructions are defined in :data:`RECONSTRUCTIONS`;
:func:`compare_reconstructions` runs them all, and :data:`DEFAULT_RECONSTRUCTION` is the one chosen by
agreement with the paper (see the README). No gain is changed between reconstructions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import tracksim_controllers as controllers
from tracksim.core.figure3 import FIGURE3_PATHS
from tracksim.core.kinematic import TABLE2_CONDITIONS, KinematicPlant
from tracksim.core.metrics import summarize
from tracksim.core.paths import Course, PathError
from tracksim.core.seeding import run_rng, run_seeds
from tracksim.core.sensors import NavSensor, Sensors
from tracksim.core.sim import LoopConfig, run_closed_loop
from tracksim.core.trajectory import RunResult

#: Table 3 of the paper: cross-track mRMS [m] per controller and condition (mSTD ≈ 0 except ADRC Combined 0.055).
PAPER_TABLE3_MRMS_M: dict[str, dict[str, float]] = {
    "morin": {"ideal": 0.013, "outward": 0.317, "forward": 0.092, "combined": 0.191},
    "adrc": {"ideal": 0.016, "outward": 0.022, "forward": 0.106, "combined": 0.097},
    "hbz": {"ideal": 0.031, "outward": 0.19, "forward": 0.129, "combined": 0.112},
}
PAPER_TABLE3_MSTD_M: dict[str, dict[str, float]] = {
    c: {k: (0.055 if (c, k) == ("adrc", "combined") else 0.0) for k in TABLE2_CONDITIONS} for c in PAPER_TABLE3_MRMS_M
}
CONTROLLERS = ("morin", "adrc", "hbz")
CONDITIONS = tuple(TABLE2_CONDITIONS)


@dataclass(frozen=True, slots=True)
class Reconstruction:
    """One reading of what the paper leaves open about its simulation.

    Attributes:
        name: Identifier used on the command line.
        path: Key of :data:`FIGURE3_PATHS`.
        morin_reference: ``"closest"`` (orthogonal projection) or ``"vehicle"`` (reference vehicle at v_r).
        reference_speed_mps: Morin's v_r (ADRC inherits it; HBZ uses its own V_m = 5 m/s) [m/s].
        control_rate_hz: Controller, EKF and sensor rate [Hz].
        description: One line for the comparison table.
    """

    name: str
    path: str
    morin_reference: str = "closest"
    reference_speed_mps: float = 5.0
    control_rate_hz: float = 50.0
    description: str = ""


def _reconstructions() -> dict[str, Reconstruction]:
    described = {
        "arcs-r3": "smooth S-course, arcs R = 3 m",
        "arcs-r2": "smooth S-course, arcs R = 2 m",
        "sine": "sine y = 1.5 sin(2πx/8) m, always turning, R_min 1.0 m",
        "zigzag": "zig-zag waypoint polyline, sharp 45–135° corners",
        "zigzag-r0.3": "zig-zag polyline, corners rounded R = 0.3 m",
        "fig3": "right-angle waypoint course, sharp corners",
        "fig3-r0.3": "right-angle waypoint course, corners rounded R = 0.3 m",
        "fig3-r0.6": "right-angle waypoint course, corners rounded R = 0.6 m",
    }
    out: dict[str, Reconstruction] = {}
    for path, text in described.items():
        out[path] = Reconstruction(path, path, description=f"{text}; Morin at the closest point")
        if path.startswith(("sine", "zigzag", "fig3")):
            out[f"{path}-vehicle"] = Reconstruction(
                f"{path}-vehicle", path, morin_reference="vehicle",
                description=f"{text}; Morin tracks a reference vehicle at v_r")
    return out


RECONSTRUCTIONS: dict[str, Reconstruction] = _reconstructions()
DEFAULT_RECONSTRUCTION = "sine"


@dataclass
class Table3Result:
    """tracksim's Table 3 for one reconstruction, with the paper's values beside it."""

    reconstruction: Reconstruction
    noise: bool
    runs: int
    seed: int
    cells: dict[str, dict[str, dict[str, float | int | str]]] = field(default_factory=dict)

    def to_json_dict(self) -> dict[str, dict[str, dict[str, float]]]:
        """``{controller: {condition: {"mrms", "mstd", "paper_mrms"}}}`` in metres."""
        return {
            c: {k: {"mrms": float(cell["cross_track_mrms_m"]), "mstd": float(cell["cross_track_mstd_m"]),
                    "paper_mrms": PAPER_TABLE3_MRMS_M[c][k]} for k, cell in conds.items()}
            for c, conds in self.cells.items()
        }

    def diverged(self) -> list[str]:
        """Cells in which some run did not finish."""
        return [f"{c}/{k}" for c, conds in self.cells.items() for k, cell in conds.items()
                if cell["finished"] != cell["runs"]]

    def format_table(self) -> str:
        """Aligned text table: tracksim mRMS / mSTD beside the paper's, per controller and condition."""
        rec = self.reconstruction
        lines = [
            f"Table 3 (cross-track error, k = {self.runs} runs, mRMS / mSTD in m) — reconstruction "
            f"'{rec.name}': {rec.description}; measurement noise {'on' if self.noise else 'off'}",
            f"{'':8}" + "".join(f"{k:>28}" for k in CONDITIONS),
            f"{'':8}" + "".join(f"{'tracksim':>15}{'paper':>13}" for _ in CONDITIONS),
        ]
        for c in CONTROLLERS:
            cells = []
            for k in CONDITIONS:
                cell = self.cells[c][k]
                ours = f"{cell['cross_track_mrms_m']:.3f}/{cell['cross_track_mstd_m']:.3f}"
                if cell["finished"] != cell["runs"]:
                    ours = f"!{cell['finished']}/{cell['runs']} " + ours
                paper = f"{PAPER_TABLE3_MRMS_M[c][k]:.3f}/{PAPER_TABLE3_MSTD_M[c][k]:.3f}"
                cells.append(f"{ours:>15}{paper:>13}")
            lines.append(f"{c:8}" + "".join(cells))
        bad = self.diverged()
        lines.append("all runs finished" if not bad else "runs that did not finish: " + ", ".join(bad))
        return "\n".join(lines)


def run_cell(
    controller: str, condition: str, reconstruction: Reconstruction, *, noise: bool = False, runs: int = 5,
    seed: int = 0, path: Course | None = None,
) -> list[RunResult]:
    """k runs of one controller on one Table 2 condition. With ``noise`` each run has its own seed."""
    path = path or FIGURE3_PATHS[reconstruction.path]()
    overrides: dict[str, object] = {}
    if controller in ("morin", "adrc"):
        overrides = {"reference": reconstruction.morin_reference,
                     "reference_speed_mps": reconstruction.reference_speed_mps}
    results = []
    loop = LoopConfig(control_rate_hz=reconstruction.control_rate_hz, timeout_s=600.0)
    start = path.pose_at(0.0)
    for i, run_seed in enumerate(run_seeds(seed, runs)):
        ctrl = controllers.make(controller, "paper-sim", overrides)
        sensor = NavSensor(Sensors(rate_hz=reconstruction.control_rate_hz, noise=noise),
                           run_rng(run_seed))
        results.append(run_closed_loop(
            KinematicPlant.for_condition(condition), ctrl, path, sensor, start, loop,
            run_index=i, seed=run_seed, controller_name=controller))
    return results


def table3(
    reconstruction: str = DEFAULT_RECONSTRUCTION, *, noise: bool = False, runs: int = 5, seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> Table3Result:
    """tracksim's Table 3 for one reconstruction (every controller, every condition, ``runs`` runs each)."""
    if reconstruction not in RECONSTRUCTIONS:
        raise ValueError(f"unknown reconstruction {reconstruction!r}; choose one of {sorted(RECONSTRUCTIONS)}")
    rec = RECONSTRUCTIONS[reconstruction]
    path = FIGURE3_PATHS[rec.path]()
    result = Table3Result(rec, noise, runs, seed)
    for c in CONTROLLERS:
        result.cells[c] = {}
        for k in CONDITIONS:
            if progress:
                progress(f"{rec.name}: {c} / {k}")
            result.cells[c][k] = summarize(run_cell(c, k, rec, noise=noise, runs=runs, seed=seed, path=path), path)
    return result


def paper_findings(result: Table3Result) -> dict[str, bool]:
    """The paper's qualitative findings (and the physics-implied acceptance checks) evaluated on a result."""
    m = {c: {k: float(result.cells[c][k]["cross_track_mrms_m"]) for k in CONDITIONS} for c in CONTROLLERS}
    forward = [m[c]["forward"] for c in CONTROLLERS]
    return {
        "ideal: all < 0.05 m": all(m[c]["ideal"] < 0.05 for c in CONTROLLERS),
        "outward: ADRC < Morin/3": m["adrc"]["outward"] < m["morin"]["outward"] / 3,
        "forward: within 2x": max(forward) <= 2 * min(forward),
        "outward: HBZ < Morin": m["hbz"]["outward"] < m["morin"]["outward"],
        "combined: ADRC, HBZ < Morin": max(m["adrc"]["combined"], m["hbz"]["combined"]) < m["morin"]["combined"],
        "Morin outward within 2x of 0.317": 0.317 / 2 <= m["morin"]["outward"] <= 0.317 * 2,
        "Morin combined within 2x of 0.191": 0.191 / 2 <= m["morin"]["combined"] <= 0.191 * 2,
        "no divergence": not result.diverged(),
    }


def compare_reconstructions(
    names: list[str] | None = None, *, noise: bool = False, runs: int = 5, seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> str:
    """Every reconstruction's Table 3 and the paper's findings checked on each, as text."""
    out = []
    summary = []
    for name in names or list(RECONSTRUCTIONS):
        res = table3(name, noise=noise, runs=runs, seed=seed, progress=progress)
        out.append(res.format_table())
        findings = paper_findings(res)
        summary.append((name, findings))
        out.append("  " + "; ".join(f"{k}: {'yes' if v else 'NO'}" for k, v in findings.items()))
        out.append("")
    keys = list(summary[0][1])
    out.append("Findings per reconstruction (yes = holds):")
    out.append(f"{'':20}" + " | ".join(f"{i + 1}" for i in range(len(keys))))
    for name, f in summary:
        out.append(f"{name:20}" + " | ".join("y" if f[k] else "n" for k in keys))
    out.extend(f"  {i + 1}: {k}" for i, k in enumerate(keys))
    return "\n".join(out)


def figure3_path(kind: str | None = None) -> Course:
    """A reconstruction of the paper's Figure 3 course; by default the chosen one."""
    kind = kind or RECONSTRUCTIONS[DEFAULT_RECONSTRUCTION].path

    if kind not in FIGURE3_PATHS:
        raise PathError(f"unknown Figure-3 path {kind!r}; choose one of {sorted(FIGURE3_PATHS)}")
    return FIGURE3_PATHS[kind]()
