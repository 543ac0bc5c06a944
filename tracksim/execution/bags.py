"""rosbag2 export of a run directory: one bag per run (``tracksim.output.rosbag``), written from the run's files.

A run directory holds the runs' trajectories (``runs/*.csv``), ``meta.json`` (seed, the effective plant, terrain,
path and sensor tables) and ``scenario.toml``; the course and the terrain are rebuilt from the scenario under the
run's seed exactly as the runner built them (``tracksim.execution.runner.scenario_world``), and the rebuilt course is
checked against the errors the run recorded, so a bag never pairs a run with another path.
Bags go to ``RUN_DIR/rosbag/<controller>_run<k>/`` (or ``out_dir``).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from tracksim.output.files import read_run_csv
from tracksim.output.rosbag import DEFAULT_NAMES, BagNames, BagSource, write_bag

#: Tables of meta.json that hold the run's effective scenario (with any --set applied).
_EFFECTIVE_TABLES = ("plant", "terrain", "path", "initial", "sensors")
#: Largest difference between a recorded cross-track error and the rebuilt course's [m] (the CSV keeps 10 digits).
_COURSE_TOLERANCE_M = 1e-6


class ExportError(Exception):
    """A run directory that cannot be exported: one line naming the file and what is wrong."""


def _meta(run_dir: FsPath) -> dict[str, Any]:
    file = run_dir / "meta.json"
    try:
        return json.loads(file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ExportError(f"{run_dir}: not a run directory (no meta.json)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ExportError(f"{file}: cannot be read ({exc})") from None


def run_scenario_of(run_dir: FsPath, meta: dict[str, Any]) -> Any:
    """The scenario a run directory was made with: its ``scenario.toml`` (else the original file named in
    meta.json) with the effective tables of meta.json applied."""
    from tracksim.scenario import ScenarioError, load_scenario, with_overrides

    # The copy first; the original where the copy's relative file references (waypoints, DEM) do not resolve.
    candidates = [f for f in (run_dir / "scenario.toml", FsPath(str(meta.get("scenario_file", "")))) if f.is_file()]
    if not candidates:
        raise ExportError(f"{run_dir}: no scenario.toml to rebuild the course and terrain from")
    scenario, problem = None, None
    for file in candidates:
        try:
            scenario = load_scenario(file)
            break
        except ScenarioError as exc:
            problem = problem or exc
    if scenario is None:
        raise ExportError(f"{run_dir}: the run's scenario does not load ({problem})")
    effective = {table: meta[table] for table in _EFFECTIVE_TABLES if isinstance(meta.get(table), dict)}
    try:
        return with_overrides(scenario, effective, source=f"{run_dir / 'meta.json'}")
    except ScenarioError:
        return scenario  # meta.json of another version: the file as written


def _check_course(course: Any, columns: dict[str, np.ndarray], file: FsPath) -> None:
    """The rebuilt course gives the run's recorded cross-track errors (a few samples along the run)."""
    n = len(columns["time_s"])
    for i in sorted({0, n // 3, 2 * n // 3, n - 1}):
        s = float(columns["s_m"][i])
        _, _, y_e, _ = course.errors(float(columns["x_m"][i]), float(columns["y_m"][i]),
                                     float(columns["yaw_rad"][i]), s, 0.5)
        recorded = float(columns["cross_track_error_m"][i])
        if math.isfinite(recorded) and abs(y_e - recorded) > _COURSE_TOLERANCE_M:
            raise ExportError(f"{file}: the scenario's course does not reproduce the run's cross-track error at "
                              f"t = {columns['time_s'][i]:.2f} s ({y_e:.6f} m vs {recorded:.6f} m recorded): was "
                              f"scenario.toml changed after the run?")


def export_run_dir(run_dir: str | FsPath, *, out_dir: str | FsPath | None = None, names: BagNames = DEFAULT_NAMES,
                   distro: str = "jazzy", storage: str = "mcap", scenario: Any = None,
                   results: Sequence[Any] = ()) -> list[FsPath]:
    """Write one bag per run of ``run_dir`` (module docstring) and return their directories.

    Args:
        run_dir: A directory written by ``tracksim run``.
        out_dir: Where the bags go (default ``RUN_DIR/rosbag``).
        names: Topic names and frames.
        distro: Message definitions: humble, jazzy or kilted.
        storage: mcap or sqlite3.
        scenario: The loaded scenario of the run (default: rebuilt from the directory, :func:`run_scenario_of`).
        results: The runs' results, if still in memory (``tracksim run --rosbag``): their trajectories at full
            precision instead of the CSVs' 10 significant digits (5e-9 m at 40 m from the origin).

    Raises:
        ExportError: not a run directory, no runs, or a scenario that does not match the runs.
    """
    from tracksim import __name__ as package
    from tracksim.execution.runner import scenario_world

    run_dir = FsPath(run_dir)
    meta = _meta(run_dir)
    index_file = run_dir / "runs" / "index.csv"
    try:
        with open(index_file, encoding="utf-8", newline="") as f:
            runs = list(csv.DictReader(f))
    except OSError as exc:
        raise ExportError(f"{index_file}: cannot be read ({exc.strerror or exc})") from None
    if not runs:
        raise ExportError(f"{index_file}: lists no runs")
    scenario = run_scenario_of(run_dir, meta) if scenario is None else scenario
    world = scenario_world(scenario, int(meta["seed"]))
    target_dir = FsPath(out_dir) if out_dir is not None else run_dir / "rosbag"
    in_memory = {(r.controller, r.run_index): r.trajectory.columns for r in results}
    written = []
    for run in runs:
        file = run_dir / "runs" / run["file"]
        columns = in_memory.get((run["controller"], int(run["run_index"]))) or read_run_csv(file)
        if len(columns.get("time_s", ())) == 0:
            continue
        _check_course(world.course, columns, file)
        custom = {"generator": package, "scenario": str(meta.get("scenario", "")), "controller": run["controller"],
                  "run_index": run["run_index"], "seed": run["seed"], "status": run["status"]}
        source = BagSource(columns=columns, course=world.course, terrain=world.terrain,
                           sensors=meta.get("sensors") or {}, site=meta.get("site"), custom_data=custom)
        written.append(write_bag(target_dir / FsPath(run["file"]).stem, source, names=names, distro=distro,
                                 storage=storage))
    if not written:
        raise ExportError(f"{index_file}: no run has any sample to export")
    return written
