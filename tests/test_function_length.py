"""No function of the packages is longer than :data:`MAX_FUNCTION_LINES`: a function that does not fit on a screen
does several things, and its parts deserve names. Measured with ``ast`` from the ``def`` line to the function's
last line (docstring, comments and nested functions included)."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("tracksim", "tracksim_controllers")
MAX_FUNCTION_LINES = 80


def function_lengths(source: str, where: str = "") -> list[tuple[int, str]]:
    """(lines, "where:line name") of every function and method in ``source``, longest first."""
    lengths = [(node.end_lineno - node.lineno + 1, f"{where}:{node.lineno} {node.name}")
               for node in ast.walk(ast.parse(source))
               if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.end_lineno is not None]
    return sorted(lengths, reverse=True)


def package_function_lengths() -> list[tuple[int, str]]:
    lengths = []
    for package in PACKAGES:
        for file in sorted((REPO / package).rglob("*.py")):
            lengths += function_lengths(file.read_text(encoding="utf-8"), str(file.relative_to(REPO)))
    return sorted(lengths, reverse=True)


def test_the_measure_counts_from_def_to_the_last_line_of_nested_and_async_functions() -> None:
    source = "@decorator\ndef outer():\n    '''doc'''\n\n    def inner():\n        return 1\n    return inner\n" \
             "\n\nclass C:\n    async def method(self):\n        pass\n"
    assert function_lengths(source, "m.py") == [(6, "m.py:2 outer"), (2, "m.py:5 inner"), (2, "m.py:11 method")]


def test_no_function_is_longer_than_the_limit() -> None:
    lengths = package_function_lengths()
    assert len(lengths) > 500, "the packages were not found"
    too_long = [f"{where} ({lines} lines)" for lines, where in lengths if lines > MAX_FUNCTION_LINES]
    assert not too_long, f"longer than {MAX_FUNCTION_LINES} lines: {', '.join(too_long)}"
