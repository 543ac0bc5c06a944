"""The MuJoCo ids of the tracked vehicle, looked up by name once from a compiled model.

The plant and its terrain layer address the model's arrays (``geom_friction``, ``sensordata``, ``qpos`` …) by id
every step; :class:`VehicleIds` resolves every id they use from the element names that
:mod:`tracksim.physics.vehicle` gives (``themis/pad_L0`` …, in its namescope), so that nothing else depends on
MuJoCo's numbering. Pad order everywhere: left track rear to front, then the right track; roller order: front then
rear roller of the left track, then of the right track.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from tracksim.physics.vehicle import VEHICLE_NAMESCOPE

__all__ = ["VehicleIds"]

IdArray = npt.NDArray[np.int64]


def _frozen(values: list[int]) -> IdArray:
    array = np.array(values, dtype=np.int64)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class VehicleIds:
    """Ids of the vehicle's elements in one compiled model (read-only arrays).

    Attributes:
        pad_geoms: Pad collision geoms (pad order).
        roller_geoms: Roller geoms (roller order: front, rear of the left track, then of the right).
        hull_geom: The hull's collision geom.
        ground_geom: The terrain (heightfield or plane) geom.
        chassis_body: The chassis body (its origin is the CoM).
        root_qpos: First qpos address of the vehicle's free joint (position, then quaternion).
        root_dof: First dof address of the free joint (linear, then angular velocity).
        pad_load_sensors: sensordata address of each station's touch sensor (pad order).
        roller_load_sensors: sensordata address of each roller's touch sensor (roller order).
        resistance_actuators: Each station's motion-resistance actuator (pad order).
        suspension_qpos: qpos address of each station's suspension joint (pad order).
    """

    pad_geoms: IdArray
    roller_geoms: IdArray
    hull_geom: int
    ground_geom: int
    chassis_body: int
    root_qpos: int
    root_dof: int
    pad_load_sensors: IdArray
    roller_load_sensors: IdArray
    resistance_actuators: IdArray
    suspension_qpos: IdArray

    @classmethod
    def lookup(cls, model: mujoco.MjModel, stations_per_track: int) -> VehicleIds:
        """Every id by name (:mod:`tracksim.physics.vehicle`'s names) in ``model``.

        Raises:
            RuntimeError: the chassis is not carried by a free joint.
        """
        ns = VEHICLE_NAMESCOPE
        stations = [f"{side}{i}" for side in "LR" for i in range(stations_per_track)]
        rollers = [f"{end}{side}" for side in "LR" for end in "fr"]
        chassis = model.body(f"{ns}/chassis").id
        # The free joint sits on the attachment-frame body that carries the chassis (same origin).
        root_joint = model.body_jntadr[model.body_rootid[chassis]]
        if model.jnt_type[root_joint] != mujoco.mjtJoint.mjJNT_FREE:
            raise RuntimeError("vehicle root body has no free joint")

        def sensor_adr(name: str) -> int:
            return int(model.sensor_adr[model.sensor(f"{ns}/{name}").id])

        return cls(
            pad_geoms=_frozen([model.geom(f"{ns}/pad_{s}").id for s in stations]),
            roller_geoms=_frozen([model.geom(f"{ns}/roller_{r}").id for r in rollers]),
            hull_geom=int(model.geom(f"{ns}/hull_collision").id),
            ground_geom=int(model.geom("ground").id),
            chassis_body=int(chassis),
            root_qpos=int(model.jnt_qposadr[root_joint]),
            root_dof=int(model.jnt_dofadr[root_joint]),
            pad_load_sensors=_frozen([sensor_adr(f"load_{s}") for s in stations]),
            roller_load_sensors=_frozen([sensor_adr(f"load_roller_{r}") for r in rollers]),
            resistance_actuators=_frozen([model.actuator(f"{ns}/resist_{s}").id for s in stations]),
            suspension_qpos=_frozen([model.jnt_qposadr[model.joint(f"{ns}/susp_{s}").id] for s in stations]),
        )
