"""Validated scenario data (:mod:`.schema`) → the objects of a run: course, terrain, plant, controllers, sensor.

Nothing here validates: every value was checked once by the schema. The tables are the runtime's configuration
objects: a path shape builds its course (``course()``), a terrain kind its terrain (``build()``, with its features'
``apply`` and its regions' ``mask``), and the sensor, the drive errors and the soil variation are handed to
``NavSensor``, ``TrackDrive`` and ``SoilField`` as they are; plant kinds are built here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from tracksim.core.metrics import MetricWindow
from tracksim.scenario import schema

if TYPE_CHECKING:
    from tracksim.core.paths import Course
    from tracksim.core.plant import Plant
    from tracksim.core.sensors import NavSensor
    from tracksim.physics.materials import Material
    from tracksim.physics.soil_variation import SoilField
    from tracksim.physics.terrain import Terrain
    from tracksim.physics.vehicle import VehicleParams
    from tracksim.scenario.site import SiteInfo
    from tracksim_controllers.types import Controller

__all__ = ["ControllerSpec", "Scenario"]


@dataclass(frozen=True)
class ControllerSpec:
    """One controller to run: a built-in (registry name, preset, parameter overrides) or a plug-in (its class as
    ``"module:Class"`` and the constructor's keyword arguments, :mod:`.plugins`).

    Attributes:
        name: The name of its ``[controllers.<name>]`` table (summary rows, run files and recording entities).
        preset: The built-in's preset; None for a plug-in.
        overrides: The built-in's parameter overrides, or the plug-in's keyword arguments.
        class_ref: The plug-in's class, ``"module:Class"``; None for a built-in.
        search_path: Directory put on ``sys.path`` before importing ``class_ref`` (the working directory at load).
    """

    name: str
    preset: str | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    class_ref: str | None = None
    search_path: str | None = None

    def build(self, gauge_m: float) -> Controller:
        """A fresh controller splitting (v, ω) with track gauge ``gauge_m`` [m]: ``tracksim_controllers.make``, or
        the plug-in's class (given ``gauge_m`` if its constructor has that parameter)."""
        if self.class_ref is not None:
            from tracksim.scenario import plugins

            return plugins.construct(self.class_ref, self.overrides, gauge_m, self.search_path)
        import tracksim_controllers as controllers

        assert self.preset is not None, "a built-in controller has a preset"
        return controllers.make(self.name, self.preset, dict(self.overrides), gauge_m)


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario and what it names outside the file.

    Attributes:
        file: The scenario file.
        spec: The validated file (:class:`.schema.ScenarioFile`); its tables are also attributes here
            (``scenario.plant.kind``, ``scenario.path.shape``, ``scenario.stop.timeout_s`` …).
        data: The file as parsed TOML (for :func:`.load.with_overrides`).
        controllers: The controllers to run, in the order written.
        waypoints: The points of a ``waypoints`` path (read from its CSV or inline), else None.
        vehicle_params: The MuJoCo vehicle's ``tracksim.physics.vehicle.VehicleParams``, None for kinematic.
        materials: Material registry with the scenario's ``[materials]`` changes (MuJoCo), else None.
        site: The site (``tracksim.scenario.site.SiteInfo``: origin, DEM and material map records) of a
            geo-referenced scenario or a DEM terrain, else None.
    """

    file: FsPath
    spec: schema.ScenarioFile
    data: Mapping[str, Any]
    controllers: tuple[ControllerSpec, ...]
    waypoints: tuple[tuple[float, float], ...] | None = None
    vehicle_params: VehicleParams | None = None
    materials: Mapping[str, Material] | None = None
    site: SiteInfo | None = None

    def __getattr__(self, name: str) -> Any:
        if name in schema.ScenarioFile.model_fields and name not in ("controllers", "metrics", "site"):
            return getattr(self.spec, name)
        raise AttributeError(name)

    @property
    def controller_names(self) -> tuple[str, ...]:
        """The configured controllers, in the order they run."""
        return tuple(c.name for c in self.controllers)

    @property
    def metrics(self) -> MetricWindow:
        """Window of the metrics (paper eq. 72)."""
        return MetricWindow(**self.spec.metrics.model_dump())

    @property
    def track_gauge_m(self) -> float:
        """Gauge the controllers split (v, ω) with [m]: the vehicle's for MuJoCo, ``plant.gauge_m`` for kinematic."""
        if self.vehicle_params is not None:
            return float(self.vehicle_params.gauge_m)
        assert self.spec.plant.kind == "kinematic", "a MuJoCo scenario has its vehicle's parameters"
        return self.spec.plant.gauge_m

    def build_course(self) -> Course:
        """The reference path (``tracksim.core.paths.Course``)."""
        return self.spec.path.course(self.waypoints)

    def build_terrain(self, rng: np.random.Generator,
                      roughness_rng: np.random.Generator | None = None) -> Terrain | None:
        """The terrain of a MuJoCo plant (``tracksim.physics.terrain.Terrain``), else None: fractal heights from
        ``rng``; ``[terrain.roughness]`` (if set) from ``roughness_rng``, added to the base surface before the
        features (which stay as designed)."""
        terrain = self.spec.terrain
        if terrain is None:
            return None
        if terrain.kind == "dem":  # its surface is the site's DEM window, resolved when the file was loaded
            return terrain.build_on_site(self.site, rng, roughness_rng)
        return terrain.build(rng, roughness_rng)

    def build_soil_field(self, terrain: Terrain, rng: np.random.Generator) -> SoilField | None:
        """The ``tracksim.physics.soil_variation.SoilField`` of ``[terrain.soil_variation]`` over ``terrain``
        (drawn from ``rng``), or None if the soil is uniform."""
        variation = self.spec.terrain.soil_variation if self.spec.terrain is not None else None
        if variation is None or not variation.active:
            return None
        from tracksim.physics.soil_variation import SoilField

        return SoilField(variation, (terrain.half_size_x_m, terrain.half_size_y_m), rng)

    def build_plant(self, terrain: Terrain | None = None, soil: SoilField | None = None,
                    rng: np.random.Generator | None = None) -> Plant:
        """A fresh plant (``tracksim.core.plant.Plant``): for MuJoCo on the built ``terrain``, with the soil field
        ``soil`` (:meth:`build_soil_field`); either kind with the drive errors of ``[plant.drive_errors]`` drawn from
        ``rng`` (required if they have a gain error). With ``ruts = "shared"`` the plant keeps its deformed soil over
        ``reset`` (and the runner hands it on to the next run's plant, ``MujocoPlant.carry_ruts``).
        """
        plant = self.spec.plant
        if plant.kind == "kinematic":
            from tracksim.core.drive_errors import WithDriveErrors
            from tracksim.core.kinematic import KinematicPlant

            kinematic = KinematicPlant.from_config(plant)
            errors = plant.drive_errors
            return WithDriveErrors(kinematic, errors, rng) if errors is not None and errors.active else kinematic
        from tracksim.physics.mujoco_plant import MujocoPlant

        assert self.vehicle_params is not None, "a MuJoCo scenario has its vehicle's parameters"
        vehicle = self.vehicle_params
        if plant.drive_time_constant_s is not None:
            import dataclasses

            vehicle = dataclasses.replace(vehicle, drive=dataclasses.replace(
                vehicle.drive, time_constant_s=plant.drive_time_constant_s))
        return MujocoPlant(terrain, plant, vehicle=vehicle, materials=self.materials, soil=soil, rng=rng)

    def build_sensor(self, rng: np.random.Generator) -> NavSensor:
        """A fresh ``tracksim.core.sensors.NavSensor`` drawing its noise from ``rng``."""
        from tracksim.core.sensors import NavSensor

        return NavSensor(self.spec.sensors, rng)

    def initial_pose(self, course: Course, rng: np.random.Generator | None = None) -> npt.NDArray[np.float64]:
        """Start pose (x [m], y [m], yaw [rad]) on ``course``, perturbed with ``rng`` if jitter is set."""
        initial = self.spec.initial
        if initial.pose is not None:
            pose = np.array(initial.pose, dtype=float)
        else:
            x0, y0, yaw0 = course.pose_at(0.0)
            # Offset along the start normal (left = +90°), so y_e(0) = offset_m with conventions.py signs.
            pose = np.array([x0 - initial.offset_m * math.sin(yaw0), y0 + initial.offset_m * math.cos(yaw0),
                             yaw0 + initial.heading_offset_rad])
        if rng is not None and (initial.jitter_position_m > 0.0 or initial.jitter_yaw_rad > 0.0):
            pose[:2] += rng.normal(0.0, initial.jitter_position_m, size=2)
            pose[2] += rng.normal(0.0, initial.jitter_yaw_rad)
        return pose
