"""The terrain layer of the MuJoCo plant: belt speeds, per-pad soil quantities, friction and motion resistance.

MuJoCo steps the vehicle in C; between those steps this layer runs in numpy once per layer period and holds its
outputs over the period (``tracksim/physics/mujoco_plant.py`` calls it):

1. **Belts** (:meth:`TerrainLayer.set_belt_speeds`): pad ``surfacevel`` x = −V (the belt bottom runs backwards),
   roller angular surfacevel z = −V/r (their local z is −y_body), written through one precomputed flat index.
2. **Per-pad soil quantities** (:meth:`TerrainLayer._pad_soil`, the one place that computes them, all vectorised
   across pads into :class:`PadContactState`): the material under each pad (times the local factors of a spatially
   varying soil, ``tracksim/physics/soil_variation.py``, if one is given), its normal load N_i (one touch sensor per
   station), the contact point's velocity in the chassis frame from the chassis twist, the belt–ground slip
   velocity u_i, the Janosi–Hanamoto shear state j_i and the motion resistance, kept in named parts:
   the track's internal/rolling resistance (coefficient :attr:`TerrainLayer.track_resistance`) and the soil
   resistance (coefficient f_r of the material under the pad).
3. **Friction** (Janosi–Hanamoto shear as a per-pad friction state; Wong, *Theory of Ground Vehicles*, §2.5):
   dj/dt = |u_i| − j_i |V|/s_i (s_i: distance behind the patch's leading edge; its steady state is Wong's
   j = |u| s/V), integrated exactly over the period, then μ_i = μ_eff [f₀ + (1 − f₀)(1 − exp(−j_i/K))] to
   ``geom_friction``.
4. **Resistance** (motion resistance f_r N, Wong ch. 2; made static): at each pad's contact point a MuJoCo
   actuator applies F_i = clip(−k v_i, −F_max,i, F_max,i) along the chassis x axis (v_i: the contact point's
   longitudinal ground speed; ``tracksim/physics/vehicle.py``); the layer writes F_max,i = (f_track + f_r,i) N_i to
   ``actuator_forcerange``. implicitfast integrates the stiff k implicitly, so the resistance is a Coulomb-like
   force that holds a vehicle still up to F_max (it does not fade at low speed) and is stable at any k. The
   drawbar pull of experiments goes to the chassis ``xfrc_applied``.
5. **Belt traction** (for the drive-force limit of ``tracksim/physics/drive.py``): each update bounds what each
   belt can deliver by its friction capacity Σ μ_k N_k over its pads and rollers (touch sensors), and only where
   that exceeds the limit does :meth:`TerrainLayer.belt_traction_n` measure the traction itself from the
   contacts' friction forces (:meth:`TerrainLayer.belt_traction_slope` adds ∂F/∂V by two ``mj_forward`` calls).

**Implementation.** One period is one call of the compiled kernel ``_terrain_layer_kernel.c`` (the same arithmetic
on buffers bound once: views of mjModel/mjData and of the per-pad record :attr:`TerrainLayer.soil`, whose arrays it
overwrites in place each period: copy what you keep), or of the numpy code below, the reference it is tested
against (``tests/test_terrain_layer_kernel.py``); they agree to rounding (:meth:`TerrainLayer.use_kernel`,
``TRACKSIM_LAYER_KERNEL``). The deformable soil's press runs between the kernel's two halves.

The pad kinematics use the free joint's velocity directly: with v_b = Rᵀ v_world and ω_b the body-frame angular
velocity, the contact point r_i = (x_i, y_i, −h) (h: CoM height) moves at v_b + ω_b × r_i; one constant matrix
maps (v_b, ω_b, V_L, V_R) to every pad's ground and slip velocity. The station deflection q_i (a few cm, zero at
static load) is left out of the lever arm: it changes v_x by ω_y q_i, a few mm/s. Index arrays, kinematic
constants and output buffers are built once in the constructor.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import numpy.typing as npt

from tracksim.physics.vehicle import VehicleParams
from tracksim.physics.vehicle_ids import VehicleIds

try:
    from tracksim.physics import _terrain_layer_kernel
except ImportError:  # built without a C compiler: the numpy reference runs
    _terrain_layer_kernel = None  # type: ignore[assignment]

if TYPE_CHECKING:
    from tracksim.physics.soil_variation import SoilField
    from tracksim.physics.terrain import Terrain
    from tracksim.physics.terramechanics import DeformableTerrain

#: Friction fraction available at zero shear displacement, f₀ (keeps the contact well posed at j = 0).
JANOSI_FLOOR_FRACTION = 0.1
#: Cap of the shear state in units of K: exp(−50) is zero in double precision, so this changes no friction.
_MAX_SHEAR_OVER_K = 50.0

FloatArray = npt.NDArray[np.float64]

#: Implementations of the layer's period: the compiled kernel (``_terrain_layer_kernel.c``) and the numpy reference.
KERNELS = ("compiled", "numpy")
#: The one a new layer uses: ``TRACKSIM_LAYER_KERNEL`` if set, else the numpy reference. The two agree to rounding
#: in every period and the compiled one moves closed-loop results no more than a ten-fold tighter solver tolerance
#: does (``bench/layer_kernel_divergence.py``), but a few tests sit on chaotic outcomes that rounding moves across
#: their limits: ``tracksim validate``'s slip-sinkage row (above its 20 % in 2 of 10 rounding-level perturbations
#: with the compiled layer, none with numpy: ``bench/soil_sensitivity.py``) and the step test's speed at one instant
#: of a vehicle surging at a face. Until those are robust, the compiled kernel is chosen explicitly
#: (``TRACKSIM_LAYER_KERNEL=compiled``, :meth:`TerrainLayer.use_kernel`; the benches use it).
DEFAULT_KERNEL = os.environ.get("TRACKSIM_LAYER_KERNEL") or "numpy"


@dataclass
class PadContactState:
    """Per-pad contact state of the last layer update: soil quantities, slip, shear, friction and resistance
    (arrays over pads: left rear to front, then right).

    Attributes:
        material_index: Index of the material under each pad's contact point.
        resistance_coefficient: Soil motion resistance coefficient f_r under each pad (after soil factors) [-].
        load_n: Normal load N_i [N].
        ground_speed_mps: Longitudinal ground speed of the contact point along the chassis x axis [m/s].
        slip_mps: Belt–ground slip velocity u_i in the chassis plane, as (u_x, u_y) arrays [m/s].
        slip_speed_mps: |u_i| [m/s].
        shear_m: Janosi–Hanamoto shear displacement j_i [m].
        friction: Coulomb μ written to the pad [-].
        resistance_internal_n: Track internal/rolling resistance: the largest force it can exert [N] (≥ 0).
        resistance_soil_n: Soil motion resistance: the largest force it can exert [N] (≥ 0); on deformable soil
            it includes ``compaction_n``.
        sinkage_m: Mean depth of the deformable soil under each pad's footprint [m] (0 on rigid ground).
        compaction_n: Compaction resistance of each pad's footprint from the deformable soil's state [N] (≥ 0;
            0 on rigid ground).
    """

    material_index: npt.NDArray[np.intp]
    resistance_coefficient: FloatArray
    load_n: FloatArray
    ground_speed_mps: FloatArray
    slip_mps: tuple[FloatArray, FloatArray]
    slip_speed_mps: FloatArray
    shear_m: FloatArray
    friction: FloatArray
    resistance_internal_n: FloatArray
    resistance_soil_n: FloatArray
    sinkage_m: FloatArray
    compaction_n: FloatArray

    @classmethod
    def zeros(cls, n: int) -> PadContactState:
        return cls(material_index=np.zeros(n, dtype=np.intp), resistance_coefficient=np.zeros(n), load_n=np.zeros(n),
                   ground_speed_mps=np.zeros(n),
                   slip_mps=(np.zeros(n), np.zeros(n)), slip_speed_mps=np.zeros(n), shear_m=np.zeros(n),
                   friction=np.zeros(n), resistance_internal_n=np.zeros(n), resistance_soil_n=np.zeros(n),
                   sinkage_m=np.zeros(n), compaction_n=np.zeros(n))

    @property
    def resistance_n(self) -> FloatArray:
        """Largest total motion resistance per pad [N]: the limit of the force opposing its ground speed."""
        return self.resistance_internal_n + self.resistance_soil_n


@dataclass(frozen=True)
class TerrainLayerConfig:
    """What the terrain layer applies, resolved by the plant from its configuration and materials (arrays, so a
    plain dataclass rather than a validated table: nothing here comes from a file).

    Attributes:
        material_friction, material_resistance, material_janosi_k_m: Per material index: μ_eff (incl. cohesion),
            soil resistance coefficient f_r and Janosi K [m].
        janosi: Apply the Janosi–Hanamoto shear modulation (False: μ_eff on every pad).
        track_resistance: The track's internal/rolling resistance coefficient [-] (resistance / load; 0: the
            calibrated material f_r carries all of the motion resistance).
        soil_every: Press the deformable soil every this many layer periods (over their summed duration) and hold
            its sinkage and compaction resistance in between (the soil update costs a fixed ≈ 0.5 ms of numpy
            calls; :attr:`MujocoPlantOptions.soil_period_s <tracksim.physics.mujoco_plant.MujocoPlantOptions>`).
        belt_force_limit_n: The drive's force limit per belt [N] (inf: none; :meth:`TerrainLayer.update` bounds
            each belt's traction by its friction capacity only if finite).
    """

    material_friction: FloatArray
    material_resistance: FloatArray
    material_janosi_k_m: FloatArray
    janosi: bool = True
    track_resistance: float = 0.0
    soil_every: int = 1
    belt_force_limit_n: float = math.inf


class TerrainLayer:
    """Per-period numpy layer between MuJoCo steps (see module docstring).

    Its hooks, in the order the plant calls them: :meth:`reset` (new run); the settle phase :meth:`begin_settle`
    (rigid: the deformable soil is not pressed), :meth:`begin_sinking` (pressed quasi-statically) and
    :meth:`end_settle`; then per layer period :meth:`update` after the physics steps of the period, and
    :meth:`set_belt_speeds` before each physics step while the drive-force limit acts.

    Args:
        model, data: The compiled plant model and its data.
        ids: The vehicle's ids in ``model``. Rollers and hull get the Coulomb μ_eff of the material under them
            (no Janosi modulation: they touch only steps and obstacles).
        params: Vehicle parameters.
        config: Coefficients and switches (:class:`TerrainLayerConfig`).
        terrain: Terrain with a material map (None: one material everywhere).
        soil: Spatially varying soil: factors on μ and f_r at each point (None: uniform materials).
        deformation: Deformable soil under the pads (``tracksim/physics/terramechanics.py``): each period every
            pad's footprint (station pitch × track width, centred at its contact point, along the chassis x axis)
            presses it at the pad's ground pressure N_i/(pitch × width) and longitudinal slip
            i = (V − v_x)/V ∈ [0, 1], relaxed over one contact length of belt travel (di_eff/dt = (i − i_eff)|V|/L:
            Lyasko's slip-sinkage is the steady state of a track that has slipped along its length, not of a belt
            just starting to move); its compaction resistance is added to the soil resistance limit, like f_r N.
            The materials it covers should then have f_r = 0 here.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, ids: VehicleIds, params: VehicleParams,
                 config: TerrainLayerConfig, *, terrain: Terrain | None = None, soil: SoilField | None = None,
                 deformation: DeformableTerrain | None = None) -> None:
        self._m, self._d = model, data
        n = len(ids.pad_geoms)
        self.n_pads = n
        self._pad_ids = ids.pad_geoms
        self._chassis_id = ids.chassis_body
        self._resist = ids.resistance_actuators
        self.load_sensor_adr = ids.pad_load_sensors
        self._terrain = terrain
        self._mu = np.asarray(config.material_friction, dtype=float)
        self._fr = np.asarray(config.material_resistance, dtype=float)
        self._k = np.asarray(config.material_janosi_k_m, dtype=float)
        self.janosi = bool(config.janosi)
        self.track_resistance = float(config.track_resistance)
        self._soil_field = soil
        one_material = terrain is None or (len(self._mu) == 1 and not np.any(terrain.material_index))
        # One material and no soil field: the same coefficients under every pad (no look-up of the material map).
        self._one_soil = soil is None and one_material
        self._uniform = self._one_soil and deformation is None
        self._deform = deformation
        # Whether the deformable soil is pressed (not during the rigid settle phase: begin_settle).
        self._deforming = True
        self._pitch_m = params.station_pitch_m
        self._inv_footprint_m2 = 1.0 / (params.station_pitch_m * params.track_width_m)
        self._heading, self._pad_xy = np.zeros((n, 2)), np.zeros((n, 2))     # the soil's footprints
        self._slip_eff = np.zeros(n)
        #: The deformable soil is pressed every this many layer periods, over their summed duration.
        self.soil_every = max(1, int(config.soil_every))
        self._soil_phase, self._soil_dt_s = 0, 0.0
        self._inv_contact_length = 1.0 / params.contact_length_m
        # The end stations' footprints reach under the idler and sprocket (DeformableTerrain.press, extend_m).
        reach = params.roller_x_m + params.roller_radius_m - 0.5 * params.contact_length_m
        self._extend = np.zeros((n, 2))
        for first in (0, n // 2):
            self._extend[first + int(np.argmin(params.station_x_m)), 0] = reach
            self._extend[first + int(np.argmax(params.station_x_m)), 1] = reach
        self._bind_views(ids.root_dof)
        self._index_belts(ids, params, config.belt_force_limit_n)
        self._pad_kinematics(params)
        self._no_resistance = np.zeros(n)
        # One material everywhere: its f_r at every pad, built once (np.broadcast_to costs more than the maths).
        self._uniform_resistance = np.full(n, self._fr[0])
        self._uniform_resistance.setflags(write=False)
        self._drawbar_on = False
        self.soil = PadContactState.zeros(n)
        # The deformable soil's compaction resistance, held between its updates (read by the compiled kernel).
        self._compaction = np.zeros(n)
        #: Which implementation runs the period (:meth:`use_kernel`).
        self.kernel = DEFAULT_KERNEL
        self._compiled: object | None = None
        self.use_kernel(self.kernel)

    def _bind_views(self, root_dof: int) -> None:
        """Views into mjModel/mjData (their memory does not move for the life of the model and data)."""
        model, data = self._m, self._d
        self._qvel_lin = data.qvel[root_dof:root_dof + 3]
        self._qvel_ang = data.qvel[root_dof + 3:root_dof + 6]
        self._forcerange = model.actuator_forcerange
        self._sensordata = data.sensordata
        self._rot = data.xmat[self._chassis_id].reshape(3, 3)
        self._com = data.xipos[self._chassis_id]
        self._xfrc = data.xfrc_applied[self._chassis_id]
        self._resist_force = data.actuator_force
        self._friction_flat = model.geom_friction.reshape(-1)
        self._surfacevel_flat = model.geom_surfacevel.reshape(-1)
        self._pad_friction_flat = self._pad_ids * 3

    def _index_belts(self, ids: VehicleIds, params: VehicleParams, belt_force_limit_n: float) -> None:
        """Flat indices of the belts' surfacevel writes and of the belt-traction bookkeeping."""
        n = self.n_pads
        # Belts: one flat write per period into geom_surfacevel (pads x, rollers angular z).
        self.side = np.repeat([0, 1], n // 2)                       # 0 = left, 1 = right
        roller_ids = ids.roller_geoms
        n_roll = len(roller_ids) // 2
        self._sv_flat = np.concatenate([self._pad_ids * 6, roller_ids * 6 + 5])
        self._other_ids = np.concatenate([roller_ids, [ids.hull_geom]])
        self._other_friction_flat = self._other_ids * 3
        self._sv_side = np.concatenate([self.side, np.repeat([0, 1], n_roll)])
        self._sv_scale = np.concatenate([np.full(n, -1.0), np.full(2 * n_roll, -1.0 / params.roller_radius_m)])
        self._sv_buf = np.zeros(len(self._sv_flat))
        # Belt traction (the drive-force limit): geom id -> index into the belt geoms (pads, then rollers; -1: not
        # part of a belt), each belt geom's side, and which are rollers.
        self._belt_ids = np.concatenate([self._pad_ids, roller_ids])
        self._belt_of_geom = np.full(self._m.ngeom, -1, dtype=np.intp)
        self._belt_of_geom[self._belt_ids] = np.arange(len(self._belt_ids))
        self._belt_is_roller = np.arange(len(self._belt_ids)) >= n
        self._capacity_adr = np.concatenate([self.load_sensor_adr, ids.roller_load_sensors])
        self._belt_limit_n = float(belt_force_limit_n)
        #: Whether a belt's friction capacity exceeded ``belt_force_limit_n`` at the last update (the traction
        #: itself is then worth measuring: :meth:`belt_traction_n`).
        self.traction_may_exceed_limit = False
        self._loads = np.zeros(len(self._belt_ids))
        self._capacity_buf = np.zeros(len(self._belt_ids))
        self._belt_sides = np.vstack([self._sv_side == 0, self._sv_side == 1]).astype(float)
        self._roller_friction_flat = roller_ids * 3
        self._inv_roller_radius = 1.0 / params.roller_radius_m

    def _pad_kinematics(self, params: VehicleParams) -> None:
        """Contact points in the chassis frame r_i = (x_i, y_i, −h). One matrix product of the state vector
        (v_b, ω_b, V_L, V_R) gives every pad's ground velocity v_x and slip velocity (u_x, u_y) = (v_x − V, v_y)."""
        n, per_track = self.n_pads, self.n_pads // 2
        self.pad_x_m = np.tile(params.station_x_m, 2)
        self.pad_y_m = np.repeat([0.5 * params.gauge_m, -0.5 * params.gauge_m], per_track)
        self.pad_z_m = np.full(n, -params.com_height_m)
        x, y, z = self.pad_x_m, self.pad_y_m, self.pad_z_m
        one, zero = np.ones(n), np.zeros(n)
        left, right = (self.side == 0).astype(float), (self.side == 1).astype(float)
        ground_x = np.column_stack([one, zero, zero, zero, z, -y, zero, zero])
        slip_y = np.column_stack([zero, one, zero, -z, zero, x, zero, zero])
        slip_x = ground_x - np.column_stack([zero] * 6 + [left, right])
        self._kinematics = np.vstack([ground_x, slip_x, slip_y])
        self._state = np.zeros(8)
        self._belts = self._state[6:]                   # (V_L, V_R), written by set_belt_speeds
        self._sides = np.column_stack([left, right])
        station_x = self.pad_x_m + params.com_x_m
        # 1/(distance behind the patch's leading edge) for forward and for backward belt motion [1/m].
        inv_behind = 1.0 / np.stack([0.5 * params.contact_length_m - station_x,
                                     0.5 * params.contact_length_m + station_x])
        # Janosi decay rate |V|/s_i = this (n, 2) matrix @ (|V_L|, |V_R|), per direction of the two belts.
        self._inv_behind = {(fwd_l, fwd_r): self._sides * np.column_stack([inv_behind[0 if fwd_l else 1],
                                                                           inv_behind[0 if fwd_r else 1]])
                            for fwd_l in (True, False) for fwd_r in (True, False)}

    # ------------------------------------------------------------------ public
    def reset(self) -> None:
        """Zero the shear state and the held outputs; rollers and hull get the friction of the material under
        them."""
        self._set_other_friction()
        self.soil = PadContactState.zeros(self.n_pads)
        self._slip_eff[:] = 0.0
        self._soil_phase, self._soil_dt_s = 0, 0.0
        self._xfrc[:] = 0.0
        self._forcerange[self._resist] = 0.0
        self._compaction[:] = 0.0
        if self._compiled is not None:
            self._bind()

    def begin_settle(self) -> None:
        """Settle phase, rigid part: the deformable soil is not pressed (the drop onto the ground overloads the pads
        for a moment, and plastic soil would keep that overload's sinkage)."""
        self._deforming = False

    def begin_sinking(self) -> None:
        """Settle phase, sinking part: the soil is pressed again, quasi-statically
        (:meth:`DeformableTerrain.begin_settle <tracksim.physics.terramechanics.DeformableTerrain.begin_settle>`)."""
        self._deforming = True
        if self._deform is not None:
            self._deform.begin_settle()

    def end_settle(self) -> None:
        """End of the settle phase: the soil pressed at its own sinkage lag and rate."""
        self._deforming = True
        if self._deform is not None:
            self._deform.end_settle()

    def set_belt_speeds(self, v_left_mps: float, v_right_mps: float) -> None:
        """Write the belt speeds [m/s] to the pads' and rollers' surfacevel."""
        belts = self._belts
        belts[0], belts[1] = v_left_mps, v_right_mps
        np.multiply(belts[self._sv_side], self._sv_scale, out=self._sv_buf)
        self._surfacevel_flat[self._sv_flat] = self._sv_buf
        self._m.flg_surfacevel = 1

    def update(self, v_left_mps: float, v_right_mps: float, dt_s: float, drawbar_n: float = 0.0) -> None:
        """One layer period: belts, soil quantities over the past ``dt_s`` [s], friction and resistance limits."""
        if self._compiled is not None:
            self._update_compiled(v_left_mps, v_right_mps, dt_s)
        else:
            self._update_numpy(v_left_mps, v_right_mps, dt_s)
        if drawbar_n or self._drawbar_on:
            self._xfrc[:3] = -drawbar_n * self._rot[:, 0]
            self._drawbar_on = bool(drawbar_n)

    def _update_numpy(self, v_left_mps: float, v_right_mps: float, dt_s: float) -> None:
        """The reference of :meth:`update` (without the drawbar pull)."""
        self.set_belt_speeds(v_left_mps, v_right_mps)
        soil = self._pad_soil(dt_s)
        self._friction_flat[self._pad_friction_flat] = soil.friction
        if not self._one_soil:
            self._set_other_friction()
        limit = soil.resistance_soil_n + soil.resistance_internal_n if self.track_resistance else soil.resistance_soil_n
        self._forcerange[self._resist, 1] = limit
        self._forcerange[self._resist, 0] = -limit
        if self._belt_limit_n < math.inf:
            # Each belt's friction capacity Σ μ_k N_k over its pads and rollers (touch sensors; an elliptic cone
            # holds each friction force within μ_k N_k): an upper bound of the traction it can deliver.
            weighted, n, loads = self._capacity_buf, self.n_pads, self._loads
            np.multiply(loads[:n], soil.friction, out=weighted[:n])
            np.multiply(loads[n:], self._friction_flat[self._roller_friction_flat], out=weighted[n:])
            left, right = self._belt_sides @ weighted
            self.traction_may_exceed_limit = bool(left > self._belt_limit_n or right > self._belt_limit_n)

    def _set_other_friction(self) -> None:
        if self._one_soil:
            self._friction_flat[self._other_friction_flat] = self._mu[0]
            return
        pos = self._d.geom_xpos[self._other_ids]
        idx = (np.zeros(len(self._other_ids), dtype=np.intp) if self._terrain is None
               else np.asarray(self._terrain.material_index_at(pos[:, 0], pos[:, 1]), dtype=np.intp))
        mu = self._mu[idx]
        if self._soil_field is not None:
            mu = mu * self._soil_field.factors_at(pos[:, 0], pos[:, 1])[0]
        self._friction_flat[self._other_friction_flat] = mu

    def belt_traction_n(self) -> tuple[float, float]:
        """Force each belt (pads and rollers) delivered to what it touches over the last physics step, along the
        belt's surface motion [N] (left, right; positive: driving the vehicle forward), from the contact forces.

        At a contact point p the belt surface moves at −V e (e: the pad's x axis, or ẑ × (p − c)/r on a roller of
        centre c, radius r and axis ẑ, MuJoCo's local z of the roller), so the traction is Σ f·e over the belt's
        contacts (f: the friction force on the belt geom; elliptic cones: efc_force holds its contact-frame
        components)."""
        d = self._d
        ncon = d.ncon
        if ncon == 0:
            return 0.0, 0.0
        contact = d.contact
        if self._compiled is not None:
            return _terrain_layer_kernel.traction(self._compiled, ncon, contact.geom, contact.efc_address,
                                                  contact.frame, contact.pos, d.efc_force, d.geom_xmat, d.geom_xpos)
        geom = contact.geom[:ncon]
        first, second = self._belt_of_geom[geom[:, 0]], self._belt_of_geom[geom[:, 1]]
        on_second = second >= 0
        belt = np.where(on_second, second, first)
        adr = contact.efc_address[:ncon]
        rows = np.flatnonzero((belt >= 0) & (adr >= 0))
        if len(rows) == 0:
            return 0.0, 0.0
        belt, adr = belt[rows], adr[rows]
        # Only the friction rows: the belt's surface velocity enters them alone, so they are what the drive works
        # against (where a heightfield edge tilts the normal off a roller's radius, the normal force does not load
        # the belt). Contact frame rows: normal (from geom1 to geom2), then the two tangents; the force on geom2
        # is +f.
        frame = contact.frame[rows]
        efc = d.efc_force
        force = efc[adr + 1][:, None] * frame[:, 3:6] + efc[adr + 2][:, None] * frame[:, 6:9]
        xmat = d.geom_xmat[self._belt_ids[belt]]
        direction = xmat[:, 0::3]                              # pads: their local x axis in the world
        roller = self._belt_is_roller[belt]
        if roller.any():
            arm = (contact.pos[rows[roller]] - d.geom_xpos[self._belt_ids[belt[roller]]]) * self._inv_roller_radius
            axis = xmat[roller, 2::3]
            direction[roller] = (axis[:, [1, 2, 0]] * arm[:, [2, 0, 1]]
                                 - axis[:, [2, 0, 1]] * arm[:, [1, 2, 0]])      # axis × arm / r
        along = force[:, 0] * direction[:, 0] + force[:, 1] * direction[:, 1] + force[:, 2] * direction[:, 2]
        traction = along * np.where(on_second[rows], 1.0, -1.0)
        left, right = np.bincount(self._sv_side[belt], weights=traction, minlength=2)
        return float(left), float(right)

    def belt_traction_slope(self, delta_mps: float = 0.01) -> tuple[tuple[float, float], tuple[float, float]]:
        """Traction (F_L, F_R) [N] of :meth:`belt_traction_n` at the present state and belt speeds, and its slope
        ∂F/∂V per belt [N s/m], from MuJoCo's constraint forces evaluated (``mj_forward``) at the belt speeds and at
        both raised by ``delta_mps``; the belt speeds are restored."""
        mujoco.mj_forward(self._m, self._d)
        base = self.belt_traction_n()
        v_left, v_right = float(self._belts[0]), float(self._belts[1])
        self.set_belt_speeds(v_left + delta_mps, v_right + delta_mps)
        mujoco.mj_forward(self._m, self._d)
        raised = self.belt_traction_n()
        self.set_belt_speeds(v_left, v_right)
        return base, ((raised[0] - base[0]) / delta_mps, (raised[1] - base[1]) / delta_mps)

    @property
    def resistance_actuator_ids(self) -> npt.NDArray[np.int64]:
        """Each station's resistance actuator id (pad order)."""
        return self._resist.copy()

    def resistance_forces_n(self) -> FloatArray:
        """Motion resistance force on each pad along chassis x of the last physics step [N] (signed)."""
        return self._resist_force[self._resist].copy()

    # ------------------------------------------------------------------ the per-pad soil quantities
    def _pad_soil(self, dt_s: float) -> PadContactState:
        """Every per-pad soil quantity, vectorised across pads (module docstring, item 2)."""
        soil, n = self.soil, self.n_pads
        state = self._state
        np.dot(self._qvel_lin, self._rot, out=state[:3])        # Rᵀ v: chassis-frame velocity of the CoM
        state[3:6] = self._qvel_ang                              # free joint: angular velocity in the body frame
        vel = self._kinematics @ state
        v_x, u_x, u_y = vel[:n], vel[n:2 * n], vel[2 * n:]

        if self._uniform:
            idx = soil.material_index
            mu, k, fr = self._mu[0], self._k[0], self._fr[0]
        else:
            rot, com = self._rot, self._com
            x, y, z = self.pad_x_m, self.pad_y_m, self.pad_z_m
            px = com[0] + rot[0, 0] * x + rot[0, 1] * y + rot[0, 2] * z
            py = com[1] + rot[1, 0] * x + rot[1, 1] * y + rot[1, 2] * z
            if self._one_soil:        # pad positions only for the deformable soil
                idx = soil.material_index
                mu, k, fr = self._mu[0], self._k[0], self._fr[0]
            else:
                idx = (soil.material_index if self._terrain is None
                       else np.asarray(self._terrain.material_index_at(px, py), dtype=np.intp))
                mu, k, fr = self._mu[idx], self._k[idx], self._fr[idx]
            if self._soil_field is not None:
                friction_factor, resistance_factor = self._soil_field.factors_at(px, py)
                mu, fr = mu * friction_factor, fr * resistance_factor
        self._loads = self._sensordata[self._capacity_adr]       # pads, then rollers
        load = self._loads[:n]

        slip_speed = np.hypot(u_x, u_y)
        shear = soil.shear_m
        if self.janosi:
            if dt_s > 0.0:
                v_left, v_right = float(state[6]), float(state[7])
                rate = self._inv_behind[v_left >= 0.0, v_right >= 0.0] @ np.abs(state[6:])
                if min(abs(v_left), abs(v_right)) > 1e-9:
                    steady = slip_speed / rate
                    shear = steady + (shear - steady) * np.exp(rate * -dt_s)
                else:                                            # a stopped belt: shear accumulates (Chrono kshear)
                    moving = rate > 1e-9
                    steady = slip_speed / np.where(moving, rate, 1.0)
                    shear = np.where(moving, steady + (shear - steady) * np.exp(rate * -dt_s),
                                     np.minimum(shear + slip_speed * dt_s, _MAX_SHEAR_OVER_K * k))
            friction = mu - (mu * (1.0 - JANOSI_FLOOR_FRACTION)) * np.exp(shear / -k)
        else:
            friction = np.broadcast_to(mu, (n,))
        if self._deform is not None:
            self._press_soil(dt_s, v_x, load, px, py)
        soil.material_index, soil.load_n, soil.ground_speed_mps = idx, load, v_x
        # fr is one number when a single material covers the ground (with or without a deformable soil).
        soil.resistance_coefficient = fr if isinstance(fr, np.ndarray) else self._uniform_resistance
        soil.slip_mps, soil.slip_speed_mps, soil.shear_m, soil.friction = (u_x, u_y), slip_speed, shear, friction
        soil.resistance_soil_n = fr * load
        if self._deform is not None:
            soil.resistance_soil_n = soil.resistance_soil_n + soil.compaction_n
        soil.resistance_internal_n = self.track_resistance * load if self.track_resistance else self._no_resistance
        return soil

    def _press_soil(self, dt_s: float, v_x: FloatArray, load: FloatArray, px: FloatArray, py: FloatArray) -> None:
        """The deformable soil's part of a period (``deformation`` in the class docstring): every ``soil_every``
        periods, press each pad's footprint at its ground pressure and relaxed slip over their summed duration."""
        soil = self.soil
        if dt_s > 0.0 and self._deforming:
            self._soil_dt_s += dt_s
            self._soil_phase += 1
        if self._soil_phase < self.soil_every:
            return
        dt_s, self._soil_dt_s, self._soil_phase = self._soil_dt_s, 0.0, 0
        heading, xy = self._heading, self._pad_xy
        norm = 1.0 / max(float(np.hypot(self._rot[0, 0], self._rot[1, 0])), 1e-9)
        heading[:, 0], heading[:, 1] = self._rot[0, 0] * norm, self._rot[1, 0] * norm
        belt = self._belts[self.side]
        speed = np.abs(belt)
        # Slip in [0, 1] (np.maximum/np.minimum: np.clip's values at a fraction of its call overhead).
        slip = np.minimum(np.maximum((belt - v_x) * np.sign(belt) / np.maximum(speed, 0.05), 0.0), 1.0)
        relax = 1.0 - np.exp(speed * (-dt_s * self._inv_contact_length))
        self._slip_eff += (slip - self._slip_eff) * relax
        xy[:, 0], xy[:, 1] = px, py
        assert self._deform is not None
        pressed = self._deform.press(xy, heading, load * self._inv_footprint_m2, self._slip_eff, v_x,
                                     dt_s, length_m=self._pitch_m, extend_m=self._extend)
        soil.sinkage_m, soil.compaction_n = pressed.depth_m, pressed.resistance_n
        self._compaction[:] = pressed.resistance_n

    # ------------------------------------------------------------------ the compiled period
    def use_kernel(self, kernel: str) -> None:
        """Run the layer's period with ``kernel``: ``"compiled"`` (``_terrain_layer_kernel.c``, the default where
        it is built) or ``"numpy"`` (the reference it is tested against); the same results to rounding.

        Raises:
            ValueError: an unknown kernel, or the compiled one where it is not built.
        """
        if kernel not in KERNELS or (kernel == "compiled" and _terrain_layer_kernel is None):
            why = "the compiled one is not built" if kernel == "compiled" else f"expected one of {KERNELS}"
            raise ValueError(f"terrain layer kernel {kernel!r} (TRACKSIM_LAYER_KERNEL or use_kernel): {why}")
        self.kernel = kernel
        self._compiled = None
        if kernel == "compiled":
            self._bind()

    def _bind(self) -> None:
        """Hand the compiled kernel this layer's arrays: views of mjModel/mjData (fixed for their lifetime) and
        the buffers of :attr:`soil` (a new record after each :meth:`reset`, bound again there)."""
        n, soil, terrain, field = self.n_pads, self.soil, self._terrain, self._soil_field
        # The kernel writes every per-pad quantity in place: the record's arrays must be its own, writable.
        soil.slip_mps = (np.zeros(n), np.zeros(n))
        soil.friction = np.zeros(n)
        soil.resistance_coefficient = np.zeros(n)
        soil.resistance_internal_n, soil.resistance_soil_n = np.zeros(n), np.zeros(n)
        self._kernel_xy = np.zeros((2, n))

        def ints(values: npt.ArrayLike) -> npt.NDArray[np.int64]:
            return np.ascontiguousarray(values, dtype=np.int64).reshape(-1)

        has_map = terrain is not None and not self._one_soil
        has_field = field is not None and not self._one_soil
        mat_map = ints(terrain.material_index) if terrain is not None and has_map else np.zeros(1, dtype=np.int64)
        if field is not None and has_field:
            fmu = np.ascontiguousarray(field.friction_factor, dtype=float).reshape(-1)
            ffr = np.ascontiguousarray(field.resistance_factor, dtype=float).reshape(-1)
            fny, fnx = field.friction_factor.shape
            fcell, (fhx, fhy) = field.variation.cell_m, field.half_size_m
        else:
            fmu = ffr = np.ones(1)
            fny = fnx = 1
            fcell, fhx, fhy = 1.0, 0.0, 0.0
        if terrain is not None and has_map:
            mrow, mcol = terrain.material_index.shape
            mwx, mwy = terrain.material_cell_size_m
            mhx, mhy = terrain.half_size_x_m, terrain.half_size_y_m
        else:
            mrow = mcol = 1
            mwx = mwy = 1.0
            mhx = mhy = 0.0
        behind = self._inv_behind[True, True].sum(axis=1), self._inv_behind[False, False].sum(axis=1)
        arrays = (
            self._qvel_lin, self._qvel_ang, self._rot.reshape(-1), self._com, self._sensordata,
            self._d.geom_xpos.reshape(-1), self._friction_flat, self._surfacevel_flat,
            self._forcerange.reshape(-1), ints(self._pad_friction_flat), ints(self._other_ids),
            ints(self._roller_friction_flat), ints(self._sv_flat), ints(self._sv_side), self._sv_scale,
            ints(self._capacity_adr), ints(self._resist), self.pad_x_m, self.pad_y_m, self.pad_z_m,
            np.ascontiguousarray(behind[0]), np.ascontiguousarray(behind[1]), self._mu, self._k, self._fr,
            mat_map, fmu, ffr,
            soil.material_index, soil.resistance_coefficient, soil.load_n, soil.ground_speed_mps, soil.slip_mps[0],
            soil.slip_mps[1], soil.slip_speed_mps, soil.shear_m, soil.friction, soil.resistance_internal_n,
            soil.resistance_soil_n, self._kernel_xy[0], self._kernel_xy[1], self._compaction, self._loads,
            ints(self._belt_of_geom), ints(self._belt_ids), ints(self._belt_is_roller))
        scalars = (n, len(self._roller_friction_flat), len(self._other_ids), len(self._mu), mrow, mcol, mhx, mhy,
                   mwx, mwy, fny, fnx, fcell, fhx, fhy, self.track_resistance, self._belt_limit_n,
                   JANOSI_FLOOR_FRACTION, _MAX_SHEAR_OVER_K, self._inv_roller_radius, int(self.janosi),
                   int(self._one_soil), int(has_map), int(has_field), int(not self._uniform))
        self._compiled = _terrain_layer_kernel.bind(arrays, scalars)

    def _update_compiled(self, v_left_mps: float, v_right_mps: float, dt_s: float) -> None:
        """:meth:`update`'s belts, soil quantities, friction and resistance limits in one kernel call (the
        deformable soil's press between its two halves)."""
        kernel, capsule = _terrain_layer_kernel, self._compiled
        self._belts[0], self._belts[1] = v_left_mps, v_right_mps
        self._m.flg_surfacevel = 1
        if self._deform is None:
            self.traction_may_exceed_limit = kernel.update(capsule, v_left_mps, v_right_mps, dt_s, True)
            return
        kernel.update(capsule, v_left_mps, v_right_mps, dt_s, False)
        soil = self.soil
        self._press_soil(dt_s, soil.ground_speed_mps, soil.load_n, self._kernel_xy[0], self._kernel_xy[1])
        self.traction_may_exceed_limit = kernel.finish(capsule)
