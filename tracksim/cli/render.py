"""``tracksim render SCENARIO_OR_RUN_DIR --out FILE``: a still (``.png``) or a video (``.mp4``, ``.gif``) of runs.

Each pictured run is simulated again (``tracksim.output.render`` draws the MuJoCo plant as it steps), with the
seed of the scenario, or of the run directory's ``meta.json``: the runner is deterministic, so a run directory's
run is replayed as it was (its recorded end point is compared with the replay's and a mismatch is reported, e.g.
after the code changed). Several ``--controllers`` or ``--run`` indices are pictured side by side, one tile each.
A still shows the moment ``--time`` (default: the end of the run).

Needs an offscreen OpenGL (``MUJOCO_GL=egl`` with Mesa, else ``osmesa``; chosen here when ``MUJOCO_GL`` is unset
or ``disable``); without either library the command prints one line naming the Debian packages and exits with 2.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path as FsPath
from typing import Any

from tracksim.cli.common import EXIT_OK, EXIT_USAGE, UsageError, err, parse_overrides, scenario_argument, seed_option

HELP = "render runs of a MuJoCo scenario (or a run directory) to a still (.png) or a video (.mp4, .gif)"
_PROG = "tracksim render"
_REPLAY_TOLERANCE_M = 1e-6


def _size(text: str) -> tuple[int, int]:
    width, sep, height = text.lower().partition("x")
    try:
        w, h = int(width), int(height)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT (e.g. 640x480)") from None
    if not sep or not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"{text!r}: width and height must be in [16, 4096]")
    return w, h


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{value} must be a finite number > 0")
    return value


def _index(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} must be ≥ 0")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", metavar="SCENARIO_OR_RUN_DIR",
                        help="a shipped scenario's name, a scenario file (TOML), or a directory of tracksim run")
    parser.add_argument("--out", required=True, metavar="FILE", help="output file: .png (still), .mp4 or .gif (video)")
    parser.add_argument("--controllers", nargs="+", metavar="NAME",
                        help="controllers to picture, side by side (default: the first; space or comma separated)")
    parser.add_argument("--run", nargs="+", type=_index, default=[0], metavar="K",
                        help="run indices to picture, side by side (default 0)")
    parser.add_argument("--time", type=_positive, metavar="SECONDS",
                        help="a still's moment [s of simulated time] (default: the end of the run)")
    parser.add_argument("--max-time", type=_positive, metavar="SECONDS", help="end a video at this simulated time [s]")
    parser.add_argument("--fps", type=_positive, default=15.0, help="video frames per simulated second (default 15)")
    parser.add_argument("--size", type=_size, default=(640, 480), metavar="WxH",
                        help="frame size of one run (default 640x480)")
    parser.add_argument("--seed", type=seed_option, metavar="S", help="root seed (a scenario; default its own)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                        help="override a scenario key by its dotted name (as tracksim run --set)")
    parser.add_argument("--shadows", action="store_true", help="draw shadows (slower)")
    parser.add_argument("--multisamples", type=_index, default=0, metavar="N",
                        help="antialiasing samples per pixel (default 0; each costs about one picture's time)")


def _ensure_gl() -> int | None:
    """Make sure MuJoCo is (or will be) imported with an offscreen backend; returns an exit code if this process
    had to re-run itself with one (mujoco imported already with another backend), else None."""
    from tracksim.output.render import NoOffscreenGL, gl_backend

    try:
        backend = gl_backend()
    except NoOffscreenGL as exc:
        raise UsageError(f"{_PROG}: {exc}") from None
    if os.environ.get("MUJOCO_GL", "").strip().lower() == backend:
        return None
    os.environ["MUJOCO_GL"] = backend
    if "mujoco" not in sys.modules:
        return None
    # mujoco picked its (non-offscreen) GL backend when it was imported: run again in a fresh interpreter.
    argv = [sys.executable, "-m", "tracksim", "render", *sys.argv[sys.argv.index("render") + 1:]] \
        if "render" in sys.argv else None
    if argv is None:
        raise UsageError(f"{_PROG}: set MUJOCO_GL={backend} before starting Python")
    return subprocess.call(argv, env=os.environ)


def _load(args: argparse.Namespace) -> tuple[Any, int, FsPath | None]:
    """The scenario, the root seed, and the run directory (None for a scenario)."""
    from tracksim.scenario import load_scenario, with_overrides

    source = FsPath(args.source)
    run_dir = source if source.is_dir() else None
    if run_dir is not None:
        scenario_file, meta_file = run_dir / "scenario.toml", run_dir / "meta.json"
        if not scenario_file.is_file() or not meta_file.is_file():
            raise UsageError(f"{_PROG}: {source}: not a run directory (no scenario.toml and meta.json)")
        if args.seed is not None:
            raise UsageError(f"{_PROG}: --seed: a run directory replays its own seed")
        scenario = load_scenario(scenario_file)
        try:
            seed = int(json.loads(meta_file.read_text())["seed"])
        except (ValueError, KeyError, TypeError) as exc:
            raise UsageError(f"{_PROG}: {meta_file}: no seed ({exc})") from None
    else:
        scenario = load_scenario(scenario_argument(args.source, _PROG))
        seed = scenario.seed if args.seed is None else args.seed
    if args.overrides:
        scenario = with_overrides(scenario, parse_overrides(args.overrides, _PROG), source=f"{scenario.file} (--set)")
    if scenario.spec.plant.kind != "mujoco":
        raise UsageError(f"{_PROG}: {scenario.file}: plant.kind: {scenario.spec.plant.kind!r} — rendering needs "
                         "the 3D plant (plant.kind = \"mujoco\")")
    return scenario, seed, run_dir


def _render_run(scenario: Any, seed: int, controller: str, run_index: int, writer: Any, settings: Any,
                max_time_s: float | None, still: bool) -> Any:
    import dataclasses

    import numpy as np

    from tracksim.core import seeding
    from tracksim.core.sim import run_closed_loop
    from tracksim.execution.runner import build_plant, initial_pose, loop_config, scenario_world, shares_ruts
    from tracksim.output.plots import controller_color
    from tracksim.output.render import RenderingPlant, RunRenderer

    world = scenario_world(scenario, seed)
    spec = next(c for c in scenario.controllers if c.name == controller)
    previous = None
    # shared ruts: the earlier runs of this controller leave their ruts for run K (simulated, not pictured)
    for k in range(run_index + 1 if shares_ruts(scenario) else 1):
        k = k if shares_ruts(scenario) else run_index
        run_seed = seeding.run_seed(seed, k)
        plant = build_plant(scenario, world, run_seed)
        if previous is not None:
            from tracksim.physics.mujoco_plant import MujocoPlant

            assert isinstance(plant, MujocoPlant) and isinstance(previous, MujocoPlant)
            plant.carry_ruts(previous)
        pictured = k == run_index
        loop_plant: Any = plant
        if pictured:
            xy = world.course.points_xy
            renderer = RunRenderer(plant, xy, settings, trail_rgb=controller_color(controller))
            loop_plant = RenderingPlant(plant, renderer, writer, settings.fps, still)
        config = loop_config(scenario, max_time_s)
        result = run_closed_loop(loop_plant, spec.build(plant.gauge_m), world.course,
                                 scenario.build_sensor(np.random.default_rng(run_seed)),
                                 initial_pose(scenario, world.course, run_seed), dataclasses.replace(config),
                                 run_index=k, seed=run_seed, controller_name=controller)
        if pictured:
            loop_plant.finish()
            renderer.close()
            return result
        previous = plant
    raise AssertionError("unreachable")


def _check_replay(run_dir: FsPath, result: Any) -> None:
    """Warn when the replayed run does not end where the recorded one did."""
    import numpy as np

    from tracksim.output.files import read_run_csv, run_csv_name

    csv = run_dir / "runs" / run_csv_name(result)
    if not csv.is_file() or len(result.trajectory) == 0:
        return
    recorded = read_run_csv(csv)
    if len(recorded["x_m"]) == 0:
        return
    traj = result.trajectory
    gap = float(np.hypot(recorded["x_m"][-1] - traj["x_m"][-1], recorded["y_m"][-1] - traj["y_m"][-1]))
    if gap > _REPLAY_TOLERANCE_M:
        err(f"{_PROG}: warning: the replay of {csv.name} ends {gap:.3g} m from the recorded run (code or "
            "versions changed since it was written)")


def main(args: argparse.Namespace) -> int:
    code = _ensure_gl()
    if code is not None:
        return code
    from tracksim.execution.runner import select_controllers
    from tracksim.output.render import STILL_SUFFIXES, VIDEO_SUFFIXES, FrameWriter, RenderSettings
    from tracksim.scenario import with_controllers

    out = FsPath(args.out)
    if out.suffix.lower() not in STILL_SUFFIXES + VIDEO_SUFFIXES:
        raise UsageError(f"{_PROG}: --out: {args.out!r} must end in {', '.join(STILL_SUFFIXES + VIDEO_SUFFIXES)}")
    if not out.parent.is_dir():
        raise UsageError(f"{_PROG}: --out: directory {str(out.parent)!r} does not exist")
    still = out.suffix.lower() in STILL_SUFFIXES
    if args.time is not None and not still:
        raise UsageError(f"{_PROG}: --time: pictures a still; a video's end is --max-time")
    scenario, seed, run_dir = _load(args)
    names = [n.strip() for v in (args.controllers or []) for n in v.split(",") if n.strip()] or None
    if names and run_dir is None:
        scenario, names = with_controllers(scenario, names, source=f"{scenario.file} (--controllers)")
    specs = select_controllers(scenario, names)
    controllers = [s.name for s in specs] if names else [specs[0].name]
    max_time_s = args.time if still else args.max_time
    settings = RenderSettings(width=args.size[0], height=args.size[1], fps=args.fps, shadows=args.shadows,
                              multisamples=args.multisamples)
    tiles = [(c, k) for c in controllers for k in dict.fromkeys(args.run)]
    err(f"tracksim: render {scenario.name}: {', '.join(f'{c} run {k}' for c, k in tiles)} → {out}")
    with tempfile.TemporaryDirectory(prefix="tracksim-render-") as tmp:
        parts = []
        for i, (controller, k) in enumerate(tiles):
            part = out if len(tiles) == 1 else FsPath(tmp) / f"tile{i}{'.png' if still else '.mp4'}"
            writer = FrameWriter(part, settings.fps)
            result = _render_run(scenario, seed, controller, k, writer, settings, max_time_s, still)
            writer.close()
            if run_dir is not None:
                _check_replay(run_dir, result)
            if result.status != "finished" and not (max_time_s and result.status == "timeout"):
                err(f"tracksim: {controller} run {k}: {result.status}: {result.reason}")
            parts.append(part)
        if len(tiles) > 1:
            _compose(parts, out, settings.fps, still)
    print(f"render:  {out}")
    return EXIT_OK if out.exists() else EXIT_USAGE


def _compose(parts: list[FsPath], out: FsPath, fps: float, still: bool) -> None:
    """Tiles side by side: stills at once, videos frame by frame (a shorter run holds its last frame)."""
    import matplotlib.image
    import numpy as np

    from tracksim.output.render import FrameWriter, side_by_side

    writer = FrameWriter(out, fps)
    if still:
        writer.write(side_by_side([(matplotlib.image.imread(p)[..., :3] * 255).astype(np.uint8) for p in parts]))
    else:
        import imageio_ffmpeg

        readers = [imageio_ffmpeg.read_frames(str(p)) for p in parts]
        meta = [next(r) for r in readers]
        sizes = [m["size"] for m in meta]
        last: list[Any] = [None] * len(readers)
        while True:
            done = 0
            for i, r in enumerate(readers):
                try:
                    raw = next(r)
                    last[i] = np.frombuffer(raw, dtype=np.uint8).reshape(sizes[i][1], sizes[i][0], 3)
                except StopIteration:
                    done += 1
            if done == len(readers):
                break
            writer.write(side_by_side(last))
    writer.close()
