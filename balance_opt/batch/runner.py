"""The study runner: a graph of typed tasks, run in parallel, stored as they finish, resumable.

A study is planned as :class:`Spec` s: a task (:mod:`balance_opt.batch.tasks`) before its inputs are
known, with the specs whose results it needs (a bound needs its pose). :func:`run` executes that
graph (stdlib ``graphlib`` decides which specs are ready) on a backend
(:mod:`balance_opt._util.executors`: this process with ``workers=0``, local processes, one per core by
default, or a Dask cluster with ``scheduler="tcp://host:port"``) with a :class:`TaskStore`.

Every finished task is written at once, atomically, to ``<store>/<kind>/<key>.json``
(:mod:`balance_opt.batch.store`); the key hashes the task's inputs, the toolkit version and the code
fingerprint (:meth:`balance_opt.batch.tasks.Task.key`). A task whose record exists is not run again; a
task that failed (an exception such as an IPOPT failure, non-finite numbers from a diverging
simulation, a worker process that died) is stored with its reason, reported, and run again on
the next invocation; the specs that need it are ``blocked``. Interrupting a run (Ctrl-C,
SIGTERM, a killed process) loses at most the tasks that were running.
"""

from __future__ import annotations

import concurrent.futures as cf
import graphlib
import heapq
import itertools
import logging
import math
import os
import time
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

from balance_opt._util.executors import Backend, default_workers, make_backend
from balance_opt._util.interrupts import sigterm_as_interrupt
from balance_opt._util.progress import Progress
from balance_opt.batch.store import RECORD_FORMAT, TaskStore, canonical, checksum, plain
from balance_opt.batch.tasks import (
    TASKS,
    BoundTask,
    MapRowTask,
    PoseTask,
    Task,
    TrajectoryTask,
    code_fingerprint,
    execute,
    result_problem,
)
from balance_opt.dynamics.compiled import Compiled, compile_summary
from balance_opt.errors import SchedulerLost, StoreError
from balance_opt.version import __version__

__all__ = [
    "RECORD_FORMAT",
    "TASKS",
    "BoundTask",
    "MapRowTask",
    "PoseTask",
    "Record",
    "RunSummary",
    "Spec",
    "Task",
    "TaskStore",
    "TrajectoryTask",
    "canonical",
    "checksum",
    "code_fingerprint",
    "default_workers",
    "execute",
    "plain",
    "result_problem",
    "run",
]

logger = logging.getLogger(__name__)

MAX_ATTEMPTS = 2  # a task in flight when a worker process dies is tried once more in the same run
SCHEDULER_GRACE = 10.0  # [s] a Dask client that stays disconnected this long: the scheduler is lost


# --------------------------------------------------------------------- specs
@dataclass
class Spec:
    """A task before its inputs are known.

    ``build`` turns the results of the specs named in ``deps`` (spec id -> result dict) into the
    task (a :class:`balance_opt.batch.tasks.Task` of kind ``kind``); ``cost`` is its class for the
    time-left estimate (``pose:effort``, ``pose:robust``, ``bound``, ...); ``meta`` is what the
    result tables say about it (pose, height, strategy, ...)."""

    id: str
    kind: str
    build: Callable[[dict[str, dict]], Task]
    deps: tuple[str, ...] = ()
    cost: str = ""
    meta: dict = field(default_factory=dict)


@dataclass
class Record:
    """What became of one spec: status ``ok`` / ``failed`` / ``blocked`` (a dependency failed)."""

    spec: Spec
    status: str
    key: str | None = None
    result: dict | None = None
    reason: str | None = None
    seconds: float = 0.0
    cached: bool = False


@dataclass
class RunSummary:
    records: dict[str, Record]
    wall_s: float
    workers: int
    scheduler: str

    def by_kind(self) -> dict[str, dict]:
        """Per task kind: ``tasks`` (specs), ``distinct`` tasks (specs of a suite may share one), how many
        distinct tasks were ``computed`` in this run or ``cached`` (reused), ``failed``, ``blocked``, and
        ``task_seconds``, the time the distinct tasks took when they were computed."""
        out: dict[str, dict] = {}
        seen: set[str] = set()
        for rec in self.records.values():
            d = out.setdefault(rec.spec.kind, {"tasks": 0, "distinct": 0, "computed": 0, "cached": 0, "failed": 0,
                                               "blocked": 0, "task_seconds": 0.0})
            d["tasks"] += 1
            if rec.key is not None and rec.key in seen:
                continue  # a task shared by several specs counts once
            if rec.key is not None:
                seen.add(rec.key)
            d["distinct"] += 1
            if rec.status == "ok":
                d["cached" if rec.cached else "computed"] += 1
            else:
                d[rec.status] += 1
            d["task_seconds"] += rec.seconds
        return out

    def failures(self) -> list[Record]:
        return [r for r in self.records.values() if r.status != "ok"]


# ----------------------------------------------------------------- the graph
@dataclass
class _Pending:
    """A distinct task (one key) waiting, queued or running, with the specs that want its result."""

    task: Task
    specs: list[Spec]
    attempts: int = 0
    started: float = 0.0


def _check_plan(specs: list[Spec]) -> graphlib.TopologicalSorter:
    by_id = {s.id: s for s in specs}
    if len(by_id) != len(specs):
        raise ValueError("duplicate task ids in the study plan")
    for s in specs:
        missing = [d for d in s.deps if d not in by_id]
        if missing:
            raise ValueError(f"task {s.id} depends on unknown tasks {missing}")
    graph = graphlib.TopologicalSorter({s.id: s.deps for s in specs})
    try:
        graph.prepare()
    except graphlib.CycleError as exc:
        raise ValueError(f"the study plan has a cycle of dependencies: {exc.args[1]}") from None
    return graph


class _Run:
    """One execution of a task graph: resolves ready specs to tasks (reusing stored ones), keeps
    at most one task per worker in flight, stores each as it finishes."""

    def __init__(self, specs: list[Spec], store: TaskStore, backend: Backend, bar: Progress, log, scheduler):
        self.specs = {s.id: s for s in specs}
        self.graph = _check_plan(specs)
        self.store, self.backend, self.bar, self.log, self.scheduler = store, backend, bar, log, scheduler
        self.records: dict[str, Record] = {}
        self.unresolved = set(self.specs)
        self.pending: dict[str, _Pending] = {}  # key -> task not finished yet
        self.finished: dict[str, Record] = {}  # key -> what it gave (shared by every spec of that key)
        self.ready: list[tuple] = []  # heap of (not a pose, expected seconds (+/-), order, key)
        self.inflight: dict[cf.Future, str] = {}
        self.order = itertools.count()
        self.lost_since: float | None = None
        self.compiled: list[Compiled] = []  # libraries the worker processes compiled
        self.compilers: set[tuple] = set()  # (host, pid) of each process that compiled some

    # -- specs
    def settle(self, spec: Spec, rec: Record) -> None:
        self.records[spec.id] = rec
        self.graph.done(spec.id)
        if rec.status != "ok":
            self.bar.failed += 1

    def resolve(self, sid: str) -> None:
        """A spec whose dependencies are settled: blocked, reused, attached to a pending task, or queued."""
        spec = self.specs[sid]
        self.unresolved.discard(sid)
        bad = next((self.records[d] for d in spec.deps if self.records[d].status != "ok"), None)
        if bad is not None:
            return self.settle(spec, Record(spec, "blocked", reason=f"needs {bad.spec.id}, which {bad.status}"))
        try:
            results: dict[str, dict] = {}
            for dep in spec.deps:
                result = self.records[dep].result
                assert result is not None, dep  # every dependency is ok (above) and an ok record has its result
                results[dep] = result
            task = spec.build(results)
            if task.kind != spec.kind:
                raise TypeError(f"the spec builds a {task.kind} task, not a {spec.kind} task")
            key = task.key()
        except Exception as exc:  # noqa: BLE001 - a bad dependency result
            return self.settle(spec, Record(spec, "failed", reason=f"cannot build inputs: {type(exc).__name__}: {exc}"))
        if key in self.finished:
            d = self.finished[key]
            return self.settle(spec, Record(spec, d.status, key, d.result, d.reason, d.seconds, d.cached))
        if key in self.pending:  # the same task is already waiting or running
            return self.pending[key].specs.append(spec)
        # served only to the task it was computed for (its stored inputs), with the shapes this task fixes
        stored, damage = self.store.lookup(task.kind, key, inputs=task.inputs(), check=task.stored_problem)
        if damage is not None:
            self.log(f"damaged task record {self.store.path(task.kind, key)}: {damage}; computing {spec.id} again")
        if stored is not None and stored.get("status") == "ok":
            rec = Record(spec, "ok", key, stored["result"], None, float(stored.get("seconds", 0.0)), True)
            self.finished[key] = rec
            self.bar.observe(spec.cost, rec.seconds)
            return self.settle(spec, rec)
        self.pending[key] = _Pending(task, [spec])
        self.queue(key)

    def queue(self, key: str, first: bool = False) -> None:
        # poses first, the quick ones (least effort) before the long ones since they unlock the most work;
        # then the others, longest first, so that short ones fill the end
        spec = self.pending[key].specs[0]
        cost = self.bar.expected(spec.cost)
        is_pose = spec.kind == "pose"
        prio = (False, -math.inf) if first else (not is_pose, cost if is_pose else -cost)
        heapq.heappush(self.ready, (*prio, next(self.order), key))

    # -- tasks
    def submit_ready(self) -> None:
        # only as many tasks in flight as there are workers, so that "running" means running and the
        # order of the ready queue is the order of execution
        while self.ready and len(self.inflight) < self.backend.workers:
            key = heapq.heappop(self.ready)[-1]
            p = self.pending[key]
            p.attempts += 1
            try:
                fut = self.backend.submit(execute, p.task)
            except BrokenProcessPool:  # a worker died while the pool was idle
                return self.restart([key])
            self.inflight[fut] = key
            p.started = time.perf_counter()

    def complete(self, key: str, outcome: dict) -> None:
        p = self.pending.pop(key)
        outcome = dict(outcome)
        if outcome.get("pid") != os.getpid():  # what this process compiled, the command itself reports
            self.compiled += [Compiled(**c) for c in outcome.get("compiled") or []]
            self.compilers.add((outcome.get("host"), outcome.get("pid")))
        outcome.pop("compiled", None)
        spec0 = p.specs[0]
        record = {"format": RECORD_FORMAT, "kind": p.task.kind, "key": key, "version": __version__,
                  "code": code_fingerprint(), "inputs": p.task.inputs(), "cost": spec0.cost,
                  "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")} | outcome
        self.store.put(record)
        seconds = float(outcome.get("seconds", 0.0))
        self.bar.observe(spec0.cost, seconds)
        status = "ok" if outcome["status"] == "ok" else "failed"
        self.finished[key] = Record(spec0, status, key, outcome.get("result"), outcome.get("reason"), seconds)
        for spec in p.specs:
            self.settle(spec, Record(spec, status, key, outcome.get("result"), outcome.get("reason"), seconds, False))
            if status != "ok":
                self.log(f"task failed: {spec.id}: {outcome.get('reason')}")

    def restart(self, victims: list[str]) -> None:
        """A worker process died: start a new pool and queue the tasks it took down again."""
        victims = victims + list(self.inflight.values())
        self.inflight.clear()
        self.backend.restart()
        self.log(f"a worker process died; restarted {self.backend.description}, retrying {len(victims)} task(s)")
        for key in victims:
            if self.pending[key].attempts >= MAX_ATTEMPTS:
                self.complete(key, {"status": "failed", "result": None, "seconds": 0.0,
                                    "reason": "a worker process died while running it (killed or crashed)"})
            else:
                self.queue(key, first=True)

    def outcome_of(self, fut: cf.Future) -> dict | None:
        """The outcome of a finished future; None when its worker process died."""
        try:
            return fut.result()
        except BrokenProcessPool:
            return None
        except Exception as exc:  # noqa: BLE001 - e.g. a Dask worker lost
            if not self.backend.alive():
                raise SchedulerLost(f"lost the Dask scheduler {self.scheduler}") from None
            return {"status": "failed", "result": None, "seconds": 0.0,
                    "reason": f"the worker running it failed: {type(exc).__name__}: {exc}".rstrip(": ")}

    def connected(self) -> bool:
        """False while a remote scheduler is disconnected (its futures then say nothing about their tasks);
        raises SchedulerLost once that has lasted SCHEDULER_GRACE seconds."""
        if self.backend.alive():
            self.lost_since = None
            return True
        self.lost_since = self.lost_since or time.perf_counter()
        if time.perf_counter() - self.lost_since > SCHEDULER_GRACE:
            raise SchedulerLost(f"lost the Dask scheduler {self.scheduler} ({len(self.inflight)} task(s) were "
                                f"running; none of them is stored)")
        return False

    def wait(self) -> None:
        """Wait up to a second for running tasks; store those that finished."""
        done, _ = cf.wait(list(self.inflight), timeout=1.0, return_when=cf.FIRST_COMPLETED)
        if not self.connected():
            return
        broken = False
        for fut in done:
            outcome = self.outcome_of(fut)
            if outcome is None:
                broken = True  # restarted below with the other victims
                continue
            self.complete(self.inflight.pop(fut), outcome)
        if broken:
            self.restart([])

    def refresh(self) -> None:
        now = time.perf_counter()
        remaining = [self.specs[s].cost for s in self.unresolved] + [self.pending[e[-1]].specs[0].cost
                                                                     for e in self.ready]
        running = [(self.pending[k].specs[0].cost, now - self.pending[k].started) for k in self.inflight.values()]
        self.bar.refresh(len(self.records), remaining, running)

    def loop(self) -> None:
        while self.graph.is_active():
            newly = self.graph.get_ready()
            for sid in newly:
                self.resolve(sid)
            self.submit_ready()
            if not self.inflight:
                if newly or self.ready:
                    continue
                raise RuntimeError("the task graph stalled with specs left")  # cannot happen with a valid plan
            self.refresh()
            self.wait()
        self.bar.refresh(len(self.records), [], [])


def run(specs: list[Spec], store: TaskStore, workers: int | None = None, scheduler: str | None = None,
        progress: bool | None = None, log: Callable[[str], None] | None = None) -> RunSummary:
    """Run every spec (reusing stored results), each as soon as its dependencies are done.

    ``workers``: local processes (default: all cores; 0 runs in this process); ``scheduler``: a
    Dask scheduler address instead. ``progress``: show the bar (None: only on a terminal).
    Raises KeyboardInterrupt after ending the workers if interrupted; finished tasks stay stored."""
    t0 = time.perf_counter()
    log = log or logger.info
    _check_plan(specs)
    if (notice := store.format_notice()) is not None:
        log(notice)
    backend = make_backend(workers, scheduler)
    bar = Progress(len(specs), backend.workers, progress)
    state = _Run(specs, store, backend, bar, log, scheduler)
    interrupted = False
    try:
        with sigterm_as_interrupt():
            state.loop()
    except (KeyboardInterrupt, StoreError, SchedulerLost):  # end the workers now: what they finish is not kept
        interrupted = True
        raise
    finally:
        bar.close()
        backend.close(interrupted)
        if (line := compile_summary(state.compiled, len(state.compilers))) is not None:
            log(line)
    return RunSummary(state.records, time.perf_counter() - t0, backend.workers, backend.description)
