"""The output-sink protocol: every sink of a run sees begin, each run in task order, and finish with how the run
ended, also after Ctrl-C; a sink added to the registry is chosen by name on the command line."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest
from test_scenario import KINEMATIC, run_cli, write

from tracksim.core.trajectory import RunResult
from tracksim.execution.runner import RunSpec, run_scenario
from tracksim.output import sinks
from tracksim.output.sinks import CsvTables, RunContext, RunStatus
from tracksim.scenario import load_scenario


class Journal:
    """A sink that writes down every call (and a file, as a real sink would)."""

    fork_safe = True
    calls: list[tuple[str, Any]] = []

    def begin(self, context: RunContext) -> None:
        self.calls.append(("begin", (context.controllers, context.runs)))
        self._out = context.out_dir

    def add_run(self, result: RunResult) -> None:
        self.calls.append(("add_run", (result.controller, result.run_index)))

    def finish(self, results: Sequence[RunResult], status: RunStatus) -> None:
        self.calls.append(("finish", (len(results), status)))
        (self._out / "journal.txt").write_text(f"{status} {len(results)}\n", encoding="utf-8")


@pytest.fixture(autouse=True)
def _fresh_journal() -> None:
    Journal.calls = []


def test_a_sink_sees_begin_every_run_in_task_order_and_finish(tmp_path: Path) -> None:
    scenario = load_scenario(write(tmp_path, KINEMATIC))
    results = run_scenario(RunSpec(scenario, tmp_path / "o", outputs=(CsvTables(), Journal()), runs=2,
                                   max_time_s=1.0, progress=False))
    order = [(r.controller, r.run_index) for r in results]
    assert order == [("morin", 0), ("hbz", 0), ("morin", 1), ("hbz", 1)]
    assert Journal.calls == [("begin", (("morin", "hbz"), 2)), *(("add_run", key) for key in order),
                             ("finish", (4, "done"))]
    # only the chosen sinks write: the CSV tables, no recording, no plots
    out = tmp_path / "o"
    assert (out / "summary.csv").exists() and (out / "journal.txt").read_text(encoding="utf-8") == "done 4\n"
    assert not (out / "recording.rrd").exists() and not list(out.glob("*.png"))


def test_after_ctrl_c_every_sink_finishes_with_the_runs_that_finished(tmp_path: Path) -> None:
    scenario = load_scenario(write(tmp_path, KINEMATIC))

    def stop_after_three(result: RunResult) -> None:
        if len([c for c in Journal.calls if c[0] == "add_run"]) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_scenario(RunSpec(scenario, tmp_path / "o", outputs=(CsvTables(), Journal()), runs=2, max_time_s=1.0,
                             progress=False), on_run=stop_after_three)
    assert Journal.calls[-1] == ("finish", (3, "interrupted"))
    summary = (tmp_path / "o" / "summary.csv").read_text(encoding="utf-8")
    rows = dict(line.split(",", 1) for line in summary.splitlines()[1:])
    assert rows["morin"].startswith("2,") and rows["hbz"].startswith("1,")   # hbz has one run of two
    assert rows["hbz"].endswith('"timeout, interrupted"') and not rows["morin"].endswith('interrupted"')


def test_a_registered_sink_is_chosen_by_name_on_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sinks.OUTPUT_SINKS, "journal", Journal)
    file = write(tmp_path, KINEMATIC)
    code, _, _ = run_cli(capsys, ["run", str(file), "--out", str(tmp_path / "o"), "--rerun", "off", "--no-plots",
                                  "--output", "journal"])
    assert code == 0 and (tmp_path / "o" / "journal.txt").read_text(encoding="utf-8") == "done 4\n"
    code, _, err = run_cli(capsys, ["run", str(file), "--out", str(tmp_path / "p"), "--output", "nosuch"])
    assert code == 2 and "--output: 'nosuch' must be one of csv, geojson, rerun, plots, journal" in err
