"""Child processes that end with the process that started them, however it ends.

The processes the toolkit starts go through this module (a pool added later too), so that a
command killed by any signal (SIGKILL included, which runs no clean-up in it) leaves nothing
running behind it:

* **pool workers** (:func:`tied_pool`, a ``concurrent.futures.ProcessPoolExecutor``): each worker
  first calls :func:`end_with_parent`. On Linux the kernel kills the worker when its parent dies
  (``prctl(PR_SET_PDEATHSIG, SIGKILL)``); everywhere a daemon thread also checks once a second that
  the parent is still there (that thread waits while a long C call holds the GIL; the kernel's
  signal does not).
* **commands** (:func:`run_tied`, e.g. the C compiler): the command runs in a process group of its
  own under a small supervisor (this file run as a script, standard library only). The supervisor
  holds the read end of a pipe whose only writer is the parent; the kernel closes it when the
  parent dies, and at end of file the supervisor kills the whole group (the compiler's own
  children too, which a death signal would not reach, since it is not inherited) and removes the
  folders it was given.
* **scratch folders** (:func:`scratch_dir`, :func:`sweep_scratch`): named with the host and the pid
  of the process that made them, so that a folder a killed process left behind (the supervisor was
  killed too, or the machine went down) is recognised as stale and removed by the next one.

The death signal goes to a child when the *thread* that started it ends: start a pool's workers
(submit its first tasks) from a thread that lives as long as the pool, e.g. the main thread.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

if TYPE_CHECKING:  # pragma: no cover
    from concurrent.futures import ProcessPoolExecutor

__all__ = ["end_with_parent", "run_tied", "scratch_dir", "set_death_signal", "sweep_scratch", "tied_pool"]

WATCH_PERIOD = 1.0  # [s] how often a worker's thread looks for its parent (the kernel's signal is at once)
_PR_SET_PDEATHSIG = 1
_PRCTL: Any = None  # libc's prctl once loaded; False where there is none


def _prctl():
    """libc's ``prctl`` (loaded once), or None off Linux or without a libc."""
    global _PRCTL
    if _PRCTL is None and sys.platform.startswith("linux"):
        try:
            import ctypes

            _PRCTL = ctypes.CDLL(None, use_errno=True).prctl
        except (OSError, AttributeError):  # pragma: no cover - no libc
            _PRCTL = False
    return _PRCTL or None


def set_death_signal(signum: int = signal.SIGKILL) -> bool:
    """Ask the kernel to send ``signum`` to this process when its parent (thread) ends; True where
    that was possible (Linux), False elsewhere. Safe in a ``preexec_fn`` once :func:`_prctl` has run
    in the parent (nothing is loaded after the fork)."""
    prctl = _prctl()
    return bool(prctl is not None and prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def end_with_parent(parent: int | None = None) -> None:
    """End this process (``os._exit(1)``) when its parent dies, by any signal.

    Parameters
    ----------
    parent : int, optional
        The pid of the process that asked for this one. Where it is not the parent seen here
        (a fork server started this process, or the parent already died) the process ends at once
        unless ``parent`` is still alive; it then watches the parent it has.
    """
    set_death_signal(signal.SIGKILL)
    ppid = os.getppid()  # read after the death signal is set: a parent dying in between is seen here
    if parent is not None and ppid != parent and not _alive(parent):
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(WATCH_PERIOD)
            if os.getppid() != ppid:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _tied_init(parent: int, initializer: Callable[..., Any] | None, initargs: tuple) -> None:
    end_with_parent(parent)
    if initializer is not None:
        initializer(*initargs)


def tied_pool(workers: int, *, context: str | None = None, initializer: Callable[..., Any] | None = None,
              initargs: tuple = ()) -> ProcessPoolExecutor:
    """A ``ProcessPoolExecutor`` of ``workers`` processes that end with this one.

    Parameters
    ----------
    workers : int
        The number of worker processes.
    context : str, optional
        The ``multiprocessing`` start method (``"spawn"``, ``"fork"``, ...); None: the platform's default.
    initializer, initargs
        As for ``ProcessPoolExecutor``: run in each worker after it is tied to this process.

    Returns
    -------
    concurrent.futures.ProcessPoolExecutor
    """
    import concurrent.futures as cf
    import multiprocessing

    return cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(context), initializer=_tied_init,
                                  initargs=(os.getpid(), initializer, tuple(initargs)))


# ----------------------------------------------------------------------------- commands
def run_tied(cmd: Sequence[str], *, cleanup: Sequence[Path] = (), env: Mapping[str, str] | None = None,
             ) -> subprocess.CompletedProcess:
    """Run ``cmd`` to its end, its output captured, so that it and every process it starts end
    with this process, and the folders ``cleanup`` are removed where it is cut short.

    Parameters
    ----------
    cmd : sequence of str
        The command and its arguments.
    cleanup : sequence of Path
        Folders removed when the command is ended early (this process died or was interrupted);
        left alone when it runs to its end.
    env : mapping, optional
        The command's environment (default: this process's).

    Returns
    -------
    subprocess.CompletedProcess
        With ``stdout`` and ``stderr`` as bytes.

    Raises
    ------
    subprocess.CalledProcessError
        When the command fails (its output attached).
    OSError
        When it cannot be started.
    """
    cmd = [str(c) for c in cmd]
    if os.name != "posix" or not sys.executable or not Path(__file__).is_file():  # pragma: no cover
        # no pipe to select on, or no interpreter to supervise with: the command alone, tied where the
        # kernel can (its own children are not)
        return subprocess.run(cmd, check=True, capture_output=True, env=env,
                              preexec_fn=set_death_signal if _prctl() is not None else None)
    read_end, write_end = os.pipe()  # both not inherited by other children; the supervisor gets read_end
    try:
        try:
            proc = subprocess.Popen([sys.executable, "-I", "-S", __file__, str(read_end), *map(str, cleanup), "--",
                                     *cmd], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, pass_fds=(read_end,), env=env)
        finally:
            os.close(read_end)
        try:
            out, err = proc.communicate()
        except BaseException:  # interrupted: closing the pipe tells the supervisor to end the command
            os.close(write_end)
            write_end = -1
            proc.wait()
            raise
    finally:
        if write_end >= 0:
            os.close(write_end)
    if proc.returncode:
        raise subprocess.CalledProcessError(proc.returncode, cmd, out, err)
    return subprocess.CompletedProcess(cmd, 0, out, err)


def _remove(folders: Sequence[str]) -> None:
    """Remove ``folders``; a few tries, since a process just killed may still close a file in one."""
    for _ in range(20):
        for f in folders:
            shutil.rmtree(f, ignore_errors=True)
        if not any(os.path.exists(f) for f in folders):
            return
        time.sleep(0.05)


def _supervise(argv: list[str]) -> int:
    """The supervisor's main (``python lifeline.py FD [FOLDER ...] -- CMD ...``): run CMD in a new
    process group; when FD reaches end of file first, kill the group, remove the folders and end."""
    fd = int(argv[0])
    sep = argv.index("--")
    folders, cmd = argv[1:sep], argv[sep + 1:]
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        # only the pipe ends the supervisor (so it always cleans up); a handler, not SIG_IGN, so the
        # command starts with the default dispositions
        signal.signal(signum, lambda *_: None)
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, start_new_session=True,
                            preexec_fn=set_death_signal if _prctl() is not None else None)
    import select

    while True:
        code = proc.poll()
        if code is not None:
            return code if code >= 0 else 128 - code
        readable, _, _ = select.select([fd], [], [], 0.05)
        if readable and not os.read(fd, 1):  # the parent is gone or gave up on the command
            try:
                os.killpg(proc.pid, signal.SIGKILL)  # not reaped yet, so the group is still the command's
            except (ProcessLookupError, PermissionError):
                pass
            proc.wait()
            _remove(folders)
            return 128 + signal.SIGKILL


# ------------------------------------------------------------------------ scratch folders
_SCRATCH = re.compile(r"^\.build-(?P<host>.+)-(?P<pid>\d+)-[A-Za-z0-9_]+$")
_LEGACY = re.compile(r"^tmp[A-Za-z0-9_]{8}$")  # tempfile's default names, of a process that did not say its pid
_LEGACY_AGE = 24 * 3600.0  # [s] a folder of that kind older than this is stale


def _host() -> str:
    """This machine's name as it appears in a scratch folder's name (no ``-``: it separates the parts)."""
    return re.sub(r"[^A-Za-z0-9.]", "_", socket.gethostname()) or "host"


def scratch_dir(folder: Path) -> Path:
    """A new empty folder in ``folder`` named with this host and process id (``.build-HOST-PID-XXXX``)."""
    import tempfile

    folder.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f".build-{_host()}-{os.getpid()}-", dir=folder))


def sweep_scratch(folder: Path) -> list[Path]:
    """Remove the scratch folders in ``folder`` whose process is gone: those of :func:`scratch_dir`
    made on this host by a pid no longer alive, and unnamed temporary folders over a day old.
    Returns the folders removed."""
    host = _host()
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        m = _SCRATCH.match(entry.name)
        try:
            if not entry.is_dir(follow_symlinks=False):
                continue
            stale = (m is not None and m["host"] == host and not _alive(int(m["pid"]))) or (
                _LEGACY.match(entry.name) is not None and now - entry.stat().st_mtime > _LEGACY_AGE)
        except OSError:
            continue
        if stale:
            shutil.rmtree(entry.path, ignore_errors=True)
            removed.append(Path(entry.path))
    return removed


if __name__ == "__main__":
    sys.exit(_supervise(sys.argv[1:]))
