"""The report's controller-benchmark quantities (balance_opt.study.quantities.controllers_*) on hand-made
tables: conditions read from the swept columns, the per-case score (a law's min(p+, -p-) over the best law's
there), ranks, leads, what each law keeps of its nominal bound, compositions and shares of a viability bound."""

from __future__ import annotations

import json

import pytest

from balance_opt.study import quantities as q
from balance_opt.study.queries import ReportError

PULSE = json.dumps({"kind": "pulse", "duration": 0.02}, separators=(",", ":"))
IMPULSE = json.dumps({"kind": "impulse"}, separators=(",", ":"))
ERROR = json.dumps({"mass": 1.1, "com": 1.1}, separators=(",", ":"))


class FakeFolder:
    """The part of a results folder the quantities read: ``rows(table, **where)`` and a name."""

    name = "fake"

    def __init__(self, tables):
        self._tables = tables

    def rows(self, table, **where):
        return [r for r in self._tables.get(table, []) if all(r.get(k) == v for k, v in where.items())]


def _row(controller, strategy, y, pp, pm, push=IMPULSE, plant=None, delay=0.0, status="ok"):
    return {"controller": controller, "perturbation": push, "plant": plant, "simulation.delay": delay,
            "pose": "effort", "locked": False, "y_target": y, "strategy": strategy, "p_plus": pp, "p_minus": pm,
            "limit_plus_reason": "lift_off", "limit_minus_reason": "fall", "task_status": status}


def _robot(scale, y=0.76, delay_hits=()):
    """Every law of the benchmark at one height, nominal and with a delay (``delay_hits``: the laws whose
    bounds the delay halves)."""
    base = {("lqr", "lqr"): (25, -12), ("lqr", "atr"): (44, -21), ("lqr", "utr"): (40, -15), ("lqr", "mnp"): (52, -21),
            ("qp", "lqr"): (50, -22), ("dcm", "lqr"): (54, -23), ("hip", "lqr"): (56, -24)}
    rows = []
    for (c, s), (pp, pm) in base.items():
        rows.append(_row(c, s, y, scale * pp, scale * pm))
        k = 0.5 if c in delay_hits else 1.0
        rows.append(_row(c, s, y, k * scale * pp, k * scale * pm, delay=0.005))
    rows.append(_row("dcm", "atr", y, scale * 55, scale * -23))  # ATR on DCM: +1 forward, min unchanged
    rows.append(_row("dcm", "utr", y, scale * 54, scale * -25))  # UTR on DCM: -p- larger, min +2
    return rows


def test_the_condition_of_a_row_is_named_by_its_parts():
    assert q.CONDITIONS[0] == "nominal" and len(q.CONDITIONS) == 8
    folder = FakeFolder({"bounds": [_row("qp", "lqr", 0.76, 1, -1, push=PULSE, plant=ERROR, delay=0.005),
                                    _row("qp", "lqr", 0.76, 1, -1, plant=ERROR)]})
    assert set(k[2] for k in q.controllers_bounds(folder)) == {"pulse+error+delay", "error"}


def test_scores_ranks_and_what_a_law_keeps_over_two_robots():
    a = FakeFolder({"bounds": _robot(1.0, delay_hits=("dcm", "hip"))})
    b = FakeFolder({"bounds": _robot(2.0, delay_hits=("dcm", "hip"))})
    laws = {law["name"]: law for law in q.controllers_ranking([a, b])}
    assert list(laws) == ["LQR", "ATR", "UTR", "MNP", "QP", "DCM", "HIP"]
    # nominal: HIP's min(p+, -p-) = 24 is the best; MNP's 21 scores 21/24 on both robots
    assert laws["HIP"]["score"]["nominal"] == pytest.approx(1.0) and laws["HIP"]["rank"]["nominal"] == 1
    assert laws["MNP"]["score"]["nominal"] == pytest.approx(21 / 24)
    assert laws["HIP"]["first"]["nominal"] == 2 and laws["HIP"]["cases"]["nominal"] == 2
    # delayed: DCM and HIP are halved, so QP (22) leads and HIP keeps half of its nominal bound
    assert laws["QP"]["rank"]["delay"] == 1 and laws["HIP"]["retained"]["delay"] == pytest.approx(0.5)
    assert laws["QP"]["retained"]["delay"] == pytest.approx(1.0)
    assert laws["HIP"]["score"]["delay"] == pytest.approx(12 / 22)
    # a condition no table has: no score, no rank
    assert laws["QP"]["score"]["pulse"] is None and "pulse" not in laws["QP"]["rank"]


def test_a_failed_task_leaves_its_case_out():
    rows = _robot(1.0)
    rows = [dict(r, task_status="failed", p_plus=None, p_minus=None) if (r["controller"], r["strategy"],
            r["simulation.delay"]) == ("qp", "lqr", 0.0) else r for r in rows]
    laws = {law["name"]: law for law in q.controllers_ranking([FakeFolder({"bounds": rows})])}
    assert laws["QP"]["cases"]["nominal"] == 0 and laws["HIP"]["cases"]["nominal"] == 0  # the case needs all seven
    assert laws["HIP"]["cases"]["delay"] == 1


def test_compositions_reasons_and_a_folder_that_is_no_benchmark():
    folder = FakeFolder({"bounds": _robot(1.0)})
    comp = {c["name"]: c for c in q.controllers_compositions([folder])}
    assert comp["ATR on DCM"]["mean"] == pytest.approx(0.0) and comp["UTR on DCM"]["largest"] == pytest.approx(2.0)
    assert "MNP on QP" not in comp  # not computed: left out
    reasons = q.controllers_reasons([folder])
    assert reasons["QP"]["plus"] == {"lift_off": 1} and reasons["QP"]["minus"] == {"fall": 1}
    with pytest.raises(ReportError, match="no controller benchmark"):
        q.controllers_bounds(FakeFolder({"bounds": [{"pose": "effort", "locked": False, "strategy": "atr"}]}))


def test_shares_of_the_viability_bound_only_at_the_same_pose():
    folder = FakeFolder({"bounds": _robot(1.0) + _robot(1.0, y=0.86),
                         "poses": [{"pose": "effort", "y_target": 0.76, "x_com": 0.05},
                                   {"pose": "effort", "y_target": 0.86, "x_com": 0.05}]})
    viability = FakeFolder({
        "viability": [{"viability": "free", "law": "viability", "pose": "effort", "y_target": y, "p_plus": 80.0,
                       "p_minus": -40.0, "task_status": "ok"} for y in (0.76, 0.86)],
        "poses": [{"pose": "effort", "y_target": 0.76, "x_com": 0.05},
                  {"pose": "effort", "y_target": 0.86, "x_com": 0.06}]})  # another pose at 0.86 m
    (point,) = q.controllers_viability(folder, viability)
    assert point["y"] == 0.76 and point["share"]["MNP"] == pytest.approx((52 / 80, 21 / 40))


def test_the_ranking_figure_labels_each_cell_with_its_score_and_rank(tmp_path, monkeypatch):
    from balance_opt.report import benchmarkplots

    drawn = []
    real_save = benchmarkplots.save
    monkeypatch.setattr(benchmarkplots, "save", lambda fig, path, formats=None: drawn.append(fig)
                        or real_save(fig, path, formats))
    a = FakeFolder({"bounds": _robot(1.0, delay_hits=("dcm", "hip"))})
    ranking = q.controllers_ranking([a])
    files = benchmarkplots.draw_ranking(ranking, ("nominal", "delay", "pulse"), tmp_path / "ranking", note="a note")
    assert sorted(p.suffix for p in files) == [".pdf", ".png"] and all(p.stat().st_size > 0 for p in files)
    (fig,) = drawn
    ax = fig.axes[0]
    cells = [t.get_text() for t in ax.texts]
    hip = ranking[-1]
    assert cells[-2:] == ["1.00 (1)", f"{12 / 22:.2f} ({hip['rank']['delay']})"]  # HIP nominal, HIP delayed
    assert len(cells) == 7 * 2  # the pulse column has no score: left blank
    assert [t.get_text() for t in ax.get_yticklabels()] == [law["name"] for law in ranking]
    assert any("a note" in t.get_text() for t in fig.texts)
