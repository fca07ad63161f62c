"""The tidy result tables of a study (CSV, or Parquet for large ones), written and read by their declared columns
(:mod:`balance_opt.report.columns`): one row per pose, bound, simulated push, trajectory sample,
map cell and task. Numbers are written as their shortest repr, booleans as true/false, a
missing value as an empty cell."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from balance_opt._util.atomic import atomic_write
from balance_opt._util.confined import make_dirs
from balance_opt._util.textfiles import MAX_TABLE_BYTES, read_bytes, read_json
from balance_opt.analysis.recovery import recovery_samples
from balance_opt.dynamics.model import Model
from balance_opt.errors import ConfigError
from balance_opt.report.columns import (
    OUTCOMES,
    POSES,
    RECOVERIES,
    SCHEMAS,
    TABLES,
    TRAJECTORIES,
    Column,
    Table,
    parse_cell,
    sweep_columns,
)

__all__ = ["TABLES", "DESCRIPTOR", "data_package", "write_tables", "write_rows", "read_csv", "read_parquet",
           "read_table", "table_file", "read_study"]


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def _write_csv(path: Path, rows: list[dict], columns: list[str], root: Path | None = None) -> None:
    with atomic_write(path, newline="", root=root) as fh:  # no link below root followed
        w = csv.writer(fh)
        w.writerow(columns)
        for row in rows:
            w.writerow([_fmt(row.get(c)) for c in columns])


def read_csv(path: str | Path, table: Table | None = None, sweep: dict | None = None) -> list[dict]:
    """Rows of a table written by this module, each cell parsed by its declared type (empty: None).

    ``table``: its schema (default: the one its file name names); ``sweep``: the study's swept keys
    (key -> values), whose columns lead the table."""
    path = Path(path)
    table = table or SCHEMAS[path.stem]
    extra = sweep_columns(sweep)
    # a regular file of bounded size (a link planted in a results folder to /dev/zero is refused)
    data = read_bytes(path, MAX_TABLE_BYTES, "result table", ConfigError)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: is not a readable result table (not UTF-8 text)") from None
    with io.StringIO(text, newline="") as fh:
        reader = csv.DictReader(fh)
        try:
            kinds = {name: table.kind_of(name, extra) for name in reader.fieldnames or []}
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None
        rows = []
        for i, row in enumerate(reader):
            try:
                rows.append({k: parse_cell(v, kinds[k]) for k, v in row.items()})
            except (ValueError, KeyError, TypeError):
                raise ConfigError(f"{path}: row {i + 1} does not fit the declared columns of table {table.name} "
                                  f"(damaged? run the study again to rewrite its tables)") from None
        return rows


# ---------------------------------------------------------------------- rows
def _pose_row(rec, n: int) -> dict:
    m = rec.spec.meta
    row = {"pose": m["pose"], "criterion": m["criterion"], "strategy": m["pose_strategy"], "y_target": m["y_target"],
           "task_status": rec.status, "task_reason": rec.reason}
    r = rec.result
    if rec.status != "ok" or not r:
        return row
    row |= dict(zip(POSES.names("q{}", n), r["q"]))
    row |= {"x_com": r["com"][0], "y_com": r["com"][1], "effort": r["effort"]}
    row |= dict(zip(POSES.names("tau_ss{}", n), r["tau_ss"]))
    row |= {"solver_status": r["status"], "iterations": r["iterations"], "local_optima": len(r["optima"]),
            "failed_starts": len(r["failed_starts"]), "evaluations": r["evaluations"]}
    if r.get("bounds"):
        row |= {"opt_p_plus": r["bounds"]["p_plus"], "opt_p_minus": r["bounds"]["p_minus"]}
    cert = r.get("certificate")
    if cert:
        row |= {"scan_poses": cert["scan_poses"], "scan_p_plus": cert["scan_bounds"][0],
                "scan_p_minus": cert["scan_bounds"][1], "search_beats_scan": cert["search_beats_scan"]}
    xs, ys = POSES.names("joint{}_x", n), POSES.names("joint{}_y", n)
    for j, (x, y) in enumerate(r["joints"]):
        row |= {xs[j]: x, ys[j]: y}
    return row


def _limit_columns(side: str, limit: dict | None) -> dict:
    """bounds.csv's columns of what limits one side (:class:`balance_opt.bounds.result.Limit`): reason, time
    of the failure [s], the failing push [kg m/s] and, for not_recovered, the residual at the horizon."""
    if not limit:
        return {}
    res = limit.get("residual") or (None, None)
    values = (limit["reason"], limit.get("t_fail"), limit.get("push"), res[0], res[1])
    return {f"limit_{side}_{k}": v for k, v in zip(("reason", "t", "push", "residual_q", "residual_dq"), values)}


def _bound_row(rec, pose) -> dict:
    m = rec.spec.meta
    row = {"pose": m["pose"], "y_target": m["y_target"], "strategy": m["strategy"], "locked": m["locked"],
           "task_status": rec.status, "task_reason": rec.reason}
    if pose is not None:
        row |= {"x_com": pose["com"][0], "y_com": pose["com"][1], "effort": pose["effort"]}
    r = rec.result
    if rec.status == "ok" and r:
        row |= {k: r[k] for k in ("p_plus", "p_minus", "smaller", "J", "tol", "simulations", "monotone")}
        row["notes"] = "; ".join(r.get("notes") or [])
        for side in ("plus", "minus"):
            row |= _limit_columns(side, r.get(f"limit_{side}"))
    return row


def _outcome_row(rec, pose, n: int) -> dict:
    m = rec.spec.meta
    row = {"pose": m["pose"], "y_target": m["y_target"], "strategy": m["strategy"], "locked": m["locked"],
           "push_from": m["push_from"], "task_status": rec.status, "task_reason": rec.reason}
    if pose is not None:
        row |= {"x_com": pose["com"][0], "y_com": pose["com"][1]}
    r = rec.result
    if rec.status == "ok" and r:
        o = r["outcome"]
        row |= {k: o[k] for k in ("push", "survived", "reason", "t_fail", "peak_cop", "last_switch_s", "effort",
                                  "effort_rel", "min_fy")}
        row |= {"cop_min": o["cop_range"][0], "cop_max": o["cop_range"][1], "alpha_min": o["alpha_range"][0],
                "alpha_max": o["alpha_range"][1]}
        row |= dict(zip(OUTCOMES.names("peak_tau{}", n), o["peak_tau"]))
    return row


def _sample_rows(rec, n: int) -> list[dict]:
    r = rec.result
    if rec.status != "ok" or not r or "samples" not in r:
        return []
    m, s = rec.spec.meta, r["samples"]
    base = {"pose": m["pose"], "y_target": m["y_target"], "strategy": m["strategy"], "locked": m["locked"],
            "push": r["outcome"]["push"]}
    per_link = {name: TRAJECTORIES.names(f"{name}{{}}", n) for name in ("q", "dq", "tau", "tau_default")}
    rows = []
    for k in range(len(s["t"])):
        row = base | {"t": s["t"][k]}
        for name, cols in per_link.items():
            row |= dict(zip(cols, s[name][k]))
        row |= {"cop": s["cop"][k], "cop_default": s["cop_default"][k], "fx": s["grf"][k][0], "fy": s["grf"][k][1],
                "x_com": s["com"][k][0], "y_com": s["com"][k][1], "mode": s["mode"][k], "alpha": s["alpha"][k]}
        rows.append(row)
    return rows


def _map_rows(rec) -> list[dict]:
    """One row per map cell: the outcome reason of the push at the row's axis value."""
    m, r = rec.spec.meta, rec.result
    if rec.status != "ok" or not r:
        return []
    base = {"map": m["map"], "pose": m["pose"], "y_target": m["y_target"], "strategy": m["strategy"],
            "axis": m["axis"], "value": m["value"], "p_plus": r["p_plus"], "p_minus": r["p_minus"]}
    return [base | {"push": p, "reason": reason} for p, reason in zip(r["pushes"], r["reasons"])]


def _share(p: float | None, of: float | None) -> float | None:
    return None if p is None or not of else p / of


def _viability_rows(rec, pose) -> list[dict]:
    """The rows of one viability task: the certified bound, the NLP optimum and each strategy's bound."""
    m, r = rec.spec.meta, rec.result
    base = {"viability": m["viability"], "pose": m["pose"], "y_target": m["y_target"]}
    if pose:
        base |= {"x_com": pose["com"][0], "y_com": pose["com"][1]}
    if rec.status != "ok" or not r:
        return [base | {"law": "viability", "task_status": rec.status, "task_reason": rec.reason}]
    plus, minus = r["plus"], r["minus"]
    vp, vm = r["p_plus"], r["p_minus"]

    def spread(side):
        s = side.get("spread")
        return None if not s else s[1] - s[0]

    rows = [base | {"law": "viability", "p_plus": vp, "p_minus": vm, "share_plus": 1.0, "share_minus": 1.0,
                    "certified_by_plus": plus["certified_by"], "certified_by_minus": minus["certified_by"],
                    "gap_plus": plus["gap"], "gap_minus": minus["gap"], "spread_plus": spread(plus),
                    "spread_minus": spread(minus), "seconds": rec.seconds, "task_status": rec.status}]
    rows.append(base | {"law": "optimum", "p_plus": plus["nlp"], "p_minus": minus["nlp"],
                        "share_plus": _share(plus["nlp"], vp), "share_minus": _share(minus["nlp"], vm)})
    for name, b in r["strategies"].items():
        rows.append(base | {"law": name, "p_plus": b["p_plus"], "p_minus": b["p_minus"],
                            "share_plus": _share(b["p_plus"], vp), "share_minus": _share(b["p_minus"], vm)})
    return rows


RECOVERY_DIGITS = 10  # significant digits of the recoveries table's numbers: every node, at half the size


def _recovery_rows(rec, model) -> list[dict]:
    """Every mesh node of each side's certified recovery (its numbers to :data:`RECOVERY_DIGITS` significant
    digits), with the CoP and f_y its torques produce (``model``: the study robot's Model, or None to leave
    them empty; left empty too for a push other than an impulse, whose force acts on the robot during the
    recovery)."""
    m, r = rec.spec.meta, rec.result
    if rec.status != "ok" or not r or not r.get("recoveries"):
        return []

    def cut(v) -> float:
        return float(f"{float(v):.{RECOVERY_DIGITS}g}")

    rows = []
    for side, rc in r["recoveries"].items():
        if not rc:
            continue
        t = np.asarray(rc["t"], dtype=float)
        x = np.asarray(rc["x"], dtype=float)
        tau = np.asarray(rc["tau"], dtype=float)
        n = tau.shape[1]
        s = None
        if model is not None and m.get("push_kind", "impulse") == "impulse":
            s = recovery_samples(model, t, x, tau)
        base = {"viability": m["viability"], "pose": m["pose"], "y_target": m["y_target"], "side": side,
                "push": rc["push"]}
        q_names, tau_names = RECOVERIES.names("q{}", n), RECOVERIES.names("tau{}", n)
        for k in range(t.size):
            row = base | {"t": cut(t[k])} | {c: cut(v) for c, v in zip(q_names, x[k, :n])}
            row |= {c: cut(v) for c, v in zip(tau_names, tau[k])}
            if s is not None:
                row |= {"cop": cut(s["cop"][k]), "fy": cut(s["grf"][k, 1])}
            rows.append(row)
    return rows


def _task_row(rec) -> dict:
    return {"id": rec.spec.id, "kind": rec.spec.kind, "class": rec.spec.cost, "key": rec.key, "status": rec.status,
            "cached": rec.cached, "seconds": rec.seconds, "reason": rec.reason}


def _rows(records: list, n: int, robot=None) -> dict[str, list[dict]]:
    """Every table's rows (each row led by the swept values of its spec, if any); ``robot`` (a Robot, or
    None) gives the CoP of the viability recoveries."""
    by_id = {r.spec.id: r for r in records}
    model = None
    if robot is not None and any(r.spec.kind == "viability" and r.result for r in records):
        model = Model(robot)

    def pose_of(rec):
        r = by_id.get(rec.spec.meta.get("pose_id"))
        return r.result if r is not None and r.status == "ok" else None

    out: dict[str, list[dict]] = {name: [] for name in TABLES}
    for rec in records:
        sweep = rec.spec.meta.get("sweep") or {}
        kind = rec.spec.kind
        if kind == "pose":
            out["poses"].append(sweep | _pose_row(rec, n))
        elif kind == "bound":
            out["bounds"].append(sweep | _bound_row(rec, pose_of(rec)))
        elif kind == "trajectory":
            out["outcomes"].append(sweep | _outcome_row(rec, pose_of(rec), n))
            out["trajectories"] += [sweep | row for row in _sample_rows(rec, n)]
        elif kind == "map_row":
            out["maps"] += [sweep | row for row in _map_rows(rec)]
        elif kind == "viability":
            out["viability"] += [sweep | row for row in _viability_rows(rec, pose_of(rec))]
            out["recoveries"] += [sweep | row for row in _recovery_rows(rec, model)]
        out["tasks"].append(sweep | _task_row(rec))
    return out


def write_tables(folder: Path, n: int, records: list, sweep: dict | None = None,
                 parquet_rows: int | None = None, robot=None) -> dict[str, list[dict]]:
    """Write the tidy tables of a study of a robot of ``n`` links to ``folder/tables`` and their descriptor
    (:data:`DESCRIPTOR`); returns them as lists of rows.

    Parameters
    ----------
    folder : Path
        The study's folder. No symbolic link below it is followed (:class:`~balance_opt.errors.StoreError`
        naming it).
    n : int
        The number of links of the study's robot.
    records : list
        The runner's records of the study's specs.
    sweep : dict, optional
        The study's swept keys (key -> values), columns of every table.
    parquet_rows : int, optional
        A table of more rows than this is written as Parquet (``<name>.parquet``, needs pyarrow), the others
        as CSV; None [default]: every table as CSV. The other format's file of a table is removed.
    robot : Robot, optional
        The study's robot: the recoveries table's CoP and f_y come from its model (None [default]: those
        columns are left empty).

    Returns
    -------
    dict
        Table name -> rows (dicts of column -> value).
    """
    rows = _rows(records, n, robot)
    write_rows(folder, n, rows, sweep, parquet_rows)
    return rows


def write_rows(folder: Path, n: int, rows: dict[str, list[dict]], sweep: dict | None = None,
               parquet_rows: int | None = None) -> None:
    """Write tables given as rows (table name -> list of dicts) to ``folder/tables``, with their descriptor.

    Parameters
    ----------
    folder, n, sweep, parquet_rows
        As for :func:`write_tables`.
    rows : dict
        Every table's rows (a table missing here is written empty).
    """
    tables_dir = Path(folder) / "tables"
    make_dirs(tables_dir, Path(folder))
    extra = sweep_columns(sweep)
    rows = {name: rows.get(name, []) for name in SCHEMAS}
    formats = {}
    for name, table in SCHEMAS.items():
        big = parquet_rows is not None and len(rows[name]) > parquet_rows
        formats[name] = "parquet" if big else "csv"
        if big:
            _write_parquet(tables_dir / f"{name}.parquet", rows[name], table.fields(n, extra), Path(folder))
        else:
            _write_csv(tables_dir / f"{name}.csv", rows[name], table.header(n, extra), Path(folder))
        stale = tables_dir / f"{name}.{'csv' if big else 'parquet'}"
        if stale.is_file() and not stale.is_symlink():  # the table's earlier file in the other format
            stale.unlink()
    with atomic_write(tables_dir / DESCRIPTOR, root=Path(folder)) as fh:
        fh.write(json.dumps(data_package(n, extra, formats), indent=1))


ARROW_TYPES = {"number": "float64", "integer": "int64", "boolean": "bool_", "string": "string"}


def _arrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ConfigError("Parquet tables need pyarrow: pip install 'balance-opt[parquet]' (or write CSV: remove "
                          "tables.parquet_rows from the study)") from None
    return pa, pq


def _write_parquet(path: Path, rows: list[dict], fields: list[dict], root: Path) -> None:
    """One table as Parquet: a column per field, typed as declared, its unit in the field's metadata."""
    pa, pq = _arrow()
    schema = pa.schema([pa.field(f["name"], getattr(pa, ARROW_TYPES[f["type"]])(), nullable=True,
                                 metadata={"unit": f["unit"]}) for f in fields])
    columns = {}
    for f in fields:
        values = [row.get(f["name"]) for row in rows]
        if f["type"] == "number":
            values = [None if v is None or (isinstance(v, float) and not math.isfinite(v)) else float(v)
                      for v in values]
        elif f["type"] == "string":
            values = [None if v is None else str(v) for v in values]
        columns[f["name"]] = values
    table = pa.Table.from_pydict(columns, schema=schema)
    with atomic_write(path, root=root, binary=True) as fh:
        pq.write_table(table, fh)


def read_parquet(path: str | Path, table: Table | None = None, sweep: dict | None = None) -> list[dict]:
    """Rows of a table written as Parquet by this module, as :func:`read_csv` gives them (missing: None).

    Parameters
    ----------
    path : str or Path
        The ``tables/<name>.parquet`` file.
    table : Table, optional
        Its schema [default: the one its file name names].
    sweep : dict, optional
        The study's swept keys (key -> values), whose columns lead the table.

    Returns
    -------
    list of dict
    """
    path = Path(path)
    table = table or SCHEMAS[path.stem]
    extra = sweep_columns(sweep)
    _, pq = _arrow()
    data = read_bytes(path, MAX_TABLE_BYTES, "result table", ConfigError)  # a regular file of bounded size
    try:
        columns = pq.read_table(io.BytesIO(data)).to_pydict()
    except Exception as exc:  # noqa: BLE001 - pyarrow's errors for a damaged file are of several kinds
        raise ConfigError(f"{path}: is not a readable Parquet table ({type(exc).__name__}); run the study again "
                          f"to rewrite its tables") from None
    for name in columns:
        try:
            table.kind_of(name, extra)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None
    names = list(columns)
    count = len(columns[names[0]]) if names else 0
    return [{k: columns[k][i] for k in names} for i in range(count)]


def table_file(folder: str | Path, name: str) -> Path | None:
    """The file of table ``name`` in a study folder: ``tables/<name>.parquet`` or ``.csv``; None if neither.

    Parameters
    ----------
    folder : str or Path
        The study's folder.
    name : str
        The table (``bounds``, ``trajectories``, ...).

    Returns
    -------
    Path or None
    """
    for suffix in ("parquet", "csv"):
        path = Path(folder) / "tables" / f"{name}.{suffix}"
        if path.exists():
            return path
    return None


def read_table(path: str | Path, table: Table | None = None, sweep: dict | None = None) -> list[dict]:
    """Rows of a table file, CSV or Parquet by its suffix (:func:`read_csv`, :func:`read_parquet`).

    Parameters
    ----------
    path : str or Path
        ``tables/<name>.csv`` or ``tables/<name>.parquet``.
    table : Table, optional
        Its schema [default: the one its file name names].
    sweep : dict, optional
        The study's swept keys (key -> values).

    Returns
    -------
    list of dict
    """
    reader = read_parquet if Path(path).suffix == ".parquet" else read_csv
    return reader(path, table, sweep)


DESCRIPTOR = "datapackage.json"  # the tables' columns, types and units, beside them


def data_package(n: int, sweep: tuple[Column, ...] = (), formats: dict[str, str] | None = None) -> dict:
    """The descriptor of a study's tables (a Frictionless Tabular Data Package): per table its CSV file and
    every column's name, type and unit (``unit`` '' for none, a swept key's too), empty cells missing.

    Parameters
    ----------
    n : int
        The number of links of the study's robot (the per-link columns ``q1`` ... ``qn``).
    sweep : tuple of Column
        The swept keys' columns, which lead every table.
    formats : dict, optional
        Table name -> ``csv`` or ``parquet``, the format it is written in [default: every table CSV].

    Returns
    -------
    dict
        The descriptor, as written to ``tables/datapackage.json``.
    """
    formats = formats or {}

    def resource(name: str, table: Table) -> dict:
        kind = formats.get(name, "csv")
        schema: dict[str, Any] = {"fields": table.fields(n, sweep), "missingValues": [""]}
        res: dict[str, Any] = {"name": name, "path": f"{name}.{kind}", "profile": "tabular-data-resource",
                               "format": kind}
        if kind == "csv":
            res["encoding"] = "utf-8"
            schema |= {"trueValues": ["true"], "falseValues": ["false"]}
        return res | {"schema": schema}

    return {"profile": "tabular-data-package", "resources": [resource(name, t) for name, t in SCHEMAS.items()]}


def read_study(folder: str | Path) -> tuple[dict, dict[str, list[dict]]]:
    """The manifest and tables of a study folder."""
    folder = Path(folder)
    manifest = read_json(folder / "manifest.json", "manifest", ConfigError)
    sweep = manifest.get("sweep") if isinstance(manifest, dict) else None
    tables = {}
    for name in TABLES:
        path = table_file(folder, name)
        tables[name] = read_table(path, SCHEMAS[name], sweep) if path is not None else []
    return manifest, tables
