"""Shipped robots by name: ``Robot.load("talos")``, ``--robot talos``, ``robot: talos`` in a study, read as
package resources; ``balance-opt robots`` lists them; ``robot from-urdf --json``; the wheel carries the files."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import yaml

from balance_opt.cli.main import main
from balance_opt.errors import ConfigError, RobotError
from balance_opt.robot import shipped
from balance_opt.robot.model import Robot
from balance_opt.study.load import load_config
from balance_opt.study.run import plan_config

ROOT = Path(__file__).resolve().parents[1]
FILES = ROOT / "balance_opt" / "robots"
NAMES = sorted(p.stem for p in FILES.glob("*.yaml"))
TALOS_POSE = "0.6183,1.6980,1.6487"  # Talos's least-effort pose at y_CoM = 0.626 m (results/beyond/robots)


def test_every_file_of_the_robots_folder_is_a_name():
    assert list(shipped.names()) == NAMES and {"atlas", "talos", "g1", "romeo", "human_75kg_178cm"} <= set(NAMES)
    assert Robot.names() == tuple(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_a_name_loads_exactly_the_shipped_file(name):
    from_file = Robot.from_yaml(FILES / f"{name}.yaml")
    by_name = Robot.load(name)
    # the content the task keys hash (Robot.to_dict, source included), not only the dynamics' numbers
    assert by_name.to_dict() == from_file.to_dict() and by_name == from_file
    assert Robot.load(f"{name}.yaml").to_dict() == from_file.to_dict()
    assert Robot.builtin(name).to_dict() == from_file.to_dict()


def test_talos_by_name_carries_its_provenance():
    talos = Robot.load("talos")
    assert talos.name == "talos" and talos.n == 3
    assert talos.source["urdf"].endswith("talos_full_v2.urdf") and talos.source["package"] == "example-robot-data 6.0.0"


def test_a_file_of_that_name_wins_over_the_shipped_robot_only_where_the_spec_is_a_file(tmp_path, monkeypatch):
    mine = Robot.atlas().to_dict() | {"name": "my-talos"}
    (tmp_path / "talos.yaml").write_text(yaml.safe_dump(mine))
    monkeypatch.chdir(tmp_path)
    assert Robot.load("talos.yaml").name == "my-talos"  # the file in the working directory
    assert Robot.load("./talos.yaml").name == "my-talos"
    assert Robot.load("talos").name == "talos"  # a bare name is always the shipped robot
    assert Robot.load("talos.yaml", folder=tmp_path / "elsewhere").name == "talos"  # no such file there


def test_an_unknown_name_is_one_line_listing_the_names(tmp_path):
    with pytest.raises(RobotError) as err:
        Robot.load("hubo")
    text = str(err.value)
    assert "'hubo' is neither a robot name" in text and "talos" in text and "balance-opt robots" in text
    assert "\n" not in text
    with pytest.raises(RobotError, match="unknown robot name 'hubo'; the shipped robots are atlas, g1"):
        Robot.builtin("hubo")
    with pytest.raises(RobotError, match="looked for"):
        Robot.load("nope.yaml", folder=tmp_path)


def test_a_path_is_never_taken_for_a_name():
    assert shipped.name_of("talos") == "talos" and shipped.name_of("talos.yaml") == "talos"
    for spec in ("robots/talos.yaml", "./talos", "../talos.yaml", "/talos", "talos.yml", "", "Talos"):
        assert shipped.name_of(spec) is None, spec


# ------------------------------------------------------------------ studies
def _study(tmp_path: Path, robot: str) -> Path:
    path = tmp_path / "study.yaml"
    path.write_text(f"study: s\nrobot: {robot}\nheights: [0.626]\nposes: [effort]\n"
                    "bounds: {strategies: [lqr], tol: 0.05}\n")
    return path


def _pose_inputs(path: Path) -> list[dict]:
    specs, _ = plan_config(load_config(path, run_code=False))
    return [s.build({}).inputs() for s in specs if not s.deps]


def test_a_study_names_a_shipped_robot_with_the_same_tasks_as_its_file(tmp_path):
    by_name = load_config(_study(tmp_path, "talos"), run_code=False)
    assert by_name.studies[0].robot.to_dict() == Robot.load("talos").to_dict()
    (tmp_path / "p").mkdir()
    by_path = _study(tmp_path / "p", str(FILES / "talos.yaml"))
    assert _pose_inputs(_study(tmp_path, "talos")) == _pose_inputs(by_path)


def test_a_study_with_an_unknown_robot_name_is_one_line(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_config(_study(tmp_path, "tallos"), run_code=False)
    assert "robot: 'tallos' is neither a robot name (atlas, g1" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("path", sorted((ROOT / "studies" / "beyond" / "robots").glob("*.yaml")), ids=lambda p: p.stem)
def test_the_robot_studies_name_their_robots(path):
    """They reach the shipped files by name, so they work wherever the package is installed; the robot
    (what their task keys hash) is the shipped file's content."""
    spec = yaml.safe_load(path.read_text())["robot"]
    assert spec in shipped.names(), spec
    study = load_config(path, run_code=False).studies[0]
    assert study.robot.to_dict() == Robot.from_yaml(FILES / f"{spec}.yaml").to_dict()


# ------------------------------------------------------------------ the command line
def test_balance_opt_robots_lists_every_name_with_links_and_source(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for name in NAMES:
        assert f"  {name} " in out
    assert "talos_full_v2.urdf (example-robot-data 6.0.0)" in out and "de Leva (1996)" in out
    assert "3: shanks, thighs, torso" in out

    assert main(["robots", "--json"]) == 0
    entries = {e["name"]: e for e in json.loads(capsys.readouterr().out)["robots"]}
    assert sorted(entries) == NAMES
    talos = entries["talos"]
    assert talos["links"] == 3 and talos["link_names"] == ["shanks", "thighs", "upper body"]
    assert talos["mass"] == pytest.approx(Robot.load("talos").total_mass)
    assert talos["upright_com_height"] == pytest.approx(0.895, abs=5e-4)  # docs/guide/robots.md's table
    assert talos["provenance"]["urdf"].endswith("talos_full_v2.urdf")
    assert talos["file"] == "balance_opt/robots/talos.yaml"
    assert entries["atlas"]["provenance"] is None and entries["atlas"]["source"].startswith("The paper's three-link")
    assert entries["atlas"]["upright_com_height"] == pytest.approx(0.967, abs=5e-4)


@pytest.mark.parametrize("spec", ["talos", "talos.yaml"])
def test_the_robot_flag_takes_a_name(spec, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no file talos.yaml here: the shipped robot
    assert main(["simulate", "--robot", spec, "--pose", TALOS_POSE, "--push", "5", "--horizon", "0.05", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["push"] == 5.0


def test_an_unknown_robot_flag_is_one_line(capsys):
    assert main(["simulate", "--robot", "hubo", "--pose", TALOS_POSE, "--push", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert "'hubo' is neither a robot name" in err and len(err.splitlines()) == 1


def test_robot_from_urdf_prints_json_on_request(tmp_path, capsys):
    pytest.importorskip("pinocchio", reason="robot from-urdf needs Pinocchio (pip install pin)")
    out = tmp_path / "r.yaml"
    code = main(["robot", "from-urdf", str(ROOT / "tests" / "data" / "planar3.urdf"),
                 "--joint", "left_ankle_pitch+right_ankle_pitch", "--joint", "left_knee+right_knee",
                 "--joint", "left_hip_pitch+right_hip_pitch", "--signs", "1,-1,1", "--sole", "left_foot",
                 "-o", str(out), "--json"])
    assert code == 0
    got = json.loads(capsys.readouterr().out)
    written = Robot.load(out)
    assert got["output"] == str(out) and got["links"] == 3 and got["mass"] == pytest.approx(written.total_mass)
    assert Robot.from_dict(got["robot"]) == written
    assert set(got["pinocchio_check"]) >= {"M", "Phi", "com", "samples"}


# ------------------------------------------------------------------ packaging
@pytest.mark.slow
def test_the_wheel_carries_the_shipped_robots(tmp_path):
    """What ``pip install .`` installs holds every robot file, so the names resolve outside the source tree
    (builds the wheel with pip; its build dependencies come from the package index)."""
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", "results", "docs", "build", "*.egg-info", ".ci-venv", "__pycache__", "out", ".pytest_cache"))
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path / "w"),
                           str(src)], capture_output=True, text=True, timeout=900)
    if proc.returncode != 0 and "Could not find a version" in proc.stderr + proc.stdout:
        pytest.skip("the build dependencies are not reachable")
    assert proc.returncode == 0, proc.stderr[-2000:]
    (wheel,) = (tmp_path / "w").glob("balance_opt-*.whl")
    inside = set(zipfile.ZipFile(wheel).namelist())
    assert {f"balance_opt/robots/{name}.yaml" for name in NAMES} <= inside
    assert "balance_opt/robot/shipped.py" in inside
