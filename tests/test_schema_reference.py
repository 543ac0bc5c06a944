"""The scenario reference page (docs/reference/scenario.md) is the schema's: generated from it, complete, and on the
page as generated."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Literal

import pytest

from tracksim import cli
from tracksim.cli.schema import scenario_json_schema
from tracksim.scenario import schema
from tracksim.scenario.reference import BEGIN_MARKER, END_MARKER, scenario_reference, with_reference

REFERENCE_PAGE = Path(__file__).resolve().parents[1] / "docs" / "reference" / "scenario.md"
REGENERATE = ("run `make docs-reference` (or `tracksim schema --markdown --readme docs/reference/scenario.md`) and "
              "commit docs/reference/scenario.md")


@pytest.fixture(scope="module")
def reference() -> str:
    return scenario_reference()


def _rows(reference: str) -> dict[str, dict[str, list[str]]]:
    """Section title -> key -> the row's cells (type, range, unit, default, description)."""
    sections: dict[str, dict[str, list[str]]] = {}
    title = ""
    for line in reference.splitlines():
        if line.startswith("#### "):
            title = line[5:]
            sections[title] = {}
        elif line.startswith("| `"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            sections[title][cells[0].strip("`")] = cells[1:]
    return sections


def test_the_reference_page_holds_the_reference_generated_from_the_schema(reference) -> None:
    text = REFERENCE_PAGE.read_text(encoding="utf-8")
    assert BEGIN_MARKER in text and END_MARKER in text, f"the page lost its scenario-reference markers; {REGENERATE}"
    assert with_reference(text, reference) == text, f"the page's reference differs from the schema: {REGENERATE}"


def test_every_key_of_the_json_schema_is_documented(reference) -> None:
    """An independent walk (pydantic's JSON Schema): every property of every table has a row, every kind/shape a
    section. A type the generator does not follow (a new kind of nesting) leaves keys out and fails here."""
    document = scenario_json_schema()
    rows = _rows(reference)
    documented = {key for section in rows.values() for key in section}
    names = set(re.findall(r"`([^`]+)`", " ".join(re.findall(r"^Names: .*$", reference, flags=re.M))))
    tables = [document, *document["$defs"].values()]
    missing = [(t.get("title"), key) for t in tables for key in t.get("properties", {})
               if key not in documented and key not in names]
    assert missing == []
    selectors = {(key, prop["const"]) for t in tables for key, prop in t.get("properties", {}).items()
                 if key in ("kind", "shape") and "const" in prop}
    assert len(selectors) >= 16
    titles = "\n".join(rows)
    for key, value in selectors:
        assert f'{key} = "{value}"' in titles, (key, value)


def test_rows_carry_type_range_unit_default_and_description(reference) -> None:
    rows = _rows(reference)
    assert rows['`[plant]` kind = "mujoco"']["timestep_s"] == [
        "number", "(0, 0.01]", "s", "`0.002`", "MuJoCo physics time step [s]."]
    assert rows["`[sensors]`"]["yaw_noise_rad"][:4] == ["number", "[0, π]", "rad", "`0.0174533`"]
    assert rows["`[initial]`"]["pose"][:4] == ["[number, number, number]", "[-1e7, 1e7] × [-2π, 2π]", "m, rad",
                                               "unset"]
    circle = rows['`[path]` shape = "circle"']
    assert list(circle) == ["shape", "radius_m", "turns", "left", "start"]
    assert rows['`[path]` shape = "waypoints"']["file"][0] == "string"
    assert rows['`[[terrain.features]]` kind = "step"']["height_m"][:4] == ["number", "[-100, 100]", "m", "required"]
    assert "`concrete`" in rows["`[materials]`"]["<name>"][1]
    assert rows["`[materials.<name>]`"]["friction"][:2] == ["number", "[0, 3]"]
    gains = rows["`[controllers.hbz]`"]
    assert gains["preset"][1] == '`"paper-sim"`, `"paper-real"`'
    assert gains["k2"][:3] == ["number", "(0, inf)", "1/s"]
    assert rows["Top level"]["path"][1].startswith('by `shape`: `"straight"`, `"circle"`')
    # Markdown: a "|" inside a description is escaped, "<name>" outside code is not an HTML tag
    assert "\\|d\\|" in gains["max_heading_error_rad"][4]
    assert "[materials.&lt;name&gt;]" not in reference and "[materials.&lt;name>]" in reference


def test_a_key_added_to_a_table_appears_without_changing_the_generator() -> None:
    class Gadget(schema.Table):
        """A gadget."""

        kind: Literal["gadget"] = "gadget"
        """Feature kind: a gadget."""
        reach_m: schema.real("(0, 5] m") = 1.5
        """How far it reaches [m]."""

    class Widget(schema.Table):
        """A widget."""

        kind: Literal["widget"] = "widget"
        """Feature kind: a widget."""
        mode: Literal["a", "b"] = "a"
        """Its mode."""

    class Root(schema.Table):
        """A root."""

        count: schema.integer("[1, 9]") = 3
        """How many."""
        parts: tuple[schema.tagged(Gadget, Widget, selector="kind"), ...] = ()
        """The parts."""

    rows = _rows(scenario_reference(Root))
    assert rows["Top level"]["count"] == ["integer", "[1, 9]", "", "`3`", "How many."]
    assert rows["Top level"]["parts"][:2] == ["array of tables", 'by `kind`: `"gadget"`, `"widget"`']
    assert rows['`[[parts]]` kind = "gadget"']["reach_m"] == ["number", "(0, 5]", "m", "`1.5`",
                                                               "How far it reaches [m]."]
    assert rows['`[[parts]]` kind = "widget"']["mode"][1] == '`"a"`, `"b"`'


def test_readme_command_rewrites_only_the_generated_part(tmp_path, capsys) -> None:
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\nintro\n\n{BEGIN_MARKER}\nstale table\n{END_MARKER}\n\n## after\n", encoding="utf-8")
    assert cli.main(["schema", "--markdown", "--readme", str(readme)]) == 0
    text = readme.read_text(encoding="utf-8")
    assert "stale table" not in text and text.startswith("# title\n\nintro\n\n") and text.endswith("## after\n")
    assert with_reference(text) == text
    assert "rewritten" in capsys.readouterr().out
    assert cli.main(["schema", "--markdown", "--readme", str(readme)]) == 0
    assert "already up to date" in capsys.readouterr().out
    readme.write_text("# no markers\n", encoding="utf-8")
    assert cli.main(["schema", "--markdown", "--readme", str(readme)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(readme) in err and "markers" in err
