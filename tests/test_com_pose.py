"""The least-effort pose at a CoM point (balance_opt.poses.effort) against statics: its CoM (plain-numpy
Newton-Euler kinematics) is where asked, and no feasible pose with the CoM there found by a brute-force
scan of the one-dimensional set of such poses has less effort (|Phi|^2 from Newton-Euler's gravity terms)."""

from __future__ import annotations

import newton_euler as ne
import numpy as np
import pytest
from scipy.optimize import fsolve

from balance_opt import Model, Robot
from balance_opt.errors import PoseError
from balance_opt.poses.effort import least_effort_pose_at
from balance_opt.poses.optimise import optimise_pose

ATLAS = Robot.atlas()


def _scan(chain, lower, upper, x, y, count=600):
    """Feasible poses with the CoM at (x, y): for each q1 of a grid, (q2, q3) solved from several starts."""
    out = []
    for q1 in np.linspace(lower[0], upper[0], count):
        for start in ((0.5, 0.5), (1.5, 1.5), (2.5, 1.0), (1.0, 2.5)):
            def res(v, q1=q1):
                return ne.com(chain, np.r_[q1, v]) - (x, y)

            v, info, ok, _ = fsolve(res, start, full_output=True, xtol=1e-13)
            q = np.r_[q1, v]
            if ok == 1 and np.max(np.abs(res(v))) < 1e-10 and np.all(q >= lower) and np.all(q <= upper):
                out.append(q)
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("x", [0.0, 0.05, 0.12])
def test_pose_has_its_com_there_and_the_least_effort_of_a_brute_force_scan(x):
    model = Model(ATLAS)
    chain = ne.Chain.from_robot(ATLAS)
    y = 0.76
    res = least_effort_pose_at(model, x, y)
    np.testing.assert_allclose(ne.com(chain, res.q), (x, y), atol=1e-9)
    effort = float(np.sum(ne.gravity_terms(chain, res.q) ** 2))
    assert res.effort == pytest.approx(effort, rel=1e-9)
    lower, upper = np.array(ATLAS.lower), np.array(ATLAS.upper)
    scan = _scan(chain, lower, upper, x, y)
    assert len(scan) > 100
    efforts = np.array([np.sum(ne.gravity_terms(chain, q) ** 2) for q in scan])
    assert efforts.min() >= effort * (1 - 1e-9)  # nothing feasible below it
    assert efforts.min() <= effort * (1 + 1e-3)  # and the scan comes close to it (it is on the set)


def test_at_the_height_optimum_x_it_is_the_height_optimum():
    model = Model(ATLAS)
    free = optimise_pose(model, 0.76)
    at = least_effort_pose_at(model, free.com[0], 0.76)
    assert at.effort == pytest.approx(free.effort, rel=1e-7)
    np.testing.assert_allclose(at.q, free.q, atol=1e-5)


def test_bad_points_are_clear_errors():
    model = Model(ATLAS)
    with pytest.raises(PoseError, match="outside the Region of Trust"):
        least_effort_pose_at(model, 0.5, 0.76)
    with pytest.raises(PoseError, match="out of reach"):
        least_effort_pose_at(model, 0.0, 3.0, starts=4)
    one = Model(Robot(links=(ATLAS.links[0],), name="one"))
    with pytest.raises(PoseError, match="one-link robot"):
        least_effort_pose_at(one, 0.0, 0.2)


def test_optimise_pose_takes_the_com_x_and_refuses_it_with_a_robust_criterion():
    model = Model(Robot.atlas())
    via = optimise_pose(model, 0.76, x_com=0.01)
    direct = least_effort_pose_at(model, 0.01, 0.76)
    np.testing.assert_array_equal(via.q, direct.q)
    x, y = ne.com(ne.Chain.from_robot(model.robot), via.q)
    assert abs(x - 0.01) <= 1e-8 and abs(y - 0.76) <= 1e-8
    with pytest.raises(PoseError, match="x_com fixes the CoM x"):
        optimise_pose(model, 0.76, "maximin", "atr", x_com=0.01)
