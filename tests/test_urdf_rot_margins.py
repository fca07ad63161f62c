"""The Region of Trust of a robot from a URDF with different margins at the heel and the toe:
rot = (x_heel + heel margin, x_toe - toe margin), the support polygon read from the sole's
collision box of tests/data/planar3.urdf (0.24 m long, centred 0.045 m ahead of the ankle, read
from the file here) or given as ``foot``; by the function and by the CLI (``--rot-margin heel,toe``)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

pytest.importorskip("pinocchio", reason="the URDF tests need Pinocchio (pip install pin)")

from balance_opt import Robot
from balance_opt.cli.main import main
from balance_opt.urdf.convert import robot_from_urdf

URDF = Path(__file__).parent / "data" / "planar3.urdf"
BOTH_LEGS = [("left_ankle_pitch", "right_ankle_pitch"), ("left_knee", "right_knee"), ("left_hip_pitch", "right_hip_pitch")]
HEEL_MARGIN, TOE_MARGIN = 0.02, 0.05  # [m], deliberately unequal


def sole_box(link: str = "left_foot") -> tuple[float, float]:
    """(x_heel, x_toe) [m] of the link's collision box relative to its frame, read from the URDF text
    (the foot frame sits at the ankle in this file, its x axis forward)."""
    root = ET.parse(URDF).getroot()
    col = root.find(f"./link[@name='{link}']/collision")
    x0 = float(col.find("origin").get("xyz").split()[0]) if col.find("origin") is not None else 0.0
    length = float(col.find("geometry/box").get("size").split()[0])
    return x0 - length / 2, x0 + length / 2


def test_the_sole_box_read_here_is_the_one_the_converter_uses():
    heel, toe = sole_box()
    assert (heel, toe) == pytest.approx((0.045 - 0.12, 0.045 + 0.12), abs=1e-12)  # the file's numbers
    robot = robot_from_urdf(URDF, BOTH_LEGS, signs=(1, -1, 1), sole="left_foot")
    assert robot.foot == pytest.approx((heel, toe), abs=1e-6)  # rounded to um


def test_a_heel_and_a_toe_margin_shrink_the_sole_at_their_own_ends():
    heel, toe = sole_box()
    robot = robot_from_urdf(URDF, BOTH_LEGS, signs=(1, -1, 1), sole="left_foot",
                            rot_margin=(HEEL_MARGIN, TOE_MARGIN))
    assert robot.foot == pytest.approx((heel, toe), abs=1e-6)
    assert robot.rot == pytest.approx((heel + HEEL_MARGIN, toe - TOE_MARGIN), abs=1e-6), (
        f"rot {robot.rot} for foot {robot.foot}, heel margin {HEEL_MARGIN}, toe margin {TOE_MARGIN}")


def test_a_given_support_polygon_is_shrunk_by_the_heel_margin_behind_and_the_toe_margin_ahead():
    foot = (-0.08, 0.17)
    robot = robot_from_urdf(URDF, BOTH_LEGS, signs=(1, -1, 1), foot=foot, rot_margin=(HEEL_MARGIN, TOE_MARGIN))
    assert robot.foot == pytest.approx(foot, abs=1e-12)
    assert robot.rot == pytest.approx((-0.08 + HEEL_MARGIN, 0.17 - TOE_MARGIN), abs=1e-9)
    equal = robot_from_urdf(URDF, BOTH_LEGS, signs=(1, -1, 1), foot=foot, rot_margin=0.03)
    assert equal.rot == pytest.approx((-0.08 + 0.03, 0.17 - 0.03), abs=1e-9)  # one number: both ends


def test_the_cli_takes_the_heel_margin_first_and_the_toe_margin_second(tmp_path, capsys):
    out = tmp_path / "planar3.yaml"
    code = main(["robot", "from-urdf", str(URDF), "--joint", "left_ankle_pitch+right_ankle_pitch",
                 "--joint", "left_knee+right_knee", "--joint", "left_hip_pitch+right_hip_pitch", "--signs", "1,-1,1", "--sole", "left_foot", "--rot-margin", f"{HEEL_MARGIN},{TOE_MARGIN}",
                 "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    heel, toe = sole_box()
    robot = Robot.load(out)
    assert robot.rot == pytest.approx((heel + HEEL_MARGIN, toe - TOE_MARGIN), abs=1e-6)
