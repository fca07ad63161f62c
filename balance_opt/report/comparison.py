"""The numbers the paper states, computed from a study's result tables, and ``comparison.md``
that puts them beside the paper's.

:func:`headline_numbers` reads the tables of one study (lists of row dicts, as
:func:`balance_opt.study.read_study` returns them) and its manifest; :func:`comparison_rows`
and :func:`write_comparison` read the numbers of several studies. Gains are relative
magnitudes |p| / |p_LQR| - 1 (p+ and p- in kg m/s at the same target CoM height); CoM x in m.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from balance_opt.report.rows import adapting as _adapting
from balance_opt.report.rows import bounds as _bounds
from balance_opt.report.rows import labels as _labels
from balance_opt.report.rows import ok as _ok
from balance_opt.report.rows import pose_name, strategy_order
from balance_opt.report.rows import poses as _poses
from balance_opt.report.rows import strategies as _strategies

__all__ = ["headline_numbers", "comparison_rows", "write_comparison"]


def _gain(a: float, b: float) -> float | None:
    """Relative gain |a| / |b| - 1, or None when b is 0."""
    return abs(a) / abs(b) - 1.0 if b else None


def _range(values: list) -> dict | None:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return {"min": min(vals), "max": max(vals), "count": len(vals)} if vals else None


def _by_height(rows: list[dict]) -> dict[float, dict]:
    return {r["y_target"]: r for r in rows}


def _gains_over_lqr(tables: dict) -> dict:
    """Per pose criterion and adapting strategy: the gains of p+ and p- over LQR at the same poses."""
    gains = {}
    for label in _labels(tables):
        lqr = _by_height(_bounds(tables, label, "lqr"))
        if not lqr:
            continue
        per = {}
        for s in _adapting(tables):
            rows = _bounds(tables, label, s)
            vals: dict[str, list[float | None]] = {"plus": [], "minus": []}
            for r in rows:
                b = lqr.get(r["y_target"])
                if b is not None:
                    vals["plus"].append(_gain(r["p_plus"], b["p_plus"]))
                    vals["minus"].append(_gain(r["p_minus"], b["p_minus"]))
            if rows:
                per[s] = {"plus": _range(vals["plus"]), "minus": _range(vals["minus"]),
                          "all": _range(vals["plus"] + vals["minus"]),
                          "heights": [r["y_target"] for r in rows]}
        if per:
            gains[label] = per
    return {"gains_over_lqr": gains} if gains else {}


def _own_pose_gains(tables: dict) -> dict:
    """Each strategy at its own robust poses against LQR at its own (Fig. 4c), and the asymmetry |p+ + p-|."""
    own_lqr = _by_height(_bounds(tables, "robust-lqr", "lqr"))
    if not own_lqr:
        return {}
    own = {}
    for s in _adapting(tables):
        rows = _bounds(tables, f"robust-{s}", s)
        vals: dict[str, list[float | None]] = {"smaller": [], "plus": [], "minus": []}
        for r in rows:
            b = own_lqr.get(r["y_target"])
            if b is not None:
                vals["smaller"].append(_gain(r["smaller"], b["smaller"]))
                vals["plus"].append(_gain(r["p_plus"], b["p_plus"]))
                vals["minus"].append(_gain(r["p_minus"], b["p_minus"]))
        if rows:
            own[s] = {k: _range(v) for k, v in vals.items()}
    asym = {s: _range([abs(r["p_plus"] + r["p_minus"]) for r in _bounds(tables, f"robust-{s}", s)])
            for s in _strategies(tables, False)}
    return {"own_pose_gains": own, "own_pose_asymmetry": asym}


def _locked_gains(tables: dict) -> dict:
    """Joint-locked strategies against unlocked LQR at the same poses (Fig. 7a)."""
    locked = {}
    for label in _labels(tables):
        unl = _by_height(_bounds(tables, label, "lqr"))
        for s in _strategies(tables, True):
            rows = _bounds(tables, label, s, True)
            vals = [g for r in rows if (b := unl.get(r["y_target"])) is not None
                    for g in (_gain(r["p_plus"], b["p_plus"]), _gain(r["p_minus"], b["p_minus"]))]
            if rows and vals:
                locked[f"{s}_locked_vs_lqr_unlocked@{label}"] = _range(vals)
    return {"locked_gains": locked} if locked else {}


def _recovery_effort(tables: dict) -> dict:
    """Recovery effort of the locked strategies over unlocked LQR's, pushed from a bound (Fig. 7b)."""
    rec = [r for r in _ok(tables["outcomes"]) if r.get("push_from")]
    if not rec:
        return {}
    ref = {r["y_target"]: r for r in rec if r["strategy"] == "lqr" and not r["locked"]}
    ratios = {}
    for s in strategy_order({r["strategy"] for r in rec if r["locked"]}):
        rows = [r for r in rec if r["strategy"] == s and r["locked"]]
        vals = [r["effort"] / ref[r["y_target"]]["effort"] for r in rows if r["y_target"] in ref]
        vals_rel = [r["effort_rel"] / ref[r["y_target"]]["effort_rel"] for r in rows
                    if r["y_target"] in ref and ref[r["y_target"]]["effort_rel"]]
        if vals:
            ratios[f"{s}_locked"] = {"effort_ratio": _range(vals), "effort_rel_ratio": _range(vals_rel),
                                     "all_survived": all(r["survived"] for r in rows)}
    return {"recovery_effort_vs_lqr_unlocked": ratios | {
        "lqr_unlocked_all_survived": all(r["survived"] for r in ref.values())}}


def _pushes(tables: dict) -> dict:
    """The outcomes of the fixed pushes (Fig. 5) and the bounds at their poses."""
    fixed = [r for r in _ok(tables["outcomes"]) if not r.get("push_from")]
    if not fixed:
        return {}
    at = {(f["pose"], f["y_target"]) for f in fixed}
    return {"pushes": [{k: r.get(k) for k in ("pose", "y_target", "strategy", "locked", "push", "survived", "reason",
                                              "t_fail", "last_switch_s", "peak_cop")} for r in fixed],
            "bounds_at_pushes": [{k: r.get(k) for k in ("pose", "y_target", "strategy", "locked", "p_plus", "p_minus")}
                                 for r in _ok(tables["bounds"]) if (r["pose"], r["y_target"]) in at]}


def _com_x(tables: dict) -> dict:
    """The CoM x [m] of the poses per criterion, and ATR-robust minus LQR-robust (Fig. 4a)."""
    out: dict[str, dict | None] = {}
    com = {label: _range([r["x_com"] for r in _poses(tables, label)]) for label in _labels(tables)}
    if com:
        out["com_x"] = com
    atr, lqr = _by_height(_poses(tables, "robust-atr")), _by_height(_poses(tables, "robust-lqr"))
    if atr and lqr:
        out["com_x_robust_atr_minus_lqr"] = _range([atr[y]["x_com"] - lqr[y]["x_com"] for y in atr if y in lqr])
    return out


def _atr_vs_utr(tables: dict) -> dict:
    """The heights at which ATR is more robust to negative pushes, UTR to positive ones."""
    cmp_ = {}
    for label in _labels(tables):
        atr, utr = _by_height(_bounds(tables, label, "atr")), _by_height(_bounds(tables, label, "utr"))
        ys = sorted(set(atr) & set(utr))
        if ys:
            cmp_[label] = {"atr_more_robust_negative": [y for y in ys if atr[y]["p_minus"] < utr[y]["p_minus"]],
                           "utr_more_robust_positive": [y for y in ys if utr[y]["p_plus"] > atr[y]["p_plus"]],
                           "heights": ys}
    return {"atr_vs_utr": cmp_} if cmp_ else {}


def headline_numbers(tables: dict, manifest: dict) -> dict:
    """The numbers the paper states, computed from this study's tables (what exists of them)."""
    out: dict = {"study": manifest.get("name")}
    for part in (_gains_over_lqr, _own_pose_gains, _locked_gains, _recovery_effort, _pushes, _com_x, _atr_vs_utr):
        out |= part(tables)
    return out


def _pct(r: dict | None) -> str:
    if not r:
        return "n/a"
    return f"{round(100 * r['min']) + 0:.0f} % to {round(100 * r['max']) + 0:.0f} %"  # + 0: no "-0 %"


def comparison_rows(numbers: dict[str, dict]) -> list[tuple[str, str, str]]:
    """(claim, paper, ours) for every number the paper states that the given studies computed."""
    def first(key):
        for n in numbers.values():
            if key in n:
                return n[key]
        return None

    rows = []
    gains = first("gains_over_lqr") or {}
    for label, fig, paper in (("effort", "4d", "10 % to 77 %"), ("robust-atr", "4e", "10 % to 77 %"),
                              ("robust-utr", "4f", "largest 149 %")):
        g = gains.get(label)
        if g:
            ours = "; ".join(f"{s.upper()} {_pct(v['all'])}" for s, v in g.items())
            rows.append((f"Fig. {fig}: gain of ATR/UTR (and MNP, not in the paper) over LQR (magnitude ratio - 1, "
                         f"p+ and p-) at "
                         f"{pose_name(label)} poses", paper, ours))
    every = [v["all"] for g in gains.values() for s, v in g.items() if s in ("atr", "utr") and v.get("all")]
    if every:
        rows.append(("Figs. 4d-f: range of all relative gains of ATR and UTR", "10 % to 149 %",
                     _pct({"min": min(e["min"] for e in every), "max": max(e["max"] for e in every)})))
    own = first("own_pose_gains") or {}
    for s, paper in (("utr", "39 % to 57 %"), ("atr", "51 % to 74 %"), ("mnp", "(not in the paper)")):
        if s in own:
            rows.append((f"Fig. 4c: {s.upper()} at its own robust poses vs LQR at its own, gain of min(p+, -p-)",
                         paper, _pct(own[s]["smaller"])))
    locked = first("locked_gains") or {}
    for key, v in sorted(locked.items(), key=lambda kv: not kv[0].endswith("@effort")):
        if key.startswith("atr_locked"):
            label = key.split("@", 1)[1]
            rows.append((f"Fig. 7a: joint-locked ATR vs unlocked LQR at {pose_name(label)} poses, gains over "
                         f"heights and sides", ">= 46 %" if label == "effort" else "(not in the paper)",
                         f"{_pct(v)} (smallest {100 * v['min']:.0f} %)"))
    rec = first("recovery_effort_vs_lqr_unlocked") or {}
    if "atr_locked" in rec:
        v = rec["atr_locked"]
        e = v["effort_ratio"]
        rows.append(("Fig. 7b: recovery effort of locked ATR / unlocked LQR at push = LQR p+",
                     "significantly smaller (< 1)",
                     f"{e['min']:.2f} to {e['max']:.2f} (integral of squared torques); "
                     f"{_fmt_range(v['effort_rel_ratio'])} above steady state"))
    return rows + _push_and_pose_rows(first)



def _push_and_pose_rows(first: Callable) -> list[tuple[str, str, str]]:
    """(claim, paper, ours) for the fixed pushes (Fig. 5), the CoM x of the poses (Fig. 4a) and
    where ATR or UTR is the more robust; ``first(key)``: the first study's numbers under ``key``."""
    rows = []
    pushes = first("pushes") or []
    for p in sorted({r["push"] for r in pushes}, reverse=True):
        here = [r for r in pushes if r["push"] == p and not r["locked"]]
        order = strategy_order({r["strategy"] for r in here})
        ours = ", ".join(
            f"{r['strategy'].upper()} {'recovers' if r['survived'] else 'fails (' + str(r['reason']) + ')'}"
            for r in sorted(here, key=lambda r: order.index(r["strategy"])))
        paper = "LQR fails, ATR and UTR recover" if abs(p - 45) < 1e-9 else "(not in the paper)"
        rows.append((f"Fig. 5: push {p:g} kg m/s at y_CoM = {here[0]['y_target']:g} m, least-effort pose",
                     paper, ours))
    d = first("com_x_robust_atr_minus_lqr")
    if d:
        rows.append(("Fig. 4a: CoM x of ATR-robust minus LQR-robust poses", "0 (same within resolution)",
                     f"{1000 * d['min']:.1f} mm to {1000 * d['max']:.1f} mm"))
    cmp_ = first("atr_vs_utr") or {}
    for label, v in cmp_.items():
        if label not in ("effort", "robust-atr", "robust-utr"):
            continue
        n = len(v["heights"])
        rows.append((f"ATR more robust than UTR to negative pushes ({pose_name(label)} poses)", "always",
                     f"at {len(v['atr_more_robust_negative'])} of {n} heights"))
        rows.append((f"UTR more robust than ATR to positive pushes ({pose_name(label)} poses)",
                     "except y_CoM ~ 0.90-0.96 m", f"at {len(v['utr_more_robust_positive'])} of {n} heights "
                     f"({', '.join(f'{y:g}' for y in v['utr_more_robust_positive']) or 'none'})"))
    return rows


def _fmt_range(r: dict | None) -> str:
    return "n/a" if not r else f"{r['min']:.2f} to {r['max']:.2f}"


def write_comparison(folder: str | Path, numbers: dict[str, dict]) -> Path:
    """``comparison.md``: the paper's numbers beside ours (generated; see results/REPORT.md for the discussion)."""
    folder = Path(folder)
    rows = comparison_rows(numbers)
    lines = ["# Paper vs this run (generated by balance-opt; do not edit)", "",
             "| claim | paper | ours |", "| --- | --- | --- |"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    if not rows:
        lines.append("| (no number of the paper is computed by this study) | | |")
    path = folder / "comparison.md"
    path.write_text("\n".join(lines) + "\n")
    return path
