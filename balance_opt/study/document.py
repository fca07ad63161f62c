"""The report of a results folder, generated from its tables: a Jinja2 template whose prose is written by
hand and whose every number is an expression over the folder's tables and manifests.

The template (``<root>/REPORT.md.j2``, which may include section templates from ``<root>/report/``)
is rendered with:

* ``r``: the :class:`Results` under the root: ``r.fig4`` or ``r["beyond/robots/beyond-human"]`` is a
  :class:`Folder` (a study folder with ``manifest.json`` and ``tables/*.csv``), whose :meth:`Folder.rows`,
  :meth:`Folder.one`, :meth:`Folder.bound` and :meth:`Folder.pose` query its tables;
* the filters of :data:`FILTERS` (``{{ x | num(2) }}``, ``{{ g | pct }}``, ``{{ n | count }}``, ...) and
  the functions of :data:`FUNCTIONS` (``gain(a, b)``, ``span(values, 2)``, ``kofn(k, n)``, ...);
* the named quantities of :mod:`balance_opt.study.quantities` (``q.<name>(r, ...)``), for what a
  template expression would not say clearly.

A number typed into the template's prose would drift from the tables; :func:`bare_numbers` finds
every one (outside expressions, code and the paper's own labels such as ``Fig. 4a`` or ``Eq. (15)``),
and the tests require there are none. :func:`render` writes nothing; the command ``balance-opt report``
writes ``REPORT.md`` or, with ``--check``, says where the committed one differs from what the tables give.
"""

from __future__ import annotations

import difflib
import re
from pathlib import Path
from typing import Any, Callable, Iterable

from balance_opt._util.textfiles import read_json
from balance_opt.study import quantities
from balance_opt.study.queries import ReportError, equal, gain, values, where

__all__ = ["TEMPLATE", "OUTPUT", "Folder", "Results", "FILTERS", "FUNCTIONS", "render", "differences",
           "bare_numbers", "template_text"]

TEMPLATE = "REPORT.md.j2"  # in the results root
OUTPUT = "REPORT.md"
class Folder:
    """One study folder: its manifest and tables, read once, and queries over them.

    Parameters
    ----------
    path : Path
        The folder (``manifest.json`` and ``tables/*.csv``).
    name : str
        How the template names it (in messages).
    """

    def __init__(self, path: Path, name: str):
        self.path, self.name = Path(path), name
        self._manifest: dict | None = None
        self._answers: dict[tuple, list[dict]] = {}
        self.tables = _Tables(self)

    @property
    def manifest(self) -> dict:
        """The folder's ``manifest.json`` (resolved config, robot, versions, machine, timings)."""
        if self._manifest is None:

            path = self.path / "manifest.json"
            if not path.is_file():
                raise ReportError(f"report: {self.name!r} is no results folder ({path} is missing)")
            self._manifest = read_json(path, "manifest", ReportError)
        return self._manifest

    @property
    def config(self) -> dict:
        """The study's resolved configuration (its YAML keys)."""
        return self.manifest["config"]

    @property
    def wall_s(self) -> float:
        """The run's wall time [s], from the manifest."""
        return float(self.manifest["timings"]["wall_s"])

    def rows(self, table: str, **where: Any) -> list[dict]:
        """The rows of ``table`` whose columns equal ``where`` (numbers to :data:`HEIGHT_TOL`)."""
        rows = self.tables[table]
        for key in where:
            if rows and key not in rows[0]:
                raise ReportError(f"report: {self.name}/{table} has no column {key!r}")
        try:  # a report asks the same questions many times: answer each once
            asked = (table, tuple(sorted(where.items())))
            hash(asked)
        except TypeError:
            return [row for row in rows if all(equal(row.get(k), v) for k, v in where.items())]
        if asked not in self._answers:
            self._answers[asked] = [row for row in rows if all(equal(row.get(k), v) for k, v in where.items())]
        return list(self._answers[asked])

    def one(self, table: str, **where: Any) -> dict:
        """The one row of ``table`` whose columns equal ``where``; a :class:`ReportError` where there is
        none or more than one."""
        found = self.rows(table, **where)
        if len(found) != 1:
            what = ", ".join(f"{k}={v!r}" for k, v in where.items())
            raise ReportError(f"report: {self.name}/{table} has {len(found)} rows with {what}, not one")
        return found[0]

    def column(self, table: str, name: str, **where: Any) -> list:
        """The values of column ``name`` of the rows of ``table`` matching ``where`` (None left out)."""
        return [row[name] for row in self.rows(table, **where) if row.get(name) is not None]

    def bound(self, pose: str, y: float, strategy: str, locked: bool = False) -> dict:
        """The bounds row of ``strategy`` at the pose of criterion ``pose`` at height ``y`` [m]."""
        return self.one("bounds", pose=pose, y_target=y, strategy=strategy, locked=locked)

    def pose(self, label: str, y: float) -> dict:
        """The poses row of criterion ``label`` (``effort``, ``robust-atr``, ...) at height ``y`` [m]."""
        return self.one("poses", pose=label, y_target=y)

    @property
    def heights(self) -> list[float]:
        """The study's CoM heights [m], ascending."""
        return sorted({row["y_target"] for row in self.tables["poses"]})


class _Tables(dict):
    """A folder's tables by name (``poses``, ``bounds``, ``outcomes``, ``trajectories``, ``maps``, ``tasks``),
    each read when first asked for (a report reads a few of a folder's tables; the maps are large)."""

    def __init__(self, folder: Folder):
        super().__init__()
        self.folder = folder

    def __missing__(self, name: str) -> list[dict]:
        from balance_opt.report.columns import SCHEMAS, TABLES
        from balance_opt.study.tables import read_table, table_file

        if name not in TABLES:
            raise ReportError(f"report: {self.folder.name} has no table {name!r}; the tables are {', '.join(TABLES)}")
        path = table_file(self.folder.path, name)
        sweep = self.folder.manifest.get("sweep")
        self[name] = read_table(path, SCHEMAS[name], sweep) if path is not None else []  # a device: refused there
        return self[name]

    def __contains__(self, name: object) -> bool:
        from balance_opt.report.columns import TABLES

        return name in TABLES


class Results:
    """Every results folder under a root, by its path relative to it (``r.fig4``, ``r["beyond/foot"]``)."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self._folders: dict[str, Folder] = {}

    def __getitem__(self, name: str) -> Folder:
        if name not in self._folders:
            self._folders[name] = Folder(self.root / name, name)
        return self._folders[name]

    def __getattr__(self, name: str) -> Folder:
        if name.startswith("_"):
            raise AttributeError(name)
        return self[name]

    @property
    def suite(self) -> dict:
        """The root's own ``manifest.json`` (a suite's: config, machine, timings)."""

        return read_json(self.root / "manifest.json", "manifest", ReportError)


# --------------------------------------------------------------------- formatting
def num(x: float, digits: int = 2) -> str:
    """``x`` with ``digits`` decimals (``-0.00`` written ``0.00``)."""
    text = f"{float(x):.{digits}f}"
    return text[1:] if re.fullmatch(r"-0\.?0*", text) else text


def pct(x: float, digits: int = 0) -> str:
    """A ratio as a percentage number (0.853 -> ``85``); the template writes the ``%``."""
    return num(100.0 * float(x), digits)


def sig(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits (``%g``)."""
    return f"{float(x):.{digits}g}"


def count(x: float | int) -> str:
    """A whole number with thousands separators (1702 -> ``1,702``)."""
    return f"{int(round(float(x))):,}"


def span(values: Iterable[float], digits: int = 2, scale: float = 1.0, sep: str = "-") -> str:
    """``min-max`` of ``values`` (times ``scale``) with ``digits`` decimals (one value: that value)."""
    vals = sorted(float(v) * scale for v in values)
    if not vals:
        raise ReportError("report: a span of no values")
    lo, hi = num(vals[0], digits), num(vals[-1], digits)
    return lo if lo == hi else f"{lo}{sep}{hi}"


def kofn(k: int, n: int) -> str:
    """``k of n``."""
    return f"{int(k)} of {int(n)}"


FILTERS: dict[str, Callable] = {"num": num, "pct": pct, "sig": sig, "count": count}
FUNCTIONS: dict[str, Callable] = {"gain": gain, "span": span, "kofn": kofn, "where": where, "values": values,
                                  "min": min, "max": max, "sum": sum, "len": len, "abs": abs, "sorted": sorted,
                                  "zip": zip, "round": round, "any": any, "all": all}


# ------------------------------------------------------------------------ render
def _environment(root: Path):
    import jinja2

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(root)), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True, autoescape=False)
    env.filters.update(FILTERS)
    env.globals.update(FUNCTIONS)
    return env


def render(root: str | Path, template: str = TEMPLATE) -> str:
    """The report text the template ``root/template`` gives from the results under ``root``.

    Raises
    ------
    ReportError
        Where the template names a folder, table, column or row the results do not hold, or is no
        valid template (the message names the template line).
    """
    import jinja2

    root = Path(root)
    if not (root / template).is_file():
        raise ReportError(f"report: no template {root / template}")
    try:
        return _environment(root).get_template(template).render(r=Results(root), q=quantities)
    except jinja2.TemplateSyntaxError as exc:
        raise ReportError(f"report: {exc.filename or template}, line {exc.lineno}: {exc.message}") from None
    except jinja2.UndefinedError as exc:
        raise ReportError(f"report: {template}: {exc.message}") from None


def differences(root: str | Path, template: str = TEMPLATE, output: str = OUTPUT) -> list[str]:
    """The unified diff (lines) between the committed ``root/output`` and what the tables give; [] where equal."""
    root = Path(root)
    rendered = render(root, template)
    committed = (root / output).read_text() if (root / output).is_file() else ""
    return list(difflib.unified_diff(committed.splitlines(), rendered.splitlines(), f"{output} (committed)",
                                     f"{output} (from the tables)", lineterm="", n=0))


# ----------------------------------------------------------------- bare numbers
_EXPRESSIONS = re.compile(r"\{\{.*?\}\}|\{%.*?%\}|\{#.*?#\}", re.S)
_FENCED = re.compile(r"^```.*?^```", re.S | re.M)
_CODE = re.compile(r"`[^`\n]*`")
# the paper's own labels, citations and names with digits in them (fig4a, RK4, DOP853, q_1, 2D)
_ALLOWED = re.compile(
    r"\bFigs?\.\s*\d+[a-f]?(?:\s*(?:-|–|,|and)\s*\d*[a-f]?)*"
    r"|\bEqs?\.\s*\(?\d+\)?(?:\s*(?:-|,|and)\s*\(?\d+\)?)*"
    r"|\bTable\s+[IVX]+\b|\bSection\s+[IVX]+(?:-[A-Z])?\b"
    r"|\(\s*(?:19|20)\d\d[a-z]?\s*\)|\b(?:19|20)\d\d[a-z]?(?=\))"
    r"|\b[A-Za-z_]+\d[A-Za-z0-9_]*\b|\b\d[dD]\b"
    r"|^\s*\d+\.\s"
    r"|^#+.*$", re.M)
_NUMBER = re.compile(r"(?<![A-Za-z_\d.])[-+]?(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?(?:[eE][-+]?\d+)?")


def bare_numbers(text: str) -> list[tuple[int, str]]:
    """Every number typed into a template's prose: (line, the number), outside expressions (``{{ }}``,
    ``{% %}``, ``{# #}``), code (inline and fenced), headings, list markers and the paper's own labels."""
    def blank(m: re.Match) -> str:
        return re.sub(r"[^\n]", " ", m.group(0))  # keep the line numbers

    for pattern in (_EXPRESSIONS, _FENCED, _CODE, _ALLOWED):
        text = pattern.sub(blank, text)
    found = []
    for number, line in enumerate(text.splitlines(), start=1):
        found += [(number, m.group(0)) for m in _NUMBER.finditer(line)]
    return found


def template_text(root: str | Path, template: str = TEMPLATE) -> dict[str, str]:
    """The text of the template and of every section template it may include (``root/report/*.j2``)."""
    root = Path(root)
    files = [root / template] + sorted((root / "report").glob("*.j2"))
    return {str(p.relative_to(root)): p.read_text() for p in files if p.is_file()}
