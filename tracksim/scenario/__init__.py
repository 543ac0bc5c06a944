"""The scenario system: what a scenario file may say, how it is read, and how it becomes the objects of a run.

:mod:`.schema` declares every key once (type, range, unit, default, meaning); :mod:`.load` reads TOML files into it
and turns every problem into one line; :mod:`.build` turns the validated data into course, terrain, plant,
controllers and sensor; :mod:`.plugins` imports and checks controllers of your own; :mod:`.reference` generates
the scenario reference from the schema; :mod:`.routes` reads route files (GeoJSON, GPX, CSV) and :mod:`.site`
resolves a site (origin, route in the site frame, DEM window, material map) when the file loads. This package's
names are the entry points the rest of tracksim imports.

* :func:`load_scenario` reads and validates a TOML scenario file into a :class:`Scenario`;
  :func:`with_overrides` returns a validated copy with dotted keys changed (``{"terrain.amplitude_m": 0.1}``).
* Every error is a :class:`ScenarioError` whose ``str()`` is one line: ``file: key.path: value — reason``.
* The keys, their ranges, units and meaning are declared once, in :mod:`.schema` (``tracksim schema`` prints them
  as JSON Schema; the README's scenario reference is generated from it).
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path as FsPath
from typing import cast

from tracksim.scenario.build import ControllerSpec, Scenario
from tracksim.scenario.load import (
    ScenarioError,
    apply_overrides,
    format_value,
    load_scenario,
    load_scenario_data,
    read_scenario_header,
    with_controllers,
    with_overrides,
)

__all__ = [
    "SCENARIOS_DIR",
    "ControllerSpec",
    "Scenario",
    "ScenarioError",
    "apply_overrides",
    "format_value",
    "load_scenario",
    "read_scenario_header",
    "load_scenario_data",
    "shipped_scenario",
    "shipped_scenarios",
    "with_controllers",
    "with_overrides",
]

#: The shipped scenarios: ``scenarios/`` of the repository, installed as package data of ``tracksim.scenarios`` (a
#: directory on disk in an editable and in a wheel install alike).
SCENARIOS_DIR = FsPath(cast("os.PathLike[str]", resources.files("tracksim.scenarios")))


def shipped_scenarios() -> list[FsPath]:
    """The scenario files shipped in ``scenarios/``, sorted by name."""
    return sorted(SCENARIOS_DIR.glob("*.toml"))


def shipped_scenario(name: str) -> FsPath | None:
    """The shipped scenario file called ``name`` (its file name without ``.toml``), or None."""
    return next((file for file in shipped_scenarios() if file.stem == name), None)
