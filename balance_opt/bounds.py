"""Perturbation bounds: the largest survivable pushes p+ > 0 and p- < 0 [kg m/s].

Survival is assumed monotone in |p| (a push that is survived implies every smaller
one of the same sign is). Each side is bracketed by growing steps away from a first
guess, then the bracket is shrunk by bisection to ``tol``; both sides run together
in one batch per round. The result is the largest push *known to be survived*
(so ``p_plus <= true bound < p_plus + tol``). With ``check`` the monotonicity
assumption is tested at a few pushes below each bound, and any violation is
reported in ``Bounds.notes``.
"""

from __future__ import annotations

from dataclasses import dataclass, asdict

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
              p_max: float = 2000.0, check: bool = True, spread: float = 1.0) -> Bounds:
    """Perturbation bounds of a prepared :class:`Simulator` (see :func:`perturbation_bounds`).

    Each side starts at its ``guess`` and steps away from it by ``spread * guess``, the step
    doubling each time, until survival and failure are bracketed; then it bisects. A small
    ``spread`` (say 0.02) pays off when the guess is a nearby bound (pose optimisation).
    No push beyond ``p_max`` is tried: a side that survives ``p_max`` itself is reported as
    ``p_max`` with a note."""
    if not tol > 0:
        raise ValueError(f"tol must be > 0 kg m/s, got {tol}")
    if not spread > 0:
        raise ValueError(f"spread must be > 0, got {spread}")
    p_max = float(p_max)
    g_plus, g_minus = (guess, guess) if np.isscalar(guess) else guess
    # never try beyond p_max: the cap is itself a trial, so a capped bound has p_max survived
    guesses = {s: min(max(abs(float(g)), 4 * tol), p_max) for s, g in ((+1, g_plus), (-1, g_minus))}
    notes: list[str] = []
    sims = 1
    if not sim.survives([0.0])[0]:
        reason = sim.outcomes([0.0])[0].reason
        return Bounds(sim.strategy, 0.0, 0.0, tol, sims + 1, True, (f"the unpushed robot already fails ({reason})",))

    # per side: lo = largest magnitude known survived, hi = smallest known failed (None: not yet)
    lo: dict[int, float | None] = {+1: None, -1: None}
    hi: dict[int, float | None] = {+1: None, -1: None}
    step = {s: spread * guesses[s] for s in (+1, -1)}
    trial = dict(guesses)
    capped = {+1: False, -1: False}

    def open_sides():
        return [s for s in (+1, -1) if not capped[s] and (lo[s] is None or hi[s] is None or hi[s] - lo[s] > tol)]

    while sides := open_sides():
        pushes = []
        for s in sides:
            if lo[s] is not None and hi[s] is not None:
                trial[s] = 0.5 * (lo[s] + hi[s])
            pushes.append(s * trial[s])
        for s, p, survived in zip(sides, pushes, sim.survives(pushes)):
            mag = abs(p)
            if survived:
                lo[s] = mag
                if hi[s] is None:
                    if mag >= p_max:
                        capped[s] = True
                        notes.append(f"{'p+' if s > 0 else 'p-'} reaches p_max = {p_max} kg m/s (survived there); "
                                     f"reported as {mag:g}")
                    else:
                        trial[s] = min(mag + step[s], p_max)
                        step[s] *= 2
            else:
                hi[s] = mag
                if lo[s] is None:
                    trial[s] = mag - step[s]
                    step[s] *= 2
                    if trial[s] <= tol:
                        lo[s] = 0.0  # the unpushed robot survives (checked above)
        sims += len(pushes)
    result = {s: lo[s] or 0.0 for s in (+1, -1)}
    monotone = True
    if check:
        probes = [s * f * result[s] for s in (+1, -1) for f in (0.25, 0.5, 0.75) if result[s] > 0]
        if probes:
            for p, survived in zip(probes, sim.survives(probes)):
                if not survived:
                    monotone = False
                    notes.append(f"not monotone: push {p:.4g} kg m/s below the bound fails")
            sims += len(probes)
    return Bounds(sim.strategy, result[+1], -result[-1], tol, sims, monotone, tuple(notes))


def perturbation_bounds(model: Model, q_ref, strategy: str = "lqr", tol: float = 0.01, *,
                        settings: Settings | None = None, criteria: Criteria | None = None,
                        locked: bool = False, guess: float | tuple[float, float] = 40.0,
                        p_max: float = 2000.0, check: bool = True, spread: float = 1.0) -> Bounds:
    """The largest positive and most negative pushes [kg m/s] at the CoM that the robot at rest at
    ``q_ref`` survives under ``strategy``, to ``tol`` kg m/s.

    ``guess`` (one magnitude, or (p+, |p-|)) is where the bracketing starts; ``locked`` uses the
    joint-locked lump of the robot in pose q_ref. See :class:`Criteria` for what counts as survived."""
    sim = Simulator(model, q_ref, strategy, settings, criteria, locked=locked)
    return bounds_of(sim, tol=tol, guess=guess, p_max=p_max, check=check, spread=spread)
