"""Control strategies as symbolic laws: the LQR default law and the CoP switching law
of the paper's Fig. 3 with Ankle (ATR) or Uniform (UTR) Torque Reduction.

At every evaluation the default torques ``tau_d = tau_ref - K (x - x_ref)`` and their
CoP ``xi_d`` are computed. Inside the Region of Trust ``[lo, hi]`` they are applied.
Outside, they are adapted so that the CoP sits on the violated edge:

* ``atr``: tau_1 is replaced by the closed form of Eq. (14); tau_2..tau_n unchanged;
* ``utr``: ``tau = alpha * tau_d`` with the closed-form alpha.

``mode`` is +1 while the toe edge ``hi`` is enforced, -1 for the heel edge ``lo``,
0 while the default law acts (always 0 for ``lqr``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from .dynamics import symbolic

__all__ = ["STRATEGIES", "LawOutputs", "law"]

STRATEGIES = ("lqr", "atr", "utr")


@dataclass(frozen=True)
class LawOutputs:
    """SX expressions of one evaluation of a strategy."""

    tau: ca.SX  # applied torques [N m]
    tau_default: ca.SX  # default-law torques [N m]
    cop: ca.SX  # CoP of the applied torques [m]
    cop_default: ca.SX  # CoP the default law would produce [m]
    grf: ca.SX  # (f_x, f_y) of the applied torques [N]
    ddq: ca.SX  # joint accelerations under the applied torques [rad/s^2]
    mode: ca.SX  # +1 toe edge, -1 heel edge, 0 default
    alpha: ca.SX  # UTR factor (1 unless UTR is adapting)


@lru_cache(maxsize=None)
def _pieces(n: int, signs: tuple[int, ...]) -> dict[str, ca.Function]:
    s = symbolic(n, signs)
    return {
        "fy": ca.Function("fy", [s.q, s.dq, s.P], [s.fy_free, s.fy_gain]),
        "ddq": ca.Function("ddq", [s.q, s.dq, s.tau, s.P], [s.ddq]),
        "grf": ca.Function("grf", [s.q, s.dq, s.tau, s.P], [s.grf]),
        "atr": ca.Function("atr", [s.q, s.dq, s.tau, s.xi, s.P], [s.atr]),
        "utr": ca.Function("utr", [s.q, s.dq, s.tau, s.xi, s.P], [s.utr]),
    }


def law(n: int, signs: tuple[int, ...], strategy: str, q, dq, q_ref, K, tau_ref, lo, hi, P,
        tau_default=None) -> LawOutputs:
    """The strategy's torques in state (q, dq) as SX expressions.

    ``K`` is the (n x 2n) gain, ``tau_ref = Phi(q_ref)``, ``[lo, hi]`` the RoT [m],
    ``P`` the robot's parameter vector. ``tau_default`` overrides the default law
    (used for a zero-order hold of the default torques)."""
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown strategy {strategy!r}; choose one of {', '.join(STRATEGIES)}")
    f = _pieces(n, signs)
    s1 = signs[0]
    if tau_default is None:
        tau_d = tau_ref - ca.mtimes(K, ca.vertcat(q - q_ref, dq))
    else:
        tau_d = tau_default
    fy_free, fy_gain = f["fy"](q, dq, P)
    fy_d = fy_free + ca.mtimes(fy_gain, tau_d)
    cop_d = -s1 * tau_d[0] / fy_d
    if strategy == "lqr":
        tau, mode, alpha = tau_d, ca.SX(0), ca.SX(1)
    else:
        above = cop_d > hi
        below = cop_d < lo
        adapt = ca.logic_or(above, below)
        edge = ca.if_else(above, hi, lo)
        mode = above - below
        if strategy == "atr":
            tau = ca.if_else(adapt, f["atr"](q, dq, tau_d, edge, P), tau_d)
            alpha = ca.SX(1)
        else:
            alpha = ca.if_else(adapt, f["utr"](q, dq, tau_d, edge, P), 1)
            tau = alpha * tau_d
    grf = ca.vertcat(f["grf"](q, dq, tau, P)[0], fy_free + ca.mtimes(fy_gain, tau))
    cop = -s1 * tau[0] / grf[1]
    ddq = f["ddq"](q, dq, tau, P)
    return LawOutputs(tau=tau, tau_default=tau_d, cop=cop, cop_default=cop_d, grf=grf, ddq=ddq, mode=mode, alpha=alpha)
