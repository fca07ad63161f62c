"""A plain numpy + scipy implementation of the closed loop: the independent baseline.

Nothing in the compiled path imports it; it exists to be timed beside the compiled
rollout by ``balance-opt bench`` and written without CasADi, so that it shares no
code with what it is compared against (built-in strategies lqr, atr, utr, mnp).

Independent of CasADi: the chain's equations are written in absolute angles
``phi = L q`` in closed form (``mu_kj cos(phi_k - phi_j)`` inertia, ``mu_kj
sin(phi_k - phi_j) dphi_j^2`` velocity terms), the loop is a Python RK4 loop over
time steps. ``balance-opt bench`` times it beside the compiled rollout; it is the
"before" of the speed ratio, not a part of the toolkit's numerical path.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from balance_opt.errors import ConfigError
from balance_opt.robot.model import Robot

__all__ = ["NumpyChain", "numpy_outcome", "numpy_bounds"]


class NumpyChain:
    """Numeric dynamics of an n-link chain (same conventions as :class:`balance_opt.Model`)."""

    def __init__(self, robot: Robot):
        if any(link.com_perp for link in robot.links):
            raise ValueError(
                f"robot {robot.name!r}: the numpy reference chain takes CoMs on the joint-to-joint lines only; "
                "benchmark a robot whose links all have com_perp = 0"
            )
        n = robot.n
        self.n = n
        self.s1 = robot.signs[0]
        self.m = np.array([lk.mass for lk in robot.links])
        self.J = np.array([lk.inertia for lk in robot.links])
        self.g = robot.gravity
        self.L = np.tril(np.ones((n, n))) * np.array(robot.signs)[None, :]
        # a[i, k]: lever of link k's direction in the position of CoM i
        a = np.zeros((n, n))
        for i, link in enumerate(robot.links):
            a[i, :i] = [lk.length for lk in robot.links[:i]]
            a[i, i] = link.com
        self.a = a
        self.mu = np.einsum("i,ik,ij->kj", self.m, a, a)
        self.lever = self.m @ a  # sum_i m_i a_ik
        self.m_total = self.m.sum()

    def terms(self, q, dq):
        """M, h = H + Phi, and f_y = fy0 + fy_row @ ddq for the state (q, dq)."""
        phi = self.L @ q
        dphi = self.L @ dq
        d = phi[:, None] - phi[None, :]
        M_phi = self.mu * np.cos(d) + np.diag(self.J)
        H_phi = (self.mu * np.sin(d)) @ (dphi**2)
        G_phi = -self.g * np.sin(phi) * self.lever
        M = self.L.T @ M_phi @ self.L
        h = self.L.T @ (H_phi + G_phi)
        # vertical CoM acceleration: sum_k lever_k (-sin phi_k ddphi_k - cos phi_k dphi_k^2)
        fy_row = (-np.sin(phi) * self.lever) @ self.L
        fy0 = -np.sum(np.cos(phi) * self.lever * dphi**2) + self.m_total * self.g
        return M, h, fy0, fy_row

    def law(self, x, strategy, q_ref, K, tau_ref, rot):
        """Applied torques, CoP, f_y and UTR alpha of a strategy in state x."""
        n = self.n
        q, dq = x[:n], x[n:]
        M, h, fy0, fy_row = self.terms(q, dq)
        lu = scipy.linalg.lu_factor(M)
        gain = scipy.linalg.lu_solve(lu, fy_row, trans=1)  # fy = free + gain @ tau
        free = fy0 - gain @ h
        tau = tau_ref - K @ (x - np.r_[q_ref, np.zeros(n)])
        fy_d = free + gain @ tau
        moment = -self.s1 * tau[0]
        # f_y,d <= 0: the default CoP lies beyond the edge on the side of the CoP moment
        cop = moment / fy_d if fy_d > 0 else (np.inf if moment >= 0 else -np.inf)
        alpha = 1.0
        if strategy != "lqr" and not rot[0] <= cop <= rot[1]:
            edge = rot[1] if cop > rot[1] else rot[0]
            # the CoP condition cop(tau) = edge as one linear equation a @ tau = b
            a = -edge * gain
            a[0] -= self.s1
            b = edge * free
            if strategy == "atr":
                tau = tau.copy()
                tau[0] = (b - a[1:] @ tau[1:]) / a[0]
            elif strategy == "utr":
                alpha = b / (a @ tau)
                tau = alpha * tau
            elif strategy == "mnp":  # identity weights
                tau = tau + a * (b - a @ tau) / (a @ a)
            else:
                raise ConfigError(f"the numpy baseline has no strategy {strategy!r} (lqr, atr, utr, mnp)")
        fy = free + gain @ tau
        ddq = scipy.linalg.lu_solve(lu, tau - h)
        return tau, ddq, -self.s1 * tau[0] / fy, fy, alpha

    def push(self, q, p):
        M, _, _, _ = self.terms(q, np.zeros(self.n))
        phi = self.L @ q
        jx = (np.cos(phi) * self.lever / self.m_total) @ self.L
        return np.linalg.solve(M, jx * p)


def numpy_outcome(chain: NumpyChain, q_ref, K, tau_ref, rot, push, strategy, dt=1e-3, steps=4000,
                  fall=np.pi / 2, q_tol=1e-2, dq_tol=5e-2) -> bool:
    """Survival of one push with the default criteria, by a Python RK4 loop (stops at a failure)."""
    n = chain.n
    x = np.r_[q_ref, chain.push(q_ref, push)]
    for _ in range(steps):
        tau, ddq, cop, fy, alpha = chain.law(x, strategy, q_ref, K, tau_ref, rot)
        if fy <= 0 or np.max(np.abs(x[:n] - q_ref)) > fall:
            return False
        if strategy == "lqr" and not rot[0] - 1e-9 <= cop <= rot[1] + 1e-9:
            return False
        if strategy == "utr" and not -1e-12 <= alpha <= 1 + 1e-12:
            return False

        def f(z):
            return np.r_[z[n:], chain.law(z, strategy, q_ref, K, tau_ref, rot)[1]]

        k1 = np.r_[x[n:], ddq]
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return bool(np.max(np.abs(x[:n] - q_ref)) < q_tol and np.max(np.abs(x[n:])) < dq_tol)


def numpy_bounds(chain: NumpyChain, q_ref, K, tau_ref, rot, strategy, tol=0.01, guess=40.0, **kw):
    """p+ and p- by doubling and bisection, one Python-loop simulation at a time."""
    out = []
    for side in (+1, -1):
        lo, hi, trial = 0.0, None, guess
        while hi is None or hi - lo > tol:
            p = trial if hi is None else 0.5 * (lo + hi)
            if numpy_outcome(chain, q_ref, K, tau_ref, rot, side * p, strategy, **kw):
                lo = p
                trial = 2 * p
            else:
                hi = p
        out.append(side * lo)
    return tuple(out)
