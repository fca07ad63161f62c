"""Symbolic n-link dynamics (CasADi SX) and its numpy-facing wrapper.

The single source of truth for every formula of the paper's Sections II-III:

* Eq. (1)  ``M(q) ddq + H(q, dq) + Phi(q) = tau`` from the Lagrangian,
* Eq. (2)  the ground reaction force ``grf = (f_x, f_y)`` [N] from the rate of
  change of the total linear momentum,
* Eq. (3)  the Center of Pressure ``xi_x = -s_1 tau_1 / f_y`` [m] from the torque
  balance of the massless foot about the ankle (with the generalised-force
  convention of ``tau`` this is the paper's ``tau_1 / f_y`` with the opposite sign;
  in static equilibrium the CoP equals the x of the overall CoM),
* Eq. (14) Ankle Torque Reduction: the ankle torque that puts the CoP at ``xi``,
  from the affine dependence of ``f_y`` on ``tau`` (no division by ``xi``),
* Uniform Torque Reduction: the factor ``alpha`` with ``cop(alpha * tau) = xi``,
* the impulse map ``dq+ = M^-1 J_com,x^T p`` of a push ``p`` [kg m/s] at the CoM.

``tau`` is the vector of generalised forces conjugate to ``q`` [N m]. The robot's
numbers enter as a parameter vector (:meth:`Robot.parameters`), so one symbolic
build (and one compiled simulation) serves every robot with the same number of
links and joint signs, the lumped joint-locked model included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import casadi as ca
import numpy as np

from balance_opt.robot.model import Link, Robot

__all__ = ["Model", "Symbolic", "parameter_count", "symbolic"]


@dataclass(frozen=True)
class Symbolic:
    """SX expressions of one chain layout (n links, joint signs), in the symbols
    ``q, dq, tau`` (n), ``xi`` (1) and the parameter vector ``P`` (5n + 1,
    ``[m_1..m_n, J_1..J_n, l_1..l_n, lc_1..lc_n, g, lp_1..lp_n]``)."""

    n: int
    signs: tuple[int, ...]
    q: ca.SX
    dq: ca.SX
    tau: ca.SX
    xi: ca.SX
    P: ca.SX
    phi: ca.SX  # absolute link angles (n)
    joints: ca.SX  # 2 x (n+1): ankle, joint 1..n (the last is the top of link n)
    coms: ca.SX  # 2 x n link centres of mass
    com: ca.SX  # 2: overall CoM
    J_com: ca.SX  # 2 x n
    M: ca.SX
    H: ca.SX
    Phi: ca.SX
    ddq: ca.SX
    grf: ca.SX  # 2
    cop: ca.SX  # 1
    cop_moment: ca.SX  # 1: xi_x f_y = -s1 tau_1, the moment the CoP balances [N m]
    cop_row: ca.SX  # 1 x n: the CoP condition cop(tau) = xi is cop_row @ tau = cop_rhs
    cop_rhs: ca.SX  # 1
    fy_free: ca.SX  # f_y with tau = 0
    fy_gain: ca.SX  # d f_y / d tau (1 x n): f_y = fy_free + fy_gain @ tau
    atr: ca.SX  # n: tau with tau_1 replaced so that cop = xi
    utr: ca.SX  # 1: alpha with cop(alpha tau) = xi
    push: ca.SX  # n: dq right after an impulse P_x at the CoM, robot at rest
    impulse: ca.SX  # 1: the impulse symbol of ``push``
    kinetic: ca.SX
    potential: ca.SX


def parameter_count(n: int) -> int:
    """Length of the parameter vector of an n-link chain: ``[m, J, l, lc, g, lp]`` (5n + 1)."""
    return 5 * n + 1


def _split_parameters(P: ca.SX, n: int):
    return P[0:n], P[n : 2 * n], P[2 * n : 3 * n], P[3 * n : 4 * n], P[4 * n], P[4 * n + 1 : 5 * n + 1]


@lru_cache(maxsize=None)
def symbolic(n: int, signs: tuple[int, ...]) -> Symbolic:
    """Build the symbolic model of an n-link chain with joint signs ``signs``."""
    q = ca.SX.sym("q", n)
    dq = ca.SX.sym("dq", n)
    tau = ca.SX.sym("tau", n)
    xi = ca.SX.sym("xi")
    p = ca.SX.sym("p")
    P = ca.SX.sym("P", parameter_count(n))
    m, J, length, lc, g, lp = _split_parameters(P, n)

    phi = ca.vertcat(*[sum(signs[k] * q[k] for k in range(i + 1)) for i in range(n)])
    joint_list: list[ca.SX | ca.DM] = [ca.vertcat(0, 0)]  # the ankle (numeric), then the SX joints
    com_list = []
    for i in range(n):
        direction = ca.vertcat(ca.sin(phi[i]), ca.cos(phi[i]))
        normal = ca.vertcat(ca.cos(phi[i]), -ca.sin(phi[i]))  # perpendicular, toward +x when upright
        com_list.append(joint_list[-1] + lc[i] * direction + lp[i] * normal)
        joint_list.append(joint_list[-1] + length[i] * direction)
    joints = ca.horzcat(*joint_list)
    coms = ca.horzcat(*com_list)
    m_total = ca.sum1(m)
    com = sum(m[i] * coms[:, i] for i in range(n)) / m_total
    J_com = ca.jacobian(com, q)

    dphi = ca.jtimes(phi, q, dq)
    # The Lagrangian of the planar chain. With the lever a_ik of link k's direction
    # u(phi_k) = (sin phi_k, cos phi_k) in the CoM of link i (l_k for k < i, lc_i for
    # k = i), the CoM velocity is v_i = sum_k a_ik u'(phi_k) dphi_k and u'(a).u'(b) =
    # cos(a - b), so T = 1/2 sum_kj mu_kj cos(phi_k - phi_j) dphi_k dphi_j + 1/2 sum_k J_k
    # dphi_k^2 with mu_kj = sum_i m_i a_ik a_ij, and V = g sum_k (sum_i m_i a_ik) cos phi_k.
    # (The same T as summing 1/2 m_i |v_i|^2, written so that its derivatives stay compact.)
    def lever(i, k):
        return length[k] if k < i else (lc[i] if k == i else 0)

    # The perpendicular CoM offsets lp_i (along w(phi_i) = u'(phi_i), toward +x when upright) add
    # -lp_i u(phi_i) dphi_i to v_i; with w(phi_k).u(phi_i) = sin(phi_i - phi_k) (zero for k = i) they add
    # m_i lp_i^2 dphi_i^2 / 2 - nu_ik sin(phi_i - phi_k) dphi_i dphi_k (k < i, nu_ik = m_i lp_i l_k) to T
    # and -g m_i lp_i sin(phi_i) to V. Each pair k < j is written once, with cos(phi_k - phi_j) and
    # sin(phi_j - phi_k) expanded, so that a step needs n sines and cosines, not n^2.
    sin_phi = [ca.sin(phi[k]) for k in range(n)]
    cos_phi = [ca.cos(phi[k]) for k in range(n)]
    kinetic = 0.5 * ca.sumsqr(ca.sqrt(J) * dphi)
    potential = ca.SX(0)
    for k in range(n):
        potential += g * sum(m[i] * lever(i, k) for i in range(k, n)) * cos_phi[k]
        potential -= g * m[k] * lp[k] * sin_phi[k]
        mu_kk = sum(m[i] * lever(i, k) ** 2 for i in range(k, n)) + m[k] * lp[k] ** 2
        kinetic += 0.5 * mu_kk * dphi[k] ** 2
        for j in range(k + 1, n):
            mu = sum(m[i] * lever(i, k) * lever(i, j) for i in range(j, n))
            nu = m[j] * lp[j] * length[k]
            # mu cos(phi_k - phi_j) - nu sin(phi_j - phi_k), twice (the pairs kj and jk)
            kinetic += (cos_phi[k] * (mu * cos_phi[j] - nu * sin_phi[j])
                        + sin_phi[k] * (mu * sin_phi[j] + nu * cos_phi[j])) * dphi[k] * dphi[j]
    M = ca.hessian(kinetic, dq)[0]
    Phi = ca.gradient(potential, q)
    # Lagrange: d/dt(M dq) - dT/dq + dV/dq = tau  =>  H = (dM/dt) dq - dT/dq
    H = ca.jtimes(ca.mtimes(M, dq), q, dq) - ca.gradient(kinetic, q)
    ddq = ca.solve(M, tau - H - Phi)

    # Eq. (2): d/dt (m_total * v_com) = grf - m_total g e_y
    momentum = m_total * ca.mtimes(J_com, dq)
    momentum_rate = ca.jtimes(momentum, q, dq) + m_total * ca.mtimes(J_com, ddq)
    grf = momentum_rate + ca.vertcat(0, m_total * g)

    # Eq. (3): the torque balance of the massless foot about the ankle gives
    # xi_x f_y = -s1 tau_1 (the CoP moment); the CoP is that moment over f_y.
    s1 = signs[0]
    cop_moment = -s1 * tau[0]
    cop = cop_moment / grf[1]

    # f_y is affine in tau: f_y = fy_free + fy_gain @ tau (exact, ddq is linear in tau)
    fy_gain = ca.jacobian(grf[1], tau)
    fy_free = ca.substitute(grf[1], tau, ca.DM.zeros(n))
    # The CoP condition cop(tau) = xi, multiplied by f_y, is one linear equation in tau:
    # cop_row @ tau = cop_rhs with cop_row = d(cop_moment)/d tau - xi fy_gain, cop_rhs = xi fy_free.
    cop_row = ca.jacobian(cop_moment, tau) - xi * fy_gain
    cop_rhs = xi * fy_free
    # ATR (Eq. 14): solve the CoP condition for tau_1, tau_2..tau_n unchanged
    rest = cop_rhs - (ca.mtimes(cop_row[1:], tau[1:]) if n > 1 else 0)
    tau1 = rest / cop_row[0]
    atr = ca.vertcat(tau1, tau[1:]) if n > 1 else tau1
    # UTR: cop_row @ (alpha tau) = cop_rhs
    utr = cop_rhs / ca.mtimes(cop_row, tau)

    push = ca.solve(M, J_com[0, :].T * p)

    return Symbolic(
        n=n, signs=signs, q=q, dq=dq, tau=tau, xi=xi, P=P, phi=phi, joints=joints, coms=coms,
        com=com, J_com=J_com, M=M, H=H, Phi=Phi, ddq=ddq, grf=grf, cop=cop, cop_moment=cop_moment,
        cop_row=cop_row, cop_rhs=cop_rhs, fy_free=fy_free,
        fy_gain=fy_gain, atr=atr, utr=utr, push=push, impulse=p, kinetic=kinetic, potential=potential,
    )


@lru_cache(maxsize=None)
def _functions(n: int, signs: tuple[int, ...]) -> dict[str, ca.Function]:
    s = symbolic(n, signs)
    q, dq, tau, xi, P, p = s.q, s.dq, s.tau, s.xi, s.P, s.impulse

    def fn(name, ins, outs, in_names, out_names):
        return ca.Function(name, ins + [P], outs, in_names + ["P"], out_names)

    return {
        "M": fn("M", [q], [s.M], ["q"], ["M"]),
        "H": fn("H", [q, dq], [s.H], ["q", "dq"], ["H"]),
        "Phi": fn("Phi", [q], [s.Phi], ["q"], ["Phi"]),
        "ddq": fn("ddq", [q, dq, tau], [s.ddq], ["q", "dq", "tau"], ["ddq"]),
        "kin": fn("kin", [q], [s.joints, s.coms, s.com, s.J_com], ["q"], ["joints", "coms", "com", "J_com"]),
        "grf": fn("grf", [q, dq, tau], [s.grf], ["q", "dq", "tau"], ["grf"]),
        "cop": fn("cop", [q, dq, tau], [s.cop], ["q", "dq", "tau"], ["cop"]),
        "atr": fn("atr", [q, dq, tau, xi], [s.atr], ["q", "dq", "tau", "xi"], ["tau_atr"]),
        "utr": fn("utr", [q, dq, tau, xi], [s.utr], ["q", "dq", "tau", "xi"], ["alpha"]),
        "push": fn("push", [q, p], [s.push], ["q", "p"], ["dq"]),
        "energy": fn("energy", [q, dq], [s.kinetic, s.potential], ["q", "dq"], ["T", "V"]),
    }


def _columns(x, n: int, name: str) -> tuple[np.ndarray, bool]:
    """(n,) -> (n, 1) or (B, n) -> (n, B); returns the array and whether it was batched."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 and n == 1:
        a = a.reshape(1)
    if a.ndim == 1:
        if a.shape[0] != n:
            raise ValueError(f"{name} must have {n} entries (one per link), got shape {a.shape}")
        return a.reshape(n, 1), False
    if a.ndim == 2 and a.shape[1] == n:
        return a.T, True
    raise ValueError(f"{name} must have shape ({n},) or (batch, {n}), got {a.shape}")


def _scalars(x, name: str) -> tuple[np.ndarray, bool]:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        return a.reshape(1, 1), False
    if a.ndim == 1:
        return a.reshape(1, -1), True
    raise ValueError(f"{name} must be a number or a 1-D array, got shape {a.shape}")


class Model:
    """Equations of motion, GRF, CoP, ATR, UTR and the impulse map of a :class:`Robot`.

    Every method takes numpy arrays: a state of shape ``(n,)`` or a batch of shape
    ``(B, n)`` (scalars: a number or shape ``(B,)``), and returns numpy arrays of
    the matching shape. All are thin calls of compiled ``casadi.Function``s.

    Units: q [rad], dq [rad/s], tau [N m] (generalised forces conjugate to q),
    xi [m] (ground x), p [kg m/s] (impulse along +x).
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        self.n = robot.n
        self.signs = robot.signs
        self.P = np.asarray(robot.parameters(), dtype=float)
        self.sym = symbolic(self.n, self.signs)
        self.functions = _functions(self.n, self.signs)

    def __repr__(self) -> str:
        return f"Model({self.robot.name!r}, n={self.n})"

    # ------------------------------------------------------------ plumbing
    def _eval(self, name: str, args: Sequence[tuple[object, str, str]], scalar: bool = False):
        """Evaluate function ``name``; args are (value, kind, label) with kind 'v' (n-vector) or 's' (scalar).

        Vector outputs come back as (rows,) or (B, rows); scalar outputs (``scalar=True``) as a number or (B,)."""
        cols, batched, batch = [], False, 1
        for value, kind, label in args:
            a, b = _columns(value, self.n, label) if kind == "v" else _scalars(value, label)
            batched |= b
            batch = max(batch, a.shape[1])
            cols.append(a)
        for a, (_, _, label) in zip(cols, args):
            if a.shape[1] not in (1, batch):
                raise ValueError(f"batch sizes differ: {label} has {a.shape[1]} rows, others {batch}")
        cols = [np.repeat(a, batch, axis=1) if a.shape[1] == 1 and batch > 1 else a for a in cols]
        out = self.functions[name](*cols, self.P)
        outs = out if isinstance(out, tuple) else (out,)
        result = []
        for o in outs:
            o = np.asarray(o)
            if scalar:
                result.append(o[0, :] if batched else o[0, 0])
            else:
                result.append(o.T if batched else o[:, 0])
        return result[0] if len(result) == 1 else tuple(result)

    # ------------------------------------------------------------- Eq. (1)
    def M(self, q) -> np.ndarray:
        """Inertia matrix M(q) [kg m^2], shape (n, n) (batched: (B, n, n))."""
        a, batched = _columns(q, self.n, "q")
        out = self.functions["M"](a, self.P)
        out = np.asarray(out)
        if not batched:
            return out
        return out.reshape(self.n, -1, self.n).transpose(1, 0, 2)

    def H(self, q, dq) -> np.ndarray:
        """Coriolis and centrifugal terms H(q, dq) [N m]."""
        return self._eval("H", [(q, "v", "q"), (dq, "v", "dq")])

    def Phi(self, q) -> np.ndarray:
        """Gravity terms Phi(q) = dV/dq [N m]; also the steady-state torque."""
        return self._eval("Phi", [(q, "v", "q")])

    def ddq(self, q, dq, tau) -> np.ndarray:
        """Forward dynamics: joint accelerations [rad/s^2] of Eq. (1)."""
        return self._eval("ddq", [(q, "v", "q"), (dq, "v", "dq"), (tau, "v", "tau")])

    def steady_torque(self, q) -> np.ndarray:
        """Torque that holds pose q at rest: tau_ss = Phi(q) [N m]."""
        return self.Phi(q)

    def effort(self, q):
        """Steady-state effort Phi(q)^T Phi(q) [N^2 m^2] (Eq. 15's cost)."""
        phi = np.asarray(self.Phi(q))
        return np.sum(phi**2, axis=-1)

    def energy(self, q, dq):
        """Total mechanical energy T + V [J] (V = 0 at the ankle height)."""
        T, V = self._eval("energy", [(q, "v", "q"), (dq, "v", "dq")], scalar=True)
        return T + V

    # ---------------------------------------------------------- kinematics
    def _kin(self, q):
        a, batched = _columns(q, self.n, "q")
        joints, coms, com, J_com = (np.asarray(v) for v in self.functions["kin"](a, self.P))
        return joints, coms, com, J_com, batched, a.shape[1]

    def joint_positions(self, q) -> np.ndarray:
        """Positions [m] of the ankle and joints 1..n (the last is the top of link n): (n+1, 2)."""
        joints, _, _, _, batched, B = self._kin(q)
        out = joints.reshape(2, B, self.n + 1).transpose(1, 2, 0)
        return out if batched else out[0]

    def link_coms(self, q) -> np.ndarray:
        """Centre of mass [m] of each link: (n, 2)."""
        _, coms, _, _, batched, B = self._kin(q)
        out = coms.reshape(2, B, self.n).transpose(1, 2, 0)
        return out if batched else out[0]

    def com(self, q) -> np.ndarray:
        """Overall CoM (x, y) [m]."""
        _, _, com, _, batched, _ = self._kin(q)
        return com.T if batched else com[:, 0]

    def com_jacobian(self, q) -> np.ndarray:
        """d com / d q [m/rad], shape (2, n)."""
        _, _, _, J, batched, B = self._kin(q)
        out = J.reshape(2, B, self.n).transpose(1, 0, 2)
        return out if batched else out[0]

    # --------------------------------------------------------- Eqs. (2)-(3)
    def grf(self, q, dq, tau) -> np.ndarray:
        """Ground reaction force (f_x, f_y) [N] on the foot from the ground."""
        return self._eval("grf", [(q, "v", "q"), (dq, "v", "dq"), (tau, "v", "tau")])

    def cop(self, q, dq, tau):
        """Center of Pressure xi_x [m] that torques tau produce in state (q, dq)."""
        return self._eval("cop", [(q, "v", "q"), (dq, "v", "dq"), (tau, "v", "tau")], scalar=True)

    # ------------------------------------------------------ ATR, UTR (III)
    def atr(self, q, dq, tau, xi) -> np.ndarray:
        """Ankle Torque Reduction (Eq. 14): ``tau`` with tau_1 replaced so that the CoP is at ``xi`` [m]."""
        return self._eval("atr", [(q, "v", "q"), (dq, "v", "dq"), (tau, "v", "tau"), (xi, "s", "xi")])

    def utr(self, q, dq, tau, xi):
        """Uniform Torque Reduction: the factor alpha with ``cop(q, dq, alpha * tau) == xi``."""
        return self._eval("utr", [(q, "v", "q"), (dq, "v", "dq"), (tau, "v", "tau"), (xi, "s", "xi")], scalar=True)

    # --------------------------------------------------------------- pushes
    def push(self, q, p) -> np.ndarray:
        """Joint velocities [rad/s] right after an impulse p [kg m/s] along +x at the CoM of the robot at rest."""
        return self._eval("push", [(q, "v", "q"), (p, "s", "p")])

    # ------------------------------------------------------- locked joints
    def locked(self, q) -> "Model":
        """The joint-locked one-link model of this robot in pose q: same total mass,
        same CoM, inertia about the ankle equal to the chain's ``M(q)[0, 0]``.

        Its single angle is the lean of the CoM from the vertical; the pose of the
        robot at rest is :meth:`locked_pose` (q)."""
        q = np.asarray(q, dtype=float)
        x, y = self.com(q)
        lc = math.hypot(x, y)
        mass = self.robot.total_mass
        inertia_ankle = float(self.M(q)[0, 0])
        link = Link(
            mass=mass,
            inertia=max(inertia_ankle - mass * lc**2, 0.0),
            length=lc,
            com=lc,
            sign=1,
            lower=-math.pi / 2,
            upper=math.pi / 2,
            name="locked",
        )
        robot = Robot(
            links=(link,), foot=self.robot.foot, rot=self.robot.rot, gravity=self.robot.gravity,
            name=f"{self.robot.name}-locked",
        )
        return Model(robot)

    def locked_pose(self, q) -> np.ndarray:
        """The angle [rad] of the joint-locked model for pose q: atan2(x_com, y_com), shape (1,)."""
        x, y = self.com(np.asarray(q, dtype=float))
        return np.array([math.atan2(x, y)])
