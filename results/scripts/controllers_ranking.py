"""The controller benchmark's figure: each law's mean score per condition, over the robots of the suite.

Reads the bounds of ``results/beyond/controllers/controllers-*`` (``studies/beyond/controllers.yaml``) and
writes ``results/beyond/controllers/figures/ranking.pdf`` and ``.png``:

    python results/scripts/controllers_ranking.py [results/beyond/controllers]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from balance_opt.report.benchmarkplots import draw_ranking
from balance_opt.study import quantities as q
from balance_opt.study.document import Folder


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("suite", nargs="?", default="results/beyond/controllers", help="the suite's results folder")
    args = ap.parse_args(argv)
    suite = Path(args.suite)
    folders = [Folder(p, p.name) for p in sorted(suite.glob("controllers-*")) if (p / "manifest.json").is_file()]
    if not folders:
        ap.error(f"{suite} holds no controllers-* study folder; run balance-opt study studies/beyond/controllers.yaml")
    ranking = q.controllers_ranking(folders)
    cases = ranking[0]["cases"]["nominal"]
    robots = ", ".join(f.manifest["robot"]["name"] for f in folders)
    note = (f"{cases} cases per condition: the least-effort poses of {robots} at their heights; a case's score is "
            f"a law's min(p+, -p-) over the best of the {len(ranking)} laws' there (results/REPORT.md)")
    for path in draw_ranking(ranking, q.CONDITIONS, suite / "figures" / "ranking", note=note):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
