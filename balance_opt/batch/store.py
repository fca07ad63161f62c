"""The task store: one JSON record per finished task, written atomically, checksummed, locked.

A record lives at ``<root>/<kind>/<key>.json``. It is written to a temporary file, synced
and renamed (``os.replace``), so that a reader sees either the whole record or none; it
carries the sha256 of its own content, so that an edited or damaged record is recognised
(and computed again) rather than served. ``<root>/FORMAT`` names the record format; a store
written by an older format is reported once and its records are not reused.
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
from balance_opt.errors import StoreBusy, StoreError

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


class TaskStore:
    """Task records as ``<root>/<kind>/<key>.json``, each written atomically with a checksum of
    its content. A record whose checksum or result does not hold is *damaged*: reported and
    computed again (then overwritten). ``check(kind, result)`` says why a stored result cannot be
    used (a study passes the result schema of its task kinds, :func:`balance_opt.batch.tasks.result_problem`;
    None: any result that passes the checksum is used)."""

    def __init__(self, root: str | Path, check: Callable[[str, Any], str | None] | None = None):
        self.root = Path(root)
        self.check = check or (lambda kind, result: None)

    def path(self, kind: str, key: str) -> Path:
        return self.root / kind / f"{key}.json"

    def get(self, kind: str, key: str) -> dict | None:
        """The stored record of a task, or None (absent, unreadable or damaged)."""
        return self.lookup(kind, key)[0]

    def lookup(self, kind: str, key: str) -> tuple[dict | None, str | None]:
        """``(record, None)`` for a sound record, ``(None, None)`` when there is none, and
        ``(None, why)`` for a damaged one (unreadable, wrong key, checksum, result schema)."""
        path = self.path(kind, key)
        try:
            text = path.read_text()
        except FileNotFoundError:
            return None, None
        except (OSError, UnicodeDecodeError) as exc:
            return None, f"unreadable ({type(exc).__name__})"
        try:
            record = json.loads(text)
        except ValueError:
            return None, "not valid JSON (truncated?)"
        if not isinstance(record, dict) or record.get("key") != key or record.get("kind") != kind:
            return None, "its kind or key does not match its file name"
        if record.get("checksum") != checksum(record):
            return None, "its checksum does not match its content (edited or damaged)"
        if record.get("status") == "ok" and (why := self.check(kind, record.get("result"))) is not None:
            return None, why
        return record, None

    def put(self, record: dict) -> Path:
        """Write one record atomically (see the module docstring); raises StoreError when it cannot."""
        path = self.path(record["kind"], record["key"])
        record = plain(record)
        record["checksum"] = checksum(record)
        try:  # no partial file is left behind (a full disk, an interruption)
            path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_write(path, fsync=True) as fh:
                json.dump(record, fh, separators=(",", ":"), allow_nan=False)
        except OSError as exc:
            raise StoreError(exc.errno, f"cannot write the task record {path}: {exc.strerror or exc}") from exc
        return path

    def count(self) -> int:
        """How many task records the store holds."""
        return sum(1 for _ in self.root.glob("*/*.json")) if self.root.exists() else 0

    def format_notice(self) -> str | None:
        """A one-line notice when the store holds records of an older format (not reused), else None;
        marks the store with the current format."""
        marker = self.root / "FORMAT"
        try:
            found = marker.read_text().strip()
        except OSError:
            found = None
        notice = None
        if found != str(RECORD_FORMAT) and self.count():
            old = f"format {found}" if found else "an older format"
            notice = (f"{self.root} holds task records of {old}; this version (record format {RECORD_FORMAT}) does "
                      f"not reuse them: every task is computed again (delete {self.root} to free the space)")
        if found != str(RECORD_FORMAT):
            try:
                self.root.mkdir(parents=True, exist_ok=True)
                marker.write_text(f"{RECORD_FORMAT}\n")
            except OSError as exc:
                raise StoreError(exc.errno, f"cannot write {marker}: {exc.strerror or exc}") from exc
        return notice

    def lock(self) -> StoreLock:
        """Hold the store for this process (see :class:`StoreLock`)."""
        return StoreLock(self.root)


class StoreLock:
    """An exclusive lock on a task store (``<root>/.lock``, held with filelock), held while a run writes it:
    a second run on the same store is refused at once with the pid of the holder (``<root>/.lock.pid``).
    The lock ends with its process, however that ends (a killed run leaves no stale lock)."""

    def __init__(self, root: Path):
        self.path = Path(root) / ".lock"
        self.pid_path = Path(root) / ".lock.pid"
        self.lock: filelock.BaseFileLock | None = None

    def __enter__(self) -> StoreLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        lock = filelock.FileLock(self.path, timeout=0)
        try:
            lock.acquire()
        except filelock.Timeout:
            try:
                holder = self.pid_path.read_text().strip() or "unknown"
            except OSError:
                holder = "unknown"
            raise StoreBusy(f"{self.path.parent} is in use by another running study (pid {holder}); wait for it to "
                            f"finish (its results are then reused) or give another --out") from None
        self.pid_path.write_text(f"{os.getpid()}\n")
        self.lock = lock
        return self

    def __exit__(self, *exc) -> None:
        if self.lock is not None:
            self.lock.release()
            self.lock = None
