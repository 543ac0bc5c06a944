"""The README's "Your own controller" section shows the example files as they are (tests/test_plugins.py runs
them outside the repository with the commands printed there)."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"


def _section(title: str) -> str:
    text = README.read_text(encoding="utf-8")
    return text.split(f"### {title}\n", 1)[1].split("\n### ", 1)[0]


def test_own_controller_section_shows_the_example_scenario_and_the_commands_tested() -> None:
    section = _section("Your own controller")
    blocks = re.findall(r"```toml\n(.*?)```", section, flags=re.S)
    assert blocks and blocks[0] == (REPO / "examples" / "pure_pursuit.toml").read_text(encoding="utf-8")
    for command in ("tracksim run pure_pursuit.toml", "--controllers morin,pure_pursuit:PurePursuit",
                    "--set controllers.pp.lookahead_m=3"):
        assert command in section, command
