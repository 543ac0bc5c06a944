"""Analysis of a run's ground truth: the track ICRs that explain the motion, and each track's longitudinal slip.

**ICRs** (paper eq. 1 inverted; Martínez et al. 2005): with the true body twist (v_x, v_y, ω) and the actual belt
speeds (v_L, v_R), every sample satisfies

    v_x − v_L = y_L ω,    v_x − v_R = y_R ω,    −v_y = x_c ω,

so the ICRs are the slopes of the residuals r = (v_x − v_L, v_x − v_R, −v_y) against ω. :func:`icr_fit` estimates
them by least squares over the samples j of a window: y = Σ ω_j r_j / Σ ω_j², which weighs the samples by ω², so a
moment of near-zero ω does not blow the fit up; a window of one sample is the per-sample quotient y = r/ω (the
``icr_fit_*`` columns of a run, :mod:`tracksim.core.sim`), undefined (NaN) where |ω| is small. The same relations
are :func:`tracksim_controllers.conventions.icr_from_twist` for one state.

**Slip** (Wong, *Theory of Ground Vehicles*, ch. 2): s = (v_belt − v_ground)/v_belt with v_ground = v_x ∓ ω·L/2
the true ground speed at the track's centreline (left −, right +; L the gauge): s > 0 when the belt runs faster
than the ground passes (traction), s < 0 when slower (braking, or dragged along).

The functions take any mapping of column names to arrays (a :class:`tracksim.core.trajectory.Trajectory` or the
columns being assembled), in SI units.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import numpy.typing as npt

__all__ = ["ICR_COLUMNS", "ICR_FIT_MIN_OMEGA_RADPS", "ICR_FIT_WINDOW_S", "SAMPLE_FIT_MIN_OMEGA_RADPS", "icr_fit",
           "icr_per_sample", "track_slip"]

FloatArray = npt.NDArray[np.float64]


class Columns(Protocol):
    """Named columns of samples (a :class:`tracksim.core.trajectory.Trajectory`, or a dict of arrays)."""

    def __getitem__(self, name: str, /) -> npt.ArrayLike: ...

    def __contains__(self, name: str, /) -> bool: ...

#: The ICRs a fit returns, in order: y_L, y_R, x_c [m].
ICR_COLUMNS = ("icr_y_left_m", "icr_y_right_m", "icr_x_c_m")
#: |ω| [rad/s] below which the per-sample ICRs are undefined (NaN).
SAMPLE_FIT_MIN_OMEGA_RADPS = 0.05
#: Window of the least-squares ICR fit [s].
ICR_FIT_WINDOW_S = 3.0
#: RMS ω [rad/s] over the fit window below which the windowed ICRs are not observable (NaN): on a straight the
#: ICRs do not show in the motion, and the fit divides speed differences by ω (at 0.1 rad/s, 1 cm/s becomes 0.1 m).
ICR_FIT_MIN_OMEGA_RADPS = 0.1
_TWIST_COLUMNS = ("v_x_mps", "v_y_mps", "omega_radps", "belt_v_left_mps", "belt_v_right_mps")


def _column(columns: Columns, name: str) -> FloatArray:
    return np.asarray(columns[name], dtype=np.float64)


def _omega_and_residuals(columns: Columns) -> tuple[FloatArray, tuple[FloatArray, FloatArray, FloatArray]]:
    """ω and the residuals (v_x − v_L, v_x − v_R, −v_y) whose slopes against ω are (y_L, y_R, x_c) (eq. 1)."""
    v_x = _column(columns, "v_x_mps")
    residuals = (v_x - _column(columns, "belt_v_left_mps"), v_x - _column(columns, "belt_v_right_mps"),
                 -_column(columns, "v_y_mps"))
    return _column(columns, "omega_radps"), residuals


def icr_per_sample(columns: Columns, min_omega_radps: float = SAMPLE_FIT_MIN_OMEGA_RADPS
                   ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ICRs (y_L, y_R, x_c) [m] of every sample, r/ω (module docstring); NaN where |ω| < ``min_omega_radps``."""
    omega, residuals = _omega_and_residuals(columns)
    undefined = ~(np.abs(omega) >= min_omega_radps)
    fits = []
    for residual in residuals:
        with np.errstate(divide="ignore", invalid="ignore"):
            fit = residual / omega
        fit[undefined] = np.nan
        fits.append(fit)
    return fits[0], fits[1], fits[2]


def icr_fit(columns: Columns, window_s: float = ICR_FIT_WINDOW_S,
            min_rms_omega_radps: float = ICR_FIT_MIN_OMEGA_RADPS) -> dict[str, FloatArray]:
    """ICRs fitted by least squares over a window of ``window_s`` [s] centred on each sample (module docstring).

    Not observable (NaN): the window's RMS ω is below ``min_rms_omega_radps`` [rad/s] or the window reaches past
    the run's ends.

    Returns:
        ``{"icr_y_left_m", "icr_y_right_m", "icr_x_c_m"}`` arrays (:data:`ICR_COLUMNS`), or {} if ``columns``
        lacks the time, twist or belt-speed columns or has fewer than three samples.
    """
    if not all(c in columns for c in ("time_s", *_TWIST_COLUMNS)) or len(_column(columns, "time_s")) < 3:
        return {}
    t = _column(columns, "time_s")
    omega, residuals = _omega_and_residuals(columns)
    dt = float(np.median(np.diff(t)))
    half = max(1, int(round(0.5 * window_s / dt))) if dt > 0 else 1
    kernel = np.ones(2 * half + 1)

    def window_sum(values: FloatArray) -> FloatArray:
        out = np.full(len(values), np.nan)
        if len(values) >= len(kernel):  # else no window fits in the run
            out[half:len(values) - half] = np.convolve(np.nan_to_num(values), kernel, mode="valid")
        return out

    w = window_sum(omega**2)
    with np.errstate(divide="ignore", invalid="ignore"):
        observable = w / (2 * half + 1) >= min_rms_omega_radps**2
        fits = {name: window_sum(omega * residual) / w for name, residual in zip(ICR_COLUMNS, residuals, strict=True)}
    for values in fits.values():
        values[~observable] = np.nan
    return fits


def track_slip(columns: Columns, gauge_m: float, min_belt_speed_mps: float = 0.05) -> tuple[FloatArray, FloatArray]:
    """Longitudinal slip of each track, s = (v_belt − v_ground)/v_belt [-] (module docstring); NaN where
    |v_belt| < ``min_belt_speed_mps`` [m/s]. ``gauge_m``: track gauge L [m]."""
    v_x, omega = _column(columns, "v_x_mps"), _column(columns, "omega_radps")
    out = []
    for belt, sign in ((_column(columns, "belt_v_left_mps"), -1.0), (_column(columns, "belt_v_right_mps"), 1.0)):
        ground = v_x + sign * omega * 0.5 * gauge_m
        with np.errstate(divide="ignore", invalid="ignore"):
            slip = (belt - ground) / belt
        slip[~(np.abs(belt) >= min_belt_speed_mps)] = np.nan
        out.append(slip)
    return out[0], out[1]
