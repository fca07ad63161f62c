"""Interrupts that survive CasADi: a Ctrl-C or SIGTERM during a CasADi call can be swallowed
by its overload dispatch (which then tries another overload and returns a symbolic result or
raises something else). :class:`Remembered` records every SIGINT / SIGTERM whose handler raises
KeyboardInterrupt while it is active, so that the caller can re-raise it where the exception got
lost (:meth:`Remembered.check`). Signals ignored or left to their default (pool workers) and
calls outside the main thread are not touched."""

from __future__ import annotations

import signal
import threading

__all__ = ["Remembered"]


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
