"""Checks across the keys of a validated study: settings against criteria, memory of a trajectory,
trajectories and maps that refer to this study's poses and bounds, figures that have their data,
plausible pushes, the size of the plan and of its work (map cells, animation frames: the limits of
:mod:`balance_opt._util.limits`, the same as the command line's), and torque limits that every planned
pose can be held within (:func:`check_plan`). ``balance-opt study FILE --check`` applies every one of
them, as a run does before any task starts."""

from __future__ import annotations

import logging
import os
import warnings
from typing import Sequence

import numpy as np

from balance_opt._util.limits import MAX_FRAMES, MAX_MAP_CELLS, MAX_STILLS, animation_frames, count_text, refusal
from balance_opt.errors import BalanceOptError, ConfigError
from balance_opt.options import MAX_PUSH
from balance_opt.study.base import MAX_TASKS
from balance_opt.study.entries import AnimationSpec, MapSpec
from balance_opt.study.errors import raise_problems
from balance_opt.study.schema import StudyConfig

logger = logging.getLogger(__name__)


def _consistency(cfg: StudyConfig) -> tuple[list[str], list[str]]:
    """The checks across settings and criteria that the CLI makes too (simulate.consistency)."""
    from balance_opt.sim.simulator import consistency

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


def check_plan(config, specs: list) -> None:
    """Refuse, before any work starts, a plan of more than MAX_TASKS tasks, a study whose maps hold more
    than MAX_MAP_CELLS cells, and a torque limit below the holding torque of a pose the plan computes; a
    robot of many links gets a notice on stderr (its simulations take minutes to compile the first time).

    Parameters
    ----------
    config : balance_opt.study.load.LoadedConfig
        The validated study or suite.
    specs : list of balance_opt.batch.runner.Spec
        Its plan.

    Raises
    ------
    ConfigError
        One line per problem, naming the key and what to change.
    """
    if len(specs) > MAX_TASKS:
        raise ConfigError(f"{config.path}: plans {len(specs):,} tasks; at most {MAX_TASKS:,} are allowed "
                          f"(fewer heights, poses, strategies or pushes)")
    problems = []
    for st in config.studies:
        where = f"{st.name}: " if config.kind == "suite" else ""
        problems += [where + p for p in _map_work(st)]
    if not problems:  # the poses are computed only for a plan of a size that can run
        for st in config.studies:
            where = f"{st.name}: " if config.kind == "suite" else ""
            problems += [where + p for p in _holding_torques(st)]
    if problems:
        raise_problems(config.path, problems)
    _compile_notices(config)


# ------------------------------------------------------------------ work estimates
def members(study) -> list:
    """The studies a study plans: its swept points' (each a study with its values written in), or itself."""
    return [p.study for p in study.points] or [study]


def map_cells(study) -> dict[str, int]:
    """The simulated cells of each map entry (``"maps[i] (name)"``): heights x strategies x values x pushes,
    summed over the swept points; the work estimate the study checks compare with their limit."""
    cells: dict[str, int] = {}
    for member in members(study):
        cfg = member.config
        for i, m in enumerate(cfg.maps):
            key = f"maps[{i}] ({m.name})"
            cells[key] = cells.get(key, 0) + len(m.heights or cfg.heights) * len(m.strategies) * len(m.values) * len(
                m.pushes)
    return cells


def pose_points(study) -> list[tuple]:
    """Every pose the plan computes, as (study or swept point, pose label, CoM height [m]): the study's
    heights for every pose criterion, and the heights of its trajectories, animations and maps."""
    found: dict[tuple[int, str, float], tuple] = {}
    for k, member in enumerate(members(study)):
        cfg = member.config
        uses = [(label, y) for y in cfg.heights for label in cfg.pose_labels]
        for e in [*cfg.trajectories, *cfg.animations, *cfg.maps]:
            uses += [(e.pose, y) for y in e.heights or cfg.heights]
        for label, y in uses:
            found.setdefault((k, label, float(y)), (member, label, float(y)))
    return list(found.values())


def _map_work(st) -> list[str]:
    """The cells of a study's maps (every height, strategy and swept point) against MAX_MAP_CELLS."""
    cells = map_cells(st)
    if not cells:
        return []
    largest = max(cells, key=lambda k: cells[k])
    points = len(st.points)
    problem = refusal(sum(cells.values()), MAX_MAP_CELLS,
                      "simulated map cells (heights x strategies x values x pushes"
                      + (f", over {points} swept points)" if points else ")"),
                      f"fewer values or pushes, or larger steps: {largest} has {count_text(cells[largest])}")
    return [f"maps: {problem}"] if problem else []


def _holding_torques(st) -> list[str]:
    """``criteria.torque_limit`` against the steady-state torque of every pose the plan computes: the
    least-effort pose at each height (also where a robust search starts), as the run computes it
    (the same starts and seed). A limit below it makes every task at that pose fail on its input."""
    from balance_opt.dynamics.model import Model
    from balance_opt.poses.optimise import optimise_pose

    problems: list[str] = []
    poses: dict[tuple, tuple] = {}
    reported: set[int] = set()
    points = {id(p.study): p.tag for p in st.points}
    for member, label, y in pose_points(st):
        cfg, robot = member.config, member.robot
        limits = cfg.criteria.torque_limit
        spec = next((p for p in cfg.poses if p.label == label), None)
        if limits is None or robot is None or spec is None or len(limits) != robot.n or id(member) in reported:
            continue
        x_com = spec.x_com if spec.criterion == "effort" else None
        search = cfg.optimiser.effort_part
        key = (robot, y, x_com, search)
        if key not in poses:
            model = Model(robot)
            try:
                poses[key] = (model, optimise_pose(model, y, "effort", search=search, x_com=x_com).q)
            except BalanceOptError:  # no pose there: the pose task reports it
                poses[key] = (model, None)
        model, q = poses[key]
        if q is None:
            continue
        tau = np.abs(model.steady_torque(q))
        low = [i for i, v in enumerate(limits) if v is not None and v < tau[i]]
        if low:
            i = low[0]
            reported.add(id(member))
            sweep = f"sweep at {points[id(member)]}: " if id(member) in points else ""
            pose = (f"the least-effort pose at y = {y:g} m" + ("" if x_com is None else f", x = {x_com:g} m")
                    + ("" if spec.criterion == "effort" else f" (where the {label} search starts)"))
            problems.append(f"{sweep}criteria.torque_limit[{i}] (joint {i}, {robot.links[i].name}) is limited to "
                            f"{limits[i]:g} N m, below the {tau[i]:.4g} N m that holds {pose} at rest; every task "
                            f"at that pose would fail; raise it (null: unlimited)")
    return problems


def _compile_notices(config) -> None:
    """A notice on stderr for each robot of many links (:func:`balance_opt.dynamics.model.compile_notice`)."""
    from balance_opt.dynamics.model import compile_notice

    seen = set()
    for st in config.studies:
        for member in members(st):
            robot = member.robot
            if robot is None or (robot.name, robot.n) in seen:
                continue
            seen.add((robot.name, robot.n))
            notice = compile_notice(robot.n)
            if notice:
                logger.info("notice: %s: robot %r has %s", st.name, robot.name, notice)


def _plausible_pushes(cfg: StudyConfig) -> list[str]:
    """Every push the study simulates lies within ``|p| <= MAX_PUSH`` (beyond it the state overflows)."""
    problems = []

    def wild(values) -> list[float]:
        return [float(v) for v in values if not abs(v) <= MAX_PUSH]

    limit = f"each must lie within [-{MAX_PUSH:g}, {MAX_PUSH:g}] kg m/s"
    named: list[tuple[str, list[float]]] = [(f"trajectories[{t}].pushes", list(tr.pushes or []))
                                            for t, tr in enumerate(cfg.trajectories)]
    named += [(f"maps[{i}].pushes", list(m.pushes)) for i, m in enumerate(cfg.maps)]
    named += [(f"animations[{i}].push", [a.push]) for i, a in enumerate(cfg.animations)]
    for key, values in named:
        if wild(values):
            problems.append(f"{key}: {wild(values)[0]:g} kg m/s is beyond any plausible push; {limit}")
    p_max = cfg.bounds.p_max
    for t, tr in enumerate(cfg.trajectories):
        pf = tr.push_from
        if pf is not None and not pf.fraction * p_max <= MAX_PUSH:
            problems.append(f"trajectories[{t}].push_from.fraction: {pf.fraction:g} x a bound (up to bounds.p_max = "
                            f"{p_max:g} kg m/s) can be beyond any plausible push; at most {MAX_PUSH / p_max:g}")
    return problems


def _animation_work(cfg: StudyConfig) -> list[str]:
    """The frames of each animation (fps x animated time) and the stick figures of its filmstrip."""
    problems = []
    horizon = cfg.simulation.horizon
    for i, a in enumerate(cfg.animations):
        end = horizon if a.duration is None else min(a.duration, horizon)
        frames = refusal(animation_frames(a.fps, a.duration, horizon), MAX_FRAMES,
                         f"frames (fps {a.fps:g} x {end:g} s)", f"a smaller animations[{i}].fps or a shorter "
                         f"animations[{i}].duration")
        if frames:
            problems.append(f"animations[{i}].fps: {frames}")
        stills = refusal(len(a.filmstrip or []) * len(a.strategies), MAX_STILLS,
                         "stick figures in the filmstrip (times x strategies)", f"fewer animations[{i}].filmstrip "
                         "times or strategies")
        if stills:
            problems.append(f"animations[{i}].filmstrip: {stills}")
    return problems


def _torque_limit_size(cfg: StudyConfig, n: int) -> list[str]:
    """``criteria.torque_limit`` gives one limit per joint of the n-link robot (the joint-locked lump alone,
    with only locked tasks, may take the ankle's alone)."""
    limits = cfg.criteria.torque_limit
    if limits is None or len(limits) == n:
        return []
    unlocked = bool(cfg.bounds.strategies or cfg.maps or cfg.animations
                    or any(not tr.locked for tr in cfg.trajectories) or any(p.criterion != "effort" for p in cfg.poses))
    if len(limits) == 1 and not unlocked:
        return []
    return [f"criteria.torque_limit: gives {len(limits)} limit{'s' if len(limits) != 1 else ''} but the robot has "
            f"{n} joints; give one per joint, ankle first (null: unlimited)"]


def _push_and_lqr(cfg: StudyConfig) -> list[str]:
    """What a push is (``perturbation``) and the LQR weights (``lqr``) act on every task of the study
    (robust poses, bounds, trajectories, maps). A map over the push height takes its point from its
    axis, so the perturbation may not name one; a pulse must end within the horizon."""
    problems = []
    if not cfg.perturbation.at_com:
        for m in cfg.maps:
            if m.axis == "height":
                problems.append(f"maps.{m.name}: its axis is the push point's height, and perturbation names a "
                                f"point too; remove perturbation.height/link/offset or map another axis")
    duration, horizon = cfg.perturbation.duration, cfg.simulation.horizon
    if duration is not None and duration > horizon:
        problems.append(f"perturbation.duration: the pulse lasts {duration:g} s, longer than the horizon {horizon:g} s "
                        f"(simulation.horizon); shorten it or lengthen the horizon")
    return problems


def _lqr_sizes(cfg: StudyConfig, n: int) -> list[str]:
    """``lqr.Q`` weighs the 2n states and ``lqr.R`` the n torques of the study's n-link robot."""
    problems = []
    Q, R = cfg.lqr.matrices()
    for key, W, size, what in (("Q", Q, 2 * n, "states (q, dq)"), ("R", R, n, "torques")):
        if W is not None and W.shape != (size, size):
            problems.append(f"lqr.{key}: the robot has {n} links, so {key} weighs its {size} {what}: give {size} "
                            f"values (a diagonal) or a {size} x {size} matrix, got {W.shape[0]} x {W.shape[1]}")
    return problems


def semantic(cfg: StudyConfig, n: int = 3) -> list[str]:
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
    problems += (_push_and_lqr(cfg) + _lqr_sizes(cfg, n) + _plausible_pushes(cfg) + _animation_work(cfg)
                 + _torque_limit_size(cfg, n))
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
    named: tuple[tuple[str, Sequence[MapSpec | AnimationSpec]], ...] = (("maps", cfg.maps),
                                                                        ("animations", cfg.animations))
    for key, entries in named:
        for i, e in enumerate(entries):
            if e.pose not in labels:
                problems.append(f"{key}[{i}].pose: {e.pose!r} is not among this study's poses {labels}")
    problems += _viability_entries(cfg, labels, n)
    if cfg.maps and (cfg.plant is not None or not cfg.noise.is_off):
        problems.append("maps: a survival map takes no plant or noise yet (model error acts on bounds, pushes and "
                        "animations); remove plant/noise or the maps")
    for name in cfg.figures:
        missing = _figure_needs(name, cfg, labels, bounds)
        if missing:
            problems.append(f"figures: {name} needs {missing}")
    return problems


def _viability_entries(cfg: StudyConfig, labels: list[str], n: int) -> list[str]:
    """Each viability entry names this study's poses, a unique name, and criteria keys that make valid criteria
    for the study's n-link robot (one torque limit per joint)."""
    from pydantic import ValidationError

    from balance_opt.options import build, describe_error

    problems = []
    names = [v.name for v in cfg.viability]
    if len(set(names)) != len(names):
        problems.append(f"viability: names must differ (each names its rows), got {names}")
    for i, v in enumerate(cfg.viability):
        for label in v.poses or []:
            if label not in labels:
                problems.append(f"viability[{i}].poses: {label!r} is not among this study's poses {labels}")
        try:
            limits = build(type(cfg.criteria), cfg.criteria, **v.criteria).torque_limit
            if limits is not None and len(limits) != n:
                problems.append(f"viability[{i}].criteria.torque_limit: gives {len(limits)} limit"
                                f"{'s' if len(limits) != 1 else ''} but the robot has {n} joints; give one per joint, "
                                f"ankle first (null: unlimited)")
        except ValidationError as exc:
            problems.append(f"viability[{i}].criteria: {describe_error(exc)}")
        except (ConfigError, TypeError, ValueError) as exc:
            problems.append(f"viability[{i}].criteria: {exc}")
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
    if name == "viability_share":
        return None if cfg.viability else "a viability entry (viability: [{name: ...}])"
    if name == "viability_recovery":
        return None if cfg.viability else "a viability entry (viability: [{name: ...}]; trajectories with " \
            "push_from at one of its poses add the strategies' runs)"
    return None

