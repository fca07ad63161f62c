"""A robot from a URDF: the planar chain against Pinocchio's full model (other joints
locked, the foot fixed), the support polygon from the sole's collision box, and
errors that say what to change."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

pin = pytest.importorskip("pinocchio", reason="the URDF tests need Pinocchio (pip install pin)")

from balance_opt import Model, Robot
from balance_opt.cli.main import main
from balance_opt.errors import UrdfError
from balance_opt.urdf.convert import robot_from_urdf, urdf_joint_angles
from balance_opt.urdf.check import check_against_pinocchio

URDF = Path(__file__).parent / "data" / "planar3.urdf"
BOTH_LEGS = [("left_ankle_pitch", "right_ankle_pitch"), ("left_knee", "right_knee"), ("left_hip_pitch", "right_hip_pitch")]
POSE = {"waist_yaw": 0.3, "left_shoulder_roll": 0.25, "left_shoulder_pitch": -0.4}


@pytest.fixture(scope="module")
def lumped():
    return robot_from_urdf(URDF, BOTH_LEGS, POSE, signs=(1, -1, 1), sole="left_foot")


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


# ------------------------------------------------------------------ Pinocchio route
def _pinocchio_reference(robot, theta, pose, ankles=("left_ankle_pitch", "right_ankle_pitch")):
    """M, Phi and the moving bodies' CoM of the full URDF model (free-flyer root) with the
    chain joints at q_urdf(theta), the others at ``pose``, the left foot fixed where it is at
    theta = reference, from Pinocchio's CRBA, generalised gravity and joint Jacobians."""
    model = pin.buildModelFromUrdf(str(URDF), pin.JointModelFreeFlyer())
    data = model.createData()

    def config(chain_angles):
        q = pin.neutral(model)
        for name, value in {**pose, **chain_angles}.items():
            q[model.joints[model.getJointId(name)].idx_q] = value
        return q

    a0 = model.getJointId("left_ankle_pitch")
    pin.forwardKinematics(model, data, config({}))
    oMfoot = data.oMi[a0].copy()
    q = config(urdf_joint_angles(robot, theta))
    pin.forwardKinematics(model, data, q)
    q[:7] = pin.SE3ToXYZQUAT(oMfoot * data.oMi[a0].inverse())
    pin.computeJointJacobians(model, data, q)
    M_full = pin.crba(model, data, q)
    M_full = np.triu(M_full) + np.triu(M_full, 1).T
    g_full = pin.computeGeneralizedGravity(model, data, q)
    D = np.zeros((model.nv, robot.n))
    for k, members in enumerate(robot.source["joints"]):
        for m in members:
            D[model.joints[model.getJointId(m["joint"])].idx_v, k] = m["direction"]
    J = pin.getJointJacobian(model, data, a0, pin.ReferenceFrame.LOCAL)
    S = D.copy()
    S[:6] = -np.linalg.solve(J[:, :6], J[:, 6:] @ D[6:])
    J_right = pin.getJointJacobian(model, data, model.getJointId("right_ankle_pitch"), pin.ReferenceFrame.LOCAL)
    feet = {j for a in ankles for j in model.subtrees[model.getJointId(a)]}  # fixed to the ground
    moving = [j for j in range(1, model.njoints) if j not in feet]
    mass = sum(model.inertias[j].mass for j in moving)
    com = sum(model.inertias[j].mass * data.oMi[j].act(model.inertias[j].lever) for j in moving) / mass
    return S.T @ M_full @ S, S.T @ g_full, (com - oMfoot.translation)[[0, 2]], J_right @ S


@pytest.mark.parametrize("seed", range(5))
def test_planar_chain_equals_pinocchio_with_the_other_joints_locked(lumped, seed, record_deviation):
    """M(q), the CoM and the gravity torques of the converted chain equal the full model's
    at random q, with CoMs off the joint-to-joint lines, full inertia tensors, a yawed torso,
    a raised arm, legs of different masses and a right knee whose axis is -y."""
    model = Model(lumped)
    rng = np.random.default_rng(seed)
    for theta in rng.uniform(-0.8, 0.8, (4, 3)):
        M_ref, Phi_ref, com_ref, right_foot = _pinocchio_reference(lumped, theta, POSE)
        assert record_deviation("URDF vs Pinocchio: M (relative)", _rel(model.M(theta), M_ref)) < 1e-9
        assert record_deviation("URDF vs Pinocchio: Phi (relative)", _rel(model.Phi(theta), Phi_ref)) < 1e-9
        assert record_deviation("URDF vs Pinocchio: CoM [m]", _rel(model.com(theta), com_ref)) < 1e-9
        # the mirrored foot stays put too: lumping the legs is exact for this robot
        assert np.max(np.abs(right_foot)) < 1e-12


def test_one_leg_chain_equals_pinocchio_with_the_other_leg_locked_to_the_pelvis():
    robot = robot_from_urdf(URDF, ["left_ankle_pitch", "left_knee", "left_hip_pitch"], POSE, foot=(-0.08, 0.17))
    model = Model(robot)
    assert robot.links[2].mass > 42.0 + 10.0  # the pelvis carries the right leg
    for theta in np.random.default_rng(9).uniform(-0.8, 0.8, (5, 3)):
        M_ref, Phi_ref, com_ref, _ = _pinocchio_reference(robot, theta, POSE, ankles=("left_ankle_pitch",))
        assert _rel(model.M(theta), M_ref) < 1e-9
        assert _rel(model.Phi(theta), Phi_ref) < 1e-9
        assert _rel(model.com(theta), com_ref) < 1e-9


def test_the_converters_own_check_reports_the_same_exactness(lumped):
    check = check_against_pinocchio(lumped, URDF, samples=10)
    assert check.M < 1e-9 and check.Phi < 1e-8 and check.com < 1e-12 and check.other_foot < 1e-12


def test_masses_add_up_to_the_urdf_without_the_feet(lumped):
    import xml.etree.ElementTree as ET

    masses = {l.get("name"): float(l.find("inertial/mass").get("value"))
              for l in ET.parse(URDF).getroot().findall("link") if l.find("inertial") is not None}
    feet = sum(v for k, v in masses.items() if k.endswith("_foot") or k.endswith("_ankle"))
    assert lumped.total_mass == pytest.approx(sum(masses.values()) - feet, abs=1e-12)
    assert lumped.source["feet_mass"] == pytest.approx(feet, abs=1e-9)


def test_upright_model_pose_is_the_urdf_pose_with_vertical_joint_lines(lumped):
    """theta = 0 puts every joint-to-joint line vertical: the joints stack straight above the ankle."""
    joints = Model(lumped).joint_positions(np.zeros(3))
    assert np.allclose(joints[:3, 0], 0.0, atol=1e-12)
    # and the chain's lengths are the sagittal distances between the URDF's joints (0.41, 0.42 m roughly)
    assert lumped.links[0].length == pytest.approx(np.hypot(0.02, 0.41), abs=1e-12)
    assert lumped.links[1].length == pytest.approx(np.hypot(0.01, 0.42), abs=1e-12)


def test_static_pose_has_its_cop_under_its_com(lumped):
    model = Model(lumped)
    q = np.array([0.1, 0.3, 0.2])
    assert model.cop(q, np.zeros(3), model.Phi(q)) == pytest.approx(model.com(q)[0], abs=1e-12)


def test_support_polygon_is_the_sole_box_and_the_rot_is_inside(lumped):
    """The box is 0.24 m long, centred 0.045 m ahead of the ankle (as in the file); RoT margin 0.01 m."""
    assert lumped.foot == pytest.approx((0.045 - 0.12, 0.045 + 0.12), abs=1e-6)  # rounded to um
    assert lumped.rot == pytest.approx((0.045 - 0.11, 0.045 + 0.11), abs=1e-6)
    assert lumped.source["ankle_height"] == pytest.approx(0.065 + 0.015, abs=1e-6)


def test_joint_limits_map_through_zero_and_direction(lumped):
    """Left knee: URDF [-0.1, 2.4] rad, axis +y, paper sign -1 -> theta = q - zero (flexion
    positive); the right knee (axis -y, [-2.4, 0.1] rad) mirrors it: same range, opposite direction."""
    left, right = lumped.source["joints"][1]
    assert (left["joint"], left["direction"], right["direction"]) == ("left_knee", 1, -1)
    assert right["zero"] == pytest.approx(-left["zero"], abs=1e-12)
    assert lumped.links[1].lower == pytest.approx(-0.1 - left["zero"], abs=1e-12)
    assert lumped.links[1].upper == pytest.approx(2.4 - left["zero"], abs=1e-12)


def test_yaml_round_trip_keeps_the_source(lumped, tmp_path):
    lumped.to_yaml(tmp_path / "r.yaml")
    back = Robot.from_yaml(tmp_path / "r.yaml")
    assert back.parameters() == lumped.parameters()
    assert back.source["joints"] == lumped.source["joints"]


# ------------------------------------------------------------------------ errors
def test_missing_joint_lists_the_available_ones():
    with pytest.raises(UrdfError, match=r"no joint 'left_knee_pitch'; its movable joints are: .*left_knee"):
        robot_from_urdf(URDF, ["left_ankle_pitch", "left_knee_pitch"], foot=(-0.1, 0.2))


def test_a_roll_joint_is_not_a_pitch_joint():
    with pytest.raises(UrdfError, match=r"'left_hip_roll' rotates about \(1.000, 0.000, 0.000\).*not about the pitch axis"):
        robot_from_urdf(URDF, ["left_ankle_pitch", "left_knee", "left_hip_roll"], foot=(-0.1, 0.2))


def test_a_pitch_joint_tilted_by_the_pose_is_refused():
    with pytest.raises(UrdfError, match="not about the pitch axis"):
        robot_from_urdf(URDF, ["left_ankle_pitch", "left_knee"], {"left_hip_roll": 0.2}, foot=(-0.1, 0.2))


def test_a_urdf_without_inertials_is_refused(tmp_path):
    text = URDF.read_text()
    import re

    bare = tmp_path / "bare.urdf"
    bare.write_text(re.sub(r"<inertial>.*?</inertial>", "", text, flags=re.S))
    with pytest.raises(UrdfError, match="no link has an <inertial>"):
        robot_from_urdf(bare, ["left_ankle_pitch", "left_knee"], foot=(-0.1, 0.2))


def test_a_chain_out_of_order_is_refused():
    with pytest.raises(UrdfError, match="from the ankle upward"):
        robot_from_urdf(URDF, ["left_knee", "left_ankle_pitch", "left_hip_pitch"], foot=(-0.1, 0.2))


# --------------------------------------------------------------------------- CLI
def test_cli_writes_a_robot_yaml_that_loads(tmp_path, capsys):
    out = tmp_path / "planar3.yaml"
    code = main(["robot", "from-urdf", str(URDF), "--joint", "left_ankle_pitch+right_ankle_pitch",
                 "--joint", "left_knee+right_knee", "--joint", "left_hip_pitch+right_hip_pitch",
                 "--pose", "waist_yaw=0.3", "--pose", "left_shoulder_roll=0.25", "--pose", "left_shoulder_pitch=-0.4",
                 "--signs", "1,-1,1", "--sole", "left_foot", "-o", str(out)])
    assert code == 0
    robot = Robot.load(out)
    assert robot.parameters() == pytest.approx(
        robot_from_urdf(URDF, BOTH_LEGS, POSE, signs=(1, -1, 1), sole="left_foot").parameters(), abs=1e-12)
    text = capsys.readouterr().out
    assert "Pinocchio" in text and "ankle" in text
    assert "# " in out.read_text().splitlines()[0]  # a comment header says what the file is


def test_cli_bad_joint_prints_one_line_and_exits_2(tmp_path, capsys):
    code = main(["robot", "from-urdf", str(URDF), "--joint", "nope", "--foot=-0.1,0.2", "-o", str(tmp_path / "x.yaml")])
    assert code == 2
    err = capsys.readouterr().err
    assert "no joint 'nope'" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
