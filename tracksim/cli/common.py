"""What every subcommand shares: exit codes, one-line usage errors, option parsers, JSON output."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path as FsPath
from typing import Any, NoReturn

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
RERUN_MODES = ("save", "spawn", "connect", "off")


class UsageError(Exception):
    """Bad command-line input: printed as one line, exit code 2."""


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block) raised as :class:`UsageError`."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message} (see {self.prog} --help)")


def option_type(convert: type, violated: Callable[[Any], str | None], ruled: bool = False) -> Callable[[str], Any]:
    """An argparse ``type``: ``convert`` the text (``int`` or ``float``), then reject it if ``violated(value)``
    names a rule (``"a finite number > 0"``; with ``ruled``, a whole reason such as ``"must be in [1, 1000]"``)."""

    def parse(text: str) -> Any:
        try:
            value = convert(text)
        except ValueError:
            kind = "an integer" if convert is int else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind}") from None
        rule = violated(value)
        if rule:
            raise argparse.ArgumentTypeError(f"{value} {rule}" if ruled else f"{value} must be {rule}")
        return value

    return parse


def schema_option(convert: type, table: str, key: str) -> Callable[[str], Any]:
    """An argparse ``type`` whose rule is the scenario schema's field ``key`` of ``table`` (``"ScenarioFile"``,
    ``"MujocoPlantConfig"``), so an option and the file key it stands for accept the same values."""

    def violated(value: Any) -> str | None:
        # imported when parsing, not at import: `tracksim --help` stays fast
        from tracksim.scenario import schema
        from tracksim.scenario.load import check_option

        return check_option(getattr(schema, table), key, value)

    return option_type(convert, violated, ruled=True)


runs_option = schema_option(int, "ScenarioFile", "runs")
seed_option = schema_option(int, "ScenarioFile", "seed")
workers_option = option_type(int, lambda value: None if 1 <= value <= 1024 else "in [1, 1024]")


def err(message: str) -> None:
    print(" ".join(str(message).split()), file=sys.stderr)


def progress_callback() -> Any:
    if not sys.stderr.isatty():
        return None

    def show(text: str) -> None:
        print(f"\r\x1b[K{text}", end="", file=sys.stderr, flush=True)

    return show


def write_json_file(path: str, obj: Any) -> None:
    from tracksim.output.files import write_json

    write_json(FsPath(path), obj)


def shipped_scenario_file(name: str, prog: str) -> FsPath:
    """The shipped scenario ``name`` (see ``tracksim list``), or a :class:`UsageError` naming the choices."""
    from tracksim.scenario import shipped_scenario, shipped_scenarios

    file = shipped_scenario(name)
    if file is None:
        names = ", ".join(f.stem for f in shipped_scenarios())
        raise UsageError(f"{prog}: {name!r} is not a shipped scenario; choose one of {names}")
    return file


def scenario_argument(text: str, prog: str) -> FsPath:
    """A scenario given on the command line: an existing file, else the name of a shipped scenario."""
    path = FsPath(text)
    if path.exists() or path.suffix == ".toml" or len(path.parts) > 1:
        return path  # a file: the loader reports a missing or unreadable one in its own words
    return shipped_scenario_file(text, prog)


def check_json_target(path: str | None, prog: str) -> None:
    if path is None:
        return
    parent = FsPath(path).parent
    if not parent.is_dir():
        raise UsageError(f"{prog}: --json: {path!r}: directory {str(parent)!r} does not exist")


def parse_overrides(pairs: Sequence[str], prog: str) -> dict[str, object]:
    """``["a.b=1", "c=x"]`` -> ``{"a.b": 1, "c": "x"}``: each value parsed as a TOML value, else kept as a string."""
    import tomllib

    overrides: dict[str, object] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"{prog}: --set: {pair!r} is not KEY=VALUE")
        try:
            value: object = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        overrides[key.strip()] = value
    return overrides


def vehicle_option(path: str | None) -> Any:
    """The ``VehicleParams`` of a ``--vehicle FILE`` option (None without one); a bad file is the one-line
    ``ScenarioError`` of the vehicle schema (exit 2)."""
    if path is None:
        return None
    from tracksim.scenario.load import load_vehicle_file

    return load_vehicle_file(path)
