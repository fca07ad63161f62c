"""Impulses at a chosen point of the chain, not only at the overall CoM.

An impulse ``p`` [kg m/s] along +x at a point ``r(q)`` of the chain of a robot at rest
changes its joint rates by ``dq+ = M(q)^-1 J_r,x(q)^T p`` (``J_r = dr/dq``), as the
CoM push of :meth:`balance_opt.Model.push` does with ``r`` the CoM. Here the point is
named by its height [m] above the ankle at the setpoint: the point of the chain's
centre line (joint to joint) at that height. :class:`PointPushSimulator` is a
:class:`~balance_opt.sim.simulator.Simulator` whose pushes act there, so bounds, maps and
trajectories work for it unchanged. (Any :class:`~balance_opt.options.Push`, a point given
by a link and an offset, a direction or a force pulse, is ``Simulator(..., push=...)``;
see :mod:`balance_opt.sim.pushes`.)
"""

from __future__ import annotations

import numpy as np

from balance_opt.dynamics.model import Model
from balance_opt.options import Push
from balance_opt.sim.pushes import push_point, unit_impulse
from balance_opt.sim.simulator import Simulator

__all__ = ["push_point", "point_impulse", "PointPushSimulator"]


def point_impulse(model: Model, q, pushes, height: float) -> np.ndarray:
    """Joint rates [rad/s] right after impulses ``pushes`` [kg m/s] along +x at the chain's point at
    ``height`` [m] (robot at rest in pose q): shape (B, n)."""
    return np.outer(np.atleast_1d(np.asarray(pushes, float)), _unit_impulse(model, q, height))


def _unit_impulse(model: Model, q, height: float) -> np.ndarray:
    """dq+ [rad/s] of a unit impulse [kg m/s] at the chain's point at ``height``: M^-1 J_r,x^T."""
    return unit_impulse(model, q, Push(height=float(height)))


class PointPushSimulator(Simulator):
    """A :class:`Simulator` whose pushes are impulses at the chain's point at ``height`` [m]
    above the ankle (at the setpoint) instead of at the overall CoM. Not for the joint-locked lump.
    The same as ``Simulator(..., push=Push(height=height))``."""

    def __init__(self, model: Model, q_ref, strategy="lqr", settings=None, criteria=None, controller=None, *,
                 height: float):
        if not np.isfinite(height):
            push_point(model, q_ref, height)  # the message naming the reachable heights
        super().__init__(model, q_ref, strategy, settings, criteria, controller, push=Push(height=float(height)))
        self.height = float(height)
