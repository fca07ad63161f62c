"""What the commands of ``balance-opt`` share: argparse types, the robot/setpoint/strategy flags and
their parsing, the simulation options with their consistency check, and the text-or-JSON output.

Heavy modules (CasADi, the simulator, the pose optimiser) are imported inside the functions that
need them, so that ``balance-opt --help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
import logging

import numpy as np

from balance_opt.cli.flags import add_option_arguments, options_from_args
from balance_opt.errors import UsageError

__all__ = [
    "STRATEGY_HELP", "finite", "push_value", "load_robot", "parse_pose", "parse_strategy", "parse_strategies",
    "settings_and_criteria", "setpoint_from_args", "emit", "jsonable", "add_common", "limit_text",
    "CONTROLLER_HELP", "parse_controller", "add_controller", "add_model_error", "model_error_from_args",
    "model_error_payload", "model_error_text",
]

logger = logging.getLogger("balance_opt.cli")

STRATEGY_HELP = ("a strategy name (lqr, atr, utr, mnp: see 'balance-opt strategies') or a user strategy "
                 "path/to/file.py:Name")
CONTROLLER_HELP = ("the default law applied inside the Region of Trust: a controller name (lqr, pd, dcm, qp, hip: see "
                   "'balance-opt controllers') or a user controller path/to/file.py:Name")


# ------------------------------------------------------------------ argparse types
def finite(text: str) -> float:
    """An argparse type: a finite number (NaN and infinities are refused).

    Parameters
    ----------
    text : str
        The flag's value as typed.

    Returns
    -------
    float
        The number, in the unit of the flag that uses this type.

    Raises
    ------
    argparse.ArgumentTypeError
        Where ``text`` is no number or not finite (argparse turns it into a usage error, exit 2).
    """
    from balance_opt.options import finite_number  # pydantic: not at `--help`

    try:
        return finite_number(text, text=True)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def push_value(text: str) -> float:
    """An argparse type: a push p [kg m/s], finite and within the plausible range ``|p| <= MAX_PUSH``
    (:data:`balance_opt.options.MAX_PUSH`, 1e6 kg m/s: beyond it the state overflows to inf and nan in the
    first step).

    Parameters
    ----------
    text : str
        The flag's value as typed.

    Returns
    -------
    float
        The push [kg m/s].

    Raises
    ------
    argparse.ArgumentTypeError
        Where ``text`` is no finite number or beyond the range (a usage error, exit 2).
    """
    from balance_opt.options import MAX_PUSH

    p = finite(text)
    if not abs(p) <= MAX_PUSH:
        raise argparse.ArgumentTypeError(f"a push is at most {MAX_PUSH:g} kg m/s in magnitude, got {p:g}")
    return p


# ------------------------------------------------------- robot, setpoint, strategies
def load_robot(spec: str):
    """The robot a ``--robot`` value names.

    Parameters
    ----------
    spec : str
        A built-in robot name (``atlas``, ...) or the path of a robot YAML file.

    Returns
    -------
    balance_opt.robot.model.Robot
        The robot description (lengths [m], masses [kg], inertias [kg m^2], limits [rad]).

    Raises
    ------
    balance_opt.errors.RobotError
        Where ``spec`` names no robot or the file cannot be used.

    Notes
    -----
    A robot of more than 12 links gets a notice on stderr: its simulations take minutes to generate
    and compile the first time (:func:`balance_opt.dynamics.model.compile_notice`).
    """
    from balance_opt.dynamics.model import compile_notice
    from balance_opt.robot.model import Robot

    robot = Robot.load(spec)
    notice = compile_notice(robot.n)
    if notice:
        logger.info("notice: robot %r has %s", robot.name, notice)
    return robot


# ------------------------------------------------------------------ model error
_PLANT_FACTORS = (("mass", "link masses"), ("com", "CoM offsets along the links"), ("length", "link lengths"),
                  ("inertia", "link inertias"), ("gravity", "gravity"), ("rot", "Region of Trust edges"),
                  ("foot", "support polygon edges"))


def add_model_error(p: argparse.ArgumentParser) -> None:
    """The model-error flags: ``--plant-robot``, ``--plant-<field>`` factors, ``--noise-q``, ``--noise-dq``,
    ``--noise-seed`` (:func:`balance_opt.robot.error.perturbed`, :class:`balance_opt.options.Noise`)."""
    g = p.add_argument_group("model error (the plant differs from the law's model; measurement noise)")
    g.add_argument("--plant-robot", metavar="NAME_OR_FILE", default=None,
                   help="the robot whose dynamics are integrated (a built-in name or a YAML file; the same links "
                        "and joint signs as --robot); the law keeps --robot [default: --robot itself]")
    for name, what in _PLANT_FACTORS:
        g.add_argument(f"--plant-{name}", type=finite, default=1.0, metavar="FACTOR",
                       help=f"scale the plant's {what} by this factor [-] [default: 1]")
    g.add_argument("--noise-q", type=finite, default=0.0, metavar="RAD",
                   help="standard deviation of the noise on the joint angles the law sees [rad] [default: 0]")
    g.add_argument("--noise-dq", type=finite, default=0.0, metavar="RAD_PER_S",
                   help="standard deviation of the noise on the joint rates the law sees [rad/s] [default: 0]")
    g.add_argument("--noise-seed", type=int, default=0, metavar="N", help="seed of the noise sequence [default: 0]")


def model_error_from_args(args: argparse.Namespace, robot):
    """(plant robot or None, Noise or None) of the flags of :func:`add_model_error`; None where a flag
    leaves the model exact. ``robot`` is the law's (``--robot``) robot."""
    from balance_opt.errors import BalanceOptError
    from balance_opt.options import Noise
    from balance_opt.robot.error import perturbed

    factors = {name: getattr(args, f"plant_{name}") for name, _ in _PLANT_FACTORS}
    plant = None
    if args.plant_robot is not None or any(v != 1.0 for v in factors.values()):
        base = load_robot(args.plant_robot) if args.plant_robot is not None else robot
        try:
            plant = perturbed(base, **factors)
        except BalanceOptError as exc:
            raise UsageError(f"--plant-*: {exc}") from None
    try:
        noise = Noise(q=args.noise_q, dq=args.noise_dq, seed=args.noise_seed)
    except ValueError as exc:
        raise UsageError(f"--noise-*: {exc}") from None
    return plant, (None if noise.is_off else noise)


def model_error_payload(args: argparse.Namespace, plant, noise) -> dict:
    """The ``model_error`` entry of a command's ``--json`` output."""
    return {"plant_robot": None if plant is None else plant.name, "plant_spec": args.plant_robot,
            "plant_factors": {name: getattr(args, f"plant_{name}") for name, _ in _PLANT_FACTORS},
            "plant_parameters": None if plant is None else plant.parameters(),
            "noise": None if noise is None else {"q": noise.q, "dq": noise.dq, "seed": noise.seed}}


def model_error_text(plant, noise) -> str | None:
    """One line on the model error, None where there is none."""
    parts = []
    if plant is not None:
        parts.append(f"plant {plant.name!r} (the law uses the nominal robot)")
    if noise is not None:
        parts.append(f"noise sigma_q = {noise.q:g} rad, sigma_dq = {noise.dq:g} rad/s, seed {noise.seed}")
    return f"  model error: {'; '.join(parts)}" if parts else None


def parse_pose(text: str, n: int) -> np.ndarray:
    """The setpoint of a ``--pose`` value.

    Parameters
    ----------
    text : str
        ``n`` comma-separated joint angles theta_1,...,theta_n [rad], e.g. ``0.2,0.4,0.3``.
    n : int
        Number of links of the robot.

    Returns
    -------
    numpy.ndarray
        The joint angles, shape (n,) [rad].

    Raises
    ------
    balance_opt.errors.UsageError
        Where a value is no finite number, beyond the plausible range ``|theta_i| <= MAX_ANGLE`` (4 pi,
        :data:`balance_opt.options.MAX_ANGLE`), or their count is not ``n``.
    """
    from balance_opt.options import MAX_ANGLE

    try:
        values = [float(v) for v in text.replace(" ", "").split(",") if v]
        if not all(np.isfinite(values)):
            raise ValueError
    except ValueError:
        raise UsageError(f"--pose must be {n} comma-separated angles in radians, e.g. 0.2,0.4,0.3; "
                         f"got {text!r}") from None
    if len(values) != n:
        raise UsageError(f"--pose needs {n} angles (one per link) for this robot, got {len(values)}: {text!r}")
    wild = [f"theta_{i + 1} = {v:g}" for i, v in enumerate(values) if not abs(v) <= MAX_ANGLE]
    if wild:
        raise UsageError(f"--pose: {', '.join(wild)} rad is beyond any joint angle; each must lie within "
                         f"[-4 pi, 4 pi] rad (|theta| <= {MAX_ANGLE:.4f})")
    return np.array(values)


def parse_strategy(text: str):
    """The strategy one ``--strategy`` value names.

    Parameters
    ----------
    text : str
        A registered strategy name (``lqr``, ``atr``, ...) or ``path/to/file.py:Name``.

    Returns
    -------
    balance_opt.sim.strategies.Strategy
        The strategy.

    Raises
    ------
    balance_opt.errors.UsageError
        Where ``text`` names no strategy (the message starts with ``--strategy:``).
    """
    from balance_opt.errors import StrategyError
    from balance_opt.sim import strategies

    try:
        return strategies.get(text.strip())
    except StrategyError as exc:
        raise UsageError(f"--strategy: {exc}") from None


def parse_controller(text: str | None):
    """The controller one ``--controller`` value names.

    Parameters
    ----------
    text : str or None
        A registered controller name (``lqr``, ``pd``, ``dcm``) or ``path/to/file.py:Name``; None: ``lqr``.

    Returns
    -------
    balance_opt.sim.controllers.Controller
        The controller.

    Raises
    ------
    balance_opt.errors.UsageError
        Where ``text`` names no controller (the message starts with ``--controller:``).
    """
    from balance_opt.errors import ControllerError
    from balance_opt.sim import controllers

    try:
        return controllers.get(None if text is None else text.strip())
    except ControllerError as exc:
        raise UsageError(f"--controller: {exc}") from None


def add_controller(p: argparse.ArgumentParser) -> None:
    """Add ``--controller NAME`` (the default law; :func:`parse_controller` reads it) to a command.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    """
    p.add_argument("--controller", default="lqr", metavar="NAME", help=f"{CONTROLLER_HELP} [default: lqr]")


def parse_strategies(text: str) -> list:
    """The strategies a comma-separated ``--strategy`` value names.

    Parameters
    ----------
    text : str
        Comma-separated strategies, each as :func:`parse_strategy` takes it; ``all``: every built-in one.

    Returns
    -------
    list of balance_opt.sim.strategies.Strategy
        The strategies, in the order given.

    Raises
    ------
    balance_opt.errors.UsageError
        Where the list is empty, an entry names no strategy or a strategy is listed twice.
    """
    if text.strip() == "all":
        from balance_opt.sim import strategies

        text = ",".join(strategies.builtin_names())
    specs = [s.strip() for s in text.split(",") if s.strip()]
    if not specs:
        raise UsageError(f"--strategy takes a comma-separated list of strategies; got {text!r}")
    found = [parse_strategy(s) for s in specs]
    twice = sorted({s.name for s in found if [t.name for t in found].count(s.name) > 1})
    if twice:
        raise UsageError(f"--strategy lists {', '.join(twice)} twice")
    return found


def settings_and_criteria(args: argparse.Namespace):
    """The integration settings and failure criteria of the flags, checked against each other.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed flags of a command that has :func:`balance_opt.cli.flags.add_option_arguments`'s flags.

    Returns
    -------
    settings : balance_opt.options.Settings
        Integration settings (horizon [s], step dt [s], ...).
    criteria : balance_opt.options.Criteria
        Failure criteria (fall angle [rad], CoP tolerance [m], ...).

    Raises
    ------
    balance_opt.errors.UsageError
        Where a value is out of range or the settings and criteria contradict each other; warnings
        (a combination that works but is probably not meant) go to stderr.
    """
    from balance_opt.sim.simulator import consistency

    settings, criteria = options_from_args(args)
    errors, warns = consistency(settings, criteria)
    if errors:
        raise UsageError("; ".join(errors) + " (--horizon, --success, --dt)")
    for w in warns:  # the one warning consistency gives is about the step (as a study says simulation.dt)
        logger.warning("--dt: %s", w)
    return settings, criteria


def setpoint_from_args(args: argparse.Namespace, model) -> np.ndarray:
    """The setpoint of ``--pose`` or ``--y-com`` (exactly one of them).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed flags with ``pose`` (joint angles [rad] as text, or None) and ``y_com`` (CoM height [m], or None).
    model : balance_opt.dynamics.model.Model
        The model the setpoint is for.

    Returns
    -------
    numpy.ndarray
        Joint angles of the setpoint, shape (n,) [rad]: ``--pose`` as given, or the least-effort pose
        with its CoM at height ``--y-com``.

    Raises
    ------
    balance_opt.errors.UsageError
        Where both or neither flag is given, or ``--pose`` cannot be read.
    """
    if args.pose is not None and args.y_com is not None:
        raise UsageError("give either --pose or --y-com, not both")
    if args.pose is not None:
        return parse_pose(args.pose, model.n)
    if args.y_com is not None:
        from balance_opt.poses.optimise import optimise_pose

        return optimise_pose(model, args.y_com, criterion="effort").q
    raise UsageError("give the setpoint: --pose Q1,Q2,... [rad] or --y-com Y [m] "
                     "(the least-effort pose at that height)")


# ------------------------------------------------------------------------ output
def jsonable(value):
    """A JSON-serialisable form of a numpy value (``json.dumps``' ``default``).

    Parameters
    ----------
    value : object
        What ``json`` cannot serialise by itself.

    Returns
    -------
    list or float or int
        A numpy array as a (nested) list, a numpy scalar as a Python number (units unchanged).

    Raises
    ------
    TypeError
        For anything else.
    """
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def emit(args: argparse.Namespace, payload: dict, text: str) -> None:
    """Print a command's result: one JSON object with ``--json``, else the text.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed flags with ``json`` (bool).
    payload : dict
        The result as data (numbers in the units the command documents; numpy values allowed).
    text : str
        The result for people.
    """
    if args.json:
        print(json.dumps(payload, indent=2, default=jsonable))
    else:
        print(text)


def limit_text(label: str, limit, window: bool = False) -> str:
    """What limits one side of a bound, as one phrase.

    Parameters
    ----------
    label : str
        The side's name, ``p+`` or ``p-``.
    limit : balance_opt.bounds.result.Limit or None
        The outcome of the first failing push beyond the bound: its reason, the time of the failure
        t_fail [s], the push [kg m/s] and, for ``not_recovered``, the residual.
    window : bool
        Whether success is judged over a window (criteria ``success = "window"``): the residual is
        then max |q - q_ref| over the window [rad] and whether the adapted law acted in it; else
        max |q - q_ref| [rad] and max |dq| [rad/s] at the horizon.

    Returns
    -------
    str
        E.g. ``p+ fall at 0.812 s (push +41.230)``; ``p+ -`` without a limit.
    """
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


# ------------------------------------------------------------------------- flags
def add_common(p: argparse.ArgumentParser, pose: bool = True) -> None:
    """Add the flags that simulate, bounds, map, basin and animate share.

    ``--robot``, the setpoint (``--pose`` [rad] or ``--y-com`` [m]) and ``--allow-infeasible`` (with
    ``pose``), ``--locked``, one flag per field of the integration settings and failure criteria,
    and ``--json``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    pose : bool
        Whether the command takes a setpoint.
    """
    p.add_argument("--robot", default="atlas",
                   help="a shipped robot's name (atlas, talos, g1, ...: balance-opt robots lists them) or a "
                        "robot YAML file [default: atlas]")
    if pose:
        p.add_argument("--pose", help="setpoint joint angles theta_1,...,theta_n [rad], e.g. 0.2,0.4,0.3")
        p.add_argument("--y-com", type=finite,
                       help="instead of --pose: use the least-effort pose with this CoM height [m]")
    p.add_argument("--locked", action="store_true", help="use the joint-locked one-link lump of the robot in that pose")
    if pose:
        p.add_argument("--allow-infeasible", action="store_true",
                       help="simulate a setpoint outside the joint limits or linear constraints, or with its CoM "
                            "outside the Region of Trust (refused by default)")
    add_option_arguments(p)  # --horizon, --dt, ..., --fall-angle, --cop-tol: every Settings and Criteria field
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
