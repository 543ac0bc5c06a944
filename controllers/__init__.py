"""Path-following controllers of the paper (Morin, HBZ, ADRC) and their EKFs, selected by name.

``make("hbz", preset="paper-sim", overrides={"k2": 50.0, "ekf_q_icr_std_m": 0.05})`` builds a controller from a named
preset of Appendix A (:mod:`.presets`) with flat overrides; :func:`parameter_names` lists the valid keys.
This package never imports mujoco, rerun or tracksim.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from tracksim_controllers.adrc import AdrcController, AdrcParams
from tracksim_controllers.conventions import PAPER_GAUGE_M
from tracksim_controllers.disturbance_ekf import DisturbanceEkf, DisturbanceEkfParams
from tracksim_controllers.hbz import HbzController, HbzParams
from tracksim_controllers.icr_ekf import IcrEkf, IcrEkfParams
from tracksim_controllers.morin import MorinController, MorinParams
from tracksim_controllers.presets import (
    PRESET_NAMES,
    build_params,
    check_choice,
    flat_parameter_fields,
    flat_parameter_names,
    preset_values,
)
from tracksim_controllers.types import Command, Controller, InvalidParameter, Observation, PathLike

CONTROLLER_NAMES = ("morin", "adrc", "hbz")
PRESETS = PRESET_NAMES

_REGISTRY: dict[str, tuple[type, type]] = {
    "morin": (MorinController, MorinParams),
    "adrc": (AdrcController, AdrcParams),
    "hbz": (HbzController, HbzParams),
}


def parameter_names(name: str) -> list[str]:
    """Flat parameter keys of a controller (gains, limits, ``ekf_input``, ``ekf_*`` tuning).

    Raises:
        InvalidParameter: for an unknown controller name.
    """
    check_choice("controller", name, CONTROLLER_NAMES)
    return flat_parameter_names(_REGISTRY[name][1])


def parameter_fields(name: str) -> list[tuple[str, dataclasses.Field]]:
    """(flat key, dataclass field) of each parameter of controller ``name``; the field's metadata declares its range
    or choices (:mod:`.params`), the parameter dataclass's docstring its meaning.

    Raises:
        InvalidParameter: for an unknown controller name.
    """
    check_choice("controller", name, CONTROLLER_NAMES)
    return flat_parameter_fields(_REGISTRY[name][1])


def parameter_class(name: str, key: str) -> type:
    """The parameter dataclass that holds flat key ``key`` of controller ``name`` (its EKF's for ``ekf_*``)."""
    params_cls = _REGISTRY[name][1]
    if key.startswith("ekf_") and key not in {f.name for f in dataclasses.fields(params_cls)}:
        return next(f.default_factory for f in dataclasses.fields(params_cls) if f.name == "ekf")
    return params_cls


def make_params(
    name: str, preset: str = "paper-sim", overrides: Mapping[str, object] | None = None
) -> MorinParams | AdrcParams | HbzParams:
    """Parameter dataclass of controller ``name``: the preset's values updated with ``overrides``.

    Raises:
        InvalidParameter: unknown controller, preset or key, or a value out of range.
    """
    check_choice("controller", name, CONTROLLER_NAMES)
    flat = preset_values(name, preset)
    flat.update(overrides or {})
    return build_params(_REGISTRY[name][1], flat, name)


def make(
    name: str,
    preset: str = "paper-sim",
    overrides: Mapping[str, object] | None = None,
    gauge_m: float = PAPER_GAUGE_M,
) -> Controller:
    """Build a controller by name.

    Args:
        name: One of :data:`CONTROLLER_NAMES`.
        preset: One of :data:`PRESETS` (Appendix A tuning).
        overrides: Flat parameter keys (see :func:`parameter_names`) replacing preset values.
        gauge_m: Track gauge [m] (> 0) used for the ideal track split and the EKFs' initial ICRs.

    Raises:
        InvalidParameter: unknown controller, preset or key, or an out-of-range value; the message names the key, the
            value and the valid choices or range.
    """
    params = make_params(name, preset, overrides)
    return _REGISTRY[name][0](params, gauge_m=gauge_m)


__all__ = [
    "CONTROLLER_NAMES",
    "PRESETS",
    "AdrcController",
    "AdrcParams",
    "Command",
    "Controller",
    "DisturbanceEkf",
    "DisturbanceEkfParams",
    "HbzController",
    "HbzParams",
    "IcrEkf",
    "IcrEkfParams",
    "InvalidParameter",
    "MorinController",
    "MorinParams",
    "Observation",
    "PathLike",
    "make",
    "make_params",
    "parameter_class",
    "parameter_fields",
    "parameter_names",
]
