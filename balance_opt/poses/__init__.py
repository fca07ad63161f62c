"""Pose optimisation (the paper's Section IV-A): the standing pose at a CoM height by a criterion.

Modules, lowest first (each imports only those above it):

* :mod:`~balance_opt.poses.problem`: the kernel shared by every pose problem: the IPOPT problem,
  its constraints and violation, the Sobol starts and the one multistart loop, the distinct local
  optima, the results (``PoseResult``, ``LocalOptimum``; failures raise ``balance_opt.errors.PoseError``),
  the reachable heights;
* :mod:`~balance_opt.poses.effort`: the least-effort pose (Eq. 15), at a height or at a CoM point;
* :mod:`~balance_opt.poses.manifold`: the height manifold: projections onto it, its dense scan, the
  feasible poses spread over it, and the trust-region search on two bounds;
* :mod:`~balance_opt.poses.robust`: the robust poses (criteria ``maximin`` and ``robust``);
* :mod:`~balance_opt.poses.optimise`: the dispatch, ``optimise_pose`` by criterion, and ``pose_bounds``.
"""
