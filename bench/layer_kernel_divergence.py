"""How far the compiled terrain layer moves closed-loop results, against how far the solver's own tolerance does.

The compiled layer (``tracksim/physics/_terrain_layer_kernel.c``) agrees with the numpy reference to rounding in
every period (``tests/test_terrain_layer_kernel.py``), but a closed loop on rough ground amplifies any difference of
rounding over a run (contacts switching, the controller reacting to the noise it sees at slightly other poses). The
yardstick of "no change beyond the solver's tolerance" is therefore the change the solver's own tolerance makes:
the same runs with the numpy layer and MuJoCo's Newton tolerance tightened ten-fold (``opt.tolerance`` 1e-6 → 1e-7,
a solution at least as exact as the default). For each run of ``scenarios/sand-curved.toml`` (3 controllers × 3
runs, each capped at ``--max-time`` simulated seconds) it reports the final-position difference and the cross-track
error RMS difference of (compiled − numpy) and of (numpy with the tighter solver − numpy), in one run.

Usage: ``python bench/layer_kernel_divergence.py [--max-time S] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402

from tracksim.execution import runner  # noqa: E402
from tracksim.execution.runner import RunTask, run_task  # noqa: E402
from tracksim.physics import terrain_layer  # noqa: E402
from tracksim.scenario.load import load_scenario  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def runs(kernel: str, tolerance: float | None, max_time_s: float) -> list[Any]:
    scenario = load_scenario(REPO / "scenarios" / "sand-curved.toml")
    build = runner.build_plant

    def plant_with(*args: Any, **kwargs: Any) -> Any:
        plant = build(*args, **kwargs)
        plant.terrain_layer.use_kernel(kernel)
        if tolerance is not None:
            plant.model.opt.tolerance = tolerance
        return plant

    runner.build_plant = plant_with  # type: ignore[assignment]
    try:
        return [run_task(RunTask(scenario, c, i, scenario.seed, max_time_s)) for i in range(scenario.runs)
                for c in scenario.controller_names]
    finally:
        runner.build_plant = build  # type: ignore[assignment]


def differences(a: list[Any], b: list[Any]) -> list[dict[str, float]]:
    out = []
    for x, y in zip(a, b, strict=True):
        tx, ty = x.trajectory.columns, y.trajectory.columns
        n = min(len(tx["x_m"]), len(ty["x_m"]))
        out.append({"controller": x.controller, "run": x.run_index,
                    "final_position_m": float(np.hypot(tx["x_m"][n - 1] - ty["x_m"][n - 1],
                                                       tx["y_m"][n - 1] - ty["y_m"][n - 1])),
                    "cross_track_rms_m": abs(float(np.sqrt(np.mean(tx["cross_track_error_m"][:n] ** 2))
                                                   - np.sqrt(np.mean(ty["cross_track_error_m"][:n] ** 2))))})
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--max-time", type=float, default=40.0, help="cap on each run [s] (default 40)")
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args(argv)
    if terrain_layer._terrain_layer_kernel is None:
        raise SystemExit("the compiled terrain layer is not built")
    reference = runs("numpy", None, args.max_time)
    kernel = differences(runs("compiled", None, args.max_time), reference)
    solver = differences(runs("numpy", 1e-7, args.max_time), reference)
    result = {"max_time_s": args.max_time, "compiled_vs_numpy": kernel, "tighter_solver_vs_numpy": solver}
    for key in ("final_position_m", "cross_track_rms_m"):
        k, s = [r[key] for r in kernel], [r[key] for r in solver]
        result[f"{key}_median"] = {"compiled_vs_numpy": float(np.median(k)), "tighter_solver_vs_numpy":
                                   float(np.median(s))}
        print(f"{key}: compiled vs numpy median {np.median(k):.2e} (max {max(k):.2e}); numpy with the solver's "
              f"tolerance 1e-7 vs 1e-6 median {np.median(s):.2e} (max {max(s):.2e})")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
