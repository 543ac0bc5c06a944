"""Path-following controllers of the paper (Morin, HBZ, ADRC) and their EKFs, selected by name.

``make("hbz", preset="paper-sim", overrides={"k2": 50.0, "ekf_q_icr_std_m": 0.05})`` builds a controller from a named
preset of Appendix A (:mod:`.presets`) with flat overrides; :func:`parameter_names` lists the valid keys.
This package never imports mujoco, rerun or tracksim.
"""

from __future__ import annotations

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
    check_real,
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
        gauge_m: Track gauge [m] used for the ideal track split and the EKFs' initial ICRs.

    Raises:
        InvalidParameter: unknown controller, preset or key, or an out-of-range value; the message names the key, the
            value and the valid choices or range.
    """
    params = make_params(name, preset, overrides)
    check_real("gauge_m", gauge_m, 0.0, None, low_open=True)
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
    "parameter_names",
]
