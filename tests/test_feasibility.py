"""A setpoint outside the joint limits, the linear constraints or with its CoM outside the
Region of Trust is refused by the API and the CLI, naming what it breaks, unless allowed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from balance_opt import Link, Model, Robot
from balance_opt.bounds.search import perturbation_bounds
from balance_opt.errors import InfeasibleSetpoint
from balance_opt.sim.feasibility import setpoint_violations
from balance_opt.poses.optimise import optimise_pose
from balance_opt.options import Settings
from balance_opt.sim.simulator import Simulator, simulate
from test_cli_sim import balance_opt

# one rigid link, CoM 0.9 m up the link: x_com = 0.9 sin(theta), by hand
ONE_LINK = Model(Robot(links=(Link(mass=60.0, inertia=5.0, length=1.0, com=0.9, lower=-1.0, upper=1.0),),
                       name="one-link"))
SHORT = Settings(horizon=0.5)
EDGE = math.asin(0.18 / 0.9)  # the lean that puts the one-link CoM on the RoT's toe edge


@pytest.mark.parametrize("entry", ["Simulator", "simulate", "perturbation_bounds"])
def test_a_setpoint_beyond_a_joint_limit_is_refused_naming_the_joint_and_the_limit(entry, atlas):
    q = [2.0, 0.4, 0.3]  # theta_1 beyond its upper limit pi/2
    call = {"Simulator": lambda: Simulator(atlas, q, "atr", SHORT),
            "simulate": lambda: simulate(atlas, q, 10.0, "atr", settings=SHORT),
            "perturbation_bounds": lambda: perturbation_bounds(atlas, q, "atr", settings=SHORT)}[entry]
    with pytest.raises(InfeasibleSetpoint, match=r"links\[0\] \(shanks\).*above its upper limit 1\.5708"):
        call()


def test_a_setpoint_breaking_the_torso_constraint_is_refused_naming_it(atlas):
    with pytest.raises(InfeasibleSetpoint, match=r"constraints\[0\]: theta_1 - theta_2 \+ theta_3 = -1\.6 rad violates >= 0"):
        Simulator(atlas, [0.1, 2.0, 0.3], "lqr", SHORT)


def test_a_setpoint_with_its_com_beyond_the_rot_is_refused_and_the_edge_itself_is_not():
    """Against the CoM by hand: 0.9 sin(theta) beyond 0.18 m is refused, on the edge accepted."""
    assert 0.9 * math.sin(0.25) > 0.18
    with pytest.raises(InfeasibleSetpoint, match=r"x_com = 0\.22266.* outside the Region of Trust \[-0\.04, 0\.18\]"):
        Simulator(ONE_LINK, [0.25], "lqr", SHORT)
    assert setpoint_violations(ONE_LINK, [EDGE]) == []
    assert setpoint_violations(ONE_LINK, [EDGE + 1e-6]) != []
    assert setpoint_violations(ONE_LINK, [math.asin(-0.04 / 0.9) - 1e-6]) != []


def test_every_violation_is_listed_and_a_limit_itself_is_feasible(atlas):
    robot = ONE_LINK.robot
    assert setpoint_violations(ONE_LINK, [robot.links[0].upper]) == ["CoM: x_com = 0.757324 m lies outside the "
                                                                     "Region of Trust [-0.04, 0.18] m"]
    assert len(setpoint_violations(atlas, [2.0, -0.1, 0.3])) == 3  # theta_1 high, theta_2 low, CoM
    assert setpoint_violations(atlas, [0.2, 0.2, 0.0]) == []  # theta_3 = 0 and the constraint = 0: on two limits


def test_allow_infeasible_simulates_it_anyway():
    tr = simulate(ONE_LINK, [0.25], 0.0, "lqr", settings=SHORT, allow_infeasible=True)
    assert tr.outcome.reason == "cop_left_rot" and tr.outcome.t_fail == 0.0


@pytest.mark.parametrize("y_com", [0.6, 0.76, 0.96])
def test_least_effort_poses_are_feasible_and_simulate_chain_and_locked(y_com, atlas):
    q = optimise_pose(atlas, y_com, "effort", starts=4).q
    assert setpoint_violations(atlas, q, tol=1e-9) == []
    for locked in (False, True):
        sim = Simulator(atlas, q, "atr", SHORT, locked=locked)
        assert sim.outcomes([1.0])[0].survived


@pytest.mark.slow
def test_the_cli_refuses_an_infeasible_pose_and_allows_it_on_request():
    res = balance_opt("simulate", "--pose", "2.0,0.4,0.3", "--push", "10")
    assert res.returncode == 2
    assert "links[0] (shanks)" in res.stderr and "1.5708" in res.stderr and "--allow-infeasible" in res.stderr
    res = balance_opt("bounds", "--pose", "0.1,2.0,0.3", "--strategy", "lqr")
    assert res.returncode == 2 and "constraints[0]" in res.stderr and "x_com" in res.stderr
    res = balance_opt("simulate", "--pose", "2.0,0.4,0.3", "--push", "10", "--horizon", "0.5", "--allow-infeasible")
    assert res.returncode == 0, res.stderr
    assert "FAILED" in res.stdout


def test_a_robust_pose_is_feasible_is_the_first_of_its_optima_and_simulates(atlas):
    res = optimise_pose(atlas, 0.86, "maximin", "lqr", starts=2, refine=1, max_iter=2, opt_tol=0.01, seed=5)
    assert setpoint_violations(atlas, res.q, tol=1e-9) == []
    assert np.array_equal(np.asarray(res.optima[0].q), res.q)  # the returned pose is among its optima
    b = perturbation_bounds(atlas, res.q, "lqr", tol=0.01, settings=SHORT)
    assert b.p_plus > 0 > b.p_minus


def test_the_returned_pose_comes_first_among_the_optima_even_if_ipopt_never_ended_there(atlas):
    from balance_opt.poses.problem import LocalOptimum, returned_first as _returned_first

    ends = [LocalOptimum((0.3, 1.2, 1.6), (0.0, 0.76), 1.0, "Solve_Succeeded", 5, -20.0),
            LocalOptimum((0.35, 1.25, 1.61), (0.0, 0.76), 1.0, "Solve_Succeeded", 5, -21.0)]
    q = np.array([0.35, 1.25, 1.61])
    assert _returned_first(atlas, ends, q, -21.0)[0] is ends[1]
    other = np.array([0.36, 1.25, 1.61])
    out = _returned_first(atlas, ends, other, -22.0)
    assert len(out) == 3 and out[0].q == tuple(other) and "not a search end point" in out[0].status
    assert out[0].com == pytest.approx(tuple(atlas.com(other)))
