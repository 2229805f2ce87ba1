"""Fitting independent candidates on several cores.

The candidates' compiled laws release the GIL, but their Python glue (lmfit's parameter
handling, the start, grid and annealing stages) does not, so two threads fit five
candidates of a 10-minute record only about 15 % faster than one. Forked worker processes
share the parent's imported modules, loaded compiled functions and caches copy-on-write and
return each result by pickle; they cut the candidate stage by about a third on 2 cores.

A fork is used only where it is safe and useful: on Linux, from a process with no other
Python threads (a fork copies one thread; a lock held by another one would stay locked)
that was not itself started by multiprocessing (the workers of ``ptoid batch``, of dask and
of ``multiprocessing.Pool`` already share out the cores among recordings, and daemonic
ones may not have children). Everywhere else, and with ``PTOID_FORK=0`` in the
environment, the same map runs on threads.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

T = TypeVar("T")

_TASK: Callable[[Any], Any] | None = None


def _call(arg: Any) -> Any:
    assert _TASK is not None
    return _TASK(arg)


def can_fork() -> bool:
    """Whether :func:`parallel_map` forks here (see the module docstring)."""
    return (sys.platform.startswith("linux")
            and os.environ.get("PTOID_FORK", "1") != "0"
            and threading.active_count() == 1
            and threading.current_thread() is threading.main_thread()
            and not mp.current_process().daemon
            and mp.parent_process() is None)


def parallel_map(fn: Callable[[T], Any], items: Sequence[T], workers: int) -> list[Any]:
    """``[fn(x) for x in items]`` on ``workers`` forked processes, or threads where a fork
    is not safe (:func:`can_fork`); results in the order of ``items``.

    ``fn`` may be a closure (the forked children inherit it); its results must pickle.
    An exception raised by ``fn`` is raised here.
    """
    global _TASK
    n = max(1, min(workers, len(items)))
    if n == 1:
        return [fn(x) for x in items]
    if not can_fork():
        with ThreadPoolExecutor(n) as pool:
            return list(pool.map(fn, items))
    sys.stdout.flush()
    sys.stderr.flush()
    _TASK = fn
    try:
        with mp.get_context("fork").Pool(n) as pool:
            return pool.map(_call, items, chunksize=1)
    finally:
        _TASK = None
