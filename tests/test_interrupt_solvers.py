"""A Ctrl-C or SIGTERM ends every solver call at once (KeyboardInterrupt, exit 130), also where CasADi
swallows it inside IPOPT (it logs ``KeyboardInterruptException`` and reports the start as
``NonIpopt_Exception_Thrown``): nothing interrupted is returned, recorded as a failed start or stored.

Every NLP solver of the package is built by :func:`balance_opt.poses.problem.ipopt_solver`, whose calls
are guarded (:func:`balance_opt._util.interrupts.uninterrupted`); the command-line cases run the
console script as a user would and measure the time from the signal to the exit (marked slow: each
starts the toolkit in a subprocess)."""

from __future__ import annotations

import ast
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from balance_opt._util.interrupts import uninterrupted

PACKAGE = Path(__file__).resolve().parents[1] / "balance_opt"
EXIT_WITHIN = 2.0  # [s] from the signal to the exit of the process (most of it is the interpreter's teardown)
HONOURED_WITHIN = 1.0  # [s] from the signal to the "interrupted" line


def _default_sigint():  # a shell without job control starts background commands with SIGINT ignored
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _swallowing_solver(**inputs):
    """What CasADi's IPOPT interface does with an interrupt: its handler raises inside, the call catches
    it and returns a 'failed' solve."""
    try:
        os.kill(os.getpid(), signal.SIGINT)
    except BaseException:  # noqa: BLE001 - what a swallowing caller does
        pass
    return {"x": np.zeros(2), "f": 0.0}


class _Swallowing:
    """A stand-in for an nlpsol that swallows the interrupt and reports IPOPT's status for it."""

    def __call__(self, **inputs):
        return _swallowing_solver(**inputs)

    def stats(self):
        return {"return_status": "NonIpopt_Exception_Thrown", "iter_count": 0}


# ---------------------------------------------------------------- the guard, in process
def test_a_guarded_call_returns_its_value_without_an_interrupt():
    before = signal.getsignal(signal.SIGINT)
    assert uninterrupted(lambda a, b=0: a + b, 2, b=3) == 5
    assert signal.getsignal(signal.SIGINT) is before


def test_an_interrupt_the_call_swallowed_is_raised_and_its_result_dropped():
    with pytest.raises(KeyboardInterrupt):
        uninterrupted(_swallowing_solver, x0=[0.0, 0.0])


def test_a_multistart_ends_with_the_interrupt_instead_of_recording_a_failed_start():
    from balance_opt.poses.problem import IpoptSolver, multistart

    solver = IpoptSolver(_Swallowing())  # type: ignore[arg-type]
    seen = []
    with pytest.raises(KeyboardInterrupt):
        for s in multistart(solver, [np.zeros(2)] * 3, lambda q: True, lbx=-1, ubx=1, lbg=[], ubg=[]):
            seen.append(s)
    assert seen == []  # the interrupted start is neither returned nor recorded as NonIpopt_Exception_Thrown


def test_a_real_ipopt_solve_is_unchanged_by_the_guard():
    import casadi as ca

    from balance_opt.poses.problem import ipopt_solver, solver_status

    x = ca.SX.sym("x", 2)
    solver = ipopt_solver("toy", {"x": x, "f": ca.sumsqr(x - 1), "g": x[0] + x[1]})
    sol = solver(x0=[0, 0], lbx=-10, ubx=10, lbg=0, ubg=1)
    assert np.allclose(np.asarray(sol["x"]).ravel(), [0.5, 0.5], atol=1e-6)
    assert solver_status(solver)[0] == "Solve_Succeeded"


def test_every_nlp_solver_of_the_package_is_built_by_the_guarded_entry():
    """``nlpsol`` (and any other CasADi solver constructor) is called in ``ipopt_solver`` alone, but for the
    trust-region step's linear program (``conic`` in ``_lp_solver``), whose one call site is guarded too."""
    constructors = {"nlpsol", "qpsol", "conic", "rootfinder", "integrator"}
    found = []
    for path in PACKAGE.rglob("*.py"):
        tree = ast.parse(path.read_text(), str(path))
        functions = [f for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))]
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in constructors:
                around = [f for f in functions if f.lineno <= node.lineno <= (f.end_lineno or f.lineno)]
                inner = max(around, key=lambda f: f.lineno).name if around else "<module>"
                found.append((path.relative_to(PACKAGE).as_posix(), inner))
    assert found and set(found) == {("poses/problem.py", "ipopt_solver"), ("poses/manifold.py", "_lp_solver")}, found
    source = (PACKAGE / "poses" / "manifold.py").read_text()
    program = next(f for f in ast.walk(ast.parse(source)) if isinstance(f, ast.FunctionDef)
                   and f.name == "linear_program")
    calls = [n for n in ast.walk(program) if isinstance(n, ast.Call)]
    guarded = [n for n in calls if isinstance(n.func, ast.Name) and n.func.id == "uninterrupted"]
    assert guarded and all(isinstance(n.args[0], ast.Name) and n.args[0].id == "solver" for n in guarded)
    assert not [n for n in calls if isinstance(n.func, ast.Name) and n.func.id == "solver"]  # never unguarded


# ------------------------------------------------------------- the command line
def _command() -> list[str]:
    beside = Path(sys.executable).parent / "balance-opt"
    return [str(beside)] if beside.exists() else [sys.executable, "-m", "balance_opt"]


def _interrupt_after(cmd: list[str], marker: str, how: int, delay: float = 0.0, cwd=None):
    """Run ``cmd``, send ``how`` once ``marker`` appeared on stderr (and ``delay`` s more); returns
    (exit code, stdout, stderr, seconds from the signal to the "interrupted" line, to the exit)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_sigint, cwd=cwd)
    assert proc.stderr is not None
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if marker in line:
            break
    else:
        proc.wait()
        pytest.fail(f"{marker!r} never appeared: {''.join(lines)}")
    time.sleep(delay)
    assert proc.poll() is None, "the command finished before the interrupt; make it longer"
    sent = time.perf_counter()
    proc.send_signal(how)
    honoured = None
    for line in proc.stderr:
        lines.append(line)
        if "interrupted" in line and honoured is None:
            honoured = time.perf_counter() - sent
    out = proc.stdout.read() if proc.stdout else ""
    proc.wait(timeout=120)  # a guard against a hang, not the time limit
    return proc.returncode, out, "".join(lines), honoured, time.perf_counter() - sent


@pytest.mark.slow  # a subprocess: about 3 s of CPU
@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupted_least_effort_multistart_exits_130_at_once(how):
    """``pose --starts 3000`` (about 15 s of IPOPT solves), interrupted after its first starts: it used
    to record the interrupted start as NonIpopt_Exception_Thrown, run on and exit 0 with a pose."""
    code, out, err, honoured, seconds = _interrupt_after(
        [*_command(), "pose", "--y-com", "0.76", "--starts", "3000"], "start 3/3000", how)
    print(f"interrupt honoured after {honoured} s, exit after {seconds:.2f} s")
    assert code == 130, err
    assert out == "" and "NonIpopt_Exception_Thrown" not in err, err  # no pose printed, no start failed
    assert honoured is not None and honoured < HONOURED_WITHIN, err
    assert seconds < EXIT_WITHIN, f"{seconds:.2f} s"


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupted_robust_pose_exits_130_at_once(how):
    code, out, err, honoured, seconds = _interrupt_after(
        [*_command(), "pose", "--y-com", "0.76", "--criterion", "maximin", "--strategy", "lqr", "--starts", "4"],
        "starts: bounds", how, delay=0.2)
    print(f"interrupt honoured after {honoured} s, exit after {seconds:.2f} s")
    assert code == 130 and out == "", err
    assert honoured is not None and honoured < HONOURED_WITHIN, err
    assert seconds < EXIT_WITHIN + 1.0, f"{seconds:.2f} s"  # the simulator's modules take longer to unload


EFFORT = """study: effort
heights: [0.76]
poses: [effort]
bounds: {strategies: []}
optimiser: {starts: 3000}
"""


@pytest.mark.slow
def test_an_in_process_study_interrupted_during_an_effort_pose_stores_nothing_of_it(tmp_path):
    """``--workers 0``: the pose task runs in this process; an interrupt inside IPOPT used to end that start
    only, and the pose was stored as ok."""
    cfg = tmp_path / "effort.yaml"
    cfg.write_text(EFFORT)
    out = tmp_path / "out"
    code, _, err, honoured, seconds = _interrupt_after(
        [*_command(), "study", str(cfg), "--out", str(out), "--workers", "0", "--no-figures", "--no-progress"],
        "study effort:", signal.SIGINT, delay=1.0)
    print(f"interrupt honoured after {honoured} s, exit after {seconds:.2f} s")
    assert code == 130, err
    assert honoured is not None and honoured < HONOURED_WITHIN, err
    assert seconds < EXIT_WITHIN, f"{seconds:.2f} s"
    stored = [json.loads(p.read_text()) for p in (out / "tasks").rglob("*.json")] if (out / "tasks").exists() else []
    assert not [r for r in stored if r.get("kind") == "pose" and r.get("status") == "ok"], stored
    assert f"balance-opt study {cfg} --out {out} --workers 0 --no-figures" in err, err  # the resume line, as run
