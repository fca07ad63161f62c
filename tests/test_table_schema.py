"""The tables' descriptor (tables/datapackage.json): every column of every CSV file, in order, with its
type and unit, so that a reader needs no code of this package to know what a number means."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from balance_opt.report.columns import SCHEMAS, sweep_columns
from balance_opt.study.tables import DESCRIPTOR, data_package, read_csv, write_tables

RESULTS = Path(__file__).resolve().parents[1] / "results"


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
    assert fields["bounds"]["robot.rot[1]"]["type"] == "number" and fields["bounds"]["robot.rot[1]"]["unit"] == "m"
    assert fields["bounds"]["criteria.torque_limit"]["type"] == "string"  # a list, written as its JSON text


def test_a_table_read_back_holds_what_the_descriptor_types_say(tmp_path):
    root = RESULTS / "fig5" / "tables"
    rows = read_csv(root / "bounds.csv")
    package = data_package(3)
    types = {f["name"]: f["type"] for f in package["resources"][list(SCHEMAS).index("bounds")]["schema"]["fields"]}
    py = {"number": float, "integer": int, "boolean": bool, "string": str}
    for row in rows:
        for name, value in row.items():
            assert value is None or isinstance(value, py[types[name]]), name


def _fig5_rows():
    from balance_opt.study.tables import read_study

    return read_study(RESULTS / "fig5")


def test_a_large_table_as_parquet_reads_back_as_its_csv_does(tmp_path):
    pytest.importorskip("pyarrow")
    from balance_opt.study.tables import read_study, table_file, write_rows

    manifest, tables = _fig5_rows()
    n = len(manifest["robot"]["links"])
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    write_rows(tmp_path, n, tables, parquet_rows=1000)  # trajectories (8 x 4001 rows) as Parquet, the rest CSV
    assert table_file(tmp_path, "trajectories").suffix == ".parquet"
    assert table_file(tmp_path, "bounds").suffix == ".csv"
    package = json.loads((tmp_path / "tables" / DESCRIPTOR).read_text())
    formats = {r["name"]: r["format"] for r in package["resources"]}
    assert formats["trajectories"] == "parquet" and formats["bounds"] == "csv"
    _, back = read_study(tmp_path)
    for name in SCHEMAS:
        assert back[name] == tables[name], name  # every value, type and missing cell the same
    size = (tmp_path / "tables" / "trajectories.parquet").stat().st_size
    csv_size = (RESULTS / "fig5" / "tables" / "trajectories.csv").stat().st_size
    assert size < csv_size / 2
    # units travel with the Parquet columns too
    import pyarrow.parquet as pq

    schema = pq.read_schema(tmp_path / "tables" / "trajectories.parquet")
    assert schema.field("q1").metadata[b"unit"] == b"rad" and str(schema.field("mode").type) == "int64"
    # written again as CSV: the Parquet file goes, so no reader sees a stale table
    write_rows(tmp_path, n, tables)
    assert table_file(tmp_path, "trajectories").suffix == ".csv"
    assert not (tmp_path / "tables" / "trajectories.parquet").exists()


def test_a_damaged_parquet_table_is_refused_in_one_line(tmp_path):
    pytest.importorskip("pyarrow")
    from balance_opt.errors import ConfigError
    from balance_opt.study.tables import read_table

    bad = tmp_path / "bounds.parquet"
    bad.write_bytes(b"PAR1 not really")
    with pytest.raises(ConfigError, match=r"bounds.parquet: is not a readable Parquet table"):
        read_table(bad)


@pytest.mark.slow
def test_a_study_writes_its_large_tables_as_parquet_and_plots_from_them(tmp_path, capsys):
    pytest.importorskip("pyarrow")
    from balance_opt.cli.main import main
    from balance_opt.study.tables import read_study, table_file

    cfg = tmp_path / "s.yaml"
    cfg.write_text("study: s\nheights: [0.76]\nposes: [effort]\nsimulation: {horizon: 1.0}\n"
                   "trajectories: [{strategies: [atr], pushes: [10]}]\nfigures: [fig5]\ntables: {parquet_rows: 100}\n")
    assert main(["study", str(cfg), "--out", str(tmp_path / "out"), "--workers", "0"]) == 0
    out = tmp_path / "out"
    assert table_file(out, "trajectories").suffix == ".parquet" and table_file(out, "poses").suffix == ".csv"
    manifest, tables = read_study(out)
    assert "tables/trajectories.parquet" in manifest["tables"]
    assert len(tables["trajectories"]) > 100 and tables["trajectories"][0]["t"] == 0.0  # sampled every 5 ms
    assert main(["plot", str(out)]) == 0
    assert any(p.name.startswith("fig5") for p in (out / "figures").iterdir())


def test_parquet_rows_must_be_a_row_count(tmp_path, capsys):
    from balance_opt.cli.main import main

    cfg = tmp_path / "s.yaml"
    cfg.write_text("study: s\nheights: [0.76]\nposes: [effort]\ntables: {parquet_rows: -1}\n")
    assert main(["study", str(cfg), "--check"]) == 2
    assert "tables.parquet_rows" in capsys.readouterr().err
