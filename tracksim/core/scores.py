"""How well a simulated distribution predicts an observed value: band, coverage, PIT, CRPS and sharpness.

A simulation is run N times (replications); each gives one value of a metric (say a controller's cross-track mRMS).
The observed value (a field trial's) is then judged against that sample:

* **band**: the 5–95 % percentiles of the sample (linear interpolation, ``numpy.percentile``); *covered* when the
  observation lies inside it. Coverage alone rewards spread: a wide band covers anything.
* **PIT** (probability integral transform): the observation's percentile in the sample, mid-rank for ties,
  in [0, 1]. For a calibrated prediction, PITs over many cells are uniform (Gneiting, Balabdaoui & Raftery 2007).
* **CRPS** (continuous ranked probability score; Matheson & Winkler 1976, Gneiting & Raftery 2007):
  CRPS(F, y) = E|X − y| − ½ E|X − X'| for X, X' drawn from the sample, in the metric's unit; lower is better, and it
  rewards a prediction that is both sharp and right. Computed by ``scoringrules.crps_ensemble`` (the ensemble
  estimator over all pairs), not by hand.
* **sharpness**: the band's width, in the metric's unit.

The empirical band of N draws is an order statistic: the range [x₍₁₎, x₍N₎] of N draws covers a new draw with
probability (N − 1)/(N + 1), so below :data:`MIN_REPLICATIONS_FOR_BAND` (N = 19) even the whole range covers less than
the 90 % the 5–95 % band claims: the band is then the range of a handful of numbers and says little.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["BAND_PERCENTILES", "MIN_REPLICATIONS_FOR_BAND", "Score", "band", "crps", "pit", "score"]

#: The band's percentiles [%].
BAND_PERCENTILES = (5.0, 95.0)


def _min_replications(coverage: float) -> int:
    """Smallest N whose full range [x₍₁₎, x₍N₎] covers a new draw with probability ≥ ``coverage``."""
    return math.ceil(2.0 / (1.0 - coverage) - 1.0 - 1e-9)


#: Fewest replications for which a 5–95 % band is more than the range of the sample (see the module docstring).
MIN_REPLICATIONS_FOR_BAND = _min_replications((BAND_PERCENTILES[1] - BAND_PERCENTILES[0]) / 100.0)


def _finite(sample: Sequence[float] | npt.ArrayLike) -> npt.NDArray[np.float64]:
    values = np.asarray(sample, dtype=float).ravel()
    return values[np.isfinite(values)]


def band(sample: Sequence[float] | npt.ArrayLike) -> tuple[float, float]:
    """The 5–95 % percentiles of the finite values of ``sample`` (NaN, NaN if there are none)."""
    values = _finite(sample)
    if len(values) == 0:
        return math.nan, math.nan
    low, high = np.percentile(values, BAND_PERCENTILES)
    return float(low), float(high)


def pit(sample: Sequence[float] | npt.ArrayLike, observed: float) -> float:
    """The observation's mid-rank percentile in ``sample``: (#below + ½ #equal) / N, in [0, 1]; NaN without data."""
    values = _finite(sample)
    if len(values) == 0 or not math.isfinite(observed):
        return math.nan
    below = float(np.count_nonzero(values < observed))
    equal = float(np.count_nonzero(values == observed))
    return (below + 0.5 * equal) / len(values)


def crps(sample: Sequence[float] | npt.ArrayLike, observed: float) -> float:
    """CRPS of the sample's empirical distribution at the observation [the metric's unit]; NaN without data."""
    values = _finite(sample)
    if len(values) == 0 or not math.isfinite(observed):
        return math.nan
    import scoringrules

    return float(scoringrules.crps_ensemble(float(observed), values))


@dataclass(frozen=True)
class Score:
    """One observation judged against one simulated sample.

    Attributes:
        observed: The observed value.
        samples: Finite simulated values used.
        median: The sample's median.
        band_low, band_high: The 5–95 % band.
        covered: Whether ``band_low ≤ observed ≤ band_high``.
        pit: The observation's percentile in the sample, in [0, 1].
        crps: The CRPS [the metric's unit].
        sharpness: ``band_high − band_low`` [the metric's unit].
        band_meaningful: Whether ``samples ≥ MIN_REPLICATIONS_FOR_BAND``.
    """

    observed: float
    samples: int
    median: float
    band_low: float
    band_high: float
    covered: bool
    pit: float
    crps: float
    sharpness: float
    band_meaningful: bool


def score(sample: Sequence[float] | npt.ArrayLike, observed: float) -> Score:
    """Every score of ``observed`` against ``sample`` (module docstring)."""
    values = _finite(sample)
    low, high = band(values)
    return Score(observed=float(observed), samples=len(values),
                 median=float(np.median(values)) if len(values) else math.nan, band_low=low, band_high=high,
                 covered=bool(low <= observed <= high), pit=pit(values, observed), crps=crps(values, observed),
                 sharpness=high - low, band_meaningful=len(values) >= MIN_REPLICATIONS_FOR_BAND)
