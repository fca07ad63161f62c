"""Checks across the keys of a validated study: settings against criteria, memory of a trajectory,
trajectories and maps that refer to this study's poses and bounds, figures that have their data,
and the size of the plan."""

from __future__ import annotations

import os
import warnings
from typing import Sequence

from balance_opt.errors import ConfigError
from balance_opt.study.base import MAX_TASKS
from balance_opt.study.entries import AnimationSpec, MapSpec
from balance_opt.study.schema import StudyConfig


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
    """Refuse a plan of more than MAX_TASKS tasks before any work starts."""
    if len(specs) > MAX_TASKS:
        raise ConfigError(f"{config.path}: plans {len(specs):,} tasks; at most {MAX_TASKS:,} are allowed "
                          f"(fewer heights, poses, strategies or pushes)")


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
    problems += _push_and_lqr(cfg) + _lqr_sizes(cfg, n)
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
    for name in cfg.figures:
        missing = _figure_needs(name, cfg, labels, bounds)
        if missing:
            problems.append(f"figures: {name} needs {missing}")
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

