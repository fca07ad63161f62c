"""Perturbation bounds: the largest survivable pushes p+ > 0 and p- < 0 [kg m/s].

Survival is assumed monotone in |p| (a push that is survived implies every smaller
one of the same sign is). "Survived" is always judged by the simulator's own
settings (by default fixed-step RK4 at dt = 1 ms over 4 s), the *reference step*.

``method="reference"``: each side is bracketed by growing steps away from a first
guess, then the bracket is shrunk by bisection to ``tol``; both sides run together
in one batch per round, every run at the reference step.

``method="fast"`` (the default) reaches the same guarantee with far fewer RK4 steps:

1. *predict*: the same bracketing and bisection, to ``tol / 4``, with runs at a coarse
   step (``COARSE_DT`` = 10 ms, the largest whole multiple of dt up to it that fits the
   horizon and the hold period: a tenth of the steps). For a strategy that never adapts
   and fails where its CoP leaves the RoT (LQR), the push at which the CoP right after
   the push (t = 0+, the same at every step) reaches the RoT edge is found first, in
   closed form; where the reference step confirms it (below), that side needs no prediction;
2. *confirm* at the reference step: ``lo = c - tol/2`` (c the centre of the predicted
   bracket) must survive and ``lo + tol`` must fail;
3. *repair*, only where the confirmation fails: from what the reference step has shown,
   bracket (steps of tol, doubling) and bisect again at the reference step. A bound of 0
   that rests on the unpushed robot surviving is checked at the reference step, as is the
   unpushed robot whenever the coarse step says it fails (then the reference path runs).

So the fast bound, like the reference bound, is a push survived at the reference step with
a push at most ``tol`` larger failed there; under the monotonicity assumption both paths
report the largest push *known to be survived* of the same boundary, so
``p_plus <= true bound < p_plus + tol`` and ``|fast - reference| < tol``. (A test checks
this on about 100 random poses x every strategy; where survival is not monotone near the
boundary, both answers are boundaries and may differ by more than tol.) Runs that fail
stop within a chunk of their failure (failed runs drop out of the batch per chunk).

Each side also says what limits it (:class:`Limit`): the outcome, at the reference step, of
the smallest failed push found just beyond the bound (at most ``tol`` beyond it): its reason
(``cop_left_rot``, ``lift_off``, ``fall``, ``alpha_out_of_range``, ``torque_limit``, ``slip``,
``joint_limit``, ``not_recovered``), the time
of the failure and, for ``not_recovered``, its residual at the horizon. A side capped at p_max
has reason ``"p_max"``; both sides of an unpushed robot that fails have the reason of p = 0.

With ``check`` the monotonicity assumption is tested at 0.25, 0.5 and 0.75 of each
bound, and any violation is reported in ``Bounds.notes``; the fast path runs these probes
at the coarse step and reports a violation only once the reference step confirms it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, asdict, replace

import numpy as np

from .dynamics import Model
from .simulate import Criteria, Settings, Simulator
from .exceptions import ConfigError

__all__ = ["Bounds", "Limit", "perturbation_bounds", "bounds_of", "METHODS", "COARSE_DT", "REASONS"]

# every reason a Limit can give (the failure reasons of an Outcome, and a side capped at p_max)
REASONS = {
    "cop_left_rot": "the CoP left the Region of Trust (a strategy listed in Criteria.cop_in_rot, LQR by default)",
    "lift_off": "the vertical ground reaction force f_y reached 0 (the whole foot would leave the ground)",
    "alpha_out_of_range": "UTR's scale alpha left [0, 1] (a strategy's invalid adaptation)",
    "fall": "a joint left q_ref by more than Criteria.fall_angle (or the state diverged)",
    "torque_limit": "a strategy's torque exceeded Criteria.torque_limit (torque_limit_action: fail)",
    "slip": "the foot slipped: |f_x| > Criteria.mu f_y",
    "joint_limit": "a joint left the robot's [lower, upper] (Criteria.joint_limits)",
    "not_recovered": "no failure event, but the success test failed at the horizon (residual given)",
    "p_max": "no failing push: the side survived p_max",
}

METHODS = ("fast", "reference")
COARSE_DT = 0.01  # [s] the step of the fast path's predictions (the largest whole multiple of dt up to it)
COARSE_CHUNK = 100  # steps per call at the coarse step (1 s at 10 ms)
COARSE_FRACTION = 4  # the prediction bisects to tol / COARSE_FRACTION at the coarse step
FINE_CHUNK = 250  # steps per call at the reference step (0.25 s at 1 ms)
PROBES = (0.25, 0.5, 0.75)  # fractions of a bound probed by the monotonicity check


@dataclass(frozen=True)
class Limit:
    """What ends the first failing push just beyond a bound: that push [kg m/s] (signed; None
    when capped at p_max), the reason (see :data:`REASONS`), the time of the failure t_fail [s]
    (the horizon for ``not_recovered``) and for ``not_recovered`` the residual at the horizon
    (:attr:`Outcome.residual <balance_opt.simulate.Outcome.residual>`, else None)."""

    push: float | None
    reason: str
    t_fail: float | None = None
    residual: tuple[float, float] | None = None

    @classmethod
    def of(cls, outcome) -> "Limit":
        t = None if outcome.t_fail is None else round(float(outcome.t_fail), 9)  # the step sum's rounding off
        # the residual to 6 significant digits: a diagnostic, the same from compiled and interpreted runs
        return cls(float(outcome.push), outcome.reason, t,
                   None if outcome.residual is None else tuple(float(f"{v:.6g}") for v in outcome.residual))


@dataclass(frozen=True)
class Bounds:
    """p_plus >= 0 and p_minus <= 0 [kg m/s], the number of simulations used, and notes.

    ``steps`` is the number of RK4 steps integrated over all those simulations (0 where
    not counted) and ``method`` the path that found the bounds ("fast" or "reference").
    ``limit_plus`` and ``limit_minus`` say what limits each side (:class:`Limit`; None where
    not asked for, ``limits=False``)."""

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


# ------------------------------------------------------------- one side's search
@dataclass
class _Side:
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
                    notes.append(_capped_note(self, p_max))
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


def _search(survives, sides: list[_Side], tol: float, p_max: float, notes: list[str]) -> int:
    """Bracket and bisect every side to ``tol`` with the batch oracle ``survives(pushes)``;
    returns the number of simulations."""
    sims = 0
    while open_sides := [s for s in sides if s.is_open(tol)]:
        pushes = [s.next_push() for s in open_sides]
        for s, p, survived in zip(open_sides, pushes, survives(pushes)):
            s.record(abs(p), bool(survived), tol, p_max, notes)
        sims += len(pushes)
    return sims


def _start(guess, tol: float, p_max: float, spread: float) -> list[_Side]:
    g_plus, g_minus = (guess, guess) if np.isscalar(guess) else guess
    # never try beyond p_max: the cap is itself a trial, so a capped bound has p_max survived
    mags = [min(max(abs(float(g)), 4 * tol), p_max) for g in (g_plus, g_minus)]
    return [_Side(sign, m, spread * m) for sign, m in zip((+1, -1), mags)]


def _unpushed_fails(sim, tol: float, sims: int, method: str) -> Bounds:
    outcome = sim.outcomes([0.0])[0]
    limit = Limit.of(outcome)
    return Bounds(sim.strategy, 0.0, 0.0, tol, sims + 1, True,
                  (f"the unpushed robot already fails ({outcome.reason})",), method=method,
                  limit_plus=limit, limit_minus=limit)


def _limits(sim, sides: list[_Side]) -> tuple[dict[int, Limit], int]:
    """Each side's :class:`Limit`: the outcome of its smallest failed push at ``sim``'s step
    (one batch), or reason "p_max" where none failed. Returns (limits by sign, simulations)."""
    if not isinstance(sim, Simulator):  # another oracle: it need only say survived or not
        return {+1: None, -1: None}, 0
    failing = [s for s in sides if s.hi is not None]
    outcomes = sim.outcomes([s.sign * s.hi for s in failing]) if failing else []
    limits = {s.sign: Limit(None, "p_max") for s in sides}
    limits |= {s.sign: Limit.of(o) for s, o in zip(failing, outcomes)}
    return limits, len(failing)


def _steps(sim) -> int:
    return int(getattr(sim, "steps_integrated", 0))


# ------------------------------------------------------------------ public API
MIN_RELATIVE_TOL = 1e-12  # tol / p_max below this: the bisection would go below double resolution


def _check_inputs(tol, guess, p_max, spread) -> None:
    """Refuse inputs the search cannot finish with: non-finite numbers, a tol below what double
    precision resolves at p_max (the bisection would never close)."""
    def number(name, v):
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise ConfigError(f"{name} must be a number, got {v!r}") from None
        if not math.isfinite(f):
            raise ConfigError(f"{name} must be a finite number, got {v!r}")
        return f

    tol, p_max, spread = number("tol", tol), number("p_max", p_max), number("spread", spread)
    guesses = [guess] if np.isscalar(guess) else list(guess)
    for g in guesses:
        number("guess", g)
    if not tol > 0:
        raise ConfigError(f"tol must be > 0 kg m/s, got {tol}")
    if not p_max > 0:
        raise ConfigError(f"p_max must be > 0 kg m/s, got {p_max}")
    if not spread > 0:
        raise ConfigError(f"spread must be > 0, got {spread}")
    if tol < MIN_RELATIVE_TOL * p_max:
        raise ConfigError(f"tol = {tol:g} kg m/s is below what double precision resolves for pushes up to p_max = "
                         f"{p_max:g} kg m/s; it needs tol >= {MIN_RELATIVE_TOL * p_max:g} kg m/s")


def bounds_of(sim: Simulator, tol: float = 0.01, guess: float | tuple[float, float] = 40.0,
              p_max: float = 2000.0, check: bool = True, spread: float = 1.0, method: str = "fast",
              limits: bool = True) -> Bounds:
    """Perturbation bounds of a prepared :class:`Simulator` (see :func:`perturbation_bounds`
    and the module docstring for ``method``).

    Each side starts at its ``guess`` and steps away from it by ``spread * guess``, the step
    doubling each time, until survival and failure are bracketed; then it bisects. A small
    ``spread`` (say 0.02) pays off when the guess is a nearby bound (pose optimisation).
    No push beyond ``p_max`` is tried: a side that survives ``p_max`` itself is reported as
    ``p_max`` with a note. ``limits`` runs the first failing push beyond each bound once more
    (two simulations) to say what limits it (``Bounds.limit_plus`` / ``limit_minus``)."""
    _check_inputs(tol, guess, p_max, spread)
    if method not in METHODS:
        raise ConfigError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    p_max = float(p_max)
    coarse = _coarse(sim) if method == "fast" else None
    if coarse is None:  # the reference path, or a simulator without a coarser step
        return _reference(sim, tol, guess, p_max, check, spread, limits)
    return _fast(sim, coarse, tol, guess, p_max, check, spread, limits)


def _reference(sim, tol, guess, p_max, check, spread, limits=True) -> Bounds:
    """Bracketing and bisection, every run at the simulator's own step."""
    steps0 = _steps(sim)
    notes: list[str] = []
    sims = 1
    if not sim.survives([0.0])[0]:
        return _unpushed_fails(sim, tol, sims, "reference")
    sides = _start(guess, tol, p_max, spread)
    sims += _search(sim.survives, sides, tol, p_max, notes)
    result = {s.sign: s.lo or 0.0 for s in sides}
    monotone = True
    if check:
        probes = [s * f * result[s] for s in (+1, -1) for f in PROBES if result[s] > 0]
        if probes:
            for p, survived in zip(probes, sim.survives(probes)):
                if not survived:
                    monotone = False
                    notes.append(f"not monotone: push {p:.4g} kg m/s below the bound fails")
            sims += len(probes)
    lim: dict[int, Limit | None] = {+1: None, -1: None}
    if limits:
        lim, extra = _limits(sim, sides)
        sims += extra
    return Bounds(sim.strategy, result[+1], -result[-1], tol, sims, monotone, tuple(notes),
                  _steps(sim) - steps0, "reference", lim[+1], lim[-1])


# ------------------------------------------------------------------- fast path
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


def _coarse(sim, coarse_dt: float | None = None) -> Simulator | None:
    """The coarse variant of a Simulator, or None (another kind of oracle, or no coarser step)."""
    if not isinstance(sim, Simulator):
        return None
    settings = coarse_settings(sim.settings, coarse_dt)
    return None if settings is None else sim.variant(settings, COARSE_CHUNK)


def _fast(sim: Simulator, coarse: Simulator, tol, guess, p_max, check, spread, limits=True) -> Bounds:
    fine = sim.variant(sim.settings, FINE_CHUNK)
    used = (coarse, fine)
    steps0 = sum(_steps(v) for v in used)

    def steps() -> int:
        return sum(_steps(v) for v in used) - steps0

    notes: list[str] = []
    sims = 1
    if not coarse.survives([0.0])[0]:  # rare: let the reference step decide from the start
        b = _reference(fine, tol, guess, p_max, check, spread, limits)
        return replace(b, simulations=b.simulations + sims, steps=steps(), method="fast")
    sides = _start(guess, tol, p_max, spread)
    sims += _predict(coarse, fine, sides, tol, p_max)
    sims += _confirm(fine, sides, tol, p_max)
    notes += [_capped_note(s, p_max) for s in sides if s.capped]
    sims += _search(fine.survives, sides, tol, p_max, notes)  # the repair, where the confirmation failed
    if any(s.zero_assumed for s in sides):  # a bound of 0 needs p = 0 survived at the reference step
        sims += 1
        if not fine.survives([0.0])[0]:
            return _unpushed_fails(fine, tol, sims - 1, "fast")
    result = {s.sign: s.lo or 0.0 for s in sides}
    monotone = True
    if check:
        sims_probe, violations = _probe(coarse, fine, result)
        sims += sims_probe
        monotone = not violations
        notes += [f"not monotone: push {p:.4g} kg m/s below the bound fails" for p in violations]
    lim: dict[int, Limit | None] = {+1: None, -1: None}
    if limits:
        lim, extra = _limits(fine, sides)
        sims += extra
    return Bounds(sim.strategy, result[+1], -result[-1], tol, sims, monotone, tuple(notes), steps(), "fast",
                  lim[+1], lim[-1])


def _predict(coarse: Simulator, fine: Simulator, sides: list[_Side], tol: float, p_max: float) -> int:
    """Step 1 of the fast path: each side's bracket of width <= tol / COARSE_FRACTION at the
    coarse step (or, from the t = 0+ crossing, done). Returns the number of simulations."""
    sims = _predict_t0(fine, sides, tol, p_max)
    sims += _search(coarse.survives, sides, tol / COARSE_FRACTION, p_max, [])  # p_max notes come later
    for s in sides:
        s.zero_assumed = False  # p = 0 survives at the coarse step (checked before)
    return sims


def _confirm(sim: Simulator, sides: list[_Side], tol: float, p_max: float) -> int:
    """Re-run each side's bracket at ``sim``'s (finer) step and reset the side to what that
    step shows: a capped side tries p_max, an open one ``lo = c - tol/2`` and ``lo + tol``
    about the centre c of its bracket. Returns the number of simulations."""
    trials: list[tuple[_Side, float]] = []
    for s in sides:
        if s.done:
            continue
        if s.capped:
            mags = [p_max]
        else:
            centre = 0.5 * (s.lo + s.hi)
            lo = max(centre - 0.5 * tol, 0.0)
            mags = [lo, min(lo + tol, p_max)]
        trials += [(s, m) for m in mags]
    outcomes = sim.survives([s.sign * m for s, m in trials]) if trials else []
    for s in sides:
        seen = [(m, bool(ok)) for (side, m), ok in zip(trials, outcomes) if side is s]
        if seen:
            _reset(s, seen, tol, p_max)
    return len(trials)


def _reset(s: _Side, seen: list[tuple[float, bool]], tol: float, p_max: float) -> None:
    """Set a side's state from one step size's outcomes ``(magnitude, survived)`` alone; the
    bracketing then goes on from there in steps of tol, doubling."""
    survived = [m for m, ok in seen if ok]
    s.lo = max(survived) if survived else None
    failed = [m for m, ok in seen if not ok and (s.lo is None or m > s.lo)]
    s.hi = min(failed) if failed else None
    s.capped = s.hi is None and s.lo is not None and s.lo >= p_max
    s.step = 2 * tol
    if s.lo is None:
        s.trial = s.hi - tol
        if s.trial <= tol:
            s.lo, s.zero_assumed = 0.0, True  # the unpushed robot survives (checked where it matters)
    elif s.hi is None and not s.capped:
        s.trial = min(s.lo + tol, p_max)


def _capped_note(s: _Side, p_max: float) -> str:
    return f"{s.label} reaches p_max = {p_max} kg m/s (survived there); reported as {s.lo:g}"


def _probe(coarse: Simulator, fine: Simulator, result: dict[int, float]) -> tuple[int, list[float]]:
    """The monotonicity probes at the coarse step; a failure counts once the reference step
    confirms it. Returns (simulations, pushes that fail below their bound)."""
    probes = [s * f * result[s] for s in (+1, -1) for f in PROBES if result[s] > 0]
    if not probes:
        return 0, []
    suspects = [p for p, ok in zip(probes, coarse.survives(probes)) if not ok]
    if not suspects:
        return len(probes), []
    return len(probes) + len(suspects), [p for p, ok in zip(suspects, fine.survives(suspects)) if not ok]


def _predict_t0(fine: Simulator, sides: list[_Side], tol: float, p_max: float) -> int:
    """For a strategy that never adapts and fails where its CoP leaves the RoT (LQR): the push
    at which the CoP right after it (t = 0+, the same at every step size) reaches the RoT edge
    is the bound wherever the bound is set at t = 0+. Each side with such a push confirms
    ``c - tol/2`` survived and ``c + tol/2`` failed at the reference step and is then done;
    otherwise the side starts its prediction below c. Returns the number of simulations."""
    if fine.law.adapts or fine.strategy not in fine.criteria.cop_in_rot:
        return 0
    roots = _cop0_crossings(fine)
    trials: list[tuple[_Side, float]] = []
    for s in sides:
        crossing = roots[(roots * s.sign > 0) & (np.abs(roots) <= p_max)]
        if crossing.size:
            c = float(np.min(np.abs(crossing)))
            lo = max(c - 0.5 * tol, 0.0)
            trials += [(s, lo), (s, min(lo + tol, p_max))]
    if not trials:
        return 0
    outcomes = fine.survives([s.sign * m for s, m in trials])
    for s in sides:
        seen = [(m, bool(ok)) for (side, m), ok in zip(trials, outcomes) if side is s]
        if len(seen) == 2 and seen[0][1] and not seen[1][1]:
            s.lo, s.hi, s.done = seen[0][0], seen[1][0], True
        elif seen and not seen[0][1]:  # the bound is set later, below c
            s.trial, s.step = 0.75 * seen[0][0], 0.25 * seen[0][0]
    return len(trials)


def _cop0_crossings(sim: Simulator) -> np.ndarray:
    """Pushes [kg m/s] at which the default law's CoP right after the push reaches a RoT edge
    (beyond it by cop_tol) or its f_y reaches 0: real roots, in closed form.

    Right after a push p the state is (q_ref, p v) with v = push(q_ref, 1), so tau_d is affine
    in p, and f_y (affine in tau, quadratic in dq) is a quadratic D(p); the CoP moment
    N(p) = cop f_y is affine. cop(p) = e  <=>  N(p) - e D(p) = 0, a quadratic; both are
    fitted exactly from three pushes."""
    model, q, n = sim.model, sim.q_ref, sim.model.n
    ps = np.array([-1.0, 0.0, 1.0])
    Q = np.tile(q, (3, 1))
    dq = sim.initial_states(ps)[:, n:]  # the simulator's own impulse model (linear in p)
    tau = sim.controller.tau_ref - dq @ sim.controller.K[:, n:].T
    fy = model.grf(Q, dq, tau)[:, 1]
    D = np.polyfit(ps, fy, 2)
    N = np.polyfit(ps, model.cop(Q, dq, tau) * fy, 2)
    lo, hi = model.robot.rot
    tol = sim.criteria.cop_tol
    roots = [np.roots(D)] + [np.roots(N - e * D) for e in (hi + tol, lo - tol)]
    r = np.concatenate(roots)
    return r[np.abs(r.imag) < 1e-9 * np.maximum(1.0, np.abs(r.real))].real


def perturbation_bounds(model: Model, q_ref, strategy: str = "lqr", tol: float = 0.01, *,
                        settings: Settings | None = None, criteria: Criteria | None = None,
                        locked: bool = False, guess: float | tuple[float, float] = 40.0,
                        p_max: float = 2000.0, check: bool = True, spread: float = 1.0,
                        method: str = "fast", allow_infeasible: bool = False, push=None, lqr=None) -> Bounds:
    """The largest positive and most negative pushes [kg m/s] at the CoM that the robot at rest at
    ``q_ref`` survives under ``strategy``, to ``tol`` kg m/s.

    ``guess`` (one magnitude, or (p+, |p-|)) is where the bracketing starts; ``locked`` uses the
    joint-locked lump of the robot in pose q_ref. See :class:`Criteria` for what counts as survived.
    ``method`` is ``"fast"`` (default) or ``"reference"`` (see the module docstring): both give
    the same bounds to within tol. An infeasible setpoint (outside the joint limits or linear
    constraints, or its CoM outside the RoT) is refused unless ``allow_infeasible``. ``push``
    (:class:`~balance_opt.options.Push`) makes the pushes another perturbation (bounds of a pulse are
    its impulse F * duration [kg m/s]); ``lqr`` (:class:`~balance_opt.options.LQRDesign`) sets the weights."""
    sim = Simulator(model, q_ref, strategy, settings, criteria, locked=locked, allow_infeasible=allow_infeasible,
                    push=push, lqr=lqr)
    return bounds_of(sim, tol=tol, guess=guess, p_max=p_max, check=check, spread=spread, method=method)
