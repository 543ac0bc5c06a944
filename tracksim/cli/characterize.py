"""``tracksim characterize --material NAME``: the MuJoCo vehicle's ICRs and slip on one material."""

from __future__ import annotations

import argparse

from tracksim.cli.common import EXIT_OK, UsageError, check_json_target, schema_option, vehicle_option, write_json_file

HELP = "ICRs and slip of the MuJoCo vehicle on one material"


def add_arguments(char: argparse.ArgumentParser) -> None:
    from tracksim.physics.materials import MATERIALS

    char.add_argument("--material", required=True, metavar="NAME",
                      help=f"terrain material: {', '.join(MATERIALS)}")
    char.add_argument("--vehicle", metavar="FILE", help="a vehicle parameter file (default: THEMIS)")
    char.add_argument("--json", metavar="FILE", help="also write the report as JSON")
    char.add_argument("--friction", type=schema_option(float, "MujocoPlantConfig", "friction_override"), metavar="MU",
                      help="override the friction coefficient")
    char.add_argument("--motion-resistance",
                      type=schema_option(float, "MujocoPlantConfig", "motion_resistance_override"),
                      metavar="F", help="override the motion resistance coefficient")
    char.add_argument("--timestep", type=schema_option(float, "MujocoPlantConfig", "timestep_s"), metavar="S",
                      help="physics time step [s]")


def main(args: argparse.Namespace) -> int:
    from tracksim.physics.materials import MATERIALS
    from tracksim.studies import characterize as characterize_module

    check_json_target(args.json, "tracksim characterize")
    if args.material not in MATERIALS:
        raise UsageError(f"tracksim characterize: --material: {args.material!r} is unknown; choose one of "
                         f"{', '.join(MATERIALS)}")
    vehicle = vehicle_option(args.vehicle)
    try:
        report = characterize_module.characterize(args.material, friction=args.friction,
                                                  motion_resistance=args.motion_resistance,
                                                  timestep_s=args.timestep,
                                                  **({"vehicle": vehicle} if vehicle is not None else {}))
    except ValueError as exc:
        raise UsageError(f"tracksim characterize: {exc}") from None
    print(characterize_module.format_report(report))
    if args.json:
        write_json_file(args.json, report)
        print(f"json: {args.json}")
    return EXIT_OK
