"""Many vehicles per process: N independent MuJoCo plants stepped together on a pool of threads.

Each vehicle is a whole :class:`tracksim.physics.mujoco_plant.MujocoPlant` (its own compiled model and data, its own
terrain state where the soil deforms, its own drive and seeds): nothing is shared between them, so a vehicle's
trajectory is bit for bit the one it has when stepped alone, whatever N and the number of threads. What is shared
is the process: ``mujoco.mj_step`` releases the GIL while it runs (measured: a Python loop in another thread keeps
running during a long ``mj_step``), so the MuJoCo work of different vehicles runs in parallel on the threads while
their Python parts (the compiled terrain layer's call, the drive, the checks) take turns on the GIL. The terrain
layer is one C call per period and vehicle (``tracksim/physics/_terrain_layer_kernel.c``, about 2 µs), so it is
not vectorised across vehicles: that would save at most those 2 µs per vehicle and period.

``BatchPlant.step`` is the lock-step form (every vehicle one control period, e.g. a vectorised environment or the
throughput benchmark ``bench/throughput.py``); independent closed-loop runs use the same mechanism without lock
step through ``tracksim.execution.pool.run_parallel(threads=…)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import numpy.typing as npt

from tracksim.core.plant import PlantDiverged, PlantState
from tracksim.physics.mujoco_plant import MujocoPlant


class BatchPlant:
    """N plants stepped together (see module docstring).

    Args:
        plants: The vehicles (distinct plant objects).
        threads: Threads stepping them (1: one after another in the calling thread).
    """

    def __init__(self, plants: Sequence[MujocoPlant], threads: int = 1) -> None:
        if len({id(p) for p in plants}) != len(plants) or not plants:
            raise ValueError("plants: expected one or more distinct plants")
        if threads < 1:
            raise ValueError(f"threads: {threads!r} must be >= 1")
        self.plants = list(plants)
        self.threads = min(int(threads), len(self.plants))
        self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="batch-plant") if self.threads > 1 else None

    def __len__(self) -> int:
        return len(self.plants)

    def close(self) -> None:
        """Stop the threads (the plants stay usable one at a time)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __enter__(self) -> BatchPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def reset(self, poses: npt.ArrayLike) -> list[PlantState]:
        """Reset vehicle i to ``poses[i]`` = (x [m], y [m], yaw [rad]); returns their states."""
        poses = np.asarray(poses, dtype=float).reshape(len(self.plants), 3)
        return self._map(lambda i: self.plants[i].reset(poses[i]))

    def step(self, commands: npt.ArrayLike, duration_s: float) -> tuple[list[PlantState | None], list[str | None]]:
        """Hold belt-speed commands ``commands[i]`` = (v_L, v_R) [m/s] on vehicle i for ``duration_s`` [s].

        Returns (states, errors): a vehicle whose plant diverged has state None and the reason in ``errors`` (the
        others go on); the rest have error None.
        """
        commands = np.asarray(commands, dtype=float).reshape(len(self.plants), 2)

        def one(i: int) -> tuple[PlantState | None, str | None]:
            try:
                return self.plants[i].step(float(commands[i, 0]), float(commands[i, 1]), duration_s), None
            except PlantDiverged as exc:
                return None, str(exc)

        out = self._map(one)
        return [s for s, _ in out], [e for _, e in out]

    def _map(self, function):
        indices = range(len(self.plants))
        if self._pool is None:
            return [function(i) for i in indices]
        return list(self._pool.map(function, indices))
