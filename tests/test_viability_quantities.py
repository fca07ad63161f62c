"""The report's viability quantities (balance_opt.study.quantities.viability_*) on hand-made tables: shares,
ties, failed tasks, the torque limits' drop and the viability-optimal pose per height."""

from __future__ import annotations

import pytest

from balance_opt.study import quantities as q
from balance_opt.study.queries import ReportError


class FakeFolder:
    """The part of a results folder the quantities read: ``rows(table, **where)`` and a name."""

    name = "fake"

    def __init__(self, rows):
        self._rows = rows

    def rows(self, table, **where):
        assert table == "viability"
        return [r for r in self._rows if all(r.get(k) == v for k, v in where.items())]


def _point(entry, pose, y, vp, vm, laws, status="ok"):
    base = {"viability": entry, "pose": pose, "y_target": y}
    rows = [base | {"law": "viability", "p_plus": vp, "p_minus": vm, "task_status": status,
                    "certified_by_plus": "tracking", "certified_by_minus": "atr", "gap_plus": 0.5, "gap_minus": None}]
    if status != "ok":
        return rows
    rows.append(base | {"law": "optimum", "p_plus": vp + 0.5, "p_minus": vm})
    rows += [base | {"law": k, "p_plus": p, "p_minus": m, "share_plus": p / vp, "share_minus": m / vm}
             for k, (p, m) in laws.items()]
    return rows


ROWS = (_point("free", "effort", 0.76, 80.0, -40.0, {"atr": (44.0, -20.0), "mnp": (52.0, -20.0)})
        + _point("free", "robust-atr", 0.76, 70.0, -50.0, {"atr": (56.0, -30.0), "mnp": (49.0, -35.0)})
        + _point("free", "effort", 0.86, 0.0, 0.0, {}, status="failed")
        + _point("limited", "effort", 0.76, 70.0, -33.0, {"atr": (40.0, -20.0), "mnp": (45.0, -20.0)}))


def test_the_points_give_each_strategys_share_and_count_ties_for_each():
    points = q.viability_points(FakeFolder(ROWS), "free")
    assert [(p["pose"], p["y"]) for p in points] == [("effort", 0.76), ("robust-atr", 0.76)]  # the failed one out
    first = points[0]
    assert first["share"]["mnp"] == pytest.approx((52 / 80, 20 / 40))
    assert first["best_plus"] == ["mnp"] and first["best_minus"] == ["atr", "mnp"]  # p- tied
    ext = q.viability_extremes(points, "minus")
    assert ext["wins"] == {"atr": 1, "mnp": 2}
    assert ext["low"]["pose"] == "effort" and ext["low"]["best_share"] == pytest.approx(0.5)
    assert ext["mean"] == pytest.approx((0.5 + 0.7) / 2)
    assert q.viability_failed(FakeFolder(ROWS), "free") == 1


def test_the_best_pose_per_height_and_the_torque_limits_drop():
    free = q.viability_points(FakeFolder(ROWS), "free")
    limited = q.viability_points(FakeFolder(ROWS), "limited")
    (best,) = q.viability_best_poses(free)
    assert (best["pose"], best["value"], best["effort"]) == ("robust-atr", 50.0, 40.0)
    drop = q.viability_drop(free, limited)
    assert drop == {"smaller": 2, "sides": 2, "largest": 10.0}


def test_a_missing_entry_or_side_is_a_report_error():
    with pytest.raises(ReportError, match="no finished task"):
        q.viability_points(FakeFolder(ROWS), "nothing")
    with pytest.raises(ReportError, match="'plus' or 'minus'"):
        q.viability_extremes(q.viability_points(FakeFolder(ROWS), "free"), "forward")
