"""``tracksim field-check``: the paper's field experiments replicated N times in varied worlds."""

from __future__ import annotations

import argparse
import math

from tracksim.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    UsageError,
    err,
    option_type,
    parse_overrides,
    progress_callback,
    schema_option,
    seed_option,
)

HELP = "replicate the paper's field experiments (Tables 4–5) and check the field values against the spread"

_count = option_type(int, lambda value: None if 1 <= value <= 10_000 else "in [1, 10000]")
_index = option_type(int, lambda value: None if 0 <= value <= 1_000_000 else "in [0, 1000000]")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from tracksim.studies.field_check import EXPERIMENTS, PLANTS, SOURCES, VARIABILITY_PRESETS

    parser.add_argument("--replications", type=_count, default=30, metavar="N",
                        help="replications of each experiment (default 30)")
    parser.add_argument("--first-replication", type=_index, default=0, metavar="I",
                        help="index of the first replication (default 0): split a check over machines")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--experiments", nargs="+", choices=list(EXPERIMENTS), default=list(EXPERIMENTS),
                        metavar="NAME", help=f"subset of {', '.join(EXPERIMENTS)} (default: all)")
    parser.add_argument("--plant", choices=list(PLANTS), default="mujoco",
                        help="the 3D MuJoCo vehicle (default) or the ICR kinematic plant with the field-estimated "
                             "ICRs (y_L, y_R) = (1.3, -1.3) m and the same navigation errors, start spread and "
                             "drive errors: the baseline")
    parser.add_argument("--variability", choices=list(VARIABILITY_PRESETS), default="scenario",
                        help="the shipped scenarios' own (calibrated) variability (default), or none")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="set a scenario key in every experiment (repeatable; dotted, as tracksim run --set)")
    parser.add_argument("--without", choices=list(SOURCES), action="append", default=[], metavar="SOURCE",
                        help=f"switch a source off (repeatable; ablation): {', '.join(SOURCES)}")
    parser.add_argument("--seed", type=seed_option, default=0, metavar="S", help="root seed (default 0)")
    parser.add_argument("--jobs", type=_count, default=None, metavar="J", help="processes (default: all cores)")
    parser.add_argument("--threads", type=_count, default=1, metavar="T",
                        help="replications each process runs at once on threads (default 1; same results)")
    parser.add_argument("--metrics-from", choices=["navigation", "truth"], default="navigation",
                        help="errors of the measured pose, as a field log has them (default), or of the true pose")
    parser.add_argument("--backend", choices=["local", "ray"], default="local",
                        help="process pool on this machine (default) or Ray (the optional extra tracksim[ray])")
    parser.add_argument("--max-time", type=schema_option(float, "Stop", "timeout_s"), default=None, metavar="S",
                        help="cap on each run's simulated time [s] (smoke tests; the metrics are then partial)")


def main(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tracksim.execution.pool import BackendError
    from tracksim.studies import field_check

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"tracksim field-check: --out: {args.out!r} exists and is not a directory")
    variability = (dict(field_check.VARIABILITY_PRESETS[args.variability])
                   | parse_overrides(args.overrides, "tracksim field-check"))
    for source in args.without:
        variability = field_check.without(variability, source)
    for name in args.experiments:      # a bad --set is reported before anything else is said
        field_check.experiment_scenario(name, variability, args.plant)
    warning = field_check.band_warning(args.replications)
    if warning:
        err(f"tracksim field-check: warning: {warning}")
    versions = field_check.reference_version_differences(args.plant)
    if versions:
        err(f"tracksim field-check: note: versions differ from those of {versions[0]} ({', '.join(versions[1:])}): "
            "the values will not match it bit for bit")
    try:
        document = field_check.run_field_check(out, args.replications, args.first_replication,
                                               experiments=args.experiments, variability=variability,
                                               root_seed=args.seed, jobs=args.jobs, max_time_s=args.max_time,
                                               metrics_from=args.metrics_from, backend=args.backend,
                                               progress=progress_callback(), plant=args.plant, threads=args.threads)
    except BackendError as exc:
        raise UsageError(f"tracksim field-check: --backend {args.backend}: {exc}") from None
    print()
    print(field_check.format_summary(document["summary"], args.plant))
    if warning:
        err(f"tracksim field-check: warning: {warning}")
    cpu = ", ".join(f"{name} {seconds:g} s" for name, seconds in document["meta"]["cpu_s_per_replication"].items()
                    if math.isfinite(seconds))
    print(f"CPU time per replication: {cpu}; wall {document['meta']['wall_time_s']:g} s on "
          f"{document['meta']['jobs']} process(es)")
    print(f"results: {out / 'replications.csv'}, {out / 'field_check.json'}, {out / 'scores.csv'}, "
          f"{out / 'field_check.png'}")
    unfinished = document["meta"]["runs"] - document["meta"]["runs_finished"]
    if unfinished:
        err(f"tracksim field-check: {unfinished} of {document['meta']['runs']} run(s) did not finish; their status "
            f"is in {out / 'details.csv'}")
        return EXIT_FAILED
    return EXIT_OK
