"""Starting the local worker pool early, while this process is still importing.

A ``loky`` worker pays for its imports (scikit-learn, MuJoCo, Numba's cached kernels:
about 3 s of one core) before it runs its first trial. :func:`start_local_workers` starts
joblib's reusable pool in a background thread and has every worker import the trial path,
so that those imports overlap the parent's own instead of following them. The campaign
waits for the start (:func:`wait_for_workers`) before it hands the pool any trial.

This module imports nothing of edgecut's but by name, inside the workers.
"""

from __future__ import annotations

import importlib
import threading

__all__ = ["start_local_workers", "wait_for_workers"]

_WARM_MODULES = ("edgecut.campaign", "edgecut.sim.kernels")
_started: list[threading.Thread] = []


def _warm(index: int) -> int:
    """In a worker: import the trial path; ``index`` keeps each call a task of its own."""
    for name in _WARM_MODULES:
        importlib.import_module(name)
    return index


def _start(workers: int) -> None:
    from joblib import Parallel, delayed

    Parallel(n_jobs=workers, backend="loky", batch_size=1)(
        delayed(_warm)(i) for i in range(workers)
    )


def start_local_workers(workers: int) -> None:
    """Start ``workers`` local ``loky`` processes in the background (no-op for fewer than 2).

    Args:
        workers: The number of processes the coming campaigns will use.
    """
    if not isinstance(workers, int) or workers < 2 or _started:
        return
    thread = threading.Thread(target=_start, args=(workers,), name="edgecut-workers", daemon=True)
    thread.start()
    _started.append(thread)


def wait_for_workers() -> None:
    """Block until a start begun by :func:`start_local_workers` has finished."""
    while _started:
        _started.pop().join()
