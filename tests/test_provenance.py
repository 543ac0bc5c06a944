"""Reproducible results: what every results JSON records (commit, versions, platform), the version-difference line,
the effective scenario a run directory keeps (every --set applied) with the hashes of the data files it names, the
lock file, and (slow) replication 0 of the committed field check rerun bit for bit."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import tomllib
from pathlib import Path

import pytest

from tracksim.cli import main
from tracksim.output.files import toml_text
from tracksim.output.provenance import provenance, version_differences
from tracksim.scenario import SCENARIOS_DIR, load_scenario, load_scenario_data

REPO = Path(__file__).resolve().parents[1]


def test_provenance_names_the_commit_the_versions_that_change_numbers_and_the_platform():
    record = provenance()
    assert {"python", "numpy", "mujoco", "dm-control"} <= set(record["versions"])
    assert record["platform"] and (record["git"] is None or len(record["git"].removesuffix("-dirty")) == 40)
    assert json.loads(json.dumps(record)) == record


def test_version_differences_list_what_changed_but_not_tracksim_or_the_commit():
    running = {"git": "b", "versions": {"python": "3.11.2", "numpy": "2.4.6", "mujoco": "4.2.0", "tracksim": "0.2"}}
    recorded = {"git": "a", "versions": {"python": "3.11.2", "numpy": "2.4.6", "mujoco": "4.1.0", "tracksim": "0.1"}}
    assert version_differences(recorded, running) == ["mujoco 4.1.0 → 4.2.0"]
    assert version_differences(running, running) == []
    assert version_differences({"root_seed": 0}, running) == ["no versions recorded"]
    assert version_differences(None, running) == []


@pytest.mark.parametrize("name", sorted(p.name for p in SCENARIOS_DIR.glob("*.toml")))
def test_toml_text_round_trips_every_shipped_scenario(name):
    data = tomllib.loads((SCENARIOS_DIR / name).read_text(encoding="utf-8"))
    assert tomllib.loads(toml_text(data, header="a header\nof two lines")) == data


def test_toml_text_writes_keys_and_values_that_need_quoting():
    data = {"name": 'a "quoted" \\ name', "x": -math.inf, "nested": {"odd key": [1, 2.5, {"k": True}]}}
    assert tomllib.loads(toml_text(data)) == data


def test_a_run_directory_keeps_the_effective_scenario_and_the_hashes_of_its_data_files(tmp_path, capsys):
    waypoints = tmp_path / "course.csv"
    waypoints.write_text("x_m,y_m\n0,0\n5,0\n10,2\n", encoding="utf-8")
    scenario_file = tmp_path / "s.toml"
    scenario_file.write_text('name = "s"\n[plant]\nkind = "kinematic"\n[path]\nshape = "waypoints"\n'
                             'file = "course.csv"\n[controllers.morin]\npreset = "paper-sim"\n', encoding="utf-8")
    out = tmp_path / "run"
    assert main(["run", str(scenario_file), "--set", "plant.y_left_m=1.3", "--set", "stop.timeout_s=2",
                 "--runs", "1", "--out", str(out), "--rerun", "off", "--no-plots"]) in (0, 1)
    written = tomllib.loads((out / "scenario.toml").read_text(encoding="utf-8"))
    assert written["plant"]["y_left_m"] == 1.3 and written["stop"]["timeout_s"] == 2
    # the written file is a scenario: loaded next to the original it is the scenario that ran
    rerun = load_scenario_data(written, scenario_file)
    assert rerun.spec == load_scenario(scenario_file).spec.model_copy(
        update={"plant": rerun.spec.plant, "stop": rerun.spec.stop})
    assert rerun.spec.plant.y_left_m == 1.3
    meta = json.loads((out / "meta.json").read_text(encoding="utf-8"))
    assert meta["data_files"]["path.file"] == {"path": str(waypoints),
                                               "sha256": hashlib.sha256(waypoints.read_bytes()).hexdigest()}
    assert {"git", "versions", "platform"} <= set(meta)
    # without overrides the file is copied as it is (comments kept)
    plain = tmp_path / "plain"
    assert main(["run", str(scenario_file), "--set", "stop.timeout_s=2", "--runs", "1", "--out", str(plain),
                 "--rerun", "off", "--no-plots"]) in (0, 1)
    assert main(["run", str(scenario_file), "--runs", "1", "--out", str(plain), "--rerun", "off", "--no-plots",
                 "--max-time", "1", "--overwrite"]) in (0, 1)
    assert (plain / "scenario.toml").read_text(encoding="utf-8") == scenario_file.read_text(encoding="utf-8")


@pytest.mark.parametrize(("lock_file", "required"), [
    ("requirements.lock", {"mujoco", "dm-control", "numpy", "scipy", "scoringrules", "pydantic", "rasterio"}),
    ("requirements-dev.lock", {"mujoco", "dm-control", "numpy", "pytest", "mypy", "ray", "mkdocs", "rosbags"}),
])
def test_the_locks_pin_every_requirement_with_hashes_and_make_installs_them(lock_file, required):
    """make run installs requirements.lock (what tracksim needs), make test requirements-dev.lock (and every extra),
    both with hashes; the runtime lock's versions are the dev lock's."""
    lock = (REPO / lock_file).read_text(encoding="utf-8")
    pins = [line.split(" ")[0] for line in lock.splitlines() if "==" in line and not line.startswith((" ", "#"))]
    assert required <= {p.split("==")[0] for p in pins}
    blocks = lock.split("\n")
    for i, line in enumerate(blocks):
        if "==" in line and not line.startswith((" ", "#")):
            assert blocks[i + 1].strip().startswith("--hash=sha256:"), line
    makefile = (REPO / "Makefile").read_text(encoding="utf-8")
    assert "--require-hashes -r $(LOCK)" in makefile and "--require-hashes -r $(DEV_LOCK)" in makefile
    assert "--no-deps" in makefile
    assert set(pins) <= {f"{k}=={v}" for k, v in _lock_pins("requirements-dev.lock").items()}


def _lock_pins(lock_file: str = "requirements.lock") -> dict[str, str]:
    lock = (REPO / lock_file).read_text(encoding="utf-8")
    return dict(line.split(" ")[0].split("==") for line in lock.splitlines()
                if "==" in line and not line.startswith((" ", "#")))


#: The versions a committed result must have been made with to be compared bit for bit.
_NUMERICAL = ("numpy", "scipy", "mujoco", "dm-control")


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["mujoco", "kinematic"])
def test_replication_0_of_the_committed_field_check_reruns_bit_for_bit(plant):
    """Each experiment's replication 0, rerun from its seed with the committed check's variability and metric
    source, gives the committed CSV's values to the last bit (repr round trip). Runs on the lock's versions (else
    skipped); a committed check made with other versions than the lock's fails, one that records none is skipped:
    regenerate it (make field-check).
    TRACKSIM_FIELD_CHECK_ROOT names another root for results/field-check* (a check of one's own)."""
    import os

    from tracksim.output.provenance import versions
    from tracksim.studies import field_check as fc

    pins, running = _lock_pins(), versions()
    if any(running.get(name) != pins.get(name) for name in _NUMERICAL):
        pytest.skip("not on the lock's versions: " + ", ".join(f"{n} {running.get(n)} (lock {pins.get(n)})"
                                                               for n in _NUMERICAL if running.get(n) != pins.get(n)))
    root = Path(os.environ.get("TRACKSIM_FIELD_CHECK_ROOT", REPO))
    directory = root / fc.REFERENCE_DIRS[plant]
    if not (directory / "replications.csv").is_file() or not (directory / "field_check.json").is_file():
        pytest.skip(f"{directory} holds no finished check")
    with (directory / "replications.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    document = json.loads((directory / "field_check.json").read_text(encoding="utf-8"))
    meta = document["meta"]
    recorded = meta.get("versions") or {}
    if not recorded:
        pytest.skip(f"{directory} records no versions (made before results recorded them): regenerate it with "
                    "make field-check, then this test compares it bit for bit")
    assert all(recorded.get(name) == pins[name] for name in _NUMERICAL), (
        f"{directory} was made with {({n: recorded.get(n) for n in _NUMERICAL})}, the lock pins "
        f"{({n: pins[n] for n in _NUMERICAL})}: regenerate it (make field-check)")
    for experiment in meta["experiments"]:
        committed = [r for r in rows if r["experiment"] == experiment and r["replication"] == "0"]
        assert committed, experiment
        seed = int(committed[0]["seed"])
        assert seed == fc.replication_seed(meta["root_seed"], experiment, 0)
        again = fc.replicate(experiment, seed, document["variability"]["overrides"], replication=0,
                             metrics_from=meta["metrics_from"], plant=meta.get("plant", "mujoco"),
                             max_time_s=meta.get("max_time_s"))
        for old, new in zip(committed, again, strict=True):
            assert old["controller"] == new["controller"]
            for metric in fc.METRICS:
                value = float(old[metric]) if old[metric] else math.nan
                assert (math.isnan(value) and math.isnan(new[metric])) or value == new[metric], \
                    (experiment, old["controller"], metric, old[metric], repr(new[metric]))
