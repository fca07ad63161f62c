"""The reference path: bracketing and bisection with every run at the simulator's own step."""

from __future__ import annotations

from balance_opt.bounds.bracket import PROBES, limits_of, search, start, steps_of, unpushed_fails
from balance_opt.bounds.result import Bounds, Limit
from balance_opt.options import BoundSearch

__all__ = ["reference_bounds", "bounds_above"]


def reference_bounds(sim, options: BoundSearch, limits: bool = True) -> Bounds:
    """Bracketing and bisection as ``options`` say (its ``method`` aside), every run at the simulator's
    own step; ``limits``: say what limits each side (two more runs)."""
    tol, p_max = options.tol, options.p_max
    steps0 = steps_of(sim)
    notes: list[str] = []
    sims = 1
    if not sim.survives([0.0])[0]:
        return unpushed_fails(sim, tol, sims, "reference")
    sides = start(options)
    sims += search(sim.survives, sides, tol, p_max, notes)
    result = {s.sign: s.lo or 0.0 for s in sides}
    monotone = True
    if options.check:
        probes = [s * f * result[s] for s in (+1, -1) for f in PROBES if result[s] > 0]
        if probes:
            for p, survived in zip(probes, sim.survives(probes)):
                if not survived:
                    monotone = False
                    notes.append(f"not monotone: push {p:.4g} kg m/s below the bound fails")
            sims += len(probes)
    lim: dict[int, Limit | None] = {+1: None, -1: None}
    if limits:
        lim, extra = limits_of(sim, sides)
        sims += extra
    return Bounds(sim.strategy, result[+1], -result[-1], tol, sims, monotone, tuple(notes),
                  steps_of(sim) - steps0, "reference", lim[+1], lim[-1])


def bounds_above(sim, options: BoundSearch, floor: float) -> Bounds | None:
    """The reference path's bounds (no monotonicity probes, no limits), or None as soon as a side fails a
    push ``hi <= floor - tol`` [kg m/s].

    Where survival is monotone in the push (as every bound assumes), min(p+, -p-) is then below
    ``floor - tol``: a caller that keeps only the poses whose min(p+, -p-) may come within ``tol`` of
    ``floor`` (a dense scan's contenders for its best) need not bisect further. Where ``floor - tol``
    exceeds 4 tol, each side is tried there first (a pose below the floor costs that one round: a failed push
    below the floor says so whether or not the unpushed robot survives), then the unpushed robot, then each
    side is bracketed from there (stepping toward its guess) and bisected to tol; otherwise the search is
    :func:`reference_bounds`'s.

    Parameters
    ----------
    sim : Simulator or oracle
        Anything with ``survives(pushes)`` (and ``strategy``), as for :func:`reference_bounds`.
    options : BoundSearch
        The tolerance, guess, spread and cap (``check`` and ``method`` aside).
    floor : float
        The min(p+, -p-) [kg m/s] a pose must come within ``tol`` of to be kept (-inf: every pose).

    Returns
    -------
    Bounds or None
        p+ >= 0 and p- <= 0 [kg m/s] to ``tol`` (``method="reference"``), or None where the search stopped
        below the floor.
    """
    tol, p_max = options.tol, options.p_max
    steps0 = steps_of(sim)
    sides = start(options)
    # (hi <= floor - tol, not hi + tol <= floor: the first trial is floor - tol itself, and the sum may round up)
    below = lambda sides: any(s.hi is not None and s.hi <= floor - tol for s in sides)  # noqa: E731
    notes: list[str] = []
    sims = 0
    if floor - tol > 4 * tol:  # (the smallest guess start() takes)
        for side, m in zip(sides, options.magnitudes):
            side.trial, side.step = min(floor - tol, p_max), max(m - (floor - tol), side.step)
        rounds = iter((False,))  # one round: search's stop is asked before each
        sims += search(sim.survives, sides, tol, p_max, notes, stop=lambda _: next(rounds, True))
        if below(sides):  # (monotone survival: whatever the unpushed robot does, min(p+, -p-) < floor - tol)
            return None
    sims += 1
    if not sim.survives([0.0])[0]:
        return unpushed_fails(sim, tol, sims, "reference")
    sims += search(sim.survives, sides, tol, p_max, notes, stop=below)
    if below(sides):
        return None
    result = {s.sign: s.lo or 0.0 for s in sides}
    return Bounds(sim.strategy, result[+1], -result[-1], tol, sims, True, tuple(notes), steps_of(sim) - steps0,
                  "reference")
