"""The fast path of :func:`balance_opt.bounds.search.bounds_of`: predictions at a coarse step, confirmed
(and where needed repaired) at the reference step; the t = 0+ CoP crossings in closed form.
The method and its guarantee are described in :mod:`balance_opt.bounds.search`."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from balance_opt.bounds.bracket import (
    PROBES,
    Side,
    capped_note,
    limits_of,
    search,
    start,
    steps_of,
    tol_above,
    unpushed_fails,
)
from balance_opt.bounds.reference import bounds_above, reference_bounds
from balance_opt.bounds.result import Bounds, Limit
from balance_opt.options import BoundSearch, Settings
from balance_opt.sim.outcome import Outcome
from balance_opt.sim.simulator import Simulator

__all__ = ["COARSE_DT", "coarse_settings", "coarse_simulator", "fast_bounds", "fixed_bounds", "fixed_bounds_above",
           "t0_applies"]

COARSE_DT = 0.02  # [s] the step of the fast path's predictions (the largest whole multiple of dt up to it)
COARSE_CHUNK = 50  # steps per call at the coarse step (1 s at 20 ms)
COARSE_FRACTION = 4  # the prediction bisects to tol / COARSE_FRACTION at the coarse step
FINE_CHUNK = 250  # steps per call at the reference step (0.25 s at 1 ms)


def coarse_settings(settings: Settings, coarse_dt: float | None = None) -> Settings | None:
    """The settings of the fast path's predictions: dt times the largest whole k with
    k dt <= ``coarse_dt`` that divides the horizon's steps, the hold period and the delay; None if k = 1."""
    hold, delay = settings.hold_every, settings.delay_steps
    k = max(1, int((coarse_dt or COARSE_DT) / settings.dt + 1e-9))
    while k > 1 and (settings.steps % k or (hold and hold % k) or (delay and delay % k)):
        k -= 1
    if k == 1:
        return None
    return Settings(horizon=settings.horizon, dt=settings.dt * k, control_period=settings.control_period,
                    delay=settings.delay)


def coarse_simulator(sim, coarse_dt: float | None = None) -> Simulator | None:
    """The coarse variant of a Simulator, or None (another kind of oracle, or no coarser step)."""
    if not isinstance(sim, Simulator):
        return None
    settings = coarse_settings(sim.settings, coarse_dt)
    return None if settings is None else sim.variant(settings, COARSE_CHUNK)


def fixed_bounds(sim, options: BoundSearch, limits: bool = True,
                 shift: tuple[float | None, float | None] | None = None) -> Bounds:
    """The bounds at ``sim``'s fixed step (``method="fixed"``).

    Parameters
    ----------
    sim : Simulator
        A fixed-step simulator (another oracle with ``survives(pushes)`` takes the reference path).
    options : BoundSearch
        The search's options (its ``method`` aside).
    limits : bool
        Say what limits each side.
    shift : (float or None, float or None), optional
        The expected offset of each side's bound from its coarse prediction [kg m/s].

    Returns
    -------
    Bounds
        p+ >= 0 and p- <= 0 [kg m/s]: by the fast path (``method="fixed"``) where a coarser step or the
        t = 0+ crossings serve, else by the reference path (``method="reference"``).
    """
    coarse = coarse_simulator(sim)
    if not _fast_path_serves(sim, coarse):
        return reference_bounds(sim, options, limits)  # no coarser step
    return replace(fast_bounds(sim, coarse, options, limits, shift), method="fixed")


def _fast_path_serves(sim, coarse: Simulator | None) -> bool:
    """Whether the fast path has anything over plain bisection at ``sim``'s step: a coarser step for its
    predictions (``coarse``), or the t = 0+ crossings of a Simulator's strategy."""
    return coarse is not None or (isinstance(sim, Simulator) and t0_applies(sim))


class _Recorded:
    """A Simulator whose :meth:`survives` keeps the :class:`Outcome` of every push it runs
    (``known``, by push), so that a limit need not run its push again."""

    def __init__(self, sim: Simulator):
        self.sim = sim
        self.known: dict[float, Outcome] = {}

    def __getattr__(self, name):
        return getattr(self.sim, name)

    def survives(self, pushes) -> np.ndarray:
        outcomes = self.sim.outcomes(pushes)
        self.known |= {o.push: o for o in outcomes}
        return np.array([o.survived for o in outcomes], dtype=bool)


def fixed_bounds_above(sim, options: BoundSearch, floor: float) -> Bounds | None:
    """:func:`fixed_bounds` without monotonicity probes or limits, or None as soon as a side fails a push
    ``hi <= floor - tol`` [kg m/s] at the simulator's own step (as
    :func:`~balance_opt.bounds.reference.bounds_above`, whose search this is where neither a coarser step nor
    the t = 0+ crossings serve).

    On the t = 0+ path (LQR) the crossings' confirmation runs first: where a side's bound is set at t = 0+
    below the floor, its failed push says so in that one round, at no cost of integration. The coarse step's
    predictions, not being runs at the simulator's step, never stop the search.

    Parameters
    ----------
    sim : Simulator
        A fixed-step simulator (another oracle with ``survives(pushes)`` takes ``bounds_above``).
    options : BoundSearch
        The tolerance, guess, spread and cap (``check`` and ``method`` aside).
    floor : float
        The min(p+, -p-) [kg m/s] a pose must come within ``tol`` of to be kept (-inf: every pose).

    Returns
    -------
    Bounds or None
        As :func:`fixed_bounds` gives them with ``check`` off and no limits (``method`` ``"fixed"`` or
        ``"reference"``; on the bisection path within ``tol`` of them, its bracket started at the floor), or
        None where the search stopped below the floor.
    """
    options = replace(options, check=False)
    coarse = coarse_simulator(sim)
    if not _fast_path_serves(sim, coarse):
        return bounds_above(sim, options, floor)
    try:
        return replace(_fast_bounds(sim, coarse, options, False, None, floor), method="fixed")
    except _BelowFloor:
        return None


class _BelowFloor(Exception):
    """Raised by :func:`_fast_bounds` where a side fails a push at most its ``floor - tol``."""


def fast_bounds(sim: Simulator, coarse: Simulator | None, options: BoundSearch, limits: bool = True,
                shift: tuple[float | None, float | None] | None = None) -> Bounds:
    """The fast path of :func:`balance_opt.bounds.search.bounds_of` (see that module's docstring) with
    ``coarse`` the simulator of its predictions (None: the simulator has no coarser step)."""
    return _fast_bounds(sim, coarse, options, limits, shift)


def _fast_bounds(sim: Simulator, coarse: Simulator | None, options: BoundSearch, limits: bool = True,
                 shift: tuple[float | None, float | None] | None = None, floor: float = -math.inf) -> Bounds:
    """:func:`fast_bounds`; with a ``floor``, raises ``_BelowFloor`` as soon as a side is known to fail a push
    at most ``floor - tol`` at the simulator's step (for :func:`fixed_bounds_above`)."""
    tol, p_max = options.tol, options.p_max
    fine = _Recorded(sim.variant(sim.settings, FINE_CHUNK))
    if coarse is None:  # no coarser step: the t = 0+ crossings, then the search at the simulator's step
        coarse = fine.sim
    used = (coarse,) if coarse is fine.sim else (coarse, fine.sim)
    steps0 = sum(steps_of(v) for v in used)

    def steps() -> int:
        return sum(steps_of(v) for v in used) - steps0

    def below(sides: list[Side]) -> bool:  # confirmed at the simulator's step, where ``hi`` always is
        return coarse is fine.sim and any(s.hi is not None and s.hi <= floor - tol for s in sides)

    notes: list[str] = []
    sims = 0
    sides = start(options)
    for s, d in zip(sides, shift or (None, None)):
        if d is not None and math.isfinite(d) and abs(d) < 100 * tol:
            s.shift = float(d)
    # the t = 0+ crossings first, at the reference step (a failed push below the floor says so whatever the
    # unpushed robot does, under monotone survival), with the unpushed robot in their batch where its run costs
    # no more there than where the predictions run (the same simulator, or the continuous integration: at rest
    # its steps grow to h_max at once)
    with_zero = coarse is fine.sim or fine.sim.integrator == "continuous"
    run, zero = _predict_t0(fine, sides, tol, p_max, floor, with_zero)
    sims += run
    if below(sides):
        raise _BelowFloor
    if zero is None:  # no crossing ran: the unpushed robot where the predictions run
        sims += 1
        zero = bool(coarse.survives([0.0])[0])
    if not zero:  # rare: let the reference step decide from the start
        b = reference_bounds(fine.sim, options, limits)
        return replace(b, simulations=b.simulations + sims, steps=steps(), method="fast")
    if coarse is not fine.sim:
        sims += _predict(coarse, sides, tol, p_max)
        sims += _confirm(fine, sides, tol, p_max)
    notes += [capped_note(s, p_max) for s in sides if s.capped]
    sims += search(fine.survives, sides, tol, p_max, notes, stop=below)  # the repair, where the confirmation failed
    if below(sides):
        raise _BelowFloor
    if coarse is not fine.sim and any(s.zero_assumed for s in sides):  # a bound of 0 needs p = 0 survived
        sims += 1                                                        # at the reference step
        if not fine.survives([0.0])[0]:
            return unpushed_fails(fine.sim, tol, sims - 1, "fast")
    result = {s.sign: s.lo or 0.0 for s in sides}
    monotone = True
    if options.check:
        sims_probe, violations = _probe(coarse, fine, result)
        sims += sims_probe
        monotone = not violations
        notes += [f"not monotone: push {p:.4g} kg m/s below the bound fails" for p in violations]
    lim: dict[int, Limit | None] = {+1: None, -1: None}
    if limits:
        lim, extra = limits_of(fine.sim, sides, fine.known)
        sims += extra
    plus, minus = (None if s.centre is None or s.capped or s.hi is None or s.lo is None
                   else s.lo + 0.5 * tol - s.centre for s in sides)
    offsets = (plus, minus)
    return Bounds(sim.strategy, result[+1], -result[-1], tol, sims, monotone, tuple(notes), steps(), "fast",
                  lim[+1], lim[-1], offsets)


def _predict(coarse: Simulator, sides: list[Side], tol: float, p_max: float) -> int:
    """Step 1 of the fast path (after the t = 0+ crossings, :func:`_predict_t0`): each side not done by them
    bracketed to a width <= tol / COARSE_FRACTION at the coarse step. Returns the number of simulations."""
    sims = search(coarse.survives, sides, tol / COARSE_FRACTION, p_max, [])  # p_max notes come later
    for s in sides:
        s.zero_assumed = False  # p = 0 survives (checked before, at the coarse or the reference step)
    return sims


def _confirm(sim: _Recorded, sides: list[Side], tol: float, p_max: float) -> int:
    """Re-run each side's bracket at ``sim``'s (finer) step and reset the side to what that
    step shows: a capped side tries p_max, an open one ``lo = c - tol/2`` and ``lo + tol``
    about the centre c of its bracket. Returns the number of simulations."""
    trials: list[tuple[Side, float]] = []
    for s in sides:
        if s.done:
            continue
        if s.capped:
            mags = [p_max]
        else:
            assert s.lo is not None and s.hi is not None  # a bracket, predicted at the coarse step
            s.centre = 0.5 * (s.lo + s.hi)
            lo = max(s.centre + s.shift - 0.5 * tol, 0.0)
            mags = [lo, tol_above(lo, tol, p_max)]
        trials += [(s, m) for m in mags]
    outcomes = sim.survives([s.sign * m for s, m in trials]) if trials else np.zeros(0, dtype=bool)
    for s in sides:
        seen = [(m, bool(ok)) for (side, m), ok in zip(trials, outcomes) if side is s]
        if seen:
            _reset(s, seen, tol, p_max)
    return len(trials)


def _reset(s: Side, seen: list[tuple[float, bool]], tol: float, p_max: float) -> None:
    """Set a side's state from one step size's outcomes ``(magnitude, survived)`` alone; the
    bracketing then goes on from there in steps of tol, doubling."""
    survived = [m for m, ok in seen if ok]
    s.lo = max(survived) if survived else None
    failed = [m for m, ok in seen if not ok and (s.lo is None or m > s.lo)]
    s.hi = min(failed) if failed else None
    s.capped = s.hi is None and s.lo is not None and s.lo >= p_max
    s.step = 2 * tol
    if s.lo is None:
        assert s.hi is not None  # at least one of the two magnitudes was run
        s.trial = s.hi - tol
        if s.trial <= tol:
            s.lo, s.zero_assumed = 0.0, True  # the unpushed robot survives (checked where it matters)
    elif s.hi is None and not s.capped:
        s.trial = tol_above(s.lo, tol, p_max)


def _probe(coarse: Simulator, fine: _Recorded, result: dict[int, float]) -> tuple[int, list[float]]:
    """The monotonicity probes at the coarse step; a failure counts once the reference step
    confirms it. Returns (simulations, pushes that fail below their bound)."""
    probes = [s * f * result[s] for s in (+1, -1) for f in PROBES if result[s] > 0]
    if not probes:
        return 0, []
    suspects = [p for p, ok in zip(probes, coarse.survives(probes)) if not ok]
    if not suspects:
        return len(probes), []
    if coarse is fine.sim:  # the probes ran at the reference step already
        return len(probes), suspects
    return len(probes) + len(suspects), [p for p, ok in zip(suspects, fine.survives(suspects)) if not ok]


def _predict_t0(fine: _Recorded, sides: list[Side], tol: float, p_max: float, floor: float = -math.inf,
                with_zero: bool = False) -> tuple[int, bool | None]:
    """For a strategy that never adapts and fails where its CoP leaves the RoT (LQR): the push
    at which the CoP right after it (t = 0+, the same at every step size) reaches the RoT edge
    is the bound wherever the bound is set at t = 0+. Each side with such a push confirms
    ``c - tol/2`` survived and ``c + tol/2`` failed at the reference step and is then done;
    otherwise the side starts its prediction below c. With ``with_zero`` the unpushed robot runs in the
    same batch. Returns (the number of simulations, whether p = 0 survived; None where it did not run).

    With a ``floor`` (:func:`fixed_bounds_above`) the pushes ``c + tol/2`` at most ``floor - tol`` run
    first, alone: where one fails (at t = 0+, at no cost of integration) ``_BelowFloor`` is raised."""
    if not t0_applies(fine):
        return 0, None
    roots = _cop0_crossings(fine)
    trials: list[tuple[Side, float]] = []
    for s in sides:
        crossing = roots[(roots * s.sign > 0) & (np.abs(roots) <= p_max)]
        if crossing.size:
            c = float(np.min(np.abs(crossing)))
            lo = max(c - 0.5 * tol, 0.0)
            trials += [(s, lo), (s, tol_above(lo, tol, p_max))]
    if not trials:
        return 0, None
    under = [(s, m) for s, m in trials[1::2] if m <= floor - tol]  # each side's c + tol/2 below the floor
    if under and not all(fine.survives([s.sign * m for s, m in under])):
        raise _BelowFloor  # (monotone survival: min(p+, -p-) < floor - tol; c - tol/2 need not run)
    pushes = [s.sign * m for s, m in trials]
    verdicts = fine.survives([0.0, *pushes] if with_zero else pushes)
    zero = bool(verdicts[0]) if with_zero else None
    outcomes = verdicts[1:] if with_zero else verdicts
    for s in sides:
        seen = [(m, bool(ok)) for (side, m), ok in zip(trials, outcomes) if side is s]
        if len(seen) == 2 and seen[0][1] and not seen[1][1]:
            s.lo, s.hi, s.done = seen[0][0], seen[1][0], True
        elif seen and not seen[0][1]:  # the bound is set later, below c (and c - tol/2 fails)
            s.hi, s.trial, s.step = seen[0][0], 0.75 * seen[0][0], 0.25 * seen[0][0]
    return with_zero + len(trials) + len(under), zero


def t0_applies(sim: "Simulator | _Recorded") -> bool:
    """Whether the t = 0+ crossings can set a bound: a strategy that never adapts and fails where
    its CoP leaves the RoT (LQR), under a linear default law (``Controller.linear``: LQR, PD; the
    crossings are solved for ``tau_ref - K (x - x_ref)``), hit by an impulse (a pulse acts over time) and
    acting on the state without delay (a delayed law acts on the state before the push), and without model
    error (the crossings are solved in the law's own model, noise-free)."""
    return (not sim.law.adapts and sim.strategy in sim.criteria.cop_in_rot and sim.push.kind == "impulse"
            and not sim.settings.delay_steps and sim.control_law.linear and not getattr(sim, "model_error", False))


def _cop0_crossings(sim: "Simulator | _Recorded") -> np.ndarray:
    """Pushes [kg m/s] at which the default law's CoP right after the push reaches a RoT edge
    (beyond it by cop_tol) or its f_y reaches 0: real roots, in closed form.

    Right after a push p the state is (q_ref, p v) with v = push(q_ref, 1), so tau_d is affine
    in p, and f_y (affine in tau, quadratic in dq) is a quadratic D(p); the CoP moment
    N(p) = cop f_y is affine. cop(p) = e  <=>  N(p) - e D(p) = 0, a quadratic; both are
    fitted exactly from the pushes -1, 0 and 1 (one batch of the model's functions)."""
    model, q, n = sim.model, sim.q_ref, sim.model.n
    ps = np.array([-1.0, 0.0, 1.0])
    Q = np.tile(q, (3, 1))
    dq = sim.initial_states(ps)[:, n:]  # the simulator's own impulse model (linear in p)
    tau = sim.controller.tau_ref - dq @ sim.controller.K[:, n:].T
    fy = model.grf(Q, dq, tau)[:, 1]
    D = _quadratic(fy)
    N = _quadratic(model.cop(Q, dq, tau) * fy)
    lo, hi = model.robot.rot
    tol = sim.criteria.cop_tol
    return np.concatenate([_real_roots(D)] + [_real_roots(N - e * D) for e in (hi + tol, lo - tol)])


def _quadratic(values: np.ndarray) -> np.ndarray:
    """(a, b, c) of a p^2 + b p + c through its values at p = -1, 0, 1."""
    f_m, f_0, f_p = values
    return np.array([0.5 * (f_p + f_m) - f_0, 0.5 * (f_p - f_m), f_0])


def _real_roots(coefficients: np.ndarray) -> np.ndarray:
    """The real roots of a p^2 + b p + c (of b p + c where a vanishes against b and c; none of a constant)."""
    if not np.all(np.isfinite(coefficients)):
        return np.zeros(0)
    a, b, c = (float(v) for v in coefficients)
    scale = max(abs(a), abs(b), abs(c))
    if scale == 0.0:
        return np.zeros(0)
    if abs(a) <= 1e-12 * scale:  # affine (the moment N of a law whose f_y does not depend on p)
        return np.array([-c / b]) if abs(b) > 1e-12 * scale else np.zeros(0)
    disc = b * b - 4 * a * c
    if disc < -1e-12 * (b * b + abs(4 * a * c)):
        return np.zeros(0)
    root = np.sqrt(max(disc, 0.0))
    k = -0.5 * (b + np.copysign(root, b))  # the root of larger magnitude, without cancellation
    if k == 0.0:
        return np.zeros(1)
    return np.array([k / a, c / k])
