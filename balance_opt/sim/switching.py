"""The CoP switching law of the paper's Fig. 3, shared by every strategy, as CasADi expressions.

At every evaluation the default torques ``tau_d = tau_ref - K (x - x_ref)`` and their CoP
``xi_d`` are computed (Eq. 3, from :mod:`balance_opt.dynamics.model`' CoP moment over the affine
``f_y``). Inside the Region of Trust ``[lo, hi]`` they are applied; outside, the strategy's
:meth:`~balance_opt.sim.strategies.Strategy.adapt` gives torques that put the CoP on the violated
edge. Where ``f_y,d <= 0`` the default CoP is taken to lie beyond the edge the CoP moment points
to (see :mod:`balance_opt.sim.strategies`). ``mode`` is +1 while the toe edge ``hi`` is enforced,
-1 for the heel edge ``lo``, 0 while the default law acts.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from balance_opt.dynamics.model import parameter_count, symbolic
from balance_opt.errors import ControllerError, StrategyError
from balance_opt.sim.controllers import DEFAULT, ControlInput, Controller
from balance_opt.sim.plant import plant_function
from balance_opt.sim.strategies import Adaptation, Situation, Strategy

__all__ = ["LawOutputs", "law", "law_function", "default_torques"]


@dataclass(frozen=True)
class LawOutputs:
    """SX expressions of one evaluation of a strategy."""

    tau: ca.SX  # applied torques [N m]
    tau_default: ca.SX  # default-law torques [N m]
    cop: ca.SX  # CoP of the applied torques [m]
    cop_default: ca.SX  # CoP the default law would produce [m] (+-inf where f_y,d <= 0)
    grf: ca.SX  # (f_x, f_y) of the applied torques [N]
    ddq: ca.SX  # joint accelerations under the applied torques [rad/s^2]
    mode: ca.SX  # +1 toe edge, -1 heel edge, 0 default
    alpha: ca.SX  # reduction factor the strategy reports (1 unless adapting)
    valid: ca.SX  # 0 where the strategy's adaptation is not meaningful


@lru_cache(maxsize=None)
def _pieces(n: int, signs: tuple[int, ...]) -> dict[str, ca.Function]:
    s = symbolic(n, signs)
    return {
        "fy": ca.Function("fy", [s.q, s.dq, s.P], [s.fy_free, s.fy_gain]),
        "moment": ca.Function("moment", [s.tau], [s.cop_moment]),
        "condition": ca.Function("condition", [s.q, s.dq, s.xi, s.P], [s.cop_row, s.cop_rhs]),
        "ddq": ca.Function("ddq", [s.q, s.dq, s.tau, s.P], [s.ddq]),
        "grf": ca.Function("grf", [s.q, s.dq, s.tau, s.P], [s.grf]),
        "cop": ca.Function("cop", [s.q, s.dq, s.tau, s.P], [s.cop]),
    }


def _as_adaptation(strategy: Strategy, out, n: int) -> Adaptation:
    if not isinstance(out, Adaptation):
        out = Adaptation(out)
    tau = out.tau
    if isinstance(tau, (list, tuple)):
        tau = ca.vertcat(*tau)
    if not isinstance(tau, (ca.SX, ca.DM)) or tau.shape != (n, 1):
        shape = getattr(tau, "shape", type(tau).__name__)
        raise StrategyError(f"strategy {strategy.name!r}: adapt() returned torques of shape {shape}; "
                            f"return {n} torques as an ({n}, 1) casadi SX (e.g. casadi.vertcat(...))")
    for what in ("alpha", "valid"):
        v = getattr(out, what)
        if isinstance(v, (ca.SX, ca.DM)) and v.shape != (1, 1):
            raise StrategyError(f"strategy {strategy.name!r}: Adaptation.{what} must be a scalar, got shape {v.shape}")
    return Adaptation(ca.SX(tau), out.alpha, out.valid)


def default_torques(controller: Controller, n: int, signs: tuple[int, ...], q, dq, q_ref, K, tau_ref, lo, hi,
                    P) -> ca.SX:
    """The default law's torques ``tau_d`` [N m] under ``controller`` in state (q, dq), an n x 1 SX.

    ``K`` (n x 2n) and ``tau_ref`` are the controller's design (:meth:`Controller.design`), ``[lo, hi]``
    the RoT [m], ``P`` the robot's parameter vector. The default controller (``lqr``) gives exactly
    ``tau_ref - K (x - x_ref)``."""
    if controller == DEFAULT:
        return tau_ref - ca.mtimes(K, ca.vertcat(q - q_ref, dq))
    c = ControlInput(n=n, signs=signs, q=q, dq=dq, q_ref=q_ref, K=K, tau_ref=tau_ref, lo=lo, hi=hi, P=P,
                     sym=symbolic(n, signs))
    tau = controller.torques(c)
    if isinstance(tau, (list, tuple)):
        tau = ca.vertcat(*tau)
    if not isinstance(tau, (ca.SX, ca.DM)) or tau.shape != (n, 1):
        shape = getattr(tau, "shape", type(tau).__name__)
        raise ControllerError(f"controller {controller.name!r}: torques() returned shape {shape}; "
                              f"return {n} torques as an ({n}, 1) casadi SX (e.g. casadi.vertcat(...))")
    return ca.SX(tau)


def law(strategy: Strategy, n: int, signs: tuple[int, ...], q, dq, q_ref, K, tau_ref, lo, hi, P,
        tau_default=None, controller: Controller = DEFAULT, external=None) -> LawOutputs:
    """The switching law of Fig. 3 under ``strategy`` in state (q, dq), as SX expressions.

    ``K`` is the (n x 2n) gain, ``tau_ref = Phi(q_ref)``, ``[lo, hi]`` the RoT [m],
    ``P`` the robot's parameter vector. ``tau_default`` overrides the default law
    (used for a zero-order hold of the default torques); else ``controller`` gives it
    (:func:`default_torques`; default the LQR law). ``external = (Q_ext, F_ext)``: an external
    generalised force [N m] (n) and the force [N] (2) it comes from, which the law's model then
    includes (Eq. 1 gains ``+Q_ext``, the ground reaction ``-F_ext``; the CoP moment is unchanged), so
    that its CoP test and the strategy's edge condition are those of the true CoP (None: no external force;
    the default controller's torques do not see it)."""
    f = _pieces(n, signs)
    if tau_default is None:
        tau_d = default_torques(controller, n, signs, q, dq, q_ref, K, tau_ref, lo, hi, P)
    else:
        tau_d = tau_default
    fy_free, fy_gain = f["fy"](q, dq, P)
    if external is not None:  # f_y = fy_free + fy_gain (tau + Q_ext) - F_y: the force shifts the free part
        Q_ext, F_ext = external
        fy_free = fy_free + ca.mtimes(fy_gain, Q_ext) - F_ext[1]
    fy_d = fy_free + ca.mtimes(fy_gain, tau_d)
    moment_d = f["moment"](tau_d)
    beyond = ca.if_else(moment_d >= 0, ca.inf, -ca.inf)  # f_y,d <= 0: beyond the edge the moment points to
    # Eq. (3) with dynamics' CoP moment and its affine f_y (no second solve of Eq. (1) for tau_d)
    cop_d = ca.if_else(fy_d > 0, moment_d / fy_d, beyond)
    if not strategy.adapts:
        tau, mode, alpha, valid = tau_d, ca.SX(0), ca.SX(1), ca.SX(1)
    else:
        above = cop_d > hi
        below = cop_d < lo
        adapting = ca.logic_or(above, below)
        edge = ca.if_else(above, hi, lo)
        mode = above - below
        cop_row, cop_rhs = f["condition"](q, dq, edge, P)
        if external is not None:  # cop_rhs = edge * fy_free, with the force's fy_free
            cop_rhs = edge * fy_free
        situation = Situation(n=n, signs=signs, q=q, dq=dq, tau_default=tau_d, edge=edge, side=mode,
                              fy_free=fy_free, fy_gain=fy_gain, cop_row=cop_row, cop_rhs=cop_rhs, P=P,
                              sym=symbolic(n, signs), external=external is not None)
        out = _as_adaptation(strategy, strategy.adapt(situation), n)
        tau = ca.if_else(adapting, out.tau, tau_d)
        alpha = ca.if_else(adapting, out.alpha, 1)
        valid = ca.if_else(adapting, out.valid, 1)
    if external is not None:
        ddq, grf, cop = plant_function(n, signs)(q, dq, tau, P, *external)
        return LawOutputs(tau=tau, tau_default=tau_d, cop=cop, cop_default=cop_d, grf=grf, ddq=ddq, mode=mode,
                          alpha=alpha, valid=valid)
    grf = f["grf"](q, dq, tau, P)
    return LawOutputs(tau=tau, tau_default=tau_d, cop=f["cop"](q, dq, tau, P), cop_default=cop_d, grf=grf,
                      ddq=f["ddq"](q, dq, tau, P), mode=mode, alpha=alpha, valid=valid)


@lru_cache(maxsize=None)
def law_function(strategy: Strategy, n: int, signs: tuple[int, ...], controller: Controller = DEFAULT) -> ca.Function:
    """The switching law as a CasADi function, for evaluating a strategy at given states:
    ``(q, dq, q_ref, K, tau_ref, rot, P) -> (tau, tau_default, cop, cop_default, grf, mode, alpha, valid)``
    with ``K`` (n x 2n), ``rot = (lo, hi)`` [m] and ``P`` the robot's parameter vector; ``controller``
    gives the default torques (K and tau_ref are its design)."""
    q, dq, q_ref, tau_ref = (ca.SX.sym(k, n) for k in ("q", "dq", "q_ref", "tau_ref"))
    K = ca.SX.sym("K", n, 2 * n)
    rot = ca.SX.sym("rot", 2)
    P = ca.SX.sym("P", parameter_count(n))
    out = law(strategy, n, signs, q, dq, q_ref, K, tau_ref, rot[0], rot[1], P, controller=controller)
    names = ["tau", "tau_default", "cop", "cop_default", "grf", "mode", "alpha", "valid"]
    return ca.Function(f"law_{strategy.name}", [q, dq, q_ref, K, tau_ref, rot, P],
                       [getattr(out, k) for k in names], ["q", "dq", "q_ref", "K", "tau_ref", "rot", "P"], names)
