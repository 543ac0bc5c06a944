"""Offscreen pictures of MuJoCo runs: stills (PNG) and videos (MP4, GIF) made with MuJoCo's own renderer.

What is drawn: the plant's vehicle (its compiled geoms, at the simulated joint state), the terrain heightfield
textured by material (``tracksim.physics.materials.Material.rgb``, the colours of the Rerun recording's terrain
mesh) and shaded where the soil has sunk (a deformable soil's ruts: the heightfield the contact sees, darkened by
its depth below the undisturbed surface), the reference path and the vehicle's trail as capsules lifted onto the
ground, seen from a camera that follows the vehicle (its look-at point at the chassis, its azimuth lagging the
heading through a first-order filter of time constant ``follow_tau_s``, so that turns stay readable).

The picture is a separate *render model* compiled from the plant's own MJCF builder
(:func:`tracksim.physics.vehicle.build_arena`) plus a terrain texture; each frame copies the plant's ``qpos``
and (on deformable soil) its heightfield into it and runs only the kinematics, so rendering never touches the
simulation's model or data (results with and without a renderer are bit-identical).

Headless OpenGL: ``MUJOCO_GL`` must name an offscreen backend before ``mujoco`` is imported. :func:`gl_backend`
picks ``egl`` (Mesa's llvmpipe software rasteriser through ``libEGL``; Debian ``libegl1 libegl-mesa0
libgl1-mesa-dri``) and else ``osmesa`` (Debian ``libosmesa6``); :class:`NoOffscreenGL` names what to install when
neither library is found. Video frames go to ffmpeg through ``imageio-ffmpeg`` (its wheel ships the binary):
H.264 for ``.mp4``, a palette pass for ``.gif``.
"""

from __future__ import annotations

import ctypes.util
import math
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["FrameWriter", "NoOffscreenGL", "RenderSettings", "RenderingPlant", "RunRenderer", "gl_backend",
           "side_by_side",
           "VIDEO_SUFFIXES", "STILL_SUFFIXES"]

STILL_SUFFIXES = (".png",)
VIDEO_SUFFIXES = (".mp4", ".gif")
#: Offscreen backends in the order tried, with the library each needs and the Debian packages that provide it.
_BACKENDS = (("egl", "EGL", "libegl1 libegl-mesa0 libgl1-mesa-dri"), ("osmesa", "OSMesa", "libosmesa6"))
_PATH_RGBA = (1.0, 0.78, 0.0, 1.0)
_LIFT_M = 0.04
#: A rut this deep [m] is drawn at the darkest shade (``_RUT_DARKEST`` of the material colour).
_RUT_FULL_DEPTH_M = 0.08
_RUT_DARKEST = 0.45
#: Grid lines every this many metres on the terrain texture (a sense of scale and of motion).
_GRID_SPACING_M = 10.0


class NoOffscreenGL(RuntimeError):
    """Neither EGL nor OSMesa is available (the message names the Debian packages to install)."""


def gl_backend() -> str:
    """The offscreen ``MUJOCO_GL`` backend to use: the environment's if it names ``egl`` or ``osmesa``, else the
    first of egl, osmesa whose library is installed.

    Raises:
        NoOffscreenGL: neither library is found.
    """
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if chosen in {name for name, _, _ in _BACKENDS}:
        return chosen
    for name, library, _ in _BACKENDS:
        if ctypes.util.find_library(library):
            return name
    packages = " or ".join(f"{packages} ({name})" for name, _, packages in _BACKENDS)
    raise NoOffscreenGL(f"no offscreen OpenGL for MuJoCo: neither libEGL nor libOSMesa is installed; "
                        f"install {packages}, e.g. apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri")


@dataclass(frozen=True)
class RenderSettings:
    """How a run is pictured.

    Attributes:
        width, height: Frame size [px] of one run.
        fps: Frames per simulated second [1/s] (a video plays in simulated time).
        distance_m: Camera distance from the chassis [m].
        elevation_deg: Camera elevation (negative: looking down) [deg].
        azimuth_offset_deg: Camera azimuth relative to the heading [deg] (0: straight behind).
        follow_tau_s: Time constant of the camera's heading filter [s].
        shadows: Draw shadows (about twice the cost per frame on a software rasteriser).
        multisamples: Samples per pixel of the offscreen buffer's antialiasing (0: none; each sample costs about
            as much as the whole picture on a software rasteriser).
    """

    width: int = 640
    height: int = 480
    fps: float = 15.0
    distance_m: float = 9.0
    elevation_deg: float = -24.0
    azimuth_offset_deg: float = 35.0
    follow_tau_s: float = 1.5
    shadows: bool = False
    multisamples: int = 0


def _terrain_texture(terrain: Any, shape: tuple[int, int]) -> npt.NDArray[np.uint8]:
    """Material colours on a (rows, cols) grid over the terrain rectangle, rows from +y (image top) to −y, with
    faint grid lines every :data:`_GRID_SPACING_M`."""
    from tracksim.physics.terrain import material_rgb

    rows, cols = shape
    x = np.linspace(-terrain.half_size_x_m, terrain.half_size_x_m, cols)
    y = np.linspace(terrain.half_size_y_m, -terrain.half_size_y_m, rows)
    xx, yy = np.meshgrid(x, y)
    palette = np.stack([material_rgb(name) for name in terrain.material_names]).astype(np.float64)
    rgb = palette[terrain.material_index_at(xx, yy)]
    cell = 2.0 * terrain.half_size_x_m / max(cols - 1, 1)
    on_line = ((np.abs((xx + _GRID_SPACING_M / 2) % _GRID_SPACING_M - _GRID_SPACING_M / 2) < 0.6 * cell)
               | (np.abs((yy + _GRID_SPACING_M / 2) % _GRID_SPACING_M - _GRID_SPACING_M / 2) < 0.6 * cell))
    rgb[on_line] *= 0.88
    return np.clip(rgb, 0, 255).astype(np.uint8)


class RunRenderer:
    """Frames of one plant's run (``tracksim.physics.mujoco_plant.MujocoPlant``) as it is simulated.

    Args:
        plant: The plant being run (read only: its ``params``, ``terrain``, ``model`` and ``data``).
        path_xy: Reference path points (N, 2) [m], drawn on the ground.
        settings: Frame size, camera.
        trail_rgb: Colour of the vehicle's trail (0–255).
    """

    def __init__(self, plant: Any, path_xy: npt.ArrayLike, settings: RenderSettings = RenderSettings(),
                 trail_rgb: Sequence[int] = (200, 40, 40)) -> None:
        import mujoco
        from dm_control import mjcf

        from tracksim.physics.vehicle import build_arena

        self.settings = settings
        self._plant = plant
        terrain = plant.terrain
        arena = build_arena(plant.params, terrain, timestep_s=plant.timestep_s)
        arena.visual.get_children("global").set_attributes(offwidth=max(settings.width, 640),
                                                           offheight=max(settings.height, 480))
        arena.visual.get_children("quality").set_attributes(shadowsize=2048 if settings.shadows else 0,
                                                            offsamples=settings.multisamples)
        arena.visual.get_children("headlight").set_attributes(ambient=[0.3, 0.3, 0.3], diffuse=[0.3, 0.3, 0.3],
                                                             specular=[0.05, 0.05, 0.05])
        # a low sun from the south-west: the relief's slopes shade differently (a light from straight above, the
        # plant's, shows a rough field as flat)
        arena.worldbody.add("light", name="sun", directional=True, dir=[0.55, 0.45, -0.7], diffuse=[0.55, 0.55, 0.5],
                            specular=[0.05, 0.05, 0.05], castshadow=False)
        arena.asset.add("texture", name="sky", type="skybox", builtin="gradient", rgb1=[0.55, 0.70, 0.88],
                        rgb2=[0.93, 0.95, 0.98], width=256, height=256)
        self._tex_shape: tuple[int, int] | None = None
        if terrain is not None:
            nrow, ncol = terrain.heights_m.shape
            side = int(min(1024, max(256, 2 * max(nrow, ncol))))
            aspect = terrain.half_size_y_m / terrain.half_size_x_m
            self._tex_shape = ((max(2, round(side * aspect)), side) if aspect <= 1
                               else (side, max(2, round(side / aspect))))
            self._base_texture = _terrain_texture(terrain, self._tex_shape)
            texture = arena.asset.add("texture", name="terrain_material", type="2d", builtin="flat",
                                      width=self._tex_shape[1], height=self._tex_shape[0], rgb1=[1, 1, 1])
            material = arena.asset.add("material", name="terrain_material", texture=texture, texuniform=False,
                                       texrepeat=[1, 1], specular=0.05, shininess=0.05)
            arena.worldbody.find("geom", "ground").material = material
        else:
            checker = arena.asset.add("texture", name="ground_checker", type="2d", builtin="checker",
                                      width=512, height=512, rgb1=[0.62, 0.62, 0.6], rgb2=[0.55, 0.55, 0.53])
            ground = arena.worldbody.find("geom", "ground")
            ground.material = arena.asset.add("material", name="ground_checker", texture=checker,
                                              texrepeat=[40, 40])
        physics = mjcf.Physics.from_mjcf_model(arena)
        self._m, self._d = physics.model.ptr, physics.data.ptr
        self._physics = physics  # owns the model and data
        src = plant.model
        if self._m.nq != src.nq:
            raise RuntimeError(f"render model has nq = {self._m.nq}, the plant's {src.nq}")
        self._hfield_id = None
        if terrain is not None:
            self._bind_heightfield(src)
        self._renderer = mujoco.Renderer(self._m, height=settings.height, width=settings.width)
        if self._hfield_id is not None:
            mujoco.mjr_uploadTexture(self._m, self._renderer._mjr_context, self._tex_id)
        self._opt = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.distance = settings.distance_m
        self._camera.elevation = settings.elevation_deg
        self._chassis = self._m.body(self._chassis_name(src)).id
        self._src_chassis = plant.chassis_body_id
        self._heading: float | None = None
        self._last_t: float | None = None
        self._path = self._on_ground(np.asarray(path_xy, dtype=np.float64)[:, :2], min_spacing_m=0.5)
        self._trail: list[npt.NDArray[np.float64]] = []
        self._src_xpos = plant.data.xpos[self._src_chassis]
        self._trail_rgba = np.array([*np.asarray(trail_rgb, float) / 255.0, 1.0], dtype=np.float32)

    def _bind_heightfield(self, src: Any) -> None:
        """Point the render model's heightfield and terrain texture at the plant's (its sink room, ground offset and
        current heights), so that each frame copies what the plant's soil did."""
        assert self._tex_shape is not None
        hid = src.hfield("terrain").id
        self._hfield_id = self._m.hfield("terrain").id
        # the plant's heightfield scaling (its sink room) and ground offset, then its current heights
        self._m.hfield_size[self._hfield_id] = src.hfield_size[hid]
        ground = self._m.geom("ground").id
        self._m.geom_pos[ground] = src.geom_pos[src.geom("ground").id]
        adr, n = src.hfield_adr[hid], src.hfield_nrow[hid] * src.hfield_ncol[hid]
        self._src_hfield = src.hfield_data[adr:adr + n]
        dst = self._m.hfield_adr[self._hfield_id]
        self._dst_hfield = self._m.hfield_data[dst:dst + n]
        self._shape = (int(src.hfield_nrow[hid]), int(src.hfield_ncol[hid]))
        self._undisturbed = np.array(self._src_hfield, dtype=np.float64)  # before any run deforms it
        self._elevation_m = float(src.hfield_size[hid][2])
        self._tex_id = self._m.texture("terrain_material").id
        tex_adr = self._m.tex_adr[self._tex_id]
        self._tex_data = self._m.tex_data[tex_adr:tex_adr + self._base_texture.size].reshape(
            (*self._tex_shape, 3))
        self._tex_data[:] = self._base_texture
        self._ground_z = float(src.geom_pos[src.geom("ground").id][2])

    @staticmethod
    def _chassis_name(model: Any) -> str:
        names = [model.body(i).name for i in range(model.nbody)]
        return next(n for n in names if n.endswith("/chassis"))

    def _height(self, x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        terrain = self._plant.terrain
        return np.zeros_like(x) if terrain is None else terrain.height_at(x, y)

    def _on_ground(self, xy: npt.NDArray[np.float64], min_spacing_m: float) -> npt.NDArray[np.float64]:
        keep = [0]
        for i in range(1, len(xy)):
            if np.hypot(*(xy[i] - xy[keep[-1]])) >= min_spacing_m or i == len(xy) - 1:
                keep.append(i)
        xy = xy[keep]
        return np.column_stack([xy, self._height(xy[:, 0], xy[:, 1]) + _LIFT_M])

    def observe(self) -> None:
        """Add the chassis position to the trail if it moved 0.3 m since the last point (call every step)."""
        xy = self._src_xpos[:2]
        if not self._trail or (xy[0] - self._trail[-1][0]) ** 2 + (xy[1] - self._trail[-1][1]) ** 2 >= 0.09:
            z = float(self._height(xy[:1].copy(), xy[1:].copy())[0]) + 1.5 * _LIFT_M
            self._trail.append(np.array([xy[0], xy[1], z]))

    def _sync(self) -> None:
        """The plant's joint state and (deformable soil) heightfield into the render model, then kinematics."""
        import mujoco

        self._d.qpos[:] = self._plant.data.qpos
        mujoco.mj_kinematics(self._m, self._d)
        mujoco.mj_camlight(self._m, self._d)
        if self._hfield_id is None or self._plant.deformation is None:
            return
        if not np.array_equal(self._dst_hfield, self._src_hfield):
            self._dst_hfield[:] = self._src_hfield
            mujoco.mjr_uploadHField(self._m, self._renderer._mjr_context, self._hfield_id)
            depth_m = np.maximum(self._undisturbed - self._dst_hfield, 0.0).reshape(self._shape) * self._elevation_m
            # hfield row 0 is at −y, texture row 0 at +y: flip, then nearest-neighbour onto the texture grid
            assert self._tex_shape is not None
            rows = np.linspace(self._shape[0] - 1, 0, self._tex_shape[0]).round().astype(int)
            cols = np.linspace(0, self._shape[1] - 1, self._tex_shape[1]).round().astype(int)
            shade = 1.0 - (1.0 - _RUT_DARKEST) * np.clip(depth_m[np.ix_(rows, cols)] / _RUT_FULL_DEPTH_M, 0, 1)
            self._tex_data[:] = (self._base_texture * shade[..., None]).astype(np.uint8)
            mujoco.mjr_uploadTexture(self._m, self._renderer._mjr_context, self._tex_id)

    def _follow(self, t_s: float) -> None:
        xpos = self._d.xpos[self._chassis]
        xmat = self._d.xmat[self._chassis].reshape(3, 3)
        heading = math.atan2(xmat[1, 0], xmat[0, 0])
        if self._heading is None or self._last_t is None:
            self._heading = heading
        else:
            gain = 1.0 - math.exp(-max(t_s - self._last_t, 0.0) / self.settings.follow_tau_s)
            self._heading += gain * math.remainder(heading - self._heading, math.tau)
        self._last_t = t_s
        self._camera.lookat[:] = xpos
        self._camera.azimuth = math.degrees(self._heading) + self.settings.azimuth_offset_deg

    def _add_capsules(self, scene: Any, points: npt.NDArray[np.float64], radius_m: float,
                      rgba: npt.ArrayLike) -> None:
        import mujoco

        rgba = np.asarray(rgba, dtype=np.float32)
        for a, b in zip(points[:-1], points[1:], strict=True):
            if scene.ngeom >= scene.maxgeom:
                return
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.zeros(9), rgba)
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, radius_m, a, b)
            scene.ngeom += 1

    def frame(self) -> npt.NDArray[np.uint8]:
        """The picture of the plant's current state, (height, width, 3) RGB."""
        import mujoco

        self._sync()
        t_s = float(self._plant.data.time)
        self._follow(t_s)
        self.observe()
        r = self._renderer
        r.update_scene(self._d, camera=self._camera, scene_option=self._opt)
        scene = r.scene
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.settings.shadows
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._add_capsules(scene, self._path, 0.05, _PATH_RGBA)
        if len(self._trail) > 1:
            self._add_capsules(scene, np.array(self._trail), 0.06, self._trail_rgba)
        return r.render()

    def close(self) -> None:
        """Free the OpenGL context."""
        self._renderer.close()


class RenderingPlant:
    """A plant that renders: delegates everything to ``plant`` and writes ``renderer``'s frame to ``writer`` each
    time the simulation passes the next frame time (every 1/``fps`` s of simulated time), or, for a ``still``,
    once at :meth:`finish`. ``frame_wall_s`` holds the wall time of each frame's rendering [s] (bench/render.py)."""

    def __init__(self, plant: Any, renderer: Any, writer: Any, fps: float, still: bool) -> None:
        self._plant, self._renderer, self._writer = plant, renderer, writer
        self._period_s = 1.0 / fps
        self._next_s = 0.0
        self._still = still
        self.frame_wall_s: list[float] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._plant, name)

    def reset(self, pose: Any) -> Any:
        state = self._plant.reset(pose)
        self._next_s = float(self._plant.data.time)
        if not self._still:
            self._emit()
        return state

    def step(self, v_left_mps: float, v_right_mps: float, duration_s: float) -> Any:
        state = self._plant.step(v_left_mps, v_right_mps, duration_s)
        self._renderer.observe()
        if not self._still and float(self._plant.data.time) >= self._next_s - 1e-9:
            self._emit()
        return state

    def _emit(self) -> None:
        start = time.perf_counter()
        frame = self._renderer.frame()
        self.frame_wall_s.append(time.perf_counter() - start)
        self._writer.write(frame)
        self._next_s += self._period_s

    def finish(self) -> None:
        """A still: the state where the run stopped."""
        if self._still:
            self._emit()


def side_by_side(frames: Sequence[npt.NDArray[np.uint8]], gap_px: int = 4) -> npt.NDArray[np.uint8]:
    """Frames of equal height next to each other, separated by white gaps of ``gap_px`` [px]."""
    if len(frames) == 1:
        return frames[0]
    height = frames[0].shape[0]
    gap = np.full((height, gap_px, 3), 255, dtype=np.uint8)
    parts: list[npt.NDArray[np.uint8]] = []
    for i, f in enumerate(frames):
        if i:
            parts.append(gap)
        parts.append(f)
    return np.concatenate(parts, axis=1)


class FrameWriter:
    """Frames into a still (``.png``: the last frame written) or a video (``.mp4``, ``.gif``) at ``fps``.

    Video frames stream to ffmpeg (``imageio-ffmpeg``) as they come; the file is complete after :meth:`close`.
    """

    def __init__(self, path: str | FsPath, fps: float) -> None:
        self.path = FsPath(path)
        self.suffix = self.path.suffix.lower()
        if self.suffix not in STILL_SUFFIXES + VIDEO_SUFFIXES:
            raise ValueError(f"{self.path}: the file type must be one of "
                             f"{', '.join(STILL_SUFFIXES + VIDEO_SUFFIXES)}")
        self.fps = float(fps)
        self.frames = 0
        self._last: npt.NDArray[np.uint8] | None = None
        self._video: Any = None

    def _open(self, frame: npt.NDArray[np.uint8]) -> Any:
        import imageio_ffmpeg

        height, width = frame.shape[:2]
        if self.suffix == ".gif":
            params = dict(codec="gif", pix_fmt_out="rgb8", macro_block_size=1, output_params=[
                "-vf", "split[a][b];[a]palettegen=stats_mode=diff[p];[b][p]paletteuse=dither=bayer"])
        else:
            params = dict(codec="libx264", pix_fmt_out="yuv420p", quality=7, macro_block_size=2)
        writer = imageio_ffmpeg.write_frames(str(self.path), (width, height), fps=self.fps, ffmpeg_log_level="error",
                                             **params)
        writer.send(None)
        return writer

    def write(self, frame: npt.NDArray[np.uint8]) -> None:
        """Add a frame ((height, width, 3) RGB)."""
        frame = np.ascontiguousarray(frame)
        if self.suffix in VIDEO_SUFFIXES:
            if self.suffix == ".mp4" and (frame.shape[0] % 2 or frame.shape[1] % 2):
                frame = np.ascontiguousarray(frame[: frame.shape[0] // 2 * 2, : frame.shape[1] // 2 * 2])
            if self._video is None:
                self._video = self._open(frame)
            self._video.send(frame)
        self._last = frame
        self.frames += 1

    def write_all(self, frames: Iterable[npt.NDArray[np.uint8]]) -> None:
        for frame in frames:
            self.write(frame)

    def close(self) -> None:
        """Finish the file (a still: write the last frame as PNG)."""
        if self._video is not None:
            self._video.close()
            self._video = None
        elif self.suffix in STILL_SUFFIXES and self._last is not None:
            import matplotlib.image

            matplotlib.image.imsave(self.path, self._last)
