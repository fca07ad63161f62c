"""The search on Atlas's height manifold: projections land on it (checked with the independent
Newton-Euler CoM), and the trust-region search finds the maximin of two smooth functions of the
pose, with and without a symmetry band and on a joint limit, as SLSQP on the smooth
reformulation does from many starts."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

import newton_euler as ne
from balance_opt import Model, Robot
from balance_opt.poses.manifold import CONVERGED, manifold_scan, project, tangent_basis, trust_region_search
from balance_opt.poses.problem import pose_problem as _problem

ATLAS = Model(Robot.atlas())
PB = _problem(ATLAS)
CHAIN = ne.Chain.from_robot(ATLAS.robot)


def _ne_ok(q, y):
    """Feasible by the Newton-Euler chain: height, limits, CoM x in the RoT, linear constraints."""
    x_com, y_com = ne.com(CHAIN, q)
    lo, hi = ATLAS.robot.rot
    ok = abs(y_com - y) < 1e-9 and np.all(q >= PB.lower - 1e-12) and np.all(q <= PB.upper + 1e-12)
    ok = ok and lo - 1e-9 <= x_com <= hi + 1e-9
    return ok and (not PB.lin_A.size or np.all(PB.lin_A @ q - PB.lin_b >= -1e-9))


@pytest.mark.parametrize("y", [0.6, 0.76, 0.96])
def test_scanned_poses_are_feasible_by_newton_euler_and_cover_the_faces(y):
    poses = manifold_scan(ATLAS, PB, y, 64, seed=3)
    assert len(poses) >= 40
    assert all(_ne_ok(q, y) for q in poses)
    on_face = [j for j in range(3) if np.any(np.isclose(poses[:, j], PB.lower[j]) | np.isclose(poses[:, j], PB.upper[j]))]
    assert on_face  # joint-limit faces are sampled (the 0.96 m LQR optimum has the knee on its limit)


def test_a_kept_scan_is_the_scan_of_its_own_inputs():
    """Scans are kept per process: each of several inputs (height, count, seed, face count, a joint limit, a
    robot with a longer thigh and the same limits, an equal robot's model) gives its own poses in either order
    of calls, feasible for its own height and limits, none another's; computed again once it was dropped (after
    40 other scans) it is the same; a kept scan cannot be written to."""
    import dataclasses

    narrow = dataclasses.replace(PB, lower=PB.lower + np.array([0.0, 0.2, 0.0]))
    links = list(ATLAS.robot.links)
    links[1] = dataclasses.replace(links[1], length=links[1].length + 0.05)
    longer = Model(dataclasses.replace(ATLAS.robot, links=tuple(links)))
    assert np.array_equal(_problem(longer).lower, PB.lower) and np.array_equal(_problem(longer).upper, PB.upper)
    variants = [(ATLAS, PB, 0.76, 24, 5, None), (ATLAS, PB, 0.80, 24, 5, None), (ATLAS, PB, 0.76, 32, 5, None),
                (ATLAS, PB, 0.76, 24, 6, None), (ATLAS, PB, 0.76, 24, 5, 0), (ATLAS, narrow, 0.76, 24, 5, None),
                (longer, _problem(longer), 0.76, 24, 5, None), (Model(Robot.atlas()), _problem(ATLAS), 0.76, 24, 5, None)]
    first = [np.array(manifold_scan(*v)) for v in variants]
    again = [manifold_scan(*v) for v in reversed(variants)][::-1]
    for (model, pb, y, *_), a, b in zip(variants, first, again):
        assert np.array_equal(a, b) and len(a) > 10
        assert all(abs(model.com(q)[1] - y) < 1e-9 and np.all(q >= pb.lower - 1e-12) for q in a)
    chain = ne.Chain.from_robot(longer.robot)
    assert all(abs(ne.com(chain, q)[1] - 0.76) < 1e-9 for q in first[6])  # its own robot's height
    for i in range(1, len(variants) - 1):
        assert first[i].shape != first[0].shape or not np.array_equal(first[i], first[0]), variants[i][2:]
    for seed in range(100, 140):  # more scans than are kept: the first is dropped
        manifold_scan(ATLAS, PB, 0.7, 4, seed, 0)
    assert np.array_equal(manifold_scan(*variants[0]), first[0]) and np.array_equal(first[-1], first[0])
    with pytest.raises(ValueError):
        manifold_scan(*variants[0])[0, 0] = 1.0


def test_a_step_beyond_a_joint_limit_is_projected_inside_the_limits_or_onto_the_face():
    q = manifold_scan(ATLAS, PB, 0.96, 16, seed=1)[0]
    target = q.copy()
    target[1] = -0.3  # the knee beyond its lower limit 0
    Q, ok = project(ATLAS, PB, target[None, :], 0.96)
    assert ok[0] and 0.0 <= Q[0, 1] < q[1] and abs(ne.com(CHAIN, Q[0])[1] - 0.96) < 1e-9
    Q, ok = project(ATLAS, PB, target[None, :], 0.96, fixed=np.array([False, True, False]))
    assert ok[0] and Q[0, 1] == 0.0 and abs(ne.com(CHAIN, Q[0])[1] - 0.96) < 1e-9  # held on the face


def test_the_tangent_basis_is_orthonormal_and_keeps_the_height():
    q = manifold_scan(ATLAS, PB, 0.76, 8, seed=2)[0]
    T = tangent_basis(ATLAS, q)
    assert T.shape == (3, 2) and np.allclose(T.T @ T, np.eye(2))
    h = 1e-6
    for k in range(2):  # the height changes only to second order along a tangent direction
        dy = ne.com(CHAIN, q + h * T[:, k])[1] - ne.com(CHAIN, q)[1]
        assert abs(dy) < 1e-9


# --------------------------------------------------------------- synthetic bounds
A = np.array([0.62, 1.45, 1.25])  # two poses at y_CoM = 0.76 m with the CoM x near the middle of the RoT
C = np.array([0.75, 1.52, 0.92])


def _two(q):
    """(p+, p-) of a synthetic robot: p+ = 40 - 30 |q - A|^2, -p- = 36 - 30 |q - C|^2 [kg m/s]."""
    q = np.asarray(q)
    return 40 - 30 * np.sum((q - A) ** 2), -(36 - 30 * np.sum((q - C) ** 2))


def _slsqp(y, f, sym=None):
    """max t s.t. t <= f_i(q), y_com(q) = y, limits, RoT (and |f1 - f2| <= sym) from many starts."""
    best = None
    cons = [{"type": "eq", "fun": lambda z: ATLAS.com(z[:3])[1] - y},
            {"type": "ineq", "fun": lambda z: f(z[:3])[0] - z[3]},
            {"type": "ineq", "fun": lambda z: -f(z[:3])[1] - z[3]},
            {"type": "ineq", "fun": lambda z: ATLAS.com(z[:3])[0] - ATLAS.robot.rot[0]},
            {"type": "ineq", "fun": lambda z: ATLAS.robot.rot[1] - ATLAS.com(z[:3])[0]}]
    if sym is not None:
        cons += [{"type": "ineq", "fun": lambda z: sym - abs(f(z[:3])[0] + f(z[:3])[1])}]
    for q0 in manifold_scan(ATLAS, PB, y, 24, seed=11):
        b = f(q0)
        r = minimize(lambda z: -z[3], np.r_[q0, min(b[0], -b[1])], method="SLSQP", constraints=cons,
                     bounds=[*zip(PB.lower, PB.upper), (None, None)], options={"maxiter": 300, "ftol": 1e-12})
        if r.success and (best is None or -r.fun > best):
            best = -r.fun
    return best


def _search(f, y, sym=None):
    """As the robust search (balance_opt.poses.robust) does: the maximin search from the best of 16 scanned poses, then (with a
    symmetry band ``sym``) the penalised search from its end."""
    poses = manifold_scan(ATLAS, PB, y, 16, seed=0)
    smaller = lambda b: min(b[0], -b[1])  # noqa: E731
    q0 = max(poses, key=lambda q: smaller(f(q)))
    end = trust_region_search(f, smaller, ATLAS, PB, y, q0, 0.04, 1e-4, 1e-4, 200)
    if sym is None:
        return end
    merit = lambda b: smaller(b) - 4 * max(0.0, abs(b[0] + b[1]) - sym)  # noqa: E731
    return trust_region_search(f, merit, ATLAS, PB, y, end.q, 0.04, 1e-4, 1e-4, 200, sym=sym, penalty=4.0)


@pytest.mark.slow
@pytest.mark.parametrize("y", [0.76, 0.86])
def test_the_search_finds_the_maximin_of_two_smooth_bounds(y):
    end = _search(_two, y)
    ref = _slsqp(y, _two)
    assert end.status == CONVERGED and _ne_ok(end.q, y)
    assert end.merit == pytest.approx(ref, abs=2e-3)


def test_the_search_keeps_a_symmetry_band_when_the_maximin_is_not_symmetric():
    def f(q):  # -p- peaks below p+ there: the maximin optimum is not symmetric
        q = np.asarray(q)
        return 45 - 30 * np.sum((q - A) ** 2), -(30 - 10 * np.sum((q - C) ** 2))

    y, sym = 0.76, 0.025
    assert abs(sum(f(_search(f, y).q))) > 1.0  # the premise: the maximin optimum is not symmetric
    end = _search(f, y, sym)
    b = f(end.q)
    ref = _slsqp(y, f, sym)
    assert end.status == CONVERGED and _ne_ok(end.q, y)
    assert abs(b[0] + b[1]) <= sym + 1e-6
    assert min(b[0], -b[1]) == pytest.approx(ref, rel=2e-3)  # the band is curved: the last steps crawl


def test_the_search_reaches_an_optimum_on_a_joint_limit():
    def f(q):  # both bounds grow as the knee straightens: the optimum has the knee on its limit 0
        v = 20 - 8 * q[1] - 3 * (q[2] - 0.3) ** 2
        return v, -v

    end = _search(f, 0.90)
    assert end.status == CONVERGED and _ne_ok(end.q, 0.90)
    assert end.q[1] == pytest.approx(0.0, abs=1e-9)
    assert end.merit == pytest.approx(_slsqp(0.90, f), abs=2e-3)


def test_an_iteration_limit_is_reported_as_such():
    end = trust_region_search(_two, lambda b: min(b[0], -b[1]), ATLAS, PB, 0.76,
                              manifold_scan(ATLAS, PB, 0.76, 4, seed=0)[0], 0.04, 1e-6, 1e-4, 2)
    assert end.status == "Maximum_Iterations_Exceeded" and end.iterations == 2


@pytest.mark.parametrize("through", ["casadi", "scipy"])
def test_the_linear_program_of_a_search_step_is_scipys(through, monkeypatch):
    """``linear_program`` (HiGHS through CasADi, or scipy's where CasADi has no HiGHS plugin) against scipy's
    ``linprog`` on 400 random programs of the search step's sizes (2-8 variables, 1-20 inequalities, some
    bounds infinite): the same verdict (an optimum or none) on each, the same minimum, and a minimiser that
    satisfies every constraint."""
    from scipy.optimize import linprog

    from balance_opt.poses import manifold
    from balance_opt.poses.manifold import linear_program

    if through == "scipy":
        monkeypatch.setattr(manifold, "_lp_solver", lambda rows, columns: None)

    rng = np.random.default_rng(11)
    solved = 0
    for _ in range(400):
        k, r = int(rng.integers(2, 9)), int(rng.integers(1, 21))
        c, A, b = rng.normal(size=k), rng.normal(size=(r, k)), rng.uniform(-0.2, 1.0, r)
        lower = np.where(rng.random(k) < 0.7, -rng.uniform(0.01, 1.0, k), -np.inf)
        upper = np.where(rng.random(k) < 0.7, rng.uniform(0.01, 1.0, k), np.inf)
        box = [(None if lo == -np.inf else lo, None if hi == np.inf else hi) for lo, hi in zip(lower, upper)]
        ref = linprog(c, A_ub=A, b_ub=b, bounds=box, method="highs")
        got = linear_program(c, A, b, lower, upper)
        assert (got is not None) == (ref.status == 0)
        if got is not None:
            solved += 1
            x, value = got
            assert value == pytest.approx(ref.fun, rel=1e-9, abs=1e-9)
            assert value == pytest.approx(c @ x, rel=1e-9, abs=1e-9)
            assert np.all(A @ x <= b + 1e-7) and np.all(x >= lower - 1e-9) and np.all(x <= upper + 1e-9)
    assert solved >= 100  # most have an optimum; the others are infeasible or unbounded


def test_a_linear_program_refuses_numbers_that_are_not_finite_and_reports_an_empty_box():
    from balance_opt.poses.manifold import linear_program

    c, A, b = np.array([1.0, -1.0]), np.array([[1.0, 1.0]]), np.array([1.0])
    with pytest.raises(ValueError, match="finite"):
        linear_program(c, np.array([[np.nan, 1.0]]), b, [-1, -1], [1, 1])
    with pytest.raises(ValueError, match="finite"):
        linear_program(c, A, np.array([np.inf]), [-1, -1], [1, 1])
    assert linear_program(c, A, b, [0.5, -1], [0.2, 1]) is None  # lower > upper: no feasible point
    x, value = linear_program(c, A, b, [-1, -1], [1, 1])
    assert value == pytest.approx(-2.0) and np.allclose(x, [-1.0, 1.0])


def test_linear_programs_solved_from_two_threads_get_their_own_answers():
    """The solver of a shape is shared by the process: two threads alternating feasible and infeasible
    programs of one shape each get the verdict and optimum of their own program."""
    import threading

    from balance_opt.poses.manifold import linear_program

    c = np.array([1.0, 1.0])
    A = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 1.0]])
    feasible_b, infeasible_b = np.array([0.0, 0.0, 1.0]), np.array([-2.0, -2.0, 1.0])  # x >= 2 and x1 + x2 <= 1
    box = ([-5.0, -5.0], [5.0, 5.0])
    wrong: list[str] = []

    def solve(b, expect_optimum):
        for _ in range(300):
            got = linear_program(c, A, b, *box)
            if (got is not None) != expect_optimum or (got is not None and abs(got[1]) > 1e-9):
                wrong.append(f"b={b.tolist()}: {got}")
                return

    threads = [threading.Thread(target=solve, args=(feasible_b, True)),
               threading.Thread(target=solve, args=(infeasible_b, False))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not wrong, wrong[:3]
