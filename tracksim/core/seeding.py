"""Per-run random seeds from one scenario seed, and one independent stream per source of randomness.

Every run of a cell gets its own integer seed drawn from ``np.random.SeedSequence(root_seed).spawn(n)``, so runs
are independent, the whole set is reproducible from the root seed, and any single run can be replayed from the
seed recorded in its results. Child i of the spawn is ``SeedSequence(root_seed, spawn_key=(i,))``, so run i's seed
depends only on (root seed, i): not on the number of runs, nor on which process runs it or when.

Each source of field variability (``tracksim.core.sensors``, ``tracksim.physics.drive``, ``tracksim.physics.terrain``)
draws from its own child of a seed, :func:`source_rng`, keyed by the source's name in :data:`SOURCE_SPAWN_KEYS`.
Switching one source on or off therefore leaves the random numbers of every other source unchanged (common random
numbers across an ablation), and a source that is off draws nothing.
"""

from __future__ import annotations

import numpy as np

#: Spawn key of each variability source's stream (disjoint from the run indices 0 … k−1 of :func:`run_seeds`, the
#: start-pose key 1 and the terrain key 2**20 of ``tracksim.execution.runner``).
SOURCE_SPAWN_KEYS: dict[str, int] = {
    "nav-errors": 2**20 + 1,
    "drive-errors": 2**20 + 2,
    "soil-field": 2**20 + 3,
    "roughness": 2**20 + 4,
}


def run_seeds(root_seed: int, n_runs: int) -> list[int]:
    """``n_runs`` independent 32-bit seeds derived from ``root_seed``."""
    return [run_seed(root_seed, i) for i in range(n_runs)]


def run_seed(root_seed: int, run_index: int) -> int:
    """The seed of run ``run_index`` (= ``run_seeds(root_seed, n)[run_index]`` for any n > run_index)."""
    child = np.random.SeedSequence(root_seed, spawn_key=(run_index,))
    return int(child.generate_state(1)[0])


def run_rng(run_seed: int) -> np.random.Generator:
    """The generator of one run."""
    return np.random.default_rng(run_seed)


def source_rng(seed: int, source: str) -> np.random.Generator:
    """The generator of variability source ``source`` (a key of :data:`SOURCE_SPAWN_KEYS`) under ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(SOURCE_SPAWN_KEYS[source],)))
