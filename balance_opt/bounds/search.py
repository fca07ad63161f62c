"""Perturbation bounds: the largest survivable pushes p+ > 0 and p- < 0 [kg m/s].

Survival is assumed monotone in ``|p|`` (a push that is survived implies every smaller
one of the same sign is). "Survived" is judged by one integration of the closed loop: the
continuous-time model (``method="continuous"``) or fixed-step RK4 at the simulator's step (by default
dt = 1 ms over 4 s), the *reference step* (the other methods).

``method="continuous"`` (the default; :mod:`balance_opt.bounds.continuous`): every run by the error-
controlled, event-locating Dormand-Prince 5(4) integration of :mod:`balance_opt.sim.continuous`; the search is
the fast path below with predictions at loose tolerances (rtol = atol = 1e-5) in place of the coarse step and
the confirmation at the simulator's tolerances (1e-8): the bound is a push survived by the continuous-time
model with a push at most ``tol`` larger failed. A delayed law is sampled at the simulator's step, and the
integration has no model error (a plant other than the law's model, noise, a pulse's force seen by the law):
there the bounds are the fixed-step ones (noted). Measured over 781 cases
(``tests/test_continuous_bounds.py``) the continuous bound is within tol of the 1 ms and the 0.25 ms RK4
bounds, but where the fixed step misses the peak of a criterion: the CoP at the end of a force pulse (the
force stops within a step, the criteria are checked at step starts), at the end of a hold period, or at a
saturation's kink; there the RK4 bound is off by up to 0.23 kg m/s at 1 ms and converges to the continuous
bound as dt -> 0.

The search's options are a :class:`~balance_opt.options.BoundSearch` (tolerance, path, first guess,
spread, largest push), the same for the Python API, the command line and a study's ``bounds:``.

``method="reference"``: each side is bracketed by growing steps away from a first
guess, then the bracket is shrunk by bisection to ``tol``; both sides run together
in one batch per round, every run at the reference step.

``method="fixed"`` (``"fast"``, its former name, is the same path; :mod:`balance_opt.bounds.fast`)
reaches the same guarantee as the reference path with far fewer RK4 steps:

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
   unpushed robot whenever the coarse step says it fails (then the reference path runs). Where the t = 0+
   crossings are confirmed at the reference step and the predictions would run at the same simulator or on
   the continuous-time model, the unpushed robot runs in their batch instead (at the reference step's own
   settings), and where it fails, the crossings' runs before it count in ``simulations`` too.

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

from dataclasses import replace
from typing import Any

from balance_opt._util.blas import single_threaded
from balance_opt.bounds.continuous import continuous_bounds
from balance_opt.bounds.fast import fixed_bounds
from balance_opt.bounds.reference import reference_bounds
from balance_opt.bounds.result import Bounds
from balance_opt.dynamics.model import Model
from balance_opt.options import BoundSearch, Criteria, Settings, build
from balance_opt.sim.simulator import Simulator

__all__ = ["bounds_of", "perturbation_bounds"]


def bounds_of(sim: Simulator, search: BoundSearch | None = None, *, limits: bool = True,
              shift: tuple[float | None, float | None] | None = None, **options: Any) -> Bounds:
    """Perturbation bounds of a prepared :class:`Simulator` (see :func:`perturbation_bounds`
    and the module docstring for the search paths).

    Parameters
    ----------
    sim : Simulator
        The robot, setpoint, strategy and options whose pushes are bisected.
    search : BoundSearch, optional
        How: each side starts at its ``guess`` [kg m/s] and steps away from it by ``spread * guess``,
        the step doubling each time, until survival and failure are bracketed; then it bisects to
        ``tol``. A small ``spread`` (say 0.02) pays off when the guess is a nearby bound (pose
        optimisation). No push beyond ``p_max`` is tried: a side that survives ``p_max`` itself is
        reported as ``p_max`` with a note. Default: ``BoundSearch()``.
    limits : bool
        Run the first failing push beyond each bound once more (two simulations) to say what limits
        it (``Bounds.limit_plus`` / ``limit_minus``).
    shift : (float or None, float or None), optional
        Fast path: the expected offset of each side's bound at the reference step from its coarse
        prediction [kg m/s], e.g. ``Bounds.offsets`` of a nearby pose; the confirmation is then
        centred there (a good shift saves the repair runs; any shift gives the same bounds).
    **options
        Fields of :class:`~balance_opt.options.BoundSearch` replacing those of ``search``
        (``bounds_of(sim, tol=1e-3)``).

    Returns
    -------
    Bounds
        p+ >= 0 and p- <= 0 [kg m/s] with what limits each side.

    Raises
    ------
    balance_opt.errors.OptionError
        A bad option (tol <= 0, a tol double precision cannot resolve at p_max, an unknown name).
    """
    search = build(BoundSearch, search, **options)
    with single_threaded():  # numpy's small linear algebra on the way: BLAS threads cost more than they save
        if search.method == "continuous":
            return continuous_bounds(sim, search, limits, shift)
        if isinstance(sim, Simulator) and sim.integrator != "fixed":
            sim = sim.variant(integrator="fixed")
        if search.method == "reference":
            return reference_bounds(sim, search, limits)
        b = fixed_bounds(sim, search, limits, shift)
        return replace(b, method="fast") if search.method == "fast" and b.method == "fixed" else b


def perturbation_bounds(model: Model, q_ref, strategy: str = "lqr", search: BoundSearch | None = None, *,
                        settings: Settings | None = None, criteria: Criteria | None = None,
                        locked: bool = False, allow_infeasible: bool = False, push=None, lqr=None,
                        controller=None, plant=None, noise=None, **options: Any) -> Bounds:
    """The largest pushes p+ > 0 and p- < 0 that the robot at rest at ``q_ref`` survives under ``strategy``.

    The pushes are impulses at the CoM by default [kg m/s], searched as ``search`` (and ``options``, its
    fields) says. See :class:`~balance_opt.options.Criteria` for what counts as survived. Both search
    paths (``method`` ``"continuous"``, the default, ``"fixed"`` (or ``"fast"``) or ``"reference"``; see the
    module docstring) give the
    same bounds to within tol, with the guarantee ``p_plus <= true bound < p_plus + tol`` (and the same
    for p-) where survival is monotone in the push; ``"continuous"`` gives the bounds of the continuous-time
    model, ``"fast"`` is ``"fixed"``. ``perturbation_bounds(model, q, "atr", tol=1e-3)``
    is ``perturbation_bounds(model, q, "atr", BoundSearch(tol=1e-3))``.

    Parameters
    ----------
    model : Model
        The robot's dynamics.
    q_ref : array_like
        The setpoint [rad], shape (n,).
    strategy : str or Strategy
        A strategy name (``lqr``, ``atr``, ``utr``, ``mnp``), ``path/to/file.py:Name`` or an instance.
    search : BoundSearch, optional
        The search's options (default: ``BoundSearch()``: tol 0.01 kg m/s, the continuous-time bounds).
    settings : Settings, optional
        Horizon, RK4 step, control period and delay (default: the paper's, 4 s at 1 ms).
    criteria : Criteria, optional
        What counts as surviving (default: ``Criteria()``).
    locked : bool
        Use the joint-locked one-link lump of the robot in pose q_ref (Fig. 7a).
    allow_infeasible : bool
        Search at a setpoint outside the joint limits or linear constraints, or with its CoM outside the
        RoT (refused by default).
    push : Push, optional
        What a push is (:class:`~balance_opt.options.Push`); the bounds of a pulse are its impulse
        F * duration [kg m/s]. Default: an impulse along +x at the CoM.
    lqr : LQRDesign, optional
        The default law's LQR weights (default: the paper's).
    plant, noise : Robot, Noise, optional
        Model error (:class:`~balance_opt.sim.simulator.Simulator`'s ``plant`` and ``noise``): the robot
        whose dynamics are integrated, measurement noise on the state the law sees (default: none).
    controller : str or Controller, optional
        The default law (``lqr``, ``pd``, ``dcm``, ``qp``, ``hip``, ``path/to/file.py:Name``;
        :mod:`balance_opt.sim.controllers`); default ``lqr``.
    **options
        Fields of :class:`~balance_opt.options.BoundSearch` replacing those of ``search`` (``tol=1e-3``).

    Returns
    -------
    Bounds
        p+ >= 0 and p- <= 0 [kg m/s], the simulations they took, and what limits each side
        (``limit_plus``, ``limit_minus``: the failure of the first failing push just beyond it).

    Raises
    ------
    balance_opt.errors.OptionError
        A bad search option (tol <= 0, an unknown name, ...).
    balance_opt.errors.InfeasibleSetpoint
        An infeasible setpoint without ``allow_infeasible``.
    balance_opt.errors.StrategyError
        A strategy that cannot be found or loaded.
    balance_opt.errors.ControllerError
        A controller that cannot be found or loaded.

    See Also
    --------
    bounds_of : the bounds of a prepared :class:`~balance_opt.sim.simulator.Simulator`.

    Examples
    --------
    At Atlas's least-effort pose at y_CoM = 0.76 m, ATR survives far larger pushes than LQR alone:

    >>> import numpy as np
    >>> from balance_opt import Model, Robot, perturbation_bounds
    >>> model = Model(Robot.atlas())
    >>> q = np.array([0.3546, 1.2473, 1.6096])  # [rad]
    >>> lqr = perturbation_bounds(model, q, "lqr")
    >>> round(lqr.p_plus), round(lqr.p_minus), lqr.limit_plus.reason
    (25, -12, 'cop_left_rot')
    >>> atr = perturbation_bounds(model, q, "atr", tol=0.1)
    >>> round(atr.p_plus), round(atr.p_minus), atr.limit_plus.reason
    (44, -21, 'lift_off')
    """
    search = build(BoundSearch, search, **options)
    with single_threaded():  # the LQR design's small solves
        sim = Simulator(model, q_ref, strategy, settings, criteria, locked=locked, allow_infeasible=allow_infeasible,
                        push=push, lqr=lqr, controller=controller, plant=plant, noise=noise)
    return bounds_of(sim, search)
