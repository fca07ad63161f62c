"""A plain numpy + scipy closed loop, independent of the CasADi rollout.

The tests of :mod:`balance_opt.sim.simulator` compare the compiled rollout against this.
Nothing here imports CasADi, ``balance_opt.dynamics.model``, ``balance_opt.sim.strategies``,
``balance_opt.sim.rollout`` or ``balance_opt.analysis.numpy_reference``: the physics comes from the
recursive Newton-Euler of ``tests/newton_euler.py`` and only the robot description
(and, if the caller wants, the LQR gain K) is read from ``balance_opt``.

* Dynamics: Newton-Euler is linear in ``ddq`` for a fixed state, so four NE passes
  per state give everything: the passes with ``ddq = e_k`` (no gravity, ``dq = 0``)
  give the columns of ``M`` and the ddq-dependence of the ground force and ankle
  moment; the pass with ``ddq = 0`` gives the bias ``H + Phi`` and the rest. The CoP
  is Newton-Euler's own ``u_1 / f_y`` (moment balance of the massless foot).
* Default law: ``tau_d = Phi(q_ref) - K (x - x_ref)`` with ``Phi`` from NE statics.
* Switching law (the paper's Fig. 3): inside the Region of Trust ``[lo, hi]`` the
  default torques act; outside, ATR changes tau_1, UTR scales all torques by
  alpha, and MNP moves the torques by the least W-norm, so that the NE CoP lands on
  the violated edge. The torques enter ``u_1`` and ``f_y`` affinely, so Newton-Euler
  responses at a few torques fix the edge condition ``u_1 = edge * f_y`` as a line
  (ATR, UTR) or a plane (MNP: n + 1 responses give its normal), and it is solved
  there; :func:`check_adaptation` verifies the result with fresh NE passes. Where the
  default torques give ``f_y <= 0`` their CoP is taken to lie beyond the edge on the
  side of the ankle moment ``u_1`` (toe for ``u_1 >= 0``).
* Integration: ``scipy.integrate.solve_ivp`` (DOP853, rtol = atol = 1e-11,
  max_step = 5 ms; its error control resolves the kinks of the switching law), continuous
  in time. Tightening to 1e-13 with max_step = 0.5 ms moves the Atlas ATR/UTR runs of
  the tests by < 1e-11 rad. A zero-order hold of the default torques is integrated
  period by period with the held torques fixed inside each period (the switching law
  still acts continuously on them).
"""

from __future__ import annotations

from dataclasses import dataclass

import newton_euler as ne
import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["ReferenceLoop", "ReferenceRun", "check_adaptation", "ne_cop"]


@dataclass(frozen=True)
class Terms:
    """Newton-Euler quantities of one state, affine in ddq."""

    M: np.ndarray  # (n, n) mass matrix
    bias: np.ndarray  # (n,) H + Phi (tau needed for ddq = 0)
    grf0: np.ndarray  # (2,) ground force at ddq = 0
    grf_ddq: np.ndarray  # (2, n) d grf / d ddq
    u10: float  # ankle moment u_1 at ddq = 0
    u1_ddq: np.ndarray  # (n,) d u_1 / d ddq


@dataclass(frozen=True)
class Law:
    """One evaluation of the strategy in one state."""

    tau: np.ndarray
    tau_default: np.ndarray
    ddq: np.ndarray
    cop: float
    cop_default: float
    grf: np.ndarray
    mode: int
    alpha: float


@dataclass(frozen=True)
class ReferenceRun:
    """Samples of a reference run (every row one sample time)."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    tau_default: np.ndarray
    cop: np.ndarray
    cop_default: np.ndarray
    grf: np.ndarray
    mode: np.ndarray
    alpha: np.ndarray

    def first(self, mask) -> float | None:
        """The first sample time where ``mask`` holds, None if never."""
        idx = np.flatnonzero(mask)
        return None if idx.size == 0 else float(self.t[idx[0]])


class ReferenceLoop:
    """Closed loop of ``robot`` about the rest pose ``q_ref`` under ``strategy``.

    ``K`` is the (n x 2n) gain of the default law (state order x = (q, dq)). ``plant``: model error,
    another robot (the same chain layout) whose Newton-Euler dynamics are integrated and give the ground
    reaction and CoP, while the law (tau_ref, its CoP test and adaptation) keeps ``robot``; the push's
    dq+ is the plant's. ``q0``: the pose the plant rests in before the push (default ``q_ref``)."""

    def __init__(self, robot, q_ref, K, strategy: str, control_period: float | None = None, weights=None,
                 plant=None, q0=None):
        if strategy not in ("lqr", "atr", "utr", "mnp"):
            raise ValueError(strategy)
        self.weights = weights
        self.chain = ne.Chain.from_robot(robot)
        self.plant_chain = self.chain if plant is None else ne.Chain.from_robot(plant)
        self.n = self.chain.n
        self.lo, self.hi = (float(v) for v in robot.rot)
        self.q_ref = np.asarray(q_ref, float).reshape(self.n)
        # where the plant rests before the push (default the setpoint; a plant with model error rests elsewhere)
        self.q0 = self.q_ref if q0 is None else np.asarray(q0, float).reshape(self.n)
        self.K = np.asarray(K, float).reshape(self.n, 2 * self.n)
        self.tau_ref = ne.gravity_terms(self.chain, self.q_ref)  # Phi(q_ref), statics by Newton-Euler
        self.strategy = strategy
        self.control_period = control_period

    # ------------------------------------------------------------- physics
    def terms(self, q, dq, chain=None) -> Terms:
        n, ch = self.n, (self.chain if chain is None else chain)
        cols = [ne.inverse_dynamics(ch, q, np.zeros(n), e, gravity=False) for e in np.eye(n)]
        b = ne.inverse_dynamics(ch, q, dq, np.zeros(n))
        return Terms(
            M=np.array([c.tau for c in cols]).T,
            bias=b.tau,
            grf0=b.grf,
            grf_ddq=np.array([c.grf for c in cols]).T,
            u10=float(b.u[0]),
            u1_ddq=np.array([c.u[0] for c in cols]),
        )

    def push(self, p: float) -> np.ndarray:
        """dq+ = M^-1 J_com,x^T p for the plant at rest at q0 (the setpoint unless given)."""
        M = ne.mass_matrix(self.plant_chain, self.q0)
        jx = ne.com_jacobian(self.plant_chain, self.q0)[0]
        return np.linalg.solve(M, jx * p)

    def default(self, x) -> np.ndarray:
        return self.tau_ref - self.K @ (x - np.r_[self.q_ref, np.zeros(self.n)])

    @staticmethod
    def _response(T: Terms, tau):
        ddq = np.linalg.solve(T.M, tau - T.bias)
        grf = T.grf0 + T.grf_ddq @ ddq
        u1 = T.u10 + T.u1_ddq @ ddq
        return ddq, grf, u1

    def _on_edge(self, T: Terms, torques_of, edge: float) -> float:
        """The scalar s with CoP(torques_of(s)) = edge, from two NE evaluations (s = 0, 1)."""
        _, g0, u0 = self._response(T, torques_of(0.0))
        _, g1, u1 = self._response(T, torques_of(1.0))
        # u(s) = u0 + s (u1 - u0), f_y(s) = g0 + s (g1 - g0);  u(s) = edge f_y(s)
        return (edge * g0[1] - u0) / ((u1 - u0) - edge * (g1[1] - g0[1]))

    def _min_norm(self, T: Terms, tau_d, edge: float) -> np.ndarray:
        """argmin (tau - tau_d)^T W (tau - tau_d) with CoP(tau) = edge: the edge condition
        c(tau) = u_1 - edge f_y is affine, its normal from n + 1 NE responses."""
        def c(tau):
            _, g, u = self._response(T, tau)
            return u - edge * g[1]

        c_d = c(tau_d)
        normal = np.array([c(tau_d + e) - c_d for e in np.eye(self.n)])
        w = np.ones(self.n) if self.weights is None else np.asarray(self.weights, float)
        winv = np.where(np.isinf(w), 0.0, 1.0 / w)
        return tau_d - winv * normal * c_d / (normal @ (winv * normal))

    def law(self, x, tau_default=None) -> Law:
        n = self.n
        q, dq = x[:n], x[n:]
        T = self.terms(q, dq)
        tau_d = self.default(x) if tau_default is None else np.asarray(tau_default, float)
        ddq_d, grf_d, u1_d = self._response(T, tau_d)
        if grf_d[1] > 0:
            cop_d = u1_d / grf_d[1]
        else:
            cop_d = np.inf if u1_d >= 0 else -np.inf
        mode, alpha, tau = 0, 1.0, tau_d
        if self.strategy != "lqr" and not (self.lo <= cop_d <= self.hi):
            mode = 1 if cop_d > self.hi else -1
            edge = self.hi if mode > 0 else self.lo
            if self.strategy == "atr":
                tau1 = self._on_edge(T, lambda s: np.r_[s, tau_d[1:]], edge)
                tau = np.r_[tau1, tau_d[1:]]
            elif self.strategy == "mnp":
                tau = self._min_norm(T, tau_d, edge)
            else:
                alpha = self._on_edge(T, lambda s: s * tau_d, edge)
                tau = alpha * tau_d
        if self.plant_chain is not self.chain:  # model error: the plant's response to the law's torques
            ddq, grf, u1 = self._response(self.terms(q, dq, self.plant_chain), tau)
        elif tau is tau_d:
            ddq, grf, u1 = ddq_d, grf_d, u1_d
        else:
            ddq, grf, u1 = self._response(T, tau)
        return Law(tau=tau, tau_default=tau_d, ddq=ddq, cop=u1 / grf[1], cop_default=cop_d, grf=grf,
                   mode=mode, alpha=alpha)

    # --------------------------------------------------------- integration
    def run(self, push: float, t_end: float, dt_sample: float = 1e-3, rtol: float = 1e-11,
            atol: float = 1e-11, max_step: float = 5e-3) -> ReferenceRun:
        """Push and integrate to ``t_end`` [s]; samples every ``dt_sample`` [s] (t = 0 included)."""
        n = self.n
        x0 = np.r_[self.q0, self.push(push)]
        count = int(round(t_end / dt_sample))
        t_s = np.arange(count + 1) * dt_sample
        if self.control_period is None:
            segments = [(0.0, t_end, None)]
        else:
            T = self.control_period
            k = int(np.ceil(t_end / T - 1e-9))
            segments = [(i * T, min((i + 1) * T, t_end), "hold") for i in range(k)]
        xs = np.empty((count + 1, 2 * n))
        held = np.empty((count + 1, n)) if self.control_period is not None else None
        x = x0
        for a, b, hold in segments:
            tau_held = self.default(x) if hold else None

            def rhs(_t, z):
                return np.r_[z[n:], self.law(z, tau_held).ddq]

            inside = np.flatnonzero((t_s >= a - 1e-12) & (t_s < b - 1e-12))
            if b >= t_end - 1e-12:
                inside = np.flatnonzero(t_s >= a - 1e-12)
            sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=rtol, atol=atol, max_step=max_step,
                            dense_output=True)
            if not sol.success:
                raise RuntimeError(sol.message)
            xs[inside] = sol.sol(t_s[inside]).T
            xs[inside[0]] = x  # exactly the segment's start state
            if held is not None:
                held[inside] = tau_held
            x = sol.y[:, -1]
        if held is not None and abs(t_end / self.control_period - round(t_end / self.control_period)) < 1e-9:
            held[-1] = self.default(xs[-1])  # a sample at a period boundary starts a new period
        laws = [self.law(xs[i], None if held is None else held[i]) for i in range(count + 1)]
        return ReferenceRun(
            t=t_s, q=xs[:, :n], dq=xs[:, n:],
            tau=np.array([w.tau for w in laws]), tau_default=np.array([w.tau_default for w in laws]),
            cop=np.array([w.cop for w in laws]), cop_default=np.array([w.cop_default for w in laws]),
            grf=np.array([w.grf for w in laws]), mode=np.array([w.mode for w in laws]),
            alpha=np.array([w.alpha for w in laws]),
        )


def ne_cop(chain: ne.Chain, q, dq, tau) -> tuple[float, float]:
    """CoP [m] and f_y [N] that torques tau produce in state (q, dq), by a fresh Newton-Euler pass."""
    ddq = ne.forward_dynamics(chain, q, dq, tau)
    res = ne.inverse_dynamics(chain, q, dq, ddq)
    return res.cop, float(res.grf[1])


def check_adaptation(loop: ReferenceLoop, x) -> float:
    """|CoP - edge| of the reference law's adapted torques by an independent NE pass (0 if not adapting)."""
    w = loop.law(np.asarray(x, float))
    if w.mode == 0:
        return 0.0
    cop, _ = ne_cop(loop.chain, x[: loop.n], x[loop.n :], w.tau)
    return abs(cop - (loop.hi if w.mode > 0 else loop.lo))
