"""Atomic file writes: a reader sees the whole new file or the old one, never a part; and never
through a symbolic link (:mod:`balance_opt._util.confined`)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from balance_opt._util.confined import confined_write

__all__ = ["atomic_write"]


@contextlib.contextmanager
def atomic_write(path: Path, newline: str | None = None, fsync: bool = False, root: Path | None = None,
                 binary: bool = False) -> Iterator[IO[Any]]:
    """A file handle whose content replaces ``path`` when the block ends without an exception.

    The content goes to ``.<name>.<pid>.tmp`` beside ``path`` (the same file system), which is renamed onto
    ``path`` (``os.replace``, atomic); on any exception, an interruption included, the temporary file is
    removed and ``path`` is left as it was. No symbolic link from ``root`` down to ``path`` is followed
    (see :func:`balance_opt._util.confined.confined_write`).

    Parameters
    ----------
    path : Path
        The file to write.
    newline : str, optional
        As for :func:`open` (``""`` for CSV).
    fsync : bool
        Flush the file to the disk before the rename (the record survives a crash of the machine).
    root : Path, optional
        The output folder ``path`` lies in [default: the folder that holds ``path``].
    binary : bool
        A binary handle instead of a text one.

    Yields
    ------
    IO
        The handle to write to.

    Raises
    ------
    balance_opt.errors.StoreError
        Where a name from ``root`` to ``path`` is a symbolic link, or the file cannot be written.
    """
    with confined_write(path, root, binary=binary, newline=newline, fsync=fsync) as fh:
        yield fh
