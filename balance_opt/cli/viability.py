"""The ``balance-opt viability`` command: certified viability bounds by optimal control, beside the strategies'."""

from __future__ import annotations

import argparse

import numpy as np

from balance_opt.cli.common import (
    add_common,
    add_controller,
    emit,
    load_robot,
    parse_controller,
    setpoint_from_args,
    settings_and_criteria,
)
from balance_opt.cli.flags import (
    add_bound_search,
    add_option_group,
    add_push_and_lqr,
    bound_search,
    option_set_from_args,
    push_and_lqr,
    push_text,
)
from balance_opt.viability.options import ViabilitySearch

__all__ = ["add_commands", "cmd_viability", "SIDES"]

SIDES = {"both": (1, -1), "plus": (1,), "minus": (-1,)}


def cmd_viability(args: argparse.Namespace) -> None:
    """Compute the certified viability bounds p+ and p- [kg m/s] at a setpoint and print them.

    Each side is printed with what certifies it (the tracking law, or a strategy's own bound), the NLP
    optimum beside it and the gap, the spread of the multistart's local optima, and the built-in
    strategies' bounds.

    Parameters
    ----------
    args : argparse.Namespace
        The flags of :func:`add_commands`' ``viability``: the robot, the setpoint, the simulation options,
        the push, the default law the strategies adapt (``--controller``), the strategies' bound search and
        the ``--viability-*`` options of
        :class:`~balance_opt.viability.options.ViabilitySearch`.

    Raises
    ------
    balance_opt.errors.UsageError
        Where a flag cannot be used.
    balance_opt.errors.BalanceOptError
        Where the robot, setpoint or options cannot be used.
    """
    from dataclasses import asdict

    from balance_opt._util.progress import bar
    from balance_opt.dynamics.model import Model
    from balance_opt.sim.feasibility import check_setpoint
    from balance_opt.sim.simulator import setpoint
    from balance_opt.viability.search import viability_bounds

    search = option_set_from_args(args, ViabilitySearch, "viability")
    bsearch = bound_search(args)
    chain = Model(load_robot(args.robot))
    q_chain = setpoint_from_args(args, chain)
    if not args.allow_infeasible:
        check_setpoint(chain, q_chain)
    model, q_ref = setpoint(chain, q_chain, args.locked)
    settings, criteria = settings_and_criteria(args)
    push, lqr = push_and_lqr(args)
    controller = parse_controller(args.controller)
    sides = SIDES[args.side]
    total = len(search.strategies) + len(sides) * (len(search.strategies) + search.starts + 1)
    with bar(total, "viability", "step") as progress:
        def step(message: str) -> None:
            progress.set_postfix_str(message, refresh=False)
            progress.update(1)

        b = viability_bounds(model, q_ref, search, settings=settings, criteria=criteria, push=push, lqr=lqr,
                             controller=controller, bound_search=bsearch, sides=sides, progress=step,
                             allow_infeasible=True)
    lines = [f"viability bounds at pose {np.round(q_chain, 4).tolist()} rad"
             f"{' (joint-locked)' if args.locked else ''}: recovery {search.recovery:g} s, mesh {search.mesh:g} s, "
             f"certified to {search.certify_tol:g} kg m/s"]
    if not push.is_default:
        lines.append(f"  p+ and p- are the magnitudes of {push_text(push)}")
    if controller.name != "lqr":
        lines.append(f"  default law of the strategies: {controller.label} (--controller {controller.name}); the "
                     f"certificate's tracking law is its own")
    for s in (b.plus, b.minus):
        if s is None:
            continue
        label = "p+" if s.side > 0 else "p-"
        nlp = "-" if s.nlp is None else f"{s.nlp:.3f}"
        spread = "" if s.spread is None else f", local optima {s.spread[0]:.3f} .. {s.spread[1]:.3f}"
        lines.append(f"  {label} = {s.bound:8.3f} kg m/s certified by {s.certified_by}; NLP optimum {nlp}"
                     f"{'' if s.gap is None else f' (gap {s.gap:.3f})'}{spread}; {s.seconds:.1f} s")
        lines.append(f"  {'':2s}   best strategy {s.strategy.upper()} {s.strategy_bound:.3f} kg m/s")
    for name, sb in b.strategies.items():
        lines.append(f"  {name.upper():5s} p+ = {sb.p_plus:8.3f}   p- = {sb.p_minus:8.3f} kg m/s")
    payload = {
        "robot": chain.robot.name, "pose": q_chain.tolist(), "locked": args.locked, "viability": asdict(search),
        "settings": asdict(settings), "criteria": asdict(criteria), "perturbation": asdict(push), "lqr": asdict(lqr),
        "bound_search": asdict(bsearch), "controller": controller.name, "bounds": b.to_dict(),
    }
    emit(args, payload, "\n".join(lines))


def add_commands(sub) -> None:
    """Add ``viability`` to the subcommands of ``balance-opt``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser("viability", help="certified viability bounds by optimal control, beside the strategies'",
                       description="The largest pushes from which some admissible torque history recovers, each "
                                   "certified by a tracking law in the simulation, beside the NLP optimum and the "
                                   "built-in strategies' bounds.")
    add_common(p)
    add_push_and_lqr(p)
    add_controller(p)  # the default law of the strategies' bounds (the floor); the tracking law is the certificate's
    p.add_argument("--side", choices=tuple(SIDES), default="both", help="which bounds [default: both]")
    add_bound_search(p, "the strategies' bound search")
    add_option_group(p, ViabilitySearch, "viability (the transcription, multistart and certificate)", "viability")
    p.set_defaults(func=cmd_viability)
