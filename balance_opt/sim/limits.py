"""The physical limits of a simulation (torques, friction, joints, delay) as the rollout takes them.

Each limit is an option, off by default (:class:`~balance_opt.options.Criteria`: ``torque_limit``,
``torque_limit_action``, ``mu``, ``joint_limits``; :class:`~balance_opt.options.Settings`: ``delay``).
What each does, for every strategy alike (no built-in strategy adapts within the limits):

* ``torque_limit`` with ``torque_limit_action="fail"``: the run fails (``torque_limit``) at the first
  step whose torques, as the strategy gives them (LQR: the default law; ATR, UTR, MNP: the adapted
  torques while adapting), exceed a joint's limit; with ``"saturate"`` the plant clips each torque to
  its limit and the dynamics decide (the CoP, ground reaction and criteria are those of the clipped
  torques; a strategy's adaptation is computed as without limits and then clipped).
  A limit below the steady-state torque ``|Phi_i(q_ref)|`` of the setpoint is refused.
* ``mu``: the run fails (``slip``) at the first step with ``|f_x| > mu f_y``.
* ``joint_limits``: the run fails (``joint_limit``) at the first step with a joint outside the
  robot's ``[lower, upper]`` (:class:`~balance_opt.robot.model.Link`).
* ``delay`` [s]: the law acts on the state ``delay`` old, its torques held over each RK4 step.

``mu`` and ``lift_off`` see the ground reaction of every RK4 step, not that of an impulsive push
itself: the impulse's own (impulsive) ground reaction is not checked. For a forward impulse at the CoM of
a forward-leaning pose it is a downward pull (about 0.053 p at Atlas's least-effort pose at 0.76 m);
a force pulse (:class:`~balance_opt.options.Push`) exposes it to both criteria.
"""

from __future__ import annotations

import numpy as np

from balance_opt.errors import ConfigError
from balance_opt.options import Criteria, Push, Settings
from balance_opt.sim.plant import Physics
from balance_opt.sim.pushes import pulse_kind

__all__ = ["physics_of", "limit_parameters", "check_torque_limits"]


def physics_of(settings: Settings, criteria: Criteria, push: Push | None = None, *, plant: bool = False,
               noise: bool = False) -> Physics:
    """The rollout's compile-time structure for these options (the paper's model where all are off);
    ``plant``, ``noise``: a plant other than the law's model, measurement noise (model error)."""
    return Physics(
        torque="off" if criteria.torque_limit is None else criteria.torque_limit_action,
        slip=criteria.mu is not None,
        joints=criteria.joint_limits,
        delay=settings.delay_steps,
        pulse="off" if push is None else pulse_kind(push),
        seen=push is not None and push.law_sees_force,
        plant=plant,
        noise=noise,
    )


def check_torque_limits(limits, tau_ref, joint_names=None) -> np.ndarray:
    """The torque limits [N m] as an array, refused (:class:`ConfigError`) when their number is not the
    robot's joints' or one is below the setpoint's steady-state torque ``|tau_ref|``."""
    tau_ref = np.asarray(tau_ref, dtype=float)
    n = tau_ref.size
    limits = np.array([np.inf if v is None else v for v in limits], dtype=float)
    if limits.size != n:
        raise ConfigError(f"torque_limit has {limits.size} values but the model has {n} "
                          f"joint{'s' if n != 1 else ''}; give one per joint (inf: unlimited)")
    for i in range(n):
        if limits[i] < abs(tau_ref[i]):
            name = f" ({joint_names[i]})" if joint_names else ""
            raise ConfigError(f"torque_limit[{i}]{name} is {limits[i]:g} N m, below the "
                              f"{abs(tau_ref[i]):.4g} N m it needs to hold the setpoint; raise it or choose "
                              "another pose")
    return limits


def limit_parameters(model, tau_ref, criteria: Criteria, locked_from: int = 0) -> dict:
    """The call-time parameters of the limits that are on (:func:`~balance_opt.sim.rollout.theta_fields`).
    For the joint-locked lump of an n-link chain (``locked_from = n``) the torque limits may be the
    chain's n: the lump's only joint is the ankle, limited by the first."""
    out: dict[str, np.ndarray | float] = {}
    if criteria.torque_limit is not None:
        names = [link.name for link in model.robot.links]
        limits = criteria.torque_limit
        if locked_from and len(limits) == locked_from:
            limits = limits[:1]
        out["tau_max"] = check_torque_limits(limits, tau_ref, names)
    if criteria.mu is not None:
        out["mu"] = criteria.mu
    if criteria.joint_limits:
        out["q_min"] = np.asarray(model.robot.lower, dtype=float)
        out["q_max"] = np.asarray(model.robot.upper, dtype=float)
    return out
