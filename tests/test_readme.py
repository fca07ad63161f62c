"""The README's Python example runs and says what it claims."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs(capsys):
    text = README.read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README has a Python example"
    exec(compile(blocks[0], "README.md", "exec"), {})
    out = capsys.readouterr().out
    cops = [float(v) for v in re.findall(r"CoP under \w+ (\S+)", out)]
    assert cops[0] > 0.18  # the LQR CoP leaves the RoT after the 30 kg m/s push
    assert abs(cops[1] - 0.18) < 1e-9  # ATR holds it on the edge


def test_readme_quick_start_commands_are_the_ci_ones():
    text = README.read_text()
    ci = (Path(__file__).resolve().parents[1] / ".ci" / "run").read_text()
    test_cmd = "pip install -c constraints.txt '.[test]' && python -m pytest -q -n auto"
    assert test_cmd in text and test_cmd in ci


def test_shipped_atlas_yaml_is_the_builtin_robot():
    from balance_opt import Robot

    path = Path(__file__).resolve().parents[1] / "balance_opt" / "robots" / "atlas.yaml"
    assert Robot.from_yaml(path) == Robot.atlas()
