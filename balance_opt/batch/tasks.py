"""The tasks of a study: one pose optimisation, one pair of bounds, one push, one survival-map row.

Each task is a frozen dataclass whose fields are its typed inputs (plain data: the robot as
:meth:`Robot.to_dict`, poses as lists, settings and criteria as mappings), so that it runs in
any process and a misspelt input fails where the task is built, not inside a worker. A task
has its own store ``key`` (:meth:`Task.key`), its own ``run`` (the numbers) and the schema of
its result (:attr:`Task.result_schema`, what the tables and dependent tasks read).

The key is the sha256 of the canonical JSON of the task's kind and fields, the toolkit version
and :func:`code_fingerprint`: a digest of the source of every module of the package that the
task modules import, followed through the package's import graph (so an edited solver, or an
edited runner, never serves stale results; an edited figure does not invalidate a task).
"""

from __future__ import annotations

import ast
import functools
import hashlib
import math
import os
import socket
import time
import traceback
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from balance_opt.batch.store import canonical, nonfinite, plain
from balance_opt.errors import TaskFailure
from balance_opt.version import __version__

__all__ = [
    "TASKS",
    "TASKS_VERSION",
    "BoundTask",
    "MapRowTask",
    "PoseTask",
    "Task",
    "TrajectoryTask",
    "code_fingerprint",
    "execute",
    "package_modules",
    "result_problem",
]

# Bumped whenever a task's run changes what it computes or returns (the code fingerprint
# already covers any edit of the source; this marks a deliberate change of meaning).
TASKS_VERSION = 2
PACKAGE = Path(__file__).resolve().parents[1]
# The modules whose import graph the fingerprint follows: the tasks and the runner that executes them.
ROOTS = ("batch.tasks", "batch.runner")


# --------------------------------------------------------------- fingerprint
def _module_file(package: Path, dotted: str) -> Path | None:
    """The source file of module ``dotted`` (relative to ``package``; '' is the package itself)."""
    base = package.joinpath(*dotted.split(".")) if dotted else package
    for path in (base.with_suffix(".py") if dotted else None, base / "__init__.py"):
        if path is not None and path.is_file():
            return path
    return None


def _imports(package: Path, dotted: str, path: Path) -> set[str]:
    """The package modules that module ``dotted`` imports anywhere in its source (also inside functions)."""
    is_pkg = path.name == "__init__.py"
    here = dotted.split(".") if dotted else []
    parent = here if is_pkg else here[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_bytes(), str(path))):
        if isinstance(node, ast.ImportFrom):
            named = [m for m in (node.module or "").split(".") if m]
            if node.level:
                mod = [*parent[: len(parent) - node.level + 1], *named]
            elif named and named[0] == package.name:
                mod = named[1:]
            else:
                continue
            found.add(".".join(mod))
            for alias in node.names:  # `from . import strategies` names a module
                found.add(".".join([*mod, alias.name]))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == package.name:
                    found.add(".".join(parts[1:]))
    return {m for m in found if _module_file(package, m) is not None}


def package_modules(roots: tuple[str, ...] = ROOTS, package: Path = PACKAGE) -> list[str]:
    """Every module of the package reachable from ``roots`` through its imports ('' is __init__)."""
    seen: set[str] = set()
    todo = [r for r in roots if _module_file(package, r) is not None]
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        seen.add(mod)
        path = _module_file(package, mod)
        assert path is not None  # todo holds only modules with a source file
        todo += sorted(_imports(package, mod, path) - seen)
        parts = mod.split(".")
        todo += [".".join(parts[:i]) for i in range(len(parts))  # its packages (a namespace package has no file)
                 if ".".join(parts[:i]) not in seen and _module_file(package, ".".join(parts[:i])) is not None]
    return sorted(seen)


@functools.lru_cache(maxsize=4)
def _fingerprint(package: Path, roots: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for mod in package_modules(roots, package):
        path = _module_file(package, mod)
        assert path is not None  # package_modules lists only modules with a source file
        h.update(f"{mod}\0".encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def code_fingerprint(package: Path = PACKAGE, roots: tuple[str, ...] = ROOTS) -> str:
    """sha256 (first 16 hex digits) of the source of :func:`package_modules` (computed once per process)."""
    return _fingerprint(Path(package), tuple(roots))


# --------------------------------------------------------------------- tasks
@functools.lru_cache(maxsize=16)
def _model_of(robot_json: str):
    """The Model of a robot description (canonical JSON), built once per process."""
    import json

    from balance_opt.dynamics.model import Model
    from balance_opt.robot.model import Robot

    return Model(Robot.from_dict(json.loads(robot_json), source="task robot"))


def _settings(d: dict | None):
    """The integration settings of a task's inputs (keys of :class:`balance_opt.options.Settings`;
    None: the defaults, left to the callee)."""
    from balance_opt.options import Settings

    return None if d is None else Settings(**d)


def _criteria(d: dict | None):
    """The failure criteria of a task's inputs (keys of :class:`balance_opt.options.Criteria`;
    ``cop_in_rot`` a list of strategy references; None: the defaults, left to the callee)."""
    from balance_opt.options import Criteria

    return None if d is None else Criteria(**d)


@dataclass(frozen=True)
class Task:
    """A unit of work: its fields are its inputs; ``run`` computes its result (plain data)."""

    kind: ClassVar[str] = ""
    # What the tables and dependent tasks read from the result: key -> type. "num" is a finite
    # number, "num?" a finite number or null, "vec" a list of finite numbers; other keys may be present.
    result_schema: ClassVar[dict[str, str]] = {}

    def inputs(self) -> dict:
        """The task's fields as plain JSON data (what its key hashes and its record stores)."""
        return plain({f.name: getattr(self, f.name) for f in fields(self)})

    def key(self) -> str:
        """The store key: sha256 of the kind, the inputs, the toolkit version and the code fingerprint."""
        text = canonical({"kind": self.kind, "inputs": self.inputs(), "version": __version__,
                          "code": code_fingerprint(), "tasks": TASKS_VERSION})
        return hashlib.sha256(text.encode()).hexdigest()

    def run(self) -> dict:  # pragma: no cover - every task defines it
        raise NotImplementedError

    def model(self):
        return _model_of(canonical(self.robot))  # type: ignore[attr-defined]

    @classmethod
    def result_problem(cls, result: Any) -> str | None:
        """Why a stored result of this kind cannot be used (missing or mistyped fields), or None."""
        return _fields_problem(result, cls.result_schema, "result")


@dataclass(frozen=True)
class PoseTask(Task):
    """One pose optimisation (:func:`balance_opt.poses.optimise.optimise_pose`) at CoM height ``y_com`` [m]
    under ``criterion``; the robust criteria also take the strategy, the optimiser settings and
    the simulation settings and criteria of their inner bounds; with ``x_com`` [m], the least-effort
    pose with its CoM at (x_com, y_com) (:func:`balance_opt.poses.effort.least_effort_pose_at`)."""

    kind: ClassVar[str] = "pose"
    result_schema: ClassVar[dict[str, str]] = {
        "q": "vec", "com": "vec", "effort": "num", "tau_ss": "vec", "status": "str", "iterations": "int",
        "optima": "list", "failed_starts": "list", "evaluations": "int", "joints": "list", "bounds": "dict?"}

    robot: dict
    y_com: float
    criterion: str
    strategy: str | None
    starts: int
    seed: int
    strategy_digest: str | None = None
    scan: int = 0
    refine: int | None = None
    opt_tol: float | None = None
    max_iter: int | None = None
    settings: dict | None = None
    criteria: dict | None = None
    x_com: float | None = None  # [m] the least-effort pose with its CoM x fixed too (None: free)
    perturbation: dict | None = None  # robust criteria: a balance_opt.options.Push (None: the paper's impulse)
    lqr: dict | None = None  # robust criteria: a balance_opt.options.LQRDesign (None: the paper's weights)

    def run(self) -> dict:
        from balance_opt.options import push_and_lqr_of
        from balance_opt.poses.optimise import optimise_pose

        model = self.model()
        kw: dict[str, Any] = {"starts": self.starts, "seed": self.seed, "x_com": self.x_com}
        if self.criterion != "effort":
            kw |= {"scan": self.scan} if self.scan else {}
            kw |= {"refine": self.refine, "opt_tol": self.opt_tol, "max_iter": self.max_iter,
                   "settings": _settings(self.settings), "criteria": _criteria(self.criteria),
                   **push_and_lqr_of(self.perturbation, self.lqr)}
        return self.result(model, optimise_pose(model, self.y_com, self.criterion, self.strategy, **kw))

    @staticmethod
    def result(model, res) -> dict:
        """A pose result as plain data, with the joint positions [m] and steady-state torques [N m]."""
        out = res.to_dict()
        out["joints"] = model.joint_positions(res.q).tolist()
        out["tau_ss"] = model.Phi(res.q).tolist()
        return out


@dataclass(frozen=True)
class _AtPose(Task):
    """A task at a pose ``q`` [rad] of a robot, under a strategy, settings and criteria."""

    robot: dict
    q: tuple[float, ...]
    strategy: str
    settings: dict
    criteria: dict
    strategy_digest: str | None = None
    perturbation: dict | None = None  # a balance_opt.options.Push (None: the paper's impulse at the CoM)
    lqr: dict | None = None  # a balance_opt.options.LQRDesign (None: the paper's weights)

    def simulator(self, locked: bool = False):
        from balance_opt.options import push_and_lqr_of
        from balance_opt.sim.simulator import Simulator

        return Simulator(self.model(), list(self.q), self.strategy, _settings(self.settings),
                         _criteria(self.criteria), locked=locked, **push_and_lqr_of(self.perturbation, self.lqr))


@dataclass(frozen=True)
class BoundTask(_AtPose):
    """One pair of perturbation bounds (p+ >= 0 >= p-) [kg m/s] of a strategy at a pose, found by
    bisection to ``tol`` (optionally joint-locked; ``check``: scan below the bound for monotonicity)."""

    kind: ClassVar[str] = "bound"
    result_schema: ClassVar[dict[str, str]] = {
        "p_plus": "num", "p_minus": "num", "smaller": "num", "J": "num", "tol": "num", "simulations": "int",
        "monotone": "bool", "notes": "list"}

    locked: bool = False
    tol: float = 0.01
    check: bool = True

    def run(self) -> dict:
        from balance_opt.bounds.search import bounds_of

        b = bounds_of(self.simulator(self.locked), tol=self.tol, check=self.check)
        return b.to_dict() | {"smaller": b.smaller, "J": b.symmetric_cost}

    @classmethod
    def result_problem(cls, result: Any) -> str | None:
        problem = super().result_problem(result)
        if problem is None and not (result["p_plus"] >= 0 >= result["p_minus"]):
            problem = "result has p_plus < 0 or p_minus > 0"
        return problem


OUTCOME_SCHEMA = {"push": "num", "survived": "bool", "reason": "str", "t_fail": "num?", "peak_cop": "num",
                  "cop_range": "vec", "last_switch_s": "num?", "effort": "num", "effort_rel": "num", "min_fy": "num",
                  "alpha_range": "vec", "peak_tau": "vec"}
SAMPLED = ("t", "q", "dq", "tau", "tau_default", "cop", "cop_default", "grf", "com", "mode", "alpha")


@dataclass(frozen=True)
class TrajectoryTask(_AtPose):
    """One push of ``push`` [kg m/s] (positive: toward the toes): its outcome and, with ``samples``,
    the trajectory every ``sample_every`` steps (and at the last step)."""

    kind: ClassVar[str] = "trajectory"
    result_schema: ClassVar[dict[str, str]] = {"outcome": "dict", "q_ref": "vec", "n": "int"}

    locked: bool = False
    push: float = 0.0
    samples: bool = True
    sample_every: int = 1

    def run(self) -> dict:
        sim = self.simulator(self.locked)
        tr = sim.trajectory(self.push)
        out: dict[str, Any] = {"outcome": tr.outcome.to_dict(), "q_ref": tr.q_ref.tolist(), "n": int(sim.model.n)}
        if self.samples:
            idx = np.arange(0, len(tr.t), int(self.sample_every))
            if idx[-1] != len(tr.t) - 1:
                idx = np.append(idx, len(tr.t) - 1)
            out["samples"] = {name: getattr(tr, name)[idx] for name in SAMPLED}
        return out

    @classmethod
    def result_problem(cls, result: Any) -> str | None:
        problem = super().result_problem(result)
        return problem if problem is not None else _fields_problem(result["outcome"], OUTCOME_SCHEMA, "result.outcome")


@dataclass(frozen=True)
class MapRowTask(_AtPose):
    """One row of a survival map: the outcome reason of every push in ``pushes`` [kg m/s] at one
    ``value`` of ``axis``, and the row's bisected bounds (see :func:`balance_opt.analysis.maps.map_row`)."""

    kind: ClassVar[str] = "map_row"
    result_schema: ClassVar[dict[str, str]] = {"pushes": "vec", "reasons": "list", "p_plus": "num", "p_minus": "num"}

    axis: str = "height"
    value: float = 0.0
    pushes: tuple[float, ...] = ()

    def run(self) -> dict:
        from balance_opt.analysis.maps import map_row
        from balance_opt.options import push_and_lqr_of

        reasons, (p_plus, p_minus) = map_row(self.robot, np.asarray(self.q, float), self.strategy,
                                             _settings(self.settings), _criteria(self.criteria), self.axis,
                                             self.value, list(self.pushes),
                                             **push_and_lqr_of(self.perturbation, self.lqr))
        return {"pushes": [float(p) for p in self.pushes], "reasons": reasons, "p_plus": p_plus, "p_minus": p_minus}


TASKS: dict[str, type[Task]] = {t.kind: t for t in (PoseTask, BoundTask, TrajectoryTask, MapRowTask)}


# ------------------------------------------------------------ result schema
def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


_TYPES = {"num": _is_num, "int": lambda x: isinstance(x, int) and not isinstance(x, bool),
          "bool": lambda x: isinstance(x, bool), "str": lambda x: isinstance(x, str),
          "list": lambda x: isinstance(x, list), "dict": lambda x: isinstance(x, dict),
          "vec": lambda x: isinstance(x, list) and all(_is_num(e) for e in x)}


def _type_ok(v: Any, kind: str) -> bool:
    if kind.endswith("?"):
        return v is None or _type_ok(v, kind[:-1])
    return _TYPES[kind](v)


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
    task = TASKS.get(kind)
    return None if task is None else task.result_problem(result)


# ------------------------------------------------------------------ execute
def execute(task: Task) -> dict:
    """Run one task; never raises: returns ``{"status": "ok", "result": ...}`` or a failure with its reason."""
    t0 = time.perf_counter()
    info = {"host": socket.gethostname(), "pid": os.getpid()}
    try:
        result = task.run()
        bad = nonfinite(result)
        if bad is not None:
            raise TaskFailure(f"non-finite value at {bad} (a diverging simulation?)")
        return {"status": "ok", "result": plain(result), "reason": None,
                "seconds": time.perf_counter() - t0} | info
    except Exception as exc:  # noqa: BLE001 - recorded, reported and retried on the next run
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        return {"status": "failed", "result": None, "reason": f"{type(exc).__name__}: {exc}".strip(),
                "traceback": "".join(tb[-6:]), "seconds": time.perf_counter() - t0} | info
