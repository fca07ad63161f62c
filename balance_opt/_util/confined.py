"""Writing inside an output folder without following a symbolic link out of it.

Every file the toolkit writes into a results folder (``balance-opt study --out DIR``, ``balance-opt
plot DIR``: the task store, the tables, manifests, numbers and figures) is written through
:func:`confined_write`: the folders from the output root down to the file are opened one by one,
each relative to the one before and with ``O_NOFOLLOW`` (a folder that is a symbolic link is refused,
not followed, so no race between a check and the write can redirect it), the file goes to a
temporary file created in the last of them (``O_CREAT | O_EXCL | O_NOFOLLOW``) and is renamed onto
its name there (``renameat``, which never writes through a link). A name on the way that is a
symbolic link is refused with a one-line :class:`~balance_opt.errors.StoreError` naming the link; so
is any other OS error (no permission, a full disk), naming the file. The root itself is the folder
the user named (followed if it is a link: the user chose it).
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from balance_opt.errors import StoreError

__all__ = ["check_path", "confined_write", "make_dirs"]

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_DIRECTORY = getattr(os, "O_DIRECTORY", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_AT_SUPPORTED = {os.open, os.mkdir, os.stat, os.replace, os.unlink} <= os.supports_dir_fd


def _linked(link: Path, path: Path) -> StoreError:
    return StoreError(errno.ELOOP, f"{link} is a symbolic link; refusing to write {path} through it (a results "
                                   f"folder must not hold links: remove it, or give another folder)")


def _failed(path: Path, exc: OSError) -> StoreError:
    return StoreError(exc.errno or errno.EIO, f"cannot write {path}: {exc.strerror or exc}")


def _parts(path: Path, root: Path) -> list[str]:
    """The names from ``root`` down to ``path`` (both taken as absolute, not resolved)."""
    full, base = Path(os.path.abspath(path)), Path(os.path.abspath(root))
    try:
        parts = list(full.relative_to(base).parts)
    except ValueError:
        raise StoreError(errno.EXDEV, f"refusing to write {path}: it is not inside {root}") from None
    if not parts:
        raise StoreError(errno.EISDIR, f"refusing to write {path}: it is the output folder itself")
    return parts


def _is_link(name: str, dir_fd: int) -> bool:
    try:
        return stat.S_ISLNK(os.stat(name, dir_fd=dir_fd, follow_symlinks=False).st_mode)
    except OSError:
        return False


def _open_dirs(root: Path, names: list[str], path: Path, create: bool, create_root: bool = False) -> int:
    """A descriptor of the folder ``root/names...``, opened without following a link below ``root``;
    missing folders below ``root`` are made when ``create`` (``root`` too when ``create_root``). The
    caller closes it."""
    if create_root:
        os.makedirs(root, exist_ok=True)
    fd = os.open(root, os.O_RDONLY | _DIRECTORY | _CLOEXEC)
    at = Path(root)
    try:
        for name in names:
            at = at / name
            try:
                sub = os.open(name, os.O_RDONLY | _DIRECTORY | _NOFOLLOW | _CLOEXEC, dir_fd=fd)
            except FileNotFoundError:
                if not create:
                    raise
                try:
                    os.mkdir(name, 0o777, dir_fd=fd)
                except FileExistsError:  # made meanwhile (or a link made meanwhile: refused below)
                    pass
                sub = os.open(name, os.O_RDONLY | _DIRECTORY | _NOFOLLOW | _CLOEXEC, dir_fd=fd)
            except OSError as exc:
                if exc.errno in (errno.ELOOP, errno.ENOTDIR, errno.EMLINK) and _is_link(name, fd):
                    raise _linked(at, path) from None
                if exc.errno == errno.ENOTDIR:
                    raise StoreError(errno.ENOTDIR, f"cannot write {path}: {at} is not a folder") from None
                raise
            os.close(fd)
            fd = sub
    except BaseException:
        os.close(fd)
        raise
    return fd


def _check_lexically(root: Path, names: list[str], path: Path) -> None:
    """Without ``dir_fd`` support: refuse a link at any existing name below ``root`` (checked, then written)."""
    at = Path(root)
    for name in names:
        at = at / name
        if at.is_symlink():
            raise _linked(at, path)
        if not at.exists():
            return


def make_dirs(folder: Path, root: Path) -> None:
    """Make ``folder`` and its missing parents below ``root`` (which is made too if missing), refusing a
    symbolic link on the way.

    Parameters
    ----------
    folder : Path
        The folder to make (inside ``root``, or ``root`` itself).
    root : Path
        The output folder (followed if it is a link).

    Raises
    ------
    StoreError
        Where a name below ``root`` is a symbolic link or not a folder, or the folder cannot be made.
    """
    folder, root = Path(folder), Path(root)
    names = [] if os.path.abspath(folder) == os.path.abspath(root) else _parts(folder, root)
    try:
        if _AT_SUPPORTED:
            os.close(_open_dirs(root, names, folder, create=True, create_root=True))
        else:  # pragma: no cover - platforms without *at() calls
            _check_lexically(root, names, folder)
            folder.mkdir(parents=True, exist_ok=True)
    except StoreError:
        raise
    except OSError as exc:
        raise _failed(folder, exc) from None


def check_path(path: Path, root: Path) -> None:
    """Refuse ``path`` if a name from ``root`` down to it (``path`` included) is a symbolic link; names
    that do not exist yet are not links. For a writer outside this module's control: checked, then written.

    Parameters
    ----------
    path : Path
        The file or folder about to be written.
    root : Path
        The output folder.

    Raises
    ------
    StoreError
        Naming the link.
    """
    _check_lexically(Path(root), _parts(Path(path), Path(root)), Path(path))


@contextlib.contextmanager
def confined_write(path: Path, root: Path | None = None, *, binary: bool = False, newline: str | None = None,
                   fsync: bool = False) -> Iterator[IO[Any]]:
    """A file handle whose content replaces ``path`` when the block ends without an exception, written
    without following a symbolic link below ``root`` (see the module docstring).

    The content goes to ``.<name>.<pid>.tmp`` beside ``path`` and is renamed onto it (atomic: a reader
    sees the whole new file or the old one); on any exception, an interruption included, the
    temporary file is removed and ``path`` is left as it was. Missing folders between ``root`` and
    ``path`` are made (``root`` itself must exist).

    Parameters
    ----------
    path : Path
        The file to write.
    root : Path, optional
        The output folder that ``path`` lies in [default: the folder that holds ``path``, so that only
        the file's own name is checked].
    binary : bool
        A binary handle (for figures) instead of a text one.
    newline : str, optional
        As for :func:`open` (``""`` for CSV); text only.
    fsync : bool
        Flush the file to the disk before the rename (the file survives a crash of the machine).

    Yields
    ------
    IO
        The handle to write to.

    Raises
    ------
    StoreError
        Where a name from ``root`` to ``path`` is a symbolic link (naming it), or the file cannot be
        written (no permission, a full disk: naming the file).
    """
    path = Path(path)
    root = path.parent if root is None else Path(root)
    names = _parts(path, root)
    name, tmp = names[-1], f".{names[-1]}.{os.getpid()}.tmp"
    if not _AT_SUPPORTED:  # pragma: no cover - platforms without *at() calls
        with _write_by_path(path, root, names, tmp, binary, newline, fsync) as fh:
            yield fh
        return
    try:
        dir_fd = _open_dirs(root, names[:-1], path, create=True)
    except StoreError:
        raise
    except OSError as exc:
        raise _failed(path, exc) from None
    created = False
    try:
        if _is_link(name, dir_fd):
            raise _linked(path, path)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC, 0o666, dir_fd=dir_fd)
        created = True
        with (os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", newline=newline, encoding="utf-8")) as fh:
            yield fh
            if fsync:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
        created = False
    except BaseException as exc:
        if created:
            with contextlib.suppress(OSError):
                os.unlink(tmp, dir_fd=dir_fd)
        if isinstance(exc, OSError) and not isinstance(exc, StoreError):
            raise _failed(path, exc) from None
        raise
    finally:
        os.close(dir_fd)


@contextlib.contextmanager
def _write_by_path(path: Path, root: Path, names: list[str], tmp: str, binary: bool, newline: str | None,
                   fsync: bool) -> Iterator[IO[Any]]:  # pragma: no cover - platforms without *at() calls
    """:func:`confined_write` by path names: each name checked, then written."""
    _check_lexically(root, names, path)
    tmp_path = path.with_name(tmp)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with (open(tmp_path, "wb") if binary else open(tmp_path, "w", newline=newline, encoding="utf-8")) as fh:
            yield fh
            if fsync:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp_path, path)
    except BaseException as exc:
        tmp_path.unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, StoreError):
            raise _failed(path, exc) from None
        raise
