"""The ``map``, ``basin`` and ``animate`` commands of ``balance-opt`` (the user guide: docs/guide/maps.md)."""

from __future__ import annotations

import argparse
import logging

import numpy as np

from balance_opt._util import progress
from balance_opt.cli.common import (
    STRATEGY_HELP,
    add_common,
    add_controller,
    emit,
    finite,
    load_robot,
    parse_controller,
    parse_strategies,
    push_value,
    setpoint_from_args,
    settings_and_criteria,
)
from balance_opt.cli.flags import add_push_and_lqr, push_and_lqr, push_text
from balance_opt.errors import UsageError
from balance_opt.options import MAP_METHODS

__all__ = ["add_commands", "parse_values"]

logger = logging.getLogger("balance_opt.cli")


def parse_values(text: str, what: str) -> np.ndarray:
    """``a:b:step`` (inclusive of b) or a comma-separated list of numbers."""
    try:
        if ":" in text:
            a, b, step = (float(v) for v in text.split(":"))
            if not (step > 0 and b >= a and np.isfinite([a, b, step]).all()):
                raise ValueError
            count = int(np.floor((b - a) / step + 1e-9)) + 1
            if count > 100_000:
                raise UsageError(f"{what} {text!r} makes {count} values; at most 100000")
            return a + step * np.arange(count)
        values = np.array([float(v) for v in text.split(",") if v.strip()])
    except ValueError:
        raise UsageError(f"{what} must be START:STOP:STEP (STEP > 0, STOP >= START) or a comma-separated list "
                         f"of numbers; got {text!r}") from None
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise UsageError(f"{what} must hold finite numbers; got {text!r}")
    return values


def _setup(args):
    """(model, settings, criteria, strategies, setpoint function, push, LQR design, controller) from the flags."""
    from balance_opt.dynamics.model import Model

    model = Model(load_robot(args.robot))
    settings, criteria = settings_and_criteria(args)
    strategies = parse_strategies(args.strategy)
    return (model, settings, criteria, strategies, setpoint_from_args, *push_and_lqr(args),
            parse_controller(args.controller))


def _law_line(controller) -> list[str]:
    """The line that names the default law where it is not the paper's LQR (none where it is)."""
    return [] if controller.name == "lqr" else [f"  default law: {controller.label} (--controller {controller.name})"]


def cmd_map(args) -> None:
    from balance_opt._util.executors import check_workers
    from balance_opt.analysis.maps import check_map_size, survival_map
    from balance_opt.report.mapplots import plot_maps

    model, settings, criteria, strategies, setpoint, push, lqr, controller = _setup(args)
    if args.values is None:
        raise UsageError("give --values for the map's axis (e.g. --values 0.3:1.2:0.05)")
    values = parse_values(args.values, "--values")
    pushes = parse_values(args.pushes, "--pushes")
    # the work, before the setpoint (a pose optimisation on the y_com axis) or any simulation
    check_map_size(len(values), pushes, "--values", len(strategies), "--pushes")
    check_workers(args.workers)
    q_ref = None if args.axis == "y_com" else setpoint(args, model)
    maps = []
    logger.info("map of %s: %d strateg%s x %d rows of %d pushes (%d simulations, and each row's bounds)",
                model.robot.name, len(strategies), "y" if len(strategies) == 1 else "ies", len(values), len(pushes),
                len(strategies) * len(values) * len(pushes))
    bar = progress.bar(len(strategies) * len(values), "map rows", "row")
    for s in strategies:
        bar.set_postfix_str(s.name)
        maps.append(survival_map(model, q_ref, s, axis=args.axis, values=values, pushes=pushes, settings=settings,
                                 criteria=criteria, workers=args.workers, progress=lambda i, total: bar.update(1),
                                 push=push, lqr=lqr, controller=controller, method=args.method))
    bar.close()
    written = plot_maps(maps, args.out, title=args.title)
    cells = sum(m.reasons.size for m in maps)
    seconds = sum(m.seconds for m in maps)
    payload = {"maps": [m.to_dict() for m in maps], "figures": [str(w) for w in written], "cells": cells,
               "seconds": seconds, "controller": controller.name}
    lines = [f"survival map of {model.robot.name}: {len(values)} x {len(pushes)} cells per strategy, "
             f"{cells} simulations in {seconds:.1f} s ({cells / max(seconds, 1e-9):.0f} per s), "
             f"{maps[0].meta['method']} integration", *_law_line(controller)]
    width = max([5, *(len(m.strategy) for m in maps)])  # a long user strategy name keeps the columns aligned
    for m in maps:
        share = 100.0 * m.survived.mean()
        lines.append(f"  {m.strategy.upper():{width}s} survived {share:5.1f} % of the cells")
    lines.append(f"  figure: {', '.join(map(str, written))}")
    emit(args, payload, "\n".join(lines))


def _offset_count(text: str) -> int:
    """A --viability-angles value: a whole number from 2 to 101."""
    try:
        k = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number from 2 to 101, got {text!r}") from None
    if not 2 <= k <= 101:
        raise argparse.ArgumentTypeError(f"must be a whole number from 2 to 101, got {k}")
    return k


def cmd_basin(args) -> None:
    from balance_opt._util.limits import MAX_MAP_CELLS, refusal
    from balance_opt.analysis.maps import basin_slice
    from balance_opt.options import MAX_ANGLE
    from balance_opt.report.mapplots import plot_basins

    model, settings, criteria, strategies, setpoint, push, lqr, controller = _setup(args)
    angles = parse_values(args.angles, "--angles")
    rates = parse_values(args.rates, "--rates")
    problem = refusal(len(strategies) * len(angles) * len(rates), MAX_MAP_CELLS,
                      f"simulated states ({len(strategies)} strateg{'y' if len(strategies) == 1 else 'ies'} x "
                      f"{len(angles)} --angles x {len(rates)} --rates)", "fewer --angles or --rates, or a larger step")
    if problem:
        raise UsageError(problem)
    if not np.max(np.abs(angles)) <= MAX_ANGLE:
        raise UsageError(f"--angles: {np.max(np.abs(angles)):g} rad is beyond any joint angle; each offset must lie "
                         f"within [-4 pi, 4 pi] rad (|angle| <= {MAX_ANGLE:.4f})")
    q_ref = setpoint(args, model)
    slices = []
    logger.info("basin slices of %s: %d strateg%s x %d states", model.robot.name, len(strategies),
                "y" if len(strategies) == 1 else "ies", len(angles) * len(rates))
    with progress.bar(len(strategies) * len(angles) * len(rates), "basin states", "state") as bar:
        for s in strategies:
            bar.set_postfix_str(s.name)
            slices.append(basin_slice(model, q_ref, s, angles=angles, rates=rates, settings=settings,
                                      criteria=criteria, push=push, lqr=lqr, controller=controller,
                                      progress=lambda k, total: bar.update(k)))
    region = None
    if args.viability:
        from balance_opt.viability.region import viability_slice

        offsets = np.linspace(float(angles.min()), float(angles.max()), args.viability_angles)
        logger.info("viability region at %d ankle offsets (two optimal-control solves and their certificates "
                    "each; seconds to a minute per offset)", offsets.size)
        with progress.bar(offsets.size, "viability offsets", "offset") as vbar:
            def done(message: str) -> None:
                vbar.update(1)
                logger.debug(message)

            region = viability_slice(model, q_ref, offsets, settings=settings, criteria=criteria, progress=done)
    written = plot_basins(slices, args.out, title=args.title or f"basin slices of {model.robot.name}",
                          viability=region)
    payload = {"strategies": [b.strategy for b in slices], "survived_share": [float((b.reasons == 0).mean())
                                                                             for b in slices],
               "figures": [str(w) for w in written], "controller": controller.name,
               "viability": None if region is None else region.to_dict()}
    lines = [f"basin slices (theta_1, dtheta_1) of {model.robot.name} at {np.round(q_ref, 4).tolist()} rad",
             *_law_line(controller)]
    width = max([5, *(len(b.strategy) for b in slices)])
    lines += [f"  {b.strategy.upper():{width}s} survived {100 * (b.reasons == 0).mean():5.1f} % of the states"
              for b in slices]
    if region is not None:
        lines.append("  viability region (certified rates [rad/s] at each ankle offset [rad]; NLP's in brackets):")
        lines += [f"    {a:+.3f}: [{lo:.3f}, {hi:.3f}]  ([{nlo:.3f}, {nhi:.3f}])"
                  for a, (lo, hi), (nlo, nhi) in zip(region.angles, region.certified, region.nlp)]
    lines.append(f"  figure: {', '.join(map(str, written))}")
    emit(args, payload, "\n".join(lines))


def cmd_animate(args) -> None:
    from balance_opt.report.animate import animate, check_animation, filmstrip
    from balance_opt.sim.simulator import Simulator

    model, settings, criteria, strategies, setpoint, push, lqr, controller = _setup(args)
    times = parse_values(args.times, "--times") if args.filmstrip else np.array([])
    # the frames and stills, before the setpoint or any simulation
    check_animation(args.fps, args.duration, settings.horizon, len(times) * len(strategies), fps_key="--fps",
                    duration_key="--duration", times_key="--times")
    q_ref = setpoint(args, model)
    trajectories = [Simulator(model, q_ref, s, settings, criteria, controller, push=push,
                              lqr=lqr).trajectory(args.push) for s in strategies]
    title = args.title or (f"push {args.push:g} kg m/s at the CoM, {model.robot.name}" if push.is_default
                           else f"push {args.push:g} kg m/s: {push_text(push)}, {model.robot.name}")
    out = animate(model, trajectories, args.out, fps=args.fps, duration=args.duration, title=title)
    written = [str(out)]
    if args.filmstrip:
        written += [str(p) for p in filmstrip(model, trajectories, args.filmstrip, times=times, title=title)]
    payload = {"files": written, "outcomes": {tr.strategy: tr.outcome.to_dict() for tr in trajectories},
               "controller": controller.name}
    lines = [f"animation of a {args.push:g} kg m/s push: {', '.join(written)}", *_law_line(controller)]
    width = max([5, *(len(tr.strategy) for tr in trajectories)])
    lines += [f"  {tr.strategy.upper():{width}s} {'recovers' if tr.outcome.survived else 'fails: ' + tr.outcome.reason}"
              for tr in trajectories]
    emit(args, payload, "\n".join(lines))


def _command(sub, name: str, help: str, description: str, func, out: str, out_help: str):
    """A sub-command with the shared options: robot, setpoint, simulation, strategies, --out, --title."""
    p = sub.add_parser(name, help=help, description=description)
    add_common(p)
    p.add_argument("--strategy", default="all", help=f"comma-separated strategies, each {STRATEGY_HELP} [default: all]")
    add_controller(p)
    p.add_argument("--out", default=out, help=f"{out_help} [default: {out}]")
    p.add_argument("--title", help="title")
    p.set_defaults(func=func)
    return p


def add_commands(sub) -> None:
    """Add ``map``, ``basin`` and ``animate`` to the subcommands of ``balance-opt``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.
    """
    figure = "figure file, in the format its suffix names (.pdf, .png, ...)"
    p = _command(sub, "map", "survival map: outcome of every (push, axis value) cell, bounds overlaid",
                 "Simulate a grid of pushes x one more axis (push height, CoM height or a criteria parameter) per "
                 "strategy and draw the outcomes.", cmd_map, "map.pdf", figure)
    p.add_argument("--axis", default="height",
                   help="height (push point height [m]), y_com (CoM height of least-effort poses [m]) or a "
                        "criteria field such as fall_angle [default: height]")
    p.add_argument("--values", help="axis values: START:STOP:STEP or a comma list (e.g. 0.3:1.2:0.05)")
    p.add_argument("--pushes", default="-60:60:1.5", help="impulses [kg m/s]: START:STOP:STEP or a list "
                                                            "[default: -60:60:1.5]")
    p.add_argument("--workers", type=int, default=None, help="processes [default: all cores; 0: this process]")
    p.add_argument("--method", choices=MAP_METHODS, default="continuous",
                   help="how cells and row bounds are integrated: continuous (the continuous-time model; a delayed "
                        "law takes the fixed step) or fixed (RK4 at --dt) [default: continuous]")
    add_push_and_lqr(p)  # on the height axis the push point is the axis

    p = _command(sub, "basin", "basin-of-attraction slice (theta_1, dtheta_1) with the push line",
                 "Simulate initial states on the (theta_1, dtheta_1) slice through the setpoint per strategy; draw "
                 "the push line and the LIPM capture-point region.", cmd_basin, "basin.pdf", figure)
    p.add_argument("--angles", default="-0.15:0.15:0.005",
                   help="theta_1 - theta_1,ref [rad] [default: -0.15:0.15:0.005]")
    p.add_argument("--rates", default="-1.2:1.2:0.02", help="dtheta_1 [rad/s] [default: -1.2:1.2:0.02]")
    p.add_argument("--viability", action="store_true",
                   help="overlay the certified viability region (optimal control at --viability-angles offsets "
                        "across --angles; seconds to a minute per offset)")
    p.add_argument("--viability-angles", type=_offset_count, default=7, metavar="K",
                   help="ankle offsets of the viability region, 2 to 101 [default: 7]")
    add_push_and_lqr(p)  # the LQR weights; the push line is that of the (impulsive) push

    p = _command(sub, "animate", "animate a push: stick figures per strategy, GIF or MP4, and a filmstrip",
                 "Simulate one push per strategy and write an animation (GIF with Pillow, MP4 with ffmpeg) and "
                 "optionally a filmstrip for papers.", cmd_animate, "push.gif", "animation file, .gif or .mp4")
    p.add_argument("--push", type=push_value, required=True,
                   help="the push p [kg m/s]: an impulse along +x at the CoM, or as --push-kind etc. say; |p| <= 1e6")
    add_push_and_lqr(p)
    p.add_argument("--fps", type=finite, default=25.0, help="frames per second, at most 10000 frames in all "
                                                            "[default: 25]")
    p.add_argument("--duration", type=finite, default=None, help="animated time [s] [default: the horizon]")
    p.add_argument("--filmstrip", help="also write a filmstrip to this file (the format its suffix names)")
    p.add_argument("--times", default="0,0.2,0.4,0.8,1.6", help="filmstrip times [s] [default: 0,0.2,0.4,0.8,1.6]")
