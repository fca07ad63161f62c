"""The tables' descriptor (tables/datapackage.json): every column of every CSV file, in order, with its
type and unit, so that a reader needs no code of this package to know what a number means."""

from __future__ import annotations

import csv
import json

import pytest

from balance_opt.report.columns import SCHEMAS, sweep_columns
from balance_opt.study.tables import DESCRIPTOR, data_package, read_csv, write_tables


@pytest.mark.parametrize("n", [1, 3, 5])
def test_the_descriptor_names_each_csv_column_in_order_with_its_unit(tmp_path, n):
    sweep = {"robot.rot[1]": [0.16, 0.18], "criteria.torque_limit": [[120, None, None]]}
    write_tables(tmp_path, n, [], sweep)
    package = json.loads((tmp_path / "tables" / DESCRIPTOR).read_text())
    assert package == data_package(n, sweep_columns(sweep))
    assert [r["name"] for r in package["resources"]] == list(SCHEMAS)
    for res in package["resources"]:
        with open(tmp_path / "tables" / res["path"], newline="") as fh:
            header = next(csv.reader(fh))
        fields = res["schema"]["fields"]
        assert [f["name"] for f in fields] == header
        assert {f["type"] for f in fields} <= {"number", "integer", "boolean", "string"}
    fields = {r["name"]: {f["name"]: f for f in r["schema"]["fields"]} for r in package["resources"]}
    assert fields["bounds"]["p_plus"]["unit"] == "kg m/s" and fields["bounds"]["strategy"]["type"] == "string"
    assert fields["trajectories"][f"q{n}"]["unit"] == "rad" and fields["trajectories"][f"dq{n}"]["unit"] == "rad/s"
    assert fields["poses"][f"joint{n}_x"]["unit"] == "m" and f"joint{n + 1}_x" not in fields["poses"]
    assert fields["outcomes"]["survived"]["type"] == "boolean"
    assert fields["bounds"]["robot.rot[1]"]["type"] == "number"
    assert fields["bounds"]["criteria.torque_limit"]["type"] == "string"  # a list, written as its JSON text


def test_a_table_read_back_holds_what_the_descriptor_types_say(tmp_path):
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "results" / "fig5" / "tables"
    rows = read_csv(root / "bounds.csv")
    package = data_package(3)
    types = {f["name"]: f["type"] for f in package["resources"][list(SCHEMAS).index("bounds")]["schema"]["fields"]}
    py = {"number": float, "integer": int, "boolean": bool, "string": str}
    for row in rows:
        for name, value in row.items():
            assert value is None or isinstance(value, py[types[name]]), name
