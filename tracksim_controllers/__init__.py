"""Path-following controllers of the paper (Morin, HBZ, ADRC) and their EKFs, selected by name.

``make("hbz", preset="paper-sim", overrides={"k2": 50.0, "ekf_q_icr_std_m": 0.05})`` builds a controller from a named
preset of Appendix A (:mod:`.presets`) with flat overrides; :func:`parameter_names` lists the valid keys.
This package never imports mujoco, rerun or tracksim.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from tracksim_controllers.adrc import AdrcController, AdrcParams
from tracksim_controllers.conventions import PAPER_GAUGE_M
from tracksim_controllers.disturbance_ekf import DisturbanceEkf, DisturbanceEkfParams
from tracksim_controllers.hbz import HbzController, HbzParams
from tracksim_controllers.icr_ekf import IcrEkf, IcrEkfParams
from tracksim_controllers.morin import MorinController, MorinParams
from tracksim_controllers.presets import (
    ADRC_REAL,
    HBZ_REAL,
    MORIN_REAL,
    PRESET_NAMES,
    build_params,
    check_choice,
    flat_parameter_fields,
    flat_parameter_names,
    preset_values,
)
from tracksim_controllers.types import Command, Controller, InvalidParameter, Observation, PathLike

PRESETS = PRESET_NAMES


@dataclasses.dataclass(frozen=True)
class Builtin:
    """A built-in controller: what ``make(name)`` builds.

    Attributes:
        controller: The class, constructed as ``controller(params, gauge_m=...)``.
        params: Its frozen parameter dataclass; the fields' defaults are the ``paper-sim`` preset, their types
            declare the ranges (:mod:`.params`).
        presets: For each other preset (``paper-real``), the flat values it changes from the defaults.
    """

    controller: type
    params: type
    presets: Mapping[str, Mapping[str, object]]


#: The built-in controllers by name, in the order they are listed. A new built-in controller is one entry here.
BUILTINS: dict[str, Builtin] = {
    "morin": Builtin(MorinController, MorinParams, {"paper-real": MORIN_REAL}),
    "adrc": Builtin(AdrcController, AdrcParams, {"paper-real": ADRC_REAL}),
    "hbz": Builtin(HbzController, HbzParams, {"paper-real": HBZ_REAL}),
}
CONTROLLER_NAMES = tuple(BUILTINS)


def _builtin(name: str) -> Builtin:
    check_choice("controller", name, CONTROLLER_NAMES)
    return BUILTINS[name]


def parameter_names(name: str) -> list[str]:
    """Flat parameter keys of a controller (gains, limits, ``ekf_input``, ``ekf_*`` tuning).

    Raises:
        InvalidParameter: for an unknown controller name.
    """
    return flat_parameter_names(_builtin(name).params)


def parameter_fields(name: str) -> list[tuple[str, dataclasses.Field]]:
    """(flat key, dataclass field) of each parameter of controller ``name``; the field's type declares its range or
    choices (``Annotated[float, Within(...)]``, ``Literal[...]``, :mod:`.params`), the parameter dataclass's docstring
    its meaning.

    Raises:
        InvalidParameter: for an unknown controller name.
    """
    return flat_parameter_fields(_builtin(name).params)


def parameter_class(name: str, key: str) -> type:
    """The parameter dataclass that holds flat key ``key`` of controller ``name`` (its EKF's for ``ekf_*``)."""
    params_cls = _builtin(name).params
    if key.startswith("ekf_") and key not in {f.name for f in dataclasses.fields(params_cls)}:
        factory = next(f.default_factory for f in dataclasses.fields(params_cls) if f.name == "ekf")
        assert isinstance(factory, type), "an EKF's parameters are a dataclass"
        return factory
    return params_cls


def make_params(
    name: str, preset: str = "paper-sim", overrides: Mapping[str, object] | None = None
) -> Any:
    """Parameter dataclass of controller ``name``: the preset's values updated with ``overrides``.

    Raises:
        InvalidParameter: unknown controller, preset or key, or a value out of range.
    """
    builtin = _builtin(name)
    flat = preset_values(builtin.params, builtin.presets, preset)
    flat.update(overrides or {})
    return build_params(builtin.params, flat, name)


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
    return BUILTINS[name].controller(params, gauge_m=gauge_m)


__all__ = [
    "BUILTINS",
    "CONTROLLER_NAMES",
    "PRESETS",
    "AdrcController",
    "AdrcParams",
    "Builtin",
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
