"""Is a setpoint a standing pose the robot description allows?

A setpoint ``q_ref`` [rad] is *feasible* when

* every joint is within its limits, ``lower_i <= theta_i <= upper_i`` (:class:`~balance_opt.robot.model.Link`);
* every linear constraint holds, ``coeffs . q >= min`` (:class:`~balance_opt.robot.model.LinearConstraint`;
  for the paper's Atlas the torso constraint theta_1 - theta_2 + theta_3 >= 0 of Eq. (15));
* the overall CoM lies above the Region of Trust, ``rot[0] <= x_com <= rot[1]`` [m] (at rest the
  CoP equals x_com, so outside it the default law starts outside the RoT before any push).

Each test allows ``tol`` (default :data:`SETPOINT_TOL`, in rad or m): the pose optimiser
accepts a pose whose largest violation is below 1e-8, so a pose it puts on a limit passes.
The simulator, the bounds and the CLI refuse an infeasible setpoint with
:class:`InfeasibleSetpoint` unless called with ``allow_infeasible=True``
(``--allow-infeasible``).
"""

from __future__ import annotations

import numpy as np

from balance_opt.errors import InfeasibleSetpoint

__all__ = ["SETPOINT_TOL", "setpoint_violations", "check_setpoint"]

SETPOINT_TOL = 1e-8  # [rad] or [m]: the optimiser's own acceptance of a feasible pose


def setpoint_violations(model, q, tol: float = SETPOINT_TOL) -> list[str]:
    """One line per violated limit of setpoint ``q`` [rad] of ``model`` (a
    :class:`~balance_opt.dynamics.model.Model`), naming the joint or constraint, the value and the limit;
    empty when the setpoint is feasible."""
    robot = model.robot
    q = np.asarray(q, dtype=float).reshape(robot.n)
    out: list[str] = []
    # positions in the robot's lists count from 0 (links[0], constraints[0]), as the robot file's messages and
    # the sweep keys do; the joint angles keep the paper's symbols theta_1 ... theta_n
    for i, (link, v) in enumerate(zip(robot.links, q)):
        name = f"links[{i}]" + (f" ({link.name})" if link.name else "")
        if v < link.lower - tol:
            out.append(f"{name}: theta_{i + 1} = {v:.6g} rad is below its lower limit {link.lower:.6g} rad")
        elif v > link.upper + tol:
            out.append(f"{name}: theta_{i + 1} = {v:.6g} rad is above its upper limit {link.upper:.6g} rad")
    for j, con in enumerate(robot.constraints):
        value = float(np.dot(con.coeffs, q))
        if value < con.min - tol:
            terms = " ".join(f"{'-' if c < 0 else '+'} {abs(c):g}*theta_{k}" if abs(c) != 1
                             else f"{'-' if c < 0 else '+'} theta_{k}"
                             for k, c in enumerate(con.coeffs, start=1) if c)
            terms = terms[2:] if terms.startswith("+ ") else "-" + terms[2:]
            out.append(f"constraints[{j}]: {terms} = {value:.6g} rad violates >= {con.min:g} rad")
    x = float(model.com(q)[0])
    lo, hi = robot.rot
    if not lo - tol <= x <= hi + tol:
        out.append(f"CoM: x_com = {x:.6g} m lies outside the Region of Trust [{lo:g}, {hi:g}] m")
    return out


def check_setpoint(model, q, tol: float = SETPOINT_TOL) -> None:
    """Raise :class:`InfeasibleSetpoint` naming every violated limit of setpoint ``q``."""
    bad = setpoint_violations(model, q, tol)
    if bad:
        raise InfeasibleSetpoint(
            f"setpoint {np.round(np.asarray(q, dtype=float), 6).tolist()} rad of robot {model.robot.name!r} is not "
            f"feasible: {'; '.join(bad)} (pass allow_infeasible=True, or --allow-infeasible, to simulate it anyway)"
        )
