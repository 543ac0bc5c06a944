"""Named parameter presets of the paper's Appendix A, and flat keys ↔ nested parameter dataclasses.

Presets are flat dictionaries (``k2``, ``reference_speed_mps``, ``ekf_q_icr_std_m``...), the same keys a scenario file
uses as overrides. Keys starting with ``ekf_`` address the controller's EKF parameters
(:class:`.icr_ekf.IcrEkfParams`, :class:`.disturbance_ekf.DisturbanceEkfParams`). Each value is written once: the
``paper-sim`` values are the defaults of the parameter dataclasses' fields, and ``paper-real`` is the set of changes
from them below (a built-in controller names its changes in ``tracksim_controllers.BUILTINS``).

* ``paper-sim``: Tables 6–9, simulation column. The kinematic study specifies no saturations; the limits here are
  generous (50 m/s, 50 rad/s) so that they never bind on the paper's conditions (with a 3 rad/s yaw-rate clip and
  v_r ≥ 3 m/s, Morin and ADRC break down in Outward: they need about 5× the feed-forward ω). v_r = 5 m/s: the paper
  gives none for the simulation; it says HBZ (V_m = 5 m/s) "uses longer time to complete the path", so v_r ≳ 4 m/s,
  taken as V_m.
* ``paper-real``: Tables 6–9, real-world column (note Table 9's separate α3 entries: P0 = 0.2², Q = (5π/180)²).
  Speeds and limits are choices for a THEMIS-like vehicle at walking pace (the paper gives none): v_r = 1 m/s
  (= HBZ's V_m), |v| ≤ 3 m/s, |ω| ≤ 1.5 rad/s.

This module imports no controller; the ranges of the parameters are declared on their fields (:mod:`.params`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from typing import Any

from tracksim_controllers.params import check_parameters
from tracksim_controllers.types import InvalidParameter

PRESET_NAMES = ("paper-sim", "paper-real")

#: Prefix of flat keys that address the controller's EKF parameters.
EKF_PREFIX = "ekf_"

_DEG = math.pi / 180.0

# The changes of the real-world column from the simulation column, which the parameter dataclasses' defaults hold.
MORIN_REAL: dict[str, Any] = {  # Table 6, real world; speeds and limits for walking pace (the paper gives none)
    "k1": 0.0,
    "k2": 0.1,
    "k3": 0.7,
    "reference_speed_mps": 1.0,
    "max_speed_mps": 3.0,
    "max_yaw_rate_radps": 1.5,
}
_ICR_EKF_REAL: dict[str, Any] = {  # Table 8, real world
    "ekf_p0_position_std_m": 1.0,
    "ekf_p0_yaw_std_rad": math.pi / 2.0,
    "ekf_p0_icr_std_m": 0.1,
    "ekf_q_position_std_m": 0.5,
    "ekf_q_yaw_std_rad": 15.0 * _DEG,
    "ekf_q_icr_std_m": 0.01,
}
_DISTURBANCE_EKF_REAL: dict[str, Any] = {  # Table 9, real world (its separate α3 entries: P0 = 0.2², Q = (5π/180)²)
    "ekf_p0_position_std_m": 1.0,
    "ekf_p0_yaw_std_rad": math.pi / 2.0,
    "ekf_p0_alpha_yaw_std": 0.2,
    "ekf_p0_beta_std": 0.01,
    "ekf_p0_rate_std": 0.01,
    "ekf_q_position_std_m": 0.5,
    "ekf_q_alpha_xy_std": 0.01,
    "ekf_q_alpha_yaw_std": 5.0 * _DEG,
    "ekf_q_beta_std": 0.01,
    "ekf_q_rate_std": 0.01,
}
HBZ_REAL: dict[str, Any] = {  # Table 7, real world
    "k2": 1.2,
    "max_track_speed_mps": 1.0,
    "epsilon": 0.5,
    "max_speed_mps": 3.0,
    "max_yaw_rate_radps": 1.5,
    "ekf_input": "measured",
    **_ICR_EKF_REAL,
}
ADRC_REAL: dict[str, Any] = {**MORIN_REAL, "ekf_input": "measured", **_DISTURBANCE_EKF_REAL}


# ---------------------------------------------------------------------------------------------------------------
# Names and flat dictionaries <-> nested parameter dataclasses
# ---------------------------------------------------------------------------------------------------------------


def check_choice(name: str, value: object, choices: Iterable[str]) -> None:
    """Raise :class:`InvalidParameter` unless ``value`` is one of ``choices``."""
    choices = tuple(choices)
    if value not in choices:
        raise InvalidParameter(f"{name}={value!r} is not a valid choice; valid choices are {', '.join(choices)}")


def _ekf_class(params_cls: type) -> type | None:
    for f in dataclasses.fields(params_cls):
        if f.name == "ekf":
            return f.default_factory if isinstance(f.default_factory, type) else None
    return None


def flat_parameter_fields(params_cls: type) -> list[tuple[str, dataclasses.Field]]:
    """(flat key, dataclass field) of every parameter of a controller parameter dataclass, EKF fields last."""
    keyed = [(f.name, f) for f in dataclasses.fields(params_cls) if f.name != "ekf"]
    ekf_cls = _ekf_class(params_cls)
    if ekf_cls is not None:
        keyed += [(EKF_PREFIX + f.name, f) for f in dataclasses.fields(ekf_cls)]
    return keyed


def flat_parameter_names(params_cls: type) -> list[str]:
    """Flat keys accepted by :func:`build_params` for a controller parameter dataclass."""
    return [key for key, _ in flat_parameter_fields(params_cls)]


def _coerce(value: object, default: object) -> object:
    # TOML writes `k1 = 1` as an int; accept integers wherever a float is expected.
    if isinstance(value, int) and not isinstance(value, bool) and (isinstance(default, float) or default is None):
        return float(value)
    return value


def build_params(params_cls: type, flat: Mapping[str, object], controller_name: str) -> Any:
    """Build a (possibly nested) parameter dataclass from a flat dictionary.

    Args:
        params_cls: A frozen parameter dataclass, optionally with an ``ekf`` field holding an EKF dataclass.
        flat: Flat keys (see :func:`flat_parameter_names`); missing keys keep the dataclass defaults.
        controller_name: For error messages.

    Raises:
        InvalidParameter: on an unknown key or a value outside its declared range or choices
            (:func:`.params.check_parameters`; the message names key, value and valid set).
    """
    top_fields = {f.name: f for f in dataclasses.fields(params_cls) if f.name != "ekf"}
    ekf_cls = _ekf_class(params_cls)
    ekf_fields = {f.name: f for f in dataclasses.fields(ekf_cls)} if ekf_cls is not None else {}
    top: dict[str, object] = {}
    ekf: dict[str, object] = {}
    for key, value in flat.items():
        if key in top_fields:
            f = top_fields[key]
            top[key] = _coerce(value, f.default)
        elif key.startswith(EKF_PREFIX) and key[len(EKF_PREFIX):] in ekf_fields:
            f = ekf_fields[key[len(EKF_PREFIX):]]
            ekf[f.name] = _coerce(value, f.default)
        else:
            valid = ", ".join(flat_parameter_names(params_cls))
            raise InvalidParameter(
                f"unknown parameter {key!r} (value {value!r}) for controller {controller_name!r}; "
                f"valid keys are {valid}"
            )
    if ekf_cls is not None:
        top["ekf"] = ekf_cls(**ekf)
    params = params_cls(**top)
    check_parameters(params)
    return params


def preset_values(params_cls: type, changes: Mapping[str, Mapping[str, Any]], preset: str) -> dict[str, Any]:
    """The flat values of ``preset`` for a controller: every parameter of ``params_cls`` (the ``paper-sim`` values
    are its defaults) with the preset's ``changes[preset]`` applied.

    Raises:
        InvalidParameter: for an unknown preset.
    """
    check_choice("preset", preset, PRESET_NAMES)
    flat = {key: _default(f) for key, f in flat_parameter_fields(params_cls)}
    flat.update(changes.get(preset, {}))
    return flat


def _default(f: dataclasses.Field[Any]) -> Any:
    """A parameter field's default value (its default, or a new one from its factory)."""
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    raise TypeError(f"parameter {f.name} has no default")
