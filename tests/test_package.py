"""The built wheel is a complete package: installed (not editable) into a fresh virtual environment, it lists, runs
and reproduces from an empty directory, reading its scenarios and vehicle model as package data.

The fresh environment sees the project environment's site-packages through a ``.pth`` line (so numpy, mujoco, … are
not downloaded again) but none of the repository: the wheel is installed with ``--no-deps`` and every command runs
in an empty temporary directory, and the test checks that ``tracksim`` is imported from the fresh environment.
"""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _run(argv: list[str], cwd: Path, timeout_s: float = 300.0) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")} | {"MUJOCO_GL": "disable"}
    return subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout_s, env=env, check=False)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """bin/ of a fresh virtual environment with the wheel of this repository installed."""
    root = tmp_path_factory.mktemp("wheel")
    # Built from a copy: setuptools leaves build/ and *.egg-info beside the sources it builds.
    source = root / "source"
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(".git", ".venv", "build", "runs", "*.egg-info",
                                                                "__pycache__", ".pytest_cache", ".ruff_cache"))
    dist = root / "dist"
    built = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(dist), str(source)], root)
    assert built.returncode == 0, built.stderr
    wheel = next(dist.glob("tracksim-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "tracksim/scenarios/sand-curved.toml" in names and "tracksim/models/themis/params.toml" in names
    venv = root / "venv"
    made = _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], root)
    assert made.returncode == 0, made.stderr
    where = "import sysconfig; print(sysconfig.get_path('purelib'))"
    fresh_site = Path(_run([str(venv / "bin" / "python"), "-c", where], root).stdout.strip())
    (fresh_site / "project-dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    pip = _run([sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install", "--quiet",
                "--no-deps", "--no-index", str(wheel)], root)
    assert pip.returncode == 0, pip.stderr
    return venv / "bin"


@pytest.mark.slow
def test_the_wheel_lists_runs_and_reproduces_from_an_empty_directory(installed: Path, tmp_path: Path) -> None:
    where = _run([str(installed / "python"), "-c", "import tracksim, tracksim.scenarios, tracksim_controllers; "
                  "print(tracksim.__file__, tracksim.scenarios.__file__, tracksim_controllers.__file__)"], tmp_path)
    assert where.returncode == 0, where.stderr
    assert all(Path(f).is_relative_to(installed.parent) for f in where.stdout.split()), where.stdout

    listed = _run([str(installed / "tracksim"), "list"], tmp_path)
    assert listed.returncode == 0, listed.stderr
    assert any(line.startswith("sand-curved ") for line in listed.stdout.splitlines())
    assert "toml" not in listed.stdout  # names and descriptions, not files

    version = _run([str(installed / "tracksim"), "--version"], tmp_path)
    assert version.returncode == 0 and version.stdout.strip().startswith("tracksim 0.")

    # The sand course on the MuJoCo plant, capped at a few simulated seconds to keep the test short.
    ran = _run([str(installed / "tracksim"), "run", "sand-curved", "--runs", "1", "--out", "X", "--max-time", "2",
                "--rerun", "off", "--controllers", "morin"], tmp_path)
    assert "Traceback" not in ran.stderr, ran.stderr
    with (tmp_path / "X" / "summary.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["controller"] for r in rows] == ["morin"] and rows[0]["status"] == "timeout"
    assert (tmp_path / "X" / "scenario.toml").read_text() == (REPO / "scenarios" / "sand-curved.toml").read_text()

    reproduced = _run([str(installed / "tracksim"), "reproduce", "table3", "--runs", "1"], tmp_path)
    assert reproduced.returncode == 0, reproduced.stderr
    assert reproduced.stdout.startswith("Table 3") and "all runs finished" in reproduced.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["X"]
