"""The study runner: independent tasks, run in parallel, stored as they finish, resumable.

A *task* is one pose optimisation, one perturbation bound or one trajectory. Its inputs
are plain data (the robot as :meth:`Robot.to_dict`, poses as lists, settings as
dicts), so it runs in any process: in this one (``workers=0``), in a pool of local
processes (the default, one per core), or on a Dask distributed cluster
(``scheduler="tcp://host:port"``, ``pip install 'balance-opt[dask]'``).

Every finished task is written at once, atomically (a temporary file, then
``os.replace``), to ``<store>/<kind>/<key>.json``. The key is the sha256 of the
canonical JSON of the task's kind and inputs, of the toolkit version and of a digest
of the numerical modules' source code (so results of an edited solver are never
served as stale ones). A task whose record exists is not run again; a task that
failed (an exception such as an IPOPT failure, non-finite numbers from a diverging
simulation, a worker process that died) is stored with its reason, reported, and
run again on the next invocation. Interrupting a run (Ctrl-C, SIGTERM, a killed
process) loses at most the tasks that were running.

Tasks may depend on the results of others (a bound needs its pose); :class:`Spec`
describes such a task before its inputs are known, and :func:`run` submits each one
as soon as its dependencies are done.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import hashlib
import heapq
import itertools
import json
import math
import multiprocessing
import os
import signal
import socket
import sys
import time
import traceback
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from . import __version__
from .exceptions import BalanceOptError, UsageError

__all__ = ["Spec", "Record", "TaskStore", "TaskFailure", "task_key", "code_fingerprint", "execute", "run",
           "make_executor", "RunSummary", "TASKS", "RESULT_SCHEMA", "result_problem", "checksum"]

RECORD_FORMAT = 2  # 2: every record carries the checksum of its content

# Expected seconds per task class before any has been timed (for the time-left estimate).
DEFAULT_COST = {"pose:effort": 0.2, "pose:robust": 20.0, "pose:maximin": 20.0, "bound": 0.5, "trajectory": 0.5,
                "map_row": 1.0}

# The modules whose code decides a task's result; their source enters every task key.
_NUMERICAL_MODULES = ("model", "dynamics", "control", "strategies", "rollout", "compiled", "simulate", "bounds",
                      "poses")
# Bumped whenever the task functions below change what they compute or return.
TASKS_VERSION = 1


class TaskFailure(RuntimeError):
    """A task that ran but produced no usable result (for example non-finite numbers)."""


class StoreError(OSError):
    """The task store cannot be written (a full disk, no permission): the run stops, finished tasks stay."""


class SchedulerLost(RuntimeError):
    """The Dask scheduler went away during a run: the run stops; finished tasks stay stored."""


class StoreBusy(BalanceOptError, RuntimeError):
    """Another live process holds the task store (the same --out)."""


# --------------------------------------------------------------------- keys
def canonical(value: Any) -> str:
    """Canonical JSON: sorted keys, no spaces, floats as their shortest repr."""
    return json.dumps(plain(value), sort_keys=True, separators=(",", ":"), allow_nan=False)


_FINGERPRINT: str | None = None


def code_fingerprint() -> str:
    """sha256 (first 16 hex digits) of the source of the numerical modules (not of the runner,
    the study schema or the figures, which do not change a task's result)."""
    global _FINGERPRINT
    if _FINGERPRINT is None:
        h = hashlib.sha256()
        here = Path(__file__).resolve().parent
        for name in _NUMERICAL_MODULES:
            path = here / f"{name}.py"
            h.update(name.encode())
            h.update(path.read_bytes() if path.exists() else b"")
        _FINGERPRINT = h.hexdigest()[:16]
    return _FINGERPRINT


def task_key(kind: str, inputs: dict) -> str:
    """The store key of a task: sha256 of its kind, inputs, toolkit version and code fingerprint."""
    text = canonical({"kind": kind, "inputs": inputs, "version": __version__, "code": code_fingerprint(),
                      "tasks": TASKS_VERSION})
    return hashlib.sha256(text.encode()).hexdigest()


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


def _nonfinite(value: Any, path: str = "") -> str | None:
    """The path of the first NaN or infinity in nested data, or None."""
    if isinstance(value, dict):
        for k, v in value.items():
            if (hit := _nonfinite(v, f"{path}.{k}" if path else str(k))) is not None:
                return hit
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            if (hit := _nonfinite(v, f"{path}[{i}]")) is not None:
                return hit
    elif isinstance(value, np.ndarray):
        if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            return path
    elif isinstance(value, (float, np.floating)) and not math.isfinite(float(value)):
        return path
    return None


# -------------------------------------------------------------------- tasks
def _model(robot: dict):
    """The Model of a robot description, built once per process."""
    return _model_of(canonical(robot))


@functools.lru_cache(maxsize=None)
def _model_of(robot_json: str):
    """The Model of a robot description given as canonical JSON (a pure builder, cached)."""
    from .dynamics import Model
    from .model import Robot

    return Model(Robot.from_dict(json.loads(robot_json), source="task robot"))


def _settings(d: dict):
    """The integration settings of a task's inputs (keys of :class:`balance_opt.options.Settings`)."""
    from .options import Settings

    return Settings(**d)


def _criteria(d: dict):
    """The failure criteria of a task's inputs (keys of :class:`balance_opt.options.Criteria`;
    ``cop_in_rot`` a list of strategy references)."""
    from .options import Criteria

    return Criteria(**d)


def task_pose(inp: dict) -> dict:
    """One pose optimisation: ``optimise_pose`` at ``y_com`` under ``criterion`` (and ``strategy``)."""
    from .poses import optimise_pose

    model = _model(inp["robot"])
    kw: dict[str, Any] = {"starts": inp["starts"], "seed": inp["seed"]}
    if inp["criterion"] != "effort":
        kw |= {"scan": inp.get("scan", 0)} if inp.get("scan") else {}
        kw |= {"refine": inp["refine"], "opt_tol": inp["opt_tol"], "max_iter": inp["max_iter"],
               "settings": _settings(inp["settings"]), "criteria": _criteria(inp["criteria"])}
    res = optimise_pose(model, inp["y_com"], inp["criterion"], inp.get("strategy"), **kw)
    out = res.to_dict()
    out["joints"] = model.joint_positions(res.q).tolist()
    out["tau_ss"] = model.Phi(res.q).tolist()
    return out


def task_bound(inp: dict) -> dict:
    """One pair of perturbation bounds (p+, p-) of a strategy at a pose (optionally joint-locked)."""
    from .bounds import bounds_of
    from .simulate import Simulator

    model = _model(inp["robot"])
    sim = Simulator(model, inp["q"], inp["strategy"], _settings(inp["settings"]), _criteria(inp["criteria"]),
                    locked=inp["locked"])
    b = bounds_of(sim, tol=inp["tol"], check=inp["check"])
    return b.to_dict() | {"smaller": b.smaller, "J": b.symmetric_cost}


def task_trajectory(inp: dict) -> dict:
    """One push: its outcome and, with ``samples``, the trajectory every ``sample_every`` steps."""
    from .simulate import Simulator

    model = _model(inp["robot"])
    sim = Simulator(model, inp["q"], inp["strategy"], _settings(inp["settings"]), _criteria(inp["criteria"]),
                    locked=inp["locked"])
    tr = sim.trajectory(inp["push"])
    out: dict[str, Any] = {"outcome": tr.outcome.to_dict(), "q_ref": tr.q_ref.tolist(), "n": int(sim.model.n)}
    if inp.get("samples", True):
        every = int(inp.get("sample_every", 1))
        idx = np.arange(0, len(tr.t), every)
        if idx[-1] != len(tr.t) - 1:
            idx = np.append(idx, len(tr.t) - 1)
        out["samples"] = {
            "t": tr.t[idx], "q": tr.q[idx], "dq": tr.dq[idx], "tau": tr.tau[idx], "tau_default": tr.tau_default[idx],
            "cop": tr.cop[idx], "cop_default": tr.cop_default[idx], "grf": tr.grf[idx], "com": tr.com[idx],
            "mode": tr.mode[idx], "alpha": tr.alpha[idx],
        }
    return out


def task_map_row(inp: dict) -> dict:
    """One row of a survival map: the outcome reason of every push at one axis value, and the
    row's bisected bounds (see :func:`balance_opt.maps.map_row`)."""
    import numpy as np

    from .maps import map_row

    reasons, (p_plus, p_minus) = map_row(inp["robot"], np.asarray(inp["q"], float), inp["strategy"],
                                         _settings(inp["settings"]), _criteria(inp["criteria"]), inp["axis"],
                                         inp["value"], inp["pushes"])
    return {"pushes": [float(p) for p in inp["pushes"]], "reasons": reasons, "p_plus": p_plus, "p_minus": p_minus}


TASKS: dict[str, Callable[[dict], dict]] = {"pose": task_pose, "bound": task_bound, "trajectory": task_trajectory,
                                            "map_row": task_map_row}


def execute(kind: str, inputs: dict) -> dict:
    """Run one task; never raises: returns ``{"status": "ok", "result": ...}`` or a failure with its reason."""
    t0 = time.perf_counter()
    info = {"host": socket.gethostname(), "pid": os.getpid()}
    try:
        result = TASKS[kind](inputs)
        bad = _nonfinite(result)
        if bad is not None:
            raise TaskFailure(f"non-finite value at {bad} (a diverging simulation?)")
        return {"status": "ok", "result": plain(result), "reason": None,
                "seconds": time.perf_counter() - t0} | info
    except Exception as exc:  # recorded, reported and retried on the next run
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        return {"status": "failed", "result": None, "reason": f"{type(exc).__name__}: {exc}".strip(),
                "traceback": "".join(tb[-6:]), "seconds": time.perf_counter() - t0} | info


# ------------------------------------------------------------ result schema
# What the tables and dependent tasks read from each kind's result: key -> type. "num" is a finite
# number, "num?" a finite number or null, "vec" a list of finite numbers; other keys may be present.
RESULT_SCHEMA: dict[str, dict[str, str]] = {
    "pose": {"q": "vec", "com": "vec", "effort": "num", "tau_ss": "vec", "status": "str", "iterations": "int",
             "optima": "list", "failed_starts": "list", "evaluations": "int", "joints": "list", "bounds": "dict?"},
    "bound": {"p_plus": "num", "p_minus": "num", "smaller": "num", "J": "num", "tol": "num", "simulations": "int",
              "monotone": "bool", "notes": "list"},
    "trajectory": {"outcome": "dict", "q_ref": "vec", "n": "int"},
    "map_row": {"pushes": "vec", "reasons": "list", "p_plus": "num", "p_minus": "num"},
}
OUTCOME_SCHEMA = {"push": "num", "survived": "bool", "reason": "str", "t_fail": "num?", "peak_cop": "num",
                  "cop_range": "vec", "last_switch_s": "num?", "effort": "num", "effort_rel": "num", "min_fy": "num",
                  "alpha_range": "vec", "peak_tau": "vec"}


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _type_ok(v: Any, kind: str) -> bool:
    if kind.endswith("?"):
        return v is None or _type_ok(v, kind[:-1])
    return {"num": _is_num, "int": lambda x: isinstance(x, int) and not isinstance(x, bool),
            "bool": lambda x: isinstance(x, bool), "str": lambda x: isinstance(x, str),
            "list": lambda x: isinstance(x, list), "dict": lambda x: isinstance(x, dict),
            "vec": lambda x: isinstance(x, list) and all(_is_num(e) for e in x)}[kind](v)


def _fields_problem(data: Any, schema: dict[str, str], where: str) -> str | None:
    if not isinstance(data, dict):
        return f"{where} is {type(data).__name__}, not a mapping"
    for key, kind in schema.items():
        if key not in data and kind.endswith("?"):
            continue
        if key not in data:
            return f"{where} lacks {key!r}"
        if not _type_ok(data[key], kind):
            return f"{where}.{key} is {data[key]!r:.60}, not {kind.rstrip('?')}"
    return None


def result_problem(kind: str, result: Any) -> str | None:
    """Why a stored result of a task kind cannot be used (missing or mistyped fields), or None."""
    schema = RESULT_SCHEMA.get(kind)
    if schema is None:
        return None
    problem = _fields_problem(result, schema, "result")
    if problem is None and kind == "trajectory":
        problem = _fields_problem(result["outcome"], OUTCOME_SCHEMA, "result.outcome")
    if problem is None and kind == "bound" and not (result["p_plus"] >= 0 >= result["p_minus"]):
        problem = "result has p_plus < 0 or p_minus > 0"
    return problem


def checksum(record: dict) -> str:
    """sha256 of a record's canonical JSON without its own ``checksum`` field."""
    return hashlib.sha256(canonical({k: v for k, v in record.items() if k != "checksum"}).encode()).hexdigest()


# -------------------------------------------------------------------- store
class TaskStore:
    """Task records as ``<root>/<kind>/<key>.json``, each written atomically with a checksum of
    its content. A record whose checksum or result does not hold is *damaged*: reported and
    computed again (then overwritten)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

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
        if record.get("status") == "ok" and (why := result_problem(kind, record.get("result"))) is not None:
            return None, why
        return record, None

    def put(self, record: dict) -> Path:
        path = self.path(record["kind"], record["key"])
        path.parent.mkdir(parents=True, exist_ok=True)
        record = plain(record)
        record["checksum"] = checksum(record)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            with open(tmp, "w") as fh:
                json.dump(record, fh, separators=(",", ":"), allow_nan=False)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException as exc:
            tmp.unlink(missing_ok=True)  # no partial file left behind (a full disk, an interruption)
            if isinstance(exc, OSError):
                raise StoreError(exc.errno, f"cannot write the task record {path}: {exc.strerror or exc}") from exc
            raise
        return path

    def lock(self) -> "StoreLock":
        """Hold the store for this process (see :class:`StoreLock`)."""
        return StoreLock(self.root)


class StoreLock:
    """An exclusive lock on a task store (``<root>/.lock``, ``flock``), held while a run writes it:
    a second run on the same store is refused at once with the pid of the holder. The lock ends
    with its process, however that ends (a killed run leaves no stale lock)."""

    def __init__(self, root: Path):
        self.path = Path(root) / ".lock"
        self.fh = None

    def __enter__(self) -> "StoreLock":
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a+")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            fh.close()
            raise StoreBusy(f"{self.path.parent} is in use by another running study (pid {holder}); wait for it to "
                            f"finish (its results are then reused) or give another --out") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        self.fh = fh
        return self

    def __exit__(self, *exc) -> None:
        if self.fh is not None:
            self.fh.close()  # releases the flock
            self.fh = None


# -------------------------------------------------------------------- specs
@dataclass
class Spec:
    """A task before its inputs are known.

    ``build`` turns the results of the tasks named in ``deps`` (spec id -> result dict)
    into the task's inputs; ``cost`` is its class for the time-left estimate
    (``pose:effort``, ``pose:robust``, ``bound``, ...); ``meta`` is what the result
    tables say about it (pose, height, strategy, ...)."""

    id: str
    kind: str
    build: Callable[[dict[str, dict]], dict]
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


# ---------------------------------------------------------------- executors
def _worker_init(parent: int | None = None) -> None:
    # Ctrl-C goes to the whole process group: the runner handles it and ends the workers.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _end_with_parent(parent if parent is not None else os.getppid())


def _end_with_parent(parent: int) -> None:
    """End this worker when the process that started it dies (even by SIGKILL, which runs no
    clean-up there): on Linux the kernel sends SIGKILL (PR_SET_PDEATHSIG); everywhere a daemon
    thread also checks once a second that the parent is still there."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover - no libc
            pass
    if os.getppid() != parent:  # the parent died before the line above
        os._exit(1)
    import threading

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


class InlineExecutor(cf.Executor):
    """Runs each task in this process at submission (``workers=0``)."""

    def submit(self, fn, /, *args, **kwargs):
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller through the future
            if isinstance(exc, KeyboardInterrupt):
                raise
            fut.set_exception(exc)
        return fut


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def make_executor(workers: int | None = None, scheduler: str | None = None):
    """``(executor, workers, description, close)`` for local processes, this process, or a Dask cluster."""
    if scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise UsageError("--scheduler needs Dask distributed: pip install 'balance-opt[dask]'") from None
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise UsageError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        nthreads = sum(w.get("nthreads", 1) for w in client.scheduler_info().get("workers", {}).values())
        executor = client.get_executor(pure=False)
        executor.balance_opt_alive = lambda: client.status == "running"  # read by run(): a lost scheduler

        def close(terminate: bool = False) -> None:
            try:
                executor.shutdown(wait=False)
                client.close(timeout=5)
            except Exception:  # noqa: BLE001 - a scheduler that is gone cannot be told goodbye
                pass

        return executor, max(nthreads, 1), f"dask {scheduler}", close
    if workers is None:
        workers = default_workers()
    if workers < 0:
        raise UsageError(f"--workers must be >= 0 (0 runs the tasks in this process), got {workers}")
    if workers == 0:
        ex = InlineExecutor()
        return ex, 1, "this process", lambda terminate=False: None
    ex = cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=_worker_init,
                                initargs=(os.getpid(),))

    def close(terminate: bool = False) -> None:
        _shutdown(ex, terminate)

    return ex, workers, f"{workers} local process{'es' if workers != 1 else ''}", close


def _shutdown(ex: cf.ProcessPoolExecutor, terminate: bool) -> None:
    if not terminate:
        ex.shutdown(wait=True)
        return
    if hasattr(ex, "terminate_workers"):  # Python >= 3.14
        ex.terminate_workers()
        return
    procs = list((getattr(ex, "_processes", None) or {}).values())  # the workers this runner started
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)
    # with its workers gone the pool's manager thread ends; join it so that exit does not wait on it
    ex.shutdown(wait=True, cancel_futures=True)


# ----------------------------------------------------------------- progress
class _Progress:
    """A tqdm bar over task counts with a time-left estimate weighted by task class."""

    def __init__(self, total: int, workers: int, enabled: bool | None):
        from tqdm import tqdm

        self.workers = max(workers, 1)
        self.times: dict[str, list[float]] = {}
        self.failed = 0
        disable = (not sys.stderr.isatty()) if enabled is None else not enabled
        self.bar = tqdm(total=total, unit="task", file=sys.stderr, disable=disable, dynamic_ncols=True,
                        bar_format="{desc}{percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} tasks "
                                   "[{elapsed} elapsed{postfix}]")
        self.bar.set_description_str("study ")
        self.bar.set_postfix_str("estimating time left")

    def observe(self, cost: str, seconds: float) -> None:
        self.times.setdefault(cost, []).append(seconds)

    def expected(self, cost: str) -> float:
        seen = self.times.get(cost)
        if seen:
            return float(np.mean(seen))
        return DEFAULT_COST.get(cost, DEFAULT_COST.get(cost.split(":")[0], 1.0))

    def refresh(self, done: int, remaining: Iterable[str], running: Iterable[tuple[str, float]]) -> None:
        work = sum(self.expected(c) for c in remaining)
        work += sum(max(self.expected(c) - age, 0.0) for c, age in running)
        left = work / self.workers
        self.bar.n = done
        fail = f", {self.failed} failed" if self.failed else ""
        self.bar.set_postfix_str(f"~{_hms(left)} left{fail}", refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()


def _hms(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


# ---------------------------------------------------------------------- run
MAX_ATTEMPTS = 2  # a task in flight when a worker process dies is tried once more in the same run
SCHEDULER_GRACE = 10.0  # [s] a Dask client that stays disconnected this long: the scheduler is lost


def run(specs: list[Spec], store: TaskStore, workers: int | None = None, scheduler: str | None = None,
        progress: bool | None = None, log: Callable[[str], None] | None = None) -> RunSummary:
    """Run every spec (reusing stored results), each as soon as its dependencies are done.

    ``workers``: local processes (default: all cores; 0 runs in this process); ``scheduler``: a
    Dask scheduler address instead. ``progress``: show the bar (None: only on a terminal).
    Raises KeyboardInterrupt after ending the workers if interrupted; finished tasks stay stored."""
    t0 = time.perf_counter()
    log = log or (lambda msg: print(msg, file=sys.stderr))
    by_id = {s.id: s for s in specs}
    if len(by_id) != len(specs):
        raise ValueError("duplicate task ids in the study plan")
    for s in specs:
        missing = [d for d in s.deps if d not in by_id]
        if missing:
            raise ValueError(f"task {s.id} depends on unknown tasks {missing}")
    executor, n_workers, description, close = make_executor(workers, scheduler)
    records: dict[str, Record] = {}
    waiting = list(specs)
    inflight: dict[cf.Future, str] = {}  # future -> task key
    started: dict[str, float] = {}  # key -> submission time
    attached: dict[str, list[Spec]] = {}  # key -> specs waiting for that task
    inputs_of: dict[str, tuple[str, dict]] = {}  # key -> (kind, inputs)
    attempts: dict[str, int] = {}
    done_keys: dict[str, Record] = {}
    ready: list[tuple] = []  # heap of (not a pose, -expected seconds, order, key)
    order = itertools.count()
    bar = _Progress(len(specs), n_workers, progress)

    def finish(spec: Spec, rec: Record) -> None:
        records[spec.id] = rec
        if rec.status != "ok":
            bar.failed += 1

    def restart(victims: list[str]) -> None:
        """A worker process died: start a new pool and queue the tasks it took down again."""
        nonlocal executor, n_workers, description, close
        close(True)
        executor, n_workers, description, close = make_executor(workers, scheduler)
        log(f"a worker process died; restarted {description}, retrying {len(victims)} task(s)")
        for key in victims:
            if attempts.get(key, 0) >= MAX_ATTEMPTS:
                complete(key, {"status": "failed", "result": None, "seconds": 0.0,
                               "reason": "a worker process died while running it (killed or crashed)"})
            else:
                heapq.heappush(ready, (False, -math.inf, next(order), key))  # first again

    def submit(key: str) -> None:
        kind, inputs = inputs_of[key]
        attempts[key] = attempts.get(key, 0) + 1
        try:
            fut = executor.submit(execute, kind, inputs)
        except BrokenProcessPool:  # a worker died while the pool was idle
            victims = [key] + list(inflight.values())
            inflight.clear()
            restart(victims)
            return
        inflight[fut] = key
        started[key] = time.perf_counter()

    def complete(key: str, outcome: dict) -> None:
        kind, inputs = inputs_of[key]
        spec0 = attached[key][0]
        record = {"format": RECORD_FORMAT, "kind": kind, "key": key, "version": __version__,
                  "code": code_fingerprint(), "inputs": inputs, "cost": spec0.cost,
                  "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")} | outcome
        store.put(record)
        bar.observe(spec0.cost, float(outcome.get("seconds", 0.0)))
        rec_status = "ok" if outcome["status"] == "ok" else "failed"
        for spec in attached.pop(key):
            rec = Record(spec, rec_status, key, outcome.get("result"), outcome.get("reason"),
                         float(outcome.get("seconds", 0.0)), False)
            finish(spec, rec)
            if rec_status != "ok":
                log(f"task failed: {spec.id}: {outcome.get('reason')}")
        done_keys[key] = Record(spec0, rec_status, key, outcome.get("result"), outcome.get("reason"),
                                float(outcome.get("seconds", 0.0)))

    def schedule_ready() -> None:
        still = []
        for spec in waiting:
            deps = [records.get(d) for d in spec.deps]
            if any(r is not None and r.status != "ok" for r in deps):
                bad = next(r for r in deps if r is not None and r.status != "ok")
                finish(spec, Record(spec, "blocked", reason=f"needs {bad.spec.id}, which {bad.status}"))
                continue
            if any(r is None for r in deps):
                still.append(spec)
                continue
            try:
                inputs = plain(spec.build({d: records[d].result for d in spec.deps}))
            except Exception as exc:  # noqa: BLE001 - a bad dependency result
                finish(spec, Record(spec, "failed", reason=f"cannot build inputs: {type(exc).__name__}: {exc}"))
                continue
            key = task_key(spec.kind, inputs)
            if key in done_keys:
                d = done_keys[key]
                finish(spec, Record(spec, d.status, key, d.result, d.reason, d.seconds, d.cached))
                continue
            if key in attached:  # the same task is already pending
                attached[key].append(spec)
                continue
            stored, damage = store.lookup(spec.kind, key)
            if damage is not None:
                log(f"damaged task record {store.path(spec.kind, key)}: {damage}; computing {spec.id} again")
            if stored is not None and stored.get("status") == "ok":
                rec = Record(spec, "ok", key, stored["result"], None, float(stored.get("seconds", 0.0)), True)
                done_keys[key] = rec
                finish(spec, rec)
                bar.observe(spec.cost, rec.seconds)
                continue
            attached[key] = [spec]
            inputs_of[key] = (spec.kind, inputs)
            # poses first, the quick ones (least effort) before the long ones since they unlock the most
            # work; then the others, longest first, so that short ones fill the end
            cost = bar.expected(spec.cost)
            heapq.heappush(ready, (spec.kind != "pose", cost if spec.kind == "pose" else -cost, next(order), key))
        waiting[:] = still

    def submit_ready() -> None:
        # only as many tasks in flight as there are workers, so that "running" means running and
        # the order of the ready queue is the order of execution
        while ready and len(inflight) < n_workers:
            submit(heapq.heappop(ready)[-1])

    old_term = signal.getsignal(signal.SIGTERM)

    def on_term(signum, frame):
        raise KeyboardInterrupt

    interrupted = False
    lost_since: float | None = None
    try:
        if threading_main():
            signal.signal(signal.SIGTERM, on_term)
        while True:
            schedule_ready()
            submit_ready()
            if not inflight:
                if waiting:  # cannot happen with a valid plan
                    for spec in waiting:
                        finish(spec, Record(spec, "blocked", reason="dependencies never finished"))
                break
            now = time.perf_counter()
            remaining = [s.cost for s in waiting] + [attached[e[-1]][0].cost for e in ready]
            running = [(attached[k][0].cost, now - started[k]) for k in inflight.values()]
            bar.refresh(len(records), remaining, running)
            done, _ = cf.wait(list(inflight), timeout=1.0, return_when=cf.FIRST_COMPLETED)
            alive = getattr(executor, "balance_opt_alive", None)
            if alive is not None and not alive():
                lost_since = lost_since or time.perf_counter()
                if time.perf_counter() - lost_since > SCHEDULER_GRACE:
                    raise SchedulerLost(f"lost the Dask scheduler {scheduler} ({len(inflight)} task(s) were running; "
                                        f"none of them is stored)")
                continue  # futures of a disconnected client say nothing about their tasks
            lost_since = None
            broken = False
            for fut in done:
                key = inflight.pop(fut)
                try:
                    outcome = fut.result()
                except BrokenProcessPool:
                    broken = True
                    inflight[fut] = key  # handled below with the other victims
                    continue
                except Exception as exc:  # noqa: BLE001 - e.g. a Dask worker lost
                    if alive is not None and not alive():
                        raise SchedulerLost(f"lost the Dask scheduler {scheduler}") from None
                    outcome = {"status": "failed", "result": None, "seconds": 0.0,
                               "reason": f"the worker running it failed: {type(exc).__name__}: {exc}".rstrip(": ")}
                complete(key, outcome)
            if broken:
                victims = list(inflight.values())
                inflight.clear()
                restart(victims)
        bar.refresh(len(records), [], [])
    except (KeyboardInterrupt, StoreError, SchedulerLost):  # end the workers now: what they finish is not kept
        interrupted = True
        raise
    finally:
        bar.close()
        close(interrupted)
        if threading_main():
            signal.signal(signal.SIGTERM, old_term)
    return RunSummary(records, time.perf_counter() - t0, n_workers, description)


def threading_main() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()
