"""The physical limits (torque, friction, joint limits, delay): each fires at the exact step with its
reason, on both sides of its threshold; the saturated plant against Newton-Euler; and with every limit
off, outcomes and bounds equal those of the code before the limits existed.

The one-step cases follow tests/test_criteria.py: one RK4 step of the compiled rollout from a hand-made
state at ``t_k = k dt``; an event that fires records exactly ``t_k``. Thresholds are placed with
numbers computed independently of the compiled model: the default torques ``tau_ref - K (x - x_ref)``
in numpy (the LQR gain is a matrix), the ground reaction of the plain-numpy Newton-Euler chain.

``tests/data/limits_off_reference.json`` holds outcomes (every field) of 5 pushes x 4 strategies x
(continuous, 4 ms hold) at two Atlas poses, of 3 pushes of the joint-locked lump and of impulses at
1 m height, and the bounds (fast and reference) of each strategy,
computed once by ``tests/data/make_limits_off_reference.py`` with the package as it was before the
limits were added (commit ebdc5f8); verdicts and reasons are compared exactly, numbers to 1e-7 relative.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

import newton_euler as ne
from balance_opt import LQR, Model, Robot
from balance_opt.sim import strategies
from balance_opt.bounds.search import bounds_of
from balance_opt.errors import ConfigError
from balance_opt.options import Criteria, Settings, build
from balance_opt.reasons import names as reason_names
from balance_opt.errors import OptionError
from balance_opt.sim.rollout import DIAGNOSTICS, NEVER, pack_theta, rollout_function
from balance_opt.sim.plant import Physics
from balance_opt.sim.simulator import Simulator

DT = 1e-3
K_STEP = 7
T_K = K_STEP * DT
ATLAS = Robot.atlas()
Q_SSE = np.array([0.3546, 1.2473, 1.6096])
REFERENCE = Path(__file__).parent / "data" / "limits_off_reference.json"


class Step:
    """One compiled RK4 step of Atlas at Q_SSE under a strategy with the given physics."""

    def __init__(self, strategy: str, physics: Physics, fall: float = math.pi / 2, **extra):
        self.model = Model(ATLAS)
        self.chain = ne.Chain.from_robot(ATLAS)
        self.lqr = LQR(self.model, Q_SSE)
        self.n = 3
        self.layout, self.fn = rollout_function(3, self.model.signs, strategies.get(strategy), 1, trajectory=True,
                                                physics=physics)
        self.theta = pack_theta(q_ref=Q_SSE, K=self.lqr.K, tau_ref=self.lqr.tau_ref, rot=ATLAS.rot, P=self.model.P,
                                dt=DT, fall=fall, window_start=0.0, cop_tol=1e-9, physics=physics, **extra)

    def default_torques(self, x) -> np.ndarray:
        """tau_ref - K (x - x_ref) in numpy."""
        return self.lqr.tau_ref - self.lqr.K @ (np.asarray(x, float) - np.r_[Q_SSE, 0, 0, 0])

    def run(self, x, past=None):
        L = self.layout
        aug0 = L.initial(np.atleast_2d(np.asarray(x, float)))
        aug0[L.index("t")] = T_K
        if past is not None:
            aug0[L.fields.slice("x_past"), 0] = np.ravel(past)
        aug1, diag = (np.asarray(v)[:, 0] for v in self.fn(aug0, self.theta))
        k = len(DIAGNOSTICS)
        rows = {name: diag[i] for i, name in enumerate(DIAGNOSTICS)} | {"tau": diag[k : k + 3]}
        return aug1, rows

    def event(self, x, field: str) -> bool:
        aug1, _ = self.run(x)
        t = aug1[self.layout.index(field)]
        if t >= NEVER:
            return False
        assert t == T_K, f"{field} recorded at {t!r}, not at the step's start {T_K!r}"
        return True

    def ne_grf(self, x, tau) -> np.ndarray:
        q, dq = x[:3], x[3:]
        return ne.inverse_dynamics(self.chain, q, dq, ne.forward_dynamics(self.chain, q, dq, tau)).grf


def _state(dq) -> np.ndarray:
    return np.r_[Q_SSE, dq]


# ------------------------------------------------------------------- torque limits
@pytest.mark.parametrize("dq, joint", [((0.6, 0.0, 0.0), 0), ((-0.6, 0.0, 0.0), 0), ((0.0, 0.0, 0.9), 2),
                                       ((0.0, 0.0, -0.9), 2)])
def test_torque_limit_fires_exactly_when_a_torque_exceeds_its_limit(dq, joint):
    x = _state(dq)
    tau = Step("lqr", Physics()).default_torques(x)
    for rel, fires in ((1 + 1e-7, False), (1 - 1e-7, True)):
        limits = np.full(3, np.inf)
        limits[joint] = abs(tau[joint]) * rel
        step = Step("lqr", Physics(torque="fail"), tau_max=limits)
        _, rows = step.run(x)
        np.testing.assert_allclose(rows["tau"], tau, rtol=1e-12, atol=1e-9)  # "fail" does not clip
        assert step.event(x, "t_torque") == fires


def test_torque_limit_checks_the_adapted_torque_of_atr():
    """While ATR adapts, the torque checked is its reduced ankle torque, not the default one."""
    x = _state((1.2, 0.0, 0.0))  # forward rotation: the default CoP is beyond the toe
    step = Step("atr", Physics())
    _, rows = step.run(x)
    assert rows["mode"] == 1
    tau_d = step.default_torques(x)
    tau = rows["tau"]
    assert abs(tau[0]) < abs(tau_d[0]) - 1.0  # reduced
    np.testing.assert_allclose(tau[1:], tau_d[1:], rtol=1e-10)
    # the Newton-Euler CoP of the applied torques is on the toe edge (the adapted torque, independently)
    f = step.ne_grf(x, tau)
    assert -ATLAS.links[0].sign * tau[0] / f[1] == pytest.approx(ATLAS.rot[1], abs=1e-9)
    for limit, fires in ((abs(tau[0]) * (1 + 1e-7), False), (abs(tau[0]) * (1 - 1e-7), True)):
        # a limit between the adapted and the default ankle torque does not fire
        s = Step("atr", Physics(torque="fail"), tau_max=[limit, np.inf, np.inf])
        assert s.event(x, "t_torque") == fires


# ------------------------------------------------------------------- slip
@pytest.mark.parametrize("dq", [(0.8, 0.0, 0.0), (-0.8, 0.0, 0.0)])
def test_slip_fires_exactly_when_fx_exceeds_mu_fy(dq):
    x = _state(dq)
    plain = Step("lqr", Physics())
    f = plain.ne_grf(x, plain.default_torques(x))
    assert f[1] > 0 and abs(f[0]) > 1.0
    ratio = abs(f[0]) / f[1]
    for rel, fires in ((1 + 1e-7, False), (1 - 1e-7, True)):
        step = Step("lqr", Physics(slip=True), mu=ratio * rel)
        _, rows = step.run(x)
        assert rows["fx"] == pytest.approx(f[0], rel=1e-9)
        assert step.event(x, "t_slip") == fires


# ------------------------------------------------------------------- joint limits
@pytest.mark.parametrize("joint", [0, 1, 2])
@pytest.mark.parametrize("side", ["lower", "upper"])
def test_joint_limit_fires_just_outside_each_limit(joint, side):
    lower, upper = np.array(ATLAS.lower), np.array(ATLAS.upper)
    step = Step("lqr", Physics(joints=True), fall=3.5, q_min=lower, q_max=upper)
    edge = {"lower": lower, "upper": upper}[side][joint]
    outward = -1.0 if side == "lower" else 1.0
    for offset, fires in ((-1e-9, False), (1e-9, True)):
        q = Q_SSE.copy()
        q[joint] = edge + outward * offset
        assert step.event(np.r_[q, 0, 0, 0], "t_joint") == fires


# ------------------------------------------------------------------- delay
def test_delay_acts_on_the_oldest_sample_and_shifts_the_buffer():
    m = 3
    step = Step("lqr", Physics(delay=m))
    rng = np.random.default_rng(4)
    x = _state(rng.normal(0, 0.3, 3))
    past = [_state(rng.normal(0, 0.3, 3)) for _ in range(m)]  # x_{k-3}, x_{k-2}, x_{k-1}
    aug1, rows = step.run(x, np.concatenate(past))
    np.testing.assert_allclose(rows["tau"], step.default_torques(past[0]), rtol=1e-12, atol=1e-9)
    buf = aug1[step.layout.fields.slice("x_past")].reshape(m, 6)
    np.testing.assert_array_equal(buf[:-1], np.array(past[1:]))
    np.testing.assert_array_equal(buf[-1], x)


def test_delayed_closed_loop_torques_are_the_law_of_the_state_delay_before():
    delay_steps = 20
    sim = Simulator(Model(ATLAS), Q_SSE, "lqr", Settings(horizon=1.0, delay=delay_steps * DT), Criteria())
    traj = sim.trajectory(15.0)
    x = np.hstack([traj.q, traj.dq])
    law = sim.controller
    # before the delay has passed, the law sees the robot at rest before the push: the holding torques
    np.testing.assert_allclose(traj.tau[:delay_steps], np.tile(law.tau_ref, (delay_steps, 1)), rtol=1e-12)
    np.testing.assert_allclose(traj.tau[delay_steps:-1], law(x[: -delay_steps - 1]), rtol=1e-10, atol=1e-8)
    undelayed = Simulator(Model(ATLAS), Q_SSE, "lqr", Settings(horizon=1.0), Criteria()).trajectory(15.0)
    assert np.max(np.abs(traj.q - undelayed.q)) > 1e-3  # the delay changes the motion


# ------------------------------------------------------------ saturated plant physics
def _clip(tau, limits):
    return np.clip(tau, -limits, limits)


def test_saturated_step_is_rk4_of_newton_euler_with_clipped_torques(record_deviation):
    limits = np.array([60.0, 40.0, 120.0])
    step = Step("lqr", Physics(torque="saturate"), tau_max=limits)
    x = _state((0.9, -0.5, 0.7))
    tau = step.default_torques(x)
    assert np.any(np.abs(tau) > limits)  # some torques are clipped

    def f(xs):
        t = _clip(step.default_torques(xs), limits)
        return np.r_[xs[3:], ne.forward_dynamics(step.chain, xs[:3], xs[3:], t)]

    k1 = f(x)
    k2 = f(x + DT / 2 * k1)
    k3 = f(x + DT / 2 * k2)
    k4 = f(x + DT * k3)
    x1 = x + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    aug1, rows = step.run(x)
    np.testing.assert_allclose(rows["tau"], _clip(tau, limits), rtol=1e-12)
    np.testing.assert_allclose(aug1[:6], x1, rtol=1e-9, atol=1e-12)
    record_deviation("saturated RK4 step vs Newton-Euler [-]", np.max(np.abs(aug1[:6] - x1)))
    g = step.ne_grf(x, _clip(tau, limits))
    assert rows["fx"] == pytest.approx(g[0], rel=1e-9) and rows["fy"] == pytest.approx(g[1], rel=1e-9)
    assert rows["cop"] == pytest.approx(-_clip(tau, limits)[0] / g[1], rel=1e-9)
    assert aug1[step.layout.peak_tau].tolist() == pytest.approx(np.abs(_clip(tau, limits)).tolist(), rel=1e-12)


def test_saturation_changes_nothing_while_the_torques_are_within_the_limits():
    x = _state((0.2, 0.1, -0.1))
    plain = Step("atr", Physics())
    a0, _ = plain.run(x)
    big = Step("atr", Physics(torque="saturate"), tau_max=[1e4, 1e4, 1e4])
    a1, _ = big.run(x)
    np.testing.assert_allclose(a1[:6], a0[:6], rtol=1e-13, atol=1e-15)


# ----------------------------------------------------------------- outcomes and reasons
@lru_cache(maxsize=None)
def _free_trajectory(strategy: str, push: float):
    return Simulator(Model(ATLAS), Q_SSE, strategy, Settings(horizon=1.0), Criteria()).trajectory(push)


def _first(mask, t) -> float:
    return float(t[np.argmax(mask)])


@pytest.mark.parametrize("strategy, push", [("atr", 30.0), ("utr", -20.0)])
def test_outcomes_name_each_limit_at_its_first_step(strategy, push):
    traj = _free_trajectory(strategy, push)
    model = Model(ATLAS)
    peak = np.max(np.abs(traj.tau), axis=0)
    limit = np.maximum(0.9 * peak, np.abs(model.Phi(Q_SSE)) + 1.0)
    over = np.any(np.abs(traj.tau[:-1]) > limit, axis=1)
    ratio = np.abs(traj.grf[:-1, 0]) / traj.grf[:-1, 1]
    mu = 0.8 * ratio.max()
    cases = {
        "torque_limit": (Criteria(torque_limit=tuple(limit)), over),
        "slip": (Criteria(mu=mu), np.abs(traj.grf[:-1, 0]) > mu * traj.grf[:-1, 1]),
    }
    for reason, (criteria, mask) in cases.items():
        assert mask.any()
        o = Simulator(model, Q_SSE, strategy, Settings(horizon=1.0), criteria).outcomes([push])[0]
        assert o.reason == reason and o.t_fail == pytest.approx(_first(mask, traj.t), abs=1e-12)


def test_joint_limit_is_a_failure_reason_of_a_run():
    model = Model(ATLAS)
    traj = _free_trajectory("atr", 30.0)
    # a robot whose torso may not bend beyond the motion seen without limits minus a little
    q_hi = float(np.max(traj.q[:, 2]))
    robot = Robot(links=(*ATLAS.links[:2], ATLAS.links[2].__class__(**{**ATLAS.links[2].__dict__,
                                                                         "upper": q_hi - 0.01})),
                  foot=ATLAS.foot, rot=ATLAS.rot, gravity=ATLAS.gravity, name="atlas-stiff")
    mask = traj.q[:-1, 2] > q_hi - 0.01
    o = Simulator(Model(robot), Q_SSE, "atr", Settings(horizon=1.0), Criteria(joint_limits=True)).outcomes([30.0])[0]
    assert o.reason == "joint_limit" and o.t_fail == pytest.approx(_first(mask, traj.t), abs=1e-12)
    assert Simulator(model, Q_SSE, "atr", Settings(horizon=1.0), Criteria(joint_limits=True)).outcomes(
        [30.0])[0].reason == traj.outcome.reason  # Atlas's own limits are not reached


def test_a_bound_says_when_a_torque_limit_limits_it():
    model = Model(ATLAS)
    crit = Criteria(torque_limit=(60.0, math.inf, math.inf))
    sim = Simulator(model, Q_SSE, "atr", Settings(horizon=2.0), crit)
    b = bounds_of(sim, tol=0.05)
    free = bounds_of(Simulator(model, Q_SSE, "atr", Settings(horizon=2.0), Criteria()), tol=0.05)
    assert b.p_plus < free.p_plus - 1.0
    assert b.limit_plus.reason == "torque_limit" and "torque_limit" in reason_names("failure")
    assert {"slip", "joint_limit"} <= set(reason_names("failure"))


# ----------------------------------------------------------------- bad values
def test_an_unlimited_joint_is_stored_as_none_so_the_criteria_stay_json():
    import dataclasses

    c = Criteria(torque_limit=[150, math.inf, None])
    assert c.torque_limit == (150.0, None, None) and c == Criteria(torque_limit=(150.0, None, math.inf))
    assert json.loads(json.dumps(dataclasses.asdict(c), allow_nan=False))["torque_limit"] == [150.0, None, None]
    model = Model(ATLAS)
    a = Simulator(model, Q_SSE, "atr", Settings(horizon=1.0), c).outcomes([30.0])
    b = Simulator(model, Q_SSE, "atr", Settings(horizon=1.0), Criteria(torque_limit=(150.0, 1e9, 1e9))).outcomes([30.0])
    assert a == b


def test_bad_limit_values_are_clear_errors():
    with pytest.raises(OptionError, match=r"torque_limit: entry \[1\]: a torque limit must be > 0 N m"):
        build(Criteria, torque_limit=[100.0, -5.0, 100.0])
    with pytest.raises(OptionError, match="mu: must be >= 0"):
        build(Criteria, mu=-0.2)
    with pytest.raises(OptionError, match="delay 0.0015 s must be a whole multiple of dt"):
        build(Settings, delay=0.0015)
    model = Model(ATLAS)
    need = abs(model.Phi(Q_SSE)[2])
    with pytest.raises(ConfigError, match=rf"torque_limit\[2\] \(torso\) is 10 N m, below the {need:.4g} N m"):
        Simulator(model, Q_SSE, "lqr", criteria=Criteria(torque_limit=(1e3, 1e3, 10.0)))
    with pytest.raises(ConfigError, match="torque_limit has 2 values but the model has 3 joints"):
        Simulator(model, Q_SSE, "lqr", criteria=Criteria(torque_limit=(1e3, 1e3)))


# ----------------------------------------------------------------- limits off
def _reference():
    return json.loads(REFERENCE.read_text())


def _assert_same_outcomes(got, expected, where):
    """Verdicts, reasons and shapes exactly; numbers to 1e-7 relative (another BLAS or compiler moves the
    last bits: up to 4.4e-10 relative was seen between two machines)."""
    if isinstance(expected, dict):
        assert isinstance(got, dict) and got.keys() == expected.keys(), where
        for k in expected:
            _assert_same_outcomes(got[k], expected[k], f"{where}.{k}")
    elif isinstance(expected, list):
        assert isinstance(got, list) and len(got) == len(expected), where
        for i, (g, e) in enumerate(zip(got, expected)):
            _assert_same_outcomes(g, e, f"{where}[{i}]")
    elif isinstance(expected, float) and not isinstance(expected, bool):
        assert isinstance(got, (int, float)) and got == pytest.approx(expected, rel=1e-7, abs=1e-9), where
    else:
        assert got == expected, where


@pytest.mark.slow
def test_with_every_limit_off_outcomes_equal_those_before_the_limits():
    ref = _reference()
    model = Model(ATLAS)
    for key, expected in ref["outcomes"].items():
        pose, strategy, hold = key.split("/")
        settings = Settings(horizon=2.0, control_period=None if hold == "None" else float(hold))
        sim = Simulator(model, ref["poses"][pose], strategy, settings, Criteria())
        got = json.loads(json.dumps([o.to_dict() for o in sim.outcomes([-30.0, -10.0, 5.0, 20.0, 40.0])]))
        _assert_same_outcomes(got, expected, key)


def test_with_every_limit_off_locked_and_point_push_outcomes_equal_those_before_the_limits():
    from balance_opt.sim.perturbations import PointPushSimulator

    ref = _reference()
    model = Model(ATLAS)
    for key in ref["locked"]:
        pose, strategy = key.split("/")
        q = ref["poses"][pose]
        sims = {"locked": Simulator(model, q, strategy, Settings(horizon=2.0), Criteria(), locked=True),
                "point": PointPushSimulator(model, q, strategy, Settings(horizon=2.0), Criteria(), height=1.0)}
        for kind, sim in sims.items():
            got = json.loads(json.dumps([o.to_dict() for o in sim.outcomes([-10.0, 5.0, 20.0])]))
            _assert_same_outcomes(got, ref[kind][key], f"{kind}/{key}")


@pytest.mark.slow
def test_with_every_limit_off_bounds_equal_those_before_the_limits():
    ref = _reference()
    model = Model(ATLAS)
    for key, expected in ref["bounds"].items():
        pose, strategy, method = key.split("/")
        b = bounds_of(Simulator(model, ref["poses"][pose], strategy, Settings(), Criteria()), tol=0.01, method=method)
        got = [b.p_plus, b.p_minus, b.limit_plus.reason, b.limit_minus.reason, b.limit_plus.t_fail,
               b.limit_minus.t_fail]
        expected = [float(expected[0]), float(expected[1]), *expected[2:]]
        if method == "fast":  # its confirmed brackets are closed now (tol_above): where rounding left one wider
            # than tol, the old search bisected once more, so a bound moves by up to tol / 2 and its limit is
            # another failed push within tol of it (its reason and time may differ)
            assert got[:2] == pytest.approx(expected[:2], abs=0.5 * 0.01 + 1e-9), key
            continue
        _assert_same_outcomes(got, expected, key)


def test_the_locked_lump_takes_the_ankle_limit_of_the_chain():
    model = Model(ATLAS)
    free = Simulator(model, Q_SSE, "lqr", Settings(horizon=1.0), locked=True).trajectory(10.0)
    assert free.outcome.survived
    holding = abs(Model(ATLAS).locked(Q_SSE).Phi(Model(ATLAS).locked_pose(Q_SSE))[0])
    ankle = 0.5 * (np.max(np.abs(free.tau[:, 0])) + holding)  # between the holding and the peak torque
    assert np.max(np.abs(free.tau[:, 0])) > holding + 1.0
    lump = Simulator(model, Q_SSE, "lqr", Settings(horizon=1.0), Criteria(torque_limit=(ankle, 1.0, 1.0)),
                     locked=True)
    alone = Simulator(model, Q_SSE, "lqr", Settings(horizon=1.0), Criteria(torque_limit=(ankle,)), locked=True)
    o = lump.outcomes([10.0])[0]
    assert o == alone.outcomes([10.0])[0]
    assert o.reason == "torque_limit"
    assert o.t_fail == pytest.approx(_first(np.abs(free.tau[:-1, 0]) > ankle, free.t), abs=1e-12)
