"""Closed-loop push recovery (balance_opt.sim.simulator) against an independent route.

The oracle is ``tests/closed_loop_reference.py``: the same closed loop (default LQR law,
the Fig. 3 switching law with ATR or UTR) built from the plain-numpy Newton-Euler of
``tests/newton_euler.py`` and integrated by scipy's DOP853 to ~1e-11. Only the gain K
is shared (the controller design is tested in test_control.py).

Tolerances against the reference. The compiled rollout is a fixed-step RK4 with
dt = 1 ms. Where the closed loop is smooth its error is O(dt^4) (~1e-10 here). At a
switch between default and adapted torques the right-hand side has a kink (it is
continuous, because the adapted torques equal the default ones on the RoT edge, but
its slope jumps), and the RK4 step across a kink errs by O(dt^2) times the slope jump;
a few such steps make ~1e-6 rad. The bounds below are that estimate with a margin.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

import balance_opt.dynamics.compiled
import balance_opt.sim.continuous
import balance_opt.sim.rollout
import newton_euler as ne
from balance_opt import LQR, Link, Model, Robot
from balance_opt.bounds.search import bounds_of
from balance_opt.options import Criteria, Settings
from balance_opt.sim.simulator import Simulator, simulate
from closed_loop_reference import ReferenceLoop, check_adaptation, ne_cop

DT = 1e-3
Q_ERR, DQ_ERR = 2e-5, 2e-4  # [rad], [rad/s]
COP_ERR = 2e-6  # [m]
TAU_REL, GRF_REL = 1e-4, 1e-4  # relative to the largest torque / to the weight
EDGE_TOL = 1e-9  # [m]: the adapted CoP is on the edge up to round-off

ATLAS = Robot.atlas()
ONE_LINK = Robot(links=(Link(mass=60.0, inertia=5.0, length=1.0, com=0.9, name="body"),), name="one-link")
Q_SSE = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose of Atlas at y_CoM = 0.76 m
Q_ONE = np.array([0.05])

# case -> (robot, setpoint, a push that makes ATR/UTR adapt for a while [kg m/s], compared span [s])
CASES = {
    "atlas": (ATLAS, Q_SSE, 40.0, 1.0),
    "one-link": (ONE_LINK, Q_ONE, 25.0, 1.0),
}


@lru_cache(maxsize=None)
def model(case: str) -> Model:
    return Model(CASES[case][0])


@lru_cache(maxsize=None)
def simulator(case: str, strategy: str, settings: Settings = Settings(), criteria: Criteria = Criteria()) -> Simulator:
    return Simulator(model(case), CASES[case][1], strategy, settings, criteria)


@lru_cache(maxsize=None)
def trajectory(case: str, strategy: str, push: float, settings: Settings = Settings()):
    return simulator(case, strategy, settings).trajectory(push)


@lru_cache(maxsize=None)
def reference(case: str, strategy: str, push: float, t_end: float, control_period: float | None = None):
    robot, q_ref, _, _ = CASES[case]
    loop = ReferenceLoop(robot, q_ref, LQR(model(case), q_ref).K, strategy, control_period=control_period)
    return loop.run(push, t_end)


def reference_loop(case: str, strategy: str) -> ReferenceLoop:
    robot, q_ref, _, _ = CASES[case]
    return ReferenceLoop(robot, q_ref, LQR(model(case), q_ref).K, strategy)


def compare(tr, ref, robot: Robot, record, topic: str) -> np.ndarray:
    """Assert a Simulator trajectory equals a reference run on the reference's samples;
    returns the mask of samples where both use the same mode."""
    N = len(ref.t)
    assert len(tr.t) >= N and np.allclose(tr.t[:N], ref.t, atol=1e-12)
    D = min(N, len(tr.t) - 1)  # the trajectory's last sample repeats the torques etc. of the one before
    same = tr.mode[:D] == ref.mode[:D]
    # the mode may differ only on a sample right at a switch (integration error decides the branch)
    assert np.count_nonzero(~same) <= 4, np.flatnonzero(~same)
    weight = robot.total_mass * robot.gravity

    def err(field, scale=1.0, mask=same):
        return np.abs(getattr(tr, field)[:D] - getattr(ref, field)[:D])[mask].max() / scale

    errs = {
        "q": (np.abs(tr.q[:N] - ref.q).max(), Q_ERR),
        "dq": (np.abs(tr.dq[:N] - ref.dq).max(), DQ_ERR),
        "tau": (err("tau", np.abs(ref.tau).max()), TAU_REL),
        "tau_default": (err("tau_default", np.abs(ref.tau_default).max(), slice(None)), TAU_REL),
        "cop": (err("cop"), COP_ERR),
        "cop_default": (err("cop_default", mask=slice(None)), COP_ERR),
        "grf": (err("grf", weight), GRF_REL),
        "alpha": (err("alpha"), TAU_REL),  # tau = alpha tau_d
    }
    for name, (err, tol) in errs.items():
        record(f"{topic}: {name} vs reference closed loop", err)
        assert err <= tol, (name, err, tol)
    return same


# ------------------------------------------------- the trajectory itself
@pytest.mark.parametrize("strategy", ["lqr", "atr", "utr"])
@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if c == "atlas" else c for c in CASES])
def test_trajectory_matches_the_independent_closed_loop(case, strategy, record_deviation):
    """q, dq, torques, CoP, GRF, mode and alpha of the compiled RK4 rollout equal the Newton-Euler
    closed loop integrated by scipy, through the adaptation phase and the return to the setpoint."""
    _, _, push, span = CASES[case]
    if case == "atlas" and strategy == "atr":
        span = 4.0  # the whole horizon once; other tests reuse this run
    tr = trajectory(case, strategy, push)
    ref = reference(case, strategy, push, span)
    compare(tr, ref, CASES[case][0], record_deviation, f"{case} {strategy}")
    if strategy == "lqr":
        assert np.all(tr.mode == 0) and np.array_equal(tr.tau, tr.tau_default)
    else:
        # adaptation really happens here, for more than a few steps, in both loops
        assert np.count_nonzero(ref.mode) * DT >= 0.1
        assert np.count_nonzero(tr.mode) * DT >= 0.1
        # and the oracle's own adapted torques put a fresh Newton-Euler CoP on the edge
        loop = reference_loop(case, strategy)
        for k in np.flatnonzero(ref.mode)[::10]:
            assert check_adaptation(loop, np.r_[ref.q[k], ref.dq[k]]) <= 1e-12


def test_one_link_atr_and_utr_are_the_same_law():
    """With a single joint both strategies adapt the only torque so that the CoP is on the edge:
    the same torque, hence the same motion."""
    a = trajectory("one-link", "atr", CASES["one-link"][2])
    u = trajectory("one-link", "utr", CASES["one-link"][2])
    assert np.count_nonzero(a.mode) > 0
    assert np.array_equal(a.mode, u.mode)
    assert np.allclose(a.q, u.q, rtol=0, atol=1e-12) and np.allclose(a.tau, u.tau, rtol=1e-12, atol=1e-9)


def _checked_samples(tr, every=10):
    """All adapting samples and every ``every``-th other one (the last sample repeats the one before)."""
    N = len(tr.t) - 1
    idx = np.unique(np.r_[np.flatnonzero(tr.mode[:N] != 0), np.arange(0, N, every)])
    return idx


@pytest.mark.parametrize("strategy", ["atr", "utr"])
@pytest.mark.parametrize("case", list(CASES))
def test_adapted_cop_sits_on_the_rot_edge_and_default_torques_act_inside(case, strategy, record_deviation):
    """ATR puts the CoP on the edge: while adapting (mode != 0) the applied torques, fed through an
    independent Newton-Euler pass at the sampled state, give a CoP on the violated RoT edge to 1e-9 m,
    and the default torques' CoP lies beyond that edge. While not adapting the applied torques are the
    default law's, Phi(q_ref) - K (x - x_ref), with Phi from Newton-Euler statics, and their CoP is in the RoT."""
    robot, q_ref, push, _ = CASES[case]
    tr = trajectory(case, strategy, push)
    chain = ne.Chain.from_robot(robot)
    lo, hi = robot.rot
    K = LQR(model(case), q_ref).K
    phi_ref = ne.gravity_terms(chain, q_ref)
    n = chain.n
    worst_edge = worst_law = 0.0
    adapting = 0
    for k in _checked_samples(tr):
        q, dq, tau, tau_d, mode = tr.q[k], tr.dq[k], tr.tau[k], tr.tau_default[k], tr.mode[k]
        law = phi_ref - K @ np.r_[q - q_ref, dq]
        worst_law = max(worst_law, np.abs(tau_d - law).max() / np.abs(law).max())
        cop, fy = ne_cop(chain, q, dq, tau)
        cop_d, _ = ne_cop(chain, q, dq, tau_d)
        assert fy > 0
        assert abs(tr.cop[k] - cop) <= EDGE_TOL and abs(tr.cop_default[k] - cop_d) <= EDGE_TOL
        if mode == 0:
            assert np.array_equal(tau, tau_d)
            assert lo - EDGE_TOL <= cop_d <= hi + EDGE_TOL
        else:
            adapting += 1
            edge = hi if mode > 0 else lo
            worst_edge = max(worst_edge, abs(cop - edge))
            assert (cop_d > hi) if mode > 0 else (cop_d < lo)
            if strategy == "atr":
                assert np.array_equal(tau[1:], tau_d[1:]) and tau[0] != tau_d[0]
            else:
                assert 0 <= tr.alpha[k] < 1
                assert np.allclose(tau, tr.alpha[k] * tau_d, rtol=1e-12, atol=0)
    assert adapting >= 100
    record_deviation(f"{case} {strategy}: |NE CoP - RoT edge| while adapting [m]", worst_edge)
    record_deviation(f"{case} {strategy}: default torques vs K law (relative)", worst_law)
    assert worst_edge <= EDGE_TOL
    assert worst_law <= 1e-9


@pytest.mark.slow
def test_run_summaries_agree_with_the_reference():
    """The Outcome's effort, peak CoP and last switch equal the same quantities of the reference run:
    effort = integral of |tau|^2 (Simpson on the 1 ms samples), CoP held at 0.18 m at its peak,
    the last switch where the reference's mode last changes."""
    from scipy.integrate import simpson

    push = CASES["atlas"][2]
    o = trajectory("atlas", "atr", push).outcome
    ref = reference("atlas", "atr", push, 4.0)
    effort = simpson(np.sum(ref.tau**2, axis=1), x=ref.t)
    assert o.effort == pytest.approx(effort, rel=1e-5)
    assert o.peak_cop == pytest.approx(ref.cop.max(), abs=COP_ERR) and o.peak_cop == pytest.approx(0.18, abs=EDGE_TOL)
    last_change = ref.t[np.flatnonzero(np.diff(ref.mode) != 0)[-1] + 1]
    assert o.last_switch_s == pytest.approx(last_change, abs=1.5 * DT)
    assert min(o.cop_range) == pytest.approx(ref.cop.min(), abs=COP_ERR)


# ------------------------------------------------------------ survival
def test_a_small_push_is_survived_by_every_strategy():
    for strategy in ("lqr", "atr", "utr"):
        for o in simulator("atlas", strategy).outcomes([2.0, -2.0]):
            assert o.survived and o.reason == "survived" and o.t_fail is None, (strategy, o)


def test_a_huge_push_is_survived_by_no_strategy():
    for strategy in ("lqr", "atr", "utr"):
        for o in simulator("atlas", strategy).outcomes([400.0, -400.0]):
            assert not o.survived and o.reason != "survived" and o.t_fail is not None, (strategy, o)


FIG5 = {}


def test_fig5_a_push_beyond_the_lqr_bound_is_recovered_by_atr_and_utr_with_the_cop_on_the_toe_edge(record_deviation):
    """The paper's Fig. 5 at the least-effort pose at y_CoM = 0.76 m: a push 20 % above the LQR bound.
    LQR fails at once (its CoP right after the push is beyond 0.18 m, by Newton-Euler); ATR and UTR
    recover, holding the CoP at exactly 0.18 m from the push until the default law takes over."""
    bounds = {s: bounds_of(simulator("atlas", s)) for s in ("lqr", "atr", "utr")}
    FIG5.update(bounds)
    b = bounds["lqr"]
    push = round(1.2 * b.p_plus, 1)
    for s in ("atr", "utr"):
        assert bounds[s].p_plus > push  # the scenario is inside what ATR/UTR survive
    print("\nFig. 5 bounds [kg m/s] at q_ref =", Q_SSE.tolist(), "push", push)
    for s, bs in bounds.items():
        print(f"  {s.upper():4s} p+ = {bs.p_plus:.3f}   p- = {bs.p_minus:.3f}")

    loop = reference_loop("atlas", "lqr")
    x0 = np.r_[Q_SSE, loop.push(push)]
    cop0 = loop.law(x0).cop_default
    assert cop0 > 0.18
    lqr = simulator("atlas", "lqr").outcomes([push])[0]
    assert (lqr.survived, lqr.reason, lqr.t_fail) == (False, "cop_left_rot", 0.0)

    chain = ne.Chain.from_robot(ATLAS)
    for s in ("atr", "utr"):
        tr = trajectory("atlas", s, push)
        assert tr.outcome.survived, tr.outcome
        active = np.flatnonzero(tr.mode[:-1] != 0)
        held = active[-1] + 1
        assert active[0] == 0 and np.array_equal(active, np.arange(held))  # one phase from the push on
        assert np.all(tr.mode[:held] == 1) and held * DT >= 0.02
        assert tr.outcome.last_switch_s == pytest.approx(held * DT, abs=1e-9)
        worst = max(abs(ne_cop(chain, tr.q[k], tr.dq[k], tr.tau[k])[0] - 0.18) for k in range(held))
        record_deviation(f"fig5 {s}: |NE CoP - 0.18 m| while held", worst)
        assert worst <= EDGE_TOL
        assert tr.outcome.peak_cop == pytest.approx(0.18, abs=EDGE_TOL)


# ---------------------------------------------------- failure criteria
def test_lqr_fails_by_cop_leaving_the_rot_on_both_sides():
    b = bounds_of(simulator("atlas", "lqr"))
    loop = reference_loop("atlas", "lqr")
    for p, beyond in ((b.p_plus + b.tol, lambda c: c > 0.18), (b.p_minus - b.tol, lambda c: c < -0.04)):
        assert beyond(loop.law(np.r_[Q_SSE, loop.push(p)]).cop_default)  # by Newton-Euler
        o = simulator("atlas", "lqr").outcomes([p])[0]
        assert (o.reason, o.t_fail) == ("cop_left_rot", 0.0), o


def test_lift_off_is_reported_when_the_vertical_grf_vanishes():
    """A push of 80 kg m/s under ATR: the reference's f_y reaches 0 after some tens of ms; the
    rollout reports lift_off at that time. Without the lift-off criterion the same run falls."""
    ref = reference("atlas", "atr", 80.0, 0.3)
    t_lift = ref.first(ref.grf[:, 1] <= 0)
    assert t_lift is not None and t_lift > 0
    o = simulator("atlas", "atr").outcomes([80.0])[0]
    assert o.reason == "lift_off" and o.t_fail == pytest.approx(t_lift, abs=1.5 * DT)
    assert o.min_fy <= 0
    t_fall = ref.first(np.abs(ref.q - Q_SSE).max(axis=1) > math.pi / 2)
    o = simulator("atlas", "atr", criteria=Criteria(lift_off=False)).outcomes([80.0])[0]
    assert o.reason == "fall" and t_fall is not None and o.t_fail == pytest.approx(t_fall, abs=1.5 * DT)


@pytest.mark.slow
def test_fall_is_reported_when_a_joint_leaves_the_fall_angle():
    """With fall_angle = 0.2 rad the 40 kg m/s ATR run (which otherwise recovers) falls at the first
    sample where the reference deviates more than 0.2 rad from the setpoint."""
    push = CASES["atlas"][2]
    ref = reference("atlas", "atr", push, 4.0)
    t_fall = ref.first(np.abs(ref.q - Q_SSE).max(axis=1) > 0.2)
    assert t_fall is not None
    o = simulator("atlas", "atr", criteria=Criteria(fall_angle=0.2)).outcomes([push])[0]
    assert o.reason == "fall" and o.t_fail == pytest.approx(t_fall, abs=1.5 * DT)
    assert simulator("atlas", "atr").outcomes([push])[0].survived


def test_alpha_out_of_range_is_reported_for_utr():
    """A push of 80 kg m/s under UTR (lift-off not checked): the reference's alpha leaves [0, 1]
    at some time; the rollout reports alpha_out_of_range then, and LQR/ATR never do."""
    ref = reference("atlas", "utr", 80.0, 0.3)
    t_alpha = ref.first((ref.alpha < 0) | (ref.alpha > 1))
    assert t_alpha is not None
    crit = Criteria(lift_off=False)
    o = simulator("atlas", "utr", criteria=crit).outcomes([80.0])[0]
    assert o.reason == "alpha_out_of_range" and o.t_fail == pytest.approx(t_alpha, abs=1.5 * DT)
    assert min(o.alpha_range) < 0
    o = simulator("atlas", "utr", criteria=Criteria(lift_off=False, alpha_range=False)).outcomes([80.0])[0]
    assert o.reason != "alpha_out_of_range"


def test_not_recovered_when_the_horizon_is_too_short():
    """After 1 s the 40 kg m/s ATR run is still moving (reference: beyond q_tol or dq_tol), so a 1 s
    horizon reports not_recovered at the horizon; after 4 s it is at rest and survives."""
    push = CASES["atlas"][2]
    ref = reference("atlas", "atr", push, 4.0)
    c = Criteria()
    k1 = int(round(1.0 / DT))
    at_rest = lambda k: np.abs(ref.q[k] - Q_SSE).max() < c.q_tol and np.abs(ref.dq[k]).max() < c.dq_tol  # noqa: E731
    assert not at_rest(k1) and at_rest(len(ref.t) - 1)
    o = simulator("atlas", "atr", Settings(horizon=1.0)).outcomes([push])[0]
    assert (o.reason, o.t_fail) == ("not_recovered", 1.0)
    assert simulator("atlas", "atr").outcomes([push])[0].survived


def _window_expectation(ref, horizon, crit) -> bool:
    """The 'window' success test applied to the reference: default law throughout the last
    ``window`` seconds and max |q - q_ref| < q_tol there (samples from the window start to horizon - dt)."""
    k = (ref.t >= horizon - crit.window - 1e-12) & (ref.t <= horizon - DT + 1e-12)
    return bool(np.all(ref.mode[k] == 0) and np.abs(ref.q[k] - Q_SSE).max() < crit.q_tol)


def test_window_success_variant():
    """success='window' judges the last `window` seconds: a window that still contains the adaptation
    phase fails however loose q_tol is; the last second passes although the final test with a tiny
    dq_tol fails; and a window starting while the robot still sways fails on q_tol."""
    push = CASES["atlas"][2]
    ref = reference("atlas", "atr", push, 4.0)
    cases = [
        Criteria(success="window", window=3.9, q_tol=1.0),
        Criteria(success="window", window=1.0, dq_tol=1e-9),
        Criteria(success="window", window=2.9),
    ]
    expected = [_window_expectation(ref, 4.0, c) for c in cases]
    assert expected == [False, True, False]  # the reference itself distinguishes the cases
    for c, ok in zip(cases, expected):
        o = simulator("atlas", "atr", criteria=c).outcomes([push])[0]
        assert o.survived == ok and o.reason == ("survived" if ok else "not_recovered"), (c, o)
    final = simulator("atlas", "atr", criteria=Criteria(dq_tol=1e-9)).outcomes([push])[0]
    assert np.abs(ref.dq[-1]).max() > 1e-9 and final.reason == "not_recovered"


def test_criteria_and_settings_reject_bad_values():
    with pytest.raises(ValueError, match="success"):
        Criteria(success="sometimes")
    with pytest.raises(ValueError, match="cop_in_rot"):
        Criteria(cop_in_rot=("",))
    with pytest.raises(ValueError, match="cop_in_rot: unknown strategy 'mpc'"):  # checked where strategies are known
        simulator("atlas", "lqr", criteria=Criteria(cop_in_rot=("mpc",)))
    with pytest.raises(ValueError, match="whole number"):
        Settings(horizon=1.0, dt=3e-3)
    with pytest.raises(ValueError, match="control_period"):
        Settings(control_period=1.5e-3)
    with pytest.raises(ValueError, match="unknown strategy"):
        Simulator(model("atlas"), Q_SSE, "mpc")


# --------------------------------------------------- zero-order hold
@pytest.mark.slow
def test_zero_order_hold_matches_the_reference_and_stays_close_to_the_continuous_law(record_deviation):
    """Default torques held for 2 ms (the switching law still acts continuously on the held torques):
    the rollout equals the reference with the same hold, the held torques are piecewise constant and
    equal the K law at each period's first sample, and the motion stays within q_tol of the continuous one."""
    period, span = 2e-3, 1.0
    settings = Settings(horizon=span, control_period=period)
    push = CASES["atlas"][2]
    tr = trajectory("atlas", "atr", push, settings)
    ref = reference("atlas", "atr", push, span, control_period=period)
    compare(tr, ref, ATLAS, record_deviation, "atlas atr zoh-2ms")
    every = settings.hold_every
    assert every == 2
    N = len(tr.t) - 1  # the last sample repeats the one before
    blocks = tr.tau_default[:N].reshape(-1, every, 3)
    assert np.all(blocks == blocks[:, :1, :])  # constant inside each period
    assert np.all(np.any(blocks[1:, 0] != blocks[:-1, 0], axis=1))  # and refreshed at each
    K = LQR(model("atlas"), Q_SSE).K
    phi_ref = ne.gravity_terms(ne.Chain.from_robot(ATLAS), Q_SSE)
    starts = np.arange(0, N, every)
    law = phi_ref - np.c_[tr.q[starts] - Q_SSE, tr.dq[starts]] @ K.T
    assert np.abs(tr.tau_default[starts] - law).max() <= 1e-9 * np.abs(law).max()
    cont = trajectory("atlas", "atr", push)
    gap = np.abs(tr.q - cont.q[: N + 1]).max()
    record_deviation("atlas atr: |q(ZOH 2 ms) - q(continuous)| over 1 s [rad]", gap)
    assert gap < Criteria().q_tol
    assert np.count_nonzero(tr.mode) > 0


# -------------------------------------------------- step convergence
def test_halving_the_step_changes_no_bound_by_more_than_the_tolerance(record_deviation):
    fine = Settings(dt=5e-4, horizon=4.0)
    print("\nbounds [kg m/s] at dt = 1 ms and 0.5 ms:")
    for s in ("lqr", "atr"):
        b1 = bounds_of(simulator("atlas", s))
        b2 = bounds_of(simulator("atlas", s, fine))
        print(f"  {s.upper():4s} p+ {b1.p_plus:.4f} -> {b2.p_plus:.4f}   p- {b1.p_minus:.4f} -> {b2.p_minus:.4f}")
        for a, b in ((b1.p_plus, b2.p_plus), (b1.p_minus, b2.p_minus)):
            record_deviation(f"atlas {s}: |bound(dt=1ms) - bound(dt=0.5ms)| [kg m/s]", abs(a - b))
            assert abs(a - b) <= b1.tol


# ------------------------------------------------------------- locked
@pytest.mark.parametrize("strategy", ["lqr", "atr", "utr"])
def test_locked_simulator_is_the_lumped_one_link_model(strategy):
    """locked=True simulates model.locked(q_ref) at model.locked_pose(q_ref); its push gives the
    one-link rate p * y_com / I_ankle with I_ankle = sum J_i + m_i |c_i|^2 (Newton-Euler kinematics)."""
    m = model("atlas")
    locked = Simulator(m, Q_SSE, strategy, locked=True)
    lump = Simulator(m.locked(Q_SSE), m.locked_pose(Q_SSE), strategy)
    pushes = [10.0, 26.0, 40.0, -12.0, -20.0]
    for a, b in zip(locked.outcomes(pushes), lump.outcomes(pushes)):
        assert a == b
    chain = ne.Chain.from_robot(ATLAS)
    _, _, coms = ne.kinematics(chain, Q_SSE)
    inertia = chain.J.sum() + chain.m @ np.sum(coms**2, axis=1)
    y_com = ne.com(chain, Q_SSE)[1]
    assert locked.initial_states([40.0])[0, 1] == pytest.approx(40.0 * y_com / inertia, rel=1e-12)
    if strategy == "atr":
        ta, tb = locked.trajectory(40.0), lump.trajectory(40.0)
        assert np.array_equal(ta.q, tb.q) and np.array_equal(ta.tau, tb.tau) and np.count_nonzero(ta.mode) > 0
        tc = simulate(m, Q_SSE, 40.0, strategy, locked=True)
        assert np.array_equal(tc.q, ta.q)


# ---------------------------------------------- compiled vs interpreted
def test_compiled_and_interpreted_rollouts_agree(monkeypatch):
    """BALANCE_OPT_COMPILE=0 makes the rollout and the continuous-time integrator run in CasADi's virtual
    machine; outcomes and a trajectory agree with the compiled library (its native calls) to round-off."""
    settings = Settings(horizon=1.0)
    pushes = [10.0, 40.0, -15.0, 80.0, -30.0]
    compiled = {s: Simulator(model("atlas"), Q_SSE, s, settings).outcomes(pushes) for s in ("lqr", "atr", "utr")}
    compiled_traj = Simulator(model("atlas"), Q_SSE, "utr", settings).trajectory(40.0)
    continuous = {s: Simulator(model("atlas"), Q_SSE, s, settings, integrator="continuous").outcomes(pushes)
                  for s in ("lqr", "atr")}
    try:
        with monkeypatch.context() as mp:
            mp.setenv("BALANCE_OPT_COMPILE", "0")
            assert balance_opt.dynamics.compiled.compiler() is None
            balance_opt.sim.rollout.rollout_function.cache_clear()
            for s in ("lqr", "atr", "utr"):
                interpreted = Simulator(model("atlas"), Q_SSE, s, settings).outcomes(pushes)
                for a, b in zip(compiled[s], interpreted):
                    assert a.reason == b.reason and a.t_fail == b.t_fail
                    for field in ("effort", "effort_rel", "peak_cop", "min_fy"):
                        assert getattr(b, field) == pytest.approx(getattr(a, field), rel=1e-9, abs=1e-12), field
                    assert np.allclose(b.peak_tau, a.peak_tau, rtol=1e-9)
            tr = Simulator(model("atlas"), Q_SSE, "utr", settings).trajectory(40.0)
            assert np.allclose(tr.q, compiled_traj.q, rtol=0, atol=1e-10)
            assert np.array_equal(tr.mode, compiled_traj.mode)
            # the continuous-time integrator in CasADi's virtual machine (CasADi's own column-by-column call)
            balance_opt.sim.continuous.continuous_function.cache_clear()
            balance_opt.sim.continuous.locate_function.cache_clear()
            for s in ("lqr", "atr"):
                interpreted = Simulator(model("atlas"), Q_SSE, s, settings, integrator="continuous").outcomes(pushes)
                for a, b in zip(continuous[s], interpreted):
                    assert a.reason == b.reason
                    assert b.t_fail == pytest.approx(a.t_fail, rel=1e-9, abs=1e-12) if a.t_fail is not None \
                        else b.t_fail is None
                    assert b.peak_cop == pytest.approx(a.peak_cop, rel=1e-9, abs=1e-12)
    finally:
        balance_opt.sim.rollout.rollout_function.cache_clear()  # later tests get compiled functions again
        balance_opt.sim.continuous.continuous_function.cache_clear()
        balance_opt.sim.continuous.locate_function.cache_clear()


@pytest.mark.parametrize("criteria", [Criteria(), Criteria(success="window"), Criteria(lift_off=False, alpha_range=False)],
                         ids=["final", "window", "lenient"])
@pytest.mark.parametrize("strategy", ["lqr", "atr", "utr"])
def test_survives_is_the_outcomes_verdict(strategy, criteria):
    """The batch verdict of Simulator.survives is Outcome.survived, push by push, over pushes
    that fail for every reason (CoP, lift-off, alpha, fall, not recovered) and that survive;
    the fast path's variants (another step, chunked) say the same of their own runs."""
    pushes = np.r_[np.linspace(-80.0, 80.0, 17), 1e4, -1e4]
    for settings in (Settings(), Settings(horizon=1.0)):
        sim = Simulator(model("atlas"), Q_SSE, strategy, settings, criteria)
        for other in (sim, sim.variant(Settings(horizon=settings.horizon, dt=0.01), 30), sim.variant(chunk=250)):
            verdicts = [o.survived for o in other.outcomes(pushes)]
            assert list(other.survives(pushes)) == verdicts
            reasons = {o.reason for o in other.outcomes(pushes)}
            assert len(reasons) >= 2


@pytest.mark.parametrize("strategy", ["lqr", "atr", "utr", "mnp"])
def test_survives_without_locating_the_failures_is_the_outcomes_verdict(strategy):
    """The continuous integrator's survives() (no failure located) gives every push the verdict of its
    outcome (each failure located), also with the torque and joint limits: 41 pushes each."""
    model = Model(Robot.atlas())
    q = np.array([0.3546, 1.2473, 1.6096])
    limits = tuple(float(v) for v in 1.5 * np.abs(model.Phi(q)) + 20.0)
    pushes = np.linspace(-60.0, 70.0, 41)
    for criteria in (None, Criteria(torque_limit=limits, joint_limits=True)):
        sim = Simulator(model, q, strategy, Settings(horizon=2.0), criteria, integrator="continuous")
        verdicts = sim.survives(pushes)
        outcomes = sim.outcomes(pushes)
        assert verdicts.tolist() == [o.survived for o in outcomes]
        assert 0 < verdicts.sum() < len(pushes)  # both kinds of push


def _moved_cases():
    """(id, model, pose, other pose, Simulator keywords) of Simulator.at's test."""
    from balance_opt.options import Noise, Push
    from balance_opt.robot.error import perturbed

    atlas = Model(ATLAS)
    q1, q2 = np.array([0.3546, 1.2473, 1.6096]), np.array([0.40, 1.30, 1.60])
    rng = np.random.default_rng(5)
    chain = Model(ne.random_robot(rng, 4))
    c1, c2 = np.array([0.05, -0.1, 0.08, 0.02]), np.array([0.02, -0.05, 0.1, -0.03])
    limits = Criteria(torque_limit=tuple(float(v) for v in 1.5 * np.abs(atlas.Phi(q1)) + 20.0))
    cases = [(f"atlas-{s}-{i}", atlas, q1, q2, {"strategy": s, "integrator": i})
             for s in ("lqr", "atr", "utr", "mnp") for i in ("fixed", "continuous")]
    cases += [
        ("atlas-atr-locked", atlas, q1, q2, {"strategy": "atr", "locked": True}),
        ("atlas-utr-limits", atlas, q1, q2, {"strategy": "utr", "criteria": limits, "integrator": "continuous"}),
        ("atlas-atr-pulse", atlas, q1, q2, {"strategy": "atr", "push": Push(kind="pulse", duration=0.05, height=1.0),
                                            "integrator": "continuous"}),
        ("atlas-lqr-hold", atlas, q1, q2, {"strategy": "lqr", "settings": Settings(horizon=2.0, control_period=0.005)}),
        ("atlas-atr-plant", atlas, q1, q2, {"strategy": "atr", "plant": perturbed(ATLAS, mass=1.1)}),
        ("atlas-lqr-noise", atlas, q1, q2, {"strategy": "lqr", "noise": Noise(q=1e-3, dq=1e-2, seed=3)}),
        ("atlas-mnp-delay", atlas, q1, q2, {"strategy": "mnp", "settings": Settings(horizon=2.0, delay=0.005)}),
        ("chain4-atr", chain, c1, c2, {"strategy": "atr", "integrator": "continuous"}),
    ]
    return cases


@pytest.mark.parametrize("case", _moved_cases(), ids=lambda c: c[0])
def test_a_simulator_moved_to_another_pose_runs_as_one_made_there(case):
    """Simulator.at keeps the compiled functions of every variant and designs the law anew: its runs (final
    augmented states), outcomes and bounds at the new pose are a new Simulator's there, bit for bit, with the
    variants the first pose's bound search made (continuous, loose, fine chunks) moved along."""
    _, model, q1, q2, kw = case
    kw = dict(kw, allow_infeasible=True)
    first = Simulator(model, q1, **kw)
    bounds_of(first, tol=0.05)  # its variants, moved by at()
    moved, made = first.at(q2), Simulator(model, q2, **kw)
    assert np.array_equal(moved.q_ref, made.q_ref) and np.array_equal(moved.controller.K, made.controller.K)
    pushes = [0.0, 5.0, 15.0, -8.0, 40.0]
    assert np.array_equal(moved.run(pushes), made.run(pushes))
    assert moved.outcomes(pushes) == made.outcomes(pushes)
    assert bounds_of(moved, tol=0.05) == bounds_of(made, tol=0.05)
    assert np.array_equal(first.run(pushes), Simulator(model, q1, **kw).run(pushes))  # the first one unchanged
    for v_first, v_moved in zip(first._variants.values(), moved._variants.values()):  # the functions are kept
        assert v_moved._chunk_fns is v_first._chunk_fns and v_moved is not v_first


def test_a_moved_simulator_refuses_what_a_new_one_refuses():
    """An infeasible setpoint (unless allowed), a non-finite one, and a torque limit the new pose cannot hold."""
    from balance_opt.errors import ConfigError, InfeasibleSetpoint, ModelError

    model = Model(ATLAS)
    q = np.array([0.3546, 1.2473, 1.6096])
    sim = Simulator(model, q, "atr")
    with pytest.raises(InfeasibleSetpoint):
        sim.at([3.0, 1.2473, 1.6096])
    with pytest.raises(ModelError):
        sim.at([np.nan, 1.2473, 1.6096])
    tight = Criteria(torque_limit=tuple(float(v) for v in np.abs(model.Phi(q)) + 1.0))
    limited = Simulator(model, q, "atr", criteria=tight)
    lower = np.array([0.3956, 1.5334, 2.0030])  # the least-effort pose at 0.66 m: more torque at the knee and hip
    assert np.any(np.abs(model.Phi(lower)) > np.abs(model.Phi(q)) + 1.0)
    with pytest.raises(ConfigError, match="torque_limit"):
        limited.at(lower)


def test_survived_fails_a_run_whose_state_is_not_finite():
    """The final-state test fails a state with a NaN or an infinity (no separate finiteness pass needed), as
    the window test does."""
    model = Model(ATLAS)
    q = np.array([0.3546, 1.2473, 1.6096])
    for criteria in (Criteria(), Criteria(success="window")):
        sim = Simulator(model, q, "lqr", Settings(horizon=2.0), criteria)
        aug = np.repeat(sim.run([5.0]), 7, axis=1)
        assert sim.survived(aug).all()
        for j, (row, value) in enumerate([(0, np.nan), (1, np.inf), (2, -np.inf), (3, np.nan), (4, np.inf),
                                          (5, -np.inf)], start=1):
            aug[row, j] = value
        assert sim.survived(aug).tolist() == [True] + [False] * 6


def test_a_simulator_with_a_design_passed_in_refuses_another_pose():
    from balance_opt.errors import ConfigError

    model = Model(ATLAS)
    q = np.array([0.3546, 1.2473, 1.6096])
    sim = Simulator(model, q, "atr", controller=LQR(model, q))
    with pytest.raises(ConfigError, match="designed outside"):
        sim.at([0.40, 1.30, 1.60])
