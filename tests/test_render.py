"""tracksim render: pictures that show the run (path, trail, ruts, a following camera), never change its numbers,
files of the asked type and size, and one clear line where there is no offscreen OpenGL.

MuJoCo picks its OpenGL backend at import, and the test processes import it with MUJOCO_GL=disable: the renders
run in subprocesses (as the CLI does itself)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tracksim.cli import main
from tracksim.output import render

REPO = Path(__file__).resolve().parents[1]


def _has_gl() -> bool:
    try:
        render.gl_backend()
    except render.NoOffscreenGL:
        return False
    return True


needs_gl = pytest.mark.skipif(not _has_gl(), reason="no offscreen OpenGL (libEGL or libOSMesa)")


def _python(code: str, tmp_path: Path) -> dict:
    env = dict(os.environ, MUJOCO_GL=render.gl_backend() if _has_gl() else "disable")
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_no_offscreen_gl_is_one_line_naming_the_packages(monkeypatch, capsys, tmp_path) -> None:
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(render.ctypes.util, "find_library", lambda name: None)
    code = main(["render", "sand-curved", "--out", str(tmp_path / "x.png")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "libegl-mesa0" in err and "libosmesa6" in err and "Traceback" not in err
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("args, message", [
    (["--out", "x.jpg"], "must end in .png, .mp4, .gif"),
    (["--out", "x.mp4", "--time", "3"], "--time: pictures a still"),
    (["--out", "no-such-dir/x.png"], "does not exist"),
])
def test_bad_options_are_one_line(args, message, capsys, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MUJOCO_GL", "egl")  # the check of the options comes before any OpenGL
    assert main(["render", "sand-curved", *args]) == 2
    assert message in capsys.readouterr().err


def test_a_kinematic_scenario_is_refused(capsys, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "egl")
    assert main(["render", "table3-ideal", "--out", str(tmp_path / "x.png")]) == 2
    assert 'plant.kind = "mujoco"' in capsys.readouterr().err


def test_frame_writer_videos_have_the_frames_and_size_written(tmp_path) -> None:
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (48, 64, 3), dtype=np.uint8) for _ in range(7)]
    for suffix in (".mp4", ".gif"):
        writer = render.FrameWriter(tmp_path / f"v{suffix}", fps=10)
        writer.write_all(frames)
        writer.close()
        reader = imageio_ffmpeg.read_frames(str(tmp_path / f"v{suffix}"))
        meta = next(reader)
        assert meta["size"] == (64, 48) and sum(1 for _ in reader) == 7, suffix
    still = render.FrameWriter(tmp_path / "s.png", fps=10)
    still.write_all(frames)
    still.close()
    import matplotlib.image

    picture = (matplotlib.image.imread(tmp_path / "s.png")[..., :3] * 255).round().astype(np.uint8)
    assert np.array_equal(picture, frames[-1])  # a still is the last frame, lossless


def test_side_by_side_keeps_each_tile() -> None:
    a, b = np.zeros((4, 3, 3), np.uint8), np.full((4, 5, 3), 9, np.uint8)
    both = render.side_by_side([a, b], gap_px=2)
    assert both.shape == (4, 10, 3) and (both[:, :3] == 0).all() and (both[:, 5:] == 9).all()
    assert (both[:, 3:5] == 255).all()


@pytest.mark.slow
@needs_gl
def test_rendering_leaves_the_run_bit_identical_and_draws_path_trail_and_ruts(tmp_path) -> None:
    """A deformable run with and without a renderer: the same trajectory to the last bit; the picture has the
    yellow path and the trail; the texture is darker where the soil sank; the camera follows the vehicle."""
    result = _python("""
        import dataclasses, json, numpy as np
        from tracksim.cli.common import scenario_argument
        from tracksim.core import seeding
        from tracksim.core.sim import run_closed_loop
        from tracksim.execution.runner import build_plant, initial_pose, loop_config, scenario_world
        from tracksim.output.render import RenderingPlant, RenderSettings, RunRenderer
        from tracksim.scenario import load_scenario

        scenario = load_scenario(scenario_argument("loose-sand-deformable", "test"))
        world = scenario_world(scenario, 0)
        spec = scenario.controllers[0]
        seed = seeding.run_seed(0, 0)

        class Frames(list):
            write = list.append

        def run(with_renderer):
            plant = build_plant(scenario, world, seed)
            frames, renderer, loop_plant = Frames(), None, plant
            if with_renderer:
                renderer = RunRenderer(plant, world.course.points_xy, RenderSettings(width=160, height=120, fps=4))
                loop_plant = RenderingPlant(plant, renderer, frames, 4.0, still=False)
            r = run_closed_loop(loop_plant, spec.build(plant.gauge_m), world.course,
                                scenario.build_sensor(np.random.default_rng(seed)),
                                initial_pose(scenario, world.course, seed),
                                dataclasses.replace(loop_config(scenario, 2.0)), seed=seed)
            return r, frames, renderer

        bare, _, _ = run(False)
        drawn, frames, renderer = run(True)
        same = all(np.array_equal(bare.trajectory[c], drawn.trajectory[c], equal_nan=True)
                   for c in bare.trajectory.names)
        last = frames[-1].astype(int)
        yellow = int(((last[..., 0] > 200) & (last[..., 1] > 150) & (last[..., 2] < 80)).sum())
        darker = int((renderer._tex_data.astype(int).sum(-1) < renderer._base_texture.astype(int).sum(-1)).sum())
        print(json.dumps(dict(same=same, frames=len(frames), shape=list(last.shape), yellow=yellow,
                              darker=darker, trail=len(renderer._trail),
                              moved=float(np.abs(frames[0].astype(int) - last).mean()))))
    """, tmp_path)
    assert result["same"]
    assert result["frames"] == 9  # t = 0, 0.25, …, 2.0 s at 4 frames per simulated second
    assert result["shape"] == [120, 160, 3]
    assert result["yellow"] > 20
    assert result["darker"] > 0 and result["trail"] >= 2
    assert result["moved"] > 1.0


@pytest.mark.slow
@needs_gl
def test_render_command_writes_a_still_of_two_runs_side_by_side(tmp_path) -> None:
    done = subprocess.run([sys.executable, "-m", "tracksim", "render", "sand-curved", "--controllers", "morin,adrc",
                           "--time", "1", "--size", "96x64", "--out", "two.png"], cwd=tmp_path,
                          env=dict(os.environ, MUJOCO_GL="disable"), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    import matplotlib.image

    picture = matplotlib.image.imread(tmp_path / "two.png")
    assert picture.shape[:2] == (64, 2 * 96 + 4)


def test_blueprint_eyes_frame_the_course_and_the_vehicle() -> None:
    """The chase eye sits behind the start along the first tangent and looks at it; the overview eye looks at the
    course's centre from above it; a run's tab tracks that run's vehicle; the plots span the runs' time."""
    from tracksim.output.recording import CourseView, runs_blueprint

    s = np.linspace(0.0, 1.0, 200)
    # starts at (10, 5) heading +y, then curves away
    points = np.column_stack([10 + 20 * s**2, 5 + 30 * s, np.full_like(s, 0.4)])
    view = CourseView.of(points)
    assert view.heading_rad == pytest.approx(np.arctan2(30 * 0.0067, 20 * 0.0067**2), abs=0.05)
    eye, target = view.chase_eye(distance_m=12.0, height_m=6.0)
    assert target == pytest.approx([10.0, 5.0, 0.4])
    assert eye[0] == pytest.approx(10.0, abs=0.6) and eye[1] == pytest.approx(5.0 - 12.0, abs=0.1)
    assert eye[2] == pytest.approx(6.4)
    eye, target = view.overview_eye()
    assert target[:2] == pytest.approx([20.0, 20.0]) and eye[2] > target[2] + 10 and eye[1] < target[1]
    pytest.importorskip("rerun")
    blueprint = runs_blueprint([("morin", 0), ("adrc", 0)], view=view, end_time_s=42.0, active_tab=99)
    tabs = blueprint.root_container.contents[0]
    assert [v.name for v in tabs.contents] == ["morin run0", "adrc run0", "run0: all controllers"]
    assert tabs.active_tab == 2  # clamped to the last tab
    eye = tabs.contents[0].properties["EyeControls3D"]
    assert eye.tracking_entity.as_arrow_array().to_pylist() == ["/runs/morin/run0/vehicle"]
