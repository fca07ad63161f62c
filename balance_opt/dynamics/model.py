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
from functools import cached_property, lru_cache
from typing import Any, Sequence

import casadi as ca
import numpy as np

from balance_opt._util.limits import LARGE_ROBOT_LINKS
from balance_opt.dynamics.native import NativeFunction, native_functions
from balance_opt.robot.model import Link, Robot

__all__ = ["Model", "Symbolic", "parameter_count", "symbolic", "spd_solve", "compile_notice", "C_BYTES_PER_LINK2"]

# The C source of one compiled simulation grows about as n^2 (measured: 0.05 MB at 3 links, 0.94 MB at 12,
# 3.2 MB at 20), its generation and compilation faster (a 0.2 MB source: 3 s with gcc -O3).
C_BYTES_PER_LINK2 = 7000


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


def compile_notice(n: int) -> str | None:
    """The notice for a robot whose simulations take minutes to generate and compile the first time.

    Parameters
    ----------
    n : int
        The robot's links.

    Returns
    -------
    str or None
        ``"<n> links (...): ... may take minutes ..."`` (with the estimated size of the C source), to
        follow "the robot has", for more than ``LARGE_ROBOT_LINKS`` (:mod:`balance_opt._util.limits`)
        links; None for a smaller robot.
    """
    if n <= LARGE_ROBOT_LINKS:
        return None
    size = C_BYTES_PER_LINK2 * n * n / 1e6
    return (f"{n} links (more than {LARGE_ROBOT_LINKS}): generating and compiling its simulations (about {size:.0f} MB "
            f"of C each) may take minutes the first time; the compiled libraries are cached afterwards")


def parameter_count(n: int) -> int:
    """Length of the parameter vector of an n-link chain: ``[m, J, l, lc, g, lp]`` (5n + 1)."""
    return 5 * n + 1


def _split_parameters(P: ca.SX, n: int):
    return P[0:n], P[n : 2 * n], P[2 * n : 3 * n], P[3 * n : 4 * n], P[4 * n], P[4 * n + 1 : 5 * n + 1]


def spd_solve(M: ca.SX, b: ca.SX) -> ca.SX:
    """``M^-1 b`` for a symmetric positive definite M (a mass matrix) by its LDL^T factorisation, written out.

    Only M's lower triangle is read. Without pivoting (none is needed where M is positive definite) the
    factorisation of an n x n matrix is about n^3 / 6 multiplications and no square root, where CasADi's
    general ``solve`` of a symbolic matrix (a QR factorisation) takes about twice the operations at n = 3 and
    three times at n = 6; every evaluation of the dynamics in a compiled simulation pays it.

    Parameters
    ----------
    M : casadi.SX
        Symmetric positive definite, n x n.
    b : casadi.SX
        Right-hand sides, n x k.

    Returns
    -------
    casadi.SX
        The solution, n x k.
    """
    n = M.size1()
    L: list[list[Any]] = [[None] * n for _ in range(n)]
    D: list[Any] = []
    for j in range(n):
        D.append(M[j, j] - sum((L[j][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0)))
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))) / D[j]
    columns = []
    for c in range(b.size2()):
        y: list = []
        for i in range(n):  # L y = b
            y.append(b[i, c] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0)))
        x: list = [None] * n
        for i in reversed(range(n)):  # D L^T x = y
            x[i] = y[i] / D[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))
        columns.append(ca.vertcat(*x))
    return ca.horzcat(*columns)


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
    ddq = spd_solve(M, tau - H - Phi)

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

    push = spd_solve(M, J_com[0, :].T * p)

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

    x, f = ca.vertcat(q, dq), ca.vertcat(dq, s.ddq)  # the state and its rate, Eq. (1)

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
        "linearised": fn("linearised", [q, dq, tau], [ca.jacobian(f, x), ca.jacobian(f, tau)], ["q", "dq", "tau"],
                         ["A", "B"]),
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


NATIVE_BATCH = 8  # a batch of at most this many points is evaluated point by point by the native call
NATIVE_AFTER = 200  # single-point calls of one Model through CasADi before its functions are compiled


class Model:
    """Equations of motion, GRF, CoP, ATR, UTR and the impulse map of a :class:`Robot`.

    Every method takes numpy arrays: a state of shape ``(n,)`` or a batch of shape
    ``(B, n)`` (scalars: a number or shape ``(B,)``), and returns numpy arrays of
    the matching shape. All are thin calls of compiled CasADi functions (``casadi.Function``): a single
    point goes straight into their generated C (:mod:`balance_opt.dynamics.native`, a few microseconds a
    call; compiled, or loaded from the cache, after ``NATIVE_AFTER`` single-point calls), and so does a
    batch of up to ``NATIVE_BATCH`` points, point by point; a larger batch goes through CasADi.

    Units: q [rad], dq [rad/s], tau [N m] (generalised forces conjugate to q),
    xi [m] (ground x), p [kg m/s] (impulse along +x).

    Parameters
    ----------
    robot : Robot
        The robot whose dynamics are built (symbolically once per number of links and joint signs;
        the robot's numbers enter as a parameter vector, :meth:`Robot.parameters`).

    Attributes
    ----------
    robot : Robot
        The robot.
    n : int
        Its number of links (= joints = generalised coordinates).
    signs : tuple of int
        Its joint signs.
    P : ndarray
        Its parameter vector, shape (5n + 1,) (:meth:`Robot.parameters`).
    sym : Symbolic
        The symbolic expressions (CasADi SX) of the chain layout.
    functions : dict of casadi.Function
        The functions behind the methods, by name (``"M"``, ``"cop"``, ``"atr"``, ...).

    Examples
    --------
    In static equilibrium the CoP lies under the overall CoM:

    >>> import numpy as np
    >>> from balance_opt import Model, Robot
    >>> model = Model(Robot.atlas())
    >>> q = np.array([0.3546, 1.2473, 1.6096])  # [rad]
    >>> tau = model.steady_torque(q)  # Phi(q) [N m]
    >>> bool(np.isclose(model.cop(q, np.zeros(3), tau), model.com(q)[0]))
    True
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

    def _point_function(self, name: str) -> NativeFunction | None:
        """The native function of a single-point call of ``name``; None while this model has made fewer than
        ``NATIVE_AFTER`` such calls (a few CasADi calls cost less than compiling) or where none exists."""
        native = self.__dict__.get("_native")
        if native is None:
            self._point_calls = getattr(self, "_point_calls", 0) + 1
            if self._point_calls <= NATIVE_AFTER:
                return None
            native = self._native
        return native.get(name)

    @cached_property
    def _native(self) -> dict[str, NativeFunction]:
        """The functions called straight into their compiled code for single points (compiled on first use;
        empty where nothing can be compiled, and for a robot of more than ``LARGE_ROBOT_LINKS`` links, whose
        compile would take minutes for calls that CasADi makes in tens of microseconds)."""
        if self.n > LARGE_ROBOT_LINKS:
            return {}
        tag = "".join("p" if s > 0 else "m" for s in self.signs)
        return native_functions(f"model_n{self.n}_{tag}", list(self.functions.values()), fixed=[self.P])

    # ------------------------------------------------------------ plumbing
    def _eval(self, name: str, args: Sequence[tuple[object, str, str]], scalar: bool = False):
        """Evaluate function ``name``; args are (value, kind, label) with kind 'v' (n-vector) or 's' (scalar).

        Vector outputs come back as (rows,) or (B, rows); scalar outputs (``scalar=True``) as a number or (B,)."""
        points, point = [], (self.n,)
        for value, kind, _ in args:
            a = np.asarray(value, dtype=float)
            if a.shape != (point if kind == "v" else ()) and not (kind == "v" and a.ndim == 0 and self.n == 1):
                break
            points.append(a)
        else:  # a single point: straight into the compiled code (a few us, not 60-110)
            native = self._point_function(name)
            if native is not None:
                values = native(*points)
                if len(values) == 1:
                    return values[0][0] if scalar else values[0]  # a numpy scalar, as CasADi's path gives
                return tuple(v[0] for v in values) if scalar else tuple(values)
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
        native = self._point_function(name) if batch <= NATIVE_BATCH else None
        if native is not None:  # a small batch: point by point into the compiled code (CasADi's call costs more)
            per_point = [native(*(a[:, j] for a in cols)) for j in range(batch)]
            stacked = [np.stack([values[k] for values in per_point]) for k in range(len(per_point[0]))]
            result = [(o[:, 0] if batched else o[0, 0]) if scalar else (o if batched else o[0]) for o in stacked]
            return result[0] if len(result) == 1 else tuple(result)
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
        """The inertia matrix M(q) of Eq. (1).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).

        Returns
        -------
        ndarray
            M(q) [kg m^2], symmetric positive definite, shape (n, n) (batched: (B, n, n)).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> model.M(q).shape
        (3, 3)
        """
        native = self._point_function("M") if np.shape(q) == (self.n,) else None
        if native is not None:
            return native(np.asarray(q, dtype=float))[0].reshape((self.n, self.n), order="F")
        a, batched = _columns(q, self.n, "q")
        out = self.functions["M"](a, self.P)
        out = np.asarray(out)
        if not batched:
            return out
        return out.reshape(self.n, -1, self.n).transpose(1, 0, 2)

    def H(self, q, dq) -> np.ndarray:
        """The Coriolis and centrifugal terms H(q, dq) of Eq. (1).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).
        dq : array_like
            Joint rates [rad/s], shape (n,) or (B, n).

        Returns
        -------
        ndarray
            H(q, dq) [N m], shape (n,) (batched: (B, n)); zero at rest.

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> model.H(q, np.zeros(3))
        array([0., 0., 0.])
        """
        return self._eval("H", [(q, "v", "q"), (dq, "v", "dq")])

    def Phi(self, q) -> np.ndarray:
        """The gravity terms Phi(q) = dV/dq of Eq. (1), also the torque that holds the pose at rest.

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).

        Returns
        -------
        ndarray
            Phi(q) [N m], shape (n,) (batched: (B, n)).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> bool(np.allclose(model.Phi(np.zeros(3)), 0))  # upright: no gravity torque
        True
        >>> model.Phi(q).round(1)  # leaning forward: the ankle torque holds the body back
        array([ -22.5,  -98.1, -128.7])
        """
        return self._eval("Phi", [(q, "v", "q")])

    def ddq(self, q, dq, tau) -> np.ndarray:
        """Forward dynamics: the joint accelerations of Eq. (1), ``M^-1 (tau - H - Phi)``.

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).
        dq : array_like
            Joint rates [rad/s], shape (n,) or (B, n).
        tau : array_like
            Generalised forces conjugate to q [N m], shape (n,) or (B, n).

        Returns
        -------
        ndarray
            ddq [rad/s^2], shape (n,) (batched: (B, n)).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> bool(np.allclose(model.ddq(q, np.zeros(3), model.Phi(q)), 0))  # at rest it stays at rest
        True
        """
        return self._eval("ddq", [(q, "v", "q"), (dq, "v", "dq"), (tau, "v", "tau")])

    def linearised(self, q, dq, tau) -> tuple[np.ndarray, np.ndarray]:
        """The Jacobians of Eq. (1) as a first-order system, d/dt x = f(x, tau) with x = (q, dq), at one point.

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,).
        dq : array_like
            Joint rates [rad/s], shape (n,).
        tau : array_like
            Joint torques [N m], shape (n,).

        Returns
        -------
        A : ndarray
            df/dx, shape (2n, 2n), in the SI units of x: ``[[0, I], [d ddq/dq, d ddq/d dq]]``, its lower blocks in
            [1/s^2] (rad/s^2 per rad) and [1/s] (rad/s^2 per rad/s), the upper right I [-].
        B : ndarray
            df/dtau, shape (2n, n): 0 in its upper half, d ddq/d tau [rad/s^2 per N m] in its lower half.

        Raises
        ------
        ValueError
            An argument that is not a single point of n entries.

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # [rad]
        >>> A, B = model.linearised(q, np.zeros(3), model.Phi(q))
        >>> A.shape, B.shape, bool(np.array_equal(A[:3], np.c_[np.zeros((3, 3)), np.eye(3)]))
        ((6, 6), (6, 3), True)
        """
        args = []
        for value, label in ((q, "q"), (dq, "dq"), (tau, "tau")):
            a, batched = _columns(value, self.n, label)
            if batched:
                raise ValueError(f"{label} must be one point of shape ({self.n},), got a batch of shape "
                                 f"{np.shape(value)}")
            args.append(a[:, 0])
        native = self._point_function("linearised")
        if native is not None:  # straight into the compiled code (a few us, not about 120)
            A, B = (o.reshape(shape, order="F") for o, shape in zip(native(*args), native.shape_out))
            return A, B
        A, B = self.functions["linearised"](*args, self.P)
        return np.asarray(A), np.asarray(B)

    def steady_torque(self, q) -> np.ndarray:
        """The torque that holds pose q at rest: tau_ss = Phi(q).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).

        Returns
        -------
        ndarray
            tau_ss [N m], shape (n,) (batched: (B, n)).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> model.steady_torque(q).round(1)
        array([ -22.5,  -98.1, -128.7])
        """
        return self.Phi(q)

    def effort(self, q):
        """The steady-state effort Phi(q)^T Phi(q), the cost of Eq. (15).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).

        Returns
        -------
        float or ndarray
            The effort [N^2 m^2]: a number (batched: shape (B,)).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> round(float(model.effort(q)))
        26691
        """
        phi = np.asarray(self.Phi(q))
        return np.sum(phi**2, axis=-1)

    def energy(self, q, dq):
        """The total mechanical energy T + V (V = 0 at the ankle height).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).
        dq : array_like
            Joint rates [rad/s], shape (n,) or (B, n).

        Returns
        -------
        float or ndarray
            T + V [J]: a number (batched: shape (B,)).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> bool(model.energy(q, np.zeros(3)) < model.energy(np.zeros(3), np.zeros(3)))  # lower than upright
        True
        """
        T, V = self._eval("energy", [(q, "v", "q"), (dq, "v", "dq")], scalar=True)
        return T + V

    # ---------------------------------------------------------- kinematics
    def _kin(self, q):
        """(joints, coms, com, J_com, batched, B) of ``q`` (a single point, or a batch of one, by the native call
        where there is one: a batch of one point has the single point's output columns)."""
        native = self._point_function("kin") if np.shape(q) in ((self.n,), (1, self.n)) else None
        if native is not None:
            outs = native(np.asarray(q, dtype=float).reshape(self.n))
            joints, coms, com, J_com = (o.reshape(shape, order="F") for o, shape in zip(outs, native.shape_out))
            return joints, coms, com, J_com, np.ndim(q) == 2, 1
        return self._kin_casadi(q)

    def _kin_casadi(self, q):
        """:meth:`_kin` by CasADi's call."""
        a, batched = _columns(q, self.n, "q")
        joints, coms, com, J_com = (np.asarray(v) for v in self.functions["kin"](a, self.P))
        return joints, coms, com, J_com, batched, a.shape[1]

    def joint_positions(self, q) -> np.ndarray:
        """The positions of the ankle and of joints 1..n (the last is the top of link n).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).

        Returns
        -------
        ndarray
            (x, y) [m] per point, ankle first, shape (n+1, 2) (batched: (B, n+1, 2)).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> model.joint_positions(np.zeros(3))[-1]  # upright: the top of the torso
        array([0.   , 1.598])
        """
        joints, _, _, _, batched, B = self._kin(q)
        out = joints.reshape(2, B, self.n + 1).transpose(1, 2, 0)
        return out if batched else out[0]

    def link_coms(self, q) -> np.ndarray:
        """The centre of mass of each link.

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).

        Returns
        -------
        ndarray
            (x, y) [m] per link, shape (n, 2) (batched: (B, n, 2)).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> model.link_coms(np.zeros(3))[0]  # the shanks' CoM, 0.230 m above the ankle
        array([0.  , 0.23])
        """
        _, coms, _, _, batched, B = self._kin(q)
        out = coms.reshape(2, B, self.n).transpose(1, 2, 0)
        return out if batched else out[0]

    def com(self, q) -> np.ndarray:
        """The overall centre of mass (CoM).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).

        Returns
        -------
        ndarray
            (x, y) [m], shape (2,) (batched: (B, 2)).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> model.com(q).round(3)
        array([0.026, 0.76 ])
        """
        native = self._point_function("kin") if np.shape(q) in ((self.n,), (1, self.n)) else None
        if native is not None:  # the CoM alone: no reshaping of the other outputs
            com = native(np.asarray(q, dtype=float).reshape(self.n))[2]
            return com[None, :] if np.ndim(q) == 2 else com
        _, _, com, _, batched, _ = self._kin_casadi(q)  # (a single point counted once, above)
        return com.T if batched else com[:, 0]

    def com_jacobian(self, q) -> np.ndarray:
        """The Jacobian of the overall CoM with respect to the joint angles, d com / d q.

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).

        Returns
        -------
        ndarray
            [m/rad], shape (2, n) (batched: (B, 2, n)); row 0 is x, row 1 is y.

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> model.com_jacobian(q).shape
        (2, 3)
        """
        _, _, _, J, batched, B = self._kin(q)
        out = J.reshape(2, B, self.n).transpose(1, 0, 2)
        return out if batched else out[0]

    # --------------------------------------------------------- Eqs. (2)-(3)
    def grf(self, q, dq, tau) -> np.ndarray:
        """The ground reaction force on the foot from the ground, Eq. (2).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).
        dq : array_like
            Joint rates [rad/s], shape (n,) or (B, n).
        tau : array_like
            Generalised forces conjugate to q [N m], shape (n,) or (B, n).

        Returns
        -------
        ndarray
            (f_x, f_y) [N], shape (2,) (batched: (B, 2)); at rest f_y is the weight.

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> round(float(model.grf(q, np.zeros(3), model.Phi(q))[1]), 1)  # f_y: 88.017 kg * 9.81 m/s^2
        863.4
        """
        return self._eval("grf", [(q, "v", "q"), (dq, "v", "dq"), (tau, "v", "tau")])

    def cop(self, q, dq, tau):
        """The Center of Pressure that torques tau produce in state (q, dq), Eq. (3).

        ``xi = -s_1 tau_1 / f_y`` (with the generalised-force convention of ``tau``; the paper's Eq. (3)
        has the opposite sign of tau_1). Where ``f_y <= 0`` the foot would lift and the value means nothing.

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).
        dq : array_like
            Joint rates [rad/s], shape (n,) or (B, n).
        tau : array_like
            Generalised forces conjugate to q [N m], shape (n,) or (B, n).

        Returns
        -------
        float or ndarray
            xi_x on the ground x axis [m]: a number (batched: shape (B,)).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> round(float(model.cop(q, np.zeros(3), model.Phi(q))), 4)  # at rest: under the CoM
        0.0261
        """
        return self._eval("cop", [(q, "v", "q"), (dq, "v", "dq"), (tau, "v", "tau")], scalar=True)

    # ------------------------------------------------------ ATR, UTR (III)
    def atr(self, q, dq, tau, xi) -> np.ndarray:
        """Ankle Torque Reduction (Eq. 14): ``tau`` with tau_1 replaced so that the CoP is at ``xi``.

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).
        dq : array_like
            Joint rates [rad/s], shape (n,) or (B, n).
        tau : array_like
            Generalised forces conjugate to q [N m], shape (n,) or (B, n).
        xi : float or array_like
            The CoP to put the torques at, on the ground x axis [m]: a number or shape (B,).

        Returns
        -------
        ndarray
            The torques [N m], shape (n,) (batched: (B, n)): tau_2..tau_n unchanged.

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> dq = model.push(q, 30.0)  # right after a 30 kg m/s push
        >>> tau = model.atr(q, dq, model.Phi(q), 0.18)
        >>> round(float(model.cop(q, dq, tau)), 6)
        0.18
        """
        return self._eval("atr", [(q, "v", "q"), (dq, "v", "dq"), (tau, "v", "tau"), (xi, "s", "xi")])

    def utr(self, q, dq, tau, xi):
        """Uniform Torque Reduction: the factor alpha with ``cop(q, dq, alpha * tau) == xi``.

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).
        dq : array_like
            Joint rates [rad/s], shape (n,) or (B, n).
        tau : array_like
            Generalised forces conjugate to q [N m], shape (n,) or (B, n).
        xi : float or array_like
            The CoP to put the torques at, on the ground x axis [m]: a number or shape (B,).

        Returns
        -------
        float or ndarray
            alpha [-]: a number (batched: shape (B,)); meaningful (a reduction) within [0, 1].

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> tau = model.Phi(q)
        >>> alpha = model.utr(q, np.zeros(3), tau, 0.02)  # the CoP from 0.026 m back to 0.02 m
        >>> round(float(alpha), 3), round(float(model.cop(q, np.zeros(3), alpha * tau)), 6)
        (0.348, 0.02)
        """
        return self._eval("utr", [(q, "v", "q"), (dq, "v", "dq"), (tau, "v", "tau"), (xi, "s", "xi")], scalar=True)

    # --------------------------------------------------------------- pushes
    def push(self, q, p) -> np.ndarray:
        """The joint rates right after an impulse p along +x at the CoM of the robot at rest.

        ``dq+ = M(q)^-1 J_com,x(q)^T p`` (the paper's push; other pushes: :class:`~balance_opt.options.Push`).

        Parameters
        ----------
        q : array_like
            Joint angles [rad], shape (n,) or a batch (B, n).
        p : float or array_like
            The impulse [kg m/s], > 0 toward the toes: a number or shape (B,).

        Returns
        -------
        ndarray
            dq+ [rad/s], shape (n,) (batched: (B, n)).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
        >>> model.push(q, 30.0).round(3)
        array([ 0.712,  0.424, -0.328])
        >>> model.push(q, [30.0, -30.0]).shape  # a batch of two pushes
        (2, 3)
        """
        return self._eval("push", [(q, "v", "q"), (p, "s", "p")])

    # ------------------------------------------------------- locked joints
    def locked(self, q) -> "Model":
        """The joint-locked one-link model of this robot in pose q (the paper's Fig. 1, right).

        The same total mass and CoM, and an inertia about the ankle equal to the chain's ``M(q)[0, 0]``.
        Its single angle is the lean of the CoM from the vertical; the pose of the
        robot at rest is :meth:`locked_pose` (q).

        Parameters
        ----------
        q : array_like
            The pose the joints are locked in [rad], shape (n,).

        Returns
        -------
        Model
            The model of the one-link robot ``<name>-locked`` (same foot, RoT and gravity).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # [rad]
        >>> lump = model.locked(q)
        >>> lump.n, bool(np.allclose(lump.com(model.locked_pose(q)), model.com(q)))
        (1, True)
        """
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
        """The angle of the joint-locked model for pose q: the lean of the CoM, atan2(x_com, y_com).

        Parameters
        ----------
        q : array_like
            The pose of the chain [rad], shape (n,).

        Returns
        -------
        ndarray
            The locked model's angle [rad], shape (1,).

        Examples
        --------
        >>> from balance_opt import Model, Robot
        >>> Model(Robot.atlas()).locked_pose([0.3546, 1.2473, 1.6096]).round(4)
        array([0.0343])
        """
        x, y = self.com(np.asarray(q, dtype=float))
        return np.array([math.atan2(x, y)])
