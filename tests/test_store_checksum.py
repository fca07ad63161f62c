"""The task store's checksum, in process: a record edited on disk without its checksum being
updated is reported damaged and not served (by ``lookup``/``get``, and by the runner, which
computes it again); the checksum is the sha256 of the record's canonical JSON without the
checksum field, recomputed here with hashlib and json alone, so that a record edited *with* its
checksum recomputed that way is served (the check looks at the content, not at the file)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import ClassVar

from balance_opt.batch import runner, tasks
from balance_opt.batch.store import TaskStore

RECORD = {"kind": "bound", "key": "k0123", "status": "ok", "result": {"p_plus": 31.25, "p_minus": -28.5}}


def sha256_of(record: dict) -> str:
    """The documented checksum, independently: sha256 of sorted-key, space-free JSON without 'checksum'."""
    body = {k: v for k, v in record.items() if k != "checksum"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def edit_on_disk(store: TaskStore, kind: str, key: str, change, rechecksum: bool = False) -> dict:
    path = store.path(kind, key)
    record = json.loads(path.read_text())
    change(record)
    if rechecksum:
        record["checksum"] = sha256_of(record)
    path.write_text(json.dumps(record))
    return record


def test_a_stored_record_is_served_as_written_with_the_sha256_of_its_content(tmp_path):
    store = TaskStore(tmp_path)
    store.put(dict(RECORD))
    on_disk = json.loads(store.path("bound", "k0123").read_text())
    assert on_disk["checksum"] == sha256_of(on_disk)
    record, why = store.lookup("bound", "k0123")
    assert why is None and {k: v for k, v in record.items() if k != "checksum"} == RECORD


def test_a_record_edited_without_updating_its_checksum_is_reported_damaged_and_not_served(tmp_path):
    store = TaskStore(tmp_path)
    store.put(dict(RECORD))
    edited = edit_on_disk(store, "bound", "k0123", lambda r: r["result"].update(p_plus=99.0))
    assert edited["checksum"] != sha256_of(edited)  # the premise: the content no longer matches
    record, why = store.lookup("bound", "k0123")
    assert record is None, f"an edited record was served: {record}"
    assert why is not None and "checksum" in why
    assert store.get("bound", "k0123") is None


def test_a_record_whose_checksum_is_edited_alone_is_reported_damaged(tmp_path):
    store = TaskStore(tmp_path)
    store.put(dict(RECORD))
    edit_on_disk(store, "bound", "k0123", lambda r: r.update(checksum="0" * 64))
    record, why = store.lookup("bound", "k0123")
    assert record is None and why is not None and "checksum" in why


def test_a_record_edited_with_its_checksum_recomputed_is_served(tmp_path):
    store = TaskStore(tmp_path)
    store.put(dict(RECORD))
    edit_on_disk(store, "bound", "k0123", lambda r: r["result"].update(p_plus=99.0), rechecksum=True)
    record, why = store.lookup("bound", "k0123")
    assert why is None and record["result"]["p_plus"] == 99.0


@dataclass(frozen=True)
class Cube(tasks.Task):
    """x^3, plain arithmetic."""

    kind: ClassVar[str] = "cube"
    result_schema: ClassVar[dict[str, str]] = {"y": "num"}

    x: float

    def run(self) -> dict:
        return {"y": self.x ** 3}


def test_the_runner_computes_an_edited_record_again_rather_than_reusing_it(tmp_path):
    store = TaskStore(tmp_path, check=lambda kind, result: None)
    specs = [runner.Spec("a", "cube", lambda deps: Cube(2.0), (), "cube")]
    first = runner.run(specs, store, workers=0, progress=False, log=lambda msg: None)
    key = first.records["a"].key
    assert first.records["a"].result == {"y": 8.0}
    edit_on_disk(store, "cube", key, lambda r: r["result"].update(y=27.0))
    said: list[str] = []
    again = runner.run(specs, store, workers=0, progress=False, log=said.append)
    assert again.records["a"].cached is False and again.records["a"].result == {"y": 8.0}, again.records["a"]
    assert any("damaged task record" in m and "checksum" in m for m in said), said
    assert store.get("cube", key)["result"] == {"y": 8.0}  # overwritten with the computed result
