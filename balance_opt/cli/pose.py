"""The ``balance-opt pose`` command: least-effort and robust poses at a CoM height, with their bounds."""

from __future__ import annotations

import logging

import numpy as np

from balance_opt.cli.common import (
    STRATEGY_HELP,
    add_controller,
    emit,
    finite,
    limit_text,
    load_robot,
    parse_controller,
    parse_strategy,
    settings_and_criteria,
)
from balance_opt.cli.flags import (
    add_bound_search,
    add_option_arguments,
    add_pose_search,
    add_push_and_lqr,
    bound_search,
    pose_search,
    push_and_lqr,
)
from balance_opt.errors import UsageError

logger = logging.getLogger("balance_opt.cli")


def cmd_pose(args) -> None:
    from balance_opt.dynamics.model import Model
    from balance_opt.poses.optimise import optimise_pose, pose_bounds

    model = Model(load_robot(args.robot))
    progress = logger.info
    strategy = None if args.criterion == "effort" else parse_strategy(args.strategy)
    controller = parse_controller(args.controller)
    search, reported = pose_search(args), bound_search(args)
    settings, criteria = settings_and_criteria(args)
    push, lqr = push_and_lqr(args)
    if args.x_com is not None and args.criterion != "effort":
        raise UsageError("--x-com fixes the CoM x of the least-effort pose; it goes with --criterion effort only")
    if args.criterion == "effort":
        search = search.effort_part  # no scan, no local searches
    res = optimise_pose(model, args.y_com, args.criterion, strategy, search, progress=progress,
                        settings=settings, criteria=criteria, x_com=args.x_com, push=push, lqr=lqr,
                        controller=controller)
    bounds = pose_bounds(model, res.q, None, reported, settings=settings, criteria=criteria, push=push, lqr=lqr,
                         controller=controller)
    payload = res.to_dict() | {"controller": controller.name,
                               "bounds": {k: {key: b.to_dict()[key] for key in ("p_plus", "p_minus", "limit_plus",
                                                                               "limit_minus")}
                                          for k, b in bounds.items()}}
    width = max([4, *map(len, bounds)])  # a long user strategy name keeps the columns aligned
    what = args.criterion if strategy is None else f"{args.criterion} ({strategy.label})"
    law = [] if controller.name == "lqr" else [
        f"  default law: {controller.label} (--controller {controller.name}), of the bounds"
        + ("" if strategy is None else " and the robust search")]
    lines = [
        f"{what} pose of {model.robot.name} at y_CoM = {args.y_com:g} m", *law,
        f"  q:        {np.round(res.q, 5).tolist()} rad",
        f"  CoM:      x = {res.com[0]:.4f} m, y = {res.com[1]:.4f} m",
        f"  effort:   {res.effort:.2f} N^2 m^2 (Phi^T Phi)",
        f"  solver:   {res.status}, {res.iterations} iterations, {len(res.optima)} distinct local optima, "
        f"{len(res.failed_starts)} failed starts, {res.seconds:.1f} s",
        "  bounds at this pose (tol %g kg m/s):" % reported.tol,
    ] + [f"    {k.upper():{width}s} p+ = {b.p_plus:8.3f}   p- = {b.p_minus:8.3f} kg m/s   limited by: "
         f"{limit_text('p+', b.limit_plus)}; {limit_text('p-', b.limit_minus)}" for k, b in bounds.items()]
    if res.certificate:
        c = res.certificate
        scan_best = min(c["scan_bounds"][0], -c["scan_bounds"][1])
        lines.append(f"  certificate: {'matches or beats' if c['matches_or_beats_scan'] else 'BELOW'} "
                     f"the best of a dense scan of {c['scan_poses']} poses: min(p+, -p-) "
                     f"{scan_best + c['gap']:.3f} vs the scan's {scan_best:.3f} kg m/s (gap {c['gap']:+.3f}; "
                     f"scan best at q = {np.round(c['scan_q'], 4).tolist()}"
                     f"{'' if c['search_beats_scan'] else '; the search alone did not beat it'})")
    emit(args, payload, "\n".join(lines))


def add_commands(sub) -> None:
    """Add the command to the subcommands ``sub`` of ``balance-opt``."""
    p = sub.add_parser("pose", help="optimise the standing pose at a CoM height",
                       description="Least-effort (Eq. 15, IPOPT multistart) or robustness-optimal pose (trust-region "
                                   "search on the height manifold) at a CoM height.")
    p.add_argument("--robot", default="atlas",
                   help="a shipped robot's name (atlas, talos, g1, ...: balance-opt robots lists them) or a "
                        "robot YAML file [default: atlas]")
    p.add_argument("--y-com", type=finite, required=True, help="CoM height [m]")
    p.add_argument("--x-com", type=finite, help="with --criterion effort: also fix the CoM x [m] (inside the RoT): the "
                                              "least-effort pose with its CoM at (x, y) [default: free]")
    p.add_argument("--criterion", default="effort", choices=("effort", "robust", "maximin"),
                   help="effort: min Phi^T Phi; robust: J = (p+ + p-)^2, tie-break max min(p+, -p-); "
                        "maximin: max min(p+, -p-) [default: effort]")
    p.add_argument("--strategy", default="atr",
                   help=f"strategy whose bounds the robust criteria use: {STRATEGY_HELP} [default: atr]")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    add_pose_search(p)
    add_bound_search(p, "bounds at the returned pose (their bisection)")
    add_option_arguments(p)  # the simulation settings and failure criteria of the bounds (and robust searches)
    add_push_and_lqr(p)  # what a push is and the LQR weights, of the bounds (and robust searches)
    add_controller(p)  # the default law of the bounds (and robust searches); the least-effort pose has none
    p.set_defaults(func=cmd_pose)
