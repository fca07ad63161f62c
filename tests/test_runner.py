"""The generic runner without a study: the task graph (readiness, sharing, blocking, refused
plans), typed task inputs, and a local pool ended through the pids its workers report."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import ClassVar

import pytest

from balance_opt.batch import runner, tasks
from balance_opt._util.executors import LocalPool


@dataclass(frozen=True)
class Square(tasks.Task):
    """A task of plain arithmetic: x^2 (fails for x < 0)."""

    kind: ClassVar[str] = "square"
    result_schema: ClassVar[dict[str, str]] = {"y": "num"}

    x: float

    def run(self) -> dict:
        if self.x < 0:
            raise ValueError("no negative numbers here")
        return {"y": self.x * self.x}


def quiet(msg: str) -> None:
    pass


def _spec(sid: str, build, deps=()) -> runner.Spec:
    return runner.Spec(sid, "square", build, tuple(deps), "square")


def test_the_graph_runs_dependents_with_their_inputs_shares_equal_tasks_and_blocks_after_a_failure(tmp_path):
    store = runner.TaskStore(tmp_path, check=lambda kind, result: None)
    specs = [
        _spec("a", lambda deps: Square(3.0)),
        _spec("b", lambda deps: Square(deps["a"]["y"]), ["a"]),  # 9^2
        _spec("c", lambda deps: Square(3.0)),  # the same task as a
        _spec("bad", lambda deps: Square(-1.0)),
        _spec("after_bad", lambda deps: Square(deps["bad"]["y"]), ["bad"]),
        _spec("typo", lambda deps: Square(z=1.0)),  # a misspelt input: refused where it is built
    ]
    summary = runner.run(specs, store, workers=0, progress=False, log=quiet)
    rec = summary.records
    assert rec["b"].result == {"y": 81.0} and rec["c"].key == rec["a"].key
    assert rec["bad"].status == "failed" and "no negative numbers here" in rec["bad"].reason
    assert rec["after_bad"].status == "blocked" and rec["after_bad"].reason == "needs bad, which failed"
    assert rec["typo"].status == "failed" and rec["typo"].reason.startswith("cannot build inputs: TypeError")
    assert summary.by_kind()["square"]["distinct"] == 5  # a and c are one task
    again = runner.run(specs, store, workers=0, progress=False, log=quiet)
    assert [again.records[s].cached for s in ("a", "b", "c")] == [True, True, True]
    assert again.records["bad"].cached is False  # a failure is run again


@pytest.mark.parametrize("specs, words", [
    ([_spec("a", None), _spec("a", None)], "duplicate task ids"),
    ([_spec("a", None, ["nowhere"])], "depends on unknown tasks ['nowhere']"),
    ([_spec("a", None, ["b"]), _spec("b", None, ["a"])], "cycle of dependencies"),
])
def test_a_broken_plan_is_refused_before_anything_runs(tmp_path, specs, words):
    with pytest.raises(ValueError, match=None) as err:
        runner.run(specs, runner.TaskStore(tmp_path), workers=0, progress=False, log=quiet)
    assert words in str(err.value)
    assert not (tmp_path / "square").exists()


def _alive(pid: int) -> bool:
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except OSError:
        return False


@pytest.mark.slow
def test_a_local_pool_knows_its_workers_and_ends_them_at_once():
    pool = LocalPool(2)
    try:
        futures = [pool.submit(time.sleep, 0.5) for _ in range(2)]
        end = time.monotonic() + 60
        while len(pool.worker_pids()) < 2 and time.monotonic() < end:
            time.sleep(0.05)
        pids = pool.worker_pids()
        assert len(pids) == 2 and os.getpid() not in pids and all(_alive(p) for p in pids)
        [f.result(timeout=60) for f in futures]
        futures = [pool.submit(time.sleep, 3600) for _ in range(2)]  # close must not wait for these
    finally:
        pool.close(terminate=True)
    assert not any(_alive(p) for p in pids)
