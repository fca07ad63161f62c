"""Labels in words: the vocabulary's symbols as matplotlib mathtext, and the quantity and unit of every
study key that a sweep or a map axis can vary (shared by the figures and the tables' descriptor; no
plotting library is imported here)."""

from __future__ import annotations

import re

__all__ = ["mathtext", "math_parts", "quantity", "plain_unit", "QUANTITIES"]

# Plain-text symbols as they appear in labels (the reasons table, option names) and their mathtext;
# the longer patterns first, so that a symbol is replaced once.
_MATH = ((r"\|f_x\| > mu f_y", r"$|f_x| > \\mu f_y$"), (r"\bp_max\b", r"$p_\\max$"), (r"\balpha\b", r"$\\alpha$"),
         (r"\bmu\b", r"$\\mu$"), (r"\by_CoM\b", r"$y_\\mathrm{CoM}$"), (r"\bx_CoM\b", r"$x_\\mathrm{CoM}$"),
         (r"\bq_ref\b", r"$q_\\mathrm{ref}$"), (r"\bf_y\b", r"$f_y$"), (r"\bf_x\b", r"$f_x$"),
         (r"\bp\+", r"$p^+$"), (r"\bp-(?=\W|$)", r"$p^-$"))
_IN_MATH = re.compile(r"(\$[^$]*\$)")


def mathtext(text: str) -> str:
    """``text`` with the plain-text symbols of the vocabulary (``f_y``, ``mu``, ``alpha``, ``p_max``,
    ``y_CoM``, ...) written as matplotlib mathtext, and any other underscore as a space.

    Parameters
    ----------
    text : str
        A label in words, e.g. a reason's label from :mod:`balance_opt.reasons`.

    Returns
    -------
    str
        The label as a figure draws it: ``"foot lifted off (f_y = 0)"`` gives
        ``"foot lifted off ($f_y$ = 0)"``; text already holding ``$`` is returned as it is.
    """
    if "$" in text:
        return text
    for pattern, tex in _MATH:  # each replacement only outside the math written so far
        text = "".join(part if part.startswith("$") else re.sub(pattern, tex, part) for part in _IN_MATH.split(text))
    return "".join(part if part.startswith("$") else part.replace("_", " ") for part in _IN_MATH.split(text))


# A swept key -> (the quantity in words, its unit; "" for a choice without a unit).
QUANTITIES = {
    "robot.rot[0]": ("Region of Trust, heel edge", "m"), "robot.rot[1]": ("Region of Trust, toe edge", "m"),
    "robot.foot[0]": ("foot, heel edge", "m"), "robot.foot[1]": ("foot, toe edge", "m"),
    "robot.gravity": ("gravity $g$", "m/s$^2$"),
    "criteria.torque_limit": ("torque limit", "N m"),
    "criteria.torque_limit_action": ("action at the torque limit", ""),
    "criteria.mu": (r"friction coefficient $\mu$", "-"), "criteria.fall_angle": ("fall angle", "rad"),
    "criteria.q_tol": (r"settling test $|q - q_\mathrm{ref}|$ tolerance", "rad"),
    "criteria.dq_tol": (r"settling test $|\dot q|$ tolerance", "rad/s"),
    "criteria.window": ("settling window", "s"), "criteria.cop_tol": ("CoP tolerance at a RoT edge", "m"),
    "criteria.success": ("success test", ""), "criteria.lift_off": ("lift-off is a failure", ""),
    "criteria.cop_in_rot": ("strategies held to the RoT", ""),
    "simulation.horizon": ("horizon", "s"), "simulation.dt": ("RK4 step", "s"), "simulation.delay": ("delay", "s"),
    "simulation.control_period": ("control period", "s"),
    "perturbation.height": ("push point height above the ankle", "m"),
    "perturbation.offset": ("push point along its link from the lower joint", "m"),
    "perturbation.direction": ("push direction from $+x$ toward $+y$", "rad"),
    "perturbation.duration": ("pulse duration", "s"), "perturbation.link": ("pushed link", ""),
    "perturbation.kind": ("push kind", ""),
    "lqr.coordinates": ("coordinates of the LQR weights", ""), "lqr.Q": ("LQR state weights $Q$", "-"),
    "lqr.R": ("LQR torque weights $R$", "-"),
    "bounds.tol": ("bisection tolerance", "kg m/s"), "bounds.p_max": (r"search cap $p_\max$", "kg m/s"),
    "heights": (r"CoM height $y_\mathrm{CoM}$", "m"),
}
_LINK_FIELDS = {"mass": ("mass", "kg"), "length": ("length", "m"), "com": ("CoM distance from its lower joint", "m"),
                "lc": ("CoM distance from its lower joint", "m"), "inertia": ("inertia about its CoM", "kg m$^2$")}
_POSE_FIELDS = {"x_com": ("CoM $x$ of the pose", "m"), "y_com": (r"CoM height $y_\mathrm{CoM}$ of the pose", "m")}


def quantity(key: str) -> tuple[str, str]:
    """The quantity a swept study key stands for, in words, and its unit.

    Parameters
    ----------
    key : str
        A ``sweep:`` key path, e.g. ``robot.rot[1]``, ``criteria.mu`` or ``robot.links[0].mass``.

    Returns
    -------
    (str, str)
        The quantity (mathtext where it holds a symbol) and its unit (``"-"`` for a number
        without one, ``""`` for a choice such as ``fail``/``saturate``); a key this table does not
        know gives its last part in words and the unit ``""``.
    """
    if key in QUANTITIES:
        return QUANTITIES[key]
    m = re.fullmatch(r"robot\.links\[(\d+)\]\.(\w+)", key)
    if m and m.group(2) in _LINK_FIELDS:
        what, unit = _LINK_FIELDS[m.group(2)]
        return f"link {int(m.group(1))} {what}", unit
    m = re.fullmatch(r"poses\[(\d+)\]\.(\w+)", key)
    if m and m.group(2) in _POSE_FIELDS:
        return _POSE_FIELDS[m.group(2)]
    last = re.sub(r"\[(\d+)\]", r" \1", key.rsplit(".", 1)[-1])
    return mathtext(last), ""


def plain_unit(unit: str) -> str:
    """A unit as plain text, its mathtext removed: ``m/s$^2$`` gives ``m/s^2``, ``kg m$^2$`` ``kg m^2``.

    Parameters
    ----------
    unit : str
        A unit of :func:`quantity` (``"-"`` for a number without one, ``""`` for a choice).

    Returns
    -------
    str
    """
    return unit.replace("$", "")


def math_parts(text: str) -> list[str]:
    """``text`` cut into its mathtext spans (``$...$``, kept whole) and the plain text between them.

    Parameters
    ----------
    text : str

    Returns
    -------
    list of str
        The parts in order; joined, they give ``text``.
    """
    return _IN_MATH.split(text)
