"""The CLI reference page (docs/reference/cli.md), generated from the argparse parsers of ``tracksim.cli``.

    python docs/cli_reference.py            # rewrite docs/reference/cli.md (make docs-reference)
    python docs/cli_reference.py --check    # exit 1 if the page differs from the parsers

tests/test_docs.py fails when the committed page differs from what the parsers give.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

PAGE = Path(__file__).resolve().parent / "reference" / "cli.md"
INTRO = """# CLI reference

Every subcommand of `tracksim` (also `python -m tracksim`), with its arguments, as `tracksim COMMAND --help`
prints them. Exit codes: 0 when everything finished, 1 when a run diverged, timed out or raised, 2 for bad input
(one line naming the file, key and value), 130 on Ctrl-C (what finished is kept).

This page is generated from the parsers (`tracksim.cli.build_parser`) by `make docs-reference`; edit the
parsers, not the page.
"""


def _escape(text: str) -> str:
    return text.replace("|", "\\|").replace("<", "&lt;").replace(">", "&gt;")


def _option_row(action: argparse.Action) -> str:
    if action.option_strings:
        name = ", ".join(f"`{o}`" for o in action.option_strings)
        if action.nargs != 0:
            metavar = action.metavar or action.dest.upper()
            if isinstance(metavar, tuple):
                metavar = " ".join(metavar)
            name += f" `{metavar}`" + (" …" if action.nargs in ("+", "*") else "")
    else:
        name = f"`{action.metavar or action.dest}`"
    default = action.default
    shown = "" if default in (None, False, [], argparse.SUPPRESS) or not action.option_strings else f"`{default}`"
    if isinstance(default, tuple):
        shown = f"`{'x'.join(str(v) for v in default)}`"
    choices = f" One of: {', '.join(f'`{c}`' for c in action.choices)}." if action.choices else ""
    return f"| {name} | {_escape(action.help or '')}{choices} | {shown} |"


def cli_reference() -> str:
    """The page's Markdown."""
    from tracksim.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    parts = [INTRO]
    for name, command in sub.choices.items():
        parts.append(f"## `tracksim {name}`\n\n{command.description}\n")
        usage = " ".join(command.format_usage().replace("usage: ", "").split())
        parts.append(f"```text\n{usage}\n```\n")
        rows = [_option_row(a) for a in command._actions if not isinstance(a, argparse._HelpAction)]
        if rows:
            parts.append("| argument | meaning | default |\n|---|---|---|\n" + "\n".join(rows) + "\n")
    return "\n".join(parts)


def main() -> int:
    text = cli_reference()
    if "--check" in sys.argv[1:]:
        return 0 if PAGE.read_text(encoding="utf-8") == text else 1
    PAGE.write_text(text, encoding="utf-8")
    print(f"{PAGE}: written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
