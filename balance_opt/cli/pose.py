"""The ``balance-opt pose`` command: least-effort and robust poses at a CoM height, with their bounds."""

from __future__ import annotations

import sys

import numpy as np

from balance_opt.cli.common import (
    STRATEGY_HELP,
    emit,
    finite,
    limit_text,
    load_robot,
    parse_strategy,
    settings_and_criteria,
)
from balance_opt.cli.flags import add_option_arguments, add_push_and_lqr, push_and_lqr
from balance_opt.errors import UsageError


def cmd_pose(args) -> None:
    from balance_opt.dynamics.model import Model
    from balance_opt.poses.optimise import optimise_pose, pose_bounds

    model = Model(load_robot(args.robot))
    progress = None if args.json else (lambda msg: print(f"  {msg}", file=sys.stderr))
    strategy = None if args.criterion == "effort" else parse_strategy(args.strategy)
    for flag, value, ok in (("--opt-tol", args.opt_tol, args.opt_tol > 0),
                            ("--max-iter", args.max_iter, args.max_iter >= 1),
                            ("--sym-tol", args.sym_tol, args.sym_tol > 0),
                            ("--fd-step", args.fd_step, args.fd_step > 0)):
        if not ok:
            raise UsageError(f"{flag} must be > 0, got {value}")
    settings, criteria = settings_and_criteria(args)
    push, lqr = push_and_lqr(args)
    if args.x_com is not None and args.criterion != "effort":
        raise UsageError("--x-com fixes the CoM x of the least-effort pose; it goes with --criterion effort only")
    res = optimise_pose(model, args.y_com, args.criterion, strategy,
                        starts=args.starts, seed=args.seed, refine=args.refine, progress=progress,
                        scan=args.scan if args.criterion != "effort" else 0, opt_tol=args.opt_tol,
                        max_iter=args.max_iter, sym_tol=args.sym_tol, fd_step=args.fd_step,
                        settings=settings, criteria=criteria, x_com=args.x_com, push=push, lqr=lqr)
    bounds = pose_bounds(model, res.q, tol=args.tol, settings=settings, criteria=criteria, push=push, lqr=lqr)
    payload = res.to_dict() | {"bounds": {k: {key: b.to_dict()[key] for key in ("p_plus", "p_minus", "limit_plus",
                                                                               "limit_minus")}
                                          for k, b in bounds.items()}}
    what = args.criterion if strategy is None else f"{args.criterion} ({strategy.label})"
    lines = [
        f"{what} pose of {model.robot.name} at y_CoM = {args.y_com:g} m",
        f"  q:        {np.round(res.q, 5).tolist()} rad",
        f"  CoM:      x = {res.com[0]:.4f} m, y = {res.com[1]:.4f} m",
        f"  effort:   {res.effort:.2f} N^2 m^2 (Phi^T Phi)",
        f"  solver:   {res.status}, {res.iterations} iterations, {len(res.optima)} distinct local optima, "
        f"{len(res.failed_starts)} failed starts, {res.seconds:.1f} s",
        "  bounds at this pose (tol %g kg m/s):" % args.tol,
    ] + [f"    {k.upper():4s} p+ = {b.p_plus:8.3f}   p- = {b.p_minus:8.3f} kg m/s   limited by: "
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
    p.add_argument("--robot", default="atlas", help="built-in robot name (atlas) or a robot YAML file [default: atlas]")
    p.add_argument("--y-com", type=finite, required=True, help="CoM height [m]")
    p.add_argument("--x-com", type=finite, help="with --criterion effort: also fix the CoM x [m] (inside the RoT): the "
                                              "least-effort pose with its CoM at (x, y) [default: free]")
    p.add_argument("--criterion", default="effort", choices=("effort", "robust", "maximin"),
                   help="effort: min Phi^T Phi; robust: J = (p+ + p-)^2, tie-break max min(p+, -p-); "
                        "maximin: max min(p+, -p-) [default: effort]")
    p.add_argument("--strategy", default="atr",
                   help=f"strategy whose bounds the robust criteria use: {STRATEGY_HELP} [default: atr]")
    p.add_argument("--starts", type=int, default=16, help="number of seeded space-filling starts [default: 16]")
    p.add_argument("--seed", type=int, default=0, help="seed of the starts [default: 0]")
    p.add_argument("--refine", type=int, default=2,
                   help="robust criteria: local searches from the best starts [default: 2]")
    p.add_argument("--opt-tol", type=finite, default=1e-3,
                   help="robust criteria: bound tolerance inside the optimisation [kg m/s] [default: 0.001]")
    p.add_argument("--max-iter", type=int, default=25,
                   help="robust criteria: iterations per local search [default: 25]")
    p.add_argument("--sym-tol", type=finite, default=0.05,
                   help="robust criterion: |p+ + p-| counted as symmetric [kg m/s] [default: 0.05]")
    p.add_argument("--fd-step", type=finite, default=5e-3,
                   help="robust criteria: finite-difference step of the bound gradients [rad] [default: 0.005]")
    p.add_argument("--tol", type=finite, default=0.01, help="tolerance of the reported bounds [kg m/s] [default: 0.01]")
    p.add_argument("--scan", type=int, default=0,
                   help="robust criteria: poses of a dense scan of the height manifold that the result must match "
                        "or beat, reported as a certificate [default: 0, no scan]")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    add_option_arguments(p)  # the simulation settings and failure criteria of the bounds (and robust searches)
    add_push_and_lqr(p)  # what a push is and the LQR weights, of the bounds (and robust searches)
    p.set_defaults(func=cmd_pose)
