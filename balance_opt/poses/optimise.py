"""Pose optimisation (the paper's Section IV-A): least effort by IPOPT multistart, robust poses
by a search on the height manifold.

Every pose problem at a CoM height ``y_des`` [m] shares the constraints of Eq. (15):
``y_com(q) = y_des``, the robot's joint limits ``lower <= q <= upper`` and linear
constraints ``coeffs . q >= min``, and the steady-state condition that the CoM x lies
inside the Region of Trust.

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

import dataclasses
import functools
import math
import time
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np
from scipy.stats import qmc

from balance_opt.bounds.search import Bounds, bounds_of
from balance_opt.dynamics.model import Model
from balance_opt.options import Criteria, Settings
from balance_opt.sim.simulator import Simulator
from balance_opt.sim import strategies as _strategies
from balance_opt.errors import SolverError

__all__ = ["PoseError", "LocalOptimum", "PoseResult", "optimise_pose", "reachable_heights", "feasible_poses",
           "pose_bounds", "CRITERIA"]

CRITERIA = ("effort", "robust", "maximin")
_IPOPT_QUIET = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}


class PoseError(SolverError):
    """A pose problem that cannot be posed or solved; the message says what to change."""


@dataclass(frozen=True)
class LocalOptimum:
    """One IPOPT solution: pose q [rad], CoM (x, y) [m], effort [N^2 m^2], solver status, iterations."""

    q: tuple[float, ...]
    com: tuple[float, float]
    effort: float
    status: str
    iterations: int
    objective: float


@dataclass(frozen=True)
class PoseResult:
    """The chosen pose and how it was found.

    ``bounds`` holds, for robust criteria, the bounds under ``strategy`` at the pose
    (bisected to ``opt_tol`` at the reference step); ``optima`` every distinct local optimum
    (best first; for the robust criteria the returned ``q`` is always ``optima[0]``, a local
    search's end point or the best pose evaluated; ``objective`` there is the search's merit);
    ``failed_starts`` the starts whose solve failed (effort: IPOPT's status; robust: the local
    searches that did not converge, and why); ``certificate`` (robust criteria with a scan) the
    dense scan's size, its best pose, bounds and score (min(p+, -p-) [kg m/s] for maximin;
    |p+ + p-| counted 0 within sym_tol and min(p+, -p-) for robust), the returned pose's score
    and the search's before the scan, the gaps in min(p+, -p-) (``gap`` of the returned pose,
    ``search_gap`` of the search alone; < 0: the scan found the better pose), whether the result
    matches or beats the scan (always, by construction) and whether the search itself beat it."""

    criterion: str
    strategy: str | None
    y_com: float
    q: np.ndarray
    com: tuple[float, float]
    effort: float
    status: str
    iterations: int
    optima: tuple[LocalOptimum, ...]
    failed_starts: tuple[str, ...]
    seconds: float
    bounds: Bounds | None = None
    evaluations: int = 0
    certificate: dict | None = None

    def to_dict(self) -> dict:
        return {
            "criterion": self.criterion, "strategy": self.strategy, "y_com": self.y_com, "q": list(map(float, self.q)),
            "com": list(self.com), "effort": self.effort, "status": self.status, "iterations": self.iterations,
            "optima": [o.__dict__ | {"q": list(o.q), "com": list(o.com)} for o in self.optima],
            "failed_starts": list(self.failed_starts), "seconds": self.seconds,
            "bounds": None if self.bounds is None else self.bounds.to_dict(), "evaluations": self.evaluations,
            "certificate": self.certificate,
        }


# ------------------------------------------------------------------ constraints
@dataclass(frozen=True)
class _Problem:
    """Symbolic pieces shared by every pose NLP of one model."""

    q: ca.SX
    com: ca.SX
    effort: ca.SX
    lin_A: np.ndarray
    lin_b: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    rot: tuple[float, float]


def _problem(model: Model) -> _Problem:
    robot = model.robot
    s = model.sym
    P = ca.DM(model.P)
    com = ca.substitute(s.com, s.P, P)
    phi = ca.substitute(s.Phi, s.P, P)
    A = np.array([c.coeffs for c in robot.constraints], dtype=float).reshape(-1, model.n)
    b = np.array([c.min for c in robot.constraints], dtype=float)
    lower, upper = np.array(robot.lower), np.array(robot.upper)
    if np.any(lower > upper):
        raise PoseError(f"joint limits contradict: lower {lower.tolist()} > upper {upper.tolist()}")
    return _Problem(s.q, com, ca.sumsqr(phi), A, b, lower, upper, robot.rot)


def _constraints(pb: _Problem, y_des, with_height: bool = True):
    """g(q) in pb.q and its bounds: [y_com - y_des = 0], [A q - b >= 0], [lo <= x_com <= hi]."""
    q, com = pb.q, pb.com
    g, lbg, ubg = [], [], []
    if with_height:
        g.append(com[1] - y_des)
        lbg.append(0.0)
        ubg.append(0.0)
    if pb.lin_A.size:
        g.append(ca.mtimes(ca.DM(pb.lin_A), q) - ca.DM(pb.lin_b))
        lbg += [0.0] * len(pb.lin_b)
        ubg += [math.inf] * len(pb.lin_b)
    g.append(com[0])
    lbg.append(pb.rot[0])
    ubg.append(pb.rot[1])
    return ca.vertcat(*g), lbg, ubg


def _violation(model: Model, pb: _Problem, q: np.ndarray, y_des: float) -> float:
    """Largest constraint violation of pose q [rad or m]."""
    x, y = model.com(q)
    v = [abs(y - y_des), *(pb.lower - q), *(q - pb.upper), pb.rot[0] - x, x - pb.rot[1]]
    if pb.lin_A.size:
        v += list(pb.lin_b - pb.lin_A @ q)
    return float(max(0.0, max(v)))


def _starts(lower: np.ndarray, upper: np.ndarray, count: int, seed: int) -> np.ndarray:
    """A seeded, space-filling (scrambled Sobol) set of points in the box [lower, upper] (an
    infinite bound taken as -pi or pi)."""
    if count < 1:
        raise PoseError(f"the number of starts must be >= 1, got {count}")
    lower = np.where(np.isfinite(lower), lower, -math.pi)
    upper = np.where(np.isfinite(upper), upper, math.pi)
    sampler = qmc.Sobol(d=len(lower), scramble=True, seed=seed)
    m = max(1, math.ceil(math.log2(count)))
    pts = sampler.random_base2(m)[:count]
    return lower + pts * (upper - lower)  # a coordinate with lower == upper stays fixed


def _status(solver) -> tuple[str, int]:
    st = solver.stats()
    return str(st.get("return_status", "unknown")), int(st.get("iter_count", -1))


_OK = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


# ------------------------------------------------------------------ reachability
def reachable_heights(model: Model, starts: int = 8, seed: int = 0) -> tuple[float, float]:
    """The lowest and highest CoM height [m] a pose within the limits (CoM x in the RoT) reaches."""
    return _reachable_of(model.robot, starts, seed)


@functools.lru_cache(maxsize=None)
def _reachable_of(robot, starts: int, seed: int) -> tuple[float, float]:
    """:func:`reachable_heights` of a robot (a frozen, hashable :class:`balance_opt.Robot`): a pure function, cached."""
    return _reachable(Model(robot), starts, seed)


def _reachable(model: Model, starts: int, seed: int) -> tuple[float, float]:
    pb = _problem(model)
    g, lbg, ubg = _constraints(pb, 0.0, with_height=False)
    out = []
    for sign in (+1, -1):
        solver = ca.nlpsol("reach", "ipopt", {"x": pb.q, "f": sign * pb.com[1], "g": g},
                           _IPOPT_QUIET)
        best = None
        for x0 in _starts(pb.lower, pb.upper, starts, seed):
            sol = solver(x0=x0, lbx=pb.lower, ubx=pb.upper, lbg=lbg, ubg=ubg)
            q = np.asarray(sol["x"]).ravel()
            if _status(solver)[0] in _OK and _violation(model, pb, q, model.com(q)[1]) < 1e-7:
                y = float(model.com(q)[1])
                best = y if best is None else (min(best, y) if sign > 0 else max(best, y))
        if best is None:
            raise PoseError("no pose satisfies the joint limits with the CoM x inside the Region of Trust; "
                            "check the robot's limits, constraints and rot")
        out.append(best)
    return out[0], out[1]


def _check_height(model: Model, y_des: float) -> None:
    if isinstance(y_des, bool) or not (isinstance(y_des, (int, float, np.integer, np.floating)) and math.isfinite(y_des)):
        raise PoseError(f"the CoM height must be a finite number of metres, got {y_des!r}")
    lo, hi = reachable_heights(model)
    if not lo - 1e-9 <= y_des <= hi + 1e-9:
        raise PoseError(f"no pose of {model.robot.name!r} has its CoM at y = {y_des:g} m within the limits; "
                        f"the reachable range is [{lo:.4f}, {hi:.4f}] m")


# ---------------------------------------------------------------- effort (Eq. 15)
def _distinct(optima: list[LocalOptimum], tol: float = 1e-5) -> list[LocalOptimum]:
    optima = sorted(optima, key=lambda o: o.objective)
    kept: list[LocalOptimum] = []
    for o in optima:
        if all(np.max(np.abs(np.subtract(o.q, k.q))) > tol for k in kept):
            kept.append(o)
    return kept


def _effort_pose(model: Model, y_des: float, starts: int, seed: int,
                 progress: Callable[[str], None] | None = None) -> PoseResult:
    t0 = time.perf_counter()
    pb = _problem(model)
    g, lbg, ubg = _constraints(pb, y_des)
    solver = ca.nlpsol("effort", "ipopt", {"x": pb.q, "f": pb.effort, "g": g},
                       _IPOPT_QUIET | {"ipopt.tol": 1e-12, "ipopt.constr_viol_tol": 1e-10})
    optima, failed = [], []
    for i, x0 in enumerate(_starts(pb.lower, pb.upper, starts, seed)):
        sol = solver(x0=x0, lbx=pb.lower, ubx=pb.upper, lbg=lbg, ubg=ubg)
        status, iters = _status(solver)
        q = np.asarray(sol["x"]).ravel()
        if status in _OK and _violation(model, pb, q, y_des) < 1e-8:
            optima.append(LocalOptimum(tuple(q), tuple(model.com(q)), float(model.effort(q)), status, iters,
                                       float(sol["f"])))
        else:
            failed.append(f"start {i} {np.round(x0, 4).tolist()}: {status}")
        if progress:
            progress(f"start {i + 1}/{starts}: {status}, {iters} iterations"
                     + (f", effort {float(sol['f']):.1f}" if status in _OK else ""))
    if not optima:
        raise PoseError(f"no start of {starts} reached a feasible least-effort pose at y = {y_des:g} m "
                        f"({'; '.join(failed[:3])}); try more starts")
    optima = _distinct(optima)
    best = optima[0]
    return PoseResult("effort", None, y_des, np.array(best.q), best.com, best.effort, best.status, best.iterations,
                      tuple(optima), tuple(failed), time.perf_counter() - t0)


# -------------------------------------------------------------- robust criteria
def feasible_poses(model: Model, y_des: float, count: int, seed: int = 0, margin: float = 0.05,
                   pin: tuple[int, float] | None = None) -> tuple[np.ndarray, list[str]]:
    """Poses at height y_des spread over the feasible set.

    Each seeded space-filling point (q_s, x_s) of the joint-limit box times the Region of
    Trust (shrunk by ``margin`` of its width at each edge) is projected to the nearest pose
    with ``y_com = y_des`` and ``x_com = x_s`` within the limits. ``pin = (j, value)`` holds
    joint j at ``value`` [rad] (e.g. on a limit: poses on that face of the feasible set) and
    drops the target x_s (the face is one dimension smaller: q_s alone spreads the poses).
    Returns the poses (k, n) and a line per projection that failed."""
    pb = _problem(model)
    if pin is not None:
        j, value = pin
        lower, upper = pb.lower.copy(), pb.upper.copy()
        lower[j] = upper[j] = value
        pb = dataclasses.replace(pb, lower=lower, upper=upper)
    g, lbg, ubg = _constraints(pb, y_des)
    target = ca.SX.sym("target", model.n + 1)
    g = ca.vertcat(g, pb.com[0] - target[-1])
    solver = ca.nlpsol("project", "ipopt",
                       {"x": pb.q, "p": target, "f": ca.sumsqr(pb.q - target[:-1]), "g": g},
                       _IPOPT_QUIET | {"ipopt.tol": 1e-10})
    lo, hi = pb.rot
    width = hi - lo
    poses, failed = [], []
    points = _starts(np.r_[pb.lower, lo + margin * width], np.r_[pb.upper, hi - margin * width], count, seed)
    free = [-math.inf, math.inf] if pin is not None else [0.0, 0.0]  # bounds of x_com - x_s
    for i, point in enumerate(points):
        sol = solver(x0=point[:-1], p=point, lbx=pb.lower, ubx=pb.upper, lbg=lbg + free[:1], ubg=ubg + free[1:])
        q = np.asarray(sol["x"]).ravel()
        status, _ = _status(solver)
        if status in _OK and _violation(model, pb, q, y_des) < 1e-8:
            poses.append(q)
        else:
            failed.append(f"projection of start {i} (x_com {point[-1]:.3f} m): {status}")
    return np.array(poses).reshape(-1, model.n), failed


def _to_height(model: Model, q: np.ndarray, y_des: float, iterations: int = 4) -> np.ndarray:
    """q moved to the height manifold y_com(q) = y_des by Gauss-Newton steps along grad y_com."""
    q = np.array(q, dtype=float)
    for _ in range(iterations):
        err = model.com(q)[1] - y_des
        if abs(err) < 1e-13:
            break
        grad = model.com_jacobian(q)[1]
        q -= err * grad / grad.dot(grad)
    return q


# ---------------------------------------------------------------------- public
def _returned_first(model: Model, optima: list[LocalOptimum], q: np.ndarray, objective: float
                    ) -> tuple[LocalOptimum, ...]:
    """The optima with the returned pose q first: the end point at q if there is one, else q as the
    best pose evaluated (a pose a search or the scan evaluated that beat every end point)."""
    same = [o for o in optima if np.max(np.abs(np.subtract(o.q, q))) <= 1e-12]
    first = same[0] if same else LocalOptimum(tuple(float(v) for v in q), tuple(model.com(q)), float(model.effort(q)),
                                              "best pose evaluated (not a search end point)", 0, float(objective))
    return (first, *[o for o in optima if o is not first])


def optimise_pose(model: Model, y_com: float, criterion: str = "effort", strategy: str | None = None, *,
                  starts: int = 16, seed: int = 0, refine: int = 2, opt_tol: float = 1e-3, sym_tol: float = 0.05,
                  fd_step: float = 5e-3,
                  settings: Settings | None = None, criteria: Criteria | None = None, max_iter: int = 25,
                  progress: Callable[[str], None] | None = None, scan: int = 0,
                  x_com: float | None = None, push=None, lqr=None) -> PoseResult:
    """The optimal standing pose at CoM height ``y_com`` [m] under ``criterion``; with ``x_com`` [m]
    (criterion ``effort`` only) the least-effort pose with its CoM at (x_com, y_com)
    (:func:`balance_opt.poses.effort_at.least_effort_pose_at`).

    ``effort`` needs no strategy; ``robust`` and ``maximin`` need one (a name or a user file, see :func:`balance_opt.sim.strategies.get`).
    ``starts`` seeded space-filling starts (``seed``); for the robust criteria a local search
    runs from the best ``refine`` of them (and from the best in p+ and in -p-), at most
    ``max_iter`` iterations each (see the module docstring for ``opt_tol``, ``fd_step`` and
    ``scan``, the number of poses of a dense scan whose best the result must match or beat).
    ``PoseResult.status`` is ``"Converged"`` where a local search that converged ended within
    2 ``fd_step`` of the returned pose, else why the nearest one stopped. ``push`` (:class:`~balance_opt.options.Push`) and ``lqr``
    (:class:`~balance_opt.options.LQRDesign`) set what a push is and the LQR weights of the robust
    criteria's bounds (default: the paper's; the least-effort pose depends on neither)."""
    if criterion not in CRITERIA:
        raise PoseError(f"unknown criterion {criterion!r}; choose one of {', '.join(CRITERIA)}")
    if not isinstance(starts, int) or starts < 1:
        raise PoseError(f"starts must be a whole number >= 1, got {starts!r}")
    if x_com is not None:
        if criterion != "effort":
            raise PoseError(f"x_com fixes the CoM x of the least-effort pose; criterion {criterion!r} takes none")
        from balance_opt.poses.effort_at import least_effort_pose_at

        return least_effort_pose_at(model, x_com, y_com, starts=starts, seed=seed)
    _problem(model)  # validates the limits
    _check_height(model, y_com)
    if criterion == "effort":
        return _effort_pose(model, float(y_com), starts, seed, progress)
    if strategy is None:
        raise PoseError(f"criterion {criterion!r} needs a strategy: one of {', '.join(_strategies.names())}")
    try:
        strategy = _strategies.get(strategy).ref
    except _strategies.StrategyError as exc:
        raise PoseError(str(exc)) from None
    if refine < 1:
        raise PoseError(f"refine must be >= 1, got {refine}")
    if not isinstance(scan, int) or scan < 0:
        raise PoseError(f"scan must be a whole number >= 0 (poses of the certificate's dense scan), got {scan!r}")
    from balance_opt.poses.robust import robust_pose_result

    return robust_pose_result(model, float(y_com), criterion, strategy, starts, seed, refine, opt_tol, sym_tol, fd_step,
                              settings, criteria, max_iter, progress, scan, push, lqr)


def pose_bounds(model: Model, q, strategies=None, tol: float = 0.01, settings: Settings | None = None,
                criteria: Criteria | None = None, locked: bool = False, push=None, lqr=None) -> dict[str, Bounds]:
    """Perturbation bounds of every strategy (default: every registered one) at pose q, by name
    (``push``, ``lqr``: what a push is and the LQR weights; default the paper's)."""
    strategies = _strategies.names() if strategies is None else strategies
    return {_strategies.get(s).name: bounds_of(Simulator(model, q, s, settings, criteria, locked=locked, push=push,
                                                         lqr=lqr), tol=tol) for s in strategies}
