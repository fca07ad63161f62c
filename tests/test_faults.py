"""Faults a careful user meets: bad numbers, hangs, damaged files, interruptions, paths.

Every bad input ends in a one-line error that names the option (or file and key) and what is
allowed, within seconds; the command-line cases run the console script as a user would."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
BAD = HERE / "bad_inputs"
POSE = "0.3546,1.2473,1.6096"  # the least-effort pose of Atlas at y_CoM = 0.76 m


def balance_opt(*args: str, timeout: float = 120, cwd=None, env=None) -> subprocess.CompletedProcess:
    """Run the installed console script (next to this interpreter, else ``python -m balance_opt``)."""
    beside = Path(sys.executable).parent / "balance-opt"
    cmd = [str(beside)] if beside.exists() else [sys.executable, "-m", "balance_opt"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env)


# ------------------------------------------------------------ the bad-input corpus
def _expectation(path: Path) -> tuple[str, str]:
    first = path.read_text().splitlines()[0]
    kind, _, text = first.removeprefix("# ").partition(": ")
    assert kind in ("expect", "expect-ok"), f"{path.name}: the first line must be '# expect: ...' or '# expect-ok: ...'"
    return kind, text.strip()


@pytest.mark.parametrize("case", sorted(BAD.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_bad_input_ends_in_a_clear_error_or_its_documented_result(case):
    """Each file of tests/bad_inputs says on its first line what it must produce: an error (exit 2,
    one message naming the file and the key) or a documented valid plan, within 30 s."""
    kind, text = _expectation(case)
    res = balance_opt("study", str(case), "--check")  # the helper's timeout guards against a hang
    assert "Traceback" not in res.stderr, res.stderr
    if kind == "expect":
        assert res.returncode == 2, (res.stdout, res.stderr)
        assert str(case) in res.stderr and text in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    else:
        assert res.returncode == 0, res.stderr
        assert text in res.stdout, res.stdout


def test_a_python_tag_in_a_study_file_runs_nothing(tmp_path):
    marker = Path("/tmp/balance_opt_tag_ran")
    marker.unlink(missing_ok=True)
    res = balance_opt("study", str(BAD / "yaml_python_tag.yaml"), "--check", timeout=600)
    assert res.returncode == 2 and not marker.exists()


# ------------------------------------------------------ non-finite and absurd numbers
@pytest.mark.parametrize("args, option", [
    (("bounds", "--pose", POSE, "--tol", "inf"), "--tol"),
    (("bounds", "--pose", POSE, "--tol", "nan"), "--tol"),
    (("simulate", "--pose", POSE, "--push", "nan"), "--push"),
    (("simulate", "--pose", POSE, "--push", "inf"), "--push"),
    (("simulate", "--pose", POSE, "--push=-inf"), "--push"),
    (("simulate", "--pose", POSE, "--push", "10", "--horizon", "inf"), "--horizon"),
    (("simulate", "--pose", POSE, "--push", "10", "--control-period", "inf"), "--control-period"),
    (("simulate", "--pose", POSE, "--push", "10", "--dt", "inf"), "--dt"),
    (("simulate", "--pose", "0.3,nan,1.6", "--push", "10"), "--pose"),
    (("pose", "--y-com", "nan"), "--y-com"),
])
def test_the_command_line_refuses_non_finite_numbers_by_name(args, option):
    res = balance_opt(*args, timeout=600)
    assert res.returncode == 2, res.stdout
    assert option in res.stderr and ("finite" in res.stderr or "radians" in res.stderr), res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize("args, words", [
    (("bounds", "--pose", POSE, "--strategy", "lqr", "--tol", "1e-20"), "double precision"),
    (("simulate", "--pose", POSE, "--push", "10", "--horizon", "60", "--dt", "1e-6"), "RK4 steps per push"),
    (("simulate", "--pose", POSE, "--push", "10", "--horizon", "1e6"), "is over 60 s; it is in seconds"),
    (("simulate", "--robot", "/", "--pose", POSE, "--push", "10"), "is a folder"),
])
def test_the_command_line_refuses_hopeless_numbers_and_paths_up_front(args, words):
    res = balance_opt(*args, timeout=600)
    assert res.returncode == 2 and words in res.stderr and "Traceback" not in res.stderr, res.stderr


def test_the_api_refuses_non_finite_settings_criteria_pushes_and_bound_inputs(q_sse):
    from balance_opt.bounds.search import perturbation_bounds
    from balance_opt.dynamics.model import Model
    from balance_opt.robot.model import Robot
    from balance_opt.options import Criteria, Settings
    from balance_opt.sim.simulator import simulate

    for kw in ({"dt": math.inf}, {"horizon": math.nan}, {"control_period": math.inf}, {"horizon": 1e6}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            Settings(**kw)
    for name in ("fall_angle", "q_tol", "dq_tol", "window"):
        with pytest.raises(ValueError, match=name):
            Criteria(**{name: math.nan})
    model = Model(Robot.builtin("atlas"))
    short = Settings(horizon=0.5)
    for push in (math.nan, math.inf):
        with pytest.raises(ValueError, match="finite"):
            simulate(model, q_sse, push, "lqr", settings=short)
    with pytest.raises(ValueError, match="q_ref"):
        simulate(model, [0.3, math.nan, 1.6], 10.0, "lqr", settings=short)
    for kw, name in (({"tol": math.inf}, "tol"), ({"tol": 1e-20}, "double precision"), ({"guess": math.nan}, "guess"),
                     ({"guess": (40.0, math.inf)}, "guess"), ({"p_max": math.inf}, "p_max")):
        with pytest.raises(ValueError, match=name):
            perturbation_bounds(model, q_sse, "lqr", settings=short, **kw)


@pytest.mark.slow
def test_robot_errors_never_echo_the_content_of_a_file_that_is_not_a_robot(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("root:SECRETHASH:20228:0:99999:7:::\nalice:OTHERSECRET:1:2:3\n")
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("key: [unclosed SECRETVALUE\n")
    for f in (secret, bad_yaml):
        res = balance_opt("simulate", "--robot", str(f), "--pose", POSE, "--push", "10", timeout=600)
        assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
        assert "SECRET" not in res.stderr + res.stdout, res.stderr


# ----------------------------------------------------------------- studies on disk
OK = """study: ok
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
simulation: {horizon: 1.0}
optimiser: {starts: 1}
"""


def _run_study(cfg: Path, out: Path, *extra: str, patch: str = "", timeout: float = 300):
    """``balance-opt study`` through its entry point, optionally with task functions patched first
    (possible with --workers 0, where the tasks run in that process)."""
    code = ("import sys\nimport balance_opt.batch.runner as runner\n" + patch +
            "\nfrom balance_opt.cli.main import main\nsys.exit(main(sys.argv[1:]))\n")
    return subprocess.run([sys.executable, "-c", code, "study", str(cfg), "--out", str(out), "--no-figures",
                           "--no-progress", *extra], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ok")
    cfg = folder / "ok.yaml"
    cfg.write_text(OK)
    res = balance_opt("study", str(cfg), "--out", str(folder / "out"), "--workers", "0", "--no-figures",
                      "--no-progress", timeout=300)
    assert res.returncode == 0, res.stderr
    return cfg, folder / "out"


def _copy(finished, tmp_path) -> tuple[Path, Path]:
    cfg, out = finished
    shutil.copytree(out, tmp_path / "out")
    return cfg, tmp_path / "out"


def test_every_requested_height_and_push_is_planned():
    """Heights 4e-5 m apart, 10,000 heights and pushes equal to 6 digits are all distinct tasks."""
    from balance_opt.study.load import load_config
    from balance_opt.study.planning import plan

    def planned(extra: str, heights: str):
        path = Path(os.environ.get("TMPDIR", "/tmp")) / f"plan_{os.getpid()}.yaml"
        path.write_text(f"study: p\nheights: {heights}\nposes: [effort]\nbounds: {{strategies: [lqr]}}\n{extra}")
        try:
            return plan(load_config(path).studies[0])
        finally:
            path.unlink()

    specs = planned("", "[0.76, 0.76004]")
    assert sum(s.kind == "pose" for s in specs) == 2
    assert {s.meta["y_target"] for s in specs} == {0.76, 0.76004}
    many = list(np.linspace(0.7, 0.8, 10_000))
    specs = planned("", "[" + ", ".join(repr(float(h)) for h in many) + "]")
    assert sum(s.kind == "pose" for s in specs) == 10_000
    specs = planned("trajectories: [{pose: effort, strategies: [lqr], samples: false, "
                    "pushes: [12.3456789, 12.3456781, 40, 40.000001]}]", "[0.76]")
    trajectories = [s for s in specs if s.kind == "trajectory"]
    assert len(trajectories) == 4
    pushes = {s.build({s.deps[0]: {"q": [0.0, 0.0, 0.0]}}).push for s in trajectories}
    assert pushes == {12.3456789, 12.3456781, 40.0, 40.000001}


FAIL_BOUND = """
from balance_opt.batch.tasks import BoundTask
def broken(task):
    raise RuntimeError("IPOPT said no")
BoundTask.run = broken
"""


@pytest.mark.slow
def test_a_study_with_failed_tasks_writes_everything_and_exits_3(tmp_path):
    cfg = tmp_path / "ok.yaml"
    cfg.write_text(OK)
    out = tmp_path / "out"
    res = _run_study(cfg, out, "--workers", "0", patch=FAIL_BOUND)
    assert res.returncode == 3, res.stderr
    assert "1 task(s) failed or were blocked" in res.stderr
    assert (out / "tables" / "poses.csv").exists() and (out / "tables" / "bounds.csv").exists()
    assert (out / "manifest.json").exists() and (out / "numbers.json").exists()
    res = _run_study(cfg, out, "--workers", "0")  # retried and now done
    assert res.returncode == 0, res.stderr


@pytest.mark.slow
def test_plot_with_a_missing_table_says_what_to_run(finished, tmp_path):
    cfg, out = _copy(finished, tmp_path)
    numbers = (out / "numbers.json").read_text()
    (out / "tables" / "bounds.csv").unlink()
    res = balance_opt("plot", str(out), timeout=600)
    assert res.returncode == 2, res.stderr
    assert "bounds.csv" in res.stderr and f"balance-opt study {cfg}" in res.stderr and "--out" in res.stderr
    assert (out / "numbers.json").read_text() == numbers  # nothing overwritten


def test_plot_never_follows_a_manifest_out_of_its_folder(finished, tmp_path):
    _, out = _copy(finished, tmp_path)
    victim = tmp_path / "victim"
    shutil.copytree(out, victim)
    before = sorted(p.name for p in victim.rglob("*"))
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "manifest.json").write_text(json.dumps({"format": 1, "kind": "suite", "name": "s",
                                                     "studies": ["../victim"]}))
    res = balance_opt("plot", str(suite), timeout=600)
    assert res.returncode == 2 and "damaged" in res.stderr, res.stderr
    assert sorted(p.name for p in victim.rglob("*")) == before
    assert not (suite / "comparison.json").exists()


def test_an_out_key_cannot_leave_the_working_directory(tmp_path):
    cfg = tmp_path / "escape.yaml"
    cfg.write_text(OK + "out: ../../escaped\n")
    res = balance_opt("study", str(cfg), "--workers", "0", timeout=600, cwd=tmp_path)
    assert res.returncode == 2 and "out: '../../escaped' must be a relative folder" in res.stderr, res.stderr
    assert not (tmp_path.parent.parent / "escaped").exists()


# ------------------------------------------------------------------ damaged store
def _records(out: Path, kind: str) -> list[Path]:
    return sorted((out / "tasks" / kind).glob("*.json"))


@pytest.mark.parametrize("damage", ["edited", "null_result", "missing_field", "truncated", "not_json_object"])
@pytest.mark.slow
def test_a_damaged_store_record_is_reported_and_computed_again(finished, tmp_path, damage):
    """A record edited with its key intact (p_plus = 999), an ok record without its result or with a
    field missing, a torn file: each is named on stderr, computed again, and the tables hold the truth."""
    from balance_opt.study.tables import read_csv

    _, out = _copy(finished, tmp_path)
    cfg = tmp_path / "ok.yaml"
    cfg.write_text(OK)
    truth = read_csv(out / "tables" / "bounds.csv")[0]["p_plus"]
    path = _records(out, "bound")[0]
    record = json.loads(path.read_text())
    if damage == "edited":
        record["result"]["p_plus"] = 999.0
        path.write_text(json.dumps(record))
    elif damage == "null_result":
        record["result"] = None
        path.write_text(json.dumps(record))
    elif damage == "missing_field":
        del record["result"]["p_minus"]
        path.write_text(json.dumps(record))
    elif damage == "truncated":
        path.write_text(path.read_text()[:100])
    else:
        path.write_text("[1, 2]")
    res = balance_opt("study", str(cfg), "--out", str(out), "--workers", "0", "--no-figures", "--no-progress",
                      timeout=300)
    assert res.returncode == 0, res.stderr
    assert f"damaged task record {path}" in res.stderr and "computing bound:" in res.stderr, res.stderr
    assert read_csv(out / "tables" / "bounds.csv")[0]["p_plus"] == truth
    again = balance_opt("study", str(cfg), "--out", str(out), "--workers", "0", "--no-figures", "--no-progress",
                        timeout=300)
    assert again.returncode == 0 and "damaged task record" not in again.stderr, again.stderr  # repaired for good


# --------------------------------------------------------------- compile cache
@pytest.mark.parametrize("damage", ["zero_bytes", "truncated", "no_digest"])
@pytest.mark.slow
def test_a_damaged_compiled_library_is_rebuilt_not_loaded(tmp_path, damage):
    """A zero-byte or truncated library in the cache (a full disk, a killed copy) must not crash
    (a truncated ELF can end in a bus error): its content hash no longer matches, so it is rebuilt."""
    env = os.environ | {"BALANCE_OPT_CACHE": str(tmp_path / "cache")}
    args = ("simulate", "--pose", POSE, "--push", "10", "--strategy", "lqr", "--horizon", "1", "--json")
    first = balance_opt(*args, timeout=600, env=env)
    assert first.returncode == 0, first.stderr
    libraries = sorted((tmp_path / "cache").glob("*.so"))
    assert libraries and all(Path(f"{p}.sha256").exists() for p in libraries)
    sizes = {p: p.stat().st_size for p in libraries}
    for p in libraries:
        if damage == "zero_bytes":
            p.write_bytes(b"")
        elif damage == "truncated":
            p.write_bytes(p.read_bytes()[: sizes[p] // 3])
        else:
            Path(f"{p}.sha256").unlink()
    again = balance_opt(*args, timeout=600, env=env)
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout) == json.loads(first.stdout)
    assert {p: p.stat().st_size for p in libraries} == sizes  # rebuilt in place


# ------------------------------------------------------------------- interrupts
def _default_sigint() -> None:
    # a shell without job control starts background commands with SIGINT ignored; give it back
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupted_robust_pose_command_stops_at_once_with_a_non_zero_exit(how):
    """An interrupt during the local search (it used to surface inside IPOPT's bound callbacks and
    be swallowed as a failed evaluation: exit 0 with a half-optimised pose)."""
    beside = Path(sys.executable).parent / "balance-opt"
    cmd = [str(beside)] if beside.exists() else [sys.executable, "-m", "balance_opt"]
    proc = subprocess.Popen([*cmd, "pose", "--y-com", "0.76", "--criterion", "robust", "--starts", "2", "--refine", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    for line in proc.stderr:
        if "local search (maximin)" in line:
            break
    time.sleep(0.2)
    proc.send_signal(how)
    out, err = proc.communicate(timeout=300)  # a guard against a hang, not a time limit
    assert proc.returncode == 130, err
    assert "interrupted" in err and out == ""  # no pose printed: the search did not run on to its end


ROBUST = """study: robust
heights: [0.76]
poses: [robust-atr]
bounds: {strategies: [lqr], tol: 0.05, check: false}
optimiser: {starts: 2, refine: 1}
"""


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupted_in_process_study_never_stores_its_running_task(tmp_path, how):
    cfg = tmp_path / "robust.yaml"
    cfg.write_text(ROBUST.replace("{starts: 2, refine: 1}", "{starts: 6, refine: 2, scan: 3000}"))  # a pose of ~30 s
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "balance_opt", "study", str(cfg), "--out", str(out), "--workers",
                             "0", "--no-figures", "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_default_sigint)
    for line in proc.stderr:
        if "study robust:" in line:  # planned; the robust pose is running in this process
            break
    time.sleep(3.0)
    assert proc.poll() is None, "the pose finished before the interrupt; make it longer"
    proc.send_signal(how)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 130, err
    assert f"balance-opt study {cfg} --out {out}" in err  # the resume line
    stored = [json.loads(p.read_text()) for p in (out / "tasks").rglob("*.json")] if (out / "tasks").exists() else []
    assert not [r for r in stored if r["kind"] == "pose"], stored


# ------------------------------------------------------------------ a full disk
DISK_FULL = """
import errno, os
_real_fsync, _calls = os.fsync, [0]
def _fsync(fd):
    _calls[0] += 1
    if _calls[0] >= 2:  # the first task record is written, then the disk is full
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    return _real_fsync(fd)
os.fsync = _fsync
"""


@pytest.mark.slow
def test_a_full_disk_stops_the_study_cleanly_and_it_resumes_to_the_same_tables(finished, tmp_path):
    from balance_opt.study.tables import read_csv

    _, ref = finished
    cfg = tmp_path / "ok.yaml"
    cfg.write_text(OK)
    out = tmp_path / "out"
    res = _run_study(cfg, out, "--workers", "0", patch=DISK_FULL)
    assert res.returncode == 4, res.stderr
    assert "Traceback" not in res.stderr, res.stderr
    assert "No space left on device" in res.stderr and f"balance-opt study {cfg} --out {out}" in res.stderr
    assert "1 finished task(s) are kept" in res.stderr
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    assert len(list((out / "tasks").glob("*/*.json"))) == 1
    res = _run_study(cfg, out, "--workers", "0")
    assert res.returncode == 0, res.stderr
    for name in ("poses", "bounds"):
        drop = {"task_reason", "iterations", "evaluations"} if name == "poses" else set()
        strip = lambda rows: [{k: v for k, v in r.items() if k not in drop} for r in rows]  # noqa: E731
        assert strip(read_csv(out / "tables" / f"{name}.csv")) == strip(read_csv(ref / "tables" / f"{name}.csv"))


# -------------------------------------------------- one store, one live process
def _slow_study(tmp_path) -> tuple[Path, Path, subprocess.Popen]:
    cfg = tmp_path / "robust.yaml"
    cfg.write_text(ROBUST.replace("heights: [0.76]", "heights: [0.72, 0.76]"))  # two poses: two workers busy
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "balance_opt", "study", str(cfg), "--out", str(out), "--workers",
                             "2", "--no-figures", "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    return cfg, out, proc


def _children(pid: int) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except (OSError, ValueError):
            continue
        if entry.isdigit() and int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            found.append(int(entry))
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except OSError:
        return False


def _until(predicate, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.1)
    return predicate()


@pytest.mark.slow
def test_a_second_study_on_the_same_out_is_refused_while_the_first_runs(tmp_path):
    cfg, out, first = _slow_study(tmp_path)
    try:
        assert _until(lambda: (out / "tasks" / ".lock").exists(), 60)
        second = balance_opt("study", str(cfg), "--out", str(out), "--workers", "0", "--no-progress")
        assert first.poll() is None  # refused while the first still runs, not after it ended
        assert second.returncode == 2, second.stderr
        assert f"is in use by another running study (pid {first.pid})" in second.stderr
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait()
    import fcntl

    with open(out / "tasks" / ".lock", "a+") as fh:  # a killed holder leaves no stale lock
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)


@pytest.mark.slow
def test_workers_end_when_their_main_process_is_killed(tmp_path):
    _, out, proc = _slow_study(tmp_path)
    try:
        assert _until(lambda: len([c for c in _children(proc.pid) if _alive(c)]) >= 2, 60)  # the 2 workers
        time.sleep(2.0)
        children = [c for c in _children(proc.pid) if _alive(c)]
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        assert _until(lambda: not [c for c in children if _alive(c)], 15), [c for c in children if _alive(c)]
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


# ------------------------------------------------------------ a lost scheduler
def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_a_lost_dask_scheduler_stops_the_study_resumably(tmp_path):
    pytest.importorskip("distributed")
    dask = Path(sys.executable).parent / "dask"
    if not dask.exists():
        pytest.skip("the dask command is not installed next to this interpreter")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    sched = subprocess.Popen([str(dask), "scheduler", "--port", str(port), "--no-dashboard"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    worker = subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    cfg = tmp_path / "robust.yaml"
    cfg.write_text(ROBUST.replace("heights: [0.76]", "heights: [0.66, 0.7, 0.72, 0.76, 0.8, 0.84]"))
    out = tmp_path / "out"
    try:
        time.sleep(5.0)
        proc = subprocess.Popen([sys.executable, "-m", "balance_opt", "study", str(cfg), "--out", str(out),
                                 "--scheduler", address, "--no-figures", "--no-progress"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert _until(lambda: (out / "tasks" / "pose").exists() or proc.poll() is not None, 90)
        assert proc.poll() is None, proc.communicate()[1]
        os.killpg(sched.pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=300)  # a guard against a hang, not a time limit
        assert proc.returncode == 5, err
        assert f"lost the Dask scheduler {address}" in err and f"balance-opt study {cfg} --out {out}" in err
        records = [json.loads(p.read_text()) for p in (out / "tasks").rglob("*.json")]
        assert records and all(r["status"] == "ok" for r in records)  # nothing in flight stored as failed
    finally:
        for p in (sched, worker):
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait()


def test_a_trajectory_that_would_not_fit_in_memory_is_refused_with_the_figure(tmp_path, monkeypatch):
    from balance_opt.errors import ConfigError
    from balance_opt.study import checks
    from balance_opt.study.load import load_config

    cfg = tmp_path / "big.yaml"
    cfg.write_text(OK + "trajectories: [{pose: effort, strategies: [lqr], pushes: [10]}]\n")
    monkeypatch.setattr(checks, "_physical_memory", lambda: 2**16)  # a machine of 64 KiB
    with pytest.raises(ConfigError, match=r"simulation.horizon: a trajectory of 1,000 steps needs about"):
        load_config(cfg)
    monkeypatch.setattr(checks, "_physical_memory", lambda: 2**34)
    assert load_config(cfg).studies[0].config.trajectories
