"""The ``tracksim`` command line (also ``python -m tracksim``): one module per subcommand.

Each module of :data:`COMMANDS` has ``HELP`` (one line), ``add_arguments(parser)`` and ``main(args) -> int``; a new
subcommand is one new module and one entry here. Bad input (scenario errors, bad options) prints one line on stderr
and exits with 2, never a traceback; Ctrl-C exits with 130 after writing what finished.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Sequence

from tracksim.cli.common import EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, Parser, UsageError, err

# subcommand name -> module of this package (imported when the command runs: `tracksim --help` stays fast)
COMMANDS = {
    "run": "run",
    "list": "listing",
    "show": "show",
    "reproduce": "reproduce",
    "characterize": "characterize",
    "validate": "validate",
    "field-check": "field_check",
    "sweep": "sweep",
    "schema": "schema",
    "render": "render",
    "export": "export",
    "metrics": "metrics",
    "compare": "compare",
}


def _command(name: str):  # noqa: ANN202 - a module
    return importlib.import_module(f"tracksim.cli.{COMMANDS[name]}")


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("tracksim")
    except metadata.PackageNotFoundError:  # run from a source tree that is not installed
        return "unknown (not installed)"


def build_parser() -> Parser:
    """The argument parser (exposed for docs and tests)."""
    parser = Parser(prog="tracksim", description="3D physics test bench for path-following controllers of tracked "
                                                "UGVs (Tisland et al., SPIE 2022).")
    parser.add_argument("--version", action="version", version=f"tracksim {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for name in COMMANDS:
        module = _command(name)
        module.add_arguments(sub.add_parser(name, help=module.HELP, description=module.HELP))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point. Returns the exit code (0 ok, 1 a run failed, 2 bad input, 130 interrupted)."""
    from tracksim.scenario import ScenarioError

    # Rerun's Rust side logs to the terminal (with ANSI colours) unless told otherwise; its failures reach the user
    # through tracksim's own one-line messages instead.
    os.environ.setdefault("RUST_LOG", "off")
    parser = build_parser()
    try:
        args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
        return _command(args.command).main(args)
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    except (UsageError, ScenarioError) as exc:
        err(str(exc))
        return EXIT_USAGE
    except KeyboardInterrupt:
        err("tracksim: interrupted")
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader went away (`tracksim list | head -2`): nothing more to say, and nothing at exit either.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
