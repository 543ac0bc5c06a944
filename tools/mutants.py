"""Mutation testing of the controllers and the metrics: does the test suite notice a wrong line of maths?

A self-contained AST mutation script (no mutmut/cosmic-ray dependency). Each mutant is one small change of one
source file:

* comparison: ``<`` ↔ ``<=``, ``>`` ↔ ``>=``, ``<`` ↔ ``>``, ``<=`` ↔ ``>=``, ``==`` ↔ ``!=``, ``is`` ↔ ``is not``
* arithmetic: ``+`` ↔ ``−``, ``*`` ↔ ``/``, ``**`` → ``*``, and the same for augmented assignments
* a dropped term: ``a + b`` → ``a`` and → ``b``, ``a − b`` → ``a``
* a sign flip: ``−x`` → ``x``; ``not x`` → ``x``; ``and`` ↔ ``or``
* a constant off by one: 0, 1, 2 → ±1; any other number doubled
* ``min`` ↔ ``max``, ``abs(x)`` → ``x``, ``math.sin`` ↔ ``math.cos``

Not mutated: docstrings, type annotations, and parameter validation (``check_parameters``/``check_choice`` and
their calls, ``raise`` statements): input checking, covered by the schema tests, not maths.

Every mutant runs in a temporary copy of the package directories (the working tree is never touched), in a forked
child of a process that has already imported the third-party packages the tests use (``PRELOADED``: numpy, scipy,
filterpy, pytest, hypothesis, MuJoCo...), so a mutant costs its tests and their collection, not an interpreter
start-up; hypothesis runs derandomised, so outcomes repeat. Stage 1 runs the fast unit tests of the mutated file with
``-x``; a mutant that survives stage 1 gets stage 2, the Table 3 regression test. A mutant whose tests exceed 30 s of
CPU time counts as killed (it made the code hang or diverge). Reports killed / survived and lists the survivors with
file, line and change.

Usage::

    python tools/mutants.py --jobs 2             # every mutant of every target (~1200; 12 min on 2 idle cores)
    python tools/mutants.py --jobs 2 --files tracksim_controllers/hbz.py
    python tools/mutants.py --list               # only enumerate the mutants
    python tools/mutants.py --sample 50 --seed 1 # a random subset, for a quick look
"""

from __future__ import annotations

import argparse
import ast
import copy
import importlib
import json
import os
import random
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Target file (relative to the repository) -> the fast tests that should kill its mutants (stage 1), quickest
#: first (``-x`` stops at the first failure).
EKF_TESTS = ["tests/test_ekf_q.py", "tests/test_ekfs.py"]
LAW_TESTS = ["tests/test_hbz_terms.py", "tests/test_presets_paper.py", "tests/test_controllers.py"]
PROPERTY_TESTS = ["tests/test_properties.py"]
TARGETS: dict[str, list[str]] = {
    "tracksim_controllers/conventions.py": PROPERTY_TESTS + LAW_TESTS + EKF_TESTS,
    "tracksim_controllers/morin.py": LAW_TESTS,
    "tracksim_controllers/hbz.py": LAW_TESTS,
    "tracksim_controllers/adrc.py": LAW_TESTS,
    "tracksim_controllers/icr_ekf.py": EKF_TESTS + LAW_TESTS,
    "tracksim_controllers/disturbance_ekf.py": EKF_TESTS + LAW_TESTS,
    "tracksim_controllers/pose_ekf.py": EKF_TESTS + LAW_TESTS,
    "tracksim_controllers/presets.py": ["tests/test_presets_paper.py", "tests/test_controllers.py"],
    "tracksim_controllers/types.py": LAW_TESTS,
    "tracksim_controllers/__init__.py": ["tests/test_presets_paper.py", "tests/test_controllers.py"],
    "tracksim/core/metrics.py": ["tests/test_metrics.py"],
}
#: Third-party modules imported before the children fork (never mutated).
PRELOADED = ("numpy", "scipy.linalg", "scipy.stats", "scipy.optimize", "scipy.interpolate", "scipy.ndimage",
             "filterpy.kalman", "pytest", "hypothesis", "pydantic", "mujoco", "dm_control.mjcf")
#: Stage 2: slower tests every stage-1 survivor is run against.
STAGE2_TESTS = ["tests/test_reproduce.py::test_table3_cells_stay_within_two_percent_of_the_pinned_values"]

_COMPARE_SWAPS: dict[type, list[type]] = {
    ast.Lt: [ast.LtE, ast.Gt], ast.LtE: [ast.Lt, ast.GtE], ast.Gt: [ast.GtE, ast.Lt], ast.GtE: [ast.Gt, ast.LtE],
    ast.Eq: [ast.NotEq], ast.NotEq: [ast.Eq], ast.Is: [ast.IsNot], ast.IsNot: [ast.Is],
    ast.In: [ast.NotIn], ast.NotIn: [ast.In],
}
_BINOP_SWAPS: dict[type, list[type]] = {
    ast.Add: [ast.Sub], ast.Sub: [ast.Add], ast.Mult: [ast.Div], ast.Div: [ast.Mult], ast.Pow: [ast.Mult],
    ast.FloorDiv: [ast.Div], ast.Mod: [ast.FloorDiv],
}
_SYMBOL = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!=", ast.Is: "is",
           ast.IsNot: "is not", ast.In: "in", ast.NotIn: "not in", ast.Add: "+", ast.Sub: "-", ast.Mult: "*",
           ast.Div: "/", ast.Pow: "**", ast.FloorDiv: "//", ast.Mod: "%"}
_SKIPPED_CALLS = {"check_parameters", "check_choice"}
#: Validation functions (input checking, not maths).
_SKIPPED_FUNCTIONS = {"check_parameters", "check_choice"}


@dataclass(frozen=True)
class Mutant:
    """One mutation: the ``index``-th mutation site of ``path``."""

    path: str
    index: int
    line: int
    change: str


def _call_name(node: ast.Call) -> str:
    func = node.func
    if isinstance(func, ast.Name):
        return func.id
    if isinstance(func, ast.Attribute):
        return func.attr
    return ""


class _Mutator(ast.NodeTransformer):
    """Walks a module in a fixed order; collects mutation sites, or applies the one numbered ``target``."""

    def __init__(self, target: int | None = None) -> None:
        self.target = target
        self.sites: list[tuple[int, str]] = []
        self.applied = False

    def _site(self, node: ast.AST, change: str) -> bool:
        """Register a site; True if it is the one to apply."""
        self.sites.append((getattr(node, "lineno", 0), change))
        hit = self.target == len(self.sites) - 1
        self.applied |= hit
        return hit

    # ---- skipped regions -------------------------------------------------------------------------------------
    def visit_FunctionDef(self, node: ast.FunctionDef) -> ast.AST:
        if node.name in _SKIPPED_FUNCTIONS:
            return node
        # Annotations (``returns``, ``arg.annotation``) are not visited.
        node.body = [self._visit_stmt(s) for s in node.body]
        node.args.defaults = [self.visit(d) for d in node.args.defaults]
        node.args.kw_defaults = [self.visit(d) if d is not None else None for d in node.args.kw_defaults]
        return node

    visit_AsyncFunctionDef = visit_FunctionDef  # type: ignore[assignment]

    def _visit_stmt(self, stmt: ast.stmt) -> ast.stmt:
        if (isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant)
                and isinstance(stmt.value.value, str)):
            return stmt  # docstring
        return self.visit(stmt)

    def visit_Raise(self, node: ast.Raise) -> ast.AST:
        return node

    def visit_AnnAssign(self, node: ast.AnnAssign) -> ast.AST:
        if node.value is not None:
            node.value = self.visit(node.value)
        return node

    def visit_arg(self, node: ast.arg) -> ast.AST:
        return node

    def visit_JoinedStr(self, node: ast.JoinedStr) -> ast.AST:
        return node  # message text

    # ---- mutations -------------------------------------------------------------------------------------------
    def visit_Compare(self, node: ast.Compare) -> ast.AST:
        self.generic_visit(node)
        for i, op in enumerate(node.ops):
            for new in _COMPARE_SWAPS.get(type(op), []):
                if self._site(node, f"{_SYMBOL[type(op)]} -> {_SYMBOL[new]}"):
                    node.ops[i] = new()
        return node

    def visit_BinOp(self, node: ast.BinOp) -> ast.AST:
        self.generic_visit(node)
        op = type(node.op)
        result: ast.AST = node
        for new in _BINOP_SWAPS.get(op, []):
            if self._site(node, f"{_SYMBOL[op]} -> {_SYMBOL[new]}"):
                node.op = new()
        if op in (ast.Add, ast.Sub):
            if self._site(node, f"drop the right term of {_SYMBOL[op]}"):
                result = node.left
            if op is ast.Add and self._site(node, "drop the left term of +"):
                result = node.right
        return result

    def visit_AugAssign(self, node: ast.AugAssign) -> ast.AST:
        self.generic_visit(node)
        op = type(node.op)
        for new in _BINOP_SWAPS.get(op, []):
            if self._site(node, f"{_SYMBOL[op]}= -> {_SYMBOL[new]}="):
                node.op = new()
        return node

    def visit_UnaryOp(self, node: ast.UnaryOp) -> ast.AST:
        self.generic_visit(node)
        if isinstance(node.op, ast.USub) and self._site(node, "sign flip (drop unary -)"):
            return node.operand
        if isinstance(node.op, ast.Not) and self._site(node, "drop not"):
            return node.operand
        return node

    def visit_BoolOp(self, node: ast.BoolOp) -> ast.AST:
        self.generic_visit(node)
        if self._site(node, "and <-> or"):
            node.op = ast.Or() if isinstance(node.op, ast.And) else ast.And()
        return node

    def visit_Constant(self, node: ast.Constant) -> ast.AST:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, int | float):
            return node
        if value in (0, 1, 2):
            for delta in (1, -1):
                if self._site(node, f"constant {value!r} -> {value + delta!r}"):
                    return ast.copy_location(ast.Constant(value + delta), node)
        elif self._site(node, f"constant {value!r} -> {value * 2!r}"):
            return ast.copy_location(ast.Constant(value * 2), node)
        return node

    def visit_Call(self, node: ast.Call) -> ast.AST:
        name = _call_name(node)
        if name in _SKIPPED_CALLS:
            return node
        self.generic_visit(node)
        if isinstance(node.func, ast.Name) and name in ("min", "max"):
            if self._site(node, f"{name} -> {'max' if name == 'min' else 'min'}"):
                node.func = ast.copy_location(ast.Name("max" if name == "min" else "min", ast.Load()), node.func)
        if isinstance(node.func, ast.Name) and name == "abs" and len(node.args) == 1:
            if self._site(node, "abs(x) -> x"):
                return node.args[0]
        if isinstance(node.func, ast.Attribute) and name in ("sin", "cos"):
            if self._site(node, f"{name} -> {'cos' if name == 'sin' else 'sin'}"):
                node.func.attr = "cos" if name == "sin" else "sin"
        return node


def enumerate_mutants(relpath: str, source: str) -> list[Mutant]:
    tree = ast.parse(source)
    mutator = _Mutator()
    mutator.visit(tree)
    return [Mutant(relpath, i, line, change) for i, (line, change) in enumerate(mutator.sites)]


def mutated_source(mutant: Mutant, original: str) -> str:
    """``original`` (the source the mutant was enumerated from) with the mutation applied."""
    tree = ast.parse(original)
    mutator = _Mutator(target=mutant.index)
    tree = mutator.visit(copy.deepcopy(tree))
    assert mutator.applied, mutant
    ast.fix_missing_locations(tree)
    return ast.unparse(tree)


# ---- the temporary copy and the forked test runs ---------------------------------------------------------------
def make_sandbox() -> Path:
    """A copy of the importable packages and the tests, laid out so that ``sys.path[0] = sandbox`` imports them."""
    box = Path(tempfile.mkdtemp(prefix="tracksim-mutants-"))
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(ROOT / "tracksim_controllers", box / "tracksim_controllers", ignore=ignore)
    shutil.copytree(ROOT / "tracksim", box / "tracksim", ignore=ignore)
    shutil.copytree(ROOT / "tests", box / "tests", ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        if (ROOT / name).exists():
            shutil.copy(ROOT / name, box / name)
    shutil.copytree(ROOT / "scenarios", box / "scenarios", ignore=ignore, dirs_exist_ok=True)
    return box


def sandbox_path(box: Path, relpath: str) -> Path:
    return box / relpath


def _run_tests_in_child(box: Path, tests: list[str], timeout_s: float) -> str:
    """'killed', 'survived' or 'timeout': pytest on ``tests`` in a forked child importing from ``box``."""
    pid = os.fork()
    if pid == 0:  # child
        try:
            os.chdir(box)
            sys.path.insert(0, str(box))
            sys.dont_write_bytecode = True
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            import pytest

            code = pytest.main(["-x", "-q", "-p", "no:cacheprovider", "-p", "no:xdist", "-p", "no:randomly",
                                "-W", "ignore", *tests])
            os._exit(0 if code == 0 else 1)
        except BaseException:
            os._exit(1)
    # The limit is on the child's CPU time, so a loaded machine does not turn slow runs into "killed".
    wall_deadline = time.monotonic() + 20.0 * timeout_s
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return "survived" if os.waitstatus_to_exitcode(status) == 0 else "killed"
        if _cpu_seconds(pid) > timeout_s or time.monotonic() > wall_deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return "timeout"
        time.sleep(0.05)


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a running process [s] (Linux /proc; 0 where unavailable)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def tests_for(relpath: str) -> list[str]:
    """The stage-1 tests of a target that exist in this checkout."""
    return [t for t in TARGETS[relpath] if (ROOT / t).exists()]


def run_mutant(box: Path, mutant: Mutant, timeout_s: float, stage2: bool) -> dict[str, object]:
    target = sandbox_path(box, mutant.path)
    original = target.read_text()
    start = time.monotonic()
    try:
        target.write_text(mutated_source(mutant, original))
        outcome = _run_tests_in_child(box, tests_for(mutant.path), timeout_s)
        stage = 1
        if outcome == "survived" and stage2:
            outcome = _run_tests_in_child(box, STAGE2_TESTS, timeout_s)
            stage = 2
    finally:
        target.write_text(original)
    return {**asdict(mutant), "outcome": outcome, "stage": stage, "seconds": round(time.monotonic() - start, 2)}


def _worker(box: Path, mutants: list[Mutant], timeout_s: float, stage2: bool, out_path: Path) -> None:
    with out_path.open("w") as out:
        for m in mutants:
            out.write(json.dumps(run_mutant(box, m, timeout_s, stage2)) + "\n")
            out.flush()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", nargs="*", default=list(TARGETS), help="target files (default: all)")
    parser.add_argument("--jobs", type=int, default=1, help="parallel sandboxes (default 1)")
    parser.add_argument("--timeout", type=float, default=30.0, help="CPU-time limit of each test stage [s]")
    parser.add_argument("--sample", type=int, default=None, help="run a random subset of this size")
    parser.add_argument("--seed", type=int, default=0, help="seed of --sample")
    parser.add_argument("--no-stage2", action="store_true", help="skip the Table 3 stage for stage-1 survivors")
    parser.add_argument("--list", action="store_true", help="only list the mutants")
    parser.add_argument("--json", type=Path, default=None, help="write every mutant's outcome to this file")
    parser.add_argument("--survivors-of", type=Path, default=None, metavar="JSON",
                        help="rerun only the survivors of an earlier --json report (after adding tests: a killed "
                             "mutant stays killed when tests are only added)")
    args = parser.parse_args(argv)
    unknown = [f for f in args.files if f not in TARGETS]
    if unknown:
        print(f"mutants: --files: {unknown[0]} — not a target; targets are {', '.join(TARGETS)}", file=sys.stderr)
        return 2
    def select(sources: dict[str, str]) -> list[Mutant]:
        found = [m for f in args.files for m in enumerate_mutants(f, sources[f])]
        if args.sample is not None:
            found = random.Random(args.seed).sample(found, min(args.sample, len(found)))
        if args.survivors_of is not None:
            earlier = json.loads(args.survivors_of.read_text())
            rows = earlier["mutants"] if isinstance(earlier, dict) else earlier
            wanted = {(r["path"], r["index"], r["change"]) for r in rows if r["outcome"] == "survived"}
            found = [m for m in found if (m.path, m.index, m.change) in wanted]
        return found

    if args.list:
        mutants = select({f: (ROOT / f).read_text() for f in args.files})
        for m in mutants:
            print(f"{m.path}:{m.line}: {m.change}")
        print(f"{len(mutants)} mutants")
        return 0

    os.environ.setdefault("MUJOCO_GL", "disable")
    os.environ["OPENBLAS_NUM_THREADS"] = os.environ["OMP_NUM_THREADS"] = "1"
    # Third-party packages the tests import (hypothesis is also a pytest plugin), imported once and shared by every
    # forked child: a child then pays for the project's own modules, its tests and pytest's collection only.
    for name in PRELOADED:
        importlib.import_module(name)
    from hypothesis import settings

    # The same examples in every child, so that a property test kills a mutant or not whatever the run.
    settings.register_profile("mutants", derandomize=True, database=None)
    settings.load_profile("mutants")

    start = time.monotonic()
    jobs = max(1, args.jobs)
    boxes = [make_sandbox() for _ in range(jobs)]
    # Mutants are enumerated from the sandbox's snapshot, so edits to the tree during the run do not matter.
    mutants = select({f: sandbox_path(boxes[0], f).read_text() for f in args.files})
    # The unmutated sandbox must pass, or every mutant would count as killed.
    for tests in sorted({tuple(tests_for(f)) for f in args.files}) + [tuple(STAGE2_TESTS)]:
        if _run_tests_in_child(boxes[0], list(tests), 10 * args.timeout) != "survived":
            print(f"mutants: the unmutated tests fail in the sandbox: {' '.join(tests)}", file=sys.stderr)
            for box in boxes:
                shutil.rmtree(box, ignore_errors=True)
            return 1
    parts = [mutants[i::jobs] for i in range(jobs)]
    outs = [box / "outcomes.jsonl" for box in boxes]
    pids = []
    try:
        for box, part, out in zip(boxes, parts, outs, strict=True):
            pid = os.fork()
            if pid == 0:
                try:
                    _worker(box, part, args.timeout, not args.no_stage2, out)
                finally:
                    os._exit(0)
            pids.append(pid)
        for pid in pids:
            os.waitpid(pid, 0)
        results = [json.loads(line) for out in outs if out.exists() for line in out.read_text().splitlines()]
    finally:
        for box in boxes:
            shutil.rmtree(box, ignore_errors=True)

    results.sort(key=lambda r: (r["path"], r["index"]))
    survivors = [r for r in results if r["outcome"] == "survived"]
    killed = len(results) - len(survivors)
    by_file: dict[str, list[int]] = {}
    for r in results:
        counts = by_file.setdefault(r["path"], [0, 0])
        counts[0] += r["outcome"] != "survived"
        counts[1] += 1
    for path, (k, n) in by_file.items():
        print(f"{path:36s} {k:4d}/{n:<4d} killed ({100.0 * k / n:.1f} %)")
    timeouts = sum(r["outcome"] == "timeout" for r in results)
    stage2 = sum(r["stage"] == 2 and r["outcome"] != "survived" for r in results)
    score = 100.0 * killed / len(results) if results else float("nan")
    print(f"total: {killed}/{len(results)} killed ({score:.1f} %), {timeouts} by timeout, {stage2} only by Table 3; "
          f"{time.monotonic() - start:.0f} s wall")
    if survivors:
        print("survivors:")
        for r in survivors:
            print(f"  {r['path']}:{r['line']}: {r['change']}")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
