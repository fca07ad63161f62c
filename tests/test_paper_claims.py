"""The paper's claims as checks (:mod:`balance_opt.report.comparison`): on the committed tables every
claim has a verdict and both sides, ``comparison.md`` is what the tables give, and on small hand-made
tables a verdict follows the data (no simulation)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
import yaml

from balance_opt.report.comparison import (
    CLAIMS,
    VERDICTS,
    check_claims,
    comparison_rows,
    count_line,
    headline_numbers,
    write_comparison,
)
from balance_opt.study.draw import study_numbers
from balance_opt.study.tables import read_study

RESULTS = Path(__file__).resolve().parents[1] / "results"
BEYOND = sorted(p for p in (RESULTS / "beyond").iterdir() if (p / "comparison.md").is_file())


def _numbers(root: Path, only: set[str] | None = None) -> dict[str, dict]:
    """The numbers of the studies of a results folder, from their tables (a suite's studies, or the one study;
    ``only``: the folders of these names alone)."""
    folders = sorted(p.parent for p in root.glob("*/manifest.json") if only is None or p.parent.name in only)
    folders = folders or [root]
    out = {}
    for f in folders:
        manifest, tables = read_study(f)
        out[manifest["name"]] = study_numbers(manifest, tables)
    return out


@pytest.fixture(scope="module")
def committed() -> dict[str, dict]:
    """The numbers of the paper suite's studies (studies/paper.yaml), from which results/comparison.md is
    written; the other study folders of results/ (viability) have their own comparison.md."""
    suite = yaml.safe_load((RESULTS.parent / "studies" / "paper.yaml").read_text())
    return _numbers(RESULTS, {Path(name).stem for name in suite["studies"]})


def _by_id(numbers: dict[str, dict]) -> dict:
    return {v.claim.id: v for v in check_claims(numbers)}


# ----------------------------------------------------------------- the committed tables

def test_every_claim_has_a_verdict_and_both_sides_on_the_committed_tables(committed):
    verdicts = check_claims(committed)
    assert {v.claim.id for v in verdicts} == {c.id for c in CLAIMS}  # the paper suite judges every claim
    for v in verdicts:
        assert v.status in VERDICTS, v
        assert v.claim.paper.strip() and v.ours.strip(), v
        assert bool(v.cause) == (v.status == "does not hold"), v  # a cause exactly where a claim fails


def test_the_claims_have_unique_ids_and_say_where_the_paper_states_them():
    ids = [c.id for c in CLAIMS]
    assert len(ids) == len(set(ids))
    assert all(re.fullmatch(r"(Figs?\. \d[a-f]?(-[a-f])?|Sec\. [IVX]+)", c.where) for c in CLAIMS), \
        [c.where for c in CLAIMS]


def test_the_count_line_matches_the_rows_of_the_committed_comparison():
    text = (RESULTS / "comparison.md").read_text()
    statuses = re.findall(r"^\| \*\*(holds|does not hold|not comparable)\*\* ", text, re.M)
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    assert len(statuses) == len(rows) - 2  # header and separator; one row per claim
    m = re.search(r"^(\d+) claims: (\d+) hold, (\d+) do not hold, (\d+) not comparable\.$", text, re.M)
    assert m, "no count line"
    total, hold, fail, nc = map(int, m.groups())
    assert (total, hold, fail, nc) == (len(statuses), statuses.count("holds"), statuses.count("does not hold"),
                                       statuses.count("not comparable"))
    assert all(line.count("|") == 4 for line in rows)  # three cells, no "|" inside one


def test_comparison_md_regenerated_from_the_committed_tables_equals_the_committed_file(committed, tmp_path):
    assert write_comparison(tmp_path, committed).read_text() == (RESULTS / "comparison.md").read_text()


OWN = [*BEYOND, RESULTS / "viability"]  # the study folders with a comparison.md of their own


@pytest.mark.parametrize("folder", OWN, ids=[p.name for p in OWN])
def test_the_beyond_comparisons_regenerated_equal_the_committed_files(folder, tmp_path):
    assert write_comparison(tmp_path, _numbers(folder)).read_text() == (folder / "comparison.md").read_text()


def test_numbers_read_back_from_numbers_json_give_the_same_comparison(committed, tmp_path):
    # the study runner writes numbers.json and builds comparison.md from the files it wrote
    back = {k: json.loads(json.dumps(v, indent=2, default=str)) for k, v in committed.items()}
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    assert write_comparison(tmp_path / "a", back).read_text() == write_comparison(tmp_path / "b", committed).read_text()


# ----------------------------------------------------------------- small hand-made tables

HEIGHTS = (0.66, 0.76, 0.86)
LQR = (20.0, -18.0)  # p+, p- of LQR at every pose
X_COM = {"effort": 0.025, "robust-lqr": 0.064, "robust-atr": 0.065, "robust-utr": 0.08}


def _pose(label: str, y: float) -> dict:
    crit, _, strategy = label.partition("-")
    effort = 3e4 * (1.0 - y) * (2.0 if crit == "robust" else 1.0)
    return {"pose": label, "criterion": crit, "strategy": strategy or None, "y_target": y, "q1": 0.3, "q2": 1.2,
            "q3": 1.5, "x_com": X_COM[label], "y_com": y, "effort": effort, "tau_ss1": -20.0, "tau_ss2": -98.0,
            "tau_ss3": -130.0, "task_status": "ok"}


def _bound(label: str, y: float, strategy: str, gain: float) -> dict:
    p, m = LQR[0] * (1 + gain), LQR[1] * (1 + gain)
    return {"pose": label, "y_target": y, "x_com": X_COM[label], "y_com": y, "effort": _pose(label, y)["effort"],
            "strategy": strategy, "locked": False, "p_plus": p, "p_minus": m, "smaller": min(p, -m), "tol": 0.01,
            "limit_plus_reason": "fall", "limit_minus_reason": "fall", "task_status": "ok"}


def _samples(strategy: str, push: float, overshoot: float) -> list[dict]:
    """A recovery from a push: the ankle angle swings out by 0.2 rad and back; with ``overshoot`` > 0 it
    then passes its setpoint by that fraction of the swing."""
    rows = []
    for k in range(401):
        t = 0.01 * k
        swing = 0.2 * math.sin(math.pi * t) if t <= 1.0 else 0.0  # out to 0.2 rad at 0.5 s, back at 1 s
        dip = -overshoot * 0.2 * math.sin(math.pi * (t - 1.0)) if 1.0 < t <= 2.0 else 0.0
        mode = 1 if t < 0.25 else 0
        rows.append({"pose": "effort", "y_target": 0.76, "strategy": strategy, "locked": False, "push": push, "t": t,
                     "q1": 0.3 + swing + dip, "q2": 1.2, "q3": 1.5, "tau1": -20.0, "tau2": -98.0, "tau3": -130.0,
                     "cop": 0.18 if mode else 0.05, "x_com": 0.025, "y_com": 0.76, "mode": mode})
    return rows


def _outcome(strategy: str, push: float, survived: bool, peak_tau1: float) -> dict:
    return {"pose": "effort", "y_target": 0.76, "x_com": 0.025, "y_com": 0.76, "strategy": strategy, "locked": False,
            "push_from": None, "push": push, "survived": survived, "reason": "survived" if survived else "fall",
            "t_fail": None if survived else 0.3, "last_switch_s": 0.25 if survived else None, "peak_cop": 0.18,
            "peak_tau1": peak_tau1, "task_status": "ok"}


def _tables(atr_scale: float = 1.0, overshoot: float = 0.0, peak: float = 190.0, tie: bool = False) -> dict:
    """Bounds with ATR's gains over LQR 20 %, 30 %, 38.5 % (times ``atr_scale``) and UTR's 10 %, 12 %, 15 %
    at every pose criterion, and one recovered ATR push at 40 kg m/s with its trajectory."""
    atr = [atr_scale * g for g in (0.20, 0.30, 0.385)]
    utr = (0.10, 0.12, 0.15)
    labels = list(X_COM)
    poses = [_pose(lb, y) for lb in labels for y in HEIGHTS]
    bounds = []
    for lb in labels:
        for i, y in enumerate(HEIGHTS):
            bounds += [_bound(lb, y, "lqr", 0.0), _bound(lb, y, "atr", 0.0 if tie and i == 0 else atr[i]),
                       _bound(lb, y, "utr", utr[i])]
    outcomes = [_outcome("lqr", 40.0, False, 210.0), _outcome("atr", 40.0, True, peak)]
    return {"poses": poses, "bounds": bounds, "outcomes": outcomes, "trajectories": _samples("atr", 40.0, overshoot),
            "maps": [], "tasks": []}


MANIFEST = {"name": "synthetic", "robot": {"foot": [-0.05, 0.2], "rot": [-0.04, 0.18]},
            "config": {"optimiser": {"sym_tol": 0.05}}}


def _judge(**kw) -> dict:
    return _by_id({"s": headline_numbers(_tables(**kw), MANIFEST)})


def test_scaling_atr_up_makes_the_gain_range_claim_hold():
    low = _judge()["fig4e-range"]
    assert low.status == "does not hold" and low.ours.startswith("10 % to 38 %")
    assert "the largest is 38 %, ATR's" in low.cause
    high = _judge(atr_scale=2.0)["fig4e-range"]  # ATR's gains 40 %, 60 %, 77 %: the paper's 10 % to 77 %
    assert high.status == "holds" and high.ours.startswith("10 % to 77 %") and not high.cause


def test_an_overshooting_trajectory_breaks_the_no_overshoot_claim():
    calm = _judge()["sec6-no-overshoot"]
    assert calm.status == "holds" and calm.ours.startswith("largest overshoot 0 %")
    wobbly = _judge(overshoot=0.3)["sec6-no-overshoot"]
    assert wobbly.status == "does not hold" and wobbly.ours.startswith("largest overshoot 30 %")
    assert "joint 1 passes its setpoint by 0.060 rad after an excursion of 0.200 rad" in wobbly.cause
    assert _judge(overshoot=0.05)["sec6-no-overshoot"].status == "holds"  # within the stated 10 %


def test_without_a_recovered_run_the_no_overshoot_claim_is_not_comparable():
    tables = _tables()
    tables["outcomes"][1] |= {"survived": False, "reason": "fall"}
    v = _by_id({"s": headline_numbers(tables, MANIFEST)})["sec6-no-overshoot"]
    assert v.status == "not comparable" and not v.cause


def test_the_peak_ankle_torque_claim_follows_the_outcomes():
    assert _judge(peak=190.0)["sec6-peak-ankle-torque"].status == "holds"
    far = _judge(peak=300.0)["sec6-peak-ankle-torque"]
    assert far.status == "does not hold" and "ATR's at 40 kg m/s" in far.cause
    assert "CoM down to y_CoM = 0.76 m" in far.cause  # the trajectory of that push is in the tables


def test_a_tie_with_lqr_breaks_the_outperform_claim_and_names_the_pair():
    assert _judge()["fig4-outperform"].status == "holds"
    tied = _judge(tie=True)["fig4-outperform"]
    assert tied.status == "does not hold"
    assert "ATR's p+ at 0.66 m at least steady-state effort poses (20.00 vs LQR's 20.00 kg m/s, both ended by fall)" \
        in tied.cause


def test_the_cop_and_the_switching_are_read_from_the_trajectory():
    v = _judge()
    assert v["fig5-cop-edge"].status == "holds"
    assert v["fig5-converge"].status == "holds" and "last switch 0.250 s" in v["fig5-converge"].ours
    assert v["sec6-no-chattering"].status == "holds"


def test_claims_whose_data_a_study_lacks_are_left_out(tmp_path):
    tables = _tables()
    only_bounds = tables | {"outcomes": [], "trajectories": []}
    ids = set(_by_id({"s": headline_numbers(only_bounds, MANIFEST)}))
    assert "fig4e-range" in ids and not ids & {"fig5-45", "sec6-no-overshoot", "sec6-peak-ankle-torque"}
    assert {"lqr-weights", "sec6-foot-size"} <= ids  # never in any table: listed as not comparable
    empty = {k: [] for k in tables}
    assert check_claims({"s": headline_numbers(empty, MANIFEST)}) == []
    text = write_comparison(tmp_path, {"s": headline_numbers(empty, MANIFEST)}).read_text()
    assert "(no number of the paper is computed by this study)" in text and "claims:" not in text


def test_the_rows_and_the_count_line_agree(tmp_path):
    numbers = {"s": headline_numbers(_tables(), MANIFEST)}
    verdicts = check_claims(numbers)
    text = write_comparison(tmp_path, numbers).read_text()
    assert len(comparison_rows(numbers)) == len(verdicts) == text.count("\n| **")
    assert count_line(verdicts) in text.splitlines()
    assert all(line.count("|") == 4 for line in text.splitlines() if line.startswith("| "))
