"""Perturbation bounds: the largest survivable pushes p+ > 0 and p- < 0 [kg m/s].

Survival is assumed monotone in |p| (a push that is survived implies every smaller
one of the same sign is). Each side is bracketed by doubling from a first guess,
then the bracket is shrunk by bisection to ``tol``; both sides run together in
one batch per round. The result is the largest push *known to be survived*
(so ``p_plus <= true bound < p_plus + tol``). With ``check`` the monotonicity
assumption is tested at a few pushes below each bound, and any violation is
reported in ``Bounds.notes``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, asdict

import numpy as np

from .dynamics import Model
from .simulate import Criteria, Settings, Simulator

__all__ = ["Bounds", "perturbation_bounds", "bounds_of"]


@dataclass(frozen=True)
class Bounds:
    """p_plus >= 0 and p_minus <= 0 [kg m/s], the number of simulations used, and notes."""

    strategy: str
    p_plus: float
    p_minus: float
    tol: float
    simulations: int
    monotone: bool = True
    notes: tuple[str, ...] = ()

    @property
    def symmetric_cost(self) -> float:
        """The paper's J = (p+ + p-)^2 [(kg m/s)^2]."""
        return (self.p_plus + self.p_minus) ** 2

    @property
    def smaller(self) -> float:
        """min(p+, -p-) [kg m/s], the smaller magnitude of both bounds (Fig. 6)."""
        return min(self.p_plus, -self.p_minus)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["notes"] = list(self.notes)
        return d


def bounds_of(sim: Simulator, tol: float = 0.01, guess: float | tuple[float, float] = 40.0,
              p_max: float = 2000.0, check: bool = True) -> Bounds:
    """Perturbation bounds of a prepared :class:`Simulator` (see :func:`perturbation_bounds`)."""
    if not tol > 0:
        raise ValueError(f"tol must be > 0 kg m/s, got {tol}")
    g_plus, g_minus = (guess, guess) if np.isscalar(guess) else guess
    g_plus, g_minus = max(abs(float(g_plus)), 4 * tol), max(abs(float(g_minus)), 4 * tol)
    sims = 0
    notes: list[str] = []
    # state per side: lo = largest survived magnitude, hi = smallest failed magnitude (None: unknown)
    lo = {+1: 0.0, -1: 0.0}
    hi: dict[int, float | None] = {+1: None, -1: None}
    trial = {+1: g_plus, -1: g_minus}

    first = sim.survives([0.0])
    sims += 1
    if not first[0]:
        reason = sim.outcomes([0.0])[0].reason
        return Bounds(sim.strategy, 0.0, 0.0, tol, sims + 1, True, (f"the unpushed robot already fails ({reason})",))

    while True:
        sides = [s for s in (+1, -1) if hi[s] is None or hi[s] - lo[s] > tol]
        if not sides:
            break
        pushes = []
        for s in sides:
            if hi[s] is None:
                pushes.append(s * trial[s])
            else:
                pushes.append(s * 0.5 * (lo[s] + hi[s]))
        ok = sim.survives(pushes)
        sims += len(pushes)
        for s, p, survived in zip(sides, pushes, ok):
            mag = abs(p)
            if survived:
                lo[s] = mag
                if hi[s] is None:
                    trial[s] = 2 * mag
                    if trial[s] > p_max:
                        hi[s] = lo[s]  # stop: the bound exceeds p_max
                        notes.append(f"{'p+' if s > 0 else 'p-'} exceeds p_max = {p_max} kg m/s; reported as {mag}")
            else:
                hi[s] = mag
    monotone = True
    if check:
        probes = [s * f * lo[s] for s in (+1, -1) for f in (0.25, 0.5, 0.75) if lo[s] > 0]
        if probes:
            ok = sim.survives(probes)
            sims += len(probes)
            for p, survived in zip(probes, ok):
                if not survived:
                    monotone = False
                    notes.append(f"not monotone: push {p:.4g} kg m/s below the bound fails")
    return Bounds(sim.strategy, lo[+1], -lo[-1], tol, sims, monotone, tuple(notes))


def perturbation_bounds(model: Model, q_ref, strategy: str = "lqr", tol: float = 0.01, *,
                        settings: Settings | None = None, criteria: Criteria | None = None,
                        locked: bool = False, guess: float | tuple[float, float] = 40.0,
                        p_max: float = 2000.0, check: bool = True) -> Bounds:
    """The largest positive and most negative pushes [kg m/s] at the CoM that the robot at rest at
    ``q_ref`` survives under ``strategy``, to ``tol`` kg m/s.

    ``guess`` (one magnitude, or (p+, |p-|)) is where the bracketing starts; ``locked`` uses the
    joint-locked lump of the robot in pose q_ref. See :class:`Criteria` for what counts as survived."""
    sim = Simulator(model, q_ref, strategy, settings, criteria, locked=locked)
    return bounds_of(sim, tol=tol, guess=guess, p_max=p_max, check=check)
