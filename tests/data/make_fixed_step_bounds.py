"""The committed bounds at the fixed 1 ms RK4 step (``fixed_step_bounds.csv.gz``): every row of every
``tables/bounds.csv`` under a results tree, keyed by the row's conditions (study folder, sweep values, pose
kind, height, CoM, strategy, locked), with its tol, p+, p- and limits. Made from the tree committed before the
bounds of the continuous-time model became the default (``git worktree add /tmp/fixed 384bf61^``):

    python tests/data/make_fixed_step_bounds.py /tmp/fixed/results tests/data/fixed_step_bounds.csv.gz
"""

from __future__ import annotations

import csv
import gzip
import sys
from pathlib import Path

# columns of a bounds table that are results, not conditions
RESULTS = {"p_plus", "p_minus", "smaller", "J", "simulations", "monotone", "notes", "task_status", "task_reason",
           "effort", "tol"}


def row_key(row: dict) -> str:
    """The conditions of a bounds row, one string (results and limits left out)."""
    return ";".join(f"{k}={v}" for k, v in row.items() if k not in RESULTS and not k.startswith("limit_"))


def bound_rows(results: Path):
    """(study folder relative to the results tree's parent, row) of every bounds row that a task gave."""
    for path in sorted(results.rglob("tables/bounds.csv")):
        study = str(path.parent.parent.relative_to(results.parent))
        with path.open(newline="") as f:
            for row in csv.DictReader(f):
                if row.get("task_status", "ok") == "ok":
                    yield study, row


def main(results: str, out: str) -> None:
    fields = ["study", "key", "tol", "p_plus", "p_minus", "limit_plus_reason", "limit_minus_reason"]
    with gzip.open(out, "wt", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for study, row in bound_rows(Path(results)):
            w.writerow({"study": study, "key": row_key(row)} | {k: row[k] for k in fields[2:]})


if __name__ == "__main__":
    main(*sys.argv[1:])
