"""The recovery effort relative to the holding torque, ``Outcome.effort_rel`` = the integral of
|tau - Phi(q_ref)|^2 dt, against the independent closed loop of tests/closed_loop_reference.py
(scipy DOP853 on Newton-Euler dynamics, the holding torque Phi(q_ref) from Newton-Euler statics):
the reference's torques are sampled every 1 ms and integrated by Simpson's rule here."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import simpson

from balance_opt import LQR, Link, Model, Robot
from balance_opt.options import Criteria, Settings
from balance_opt.sim.simulator import Simulator
from closed_loop_reference import ReferenceLoop

ONE_LINK = Robot(links=(Link(mass=60.0, inertia=5.0, length=1.0, com=0.9, name="body"),), name="one-link")
Q_ONE = np.array([0.05])  # [rad]: the holding torque Phi = m g c sin(0.05), about 26 N m
PUSH = 25.0  # [kg m/s]: ATR adapts for a while (as in test_simulate)
HORIZON = 0.5  # [s]


@pytest.fixture(scope="module")
def runs():
    model = Model(ONE_LINK)
    sim = Simulator(model, Q_ONE, "atr", Settings(horizon=HORIZON), Criteria())
    outcome = sim.outcomes([PUSH])[0]
    loop = ReferenceLoop(ONE_LINK, Q_ONE, LQR(model, Q_ONE).K, "atr")
    return outcome, loop, loop.run(PUSH, HORIZON)


def test_the_effort_relative_to_the_holding_torque_is_the_integral_of_the_squared_torque_change(runs):
    outcome, loop, ref = runs
    assert np.any(ref.mode != 0)  # the premise: the run adapts, so tau is not the default law's
    # integrated over the whole horizon: survived, or only not recovered at its end
    assert outcome.reason in ("survived", "not_recovered"), outcome
    rel = simpson(np.sum((ref.tau - loop.tau_ref) ** 2, axis=1), x=ref.t)
    assert outcome.effort_rel == pytest.approx(rel, rel=1e-5), (
        f"effort_rel {outcome.effort_rel:.6g} vs the reference's integral of |tau - Phi(q_ref)|^2 {rel:.6g}")


def test_the_relative_effort_differs_from_the_absolute_by_the_cross_term_of_the_holding_torque(runs):
    """|tau|^2 - |tau - Phi|^2 = 2 tau.Phi - |Phi|^2: effort - effort_rel is the integral of that,
    by the reference's torques (a second, independent reading of the same two summaries)."""
    outcome, loop, ref = runs
    phi = loop.tau_ref
    cross = simpson(2 * ref.tau @ phi - phi @ phi, x=ref.t)
    assert outcome.effort - outcome.effort_rel == pytest.approx(cross, rel=1e-5, abs=1e-6 * outcome.effort)
