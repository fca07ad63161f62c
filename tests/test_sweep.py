"""Sweeps in studies: every swept point is the study with that value written in, its values lead
every table, a rerun reuses every task, `balance-opt plot` redraws the sweep figure, and a bad
key or value is refused in one line that names it."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from balance_opt.cli.main import main
from balance_opt.robot.model import Robot
from balance_opt.errors import ConfigError
from balance_opt.study.load import load_config
from balance_opt.study.tables import read_study
from balance_opt.study.run import run_config

BASE = """\
study: sw
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr, atr], tol: 0.05, check: false}
simulation: {horizon: 1.5}
optimiser: {starts: 1}
figures: [fig4d]
"""
SWEEP = "sweep:\n  robot.rot[1]: [0.12, 0.18]\n"


def quiet(msg: str) -> None:
    pass


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    cfg = folder / "sw.yaml"
    cfg.write_text(BASE + SWEEP)
    manifest = run_config(load_config(cfg), out=folder / "out", workers=0, progress=False, log=quiet)
    return cfg, folder / "out", manifest


@pytest.mark.slow
def test_every_table_leads_with_the_swept_values(swept):
    _, out, manifest = swept
    assert manifest["sweep"] == {"robot.rot[1]": [0.12, 0.18]}
    for name in ("poses", "bounds", "tasks"):
        header = (out / "tables" / f"{name}.csv").read_text().splitlines()[0]
        assert header.startswith("robot.rot[1],"), name
    _, tables = read_study(out)
    assert [r["robot.rot[1]"] for r in tables["poses"]] == [0.12, 0.18]
    assert sorted((r["robot.rot[1]"], r["strategy"]) for r in tables["bounds"]) == [
        (0.12, "atr"), (0.12, "lqr"), (0.18, "atr"), (0.18, "lqr")]
    assert all(r["task_status"] == "ok" and r["p_plus"] > 0 > r["p_minus"] for r in tables["bounds"])


@pytest.mark.slow
def test_a_swept_point_gives_what_the_study_gives_with_that_value_written_in(swept, tmp_path):
    """The point robot.rot[1] = 0.12 against a separate study whose robot mapping has that RoT."""
    _, out, _ = swept
    robot = Robot.builtin("atlas").to_dict()
    robot.pop("source", None)
    robot["rot"] = [robot["rot"][0], 0.12]
    cfg = tmp_path / "fixed.yaml"
    cfg.write_text(BASE.replace("study: sw", "study: fixed") + yaml.safe_dump({"robot": robot}))
    run_config(load_config(cfg), out=tmp_path / "fixed", workers=0, progress=False, log=quiet)
    _, alone = read_study(tmp_path / "fixed")
    _, tables = read_study(out)
    point = {r["strategy"]: r for r in tables["bounds"] if r["robot.rot[1]"] == 0.12}
    for r in alone["bounds"]:
        assert (point[r["strategy"]]["p_plus"], point[r["strategy"]]["p_minus"]) == (r["p_plus"], r["p_minus"])
    # LQR does not adapt to the RoT: with the toe edge at 0.12 m instead of 0.18 m its CoP leaves the RoT
    # under a smaller forward push (p+), while the heel edge, and so p-, is the same
    wide = {r["strategy"]: r for r in tables["bounds"] if r["robot.rot[1]"] == 0.18}
    assert point["lqr"]["limit_plus_reason"] == "cop_left_rot"
    assert point["lqr"]["p_plus"] < wide["lqr"]["p_plus"] - 0.05
    assert point["lqr"]["p_minus"] == pytest.approx(wide["lqr"]["p_minus"], abs=0.05)


@pytest.mark.slow
def test_a_rerun_of_a_sweep_reuses_every_task_and_plot_redraws_its_figures(swept, tmp_path):
    import shutil

    cfg, out, first = swept
    again = run_config(load_config(cfg), out=out, workers=0, progress=False, log=quiet, figures=False)
    kinds = again["timings"]["by_kind"]
    assert set(kinds) == {"pose", "bound"}
    assert all(k["computed"] == 0 and k["cached"] == k["distinct"] for k in kinds.values())
    names = {Path(f).name for f in first["figures"]}
    assert {"sweep_robot.rot_1_.pdf", "sweep_robot.rot_1_.png"} <= names
    assert {f for f in first["figures"] if f.endswith("fig4d.pdf")} == {
        "figures/robot.rot_1_=0.12/fig4d.pdf", "figures/robot.rot_1_=0.18/fig4d.pdf"}
    copy = tmp_path / "copy"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns("tasks", "figures"))
    assert main(["plot", str(copy)]) == 0
    drawn = sorted(str(p.relative_to(copy)) for p in (copy / "figures").rglob("*") if p.is_file())
    assert drawn == sorted(first["figures"])


@pytest.mark.parametrize("sweep, expected", [
    ("criteria.fal_angle: [1, 2]", "sweep.criteria.fal_angle: criteria has no key 'fal_angle' (its keys: cop_in_rot"),
    ("robot.links[5].mass: [1, 2]", "sweep.robot.links[5].mass: no entry [5] in robot.links (a list of 3)"),
    ("criteria.fall_angle: 3", "sweep.criteria.fall_angle: must be a non-empty list of values"),
    ("criteria.fall_angle: [1.0, -1.0]", "sweep at criteria.fall_angle=-1.0: criteria.fall_angle: must be > 0"),
    ("robot.links[0].mass: [8, -1]", "sweep at robot.links[0].mass=-1: robot:"),
    ("robot.rot: [0.1]", "sweep.robot.rot: is a list, not a single value; sweep one entry at a time (robot.rot[0]"),
    ("out: [a]", "sweep.out: 'out' cannot be swept"),
    ("bounds.tol: [0.1, 0.1]", "sweep.bounds.tol: lists a value twice"),
    ("criteria..x: [1]", "sweep.criteria..x: 'criteria..x' is not a key path"),
    ("criteria.torque_limit: [[150, .nan, null]]", "sweep.criteria.torque_limit[0][1]: must be a finite number, got nan"),
    # whole mappings (a mapping key's values)
    ("perturbation: [{kind: pulse}]", "sweep at perturbation=(kind:pulse): perturbation"),
    ("bounds.tol: [{a: 1}]", "sweep.bounds.tol: is a single value (0.05), not a mapping"),
    ("perturbation: [{kind: impulse}, 3]", "sweep.perturbation: is a mapping, not a single value"),
    ("plant: [{mass: 1.1}, {mass: 1.1}]", "sweep.plant: lists a value twice"),
])
def test_a_bad_sweep_key_or_value_is_one_line_naming_the_key(tmp_path, sweep, expected):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(BASE + f"sweep:\n  {sweep}\n")
    with pytest.raises(ConfigError) as err:
        load_config(cfg)
    msg = str(err.value)
    assert msg.startswith(f"{cfg}: ") and expected in msg and "\n" not in msg, msg


def test_a_mapping_key_is_swept_by_whole_mappings(tmp_path):
    """perturbation and plant take whole mappings (null: none): each point's config holds exactly that
    mapping, the tables' cell its JSON text, and every point plans its own bound tasks."""
    from balance_opt.study.run import plan_config

    cfg = tmp_path / "whole.yaml"
    cfg.write_text(BASE + "sweep:\n  perturbation: [{kind: impulse}, {kind: pulse, duration: 0.02}]\n"
                          "  plant: [null, {mass: 1.1, com: 1.1}]\n")
    config = load_config(cfg)
    points = config.studies[0].points
    got = [(p.study.config.perturbation.kind, p.study.config.perturbation.duration,
            None if p.study.config.plant is None else (p.study.config.plant.mass, p.study.config.plant.com))
           for p in points]
    assert got == [("impulse", None, None), ("impulse", None, (1.1, 1.1)),
                   ("pulse", 0.02, None), ("pulse", 0.02, (1.1, 1.1))]
    assert points[3].values == {"perturbation": '{"kind":"pulse","duration":0.02}', "plant": '{"mass":1.1,"com":1.1}'}
    assert points[3].tag == "perturbation=(kind:pulse;duration:0.02),plant=(mass:1.1;com:1.1)"
    assert points[0].study.plant is None and points[1].study.plant is not None
    specs, _ = plan_config(config)
    bounds = [s.id for s in specs if s.kind == "bound"]
    assert len(set(bounds)) == 4 * 2  # four points, two strategies
    assert {b.split("/", 1)[0] for b in bounds} == {p.tag for p in points}


def test_a_list_value_may_leave_entries_unset_with_null(tmp_path):
    cfg = tmp_path / "limits.yaml"
    cfg.write_text(BASE + "sweep:\n  criteria.torque_limit: [[150, null, null], [250, null, 400]]\n")
    points = load_config(cfg).studies[0].points
    limits = [p.study.config.criteria.torque_limit for p in points]
    assert limits == [(150.0, None, None), (250.0, None, 400.0)]


def test_a_grid_plans_every_combination_and_shares_equal_tasks(tmp_path):
    from balance_opt.study.run import plan_config

    cfg = tmp_path / "grid.yaml"
    cfg.write_text(BASE + "sweep:\n  robot.links[0].mass: [8, 9]\n  criteria.fall_angle: {start: 0.5, stop: 1.5, "
                          "step: 0.5}\n")
    config = load_config(cfg)
    points = config.studies[0].points
    assert [p.values for p in points] == [{"robot.links[0].mass": m, "criteria.fall_angle": f}
                                          for m in (8, 9) for f in (0.5, 1.0, 1.5)]
    specs, _ = plan_config(config)
    poses = [s for s in specs if s.kind == "pose"]
    assert len(poses) == 6 and len({s.build({}).key() for s in poses}) == 2  # the fall angle is no input of a pose
    assert all(s.id.startswith(f"robot.links[0].mass={s.meta['sweep']['robot.links[0].mass']},") for s in specs)


@pytest.mark.slow
def test_a_sweep_runs_on_a_dask_cluster_to_the_same_tables(swept, tmp_path):
    distributed = pytest.importorskip("distributed")
    cfg, out, _ = swept
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        rc = main(["study", str(cfg), "--out", str(tmp_path / "dask"), "--scheduler", cluster.scheduler_address,
                   "--no-progress", "--no-figures"])
    assert rc == 0
    for name in ("poses", "bounds"):
        table = f"tables/{name}.csv"
        assert (tmp_path / "dask" / table).read_text() == (out / table).read_text()


@pytest.mark.slow
def test_a_whole_list_can_be_swept_and_gives_the_tasks_of_its_entries(swept, tmp_path):
    """robot.rot: [[heel, 0.12], [heel, 0.18]] is the sweep of robot.rot[1]: the same tasks, all reused."""
    import shutil

    cfg, out, _ = swept
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    lists = tmp_path / "lists.yaml"
    lists.write_text(BASE + "sweep:\n  robot.rot: [[-0.04, 0.12], [-0.04, 0.18]]\n")
    again = run_config(load_config(lists), out=copy, workers=0, progress=False, log=quiet, figures=False)
    assert all(k["computed"] == 0 for k in again["timings"]["by_kind"].values())
    _, tables = read_study(copy)
    _, before = read_study(out)
    assert [r["robot.rot"] for r in tables["bounds"]] == ["[-0.04,0.12]"] * 2 + ["[-0.04,0.18]"] * 2
    assert [(r["p_plus"], r["p_minus"]) for r in tables["bounds"]] == [(r["p_plus"], r["p_minus"])
                                                                       for r in before["bounds"]]


@pytest.mark.slow
def test_a_pulse_sweep_tends_to_the_impulsive_bound_as_its_duration_shrinks(tmp_path):
    """perturbation: {kind: pulse} with its duration swept: the backward bound p- in impulse terms
    (F * duration) of a 2 ms pulse is within 1 % of the impulsive bound of the same study, a 0.1 s
    pulse's is further. (Forward, the force of a very short pulse, p / duration, lifts the heel or
    drives the CoP out of the RoT during the pulse itself: p+ does not approach the impulsive bound
    uniformly, so it is not compared here.)"""
    impulsive = tmp_path / "impulse.yaml"
    impulsive.write_text(BASE.replace("figures: [fig4d]\n", ""))
    pulses = tmp_path / "pulse.yaml"
    pulses.write_text(BASE.replace("figures: [fig4d]\n", "") + "perturbation: {kind: pulse, duration: 0.05}\n"
                      "sweep:\n  perturbation.duration: [0.002, 0.1]\n")
    for cfg in (impulsive, pulses):
        run_config(load_config(cfg), out=tmp_path / cfg.stem, workers=0, progress=False, log=quiet)
    _, ref = read_study(tmp_path / "impulse")
    _, swept = read_study(tmp_path / "pulse")
    for r in ref["bounds"]:
        at = {b["perturbation.duration"]: b for b in swept["bounds"] if b["strategy"] == r["strategy"]}
        short, long = abs(at[0.002]["p_minus"] - r["p_minus"]), abs(at[0.1]["p_minus"] - r["p_minus"])
        assert short < 0.01 * abs(r["p_minus"]) and short < long, (r["strategy"], short, long)


@pytest.mark.parametrize("extra, expected", [
    ("perturbation: {kind: pulse, duration: 2.0}\n", "perturbation.duration: the pulse lasts 2 s, longer than the "
                                                     "horizon 1.5 s"),
    ("perturbation: {kind: pulse}\n", "perturbation: a pulse needs its duration"),
    ("perturbation: {colour: 1}\n", "perturbation.colour: unknown key; allowed keys here: kind, height"),
    (("perturbation: {height: 0.5}\nmaps:\n  - {name: m, strategies: [lqr], axis: height, values: [0.3, 0.6], "
      "pushes: [-10, 10]}\n"), "maps.m: its axis is the push point's height, and perturbation names a point too"),
    ("lqr: {Q: [1, 1, 1]}\n", "lqr.Q: the robot has 3 links, so Q weighs its 6 states (q, dq): give 6 values"),
    ("lqr: {R: [[1, 0], [0, 1]]}\n", "lqr.R: the robot has 3 links, so R weighs its 3 torques"),
])
def test_the_perturbation_and_lqr_sections_are_checked_before_any_work(tmp_path, extra, expected):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(BASE.replace("figures: [fig4d]\n", "") + extra)
    with pytest.raises(ConfigError) as err:
        load_config(cfg)
    assert expected in str(err.value), str(err.value)


@pytest.mark.slow
def test_the_least_effort_pose_at_a_swept_com_x_sits_there_and_costs_no_less_than_the_free_one(tmp_path):
    """poses: [{criterion: effort, x_com: X}] with X swept: each pose has its CoM at (X, y) and an
    effort Phi^T Phi no lower than the free least-effort pose's (a constrained minimum of the same cost)."""
    free = tmp_path / "free.yaml"
    free.write_text(BASE.replace("figures: [fig4d]\n", ""))
    at = tmp_path / "at.yaml"
    at.write_text(BASE.replace("figures: [fig4d]\n", "").replace("poses: [effort]", "poses: [{criterion: effort, "
                  "x_com: 0.0}]") + "sweep:\n  poses[0].x_com: [0.0, 0.06]\n")
    for cfg in (free, at):
        run_config(load_config(cfg), out=tmp_path / cfg.stem, workers=0, progress=False, log=quiet)
    (ref,) = read_study(tmp_path / "free")[1]["poses"]
    poses = read_study(tmp_path / "at")[1]["poses"]
    assert [p["poses[0].x_com"] for p in poses] == [0.0, 0.06]
    for p in poses:
        assert p["task_status"] == "ok"
        assert abs(p["x_com"] - p["poses[0].x_com"]) < 1e-8 and abs(p["y_com"] - 0.76) < 1e-8
        assert p["effort"] >= ref["effort"] * (1 - 1e-9)


def test_a_com_x_outside_the_rot_or_on_a_robust_pose_is_refused(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(BASE.replace("poses: [effort]", "poses: [{criterion: effort, x_com: 0.3}]"))
    with pytest.raises(ConfigError, match=r"poses\[0\].x_com: 0.3 m is outside the RoT \[-0.04, 0.18\] m"):
        load_config(cfg)
    cfg.write_text(BASE.replace("poses: [effort]", "poses: [{criterion: robust, strategy: atr, x_com: 0.0}]"))
    with pytest.raises(ConfigError, match=r"poses\[0\]: x_com fixes the CoM x of the least-effort pose"):
        load_config(cfg)


def test_a_torque_limit_below_the_holding_torque_is_refused_with_the_file(tmp_path):
    """The file checks compute the least-effort poses and refuse the limit before any task runs."""
    cfg = tmp_path / "low.yaml"
    cfg.write_text(BASE.replace("figures: [fig4d]\n", "") + "criteria: {torque_limit: [10, null, null]}\n")
    with pytest.raises(ConfigError, match="criteria.torque_limit"):
        run_config(load_config(cfg), out=tmp_path / "out", workers=0, progress=False, log=lambda msg: None)
    assert not (tmp_path / "out" / "tasks").exists() or not any((tmp_path / "out" / "tasks").rglob("*.json"))


def test_a_task_that_fails_on_its_input_is_reported_as_needing_the_file_changed(tmp_path, monkeypatch):
    """A bound task that fails with an error about its input (here an infeasible setpoint, forced): the
    summary says a rerun repeats that failure until the file changes."""
    from balance_opt.batch import tasks
    from balance_opt.errors import InfeasibleSetpoint

    def refuse(self):
        raise InfeasibleSetpoint("setpoint outside the joint limits")

    monkeypatch.setattr(tasks.BoundTask, "run", refuse)
    cfg = tmp_path / "s.yaml"
    cfg.write_text(BASE.replace("figures: [fig4d]\n", ""))
    lines: list[str] = []
    manifest = run_config(load_config(cfg), out=tmp_path / "out", workers=0, progress=False, log=lines.append)
    assert manifest["failures"] and all("InfeasibleSetpoint" in f["reason"] for f in manifest["failures"]
                                        if f.get("reason"))
    summary = "\n".join(lines)
    assert "failed on their input, which a rerun repeats until the study file changes" in summary, summary


def test_the_sweep_figure_says_what_a_push_is():
    from balance_opt.report.sweepplots import bound_label

    assert bound_label({}) == "impulse at the CoM [kg m/s]"
    assert bound_label({"perturbation": {"kind": "pulse", "duration": 0.1}}).startswith("pulse impulse F x duration")
    assert bound_label({"perturbation": {"kind": "impulse", "link": 3, "offset": 0.5}}).startswith("impulse at the push")
