"""Why the push just beyond each bound fails: counts over a study's bounds table.

For every row of ``<study>/tables/bounds.csv`` (unlocked, task ok) the robot of the study
is pushed with ``p_plus + delta`` and ``p_minus - delta`` at the row's pose (from
``tables/poses.csv``) under the row's strategy, with the study's settings and criteria,
and the failure reasons are counted per strategy and side.

    python results/scripts/failure_reasons.py results/fig4 [--delta 0.02]
"""

from __future__ import annotations

import argparse
import json
from collections import Counter

import numpy as np

from balance_opt import Model, Robot
from balance_opt import Criteria, Settings, Simulator
from balance_opt.study.tables import read_study


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder")
    ap.add_argument("--delta", type=float, default=0.02, help="push beyond the bound [kg m/s]")
    args = ap.parse_args()
    manifest, tables = read_study(args.folder)
    cfg = manifest["config"]
    model = Model(Robot.from_dict(manifest["robot"], source="manifest"))
    settings = Settings(**cfg["simulation"])
    criteria = Criteria(**(cfg["criteria"] | {"cop_in_rot": tuple(cfg["criteria"]["cop_in_rot"])}))
    n = model.n
    poses = {(r["pose"], r["y_target"]): np.array([r[f"q{i + 1}"] for i in range(n)]) for r in tables["poses"]}
    counts: dict[tuple[str, str], Counter] = {}
    for r in tables["bounds"]:
        if r["task_status"] != "ok" or r["locked"]:
            continue
        sim = Simulator(model, poses[(r["pose"], r["y_target"])], r["strategy"], settings, criteria)
        plus, minus = sim.outcomes([r["p_plus"] + args.delta, r["p_minus"] - args.delta])
        counts.setdefault((r["strategy"], "p+"), Counter())[plus.reason] += 1
        counts.setdefault((r["strategy"], "p-"), Counter())[minus.reason] += 1
    out = {f"{s} {side}": dict(c.most_common()) for (s, side), c in sorted(counts.items())}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
