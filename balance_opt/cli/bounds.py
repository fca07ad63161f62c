"""The ``balance-opt bounds`` command: the largest survivable pushes p+ and p- per strategy."""

from __future__ import annotations

import argparse

import numpy as np

from balance_opt.cli.common import (
    STRATEGY_HELP,
    add_common,
    add_controller,
    add_model_error,
    emit,
    limit_text,
    load_robot,
    model_error_from_args,
    model_error_payload,
    model_error_text,
    parse_controller,
    parse_strategies,
    setpoint_from_args,
    settings_and_criteria,
)
from balance_opt.cli.flags import add_bound_search, add_push_and_lqr, bound_search, push_and_lqr, push_text

__all__ = ["add_commands", "cmd_bounds"]


def cmd_bounds(args: argparse.Namespace) -> None:
    """Bisect p+ and p- [kg m/s] at a setpoint for each strategy and print them with what limits each side.

    Parameters
    ----------
    args : argparse.Namespace
        The flags of :func:`add_commands`' ``bounds``: the robot, the setpoint, the strategies, the
        options, the bound tolerance ``tol`` [kg m/s] and the search ``method`` (fast, fixed, continuous or reference).

    Raises
    ------
    balance_opt.errors.UsageError
        Where a flag cannot be used (``--tol`` <= 0, an unknown strategy, ...).
    balance_opt.errors.BalanceOptError
        Where the robot, setpoint or controller cannot be used.
    """
    from dataclasses import asdict

    from balance_opt.bounds.search import bounds_of
    from balance_opt.dynamics.model import Model
    from balance_opt.reasons import names, reason
    from balance_opt.sim.simulator import Simulator

    search = bound_search(args)
    model = Model(load_robot(args.robot))
    q_ref = setpoint_from_args(args, model)
    settings, criteria = settings_and_criteria(args)
    push, lqr = push_and_lqr(args)
    result: dict = {}
    lines = [f"perturbation bounds at pose {np.round(q_ref, 4).tolist()} rad"
             f"{' (joint-locked)' if args.locked else ''}, tol {search.tol:g} kg m/s"]
    if not push.is_default:
        lines.append(f"  p+ and p- are the magnitudes of {push_text(push)}")
    plant, noise = model_error_from_args(args, model.robot)
    if model_error_text(plant, noise):
        lines.append(str(model_error_text(plant, noise)))
    chosen = parse_strategies(args.strategy)
    controller = parse_controller(args.controller)
    if controller.name != "lqr":
        lines.append(f"  default law: {controller.label} (--controller {controller.name})")
    width = max([4, *(len(s.label) for s in chosen)])  # a long user strategy name keeps the columns aligned
    for strategy in chosen:
        sim = Simulator(model, q_ref, strategy, settings, criteria, controller, locked=args.locked,
                        allow_infeasible=args.allow_infeasible, push=push, lqr=lqr, plant=plant, noise=noise)
        b = bounds_of(sim, search)
        d = b.to_dict()
        result[strategy.name] = {k: d[k] for k in ("p_plus", "p_minus", "simulations", "monotone", "notes", "method",
                                                   "limit_plus", "limit_minus")}
        lines.append(f"  {strategy.label:{width}s} p+ = {b.p_plus:8.3f}   p- = {b.p_minus:8.3f} kg m/s"
                     + (f"   ({'; '.join(b.notes)})" if b.notes else ""))
        window = criteria.success == "window"
        lines.append(f"  {'':{width}s} limited by: {limit_text('p+', b.limit_plus, window)}; "
                     f"{limit_text('p-', b.limit_minus, window)}")
    payload = {
        "robot": model.robot.name, "pose": q_ref.tolist(), "com": model.com(q_ref).tolist(), "locked": args.locked,
        "tol": search.tol, "method": search.method, "search": asdict(search),
        "settings": asdict(settings), "criteria": asdict(criteria),
        "perturbation": asdict(push), "bound_units": ("impulse F * duration [kg m/s]" if push.kind == "pulse"
                                                      else "impulse [kg m/s]"),
        "lqr": asdict(lqr), "controller": controller.name, "bounds": result,
        "model_error": model_error_payload(args, plant, noise),
        # every reason a side's limit can give, with its meaning; a user strategy's own invalid_reason too
        "reasons": {n: reason(n).meaning for n in dict.fromkeys(
            names("failure", "adaptation", "cap") + tuple(s.invalid_reason for s in chosen))},
    }
    lines.append("  (limited by: the outcome of the first failing push just beyond each bound)")
    emit(args, payload, "\n".join(lines))


def add_commands(sub) -> None:
    """Add ``bounds`` to the subcommands of ``balance-opt``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser("bounds", help="largest survivable pushes p+ and p- per strategy",
                       description="Bisect the largest positive and negative push that is survived.")
    add_common(p)
    add_push_and_lqr(p)
    add_model_error(p)
    p.add_argument("--strategy", default="all",
                   help=f"comma-separated strategies, each {STRATEGY_HELP}; 'all': every built-in [default: all]")
    add_controller(p)
    add_bound_search(p)
    p.set_defaults(func=cmd_bounds)
