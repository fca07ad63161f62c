"""The default controller: LQR about a standing pose, checked against finite
differences, Newton-Euler, the Riccati equation and one-link closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_are

import newton_euler as ne
from balance_opt import LQR, ControlError, Link, Model, Robot
from balance_opt.dynamics.lqr import linearise

ATLAS_POSES = [
    (0.05, 0.10, 0.05),  # nearly upright
    (0.20, 0.50, 0.30),
    (0.30, 0.90, 0.60),  # crouched
    (0.60, 1.60, 1.00),  # deep squat
]


def _cases():
    cases = [pytest.param(Robot.atlas(), np.array(q), id=f"atlas-{q}") for q in ATLAS_POSES]
    for n, seed in ((1, 0), (2, 1), (4, 2)):
        rng = np.random.default_rng(300 + seed)
        cases.append(pytest.param(ne.random_robot(rng, n), rng.uniform(-0.3, 0.3, n), id=f"random-n{n}"))
    return cases


CASES = _cases()


def fd_linearisation(model: Model, q_ref, h=1e-6):
    """Central finite differences of x' = (dq, Model.ddq(q, dq, tau)) about (q_ref, 0, Phi(q_ref))."""
    n = model.n
    tau_ref = model.Phi(q_ref)

    def f(x, tau):
        return np.r_[x[n:], model.ddq(x[:n], x[n:], tau)]

    x_ref = np.r_[q_ref, np.zeros(n)]
    A = np.column_stack([(f(x_ref + h * e, tau_ref) - f(x_ref - h * e, tau_ref)) / (2 * h) for e in np.eye(2 * n)])
    B = np.column_stack([(f(x_ref, tau_ref + h * e) - f(x_ref, tau_ref - h * e)) / (2 * h) for e in np.eye(n)])
    return A, B


def paper_weights(n):
    return np.diag(np.r_[np.ones(n), np.zeros(n)]), 0.1 * np.eye(n)


# ----------------------------------------------------------- linearisation
@pytest.mark.parametrize("robot, q_ref", CASES)
def test_linearisation_matches_finite_differences_of_the_dynamics(robot, q_ref):
    model = Model(robot)
    A, B = linearise(model, q_ref)
    A_fd, B_fd = fd_linearisation(model, q_ref)
    np.testing.assert_allclose(A, A_fd, rtol=1e-6, atol=1e-6 * max(1.0, np.abs(A_fd).max()))
    np.testing.assert_allclose(B, B_fd, rtol=1e-6, atol=1e-6 * max(1.0, np.abs(B_fd).max()))


@pytest.mark.parametrize("robot, q_ref", CASES)
def test_linearisation_about_rest_is_newton_eulers(robot, q_ref):
    """At rest: A = [[0, I], [-M^-1 dPhi/dq, 0]] and B = [[0], [M^-1]], with M and Phi from Newton-Euler."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    n = model.n
    A, B = linearise(model, q_ref)
    Minv = np.linalg.inv(ne.mass_matrix(chain, q_ref))
    h = 1e-6
    dPhi = np.column_stack([(ne.gravity_terms(chain, q_ref + h * e) - ne.gravity_terms(chain, q_ref - h * e)) / (2 * h)
                            for e in np.eye(n)])
    A_ne = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ dPhi, np.zeros((n, n))]])
    B_ne = np.vstack([np.zeros((n, n)), Minv])
    np.testing.assert_allclose(A, A_ne, rtol=1e-6, atol=1e-6 * np.abs(A_ne).max())
    np.testing.assert_allclose(B, B_ne, rtol=1e-9, atol=1e-9 * np.abs(B_ne).max())


# --------------------------------------------------------------------- LQR
@pytest.mark.parametrize("robot, q_ref", CASES)
def test_lqr_closed_loop_is_stable(robot, q_ref):
    """eig(A - B K) in the open left half-plane, with A, B by finite differences."""
    model = Model(robot)
    lqr = LQR(model, q_ref)
    A_fd, B_fd = fd_linearisation(model, q_ref)
    eig = np.linalg.eigvals(A_fd - B_fd @ lqr.K)
    assert np.all(eig.real < 0), eig
    assert np.all(np.asarray(lqr.poles).real < 0)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(lqr.A - lqr.B @ lqr.K)), np.sort_complex(lqr.poles),
                               rtol=1e-6, atol=1e-8)
    # the open loop of a standing pose is unstable: the controller has something to do
    assert np.linalg.eigvals(A_fd).real.max() > 0


@pytest.mark.parametrize("robot, q_ref", CASES)
def test_lqr_gain_solves_the_riccati_equation(robot, q_ref):
    """K = R^-1 B^T P with P the stabilising solution of the CARE for the finite-difference A, B."""
    model = Model(robot)
    lqr = LQR(model, q_ref)
    Q, R = paper_weights(model.n)
    np.testing.assert_array_equal(lqr.Q, Q)
    np.testing.assert_array_equal(lqr.R, R)
    A_fd, B_fd = fd_linearisation(model, q_ref)
    P = solve_continuous_are(A_fd, B_fd, Q, R)
    K = np.linalg.solve(R, B_fd.T @ P)
    np.testing.assert_allclose(lqr.K, K, rtol=1e-5, atol=1e-5 * np.abs(K).max())


@pytest.mark.parametrize("robot, q_ref", CASES)
def test_lqr_holds_the_setpoint_with_the_steady_torque(robot, q_ref):
    """At x_ref the default law gives tau = Phi(q_ref), the torque Newton-Euler needs to hold the pose."""
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    lqr = LQR(model, q_ref)
    Phi_ne = ne.gravity_terms(chain, q_ref)
    np.testing.assert_allclose(lqr(lqr.x_ref), Phi_ne, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(lqr.tau_ref, Phi_ne, rtol=1e-12, atol=1e-9)
    # away from the setpoint: tau = Phi(q_ref) - K (x - x_ref), also batched
    rng = np.random.default_rng(3)
    X = lqr.x_ref + rng.normal(scale=0.05, size=(4, 2 * model.n))
    want = np.stack([Phi_ne - lqr.K @ (x - lqr.x_ref) for x in X])
    np.testing.assert_allclose(lqr(X), want, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(lqr(X[0]), want[0], rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("q_ref", [ATLAS_POSES[0], ATLAS_POSES[2]])
def test_default_controller_recovers_from_a_small_push(q_ref, atlas):
    """Nonlinear closed loop: after a small push the state returns to the setpoint."""
    model = atlas
    lqr = LQR(model, np.array(q_ref))
    n = model.n
    dq0 = model.push(lqr.q_ref, 2.0)

    def rhs(_t, x):
        return np.r_[x[n:], model.ddq(x[:n], x[n:], lqr(x))]

    sol = solve_ivp(rhs, (0.0, 6.0), np.r_[lqr.q_ref, dq0], rtol=1e-8, atol=1e-10)
    assert sol.success
    assert np.abs(sol.y[:, -1] - lqr.x_ref).max() < 1e-3
    assert np.abs(sol.y[:, 0] - lqr.x_ref).max() > 1e-2


# -------------------------------------------------------- one-link oracles
def _one_link(sign=1, m=20.0, Jc=0.5, l=1.0, lc=0.6, g=9.81):
    model = Model(Robot(links=(Link(m, Jc, l, lc, sign=sign),), gravity=g))
    return model, m, Jc + m * lc**2, lc, g


@pytest.mark.parametrize("sign", [1, -1])
@pytest.mark.parametrize("th", [0.0, 0.15, -0.3])
@pytest.mark.parametrize("q1, r", [(1.0, 0.1), (10.0, 0.01), (0.5, 2.0)])
def test_one_link_lqr_gain_matches_the_scalar_riccati_solution(sign, th, q1, r):
    """Linearised pendulum: I_a dd(dth) = m g lc cos(th_ref) dth + dtau, so A = [[0, 1], [a, 0]],
    B = [0, b] with a = m g lc cos th / I_a, b = 1 / I_a. With Q = diag(q1, 0), R = r and
    P = [[p1, p2], [p2, p3]] the CARE reads 2 a p2 - b^2 p2^2 / r + q1 = 0 and 2 p2 - b^2 p3^2 / r = 0,
    so p2 = r (a + sqrt(a^2 + q1 b^2 / r)) / b^2, p3 = sqrt(2 p2 r) / b and K = b (p2, p3) / r."""
    model, m, Ia, lc, g = _one_link(sign)
    a, b = m * g * lc * math.cos(th) / Ia, 1.0 / Ia
    p2 = r * (a + math.sqrt(a**2 + q1 * b**2 / r)) / b**2
    p3 = math.sqrt(2 * p2 * r) / b
    K_hand = np.array([[b * p2 / r, b * p3 / r]])
    A, B = np.array([[0.0, 1.0], [a, 0.0]]), np.array([[0.0], [b]])
    Q, R = np.diag([q1, 0.0]), np.array([[r]])
    K_care = np.linalg.solve(R, B.T @ solve_continuous_are(A, B, Q, R))
    np.testing.assert_allclose(K_care, K_hand, rtol=1e-9)

    lqr = LQR(model, np.array([th]), Q=Q, R=R)
    np.testing.assert_allclose(lqr.A, A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(lqr.B, B, rtol=1e-12)
    np.testing.assert_allclose(lqr.K, K_hand, rtol=1e-9)


def test_one_link_lqr_with_no_state_weight_mirrors_the_unstable_pole():
    """Q = 0 on the upright pendulum does *not* fail: the cheapest stabilising law mirrors the
    unstable pole +sqrt(a) to -sqrt(a) (double pole), i.e. K = (2 a / b, 2 sqrt(a) / b)."""
    model, m, Ia, lc, g = _one_link()
    a, b = m * g * lc / Ia, 1.0 / Ia
    lqr = LQR(model, np.array([0.0]), Q=np.zeros((2, 2)))
    np.testing.assert_allclose(lqr.K, [[2 * a / b, 2 * math.sqrt(a) / b]], rtol=1e-6)
    np.testing.assert_allclose(np.sort(lqr.poles.real), [-math.sqrt(a)] * 2, rtol=1e-6)


# ------------------------------------------------------------------ errors
def test_hanging_pendulum_without_state_weight_has_no_lqr_gain():
    """Hanging (theta = pi) the pendulum oscillates: eigenvalues +-i w on the imaginary axis, and
    with Q = 0 they are undetectable, so the Riccati equation has no stabilising solution."""
    model, *_ = _one_link()
    A, _ = linearise(model, [math.pi])
    assert np.allclose(np.linalg.eigvals(A).real, 0.0, atol=1e-9)
    # scipy either finds no stabilising Riccati solution or returns one whose poles sit on the axis
    with pytest.raises(ControlError, match=r"q_ref=\[3.14159\d*\].*(not stabilisable or Q is not detectable|is not stable)"):
        LQR(model, np.array([math.pi]), Q=np.zeros((2, 2)))
    # with the paper's weights the angle is seen and the hanging pose is fine
    assert np.all(LQR(model, np.array([math.pi])).poles.real < 0)


@pytest.mark.parametrize("Q, R", [
    (np.eye(3), None),
    (np.eye(6)[:, :5], None),
    (None, np.eye(2)),
    (None, np.eye(6)),
    (None, 0.1),
])
def test_weights_of_the_wrong_shape_raise(Q, R):
    with pytest.raises(ControlError, match=r"Q must be 6x6 and R 3x3 for this 3-link model"):
        LQR(Model(Robot.atlas()), np.array(ATLAS_POSES[0]), Q=Q, R=R)


@pytest.mark.parametrize("Q, R, message", [
    (None, np.zeros((3, 3)), r"R must be a finite, symmetric positive definite matrix"),
    (None, -0.1 * np.eye(3), r"R must be a finite, symmetric positive definite matrix"),
    (None, np.diag([0.1, 0.1, 0.0]), r"R must be a finite, symmetric positive definite"),
    (None, np.triu(np.ones((3, 3))), r"R must be a finite, symmetric"),
    (-np.eye(6), None, r"Q must be a finite, symmetric positive semi-definite matrix"),
    (np.triu(np.ones((6, 6))), None, r"Q must be a finite, symmetric positive semi-definite"),
    (np.full((6, 6), np.nan), None, r"Q must be a finite"),
])
def test_weights_that_are_not_positive_raise(Q, R, message):
    with pytest.raises(ControlError, match=message):
        LQR(Model(Robot.atlas()), np.array(ATLAS_POSES[0]), Q=Q, R=R)


@pytest.mark.parametrize("robot, q_ref", CASES)
def test_lqr_gain_is_python_controls(robot, q_ref):
    """The scipy Riccati solve behind LQR gives python-control's lqr(..., method="scipy") gain and poles."""
    control = pytest.importorskip("control")
    lqr = LQR(Model(robot), q_ref)
    K, _, poles = control.lqr(lqr.A, lqr.B, lqr.Q, lqr.R, method="scipy")
    np.testing.assert_allclose(lqr.K, K, rtol=1e-9, atol=1e-9 * np.abs(K).max())
    np.testing.assert_allclose(np.sort_complex(lqr.poles), np.sort_complex(poles), rtol=1e-9)


def test_designing_an_lqr_does_not_import_python_control():
    """python-control costs seconds of CPU per process to import; the design needs only scipy."""
    import subprocess
    import sys

    code = ("import sys, numpy as np; from balance_opt import LQR, Model, Robot; "
            "LQR(Model(Robot.atlas()), np.array([0.2, 0.5, 0.3])); print('control' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_lqr_weights_on_link_angles_equal_an_lqr_designed_in_link_angles(atlas, q_sse):
    """coordinates='absolute': Q weighs (phi, dphi) and R the torques conjugate to phi. Independent
    route: transform the linearisation itself to x_phi = T x, u = tau_phi (tau = L^T u), design
    there with python-control, and map the gain back, K = L^T K_phi T."""
    import control as ct
    import scipy.linalg

    from balance_opt.dynamics.lqr import LQR, link_angle_map, linearise

    model, q = atlas, q_sse
    Q = np.diag([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    R = np.diag([0.1, 0.2, 0.05])
    L = link_angle_map(model.signs)
    T = scipy.linalg.block_diag(L, L)
    A, B = linearise(model, q)
    A_phi, B_phi = T @ A @ np.linalg.inv(T), T @ B @ L.T
    K_phi, _, _ = ct.lqr(A_phi, B_phi, Q, R)
    ours = LQR(model, q, Q, R, coordinates="absolute")
    assert np.allclose(ours.K, L.T @ np.asarray(K_phi) @ T, rtol=1e-8, atol=1e-8)
    assert not np.allclose(ours.K, LQR(model, q, Q, R).K, rtol=1e-3)  # the two structures really differ
    with pytest.raises(ControlError, match="coordinates must be 'relative'"):
        LQR(model, q, coordinates="segment")


# ------------------------------------------------------------- LQR design options
def test_lqr_design_defaults_are_the_papers_weights(atlas, q_sse):
    from balance_opt.options import LQRDesign
    from balance_opt.sim.simulator import Simulator

    sim = Simulator(atlas, q_sse, "lqr", lqr=LQRDesign())
    np.testing.assert_array_equal(sim.controller.K, LQR(atlas, q_sse).K)


@pytest.mark.parametrize("coordinates", ["relative", "absolute"])
def test_lqr_design_weights_reach_the_gain_and_solve_the_riccati_equation(atlas, q_sse, coordinates):
    from balance_opt.dynamics.lqr import link_angle_map
    from balance_opt.options import LQRDesign
    from balance_opt.sim.simulator import Simulator

    design = LQRDesign(Q=[2.0, 1.0, 3.0, 0.1, 0.2, 0.1], R=[[0.5, 0.1, 0.0], [0.1, 0.4, 0.0], [0.0, 0.0, 0.3]],
                       coordinates=coordinates)
    Q, R = design.matrices()
    np.testing.assert_array_equal(Q, np.diag([2.0, 1.0, 3.0, 0.1, 0.2, 0.1]))
    K = Simulator(atlas, q_sse, "atr", lqr=design).controller.K
    assert np.max(np.abs(K - LQR(atlas, q_sse).K)) > 1.0  # not the default gain
    # independently: the Riccati equation in the weighed coordinates (x, or phi = L q with tau_phi = L^-T tau)
    A, B = linearise(atlas, q_sse)
    if coordinates == "absolute":
        L = link_angle_map(atlas.signs)
        T = np.kron(np.eye(2), L)
        A, B = T @ A @ np.linalg.inv(T), T @ B @ L.T
        K = np.linalg.inv(L.T) @ K @ np.linalg.inv(T)  # the gain from x_phi to tau_phi
    X = solve_continuous_are(A, B, Q, R)
    np.testing.assert_allclose(K, np.linalg.solve(R, B.T @ X), rtol=1e-7, atol=1e-7)


def test_lqr_design_from_the_command_line_and_bad_weights():
    from balance_opt.cli.main import build_parser
    from balance_opt.cli.flags import option_set_from_args
    from balance_opt.errors import OptionError, UsageError
    from balance_opt.options import LQRDesign, build

    args = build_parser().parse_args(["bounds", "--lqr-Q", "1,1,1,0,0,0", "--lqr-R", "1,0,0;0,2,0;0,0,3",
                                      "--lqr-coordinates", "absolute"])
    design = option_set_from_args(args, LQRDesign, "lqr")
    assert design == LQRDesign(Q=(1.0, 1.0, 1.0, 0.0, 0.0, 0.0), R=((1, 0, 0), (0, 2, 0), (0, 0, 3)),
                               coordinates="absolute")
    assert option_set_from_args(build_parser().parse_args(["bounds"]), LQRDesign, "lqr") == LQRDesign()
    with pytest.raises(UsageError, match="--lqr-R: a full weight matrix must be square"):
        option_set_from_args(build_parser().parse_args(["bounds", "--lqr-R", "1,0;0"]), LQRDesign, "lqr")
    with pytest.raises(OptionError, match="Q: must be a finite number"):
        build(LQRDesign, Q=[1.0, float("nan")])


def test_the_schur_riccati_solution_is_scipys_on_random_robots():
    """The Riccati solution behind every LQR (the Hamiltonian's ordered Schur form and one Newton step)
    against scipy's solve_continuous_are, the solver python-control calls: on 200 random poses of 25 random
    1-5-link robots under random weights the gains agree to 1e-8 and its residual is no larger."""
    import newton_euler as ne
    from balance_opt.dynamics.lqr import riccati

    rng = np.random.default_rng(11)
    checked = 0
    models = [Model(ne.random_robot(rng, 1 + i % 5)) for i in range(25)]
    for i in range(200):
        model = models[i % 25]
        n = model.n
        A, B = linearise(model, rng.uniform(-0.4, 0.4, n))
        Q = np.diag(np.r_[rng.uniform(0.1, 10, n), rng.uniform(0, 1, n)])
        R = np.diag(rng.uniform(0.01, 1, n))
        try:
            X_ref = solve_continuous_are(A, B, Q, R)
        except (ValueError, np.linalg.LinAlgError):
            continue
        X = riccati(A, B, Q, R)
        assert X is not None, i
        K, K_ref = np.linalg.solve(R, B.T @ X), np.linalg.solve(R, B.T @ X_ref)
        np.testing.assert_allclose(K, K_ref, rtol=1e-8, atol=1e-8 * np.abs(K_ref).max(), err_msg=str(i))

        def residual(P):
            return np.abs(A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q).max() / max(1, np.abs(P).max())

        assert residual(X) <= max(10 * residual(X_ref), 1e-12), i
        checked += 1
    assert checked >= 190


def test_no_schur_riccati_solution_where_none_stabilises():
    """Hanging with Q = 0 the Hamiltonian has its eigenvalues on the imaginary axis: no stable subspace of
    dimension n, so scipy's solver decides (and LQR says why, as the test above checks)."""
    from balance_opt.dynamics.lqr import riccati

    model, *_ = _one_link()
    A, B = linearise(model, [math.pi])
    assert riccati(A, B, np.zeros((2, 2)), 0.1 * np.eye(1)) is None


def test_no_schur_riccati_solution_of_numbers_that_are_not_finite():
    """A NaN or an infinity anywhere gives None (scipy's solver then refuses it with its own message)."""
    from balance_opt.dynamics.lqr import riccati

    A, B = linearise(Model(Robot.atlas()), [0.3546, 1.2473, 1.6096])
    Q, R = np.diag(np.r_[np.ones(3), np.zeros(3)]), 0.1 * np.eye(3)
    assert riccati(A, B, Q, R) is not None
    for which in range(4):
        args = [a.copy() for a in (A, B, Q, R)]
        args[which][0, 0] = (math.nan, math.inf, -math.inf, math.nan)[which]
        assert riccati(*args) is None, which
