"""Pose optimisation (the paper's Section IV-A), the dispatch: least effort by IPOPT multistart
(:mod:`balance_opt.poses.effort`), robust poses by a search on the height manifold
(:mod:`balance_opt.poses.robust`); the bounds at a pose under each strategy (:func:`pose_bounds`).

Every pose problem at a CoM height ``y_des`` [m] shares the constraints of Eq. (15):
``y_com(q) = y_des``, the robot's joint limits ``lower <= q <= upper`` and linear
constraints ``coeffs . q >= min``, and the steady-state condition that the CoM x lies
inside the Region of Trust (the kernel: :mod:`balance_opt.poses.problem`).

Criteria:

* ``effort``: min ``Phi(q)^T Phi(q)`` (Eq. 15), exact derivatives, from a seeded
  space-filling set of starts; every distinct local optimum is returned.
* ``maximin``: max ``min(p+, -p-)`` over the pose, the bounds from the simulated
  pushes under a strategy (what the paper's Fig. 6 plots).
* ``robust``: the paper's ``J = (p+ + p-)^2``. J vanishes on a whole curve of poses
  at each height (every pose with symmetric bounds), so it is settled by the
  tie-break "largest min(p+, -p-)" among the poses with ``|p+ + p-| <= sym_tol``.

The robust criteria (:mod:`balance_opt.poses.robust`, :mod:`balance_opt.poses.manifold`) evaluate
bounds bisected to ``opt_tol`` (default 1e-3 kg m/s) at the least-effort pose and ``starts``
space-filling poses of the height manifold, then run a trust-region search on the manifold (on
p+ and -p- separately, whose min has kinks; forward differences of step ``fd_step``, default
5e-3 rad, also its smallest radius; at most ``max_iter`` iterations) from the best ``refine`` of
them; the status says whether it converged. With ``scan = N`` they also
evaluate a dense scan of the manifold (N poses, N / 10 more on each joint-limit face) and return a
*certificate*: the scan's best score beside the returned pose's and the gap. The returned pose
is the best evaluated anywhere, so it matches or beats every scan pose.
"""

from __future__ import annotations

from typing import Callable

from balance_opt.bounds.result import Bounds
from balance_opt.bounds.search import bounds_of
from balance_opt.dynamics.model import Model
from balance_opt.errors import PoseError, StrategyError
from balance_opt.options import Criteria, Settings
from balance_opt.poses.effort import least_effort_pose, least_effort_pose_at
from balance_opt.poses.problem import PoseResult, check_height, pose_problem
from balance_opt.poses.robust import robust_pose_result
from balance_opt.sim import strategies as _strategies
from balance_opt.sim.simulator import Simulator

__all__ = ["optimise_pose", "pose_bounds", "CRITERIA"]

CRITERIA = ("effort", "robust", "maximin")


def optimise_pose(model: Model, y_com: float, criterion: str = "effort", strategy: str | None = None, *,
                  starts: int = 16, seed: int = 0, refine: int = 2, opt_tol: float = 1e-3, sym_tol: float = 0.05,
                  fd_step: float = 5e-3,
                  settings: Settings | None = None, criteria: Criteria | None = None, max_iter: int = 25,
                  progress: Callable[[str], None] | None = None, scan: int = 0,
                  x_com: float | None = None, push=None, lqr=None) -> PoseResult:
    """The optimal standing pose at CoM height ``y_com`` [m] under ``criterion``; with ``x_com`` [m]
    (criterion ``effort`` only) the least-effort pose with its CoM at (x_com, y_com)
    (:func:`balance_opt.poses.effort.least_effort_pose_at`).

    ``effort`` needs no strategy; ``robust`` and ``maximin`` need one (a name or a user file, see
    :func:`balance_opt.sim.strategies.get`).
    ``starts`` seeded space-filling starts (``seed``); for the robust criteria a local search
    runs from the best ``refine`` of them (and from the best in p+ and in -p-), at most
    ``max_iter`` iterations each (see the module docstring for ``opt_tol``, ``fd_step`` and
    ``scan``, the number of poses of a dense scan whose best the result must match or beat).
    ``PoseResult.status`` is ``"Converged"`` where a local search that converged ended within
    2 ``fd_step`` of the returned pose, else why the nearest one stopped. ``push``
    (:class:`~balance_opt.options.Push`) and ``lqr`` (:class:`~balance_opt.options.LQRDesign`) set
    what a push is and the LQR weights of the robust
    criteria's bounds (default: the paper's; the least-effort pose depends on neither)."""
    if criterion not in CRITERIA:
        raise PoseError(f"unknown criterion {criterion!r}; choose one of {', '.join(CRITERIA)}")
    if not isinstance(starts, int) or starts < 1:
        raise PoseError(f"starts must be a whole number >= 1, got {starts!r}")
    if x_com is not None:
        if criterion != "effort":
            raise PoseError(f"x_com fixes the CoM x of the least-effort pose; criterion {criterion!r} takes none")
        return least_effort_pose_at(model, x_com, y_com, starts=starts, seed=seed)
    pose_problem(model)  # validates the limits
    check_height(model, y_com)
    if criterion == "effort":
        return least_effort_pose(model, float(y_com), starts=starts, seed=seed, progress=progress)
    if strategy is None:
        raise PoseError(f"criterion {criterion!r} needs a strategy: one of {', '.join(_strategies.names())}")
    try:
        strategy = _strategies.get(strategy).ref
    except StrategyError as exc:
        raise PoseError(str(exc)) from None
    if refine < 1:
        raise PoseError(f"refine must be >= 1, got {refine}")
    if not isinstance(scan, int) or scan < 0:
        raise PoseError(f"scan must be a whole number >= 0 (poses of the certificate's dense scan), got {scan!r}")
    return robust_pose_result(model, float(y_com), criterion, strategy, starts, seed, refine, opt_tol, sym_tol, fd_step,
                              settings, criteria, max_iter, progress, scan, push, lqr)


def pose_bounds(model: Model, q, strategies=None, tol: float = 0.01, settings: Settings | None = None,
                criteria: Criteria | None = None, locked: bool = False, push=None, lqr=None) -> dict[str, Bounds]:
    """Perturbation bounds of every strategy (default: every registered one) at pose q, by name
    (``push``, ``lqr``: what a push is and the LQR weights; default the paper's)."""
    strategies = _strategies.names() if strategies is None else strategies
    return {_strategies.get(s).name: bounds_of(Simulator(model, q, s, settings, criteria, locked=locked, push=push,
                                                         lqr=lqr), tol=tol) for s in strategies}
