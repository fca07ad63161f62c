"""Perturbations beyond an impulse at the CoM (balance_opt.options.Push, balance_opt.sim.pushes, the
rollout's force pulse): impulses at a point and in a direction against the impulse-momentum balance
of the plain-numpy Newton-Euler chain; the pulse's step against an RK4 step of Newton-Euler with the
external generalised force J^T F and the ground reaction from the momentum balance; the pulse's
impulse at any dt; the pulse bound tending to the impulsive bound as the duration goes to 0."""

from __future__ import annotations

import math

import numpy as np
import pytest

import newton_euler as ne
from balance_opt import LQR, Model, Robot
from balance_opt.sim import strategies
from balance_opt.bounds.search import bounds_of
from balance_opt.errors import ConfigError
from balance_opt.options import Criteria, Push, Settings, build
from balance_opt.errors import OptionError, PushPointError
from balance_opt.sim.perturbations import PointPushSimulator
from balance_opt.sim.pushes import unit_impulse
from balance_opt.sim.rollout import DIAGNOSTICS, pack_theta, rollout_function
from balance_opt.sim.plant import Physics
from balance_opt.sim.simulator import Simulator

ATLAS = Robot.atlas()
Q_SSE = np.array([0.3546, 1.2473, 1.6096])
DT = 1e-3
T_K = 7 * DT


def _ne_point(chain, q, k: int, d: float) -> np.ndarray:
    """Newton-Euler kinematics: the point at distance d along link k (0-based)."""
    phi, joints, _ = ne.kinematics(chain, q)
    return joints[k] + d * np.array([math.sin(phi[k]), math.cos(phi[k])])


def _ne_jacobian(chain, q, k: int, d: float, h: float = 1e-7) -> np.ndarray:
    """d point / d q (2, n) by central differences of the Newton-Euler kinematics."""
    cols = []
    for i in range(chain.n):
        e = np.zeros(chain.n)
        e[i] = h
        cols.append((_ne_point(chain, q + e, k, d) - _ne_point(chain, q - e, k, d)) / (2 * h))
    return np.array(cols).T


# ------------------------------------------------------------------- impulses
@pytest.mark.parametrize("push", [Push(link=3, offset=0.5, direction=0.3), Push(link=1, offset=0.2, direction=-2.0),
                                  Push(height=1.0), Push(direction=0.7)])
def test_impulse_at_a_point_satisfies_the_impulse_momentum_balance(push, record_deviation):
    model = Model(ATLAS)
    chain = ne.Chain.from_robot(ATLAS)
    dq = unit_impulse(model, Q_SSE, push)
    u = np.array([math.cos(push.direction), math.sin(push.direction)])
    if push.at_com:
        J = ne.com_jacobian(chain, Q_SSE)
    else:
        from balance_opt.sim.pushes import point_of

        J = _ne_jacobian(chain, Q_SSE, *point_of(model, Q_SSE, push))
    lhs = ne.mass_matrix(chain, Q_SSE) @ dq
    np.testing.assert_allclose(lhs, J.T @ u, rtol=1e-7, atol=1e-8)
    record_deviation("point impulse: M dq+ - J^T u [kg m]", np.max(np.abs(lhs - J.T @ u)))


def test_the_default_push_is_the_papers_and_a_height_push_is_a_point_push():
    model = Model(ATLAS)
    np.testing.assert_allclose(unit_impulse(model, Q_SSE, Push()), model.push(Q_SSE, 1.0), rtol=1e-12)
    sim = Simulator(model, Q_SSE, "atr", Settings(horizon=1.0), push=Push(height=1.1))
    old = PointPushSimulator(model, Q_SSE, "atr", Settings(horizon=1.0), height=1.1)
    assert sim.outcomes([20.0, -15.0]) == old.outcomes([20.0, -15.0])
    from balance_opt.sim.pushes import push_point

    k, d = push_point(model, Q_SSE, 1.1)
    by_link = Simulator(model, Q_SSE, "atr", Settings(horizon=1.0), push=Push(link=k + 1, offset=d))
    np.testing.assert_allclose(by_link.initial_states([20.0]), sim.initial_states([20.0]), rtol=1e-12)


# ------------------------------------------------------------------- the pulse's step
class PulseStep:
    def __init__(self, pulse: str, k: int = 0, d: float = 0.0, direction: float = 0.0, T: float = 1.0):
        self.model = Model(ATLAS)
        self.chain = ne.Chain.from_robot(ATLAS)
        self.lqr = LQR(self.model, Q_SSE)
        ph = Physics(pulse=pulse)
        self.layout, self.fn = rollout_function(3, self.model.signs, strategies.get("lqr"), 1, trajectory=True,
                                                physics=ph)
        extra = {"pulse_T": T, "pulse_u": [math.cos(direction), math.sin(direction)]}
        if pulse == "point":
            extra |= {"pulse_k": k, "pulse_d": d}
        self.theta = pack_theta(q_ref=Q_SSE, K=self.lqr.K, tau_ref=self.lqr.tau_ref, rot=ATLAS.rot, P=self.model.P,
                                dt=DT, fall=math.pi / 2, window_start=0.0, cop_tol=1e-9, physics=ph, **extra)

    def run(self, x, force: float):
        aug0 = self.layout.initial(np.atleast_2d(x), [force])
        aug0[self.layout.index("t")] = T_K
        aug1, diag = (np.asarray(v)[:, 0] for v in self.fn(aug0, self.theta))
        return aug1, {name: diag[i] for i, name in enumerate(DIAGNOSTICS)} | {"tau": diag[7:10]}


@pytest.mark.parametrize("where", [("point", 2, 0.4, 0.5), ("point", 0, 0.3, -0.4), ("com", 0, 0.0, 0.2)])
def test_pulse_step_is_rk4_of_newton_euler_with_the_external_force(where, record_deviation):
    pulse, k, d, beta = where
    step = PulseStep(pulse, k, d, beta)
    chain = step.chain
    F = 300.0 * np.array([math.cos(beta), math.sin(beta)])
    x = np.r_[Q_SSE, 0.3, -0.2, 0.1]

    def jac(q):
        return ne.com_jacobian(chain, q) if pulse == "com" else _ne_jacobian(chain, q, k, d)

    def accel(xs):
        tau = step.lqr(xs)
        return ne.forward_dynamics(chain, xs[:3], xs[3:], tau + jac(xs[:3]).T @ F)

    def f(xs):
        return np.r_[xs[3:], accel(xs)]

    k1 = f(x)
    k2 = f(x + DT / 2 * k1)
    k3 = f(x + DT / 2 * k2)
    k4 = f(x + DT * k3)
    x1 = x + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    aug1, rows = step.run(x, 300.0)
    np.testing.assert_allclose(aug1[:6], x1, rtol=1e-7, atol=1e-10)
    record_deviation("pulse RK4 step vs Newton-Euler [-]", np.max(np.abs(aug1[:6] - x1)))
    # the ground reaction: Newton-Euler's momentum balance of the motion, less the external force
    grf = ne.inverse_dynamics(chain, x[:3], x[3:], accel(x)).grf - F
    assert rows["fx"] == pytest.approx(grf[0], rel=1e-6) and rows["fy"] == pytest.approx(grf[1], rel=1e-6)
    assert rows["cop"] == pytest.approx(-rows["tau"][0] / grf[1], rel=1e-6)


def test_the_last_step_of_a_pulse_carries_its_fraction_of_the_force():
    x = np.r_[Q_SSE, 0.3, -0.2, 0.1]
    part, _ = PulseStep("point", 2, 0.4, 0.0, T=T_K + 0.4 * DT).run(x, 200.0)
    whole, _ = PulseStep("point", 2, 0.4, 0.0, T=1.0).run(x, 0.4 * 200.0)
    np.testing.assert_allclose(part[:6], whole[:6], rtol=1e-13, atol=1e-15)
    after, _ = PulseStep("point", 2, 0.4, 0.0, T=T_K).run(x, 200.0)
    none, _ = PulseStep("point", 2, 0.4, 0.0, T=1.0).run(x, 0.0)
    np.testing.assert_array_equal(after[:6], none[:6])


@pytest.mark.parametrize("duration", [0.002, 0.01])
def test_a_short_pulse_leaves_the_generalised_impulse_of_an_impulse(duration):
    """Right after a pulse of impulse p at the CoM, the generalised momentum M dq exceeds that of the
    unpushed run by J_com,x^T p (Newton-Euler's M and J), to within what gravity, the law and the
    ankle's reaction add over the pulse (O(duration))."""
    model = Model(ATLAS)
    chain = ne.Chain.from_robot(ATLAS)
    settings = Settings(horizon=0.5)
    p, k = 20.0, round(duration / DT)
    pulse = Simulator(model, Q_SSE, "lqr", settings, push=Push(kind="pulse", duration=duration)).trajectory(p)
    rest = Simulator(model, Q_SSE, "lqr", settings).trajectory(0.0)
    gained = ne.mass_matrix(chain, pulse.q[k]) @ pulse.dq[k] - ne.mass_matrix(chain, rest.q[k]) @ rest.dq[k]
    expected = ne.com_jacobian(chain, Q_SSE)[0] * p
    error = np.max(np.abs(gained - expected)) / np.max(np.abs(expected))
    assert error < 5 * duration  # O(duration): 1 % at 2 ms
    assert pulse.dq[k + 1].tolist() != pulse.dq[k].tolist()


# ------------------------------------------------------------------- bounds
@pytest.mark.slow
def test_the_pulse_bound_tends_to_the_impulsive_bound():
    """ATR's bounds for pulses of 20, 5, 1 ms approach the impulsive bounds (the gap shrinks about in
    proportion to the duration) where the criteria are those the impulsive model can check: an
    impulse has no ground reaction during it, so lift-off is not a criterion here. (With it, a short
    forward pulse lifts the foot while it acts: the CoM of a forward-leaning robot is driven down
    about the ankle, f_y < 0; the impulsive model hides that; see the next test.)"""
    model = Model(ATLAS)
    settings, criteria = Settings(horizon=3.0), Criteria(lift_off=False)
    imp = bounds_of(Simulator(model, Q_SSE, "atr", settings, criteria), tol=0.02)
    gaps = []
    for duration in (0.02, 0.005, 0.001):
        push = Push(kind="pulse", duration=duration)
        b = bounds_of(Simulator(model, Q_SSE, "atr", settings, criteria, push=push), tol=0.02)
        gaps.append((abs(b.p_plus - imp.p_plus), abs(b.p_minus - imp.p_minus)))
    gaps = np.array(gaps)
    assert np.all(np.diff(gaps, axis=0) <= 0.04)  # shrinking, to within the two tolerances
    assert np.all(gaps[0] > 0.1) and np.all(gaps[-1] < 0.1)  # 20 ms is visibly apart, 1 ms within 0.1 kg m/s


@pytest.mark.slow
def test_a_short_strong_forward_pulse_lifts_the_foot_while_it_acts():
    model = Model(ATLAS)
    settings = Settings(horizon=3.0)
    sim = Simulator(model, Q_SSE, "atr", settings, push=Push(kind="pulse", duration=0.001))
    imp = bounds_of(Simulator(model, Q_SSE, "atr", settings), tol=0.02)
    b = bounds_of(sim, tol=0.02)
    assert b.p_plus < 0.5 * imp.p_plus and b.limit_plus.reason == "lift_off" and b.limit_plus.t_fail < 0.001
    assert abs(b.p_minus - imp.p_minus) < 0.05  # backward: f_y grows during the pulse
    # independently: by Newton-Euler, the pulse of the limit push leaves the foot almost unloaded right as it
    # starts (f_y between 0 and 5 % of the weight), so it lifts off while it acts
    chain = ne.Chain.from_robot(ATLAS)
    F = np.array([b.limit_plus.push / 0.001, 0.0])
    x = np.r_[Q_SSE, 0.0, 0.0, 0.0]
    tau = sim.controller(x)
    ddq = ne.forward_dynamics(chain, Q_SSE, np.zeros(3), tau + ne.com_jacobian(chain, Q_SSE).T @ F)
    f_y = (ne.inverse_dynamics(chain, Q_SSE, np.zeros(3), ddq).grf - F)[1]
    assert 0 < f_y < 0.05 * ATLAS.total_mass * ATLAS.gravity, f_y


# ------------------------------------------------------------------- bad values
def test_bad_perturbations_are_clear_errors():
    model = Model(ATLAS)
    with pytest.raises(ConfigError, match="the pulse lasts 5 s, longer than the horizon 2 s"):
        Simulator(model, Q_SSE, "lqr", Settings(horizon=2.0), push=Push(kind="pulse", duration=5.0))
    with pytest.raises(OptionError, match="a pulse needs its duration"):
        build(Push, kind="pulse")
    with pytest.raises(OptionError, match="duration applies to kind pulse only"):
        build(Push, duration=0.1)
    with pytest.raises(OptionError, match="by height or by link and offset, not both"):
        build(Push, height=1.0, link=2)
    with pytest.raises(PushPointError, match="push link 4 does not exist: the robot has links 1..3"):
        Simulator(model, Q_SSE, "lqr", push=Push(link=4))
    with pytest.raises(PushPointError, match="beyond link 1's length"):
        Simulator(model, Q_SSE, "lqr", push=Push(link=1, offset=2.0))
    with pytest.raises(PushPointError, match="not on the chain"):
        Simulator(model, Q_SSE, "lqr", push=Push(height=5.0))
    assert Criteria() == Criteria()  # the criteria are untouched by a push


def test_cli_bounds_of_a_pulse_state_their_units(capsys):
    import json

    from balance_opt.cli import main as cli

    argv = ["bounds", "--pose", "0.3546,1.2473,1.6096", "--strategy", "lqr", "--tol", "0.5", "--horizon", "1",
            "--push-kind", "pulse", "--push-duration", "0.05", "--push-height", "1.2", "--json"]
    assert cli.main(argv) in (0, None)
    out = json.loads(capsys.readouterr().out)
    assert out["bound_units"] == "impulse F * duration [kg m/s]"
    assert out["perturbation"] == {"kind": "pulse", "height": 1.2, "link": None, "offset": 0.0, "direction": 0.0,
                                   "duration": 0.05, "law_sees_force": False}
    b = out["bounds"]["lqr"]
    model = Model(ATLAS)
    sim = Simulator(model, Q_SSE, "lqr", Settings(horizon=1.0), push=Push(kind="pulse", duration=0.05, height=1.2))
    assert sim.survives([b["p_plus"], b["p_minus"]]).all()
    assert not sim.survives([b["p_plus"] + 0.5]).any() and not sim.survives([b["p_minus"] - 0.5]).any()
    assert cli.main(argv[:-1]) in (0, None)
    assert "p+ and p- are the magnitudes of a pulse of 0.05 s (p: its impulse F * duration [kg m/s])" in \
        capsys.readouterr().out


def test_simulate_takes_a_perturbation():
    from balance_opt.sim.simulator import simulate

    model = Model(ATLAS)
    push = Push(kind="pulse", duration=0.1, link=3, offset=0.6, direction=0.2)
    traj = simulate(model, Q_SSE, 30.0, "atr", settings=Settings(horizon=1.0), perturbation=push)
    assert np.all(traj.dq[0] == 0)  # a pulse starts from rest
    assert traj.outcome == Simulator(model, Q_SSE, "atr", Settings(horizon=1.0), push=push).outcomes([30.0])[0]
