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

import numpy as np

from balance_opt._util.blas import single_threaded
from balance_opt.bounds.fast import coarse_simulator, fast_bounds, t0_applies
from balance_opt.bounds.reference import reference_bounds
from balance_opt.bounds.result import Bounds
from balance_opt.dynamics.model import Model
from balance_opt.errors import ConfigError
from balance_opt.options import Criteria, Settings
from balance_opt.sim.simulator import Simulator

__all__ = ["METHODS", "MIN_RELATIVE_TOL", "bounds_of", "check_inputs", "perturbation_bounds"]

METHODS = ("fast", "reference")


MIN_RELATIVE_TOL = 1e-12  # tol / p_max below this: the bisection would go below double resolution


def check_inputs(tol, guess, p_max, spread) -> None:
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
    check_inputs(tol, guess, p_max, spread)
    if method not in METHODS:
        raise ConfigError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    p_max = float(p_max)
    with single_threaded():  # the small least-squares and eigenvalue solves (t = 0+ crossings)
        coarse = coarse_simulator(sim) if method == "fast" else None
        if coarse is None and not (method == "fast" and isinstance(sim, Simulator) and t0_applies(sim)):
            return reference_bounds(sim, tol, guess, p_max, check, spread, limits)  # or no coarser step

        return fast_bounds(sim, coarse, tol, guess, p_max, check, spread, limits, shift)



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
