"""The robot description: the paper's Atlas model, YAML round trips, and
validation errors that tell the user what to fix."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml

import newton_euler as ne
from balance_opt import Link, LinearConstraint, Robot, RobotError

# Table I of the paper: (name, m_i [kg], J_i [kg m^2], l_i [m], l_c,i [m])
TABLE_I = [
    ("shanks", 8.934, 0.163, 0.422, 0.230),
    ("thighs", 17.093, 0.311, 0.424, 0.199),
    ("torso", 61.990, 3.420, 0.752, 0.322),
]


def test_atlas_has_the_parameters_of_table_I():
    robot = Robot.atlas()
    assert robot.n == 3
    for link, (name, m, J, l, lc) in zip(robot.links, TABLE_I):
        assert link.name == name
        assert (link.mass, link.inertia, link.length, link.com) == (m, J, l, lc)
    assert robot.total_mass == pytest.approx(8.934 + 17.093 + 61.990)


def test_atlas_has_the_papers_signs_foot_rot_and_eq_15_limits():
    """s = (+1, -1, +1) so that phi_3 = theta_1 - theta_2 + theta_3 is the torso angle;
    support polygon [-0.05, 0.20] m, RoT [-0.04, 0.18] m; 0 <= theta_1 <= pi/2,
    0 <= theta_2,3 <= pi, theta_1 - theta_2 + theta_3 >= 0 (Eq. 15)."""
    robot = Robot.atlas()
    assert robot.signs == (1, -1, 1)
    assert robot.foot == (-0.05, 0.20)
    assert robot.rot == (-0.04, 0.18)
    assert robot.lower == (0.0, 0.0, 0.0)
    assert robot.upper == pytest.approx((math.pi / 2, math.pi, math.pi))
    assert robot.constraints == (LinearConstraint((1.0, -1.0, 1.0), 0.0),)


def test_parameter_vector_layout():
    robot = Robot.atlas()
    P = robot.parameters()
    cols = list(zip(*[row[1:] for row in TABLE_I]))
    assert P == [*cols[0], *cols[1], *cols[2], *cols[3], robot.gravity, 0.0, 0.0, 0.0]


def test_perpendicular_com_offset_round_trips_through_yaml_and_defaults_to_zero(tmp_path):
    robot = Robot.atlas()
    assert all(link.com_perp == 0.0 for link in robot.links)
    assert "com_perp" not in yaml.safe_dump(robot.to_dict())  # the paper's files stay as they were
    links = list(robot.links)
    links[2] = Link(61.99, 3.42, 0.752, 0.322, sign=1, name="torso", com_perp=-0.031)
    shifted = Robot(links=tuple(links), name="shifted", source={"note": "a test"})
    shifted.to_yaml(tmp_path / "r.yaml")
    back = Robot.from_yaml(tmp_path / "r.yaml")
    assert back.links[2].com_perp == -0.031 and back.parameters()[-1] == -0.031
    assert back.source == {"note": "a test"}


def test_with_rot_replaces_only_the_region_of_trust():
    robot = Robot.atlas()
    other = robot.with_rot((-0.03, 0.15))
    assert other.rot == (-0.03, 0.15)
    assert other.links == robot.links and other.foot == robot.foot
    with pytest.raises(RobotError, match="must lie inside the support polygon"):
        robot.with_rot((-0.06, 0.15))


# ------------------------------------------------------------------- YAML
@pytest.mark.parametrize("robot", [Robot.atlas(), ne.random_robot(np.random.default_rng(5), 4),
                                   ne.random_robot(np.random.default_rng(6), 1, signs=[-1])],
                         ids=["atlas", "random-n4", "random-n1"])
def test_yaml_round_trip_gives_the_same_robot(robot, tmp_path):
    path = tmp_path / "robot.yaml"
    robot.to_yaml(path)
    again = Robot.from_yaml(path)
    assert again == robot
    assert again.parameters() == robot.parameters()
    assert Robot.load(path) == robot
    assert Robot.load(str(path)) == robot


def test_load_by_builtin_name():
    assert Robot.load("atlas") == Robot.atlas()
    assert Robot.builtin("atlas") == Robot.atlas()


def test_load_unknown_name_or_missing_file(tmp_path):
    with pytest.raises(RobotError, match="neither a robot name"):
        Robot.load(tmp_path / "nope.yaml")
    with pytest.raises(RobotError, match="unknown robot name 'hubo'; the shipped robots are atlas, "):
        Robot.builtin("hubo")


def test_minimal_yaml_uses_the_defaults(tmp_path):
    path = tmp_path / "one.yaml"
    path.write_text("links:\n  - {mass: 70, inertia: 5, length: 1.0, com: 0.9}\n")
    robot = Robot.from_yaml(path)
    assert robot.n == 1 and robot.signs == (1,)
    assert robot.foot == (-0.05, 0.20) and robot.rot == (-0.04, 0.18)
    assert robot.gravity == 9.81


# -------------------------------------------------------------- validation
LINK = dict(mass=10.0, inertia=0.2, length=0.5, com=0.25)


def _link(**changes):
    return Link(**{**LINK, **changes})


@pytest.mark.parametrize("changes, message", [
    (dict(mass=0.0), r"links\[0\]: mass must be > 0 kg, got 0.0"),
    (dict(mass=-2.0), r"mass must be > 0 kg, got -2.0"),
    (dict(length=0.0), r"length must be > 0 m, got 0.0"),
    (dict(length=-0.1, com=0.0), r"length must be > 0 m"),
    (dict(com=0.6), r"CoM offset com=0.6 m lies outside the link; it must be between 0 and the length 0.5 m"),
    (dict(com=-0.01), r"CoM offset com=-0.01 m lies outside the link"),
    (dict(inertia=-0.1), r"inertia about the CoM must be >= 0 kg m\^2, got -0.1"),
    (dict(sign=0), r"sign must be \+1 or -1, got 0"),
    (dict(sign=2), r"sign must be \+1 or -1, got 2"),
    (dict(lower=1.0, upper=0.5), r"joint limits contradict: lower=1.0 > upper=0.5 rad"),
    (dict(mass=float("nan")), r"mass must be a finite number, got nan"),
    (dict(inertia="0.2"), r"inertia must be a finite number, got '0.2'"),
    (dict(length=True), r"length must be a finite number, got True"),
])
def test_invalid_link_is_rejected_with_a_message(changes, message):
    with pytest.raises(RobotError, match=message):
        Robot(links=(_link(**changes),))


def test_error_names_the_offending_link():
    with pytest.raises(RobotError, match=r"robot 'biped', links\[1\] \(thigh\): mass must be > 0 kg"):
        Robot(links=(_link(), _link(mass=-1.0, name="thigh")), name="biped")


@pytest.mark.parametrize("kwargs, message", [
    (dict(rot=(-0.06, 0.18)), r"Region of Trust \[-0.06, 0.18\] must lie inside the support polygon \(foot\) \[-0.05, 0.2\]"),
    (dict(rot=(-0.04, 0.25)), r"must lie inside the support polygon"),
    (dict(rot=(0.01, 0.18)), r"must contain the ankle x = 0"),
    (dict(rot=(0.1, 0.05)), r"rot must be \[x_min, x_max\] with x_min < x_max"),
    (dict(foot=(0.05, 0.20), rot=(0.06, 0.18)), r"foot must be \[x_heel, x_toe\] with x_heel < 0 < x_toe"),
    (dict(foot=(-0.05, 0.1, 0.2)), r"foot must be \[x_heel, x_toe\]"),
    (dict(rot=(-0.04,)), r"rot must be \[x_min, x_max\]"),
    (dict(foot=(-0.05, "toe")), r"foot must be two numbers \[x_min, x_max\] in metres"),
    (dict(rot=0.1), r"rot must be two numbers"),
    (dict(gravity=0.0), r"gravity must be > 0 m/s\^2, got 0.0"),
    (dict(gravity="9.81"), r"gravity must be a finite number \[m/s\^2\], got '9.81'"),
    (dict(links=()), r"needs at least one link; 'links' is empty"),
    (dict(constraints=(LinearConstraint((1.0, -1.0), 0.0),)),
     r"constraints\[0\]: coeffs has 2 entries; it needs one per link \(1\)"),
])
def test_invalid_robot_is_rejected_with_a_message(kwargs, message):
    kwargs = {"links": (_link(),), **kwargs}
    with pytest.raises(RobotError, match=message):
        Robot(**kwargs)


ATLAS_YAML = Robot.atlas().to_dict()


def _mutated(mutate):
    data = copy.deepcopy(ATLAS_YAML)
    mutate(data)
    return data


def _set_link(i, key, value):
    def mutate(data):
        data["links"][i][key] = value
    return mutate


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.update(colour="red"), r"unknown key\(s\) \['colour'\]; allowed keys are"),
    (lambda d: d["links"][1].update(stiffness=3.0), r"links\[1\]: unknown key\(s\) \['stiffness'\]; allowed are"),
    (lambda d: d.pop("links"), r"missing key 'links'"),
    (lambda d: d.update(links=[]), r"'links' must be a non-empty list of link mappings"),
    (lambda d: d.update(links={"mass": 1.0}), r"'links' must be a non-empty list"),
    (lambda d: d["links"].append(3.0), r"links\[3\] must be a mapping"),
    (lambda d: d["links"][0].pop("inertia"), r"links\[0\]: missing key\(s\) \['inertia'\]"),
    (_set_link(0, "mass", -8.9), r"robot.yaml: robot 'atlas', links\[0\] \(shanks\): mass must be > 0 kg"),
    (_set_link(1, "length", 0), r"links\[1\] \(thighs\): length must be > 0 m"),
    (_set_link(2, "com", 0.9), r"links\[2\] \(torso\): CoM offset com=0.9 m lies outside the link"),
    (_set_link(2, "inertia", -3.42), r"inertia about the CoM must be >= 0"),
    (_set_link(1, "sign", 3), r"sign must be \+1 or -1, got 3"),
    (_set_link(0, "lower", 2.0), r"joint limits contradict: lower=2.0 > upper=1.57"),
    (lambda d: d.update(rot=[-0.04, 0.25]), r"Region of Trust \[-0.04, 0.25\] must lie inside the support polygon"),
    (lambda d: d.update(foot=[-0.05, 0.1, 0.2]), r"'foot' must be a list of two numbers \[x_min, x_max\] in metres"),
    (lambda d: d.update(rot=0.18), r"'rot' must be a list of two numbers"),
    (lambda d: d.update(rot=[-0.04, "edge"]), r"rot must be two numbers \[x_min, x_max\] in metres"),
    (lambda d: d["constraints"][0].update(coeffs=[1.0, -1.0]), r"constraints\[0\]: coeffs has 2 entries; it needs one per link \(3\)"),
    (lambda d: d["constraints"][0].update(coeffs=[1.0, "x", 1.0]), r"constraints\[0\]: coeffs must be a list of numbers"),
    (lambda d: d["constraints"][0].update(weight=2.0), r"constraints\[0\] must be a mapping \{coeffs: \[...\], min: value\}"),
    (lambda d: d.update(constraints=[[1.0, -1.0, 1.0]]), r"constraints\[0\] must be a mapping"),
])
def test_invalid_yaml_is_rejected_with_a_message(mutate, message, tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(_mutated(mutate), sort_keys=False))
    with pytest.raises(RobotError, match=message):
        Robot.from_yaml(path)
    with pytest.raises(RobotError, match=message):
        Robot.load(path)


def test_unparsable_yaml_is_rejected_with_a_message(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("links: [ {mass: 1, inertia: 0.1\nfoot: ]\n")
    with pytest.raises(RobotError, match=r"broken.yaml: not valid YAML"):
        Robot.from_yaml(path)


@pytest.mark.parametrize("text", ["", "- 1\n- 2\n", "just a string\n"])
def test_yaml_that_is_not_a_mapping_is_rejected(text, tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    with pytest.raises(RobotError, match=r"expected a mapping with keys"):
        Robot.from_yaml(path)
