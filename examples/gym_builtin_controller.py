"""Run a scenario's controllers through the Gymnasium environment and print ``tracksim run``'s metrics.

The environment (``tracksim/PathFollow-v0``) is the closed loop with the controller taken out, so a controller
(built-in or plug-in, built as ``tracksim run`` builds it: ``ControllerSpec.build``) fed the environment's
measurements (``controller_observation``) and stepping its (v, ω) reproduces ``tracksim run SCENARIO`` for the same
seed: same trajectories, same ``summary.csv`` metrics (tests/test_envs.py checks them to 1e-9).

    python examples/gym_builtin_controller.py scenarios/table3-forward.toml --runs 2 --max-time 20
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import gymnasium as gym

import tracksim.envs  # noqa: F401  (registers tracksim/PathFollow-v0)
from tracksim.core.seeding import run_seeds
from tracksim.core.trajectory import RunResult
from tracksim.execution.runner import summary_rows
from tracksim.output.files import format_summary_table


def run_through_env(scenario: str, runs: int | None = None, seed: int | None = None,
                    max_time_s: float | None = None) -> tuple[list[RunResult], list[dict[str, Any]]]:
    """Every controller of ``scenario`` × ``runs`` episodes; returns the results (run-major, as ``tracksim run``)
    and the summary rows of :func:`tracksim.execution.runner.summary_rows`."""
    # Action bounds wide enough never to clip a built-in controller (its own limits apply inside it).
    env = gym.make("tracksim/PathFollow-v0", scenario=scenario, max_time_s=max_time_s, root_seed=seed,
                   max_speed_mps=1e6, max_yaw_rate_radps=1e6)
    base = env.unwrapped
    spec = base.scenario
    n_runs = spec.runs if runs is None else runs
    results = []
    for run_index, run_seed in enumerate(run_seeds(spec.seed if seed is None else seed, n_runs)):
        for controller_spec in spec.controllers:
            env.reset(seed=run_seed)
            controller = controller_spec.build(base.loop.gauge_m)  # a built-in or a plug-in, as tracksim run
            controller.reset()
            done = False
            while not done:
                command = controller.compute(base.controller_observation, base.course, base.loop.dt_s)
                _, _, terminated, truncated, _ = env.step([command.speed_mps, command.yaw_rate_radps])
                done = terminated or truncated
            results.append(base.episode_result(controller_spec.name, run_index))
    env.close()
    return results, summary_rows(results, base.course, spec.metrics)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="scenario name or file")
    parser.add_argument("--runs", type=int)
    parser.add_argument("--seed", type=int)
    parser.add_argument("--max-time", type=float, help="cap on each run's simulated time [s]")
    args = parser.parse_args(argv)
    _, rows = run_through_env(args.scenario, args.runs, args.seed, args.max_time)
    print(format_summary_table(rows))


if __name__ == "__main__":
    main()
