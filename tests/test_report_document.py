"""REPORT.md is generated from the committed tables: `balance-opt report --check` passes on the committed
results, fails where any number of REPORT.md is edited, and the templates type no number into their prose."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from balance_opt.cli.main import main
from balance_opt.study.document import Results, bare_numbers, render, span, template_text
from balance_opt.study.queries import ReportError

RESULTS = Path(__file__).resolve().parents[1] / "results"


def test_the_committed_report_is_what_the_tables_give(capsys):
    assert main(["report", str(RESULTS), "--check"]) == 0, capsys.readouterr().out[-3000:]


def test_the_templates_type_no_number_into_their_prose():
    typed = {name: bare_numbers(text) for name, text in template_text(RESULTS).items()}
    typed = {name: found for name, found in typed.items() if found}
    assert not typed, {name: found[:10] for name, found in typed.items()}


def _copy(tmp_path: Path) -> Path:
    """The report's templates and REPORT.md copied, the results folders linked (read only here)."""
    root = tmp_path / "results"
    root.mkdir()
    for item in RESULTS.iterdir():
        if item.name in ("REPORT.md", "REPORT.md.j2", "report"):
            (shutil.copytree if item.is_dir() else shutil.copy)(item, root / item.name)
        else:
            (root / item.name).symlink_to(item)
    return root


def _numbers(text: str) -> list[re.Match]:
    """The numbers of a rendered report's prose (outside code spans), where an edit must be caught."""
    code = [m.span() for m in re.finditer(r"`[^`\n]*`", text)]
    return [m for m in re.finditer(r"(?<![A-Za-z_\d.])\d+\.\d+", text)
            if not any(a <= m.start() < b for a, b in code)]


@pytest.mark.slow  # four renders of the whole report
def test_an_edited_number_of_the_report_fails_the_check(tmp_path, capsys):
    root = _copy(tmp_path)
    text = (root / "REPORT.md").read_text()
    found = _numbers(text)
    assert len(found) > 100
    for m in (found[0], found[len(found) // 2], found[-1]):  # first, middle and last
        digits = m.group(0)
        edited = digits[:-1] + ("1" if digits[-1] != "1" else "2")
        (root / "REPORT.md").write_text(text[:m.start()] + edited + text[m.end():])
        assert main(["report", str(root), "--check"]) == 1
        out = capsys.readouterr().out
        assert edited in out and digits in out  # the diff shows both
    (root / "REPORT.md").write_text(text)
    assert main(["report", str(root), "--check"]) == 0


@pytest.mark.slow  # two renders
def test_report_writes_what_the_check_compares(tmp_path, capsys):
    root = _copy(tmp_path)
    (root / "REPORT.md").write_text("stale\n")
    assert main(["report", str(root)]) == 0
    assert (root / "REPORT.md").read_text() == render(root)
    assert main(["report", str(root), "--check"]) == 0


@pytest.mark.parametrize("text, typed", [
    ("LQR p+ is 25.22 kg m/s", ["25.22"]),
    ("at 9 heights and 1,702 states, -0.04 m, 1e-3 rad", ["9", "1,702", "-0.04", "1e-3"]),
    ("Fig. 4a, Figs. 4d-f, Eq. (15), Table I, Section IV-A, de Leva (1996), fig4a.pdf, RK4, DOP853", []),
    ("`dt = 0.001` in code, {{ r.fig4.wall_s | num(1) }} s, {% if x > 3 %}{% endif %}", []),
    ("## 3 strategies\n1. first\n```\n4.5\n```\n", []),
])
def test_bare_numbers_finds_the_numbers_typed_into_prose_and_only_those(text, typed):
    assert [number for _, number in bare_numbers(text)] == typed


def test_a_query_that_finds_no_single_row_names_the_folder_the_table_and_the_query():
    r = Results(RESULTS)
    with pytest.raises(ReportError, match=r"fig4/bounds has 0 rows with pose='effort', y_target=0.5, "):
        r.fig4.bound("effort", 0.5, "atr")
    with pytest.raises(ReportError, match="'nowhere' is no results folder"):
        r.nowhere.manifest
    with pytest.raises(ReportError, match="fig4 has no table 'bound'"):
        r.fig4.rows("bound")
    assert r.fig4.bound("effort", 0.76, "atr")["strategy"] == "atr"
    assert span([3.14159, 2.0], 2) == "2.00-3.14" and span([1.0, 1.0001], 2) == "1.00"
