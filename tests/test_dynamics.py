"""The symbolic model (balance_opt.dynamics.model) against independent routes:
a plain-numpy recursive Newton-Euler, energy conservation, statics, and
one-link formulas worked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import newton_euler as ne
from balance_opt import Link, Model, Robot

TOL = 1e-9


def _cases():
    cases = [pytest.param(Robot.atlas(), id="atlas")]
    for n in (1, 2, 3, 4):
        for seed in (0, 1, 2):
            rng = np.random.default_rng(1000 * n + seed)
            cases.append(pytest.param(ne.random_robot(rng, n), id=f"random-n{n}-seed{seed}"))
    # make sure both signs of the ankle joint and mixed signs are covered whatever the seeds draw
    cases.append(pytest.param(ne.random_robot(np.random.default_rng(7), 1, signs=[-1]), id="random-n1-negative"))
    cases.append(pytest.param(ne.random_robot(np.random.default_rng(8), 4, signs=[-1, 1, -1, 1]), id="random-n4-alternating"))
    # CoMs off the joint-to-joint lines (com_perp, the converted URDF models)
    for n in (1, 2, 3, 4):
        rng = np.random.default_rng(5000 + n)
        cases.append(pytest.param(ne.random_robot(rng, n, perp=True), id=f"random-n{n}-perpendicular-com"))
    return cases


ROBOTS = _cases()


def rel_dev(a, b) -> float:
    """Largest deviation, relative to the reference's magnitude when that exceeds 1."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, (a.shape, b.shape)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def random_states(rng, n, count, q_range=math.pi, dq_range=3.0, ddq_range=5.0):
    return (rng.uniform(-q_range, q_range, (count, n)), rng.uniform(-dq_range, dq_range, (count, n)),
            rng.uniform(-ddq_range, ddq_range, (count, n)))


def near_upright_states(rng, chain, count, min_fy_fraction=0.3):
    """States whose vertical GRF is safely positive (so the CoP is well defined)."""
    out = []
    while len(out) < count:
        q, dq, ddq = (rng.uniform(-0.6, 0.6, chain.n), rng.uniform(-1, 1, chain.n), rng.uniform(-2, 2, chain.n))
        res = ne.inverse_dynamics(chain, q, dq, ddq)
        if res.grf[1] > min_fy_fraction * chain.m.sum() * chain.g:
            out.append((q, dq, ddq, res))
    return out


# --------------------------------------------------- the reference itself
@pytest.mark.parametrize("robot", ROBOTS)
def test_newton_euler_torques_do_the_work_of_the_energy_rate(robot):
    """Virtual work: along any motion, d(T + V)/dt = tau . dq, with tau = -s u from Newton-Euler
    and T, V from positions and velocities. This fixes the sign tau_k = -s_k u_k independently."""
    chain = ne.Chain.from_robot(robot)
    rng = np.random.default_rng(11)
    h = 1e-3
    for q, dq, ddq in zip(*random_states(rng, chain.n, 5)):
        tau = ne.inverse_dynamics(chain, q, dq, ddq).tau

        def E(t):
            return sum(ne.energy(chain, q + dq * t + 0.5 * ddq * t**2, dq + ddq * t))

        rate = (-E(2 * h) + 8 * E(h) - 8 * E(-h) + E(-2 * h)) / (12 * h)
        power = tau @ dq
        assert abs(rate - power) <= 1e-6 * max(1.0, abs(power), abs(E(0))), (rate, power)


@pytest.mark.parametrize("robot", ROBOTS)
def test_newton_euler_mass_matrix_is_symmetric_positive_definite(robot):
    chain = ne.Chain.from_robot(robot)
    rng = np.random.default_rng(12)
    for q in rng.uniform(-math.pi, math.pi, (5, chain.n)):
        M = ne.mass_matrix(chain, q)
        assert np.allclose(M, M.T, rtol=1e-12, atol=1e-12 * np.abs(M).max())
        assert np.linalg.eigvalsh(0.5 * (M + M.T)).min() > 0


# ------------------------------------------------- Eq. (1) against Newton-Euler
@pytest.mark.parametrize("robot", ROBOTS)
def test_equations_of_motion_match_newton_euler(robot, record_deviation):
    """M, H, Phi of the Lagrangian model equal the Newton-Euler columns (ddq = e_j; ddq = 0; g = 0)."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    rng = np.random.default_rng(21)
    for q, dq, ddq in zip(*random_states(rng, chain.n, 10)):
        for name, got, want in (
            ("M", model.M(q), ne.mass_matrix(chain, q)),
            ("H", model.H(q, dq), ne.coriolis_terms(chain, q, dq)),
            ("Phi", model.Phi(q), ne.gravity_terms(chain, q)),
            ("inverse dynamics", model.M(q) @ ddq + model.H(q, dq) + model.Phi(q),
             ne.inverse_dynamics(chain, q, dq, ddq).tau),
        ):
            dev = record_deviation(f"Newton-Euler: {name}", rel_dev(got, want))
            assert dev < TOL, (name, got, want)


@pytest.mark.parametrize("robot", ROBOTS)
def test_forward_dynamics_inverts_newton_euler(robot, record_deviation):
    """Model.ddq of the Newton-Euler torques gives back the accelerations we started from."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    rng = np.random.default_rng(22)
    for q, dq, ddq in zip(*random_states(rng, chain.n, 10)):
        tau = ne.inverse_dynamics(chain, q, dq, ddq).tau
        dev = record_deviation("Newton-Euler: ddq", rel_dev(model.ddq(q, dq, tau), ddq))
        assert dev < TOL


@pytest.mark.parametrize("n", [1, 2, 3, 6, 8])
def test_the_mass_matrix_solve_is_numpys_solve(n):
    """spd_solve (the LDL^T factorisation every compiled evaluation of the dynamics runs) against numpy's
    LU solve on random symmetric positive definite matrices, several right-hand sides, one of them
    ill-conditioned (condition number about 1e8), reading only the lower triangle."""
    import casadi as ca

    from balance_opt.dynamics.model import spd_solve

    M_sym, b_sym = ca.SX.sym("M", n, n), ca.SX.sym("b", n, 3)
    f = ca.Function("f", [M_sym, b_sym], [spd_solve(M_sym, b_sym)])
    rng = np.random.default_rng(n)
    for spread in (1.0, 1e8):
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        M = Q @ np.diag(np.geomspace(1.0, spread, n)) @ Q.T
        b = rng.normal(size=(n, 3))
        upper_junk = np.triu(rng.normal(size=(n, n)), 1)  # not read
        got = np.asarray(f(np.tril(M) + upper_junk, b))
        want = np.linalg.solve(M, b)
        assert np.abs(got - want).max() <= 1e-12 * spread * np.abs(want).max(), (spread, got, want)


@pytest.mark.parametrize("robot", ROBOTS)
def test_ground_reaction_force_is_the_force_the_foot_transmits(robot, record_deviation):
    """Eq. (2): the GRF equals the Newton-Euler base force f_1 at the ankle."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    rng = np.random.default_rng(23)
    for q, dq, ddq in zip(*random_states(rng, chain.n, 10)):
        res = ne.inverse_dynamics(chain, q, dq, ddq)
        dev = record_deviation("Newton-Euler: GRF", rel_dev(model.grf(q, dq, res.tau), res.grf))
        assert dev < TOL


@pytest.mark.parametrize("robot", ROBOTS)
def test_cop_follows_from_the_moment_balance_of_the_foot(robot, record_deviation):
    """Eq. (3) with our signs: xi = u_1 / f_y with u_1 the physical ankle torque on the shank."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    rng = np.random.default_rng(24)
    for q, dq, _, res in near_upright_states(rng, chain, 10):
        dev = record_deviation("Newton-Euler: CoP [m]", abs(model.cop(q, dq, res.tau) - res.cop) / max(1.0, abs(res.cop)))
        assert dev < TOL


@pytest.mark.parametrize("robot", ROBOTS)
def test_kinematics_match_numpy(robot, record_deviation):
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    rng = np.random.default_rng(25)
    for q in rng.uniform(-math.pi, math.pi, (5, chain.n)):
        _, joints, coms = ne.kinematics(chain, q)
        for name, got, want in (
            ("joints", model.joint_positions(q), joints),
            ("link CoMs", model.link_coms(q), coms),
            ("CoM", model.com(q), ne.com(chain, q)),
            ("CoM Jacobian", model.com_jacobian(q), ne.com_jacobian(chain, q)),
        ):
            dev = record_deviation(f"numpy kinematics: {name}", rel_dev(got, want))
            assert dev < TOL, name


# ------------------------------------------------------------------- energy
@pytest.mark.parametrize("robot", ROBOTS)
def test_model_energy_is_kinetic_plus_potential(robot, record_deviation):
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    rng = np.random.default_rng(31)
    for q, dq, _ in zip(*random_states(rng, chain.n, 10)):
        dev = record_deviation("numpy energy vs Model.energy", rel_dev(model.energy(q, dq), sum(ne.energy(chain, q, dq))))
        assert dev < TOL


ENERGY_ROBOTS = [ROBOTS[0]] + [p for p in ROBOTS if p.id in ("random-n1-seed0", "random-n2-seed0", "random-n4-alternating")]


@pytest.mark.parametrize("robot", ENERGY_ROBOTS)
def test_unforced_chain_conserves_energy(robot, record_deviation):
    """Integrate M ddq + H + Phi = 0 for 2 s (DOP853, rtol = atol = 1e-12): T + V stays put,
    both as Model.energy and as computed in numpy from positions and velocities."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    n = model.n
    rng = np.random.default_rng(32)
    q0, dq0 = rng.uniform(-0.5, 0.5, n), rng.uniform(-1.5, 1.5, n)
    zero = np.zeros(n)

    def rhs(_t, x):
        return np.r_[x[n:], model.ddq(x[:n], x[n:], zero)]

    sol = solve_ivp(rhs, (0.0, 2.0), np.r_[q0, dq0], method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    qs, dqs = sol.y[:n].T, sol.y[n:].T
    assert np.ptp(qs, axis=0).max() > 0.1  # the chain really moved
    E_model = model.energy(qs, dqs)
    E_numpy = np.array([sum(ne.energy(chain, q, dq)) for q, dq in zip(qs, dqs)])
    E0 = E_numpy[0]
    scale = chain.m.sum() * chain.g * chain.l.sum()
    assert abs(E0) > 0.05 * scale  # a meaningful relative measure
    drift_model = record_deviation("energy drift, Model.energy (relative)", np.max(np.abs(E_model - E0)) / abs(E0))
    drift_numpy = record_deviation("energy drift, numpy energy (relative)", np.max(np.abs(E_numpy - E0)) / abs(E0))
    assert drift_model < 1e-6
    assert drift_numpy < 1e-6
    assert rel_dev(E_model, E_numpy) < TOL


# ------------------------------------------------------------------ statics
@pytest.mark.parametrize("robot", ROBOTS)
def test_static_pose_has_cop_under_com(robot, record_deviation):
    """Holding a pose at rest (tau = Phi(q), dq = 0): no acceleration, GRF = weight, CoP = x of the CoM."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    rng = np.random.default_rng(41)
    zero = np.zeros(chain.n)
    for q in rng.uniform(-0.8, 0.8, (25, chain.n)):
        tau = model.Phi(q)
        assert rel_dev(model.ddq(q, zero, tau), zero) < TOL
        assert rel_dev(model.grf(q, zero, tau), np.array([0.0, chain.m.sum() * chain.g])) < TOL
        x_com = ne.com(chain, q)[0]
        dev = record_deviation("statics: |CoP - x_com| [m]", abs(model.cop(q, zero, tau) - x_com))
        assert dev < TOL


# -------------------------------------------------------- one link by hand
ONE_LINK = dict(m=12.0, Jc=0.4, l=0.9, lc=0.55, g=9.81)
ONE_LINK_STATES = [(0.0, 0.0, 3.0), (0.12, -0.7, -40.0), (-0.3, 1.3, 15.0), (0.5, 0.2, -60.0)]


def _one_link(sign):
    p = ONE_LINK
    robot = Robot(links=(Link(p["m"], p["Jc"], p["l"], p["lc"], sign=sign),), gravity=p["g"])
    return Model(robot), p["m"], p["Jc"], p["lc"], p["g"], p["Jc"] + p["m"] * p["lc"] ** 2


@pytest.mark.parametrize("sign", [1, -1])
@pytest.mark.parametrize("th, dth, tau", ONE_LINK_STATES)
def test_one_link_pendulum_by_hand(sign, th, dth, tau):
    """phi = s th, CoM at (s lc sin th, lc cos th): T = I_a dth^2 / 2, V = m g lc cos th,
    so M = I_a = Jc + m lc^2, H = 0, Phi = -m g lc sin th, ddth = (tau - Phi) / I_a."""
    model, m, Jc, lc, g, Ia = _one_link(sign)
    Phi = -m * g * lc * math.sin(th)
    ddth = (tau - Phi) / Ia
    assert model.M([th]) == pytest.approx(np.array([[Ia]]), rel=1e-12)
    assert model.H([th], [dth]) == pytest.approx(np.array([0.0]), abs=1e-12)
    assert model.Phi([th]) == pytest.approx(np.array([Phi]), rel=1e-12, abs=1e-12)
    assert model.ddq([th], [dth], [tau]) == pytest.approx(np.array([ddth]), rel=1e-12)
    assert model.com([th]) == pytest.approx(np.array([sign * lc * math.sin(th), lc * math.cos(th)]), abs=1e-14)
    E = 0.5 * Ia * dth**2 + m * g * lc * math.cos(th)
    assert model.energy([th], [dth]) == pytest.approx(E, rel=1e-12)


@pytest.mark.parametrize("sign", [1, -1])
@pytest.mark.parametrize("th, dth, tau", ONE_LINK_STATES)
def test_one_link_grf_and_cop_by_hand(sign, th, dth, tau):
    """f = m a_com + m g e_y with a_com the second derivative of (s lc sin th, lc cos th);
    the foot's moment balance gives CoP = -s tau / f_y."""
    model, m, Jc, lc, g, Ia = _one_link(sign)
    ddth = (tau + m * g * lc * math.sin(th)) / Ia
    fx = m * sign * lc * (ddth * math.cos(th) - dth**2 * math.sin(th))
    fy = m * g + m * lc * (-ddth * math.sin(th) - dth**2 * math.cos(th))
    assert model.grf([th], [dth], [tau]) == pytest.approx(np.array([fx, fy]), rel=1e-12, abs=1e-10)
    assert model.cop([th], [dth], [tau]) == pytest.approx(-sign * tau / fy, rel=1e-12, abs=1e-14)
    # and the Newton-Euler reference agrees with the hand formulas too
    res = ne.inverse_dynamics(ne.Chain.from_robot(model.robot), [th], [dth], [ddth])
    assert res.tau == pytest.approx(np.array([tau]), rel=1e-12, abs=1e-10)
    assert res.grf == pytest.approx(np.array([fx, fy]), rel=1e-12, abs=1e-10)


@pytest.mark.parametrize("sign", [1, -1])
@pytest.mark.parametrize("th, dth, tau", ONE_LINK_STATES)
@pytest.mark.parametrize("xi", [-0.04, 0.03, 0.18])
def test_one_link_atr_and_utr_by_hand(sign, th, dth, tau, xi):
    """f_y is affine in tau: f_y = A0 - c tau, c = m lc sin th / I_a,
    A0 = m g - m lc dth^2 cos th + c Phi. CoP = xi <=> -s tau = xi (A0 - c tau)
    <=> tau_ATR = xi A0 / (xi c - s); for one link UTR's alpha = tau_ATR / tau."""
    model, m, Jc, lc, g, Ia = _one_link(sign)
    Phi = -m * g * lc * math.sin(th)
    c = m * lc * math.sin(th) / Ia
    A0 = m * g - m * lc * dth**2 * math.cos(th) + c * Phi
    tau_atr = xi * A0 / (xi * c - sign)
    assert model.atr([th], [dth], [tau], xi) == pytest.approx(np.array([tau_atr]), rel=1e-12)
    assert model.utr([th], [dth], [tau], xi) == pytest.approx(tau_atr / tau, rel=1e-12)


@pytest.mark.parametrize("sign", [1, -1])
@pytest.mark.parametrize("th", [0.0, 0.1, -0.25, 0.6])
@pytest.mark.parametrize("p", [5.0, -12.0])
def test_one_link_push_by_hand(sign, th, p):
    """An impulse p along +x at the CoM (x_c, y_c) changes the angular momentum about the ankle
    by -y_c p (about z); I_a omega_z = -y_c p and omega_z = -dphi give dphi = p y_c / I_a,
    dth = s dphi. Right after the push the CoM moves with lc dphi (cos phi, -sin phi)."""
    model, m, Jc, lc, g, Ia = _one_link(sign)
    x_c, y_c = sign * lc * math.sin(th), lc * math.cos(th)
    dphi = p * y_c / Ia
    dq = model.push([th], p)
    assert dq == pytest.approx(np.array([sign * dphi]), rel=1e-12, abs=1e-14)
    v_com = model.com_jacobian([th]) @ dq
    assert v_com == pytest.approx(np.array([y_c**2 * p / Ia, -x_c * y_c * p / Ia]), rel=1e-12, abs=1e-14)
    _, _, _, _, v_numpy = ne.kinematics(ne.Chain.from_robot(model.robot), [th], dq)
    assert v_numpy[0] == pytest.approx(v_com, rel=1e-12, abs=1e-14)


# ---------------------------------------------------------------- ATR, UTR
def _controls(rng, model, q, chain):
    """Default-like torques: hold the pose plus a disturbance."""
    tau = model.Phi(q) + rng.uniform(-20, 20, chain.n)
    while abs(tau[0]) < 1.0:
        tau[0] += 5.0
    return tau


@pytest.mark.parametrize("robot", ROBOTS)
def test_atr_puts_the_cop_on_the_target(robot, record_deviation):
    """ATR changes tau_1 only, and the CoP of the adapted torques is xi - by the model's CoP
    and by Newton-Euler (forward dynamics, then the foot's moment balance)."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    rng = np.random.default_rng(51)
    for q, dq, _, _ in near_upright_states(rng, chain, 8):
        tau = _controls(rng, model, q, chain)
        xi = rng.uniform(*robot.rot)
        tau_atr = model.atr(q, dq, tau, xi)
        assert tau_atr.shape == (chain.n,)
        np.testing.assert_array_equal(tau_atr[1:], tau[1:])
        assert abs(model.cop(q, dq, tau_atr) - xi) < TOL
        ddq = ne.forward_dynamics(chain, q, dq, tau_atr)
        res = ne.inverse_dynamics(chain, q, dq, ddq)
        dev = record_deviation("ATR: |CoP_NE(tau_ATR) - xi| [m]", abs(res.cop - xi))
        assert dev < TOL


@pytest.mark.parametrize("robot", ROBOTS)
def test_utr_puts_the_cop_on_the_target(robot, record_deviation):
    """UTR scales all torques by alpha; the CoP of alpha tau is xi (model and Newton-Euler)."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    rng = np.random.default_rng(52)
    for q, dq, _, _ in near_upright_states(rng, chain, 8):
        tau = _controls(rng, model, q, chain)
        xi = rng.uniform(*robot.rot)
        alpha = model.utr(q, dq, tau, xi)
        assert np.ndim(alpha) == 0
        assert abs(model.cop(q, dq, alpha * tau) - xi) < TOL
        ddq = ne.forward_dynamics(chain, q, dq, alpha * tau)
        res = ne.inverse_dynamics(chain, q, dq, ddq)
        dev = record_deviation("UTR: |CoP_NE(alpha tau) - xi| [m]", abs(res.cop - xi))
        assert dev < TOL


# -------------------------------------------------------------------- push
@pytest.mark.parametrize("robot", ROBOTS)
def test_push_generalised_impulse_is_com_jacobian_times_impulse(robot, record_deviation):
    """M(q) dq+ = J_com,x(q)^T p with M from Newton-Euler and J_com from numpy kinematics."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    rng = np.random.default_rng(61)
    for q in rng.uniform(-0.8, 0.8, (8, chain.n)):
        p = rng.uniform(-30, 30)
        dq = model.push(q, p)
        want = ne.com_jacobian(chain, q)[0] * p
        dev = record_deviation("push: M dq+ - J_x^T p", rel_dev(ne.mass_matrix(chain, q) @ dq, want))
        assert dev < TOL


@pytest.mark.parametrize("robot", ROBOTS)
def test_push_gives_the_angular_momentum_of_an_impulse_at_the_com(robot):
    """Angular momentum about the ankle right after the push (numpy, from velocities) is r_com x p = -y_com p."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    rng = np.random.default_rng(62)
    for q in rng.uniform(-0.8, 0.8, (5, chain.n)):
        p = rng.uniform(-30, 30)
        dq = model.push(q, p)
        _, _, coms, dphi, vcoms = ne.kinematics(chain, q, dq)
        L = sum(chain.m[i] * (coms[i, 0] * vcoms[i, 1] - coms[i, 1] * vcoms[i, 0]) - chain.J[i] * dphi[i]
                for i in range(chain.n))
        y_com = ne.com(chain, q)[1]
        assert L == pytest.approx(-y_com * p, rel=1e-10, abs=1e-10)


# ------------------------------------------------------------ locked joints
@pytest.mark.parametrize("robot", ROBOTS)
def test_locked_model_keeps_mass_com_and_inertia_about_the_ankle(robot):
    """The joint-locked one-link model has the chain's total mass, CoM and inertia about the ankle
    (e^T M e with e = (1, 0, ..., 0) = sum J_i + m_i |c_i|^2), and its gravity term is
    Phi = dV/dtheta = -m_total g x_com."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    rng = np.random.default_rng(71)
    e = np.eye(chain.n)[0]
    for q in rng.uniform(-0.6, 0.6, (5, chain.n)):
        locked = model.locked(q)
        q_l = model.locked_pose(q)
        assert locked.n == 1 and q_l.shape == (1,)
        com = ne.com(chain, q)
        assert locked.com(q_l) == pytest.approx(com, rel=1e-12, abs=1e-14)
        assert locked.robot.total_mass == pytest.approx(chain.m.sum(), rel=1e-14)
        _, _, coms = ne.kinematics(chain, q)
        I_ankle = float(np.sum(chain.J + chain.m * np.sum(coms**2, axis=1)))
        assert e @ ne.mass_matrix(chain, q) @ e == pytest.approx(I_ankle, rel=1e-12)
        assert locked.M(q_l)[0, 0] == pytest.approx(I_ankle, rel=1e-12)
        m_g_x = chain.m.sum() * chain.g * com[0]
        assert locked.Phi(q_l) == pytest.approx(np.array([-m_g_x]), rel=1e-10, abs=1e-9)
        # the same torque the chain's ankle needs about the whole-body lean (s_1 converts the joint sign)
        assert locked.Phi(q_l)[0] == pytest.approx(chain.s[0] * ne.gravity_terms(chain, q)[0], rel=1e-10, abs=1e-9)
        # a push on the lumped link: dtheta = p y_com / I_ankle
        assert locked.push(q_l, 10.0) == pytest.approx(np.array([10.0 * com[1] / I_ankle]), rel=1e-12)


# ----------------------------------------------------------------- batching
@pytest.mark.parametrize("robot", ROBOTS)
def test_batched_calls_equal_looped_single_calls(robot):
    model = Model(robot)
    n, B = model.n, 5
    rng = np.random.default_rng(81)
    q, dq = rng.uniform(-0.6, 0.6, (B, n)), rng.uniform(-1, 1, (B, n))
    tau = model.Phi(q) + rng.uniform(-10, 10, (B, n))
    xi, p = rng.uniform(-0.04, 0.18, B), rng.uniform(-20, 20, B)
    calls = {
        "M": (q,), "H": (q, dq), "Phi": (q,), "ddq": (q, dq, tau), "grf": (q, dq, tau), "cop": (q, dq, tau),
        "atr": (q, dq, tau, xi), "utr": (q, dq, tau, xi), "push": (q, p), "energy": (q, dq), "com": (q,),
        "com_jacobian": (q,), "joint_positions": (q,), "link_coms": (q,), "effort": (q,),
    }
    for name, args in calls.items():
        method = getattr(model, name)
        batched = np.asarray(method(*args))
        looped = np.stack([np.asarray(method(*(a[b] for a in args))) for b in range(B)])
        assert batched.shape == looped.shape, name
        np.testing.assert_allclose(batched, looped, rtol=1e-13, atol=1e-13, err_msg=name)
    # a scalar target broadcast over the batch
    np.testing.assert_allclose(model.atr(q, dq, tau, 0.1), np.stack([model.atr(q[b], dq[b], tau[b], 0.1) for b in range(B)]),
                               rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("robot", [ROBOTS[0], ROBOTS[1]], ids=["atlas", "n1"])
def test_single_calls_return_one_entry_per_link(robot):
    """Vector results have shape (n,) - also for one link - and scalar results are numbers."""
    model = Model(robot)
    n = model.n
    q = np.full(n, 0.1)
    z = np.zeros(n)
    for value in (model.H(q, z), model.Phi(q), model.ddq(q, z, z), model.atr(q, z, model.Phi(q), 0.1), model.push(q, 1.0)):
        assert np.shape(value) == (n,)
    for value in (model.cop(q, z, model.Phi(q)), model.utr(q, z, model.Phi(q), 0.1), model.energy(q, z)):
        assert np.ndim(value) == 0


def test_wrong_state_shape_is_rejected(atlas):
    model = atlas
    with pytest.raises(ValueError, match=r"q must have 3 entries \(one per link\)"):
        model.Phi([0.1, 0.2])
    with pytest.raises(ValueError, match=r"q must have shape \(3,\) or \(batch, 3\)"):
        model.Phi(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="batch sizes differ"):
        model.H(np.zeros((2, 3)), np.zeros((3, 3)))
