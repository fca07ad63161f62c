"""Studies from YAML: validation before any work, the runner (parallel, resumable, failures
recorded and retried, local processes or Dask), tables, manifests and `balance-opt plot`."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from balance_opt.batch import runner, tasks
from balance_opt.cli.main import main
from balance_opt.errors import ConfigError
from balance_opt.options import BoundSearch, Settings
from balance_opt.robot.model import Robot
from balance_opt.study.load import load_config
from balance_opt.study.planning import plan
from balance_opt.study.tables import read_csv
from balance_opt.study.run import run_config

TINY = """\
study: tiny
heights: [0.66, 0.86]
poses: [effort]
bounds: {strategies: [lqr, atr, utr], locked: [lqr, atr], tol: 0.05}
simulation: {horizon: 2.0}
optimiser: {starts: 4}
trajectories:
  - {pose: effort, heights: [0.76], strategies: [lqr, atr], pushes: [30], sample_every: 20}
  - {pose: effort, strategies: [atr], locked: true, push_from: {strategy: lqr}, samples: false}
figures: [fig4a, fig4d, fig5, fig7a, fig7b]
"""
RESULT_TABLES = ("poses", "bounds", "outcomes", "trajectories")
# a study big enough (20 bounds) that a run is still in its middle when it is interrupted
LONGER = """\
study: longer
heights: [0.66, 0.73, 0.8, 0.87]
poses: [effort]
bounds: {strategies: [lqr, atr, utr], locked: [lqr, atr], tol: 0.02}
simulation: {horizon: 3.0}
optimiser: {starts: 4}
"""


def write(tmp_path: Path, text: str, name: str = "study.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def tables_of(folder: Path) -> dict[str, str]:
    return {t: (folder / "tables" / f"{t}.csv").read_text() for t in RESULT_TABLES}


def quiet(msg: str) -> None:
    pass


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The tiny study run once, uninterrupted, in this process."""
    folder = tmp_path_factory.mktemp("reference")
    cfg = write(folder, TINY)
    manifest = run_config(load_config(cfg), out=folder / "out", workers=0, progress=False, log=quiet)
    return cfg, folder / "out", manifest


# ------------------------------------------------------------------ validation
def test_a_range_of_heights_and_pose_shorthands_are_expanded(tmp_path):
    cfg = write(tmp_path, "study: s\nheights: {start: 0.56, stop: 0.96, step: 0.05}\n"
                          "poses: [effort, robust-atr, {criterion: maximin, strategy: utr}]\n")
    study = load_config(cfg).studies[0]
    assert study.config.heights == [0.56, 0.61, 0.66, 0.71, 0.76, 0.81, 0.86, 0.91, 0.96]
    assert study.config.pose_labels == ["effort", "robust-atr", "maximin-utr"]
    kinds = [s.kind for s in plan(study)]
    assert kinds.count("pose") == 27 and kinds.count("bound") == 108  # defaults: lqr, atr, utr, mnp bounds


def test_an_unknown_key_is_named_with_the_file_and_the_allowed_keys(tmp_path):
    cfg = write(tmp_path, "study: s\nheights: [0.7]\nbounds: {tol: 0.01, tolerance: 0.1}\n")
    with pytest.raises(ConfigError) as err:
        load_config(cfg)
    msg = str(err.value)
    assert str(cfg) in msg and "bounds.tolerance: unknown key" in msg
    assert "allowed keys here: strategies, locked, tol, check" in msg


@pytest.mark.parametrize("text, expected", [
    ("heights: [0.7, '0.8']", "heights[1]: must be a number (got '0.8')"),
    ("heights: [0.7]\nbounds: {tol: -1}", "bounds.tol: must be > 0, got -1"),
    ("heights: [0.7]\nbounds: {strategies: [lqr, pid]}", "bounds.strategies[1]: unknown strategy 'pid'; choose one of lqr, atr, utr, mnp"),
    ("heights: [0.7]\nposes: [robust]", "poses[0]: 'robust' is not a pose criterion"),
    ("heights: [0.7]\nposes: [{criterion: effort, strategy: atr}]", "takes no strategy"),
    ("heights: [0.7]\nsimulation: {horizon: 1.0005}", "must be a whole number of steps"),
    ("heights: [0.7]\noptimiser: {starts: 0}", "optimiser.starts: must be a whole number >= 1"),
    ("heights: [0.7]\ncriteria: {success: sometimes}", "criteria.success: must be one of 'final' or 'window'"),
    ("heights: [0.7]\ncriteria: {cop_in_rot: [lqr, mpc]}", "criteria: cop_in_rot: unknown strategy 'mpc'; choose one of"),
    ("heights: [0.7]\ncriteria: {success: window, window: 5.0}", "settling window (5 s) must be shorter than the horizon (4 s)"),
    ("heights: [1.5]", "heights[0]: no pose of robot 'atlas' has its CoM at 1.5 m"),
    ("heights: [0.7]\nfigures: [fig4e]", "figures: fig4e needs the pose criterion 'robust-atr'"),
    ("heights: [0.7]\nfigures: [fig9]", "figures[0]: must be one of"),
    ("heights: [0.7]\ntrajectories: [{pose: effort, push_from: {strategy: lqr, locked: true}}]",
     "add lqr to bounds.locked"),
    ("heights: [0.7]\ntrajectories: [{pose: effort}]", "give exactly one of 'pushes'"),
    ("heights: [0.7]\nrobot: nowhere.yaml", "robot: 'nowhere.yaml' is neither a robot name (atlas, g1"),
])
def test_wrong_types_and_impossible_values_are_refused(tmp_path, text, expected):
    cfg = write(tmp_path, "study: s\n" + text + "\n")
    with pytest.raises(ConfigError, match=None) as err:
        load_config(cfg)
    assert expected in str(err.value)
    assert str(err.value).startswith(str(cfg))


def test_every_problem_of_a_file_is_reported_at_once(tmp_path):
    cfg = write(tmp_path, "study: s\nheights: [0.7]\nbogus: 1\nbounds: {tol: 0}\noptimiser: {seed: -1}\n")
    msg = str(pytest.raises(ConfigError, load_config, cfg).value)
    assert "3 problems" in msg and "bogus" in msg and "bounds.tol" in msg and "optimiser.seed" in msg


def test_a_suite_validates_every_member_before_any_work_starts(tmp_path):
    write(tmp_path, TINY, "good.yaml")
    write(tmp_path, "study: bad\nheights: [0.7]\nposes: [effort, effort]\n", "bad.yaml")
    suite = write(tmp_path, "suite: s\nstudies: [good.yaml, bad.yaml, missing.yaml]\nout: out/never-written-s\n",
                  "suite.yaml")
    assert main(["study", str(suite)]) == 2
    assert not Path("out/never-written-s").exists()
    msg = str(pytest.raises(ConfigError, load_config, suite).value)
    assert "studies[1]: " in msg and "lists a pose criterion twice" in msg and "missing.yaml: no such study file" in msg


def test_the_cli_prints_config_errors_and_exits_2(tmp_path, capsys):
    cfg = write(tmp_path, "study: s\nheights: [0.7]\nstrategy: lqr\n")
    assert main(["study", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"balance-opt study: error: {cfg}: strategy: unknown key")


def test_the_shipped_studies_are_valid():
    root = Path(__file__).resolve().parents[1] / "studies"
    for name in ("quick", "fig4", "fig5", "fig6", "fig7", "paper", "viability"):
        cfg = load_config(root / f"{name}.yaml")
        assert cfg.studies
    paper = load_config(root / "paper.yaml")
    assert [s.name for s in paper.studies] == ["fig4", "fig5", "fig6", "fig7", "maps"]
    figures = {f for s in paper.studies for f in s.config.figures}
    assert figures == {"fig4a", "fig4b", "fig4c", "fig4d", "fig4e", "fig4f", "fig5", "fig6", "fig7a", "fig7b"}


# ------------------------------------------------------------------ the store
def _bound(**change) -> tasks.BoundTask:
    base = dict(robot=Robot.builtin("atlas").to_dict(), q=(0.1, 0.2, 0.3), strategy="atr",
                settings={"horizon": 1.0}, criteria={"fall_angle": 1.5}, search={"tol": 0.01})
    return tasks.BoundTask(**(base | change))


def test_a_task_key_hashes_its_canonical_inputs_and_the_toolkit_version(monkeypatch):
    a = _bound().key()
    assert a == _bound(q=[0.1, 0.2, 0.3], settings={"horizon": 1.0}).key()  # a list or a tuple: the same inputs
    # an option set or its mapping, a default given or left out: one canonical form, one key
    assert a == _bound(settings=Settings(horizon=1.0, dt=1e-3), search=BoundSearch()).key()
    assert a == _bound(robot=Robot.builtin("atlas"), strategy="ATR".lower()).key()
    assert a != _bound(search={"tol": 0.02}).key()
    assert a != tasks.TrajectoryTask(**{k: getattr(_bound(), k) for k in ("robot", "q", "strategy", "settings",
                                                                         "criteria")}).key()
    monkeypatch.setattr(tasks, "__version__", "99.0")
    assert a != _bound().key()


def test_a_task_key_changes_with_the_code_fingerprint(monkeypatch):
    a = _bound().key()
    monkeypatch.setattr(tasks, "code_fingerprint", lambda: "0123456789abcdef")
    assert _bound().key() != a


def test_the_code_fingerprint_covers_every_module_the_tasks_import_and_no_other(tmp_path):
    import shutil

    package = Path(tasks.__file__).resolve().parents[1]
    copy = tmp_path / "balance_opt"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    modules = tasks.package_modules(package=copy)
    for name in ("batch.runner", "batch.tasks", "batch.store", "_util.executors", "bounds.search", "bounds.fast",
                 "poses.optimise", "poses.robust", "sim.simulator", "sim.rollout", "analysis.maps"):
        assert name in modules
    assert not any(m.startswith(("report", "cli", "study")) for m in modules)
    before = tasks.code_fingerprint(copy)
    assert before == tasks.code_fingerprint(package)
    for name, changed in (("batch/runner.py", True), ("sim/rollout.py", True), ("report/figures.py", False)):
        path = copy / name
        original = path.read_text()
        path.write_text(original + "\n# edited\n")
        tasks._fingerprint.cache_clear()
        assert (tasks.code_fingerprint(copy) != before) is changed, name
        path.write_text(original)
        tasks._fingerprint.cache_clear()


def test_the_store_writes_each_record_atomically(tmp_path):
    store = runner.TaskStore(tmp_path)
    result = {"p_plus": 1.5, "p_minus": -2.0, "smaller": 1.5, "J": 0.25, "tol": 0.01, "simulations": 9,
              "monotone": True, "notes": []}
    record = {"kind": "bound", "key": "abc", "status": "ok", "result": result}
    path = store.put(record)
    assert path == tmp_path / "bound" / "abc.json"
    stored = store.get("bound", "abc")
    assert stored == record | {"checksum": runner.checksum(record)}
    assert [p.name for p in path.parent.iterdir()] == ["abc.json"]  # no temporary file left
    path.write_text('{"kind": "bound", "key": "ab')  # a torn write (impossible with os.replace)
    assert store.get("bound", "abc") is None


# ----------------------------------------------------------------- the runner
@pytest.mark.slow
def test_a_study_runs_end_to_end_and_a_rerun_reuses_every_task(reference, tmp_path):
    cfg, out, manifest = reference
    for t in ("poses", "bounds", "outcomes", "trajectories", "tasks"):
        assert (out / "tables" / f"{t}.csv").exists()
    poses = read_csv(out / "tables" / "poses.csv")
    assert [p["y_target"] for p in poses] == [0.66, 0.86, 0.76]
    assert all(p["task_status"] == "ok" and abs(p["y_com"] - p["y_target"]) < 1e-8 for p in poses)
    bounds = read_csv(out / "tables" / "bounds.csv")
    assert len(bounds) == 2 * 5  # 2 heights x (3 unlocked + 2 locked)
    assert all(b["p_plus"] > 0 > b["p_minus"] for b in bounds)
    for key in ("config", "versions", "git", "timings", "machine", "code_fingerprint", "robot"):
        assert key in manifest
    assert manifest["config"]["bounds"]["tol"] == 0.05 and manifest["versions"]["balance_opt"]
    assert set(manifest["timings"]["by_kind"]) == {"pose", "bound", "trajectory"}
    for fig in ("fig4a", "fig4d", "fig5_p30", "fig7a", "fig7b"):
        assert (out / "figures" / f"{fig}.pdf").exists() and (out / "figures" / f"{fig}.png").exists()
    before = tables_of(out)
    again = run_config(load_config(cfg), out=out, workers=0, progress=False, log=quiet, figures=False)
    kinds = again["timings"]["by_kind"]
    assert all(k["computed"] == 0 and k["cached"] == k["distinct"] == k["tasks"] for k in kinds.values())
    assert tables_of(out) == before


@pytest.mark.slow
def test_a_failed_task_is_recorded_does_not_stop_the_study_and_is_retried(tmp_path, monkeypatch, capsys):
    cfg = write(tmp_path, TINY.replace("figures: [fig4a, fig4d, fig5, fig7a, fig7b]", "figures: [fig4d]"))
    real_bound, real_pose = tasks.BoundTask.run, tasks.PoseTask.run

    def flaky_bound(task):
        if task.strategy == "utr":
            raise RuntimeError("IPOPT said no")
        return real_bound(task)

    def flaky_pose(task):
        if task.y_com == 0.86:
            raise RuntimeError("Infeasible_Problem_Detected")
        return real_pose(task)

    monkeypatch.setattr(tasks.BoundTask, "run", flaky_bound)
    monkeypatch.setattr(tasks.PoseTask, "run", flaky_pose)
    out = tmp_path / "out"
    manifest = run_config(load_config(cfg), out=out, workers=0, progress=False, log=print)
    printed = capsys.readouterr().out
    assert "RuntimeError: IPOPT said no" in printed and "retried on the next run" in printed
    bounds = read_csv(out / "tables" / "bounds.csv")
    by = {(b["y_target"], b["strategy"], b["locked"]): b for b in bounds}
    assert by[(0.66, "utr", False)]["task_status"] == "failed"
    assert by[(0.66, "utr", False)]["task_reason"] == "RuntimeError: IPOPT said no"
    assert by[(0.66, "atr", False)]["task_status"] == "ok"
    assert by[(0.86, "lqr", False)]["task_status"] == "blocked"  # its pose failed
    assert "needs pose:effort@0.8600, which failed" in by[(0.86, "lqr", False)]["task_reason"]
    assert {f["status"] for f in manifest["failures"]} == {"failed", "blocked"}
    assert (out / "figures" / "fig4d.pdf").exists()  # drawn from what finished

    monkeypatch.setattr(tasks.BoundTask, "run", real_bound)
    monkeypatch.setattr(tasks.PoseTask, "run", real_pose)
    manifest = run_config(load_config(cfg), out=out, workers=0, progress=False, log=quiet)
    assert manifest["failures"] == []
    kinds = manifest["timings"]["by_kind"]
    assert kinds["pose"]["cached"] == 2 and kinds["pose"]["computed"] == 1  # only the failed pose ran again
    assert all(b["task_status"] == "ok" for b in read_csv(out / "tables" / "bounds.csv"))


def _study_cmd(cfg: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "balance_opt", "study", str(cfg), "--out", str(out), "--no-figures", *extra]


def _as_in_a_terminal() -> None:
    # A shell without job control starts background commands with SIGINT ignored, and children inherit
    # that (so would the runner, which then never sees the Ctrl-C): give it the default, as a terminal does.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for(predicate, timeout: float, proc: subprocess.Popen | None = None) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        if proc is not None and proc.poll() is not None:
            return predicate()
        time.sleep(0.02)
    return False


@pytest.fixture(scope="module")
def longer(tmp_path_factory):
    folder = tmp_path_factory.mktemp("longer")
    cfg = write(folder, LONGER)
    run_config(load_config(cfg), out=folder / "out", workers=0, progress=False, log=quiet)
    return cfg, folder / "out"


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "kill"])
@pytest.mark.slow
def test_a_run_killed_half_way_resumes_to_identical_tables(longer, tmp_path, how):
    cfg, ref_out = longer
    out = tmp_path / "out"
    total_bounds = len(read_csv(ref_out / "tables" / "bounds.csv"))
    proc = subprocess.Popen(_study_cmd(cfg, out, "--workers", "2"), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, preexec_fn=_as_in_a_terminal)
    try:
        stored = lambda: len(list((out / "tasks" / "bound").glob("*.json"))) if (out / "tasks").exists() else 0  # noqa
        assert _wait_for(lambda: stored() >= 2, 60, proc), "no task finished"
        if how == signal.SIGKILL:
            os.killpg(proc.pid, signal.SIGKILL)  # the runner and its workers, as a crash would
        else:
            os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C at a terminal goes to the whole group
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert not (out / "manifest.json").exists(), "the run finished before it was interrupted"
    done_before = stored()
    assert 2 <= done_before < total_bounds
    if how == signal.SIGINT:
        assert proc.returncode == 130
        assert "Run the same command again to resume" in err
    resumed = subprocess.run(_study_cmd(cfg, out, "--workers", "2"), capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    assert tables_of(out) == tables_of(ref_out)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["timings"]["by_kind"]["bound"]["cached"] >= done_before


@pytest.mark.slow
def test_a_killed_worker_process_does_not_lose_the_study(reference, tmp_path):
    cfg, ref_out, _ = reference
    out = tmp_path / "out"
    proc = subprocess.Popen(_study_cmd(cfg, out, "--workers", "2"), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        def workers():
            found = []
            for pid in os.listdir("/proc"):
                try:
                    stat = Path(f"/proc/{pid}/stat").read_text()
                    cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
                except OSError:
                    continue
                if int(stat.rsplit(")", 1)[1].split()[1]) == proc.pid and b"spawn_main" in cmd:
                    found.append(int(pid))
            return found

        assert _wait_for(lambda: (out / "tasks").exists() and len(workers()) == 2, 60, proc)
        os.kill(workers()[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, err
    assert "a worker process died; restarted 2 local processes" in err
    assert tables_of(out) == tables_of(ref_out)


@pytest.mark.slow
def test_the_same_tasks_run_on_a_dask_cluster(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    cfg, ref_out, _ = reference
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        rc = main(["study", str(cfg), "--out", str(out), "--scheduler", cluster.scheduler_address, "--no-progress"])
    assert rc == 0
    assert tables_of(out) == tables_of(ref_out)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["timings"]["scheduler"].startswith("dask ")


@pytest.mark.slow
def test_plot_redraws_every_figure_from_the_tables_alone(reference, tmp_path):
    import shutil

    cfg, ref_out, manifest = reference
    out = tmp_path / "copy"
    shutil.copytree(ref_out, out, ignore=shutil.ignore_patterns("tasks", "figures"))
    assert main(["plot", str(out)]) == 0
    drawn = sorted(p.name for p in (out / "figures").iterdir())
    assert drawn == sorted(Path(f).name for f in manifest["figures"])
    assert main(["plot", str(tmp_path / "nothing")]) == 2


def test_a_robust_pose_with_a_scan_reports_its_certificate_and_beats_or_matches_it(tmp_path):
    """optimiser.scan reaches the pose search: poses.csv holds the scan's best bounds, and the
    returned pose's min(p+, -p-) is at least the scan's (maximin: larger is better)."""
    cfg = tmp_path / "s.yaml"
    cfg.write_text("study: s\nheights: [0.76]\nposes: [maximin-lqr]\nbounds: {strategies: [lqr], tol: 0.05, check: false}\n"
                   "simulation: {horizon: 1.0}\noptimiser: {starts: 2, refine: 1, opt_tol: 0.01, max_iter: 3, scan: 12}\n")
    run_config(load_config(cfg), out=tmp_path / "out", workers=0, log=lambda *a, **k: None)
    (row,) = read_csv(tmp_path / "out" / "tables" / "poses.csv")
    assert row["task_status"] == "ok" and row["scan_poses"] > 0
    scan_smaller = min(row["scan_p_plus"], -row["scan_p_minus"])
    assert min(row["opt_p_plus"], -row["opt_p_minus"]) >= scan_smaller - 1e-12


def test_a_rerun_with_every_task_reused_keeps_unchanged_figures_and_redraws_missing_ones(tmp_path):
    cfg = write(tmp_path, "study: s\nheights: [0.76]\nposes: [effort]\nbounds: {strategies: [lqr], tol: 0.05, "
                          "check: false}\nsimulation: {horizon: 1.0}\noptimiser: {starts: 1}\nfigures: [fig4a, fig4d]\n")
    out = tmp_path / "out"
    run_config(load_config(cfg), out=out, workers=0, log=lambda *a: None)
    pdf = out / "figures" / "fig4d.pdf"
    first = pdf.stat().st_mtime_ns
    log: list[str] = []
    run_config(load_config(cfg), out=out, workers=0, log=log.append)
    assert any("figures of s unchanged" in line for line in log) and pdf.stat().st_mtime_ns == first
    pdf.unlink()
    log.clear()
    run_config(load_config(cfg), out=out, workers=0, log=log.append)
    assert pdf.exists() and not any("unchanged" in line for line in log)


@pytest.mark.slow
def test_push_from_takes_the_side_and_fraction_of_the_bound_it_names(tmp_path):
    """push_from.side: minus pushes toward the heel with fraction x p- (negative); plus with p+. A push
    inside the bound is survived (the bisection's own verdict), and the table names where it came from."""
    cfg = write(tmp_path, "study: s\nheights: [0.76]\nposes: [effort]\nbounds: {strategies: [lqr], tol: 0.05, "
                          "check: false}\nsimulation: {horizon: 1.0}\noptimiser: {starts: 1}\ntrajectories:\n"
                          "  - {pose: effort, strategies: [lqr], push_from: {strategy: lqr, side: minus, "
                          "fraction: 0.5}, samples: false}\n"
                          "  - {pose: effort, strategies: [lqr], push_from: {strategy: lqr, side: plus}, "
                          "samples: false}\n")
    out = tmp_path / "out"
    run_config(load_config(cfg), out=out, workers=0, progress=False, log=quiet)
    (bound,) = read_csv(out / "tables" / "bounds.csv")
    by_from = {o["push_from"]: o for o in read_csv(out / "tables" / "outcomes.csv")}
    minus, plus = by_from["0.5 x unlocked LQR bound p-"], by_from["unlocked LQR bound p+"]
    assert bound["p_minus"] < 0 < bound["p_plus"]
    assert minus["push"] == 0.5 * bound["p_minus"] and minus["survived"] is True
    assert plus["push"] == bound["p_plus"] and plus["survived"] is True


def test_a_store_of_an_older_record_format_is_named_once_and_not_reused(tmp_path):
    old = tmp_path / "tasks"
    (old / "bound").mkdir(parents=True)
    (old / "bound" / "0123.json").write_text('{"format": 2, "kind": "bound", "key": "0123"}')
    said: list[str] = []
    runner.run([], runner.TaskStore(old), workers=0, progress=False, log=said.append)
    assert len(said) == 1 and "older format" in said[0] and "computed again" in said[0] and str(old) in said[0]
    said.clear()
    runner.run([], runner.TaskStore(old), workers=0, progress=False, log=said.append)
    assert said == []  # marked with the current format


def test_tables_are_read_by_their_declared_column_types_never_guessed(tmp_path):
    from balance_opt.report.columns import BOUNDS, TASKS

    header = TASKS.header(3)
    assert header == ["id", "kind", "class", "key", "status", "cached", "seconds", "reason"]
    path = tmp_path / "tasks.csv"
    path.write_text(",".join(header) + "\nbound:x,bound,bound,1e3,ok,false,2,12\n")
    (row,) = read_csv(path)
    assert row == {"id": "bound:x", "kind": "bound", "class": "bound", "key": "1e3", "status": "ok", "cached": False,
                   "seconds": 2.0, "reason": "12"}  # a key or reason that looks like a number stays text
    assert BOUNDS.header(2)[:4] == ["pose", "y_target", "x_com", "y_com"]
    path.write_text(",".join(header + ["colour"]) + "\n" + "a," * len(header) + "red\n")
    with pytest.raises(ConfigError, match=r"tasks.csv: table tasks: column 'colour' is not declared"):
        read_csv(path)
    path.write_text(",".join(header) + "\nbound:x,bound,bound,k,ok,maybe,2,\n")
    with pytest.raises(ConfigError, match=r"row 1 does not fit the declared columns of table tasks"):
        read_csv(path)
