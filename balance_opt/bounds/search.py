"""Perturbation bounds: the largest survivable pushes p+ > 0 and p- < 0 [kg m/s].

Survival is assumed monotone in |p| (a push that is survived implies every smaller
one of the same sign is). "Survived" is always judged by the simulator's own
settings (by default fixed-step RK4 at dt = 1 ms over 4 s), the *reference step*.

``method="reference"``: each side is bracketed by growing steps away from a first
guess, then the bracket is shrunk by bisection to ``tol``; both sides run together
in one batch per round, every run at the reference step.

``method="fast"`` (the default; :mod:`balance_opt.bounds.fast`) reaches the same guarantee with far
fewer RK4 steps:

1. *predict*: the same bracketing and bisection, to ``tol / 4``, with runs at a coarse
   step (``COARSE_DT`` = 20 ms, the largest whole multiple of dt up to it that fits the
   horizon and the hold period: a twentieth of the steps). For a strategy that never adapts
   and fails where its CoP leaves the RoT (LQR), the push at which the CoP right after
   the push (t = 0+, the same at every step) reaches the RoT edge is found first, in
   closed form; where the reference step confirms it (below), that side needs no prediction;
2. *confirm* at the reference step: ``lo = c - tol/2`` (c the centre of the predicted
   bracket) must survive and ``lo + tol`` must fail;
3. *repair*, only where the confirmation fails: from what the reference step has shown,
   bracket (steps of tol, doubling) and bisect again at the reference step. A bound of 0
   that rests on the unpushed robot surviving is checked at the reference step, as is the
   unpushed robot whenever the coarse step says it fails (then the reference path runs).

Where the simulator has no coarser step (a 20 ms step, or a horizon whose steps no larger step
divides), the fast path of LQR is the t = 0+ crossings confirmed at the simulator's own step, then
the bracketing and bisection there; other strategies take the reference path.

The outcomes of the reference step's runs are kept: a side's limit (below) is the outcome of
its confirmed failing push, not a second run of it.

So the fast bound, like the reference bound, is a push survived at the reference step with
a push at most ``tol`` larger failed there; under the monotonicity assumption both paths
report the largest push *known to be survived* of the same boundary, so
``p_plus <= true bound < p_plus + tol`` and ``|fast - reference| < tol``. (A test checks
this on about 100 random poses x every strategy; where survival is not monotone near the
boundary, both answers are boundaries and may differ by more than tol.) Runs that fail
stop within a chunk of their failure (failed runs drop out of the batch per chunk).

Runs that survive are integrated to the horizon. A certified early stop (a region about the
setpoint proven invariant and convergent for the RK4 step, checked by interval arithmetic) was
measured not to pay at dt = 1 ms: the interval extension of the step's Jacobian overestimates its
range about 1000-fold, and even its sampled range certifies only deviations of order 1e-4 rad,
which a run near a bound reaches in the last second of a 4 s horizon.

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
from dataclasses import dataclass, asdict, field

import numpy as np

from balance_opt._util.blas import single_threaded
from balance_opt.dynamics.model import Model
from balance_opt.options import Criteria, Settings
from balance_opt.sim.simulator import Simulator
from balance_opt.errors import ConfigError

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
COARSE_DT = 0.02  # [s] the step of the fast path's predictions (the largest whole multiple of dt up to it)
COARSE_CHUNK = 50  # steps per call at the coarse step (1 s at 20 ms)
COARSE_FRACTION = 4  # the prediction bisects to tol / COARSE_FRACTION at the coarse step
FINE_CHUNK = 250  # steps per call at the reference step (0.25 s at 1 ms)
PROBES = (0.25, 0.5, 0.75)  # fractions of a bound probed by the monotonicity check


@dataclass(frozen=True)
class Limit:
    """What ends the first failing push just beyond a bound: that push [kg m/s] (signed; None
    when capped at p_max), the reason (see :data:`REASONS`), the time of the failure t_fail [s]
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
    # fast path: per side (p+, p-) the reference-step bound's centre minus the coarse prediction's
    # [kg m/s of |p|] (None where not predicted); pass it as ``shift`` at a nearby pose. Not stored.
    offsets: tuple[float | None, float | None] | None = field(default=None, compare=False)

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
        d.pop("offsets")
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


def _limits(sim, sides: list[_Side], known: dict[float, object] | None = None) -> tuple[dict[int, Limit], int]:
    """Each side's :class:`Limit`: the outcome of its smallest failed push at ``sim``'s step
    (taken from ``known`` outcomes of that step where the push was run already, else one
    batch), or reason "p_max" where none failed. Returns (limits by sign, simulations)."""
    if not isinstance(sim, Simulator):  # another oracle: it need only say survived or not
        return {+1: None, -1: None}, 0
    known = known or {}
    failing = [s for s in sides if s.hi is not None]
    todo = [s for s in failing if s.sign * s.hi not in known]
    outcomes = dict(zip([s.sign for s in todo], sim.outcomes([s.sign * s.hi for s in todo]) if todo else []))
    limits = {s.sign: Limit(None, "p_max") for s in sides}
    limits |= {s.sign: Limit.of(outcomes.get(s.sign) or known[s.sign * s.hi]) for s in failing}
    return limits, len(todo)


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
              limits: bool = True, shift: tuple[float | None, float | None] | None = None) -> Bounds:
    """Perturbation bounds of a prepared :class:`Simulator` (see :func:`perturbation_bounds`
    and the module docstring for ``method``).

    Each side starts at its ``guess`` and steps away from it by ``spread * guess``, the step
    doubling each time, until survival and failure are bracketed; then it bisects. A small
    ``spread`` (say 0.02) pays off when the guess is a nearby bound (pose optimisation).
    No push beyond ``p_max`` is tried: a side that survives ``p_max`` itself is reported as
    ``p_max`` with a note. ``limits`` runs the first failing push beyond each bound once more
    (two simulations) to say what limits it (``Bounds.limit_plus`` / ``limit_minus``).
    ``shift`` (fast path): the expected offset of each side's bound at the reference step from
    its coarse prediction, e.g. ``Bounds.offsets`` of a nearby pose; the confirmation is then
    centred there (a good shift saves the repair runs; any shift gives the same bounds)."""
    _check_inputs(tol, guess, p_max, spread)
    if method not in METHODS:
        raise ConfigError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    p_max = float(p_max)
    with single_threaded():  # the small least-squares and eigenvalue solves (t = 0+ crossings)
        coarse = _coarse(sim) if method == "fast" else None
        from balance_opt.bounds.fast import fast_bounds, t0_applies

        if coarse is None and not (method == "fast" and isinstance(sim, Simulator) and t0_applies(sim)):
            return _reference(sim, tol, guess, p_max, check, spread, limits)  # or no coarser step

        return fast_bounds(sim, coarse, tol, guess, p_max, check, spread, limits, shift)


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


def _capped_note(s: _Side, p_max: float) -> str:
    return f"{s.label} reaches p_max = {p_max} kg m/s (survived there); reported as {s.lo:g}"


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
    with single_threaded():  # the LQR design's small solves
        sim = Simulator(model, q_ref, strategy, settings, criteria, locked=locked, allow_infeasible=allow_infeasible,
                        push=push, lqr=lqr)
    return bounds_of(sim, tol=tol, guess=guess, p_max=p_max, check=check, spread=spread, method=method)
