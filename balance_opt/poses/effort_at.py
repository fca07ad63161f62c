"""The least-effort pose with its CoM at a given point: the paper's Eq. (15) with the CoM x fixed too.

    min_q  Phi(q)^T Phi(q)   subject to   x_com(q) = x_des,  y_com(q) = y_des,
                                          lower <= q <= upper,  the robot's linear constraints,

with ``x_des`` inside the Region of Trust (at rest the CoP is the CoM's x). The least-effort
pose at a height alone is very flat in effort along the CoM x (the paper leaves that x open), so a
study can sweep the setpoint's CoM x at a fixed height with this pose. It needs n >= 2 links (one link
has a single pose per CoM point, and the point fixes its angle *and* its CoM distance).

IPOPT with exact derivatives from the seeded space-filling starts of :mod:`balance_opt.poses.optimise`; every
distinct local optimum is returned, the best first.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from balance_opt.dynamics.model import Model
from balance_opt.poses.optimise import (
    _IPOPT_QUIET,
    _OK,
    LocalOptimum,
    PoseError,
    PoseResult,
    _constraints,
    _distinct,
    _problem,
    _starts,
    _status,
    _violation,
)

__all__ = ["least_effort_pose_at"]


def _check_point(model: Model, x_com: float, y_com: float) -> None:
    for name, v in (("x_com", x_com), ("y_com", y_com)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
            raise PoseError(f"{name} must be a finite number of metres, got {v!r}")
    lo, hi = model.robot.rot
    if not lo <= x_com <= hi:
        raise PoseError(f"x_com = {x_com:g} m is outside the Region of Trust [{lo:g}, {hi:g}] m; at rest the CoP "
                        "is the CoM's x, so choose x_com inside it")
    if model.n < 2:
        raise PoseError("a CoM point fixes the only pose of a one-link robot; fix the height alone "
                        "(balance_opt.poses.optimise.optimise_pose) or use a robot of two or more links")


def least_effort_pose_at(model: Model, x_com: float, y_com: float, *, starts: int = 16,
                         seed: int = 0) -> PoseResult:
    """The least-effort pose [rad] of ``model`` with its CoM at (``x_com``, ``y_com``) [m] (module
    docstring), as a :class:`~balance_opt.poses.optimise.PoseResult` with criterion ``"effort_at_x"``;
    a :class:`~balance_opt.poses.optimise.PoseError` where the point is not reachable within the limits."""
    _check_point(model, x_com, y_com)
    if not isinstance(starts, int) or starts < 1:
        raise PoseError(f"starts must be a whole number >= 1, got {starts!r}")
    t0 = time.perf_counter()
    pb = _problem(model)
    g, lbg, ubg = _constraints(pb, float(y_com))
    g = ca.vertcat(g, pb.com[0] - float(x_com))
    solver = ca.nlpsol("effort_at_x", "ipopt", {"x": pb.q, "f": pb.effort, "g": g},
                       _IPOPT_QUIET | {"ipopt.tol": 1e-12, "ipopt.constr_viol_tol": 1e-10})
    optima, failed = [], []
    for i, x0 in enumerate(_starts(pb.lower, pb.upper, starts, seed)):
        sol = solver(x0=x0, lbx=pb.lower, ubx=pb.upper, lbg=[*lbg, 0.0], ubg=[*ubg, 0.0])
        status, iters = _status(solver)
        q = np.asarray(sol["x"]).ravel()
        x_off = abs(float(model.com(q)[0]) - x_com)
        if status in _OK and max(_violation(model, pb, q, y_com), x_off) < 1e-8:
            optima.append(LocalOptimum(tuple(q), tuple(model.com(q)), float(model.effort(q)), status, iters,
                                       float(sol["f"])))
        else:
            failed.append(f"start {i} {np.round(x0, 4).tolist()}: {status}")
    if not optima:
        raise PoseError(f"no start of {starts} reached a feasible pose with its CoM at ({x_com:g}, {y_com:g}) m "
                        f"({'; '.join(failed[:3])}); the point may be out of reach within the joint limits")
    optima = _distinct(optima)
    best = optima[0]
    return PoseResult("effort_at_x", None, float(y_com), np.array(best.q), best.com, best.effort, best.status,
                      best.iterations, tuple(optima), tuple(failed), time.perf_counter() - t0)
