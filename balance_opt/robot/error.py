"""Model error: a robot whose numbers differ from a nominal one by given factors.

The plant of a simulation may differ from the model its law is designed on
(``Simulator(..., plant=perturbed(robot, mass=1.1))``, the command line's ``--plant-*`` flags): the law
(the controller's design, the strategy's CoP test and adaptation, the setpoint) uses the nominal robot,
the integrated dynamics, ground reaction and failure tests the plant robot.

:func:`perturbed` scales each field by a factor [-] (dimensionless; 1 leaves it as it is), for every
link alike (a number) or per link (a sequence of n numbers, ankle link first). Each factor scales its
field only: ``mass`` scales the link masses m_i [kg] but not their inertias J_i [kg m^2] (``inertia``
does), ``length`` the link lengths l_i [m] but not the CoM offsets l_c,i [m] along them (``com`` does,
with ``com_perp`` the perpendicular offsets [m]). ``foot`` and ``rot`` scale both edges of the support
polygon and of the Region of Trust [m] about the ankle (x = 0), ``gravity`` g [m/s^2]. The result is a
:class:`~balance_opt.robot.model.Robot` and is checked as one (a CoM pushed off its link, a RoT pushed
beyond the foot is a :class:`~balance_opt.errors.RobotError` naming the field).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence

from balance_opt.errors import RobotError
from balance_opt.robot.model import Robot

__all__ = ["perturbed", "FACTORS"]

# The factors of perturbed(): name -> what it scales (for messages and the command line's help)
FACTORS = {
    "mass": "link masses m_i [kg]",
    "inertia": "link inertias J_i about their CoM [kg m^2]",
    "length": "link lengths l_i [m]",
    "com": "CoM offsets along the links l_c,i [m]",
    "com_perp": "CoM offsets perpendicular to the links [m]",
    "foot": "support polygon edges [m]",
    "rot": "Region of Trust edges [m]",
    "gravity": "gravity g [m/s^2]",
}


def _factors(robot: Robot, name: str, value: "float | Sequence[float]") -> tuple[float, ...]:
    """One factor per link (a number repeated, or a sequence of n), each finite and > 0."""
    values = [value] * robot.n if isinstance(value, (int, float)) else list(value)
    if len(values) != robot.n:
        raise RobotError(f"perturbed {robot.name!r}: {name} needs one factor or {robot.n} (one per link), "
                         f"got {len(values)}")
    for v in values:
        _check(robot, name, v)
    return tuple(float(v) for v in values)


def _check(robot: Robot, name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise RobotError(f"perturbed {robot.name!r}: the factor {name} must be a finite number > 0 "
                         f"(1: unchanged), got {v!r}")
    return float(v)


def perturbed(robot: Robot, *, mass: "float | Sequence[float]" = 1.0, inertia: "float | Sequence[float]" = 1.0,
              length: "float | Sequence[float]" = 1.0, com: "float | Sequence[float]" = 1.0,
              com_perp: "float | Sequence[float]" = 1.0, foot: float = 1.0, rot: float = 1.0,
              gravity: float = 1.0, name: str | None = None) -> Robot:
    """The robot with its fields scaled by factors (the module docstring).

    Parameters
    ----------
    robot : Robot
        The nominal robot.
    mass, inertia, length, com, com_perp : float or sequence of float
        Factors [-] of the link masses, inertias, lengths, CoM offsets along and perpendicular to the
        links: one for every link or one per link (ankle link first).
    foot, rot : float
        Factors [-] of the support polygon's and the Region of Trust's edges (about the ankle).
    gravity : float
        Factor [-] of g.
    name : str, optional
        The new robot's name (default: the nominal name with ``" (perturbed)"``, or unchanged when
        every factor is 1).

    Returns
    -------
    Robot
        The perturbed robot (same links, joint signs, limits and constraints).

    Raises
    ------
    RobotError
        A factor that is not a finite number > 0, a per-link sequence of the wrong length, or a
        perturbed robot that is not a valid one (e.g. a CoM pushed beyond its link's length).

    Examples
    --------
    >>> from balance_opt import Robot
    >>> from balance_opt.robot.error import perturbed
    >>> heavy = perturbed(Robot.atlas(), mass=1.1, gravity=1.0)
    >>> round(heavy.total_mass / Robot.atlas().total_mass, 6), heavy.rot == Robot.atlas().rot
    (1.1, True)
    """
    n = robot.n
    per_link = {key: _factors(robot, key, value) for key, value in
                (("mass", mass), ("inertia", inertia), ("length", length), ("com", com), ("com_perp", com_perp))}
    foot_k, rot_k, g_k = _check(robot, "foot", foot), _check(robot, "rot", rot), _check(robot, "gravity", gravity)
    links = tuple(replace(link, mass=link.mass * per_link["mass"][i], inertia=link.inertia * per_link["inertia"][i],
                          length=link.length * per_link["length"][i], com=link.com * per_link["com"][i],
                          com_perp=link.com_perp * per_link["com_perp"][i])
                  for i, link in enumerate(robot.links))
    unchanged = all(v == 1.0 for vs in per_link.values() for v in vs) and foot_k == rot_k == g_k == 1.0
    label = name if name is not None else (robot.name if unchanged else f"{robot.name} (perturbed)")
    assert len(links) == n
    foot_edges = (foot_k * robot.foot[0], foot_k * robot.foot[1])
    rot_edges = (rot_k * robot.rot[0], rot_k * robot.rot[1])
    return replace(robot, links=links, foot=foot_edges, rot=rot_edges, gravity=robot.gravity * g_k, name=label)
