"""The result of a bound search: :class:`Bounds` (p+, p-) and what limits each side (:class:`Limit`);
:class:`BoundPair`, the two signed bounds alone."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import NamedTuple

__all__ = ["BoundPair", "Bounds", "Limit"]


class BoundPair(NamedTuple):
    """The two signed bounds [kg m/s]: ``p_plus >= 0`` (toward the toes) and ``p_minus <= 0``. A tuple
    ``(p+, p-)``; its properties name what is derived from it, so that no caller negates p- by hand."""

    p_plus: float
    p_minus: float

    @property
    def magnitudes(self) -> tuple[float, float]:
        """``(p+, |p-|)`` [kg m/s], e.g. a bracketing guess."""
        return (self.p_plus, -self.p_minus)

    @property
    def smaller(self) -> float:
        """min(p+, -p-) [kg m/s], the smaller magnitude (Fig. 6)."""
        return min(self.p_plus, -self.p_minus)

    @property
    def asymmetry(self) -> float:
        """p+ + p- [kg m/s]: 0 for symmetric bounds; the paper's J is its square."""
        return self.p_plus + self.p_minus


@dataclass(frozen=True)
class Limit:
    """What ends the first failing push just beyond a bound: that push [kg m/s] (signed; None
    when capped at p_max), the reason (a name of :data:`balance_opt.reasons.REASONS`: a failure or
    invalid adaptation of that push, or ``p_max``), the time of the failure t_fail [s]
    (the horizon for ``not_recovered``) and for ``not_recovered`` the residual at the horizon
    (:attr:`Outcome.residual <balance_opt.sim.simulator.Outcome.residual>`, else None)."""

    push: float | None
    reason: str
    t_fail: float | None = None
    residual: tuple[float, float] | None = None

    @classmethod
    def of(cls, outcome) -> "Limit":
        t = None if outcome.t_fail is None else round(float(outcome.t_fail), 9)  # the step sum's rounding off
        # the residual to 6 significant digits: a diagnostic, the same from compiled and interpreted runs
        residual = None if outcome.residual is None else (float(f"{outcome.residual[0]:.6g}"),
                                                          float(f"{outcome.residual[1]:.6g}"))
        return cls(float(outcome.push), outcome.reason, t, residual)


@dataclass(frozen=True)
class Bounds:
    """The result of a bound search: p+ and p-, what limits each, and what the search cost.

    Parameters
    ----------
    strategy : str
        The strategy's name.
    p_plus : float
        The largest push toward the toes known to be survived [kg m/s], >= 0.
    p_minus : float
        The most negative push (toward the heel) known to be survived [kg m/s], <= 0.
    tol : float
        The bisection tolerance [kg m/s]: a push ``tol`` beyond each bound failed.
    simulations : int
        The simulations the search ran.
    monotone : bool
        False where the ``check`` probes below a bound found a failure (see ``notes``).
    notes : tuple of str
        What the search noticed (a monotonicity violation, a side capped at ``p_max``, ...).
    steps : int
        The steps integrated over all those simulations (RK4 steps, or for ``"continuous"`` trial steps,
        accepted and rejected; 0 where not counted).
    method : str
        The path that found the bounds: ``"continuous"`` (the continuous-time model), ``"fixed"`` or
        ``"fast"`` (its former name; the fixed-step fast path), or ``"reference"``.
    limit_plus, limit_minus : Limit or None
        What limits each side (:class:`Limit`: the reason and time of the failure of the first failing
        push just beyond the bound); None where not asked for (``limits=False``).
    offsets : (float or None, float or None), or None
        Fast path: per side the reference-step bound's centre minus the coarse prediction's [kg m/s]
        (None where not predicted); pass it as ``shift`` at a nearby pose. Not compared, not stored.

    Examples
    --------
    >>> from balance_opt import Bounds
    >>> b = Bounds(strategy="atr", p_plus=44.17, p_minus=-20.87, tol=0.01, simulations=43)
    >>> b.smaller, b.pair.magnitudes
    (20.87, (44.17, 20.87))
    >>> round(b.symmetric_cost, 2)  # the paper's J = (p+ + p-)^2 [(kg m/s)^2]
    542.89
    """

    strategy: str
    p_plus: float
    p_minus: float
    tol: float
    simulations: int
    monotone: bool = True
    notes: tuple[str, ...] = ()
    steps: int = 0
    method: str = "reference"
    limit_plus: Limit | None = None
    limit_minus: Limit | None = None
    # fast path: per side (p+, p-) the reference-step bound's centre minus the coarse prediction's
    # [kg m/s of |p|] (None where not predicted); pass it as ``shift`` at a nearby pose. Not stored.
    offsets: tuple[float | None, float | None] | None = field(default=None, compare=False)

    @property
    def pair(self) -> BoundPair:
        """(p+, p-) as a :class:`BoundPair`."""
        return BoundPair(self.p_plus, self.p_minus)

    @property
    def symmetric_cost(self) -> float:
        """The paper's J = (p+ + p-)^2 [(kg m/s)^2]."""
        return (self.p_plus + self.p_minus) ** 2

    @property
    def smaller(self) -> float:
        """min(p+, -p-) [kg m/s], the smaller magnitude of both bounds (Fig. 6)."""
        return min(self.p_plus, -self.p_minus)

    def to_dict(self) -> dict:
        """The bounds as plain data (JSON), as the task store and ``balance-opt bounds --json`` write them.

        Returns
        -------
        dict
            Every field but ``offsets``; ``notes`` a list, ``limit_plus`` and ``limit_minus`` dicts (or None).

        Examples
        --------
        >>> from balance_opt import Bounds
        >>> Bounds("lqr", 25.22, -12.12, 0.01, 20).to_dict()["p_minus"]
        -12.12
        """
        d = asdict(self)
        d.pop("offsets")
        d["notes"] = list(self.notes)
        return d

