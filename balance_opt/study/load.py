"""Loading a study or suite file: safe YAML, the schema, user strategies, the robot and its reach,
and the checks across keys (:mod:`balance_opt.study.checks`), all before any work starts.

A study's ``user_strategies`` and ``user_controllers`` run Python code. Their files must lie inside the
study file's folder (a relative path that does not leave it, links resolved) unless the caller allows code
from elsewhere (``balance-opt study --allow-outside-code``); :func:`load_config` says on one line which
files it loads before it loads them, and with ``run_code=False`` (``balance-opt study --check``) it loads
none: it checks that each file exists, and accepts the strategy and controller names the study uses without
checking them.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from pydantic import ValidationError

from balance_opt._util.textfiles import MAX_YAML_BYTES, read_text, regular_file_problem
from balance_opt._util.yamlfile import MAX_NODES, parse_yaml
from balance_opt.errors import ConfigError, ControllerError, RobotError, StrategyError
from balance_opt.study.base import UNCHECKED, UNCHECKED_CONTROLLERS
from balance_opt.study.checks import semantic
from balance_opt.study.entries import AnimationSpec, MapSpec, TrajectorySpec, ViabilitySpec
from balance_opt.study.errors import messages, raise_problems
from balance_opt.study.schema import StudyConfig, SuiteConfig

logger = logging.getLogger(__name__)

MAX_YAML_NODES = MAX_NODES  # values in a study file once its aliases are expanded
MAX_CODE_BYTES = 10_000_000  # [bytes] a user strategy or controller file

# The keys that load user code: key -> (what one names, the base class its Name must be).
USER_CODE = {"user_strategies": ("strategy", "Strategy"), "user_controllers": ("controller", "Controller")}


@dataclass
class _Loading:
    """How one :func:`load_config` treats the user code its studies name, and what it did with it."""

    run_code: bool
    allow_outside_code: bool
    log: Callable[[str], None]
    announced: set[Path] = field(default_factory=set)  # files named in a notice (and loaded)
    unloaded: list[Path] = field(default_factory=list)  # files checked but not loaded (run_code=False)
    unchecked: set[str] = field(default_factory=set)  # strategy names accepted without their code
    unchecked_controllers: set[str] = field(default_factory=set)  # controller names accepted without their code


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
    """A study or suite file's data: at most 10 MB of a regular file, read by the toolkit's YAML loader
    (:func:`balance_opt._util.yamlfile.parse_yaml`: no duplicate key, YAML 1.2 floats, limited nesting
    and aliases), without NaN or infinities."""
    if not path.exists():
        raise ConfigError(f"{path}: no such study file")
    text = read_text(path, "is a folder, not a study file", "cannot read this study file", ConfigError,
                     MAX_YAML_BYTES, "study file")
    data = parse_yaml(text, str(path), ConfigError)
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
    plant: Any = None  # the Robot the laws act on (plant:), None: the study's robot

    @property
    def name(self) -> str:
        return self.config.study


@dataclass
class LoadedConfig:
    """A validated study or suite: its file, kind, name, studies, ``out`` key and raw data; the user
    strategy and controller files it did not load (``run_code=False``) and the strategy and controller names
    it left unchecked."""

    path: Path
    kind: str  # "study" | "suite"
    name: str
    studies: list[LoadedStudy]
    out: str | None
    raw: dict
    unloaded: list[Path] = field(default_factory=list)
    unchecked: set[str] = field(default_factory=set)
    unchecked_controllers: set[str] = field(default_factory=set)


def load_config(path: str | Path, run_code: bool = True, allow_outside_code: bool = False,
                log: Callable[[str], None] | None = None) -> LoadedConfig:
    """Read and validate a study or suite file (every member of a suite) before any work starts.

    Parameters
    ----------
    path : str or Path
        The study or suite file.
    run_code : bool
        Load the files of ``user_strategies`` and ``user_controllers`` (their code runs in this process),
        after a notice naming them; False (``balance-opt study --check``): load none, check only that each
        exists, and accept the strategy names of a study with user strategies unchecked
        (``LoadedConfig.unchecked``), and its controller name where it has user controllers
        (``LoadedConfig.unchecked_controllers``).
    allow_outside_code : bool
        Allow ``user_strategies`` and ``user_controllers`` files outside the study file's folder (absolute
        paths, ``..``).
    log : callable, optional
        Where the notice goes [default: one line on stderr].

    Returns
    -------
    LoadedConfig
        The validated study or suite.

    Raises
    ------
    ConfigError
        Naming the file and every problem found.
    """
    path = Path(path)
    loading = _Loading(run_code, allow_outside_code, log or logger.info)
    config = _load_config(path, loading)
    config.unloaded, config.unchecked = loading.unloaded, loading.unchecked
    config.unchecked_controllers = loading.unchecked_controllers
    return config


def _load_config(path: Path, loading: _Loading) -> LoadedConfig:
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
                st = _load_study(member, _read_yaml(member), loading)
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
    st = _load_study(path, data, loading)
    return LoadedConfig(path, "study", st.name, [st], st.config.out, data)


def _inside(file: Path, folder: Path) -> bool:
    """Whether ``file`` (links resolved) lies inside ``folder`` (links resolved)."""
    try:
        file.resolve().relative_to(folder.resolve())
    except (ValueError, OSError, RuntimeError):
        return False
    return True


def _user_files(path: Path, specs: list, loading: _Loading,
                key: str = "user_strategies") -> tuple[list[tuple[int, Path, str]], list[str]]:
    """The ``(index, file, name)`` of each entry of ``key`` (``user_strategies`` or ``user_controllers``),
    checked without reading the file, and the problems found."""
    kind, base = USER_CODE[key]
    found, problems = [], []
    for i, spec in enumerate(specs):
        where = f"{key}[{i}]"
        if not isinstance(spec, str) or ":" not in spec or "\0" in spec:
            problems.append(f"{where}: {spec!r:.80} must be 'path/to/file.py:Name' (a path relative to the study "
                            "file's folder)")
            continue
        file, _, attr = spec.rpartition(":")
        if not file.endswith(".py") or not attr.isidentifier():
            problems.append(f"{where}: {spec!r:.80} must be 'path/to/file.py:Name' (a .py file, then the Python "
                            f"name of a {base} in it)")
            continue
        rel = Path(file).expanduser()
        full = rel if rel.is_absolute() else path.parent / rel
        if not loading.allow_outside_code and (rel.is_absolute() or not _inside(full, path.parent)):
            problems.append(f"{where}: {file} lies outside the study file's folder {path.parent.resolve()}; a "
                            f"study runs code only from its own folder (a relative path that stays inside it) "
                            f"unless told otherwise (balance-opt study --allow-outside-code)")
            continue
        why = regular_file_problem(full, MAX_CODE_BYTES, "Python file")
        if why == "no such file":
            problems.append(f"{where}: {kind} file {full} does not exist")
        elif why is not None:
            problems.append(f"{where}: {kind} file {full}: {why}")
        else:
            found.append((i, full, attr))
    return found, problems


def _load_user_code(path: Path, data: dict, loading: _Loading, key: str = "user_strategies") -> list[str]:
    """Check the files named by ``key`` (``user_strategies`` or ``user_controllers``, relative to the study
    file) and, when ``loading`` runs code, load them after a notice naming them, so that their strategies'
    or controllers' names validate; returns the problems found."""
    from balance_opt.sim import controllers, strategies

    specs = data.get(key) if isinstance(data, dict) else None
    if not isinstance(specs, list) or not specs:
        return []
    found, problems = _user_files(path, specs, loading, key)
    if problems:
        return problems
    if not loading.run_code:
        loading.unloaded += [f for _, f, _ in found if f not in loading.unloaded]
        return []
    new = list(dict.fromkeys(f.resolve() for _, f, _ in found if f.resolve() not in loading.announced))
    if new:
        loading.log(f"{path}: {key} runs the Python code of {', '.join(map(str, new))} in this process "
                    f"(and in every worker)")
        loading.announced.update(new)
    registry, error = (strategies, StrategyError) if key == "user_strategies" else (controllers, ControllerError)
    for i, full, attr in found:
        try:
            registry.get(f"{full}:{attr}")
        except error as exc:
            problems.append(f"{key}[{i}]: {exc}")
    return problems


def _unloaded(data: dict, loading: _Loading, key: str) -> bool:
    """Whether the study names files under ``key`` whose code this loading does not run."""
    return not loading.run_code and bool(isinstance(data, dict) and data.get(key))


def _load_study(path: Path, data: dict, loading: _Loading) -> LoadedStudy:
    code_problems = [p for key in USER_CODE for p in _load_user_code(path, data, loading, key)]
    if code_problems:
        raise_problems(path, code_problems)
    context: dict[str, set[str]] = {}  # names of strategies and controllers whose code was not loaded
    if _unloaded(data, loading, "user_strategies"):
        context[UNCHECKED] = loading.unchecked
    if _unloaded(data, loading, "user_controllers"):
        context[UNCHECKED_CONTROLLERS] = loading.unchecked_controllers
    try:  # those names are accepted (and collected) unchecked
        cfg = StudyConfig.model_validate(data, context=context or None)
    except ValidationError as exc:
        raise_problems(path, messages(exc, StudyConfig))
    problems: list[str] = []
    robot = _robot(path, cfg, problems)
    reach = (0.0, math.inf)
    if robot is not None:
        reach = _reach(robot)
        problems += _unreachable(cfg, robot, reach) + _pose_points(cfg, robot)
    plant = _plant(path, cfg, robot, problems)
    problems += semantic(cfg, robot.n if robot is not None else 3)
    if problems:
        raise_problems(path, problems)
    study = LoadedStudy(path, cfg, robot, reach, plant=plant)
    if cfg.sweep:
        _sweep(study, loading)
    return study


def _unreachable(cfg: StudyConfig, robot, reach: tuple[float, float]) -> list[str]:
    """The CoM heights of the study that no pose of the robot reaches within its joint limits."""
    heights = {("heights", i): h for i, h in enumerate(cfg.heights)}
    named: tuple[tuple[str, Sequence[TrajectorySpec | MapSpec | AnimationSpec | ViabilitySpec]], ...] = (
        ("trajectories", cfg.trajectories), ("maps", cfg.maps), ("animations", cfg.animations),
        ("viability", cfg.viability))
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


def _sweep(study: LoadedStudy, loading: _Loading) -> None:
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
            p.study = _load_study(study.path, p.data, loading)
        except ConfigError as exc:
            problems.append(f"sweep at {p.tag}: {str(exc).removeprefix(prefix)}")
    if problems:
        raise_problems(study.path, problems)
    study.sweep = sweep


def _robot(path: Path, cfg: StudyConfig, problems: list[str]):
    from balance_opt.robot.model import Robot

    try:  # a name (atlas, talos, ...: the shipped robots), a file relative to the study's folder, or the mapping
        if isinstance(cfg.robot, dict):
            return Robot.from_dict(cfg.robot, source="robot")
        return Robot.load(cfg.robot, folder=path.parent)
    except RobotError as exc:  # from_dict's messages start with "robot: " already
        problems.append(str(exc) if isinstance(cfg.robot, dict) else f"robot: {exc}")
        return None


def _plant(path: Path, cfg: StudyConfig, robot, problems: list[str]):
    """The robot of ``plant:`` (its own robot, or the study's, scaled), None without one; its problems
    (a robot that does not load, a bad factor, another chain layout) are added to ``problems``."""
    from balance_opt.robot.error import perturbed
    from balance_opt.robot.model import Robot

    spec = cfg.plant
    if spec is None or robot is None:
        return None
    try:
        if spec.robot is None:
            base = robot
        elif isinstance(spec.robot, dict):
            base = Robot.from_dict(spec.robot, source="plant.robot")
        else:
            base = Robot.load(spec.robot, folder=path.parent)
        plant = perturbed(base, **spec.factors)
    except RobotError as exc:
        problems.append(f"plant: {exc}")
        return None
    if plant.n != robot.n or plant.signs != robot.signs:
        problems.append(f"plant: the plant has {plant.n} links with joint signs {list(plant.signs)}, the study's robot "
                        f"{robot.n} with {list(robot.signs)}; a plant must have the same chain layout")
        return None
    return plant


def _reach(robot) -> tuple[float, float]:
    """The robot's reachable CoM heights [m] (cached by :func:`balance_opt.poses.problem.reachable_heights`)."""
    from balance_opt.dynamics.model import Model
    from balance_opt.poses.problem import reachable_heights

    return reachable_heights(Model(robot))
