"""The ``balance-opt simulate`` command: push the robot once and simulate the closed loop."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from balance_opt.cli.common import (
    STRATEGY_HELP,
    add_common,
    add_controller,
    add_model_error,
    emit,
    load_robot,
    model_error_from_args,
    model_error_payload,
    model_error_text,
    parse_controller,
    parse_strategy,
    push_value,
    setpoint_from_args,
    settings_and_criteria,
)
from balance_opt.cli.flags import add_push_and_lqr, push_and_lqr, push_text
from balance_opt.errors import UsageError

__all__ = ["add_commands", "cmd_simulate"]


def cmd_simulate(args: argparse.Namespace) -> None:
    """Simulate one push and print its outcome (and write the trajectory's CSV file and plot).

    Parameters
    ----------
    args : argparse.Namespace
        The flags of :func:`add_commands`' ``simulate``: the robot, the setpoint, the push
        ``push`` [kg m/s], the strategy, the options, ``csv`` and ``plot`` (output files or None).

    Raises
    ------
    balance_opt.errors.UsageError
        Where a flag cannot be used (an output folder that does not exist, a bad format, ...).
    balance_opt.errors.BalanceOptError
        Where the robot, setpoint or controller cannot be used.
    """
    from dataclasses import asdict

    from balance_opt.dynamics.model import Model
    from balance_opt.sim.simulator import Simulator

    model = Model(load_robot(args.robot))
    q_ref = setpoint_from_args(args, model)
    settings, criteria = settings_and_criteria(args)
    push, lqr = push_and_lqr(args)
    strategy = parse_strategy(args.strategy)
    controller = parse_controller(args.controller)
    formats = _plot_formats(args) if args.plot else None  # bad output paths fail before the simulation
    if args.csv:
        _output_file(args.csv, "--csv")
    plant, noise = model_error_from_args(args, model.robot)
    sim = Simulator(model, q_ref, strategy, settings, criteria, controller, locked=args.locked,
                    allow_infeasible=args.allow_infeasible, push=push, lqr=lqr, plant=plant, noise=noise)
    traj = sim.trajectory(args.push)
    o = traj.outcome
    # a failed run is integrated on to the horizon, where the model no longer means anything (after a
    # lift-off, say): its peak torques are those up to the failure
    before = traj.t <= (o.t_fail if o.t_fail is not None else np.inf) + 1e-12
    peak_tau = np.max(np.abs(traj.tau[before]), axis=0) if before.any() else np.asarray(o.peak_tau)
    until = "" if o.survived or o.t_fail is None else f" (up to the failure at {o.t_fail:.3f} s)"
    effort, effort_rel = o.effort, o.effort_rel
    if until and before.sum() >= 2:  # the integrals up to the failure, by the trapezoid rule over the samples
        from scipy.integrate import trapezoid

        t, tau = traj.t[before], traj.tau[before]
        held = sim.model.Phi(q_ref)
        effort = float(trapezoid(np.sum(tau ** 2, axis=1), t))
        effort_rel = float(trapezoid(np.sum((tau - held) ** 2, axis=1), t))
    payload = {
        "survived": o.survived, "reason": o.reason, "t_fail": o.t_fail, "peak_cop": o.peak_cop,
        "cop_range": list(o.cop_range), "last_switch_s": o.last_switch_s, "effort": effort,
        "effort_rel": effort_rel, "peak_tau": [float(v) for v in peak_tau], "push": args.push,
        "strategy": strategy.name, "controller": controller.name,
        "locked": args.locked, "pose": q_ref.tolist(), "com": sim.model.com(sim.q_ref).tolist(),
        "perturbation": asdict(push), "lqr": asdict(lqr), "model_error": model_error_payload(args, plant, noise),
    }
    lines = [
        f"{strategy.label}{'' if controller.name == 'lqr' else ' on ' + controller.label}"
        f"{' (joint-locked)' if args.locked else ''} at pose {np.round(q_ref, 4).tolist()} rad, "
        f"push {args.push:g} kg m/s" + ("" if push.is_default else f": {push_text(push)}"),
        f"  outcome:      {'survived' if o.survived else 'FAILED: ' + o.reason}"
        + (f" at t = {o.t_fail:.3f} s" if o.t_fail is not None else ""),
        f"  last switch:  {'never' if o.last_switch_s is None else f'{o.last_switch_s:.3f} s'}",
        f"  peak CoP:     {o.peak_cop:+.4f} m (range {o.cop_range[0]:+.4f} .. {o.cop_range[1]:+.4f}, "
        f"RoT {list(sim.model.robot.rot)})",
        f"  peak torques: {', '.join(_shown(v) for v in peak_tau)} N m{until}",
        f"  effort:       int |tau|^2 dt = {_shown(effort)} N^2 m^2 s; int |tau - Phi(q_ref)|^2 dt = "
        f"{_shown(effort_rel)}{until} (the deviation from the holding torque; it can exceed the total where tau "
        f"opposes Phi)",
    ]
    if model_error_text(plant, noise):
        lines.insert(1, str(model_error_text(plant, noise)))
    if not all(np.isfinite([effort, effort_rel, *peak_tau])):
        lines.append("  note:         the simulation overflowed (numbers beyond double precision are shown as "
                     "'overflow'); a smaller push or step dt keeps them finite")
    if args.csv:
        csv_file = traj.write_csv(_output_file(str(args.csv), "--csv"))
        lines.append(f"  trajectory:   {csv_file} ({len(traj.t)} samples)")
        payload["csv"] = str(csv_file)
    if args.plot:
        from balance_opt.report.plots import plot_trajectory

        figures = plot_trajectory([traj], args.plot, rot=sim.model.robot.rot, foot=sim.model.robot.foot,
                                  formats=formats)
        lines.append(f"  plot:         {', '.join(map(str, figures))}")
        payload["plot"] = [str(w) for w in figures]
    emit(args, payload, "\n".join(lines))


def _shown(value: float) -> str:
    """A number of the outcome with one decimal; ``overflow`` where it is not finite (never ``nan``)."""
    return f"{value:.1f}" if np.isfinite(value) else "overflow"


def _output_file(text: str, flag: str) -> Path:
    """The path of an output file whose folder exists (no folder is ever created for it)."""
    path = Path(text)
    if not path.parent.is_dir():
        raise UsageError(f"{flag}: the folder {str(path.parent)!r} of {text!r} does not exist; create it first")
    return path


def _plot_formats(args: argparse.Namespace) -> list[str] | None:
    """The formats of ``--plot`` (``--plot-formats``, None: its suffix's), checked before any simulation."""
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


def add_commands(sub) -> None:
    """Add ``simulate`` to the subcommands of ``balance-opt``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.
    """
    p = sub.add_parser("simulate", help="push the robot once and simulate the closed loop",
                       description="Push the robot at rest at a pose with an impulse at its CoM and simulate.")
    add_common(p)
    add_push_and_lqr(p)
    add_model_error(p)
    p.add_argument("--push", type=push_value, required=True,
                   help="the push p [kg m/s]: an impulse along +x at the CoM (negative: backward), or as "
                        "--push-kind etc. say (a pulse: its impulse F * duration); |p| <= 1e6")
    p.add_argument("--strategy", default="atr", help=f"{STRATEGY_HELP} [default: atr]")
    add_controller(p)
    p.add_argument("--plot", help="write torques, CoP and CoM x over time (as the paper's Fig. 5) to this file: "
                                  "FILE.png or FILE.pdf (or .svg) writes that format; its folder must exist")
    p.add_argument("--plot-formats", help="comma-separated formats of --plot instead of its suffix's, e.g. pdf,png")
    p.add_argument("--csv", help="write the sampled trajectory (t, q, dq, tau, CoP, GRF, CoM, mode, alpha) to this "
                                 "CSV file; its folder must exist")
    p.set_defaults(func=cmd_simulate)
