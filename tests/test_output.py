"""What the command line writes to stderr: one line per message and per warning, --quiet and --verbose,
and a compiled library built once however many processes need it at the same time."""

from __future__ import annotations

import logging
import multiprocessing
import shutil
import warnings

import pytest

from balance_opt.cli import output
from balance_opt.cli.main import build_parser, main

needs_cc = pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler")


@pytest.fixture(autouse=True)
def _default_output():
    yield
    output.configure(0)


def test_a_warning_is_one_line_naming_its_key(capsys):
    output.configure(0)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.warn("simulation.dt: 0.02 s is coarse;\n  the bounds may be off", UserWarning)
    err = capsys.readouterr().err
    assert err == "balance-opt: warning: simulation.dt: 0.02 s is coarse; the bounds may be off\n"


@pytest.mark.parametrize("flags, shown", [([], {"info", "warning"}), (["-q"], {"warning"}),
                                          (["--verbose"], {"debug", "info", "warning"})])
def test_quiet_and_verbose_choose_what_is_shown(capsys, flags, shown):
    args = build_parser().parse_args([*flags, "strategies"])
    output.configure(output.verbosity_of(args))
    log = logging.getLogger("balance_opt.study.run")
    log.debug("debug")
    log.info("info")
    log.warning("warning")
    lines = capsys.readouterr().err.splitlines()
    assert {ln.rsplit(" ", 1)[-1] for ln in lines} == shown
    assert all(ln.startswith("balance-opt: ") for ln in lines)


def test_the_flags_work_before_and_after_the_command_and_on_nested_commands():
    parser = build_parser()
    assert parser.parse_args(["-q", "study", "x.yaml"]).verbosity == -1
    assert parser.parse_args(["study", "x.yaml", "-v"]).verbosity == 1
    assert parser.parse_args(["study", "x.yaml"]).verbosity == 0
    nested = ["robot", "from-urdf", "a.urdf", "--joint", "j", "-o", "b.yaml", "--quiet"]
    assert parser.parse_args(nested).verbosity == -1
    with pytest.raises(SystemExit):
        parser.parse_args(["study", "x.yaml", "-q", "-v"])  # one or the other


@pytest.mark.slow
def test_quiet_silences_a_command_but_not_its_result(capsys):
    assert main(["-q", "pose", "--y-com", "0.76", "--starts", "1"]) == 0
    quiet = capsys.readouterr()
    assert main(["pose", "--y-com", "0.76", "--starts", "1"]) == 0
    loud = capsys.readouterr()
    assert quiet.err == "" and "start 1/1" in loud.err
    assert quiet.out == loud.out and "0.76" in quiet.out


def _compile_in_a_new_process(cache: str, barrier) -> tuple[int, float]:
    import os

    os.environ["BALANCE_OPT_CACHE"] = cache
    os.environ["BALANCE_OPT_COMPILE"] = "1"
    import casadi as ca

    from balance_opt.dynamics.compiled import compile_functions, compiles

    x = ca.SX.sym("x", 3)
    f = ca.Function("lock_probe", [x], [ca.sin(x) * ca.sum1(x)])
    barrier.wait()  # both ask for the library at the same moment
    fn = compile_functions("lock_probe", [f])["lock_probe"]
    return len(compiles()), float(fn([0.1, 0.2, 0.3])[0])


@needs_cc
def test_two_processes_needing_one_library_compile_it_once(tmp_path):
    import math

    ctx = multiprocessing.get_context("spawn")
    with ctx.Manager() as manager:
        barrier = manager.Barrier(2)
        with ctx.Pool(2) as pool:
            got = pool.starmap(_compile_in_a_new_process, [(str(tmp_path), barrier)] * 2)
    assert sorted(c for c, _ in got) == [0, 1]  # one built it, the other loaded what it wrote
    for _, value in got:
        assert value == pytest.approx(math.sin(0.1) * 0.6, rel=1e-12)
    assert len(list(tmp_path.glob("lock_probe_*.so"))) == 1


def test_the_summary_of_a_batch_counts_its_libraries():
    from balance_opt.dynamics.compiled import Compiled, compile_summary

    assert compile_summary([]) is None
    line = compile_summary([Compiled("a", 1.25, 0.1), Compiled("b", 2.0, 0.2)], workers=2)
    assert line is not None and line.startswith("compiled 2 simulation libraries to C in 2 processes (3.2 s")
    assert "\n" not in line


def test_every_command_that_gives_results_prints_them_as_json_on_request():
    from balance_opt.cli.main import _commands

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    leaves = _commands(sub)
    assert len(leaves) >= 12
    missing = [p.prog for p in leaves if "--json" not in p._option_string_actions]
    assert missing == []


def test_study_check_and_report_check_as_json(capsys):
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    assert main(["study", str(root / "studies" / "quick.yaml"), "--check", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["valid"] is True and got["name"] == "quick"
    assert got["tasks"] == sum(got["by_kind"].values()) and got["by_kind"]["bound"] > 0


def test_a_pose_result_reads_as_one_line():
    from balance_opt import Model, Robot, optimise_pose

    res = optimise_pose(Model(Robot.atlas()), 0.76)
    text = repr(res)
    assert "np.float64" not in text and "\n" not in text and "y_com = 0.7600 m" in text
    assert f"{res.q[0]:.4f}" in text and "N^2 m^2" in text


def test_strategies_print_plain_text_in_aligned_columns(capsys):
    assert main(["strategies"]) == 0
    out = capsys.readouterr().out
    assert "``" not in out and ":class:" not in out and "alpha * tau_d" in out
    rows = [ln for ln in out.splitlines() if ln.startswith("  ") and not ln.startswith("   ")]
    starts = {ln.index(ln.split()[1], len(ln.split()[0]) + 2) for ln in rows}
    assert len(rows) >= 4 and len(starts) == 1  # every description starts in the same column


@pytest.mark.slow
def test_a_long_strategy_name_keeps_the_bounds_table_aligned(capsys, tmp_path):
    from pathlib import Path

    # a strategy of its own name (the registry is per process: a name another test registers is not reused)
    guide = Path(__file__).resolve().parents[1] / "docs" / "guide" / "strategies.md"
    source = next(b for b in guide.read_text().split("```python\n") if b.startswith("# my_strategy.py"))
    source = source.split("```")[0].replace('name = "ankle_hip"', 'name = "a_long_strategy_name"')
    user = tmp_path / "long_name.py"
    user.write_text(source)
    assert main(["bounds", "--pose", "0.3546,1.2473,1.6096", "--strategy", f"lqr,{user}:AnkleHip", "--tol", "0.5",
                 "--horizon", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    cols = [ln.index("p+ =") for ln in lines if ln.split()[:1] in (["LQR"], ["A_LONG_STRATEGY_NAME"])]
    assert len(cols) == 2 and len(set(cols)) == 1


def test_a_basin_slice_reports_progress_and_its_batches_change_nothing():
    import numpy as np

    from balance_opt import Model, Robot
    from balance_opt.analysis.maps import basin_slice
    from balance_opt.options import Settings

    model = Model(Robot.atlas())
    q = np.array([0.3546, 1.2473, 1.6096])
    angles, rates = np.linspace(-0.1, 0.1, 25), np.linspace(-0.8, 0.8, 17)
    seen: list[tuple[int, int]] = []
    done = basin_slice(model, q, "atr", angles=angles, rates=rates, settings=Settings(horizon=1.0),
                       progress=lambda k, total: seen.append((k, total)))
    assert sum(k for k, _ in seen) == angles.size * rates.size and {t for _, t in seen} == {angles.size * rates.size}
    assert len(seen) == 2  # 425 states: two batches
    # the same states one at a time: every outcome the same (batches are columns simulated on their own)
    one = basin_slice(model, q, "atr", angles=angles[::6], rates=rates[::4], settings=Settings(horizon=1.0))
    np.testing.assert_array_equal(one.reasons, done.reasons[::4, ::6])
    assert 0 < (done.reasons == 0).mean() < 1  # the slice holds both outcomes


def test_a_study_warning_is_one_line_naming_its_key(capsys, tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text("study: s\nheights: [0.76]\nposes: [effort]\nsimulation: {horizon: 0.5, dt: 0.01}\nfigures: []\n")
    assert main(["study", str(cfg), "--check"]) == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("balance-opt: warning: simulation.dt: dt = 0.01 s exceeds"), err


def test_json_into_a_closed_pipe_ends_quietly():
    import subprocess
    import sys

    # stdout a pipe whose reader is gone (balance-opt ... --json | head, head done): the write fails
    code = ("import os, sys\nr, w = os.pipe()\nos.close(r)\nos.dup2(w, 1)\n"
            "from balance_opt.cli.main import main\nsys.exit(main(['strategies', '--json']))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and res.stderr == "", res.stderr


def test_simulate_reports_a_failed_run_up_to_its_failure(capsys):
    import json

    import numpy as np
    from scipy.integrate import trapezoid

    from balance_opt import Model, Robot, Simulator

    pose = "0.3546,1.2473,1.6096"
    assert main(["simulate", "--pose", pose, "--push", "45", "--strategy", "atr", "--json"]) == 0
    failed = json.loads(capsys.readouterr().out)
    assert not failed["survived"] and failed["reason"] == "lift_off"
    sim = Simulator(Model(Robot.atlas()), np.array([float(v) for v in pose.split(",")]), "atr")
    traj = sim.trajectory(45.0)
    before = traj.t <= failed["t_fail"] + 1e-12
    np.testing.assert_allclose(failed["peak_tau"], np.abs(traj.tau[before]).max(axis=0), rtol=1e-12)
    assert max(failed["peak_tau"]) < max(traj.outcome.peak_tau) / 5  # not the blow-up after the lift-off
    assert failed["effort"] < traj.outcome.effort
    # the trapezoid rule over the samples against the rollout's own quadrature, on a survived run
    ok = sim.trajectory(20.0)
    assert ok.outcome.survived
    assert trapezoid(np.sum(ok.tau ** 2, axis=1), ok.t) == pytest.approx(ok.outcome.effort, rel=1e-3)
