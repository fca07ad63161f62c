"""Unit mistakes: a value far outside a humanoid's range (degrees for radians, cm or mm for metres, grams for
kilograms, ms for seconds) is refused in one line that names the key and suggests the unit; every message
counts links, constraints and entries from 0, as the sweep keys do (``robot.links[0].mass``)."""

from __future__ import annotations

import math

import pytest
import yaml

from balance_opt.cli.main import main
from balance_opt.errors import ConfigError, OptionError, RobotError
from balance_opt.options import Criteria, Push, Settings, build
from balance_opt.robot.model import Link, Robot
from balance_opt.study.load import load_config

ATLAS = Robot.atlas().to_dict()
POSE = "0.3546,1.2473,1.6096"  # the least-effort pose of Atlas at y_CoM = 0.76 m


def _robot_file(tmp_path, mutate) -> str:
    data = yaml.safe_load(yaml.safe_dump(ATLAS))
    mutate(data)
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def _refused(capsys, *argv) -> str:
    assert main(list(argv)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def _limits_in_degrees(d):
    d["links"][0].update(lower=-30, upper=45)


# ------------------------------------------------------------------ the robot
def test_joint_limits_in_degrees_are_refused_naming_the_key_and_radians(tmp_path, capsys):
    """The case that returned theta_1 = 31.77 rad with bounds printed as valid."""
    path = _robot_file(tmp_path, _limits_in_degrees)
    with pytest.raises(RobotError) as err:
        Robot.from_yaml(path)
    text = str(err.value)
    assert text == (f"{path}: robot 'atlas', links[0] (shanks): lower = -30 rad is beyond 2 pi rad (6.2832); joint "
                    f"limits are in radians (-30 deg = -0.5236 rad)")
    line = _refused(capsys, "pose", "--robot", path, "--y-com", "0.76")
    assert "links[0] (shanks): lower = -30 rad" in line and "radians" in line


@pytest.mark.parametrize("mutate, words", [
    (lambda d: d["links"][2].update(upper=180), ["links[2] (torso): upper = 180 rad", "180 deg = 3.1416 rad"]),
    (lambda d: [link.update(length=link["length"] * 100, com=link["com"] * 100) for link in d["links"]],
     ["links[0] (shanks): length = 42.2 m is over 5 m", "lengths are in metres (42.2 cm = 0.422 m"]),
    (lambda d: [link.update(length=link["length"] * 1000, com=link["com"] * 1000) for link in d["links"]],
     ["length = 422 m is over 5 m", "422 mm = 0.422 m"]),
    (lambda d: d["links"][1].update(mass=17093), ["links[1] (thighs): mass = 17093 kg is over 500 kg",
                                                  "17093 g = 17.093 kg"]),
    (lambda d: d["links"][2].update(inertia=34200), ["links[2] (torso): inertia = 34200 kg m^2", "kg cm^2"]),
    (lambda d: d["links"][1].update(com_perp=-20), ["links[1] (thighs): com_perp = -20 m is over 5 m"]),
    (lambda d: d.update(foot=[-5, 20], rot=[-4, 18]), ["foot [-5.0, 20.0] m reaches 20 m from the ankle",
                                                       "20 cm = 0.2 m"]),
    (lambda d: d.update(gravity=981), ["gravity = 981 m/s^2 is over 100 m/s^2", "981 cm/s^2 = 9.81 m/s^2"]),
    (lambda d: d["constraints"][0].update(min=-10), ["constraints[0]: min = -10 rad is beyond 2 pi rad",
                                                     "-10 deg = -0.1745 rad"]),
])
def test_a_robot_in_another_unit_is_refused_in_one_line(tmp_path, mutate, words):
    with pytest.raises(RobotError) as err:
        Robot.from_yaml(_robot_file(tmp_path, mutate))
    text = str(err.value)
    assert "\n" not in text
    for w in words:
        assert w in text, text


def test_the_edges_of_a_humanoid_are_accepted():
    big = Link(mass=500.0, inertia=500.0 * 25.0, length=5.0, com=5.0, lower=-2 * math.pi, upper=2 * math.pi)
    robot = Robot(links=(big,), foot=(-1.0, 1.0), rot=(-0.5, 0.5), gravity=100.0)
    assert robot.n == 1
    for name in Robot.names():  # every shipped robot is a plausible humanoid
        Robot.load(name)


def test_the_python_api_refuses_the_same_values():
    with pytest.raises(RobotError, match=r"robot 'r', links\[1\] \(knee\): upper = 90 rad is beyond 2 pi rad"):
        Robot(links=(Link(10.0, 0.2, 0.5, 0.25), Link(10.0, 0.2, 0.5, 0.25, upper=90.0, name="knee")), name="r")


# ------------------------------------------------------------------ the option sets
@pytest.mark.parametrize("cls, field, value, words", [
    (Criteria, "fall_angle", 90.0,
     "fall_angle: 90 rad is over pi rad (3.1416); it is in radians (90 deg = 1.5708 rad)"),
    (Criteria, "q_tol", 5.0, "q_tol: 5 rad is over pi rad (3.1416); it is in radians (5 deg = 0.0873 rad)"),
    (Settings, "horizon", 4000.0, "horizon: 4000 s is over 60 s; it is in seconds (4000 ms = 4 s)"),
    (Settings, "dt", 1.0, "dt: 1 s is over 0.05 s; it is in seconds (1 ms = 0.001 s)"),
    (Push, "height", 120.0, "height: 120 m is over 5 m; it is in metres (120 cm = 1.2 m)"),
])
def test_an_option_in_another_unit_is_refused_naming_the_field(cls, field, value, words):
    with pytest.raises(OptionError) as err:
        build(cls, **{field: value})
    assert str(err.value) == words


def test_the_option_edges_are_accepted():
    assert Criteria(fall_angle=math.pi).fall_angle == math.pi
    assert Settings(horizon=60.0, dt=0.05).steps == 1200


def test_the_command_line_refuses_degrees_and_milliseconds(capsys):
    line = _refused(capsys, "simulate", "--pose", POSE, "--push", "10", "--fall-angle", "90")
    assert "--fall-angle: 90 rad is over pi rad" in line and "radians" in line
    line = _refused(capsys, "simulate", "--pose", POSE, "--push", "10", "--horizon", "4000", "--dt", "1")
    assert "seconds" in line and ("--horizon" in line or "--dt" in line)


# ------------------------------------------------------------------ a study
def _study(tmp_path, text: str):
    path = tmp_path / "study.yaml"
    path.write_text("study: s\nposes: [effort]\nbounds: {strategies: [lqr]}\n" + text)
    return path


def _problems(tmp_path, text: str) -> str:
    with pytest.raises(ConfigError) as err:
        load_config(_study(tmp_path, text), run_code=False)
    return str(err.value)


def test_a_study_names_every_unit_mistake_on_its_own_line(tmp_path):
    text = _problems(tmp_path, "heights: [0.76]\nsimulation: {horizon: 4000, dt: 1}\ncriteria: {fall_angle: 90}\n")
    lines = text.splitlines()
    assert lines[0].endswith("3 problems:")
    assert sorted(line.strip() for line in lines[1:]) == [
        "criteria.fall_angle: 90 rad is over pi rad (3.1416); it is in radians (90 deg = 1.5708 rad)",
        "simulation.dt: 1 s is over 0.05 s; it is in seconds (1 ms = 0.001 s)",
        "simulation.horizon: 4000 s is over 60 s; it is in seconds (4000 ms = 4 s)",
    ]


def test_fall_angle_in_degrees_fails_study_check(tmp_path, capsys):
    path = _study(tmp_path, "heights: [0.76]\ncriteria: {fall_angle: 90}\n")
    line = _refused(capsys, "study", str(path), "--check")
    assert "criteria.fall_angle: 90 rad is over pi rad" in line


def test_heights_in_centimetres_are_refused(tmp_path):
    assert "heights: entry [1] = 76 m is over 5 m" in _problems(tmp_path, "heights: [0.7, 76]\n")
    assert "76 cm = 0.76 m" in _problems(tmp_path, "heights: [0.7, 76]\n")


def test_an_inline_robot_names_its_key_once_and_counts_from_0(tmp_path):
    robot = yaml.safe_load(yaml.safe_dump(ATLAS))
    robot["links"][1]["mass"] = -1
    text = _problems(tmp_path, "heights: [0.76]\nrobot: " + yaml.safe_dump(robot, default_flow_style=True))
    assert "robot: robot 'atlas', links[1] (thighs): mass must be > 0 kg, got -1" in text
    assert "robot: robot:" not in text
    robot["links"][1] = robot["links"][1] | {"mass": 17.093, "stiffness": 3}
    text = _problems(tmp_path, "heights: [0.76]\nrobot: " + yaml.safe_dump(robot, default_flow_style=True))
    assert "robot: links[1]: unknown key(s) ['stiffness']" in text and "robot: robot:" not in text


def test_an_inline_robot_in_degrees_is_refused(tmp_path):
    robot = yaml.safe_load(yaml.safe_dump(ATLAS))
    _limits_in_degrees(robot)
    text = _problems(tmp_path, "heights: [0.76]\nrobot: " + yaml.safe_dump(robot, default_flow_style=True))
    assert "robot: robot 'atlas', links[0] (shanks): lower = -30 rad is beyond 2 pi rad" in text


def test_a_swept_link_and_its_error_use_the_same_index(tmp_path):
    text = _problems(tmp_path, "heights: [0.76]\nsweep:\n  robot.links[1].mass: [17, -1]\n")
    assert "sweep at robot.links[1].mass=-1: robot: robot 'atlas', links[1] (thighs): mass must be > 0 kg" in text


def test_torque_limit_entries_count_from_0():
    with pytest.raises(OptionError, match=r"^torque_limit: entry \[2\]: a torque limit must be > 0 N m"):
        build(Criteria, torque_limit=[100.0, None, -5.0])


def test_a_large_step_still_warns_in_one_line(tmp_path, capsys):
    path = _study(tmp_path, "heights: [0.76]\nsimulation: {horizon: 1.0, dt: 0.01}\nfigures: []\n")
    assert main(["study", str(path), "--check"]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and "warning" in err[0] and "simulation.dt: dt = 0.01 s exceeds 0.005 s" in err[0], err
