"""Work limits and plausible ranges, refused before any work in one line that names the number and the
option to change: map cells, animation frames, filmstrip stills, workers, pose-search starts and scans,
pushes, joint angles, push directions, CoP tolerances; the same limits in ``balance-opt study --check``
(a study's checks are those of its run), with a torque limit below a planned pose's holding torque;
the notice before compiling a robot of many links; resume commands that keep the backend; a write
error that names its file."""

from __future__ import annotations

import errno
import math
import time
from pathlib import Path

import pytest
import yaml

from balance_opt._util.limits import MAX_FRAMES, MAX_MAP_CELLS, MAX_STARTS, max_workers, refusal
from balance_opt.cli.main import main

POSE = "0.3546,1.2473,1.6096"  # the least-effort pose of Atlas at y_CoM = 0.76 m
FAST = ("--horizon", "0.05")
STUDY = """study: s
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr]}
"""


def refused(capsys, *argv: str, within: float = 20.0) -> str:
    """Run ``balance-opt ARGV`` in this process: exit 2 within ``within`` s, one error line, no traceback;
    returns that line."""
    t0 = time.perf_counter()
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    seconds = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err, err
    errors = [line for line in err.splitlines() if "error:" in line]
    assert len(errors) == 1, err
    assert seconds < within, f"{seconds:.1f} s"
    return errors[0]


# ------------------------------------------------------------------ the command line
@pytest.mark.parametrize("argv, words", [
    (("animate", "--pose", POSE, "--push", "10", "--fps", "1e6", "--strategy", "lqr", *FAST), ["frames", "--fps",
                                                                                              "10,000"]),
    (("animate", "--pose", POSE, "--push", "10", "--fps", "0", "--strategy", "lqr", *FAST), ["--fps", "> 0"]),
    (("animate", "--pose", POSE, "--push", "10", "--filmstrip", "f.png", "--times", "0:1:0.001", "--strategy", "lqr",
      *FAST), ["stick figures", "--times"]),
    (("map", "--pose", POSE, "--values", "0.3:1.2:0.0001", "--pushes=-60:60:0.01", *FAST), ["map cells", "--values",
                                                                                           "1,000,000"]),
    (("map", "--pose", POSE, "--values", "0.5,0.6", "--pushes=-1e7,1", "--strategy", "lqr", *FAST), ["--pushes",
                                                                                                     "1e+06"]),
    (("map", "--pose", POSE, "--values", "0.5,0.6", "--pushes=-1,1", "--workers", "1000000", "--strategy", "lqr",
      *FAST), ["--workers", "1,000,000", "256"]),
    (("basin", "--pose", POSE, "--angles=-1:1:0.0001", "--rates=-1:1:0.001", *FAST), ["states", "--angles"]),
    (("basin", "--pose", POSE, "--angles=-1e300,1", "--strategy", "lqr", *FAST), ["--angles", "4 pi"]),
    (("pose", "--y-com", "0.76", "--starts", "1000000000"), ["--starts", "100,000"]),
    (("pose", "--y-com", "0.76", "--starts", "1e9"), ["--starts", "whole number"]),
    (("pose", "--y-com", "0.76", "--criterion", "maximin", "--scan", "1000000000"), ["--scan", "100,000"]),
    (("simulate", "--pose", POSE, "--push", "1e308", *FAST), ["--push", "1e+06"]),
    (("simulate", "--pose", "1e308,1,1", "--allow-infeasible", "--push", "1", *FAST), ["--pose", "4 pi"]),
    (("bounds", "--pose", "1e308,1,1", "--allow-infeasible", "--strategy", "lqr", *FAST), ["--pose", "4 pi"]),
    (("simulate", "--pose", POSE, "--push", "10", "--cop-tol", "-1", *FAST), ["--cop-tol", ">= 0"]),
    (("simulate", "--pose", POSE, "--push", "10", "--push-direction", "1e300", *FAST), ["--push-direction",
                                                                                        "2 pi"]),
    (("bounds", "--pose", POSE, "--p-max", "1e308", "--strategy", "lqr", *FAST), ["--p-max", "1e+06"]),
    (("simulate", "--pose", POSE, "--push", "10", "--horizon", "1e308"), ["--horizon", "is over 60 s", "seconds"]),
    (("simulate", "--pose", POSE, "--push", "10", "--horizon", "60", "--dt", "1e-6"), ["RK4 steps per push"]),
], ids=lambda v: "-".join(v[:1]) if isinstance(v, tuple) else None)
def test_the_command_line_refuses_unbounded_work_and_nonsense_up_front(capsys, tmp_path, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    line = refused(capsys, *argv)
    for w in words:
        assert w in line, line


def test_a_map_at_the_cell_limit_is_refused_before_its_setpoint_is_optimised(capsys):
    """The y_com axis optimises a pose per row: the size is refused before the first one."""
    line = refused(capsys, "map", "--axis", "y_com", "--values", "0.6:0.9:0.00001", "--pushes=-60:60:1", *FAST,
                   within=5.0)
    assert "map cells" in line


# ------------------------------------------------------------------ the Python API
def test_the_api_refuses_the_same_sizes_and_ranges(atlas, q_sse):
    import numpy as np

    from balance_opt.analysis.maps import basin_slice, survival_map
    from balance_opt.errors import AnimationError, MapError, UsageError
    from balance_opt.options import Criteria, PoseSearch, Push
    from balance_opt.report.animate import check_animation

    with pytest.raises(MapError, match="map cells"):
        survival_map(atlas, q_sse, "lqr", values=np.linspace(0.3, 1.2, 10_001), pushes=np.linspace(-60, 60, 1001))
    with pytest.raises(UsageError, match="workers"):
        survival_map(atlas, q_sse, "lqr", values=[0.5], pushes=[-1.0, 1.0], workers=10**6)
    with pytest.raises(MapError, match="basin slice"):
        basin_slice(atlas, q_sse, "lqr", angles=np.linspace(-1, 1, 2001), rates=np.linspace(-1, 1, 2001))
    with pytest.raises(AnimationError, match="frames"):
        check_animation(1e6, None, 4.0)
    check_animation(25.0, None, 4.0)
    for cls, kw, name in ((PoseSearch, {"starts": MAX_STARTS + 1}, "starts"), (PoseSearch, {"scan": 10**9}, "scan"),
                          (Criteria, {"cop_tol": -1e-3}, "cop_tol"), (Push, {"direction": 1e300}, "direction")):
        with pytest.raises(ValueError, match=name):
            cls(**kw)
    assert PoseSearch(starts=MAX_STARTS).starts == MAX_STARTS and Push(direction=-math.pi).direction == -math.pi


def test_limits_and_refusals_read_as_one_line():
    assert refusal(10, 10, "cells", "fewer") is None
    assert refusal(MAX_MAP_CELLS * 100, MAX_MAP_CELLS, "map cells", "fewer --values") == (
        "100,000,000 map cells; at most 1,000,000 are allowed (fewer --values)")
    assert refusal(1e300, MAX_FRAMES, "frames", "a smaller --fps").startswith("1e+300 frames")
    assert max_workers(2) == 8 and max_workers(1000) == 256 and max_workers(0) == 1


# ------------------------------------------------------------------ studies: --check applies them too
def check(capsys, tmp_path, text: str) -> str:
    cfg = tmp_path / "s.yaml"
    cfg.write_text(text)
    return refused(capsys, "study", str(cfg), "--check", within=60.0)


@pytest.mark.parametrize("extra, words", [
    ("optimiser: {starts: 1000000000}\n", ["optimiser.starts", "100,000"]),
    ("optimiser: {starts: 1, scan: 1000000000}\n", ["optimiser.scan", "100,000"]),
    ("maps: [{name: m, strategies: [lqr], values: {start: 0.1, stop: 1.0, step: 0.0001}, "
     "pushes: {start: -60, stop: 60, step: 0.01}}]\n", ["maps:", "map cells", "maps[0] (m)"]),
    ("animations: [{name: a, push: 10, fps: 1000000}]\n", ["animations[0].fps", "frames"]),
    ("animations: [{name: a, push: 10, filmstrip: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, "
     "1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2, 2.3, 2.4, 2.5, 2.6, 2.7, 2.8, 2.9, 3.0, 3.1, 3.2, 3.3, 3.4, 3.5, "
     "3.6, 3.7, 3.8, 3.9, 4.0, 0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95, 1.05]}]\n",
     ["animations[0].filmstrip", "stick figures"]),
    ("animations: [{name: a, push: 1.0e300}]\n", ["animations[0].push", "plausible"]),
    ("trajectories: [{pushes: [1.0e9]}]\n", ["trajectories[0].pushes", "plausible"]),
    ("trajectories: [{push_from: {strategy: lqr, fraction: 1.0e9}}]\n", ["trajectories[0].push_from.fraction"]),
    ("perturbation: {direction: 1.0e300}\n", ["perturbation.direction", "2 pi"]),
    ("criteria: {cop_tol: -1}\n", ["criteria.cop_tol", ">= 0"]),
    ("criteria: {torque_limit: [10, null]}\n", ["criteria.torque_limit", "3 joints"]),
    ("criteria: {torque_limit: [10, null, null]}\n", ["criteria.torque_limit[0] (joint 0, shanks)", "10 N m",
                                                      "y = 0.76 m"]),
    ("sweep: {criteria.torque_limit: [[10, null, null], [300, null, null]]}\n",
     ["sweep at criteria.torque_limit=[10,null,null]", "joint 0, shanks"]),
])
def test_study_check_refuses_what_a_run_would_refuse_in_one_line_naming_the_key(capsys, tmp_path, extra, words):
    line = check(capsys, tmp_path, STUDY + extra)
    for w in words:
        assert w in line, line


def test_a_torque_limit_that_holds_every_planned_pose_passes_the_check(capsys, tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY + "criteria: {torque_limit: [300, 300, 300]}\n")
    assert main(["study", str(cfg), "--check"]) == 0
    assert "valid study 's'" in capsys.readouterr().out


def test_a_study_run_refuses_too_many_workers_before_touching_its_folder(capsys, tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY)
    line = refused(capsys, "study", str(cfg), "--out", str(tmp_path / "out"), "--workers", "1000000", within=60.0)
    assert "--workers" in line and not (tmp_path / "out").exists()


# ------------------------------------------------------------------ robots of many links
def _chain(n: int) -> dict:
    links = [{"name": f"l{i}", "mass": 5.0, "inertia": 0.05, "length": 0.1, "com": 0.05, "sign": 1, "lower": -1.0,
              "upper": 1.0} for i in range(n)]
    return {"name": f"chain{n}", "gravity": 9.81, "foot": [-0.05, 0.2], "rot": [-0.04, 0.18], "links": links}


def test_a_robot_of_many_links_gets_a_notice_before_anything_compiles(capsys, tmp_path):
    from balance_opt.dynamics.model import compile_notice

    assert compile_notice(3) is None and compile_notice(12) is None
    assert "may take minutes" in (compile_notice(30) or "") and "30 links" in (compile_notice(30) or "")
    robot = tmp_path / "chain13.yaml"
    robot.write_text(yaml.safe_dump(_chain(13)))
    try:
        code = main(["simulate", "--robot", str(robot), "--pose", "0,0", "--push", "1"])  # refused after loading
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and "notice: robot 'chain13' has 13 links" in err and "may take minutes" in err, err
    assert "balance-opt: compiling" not in err, err  # said before any compilation (none happened here)


# ------------------------------------------------------------------ resuming and write errors
def test_the_resume_command_keeps_the_backend():
    from balance_opt.study.run import resume_command

    assert resume_command("s.yaml", "out") == "balance-opt study s.yaml --out out"
    assert resume_command("s.yaml", "out", workers=0) == "balance-opt study s.yaml --out out --workers 0"
    assert resume_command("a b.yaml", "out", scheduler="tcp://h:8786", figures=False) == (
        "balance-opt study 'a b.yaml' --out out --scheduler tcp://h:8786 --no-figures")


def test_a_write_error_without_a_file_name_names_the_file_it_was_writing(tmp_path, monkeypatch):
    """``File too large`` (past the file-size limit) is raised by a write on an open file, which names no
    file: the message used to end in ``(None)``."""
    from balance_opt.errors import StoreError
    from balance_opt.study import run
    from balance_opt.study.load import load_config

    def write_tables(folder, *args, **kwargs):
        path = Path(folder) / "tables" / "poses.csv"  # noqa: F841 - the file being written
        raise OSError(errno.EFBIG, "File too large")

    monkeypatch.setattr(run, "write_tables", write_tables)
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STUDY.replace("bounds: {strategies: [lqr]}", "bounds: {strategies: []}"))
    lines: list[str] = []
    with pytest.raises(StoreError) as info:
        run.run_config(load_config(cfg), out=tmp_path / "out", workers=0, progress=False, figures=False,
                       log=lines.append)
    message = info.value.summary()
    assert "File too large" in message and "poses.csv" in message and "None" not in message, message
    assert "--workers 0 --no-figures" in "\n".join(lines)
