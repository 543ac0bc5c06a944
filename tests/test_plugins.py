"""Plug-in controllers (``tracksim.scenario.plugins``): a user's class named ``module:Class`` in a scenario or on the
command line, or an installed package's under the ``tracksim.controllers`` entry points, runs like a built-in, and
every problem with it is one line (exit 2) before anything runs."""

from __future__ import annotations

import csv
import json
import pickle
import re
import shutil
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from rerun.chunk import RrdReader

from tracksim import cli
from tracksim.cli.schema import scenario_json_schema
from tracksim.scenario import ScenarioError, load_scenario, with_controllers, with_overrides

REPO = Path(__file__).resolve().parents[1]
EXAMPLE_PY = REPO / "examples" / "pure_pursuit.py"
EXAMPLE_TOML = REPO / "examples" / "pure_pursuit.toml"
TRACKSIM = Path(sys.executable).with_name("tracksim")  # the console script: its sys.path lacks the working dir

SCENARIO = """name = "plug"
[plant]
kind = "kinematic"
y_left_m = 0.85
y_right_m = -0.85
gauge_m = 1.7
[path]
shape = "straight"
length_m = 4.0
[initial]
offset_m = 0.3
[sensors]
noise = false
"""

PLUGINS = '''
import math
from tracksim_controllers.types import Command


class Probe:
    """Drives at 1 m/s with ω = −k·y (a path along x); reports the gauge it was given as a diagnostic."""

    def __init__(self, k=1.0, gauge_m=None):
        if k <= 0:
            raise ValueError(f"k = {k} must be > 0")
        self.k, self.gauge_m = k, gauge_m

    def reset(self):
        pass

    def compute(self, observation, path, dt_s):
        return Command(1.0, -self.k * float(observation.pose[1]))

    def diagnostics(self):
        return {"gauge_m": self.gauge_m}


class NoReset:
    def compute(self, observation, path, dt_s):
        return Command(1.0, 0.0)


class TwoArguments:
    def reset(self):
        pass

    def compute(self, observation, path):
        return Command(1.0, 0.0)


class Strict:
    def __init__(self, speed_mps):
        self.speed_mps = speed_mps

    def reset(self):
        pass

    def compute(self, observation, path, dt_s):
        return Command(self.speed_mps, 0.0)


class Plain:
    """No gauge_m, no diagnostics(): straight ahead at speed_mps."""

    def __init__(self, speed_mps=1.0):
        self.speed_mps = speed_mps

    def reset(self):
        pass

    def compute(self, observation, path, dt_s):
        return Command(self.speed_mps, 0.0)


def not_a_class():
    pass
'''


@pytest.fixture
def plugin_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A working directory holding ``plugs.py`` (and ``boom.py``, which raises on import); sys.path and
    sys.modules are restored afterwards."""
    (tmp_path / "plugs.py").write_text(PLUGINS)
    (tmp_path / "boom.py").write_text('raise RuntimeError("boom at import")\n')
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))
    yield tmp_path
    for name in ("plugs", "boom"):
        sys.modules.pop(name, None)


def _scenario(directory: Path, table: str, extra: str = "") -> Path:
    file = directory / "scenario.toml"
    file.write_text(SCENARIO + "[controllers.pp]\n" + table + "\n" + extra)
    return file


def _rrd_entities(rrd: Path) -> set[str]:
    return {chunk.entity_path for chunk in RrdReader(rrd).stream().to_chunks()}


def _summary(out: Path) -> dict[str, dict[str, str]]:
    with (out / "summary.csv").open(encoding="utf-8") as handle:
        return {row["controller"]: row for row in csv.DictReader(handle)}


def test_the_readme_example_runs_outside_the_repository_by_class_and_by_controllers(tmp_path: Path) -> None:
    """examples/pure_pursuit.{py,toml} copied to a directory outside the repository, run there with the console
    script (whose sys.path does not hold the working directory) as the README says: rows, recording and plots."""
    work = tmp_path / "mine"
    work.mkdir()
    shutil.copy(EXAMPLE_PY, work)
    shutil.copy(EXAMPLE_TOML, work)
    assert not work.resolve().is_relative_to(REPO)

    def tracksim(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([str(TRACKSIM), "run", *args, "--runs", "1"], cwd=work, capture_output=True, text=True,
                              timeout=300, check=False)

    by_class = tracksim("pure_pursuit.toml", "--out", "by-class", "--workers", "2")  # pp and morin in 2 processes
    assert by_class.returncode == 0, by_class.stderr
    # Rerun's own log lines (Rust, ANSI colours) never reach the terminal when saving: only tracksim's lines
    assert all(line.startswith("tracksim: ") for line in by_class.stderr.splitlines()), by_class.stderr
    assert "\x1b[" not in by_class.stderr + by_class.stdout
    rows = _summary(work / "by-class")
    assert list(rows) == ["pp", "morin"]
    assert rows["pp"]["status"] == "finished" and float(rows["pp"]["cross_track_mrms_m"]) < 0.15
    entities = _rrd_entities(work / "by-class" / "recording.rrd")
    assert {"/runs/pp/run0/vehicle", "/runs/pp/run0/trail", "/runs/pp/run0/plots/cross_track"} <= entities
    assert {"cross_track.png", "xy.png"} <= {p.name for p in (work / "by-class").glob("*.png")}
    assert (work / "by-class" / "runs" / "pp_run0.csv").is_file()

    # the same class added from the command line to a scenario without it, its gain changed with --set
    text = EXAMPLE_TOML.read_text()
    (work / "morin-only.toml").write_text(re.sub(r"\[controllers\.pp\].*?\n\n", "", text, flags=re.S))
    added = tracksim("morin-only.toml", "--controllers", "morin,pure_pursuit:PurePursuit",
                     "--set", "controllers.PurePursuit.lookahead_m=1.5", "--out", "by-option")
    assert added.returncode == 0, added.stderr
    rows = _summary(work / "by-option")
    assert list(rows) == ["morin", "PurePursuit"] and rows["PurePursuit"]["status"] == "finished"
    meta = json.loads((work / "by-option" / "meta.json").read_text())
    assert meta["overrides"]["PurePursuit"] == {"class": "pure_pursuit:PurePursuit", "lookahead_m": 1.5}
    assert "/runs/PurePursuit/run0/vehicle" in _rrd_entities(work / "by-option" / "recording.rrd")
    assert (work / "by-option" / "xy.png").is_file()
    # a shorter look-ahead steers harder: a different run, not the file's
    assert rows["PurePursuit"]["cross_track_mrms_m"] != _summary(work / "by-class")["pp"]["cross_track_mrms_m"]


@pytest.mark.parametrize(("table", "key", "value", "reason"), [
    ('class = "nosuch_module:X"', "controllers.pp.class", '"nosuch_module:X"', "No module named 'nosuch_module'"),
    ('class = "boom:X"', "controllers.pp.class", '"boom:X"', "RuntimeError: boom at import"),
    ('class = "plugs:Missing"', "controllers.pp.class", '"plugs:Missing"', "has no Missing"),
    ('class = "plugs:not_a_class"', "controllers.pp.class", '"plugs:not_a_class"', "not a class"),
    ('class = "plugs:NoReset"', "controllers.pp.class", '"plugs:NoReset"', "no reset() method"),
    ('class = "plugs:TwoArguments"', "controllers.pp.class", '"plugs:TwoArguments"', "(observation, path, dt_s)"),
    ('class = "plugs"', "controllers.pp.class", '"plugs"', 'must be "module:Class"'),
    ('class = "plugs:Probe"\nlookahead_m = 3.0', "controllers.pp.lookahead_m", "3.0",
     "takes no keyword argument 'lookahead_m'; it takes: k"),
    ('class = "plugs:Probe"\nk = -2.0', "controllers.pp.k", "-2.0", "raised ValueError: k = -2.0 must be > 0"),
    ('class = "plugs:Strict"', "controllers.pp", "{}", "missing 1 required positional argument: 'speed_mps'"),
    ('class = "plugs:Probe"\ngauge_m = 2.0', "controllers.pp.gauge_m", "2.0", "the track gauge is the plant's"),
    ("k = 1.0", "controllers.pp", "{k = 1.0}", "not a built-in controller (morin, adrc, hbz) nor an installed one"),
])
def test_a_bad_plugin_is_one_line_exit_2_before_anything_runs(
        plugin_dir: Path, capsys: pytest.CaptureFixture[str], table: str, key: str, value: str, reason: str) -> None:
    file = _scenario(plugin_dir, table)
    code = cli.main(["run", str(file), "--out", str(plugin_dir / "out"), "--rerun", "off"])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == "" and "Traceback" not in captured.err
    assert captured.err.strip() == captured.err.strip().splitlines()[0]
    assert captured.err.startswith(f"{file}: {key}: {value} — "), captured.err
    assert reason in captured.err
    assert not (plugin_dir / "out").exists()


def test_a_controller_name_that_cannot_name_files_and_entities_is_refused(plugin_dir: Path) -> None:
    file = plugin_dir / "scenario.toml"
    file.write_text(SCENARIO + '[controllers."my pp"]\nclass = "plugs:Probe"\n')
    with pytest.raises(ScenarioError, match=r"controllers\.my pp: .* a controller name is letters"):
        load_scenario(file)


def test_a_bad_controllers_option_and_set_are_one_line_exit_2(plugin_dir: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    file = _scenario(plugin_dir, 'class = "plugs:Probe"', '[controllers.Plain]\nclass = "plugs:Probe"\n')
    for argv, fragment in ((["--controllers", "plugs:NoReset"], "controllers.NoReset.class"),
                           (["--controllers", "pidd"], "not configured in this scenario"),
                           (["--controllers", "plugs:Plain"], "would be added as table 'Plain', which the scenario"),
                           (["--set", "controllers.pp.kk=2"], "controllers.pp.kk: 2 — Probe() takes no keyword")):
        code = cli.main(["run", str(file), *argv, "--out", str(plugin_dir / "out"), "--rerun", "off"])
        err = capsys.readouterr().err.strip()
        assert code == 2 and "\n" not in err and fragment in err, err
    assert not (plugin_dir / "out").exists()


def test_a_plugin_run_follows_its_law_with_its_arguments_and_the_plants_gauge(plugin_dir: Path) -> None:
    """ω = −k·y at v = 1 m/s from y = 0.3 m on the exact kinematic plant: ẏ = sin ψ, ψ̇ = −k y, so for small angles
    y(t) = 0.3 cos(√k t) (k = 2 from the file, not the constructor's default 1); the gauge it was given is the
    plant's (diagnostics recorded as diag_* columns); a class without gauge_m or diagnostics() runs too."""
    from tracksim.execution.runner import RunSpec, run_scenario
    from tracksim.output.sinks import standard_sinks

    scenario = load_scenario(_scenario(plugin_dir, 'class = "plugs:Probe"\nk = 2.0'))
    scenario, names = with_controllers(scenario, ["pp", "plugs:Plain"], "test")
    scenario = with_overrides(scenario, {"controllers.Plain.speed_mps": 0.5})
    probe, plain = run_scenario(RunSpec(scenario, plugin_dir / "out", outputs=standard_sinks("off", plots=False),
                                        controllers=tuple(names), progress=False))
    assert (probe.controller, probe.status, plain.controller, plain.status) == ("pp", "finished", "Plain",
                                                                                "finished")
    t, y = probe.trajectory["time_s"], probe.trajectory["y_m"]
    assert np.max(np.abs(y - 0.3 * np.cos(np.sqrt(2.0) * t))) < 0.02
    assert np.all(probe.trajectory["diag_gauge_m"] == 1.7)
    # speed_mps = 0.5 set by dotted key: the run finishes within finish_tolerance_m = 0.05 m of the 4 m end
    assert plain.time_to_finish_s == pytest.approx((4.0 - 0.05) / 0.5, abs=0.03)


def test_workers_import_the_class_from_the_load_time_working_directory(plugin_dir: Path, tmp_path_factory) -> None:
    """A pickled spec, as a process pool or Ray sends it, builds in a fresh interpreter started elsewhere."""
    scenario = load_scenario(_scenario(plugin_dir, 'class = "plugs:Probe"\nk = 3.0'))
    (spec,) = scenario.controllers
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    code = ("import pickle, sys; spec = pickle.loads(sys.stdin.buffer.read()); "
            "print(type(spec.build(1.0)).__module__, spec.build(1.0).k)")
    out = subprocess.run([sys.executable, "-c", code], input=pickle.dumps(spec), cwd=elsewhere,
                         capture_output=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr.decode()
    assert out.stdout.decode().split() == ["plugs", "3.0"]


def test_installed_plugins_are_named_like_builtins(plugin_dir: Path) -> None:
    """An entry point of group tracksim.controllers (a dist-info on sys.path, as pip installs one) names the class:
    a table of that name needs no class, and --controllers adds it by name."""
    info = plugin_dir / "site" / "probe_pkg-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: probe-pkg\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[tracksim.controllers]\npp = plugs:Probe\nprobe = plugs:Probe\n")
    sys.path.insert(0, str(plugin_dir / "site"))
    scenario = load_scenario(_scenario(plugin_dir, "k = 0.5"))
    (spec,) = scenario.controllers
    assert (spec.name, spec.class_ref, spec.build(1.0).k) == ("pp", "plugs:Probe", 0.5)
    scenario, names = with_controllers(scenario, ["probe"], "test")
    assert names == ["probe"] and [c.class_ref for c in scenario.controllers] == ["plugs:Probe", "plugs:Probe"]
    with pytest.raises(ScenarioError, match="not an installed plug-in \\(pp, probe\\)"):
        with_controllers(scenario, ["prob"], "test")


def test_sweeps_run_plugins_named_in_their_controllers(plugin_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _scenario(plugin_dir, 'class = "plugs:Probe"')
    sweep = plugin_dir / "sweep.toml"
    sweep.write_text(textwrap.dedent('''\
        base = "scenario.toml"
        controllers = ["pp", "plugs:Plain"]
        seeds = 1
        [set]
        "controllers.pp.k" = 2.0
        [axes]
        "controllers.Plain.speed_mps" = [1.0, 2.0]
        '''))
    assert cli.main(["sweep", str(sweep), "--out", str(plugin_dir / "out"), "--workers", "1"]) == 0, \
        capsys.readouterr().err
    with (plugin_dir / "out" / "results.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert sorted((r["cell"], r["controller"], r["status"]) for r in rows) == [
        ("c0000", "Plain", "finished"), ("c0000", "pp", "finished"),
        ("c0001", "Plain", "finished"), ("c0001", "pp", "finished")]
    # each cell's keyword argument reached its runs: 3.95 m to the finish at 1 and 2 m/s
    finish = {r["cell"]: float(r["time_to_finish_s"]) for r in rows if r["controller"] == "Plain"}
    assert finish == {"c0000": pytest.approx(3.95, abs=0.03), "c0001": pytest.approx(3.95 / 2, abs=0.03)}


def test_the_json_schema_accepts_plugin_tables_and_still_rejects_builtin_typos() -> None:
    validator = jsonschema.Draft202012Validator(scenario_json_schema())
    data = tomllib.loads(EXAMPLE_TOML.read_text())
    assert list(validator.iter_errors(data)) == []
    data["controllers"]["pp"]["class"] = "no colon"
    assert not validator.is_valid(data)
    data = tomllib.loads(EXAMPLE_TOML.read_text())
    data["controllers"]["morin"]["k22"] = 1.0
    assert not validator.is_valid(data)
    data = tomllib.loads(EXAMPLE_TOML.read_text())
    data["controllers"]["my pp"] = {"class": "a:B"}
    assert not validator.is_valid(data)
