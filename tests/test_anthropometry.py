"""A person from de Leva (1996): the table's own totals, the body height, the CoM
height of upright stance, and statics (a static pose has its CoP under its CoM)."""

from __future__ import annotations

import numpy as np
import pytest

from balance_opt import Model
from balance_opt.robot.human import DE_LEVA_1996, human

CASES = [(n, sex) for n in (2, 3, 4) for sex in ("male", "female")]


def test_the_tables_masses_sum_to_the_whole_body():
    for col in (0, 1):
        total = sum(row[2][col] * (1 if k in ("head", "trunk") else 2) for k, row in DE_LEVA_1996.items())
        assert total == pytest.approx(100.0, abs=0.02)


@pytest.mark.parametrize("n,sex", CASES)
def test_links_and_feet_carry_the_body_mass(n, sex):
    robot = human(mass=75.0, height=1.78, sex=sex, segments=n)
    assert robot.n == n
    assert robot.total_mass + robot.source["feet_mass"] == pytest.approx(75.0, rel=2e-4)  # the table sums to 99.99 %


@pytest.mark.parametrize("n,sex", CASES)
def test_upright_chain_and_ankle_height_make_the_body_height(n, sex):
    """Straight segment lengths stacked overestimate the stature slightly (the head and trunk
    endpoints are not on one vertical): within 2.5 %."""
    robot = human(mass=75.0, height=1.78, sex=sex, segments=n)
    top = Model(robot).joint_positions(np.zeros(n))[-1, 1] + robot.source["ankle_height"]
    assert top == pytest.approx(1.78, rel=0.025)


@pytest.mark.parametrize("n,sex", CASES)
def test_com_of_upright_stance_is_057_to_060_of_the_height(n, sex):
    """Without the feet, from the table by hand: 0.593 H (male), 0.570 H (female); the window
    excludes a model that doubles the paired segments' CoM distances with their masses
    (0.546 H and 0.529 H). tests/test_human_deleva.py checks the values themselves."""
    robot = human(mass=75.0, height=1.78, sex=sex, segments=n)
    y = Model(robot).com(np.zeros(n))[1] + robot.source["ankle_height"]
    assert 0.565 < y / 1.78 < 0.60


def test_the_segment_count_does_not_change_the_upright_com():
    coms = [Model(human(segments=n)).com(np.zeros(n)) for n in (2, 3, 4)]
    assert np.allclose(coms, coms[0], atol=1e-12)


@pytest.mark.parametrize("n,sex", CASES)
def test_static_pose_has_its_cop_under_its_com(n, sex):
    model = Model(human(mass=75.0, height=1.78, sex=sex, segments=n))
    q = np.array([0.1, 0.3, 0.25, 0.1][:n])
    assert model.cop(q, np.zeros(n), model.Phi(q)) == pytest.approx(model.com(q)[0], abs=1e-12)


def test_foot_and_rot_from_the_foot_length():
    robot = human(height=1.78)
    assert robot.foot[1] - robot.foot[0] == pytest.approx(0.152 * 1.78, abs=1e-5)
    assert robot.foot[0] < robot.rot[0] < 0 < robot.rot[1] < robot.foot[1]


def test_bad_sex_is_refused_with_the_choices():
    with pytest.raises(ValueError, match="'male' or 'female'"):
        human(sex="x")
