"""Control strategies: the default law, the CoP switching law of the paper's Fig. 3,
and the torque adaptations behind it, as CasADi expressions.

At every evaluation the default torques ``tau_d = tau_ref - K (x - x_ref)`` and
their CoP ``xi_d`` are computed. Inside the Region of Trust ``[lo, hi]`` they are
applied. Outside, the strategy *adapts* them so that the CoP sits on the violated
edge. The switching is shared by every strategy (:func:`balance_opt.sim.switching.law`); a strategy only says
how it adapts (:meth:`Strategy.adapt`):

* ``lqr``: never adapts (the default law alone);
* ``atr``: Ankle Torque Reduction, tau_1 from Eq. (14), tau_2..tau_n unchanged;
* ``utr``: Uniform Torque Reduction, ``tau = alpha * tau_d``;
* ``mnp``: minimum-norm CoP projection, the torques closest to ``tau_d`` in a
  weighted norm among all that put the CoP on the edge.

Every formula comes from :mod:`balance_opt.dynamics.model`: the CoP moment, the affine
``f_y = fy_free + fy_gain @ tau`` and the CoP condition ``cop_row @ tau = cop_rhs``.

When ``f_y,d <= 0`` the default torques would lift the foot and their CoP
``xi_d = -s1 tau_1 / f_y,d`` is meaningless (it passes through infinity and flips
sign). It is defined to lie beyond the RoT on the side of the CoP moment
``-s1 tau_1`` (toe for a moment >= 0, heel otherwise), so that the law adapts toward
that edge.

``mode`` is +1 while the toe edge ``hi`` is enforced, -1 for the heel edge ``lo``,
0 while the default law acts (always 0 for ``lqr``).

A strategy is a small frozen dataclass subclassing :class:`Strategy`; the registry
(:func:`register`, :func:`get`, :func:`names`) maps names to strategies, and
:func:`get` also loads a strategy from a user's Python file (``path/to/file.py:Name``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar

import casadi as ca

from balance_opt.dynamics.model import Symbolic
from balance_opt.errors import StrategyError
from balance_opt.reasons import names as reason_names
from balance_opt.reasons import reason
from balance_opt.sim.plugins import NAME, Registry, file_digest

__all__ = [
    "Strategy", "Situation", "Adaptation",
    "DefaultLaw", "AnkleTorqueReduction", "UniformTorqueReduction", "MinimumNormProjection", "register", "get",
    "names", "builtin_names", "resolve_criteria",
]


# --------------------------------------------------------------------- interface
@dataclass(frozen=True)
class Situation:
    """What a strategy sees while the default CoP is outside the RoT (all CasADi SX).

    The switching law builds one when it asks a strategy to adapt (:meth:`Strategy.adapt`); the fields are
    symbolic expressions of the state, so that the strategy's formula is compiled into the rollout.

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
    tau_default : casadi.SX
        The default law's torques tau_d [N m], n x 1.
    edge : casadi.SX
        The violated RoT edge [m] (the CoP to put the torques at).
    side : casadi.SX
        +1 for the toe edge, -1 for the heel edge [-].
    fy_free : casadi.SX
        The vertical ground reaction with zero torques [N]: ``f_y = fy_free + fy_gain @ tau``.
    fy_gain : casadi.SX
        ``d f_y / d tau`` [N/(N m)], 1 x n.
    cop_row : casadi.SX
        The CoP condition's row [-], 1 x n: ``cop(tau) = edge`` exactly when ``cop_row @ tau = cop_rhs``
        (and ``f_y > 0``).
    cop_rhs : casadi.SX
        The CoP condition's right-hand side [N m].
    P : casadi.SX
        The robot's parameter vector (:meth:`~balance_opt.robot.model.Robot.parameters`).
    sym : Symbolic
        The chain's symbolic model, in its own symbols (use :meth:`evaluate` for its expressions here).
    external : bool
        Whether the law's model includes an external force (a pulse with ``Push(law_sees_force=True)``):
        then ``fy_free`` and ``cop_rhs`` include it, while ``sym``'s expressions (and :meth:`evaluate`) are
        the force-free model's; a strategy that should see the force uses ``cop_row``, ``cop_rhs``,
        ``fy_free`` and ``fy_gain`` (as ATR, UTR and MNP do then).

    Examples
    --------
    A strategy that prints what it sees and acts as ATR; the law is built (and ``adapt`` called) once:

    >>> from balance_opt import Strategy
    >>> from balance_opt.sim.switching import law_function
    >>> class Shapes(Strategy):
    ...     name = "shapes"
    ...     def adapt(self, s):
    ...         print(s.n, s.tau_default.shape, s.cop_row.shape, s.fy_gain.shape)
    ...         return s.evaluate(s.sym.atr)  # ATR's torques, in this situation's state
    >>> f = law_function(Shapes(), 3, (1, -1, 1))
    3 (3, 1) (1, 3) (1, 3)
    """

    n: int
    signs: tuple[int, ...]
    q: ca.SX
    dq: ca.SX
    tau_default: ca.SX
    edge: ca.SX
    side: ca.SX
    fy_free: ca.SX
    fy_gain: ca.SX
    cop_row: ca.SX
    cop_rhs: ca.SX
    P: ca.SX
    sym: Symbolic
    external: bool = False

    def evaluate(self, expression: ca.SX, tau=None) -> ca.SX:
        """Any expression of the symbolic model in this situation's state and edge.

        Parameters
        ----------
        expression : casadi.SX
            An expression of ``self.sym`` (e.g. ``sym.M``, ``sym.Phi``, ``sym.grf``, ``sym.atr``), in its
            symbols ``q``, ``dq``, ``tau``, ``xi`` and ``P``.
        tau : casadi.SX, optional
            The torques to put in for ``sym.tau`` [N m], n x 1 (default: the default torques).

        Returns
        -------
        casadi.SX
            The expression with this situation's q, dq, tau, edge (for ``xi``) and P put in.
        """
        s = self.sym
        tau = self.tau_default if tau is None else tau
        f = ca.Function("expr", [s.q, s.dq, s.tau, s.xi, s.P], [expression])
        return f(self.q, self.dq, tau, self.edge, self.P)


@dataclass(frozen=True)
class Adaptation:
    """What :meth:`Strategy.adapt` returns: the torques, a reduction factor and where they are valid.

    Parameters
    ----------
    tau : casadi.SX
        The torques to apply [N m], n x 1.
    alpha : casadi.SX or float
        A reduction factor to report [-] (``Outcome.alpha_range``, the trajectories' ``alpha``); 1 where
        the strategy has none.
    valid : casadi.SX or float
        A truth value [-], false (0) where the adaptation is not physically meaningful: a failure
        ``Strategy.invalid_reason`` when ``Criteria.alpha_range`` is on.

    Examples
    --------
    UTR written as a user strategy (the built-in ``utr`` does the same):

    >>> import casadi as ca
    >>> from balance_opt import Adaptation, Strategy
    >>> class Uniform(Strategy):
    ...     name = "uniform"
    ...     invalid_reason = "alpha_out_of_range"
    ...     def adapt(self, s):
    ...         alpha = s.evaluate(s.sym.utr)
    ...         return Adaptation(alpha * s.tau_default, alpha, ca.logic_and(alpha >= 0, alpha <= 1))
    >>> import numpy as np
    >>> from balance_opt import LQR, Model, Robot
    >>> from balance_opt.sim.switching import law_function
    >>> model = Model(Robot.atlas())
    >>> q = np.array([0.3546, 1.2473, 1.6096])  # [rad]
    >>> law, dq = LQR(model, q), model.push(q, 30.0)  # right after a 30 kg m/s push
    >>> state = dict(q=q, dq=dq, q_ref=q, K=law.K, tau_ref=law.tau_ref, rot=model.robot.rot, P=model.P)
    >>> out = law_function(Uniform(), 3, model.signs)(**state)
    >>> round(float(out["cop"]), 6), round(float(out["alpha"]), 3), bool(out["valid"])
    (0.18, 0.497, True)
    """

    tau: ca.SX
    alpha: ca.SX | float = 1.0
    valid: ca.SX | float = 1.0


@dataclass(frozen=True)
class Strategy:
    """Base class of a control strategy: what to do while the default law's CoP is outside the RoT.

    Subclass it, set the class attribute ``name``
    (lower-case letters, digits, ``_``; it names the strategy in tables and figures) and
    implement :meth:`adapt`. Parameters, if any, are fields of a ``@dataclass(frozen=True)``
    subclass (hashable: numbers, strings, tuples), so that each parameter set compiles
    its own rollout.

    ``adapts = False`` makes a strategy that never switches (the default law alone).
    ``invalid_reason`` names the failure reported where ``Adaptation.valid`` is false: by default
    ``invalid_adaptation``; a strategy may name its own (lower-case letters, digits, ``_``), which
    figures draw with the fallback marker of :mod:`balance_opt.reasons` and its name in words, but
    not the name of another reason of that table (``fall``, ``survived``, ...).

    A strategy is used by name once registered (:func:`register`, or by naming its file:
    ``"path/to/file.py:Name"``), or as an instance: ``Simulator(model, q, AnkleHip())``.

    Parameters
    ----------
    source : str or None
        Keyword only, set by the registry for a strategy loaded from a file (``"/abs/path.py:Name"``);
        leave it None.

    Examples
    --------
    Move the ankle and hip torques by the same amount so that the CoP sits on the violated edge:

    >>> import casadi as ca
    >>> from balance_opt import Strategy
    >>> class AnkleHip(Strategy):
    ...     name = "ankle_hip"
    ...     def adapt(self, s):
    ...         d = ca.DM.zeros(s.n, 1)
    ...         d[0] = d[-1] = 1.0  # the direction in which the torques change
    ...         step = (s.cop_rhs - s.cop_row @ s.tau_default) / (s.cop_row @ d)
    ...         return s.tau_default + step * d  # continuous: step = 0 on the edge
    >>> import numpy as np
    >>> from balance_opt import LQR, Model, Robot
    >>> from balance_opt.sim.switching import law_function
    >>> model = Model(Robot.atlas())
    >>> q = np.array([0.3546, 1.2473, 1.6096])  # [rad]
    >>> law, dq = LQR(model, q), model.push(q, 30.0)  # right after a 30 kg m/s push
    >>> state = dict(q=q, dq=dq, q_ref=q, K=law.K, tau_ref=law.tau_ref, rot=model.robot.rot, P=model.P)
    >>> out = law_function(AnkleHip(), 3, model.signs)(**state)
    >>> round(float(out["cop_default"]), 4), round(float(out["cop"]), 6)  # LQR's CoP, and the adapted one
    (0.2121, 0.18)
    >>> AnkleHip().label
    'ANKLE_HIP'
    """

    # A class attribute, not a dataclass field (unannotated); a subclass may make it one, as
    # MinimumNormProjection does so that each weighted variant has its own name.
    name = ""
    adapts: ClassVar[bool] = True
    invalid_reason: ClassVar[str] = "invalid_adaptation"
    #: set by the registry for strategies loaded from a file: "/abs/path.py:Object"
    source: str | None = field(default=None, compare=False, repr=False, kw_only=True)

    @property
    def label(self) -> str:
        """The name as figures print it (upper case)."""
        return self.name.upper()

    @property
    def ref(self) -> str:
        """What :func:`get` needs to find this strategy in another process."""
        return self.source or self.name

    def adapt(self, s: Situation) -> Adaptation | ca.SX:
        """The torques that put the CoP on ``s.edge``: the strategy's law while it adapts.

        Called once, symbolically, when the closed loop is built; the result is compiled into the rollout.
        The switching law applies it only while the default CoP is outside the RoT, so it should be
        continuous there (equal to ``s.tau_default`` when the default CoP is on the edge).

        Parameters
        ----------
        s : Situation
            The state, the default torques, the violated edge and the CoP condition (CasADi SX).

        Returns
        -------
        Adaptation or casadi.SX
            An :class:`Adaptation`, or just the torques [N m] as an n x 1 SX.

        Raises
        ------
        NotImplementedError
            In the base class: a strategy must define it.
        """
        raise NotImplementedError(f"strategy {self.name!r} defines no adapt(situation)")


# --------------------------------------------------------------------- built-ins
@dataclass(frozen=True)
class DefaultLaw(Strategy):
    """The default law alone (LQR about the setpoint), never adapted."""

    name = "lqr"
    adapts = False

    def adapt(self, s: Situation) -> Adaptation:
        return Adaptation(s.tau_default)


@dataclass(frozen=True)
class AnkleTorqueReduction(Strategy):
    """Ankle Torque Reduction (Eq. 14): tau_1 such that the CoP is on the edge."""

    name = "atr"

    def adapt(self, s: Situation) -> Adaptation:
        if s.external:  # Eq. (14) from the CoP condition that includes the external force
            rest = s.cop_rhs - (ca.mtimes(s.cop_row[1:], s.tau_default[1:]) if s.n > 1 else 0)
            tau1 = rest / s.cop_row[0]
            return Adaptation(ca.vertcat(tau1, s.tau_default[1:]) if s.n > 1 else tau1)
        return Adaptation(s.evaluate(s.sym.atr))


@dataclass(frozen=True)
class UniformTorqueReduction(Strategy):
    """Uniform Torque Reduction: ``alpha * tau_d`` with the CoP on the edge; alpha
    outside [0, 1] is reported as ``alpha_out_of_range``."""

    name = "utr"
    invalid_reason = "alpha_out_of_range"

    def adapt(self, s: Situation) -> Adaptation:
        alpha = s.cop_rhs / ca.mtimes(s.cop_row, s.tau_default) if s.external else s.evaluate(s.sym.utr)
        valid = ca.logic_and(alpha >= -1e-12, alpha <= 1 + 1e-12)
        return Adaptation(alpha * s.tau_default, alpha, valid)


@dataclass(frozen=True)
class MinimumNormProjection(Strategy):
    """Minimum-norm CoP projection: the torques closest to tau_d in the W-norm whose CoP is on the edge.

    ``argmin (tau - tau_d)^T W (tau - tau_d)`` subject to ``cop(tau) = edge``. The CoP
    condition is linear in tau, ``a @ tau = b``, so
    ``tau = tau_d + W^-1 a^T (b - a tau_d) / (a W^-1 a^T)``.
    The built-in ``mnp`` is the unweighted projection (W = identity).

    Parameters
    ----------
    weights : tuple of float, or None
        The diagonal of W [-], one per joint, each > 0 (``inf`` keeps a joint's torque unchanged, not
        all inf); None: the identity. ``weights = (1, inf, ..., inf)`` is ATR.
    name : str
        The strategy's name; a variant with other weights needs its own (names are unique in the
        registry), e.g. ``"mnp_hip"``.
    source : str or None
        Keyword only, set by the registry for a strategy loaded from a file; leave it None.

    Raises
    ------
    StrategyError
        A weight that is not > 0, or all weights infinite.

    Examples
    --------
    With every weight but the ankle's infinite, the projection moves only tau_1: it is ATR.

    >>> import math
    >>> from balance_opt import MinimumNormProjection
    >>> from balance_opt.sim.strategies import get
    >>> ankle_only = MinimumNormProjection(weights=(1, math.inf, math.inf), name="mnp_ankle")
    >>> import numpy as np
    >>> from balance_opt import LQR, Model, Robot
    >>> from balance_opt.sim.switching import law_function
    >>> model = Model(Robot.atlas())
    >>> q = np.array([0.3546, 1.2473, 1.6096])  # [rad]
    >>> law, dq = LQR(model, q), model.push(q, 30.0)  # right after a 30 kg m/s push
    >>> state = dict(q=q, dq=dq, q_ref=q, K=law.K, tau_ref=law.tau_ref, rot=model.robot.rot, P=model.P)
    >>> tau = law_function(ankle_only, 3, model.signs)(**state)["tau"].full()
    >>> bool(np.allclose(tau, law_function(get("atr"), 3, model.signs)(**state)["tau"].full()))
    True
    """

    weights: tuple[float, ...] | None = None
    name: str = "mnp"  # give a weighted variant its own name, e.g. "mnp_hip"

    def __post_init__(self) -> None:
        if self.weights is not None:
            w = tuple(float(v) for v in self.weights)
            if any(not (v > 0) for v in w) or all(math.isinf(v) for v in w):
                raise StrategyError(f"mnp weights must be > 0 (inf keeps a torque fixed), not all inf; got {w}")
            object.__setattr__(self, "weights", w)

    def inverse_weights(self, n: int) -> ca.DM:
        """The inverse weights diag(W^-1) for n joints.

        Parameters
        ----------
        n : int
            The number of joints.

        Returns
        -------
        casadi.DM
            diag(W^-1) [-], n x 1 (0 for an infinite weight; ones for ``weights=None``).

        Raises
        ------
        StrategyError
            ``weights`` that are not one per joint.
        """
        if self.weights is None:
            return ca.DM.ones(n)
        if len(self.weights) != n:
            raise StrategyError(f"mnp has {len(self.weights)} weights but the robot has {n} joints; give one per joint")
        return ca.DM([0.0 if math.isinf(w) else 1.0 / w for w in self.weights])

    def adapt(self, s: Situation) -> Adaptation:
        """The W-norm projection of the default torques onto the CoP condition.

        Parameters
        ----------
        s : Situation
            The state, the default torques and the CoP condition ``cop_row @ tau = cop_rhs``.

        Returns
        -------
        Adaptation
            ``tau = tau_d + W^-1 a^T (b - a tau_d) / (a W^-1 a^T)`` [N m], with ``a = cop_row``, ``b = cop_rhs``.
        """
        a = s.cop_row.T  # n x 1
        winv_a = self.inverse_weights(s.n) * a
        step = (s.cop_rhs - ca.mtimes(a.T, s.tau_default)) / ca.mtimes(a.T, winv_a)
        return Adaptation(s.tau_default + winv_a * step)


# ---------------------------------------------------------------------- registry
_BUILTINS = ("lqr", "atr", "utr", "mnp")


def _check_invalid_reason(strategy: Strategy) -> None:
    """Refuse an ``invalid_reason`` that is not a name, or that another reason of
    :data:`balance_opt.reasons.REASONS` already means (``survived`` would even count the failure as survival)."""
    why = strategy.invalid_reason
    if not isinstance(why, str) or not NAME.match(why):
        raise StrategyError(f"strategy {strategy.name!r}: invalid_reason {why!r} must be lower-case letters, "
                            "digits and '_', starting with a letter")
    if why in reason_names() and reason(why).kind != "adaptation":
        raise StrategyError(f"strategy {strategy.name!r}: invalid_reason {why!r} already names another failure "
                            f"({reason(why).meaning}); keep the default 'invalid_adaptation' or choose a new name")


_REGISTRY: Registry[Strategy] = Registry("strategy", "strategies", Strategy, "balance_opt.sim.strategies.Strategy",
                                         StrategyError, _BUILTINS, _check_invalid_reason)


def register(strategy: Strategy) -> Strategy:
    """Add a strategy (an instance) to the registry under its name and return it."""
    return _REGISTRY.register(strategy)


for _cls in (DefaultLaw, AnkleTorqueReduction, UniformTorqueReduction, MinimumNormProjection):
    register(_cls())


def builtin_names() -> tuple[str, ...]:
    """The built-in strategies: lqr, atr, utr, mnp."""
    return _BUILTINS


def names() -> tuple[str, ...]:
    """Every registered strategy: the built-ins, then user strategies in registration order."""
    return _REGISTRY.names()


def get(spec: "str | Strategy") -> Strategy:
    """The strategy a name (``"atr"``), a file reference (``"path/to/file.py:Name"``,
    a Strategy subclass or instance defined in that file) or an instance stands for.

    Loading a file runs its code (as an import does) and registers its strategy;
    nothing else is imported from the path."""
    return _REGISTRY.get(spec)


def digest(strategy: Strategy) -> str:
    """A fingerprint of a user strategy's source file ('' for built-ins), for result keys."""
    return file_digest(strategy.source)


def resolve_criteria(criteria, key: str = "cop_in_rot"):
    """``criteria`` (:class:`~balance_opt.options.Criteria`) with each ``cop_in_rot`` reference replaced by the
    registered name of the strategy it names (a file reference loads its strategy).

    Parameters
    ----------
    criteria : Criteria
        The failure criteria.
    key : str
        How the caller names the field in its messages (``--cop-in-rot`` on the command line).

    Raises
    ------
    StrategyError
        Where an entry names no strategy; the message starts with ``key``.
    """
    try:
        names = tuple(get(s).name for s in criteria.cop_in_rot)
    except StrategyError as exc:
        raise StrategyError(f"{key}: {exc}") from None
    return criteria if names == criteria.cop_in_rot else dataclasses.replace(criteria, cop_in_rot=names)
