"""The robot commands: ``balance-opt robots`` lists the robots a name reaches (``--robot talos``, ``robot:
talos`` in a study); ``balance-opt robot from-urdf`` writes the sagittal chain of a URDF humanoid as robot YAML."""

from __future__ import annotations

import argparse

from balance_opt.cli.common import emit, finite
from balance_opt.errors import UsageError

__all__ = ["add_commands", "cmd_robots", "cmd_robot_from_urdf", "robot_entry", "source_summary", "upright_com_height"]


def upright_com_height(robot) -> float:
    """The height of a robot's overall CoM above the ankle when it stands fully upright (q = 0).

    Parameters
    ----------
    robot : balance_opt.robot.model.Robot
        The robot.

    Returns
    -------
    float
        ``sum_i m_i (l_1 + ... + l_{i-1} + lc_i) / M`` [m]: every link vertical, the CoM offsets
        across the links (``com_perp``) moving it along x only.
    """
    base, moment = 0.0, 0.0
    for link in robot.links:
        moment += link.mass * (base + link.com)
        base += link.length
    return moment / robot.total_mass


def source_summary(name: str, source) -> str:
    """Where a shipped robot's numbers come from, in one line.

    Parameters
    ----------
    name : str
        The shipped robot's name (its file ``balance_opt/robots/NAME.yaml``).
    source : mapping or None
        The robot's ``source:`` mapping (a converted URDF: ``urdf``, ``package``; a person: ``table``).

    Returns
    -------
    str
        The URDF and its package, the anthropometric table, or else the first line of the file's leading
        comment.
    """
    from balance_opt.robot import shipped

    if isinstance(source, dict) and source.get("urdf"):
        return f"{source['urdf']}" + (f" ({source['package']})" if source.get("package") else "")
    if isinstance(source, dict) and source.get("table"):
        return str(source["table"])
    head = shipped.header(name)
    return head.splitlines()[0].rstrip(".") if head else ""


def robot_entry(name: str) -> dict:
    """One shipped robot as data: what ``balance-opt robots --json`` prints for it.

    Parameters
    ----------
    name : str
        The shipped robot's name (one of :func:`balance_opt.robot.model.Robot.names`).

    Returns
    -------
    dict
        ``name`` (what ``--robot`` takes), ``robot`` (the robot's own name), ``file`` (inside the package),
        ``links`` (their number), ``link_names``, ``mass`` [kg], ``upright_com_height`` [m], ``foot`` and
        ``rot`` [m], ``source`` (one line) and ``provenance`` (the file's ``source:`` mapping, or None).
    """
    from balance_opt.robot import shipped
    from balance_opt.robot.model import Robot

    robot = Robot.load(name)
    return {"name": name, "robot": robot.name, "file": shipped.location(name), "links": robot.n,
            "link_names": [link.name for link in robot.links], "mass": round(robot.total_mass, 6),
            "upright_com_height": round(upright_com_height(robot), 6), "foot": list(robot.foot),
            "rot": list(robot.rot), "source": source_summary(name, robot.source), "provenance": robot.source}


def cmd_robots(args: argparse.Namespace) -> None:
    """Print the shipped robots: the name ``--robot`` takes, the links, the mass, the source.

    Parameters
    ----------
    args : argparse.Namespace
        The flags of :func:`add_commands`' ``robots``: ``json`` (bool).
    """
    from balance_opt.robot.model import Robot

    entries = [robot_entry(name) for name in Robot.names()]
    width = max(len(e["name"]) for e in entries) + 2
    lines = ["shipped robots (--robot NAME on the command line, robot: NAME in a study; the files are "
             "balance_opt/robots/NAME.yaml):",
             f"  {'name':{width}s}{'links':32s}{'mass [kg]':>10s}{'CoM [m]':>9s}  source"]
    for e in entries:
        links = f"{e['links']}: {', '.join(e['link_names'])}"
        lines.append(f"  {e['name']:{width}s}{links:32s}{e['mass']:10.3f}{e['upright_com_height']:9.3f}  {e['source']}")
    lines.append("CoM: the upright CoM's height above the ankle; a robot of your own: --robot path/to/robot.yaml")
    emit(args, {"robots": entries}, "\n".join(lines))


def cmd_robot_from_urdf(args) -> None:
    """Convert a URDF's sagittal chain to a robot YAML file (Pinocchio; see balance_opt.urdf.convert).

    Parameters
    ----------
    args : argparse.Namespace
        The flags of :func:`add_commands`' ``robot from-urdf`` (``json``: print the robot written, its
        Pinocchio check and the file as one JSON object).
    """
    import shlex
    from pathlib import Path

    import yaml

    from balance_opt._util.limits import MAX_SAMPLES
    from balance_opt.robot.model import LinearConstraint
    from balance_opt.urdf.check import check_against_pinocchio
    from balance_opt.urdf.convert import robot_from_urdf

    if not 1 <= args.samples <= MAX_SAMPLES:
        raise UsageError(f"--samples must be a whole number from 1 to {MAX_SAMPLES:,}, got {args.samples}")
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
    constraints: tuple[LinearConstraint, ...] = ()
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
              f"# balance-opt robot from-urdf (Pinocchio {robot.source['pinocchio']}); 'source' records the joints, "
              f"the\n"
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
    payload = {"output": str(out), "name": robot.name, "links": robot.n, "mass": robot.total_mass,
               "pinocchio_check": robot.source["pinocchio_check"], "robot": robot.to_dict()}
    emit(args, payload, "\n".join(lines))


def add_commands(sub) -> None:
    """Add the commands ``robots`` and ``robot from-urdf`` to the subcommands ``sub`` of ``balance-opt``.

    Parameters
    ----------
    sub : argparse subparsers action
        The subcommands of ``balance-opt``.
    """
    p = sub.add_parser("robots", help="the shipped robots by name (--robot NAME), with their links and source",
                       description="List the robots that ship with balance-opt: the name --robot and a study's "
                                   "robot: key take, the links, the moving mass [kg], the upright CoM height [m] "
                                   "and where the numbers come from.")
    p.add_argument("--json", action="store_true", help="print one JSON object {robots: [...]}")
    p.set_defaults(func=cmd_robots)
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
    p.add_argument("--json", action="store_true", help="print one JSON object: the file written, the robot (masses "
                                                       "[kg], lengths [m], inertias [kg m^2], limits [rad]) and "
                                                       "its check against Pinocchio")
    p.set_defaults(func=cmd_robot_from_urdf)
