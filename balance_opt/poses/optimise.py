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

from typing import Any, Callable

from balance_opt.bounds.result import Bounds
from balance_opt.bounds.search import bounds_of
from balance_opt.dynamics.model import Model
from balance_opt.errors import ControllerError, PoseError, StrategyError
from balance_opt.options import BoundSearch, Criteria, LQRDesign, PoseSearch, Push, Settings, build
from balance_opt.poses.effort import least_effort_pose, least_effort_pose_at
from balance_opt.poses.problem import PoseResult, check_height, pose_problem
from balance_opt.poses.robust import robust_pose_result
from balance_opt.sim import controllers as _controllers
from balance_opt.sim import strategies as _strategies
from balance_opt.sim.controllers import Controller
from balance_opt.sim.simulator import Simulator

__all__ = ["optimise_pose", "pose_bounds", "CRITERIA"]

CRITERIA = ("effort", "robust", "maximin")


def optimise_pose(model: Model, y_com: float, criterion: str = "effort", strategy: str | None = None,
                  search: PoseSearch | None = None, *, settings: Settings | None = None,
                  criteria: Criteria | None = None, progress: Callable[[str], None] | None = None,
                  x_com: float | None = None, push: Push | None = None, lqr: LQRDesign | None = None,
                  controller: "str | Controller | None" = None, **options: Any) -> PoseResult:
    """The optimal standing pose at CoM height ``y_com`` under ``criterion`` (the paper's Section IV-A).

    Every pose keeps its CoM at the height, the joint limits and linear constraints, and its CoM x inside
    the Region of Trust (Eq. 15's constraints).

    Parameters
    ----------
    model : Model
        The robot.
    y_com : float
        The CoM height [m] above the ankle, within the robot's reach.
    criterion : {"effort", "robust", "maximin"}
        See the module docstring. ``effort`` needs no strategy; ``robust`` and ``maximin`` need one.
    strategy : str, optional
        The strategy whose bounds the robust criteria use: a name or a user file (see
        :func:`balance_opt.sim.strategies.get`).
    search : PoseSearch, optional
        How: ``starts`` seeded space-filling starts (``seed``); for the robust criteria a local search
        runs from the best ``refine`` of them (and from the best in p+ and in -p-), at most
        ``max_iter`` iterations each (see the module docstring for ``opt_tol``, ``sym_tol``,
        ``fd_step`` and ``scan``, the number of poses of a dense scan whose best the result must match
        or beat). Default: ``PoseSearch()``.
    settings, criteria, push, lqr : optional
        The simulation options of the robust criteria's bounds (:class:`~balance_opt.options.Settings`,
        :class:`~balance_opt.options.Criteria`, :class:`~balance_opt.options.Push`,
        :class:`~balance_opt.options.LQRDesign`; default: the paper's). The least-effort pose depends on
        none of them.
    controller : str or Controller, optional
        The default law of the robust criteria's bounds (applied inside the RoT, adapted by the strategy
        outside it): a registered controller name (``lqr``, ``pd``, ``dcm``, ...), a user controller
        ``path/to/file.py:Name`` or a :class:`~balance_opt.sim.controllers.Controller` (see
        :func:`balance_opt.sim.controllers.get`); None: ``lqr``, the paper's. The least-effort pose does not
        depend on it.
    progress : callable, optional
        Called with one line of text per stage of a robust search.
    x_com : float, optional
        Criterion ``effort`` only: the least-effort pose with its CoM at (x_com, y_com) [m]
        (:func:`balance_opt.poses.effort.least_effort_pose_at`).
    **options
        Fields of :class:`~balance_opt.options.PoseSearch` replacing those of ``search``
        (``optimise_pose(model, 0.76, starts=8)``).

    Returns
    -------
    PoseResult
        ``status`` is ``"Converged"`` where a local search that converged ended within 2 ``fd_step``
        of the returned pose, else why the nearest one stopped.

    Raises
    ------
    balance_opt.errors.PoseError
        An unknown criterion, a missing strategy, an unknown controller, x_com with a robust criterion, a
        height out of reach.
    balance_opt.errors.OptionError
        A bad search option.

    Examples
    --------
    The least-effort pose of Atlas at 0.76 m (Eq. 15), by IPOPT from 4 seeded starts:

    >>> from balance_opt import Model, Robot, optimise_pose
    >>> model = Model(Robot.atlas())
    >>> pose = optimise_pose(model, 0.76, starts=4)
    >>> pose.q.round(3), pose.status  # [rad]
    (array([0.355, 1.247, 1.61 ]), 'Solve_Succeeded')
    >>> round(float(pose.com[1]), 6), round(float(pose.effort))  # [m], [N^2 m^2]
    (0.76, 26691)
    """
    search = build(PoseSearch, search, **options)
    if criterion not in CRITERIA:
        raise PoseError(f"unknown criterion {criterion!r}; choose one of {', '.join(CRITERIA)}")
    if x_com is not None:
        if criterion != "effort":
            raise PoseError(f"x_com fixes the CoM x of the least-effort pose; criterion {criterion!r} takes none")
        return least_effort_pose_at(model, x_com, y_com, starts=search.starts, seed=search.seed)
    pose_problem(model)  # validates the limits
    check_height(model, y_com)
    if criterion == "effort":
        return least_effort_pose(model, float(y_com), starts=search.starts, seed=search.seed, progress=progress)
    if strategy is None:
        raise PoseError(f"criterion {criterion!r} needs a strategy: one of {', '.join(_strategies.names())}")
    try:
        strategy = _strategies.get(strategy).ref
        law = _controllers.get(controller)
    except (StrategyError, ControllerError) as exc:
        raise PoseError(str(exc)) from None
    return robust_pose_result(model, float(y_com), criterion, strategy, search, settings=settings, criteria=criteria,
                              push=push, lqr=lqr, controller=None if controller is None else law,
                              progress=progress)


def pose_bounds(model: Model, q, strategies=None, search: BoundSearch | None = None, *,
                settings: Settings | None = None, criteria: Criteria | None = None, locked: bool = False,
                push: Push | None = None, lqr: LQRDesign | None = None,
                controller: "str | Controller | None" = None, **options: Any) -> dict[str, Bounds]:
    """Perturbation bounds of every strategy (default: every registered one) at pose q [rad], by name,
    searched as ``search`` (and ``options``, its fields: ``tol=...``) says (``push``, ``lqr``: what a
    push is and the LQR weights; default the paper's; ``controller``: the default law every strategy
    adapts, a name, a file reference or a Controller, None: ``lqr``)."""
    search = build(BoundSearch, search, **options)
    strategies = _strategies.names() if strategies is None else strategies
    return {_strategies.get(s).name: bounds_of(Simulator(model, q, s, settings, criteria, controller, locked=locked,
                                                         push=push, lqr=lqr), search) for s in strategies}
