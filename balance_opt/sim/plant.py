"""The plant beyond the law's own model: an external force at a point of the chain, saturated torques.

The law (:mod:`balance_opt.sim.strategies`) computes torques from the model of Eq. (1) without any
external force. The plant that the rollout integrates may differ from it in two ways:

* an external force ``F`` [N] (x, y) at a point ``r(q)`` of the chain (a force pulse): it adds the
  generalised force ``J_r(q)^T F`` [N m] to Eq. (1), ``M ddq + H + Phi = tau + J_r^T F``, and, by the
  momentum balance of Eq. (2), ``grf = d/dt(m v_com) + m g e_y - F``; the CoP of Eq. (3) is the
  moment balance of the massless foot, ``xi f_y = -s1 tau_1``, with that ground reaction;
* torques clipped to per-joint limits ``|tau_i| <= tau_max,i`` [N m] (:func:`saturate`).

A point of the chain is named by its link ``k`` (0-based here) and the distance ``d`` [m] along the
link from its lower joint: ``r = p_k + d (sin phi_k, cos phi_k)``.

:class:`Physics` declares, at compile time, which of these (and which limits, and a delay) a rollout
has; :func:`plant_action` and :func:`limit_events` are the pieces of the rollout's step they add.
By default the law does not know the external force: its CoP (and ATR's, UTR's or MNP's edge condition)
is the model's without it, while the criteria see the true ground reaction and CoP. With
``Physics.seen`` (``Push(law_sees_force=True)``) the law's model includes the pulse's generalised force
``J_r^T F`` and ``-F`` in its ground reaction (:func:`balance_opt.sim.switching.law`'s ``external``).

Model error (``Physics.plant``, ``Physics.noise``): the law may use a model other than the plant's.
With ``plant`` the call-time parameters hold a second robot parameter vector ``P_plant``
(:func:`~balance_opt.sim.rollout.theta_fields`) with which the plant integrates Eq. (1) and computes
the ground reaction and CoP the criteria see (the law keeps ``P``: its design, CoP test and adaptation
are the nominal model's). With ``noise`` the law acts on the state plus a per-step measurement noise
(a call-time input of the rollout), the plant on the true state.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import casadi as ca

from balance_opt.dynamics.model import spd_solve, symbolic

__all__ = ["Physics", "PAPER", "EVENTS", "plant_function", "point_function", "com_jacobian_function", "saturate",
           "plant_action", "limit_events", "event_active", "model_function", "pulse_force"]


@lru_cache(maxsize=None)
def point_function(n: int, signs: tuple[int, ...]) -> ca.Function:
    """``(q, P, k, d) -> (r, J_r)``: the position [m] (2) of the point at distance ``d`` [m] along link
    ``k`` (0..n-1, a number, so one function serves every link) and its Jacobian dr/dq (2 x n) [m/rad]."""
    s = symbolic(n, signs)
    k = ca.SX.sym("k")
    d = ca.SX.sym("d")
    r = s.joints[:, 0] + d * ca.vertcat(ca.sin(s.phi[0]), ca.cos(s.phi[0]))
    for i in range(1, n):
        r_i = s.joints[:, i] + d * ca.vertcat(ca.sin(s.phi[i]), ca.cos(s.phi[i]))
        r = ca.if_else(k == i, r_i, r)
    return ca.Function("push_point", [s.q, s.P, k, d], [r, ca.jacobian(r, s.q)], ["q", "P", "k", "d"],
                       ["r", "J_r"])


@lru_cache(maxsize=None)
def com_jacobian_function(n: int, signs: tuple[int, ...]) -> ca.Function:
    """``(q, P) -> J_com`` (2 x n) [m/rad]."""
    s = symbolic(n, signs)
    return ca.Function("J_com", [s.q, s.P], [s.J_com], ["q", "P"], ["J_com"])


@lru_cache(maxsize=None)
def plant_function(n: int, signs: tuple[int, ...]) -> ca.Function:
    """``(q, dq, tau, P, Q_ext, F_ext) -> (ddq, grf, cop)`` of the chain under torques ``tau`` [N m], an
    external generalised force ``Q_ext`` [N m] (n) and the external force ``F_ext`` [N] (2) it comes from
    (the module docstring); with both zero these are the model's own ddq, grf and cop."""
    s = symbolic(n, signs)
    Q_ext = ca.SX.sym("Q_ext", n)
    F_ext = ca.SX.sym("F_ext", 2)
    m_total = ca.sum1(s.P[0:n])
    g = s.P[4 * n]
    ddq = spd_solve(s.M, s.tau + Q_ext - s.H - s.Phi)
    momentum = m_total * ca.mtimes(s.J_com, s.dq)
    grf = ca.jtimes(momentum, s.q, s.dq) + m_total * ca.mtimes(s.J_com, ddq) + ca.vertcat(0, m_total * g) - F_ext
    cop = -signs[0] * s.tau[0] / grf[1]
    return ca.Function("plant", [s.q, s.dq, s.tau, s.P, Q_ext, F_ext], [ddq, grf, cop],
                       ["q", "dq", "tau", "P", "Q_ext", "F_ext"], ["ddq", "grf", "cop"])


def saturate(tau, tau_max):
    """``tau`` [N m] clipped to ``[-tau_max, tau_max]`` per joint (an infinite limit leaves it as is)."""
    return ca.fmin(ca.fmax(tau, -tau_max), tau_max)


@dataclass(frozen=True)
class Physics:
    """What the rollout adds to the paper's model (module docstring): ``torque`` limits (``"off"``,
    ``"fail"``, ``"saturate"``), ``slip`` (friction), ``joints`` (joint limits), a ``delay`` of that many
    steps and a force ``pulse`` (``"off"``, at the ``"com"``, or at a ``"point"`` of the chain); ``seen``: the
    law's model includes the pulse's force; ``plant``: the plant has its own parameter vector ``P_plant``;
    ``noise``: the law sees the state plus a per-step noise input (the module docstring)."""

    torque: str = "off"
    slip: bool = False
    joints: bool = False
    delay: int = 0
    pulse: str = "off"
    seen: bool = False
    plant: bool = False
    noise: bool = False

    def __post_init__(self) -> None:
        if self.torque not in ("off", "fail", "saturate") or self.pulse not in ("off", "com", "point"):
            raise ValueError(f"bad Physics {self!r}")
        if self.seen and self.pulse == "off":
            raise ValueError("Physics.seen (the law sees the pulse's force) needs a pulse")
        if int(self.delay) != self.delay or self.delay < 0:
            raise ValueError(f"delay must be a whole number of steps >= 0, got {self.delay!r}")

    @property
    def tag(self) -> str:
        """A short name of the non-default parts ('' for the paper's model)."""
        parts = [f"T{self.torque[0]}" if self.torque != "off" else "", "S" if self.slip else "",
                 "J" if self.joints else "", f"D{self.delay}" if self.delay else "",
                 f"F{self.pulse[0]}" if self.pulse != "off" else "", "V" if self.seen else "",
                 "E" if self.plant else "", "N" if self.noise else ""]
        return "".join(parts)


PAPER = Physics()  # the paper's model: no limits, no delay, no pulse

# The failure events the limits add: (Physics attribute, summary field, failure reason); each reason is
# an entry of balance_opt.reasons.REASONS, which says what it means and how figures draw it
EVENTS = (("torque", "t_torque", "torque_limit"), ("slip", "t_slip", "slip"), ("joints", "t_joint", "joint_limit"))


def event_active(physics: "Physics", attr: str) -> bool:
    return physics.torque == "fail" if attr == "torque" else bool(getattr(physics, attr))


@lru_cache(maxsize=None)
def model_function(n: int, signs: tuple[int, ...]) -> ca.Function:
    """``(q, dq, tau, P) -> (ddq, grf, cop)``: the model's own Eq. (1)-(3), the same expressions as the
    law's (:mod:`balance_opt.sim.switching`), so that a plant with the law's parameters gives its numbers."""
    s = symbolic(n, signs)
    return ca.Function("model_plant", [s.q, s.dq, s.tau, s.P], [s.ddq, s.grf, s.cop], ["q", "dq", "tau", "P"],
                       ["ddq", "grf", "cop"])


def pulse_force(n: int, signs: tuple[int, ...], ph: "Physics", th: dict, q, P, w_pulse, pulse_F):
    """``(Q_ext, F_ext)``: the pulse's generalised force [N m] (n) on a chain with parameters ``P`` in
    pose q and its force [N] (2), weighted by the step's fraction ``w_pulse`` inside the pulse."""
    F_ext = pulse_F * w_pulse * th["pulse_u"]
    if ph.pulse == "com":
        J = com_jacobian_function(n, signs)(q, P)
    else:
        J = point_function(n, signs)(q, P, th["pulse_k"], th["pulse_d"])[1]
    return ca.mtimes(J.T, F_ext), F_ext


def plant_action(n: int, signs: tuple[int, ...], ph: "Physics", th: dict, w_pulse, pulse_F):
    """``act(xs, out)``: the law's outputs ``out`` as the plant in state xs turns them (saturated
    torques, the pulse's force, the plant's own parameters ``P_plant``, the true state where the law
    saw a noisy one); the outputs unchanged where the plant is the law's own model."""
    if ph.torque != "saturate" and ph.pulse == "off" and not ph.delay and not ph.plant and not ph.noise:
        return lambda xs, out: out
    plant = plant_function(n, signs)
    P = th["P_plant"] if ph.plant else th["P"]

    def act(xs, out):
        tau = saturate(out.tau, th["tau_max"]) if ph.torque == "saturate" else out.tau
        if ph.pulse == "off":
            if ph.torque != "saturate" and not ph.delay:  # model error only: the law's own expressions
                ddq, grf, cop = model_function(n, signs)(xs[:n], xs[n:], tau, P)
                return replace(out, tau=tau, ddq=ddq, grf=grf, cop=cop)
            Q_ext, F_ext = ca.SX.zeros(n), ca.SX.zeros(2)
        else:
            Q_ext, F_ext = pulse_force(n, signs, ph, th, xs[:n], P, w_pulse, pulse_F)
        ddq, grf, cop = plant(xs[:n], xs[n:], tau, P, Q_ext, F_ext)
        return replace(out, tau=tau, ddq=ddq, grf=grf, cop=cop)

    return act


def limit_events(ph: "Physics", th: dict, x, now, t, get: dict, never: float) -> dict:
    """The new values of the limits' event times (:data:`EVENTS`) after the step from t."""
    n = x.shape[0] // 2
    out = {}
    if ph.torque == "fail":
        over = ca.mmax(ca.fabs(now.tau) - th["tau_max"]) > 0
        out["t_torque"] = ca.fmin(get["t_torque"], ca.if_else(over, t, never))
    if ph.slip:
        out["t_slip"] = ca.fmin(get["t_slip"], ca.if_else(ca.fabs(now.grf[0]) > th["mu"] * now.grf[1], t, never))
    if ph.joints:
        outside = ca.mmax(ca.fmax(th["q_min"] - x[:n], x[:n] - th["q_max"])) > 0
        out["t_joint"] = ca.fmin(get["t_joint"], ca.if_else(outside, t, never))
    return out
