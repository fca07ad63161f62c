"""The study figures (the paper's Figs. 4a-f, 5, 6, 7a-b) and headline numbers, drawn from result tables.

Every function here takes the tables of a study (lists of row dicts, as
:func:`balance_opt.study.read_study` returns them) and its manifest, never a model or
a simulator: ``balance-opt plot`` redraws everything without recomputing. Figures
are written as PDF (vector) and PNG with :func:`balance_opt.plots.save` (pinned metadata:
redrawing unchanged tables gives the same bytes), in :data:`balance_opt.plots.STYLE`. Impulses are in kg m/s; p- is drawn negative.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .plots import STRATEGY_COLORS, STYLE, plot_trajectory, save, strategy_color, strategy_order  # noqa: E402
from .exceptions import ConfigError

__all__ = ["draw", "FIGURES", "headline_numbers", "write_comparison", "pose_name", "draw_maps", "draw_animations"]

POSE_MARKERS = {"effort": "o", "robust-lqr": "s", "robust-atr": "^", "robust-utr": "v", "robust-mnp": "D"}
POSE_COLORS = {"effort": "tab:green", "robust-lqr": "tab:gray", "robust-atr": "tab:blue", "robust-utr": "tab:orange",
               "robust-mnp": "tab:purple"}
IMPULSE = "impulse at the CoM [kg m/s]"


def pose_name(label: str) -> str:
    """A legend name for a pose criterion label (``effort``, ``robust-atr``, ...)."""
    if label == "effort":
        return "least steady-state effort"
    crit, _, strategy = label.partition("-")
    return f"{strategy.upper()}-{'robust' if crit == 'robust' else crit}"


def _ok(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r.get("task_status") == "ok"]


def _sorted(rows: list[dict], key: str = "y_target") -> list[dict]:
    return sorted(rows, key=lambda r: r[key])


def _bounds(tables: dict, pose: str, strategy: str, locked: bool = False) -> list[dict]:
    return _sorted([r for r in _ok(tables["bounds"])
                    if r["pose"] == pose and r["strategy"] == strategy and bool(r["locked"]) == locked])


def _strategies(tables: dict, locked: bool | None = None) -> list[str]:
    """The strategies with bounds in the tables (``locked``: only those with locked or unlocked bounds)."""
    return strategy_order({r["strategy"] for r in _ok(tables["bounds"])
                           if locked is None or bool(r["locked"]) == locked})


def _adapting(tables: dict) -> list[str]:
    """The strategies that adapt the torques (every one but the default law alone, lqr)."""
    return [s for s in _strategies(tables, False) if s != "lqr"]


def _color(tables: dict, s: str) -> str:
    return strategy_color(s, _strategies(tables))


def _poses(tables: dict, label: str) -> list[dict]:
    return _sorted([r for r in _ok(tables["poses"]) if r["pose"] == label])


def _labels(tables: dict) -> list[str]:
    seen: list[str] = []
    for r in tables["poses"]:
        if r["pose"] not in seen:
            seen.append(r["pose"])
    return seen


def _rot(manifest: dict) -> tuple[float, float]:
    return tuple(manifest["robot"]["rot"])


def _foot(manifest: dict) -> tuple[float, float]:
    return tuple(manifest["robot"]["foot"])


# What ends the first failing push just beyond a bound (bounds.csv's limit_*_reason), one marker each.
REASON_MARKERS = {"cop_left_rot": "o", "lift_off": "^", "alpha_out_of_range": "D", "fall": "v",
                  "not_recovered": "X", "p_max": "*"}
REASON_NAMES = {"cop_left_rot": "CoP left RoT", "lift_off": "lift-off (f_y = 0)", "alpha_out_of_range": "alpha out of [0, 1]",
                "fall": "fall", "not_recovered": "not recovered at horizon", "p_max": "capped at p_max"}


def _bound_lines(ax, rows: list[dict], color, label: str, ls_plus="-", ls_minus="--", marker="o") -> set[str]:
    """p+ (solid, filled markers) and p- (dashed, open markers) over y_CoM. Where bounds.csv says
    what limits a bound (``limit_plus_reason``), its point is drawn with that reason's marker
    (:data:`REASON_MARKERS`), else with ``marker``. Returns the reasons drawn."""
    if not rows:
        return set()
    y = [r["y_target"] for r in rows]
    seen: set[str] = set()
    for side, ls, filled in (("plus", ls_plus, True), ("minus", ls_minus, False)):
        values = [r[f"p_{side}"] for r in rows]
        ax.plot(y, values, ls, color=color, lw=1.3, label=f"{label}: p{'+' if side == 'plus' else '-'}")
        for yi, v, r in zip(y, values, rows):
            reason = r.get(f"limit_{side}_reason")
            m = REASON_MARKERS.get(reason, marker)
            if reason in REASON_MARKERS:
                seen.add(reason)
            ax.plot([yi], [v], m, color=color, ms=4.5, mfc=color if filled else "white", mew=1.0)
    return seen


def _finish_bounds(ax, title: str, reasons: set[str] = frozenset()) -> None:
    """Axes labels, the curves' legend and, for the reasons drawn, a legend of the limit markers,
    both outside the axes (right) so that they never cover data."""
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("CoM height y_CoM [m]")
    ax.set_ylabel(IMPULSE)
    ax.set_title(title)
    first = ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    if reasons:
        handles = [matplotlib.lines.Line2D([], [], ls="", marker=REASON_MARKERS[r], color="k", mfc="0.6", ms=5,
                                           label=REASON_NAMES[r]) for r in REASON_MARKERS if r in reasons]
        ax.add_artist(first)
        ax.legend(handles=handles, fontsize=7, loc="lower left", bbox_to_anchor=(1.01, 0.0),
                  title="bound limited by (filled p+, open p-)", title_fontsize=7)


# --------------------------------------------------------------------- Fig. 4
def fig4a(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """CoM locations (x_CoM, y_CoM) of the optimal poses per pose criterion."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(5.0, 4.2))
        for label in _labels(tables):
            rows = _poses(tables, label)
            if rows:
                ax.plot([r["x_com"] for r in rows], [r["y_com"] for r in rows], "-", marker=POSE_MARKERS.get(label, "o"),
                        color=POSE_COLORS.get(label), ms=4, lw=1.2, label=pose_name(label))
        lo, hi = _rot(manifest)
        for edge in (lo, hi):
            ax.axvline(edge, color="k", ls=":", lw=0.8)
        ax.axvline(0.0, color="k", lw=0.5, alpha=0.5)
        ax.text(hi, ax.get_ylim()[0], " RoT edge", rotation=90, va="bottom", ha="right", fontsize=7)
        ax.set_xlabel("CoM x_CoM [m] (ankle at 0, toes at +x)")
        ax.set_ylabel("CoM height y_CoM [m]")
        ax.set_title("(4a) CoM location of the optimal poses")
        ax.legend(fontsize=7)
        return save(fig, folder / "fig4a")


def fig4b(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """Stick figures of the optimal poses: one row per criterion, the heights side by side (each
    on its own foot, shifted along x, labelled with its CoM height), for any number of links."""
    labels = [lb for lb in _labels(tables) if _poses(tables, lb)]
    if not labels:
        raise ConfigError("no pose was optimised successfully")
    all_rows = [r for lb in labels for r in _poses(tables, lb)]
    heights = sorted({r["y_target"] for r in all_rows})
    foot, (lo, hi) = _foot(manifest), _rot(manifest)
    n_joints = sum(1 for k in all_rows[0] if k.startswith("joint") and k.endswith("_x"))
    xs_all = [r[f"joint{j}_x"] for r in all_rows for j in range(n_joints)] + list(foot)
    ys_all = [r[f"joint{j}_y"] for r in all_rows for j in range(n_joints)]
    left, right = min(xs_all) - 0.03, max(xs_all) + 0.03
    spacing = (right - left) * 1.15  # [m] between the ankles of neighbouring heights
    y_lim = (-0.14, max(ys_all) + 0.05)
    width = spacing * len(heights)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(len(labels), 1, figsize=(min(2.0 + 1.6 * len(heights), 14.0), 2.6 * len(labels) + 0.6),
                                 sharex=True, squeeze=False)
        for ax, label in zip(axes[:, 0], labels):
            for r in _poses(tables, label):
                dx = spacing * heights.index(r["y_target"])
                xs = [r[f"joint{j}_x"] + dx for j in range(n_joints)]
                ys = [r[f"joint{j}_y"] for j in range(n_joints)]
                ax.plot(xs, ys, "-", color="tab:blue", lw=1.4, solid_capstyle="round")
                ax.plot(xs[1:-1], ys[1:-1], "o", color="tab:blue", ms=2.5)
                ax.plot(r["x_com"] + dx, r["y_com"], "x", color="tab:red", ms=4)
                ax.plot([foot[0] + dx, foot[1] + dx], [0, 0], "-", color="k", lw=3, solid_capstyle="butt")
                ax.plot([lo + dx, hi + dx], [-0.03, -0.03], "-", color="tab:red", lw=2, solid_capstyle="butt")
                ax.text(dx + 0.5 * (foot[0] + foot[1]), -0.06, f"{r['y_target']:g} m", ha="center", va="top",
                        fontsize=7)
            ax.set_xlim(left, left + width)
            ax.set_ylim(y_lim)
            ax.set_aspect("equal", adjustable="box")
            ax.set_title(pose_name(label), fontsize=8)
            ax.set_ylabel("y [m]")
        axes[-1, 0].set_xlabel("x [m] (each pose shifted by a multiple of "
                               f"{spacing:.2f} m; labels: target CoM height y_CoM)")
        fig.suptitle("(4b) optimal poses (x: CoM; black: foot; red: Region of Trust)", fontsize=9)
        return save(fig, folder / "fig4b")


def fig4c(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """Bounds of every strategy, each at its own robust poses."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots()
        reasons: set[str] = set()
        for s in _strategies(tables, False):
            reasons |= _bound_lines(ax, _bounds(tables, f"robust-{s}", s), _color(tables, s),
                                    f"{s.upper()} at {s.upper()}-robust poses", marker=POSE_MARKERS.get(f"robust-{s}", "o"))
        _finish_bounds(ax, "(4c) bounds of each strategy at its own robust poses", reasons)
        return save(fig, folder / "fig4c")


def _bounds_at(pose: str, tag: str, title: str) -> Callable:
    def figure(tables: dict, manifest: dict, folder: Path) -> list[Path]:
        with plt.rc_context(STYLE):
            fig, ax = plt.subplots()
            reasons: set[str] = set()
            for s in _strategies(tables, False):
                reasons |= _bound_lines(ax, _bounds(tables, pose, s), _color(tables, s), s.upper())
            _finish_bounds(ax, f"({tag}) bounds at the {title} poses", reasons)
            return save(fig, folder / f"fig{tag}")

    figure.__name__ = f"fig{tag}"
    figure.__doc__ = f"Bounds of every strategy over y_CoM at the {title} poses."
    return figure


fig4d = _bounds_at("effort", "4d", "least-effort")
fig4e = _bounds_at("robust-atr", "4e", "ATR(/LQR)-robust")
fig4f = _bounds_at("robust-utr", "4f", "UTR-robust")


# --------------------------------------------------------------------- Fig. 5
def _trajectories(tables: dict) -> dict[tuple, SimpleNamespace]:
    """Sampled trajectories by (pose, y, strategy, locked, push), as objects plot_trajectory draws."""
    groups: dict[tuple, list[dict]] = {}
    for r in tables["trajectories"]:
        groups.setdefault((r["pose"], r["y_target"], r["strategy"], bool(r["locked"]), r["push"]), []).append(r)
    outcomes = {(o["pose"], o["y_target"], o["strategy"], bool(o["locked"]), o["push"]): o
                for o in _ok(tables["outcomes"])}
    out = {}
    for key, rows in groups.items():
        rows = sorted(rows, key=lambda r: r["t"])
        n = sum(1 for k in rows[0] if k.startswith("tau") and k[3:].isdigit() and rows[0][k] is not None)
        o = outcomes.get(key, {})
        out[key] = SimpleNamespace(
            t=np.array([r["t"] for r in rows]),
            tau=np.array([[r[f"tau{i + 1}"] for i in range(n)] for r in rows]),
            cop=np.array([r["cop"] for r in rows]),
            com=np.array([[r["x_com"], r["y_com"]] for r in rows]),
            q=np.array([[r.get(f"q{i + 1}", np.nan) for i in range(n)] for r in rows]),
            grf=np.array([[r.get("fx", np.nan), r.get("fy", np.nan)] for r in rows]),
            mode=np.array([r.get("mode", 0) for r in rows]),
            strategy=key[2],
            outcome=SimpleNamespace(survived=bool(o.get("survived")), reason=o.get("reason", "?"),
                                    t_fail=o.get("t_fail"), last_switch_s=o.get("last_switch_s")),
        )
    return out


def fig5(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """Torques, CoP and CoM x over time, one figure per (pose, height, push): the paper's Fig. 5."""
    trajs = _trajectories(tables)
    if not trajs:
        raise ConfigError("no sampled trajectory in the results")
    written = []
    cases = sorted({(k[0], k[1], k[4]) for k in trajs if not k[3]}, key=lambda c: (c[0], c[1], -c[2]))
    several_heights = len({c[1] for c in cases}) > 1 or len({c[0] for c in cases}) > 1
    for pose, y, push in cases:
        order = strategy_order({k[2] for k in trajs})
        items = [trajs[k] for k in sorted(trajs, key=lambda k: order.index(k[2]))
                 if k[0] == pose and k[1] == y and k[4] == push and not k[3]]
        name = f"fig5_p{push:g}" + (f"_{pose}_y{y:g}" if several_heights else "")
        title = (f"(5a) joint torques, push {push:g} kg m/s at y_CoM = {y:g} m "
                 f"({pose_name(pose)} pose)")
        written += plot_trajectory(items, folder / name, rot=_rot(manifest), title=title, foot=_foot(manifest))
    return written


# --------------------------------------------------------------------- Fig. 6
def fig6(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """min(p+, -p-) over the steady-state effort Phi^T Phi of the poses, per strategy and pose
    criterion; each point labelled with its CoM height (the curves are joined in height order)."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots()
        strategies = _adapting(tables) or ["lqr"]
        for label in _labels(tables):
            for s in strategies:
                rows = _bounds(tables, label, s)  # joined in order of CoM height
                if not rows:
                    continue
                color = _color(tables, s)
                ax.plot([r["effort"] for r in rows], [r["smaller"] for r in rows], "-", color=color,
                        marker=POSE_MARKERS.get(label, "o"), ms=4.5, lw=1.0,
                        label=f"{s.upper()} str., {pose_name(label)} poses")
                for r in rows:
                    ax.annotate(f"{r['y_target']:g}", (r["effort"], r["smaller"]), textcoords="offset points",
                                xytext=(3, 3), fontsize=5.5, color=color)
        ax.set_xscale("log")
        ax.set_xlabel("steady-state effort Phi^T Phi [N^2 m^2] (labels: y_CoM [m]; joined in order of y_CoM)")
        ax.set_ylabel("min(p+, -p-) [kg m/s]")
        ax.set_title("(6) smaller admissible impulse over steady-state effort")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        return save(fig, folder / "fig6")


# --------------------------------------------------------------------- Fig. 7
def _locked_pose(tables: dict) -> str:
    for label in _labels(tables):
        if any(r["pose"] == label and r["locked"] for r in _ok(tables["bounds"])):
            return label
    raise ConfigError("no joint-locked bound in the results")


def fig7a(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """Bounds of LQR with unlocked joints against every strategy with locked knee and hip."""
    pose = _locked_pose(tables)
    markers = {"lqr": "s", "atr": "^", "utr": "v", "mnp": "D"}
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots()
        reasons = _bound_lines(ax, _bounds(tables, pose, "lqr"), STRATEGY_COLORS["lqr"], "LQR, unlocked")
        for s in _strategies(tables, True):
            color = STRATEGY_COLORS["locked"] if s == "lqr" else _color(tables, s)
            reasons |= _bound_lines(ax, _bounds(tables, pose, s, True), color, f"{s.upper()}, locked",
                                    marker=markers.get(s, "o"))
        _finish_bounds(ax, f"(7a) joint-locked vs unlocked bounds ({pose_name(pose)} poses)", reasons)
        return save(fig, folder / "fig7a")


def fig7b(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """Recovery effort for pushes equal to a bound, per strategy/locking: the headline (left) is the
    effort above steady state, int (tau - Phi)^T (tau - Phi) dt, which holding torque does not
    inflate; the total int tau^T tau dt is on the right. Bars grouped around one tick per height."""
    rows = [r for r in _ok(tables["outcomes"]) if r.get("push_from")]
    if not rows:
        raise ConfigError("no push_from outcome in the results")
    series: dict[tuple, list[dict]] = {}
    for r in rows:
        series.setdefault((r["strategy"], bool(r["locked"]), r["pose"]), []).append(r)
    heights = sorted({r["y_target"] for r in rows})
    with plt.rc_context(STYLE):
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9.0, 3.8))
        keys = sorted(series, key=lambda k: (not k[1], k[0]))
        width = 0.8 / max(len(keys), 1)  # in tick units: one tick per height
        for i, key in enumerate(keys):
            s, locked, pose = key
            rs = _sorted(series[key])
            color = STRATEGY_COLORS["locked"] if (s == "lqr" and locked) else _color(tables, s)
            label = f"{s.upper()}, {'locked' if locked else 'unlocked'}"
            x = np.array([heights.index(r["y_target"]) for r in rs]) + (i - (len(keys) - 1) / 2) * width
            hatch = None if locked else "//"
            for ax, col in ((ax1, "effort_rel"), (ax2, "effort")):
                vals = [r[col] for r in rs]
                ax.bar(x, vals, width=width, color=color, alpha=0.85, hatch=hatch, edgecolor="k", lw=0.4,
                       label=label)
                for xi, r in zip(x, rs):
                    if not r["survived"]:
                        ax.text(xi, 0, "x", ha="center", va="bottom", color="tab:red", fontsize=8)
        push_from = rows[0]["push_from"]
        ax1.set_ylabel("int (tau - Phi)^T (tau - Phi) dt [N^2 m^2 s]")
        ax2.set_ylabel("int tau^T tau dt [N^2 m^2 s]")
        ax1.set_title("recovery effort above steady state", fontsize=9)
        ax2.set_title("total effort (includes the holding torque)", fontsize=9)
        for ax in (ax1, ax2):
            ax.set_xticks(range(len(heights)), [f"{y:g}" for y in heights])
            ax.set_xlim(-0.6, len(heights) - 0.4)
            ax.set_xlabel("CoM height y_CoM [m]")
            ax.set_ylim(0, ax.get_ylim()[1] * 1.15)
        ax2.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        fig.suptitle(f"(7b) recovery effort for pushes equal to the {push_from} (x: not recovered)", fontsize=9)
        fig.tight_layout()
        return save(fig, folder / "fig7b")


FIGURES: dict[str, Callable] = {"fig4a": fig4a, "fig4b": fig4b, "fig4c": fig4c, "fig4d": fig4d, "fig4e": fig4e,
                                "fig4f": fig4f, "fig5": fig5, "fig6": fig6, "fig7a": fig7a, "fig7b": fig7b}


def draw(name: str, tables: dict, manifest: dict, folder: str | Path) -> list[Path]:
    """Draw figure ``name`` of a study into ``folder``; returns the files written (PDF and PNG)."""
    if name not in FIGURES:
        raise ConfigError(f"unknown figure {name!r}; choose from {', '.join(FIGURES)}")
    return FIGURES[name](tables, manifest, Path(folder))


# ------------------------------------------------------------ headline numbers
def _gain(a: float, b: float) -> float | None:
    """Relative gain |a| / |b| - 1, or None when b is 0."""
    return abs(a) / abs(b) - 1.0 if b else None


def _range(values: list) -> dict | None:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return {"min": min(vals), "max": max(vals), "count": len(vals)} if vals else None


def _by_height(rows: list[dict]) -> dict[float, dict]:
    return {r["y_target"]: r for r in rows}


def headline_numbers(tables: dict, manifest: dict) -> dict:
    """The numbers the paper states, computed from this study's tables (what exists of them)."""
    out: dict = {"study": manifest.get("name")}
    labels = _labels(tables)
    gains = {}
    for label in labels:
        lqr = _by_height(_bounds(tables, label, "lqr"))
        if not lqr:
            continue
        per = {}
        for s in _adapting(tables):
            rows = _bounds(tables, label, s)
            vals = {"plus": [], "minus": []}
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
    if gains:
        out["gains_over_lqr"] = gains
    own_lqr = _by_height(_bounds(tables, "robust-lqr", "lqr"))
    if own_lqr:
        own = {}
        for s in _adapting(tables):
            rows = _bounds(tables, f"robust-{s}", s)
            vals = {"smaller": [], "plus": [], "minus": []}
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
        out["own_pose_gains"] = own
        out["own_pose_asymmetry"] = asym
    locked = {}
    for label in labels:
        unl = _by_height(_bounds(tables, label, "lqr"))
        for s in _strategies(tables, True):
            rows = _bounds(tables, label, s, True)
            vals = [g for r in rows if (b := unl.get(r["y_target"])) is not None
                    for g in (_gain(r["p_plus"], b["p_plus"]), _gain(r["p_minus"], b["p_minus"]))]
            if rows and vals:
                locked[f"{s}_locked_vs_lqr_unlocked@{label}"] = _range(vals)
    if locked:
        out["locked_gains"] = locked
    rec = [r for r in _ok(tables["outcomes"]) if r.get("push_from")]
    if rec:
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
        out["recovery_effort_vs_lqr_unlocked"] = ratios | {
            "lqr_unlocked_all_survived": all(r["survived"] for r in ref.values())}
    fixed = [r for r in _ok(tables["outcomes"]) if not r.get("push_from")]
    if fixed:
        out["pushes"] = [{k: r.get(k) for k in ("pose", "y_target", "strategy", "locked", "push", "survived", "reason",
                                                "t_fail", "last_switch_s", "peak_cop")} for r in fixed]
        out["bounds_at_pushes"] = [{k: r.get(k) for k in ("pose", "y_target", "strategy", "locked", "p_plus",
                                                          "p_minus")}
                                   for r in _ok(tables["bounds"])
                                   if (r["pose"], r["y_target"]) in {(f["pose"], f["y_target"]) for f in fixed}]
    com = {label: _range([r["x_com"] for r in _poses(tables, label)]) for label in labels}
    if com:
        out["com_x"] = com
    a, l = _by_height(_poses(tables, "robust-atr")), _by_height(_poses(tables, "robust-lqr"))
    if a and l:
        out["com_x_robust_atr_minus_lqr"] = _range([a[y]["x_com"] - l[y]["x_com"] for y in a if y in l])
    cmp_ = {}
    for label in labels:
        atr, utr = _by_height(_bounds(tables, label, "atr")), _by_height(_bounds(tables, label, "utr"))
        ys = sorted(set(atr) & set(utr))
        if ys:
            cmp_[label] = {"atr_more_robust_negative": [y for y in ys if atr[y]["p_minus"] < utr[y]["p_minus"]],
                           "utr_more_robust_positive": [y for y in ys if utr[y]["p_plus"] > atr[y]["p_plus"]],
                           "heights": ys}
    if cmp_:
        out["atr_vs_utr"] = cmp_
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
    pushes = first("pushes") or []
    for p in sorted({r["push"] for r in pushes}, reverse=True):
        here = [r for r in pushes if r["push"] == p and not r["locked"]]
        order = strategy_order({r["strategy"] for r in here})
        ours = ", ".join(f"{r['strategy'].upper()} {'recovers' if r['survived'] else 'fails (' + str(r['reason']) + ')'}"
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


# ------------------------------------------------------------- maps and animations
def draw_maps(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """One figure per (map, pose, height): the strategies' survival maps side by side (study ``maps``)."""
    from .mapplots import plot_maps
    from .maps import REASONS, SurvivalMap

    rows = tables.get("maps") or []
    specs = {m["name"]: m for m in manifest["config"].get("maps", [])}
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["map"], r["pose"], r["y_target"]), []).append(r)
    written: list[Path] = []
    several = {k[0]: sum(1 for g in groups if g[0] == k[0]) > 1 for k in groups}
    for (name, pose, y), cells in sorted(groups.items()):
        maps = []
        for s in strategy_order({c["strategy"] for c in cells}):
            mine = [c for c in cells if c["strategy"] == s]
            values = np.array(sorted({c["value"] for c in mine}))
            pushes = np.array(sorted({c["push"] for c in mine}))
            reasons = np.full((values.size, pushes.size), len(REASONS) - 1, dtype=int)
            bounds = np.full((values.size, 2), np.nan)
            for c in mine:
                i, j = np.searchsorted(values, c["value"]), np.searchsorted(pushes, c["push"])
                reasons[i, j] = REASONS.index(c["reason"]) if c["reason"] in REASONS else len(REASONS) - 1
                bounds[i] = (c["p_plus"], c["p_minus"])
            axis = mine[0]["axis"]
            meta = {}
            com = [p for p in _ok(tables["poses"]) if p["pose"] == pose and p["y_target"] == y]
            if axis == "height" and com:
                meta["com_height"] = com[0]["y_com"]
            maps.append(SurvivalMap(s, axis, values, pushes, reasons, bounds, 0.0, 0.0, meta))
        stem = name + (f"_{pose}_y{y:g}" if several[name] else "")
        title = (f"survival map '{name}': {pose_name(pose)} pose at y_CoM = {y:g} m"
                 + (f" ({specs[name]['axis']})" if name in specs and specs[name]["axis"] != "height" else ""))
        written += plot_maps(maps, folder / stem, title=title)
    return written


def draw_animations(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """The study's ``animations``: one GIF/MP4 (and filmstrip) per (animation, height) from the
    sampled trajectories; the robot from the manifest."""
    specs = manifest["config"].get("animations", [])
    if not specs:
        return []
    from .animate import animate, filmstrip
    from .dynamics import Model
    from .model import Robot

    model = Model(Robot.from_dict(manifest["robot"], source="manifest"))
    trajs = _trajectories(tables)
    order = strategy_order({k[2] for k in trajs})
    written: list[Path] = []
    for a in specs:
        heights = sorted({k[1] for k in trajs if k[0] == a["pose"] and k[4] == a["push"] and not k[3]})
        for y in heights:
            items = [trajs[k] for k in sorted(trajs, key=lambda k: order.index(k[2]))
                     if k[0] == a["pose"] and k[1] == y and k[4] == a["push"] and not k[3] and k[2] in a["strategies"]]
            if not items:
                continue
            stem = a["name"] + (f"_y{y:g}" if len(heights) > 1 else "")
            title = f"push {a['push']:g} kg m/s at the CoM, {pose_name(a['pose'])} pose at y_CoM = {y:g} m"
            folder.mkdir(parents=True, exist_ok=True)
            written.append(animate(model, items, folder / f"{stem}.{a.get('format', 'gif')}", fps=a.get("fps", 20.0),
                                   duration=a.get("duration"), title=title))
            if a.get("filmstrip"):
                written += filmstrip(model, items, folder / f"{stem}_filmstrip", times=a["filmstrip"], title=title)
    return written
