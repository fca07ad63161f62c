"""The command line for simulations and bounds: `balance-opt simulate`, `bounds`, `bench --help`,
run as a user would (a subprocess), with their JSON output and their handling of bad input."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

POSE = "0.3546,1.2473,1.6096"  # the least-effort pose of Atlas at y_CoM = 0.76 m


def balance_opt(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run the installed console script (next to this interpreter, else on PATH, else main() itself)."""
    beside = Path(sys.executable).parent / "balance-opt"
    exe = str(beside) if beside.exists() else shutil.which("balance-opt")
    if exe is None:
        cmd = [sys.executable, "-c", "from balance_opt.cli.main import main; import sys; sys.exit(main())"]
    else:
        cmd = [exe]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=timeout)


def ok_json(*args: str) -> dict:
    res = balance_opt(*args)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


@pytest.mark.slow
def test_simulate_json_reports_the_outcome():
    """ATR recovers from 40 kg m/s at this pose with the CoP held at the RoT's toe edge (0.18 m);
    LQR fails at once because its CoP leaves the RoT."""
    atr = ok_json("simulate", "--pose", POSE, "--push", "40", "--strategy", "atr", "--json")
    assert {"survived", "reason", "peak_cop", "last_switch_s", "effort"} <= set(atr)
    assert atr["survived"] is True and atr["reason"] == "survived"
    assert atr["peak_cop"] == pytest.approx(0.18, abs=1e-9)
    assert 0 < atr["last_switch_s"] < 4.0 and atr["effort"] > 0
    lqr = ok_json("simulate", "--pose", POSE, "--push", "40", "--strategy", "lqr", "--json")
    assert lqr["survived"] is False and lqr["reason"] == "cop_left_rot" and lqr["t_fail"] == 0.0
    assert lqr["peak_cop"] > 0.18 and lqr["last_switch_s"] is None


def test_bounds_json_has_p_plus_and_p_minus_per_strategy():
    out = ok_json("bounds", "--pose", POSE, "--strategy", "lqr,atr", "--json")["bounds"]
    assert set(out) == {"lqr", "atr"}
    for b in out.values():
        assert {"p_plus", "p_minus"} <= set(b) and b["p_plus"] > 0 > b["p_minus"]
    assert out["atr"]["p_plus"] >= out["lqr"]["p_plus"] and out["atr"]["p_minus"] <= out["lqr"]["p_minus"]


@pytest.mark.slow
def test_bounds_by_the_reference_method_agree_with_the_continuous_default():
    default = ok_json("bounds", "--pose", POSE, "--strategy", "lqr,atr", "--json")["bounds"]
    ref = ok_json("bounds", "--pose", POSE, "--strategy", "lqr,atr", "--method", "reference", "--json")["bounds"]
    for name in ("lqr", "atr"):
        assert (default[name]["method"], ref[name]["method"]) == ("continuous", "reference")
        for side in ("p_plus", "p_minus"):
            assert abs(default[name][side] - ref[name][side]) < 0.01


@pytest.mark.slow
def test_simulate_writes_a_plot(tmp_path):
    target = tmp_path / "fig5.png"
    res = balance_opt("simulate", "--pose", POSE, "--push", "40", "--strategy", "utr", "--plot", str(target))
    assert res.returncode == 0, res.stderr
    assert target.exists() and target.stat().st_size > 1000
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "survived" in res.stdout


@pytest.mark.parametrize(
    "args, hint",
    [
        (["simulate", "--pose", "0.1,0.2", "--push", "10"], "--pose"),
        (["simulate", "--pose", POSE, "--push", "10", "--strategy", "mpc"], "--strategy"),
        (["bounds", "--pose", POSE, "--strategy", "lqr,mpc"], "--strategy"),
        (["bounds", "--pose", POSE, "--tol", "-0.01"], "--tol"),
        (["simulate", "--pose", POSE, "--push", "10", "--dt", "0.003", "--horizon", "1"], "dt"),
    ],
    ids=["pose-angles", "simulate-strategy", "bounds-strategy", "negative-tol", "horizon-not-multiple-of-dt"],
)
def test_bad_input_exits_with_2_and_a_message(args, hint):
    res = balance_opt(*args)
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    assert hint in res.stderr and "error" in res.stderr
    assert "Traceback" not in res.stderr and res.stdout == ""


def test_bench_help():
    res = balance_opt("bench", "--help")
    assert res.returncode == 0 and "usage" in res.stdout and "--strategy" in res.stdout


def test_the_bench_map_figure_times_both_methods_on_the_same_cells():
    """Both methods of a small bench map see the same share survived (3 x 3 cells, far from the bounds but
    one) and report positive wall times."""
    from balance_opt import Model, Robot
    from balance_opt.analysis.bench import map_costs

    out = map_costs(Model(Robot.atlas()), 3, workers=0, progress=lambda *a: None)
    assert out["size"] == 3
    for method in ("continuous", "fixed"):
        assert out[method]["cells"] == 9 and out[method]["seconds"] > 0
    assert out["continuous"]["survived"] == out["fixed"]["survived"]


@pytest.mark.slow
def test_a_bench_robust_pose_without_its_scan_reports_the_search_alone():
    """``bench --pose-scan 0``: the robust pose's line and figures without a certificate (once a crash)."""
    from balance_opt import Model, Robot
    from balance_opt.analysis.bench import pose_line, robust_pose_cost

    r = robust_pose_cost(Model(Robot.atlas()), "lqr", scan=0)
    assert r["seconds_with_scan"] is None and r["scan_poses"] == 0 and r["gap"] is None
    assert r["smaller"] > 0 and r["evaluations"] > 0
    line = pose_line(r)
    assert "bound evaluations" in line and "scan" not in line
