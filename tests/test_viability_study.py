"""Viability bounds in a study: the ``viability:`` entries plan one task per pose and height, the tasks are
stored and reused, the table holds the certified bound, the NLP optimum and each strategy's bound with its
share of the certified one, and the figures draw from it.

The robot is a one-link stick on a wide foot with a limited ankle torque, so that the bound has the
closed form of tests/test_viability.py: the study's certified p+ is checked against that energy bound (an
independent route), and each strategy's row against a bound search run here by hand.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from balance_opt.errors import ConfigError
from balance_opt.study.load import load_config
from balance_opt.study.planning import plan
from balance_opt.study.run import run_config
from balance_opt.study.tables import read_study

MASS, INERTIA, LENGTH, G = 60.0, 5.0, 1.0, 9.81  # [kg], [kg m^2] about the CoM, [m], [m/s^2]
U = 0.6 * MASS * G * LENGTH  # [N m] the ankle torque limit of the limited entry
HEIGHT = 0.995  # [m] the CoM height: a lean of acos(0.995) = 0.1 rad

STUDY = f"""\
study: vstudy
robot:
  name: stick
  foot: [-1.0, 1.0]
  rot: [-0.95, 0.95]
  links: [{{mass: {MASS}, inertia: {INERTIA}, length: {LENGTH}, com: {LENGTH}, lower: -1.5, upper: 1.5}}]
heights: [{HEIGHT}]
poses: [effort]
bounds: {{strategies: [lqr, atr], tol: 0.05}}
simulation: {{horizon: 3.0}}
optimiser: {{starts: 2}}
viability:
  - name: limited
    criteria: {{torque_limit: [{U}], torque_limit_action: saturate}}
    search: {{recovery: 2.5, strategies: [lqr, atr], certify_tol: 0.2}}
trajectories:
  - {{pose: effort, strategies: [atr], push_from: {{strategy: atr, side: plus}}}}
figures: [fig4d, viability_share, viability_recovery]
"""


def energy_bound(theta0: float) -> float:
    """The closed-form supremum [kg m/s] of the stick's recoverable forward push (tests/test_viability.py)."""
    inertia = INERTIA + MASS * LENGTH**2
    mgl = MASS * G * LENGTH
    top = math.asin(U / mgl)
    absorbed = U * (top - theta0) + mgl * (math.cos(top) - math.cos(theta0))
    return inertia * math.sqrt(2 * absorbed / inertia) / (LENGTH * math.cos(theta0))


def quiet(msg: str) -> None:
    pass


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("vstudy")
    cfg = folder / "study.yaml"
    cfg.write_text(STUDY)
    out = folder / "out"
    manifest = run_config(load_config(cfg), out=out, workers=0, progress=False, log=quiet)
    return cfg, out, manifest


def test_a_viability_entry_plans_one_task_per_pose_and_height(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY.replace(f"heights: [{HEIGHT}]", "heights: [0.99, 0.995]"))
    specs = plan(load_config(cfg).studies[0])
    ids = sorted(s.id for s in specs if s.kind == "viability")
    assert ids == ["viability:limited:effort@0.9900", "viability:limited:effort@0.9950"]
    (spec,) = [s for s in specs if s.id == ids[0]]
    assert spec.deps == ("pose:effort@0.9900",)


@pytest.mark.parametrize("change, expected, word", [
    ("    search: {recovery: 2.5", "    search: {bogus: 1, recovery: 2.5", "bogus: not a key of the viability search"),
    ("    criteria: {torque_limit", "    criteria: {fall_angel: 1, torque_limit", "fall_angel"),
    ("  - name: limited\n", "  - name: limited\n    poses: [robust-atr]\n", "'robust-atr' is not among"),
    ("strategies: [lqr, atr], certify_tol", "strategies: [lqr, atrr], certify_tol", "unknown strategy 'atrr'"),
    (f"torque_limit: [{U}]", f"torque_limit: [{U}, {U}]", "gives 2 limits but the robot has 1 joints"),
])
def test_a_bad_viability_entry_is_refused_naming_the_key(tmp_path, change, expected, word):
    cfg = tmp_path / "s.yaml"
    assert change in STUDY
    cfg.write_text(STUDY.replace(change, expected))
    with pytest.raises(ConfigError) as err:
        load_config(cfg)
    text = str(err.value)
    assert "viability[0]" in text and word in text, text


@pytest.mark.slow
def test_the_study_certifies_the_energy_bound_and_tables_each_strategys_share(run):
    _, out, manifest = run
    _, tables = read_study(out)
    rows = {r["law"]: r for r in tables["viability"]}
    assert set(rows) == {"viability", "optimum", "lqr", "atr"}
    v = rows["viability"]
    assert v["task_status"] == "ok" and v["certified_by_plus"] == "tracking"
    # the certified p+ lies within 1.5 % below the closed form, never above it
    pose = next(r for r in tables["poses"] if r["pose"] == "effort")
    exact = energy_bound(pose["q1"])
    assert 0.985 * exact <= v["p_plus"] <= exact * (1 + 1e-9)
    # each strategy's row is its bound under the entry's criteria and the study's bound search (tol 0.05),
    # found here again by hand
    from balance_opt import Criteria, Model, Settings, Simulator
    from balance_opt.bounds.search import bounds_of
    from balance_opt.options import BoundSearch
    from balance_opt.robot.model import Robot

    robot = Robot.from_dict(manifest["robot"])
    criteria = Criteria(torque_limit=[U], torque_limit_action="saturate")
    for law in ("lqr", "atr"):
        sim = Simulator(Model(robot), [pose["q1"]], law, Settings(horizon=3.0), criteria)
        b = bounds_of(sim, BoundSearch(tol=0.05))
        assert (rows[law]["p_plus"], rows[law]["p_minus"]) == pytest.approx((b.p_plus, b.p_minus), abs=1e-9)
        assert rows[law]["share_plus"] == pytest.approx(rows[law]["p_plus"] / v["p_plus"], rel=1e-12)
        assert rows[law]["p_plus"] <= v["p_plus"] + 1e-9 and rows[law]["p_minus"] >= v["p_minus"] - 1e-9
    assert rows["optimum"]["p_plus"] >= v["p_plus"] - 1e-9


@pytest.mark.slow
def test_a_rerun_reuses_the_viability_tasks_and_draws_the_figures(run):
    cfg, out, _ = run
    again = run_config(load_config(cfg), out=out, workers=0, progress=False, log=quiet)
    kinds = again["timings"]["by_kind"]
    assert kinds["viability"]["cached"] == 1 and all(k["computed"] == 0 for k in kinds.values())
    figures = sorted(p.name for p in (Path(out) / "figures").glob("*.png"))
    assert figures == ["fig4d.png", "viability_recovery.png", "viability_share.png"]


@pytest.mark.slow
def test_the_stored_recovery_is_the_certified_one(run):
    """The task stores each side's certified recovery: its first state is the push's, its last at rest."""
    import json

    _, out, _ = run
    (path,) = (Path(out) / "tasks" / "viability").glob("*.json")
    rec = json.loads(path.read_text())
    res = rec["result"]
    rec_plus = res["recoveries"]["plus"]
    assert rec_plus["push"] == pytest.approx(res["plus"]["tracked"], abs=1e-12)
    x = np.asarray(rec_plus["x"])
    assert np.allclose(x[-1], [res["q_ref"][0], 0.0], atol=1e-9)
    assert x[0][1] > 0  # rates right after a forward push


@pytest.mark.slow
def test_the_recoveries_table_holds_each_certified_recovery_with_newton_eulers_cop(run):
    """Every mesh node of each stored recovery is a row (to 10 digits), and its CoP and f_y are those the
    Newton-Euler recursion of tests/newton_euler.py gives for its state and torque."""
    import json

    import newton_euler as ne
    from balance_opt.robot.model import Robot

    _, out, manifest = run
    _, tables = read_study(out)
    (path,) = (Path(out) / "tasks" / "viability").glob("*.json")
    stored = json.loads(path.read_text())["result"]["recoveries"]
    chain = ne.Chain.from_robot(Robot.from_dict(manifest["robot"]))
    for side in ("plus", "minus"):
        rows = sorted((r for r in tables["recoveries"] if r["side"] == side), key=lambda r: r["t"])
        rc = stored[side]
        assert [r["t"] for r in rows] == pytest.approx(rc["t"], abs=1e-12)
        assert rows[0]["push"] == pytest.approx(rc["push"], abs=1e-12)
        for r, x, tau in zip(rows, rc["x"], rc["tau"]):
            assert (r["q1"], r["tau1"]) == pytest.approx((x[0], tau[0]), rel=1e-9, abs=1e-12)
            ddq = ne.forward_dynamics(chain, [x[0]], [x[1]], tau)
            ref = ne.inverse_dynamics(chain, [x[0]], [x[1]], ddq)
            assert r["fy"] == pytest.approx(ref.grf[1], rel=1e-9, abs=1e-7)
            assert r["cop"] == pytest.approx(ref.cop, rel=1e-9, abs=1e-9)


@pytest.mark.slow
def test_the_recovery_comparison_sets_the_optimum_beside_the_strategy_at_its_bound(run):
    from balance_opt.study import quantities as q
    from balance_opt.study.document import Folder

    _, out, _ = run
    folder = Folder(out, "vstudy")
    pose = folder.rows("poses", pose="effort")[0]
    rows = q.viability_compare(folder, "limited", "effort", pose["y_target"])
    assert [(r["side"], r["law"]) for r in rows] == [("plus", "optimum"), ("plus", "atr"), ("minus", "optimum")]
    atr = folder.rows("bounds", pose="effort", strategy="atr", locked=False)[0]
    assert rows[1]["push"] == pytest.approx(atr["p_plus"], abs=1e-12)
    # the stick's one joint leads every recovery; the optimum drives the CoP no further than the RoT's toe
    assert all(r["lead_joint"] == 1 for r in rows)
    assert rows[0]["cop_range"][1] <= 0.95 + 1e-6
    summary = q.viability_motion_summary(q.viability_motions(folder, "limited"))
    assert summary["sides"] == 2 and summary["lead"] == {1: 2}
