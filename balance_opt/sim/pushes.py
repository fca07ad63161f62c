"""Where and how a push acts: the initial state or the pulse parameters of a :class:`~balance_opt.options.Push`.

An impulse ``p`` [kg m/s] along the unit vector ``u = (cos beta, sin beta)`` at a point ``r(q)`` of the
chain of a robot at rest changes its joint rates by ``dq+ = M(q)^-1 J_r(q)^T u p`` (``J_r = dr/dq``;
with ``r`` the overall CoM and beta = 0 this is :meth:`balance_opt.Model.push`, the paper's push).
A pulse applies the force ``(p / T) u`` [N] at that point during ``[0, T)`` (T the duration) inside the
rollout (:mod:`balance_opt.sim.plant`): the robot starts at rest and ``p`` is the pulse's impulse.

The point is the CoM, the chain's centre-line point at a height [m] above the ankle in the setpoint
(the lowest link whose joint-to-joint segment spans it), or a distance along a named link.
"""

from __future__ import annotations

import math

import numpy as np

from balance_opt.dynamics.model import Model
from balance_opt.errors import ConfigError, PushPointError
from balance_opt.options import Push, Settings
from balance_opt.sim.plant import point_function

__all__ = ["push_point", "point_of", "unit_impulse", "pulse_parameters", "pulse_kind"]


def push_point(model: Model, q, height: float) -> tuple[int, float]:
    """(link index k, distance d [m] along link k from its lower joint) of the chain's point at
    ``height`` [m] above the ankle in pose q: the lowest link whose joint-to-joint segment spans it."""
    joints = model.joint_positions(np.asarray(q, float))
    ys = joints[:, 1]
    if not np.isfinite(height) or not (0 < height <= ys.max() + 1e-12):
        lump = " (a one-link or joint-locked model is one link from the ankle to its CoM)" if model.n == 1 else ""
        raise PushPointError(f"push height {float(height):g} m is not on the chain in this pose{lump}; "
                             f"give a height in (0, {ys.max():.4f}] m")
    for k in range(model.n):
        y0, y1 = ys[k], ys[k + 1]
        if min(y0, y1) - 1e-12 <= height <= max(y0, y1) + 1e-12 and abs(y1 - y0) > 1e-12:
            frac = (height - y0) / (y1 - y0)
            return k, float(frac * model.robot.links[k].length)
    raise PushPointError(f"push height {height} m lies on no link that crosses it in this pose")


def point_of(model: Model, q, push: Push) -> tuple[int, float] | None:
    """(link index k, 0-based; distance d [m] along it) of a push's point, None for the CoM."""
    if push.at_com:
        return None
    if push.height is not None:
        return push_point(model, q, push.height)
    assert push.link is not None  # neither the CoM nor a height: Push makes it a link (and offset)
    k = push.link - 1
    if k >= model.n:
        raise PushPointError(f"push link {push.link} does not exist: the robot has links 1..{model.n}")
    length = model.robot.links[k].length
    if push.offset > length + 1e-12:
        raise PushPointError(f"push offset {push.offset:g} m is beyond link {push.link}'s length {length:g} m")
    return k, float(push.offset)


def _direction(push: Push) -> np.ndarray:
    return np.array([math.cos(push.direction), math.sin(push.direction)])


def unit_impulse(model: Model, q, push: Push) -> np.ndarray:
    """dq+ [rad/s] of a unit impulse [kg m/s] of ``push`` (its point and direction), robot at rest in q:
    ``M^-1 J_r^T u``."""
    q = np.asarray(q, float).reshape(model.n)
    where = point_of(model, q, push)
    if where is None:
        J = model.com_jacobian(q)
    else:
        J = np.asarray(point_function(model.n, model.signs)(q, model.P, *where)[1])
    return np.linalg.solve(model.M(q), J.T @ _direction(push))


def pulse_kind(push: Push) -> str:
    """The rollout's pulse structure (:class:`~balance_opt.sim.plant.Physics`): off, com or point."""
    if push.kind != "pulse":
        return "off"
    return "com" if push.at_com else "point"


def pulse_parameters(model: Model, q, push: Push, settings: Settings) -> dict:
    """The call-time parameters of a pulse (``pulse_T``, ``pulse_u`` and at a point ``pulse_k``,
    ``pulse_d``); a pulse longer than the horizon is a :class:`ConfigError`."""
    assert push.duration is not None, "pulse parameters of an impulse"  # Push gives every pulse its duration
    if push.duration > settings.horizon:
        raise ConfigError(f"the pulse lasts {push.duration:g} s, longer than the horizon {settings.horizon:g} s; "
                          "shorten the pulse or lengthen the horizon")
    out = {"pulse_T": push.duration, "pulse_u": _direction(push)}
    where = point_of(model, q, push)
    if where is not None:
        out |= {"pulse_k": where[0], "pulse_d": where[1]}
    return out
