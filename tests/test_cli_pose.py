"""`balance-opt pose` end to end, in a subprocess: the JSON it prints describes a pose that
satisfies Eq. (15) (checked with the plain-numpy Newton-Euler chain), bounds that the
simulator confirms, and bad input ends with exit status 2 and a message, not a traceback."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import newton_euler as ne
from balance_opt import Model, Robot
from balance_opt.poses.optimise import optimise_pose
from balance_opt.poses.problem import reachable_heights
from balance_opt.options import Settings
from balance_opt.sim.simulator import Simulator


def _command() -> list[str]:
    here = Path(sys.executable).parent / "balance-opt"
    if here.exists():
        return [str(here)]
    found = shutil.which("balance-opt")
    if found:
        return [found]
    return [sys.executable, "-c", "from balance_opt.cli.main import main; import sys; sys.exit(main())"]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(_command() + list(args), capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def effort_json():
    proc = run("pose", "--y-com", "0.76", "--criterion", "effort", "--json")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_pose_json_has_the_pose_its_com_effort_and_bounds(effort_json):
    out = effort_json
    assert len(out["q"]) == 3 and len(out["com"]) == 2
    assert isinstance(out["effort"], float)
    assert set(out["bounds"]) == {"lqr", "atr", "utr", "mnp"}
    for b in out["bounds"].values():
        assert b["p_plus"] >= 0 >= b["p_minus"]


def test_pose_json_describes_a_feasible_pose_of_eq_15(effort_json):
    robot = Robot.atlas()
    chain = ne.Chain.from_robot(robot)
    q = np.array(effort_json["q"])
    x, y = ne.com(chain, q)
    assert abs(y - 0.76) <= 1e-8
    assert -1e-8 <= q[0] <= np.pi / 2 + 1e-8 and np.all(q[1:] >= -1e-8) and np.all(q[1:] <= np.pi + 1e-8)
    assert q[0] - q[1] + q[2] >= -1e-8
    assert robot.rot[0] - 1e-8 <= x <= robot.rot[1] + 1e-8
    np.testing.assert_allclose(effort_json["com"], [x, y], atol=1e-12)
    phi = ne.gravity_terms(chain, q)
    assert effort_json["effort"] == pytest.approx(phi @ phi, rel=1e-9)
    # the command reports the library's least-effort pose
    np.testing.assert_allclose(q, optimise_pose(Model(robot), 0.76, "effort").q, atol=1e-12)


def test_pose_json_bounds_are_confirmed_by_simulated_pushes(effort_json):
    """Each reported bound is survived, and a push one tolerance (0.01 kg m/s) beyond it fails."""
    model = Model(Robot.atlas())
    q = np.array(effort_json["q"])
    for strategy, b in effort_json["bounds"].items():
        sim = Simulator(model, q, strategy)
        p, m = b["p_plus"], b["p_minus"]
        assert sim.survives([p, m]).tolist() == [True, True], strategy
        assert sim.survives([p + 0.01 + 1e-6, m - 0.01 - 1e-6]).tolist() == [False, False], strategy


def test_pose_json_bounds_show_atr_and_utr_beating_lqr(effort_json):
    # the paper's Section IV-B: ATR and UTR outperform LQR for both push directions
    b = effort_json["bounds"]
    for s in ("atr", "utr"):
        assert b[s]["p_plus"] > b["lqr"]["p_plus"] and b[s]["p_minus"] < b["lqr"]["p_minus"]


@pytest.mark.slow
def test_pose_text_output_names_the_pose_and_bounds():
    proc = run("pose", "--y-com", "0.86")
    assert proc.returncode == 0, proc.stderr
    assert "effort pose of atlas at y_CoM = 0.86 m" in proc.stdout
    for s in ("LQR", "ATR", "UTR"):
        assert re.search(rf"{s}\s+p\+ =", proc.stdout)


@pytest.mark.slow
def test_height_out_of_reach_exits_2_with_the_reachable_range():
    proc = run("pose", "--y-com", "2.0", "--json")
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert "Traceback" not in proc.stderr
    lo, hi = reachable_heights(Model(Robot.atlas()))
    # the top of the range is the upright CoM height (Newton-Euler kinematics)
    assert hi == pytest.approx(ne.com(ne.Chain.from_robot(Robot.atlas()), np.zeros(3))[1], abs=1e-7)
    assert f"reachable range is [{lo:.4f}, {hi:.4f}] m" in proc.stderr
    assert proc.stderr.startswith("balance-opt pose: error:")


@pytest.mark.parametrize("starts", ["0", "-2"])
def test_no_starts_exits_2_with_a_clear_message(starts):
    proc = run("pose", "--y-com", "0.76", "--starts", starts)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert f"--starts: must be a whole number >= 1, got {starts}" in proc.stderr


def test_unknown_criterion_is_a_usage_error():
    proc = run("pose", "--y-com", "0.76", "--criterion", "fastest")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "invalid choice: 'fastest'" in proc.stderr


@pytest.mark.slow
def test_pose_takes_a_com_x_and_the_failure_criteria():
    """--x-com puts the least-effort pose's CoM there (checked with Newton-Euler); a failure criterion
    flag reaches the bounds (a fall angle of 0.3 rad ends UTR's forward recovery sooner)."""
    proc = run("pose", "--y-com", "0.76", "--x-com", "0.0", "--strategy", "utr", "--json")
    assert proc.returncode == 0, proc.stderr
    free = json.loads(proc.stdout)
    x, y = ne.com(ne.Chain.from_robot(Robot.atlas()), np.array(free["q"]))
    assert abs(x) <= 1e-7 and abs(y - 0.76) <= 1e-7
    proc = run("pose", "--y-com", "0.76", "--x-com", "0.0", "--fall-angle", "0.3", "--json")
    assert proc.returncode == 0, proc.stderr
    strict = json.loads(proc.stdout)
    assert strict["q"] == pytest.approx(free["q"], abs=1e-9)
    assert strict["bounds"]["utr"]["p_plus"] < free["bounds"]["utr"]["p_plus"] - 1.0
    proc = run("pose", "--y-com", "0.76", "--x-com", "0.0", "--criterion", "maximin")
    assert proc.returncode == 2 and "--x-com" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_pose_bounds_take_the_lqr_flags():
    """--lqr-coordinates reaches the pose's bounds: each LQR bound is survived under absolute-angle
    weights and a push one tolerance beyond it fails there."""
    from balance_opt.options import LQRDesign

    proc = run("pose", "--y-com", "0.86", "--lqr-coordinates", "absolute", "--horizon", "2", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    sim = Simulator(Model(Robot.atlas()), np.array(out["q"]), "lqr", Settings(horizon=2.0),
                    lqr=LQRDesign(coordinates="absolute"))
    p, m = out["bounds"]["lqr"]["p_plus"], out["bounds"]["lqr"]["p_minus"]
    assert sim.survives([p, m]).tolist() == [True, True]
    assert sim.survives([p + 0.01 + 1e-6, m - 0.01 - 1e-6]).tolist() == [False, False]
