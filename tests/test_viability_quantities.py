"""The report's viability quantities (balance_opt.study.quantities.viability_*) on hand-made tables: shares,
ties, failed tasks, the torque limits' drop and the viability-optimal pose per height."""

from __future__ import annotations

import math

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


def _motion(side, toe, heel, toe_first, heel_first, dev, signed, fy_min=400.0):
    return {"side": side, "toe_time": toe, "heel_time": heel, "toe_first": toe_first, "heel_first": heel_first,
            "last_edge": 2.4, "peak_dev": dev, "peak_signed": signed, "peak_tau": [100.0, 200.0, 300.0],
            "horizon": 2.5, "lead_joint": max(range(3), key=lambda j: dev[j]) + 1, "fy_range": (fy_min, 2000.0),
            "fy_share": (fy_min / 800.0, 2.5)}


def test_the_motion_summary_takes_the_toe_for_forward_pushes_and_the_heel_for_backward_ones():
    motions = [_motion("plus", 2.0, 0.3, 0.0, 2.1, [0.4, 1.1, 1.55], [-0.4, -1.1, 1.55], fy_min=1.0),
               _motion("plus", 1.8, 0.0, 0.0, None, [0.2, 0.5, 0.9], [0.2, -0.5, 0.9]),
               _motion("minus", 0.1, 2.2, 2.3, 0.0, [0.5, 1.55, 0.7], [0.5, 1.55, -0.7])]
    s = q.viability_motion_summary(motions, reach=1.5508)
    assert s["push_edge"] == pytest.approx(2.0)  # the toe's 2.0 and 1.8 and the heel's 2.2: median 2.0
    assert s["far_edge"] == pytest.approx(0.1)  # the heel's 0.3 and 0.0 and the toe's 0.1
    assert s["far_used"] == 2 and s["far_first"] == pytest.approx(2.2)  # 2.1 (heel) and 2.3 (toe)
    assert s["at_reach"] == [0, 1, 1] and s["any_at_reach"] == 2
    assert s["lead"] == {3: 2, 2: 1}
    assert s["signed"]["plus"] == pytest.approx([-0.1, -0.8, 1.225]) and s["signed"]["minus"][2] == -0.7
    assert s["low_fy"] == 1 and s["fy_min"] == 1.0


def test_the_reach_is_the_fall_angle_less_the_margin_at_least_half_of_it():
    from balance_opt.viability.options import ViabilitySearch

    assert ViabilitySearch().reach(math.pi / 2) == pytest.approx(math.pi / 2 - 0.02)
    assert ViabilitySearch(angle_margin=0.5).reach(0.6) == pytest.approx(0.3)
