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
from matplotlib.ticker import MaxNLocator

from balance_opt.errors import ConfigError
from balance_opt.reasons import marker as reason_marker
from balance_opt.report.columns import POSES
from balance_opt.report.plots import (
    STRATEGY_COLORS,
    STYLE,
    add_notes,
    figure_title,
    limit_handles,
    limit_notes,
    place_labels,
    plot_trajectory,
    save,
    say_hidden,
    strategy_color,
    subplots,
)
from balance_opt.report.rows import adapting as _adapting
from balance_opt.report.rows import bounds as _bounds
from balance_opt.report.rows import foot as _foot
from balance_opt.report.rows import labels as _labels
from balance_opt.report.rows import ok as _ok
from balance_opt.report.rows import pose_name, strategy_order
from balance_opt.report.rows import poses as _poses
from balance_opt.report.rows import recoveries as _recoveries
from balance_opt.report.rows import rot as _rot
from balance_opt.report.rows import runs_at_bounds as _runs_at_bounds
from balance_opt.report.rows import setpoint as _setpoint
from balance_opt.report.rows import sorted_rows as _sorted
from balance_opt.report.rows import strategies as _strategies
from balance_opt.report.rows import trajectories as _trajectories
from balance_opt.report.rows import viability as _viability
from balance_opt.report.rows import viability_entries as _viability_entries
from balance_opt.report.words import mathtext

__all__ = ["draw", "FIGURES", "POSE_MARKERS", "POSE_COLORS"]

POSE_MARKERS = {"effort": "o", "robust-lqr": "s", "robust-atr": "^", "robust-utr": "v", "robust-mnp": "D"}
POSE_COLORS = {"effort": "tab:green", "robust-lqr": "tab:gray", "robust-atr": "tab:blue", "robust-utr": "tab:orange",
               "robust-mnp": "tab:purple"}
IMPULSE = "impulse at the CoM [kg m/s]"
Y_COM = r"CoM height $y_\mathrm{CoM}$ [m]"
P_PLUS, P_MINUS = "$p^+$", "$p^-$"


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
        ax.plot(y, values, ls, color=color, lw=1.3, label=f"{label}: {P_PLUS if side == 'plus' else P_MINUS}")
        for yi, v, r in zip(y, values, rows):
            reason = r.get(f"limit_{side}_reason")
            m = marker
            if isinstance(reason, str) and reason:  # none where the bound was found without its limits
                m = reason_marker(reason)
                seen.add(reason)
            ax.plot([yi], [v], m, color=color, ms=4.5, mfc=color if filled else "white", mew=1.0)
    return seen


VIABILITY_STYLES = ("-", "-.", ":")  # one line style per viability entry (p- drawn thinner)


def _viability_lines(ax, tables: dict, pose: str, color="k", label: str = "",
                     manifest: dict | None = None) -> list[str]:
    """The certified viability bounds of every viability entry at the poses of ``pose``: the reference the
    strategies' bounds are measured against (thin, with crosses; one line style per entry). An entry that
    replaces criteria keys (its manifest entry's ``criteria``) is starred in its label; the note returned
    says so (the strategies drawn beside it are under the study's criteria)."""
    own = {e.get("name") for e in ((manifest or {}).get("config") or {}).get("viability", []) if e.get("criteria")}
    for k, entry in enumerate(_viability_entries(tables)):
        rows = _viability(tables, pose, entry)
        if not rows:
            continue
        y = [r["y_target"] for r in rows]
        ls = VIABILITY_STYLES[k % len(VIABILITY_STYLES)]
        name = f"viability ({entry}{'*' if entry in own else ''}){label}"
        ax.plot(y, [r["p_plus"] for r in rows], ls, color=color, lw=0.9, marker="x", ms=4,
                label=f"{name}: {P_PLUS}")
        ax.plot(y, [r["p_minus"] for r in rows], ls, color=color, lw=0.6, marker="x", ms=3.5,
                label=f"{name}: {P_MINUS}")
    drawn = [e for e in _viability_entries(tables) if e in own and _viability(tables, pose, e)]
    return [f"* viability ({', '.join(drawn)}): under the entry's own criteria "
            f"({'; '.join(_criteria_text(manifest, e) for e in drawn)}); the strategies drawn are under the study's"
            ] if drawn else []


def _criteria_text(manifest: dict | None, entry: str) -> str:
    """An entry's criteria keys, as ``key = value`` (for a note)."""
    spec = next(e for e in ((manifest or {}).get("config") or {}).get("viability", []) if e.get("name") == entry)
    return ", ".join(f"{k.replace('_', ' ')} = {v}" for k, v in spec["criteria"].items())


def _finish_bounds(fig, ax, title: str, reasons: AbstractSet[str] = frozenset(), rows: list[dict] | None = None,
                   manifest: dict | None = None, notes: tuple[str, ...] | list[str] = ()) -> None:
    """Axes labels, the curves' legend (saying which curve lies under which) and, for the reasons
    drawn, a legend of the limit markers, both outside the axes (right) so that they never cover
    data; under the axes a note where a bound is set by the settling test or the search's cap."""
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel(Y_COM)
    ax.set_ylabel(IMPULSE)
    ax.set_title(title, fontsize=9)
    say_hidden(ax)
    first = ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    if reasons:
        ax.add_artist(first)
        ax.legend(handles=limit_handles(reasons), fontsize=7, loc="lower left", bbox_to_anchor=(1.01, 0.0),
                  title="bound limited by (filled $p^+$, open $p^-$)", title_fontsize=7)
    add_notes(fig, [*limit_notes(rows or [], manifest or {}), *notes])


# --------------------------------------------------------------------- Fig. 4
def fig4a(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """CoM locations (x_CoM, y_CoM) of the optimal poses per pose criterion."""
    with matplotlib.rc_context(STYLE):
        fig, ax = subplots(figsize=(5.0, 4.2))
        lo, hi = _rot(manifest)
        ax.axvspan(lo, hi, color="tab:red", alpha=0.07, lw=0, zorder=0, label=f"Region of Trust [{lo:g}, {hi:g}] m")
        for label in _labels(tables):
            rows = _poses(tables, label)
            if rows:
                ax.plot([r["x_com"] for r in rows], [r["y_com"] for r in rows], "-",
                        marker=POSE_MARKERS.get(label, "o"), color=POSE_COLORS.get(label), ms=4, lw=1.2,
                        label=pose_name(label))
        for edge in (lo, hi):
            ax.axvline(edge, color="k", ls=":", lw=0.8)
        ax.axvline(0.0, color="k", lw=0.5, alpha=0.5)
        ax.xaxis.set_major_locator(MaxNLocator(6))
        ax.set_xlabel(r"CoM $x_\mathrm{CoM}$ [m] (ankle at 0, toes at $+x$)")
        ax.set_ylabel(Y_COM)
        ax.set_title(figure_title(manifest, "4a", "CoM location of the optimal poses", tables), fontsize=9)
        say_hidden(ax)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        return save(fig, folder / "fig4a")


def fig4b(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """Stick figures of the optimal poses: one row per criterion, the heights side by side (each
    on its own foot, shifted along x, labelled with its CoM height), for any number of links. The
    figure's height follows from the poses' aspect, so that no band is left empty."""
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
    fig_w = min(2.0 + 1.6 * len(heights), 14.0)
    axes_h = (fig_w - 0.9) * (y_lim[1] - y_lim[0]) / width  # [inch] of one row at equal aspect
    with matplotlib.rc_context(STYLE):
        fig, axes = subplots(len(labels), 1, figsize=(fig_w, len(labels) * (axes_h + 0.45) + 0.9),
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
            ax.set_ylabel("$y$ [m]")
        axes[-1, 0].set_xlabel(f"$x$ [m] (each pose shifted by a multiple of {spacing:.2f} m; labels: target CoM "
                               r"height $y_\mathrm{CoM}$)")
        fig.suptitle(figure_title(manifest, "4b", "optimal poses (x: CoM; black: foot; red: Region of Trust)", tables),
                     fontsize=9)
        fig.set_layout_engine("constrained")
        return save(fig, folder / "fig4b")


def fig4c(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """Bounds of every strategy, each at its own robust poses."""
    with matplotlib.rc_context(STYLE):
        fig, ax = subplots()
        reasons: set[str] = set()
        drawn: list[dict] = []
        notes: list[str] = []
        for s in _strategies(tables, False):
            rows = _bounds(tables, f"robust-{s}", s)
            drawn += rows
            reasons |= _bound_lines(ax, rows, _color(tables, s), f"{s.upper()} at {s.upper()}-robust poses",
                                    marker=POSE_MARKERS.get(f"robust-{s}", "o"))
            notes = _viability_lines(ax, tables, f"robust-{s}", _color(tables, s), f" at {s.upper()}-robust poses",
                                     manifest) or notes
        _finish_bounds(fig, ax, figure_title(manifest, "4c", "bounds of each strategy at its own robust poses",
                                             tables), reasons, drawn, manifest, notes)
        return save(fig, folder / "fig4c")


def _bounds_at(pose: str, tag: str, title: str) -> Callable:
    def figure(tables: dict, manifest: dict, folder: Path) -> list[Path]:
        with matplotlib.rc_context(STYLE):
            fig, ax = subplots()
            reasons: set[str] = set()
            drawn: list[dict] = []
            for s in _strategies(tables, False):
                rows = _bounds(tables, pose, s)
                drawn += rows
                reasons |= _bound_lines(ax, rows, _color(tables, s), s.upper())
            notes = _viability_lines(ax, tables, pose, manifest=manifest)
            _finish_bounds(fig, ax, figure_title(manifest, tag, f"bounds at the {title} poses", tables), reasons,
                           drawn, manifest, notes)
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
        title = figure_title(manifest, "5", f"push {push:g} kg m/s at the CoM, " + r"$y_\mathrm{CoM}$"
                             f" = {y:g} m ({pose_name(pose)} pose)", tables)
        written += plot_trajectory(items, folder / name, rot=_rot(manifest), title=title, foot=_foot(manifest))
    return written


# --------------------------------------------------------------------- Fig. 6
def fig6(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """min(p+, -p-) over the steady-state effort Phi^T Phi of the poses: one panel per strategy, one
    curve per pose criterion, joined in order of CoM height; each curve's ends, and every other point
    where its label finds a free place, labelled with the CoM height [m]."""
    strategies = _adapting(tables) or ["lqr"]
    labels = [lb for lb in _labels(tables) if any(_bounds(tables, lb, s) for s in strategies)]
    if not labels:
        raise ConfigError("no bound at any pose in the results")
    with matplotlib.rc_context(STYLE):
        ncols = len(strategies)
        fig, axes = subplots(1, ncols, figsize=(3.3 * ncols + 1.8, 3.9), sharex=True, sharey=True, squeeze=False)
        for ax, s in zip(axes[0], strategies):
            for label in labels:
                rows = _bounds(tables, label, s)  # joined in order of CoM height
                if rows:
                    ax.plot([r["effort"] for r in rows], [r["smaller"] for r in rows], "-",
                            color=POSE_COLORS.get(label, "k"), marker=POSE_MARKERS.get(label, "o"), ms=4, lw=1.0,
                            label=f"{pose_name(label)} poses")
            ax.set_xscale("log")
            ax.set_title(f"{s.upper()} strategy", fontsize=9)
            ax.set_xlabel(r"steady-state effort $\Phi^\mathsf{T}\Phi$ [N$^2$ m$^2$]")
        axes[0][0].set_ylabel(r"$\min(p^+, -p^-)$ [kg m/s]")
        for ax in axes[0]:
            ax.autoscale_view()
        lo, hi = axes[0][0].get_ylim()
        axes[0][0].set_ylim(lo, hi + 0.06 * (hi - lo))  # room for the labels of the top points
        fig.suptitle(figure_title(manifest, "6", "smaller admissible impulse over steady-state effort", tables),
                     fontsize=9)
        fig.tight_layout(rect=(0, 0, (3.3 * ncols + 0.2) / (3.3 * ncols + 1.8), 1))
        left_out = 0
        for ax, s in zip(axes[0], strategies):
            ends: list[tuple] = []  # the ends of every curve first, then the points in between
            middles: list[tuple] = []
            for label in labels:
                rows = _bounds(tables, label, s)
                for k, r in enumerate(rows):
                    item = ((r["effort"], r["smaller"]), f"{r['y_target']:g}", POSE_COLORS.get(label, "k"))
                    (ends if k in (0, len(rows) - 1) else middles).append(item)
            items = ends + middles
            left_out += len(place_labels(ax, [i[0] for i in items], [i[1] for i in items], [i[2] for i in items],
                                         fontsize=5.5))
        for ax in axes[0]:
            say_hidden(ax)
        axes[0][-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
        note = [r"labels: the CoM height $y_\mathrm{CoM}$ [m] of the pose; each curve joined in order of "
                r"$y_\mathrm{CoM}$" + (f"; {left_out} labels left out where they would cover others"
                                         if left_out else "")]
        add_notes(fig, note + limit_notes([r for lb in labels for s in strategies for r in _bounds(tables, lb, s)],
                                          manifest))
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
        drawn = _bounds(tables, pose, "lqr")
        reasons = _bound_lines(ax, drawn, STRATEGY_COLORS["lqr"], "LQR, unlocked")
        for s in _strategies(tables, True):
            color = STRATEGY_COLORS["locked"] if s == "lqr" else _color(tables, s)
            rows = _bounds(tables, pose, s, True)
            drawn = drawn + rows
            reasons |= _bound_lines(ax, rows, color, f"{s.upper()}, locked", marker=markers.get(s, "o"))
        _finish_bounds(fig, ax, figure_title(manifest, "7a", f"joint-locked vs unlocked bounds ({pose_name(pose)} "
                                             "poses)", tables), reasons, drawn, manifest)
        return save(fig, folder / "fig7a")


def fig7b(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """Recovery effort for pushes equal to a bound, per strategy/locking: the headline (left) is the
    effort above steady state, int (tau - Phi)^T (tau - Phi) dt, which holding torque does not
    inflate; the total int tau^T tau dt is on the right. Bars grouped around one tick per height.
    A note says what is counted: for a joint-locked run the ankle torque alone (the locks hold the
    knee and hip; their holding torque is not counted)."""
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
        failed = False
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
                        failed = True
                        ax.text(xi, 0, "x", ha="center", va="bottom", color="tab:red", fontsize=8)
        push_from = rows[0]["push_from"]
        ax1.set_ylabel(r"$\int (\tau - \Phi)^\mathsf{T} (\tau - \Phi)\,dt$ [N$^2$ m$^2$ s]")
        ax2.set_ylabel(r"$\int \tau^\mathsf{T} \tau\,dt$ [N$^2$ m$^2$ s]")
        ax1.set_title("recovery effort above steady state", fontsize=9)
        ax2.set_title("total effort (with the holding torque of the actuated joints)", fontsize=9)
        for ax in (ax1, ax2):
            ax.set_xticks(range(len(heights)), [f"{y:g}" for y in heights])
            ax.set_xlim(-0.6, len(heights) - 0.4)
            ax.set_xlabel(Y_COM)
            ax.set_ylim(0, ax.get_ylim()[1] * 1.15)
        ax2.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        text = f"recovery effort for pushes equal to the {mathtext(push_from)}"
        text += " (x: not recovered)" if failed else ""
        fig.suptitle(figure_title(manifest, "7b", text, tables), fontsize=9)
        fig.tight_layout()
        notes = [r"$\tau$ counts the actuated joints only: a joint-locked run's knee and hip torques (held by the "
                 "locks) are not counted; its effort is the ankle torque's"]
        if any(bool(k[1]) for k in keys):
            add_notes(fig, notes)
        return save(fig, folder / "fig7b")


# --------------------------------------------------------------------- viability
def viability_share(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """Each strategy's share of the certified viability bound, ``p / p_viability`` (p+ solid, p- dashed), over
    y_CoM: one panel per pose criterion, one figure per viability entry (``viability_share`` for the first,
    ``viability_share_<name>`` for the others). The uncertified NLP optimum is drawn black and dotted: where
    it lies above 1 the certificate is below the optimum."""
    entries = _viability_entries(tables)
    if not entries:
        raise ConfigError("no viability bound was computed successfully")
    out: list[Path] = []
    for k, entry in enumerate(entries):
        labels = [lb for lb in _labels(tables) if _viability(tables, lb, entry)]
        laws = strategy_order({r["law"] for r in tables["viability"] if r["viability"] == entry}
                              - {"viability", "optimum"})
        with matplotlib.rc_context(STYLE):
            fig, axes = subplots(1, len(labels), figsize=(2.6 * len(labels) + 1.6, 3.4), sharey=True, squeeze=False)
            for ax, label in zip(axes[0], labels):
                for law in [*laws, "optimum"]:
                    rows = [r for r in _viability(tables, label, entry, law) if r["share_plus"] is not None]
                    if not rows:
                        continue
                    y = [r["y_target"] for r in rows]
                    if law == "optimum":  # black, dotted: apart from every strategy's colour
                        ax.plot(y, [r["share_plus"] for r in rows], ":", color="k", lw=1.0, marker="x", ms=4,
                                label=f"NLP optimum: {P_PLUS}")
                        ax.plot(y, [r["share_minus"] for r in rows], ":", color="k", lw=1.0, marker="+", ms=5,
                                label=f"NLP optimum: {P_MINUS}")
                        continue
                    color = _color(tables, law)
                    ax.plot(y, [r["share_plus"] for r in rows], "-", color=color, lw=1.2, marker="o", ms=3,
                            label=f"{law.upper()}: {P_PLUS}")
                    ax.plot(y, [r["share_minus"] for r in rows], "--", color=color, lw=1.2, marker="o", ms=3,
                            mfc="white", label=f"{law.upper()}: {P_MINUS}")
                ax.axhline(1.0, color="k", lw=0.8)
                ax.set_title(pose_name(label), fontsize=8)
                ax.set_xlabel(Y_COM)
                shares = [r[k] for r in tables["viability"] if r["viability"] == entry
                          for k in ("share_plus", "share_minus") if r.get(k) is not None]
                ax.set_ylim(0.0, max([1.1, *(1.05 * v for v in shares)]))  # the optimum's share above 1 shows
            axes[0, 0].set_ylabel(r"share of the viability bound $p / p_\mathrm{viability}$ [-]")
            say_hidden(axes[0, -1])
            axes[0, -1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
            fig.suptitle(figure_title(manifest, "", f"each strategy's share of the certified viability bound "
                                                    f"({entry})", tables), fontsize=9)
            fig.set_layout_engine("constrained")
            out += save(fig, folder / ("viability_share" if k == 0 else f"viability_share_{entry}"))
    return out


def _recovery_case(tables: dict, manifest: dict, runs: dict) -> tuple[str, str, float]:
    """The (entry, pose, height) the recovery figure shows: of the first entry under the study's own criteria
    (no ``criteria`` of its own: the criteria of the strategies' runs), else of the first entry, the first
    recovery whose pose also has the strategies' runs at their bounds (``runs``: the tables' trajectories), else
    its first recovery."""
    keys = list(_recoveries(tables))
    if not keys:
        raise ConfigError("no viability recovery in the results (tables/recoveries.csv; a study run before that "
                          "table was written: run it again, its tasks are reused)")
    entries = (manifest.get("config") or {}).get("viability") or []
    own = [e["name"] for e in entries if not e.get("criteria")]
    first = next((k[0] for k in keys if k[0] in own), keys[0][0])
    mine = [k for k in keys if k[0] == first]
    for entry, pose, y, _ in mine:
        if _runs_at_bounds(tables, pose, y, "plus", runs) or _runs_at_bounds(tables, pose, y, "minus", runs):
            return entry, pose, y
    return mine[0][:3]


def viability_recovery(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """The certified optimal recovery beside each strategy's run at its own bound, at one pose
    (:func:`_recovery_case`): the CoP with the RoT, and each joint's excursion q_i - q_ref,i over time (for
    more than three links the ankle's and the last joint's), p+ left and p- right. The optimum is black; a
    strategy's run (under the study's criteria) is drawn to the optimum's recovery horizon."""
    runs = _trajectories(tables)  # grouped once for every pose and side asked about
    entry, pose, y = _recovery_case(tables, manifest, runs)
    rcs = _recoveries(tables)
    q_ref = _setpoint(tables, pose, y)
    if q_ref is None:
        raise ConfigError(f"no pose row for the recovery at {pose} {y:g} m")
    n = len(q_ref)
    joints = list(range(n)) if n <= 3 else [0, n - 1]  # every joint of a chain up to Atlas's three
    names = {j: f"joint {j + 1}" for j in joints} | ({0: "ankle", 1: "knee", 2: "hip"} if n == 3 else {0: "ankle"})
    heel, toe = _rot(manifest)
    with matplotlib.rc_context(STYLE):
        fig, axes = subplots(1 + len(joints), 2, figsize=(8.4, 2.6 + 1.7 * len(joints)), sharex=True,
                             squeeze=False)
        for col, side in enumerate(("plus", "minus")):
            rc = rcs.get((entry, pose, y, side))
            if rc is None:
                axes[0, col].set_title(f"{P_PLUS if side == 'plus' else P_MINUS}: no recovery", fontsize=9)
                continue
            horizon = float(rc.t[-1])
            lines = [("optimum", rc, "k", "-")] + [
                (s, tr, _color(tables, s), "--") for s, tr in _runs_at_bounds(tables, pose, y, side, runs).items()]
            for law, tr, color, style in lines:
                keep = tr.t <= horizon + 1e-9
                label = (f"optimal recovery, {tr.push:.1f} kg m/s" if law == "optimum"
                         else f"{law.upper()} at its bound, {tr.push:.1f} kg m/s")
                axes[0, col].plot(tr.t[keep], tr.cop[keep], style, color=color, lw=1.2 if law == "optimum" else 1.0,
                                  label=label)
                for row, j in enumerate(joints, start=1):
                    axes[row, col].plot(tr.t[keep], tr.q[keep, j] - q_ref[j], style, color=color,
                                        lw=1.2 if law == "optimum" else 1.0)
            for v in (heel, toe):
                axes[0, col].axhline(v, color="0.5", lw=0.8, ls=":")
            if np.isnan(rc.cop).all():
                axes[0, col].text(0.5, 0.5, "no CoP for a pulse's recovery (its force acts on the robot)",
                                  transform=axes[0, col].transAxes, ha="center", fontsize=7)
            axes[0, col].set_title(f"{P_PLUS if side == 'plus' else P_MINUS} side", fontsize=9)
            handles, texts = axes[0, col].get_legend_handles_labels()  # below the panels: clear of the curves
            axes[-1, col].legend(handles, texts, fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.32),
                                 ncol=2, frameon=False)
            axes[-1, col].set_xlabel("time after the push [s]")
        for col in (0, 1):  # each side's panels keep their own scale: both are labelled
            axes[0, col].set_ylabel(r"CoP $\xi_x$ [m]")
            for row, j in enumerate(joints, start=1):
                axes[row, col].set_ylabel(f"{names[j]} " + r"$q_{%d} - q_{\mathrm{ref},%d}$ [rad]" % (j + 1, j + 1))
                axes[row, col].axhline(0.0, color="0.5", lw=0.6)
        fig.suptitle(figure_title(manifest, "", f"the optimal recovery against the strategies at their bounds "
                                                f"({pose_name(pose)} pose, " + r"$y_\mathrm{CoM}$" + f" = {y:g} m; "
                                                f"{entry}; dotted: the RoT)", tables), fontsize=9)
        fig.set_layout_engine("constrained")
        return save(fig, folder / "viability_recovery")


FIGURES: dict[str, Callable] = {"fig4a": fig4a, "fig4b": fig4b, "fig4c": fig4c, "fig4d": fig4d, "fig4e": fig4e,
                                "fig4f": fig4f, "fig5": fig5, "fig6": fig6, "fig7a": fig7a, "fig7b": fig7b,
                                "viability_share": viability_share, "viability_recovery": viability_recovery}


def draw(name: str, tables: dict, manifest: dict, folder: str | Path) -> list[Path]:
    """Draw figure ``name`` of a study into ``folder``; returns the files written (PDF and PNG)."""
    if name not in FIGURES:
        raise ConfigError(f"unknown figure {name!r}; choose from {', '.join(FIGURES)}")
    return FIGURES[name](tables, manifest, Path(folder))
