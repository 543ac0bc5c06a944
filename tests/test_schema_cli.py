"""``tracksim schema`` (the JSON Schema of scenario files) and ``tracksim run --set`` (dotted-key overrides)."""

from __future__ import annotations

import json
import tomllib

import jsonschema
import pytest

from tracksim import cli
from tracksim.cli.run import parse_overrides
from tracksim.cli.schema import scenario_json_schema
from tracksim.scenario import shipped_scenarios


@pytest.fixture(scope="module")
def validator() -> jsonschema.protocols.Validator:
    document = scenario_json_schema()
    jsonschema.Draft202012Validator.check_schema(document)  # a valid JSON Schema document
    return jsonschema.Draft202012Validator(document)


def test_every_shipped_scenario_validates_against_the_json_schema(validator) -> None:
    files = shipped_scenarios()
    assert len(files) >= 8
    for file in files:
        errors = list(validator.iter_errors(tomllib.loads(file.read_text())))
        assert errors == [], (file.name, [e.message for e in errors])


def test_the_json_schema_rejects_an_unknown_key(validator) -> None:
    data = tomllib.loads(shipped_scenarios()[0].read_text())
    data["terrain"]["amplitud_m"] = 0.1
    assert not validator.is_valid(data)
    data = tomllib.loads(shipped_scenarios()[0].read_text())
    data["stop"]["timeout_s"] = -1.0  # a range on the field reaches the JSON Schema too
    assert not validator.is_valid(data)


def test_schema_command_prints_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out)["title"] == "tracksim scenario"


def test_set_values_are_read_as_toml_else_as_strings() -> None:
    assert parse_overrides(["terrain.amplitude_m=0.1", "runs=3", "sensors.noise=false", "terrain.material=dry-sand",
                            "path.start=[0, 1, 0.5]"], "p") == {
        "terrain.amplitude_m": 0.1, "runs": 3, "sensors.noise": False, "terrain.material": "dry-sand",
        "path.start": [0, 1, 0.5]}


@pytest.mark.parametrize("pair, fragment", [
    ("stop.timeout_s=-1", "stop.timeout_s: -1"),
    ("stop.timeout_z=5", "stop.timeout_z"),
    ("novalue", "is not KEY=VALUE"),
])
def test_bad_set_is_one_line_exit_2(tmp_path, capsys: pytest.CaptureFixture[str], pair: str, fragment: str) -> None:
    code = cli.main(["run", "table3-ideal", "--set", pair, "--out", str(tmp_path / "x"), "--rerun", "off"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and fragment in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_set_changes_the_run(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "short"
    code = cli.main(["run", "table3-ideal", "--controllers", "morin", "--runs", "1", "--rerun", "off", "--no-plots",
                     "--set", "stop.timeout_s=0.5", "--out", str(out)])
    assert code == 1  # the half-second cap times the run out
    assert "timeout" in (out / "summary.csv").read_text()
