"""Strategies as plug-ins (balance_opt.sim.strategies) against independent routes.

Every strategy, built-in or user-defined, goes through the same checks on a compiled
trajectory, with Newton-Euler (tests/newton_euler.py) as the oracle: while adapting
the applied torques put the CoP on the violated RoT edge, otherwise the default law
acts, and the applied torque is continuous at a switch. The minimum-norm projection
(mnp) is checked against a numerical constrained minimisation, and its closed loop
against the independent Newton-Euler closed loop. The f_y,d <= 0 edge case of the
switching law has its own regression tests.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import minimize

import newton_euler as ne
from balance_opt import LQR
from balance_opt.errors import StrategyError
from balance_opt.sim import strategies, switching
from balance_opt.options import Criteria
from balance_opt.sim.simulator import Simulator
from closed_loop_reference import ReferenceLoop, ne_cop
from test_simulate import CASES, compare, model, reference, trajectory

EDGE_TOL = 1e-12  # [m]: the CoP on the edge, up to round-off
GUIDE = Path(__file__).resolve().parents[1] / "docs" / "guide" / "strategies.md"


def guide_strategy_source() -> str:
    """The user-strategy file printed in the user guide (the Python block that starts with '# my_strategy.py')."""
    import re

    blocks = re.findall(r"```python\n(.*?)```", GUIDE.read_text(), flags=re.S)
    mine = [b for b in blocks if b.startswith("# my_strategy.py")]
    assert mine, "the user guide shows a user strategy file"
    return mine[0]


@pytest.fixture(scope="module")
def user_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("user") / "my_strategy.py"
    path.write_text(guide_strategy_source())
    return path


@lru_cache(maxsize=None)
def law_at(strategy: strategies.Strategy, case: str):
    """The switching law of ``strategy`` at states x of ``case``'s setpoint, numerically."""
    robot, q_ref, _, _ = CASES[case]
    m = model(case)
    ctrl = LQR(m, q_ref)
    f = switching.law_function(strategy, m.n, m.signs)

    def at(x):
        out = f(x[: m.n], x[m.n :], q_ref, ctrl.K, ctrl.tau_ref, np.asarray(robot.rot), m.P)
        return [np.asarray(v).ravel() for v in out]

    return at


def all_strategies(user_file: Path) -> list[strategies.Strategy]:
    return [strategies.get(s) for s in strategies.builtin_names()] + [strategies.get(f"{user_file}:AnkleHip")]


# ------------------------------------------------ the same tests for every strategy
@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_every_strategy_puts_the_cop_on_the_edge_and_applies_the_default_law_inside(case, user_file,
                                                                                   record_deviation):
    """A push large enough to adapt: at every sample, while adapting, a fresh Newton-Euler pass of
    the applied torques gives a CoP on the violated edge (1e-12 m) with f_y > 0; while not adapting,
    the applied torques are the default ones, whose NE CoP is in the RoT; the applied torque jumps at
    a switch by no more than it changes in one step elsewhere (continuity)."""
    robot, q_ref, push, _ = CASES[case]
    chain = ne.Chain.from_robot(robot)
    lo, hi = robot.rot
    for strat in all_strategies(user_file):
        if not strat.adapts:
            continue
        sim = Simulator(model(case), q_ref, strat)
        for p in push * np.array([1.0, 0.9, 0.8, 0.7]):  # a push this law adapts to for a while
            tr = sim.trajectory(p)
            # up to a failure (a law may lift the foot: then its run is over)
            N = len(tr.t) - 1 if tr.outcome.t_fail is None else int(round(tr.outcome.t_fail / 1e-3))
            adapting = np.flatnonzero(tr.mode[:N] != 0)
            if adapting.size >= 20:
                break
        assert adapting.size >= 20, strat.name
        worst = 0.0
        for k in np.r_[adapting, np.arange(0, N, 50)]:
            cop, fy = ne_cop(chain, tr.q[k], tr.dq[k], tr.tau[k])
            if tr.mode[k] == 0:
                assert np.array_equal(tr.tau[k], tr.tau_default[k])
                assert lo - 1e-9 <= cop <= hi + 1e-9
            else:
                assert fy > 0
                worst = max(worst, abs(cop - (hi if tr.mode[k] > 0 else lo)))
        record_deviation(f"{case} {strat.name}: |NE CoP - RoT edge| while adapting [m]", worst)
        assert worst <= EDGE_TOL * max(1.0, abs(hi)), strat.name
        steps = np.abs(np.diff(tr.tau[:N], axis=0)).max(axis=1)
        switch = np.flatnonzero(np.diff(tr.mode[:N]) != 0)
        smooth = np.delete(steps, switch)
        assert switch.size >= 1, strat.name
        assert steps[switch].max() <= 5 * np.percentile(smooth, 99), strat.name


def test_the_switch_itself_is_continuous_at_a_state_on_the_edge(user_file):
    """At a state whose default CoP sits just beyond the edge the adapted torques equal the
    default ones to first order in the distance: the law is continuous across the switch."""
    _, q_ref, _, _ = CASES["atlas"]
    m = model("atlas")
    ctrl = LQR(m, q_ref)
    hi = m.robot.rot[1]
    # the push whose default CoP at t = 0+ is exactly on the toe edge, by bisection
    def cop0(p):
        dq = m.push(q_ref, p)
        return float(m.cop(q_ref, dq, ctrl(np.r_[q_ref, dq]))) - hi

    a, b = 0.0, 60.0
    for _ in range(80):
        c = 0.5 * (a + b)
        a, b = (c, b) if cop0(c) < 0 else (a, c)
    for strat in all_strategies(user_file):
        law = law_at(strat, "atlas")
        for eps in (1e-4, 1e-6):
            x = np.r_[q_ref, m.push(q_ref, b + eps)]
            tau, tau_d, cop, cop_d, grf, mode, alpha, valid = law(x)
            if strat.adapts:
                assert mode[0] == 1 and cop_d[0] > hi
            assert np.abs(tau - tau_d).max() <= 1e3 * eps * np.abs(tau_d).max(), (strat.name, eps)


# --------------------------------------------------------------- minimum-norm projection
def _mnp_cases():
    _, q_ref, _, _ = CASES["atlas"]
    m = model("atlas")
    rng = np.random.default_rng(7)
    for _ in range(6):
        p = rng.uniform(30, 60) * rng.choice([-1, 1])
        x = np.r_[q_ref + rng.normal(0, 0.02, 3), m.push(q_ref, p) + rng.normal(0, 0.05, 3)]
        yield x


@pytest.mark.parametrize("weights", [None, (1.0, 4.0, 0.5), (2.0, math.inf, 1.0)])
def test_mnp_changes_the_torques_by_the_least_weighted_norm_that_puts_the_cop_on_the_edge(weights):
    """Against a numerical solve: SLSQP minimises (tau - tau_d)^T W (tau - tau_d) subject to the
    Newton-Euler CoP of tau being on the edge (joints with infinite weight kept fixed). The closed
    form lands on the edge to round-off and matches the numerical optimum."""
    robot = CASES["atlas"][0]
    chain = ne.Chain.from_robot(robot)
    strat = strategies.MinimumNormProjection(weights=weights, name="mnp" if weights is None else f"mnp_w{len(str(weights))}")
    law = law_at(strat, "atlas")
    checked = 0
    for x in _mnp_cases():
        tau, tau_d, cop, cop_d, grf, mode, alpha, valid = law(x)
        if mode[0] == 0:
            continue
        edge = robot.rot[1] if mode[0] > 0 else robot.rot[0]
        q, dq = x[:3], x[3:]
        assert abs(ne_cop(chain, q, dq, tau)[0] - edge) <= EDGE_TOL
        w = np.ones(3) if weights is None else np.asarray(weights)
        free = np.isfinite(w)

        def full(z):
            t = tau_d.copy()
            t[free] = z
            return t

        res = minimize(lambda z: float(np.sum(w[free] * (z - tau_d[free]) ** 2)), tau_d[free], method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda z: ne_cop(chain, q, dq, full(z))[0] - edge}],
                       options={"ftol": 1e-14, "maxiter": 200})
        assert res.success, res.message
        cost = np.sum(w[free] * (tau[free] - tau_d[free]) ** 2)
        assert cost <= res.fun * (1 + 1e-8) + 1e-9
        assert np.allclose(tau, full(res.x), rtol=0, atol=1e-5 * np.abs(tau_d).max())  # SLSQP's accuracy
        assert np.array_equal(tau[~free], tau_d[~free])
        checked += 1
    assert checked >= 3


def test_mnp_with_all_but_the_ankle_fixed_is_atr():
    """W = diag(1, inf, ..., inf) moves only tau_1: the ATR closed form (Eq. 14)."""
    atr = law_at(strategies.get("atr"), "atlas")
    mnp = law_at(strategies.MinimumNormProjection(weights=(1.0, math.inf, math.inf), name="mnp_ankle"), "atlas")
    for x in _mnp_cases():
        ta, tm = atr(x)[0], mnp(x)[0]
        assert np.allclose(ta, tm, rtol=1e-12, atol=1e-9)


def test_mnp_weights_are_checked():
    with pytest.raises(StrategyError, match="weights must be > 0"):
        strategies.MinimumNormProjection(weights=(1.0, -1.0, 1.0))
    with pytest.raises(StrategyError, match="not all inf"):
        strategies.MinimumNormProjection(weights=(math.inf, math.inf))
    two = strategies.MinimumNormProjection(weights=(1.0, 2.0), name="mnp_two")
    with pytest.raises(StrategyError, match="2 weights but the robot has 3 joints"):
        Simulator(model("atlas"), CASES["atlas"][1], two)
    with pytest.raises(StrategyError, match="different strategy named 'mnp' is already registered"):
        Simulator(model("atlas"), CASES["atlas"][1], strategies.MinimumNormProjection(weights=(1.0, 2.0, 3.0)))


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_mnp_closed_loop_matches_the_independent_newton_euler_loop(case, record_deviation):
    """q, dq, torques, CoP and GRF of the compiled mnp rollout equal the Newton-Euler closed loop
    (whose minimum-norm step comes from NE responses, not from dynamics.py)."""
    _, _, push, span = CASES[case]
    tr = trajectory(case, "mnp", push)
    ref = reference(case, "mnp", push, span)
    compare(tr, ref, CASES[case][0], record_deviation, f"{case} mnp")
    assert np.count_nonzero(ref.mode) * 1e-3 >= 0.1 and np.count_nonzero(tr.mode) * 1e-3 >= 0.1


def test_mnp_changes_every_joint_and_reports_lift_off_where_f_y_would_be_negative():
    """Unlike ATR, the projection moves every torque while adapting; f_y of the result is what the
    lift-off criterion checks (the outcome's min_fy), so a strategy that would lift the foot fails."""
    tr = trajectory("atlas", "mnp", CASES["atlas"][2])
    k = np.flatnonzero(tr.mode[:-1] != 0)
    assert np.all(np.abs(tr.tau[k] - tr.tau_default[k]).min(axis=1) > 0)
    sim = Simulator(model("atlas"), CASES["atlas"][1], "mnp")
    o = sim.outcomes([400.0])[0]
    assert not o.survived and (o.reason != "lift_off" or o.min_fy <= 0)


# ------------------------------------------------------------------ f_y,d <= 0
def test_a_default_law_that_would_lift_the_foot_adapts_toward_the_side_of_the_cop_moment(user_file):
    """With f_y,d <= 0 the default CoP is taken beyond the edge on the side of the CoP moment
    -s1 tau_1: toe for a moment >= 0. The adaptation then brings f_y back above 0 (UTR with
    alpha in (0, 1]); before, the CoP's sign flip sent the law to the heel edge."""
    _, q_ref, _, _ = CASES["atlas"]
    m = model("atlas")
    ctrl = LQR(m, q_ref)
    # a fast forward-leaning state where the LQR torques pull the body down: f_y,d < 0
    found = 0
    rng = np.random.default_rng(3)
    for _ in range(400):
        x = np.r_[q_ref + rng.normal(0, 0.2, 3), rng.normal(0, 6, 3)]
        tau_d = ctrl(x)
        fy_d = m.grf(x[:3], x[3:], tau_d)[1]
        if fy_d > 0:
            continue
        moment = -m.signs[0] * tau_d[0]
        for name in ("atr", "utr", "mnp"):
            tau, _, cop, cop_d, grf, mode, alpha, valid = law_at(strategies.get(name), "atlas")(x)
            assert mode[0] == (1 if moment >= 0 else -1), name
            assert math.isinf(cop_d[0]) and np.sign(cop_d[0]) == mode[0]
            if grf[1] > 0:
                assert abs(cop[0] - (m.robot.rot[1] if mode[0] > 0 else m.robot.rot[0])) < 1e-9
            fy_free = m.grf(x[:3], x[3:], np.zeros(3))[1]
            if name == "utr" and moment >= 0 and fy_free > 0:  # alpha = edge fy_free / (moment - edge (fy_d - fy_free))
                assert 0 < alpha[0] <= 1 and valid[0] == 1
        found += 1
    assert found >= 5


@pytest.mark.slow
def test_utr_survives_37_70_at_the_least_effort_pose_at_0_96(atlas):
    """Regression: at the least-effort pose at y_CoM = 0.96 m, f_y,d of the LQR torques passes
    through 0 during a 37.70 kg m/s push; with the CoP beyond the toe edge the UTR law adapts and
    the push is survived (before: bound 37.66)."""
    from balance_opt.poses.optimise import optimise_pose

    m = atlas
    q = optimise_pose(m, 0.96).q
    o = Simulator(m, q, "utr").outcomes([37.70])[0]
    assert o.survived, o


# ------------------------------------------------------------------- the registry
def test_builtins_are_registered_in_the_papers_order_and_cannot_be_replaced():
    assert strategies.builtin_names() == ("lqr", "atr", "utr", "mnp")
    assert strategies.names()[:4] == ("lqr", "atr", "utr", "mnp")

    class Impostor(strategies.Strategy):
        name = "atr"

        def adapt(self, s):
            return s.tau_default

    with pytest.raises(StrategyError, match="different strategy named 'atr' is already registered"):
        strategies.register(Impostor())


@pytest.mark.parametrize("spec, message", [
    ("pid", "unknown strategy 'pid'; choose one of lqr, atr, utr, mnp"),
    ("nowhere/none.py:X", "strategy file nowhere/none.py does not exist"),
    (3, "a strategy is a name or 'file.py:Name'"),
])
def test_bad_strategy_names_say_what_to_change(spec, message):
    with pytest.raises(StrategyError, match=message):
        strategies.get(spec)


def test_bad_user_files_say_what_to_change(tmp_path):
    f = tmp_path / "bad.py"
    f.write_text(textwrap.dedent("""
        import casadi as ca
        from balance_opt.sim.strategies import Strategy

        class Wide(Strategy):
            name = "wide"
            def adapt(self, s):
                return ca.vertcat(s.tau_default, 0)

        class NoName(Strategy):
            def adapt(self, s):
                return s.tau_default

        NOT_A_STRATEGY = 42
    """))
    with pytest.raises(StrategyError, match="defines no 'Missing'; strategies there: Wide, NoName"):
        strategies.get(f"{f}:Missing")
    with pytest.raises(StrategyError, match="NOT_A_STRATEGY in .* is not a Strategy"):
        strategies.get(f"{f}:NOT_A_STRATEGY")
    with pytest.raises(StrategyError, match="strategy name '' must be lower-case"):
        strategies.get(f"{f}:NoName")
    wide = strategies.get(f"{f}:Wide")
    with pytest.raises(StrategyError, match=r"returned torques of shape \(4, 1\); return 3 torques"):
        Simulator(model("atlas"), CASES["atlas"][1], wide)
    broken = tmp_path / "broken.py"
    broken.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(StrategyError, match="loading .*broken.py failed: RuntimeError: boom"):
        strategies.get(f"{broken}:X")


def test_a_user_strategy_runs_through_the_api_and_is_found_by_name(user_file):
    s = strategies.get(f"{user_file}:AnkleHip")
    assert s.name == "ankle_hip" and s.ref == f"{user_file.resolve()}:AnkleHip"
    assert strategies.get("ankle_hip") is s
    sim = Simulator(model("atlas"), CASES["atlas"][1], f"{user_file}:AnkleHip",
                    criteria=Criteria(cop_in_rot=("lqr", "ankle_hip")))
    assert sim.strategy == "ankle_hip"
    o = sim.outcomes([2.0])[0]
    assert o.survived


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "balance_opt", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.slow
def test_cli_bounds_prints_every_builtin_and_a_user_strategy(user_file):
    r = _cli("bounds", "--y-com", "0.76", "--strategy", f"lqr,atr,utr,mnp,{user_file}:AnkleHip", "--json",
             "--horizon", "2")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)["bounds"]
    assert list(out) == ["lqr", "atr", "utr", "mnp", "ankle_hip"]
    assert all(out[s]["p_plus"] > 0 > out[s]["p_minus"] for s in out)
    r = _cli("simulate", "--y-com", "0.76", "--push", "30", "--strategy", f"{user_file}:AnkleHip", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["strategy"] == "ankle_hip"


@pytest.mark.parametrize("spec, message", [
    ("pid", "unknown strategy 'pid'"),
    ("missing.py:X", "strategy file missing.py does not exist"),
])
@pytest.mark.slow
def test_cli_refuses_bad_strategies_in_one_line(spec, message):
    r = _cli("simulate", "--y-com", "0.76", "--push", "3", "--strategy", spec)
    assert r.returncode == 2
    assert message in r.stderr and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_cli_lists_the_strategies():
    r = _cli("strategies")
    assert r.returncode == 0, r.stderr
    for name in strategies.builtin_names():
        assert name in r.stdout


def test_a_study_runs_a_user_strategy_and_tables_name_it(tmp_path, user_file):
    from balance_opt.study.load import load_config
    from balance_opt.study.tables import read_study
    from balance_opt.study.run import run_config

    (tmp_path / "plugins").mkdir()
    (tmp_path / "plugins" / "mine.py").write_text(user_file.read_text().replace('"ankle_hip"', '"ankle_hip_2"'))
    cfg = tmp_path / "s.yaml"
    cfg.write_text(textwrap.dedent("""
        study: s
        user_strategies: [plugins/mine.py:AnkleHip]
        heights: [0.76]
        poses: [effort]
        bounds: {strategies: [lqr, ankle_hip_2], tol: 0.05, check: false}
        simulation: {horizon: 1.0}
        criteria: {cop_in_rot: [lqr]}
        optimiser: {starts: 2}
        trajectories:
          - {pose: effort, strategies: [ankle_hip_2], pushes: [30], samples: true, sample_every: 50}
        figures: [fig4d, fig5]
    """))
    run_config(load_config(cfg), out=tmp_path / "out", workers=0, log=lambda *a, **k: None)
    _, tables = read_study(tmp_path / "out")
    assert {r["strategy"] for r in tables["bounds"]} == {"lqr", "ankle_hip_2"}
    assert all(r["task_status"] == "ok" for r in tables["bounds"])
    assert (tmp_path / "out" / "figures" / "fig5_p30.pdf").exists()


def test_a_study_naming_a_missing_user_file_is_refused(tmp_path):
    from balance_opt.errors import ConfigError
    from balance_opt.study.load import load_config

    cfg = tmp_path / "s.yaml"
    cfg.write_text("study: s\nuser_strategies: [nope.py:X]\nheights: [0.76]\n")
    with pytest.raises(ConfigError, match=r"user_strategies\[0\]: strategy file .*nope.py does not exist"):
        load_config(cfg)
