"""The reference path: bracketing and bisection with every run at the simulator's own step."""

from __future__ import annotations

from balance_opt.bounds.bracket import PROBES, limits_of, search, start, steps_of, unpushed_fails
from balance_opt.bounds.result import Bounds, Limit
from balance_opt.options import BoundSearch

__all__ = ["reference_bounds"]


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


