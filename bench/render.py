"""Frame rate of ``tracksim render``: frames per second of MuJoCo's offscreen renderer on this machine.

Runs one closed-loop run of a scenario (default ``sand-curved``, Morin, run 0) with a
:class:`tracksim.output.render.RenderingPlant` and times each frame's rendering (kinematics of the render model,
heightfield and texture uploads on deformable soil, the scene with the path and trail, the read-back of the
pixels), excluding the simulation and the video encoding; then the whole command's cost per frame with the
encoding (frames written to an MP4 through ffmpeg) for comparison. Reports the median and the 10–90 % range of
the per-frame wall time, as frames/s, and the median process CPU per frame (Mesa's llvmpipe renders on every
core, so CPU per frame can exceed wall time; on a shared machine the CPU figure is the steadier one: frames per
CPU-second is what an idle core would give).

    python bench/render.py [--scenario NAME] [--size 640x480] [--seconds 10] [--fps 15] [--multisamples N]
                           [--no-mp4] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tracksim.output.render import gl_backend  # noqa: E402 - before mujoco is imported

os.environ["MUJOCO_GL"] = gl_backend()


def measure(scenario_name: str, width: int, height: int, seconds: float, fps: float, encode: bool,
            multisamples: int = 0) -> dict:
    import dataclasses

    import numpy as np

    from tracksim.cli.common import scenario_argument
    from tracksim.core import seeding
    from tracksim.core.sim import run_closed_loop
    from tracksim.execution.runner import build_plant, initial_pose, loop_config, scenario_world
    from tracksim.output.render import FrameWriter, RenderingPlant, RenderSettings, RunRenderer
    from tracksim.scenario import load_scenario

    scenario = load_scenario(scenario_argument(scenario_name, "bench/render.py"))
    world = scenario_world(scenario, scenario.seed)
    spec = scenario.controllers[0]
    run_seed = seeding.run_seed(scenario.seed, 0)
    plant = build_plant(scenario, world, run_seed)
    settings = RenderSettings(width=width, height=height, fps=fps, multisamples=multisamples)
    renderer = RunRenderer(plant, world.course.points_xy, settings)
    cpu_s: list[float] = []
    frame = renderer.frame

    def timed_frame() -> np.ndarray:  # process CPU of each frame (Mesa's llvmpipe threads included)
        start = time.process_time()
        picture = frame()
        cpu_s.append(time.process_time() - start)
        return picture

    renderer.frame = timed_frame  # type: ignore[method-assign]

    class Discard:
        frames = 0

        def write(self, frame: np.ndarray) -> None:
            self.frames += 1

    with tempfile.TemporaryDirectory() as tmp:
        writer = FrameWriter(Path(tmp) / "bench.mp4", fps) if encode else Discard()
        loop_plant = RenderingPlant(plant, renderer, writer, fps, still=False)
        cpu0, wall0 = time.process_time(), time.perf_counter()
        result = run_closed_loop(loop_plant, spec.build(plant.gauge_m), world.course,
                                 scenario.build_sensor(np.random.default_rng(run_seed)),
                                 initial_pose(scenario, world.course, run_seed),
                                 dataclasses.replace(loop_config(scenario, seconds)), run_index=0, seed=run_seed,
                                 controller_name=spec.name)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        if encode:
            writer.close()
    renderer.close()
    frame_s = np.array(loop_plant.frame_wall_s[1:])  # the first frame includes the context's warm-up
    frame_cpu_s = np.array(cpu_s[1:])
    return {"scenario": scenario.name, "controller": spec.name, "size": f"{width}x{height}", "fps_requested": fps,
            "multisamples": multisamples,
            "simulated_s": float(result.trajectory["time_s"][-1]) if len(result.trajectory) else 0.0,
            "frames": int(len(loop_plant.frame_wall_s)), "encode_mp4": encode,
            "render_ms_median": 1e3 * float(np.median(frame_s)),
            "render_ms_p10": 1e3 * float(np.percentile(frame_s, 10)),
            "render_ms_p90": 1e3 * float(np.percentile(frame_s, 90)),
            "render_fps_median": float(1.0 / np.median(frame_s)),
            "render_cpu_ms_median": 1e3 * float(np.median(frame_cpu_s)),
            "render_fps_per_cpu_second": float(1.0 / np.median(frame_cpu_s)),
            "whole_run_wall_s": wall, "whole_run_cpu_s": cpu,
            "whole_run_wall_per_frame_ms": 1e3 * wall / max(len(loop_plant.frame_wall_s), 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="sand-curved")
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated seconds [s]")
    parser.add_argument("--fps", type=float, default=15.0, help="frames per simulated second")
    parser.add_argument("--multisamples", type=int, default=0, help="antialiasing samples per pixel (default 0)")
    parser.add_argument("--no-mp4", action="store_true", help="only the rendering, not the run with MP4 encoding")
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.lower().split("x"))
    report = {"backend": os.environ["MUJOCO_GL"], "load_average_1min": os.getloadavg()[0],
              "cpus": os.cpu_count(),
              "render_only": measure(args.scenario, width, height, args.seconds, args.fps, False, args.multisamples)}
    if not args.no_mp4:
        report["with_mp4"] = measure(args.scenario, width, height, args.seconds, args.fps, True, args.multisamples)
    text = json.dumps(report, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")


if __name__ == "__main__":
    main()
