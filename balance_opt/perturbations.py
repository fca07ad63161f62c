"""Impulses at a chosen point of the chain, not only at the overall CoM.

An impulse ``p`` [kg m/s] along +x at a point ``r(q)`` of the chain of a robot at rest
changes its joint rates by ``dq+ = M(q)^-1 J_r,x(q)^T p`` (``J_r = dr/dq``), as the
CoM push of :meth:`balance_opt.Model.push` does with ``r`` the CoM. Here the point is
named by its height [m] above the ankle at the setpoint: the point of the chain's
centre line (joint to joint) at that height. :class:`PointPushSimulator` is a
:class:`~balance_opt.simulate.Simulator` whose pushes act there, so bounds, maps and
trajectories work for it unchanged.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from .dynamics import Model, parameter_count, symbolic
from .simulate import Simulator
from .exceptions import ModelError

__all__ = ["PushPointError", "push_point", "point_impulse", "PointPushSimulator"]


class PushPointError(ModelError):
    """A push point that is not on the chain; the message gives the reachable heights."""


@lru_cache(maxsize=None)
def _point_jacobian(n: int, signs: tuple[int, ...]) -> ca.Function:
    """(q, P, k, d) -> d(x of the point at distance d along link k)/dq (1 x n), k = 0..n-1."""
    s = symbolic(n, signs)
    d = ca.SX.sym("d")
    rows = []
    for k in range(n):
        x = s.joints[0, k] + d * ca.sin(s.phi[k])
        rows.append(ca.jacobian(x, s.q))
    k = ca.SX.sym("k")
    J = rows[0]
    for i in range(1, n):
        J = ca.if_else(k == i, rows[i], J)
    assert s.P.numel() == parameter_count(n)
    return ca.Function("point_jacobian", [s.q, s.P, k, d], [J], ["q", "P", "k", "d"], ["J_x"])


def push_point(model: Model, q, height: float) -> tuple[int, float]:
    """(link index k, distance d [m] along link k from its lower joint) of the chain's point at
    ``height`` [m] above the ankle in pose q: the lowest link whose joint-to-joint segment spans it."""
    joints = model.joint_positions(np.asarray(q, float))
    ys = joints[:, 1]
    if not np.isfinite(height) or not (0 < height <= ys.max() + 1e-12):
        raise PushPointError(f"push height {float(height):g} m is not on the chain in this pose; "
                             f"give a height in (0, {ys.max():.4f}] m")
    for k in range(model.n):
        y0, y1 = ys[k], ys[k + 1]
        if min(y0, y1) - 1e-12 <= height <= max(y0, y1) + 1e-12 and abs(y1 - y0) > 1e-12:
            frac = (height - y0) / (y1 - y0)
            return k, float(frac * model.robot.links[k].length)
    raise PushPointError(f"push height {height} m lies on no link that crosses it in this pose")


def point_impulse(model: Model, q, pushes, height: float) -> np.ndarray:
    """Joint rates [rad/s] right after impulses ``pushes`` [kg m/s] along +x at the chain's point at
    ``height`` [m] (robot at rest in pose q): shape (B, n)."""
    return np.outer(np.atleast_1d(np.asarray(pushes, float)), _unit_impulse(model, q, height))


def _unit_impulse(model: Model, q, height: float) -> np.ndarray:
    """dq+ [rad/s] of a unit impulse [kg m/s] at the chain's point at ``height``: M^-1 J_r,x^T."""
    q = np.asarray(q, float).reshape(model.n)
    k, d = push_point(model, q, height)
    J = np.asarray(_point_jacobian(model.n, model.signs)(q, model.P, k, d)).ravel()
    return np.linalg.solve(model.M(q), J)


class PointPushSimulator(Simulator):
    """A :class:`Simulator` whose pushes are impulses at the chain's point at ``height`` [m]
    above the ankle (at the setpoint) instead of at the overall CoM. Not for the joint-locked lump."""

    def __init__(self, model: Model, q_ref, strategy="lqr", settings=None, criteria=None, controller=None, *,
                 height: float):
        super().__init__(model, q_ref, strategy, settings, criteria, controller)
        self.height = float(height)
        self._unit = _unit_impulse(self.model, self.q_ref, self.height)  # the point checked once, here

    def initial_states(self, pushes) -> np.ndarray:
        """x0 = (q_ref, p dq+ of a unit impulse at the push point) for each push, shape (B, 2n)."""
        pushes = np.atleast_1d(np.asarray(pushes, dtype=float))
        return np.hstack([np.tile(self.q_ref, (len(pushes), 1)), np.outer(pushes, self._unit)])
