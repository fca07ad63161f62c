"""The ``balance-opt bounds`` command: the largest survivable pushes p+ and p- per strategy."""

from __future__ import annotations

import argparse

import numpy as np

from balance_opt.cli.common import (
    STRATEGY_HELP,
    add_common,
    emit,
    finite,
    limit_text,
    load_robot,
    parse_strategies,
    setpoint_from_args,
    settings_and_criteria,
)
from balance_opt.cli.flags import add_push_and_lqr, push_and_lqr, push_text
from balance_opt.errors import UsageError

__all__ = ["add_commands", "cmd_bounds"]


def cmd_bounds(args: argparse.Namespace) -> None:
    """Bisect p+ and p- [kg m/s] at a setpoint for each strategy and print them with what limits each side.

    Parameters
    ----------
    args : argparse.Namespace
        The flags of :func:`add_commands`' ``bounds``: the robot, the setpoint, the strategies, the
        options, the bound tolerance ``tol`` [kg m/s] and the search ``method`` (fast or reference).

    Raises
    ------
    balance_opt.errors.UsageError
        Where a flag cannot be used (``--tol`` <= 0, an unknown strategy, ...).
    balance_opt.errors.BalanceOptError
        Where the robot, setpoint or controller cannot be used.
    """
    from dataclasses import asdict

    from balance_opt.bounds.result import REASONS
    from balance_opt.bounds.search import bounds_of
    from balance_opt.dynamics.model import Model
    from balance_opt.sim.simulator import Simulator

    if not args.tol > 0:
        raise UsageError(f"--tol must be > 0 kg m/s, got {args.tol}")
    model = Model(load_robot(args.robot))
    q_ref = setpoint_from_args(args, model)
    settings, criteria = settings_and_criteria(args)
    push, lqr = push_and_lqr(args)
    result: dict = {}
    lines = [f"perturbation bounds at pose {np.round(q_ref, 4).tolist()} rad"
             f"{' (joint-locked)' if args.locked else ''}, tol {args.tol} kg m/s"]
    if not push.is_default:
        lines.append(f"  p+ and p- are the magnitudes of {push_text(push)}")
    for strategy in parse_strategies(args.strategy):
        sim = Simulator(model, q_ref, strategy, settings, criteria, locked=args.locked,
                        allow_infeasible=args.allow_infeasible, push=push, lqr=lqr)
        b = bounds_of(sim, tol=args.tol, method=args.method)
        d = b.to_dict()
        result[strategy.name] = {k: d[k] for k in ("p_plus", "p_minus", "simulations", "monotone", "notes", "method",
                                                   "limit_plus", "limit_minus")}
        lines.append(f"  {strategy.label:4s} p+ = {b.p_plus:8.3f}   p- = {b.p_minus:8.3f} kg m/s"
                     + (f"   ({'; '.join(b.notes)})" if b.notes else ""))
        window = criteria.success == "window"
        lines.append(f"       limited by: {limit_text('p+', b.limit_plus, window)}; "
                     f"{limit_text('p-', b.limit_minus, window)}")
    payload = {
        "robot": model.robot.name, "pose": q_ref.tolist(), "com": model.com(q_ref).tolist(), "locked": args.locked,
        "tol": args.tol, "method": args.method, "settings": asdict(settings), "criteria": asdict(criteria),
        "perturbation": asdict(push), "bound_units": ("impulse F * duration [kg m/s]" if push.kind == "pulse"
                                                      else "impulse [kg m/s]"),
        "lqr": asdict(lqr), "bounds": result,
        "reasons": dict(REASONS),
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
    p.add_argument("--strategy", default="all",
                   help=f"comma-separated strategies, each {STRATEGY_HELP}; 'all': every built-in [default: all]")
    p.add_argument("--tol", type=finite, default=0.01, help="bound tolerance [kg m/s] [default: 0.01]")
    p.add_argument("--method", default="fast", choices=("fast", "reference"),
                   help="fast: coarse-step prediction confirmed at the reference step; reference: bisection "
                        "at the reference step (the same bounds to within tol) [default: fast]")
    p.set_defaults(func=cmd_bounds)
