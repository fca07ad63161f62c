"""A stored record is served only to the task it was computed for, and only with the shapes that task fixes.

* a record whose stored ``inputs`` are not the planned task's canonical inputs (records swapped between
  files, their key fields and checksums rewritten to match) is reported and computed again;
* a result that passes its kind's schema but not the task's shapes (a pose ``q`` of 2 angles for a
  3-link robot) is reported and computed again, so that a rerun repairs it instead of failing the same
  way for ever;
* a store marked with another ``FORMAT`` says what happens, and does it: a record of another format is
  not reused, one of this format is.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import pytest

from balance_opt.batch import runner, tasks
from balance_opt.batch.store import RECORD_FORMAT, TaskStore
from balance_opt.robot.model import Robot

TWO_BOUNDS = """\
study: two
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr, atr], tol: 0.05, check: false}
simulation: {horizon: 1.0}
optimiser: {starts: 1}
"""


def rewrite(path: Path, change) -> None:
    """Edit a record on disk and recompute its checksum as documented (sha256 of its canonical JSON
    without the checksum): a forgery the checksum alone cannot catch."""
    record = json.loads(path.read_text())
    change(record)
    body = {k: v for k, v in record.items() if k != "checksum"}
    record["checksum"] = hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    path.write_text(json.dumps(record))


@dataclass(frozen=True)
class Cube(tasks.Task):
    """x^3, plain arithmetic."""

    kind: ClassVar[str] = "cube"
    result_schema: ClassVar[dict[str, str]] = {"y": "num"}

    x: float

    def run(self) -> dict:
        return {"y": self.x ** 3}


def _cubes(*xs: float) -> list[runner.Spec]:
    return [runner.Spec(f"cube{x:g}", "cube", lambda deps, x=x: Cube(x), (), "cube") for x in xs]


def swap(store: TaskStore, kind: str, a: str, b: str) -> None:
    """Put the content of record a in b's file and b's in a's, each with the key of its new file."""
    pa, pb = store.path(kind, a), store.path(kind, b)
    ra, rb = pa.read_text(), pb.read_text()
    pa.write_text(rb)
    pb.write_text(ra)
    rewrite(pa, lambda r: r.update(key=a))
    rewrite(pb, lambda r: r.update(key=b))


# ------------------------------------------------------------------ bound to the inputs
def test_records_swapped_between_tasks_are_computed_again_not_served(tmp_path):
    store = TaskStore(tmp_path / "tasks")
    specs = _cubes(2.0, 3.0)
    first = runner.run(specs, store, workers=0, progress=False, log=lambda msg: None)
    k2, k3 = first.records["cube2"].key, first.records["cube3"].key
    swap(store, "cube", k2, k3)
    assert store.lookup("cube", k2)[1] is None  # the forgery passes the key and checksum checks
    said: list[str] = []
    again = runner.run(specs, store, workers=0, progress=False, log=said.append)
    assert again.records["cube2"].result == {"y": 8.0} and again.records["cube3"].result == {"y": 27.0}
    assert not again.records["cube2"].cached and not again.records["cube3"].cached
    damaged = [m for m in said if m.startswith("damaged task record") and "stored inputs" in m]
    assert len(damaged) == 2 and all("computing cube" in m for m in damaged), said
    said.clear()
    third = runner.run(specs, store, workers=0, progress=False, log=said.append)  # repaired for good
    assert third.records["cube2"].cached and third.records["cube3"].cached and said == []


def test_lookup_compares_the_stored_inputs_with_the_tasks_canonical_ones(tmp_path):
    store = TaskStore(tmp_path)
    task = Cube(2.0)
    store.put({"kind": "cube", "key": "k", "status": "ok", "inputs": task.inputs(), "result": {"y": 8.0}})
    assert store.lookup("cube", "k", inputs=Cube(2.0).inputs())[1] is None  # the same inputs, through JSON
    record, why = store.lookup("cube", "k", inputs=Cube(3.0).inputs())
    assert record is None and "stored inputs are not this task's" in why


@pytest.mark.slow
def test_a_study_recomputes_swapped_bound_records(tmp_path):
    from balance_opt.study.load import load_config
    from balance_opt.study.run import run_config
    from balance_opt.study.tables import read_csv

    cfg = tmp_path / "two.yaml"
    cfg.write_text(TWO_BOUNDS)
    out = tmp_path / "out"
    run_config(load_config(cfg), out=out, workers=0, progress=False, log=lambda msg: None, figures=False)
    truth = {r["strategy"]: r["p_plus"] for r in read_csv(out / "tables" / "bounds.csv")}
    assert truth["lqr"] != truth["atr"]
    keys = {r["id"].split(":")[-2]: r["key"] for r in read_csv(out / "tables" / "tasks.csv") if r["kind"] == "bound"}
    store = TaskStore(out / "tasks")
    swap(store, "bound", keys["lqr"], keys["atr"])
    said: list[str] = []
    run_config(load_config(cfg), out=out, workers=0, progress=False, log=said.append, figures=False)
    assert {r["strategy"]: r["p_plus"] for r in read_csv(out / "tables" / "bounds.csv")} == truth
    assert sum("stored inputs are not this task's" in m for m in said) == 2, said


# ------------------------------------------------------------------ shapes the task fixes
def test_a_pose_result_with_too_few_angles_fails_the_tasks_shapes():
    task = tasks.PoseTask(Robot.atlas(), 0.76, "effort")
    good = {"q": [0.35, 1.25, 1.61], "com": [0.02, 0.76], "effort": 1.0, "tau_ss": [1.0, 2.0, 3.0], "status": "ok",
            "iterations": 3, "optima": [], "failed_starts": [], "evaluations": 9,
            "joints": [[0.0, 0.0], [0.1, 0.4], [0.0, 0.8], [0.1, 1.4]]}
    assert tasks.PoseTask.result_problem(good) is None and task.stored_problem(good) is None
    short = good | {"q": [0.35, 1.25]}
    assert tasks.PoseTask.result_problem(short) is None  # the kind's schema alone cannot tell
    assert task.stored_problem(short) == "result.q has 2 entries, not 3"
    assert "tau_ss" in task.stored_problem(good | {"tau_ss": [1.0]})
    assert "joints" in task.stored_problem(good | {"joints": [[0.0, 0.0]] * 3})
    outcome = {"push": 20.0, "survived": True, "reason": "survived", "t_fail": None, "peak_cop": 0.1,
               "cop_range": [0.0, 0.1], "last_switch_s": None, "effort": 1.0, "effort_rel": 1.0, "min_fy": 800.0,
               "alpha_range": [1.0, 1.0]}
    q = (0.35, 1.25, 1.61)
    for locked, n in ((False, 3), (True, 1)):  # a joint-locked push simulates the one-link model
        push = tasks.TrajectoryTask(Robot.atlas(), q, "atr", locked=locked, push=20.0, samples=False)
        fits = {"outcome": outcome | {"peak_tau": [1.0] * n}, "q_ref": [0.5] * n, "n": n}
        assert push.stored_problem(fits) is None
        wrong = 4 - n
        assert "result.n" in push.stored_problem(fits | {"n": wrong})
        assert "q_ref" in push.stored_problem(fits | {"q_ref": [0.5] * wrong})
        assert "peak_tau" in push.stored_problem(fits | {"outcome": outcome | {"peak_tau": [1.0] * wrong}})
    row = tasks.MapRowTask(Robot.atlas(), (0.35, 1.25, 1.61), "atr", pushes=(10.0, 20.0))
    result = {"pushes": [10.0, 20.0], "reasons": ["survived", "fall"], "p_plus": 15.0, "p_minus": -9.0}
    assert row.stored_problem(result) is None
    assert "reasons" in row.stored_problem(result | {"reasons": ["survived"]})
    assert "pushes" in row.stored_problem(result | {"pushes": [10.0, 30.0]})


@pytest.mark.slow
def test_a_stored_pose_with_a_short_q_is_computed_again_and_the_study_succeeds(tmp_path):
    from balance_opt.study.load import load_config
    from balance_opt.study.run import run_config
    from balance_opt.study.tables import read_csv

    cfg = tmp_path / "two.yaml"
    cfg.write_text(TWO_BOUNDS)
    out = tmp_path / "out"
    run_config(load_config(cfg), out=out, workers=0, progress=False, log=lambda msg: None, figures=False)
    truth = read_csv(out / "tables" / "bounds.csv")
    (pose,) = sorted((out / "tasks" / "pose").glob("*.json"))
    rewrite(pose, lambda r: r["result"].update(q=r["result"]["q"][:2]))
    said: list[str] = []
    top = run_config(load_config(cfg), out=out, workers=0, progress=False, log=said.append, figures=False)
    assert not top["failures"], top["failures"]
    assert any(f"damaged task record {pose}" in m and "result.q has 2 entries, not 3" in m for m in said), said
    assert [r["p_plus"] for r in read_csv(out / "tables" / "bounds.csv")] == [r["p_plus"] for r in truth]
    assert len(json.loads(pose.read_text())["result"]["q"]) == 3  # repaired on disk


# ------------------------------------------------------------------ the FORMAT notice says what happens
def test_a_store_marked_with_another_format_reuses_only_records_of_this_format_and_says_so(tmp_path):
    root = tmp_path / "tasks"
    store = TaskStore(root)
    specs = _cubes(2.0, 3.0)
    first = runner.run(specs, store, workers=0, progress=False, log=lambda msg: None)
    old = store.path("cube", first.records["cube3"].key)
    rewrite(old, lambda r: r.update(format=RECORD_FORMAT - 1))
    (root / "FORMAT").write_text(f"{RECORD_FORMAT - 1}\n")
    said: list[str] = []
    again = runner.run(specs, store, workers=0, progress=False, log=said.append)
    notice = [m for m in said if "FORMAT" in m or "is marked as holding" in m]
    assert len(notice) == 1 and f"format '{RECORD_FORMAT - 1}'" in notice[0], said
    assert f"reuses only the records that are of format {RECORD_FORMAT}" in notice[0]
    assert "every task is computed again" not in notice[0]
    assert again.records["cube2"].cached, "a record of this format is reused, as the notice says"
    assert not again.records["cube3"].cached, "a record of another format is computed again, as the notice says"
    assert any(f"record format {RECORD_FORMAT - 1}" in m and str(old) in m for m in said), said
    assert (root / "FORMAT").read_text() == f"{RECORD_FORMAT}\n"
