"""Every file the toolkit reads is read with a size cap and by one YAML loader, and a study file runs
no code without saying so.

* reads: a robot, study or suite file is a regular file of at most 10 MB (a URDF: 50 MB); ``/dev/zero``
  or a pipe is refused unread, a 20 MB file at once, each in one line naming the file and the cap;
* YAML: a key given twice is refused (naming the key and both lines), ``1e6`` and ``1.0e6`` are numbers,
  deep nesting and alias bombs end in one line (never a RecursionError);
* URDF: a DTD (an entity bomb, an external entity) is refused, nothing expanded;
* paths: ``out: "a\\0b"`` is refused where the study is read, naming the key;
* code: ``--check`` never imports a ``user_strategies`` file; a run names each file it loads on one
  line of stderr; a file outside the study file's folder is refused unless ``--allow-outside-code``.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from balance_opt.errors import ConfigError, RobotError, UrdfError
from balance_opt.robot.model import Robot
from balance_opt.study.load import load_config

HERE = Path(__file__).resolve().parent
ATLAS = HERE.parent / "balance_opt" / "robots" / "atlas.yaml"
URDF = HERE / "data" / "planar3.urdf"
STUDY = "study: s\nheights: [0.76]\nposes: [effort]\nbounds: {strategies: [lqr], tol: 0.05}\n"


def _limited() -> None:  # a runaway read ends in a MemoryError, not in the machine's swap
    resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))


def balance_opt(*args: str, timeout: float = 120, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "balance_opt", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, preexec_fn=_limited)


def one_line(res: subprocess.CompletedProcess, code: int = 2) -> str:
    assert res.returncode == code and "Traceback" not in res.stderr, (res.returncode, res.stderr)
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    return res.stderr.strip()


# ------------------------------------------------------------------ capped reads
def test_dev_zero_as_a_robot_is_refused_unread_in_one_line():
    # refused before any read: a read of /dev/zero would never end, and the subprocess timeout fails the test
    res = balance_opt("simulate", "--robot", "/dev/zero", "--y-com", "0.76", "--push", "3", timeout=120)
    line = one_line(res)
    assert "/dev/zero" in line and "not a regular file" in line, line
    with pytest.raises(RobotError, match="/dev/zero: is not a regular file"):
        Robot.from_yaml("/dev/zero")


def test_a_pipe_as_a_study_file_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "study.yaml"
    os.mkfifo(fifo)
    res = balance_opt("study", str(fifo), "--check", timeout=60)
    assert str(fifo) in one_line(res) and "not a regular file" in res.stderr


@pytest.mark.parametrize("kind", ["study", "robot"])
def test_a_20_mb_yaml_file_is_refused_at_once_naming_the_file_and_the_cap(tmp_path, kind):
    path = tmp_path / f"{kind}.yaml"
    filler = "# " + "x" * 98 + "\n"
    path.write_text((STUDY if kind == "study" else ATLAS.read_text()) + filler * 200_000)  # 20 MB
    assert path.stat().st_size > 20e6
    if kind == "study":
        with pytest.raises(ConfigError) as info:
            load_config(path)
    else:
        with pytest.raises(RobotError) as info:
            Robot.from_yaml(path)
    # the size cap's own message: refused by its size, before any of it is parsed
    assert str(path) in str(info.value) and "at most 10 MB" in str(info.value), info.value


def test_a_yaml_file_under_the_cap_is_still_read(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(ATLAS.read_text() + ("# " + "x" * 98 + "\n") * 1000)
    assert Robot.from_yaml(path) == Robot.atlas()


# ------------------------------------------------------------------ one YAML loader
def test_a_key_given_twice_in_a_robot_file_is_refused_naming_it_and_both_lines(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(ATLAS.read_text() + "gravity: 1.0\n")
    first = 1 + ATLAS.read_text().splitlines().index("gravity: 9.81")
    last = len(path.read_text().splitlines())
    with pytest.raises(RobotError) as info:
        Robot.from_yaml(path)
    message = str(info.value)
    assert "'gravity' is given twice" in message and f"line {first}" in message and f"line {last}" in message
    assert "\n" not in message


def test_a_key_given_twice_in_a_study_file_is_refused_at_check(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY + "simulation: {horizon: 1.0}\nsimulation: {horizon: 2.0}\n")
    line = one_line(balance_opt("study", str(cfg), "--check"))
    assert str(cfg) in line and "'simulation' is given twice" in line and "line 5" in line and "line 6" in line


def test_keys_merged_from_an_anchor_may_be_overridden(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY + "simulation: {<<: {horizon: 1.0, dt: 0.002}, horizon: 2.0}\n")
    simulation = load_config(cfg).studies[0].config.simulation
    assert simulation.horizon == 2.0 and simulation.dt == 0.002


def test_numbers_with_an_exponent_are_numbers(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY.replace("tol: 0.05", "tol: 5e-2, p_max: 1.0e3") + "optimiser: {opt_tol: 1e-8}\n")
    st = load_config(cfg).studies[0].config
    assert st.bounds.tol == 0.05 and st.bounds.p_max == 1000.0 and st.optimiser.opt_tol == 1e-8
    robot = tmp_path / "r.yaml"
    robot.write_text(ATLAS.read_text().replace("gravity: 9.81", "gravity: 981e-2").replace("mass: 61.99",
                                                                                           "mass: 6.199e1"))
    assert Robot.from_yaml(robot) == Robot.atlas()


@pytest.mark.parametrize("nested", ["flow", "block"])
def test_deep_nesting_ends_in_one_line_not_a_recursion_error(tmp_path, nested):
    cfg = tmp_path / "s.yaml"
    deep = 5000 if nested == "flow" else 1500  # beyond Python's recursion limit either way
    body = ("[" * deep + "]" * deep) if nested == "flow" else "\n" + "".join(" " * i + "- \n" for i in range(deep))
    cfg.write_text(STUDY + "description: " + body + "\n")
    line = one_line(balance_opt("study", str(cfg), "--check"))
    assert str(cfg) in line and "nested deeper than 64 levels" in line, line
    robot = tmp_path / "r.yaml"
    robot.write_text(ATLAS.read_text() + "source: " + body + "\n")
    with pytest.raises(RobotError, match="nested deeper than 64 levels"):
        Robot.from_yaml(robot)


def test_alias_bombs_and_recursive_aliases_are_refused_in_robot_files_too(tmp_path):
    robot = tmp_path / "r.yaml"
    lol = "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]\n" for i in range(1, 6))
    robot.write_text(ATLAS.read_text().replace("name: atlas\n", "name: atlas\nsource:\n" + textwrap.indent(lol, "  ")))
    with pytest.raises(RobotError, match="aliases expand to"):
        Robot.from_yaml(robot)
    robot.write_text(ATLAS.read_text() + "source: &s [*s]\n")
    with pytest.raises(RobotError, match="an alias is used inside its own anchor"):
        Robot.from_yaml(robot)


# ------------------------------------------------------------------ paths and URDF
def test_an_out_key_with_a_nul_character_is_refused_at_check_naming_the_key(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY + 'out: "a\\0b"\n')
    line = one_line(balance_opt("study", str(cfg), "--check", cwd=tmp_path))
    assert str(cfg) in line and "out:" in line and "NUL" in line, line


@pytest.mark.parametrize("dtd", ['<!DOCTYPE robot [<!ENTITY a "left">]>',
                                 '<!DOCTYPE robot SYSTEM "file:///etc/hostname">',
                                 '<!DOCTYPE robot [<!ENTITY a SYSTEM "file:///etc/hostname">]>'])
def test_a_urdf_with_a_dtd_is_refused_and_nothing_expanded(tmp_path, dtd):
    pytest.importorskip("pinocchio")
    from balance_opt.urdf.convert import robot_from_urdf

    text = URDF.read_text().replace("<robot ", dtd + "\n<robot ", 1)
    if "ENTITY a " in dtd:
        text = text.replace('name="left_ankle_pitch"', 'name="&a;_ankle_pitch"')
    path = tmp_path / "dtd.urdf"
    path.write_text(text)
    with pytest.raises(UrdfError) as info:
        robot_from_urdf(path, ["left_ankle_pitch", "left_knee", "left_hip_pitch"], foot=(-0.08, 0.17))
    assert str(path) in str(info.value) and "DTD" in str(info.value) and "\n" not in str(info.value)


# ------------------------------------------------------------------ user code
def _strategy_file(folder: Path, name: str) -> Path:
    """A user strategy file that leaves a marker file beside itself when it is imported."""
    path = folder / "mine.py"
    path.write_text(textwrap.dedent(f"""
        from pathlib import Path

        from balance_opt.sim.strategies import Strategy

        Path(__file__).with_name("imported").write_text("the file ran")


        class Mine(Strategy):
            name = "{name}"

            def adapt(self, s):
                return s.tau_default
    """))
    return path


@pytest.mark.parametrize("poses", ["[effort]", "[effort, robust-{name}]"])
@pytest.mark.slow
def test_check_never_imports_a_user_strategy_file(tmp_path, poses):
    name = f"mine_{len(poses)}_{os.getpid()}"
    _strategy_file(tmp_path, name)
    cfg = tmp_path / "s.yaml"
    cfg.write_text(f"study: s\nuser_strategies: [mine.py:Mine]\nheights: [0.76]\nposes: {poses.format(name=name)}\n"
                   f"bounds: {{strategies: [lqr, {name}], tol: 0.05}}\n")
    res = balance_opt("study", str(cfg), "--check")
    assert res.returncode == 0, res.stderr
    assert not (tmp_path / "imported").exists(), "--check ran the user's code"
    assert "valid study 's'" in res.stdout and f"not checked: the user strategy names {name}" in res.stdout, res.stdout


def test_check_still_refuses_a_missing_user_strategy_file_and_a_malformed_entry(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text("study: s\nuser_strategies: [nope.py:Mine, mine.txt:Mine]\nheights: [0.76]\n")
    res = balance_opt("study", str(cfg), "--check")
    assert res.returncode == 2 and "strategy file" in res.stderr and "nope.py does not exist" in res.stderr
    assert "user_strategies[1]" in res.stderr and "a .py file" in res.stderr, res.stderr


def test_loading_a_study_names_each_user_file_it_runs_on_one_line(tmp_path):
    name = f"mine_notice_{os.getpid()}"
    path = _strategy_file(tmp_path, name)
    cfg = tmp_path / "s.yaml"
    cfg.write_text(f"study: s\nuser_strategies: [mine.py:Mine]\nheights: [0.76]\nbounds: {{strategies: [{name}]}}\n"
                   "sweep: {simulation.horizon: [1.0, 2.0]}\n")
    said: list[str] = []
    config = load_config(cfg, log=said.append)
    assert (tmp_path / "imported").exists()
    assert len(said) == 1 and str(path.resolve()) in said[0] and "runs the Python code" in said[0], said
    assert config.studies[0].config.bounds.strategies == [name] and not config.unchecked


@pytest.mark.parametrize("where", ["absolute", "parent"])
@pytest.mark.slow
def test_a_user_file_outside_the_study_folder_needs_the_flag(tmp_path, where):
    name = f"mine_out_{where}_{os.getpid()}"
    _strategy_file(tmp_path, name)
    (tmp_path / "studies").mkdir()
    cfg = tmp_path / "studies" / "s.yaml"
    spec = str(tmp_path / "mine.py") if where == "absolute" else "../mine.py"
    cfg.write_text(f"study: s\nuser_strategies: ['{spec}:Mine']\nheights: [0.76]\n"
                   f"bounds: {{strategies: [{name}], tol: 0.05}}\n")
    for check in (["--check"], []):
        res = balance_opt("study", str(cfg), *check, "--workers", "0", "--no-progress", "--out",
                          str(tmp_path / "out"), timeout=300)
        assert res.returncode == 2 and "lies outside the study file's folder" in res.stderr, res.stderr
        assert "--allow-outside-code" in res.stderr
        assert not (tmp_path / "imported").exists() and not (tmp_path / "out").exists()
    res = balance_opt("study", str(cfg), "--check", "--allow-outside-code")
    assert res.returncode == 0 and not (tmp_path / "imported").exists(), res.stderr
    config = load_config(cfg, allow_outside_code=True, log=lambda msg: None)
    assert (tmp_path / "imported").exists() and config.studies[0].config.bounds.strategies == [name]


def test_a_file_reference_in_cop_in_rot_is_refused_it_would_load_code(tmp_path):
    _strategy_file(tmp_path, f"mine_ref_{os.getpid()}")
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY + f"criteria: {{cop_in_rot: ['{tmp_path / 'mine.py'}:Mine']}}\n")
    line = one_line(balance_opt("study", str(cfg), "--check"))
    assert "cop_in_rot" in line and "user_strategies" in line, line
    assert not (tmp_path / "imported").exists()


@pytest.mark.parametrize("loader", ["libyaml", "python"])
def test_the_rules_hold_with_libyaml_and_without(monkeypatch, loader):
    from balance_opt._util import yamlfile

    if loader == "python":
        monkeypatch.setattr(yamlfile, "_Loader", yamlfile._PyLoader)
    elif yamlfile._Loader is yamlfile._PyLoader:
        pytest.skip("PyYAML without libyaml here")

    def refused(text: str) -> str:
        with pytest.raises(ConfigError) as info:
            yamlfile.parse_yaml(text, "f.yaml", ConfigError)
        assert str(info.value).startswith("f.yaml: ") and "\n" not in str(info.value)
        return str(info.value)

    assert yamlfile.parse_yaml("a: 1e6\nb: 1.0e6\nc: -2.5E-3\nd: 12\ne: '1e6'\nf: 1e\n", "f.yaml", ConfigError) == \
        {"a": 1e6, "b": 1e6, "c": -2.5e-3, "d": 12, "e": "1e6", "f": "1e"}
    assert "'g' is given twice in one mapping, at line 1 and at line 3" in refused("g: 1\nh: 2\ng: 3\n")
    assert "nested deeper than 64 levels" in refused("[" * 10_000 + "]" * 10_000)
    assert "nested deeper than 64 levels" in refused("".join(" " * i + "-\n" for i in range(200)))
    assert "aliases expand to" in refused((HERE / "bad_inputs" / "alias_bomb.yaml").read_text())
    assert "inside its own anchor" in refused("a: &a [1, *a]\n")
    assert "not valid YAML at line 1" in refused("!!python/object/apply:os.system ['true']\n")
    assert "not valid YAML at line 2" in refused("a: [1, 2\n")
