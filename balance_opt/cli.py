"""The command line: ``balance-opt <command> ...``; ``balance-opt <command> --help`` documents each."""

from __future__ import annotations

import argparse
import json
import re
import sys
from typing import Sequence

import numpy as np

from . import __version__
from .exceptions import BalanceOptError, UsageError
from .cli_options import add_option_arguments, add_push_and_lqr, options_from_args, push_and_lqr, push_text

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
    from .model import Robot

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
    from . import strategies

    try:
        return strategies.get(text.strip())
    except strategies.StrategyError as exc:
        raise UsageError(f"--strategy: {exc}") from None


def _strategies(text: str) -> list:
    if text.strip() == "all":
        from . import strategies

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
    from .simulate import consistency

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
        from .poses import optimise_pose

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

    from .dynamics import Model
    from .simulate import Simulator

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
        written = write_trajectory_csv(traj, args.csv)
        lines.append(f"  trajectory:   {written} ({len(traj.t)} samples)")
        payload["csv"] = str(written)
    if args.plot:
        from .plots import plot_trajectory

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
    from .plots import FORMATS, figure_paths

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


def write_trajectory_csv(traj, path) -> str:
    """The sampled trajectory as CSV: t [s], q_i [rad], dq_i [rad/s], tau_i and tau_default_i [N m],
    cop and cop_default [m], fx and fy [N], x_com and y_com [m], mode (+1 toe, -1 heel, 0 default), alpha."""
    import csv

    path = _output_file(str(path), "--csv")
    n = traj.q.shape[1]
    cols = (["t"] + [f"q{i + 1}" for i in range(n)] + [f"dq{i + 1}" for i in range(n)]
            + [f"tau{i + 1}" for i in range(n)] + [f"tau_default{i + 1}" for i in range(n)]
            + ["cop", "cop_default", "fx", "fy", "x_com", "y_com", "mode", "alpha"])
    data = np.column_stack([traj.t, traj.q, traj.dq, traj.tau, traj.tau_default, traj.cop, traj.cop_default,
                            traj.grf, traj.com, traj.mode, traj.alpha])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for row in data:
            w.writerow([repr(float(v)) for v in row])
    return str(path)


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

    from .bounds import REASONS, bounds_of
    from .dynamics import Model
    from .simulate import Simulator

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
    from . import strategies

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


def cmd_bench(args) -> None:
    from .bench import run_bench

    log = (lambda *a, **k: print(*a, file=sys.stderr, **k)) if args.json else print
    for flag, value, ok in (("--repeats", args.repeats, args.repeats >= 1), ("--pose-scan", args.pose_scan, args.pose_scan >= 0)):
        if not ok:
            raise UsageError(f"{flag} must be {'>= 1' if flag == '--repeats' else '>= 0'}, got {value}")
    out = run_bench(strategy=args.strategy, repeats=args.repeats, numpy_bound=not args.no_numpy_bound,
                    workers=args.workers, progress=log, poses=not args.no_poses, pose_scan=args.pose_scan)
    lines = [
        "",
        f"three-link Atlas, {out['strategy'].upper()}, {out['horizon_s']:g} s horizon, dt {out['dt_s']:g} s",
        f"  one simulation:  {out['sim_ms']:8.2f} ms compiled   {out['numpy_sim_ms']:10.1f} ms numpy   "
        f"ratio {out['sim_ratio']:7.0f}x",
    ]
    if out["numpy_bound_ms"]:
        lines.append(f"  one bound pair:  {out['bound_ms']:8.2f} ms compiled   {out['numpy_bound_ms']:10.1f} ms numpy   "
                     f"ratio {out['bound_ratio']:7.0f}x  (fast path; reference path {out['bound_reference_ratio']:.0f}x)")
    lines.append(f"  simulator set-up for a new pose (LQR design): {out['setup_ms']:.1f} ms")
    lines.append("  bound pairs (tol 0.01 kg m/s, monotonicity check), fast vs reference path:")
    lines.append(f"    {'strategy':10s} {'fast ms':>8s} {'ref ms':>8s} {'ratio':>6s}  {'sims':>9s}  {'steps/sim':>11s}  "
                 f"{'p+ fast / ref':>17s}  {'p- fast / ref':>17s}")
    for name, row in out["bounds"].items():
        f, r = row["fast"], row["reference"]
        lines.append(f"    {name:10s} {f['ms']:8.2f} {r['ms']:8.2f} {row['ratio']:5.1f}x  {f['simulations']:4d}/{r['simulations']:<4d}  "
                     f"{f['steps_per_simulation']:5.0f}/{r['steps_per_simulation']:<5.0f}  "
                     f"{f['p_plus']:8.3f}/{r['p_plus']:<8.3f}  {f['p_minus']:8.3f}/{r['p_minus']:<8.3f}")
    lines.append(f"  batch throughput: {out['batch_sims_per_s']:.0f} simulations/s on {out['workers']} processes")
    if out.get("poses"):
        lines.append("  robust poses (y_CoM 0.76 m, opt_tol 0.001): search, then with a dense-scan certificate:")
        lines.append(f"    {'strategy':10s} {'s':>6s} {'evals':>6s}  {'status':27s} {'min(p+,-p-)':>11s}  {'scan':>5s} "
                     f"{'s':>6s} {'scan best':>9s} {'search gap':>10s}")
    for name, r in out.get("poses", {}).items():
        scan = (f"{r['scan_poses']:5d} {r['seconds_with_scan']:6.1f} {r['scan_smaller']:9.3f} {r['search_gap']:10.3f}"
                if r["scan_poses"] else "")
        lines.append(f"    {name:10s} {r['seconds']:6.1f} {r['evaluations']:6d}  {r['status']:27s} {r['smaller']:11.3f}  {scan}")
    lines.append("  model functions, one call [us]: " + ", ".join(f"{k} {v:.1f}" for k, v in out["api_us"].items()))
    _emit(args, out, "\n".join(lines))


def cmd_pose(args) -> None:
    from .dynamics import Model
    from .poses import optimise_pose, pose_bounds

    model = Model(_robot(args.robot))
    progress = None if args.json else (lambda msg: print(f"  {msg}", file=sys.stderr))
    strategy = None if args.criterion == "effort" else _strategy(args.strategy)
    for flag, value, ok in (("--opt-tol", args.opt_tol, args.opt_tol > 0), ("--max-iter", args.max_iter, args.max_iter >= 1),
                            ("--sym-tol", args.sym_tol, args.sym_tol > 0), ("--fd-step", args.fd_step, args.fd_step > 0)):
        if not ok:
            raise UsageError(f"{flag} must be > 0, got {value}")
    res = optimise_pose(model, args.y_com, args.criterion, strategy,
                        starts=args.starts, seed=args.seed, refine=args.refine, progress=progress,
                        scan=args.scan if args.criterion != "effort" else 0, opt_tol=args.opt_tol,
                        max_iter=args.max_iter, sym_tol=args.sym_tol, fd_step=args.fd_step)
    bounds = pose_bounds(model, res.q, tol=args.tol)
    payload = res.to_dict() | {"bounds": {k: {key: b.to_dict()[key] for key in ("p_plus", "p_minus", "limit_plus",
                                                                               "limit_minus")}
                                          for k, b in bounds.items()}}
    what = args.criterion if args.criterion == "effort" else f"{args.criterion} ({strategy.label})"
    lines = [
        f"{what} pose of {model.robot.name} at y_CoM = {args.y_com:g} m",
        f"  q:        {np.round(res.q, 5).tolist()} rad",
        f"  CoM:      x = {res.com[0]:.4f} m, y = {res.com[1]:.4f} m",
        f"  effort:   {res.effort:.2f} N^2 m^2 (Phi^T Phi)",
        f"  solver:   {res.status}, {res.iterations} iterations, {len(res.optima)} distinct local optima, "
        f"{len(res.failed_starts)} failed starts, {res.seconds:.1f} s",
        "  bounds at this pose (tol %g kg m/s):" % args.tol,
    ] + [f"    {k.upper():4s} p+ = {b.p_plus:8.3f}   p- = {b.p_minus:8.3f} kg m/s   limited by: "
         f"{_limit_text('p+', b.limit_plus)}; {_limit_text('p-', b.limit_minus)}" for k, b in bounds.items()]
    if res.certificate:
        c = res.certificate
        lines.append(f"  certificate: {'matches or beats' if c['matches_or_beats_scan'] else 'BELOW'} the best of a dense "
                     f"scan of {c['scan_poses']} poses (score {c['score']} vs {c['scan_score']}; "
                     f"scan best at q = {np.round(c['scan_q'], 4).tolist()}"
                     f"{'' if c['search_beats_scan'] else '; the result is that scan pose'})")
    _emit(args, payload, "\n".join(lines))


def cmd_robot_from_urdf(args) -> None:
    """Convert a URDF's sagittal chain to a robot YAML file (Pinocchio; see balance_opt.urdf)."""
    import shlex
    from pathlib import Path

    import yaml

    from .model import LinearConstraint
    from .urdf import robot_from_urdf
    from .urdf_check import check_against_pinocchio

    chain = [tuple(j for j in entry.split("+") if j) for entry in args.joint]
    pose = {}
    for item in args.pose or []:
        name, sep, value = item.partition("=")
        try:
            pose[name] = finite(value)
        except (ValueError, argparse.ArgumentTypeError):
            raise UsageError(f"--pose takes JOINT=ANGLE (radians), e.g. --pose waist_yaw=0.0; got {item!r}") from None
        if not sep or not name:
            raise UsageError(f"--pose takes JOINT=ANGLE (radians), e.g. --pose waist_yaw=0.0; got {item!r}")

    def numbers(text, count, flag):
        try:
            values = [finite(v) for v in text.split(",")]
        except (ValueError, argparse.ArgumentTypeError):
            values = []
        if len(values) != count:
            raise UsageError(f"{flag} takes {count} comma-separated numbers, got {text!r}")
        return values

    signs = [int(v) for v in numbers(args.signs, len(chain), "--signs")] if args.signs else None
    foot = numbers(args.foot, 2, "--foot") if args.foot else None
    margin = (numbers(args.rot_margin, 2, "--rot-margin") if "," in args.rot_margin
              else numbers(args.rot_margin, 1, "--rot-margin")[0])
    names = [v.strip() for v in args.names.split(",")] if args.names else None
    constraints = ()
    if args.torso_forward:
        if signs is None:
            raise UsageError("--torso-forward needs --signs (the constraint is sum s_k theta_k >= 0)")
        constraints = (LinearConstraint(tuple(float(s) for s in signs), 0.0),)
    command = "balance-opt robot from-urdf " + " ".join(shlex.quote(a) for a in args.argv)
    robot = robot_from_urdf(args.urdf, chain, pose, signs=signs, name=args.name, foot=foot, sole=args.sole,
                            rot_margin=margin, forward=args.forward, top=args.top, names=names,
                            constraints=constraints, source={"command": command})
    check = check_against_pinocchio(robot, args.urdf, samples=args.samples)
    robot.source["pinocchio_check"] = {
        "samples": check.samples, "spread_rad": 0.5, "M": float(f"{check.M:.3e}"), "Phi": float(f"{check.Phi:.3e}"),
        "com": float(f"{check.com:.3e}"), "other_foot": float(f"{check.other_foot:.3e}"),
        "note": "largest |planar - Pinocchio| over random theta in [-0.5, 0.5] rad: M [kg m^2], Phi [N m], "
                "CoM [m]; other_foot [m/rad]: motion of a mirrored foot (0: lumping exact)",
    }
    header = (f"# {robot.name}: the sagittal {robot.n}-link model of {robot.source['urdf']}, converted by\n"
              f"# balance-opt robot from-urdf (Pinocchio {robot.source['pinocchio']}); 'source' records the joints, the\n"
              f"# reference configuration of the locked joints, the approximations and the check against Pinocchio.\n")
    out = Path(args.output)
    out.write_text(header + yaml.safe_dump(robot.to_dict(), sort_keys=False))
    lines = [f"{robot.name}: {robot.n} links, {robot.total_mass:.3f} kg moving "
             f"(URDF {robot.source['urdf_mass']:.3f} kg, feet {robot.source['feet_mass']:.3f} kg) -> {out}"]
    for link in robot.links:
        lines.append(f"  {link.name:28s} m = {link.mass:8.3f} kg  l = {link.length:.4f} m  lc = {link.com:.4f} m  "
                     f"lp = {link.com_perp:+.4f} m  J = {link.inertia:.4f} kg m^2")
    lines.append(f"  foot {list(robot.foot)} m, RoT {list(robot.rot)} m, ankle height "
                 f"{robot.source['ankle_height']} m")
    lines.append(f"  vs Pinocchio (full model, other joints locked): |dM| {check.M:.1e}, |dPhi| {check.Phi:.1e}, "
                 f"|dCoM| {check.com:.1e}, mirrored foot {check.other_foot:.1e}")
    lines += [f"  approximation: {a}" for a in robot.source["approximations"]]
    print("\n".join(lines))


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

    p = sub.add_parser("bench", help="time the compiled path against plain numpy + scipy",
                       description="Benchmark: one simulation, bound pairs per strategy by the fast and the reference "
                                   "path, batch throughput, one robust pose per strategy with its dense-scan "
                                   "certificate; compiled vs numpy.")
    p.add_argument("--strategy", default="atr", help=f"strategy timed: {STRATEGY_HELP} [default: atr]")
    p.add_argument("--repeats", type=int, default=7, help="repeats for the medians [default: 7]")
    p.add_argument("--workers", type=int, default=None, help="processes for the throughput figure [default: all cores]")
    p.add_argument("--no-numpy-bound", action="store_true", help="skip the slow numpy bound (about a minute)")
    p.add_argument("--no-poses", action="store_true",
                   help="skip the robust pose per strategy at y_CoM = 0.76 m (seconds each, with its certificate)")
    p.add_argument("--pose-scan", type=int, default=100,
                   help="poses of each robust pose's dense-scan certificate; 0: none [default: 100]")
    p.add_argument("--json", action="store_true", help="print one JSON object (progress goes to stderr)")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("pose", help="optimise the standing pose at a CoM height",
                       description="Least-effort (Eq. 15, IPOPT multistart) or robustness-optimal pose (trust-region "
                                   "search on the height manifold) at a CoM height.")
    p.add_argument("--robot", default="atlas", help="built-in robot name (atlas) or a robot YAML file [default: atlas]")
    p.add_argument("--y-com", type=finite, required=True, help="CoM height [m]")
    p.add_argument("--criterion", default="effort", choices=("effort", "robust", "maximin"),
                   help="effort: min Phi^T Phi; robust: J = (p+ + p-)^2, tie-break max min(p+, -p-); "
                        "maximin: max min(p+, -p-) [default: effort]")
    p.add_argument("--strategy", default="atr",
                   help=f"strategy whose bounds the robust criteria use: {STRATEGY_HELP} [default: atr]")
    p.add_argument("--starts", type=int, default=16, help="number of seeded space-filling starts [default: 16]")
    p.add_argument("--seed", type=int, default=0, help="seed of the starts [default: 0]")
    p.add_argument("--refine", type=int, default=2, help="robust criteria: local searches from the best starts [default: 2]")
    p.add_argument("--opt-tol", type=finite, default=1e-3,
                   help="robust criteria: bound tolerance inside the optimisation [kg m/s] [default: 0.001]")
    p.add_argument("--max-iter", type=int, default=25, help="robust criteria: iterations per local search [default: 25]")
    p.add_argument("--sym-tol", type=finite, default=0.05,
                   help="robust criterion: |p+ + p-| counted as symmetric [kg m/s] [default: 0.05]")
    p.add_argument("--fd-step", type=finite, default=5e-3,
                   help="robust criteria: finite-difference step of the bound gradients [rad] [default: 0.005]")
    p.add_argument("--tol", type=finite, default=0.01, help="tolerance of the reported bounds [kg m/s] [default: 0.01]")
    p.add_argument("--scan", type=int, default=0,
                   help="robust criteria: poses of a dense scan of the height manifold that the result must match "
                        "or beat, reported as a certificate [default: 0, no scan]")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=cmd_pose)

    p = sub.add_parser("robot", help="robot descriptions: robot from-urdf converts a URDF humanoid",
                       description="Make robot YAML files.")
    robot_sub = p.add_subparsers(dest="robot_command", metavar="ROBOT_COMMAND", required=True)
    p = robot_sub.add_parser(
        "from-urdf", help="the sagittal chain of a URDF humanoid as a robot YAML file (needs balance-opt[urdf])",
        description="Lump a URDF's sagittal joints (ankle pitch, knee, hip pitch, ...) into a planar chain: masses, "
                    "lengths, CoM offsets and pitch inertias from the URDF's inertials (Pinocchio), the other joints "
                    "locked at a reference configuration, the foot from the sole's collision geometry.")
    p.add_argument("urdf", help="the URDF file")
    p.add_argument("--joint", action="append", required=True,
                   help="a planar joint, ankle first, repeated upward; JOINT_L+JOINT_R lumps joints that move together")
    p.add_argument("--pose", action="append", help="JOINT=ANGLE [rad]: reference of a locked joint (others at 0)")
    p.add_argument("--signs", help="joint signs s_k, e.g. 1,-1,1 (the paper's: ankle lean, knee and hip flexion "
                                   "positive for +y pitch axes) [default: theta grows with the URDF angle]")
    p.add_argument("--sole", help="link whose collision geometry gives the support polygon")
    p.add_argument("--foot", help="support polygon x_heel,x_toe [m] relative to the ankle (instead of --sole)")
    p.add_argument("--rot-margin", default="0.01", help="RoT = polygon shrunk by this at each end [m], or heel,toe "
                                                       "[default: 0.01]")
    p.add_argument("--forward", default="x", choices=("x", "-x"), help="root-frame axis toward the toes [default: x]")
    p.add_argument("--top", help="frame whose height along the top link sets its length [default: twice its CoM]")
    p.add_argument("--names", help="comma-separated link names, ankle first")
    p.add_argument("--name", help="robot name [default: the URDF's]")
    p.add_argument("--torso-forward", action="store_true",
                   help="add the constraint sum_k s_k theta_k >= 0 (top link upright or leaning forward, Eq. 15)")
    p.add_argument("--samples", type=int, default=20, help="random poses of the Pinocchio check [default: 20]")
    p.add_argument("-o", "--output", required=True, help="robot YAML file to write")
    p.set_defaults(func=cmd_robot_from_urdf)

    from .cli_maps import add_commands as add_map_commands

    add_map_commands(sub, _add_common)

    from .cli_study import add_commands as add_study_commands

    add_study_commands(sub)
    return parser


_NUMBERS = re.compile(r"^-(\d|\.\d)[\d.eE+-]*(,\s*-?(\d|\.\d)[\d.eE+-]*)*,?$")


def join_negative_values(argv: Sequence[str]) -> list[str]:
    """``--opt -0.3,0.4`` -> ``--opt=-0.3,0.4``: a value that starts with a minus sign and is a
    number or a comma-separated list of numbers belongs to the option before it (argparse would
    take it for an option itself)."""
    out: list[str] = []
    for tok in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NUMBERS.match(tok):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = join_negative_values(list(sys.argv[1:] if argv is None else argv))
    args = parser.parse_args(argv)
    args.argv = argv[2:]  # the arguments after "robot from-urdf"
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    from .runner import SchedulerLost, StoreError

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
