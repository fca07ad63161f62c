"""The command line: ``balance-opt <command> ...``; ``balance-opt <command> --help`` documents each."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

import numpy as np

from balance_opt.version import __version__
from balance_opt.errors import BalanceOptError, UsageError
from balance_opt.cli.flags import (
    join_negative_values,
    add_option_arguments,
    add_push_and_lqr,
    options_from_args,
    push_and_lqr,
    push_text,
)

STRATEGY_HELP = ("a strategy name (lqr, atr, utr, mnp: see 'balance-opt strategies') or a user strategy "
                 "path/to/file.py:Name")


EXIT_WRITE = 4  # results could not be written (a full disk, no permission); finished tasks are kept


EXIT_LOST = 5  # the Dask scheduler was lost during the run; finished tasks are kept


# ------------------------------------------------------------------ helpers
def finite(text: str) -> float:
    """An argparse type: a finite number (NaN and infinities are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _robot(spec: str):
    from balance_opt.robot.model import Robot

    return Robot.load(spec)


def _pose(text: str, n: int) -> np.ndarray:
    try:
        values = [float(v) for v in text.replace(" ", "").split(",") if v]
        if not all(np.isfinite(values)):
            raise ValueError
    except ValueError:
        raise UsageError(f"--pose must be {n} comma-separated angles in radians, e.g. 0.2,0.4,0.3; got {text!r}") from None
    if len(values) != n:
        raise UsageError(f"--pose needs {n} angles (one per link) for this robot, got {len(values)}: {text!r}")
    return np.array(values)


def _strategy(text: str):
    """The Strategy named by one --strategy value (a name or path/to/file.py:Name)."""
    from balance_opt.sim import strategies

    try:
        return strategies.get(text.strip())
    except strategies.StrategyError as exc:
        raise UsageError(f"--strategy: {exc}") from None


def _strategies(text: str) -> list:
    if text.strip() == "all":
        from balance_opt.sim import strategies

        text = ",".join(strategies.builtin_names())
    specs = [s.strip() for s in text.split(",") if s.strip()]
    if not specs:
        raise UsageError(f"--strategy takes a comma-separated list of strategies; got {text!r}")
    found = [_strategy(s) for s in specs]
    twice = sorted({s.name for s in found if [t.name for t in found].count(s.name) > 1})
    if twice:
        raise UsageError(f"--strategy lists {', '.join(twice)} twice")
    return found


def _settings_and_criteria(args):
    from balance_opt.sim.simulator import consistency

    settings, criteria = options_from_args(args)
    errors, warns = consistency(settings, criteria)
    if errors:
        raise UsageError("; ".join(errors) + " (--horizon, --success, --dt)")
    for w in warns:
        print(f"balance-opt {args.command}: warning: {w}", file=sys.stderr)
    return settings, criteria


def _setpoint_from_args(args, model):
    if args.pose is not None and args.y_com is not None:
        raise UsageError("give either --pose or --y-com, not both")
    if args.pose is not None:
        return _pose(args.pose, model.n)
    if args.y_com is not None:
        from balance_opt.poses.optimise import optimise_pose

        return optimise_pose(model, args.y_com, criterion="effort").q
    raise UsageError("give the setpoint: --pose Q1,Q2,... [rad] or --y-com Y [m] (the least-effort pose at that height)")


def _emit(args, payload: dict, text: str) -> None:
    if args.json:
        print(json.dumps(payload, indent=2, default=_jsonable))
    else:
        print(text)


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _add_common(p: argparse.ArgumentParser, pose: bool = True) -> None:
    p.add_argument("--robot", default="atlas", help="built-in robot name (atlas) or a robot YAML file [default: atlas]")
    if pose:
        p.add_argument("--pose", help="setpoint joint angles theta_1,...,theta_n [rad], e.g. 0.2,0.4,0.3")
        p.add_argument("--y-com", type=finite, help="instead of --pose: use the least-effort pose with this CoM height [m]")
    p.add_argument("--locked", action="store_true", help="use the joint-locked one-link lump of the robot in that pose")
    if pose:
        p.add_argument("--allow-infeasible", action="store_true",
                       help="simulate a setpoint outside the joint limits or linear constraints, or with its CoM "
                            "outside the Region of Trust (refused by default)")
    add_option_arguments(p)  # --horizon, --dt, ..., --fall-angle, --cop-tol: every Settings and Criteria field
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")


# ----------------------------------------------------------------- commands
def cmd_simulate(args) -> None:
    from dataclasses import asdict

    from balance_opt.dynamics.model import Model
    from balance_opt.sim.simulator import Simulator

    model = Model(_robot(args.robot))
    q_ref = _setpoint_from_args(args, model)
    settings, criteria = _settings_and_criteria(args)
    push, lqr = push_and_lqr(args)
    strategy = _strategy(args.strategy)
    formats = _plot_formats(args) if args.plot else None  # bad output paths fail before the simulation
    if args.csv:
        _output_file(args.csv, "--csv")
    sim = Simulator(model, q_ref, strategy, settings, criteria, locked=args.locked,
                    allow_infeasible=args.allow_infeasible, push=push, lqr=lqr)
    traj = sim.trajectory(args.push)
    o = traj.outcome
    payload = {
        "survived": o.survived, "reason": o.reason, "t_fail": o.t_fail, "peak_cop": o.peak_cop,
        "cop_range": list(o.cop_range), "last_switch_s": o.last_switch_s, "effort": o.effort,
        "effort_rel": o.effort_rel, "peak_tau": list(o.peak_tau), "push": args.push, "strategy": strategy.name,
        "locked": args.locked, "pose": q_ref.tolist(), "com": sim.model.com(sim.q_ref).tolist(),
        "perturbation": asdict(push), "lqr": asdict(lqr),
    }
    lines = [
        f"{strategy.label}{' (joint-locked)' if args.locked else ''} at pose {np.round(q_ref, 4).tolist()} rad, "
        f"push {args.push:g} kg m/s" + ("" if push.is_default else f": {push_text(push)}"),
        f"  outcome:      {'survived' if o.survived else 'FAILED: ' + o.reason}"
        + (f" at t = {o.t_fail:.3f} s" if o.t_fail is not None else ""),
        f"  last switch:  {'never' if o.last_switch_s is None else f'{o.last_switch_s:.3f} s'}",
        f"  peak CoP:     {o.peak_cop:+.4f} m (range {o.cop_range[0]:+.4f} .. {o.cop_range[1]:+.4f}, RoT {list(sim.model.robot.rot)})",
        f"  peak torques: {', '.join(f'{v:.1f}' for v in o.peak_tau)} N m",
        f"  effort:       int |tau|^2 dt = {o.effort:.1f} N^2 m^2 s; int |tau - Phi(q_ref)|^2 dt = {o.effort_rel:.1f} "
        f"(the deviation from the holding torque; it can exceed the total where tau opposes Phi)",
    ]
    if args.csv:
        written = traj.write_csv(_output_file(str(args.csv), "--csv"))
        lines.append(f"  trajectory:   {written} ({len(traj.t)} samples)")
        payload["csv"] = str(written)
    if args.plot:
        from balance_opt.report.plots import plot_trajectory

        written = plot_trajectory([traj], args.plot, rot=sim.model.robot.rot, foot=sim.model.robot.foot,
                                  formats=formats)
        lines.append(f"  plot:         {', '.join(map(str, written))}")
        payload["plot"] = [str(w) for w in written]
    _emit(args, payload, "\n".join(lines))


def _output_file(text: str, flag: str):
    """The path of an output file whose folder exists (no folder is ever created for it)."""
    from pathlib import Path

    path = Path(text)
    if not path.parent.is_dir():
        raise UsageError(f"{flag}: the folder {str(path.parent)!r} of {text!r} does not exist; create it first")
    return path


def _plot_formats(args):
    from balance_opt.report.plots import FORMATS, figure_paths

    _output_file(args.plot, "--plot")
    formats = None
    if args.plot_formats:
        formats = [f.strip().lower().lstrip(".") for f in args.plot_formats.split(",") if f.strip()]
        bad = [f for f in formats if f not in FORMATS]
        if bad or not formats:
            raise UsageError(f"--plot-formats takes a comma-separated list of {', '.join(FORMATS)}; got "
                             f"{args.plot_formats!r}")
    figure_paths(args.plot, formats)
    return formats


def _limit_text(label: str, limit, window: bool = False) -> str:
    """One side's limit: reason, time, the failing push and for not_recovered its residual (success
    "final": max |q - q_ref| and max |dq| at the horizon; "window": max |q - q_ref| over the window and
    whether the adapted law acted in it)."""
    if limit is None:
        return f"{label} -"
    if limit.reason == "p_max":
        return f"{label} p_max (no failing push)"
    text = f"{label} {limit.reason} at {limit.t_fail:.3f} s (push {limit.push:+.3f})"
    if limit.residual is not None:
        dev, other = limit.residual
        text += (f", max |q - q_ref| in the window {dev:.4f} rad{', adapted law active' if other else ''}" if window
                 else f", residual |q - q_ref| {dev:.4f} rad, |dq| {other:.4f} rad/s")
    return text


def cmd_bounds(args) -> None:
    from dataclasses import asdict

    from balance_opt.bounds.search import REASONS, bounds_of
    from balance_opt.dynamics.model import Model
    from balance_opt.sim.simulator import Simulator

    if not args.tol > 0:
        raise UsageError(f"--tol must be > 0 kg m/s, got {args.tol}")
    model = Model(_robot(args.robot))
    q_ref = _setpoint_from_args(args, model)
    settings, criteria = _settings_and_criteria(args)
    push, lqr = push_and_lqr(args)
    result: dict = {}
    lines = [f"perturbation bounds at pose {np.round(q_ref, 4).tolist()} rad"
             f"{' (joint-locked)' if args.locked else ''}, tol {args.tol} kg m/s"]
    if not push.is_default:
        lines.append(f"  p+ and p- are the magnitudes of {push_text(push)}")
    for strategy in _strategies(args.strategy):
        sim = Simulator(model, q_ref, strategy, settings, criteria, locked=args.locked,
                        allow_infeasible=args.allow_infeasible, push=push, lqr=lqr)
        b = bounds_of(sim, tol=args.tol, method=args.method)
        d = b.to_dict()
        result[strategy.name] = {k: d[k] for k in ("p_plus", "p_minus", "simulations", "monotone", "notes", "method",
                                                   "limit_plus", "limit_minus")}
        lines.append(f"  {strategy.label:4s} p+ = {b.p_plus:8.3f}   p- = {b.p_minus:8.3f} kg m/s"
                     + (f"   ({'; '.join(b.notes)})" if b.notes else ""))
        window = criteria.success == "window"
        lines.append(f"       limited by: {_limit_text('p+', b.limit_plus, window)}; "
                     f"{_limit_text('p-', b.limit_minus, window)}")
    payload = {
        "robot": model.robot.name, "pose": q_ref.tolist(), "com": model.com(q_ref).tolist(), "locked": args.locked,
        "tol": args.tol, "method": args.method, "settings": asdict(settings), "criteria": asdict(criteria),
        "perturbation": asdict(push), "bound_units": ("impulse F * duration [kg m/s]" if push.kind == "pulse"
                                                      else "impulse [kg m/s]"),
        "lqr": asdict(lqr), "bounds": result,
        "reasons": dict(REASONS),
    }
    lines.append("  (limited by: the outcome of the first failing push just beyond each bound)")
    _emit(args, payload, "\n".join(lines))


def cmd_strategies(args) -> None:
    from balance_opt.sim import strategies

    for spec in args.load or []:
        _strategy(spec)
    payload = {}
    lines = ["strategies (name: what it does when the default CoP leaves the Region of Trust)"]
    for name in strategies.names():
        s = strategies.get(name)
        doc = " ".join((type(s).__doc__ or "").strip().split("\n\n")[0].split())
        payload[name] = {"adapts": s.adapts, "source": s.source, "description": doc, "parameters": repr(s)}
        lines.append(f"  {name:10s} {doc}" + (f"  [{s.source}]" if s.source else ""))
    lines.append("a user strategy: --strategy path/to/file.py:Name (see README, 'Strategies')")
    _emit(args, payload, "\n".join(lines))


# -------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="balance-opt",
        description="Humanoid standing balance in the sagittal plane: ATR/UTR torque reduction, "
                    "perturbation bounds, pose optimisation, studies and figures.",
    )
    parser.add_argument("--version", action="version", version=f"balance-opt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("simulate", help="push the robot once and simulate the closed loop",
                       description="Push the robot at rest at a pose with an impulse at its CoM and simulate.")
    _add_common(p)
    add_push_and_lqr(p)
    p.add_argument("--push", type=finite, required=True,
                   help="the push p [kg m/s]: an impulse along +x at the CoM (negative: backward), or as "
                        "--push-kind etc. say (a pulse: its impulse F * duration)")
    p.add_argument("--strategy", default="atr", help=f"{STRATEGY_HELP} [default: atr]")
    p.add_argument("--plot", help="write torques, CoP and CoM x over time (as the paper's Fig. 5) to this file: "
                                  "FILE.png or FILE.pdf (or .svg) writes that format; its folder must exist")
    p.add_argument("--plot-formats", help="comma-separated formats of --plot instead of its suffix's, e.g. pdf,png")
    p.add_argument("--csv", help="write the sampled trajectory (t, q, dq, tau, CoP, GRF, CoM, mode, alpha) to this "
                                 "CSV file; its folder must exist")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("bounds", help="largest survivable pushes p+ and p- per strategy",
                       description="Bisect the largest positive and negative push that is survived.")
    _add_common(p)
    add_push_and_lqr(p)
    p.add_argument("--strategy", default="all",
                   help=f"comma-separated strategies, each {STRATEGY_HELP}; 'all': every built-in [default: all]")
    p.add_argument("--tol", type=finite, default=0.01, help="bound tolerance [kg m/s] [default: 0.01]")
    p.add_argument("--method", default="fast", choices=("fast", "reference"),
                   help="fast: coarse-step prediction confirmed at the reference step; reference: bisection "
                        "at the reference step (the same bounds to within tol) [default: fast]")
    p.set_defaults(func=cmd_bounds)

    p = sub.add_parser("strategies", help="list the control strategies (built-in and loaded)",
                       description="List the strategies a --strategy option accepts, with what each does.")
    p.add_argument("--load", action="append", metavar="FILE.py:NAME", help="also load this user strategy (repeatable)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=cmd_strategies)

    from balance_opt.cli.bench import add_commands as add_bench_commands
    from balance_opt.cli.maps import add_commands as add_map_commands
    from balance_opt.cli.pose import add_commands as add_pose_commands
    from balance_opt.cli.robot import add_commands as add_robot_commands

    add_bench_commands(sub)
    add_pose_commands(sub)
    add_robot_commands(sub)

    add_map_commands(sub, _add_common)

    from balance_opt.cli.study import add_commands as add_study_commands

    add_study_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = join_negative_values(list(sys.argv[1:] if argv is None else argv))
    args = parser.parse_args(argv)
    args.argv = argv[2:]  # the arguments after "robot from-urdf"
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    from balance_opt.batch.runner import SchedulerLost
    from balance_opt.batch.store import StoreError

    import signal

    def on_term(signum, frame):  # SIGTERM ends a command as Ctrl-C does (nothing half-done is stored)
        raise KeyboardInterrupt

    try:
        old_term = signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread
        old_term = None
    try:
        code = args.func(args)
    except BalanceOptError as exc:  # a deliberate error: one line; anything else is a bug (traceback)
        print(f"balance-opt {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except StoreError as exc:  # already explained with the resume line
        print(f"balance-opt {args.command}: error: {exc.strerror or exc} (exit code {EXIT_WRITE})", file=sys.stderr)
        return EXIT_WRITE
    except SchedulerLost as exc:  # already explained with the resume line
        print(f"balance-opt {args.command}: error: {exc} (exit code {EXIT_LOST})", file=sys.stderr)
        return EXIT_LOST
    except KeyboardInterrupt:
        print(f"balance-opt {args.command}: interrupted; nothing unfinished was stored (exit code 130)",
              file=sys.stderr)
        return 130
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
