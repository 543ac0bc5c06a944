"""How far the rounding-sensitive soil rows of ``tracksim validate`` move when the soil input moves by a rounding error.

A vehicle that digs itself in (slip-sinkage on loose sand) or drives a second pass in deep ruts (snow) is chaotic: a
relative change of 1e-15 in the footprint pressures the soil update receives changes the run's end state. The
compiled soil kernel and the numpy reference differ by such errors (``tracksim.physics.terramechanics``), so these
rows differ between them by as much as between any two such runs. This script runs the two rows with the pressures
scaled by (1 + ε) for ten ε between −1e-13 and 1e-12 (ε = 0 is the validate run itself) and prints the spread of
slip-sinkage's measured / Lyasko ratio (criterion: within 20 %) and of snow's second-pass / first-pass ratio
(criterion: below 1).

Usage: ``python bench/soil_sensitivity.py [--run-s S] [--average-s S] [--json FILE]`` (about 30 s;
``TRACKSIM_SOIL_KERNEL=numpy`` for the reference kernel; ``--run-s``/``--average-s``: slip-sinkage's run and the
window it averages over, 8 s and its last 2 s as in ``tracksim validate``, to see whether a longer average narrows
the spread).
"""

from __future__ import annotations

import argparse
import json
import os

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402

from tracksim.output.provenance import provenance
from tracksim.physics import terramechanics  # noqa: E402
from tracksim.studies import validate  # noqa: E402

#: Relative changes of the footprint pressures [-]; 0 is the unchanged run.
EPSILONS = (0.0, 1e-15, 2e-15, -1e-15, 1e-14, -1e-14, 1e-13, -1e-13, 3e-13, 1e-12)


def rows_with_pressure_scaled(epsilon: float, run_s: float = 8.0, average_s: float = 2.0
                              ) -> tuple[float, float, float]:
    """(slip-sinkage measured / theory, its measured slip, snow's second / first pass) with every footprint
    pressure the soil receives multiplied by 1 + ``epsilon``; slip-sinkage runs ``run_s`` [s] and averages over its
    last ``average_s`` [s]."""
    press = terramechanics.DeformableTerrain.press

    def scaled(self, center_xy_m, heading_xy, pressure_pa, *args, **kwargs):  # type: ignore[no-untyped-def]
        return press(self, center_xy_m, heading_xy, np.asarray(pressure_pa) * (1.0 + epsilon), *args, **kwargs)

    terramechanics.DeformableTerrain.press = scaled  # type: ignore[method-assign]
    try:
        slip = validate.slip_sinkage("loose-sand", run_s=run_s, average_s=average_s, start_offsets_m=(0.0,))[0]
        snow = validate.multipass_resistance("snow")[0]
    finally:
        terramechanics.DeformableTerrain.press = press  # type: ignore[method-assign]
    return slip.measured / slip.theory, float(slip.inputs["slip"]), snow.measured


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run-s", type=float, default=8.0, help="slip-sinkage's run [s] (validate: 8)")
    parser.add_argument("--average-s", type=float, default=2.0, help="its averaging window [s] (validate: 2)")
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON")
    args = parser.parse_args(argv)
    runs = []
    for epsilon in EPSILONS:
        ratio, slip, snow = rows_with_pressure_scaled(epsilon, args.run_s, args.average_s)
        runs.append({"epsilon": epsilon, "slip_sinkage_over_lyasko": ratio, "slip": slip, "snow_multipass": snow})
        print(f"epsilon {epsilon:8.0e}: slip-sinkage / Lyasko {ratio:.3f} (slip {slip:.3f}), snow second / first "
              f"pass {snow:.3f}", flush=True)
    ratios = [r["slip_sinkage_over_lyasko"] for r in runs]
    snows = [r["snow_multipass"] for r in runs]
    summary = {"soil_kernel": terramechanics.DEFAULT_KERNEL, "run_s": args.run_s, "average_s": args.average_s,
               "runs": runs,
               "slip_sinkage_over_lyasko": {"min": min(ratios), "median": float(np.median(ratios)), "max": max(ratios)},
               "snow_multipass": {"min": min(snows), "median": float(np.median(snows)), "max": max(snows)}}
    print(f"{summary['soil_kernel']} kernel: slip-sinkage / Lyasko {min(ratios):.3f}–{max(ratios):.3f} (median "
          f"{np.median(ratios):.3f}; criterion 0.8–1.2), snow second / first pass {min(snows):.2f}–{max(snows):.2f} "
          f"(criterion < 1)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(summary | {"provenance": provenance()}, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
