"""Viability bounds: the largest pushes some admissible torque history recovers from, each certified.

For each side (p+ toward the toes, p- toward the heel) :func:`viability_bounds`

1. computes the bounds of the built-in strategies (``ViabilitySearch.strategies``) under the same
   settings, criteria and push (:func:`balance_opt.bounds.search.bounds_of`), each adapting the default law
   ``controller`` (``lqr`` unless given): the floor of the result;
2. solves the transcription (:mod:`balance_opt.viability.problem`) from the rollouts of the
   ``rollout_starts`` best strategies, each at its own bound (sampled on the mesh, the last node moved to
   rest), or from a neighbour's optimum (``warm``) instead (its rollouts where that fails), and from ``starts`` seeded
   perturbations of the first: a multistart whose local optima are all reported (``ViabilitySide.optima``);
   the best is the NLP optimum;
3. certifies: the optimum's recovery is tracked (:mod:`balance_opt.viability.tracking`) in the simulation
   at the simulator's step over its whole horizon, under the same failure criteria (the tracking law is the
   certificate's own, whatever the strategies' default law). Where that run
   fails, the NLP is solved again with the certificate's margins (``certify_f_min`` of the weight for
   f_y, ``certify_cop_margin`` inside the RoT) and tracked; then the push is bisected between the
   largest push tracked to survival (or the strategies' floor) and the smallest that was not, each
   candidate a recovery at that push (:meth:`~balance_opt.viability.problem.Transcription.recover`, with
   the margins where the push is within the margins' optimum, else or where none exists without them),
   to ``certify_tol``.

The reported bound of a side is the largest push with a certificate: the tracked one, or the best
strategy's own bound where that is larger (``certified_by`` says which). So it is never below the best
strategy's bound, and never above the NLP optimum except where a strategy's bound is (a local optimum
below a strategy's bound, reported as found). ``gap`` is how far the optimum lies beyond it.
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

from balance_opt.bounds.result import Bounds
from balance_opt.bounds.search import bounds_of
from balance_opt.dynamics.model import Model
from balance_opt.options import BoundSearch, Criteria, LQRDesign, Push, Settings, build
from balance_opt.sim.controllers import Controller
from balance_opt.sim.simulator import Simulator
from balance_opt.viability.options import ViabilitySearch
from balance_opt.viability.problem import Recovery, Transcription
from balance_opt.viability.result import Attempt, ViabilityBounds, ViabilitySide
from balance_opt.viability.tracking import Tracker

__all__ = ["viability_bounds", "Certifier"]


class Certifier:
    """The transcription, the tracking law and the strategies of one setpoint: what a side's search needs.

    Parameters
    ----------
    model : Model
        The robot's dynamics.
    q_ref : array_like
        The setpoint [rad], shape (n,).
    options : ViabilitySearch
        The transcription's and certificate's options.
    settings, criteria, push, lqr : optional
        As for :class:`~balance_opt.sim.simulator.Simulator`.
    controller : str or Controller, optional
        The default law of the strategies' simulators (:meth:`simulator`): a name, ``path/to/file.py:Name``
        or a :class:`~balance_opt.sim.controllers.Controller`; None: ``lqr``. The tracking law of the
        certificate (:class:`~balance_opt.viability.tracking.Tracker`) stays as it is: its feedback about the
        recovery reference does not change with the strategies' default law.
    allow_infeasible : bool
        As for the simulator.

    Attributes
    ----------
    transcription : Transcription
    tracker : Tracker
    """

    def __init__(self, model: Model, q_ref, options: ViabilitySearch, *, settings: Settings | None = None,
                 criteria: Criteria | None = None, push: Push | None = None, lqr: LQRDesign | None = None,
                 controller: "str | Controller | None" = None, allow_infeasible: bool = False):
        self.model = model
        self.options = options
        self.settings = settings or Settings()
        self.criteria = criteria or Criteria()
        self.push = push or Push()
        self.lqr = lqr or LQRDesign()
        self.controller = controller
        self.allow_infeasible = allow_infeasible
        self.tracker = Tracker(model, q_ref, options.projection, settings=self.settings, criteria=self.criteria,
                               push=self.push, allow_infeasible=allow_infeasible)
        self.q_ref = self.tracker.q_ref
        self.transcription = Transcription(model, self.q_ref, push=self.push, criteria=self.tracker.sim.criteria,
                                           settings=self.settings, options=options)

    def simulator(self, strategy: str) -> Simulator:
        """The simulator of a built-in strategy at this setpoint, with these options and default law."""
        return Simulator(self.model, self.q_ref, strategy, self.settings, self.criteria, self.controller,
                         push=self.push, lqr=self.lqr, allow_infeasible=self.allow_infeasible)

    def track(self, recovery: Recovery):
        """The outcome of the tracking law of ``recovery`` from its push (:meth:`Tracker.outcome`)."""
        o = self.options
        ref = self.tracker.recovery_reference(self.transcription, recovery, (o.track_q, o.track_dq, o.track_r))
        return self.tracker.outcome(recovery.push, ref)

    @property
    def margins(self) -> tuple[float, float]:
        """The certificate's margins: the least f_y [N] and the CoP's distance from the RoT edges [m]."""
        o = self.options
        return (max(o.f_min, o.certify_f_min * self.transcription.weight), max(o.cop_margin, o.certify_cop_margin))

    def side(self, side: int, floor: tuple[str, float], guesses: list[tuple[str, np.ndarray]],
             progress: Callable[[str], None] | None = None,
             fallback: Callable[[], list[tuple[str, np.ndarray]]] | None = None,
             multipliers: dict | None = None) -> ViabilitySide:
        """One side's multistart and certificate (module docstring).

        Parameters
        ----------
        side : {+1, -1}
            +1: p+; -1: p-.
        floor : (str, float)
            The best strategy's name and bound [kg m/s] on this side (signed).
        guesses : list of (str, ndarray)
            The labelled starts (scaled NLP variables, :meth:`Transcription.pack`).
        progress : callable, optional
            Called with a short message after each solve.
        fallback : callable, optional
            Further starts, solved only where none of ``guesses`` solved (a warm start that failed falls
            back on the strategies' rollouts).
        multipliers : dict, optional
            Per label of ``guesses``, the multipliers IPOPT starts that solve from too (a warm start's: those
            of the neighbour's solve, :attr:`~balance_opt.viability.problem.Recovery.multipliers`).

        Returns
        -------
        ViabilitySide
        """
        t0 = time.perf_counter()
        tr, o = self.transcription, self.options
        say = progress or (lambda message: None)
        solves = []
        for label, w0 in guesses:
            r = tr.maximise(side, w0, label, multipliers=(multipliers or {}).get(label))
            solves.append(r)
            say(f"{'p+' if side > 0 else 'p-'} start {label}: {r.push:.3f} kg m/s ({r.status})")
        good = [r for r in solves if r.ok]
        if not good and fallback is not None:
            for label, w0 in fallback():
                r = tr.maximise(side, w0, label)
                solves.append(r)
                say(f"{'p+' if side > 0 else 'p-'} start {label} (fallback): {r.push:.3f} kg m/s ({r.status})")
            good = [r for r in solves if r.ok]
        best = max(good, key=lambda r: side * r.push) if good else None
        attempts: list[Attempt] = []
        lo: Recovery | None = None  # the largest push tracked to survival
        lo_outcome = None
        hi = None  # the smallest push (in magnitude) above lo known not to be certified

        def attempt(r: Recovery | None, push: float, source: str):
            if r is None or not r.ok:
                attempts.append(Attempt(float(push), "none", "no_recovery"))
                return None
            out = self.track(r)
            attempts.append(Attempt(float(r.push), source, out.reason, out.t_fail))
            return out

        strategy, p_floor = floor
        if best is not None:
            out = attempt(best, best.push, "optimum")
            if out is not None and out.survived:
                lo, lo_outcome = best, out
            else:
                hi = best.push
                rm = tr.maximise(side, tr.warm(best), "margins", margins=self.margins)
                # the largest push with a recovery inside the margins (beyond it, a recovery drops them)
                reach = rm.push if rm.ok else None
                out = attempt(rm, rm.push, "margins")
                if out is not None and out.survived and side * rm.push > 0:
                    lo, lo_outcome = rm, out
                elif rm.ok and side * rm.push < side * hi:
                    hi = rm.push
                say(f"{'p+' if side > 0 else 'p-'} certificate: {attempts[-1].push:.3f} kg m/s {attempts[-1].reason}")
                base = lo.push if lo is not None else p_floor
                while hi is not None and side * (hi - base) > o.certify_tol:
                    mid = 0.5 * (base + hi)
                    near = lo if lo is not None else best
                    within = reach is None or side * mid <= side * reach  # a recovery inside the margins may exist
                    r = tr.recover(mid, tr.warm(near, mid), "fixed", margins=self.margins if within else None)
                    if within and not r.ok:
                        r = tr.recover(mid, tr.warm(near, mid), "fixed")
                    out = attempt(r, mid, "fixed")
                    if out is not None and out.survived:
                        lo, lo_outcome, base = r, out, mid
                    else:
                        hi = mid
                    say(f"{'p+' if side > 0 else 'p-'} certificate: {mid:.3f} kg m/s {attempts[-1].reason}")
        tracked = None if lo is None else float(lo.push)
        if tracked is not None and side * tracked >= side * p_floor:
            bound, by = tracked, "tracking"
        else:
            bound, by = float(p_floor), strategy
        nlp = None if best is None else float(best.push)
        return ViabilitySide(
            side=side, bound=bound, certified_by=by, tracked=tracked, nlp=nlp,
            gap=None if nlp is None else abs(nlp) - abs(bound), strategy=strategy, strategy_bound=float(p_floor),
            optima=tuple(r.summary() for r in solves), attempts=tuple(attempts), tol=o.certify_tol,
            seconds=time.perf_counter() - t0, outcome=lo_outcome, recovery=lo, optimum=best)


def _perturbed(tr: Transcription, w0: np.ndarray, count: int, seed: int) -> list[tuple[str, np.ndarray]]:
    """``count`` seeded perturbations of a start: each torque moved by up to 5 % of the torque scale, the
    push by up to 10 %."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        w = np.array(w0, dtype=float)
        w[0] *= 1 + 0.1 * rng.uniform(-1, 1)
        nz = 2 * tr.n * tr.N
        w[1 + nz :] += 0.05 * rng.uniform(-1, 1, size=w.size - 1 - nz)
        out.append((f"perturbed-{k + 1}", w))
    return out


def viability_bounds(model: Model, q_ref, search: ViabilitySearch | None = None, *, settings: Settings | None = None,
                     criteria: Criteria | None = None, push: Push | None = None, lqr: LQRDesign | None = None,
                     controller: "str | Controller | None" = None,
                     bound_search: BoundSearch | None = None, sides: tuple[int, ...] = (1, -1),
                     warm: ViabilityBounds | None = None, progress: Callable[[str], None] | None = None,
                     allow_infeasible: bool = False, **options: Any) -> ViabilityBounds:
    """The certified viability bounds p+ and p- at the setpoint ``q_ref`` (the module docstring).

    Parameters
    ----------
    model : Model
        The robot's dynamics.
    q_ref : array_like
        The setpoint [rad], shape (n,).
    search : ViabilitySearch, optional
        The transcription's, multistart's and certificate's options (default: ``ViabilitySearch()``).
    settings : Settings, optional
        The simulation of the certificate and of the strategies' bounds (default: 4 s at 1 ms).
    criteria : Criteria, optional
        The failure criteria and limits in force (torque limits, friction, joint limits) for the
        transcription, the certificate and the strategies alike (default: ``Criteria()``).
    push : Push, optional
        What a push is (default: an impulse along +x at the CoM).
    lqr : LQRDesign, optional
        The default law's weights (default: the paper's).
    controller : str or Controller, optional
        The default law the strategies adapt, so that their floor is that of the same law as their
        bounds elsewhere: a name (``lqr``, ``pd``, ``dcm``, ...), ``path/to/file.py:Name`` or a
        :class:`~balance_opt.sim.controllers.Controller`; None: ``lqr``. The certificate's tracking law
        (:mod:`balance_opt.viability.tracking`) is not affected: it tracks the recovery with its own
        feedback.
    bound_search : BoundSearch, optional
        The strategies' bound search (default: ``BoundSearch()``, tol 0.01 kg m/s).
    sides : tuple of int
        The sides to compute: +1 (p+), -1 (p-), or both (default).
    warm : ViabilityBounds, optional
        The bounds of a neighbouring setpoint (or other options) of the same robot and mesh: each side's
        optimum (else its certified recovery) is that side's start, instead of the strategies' rollouts
        (which still floor the result); where the mesh differs, the rollouts are.
    progress : callable, optional
        Called with a short message after each solve and each certificate step.
    allow_infeasible : bool
        Accept a setpoint outside the joint limits, the linear constraints or with its CoM outside the RoT.
    **options
        Fields of :class:`~balance_opt.viability.options.ViabilitySearch` replacing those of ``search``.

    Returns
    -------
    ViabilityBounds
        Each side's certified bound with the NLP optimum beside it, and the strategies' bounds.

    Raises
    ------
    balance_opt.errors.OptionError
        A bad option.
    balance_opt.errors.ConfigError
        A recovery horizon longer than the simulation's, a mesh that is not a multiple of its step, a delay
        or control period (the tracking law acts continuously).
    balance_opt.errors.InfeasibleSetpoint
        An infeasible setpoint without ``allow_infeasible``.

    Examples
    --------
    A one-link robot on a wide foot whose ankle torque is limited to 60 % of its weight times its CoM
    height; the viability bound certifies more than the best switching law (a short horizon for speed):

    >>> import numpy as np
    >>> from balance_opt import Criteria, Model, Robot, Settings
    >>> from balance_opt.robot.model import Link
    >>> from balance_opt.viability.search import viability_bounds
    >>> link = Link(mass=60.0, inertia=5.0, length=1.0, com=1.0, lower=-1.5, upper=1.5)
    >>> robot = Robot(links=(link,), foot=(-1.0, 1.0), rot=(-0.95, 0.95), name="stick")
    >>> criteria = Criteria(torque_limit=[0.6 * 60 * 9.81], torque_limit_action="saturate")
    >>> b = viability_bounds(Model(robot), np.array([0.05]), settings=Settings(horizon=2.0), criteria=criteria,
    ...                      recovery=1.5, strategies=("lqr",), sides=(1,))
    >>> b.plus.certified_by, bool(b.p_plus > b.strategies["lqr"].p_plus)
    ('tracking', True)
    """
    t0 = time.perf_counter()
    o = build(ViabilitySearch, search, **options)
    cert = Certifier(model, q_ref, o, settings=settings, criteria=criteria, push=push, lqr=lqr,
                     controller=controller, allow_infeasible=allow_infeasible)
    tr = cert.transcription
    found: dict[str, Bounds] = {}
    rollouts: dict[str, Simulator] = {}
    for name in o.strategies:
        sim = cert.simulator(name)
        found[name] = bounds_of(sim, bound_search or BoundSearch())
        rollouts[name] = sim
        if progress is not None:
            progress(f"{name}: p+ = {found[name].p_plus:.3f}, p- = {found[name].p_minus:.3f} kg m/s")
    result: dict[int, ViabilitySide] = {}
    for side in sides:
        if side not in (1, -1):
            raise ValueError(f"a side is +1 (p+) or -1 (p-), got {side!r}")
        values = {name: (b.p_plus if side > 0 else b.p_minus) for name, b in found.items()}
        strategy = max(values, key=lambda k: side * values[k]) if values else "none"
        p_floor = values.get(strategy, 0.0)
        near = None if warm is None else (warm.plus if side > 0 else warm.minus)
        # the neighbour's optimum (else its certified recovery): one start near this side's optimum
        nearby = [r for r in (() if near is None else (near.optimum, near.recovery))
                  if r is not None and r.x.shape == (tr.N + 1, 2 * tr.n)]
        warm_starts = [("warm", tr.warm(nearby[0]))] if nearby else []
        # the multipliers of the neighbour's optimum (not of a fixed-push recovery: another objective's)
        multipliers: dict = {}
        if nearby and near is not None and nearby[0] is near.optimum and nearby[0].ok:
            multipliers = {"warm": nearby[0].multipliers} if nearby[0].multipliers is not None else {}

        def rollout_guesses(side=side, values=values) -> list[tuple[str, np.ndarray]]:
            out = []
            for name, p in sorted(values.items(), key=lambda kv: -side * kv[1])[: o.rollout_starts]:
                p0 = p if side * p > 0 else side * 0.1 * tr.p_scale
                traj = rollouts[name].trajectory(p0)
                out.append((name, tr.guess_from_samples(p0, traj.t, np.hstack([traj.q, traj.dq]), traj.tau)))
            if not out:
                rest = np.tile(np.r_[tr.q_ref, np.zeros(tr.n)], (tr.N, 1))
                out.append(("rest", tr.pack(side * 0.1 * tr.p_scale, rest, np.tile(tr.tau_ref, (tr.N + 1, 1)))))
            return out

        guesses = warm_starts or rollout_guesses()
        guesses += _perturbed(tr, guesses[0][1], o.starts, o.seed + (0 if side > 0 else 1))
        result[side] = cert.side(side, (strategy, p_floor), guesses, progress,
                                 fallback=rollout_guesses if warm_starts else None, multipliers=multipliers)
    return ViabilityBounds(robot=model.robot.name, q_ref=cert.q_ref, plus=result.get(1), minus=result.get(-1),
                           strategies=found, seconds=time.perf_counter() - t0)

