"""Search on the height manifold: projections onto it, a dense scan of it, and a trust-region search.

At a fixed CoM height y_des the feasible poses form an (n-1)-dimensional manifold
``{q : y_com(q) = y_des, lower <= q <= upper, A q >= b, lo <= x_com(q) <= hi}`` (a surface for
Atlas's three joints). The perturbation bounds are piecewise smooth on it, with kinks where
min(p+, -p-) changes side or the failure mode changes, and optima can sit on a joint limit.

* :func:`project`: poses (batched) moved onto the height y_des by Gauss-Newton steps along
  grad y_com, clipped to the joint limits; a joint on a limit moves only inward (so a point
  beyond a limit lands on that face of the manifold). Returns the poses and which are feasible.
* :func:`manifold_scan`: seeded space-filling (scrambled Sobol) points (q_s, x_s) of the joint box
  times the RoT, each projected onto the height with its CoM x at x_s, and more on each face
  where a joint is held on a finite limit; the feasible ones.
* :func:`feasible_poses`: the same spread of poses by IPOPT: each point (q_s, x_s) projected to
  the nearest pose of the height with its CoM x at x_s (or on the face of one joint held at a
  value), and a line per projection that failed.
* :func:`trust_region_search`: a local search that handles the kinks of min(p+, -p-) by working on
  the two bounds themselves, each smooth where the other is not: forward-difference gradients of
  p+ and -p- along the manifold's tangent directions (one projected pose per direction: the
  bounds are bisected, so the step ``h`` must be large against their tolerance / |gradient|),
  then the linear program "maximise t with t <= f_i + g_i . d, |d_i| <= radius, the joint limits,
  the RoT and the linear constraints linearised" (and, for the robust criterion, the exact
  penalty of |p+ + p-| beyond sym_tol / 2,
  linearised) in a box trust region of the tangent coordinates; the step is projected back onto
  the manifold and taken if it raises the merit, else the radius halves. It *converges* when the
  radius falls below ``radius_min`` (no improving step within it, at that resolution: a
  stationary point of the maximin problem as far as the bounds' tolerance resolves it), else it
  stops at ``max_iter`` iterations, or where no difference step along a tangent direction stays
  feasible (down to h / 16), and says so.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import math
import threading
from dataclasses import dataclass
from typing import Any, Callable

import casadi as ca
import numpy as np

from balance_opt._util.interrupts import uninterrupted
from balance_opt.bounds.result import BoundPair
from balance_opt.dynamics.model import Model
from balance_opt.poses.problem import (
    ipopt_solver,
    multistart,
    pose_constraints,
    pose_problem,
    sobol_starts,
    violation,
)

__all__ = ["project", "feasible", "manifold_scan", "feasible_poses", "tangent_basis", "trust_region_search",
           "linear_program", "SearchEnd", "CONVERGED", "ITERATION_LIMIT", "STALLED"]

CONVERGED = "Converged"
ITERATION_LIMIT = "Maximum_Iterations_Exceeded"
STALLED = "Stopped_No_Feasible_Difference"  # every difference step along a direction left the feasible set
HEIGHT_TOL = 1e-11  # [m] a projected pose is on the height manifold within this
FEASIBLE_TOL = 1e-9  # [m or rad] the largest constraint violation of a feasible pose


def _gauss_newton_step(Q, err, G, lower, upper, fixed):
    """The least-norm step (B, n) that zeroes the linearised residuals err (B, k) with Jacobians
    G (B, k, n), moving no held joint and no joint on a limit outward (dropped, then recomputed)."""
    move = ~np.broadcast_to(fixed, Q.shape)
    for _ in range(3):
        Gm = G * move[:, None, :]
        gram = Gm @ np.swapaxes(Gm, 1, 2)
        if G.shape[1] == 1:  # the height alone (every search step): the 1 x 1 solve is a division
            step = -Gm[:, 0, :] * (err[:, 0] / (gram[:, 0, 0] + 1e-14))[:, None]
        else:
            gram += 1e-14 * np.eye(G.shape[1])
            step = -np.einsum("bkn,bk->bn", Gm, np.linalg.solve(gram, err[..., None])[..., 0])
        out = ((Q <= lower + 1e-12) & (step < 0)) | ((Q >= upper - 1e-12) & (step > 0))
        if not np.any(out & move):
            break
        move = move & ~out
    return step


def project(model, pb, Q, y_des: float, iterations: int = 12, fixed: np.ndarray | None = None,
            x_target: np.ndarray | None = None):
    """(poses (B, n), feasible (B,)): ``Q`` moved onto ``y_com = y_des`` (and, where given,
    ``x_com = x_target`` (B,)) within the joint limits (``fixed``: a mask of joints never
    moved); see the module docstring."""
    Q = np.clip(np.array(np.atleast_2d(Q), dtype=float), pb.lower, pb.upper)
    fixed = np.zeros(Q.shape[1], dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool)
    rows = [1] if x_target is None else [1, 0]
    target = np.full((len(Q), 1), y_des) if x_target is None else np.c_[np.full(len(Q), y_des), x_target]
    for _ in range(iterations):
        err = model.com(Q)[:, rows] - target
        if np.all(np.abs(err) < HEIGHT_TOL):
            break
        G = model.com_jacobian(Q)[:, rows, :]
        Q = np.clip(Q + _gauss_newton_step(Q, err, G, pb.lower, pb.upper, fixed), pb.lower, pb.upper)
    if x_target is not None:  # polish the height alone (an unreachable x target leaves a residual)
        return project(model, pb, Q, y_des, 6, fixed)
    return Q, feasible(model, pb, Q, y_des)


def feasible(model, pb, Q, y_des: float) -> np.ndarray:
    """Which poses (B, n) satisfy every constraint of the height manifold within FEASIBLE_TOL."""
    Q = np.atleast_2d(Q)
    com = model.com(Q)
    ok = np.abs(com[:, 1] - y_des) <= FEASIBLE_TOL
    ok &= np.all(Q >= pb.lower - FEASIBLE_TOL, axis=1) & np.all(Q <= pb.upper + FEASIBLE_TOL, axis=1)
    ok &= (com[:, 0] >= pb.rot[0] - FEASIBLE_TOL) & (com[:, 0] <= pb.rot[1] + FEASIBLE_TOL)
    if pb.lin_A.size:
        ok &= np.all(Q @ pb.lin_A.T - pb.lin_b >= -FEASIBLE_TOL, axis=1)
    return ok & np.all(np.isfinite(Q), axis=1)


_SCANS: "collections.OrderedDict[tuple, np.ndarray]" = collections.OrderedDict()  # manifold_scan's, newest last
_SCANS_KEPT = 32  # the scans kept per process (a robust search makes three; a suite's searches share a height's)
_SCANS_LOCK = threading.Lock()


def manifold_scan(model, pb, y_des: float, count: int, seed: int, face_count: int | None = None) -> np.ndarray:
    """Feasible poses (k, n) of the height manifold: ``count`` projected space-filling points and
    ``face_count`` (default max(6, count // 10)) on each face with a joint held on a finite limit.

    The scan is a function of the robot, the problem's limits and constraints, the height and the seeds alone:
    the last ``_SCANS_KEPT`` are kept (read-only), so the searches of other strategies at the same height in
    one process project no point again."""
    face_count = max(6, count // 10) if face_count is None else face_count
    key = (model.robot, pb.lower.tobytes(), pb.upper.tobytes(), tuple(pb.rot), pb.lin_A.tobytes(), pb.lin_b.tobytes(),
           float(y_des), int(count), int(seed), int(face_count))
    with _SCANS_LOCK:
        if key in _SCANS:
            _SCANS.move_to_end(key)
            return _SCANS[key]
    poses = _scan(model, pb, y_des, count, seed, face_count)
    poses.setflags(write=False)
    with _SCANS_LOCK:
        _SCANS[key] = poses
        while len(_SCANS) > _SCANS_KEPT:
            _SCANS.popitem(last=False)
    return poses


def _scan(model, pb, y_des: float, count: int, seed: int, face_count: int) -> np.ndarray:
    """:func:`manifold_scan` computed."""
    n = model.n
    lo, hi = pb.rot
    margin = 0.05 * (hi - lo)  # the CoM x targets: the RoT less 5 % of its width at each edge
    out = []
    if count > 0:
        pts = sobol_starts(np.r_[pb.lower, lo + margin], np.r_[pb.upper, hi - margin], count, seed)
        out.append(project(model, pb, pts[:, :n], y_des, x_target=pts[:, n]))
    for j in range(n):
        for k, limit in enumerate((pb.lower[j], pb.upper[j])):
            if not np.isfinite(limit) or face_count <= 0:
                continue
            pts = sobol_starts(np.r_[pb.lower, lo + margin], np.r_[pb.upper, hi - margin], face_count,
                               seed + 1 + 2 * j + k)
            pts[:, j] = limit
            out.append(project(model, pb, pts[:, :n], y_des, fixed=np.arange(n) == j, x_target=pts[:, n]))
    if not out:
        return np.zeros((0, n))
    poses = np.vstack([Q[ok] for Q, ok in out])
    _, first = np.unique(np.round(poses, 12), axis=0, return_index=True)
    return poses[np.sort(first)]  # distinct, in the order sampled


def feasible_poses(model: Model, y_des: float, count: int, seed: int = 0, margin: float = 0.05,
                   pin: tuple[int, float] | None = None) -> tuple[np.ndarray, list[str]]:
    """Poses at height ``y_des`` spread over the feasible set, by IPOPT projections.

    Each seeded space-filling point (q_s, x_s) of the joint-limit box times the Region of
    Trust (shrunk by ``margin`` of its width at each edge) is projected to the nearest pose
    with ``y_com = y_des`` and ``x_com = x_s`` within the limits.

    Parameters
    ----------
    model : Model
    y_des : float
        The CoM height [m].
    count, seed : int
        The number of points and their seed (:func:`balance_opt.poses.problem.sobol_starts`).
    margin : float
        The share of the RoT's width left out at each edge of the CoM x targets.
    pin : (int, float), optional
        ``(j, value)`` holds joint j at ``value`` [rad] (e.g. on a limit: poses on that face of the
        feasible set) and drops the target x_s (the face is one dimension smaller: q_s alone
        spreads the poses).

    Returns
    -------
    poses : array (k, n)
        The feasible projections [rad], k <= count.
    failed : list of str
        A line per projection that failed.
    """
    pb = pose_problem(model)
    if pin is not None:
        j, value = pin
        lower, upper = pb.lower.copy(), pb.upper.copy()
        lower[j] = upper[j] = value
        pb = dataclasses.replace(pb, lower=lower, upper=upper)
    g, lbg, ubg = pose_constraints(pb, y_des)
    target = ca.SX.sym("target", model.n + 1)
    g = ca.vertcat(g, pb.com[0] - target[-1])
    solver = ipopt_solver("project", {"x": pb.q, "p": target, "f": ca.sumsqr(pb.q - target[:-1]), "g": g},
                          {"ipopt.tol": 1e-10})
    lo, hi = pb.rot
    width = hi - lo
    points = sobol_starts(np.r_[pb.lower, lo + margin * width], np.r_[pb.upper, hi - margin * width], count, seed)
    free = [-math.inf, math.inf] if pin is not None else [0.0, 0.0]  # bounds of x_com - x_s
    poses, failed = [], []
    for s in multistart(solver, points[:, :-1], lambda q: violation(model, pb, q, y_des) < 1e-8,
                        lbx=pb.lower, ubx=pb.upper, lbg=lbg + free[:1], ubg=ubg + free[1:], params=points):
        if s.ok:
            poses.append(s.q)
        else:
            failed.append(f"projection of start {s.index} (x_com {points[s.index, -1]:.3f} m): {s.status}")
    return np.array(poses).reshape(-1, model.n), failed


def tangent_basis(model, q: np.ndarray) -> np.ndarray:
    """An orthonormal basis (n, n-1) of the tangent space of the height manifold at q
    (the null space of grad y_com)."""
    g = model.com_jacobian(np.asarray(q, dtype=float))[1]
    _, _, vt = np.linalg.svd(g[None, :])
    return vt[1:].T


@dataclass(frozen=True)
class SearchEnd:
    """Where a local search ended: pose q [rad], its merit [kg m/s], ``status`` (CONVERGED,
    ITERATION_LIMIT or STALLED), iterations, bound evaluations and the final trust-region radius [rad]."""

    q: np.ndarray
    merit: float
    status: str
    iterations: int
    evaluations: int
    step: float


# ------------------------------------------------------------ trust-region search on two bounds
def _gradients(bounds, model, pb, y_des, q, b, T, h):
    """Forward-difference gradients (m, 2) of f = (p+, -p-) in the tangent coordinates of T at q,
    from one projected pose per direction (the step actually taken after projection); None where a
    step leaves the feasible set both ways."""
    m = T.shape[1]
    D, F = [], []
    for k in range(m):
        for sign in (1.0, -1.0):
            Q, ok = project(model, pb, q[None, :] + sign * h * T[:, k][None, :], y_des)
            if ok[0] and np.max(np.abs(Q[0] - q)) > 0.1 * h:
                bk = BoundPair(*bounds(Q[0]))
                D.append((Q[0] - q) @ T)
                F.append(np.subtract(bk.magnitudes, BoundPair(*b).magnitudes))
                break
        else:
            return None, k
    G, *_ = np.linalg.lstsq(np.array(D), np.array(F), rcond=None)
    return G, m


def _lp_step(model, f, G, radius, q, T, pb, sym: float | None, penalty: float):
    """The step d (m,) maximising the linearised min(f1, f2) (minus ``penalty`` times the
    linearised |f1 - f2| beyond ``sym``, where given) in the box |d_i| <= radius within the joint
    limits, the RoT (CoM x, linearised) and the linear constraints, and its predicted merit."""
    m = T.shape[1]
    # variables (d, t, s): maximise t - penalty s
    c = np.r_[np.zeros(m), -1.0, penalty if sym is not None else 0.0]
    A = [np.r_[-G[:, 0], 1.0, 0.0], np.r_[-G[:, 1], 1.0, 0.0]]
    b = [f[0], f[1]]
    if sym is not None:
        ga = G[:, 0] - G[:, 1]
        a = f[0] - f[1]
        A += [np.r_[ga, 0.0, -1.0], np.r_[-ga, 0.0, -1.0]]
        b += [sym - a, sym + a]
    finite_lo, finite_hi = np.isfinite(pb.lower), np.isfinite(pb.upper)
    for j in range(len(q)):  # lower - q <= T d <= upper - q
        if finite_hi[j]:
            A.append(np.r_[T[j], 0.0, 0.0])
            b.append(pb.upper[j] - q[j])
        if finite_lo[j]:
            A.append(np.r_[-T[j], 0.0, 0.0])
            b.append(q[j] - pb.lower[j])
    x_com, jx = model.com(q)[0], model.com_jacobian(q)[0] @ T  # lo <= x_com + jx d <= hi
    A += [np.r_[jx, 0.0, 0.0], np.r_[-jx, 0.0, 0.0]]
    b += [pb.rot[1] - x_com, x_com - pb.rot[0]]
    if pb.lin_A.size:  # lin_A (q + T d) >= lin_b
        A += [np.r_[-row, 0.0, 0.0] for row in pb.lin_A @ T]
        b += list(pb.lin_A @ q - pb.lin_b)
    lower = np.r_[np.full(m, -radius), -np.inf, 0.0]
    upper = np.r_[np.full(m, radius), np.inf, np.inf]
    solved = linear_program(c, np.array(A), np.array(b), lower, upper)
    if solved is None:
        return np.zeros(m), -math.inf
    return solved[0][:m], -solved[1]


def linear_program(c, A, b, lower, upper) -> tuple[np.ndarray, float] | None:
    """The minimum of ``c . x`` subject to ``A x <= b`` and ``lower <= x <= upper`` (bounds may be infinite).

    HiGHS solves it, through CasADi's interface (one solver per shape of ``A``, kept), which costs about a
    third of a call of scipy's ``linprog`` with the same solver (the trust-region search solves one such
    program per iteration); scipy's ``linprog`` where CasADi has no HiGHS plugin.

    Parameters
    ----------
    c : array_like
        The cost, shape (k,).
    A, b : array_like
        The inequalities, shapes (r, k) and (r,).
    lower, upper : array_like
        The bounds of x, shape (k,) each (-inf / inf: none).

    Returns
    -------
    (ndarray, float) or None
        The minimiser x (k,) and the minimum; None where there is none (infeasible or unbounded). Where several
        minimisers exist, which one comes back may differ between the two routes.

    Raises
    ------
    ValueError
        A cost, matrix or right-hand side that is not finite, or a bound that is NaN.
    """
    c, A, b = (np.asarray(v, dtype=float) for v in (c, A, b))
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if not (np.isfinite(c).all() and np.isfinite(A).all() and np.isfinite(b).all()):
        raise ValueError("a linear program's cost, matrix and right-hand side must be finite")
    if np.isnan(lower).any() or np.isnan(upper).any():
        raise ValueError("a linear program's bounds must be numbers (-inf / inf: none)")
    if np.any(lower > upper):
        return None  # an empty box: infeasible
    solver = _lp_solver(*A.shape)
    if solver is None:
        from scipy.optimize import linprog

        box = [(None if lo == -math.inf else lo, None if hi == math.inf else hi) for lo, hi in zip(lower, upper)]
        res = linprog(c, A_ub=A, b_ub=b, bounds=box, method="highs")
        return (res.x, float(res.fun)) if res.status == 0 else None
    with _LP_LOCK:  # one solver per shape for the process: its call and its stats are not thread-safe
        try:  # (an interrupt that CasADi swallows is raised all the same)
            sol: Any = uninterrupted(solver, g=c, a=A, lba=-np.inf, uba=b, lbx=lower, ubx=upper)  # {name: DM}
        except RuntimeError:  # HiGHS failed outright
            return None
        if not solver.stats()["success"]:
            return None
    return sol["x"].full().ravel(), float(sol["cost"])


_LP_LOCK = threading.Lock()


@functools.lru_cache(maxsize=32)
def _lp_solver(rows: int, columns: int) -> ca.Function | None:
    """CasADi's HiGHS linear program of a dense rows x columns constraint matrix (None: no HiGHS plugin)."""
    if not ca.has_conic("highs"):
        return None
    shapes = {"a": ca.Sparsity.dense(rows, columns), "h": ca.Sparsity(columns, columns)}
    return ca.conic("linear_program", "highs", shapes, {"error_on_fail": False, "highs": {"output_flag": False}})


def trust_region_search(bounds: Callable[[np.ndarray], tuple[float, float]], merit: Callable, model, pb,
                        y_des: float, q0: np.ndarray, radius: float, radius_min: float, h: float, max_iter: int,
                        sym: float | None = None, penalty: float = 0.0, radius_max: float = 0.2) -> SearchEnd:
    """Maximise ``merit(p+, p-)`` on the height manifold from q0 by a trust-region method on the
    two bounds (returns a :class:`SearchEnd`): each iteration takes
    forward-difference gradients of p+ and -p- along the tangent directions (step ``h`` [rad]),
    solves the linear program of :func:`_lp_step` in the trust region (``radius`` [rad]) and
    projects the step onto the manifold; an improving step is taken (the radius doubles where
    the merit rose by at least half the predicted rise), else the radius halves and the same
    gradients are reused. Converged when the radius falls below ``radius_min``."""
    q = np.asarray(q0, dtype=float)
    b = bounds(q)
    value = merit(b)
    iterations = evaluations = 0
    G = None
    if model.n == 1:  # the height fixes the pose: nothing to search
        return SearchEnd(q, value, CONVERGED, 0, 0, radius)
    while radius >= radius_min and iterations < max_iter:
        iterations += 1
        T = tangent_basis(model, q)
        for shrink in (1, 4, 16):  # a difference step that leaves the feasible set both ways: shorter
            if G is None:
                G, used = _gradients(bounds, model, pb, y_des, q, b, T, h / shrink)
                evaluations += used
        if G is None:
            return SearchEnd(q, value, STALLED, iterations, evaluations, radius)
        d, predicted = _lp_step(model, BoundPair(*b).magnitudes, G, radius, q, T, pb, sym, penalty)
        Q, ok = project(model, pb, q[None, :] + (T @ d)[None, :], y_des)
        if not ok[0] or np.max(np.abs(Q[0] - q)) < 1e-9 or predicted <= value:
            radius /= 2
            continue
        b_new = bounds(Q[0])
        evaluations += 1
        gain = merit(b_new) - value
        if gain > 0:
            q, b, value, G = Q[0], b_new, value + gain, None
            if gain >= 0.5 * (predicted - (value - gain)):
                radius = min(2 * radius, radius_max)
        else:
            radius /= 2
    status = CONVERGED if radius < radius_min else ITERATION_LIMIT
    return SearchEnd(q, value, status, iterations, evaluations, radius)
