"""The scripts under results/scripts/ that the report names: each runs (its --help), and the ranking figure's
script refuses a folder without the benchmark's studies in one line (what it draws is tested in
test_controllers_quantities.py, through balance_opt.report.benchmarkplots)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parent.parent / "results" / "scripts"


@pytest.mark.parametrize("script", sorted(p.name for p in SCRIPTS.glob("*.py")))
def test_each_script_runs(script):
    run = subprocess.run([sys.executable, str(SCRIPTS / script), "--help"], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("usage:")


def test_the_ranking_script_refuses_a_folder_without_the_benchmark(tmp_path):
    run = subprocess.run([sys.executable, str(SCRIPTS / "controllers_ranking.py"), str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert "holds no controllers-* study folder" in run.stderr and "Traceback" not in run.stderr
