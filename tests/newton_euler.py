"""Plain-numpy reference for the planar n-link chain: recursive Newton-Euler.

An independent route to the physics of ``balance_opt.dynamics.model`` (which uses
CasADi and the Lagrangian). Nothing here imports CasADi or
``balance_opt.dynamics.model``; only the robot *description* is read.

Conventions (DESIGN.md):

* x forward, y up, z = x cross y out of the sagittal plane; the ankle is the
  origin, gravity is ``(0, -g)``.
* ``phi_i = sum_{k<=i} s_k theta_k`` leans link i toward +x, i.e. a positive
  ``phi`` is a *clockwise* rotation: the angular velocity about z of link i is
  ``omega_i = -dphi_i``.
* joint i at ``p_i = sum_{k<=i} l_k (sin phi_k, cos phi_k)``; CoM of link i at
  ``p_{i-1} + lc_i (sin phi_i, cos phi_i) + lp_i (cos phi_i, -sin phi_i)`` (lp = ``com_perp``).

Forces: ``f_i`` is the force link i receives from link i-1 (the foot for
i = 1) at ``p_{i-1}``; ``u_i`` the physical torque about z it receives there.
By virtual work the power of joint k is ``u_k (omega_k - omega_{k-1}) =
-s_k u_k dtheta_k``, so the generalised force conjugate to theta_k is
``tau_k = -s_k u_k``. (The test suite checks this with an energy-rate test.)

The massless foot transmits the ground's force unchanged, so the ground
reaction force is ``f_1``; the moment balance of the foot about the ankle,
``-u_1 + xi f_y = 0``, gives the CoP ``xi = u_1 / f_y``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Chain", "NEResult", "inverse_dynamics", "mass_matrix", "gravity_terms", "coriolis_terms",
           "forward_dynamics", "kinematics", "com", "com_jacobian", "energy", "random_robot"]


def _zcross(w: float, r: np.ndarray) -> np.ndarray:
    """(0, 0, w) x (r_x, r_y, 0), planar part."""
    return np.array([-w * r[1], w * r[0]])


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    """z component of (a, 0) x (b, 0)."""
    return float(a[0] * b[1] - a[1] * b[0])


@dataclass(frozen=True)
class Chain:
    """Numbers of an n-link chain, read straight from the robot description."""

    m: np.ndarray
    J: np.ndarray
    l: np.ndarray
    lc: np.ndarray
    s: np.ndarray
    g: float
    lp: np.ndarray | None = None  # perpendicular CoM offsets (None: all zero)

    @classmethod
    def from_robot(cls, robot) -> "Chain":
        links = robot.links
        return cls(
            m=np.array([k.mass for k in links], float),
            J=np.array([k.inertia for k in links], float),
            l=np.array([k.length for k in links], float),
            lc=np.array([k.com for k in links], float),
            s=np.array([k.sign for k in links], float),
            g=float(robot.gravity),
            lp=np.array([getattr(k, "com_perp", 0.0) for k in links], float),
        )

    @property
    def n(self) -> int:
        return len(self.m)


@dataclass(frozen=True)
class NEResult:
    tau: np.ndarray  # generalised forces conjugate to q (n)
    u: np.ndarray  # physical joint torques about z, on link i from link i-1 (n)
    forces: np.ndarray  # (n, 2): force on link i from link i-1 at p_{i-1}
    grf: np.ndarray  # (2,) = forces[0]
    cop: float  # u_1 / f_y


def kinematics(chain: Chain, q, dq=None):
    """Absolute angles, joint positions (n+1, 2), link CoMs (n, 2) and, with dq,
    link angular rates dphi (n) and CoM velocities (n, 2)."""
    q = np.asarray(q, float).reshape(chain.n)
    phi = np.cumsum(chain.s * q)
    e = np.stack([np.sin(phi), np.cos(phi)], axis=1)  # unit vectors along the links
    joints = np.zeros((chain.n + 1, 2))
    joints[1:] = np.cumsum(chain.l[:, None] * e, axis=0)
    lp = np.zeros(chain.n) if chain.lp is None else chain.lp
    normals = np.stack([np.cos(phi), -np.sin(phi)], axis=1)  # perpendicular to the links, +x when upright
    coms = joints[:-1] + chain.lc[:, None] * e + lp[:, None] * normals
    if dq is None:
        return phi, joints, coms
    dphi = np.cumsum(chain.s * np.asarray(dq, float).reshape(chain.n))
    de = np.stack([np.cos(phi), -np.sin(phi)], axis=1) * dphi[:, None]  # d/dt of the unit vectors
    vjoints = np.zeros((chain.n + 1, 2))
    vjoints[1:] = np.cumsum(chain.l[:, None] * de, axis=0)
    dnormals = -e * dphi[:, None]  # d/dt of the normals
    vcoms = vjoints[:-1] + chain.lc[:, None] * de + lp[:, None] * dnormals
    return phi, joints, coms, dphi, vcoms


def com(chain: Chain, q) -> np.ndarray:
    _, _, coms = kinematics(chain, q)
    return chain.m @ coms / chain.m.sum()


def com_jacobian(chain: Chain, q) -> np.ndarray:
    """d com / d q (2, n): column k is the CoM velocity for dq = e_k."""
    cols = []
    for k in range(chain.n):
        _, _, _, _, v = kinematics(chain, q, np.eye(chain.n)[k])
        cols.append(chain.m @ v / chain.m.sum())
    return np.array(cols).T


def energy(chain: Chain, q, dq) -> tuple[float, float]:
    """Kinetic and potential energy [J] from positions and velocities (V = 0 at ankle height)."""
    _, _, coms, dphi, vcoms = kinematics(chain, q, dq)
    T = 0.5 * float(np.sum(chain.m * np.sum(vcoms**2, axis=1)) + np.sum(chain.J * dphi**2))
    V = float(chain.g * chain.m @ coms[:, 1])
    return T, V


def inverse_dynamics(chain: Chain, q, dq, ddq, gravity: bool = True) -> NEResult:
    """Recursive Newton-Euler: joint forces and torques that produce ddq in state (q, dq)."""
    n = chain.n
    q = np.asarray(q, float).reshape(n)
    dq = np.asarray(dq, float).reshape(n)
    ddq = np.asarray(ddq, float).reshape(n)
    phi, joints, coms = kinematics(chain, q)
    omega = -np.cumsum(chain.s * dq)  # about z
    alpha = -np.cumsum(chain.s * ddq)
    g_vec = np.array([0.0, -chain.g if gravity else 0.0])

    # forward pass: accelerations of the CoMs
    a_joint = np.zeros(2)  # the ankle is fixed
    a_com = np.zeros((n, 2))
    for i in range(n):
        r_c = coms[i] - joints[i]
        r_j = joints[i + 1] - joints[i]
        a_com[i] = a_joint + _zcross(alpha[i], r_c) - omega[i] ** 2 * r_c
        a_joint = a_joint + _zcross(alpha[i], r_j) - omega[i] ** 2 * r_j

    # backward pass: Newton and Euler (about the CoM) for each link
    f = np.zeros((n + 1, 2))  # f[n] = 0: nothing above the top link
    u = np.zeros(n + 1)
    for i in reversed(range(n)):
        f[i] = chain.m[i] * (a_com[i] - g_vec) + f[i + 1]
        # J alpha = u_i - u_{i+1} + (p_{i-1} - c_i) x f_i + (p_i - c_i) x (-f_{i+1})
        u[i] = (chain.J[i] * alpha[i] + u[i + 1]
                - _cross(joints[i] - coms[i], f[i]) + _cross(joints[i + 1] - coms[i], f[i + 1]))
    u = u[:n]
    tau = -chain.s * u
    grf = f[0].copy()
    with np.errstate(divide="ignore", invalid="ignore"):  # f_y = 0 happens in the g = 0 columns of M
        cop = float(np.float64(u[0]) / grf[1])
    return NEResult(tau=tau, u=u, forces=f[:n].copy(), grf=grf, cop=cop)


def mass_matrix(chain: Chain, q) -> np.ndarray:
    n = chain.n
    return np.array([inverse_dynamics(chain, q, np.zeros(n), e, gravity=False).tau for e in np.eye(n)]).T


def gravity_terms(chain: Chain, q) -> np.ndarray:
    n = chain.n
    return inverse_dynamics(chain, q, np.zeros(n), np.zeros(n)).tau


def coriolis_terms(chain: Chain, q, dq) -> np.ndarray:
    n = chain.n
    return inverse_dynamics(chain, q, dq, np.zeros(n), gravity=False).tau


def forward_dynamics(chain: Chain, q, dq, tau) -> np.ndarray:
    """ddq with M ddq = tau - (H + Phi), all from Newton-Euler."""
    n = chain.n
    bias = inverse_dynamics(chain, q, dq, np.zeros(n)).tau
    return np.linalg.solve(mass_matrix(chain, q), np.asarray(tau, float).reshape(n) - bias)


# ------------------------------------------------------------- test helpers
def random_robot(rng: np.random.Generator, n: int, signs=None, perp: bool = False):
    """A random, well-conditioned n-link robot with random joint signs (``perp``: with
    random perpendicular CoM offsets too, drawn after everything else)."""
    from balance_opt.robot.model import Link, Robot

    links = []
    for i in range(n):
        length = rng.uniform(0.2, 1.0)
        links.append(Link(
            mass=rng.uniform(0.5, 30.0),
            inertia=rng.uniform(0.01, 2.0),
            length=length,
            com=rng.uniform(0.1, 0.9) * length,
            sign=int(rng.choice([-1, 1])) if signs is None else int(signs[i]),
            name=f"link{i + 1}",
        ))
    gravity = rng.uniform(9.0, 10.0)
    if perp:
        from dataclasses import replace

        links = [replace(link, com_perp=rng.uniform(-0.3, 0.3) * link.length) for link in links]
    return Robot(links=tuple(links), gravity=gravity, name=f"random{n}")
