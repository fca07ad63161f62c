"""No process outlives its command: every pool worker and compiler the toolkit starts ends with
the process that started it, whatever signal ended that one, and a killed compile leaves no
scratch folder in the cache (:mod:`balance_opt._util.lifeline`).

Each command test starts ``balance-opt <command>`` as a subprocess, records its descendants from
``/proc`` (parent-pid chains, before the kill: a killed parent's children are re-parented), waits
until they are at work, SIGKILLs the command's main process only, and then requires every
recorded descendant to be gone within :data:`DEADLINE` seconds.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from balance_opt._util import lifeline

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc")

DEADLINE = 5.0  # [s] the limit from the kill to the last descendant gone
START_TIMEOUT = 240.0  # [s] for the children to appear and get to work on a loaded machine
TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


@dataclass(frozen=True)
class Proc:
    pid: int
    ppid: int
    session: int
    start: int  # clock ticks after boot: with the pid, one process even where pids are reused
    state: str
    cpu: float  # [s] user + system
    cmd: tuple[str, ...]

    @property
    def name(self) -> str:
        return Path(self.cmd[0]).name if self.cmd else ""


def _read(pid: int) -> Proc | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return None
    f = stat.rsplit(")", 1)[1].split()  # f[0] is field 3 of proc(5), the state
    return Proc(pid, int(f[1]), int(f[3]), int(f[19]), f[0], (int(f[11]) + int(f[12])) / TICK,
                tuple(c.decode(errors="replace") for c in cmd.split(b"\0") if c))


def _table() -> dict[int, Proc]:
    out = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (p := _read(int(entry))) is not None:
            out[p.pid] = p
    return out


def _descendants(root: int, table: dict[int, Proc]) -> list[Proc]:
    children: dict[int, list[Proc]] = {}
    for p in table.values():
        children.setdefault(p.ppid, []).append(p)
    out, todo = [], [root]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c.pid)
    return out


def _alive(procs: dict[tuple[int, int], Proc]) -> list[Proc]:
    """Those of ``procs`` still running (a zombie has ended; a pid reused by another process does not count)."""
    out = []
    for (pid, start), p in procs.items():
        now = _read(pid)
        if now is not None and now.start == start and now.state not in "ZXx":
            out.append(p)
    return out


def _is_worker(p: Proc, main: Proc) -> bool:
    """A pool worker: spawned (``spawn_main``) or forked (the main's command line)."""
    return p.ppid == main.pid and (any("spawn_main" in c for c in p.cmd) or p.cmd == main.cmd)


@dataclass
class Killed:
    descendants: dict[tuple[int, int], Proc]  # every process the command started, by (pid, start)
    seconds: float  # from the kill until the last of them was gone
    stderr: str
    main_cmd: tuple[str, ...] = ()

    def names(self) -> list[str]:
        """Each descendant's program, its role where it is a Python child."""
        def role(p: Proc) -> str:
            text = " ".join(p.cmd)
            for key, what in (("spawn_main", "spawned worker"), ("resource_tracker", "resource tracker"),
                              ("lifeline.py", "compile supervisor")):
                if key in text:
                    return f"{p.name} ({what})"
            return f"{p.name} (forked worker)" if p.cmd == self.main_cmd else p.name
        return sorted(role(p) for p in self.descendants.values())


def kill_mid_run(cmd: list[str], ready, tmp_path: Path, env: dict | None = None,
                 clean=lambda: True) -> Killed:
    """Run ``cmd``, SIGKILL its main process once ``ready(main, descendants, stderr)`` holds, and
    wait up to :data:`DEADLINE` s for every descendant ever seen to end and for ``clean()``;
    fails where one is still alive then (and kills the survivors)."""
    err_path = tmp_path / "stderr.txt"
    with open(err_path, "w") as err:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err,
                                start_new_session=True, env=env, cwd=tmp_path)
    seen: dict[tuple[int, int], Proc] = {}
    try:
        end = time.monotonic() + START_TIMEOUT
        while True:
            table = _table()
            main = table.get(proc.pid)
            main_cmd = main.cmd if main is not None else ()
            now = _descendants(proc.pid, table)
            for p in now:  # the latest look of each (an ending process loses its command line)
                if p.cmd or (p.pid, p.start) not in seen:
                    seen[(p.pid, p.start)] = p
            if main is not None and ready(main, now, err_path.read_text()):
                break
            if proc.poll() is not None:
                pytest.fail(f"{cmd[3]} ended (code {proc.returncode}) before it was at work:\n"
                            f"{err_path.read_text()[-3000:]}")
            if time.monotonic() > end:
                pytest.fail(f"{cmd[3]} did not get to work within {START_TIMEOUT:.0f} s:\n"
                            f"{err_path.read_text()[-3000:]}")
            time.sleep(0.02)
        for p in _descendants(proc.pid, _table()):
            seen.setdefault((p.pid, p.start), p)
        os.kill(proc.pid, signal.SIGKILL)
        t0 = time.monotonic()
        proc.wait()
        # anything of the command's session started between the last look and the kill
        for p in _table().values():
            if p.session == proc.pid and p.pid != proc.pid:
                seen.setdefault((p.pid, p.start), p)
        while (_alive(seen) or not clean()) and time.monotonic() - t0 < DEADLINE:
            time.sleep(0.02)
        seconds = time.monotonic() - t0
        survivors = _alive(seen)
        assert not survivors, (f"{len(survivors)} of the {len(seen)} processes that {cmd[3]} started still run "
                               f"{seconds:.1f} s after it was killed: "
                               f"{[(p.pid, p.name, p.cmd[-3:]) for p in survivors]}")
        print(f"\n{cmd[3]}: {len(seen)} descendant(s) {Killed(seen, 0, '', main_cmd).names()}, "
              f"all gone {seconds:.2f} s after the SIGKILL")
        return Killed(seen, seconds, err_path.read_text(), main_cmd)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for p in _alive(seen):
            try:
                os.kill(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "balance_opt", *args]


def workers_busy(count: int, cpu: float):
    """Ready once ``count`` pool workers of the main process have each used ``cpu`` s."""
    def ready(main: Proc, procs: list[Proc], stderr: str) -> bool:
        return sum(1 for p in procs if _is_worker(p, main) and p.cpu >= cpu) >= count
    return ready


def compiling(cpu: float):
    """Ready once a compiler proper (cc1) under the command has used ``cpu`` s."""
    def ready(main: Proc, procs: list[Proc], stderr: str) -> bool:
        return any(p.name.startswith("cc1") and p.cpu >= cpu for p in procs)
    return ready


def scratch_left(cache: Path) -> list[Path]:
    """Folders in the cache but its ``locks/`` (a finished compile leaves only libraries, their digests and
    its lock file, which the next compile of that library reuses)."""
    return [p for p in cache.iterdir() if p.is_dir() and p.name != "locks"] if cache.exists() else []


def fresh_cache_env(tmp_path: Path) -> tuple[dict, Path]:
    cache = tmp_path / "cache"
    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir()
    env = {**os.environ, "BALANCE_OPT_CACHE": str(cache), "BALANCE_OPT_COMPILE": "1", "TMPDIR": str(tmpdir)}
    return env, cache


needs_cc = pytest.mark.skipif(not any(shutil.which(c) for c in ("gcc", "cc", "clang")), reason="no C compiler")


# ------------------------------------------------------------------------------ pools
@pytest.mark.slow
def test_map_workers_end_with_a_killed_map(tmp_path):
    killed = kill_mid_run(cli("map", "--y-com", "0.76", "--strategy", "lqr", "--horizon", "2",
                              "--values", "0.2:1.2:0.01", "--pushes=-60:60:2", "--workers", "2",
                              "--out", str(tmp_path / "m.pdf")), workers_busy(2, 0.5), tmp_path)
    assert len(killed.descendants) >= 2


@pytest.mark.slow
def test_study_workers_end_with_a_killed_study(tmp_path):
    cfg = tmp_path / "study.yaml"
    cfg.write_text("study: orphans\nheights: [0.66, 0.73, 0.8, 0.87]\nposes: [effort]\n"
                   "bounds: {strategies: [lqr, atr, utr], locked: [lqr, atr], tol: 0.02}\n"
                   "simulation: {horizon: 3.0}\noptimiser: {starts: 4}\n")
    killed = kill_mid_run(cli("study", str(cfg), "--out", str(tmp_path / "out"), "--no-figures", "--workers", "2"),
                          workers_busy(2, 1.5), tmp_path)
    assert sum(1 for p in killed.descendants.values() if any("spawn_main" in c for c in p.cmd)) >= 2


@pytest.mark.slow
def test_bench_throughput_workers_end_with_a_killed_bench(tmp_path):
    killed = kill_mid_run(cli("bench", "--strategy", "lqr", "--repeats", "1", "--no-numpy-bound", "--no-poses",
                              "--workers", "2"), workers_busy(2, 0.0), tmp_path)
    assert len(killed.descendants) >= 2


@pytest.mark.slow
def test_a_robust_pose_search_killed_in_its_scan_leaves_nothing(tmp_path):
    # the scan starts no process of its own today; whatever it starts must end with it
    kill_mid_run(cli("pose", "--y-com", "0.76", "--criterion", "robust", "--strategy", "lqr", "--starts", "4",
                     "--refine", "1", "--max-iter", "3", "--scan", "400"),
                 lambda main, procs, stderr: "dense scan" in stderr, tmp_path)


# --------------------------------------------------------------------------- compiler
@needs_cc
@pytest.mark.slow
def test_a_compile_of_a_long_chain_ends_with_its_command_and_leaves_no_folder(tmp_path):
    n = 10  # links: gcc works on it for many seconds
    links = [{"name": f"l{i}", "mass": 5.0, "inertia": 0.05, "length": 0.2, "com": 0.1, "lower": -3.0, "upper": 3.0}
             for i in range(n)]
    robot = tmp_path / "chain.yaml"
    robot.write_text(yaml.safe_dump({"name": f"chain{n}", "links": links, "foot": [-0.05, 0.2],
                                     "rot": [-0.04, 0.18], "gravity": 9.81}))
    env, cache = fresh_cache_env(tmp_path)
    killed = kill_mid_run(cli("simulate", "--robot", str(robot), "--pose", ",".join(["0.05"] * n), "--push", "1",
                              "--allow-infeasible"), compiling(1.0), tmp_path, env,
                          clean=lambda: not scratch_left(cache))
    assert any(p.name.startswith("cc1") for p in killed.descendants.values())
    assert scratch_left(cache) == []
    assert not list((tmp_path / "tmpdir").glob("cc*")), "the compiler's temporary files were left behind"


@needs_cc
@pytest.mark.slow
def test_a_basin_killed_while_compiling_leaves_no_process_or_folder(tmp_path):
    env, cache = fresh_cache_env(tmp_path)
    killed = kill_mid_run(cli("basin", "--y-com", "0.76", "--strategy", "lqr", "--angles=-0.1:0.1:0.01",
                              "--rates=-0.5:0.5:0.05", "--out", str(tmp_path / "b.pdf")),
                          compiling(0.2), tmp_path, env, clean=lambda: not scratch_left(cache))
    assert any(p.name.startswith("cc1") for p in killed.descendants.values())
    assert scratch_left(cache) == []


# ---------------------------------------------------------------------------- the parts
PACKAGE = Path(__file__).resolve().parents[1] / "balance_opt"
STARTS = re.compile(r"ProcessPoolExecutor\(|\.Pool\(|\bProcess\(|subprocess\.(run|Popen|call|check_call|check_output)\("
                    r"|os\.(fork|forkpty|spawn[a-z]*|system|popen|posix_spawn[a-z]*)\(")
ALLOWED = {
    "_util/lifeline.py": "the one place that starts processes",
    "study/manifest.py": "git queries for the manifest, ended by their 10 s timeout",
}


def test_no_other_module_starts_a_process_of_its_own():
    """Every pool and command goes through :mod:`balance_opt._util.lifeline` (a pool added later too)."""
    starting = {str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py") if STARTS.search(p.read_text())}
    assert starting - set(ALLOWED) == set()



def test_a_tied_command_runs_and_reports_like_subprocess_run(tmp_path):
    done = lifeline.run_tied(["sh", "-c", "echo out; echo err >&2"])
    assert (done.returncode, done.stdout, done.stderr) == (0, b"out\n", b"err\n")
    with pytest.raises(subprocess.CalledProcessError) as failed:
        lifeline.run_tied(["sh", "-c", "echo bad >&2; exit 3"], cleanup=[tmp_path])
    assert (failed.value.returncode, failed.value.stderr) == (3, b"bad\n")
    assert tmp_path.exists()  # a command that ran to its end leaves its folders to the caller


def test_a_tied_command_and_its_children_end_with_a_killed_parent(tmp_path):
    """The command's own children too (a death signal is not inherited), and its folder is removed."""
    folder = tmp_path / "scratch"
    folder.mkdir()
    pids = tmp_path / "pids"
    parent = subprocess.Popen([sys.executable, "-c", (
        "import sys; from balance_opt._util.lifeline import run_tied; "
        f"run_tied(['sh', '-c', 'sleep 60 & echo $$ $! > {pids}; wait'], cleanup=[{str(folder)!r}])")])
    try:
        end = time.monotonic() + 60
        while not (pids.exists() and len(pids.read_text().split()) == 2):
            assert time.monotonic() < end and parent.poll() is None
            time.sleep(0.02)
        table = _table()
        tree = {(p.pid, p.start): p for p in _descendants(parent.pid, table)}
        assert {int(v) for v in pids.read_text().split()} <= {p.pid for p in tree.values()}
        parent.kill()
        parent.wait()
        t0 = time.monotonic()
        while (_alive(tree) or folder.exists()) and time.monotonic() - t0 < DEADLINE:
            time.sleep(0.02)
        assert _alive(tree) == [] and not folder.exists()
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        for p in _alive(tree) if "tree" in locals() else []:
            os.kill(p.pid, signal.SIGKILL)


POOL_PARENT = """\
import os, sys, time
from balance_opt._util import lifeline

def task(path):
    with open(path, "a") as fh:
        fh.write(f"{os.getpid()}\\n")
    time.sleep(120)

if __name__ == "__main__":
    context, death_signal, path = sys.argv[1], sys.argv[2] == "1", sys.argv[3]
    if not death_signal:
        lifeline._PRCTL = False  # as where the kernel has no death signal: the watching thread alone
    pool = lifeline.tied_pool(2, context=context)
    for _ in range(2):
        pool.submit(task, path)
    time.sleep(120)
"""


@pytest.mark.parametrize("context, death_signal", [("spawn", True), ("fork", True), ("fork", False)],
                         ids=["spawn", "fork", "fork-watcher-only"])
def test_the_workers_of_a_tied_pool_end_with_a_killed_parent(tmp_path, context, death_signal):
    script, pids = tmp_path / "parent.py", tmp_path / "pids"
    script.write_text(POOL_PARENT)
    parent = subprocess.Popen([sys.executable, str(script), context, "1" if death_signal else "0", str(pids)],
                              cwd=tmp_path)
    tree: dict[tuple[int, int], Proc] = {}
    try:
        end = time.monotonic() + 120
        while not (pids.exists() and len(pids.read_text().split()) == 2):
            assert time.monotonic() < end and parent.poll() is None, "the workers did not start"
            time.sleep(0.02)
        tree = {(p.pid, p.start): p for p in _descendants(parent.pid, _table())}
        assert {int(v) for v in pids.read_text().split()} <= {p.pid for p in tree.values()}
        parent.kill()
        parent.wait()
        t0 = time.monotonic()
        while _alive(tree) and time.monotonic() - t0 < DEADLINE:
            time.sleep(0.02)
        assert _alive(tree) == []
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        for p in _alive(tree):
            os.kill(p.pid, signal.SIGKILL)


def test_the_next_build_sweeps_the_scratch_folders_of_dead_processes(tmp_path):
    dead = subprocess.Popen(["true"])
    dead.wait()
    mine = lifeline.scratch_dir(tmp_path)
    assert mine.name.startswith(".build-") and f"-{os.getpid()}-" in mine.name
    host = mine.name[len(".build-"):].rsplit("-", 2)[0]
    stale = tmp_path / f".build-{host}-{dead.pid}-abc123"
    other_host = tmp_path / f".build-elsewhere-{dead.pid}-abc123"
    old = tmp_path / "tmpabcd1234"
    for f in (stale, other_host, old):
        f.mkdir()
        (f / "x.c").write_text("int x;")
    os.utime(old, (time.time() - 2 * 86400,) * 2)
    library = tmp_path / "lib.so"
    library.write_bytes(b"\0")
    removed = lifeline.sweep_scratch(tmp_path)
    assert set(removed) == {stale, old}
    assert mine.exists() and other_host.exists() and library.exists()


@needs_cc
def test_a_compile_sweeps_what_killed_compiles_left_and_leaves_only_its_library(tmp_path, monkeypatch):
    import casadi as ca

    from balance_opt.dynamics.compiled import compile_functions

    monkeypatch.setenv("BALANCE_OPT_CACHE", str(tmp_path))
    monkeypatch.setenv("BALANCE_OPT_COMPILE", "1")
    dead = subprocess.Popen(["true"])
    dead.wait()
    host = lifeline.scratch_dir(tmp_path / "probe").name[len(".build-"):].rsplit("-", 2)[0]
    stale = tmp_path / f".build-{host}-{dead.pid}-k1ll3d"
    stale.mkdir()
    (stale / "half.c").write_text("int half;")
    x = ca.SX.sym("x")
    fn = compile_functions("orphans_square", [ca.Function("orphans_square", [x], [x * x])])["orphans_square"]
    assert float(fn(3.0)) == 9.0
    assert not stale.exists()
    assert sorted(p.suffix for p in tmp_path.iterdir() if p.name not in ("probe", "locks")) == [".sha256", ".so"]
