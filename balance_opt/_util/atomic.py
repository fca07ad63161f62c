"""Atomic file writes: a reader sees the whole new file or the old one, never a part."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import IO

__all__ = ["atomic_write"]


@contextlib.contextmanager
def atomic_write(path: Path, newline: str | None = None, fsync: bool = False) -> Iterator[IO[str]]:
    """A text file handle whose content replaces ``path`` when the block ends without an exception.

    The text goes to ``.<name>.<pid>.tmp`` beside ``path`` (the same file system), which is renamed onto
    ``path`` (``os.replace``, atomic); on any exception, an interruption included, the temporary file is
    removed and ``path`` is left as it was.

    Parameters
    ----------
    path : Path
        The file to write.
    newline : str, optional
        As for :func:`open` (``""`` for CSV).
    fsync : bool
        Flush the file to the disk before the rename (the record survives a crash of the machine).
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", newline=newline) as fh:
            yield fh
            if fsync:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
