"""A second thread for the columns of a compiled simulation, where this process has a core to spare.

A batch of simulations (a bound's two sides, a bracket's trials) runs one compiled C call per column, and a
ctypes call releases the GIL for its whole length, so two threads run two columns on two cores at once.
That pays only where nothing else uses the cores: a pool worker (one of as many processes as cores) or a
Dask worker runs on one thread (:func:`set_column_threads`), as its BLAS does; so does a process told so
by ``BALANCE_OPT_THREADS=1``.

The helper is one ``concurrent.futures.ThreadPoolExecutor`` thread, made on first use and made again in a
forked child (whose copy of it has no thread: an at-fork hook forgets it).
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import threading

__all__ = ["column_threads", "default_column_threads", "set_column_threads", "column_helper", "THREADS_ENV"]

THREADS_ENV = "BALANCE_OPT_THREADS"  # 1: no second thread; 2 (the default where the process may use 2 cores): one

_state: dict = {"threads": None, "helper": None}
_LOCK = threading.Lock()


def default_column_threads() -> int:
    """The threads of this process's batches unless set otherwise.

    Returns
    -------
    int
        1 or 2: :data:`THREADS_ENV` where set (2 for 2 or more, an unreadable value 1), else 2 where this
        process may use two cores or more (its CPU affinity).
    """
    value = os.environ.get(THREADS_ENV, "").strip()
    if value:
        try:
            return 2 if int(value) >= 2 else 1
        except ValueError:
            return 1  # an unreadable setting: the safe choice
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return 2 if cores >= 2 else 1


def column_threads() -> int:
    """The threads a batch of compiled columns may use in this process.

    Returns
    -------
    int
        1 or 2: as :func:`set_column_threads` set it, else :func:`default_column_threads`.
    """
    if _state["threads"] is None:
        _state["threads"] = default_column_threads()
    return _state["threads"]


def set_column_threads(threads: int) -> None:
    """Use ``threads`` for batches of compiled columns from now on in this process.

    Parameters
    ----------
    threads : int
        1 (a pool or Dask worker, one of as many as cores) or 2 (any larger number counts as 2).
    """
    _state["threads"] = 2 if threads >= 2 else 1


def column_helper() -> cf.ThreadPoolExecutor | None:
    """The helper thread.

    Returns
    -------
    concurrent.futures.ThreadPoolExecutor or None
        Its executor (one worker thread, made in this process on first use), or None where a batch runs on
        the calling thread alone (:func:`column_threads` is 1).
    """
    if column_threads() < 2:
        return None
    with _LOCK:
        if _state["helper"] is None:
            _state["helper"] = cf.ThreadPoolExecutor(max_workers=1, thread_name_prefix="balance-opt-columns")
        return _state["helper"]


def _forget_helper() -> None:  # a forked child: the parent's thread is not there, nor its hold on the lock
    global _LOCK
    _LOCK = threading.Lock()
    _state["helper"] = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_helper)
