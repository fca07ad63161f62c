"""Every read of a results folder, a strategy file or a size the user types is bounded: a link planted in
a results folder to an endless device, a huge repeat count or worker count ends in one line, never a hang."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from balance_opt.cli.main import main
from balance_opt.errors import StrategyError

RESULTS = Path(__file__).resolve().parents[1] / "results"


def _run(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own refusals
        return int(exc.code)


@pytest.mark.parametrize("planted, message", [("tables/bounds.csv", "tables/bounds.csv"),
                                              ("manifest.json", "not a regular file")])
def test_a_results_file_linked_to_an_endless_device_is_refused_in_one_line(tmp_path, capsys, planted, message):
    folder = tmp_path / "fig7"
    shutil.copytree(RESULTS / "fig7", folder)
    (folder / planted).unlink()
    (folder / planted).symlink_to("/dev/zero")
    assert _run(["plot", str(folder)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_report_whose_table_is_an_endless_device_is_refused(tmp_path, capsys):
    root = tmp_path / "results"
    root.mkdir()
    for item in RESULTS.iterdir():
        if item.name == "fig4":
            shutil.copytree(item, root / "fig4")
        elif item.is_dir():
            (root / item.name).symlink_to(item)
        else:
            shutil.copy(item, root / item.name)
    (root / "fig4" / "tables" / "bounds.csv").unlink()
    (root / "fig4" / "tables" / "bounds.csv").symlink_to("/dev/zero")
    assert _run(["report", str(root), "--check"]) == 2
    assert "not a regular file" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["study", "studies/quick.yaml", "--check", "--workers", "1000000"], "--workers"),
    (["bench", "--repeats", "0"], "--repeats must be a whole number from 1 to"),
    (["bench", "--repeats", "1000000000"], "--repeats must be a whole number from 1 to"),
    (["bench", "--pose-scan", "1000000000"], "--pose-scan must be a whole number from 0 to"),
    (["bench", "--map", "100000"], "--map must be a whole number from 0 to"),
])
def test_a_size_beyond_its_bound_is_refused_before_any_work(argv, message, capsys, monkeypatch):
    monkeypatch.chdir(RESULTS.parent)
    assert _run(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_strategy_file_that_is_a_device_is_refused_before_it_is_imported(tmp_path):
    from balance_opt.sim import strategies

    link = tmp_path / "endless.py"
    link.symlink_to("/dev/zero")
    with pytest.raises(StrategyError, match="not a regular file"):
        strategies.get(f"{link}:Mine")
