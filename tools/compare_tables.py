"""Compare the result tables of two study folders: text cells exactly, numbers by their largest difference.

    python tools/compare_tables.py OLD NEW [--tol 0.01]

Every ``tables/*.csv`` below OLD (task timings, ``tasks.csv``, left out) is read with its twin below NEW.
Prints, per table and numeric column, the largest absolute difference; exits 1 where a bound column
(``p_plus``, ``p_minus``) differs by more than ``--tol`` [kg m/s], another number by more than 1e-6 relative,
or a text cell, a row count or a header differs.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path


def number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--tol", type=float, default=0.01, help="bound tolerance [kg m/s]")
    args = ap.parse_args()
    bad = 0
    for old in sorted(args.old.rglob("tables/*.csv")):
        if old.name == "tasks.csv":
            continue
        rel = old.relative_to(args.old)
        new = args.new / rel
        if not new.exists():
            print(f"{rel}: missing in {args.new}")
            bad += 1
            continue
        a, b = (list(csv.reader(p.open())) for p in (old, new))
        if a[:1] != b[:1] or len(a) != len(b):
            print(f"{rel}: header or row count differs ({len(a)} vs {len(b)} rows)")
            bad += 1
            continue
        header, worst, text = a[0], {}, 0
        for ra, rb in zip(a[1:], b[1:]):
            for col, x, y in zip(header, ra, rb):
                fx, fy = number(x), number(y)
                if fx is None or fy is None or not (math.isfinite(fx) and math.isfinite(fy)):
                    text += x != y
                    continue
                d = abs(fx - fy)
                limit = args.tol if col.startswith(("p_plus", "p_minus")) else 1e-6 * max(1.0, abs(fx))
                worst[col] = max(worst.get(col, (0.0, False))[0], d), worst.get(col, (0.0, False))[1] or d > limit
        over = [c for c, (_, o) in worst.items() if o]
        diffs = ", ".join(f"{c} {d:.2g}" for c, (d, _) in worst.items() if d > 0) or "every number equal"
        print(f"{rel}: {len(a) - 1} rows; text cells differing: {text}; {diffs}"
              + (f"; OVER TOLERANCE: {', '.join(over)}" if over else ""))
        bad += bool(over) or text > 0
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
