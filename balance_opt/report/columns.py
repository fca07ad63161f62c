"""The declared columns of every result table: names, types and units, shared by the writer
(:mod:`balance_opt.study.tables`) and every reader (figures, numbers, ``balance-opt plot``).

A column is a :class:`Column` (one name) or a :class:`PerIndex` family (``q1`` ... ``qn`` for the
``n`` links, ``joint0_x`` ... for the n+1 joints); a table's header for a robot of ``n`` links is
:meth:`Table.header`. Reading parses each cell by its column's declared type (an empty cell is
None); a column that the schema does not declare is refused, never guessed. Swept study keys
(``sweep:``) are columns declared by the study itself (:func:`sweep_columns`), ahead of the others.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from balance_opt.errors import ConfigError
from balance_opt.report.words import plain_unit, quantity

__all__ = ["Column", "PerIndex", "Table", "TABLES", "SCHEMAS", "parse_cell", "sweep_columns"]

TYPES = ("float", "int", "bool", "str")
FIELD_TYPES = {"float": "number", "int": "integer", "bool": "boolean", "str": "string"}  # Table Schema's names


def parse_cell(text: str, kind: str):
    """A cell written by the tables module, parsed as its declared ``kind``; '' is None."""
    if text == "":
        return None
    if kind == "float":
        return float(text)
    if kind == "int":
        return int(text)
    if kind == "bool":
        if text not in ("true", "false"):
            raise ValueError(f"{text!r} is not true or false")
        return text == "true"
    return text


@dataclass(frozen=True)
class Column:
    """One column: its name, type (float, int, bool, str) and unit ('' for none)."""

    name: str
    kind: str = "float"
    unit: str = ""

    def names(self, n: int) -> list[str]:
        return [self.name]


@dataclass(frozen=True)
class PerIndex:
    """A family of columns, one (or, with several formats, one of each) per link (``per="link"``:
    ``q1`` ... ``qn``) or per joint (``per="joint"``: indices 0 ... n, ankle first); each format
    places the index: ``q{}``, ``joint{}_x``."""

    fmts: tuple[str, ...]
    per: str = "link"
    kind: str = "float"
    unit: str = ""

    def indices(self, n: int) -> range:
        return range(1, n + 1) if self.per == "link" else range(n + 1)

    def names(self, n: int, fmt: str | None = None) -> list[str]:
        return [f.format(i) for i in self.indices(n) for f in self.fmts if fmt is None or f == fmt]

    def matches(self, name: str) -> bool:
        return any(re.fullmatch(re.escape(f).replace(r"\{\}", r"\d+"), name) for f in self.fmts)


@dataclass(frozen=True)
class Table:
    """A result table: its name (``tables/<name>.csv``) and declared columns, in order."""

    name: str
    columns: tuple

    def header(self, n: int, sweep: tuple[Column, ...] = ()) -> list[str]:
        """The column names for a robot of ``n`` links, after the swept keys' columns."""
        return [c.name for c in sweep] + [name for col in self.columns for name in col.names(n)]

    def kind_of(self, name: str, sweep: tuple[Column, ...] = ()) -> str:
        """The declared type of column ``name``; ConfigError for a column this table does not declare."""
        for col in (*sweep, *self.columns):
            if col.name == name if isinstance(col, Column) else col.matches(name):
                return col.kind
        raise ConfigError(f"table {self.name}: column {name!r} is not declared (written by another version? run "
                          f"the study again to rewrite its tables)")

    def fields(self, n: int, sweep: tuple[Column, ...] = ()) -> list[dict]:
        """The columns for a robot of ``n`` links as Table Schema fields (https://specs.frictionlessdata.io):
        ``name``, ``type`` (number, integer, boolean, string) and ``unit`` ('' for none)."""
        out = []
        for col in (*sweep, *self.columns):
            for name in col.names(n):
                out.append({"name": name, "type": FIELD_TYPES[col.kind], "unit": col.unit})
        return out

    def family(self, fmt: str) -> PerIndex:
        return next(c for c in self.columns if isinstance(c, PerIndex) and fmt in c.fmts)

    def names(self, fmt: str, n: int) -> list[str]:
        """The names of the per-link or per-joint columns written ``fmt`` (``q{}``) for ``n`` links."""
        return self.family(fmt).names(n, fmt)

    def links(self, fmt: str, row: dict) -> int:
        """The number of links n whose columns ``fmt`` a row (of this table, as read) holds, non-empty."""
        family, n = self.family(fmt), 0
        while all(row.get(name) is not None for name in family.names(n + 1, fmt)):
            n += 1
        return n


def _cols(*names: str, kind: str = "float", unit: str = "") -> tuple[Column, ...]:
    return tuple(Column(n, kind, unit) for n in names)


TASK_STATUS = _cols("task_status", "task_reason", kind="str")
LIMIT_FIELDS = ("reason", "t", "push", "residual_q", "residual_dq")
LIMITS = tuple(col for side in ("plus", "minus") for col in (
    Column(f"limit_{side}_reason", "str"), Column(f"limit_{side}_t", unit="s"),
    Column(f"limit_{side}_push", unit="kg m/s"), Column(f"limit_{side}_residual_q", unit="rad"),
    Column(f"limit_{side}_residual_dq", unit="rad/s")))

POSES = Table("poses", (
    *_cols("pose", "criterion", "strategy", kind="str"), Column("y_target", unit="m"),
    PerIndex(("q{}",), unit="rad"), *_cols("x_com", "y_com", unit="m"), Column("effort", unit="N^2 m^2"),
    PerIndex(("tau_ss{}",), unit="N m"), Column("solver_status", "str"),
    *_cols("iterations", "local_optima", "failed_starts", "evaluations", kind="int"),
    *_cols("opt_p_plus", "opt_p_minus", unit="kg m/s"), Column("scan_poses", "int"),
    *_cols("scan_p_plus", "scan_p_minus", unit="kg m/s"), Column("search_beats_scan", "bool"),
    PerIndex(("joint{}_x", "joint{}_y"), "joint", unit="m"), *TASK_STATUS))
BOUNDS = Table("bounds", (
    Column("pose", "str"), Column("y_target", unit="m"), *_cols("x_com", "y_com", unit="m"),
    Column("effort", unit="N^2 m^2"), Column("strategy", "str"), Column("locked", "bool"),
    *_cols("p_plus", "p_minus", "smaller", unit="kg m/s"), Column("J", unit="(kg m/s)^2"),
    Column("tol", unit="kg m/s"), Column("simulations", "int"), Column("monotone", "bool"), *LIMITS,
    Column("notes", "str"), *TASK_STATUS))
OUTCOMES = Table("outcomes", (
    Column("pose", "str"), Column("y_target", unit="m"), *_cols("x_com", "y_com", unit="m"),
    Column("strategy", "str"), Column("locked", "bool"), Column("push_from", "str"), Column("push", unit="kg m/s"),
    Column("survived", "bool"), Column("reason", "str"), Column("t_fail", unit="s"),
    *_cols("peak_cop", "cop_min", "cop_max", unit="m"), Column("last_switch_s", unit="s"),
    Column("effort", unit="N^2 m^2 s"), Column("effort_rel", unit="N^2 m^2 s"), Column("min_fy", unit="N"),
    *_cols("alpha_min", "alpha_max"), PerIndex(("peak_tau{}",), unit="N m"), *TASK_STATUS))
TRAJECTORIES = Table("trajectories", (
    Column("pose", "str"), Column("y_target", unit="m"), Column("strategy", "str"), Column("locked", "bool"),
    Column("push", unit="kg m/s"), Column("t", unit="s"), PerIndex(("q{}",), unit="rad"),
    PerIndex(("dq{}",), unit="rad/s"), PerIndex(("tau{}",), unit="N m"), PerIndex(("tau_default{}",), unit="N m"),
    *_cols("cop", "cop_default", unit="m"), *_cols("fx", "fy", unit="N"), *_cols("x_com", "y_com", unit="m"),
    Column("mode", "int"), Column("alpha")))
MAPS = Table("maps", (
    *_cols("map", "pose", kind="str"), Column("y_target", unit="m"), *_cols("strategy", "axis", kind="str"),
    Column("value"), Column("push", unit="kg m/s"), Column("reason", "str"),
    *_cols("p_plus", "p_minus", unit="kg m/s")))
# one row per viability entry, pose and height and per law: "viability" (the certified bound), "optimum" (the
# uncertified NLP optimum) and each strategy (its bound under the entry's criteria); share = p / p_viability
VIABILITY = Table("viability", (
    *_cols("viability", "pose", kind="str"), Column("y_target", unit="m"), *_cols("x_com", "y_com", unit="m"),
    Column("law", "str"), *_cols("p_plus", "p_minus", unit="kg m/s"), *_cols("share_plus", "share_minus"),
    *_cols("certified_by_plus", "certified_by_minus", kind="str"), *_cols("gap_plus", "gap_minus", unit="kg m/s"),
    *_cols("spread_plus", "spread_minus", unit="kg m/s"), Column("seconds", unit="s"), *TASK_STATUS))
# one row per mesh node of each side's certified optimal recovery (the trajectory the tracking law followed),
# to 10 significant digits; cop and fy are those its torques produce in its states (Eq. 3; for an impulse
# push, no external force). The rates are in the study's task store.
RECOVERIES = Table("recoveries", (
    *_cols("viability", "pose", kind="str"), Column("y_target", unit="m"), Column("side", "str"),
    Column("push", unit="kg m/s"), Column("t", unit="s"), PerIndex(("q{}",), unit="rad"),
    PerIndex(("tau{}",), unit="N m"), Column("cop", unit="m"), Column("fy", unit="N")))
TASKS = Table("tasks", (
    *_cols("id", "kind", "class", "key", "status", kind="str"), Column("cached", "bool"),
    Column("seconds", unit="s"), Column("reason", "str")))

SCHEMAS: dict[str, Table] = {t.name: t for t in (POSES, BOUNDS, OUTCOMES, TRAJECTORIES, MAPS, VIABILITY, RECOVERIES,
                                                   TASKS)}
TABLES = tuple(SCHEMAS)


def cell(value):
    """A swept value as a table holds it: a list (a weight diagonal, a matrix) or a mapping (a perturbation,
    a plant) as its compact JSON text."""
    import json

    return json.dumps(value, separators=(",", ":")) if isinstance(value, (list, dict)) else value


def sweep_columns(sweep: dict | None) -> tuple[Column, ...]:
    """The columns of a study's swept keys (its ``sweep`` mapping, key -> values), typed by their values;
    a number's unit is its key's (:func:`balance_opt.report.words.quantity`: ``robot.rot[1]`` in m)."""
    cols = []
    for key, values in (sweep or {}).items():
        values = [cell(v) for v in values]
        if all(isinstance(v, bool) for v in values):
            kind = "bool"
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            kind = "int"
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            kind = "float"
        else:
            kind = "str"
        unit = plain_unit(quantity(key)[1]) if kind in ("int", "float") else ""
        cols.append(Column(key, kind, "" if unit == "-" else unit))
    return tuple(cols)
