"""The command line as a new user meets it: negative numbers in lists, --plot writing the format
its suffix names and no folder, simulate --csv, the first-compile line, pose progress and options,
and the same consistency checks on the CLI and in a study's YAML."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from balance_opt import Model, Robot
from balance_opt.cli.flags import join_negative_values
from balance_opt.errors import ConfigError
from balance_opt.study.load import load_config
from test_cli_sim import POSE, balance_opt


def test_a_value_with_a_leading_minus_belongs_to_the_option_before_it():
    assert join_negative_values(["simulate", "--pose", "-0.3,0.4,0.3", "--push", "-1e1", "--json"]) == [
        "simulate", "--pose=-0.3,0.4,0.3", "--push=-1e1", "--json"]
    assert join_negative_values(["--pose", "-.3, -0.4,0.3"]) == ["--pose=-.3, -0.4,0.3"]
    assert join_negative_values(["--pose", "--json"]) == ["--pose", "--json"]
    # ranges and matrix rows too: --pushes -60:60:1, --angles -0.1:0.1:0.05, --lqr-Q -1,0;0,1
    assert join_negative_values(["map", "--pushes", "-60:60:1", "--values", "0.2:1"]) == [
        "map", "--pushes=-60:60:1", "--values", "0.2:1"]
    assert join_negative_values(["--lqr-Q", "-1,0;0,1"]) == ["--lqr-Q=-1,0;0,1"]
    assert join_negative_values(["--pushes", "-60:x"]) == ["--pushes", "-60:x"]  # not numbers: left to argparse


def test_the_cli_reads_a_pose_with_negative_angles():
    res = balance_opt("simulate", "--pose", "-0.05,0.1,0.2", "--push", "-5", "--horizon", "0.2", "--allow-infeasible")
    assert res.returncode == 0, res.stderr
    assert "pose [-0.05, 0.1, 0.2] rad, push -5 kg m/s" in res.stdout


@pytest.mark.slow
def test_plot_writes_only_the_format_of_its_suffix_unless_told_and_creates_no_folder(tmp_path):
    args = ("simulate", "--pose", POSE, "--push", "30", "--horizon", "0.5")
    assert balance_opt(*args, "--plot", str(tmp_path / "x.png")).returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.png"]
    assert balance_opt(*args, "--plot", str(tmp_path / "y.png"), "--plot-formats", "pdf,png").returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.png", "y.pdf", "y.png"]
    assert (tmp_path / "y.pdf").read_bytes()[:4] == b"%PDF"
    res = balance_opt(*args, "--plot", str(tmp_path / "no" / "dir" / "x.png"))
    assert res.returncode == 2 and "does not exist" in res.stderr
    assert not (tmp_path / "no").exists()


def test_simulate_writes_its_trajectory_as_csv(tmp_path):
    out = tmp_path / "t.csv"
    res = balance_opt("simulate", "--pose", POSE, "--push", "30", "--horizon", "0.5", "--dt", "0.002",
                      "--csv", str(out))
    assert res.returncode == 0, res.stderr
    with open(out, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 251 and float(rows[1]["t"]) == pytest.approx(0.002)
    assert [float(rows[0][f"q{i}"]) for i in (1, 2, 3)] == [float(v) for v in POSE.split(",")]
    # the CoM columns against the kinematics of the q columns
    q = np.array([[float(r[f"q{i}"]) for i in (1, 2, 3)] for r in rows[::25]])
    com = np.array([[float(r["x_com"]), float(r["y_com"])] for r in rows[::25]])
    np.testing.assert_allclose(Model(Robot.atlas()).com(q), com, atol=1e-12)
    assert "trajectory:" in res.stdout


@pytest.mark.slow
def test_a_c_compile_says_so_once(tmp_path):
    if shutil.which("gcc") is None and shutil.which("cc") is None:
        pytest.skip("no C compiler")
    env = os.environ | {"BALANCE_OPT_CACHE": str(tmp_path / "cache")}
    cmd = [sys.executable, "-m", "balance_opt", "simulate", "--pose", POSE, "--push", "10", "--horizon", "0.2"]
    first = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert first.returncode == 0, first.stderr
    assert "compiling" in first.stderr and "(first run only" in first.stderr
    again = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert again.returncode == 0 and "compiling" not in again.stderr


@pytest.mark.slow
def test_pose_reports_each_start_and_takes_every_optimiser_option():
    res = balance_opt("pose", "--y-com", "0.76", "--starts", "3")
    assert res.returncode == 0, res.stderr
    assert [ln.removeprefix("balance-opt: ").split(":")[0] for ln in res.stderr.splitlines() if "start " in ln] == [
        "start 1/3", "start 2/3", "start 3/3"]
    helptext = balance_opt("pose", "--help").stdout
    for flag in ("--starts", "--seed", "--refine", "--opt-tol", "--max-iter", "--sym-tol", "--fd-step", "--scan"):
        assert flag in helptext
    res = balance_opt("pose", "--y-com", "0.76", "--criterion", "robust", "--opt-tol", "-1")
    assert res.returncode == 2 and "--opt-tol" in res.stderr


@pytest.mark.slow
def test_the_cli_and_a_study_refuse_the_same_window_and_warn_about_the_same_dt(tmp_path):
    res = balance_opt("simulate", "--pose", POSE, "--push", "10", "--horizon", "0.5", "--success", "window")
    assert res.returncode == 2 and "settling window (1 s) must be shorter than the horizon (0.5 s)" in res.stderr
    cfg = tmp_path / "s.yaml"
    cfg.write_text("study: s\nheights: [0.76]\nposes: [effort]\nsimulation: {horizon: 0.5}\n"
                   "criteria: {success: window}\nfigures: []\n")
    with pytest.raises(ConfigError, match=r"settling window \(1 s\) must be shorter than the horizon \(0.5 s\)"):
        load_config(cfg)
    res = balance_opt("simulate", "--pose", POSE, "--push", "10", "--horizon", "0.5", "--dt", "0.01")
    assert res.returncode == 0 and "balance-opt: warning: --dt: dt = 0.01 s exceeds 0.005 s" in res.stderr
    cfg.write_text("study: s\nheights: [0.76]\nposes: [effort]\nsimulation: {horizon: 0.5, dt: 0.01}\nfigures: []\n")
    with pytest.warns(UserWarning, match=r"dt = 0.01 s exceeds 0.005 s"):
        load_config(cfg)


def test_help_imports_neither_casadi_nor_scipy_nor_matplotlib():
    """--help builds the whole parser (every subcommand, the study schema included) and nothing numerical."""
    code = ("import sys, contextlib, io\nfrom balance_opt.cli.main import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n        main(['--help'])\n    except SystemExit:\n        pass\n"
            "print(sorted(m for m in ('casadi', 'scipy', 'matplotlib', 'control') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"
