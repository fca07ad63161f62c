"""Compile CasADi functions to native code, cached on disk, with an interpreted fallback.

The generated C source is hashed (with the CasADi version and compiler flags);
the shared library lives in ``$BALANCE_OPT_CACHE`` (default
``~/.cache/balance_opt``) and is reused by every later process. The sha256 of each
library is recorded next to it (``<library>.so.sha256``) when it is written; a library
whose content no longer matches (zero bytes, truncated, changed) is rebuilt, never loaded. Where no C
compiler is found, or ``BALANCE_OPT_COMPILE=0`` is set, or compilation fails,
the CasADi virtual machine evaluates the same functions (slower, same results). The compiler
ends with the process that started it, and a compile cut short leaves no folder in the cache.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Sequence

import casadi as ca

from balance_opt._util.lifeline import run_tied, scratch_dir, sweep_scratch

__all__ = ["compile_functions", "cache_dir", "compiler"]

_FLAGS = ["-O3", "-fPIC", "-shared"]
LARGE_SOURCE_MB = 1.0  # [MB] a generated source larger than this (a robot of more than about 12 links) takes minutes


def cache_dir() -> Path:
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
    cc = compiler()
    if cc is None:
        return {f.name(): f for f in functions}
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
            size = len(source) / 1e6  # [MB]; a 0.2 MB source takes about 3 s at -O3, a larger one more than linearly
            slow = f"; {size:.1f} MB of C: this may take minutes" if size > LARGE_SOURCE_MB else ""
            print(f"balance-opt: compiling {name} to C with {cc} (first run only; cached in {folder}{slow})",
                  file=sys.stderr, flush=True)
            _build(cc, name, source, folder, library)
        except (OSError, subprocess.CalledProcessError) as exc:
            return _fallback(name, cc, exc, functions)
    try:
        return {f.name(): ca.external(f.name(), str(library)) for f in functions}
    except RuntimeError as exc:  # a library that verifies but does not load: rebuild it once
        try:
            _build(cc, name, source, folder, library)
            return {f.name(): ca.external(f.name(), str(library)) for f in functions}
        except (OSError, RuntimeError, subprocess.CalledProcessError) as exc2:
            return _fallback(name, cc, exc2 or exc, functions)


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


def _build(cc: str, name: str, source: str, folder: Path, library: Path) -> None:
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
        run_tied([cc, *_FLAGS, str(c_file), "-o", str(so_tmp), "-lm"], cleanup=[tmp],
                 env={**os.environ, "TMPDIR": str(tmp)})
        digest_tmp = tmp / "digest"
        digest_tmp.write_text(_digest(so_tmp) + "\n")
        os.replace(so_tmp, library)
        os.replace(digest_tmp, _sidecar(library))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _fallback(name: str, cc: str, exc: Exception, functions) -> dict[str, ca.Function]:
    detail = getattr(exc, "stderr", b"") or b""
    warnings.warn(
        f"compiling {name} with {cc} failed ({exc}; {detail.decode(errors='replace')[:300]}); "
        "falling back to the slower interpreted CasADi functions",
        RuntimeWarning,
        stacklevel=3,
    )
    return {f.name(): f for f in functions}
