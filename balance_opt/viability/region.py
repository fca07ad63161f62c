"""The viability region on a basin slice: at each ankle-angle offset, the rates from which some admissible
torque history recovers, each edge certified by the tracking law.

A basin slice (:func:`balance_opt.analysis.maps.basin_slice`) shows the initial states
``q = q_ref + a e_1``, ``dq = r e_1`` (the ankle angle offset a [rad] and rate r [rad/s], every other joint at
its setpoint and at rest) that a strategy recovers from. :func:`viability_slice` finds, at each offset a, the
interval of rates that **some** admissible torque history recovers from, under the same criteria:

1. the transcription of :mod:`balance_opt.viability.problem` started from that state
   (``Transcription(start=(a e_1, e_1))``, the rate r its variable, of either sign) maximises r and
   minimises it: the NLP's interval ``[r_lo, r_hi]``;
2. the interval's midpoint is certified first: a recovery at that rate
   (:meth:`~balance_opt.viability.problem.Transcription.recover`) tracked in the simulation by the law of
   :mod:`balance_opt.viability.tracking` over the whole horizon must survive, else no rate at this offset
   is reported certified;
3. each edge: the optimum's recovery is tracked; where it fails, the rate is bisected between the
   certified midpoint and the optimum, each candidate a recovery at that rate, to ``tol``.

The certified interval is the one drawn as the viability region; the NLP's beside it. Neighbouring offsets
warm-start each other (each solve starts from the previous offset's solution). Like a bound's bisection
(:mod:`balance_opt.bounds.search`), the interval assumes that the recoverable rates at an offset are
connected and that certification is monotone along them: the midpoint and each edge are tracked, the
rates between them are not. Where the two solves' optima come out inverted (the low edge above the high
one: two local optima), no interval is reported at that offset. Of the
:class:`~balance_opt.viability.options.ViabilitySearch` options, the transcription's (``recovery``,
``mesh``, ``substeps``, the margins and limits, ``max_iter``, ``tol``) and the tracking law's (``projection``,
``track_*``) apply; the multistart's and the strategies' do not (the slice starts from rest).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from balance_opt.dynamics.model import Model
from balance_opt.options import Criteria, Settings, build
from balance_opt.viability.options import ViabilitySearch
from balance_opt.viability.problem import Recovery, Transcription
from balance_opt.viability.tracking import Tracker

__all__ = ["ViabilitySlice", "viability_slice"]


@dataclass(frozen=True)
class ViabilitySlice:
    """The viability region on the (theta_1, dtheta_1) slice through a setpoint.

    Attributes
    ----------
    angles : ndarray
        The ankle-angle offsets a [rad], shape (K,).
    certified : ndarray
        The certified rate interval at each offset [rad/s], shape (K, 2) (low, high); NaN where no rate
        was certified.
    nlp : ndarray
        The NLP's rate interval at each offset [rad/s], shape (K, 2); NaN where a solve failed.
    tol : float
        The bisection tolerance of the certified edges [rad/s].
    seconds : float
        The wall time [s].
    """

    angles: np.ndarray
    certified: np.ndarray
    nlp: np.ndarray
    tol: float
    seconds: float

    def to_dict(self) -> dict:
        """The slice as plain data (JSON): lists, None for NaN."""
        def clean(a):
            return [[None if not np.isfinite(v) else float(v) for v in row] for row in a]
        return {"angles": [float(a) for a in self.angles], "certified": clean(self.certified),
                "nlp": clean(self.nlp), "tol": self.tol, "seconds": self.seconds}


def viability_slice(model: Model, q_ref, angles, *, settings: Settings | None = None,
                    criteria: Criteria | None = None, search: ViabilitySearch | None = None, tol: float = 0.02,
                    progress: Callable[[str], None] | None = None, allow_infeasible: bool = False,
                    **options) -> ViabilitySlice:
    """The certified viability region on the basin slice through ``q_ref`` at the ankle offsets ``angles``.

    Parameters
    ----------
    model : Model
        The robot's dynamics.
    q_ref : array_like
        The setpoint [rad], shape (n,).
    angles : array_like
        The ankle-angle offsets a [rad] (of q_1 from the setpoint), shape (K,).
    settings : Settings, optional
        The simulation of the certificate (default: 4 s at 1 ms).
    criteria : Criteria, optional
        The failure criteria and limits in force (default: ``Criteria()``).
    search : ViabilitySearch, optional
        The transcription's and certificate's options (default: ``ViabilitySearch()``).
    tol : float
        The bisection tolerance of a certified edge [rad/s], > 0.
    progress : callable, optional
        Called with a short message after each offset.
    allow_infeasible : bool
        Accept a setpoint outside the joint limits or with its CoM outside the RoT.
    **options
        Fields of :class:`~balance_opt.viability.options.ViabilitySearch` replacing those of ``search``.

    Returns
    -------
    ViabilitySlice

    Raises
    ------
    ValueError
        A tolerance that is not > 0, or offsets that are not finite.
    """
    t0 = time.perf_counter()
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be > 0 rad/s, got {tol}")
    angles = np.asarray(angles, dtype=float).ravel()
    if not np.all(np.isfinite(angles)):
        raise ValueError("angles must be finite offsets [rad]")
    o = build(ViabilitySearch, search, **options)
    settings = settings or Settings()
    tracker = Tracker(model, q_ref, o.projection, settings=settings, criteria=criteria,
                      allow_infeasible=allow_infeasible)
    q_ref = tracker.q_ref
    n = model.n
    e1 = np.zeros(n)
    e1[0] = 1.0
    weights = (o.track_q, o.track_dq, o.track_r)
    certified = np.full((angles.size, 2), np.nan)
    nlp = np.full((angles.size, 2), np.nan)
    previous: dict[int, Recovery] = {}
    for k, a in enumerate(angles):
        tr = Transcription(model, q_ref, criteria=tracker.sim.criteria, settings=settings, options=o,
                           start=(a * e1, e1))
        edges = _optima(tr, previous)
        for side, r in edges.items():
            nlp[k, 0 if side < 0 else 1] = r.push
        if len(edges) == 2 and edges[-1].push <= edges[1].push:
            previous = dict(edges)
            certified[k] = _certified(tr, tracker, weights, edges, tol)
        if progress is not None:
            progress(f"offset {a:+.3f} rad: certified rates [{certified[k, 0]:.3f}, {certified[k, 1]:.3f}] rad/s "
                     f"(NLP [{nlp[k, 0]:.3f}, {nlp[k, 1]:.3f}])")
    return ViabilitySlice(angles, certified, nlp, float(tol), time.perf_counter() - t0)


def _optima(tr: Transcription, previous: dict[int, Recovery]) -> dict[int, Recovery]:
    """The largest (+1) and smallest (-1) rate of the transcription's start that a solve reaches, each from the
    previous offset's solution where there is one (else, or where that fails, from rest at the setpoint)."""
    n = tr.n
    rest = tr.pack(0.0, np.tile(np.r_[tr.q_ref, np.zeros(n)], (tr.N, 1)), np.tile(tr.tau_ref, (tr.N + 1, 1)))
    edges: dict[int, Recovery] = {}
    for side in (1, -1):
        r = tr.maximise(side, tr.warm(previous[side]), "warm") if side in previous else None
        if r is None or not r.ok:
            r = tr.maximise(side, rest, "rest")
        if r.ok:
            edges[side] = r
    return edges


def _certified(tr: Transcription, tracker: Tracker, weights, edges: dict[int, Recovery], tol: float) -> np.ndarray:
    """The certified (low, high) rates [rad/s] between the NLP's edges: the midpoint first, then each edge or
    the bisection toward it (module docstring); NaN where the midpoint is not certified."""
    def survives(r: Recovery) -> bool:
        if not r.ok:
            return False
        ref = tracker.recovery_reference(tr, r, weights)
        return tracker.outcome(r.push, ref, tr.initial_state(r.push)).survived

    out = np.full(2, np.nan)
    mid = 0.5 * (edges[1].push + edges[-1].push)
    centre = tr.recover(mid, tr.warm(edges[1], mid), "fixed")
    if not survives(centre):
        return out
    for side, r in edges.items():
        lo, hi, near = mid, r.push, centre  # certified, not (yet) certified, the recovery to warm-start from
        if survives(r):
            lo = hi
        while abs(hi - lo) > tol:
            p = 0.5 * (lo + hi)
            cand = tr.recover(p, tr.warm(near, p), "fixed")
            if survives(cand):
                lo, near = p, cand
            else:
                hi = p
        out[0 if side < 0 else 1] = lo
    return out
