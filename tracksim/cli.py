"""The ``tracksim`` command line (also ``python -m tracksim``).

Subcommands:

* ``run SCENARIO [--controllers ...] [--runs K] [--seed S] [--out DIR] [--rerun save|spawn|connect [URL]|off]``:
  every controller of a scenario file × k runs; prints the summary table (mRMS/mSTD of y_e and θ_e, paper
  eq. 72; max |y_e|; time to finish), then where the results, the ``.rrd`` and the plots are.
* ``list``: the shipped scenarios, one line each.
* ``reproduce table3 [--json FILE] [--noise] [--runs K] [--seed S] [--reconstruction NAME|all]``: the paper's
  Table 3 beside tracksim's.
* ``characterize --material NAME [--json FILE] [--friction MU] [--motion-resistance F] [--timestep S]``: the
  MuJoCo vehicle's ICRs and slip on one material.

Bad input (scenario errors, bad options) prints one line on stderr and exits with 2, never a traceback;
Ctrl-C exits with 130 after writing what finished; ``run`` exits with 1 if a run raised (status ``error``; a
diverged run is a result and exits 0).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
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


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block) raised as :class:`UsageError`."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message} (see {self.prog} --help)")


def _option_type(convert: type, violated: Callable[[Any], str | None]) -> Callable[[str], Any]:
    """An argparse ``type``: ``convert`` the text (``int`` or ``float``), then reject it if ``violated(value)``
    names a rule (``"a finite number > 0"``)."""

    def parse(text: str) -> Any:
        try:
            value = convert(text)
        except ValueError:
            kind = "an integer" if convert is int else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind}") from None
        rule = violated(value)
        if rule:
            raise argparse.ArgumentTypeError(f"{value} must be {rule}")
        return value

    return parse


def _outside_scenario_interval(name: str) -> Callable[[int], str | None]:
    """The rule of the loader's ``scenario.<name>``, so ``--runs``/``--seed`` match the file's keys."""

    def violated(value: int) -> str | None:
        from tracksim.experiments import scenario  # when parsing, not at import: `tracksim --help` stays fast

        interval = getattr(scenario, name)
        return None if value in interval else f"in {interval.text}"

    return violated


_runs = _option_type(int, _outside_scenario_interval("RUNS_INTERVAL"))
_seed = _option_type(int, _outside_scenario_interval("SEED_INTERVAL"))
_positive_float = _option_type(float, lambda value: None if 0 < value < math.inf else "a finite number > 0")
_nonnegative_float = _option_type(float, lambda value: None if 0 <= value < math.inf else "a finite number ≥ 0")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for docs and tests)."""
    parser = _Parser(prog="tracksim", description="3D physics test bench for path-following controllers of tracked "
                                                 "UGVs (Tisland et al., SPIE 2022).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    run = sub.add_parser("run", help="run a scenario file: its controllers × k runs")
    run.add_argument("scenario", metavar="SCENARIO", help="scenario file (TOML), e.g. scenarios/sand-curved.toml")
    run.add_argument("--controllers", nargs="+", metavar="NAME",
                     help="subset of the scenario's controllers (space or comma separated)")
    run.add_argument("--runs", type=_runs, metavar="K", help="number of runs per controller")
    run.add_argument("--seed", type=_seed, metavar="S", help="root seed")
    run.add_argument("--out", metavar="DIR", help="output directory (default runs/<scenario>-<YYYYmmdd-HHMMSS>)")
    run.add_argument("--rerun", nargs="+", metavar="MODE", default=["save"],
                     help="save (default: DIR/recording.rrd) | spawn | connect [URL] | off")
    run.add_argument("--max-time", type=_positive_float, metavar="SECONDS",
                     help="cap the simulated time of each run [s] (quick looks)")
    run.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")

    sub.add_parser("list", help="list the shipped scenarios")

    rep = sub.add_parser("reproduce", help="reproduce the paper's simulation results")
    rep.add_argument("what", choices=["table3"], help="what to reproduce")
    rep.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    rep.add_argument("--noise", action="store_true", help="measurement noise of Table 8 (σ 0.01 m, 1°), seeded")
    rep.add_argument("--runs", type=_runs, default=5, metavar="K", help="runs per cell (default 5)")
    rep.add_argument("--seed", type=_seed, default=0, metavar="S", help="root seed (default 0)")
    rep.add_argument("--reconstruction", metavar="NAME|all",
                     help="which reconstruction of the unknowns (default: the chosen one); 'all' compares them")

    char = sub.add_parser("characterize", help="ICRs and slip of the MuJoCo vehicle on one material")
    char.add_argument("--material", required=True, metavar="NAME", help="terrain material")
    char.add_argument("--json", metavar="FILE", help="also write the report as JSON")
    char.add_argument("--friction", type=_positive_float, metavar="MU", help="override the friction coefficient")
    char.add_argument("--motion-resistance", type=_nonnegative_float, metavar="F",
                      help="override the motion resistance coefficient")
    char.add_argument("--timestep", type=_positive_float, metavar="S", help="physics time step [s]")
    return parser


def _err(message: str) -> None:
    print(" ".join(str(message).split()), file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point. Returns the exit code (0 ok, 1 a run failed, 2 bad input, 130 interrupted)."""
    from tracksim.experiments.scenario import ScenarioError

    parser = build_parser()
    try:
        args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
        handler = {"run": _cmd_run, "list": _cmd_list, "reproduce": _cmd_reproduce,
                   "characterize": _cmd_characterize}[args.command]
        return handler(args)
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    except (UsageError, ScenarioError) as exc:
        _err(str(exc))
        return EXIT_USAGE
    except KeyboardInterrupt:
        _err("tracksim: interrupted")
        return EXIT_INTERRUPTED


# ---------------------------------------------------------------------------------------------------------------
# run
# ---------------------------------------------------------------------------------------------------------------


def _parse_rerun(values: Sequence[str]) -> tuple[str, str | None]:
    mode, rest = values[0], list(values[1:])
    if mode not in RERUN_MODES:
        raise UsageError(f"tracksim run: --rerun: {mode!r} must be one of {', '.join(RERUN_MODES)}")
    if mode == "connect":
        if len(rest) > 1:
            raise UsageError(f"tracksim run: --rerun connect takes at most one URL, got {' '.join(rest)}")
        return mode, rest[0] if rest else None
    if rest:
        raise UsageError(f"tracksim run: --rerun {mode} takes no argument, got {' '.join(rest)}")
    return mode, None


def _split_names(values: Sequence[str] | None) -> list[str] | None:
    if not values:
        return None
    names = [n.strip() for v in values for n in v.split(",") if n.strip()]
    if not names:
        raise UsageError("tracksim run: --controllers: no controller named")
    return names


def _cmd_run(args: argparse.Namespace) -> int:
    from tracksim.experiments.runner import run_scenario, select_controllers, summary_rows
    from tracksim.experiments.scenario import load_scenario
    from tracksim.output.files import format_summary_table

    rerun_mode, rerun_url = _parse_rerun(args.rerun)
    names = _split_names(args.controllers)
    scenario = load_scenario(args.scenario)
    specs = select_controllers(scenario, names)  # raises ScenarioError before anything is written
    if args.out == "":
        raise UsageError("tracksim run: --out: '' is not a directory name")
    out_dir = FsPath(args.out) if args.out else FsPath("runs") / f"{scenario.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    _make_out_dir(out_dir)
    _err(f"tracksim: {scenario.name}: {len(specs)} controller(s) × {args.runs or scenario.runs} run(s) → {out_dir}")
    try:
        results = run_scenario(scenario, out_dir, rerun_mode, controllers=names, runs=args.runs, seed=args.seed,
                               progress=True, max_time_s=args.max_time, rerun_url=rerun_url,
                               plots=not args.no_plots)
    except KeyboardInterrupt:
        _err(f"tracksim: interrupted; the finished runs are in {out_dir} (summary.csv, recording.rrd)")
        return EXIT_INTERRUPTED
    print(format_summary_table(summary_rows(results, scenario.path.build(), scenario.metrics)))
    for r in results:
        if r.status in ("diverged", "error"):
            print(f"  {r.controller} run {r.run_index}: {r.status}: {r.reason}")
    print(f"summary: {out_dir / 'summary.csv'}")
    rrd = out_dir / "recording.rrd"
    if rerun_mode != "off" and rrd.exists():
        print(f"rerun:   {rrd}  (view with: rerun {rrd})")
    pngs = sorted(out_dir.glob("*.png"))
    if pngs:
        print("plots:   " + ", ".join(str(p) for p in pngs))
    print(f"results: {out_dir}")  # last, so scripts can take the run directory from the final line
    errors = [r for r in results if r.status == "error"]
    if errors:
        # A diverged run is a result about the controller; an exception is a bug: make it visible to scripts.
        index = out_dir / "runs" / "index.csv"
        _err(f"tracksim: {len(errors)} run(s) raised an exception (status 'error'); see {index}")
        return EXIT_FAILED
    return EXIT_OK


def _make_out_dir(out_dir: FsPath) -> None:
    """Create the run directory up front, so a bad ``--out`` is a one-line usage error, not a traceback later."""
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"tracksim run: --out: {str(out_dir)!r} exists and is not a directory")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"tracksim run: --out: {str(out_dir)!r}: cannot create it ({exc.strerror or exc})") from None


# ---------------------------------------------------------------------------------------------------------------
# list
# ---------------------------------------------------------------------------------------------------------------


def _cmd_list(args: argparse.Namespace) -> int:
    from tracksim.experiments.scenario import SCENARIOS_DIR, ScenarioError, read_scenario_header, shipped_scenarios

    files = shipped_scenarios()
    if not files:
        _err(f"tracksim list: no scenarios in {SCENARIOS_DIR}")
        return EXIT_FAILED
    width = max(len(f.stem) for f in files)
    for file in files:
        try:
            head = read_scenario_header(file)
        except ScenarioError as exc:
            print(f"{file.stem:<{width}}  (invalid: {exc})")
            continue
        rel = file.relative_to(SCENARIOS_DIR.parent)
        ctrl = ",".join(head["controllers"])
        description = " ".join(str(head["description"]).split())  # a multi-line TOML string stays on one line
        print(f"{file.stem:<{width}}  {head['plant']!s:<9}  k={head['runs']!s:<2}  {ctrl:<15}  {description}"
              f"  [{rel}]")
    return EXIT_OK


# ---------------------------------------------------------------------------------------------------------------
# reproduce / characterize
# ---------------------------------------------------------------------------------------------------------------


def _progress_callback() -> Any:
    if not sys.stderr.isatty():
        return None

    def show(text: str) -> None:
        print(f"\r\x1b[K{text}", end="", file=sys.stderr, flush=True)

    return show


def _write_json_file(path: str, obj: Any) -> None:
    from tracksim.output.files import write_json

    write_json(FsPath(path), obj)


def _check_json_target(path: str | None, prog: str) -> None:
    if path is None:
        return
    parent = FsPath(path).parent
    if not parent.is_dir():
        raise UsageError(f"{prog}: --json: {path!r}: directory {str(parent)!r} does not exist")


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from tracksim.experiments import reproduce

    _check_json_target(args.json, "tracksim reproduce")
    name = args.reconstruction
    if name is not None and name != "all" and name not in reproduce.RECONSTRUCTIONS:
        raise UsageError(f"tracksim reproduce: --reconstruction: {name!r} is unknown; choose one of "
                         f"{', '.join(reproduce.RECONSTRUCTIONS)} or all")
    progress = _progress_callback()
    if name == "all":
        text = reproduce.compare_reconstructions(noise=args.noise, runs=args.runs, seed=args.seed, progress=progress)
        if progress:
            print("\r\x1b[K", end="", file=sys.stderr)
        print(text)
        if args.json:
            per = {n: reproduce.table3(n, noise=args.noise, runs=args.runs, seed=args.seed).to_json_dict()
                   for n in reproduce.RECONSTRUCTIONS}
            _write_json_file(args.json, per)
            print(f"json: {args.json}")
        return EXIT_OK
    result = reproduce.table3(name or reproduce.DEFAULT_RECONSTRUCTION, noise=args.noise, runs=args.runs,
                              seed=args.seed, progress=progress)
    if progress:
        print("\r\x1b[K", end="", file=sys.stderr)
    print(result.format_table())
    if args.json:
        _write_json_file(args.json, result.to_json_dict())
        print(f"json: {args.json}")
    return EXIT_OK


def _cmd_characterize(args: argparse.Namespace) -> int:
    from tracksim.experiments import characterize as characterize_module
    from tracksim.physics.materials import MATERIALS

    _check_json_target(args.json, "tracksim characterize")
    if args.material not in MATERIALS:
        raise UsageError(f"tracksim characterize: --material: {args.material!r} is unknown; choose one of "
                         f"{', '.join(MATERIALS)}")
    if args.timestep is not None and args.timestep > 0.01:
        raise UsageError(f"tracksim characterize: --timestep: {args.timestep} must be ≤ 0.01 s")
    try:
        report = characterize_module.characterize(args.material, friction=args.friction,
                                                  motion_resistance=args.motion_resistance,
                                                  timestep_s=args.timestep)
    except ValueError as exc:
        raise UsageError(f"tracksim characterize: {exc}") from None
    print(characterize_module.format_report(report))
    if args.json:
        _write_json_file(args.json, report)
        print(f"json: {args.json}")
    return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
