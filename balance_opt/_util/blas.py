"""Single-threaded BLAS for the small dense solves of a pose (LQR design on a 2n x 2n Riccati).

OpenBLAS (bundled with numpy and scipy) starts its thread pool for every call, which for a 6 x 6
solve costs far more than the arithmetic (measured: 15 ms per triangular solve with the cores
shared). :func:`single_threaded` sets every OpenBLAS library loaded in this process to one thread
for the duration of a ``with`` block and restores the previous counts after it. Where no OpenBLAS
is loaded (another BLAS) it does nothing.
"""

from __future__ import annotations

import contextlib
import ctypes
import threading
from functools import lru_cache

__all__ = ["single_threaded", "single_threaded_process", "openblas_libraries"]

_PAIRS = (("openblas_get_num_threads", "openblas_set_num_threads"),
          ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
          ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
          ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"))


@lru_cache(maxsize=1)
def openblas_libraries() -> tuple:
    """(get, set) function pairs of every OpenBLAS library loaded (read from /proc/self/maps)."""
    import numpy  # noqa: F401  (load the libraries first)
    import scipy.linalg  # noqa: F401

    try:
        with open("/proc/self/maps") as f:
            paths = sorted({line.split()[-1] for line in f if "openblas" in line.lower() and "/" in line})
    except OSError:
        return ()
    out = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, set_ in _PAIRS:
            if hasattr(lib, get) and hasattr(lib, set_):
                out.append((getattr(lib, get), getattr(lib, set_)))
                break
    return tuple(out)


_LOCK = threading.Lock()
_DEPTH = [0]  # blocks open in this process (threads share the libraries' counts)
_SAVED: list = []  # the counts before the outermost block


@contextlib.contextmanager
def single_threaded():
    """Run the block with every loaded OpenBLAS on one thread. Nested or overlapping blocks (threads)
    share one setting: the counts of before the first block are restored when the last one ends."""
    libs = openblas_libraries()
    with _LOCK:
        if _DEPTH[0] == 0:
            _SAVED[:] = [get() for get, _ in libs]
            for _, set_ in libs:
                set_(1)
        _DEPTH[0] += 1
    try:
        yield
    finally:
        with _LOCK:
            _DEPTH[0] -= 1
            if _DEPTH[0] == 0:
                for (_, set_), k in zip(libs, _SAVED):
                    set_(k)


def single_threaded_process() -> None:
    """Set every loaded OpenBLAS to one thread for the rest of this process: a pool worker, one of as many
    processes as cores, whose BLAS threads would only take a core from another worker (measured: a map row's
    integration ran at half speed beside the threads its LQR design had left spinning)."""
    for _, set_ in openblas_libraries():
        set_(1)
