"""Per-run random seeds from one scenario seed.

Every run of a cell gets its own integer seed drawn from ``np.random.SeedSequence(root_seed).spawn(n)``, so runs
are independent, the whole set is reproducible from the root seed, and any single run can be replayed from the
seed recorded in its results.
"""

from __future__ import annotations

import numpy as np


def run_seeds(root_seed: int, n_runs: int) -> list[int]:
    """``n_runs`` independent 32-bit seeds derived from ``root_seed``."""
    return [int(child.generate_state(1)[0]) for child in np.random.SeedSequence(root_seed).spawn(n_runs)]


def run_rng(run_seed: int) -> np.random.Generator:
    """The generator of one run."""
    return np.random.default_rng(run_seed)
