"""Seeds (``tracksim.core.seeding``): each run's seed depends only on (root seed, run index), runs and variability
sources get distinct, reproducible streams, and the source keys do not collide with the other spawn keys."""

from __future__ import annotations

import numpy as np
import pytest

from tracksim.core.seeding import SOURCE_SPAWN_KEYS, run_rng, run_seed, run_seeds, source_rng
from tracksim.execution import runner
from tracksim.scenario import schema


def test_run_seeds_are_the_spawned_children_of_the_root_seed() -> None:
    """The documented derivation: child i of ``SeedSequence(root).spawn(n)``, whatever n."""
    for root in (0, 7, 2**62 + 5):
        children = np.random.SeedSequence(root).spawn(6)
        assert run_seeds(root, 6) == [int(c.generate_state(1)[0]) for c in children]
        assert run_seeds(root, 3) == run_seeds(root, 6)[:3]
        assert run_seed(root, 4) == run_seeds(root, 6)[4]


def test_run_seeds_differ_between_runs_and_between_roots() -> None:
    seeds = run_seeds(0, schema.MAX_RUNS)
    assert len(set(seeds)) == len(seeds)
    assert not set(run_seeds(1, 50)) & set(run_seeds(0, 50))


def test_runs_draw_independent_reproducible_streams() -> None:
    draws = np.array([run_rng(seed).standard_normal(2000) for seed in run_seeds(3, 20)])
    assert np.array_equal(draws[5], run_rng(run_seed(3, 5)).standard_normal(2000))
    correlation = np.corrcoef(draws)[np.triu_indices(len(draws), k=1)]
    assert np.abs(correlation).max() < 0.1  # 4.5 standard errors of r = 0 at n = 2000


def test_source_streams_are_distinct_reproducible_and_do_not_reuse_other_spawn_keys() -> None:
    first = {name: tuple(source_rng(7, name).random(3)) for name in SOURCE_SPAWN_KEYS}
    assert len(set(first.values())) == len(first)
    assert all(tuple(source_rng(7, name).random(3)) == value for name, value in first.items())
    assert first["drive-errors"] != tuple(source_rng(8, "drive-errors").random(3))
    keys = set(SOURCE_SPAWN_KEYS.values())
    assert len(keys) == len(SOURCE_SPAWN_KEYS)
    assert min(keys) >= schema.MAX_RUNS  # never a run index
    assert runner.TERRAIN_SPAWN_KEY not in keys and runner._INITIAL_SPAWN_KEY not in keys
    with pytest.raises(KeyError):
        source_rng(7, "no-such-source")
