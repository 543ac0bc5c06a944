"""Where the results of a scenario run go: one small protocol, :class:`OutputSink`, and its implementations.

The runner (:func:`tracksim.execution.runner.run_scenario`) calls every sink of a run in the same order:
:meth:`OutputSink.begin` once with the :class:`RunContext` (the output directory, the course, the terrain, the
vehicle), :meth:`OutputSink.add_run` with each finished run in task order (run 0 of every controller, then run 1,
…, whatever the number of workers), and :meth:`OutputSink.finish` once with every result and how the run ended
(``"done"``, ``"interrupted"`` by Ctrl-C, or ``"failed"``), also after an interrupt or an error, so that the
finished runs are never lost. A sink whose output is a convenience (the recording, the plots) reports its own
failure in one line on stderr and lets the runs go on (:func:`best_effort`); the CSV tables raise.

Sinks by name (:data:`OUTPUT_SINKS`): ``csv`` (:class:`CsvTables`: ``summary.csv``, ``runs/*.csv``,
``runs/index.csv``), ``geojson`` (:class:`TrajectoriesGeoJson`: ``trajectories.geojson`` of a scenario with a
``[site]``), ``rerun`` (:class:`RerunRecording`: ``recording.rrd`` or a viewer) and ``plots``
(:class:`Plots`: the PNG figures of :func:`tracksim.output.plots.plot_all`). Adding an output is one class with
these three methods and one entry in :data:`OUTPUT_SINKS`.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any, Literal, Protocol

from tracksim.core.metrics import MetricWindow
from tracksim.core.paths import Course
from tracksim.core.trajectory import RunResult
from tracksim.output.files import write_run_csv, write_runs_index, write_summary, write_trajectories_geojson

if TYPE_CHECKING:
    from tracksim.core.geo import SiteFrame
    from tracksim.output.recording import RerunLog, RerunMode, VehicleGeometry
    from tracksim.physics.terrain import Terrain

__all__ = ["OUTPUT_SINKS", "CsvTables", "OutputSink", "Plots", "RerunRecording", "RunContext", "RunStatus",
           "TrajectoriesGeoJson",
           "best_effort", "standard_sinks", "summary_rows"]

#: How a scenario run ended: every run done, Ctrl-C, or an error outside the runs (a run's own failure is its
#: result's status).
RunStatus = Literal["done", "interrupted", "failed"]


@dataclass(frozen=True)
class RunContext:
    """What every sink of one scenario run shares.

    Attributes:
        out_dir: The run's output directory (exists).
        title: Name of the run for viewers, e.g. ``"sand-curved (seed 7)"``.
        course: The reference path.
        terrain: The terrain (MuJoCo plant), else None.
        vehicle: What to draw of the vehicle.
        window: The metrics window (paper eq. 72).
        controllers: The controllers run, in order.
        runs: Runs per controller.
        site: The site frame of a geo-referenced scenario (``[site]``), else None.
    """

    out_dir: FsPath
    title: str
    course: Course
    terrain: Terrain | None
    vehicle: VehicleGeometry
    window: MetricWindow
    controllers: tuple[str, ...]
    runs: int
    site: SiteFrame | None = None


class OutputSink(Protocol):
    """One output of a scenario run (module docstring)."""

    #: False if the sink holds state that a forked worker process must not inherit (native threads, sockets):
    #: the runner then starts its workers fresh instead of forking.
    fork_safe: bool

    def begin(self, context: RunContext) -> None:
        """The run starts: open files or streams, write what does not depend on the runs."""
        ...

    def add_run(self, result: RunResult) -> None:
        """One finished run (called in task order)."""
        ...

    def finish(self, results: Sequence[RunResult], status: RunStatus) -> None:
        """The run ended (``status``) with ``results`` (task order): write what needs all runs and close."""
        ...


def best_effort(what: str, function: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
    """Run an output step whose failure must not cost the runs: report it in one line on stderr and go on."""
    try:
        function(*args, **kwargs)
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        print(f"tracksim: {what} failed ({type(exc).__name__}: {exc}); the runs' CSV and summary are kept",
              file=sys.stderr)


def summary_rows(results: Sequence[RunResult], path: Course,
                 window: MetricWindow | None = None) -> list[dict[str, Any]]:
    """One :func:`tracksim.core.metrics.summarize` row per controller, in order of first appearance."""
    from tracksim.core.metrics import summarize

    by_controller: dict[str, list[RunResult]] = {}
    for result in results:
        by_controller.setdefault(result.controller, []).append(result)
    rows = []
    for group in by_controller.values():
        with_data = [r for r in group if len(r.trajectory) >= 2]
        if with_data:
            row = summarize(with_data, path, window)
            row["runs"] = len(group)
            row["status"] = ", ".join(sorted({r.status for r in group}))
        else:
            row = {"controller": group[0].controller, "runs": len(group), "finished": 0,
                   "status": ", ".join(sorted({r.status for r in group}))}
        rows.append(row)
    return rows


class _ContextSink:
    """A sink that keeps the run's context from :meth:`begin`; by default it does nothing per run (its output
    holds all runs and is written at the end)."""

    fork_safe = True

    def __init__(self) -> None:
        self._context: RunContext | None = None

    def begin(self, context: RunContext) -> None:
        self._context = context

    def add_run(self, result: RunResult) -> None:
        """Nothing per run: the output holds all runs."""


class CsvTables(_ContextSink):
    """``runs/<controller>_run<i>.csv`` as each run arrives; ``summary.csv`` (one row per controller) and
    ``runs/index.csv`` (status and reason of each run) at the end. After an interrupt, the summary marks the
    controllers whose runs were cut short ``interrupted``."""

    def add_run(self, result: RunResult) -> None:
        assert self._context is not None, "begin() first"
        write_run_csv(self._context.out_dir, result, site=self._context.site)

    def finish(self, results: Sequence[RunResult], status: RunStatus) -> None:
        context = self._context
        if context is None:      # the run failed before it began
            return
        rows = summary_rows(results, context.course, context.window) if results else []
        if status != "done":
            by_name = {row["controller"]: row for row in rows}
            for name in context.controllers:
                row = by_name.get(name)
                if row is None:
                    rows.append({"controller": name, "runs": 0, "finished": 0, "status": "interrupted"})
                elif row["runs"] < context.runs:
                    row["status"] = f"{row['status']}, interrupted"
        write_summary(context.out_dir, rows)
        write_runs_index(context.out_dir, results)


class RerunRecording:
    """The Rerun recording (:class:`tracksim.output.recording.RerunLog`): the scene at the start, each run as it
    arrives, closed (a readable ``.rrd``) at the end.

    Args:
        mode: ``"save"`` (``recording.rrd`` in the output directory), ``"spawn"`` (a viewer, and saved) or
            ``"connect"`` (stream to ``url``).
        url: gRPC URL for ``"connect"`` (None: the viewer's default).
    """

    fork_safe = False

    def __init__(self, mode: RerunMode = "save", url: str | None = None) -> None:
        self.mode, self.url = mode, url
        self._log: RerunLog | None = None

    def begin(self, context: RunContext) -> None:
        from tracksim.output.recording import RerunLog

        self._log = RerunLog(self.mode, context.out_dir, self.url, recording_name=context.title)
        self._log.log_scene(context.course, context.terrain, context.vehicle)

    def add_run(self, result: RunResult) -> None:
        if self._log is not None:
            best_effort(f"rerun: logging {result.controller} run {result.run_index}", self._log.log_run, result)

    def finish(self, results: Sequence[RunResult], status: RunStatus) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None


class Plots(_ContextSink):
    """The PNG figures of every run (:func:`tracksim.output.plots.plot_all`: cross-track error, xy, estimates),
    written at the end, also after an interrupt, if any run finished."""

    def finish(self, results: Sequence[RunResult], status: RunStatus) -> None:
        context = self._context
        if context is None or not results:
            return
        from tracksim.output.plots import plot_all

        best_effort("plots", plot_all, context.out_dir, results, context.course, terrain=context.terrain,
                    window=context.window)


class TrajectoriesGeoJson(_ContextSink):
    """``trajectories.geojson`` of a geo-referenced scenario (one with a ``[site]``), written at the end: every
    run's track and the reference path in WGS 84 (:func:`tracksim.output.files.write_trajectories_geojson`);
    nothing without a site."""

    def finish(self, results: Sequence[RunResult], status: RunStatus) -> None:
        context = self._context
        if context is not None and context.site is not None:
            write_trajectories_geojson(context.out_dir, results, context.site, context.course.points_xy)


def standard_sinks(rerun: RerunMode = "save", rerun_url: str | None = None,
                   plots: bool = True) -> tuple[OutputSink, ...]:
    """The outputs of ``tracksim run``: the CSV tables, the GeoJSON tracks (with a ``[site]``), the Rerun recording
    unless ``rerun`` is ``"off"`` (:class:`RerunRecording` ``mode`` and ``url``) and the plots if ``plots``."""
    sinks: list[OutputSink] = [CsvTables(), TrajectoriesGeoJson()]
    if rerun != "off":
        sinks.append(RerunRecording(rerun, rerun_url))
    if plots:
        sinks.append(Plots())
    return tuple(sinks)


#: The sinks by the name a command line or a script chooses them with; each class is constructed with no
#: arguments (its defaults) when chosen by name.
OUTPUT_SINKS: dict[str, type[OutputSink]] = {"csv": CsvTables, "geojson": TrajectoriesGeoJson, "rerun": RerunRecording,
                                             "plots": Plots}
