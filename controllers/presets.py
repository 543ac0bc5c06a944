"""Named parameter presets of the paper's Appendix A, and flat keys ↔ nested parameter dataclasses.

Presets are flat dictionaries (``k2``, ``reference_speed_mps``, ``ekf_q_icr_std_m``...), the same keys a scenario file
uses as overrides. Keys starting with ``ekf_`` address the controller's EKF parameters
(:class:`.icr_ekf.IcrEkfParams`, :class:`.disturbance_ekf.DisturbanceEkfParams`).

* ``paper-sim``: Tables 6–9, simulation column. The kinematic study specifies no saturations; the limits here are
  generous (50 m/s, 50 rad/s) so that they never bind on the paper's conditions (a 3 rad/s yaw-rate clip breaks Morin
  and ADRC in Outward, ``design/controllers.md`` §9). v_r = 5 m/s (= HBZ's V_m, §4 of the design notes).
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

_MORIN_SIM: dict[str, Any] = {
    "k1": 1.0,
    "k2": 5.0,
    "k3": 4.0,
    "reference_speed_mps": 5.0,
    "reference": "closest",
    "max_speed_mps": 50.0,
    "max_yaw_rate_radps": 50.0,
}
_MORIN_REAL: dict[str, Any] = {
    "k1": 0.0,
    "k2": 0.1,
    "k3": 0.7,
    "reference_speed_mps": 1.0,
    "reference": "closest",
    "max_speed_mps": 3.0,
    "max_yaw_rate_radps": 1.5,
}

_ICR_EKF_SIM: dict[str, Any] = {  # Table 8, simulation
    "ekf_r_position_std_m": 0.01,
    "ekf_r_yaw_std_rad": _DEG,
    "ekf_p0_position_std_m": 0.01,
    "ekf_p0_yaw_std_rad": _DEG,
    "ekf_p0_icr_std_m": 0.01,
    "ekf_q_position_std_m": 0.1,
    "ekf_q_yaw_std_rad": 5.0 * _DEG,
    "ekf_q_icr_std_m": 0.1,
}
_ICR_EKF_REAL: dict[str, Any] = {  # Table 8, real world
    "ekf_r_position_std_m": 0.01,
    "ekf_r_yaw_std_rad": _DEG,
    "ekf_p0_position_std_m": 1.0,
    "ekf_p0_yaw_std_rad": math.pi / 2.0,
    "ekf_p0_icr_std_m": 0.1,
    "ekf_q_position_std_m": 0.5,
    "ekf_q_yaw_std_rad": 15.0 * _DEG,
    "ekf_q_icr_std_m": 0.01,
}

_DISTURBANCE_EKF_SIM: dict[str, Any] = {  # Table 9, simulation
    "ekf_r_position_std_m": 0.01,
    "ekf_r_yaw_std_rad": _DEG,
    "ekf_p0_position_std_m": 0.01,
    "ekf_p0_yaw_std_rad": _DEG,
    "ekf_p0_alpha_xy_std": 0.1,
    "ekf_p0_alpha_yaw_std": 0.1,
    "ekf_p0_beta_std": 0.1,
    "ekf_p0_rate_std": 0.1,
    "ekf_q_position_std_m": 0.1,
    "ekf_q_yaw_std_rad": 5.0 * _DEG,
    "ekf_q_alpha_xy_std": 0.1,
    "ekf_q_alpha_yaw_std": 0.1,
    "ekf_q_beta_std": 0.1,
    "ekf_q_rate_std": 0.1,
}
_DISTURBANCE_EKF_REAL: dict[str, Any] = {  # Table 9, real world
    "ekf_r_position_std_m": 0.01,
    "ekf_r_yaw_std_rad": _DEG,
    "ekf_p0_position_std_m": 1.0,
    "ekf_p0_yaw_std_rad": math.pi / 2.0,
    "ekf_p0_alpha_xy_std": 0.1,
    "ekf_p0_alpha_yaw_std": 0.2,
    "ekf_p0_beta_std": 0.01,
    "ekf_p0_rate_std": 0.01,
    "ekf_q_position_std_m": 0.5,
    "ekf_q_yaw_std_rad": 5.0 * _DEG,
    "ekf_q_alpha_xy_std": 0.01,
    "ekf_q_alpha_yaw_std": 5.0 * _DEG,
    "ekf_q_beta_std": 0.01,
    "ekf_q_rate_std": 0.01,
}

#: ``PRESETS[controller][preset]`` is a flat parameter dictionary.
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "morin": {"paper-sim": dict(_MORIN_SIM), "paper-real": dict(_MORIN_REAL)},
    "hbz": {
        "paper-sim": {  # Table 7, simulation
            "k1": 1.0,
            "k2": 100.0,
            "sigma": 1.0,
            "theta_a_rad": math.pi / 4.0,
            "max_track_speed_mps": 5.0,
            "epsilon": 0.15,
            "alpha_left": 1.0,
            "alpha_right": 1.0,
            "max_speed_mps": 50.0,
            "max_yaw_rate_radps": 50.0,
            "ekf_input": "commanded",
            **_ICR_EKF_SIM,
        },
        "paper-real": {  # Table 7, real world
            "k1": 1.0,
            "k2": 1.2,
            "sigma": 1.0,
            "theta_a_rad": math.pi / 4.0,
            "max_track_speed_mps": 1.0,
            "epsilon": 0.5,
            "alpha_left": 1.0,
            "alpha_right": 1.0,
            "max_speed_mps": 3.0,
            "max_yaw_rate_radps": 1.5,
            "ekf_input": "measured",
            **_ICR_EKF_REAL,
        },
    },
    "adrc": {
        "paper-sim": {
            **_MORIN_SIM,
            "alpha_min": 0.1,
            "alpha_max": 5.0,
            "ekf_input": "commanded",
            **_DISTURBANCE_EKF_SIM,
        },
        "paper-real": {
            **_MORIN_REAL,
            "alpha_min": 0.1,
            "alpha_max": 5.0,
            "ekf_input": "measured",
            **_DISTURBANCE_EKF_REAL,
        },
    },
}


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
            return f.default_factory  # type: ignore[return-value]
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


def preset_values(controller_name: str, preset: str) -> dict[str, Any]:
    """Copy of the flat preset dictionary.

    Raises:
        InvalidParameter: for an unknown controller or preset.
    """
    check_choice("controller", controller_name, PRESETS.keys())
    check_choice("preset", preset, PRESET_NAMES)
    return dict(PRESETS[controller_name][preset])
