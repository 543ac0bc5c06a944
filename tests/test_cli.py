"""The ``tracksim`` command line: list, run (outputs, table, exit codes), reproduce/characterize wiring, bad options."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_scenario import KINEMATIC, assert_one_line_error, mutated, run_cli, write

from tracksim import cli
from tracksim.output.files import read_run_csv
from tracksim.scenario import read_scenario_header, shipped_scenarios

REPO = Path(__file__).resolve().parent.parent


def test_list_prints_one_line_per_shipped_scenario(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, ["list"])
    assert code == 0 and not err
    lines = out.splitlines()
    files = shipped_scenarios()
    assert len(lines) == len(files)
    for line, file in zip(lines, files, strict=True):
        head = read_scenario_header(file)
        assert line.startswith(file.stem)
        assert head["description"] in line and head["plant"] in line


def test_python_dash_m_tracksim_works() -> None:
    proc = subprocess.run([sys.executable, "-m", "tracksim", "list"], capture_output=True, text=True, cwd=REPO,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "sand-curved" in proc.stdout


def test_run_writes_results_and_prints_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = write(tmp_path, KINEMATIC)
    out_dir = tmp_path / "out"
    code, out, err = run_cli(capsys, ["run", str(file), "--out", str(out_dir), "--rerun", "save", "--runs", "2"])
    assert code == 0, err
    assert "Traceback" not in err
    with (out_dir / "summary.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["controller"] for r in rows] == ["morin", "hbz"]
    for row in rows:
        assert row["runs"] == "2" and row["finished"] == "2"
        for key in ("cross_track_mrms_m", "cross_track_mstd_m", "heading_mrms_rad", "heading_mstd_rad",
                    "max_abs_cross_track_m", "mean_time_to_finish_s"):
            assert float(row[key]) >= 0.0
        # the metric window (s >= 1 m) excludes the 0.5 m initial offset from max |y_e|
        expected = 0.0
        for run in (0, 1):
            data = read_run_csv(out_dir / "runs" / f"{row['controller']}_run{run}.csv")
            inside = (data["s_m"] >= 1.0) & (data["s_m"] <= KINEMATIC["path"]["length_m"] - 0.1)
            expected = max(expected, float(np.max(np.abs(data["cross_track_error_m"][inside]))))
        assert float(row["max_abs_cross_track_m"]) == pytest.approx(expected, abs=2e-3)
        assert expected < 0.45
    assert sorted(p.name for p in (out_dir / "runs").glob("*_run*.csv")) == [
        "hbz_run0.csv", "hbz_run1.csv", "morin_run0.csv", "morin_run1.csv"]
    assert (out_dir / "recording.rrd").stat().st_size > 0
    assert list(out_dir.glob("*.png"))
    meta = json.loads((out_dir / "meta.json").read_text(encoding="utf-8"))
    assert meta["seed"] == KINEMATIC["seed"] and meta["status"] == "done" and len(meta["results"]) == 4
    # the table, then where everything is
    assert "morin" in out and "hbz" in out
    assert f"results: {out_dir}" in out and str(out_dir / "recording.rrd") in out and "plots:" in out


def test_run_options_override_the_scenario(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = write(tmp_path, KINEMATIC)
    out_dir = tmp_path / "out"
    code, _, err = run_cli(capsys, ["run", str(file), "--out", str(out_dir), "--rerun", "off", "--controllers",
                                    "hbz", "--runs", "1", "--seed", "11", "--no-plots"])
    assert code == 0, err
    meta = json.loads((out_dir / "meta.json").read_text(encoding="utf-8"))
    assert meta["controllers"] == ["hbz"] and meta["runs"] == 1 and meta["seed"] == 11
    assert not (out_dir / "recording.rrd").exists() and not list(out_dir.glob("*.png"))


def test_default_out_dir_is_under_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    file = write(tmp_path, mutated(KINEMATIC, "runs", 1))
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, ["run", str(file), "--rerun", "off", "--no-plots"])
    assert code == 0, err
    made = list((tmp_path / "runs").glob("tiny-*"))
    assert len(made) == 1 and (made[0] / "summary.csv").exists()
    assert f"results: {Path('runs') / made[0].name}" in out


@pytest.mark.parametrize(("argv", "fragments"), [
    (["run", "{file}", "--runs", "0"], ("--runs", "0")),
    (["run", "{file}", "--runs", "many"], ("--runs", "many")),
    (["run", "{file}", "--seed", "-3"], ("--seed",)),
    (["run", "{file}", "--rerun", "sometimes"], ("--rerun", "sometimes")),
    (["run", "{file}", "--rerun", "off", "extra"], ("--rerun off", "extra")),
    (["run", "{file}", "--controllers", "adrc"], ("{file}", "controllers", '"adrc"', "morin, hbz")),
    (["run", "{file}", "--controllers", "pid"], ("{file}", '"pid"')),
    (["run", "{file}", "--bogus"], ("--bogus",)),
    (["run", "{file}", "--runs", "1000000000"], ("--runs", "1000000000", "[1, 1000]")),
    (["run", "{file}", "--out", ""], ("--out", "''")),
    (["run", "{file}", "--out", "{file}/sub"], ("--out", "{file}/sub", "cannot create")),
    (["run", "{file}", "--out", "{file}"], ("--out", "{file}", "not a directory")),
    (["run"], ("SCENARIO",)),
    (["fly"], ("fly",)),
    ([], ("COMMAND",)),
    (["reproduce", "table4"], ("table4",)),
    (["reproduce", "table3", "--reconstruction", "nope"], ("--reconstruction", "nope", "all")),
    (["reproduce", "table3", "--runs", "0"], ("--runs",)),
    (["reproduce", "table3", "--json", "/no/such/dir/x.json"], ("--json", "/no/such/dir")),
    (["characterize"], ("--material",)),
    (["characterize", "--material", "lava"], ("--material", "lava", "dry-sand")),
    (["characterize", "--material", "dry-sand", "--friction", "-1"], ("--friction", "-1")),
    (["characterize", "--material", "dry-sand", "--timestep", "0.5"], ("--timestep", "0.5")),
])
def test_bad_options_give_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str],
                                          fragments: tuple[str, ...]) -> None:
    file = str(write(tmp_path, KINEMATIC))
    code, out, err = run_cli(capsys, [a.replace("{file}", file) for a in argv])
    assert code == 2
    assert_one_line_error(err, *(f.replace("{file}", file) for f in fragments))
    assert not (tmp_path / "runs").exists()


def test_run_prints_the_output_directory_last(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = write(tmp_path, mutated(KINEMATIC, "runs", 1))
    out_dir = tmp_path / "out"
    code, out, err = run_cli(capsys, ["run", str(file), "--out", str(out_dir), "--rerun", "off", "--no-plots",
                                      "--controllers", "morin,morin"])
    assert code == 0, err
    assert out.splitlines()[-1] == f"results: {out_dir}"
    assert "1 controller(s) × 1 run(s)" in err  # a repeated name runs once and is counted once


def test_help_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, ["run", "--help"])
    assert code == 0 and "--rerun" in out


def test_ctrl_c_exits_130_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    import tracksim.execution.runner

    def interrupted(*args: Any, **kwargs: Any) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(tracksim.execution.runner, "run_scenario", interrupted)
    code, _, err = run_cli(capsys, ["run", str(write(tmp_path, KINEMATIC)), "--out", str(tmp_path / "o")])
    assert code == 130
    assert_one_line_error(err[err.index("\n") + 1:], "interrupted", str(tmp_path / "o"))


class _FakeTable3:
    def __init__(self, name: str, noise: bool, runs: int, seed: int) -> None:
        self.args = (name, noise, runs, seed)

    def format_table(self) -> str:
        return f"TABLE3 {self.args}"

    def to_json_dict(self) -> dict[str, Any]:
        return {"morin": {"ideal": {"mrms": 0.01, "mstd": 0.0, "paper_mrms": 0.013}}, "args": list(self.args)}


def test_reproduce_table3_wiring(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """The CLI passes its options to tracksim.studies.reproduce and prints/writes what comes back."""
    from tracksim.studies import reproduce

    monkeypatch.setattr(reproduce, "table3", lambda name=reproduce.DEFAULT_RECONSTRUCTION, *, noise=False, runs=5,
                        seed=0, progress=None: _FakeTable3(name, noise, runs, seed))
    monkeypatch.setattr(reproduce, "compare_reconstructions",
                        lambda names=None, *, noise=False, runs=5, seed=0, progress=None: f"ALL {noise} {runs}")
    target = tmp_path / "t3.json"
    code, out, err = run_cli(capsys, ["reproduce", "table3", "--json", str(target), "--noise", "--runs", "2"])
    assert code == 0, err
    assert f"TABLE3 ('{reproduce.DEFAULT_RECONSTRUCTION}', True, 2, 0)" in out
    assert json.loads(target.read_text(encoding="utf-8"))["args"] == [reproduce.DEFAULT_RECONSTRUCTION, True, 2, 0]
    name = next(iter(reproduce.RECONSTRUCTIONS))
    code, out, _ = run_cli(capsys, ["reproduce", "table3", "--reconstruction", name, "--runs", "1"])
    assert code == 0 and f"TABLE3 ('{name}', False, 1, 0)" in out
    code, out, _ = run_cli(capsys, ["reproduce", "table3", "--reconstruction", "all", "--runs", "3"])
    assert code == 0 and "ALL False 3" in out


def test_characterize_wiring(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                             monkeypatch: pytest.MonkeyPatch) -> None:
    characterize = pytest.importorskip("tracksim.studies.characterize")
    seen: dict[str, Any] = {}

    def fake(material: str, friction: float | None = None, motion_resistance: float | None = None,
             timestep_s: float | None = None) -> dict[str, Any]:
        seen.update(material=material, friction=friction, motion_resistance=motion_resistance, timestep_s=timestep_s)
        return {"material": material, "expansion_factor": 1.3}

    monkeypatch.setattr(characterize, "characterize", fake)
    monkeypatch.setattr(characterize, "format_report", lambda report: f"REPORT {report['material']}")
    target = tmp_path / "c.json"
    code, out, err = run_cli(capsys, ["characterize", "--material", "dry-sand", "--friction", "0.5",
                                      "--motion-resistance", "0.1", "--timestep", "0.001", "--json", str(target)])
    assert code == 0, err
    assert seen == {"material": "dry-sand", "friction": 0.5, "motion_resistance": 0.1, "timestep_s": 0.001}
    assert "REPORT dry-sand" in out
    assert json.loads(target.read_text(encoding="utf-8"))["expansion_factor"] == 1.3


def test_parser_lists_every_subcommand() -> None:
    text = cli.build_parser().format_help()
    for command in ("run", "list", "reproduce", "characterize"):
        assert command in text


def test_run_exits_1_when_a_run_raises(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    from tracksim.scenario import ControllerSpec

    original = ControllerSpec.build

    def broken_hbz(self: ControllerSpec, gauge_m: float) -> Any:
        if self.name == "hbz":
            raise RuntimeError("boom")
        return original(self, gauge_m)

    file = write(tmp_path, mutated(KINEMATIC, "runs", 1))
    # the loader builds each controller once to validate it; break hbz only for the run
    from tracksim.scenario import load_scenario

    scenario = load_scenario(file)
    import tracksim.scenario

    monkeypatch.setattr(tracksim.scenario, "load_scenario", lambda path: scenario)
    monkeypatch.setattr(ControllerSpec, "build", broken_hbz)
    code, out, err = run_cli(capsys, ["run", str(file), "--out", str(tmp_path / "o"), "--rerun", "off", "--no-plots"])
    assert code == 1
    assert "hbz run 0: error: RuntimeError: boom" in out
    assert "Traceback" not in err and "1 of 2 run(s) did not finish (1 error)" in err
    assert (tmp_path / "o" / "runs" / "morin_run0.csv").exists()


def test_list_shows_names_and_descriptions_and_path_gives_the_files(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, ["list"])
    assert code == 0 and ".toml" not in out and "scenarios/" not in out
    code, out, _ = run_cli(capsys, ["list", "--path"])
    assert code == 0
    files = {line.split()[0]: Path(line.split()[1]) for line in out.splitlines()}
    assert files == {f.stem: f for f in shipped_scenarios()} and all(f.is_file() for f in files.values())


def test_show_prints_the_scenario_file_to_copy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, ["show", "table3-ideal"])
    assert code == 0
    assert out == (REPO / "scenarios" / "table3-ideal.toml").read_text(encoding="utf-8")
    code, out, _ = run_cli(capsys, ["show", "table3-ideal", "--path"])
    assert code == 0 and Path(out.strip()) == REPO / "scenarios" / "table3-ideal.toml"
    code, _, err = run_cli(capsys, ["show", "table9"])
    assert code == 2
    assert_one_line_error(err, "'table9'", "not a shipped scenario", "table3-ideal")


def test_run_takes_a_shipped_scenario_by_name_from_any_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, ["run", "table3-ideal", "--runs", "1", "--controllers", "morin", "--out", "o",
                                      "--rerun", "off", "--no-plots"])
    assert code == 0, err
    assert (tmp_path / "o" / "scenario.toml").read_text() == (REPO / "scenarios" / "table3-ideal.toml").read_text()
    code, _, err = run_cli(capsys, ["run", "table3-idael"])
    assert code == 2
    assert_one_line_error(err, "'table3-idael'", "not a shipped scenario")
    code, _, err = run_cli(capsys, ["run", "table3-idael.toml"])
    assert code == 2
    assert_one_line_error(err, "table3-idael.toml", "not found")


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    from importlib import metadata

    code, out, _ = run_cli(capsys, ["--version"])
    assert code == 0 and out.strip() == f"tracksim {metadata.version('tracksim')}"


# --------------------------------------------------------------------------------------- exit codes, run directories


def test_every_run_diverging_exits_1_with_what_was_seen(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Starting 0.5 m off a course that tolerates 0.2 m: every run is lost at once, and the exit code says so."""
    file = write(tmp_path, mutated(mutated(KINEMATIC, "stop.max_cross_track_m", 0.2), "sensors.noise", False))
    code, out, err = run_cli(capsys, ["run", str(file), "--out", str(tmp_path / "o"), "--rerun", "off",
                                      "--no-plots"])
    assert code == 1
    assert "4 of 4 run(s) did not finish (4 diverged)" in err
    assert "morin run 0: diverged: lost the path: cross-track error 0.5 m > max 0.2 m at t = 0.0 s, " \
           "s = 0.0 m of 6.0 m" in out


def test_a_timeout_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = write(tmp_path, KINEMATIC)
    code, out, err = run_cli(capsys, ["run", str(file), "--out", str(tmp_path / "o"), "--rerun", "off",
                                      "--no-plots", "--max-time", "0.5", "--controllers", "morin", "--runs", "1"])
    assert code == 1 and "(1 timeout)" in err and "morin run 0: timeout" in out


def test_out_onto_a_non_empty_directory_is_refused_unless_overwrite(tmp_path: Path,
                                                                    capsys: pytest.CaptureFixture[str]) -> None:
    file = write(tmp_path, mutated(KINEMATIC, "runs", 1))
    out_dir = tmp_path / "o"
    (out_dir / "runs").mkdir(parents=True)
    (out_dir / "runs" / "pid_run7.csv").write_text("old\n")
    argv = ["run", str(file), "--out", str(out_dir), "--rerun", "off", "--no-plots"]
    code, _, err = run_cli(capsys, argv)
    assert code == 2
    assert_one_line_error(err, str(out_dir), "not empty", "--overwrite")
    assert (out_dir / "runs" / "pid_run7.csv").exists() and not (out_dir / "summary.csv").exists()
    code, _, err = run_cli(capsys, [*argv, "--overwrite"])
    assert code == 0, err
    assert sorted(p.name for p in (out_dir / "runs").iterdir()) == ["hbz_run0.csv", "index.csv", "morin_run0.csv"]


def test_connect_to_an_absent_viewer_fails_fast_in_one_line(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    import socket
    import time

    with socket.socket() as probe:  # a port that nothing listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    file = write(tmp_path, KINEMATIC)
    start = time.monotonic()
    code, _, err = run_cli(capsys, ["run", str(file), "--out", str(tmp_path / "o"), "--rerun", "connect",
                                    f"rerun+http://127.0.0.1:{port}/proxy"])
    assert time.monotonic() - start < 5.0
    assert code == 2
    assert_one_line_error(err, "--rerun connect", f"127.0.0.1:{port}", "no Rerun viewer")
    assert not (tmp_path / "o").exists()


def test_a_broken_pipe_is_silent() -> None:
    proc = subprocess.run(f"{sys.executable} -m tracksim list | head -1", shell=True, capture_output=True, text=True,
                          cwd=REPO, timeout=120, check=False)
    assert proc.stdout.count("\n") == 1 and proc.stderr == ""


def test_after_ctrl_c_the_summary_says_interrupted_and_the_finished_runs_are_plotted(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    from tracksim.execution import runner

    real = runner.run_scenario

    def interrupted_after_the_first_run(*args: Any, **kwargs: Any) -> Any:
        def stop(result: Any) -> None:
            raise KeyboardInterrupt

        return real(*args, **kwargs, on_run=stop)

    monkeypatch.setattr(runner, "run_scenario", interrupted_after_the_first_run)
    file = write(tmp_path, KINEMATIC)
    out_dir = tmp_path / "o"
    code, _, err = run_cli(capsys, ["run", str(file), "--out", str(out_dir), "--rerun", "off"])
    assert code == 130
    with (out_dir / "summary.csv").open(encoding="utf-8") as handle:
        rows = {r["controller"]: r for r in csv.DictReader(handle)}
    assert rows["morin"]["status"] == "finished, interrupted" and rows["morin"]["runs"] == "1"
    assert rows["hbz"]["status"] == "interrupted" and rows["hbz"]["runs"] == "0"
    pngs = sorted(p.name for p in out_dir.glob("*.png"))
    assert pngs
    message = assert_one_line_error(err.split("\n", 1)[1], "interrupted", "summary.csv")
    assert "recording.rrd" not in message and all(name in message for name in pngs)


def test_a_typo_in_a_gain_key_exits_2_before_anything_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = write(tmp_path, mutated(KINEMATIC, "controllers.morin.k22", 1.0))
    code, out, err = run_cli(capsys, ["run", str(file), "--out", str(tmp_path / "o")])
    assert code == 2 and out == ""
    assert_one_line_error(err, str(file), "controllers.morin.k22", "unknown key")
    assert not (tmp_path / "o").exists()
