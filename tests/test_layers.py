"""The package's layers, read off the source with an AST walk: imports point only down, and nothing imports in a cycle.

Layers, bottom to top (a module may import its own layer and any layer below)::

    tracksim_controllers  (the laws and EKFs; never mujoco, rerun or tracksim)
    tracksim.core         (courses, kinematic plant, sensors, closed loop, metrics)
    tracksim.physics      (MuJoCo vehicle, drive, materials, terrain, terramechanics, MuJoCo plant)
    tracksim.output       (Rerun recording, result files, plots)
    tracksim.scenario     (the scenario system: schema, loading, building, plug-ins, reference)
    tracksim.execution    (runner, process pool and Ray, sweeps and their result files)
    tracksim.studies      (reproduce, characterize, validate, field check)
    tracksim.envs         (Gymnasium environments)
    tracksim.cli          (nothing imports it)
"""

from __future__ import annotations

import ast
import tomllib
from collections import defaultdict
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LAYERS = ("tracksim_controllers", "tracksim.core", "tracksim.physics", "tracksim.output", "tracksim.scenario",
          "tracksim.execution", "tracksim.studies", "tracksim.envs", "tracksim.cli")
# Modules of the tracksim package that belong to no layer: they import nothing of tracksim (the package root and the
# data packages of the shipped scenarios and vehicle models).
UNLAYERED = ("tracksim", "tracksim.__main__", "tracksim.scenarios", "tracksim.scenarios.sweeps", "tracksim.models",
             "tracksim.models.themis")
FORBIDDEN_IN_CONTROLLERS = ("mujoco", "dm_control", "rerun", "tracksim")


SETUPTOOLS = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]


def _source_modules() -> dict[str, Path]:
    """Module name -> file for every module of tracksim/, tracksim_controllers/ and of the directories that
    pyproject.toml's package-dir maps to other import names (scenarios/ and models/ as data packages)."""
    found = {}
    roots = [(REPO / "tracksim", "tracksim"), (REPO / "tracksim_controllers", "tracksim_controllers")] + [
        (REPO / d, p) for p, d in SETUPTOOLS["package-dir"].items()]
    for root, package in roots:
        for file in sorted(root.rglob("*.py")):
            parts = file.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join((package, *parts))] = file
    return found


def _imports(name: str, file: Path) -> set[str]:
    """Absolute names of every module ``file`` imports (relative imports resolved), at any depth in the file."""
    tree = ast.parse(file.read_text(), str(file))
    package = name if file.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            out.add(module)
            out.update(f"{module}.{alias.name}" for alias in node.names)
    return out


def _layer(module: str) -> int | None:
    for i, layer in reversed(list(enumerate(LAYERS))):
        if module == layer or module.startswith(layer + "."):
            return i
    return None


MODULES = _source_modules()


def upward_imports(modules: dict[str, Path] = MODULES) -> list[str]:
    """'a imports b' for every import of a higher layer (or of tracksim from the controllers)."""
    bad = []
    for name, file in modules.items():
        own = _layer(name)
        for imported in _imports(name, file):
            if name.startswith("tracksim_controllers") and imported.split(".")[0] in FORBIDDEN_IN_CONTROLLERS:
                bad.append(f"{name} imports {imported}")
                continue
            target = _layer(imported)
            if own is not None and target is not None and target > own:
                bad.append(f"{name} imports {imported} ({LAYERS[target]} is above {LAYERS[own]})")
            if name in UNLAYERED and name != "tracksim.__main__" and target is not None:
                bad.append(f"{name} imports {imported} (the package root imports no layer)")
    return sorted(set(bad))


def import_cycles(modules: dict[str, Path] = MODULES) -> list[list[str]]:
    """Every cycle of the module import graph (Tarjan's strongly connected components of size > 1)."""
    graph: dict[str, set[str]] = defaultdict(set)
    for name, file in modules.items():
        for imported in _imports(name, file):
            # "from tracksim.core import paths" names the module tracksim.core.paths; keep the longest known name
            while imported and imported not in modules:
                imported = imported.rpartition(".")[0]
            if imported and imported != name and not name.startswith(imported + "."):
                graph[name].add(imported)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in list(modules):
        if v not in index:
            visit(v)
    # Package __init__ files that re-export their own submodules form harmless two-node "cycles" with them.
    return [c for c in cycles if not (len(c) == 2 and c[1].startswith(c[0] + "."))]


def test_every_import_points_down_the_layers() -> None:
    assert upward_imports() == []


def test_no_import_cycle() -> None:
    assert import_cycles() == []


def test_every_module_is_in_a_layer() -> None:
    assert [m for m in MODULES if _layer(m) is None and m not in UNLAYERED] == []


def test_the_check_catches_a_back_import(tmp_path: Path) -> None:
    """A core module importing the runner is reported, and so is the cycle it closes."""
    fake = dict(MODULES)
    back = tmp_path / "back.py"
    back.write_text("from tracksim.execution.runner import run_scenario\n")
    fake["tracksim.core.back"] = back
    runner = tmp_path / "runner.py"
    runner.write_text(MODULES["tracksim.execution.runner"].read_text() + "\nfrom tracksim.core import back\n")
    fake["tracksim.execution.runner"] = runner
    assert any("tracksim.core.back imports tracksim.execution.runner" in b for b in upward_imports(fake))
    assert any("tracksim.core.back" in c and "tracksim.execution.runner" in c for c in import_cycles(fake))


@pytest.mark.parametrize("module", ["mujoco", "rerun", "tracksim.core.sim"])
def test_the_check_catches_a_controller_importing_the_simulator(tmp_path: Path, module: str) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text(f"import {module}\n")
    assert upward_imports({"tracksim_controllers.bad": bad}) == [f"tracksim_controllers.bad imports {module}"]


def test_pyproject_lists_every_package() -> None:
    """setuptools gets an explicit package list (the controllers are mapped to another import name)."""
    packages = {name for name, file in MODULES.items() if file.name == "__init__.py"}
    assert set(SETUPTOOLS["packages"]) == packages
