"""What a recovery does (balance_opt.analysis.recovery): the CoP and ground force along a recorded torque history
against the Newton-Euler recursion of tests/newton_euler.py, and the motion features against traces whose
answers are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

import newton_euler as ne
from balance_opt import Model
from balance_opt.analysis.recovery import motion_features, recovery_samples


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_the_cop_and_ground_force_of_a_recovery_are_newton_eulers(n):
    rng = np.random.default_rng(40 + n)
    robot = ne.random_robot(rng, n)
    model, chain = Model(robot), ne.Chain.from_robot(robot)
    N = 7
    q = rng.uniform(-0.4, 0.4, (N, n))
    dq = rng.uniform(-1.0, 1.0, (N, n))
    tau = np.array([model.Phi(qk) for qk in q]) + rng.uniform(-20.0, 20.0, (N, n))
    s = recovery_samples(model, np.linspace(0.0, 0.6, N), np.hstack([q, dq]), tau)
    for k in range(N):
        ddq = ne.forward_dynamics(chain, q[k], dq[k], tau[k])
        ref = ne.inverse_dynamics(chain, q[k], dq[k], ddq)
        assert s["grf"][k] == pytest.approx(ref.grf, rel=1e-9, abs=1e-7)
        assert s["cop"][k] == pytest.approx(ref.cop, rel=1e-9, abs=1e-10)
        assert s["com"][k] == pytest.approx(ne.com(chain, q[k]), abs=1e-12)


def test_shapes_that_do_not_fit_the_robot_are_refused_naming_them():
    rng = np.random.default_rng(1)
    model = Model(ne.random_robot(rng, 2))
    with pytest.raises(ValueError, match=r"states of shape \(3, 4\)"):
        recovery_samples(model, [0.0, 0.1, 0.2], np.zeros((3, 3)), np.zeros((3, 2)))


def test_edge_times_and_excursions_of_a_known_trace():
    # the CoP rides the toe edge (0.18 m) for 0.3 s, crosses the foot, rides the heel edge (-0.04 m) from 0.5
    # to 0.8 s and rests at 0.05 m; the hip swings 0.2 sin(pi t) (its peak 0.2 rad at 0.5 s)
    rot = (-0.04, 0.18)
    t = np.linspace(0.0, 2.0, 20001)
    cop = np.interp(t, [0.0, 0.3, 0.5, 0.8, 1.0, 2.0], [0.18, 0.18, -0.04, -0.04, 0.05, 0.05])
    q_ref = np.array([0.1, 0.5, 1.2])
    q = q_ref + np.stack([0.01 * t, 0 * t, -0.2 * np.sin(np.pi * np.minimum(t, 1.0))], axis=1)
    fy = 800.0 + 100.0 * np.cos(t)
    f = motion_features(t, q, q_ref, cop, rot, fy=fy, edge=1e-3)
    # within the edge tolerance for 1 mm of each 0.22 m crossing (0.2 s): about 0.9 ms more on each side
    assert f["toe_time"] == pytest.approx(0.3 + 0.2 * 1e-3 / 0.22, abs=2e-4)
    assert f["heel_time"] == pytest.approx(0.3 + 0.2 * 1e-3 / 0.22 + 0.2 * 1e-3 / 0.09, abs=2e-4)
    assert f["last_edge"] == pytest.approx(0.8 + 0.2 * 1e-3 / 0.09, abs=2e-4)
    assert f["peak_dev"] == pytest.approx([0.02, 0.0, 0.2], abs=1e-9)
    assert f["peak_signed"] == pytest.approx([0.02, 0.0, -0.2], abs=1e-9)  # the hip went furthest backwards
    assert f["toe_first"] == 0.0
    assert f["heel_first"] == pytest.approx(0.5 - 0.2 * 1e-3 / 0.22, abs=2e-4)
    assert f["fy_range"] == pytest.approx((800.0 + 100.0 * np.cos(2.0), 900.0))
    assert f["t_peak_dev"][2] == pytest.approx(0.5, abs=1e-4)
    assert f["cop_range"] == pytest.approx(rot)
    assert f["peak_tau"] is None


def test_a_cop_that_never_reaches_an_edge_has_no_edge_time():
    t = np.linspace(0.0, 1.0, 11)
    f = motion_features(t, np.zeros((11, 2)), np.zeros(2), np.full(11, 0.05), (-0.04, 0.18), np.ones((11, 2)))
    assert (f["toe_time"], f["heel_time"], f["last_edge"]) == (0.0, 0.0, None)
    assert (f["toe_first"], f["heel_first"], f["fy_range"]) == (None, None, None)
    assert list(f["peak_tau"]) == [1.0, 1.0]
