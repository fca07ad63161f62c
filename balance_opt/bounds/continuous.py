"""The continuous-time path of :func:`balance_opt.bounds.search.bounds_of`: bracketing and bisection with
every run integrated by the error-controlled, event-locating integrator of :mod:`balance_opt.sim.continuous`.

The search is the fast path of :mod:`balance_opt.bounds.fast` with the loose tolerances
:data:`PREDICTION` in place of the coarse step: each side is predicted to ``tol / 4`` by runs at those
tolerances, then confirmed (and where needed repaired) by runs at the simulator's own tolerances
(:class:`~balance_opt.sim.continuous.Tolerances`, by default rtol = atol = 1e-8), so that the reported
bound, as there, is a push survived at those tolerances with a push at most ``tol`` larger failed.
For a strategy that never adapts and fails where its CoP leaves the RoT (LQR) the t = 0+ crossings
are confirmed first (they hold for the continuous-time model as for any step).

A delayed law acts on samples of the state at the simulator's step ``dt`` with its torques held over
each step: that sampled-data law has no continuous-time form here, and its bounds are those of the
fixed-step path (noted in ``Bounds.notes``). So are the bounds under a model error (a plant other than the
law's model, measurement noise, a pulse's force seen by the law), which the integration does not model.
"""

from __future__ import annotations

from dataclasses import replace

from balance_opt.bounds.fast import fast_bounds, fixed_bounds
from balance_opt.bounds.reference import reference_bounds
from balance_opt.bounds.result import Bounds
from balance_opt.options import BoundSearch
from balance_opt.sim.continuous import Tolerances
from balance_opt.sim.simulator import Simulator

__all__ = ["continuous_bounds", "DELAY_NOTE", "MODEL_ERROR_NOTE", "PREDICTION"]

PREDICTION = Tolerances(rtol=1e-5, atol=1e-5, h_switch=2e-3)  # the error control of the predictions
DELAY_NOTE = "a delayed law is sampled at the simulator's step: these are the fixed-step bounds"
MODEL_ERROR_NOTE = ("the continuous-time integration has no model error (a plant other than the law's model, "
                    "measurement noise, a pulse's force seen by the law): these are the fixed-step bounds")


def continuous_bounds(sim, options: BoundSearch, limits: bool = True,
                      shift: tuple[float | None, float | None] | None = None) -> Bounds:
    """The bounds of the continuous-time model of ``sim`` (its robot, setpoint, law, criteria and push).

    Parameters
    ----------
    sim : Simulator
        The simulator whose pushes are bisected (any integrator: its continuous variant runs them);
        another oracle with ``survives(pushes)`` is bisected as it is.
    options : BoundSearch
        The search's options (its ``method`` aside).
    limits : bool
        Say what limits each side (two more runs).
    shift : (float or None, float or None), optional
        The expected offset of each side's bound from its prediction [kg m/s] (``Bounds.offsets`` of a
        nearby pose): where the confirmation is centred (any shift gives the same bounds).

    Returns
    -------
    Bounds
        p+ >= 0 and p- <= 0 [kg m/s], ``method="continuous"``; ``steps`` counts trial steps (accepted and
        rejected). With a delay or a model error the fixed-step bounds (``method`` ``"fixed"``, or
        ``"reference"`` where the simulator has no coarser step), with a note saying why.
    """
    if not isinstance(sim, Simulator):
        return replace(reference_bounds(sim, options, limits), method="continuous")
    unsupported = {"delay": DELAY_NOTE, "model error": MODEL_ERROR_NOTE, None: None}[sim.fixed_step_only]
    if unsupported:
        b = fixed_bounds(sim.variant(integrator="fixed"), options, limits, shift)
        return replace(b, notes=(*b.notes, unsupported))
    cont = sim.variant(integrator="continuous")
    loose = cont.variant(tolerances=PREDICTION)
    return replace(fast_bounds(cont, loose, options, limits, shift), method="continuous")
