"""Interrupts that survive CasADi: a Ctrl-C or SIGTERM during a CasADi call can be swallowed
by its overload dispatch (which then tries another overload and returns a symbolic result or
raises something else). :class:`Remembered` records every SIGINT / SIGTERM whose handler raises
KeyboardInterrupt while it is active, so that the caller can re-raise it where the exception got
lost (:meth:`Remembered.check`); :func:`uninterrupted` makes one call under it (every solver call of
the package goes through it, see :func:`balance_opt.poses.problem.ipopt_solver`). Signals ignored or
left to their default (pool workers) and calls outside the main thread are not touched."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from typing import TypeVar

__all__ = ["Remembered", "sigterm_as_interrupt", "uninterrupted"]

T = TypeVar("T")


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block SIGTERM ends the work as Ctrl-C does (a KeyboardInterrupt, so nothing half-done is
    stored); the previous handler is restored after it. Outside the main thread it changes nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class Remembered:
    """``with Remembered() as r: ... r.check()``: ``check`` raises KeyboardInterrupt once an
    interrupt arrived; leaving the block after one raises it too."""

    def __init__(self):
        self.interrupted = False
        self._previous: dict = {}

    def __enter__(self) -> "Remembered":
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                prev = signal.getsignal(signum)
                if callable(prev):
                    def handler(num, frame, prev=prev):
                        self.interrupted = True
                        prev(num, frame)
                        raise KeyboardInterrupt  # a handler that returned: still stop

                    self._previous[signum] = prev
                    signal.signal(signum, handler)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        for signum, prev in self._previous.items():
            signal.signal(signum, prev)
        self._previous = {}
        if self.interrupted and exc_type is not KeyboardInterrupt:
            raise KeyboardInterrupt

    def check(self) -> None:
        if self.interrupted:
            raise KeyboardInterrupt


def uninterrupted(fn: Callable[..., T], /, *args, **kwargs) -> T:
    """``fn(*args, **kwargs)``, unless a Ctrl-C or SIGTERM arrives during it.

    Parameters
    ----------
    fn : callable
        The call to guard (e.g. a CasADi ``nlpsol``, which catches the KeyboardInterrupt its signal
        check raises, logs ``KeyboardInterruptException`` and returns IPOPT's status
        ``NonIpopt_Exception_Thrown`` as if the solve had merely failed).
    *args, **kwargs
        Its arguments.

    Returns
    -------
    object
        What ``fn`` returned, where no interrupt arrived during it.

    Raises
    ------
    KeyboardInterrupt
        Where an interrupt arrived during the call, whether ``fn`` passed it on, swallowed it or
        raised something else instead: nothing an interrupted call computed reaches the caller.
    """
    with Remembered() as interrupts:
        out = fn(*args, **kwargs)
        interrupts.check()
    return out
