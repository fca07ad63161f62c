"""Where tasks run: in this process, in a pool of local processes, or on a Dask cluster.

Every backend is a :class:`Backend`: ``submit(fn, *args)`` returns a ``concurrent.futures``
future; ``restart()`` replaces a pool whose worker died; ``close(terminate)`` ends it (with
``terminate``, at once: what the workers were running is lost); ``alive()`` says whether a
remote scheduler is still connected. Local pool workers report their process ids when they
start, so that the pool can be ended at once without reaching into the executor's internals,
and they end with the process that started them, however it ends (:mod:`balance_opt._util.lifeline`).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
from concurrent.futures.process import BrokenProcessPool

from balance_opt._util.blas import single_threaded_process
from balance_opt._util.lifeline import tied_pool
from balance_opt._util.limits import MAX_WORKERS, MAX_WORKERS_PER_CORE, max_workers
from balance_opt._util.threads import set_column_threads
from balance_opt.errors import UsageError

__all__ = [
    "Backend",
    "BrokenProcessPool",
    "DaskBackend",
    "InlineBackend",
    "LocalPool",
    "check_workers",
    "default_workers",
    "make_backend",
    "one_core_process",
]


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def check_workers(workers: int | None, flag: str = "--workers") -> None:
    """Refuse a number of worker processes this machine cannot use: below 0, or above
    :func:`~balance_opt._util.limits.max_workers` of the cores this process may use (4 per core, at
    most 256; each process holds its own CasADi and compiled simulations).

    Parameters
    ----------
    workers : int or None
        The processes asked for (None: the default, one per core; 0: this process).
    flag : str
        The option that set it, named in the message.

    Raises
    ------
    UsageError
        With the number and the allowed range.
    """
    if workers is None:
        return
    if workers < 0:
        raise UsageError(f"{flag} must be >= 0 (0 runs the tasks in this process), got {workers}")
    cores = default_workers()
    most = max_workers(cores)
    if workers > most:
        raise UsageError(f"{flag} {workers:,} is more processes than this machine can use: at most {most} "
                         f"({MAX_WORKERS_PER_CORE} per core on the {cores} core{'s' if cores != 1 else ''} this "
                         f"process may use, never more than {MAX_WORKERS}); leave it out for one per core")


class Backend:
    """A place to run tasks (see the module docstring)."""

    workers: int = 1
    description: str = ""

    def submit(self, fn, *args) -> cf.Future:  # pragma: no cover - every backend defines it
        raise NotImplementedError

    def restart(self) -> None:
        """Start afresh after a worker process died (local pools only)."""

    def close(self, terminate: bool = False) -> None:
        """End the backend; ``terminate``: now, abandoning what runs."""

    def alive(self) -> bool:
        return True


class InlineBackend(Backend):
    """Runs each task in this process at submission (``workers=0``)."""

    description = "this process"

    def submit(self, fn, *args) -> cf.Future:
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args))
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - handed to the caller through the future
            fut.set_exception(exc)
        return fut


# ------------------------------------------------------------------ local pool
def one_core_process() -> None:
    """Keep this process to one core for the rest of its life, as a pool worker (one of as many processes as
    cores) should: every loaded OpenBLAS and the batches of its compiled simulations on one thread each."""
    single_threaded_process()
    set_column_threads(1)


def _worker_init(pids) -> None:
    """Start of a pool worker (already tied to its parent by :func:`~balance_opt._util.lifeline.tied_pool`):
    report its pid, ignore Ctrl-C (the runner handles it and ends the workers) and keep to one core
    (:func:`one_core_process`: the pool's processes use the cores)."""
    one_core_process()
    pids.put(os.getpid())
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalPool(Backend):
    """``workers`` local processes (spawned, so that CasADi and signals start clean)."""

    def __init__(self, workers: int):
        self.workers = workers
        self.description = f"{workers} local process{'es' if workers != 1 else ''}"
        self._ctx = multiprocessing.get_context("spawn")
        self._start()

    def _start(self) -> None:
        self._pids = self._ctx.Queue()
        self._known: set[int] = set()
        self._pool = tied_pool(self.workers, context="spawn", initializer=_worker_init, initargs=(self._pids,))

    def submit(self, fn, *args) -> cf.Future:
        return self._pool.submit(fn, *args)

    def worker_pids(self) -> set[int]:
        """The process ids of the workers this pool started (those that have reported so far)."""
        import queue

        while True:
            try:
                self._known.add(self._pids.get_nowait())
            except (queue.Empty, OSError, ValueError):
                return set(self._known)

    def _kill_workers(self) -> None:
        children = {p.pid for p in multiprocessing.active_children()}  # never a recycled pid
        for pid in self.worker_pids() & children:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

    def restart(self) -> None:
        self.close(terminate=True)
        self._start()

    def close(self, terminate: bool = False) -> None:
        if terminate:
            self._kill_workers()  # with its workers gone the pool's manager thread ends
            self._pool.shutdown(wait=True, cancel_futures=True)
        else:
            self._pool.shutdown(wait=True)
        self._pids.close()
        self._pids.join_thread()


# ------------------------------------------------------------------------ dask
def _on_one_thread(fn, *args):
    """Run a task in a Dask worker, whose threads use its cores: its simulations on one thread each."""
    set_column_threads(1)
    return fn(*args)


class DaskBackend(Backend):
    """A Dask distributed cluster (``pip install 'balance-opt[dask]'``): tasks become Dask futures."""

    def __init__(self, address: str):
        try:
            from distributed import Client
        except ImportError:
            raise UsageError("--scheduler needs Dask distributed: pip install 'balance-opt[dask]'") from None
        try:
            self.client = Client(address, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise UsageError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
        info = self.client.scheduler_info().get("workers", {})
        self.workers = max(sum(w.get("nthreads", 1) for w in info.values()), 1)
        self.description = f"dask {address}"
        self._executor = self.client.get_executor(pure=False)

    def submit(self, fn, *args) -> cf.Future:
        return self._executor.submit(_on_one_thread, fn, *args)

    def alive(self) -> bool:
        return self.client.status == "running"

    def close(self, terminate: bool = False) -> None:
        try:
            self._executor.shutdown(wait=False)
            self.client.close(timeout=5)
        except Exception:  # noqa: BLE001 - a scheduler that is gone cannot be told goodbye
            pass


def make_backend(workers: int | None = None, scheduler: str | None = None) -> Backend:
    """A Dask backend for ``scheduler``, else ``workers`` local processes (default: every core;
    0: this process; at most :func:`check_workers` allows). Raises UsageError with what to change for a
    bad choice."""
    if scheduler:
        return DaskBackend(scheduler)
    check_workers(workers)
    if workers is None:
        workers = default_workers()
    return InlineBackend() if workers == 0 else LocalPool(workers)
