"""Every bound says what limits it: the outcome of the first failing push just beyond it
(reason, time, and for "not recovered" the residual at the horizon), in Bounds (both paths),
the CLI's text and JSON, and bounds.csv; checked against separate simulations of that push."""

from __future__ import annotations

import json

import numpy as np
import pytest

from balance_opt.bounds.search import bounds_of, perturbation_bounds
from balance_opt.options import Settings
from balance_opt.reasons import names as reason_names
from balance_opt.sim.simulator import Simulator, simulate
from balance_opt.study.load import load_config
from balance_opt.study.tables import read_csv
from balance_opt.study.run import run_config
from test_cli_sim import balance_opt

TOL = 0.01


def _check_side(atlas, pose, b, side: int, strategy: str, settings: Settings):
    bound = b.p_plus if side > 0 else b.p_minus
    limit = b.limit_plus if side > 0 else b.limit_minus
    assert limit.reason in reason_names("failure", "adaptation")
    assert 0 < side * (limit.push - bound) <= TOL + 1e-12  # just beyond the bound
    # the same push through the full-trajectory function (another compiled function)
    o = simulate(atlas, pose, limit.push, strategy, settings=settings).outcome
    assert not o.survived and (o.reason, o.t_fail) == (limit.reason, pytest.approx(limit.t_fail, abs=1e-9))
    assert simulate(atlas, pose, bound, strategy, settings=settings).outcome.survived
    return limit, o


@pytest.mark.parametrize("method", ["fast", "reference"])
@pytest.mark.parametrize("strategy", ["lqr", "atr", "utr"])
def test_each_side_names_the_failure_of_the_first_push_beyond_it(method, strategy, atlas, q_sse):
    settings = Settings(horizon=2.0)
    b = perturbation_bounds(atlas, q_sse, strategy, tol=TOL, settings=settings, method=method)
    for side in (+1, -1):
        _check_side(atlas, q_sse, b, side, strategy, settings)
    if strategy == "lqr":  # the LQR bound is set where its CoP leaves the RoT right after the push
        assert (b.limit_plus.reason, b.limit_plus.t_fail) == ("cop_left_rot", 0.0)


def test_a_bound_set_by_the_settling_test_gives_its_residual_at_the_horizon(atlas, q_sse):
    """A 1.5 s horizon: just beyond p+ the robot is still 0.01 rad off its setpoint at 1.5 s."""
    settings = Settings(horizon=1.5)
    b = perturbation_bounds(atlas, q_sse, "atr", tol=TOL, settings=settings)
    limit, _ = _check_side(atlas, q_sse, b, +1, "atr", settings)
    assert limit.reason == "not_recovered" and limit.t_fail == 1.5
    tr = simulate(atlas, q_sse, limit.push, "atr", settings=settings)
    assert limit.residual[0] == pytest.approx(np.max(np.abs(tr.q[-1] - tr.q_ref)), rel=1e-5)
    assert limit.residual[1] == pytest.approx(np.max(np.abs(tr.dq[-1])), rel=1e-5)
    assert limit.residual[0] >= 0.01 or limit.residual[1] >= 0.05


def test_a_capped_side_and_an_unpushed_failure_say_so(one_link):
    one = one_link
    b = perturbation_bounds(one, [0.0], "atr", tol=TOL, settings=Settings(horizon=0.5), p_max=1.0)
    assert b.p_plus == 1.0 and b.limit_plus.reason == "p_max" and b.limit_plus.push is None
    b = perturbation_bounds(one, [0.25], "lqr", tol=TOL, allow_infeasible=True)  # CoM beyond the RoT
    assert b.limit_plus.reason == b.limit_minus.reason == "cop_left_rot"
    assert b.limit_plus.push == 0.0 and b.limit_plus.t_fail == 0.0


def test_no_limits_when_not_asked_for(atlas, q_sse):
    sim = Simulator(atlas, q_sse, "atr", Settings(horizon=1.0))
    b = bounds_of(sim, tol=TOL, limits=False)
    assert b.limit_plus is None and b.limit_minus is None


@pytest.mark.slow
def test_the_cli_prints_the_limits_and_its_json_describes_itself(q_sse):
    res = balance_opt("bounds", "--pose", "0.3546,1.2473,1.6096", "--strategy", "lqr,atr", "--horizon", "2")
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("limited by: p+ ") == 2 and "cop_left_rot at 0.000 s" in res.stdout
    res = balance_opt("bounds", "--pose", "0.3546,1.2473,1.6096", "--strategy", "lqr,atr", "--horizon", "2",
                      "--tol", "0.02", "--json")
    out = json.loads(res.stdout)
    assert out["pose"] == q_sse.tolist() and out["tol"] == 0.02 and out["settings"]["horizon"] == 2.0
    assert out["criteria"]["success"] == "final" and out["method"] == "continuous" and out["robot"] == "atlas"
    assert set(out["bounds"]) == {"lqr", "atr"}
    for b in out["bounds"].values():
        for key, bound in (("limit_plus", b["p_plus"]), ("limit_minus", b["p_minus"])):
            lim = b[key]
            assert lim["reason"] in out["reasons"] and 0 < abs(lim["push"]) - abs(bound) <= 0.02 + 1e-12


def test_bounds_csv_has_the_limit_columns(tmp_path, atlas):
    cfg = tmp_path / "s.yaml"
    cfg.write_text("study: lim\nheights: [0.76]\nposes: [effort]\nbounds: {strategies: [lqr, atr], tol: 0.02}\n"
                   "simulation: {horizon: 2.0}\noptimiser: {starts: 4}\nfigures: []\n")
    run_config(load_config(cfg), out=tmp_path / "out", workers=0, progress=False, log=lambda m: None, figures=False)
    rows = read_csv(tmp_path / "out" / "tables" / "bounds.csv")
    poses = {r["pose"]: r for r in read_csv(tmp_path / "out" / "tables" / "poses.csv")}
    assert len(rows) == 2
    for r in rows:
        q = [poses[r["pose"]][f"q{i}"] for i in (1, 2, 3)]
        for side in ("plus", "minus"):
            o = simulate(atlas, q, r[f"limit_{side}_push"], r["strategy"], settings=Settings(horizon=2.0)).outcome
            assert not o.survived and r[f"limit_{side}_reason"] == o.reason
            assert r[f"limit_{side}_t"] == pytest.approx(o.t_fail, abs=1e-9)


@pytest.mark.slow
def test_pose_reports_what_limits_the_bounds_at_its_pose():
    res = balance_opt("pose", "--y-com", "0.76", "--starts", "2", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["bounds"]["lqr"]["limit_plus"]["reason"] == "cop_left_rot"
    limits = reason_names("failure", "adaptation", "cap")
    assert all(b["limit_minus"]["reason"] in limits for b in out["bounds"].values())
