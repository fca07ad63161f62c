"""Named quantities of a report (:mod:`balance_opt.study.document`): what a template expression would not
say clearly, computed from a results folder's tables. Each takes a results folder (a
:class:`~balance_opt.study.document.Folder`: the template passes ``r.fig4``, ...) and returns numbers or
rows; the template formats them."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from balance_opt.analysis.recovery import EDGE, motion_features
from balance_opt.report.rows import recoveries, runs_at_bounds, setpoint, trajectories
from balance_opt.study.queries import ReportError, gain, where
from balance_opt.viability.options import ViabilitySearch

__all__ = ["gains_over", "limit_reasons", "side_value",
           "why_paper", "why_unsettled", "why_gains", "why_where", "why_sign_order", "why_own", "why_effort",
           "why_variant", "why_switches", "why_lowest", "maps_cells", "maps_reasons", "maps_beyond_grid",
           "paper_setup", "paper_lqr_weights", "paper_search_constants", "paper_certificate", "paper_clean_heights",
           "paper_side_gaps", "paper_task_times", "paper_robust_times",
           "beyond_row", "beyond_rows", "beyond_robot", "beyond_person", "beyond_claim", "beyond_spread",
           "beyond_foot_edges", "beyond_foot_side", "beyond_torque_limits", "beyond_torque_onset",
           "beyond_minus_moved", "beyond_moved", "beyond_reasons", "beyond_weight", "beyond_com_pull",
           "beyond_durations", "beyond_push_points",
           "viability_points", "viability_failed", "viability_extremes", "viability_best_poses", "viability_drop",
           "viability_motions", "viability_motion_summary", "viability_reach", "viability_compare",
           "controllers_law_name", "controllers_bounds", "controllers_ranking", "controllers_at", "controllers_reasons",
           "controllers_compositions", "controllers_viability", "controllers_same", "controllers_none"]

Folder = Any  # a balance_opt.study.document.Folder (that module imports this one)


def side_value(row: dict, side: str) -> float:
    """The bound of ``side`` (``plus``: p+, ``minus``: p-) of a bounds row [kg m/s]."""
    return float(row["p_plus"] if side == "plus" else row["p_minus"])


def gains_over(folder: Folder, pose: str, strategy: str, side: str, reference: str = "lqr",
               locked: bool = False) -> list[float]:
    """Per height, the gain |p_strategy| / |p_reference| - 1 of one side at the poses of criterion ``pose``
    (``locked``: the strategy on the joint-locked model, the reference unlocked), ascending in height."""
    out = []
    for y in folder.heights:
        mine = folder.bound(pose, y, strategy, locked)
        base = folder.bound(pose, y, reference)
        out.append(gain(side_value(mine, side), side_value(base, side)))
    return out


def limit_reasons(folder: Folder, strategy: str, side: str | None = None, locked: bool = False,
                  pose: str | None = None) -> Counter:
    """How often each reason limits the bounds of ``strategy`` (one side, or both), over every pose of the
    folder (or of criterion ``pose``): a Counter of reason names."""
    rows = folder.rows("bounds", strategy=strategy, locked=locked, **({} if pose is None else {"pose": pose}))
    sides = ("plus", "minus") if side is None else (side,)
    return Counter(row[f"limit_{s}_reason"] for row in rows for s in sides if row.get(f"limit_{s}_reason"))


# ----------------------------------------------- why the numbers differ (why_*) and the maps (maps_*)
def why_paper() -> dict:
    """The numbers the paper states (Giftthaler & Byl), beside which the report puts ours: not computed,
    quoted, each from where the paper says it.

    Returns
    -------
    dict
        ``gains`` (smallest, largest relative gain of ATR/UTR over LQR over Figs. 4d-f: abstract and
        Section V), ``gains_4d`` and ``gains_4e`` (the same per figure), ``gain_4f`` (largest gain, Fig. 4f),
        ``own_utr`` and ``own_atr`` (range of each strategy's gain at its own robust poses, Fig. 4c),
        ``locked`` (smallest gain of joint-locked ATR over unlocked LQR, Fig. 7a), ``switch_earlier``
        (how much earlier UTR switches back than ATR in Fig. 5b [s]), ``peak_ankle_torque`` (the largest
        ankle torque of all its simulations, "close to" [N m]) and ``utr_exception`` (the y_CoM interval
        [m] where, by the paper, UTR is not more robust than ATR to positive pushes). Gains are ratios
        (0.10 is 10 %).
    """
    return {"gains": (0.10, 1.49), "gains_4d": (0.10, 0.77), "gains_4e": (0.10, 0.77), "gain_4f": 1.49,
            "own_utr": (0.39, 0.57), "own_atr": (0.51, 0.74), "locked": 0.46, "switch_earlier": 0.05,
            "peak_ankle_torque": 200.0, "utr_exception": (0.90, 0.96)}


def why_unsettled(folder: Folder, strategy: str = "lqr", locked: bool = False) -> list[tuple[str, float]]:
    """The (pose criterion, height [m]) pairs at which a bound of ``strategy`` ends because the push just
    beyond it does not settle by the horizon (``not_recovered``, either side): for LQR, the poses where
    the success test rather than the RoT decides the bounds (defect 1 of the report)."""
    pairs = {(row["pose"], row["y_target"]) for row in folder.rows("bounds", strategy=strategy, locked=locked)
             if "not_recovered" in (row.get("limit_plus_reason"), row.get("limit_minus_reason"))}
    return sorted(pairs, key=lambda p: (p[1], p[0]))


def why_gains(folder: Folder, poses: tuple = ("effort", "robust-atr", "robust-utr"),
              strategies: tuple = ("atr", "utr"), sides: tuple = ("plus", "minus"), reference: str = "lqr",
              skip: tuple | list = ()) -> list[dict]:
    """Every relative gain |p_strategy| / |p_reference| - 1 of one side at one pose (Figs. 4d-f).

    Parameters
    ----------
    poses, strategies, sides
        The pose criteria, strategies and sides (``plus``, ``minus``) to take.
    skip
        (pose criterion, height [m]) pairs left out (e.g. :func:`why_unsettled`).

    Returns
    -------
    list of dict
        ``pose``, ``y`` [m], ``strategy``, ``side``, ``gain`` (ratio), ``p`` and ``p_ref`` [kg m/s], in
        ascending order of gain.
    """
    skipped = {(p, round(float(y), 9)) for p, y in skip}
    out = []
    for pose in poses:
        for y in folder.heights:
            if (pose, round(float(y), 9)) in skipped:
                continue
            base = folder.bound(pose, y, reference)
            for strategy in strategies:
                mine = folder.bound(pose, y, strategy)
                for side in sides:
                    a, b = side_value(mine, side), side_value(base, side)
                    out.append({"pose": pose, "y": y, "strategy": strategy, "side": side, "gain": gain(a, b),
                                "p": a, "p_ref": b})
    return sorted(out, key=lambda g: g["gain"])


def why_where(folder: Folder, strategy: str, reason: str, side: str | None = None,
              locked: bool = False) -> list[dict]:
    """Where the first failing push just beyond a bound of ``strategy`` ends by ``reason``: one dict
    (``pose``, ``y`` [m], ``side``) per such bound, over every pose of the folder."""
    sides = ("plus", "minus") if side is None else (side,)
    return [{"pose": row["pose"], "y": row["y_target"], "side": s}
            for row in folder.rows("bounds", strategy=strategy, locked=locked) for s in sides
            if row.get(f"limit_{s}_reason") == reason]


def why_sign_order(folder: Folder, pose: str, side: str, a: str = "atr", b: str = "utr") -> dict:
    """Per height, which of two strategies takes the larger push of one side at the poses of criterion
    ``pose``: ``{"a": [heights], "b": [heights], "tie": [heights], "n": number of heights}``; a tie where
    the two bounds differ by no more than the bisection tolerance ``tol`` [kg m/s] of the rows."""
    out: dict = {"a": [], "b": [], "tie": [], "n": 0}
    for y in folder.heights:
        ra, rb = folder.bound(pose, y, a), folder.bound(pose, y, b)
        pa, pb = abs(side_value(ra, side)), abs(side_value(rb, side))
        tol = max(float(ra.get("tol") or 0.0), float(rb.get("tol") or 0.0))
        out["tie" if abs(pa - pb) <= tol else ("a" if pa > pb else "b")].append(y)
        out["n"] += 1
    return out


def why_own(folder: Folder, strategy: str, reference: str = "lqr") -> list[dict]:
    """Each height's bounds of ``strategy`` at its own robust pose against ``reference`` at its own (Fig. 4c).

    Returns
    -------
    list of dict
        ``y`` [m], ``smaller`` and ``smaller_ref`` (min(p+, -p-) [kg m/s]), ``gain`` (ratio
        smaller / smaller_ref - 1), ``asymmetry`` (|p+ + p-| of the strategy's own pose [kg m/s]),
        ``p_plus``, ``p_minus`` [kg m/s], ascending in height.
    """
    out = []
    for y in folder.heights:
        mine = folder.bound(f"robust-{strategy}", y, strategy)
        base = folder.bound(f"robust-{reference}", y, reference)
        out.append({"y": y, "smaller": float(mine["smaller"]), "smaller_ref": float(base["smaller"]),
                    "gain": gain(mine["smaller"], base["smaller"]),
                    "asymmetry": abs(float(mine["p_plus"]) + float(mine["p_minus"])),
                    "p_plus": float(mine["p_plus"]), "p_minus": float(mine["p_minus"])})
    return out


def why_effort(folder: Folder, strategy: str = "atr", reference: str = "lqr") -> list[dict]:
    """Recovery effort of the locked ``strategy`` over the unlocked ``reference`` (Fig. 7b), per height,
    from the outcomes of the pushes taken from a bound (rows with ``push_from``).

    Returns
    -------
    list of dict
        ``y`` [m], ``push`` [kg m/s], ``effort`` (ratio of the integrals of squared torques) and
        ``effort_rel`` (the same ratio above steady state, of the integrals of |tau - Phi(q_ref)|^2),
        ascending in height.
    """
    out = []
    for y in folder.heights:
        mine = [r for r in folder.rows("outcomes", y_target=y, strategy=strategy, locked=True) if r.get("push_from")]
        base = [r for r in folder.rows("outcomes", y_target=y, strategy=reference, locked=False)
                if r.get("push_from")]
        if mine and base:
            out.append({"y": y, "push": float(base[0]["push"]),
                        "effort": float(mine[0]["effort"]) / float(base[0]["effort"]),
                        "effort_rel": float(mine[0]["effort_rel"]) / float(base[0]["effort_rel"])})
    return out


def why_variant(folder: Folder, value: Any, strategy: str, table: str = "outcomes") -> dict:
    """The row of ``table`` of ``strategy`` in a one-key sweep folder (``beyond/fig5_claim/*``) at the
    swept key's ``value`` (numbers to the report's tolerance)."""
    key = next(iter(folder.config["sweep"]))
    found = where(folder.rows(table, strategy=strategy), **{key: value})
    if len(found) != 1:
        raise ReportError(f"report: {folder.name}/{table} has {len(found)} rows of {strategy} with {key}={value!r}")
    return found[0]


def why_switches(folder: Folder, strategy: str, push: float, locked: bool = False) -> list[dict]:
    """The samples of a recorded trajectory (Fig. 5) where the control mode changes: ``t`` [s] and the
    new ``mode`` (1: the strategy holds the CoP on the RoT edge, 0: the default law), in time order."""
    rows = sorted(folder.rows("trajectories", strategy=strategy, push=push, locked=locked), key=lambda r: r["t"])
    return [{"t": float(b["t"]), "mode": int(b["mode"])} for a, b in zip(rows, rows[1:]) if a["mode"] != b["mode"]]


def why_lowest(folder: Folder, strategy: str, push: float, locked: bool = False) -> dict:
    """The sample of a recorded trajectory with the lowest CoM (``y_com`` [m], ``t`` [s], ...)."""
    return min(folder.rows("trajectories", strategy=strategy, push=push, locked=locked), key=lambda r: r["y_com"])


def maps_cells(folder: Folder, strategy: str) -> int:
    """How many cells (push, push point height) the survival map of ``strategy`` has."""
    return len(folder.rows("maps", strategy=strategy))


def maps_reasons(folder: Folder, strategy: str, sign: int) -> Counter:
    """How the failed cells of the survival map of ``strategy`` end, for pushes of one sign (+1 forward,
    -1 backward): a Counter of reason names (``survived`` left out)."""
    return Counter(row["reason"] for row in folder.rows("maps", strategy=strategy)
                   if row["reason"] != "survived" and float(row["push"]) * sign > 0)


def maps_beyond_grid(folder: Folder, strategy: str, side: str = "plus") -> float | None:
    """The highest push point height [m] at which the bisected bound of ``side`` of the map row of
    ``strategy`` lies beyond the grid's largest push of that sign (every push of the row survived), or
    None where no row's does."""
    rows = folder.rows("maps", strategy=strategy)
    if not rows:
        return None
    sign = 1.0 if side == "plus" else -1.0
    edge = max(sign * float(r["push"]) for r in rows)
    heights = [float(r["value"]) for r in rows
               if r.get(f"p_{side}") is not None and sign * float(r[f"p_{side}"]) > edge]
    return max(heights) if heights else None


# ------------------------------------- the report's first sections and the paper's table (paper_*)
def paper_setup() -> dict:
    """The paper's numbers of its set-up that the report quotes beside the study's (not computed:
    quoted from Giftthaler & Byl; :func:`why_paper` holds its results).

    Returns
    -------
    dict
        ``heights`` (lowest, highest y_CoM [m] of its poses, Section IV-A), ``lqr`` (its LQR weights,
        Section II: ``state`` on each joint angle, ``rate`` on each joint rate, ``torque`` on each
        torque [-]), ``fig5_push`` (the push of Fig. 5 [kg m/s]) and ``fig5_height`` (its y_CoM [m]).
    """
    return {"heights": (0.56, 0.96), "lqr": {"state": 1.0, "rate": 0.0, "torque": 0.1},
            "fig5_push": 45.0, "fig5_height": 0.76}


def paper_lqr_weights(folder: Folder) -> dict:
    """The diagonals of the LQR weights a study used: its ``lqr.Q`` and ``lqr.R`` where it sets them,
    else the paper's (:func:`paper_setup`; what :class:`balance_opt.options.LQRDesign` takes for none).

    Returns
    -------
    dict
        ``Q`` (2n values on (q, dq)), ``R`` (n values on the torques) [-], ``coordinates`` (what they
        weigh) and ``paper`` (True where the study took the paper's).
    """
    import numpy as np

    n = len(folder.manifest["robot"]["links"])
    lqr = folder.config.get("lqr") or {}
    paper = paper_setup()["lqr"]

    def diagonal(w, default):
        if w is None:
            return list(default)
        a = np.asarray(w, dtype=float)
        return [float(v) for v in (np.diag(a) if a.ndim == 2 else a)]

    return {"Q": diagonal(lqr.get("Q"), [paper["state"]] * n + [paper["rate"]] * n),
            "R": diagonal(lqr.get("R"), [paper["torque"]] * n), "coordinates": lqr.get("coordinates", "relative"),
            "paper": lqr.get("Q") is None and lqr.get("R") is None}


def paper_search_constants() -> dict:
    """The fixed settings of the robust pose search (:mod:`balance_opt.poses.robust`), which the study's
    ``optimiser:`` keys do not set: the code's own constants (the code of the manifests' fingerprint).

    Returns
    -------
    dict
        ``search_dt`` (the RK4 step of the bounds the search compares [s]), ``scan_tol`` (the scan's
        first bisection [kg m/s]), ``confirmed`` (how many best poses of the search and of the scan are
        re-evaluated on the reference bounds), ``face_share`` (a local search also starts from the best
        joint-limit-face start whose min(p+, -p-) is at least this share of the best start's),
        ``first_step`` (the first trust-region radius [rad]) and ``penalty`` (the exact penalty's weight).
    """
    from balance_opt.poses import robust

    return {"search_dt": float(robust.SEARCH_DT), "scan_tol": float(robust.SCAN_TOL),
            "confirmed": int(robust.CONFIRMED),
            "face_share": float(robust.FACE_SHARE), "first_step": float(robust.FIRST_STEP),
            "penalty": float(robust.PENALTY)}


def paper_certificate(folder: Folder) -> list[dict]:
    """The dense-scan certificate of every robust pose (``poses.csv``) beside its reported bounds.

    Returns
    -------
    list of dict
        Per robust pose, ascending in height then in strategy order of the table: ``pose``,
        ``strategy``, ``y`` [m], ``returned`` (min(p+, -p-) of the returned pose by the search's own
        bounds ``opt_p_plus``, ``opt_p_minus``), ``scan`` (the scan's best min(p+, -p-)), ``gap``
        (returned - scan) and ``asymmetry`` (|p+ + p-| by the search's bounds), all [kg m/s];
        ``status`` (the search's), ``beats`` (``search_beats_scan``), ``scan_poses``; and, from
        ``bounds.csv`` (the strategy at its own pose, bisected to the study's ``tol``), ``reported``
        (min(p+, -p-)), ``d_plus`` and ``d_minus`` (reported minus the search's, each side), ``d_max``
        (the larger of |d_plus|, |d_minus|) and ``reported_asymmetry`` [kg m/s].
    """
    out = []
    for row in folder.rows("poses", criterion="robust"):
        returned = min(float(row["opt_p_plus"]), -float(row["opt_p_minus"]))
        scan = min(float(row["scan_p_plus"]), -float(row["scan_p_minus"]))
        b = folder.bound(row["pose"], row["y_target"], row["strategy"])
        out.append({"pose": row["pose"], "strategy": row["strategy"], "y": float(row["y_target"]),
                    "returned": returned, "scan": scan, "gap": returned - scan,
                    "asymmetry": abs(float(row["opt_p_plus"]) + float(row["opt_p_minus"])),
                    "status": row["solver_status"], "beats": bool(row["search_beats_scan"]),
                    "scan_poses": row["scan_poses"], "reported": float(b["smaller"]),
                    "d_plus": float(b["p_plus"]) - float(row["opt_p_plus"]),
                    "d_minus": float(b["p_minus"]) - float(row["opt_p_minus"]),
                    "d_max": max(abs(float(b["p_plus"]) - float(row["opt_p_plus"])),
                                 abs(float(b["p_minus"]) - float(row["opt_p_minus"]))),
                    "reported_asymmetry": abs(float(b["p_plus"]) + float(b["p_minus"]))})
    return sorted(out, key=lambda c: c["y"])


def paper_clean_heights(folder: Folder, pose: str = "effort", reference: str = "lqr") -> list[float]:
    """The heights [m], ascending, at which neither bound of ``reference`` at the poses of criterion
    ``pose`` ends in ``not_recovered`` (where the RoT, not the settling test, sets LQR's bounds: the
    heights :func:`why_unsettled` does not name)."""
    bad = {round(float(y), 9) for p, y in why_unsettled(folder, reference) if p == pose}
    return [y for y in folder.heights if round(float(y), 9) not in bad]


def paper_side_gaps(folder: Folder, pose: str, a: str, b: str, side: str,
                    heights: list | None = None) -> list[dict]:
    """Per height (or at ``heights`` [m]), one side's bounds of two strategies at the poses of criterion
    ``pose``: ``y`` [m], ``a`` and ``b`` (the bounds [kg m/s]) and ``gap`` (|a - b| [kg m/s]),
    ascending in height."""
    out = []
    for y in folder.heights if heights is None else heights:
        pa, pb = side_value(folder.bound(pose, y, a), side), side_value(folder.bound(pose, y, b), side)
        out.append({"y": float(y), "a": pa, "b": pb, "gap": abs(pa - pb)})
    return out


def _paper_tasks(results) -> list[dict]:
    """Every distinct task (by key) of the suite's studies' ``tasks.csv``, the first row of each."""
    seen: dict[str, dict] = {}
    for name in results.suite["studies"]:
        for row in results[name].rows("tasks"):
            seen.setdefault(row["key"], row)
    return list(seen.values())


def _paper_stats(seconds: list[float]) -> dict:
    return {"tasks": len(seconds), "seconds": sum(seconds), "mean": sum(seconds) / len(seconds),
            "min": min(seconds), "max": max(seconds)}


def paper_task_times(results) -> dict:
    """The task times of the suite's run by task class (``pose:robust``, ``pose:effort``, ``map_row``,
    ``bound``, ``trajectory``), from the studies' ``tasks.csv``, each distinct task (a task shared by
    several studies is one) counted once. Takes the :class:`~balance_opt.study.document.Results` (``r``).

    Returns
    -------
    dict
        Per class: ``tasks`` (distinct tasks), ``seconds`` (their task time [s]), ``mean``, ``min`` and
        ``max`` [s] per task, ``cached`` (how many came from the task store) and ``failed`` (how many
        did not end ``ok``).
    """
    by: dict[str, list[dict]] = {}
    for row in _paper_tasks(results):
        by.setdefault(row["class"], []).append(row)
    out = {}
    for cls, rows in by.items():
        out[cls] = _paper_stats([float(r["seconds"] or 0.0) for r in rows]) | {
            "cached": sum(1 for r in rows if r["cached"]), "failed": sum(1 for r in rows if r["status"] != "ok")}
    return out


def paper_robust_times(results) -> dict:
    """The task time of the robust pose searches (class ``pose:robust``) per strategy, as
    :func:`paper_task_times` counts them (takes ``r``).

    Returns
    -------
    dict
        ``by_strategy``: per strategy (in the order of the tasks) ``tasks``, ``seconds``, ``mean``,
        ``min``, ``max`` [s]; ``rows``: every search (``strategy``, ``y`` [m], ``seconds``), slowest first.
    """
    import re

    rows = []
    for row in _paper_tasks(results):
        if row["class"] != "pose:robust":
            continue
        m = re.search(r"robust-([A-Za-z0-9_]+)@([0-9.]+)", row["id"])
        if m:
            rows.append({"strategy": m.group(1), "y": float(m.group(2)), "seconds": float(row["seconds"] or 0.0)})
    seconds = lambda r: float(r["seconds"])  # noqa: E731
    order = list(dict.fromkeys(r["strategy"] for r in rows))
    rows.sort(key=lambda r: -seconds(r))
    return {"by_strategy": {s: _paper_stats([seconds(r) for r in rows if r["strategy"] == s]) for s in order},
            "rows": rows}


# --------------------------------------------- the "Beyond the paper" sections (beyond_*)
def beyond_row(folder: Folder, table: str, swept: dict, **where: Any) -> dict:
    """The one row of ``table`` of a swept study whose swept columns equal ``swept`` (column name ->
    value, e.g. ``{"robot.rot[1]": 0.3}``; numbers to the report's tolerance) and whose other columns
    equal ``where``; a ReportError (of :meth:`Folder.one`) where there is none or more than one."""
    return folder.one(table, **swept, **where)


def beyond_rows(folder: Folder, table: str, swept: dict, **where: Any) -> list[dict]:
    """The rows of ``table`` of a swept study whose swept columns equal ``swept`` and whose other
    columns equal ``where`` (see :func:`beyond_row`)."""
    return folder.rows(table, **swept, **where)


def beyond_robot(folder: Folder, pose: str = "effort") -> dict:
    """A robot's row of the robots table (``results/beyond/robots/<robot>``): its bounds at the poses of
    criterion ``pose`` and at its own robust poses.

    Returns
    -------
    dict
        ``name``; ``mass`` (of the moving links [kg]); ``upright`` (the CoM height of the upright pose
        above the ankle [m], from the links of the manifest's robot); ``heights`` [m] and ``fractions``
        (of ``upright``), ascending; ``unsettled`` (the heights [m] where LQR's bounds at ``pose`` end
        because the push just beyond does not settle, ``not_recovered``: the settling test, not the
        RoT, sets them) and ``clean`` (the others); ``p_plus`` and ``p_minus`` (per strategy, its bounds
        at ``pose`` over the ``clean`` heights [kg m/s]); ``gains`` (per strategy other than LQR and side
        ``plus``/``minus``, the gains
        |p_s| / |p_LQR| - 1 over the ``clean`` heights, ratios); ``x_com`` (the CoM x of the poses
        at every height [m]); ``middle`` (the middle height [m]) and ``own`` (per strategy,
        min(p+, -p-) at its own robust pose at the middle height [kg m/s]); ``foot`` and ``rot`` (heel, toe [m]
        from the ankle) and
        ``rot_margin`` (heel, toe: how far the RoT lies inside the foot [m]).
    """
    robot = folder.manifest["robot"]
    links = robot["links"]
    mass = sum(float(link["mass"]) for link in links)
    base, moment = 0.0, 0.0
    for link in links:  # upright: every link vertical, its CoM ``com`` above its lower joint
        moment += float(link["mass"]) * (base + float(link["com"]))
        base += float(link["length"])
    upright = moment / mass
    heights = folder.heights
    unsettled = [y for p, y in why_unsettled(folder, "lqr") if p == pose]
    clean = [y for y in heights if not any(abs(y - u) < 1e-9 for u in unsettled)]
    strategies = [s for s in ("lqr", "atr", "utr", "mnp") if folder.rows("bounds", strategy=s, locked=False)]

    def side(s, name, ys):
        return [float(folder.bound(pose, y, s)[name]) for y in ys]

    middle = heights[len(heights) // 2]
    return {
        "name": robot.get("name"), "mass": mass, "upright": upright, "heights": heights,
        "fractions": [y / upright for y in heights], "unsettled": unsettled, "clean": clean,
        "p_plus": {s: side(s, "p_plus", clean) for s in strategies},
        "p_minus": {s: side(s, "p_minus", clean) for s in strategies},
        "gains": {s: {k: [gain(a, b) for a, b in zip(side(s, f"p_{k}", clean), side("lqr", f"p_{k}", clean))]
                      for k in ("plus", "minus")} for s in strategies if s != "lqr"},
        "x_com": [float(folder.pose(pose, y)["x_com"]) for y in heights],
        "middle": middle,
        "own": {s: float(folder.bound(f"robust-{s}", middle, s)["smaller"]) for s in strategies},
        "foot": [float(v) for v in robot["foot"]], "rot": [float(v) for v in robot["rot"]],
        "rot_margin": [float(robot["rot"][0]) - float(robot["foot"][0]),
                       float(robot["foot"][1]) - float(robot["rot"][1])],
    }


def beyond_person(folder: Folder) -> dict:
    """The person's model (``results/beyond/robots/beyond-human``) as its manifest records it.

    Returns
    -------
    dict
        ``mass`` [kg] and ``height`` [m] of the person (``source``), ``sex``, ``segments`` (links);
        ``com_fraction`` (per link, its CoM above its lower joint as a fraction of its length: the
        shanks' above the ankle, the thighs' above the knee, ...), ``names`` (the links');
        ``upright`` (the CoM of the upright pose above the ankle [m], feet excluded),
        ``ankle_height`` [m] and ``stature_fraction`` ((upright + ankle height) / height).
    """
    robot = folder.manifest["robot"]
    src = robot["source"]
    row = beyond_robot(folder)
    return {"mass": float(src["mass"]), "height": float(src["height"]), "sex": src["sex"],
            "segments": int(src["segments"]), "names": [link["name"] for link in robot["links"]],
            "com_fraction": [float(link["com"]) / float(link["length"]) for link in robot["links"]],
            "upright": row["upright"], "ankle_height": float(src["ankle_height"]),
            "stature_fraction": (row["upright"] + float(src["ankle_height"])) / float(src["height"])}


def beyond_claim(folder: Folder) -> list:
    """The values of the swept key of a one-key sweep (``beyond/fig5_claim/*``) at which the recorded push
    (``outcomes.csv``) defeats LQR while ATR and UTR recover (Fig. 5's claim), in sweep order."""
    key = next(iter(folder.config["sweep"]))
    out = []
    for value in folder.config["sweep"][key]:
        ok = {s: bool(why_variant(folder, value, s).get("survived")) for s in ("lqr", "atr", "utr")}
        if not ok["lqr"] and ok["atr"] and ok["utr"]:
            out.append(value)
    return out


def beyond_spread(folder: Folder, table: str = "bounds", columns: tuple = ("p_plus", "p_minus")) -> float:
    """The largest change [kg m/s] of any bound of ``table`` of a one-key sweep across the swept values
    (the same pose height, strategy and lock): how little the swept key moves the bounds."""
    groups: dict = {}
    for row in folder.rows(table):
        for c in columns:
            if row.get(c) is not None:
                group = (row["pose"], row["y_target"], row["strategy"], row["locked"], c)
                groups.setdefault(group, []).append(float(row[c]))
    return max((max(v) - min(v) for v in groups.values()), default=0.0)


def beyond_foot_edges(folder: Folder) -> dict:
    """How the bounds of the foot study (``beyond/foot``: the RoT's heel edge ``robot.rot[0]`` and toe edge
    ``robot.rot[1]`` swept together) depend on the two edges.

    Returns
    -------
    dict
        ``heels``, ``toes`` (the swept edges [m] from the ankle, as the sweep lists them);
        ``plus_by_heel`` (the largest change of any p+ [kg m/s] across the heel edges, the toe edge,
        height and strategy fixed) and ``minus_by_toe`` (the largest change of any p- across the toe
        edges); ``points`` (how many RoTs), ``tol`` (the bisection tolerance [kg m/s]).
    """
    sweep = folder.config["sweep"]
    heels, toes = list(sweep["robot.rot[0]"]), list(sweep["robot.rot[1]"])
    rows = folder.rows("bounds")
    plus: dict = {}
    minus: dict = {}
    for row in rows:
        plus.setdefault((row["robot.rot[1]"], row["y_target"], row["strategy"]), []).append(float(row["p_plus"]))
        minus.setdefault((row["robot.rot[0]"], row["y_target"], row["strategy"]), []).append(float(row["p_minus"]))
    return {"heels": heels, "toes": toes, "points": len(heels) * len(toes),
            "plus_by_heel": max(max(v) - min(v) for v in plus.values()),
            "minus_by_toe": max(max(v) - min(v) for v in minus.values()),
            "tol": float(folder.config["bounds"]["tol"])}


def beyond_foot_side(folder: Folder, y: float, side: str, strategies: tuple = ("atr", "utr", "mnp"),
                     other: float | None = None) -> list[dict]:
    """One side's bounds of the foot study at height ``y`` [m] along its own edge (``plus``: the toe edge,
    at the heel edge ``other``; ``minus``: the heel edge, at the toe edge ``other``; by default the
    paper's RoT edge of the study's robot).

    Returns
    -------
    list of dict
        Per edge, in the sweep's order: ``edge`` [m] and, per strategy, its bound [kg m/s].
    """
    own, fixed, index = ("robot.rot[1]", "robot.rot[0]", 0) if side == "plus" else ("robot.rot[0]", "robot.rot[1]", 1)
    if other is None:
        other = float(folder.manifest["robot"]["rot"][index])
    out = []
    for edge in folder.config["sweep"][own]:
        entry = {"edge": float(edge)}
        for s in strategies:
            row = beyond_row(folder, "bounds", {own: edge, fixed: other}, y_target=y, strategy=s)
            entry[s] = float(row[f"p_{side}"])
        out.append(entry)
    return out


def beyond_torque_limits(folder: Folder, y: float, reference: Folder, tol_factor: float = 1.0) -> list[dict]:
    """The bounds of the ankle torque limit study (``beyond/limits/ankle_torque``: the swept
    ``criteria.torque_limit_action`` and ``criteria.torque_limit``) at the least-effort pose at ``y`` [m],
    beside the unlimited bounds of ``reference`` (a folder with the same pose, e.g. ``r.fig4``).

    Returns
    -------
    list of dict
        Per swept point, ``fail`` before ``saturate``, each in descending ankle limit: ``action``,
        ``limit`` (the ankle's [N m]), ``rows`` (per strategy its bounds row), ``moved`` (True where any
        bound differs from the reference's by more than ``tol_factor`` times the bisection tolerance)
        and ``drop`` (per strategy: p+ minus the reference's [kg m/s]).
    """
    import json

    def limits(cell: Any) -> list:  # a swept cell: a JSON list of per-joint limits [N m], null: none
        return json.loads(cell) if isinstance(cell, str) else list(cell)

    sweep = folder.config["sweep"]
    out = []
    for action in sweep["criteria.torque_limit_action"]:
        for limit in sorted(sweep["criteria.torque_limit"], key=lambda v: -float(v[0])):
            rows = {}
            for row in folder.rows("bounds", pose="effort", y_target=y, locked=False):
                if (row["criteria.torque_limit_action"] == action
                        and limits(row["criteria.torque_limit"]) == list(limit)):
                    rows[row["strategy"]] = row
            moved, drop = False, {}
            for s, row in rows.items():
                ref = reference.bound("effort", y, s)
                tol = tol_factor * max(float(row["tol"]), float(ref["tol"]))
                drop[s] = float(row["p_plus"]) - float(ref["p_plus"])
                if abs(drop[s]) > tol or abs(float(row["p_minus"]) - float(ref["p_minus"])) > tol:
                    moved = True
            out.append({"action": action, "limit": float(limit[0]), "rows": rows, "moved": moved, "drop": drop})
    return out


def beyond_torque_onset(folder: Folder, y: float, reference: Folder, action: str = "fail") -> dict:
    """Per strategy, the largest ankle torque limit [N m] of the study at which its p+ at the least-effort
    pose at ``y`` [m] lies below the unlimited one of ``reference`` by more than the bisection tolerance
    (None where no limit lowers it)."""
    out: dict = {}
    for point in beyond_torque_limits(folder, y, reference):
        if point["action"] != action:
            continue
        for s, row in point["rows"].items():
            if point["drop"][s] < -float(row["tol"]) and out.get(s) is None:
                out[s] = point["limit"]
            out.setdefault(s, None)
    return out


def beyond_minus_moved(folder: Folder, reference: Folder) -> float:
    """The largest change [kg m/s] of any backward bound p- of a limits study (every swept point, height
    and strategy) from the unlimited one of ``reference`` at the same least-effort pose."""
    return max(abs(float(row["p_minus"])
                   - float(reference.bound("effort", row["y_target"], row["strategy"])["p_minus"]))
               for row in folder.rows("bounds", pose="effort", locked=False))


def beyond_moved(folder: Folder, reference: Folder) -> float:
    """The largest change [kg m/s] of any bound (p+ or p-) of a study (every swept point, height and
    strategy) from the one of ``reference`` at the same least-effort pose (0: every value equal)."""
    out = 0.0
    for row in folder.rows("bounds", pose="effort", locked=False):
        ref = reference.bound("effort", row["y_target"], row["strategy"])
        out = max(out, abs(float(row["p_plus"]) - float(ref["p_plus"])),
                  abs(float(row["p_minus"]) - float(ref["p_minus"])))
    return out


def beyond_reasons(folder: Folder, strategy: str, side: str = "plus") -> Counter:
    """How the push just beyond one side's bound of ``strategy`` ends, over every row of a study's
    ``bounds.csv`` (every swept point and height): a Counter of reason names."""
    return Counter(row[f"limit_{side}_reason"] for row in folder.rows("bounds", strategy=strategy, locked=False)
                   if row.get(f"limit_{side}_reason"))


def beyond_weight(folder: Folder) -> float:
    """The weight m g [N] of the moving links of a study's robot (its manifest)."""
    robot = folder.manifest["robot"]
    return sum(float(link["mass"]) for link in robot["links"]) * float(robot["gravity"])


def beyond_com_pull(folder: Folder, y: float, pose: str = "effort") -> dict:
    """The vertical ground reaction hidden in the paper's impulse at the CoM, at the pose of criterion
    ``pose`` at height ``y`` [m] of a study (its robot from the manifest, its joint angles from
    ``poses.csv``): a horizontal impulse p along +x at the CoM of the robot at rest, with the foot on the
    ground, changes the joint rates by M^-1 J^T p (``Model.push``), and so the CoM's velocity by
    J M^-1 J^T p; its vertical part needs a vertical ground impulse.

    Returns
    -------
    dict
        ``vy`` (the CoM's vertical velocity per unit impulse [m/s per kg m/s]), ``pull`` (the ground's
        vertical impulse per unit impulse, m vy: negative where the ground must pull [-]) and
        ``weight`` (m g [N]); a pulse of impulse p and duration d needs the mean vertical force
        pull p / d, beyond the weight for d < |pull| p / (m g).
    """
    import numpy as np

    from balance_opt.dynamics.model import Model
    from balance_opt.robot.model import Robot

    robot = Robot.from_dict(folder.manifest["robot"])
    model = Model(robot)
    row = next(r for r in folder.rows("poses", pose=pose) if abs(float(r["y_target"]) - y) < 1e-9)
    q = np.array([float(row[f"q{i + 1}"]) for i in range(model.n)])
    vy = float((model.com_jacobian(q) @ model.push(q, 1.0))[1])
    mass = sum(link.mass for link in robot.links)
    return {"vy": vy, "pull": mass * vy, "weight": mass * float(robot.gravity)}


def beyond_durations(folder: Folder, y: float) -> list[dict]:
    """The bounds of the push duration study (``beyond/pushes/duration``, the swept
    ``perturbation.duration`` [s] of a force pulse at the CoM) at the least-effort pose at ``y`` [m]:
    per duration, ascending, ``duration`` [s] and ``rows`` (per strategy its bounds row; the bounds are
    the pulse's impulse F * duration [kg m/s])."""
    key = "perturbation.duration"
    out = []
    for d in sorted(folder.config["sweep"][key]):
        rows = {s: beyond_row(folder, "bounds", {key: d}, pose="effort", y_target=y, strategy=s, locked=False)
                for s in ("lqr", "atr", "utr", "mnp")}
        out.append({"duration": float(d), "rows": rows})
    return out


def beyond_push_points(folder: Folder, y: float) -> list[dict]:
    """The bounds of the push point study (``beyond/pushes/point``: impulses at the swept distance
    ``perturbation.offset`` [m] along the link ``perturbation.link`` from its lower joint) at the
    least-effort pose at ``y`` [m]: per offset, ascending, ``offset`` [m] and ``rows`` (per strategy its
    bounds row)."""
    key = "perturbation.offset"
    return [{"offset": float(o),
             "rows": {s: beyond_row(folder, "bounds", {key: o}, pose="effort", y_target=y, strategy=s, locked=False)
                      for s in ("lqr", "atr", "utr", "mnp")}}
            for o in sorted(folder.config["sweep"][key])]


# ----------------------------------------------- how close to the best possible (viability_*)
SHARE_TIE = 1e-3  # [-] strategies whose shares differ by less than this share the lead


def viability_points(folder: Folder, entry: str) -> list[dict]:
    """Per pose and height of the viability entry ``entry`` whose task finished: the certified bound and what
    certifies it, the NLP optimum, and every strategy's bound and share of the certified one, with the
    leading strategies per side.

    Returns
    -------
    list of dict
        ``pose``, ``y`` [m], ``plus`` / ``minus`` (the certified p+ / p- [kg m/s]), ``by_plus`` / ``by_minus``,
        ``nlp_plus`` / ``nlp_minus``, ``gap_plus`` / ``gap_minus`` [kg m/s] (None where a strategy certifies
        it), ``share`` ({strategy: (share of p+, share of p-)} [-]), ``best_plus`` / ``best_minus`` (the
        strategies within :data:`SHARE_TIE` of the largest share, in drawing order), in the table's order.

    Raises
    ------
    ReportError
        An entry with no finished task, or a finished task without its optimum's row.
    """
    out = []
    heads = folder.rows("viability", viability=entry, law="viability")
    for v in heads:
        if v.get("task_status") != "ok":
            continue
        rows = folder.rows("viability", viability=entry, pose=v["pose"], y_target=v["y_target"])
        laws = {r["law"]: r for r in rows if r["law"] not in ("viability", "optimum")}
        share = {k: (r["share_plus"], r["share_minus"]) for k, r in laws.items()
                 if r["share_plus"] is not None and r["share_minus"] is not None}
        opt = [r for r in rows if r["law"] == "optimum"]
        if not opt or not share:
            raise ReportError(f"report: {folder.name}/viability has no optimum or strategy rows for {entry!r} at "
                              f"{v['pose']} {v['y_target']:g} m")
        best = {}
        for k, side in ((0, "plus"), (1, "minus")):
            top = max(sh[k] for sh in share.values())
            best[side] = [name for name, sh in share.items() if sh[k] >= top - SHARE_TIE]
        out.append({"pose": v["pose"], "y": v["y_target"], "plus": v["p_plus"], "minus": v["p_minus"],
                    "by_plus": v["certified_by_plus"], "by_minus": v["certified_by_minus"],
                    "nlp_plus": opt[0]["p_plus"], "nlp_minus": opt[0]["p_minus"], "gap_plus": v["gap_plus"],
                    "gap_minus": v["gap_minus"], "share": share, "best_plus": best["plus"],
                    "best_minus": best["minus"]})
    if not out:
        raise ReportError(f"report: {folder.name}/viability has no finished task of the entry {entry!r} "
                          f"({len(heads)} planned)")
    return out


def viability_failed(folder: Folder, entry: str) -> int:
    """How many tasks of the viability entry ``entry`` did not finish (their rows say why)."""
    return sum(1 for v in folder.rows("viability", viability=entry, law="viability") if v.get("task_status") != "ok")


def viability_extremes(points: list[dict], side: str) -> dict:
    """Over the points of :func:`viability_points`: the leading strategy's share of one side (``plus``: p+,
    ``minus``: p-) at its lowest and highest, the mean, and how often each strategy leads (ties counted for
    each).

    Returns
    -------
    dict
        ``low`` and ``high`` (the points, each with ``best`` (names) and ``best_share`` [-]), ``mean`` [-] and
        ``wins`` (Counter of strategy names).

    Raises
    ------
    ReportError
        A side other than ``plus`` or ``minus``, or no points.
    """
    if side not in ("plus", "minus"):
        raise ReportError(f"report: a side is 'plus' or 'minus', got {side!r}")
    k = 0 if side == "plus" else 1
    scored = [dict(p, best=p[f"best_{side}"], best_share=p["share"][p[f"best_{side}"][0]][k]) for p in points]
    if not scored:
        raise ReportError(f"report: no viability point for the side {side!r}")
    return {"low": min(scored, key=lambda p: p["best_share"]), "high": max(scored, key=lambda p: p["best_share"]),
            "mean": sum(p["best_share"] for p in scored) / len(scored),
            "wins": Counter(name for p in scored for name in p["best"])}


def viability_best_poses(points: list[dict]) -> list[dict]:
    """Per height: the study's pose whose certified viability bound has the largest min(p+, -p-), the
    viability-optimal pose among those computed, beside the least-effort pose's.

    Returns
    -------
    list of dict
        ``y`` [m], ``pose`` (its criterion label), ``value`` [kg m/s], ``effort`` (the least-effort pose's
        min(p+, -p-) [kg m/s], None where not computed), ascending in height.
    """
    out = []
    for y in sorted({p["y"] for p in points}):
        here = [p for p in points if p["y"] == y]
        best = max(here, key=lambda p: min(p["plus"], -p["minus"]))
        effort = next((min(p["plus"], -p["minus"]) for p in here if p["pose"] == "effort"), None)
        out.append({"y": y, "pose": best["pose"], "value": min(best["plus"], -best["minus"]), "effort": effort})
    return out


def viability_drop(free: list[dict], limited: list[dict]) -> dict:
    """How the torque limits move the certified bounds: over the points both entries computed, how many of
    their sides the limited entry's bound is smaller on (in magnitude), and the largest drop.

    Returns
    -------
    dict
        ``smaller`` and ``sides`` (counts) and ``largest`` [kg m/s] (the largest |free| - |limited|).
    """
    key = {(p["pose"], p["y"]): p for p in limited}
    smaller, sides, largest = 0, 0, 0.0
    for p in free:
        q = key.get((p["pose"], p["y"]))
        if q is None:
            continue
        for side in ("plus", "minus"):
            drop = abs(p[side]) - abs(q[side])
            sides += 1
            smaller += drop > 0
            largest = max(largest, drop)
    return {"smaller": smaller, "sides": sides, "largest": largest}


REACH_TOL = 0.01  # [rad] an excursion this close to the transcription's reach counts as at it
LOW_FY = 0.02  # [-] an f_y below this share of the weight: the foot all but unloaded
RECOVERY_EDGE = EDGE  # [m] a CoP this close to an end of the RoT counts as on that edge (motion_features')


def _features(t, q, q_ref, cop, rot, tau, fy=None) -> dict:
    f = motion_features(t, q, q_ref, cop, rot, tau, fy)
    return f | {"peak_dev": [float(v) for v in f["peak_dev"]], "peak_signed": [float(v) for v in f["peak_signed"]],
                "peak_tau": [float(v) for v in f["peak_tau"]], "lead_joint": int(f["peak_dev"].argmax()) + 1}


def _weight(folder: Folder) -> float:
    """The manifest robot's weight [N]."""
    robot = folder.manifest["robot"]
    return float(sum(link["mass"] for link in robot["links"])) * float(robot["gravity"])


def viability_motions(folder: Folder, entry: str) -> list[dict]:
    """What each optimal recovery of the viability entry ``entry`` that the tracking law certifies does
    (:func:`balance_opt.analysis.recovery.motion_features` on the recoveries table, RoT of the manifest's
    robot). A side whose bound a strategy's own push certifies is left out: its stored recovery is at a
    smaller push than the bound.

    Returns
    -------
    list of dict
        Per pose, height and side: ``pose``, ``y`` [m], ``side``, ``push`` [kg m/s], ``horizon`` [s], the
        features (``peak_dev`` and ``peak_signed`` [rad] per joint, ``toe_time`` / ``heel_time`` [s],
        ``toe_first`` / ``heel_first`` / ``last_edge`` [s], ``peak_tau`` [N m] per joint, ``fy_range`` [N]),
        ``fy_share`` (min and max f_y over the weight [-]) and ``lead_joint`` (the 1-based joint of the
        largest excursion).

    Raises
    ------
    ReportError
        No such recovery in the table; one without its setpoint; a study whose push is not an impulse (the
        table holds no CoP for a pulse's recovery).
    """
    if (folder.config.get("perturbation") or {}).get("kind", "impulse") != "impulse":
        raise ReportError(f"report: {folder.name}: the recoveries of a pulse have no CoP in tables/recoveries.csv "
                          "(the pulse's force acts on the robot); their motion is not measured")
    rot, weight = folder.manifest["robot"]["rot"], _weight(folder)
    certified = {(v["pose"], v["y_target"], side): v[f"certified_by_{side}"]
                 for v in folder.rows("viability", viability=entry, law="viability") for side in ("plus", "minus")}
    out = []
    for (name, pose, y, side), rc in recoveries(folder.tables).items():
        if name != entry or certified.get((pose, y, side)) != "tracking":
            continue
        q_ref = setpoint(folder.tables, pose, y)
        if q_ref is None or np.isnan(rc.cop).any():
            raise ReportError(f"report: {folder.name}/recoveries: the {side} recovery at {pose} {y:g} m has no "
                              "CoP or no pose row (run the study again to rewrite its tables)")
        f = _features(rc.t, rc.q, q_ref, rc.cop, rot, rc.tau, rc.fy)
        out.append({"pose": pose, "y": y, "side": side, "push": rc.push, "horizon": float(rc.t[-1])} | f
                   | {"fy_share": (f["fy_range"][0] / weight, f["fy_range"][1] / weight)})
    if not out:
        raise ReportError(f"report: {folder.name} has no certified recovery of the viability entry {entry!r} "
                          "(tables/recoveries.csv; a study run before it was written: run the study again)")
    return out


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def viability_motion_summary(motions: list[dict], reach: float | None = None) -> dict:
    """Over the recoveries of :func:`viability_motions`: which joint moves most and which way, how the CoP
    uses the foot (the edge a push drives it to, p+ the toe and p- the heel, and the opposite one) and how
    far the ground force falls.

    Returns
    -------
    dict
        ``sides`` (count); ``lead`` (Counter of 1-based joints of the largest excursion); ``peak_dev`` [rad]
        and ``peak_tau`` [N m] (per joint: (min, median, max)); ``signed`` ({side: per joint the median of
        ``peak_signed`` [rad]}); ``horizon`` [s] ((shortest, longest) recovery); ``push_edge`` and
        ``far_edge`` [s] (median time on the push's edge and on the opposite one, over all recoveries);
        ``far_used`` (count of recoveries with the CoP on the opposite edge at some sample) and ``far_first``
        [s] (their median first time there); ``last_edge`` [s] (median of the last time on an edge);
        ``low_fy`` (count of recoveries whose f_y falls below :data:`LOW_FY` of the weight), ``fy_max`` [-]
        (the largest f_y over the weight), ``fy_min`` [N] (the smallest f_y); ``at_reach`` (per joint, how
        many recoveries take it to within :data:`REACH_TOL` of ``reach`` [rad], the largest excursion the
        transcription allows: see :func:`viability_reach`; None without ``reach``) and ``any_at_reach`` (how
        many take some joint there).
    """
    n = len(motions[0]["peak_dev"]) if motions else 0
    push_edge = [m["toe_time"] if m["side"] == "plus" else m["heel_time"] for m in motions]
    far_edge = [m["heel_time"] if m["side"] == "plus" else m["toe_time"] for m in motions]
    far_first = [m["heel_first"] if m["side"] == "plus" else m["toe_first"] for m in motions]

    def spread(key: str) -> list[tuple[float, float, float]]:
        return [(min(v), float(np.median(v)), max(v)) for v in ([m[key][j] for m in motions] for j in range(n))]

    signed = {side: [float(np.median([m["peak_signed"][j] for m in motions if m["side"] == side]))
                     for j in range(n)] for side in ("plus", "minus") if any(m["side"] == side for m in motions)}
    return {"sides": len(motions), "lead": Counter(m["lead_joint"] for m in motions),
            "peak_dev": spread("peak_dev"), "peak_tau": spread("peak_tau"), "signed": signed,
            "horizon": (min(m["horizon"] for m in motions), max(m["horizon"] for m in motions)) if motions else None,
            "push_edge": _median(push_edge), "far_edge": _median(far_edge),
            "far_used": sum(1 for v in far_edge if v > 0),
            "far_first": _median([v for v in far_first if v is not None]),
            "last_edge": _median([m["last_edge"] for m in motions if m["last_edge"] is not None]),
            "low_fy": sum(1 for m in motions if m["fy_share"][0] < LOW_FY),
            "fy_max": max((m["fy_share"][1] for m in motions), default=None),
            "fy_min": min((m["fy_range"][0] for m in motions), default=None),
            "at_reach": None if reach is None else [sum(1 for m in motions if m["peak_dev"][j] >= reach - REACH_TOL)
                                                    for j in range(n)],
            "any_at_reach": None if reach is None else sum(1 for m in motions
                                                           if max(m["peak_dev"]) >= reach - REACH_TOL)}


def viability_reach(folder: Folder, entry: str) -> float:
    """The largest joint excursion [rad] the viability entry ``entry``'s transcription allows
    (:meth:`balance_opt.viability.options.ViabilitySearch.reach` of its fall angle)."""
    spec = next((e for e in folder.config["viability"] if e["name"] == entry), None)
    if spec is None:
        raise ReportError(f"report: {folder.name} has no viability entry {entry!r}")
    fall = float((spec.get("criteria") or {}).get("fall_angle", folder.config["criteria"]["fall_angle"]))
    return ViabilitySearch(**(spec.get("search") or {})).reach(fall)


def viability_compare(folder: Folder, entry: str, pose: str, y: float) -> list[dict]:
    """At one pose: the certified optimal recovery of each side beside each strategy's run at its own bound
    (the study's trajectories at that pose whose push equals the strategy's bound on that side, under the
    study's criteria), measured by the same features (:func:`balance_opt.analysis.recovery.motion_features`)
    over the optimum's recovery horizon; a strategy's peak torques are its whole run's (outcomes table).

    Returns
    -------
    list of dict
        ``side``, ``law`` (``optimum`` or a strategy), ``push`` [kg m/s] and the features of
        :func:`viability_motions`; per side the optimum first, then the strategies in drawing order.

    Raises
    ------
    ReportError
        Where the recovery or its setpoint is missing.
    """
    rot = folder.manifest["robot"]["rot"]
    q_ref = setpoint(folder.tables, pose, y)
    rcs, runs = recoveries(folder.tables), trajectories(folder.tables)
    out = []
    for side in ("plus", "minus"):
        rc = rcs.get((entry, pose, y, side))
        if rc is None or q_ref is None:
            raise ReportError(f"report: {folder.name} has no {side} recovery of {entry!r} at {pose} {y:g} m")
        out.append({"side": side, "law": "optimum", "push": rc.push}
                   | _features(rc.t, rc.q, q_ref, rc.cop, rot, rc.tau))
        horizon = float(rc.t[-1])
        for strategy, tr in runs_at_bounds(folder.tables, pose, y, side, runs).items():
            keep = tr.t <= horizon + 1e-9  # over the optimum's recovery horizon, as the figure draws them
            f = _features(tr.t[keep], tr.q[keep], q_ref, tr.cop[keep], rot, tr.tau[keep])
            run = folder.rows("outcomes", pose=pose, y_target=y, strategy=strategy, locked=False, push=tr.push)
            if run:  # the peak torques of the whole run at every step, not of its samples
                f["peak_tau"] = [float(run[0][f"peak_tau{j + 1}"]) for j in range(len(q_ref))]
            out.append({"side": side, "law": strategy, "push": float(tr.push)} | f)
    return out


# ------------------------------------ the field's controllers against the switching laws (controllers_*)
# The benchmark's laws: (controller, strategy), the switching laws on the LQR default law and the field's
# controllers alone (under the strategy "lqr": never adapted, failing once their CoP leaves the RoT).
CONTROLLER_LAWS = (("lqr", "lqr"), ("lqr", "atr"), ("lqr", "utr"), ("lqr", "mnp"),
                   ("qp", "lqr"), ("dcm", "lqr"), ("hip", "lqr"))
# The conditions of the benchmark's sweep, by name: its parts (a 20 ms pulse instead of the impulse, model
# error, delay) joined by "+", "nominal" for none.
CONDITIONS = ("nominal", "delay", "error", "error+delay", "pulse", "pulse+delay", "pulse+error", "pulse+error+delay")


def controllers_law_name(controller: str, strategy: str) -> str:
    """A benchmark law's name: ``ATR`` (a strategy on the LQR default law), ``QP`` (a controller alone),
    ``ATR on DCM`` (a strategy on another controller)."""
    if controller == "lqr":
        return strategy.upper()
    return controller.upper() if strategy == "lqr" else f"{strategy.upper()} on {controller.upper()}"


def _condition(row: dict) -> str:
    """The condition (:data:`CONDITIONS`) of a row of the benchmark's swept tables."""
    import json

    push = row["perturbation"]
    push = json.loads(push) if isinstance(push, str) else (push or {})
    parts = [name for name, on in (("pulse", push.get("kind") == "pulse"),
                                   ("error", row.get("plant") not in (None, "", "null")),
                                   ("delay", float(row.get("simulation.delay") or 0.0) > 0)) if on]
    return "+".join(parts) or "nominal"


def controllers_bounds(folder: Folder) -> dict:
    """The benchmark's effort-pose bounds of one robot (``beyond/controllers/<robot>``), by law and condition.

    Returns
    -------
    dict
        ``(controller, strategy, condition, y)`` -> the bounds row, ``condition`` a name of :data:`CONDITIONS`,
        ``y`` the target CoM height [m]; rows whose task did not finish are left out.

    Raises
    ------
    ReportError
        A folder without the benchmark's swept columns.
    """
    out = {}
    for row in folder.rows("bounds", pose="effort", locked=False):
        if "controller" not in row or "perturbation" not in row:
            raise ReportError(f"report: {folder.name}/bounds is no controller benchmark (no swept controller "
                              "and perturbation columns)")
        if row.get("task_status") not in (None, "ok") or row["p_plus"] is None or row["p_minus"] is None:
            continue
        key = (row["controller"], row["strategy"], _condition(row), round(float(row["y_target"]), 6))
        if key in out:
            raise ReportError(f"report: {folder.name}/bounds has two rows of {key[1]} on {key[0]} at "
                              f"{key[3]:g} m under the condition {key[2]!r} (two plants or pushes of one kind?)")
        out[key] = row
    return out


def controllers_ranking(folders: list) -> list[dict]:
    """The benchmark's laws (:data:`CONTROLLER_LAWS`) ranked per condition over robots and heights.

    A law's *score* at one robot, height and condition is its min(p+, -p-) [kg m/s] over the largest of the
    seven laws' there (so 1 is the best law there; a share of the best, comparable across robots); its
    condition's score is the mean over robots and heights.

    Returns
    -------
    list of dict
        Per law, in :data:`CONTROLLER_LAWS` order: ``name``, ``controller``, ``strategy``, ``score``
        ({condition: mean score [-]}), ``rank`` ({condition: 1 = the highest mean score}), ``first``
        ({condition: in how many robot-height cases the law is the best or within 1e-9 of it}), ``cases``
        ({condition: how many}) and ``retained`` ({condition: the mean over cases of the law's
        min(p+, -p-) there over its own nominal one (impulse, no error, no delay) [-]}).
    """
    tables = [controllers_bounds(f) for f in folders]
    out: list[dict[str, Any]] = [{"name": controllers_law_name(c, s), "controller": c, "strategy": s, "score": {},
                                  "rank": {}, "first": {}, "cases": {}, "retained": {}} for c, s in CONTROLLER_LAWS]
    nominal = "nominal"
    for cond in CONDITIONS:
        scores: list[list[float]] = [[] for _ in CONTROLLER_LAWS]
        kept: list[list[float]] = [[] for _ in CONTROLLER_LAWS]
        firsts = [0] * len(CONTROLLER_LAWS)
        for table in tables:
            for y in sorted({k[3] for k in table}):
                rows = [table.get((c, s, cond, y)) for c, s in CONTROLLER_LAWS]
                if any(r is None for r in rows):
                    continue
                value = [min(r["p_plus"], -r["p_minus"]) for r in rows if r is not None]
                top = max(value)
                for i, v in enumerate(value):
                    scores[i].append(v / top if top > 0 else 0.0)
                    firsts[i] += v >= top - 1e-9
                    base = table.get((CONTROLLER_LAWS[i][0], CONTROLLER_LAWS[i][1], nominal, y))
                    if base is not None and min(base["p_plus"], -base["p_minus"]) > 0:
                        kept[i].append(v / min(base["p_plus"], -base["p_minus"]))
        means = [sum(v) / len(v) if v else None for v in scores]
        order = sorted((m, i) for i, m in enumerate(means) if m is not None)[::-1]
        for rank, (_, i) in enumerate(order, start=1):
            out[i]["rank"][cond] = rank
        for i, law in enumerate(out):
            law["score"][cond] = means[i]
            law["first"][cond] = firsts[i]
            law["cases"][cond] = len(scores[i])
            law["retained"][cond] = sum(kept[i]) / len(kept[i]) if kept[i] else None
    return out


def controllers_at(folder: Folder, y: float) -> list[dict]:
    """Per benchmark law (:data:`CONTROLLER_LAWS`), its bounds at the least-effort pose at ``y`` [m] of one
    robot under every condition: ``name`` and ``rows`` ({condition: the bounds row, None where missing})."""
    table = controllers_bounds(folder)
    y = round(float(y), 6)
    return [{"name": controllers_law_name(c, s), "rows": {cond: table.get((c, s, cond, y)) for cond in CONDITIONS}}
            for c, s in CONTROLLER_LAWS]


def controllers_reasons(folders: list, condition: str = "nominal") -> dict:
    """Why each benchmark law's bound ends under ``condition``: per law name, a Counter of the reasons the
    push just beyond each side fails with (``limit_plus_reason``, ``limit_minus_reason``) over robots and
    heights, as ``{name: {"plus": Counter, "minus": Counter}}``."""
    out: dict[str, dict[str, Counter]] = {controllers_law_name(c, s): {"plus": Counter(), "minus": Counter()}
                                          for c, s in CONTROLLER_LAWS}
    for folder in folders:
        for (c, s, cond, _), row in controllers_bounds(folder).items():
            name = controllers_law_name(c, s)
            if cond != condition or name not in out:
                continue
            for side in ("plus", "minus"):
                out[name][side][row[f"limit_{side}_reason"] or "none"] += 1
    return out


def controllers_compositions(folders: list, condition: str = "nominal") -> list[dict]:
    """What a strategy adds on top of a field controller: per controller (qp, dcm, hip) and strategy (atr,
    utr, mnp), over robots and heights under ``condition``, the largest and the mean change of min(p+, -p-)
    over the controller alone [kg m/s].

    Returns
    -------
    list of dict
        ``name`` (e.g. ``ATR on DCM``), ``mean`` and ``largest`` [kg m/s] (signed; > 0: the strategy helps), ``cases``.
    """
    tables = [controllers_bounds(f) for f in folders]
    out = []
    for c in ("qp", "dcm", "hip"):
        for s in ("atr", "utr", "mnp"):
            diffs = []
            for table in tables:
                for (cc, ss, cond, y), row in table.items():
                    alone = table.get((c, "lqr", cond, y))
                    if cc == c and ss == s and cond == condition and alone is not None:
                        diffs.append(min(row["p_plus"], -row["p_minus"]) - min(alone["p_plus"], -alone["p_minus"]))
            if diffs:
                out.append({"name": controllers_law_name(c, s), "mean": sum(diffs) / len(diffs),
                            "largest": max(diffs, key=abs), "cases": len(diffs)})
    return out


def controllers_viability(folder: Folder, viability: Folder, entry: str = "free", atol: float = 1e-6) -> list[dict]:
    """Each benchmark law's share of the certified viability bound (``viability``'s entry ``entry``) at the
    heights where both computed the least-effort pose, nominal impulses only, and only where the two
    studies' least-effort poses are the same (CoM within ``atol`` [m]).

    Returns
    -------
    list of dict
        Per height: ``y`` [m], ``plus`` / ``minus`` (the certified bound [kg m/s]) and ``share``
        ({law name: (p+ / p+_viability, p- / p-_viability)} [-]).
    """
    table = controllers_bounds(folder)
    nominal = "nominal"
    out = []
    for v in viability.rows("viability", viability=entry, law="viability", pose="effort"):
        if v.get("task_status") != "ok":
            continue
        y = round(float(v["y_target"]), 6)
        here = [r for r in folder.rows("poses", pose="effort", y_target=y)]
        there = viability.rows("poses", pose="effort", y_target=y)
        if not here or not there or abs(here[0]["x_com"] - there[0]["x_com"]) > atol:
            continue
        share = {}
        for c, s in CONTROLLER_LAWS:
            row = table.get((c, s, nominal, y))
            if row is not None:
                share[controllers_law_name(c, s)] = (row["p_plus"] / v["p_plus"], row["p_minus"] / v["p_minus"])
        out.append({"y": y, "plus": v["p_plus"], "minus": v["p_minus"], "share": share})
    return out


def controllers_same(folders: list, condition: str, side: str,
                     laws: tuple = ("LQR", "ATR", "UTR", "MNP", "QP")) -> dict:
    """In how many robot-height cases of ``condition`` the bounds of one side (``plus`` or ``minus``) of the
    laws ``laws`` (names of :func:`controllers_law_name`) are the same push (within the largest of their
    bisection tolerances), and when the push just beyond fails there.

    Returns
    -------
    dict
        ``same`` and ``cases`` (counts), ``reasons`` (Counter of the failure reasons of the push just beyond, one
        per law and case where they are the same) and ``latest`` ({reason: the latest failure time with it
        [s]}).
    """
    if side not in ("plus", "minus"):
        raise ReportError(f"report: a side is 'plus' or 'minus', got {side!r}")
    same = cases = 0
    reasons: Counter = Counter()
    latest: dict[str, float] = {}
    for folder in folders:
        table = controllers_bounds(folder)
        for y in sorted({k[3] for k in table}):
            rows = [table.get((c, s, condition, y)) for c, s in CONTROLLER_LAWS if controllers_law_name(c, s) in laws]
            if len(rows) != len(laws) or any(r is None for r in rows):
                continue
            cases += 1
            values = [side_value(r, side) for r in rows if r is not None]
            tol = max(float(r["tol"] or 0.0) for r in rows if r is not None)
            if max(values) - min(values) <= tol:
                same += 1
                for r in rows:
                    if r is None:
                        continue
                    reason, t = r[f"limit_{side}_reason"], r.get(f"limit_{side}_t")
                    reasons[reason] += 1
                    if t is not None:
                        latest[reason] = max(latest.get(reason, t), t)
    return {"same": same, "cases": cases, "reasons": reasons, "latest": latest}


def controllers_none(folders: list, condition: str, name: str) -> list[tuple[str, float]]:
    """The (robot folder name, height [m]) cases of ``condition`` where the law ``name`` survives no push of
    either side (both bounds 0)."""
    out = []
    for folder in folders:
        for (c, s, cond, y), row in controllers_bounds(folder).items():
            if cond == condition and controllers_law_name(c, s) == name and row["p_plus"] == 0 == row["p_minus"]:
                out.append((folder.name, y))
    return sorted(out)
