"""Figures in one consistent style, written as PDF (vector) and/or PNG with pinned metadata (reproducible bytes)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, AbstractSet, Any, Iterable, Sequence

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from balance_opt._util.atomic import atomic_write
from balance_opt._util.confined import make_dirs
from balance_opt.errors import ConfigError
from balance_opt.reasons import label as reason_label
from balance_opt.reasons import marker as reason_marker
from balance_opt.reasons import ordered as ordered_reasons
from balance_opt.report.rows import strategy_order
from balance_opt.report.words import math_parts, mathtext, quantity

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

__all__ = ["STYLE", "STRATEGY_COLORS", "PAPER_STUDIES", "strategy_color", "save", "figure_paths", "joint_style",
           "plot_trajectory", "subplots", "figure_title", "swept_point", "quantity_text",
           "hidden_pairs", "say_hidden", "mark_clipped", "CLIPPED", "limit_handles", "limit_notes", "add_notes",
           "place_labels"]

STYLE: dict[RcKeyType, Any] = {
    "figure.figsize": (6.4, 4.0),
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
    "savefig.bbox": "tight",
    "savefig.dpi": 200,
}
STRATEGY_COLORS = {"lqr": "tab:gray", "atr": "tab:blue", "utr": "tab:orange", "mnp": "tab:purple",
                   "locked": "tab:green"}
# Colours of user strategies, in the order of their names.
_MORE_COLORS = ("tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:red", "black")


def strategy_color(name: str, names=()) -> str:
    """The colour of a strategy: fixed for the built-ins; a user strategy's by its place among ``names``."""
    if name in STRATEGY_COLORS:
        return STRATEGY_COLORS[name]
    others = [s for s in strategy_order(set(names) | {name}) if s not in STRATEGY_COLORS]
    return _MORE_COLORS[others.index(name) % len(_MORE_COLORS)]


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, **kwargs):
    """A new :class:`~matplotlib.figure.Figure` on its own Agg canvas and its axes, as
    ``matplotlib.pyplot.subplots`` gives them but without pyplot's global state (no backend is
    chosen, no figure is registered). ``figsize`` [inch] defaults to the rcParams in force; call
    it inside ``matplotlib.rc_context(STYLE)``."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, **kwargs)


FORMATS = ("pdf", "png", "svg")
# Metadata pinned so that drawing the same figure twice writes the same bytes (no creation date).
METADATA = {"pdf": {"CreationDate": None, "ModDate": None}, "png": {"Software": None}, "svg": {"Date": None}}


def figure_paths(path: str | Path, formats: Sequence[str] | None = None) -> list[Path]:
    """The files :func:`save` writes for ``path``: with a suffix .pdf/.png/.svg that format alone
    (``formats`` for more), without one (or with another, e.g. ``fig5_y0.76``) ``path`` + each of
    ``formats`` (default PDF and PNG)."""
    path = Path(path)
    suffix = path.suffix.lower().lstrip(".")
    if suffix in FORMATS:
        stem, formats = path.with_suffix(""), list(formats or [suffix])
    else:
        stem, formats = path, list(formats or ["pdf", "png"])
    bad = [f for f in formats if f.lower().lstrip(".") not in FORMATS]
    if bad:
        raise ConfigError(f"figure formats must be among {', '.join(FORMATS)}, got {', '.join(map(str, bad))}")
    names = dict.fromkeys(f.lower().lstrip(".") for f in formats)
    return [stem.with_name(f"{stem.name}.{f}") for f in names]


def save(fig, path: str | Path, formats: Sequence[str] | None = None) -> list[Path]:
    """Write ``fig`` to the files of :func:`figure_paths` (``path``, ``formats``), with pinned
    metadata (the same figure gives the same bytes). Only the folder that holds ``path`` may be
    created, never its parents: a missing grandparent is an error.

    Each file is drawn into a temporary file beside it and renamed onto its name
    (:func:`balance_opt._util.atomic.atomic_write`): a name that is a symbolic link is refused, never
    written through, and a failed draw leaves the old file.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or Path
        The file, or its stem (see :func:`figure_paths`).
    formats : sequence of str, optional
        The formats (see :func:`figure_paths`).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ConfigError
        Where the folder above the one that holds ``path`` does not exist.
    balance_opt.errors.StoreError
        Where a name is a symbolic link, or a file cannot be written.
    """
    outs = figure_paths(path, formats)
    parent = Path(path).parent
    if not os.path.lexists(parent):
        if not parent.parent.exists():
            raise ConfigError(f"cannot write {path}: the folder {parent.parent} does not exist")
        make_dirs(parent, parent.parent)
    for out in outs:
        fmt = out.suffix.lstrip(".")
        with atomic_write(out, binary=True) as fh:
            fig.savefig(fh, format=fmt, metadata=METADATA[fmt])
    return outs


# ----------------------------------------------------------------------------------------- words
#: the studies that reproduce the paper: their figures carry the paper's numbering (``Fig. 4a``)
PAPER_STUDIES = frozenset({"paper", "fig4", "fig5", "fig6", "fig7"})

def _parsed(value):
    """A swept value as it was written in the study (a list from its JSON text in a table)."""
    if isinstance(value, str) and value.startswith("["):
        try:
            return json.loads(value)
        except ValueError:
            return value
    return value


def _number(v) -> str:
    if v is None:
        return "none"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def quantity_text(key: str, value) -> str:
    """A swept key and one of its values in words, as a panel title or a figure title states it.

    Parameters
    ----------
    key : str
        The ``sweep:`` key path.
    value : object
        Its value (a number, a name, a list or a table's JSON text of one).

    Returns
    -------
    str
        E.g. ``"Region of Trust, toe edge = 0.18 m"``, ``"action at the torque limit: saturate"``,
        ``"torque limit = (120, none, none) N m"``.
    """
    what, unit = quantity(key)
    value = _parsed(value)
    if isinstance(value, list):
        shown = "(" + ", ".join(_number(v) for v in value) + ")"
    else:
        shown = _number(value)
    if isinstance(value, (str, bool)):
        return f"{what}: {shown}"
    return f"{what} = {shown}" + (f" {unit}" if unit and unit != "-" else "")


def swept_point(tables: dict, manifest: dict) -> dict:
    """The swept values of the tables of one point of a swept study (``balance-opt plot`` draws each
    point's figures from its rows alone), or ``{}`` where the tables hold several values of a key.

    Parameters
    ----------
    tables : dict
        The result tables (lists of row dicts); swept keys are columns of theirs.
    manifest : dict
        The study's manifest (its ``sweep``: key -> values).

    Returns
    -------
    dict
        Key -> the one value every row holds.
    """
    point = {}
    for key in manifest.get("sweep") or {}:
        seen = {json.dumps(r.get(key), sort_keys=True, default=str) for rows in tables.values()
                if isinstance(rows, list) for r in rows if isinstance(r, dict) and key in r}
        if len(seen) == 1:
            point[key] = json.loads(seen.pop())
    return point


def figure_title(manifest: dict, number: str, text: str, tables: dict | None = None) -> str:
    """A figure's title: the paper's numbering for the paper's own studies (:data:`PAPER_STUDIES`),
    else the study's name, then ``text`` and, for a point of a swept study, its swept values.

    Parameters
    ----------
    manifest : dict
        The study's manifest (its ``name``, its ``sweep``).
    number : str
        The paper's figure number, e.g. ``"4a"``.
    text : str
        What the figure shows.
    tables : dict, optional
        The tables drawn, to find the swept values of a point (:func:`swept_point`).

    Returns
    -------
    str
        E.g. ``"Fig. 4a: CoM location of the optimal poses"`` or
        ``"beyond-talos: CoM location of the optimal poses"``.
    """
    name = manifest.get("name")
    head = f"Fig. {number}" if number and (not name or name in PAPER_STUDIES) else str(name or "study")
    title = f"{head}: {text}"
    point = swept_point(tables, manifest) if tables is not None else {}
    if point:
        title += "\n(" + "; ".join(quantity_text(k, v) for k, v in point.items()) + ")"
    return title


# ------------------------------------------------------------------- curves hidden under others
def hidden_pairs(ax, lines: Sequence[tuple[str, Line2D]], tol: float = 0.004) -> list[tuple[str, str]]:
    """The curves drawn exactly under a later one (every point within ``tol`` of the axes' size).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes, its limits set (the comparison is in its display coordinates, so that a log
        axis counts as drawn).
    lines : sequence of (str, Line2D)
        The curves by name, in drawing order (a later curve covers an earlier one).
    tol : float
        The largest distance counted as the same, a fraction of the axes' height and width [-].

    Returns
    -------
    list of (str, str)
        (hidden, the first later curve over it), in drawing order.
    """
    box = ax.get_window_extent()
    size = np.array([max(box.width, 1.0), max(box.height, 1.0)])
    points = []
    to_display = ax.transData
    for name, ln in lines:
        x = np.asarray(ln.get_xdata(), float)
        y = np.asarray(ln.get_ydata(), float)
        ok = np.isfinite(x) & np.isfinite(y)
        if ln in ax.lines and ok.any():
            points.append((name, to_display.transform(np.c_[x[ok], y[ok]]) / size))
        else:
            points.append((name, None))
    out = []
    for i, (name, a) in enumerate(points):
        if a is None:
            continue
        for other, b in points[i + 1:]:
            if b is not None and a.shape == b.shape and np.all(np.abs(a - b) <= tol):
                out.append((name, other))
                break
    return out


def say_hidden(ax, tol: float = 0.004) -> dict[str, str]:
    """Write into the legend labels of ``ax``'s curves which one lies exactly under which
    (:func:`hidden_pairs` over the labelled lines): ``"ATR, locked: p+ (under MNP, locked: p+)"``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes, its limits set; call before its legend is made.
    tol : float
        See :func:`hidden_pairs` [-].

    Returns
    -------
    dict
        Hidden curve's label (as it was) -> the label of the curve over it.
    """
    labelled = [(ln.get_label(), ln) for ln in ax.lines if not str(ln.get_label()).startswith("_")]
    pairs = dict(hidden_pairs(ax, labelled, tol))
    for name, ln in labelled:
        if name in pairs:
            ln.set_label(f"{name} (under {pairs[name]})")
    return pairs


# ------------------------------------------------------------------------------ clipped traces
#: the legend entry of the mark where a trace leaves the axes
CLIPPED = "trace leaves the axis (clipped)"


def mark_clipped(ax) -> int:
    """Mark where each curve of ``ax`` leaves its y range: a triangle on the edge it crosses (up
    at the top, down at the bottom), in the curve's colour, drawn over the edge.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes, its y limits set.

    Returns
    -------
    int
        The marks drawn (0: nothing is clipped).
    """
    lo, hi = sorted(ax.get_ylim())
    x_lo, x_hi = sorted(ax.get_xlim())
    count = 0
    for ln in list(ax.lines):
        if ln.get_gid() == "clipped":
            continue
        x = np.asarray(ln.get_xdata(), float)
        y = np.asarray(ln.get_ydata(), float)
        if y.size < 2 or x.shape != y.shape:
            continue
        shown = (x >= x_lo) & (x <= x_hi)
        for out, edge, mark in ((y > hi, hi, "^"), (y < lo, lo, "v")):
            out = out & shown
            first = np.flatnonzero(out & ~np.r_[False, out[:-1]])
            for k in first:
                ax.plot([x[k]], [edge], mark, color=ln.get_color(), ms=5, clip_on=False, zorder=6,
                        alpha=max(ln.get_alpha() or 1.0, 0.6), gid="clipped", label="_clipped")
                count += 1
    return count


def clipped_handle() -> Line2D:
    """The legend entry of :func:`mark_clipped`'s marks.

    Returns
    -------
    matplotlib.lines.Line2D
        A marker-only entry labelled :data:`CLIPPED`.
    """
    return Line2D([], [], ls="", marker="^", color="k", ms=5, label=CLIPPED)


# ------------------------------------------------------------------------ what limits a bound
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
    return [Line2D([], [], ls="", marker=reason_marker(r), color="k", mfc="0.6", ms=5,
                   label=mathtext(reason_label(r))) for r in ordered_reasons(reasons)]


def limit_notes(rows: Iterable[dict], manifest: dict, where: str = "y_target") -> list[str]:
    """Notes for a figure of bounds where a bound is set by the settling test at the horizon
    (``not_recovered``) or by the search's cap (``p_max``) rather than by a failure event.

    Parameters
    ----------
    rows : iterable of dict
        The bounds drawn (bounds.csv rows with ``limit_plus_reason`` / ``limit_minus_reason``).
    manifest : dict
        The study's manifest (its ``config``: criteria, simulation, bounds).
    where : str
        The column that places a bound on the figure, named in the note (default the CoM height
        ``y_target`` [m]; a swept key for a sweep figure).

    Returns
    -------
    list of str
        One note per such reason drawn (mathtext), none where every bound ends in a failure event.
    """
    config = manifest.get("config") or {}
    crit = config.get("criteria") or {}
    sim = config.get("simulation") or {}
    found: dict[str, list] = {}
    for r in rows:
        for side in ("plus", "minus"):
            reason = r.get(f"limit_{side}_reason")
            if reason in ("not_recovered", "p_max"):
                found.setdefault(reason, [])
                value = _parsed(r.get(where))
                if value not in found[reason]:
                    found[reason].append(value)
    notes = []
    for reason, values in found.items():
        try:
            values = sorted(values)
        except TypeError:
            pass
        if where == "y_target":
            at = r"$y_\mathrm{CoM}$ = " + ", ".join(_number(v) for v in values) + " m"
        else:  # a sweep figure: its marker shows where; the values are along x
            at = "where its marker is drawn"
        if reason == "not_recovered":
            horizon = sim.get("horizon", 4.0)
            q_tol, dq_tol = crit.get("q_tol", 0.01), crit.get("dq_tol", 0.05)
            nb = "\u00a0"  # a space at which a note is not broken (between a number and its unit)
            # with model error the runs start at, and come back to, the plant's rest pose (Criteria.settle_at)
            rest = config.get("plant") is not None and crit.get("settle_at", "rest") == "rest"
            q_test = rf"$|q - q_\mathrm{{{'rest' if rest else 'ref'}}}| \leq$ {q_tol:g}{nb}rad"
            if crit.get("success") == "window":
                test = f"{q_test} over the last {crit.get('window', 1.0):g}{nb}s of the {horizon:g}{nb}s horizon"
            else:
                test = rf"{q_test} and $|\dot q| \leq$ {dq_tol:g}{nb}rad/s at the {horizon:g}{nb}s horizon"
            notes.append(f"{_marker_tex(reason)} bound set by the settling test ({test}), not by a failure event: "
                         f"{at}")
        else:
            cap = (config.get("bounds") or {}).get("p_max", 2000.0)
            notes.append(f"{_marker_tex(reason)} no push up to the search cap $p_\\max$ = {cap:g} kg m/s failed: the "
                         f"bound is the cap, not a failure: {at}")
    return notes


def _marker_tex(reason: str) -> str:
    """The words that name a reason's marker in a note."""
    return f"[{mathtext(reason_label(reason))}]"


def add_notes(fig, notes: Sequence[str], fontsize: float = 7.0, width: int = 140) -> None:
    """Write ``notes`` under everything else of ``fig``, left-aligned, one line each (the figure is
    saved with a tight bounding box, so that they are kept).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    notes : sequence of str
        The notes (mathtext allowed); nothing is drawn for none.
    fontsize : float
        Their size [pt].
    width : int
        The longest line, in characters (a note is broken at spaces outside mathtext).
    """
    if notes:
        lines = [line for note in notes for line in _wrapped(note, width)]
        fig.text(0.01, -0.01, "\n".join(lines), ha="left", va="top", fontsize=fontsize, gid="notes")


def _wrapped(text: str, width: int) -> list[str]:
    """``text`` in lines of about ``width`` characters, broken at spaces outside mathtext."""
    words: list[str] = []
    for part in math_parts(text):
        if part.startswith("$"):
            if words and not part[:1].isspace():
                words[-1] += part
            else:
                words.append(part)
        else:
            pieces = part.split(" ")
            if words and pieces and pieces[0]:
                words[-1] += pieces.pop(0)
            elif pieces and not pieces[0]:
                pieces.pop(0)
            words += [w for w in pieces]
    lines, line = [], ""
    for w in words:
        if not w:
            continue
        if line and len(line) + 1 + len(w) > width:
            lines.append(line)
            line = w
        else:
            line = f"{line} {w}" if line else w
    return lines + ([line] if line else [])


# ------------------------------------------------------------------------ labels without piles
def place_labels(ax, points: Sequence[tuple[float, float]], texts: Sequence[str], colors: Sequence[str],
                 fontsize: float = 6.0) -> list[int]:
    """Label points without letting two labels (or a label and a point) overlap: each label takes
    the first free place of eight around its point, in the order given (put the labels that
    matter most first); a label with no free place is left out.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes, its limits and its place in the figure final.
    points : sequence of (float, float)
        The points, in data coordinates.
    texts, colors : sequence of str
        Each point's label and colour.
    fontsize : float
        The labels' size [pt].

    Returns
    -------
    list of int
        The positions (in ``points``) of the labels left out.
    """
    fig = ax.figure
    scale = fig.dpi / 72.0  # pixels per point
    box = ax.get_window_extent()
    xy = ax.transData.transform(np.asarray(points, float).reshape(-1, 2)) if len(points) else np.zeros((0, 2))
    r = 2.5 * scale  # a point's half size [px]
    taken = [(x - r, y - r, x + r, y + r) for x, y in xy]

    def free(b):
        if b[0] < box.x0 or b[2] > box.x1 or b[1] < box.y0 or b[3] > box.y1:
            return False
        return all(b[2] <= t[0] or b[0] >= t[2] or b[3] <= t[1] or b[1] >= t[3] for t in taken)

    left_out = []
    for k, ((x, y), text, color) in enumerate(zip(xy, texts, colors)):
        w, h = 0.62 * fontsize * len(text) * scale, fontsize * scale
        gap = 2.0 * scale
        for dx, dy in ((gap, gap), (gap, -gap - h), (-gap - w, gap), (-gap - w, -gap - h), (-w / 2, gap + r),
                       (-w / 2, -gap - r - h), (gap + r, -h / 2), (-gap - r - w, -h / 2)):
            b = (x + dx, y + dy, x + dx + w, y + dy + h)
            if free(b):
                taken.append(b)
                ax.annotate(text, (points[k][0], points[k][1]), xytext=(dx / scale, dy / scale),
                            textcoords="offset points", fontsize=fontsize, color=color, ha="left", va="bottom")
                break
        else:
            left_out.append(k)
    return left_out


# line styles of the joint torques tau_1..tau_n: distinct for any n (none is reused)
_JOINT_DASHES = ["-", "--", "-.", (0, (1, 1.2)), (0, (5, 1.5, 1, 1.5, 1, 1.5)), (0, (8, 2))]


def joint_style(i: int):
    """The line style of the torque of joint i (0-based): fixed for the first six, then longer dash patterns."""
    if i < len(_JOINT_DASHES):
        return _JOINT_DASHES[i]
    return (0, (2 + i, 1.5) + (1, 1.5) * (i - len(_JOINT_DASHES) + 1))


def _verdict(o) -> str:
    """A run's outcome in words: ``recovers`` or ``fails at 0.50 s: foot lifted off ($f_y$ = 0)``."""
    if o.survived:
        return "recovers"
    when = "" if o.t_fail is None else f" at {o.t_fail:.2f} s"
    return f"fails{when}: {mathtext(reason_label(str(o.reason)))}"


def _settled(t: np.ndarray, signals: np.ndarray, share: float = 0.02) -> float:
    """The last time [s] any column of ``signals`` is further than ``share`` of its largest
    deviation from its final value (0 for constant signals)."""
    signals = np.asarray(signals, float).reshape(len(t), -1)
    dev = np.abs(signals - signals[-1])
    scale = np.nanmax(dev, axis=0)
    moving = np.any(dev > share * np.where(scale > 0, scale, np.inf), axis=1)
    idx = np.flatnonzero(moving)
    return float(t[idx[-1]]) if idx.size else float(t[0])


def _shown_until(trajectories: Sequence, after_failure: float) -> float:
    """Where the time axis ends [s]: past the moment the last run settles or fails (and its faint
    continuation), never beyond the horizon."""
    ends, horizon = [], 0.0
    for tr in trajectories:
        t = np.asarray(tr.t, float)
        horizon = max(horizon, float(t[-1]))
        o = tr.outcome
        if not o.survived and o.t_fail is not None:
            ends.append(float(o.t_fail) + after_failure)
        else:
            ends.append(_settled(t, np.c_[tr.tau, tr.cop, tr.com[:, 0]]))
    end = 1.15 * max(ends + [0.0])
    step = 0.1 if end <= 1.0 else 0.5
    end = step * math.ceil(end / step + 1e-9)
    return min(max(end, step), horizon) if horizon > 0 else end


def plot_trajectory(trajectories: Sequence, path: str | Path, rot: Sequence[float] | None = None,
                    title: str | None = None, foot: Sequence[float] | None = None,
                    after_failure: float = 0.3, formats: Sequence[str] | None = None) -> list[Path]:
    """The paper's Fig. 5: (a) joint torques over time, (b) CoP and CoM x over time, per strategy.

    Colour: the strategy (one legend entry each, with its outcome in words); line style: the joint
    (tau_1 solid, tau_2 dashed, ..., distinct for any n) and in (b) the CoP (solid) or x_CoM
    (dashed). A run that fails is drawn up to its failure (a red cross) and, faint and thin, for
    ``after_failure`` seconds beyond it (what the model would do next, although the run has
    failed). The time axis ends once every run has settled or failed; a trace that leaves the
    torque or CoP range is marked where it does (:func:`mark_clipped`); a strategy drawn exactly
    under another says so in the legend. ``rot`` is shaded (the CoP held on its edge stays
    visible) and ``foot`` drawn as grey lines; legends sit outside the axes.

    Parameters
    ----------
    trajectories : sequence
        :class:`balance_opt.sim.outcome.Trajectory` objects, or anything with ``t`` [s], ``tau``
        (N, n) [N m], ``cop`` [m], ``com`` (N, 2) [m], ``strategy`` and
        ``outcome.survived/reason/t_fail``.
    path : str or Path
        The file or its stem (see :func:`figure_paths`).
    rot : (float, float), optional
        The Region of Trust (heel side, toe side) [m].
    title : str, optional
        The figure's title (above both panels).
    foot : (float, float), optional
        The support polygon (heel, toe) [m].
    after_failure : float
        How long a failed run is drawn faint beyond its failure [s].
    formats : sequence of str, optional
        See :func:`save`.

    Returns
    -------
    list of Path
        The files written.
    """
    with matplotlib.rc_context(STYLE):
        fig, (ax_tau, ax_cop) = subplots(2, 1, sharex=True, figsize=(8.4, 6.2))
        drawn = _draw_runs(ax_tau, ax_cop, trajectories, after_failure)
        region = _draw_foot(ax_cop, rot, foot)
        _limits(ax_tau, ax_cop, drawn, rot, foot)
        horizon = max((float(tr.t[-1]) for tr in trajectories), default=0.0)
        until = _shown_until(trajectories, after_failure) if trajectories else 1.0
        ax_tau.set_xlim(min((float(tr.t[0]) for tr in trajectories), default=0.0), until)
        clipped, clipped_cop = mark_clipped(ax_tau), mark_clipped(ax_cop)
        handles = _strategy_handles(ax_tau, ax_cop, drawn)
        joints = [Line2D([], [], color="k", lw=1.1, ls=joint_style(i), label=rf"$\tau_{i + 1}$")
                  for i in range(drawn["joints"])]
        marks = []
        if drawn["failed"]:
            marks.append(Line2D([], [], ls="", marker="x", color="tab:red", ms=6, mew=1.5,
                                label="failure (the run ends)"))
        if drawn["faint"]:
            marks.append(Line2D([], [], color="0.4", lw=0.6, alpha=0.5,
                                label=f"faint: the model for {after_failure:g} s after a failure"))
        if clipped:
            marks.append(clipped_handle())
        shown = "time $t$ [s]" + (f" (shown to {until:g} s of the {horizon:g} s horizon; all settled or failed)"
                                  if until < horizon - 1e-9 else "")
        ax_tau.set_ylabel(r"joint torque $\tau_i$ [N m]")
        ax_cop.set_ylabel(r"CoP $\xi_x$ and CoM $x_\mathrm{CoM}$ [m]")
        ax_cop.set_xlabel(shown)
        ax_tau.set_title("(a) joint torques", fontsize=9)
        ax_cop.set_title("(b) CoP (solid) and CoM $x$ (dashed)", fontsize=9)
        ax_tau.legend(handles=handles + joints + marks, fontsize=6.5, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        kinds = [Line2D([], [], color="k", lw=1.3, ls="-", label=r"CoP $\xi_x$"),
                 Line2D([], [], color="k", lw=1.1, ls="--", label=r"CoM $x_\mathrm{CoM}$")]
        ax_cop.legend(handles=kinds + region + ([clipped_handle()] if clipped_cop else []), fontsize=6.5,
                      loc="upper left", bbox_to_anchor=(1.01, 1.0))
        if title:
            fig.suptitle(title, fontsize=9)
        fig.tight_layout()
        return save(fig, path) if formats is None else save(fig, path, formats)


def _draw_runs(ax_tau, ax_cop, trajectories: Sequence, after_failure: float) -> dict:
    """Every run's torques (``ax_tau``), CoP and CoM x (``ax_cop``): up to its failure, then faint.
    Returns what was drawn: the traces by name (strategy NUL quantity), the legend entries of the
    strategies, the ranges seen and whether a run failed."""
    names = [t.strategy for t in trajectories]
    out: dict = {"traces": {"tau": [], "cop": []}, "strategies": [], "cop_seen": [], "tau_seen": [],
                 "failed": False, "faint": False, "joints": 0}
    for tr in trajectories:
        color = strategy_color(tr.strategy, names)
        o = tr.outcome
        lw, alpha = (1.2, 1.0) if o.survived else (1.0, 0.8)
        n = tr.tau.shape[1]
        out["joints"] = max(out["joints"], n)
        end = after = len(tr.t)
        if not o.survived and o.t_fail is not None:
            end = min(int(np.searchsorted(tr.t, o.t_fail, side="right")), len(tr.t))
            after = min(int(np.searchsorted(tr.t, o.t_fail + after_failure, side="right")), len(tr.t))
        pieces = [(slice(0, max(end, 1)), True)]
        if after > end:
            pieces.append((slice(max(end - 1, 0), after), False))
            out["faint"] = True
        for part, before in pieces:
            w, a = (lw, alpha) if before else (0.6, 0.3)
            drawn = [(ax_tau.plot(tr.t[part], tr.tau[part, i], ls=joint_style(i), color=color, lw=w, alpha=a)[0],
                      "tau", f"tau{i + 1}") for i in range(n)]
            drawn.append((ax_cop.plot(tr.t[part], tr.cop[part], "-", color=color, lw=w + 0.2, alpha=a)[0], "cop",
                          "CoP"))
            drawn.append((ax_cop.plot(tr.t[part], tr.com[part, 0], "--", color=color, lw=w, alpha=a)[0], "cop",
                          "x_CoM"))
            if before:
                for ln, panel, what in drawn:
                    out["traces"][panel].append((f"{tr.strategy}\0{what}", ln))
        out["cop_seen"].append(np.r_[tr.cop[:after], tr.com[:after, 0]])
        out["tau_seen"].append(tr.tau[: max(end, 1)])
        if not o.survived and o.t_fail is not None:
            out["failed"] = True
            k = min(int(np.searchsorted(tr.t, o.t_fail)), len(tr.t) - 1)
            ax_cop.plot(tr.t[k], tr.cop[k], "x", color="tab:red", ms=7, mew=1.5)
            ax_tau.plot(tr.t[k], tr.tau[k, 0], "x", color="tab:red", ms=7, mew=1.5)
        out["strategies"].append((tr.strategy, Line2D([], [], color=color, lw=2.0,
                                                      label=f"{tr.strategy.upper()}: {_verdict(o)}")))
    return out


def _draw_foot(ax_cop, rot, foot) -> list:
    """The Region of Trust (shaded) and the support polygon's edges; returns their legend entries."""
    region = []
    if rot is not None:
        region.append(ax_cop.axhspan(rot[0], rot[1], color="tab:green", alpha=0.12, lw=0, zorder=0,
                                     label=f"Region of Trust [{rot[0]:g}, {rot[1]:g}] m"))
    if foot is not None:
        for k, edge in enumerate(foot):
            ln = ax_cop.axhline(edge, color="0.5", lw=0.8, ls="-.", zorder=0, gid="foot",
                                label=f"support polygon (heel, toe) [{foot[0]:g}, {foot[1]:g}] m")
            if k == 0:
                region.append(ln)
    return region


def _limits(ax_tau, ax_cop, drawn: dict, rot, foot) -> None:
    """The y ranges: the CoP's band around the foot, the torques up to the failures (what comes
    after may run off; :func:`mark_clipped` marks it)."""
    if drawn["cop_seen"]:  # keep the interesting band visible when a failed run's CoP runs away
        lo = min(float(np.nanmin(c)) for c in drawn["cop_seen"])
        hi = max(float(np.nanmax(c)) for c in drawn["cop_seen"])
        edges = list(rot or ()) + list(foot or ())
        band = (min([lo] + edges), max([hi] + edges))
        lim_lo = max(band[0], (foot[0] if foot is not None else lo) - 0.15)
        lim_hi = min(band[1], (foot[1] if foot is not None else hi) + 0.15)
        ax_cop.set_ylim(lim_lo - 0.01, lim_hi + 0.01)
    if drawn["tau_seen"]:
        lo = min(float(np.nanmin(v)) for v in drawn["tau_seen"])
        hi = max(float(np.nanmax(v)) for v in drawn["tau_seen"])
        pad = 0.1 * max(hi - lo, 1.0)
        ax_tau.set_ylim(lo - pad, hi + pad)


def _strategy_handles(ax_tau, ax_cop, drawn: dict) -> list[Line2D]:
    """The strategies' legend entries, each saying where it is drawn exactly under another."""
    under: dict[str, dict[str, str]] = {}
    for ax, key in ((ax_tau, "tau"), (ax_cop, "cop")):
        traces = drawn["traces"][key]
        for k, (name, ln) in enumerate(traces):
            s, what = name.split("\0")
            others = [(n, o) for n, o in traces[k + 1:] if n.split("\0")[0] != s]  # drawn later, another strategy
            for hidden, cover in hidden_pairs(ax, [(name, ln)] + others):
                if hidden == name:
                    under.setdefault(s, {})[what] = cover.split("\0")[0]
    handles = []
    for s, h in drawn["strategies"]:
        mine = {name.split("\0")[1] for key in drawn["traces"] for name, _ in drawn["traces"][key]
                if name.split("\0")[0] == s}
        covered = under.get(s, {})
        over = sorted(set(covered.values()))
        if mine and set(covered) == mine and len(over) == 1:
            h.set_label(f"{h.get_label()} (drawn under {over[0].upper()})")
        elif covered:
            parts = ", ".join(rf"$\tau_{w[3:]}$" if w.startswith("tau") else mathtext(w) for w in sorted(covered))
            h.set_label(f"{h.get_label()} ({parts} under {'/'.join(o.upper() for o in over)})")
        handles.append(h)
    return handles
