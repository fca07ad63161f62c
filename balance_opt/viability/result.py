"""The result of a viability bound: :class:`ViabilitySide` (one side, with its certificate) and
:class:`ViabilityBounds` (both sides, beside the built-in strategies' bounds)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from balance_opt.bounds.result import Bounds
from balance_opt.sim.outcome import Outcome
from balance_opt.viability.problem import Recovery

__all__ = ["Attempt", "ViabilitySide", "ViabilityBounds"]


@dataclass(frozen=True)
class Attempt:
    """One push the certificate's search tracked.

    Attributes
    ----------
    push : float
        The push [kg m/s] (signed).
    source : str
        The recovery tracked: ``optimum`` (the NLP's), ``margins`` (the NLP's with the certificate's
        margins), ``fixed`` (a recovery at that push), or ``none`` where no recovery was found.
    reason : str
        The tracked run's outcome (``survived`` or a failure of :data:`balance_opt.reasons.REASONS`), or
        ``no_recovery``.
    t_fail : float or None
        The failure's time [s].
    """

    push: float
    source: str
    reason: str
    t_fail: float | None = None


@dataclass(frozen=True)
class ViabilitySide:
    """One side of a viability bound: the certified push, the NLP optimum beside it, and how they were found.

    Attributes
    ----------
    side : int
        +1 (p+, toward the toes) or -1 (p-, toward the heel).
    bound : float
        The reported viability bound [kg m/s] (signed): the largest push (in magnitude) with a
        certificate, never smaller in magnitude than the best strategy's bound.
    certified_by : str
        What certifies ``bound``: ``tracking`` (the tracking law survived it in the simulation), or the
        name of the built-in strategy whose own bound it is.
    tracked : float or None
        The largest push [kg m/s] the tracking law was found to survive (None: none above 0 was).
    nlp : float or None
        The NLP optimum [kg m/s] (signed; not certified), None where no start solved.
    gap : float or None
        ``|nlp| - |bound|`` [kg m/s]: how far the optimum lies beyond the certified bound.
    strategy : str
        The built-in strategy with the largest bound on this side.
    strategy_bound : float
        Its bound [kg m/s] (signed).
    optima : tuple of dict
        Every start's solve (:meth:`Recovery.summary`: push, status, iterations, seconds, start), the
        spread of the local optima.
    attempts : tuple of Attempt
        The pushes the certificate's search tracked, in order.
    tol : float
        The certificate's bisection tolerance [kg m/s]: a push ``tol`` beyond ``tracked`` was not certified
        (or was the NLP optimum).
    seconds : float
        The side's wall time [s] (solves and simulations).
    outcome : Outcome or None
        The tracked run of ``tracked`` (None where nothing was tracked).
    recovery : Recovery or None
        The recovery tracked at ``tracked`` (for a warm start; not in :meth:`to_dict`).
    optimum : Recovery or None
        The NLP optimum's solve (not in :meth:`to_dict`).
    """

    side: int
    bound: float
    certified_by: str
    tracked: float | None
    nlp: float | None
    gap: float | None
    strategy: str
    strategy_bound: float
    optima: tuple[dict, ...]
    attempts: tuple[Attempt, ...]
    tol: float
    seconds: float
    outcome: Outcome | None = None
    recovery: Recovery | None = field(default=None, compare=False, repr=False)
    optimum: Recovery | None = field(default=None, compare=False, repr=False)

    @property
    def spread(self) -> tuple[float, float] | None:
        """(smallest, largest) push [kg m/s] of the solved starts' local optima (None: none solved)."""
        pushes = [o["push"] for o in self.optima if o["ok"]]
        return (min(pushes), max(pushes)) if pushes else None

    def to_dict(self) -> dict:
        """The side as plain data (JSON): every field but the recoveries; attempts and the outcome as dicts."""
        return {
            "side": self.side, "bound": self.bound, "certified_by": self.certified_by, "tracked": self.tracked,
            "nlp": self.nlp, "gap": self.gap, "strategy": self.strategy, "strategy_bound": self.strategy_bound,
            "optima": [dict(o) for o in self.optima], "spread": self.spread,
            "attempts": [a.__dict__ for a in self.attempts], "tol": self.tol, "seconds": self.seconds,
            "outcome": None if self.outcome is None else self.outcome.to_dict(),
        }


@dataclass(frozen=True)
class ViabilityBounds:
    """Viability bounds at one setpoint, both sides, beside the built-in strategies' bounds.

    Attributes
    ----------
    robot : str
        The robot's name.
    q_ref : ndarray
        The setpoint [rad], shape (n,).
    plus, minus : ViabilitySide or None
        The sides (None: not asked for).
    strategies : dict of str to Bounds
        The built-in strategies' bounds under the same criteria.
    seconds : float
        The wall time [s] of everything.

    Examples
    --------
    >>> import numpy as np
    >>> from balance_opt.viability.result import ViabilityBounds
    >>> ViabilityBounds("atlas", np.zeros(3), None, None, {}, 0.0).p_plus is None
    True
    """

    robot: str
    q_ref: np.ndarray
    plus: ViabilitySide | None
    minus: ViabilitySide | None
    strategies: dict[str, Bounds]
    seconds: float

    @property
    def p_plus(self) -> float | None:
        """The certified p+ [kg m/s] (None: not computed)."""
        return None if self.plus is None else self.plus.bound

    @property
    def p_minus(self) -> float | None:
        """The certified p- [kg m/s] (None: not computed)."""
        return None if self.minus is None else self.minus.bound

    def to_dict(self) -> dict:
        """The bounds as plain data (JSON).

        Returns
        -------
        dict
            ``robot``, ``q_ref`` [rad], ``p_plus``, ``p_minus`` [kg m/s], ``plus``, ``minus``
            (:meth:`ViabilitySide.to_dict`), ``strategies`` (``{name: Bounds.to_dict()}``) and ``seconds``.
        """
        return {
            "robot": self.robot, "q_ref": [float(v) for v in self.q_ref], "p_plus": self.p_plus,
            "p_minus": self.p_minus, "plus": None if self.plus is None else self.plus.to_dict(),
            "minus": None if self.minus is None else self.minus.to_dict(),
            "strategies": {k: b.to_dict() for k, b in self.strategies.items()}, "seconds": self.seconds,
        }
