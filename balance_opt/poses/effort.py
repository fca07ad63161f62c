"""The least-effort pose (the paper's Eq. (15)), at a CoM height, or with its CoM at a given point.

    min_q  Phi(q)^T Phi(q)   subject to   y_com(q) = y_des,  lower <= q <= upper,
                                          the robot's linear constraints,  x_com(q) in the RoT,

and, with ``x_com`` given, ``x_com(q) = x_des`` too (``x_des`` inside the Region of Trust: at rest
the CoP is the CoM's x). The least-effort pose at a height alone is very flat in effort along the
CoM x (the paper leaves that x open), so a study can sweep the setpoint's CoM x at a fixed height
with the second. A CoM point needs n >= 2 links (one link has a single pose per CoM point, and the
point fixes its angle *and* its CoM distance).

IPOPT with exact derivatives from the seeded space-filling starts of
:func:`balance_opt.poses.problem.sobol_starts` (:func:`balance_opt.poses.problem.multistart`); every
distinct local optimum is returned, the best first. A Ctrl-C or SIGTERM during a solve ends the
multistart with KeyboardInterrupt (:func:`balance_opt.poses.problem.ipopt_solver`): an interrupted
start is never recorded as a failed one.
"""

from __future__ import annotations

import time
from typing import Callable

import casadi as ca
import numpy as np

from balance_opt.dynamics.model import Model
from balance_opt.errors import PoseError
from balance_opt.options import finite_number
from balance_opt.poses.problem import (
    SOLVED,
    LocalOptimum,
    PoseResult,
    distinct_optima,
    ipopt_solver,
    multistart,
    pose_constraints,
    pose_problem,
    sobol_starts,
    violation,
)

__all__ = ["least_effort_pose", "least_effort_pose_at"]

FEASIBLE_TOL = 1e-8  # [m or rad] the largest constraint violation of a local optimum kept


def least_effort_pose(model: Model, y_com: float, x_com: float | None = None, *, starts: int = 16, seed: int = 0,
                      progress: Callable[[str], None] | None = None) -> PoseResult:
    """The least-effort pose of ``model`` at CoM height ``y_com`` [m] (module docstring).

    Parameters
    ----------
    model : Model
    y_com : float
        The CoM height [m].
    x_com : float, optional
        The CoM x [m] too (None: free within the Region of Trust). The inputs are not checked
        here (see :func:`balance_opt.poses.problem.check_height` and :func:`least_effort_pose_at`).
    starts, seed : int
        The multistart: ``starts`` seeded space-filling starts in the joint box.
    progress : callable, optional
        Called with a line per start.

    Returns
    -------
    PoseResult
        Criterion ``"effort"`` (``"effort_at_x"`` with x_com); ``optima`` every distinct
        local optimum, best first; ``failed_starts`` the starts IPOPT did not solve feasibly.

    Raises
    ------
    PoseError
        Where no start reached a feasible pose.
    """
    t0 = time.perf_counter()
    pb = pose_problem(model)
    g, lbg, ubg = pose_constraints(pb, y_com)
    criterion = "effort" if x_com is None else "effort_at_x"
    if x_com is not None:  # the one more constraint: x_com(q) = x_des
        g = ca.vertcat(g, pb.com[0] - float(x_com))
        lbg, ubg = [*lbg, 0.0], [*ubg, 0.0]
    solver = ipopt_solver(criterion, {"x": pb.q, "f": pb.effort, "g": g},
                          {"ipopt.tol": 1e-12, "ipopt.constr_viol_tol": 1e-10})

    def feasible(q) -> bool:
        off = violation(model, pb, q, y_com)
        if x_com is not None:
            off = max(off, abs(float(model.com(q)[0]) - x_com))
        return off < FEASIBLE_TOL

    optima, failed = [], []
    for s in multistart(solver, sobol_starts(pb.lower, pb.upper, starts, seed), feasible,
                        lbx=pb.lower, ubx=pb.upper, lbg=lbg, ubg=ubg):
        if s.ok:
            optima.append(LocalOptimum(tuple(s.q), tuple(model.com(s.q)), float(model.effort(s.q)), s.status,
                                       s.iterations, s.objective))
        else:
            failed.append(f"start {s.index} {np.round(s.x0, 4).tolist()}: {s.status}")
        if progress:
            progress(f"start {s.index + 1}/{starts}: {s.status}, {s.iterations} iterations"
                     + (f", effort {s.objective:.1f}" if s.status in SOLVED else ""))
    if not optima:
        where = (f"a feasible least-effort pose at y = {y_com:g} m" if x_com is None
                 else f"a feasible pose with its CoM at ({x_com:g}, {y_com:g}) m")
        hint = "try more starts" if x_com is None else "the point may be out of reach within the joint limits"
        raise PoseError(f"no start of {starts} reached {where} ({'; '.join(failed[:3])}); {hint}")
    optima = distinct_optima(optima)
    best = optima[0]
    return PoseResult(criterion, None, y_com, np.array(best.q), best.com, best.effort, best.status, best.iterations,
                      tuple(optima), tuple(failed), time.perf_counter() - t0)


def _check_point(model: Model, x_com: float, y_com: float) -> None:
    for name, v in (("x_com", x_com), ("y_com", y_com)):
        try:
            finite_number(v)
        except ValueError:
            raise PoseError(f"{name} must be a finite number of metres, got {v!r}") from None
    lo, hi = model.robot.rot
    if not lo <= x_com <= hi:
        raise PoseError(f"x_com = {x_com:g} m is outside the Region of Trust [{lo:g}, {hi:g}] m; at rest the CoP "
                        "is the CoM's x, so choose x_com inside it")
    if model.n < 2:
        raise PoseError("a CoM point fixes the only pose of a one-link robot; fix the height alone "
                        "(balance_opt.poses.optimise.optimise_pose) or use a robot of two or more links")


def least_effort_pose_at(model: Model, x_com: float, y_com: float, *, starts: int = 16,
                         seed: int = 0) -> PoseResult:
    """The least-effort pose [rad] of ``model`` with its CoM at (``x_com``, ``y_com``) [m]: the inputs
    checked, then :func:`least_effort_pose` with ``x_com``.

    Returns
    -------
    PoseResult
        Criterion ``"effort_at_x"``.

    Raises
    ------
    PoseError
        Where a coordinate is not a finite number, x_com lies outside the Region of Trust, the robot
        has one link, ``starts`` is not a whole number >= 1, or the point is not reachable within the
        limits.
    """
    _check_point(model, x_com, y_com)
    if not isinstance(starts, int) or starts < 1:
        raise PoseError(f"starts must be a whole number >= 1, got {starts!r}")
    return least_effort_pose(model, float(y_com), x_com, starts=starts, seed=seed)
