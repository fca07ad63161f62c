"""Writes under an output folder never follow a symbolic link out of it.

A results folder (``balance-opt study --out DIR``, ``balance-opt plot DIR``) with links planted in it
(``figures/fig4a.pdf -> elsewhere``, ``numbers.json -> elsewhere``, ``tables -> elsewhere``,
``tasks -> elsewhere``) leaves the files outside untouched: the command stops with one line naming
the link (exit 4). A folder that cannot be written ends in one line too, never a traceback."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from balance_opt.errors import StoreError

STUDY = """\
study: tiny
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
simulation: {horizon: 1.0}
optimiser: {starts: 1}
figures: [fig4a]
"""
VICTIM = "not yours to overwrite\n"


def balance_opt(*args: str, code: str = "", timeout: float = 300) -> subprocess.CompletedProcess:
    """``balance-opt`` through its entry point in a fresh interpreter (``code`` runs first)."""
    run = code + "\nimport sys\nfrom balance_opt.cli.main import main\nsys.exit(main(sys.argv[1:]))\n"
    return subprocess.run([sys.executable, "-c", run, *args], capture_output=True, text=True, timeout=timeout)


def one_error_line(res: subprocess.CompletedProcess, command: str) -> str:
    assert "Traceback" not in res.stderr, res.stderr
    errors = [line for line in res.stderr.splitlines() if line.startswith(f"balance-opt {command}: error:")]
    assert len(errors) == 1, res.stderr
    return errors[0]


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[Path, Path]:
    """A tiny study run once (its figure fig4a drawn), and its output folder."""
    folder = tmp_path_factory.mktemp("tiny")
    cfg = folder / "tiny.yaml"
    cfg.write_text(STUDY)
    res = balance_opt("study", str(cfg), "--out", str(folder / "out"), "--workers", "0", "--no-progress")
    assert res.returncode == 0, res.stderr
    assert (folder / "out" / "figures" / "fig4a.pdf").is_file()
    return cfg, folder / "out"


@pytest.fixture
def results(finished, tmp_path) -> tuple[Path, Path, Path]:
    """A copy of the finished study's folder, a folder outside it with a victim file, and the config."""
    cfg, out = finished
    shutil.copytree(out, tmp_path / "out")
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "victim").write_text(VICTIM)
    return cfg, tmp_path / "out", outside


def plant(link: Path, target: Path) -> None:
    """Replace ``link`` (a file or folder) with a symbolic link to ``target``."""
    if link.is_dir() and not link.is_symlink():
        shutil.rmtree(link)
    else:
        link.unlink(missing_ok=True)
    link.symlink_to(target)


# ------------------------------------------------------------------ the writer itself
def test_the_writer_refuses_a_link_at_the_file_or_on_the_way_and_leaves_the_target_alone(tmp_path):
    from balance_opt._util.atomic import atomic_write
    from balance_opt._util.confined import check_path, confined_write, make_dirs

    root, outside = tmp_path / "root", tmp_path / "outside"
    root.mkdir()
    outside.mkdir()
    (outside / "victim").write_text(VICTIM)
    (root / "file.json").symlink_to(outside / "victim")
    (root / "sub").symlink_to(outside)
    for path in (root / "file.json", root / "sub" / "victim", root / "sub" / "new" / "x.csv"):
        with pytest.raises(StoreError, match="is a symbolic link") as info:
            with confined_write(path, root) as fh:
                fh.write("overwritten")
        assert "\n" not in info.value.summary() and info.value.exit_code == 4
    with pytest.raises(StoreError, match=f"{root / 'sub'} is a symbolic link"):
        make_dirs(root / "sub" / "deeper", root)
    with pytest.raises(StoreError, match="is a symbolic link"):
        check_path(root / "sub" / "victim", root)
    with pytest.raises(StoreError, match="is a symbolic link"):
        with atomic_write(root / "file.json") as fh:  # the default root: the file's own folder
            fh.write("overwritten")
    assert (outside / "victim").read_text() == VICTIM and sorted(p.name for p in outside.iterdir()) == ["victim"]
    assert not [p for p in root.rglob("*.tmp")]


def test_the_writer_writes_atomically_makes_missing_folders_and_cleans_up_after_a_failure(tmp_path):
    from balance_opt._util.confined import confined_write

    with confined_write(tmp_path / "a" / "b" / "x.txt", tmp_path) as fh:
        fh.write("one")
    assert (tmp_path / "a" / "b" / "x.txt").read_text() == "one"
    with pytest.raises(RuntimeError):
        with confined_write(tmp_path / "a" / "b" / "x.txt", tmp_path) as fh:
            fh.write("half")
            raise RuntimeError("interrupted")
    assert (tmp_path / "a" / "b" / "x.txt").read_text() == "one"
    assert sorted(p.name for p in (tmp_path / "a" / "b").iterdir()) == ["x.txt"]
    with confined_write(tmp_path / "y.bin", binary=True) as fh:
        fh.write(b"\x00\x01")
    assert (tmp_path / "y.bin").read_bytes() == b"\x00\x01"


def test_a_figure_is_never_saved_through_a_link(tmp_path):
    from balance_opt.report.plots import save, subplots

    (tmp_path / "victim.png").write_bytes(b"victim")
    folder = tmp_path / "figs"
    folder.mkdir()
    (folder / "x.png").symlink_to(tmp_path / "victim.png")
    fig, ax = subplots()
    ax.plot([0, 1], [0, 1])
    with pytest.raises(StoreError, match="x.png is a symbolic link"):
        save(fig, folder / "x.png")
    assert (tmp_path / "victim.png").read_bytes() == b"victim"
    assert save(fig, folder / "y.png") == [folder / "y.png"]
    assert (folder / "y.png").read_bytes()[:4] == b"\x89PNG"


# ------------------------------------------------------------------ balance-opt plot DIR
@pytest.mark.parametrize("planted", ["figures/fig4a.pdf", "numbers.json", "figures", "comparison.md"])
@pytest.mark.slow
def test_plot_refuses_a_link_planted_in_its_folder_in_one_line(results, planted):
    _, out, outside = results
    target = outside if planted == "figures" else outside / "victim"
    plant(out / planted, target)
    res = balance_opt("plot", str(out))
    line = one_error_line(res, "plot")
    assert res.returncode == 4, res.stderr
    assert f"{out / planted} is a symbolic link" in line, line
    assert (outside / "victim").read_text() == VICTIM
    assert sorted(p.name for p in outside.iterdir()) == ["victim"]


@pytest.mark.slow
def test_plot_on_a_folder_it_may_not_write_ends_in_one_line_with_exit_4(results):
    """Root may write anywhere, so the denial is made by the OS calls of the plot process itself."""
    _, out, _ = results
    deny = (f"import builtins, errno, io, os\nROOT = {str(out)!r}\n_open, _io_open = os.open, io.open\n"
            "def _denied(path):\n"
            "    return str(os.path.abspath(path)).startswith(ROOT)\n"
            "def os_open(path, flags, *a, **k):\n"
            "    full = path if k.get('dir_fd') is None else os.path.join(os.readlink(f'/proc/self/fd/{k[\"dir_fd\"]}'), path)\n"
            "    if flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT) and _denied(full):\n"
            "        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(full))\n"
            "    return _open(path, flags, *a, **k)\n"
            "def io_open(file, mode='r', *a, **k):\n"
            "    if isinstance(file, (str, os.PathLike)) and any(c in mode for c in 'wax+') and _denied(file):\n"
            "        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(file))\n"
            "    return _io_open(file, mode, *a, **k)\n"
            "os.open, io.open, builtins.open = os_open, io_open, io_open\n")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    res = balance_opt("plot", str(out), code=deny)
    line = one_error_line(res, "plot")
    assert res.returncode == 4, res.stderr
    assert "Permission denied" in line, line
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


# ------------------------------------------------------------------ balance-opt study --out DIR
@pytest.mark.parametrize("planted", ["tables", "numbers.json", "tables/poses.csv", "tasks", "tasks/.lock"])
@pytest.mark.slow
def test_a_study_refuses_a_link_planted_in_its_output_folder_in_one_line(results, planted):
    cfg, out, outside = results
    if planted in ("tables", "tasks"):
        shutil.copytree(out / planted, outside / planted)
        target = outside / planted
    else:
        target = outside / "victim"
    before = {p: p.read_bytes() for p in outside.rglob("*") if p.is_file()}
    plant(out / planted, target)
    res = balance_opt("study", str(cfg), "--out", str(out), "--workers", "0", "--no-progress")
    line = one_error_line(res, "study")
    assert res.returncode == 4, res.stderr
    assert f"{out / planted} is a symbolic link" in line, line
    assert {p: p.read_bytes() for p in outside.rglob("*") if p.is_file()} == before
