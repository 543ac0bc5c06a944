"""MuJoCo plant: the THEMIS-like tracked vehicle on terrain, with slip that emerges from contact physics.

Implements :class:`tracksim.core.plant.Plant` (same interface as the kinematic plant of paper eq. 1–2), so controllers
and EKFs run on it unchanged. There is no ICR, steering-efficiency or slip parameter: belt speeds drive the pads'
``surfacevel``; turning and slip come from the contact constraints, masses, friction and motion resistance.

Per physics step MuJoCo does everything in C (``mj_step`` with ``nstep``). The *terrain layer*
(:mod:`tracksim.physics.terrain_layer`: belt surfacevel, material under each pad times the local factors of a
spatially varying soil (``tracksim/physics/soil_variation.py``) if one is given, Janosi–Hanamoto shear, motion
resistance) runs in numpy every ``layer_period_s`` (default 10 ms = 5 steps at dt = 2 ms) and holds its outputs
over the period. The drive model (``tracksim/physics/drive.py``, exact for any interval) turns commands into belt
speeds. Its force limit acts through the plant: once per layer period the layer bounds each belt's traction by its
friction capacity; only where a belt delivers more than 0.9 F_max do the belts switch to their own dynamics, one
physics step at a time (traction and slope from ``mj_forward``), until the motor can deliver the speed law again.

**Time.** :meth:`MujocoPlant.step` advances the simulation to the absolute time t₀ + Σ durations, rounded to whole
physics steps (the rounding never accumulates: after any sequence of calls the plant is within half a step of the
requested time). Layer periods run on their own grid of whole periods: a call that ends inside a period advances
the drive (and so the reported belt speeds) exactly to the end of the call, while the layer's outputs, belt
surfacevel included, are held until the period completes, so splitting a call changes nothing.

Reported state (:class:`tracksim.core.plant.PlantState`): pose = (x, y, yaw) of the chassis origin (= centre of mass),
yaw of the chassis x axis projected on the ground plane; twist = (v_x, v_y, ω_z) in the **yaw-aligned ground-plane
frame** (world velocity of the CoM rotated by −yaw; ω_z = world-z angular rate), which is what planar ICR models and
the EKFs describe; belt speeds = the drive model's actual belt speeds ("measured track speeds").
"""

from __future__ import annotations

import hashlib
import math
import pickle
import threading
from collections import OrderedDict
from collections.abc import Mapping
from typing import TYPE_CHECKING, Literal

import mujoco
import numpy as np
import numpy.typing as npt
from dm_control import mjcf

from tracksim.core.config import Boolean, Table, Text, real
from tracksim.core.plant import PlantDiverged, PlantState
from tracksim.physics.drive import DriveErrors, TrackDrive
from tracksim.physics.materials import MATERIALS, Material
from tracksim.physics.terrain_layer import JANOSI_FLOOR_FRACTION, FloatArray, TerrainLayer, TerrainLayerConfig
from tracksim.physics.vehicle import GRAVITY_MPS2, THEMIS, BuiltModel, VehicleParams, build_physics
from tracksim.physics.vehicle_ids import VehicleIds

if TYPE_CHECKING:
    from tracksim.physics.soil_variation import SoilField
    from tracksim.physics.terrain import Terrain
    from tracksim.physics.terramechanics import DeformableTerrain

__all__ = ["JANOSI_FLOOR_FRACTION", "MAX_TILT_RAD", "MujocoPlant", "MujocoPlantConfig", "MujocoPlantOptions",
           "clear_compiled_models", "compiled_model"]

#: Roll or pitch beyond this is a rollover [rad].
MAX_TILT_RAD = math.radians(60.0)
_INSTABILITY_WARNINGS = ((mujoco.mjtWarning.mjWARN_BADQPOS, "bad qpos"), (mujoco.mjtWarning.mjWARN_BADQVEL, "bad qvel"),
                         (mujoco.mjtWarning.mjWARN_BADQACC, "bad qacc"))
_WARNING_SLICE = slice(min(int(w) for w, _ in _INSTABILITY_WARNINGS), max(int(w) for w, _ in _INSTABILITY_WARNINGS) + 1)
#: Within one long step() call the divergence check runs every this many layer periods (and always at its end).
_CHECK_EVERY_LAYERS = 10
#: The drive-force limit's belt dynamics start when a belt's measured traction exceeds this fraction of F_max
#: (the margin covers the belt's own inertia force m_b a ≤ 150 kg × 2 m/s², 5 % of the limit; from then on each
#: step checks the motor's force exactly).
_LIMIT_ENGAGE_FRACTION = 0.9
_COS_MAX_TILT = math.cos(MAX_TILT_RAD)
#: A chassis faster than this has exploded [m/s].
_MAX_SPEED_MPS = 20.0
#: Settling on deformable soil (``MujocoPlant._settle_sinkage``): the sinkage counts as settled when no pad's
#: changed by more than this [m] over the last check interval [s]; longest extra settling [s].
_SETTLED_SINKAGE_M = 2e-5
_SETTLE_CHECK_S = 0.1
_MAX_SINK_SETTLE_S = 5.0

#: Compiled models kept per process (a sweep worker builds the same vehicle on the same terrain for every
#: controller and seed of a cell): least recently used first.
_COMPILED: OrderedDict[bytes, BuiltModel] = OrderedDict()
_COMPILED_KEPT = 8
_COMPILED_LOCK = threading.Lock()


def compiled_model(vehicle: VehicleParams, terrain: Terrain | None, *, timestep_s: float,
                   sink_room_m: float = 0.0) -> BuiltModel:
    """:func:`tracksim.physics.vehicle.build_physics` of these inputs, compiled once per process: each call gets
    its own copy of the compiled ``MjModel`` and ``MjData`` (a plant changes its model's friction, actuators and
    heightfield), bit for bit what a new compilation gives. Keyed by everything the compilation reads: the vehicle
    parameters, the time step, the sink room, and the terrain's extent and heights (not its materials, which the
    terrain layer applies at run time)."""
    digest = hashlib.sha256(pickle.dumps((vehicle, float(timestep_s), float(sink_room_m))))
    if terrain is not None:
        digest.update(pickle.dumps((terrain.half_size_x_m, terrain.half_size_y_m, terrain.heights_m.shape)))
        digest.update(terrain.heights_m.tobytes())
    key = digest.digest()
    with _COMPILED_LOCK:        # plants built on several threads (tracksim/physics/batch_plant.py)
        built = _COMPILED.get(key)
        if built is None:
            built = build_physics(vehicle, terrain, timestep_s=timestep_s, sink_room_m=sink_room_m)
            _COMPILED[key] = built
            while len(_COMPILED) > _COMPILED_KEPT:
                _COMPILED.popitem(last=False)
        _COMPILED.move_to_end(key)
    return BuiltModel(physics=built.physics.copy(share_model=False), mjcf_model=built.mjcf_model,
                      params=built.params, hfield_id=built.hfield_id)


def clear_compiled_models() -> None:
    """Forget the compiled models of :func:`compiled_model` (benchmarks measure a cold start)."""
    _COMPILED.clear()


class MujocoPlantConfig(Table):
    """The MuJoCo tracked vehicle on the scenario's [terrain] (``tracksim.physics.mujoco_plant``)."""

    kind: Literal["mujoco"] = "mujoco"
    """Plant kind: the 3D MuJoCo tracked vehicle (needs a [terrain] table)."""
    vehicle: Text = "themis"
    """Vehicle: "themis", or a parameter file (layout of models/themis/params.toml), relative to the scenario."""
    timestep_s: real("(0, 0.01] s") = 0.002
    """MuJoCo physics time step [s]."""
    layer_period_s: real("(0, 0.1] s") = 0.01
    """Period of the terrain layer (drive, material under each pad, Janosi shear, motion resistance) [s]; rounded
    to whole physics steps."""
    friction_override: real("(0, 3]") | None = None
    """Replaces the material friction coefficient μ everywhere [-] (cohesion term dropped); unset = the materials'."""
    motion_resistance_override: real("[0, 1]") | None = None
    """Replaces the material motion resistance coefficient f_r everywhere [-]; unset = the materials'."""
    drive_errors: DriveErrors | None = None
    """Drive imperfections ([plant.drive_errors]); unset = an ideal drive. Drawn per run from the run seed."""
    drive_time_constant_s: real("[0.01, 2] s") | None = None
    """Replaces the vehicle's drive lag τ (its [drive] time_constant_s, 0.15 s for the Themis) [s]; unset = the
    vehicle's. Plausible for an electric track drive under speed control 0.05–0.4 s (motor and speed loop; a
    hydraulic drive is slower) [estimate]."""
    deformable: Boolean = False
    """true: the soft materials (those with Bekker parameters: dry-sand, loose-sand, sandy-loam, snow) deform under
    the pads (Bekker–Wong sinkage, ruts, compaction and slip-sinkage, ``tracksim.physics.terramechanics``), with
    the vehicle's own track resistance instead of their f_r; firm materials stay rigid. false (default): rigid
    ground everywhere."""
    soil_cell_m: real("[0.01, 0.5] m") = 0.1
    """Vertex spacing of a deformable terrain [m] (the terrain is resampled to it; ``tracksim validate`` checks that
    sinkage and resistance have converged at 0.1 m). Used only with deformable = true."""
    ruts: Literal["fresh", "shared"] = "fresh"
    """With deformable = true: "fresh" (default): every run starts on undisturbed soil. "shared": the runs of one
    controller drive in run order over the ruts of its earlier runs (run i starts on the soil left by runs 0 … i−1
    of the same controller, as repeated field trials do); each controller has its own rutted terrain, so the
    controllers of run i still meet the same conditions, and those runs execute one after another in one worker,
    so the results do not depend on the number of workers. Ignored by ``tracksim sweep`` (each run fresh)."""

    @property
    def keep_ruts(self) -> bool:
        """Whether the deformed soil is kept over :meth:`MujocoPlant.reset` (``deformable`` and ``ruts = "shared"``)."""
        return self.deformable and self.ruts == "shared"


class MujocoPlantOptions(Table):
    """Settings of the MuJoCo plant that no scenario file sets: numerical and study knobs (``tracksim validate``,
    ``tracksim characterize``, benchmarks and tests). Their defaults are the calibrated ones every scenario runs
    with; a scenario that could change them would run a different, unvalidated model."""

    plane_material: Text = "concrete"
    """Material of the infinite flat plane the vehicle drives on when the plant is given no terrain (a name in the
    plant's material registry)."""
    settle_s: real("[0, 60] s") = 0.6
    """Settling time at zero belt speed in :meth:`MujocoPlant.reset` [s] (on deformable soil longer, until the
    sinkage stops growing)."""
    janosi: Boolean = True
    """Janosi–Hanamoto shear modulation of the pads' friction (false: plain Coulomb μ on every pad, for tests that
    compare against a closed form in μ)."""
    sink_room_m: real("(0, 5] m") = 0.5
    """Deepest possible sinkage below the terrain's lowest point [m] (room below a deformable heightfield)."""
    soil_period_s: real("(0, 1] s") = 0.01
    """Period of the deformable soil's update [s], rounded to whole layer periods (at least one). 20 ms halves the
    soil's cost (``bench/realtime.py --deformable``) and keeps static sinkage and compaction resistance on 0.1 m
    cells within 2 % (``tracksim validate`` soil-convergence), but not the slip-sinkage test (+23 % against Lyasko
    instead of +19 %) nor the compaction resistance on 0.05 m cells (+42 %: the update should resolve a
    footprint's crossing of a cell), so the default is 10 ms."""


def _material_coefficients(mats: tuple[Material, ...], config: MujocoPlantConfig, vehicle: VehicleParams
                           ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per material index: μ (incl. the cohesion term at the nominal pad load), f_r and Janosi K [m], after the
    configuration's overrides."""
    pad_area = vehicle.station_pitch_m * vehicle.track_width_m
    nominal_load = vehicle.total_mass_kg * GRAVITY_MPS2 / vehicle.n_pads
    if config.friction_override is not None:
        mu = np.full(len(mats), float(config.friction_override))
    else:
        mu = np.array([mt.friction + mt.cohesion_pa * pad_area / nominal_load for mt in mats])
    if config.motion_resistance_override is not None:
        fr = np.full(len(mats), float(config.motion_resistance_override))
    else:
        fr = np.array([mt.motion_resistance for mt in mats])
    return mu, fr, np.array([mt.janosi_k_m for mt in mats])


class MujocoPlant:
    """The 3D tracked vehicle (see module docstring).

    Args:
        terrain: Heightfield terrain with a material map; None = an infinite flat plane of
            ``options.plane_material``. With ``config.deformable`` and a soft material, the terrain is resampled
            to ``config.soil_cell_m`` (a flat 60 m × 60 m field of the plane material if ``terrain`` is None) and
            its heightfield gets ``options.sink_room_m`` of room below: sinkage, ruts and their compaction
            resistance come from the terrain state (:mod:`tracksim.physics.terramechanics`), plus the vehicle's
            ``track_resistance``; firm materials stay rigid with their f_r (minus the track's share).
        config: The scenario's ``[plant]`` table (``kind = "mujoco"``; default: its defaults); its ``vehicle`` key
            is resolved by the caller into ``vehicle``.
        vehicle: Vehicle parameter set.
        materials: Name -> Material registry used to resolve the terrain's material names (default
            :data:`tracksim.physics.materials.MATERIALS`); use it to tune materials per scenario.
        soil: Spatially varying soil: factors on μ and f_r at each point (None: uniform materials).
        rng: Generator of the drive's gain errors (required if ``config.drive_errors`` has a gain error).
        options: The settings no scenario sets (:class:`MujocoPlantOptions`).
    """

    def __init__(self, terrain: Terrain | None = None, config: MujocoPlantConfig | None = None, *,
                 vehicle: VehicleParams = THEMIS, materials: Mapping[str, Material] | None = None,
                 soil: SoilField | None = None, rng: np.random.Generator | None = None,
                 options: MujocoPlantOptions | None = None) -> None:
        config = MujocoPlantConfig() if config is None else config
        options = MujocoPlantOptions() if options is None else options
        self.config, self.options, self.params, self.soil = config, options, vehicle, soil
        self.timestep_s = float(config.timestep_s)
        # Rounded to whole physics steps (at least one).
        self._layer_steps = max(1, round(config.layer_period_s / self.timestep_s))
        self.layer_period_s = self._layer_steps * self.timestep_s
        self.settle_s = float(options.settle_s)
        self.keep_ruts = config.keep_ruts
        self._scene_shape = None if terrain is None else terrain.heights_m.shape
        registry = dict(MATERIALS if materials is None else materials)
        plane = _lookup(registry, options.plane_material)
        names = (plane.name,) if terrain is None else terrain.material_names
        soft = config.deformable and any(_lookup(registry, name).deformable for name in names)
        if soft:
            terrain = _soil_terrain(terrain, plane, config.soil_cell_m)
        self.terrain = terrain
        sink_room_m = options.sink_room_m if soft else 0.0
        self._built: BuiltModel = compiled_model(vehicle, terrain, timestep_s=self.timestep_s,
                                                 sink_room_m=sink_room_m)
        self._m, self._d = self._built.physics.model.ptr, self._built.physics.data.ptr
        self.ids = ids = VehicleIds.lookup(self._m, vehicle.stations_per_track)
        self._bind_views()
        self.materials: tuple[Material, ...] = tuple(_lookup(registry, name) for name in names)
        self._mat_mu, self._mat_fr, self._mat_k = _material_coefficients(self.materials, config, vehicle)
        self.deformation = self._deformable_terrain(sink_room_m) if soft else None
        self._drive = TrackDrive(vehicle.drive, config.drive_errors, rng)
        self._drawbar_n = 0.0
        if terrain is not None:
            self._inside_x_m = terrain.half_size_x_m - self._edge_margin_m
            self._inside_y_m = terrain.half_size_y_m - self._edge_margin_m
        self._layer = TerrainLayer(self._m, self._d, ids, vehicle, self._layer_config(), terrain=terrain, soil=soil,
                                   deformation=self.deformation)
        self._time0 = 0.0
        self._steps = 0              # physics steps since reset
        self._requested_s = 0.0      # simulated time requested since reset (sum of step durations) [s]
        self._phase = 0              # physics steps into the current layer period
        self._belts_limited = False  # whether the drive-force limit acts (the belts' own dynamics)
        self._engage_n = _LIMIT_ENGAGE_FRACTION * vehicle.drive.max_force_n   # [N]
        self._fresh_soil_pending = True
        self.reset(np.zeros(3))
        # The vehicle settled at the origin here; with kept ruts the first reset still starts on fresh soil.
        self._fresh_soil_pending = True

    def _bind_views(self) -> None:
        """Views into mjData read every control step (its arrays do not move for the life of the data): cheaper
        than MjData's attribute look-ups each time."""
        d, ids, vehicle = self._d, self.ids, self.params
        self._qpos, self._qvel = d.qpos, d.qvel
        self._root_pose = d.qpos[ids.root_qpos:ids.root_qpos + 7]
        self._root_twist = d.qvel[ids.root_dof:ids.root_dof + 6]
        self._chassis_xmat = d.xmat[ids.chassis_body]
        self._warning_counts = d.warning.number[_WARNING_SLICE]
        # geom id -> pad index (-1: not a pad), for vectorised contact bookkeeping.
        self._pad_of_geom = np.full(self._m.ngeom, -1, dtype=np.int64)
        self._pad_of_geom[ids.pad_geoms] = np.arange(len(ids.pad_geoms))
        n = vehicle.stations_per_track
        self._pad_body_xy = np.column_stack([np.tile(vehicle.station_x_m, 2),
                                             np.repeat([0.5 * vehicle.gauge_m, -0.5 * vehicle.gauge_m], n)])

    def _deformable_terrain(self, sink_room_m: float) -> DeformableTerrain:
        """The Bekker soil on this plant's (resampled) terrain, writing the compiled heightfield."""
        from tracksim.physics.terrain import hfield_arrays
        from tracksim.physics.terramechanics import DeformableTerrain

        terrain, m = self.terrain, self._m
        assert terrain is not None and self._built.hfield_id is not None   # a deformable plant makes its terrain
        m_hf = self._built.hfield_id
        adr = m.hfield_adr[m_hf]
        count = m.hfield_nrow[m_hf] * m.hfield_ncol[m_hf]
        _, size4, low = hfield_arrays(terrain, z_range_m=(float(terrain.heights_m.min()) - sink_room_m,
                                                          float(terrain.heights_m.max())))
        return DeformableTerrain(terrain, tuple(mt.bekker for mt in self.materials), m.hfield_data[adr:adr + count],
                                 low_m=low, elevation_m=size4[2], width_m=self.params.track_width_m)

    def _layer_config(self) -> TerrainLayerConfig:
        """What the terrain layer applies. On deformable soil the track's own resistance is a vehicle parameter;
        rigid materials keep the rest of their f_r and soft ones get their resistance from the soil's state."""
        track_resistance, layer_fr = 0.0, self._mat_fr
        if self.deformation is not None:
            track_resistance = self.params.track_resistance
            layer_fr = np.array([0.0 if mt.deformable else max(f - track_resistance, 0.0)
                                 for mt, f in zip(self.materials, self._mat_fr, strict=True)])
        return TerrainLayerConfig(material_friction=self._mat_mu, material_resistance=layer_fr,
                                  material_janosi_k_m=self._mat_k, janosi=self.options.janosi,
                                  track_resistance=track_resistance,
                                  soil_every=max(1, round(self.options.soil_period_s / self.layer_period_s)),
                                  belt_force_limit_n=self.params.drive.max_force_n)

    # ------------------------------------------------------------------ accessors
    @property
    def gauge_m(self) -> float:
        """Track gauge, centre to centre [m]."""
        return self.params.gauge_m

    @property
    def physics(self) -> mjcf.Physics:
        """The dm_control ``mjcf.Physics`` (for rendering and named access)."""
        return self._built.physics

    @property
    def model(self) -> mujoco.MjModel:
        """Raw ``mujoco.MjModel``."""
        return self._m

    @property
    def data(self) -> mujoco.MjData:
        """Raw ``mujoco.MjData``."""
        return self._d

    @property
    def chassis_body_id(self) -> int:
        """MuJoCo body id of the chassis (its ``xipos`` is the vehicle CoM, ``xmat`` its orientation)."""
        return self.ids.chassis_body

    @property
    def material_coefficients(self) -> dict[str, npt.NDArray[np.float64]]:
        """Coefficients in use per terrain material index, after overrides: ``friction`` (μ incl. the cohesion
        term), ``motion_resistance`` (f_r) and ``janosi_k_m`` (K [m])."""
        return {"friction": self._mat_mu.copy(), "motion_resistance": self._mat_fr.copy(),
                "janosi_k_m": self._mat_k.copy()}

    @property
    def pad_geom_ids(self) -> npt.NDArray[np.int64]:
        """Pad geom ids, left track rear to front, then right."""
        return self.ids.pad_geoms.copy()

    @property
    def pad_friction(self) -> npt.NDArray[np.float64]:
        """Current per-pad Coulomb μ after material lookup and Janosi modulation [-]."""
        return self._layer.soil.friction.copy()

    @property
    def pad_motion_resistance(self) -> npt.NDArray[np.float64]:
        """Current per-pad motion resistance coefficient (track internal + soil f_r) [-]."""
        return self._layer.track_resistance + self._layer.soil.resistance_coefficient

    @property
    def terrain_layer(self) -> TerrainLayer:
        """The terrain layer; ``terrain_layer.soil`` holds the per-pad soil quantities of its last update."""
        return self._layer

    @property
    def drawbar_force_n(self) -> float:
        """Rearward pull on the chassis along its x axis, applied at the CoM [N] (experiments; 0 by default)."""
        return self._drawbar_n

    @drawbar_force_n.setter
    def drawbar_force_n(self, value: float) -> None:
        if not math.isfinite(value):
            raise ValueError(f"drawbar_force_n must be finite, got {value!r}")
        self._drawbar_n = float(value)

    # ------------------------------------------------------------------ Plant protocol
    def reset(self, pose: npt.NDArray[np.float64] | tuple[float, float, float]) -> PlantState:
        """Place the vehicle resting on the terrain at (x [m], y [m], yaw [rad]); time 0.

        The chassis is put on the local ground plane (fitted to the terrain heights under the stations) at its
        static ride height, then settled for ``settle_s`` of simulated time at zero belt speed (on deformable soil
        longer, until the sinkage has stopped growing); the clock is then reset so that t = 0 starts at rest.
        """
        x, y, yaw = (float(v) for v in pose)
        m, d = self._m, self._d
        mujoco.mj_resetData(m, d)
        self._drive.reset()
        self._belts_limited = False
        #: Physics steps since the last reset in which the belts followed the drive-force limit's dynamics.
        self.drive_limited_steps = 0
        self._layer.reset()
        if self.deformation is not None and (not self.keep_ruts or self._fresh_soil_pending):
            self.deformation.reset()
        self._fresh_soil_pending = False
        self._drawbar_n_saved, self._drawbar_n = self._drawbar_n, 0.0
        if self.terrain is not None and not bool(np.all(self.terrain.contains(np.array([x]), np.array([y]),
                                                                              margin_m=self._edge_margin_m))):
            raise ValueError(f"reset pose ({x:.2f}, {y:.2f}) is not on the terrain (margin {self._edge_margin_m} m)")
        quat, z = self._ground_pose(x, y, yaw)
        self._root_pose[:3] = (x, y, z)
        self._root_pose[3:] = quat
        mujoco.mj_forward(m, d)
        n_settle = self._settle()
        self._time0, self._steps = 0.0, n_settle * self._layer_steps
        self._check_divergence()
        self._drawbar_n = self._drawbar_n_saved
        self._time0 = d.time
        self._steps, self._requested_s, self._phase = 0, 0.0, 0
        return self.state()

    def _settle(self) -> int:
        """Settle the vehicle at zero belt speed for ``settle_s``; returns the layer periods taken.

        On deformable soil the first half settles rigidly (the layer's rigid settle phase): the drop onto the
        ground overloads the pads for a moment, and plastic soil would keep that overload's sinkage; the second
        half sinks at the static load, slowly (the soil's quasi-static phase): soil dropping away faster lets the
        vehicle fall and overload the pads when it lands, which plastic soil would keep (8–10 % too deep on sand).
        Then :meth:`_settle_sinkage` waits for the sinkage to stop growing.
        """
        m, d, layer = self._m, self._d, self._layer
        layer.begin_settle()
        layer.update(0.0, 0.0, 0.0)
        n_settle = round(self.settle_s / self.layer_period_s)
        for i in range(n_settle):
            if i == n_settle // 2:
                layer.begin_sinking()
            mujoco.mj_step(m, d, nstep=self._layer_steps)
            layer.update(0.0, 0.0, self.layer_period_s)
        n_settle += self._settle_sinkage() if n_settle else 0
        layer.end_settle()
        return n_settle

    def _settle_sinkage(self) -> int:
        """On deformable soil, keep settling at zero belt speed until the pads' sinkage stops growing (a deep
        sinkage takes longer than ``settle_s`` at the soil's largest sinkage rate); returns the layer periods taken.

        Settled: no pad's sinkage changed by more than :data:`_SETTLED_SINKAGE_M` over the last
        :data:`_SETTLE_CHECK_S`; at most :data:`_MAX_SINK_SETTLE_S`.
        """
        if self.deformation is None:
            return 0
        m, d = self._m, self._d
        every = max(1, round(_SETTLE_CHECK_S / self.layer_period_s))
        periods = 0
        previous = self._layer.soil.sinkage_m.copy()
        while periods * self.layer_period_s < _MAX_SINK_SETTLE_S:
            for _ in range(every):
                mujoco.mj_step(m, d, nstep=self._layer_steps)
                self._layer.update(0.0, 0.0, self.layer_period_s)
            periods += every
            sinkage = self._layer.soil.sinkage_m
            if float(np.max(np.abs(sinkage - previous))) < _SETTLED_SINKAGE_M:
                break
            previous = sinkage.copy()
        return periods

    def step(self, v_left_mps: float, v_right_mps: float, duration_s: float) -> PlantState:
        """Hold the belt-speed command for ``duration_s`` [s]; return the new state.

        Time is exact: the plant advances to t₀ + Σ durations rounded to whole physics steps (module docstring).

        Raises:
            PlantDiverged: NaN/inf state, MuJoCo instability warning, roll or pitch beyond 60°, or off the terrain.
        """
        if not (math.isfinite(v_left_mps) and math.isfinite(v_right_mps)):
            raise ValueError(f"track speed commands must be finite, got ({v_left_mps!r}, {v_right_mps!r})")
        if not duration_s >= 0.0:
            raise ValueError(f"duration_s must be >= 0, got {duration_s!r}")
        m, d, layer, drive = self._m, self._d, self._layer, self._drive
        self._requested_s += duration_s
        remaining = round(self._requested_s / self.timestep_s) - self._steps
        per_layer, dt = self._layer_steps, self.timestep_s
        layers = 0
        while remaining > 0:
            if self._belts_limited:
                # The drive-force limit acts: the belts follow their own dynamics, one physics step at a time,
                # from the traction and its slope at the present state (TrackDrive; exactly the speed law as soon
                # as the motor can deliver it again).
                traction, slope = layer.belt_traction_slope()
                v_left, v_right = drive.update(v_left_mps, v_right_mps, dt, traction, slope)
                self._belts_limited = drive.force_limited
                layer.set_belt_speeds(v_left, v_right)
                mujoco.mj_step(m, d)
                n = 1
                self.drive_limited_steps += 1
            else:
                n = min(remaining, per_layer - self._phase)
                mujoco.mj_step(m, d, nstep=n)
                v_left, v_right = drive.update(v_left_mps, v_right_mps, n * dt)
            remaining -= n
            self._steps += n
            self._phase += n
            if self._phase == per_layer:
                layer.update(v_left, v_right, self.layer_period_s, self._drawbar_n)
                # Checked once per period, and only where it could act: below the limit it changes nothing.
                # (the layer's bound is never exceeded by an unlimited drive: max_force_n = inf)
                if layer.traction_may_exceed_limit and not self._belts_limited:
                    left_n, right_n = layer.belt_traction_n()
                    self._belts_limited = max(abs(left_n), abs(right_n)) > self._engage_n
                self._phase = 0
                layers += 1
                if layers % _CHECK_EVERY_LAYERS == 0 and remaining > 0:
                    self._check_divergence()
        self._check_divergence()
        return self.state()

    def state(self) -> PlantState:
        """Current true state (see module docstring for the frames)."""
        x, y, z, qw, qx, qy, qz = self._root_pose.tolist()
        r00, _, _, r10, _, _, r20, r21, r22 = self._chassis_xmat.tolist()
        vx_w, vy_w, _, wx, wy, wz = self._root_twist.tolist()
        yaw = math.atan2(r10, r00)
        c, s = math.cos(yaw), math.sin(yaw)
        return PlantState(
            time_s=float(self._d.time - self._time0),
            pose=np.array([x, y, yaw]),
            twist=np.array([c * vx_w + s * vy_w, -s * vx_w + c * vy_w, r20 * wx + r21 * wy + r22 * wz]),
            belt_speeds_mps=self._drive.speeds_mps,
            z_m=z,
            quat_wxyz=(qw, qx, qy, qz),
        )

    # ------------------------------------------------------------------ diagnostics
    def station_loads_n(self) -> npt.NDArray[np.float64]:
        """Normal contact load per pad [N] (left rear to front, then right), from the last constraint solve."""
        return self._d.sensordata[self.ids.pad_load_sensors].copy()

    def contact_points(self) -> npt.NDArray[np.float64]:
        """Load-weighted contact position per pad in world coordinates (n_pads, 3) [m]; NaN where unloaded."""
        return self._pad_contact_sums()[0]

    def pad_contact_forces(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Normal contact force of the ground on each loaded pad at its load-weighted contact point, world frame:
        (points (k, 3) [m], forces (k, 3) [N]) for the k pads in contact (the recording's arrows)."""
        points, forces = self._pad_contact_sums()
        loaded = np.isfinite(points[:, 0])
        return points[loaded], forces[loaded]

    def _pad_contact_sums(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Per pad: load-weighted contact position (NaN where unloaded) and summed normal force vector on the pad,
        world frame ((n_pads, 3) [m], (n_pads, 3) [N])."""
        d = self._d
        n_pads = len(self.ids.pad_geoms)
        points, forces = np.full((n_pads, 3), np.nan), np.zeros((n_pads, 3))
        if d.ncon == 0:
            return points, forces
        pad, normal = self._pad_contacts()
        keep = pad >= 0
        pad, normal = pad[keep], normal[keep]
        pos = d.contact.pos[: d.ncon][keep]
        # The contact normal (first frame row) points from geom1 to geom2: the force on geom2 is +normal.
        on_second = self._pad_of_geom[d.contact.geom[: d.ncon, 1][keep]] >= 0
        direction = d.contact.frame[: d.ncon, :3][keep] * np.where(on_second, 1.0, -1.0)[:, None]
        loads = np.bincount(pad, weights=normal, minlength=n_pads)
        for k in range(3):
            weighted = np.bincount(pad, weights=normal * pos[:, k], minlength=n_pads)
            forces[:, k] = np.bincount(pad, weights=normal * direction[:, k], minlength=n_pads)
            with np.errstate(invalid="ignore", divide="ignore"):
                points[:, k] = np.where(loads > 1e-6, weighted / np.maximum(loads, 1e-12), np.nan)
        return points, forces

    def terrain_heights_m(self) -> npt.NDArray[np.float64] | None:
        """Deformed terrain heights on the grid of the terrain this plant was given [m], for the recording.

        None if nothing deformed since the last call, or if there is no such grid (rigid ground, or a flat field
        the plant made itself). Ruts narrower than that grid's cells stay visible (deepest sinkage around each
        vertex, :meth:`DeformableTerrain.heights_on`).
        """
        if self.deformation is None or self._scene_shape is None or self.deformation.take_changed() is None:
            return None
        return self.deformation.heights_on(self._scene_shape)

    def carry_ruts(self, previous: MujocoPlant) -> None:
        """Start from the deformed soil that ``previous`` (a plant on the same terrain) left: its ruts are kept over
        the next :meth:`reset` (the runs of a scenario with shared ruts)."""
        if self.deformation is None or previous.deformation is None:
            raise ValueError("carry_ruts: both plants need deformable soil")
        self.deformation.take_state(previous.deformation)
        self._fresh_soil_pending = False

    def pad_belt_speeds_mps(self) -> npt.NDArray[np.float64]:
        """Belt speed at each pad [m/s] (the drive's actual speed of its track)."""
        return np.asarray(self._drive.speeds_mps)[self._layer.side]

    # ------------------------------------------------------------------ internals
    @property
    def _edge_margin_m(self) -> float:
        return 0.5 * math.hypot(2.0 * self.params.roller_x_m, self.params.gauge_m + self.params.track_width_m)

    def _ground_pose(self, x: float, y: float, yaw: float) -> tuple[npt.NDArray[np.float64], float]:
        """Chassis quaternion and CoM height resting on the plane fitted to the terrain under the stations."""
        if self.terrain is None:
            normal = np.array([0.0, 0.0, 1.0])
            z_ground = 0.0
        else:
            c, s = math.cos(yaw), math.sin(yaw)
            bx, by = self._pad_body_xy[:, 0], self._pad_body_xy[:, 1]
            px, py = x + c * bx - s * by, y + s * bx + c * by
            h = np.asarray(self.terrain.height_at(px, py), dtype=float)
            design = np.column_stack([px - x, py - y, np.ones_like(px)])
            (gx, gy, z_ground), *_ = np.linalg.lstsq(design, h, rcond=None)
            normal = np.array([-gx, -gy, 1.0]) / math.sqrt(gx * gx + gy * gy + 1.0)
        heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        x_axis = heading - normal * (heading @ normal)
        x_axis /= np.linalg.norm(x_axis)
        y_axis = np.cross(normal, x_axis)
        rot = np.column_stack([x_axis, y_axis, normal])
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rot.ravel())
        z = z_ground + self.params.com_height_m / normal[2] + 0.005
        return quat, float(z)

    def _pad_contacts(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """Pad index (−1: other) and normal force [N] of each active contact."""
        d = self._d
        ncon = d.ncon
        geoms = d.contact.geom[:ncon]
        pad = np.maximum(self._pad_of_geom[geoms[:, 0]], self._pad_of_geom[geoms[:, 1]])
        adr = d.contact.efc_address[:ncon]
        active = adr >= 0
        # Elliptic cones: the first efc row of a contact is its normal force (as mj_contactForce reads it).
        normal = np.where(active, d.efc_force[np.where(active, adr, 0)], 0.0)
        return np.where(active, pad, -1), normal

    def _check_divergence(self) -> None:
        d = self._d
        if not (math.isfinite(self._qpos.sum()) and math.isfinite(self._qvel.sum())):
            raise PlantDiverged(f"non-finite state at t = {d.time - self._time0:.3f} s")
        # MuJoCo resets mjData itself when it meets NaN/huge qpos, qvel or qacc; its warning counters record it.
        if any(self._warning_counts.tolist()):
            what = ", ".join(name for w, name in _INSTABILITY_WARNINGS if d.warning[w].number > 0)
            raise PlantDiverged(f"non-finite or exploding state ({what}; MuJoCo reset the simulation) "
                                f"at t = {self._steps * self.timestep_s:.3f} s")
        z_axis_up = float(self._chassis_xmat[8])
        if z_axis_up < _COS_MAX_TILT:
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, z_axis_up))))
            raise PlantDiverged(f"rolled over: tilt {tilt:.0f}° > {math.degrees(MAX_TILT_RAD):.0f}° at "
                                f"t = {d.time - self._time0:.3f} s")
        x, y, _, vx, vy, vz = self._root_xyz_v()
        if vx * vx + vy * vy + vz * vz > _MAX_SPEED_MPS ** 2:
            speed = math.sqrt(vx * vx + vy * vy + vz * vz)
            raise PlantDiverged(f"exploded: chassis speed {speed:.1f} m/s at t = {d.time - self._time0:.3f} s")
        if self.terrain is not None and (abs(x) > self._inside_x_m or abs(y) > self._inside_y_m):
            raise PlantDiverged(f"off the terrain edge at ({x:.1f}, {y:.1f}) m, t = {d.time - self._time0:.3f} s")

    def _root_xyz_v(self) -> list[float]:
        """(x, y, z) [m] and world velocity (v_x, v_y, v_z) [m/s] of the chassis origin."""
        return self._root_pose[:3].tolist() + self._root_twist[:3].tolist()


def _soil_terrain(terrain: Terrain | None, plane: Material, soil_cell_m: float) -> Terrain:
    """The terrain of a deformable plant: ``terrain`` resampled to ``soil_cell_m`` [m], or a flat 60 m × 60 m
    field of ``plane``."""
    from tracksim.physics import terrain as terrain_mod
    from tracksim.physics.terramechanics import refined

    if terrain is None:
        terrain = terrain_mod.flat(half_size_m=30.0, resolution=round(60.0 / soil_cell_m) + 1, material=plane.name)
    return refined(terrain, soil_cell_m)


def _lookup(registry: Mapping[str, Material], name: str) -> Material:
    if name in registry:
        return registry[name]
    raise ValueError(f"unknown material {name!r}; valid names: {', '.join(registry)}")
