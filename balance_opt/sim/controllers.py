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
* ``dcm``: capture-point (DCM) control of the CoP (:class:`CapturePoint`).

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

__all__ = ["Controller", "ControlInput", "Feedback", "LQRControl", "JointPD", "CapturePoint", "register", "get",
           "names", "builtin_names", "digest", "DEFAULT"]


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


def _gains(values, n: int, what: str, unit: str) -> np.ndarray | None:
    if values is None:
        return None
    v = np.atleast_1d(np.asarray(values, dtype=float))
    if v.size == 1:
        v = np.full(n, float(v[0]))
    if v.shape != (n,):
        raise ControllerError(f"pd {what} has {v.size} values but the robot has {n} joints; give one per joint "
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
        s, n = c.sym, c.n
        posture = c.tau_ref - ca.mtimes(c.K, ca.vertcat(c.q - c.q_ref, c.dq))
        com = c.evaluate(s.com)  # (x, y) [m]
        v = ca.mtimes(c.evaluate(s.J_com), c.dq)  # CoM velocity [m/s]
        g = c.P[4 * n]  # gravity [m/s^2]: P = [m, J, l, lc, g, lp]
        omega = ca.sqrt(g / com[1])
        xi = com[0] + v[0] / omega
        xi_ref = c.evaluate(s.com, q=c.q_ref)[0]
        cop_des = xi_ref + self.gain * (xi - xi_ref)
        cop_c = ca.fmin(ca.fmax(cop_des, c.lo), c.hi)
        f = ca.Function("condition", [s.q, s.dq, s.xi, s.P], [s.cop_row, s.cop_rhs])
        row, rhs = f(c.q, c.dq, cop_c, c.P)
        # cop_row @ tau = cop_rhs, solved for tau_1 with tau_2..n the posture torques
        if n == 1:  # (casadi's [1:] of a 1 x 1 is not empty)
            return rhs / row[0]
        tau1 = (rhs - ca.mtimes(row[:, 1:n], posture[1:n])) / row[0]
        return ca.vertcat(tau1, posture[1:n])


DEFAULT = LQRControl()  # the paper's default law

_BUILTINS = ("lqr", "pd", "dcm")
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


for _c in (DEFAULT, JointPD(), CapturePoint()):
    register(_c)


def builtin_names() -> tuple[str, ...]:
    """The built-in controllers.

    Returns
    -------
    tuple of str
        lqr, pd, dcm.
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
