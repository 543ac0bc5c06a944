"""The scores of an observation against a simulated sample (tracksim.core.scores), against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracksim.core import scores


def test_crps_of_an_ensemble_is_the_energy_form() -> None:
    """CRPS = E|X − y| − ½ E|X − X'| over all pairs (the ensemble's own distribution)."""
    x = np.array([0.1, 0.2, 0.3, 0.5])
    y = 0.25
    expected = np.mean(np.abs(x - y)) - 0.5 * np.mean(np.abs(x[:, None] - x[None, :]))
    assert scores.crps(x, y) == pytest.approx(expected, rel=1e-12)


def test_crps_of_one_point_is_the_absolute_error_and_rewards_sharpness() -> None:
    assert scores.crps([2.0], 3.5) == pytest.approx(1.5)
    rng = np.random.default_rng(0)
    sharp, vague = rng.normal(0.0, 0.1, 4000), rng.normal(0.0, 1.0, 4000)
    assert scores.crps(sharp, 0.0) < scores.crps(vague, 0.0)
    # A normal N(0, σ) at its mean: CRPS = σ (√2 − 1)/√π (Gneiting & Raftery 2007, eq. 21 at y = μ).
    assert scores.crps(vague, 0.0) == pytest.approx((math.sqrt(2.0) - 1.0) / math.sqrt(math.pi), rel=0.05)


def test_pit_is_the_mid_rank() -> None:
    sample = [1.0, 2.0, 3.0, 4.0]
    assert scores.pit(sample, 0.5) == 0.0
    assert scores.pit(sample, 9.0) == 1.0
    assert scores.pit(sample, 2.5) == 0.5
    assert scores.pit(sample, 2.0) == pytest.approx(1.5 / 4)
    assert math.isnan(scores.pit([], 1.0))


def test_band_and_coverage() -> None:
    sample = np.arange(101.0)
    s = scores.score(sample, 50.0)
    assert (s.band_low, s.band_high) == (5.0, 95.0)
    assert s.covered and s.sharpness == 90.0 and s.median == 50.0 and s.band_meaningful
    assert not scores.score(sample, 97.0).covered
    assert scores.score([np.nan, 1.0, 2.0], 1.5).samples == 2


def test_fewest_replications_for_a_band() -> None:
    """Below N = 19 the whole range of N draws covers a new draw with probability (N − 1)/(N + 1) < 0.9."""
    n = scores.MIN_REPLICATIONS_FOR_BAND
    assert n == 19
    assert (n - 1) / (n + 1) >= 0.9 > (n - 2) / n
    assert not scores.score(np.arange(n - 1.0), 1.0).band_meaningful
    # Monte Carlo: the range of 10 draws covers an 11th with probability 9/11, not 0.9.
    rng = np.random.default_rng(1)
    draws = rng.normal(size=(20000, 11))
    inside = (draws[:, 10] >= draws[:, :10].min(axis=1)) & (draws[:, 10] <= draws[:, :10].max(axis=1))
    assert inside.mean() == pytest.approx(9 / 11, abs=0.01)
