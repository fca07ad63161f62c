"""One side's search: the bracketing and bisection state machine shared by both paths.

A :class:`Side` holds what is known of one side (+1: p+, -1: p-): the largest magnitude known survived and
the smallest known failed; :func:`search` drives every open side with a batch oracle ``survives(pushes)``
until each bracket is at most ``tol`` wide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from balance_opt.bounds.result import Bounds, Limit
from balance_opt.options import BoundSearch
from balance_opt.sim.outcome import Outcome
from balance_opt.sim.simulator import Simulator

__all__ = ["PROBES", "Side", "capped_note", "limits_of", "search", "start", "steps_of", "tol_above", "unpushed_fails"]

PROBES = (0.25, 0.5, 0.75)  # fractions of a bound probed by the monotonicity check


def tol_above(lo: float, tol: float, p_max: float = math.inf) -> float:
    """The push magnitude a tol above ``lo`` whose bracket with ``lo`` is closed.

    ``lo + tol`` rounds to more than ``tol`` above ``lo`` about half the time, and a bracket that rounding
    left wider than ``tol`` costs one more run to close.

    Parameters
    ----------
    lo : float
        A magnitude known survived [kg m/s], >= 0.
    tol : float
        The bracket's width [kg m/s], > 0.
    p_max : float, optional
        The largest magnitude tried [kg m/s].

    Returns
    -------
    float
        The largest float at most ``min(lo + tol, p_max)`` whose distance from ``lo`` is at most ``tol``
        [kg m/s].
    """
    hi = min(lo + tol, p_max)
    while hi - lo > tol:
        hi = math.nextafter(hi, -math.inf)
    return hi


@dataclass
class Side:
    """The search state of one side: sign +1 (p+) or -1 (p-), magnitudes [kg m/s].

    ``lo`` is the largest magnitude known survived, ``hi`` the smallest known failed
    (None: not yet); ``trial`` the next magnitude while bracketing, ``step`` the
    bracketing step (doubled after each use)."""

    sign: int
    trial: float
    step: float
    lo: float | None = None
    hi: float | None = None
    capped: bool = False
    done: bool = False  # found by other means (bracket confirmed at the reference step)
    zero_assumed: bool = False  # lo = 0 was set without a run at p = 0 (the unpushed robot survives)
    shift: float = 0.0  # expected reference-step bound minus coarse prediction [kg m/s of |p|]
    centre: float | None = None  # the coarse prediction's centre, once confirmed

    @property
    def label(self) -> str:
        return "p+" if self.sign > 0 else "p-"

    def is_open(self, tol: float) -> bool:
        return not (self.capped or self.done) and (self.lo is None or self.hi is None or self.hi - self.lo > tol)

    def next_push(self) -> float:
        if self.lo is not None and self.hi is not None:
            self.trial = 0.5 * (self.lo + self.hi)
        return self.sign * self.trial

    def record(self, mag: float, survived: bool, tol: float, p_max: float, notes: list[str]) -> None:
        """Update with the outcome of the push of magnitude ``mag``."""
        if survived:
            self.lo = mag
            if self.hi is None:
                if mag >= p_max:
                    self.capped = True
                    notes.append(capped_note(self, p_max))
                else:
                    self.trial = min(mag + self.step, p_max)
                    self.step *= 2
        else:
            self.hi = mag
            if self.lo is None:
                self.trial = mag - self.step
                self.step *= 2
                if self.trial <= tol:
                    self.lo = 0.0  # the unpushed robot survives (checked before)
                    self.zero_assumed = True


def search(survives, sides: list[Side], tol: float, p_max: float, notes: list[str], stop=None) -> int:
    """Bracket and bisect every side to ``tol`` with the batch oracle ``survives(pushes)``;
    returns the number of simulations. ``stop(sides)``, where given, is asked before each round: True
    ends the search there, the open sides' brackets as they are (wider than ``tol``)."""
    sims = 0
    while (open_sides := [s for s in sides if s.is_open(tol)]) and not (stop is not None and stop(sides)):
        pushes = [s.next_push() for s in open_sides]
        for s, p, survived in zip(open_sides, pushes, survives(pushes)):
            s.record(abs(p), bool(survived), tol, p_max, notes)
        sims += len(pushes)
    return sims


def start(search: BoundSearch) -> list[Side]:
    """The two sides (+1, -1) of a search, each at its guess (at least 4 tol) stepping by its ``spread`` times it."""
    # never try beyond p_max: the cap is itself a trial, so a capped bound has p_max survived
    mags = [min(max(g, 4 * search.tol), search.p_max) for g in search.magnitudes]
    return [Side(sign, m, f * m) for sign, m, f in zip((+1, -1), mags, search.spreads)]


def unpushed_fails(sim, tol: float, sims: int, method: str) -> Bounds:
    outcome = sim.outcomes([0.0])[0]
    limit = Limit.of(outcome)
    return Bounds(sim.strategy, 0.0, 0.0, tol, sims + 1, True,
                  (f"the unpushed robot already fails ({outcome.reason})",), method=method,
                  limit_plus=limit, limit_minus=limit)


def limits_of(sim, sides: list[Side], known: dict[float, Outcome] | None = None) -> tuple[dict[int, Limit | None], int]:
    """Each side's :class:`Limit`: the outcome of its smallest failed push at ``sim``'s step
    (taken from ``known`` outcomes of that step where the push was run already, else one
    batch), or reason "p_max" where none failed. Returns (limits by sign, simulations)."""
    if not isinstance(sim, Simulator):  # another oracle: it need only say survived or not
        return {+1: None, -1: None}, 0
    known = known or {}
    failed = {s.sign: s.sign * s.hi for s in sides if s.hi is not None}  # each side's smallest failed push
    todo = [sign for sign, push in failed.items() if push not in known]
    outcomes = dict(zip(todo, sim.outcomes([failed[sign] for sign in todo]) if todo else []))
    limits: dict[int, Limit | None] = {s.sign: Limit(None, "p_max") for s in sides}
    limits |= {sign: Limit.of(outcomes.get(sign) or known[push]) for sign, push in failed.items()}
    return limits, len(todo)


def steps_of(sim) -> int:
    return int(getattr(sim, "steps_integrated", 0))

def capped_note(s: Side, p_max: float) -> str:
    return f"{s.label} reaches p_max = {p_max} kg m/s (survived there); reported as {s.lo:g}"


