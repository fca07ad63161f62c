"""Two controllers from the field (balance_opt.sim.controllers: ``qp``, ``hip``) against independent routes.

* The exact QP solver (balance_opt.sim.qp) equals qpOASES (casadi's ``conic``, an independent active-set
  code) on random least-distance QPs with the balance QP's row structure, infeasible ones included.
* The balance QP's torques equal the QP built from the Newton-Euler dynamics of ``tests/newton_euler.py`` (the
  mass matrix, the ground reaction and the ankle moment as affine maps of the torques) and solved by qpOASES,
  to 1e-8 of the torque scale ``m g L``, on random states of Atlas and of random 2- to 5-link robots, with the
  CoP rows, the load row, friction and the torque box binding in many of them; inside its constraints the
  QP is the LQR law.
* The QP's closed loop keeps the CoP in the RoT (no strategy then needs to adapt) and recovers small pushes;
  it equals the Newton-Euler closed loop with the qpOASES law.
* The hip law's torques equal a numpy implementation of its equations (Newton-Euler CoM, ground reaction,
  ankle moment), equal ``dcm`` for one link, use the hip only while the CoP is saturated, and survive pushes
  both ways at which ``dcm`` fails; its closed loop equals the Newton-Euler closed loop.
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np
import pytest

import newton_euler as ne
from balance_opt import Model
from balance_opt.errors import ControllerError
from balance_opt.options import LQRDesign, Settings
from balance_opt.sim import controllers, strategies, switching
from balance_opt.sim.controllers import BalanceQP, CapturePoint, HipCMP
from balance_opt.sim.qp import candidate_sets, least_distance
from balance_opt.sim.simulator import Simulator
from closed_loop_reference import ReferenceLoop
from test_controllers import dcm_numpy
from test_simulate import CASES, compare, model

TORQUE_TOL = 1e-8  # [-] of the torque scale m g L (the weight times the chain's length)
Q_ATLAS = CASES["atlas"][1]


# ------------------------------------------------------------------ helpers
@lru_cache(maxsize=None)
def qpoases(n: int, m: int) -> ca.Function:
    """A dense qpOASES solver for n unknowns and m rows (made once: qpOASES prints a banner when made)."""
    sparsity = {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}
    return ca.conic("reference", "qpoases", sparsity, {"printLevel": "none", "error_on_fail": False,
                                                       "terminationTolerance": 1e-14})


def torque_scale(robot) -> float:
    """m g L [N m]: the gravity torque of the whole robot on a lever of its whole length."""
    return robot.total_mass * robot.gravity * sum(link.length for link in robot.links)


def law_at(controller, robot, q_ref, strategy: str = "lqr"):
    """The switching law under ``controller`` at states x of the setpoint, numerically: (outputs, design)."""
    m = Model(robot) if not isinstance(robot, Model) else robot
    design = controller.design(m, q_ref, LQRDesign())
    f = switching.law_function(strategies.get(strategy), m.n, m.signs, controller)

    def at(x):
        out = f(x[: m.n], x[m.n :], q_ref, design.K, design.tau_ref, np.asarray(m.robot.rot), m.P)
        return [np.asarray(v).ravel() for v in out]

    return at, design


def qp_reference(loop: ReferenceLoop, ctl: BalanceQP, x):
    """The balance QP from Newton-Euler, solved by qpOASES: (tau [N m], kinds of binding rows) or None
    where the QP is infeasible.

    ``ddq(tau) = M^-1 (tau - bias)``, ``grf(tau)`` and the ankle moment ``u_1(tau)`` (= CoP f_y) are Newton-Euler's
    affine maps (``ReferenceLoop.terms``); the cost is written as in the class docstring:
    ``|ddq(tau) - ddq_des|_W^2 + eps |tau - tau_0|^2``, ``W = diag(w_i M_ii^2)``,
    ``ddq_des = M^-1 (tau_fb - bias)``."""
    n = loop.n
    T = loop.terms(x[:n], x[n:])
    Minv = np.linalg.inv(T.M)
    w = np.ones(n) if ctl.weights is None else np.broadcast_to(np.asarray(ctl.weights, float), (n,))
    W = np.diag(w * np.diag(T.M) ** 2)
    tau_fb = loop.tau_ref - loop.K @ (x - np.r_[loop.q_ref, np.zeros(n)])  # the LQR law
    tau0 = tau_fb if ctl.target == "feedback" else loop.tau_ref
    ddq_des = Minv @ (tau_fb - T.bias)
    # |Minv tau - Minv bias - ddq_des|_W^2 + eps |tau - tau0|^2 = 1/2 tau^T H tau + g^T tau + const
    H = 2 * (Minv @ W @ Minv + ctl.eps * np.eye(n))
    g = -2 * (Minv @ W @ (ddq_des + Minv @ T.bias) + ctl.eps * tau0)
    grf_t = T.grf_ddq @ Minv
    grf_c = T.grf0 - grf_t @ T.bias
    u_t = T.u1_ddq @ Minv
    u_c = T.u10 - u_t @ T.bias
    weight = loop.chain.m.sum() * loop.chain.g
    A = [u_t - loop.hi * grf_t[1], loop.lo * grf_t[1] - u_t, -grf_t[1]]  # u_1 <= hi f_y, u_1 >= lo f_y, f_y >= f_min
    b = [loop.hi * grf_c[1] - u_c, u_c - loop.lo * grf_c[1], grf_c[1] - ctl.fy_min * weight]
    kinds = ["cop", "cop", "fy"]
    if ctl.mu is not None:  # |f_x| <= mu f_y
        A += [grf_t[0] - ctl.mu * grf_t[1], -grf_t[0] - ctl.mu * grf_t[1]]
        b += [ctl.mu * grf_c[1] - grf_c[0], grf_c[0] + ctl.mu * grf_c[1]]
        kinds += ["friction"] * 2
    if ctl.tau_max is not None:
        limit = np.broadcast_to(np.asarray(ctl.tau_max, float), (n,))
        for i in range(n):
            A += [np.eye(n)[i], -np.eye(n)[i]]
            b += [limit[i], limit[i]]
            kinds += ["box"] * 2
    A, b = np.array(A), np.array(b)
    solver = qpoases(n, len(b))
    out = solver(h=H, g=g, a=A, lba=-np.inf, uba=b)
    tau = np.asarray(out["x"]).ravel()
    slack = (A @ tau - b) / np.linalg.norm(A, axis=1)
    tol = 1e-9 * (1 + np.abs(tau).max())
    if not solver.stats()["success"] or slack.max() > tol:
        return None
    lam = np.asarray(out["lam_a"]).ravel()
    return tau, {k for k, s, lm in zip(kinds, slack, lam) if abs(s) < tol and abs(lm) > 1e-12}


def random_setpoint(rng, n: int):
    """A random n-link robot (ne.random_robot) at rest in a random pose with its CoM over the middle 60 % of the RoT."""
    m = Model(ne.random_robot(rng, n))
    lo, hi = m.robot.rot
    while True:
        q = rng.uniform(-0.3, 0.3, n)
        if lo + 0.2 * (hi - lo) < m.com(q)[0] < hi - 0.2 * (hi - lo):
            return m, q


def pushed_states(rng, m: Model, q_ref, count: int, p_max: float = 60.0):
    """Random states around the setpoint right after random pushes (impulses scaled to the robot's mass)."""
    n, unit = m.n, m.push(q_ref, 1.0)
    p = rng.uniform(-p_max, p_max, count) * m.robot.total_mass / 88.0
    q = q_ref + rng.uniform(-0.05, 0.05, (count, n))
    return np.hstack([q, p[:, None] * unit + rng.uniform(-0.3, 0.3, (count, n))])


def qp_variants(m: Model, q_ref, rng, tag: str, load=(0.5, 0.99), mu=(0.05, 0.5)) -> list[BalanceQP]:
    """The default QP, one with a high least load (a fraction in ``load`` of the weight) and random weights
    (regularised to Phi(q_ref)), one with friction (mu in ``mu``) and a torque box that binds
    (1.2 |Phi(q_ref)| + 2 N m)."""
    n = m.n
    phi = np.abs(m.Phi(q_ref))
    return [
        BalanceQP(),
        BalanceQP(fy_min=float(rng.uniform(*load)), eps=1e-2, target="steady",
                  weights=tuple(rng.uniform(0.5, 2.0, n)), name=f"qp_load_{tag}"),
        BalanceQP(mu=float(rng.uniform(*mu)), tau_max=tuple(1.2 * phi + 2.0), name=f"qp_box_{tag}"),
    ]


def compare_qp(m: Model, q_ref, variants, states) -> tuple[int, set, float]:
    """(states compared, kinds of rows seen binding, worst error over m g L) of the QP against qpOASES."""
    compared, seen, worst = 0, set(), 0.0
    scale = torque_scale(m.robot)
    for ctl in variants:
        at, design = law_at(ctl, m, q_ref)
        loop = ReferenceLoop(m.robot, q_ref, design.K, "lqr")
        for x in states:
            ref = qp_reference(loop, ctl, x)
            if ref is None:
                continue
            tau = at(x)[1]
            worst = max(worst, np.abs(tau - ref[0]).max() / scale)
            compared += 1
            seen |= ref[1]
    return compared, seen, worst


# -------------------------------------------------------------- the solver
def _structured_qp(rng, n: int, friction: bool, box: bool):
    """A random least-distance QP with the balance QP's groups: a two-sided row (toe/heel), a single row, a
    two-sided friction-like pair and a box; returns (x_u, C, d, G, groups)."""
    rows, rhs, groups = [], [], []
    a = rng.normal(size=n)
    rows += [a, -a]
    rhs += list(rng.uniform(0.0, 1.0, 2))
    groups.append((0, 1))
    rows.append(rng.normal(size=n))
    rhs.append(rng.uniform(-0.5, 1.0))
    groups.append((2,))
    if friction:
        f = rng.normal(size=n)
        rows += [f, -f]
        rhs += list(rng.uniform(0.0, 1.0, 2))
        groups.append((len(rows) - 2, len(rows) - 1))
    if box:
        limit = rng.uniform(0.3, 1.5, n)
        for i in range(n):
            rows += [np.eye(n)[i], -np.eye(n)[i]]
            rhs += [limit[i], limit[i]]
            groups.append((len(rows) - 2, len(rows) - 1))
    L = rng.normal(size=(n, n))
    G = L @ L.T + 0.1 * np.eye(n)
    return 2.0 * rng.normal(size=n), np.array(rows), np.array(rhs), G, groups


@pytest.mark.parametrize("n, friction, box", [(1, False, False), (2, True, False), (3, False, True), (3, True, True),
                                              (4, True, False)])
def test_the_exact_qp_solver_equals_qpoases_on_random_structured_qps(n, friction, box):
    rng = np.random.default_rng(100 + 10 * n + 2 * friction + box)
    x0, C0, d0, G0, groups = _structured_qp(rng, n, friction, box)
    m = C0.shape[0]
    xu, C, d, Gi = ca.SX.sym("xu", n), ca.SX.sym("C", m, n), ca.SX.sym("d", m), ca.SX.sym("Gi", n, n)
    sol = least_distance(xu, C, d, Gi, groups)
    f = ca.Function("qp", [xu, C, d, Gi], [sol.x, sol.multipliers, sol.feasible, sol.cost])
    solver = qpoases(n, m)
    active, compared, infeasible = 0, 0, 0
    for k in range(60):
        x_u, A, b, G, _ = (x0, C0, d0, G0, None) if k == 0 else _structured_qp(rng, n, friction, box)
        x, lam, feasible, cost = (np.asarray(v).ravel() for v in f(x_u, A, b, np.linalg.inv(G)))
        out = solver(h=G, g=-G @ x_u, a=A, lba=-np.inf, uba=b)
        if not solver.stats()["success"]:
            infeasible += 1
            assert feasible[0] == 0 and np.all(np.isfinite(x))
            continue
        compared += 1
        ref = np.asarray(out["x"]).ravel()
        assert feasible[0] == 1
        np.testing.assert_allclose(x, ref, rtol=0, atol=1e-10 * (1 + np.abs(ref).max()))
        # the KKT conditions: stationarity with the returned multipliers, complementarity, the cost
        np.testing.assert_allclose(G @ (x - x_u) + A.T @ lam, 0, atol=1e-8 * (1 + np.abs(G @ (x - x_u)).max()))
        assert np.all(lam >= -1e-9 * (1 + lam.max())) and abs(lam @ (A @ x - b)) <= 1e-8 * (1 + lam.max())
        assert math.isclose(cost[0], 0.5 * (x - x_u) @ G @ (x - x_u), rel_tol=1e-8, abs_tol=1e-12)
        active += int(np.count_nonzero(lam > 0))
    assert compared >= 40 and active >= compared // 2


def test_an_infeasible_qp_gives_the_least_violation_candidate():
    """x <= -1 and x >= 1 cannot both hold. The candidates (at most n = 1 active row) are x_u = 0.2, -1 and 1,
    whose largest violations are 1.2, 2 and 2: the QP reports infeasible and returns x_u."""
    sol = least_distance(ca.DM([0.2]), ca.DM([[1.0], [-1.0]]), ca.DM([-1.0, -1.0]), ca.DM([[1.0]]), [(0,), (1,)])
    assert float(ca.evalf(sol.feasible)) == 0
    assert math.isclose(float(ca.evalf(sol.x)), 0.2) and math.isclose(float(ca.evalf(sol.violation)), 1.2)


def test_candidate_sets_take_one_row_per_group_and_at_most_n():
    assert candidate_sets([(0, 1), (2,)], 1) == [(), (2,), (0,), (1,)]
    assert len(candidate_sets([(0, 1), (2,)], 3)) == 6
    assert len(candidate_sets([(0, 1), (2,), (3, 4)] + [(5 + 2 * i, 6 + 2 * i) for i in range(3)], 3)) == 182
    with pytest.raises(ValueError, match="must partition the rows"):
        least_distance(ca.DM([0.0]), ca.DM([[1.0], [2.0]]), ca.DM([1.0, 1.0]), ca.DM([[1.0]]), [(0,)])


# ------------------------------------------------------------ the balance QP
def test_qp_torques_equal_qpoases_on_the_newton_euler_qp_atlas(record_deviation):
    """Atlas: 3 variants x 40 random pushed states; the CoP rows, the load, friction and the box all bind."""
    rng = np.random.default_rng(2016)
    m = model("atlas")
    states = pushed_states(rng, m, Q_ATLAS, 40)
    variants = qp_variants(m, Q_ATLAS, rng, "atlas", (0.9, 0.99), (0.05, 0.15))
    compared, seen, worst = compare_qp(m, Q_ATLAS, variants, states)
    record_deviation("qp torques vs qpOASES on the NE QP (/ m g L), Atlas", worst)
    assert compared >= 100 and seen == {"cop", "fy", "friction", "box"}, (compared, seen)
    assert worst < TORQUE_TOL


@pytest.mark.slow
def test_qp_torques_equal_qpoases_on_the_newton_euler_qp_random_robots(record_deviation):
    """Random 2- to 5-link robots (six: two of 2 and of 3 links, one of 4 and of 5): 3 variants x 17 random
    pushed states each. (Light distal links make these QPs ill-conditioned, cond(G) up to about 1e8; qpOASES
    itself then agrees with the exact solution to a few 1e-9 of m g L only.)"""
    rng = np.random.default_rng(2013)
    total, seen_all, worst_all = 0, set(), 0.0
    for r, n in enumerate((2, 2, 3, 3, 4, 5)):
        m, q_ref = random_setpoint(rng, n)
        states = pushed_states(rng, m, q_ref, 17)
        compared, seen, worst = compare_qp(m, q_ref, qp_variants(m, q_ref, rng, f"n{n}r{r}"), states)
        total, seen_all, worst_all = total + compared, seen_all | seen, max(worst_all, worst)
    record_deviation("qp torques vs qpOASES on the NE QP (/ m g L), random robots", worst_all)
    assert total >= 200 and seen_all == {"cop", "fy", "friction", "box"}, (total, seen_all)
    assert worst_all < TORQUE_TOL


def test_qp_inside_its_constraints_is_the_lqr_law():
    """Small deviations from the setpoint: no row binds, the QP's torques are the LQR torques (to round-off)."""
    rng = np.random.default_rng(5)
    at, design = law_at(BalanceQP(), model("atlas").robot, Q_ATLAS)
    for x in np.hstack([Q_ATLAS + rng.uniform(-0.01, 0.01, (20, 3)), rng.uniform(-0.05, 0.05, (20, 3))]):
        tau = at(x)[1]
        np.testing.assert_allclose(tau, design(x), rtol=1e-12, atol=1e-9)


def test_qp_parameters_are_checked():
    with pytest.raises(ControllerError, match="qp fy_min .* must be in"):
        BalanceQP(fy_min=0.0)
    with pytest.raises(ControllerError, match="qp mu .* must be > 0"):
        BalanceQP(mu=-0.1)
    with pytest.raises(ControllerError, match="qp tau_max must be finite and > 0"):
        BalanceQP(tau_max=(1.0, 0.0, 1.0))
    with pytest.raises(ControllerError, match="qp eps must be > 0 where an acceleration weight is 0"):
        BalanceQP(eps=0.0, weights=(1.0, 0.0, 1.0))
    with pytest.raises(ControllerError, match="qp target must be"):
        BalanceQP(target="zero")
    with pytest.raises(ControllerError, match="qp tau_max has 2 values but the robot has 3 joints"):
        BalanceQP(tau_max=(1.0, 2.0), name="qp_two").design(model("atlas"), Q_ATLAS, LQRDesign())


def test_qp_and_hip_are_built_in():
    assert controllers.builtin_names() == ("lqr", "pd", "dcm", "qp", "hip")
    assert controllers.get("qp") == BalanceQP() and controllers.get("hip") == HipCMP()
    assert not controllers.get("qp").linear and not controllers.get("hip").linear


QP_PUSHES = (-22.0, -15.0, -8.0, 8.0, 20.0, 35.0, 50.0)


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["lqr", "atr"])
def test_the_qp_closed_loop_keeps_the_cop_in_the_rot_and_recovers_small_pushes(strategy):
    """Atlas at its least-effort pose: in every sample with f_y > 0 the CoP is inside the RoT (to 1e-9 m), so
    ATR never needs to adapt beyond round-off; pushes of up to +-15 kg m/s are recovered."""
    robot = CASES["atlas"][0]
    lo, hi = robot.rot
    sim = Simulator(model("atlas"), Q_ATLAS, strategy, Settings(horizon=2.0), controller="qp")
    for push in QP_PUSHES:
        tr = sim.trajectory(push)
        ok = tr.grf[:, 1] > 0
        assert np.all(tr.cop[ok] >= lo - 1e-9) and np.all(tr.cop[ok] <= hi + 1e-9), push
        assert np.all(np.abs(tr.cop_default[ok] - tr.cop[ok]) <= 1e-9), push  # the strategy has nothing to do
        if abs(push) <= 15:
            assert tr.outcome.survived, tr.outcome


class QPReference(ReferenceLoop):
    """The Newton-Euler closed loop with the qpOASES balance QP as its default law."""

    def __init__(self, robot, q_ref, K, strategy, ctl: BalanceQP):
        super().__init__(robot, q_ref, K, strategy)
        self.ctl = ctl

    def default(self, x):
        x = np.asarray(x, float)
        ref = qp_reference(self, self.ctl, x)
        assert ref is not None, "the reference QP is infeasible on this run"
        return ref[0]


@pytest.mark.slow
@pytest.mark.parametrize("case, push", [("one-link", 20.0), ("atlas", 40.0), ("atlas", -18.0)])
def test_the_qp_closed_loop_matches_the_newton_euler_reference(case, push, record_deviation):
    robot, q_ref, _, _ = CASES[case]
    sim = Simulator(model(case), q_ref, "lqr", controller="qp")
    tr = sim.trajectory(push)
    ref = QPReference(robot, q_ref, sim.controller.K, "lqr", BalanceQP()).run(push, 1.0)
    compare(tr, ref, robot, record_deviation, f"{case} qp {push:+g}")
    ok = ref.grf[:, 1] > 0
    assert np.max(np.abs(ref.cop[ok] - np.clip(ref.cop[ok], *robot.rot))) < 1e-9  # the reference's CoP stays in
    assert np.any(np.isclose(ref.cop, robot.rot[1 if push > 0 else 0], atol=1e-9))  # and a CoP row binds


# -------------------------------------------------------------------- hip
def hip_numpy(chain: ne.Chain, q_ref, K, rot, gain: float, x, hip: int | None = None, hold: bool = True):
    """The hip law from its equations: dcm's torques, then the CoP, CMP (and load) conditions solved on the
    ankle, hip (and knee) torques with Newton-Euler's ground reaction and ankle moment."""
    n = chain.n
    tau_dcm = dcm_numpy(chain, q_ref, K, rot, gain, x)
    if n == 1:
        return tau_dcm
    q, dq = x[:n], x[n:]
    c = ne.com(chain, q)
    v = ne.com_jacobian(chain, q) @ dq
    xi = c[0] + v[0] / np.sqrt(chain.g / c[1])
    xi_ref = ne.com(chain, q_ref)[0]
    cmp_des = xi_ref + gain * (xi - xi_ref)
    e = cmp_des - min(max(cmp_des, rot[0]), rot[1])
    if e == 0:
        return tau_dcm
    cop_c = cmp_des - e
    h = (n if hip is None else hip) - 1
    joints = [0, h] + ([next(j for j in range(1, n) if j != h)] if hold and n >= 3 else [])

    def response(tau):
        res = ne.inverse_dynamics(chain, q, dq, ne.forward_dynamics(chain, q, dq, tau))
        return res.grf, res.u[0]  # (f_x, f_y) [N], the ankle moment = CoP f_y [N m]

    grf_d, _ = response(tau_dcm)
    target = c[0] - c[1] * grf_d[0] / grf_d[1] + e  # the CMP of the dcm torques, moved by e

    def conditions(tau):
        grf, u1 = response(tau)
        out = [u1 - cop_c * grf[1], (c[0] - target) * grf[1] - c[1] * grf[0]]
        return np.array(out + ([grf[1] - grf_d[1]] if len(joints) == 3 else []))

    base = conditions(tau_dcm)
    A = np.array([conditions(tau_dcm + np.eye(n)[j]) - base for j in joints]).T  # affine: exact columns
    step = np.zeros(n)
    step[joints] = np.linalg.solve(A, -base)
    return tau_dcm + step


HIP_CASES = {
    "atlas": (CASES["atlas"][0], Q_ATLAS),
    "one-link": (CASES["one-link"][0], CASES["one-link"][1]),
}


@lru_cache(maxsize=None)
def _random_hip_case(n: int, seed: int):
    m, q = random_setpoint(np.random.default_rng(seed), n)
    return m.robot, q


@pytest.mark.parametrize("case, hip, hold", [("atlas", None, True), ("atlas", None, False), ("atlas", 2, True),
                                             ("random2", None, True), ("random4", 3, True)])
def test_hip_torques_equal_a_numpy_implementation_on_random_states(case, hip, hold):
    robot, q_ref = HIP_CASES[case] if case in HIP_CASES else _random_hip_case(int(case[-1]), 77)
    chain = ne.Chain.from_robot(robot)
    ctl = HipCMP(hip=hip, hold=hold, name=f"hip_{case}_{hip}_{int(hold)}")
    m = Model(robot)
    at, design = law_at(ctl, m, q_ref)
    rng = np.random.default_rng(2009)
    worst, saturated = 0.0, 0
    for x in pushed_states(rng, m, q_ref, 40, p_max=40.0):
        tau = at(x)[1]
        expected = hip_numpy(chain, q_ref, design.K, robot.rot, 3.0, x, hip, hold)
        worst = max(worst, np.abs(tau - expected).max() / torque_scale(robot))
        saturated += not np.allclose(expected, dcm_numpy(chain, q_ref, design.K, robot.rot, 3.0, x), atol=1e-9)
    assert worst < 1e-10
    assert saturated >= 10  # the hip really acts in many of these states


def test_hip_is_dcm_for_one_link():
    robot, q_ref = HIP_CASES["one-link"]
    hip, _ = law_at(HipCMP(), robot, q_ref)
    dcm, _ = law_at(CapturePoint(), robot, q_ref)
    m = model("one-link")
    for x in pushed_states(np.random.default_rng(1), m, q_ref, 20):
        np.testing.assert_array_equal(hip(x)[1], dcm(x)[1])


def test_hip_parameters_are_checked():
    with pytest.raises(ControllerError, match="hip joint must be a joint number >= 2"):
        HipCMP(hip=1)
    with pytest.raises(ControllerError, match="hip joint 5 does not exist: the robot has 3 joints"):
        law_at(HipCMP(hip=5, name="hip_five"), model("atlas").robot, Q_ATLAS)
    with pytest.raises(ControllerError, match="dcm gain must be > 1"):
        HipCMP(gain=1.0)


@pytest.mark.slow
def test_hip_uses_the_hip_while_the_cop_saturates_and_survives_where_dcm_fails():
    """Atlas at its least-effort pose. A 40 kg m/s push saturates the CoP at the toe edge: while it is there,
    the hip torque differs from what dcm would command in the same state (by tens of N m); where it is not,
    the laws agree. Pushes of 55 and -24 kg m/s (beyond dcm's bounds, 53.8 and -22.9) are survived by hip and
    not by dcm."""
    robot = CASES["atlas"][0]
    m = model("atlas")
    hip = Simulator(m, Q_ATLAS, "lqr", controller="hip")
    dcm = Simulator(m, Q_ATLAS, "lqr", controller="dcm")
    dcm_law, _ = law_at(CapturePoint(), robot, Q_ATLAS)
    tr = hip.trajectory(40.0)
    assert tr.outcome.survived
    D = len(tr.t) - 1  # the last sample repeats the torques of the one before
    cop = tr.cop[:D]
    on_edge = np.isclose(cop, robot.rot[1], atol=1e-9)
    assert np.count_nonzero(on_edge) >= 50
    deviation = np.array([abs(tr.tau[k, 2] - dcm_law(np.r_[tr.q[k], tr.dq[k]])[1][2]) for k in range(D)])
    assert deviation[on_edge].max() > 20.0  # [N m]
    inside = (cop > robot.rot[0] + 1e-6) & (cop < robot.rot[1] - 1e-6)
    assert deviation[inside].max() < 1e-9
    for push in (55.0, -24.0):
        assert hip.outcomes([push])[0].survived and not dcm.outcomes([push])[0].survived, push


class HipReference(ReferenceLoop):
    """The Newton-Euler closed loop with the hip law as its default law."""

    def __init__(self, robot, q_ref, K, strategy, gain=3.0):
        super().__init__(robot, q_ref, K, strategy)
        self.gain, self.rot = gain, robot.rot

    def default(self, x):
        return hip_numpy(self.chain, self.q_ref, self.K, self.rot, self.gain, np.asarray(x, float))


@pytest.mark.slow
@pytest.mark.parametrize("push", [40.0, -20.0])
def test_the_hip_closed_loop_matches_the_newton_euler_reference(push, record_deviation):
    robot = CASES["atlas"][0]
    sim = Simulator(model("atlas"), Q_ATLAS, "lqr", controller="hip")
    tr = sim.trajectory(push)
    ref = HipReference(robot, Q_ATLAS, sim.controller.K, "lqr").run(push, 1.0)
    compare(tr, ref, robot, record_deviation, f"atlas hip {push:+g}")


@pytest.mark.slow
def test_the_benchmark_times_each_default_law_beside_atr():
    """`balance-opt bench`'s controller figures: every built-in default law alone and ATR, their bounds those
    of perturbation_bounds, each time over ATR's its ratio (no time is asserted)."""
    from balance_opt import Model, Robot, Settings, perturbation_bounds
    from balance_opt.analysis.bench import BENCH_POSE, controller_costs
    from balance_opt.sim import controllers

    model = Model(Robot.atlas())
    out = controller_costs(model, np.array(BENCH_POSE), Settings(), repeats=1)
    assert set(out) == {"atr", *controllers.builtin_names()}
    for name in controllers.builtin_names():
        row = out[name]
        assert row["atr_ratio"] == pytest.approx(row["ms"] / out["atr"]["ms"])
        b = perturbation_bounds(model, np.array(BENCH_POSE), "lqr", tol=0.01, controller=name)
        assert (row["p_plus"], row["p_minus"]) == pytest.approx((b.p_plus, b.p_minus), abs=1e-12)
