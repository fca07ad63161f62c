"""The default-law controller everywhere the toolkit works: tasks, studies, pose searches, maps, basins,
animations, viability and the command line all take it, and the default (``lqr``) changes nothing.

* a task with ``controller="pd"`` computes what a Simulator built with ``controller="pd"`` computes, and a
  task without a controller is the same task, bit for bit, as one with ``controller="lqr"``;
* a study's ``controller:`` reaches every task it plans (a least-effort pose takes none), its bounds are
  the PD law's, a user controller is loaded like a user strategy and named in the key by a digest of its
  file, a bad name is refused naming the key and the choices, and ``controller`` can be swept;
* every command that simulates takes ``--controller`` and names it in its ``--json``.
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

from balance_opt import Model, Robot
from balance_opt.batch.tasks import BoundTask, MapRowTask, PoseTask, TrajectoryTask, ViabilityTask
from balance_opt.bounds.search import bounds_of
from balance_opt.cli.main import main
from balance_opt.errors import ConfigError
from balance_opt.options import BoundSearch, Criteria, Settings
from balance_opt.sim.simulator import Simulator
from balance_opt.study.load import load_config
from balance_opt.study.planning import plan

ATLAS = Robot.atlas()
Q = (0.3546, 1.2473, 1.6096)  # the least-effort pose of Atlas at y_CoM = 0.76 m [rad]
SHORT = Settings(horizon=1.0)  # [s]
SEARCH = BoundSearch(tol=0.05, check=False)  # [kg m/s]
STUDY = """\
study: s
heights: [0.76]
poses: [effort]
bounds: {strategies: [atr], tol: 0.05, check: false}
simulation: {horizon: 1.0}
optimiser: {starts: 2}
"""


def quiet(msg: str) -> None:
    pass


def _controller_file(folder: Path, name: str, stiffness: float = 8.0) -> Path:
    """A user controller file (a stiffer joint PD law named ``name``) that leaves a marker when imported."""
    path = folder / "ctl.py"
    path.write_text(textwrap.dedent(f"""
        from dataclasses import dataclass
        from pathlib import Path

        from balance_opt.sim.controllers import Controller, JointPD

        Path(__file__).with_name("imported").write_text("the file ran")


        @dataclass(frozen=True)
        class Stiff(Controller):
            name = "{name}"

            def design(self, model, q_ref, lqr):
                return JointPD(stiffness={stiffness!r}).design(model, q_ref, lqr)
    """))
    return path


def _bound_task(spec, q=Q):
    """The BoundTask a bound spec builds once its pose is known."""
    (pid,) = spec.deps
    return spec.build({pid: {"q": list(q)}})


# ------------------------------------------------------------------ tasks
def test_a_bound_task_on_pd_is_the_simulator_on_pd():
    task = BoundTask(ATLAS, Q, "atr", SHORT, controller="pd", search=SEARCH)
    assert task.controller == "pd" and task.controller_digest is None
    got = task.run()
    want = bounds_of(Simulator(Model(ATLAS), list(Q), "atr", SHORT, controller="pd"), SEARCH)
    assert (got["p_plus"], got["p_minus"], got["simulations"]) == (want.p_plus, want.p_minus, want.simulations)
    lqr = BoundTask(ATLAS, Q, "atr", SHORT, search=SEARCH).run()
    assert (lqr["p_plus"], lqr["p_minus"]) != (got["p_plus"], got["p_minus"])  # the law changes the bounds


def test_the_default_controller_changes_nothing_bit_for_bit():
    """No controller is controller="lqr": the same inputs, key and result, and the result is a Simulator's
    built without a controller."""
    plain = BoundTask(ATLAS, Q, "atr", SHORT, search=SEARCH)
    named = BoundTask(ATLAS, Q, "atr", SHORT, controller="lqr", search=SEARCH)
    assert plain.inputs() == named.inputs() and plain.key() == named.key()
    assert plain.inputs()["controller"] == "lqr" and plain.inputs()["controller_digest"] is None
    got, again = plain.run(), named.run()
    assert got == again
    want = bounds_of(Simulator(Model(ATLAS), list(Q), "atr", SHORT), SEARCH).to_dict()
    assert all(got[k] == want[k] for k in ("p_plus", "p_minus", "simulations", "limit_plus", "limit_minus"))
    a = TrajectoryTask(ATLAS, Q, "atr", SHORT, push=30.0, samples=False).run()
    b = TrajectoryTask(ATLAS, Q, "atr", SHORT, push=30.0, samples=False, controller="lqr").run()
    assert a == b == {**a, "outcome": Simulator(Model(ATLAS), list(Q), "atr", SHORT).outcomes([30.0])[0].to_dict()}


def test_every_task_at_a_pose_keys_its_controller_and_a_pose_task_only_for_robust_criteria():
    for cls, extra in ((BoundTask, {}), (TrajectoryTask, {"push": 10.0}), (MapRowTask, {"pushes": (1.0, 2.0)})):
        lqr, pd = (cls(ATLAS, Q, "atr", controller=c, **extra) for c in ("lqr", "pd"))
        assert pd.inputs()["controller"] == "pd" and lqr.key() != pd.key()
    robust = PoseTask(ATLAS, 0.76, "robust", "atr")
    assert robust.controller == "lqr" and robust.key() == PoseTask(ATLAS, 0.76, "robust", "atr", controller="lqr").key()
    assert robust.key() != PoseTask(ATLAS, 0.76, "robust", "atr", controller="pd").key()
    assert PoseTask(ATLAS, 0.76, "effort").controller is None
    with pytest.raises(ConfigError, match="PoseTask.controller: the effort criterion takes none"):
        PoseTask(ATLAS, 0.76, "effort", controller="pd")
    with pytest.raises(ConfigError, match="BoundTask.controller: unknown controller 'qpp'; choose one of lqr, pd"):
        BoundTask(ATLAS, Q, "atr", controller="qpp")
    v = ViabilityTask(ATLAS, Q)
    assert v.controller == "lqr" and v.key() != ViabilityTask(ATLAS, Q, controller="pd").key()


def test_a_map_row_and_a_basin_slice_take_the_controller(atlas, q_sse):
    from balance_opt.analysis.maps import basin_slice, map_row, survival_map

    pushes = [-20.0, 0.0, 20.0, 40.0]
    reasons, _ = map_row(ATLAS.to_dict(), q_sse, "atr", SHORT, Criteria(), "fall_angle", 1.0, pushes, controller="pd")
    sim = Simulator(atlas, q_sse, "atr", SHORT, Criteria(fall_angle=1.0), controller="pd")
    assert reasons == [o.reason for o in sim.outcomes(pushes)]
    m = survival_map(atlas, q_sse, "atr", axis="fall_angle", values=[1.0], pushes=pushes, settings=SHORT, workers=0,
                     controller="pd")
    assert m.controller == "pd" and m.to_dict()["controller"] == "pd"
    assert [r for r in m.to_dict()["reasons"][0]] == reasons
    sl = basin_slice(atlas, q_sse, "atr", angles=[0.0, 0.05], rates=[0.0], settings=SHORT, controller="pd")
    assert sl.controller == "pd" and basin_slice(atlas, q_sse, "atr", angles=[0.0], rates=[0.0],
                                                 settings=SHORT).controller == "lqr"


@pytest.mark.slow
def test_a_viability_task_on_pd_has_the_pd_strategies_floor():
    """The strategies' floor of the viability bounds is the controller's bound (the stick of the docstring)."""
    from balance_opt.robot.model import Link

    link = Link(mass=60.0, inertia=5.0, length=1.0, com=1.0, lower=-1.5, upper=1.5)
    stick = Robot(links=(link,), foot=(-1.0, 1.0), rot=(-0.95, 0.95), name="stick")
    criteria = Criteria(torque_limit=[0.6 * 60 * 9.81], torque_limit_action="saturate")
    settings = Settings(horizon=2.0)
    task = ViabilityTask(stick, (0.05,), settings, criteria, search={"recovery": 1.5, "strategies": ("lqr",)},
                         controller="pd")
    got = task.run()["strategies"]["lqr"]
    pd = bounds_of(Simulator(Model(stick), [0.05], "lqr", settings, criteria, controller="pd"), BoundSearch())
    lqr = bounds_of(Simulator(Model(stick), [0.05], "lqr", settings, criteria), BoundSearch())
    assert (got["p_plus"], got["p_minus"]) == (pd.p_plus, pd.p_minus) != (lqr.p_plus, lqr.p_minus)


@pytest.mark.slow
def test_a_robust_search_on_pd_compares_bounds_at_a_step_its_poles_allow(atlas):
    """PD's fastest closed-loop pole (about 240 1/s at this pose) makes RK4 at the 20 ms search step diverge
    (every bound 0); the search on PD steps at most POLE_STEP / 240 s, and its starts have bounds."""
    from balance_opt.poses.optimise import optimise_pose

    lines: list[str] = []
    res = optimise_pose(atlas, 0.76, "robust", "atr", starts=2, refine=1, max_iter=1, opt_tol=0.05,
                        settings=Settings(horizon=0.5), controller="pd", progress=lines.append)
    assert any("(ATR on PD, dt 0.002 s)" in line for line in lines), lines
    first = next(line for line in lines if line.startswith("local search"))
    assert "(p+ 0.00, p- -0.00" not in first, lines
    want = bounds_of(Simulator(atlas, res.q, "atr", Settings(horizon=0.5), controller="pd"), tol=0.05, check=False)
    assert res.bounds.smaller == pytest.approx(want.smaller, abs=0.05) and res.bounds.smaller > 0
    lines.clear()
    optimise_pose(atlas, 0.76, "robust", "atr", starts=2, refine=1, max_iter=1, opt_tol=0.05,
                  settings=Settings(horizon=0.5), progress=lines.append)
    assert any("(ATR, dt 0.02 s)" in line for line in lines), lines  # the paper's law keeps its measured step


# ---------------------------------------------------------------- studies
def test_a_study_with_controller_pd_plans_every_simulating_task_on_pd(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY.replace("poses: [effort]", "poses: [effort, robust-atr]") + "controller: pd\n"
                   "trajectories:\n  - {pose: effort, strategies: [atr], pushes: [30], samples: false}\n"
                   "maps:\n  - {name: m, strategies: [atr], axis: fall_angle, values: [1.0], pushes: [-10, 10]}\n"
                   "viability:\n  - {name: v, poses: [effort]}\n")
    study = load_config(cfg).studies[0]
    assert study.config.controller == "pd"
    specs = plan(study)
    poses = {s.meta["criterion"]: s.build({}) for s in specs if s.kind == "pose"}
    assert poses["effort"].controller is None and poses["robust"].controller == "pd"
    built = [_bound_task(s) for s in specs if s.kind in ("bound", "trajectory", "map_row", "viability")]
    assert {type(t).__name__ for t in built} == {"BoundTask", "TrajectoryTask", "MapRowTask", "ViabilityTask"}
    assert all(t.controller == "pd" for t in built)
    cfg.write_text(STUDY)  # no controller: lqr
    (spec,) = [s for s in plan(load_config(cfg).studies[0]) if s.kind == "bound"]
    assert load_config(cfg).studies[0].config.controller == "lqr" and _bound_task(spec).controller == "lqr"


@pytest.mark.slow
def test_a_tiny_study_on_pd_writes_the_pd_bounds(tmp_path):
    from balance_opt.study.run import run_config
    from balance_opt.study.tables import read_csv

    bounds = {}
    for law in ("lqr", "pd"):
        cfg = tmp_path / f"{law}.yaml"
        cfg.write_text(STUDY + f"controller: {law}\n")
        manifest = run_config(load_config(cfg), out=tmp_path / law, workers=0, progress=False, log=quiet,
                              figures=False)
        assert manifest["config"]["controller"] == law
        (row,) = read_csv(tmp_path / law / "tables" / "bounds.csv")
        assert row["task_status"] == "ok"
        bounds[law] = (row["p_plus"], row["p_minus"])
    (prow,) = read_csv(tmp_path / "pd" / "tables" / "poses.csv")  # the study's own least-effort pose
    q = [prow["q1"], prow["q2"], prow["q3"]]
    want = bounds_of(Simulator(Model(ATLAS), q, "atr", SHORT, controller="pd"), SEARCH)
    assert bounds["pd"] == (want.p_plus, want.p_minus)
    assert bounds["pd"] != bounds["lqr"]


def test_user_controllers_load_like_user_strategies_and_their_file_is_in_the_key(tmp_path):
    name = "stiff_everywhere_plan"
    path = _controller_file(tmp_path, name)
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY + f"user_controllers: [ctl.py:Stiff]\ncontroller: {name}\n")
    log: list[str] = []
    study = load_config(cfg, log=log.append).studies[0]
    assert (tmp_path / "imported").exists()
    assert any("user_controllers runs the Python code of" in line and str(path.resolve()) in line for line in log)
    (spec,) = [s for s in plan(study) if s.kind == "bound"]
    task = _bound_task(spec)
    assert task.controller == f"{path.resolve()}:Stiff" and task.controller_digest
    path.write_text(path.read_text() + "# edited\n")
    edited = _bound_task(spec)
    assert edited.controller == task.controller and edited.controller_digest != task.controller_digest
    assert edited.key() != task.key()


@pytest.mark.slow
def test_a_study_runs_on_a_user_controller(tmp_path):
    from balance_opt.study.run import run_config
    from balance_opt.study.tables import read_csv

    path = _controller_file(tmp_path, "stiff_everywhere_run")
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY + "user_controllers: [ctl.py:Stiff]\ncontroller: stiff_everywhere_run\n")
    run_config(load_config(cfg), out=tmp_path / "out", workers=0, progress=False, log=quiet, figures=False)
    (row,) = read_csv(tmp_path / "out" / "tables" / "bounds.csv")
    (prow,) = read_csv(tmp_path / "out" / "tables" / "poses.csv")
    q = [prow["q1"], prow["q2"], prow["q3"]]
    want = bounds_of(Simulator(Model(ATLAS), q, "atr", SHORT, controller=f"{path}:Stiff"), SEARCH)
    assert row["task_status"] == "ok" and (row["p_plus"], row["p_minus"]) == (want.p_plus, want.p_minus)


def test_user_controllers_stay_inside_the_study_folder_and_check_loads_none(tmp_path, capsys):
    name = "stiff_everywhere_check"
    (tmp_path / "inner").mkdir()
    _controller_file(tmp_path, name)
    inner = tmp_path / "inner" / "s.yaml"
    inner.write_text(STUDY + f"user_controllers: [../ctl.py:Stiff]\ncontroller: {name}\n")
    with pytest.raises(ConfigError, match=r"user_controllers\[0\]: \.\./ctl\.py lies outside the study file's folder"):
        load_config(inner)
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY + f"user_controllers: [ctl.py:Stiff]\ncontroller: {name}\n")
    assert main(["study", str(cfg), "--check"]) == 0
    out = capsys.readouterr().out
    assert not (tmp_path / "imported").exists(), "--check ran the user's code"
    assert f"not checked: the user controller names {name}" in out and "2 tasks" in out, out
    cfg.write_text(STUDY + "user_controllers: [nope.py:Stiff]\n")
    with pytest.raises(ConfigError, match=r"user_controllers\[0\]: controller file .*nope.py does not exist"):
        load_config(cfg)


@pytest.mark.parametrize("value, message", [
    ("qpp", "controller: 'qpp' is not a controller; choose one of lqr, pd, dcm"),
    ("ctl.py:Stiff", "controller: 'ctl.py:Stiff': load a user controller with user_controllers"),
])
def test_a_bad_controller_in_a_study_is_refused_naming_the_key(tmp_path, value, message):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY + f"controller: '{value}'\n")
    with pytest.raises(ConfigError) as info:
        load_config(cfg)
    assert message in str(info.value) and "user_controllers" in str(info.value)


def test_the_controller_can_be_swept(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY + "sweep: {controller: [lqr, pd]}\n")
    study = load_config(cfg).studies[0]
    assert [p.tag for p in study.points] == ["controller=lqr", "controller=pd"]
    for point, law in zip(study.points, ("lqr", "pd")):
        (spec,) = [s for s in plan(point.study, prefix=f"{point.tag}/") if s.kind == "bound"]
        assert _bound_task(spec).controller == law
    cfg.write_text(STUDY + "sweep: {controller: [lqr, qpp]}\n")
    with pytest.raises(ConfigError, match=r"sweep at controller=qpp: controller: 'qpp' is not a controller"):
        load_config(cfg)
    cfg.write_text(STUDY + "sweep: {user_controllers: [[a.py:A]]}\n")
    with pytest.raises(ConfigError, match="'user_controllers' cannot be swept"):
        load_config(cfg)


# ------------------------------------------------------------ command line
POSE = ",".join(map(str, Q))
FAST = ("--horizon", "0.5")


def _json(capsys, *args: str) -> dict:
    assert main(list(args) + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_cli_pose_robust_takes_the_controller(capsys):
    out = _json(capsys, "pose", "--y-com", "0.76", "--criterion", "robust", "--strategy", "atr", "--controller", "pd",
                "--starts", "2", "--refine", "1", "--max-iter", "1", "--opt-tol", "0.05", "--tol", "0.5", *FAST)
    assert out["controller"] == "pd" and set(out["bounds"]) >= {"lqr", "atr"}
    # the returned pose's bounds are the PD law's
    want = bounds_of(Simulator(Model(ATLAS), out["q"], "atr", Settings(horizon=0.5), controller="pd"), tol=0.5)
    assert (out["bounds"]["atr"]["p_plus"], out["bounds"]["atr"]["p_minus"]) == (want.p_plus, want.p_minus)
    assert main(["pose", "--y-com", "0.76", "--criterion", "robust", "--strategy", "atr", "--controller", "pd",
                 "--starts", "2", "--refine", "1", "--max-iter", "1", "--opt-tol", "0.05", "--tol", "0.5", *FAST]) == 0
    assert "default law: PD (--controller pd)" in capsys.readouterr().out


@pytest.mark.slow
def test_cli_map_basin_and_animate_take_the_controller(tmp_path, capsys):
    out = _json(capsys, "map", "--pose", POSE, "--strategy", "atr", "--controller", "pd", "--axis", "fall_angle",
                "--values", "1.0", "--pushes=-20:20:20", "--workers", "0", "--out", str(tmp_path / "m.png"), *FAST)
    assert out["controller"] == "pd" and out["maps"][0]["controller"] == "pd"
    sim = Simulator(Model(ATLAS), list(Q), "atr", Settings(horizon=0.5), Criteria(fall_angle=1.0), controller="pd")
    assert out["maps"][0]["reasons"][0] == [o.reason for o in sim.outcomes([-20.0, 0.0, 20.0])]
    out = _json(capsys, "basin", "--pose", POSE, "--strategy", "atr", "--controller", "pd", "--angles=-0.05,0.05",
                "--rates=-0.1,0.1", "--out", str(tmp_path / "b.png"), *FAST)
    assert out["controller"] == "pd"
    out = _json(capsys, "animate", "--pose", POSE, "--strategy", "atr", "--controller", "pd", "--push", "20",
                "--fps", "4", "--out", str(tmp_path / "a.gif"), *FAST)
    assert out["controller"] == "pd"
    want = Simulator(Model(ATLAS), list(Q), "atr", Settings(horizon=0.5), controller="pd").outcomes([20.0])[0]
    assert out["outcomes"]["atr"]["peak_tau"] == pytest.approx(list(want.peak_tau), rel=1e-12)
    assert main(["animate", "--pose", POSE, "--strategy", "atr", "--controller", "pd", "--push", "20", "--fps", "4",
                 "--out", str(tmp_path / "a.gif"), *FAST]) == 0
    assert "default law: PD (--controller pd)" in capsys.readouterr().out


@pytest.mark.slow
def test_cli_viability_takes_the_controller_for_the_strategies_floor(tmp_path, capsys):
    import yaml

    from balance_opt.robot.model import Link

    link = Link(mass=60.0, inertia=5.0, length=1.0, com=1.0, lower=-1.5, upper=1.5)
    stick = Robot(links=(link,), foot=(-1.0, 1.0), rot=(-0.95, 0.95), name="stick")
    (tmp_path / "stick.yaml").write_text(yaml.safe_dump(stick.to_dict()))
    out = _json(capsys, "viability", "--robot", str(tmp_path / "stick.yaml"), "--pose", "0.05", "--horizon", "2",
                "--torque-limit", "353.16", "--torque-limit-action", "saturate", "--viability-recovery", "1.5",
                "--viability-strategies", "lqr", "--side", "plus", "--controller", "pd")
    assert out["controller"] == "pd"
    criteria = Criteria(torque_limit=[353.16], torque_limit_action="saturate")
    want = bounds_of(Simulator(Model(stick), [0.05], "lqr", Settings(horizon=2.0), criteria, controller="pd"),
                     BoundSearch())
    assert out["bounds"]["strategies"]["lqr"]["p_plus"] == want.p_plus


def test_cli_commands_refuse_an_unknown_controller_in_one_line(capsys):
    for command in (["pose", "--y-com", "0.76"], ["map", "--pose", POSE, "--values", "0.9"],
                    ["basin", "--pose", POSE], ["animate", "--pose", POSE, "--push", "1"],
                    ["viability", "--pose", POSE]):
        assert main([*command, "--controller", "qpp"]) == 2
        err = capsys.readouterr().err
        assert "--controller: unknown controller 'qpp'" in err and "Traceback" not in err, err
