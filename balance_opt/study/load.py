"""Loading a study or suite file: safe YAML, the schema, user strategies, the robot and its reach,
and the checks across keys (:mod:`balance_opt.study.checks`), all before any work starts."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import yaml
from pydantic import ValidationError

from balance_opt._util.textfiles import read_text
from balance_opt.errors import ConfigError, RobotError, StrategyError
from balance_opt.study.checks import semantic
from balance_opt.study.entries import AnimationSpec, MapSpec, TrajectorySpec
from balance_opt.study.errors import messages, raise_problems
from balance_opt.study.schema import StudyConfig, SuiteConfig

MAX_YAML_NODES = 100_000  # values in a study file once its aliases are expanded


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
    text = read_text(path, "is a folder, not a study file", "cannot read this study file", ConfigError)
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
    points: list = field(default_factory=list)  # the swept points of a study with a sweep (sweep.Point)
    sweep: dict = field(default_factory=dict)  # swept key -> its values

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
            raise_problems(path, messages(exc, SuiteConfig))
        members, problems = [], []
        names: dict[str, str] = {}  # study name -> the member file that uses it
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
            raise_problems(path, problems)
        return LoadedConfig(path, "suite", suite.suite, members, suite.out, data)
    st = _load_study(path, data)
    return LoadedConfig(path, "study", st.name, [st], st.config.out, data)


def _load_user_strategies(path: Path, data: dict) -> list[str]:
    """Load the files named by ``user_strategies`` (relative to the study file), so that
    their strategies' names validate; returns the problems found."""
    from balance_opt.sim import strategies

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
        except StrategyError as exc:
            problems.append(f"user_strategies[{i}]: {exc}")
    return problems


def _load_study(path: Path, data: dict) -> LoadedStudy:
    loading = _load_user_strategies(path, data)
    if loading:
        raise_problems(path, loading)
    try:
        cfg = StudyConfig.model_validate(data)
    except ValidationError as exc:
        raise_problems(path, messages(exc, StudyConfig))
    problems: list[str] = []
    robot = _robot(path, cfg, problems)
    reach = (0.0, math.inf)
    if robot is not None:
        reach = _reach(robot)
        problems += _unreachable(cfg, robot, reach) + _pose_points(cfg, robot)
    problems += semantic(cfg, robot.n if robot is not None else 3)
    if problems:
        raise_problems(path, problems)
    study = LoadedStudy(path, cfg, robot, reach)
    if cfg.sweep:
        _sweep(study)
    return study


def _unreachable(cfg: StudyConfig, robot, reach: tuple[float, float]) -> list[str]:
    """The CoM heights of the study that no pose of the robot reaches within its joint limits."""
    heights = {("heights", i): h for i, h in enumerate(cfg.heights)}
    named: tuple[tuple[str, Sequence[TrajectorySpec | MapSpec | AnimationSpec]], ...] = (
        ("trajectories", cfg.trajectories), ("maps", cfg.maps), ("animations", cfg.animations))
    for key, entries in named:
        for t, e in enumerate(entries):
            for i, h in enumerate(e.heights or []):
                heights[(f"{key}[{t}].heights", i)] = h
    return [f"{key}[{i}]: no pose of robot {robot.name!r} has its CoM at {h:g} m within the joint limits; its "
            f"reachable CoM heights are [{reach[0]:.4f}, {reach[1]:.4f}] m"
            for (key, i), h in heights.items() if not reach[0] - 1e-9 <= h <= reach[1] + 1e-9]


def _pose_points(cfg: StudyConfig, robot) -> list[str]:
    """A least-effort pose at a CoM x needs that x in the RoT (at rest the CoP is the CoM's x) and 2+ links."""
    problems = []
    lo, hi = robot.rot
    for i, p in enumerate(cfg.poses):
        if p.x_com is not None and not lo <= p.x_com <= hi:
            problems.append(f"poses[{i}].x_com: {p.x_com:g} m is outside the RoT [{lo:g}, {hi:g}] m of robot "
                            f"{robot.name!r}; at rest the CoP is the CoM's x, so choose it inside")
        if p.x_com is not None and robot.n < 2:
            problems.append(f"poses[{i}].x_com: a CoM point fixes the only pose of a one-link robot; remove x_com")
    return problems


def _sweep(study: LoadedStudy) -> None:
    """The swept values and points of a study with ``sweep`` (each point validated as a study)."""
    from balance_opt.study.sweep import points, sweep_values

    assert study.config.sweep is not None  # called for a study with a sweep only
    base = study.config.model_dump(mode="json", exclude={"sweep"})
    base["robot"] = study.robot.to_dict()
    problems, sweep = [], {}
    for key, values in study.config.sweep.items():
        try:
            sweep[key] = sweep_values(key, values, base)
        except ValueError as exc:
            problems.append(f"sweep.{key}: {exc}")
    if not problems:
        try:
            study.points = points(sweep, base)
        except ValueError as exc:
            problems.append(f"sweep: {exc}")
    prefix = f"{study.path}: "
    for p in study.points:
        try:
            p.study = _load_study(study.path, p.data)
        except ConfigError as exc:
            problems.append(f"sweep at {p.tag}: {str(exc).removeprefix(prefix)}")
    if problems:
        raise_problems(study.path, problems)
    study.sweep = sweep


def _robot(path: Path, cfg: StudyConfig, problems: list[str]):
    from balance_opt.robot.model import Robot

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
    """The robot's reachable CoM heights [m] (cached by :func:`balance_opt.poses.problem.reachable_heights`)."""
    from balance_opt.dynamics.model import Model
    from balance_opt.poses.problem import reachable_heights

    return reachable_heights(Model(robot))
