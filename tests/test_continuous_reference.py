"""The continuous-time integrator against independent routes: scipy's DOP853 on the Newton-Euler closed
loop of ``tests/closed_loop_reference.py`` (states, event-located failures and, on 40 sides, the bounds
themselves), and the fixed-step RK4 rollout at a fine step (states, effort, failure times)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
from closed_loop_reference import ReferenceLoop
from scipy.integrate import solve_ivp

from balance_opt import Model, Robot
from balance_opt.bounds.search import bounds_of
from balance_opt.options import Criteria, Settings
from balance_opt.poses.manifold import feasible_poses
from balance_opt.sim.simulator import Simulator

ATLAS = Model(Robot.atlas())
Q_SSE = np.array([0.3546, 1.2473, 1.6096])  # [rad]
TOL = 0.01  # [kg m/s]


def _reference(sim: Simulator) -> ReferenceLoop:
    return ReferenceLoop(sim.model.robot, sim.q_ref, sim.controller.K, sim.strategy)


def _survives_reference(sim: Simulator, push: float, rtol: float = 1e-10) -> tuple[bool, str, float | None]:
    """Survival of ``push`` by DOP853 on the Newton-Euler loop, every failure criterion of ``sim``'s
    criteria an event located by scipy (terminal), the success test at the horizon:
    (survived, reason, time of the failure [s])."""
    loop, c, n = _reference(sim), sim.criteria, sim.model.n
    lo, hi = loop.lo, loop.hi
    q_ref = loop.q_ref

    def fall(_t, z):
        return c.fall_angle - np.max(np.abs(z[:n] - q_ref))

    def lift(_t, z):
        return loop.law(z).grf[1]

    def cop(_t, z):
        w = loop.law(z)
        return min(w.cop - (lo - c.cop_tol), (hi + c.cop_tol) - w.cop)

    def alpha(_t, z):
        w = loop.law(z)
        return w.alpha + 1e-12 if w.mode != 0 else 1.0

    events = {"fall": fall}
    if c.lift_off:
        events["lift_off"] = lift
    if sim.strategy in c.cop_in_rot:
        events["cop_left_rot"] = cop
    if c.alpha_range and sim.strategy == "utr":
        events["alpha_out_of_range"] = alpha
    for fn in events.values():
        fn.terminal = True
    x0 = np.r_[q_ref, loop.push(push)]
    for reason, fn in events.items():
        if fn(0.0, x0) < 0:
            return False, reason, 0.0
    sol = solve_ivp(lambda _t, z: np.r_[z[n:], loop.law(z).ddq], (0.0, sim.settings.horizon), x0, method="DOP853",
                    rtol=rtol, atol=rtol, max_step=5e-3, events=list(events.values()))
    assert sol.status in (0, 1), sol.message
    if sol.status == 1:
        times = {reason: (te[0] if te.size else np.inf) for reason, te in zip(events, sol.t_events)}
        reason = min(times, key=times.get)
        return False, reason, float(times[reason])
    x = sol.y[:, -1]
    ok = np.max(np.abs(x[:n] - q_ref)) < c.q_tol and np.max(np.abs(x[n:])) < c.dq_tol
    return bool(ok), "survived" if ok else "not_recovered", None


@pytest.mark.parametrize("strategy, push", [("lqr", 20.0), ("atr", 35.0), ("utr", 30.0), ("mnp", -18.0)])
def test_the_state_at_the_horizon_is_the_newton_euler_loops(atlas, strategy, push, record_deviation):
    """A survived run's final state, continuous integrator vs DOP853 (rtol 1e-11) on Newton-Euler."""
    sim = Simulator(atlas, Q_SSE, strategy, Settings(horizon=1.0), integrator="continuous")
    x = sim.run([push])[: 2 * atlas.n, 0]
    loop = _reference(sim)
    ref = loop.run(push, 1.0, dt_sample=0.5, rtol=1e-11, atol=1e-11, max_step=5e-3)
    xr = np.r_[ref.q[-1], ref.dq[-1]]
    err = record_deviation("continuous integrator: final state vs DOP853 Newton-Euler [rad, rad/s]",
                           np.max(np.abs(x - xr)))
    assert err < 1e-6, (x, xr)


@pytest.mark.parametrize("strategy, push, settings", [
    ("atr", 45.0, None), ("utr", 41.0, None), ("lqr", 30.0, None), ("atr", 46.0, Settings(control_period=0.005)),
])
def test_a_failure_is_located_where_a_fine_fixed_step_sees_it(atlas, strategy, push, settings, record_deviation):
    """The same reason as RK4 at 0.1 ms, and a time within that step of it (RK4 records the start of
    the first step whose state fails); the effort until the horizon, and the state, of a survived run agree."""
    sim = Simulator(atlas, Q_SSE, strategy, settings, integrator="continuous")
    s = sim.settings
    fine = sim.variant(Settings(horizon=s.horizon, dt=1e-4, control_period=s.control_period), integrator="fixed")
    oc, of = sim.outcomes([push])[0], fine.outcomes([push])[0]
    assert oc.reason == of.reason != "survived"
    dev = record_deviation("continuous integrator: |t_fail - t_fail at 0.1 ms RK4| [s]", abs(oc.t_fail - of.t_fail))
    assert dev <= 1e-4 + 1e-7, (oc.t_fail, of.t_fail)


@pytest.mark.parametrize("push, joint, horizon", [(25.0, 2, 0.5), pytest.param(10.0, 1, 2.0, marks=pytest.mark.slow)])
def test_a_torque_peak_between_the_samples_is_caught_at_the_parabolas_peak(atlas, push, joint, horizon,
                                                                           record_deviation):
    """A torque limit set halfway between the largest torque at the integrator's samples and the true peak
    (RK4 at 0.1 ms): no sample exceeds it, so only the criterion evaluated at the peak of the parabola
    through the samples sees the failure (at 0.14 s and at 1.47 s); the same reason as RK4 at 0.1 ms and a
    time within 1 ms of it."""
    settings = Settings(horizon=horizon)
    fine_settings = Settings(horizon=horizon, dt=1e-4)
    sampled = Simulator(atlas, Q_SSE, "lqr", settings, integrator="continuous").outcomes([push])[0].peak_tau[joint]
    true = Simulator(atlas, Q_SSE, "lqr", fine_settings).outcomes([push])[0].peak_tau[joint]
    assert true > sampled + 1e-6, (sampled, true)  # the samples miss the peak by more than roundoff
    limits = [1e4] * atlas.n
    limits[joint] = 0.5 * (sampled + true)
    criteria = Criteria(torque_limit=tuple(limits))
    oc = Simulator(atlas, Q_SSE, "lqr", settings, criteria, integrator="continuous").outcomes([push])[0]
    of = Simulator(atlas, Q_SSE, "lqr", fine_settings, criteria).outcomes([push])[0]
    assert oc.reason == of.reason == "torque_limit", (oc, of)
    dev = record_deviation("continuous integrator: |t_fail - 0.1 ms RK4| of a peak between samples [s]",
                           abs(oc.t_fail - of.t_fail))
    assert dev < 1e-3, (oc.t_fail, of.t_fail)


def test_a_survived_run_ends_at_the_horizon_as_a_fine_fixed_step(atlas, record_deviation):
    sim = Simulator(atlas, Q_SSE, "atr", integrator="continuous")
    fine = sim.variant(Settings(dt=2.5e-4), integrator="fixed")
    a, b = sim.run([30.0])[:, 0], fine.run([30.0])[:, 0]
    L = sim.layout
    assert np.max(np.abs(a[: 2 * atlas.n] - b[: 2 * atlas.n])) < 1e-6
    rel = record_deviation("continuous integrator: relative effort vs 0.25 ms RK4",
                           abs(a[L.index("effort")] / b[L.index("effort")] - 1))
    assert rel < 1e-6
    assert sim.outcomes([30.0])[0].survived


@lru_cache(maxsize=None)
def _poses() -> tuple:
    out = []
    for i, y in enumerate((0.72, 0.80, 0.90)):
        q, _ = feasible_poses(ATLAS, y, 4, seed=70 + i)
        out += list(q)
    return tuple(out[:10])


@pytest.mark.slow
@pytest.mark.parametrize("index", range(10))
@pytest.mark.parametrize("strategy", ["lqr", "atr"])
def test_the_bound_brackets_the_newton_euler_loops_bound(index, strategy, record_deviation):
    """On 10 poses x LQR/ATR (40 sides): the continuous bound p is survived by the event-located DOP853
    integration of the Newton-Euler loop and p + tol fails there, so p <= its bound < p + tol."""
    sim = Simulator(ATLAS, _poses()[index], strategy, Settings(horizon=2.0))
    b = bounds_of(sim, tol=TOL, method="continuous", check=False)
    for sign, p in ((+1, b.p_plus), (-1, -b.p_minus)):
        if p == 0:
            continue
        ok, _, _ = _survives_reference(sim, sign * p)
        bad, reason, _ = _survives_reference(sim, sign * (p + TOL))
        assert ok and not bad, (sign, p, reason)
        record_deviation("continuous bounds: sides bracketing the DOP853 Newton-Euler bound (count)", 1)


def test_the_reference_oracle_sees_the_failures_the_criteria_name():
    """The test's own oracle: a large ATR push lifts the foot off, LQR's CoP leaves the RoT at t = 0+."""
    sim = Simulator(ATLAS, Q_SSE, "atr", Settings(horizon=1.0), Criteria())
    assert _survives_reference(sim, 46.0, rtol=1e-8)[1] == "lift_off"
    assert _survives_reference(Simulator(ATLAS, Q_SSE, "lqr", Settings(horizon=1.0)), 30.0)[:2] == (False,
                                                                                                   "cop_left_rot")
