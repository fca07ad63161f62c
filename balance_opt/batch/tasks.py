"""The tasks of a study: one pose optimisation, one pair of bounds, one push, one survival-map row.

Each task is a frozen dataclass whose fields are its typed inputs: the
:class:`~balance_opt.robot.model.Robot`, the option sets (:class:`~balance_opt.options.Settings`,
:class:`~balance_opt.options.Criteria`, :class:`~balance_opt.options.Push`,
:class:`~balance_opt.options.LQRDesign`, :class:`~balance_opt.options.BoundSearch`,
:class:`~balance_opt.options.PoseSearch`), a strategy reference that names a strategy, a controller
reference that names the default law it adapts (``lqr`` by default), poses as tuples. A mapping is
accepted in place of a robot or an option set and checked as it is converted, so a misspelt input fails
where the task is built (:class:`~balance_opt.errors.ConfigError` naming
the field), not inside a worker. A task has its own store ``key`` (:meth:`Task.key`), its own
``run`` (the numbers) and the schema of its result (:attr:`Task.result_schema`, what the tables and
dependent tasks read).

The key is the sha256 of the canonical JSON of the task's kind and fields (each in its canonical
form: every option of a set written out, defaults included; a strategy and a controller by their reference,
a user's with a digest of its file), the toolkit version
and :func:`code_fingerprint`: a digest of the source of every module of the package that the
task modules import, followed through the package's import graph (so an edited solver, or an
edited runner, never serves stale results; an edited figure does not invalidate a task).
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import hashlib
import math
import os
import socket
import time
import traceback
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, ClassVar, Mapping

import numpy as np
from pydantic.dataclasses import is_pydantic_dataclass

from balance_opt._util.interrupts import Remembered
from balance_opt.batch.store import canonical, nonfinite, plain
from balance_opt.errors import ConfigError, ControllerError, StrategyError, TaskFailure
from balance_opt.options import (
    MAP_METHODS,
    BoundSearch,
    Criteria,
    LQRDesign,
    Noise,
    PoseSearch,
    Push,
    Settings,
    build,
    finite_number,
)
from balance_opt.robot.model import Robot
from balance_opt.version import __version__
from balance_opt.viability.options import ViabilitySearch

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
# 3: typed inputs (option sets written out in full, BoundSearch and PoseSearch);
# 4: the default-law controller among the inputs (controller and controller_digest)
TASKS_VERSION = 4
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
def _model_of(robot: Robot):
    """The Model of a robot, built once per process."""
    from balance_opt.dynamics.model import Model

    return Model(robot)


def _typed(task: str, name: str, value: Any, cls: type, optional: bool = False) -> Any:
    """``value`` as an instance of ``cls`` (a Robot or an option set): kept if it is one, converted
    (and so checked) from a mapping; anything else, or a bad mapping, is a ConfigError naming the field."""
    where = f"{task}.{name}"
    if value is None and optional:
        return None
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        if cls is Robot:  # its messages start with ``where`` already
            try:
                return Robot.from_dict(dict(value), source=where)
            except ValueError as exc:
                raise ConfigError(str(exc)) from None
        try:
            return build(cls, **value)
        except ValueError as exc:  # OptionError is a ValueError
            raise ConfigError(f"{where}: {exc}") from None
    raise ConfigError(f"{where} must be a {cls.__name__} (or a mapping of its fields), got {type(value).__name__}")


def _plugin_ref(task: str, name: str, value: Any, kind: str) -> str:
    """The reference of the strategy or controller (``kind``) ``value`` names (a registered name or
    ``path/to/file.py:Name``): what a worker process needs to find it."""
    from balance_opt.sim import controllers, strategies

    registry, error = (strategies, StrategyError) if kind == "strategy" else (controllers, ControllerError)
    if not isinstance(value, str):
        raise ConfigError(f"{task}.{name} must be a {kind} name, got {value!r}")
    try:
        return registry.get(value).ref
    except error as exc:
        raise ConfigError(f"{task}.{name}: {exc}") from None


def _plugin_digest(ref: str | None, kind: str) -> str | None:
    """The digest of a user strategy's or controller's (``kind``) file (None for a built-in), part of the key:
    editing the file invalidates the stored results."""
    from balance_opt.sim import controllers, strategies

    registry = strategies if kind == "strategy" else controllers
    return None if ref is None else (registry.digest(registry.get(ref)) or None)


def _strategy_ref(task: str, name: str, value: Any) -> str:
    """The reference of the strategy ``value`` names (:func:`_plugin_ref`)."""
    return _plugin_ref(task, name, value, "strategy")


def _digest(ref: str | None) -> str | None:
    """The digest of a user strategy's file, None for a built-in (:func:`_plugin_digest`)."""
    return _plugin_digest(ref, "strategy")


def _controller_ref(task: str, name: str, value: Any) -> str:
    """The reference of the controller ``value`` names (:func:`_plugin_ref`)."""
    return _plugin_ref(task, name, value, "controller")


def _controller_digest(ref: str | None) -> str | None:
    """The digest of a user controller's file, None for a built-in (:func:`_plugin_digest`)."""
    return _plugin_digest(ref, "controller")


def _finite(task: str, name: str, value: Any) -> float:
    try:
        return finite_number(value)
    except ValueError as exc:
        raise ConfigError(f"{task}.{name}: {exc}") from None


def _canonical(value: Any) -> Any:
    """A field as plain data: a robot by :meth:`Robot.to_dict`, an option set by its fields."""
    if isinstance(value, Robot):
        return value.to_dict()
    if is_pydantic_dataclass(type(value)):
        return asdict(value)
    return value


@dataclass(frozen=True)
class Task:
    """A unit of work: its fields are its inputs; ``run`` computes its result (plain data)."""

    kind: ClassVar[str] = ""
    # What the tables and dependent tasks read from the result: key -> type. "num" is a finite
    # number, "num?" a finite number or null, "vec" a list of finite numbers; other keys may be present.
    result_schema: ClassVar[dict[str, str]] = {}

    def inputs(self) -> dict:
        """The task's fields as plain JSON data in canonical form (what its key hashes and its record stores)."""
        return plain({f.name: _canonical(getattr(self, f.name)) for f in fields(self)})

    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)  # a frozen dataclass's field, normalised as it is built

    def key(self) -> str:
        """The store key: sha256 of the kind, the inputs, the toolkit version and the code fingerprint."""
        text = canonical({"kind": self.kind, "inputs": self.inputs(), "version": __version__,
                          "code": code_fingerprint(), "tasks": TASKS_VERSION})
        return hashlib.sha256(text.encode()).hexdigest()

    def run(self) -> dict:  # pragma: no cover - every task defines it
        raise NotImplementedError

    def model(self):
        """The task's robot as a :class:`~balance_opt.dynamics.model.Model` (built once per process)."""
        return _model_of(self.robot)  # type: ignore[attr-defined]

    @classmethod
    def result_problem(cls, result: Any) -> str | None:
        """Why a stored result of this kind cannot be used (missing or mistyped fields), or None."""
        return _fields_problem(result, cls.result_schema, "result")

    def shape_problem(self, result: Any) -> str | None:
        """Why a result that passes :meth:`result_problem` cannot be this task's: a length this task
        fixes (n joint angles for a robot of n links, ...) that it does not have; or None.

        Parameters
        ----------
        result : Any
            A stored result that passes the kind's schema.

        Returns
        -------
        str or None
            The problem in words, or None.
        """
        return None

    def stored_problem(self, result: Any) -> str | None:
        """Why a stored result cannot be served as this task's: the kind's schema
        (:meth:`result_problem`), then the shapes this task fixes (:meth:`shape_problem`); or None.

        Parameters
        ----------
        result : Any
            The ``result`` of a stored record of this task's key.

        Returns
        -------
        str or None
            The problem in words, or None.
        """
        return type(self).result_problem(result) or self.shape_problem(result)


@dataclass(frozen=True)
class PoseTask(Task):
    """One pose optimisation (:func:`balance_opt.poses.optimise.optimise_pose`) at CoM height ``y_com`` [m]
    under ``criterion``; the robust criteria also take the strategy, the optimiser settings, the
    simulation settings and criteria of their inner bounds and the default law ``controller`` the strategy
    adapts (a registered name or ``path/to/file.py:Name``; None: ``lqr``, written out), all of which the
    effort criterion takes none of; with ``x_com`` [m], the least-effort pose with its CoM at (x_com, y_com)
    (:func:`balance_opt.poses.effort.least_effort_pose_at`)."""

    kind: ClassVar[str] = "pose"
    result_schema: ClassVar[dict[str, str]] = {
        "q": "vec", "com": "vec", "effort": "num", "tau_ss": "vec", "status": "str", "iterations": "int",
        "optima": "list", "failed_starts": "list", "evaluations": "int", "joints": "list", "bounds": "dict?"}

    robot: Robot
    y_com: float
    criterion: str
    strategy: str | None = None
    search: PoseSearch = PoseSearch()
    settings: Settings | None = None
    criteria: Criteria | None = None
    x_com: float | None = None  # [m] the least-effort pose with its CoM x fixed too (None: free)
    perturbation: Push | None = None  # robust criteria: what a push is (None: the paper's impulse)
    lqr: LQRDesign | None = None  # robust criteria: the LQR weights (None: the paper's)
    controller: str | None = None  # robust criteria: the default law (None: lqr)
    strategy_digest: str | None = field(default=None, init=False)
    controller_digest: str | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        from balance_opt.poses.optimise import CRITERIA

        t = type(self).__name__
        self._set("robot", _typed(t, "robot", self.robot, Robot))
        self._set("y_com", _finite(t, "y_com", self.y_com))
        if self.x_com is not None:
            self._set("x_com", _finite(t, "x_com", self.x_com))
        if self.criterion not in CRITERIA:
            raise ConfigError(f"{t}.criterion: {self.criterion!r} is not one of {', '.join(CRITERIA)}")
        search = _typed(t, "search", self.search, PoseSearch)
        if self.criterion == "effort":  # a least-effort pose depends on the starts alone
            if self.strategy is not None:
                raise ConfigError(f"{t}.strategy: the effort criterion takes none, got {self.strategy!r}")
            if self.controller is not None:
                raise ConfigError(f"{t}.controller: the effort criterion takes none (a least-effort pose is "
                                  f"static), got {self.controller!r}")
            self._set("search", search.effort_part)
            for name in ("settings", "criteria", "perturbation", "lqr"):
                self._set(name, None)
            return
        if self.strategy is None:
            raise ConfigError(f"{t}.strategy: criterion {self.criterion!r} needs a strategy")
        self._set("strategy", _strategy_ref(t, "strategy", self.strategy))
        self._set("strategy_digest", _digest(self.strategy))
        self._set("controller", _controller_ref(t, "controller", "lqr" if self.controller is None
                                                else self.controller))
        self._set("controller_digest", _controller_digest(self.controller))
        self._set("search", search)
        for name, cls in (("settings", Settings), ("criteria", Criteria), ("perturbation", Push),
                          ("lqr", LQRDesign)):  # None: the default, written out (one canonical form)
            value = getattr(self, name)
            self._set(name, cls() if value is None else _typed(t, name, value, cls))
        assert self.criteria is not None  # written out above
        self._set("criteria", _cop_in_rot_refs(t, self.criteria))

    def run(self) -> dict:
        from balance_opt.poses.optimise import optimise_pose

        model = self.model()
        res = optimise_pose(model, self.y_com, self.criterion, self.strategy, self.search, settings=self.settings,
                            criteria=self.criteria, x_com=self.x_com, push=self.perturbation, lqr=self.lqr,
                            controller=self.controller)
        return self.result(model, res)

    def shape_problem(self, result: Any) -> str | None:
        n = len(self.robot.links)
        return _lengths_problem(result, {"q": n, "tau_ss": n, "com": 2, "joints": n + 1}) or _rows_problem(
            result["joints"], 2, "result.joints")

    @staticmethod
    def result(model, res) -> dict:
        """A pose result as plain data, with the joint positions [m] and steady-state torques [N m]."""
        out = res.to_dict()
        out["joints"] = model.joint_positions(res.q).tolist()
        out["tau_ss"] = model.Phi(res.q).tolist()
        return out


@dataclass(frozen=True)
class _AtPose(Task):
    """A task at a pose ``q`` [rad] of a robot, under a strategy, settings and criteria, on the default law
    ``controller`` the strategy adapts (a registered name or ``path/to/file.py:Name``; default ``lqr``); with
    ``plant``, the laws (designed on ``robot``) act on that robot instead (model error), and with ``noise``
    they see a noisy state (:class:`~balance_opt.sim.simulator.Simulator`)."""

    robot: Robot
    q: tuple[float, ...]
    strategy: str
    settings: Settings = Settings()
    criteria: Criteria = Criteria()
    perturbation: Push = Push()  # what a push is (default: the paper's impulse at the CoM)
    lqr: LQRDesign = LQRDesign()  # the default law's weights (default: the paper's)
    controller: str = "lqr"  # the default law the strategy adapts (default: the paper's LQR)
    plant: Robot | None = None  # the robot the laws act on (None: ``robot``)
    noise: Noise = Noise()  # measurement noise on the state the laws see (default: none)
    strategy_digest: str | None = field(default=None, init=False)
    controller_digest: str | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        t = type(self).__name__
        self._set("robot", _typed(t, "robot", self.robot, Robot))
        if self.plant is not None:
            self._set("plant", _typed(t, "plant", self.plant, Robot))
        self._set("noise", _typed(t, "noise", self.noise, Noise))
        self._set("q", _pose_angles(t, self.q, self.robot))
        self._set("strategy", _strategy_ref(t, "strategy", self.strategy))
        self._set("strategy_digest", _digest(self.strategy))
        self._set("controller", _controller_ref(t, "controller", self.controller))
        self._set("controller_digest", _controller_digest(self.controller))
        for name, cls in (("settings", Settings), ("criteria", Criteria), ("perturbation", Push),
                          ("lqr", LQRDesign)):
            self._set(name, _typed(t, name, getattr(self, name), cls))
        self._set("criteria", _cop_in_rot_refs(t, self.criteria))

    def simulator(self, locked: bool = False):
        from balance_opt.sim.simulator import Simulator

        return Simulator(self.model(), list(self.q), self.strategy, self.settings, self.criteria, self.controller,
                         locked=locked, push=self.perturbation, lqr=self.lqr, plant=self.plant,
                         noise=None if self.noise.is_off else self.noise)


@dataclass(frozen=True)
class BoundTask(_AtPose):
    """One pair of perturbation bounds (p+ >= 0 >= p-) [kg m/s] of a strategy at a pose, found by
    bisection as ``search`` says (optionally joint-locked)."""

    kind: ClassVar[str] = "bound"
    result_schema: ClassVar[dict[str, str]] = {
        "p_plus": "num", "p_minus": "num", "smaller": "num", "J": "num", "tol": "num", "simulations": "int",
        "monotone": "bool", "notes": "list"}

    locked: bool = False
    search: BoundSearch = BoundSearch()

    def __post_init__(self) -> None:
        super().__post_init__()
        self._set("search", _typed(type(self).__name__, "search", self.search, BoundSearch))

    def run(self) -> dict:
        from balance_opt.bounds.search import bounds_of

        b = bounds_of(self.simulator(self.locked), self.search)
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

    def __post_init__(self) -> None:
        super().__post_init__()
        t = type(self).__name__
        self._set("push", _finite(t, "push", self.push))
        if isinstance(self.sample_every, bool) or not isinstance(self.sample_every, (int, np.integer)) \
                or self.sample_every < 1:
            raise ConfigError(f"{t}.sample_every must be a whole number of steps >= 1, got {self.sample_every!r}")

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

    def shape_problem(self, result: Any) -> str | None:
        n = 1 if self.locked else len(self.robot.links)  # a joint-locked push simulates the one-link model
        if result["n"] != n:
            model = "joint-locked model" if self.locked else "robot"
            return f"result.n is {result['n']}, not {n} (the links of the {model})"
        problem = _lengths_problem(result, {"q_ref": n}) or _lengths_problem(
            result["outcome"], {"peak_tau": n, "cop_range": 2, "alpha_range": 2}, "result.outcome")
        if problem is not None or not self.samples:
            return problem
        samples = result.get("samples")
        if not isinstance(samples, dict):
            return "result lacks 'samples' (the task samples its trajectory)"
        steps = samples.get("t")
        if not isinstance(steps, list) or not steps:
            return "result.samples.t is not a non-empty list"
        widths = {"q": n, "dq": n, "tau": n, "tau_default": n, "grf": 2, "com": 2}
        for name in SAMPLED:
            rows = samples.get(name)
            if not isinstance(rows, list) or len(rows) != len(steps):
                return f"result.samples.{name} is not a list of {len(steps)} samples"
            if name in widths and (bad := _rows_problem(rows, widths[name], f"result.samples.{name}")):
                return bad
        return None


@dataclass(frozen=True)
class MapRowTask(_AtPose):
    """One row of a survival map: the outcome reason of every push in ``pushes`` [kg m/s] at one
    ``value`` of ``axis``, and the row's bisected bounds (see :func:`balance_opt.analysis.maps.map_row`)."""

    kind: ClassVar[str] = "map_row"
    result_schema: ClassVar[dict[str, str]] = {"pushes": "vec", "reasons": "list", "p_plus": "num", "p_minus": "num"}

    axis: str = "height"
    value: float = 0.0
    pushes: tuple[float, ...] = ()
    method: str = "continuous"  # how cells and bounds are integrated (balance_opt.options.MAP_METHODS)

    def __post_init__(self) -> None:
        super().__post_init__()
        t = type(self).__name__
        if self.method not in MAP_METHODS:
            raise ConfigError(f"{t}.method must be one of {', '.join(MAP_METHODS)}, got {self.method!r}")
        self._set("value", _finite(t, "value", self.value))
        self._set("pushes", tuple(_finite(t, "pushes", p) for p in self.pushes))
        if self.plant is not None or not self.noise.is_off:
            raise ConfigError(f"{t}: a map row takes no plant or noise (model error acts on bounds and pushes)")
        if not self.pushes:
            raise ConfigError(f"{t}.pushes: a map row needs at least one push [kg m/s]")

    def run(self) -> dict:
        from balance_opt.analysis.maps import map_row

        reasons, (p_plus, p_minus) = map_row(self.robot.to_dict(), np.asarray(self.q, float), self.strategy,
                                             self.settings, self.criteria, self.axis, self.value,
                                             list(self.pushes), push=self.perturbation, lqr=self.lqr,
                                             controller=self.controller, method=self.method)
        return {"pushes": [float(p) for p in self.pushes], "reasons": reasons, "p_plus": p_plus, "p_minus": p_minus}

    def shape_problem(self, result: Any) -> str | None:
        if result["pushes"] != [float(p) for p in self.pushes]:
            return f"result.pushes are not this row's {len(self.pushes)} pushes"
        return _lengths_problem(result, {"reasons": len(self.pushes)})


VIABILITY_SIDE_SCHEMA = {"bound": "num", "certified_by": "str", "tracked": "num?", "nlp": "num?", "gap": "num?",
                         "strategy": "str", "strategy_bound": "num", "optima": "list", "attempts": "list", "tol": "num"}


@dataclass(frozen=True)
class ViabilityTask(Task):
    """Certified viability bounds at a pose ``q`` [rad] (:func:`balance_opt.viability.search.viability_bounds`)
    under the settings, criteria, push and LQR weights, with the transcription's and certificate's ``search``;
    the strategies' floor adapts the default law ``controller`` (a registered name or ``path/to/file.py:Name``;
    default ``lqr``; the certificate's tracking law is its own); the result holds both sides, the strategies'
    bounds under the same criteria, and each side's certified recovery (``recoveries``: the mesh times [s],
    states and torques [N m] of the tracked optimal trajectory)."""

    kind: ClassVar[str] = "viability"
    result_schema: ClassVar[dict[str, str]] = {"q_ref": "vec", "p_plus": "num", "p_minus": "num", "plus": "dict",
                                               "minus": "dict", "strategies": "dict", "recoveries": "dict"}

    robot: Robot
    q: tuple[float, ...]
    settings: Settings = Settings()
    criteria: Criteria = Criteria()
    perturbation: Push = Push()
    lqr: LQRDesign = LQRDesign()
    search: ViabilitySearch = ViabilitySearch()
    controller: str = "lqr"  # the default law of the strategies' floor (default: the paper's LQR)
    bound_search: BoundSearch = BoundSearch()  # the strategies' floor's bound search (a study's bounds:)
    controller_digest: str | None = field(default=None, init=False)
    strategies_digest: tuple[str | None, ...] = field(default=(), init=False)  # of search.strategies' files

    def __post_init__(self) -> None:
        t = type(self).__name__
        self._set("robot", _typed(t, "robot", self.robot, Robot))
        self._set("q", _pose_angles(t, self.q, self.robot))
        for name, cls in (("settings", Settings), ("criteria", Criteria), ("perturbation", Push),
                          ("lqr", LQRDesign), ("search", ViabilitySearch), ("bound_search", BoundSearch)):
            self._set(name, _typed(t, name, getattr(self, name), cls))
        self._set("criteria", _cop_in_rot_refs(t, self.criteria))
        # the floor's strategies by reference (a worker finds a user strategy by its file; editing it
        # invalidates the stored result through its digest)
        refs = tuple(_strategy_ref(t, "search.strategies", s) for s in self.search.strategies)
        if refs != self.search.strategies:
            self._set("search", replace(self.search, strategies=refs))
        self._set("strategies_digest", tuple(_digest(r) for r in refs))
        self._set("controller", _controller_ref(t, "controller", self.controller))
        self._set("controller_digest", _controller_digest(self.controller))

    def run(self) -> dict:
        from balance_opt.viability.search import viability_bounds

        b = viability_bounds(self.model(), np.asarray(self.q, float), self.search, settings=self.settings,
                             criteria=self.criteria, push=self.perturbation, lqr=self.lqr, controller=self.controller,
                             bound_search=self.bound_search)
        out = b.to_dict()
        out["recoveries"] = {}
        for name, side in (("plus", b.plus), ("minus", b.minus)):
            r = None if side is None else side.recovery
            if r is not None:
                out["recoveries"][name] = {"push": r.push, "t": r.t, "x": r.x, "tau": r.tau}
        return out

    @classmethod
    def result_problem(cls, result: Any) -> str | None:
        problem = super().result_problem(result)
        for side in ("plus", "minus"):
            if problem is None:
                problem = _fields_problem(result[side], VIABILITY_SIDE_SCHEMA, f"result.{side}")
        if problem is None and not (result["p_plus"] >= 0 >= result["p_minus"]):
            problem = "result has p_plus < 0 or p_minus > 0"
        return problem

    def shape_problem(self, result: Any) -> str | None:
        return _lengths_problem(result, {"q_ref": len(self.robot.links)})


TASKS: dict[str, type[Task]] = {t.kind: t for t in (PoseTask, BoundTask, TrajectoryTask, MapRowTask, ViabilityTask)}


def _pose_angles(task: str, q: Any, robot: Robot) -> tuple[float, ...]:
    """The joint angles ``q`` [rad] of a task at a pose: finite numbers, one per joint of ``robot``."""
    try:
        angles = tuple(finite_number(v) for v in q)
    except (TypeError, ValueError):
        raise ConfigError(f"{task}.q must be joint angles [rad], finite numbers, got {q!r}") from None
    if len(angles) != len(robot.links):
        raise ConfigError(f"{task}.q has {len(angles)} angles; robot {robot.name!r} has {len(robot.links)} joints")
    return angles


def _cop_in_rot_refs(task: str, criteria: Criteria) -> Criteria:
    """``criteria`` with each ``cop_in_rot`` entry the reference of the strategy it names (a worker
    process finds a user strategy by its file)."""
    refs = tuple(_strategy_ref(task, "criteria.cop_in_rot", s) for s in criteria.cop_in_rot)
    return criteria if refs == criteria.cop_in_rot else replace(criteria, cop_in_rot=refs)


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


def _lengths_problem(data: dict, lengths: dict[str, int], where: str = "result") -> str | None:
    """Why a list of ``data`` (whose types passed the schema) does not have its length, or None."""
    for key, length in lengths.items():
        if len(data[key]) != length:
            return f"{where}.{key} has {len(data[key])} entries, not {length}"
    return None


def _rows_problem(rows: list, width: int, where: str) -> str | None:
    """Why ``rows`` is not a list of lists of ``width`` finite numbers, or None."""
    for i, row in enumerate(rows):
        if not _type_ok(row, "vec") or len(row) != width:
            return f"{where}[{i}] is not {width} finite numbers"
    return None


def result_problem(kind: str, result: Any) -> str | None:
    """Why a stored result of a task kind cannot be used (missing or mistyped fields), or None."""
    task = TASKS.get(kind)
    return None if task is None else task.result_problem(result)


# ------------------------------------------------------------------ execute
def execute(task: Task) -> dict:
    """Run one task; returns ``{"status": "ok", "result": ...}`` or a failure with its reason, and raises only
    KeyboardInterrupt: where a Ctrl-C or SIGTERM arrived during the task, even one that a CasADi call swallowed
    and answered with another error (:class:`balance_opt._util.interrupts.Remembered`)."""
    from balance_opt.dynamics.compiled import compiles

    t0 = time.perf_counter()
    mark = len(compiles())
    info = {"host": socket.gethostname(), "pid": os.getpid()}
    try:
        with Remembered():  # an interrupt that CasADi turned into another error ends the run, not the task
            result = task.run()
        bad = nonfinite(result)
        if bad is not None:
            raise TaskFailure(f"non-finite value at {bad} (a diverging simulation?)")
        outcome = {"status": "ok", "result": plain(result), "reason": None, "seconds": time.perf_counter() - t0}
    except Exception as exc:  # noqa: BLE001 - recorded, reported and retried on the next run
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        outcome = {"status": "failed", "result": None, "reason": f"{type(exc).__name__}: {exc}".strip(),
                   "traceback": "".join(tb[-6:]), "seconds": time.perf_counter() - t0}
    # the libraries this task compiled, for the run's one summary line (not stored with the result)
    return outcome | info | {"compiled": [dataclasses.asdict(c) for c in compiles(mark)]}
