"""The certificate's closed loop is the simulator's: with the setpoint as its reference and the default
gain throughout, the tracking rollout gives the simulator's outcomes push for push (LQR, ATR, MNP;
with limits and with a pulse); and a recovery re-integrated at the simulation step matches its nodes."""

from __future__ import annotations

import numpy as np
import pytest

from balance_opt import Criteria, Model, Push, Robot, Settings
from balance_opt.sim.simulator import Simulator
from balance_opt.viability.options import ViabilitySearch
from balance_opt.viability.problem import Transcription
from balance_opt.viability.tracking import Tracker, reference

Q_ATLAS = np.array([0.3546, 1.2473, 1.6096])  # the least-effort pose at y_CoM = 0.76 m [rad]
SHORT = Settings(horizon=2.0)


def _same(sim_outcomes, tracked):
    for o, m in zip(sim_outcomes, tracked):
        assert (m.reason, m.survived) == (o.reason, o.survived), (o.push, o.reason, m.reason)
        if o.t_fail is None:
            assert m.t_fail is None
        else:
            assert m.t_fail == pytest.approx(o.t_fail, abs=1e-9)
        if o.survived:  # a failed run's summaries stop with the simulator's chunk, the tracking run's go on
            assert m.peak_cop == pytest.approx(o.peak_cop, abs=1e-9)
            assert m.min_fy == pytest.approx(o.min_fy, rel=1e-9, abs=1e-6)
            assert m.effort == pytest.approx(o.effort, rel=1e-9)


@pytest.mark.parametrize("strategy", ["lqr", "atr", "mnp"])
def test_the_setpoint_reference_reproduces_the_simulator(strategy):
    model = Model(Robot.atlas())
    tracker = Tracker(model, Q_ATLAS, strategy, settings=SHORT, count_cop=None, clip=False)
    ref = tracker.setpoint_reference()
    pushes = np.linspace(-30.0, 60.0, 16)
    sim = Simulator(model, Q_ATLAS, strategy, SHORT)
    _same(sim.outcomes(pushes), [tracker.outcome(p, ref) for p in pushes])


@pytest.mark.slow
@pytest.mark.parametrize("case", ["limits", "pulse", "window"])
def test_the_setpoint_reference_reproduces_the_simulator_with_options(case):
    model = Model(Robot.atlas())
    push = None
    criteria = Criteria()
    if case == "limits":
        criteria = Criteria(torque_limit=[300, 300, 300], torque_limit_action="saturate", mu=0.8, joint_limits=True)
    elif case == "pulse":
        push = Push(kind="pulse", duration=0.1, height=1.0)
    else:
        criteria = Criteria(success="window", window=0.5)
    tracker = Tracker(model, Q_ATLAS, "atr", settings=SHORT, criteria=criteria, push=push, count_cop=None, clip=False)
    ref = tracker.setpoint_reference()
    pushes = np.linspace(-25.0, 50.0, 11)
    sim = Simulator(model, Q_ATLAS, "atr", SHORT, criteria, push=push)
    _same(sim.outcomes(pushes), [tracker.outcome(p, ref) for p in pushes])


@pytest.mark.slow
def test_a_recovery_reintegrated_at_the_step_meets_its_nodes():
    """The reference at 1 ms from each node, under the first-order hold of the node torques, meets the next
    node within the RK4 error of the mesh's substeps, which falls about 16-fold (fourth order) as the
    substeps halve; its torques are the node torques at the nodes and continuous between steps."""
    model = Model(Robot.atlas())
    sim = Simulator(model, Q_ATLAS, "atr", SHORT)
    traj = sim.trajectory(30.0)
    gaps = []
    for substeps in (2, 4):
        tr = Transcription(model, Q_ATLAS, settings=SHORT, options=ViabilitySearch(recovery=1.0, mesh=0.04,
                                                                                   substeps=substeps))
        r = tr.recover(30.0, tr.guess_from_samples(30.0, traj.t, np.hstack([traj.q, traj.dq]), traj.tau))
        assert r.ok
        x_a, x_b, tau, _ = reference(tr, r)
        m = int(round(tr.options.mesh / SHORT.dt))
        assert np.array_equal(x_a[::m], r.x[:-1])  # each interval starts at its node
        assert np.allclose(tau[::m, 0], r.tau[:-1], rtol=0, atol=1e-9)  # the node torques at the nodes
        assert np.allclose(tau[m - 1 :: m, 1], r.tau[1:], rtol=0, atol=1e-9)  # ... and at each interval's end
        assert np.allclose(tau[1:, 0], tau[:-1, 1], rtol=0, atol=1e-9)  # continuous from step to step
        gaps.append(np.max(np.abs(x_b[m - 1 :: m] - r.x[1:])))
    assert gaps[1] < gaps[0] / 8
    assert gaps[1] < 1e-6
