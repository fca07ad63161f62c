"""The task store: one JSON record per finished task, written atomically, checksummed, locked.

A record lives at ``<root>/<kind>/<key>.json``. It is written to a temporary file, synced
and renamed (``os.replace``), so that a reader sees either the whole record or none; it
carries the sha256 of its own content, so that an edited or damaged record is recognised
(and computed again) rather than served, and the inputs of its task, so that a record is served
only to the task it was computed for. ``<root>/FORMAT`` names the record format; a store marked
with another format is reported once, and a record whose own ``format`` is not this version's is
never reused. No write follows a symbolic link inside the results folder that holds the store
(:mod:`balance_opt._util.confined`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import filelock
import numpy as np

from balance_opt._util.atomic import atomic_write
from balance_opt._util.confined import check_path, make_dirs
from balance_opt._util.textfiles import read_bytes
from balance_opt.errors import StoreBusy

__all__ = [
    "RECORD_FORMAT",
    "StoreLock",
    "TaskStore",
    "canonical",
    "checksum",
    "nonfinite",
    "plain",
]

# 2: every record carries the checksum of its content; 3: typed tasks (inputs are a task's fields)
RECORD_FORMAT = 3


def plain(value: Any) -> Any:
    """Plain JSON data from numpy arrays and scalars, tuples and dataclass dicts; non-finite floats -> None."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    return value


def canonical(value: Any) -> str:
    """Canonical JSON: sorted keys, no spaces, floats as their shortest repr."""
    return json.dumps(plain(value), sort_keys=True, separators=(",", ":"), allow_nan=False)


def nonfinite(value: Any, path: str = "") -> str | None:
    """The path of the first NaN or infinity in nested data (``samples.q[3]``), or None."""
    if isinstance(value, dict):
        for k, v in value.items():
            if (hit := nonfinite(v, f"{path}.{k}" if path else str(k))) is not None:
                return hit
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            if (hit := nonfinite(v, f"{path}[{i}]")) is not None:
                return hit
    elif isinstance(value, np.ndarray):
        if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            return path
    elif isinstance(value, (float, np.floating)) and not math.isfinite(float(value)):
        return path
    return None


def checksum(record: dict) -> str:
    """sha256 of a record's canonical JSON without its own ``checksum`` field."""
    return hashlib.sha256(canonical({k: v for k, v in record.items() if k != "checksum"}).encode()).hexdigest()


MAX_RECORD_BYTES = 2**31  # [bytes] a record file larger than this is damaged (trajectories are the largest)


class TaskStore:
    """Task records as ``<root>/<kind>/<key>.json``, each written atomically with a checksum of
    its content. A record whose checksum or result does not hold is *damaged*: reported and
    computed again (then overwritten). ``check(kind, result)`` says why a stored result cannot be
    used (a study passes the result schema of its task kinds, :func:`balance_opt.batch.tasks.result_problem`;
    None: any result that passes the checksum is used).

    ``within`` is the results folder the store lies in [default: the folder that holds ``root``]: no
    write of the store follows a symbolic link below it (the store's own folder included)."""

    def __init__(self, root: str | Path, check: Callable[[str, Any], str | None] | None = None,
                 within: str | Path | None = None):
        self.root = Path(root)
        self.check = check or (lambda kind, result: None)
        self.within = Path(within) if within is not None else self.root.parent

    def path(self, kind: str, key: str) -> Path:
        return self.root / kind / f"{key}.json"

    def get(self, kind: str, key: str) -> dict | None:
        """The stored record of a task, or None (absent, unreadable or damaged)."""
        return self.lookup(kind, key)[0]

    def lookup(self, kind: str, key: str, inputs: Any = None,
               check: Callable[[Any], str | None] | None = None) -> tuple[dict | None, str | None]:
        """``(record, None)`` for a sound record, ``(None, None)`` when there is none, and
        ``(None, why)`` for a damaged one (unreadable, wrong key, checksum, another record format,
        inputs of another task, result schema).

        Parameters
        ----------
        kind, key : str
            The task's kind and store key.
        inputs : Any, optional
            The task's canonical inputs (:meth:`balance_opt.batch.tasks.Task.inputs`): a record is
            served only if its stored ``inputs`` are these (None: not compared).
        check : callable, optional
            ``check(result)``: why an ``ok`` result cannot be this task's (shapes the task fixes), or
            None; called after the store's own ``check(kind, result)``.

        Returns
        -------
        tuple
            ``(record or None, why it is damaged or None)``.
        """
        path = self.path(kind, key)
        try:
            if not os.path.lexists(path):
                return None, None
            data = read_bytes(path, MAX_RECORD_BYTES, "task record", OSError)
            text = data.decode("utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            said = str(exc).removeprefix(f"{path}: ") if isinstance(exc, OSError) else type(exc).__name__
            return None, f"unreadable ({said})"
        try:
            record = json.loads(text)
        except ValueError:
            return None, "not valid JSON (truncated?)"
        if not isinstance(record, dict) or record.get("key") != key or record.get("kind") != kind:
            return None, "its kind or key does not match its file name"
        if record.get("checksum") != checksum(record):
            return None, "its checksum does not match its content (edited or damaged)"
        if "format" in record and record["format"] != RECORD_FORMAT:
            return None, (f"it is of record format {record['format']!r:.20}; this version reuses format "
                          f"{RECORD_FORMAT} only")
        if inputs is not None and canonical(record.get("inputs")) != canonical(inputs):
            return None, "its stored inputs are not this task's (a record of another task, renamed?)"
        if record.get("status") == "ok":
            result = record.get("result")
            why = self.check(kind, result)
            if why is None and check is not None:
                why = check(result)
            if why is not None:
                return None, why
        return record, None

    def put(self, record: dict) -> Path:
        """Write one record atomically (see the module docstring); raises StoreError when it cannot."""
        path = self.path(record["kind"], record["key"])
        record = plain(record)
        record["checksum"] = checksum(record)
        # no partial file is left behind (a full disk, an interruption), no link followed (StoreError)
        with atomic_write(path, fsync=True, root=self.within) as fh:
            json.dump(record, fh, separators=(",", ":"), allow_nan=False)
        return path

    def count(self) -> int:
        """How many task records the store holds."""
        return sum(1 for _ in self.root.glob("*/*.json")) if self.root.exists() else 0

    def format_notice(self) -> str | None:
        """A one-line notice when the store is marked with another record format, else None; marks the
        store with the current format. What the notice says is what :meth:`lookup` does: each record
        names its own format, and one of another format is not reused (it is computed again)."""
        marker = self.root / "FORMAT"
        try:
            found: str | None = read_bytes(marker, 1000, "format marker", OSError).decode("utf-8", "replace").strip()
        except OSError:
            found = None
        notice = None
        if found != str(RECORD_FORMAT) and self.count():
            old = f"format {found[:20]!r}" if found else "an older format"
            notice = (f"{self.root} is marked as holding task records of {old}; this version (record format "
                      f"{RECORD_FORMAT}) reuses only the records that are of format {RECORD_FORMAT} themselves (each "
                      f"record names its format): those of another format are computed again (delete {self.root} "
                      f"to free their space)")
        if found != str(RECORD_FORMAT):
            with atomic_write(marker, root=self.within) as fh:
                fh.write(f"{RECORD_FORMAT}\n")
        return notice

    def lock(self) -> StoreLock:
        """Hold the store for this process (see :class:`StoreLock`)."""
        return StoreLock(self.root, self.within)


class StoreLock:
    """An exclusive lock on a task store (``<root>/.lock``, held with filelock), held while a run writes it:
    a second run on the same store is refused at once with the pid of the holder (``<root>/.lock.pid``).
    The lock ends with its process, however that ends (a killed run leaves no stale lock)."""

    def __init__(self, root: Path, within: Path | None = None):
        self.path = Path(root) / ".lock"
        self.pid_path = Path(root) / ".lock.pid"
        self.within = Path(within) if within is not None else Path(root).parent
        self.lock: filelock.BaseFileLock | None = None

    def __enter__(self) -> StoreLock:
        make_dirs(self.path.parent, self.within)
        check_path(self.path, self.within)  # filelock opens the lock file by its name (O_TRUNC): no link there
        lock = filelock.FileLock(self.path, timeout=0)
        try:
            lock.acquire()
        except filelock.Timeout:
            try:
                holder = read_bytes(self.pid_path, 100, "pid file", OSError).decode("ascii", "replace").strip() \
                    or "unknown"
            except OSError:
                holder = "unknown"
            raise StoreBusy(f"{self.path.parent} is in use by another running study (pid {holder}); wait for it to "
                            f"finish (its results are then reused) or give another --out") from None
        try:
            with atomic_write(self.pid_path, root=self.within) as fh:
                fh.write(f"{os.getpid()}\n")
        except BaseException:
            lock.release()
            raise
        self.lock = lock
        return self

    def __exit__(self, *exc) -> None:
        if self.lock is not None:
            self.lock.release()
            self.lock = None
