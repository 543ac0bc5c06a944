"""Run independent tasks on every core (a process pool) or on a Ray cluster, yielding results as they finish.

One function serves ``tracksim run`` (its controllers × runs) and ``tracksim sweep`` (cells × controllers × seeds).
A task is a picklable description (a declarative scenario, a controller name, a seed index); the heavy objects
(terrain, MuJoCo model, controller, sensor) are built from it inside the worker, never pickled. A task's result
depends only on the task, so the order in which workers finish changes nothing but the order of arrival.

Backends:
    ``local`` with 1 worker: in this process, in order (no pool, as a plain loop).
    ``local`` with N > 1: ``concurrent.futures.ProcessPoolExecutor``, its workers started once for all the tasks.
        On Linux, from a parent whose only Python thread is the main one and that holds nothing a child must not
        inherit (``fork_ok``), the workers are forked: they start with every module the parent imported
        (numpy, MuJoCo, dm_control, tracksim: about 2 s of CPU per worker otherwise, as long as several short
        runs) and in about a millisecond. Otherwise (other Python threads, an open Rerun recording, no ``fork``)
        they come from a ``forkserver`` that imports those modules once before forking them (:data:`PRELOAD`;
        ``spawn`` where there is no forkserver). The native thread pools present after the imports (OpenBLAS,
        Arrow) re-initialise themselves in a forked child (``pthread_atfork``). Workers ignore SIGINT; Ctrl-C in
        the parent stops them and cancels what has not started.
    ``threads`` > 1 (``local``): each process runs that many tasks at once on threads (``mujoco.mj_step`` releases
        the GIL, so their MuJoCo work runs in parallel while their Python parts take turns;
        ``tracksim/physics/batch_plant.py``): with 1 worker in this process, with N workers each pool job is a
        batch of ``threads`` tasks. Results are those of the tasks run alone (nothing is shared between runs).
    ``ray``: each task is a Ray task (``ray.init(num_cpus=N)`` on this machine, or ``ray.init(address=ADDR)`` for an
        existing cluster). Ray is the optional extra ``tracksim[ray]``.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

__all__ = ["BACKENDS", "PRELOAD", "BackendError", "default_workers", "progress_bar", "run_parallel", "start_method"]

BACKENDS = ("local", "ray")
#: Modules a forkserver imports once before it forks the workers (what every run task needs).
PRELOAD = ("numpy", "mujoco", "dm_control.mjcf", "tracksim_controllers", "tracksim.core.sim",
           "tracksim.physics.mujoco_plant", "tracksim.execution.runner", "tracksim.execution.sweep")


class BackendError(RuntimeError):
    """A backend cannot be used here (Ray not installed, or the cluster cannot be reached)."""


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def progress_bar(**options: Any) -> Any:
    """A ``tqdm`` bar (``options`` as tqdm's) without tqdm's monitor thread, which would make the pool started
    after it fall back from ``fork`` (the bar refreshes on every update anyway)."""
    from tqdm import tqdm

    class _Bar(tqdm):
        monitor_interval = 0

    return _Bar(**options)


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_parallel(function: Callable[[Any], Any], tasks: Sequence[Any], *, workers: int = 1,
                 backend: str = "local", address: str | None = None,
                 fork_ok: bool = True, threads: int = 1) -> Iterator[tuple[int, Any]]:
    """Yield ``(i, function(tasks[i]))`` for every task, each as soon as it finishes (in any order).

    Args:
        function: A module-level (picklable) function of one task.
        tasks: Picklable tasks.
        workers: Processes (local) or CPUs of the local Ray instance; 1 runs locally in this process.
        backend: ``"local"`` or ``"ray"``.
        address: Address of an existing Ray cluster (``ray`` only); None starts a local one.
        fork_ok: False if this process holds state a forked worker must not inherit (an open Rerun recording and
            its native threads): the local pool then uses a forkserver.
        threads: Tasks each local process runs at once on threads (module docstring); 1: one at a time.

    Raises:
        BackendError: ``ray`` is not installed or cannot start or connect.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend: {backend!r} must be one of {', '.join(BACKENDS)}")
    if workers < 1:
        raise ValueError(f"workers: {workers!r} must be ≥ 1")
    if threads < 1:
        raise ValueError(f"threads: {threads!r} must be ≥ 1")
    if backend == "ray":
        yield from _run_ray(function, tasks, workers, address)
    elif threads > 1 and len(tasks) > 1:
        yield from _run_batched(function, tasks, workers, threads, fork_ok)
    elif workers == 1 or len(tasks) <= 1:
        for i, task in enumerate(tasks):
            yield i, function(task)
    else:
        yield from _run_pool(function, tasks, workers, fork_ok)


def _run_threads(function: Callable[[Any], Any], tasks: Sequence[Any], threads: int) -> Iterator[tuple[int, Any]]:
    """``(i, function(tasks[i]))`` from a pool of ``threads`` threads in this process, as each finishes."""
    from concurrent.futures import ThreadPoolExecutor

    executor = ThreadPoolExecutor(max_workers=min(threads, len(tasks)), thread_name_prefix="tracksim-run")
    try:
        yield from _as_completed(executor, function, tasks)
    finally:
        # Whatever has not started is cancelled; a run under way finishes (a thread cannot be stopped).
        executor.shutdown(wait=True, cancel_futures=True)


def _as_completed(executor: Any, function: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[tuple[int, Any]]:
    """``(i, function(tasks[i]))`` from ``executor`` (a thread or process pool), as each finishes."""
    from concurrent.futures import FIRST_COMPLETED, wait

    pending = {executor.submit(function, task): i for i, task in enumerate(tasks)}
    while pending:
        done, _ = wait(pending, return_when=FIRST_COMPLETED)
        for future in done:
            yield pending.pop(future), future.result()


def _run_batch(job: tuple[Callable[[Any], Any], Sequence[Any], int]) -> list[Any]:
    """A pool job: the batch's tasks on threads in one worker, results in task order."""
    function, tasks, threads = job
    results: list[Any] = [None] * len(tasks)
    for i, result in _run_threads(function, tasks, threads):
        results[i] = result
    return results


def _run_batched(function: Callable[[Any], Any], tasks: Sequence[Any], workers: int, threads: int,
                 fork_ok: bool) -> Iterator[tuple[int, Any]]:
    if workers == 1:
        yield from _run_threads(function, tasks, threads)
        return
    starts = range(0, len(tasks), threads)
    jobs = [(function, tasks[i:i + threads], threads) for i in starts]
    for j, results in _run_pool(_run_batch, jobs, workers, fork_ok):
        for k, result in enumerate(results):
            yield starts[j] + k, result


def start_method(fork_ok: bool = True) -> str:
    """The local pool's start method: ``fork`` where it is safe (see the module docstring), else ``forkserver``
    (``spawn`` where there is none)."""
    methods = multiprocessing.get_all_start_methods()
    if fork_ok and sys.platform == "linux" and "fork" in methods and threading.active_count() == 1:
        return "fork"
    return "forkserver" if "forkserver" in methods else "spawn"


def _run_pool(function: Callable[[Any], Any], tasks: Sequence[Any], workers: int,
              fork_ok: bool) -> Iterator[tuple[int, Any]]:
    from concurrent.futures import ProcessPoolExecutor

    method = start_method(fork_ok)
    context = multiprocessing.get_context(method)
    if method == "forkserver":
        context.set_forkserver_preload(list(PRELOAD))
    executor = ProcessPoolExecutor(max_workers=min(workers, len(tasks)), initializer=_ignore_sigint,
                                   mp_context=context)
    try:
        yield from _as_completed(executor, function, tasks)
    except BaseException:
        # Ctrl-C, an error or the consumer stopping early: the runs under way are abandoned (their results would be
        # thrown away), so the workers are stopped rather than waited for.
        processes = getattr(executor, "_processes", None) or {}
        for process in list(processes.values()):
            process.terminate()
        executor.shutdown(wait=False, cancel_futures=True)
        raise
    executor.shutdown(wait=True)


def _run_ray(function: Callable[[Any], Any], tasks: Sequence[Any], workers: int,
             address: str | None) -> Iterator[tuple[int, Any]]:
    try:
        import ray
    except ImportError:
        raise BackendError("the ray backend needs the optional extra: pip install 'tracksim[ray]'") from None
    started_here = False
    if not ray.is_initialized():
        try:
            if address:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
            else:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        except Exception as exc:  # ConnectionError, RuntimeError, ValueError: all mean "no cluster here"
            where = f"the Ray cluster at {address}" if address else "a local Ray instance"
            raise BackendError(f"cannot start or reach {where}: {' '.join(str(exc).split())}") from None
        started_here = True
    pending: dict[Any, int] = {}
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(function)
        pending = {remote.remote(task): i for i, task in enumerate(tasks)}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)
    finally:
        for ref in pending:  # left only when the consumer stopped early or was interrupted
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()
