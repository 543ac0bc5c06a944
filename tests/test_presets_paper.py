"""Every value of the ``paper-sim`` and ``paper-real`` presets against the paper's Appendix A (Tables 6–9), and the
filters built from them against the tables' matrices.

The tables are transcribed once below, in the paper's notation (matrix diagonals, 1-based index ranges). Preset
values the paper does not give (speeds, limits, EKF input, α clamps) are listed separately as documented choices,
so that every key of every preset is read by a test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import tracksim_controllers as controllers
from tracksim_controllers.disturbance_ekf import DisturbanceEkf
from tracksim_controllers.icr_ekf import IcrEkf
from tracksim_controllers.presets import preset_values

PI = math.pi

# Table 6 (Morin), Table 7 (HBZ): gains as printed.
TABLE6 = {"paper-sim": {"k1": 1.0, "k2": 5.0, "k3": 4.0}, "paper-real": {"k1": 0.0, "k2": 0.1, "k3": 0.7}}
TABLE7 = {
    "paper-sim": {"k1": 1.0, "k2": 100.0, "sigma": 1.0, "theta_a_rad": PI / 4, "max_track_speed_mps": 5.0,
                  "epsilon": 0.15, "alpha_left": 1.0, "alpha_right": 1.0},
    "paper-real": {"k1": 1.0, "k2": 1.2, "sigma": 1.0, "theta_a_rad": PI / 4, "max_track_speed_mps": 1.0,
                   "epsilon": 0.5, "alpha_left": 1.0, "alpha_right": 1.0},
}
# Table 8 (ICR EKF, 6 states) and Table 9 (disturbance EKF, 15 states): standard deviations on the diagonals of
# R, P̂0 and Q, as (first index, last index, σ) with the paper's 1-based indices.
TABLE8 = {
    "paper-sim": {"R": [(1, 2, 0.01), (3, 3, PI / 180)],
                  "P0": [(1, 2, 0.01), (3, 3, PI / 180), (4, 6, 0.01)],
                  "Q": [(1, 2, 0.1), (3, 3, 5 * PI / 180), (4, 6, 0.1)]},
    "paper-real": {"R": [(1, 2, 0.01), (3, 3, PI / 180)],
                   "P0": [(1, 2, 1.0), (3, 3, PI / 2), (4, 6, 0.1)],
                   "Q": [(1, 2, 0.5), (3, 3, 15 * PI / 180), (4, 6, 0.01)]},
}
TABLE9 = {
    "paper-sim": {"R": [(1, 2, 0.01), (3, 3, PI / 180)],
                  "P0": [(1, 2, 0.01), (3, 3, PI / 180), (4, 15, 0.1)],
                  "Q": [(1, 2, 0.1), (3, 3, 5 * PI / 180), (4, 15, 0.1)]},
    "paper-real": {"R": [(1, 2, 0.01), (3, 3, PI / 180)],
                   "P0": [(1, 2, 1.0), (3, 3, PI / 2), (4, 5, 0.1), (6, 6, 0.2), (7, 15, 0.01)],
                   "Q": [(1, 2, 0.5), (3, 3, 5 * PI / 180), (4, 5, 0.01), (6, 6, 5 * PI / 180), (7, 15, 0.01)]},
}

# Values the paper leaves open (the controllers/presets.py docstring says why each was chosen).
CHOICES = {
    ("morin", "paper-sim"): {"reference_speed_mps": 5.0, "reference": "closest", "max_speed_mps": 50.0,
                             "max_yaw_rate_radps": 50.0},
    ("morin", "paper-real"): {"reference_speed_mps": 1.0, "reference": "closest", "max_speed_mps": 3.0,
                              "max_yaw_rate_radps": 1.5},
    ("hbz", "paper-sim"): {"max_speed_mps": 50.0, "max_yaw_rate_radps": 50.0, "ekf_input": "commanded"},
    ("hbz", "paper-real"): {"max_speed_mps": 3.0, "max_yaw_rate_radps": 1.5, "ekf_input": "measured"},
    ("adrc", "paper-sim"): {"reference_speed_mps": 5.0, "reference": "closest", "max_speed_mps": 50.0,
                            "max_yaw_rate_radps": 50.0, "alpha_min": 0.1, "alpha_max": 5.0,
                            "ekf_input": "commanded"},
    ("adrc", "paper-real"): {"reference_speed_mps": 1.0, "reference": "closest", "max_speed_mps": 3.0,
                             "max_yaw_rate_radps": 1.5, "alpha_min": 0.1, "alpha_max": 5.0, "ekf_input": "measured"},
}

#: Flat EKF keys and the (matrix, 1-based index) of the table entry each one sets.
ICR_EKF_KEYS = {
    "ekf_r_position_std_m": ("R", 1), "ekf_r_yaw_std_rad": ("R", 3),
    "ekf_p0_position_std_m": ("P0", 1), "ekf_p0_yaw_std_rad": ("P0", 3), "ekf_p0_icr_std_m": ("P0", 4),
    "ekf_q_position_std_m": ("Q", 1), "ekf_q_yaw_std_rad": ("Q", 3), "ekf_q_icr_std_m": ("Q", 4),
}
DISTURBANCE_EKF_KEYS = {
    "ekf_r_position_std_m": ("R", 1), "ekf_r_yaw_std_rad": ("R", 3),
    "ekf_p0_position_std_m": ("P0", 1), "ekf_p0_yaw_std_rad": ("P0", 3), "ekf_p0_alpha_xy_std": ("P0", 4),
    "ekf_p0_alpha_yaw_std": ("P0", 6), "ekf_p0_beta_std": ("P0", 7), "ekf_p0_rate_std": ("P0", 10),
    "ekf_q_position_std_m": ("Q", 1), "ekf_q_yaw_std_rad": ("Q", 3), "ekf_q_alpha_xy_std": ("Q", 4),
    "ekf_q_alpha_yaw_std": ("Q", 6), "ekf_q_beta_std": ("Q", 7), "ekf_q_rate_std": ("Q", 10),
}
PRESET_CASES = [(c, p) for c in ("morin", "hbz", "adrc") for p in ("paper-sim", "paper-real")]


def diagonal(entries: list[tuple[int, int, float]], size: int) -> np.ndarray:
    """Variances σ² of a diagonal matrix from the table's (first, last, σ) ranges; every index exactly once."""
    out = np.full(size, np.nan)
    for first, last, std in entries:
        assert np.all(np.isnan(out[first - 1:last]))
        out[first - 1:last] = std**2
    assert not np.any(np.isnan(out))
    return out


def table_value(entries: list[tuple[int, int, float]], index: int) -> float:
    (std,) = [s for first, last, s in entries if first <= index <= last]
    return std


def expected_flat(controller: str, preset: str) -> dict[str, object]:
    """The flat preset the paper (and the documented choices) imply."""
    out: dict[str, object] = dict(CHOICES[(controller, preset)])
    gains = {"morin": TABLE6, "adrc": TABLE6, "hbz": TABLE7}[controller][preset]
    out.update(gains)
    if controller != "morin":
        table, keys = (TABLE8, ICR_EKF_KEYS) if controller == "hbz" else (TABLE9, DISTURBANCE_EKF_KEYS)
        for key, (matrix, index) in keys.items():
            out[key] = table_value(table[preset][matrix], index)
    return out


@pytest.mark.parametrize(("controller", "preset"), PRESET_CASES)
def test_every_preset_value_is_the_papers(controller: str, preset: str) -> None:
    expected = expected_flat(controller, preset)
    builtin = controllers.BUILTINS[controller]
    # a preset changes only values the tables (or the documented choices) give; paper-sim is the defaults
    assert set(builtin.presets.get(preset, {})) <= set(expected)
    actual = preset_values(builtin.params, builtin.presets, preset)
    for key, value in expected.items():
        if isinstance(value, float):
            assert actual[key] == pytest.approx(value, rel=1e-12, abs=0.0), key
        else:
            assert actual[key] == value, key


@pytest.mark.parametrize(("controller", "preset"), PRESET_CASES)
def test_built_parameters_carry_every_preset_value(controller: str, preset: str) -> None:
    params = controllers.make_params(controller, preset)
    for key, value in expected_flat(controller, preset).items():
        built = getattr(params, key) if hasattr(params, key) else getattr(params.ekf, key.removeprefix("ekf_"))
        assert built == (pytest.approx(value, rel=1e-12) if isinstance(value, float) else value), key


@pytest.mark.parametrize("preset", ["paper-sim", "paper-real"])
@pytest.mark.parametrize(("controller", "table", "size"), [("hbz", TABLE8, 6), ("adrc", TABLE9, 15)])
def test_filters_hold_the_tables_matrices(controller: str, table: dict, size: int, preset: str) -> None:
    """R, P̂0 and Q_table of the filter built from the preset are the table's diagonal matrices."""
    ekf = controllers.make(controller, preset).ekf
    assert isinstance(ekf, IcrEkf if size == 6 else DisturbanceEkf)
    ekf.initialize((1.0, -2.0, 0.5))
    for name, matrix in (("R", ekf.R), ("P0", ekf.P), ("Q", ekf.q_table)):
        n = matrix.shape[0]
        np.testing.assert_allclose(matrix, np.diag(diagonal(table[preset][name], n)), rtol=1e-12, atol=0.0,
                                   err_msg=name)


@pytest.mark.parametrize("controller", ["morin", "hbz", "adrc"])
def test_dataclass_defaults_are_the_simulation_column(controller: str) -> None:
    """The parameter classes' defaults (used when no preset is named) are ``paper-sim``."""
    params_cls = type(controllers.make_params(controller, "paper-sim"))
    assert params_cls() == controllers.make_params(controller, "paper-sim")


def test_integer_overrides_become_floats_also_where_the_default_is_none() -> None:
    """TOML writes ``2`` as an int: fields defaulting to a float or to None get a float."""
    params = controllers.make_params("hbz", "paper-sim", {"ekf_initial_y_left_m": 2, "k2": 7})
    assert type(params.ekf.initial_y_left_m) is float and type(params.k2) is float
    assert controllers.make_params("hbz", "paper-sim", {"ekf_input": "measured"}).ekf_input == "measured"
