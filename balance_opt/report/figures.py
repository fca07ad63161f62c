"""The study figures (the paper's Figs. 4a-f, 5, 6, 7a-b), drawn from result tables.

Every function here takes the tables of a study (lists of row dicts, as
:func:`balance_opt.study.read_study` returns them) and its manifest, never a model or
a simulator: ``balance-opt plot`` redraws everything without recomputing. Figures
are written as PDF (vector) and PNG with :func:`balance_opt.report.plots.save` (pinned metadata:
redrawing unchanged tables gives the same bytes), in :data:`balance_opt.report.plots.STYLE`. Impulses are in
kg m/s; p- is drawn negative. The numbers the paper states are in :mod:`balance_opt.report.comparison`; the
survival maps and animations of a study in :func:`balance_opt.report.mapplots.draw_maps` and
:func:`balance_opt.report.animate.draw_animations`.
Drawing uses matplotlib's object API only: importing this module chooses no backend.
"""

from __future__ import annotations

from pathlib import Path
from typing import AbstractSet, Callable

import matplotlib
import numpy as np
from matplotlib.lines import Line2D

from balance_opt.errors import ConfigError
from balance_opt.reasons import label as reason_label
from balance_opt.reasons import marker as reason_marker
from balance_opt.reasons import ordered as ordered_reasons
from balance_opt.report.columns import POSES
from balance_opt.report.plots import STRATEGY_COLORS, STYLE, plot_trajectory, save, strategy_color, subplots
from balance_opt.report.rows import adapting as _adapting
from balance_opt.report.rows import bounds as _bounds
from balance_opt.report.rows import foot as _foot
from balance_opt.report.rows import labels as _labels
from balance_opt.report.rows import ok as _ok
from balance_opt.report.rows import pose_name, strategy_order
from balance_opt.report.rows import poses as _poses
from balance_opt.report.rows import rot as _rot
from balance_opt.report.rows import sorted_rows as _sorted
from balance_opt.report.rows import strategies as _strategies
from balance_opt.report.rows import trajectories as _trajectories

__all__ = ["draw", "FIGURES", "pose_name", "limit_handles"]

POSE_MARKERS = {"effort": "o", "robust-lqr": "s", "robust-atr": "^", "robust-utr": "v", "robust-mnp": "D"}
POSE_COLORS = {"effort": "tab:green", "robust-lqr": "tab:gray", "robust-atr": "tab:blue", "robust-utr": "tab:orange",
               "robust-mnp": "tab:purple"}
IMPULSE = "impulse at the CoM [kg m/s]"


def _color(tables: dict, s: str) -> str:
    return strategy_color(s, _strategies(tables))


def _bound_lines(ax, rows: list[dict], color, label: str, ls_plus="-", ls_minus="--", marker="o") -> set[str]:
    """p+ (solid, filled markers) and p- (dashed, open markers) over y_CoM. Where bounds.csv says
    what limits a bound (``limit_plus_reason``), its point is drawn with that reason's marker
    (:func:`balance_opt.reasons.marker`), else with ``marker``. Returns the reasons drawn."""
    if not rows:
        return set()
    y = [r["y_target"] for r in rows]
    seen: set[str] = set()
    for side, ls, filled in (("plus", ls_plus, True), ("minus", ls_minus, False)):
        values = [r[f"p_{side}"] for r in rows]
        ax.plot(y, values, ls, color=color, lw=1.3, label=f"{label}: p{'+' if side == 'plus' else '-'}")
        for yi, v, r in zip(y, values, rows):
            reason = r.get(f"limit_{side}_reason")
            m = marker
            if isinstance(reason, str) and reason:  # none where the bound was found without its limits
                m = reason_marker(reason)
                seen.add(reason)
            ax.plot([yi], [v], m, color=color, ms=4.5, mfc=color if filled else "white", mew=1.0)
    return seen


def limit_handles(reasons: AbstractSet[str]) -> list[Line2D]:
    """Legend entries for the reasons that limit the bounds drawn.

    Parameters
    ----------
    reasons : set of str
        Reason names (bounds.csv's ``limit_*_reason``); a name :mod:`balance_opt.reasons` does not
        hold gets its fallback marker and its name in words.

    Returns
    -------
    list of matplotlib.lines.Line2D
        One marker-only entry per reason, in the table's order, labelled with the table's label.
    """
    return [Line2D([], [], ls="", marker=reason_marker(r), color="k", mfc="0.6", ms=5, label=reason_label(r))
            for r in ordered_reasons(reasons)]


def _finish_bounds(ax, title: str, reasons: AbstractSet[str] = frozenset()) -> None:
    """Axes labels, the curves' legend and, for the reasons drawn, a legend of the limit markers,
    both outside the axes (right) so that they never cover data."""
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("CoM height y_CoM [m]")
    ax.set_ylabel(IMPULSE)
    ax.set_title(title)
    first = ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    if reasons:
        ax.add_artist(first)
        ax.legend(handles=limit_handles(reasons), fontsize=7, loc="lower left", bbox_to_anchor=(1.01, 0.0),
                  title="bound limited by (filled p+, open p-)", title_fontsize=7)


# --------------------------------------------------------------------- Fig. 4
def fig4a(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """CoM locations (x_CoM, y_CoM) of the optimal poses per pose criterion."""
    with matplotlib.rc_context(STYLE):
        fig, ax = subplots(figsize=(5.0, 4.2))
        for label in _labels(tables):
            rows = _poses(tables, label)
            if rows:
                ax.plot([r["x_com"] for r in rows], [r["y_com"] for r in rows], "-",
                        marker=POSE_MARKERS.get(label, "o"), color=POSE_COLORS.get(label), ms=4, lw=1.2,
                        label=pose_name(label))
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
    n = POSES.links("joint{}_x", all_rows[0])  # links: joints 0 (ankle) ... n (top of the last link)
    x_cols, y_cols = POSES.names("joint{}_x", n), POSES.names("joint{}_y", n)
    xs_all = [r[c] for r in all_rows for c in x_cols] + list(foot)
    ys_all = [r[c] for r in all_rows for c in y_cols]
    left, right = min(xs_all) - 0.03, max(xs_all) + 0.03
    spacing = (right - left) * 1.15  # [m] between the ankles of neighbouring heights
    y_lim = (-0.14, max(ys_all) + 0.05)
    width = spacing * len(heights)
    with matplotlib.rc_context(STYLE):
        fig, axes = subplots(len(labels), 1, figsize=(min(2.0 + 1.6 * len(heights), 14.0), 2.6 * len(labels) + 0.6),
                                 sharex=True, squeeze=False)
        for ax, label in zip(axes[:, 0], labels):
            for r in _poses(tables, label):
                dx = spacing * heights.index(r["y_target"])
                xs = [r[c] + dx for c in x_cols]
                ys = [r[c] for c in y_cols]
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
    with matplotlib.rc_context(STYLE):
        fig, ax = subplots()
        reasons: set[str] = set()
        for s in _strategies(tables, False):
            reasons |= _bound_lines(ax, _bounds(tables, f"robust-{s}", s), _color(tables, s),
                                    f"{s.upper()} at {s.upper()}-robust poses",
                                    marker=POSE_MARKERS.get(f"robust-{s}", "o"))
        _finish_bounds(ax, "(4c) bounds of each strategy at its own robust poses", reasons)
        return save(fig, folder / "fig4c")


def _bounds_at(pose: str, tag: str, title: str) -> Callable:
    def figure(tables: dict, manifest: dict, folder: Path) -> list[Path]:
        with matplotlib.rc_context(STYLE):
            fig, ax = subplots()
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
    with matplotlib.rc_context(STYLE):
        fig, ax = subplots()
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
    with matplotlib.rc_context(STYLE):
        fig, ax = subplots()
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
    with matplotlib.rc_context(STYLE):
        fig, (ax1, ax2) = subplots(1, 2, figsize=(9.0, 3.8))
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
