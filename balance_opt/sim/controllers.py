"""Default-law controllers: the law the switching of Fig. 3 applies while its CoP is inside the RoT.

A controller gives the default torques ``tau_d(q, dq)`` [N m]; the strategy (:mod:`balance_opt.sim.strategies`)
adapts them where their CoP leaves the Region of Trust, so every strategy composes with every
controller (ATR on top of PD: ``Simulator(model, q, "atr", controller="pd")``). A controller has two
halves:

* :meth:`Controller.design` (numeric, once per setpoint): the gain ``K`` (n x 2n) and the steady torque
  ``tau_ref`` [N m] that the compiled rollout takes at call time (``theta``), so one compiled function
  serves every pose and robot;
* :meth:`Controller.torques` (symbolic, once per chain layout): ``tau_d`` as a CasADi expression of the
  state and of those call-time values (:class:`ControlInput`), compiled into the rollout. The base
  class's is the linear feedback ``tau_d = tau_ref - K (x - x_ref)``, ``x = (q, dq)``, ``x_ref = (q_ref, 0)``.

Built-ins:

* ``lqr``: the paper's default law, ``K`` the LQR gain of the linearisation of Eq. (1) about
  ``(q_ref, 0, Phi(q_ref))`` with the weights of :class:`~balance_opt.options.LQRDesign`
  (:class:`~balance_opt.dynamics.lqr.LQR`); the default, exactly today's law;
* ``pd``: joint-space PD with gravity compensation at the setpoint (:class:`JointPD`),
  ``tau_d = Phi(q_ref) - Kp (q - q_ref) - Kd dq`` with diagonal ``Kp`` [N m/rad] and ``Kd`` [N m s/rad];
* ``dcm``: capture-point (DCM) control of the CoP (:class:`CapturePoint`);
* ``qp``: a CoP-constrained balance QP (:class:`BalanceQP`), the per-step whole-body QP of momentum-based
  controllers: the torques whose accelerations are nearest to the LQR law's, with the CoP in the RoT, a least
  vertical load and optionally friction and torque bounds, solved exactly in the rollout
  (:mod:`balance_opt.sim.qp`);
* ``hip``: the hip strategy of the centroidal moment pivot (:class:`HipCMP`): the ``dcm`` law, and where its
  CoP saturates at the RoT edge, a hip torque whose centroidal angular momentum puts the CMP where the DCM law
  wants it.

``linear = True`` (the base class's) says the torques are exactly ``tau_ref - K (x - x_ref)`` with the
designed K, which the bound search's closed-form t = 0+ crossings rely on
(:func:`balance_opt.bounds.fast.t0_applies`); a controller that overrides :meth:`Controller.torques` sets
it False.

The registry (:func:`register`, :func:`get`, :func:`names`) maps names to controllers and loads a user's
controller from a Python file (``path/to/file.py:Name``), the same machinery as the strategies'
(:mod:`balance_opt.sim.plugins`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import casadi as ca
import numpy as np

from balance_opt.dynamics.lqr import LQR, linearise
from balance_opt.dynamics.model import Model, Symbolic
from balance_opt.errors import ControlError, ControllerError
from balance_opt.options import LQRDesign
from balance_opt.sim.plugins import Registry, file_digest
from balance_opt.sim.qp import least_distance

__all__ = ["Controller", "ControlInput", "Feedback", "LQRControl", "JointPD", "CapturePoint", "BalanceQP", "HipCMP",
           "register", "get", "names", "builtin_names", "digest", "DEFAULT"]


@dataclass(frozen=True)
class ControlInput:
    """What a controller's :meth:`Controller.torques` sees (all CasADi SX): the state and the design.

    Parameters
    ----------
    n : int
        The number of joints.
    signs : tuple of int
        The joint signs s_k (+1 or -1).
    q : casadi.SX
        Joint angles [rad], n x 1.
    dq : casadi.SX
        Joint rates [rad/s], n x 1.
    q_ref : casadi.SX
        The setpoint [rad], n x 1.
    K : casadi.SX
        The designed gain (:meth:`Controller.design`), n x 2n, acting on ``x - x_ref`` [N m/rad | N m s/rad].
    tau_ref : casadi.SX
        The designed steady torque [N m], n x 1 (``Phi(q_ref)`` for the built-ins).
    lo, hi : casadi.SX
        The RoT's heel and toe edges [m].
    P : casadi.SX
        The robot's parameter vector (:meth:`~balance_opt.robot.model.Robot.parameters`).
    sym : Symbolic
        The chain's symbolic model, in its own symbols (use :meth:`evaluate` for its expressions here).
    """

    n: int
    signs: tuple[int, ...]
    q: ca.SX
    dq: ca.SX
    q_ref: ca.SX
    K: ca.SX
    tau_ref: ca.SX
    lo: ca.SX
    hi: ca.SX
    P: ca.SX
    sym: Symbolic

    def evaluate(self, expression: ca.SX, tau=None, q=None) -> ca.SX:
        """An expression of the symbolic model in this input's state.

        Parameters
        ----------
        expression : casadi.SX
            An expression of ``self.sym`` (``sym.com``, ``sym.M``, ``sym.grf``, ...), in its symbols
            ``q``, ``dq``, ``tau``, ``xi`` and ``P``.
        tau : casadi.SX, optional
            The torques to put in for ``sym.tau`` [N m], n x 1 (default zeros).
        q : casadi.SX, optional
            The joint angles to put in [rad], n x 1 (default this input's q; ``q_ref`` evaluates at the setpoint).

        Returns
        -------
        casadi.SX
            The expression with this input's q, dq, P (and ``xi = 0``) put in.
        """
        s = self.sym
        tau = ca.SX.zeros(self.n, 1) if tau is None else tau
        f = ca.Function("expr", [s.q, s.dq, s.tau, s.xi, s.P], [expression])
        return f(self.q if q is None else q, self.dq, tau, 0, self.P)


@dataclass(frozen=True)
class Feedback:
    """A designed linear feedback about a rest pose: ``tau = tau_ref - K (x - x_ref)``.

    Parameters
    ----------
    q_ref : ndarray
        The setpoint [rad], shape (n,).
    K : ndarray
        The gain on ``x - x_ref``, shape (n, 2n) [N m/rad | N m s/rad].
    tau_ref : ndarray
        The steady torque [N m], shape (n,).
    poles : ndarray
        The eigenvalues of the linearised closed loop [1/s], shape (2n,).
    """

    q_ref: np.ndarray
    K: np.ndarray
    tau_ref: np.ndarray
    poles: np.ndarray

    @property
    def x_ref(self) -> np.ndarray:
        """The setpoint state ``(q_ref, 0)``: [rad] and [rad/s], shape (2n,)."""
        return np.r_[self.q_ref, np.zeros(len(self.q_ref))]

    def __call__(self, x) -> np.ndarray:
        """The linear feedback's torques for the state x = (q, dq).

        Parameters
        ----------
        x : array_like
            The state: q [rad] then dq [rad/s], shape (2n,) or a batch (B, 2n).

        Returns
        -------
        ndarray
            ``tau_ref - K (x - x_ref)`` [N m], shape (n,) (batched: (B, n)).
        """
        x = np.asarray(x, dtype=float)
        return self.tau_ref - (x - self.x_ref) @ self.K.T


@dataclass(frozen=True)
class Controller:
    """Base class of a default-law controller: the torques applied while their CoP is inside the RoT.

    Subclass it, set the class attribute ``name`` (lower-case letters, digits, ``_``) and implement
    :meth:`design` (the numeric gain and steady torque at a setpoint) and, for a law that is not the
    linear feedback ``tau_ref - K (x - x_ref)``, :meth:`torques` (then set ``linear = False``).
    Parameters, if any, are fields of a ``@dataclass(frozen=True)`` subclass (hashable), so that each
    parameter set compiles its own rollout; a variant with other parameters needs its own name.
    A controller is used by name once registered (:func:`register`, or by naming its file,
    ``"path/to/file.py:Name"``) or as an instance: ``Simulator(model, q, "atr", controller=JointPD())``.

    Parameters
    ----------
    source : str or None
        Keyword only, set by the registry for a controller loaded from a file (``"/abs/path.py:Name"``);
        leave it None.

    Examples
    --------
    A PD law with the ankle twice as stiff as the built-in's (the torques stay linear feedback):

    >>> import numpy as np
    >>> from balance_opt import Controller, Model, Robot, Simulator
    >>> from balance_opt.sim.controllers import JointPD
    >>> class StiffAnkle(Controller):
    ...     name = "stiff_ankle"
    ...     def design(self, model, q_ref, lqr):
    ...         base = JointPD().design(model, q_ref, lqr)
    ...         K = base.K.copy()
    ...         K[0, 0] *= 2.0  # Kp of the ankle [N m/rad]
    ...         return JointPD.feedback(model, q_ref, K)
    >>> model = Model(Robot.atlas())
    >>> q = np.array([0.3546, 1.2473, 1.6096])  # [rad]
    >>> sim = Simulator(model, q, "atr", controller=StiffAnkle())
    >>> sim.outcomes([20.0])[0].reason
    'survived'
    """

    name = ""
    linear: ClassVar[bool] = True
    #: set by the registry for controllers loaded from a file: "/abs/path.py:Object"
    source: str | None = field(default=None, compare=False, repr=False, kw_only=True)

    @property
    def label(self) -> str:
        """The name as figures print it (upper case)."""
        return self.name.upper()

    @property
    def ref(self) -> str:
        """What :func:`get` needs to find this controller in another process."""
        return self.source or self.name

    def design(self, model: Model, q_ref, lqr: LQRDesign):
        """The numeric design at a setpoint: the gain and steady torque the rollout takes at call time.

        Parameters
        ----------
        model : Model
            The robot's dynamics (the chain, or its joint-locked lump).
        q_ref : ndarray
            The setpoint [rad], shape (n,).
        lqr : LQRDesign
            The LQR weights of the command line or study (used by ``lqr``; others may ignore them).

        Returns
        -------
        object
            With ``K`` (n x 2n) [N m/rad | N m s/rad] and ``tau_ref`` (n,) [N m] (a :class:`Feedback`, an
            :class:`~balance_opt.dynamics.lqr.LQR`).

        Raises
        ------
        NotImplementedError
            In the base class: a controller must define it.
        """
        raise NotImplementedError(f"controller {self.name!r} defines no design(model, q_ref, lqr)")

    def torques(self, c: ControlInput) -> ca.SX:
        """The default torques ``tau_d`` as a CasADi expression (called once, when the loop is built).

        Parameters
        ----------
        c : ControlInput
            The state, the design and the RoT (CasADi SX).

        Returns
        -------
        casadi.SX
            ``tau_d`` [N m], n x 1; here ``tau_ref - K (x - x_ref)``.
        """
        return c.tau_ref - ca.mtimes(c.K, ca.vertcat(c.q - c.q_ref, c.dq))


# --------------------------------------------------------------------- built-ins
@dataclass(frozen=True)
class LQRControl(Controller):
    """LQR about the setpoint (the paper's default law): ``tau = Phi(q_ref) - K (x - x_ref)``, K the LQR gain
    of the linearisation of Eq. (1) with the weights of LQRDesign (default Q = diag(I, 0), R = 0.1 I)."""

    name = "lqr"

    def design(self, model: Model, q_ref, lqr: LQRDesign) -> LQR:
        """The LQR design at the setpoint.

        Parameters
        ----------
        model : Model
            The robot's dynamics.
        q_ref : ndarray
            The setpoint [rad], shape (n,).
        lqr : LQRDesign
            The weights Q, R and the coordinates they weigh.

        Returns
        -------
        LQR
            The design (``K``, ``tau_ref``, ``poles``).
        """
        Q, R = lqr.matrices()
        return LQR(model, q_ref, Q, R, lqr.coordinates)


def _gains(values, n: int, what: str, unit: str, who: str = "pd") -> np.ndarray | None:
    if values is None:
        return None
    v = np.atleast_1d(np.asarray(values, dtype=float))
    if v.size == 1:
        v = np.full(n, float(v[0]))
    if v.shape != (n,):
        raise ControllerError(f"{who} {what} has {v.size} values but the robot has {n} joints; give one per joint "
                              f"(or one for all) [{unit}]")
    return v


@dataclass(frozen=True)
class JointPD(Controller):
    """Joint-space PD with gravity compensation at the setpoint: ``tau = Phi(q_ref) - Kp (q - q_ref) - Kd dq``,
    diagonal gains (default Kp = 5 x the gravity stiffness of each joint, Kd critically damped on M_ii).

    ``Kp = diag(kp)`` [N m/rad] and ``Kd = diag(kd)`` [N m s/rad]. Where ``kp`` is None, each joint's
    ``Kp_i = stiffness * |G_ii|`` with ``G = d Phi / d q`` at ``q_ref`` (the gravity stiffness the joint
    must beat to stand); where ``kd`` is None, ``Kd_i = 2 damping sqrt(Kp_i M_ii(q_ref))`` (each joint a
    damped oscillator on its own inertia). The design is refused where the linearised closed loop is not
    stable (raise ``stiffness``, or give gains).

    Parameters
    ----------
    kp : float or tuple of float, optional
        Proportional gains [N m/rad], one per joint (or one for all); default from ``stiffness``.
    kd : float or tuple of float, optional
        Derivative gains [N m s/rad], one per joint (or one for all); default from ``damping``.
    stiffness : float
        Kp over the gravity stiffness ``|G_ii|`` [-] where ``kp`` is None, > 0; default 5.
    damping : float
        The damping ratio of each joint [-] where ``kd`` is None, >= 0; default 1 (critical).
    name : str
        The controller's name; a variant with other gains needs its own, e.g. ``"pd_soft"``.
    source : str or None
        Keyword only, set by the registry for a controller loaded from a file; leave it None.

    Raises
    ------
    ControllerError
        A gain that is not finite and >= 0, ``stiffness`` <= 0 or ``damping`` < 0.
    """

    kp: tuple[float, ...] | float | None = None
    kd: tuple[float, ...] | float | None = None
    stiffness: float = 5.0
    damping: float = 1.0
    name: str = "pd"

    def __post_init__(self) -> None:
        for what in ("kp", "kd"):
            v = getattr(self, what)
            if v is None:
                continue
            t = tuple(float(x) for x in np.atleast_1d(np.asarray(v, dtype=float)))
            if not all(math.isfinite(x) and x >= 0 for x in t):
                raise ControllerError(f"pd {what} must be finite gains >= 0, got {t}")
            object.__setattr__(self, what, t)
        if not (math.isfinite(self.stiffness) and self.stiffness > 0):
            raise ControllerError(f"pd stiffness must be > 0 (Kp over the gravity stiffness), got {self.stiffness}")
        if not (math.isfinite(self.damping) and self.damping >= 0):
            raise ControllerError(f"pd damping must be a damping ratio >= 0, got {self.damping}")

    def gains(self, model: Model, q_ref) -> tuple[np.ndarray, np.ndarray]:
        """The diagonal gains at a setpoint.

        Parameters
        ----------
        model : Model
            The robot's dynamics.
        q_ref : ndarray
            The setpoint [rad], shape (n,).

        Returns
        -------
        tuple of ndarray
            ``kp`` [N m/rad] and ``kd`` [N m s/rad], each shape (n,).
        """
        n = model.n
        q_ref = np.asarray(q_ref, dtype=float).reshape(n)
        A, B = linearise(model, q_ref)
        M = np.linalg.inv(B[n:])  # d ddq / d tau = M^-1
        G = -M @ A[n:, :n]  # M ddq = tau - Phi(q) + ...: d ddq / d q = -M^-1 dPhi/dq
        kp = _gains(self.kp, n, "kp", "N m/rad")
        if kp is None:
            kp = self.stiffness * np.abs(np.diag(G))
        kd = _gains(self.kd, n, "kd", "N m s/rad")
        if kd is None:
            kd = 2.0 * self.damping * np.sqrt(kp * np.diag(M))
        return kp, kd

    @staticmethod
    def feedback(model: Model, q_ref, K) -> Feedback:
        """A linear feedback with gain K about the setpoint, its steady torque Phi(q_ref) and its poles.

        Parameters
        ----------
        model : Model
            The robot's dynamics.
        q_ref : ndarray
            The setpoint [rad], shape (n,).
        K : ndarray
            The gain, shape (n, 2n) [N m/rad | N m s/rad].

        Returns
        -------
        Feedback
            The design; the poles are eig(A - B K) [1/s] of the linearisation about q_ref.
        """
        n = model.n
        q_ref = np.asarray(q_ref, dtype=float).reshape(n)
        K = np.asarray(K, dtype=float).reshape(n, 2 * n)
        A, B = linearise(model, q_ref)
        tau_ref = np.asarray(model.Phi(q_ref), dtype=float).reshape(n)
        return Feedback(q_ref=q_ref, K=K, tau_ref=tau_ref, poles=np.linalg.eigvals(A - B @ K))

    def design(self, model: Model, q_ref, lqr: LQRDesign) -> Feedback:
        """The PD design at the setpoint (``K = [diag(kp), diag(kd)]``), refused where it is not stable.

        Parameters
        ----------
        model : Model
            The robot's dynamics.
        q_ref : ndarray
            The setpoint [rad], shape (n,).
        lqr : LQRDesign
            Ignored (a PD law has no LQR weights).

        Returns
        -------
        Feedback
            ``K`` (n, 2n), ``tau_ref = Phi(q_ref)`` [N m] and the closed-loop poles [1/s].

        Raises
        ------
        ControlError
            Where the linearised closed loop is not stable.
        """
        kp, kd = self.gains(model, q_ref)
        out = self.feedback(model, q_ref, np.hstack([np.diag(kp), np.diag(kd)]))
        if not np.all(out.poles.real < 0):
            raise ControlError(f"the PD closed loop of {self.name!r} at q_ref={np.round(out.q_ref, 6).tolist()} is "
                               f"not stable (largest pole real part {out.poles.real.max():.3g} 1/s); raise its "
                               f"stiffness or its gains kp, kd")
        return out


@dataclass(frozen=True)
class CapturePoint(Controller):
    """Capture-point (DCM) control: the CoP placed from the CoM's instantaneous capture point x + v / omega,
    saturated to the RoT and made by the ankle torque; PD posture control on the other joints.

    Sources: J. Pratt, J. Carff, S. Drakunov, A. Goswami, "Capture Point: A Step toward Humanoid Push
    Recovery", Humanoids 2006 (the instantaneous capture point of the linear inverted pendulum);
    J. Englsberger, C. Ott, A. Albu-Schaeffer, "Three-Dimensional Bipedal Walking Control Based on
    Divergent Component of Motion", IEEE T-RO 31(2), 2015 (the DCM ``xi = x + v / omega`` and its
    control law). With the CoM at ``(x, y)`` and its velocity ``v`` along x, the linear inverted pendulum
    ``ddx = omega^2 (x - cop)``, ``omega = sqrt(g / y)``, has the divergent component
    ``xi = x + v / omega`` with ``dxi/dt = omega (xi - cop)``. The law

    * ``cop_des = xi_ref + k (xi - xi_ref)`` with ``k = gain`` > 1 [-], which makes
      ``dxi/dt = -omega (k - 1) (xi - xi_ref)``
      (the DCM converges at the rate ``omega (k - 1)``), ``xi_ref`` the CoM x at the setpoint;
    * saturated to the RoT, ``cop_c = min(max(cop_des, lo), hi)``;
    * made by the ankle: with ``f_y = fy_free + fy_gain @ tau`` affine in the torques and the CoP moment
      ``-s_1 tau_1``, the ankle torque that gives ``cop(tau) = cop_c`` at the other joints' torques
      (``cop_row @ tau = cop_rhs`` solved for tau_1, as ATR solves Eq. 14);
    * the other joints: ``tau_i = Phi_i(q_ref) - Kp_i (q_i - q_ref,i) - Kd_i dq_i`` (i >= 2), the gains of
      the built-in ``pd`` (``K`` of the design).

    The CoM height ``y`` and velocity are the chain's own (not linearised); ``g`` is the robot's gravity
    (``P``). At the setpoint at rest ``xi = xi_ref`` and the torques are ``Phi(q_ref)``.

    Parameters
    ----------
    gain : float
        The DCM feedback gain k [-], > 1; default 3.
    name : str
        The controller's name; a variant with another gain needs its own, e.g. ``"dcm_soft"``.
    source : str or None
        Keyword only, set by the registry for a controller loaded from a file; leave it None.

    Raises
    ------
    ControllerError
        A gain that is not > 1.
    """

    gain: float = 3.0
    name: str = "dcm"
    linear: ClassVar[bool] = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gain) and self.gain > 1):
            raise ControllerError(f"dcm gain must be > 1 (the DCM then converges), got {self.gain}")

    def design(self, model: Model, q_ref, lqr: LQRDesign) -> Feedback:
        """The posture gains of the non-ankle joints (those of the built-in ``pd``) at the setpoint.

        Parameters
        ----------
        model : Model
            The robot's dynamics.
        q_ref : ndarray
            The setpoint [rad], shape (n,).
        lqr : LQRDesign
            Ignored.

        Returns
        -------
        Feedback
            ``K = [diag(kp), diag(kd)]`` of :class:`JointPD` (row 1, the ankle's, is unused by the law),
            ``tau_ref = Phi(q_ref)`` [N m]; its poles are those of that PD law, not of this one.
        """
        kp, kd = JointPD().gains(model, q_ref)
        return JointPD.feedback(model, q_ref, np.hstack([np.diag(kp), np.diag(kd)]))

    def demand(self, c: ControlInput) -> tuple[ca.SX, ca.SX, ca.SX]:
        """The posture torques, the DCM law's CoP target and that target saturated to the RoT.

        Parameters
        ----------
        c : ControlInput
            The state, the design and the RoT.

        Returns
        -------
        tuple of casadi.SX
            ``posture = tau_ref - K (x - x_ref)`` [N m] (n x 1), ``cop_des = xi_ref + k (xi - xi_ref)`` [m] and
            ``cop_c = min(max(cop_des, lo), hi)`` [m].
        """
        s, n = c.sym, c.n
        posture = c.tau_ref - ca.mtimes(c.K, ca.vertcat(c.q - c.q_ref, c.dq))
        com = c.evaluate(s.com)  # (x, y) [m]
        v = ca.mtimes(c.evaluate(s.J_com), c.dq)  # CoM velocity [m/s]
        g = c.P[4 * n]  # gravity [m/s^2]: P = [m, J, l, lc, g, lp]
        omega = ca.sqrt(g / com[1])
        xi = com[0] + v[0] / omega
        xi_ref = c.evaluate(s.com, q=c.q_ref)[0]
        cop_des = xi_ref + self.gain * (xi - xi_ref)
        return posture, cop_des, ca.fmin(ca.fmax(cop_des, c.lo), c.hi)

    @staticmethod
    def ankle(c: ControlInput, posture: ca.SX, cop: ca.SX) -> ca.SX:
        """The posture torques with tau_1 replaced so that the CoP is at ``cop`` (the CoP condition, as ATR).

        Parameters
        ----------
        c : ControlInput
            The state, the design and the RoT.
        posture : casadi.SX
            The torques of joints 2..n to keep [N m], n x 1 (its first entry is ignored).
        cop : casadi.SX
            The CoP to make [m].

        Returns
        -------
        casadi.SX
            ``tau`` [N m], n x 1, with ``cop_row(cop) @ tau = cop_rhs(cop)``.
        """
        s, n = c.sym, c.n
        f = ca.Function("condition", [s.q, s.dq, s.xi, s.P], [s.cop_row, s.cop_rhs])
        row, rhs = f(c.q, c.dq, cop, c.P)
        # cop_row @ tau = cop_rhs, solved for tau_1 with tau_2..n the posture torques
        if n == 1:  # (casadi's [1:] of a 1 x 1 is not empty)
            return rhs / row[0]
        tau1 = (rhs - ca.mtimes(row[:, 1:n], posture[1:n])) / row[0]
        return ca.vertcat(tau1, posture[1:n])

    def torques(self, c: ControlInput) -> ca.SX:
        """The capture-point law's torques (class docstring), as a CasADi expression.

        Parameters
        ----------
        c : ControlInput
            The state, the design and the RoT.

        Returns
        -------
        casadi.SX
            ``tau_d`` [N m], n x 1.
        """
        posture, _, cop_c = self.demand(c)
        return self.ankle(c, posture, cop_c)


@dataclass(frozen=True)
class HipCMP(CapturePoint):
    """Hip strategy by the centroidal moment pivot (CMP): the ``dcm`` law, and where its CoP saturates at the
    RoT edge, a hip torque whose centroidal angular momentum puts the CMP where the DCM law wants it.

    Sources: M. B. Popovic, A. Goswami, H. Herr, "Ground Reference Points in Legged Locomotion: Definitions,
    Biological Trajectories and Control Implications", IJRR 24(12), 2005 (the CMP: where the line through the
    CoM parallel to the ground reaction meets the ground; it equals the CoP exactly when the rate of the
    centroidal angular momentum is zero); A. Hofmann, M. Popovic, H. Herr, "Exploiting angular momentum to
    enhance bipedal center-of-mass control", ICRA 2009 (the desired CMP from CoM feedback, the CoP kept in the
    support, the remainder made by angular momentum about the CoM); B. Stephens, "Humanoid push recovery",
    Humanoids 2007 (the ankle strategy while the CoP demand fits the foot, the hip strategy beyond).

    With the CoM at ``(x, y)`` [m] and the ground reaction ``(f_x, f_y)`` [N] at the CoP, the CMP is
    ``cmp = x - y f_x / f_y`` and the centroidal angular momentum rate (positive counter-clockwise, x forward,
    y up) is ``dL/dt = (cop - x) f_y + y f_x = f_y (cop - cmp)`` [N m]. The horizontal CoM motion sees the CMP,
    not the CoP (``m ddx = f_x = f_y (x - cmp) / y``), so the capture-point law of ``dcm`` is a law for the CMP:

    * ``cmp_des = xi_ref + k (xi - xi_ref)``, ``xi = x + v / omega`` (as :class:`CapturePoint`, ``k = gain``);
    * the CoP ``cop_c = min(max(cmp_des, lo), hi)``, made by the ankle (the ``dcm`` torques ``tau_dcm``: posture
      PD on joints 2..n, tau_1 from the CoP condition);
    * the excess ``e = cmp_des - cop_c`` (zero unless the ankle saturates) is made by the hip: the torques
      ``tau = tau_dcm + Delta``, ``Delta`` on the ankle, the hip and (``hold``, n >= 3) the knee, solve the
      conditions, each linear in the torques (f_x and f_y are affine in tau),

          ``cop(tau) = cop_c``                     (``cop_row(cop_c) @ tau = cop_rhs(cop_c)``: the CoP stays),
          ``cmp(tau) = cmp(tau_dcm) + e``          (``(x - c*) f_y(tau) - y f_x(tau) = 0``, ``c*`` that CMP),
          ``f_y(tau) = f_y(tau_dcm)``              (``hold``: the knee keeps the vertical load),

      i.e. the hip adds ``-f_y e`` of centroidal angular momentum rate to the dcm law's and so moves the CMP
      by the part of the demand the CoP cannot follow, while the CoP stays on the edge and the vertical load
      is the dcm law's (a hip torque alone also changes f_y, and the lift-off it causes then limits the
      recovery: on Atlas at q = (0.3546, 1.2473, 1.6096) rad the bounds are 43.7 and -15.4 kg m/s without
      ``hold``, 55.9 and -24.3 with it, dcm's 53.8 and -22.9). The dcm torques meet the CoP and load
      conditions already, so the right-hand sides are ``(0, e f_y(tau_dcm), 0)`` (no division) and ``Delta`` is
      linear in ``e``: the law is continuous where the saturation starts and ends, and equals ``dcm`` wherever
      ``e = 0``;
    * the upper body returns to its setpoint by the posture PD (the ``pd`` gains) whenever the CoP is not
      saturated (and acts beneath the hip correction while it is). Its excursion is not bounded by the law
      (about 0.5 rad of torso pitch at a 55 kg m/s push on Atlas); joint limits are the failure criteria's.

    For a single link (n = 1) there is no hip: the law is exactly ``dcm``. For two links there is no knee
    (``hold`` has no effect). At the setpoint at rest the torques are ``Phi(q_ref)``.

    Parameters
    ----------
    gain : float
        The DCM feedback gain k [-], > 1; default 3 (as ``dcm``).
    name : str
        The controller's name; a variant needs its own, e.g. ``"hip_soft"``.
    hip : int or None
        The hip joint (1-based, 2..n) whose torque makes the angular momentum; None: the last joint n (the
        hip of the paper's three-link humanoid, whose link is the torso).
    hold : bool
        Where n >= 3, let the knee (joint 2, or joint 3 if the hip is joint 2) keep f_y at the dcm law's
        (default True).
    source : str or None
        Keyword only, set by the registry for a controller loaded from a file; leave it None.

    Raises
    ------
    ControllerError
        A gain that is not > 1, a hip joint that is not an integer >= 2 (or, when the loop is built, > n).
    """

    name: str = "hip"
    hip: int | None = None
    hold: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.hip is not None and (isinstance(self.hip, bool) or not isinstance(self.hip, int) or self.hip < 2):
            raise ControllerError(f"hip joint must be a joint number >= 2 (1-based; joint 1 is the ankle), got "
                                  f"{self.hip!r}")

    def joint(self, n: int) -> int | None:
        """The hip joint's 0-based index for an n-joint chain (None for one link: no hip).

        Parameters
        ----------
        n : int
            The number of joints.

        Returns
        -------
        int or None
            ``hip - 1`` (default n - 1), or None for n = 1.

        Raises
        ------
        ControllerError
            A hip joint beyond n.
        """
        if n == 1:
            return None
        h = n if self.hip is None else self.hip
        if h > n:
            raise ControllerError(f"{self.name} hip joint {h} does not exist: the robot has {n} joints (give 2..{n})")
        return h - 1

    def torques(self, c: ControlInput) -> ca.SX:
        """The hip-strategy law's torques (class docstring), as a CasADi expression.

        Parameters
        ----------
        c : ControlInput
            The state, the design and the RoT.

        Returns
        -------
        casadi.SX
            ``tau_d`` [N m], n x 1.
        """
        posture, cmp_des, cop_c = self.demand(c)
        tau_dcm = self.ankle(c, posture, cop_c)
        h = self.joint(c.n)
        if h is None:
            return tau_dcm
        s, n = c.sym, c.n
        e = cmp_des - cop_c  # [m] the CMP demand the CoP cannot follow
        x, y = (c.evaluate(s.com)[k] for k in (0, 1))
        grf_free = c.evaluate(s.grf)  # (f_x, f_y) at tau = 0 [N]
        grf_gain = c.evaluate(ca.jacobian(s.grf, s.tau))  # 2 x n [N/(N m)]: the GRF is affine in tau
        f_d = grf_free + ca.mtimes(grf_gain, tau_dcm)  # the dcm law's GRF
        row_cop = ca.Function("condition", [s.q, s.dq, s.xi, s.P], [s.cop_row])(c.q, c.dq, cop_c, c.P)
        # the CMP condition (x - c*) f_y - y f_x = 0, c* = cmp(tau_dcm) + e, so x - c* = y f_x,d / f_y,d - e
        row_cmp = (y * f_d[0] / f_d[1] - e) * grf_gain[1, :] - y * grf_gain[0, :]
        # rows @ Delta = (0, e f_y,d[, 0]): the dcm torques meet the CoP (and load) conditions already
        joints = [0, h]
        rows = [row_cop, row_cmp]
        if self.hold and n >= 3:
            joints.append(next(j for j in range(1, n) if j != h))  # the knee
            rows.append(grf_gain[1, :])
        A = ca.vertcat(*[ca.horzcat(*[r[j] for j in joints]) for r in rows])
        b = ca.SX.zeros(len(rows), 1)
        b[1] = e * f_d[1]
        solved = ca.solve(A, b)
        step = ca.SX.zeros(n, 1)
        for k, j in enumerate(joints):
            step[j] = solved[k]
        return ca.if_else(e == 0, tau_dcm, tau_dcm + step)


@dataclass(frozen=True)
class BalanceQP(Controller):
    """A CoP-constrained balance QP: the torques whose joint accelerations are nearest to the LQR law's, with
    the CoP in the RoT, a least vertical load and optional friction and torque limits; solved exactly.

    The per-step QP of momentum-based whole-body controllers (Koolen et al., "Design of a momentum-based
    control framework and application to the humanoid robot Atlas", IJHR 13(1), 2016; A. Del Prete, F. Nori,
    G. Metta, L. Natale, "Prioritized motion-force control of constrained fully-actuated robots: Task Space
    Inverse Dynamics", RAS 63, 2015, and the TSID library of Del Prete, Mansard et al.; Wensing & Orin,
    "Generation of dynamic humanoid behaviors through task-space control with conic optimization", ICRA 2013),
    here with the exact planar dynamics and the paper's CoP. At every evaluation, with the state (q, dq) fixed,
    over the torques tau [N m]::

        minimise    |ddq(tau) - ddq_des|_W^2 + eps |tau - tau_0|^2
        subject to  lo f_y(tau) <= -s_1 tau_1 <= hi f_y(tau)     (the CoP in the RoT, Eq. 3)
                    f_y(tau) >= fy_min m g                       (a least vertical load)
                    |f_x(tau)| <= mu f_y(tau)                    (friction, where mu is set)
                    |tau_i| <= tau_max_i                         (torque limits, where tau_max is set)

    * ``ddq(tau) = M^-1 (tau - H - Phi)`` and ``f = (f_x, f_y)`` are the model's exact expressions, affine in
      tau (:mod:`balance_opt.dynamics.model`);
    * ``ddq_des = M^-1 (tau_fb - H - Phi)``, the acceleration of the LQR law ``tau_fb = Phi(q_ref) - K (x -
      x_ref)`` (``K`` of the LQR design, the weights of ``--lqr-Q/-R``): the desired accelerations are those of
      the paper's default law in the full nonlinear dynamics, so that the QP's unconstrained optimum is exactly
      the LQR torques and, wherever they respect the constraints, the law *is* the LQR law (the PD
      ``ddq_des = -Kp (q - q_ref) - Kd dq`` of TSID examples would need gains of its own and differ from the
      paper's law even inside the RoT);
    * ``W = diag(w_i M_ii(q)^2)``: each joint's acceleration error counted as the torque it takes at the joint's
      own inertia, so that the weights ``w`` and ``eps`` are dimensionless [-] and the law scale-free across
      robots; ``tau_0 = tau_fb`` (``target="feedback"``, the default) or ``Phi(q_ref)`` (``"steady"``).

    With ``tau_0 = tau_fb`` the cost is ``(tau - tau_fb)^T G (tau - tau_fb)``, ``G = M^-1 W M^-1 + eps I``, and the
    QP is the G-norm projection of the LQR torques onto the constraint polytope; with only the violated CoP row
    active and ``G = I`` that is the ``mnp`` strategy. The QP is solved inside the compiled rollout by
    :func:`balance_opt.sim.qp.least_distance` (enumeration of the candidate active sets, each in closed form,
    exact to round-off). Where the constraints have no common point (the state asks for more than they allow:
    the load cannot reach ``fy_min`` at any CoP, or the torque limits are too tight) it returns the candidate of
    the least largest constraint violation, and the strategy (ATR, ...) and the failure criteria see that.

    Parameters
    ----------
    weights : float or tuple of float, optional
        The acceleration weights w_i [-], one per joint (or one for all), >= 0; default 1.
    eps : float
        The torque regularisation [-], >= 0 (> 0 where a weight is 0); default 1e-3.
    fy_min : float
        The least vertical ground reaction as a fraction of the robot's weight m g [-], in (0, 1); default 0.05.
    mu : float or None
        The friction coefficient [-], > 0; None (default): no friction constraint.
    tau_max : float or tuple of float, optional
        The torque limits [N m], one per joint (or one for all), > 0; None (default): none.
    target : str
        The regularisation target tau_0: ``"feedback"`` (the LQR torques, default) or ``"steady"`` (Phi(q_ref)).
    name : str
        The controller's name; a variant with other parameters needs its own, e.g. ``"qp_friction"``.
    source : str or None
        Keyword only, set by the registry for a controller loaded from a file; leave it None.

    Raises
    ------
    ControllerError
        A parameter outside its range (or, when the loop is built, not one weight or limit per joint).

    Examples
    --------
    Inside its constraints the QP's torques are the LQR law's:

    >>> import numpy as np
    >>> from balance_opt import Model, Robot
    >>> from balance_opt.options import LQRDesign
    >>> from balance_opt.sim import strategies, switching
    >>> from balance_opt.sim.controllers import BalanceQP
    >>> model = Model(Robot.atlas())
    >>> q = np.array([0.3546, 1.2473, 1.6096])  # [rad]
    >>> qp = BalanceQP()
    >>> law = qp.design(model, q, LQRDesign())
    >>> f = switching.law_function(strategies.get("lqr"), 3, model.signs, qp)
    >>> x = np.r_[q + 0.01, 0.1, -0.1, 0.0]  # a small deviation: CoP well inside the RoT
    >>> tau = np.asarray(f(x[:3], x[3:], q, law.K, law.tau_ref, model.robot.rot, model.P)[1]).ravel()
    >>> bool(np.allclose(tau, law(x)))
    True
    """

    weights: tuple[float, ...] | float | None = None
    eps: float = 1e-3
    fy_min: float = 0.05
    mu: float | None = None
    tau_max: tuple[float, ...] | float | None = None
    target: str = "feedback"
    name: str = "qp"
    linear: ClassVar[bool] = False

    def __post_init__(self) -> None:
        for what, lowest in (("weights", 0.0), ("tau_max", None)):
            v = getattr(self, what)
            if v is None:
                continue
            t = tuple(float(x) for x in np.atleast_1d(np.asarray(v, dtype=float)))
            ok = all(math.isfinite(x) and (x >= 0 if lowest is not None else x > 0) for x in t)
            if not ok or not t:
                rule = "finite and >= 0" if lowest is not None else "finite and > 0 [N m]"
                raise ControllerError(f"qp {what} must be {rule}, got {t}")
            object.__setattr__(self, what, t)
        if not (math.isfinite(self.eps) and self.eps >= 0):
            raise ControllerError(f"qp eps (the torque regularisation) must be >= 0, got {self.eps}")
        if self.eps == 0 and isinstance(self.weights, tuple) and min(self.weights) == 0:
            raise ControllerError("qp eps must be > 0 where an acceleration weight is 0 (else the QP is not strictly "
                                  "convex)")
        if not (math.isfinite(self.fy_min) and 0 < self.fy_min < 1):
            raise ControllerError(f"qp fy_min (the least vertical load over the weight) must be in (0, 1), got "
                                  f"{self.fy_min}")
        if self.mu is not None and not (math.isfinite(self.mu) and self.mu > 0):
            raise ControllerError(f"qp mu (the friction coefficient) must be > 0 or None, got {self.mu}")
        if self.target not in ("feedback", "steady"):
            raise ControllerError(f"qp target must be 'feedback' or 'steady', got {self.target!r}")

    def per_joint(self, n: int) -> tuple[np.ndarray, np.ndarray | None]:
        """The acceleration weights and torque limits for n joints.

        Parameters
        ----------
        n : int
            The number of joints.

        Returns
        -------
        tuple of ndarray
            ``w`` [-] (n,) and ``tau_max`` [N m] (n,) or None.

        Raises
        ------
        ControllerError
            Not one value per joint (or one for all).
        """
        w = _gains(self.weights, n, "weights", "-", "qp")
        return (np.ones(n) if w is None else w), _gains(self.tau_max, n, "tau_max", "N m", "qp")

    def design(self, model: Model, q_ref, lqr: LQRDesign) -> LQR:
        """The LQR design at the setpoint (``ddq_des`` is the LQR law's acceleration).

        Parameters
        ----------
        model : Model
            The robot's dynamics.
        q_ref : ndarray
            The setpoint [rad], shape (n,).
        lqr : LQRDesign
            The weights Q, R of the LQR design.

        Returns
        -------
        LQR
            The design (``K``, ``tau_ref = Phi(q_ref)``, the LQR law's ``poles``).

        Raises
        ------
        ControllerError
            Weights or limits that are not one per joint.
        """
        self.per_joint(model.n)
        return LQRControl().design(model, q_ref, lqr)

    def problem(self, c: ControlInput) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, list[tuple[int, ...]]]:
        """The QP in least-distance form, ``min 1/2 (tau - tau_u)^T G (tau - tau_u)`` s.t. ``C tau <= d``.

        Parameters
        ----------
        c : ControlInput
            The state, the design and the RoT.

        Returns
        -------
        tuple
            ``tau_u`` [N m] (n x 1, the unconstrained minimiser), ``C`` (m x n), ``d`` (m x 1), ``G^-1`` (n x n) and
            the groups of mutually exclusive rows; the rows in order: toe, heel (the CoP), f_y, then friction
            (``f_x <= mu f_y``, ``-f_x <= mu f_y``) and the torque limits (``tau_i <= tau_max_i``,
            ``-tau_i <= tau_max_i`` per joint) where set.
        """
        s, n = c.sym, c.n
        w, tau_max = self.per_joint(n)
        tau_fb = c.tau_ref - ca.mtimes(c.K, ca.vertcat(c.q - c.q_ref, c.dq))  # the LQR law [N m]
        M = c.evaluate(s.M)
        Mdiag = ca.diag(M)
        D2 = ca.diag(ca.DM(w) * Mdiag * Mdiag)  # W = diag(w_i M_ii^2)
        # G = M^-1 W M^-1 + eps I  =>  G^-1 = M (W + eps M M)^-1 M
        G_inv = ca.mtimes(M, ca.solve(D2 + self.eps * ca.mtimes(M, M), M))
        G_inv = 0.5 * (G_inv + G_inv.T)
        tau_u = tau_fb
        if self.target == "steady" and self.eps > 0:
            # G tau_u = M^-1 W M^-1 tau_fb + eps tau_ref  =>  tau_u = tau_fb + eps G^-1 (tau_ref - tau_fb)
            tau_u = tau_fb + self.eps * ca.mtimes(G_inv, c.tau_ref - tau_fb)
        grf_free = c.evaluate(s.grf)  # (f_x, f_y) with tau = 0 [N]
        grf_gain = c.evaluate(ca.jacobian(s.grf, s.tau))  # 2 x n: the GRF is affine in tau
        fx0, fy0, fx1, fy1 = grf_free[0], grf_free[1], grf_gain[0, :], grf_gain[1, :]
        e1 = ca.DM.zeros(1, n)
        e1[0] = c.signs[0]
        weight = ca.sum1(c.P[0:n]) * c.P[4 * n]  # m g [N]
        rows: list[tuple[ca.SX | ca.DM, ca.SX]] = [
            (-e1 - c.hi * fy1, c.hi * fy0),  # toe: -s1 tau_1 - hi f_y <= 0
            (e1 + c.lo * fy1, -c.lo * fy0),  # heel: lo f_y + s1 tau_1 <= 0
            (-fy1, fy0 - self.fy_min * weight),  # f_y >= fy_min m g
        ]
        groups: list[tuple[int, ...]] = [(0, 1), (2,)]
        if self.mu is not None:
            rows += [(fx1 - self.mu * fy1, self.mu * fy0 - fx0), (-fx1 - self.mu * fy1, fx0 + self.mu * fy0)]
            groups.append((3, 4))
        if tau_max is not None:
            for i in range(n):
                e = ca.DM.zeros(1, n)
                e[i] = 1.0
                rows += [(e, ca.SX(tau_max[i])), (-e, ca.SX(tau_max[i]))]
                groups.append((len(rows) - 2, len(rows) - 1))
        C = ca.vertcat(*[r for r, _ in rows])
        d = ca.vertcat(*[b for _, b in rows])
        return tau_u, C, d, G_inv, groups

    def torques(self, c: ControlInput) -> ca.SX:
        """The balance QP's minimiser (class docstring), as a CasADi expression.

        Parameters
        ----------
        c : ControlInput
            The state, the design and the RoT.

        Returns
        -------
        casadi.SX
            ``tau_d`` [N m], n x 1.
        """
        tau_u, C, d, G_inv, groups = self.problem(c)
        return least_distance(tau_u, C, d, G_inv, groups).x


DEFAULT = LQRControl()  # the paper's default law

_BUILTINS = ("lqr", "pd", "dcm", "qp", "hip")
_REGISTRY: Registry[Controller] = Registry("controller", "controllers", Controller,
                                           "balance_opt.sim.controllers.Controller", ControllerError, _BUILTINS)


def register(controller: Controller) -> Controller:
    """Add a controller (an instance) to the registry under its name and return it.

    Parameters
    ----------
    controller : Controller
        The controller.

    Returns
    -------
    Controller
        The registered controller (an equal one already registered, if any).

    Raises
    ------
    ControllerError
        Not a Controller, a bad name, or a different controller of that name.
    """
    return _REGISTRY.register(controller)


for _c in (DEFAULT, JointPD(), CapturePoint(), BalanceQP(), HipCMP()):
    register(_c)


def builtin_names() -> tuple[str, ...]:
    """The built-in controllers.

    Returns
    -------
    tuple of str
        lqr, pd, dcm, qp, hip.
    """
    return _BUILTINS


def names() -> tuple[str, ...]:
    """Every registered controller: the built-ins, then user controllers in registration order.

    Returns
    -------
    tuple of str
        The names.
    """
    return _REGISTRY.names()


def get(spec: "str | Controller | None") -> Controller:
    """The controller a name (``"pd"``), a file reference (``"path/to/file.py:Name"``) or an instance stands for.

    Parameters
    ----------
    spec : str, Controller or None
        A registered name, a user file's controller, an instance; None: the default ``lqr``.

    Returns
    -------
    Controller
        The registered controller.

    Raises
    ------
    ControllerError
        A name or file that names no controller (one line).
    """
    return DEFAULT if spec is None else _REGISTRY.get(spec)


def digest(controller: Controller) -> str:
    """A fingerprint of a user controller's source file ('' for built-ins), for result keys.

    Parameters
    ----------
    controller : Controller
        The controller.

    Returns
    -------
    str
        16 hex digits, or ''.
    """
    return file_digest(controller.source)
