"""An exact small QP solver written out as a CasADi SX expression, for laws compiled into the rollout.

The problem is a *least-distance* QP in a metric ``G`` (symmetric positive definite, n x n)::

    minimise    1/2 (x - x_u)^T G (x - x_u)
    subject to  C x <= d                       (m rows)

``x_u`` is the unconstrained minimiser. The balance QP of :class:`balance_opt.sim.controllers.BalanceQP`
has this form with ``x = tau`` [N m] (its joint-acceleration cost is a quadratic in tau through the exact
dynamics, ``ddq = M^-1 (tau - H - Phi)``), and its rows are few: the CoP in the Region of Trust (2), the
vertical ground reaction ``f_y >= f_min`` (1), optionally friction (2) and a torque box (2n).

Why not a QP plugin. CasADi 3.8's ``qpsol``/``conic`` solvers (``qrqp``, ``qpoases``, ...) can be called on
SX arguments (the call becomes one opaque node of the graph) and code-generated, but such a node is an
iterative solver with its own failure modes and printing, is opaque to ``cse`` and to the SX algebra of the
rest of the rollout, and costs a general sparse factorisation per call at each of the four RK4 stages.
The problem here is tiny and its structure known, so it is solved exactly in closed form instead.

Method: enumeration of candidate active sets (the "exhaustive" active-set method; Nocedal & Wright,
*Numerical Optimization*, 2nd ed., 2006, Sec. 16.5, Theorem 16.4 and the KKT conditions (16.37)). For a
strictly convex QP the minimiser ``x*`` is unique, and its multipliers can be chosen supported on a set
``S`` of *linearly independent* active rows (Caratheodory), so ``|S| <= n``. The rows come in *groups* whose
members cannot be active together at a feasible point (the toe and heel CoP rows when ``f_y > 0``, the two
friction rows, the two sides of a torque bound), so ``S`` takes at most one row per group. Every such ``S``
is enumerated (a depth-first walk over the groups, at most ``max_active`` rows), and for each the
equality-constrained QP ``C_S x = d_S`` is solved in closed form::

    lambda_S = (C_S G^-1 C_S^T)^-1 (C_S x_u - d_S),      x_S = x_u - G^-1 C_S^T lambda_S,

its cost over the unconstrained one ``1/2 (x_S - x_u)^T G (x_S - x_u) = 1/2 lambda_S^T (C_S x_u - d_S)``.
The Cholesky factor of the Gram matrix ``C_S G^-1 C_S^T`` is grown one row at a time along the walk (the
bordered Cholesky step, as stable as Cholesky itself), so a candidate costs O(s^2 + m n) operations (s the
rows of ``S``). A candidate that is primal feasible (``C x_S <= d``) and dual feasible (``lambda_S >= 0``)
satisfies the KKT conditions of the convex QP, so ``x_S = x*``: the enumeration is exact, not an
approximation (the tolerances below only absorb round-off). The selection, by ``casadi.if_else``, is

1. among the KKT candidates, the least cost (in exact arithmetic all of them are ``x*``);
2. else (round-off at a degenerate vertex) among the primal-feasible candidates, the least cost;
3. else (the QP is infeasible) the candidate of the least largest row violation.

Rows are normalised to unit length (``|C_j| = 1``), so a row's residual is a distance in x units; the
primal tolerance is ``rtol (1 + |x_u|_inf + |d|_inf)``, and a multiplier counts as >= 0 when it is above
``-rtol max_j |lambda_j|``. Each candidate takes one step of iterative refinement on its active rows (their
residual recomputed from ``x_S``), which keeps its rows' residuals at round-off also where ``G`` is
ill-conditioned (light distal links: cond(G) up to 1e8 on the random robots of the tests). Linearly
dependent candidate rows give an infinite or NaN candidate, which fails every test and is never selected.

The number of candidates is ``sum_{k <= max_active}`` (sum over k groups of the product of their sizes):
6 for the balance QP's default rows (CoP pair, f_y) at n >= 2, 18 with friction; with a torque box 98
(182 with friction) at n = 3 and 1138 (2550) at n = 5. The expression, and the compiled rollout, grow with
it.

References: J. Nocedal, S. J. Wright, *Numerical Optimization*, Springer 2006, Ch. 16 (equality-constrained
QPs by the KKT system, Sec. 16.1; active sets, Sec. 16.5). D. Goldfarb, A. Idnani, "A numerically stable dual
method for solving strictly convex quadratic programs", Math. Programming 27, 1983 (the same optimality test
of a candidate active set).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import casadi as ca

__all__ = ["QPSolution", "least_distance", "candidate_sets", "RTOL"]

RTOL = 1e-9  # [-] round-off tolerance of the feasibility tests, relative to 1 + |x_u| + |d|


@dataclass(frozen=True)
class QPSolution:
    """The exact solution of a least-distance QP (:func:`least_distance`), as CasADi SX expressions.

    Parameters
    ----------
    x : casadi.SX
        The minimiser, n x 1 (in the units of ``x_u``).
    multipliers : casadi.SX
        The KKT multipliers of the rows as given (not normalised), m x 1, >= 0, zero for inactive rows:
        ``G (x - x_u) + C^T multipliers = 0``.
    cost : casadi.SX
        ``1/2 (x - x_u)^T G (x - x_u)``, >= 0 (in the units of ``x_u`` squared times G's).
    feasible : casadi.SX
        1 where a candidate satisfied every row to the tolerance, 0 where the QP has no feasible point (then
        ``x`` is the candidate of the least largest row violation).
    violation : casadi.SX
        The largest row violation of ``x``, ``max_j (C_j x - d_j) / |C_j|`` clipped at 0 (in x units).
    """

    x: ca.SX
    multipliers: ca.SX
    cost: ca.SX
    feasible: ca.SX
    violation: ca.SX


def candidate_sets(groups: Sequence[Sequence[int]], max_active: int) -> list[tuple[int, ...]]:
    """Every candidate active set: at most one row per group, at most ``max_active`` rows, in walk order.

    Parameters
    ----------
    groups : sequence of sequence of int
        Row indices, each group's rows mutually exclusive (at most one of them active); every row in one group.
    max_active : int
        The most rows in a candidate (the number of unknowns n: independent active rows are at most n).

    Returns
    -------
    list of tuple of int
        The candidates (the empty set first), each sorted in group order.

    Examples
    --------
    The balance QP's default rows, toe and heel CoP (0, 1) and f_y (2), for 3 joints:

    >>> from balance_opt.sim.qp import candidate_sets
    >>> candidate_sets([(0, 1), (2,)], 3)
    [(), (2,), (0,), (0, 2), (1,), (1, 2)]
    """
    out: list[tuple[int, ...]] = []

    def walk(g: int, chosen: tuple[int, ...]) -> None:
        if g == len(groups):
            out.append(chosen)
            return
        walk(g + 1, chosen)
        if len(chosen) < max_active:
            for j in groups[g]:
                walk(g + 1, chosen + (j,))

    walk(0, ())
    return out


def _cholesky_solve(L: ca.SX, b: ca.SX) -> ca.SX:
    """``(L L^T)^-1 b`` for a structurally lower-triangular L (casadi's solve substitutes forward, then back)."""
    return ca.solve(L.T, ca.solve(L, b))


def _better(cls_a, key_a, cls_b, key_b):
    """Whether (cls_a, key_a) comes before (cls_b, key_b) lexicographically."""
    return ca.logic_or(cls_a < cls_b, ca.logic_and(cls_a == cls_b, key_a < key_b))


def least_distance(x_u: ca.SX, C: ca.SX, d: ca.SX, G_inv: ca.SX, groups: Sequence[Sequence[int]],
                   max_active: int | None = None, rtol: float = RTOL) -> QPSolution:
    """The exact minimiser of ``1/2 (x - x_u)^T G (x - x_u)`` subject to ``C x <= d``, as an SX expression.

    See the module docstring for the method (enumeration of the candidate active sets, each solved in closed
    form from its KKT system, the KKT point selected by ``casadi.if_else``) and why it is exact.

    Parameters
    ----------
    x_u : casadi.SX
        The unconstrained minimiser, n x 1.
    C : casadi.SX
        The constraint rows, m x n; no row zero.
    d : casadi.SX
        The right-hand sides, m x 1.
    G_inv : casadi.SX
        The inverse metric ``G^-1``, n x n, symmetric positive definite.
    groups : sequence of sequence of int
        A partition of the rows ``0..m-1`` into groups of rows that cannot be active together at a feasible
        point (e.g. the two sides of a two-sided bound); a row of its own is a group of one.
    max_active : int, optional
        The most active rows considered (default n, the most that are linearly independent).
    rtol : float
        The round-off tolerance of the feasibility tests [-], relative to ``1 + |x_u|_inf + |d|_inf``
        (rows normalised); default :data:`RTOL`.

    Returns
    -------
    QPSolution
        The minimiser, its multipliers and cost, whether the QP is feasible, and the violation.

    Raises
    ------
    ValueError
        Shapes that do not match, or groups that are not a partition of the rows.

    Examples
    --------
    The point of the half plane ``x_1 + x_2 <= 1`` nearest to (1, 1), and the same with ``x_1 <= 0.2``:

    >>> import casadi as ca
    >>> from balance_opt.sim.qp import least_distance
    >>> C, d = ca.DM([[1, 1], [1, 0]]), ca.DM([1, 0.2])
    >>> sol = least_distance(ca.DM([1, 1]), C[0, :], d[0], ca.DM.eye(2), [(0,)])
    >>> ca.evalf(sol.x).full().ravel().round(12).tolist()
    [0.5, 0.5]
    >>> sol = least_distance(ca.DM([1, 1]), C, d, ca.DM.eye(2), [(0,), (1,)])
    >>> ca.evalf(sol.x).full().ravel().round(12).tolist()
    [0.2, 0.8]
    """
    x_u, C, d, G_inv = ca.SX(x_u), ca.SX(C), ca.SX(d), ca.SX(G_inv)
    n, m = x_u.shape[0], C.shape[0]
    if x_u.shape != (n, 1) or C.shape != (m, n) or d.shape != (m, 1) or G_inv.shape != (n, n):
        raise ValueError(f"least_distance: x_u {x_u.shape}, C {C.shape}, d {d.shape}, G_inv {G_inv.shape} do not "
                         f"match (want (n, 1), (m, n), (m, 1), (n, n))")
    flat = sorted(j for g in groups for j in g)
    if flat != list(range(m)):
        raise ValueError(f"least_distance: groups {list(map(list, groups))} must partition the rows 0..{m - 1}")
    max_active = n if max_active is None else min(int(max_active), n)

    # normalised rows: residuals are distances in x units
    norms = ca.sqrt(ca.sum2(C * C))
    Cn, dn = C / ca.repmat(norms, 1, n), d / norms
    Y = ca.mtimes(G_inv, Cn.T)  # G^-1 C^T, n x m
    S = ca.mtimes(Cn, Y)  # the Gram matrix C G^-1 C^T, m x m
    r = ca.mtimes(Cn, x_u) - dn  # the rows' residuals at x_u (> 0: violated)
    scale = 1 + ca.mmax(ca.fabs(x_u)) + (ca.mmax(ca.fabs(dn)) if m else 0)
    tol = rtol * scale

    best = {"x": x_u, "lam": ca.SX.zeros(m, 1), "cls": ca.SX(3), "key": ca.SX(ca.inf), "viol": ca.SX(ca.inf),
            "cost": ca.SX(0)}

    def consider(chosen: tuple[int, ...], L: ca.SX) -> None:
        k = len(chosen)
        if k:
            idx = list(chosen)
            lam = _cholesky_solve(L, r[idx])  # k x 1
            x = x_u - ca.mtimes(Y[:, idx], lam)
            # one step of iterative refinement on the active rows' residual (computed from x itself)
            fix = _cholesky_solve(L, ca.mtimes(Cn[idx, :], x) - dn[idx])
            lam, x = lam + fix, x - ca.mtimes(Y[:, idx], fix)
            resid = ca.mtimes(Cn, x) - dn  # C x - d, m x 1
            cost = 0.5 * ca.dot(lam, r[idx])
            dual = ca.mmin(lam) >= -rtol * ca.mmax(ca.fabs(lam))
            lam_full = ca.SX.zeros(m, 1)
            lam_full[idx] = lam
        else:
            x, resid, cost, dual, lam_full = x_u, r, ca.SX(0), ca.SX(1), ca.SX.zeros(m, 1)
        viol = ca.fmax(ca.mmax(resid), 0) if m else ca.SX(0)
        finite = ca.logic_and(viol == viol, cost == cost)  # NaN (dependent rows) fails
        finite = ca.logic_and(finite, ca.logic_and(ca.fabs(cost) < ca.inf, viol < ca.inf))
        primal = ca.logic_and(finite, viol <= tol)
        kkt = ca.logic_and(primal, dual)
        cls = ca.if_else(kkt, 0, ca.if_else(primal, 1, ca.if_else(finite, 2, 3)))
        key = ca.if_else(cls == 2, viol, ca.if_else(cls == 3, ca.inf, cost))
        take = _better(cls, key, best["cls"], best["key"])
        for name, value in (("x", x), ("lam", lam_full), ("viol", viol), ("cost", cost)):
            best[name] = ca.if_else(take, value, best[name])
        best["cls"] = ca.if_else(take, cls, best["cls"])
        best["key"] = ca.if_else(take, key, best["key"])

    # depth-first over the groups, growing the Cholesky factor L (L L^T = S_SS) by one row per added row:
    # [[A, b], [b^T, c]] = [[L, 0], [l^T, t]] [[L^T, l], [0, t]] with L l = b, t = sqrt(c - l^T l) (as stable as
    # Cholesky itself; t is NaN or 0 for a row dependent on the others, and such a candidate is never selected)
    def walk(g: int, chosen: tuple[int, ...], L: ca.SX) -> None:
        if g == len(groups):
            consider(chosen, L)
            return
        walk(g + 1, chosen, L)
        if len(chosen) >= max_active:
            return
        for j in groups[g]:
            if chosen:
                low = ca.solve(L, S[list(chosen), j])  # forward substitution (L is lower triangular)
                t = ca.sqrt(S[j, j] - ca.dot(low, low))
                grown = ca.vertcat(ca.horzcat(L, ca.SX(len(chosen), 1)), ca.horzcat(low.T, t))
            else:
                grown = ca.sqrt(S[j, j])
            walk(g + 1, chosen + (j,), grown)

    walk(0, (), ca.SX.zeros(0, 0))
    lam_rows = best["lam"] / norms if m else best["lam"]  # multipliers of the rows as given
    return QPSolution(x=best["x"], multipliers=lam_rows, cost=best["cost"], feasible=best["cls"] <= 1,
                      violation=best["viol"])
