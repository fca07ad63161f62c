"""Pose optimisation (balance_opt.poses.optimise, the paper's Section IV-A) against independent routes:
the KKT conditions of Eq. (15) computed here from a plain-numpy Newton-Euler chain, a scipy
SLSQP multistart, poses worked by hand for one- and two-link robots, a dense scan of the
feasible curve of a two-link robot, and a dense sample of feasible poses for the robust
criteria."""

from __future__ import annotations

import math
import re

import newton_euler as ne
import numpy as np
import pytest
from scipy.optimize import minimize

from balance_opt import LinearConstraint, Link, Model, Robot, RobotError
from balance_opt.bounds.search import perturbation_bounds
from balance_opt.errors import OptionError, PoseError
from balance_opt.options import PoseSearch
from balance_opt.poses.manifold import feasible_poses
from balance_opt.poses.optimise import optimise_pose
from balance_opt.poses.problem import reachable_heights

ATLAS = Robot.atlas()
ATLAS_HEIGHTS = (0.56, 0.66, 0.76, 0.86, 0.96)
FEAS_TOL = 1e-8  # [rad, m] the constraint tolerance every returned pose must meet


@pytest.fixture(scope="module")
def atlas():
    return Model(ATLAS)


# ------------------------------------------------------------------ independent helpers
def ne_effort(chain: ne.Chain, q) -> float:
    """Phi^T Phi with Phi the Newton-Euler torques that hold q at rest."""
    phi = ne.gravity_terms(chain, q)
    return float(phi @ phi)


def ne_effort_gradient(chain: ne.Chain, q, h: float = 1e-6) -> np.ndarray:
    """d(Phi^T Phi)/dq = 2 (dPhi/dq)^T Phi, dPhi/dq by central differences of Newton-Euler."""
    q = np.asarray(q, float)
    dphi = np.column_stack([(ne.gravity_terms(chain, q + h * e) - ne.gravity_terms(chain, q - h * e)) / (2 * h)
                            for e in np.eye(chain.n)])
    return 2.0 * dphi.T @ ne.gravity_terms(chain, q)


def inequalities(robot: Robot, chain: ne.Chain, q):
    """Every inequality of the pose problem as (name, value >= 0, gradient), from the description."""
    q = np.asarray(q, float)
    x = ne.com(chain, q)[0]
    jx = ne.com_jacobian(chain, q)[0]
    out = []
    for i, e in enumerate(np.eye(robot.n)):
        out.append((f"theta_{i + 1} >= lower", q[i] - robot.lower[i], e))
        out.append((f"theta_{i + 1} <= upper", robot.upper[i] - q[i], -e))
    for j, con in enumerate(robot.constraints):
        a = np.array(con.coeffs, float)
        out.append((f"linear constraint {j + 1}", a @ q - con.min, a))
    out.append(("x_com >= rot[0]", x - robot.rot[0], jx))
    out.append(("x_com <= rot[1]", robot.rot[1] - x, -jx))
    return out


def violation(robot: Robot, chain: ne.Chain, q, y_des: float) -> float:
    """Largest violation of the height equality and of every inequality."""
    v = [abs(ne.com(chain, q)[1] - y_des)] + [-value for _, value, _ in inequalities(robot, chain, q)]
    return max(0.0, max(v))


def kkt_residual(robot: Robot, chain: ne.Chain, q, y_des: float, active_tol: float = 1e-7):
    """Stationarity of the Lagrangian of min Phi^T Phi s.t. y_com = y_des, g(q) >= 0.

    Solves grad f = mu grad y_com + sum_active lambda_i grad g_i for (mu, lambda) by least
    squares and returns (relative residual, the multipliers of the active inequalities scaled
    by |grad g_i| / |grad f|, the active names)."""
    grad_f = ne_effort_gradient(chain, q)
    cols = [ne.com_jacobian(chain, q)[1]]
    names = []
    for name, value, grad in inequalities(robot, chain, q):
        if value <= active_tol:
            cols.append(grad)
            names.append(name)
    G = np.column_stack(cols)
    mult, *_ = np.linalg.lstsq(G, grad_f, rcond=None)
    scale = np.linalg.norm(grad_f)
    residual = np.linalg.norm(G @ mult - grad_f) / scale
    lam = mult[1:] * np.linalg.norm(G[:, 1:], axis=0) / scale
    return residual, lam, names


class Statics:
    """Closed-form statics of the chain, a third route besides CasADi and Newton-Euler.

    With w_j = m_j lc_j + l_j sum_{i>j} m_i (the mass moment carried by link j),
    M x_com = sum_j w_j sin(phi_j), M y_com = sum_j w_j cos(phi_j), and since
    V = g M y_com and dphi_j/dtheta_k = s_k [k <= j]:
    Phi_k = dV/dtheta_k = -g s_k sum_{j >= k} w_j sin(phi_j)."""

    def __init__(self, robot: Robot):
        c = ne.Chain.from_robot(robot)
        self.s, self.g, self.M = c.s, c.g, c.m.sum()
        above = np.r_[np.cumsum(c.m[::-1])[::-1][1:], 0.0]
        self.w = c.m * c.lc + c.l * above
        self.upper = np.triu(np.ones((c.n, c.n)))  # [k <= j]

    def com(self, q):
        phi = np.cumsum(self.s * q)
        return np.array([self.w @ np.sin(phi), self.w @ np.cos(phi)]) / self.M

    def com_jacobian(self, q):
        phi = np.cumsum(self.s * q)
        d = self.upper * self.s[:, None]  # d phi_j / d theta_k at [k, j]
        return np.array([d @ (self.w * np.cos(phi)), -d @ (self.w * np.sin(phi))]) / self.M

    def phi(self, q):
        phi = np.cumsum(self.s * q)
        return -self.g * self.s * (self.upper @ (self.w * np.sin(phi)))

    def effort_gradient(self, q):
        phi = np.cumsum(self.s * q)
        d = self.upper * self.s[:, None]
        # dPhi_k/dtheta_l = -g s_k sum_{j >= max(k, l)} w_j cos(phi_j) s_l
        J = -self.g * (self.s[:, None] * self.upper) @ (self.w * np.cos(phi) * d).T
        return 2.0 * J.T @ self.phi(q)


def slsqp_effort(robot: Robot, y_des: float, x0, free=None):
    """One SLSQP solve of Eq. (15) with the closed-form statics (no CasADi, no IPOPT).

    ``free`` (indices) optimises only those joints, the others stay at their value in x0."""
    st = Statics(robot)
    x0 = np.asarray(x0, float)
    free = np.arange(robot.n) if free is None else np.asarray(free)
    lower, upper = np.array(robot.lower)[free], np.array(robot.upper)[free]
    A = np.array([c.coeffs for c in robot.constraints], float).reshape(-1, robot.n)
    b = np.array([c.min for c in robot.constraints], float)

    def full(z):
        q = x0.copy()
        q[free] = z
        return q

    def ineq(z):  # linear constraints, CoM x inside the RoT
        q = full(z)
        x = st.com(q)[0]
        return np.r_[A @ q - b, x - robot.rot[0], robot.rot[1] - x]

    def ineq_jac(z):
        jx = st.com_jacobian(full(z))[0]
        return np.vstack([A, jx, -jx])[:, free]

    def effort(z):
        phi = st.phi(full(z))
        return phi @ phi

    cons = [{"type": "eq", "fun": lambda z: st.com(full(z))[1] - y_des,
             "jac": lambda z: st.com_jacobian(full(z))[1][free]},
            {"type": "ineq", "fun": ineq, "jac": ineq_jac}]
    sol = minimize(effort, x0[free], jac=lambda z: st.effort_gradient(full(z))[free],
                   method="SLSQP", bounds=list(zip(lower, upper)), constraints=cons,
                   options={"ftol": 1e-14, "maxiter": 300})
    sol.x = full(sol.x)
    return sol


@pytest.mark.parametrize("robot", [ATLAS] + [ne.random_robot(np.random.default_rng(40 + n), n) for n in (1, 2, 4)],
                         ids=["atlas", "random-n1", "random-n2", "random-n4"])
def test_closed_form_statics_match_newton_euler(robot):
    st, chain = Statics(robot), ne.Chain.from_robot(robot)
    for q in np.random.default_rng(2).uniform(-2, 2, (5, robot.n)):
        np.testing.assert_allclose(st.phi(q), ne.gravity_terms(chain, q), rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(st.com(q), ne.com(chain, q), atol=1e-13)
        np.testing.assert_allclose(st.com_jacobian(q), ne.com_jacobian(chain, q), atol=1e-12)
        np.testing.assert_allclose(st.effort_gradient(q), ne_effort_gradient(chain, q),
                                   rtol=1e-6, atol=1e-6 * np.abs(st.effort_gradient(q)).max())


# ------------------------------------------------------------------ least effort, Atlas
@pytest.mark.parametrize("y", ATLAS_HEIGHTS)
def test_every_least_effort_pose_satisfies_the_constraints_of_eq_15(atlas, y, record_deviation):
    chain = ne.Chain.from_robot(ATLAS)
    res = optimise_pose(atlas, y, "effort")
    assert res.optima and np.allclose(res.q, res.optima[0].q)
    for opt in res.optima:
        q = np.array(opt.q)
        t1, t2, t3 = q
        x, yc = ne.com(chain, q)
        assert abs(yc - y) <= FEAS_TOL
        assert -FEAS_TOL <= t1 <= math.pi / 2 + FEAS_TOL
        assert -FEAS_TOL <= t2 <= math.pi + FEAS_TOL
        assert -FEAS_TOL <= t3 <= math.pi + FEAS_TOL
        assert t1 - t2 + t3 >= -FEAS_TOL  # torso angle phi_3 >= 0
        assert -0.04 - FEAS_TOL <= x <= 0.18 + FEAS_TOL  # CoM x inside the RoT
        # the reported CoM and effort are those of the pose (Newton-Euler statics)
        np.testing.assert_allclose(opt.com, (x, yc), atol=1e-12)
        assert opt.effort == pytest.approx(ne_effort(chain, q), rel=1e-9)
        record_deviation("poses: constraint violation of least-effort poses", violation(ATLAS, chain, q, y))


@pytest.mark.parametrize("y", ATLAS_HEIGHTS)
def test_every_least_effort_pose_is_a_kkt_point(atlas, y, record_deviation):
    """grad(Phi^T Phi) lies in the span of the gradients of the height and the active
    inequalities, with non-negative multipliers on the inequalities."""
    chain = ne.Chain.from_robot(ATLAS)
    res = optimise_pose(atlas, y, "effort")
    for opt in res.optima:
        residual, lam, names = kkt_residual(ATLAS, chain, np.array(opt.q), y)
        record_deviation("poses: KKT stationarity residual (relative)", residual)
        assert residual <= 1e-6, (opt.q, names, residual)
        assert np.all(lam >= -1e-6), (opt.q, dict(zip(names, lam)))


def test_the_kkt_check_rejects_feasible_poses_that_are_not_optimal(atlas):
    chain = ne.Chain.from_robot(ATLAS)
    poses, _ = feasible_poses(atlas, 0.76, count=8, seed=1)
    assert len(poses) >= 6
    for q in poses:
        residual, lam, _ = kkt_residual(ATLAS, chain, q, 0.76)
        assert residual > 1e-3 or np.any(lam < -1e-3), q


@pytest.mark.parametrize("y", [pytest.param(y, marks=pytest.mark.slow) if y >= 0.76 else y for y in ATLAS_HEIGHTS])
def test_no_random_slsqp_start_finds_a_lower_effort(atlas, y, record_deviation):
    """200 uniform random starts of scipy's SLSQP (closed-form statics, same constraints); the
    result is judged with the Newton-Euler torques."""
    chain = ne.Chain.from_robot(ATLAS)
    best = optimise_pose(atlas, y, "effort").effort
    rng = np.random.default_rng(int(1000 * y))
    found = []
    for x0 in rng.uniform(ATLAS.lower, ATLAS.upper, (200, ATLAS.n)):
        sol = slsqp_effort(ATLAS, y, x0)
        if sol.success and violation(ATLAS, chain, sol.x, y) <= FEAS_TOL:
            found.append(ne_effort(chain, sol.x))
    assert len(found) >= 50, f"only {len(found)} SLSQP starts converged; the comparison would be weak"
    lowest = min(found)
    record_deviation("poses: IPOPT effort above the best SLSQP start (relative)", max(0.0, (best - lowest) / best))
    assert lowest >= best * (1 - 1e-6), (lowest, best)
    # and the independent solver does reach the same optimum (the comparison is not vacuous)
    assert lowest <= best * (1 + 1e-6), (lowest, best)


# ------------------------------------------------------------------ one link, by hand
# One link, m = 60 kg, lc = 0.9 m: x_com = 0.9 sin(theta), y_com = 0.9 cos(theta),
# Phi = dV/dtheta = -m g lc sin(theta), effort = (m g x_com)^2.
ONE = Robot(links=(Link(mass=60, inertia=5, length=1.0, com=0.9, lower=-1.0, upper=1.0),))


def test_one_link_upright_at_its_full_height():
    res = optimise_pose(Model(ONE), 0.9, "effort")
    # y = 0.9 - 0.45 theta^2 + ...: the height tolerance allows |theta| ~ 1e-6 only
    assert abs(res.q[0]) <= 1e-5
    assert res.effort <= (60 * 9.81 * 0.9 * 1e-5) ** 2
    assert res.com[1] == pytest.approx(0.9, abs=FEAS_TOL)


def test_one_link_at_a_lower_height_takes_the_branch_inside_the_rot():
    # y = sqrt(0.8): cos(theta) = y / 0.9, sin(theta) = +-1/9, so x_com = +-0.1 m. Only
    # x = +0.1 lies in the RoT [-0.04, 0.18]; effort (60 g 0.1)^2.
    y = math.sqrt(0.8)
    res = optimise_pose(Model(ONE), y, "effort")
    assert res.q[0] == pytest.approx(math.asin(1 / 9), abs=1e-8)
    assert res.com[0] == pytest.approx(0.1, abs=1e-8)
    assert res.effort == pytest.approx((60 * 9.81 * 0.1) ** 2, rel=1e-7)


def test_one_link_reachable_heights_by_hand():
    # highest: upright, y = 0.9; lowest: x_com on the RoT's front edge, y = sqrt(0.9^2 - 0.18^2)
    lo, hi = reachable_heights(Model(ONE))
    assert lo == pytest.approx(math.sqrt(0.81 - 0.18**2), abs=1e-7)
    assert hi == pytest.approx(0.9, abs=1e-7)


def test_one_link_height_below_its_reach_names_the_range():
    with pytest.raises(PoseError, match=re.escape("[0.8818, 0.9000]")):
        optimise_pose(Model(ONE), 0.88, "effort")


# ------------------------------------------------------------------ two links, by hand
# Signs (+1, +1): phi_1 = theta_1, phi_2 = theta_1 + theta_2. With a = m1 lc1 + m2 l1 and
# b = m2 lc2, V = g (a cos phi_1 + b cos phi_2), so Phi_1 = -g (a sin phi_1 + b sin phi_2)
# = -g M x_com and Phi_2 = -g b sin phi_2: effort = g^2 ((M x_com)^2 + (b sin phi_2)^2) >= 0,
# zero exactly when x_com = 0 and sin phi_2 = 0. With theta_1 in [-1, 1] (so phi_1 != pi)
# and theta_2 in [0, 4], the zero-effort poses are upright (0, 0) at y = (a + b) / M and
# the hanging pose (0, pi) -- link 2 straight down -- at y = (a - b) / M. At that height
# the least effort pose is therefore (0, pi) with effort 0, a global optimum the multistart
# must find among the other local optima of the curve.
HANG = Robot(links=(Link(10.0, 0.5, 0.8, 0.5, lower=-1.0, upper=1.0), Link(3.0, 0.1, 0.6, 0.4, lower=0.0, upper=4.0)),
             name="hanging")


def test_two_link_hanging_pose_has_zero_effort():
    a, b, M = 10 * 0.5 + 3 * 0.8, 3 * 0.4, 13.0
    res = optimise_pose(Model(HANG), (a - b) / M, "effort")
    np.testing.assert_allclose(res.q, [0.0, math.pi], atol=1e-6)
    assert res.effort <= 1e-8
    assert ne_effort(ne.Chain.from_robot(HANG), res.q) <= 1e-8
    # the upright pose is the highest one
    assert reachable_heights(Model(HANG))[1] == pytest.approx((a + b) / M, abs=1e-7)


# Signs (+1, -1) (shank and upper body, like Atlas' knee): phi_1 = theta_1,
# phi_2 = theta_1 - theta_2, and the constraint theta_1 - theta_2 >= -0.3 (upper body leans
# back at most 0.3 rad). At a height y, M y = a cos phi_1 + b cos phi_2 fixes
# cos phi_2 = (M y - a cos phi_1) / b, so the feasible set is a curve in theta_1 with the
# branches phi_2 = +-acos(.) (+ 2 pi k). The scan walks that curve densely and adds its end
# points on every constraint boundary, each solved in closed form.
TWO = Robot(links=(Link(8.0, 0.2, 0.5, 0.25, sign=1, lower=0.0, upper=math.pi / 2),
                   Link(50.0, 3.0, 0.9, 0.4, sign=-1, lower=0.0, upper=math.pi)),
            constraints=(LinearConstraint((1.0, -1.0), -0.3),), name="two-link")
_G, _M, _A, _B = 9.81, 58.0, 8.0 * 0.25 + 50.0 * 0.5, 50.0 * 0.4


def _two_effort(th1, th2):
    ph1, ph2 = th1, th1 - th2
    phi1 = -_G * (_A * np.sin(ph1) + _B * np.sin(ph2))
    phi2 = _G * _B * np.sin(ph2)  # dV/dtheta_2 = -g b sin(phi_2) * dphi_2/dtheta_2, dphi_2/dtheta_2 = -1
    return phi1**2 + phi2**2


def _two_com(th1, th2):
    ph1, ph2 = th1, th1 - th2
    return (_A * np.sin(ph1) + _B * np.sin(ph2)) / _M, (_A * np.cos(ph1) + _B * np.cos(ph2)) / _M


def _two_feasible(th1, th2, tol=1e-10):
    x, _ = _two_com(th1, th2)
    return ((th1 >= -tol) & (th1 <= math.pi / 2 + tol) & (th2 >= -tol) & (th2 <= math.pi + tol)
            & (th1 - th2 >= -0.3 - tol) & (x >= -0.04 - tol) & (x <= 0.18 + tol))


def _two_candidates(y, count=400_001):
    """Poses at height y: the dense curve, plus its points on each constraint boundary."""
    th1s, th2s = [], []

    def add(th1, phi2):  # every 2 pi shift of phi_2, as theta_2 = theta_1 - phi_2
        for k in (-1, 0, 1):
            th1s.append(np.atleast_1d(th1))
            th2s.append(np.atleast_1d(th1 - phi2 - 2 * math.pi * k))

    th1 = np.linspace(0.0, math.pi / 2, count)
    c = (_M * y - _A * np.cos(th1)) / _B
    ok = np.abs(c) <= 1
    for sign in (1, -1):
        add(th1[ok], sign * np.arccos(c[ok]))
    # phi_2 = -0.3 (linear constraint active), theta_2 = 0 (phi_2 = phi_1), theta_2 = pi (phi_2 = phi_1 - pi)
    for cos_ph1, phi2_of in (((_M * y - _B * math.cos(-0.3)) / _A, lambda p: -0.3 + 0 * p),
                             (_M * y / (_A + _B), lambda p: p), (_M * y / (_A - _B), lambda p: p - math.pi)):
        if abs(cos_ph1) <= 1:
            for sign in (1, -1):
                p1 = sign * math.acos(cos_ph1)
                add(p1, phi2_of(p1))
    # x_com on a RoT edge: two-link inverse kinematics of the point T = M (x, y), |T - a e_1| = b
    for x in TWO.rot:
        T = _M * np.array([x, y])
        R, beta = np.hypot(*T), math.atan2(T[0], T[1])
        cos_d = (R**2 + _A**2 - _B**2) / (2 * _A * R)
        if abs(cos_d) <= 1:
            for sign in (1, -1):
                p1 = beta + sign * math.acos(cos_d)
                e2 = (T - _A * np.array([math.sin(p1), math.cos(p1)])) / _B
                add(p1, math.atan2(e2[0], e2[1]))
    th1, th2 = np.concatenate(th1s), np.concatenate(th2s)
    _, yc = _two_com(th1, th2)
    keep = _two_feasible(th1, th2) & (np.abs(yc - y) <= 1e-10)
    return th1[keep], th2[keep]


def test_two_link_hand_formula_for_phi_matches_newton_euler():
    chain = ne.Chain.from_robot(TWO)
    for q in np.random.default_rng(3).uniform(-2, 2, (5, 2)):
        assert _two_effort(*q) == pytest.approx(ne_effort(chain, q), rel=1e-10)
        np.testing.assert_allclose(_two_com(*q), ne.com(chain, q), atol=1e-14)


@pytest.mark.parametrize("y", [0.705, 0.73, 0.77, 0.80])
def test_two_link_least_effort_matches_a_dense_scan_of_the_feasible_curve(y, record_deviation):
    # at 0.705 and 0.73 the optimum sits on the linear constraint, at 0.77 and 0.80 inside
    th1, th2 = _two_candidates(y)
    assert th1.size > 1000
    E = _two_effort(th1, th2)
    i = int(np.argmin(E))
    res = optimise_pose(Model(TWO), y, "effort")
    assert _two_feasible(*res.q, tol=FEAS_TOL) and abs(_two_com(*res.q)[1] - y) <= FEAS_TOL
    record_deviation("poses: two-link effort vs dense scan (relative)", abs(res.effort - E[i]) / E[i])
    assert res.effort <= E[i] * (1 + 1e-9)  # no scanned feasible pose does better
    assert res.effort >= E[i] * (1 - 1e-7)  # and the scan reaches it (within its density)
    np.testing.assert_allclose(res.q, [th1[i], th2[i]], atol=1e-4)


def test_two_link_reachable_heights_match_a_grid_of_the_joint_box():
    t1, t2 = np.meshgrid(np.linspace(0, math.pi / 2, 1501), np.linspace(0, math.pi, 1501))
    feas = _two_feasible(t1, t2, tol=0.0)
    _, yc = _two_com(t1, t2)
    lo, hi = reachable_heights(Model(TWO))
    assert lo <= yc[feas].min() + 1e-9 and yc[feas].min() - lo <= 2e-3
    assert hi == pytest.approx((_A + _B) / _M, abs=1e-7)  # upright is the highest pose


def _atlas_with_fixed_hip(width: float) -> Robot:
    shank, thigh, torso = ATLAS.links
    torso = Link(torso.mass, torso.inertia, torso.length, torso.com, sign=1, lower=0.9, upper=0.9 + width,
                 name="torso")
    return Robot(links=(shank, thigh, torso), constraints=ATLAS.constraints, name="atlas-fixed-hip")


@pytest.mark.parametrize("width", [0.0, 1e-9])
def test_a_joint_fixed_by_its_limits_still_gets_a_least_effort_pose(width):
    """Robot allows lower == upper (a locked joint); the problem is then Eq. (15) in the free joints."""
    robot = _atlas_with_fixed_hip(width)
    chain = ne.Chain.from_robot(robot)
    y = 0.76
    res = optimise_pose(Model(robot), y, "effort")
    assert violation(robot, chain, res.q, y) <= FEAS_TOL
    rng = np.random.default_rng(4)
    starts = np.c_[rng.uniform(robot.lower[:2], robot.upper[:2], (40, 2)), np.full(40, 0.9)]
    found = [ne_effort(chain, s.x) for s in (slsqp_effort(robot, y, x0, free=[0, 1]) for x0 in starts)
             if s.success and violation(robot, chain, s.x, y) <= FEAS_TOL]
    assert len(found) >= 5
    assert res.effort <= min(found) * (1 + 1e-6)


# ------------------------------------------------------------------ reproducibility
def test_same_seed_gives_the_same_least_effort_poses(atlas):
    for y in (0.56, 0.86):
        a, b = optimise_pose(atlas, y, "effort", seed=3), optimise_pose(atlas, y, "effort", seed=3)
        assert len(a.optima) == len(b.optima)
        for oa, ob in zip(a.optima, b.optima):
            assert oa.q == ob.q


def test_different_seeds_give_the_same_best_effort_pose(atlas):
    for y in (0.56, 0.76):
        poses = [optimise_pose(atlas, y, "effort", seed=s).q for s in (0, 1, 17)]
        for q in poses[1:]:
            np.testing.assert_allclose(q, poses[0], atol=1e-7)


def test_same_seed_gives_the_same_robust_pose(atlas):
    kw = dict(starts=2, refine=1, max_iter=2, opt_tol=0.01, seed=5)
    a = optimise_pose(atlas, 0.86, "maximin", "lqr", **kw)
    b = optimise_pose(atlas, 0.86, "maximin", "lqr", **kw)
    np.testing.assert_array_equal(a.q, b.q)
    assert (a.bounds.p_plus, a.bounds.p_minus) == (b.bounds.p_plus, b.bounds.p_minus)


# ------------------------------------------------------------------ bad input
def test_height_out_of_reach_names_the_reachable_range(atlas):
    lo, hi = reachable_heights(atlas)
    for y in (2.0, 0.05):
        with pytest.raises(PoseError, match=re.escape(f"[{lo:.4f}, {hi:.4f}] m")):
            optimise_pose(atlas, y, "effort")


def test_atlas_reaches_its_upright_height():
    chain = ne.Chain.from_robot(ATLAS)
    assert reachable_heights(Model(ATLAS))[1] == pytest.approx(ne.com(chain, np.zeros(3))[1], abs=1e-7)


@pytest.mark.parametrize("y", [math.nan, math.inf, "0.8", None])
def test_height_that_is_not_a_number_is_rejected(atlas, y):
    with pytest.raises(PoseError, match="finite number"):
        optimise_pose(atlas, y, "effort")


def test_contradictory_joint_limits_are_rejected_when_the_robot_is_built():
    with pytest.raises(RobotError, match=r"lower=1\.0 > upper=0\.5"):
        Robot(links=(Link(60, 5, 1.0, 0.9, lower=1.0, upper=0.5),))


def test_empty_feasible_set_from_a_linear_constraint_is_a_pose_error():
    # theta_1 >= 2 contradicts theta_1 <= pi / 2
    robot = Robot(links=ATLAS.links, constraints=ATLAS.constraints + (LinearConstraint((1.0, 0.0, 0.0), 2.0),),
                  name="atlas-infeasible")
    model = Model(robot)
    with pytest.raises(PoseError, match="no pose satisfies the joint limits"):
        reachable_heights(model)
    with pytest.raises(PoseError, match="no pose satisfies the joint limits"):
        optimise_pose(model, 0.76, "effort")


@pytest.mark.parametrize("starts", [0, -1])
def test_no_starts_is_an_option_error_naming_the_option(atlas, starts):
    with pytest.raises(OptionError, match="starts: must be a whole number >= 1"):
        optimise_pose(atlas, 0.76, "effort", starts=starts)
    with pytest.raises(ValueError, match="must be a whole number >= 1"):
        PoseSearch(starts=starts)


def test_a_misspelt_search_option_is_named(atlas):
    with pytest.raises(OptionError, match="strats: not an option of PoseSearch; the options are starts, seed"):
        optimise_pose(atlas, 0.76, "effort", strats=4)


def test_unknown_criterion_lists_the_choices(atlas):
    with pytest.raises(PoseError, match="unknown criterion 'fastest'.*effort, robust, maximin"):
        optimise_pose(atlas, 0.76, "fastest")


@pytest.mark.parametrize("criterion", ["robust", "maximin"])
@pytest.mark.parametrize("strategy", [None, "pid"])
def test_robust_criteria_need_a_strategy(atlas, criterion, strategy):
    match = f"criterion '{criterion}' needs a strategy: one of lqr, atr, utr, mnp" if strategy is None else \
        "unknown strategy 'pid'; choose one of lqr, atr, utr, mnp"
    with pytest.raises(PoseError, match=match):
        optimise_pose(atlas, 0.76, criterion, strategy)


def test_robust_criteria_need_refine_at_least_one(atlas):
    with pytest.raises(OptionError, match="refine: must be a whole number >= 1"):
        optimise_pose(atlas, 0.76, "maximin", "lqr", refine=0)


# ------------------------------------------------------------------ robust criteria (slow)
# Bounds are bisected to tol = 0.01 kg m/s and report the largest push known to be survived,
# so a measured bound lies in (true - 0.01, true]. If the optimiser's pose is truly at least as
# good as every sample pose, its measured min(p+, -p-) is at least the sample's measured best
# minus 0.01; the check allows 0.02 (0.01 more for the optimiser's own opt_tol and the
# piecewise-constant bounds between its evaluations).
BOUND_TOL = 0.01
SLACK = 0.02
SAMPLE_SEED = 12345  # the optimiser uses seed 0
_SAMPLES: dict[float, tuple[np.ndarray, np.ndarray]] = {}
_MAXIMIN: dict[float, object] = {}


def smaller(b) -> float:
    return min(b.p_plus, -b.p_minus)


def lqr_bounds(model, q):
    return perturbation_bounds(model, q, "lqr", tol=BOUND_TOL, check=False)


def dense_sample(model, y):
    """~150 feasible poses at height y (a different seed from the optimiser's) and their LQR bounds."""
    if y not in _SAMPLES:
        poses, _ = feasible_poses(model, y, count=150, seed=SAMPLE_SEED)
        assert len(poses) >= 140
        chain = ne.Chain.from_robot(model.robot)
        assert max(violation(model.robot, chain, q, y) for q in poses) <= FEAS_TOL
        _SAMPLES[y] = poses, np.array([smaller(lqr_bounds(model, q)) for q in poses])
    return _SAMPLES[y]


def maximin_pose(model, y):
    if y not in _MAXIMIN:
        _MAXIMIN[y] = optimise_pose(model, y, "maximin", "lqr", starts=8, refine=1)
    return _MAXIMIN[y]


@pytest.mark.parametrize("y", [0.76, 0.86])
@pytest.mark.slow
def test_maximin_pose_is_at_least_as_robust_as_a_dense_sample(atlas, y):
    poses, values = dense_sample(atlas, y)
    res = maximin_pose(atlas, y)
    chain = ne.Chain.from_robot(ATLAS)
    assert violation(ATLAS, chain, res.q, y) <= FEAS_TOL
    b = lqr_bounds(atlas, res.q)  # measured again here, not taken from res.bounds
    print(f"\nmaximin LQR y={y}: optimiser min(p+,-p-) = {smaller(b):.4f} (p+ {b.p_plus:.4f}, p- {b.p_minus:.4f}) "
          f"at q={np.round(res.q, 4).tolist()}; best of {len(poses)} samples = {values.max():.4f}")
    assert smaller(b) >= values.max() - SLACK


@pytest.mark.slow
def test_robust_pose_is_symmetric_and_as_robust_as_the_maximin_optimum(atlas):
    """J = (p+ + p-)^2 vanishes on a curve of symmetric poses and the tie-break maximises
    min(p+, -p-) on it. The samples almost never lie on that curve, but when the maximin
    optimum is itself symmetric, it lies on the curve, so the robust optimum's min(p+, -p-)
    equals the maximin optimum's, which is at least the best sample's: the same SLACK
    holds. We check that premise (the maximin pose is symmetric) first."""
    y = 0.86
    poses, values = dense_sample(atlas, y)
    chain = ne.Chain.from_robot(ATLAS)
    bm = lqr_bounds(atlas, maximin_pose(atlas, y).q)
    assert abs(bm.p_plus + bm.p_minus) <= 0.1, "the maximin optimum is not symmetric; the premise fails"
    res = optimise_pose(atlas, y, "robust", "lqr", starts=8, refine=1)
    assert violation(ATLAS, chain, res.q, y) <= FEAS_TOL
    b = lqr_bounds(atlas, res.q)
    print(f"\nrobust LQR y={y}: optimiser p+ {b.p_plus:.4f}, p- {b.p_minus:.4f}, min {smaller(b):.4f}; "
          f"maximin pose min {smaller(bm):.4f}; best of {len(poses)} samples = {values.max():.4f}")
    # robust keeps |p+ + p-| <= sym_tol = 0.05 at opt_tol; re-measured at 0.01 each side moves by < 0.01
    assert abs(b.p_plus + b.p_minus) <= 0.1
    assert smaller(b) >= values.max() - SLACK
    assert smaller(b) >= smaller(bm) - SLACK


@pytest.mark.slow
def test_a_robust_search_with_a_scan_matches_or_beats_the_scan_and_says_so(atlas):
    """The certificate: every pose of the dense scan (interior and joint-limit faces) was
    evaluated with the same bounds, and the returned pose scores at least as well as the
    best of them (2 s horizon, short IPOPT)."""
    from balance_opt.options import Settings

    res = optimise_pose(atlas, 0.86, "maximin", "lqr", starts=4, refine=1, scan=24, settings=Settings(horizon=2.0),
                        max_iter=5)
    c = res.certificate
    assert c is not None and c["scan_poses"] >= 15 and c["matches_or_beats_scan"]
    assert c["score"] <= c["scan_score"]  # scores: smaller is better (-min(p+, -p-) for maximin)
    assert c["search_beats_scan"] == (c["score"] < c["scan_score"])
    assert -c["score"][0] == pytest.approx(smaller(res.bounds)) and -c["scan_score"][0] == pytest.approx(min(c["scan_bounds"][0], -c["scan_bounds"][1]))
    assert res.to_dict()["certificate"] == c
    assert optimise_pose(atlas, 0.86, "maximin", "lqr", starts=2, refine=1, settings=Settings(horizon=1.0),
                         max_iter=1).certificate is None
    on_limit = [q for q in feasible_poses(atlas, 0.96, 6, seed=3, pin=(1, 0.0))[0]]
    assert on_limit and all(q[1] == 0.0 for q in on_limit)  # the knee held straight, on its limit
    with pytest.raises(OptionError, match="scan: must be a whole number >= 0"):
        optimise_pose(atlas, 0.86, "maximin", "lqr", scan=-1)

