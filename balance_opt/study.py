"""Studies from YAML: the schema, its validation, the task plan, result tables and the CLI.

A *study* file names a robot, CoM heights, pose criteria, strategies, bound and
simulation settings, failure criteria, optimiser settings, trajectories and the
figures to draw (see README.md, "Studies", for every key). A *suite* file lists
study files and runs them together (tasks shared by several studies run once).

``balance-opt study FILE [--out DIR] [--workers N | --scheduler tcp://HOST:PORT]``
validates the whole file (and, for a suite, every member) before any work starts,
splits it into tasks (:mod:`balance_opt.runner`), runs them, and writes under DIR:

* ``tasks/<kind>/<key>.json``: one record per task (the resumable store);
* per study (DIR itself, or DIR/<study> in a suite): ``tables/poses.csv``,
  ``bounds.csv``, ``outcomes.csv``, ``trajectories.csv``, ``tasks.csv`` (tidy: one row
  per pose, bound, simulated push, trajectory sample, task), ``manifest.json``
  (resolved config, versions, git revision, timings), ``numbers.json`` (the headline
  numbers compared with the paper) and ``figures/*.pdf|png``.

``balance-opt plot DIR`` redraws every figure from the tables and manifest alone.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import re
import subprocess
import sys
import warnings
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from . import __version__
from .exceptions import ConfigError
from .options import Criteria, Settings

__all__ = ["ConfigError", "StudyConfig", "SuiteConfig", "load_config", "plan", "run_config", "write_tables",
           "read_study", "add_study_arguments", "add_plot_arguments", "FIGURE_NAMES"]



def _known_strategy(name: str) -> str:
    """A registered strategy name (built-in, or loaded through the study's user_strategies)."""
    from . import strategies

    if ":" in name:
        raise ValueError(f"{name!r}: load a user strategy with user_strategies: [{name}] and use its name here")
    if name not in strategies.names():
        raise ValueError(f"unknown strategy {name!r}; choose one of {', '.join(strategies.names())} "
                         "(a user strategy: list its file in user_strategies)")
    return name


def _builtin_strategies() -> list[str]:
    from . import strategies

    return list(strategies.builtin_names())


Strategy = Annotated[str, AfterValidator(_known_strategy)]
FIGURE_NAMES = ("fig4a", "fig4b", "fig4c", "fig4d", "fig4e", "fig4f", "fig5", "fig6", "fig7a", "fig7b")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


# ===================================================================== schema
def _confined_out(v: str | None) -> str | None:
    """An ``out`` key of a file: a relative path inside the working directory (no '..', not absolute);
    a folder elsewhere is chosen only by typing --out."""
    if v is None:
        return v
    p = Path(v)
    if p.is_absolute() or ".." in p.parts or not v.strip():
        raise ValueError(f"{v!r} must be a relative folder inside the working directory (no '..', not "
                         f"absolute); to write elsewhere, give --out on the command line")
    return v


class _Section(BaseModel):
    """A mapping with a fixed set of keys; unknown keys are reported with the allowed ones."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def _positive_int(name: str, minimum: int = 1):
    def check(cls, v: int) -> int:
        if v < minimum:
            raise ValueError(f"must be a whole number >= {minimum}, got {v}")
        return v

    return field_validator(name)(classmethod(check))


class PoseSpec(_Section):
    """A pose criterion: ``effort`` (Eq. 15), or ``robust`` / ``maximin`` under a strategy.

    Written as a mapping or as the string ``effort``, ``robust-atr``, ``maximin-utr``, ..."""

    criterion: Literal["effort", "robust", "maximin"]
    strategy: Strategy | None = None

    @model_validator(mode="before")
    @classmethod
    def _from_string(cls, data: Any) -> Any:
        if isinstance(data, str):
            m = re.fullmatch(r"(effort)|(robust|maximin)-([a-z][a-z0-9_]*)", data.strip())
            if not m:
                raise ValueError(f"{data!r} is not a pose criterion; write effort, robust-STRATEGY or "
                                 f"maximin-STRATEGY with STRATEGY a strategy name such as atr "
                                 f"(or a mapping {{criterion: ..., strategy: ...}})")
            return {"criterion": "effort"} if m.group(1) else {"criterion": m.group(2), "strategy": m.group(3)}
        return data

    @model_validator(mode="after")
    def _strategy_fits(self) -> "PoseSpec":
        if self.criterion == "effort" and self.strategy is not None:
            raise ValueError("the effort criterion (min Phi^T Phi) takes no strategy; remove 'strategy'")
        if self.criterion != "effort" and self.strategy is None:
            raise ValueError(f"criterion {self.criterion!r} needs a strategy, e.g. {self.criterion}-atr")
        return self

    @property
    def label(self) -> str:
        return "effort" if self.criterion == "effort" else f"{self.criterion}-{self.strategy}"


def _resolvable(tol: float) -> float:
    """A bound tolerance the bisection can reach in double precision (pushes up to the default p_max)."""
    from .bounds import MIN_RELATIVE_TOL

    need = MIN_RELATIVE_TOL * 2000.0
    if tol < need:
        raise ValueError(f"{tol:g} kg m/s is below what double precision resolves for pushes up to 2000 kg m/s; "
                         f"it must be >= {need:g} kg m/s")
    return tol


class BoundSettings(_Section):
    """Perturbation bounds found at every pose of the study."""

    strategies: list[Strategy] = Field(default_factory=_builtin_strategies)
    locked: list[Strategy] = []
    tol: float = 0.01
    check: bool = True

    @field_validator("tol")
    @classmethod
    def _tol(cls, v: float) -> float:
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"must be > 0 kg m/s (the bisection tolerance), got {v}")
        return _resolvable(v)

    @field_validator("strategies", "locked")
    @classmethod
    def _unique(cls, v: list) -> list:
        if len(set(v)) != len(v):
            raise ValueError(f"lists a strategy twice: {v}")
        return v


# The integration settings and failure criteria of a study are the option sets of the Python API and
# the CLI (balance_opt.options), with the same keys, defaults and checks.
SimulationSettings = Settings
FailureCriteria = Criteria


class OptimiserSettings(_Section):
    """IPOPT multistart settings of the pose optimisations."""

    starts: int = 16
    seed: int = 0
    refine: int = 2
    opt_tol: float = 1e-3
    max_iter: int = 25
    scan: int = 0  # robust criteria: poses of a dense scan the result must match or beat (0: none)

    _starts = _positive_int("starts")
    _seed = _positive_int("seed", 0)
    _refine = _positive_int("refine")
    _max_iter = _positive_int("max_iter")
    _scan = _positive_int("scan", 0)

    @field_validator("opt_tol")
    @classmethod
    def _opt_tol(cls, v: float) -> float:
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"must be > 0 kg m/s (the bound tolerance inside the optimisation), got {v}")
        return _resolvable(v)


class PushFrom(_Section):
    """A push equal to ``fraction`` times a bound found in the same study (Fig. 7b)."""

    strategy: Strategy = "lqr"
    side: Literal["plus", "minus"] = "plus"
    locked: bool = False
    fraction: float = 1.0

    @field_validator("fraction")
    @classmethod
    def _fraction(cls, v: float) -> float:
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"must be > 0, got {v}")
        return v


class TrajectorySpec(_Section):
    """Single pushes simulated at the poses of one criterion: either fixed ``pushes`` [kg m/s]
    or ``push_from`` a bound; ``samples`` keeps the trajectory (every ``sample_every`` steps)."""

    pose: str = "effort"
    heights: list[float] | None = None
    strategies: list[Strategy] = Field(default_factory=_builtin_strategies)
    locked: bool = False
    pushes: list[float] | None = None
    push_from: PushFrom | None = None
    samples: bool = True
    sample_every: int = 5

    _sample_every = _positive_int("sample_every")

    @model_validator(mode="after")
    def _one_push(self) -> "TrajectorySpec":
        if (self.pushes is None) == (self.push_from is None):
            raise ValueError("give exactly one of 'pushes' (a list of impulses in kg m/s) or 'push_from' "
                             "(a bound of this study)")
        if self.pushes is not None and (not self.pushes or not all(math.isfinite(p) for p in self.pushes)):
            raise ValueError(f"pushes must be a non-empty list of finite impulses [kg m/s], got {self.pushes}")
        if self.pushes is not None:
            first: dict[float, int] = {}
            for i, p in enumerate(self.pushes):
                if float(p) in first:
                    raise ValueError(f"pushes lists the impulse {p!r} kg m/s twice (entries {first[float(p)]} "
                                     f"and {i})")
                first[float(p)] = i
        if self.heights is not None:
            if not all(math.isfinite(h) and h > 0 for h in self.heights):
                raise ValueError(f"heights must be positive finite CoM heights [m]")
            rounded = [round(float(h), 10) for h in self.heights]
            if len(set(rounded)) != len(rounded):
                twice = next(h for h, r in zip(self.heights, rounded) if rounded.count(r) > 1)
                raise ValueError(f"heights lists {twice!r} m twice (the same to 1e-10 m)")
        return self


class MapSpec(_Section):
    """A survival map (:mod:`balance_opt.maps`) at the poses of one criterion: push magnitudes
    ``pushes`` [kg m/s] x ``values`` of ``axis`` (``height``: the push point height [m], or a
    number field of the failure criteria), per strategy; each (height, strategy, value) row is a task."""

    name: str
    pose: str = "effort"
    heights: list[float] | None = None
    strategies: list[Strategy] = Field(default_factory=_builtin_strategies)
    axis: str = "height"
    values: list[float]
    pushes: list[float]

    @field_validator("values", "pushes", mode="before")
    @classmethod
    def _ranges(cls, v: Any) -> Any:
        return HeightRange.model_validate(v).values() if isinstance(v, dict) else v

    @model_validator(mode="after")
    def _check(self) -> "MapSpec":
        from .maps import map_axes

        if self.axis not in map_axes(study=True):
            raise ValueError(f"axis {self.axis!r} is not a map axis; choose one of {', '.join(map_axes(study=True))}")
        for key in ("values", "pushes"):
            v = getattr(self, key)
            if len(v) < 1 or not all(math.isfinite(x) for x in v):
                raise ValueError(f"{key} must be a non-empty list (or {{start, stop, step}}) of finite numbers")
        if len(self.pushes) < 2:
            raise ValueError("pushes needs at least two impulses [kg m/s]")
        if not _NAME.match(self.name):
            raise ValueError(f"name {self.name!r}: use letters, digits, '_', '-', '.' (it names files)")
        return self


class AnimationSpec(_Section):
    """An animation (GIF/MP4) of one push per strategy at the poses of one criterion, drawn from the
    sampled trajectories (planned here like a trajectories entry), and an optional filmstrip."""

    name: str
    pose: str = "effort"
    heights: list[float] | None = None
    strategies: list[Strategy] = Field(default_factory=_builtin_strategies)
    push: float
    format: Literal["gif", "mp4"] = "gif"
    fps: float = 20.0
    duration: float | None = None
    filmstrip: list[float] | None = None
    sample_every: int = 5

    _sample_every = _positive_int("sample_every")

    @model_validator(mode="after")
    def _check(self) -> "AnimationSpec":
        if not math.isfinite(self.push):
            raise ValueError(f"push must be a finite impulse [kg m/s], got {self.push}")
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"fps must be > 0, got {self.fps}")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration must be > 0 s, got {self.duration}")
        if not _NAME.match(self.name):
            raise ValueError(f"name {self.name!r}: use letters, digits, '_', '-', '.' (it names files)")
        return self

    def trajectory(self) -> "TrajectorySpec":
        return TrajectorySpec(pose=self.pose, heights=self.heights, strategies=self.strategies, pushes=[self.push],
                              samples=True, sample_every=self.sample_every)


class HeightRange(_Section):
    start: float
    stop: float
    step: float

    def values(self) -> list[float]:
        if not self.step > 0:
            raise ValueError(f"step must be > 0 m, got {self.step}")
        if self.stop < self.start:
            raise ValueError(f"stop ({self.stop}) must be >= start ({self.start})")
        count = math.floor((self.stop - self.start) / self.step + 1e-9) + 1
        if count > MAX_TASKS:
            raise ValueError(f"the range from {self.start:g} to {self.stop:g} m in steps of {self.step:g} m has "
                             f"{count:.3g} heights; at most {MAX_TASKS} are allowed (a larger step)")
        return [round(self.start + i * self.step, 10) for i in range(count)]


class StudyConfig(_Section):
    """One study (see README.md, "Studies")."""

    study: str
    description: str = ""
    robot: str | dict = "atlas"
    user_strategies: list[str] = []
    heights: list[float]
    # default factories: built when a file is read, not at import (``balance-opt --help`` stays light)
    poses: list[PoseSpec] = Field(default_factory=lambda: [PoseSpec(criterion="effort")])
    bounds: BoundSettings = Field(default_factory=BoundSettings)
    simulation: SimulationSettings = Field(default_factory=SimulationSettings)
    criteria: FailureCriteria = Field(default_factory=FailureCriteria)
    optimiser: OptimiserSettings = Field(default_factory=OptimiserSettings)
    trajectories: list[TrajectorySpec] = []
    maps: list[MapSpec] = []
    animations: list[AnimationSpec] = []
    figures: list[Literal[FIGURE_NAMES]] = []  # type: ignore[valid-type]
    out: str | None = None

    @field_validator("study")
    @classmethod
    def _name(cls, v: str) -> str:
        if not _NAME.match(v):
            raise ValueError(f"{v!r} is not a usable name; use letters, digits, '_', '-', '.' (it names a folder)")
        return v

    _out = field_validator("out")(classmethod(lambda cls, v: _confined_out(v)))

    @field_validator("heights", mode="before")
    @classmethod
    def _heights(cls, v: Any) -> Any:
        if isinstance(v, dict):
            return HeightRange.model_validate(v).values()
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return [v]
        return v

    @field_validator("heights")
    @classmethod
    def _heights_ok(cls, v: list[float]) -> list[float]:
        if not v:
            raise ValueError("needs at least one CoM height [m]")
        if not all(math.isfinite(h) and h > 0 for h in v):
            raise ValueError(f"CoM heights must be positive finite numbers of metres, got {v}")
        seen: dict[float, int] = {}
        for i, h in enumerate(v):
            r = round(float(h), 10)  # heights are kept to 1e-10 m
            if r in seen:
                raise ValueError(f"lists the height {h!r} m (entry {i}) twice: entry {seen[r]} is {v[seen[r]]!r} m, "
                                 f"the same to 1e-10 m")
            seen[r] = i
        return list(seen)

    @field_validator("poses")
    @classmethod
    def _poses(cls, v: list[PoseSpec]) -> list[PoseSpec]:
        labels = [p.label for p in v]
        if len(set(labels)) != len(labels):
            raise ValueError(f"lists a pose criterion twice: {labels}")
        return v

    @property
    def pose_labels(self) -> list[str]:
        return [p.label for p in self.poses]


class SuiteConfig(_Section):
    """Several study files run together: ``studies`` are paths relative to the suite file."""

    suite: str
    description: str = ""
    studies: list[str]
    out: str | None = None

    @field_validator("suite")
    @classmethod
    def _name(cls, v: str) -> str:
        if not _NAME.match(v):
            raise ValueError(f"{v!r} is not a usable name; use letters, digits, '_', '-', '.'")
        return v

    _out = field_validator("out")(classmethod(lambda cls, v: _confined_out(v)))

    @field_validator("studies")
    @classmethod
    def _some(cls, v: list[str]) -> list[str]:
        if not v:
            raise ValueError("needs at least one study file")
        return v


# ================================================================ validation
_TYPE_WORDS = {
    "float_type": "must be a number", "int_type": "must be a whole number", "bool_type": "must be true or false",
    "string_type": "must be a string", "list_type": "must be a list", "dict_type": "must be a mapping",
    "model_type": "must be a mapping", "missing": "is required but missing",
    "int_from_float": "must be a whole number", "float_parsing": "must be a number",
}


def _inner_section(annotation) -> type | None:
    """The _Section class inside an annotation such as ``list[PoseSpec] | None``."""
    import typing

    if isinstance(annotation, type) and (issubclass(annotation, _Section) or annotation in (Settings, Criteria)):
        return annotation
    for arg in typing.get_args(annotation):
        if (found := _inner_section(arg)) is not None:
            return found
    return None


def _fields(cls: type) -> dict:
    """The fields of a section (a pydantic model or an option set's pydantic dataclass)."""
    return cls.model_fields if hasattr(cls, "model_fields") else cls.__pydantic_fields__


def _section_at(root: type, loc: tuple) -> type | None:
    cls = root
    for part in loc:
        if isinstance(part, int) or cls is None:
            continue
        field = _fields(cls).get(part)
        if field is not None:
            cls = _inner_section(field.annotation)
    return cls


def _where(root: type, loc: tuple) -> str:
    """``bounds.tol``, ``poses[1]``: the key path of a pydantic error location (validator tags dropped)."""
    out, cls = "", root
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            continue
        fields = _fields(cls) if cls is not None else {}
        if cls is not None and part not in fields and loc.index(part) < len(loc) - 1:
            continue  # a union or validator tag
        out += f".{part}" if out else str(part)
        if part in fields:
            cls = _inner_section(fields[part].annotation)
    return out


def _messages(exc: ValidationError, root: type) -> list[str]:
    lines, seen = [], set()
    for err in exc.errors(include_url=False):
        loc = tuple(err["loc"])
        where = _where(root, loc)
        kind = err["type"]
        if kind in ("extra_forbidden", "unexpected_keyword_argument"):
            kind = "extra_forbidden"
            parent = _section_at(root, loc[:-1])
            allowed = ", ".join(_fields(parent)) if parent is not None else "?"
            msg = f"unknown key; allowed keys here: {allowed}"
        elif kind in ("value_error", "assertion_error"):
            msg = str(err["msg"]).removeprefix("Value error, ").removeprefix("Assertion failed, ")
        elif kind == "literal_error":
            msg = "must be one of " + str(err.get("ctx", {}).get("expected", err["msg"]))
        elif kind in ("model_type", "dict_type", "model_attributes_type", "dataclass_type"):
            parent = _section_at(root, loc)
            keys = f" with the keys {', '.join(_fields(parent))}" if parent is not None else ""
            msg = f"must be a mapping{keys}"
        elif kind in _TYPE_WORDS:
            msg = _TYPE_WORDS[kind]
        else:
            msg = err["msg"]
        if kind not in ("missing", "value_error", "extra_forbidden") and "input" in err \
                and not isinstance(err["input"], dict):
            msg += f" (got {err['input']!r})"
        line = f"{where or '(top level)'}: {msg}"
        if line not in seen:
            seen.add(line)
            lines.append(line)
    return lines


def _raise(path: Path, problems: list[str]) -> None:
    if len(problems) == 1:
        raise ConfigError(f"{path}: {problems[0]}")
    raise ConfigError(f"{path}: {len(problems)} problems:\n  " + "\n  ".join(problems))


MAX_YAML_NODES = 100_000  # values in a study file once its aliases are expanded
MAX_TASKS = 100_000  # tasks one study or suite may plan


def _expanded_nodes(root) -> int:
    """How many values a YAML node graph holds once every alias is expanded (shared nodes counted
    each time they are used), computed without expanding it."""
    memo: dict[int, int] = {}

    def size(node) -> int:
        if id(node) in memo:
            return memo[id(node)]
        memo[id(node)] = 1  # a recursive alias counts once here (safe_load rejects none, pydantic does)
        if isinstance(node, yaml.MappingNode):
            n = 1 + sum(size(k) + size(v) for k, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            n = 1 + sum(size(v) for v in node.value)
        else:
            n = 1
        memo[id(node)] = n
        return n

    return size(root) if root is not None else 0


def _nonfinite_key(value: Any, where: str = "") -> str | None:
    """The key path of the first NaN or infinity in parsed YAML, or None."""
    if isinstance(value, dict):
        for k, v in value.items():
            if (hit := _nonfinite_key(v, f"{where}.{k}" if where else str(k))) is not None:
                return hit
    elif isinstance(value, list):
        for i, v in enumerate(value):
            if (hit := _nonfinite_key(v, f"{where}[{i}]")) is not None:
                return hit
    elif isinstance(value, float) and not math.isfinite(value):
        return f"{where or '(top level)'}: must be a finite number, got {value}"
    return None


def _read_yaml(path: Path) -> dict:
    if not path.exists():
        raise ConfigError(f"{path}: no such study file")
    if not path.is_file():
        raise ConfigError(f"{path}: is a folder, not a study file")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read this study file ({type(exc).__name__})") from None
    try:
        nodes = _expanded_nodes(yaml.compose(text, Loader=yaml.SafeLoader))
        if nodes > MAX_YAML_NODES:
            raise ConfigError(f"{path}: its aliases expand to {nodes:.3g} values; at most {MAX_YAML_NODES} are "
                              f"allowed (write the values out, or use a heights range)")
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or ""
        raise ConfigError(f"{path}: not valid YAML{where}{': ' + problem if problem else ''}") from None
    if isinstance(data, dict) and (bad := _nonfinite_key(data)) is not None:
        raise ConfigError(f"{path}: {bad}")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a study file must be a mapping (keys study, heights, poses, ...) "
                          f"or a suite (keys suite, studies); got {type(data).__name__}")
    return data


@dataclass
class LoadedStudy:
    """A validated study: its file, config, robot and where its results go."""

    path: Path
    config: StudyConfig
    robot: Any  # Robot
    reach: tuple[float, float]

    @property
    def name(self) -> str:
        return self.config.study


@dataclass
class LoadedConfig:
    path: Path
    kind: str  # "study" | "suite"
    name: str
    studies: list[LoadedStudy]
    out: str | None
    raw: dict


def load_config(path: str | Path) -> LoadedConfig:
    """Read and validate a study or suite file (every member of a suite) before any work starts."""
    path = Path(path)
    data = _read_yaml(path)
    if "suite" in data or "studies" in data:
        try:
            suite = SuiteConfig.model_validate(data)
        except ValidationError as exc:
            _raise(path, _messages(exc, SuiteConfig))
        members, problems, names = [], [], {}
        for i, rel in enumerate(suite.studies):
            member = (path.parent / rel)
            try:
                st = _load_study(member, _read_yaml(member))
            except ConfigError as exc:
                problems.append(f"studies[{i}]: " + str(exc).replace("\n  ", "\n    "))
                continue
            if st.name in names:
                problems.append(f"studies[{i}] ({rel}): study name {st.name!r} is also used by {names[st.name]}; "
                                f"names must differ (each names a results folder)")
            names[st.name] = rel
            members.append(st)
        if problems:
            _raise(path, problems)
        return LoadedConfig(path, "suite", suite.suite, members, suite.out, data)
    st = _load_study(path, data)
    return LoadedConfig(path, "study", st.name, [st], st.config.out, data)


def _load_user_strategies(path: Path, data: dict) -> list[str]:
    """Load the files named by ``user_strategies`` (relative to the study file), so that
    their strategies' names validate; returns the problems found."""
    from . import strategies

    specs = data.get("user_strategies") if isinstance(data, dict) else None
    if not isinstance(specs, list):
        return []
    problems = []
    for i, spec in enumerate(specs):
        if not isinstance(spec, str) or ":" not in spec:
            problems.append(f"user_strategies[{i}]: {spec!r} must be 'path/to/file.py:Name' (a path relative to "
                            "the study file's folder)")
            continue
        file, _, attr = spec.rpartition(":")
        full = Path(file) if Path(file).is_absolute() else path.parent / file
        try:
            strategies.get(f"{full}:{attr}")
        except strategies.StrategyError as exc:
            problems.append(f"user_strategies[{i}]: {exc}")
    return problems


def _load_study(path: Path, data: dict) -> LoadedStudy:
    loading = _load_user_strategies(path, data)
    if loading:
        _raise(path, loading)
    try:
        cfg = StudyConfig.model_validate(data)
    except ValidationError as exc:
        _raise(path, _messages(exc, StudyConfig))
    problems: list[str] = []
    robot = _robot(path, cfg, problems)
    reach = (0.0, math.inf)
    if robot is not None:
        reach = _reach(robot)
        heights = {("heights", i): h for i, h in enumerate(cfg.heights)}
        for t, tr in enumerate(cfg.trajectories):
            for i, h in enumerate(tr.heights or []):
                heights[(f"trajectories[{t}].heights", i)] = h
        for key, entries in (("maps", cfg.maps), ("animations", cfg.animations)):
            for t, e in enumerate(entries):
                for i, h in enumerate(e.heights or []):
                    heights[(f"{key}[{t}].heights", i)] = h
        for (key, i), h in heights.items():
            if not reach[0] - 1e-9 <= h <= reach[1] + 1e-9:
                problems.append(f"{key}[{i}]: no pose of robot {robot.name!r} has its CoM at {h:g} m within the "
                                f"joint limits; its reachable CoM heights are [{reach[0]:.4f}, {reach[1]:.4f}] m")
    problems += _semantic(cfg, robot.n if robot is not None else 3)
    if problems:
        _raise(path, problems)
    return LoadedStudy(path, cfg, robot, reach)


def _robot(path: Path, cfg: StudyConfig, problems: list[str]):
    from .model import Robot, RobotError

    try:
        if isinstance(cfg.robot, dict):
            return Robot.from_dict(cfg.robot, source="robot")
        if cfg.robot in ("atlas",):
            return Robot.builtin(cfg.robot)
        file = Path(cfg.robot)
        file = file if file.is_absolute() else path.parent / file
        if not file.is_file():
            problems.append(f"robot: {cfg.robot!r} is neither a built-in robot (atlas) nor a robot YAML file "
                            f"(looked for {file}; a relative path is taken from the study file's folder)")
            return None
        return Robot.from_yaml(file)
    except RobotError as exc:
        problems.append(f"robot: {exc}")
        return None


def _reach(robot) -> tuple[float, float]:
    """The robot's reachable CoM heights [m] (cached by :func:`balance_opt.poses.reachable_heights`)."""
    from .dynamics import Model
    from .poses import reachable_heights

    return reachable_heights(Model(robot))


def _consistency(cfg: StudyConfig) -> tuple[list[str], list[str]]:
    """The checks across settings and criteria that the CLI makes too (simulate.consistency)."""
    from .simulate import consistency

    return consistency(cfg.simulation, cfg.criteria)


def _trajectory_bytes(steps: int, n: int = 3) -> float:
    """Rough peak memory of one trajectory task [bytes]: the sampled arrays of a rollout of ``steps``
    steps (4n + 9 doubles per step), about three copies of them while the result is built."""
    return 3.0 * 8 * (4 * n + 9) * (steps + 1)


def _physical_memory() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return None


def check_plan(config: "LoadedConfig", specs: list) -> None:
    """Refuse a plan of more than MAX_TASKS tasks before any work starts."""
    if len(specs) > MAX_TASKS:
        raise ConfigError(f"{config.path}: plans {len(specs):,} tasks; at most {MAX_TASKS:,} are allowed "
                          f"(fewer heights, poses, strategies or pushes)")


def _semantic(cfg: StudyConfig, n: int = 3) -> list[str]:
    """Checks across keys: trajectories refer to computed poses and bounds, figures have their data."""
    problems = []
    labels = cfg.pose_labels
    if cfg.trajectories:  # a trajectory task holds every step of its push in memory
        steps = cfg.simulation.steps
        need = _trajectory_bytes(steps, n)
        have = _physical_memory()
        if have and need > have / 2:
            problems.append(f"simulation.horizon: a trajectory of {steps:,} steps needs about {need / 2**30:.1f} GiB "
                            f"in its worker, more than half of this machine's {have / 2**30:.1f} GiB; "
                            f"shorten the horizon or enlarge dt")
    errors, warns = _consistency(cfg)
    problems += [f"criteria.window: {e} (simulation.horizon)" for e in errors]
    for w in warns:
        warnings.warn(f"simulation.dt: {w}", UserWarning, stacklevel=2)
    bounds = {(s, False) for s in cfg.bounds.strategies} | {(s, True) for s in cfg.bounds.locked}
    for t, tr in enumerate(cfg.trajectories):
        if tr.pose not in labels:
            problems.append(f"trajectories[{t}].pose: {tr.pose!r} is not among this study's poses {labels}")
        pf = tr.push_from
        if pf is not None and (pf.strategy, pf.locked) not in bounds:
            where = "bounds.locked" if pf.locked else "bounds.strategies"
            problems.append(f"trajectories[{t}].push_from: the study finds no {'locked ' if pf.locked else ''}"
                            f"{pf.strategy} bound; add {pf.strategy} to {where}")
    names = [m.name for m in cfg.maps] + [a.name for a in cfg.animations]
    if len(set(names)) != len(names):
        problems.append(f"maps, animations: names must differ (each names a figure file), got {names}")
    for key, entries in (("maps", cfg.maps), ("animations", cfg.animations)):
        for i, e in enumerate(entries):
            if e.pose not in labels:
                problems.append(f"{key}[{i}].pose: {e.pose!r} is not among this study's poses {labels}")
    for name in cfg.figures:
        need = _figure_needs(name, cfg, labels, bounds)
        if need:
            problems.append(f"figures: {name} needs {need}")
    return problems


def _figure_needs(name: str, cfg: StudyConfig, labels: list[str], bounds: set) -> str | None:
    unlocked = {s for s, lk in bounds if not lk}
    if name in ("fig4a", "fig4b"):
        return None if labels else "at least one pose criterion in 'poses'"
    if name == "fig4c":
        own = [s for s in unlocked if f"robust-{s}" in labels]
        return None if own else ("a robust pose with that strategy's bound, e.g. poses: [robust-atr] and "
                                 "bounds.strategies: [atr]")
    pose = {"fig4d": "effort", "fig4e": "robust-atr", "fig4f": "robust-utr"}.get(name)
    if pose is not None:
        if pose not in labels:
            return f"the pose criterion {pose!r} in 'poses'"
        return None if unlocked else "at least one strategy in bounds.strategies"
    if name == "fig5":
        ok = any(tr.samples and tr.pushes for tr in cfg.trajectories)
        return None if ok else "a trajectories entry with 'pushes' and samples: true"
    if name == "fig6":
        return None if (labels and unlocked) else "poses and bounds.strategies"
    if name == "fig7a":
        return None if (cfg.bounds.locked and unlocked) else ("bounds of the joint-locked model "
                                                              "(bounds.locked, e.g. [lqr, atr]) and unlocked ones")
    if name == "fig7b":
        ok = any(tr.push_from is not None for tr in cfg.trajectories)
        return None if ok else "a trajectories entry with push_from (pushes equal to a bound)"
    return None


# ====================================================================== plan
def _hkey(y: float) -> str:
    """A height in a task id: 4 decimals where they are exact, else every digit (ids never merge heights)."""
    short = f"{y:.4f}"
    return short if float(short) == y else repr(float(y))


def _pkey(p: float) -> str:
    """An impulse in a task id: %g where it is exact, else every digit (ids never merge pushes)."""
    short = f"{p:g}"
    return short if float(short) == p else repr(float(p))


def plan(study: LoadedStudy, prefix: str = "") -> list:
    """The study's task specs (see :class:`balance_opt.runner.Spec`), ids prefixed by ``prefix``."""
    from .runner import Spec

    from . import strategies

    cfg = study.config
    robot = study.robot.to_dict()
    settings = asdict(cfg.simulation)
    criteria = asdict(cfg.criteria)
    # Task inputs name strategies so that a worker process can find them (a user file's
    # path, with a digest of the file so that editing it invalidates stored results).
    def ref(name: str) -> str:
        return strategies.get(name).ref

    digests = {name: strategies.digest(strategies.get(name)) for name in strategies.names()}
    digests = {k: v for k, v in digests.items() if v}
    criteria["cop_in_rot"] = [ref(s) for s in criteria["cop_in_rot"]]

    def strategy_inputs(name: str | None) -> dict[str, Any]:
        if name is None:
            return {"strategy": None}
        return {"strategy": ref(name)} | ({"strategy_digest": digests[name]} if name in digests else {})
    opt = cfg.optimiser
    specs: dict[str, Spec] = {}
    poses_by = {p.label: p for p in cfg.poses}

    def pose_spec(label: str, y: float) -> str:
        sid = f"{prefix}pose:{label}@{_hkey(y)}"
        if sid in specs:
            return sid
        p = poses_by[label]
        inputs: dict[str, Any] = {"robot": robot, "y_com": y, "criterion": p.criterion,
                                  **strategy_inputs(p.strategy), "starts": opt.starts, "seed": opt.seed}
        if p.criterion != "effort":
            inputs |= {"scan": opt.scan} if opt.scan else {}
            inputs |= {"refine": opt.refine, "opt_tol": opt.opt_tol, "max_iter": opt.max_iter,
                       "settings": settings, "criteria": criteria}
        specs[sid] = Spec(sid, "pose", lambda deps, inputs=inputs: inputs, (),
                          "pose:effort" if p.criterion == "effort" else f"pose:{p.criterion}",
                          {"pose": label, "criterion": p.criterion, "pose_strategy": p.strategy, "y_target": y})
        return sid

    def bound_spec(label: str, y: float, strategy: str, locked: bool) -> str:
        pid = pose_spec(label, y)
        sid = f"{prefix}bound:{label}@{_hkey(y)}:{strategy}:{'locked' if locked else 'unlocked'}"
        if sid in specs:
            return sid

        def build(deps, pid=pid, strategy=strategy, locked=locked):
            return {"robot": robot, "q": deps[pid]["q"], **strategy_inputs(strategy), "locked": locked,
                    "tol": cfg.bounds.tol, "check": cfg.bounds.check, "settings": settings, "criteria": criteria}

        specs[sid] = Spec(sid, "bound", build, (pid,), "bound",
                          {"pose": label, "y_target": y, "strategy": strategy, "locked": locked, "pose_id": pid})
        return sid

    for y in cfg.heights:
        for label in cfg.pose_labels:
            pose_spec(label, y)
    for y in cfg.heights:
        for label in cfg.pose_labels:
            for s in cfg.bounds.strategies:
                bound_spec(label, y, s, False)
            for s in cfg.bounds.locked:
                bound_spec(label, y, s, True)
    # animations are drawn from sampled trajectories, planned like trajectories entries
    for t, tr in enumerate(list(cfg.trajectories) + [a.trajectory() for a in cfg.animations]):
        for y in (tr.heights or cfg.heights):
            pid = pose_spec(tr.pose, y)
            for s in tr.strategies:
                if tr.pushes is not None:
                    pushes = [(_pkey(p), p, None) for p in tr.pushes]
                else:
                    pf = tr.push_from
                    bid = bound_spec(tr.pose, y, pf.strategy, pf.locked)
                    pushes = [(f"{pf.fraction:g}x{pf.strategy}{'-locked' if pf.locked else ''}-p{pf.side}", None, bid)]
                for tag, push, bid in pushes:
                    sid = (f"{prefix}trajectory:{tr.pose}@{_hkey(y)}:{s}:{'locked' if tr.locked else 'unlocked'}:"
                           f"{tag}")
                    if sid in specs:
                        continue

                    def build(deps, pid=pid, s=s, push=push, bid=bid, tr=tr):
                        if bid is not None:
                            b = deps[bid]
                            push = tr.push_from.fraction * (b["p_plus"] if tr.push_from.side == "plus"
                                                            else b["p_minus"])
                        return {"robot": robot, "q": deps[pid]["q"], **strategy_inputs(s), "locked": tr.locked,
                                "push": float(push), "settings": settings, "criteria": criteria,
                                "samples": tr.samples, "sample_every": tr.sample_every}

                    deps = (pid,) if bid is None else (pid, bid)
                    pf = tr.push_from
                    push_from = None if pf is None else (
                        ("" if pf.fraction == 1 else f"{pf.fraction:g} x ")
                        + f"{'locked' if pf.locked else 'unlocked'} {strategies.get(pf.strategy).label} bound "
                        + ("p+" if pf.side == "plus" else "p-"))
                    specs[sid] = Spec(sid, "trajectory", build, deps, "trajectory",
                                      {"pose": tr.pose, "y_target": y, "strategy": s, "locked": tr.locked,
                                       "push_from": push_from, "pose_id": pid, "entry": t, "samples": tr.samples})
    for mp in cfg.maps:
        for y in (mp.heights or cfg.heights):
            pid = pose_spec(mp.pose, y)
            for s in mp.strategies:
                for v in mp.values:
                    sid = f"{prefix}map:{mp.name}:{mp.pose}@{_hkey(y)}:{s}:{mp.axis}={v!r}"

                    def build(deps, pid=pid, s=s, v=v, mp=mp):
                        return {"robot": robot, "q": deps[pid]["q"], **strategy_inputs(s), "settings": settings,
                                "criteria": criteria, "axis": mp.axis, "value": float(v),
                                "pushes": [float(p) for p in mp.pushes]}

                    specs[sid] = Spec(sid, "map_row", build, (pid,), "map_row",
                                      {"map": mp.name, "pose": mp.pose, "y_target": y, "strategy": s, "axis": mp.axis,
                                       "value": float(v), "pose_id": pid})
    return list(specs.values())


# ==================================================================== tables
def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def _write_csv(path: Path, rows: list[dict], columns: list[str]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(columns)
            for row in rows:
                w.writerow([_fmt(row.get(c)) for c in columns])
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _parse(v: str) -> Any:
    if v == "":
        return None
    if v in ("true", "false"):
        return v == "true"
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v


def read_csv(path: Path) -> list[dict]:
    """Rows of a table written by this module, with numbers, booleans and empty cells (None) parsed."""
    with open(path, newline="") as fh:
        return [{k: _parse(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def _pose_rows(records, n: int) -> list[dict]:
    rows = []
    for rec in records:
        m = rec.spec.meta
        row = {"pose": m["pose"], "criterion": m["criterion"], "strategy": m["pose_strategy"], "y_target": m["y_target"],
               "task_status": rec.status, "task_reason": rec.reason}
        r = rec.result
        if rec.status == "ok" and r:
            row |= {f"q{i + 1}": v for i, v in enumerate(r["q"])}
            row |= {"x_com": r["com"][0], "y_com": r["com"][1], "effort": r["effort"]}
            row |= {f"tau_ss{i + 1}": v for i, v in enumerate(r["tau_ss"])}
            row |= {"solver_status": r["status"], "iterations": r["iterations"], "local_optima": len(r["optima"]),
                    "failed_starts": len(r["failed_starts"]), "evaluations": r["evaluations"]}
            if r.get("bounds"):
                row |= {"opt_p_plus": r["bounds"]["p_plus"], "opt_p_minus": r["bounds"]["p_minus"]}
            cert = r.get("certificate")
            if cert:
                row |= {"scan_poses": cert["scan_poses"], "scan_p_plus": cert["scan_bounds"][0],
                        "scan_p_minus": cert["scan_bounds"][1], "search_beats_scan": cert["search_beats_scan"]}
            for j, (x, y) in enumerate(r["joints"]):
                row |= {f"joint{j}_x": x, f"joint{j}_y": y}
        rows.append(row)
    cols = (["pose", "criterion", "strategy", "y_target"] + [f"q{i + 1}" for i in range(n)]
            + ["x_com", "y_com", "effort"] + [f"tau_ss{i + 1}" for i in range(n)]
            + ["solver_status", "iterations", "local_optima", "failed_starts", "evaluations", "opt_p_plus",
               "opt_p_minus", "scan_poses", "scan_p_plus", "scan_p_minus", "search_beats_scan"] + [f"joint{j}_{c}" for j in range(n + 1) for c in "xy"] + ["task_status", "task_reason"])
    return rows, cols


LIMIT_COLUMNS = ("reason", "t", "push", "residual_q", "residual_dq")


def _limit_columns(side: str, limit: dict | None) -> dict:
    """bounds.csv's columns of what limits one side (:class:`balance_opt.bounds.Limit`): reason, time
    of the failure [s], the failing push [kg m/s] and, for not_recovered, the residual at the horizon."""
    if not limit:
        return {}
    res = limit.get("residual") or (None, None)
    values = (limit["reason"], limit.get("t_fail"), limit.get("push"), res[0], res[1])
    return {f"limit_{side}_{k}": v for k, v in zip(LIMIT_COLUMNS, values)}


def _bound_rows(records, pose_of) -> list[dict]:
    rows = []
    for rec in records:
        m = rec.spec.meta
        p = pose_of(m["pose_id"])
        row = {"pose": m["pose"], "y_target": m["y_target"], "strategy": m["strategy"], "locked": m["locked"],
               "task_status": rec.status, "task_reason": rec.reason}
        if p is not None:
            row |= {"x_com": p["com"][0], "y_com": p["com"][1], "effort": p["effort"]}
        r = rec.result
        if rec.status == "ok" and r:
            row |= {k: r[k] for k in ("p_plus", "p_minus", "smaller", "J", "tol", "simulations", "monotone")}
            row["notes"] = "; ".join(r.get("notes") or [])
            for side in ("plus", "minus"):
                row |= _limit_columns(side, r.get(f"limit_{side}"))
        rows.append(row)
    cols = (["pose", "y_target", "x_com", "y_com", "effort", "strategy", "locked", "p_plus", "p_minus", "smaller", "J",
             "tol", "simulations", "monotone"]
            + [f"limit_{side}_{k}" for side in ("plus", "minus") for k in LIMIT_COLUMNS]
            + ["notes", "task_status", "task_reason"])
    return rows, cols


def _outcome_rows(records, pose_of, n: int) -> list[dict]:
    rows = []
    for rec in records:
        m = rec.spec.meta
        p = pose_of(m["pose_id"])
        row = {"pose": m["pose"], "y_target": m["y_target"], "strategy": m["strategy"], "locked": m["locked"],
               "push_from": m["push_from"], "task_status": rec.status, "task_reason": rec.reason}
        if p is not None:
            row |= {"x_com": p["com"][0], "y_com": p["com"][1]}
        r = rec.result
        if rec.status == "ok" and r:
            o = r["outcome"]
            row |= {k: o[k] for k in ("push", "survived", "reason", "t_fail", "peak_cop", "last_switch_s", "effort",
                                      "effort_rel", "min_fy")}
            row |= {"cop_min": o["cop_range"][0], "cop_max": o["cop_range"][1], "alpha_min": o["alpha_range"][0],
                    "alpha_max": o["alpha_range"][1]}
            row |= {f"peak_tau{i + 1}": v for i, v in enumerate(o["peak_tau"])}
        rows.append(row)
    cols = (["pose", "y_target", "x_com", "y_com", "strategy", "locked", "push_from", "push", "survived", "reason",
             "t_fail", "peak_cop", "cop_min", "cop_max", "last_switch_s", "effort", "effort_rel", "min_fy", "alpha_min",
             "alpha_max"] + [f"peak_tau{i + 1}" for i in range(n)] + ["task_status", "task_reason"])
    return rows, cols


def _sample_rows(records, n: int) -> list[dict]:
    rows = []
    for rec in records:
        r = rec.result
        if rec.status != "ok" or not r or "samples" not in r:
            continue
        m, s = rec.spec.meta, r["samples"]
        base = {"pose": m["pose"], "y_target": m["y_target"], "strategy": m["strategy"], "locked": m["locked"],
                "push": r["outcome"]["push"]}
        for k in range(len(s["t"])):
            row = dict(base)
            row["t"] = s["t"][k]
            row |= {f"q{i + 1}": v for i, v in enumerate(s["q"][k])}
            row |= {f"dq{i + 1}": v for i, v in enumerate(s["dq"][k])}
            row |= {f"tau{i + 1}": v for i, v in enumerate(s["tau"][k])}
            row |= {f"tau_default{i + 1}": v for i, v in enumerate(s["tau_default"][k])}
            row |= {"cop": s["cop"][k], "cop_default": s["cop_default"][k], "fx": s["grf"][k][0],
                    "fy": s["grf"][k][1], "x_com": s["com"][k][0], "y_com": s["com"][k][1], "mode": s["mode"][k],
                    "alpha": s["alpha"][k]}
            rows.append(row)
    cols = (["pose", "y_target", "strategy", "locked", "push", "t"] + [f"q{i + 1}" for i in range(n)]
            + [f"dq{i + 1}" for i in range(n)] + [f"tau{i + 1}" for i in range(n)]
            + [f"tau_default{i + 1}" for i in range(n)]
            + ["cop", "cop_default", "fx", "fy", "x_com", "y_com", "mode", "alpha"])
    return rows, cols


def _map_rows(records) -> tuple[list[dict], list[str]]:
    """One row per map cell: the outcome reason of the push at the row's axis value."""
    rows = []
    for rec in records:
        m, r = rec.spec.meta, rec.result
        if rec.status != "ok" or not r:
            continue
        base = {"map": m["map"], "pose": m["pose"], "y_target": m["y_target"], "strategy": m["strategy"],
                "axis": m["axis"], "value": m["value"], "p_plus": r["p_plus"], "p_minus": r["p_minus"]}
        rows += [base | {"push": p, "reason": reason} for p, reason in zip(r["pushes"], r["reasons"])]
    return rows, ["map", "pose", "y_target", "strategy", "axis", "value", "push", "reason", "p_plus", "p_minus"]


TABLES = ("poses", "bounds", "outcomes", "trajectories", "maps", "tasks")


def write_tables(folder: Path, study: LoadedStudy, records: list) -> dict[str, list[dict]]:
    """Write the study's tidy tables (CSV) to ``folder/tables``; returns them as lists of rows."""
    n = study.robot.n
    tables_dir = folder / "tables"
    tables_dir.mkdir(parents=True, exist_ok=True)
    by_id = {r.spec.id: r for r in records}

    def pose_of(pid: str):
        r = by_id.get(pid)
        return r.result if r is not None and r.status == "ok" else None

    kinds = {k: [r for r in records if r.spec.kind == k] for k in ("pose", "bound", "trajectory", "map_row")}
    built = {
        "poses": _pose_rows(kinds["pose"], n),
        "bounds": _bound_rows(kinds["bound"], pose_of),
        "outcomes": _outcome_rows(kinds["trajectory"], pose_of, n),
        "trajectories": _sample_rows(kinds["trajectory"], n),
        "maps": _map_rows(kinds["map_row"]),
        "tasks": ([{"id": r.spec.id, "kind": r.spec.kind, "class": r.spec.cost, "key": r.key, "status": r.status,
                    "cached": r.cached, "seconds": r.seconds, "reason": r.reason} for r in records],
                  ["id", "kind", "class", "key", "status", "cached", "seconds", "reason"]),
    }
    out = {}
    for name, (rows, cols) in built.items():
        _write_csv(tables_dir / f"{name}.csv", rows, cols)
        out[name] = rows
    return out


def read_study(folder: str | Path) -> tuple[dict, dict[str, list[dict]]]:
    """The manifest and tables of a study folder."""
    folder = Path(folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    tables = {}
    for name in TABLES:
        path = folder / "tables" / f"{name}.csv"
        tables[name] = read_csv(path) if path.exists() else []
    return manifest, tables


# ================================================================== manifest
def _versions() -> dict:
    import importlib.metadata as md

    out = {"python": platform.python_version(), "balance_opt": __version__}
    for pkg in ("casadi", "numpy", "scipy", "control", "matplotlib", "pydantic", "pyyaml", "tqdm", "dask",
                "distributed"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out


def _git(folder: Path) -> dict:
    def git(*args):
        return subprocess.run(["git", "-C", str(folder), *args], capture_output=True, text=True, timeout=10)

    try:
        rev = git("rev-parse", "HEAD")
        if rev.returncode != 0:
            return {"revision": None}
        dirty = git("status", "--porcelain", "--untracked-files=no")
        return {"revision": rev.stdout.strip(), "dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"revision": None}


def _machine() -> dict:
    from .runner import default_workers

    out = {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
           "cpus": os.cpu_count(), "usable_cpus": default_workers()}
    try:
        out["load_average_1_5_15min"] = [round(v, 2) for v in os.getloadavg()]
    except OSError:  # pragma: no cover - not available
        pass
    return out


def _timings(summary, records) -> dict:
    from .runner import RunSummary

    part = RunSummary({r.spec.id: r for r in records}, summary.wall_s, summary.workers, summary.scheduler)
    by_kind = part.by_kind()
    by_class: dict[str, dict] = {}
    seen = set()
    for r in records:
        d = by_class.setdefault(r.spec.cost, {"tasks": 0, "task_seconds": 0.0})
        d["tasks"] += 1
        if r.key and r.key not in seen:
            seen.add(r.key)
            d["task_seconds"] += r.seconds
    return {"wall_s": summary.wall_s, "workers": summary.workers, "scheduler": summary.scheduler,
            "by_kind": by_kind, "by_class": by_class}


# ====================================================================== run
def run_config(config: LoadedConfig, out: str | Path | None = None, workers: int | None = None,
               scheduler: str | None = None, progress: bool | None = None, figures: bool = True,
               log=None) -> dict:
    """Run a validated study or suite; write tables, manifests and figures. Returns the top manifest."""
    from . import runner

    log = log or (lambda msg: print(msg, file=sys.stderr))
    out = Path(out or config.out or Path("out") / config.name)
    store = runner.TaskStore(out / "tasks")
    specs, per_study = [], {}
    for st in config.studies:
        prefix = f"{st.name}/" if config.kind == "suite" else ""
        ps = plan(st, prefix)
        per_study[st.name] = ps
        specs += ps
    check_plan(config, specs)
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    t0 = time.perf_counter()
    machine_before = _machine()
    count = {k: sum(s.kind == k for s in specs) for k in ("pose", "bound", "trajectory", "map_row")}
    log(f"{config.kind} {config.name}: {len(specs)} tasks ({count['pose']} poses, {count['bound']} bounds, "
        f"{count['trajectory']} trajectories" + (f", {count['map_row']} map rows" if count["map_row"] else "")
        + f") -> {out}")
    cmd = f"balance-opt study {config.path} --out {out}"

    def stored() -> int:
        return sum(1 for _ in store.root.glob("*/*.json")) if store.root.exists() else 0

    try:
        with store.lock():
            summary = runner.run(specs, store, workers=workers, scheduler=scheduler, progress=progress, log=log)
            return _write_results(config, out, store, specs, per_study, summary, started, machine_before, figures,
                                  log, t0)
    except KeyboardInterrupt:
        log(f"interrupted; {stored()} finished task(s) are stored in {store.root}. Run the same command again to "
            f"resume:\n  {cmd}")
        raise
    except runner.StoreBusy:
        raise
    except runner.SchedulerLost as exc:
        log(f"{exc}; {stored()} finished task(s) are stored in {store.root}. Start the scheduler (and its workers) "
            f"again and run the same command to resume:\n  {cmd}")
        raise
    except OSError as exc:  # a full disk, no permission: what is stored stays, nothing half-written
        why = exc.strerror if isinstance(exc, runner.StoreError) else f"{exc.strerror or exc} ({exc.filename})"
        log(f"cannot write the results: {why}; {stored()} finished task(s) are kept in {store.root}. Free space "
            f"(or fix the permissions) and run the same command again to resume:\n  {cmd}")
        raise runner.StoreError(exc.errno, why) from None


def _write_results(config, out, store, specs, per_study, summary, started, machine_before, figures, log,
                   t0: float | None = None) -> dict:
    from . import runner
    finished = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    log(f"writing tables{' and drawing figures' if figures else ''} of {len(config.studies)} stud"
        f"{'y' if len(config.studies) == 1 else 'ies'} ...")
    common = {"versions": _versions(), "git": _git(config.path.resolve().parent),
              "machine": machine_before | {"load_average_at_end": _machine().get("load_average_1_5_15min")},
              "code_fingerprint": runner.code_fingerprint(), "started": started, "finished": finished}
    study_manifests = {}
    for st in config.studies:
        folder = out / st.name if config.kind == "suite" else out
        records = [summary.records[s.id] for s in per_study[st.name]]
        tables = write_tables(folder, st, records)
        manifest = {
            "format": 1, "kind": "study", "name": st.name, "config_file": str(st.path),
            "config": st.config.model_dump(mode="json"), "robot": st.robot.to_dict(),
            "reachable_heights": list(st.reach), "tasks_folder": os.path.relpath(store.root, folder),
            "tables": [f"tables/{n}.csv" for n in TABLES], **common, "timings": _timings(summary, records),
            "failures": [{"id": r.spec.id, "status": r.status, "reason": r.reason} for r in records
                         if r.status != "ok"],
        }
        from .comparison import headline_numbers

        numbers = headline_numbers(tables, manifest)
        _write_json(folder / "numbers.json", numbers)
        manifest["figures"] = _figures_of(folder, manifest, tables, log) if figures else []
        _write_json(folder / "manifest.json", manifest)
        study_manifests[st.name] = manifest
    if config.kind == "suite":
        top = {"format": 1, "kind": "suite", "name": config.name, "config_file": str(config.path),
               "config": config.raw, "studies": [st.name for st in config.studies], **common,
               "timings": _timings(summary, list(summary.records.values())),
               "failures": [{"id": r.spec.id, "status": r.status, "reason": r.reason}
                            for r in summary.failures()]}
        from .comparison import write_comparison

        write_comparison(out, {n: json.loads((out / n / "numbers.json").read_text()) for n in top["studies"]})
        _write_json(out / "manifest.json", top)
    else:
        top = study_manifests[config.name]
        from .comparison import write_comparison

        write_comparison(out, {config.name: json.loads((out / "numbers.json").read_text())})
    _print_summary(config, summary, out, log, None if t0 is None else time.perf_counter() - t0)
    return top


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(data, indent=2, default=str))
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _figures_digest(manifest: dict, tables: dict) -> str:
    """What the figures of a study are drawn from: its tables, config and robot, and the drawing code."""
    import hashlib

    h = hashlib.sha256()
    drawn_from = {k: v for k, v in tables.items() if k != "tasks"}  # task timings change on every run
    h.update(json.dumps({"tables": drawn_from, "config": manifest["config"], "robot": manifest["robot"],
                         "name": manifest["name"]}, sort_keys=True, default=str).encode())
    for module in ("figures", "plots", "mapplots", "animate", "rows"):
        h.update((Path(__file__).parent / f"{module}.py").read_bytes())
    return h.hexdigest()[:20]


def _figures_of(folder: Path, manifest: dict, tables: dict, log) -> list[str]:
    """The study's figures: those of the previous run when nothing they are drawn from changed and
    every file is still there (a rerun with every task reused draws nothing), else drawn anew."""
    digest = _figures_digest(manifest, tables)
    manifest["figures_digest"] = digest
    try:
        old = json.loads((folder / "manifest.json").read_text())
    except (OSError, ValueError):
        old = {}
    kept = old.get("figures") if isinstance(old, dict) and old.get("figures_digest") == digest else None
    if isinstance(kept, list) and kept and all(isinstance(f, str) and (folder / f).is_file() for f in kept):
        log(f"figures of {manifest['name']} unchanged ({len(kept)} files kept)")
        return kept
    return draw_figures(folder, manifest, tables, log)


def draw_figures(folder: Path, manifest: dict, tables: dict, log) -> list[str]:
    from .figures import draw

    written = []
    for name in manifest["config"].get("figures", []):
        try:
            paths = draw(name, tables, manifest, folder / "figures")
        except Exception as exc:  # noqa: BLE001 - one bad figure must not hide the others
            log(f"figure {name} of {manifest['name']} could not be drawn: {type(exc).__name__}: {exc}")
            continue
        written += [os.path.relpath(p, folder) for p in paths]
    from .animate import draw_animations
    from .mapplots import draw_maps

    for drawer in (draw_maps, draw_animations):
        try:
            written += [os.path.relpath(p, folder) for p in drawer(tables, manifest, folder / "figures")]
        except Exception as exc:  # noqa: BLE001
            log(f"{drawer.__name__.replace('draw_', '')} of {manifest['name']} could not be drawn: "
                f"{type(exc).__name__}: {exc}")
    return written


def _print_summary(config: LoadedConfig, summary, out: Path, log, wall: float | None = None) -> None:
    """The run's summary; ``wall`` [s] is the whole command's time (tasks, tables, figures)."""
    took = (f"done in {wall:.1f} s (tasks {summary.wall_s:.1f} s, tables and figures the rest)" if wall is not None
            else f"done in {summary.wall_s:.1f} s")
    lines = [f"{config.kind} {config.name} {took} on {summary.scheduler}; results in {out}"]
    for kind, d in summary.by_kind().items():
        shared = f" ({d['distinct']} distinct)" if d["distinct"] != d["tasks"] else ""
        lines.append(f"  {kind:10s} {d['tasks']:4d} tasks{shared}: {d['computed']} computed, {d['cached']} reused, "
                     f"{d['failed']} failed, {d['blocked']} blocked; {d['task_seconds']:.1f} s of task time")
    fails = summary.failures()
    if fails:
        lines.append(f"  {len(fails)} task(s) did not finish (they are retried on the next run):")
        for r in fails[:20]:
            lines.append(f"    {r.spec.id}: {r.status}: {r.reason}")
        if len(fails) > 20:
            lines.append(f"    ... and {len(fails) - 20} more (see tables/tasks.csv)")
    log("\n".join(lines))


# ======================================================================= CLI
def add_study_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="study or suite YAML file (see README.md, 'Studies')")
    p.add_argument("--out", help="output folder [default: the file's 'out' key, else out/<name>]")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None,
                   help="local worker processes [default: all cores]; 0 runs the tasks in this process")
    g.add_argument("--scheduler", help="run the tasks on a Dask distributed cluster, e.g. tcp://HOST:8786 "
                                       "(pip install 'balance-opt[dask]'; workers must have balance_opt installed)")
    p.add_argument("--no-figures", action="store_true", help="write the tables but draw no figures")
    p.add_argument("--check", action="store_true", help="only validate the file and print the task counts")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument("--progress", dest="progress", action="store_true", default=None,
                     help="always show the progress bar [default: only on a terminal]")
    bar.add_argument("--no-progress", dest="progress", action="store_false", help="never show the progress bar")
    p.set_defaults(func=cmd_study)


def add_plot_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("results", help="output folder of a study or suite (holding manifest.json)")
    p.set_defaults(func=cmd_plot)


EXIT_INCOMPLETE = 3  # a study that finished with failed or blocked tasks (everything else written)


def cmd_study(args) -> int:
    config = load_config(args.config)
    if args.check:
        specs = [s for st in config.studies for s in plan(st, f"{st.name}/")]
        check_plan(config, specs)
        count = {k: sum(s.kind == k for s in specs) for k in ("pose", "bound", "trajectory", "map_row")}
        print(f"{args.config}: valid {config.kind} {config.name!r}; {len(specs)} tasks ({count['pose']} poses, "
              f"{count['bound']} bounds, {count['trajectory']} trajectories, {count['map_row']} map rows)")
        return
    top = run_config(config, out=args.out, workers=args.workers, scheduler=args.scheduler, progress=args.progress,
                     figures=not args.no_figures)
    if top.get("failures"):
        print(f"balance-opt study: {len(top['failures'])} task(s) failed or were blocked; everything else is "
              f"written. Run the same command again to retry them (exit code {EXIT_INCOMPLETE})", file=sys.stderr)
        return EXIT_INCOMPLETE
    return 0


def cmd_plot(args) -> None:
    folder = Path(args.results)
    path = folder / "manifest.json"
    if not path.exists():
        raise ConfigError(f"{folder}: no manifest.json here; give the output folder of a finished study "
                         f"(balance-opt study FILE --out {folder})")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: not a readable manifest ({type(exc).__name__}); run the study again "
                         f"(balance-opt study FILE --out {folder})") from None
    folders = [folder]
    if isinstance(manifest, dict) and manifest.get("kind") == "suite":
        names = manifest.get("studies")
        if not isinstance(names, list) or not all(isinstance(n, str) and _NAME.match(n) for n in names):
            raise ConfigError(f"{path}: 'studies' must list the suite's study folders by name (letters, digits, "
                             f"'_', '-', '.'; no paths): the manifest is damaged")
        folders = [folder / n for n in names]
    root = folder.resolve()
    for f in folders:
        if f.resolve() != root and root not in f.resolve().parents:
            raise ConfigError(f"{path}: study folder {f.name!r} lies outside {folder}; the manifest is damaged")
    missing = [f / "manifest.json" for f in folders if not (f / "manifest.json").is_file()]
    missing += [f / "tables" / f"{n}.csv" for f in folders for n in TABLES if not (f / "tables" / f"{n}.csv").is_file()]
    if missing:
        config = manifest.get("config_file") if isinstance(manifest, dict) else None
        raise ConfigError(f"{folder}: missing {', '.join(str(m) for m in missing)}; run the study again to write "
                         f"them (balance-opt study {config or 'FILE'} --out {folder}: finished tasks are reused)")
    log = lambda msg: print(msg, file=sys.stderr)  # noqa: E731
    from .comparison import headline_numbers, write_comparison

    numbers = {}
    for f in folders:
        m, tables = read_study(f)
        written = draw_figures(f, m, tables, log)
        numbers[m["name"]] = headline_numbers(tables, m)
        (f / "numbers.json").write_text(json.dumps(numbers[m["name"]], indent=2))
        print(f"{m['name']}: {len(written)} figure files in {f / 'figures'}")
    write_comparison(folder, numbers)
