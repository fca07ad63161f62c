"""Reading a user's file (a robot, study or suite YAML file, a URDF, a results folder's manifests and
tables, a strategy file) with a size cap and one-line errors that name the file.

A file is read only if it is a regular file (a device such as ``/dev/zero``, a pipe or a socket is
refused before a byte is read: such a "file" may never end) and at most ``limit`` bytes long; the cap
is checked on the open file (no race between a check and the read) and the read stops one byte past it.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

__all__ = ["MAX_URDF_BYTES", "MAX_YAML_BYTES", "MAX_JSON_BYTES", "MAX_TABLE_BYTES", "read_bytes", "read_text",
           "read_json", "regular_file_problem"]

MAX_YAML_BYTES = 10_000_000  # [bytes] a robot, study or suite YAML file
MAX_URDF_BYTES = 50_000_000  # [bytes] a URDF
MAX_JSON_BYTES = 100_000_000  # [bytes] a results folder's manifest.json or numbers.json
MAX_TABLE_BYTES = 2_000_000_000  # [bytes] one result table (CSV); a study's trajectories can be large


def _megabytes(n: int) -> str:
    return f"{n / 1e6:.3g} MB"


def regular_file_problem(path: Path, limit: int, kind: str) -> str | None:
    """Why ``path`` cannot be read as a ``kind`` (no such file, a folder, not a regular file, larger
    than ``limit`` bytes), or None; looks at the file's status only (nothing is read).

    Parameters
    ----------
    path : Path
        The file.
    limit : int
        The largest size allowed [bytes].
    kind : str
        What the file is, in words (``"user strategy file"``).

    Returns
    -------
    str or None
        The problem in words (without the file's name), or None for a readable regular file.
    """
    try:
        st = os.stat(path)
    except ValueError:  # a NUL character in the path
        return "not a usable path (it holds a NUL character)"
    except FileNotFoundError:
        return "no such file"
    except OSError as exc:
        return f"cannot read it ({exc.strerror or type(exc).__name__})"
    return _status_problem(st, limit, kind)


def _status_problem(st: os.stat_result, limit: int, kind: str, folder_message: str | None = None) -> str | None:
    """Why a file of status ``st`` cannot be read as a ``kind`` (a folder, not a regular file, larger than
    ``limit`` bytes), or None."""
    if stat.S_ISDIR(st.st_mode):
        return folder_message or f"is a folder, not a {kind}"
    if not stat.S_ISREG(st.st_mode):
        return f"is not a regular file (a device, a pipe or a socket); give a {kind}"
    if st.st_size > limit:
        return f"is {_megabytes(st.st_size)}; a {kind} may be at most {_megabytes(limit)}"
    return None


def read_bytes(path: Path, limit: int, kind: str, error: type[Exception], folder_message: str | None = None,
               unreadable_message: str | None = None) -> bytes:
    """The content of the regular file ``path``, at most ``limit`` bytes.

    Parameters
    ----------
    path : Path
        The file.
    limit : int
        The largest size allowed [bytes].
    kind : str
        What the file is, in words (``"robot YAML file"``), for the messages.
    error : type of Exception
        The error raised, with a one-line message that starts with ``path``.
    folder_message : str, optional
        The message for a folder (default: ``is a folder, not a <kind>``).
    unreadable_message : str, optional
        The message for a file that cannot be opened or read (default: ``cannot read this <kind>``); the
        OS error's kind follows in parentheses.

    Returns
    -------
    bytes
        The file's content.

    Raises
    ------
    error
        For a folder, a file that is not a regular file (``/dev/zero``, a pipe), a file larger than
        ``limit`` bytes, or one that cannot be read.
    """
    unreadable = unreadable_message or f"cannot read this {kind}"
    try:  # O_NONBLOCK: opening a pipe does not wait for a writer (it is refused below)
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except ValueError:
        raise error(f"{path}: not a usable path (it holds a NUL character)") from None
    except IsADirectoryError:
        raise error(f"{path}: {folder_message or f'is a folder, not a {kind}'}") from None
    except OSError as exc:
        raise error(f"{path}: {unreadable} ({type(exc).__name__})") from None
    try:
        problem = _status_problem(os.fstat(fd), limit, kind, folder_message)
        if problem is not None:
            raise error(f"{path}: {problem}")
        chunks, size = [], 0
        while size <= limit:  # a file that grows while it is read stops one byte past the cap
            chunk = os.read(fd, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        if exc.errno == errno.EISDIR:
            raise error(f"{path}: {folder_message or f'is a folder, not a {kind}'}") from None
        raise error(f"{path}: {unreadable} ({type(exc).__name__})") from None
    finally:
        os.close(fd)
    if size > limit:
        raise error(f"{path}: is more than {_megabytes(limit)}; a {kind} may be at most {_megabytes(limit)}")
    return b"".join(chunks)


def read_text(path: Path, folder_message: str, unreadable_message: str, error: type[Exception],
              limit: int = MAX_YAML_BYTES, kind: str = "YAML file") -> str:
    """The text (UTF-8) of the regular file ``path``, at most ``limit`` bytes (see :func:`read_bytes`).

    Parameters
    ----------
    path : Path
        The file.
    folder_message : str
        The message for a folder: ``error(f"{path}: {folder_message}")``.
    unreadable_message : str
        The message for a file that cannot be read or decoded, followed by the OS error's kind.
    error : type of Exception
        The error raised (one line, starting with ``path``).
    limit : int
        The largest size allowed [bytes] (default: 10 MB).
    kind : str
        What the file is, in words, for the size and file-type messages.

    Returns
    -------
    str
        The decoded text.
    """
    data = read_bytes(path, limit, kind, error, folder_message, unreadable_message)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: {unreadable_message} ({type(exc).__name__})") from None


def read_json(path: Path, kind: str, error: type[Exception], limit: int = MAX_JSON_BYTES):
    """The JSON value in the regular file ``path`` (at most ``limit`` bytes; see :func:`read_bytes`).

    Parameters
    ----------
    path : Path
        The file.
    kind : str
        What the file is, in words (``"manifest"``), for the messages.
    error : type of Exception
        The error raised (one line, starting with ``path``) for a file that cannot be read or is no JSON.
    limit : int
        The largest size allowed [bytes].

    Returns
    -------
    object
        The parsed value.
    """
    import json

    data = read_bytes(Path(path), limit, kind, error)
    try:
        return json.loads(data)
    except (UnicodeDecodeError, ValueError) as exc:
        raise error(f"{path}: is not a readable {kind} ({type(exc).__name__})") from None
