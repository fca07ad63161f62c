"""Pose optimisation (the paper's Section IV-A) with IPOPT and multistart.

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
  The search first maximises min(p+, -p-); where that optimum is symmetric it is
  also the robust optimum (no symmetric pose can have a larger min(p+, -p-)),
  otherwise IPOPT maximises p+ subject to ``|p+ + p-| <= sym_tol / 2`` from it.

The bounds come from bisection of simulations, so they are piecewise constant on
the scale of their tolerance. The robust criteria therefore use (i) bounds bisected
to ``opt_tol`` (default 1e-3 kg m/s, warm-started from the last evaluation), (ii)
forward differences with a step ``fd_step`` (default 5e-3 rad) that is large against
``opt_tol`` / |grad|, inside IPOPT with a limited-memory Hessian, and (iii) a
pre-scan: the candidate starts are evaluated first and IPOPT is run from the best
``refine`` of them. The best pose evaluated anywhere is returned.

With ``scan = N`` the robust criteria also evaluate a dense scan of the height manifold
(N seeded space-filling poses projected onto it, another seed than the starts', and
N / 10 more on each face where one joint sits on a limit) and
return a *certificate*: the best scan pose's score beside the returned pose's. The
returned pose is the best evaluated anywhere, so it matches or beats every scan pose;
the certificate says by how much the search improved on the scan.
"""

from __future__ import annotations

import contextlib

import dataclasses
import functools
import math
import time
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np
from scipy.stats import qmc

from .bounds import Bounds, bounds_of
from .control import ControlError
from .dynamics import Model
from .simulate import Criteria, Settings, Simulator
from . import strategies as _strategies
from .exceptions import SolverError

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
    (bisected to ``opt_tol``); ``optima`` every distinct local optimum (best first; for the robust
    criteria the returned ``q`` is always ``optima[0]``, an IPOPT end point or the best pose evaluated);
    ``failed_starts`` the starts whose solve failed, with IPOPT's status; ``certificate``
    (robust criteria with a scan) the dense scan's size, its best pose and score
    (min(p+, -p-) [kg m/s] for maximin; |p+ + p-| counted 0 within sym_tol and
    min(p+, -p-) for robust), the returned pose's score, whether it matches or beats the
    scan (always, by construction) and whether the search itself beat it (else the
    result is the scan's best pose)."""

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
    """A seeded, space-filling (scrambled Sobol) set of points in the box [lower, upper]."""
    if count < 1:
        raise PoseError(f"the number of starts must be >= 1, got {count}")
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


class _BoundsAt:
    """Memoised perturbation bounds at a pose (moved onto the height manifold first),
    warm-started from the previous evaluation."""

    def __init__(self, model, y_des, strategy, tol, settings, criteria):
        self.model, self.y_des, self.strategy, self.tol = model, y_des, strategy, tol
        self.settings, self.criteria = settings, criteria
        self.cache: dict[bytes, tuple[np.ndarray, tuple[float, float]]] = {}
        self.last: tuple[float, float] | None = None
        self.evaluations = 0

    def __call__(self, q: np.ndarray) -> tuple[float, float]:
        key = np.asarray(q, dtype=float).tobytes()
        if key not in self.cache:
            pose = _to_height(self.model, q, self.y_des)
            self.cache[key] = (pose, self._bounds(pose))
        return self.cache[key][1]

    def _bounds(self, q: np.ndarray) -> tuple[float, float]:
        self.evaluations += 1
        try:
            # the optimiser's iterates may lie a little outside the feasible set
            sim = Simulator(self.model, q, self.strategy, self.settings, self.criteria, allow_infeasible=True)
        except ControlError:
            return (0.0, 0.0)
        if self.last is None or min(self.last[0], -self.last[1]) <= 0:
            b = bounds_of(sim, tol=self.tol, check=False, limits=False)
        else:
            b = bounds_of(sim, tol=self.tol, guess=(self.last[0], -self.last[1]), spread=0.03, check=False,
                          limits=False)
        self.last = (b.p_plus, b.p_minus)
        return self.last


class _BoundsCallback(ca.Callback):
    """(p+, p-) of a pose as a CasADi function, with a forward-difference Jacobian."""

    def __init__(self, name: str, n: int, fn: _BoundsAt, fd_step: float):
        ca.Callback.__init__(self)
        self.n, self.fn, self.fd_step = n, fn, fd_step
        self._jac = None
        self.construct(name, {})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.n, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(2, 1)

    def eval(self, arg):
        with _interruptible(self.fn):
            return [ca.DM(self.fn(np.asarray(arg[0]).ravel()))]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _BoundsJacobian(name, self, opts)
        return self._jac


class _BoundsJacobian(ca.Callback):
    def __init__(self, name, parent: _BoundsCallback, opts):
        ca.Callback.__init__(self)
        self.parent = parent
        self.construct(name, opts)

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.parent.n, 1) if i == 0 else ca.Sparsity.dense(2, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(2, self.parent.n)

    def eval(self, arg):
        with _interruptible(self.parent.fn):
            q = np.asarray(arg[0]).ravel()
            f0 = np.array(self.parent.fn(q))
            J = np.zeros((2, self.parent.n))
            for j in range(self.parent.n):
                h = self.parent.fd_step
                dq = np.zeros_like(q)
                dq[j] = h
                J[:, j] = (np.array(self.parent.fn(q + dq)) - f0) / h
            return [ca.DM(J)]


@contextlib.contextmanager
def _remember_interrupts(fn):
    """While IPOPT runs: a SIGINT or SIGTERM whose handler raises KeyboardInterrupt also marks ``fn``
    as interrupted, so that the interrupt survives wherever CasADi swallows the exception (signals that
    are ignored or left to their default, as in pool workers, are not touched)."""
    import signal
    import threading

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            prev = signal.getsignal(signum)
            if callable(prev):
                def handler(num, frame, prev=prev):
                    fn.interrupted = True
                    prev(num, frame)
                    raise KeyboardInterrupt  # a handler that returned: still stop

                previous[signum] = prev
                signal.signal(signum, handler)
    try:
        yield
    finally:
        for signum, prev in previous.items():
            signal.signal(signum, prev)
    if getattr(fn, "interrupted", False):
        raise KeyboardInterrupt


@contextlib.contextmanager
def _interruptible(fn):
    """Inside an IPOPT callback: a Ctrl-C (or SIGTERM turned into KeyboardInterrupt) would be
    swallowed by CasADi as a failed evaluation and IPOPT would go on; remember it on ``fn`` (and
    fail every later evaluation at once) so that the solve ends and the caller re-raises it."""
    if getattr(fn, "interrupted", False):
        raise KeyboardInterrupt
    try:
        yield
    except KeyboardInterrupt:
        fn.interrupted = True
        raise


def _score(criterion: str, b: tuple[float, float], sym_tol: float) -> tuple:
    """Sort key (smaller is better) of a pose's bounds under a robust criterion: maximin
    ranks by min(p+, -p-); robust ranks by J, counting |p+ + p-| <= sym_tol as J = 0,
    then by min(p+, -p-)."""
    smaller = min(b[0], -b[1])
    if criterion == "maximin":
        return (-smaller,)
    asym = abs(b[0] + b[1])
    return (0.0 if asym <= sym_tol else asym, -smaller)


def _scan(model: Model, pb: "_Problem", y_des: float, fn: "_BoundsAt", count: int, seed: int, criterion: str,
          sym_tol: float) -> tuple[np.ndarray, tuple[float, float], int]:
    """Bounds at ``count`` space-filling poses of the height manifold and, on each face where
    a joint is on a (finite) limit, ``max(6, count // 10)`` more (optima sit on limits, which
    interior points never reach): the best feasible pose (as evaluated, i.e. moved onto the
    height by ``fn``), its bounds and the number of poses scanned."""
    poses = [feasible_poses(model, y_des, count, seed=seed)[0]]
    for j in range(model.n):
        for limit in (pb.lower[j], pb.upper[j]):
            if np.isfinite(limit):
                poses.append(feasible_poses(model, y_des, max(6, count // 10), seed=seed + 1 + j, pin=(j, limit))[0])
    poses = np.vstack(poses)
    for q in poses:
        fn(q)
    evaluated = [fn.cache[np.asarray(q, dtype=float).tobytes()] for q in poses]
    evaluated = [(q, b) for q, b in evaluated if _violation(model, pb, q, y_des) < 1e-9]
    if not evaluated:
        raise PoseError(f"the scan found no feasible pose at y = {y_des:g} m; try a larger scan")
    q, b = min(evaluated, key=lambda e: _score(criterion, e[1], sym_tol))
    return q, b, len(evaluated)


def _certificate(criterion: str, sym_tol: float, scan: tuple, q_best: np.ndarray, b_best) -> dict:
    q_scan, b_scan, count = scan
    s_scan, s_best = _score(criterion, b_scan, sym_tol), _score(criterion, b_best, sym_tol)
    return {"scan_poses": count, "scan_q": [float(v) for v in q_scan], "scan_bounds": [float(v) for v in b_scan],
            "scan_score": [float(v) for v in s_scan], "score": [float(v) for v in s_best],
            "matches_or_beats_scan": bool(s_best <= s_scan),
            "search_beats_scan": bool(s_best < s_scan)}  # False: the scan's best pose is the result


def _robust_pose(model: Model, y_des: float, criterion: str, strategy: str, starts: int, seed: int, refine: int,
                 opt_tol: float, sym_tol: float, fd_step: float, settings: Settings | None,
                 criteria: Criteria | None, max_iter: int, progress: Callable[[str], None] | None,
                 scan: int = 0) -> PoseResult:
    t0 = time.perf_counter()
    pb = _problem(model)
    fn = _BoundsAt(model, y_des, strategy, opt_tol, settings, criteria)
    effort0 = _effort_pose(model, y_des, max(4, starts // 2), seed)
    candidates, failed = feasible_poses(model, y_des, starts, seed)
    candidates = np.vstack([effort0.q[None, :], candidates])
    if progress:
        progress(f"pre-scan: bounds ({_strategies.get(strategy).label}) at {len(candidates)} feasible poses")
    scanned = []
    for k, q in enumerate(candidates):
        scanned.append((q, fn(q)))
        if progress:
            progress(f"pre-scan {k + 1}/{len(candidates)}: p+ {scanned[-1][1][0]:.2f}, p- {scanned[-1][1][1]:.2f} kg m/s")
    # IPOPT starts from the poses with the largest min(p+, -p-): the symmetric poses of the
    # robust criterion lie between the poses that do well in either direction.
    order = sorted(range(len(scanned)), key=lambda i: _score("maximin", scanned[i][1], sym_tol))

    cb = _BoundsCallback("bounds", model.n, fn, fd_step)
    x = ca.MX.sym("q", model.n)
    b = cb(x)
    g_base, lbg, ubg = _constraints(pb, y_des)
    g_fun = ca.Function("g", [pb.q], [g_base])
    opts = _IPOPT_QUIET | {
        "ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": max_iter, "ipopt.tol": 1e-4,
        "ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 3, "ipopt.constr_viol_tol": 1e-6,
    }
    t = ca.MX.sym("t")
    problems = {  # name: (solver, extra lbg, extra ubg)
        "maximin": (ca.nlpsol("maximin", "ipopt", {"x": ca.vertcat(x, t), "f": -t,
                                                    "g": ca.vertcat(g_fun(x), b[0] - t, -b[1] - t)}, opts),
                    [0.0, 0.0], [math.inf, math.inf]),
        "robust": (ca.nlpsol("robust", "ipopt", {"x": x, "f": -b[0], "g": ca.vertcat(g_fun(x), b[0] + b[1])}, opts),
                   [-sym_tol / 2], [sym_tol / 2]),
    }
    optima = []

    def run(kind: str, q0: np.ndarray, b0: tuple[float, float], label: str) -> None:
        solver, lbg_extra, ubg_extra = problems[kind]
        if progress:
            progress(f"IPOPT ({kind}) from {label} (p+ {b0[0]:.2f}, p- {b0[1]:.2f} kg m/s)")
        fn.last = b0
        if kind == "maximin":
            x0, lbx, ubx = np.r_[q0, min(b0[0], -b0[1])], np.r_[pb.lower, -math.inf], np.r_[pb.upper, math.inf]
        else:
            x0, lbx, ubx = q0, pb.lower, pb.upper
        try:
            with _remember_interrupts(fn):
                sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg + lbg_extra, ubg=ubg + ubg_extra)
        except RuntimeError as exc:  # a callback failure inside IPOPT
            if getattr(fn, "interrupted", False):
                raise KeyboardInterrupt from None  # an interrupted pose is never a result
            failed.append(f"IPOPT ({kind}) from {label}: {exc}")
            return
        if getattr(fn, "interrupted", False):
            raise KeyboardInterrupt
        status, iters = _status(solver)
        q = _to_height(model, np.asarray(sol["x"]).ravel()[: model.n], y_des)
        bq = fn(q)
        optima.append(LocalOptimum(tuple(q), tuple(model.com(q)), float(model.effort(q)), status, iters,
                                   float(_score(criterion, bq, sym_tol)[-1])))
        if status not in _OK:
            failed.append(f"IPOPT ({kind}) from {label}: {status} (the best pose it evaluated is kept)")

    # Both criteria first maximise min(p+, -p-). Where that optimum has symmetric bounds it
    # is also the robust optimum: no pose with J = 0 has a larger min(p+, -p-).
    for rank, i in enumerate(order[:refine]):
        run("maximin", *scanned[i], f"start {rank + 1}/{min(refine, len(order))}")
    if criterion == "robust":
        q_mm, b_mm = min(((q, bq) for q, bq in fn.cache.values() if _violation(model, pb, q, y_des) < 1e-9),
                         key=lambda e: _score("maximin", e[1], sym_tol))
        if abs(b_mm[0] + b_mm[1]) > sym_tol:
            # otherwise: max p+ on the symmetric set, from the maximin pose
            run("robust", q_mm, b_mm, "the maximin pose")
    dense = None
    if scan:
        if progress:
            progress(f"certificate: bounds at a dense scan of {scan} poses of the height manifold")
        dense = _scan(model, pb, y_des, fn, scan, seed + 7919, criterion, sym_tol)
    # Every pose IPOPT (and the scan) evaluated went through fn (moved onto the height
    # manifold): take the best one that satisfies all constraints.
    feasible = [(q, bq) for q, bq in fn.cache.values() if _violation(model, pb, q, y_des) < 1e-9]
    if not feasible:
        raise PoseError(f"no feasible pose evaluated at y = {y_des:g} m; try more starts")
    q_best, b_best = min(feasible, key=lambda e: _score(criterion, e[1], sym_tol))
    name = _strategies.get(strategy).name
    bounds = Bounds(name, b_best[0], b_best[1], opt_tol, 0)
    status = optima[0].status if optima else "pre-scan only"
    iters = sum(o.iterations for o in optima)
    return PoseResult(criterion, name, y_des, np.array(q_best), tuple(model.com(q_best)),
                      float(model.effort(q_best)), status, iters,
                      _returned_first(model, _distinct(optima, 1e-3), q_best, _score(criterion, b_best, sym_tol)[-1]),
                      tuple(failed),
                      time.perf_counter() - t0, bounds, fn.evaluations,
                      None if dense is None else _certificate(criterion, sym_tol, dense, q_best, b_best))


# ---------------------------------------------------------------------- public
def _returned_first(model: Model, optima: list[LocalOptimum], q: np.ndarray, objective: float
                    ) -> tuple[LocalOptimum, ...]:
    """The optima with the returned pose q first: the IPOPT end point at q if there is one, else q as the
    best pose evaluated (an iterate of IPOPT or a scan pose that beat every end point)."""
    same = [o for o in optima if np.max(np.abs(np.subtract(o.q, q))) <= 1e-12]
    first = same[0] if same else LocalOptimum(tuple(float(v) for v in q), tuple(model.com(q)), float(model.effort(q)),
                                              "best pose evaluated (not an IPOPT end point)", 0, float(objective))
    return (first, *[o for o in optima if o is not first])


def optimise_pose(model: Model, y_com: float, criterion: str = "effort", strategy: str | None = None, *,
                  starts: int = 16, seed: int = 0, refine: int = 2, opt_tol: float = 1e-3, sym_tol: float = 0.05,
                  fd_step: float = 5e-3,
                  settings: Settings | None = None, criteria: Criteria | None = None, max_iter: int = 25,
                  progress: Callable[[str], None] | None = None, scan: int = 0) -> PoseResult:
    """The optimal standing pose at CoM height ``y_com`` [m] under ``criterion``.

    ``effort`` needs no strategy; ``robust`` and ``maximin`` need one (a name or a user file, see :func:`balance_opt.strategies.get`).
    ``starts`` seeded space-filling starts (``seed``); for the robust criteria IPOPT
    refines the best ``refine`` of them (see the module docstring for ``opt_tol``, ``fd_step``
    and ``scan``, the number of poses of a dense scan whose best the result must match or beat)."""
    if criterion not in CRITERIA:
        raise PoseError(f"unknown criterion {criterion!r}; choose one of {', '.join(CRITERIA)}")
    if not isinstance(starts, int) or starts < 1:
        raise PoseError(f"starts must be a whole number >= 1, got {starts!r}")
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
    return _robust_pose(model, float(y_com), criterion, strategy, starts, seed, refine, opt_tol, sym_tol, fd_step,
                        settings, criteria, max_iter, progress, scan)


def pose_bounds(model: Model, q, strategies=None, tol: float = 0.01, settings: Settings | None = None,
                criteria: Criteria | None = None, locked: bool = False) -> dict[str, Bounds]:
    """Perturbation bounds of every strategy (default: every registered one) at pose q, by name."""
    strategies = _strategies.names() if strategies is None else strategies
    return {_strategies.get(s).name: bounds_of(Simulator(model, q, s, settings, criteria, locked=locked), tol=tol) for s in strategies}
