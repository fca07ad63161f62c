"""Robust poses (criteria ``maximin`` and ``robust`` of :func:`balance_opt.poses.optimise.optimise_pose`).

The bounds come from bisected simulations, so they are piecewise constant on the scale of their
tolerance ``opt_tol`` and have kinks (min(p+, -p-) changes side, the failure mode changes, a joint
reaches its limit): no gradient is taken. The search (:mod:`balance_opt.poses.manifold`):

1. *starts*: the least-effort pose and ``starts`` space-filling poses of the height manifold
   (and one on each joint-limit face), all evaluated;
2. *local searches*: the trust-region search of :func:`balance_opt.poses.manifold.trust_region_search`
   maximising min(p+, -p-) from each of the best ``refine`` distinct starts and from the starts
   with the largest p+ and the largest -p- (they lie on either side of the ridge p+ = -p-; a
   search from them finds optima the best-balanced starts miss), and from the best start on a
   joint-limit face where it is within ``FACE_SHARE`` of the best start (first radius 0.04 rad;
   forward differences and the smallest radius ``fd_step``, default 5e-3 rad; at most ``max_iter``
   iterations each). For ``robust``, where that optimum is symmetric (|p+ + p-| <= sym_tol) it is
   also the robust optimum (no symmetric pose has a larger min(p+, -p-)); otherwise the search
   goes on from it with the penalised merit (below), which keeps |p+ + p-| within sym_tol / 2;
   ``status`` is ``"Converged"`` where a search that converged ended within 2 ``fd_step`` of the
   returned pose, else that of the search that ended nearest it: stopped at the iteration limit
   (``"Maximum_Iterations_Exceeded"``) or where no difference step stayed feasible
   (``"Stopped_No_Feasible_Difference"``) or converged farther away;
3. *confirmation*: the search compares fixed-step bounds integrated at ``SEARCH_DT`` = 20 ms (the
   largest multiple of the simulator's dt up to it), a twentieth of the steps; measured at 24 poses of
   heights 0.61-0.91 m, 48 sides per strategy, they differ from the 1 ms step's by a median
   of 3e-4 kg m/s, 90 % within 0.015 and at most 0.29 kg m/s (UTR), for impulses; for a pulse the
   step is at most a quarter of its duration (a 20 ms step smears a 5 ms pulse: LQR's p+ at the
   0.76 m least-effort pose is 26.10 kg m/s at 20 ms, 21.83 at 1 ms); for a default law other than the
   paper's LQR (``controller``) the step is also at most ``POLE_STEP`` over the fastest closed-loop pole
   of its design at the least-effort pose (LQR's poles are below 10 1/s, 0.2 at 20 ms; the built-in PD's
   reach 240 1/s there, where RK4 at 20 ms diverges and every bound would be 0). Its ``CONFIRMED`` best poses
   are evaluated again with the simulator's own settings by the default bound method (the
   continuous-time model's bounds; where no coarser step exists the search itself uses it): the
   *reference bounds*; the best of those by these bounds is returned, with them. For ``robust``, where that pose
   is symmetric at the search step but not to sym_tol on the reference bounds, or where a pose confirmed
   there is not symmetric to sym_tol but beats the best's min(p+, -p-) by more than its tol (a symmetric
   pose outranks it, yet it may be made symmetric and better), the penalised search runs once more on the
   reference bounds from it (first radius ``POLISH_STEP``, at most ``POLISH_ITER`` iterations);
4. *certificate* (``scan = N``): the bounds at a dense scan of the manifold (N space-filling poses,
   N / 10 more on each joint-limit face; another seed than the starts') at the search step, its
   ``CONFIRMED`` best by min(p+, -p-) on the reference bounds (every scan pose is bisected to
   ``SCAN_TOL`` first, the most promising first as the search's poses predict them, and stopped as soon
   as a side fails a push SCAN_TOL below the largest min(p+, -p-) of the scan so far: it cannot be a
   contender below; only those that can still be the best, min(p+, -p-) within SCAN_TOL of the largest,
   are bisected to ``opt_tol``: the scan pose of the largest min(p+, -p-) at the search step is
   among them, so the scan's best is within opt_tol of it; under both criteria: for ``robust``
   the largest min(p+, -p-) of any pose, symmetric or not, is what a symmetric pose can at best
   reach where the maximin optimum is symmetric). Where the scan's best min(p+, -p-) beats the
   search's, the local searches run again from it. The certificate reports the scan's best, the
   search's score before the scan, the returned pose's and the gaps in min(p+, -p-); the pose
   matches or beats the scan where its gap is >= -opt_tol.

The merit of the second, robust search (linearised by it) is the exact penalty
``min(p+, -p-) - PENALTY * max(0, |p+ + p-| - sym_tol / 2)``. The pose returned is the best
evaluated on the reference bounds by the criterion's score (:func:`score`), so it matches or beats
every start and scan pose confirmed there (and, up to the search step's effect on the bounds,
every other).
"""

from __future__ import annotations

import math
import time
from typing import Callable, NamedTuple

import numpy as np

from balance_opt._util.blas import single_threaded
from balance_opt._util.interrupts import Remembered
from balance_opt.bounds.fast import coarse_settings, coarse_simulator, fixed_bounds_above
from balance_opt.bounds.result import BoundPair, Bounds
from balance_opt.bounds.search import bounds_of
from balance_opt.dynamics.lqr import linearise
from balance_opt.errors import ControlError, PoseError
from balance_opt.options import BoundSearch, Criteria, LQRDesign, PoseSearch, Push, Settings
from balance_opt.poses.effort import least_effort_pose
from balance_opt.poses.manifold import CONVERGED, manifold_scan, trust_region_search
from balance_opt.poses.manifold import feasible as on_manifold
from balance_opt.poses.problem import (
    LocalOptimum,
    PoseResult,
    distinct_optima,
    pose_problem,
    returned_first,
    to_height,
)
from balance_opt.sim import controllers as _controllers
from balance_opt.sim import strategies as _strategies
from balance_opt.sim.simulator import Simulator

__all__ = ["Found", "robust_pose", "robust_pose_result", "score", "merit", "BoundsAt", "PENALTY", "FIRST_STEP",
           "CONVERGED", "predicted_bounds"]

PENALTY = 4.0  # the exact penalty's weight on |p+ + p-| beyond sym_tol / 2 (criterion "robust")
FIRST_STEP = 0.04  # [rad] the first trust-region radius of each local search
SEARCH_DT = 0.02  # [s] the RK4 step of the bounds the search compares (the largest multiple of dt up to it)
# |lambda| dt at most this for the fastest closed-loop pole lambda [1/s] of a default law other than the paper's LQR
# at the least-effort pose (RK4 is stable to 2.78; the least-effort pose's poles move by up to 2x over the manifold)
POLE_STEP = 0.5
SCAN_TOL = 0.05  # [kg m/s] the scan's first bisection (its contenders for the best are then bisected to opt_tol)
# a local search also starts from the best joint-limit-face start where its min(p+, -p-) is at least this
# share of the best start's (Talos's MNP optimum at 0.716 m, knee straight, from a face start at 0.91 of it)
FACE_SHARE = 0.85
POLISH_STEP, POLISH_ITER = 0.01, 8  # [rad], iterations: the robust search on the reference bounds (module docstring)
CONFIRMED = 3  # the best poses of the search, and of the scan, re-evaluated on the reference bounds
# the bisections' starts (predicted_bounds): a local linear model of NEIGHBOURS poses, weighted by
# 1 / (distance + WEIGHT_AT [rad]), ridge RIDGE [-]; the first step STEP_SHARE of the change predicted within
# NEAR [rad] (max norm) of the nearest pose evaluated, FAR_SHARE of the guess farther off; where too few poses
# were evaluated for the model, the nearest's bounds, stepping by NEAR_SPREAD (near) or STARTS_SPREAD of them
NEAR, NEIGHBOURS, WEIGHT_AT, RIDGE, STEP_SHARE, FAR_SHARE = 0.05, 5, 1e-3, 1e-2, 0.01, 0.005
STARTS_SPREAD, NEAR_SPREAD = 0.25, 0.03
_MADE_HERE = object()  # BoundsAt._bounds: no simulator passed, make one


class BoundsAt:
    """Memoised perturbation bounds (p+, p-) [kg m/s] at a pose (moved onto the height
    manifold first), each bisection started where the poses evaluated predict it (:func:`predicted_bounds`); ``method``
    the bound method (None: the default, the continuous-time bounds; the search step's are ``"fixed"``)."""

    def __init__(self, model, y_des, strategy, tol, settings, criteria, push=None, lqr=None, controller=None,
                 method: str | None = None):
        self.model, self.y_des, self.strategy, self.tol = model, y_des, strategy, tol
        self.method = method or BoundSearch().method
        # the path of the bounds found (a delay or a model error takes the fixed-step one whatever ``method``)
        self.method_used = self.method
        self.settings, self.criteria = settings, criteria
        self.push, self.lqr = push, lqr  # what a push is and the LQR weights (None: the paper's)
        self.controller = controller  # the default law (a name, a file reference or a Controller; None: lqr)
        self.cache: dict[bytes, tuple[np.ndarray, BoundPair]] = {}
        self.evaluations = 0
        self.interrupts: Remembered | None = None  # a Remembered while a search runs
        self.below: dict[bytes, np.ndarray] = {}  # the poses (moved onto the manifold) :meth:`above` found below
        self._template: Simulator | None = None  # the last pose's simulator, moved to the next pose
        self._poses: list[np.ndarray] = []
        self._values: list[BoundPair] = []
        self._offsets: list = []
        self._arrays: tuple[np.ndarray, np.ndarray] | None = None  # _evaluated()'s, for len(self._poses) poses

    def like(self, tol: float | None = None, settings=None, method: str | None = "same") -> "BoundsAt":
        """The same bounds with another tolerance, settings or method (``"same"``: this one's), memoised
        apart (the interrupts shared)."""
        other = BoundsAt(self.model, self.y_des, self.strategy, self.tol if tol is None else tol,
                         self.settings if settings is None else settings, self.criteria, self.push, self.lqr,
                         self.controller, self.method if method == "same" else method)
        other.interrupts = self.interrupts
        return other

    def __call__(self, q: np.ndarray, hint: tuple[float, float] | None = None,
                 width: float | None = None) -> BoundPair:
        """(p+, p-) at q; ``hint``: bounds expected there (e.g. at another step), to start from;
        ``width`` [kg m/s]: the hint is each side's bound bisected to that tolerance (so the bound
        lies within ``width`` above it). An interrupt that CasADi swallowed on the way
        (``self.interrupts``) is raised here."""
        key = np.asarray(q, dtype=float).tobytes()
        if key not in self.cache:
            def evaluated():
                pose = to_height(self.model, q, self.y_des)
                return pose, self._bounds(pose, hint, width)

            self.cache[key] = self._interruptible(evaluated)
        return self.cache[key][1]

    def _interruptible(self, compute):
        """``compute()``; an interrupt that CasADi swallowed while it ran (``self.interrupts``) is raised on the
        way out, after it or in place of the exception it raised."""
        try:
            value = compute()
        except Exception:
            if self.interrupts is not None:
                self.interrupts.check()
            raise
        if self.interrupts is not None:
            self.interrupts.check()
        return value

    def _guess(self, q: np.ndarray):
        """(guess, spread, shift) for bounds_of from the poses evaluated (:func:`predicted_bounds`)."""
        if not self._poses:
            return None, 1.0, None
        poses, magnitudes = self._evaluated()
        i = int(np.argmin(np.max(np.abs(poses - q), axis=1)))
        if self._values[i].smaller <= 0:
            return None, 1.0, None
        guess, spread = predicted_bounds(poses, magnitudes, q, self.tol)
        return guess, spread, self._offsets[i]

    def _evaluated(self) -> tuple[np.ndarray, np.ndarray]:
        """The poses evaluated (E, n) [rad] and their (p+, |p-|) (E, 2) [kg m/s], as arrays (made again only
        after a new pose was recorded: a search asks for them at every pose)."""
        if self._arrays is None or len(self._arrays[0]) != len(self._poses):
            self._arrays = (np.asarray(self._poses), np.array([b.magnitudes for b in self._values]))
        return self._arrays

    def above(self, q: np.ndarray, floor: float) -> BoundPair | None:
        """(p+, p-) at q as a call gives them, or None where a side fails a push ``hi <= floor - tol``
        [kg m/s] (:func:`~balance_opt.bounds.fast.fixed_bounds_above`): where survival is
        monotone in the push (as every bound assumes), min(p+, -p-) there is below ``floor - tol``, so the
        pose cannot come within ``tol`` of a pose whose min(p+, -p-) is ``floor``. Only at the simulator's
        step (``method="fixed"`` where no coarser step serves: the bisection there, or the t = 0+ crossings
        confirmed there); elsewhere the bounds in full. A None is not memoised. An interrupt that CasADi
        swallowed on the way is raised here, as by a call."""
        key = np.asarray(q, dtype=float).tobytes()
        if key in self.cache:
            return self.cache[key][1]
        return self._interruptible(lambda: self._above(q, key, floor))

    def _above(self, q: np.ndarray, key: bytes, floor: float) -> BoundPair | None:
        pose = to_height(self.model, q, self.y_des)
        sim = self._simulator(pose)
        if sim is None or self.method != "fixed" or coarse_simulator(sim) is not None:
            value = self._bounds(pose, sim=sim)
            self.cache[key] = (pose, value)
            return value
        self.evaluations += 1
        guess, spread, _ = self._guess(pose)
        options = BoundSearch(tol=self.tol, guess=40.0 if guess is None else guess, spread=spread, check=False)
        with single_threaded():
            b = fixed_bounds_above(sim, options, floor)
        if b is None:
            self.below[key] = pose
            return None
        value = b.pair
        self._record(pose, value, None)
        self.cache[key] = (pose, value)
        return value

    def predicted(self, q: np.ndarray) -> tuple[float, float] | None:
        """(p+, |p-|) [kg m/s] at pose q as the poses evaluated predict them (:func:`predicted_bounds`), or None
        before any pose was evaluated."""
        if not self._poses:
            return None
        poses, magnitudes = self._evaluated()
        return predicted_bounds(poses, magnitudes, np.asarray(q, dtype=float), self.tol)[0]

    def _simulator(self, q: np.ndarray) -> Simulator | None:
        """The simulator of the bounds at pose q, or None where the default law has no design there: the
        last one, moved to q (:meth:`Simulator.at`: its compiled functions kept)."""
        try:
            with single_threaded():  # the LQR design's small solves
                if self._template is not None:  # the last pose's, with every variant made so far
                    self._template = self._template.at(q)
                    return self._template
                sim = Simulator(self.model, q, self.strategy, self.settings, self.criteria, self.controller,
                                allow_infeasible=True, push=self.push, lqr=self.lqr)
        except ControlError:
            return None
        self._template = sim  # (a name or a Controller: the law is designed at each pose)
        return sim

    def _record(self, q: np.ndarray, value: BoundPair, offsets) -> None:
        """Keep a pose's bounds (and fast-path offsets) for the predictions of the next poses' bisections."""
        self._poses.append(np.asarray(q, dtype=float))
        self._values.append(value)
        self._offsets.append(offsets)

    def _bounds(self, q: np.ndarray, hint=None, width=None, sim=_MADE_HERE) -> BoundPair:
        """The bounds at pose q (on the manifold) by ``bounds_of``; ``sim``: its simulator where made already
        (None: the default law has no design there, and the bounds are 0)."""
        self.evaluations += 1
        if sim is _MADE_HERE:
            sim = self._simulator(q)
        if sim is None:
            return BoundPair(0.0, 0.0)
        guess, spread, shift = self._guess(q)
        hint = None if hint is None else BoundPair(*hint)
        if hint is not None and hint.smaller > 0:
            guess, spread = hint.magnitudes, 0.03
            if width:  # the middle of each side's bracket, stepping by half its width
                guess = (hint.magnitudes[0] + 0.5 * width, hint.magnitudes[1] + 0.5 * width)
                spread = (0.5 * width / guess[0], 0.5 * width / guess[1])
        b = bounds_of(sim, tol=self.tol, guess=40.0 if guess is None else guess, spread=spread, check=False,
                      limits=False, shift=shift, method=self.method)
        self.method_used = b.method
        self._record(q, b.pair, b.offsets)
        return b.pair


def predicted_bounds(poses: np.ndarray, magnitudes: np.ndarray, q: np.ndarray,
                     tol: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Where the bisections at pose ``q`` start: each side's predicted bound and first step, from the bounds
    found at the poses evaluated before.

    The bounds at the nearest pose evaluated plus a local linear model: the gradient of each side's bound
    fitted through the nearest pose to the NEIGHBOURS poses nearest to it (least squares weighted by
    1 / (distance + WEIGHT_AT), ridge RIDGE; poses where a side survives nothing are left out). Within NEAR
    of the nearest pose (an evaluation of the local search: a difference step, a trial step) the first
    bracketing step is STEP_SHARE of the change predicted; farther (the starts, a scan's poses) it is
    FAR_SHARE of the guess; at least ``tol`` either way. Where fewer than two other poses were evaluated,
    the nearest pose's bounds, stepping by NEAR_SPREAD (near) or STARTS_SPREAD (far) of them. On the robust
    search at the 0.76 m Atlas pose the model's error near a pose has a median of 5e-4 (ATR) to 3e-3 kg m/s
    (UTR) where the change predicted is 0.1-0.4 kg m/s, and the search ran 40-49 % fewer simulations than
    from the nearest pose's bounds stepping by 3 % of them (ATR 3,426 -> 1,752, UTR 6,457 -> 3,890, MNP 3,151
    -> 1,682), its 200-pose scan 9-12 % fewer (far from each other, the poses are predicted to a median
    0.1 kg m/s, but a change of failure mode between them misses by tens). Any start gives bounds within
    ``tol`` of the true ones; a good one saves runs.

    Parameters
    ----------
    poses : ndarray
        The poses evaluated [rad], shape (E, n), E >= 1.
    magnitudes : ndarray
        Their bounds (p+, |p-|) [kg m/s], shape (E, 2).
    q : ndarray
        The new pose [rad], shape (n,).
    tol : float
        The bisection tolerance [kg m/s].

    Returns
    -------
    guess : (float, float)
        The predicted (p+, |p-|) [kg m/s], each > 0 where the nearest pose's is (a side the nearest
        pose survives nothing on is 0 unless the model predicts more).
    spread : (float, float)
        Each side's first bracketing step as a multiple of its guess [-].
    """
    d = np.max(np.abs(poses - q), axis=1)
    i = int(np.argmin(d))
    near = magnitudes[i]
    # a side that survives nothing, or survives the cap (its bound is only known to be beyond it), is no sample
    usable = (magnitudes.min(axis=1) > 0) & (magnitudes.max(axis=1) < BoundSearch().p_max)
    others = np.flatnonzero((np.arange(len(d)) != i) & usable)
    others = others[np.argsort(d[others], kind="stable")][:NEIGHBOURS]
    if others.size < 2:
        spread = NEAR_SPREAD if d[i] < NEAR else STARTS_SPREAD
        return (float(near[0]), float(near[1])), (spread, spread)
    w = 1.0 / (d[others] + WEIGHT_AT)
    X, Y = (poses[others] - poses[i]) * w[:, None], (magnitudes[others] - near) * w[:, None]
    n = poses.shape[1]
    try:
        gradient = np.linalg.lstsq(np.vstack([X, RIDGE * np.eye(n)]), np.vstack([Y, np.zeros((n, 2))]),
                                   rcond=None)[0]
        change = (q - poses[i]) @ gradient
    except np.linalg.LinAlgError:  # (a non-finite pose)
        change = np.full(2, np.nan)
    if not np.all(np.isfinite(change)):
        return (float(near[0]), float(near[1])), (NEAR_SPREAD, NEAR_SPREAD)
    guess = np.where(near + change > 0, near + change, near)
    step = np.maximum(tol, STEP_SHARE * np.abs(change) if d[i] < NEAR else FAR_SHARE * guess)
    spread = step / np.maximum(guess, 4 * tol)  # bracket.start steps from a guess of at least 4 tol
    return (float(guess[0]), float(guess[1])), (float(spread[0]), float(spread[1]))


def score(criterion: str, b: tuple[float, float], sym_tol: float) -> tuple:
    """Sort key (smaller is better) of a pose's bounds under a robust criterion: maximin
    ranks by min(p+, -p-); robust ranks by J, counting |p+ + p-| <= sym_tol as J = 0,
    then by min(p+, -p-)."""
    b = BoundPair(*b)
    if criterion == "maximin":
        return (-b.smaller,)
    asym = abs(b.asymmetry)
    return (0.0 if asym <= sym_tol else asym, -b.smaller)


def merit(criterion: str, b: tuple[float, float], sym_tol: float) -> float:
    """The merit the local search maximises [kg m/s] (see the module docstring)."""
    b = BoundPair(*b)
    if criterion == "maximin":
        return b.smaller
    return b.smaller - PENALTY * max(0.0, abs(b.asymmetry) - sym_tol / 2)


def _certificate(criterion, sym_tol, opt_tol, scan, b_before, q_best, b_best) -> dict:
    """The dense scan's best by min(p+, -p-) beside the search's (``b_before``: the bounds of the
    search's best pose before the scan). The scan's best is ranked by min(p+, -p-) under either
    criterion: that is what Fig. 4c/6 divide by, and for ``robust`` the best min(p+, -p-) of any
    scan pose, symmetric or not, bounds what a symmetric pose can reach wherever the maximin
    optimum is symmetric (p+ = -p-), so a robust pose that matches it is certified in both senses."""
    q_scan, b_scan, count = scan
    s_scan, s_best = score(criterion, b_scan, sym_tol), score(criterion, b_best, sym_tol)
    before = score(criterion, b_before, sym_tol)
    smaller = lambda b: BoundPair(*b).smaller  # noqa: E731
    gap = smaller(b_best) - smaller(b_scan)
    return {"scan_poses": count, "scan_q": [float(v) for v in q_scan], "scan_bounds": [float(v) for v in b_scan],
            "scan_score": [float(v) for v in s_scan], "score": [float(v) for v in s_best],
            "search_score_before_scan": [float(v) for v in before],
            # min(p+, -p-) of the returned pose minus the scan's best's [kg m/s], and the same for
            # the search alone before the scan
            "gap": float(gap), "search_gap": float(smaller(b_before) - smaller(b_scan)),
            # within the bounds' own tolerance of the scan's best min(p+, -p-), or better
            "matches_or_beats_scan": bool(gap >= -opt_tol),
            "search_beats_scan": bool(smaller(b_before) - smaller(b_scan) > 0)}


def _distinct_best(evaluated, key, count: int, apart: float):
    """The ``count`` best (pose, bounds) by ``key`` that lie more than ``apart`` [rad] from each other."""
    chosen: list[tuple[np.ndarray, tuple[float, float]]] = []
    for q, b in sorted(evaluated, key=key):
        if all(np.max(np.abs(q - c[0])) > apart for c in chosen):
            chosen.append((q, b))
        if len(chosen) == count:
            break
    return chosen


def _starts(evaluated, refine: int, faces=()):
    """The starts of the local searches: the best ``refine`` distinct by min(p+, -p-), then the
    best by p+ and the best by -p- where not already among them (the poses that do well in either
    direction lie on both sides of the ridge p+ = -p-, where the optima are), and the best of the
    ``faces`` (the starts on a joint-limit face: optima often lie on one, the knee straight) where
    its min(p+, -p-) is at least FACE_SHARE of the best start's."""
    smaller = lambda e: -BoundPair(*e[1]).smaller  # noqa: E731
    chosen = _distinct_best(evaluated, smaller, refine, 2 * FIRST_STEP)
    extra = [min(evaluated, key=lambda e: -BoundPair(*e[1]).p_plus),
             min(evaluated, key=lambda e: BoundPair(*e[1]).p_minus)]
    if faces and -smaller(min(faces, key=smaller)) >= -FACE_SHARE * smaller(chosen[0]):
        extra.append(min(faces, key=smaller))
    for q, b in extra:
        if all(np.max(np.abs(q - c[0])) > 2 * FIRST_STEP for c in chosen):
            chosen.append((q, b))
    return chosen


def _top(pairs, criterion, sym_tol, count):
    """The ``count`` best distinct (pose, bounds) by the criterion's score."""
    return _distinct_best(pairs, lambda e: score(criterion, e[1], sym_tol), count, 1e-9)


class Found(NamedTuple):
    """What the robust search returns: the best pose [rad], its reference :class:`Bounds`, the local
    searches' ends, the bound evaluations made, the certificate (None without a scan) and the status."""

    q: np.ndarray
    bounds: Bounds
    ends: list
    evaluations: int
    certificate: dict | None
    status: str


def robust_pose(model, pb, y_des: float, criterion: str, strategy: str, search: PoseSearch, *,
                effort_pose: PoseResult, settings: Settings | None = None, criteria: Criteria | None = None,
                push: Push | None = None, lqr: LQRDesign | None = None, controller=None,
                progress: Callable[[str], None] | None = None) -> Found | None:
    """The robust search (see the module docstring) at height ``y_des`` [m] under ``criterion``
    (``robust`` or ``maximin``) and ``strategy``, as ``search`` says, from the least-effort pose
    ``effort_pose`` and the others of :meth:`PoseSearch`; the inner bounds under ``settings``,
    ``criteria``, ``push``, ``lqr`` and the default law ``controller`` (a name, a file reference or a
    :class:`~balance_opt.sim.controllers.Controller`; None: the defaults, the paper's push, weights and
    LQR law). None where no feasible pose was evaluated. A Ctrl-C or SIGTERM stops it with
    KeyboardInterrupt, also where CasADi swallowed the exception (:mod:`balance_opt._util.interrupts`)."""
    with Remembered() as interrupts:
        return _search_pose(model, pb, y_des, criterion, strategy, search, settings=settings, criteria=criteria,
                            push=push, lqr=lqr, controller=controller, progress=progress, effort_pose=effort_pose,
                            interrupts=interrupts)


def _search_pose(model, pb, y_des: float, criterion: str, strategy, options: PoseSearch, *, settings, criteria,
                 push, lqr, controller, progress: Callable[[str], None] | None, effort_pose,
                 interrupts: Remembered):
    starts, seed, refine, max_iter, scan = options.starts, options.seed, options.refine, options.max_iter, options.scan
    opt_tol, sym_tol, step_min = options.opt_tol, options.sym_tol, options.fd_step

    def feasible(q) -> bool:  # every constraint of the height manifold (manifold.FEASIBLE_TOL)
        return bool(on_manifold(model, pb, q, y_des)[0])

    settings = settings or Settings()
    pulse = push is not None and push.kind == "pulse"  # a step must resolve the pulse: at most a quarter of it
    coarse = min(SEARCH_DT, push.duration / 4) if pulse else SEARCH_DT
    coarse = min(coarse, _law_step(model, effort_pose.q, controller, lqr))
    step = coarse_settings(settings, coarse) or settings
    # the search compares fixed-step bounds at its coarse step; the confirmation takes the default method
    fn = BoundsAt(model, y_des, strategy, opt_tol, step, criteria, push, lqr, controller,
                  method=None if step is settings else "fixed")
    fn.interrupts = interrupts
    ref = fn if step is settings else fn.like(settings=settings, method=None)
    interior = manifold_scan(model, pb, y_des, 2 * starts, seed, face_count=0)[:starts]  # some fail a constraint
    faces = manifold_scan(model, pb, y_des, 0, seed, face_count=max(1, starts // 16))
    candidates = np.vstack([effort_pose.q[None, :], interior, faces])
    label = _strategies.get(strategy).label
    law = _controllers.get(controller)
    label += "" if law.name == "lqr" else f" on {law.label}"
    if progress:
        progress(f"starts: bounds ({label}, dt {step.dt:g} s) at {len(candidates)} feasible poses")
    evaluated = [(q, fn(q)) for q in candidates]
    ends = []

    def search(q0, b0, name, kind):
        if progress:
            progress(f"local search ({kind}) from {name} (p+ {b0[0]:.2f}, p- {b0[1]:.2f} kg m/s)")
        end = trust_region_search(fn, lambda b: merit(kind, b, sym_tol), model, pb, y_des, q0, FIRST_STEP, step_min,
                                  step_min, max_iter, sym=None if kind == "maximin" else sym_tol / 2, penalty=PENALTY)
        ends.append(end)
        if progress:
            progress(f"  {end.status} after {end.iterations} iterations, {end.evaluations} evaluations: "
                     f"merit {end.merit:.3f} kg m/s")
        return end

    def refine_from(q0, b0, name):
        """max min(p+, -p-) from q0; for robust, where that ends asymmetric, the penalised search from there."""
        end = search(q0, b0, name, "maximin")
        b = fn(end.q)
        if criterion == "robust" and abs(BoundPair(*b).asymmetry) > sym_tol:
            search(end.q, b, "the end of that search", "robust")

    def searched():
        return [(q, b) for q, b in fn.cache.values() if feasible(q)]

    def confirmed(pairs, by=criterion):
        """The best few by ``by``'s score on the reference bounds: [(pose, reference bounds)]."""
        return [(q, ref(q, hint=b)) for q, b in _top(pairs, by, sym_tol, CONFIRMED)]

    chosen = _starts(evaluated, refine, evaluated[len(candidates) - len(faces):])
    for rank, (q0, b0) in enumerate(chosen):
        refine_from(q0, b0, f"start {rank + 1}/{len(chosen)}")
    mine = confirmed(searched())
    if not mine:
        return None
    b_before = _top(mine, criterion, sym_tol, 1)[0][1]
    dense = None
    if scan:
        dense = _dense_scan(model, pb, y_des, scan, seed, fn, feasible, confirmed, criterion, sym_tol, progress)
        if dense is not None and BoundPair(*dense[1]).smaller > BoundPair(*b_before).smaller:
            refine_from(dense[0], fn(dense[0]), "the scan's best pose")
            confirmed(searched())
    q_best, b_best = _returned(model, pb, y_des, criterion, sym_tol, step_min, ref, feasible, ends, progress)
    status = _status(ends, q_best, 2 * step_min)
    cert = None if dense is None else _certificate(criterion, sym_tol, opt_tol, dense, b_before, q_best, b_best)
    bounds = Bounds(_strategies.get(strategy).name, b_best[0], b_best[1], opt_tol, 0, method=ref.method_used)
    evaluations = fn.evaluations + (ref.evaluations if ref is not fn else 0)
    return Found(q_best, bounds, ends, evaluations, cert, status)


def _law_step(model, q, controller, lqr) -> float:
    """The largest search step [s] the default law ``controller`` allows: inf for the paper's LQR (its step,
    SEARCH_DT, was measured), else ``POLE_STEP`` over the fastest pole [1/s] of the linearised closed loop
    under its design at ``q`` (inf where it has no design there: every bound is then 0 anyway)."""
    law = _controllers.get(controller)
    if law == _controllers.DEFAULT:
        return math.inf
    try:
        design = law.design(model, q, lqr or LQRDesign())
    except ControlError:
        return math.inf
    poles = getattr(design, "poles", None)
    if poles is None:  # a user design with only K and tau_ref
        A, B = linearise(model, q)
        poles = np.linalg.eigvals(A - B @ np.asarray(design.K, dtype=float))
    fastest = float(np.max(np.abs(poles)))
    return POLE_STEP / fastest if fastest > 0 and math.isfinite(fastest) else math.inf


def _returned(model, pb, y_des, criterion, sym_tol, step_min, ref: BoundsAt, feasible, ends: list, progress):
    """The returned (pose, reference bounds): the best on the reference bounds by the criterion's score;
    for ``robust``, after the penalised search once more on the reference bounds where a pose there is not
    symmetric to sym_tol (it was at the search step) and is either that best or a pose whose min(p+, -p-)
    beats the best's by more than the bounds' tol (a symmetric pose ranks above it, yet the polish may make
    it symmetric and better); from the first, else from the one of the largest min(p+, -p-). Its end is added
    to ``ends``."""
    def evaluated():
        return [(q, b) for q, b in ref.cache.values() if feasible(q)]

    def best():
        return _top(evaluated(), criterion, sym_tol, 1)[0]

    smaller = lambda b: BoundPair(*b).smaller  # noqa: E731
    q_best, b_best = best()
    if criterion != "robust":
        return q_best, b_best
    start, b_start = q_best, b_best
    if abs(BoundPair(*b_best).asymmetry) <= sym_tol:
        better = [(q, b) for q, b in evaluated() if smaller(b) > smaller(b_best) + ref.tol]
        if not better:
            return q_best, b_best
        start, b_start = max(better, key=lambda e: smaller(e[1]))
    if progress:
        progress(f"polish on the reference bounds: |p+ + p-| = {abs(BoundPair(*b_start).asymmetry):.3f} > sym_tol "
                 f"at min(p+, -p-) {smaller(b_start):.3f} kg m/s")
    ends.append(trust_region_search(ref, lambda b: merit("robust", b, sym_tol), model, pb, y_des, start,
                                    POLISH_STEP, step_min, step_min, POLISH_ITER, sym=sym_tol / 2, penalty=PENALTY))
    return best()


def _status(ends, q_best: np.ndarray, near: float) -> str:
    """Converged where a search that converged ended within ``near`` [rad] of the returned pose
    (searches from several starts often end at the same optimum, some at their iteration limit);
    else the status of the search that ended nearest it; "starts only" without a search."""
    if not ends:
        return "starts only"
    dist = [float(np.max(np.abs(e.q - q_best))) for e in ends]
    if any(e.status == CONVERGED and d <= near for e, d in zip(ends, dist)):
        return CONVERGED
    return ends[int(np.argmin(dist))].status


def _dense_scan(model, pb, y_des, scan, seed, fn, feasible, confirmed, criterion, sym_tol, progress):
    """(pose, reference bounds, poses scanned) of the scan's best, or None: every scan pose at the
    search step, the best CONFIRMED of them on the reference bounds."""
    t0 = time.perf_counter()
    if progress:
        progress(f"certificate: bounds at a dense scan of {scan} poses of the height manifold")
    tol = max(SCAN_TOL, fn.tol)
    rough = fn.like(tol=tol)
    # the scan's poses lie on the height manifold already; the most promising first, as the search's poses
    # predict them, so that a high floor is known early
    poses = [q for q in manifold_scan(model, pb, y_des, scan, seed + 7919) if feasible(q)]
    promise = [fn.predicted(q) for q in poses]
    order = sorted(range(len(poses)), key=lambda k: -min(promise[k]) if promise[k] is not None else 0.0)
    # a pose whose bisection finds min(p+, -p-) below best - tol (best: the largest m of a feasible pose so far)
    # cannot be a contender below: it stops there (BoundsAt.above)
    scanned, below, best = [], 0, -math.inf
    for k in order:
        b = rough.above(poses[k], best)
        if b is None:
            below += feasible(rough.below[np.asarray(poses[k], dtype=float).tobytes()])
            continue
        q = rough.cache[np.asarray(poses[k], dtype=float).tobytes()][0]
        if feasible(q):
            scanned.append((q, b))
            best = max(best, BoundPair(*b).smaller)
    if not scanned:
        return None
    # each side lies in [b, b + tol), so min(p+, -p-) in [m, m + tol) with m = min(b+, -b-): only
    # poses whose m + tol exceeds the largest m can have the largest min(p+, -p-); those are bisected
    # to opt_tol (the scan's best is then within opt_tol of the true best of the scan)
    smaller = [BoundPair(*b).smaller for _, b in scanned]
    floor = max(smaller)
    contenders = [(q, fn(q, hint=b, width=tol)) for (q, b), m in zip(scanned, smaller) if m + tol > floor]
    q_s, b_s = _top(confirmed(contenders, "maximin"), "maximin", sym_tol, 1)[0]
    if progress:
        progress(f"  scan of {len(scanned) + below} poses ({below} stopped below the best, {len(contenders)} "
                 f"bisected to {fn.tol:g} kg m/s) in {time.perf_counter() - t0:.1f} s")
    return q_s, b_s, len(scanned) + below


def robust_pose_result(model, y_des: float, criterion: str, strategy: str, search: PoseSearch, *,
                       settings: Settings | None = None, criteria: Criteria | None = None, push: Push | None = None,
                       lqr: LQRDesign | None = None, controller=None,
                       progress: Callable[[str], None] | None = None) -> PoseResult:
    """The :class:`~balance_opt.poses.problem.PoseResult` of :func:`balance_opt.poses.optimise.optimise_pose` for a
    robust criterion (its inputs checked there; the keywords, ``controller`` the default law of the inner
    bounds, as for :func:`robust_pose`)."""
    t0 = time.perf_counter()
    pb = pose_problem(model)
    effort0 = least_effort_pose(model, y_des, starts=max(4, search.starts // 2), seed=search.seed)
    found = robust_pose(model, pb, y_des, criterion, strategy, search, effort_pose=effort0, settings=settings,
                        criteria=criteria, push=push, lqr=lqr, controller=controller, progress=progress)
    if found is None:
        raise PoseError(f"no feasible pose evaluated at y = {y_des:g} m; try more starts")
    q_best, bounds, ends, evaluations, cert, status = found
    objective = bounds.smaller if criterion == "maximin" else -abs(bounds.p_plus + bounds.p_minus)
    optima = [LocalOptimum(tuple(float(v) for v in e.q), tuple(model.com(e.q)), float(model.effort(e.q)), e.status,
                           e.iterations, float(e.merit)) for e in ends]
    optima = sorted(optima, key=lambda o: -o.objective)
    failed = tuple(f"local search {i + 1}: {e.status} after {e.iterations} iterations "
                   "(the best pose it evaluated is kept)" for i, e in enumerate(ends) if e.status != "Converged")
    return PoseResult(criterion, bounds.strategy, y_des, np.array(q_best), tuple(model.com(q_best)),
                      float(model.effort(q_best)), status, sum(e.iterations for e in ends),
                      returned_first(model, distinct_optima(optima, 1e-3), q_best, objective), failed,
                      time.perf_counter() - t0, bounds, evaluations, cert)
