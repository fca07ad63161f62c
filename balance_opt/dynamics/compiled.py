"""Compile CasADi functions to native code, cached on disk, with an interpreted fallback.

The generated C source is hashed (with the CasADi version and compiler flags);
the shared library lives in ``$BALANCE_OPT_CACHE`` (default
``~/.cache/balance_opt``) and is reused by every later process. The sha256 of each
library is recorded next to it (``<library>.so.sha256``) when it is written; a library
whose content no longer matches (zero bytes, truncated, changed) is rebuilt, never loaded. Where no C
compiler is found, or ``BALANCE_OPT_COMPILE=0`` is set, or compilation fails,
the CasADi virtual machine evaluates the same functions (slower, same results). The compiler
ends with the process that started it, and a compile cut short leaves no folder in the cache.

Processes that need the same library at once (the workers of a study) compile it once: each
build holds a lock file (in ``locks/`` of the cache), and a process that waited for the lock loads what
the other wrote. Compiles are logged on the ``balance_opt`` logger: the first of a process at
INFO (what is happening and why it waits), every one at DEBUG; :func:`compiles` lists what this
process compiled, for one summary line per batch (:func:`compile_summary`).
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence, TypeVar

import casadi as ca
from filelock import FileLock

from balance_opt._util.lifeline import run_tied, scratch_dir, sweep_scratch

__all__ = ["Compiled", "compile_functions", "compile_library", "compile_nlp", "compiled_nlp", "cache_dir", "compiler",
           "compiles", "compile_summary"]

logger = logging.getLogger(__name__)
T = TypeVar("T")

_FLAGS = ["-O3", "-fPIC", "-shared"]
# an NLP's derivatives are megabytes of C: -O1 compiles them in a fraction of -O3's time, nearly as fast
_NLP_FLAGS = ["-O1", "-fPIC", "-shared"]
_NLP_SOURCE = "oracle+functions/1"  # how _nlp_source makes the C (in the cache key: a change rebuilds)
LARGE_SOURCE_MB = 1.0  # [MB] a generated source larger than this (a robot of more than about 12 links) takes minutes


@dataclass(frozen=True)
class Compiled:
    """One library this process compiled: its ``name``, the ``seconds`` the compiler took [s] and the
    size of its generated C source ``source_mb`` [MB]."""

    name: str
    seconds: float
    source_mb: float


_COMPILED: list[Compiled] = []  # what this process compiled, in order
_FAILED_NLP: set[str] = set()  # the keys of NLPs whose compile failed in this process


def compiles(since: int = 0) -> list[Compiled]:
    """The libraries this process compiled, from the ``since``-th on (``len(compiles())`` marks a start).

    Parameters
    ----------
    since : int
        How many earlier compiles to skip [default: 0, all of them].

    Returns
    -------
    list of Compiled
    """
    return list(_COMPILED[since:])


def compile_summary(done: Sequence[Compiled], workers: int = 1) -> str | None:
    """One line about a batch of compiles (None for none): how many, the compiler time, where cached.

    Parameters
    ----------
    done : sequence of Compiled
        The batch (from :func:`compiles`, or gathered from worker processes).
    workers : int
        Processes that compiled them (said when more than one).

    Returns
    -------
    str or None
    """
    if not done:
        return None
    seconds = sum(c.seconds for c in done)
    where = f" in {workers} processes" if workers > 1 else ""
    return (f"compiled {len(done)} simulation librar{'y' if len(done) == 1 else 'ies'} to C{where} "
            f"({seconds:.1f} s of compiler time); cached in {cache_dir()}, later runs load them")


def cache_dir() -> Path:
    """The folder of compiled libraries: ``$BALANCE_OPT_CACHE``, default ``~/.cache/balance_opt``."""
    return Path(os.environ.get("BALANCE_OPT_CACHE", Path.home() / ".cache" / "balance_opt"))


def compiler() -> str | None:
    """The C compiler used, or None when compilation is disabled or none exists."""
    if os.environ.get("BALANCE_OPT_COMPILE", "1") == "0":
        return None
    for cc in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if cc and shutil.which(cc):
            return cc
    return None


def compile_functions(name: str, functions: Sequence[ca.Function]) -> dict[str, ca.Function]:
    """Native versions of ``functions`` (by name); the originals where compiling is impossible."""
    def load(library: Path) -> dict[str, ca.Function]:
        return {f.name(): ca.external(f.name(), str(library)) for f in functions}

    loaded = compile_library(name, functions, load)
    return {f.name(): f for f in functions} if loaded is None else loaded


def compile_library(name: str, functions: Sequence[ca.Function], load: Callable[[Path], T]) -> T | None:
    """The shared library of ``functions``, built or found in the cache, loaded by ``load``.

    Parameters
    ----------
    name : str
        The library's name (the cache file is ``<name>_<hash of the source, CasADi version and flags>.so``).
    functions : sequence of casadi.Function
        The functions, each exported under its own name.
    load : callable
        Opens the library (its path) for use; a ``RuntimeError`` or ``OSError`` from it (a library that
        verifies but does not load) rebuilds the library once.

    Returns
    -------
    object or None
        What ``load`` returned; None where compiling is impossible (no compiler: silently; a failed compile
        or load: with a warning that says why).
    """
    cc = compiler()
    if cc is None:
        return None
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for f in functions:
        gen.add(f)
    source = gen.dump()
    version = ca.__version__  # type: ignore[attr-defined]  # casadi's stubs (__init__.pyi) omit __version__
    key = hashlib.sha256((source + version + " ".join(_FLAGS)).encode()).hexdigest()[:20]
    folder = cache_dir()
    library = folder / f"{name}_{key}.so"
    if not _verified(library):
        try:
            _build_once(cc, name, source, folder, library)
        except (OSError, subprocess.CalledProcessError) as exc:
            _fallback(name, cc, exc)
            return None
    try:
        return load(library)
    except (OSError, RuntimeError) as exc:  # a library that verifies but does not load: rebuild it once
        try:
            _build(cc, name, source, folder, library)
            return load(library)
        except (OSError, RuntimeError, subprocess.CalledProcessError) as exc2:
            _fallback(name, cc, exc2 or exc)
            return None


def compiled_nlp() -> bool:
    """Whether optimisation problems (the viability NLP) are compiled to C: a compiler exists
    (:func:`compiler`) and ``BALANCE_OPT_COMPILE_NLP`` is not ``0``."""
    return compiler() is not None and os.environ.get("BALANCE_OPT_COMPILE_NLP", "1") != "0"


def compile_nlp(name: str, nlp: dict, solver: Callable[[], ca.Function]) -> Path | None:
    """A shared library of the functions IPOPT evaluates for ``nlp`` (the objective, the constraints, their
    derivatives and the Hessian of the Lagrangian), for ``casadi.nlpsol(name, "ipopt", library)``; None where
    it cannot be built (no compiler, or the compiler failed: a warning says why).

    The library is cached like :func:`compile_functions`'s, keyed by the NLP's expressions (serialised), the
    CasADi version and the flags: an NLP whose numbers are all parameters (``nlp["p"]``) is compiled once
    for every problem of its shape.

    Parameters
    ----------
    name : str
        The solver's name, a C identifier.
    nlp : dict
        ``{"x", "f", "g", "p"}`` as for ``casadi.nlpsol``.
    solver : callable
        Makes the ``nlpsol`` of ``nlp`` whose functions are generated (called only where the library is not
        cached; :func:`balance_opt.poses.problem.ipopt_solver` builds every solver of the package).

    Returns
    -------
    Path or None
    """
    cc = compiler()
    if cc is None:
        return None
    shape = ca.Function(f"{name}_shape", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    version = ca.__version__  # type: ignore[attr-defined]  # casadi's stubs (__init__.pyi) omit __version__
    key = hashlib.sha256((shape.serialize() + version + " ".join(_NLP_FLAGS) + _NLP_SOURCE).encode()).hexdigest()[:20]
    folder = cache_dir()
    library = folder / f"nlp_{name}_{key}.so"
    if _verified(library):
        return library
    if key in _FAILED_NLP:  # failed before in this process: not minutes of compiling again
        return None
    folder.mkdir(parents=True, exist_ok=True)
    try:
        source = _nlp_source(name, solver())
        _build_once(cc, f"nlp_{name}", source, folder, library, flags=_NLP_FLAGS, what="an optimisation problem")
    except (OSError, RuntimeError, subprocess.CalledProcessError) as exc:
        _FAILED_NLP.add(key)
        _fallback(f"the {name} problem", cc, exc, stacklevel=3)
        return None
    return library


def _nlp_source(name: str, solver: ca.Function) -> str:
    """The C source of an ``nlpsol``'s functions for IPOPT: what ``generate_dependencies`` would write (the
    NLP itself, its objective, constraints, derivatives and Hessian of the Lagrangian), made in memory."""
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    gen.add(solver.oracle())
    for function in solver.get_function():
        gen.add(solver.get_function(function))
    return gen.dump()


def _build_once(cc: str, name: str, source: str, folder: Path, library: Path, flags: Sequence[str] = _FLAGS,
                what: str = "the simulations") -> None:
    """Build ``library`` unless another process did while this one waited for its lock (``locks/`` of the cache)."""
    locks = folder / "locks"
    locks.mkdir(parents=True, exist_ok=True)
    # the lock is released by the operating system when its holder dies, so a killed build blocks no one
    with FileLock(str(locks / (library.name + ".lock"))):
        if _verified(library):  # built by the process that held the lock
            logger.debug("loaded %s, compiled meanwhile by another process", library.name)
            return
        size = len(source) / 1e6  # [MB]; a 0.2 MB source takes about 3 s at -O3, a larger one more than linearly
        slow = f"; {size:.1f} MB of C: this may take minutes" if size > LARGE_SOURCE_MB else ""
        level = logging.INFO if not _COMPILED else logging.DEBUG
        logger.log(level, "compiling %s to C with %s (first run only; cached in %s%s)%s", what, cc, folder,
                   slow, "" if level == logging.DEBUG else " ...")
        logger.debug("compiling %s (%.2f MB of C)", name, size)
        t0 = time.perf_counter()
        _build(cc, name, source, folder, library, flags)
        _COMPILED.append(Compiled(name, time.perf_counter() - t0, size))


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _sidecar(library: Path) -> Path:
    return library.with_name(library.name + ".sha256")


def _verified(library: Path) -> bool:
    """True when the cached library exists and its content hash is the one recorded when it was
    written (a zero-byte, truncated or otherwise changed file is rebuilt, never loaded)."""
    try:
        return library.stat().st_size > 0 and _sidecar(library).read_text().strip() == _digest(library)
    except OSError:
        return False


def _build(cc: str, name: str, source: str, folder: Path, library: Path, flags: Sequence[str] = _FLAGS) -> None:
    """Compile ``source`` into ``library`` and record its content hash next to it, each file
    moved into place atomically (concurrent processes see all or nothing).

    The compiler works in a scratch folder of the cache named with this process's id (its own
    temporary files too); it ends with this process however that ends, and a folder left by a
    process that died anyway is removed by the next build (:mod:`balance_opt._util.lifeline`)."""
    sweep_scratch(folder)
    tmp = scratch_dir(folder)
    try:
        c_file = tmp / f"{name}.c"
        c_file.write_text(source)
        so_tmp = tmp / f"{name}.so"
        run_tied([cc, *flags, str(c_file), "-o", str(so_tmp), "-lm"], cleanup=[tmp],
                 env={**os.environ, "TMPDIR": str(tmp)})
        digest_tmp = tmp / "digest"
        digest_tmp.write_text(_digest(so_tmp) + "\n")
        os.replace(so_tmp, library)
        os.replace(digest_tmp, _sidecar(library))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _fallback(name: str, cc: str, exc: Exception, stacklevel: int = 4) -> None:
    detail = getattr(exc, "stderr", b"") or b""
    warnings.warn(
        f"compiling {name} with {cc} failed ({exc}; {detail.decode(errors='replace')[:300]}); "
        "falling back to the slower interpreted CasADi functions",
        RuntimeWarning,
        stacklevel=stacklevel,
    )
