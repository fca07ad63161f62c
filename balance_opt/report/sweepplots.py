"""The figure of a swept study: perturbation bounds against each swept value, per strategy.

One figure per swept key (``figures/sweep_<key>.pdf|png``): p+ (solid, filled markers) and p-
(dashed, open markers) [kg m/s] of every unlocked strategy against the key's values, one panel
per pose, CoM height and combination of the other swept keys. The x axis is the swept quantity
in words with its unit (:func:`balance_opt.report.plots.quantity`); a list-valued key of which one
entry varies (a per-joint torque limit ``[120, null, null]``) is drawn against that entry. A
point's marker names what limits that bound (bounds.csv's ``limit_plus_reason`` /
``limit_minus_reason``); a note under the panels says where a bound is set by the settling test
or the search's cap; a curve drawn exactly under another says so in the legend. Drawn with
matplotlib's object API (no backend is chosen, nothing global is changed).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import matplotlib

from balance_opt._util.confined import make_dirs
from balance_opt.reasons import marker as reason_marker
from balance_opt.report.columns import cell
from balance_opt.report.plots import (
    STYLE,
    add_notes,
    figure_title,
    limit_handles,
    limit_notes,
    quantity_text,
    save,
    say_hidden,
    strategy_color,
    subplots,
)
from balance_opt.report.rows import pose_name, strategy_order
from balance_opt.report.words import quantity

__all__ = ["draw_sweeps", "bound_label", "sweep_axis"]

MAX_PANELS = 30  # a figure of more panels is not drawn (draw_sweeps)


def _panels(rows: list[dict], key: str, others: list[str]) -> dict[tuple, list[dict]]:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        ctx = (r["pose"], r["y_target"], *(r.get(k) for k in others))
        groups.setdefault(ctx, []).append(r)
    return groups


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def sweep_axis(key: str, values: list) -> tuple[str, dict, list[str] | None]:
    """How a swept key is drawn along x: its label, the position of each value and, for values
    that are not numbers, their tick labels.

    Parameters
    ----------
    key : str
        The ``sweep:`` key path, e.g. ``robot.rot[1]`` or ``criteria.torque_limit``.
    values : list
        Its values as the study lists them.

    Returns
    -------
    label : str
        The quantity in words and its unit in brackets, e.g. ``"Region of Trust, toe edge [m]"``;
        for a list of which one entry varies, that entry (``"torque limit of joint 1 [N m]
        (joints 2, 3: none)"``).
    where : dict
        A value as the tables hold it (:func:`balance_opt.report.columns.cell`) -> its x position.
    ticks : list of str or None
        Tick labels, one per value, where the values are not numbers (else None).
    """
    what, unit = quantity(key)
    shown = f" [{unit}]" if unit else ""
    if all(_is_number(v) for v in values):
        return f"{what}{shown}", {cell(v): float(v) for v in values}, None
    if values and all(isinstance(v, list) for v in values) and len({len(v) for v in values}) == 1:
        size = len(values[0])
        varying = [i for i in range(size) if len({repr(v[i]) for v in values}) > 1]
        if len(varying) == 1 and all(_is_number(v[varying[0]]) for v in values):
            i = varying[0]
            fixed = [k for k in range(size) if k != i]
            rest = ""
            if fixed:
                same = {repr(values[0][k]) for k in fixed}
                kept = "none" if same == {"None"} else ", ".join(str(values[0][k]) for k in fixed)
                rest = f" (joint{'s' if len(fixed) > 1 else ''} {', '.join(str(k + 1) for k in fixed)}: {kept})"
            return (f"{what} of joint {i + 1}{shown}{rest}", {cell(v): float(v[i]) for v in values}, None)
    ticks = [quantity_text(key, v).split(": ", 1)[-1].split(" = ", 1)[-1] for v in values]
    return f"{what}{shown}", {cell(v): float(k) for k, v in enumerate(values)}, ticks


def _draw_panel(ax, rows: list[dict], key: str, where: dict, order: list[str]) -> set[str]:
    seen: set[str] = set()
    for s in order:
        mine = sorted((r for r in rows if r["strategy"] == s), key=lambda r: where[r[key]])
        if not mine:
            continue
        color = strategy_color(s, order)
        x = [where[r[key]] for r in mine]
        for side, ls, filled in (("plus", "-", True), ("minus", "--", False)):
            y = [r[f"p_{side}"] for r in mine]
            ax.plot(x, y, ls, color=color, lw=1.3, label=f"{s.upper()}: {'$p^+$' if side == 'plus' else '$p^-$'}")
            for xi, yi, r in zip(x, y, mine):
                reason = r.get(f"limit_{side}_reason")
                marker = "o"
                if isinstance(reason, str) and reason:  # none where the bound was found without its limits
                    marker = reason_marker(reason)
                    seen.add(reason)
                ax.plot([xi], [yi], marker, color=color, ms=4.5, mfc=color if filled else "white", mew=1.0)
    ax.axhline(0.0, color="k", lw=0.6)
    return seen


def _legend(ax, reasons: set[str], hidden: dict[tuple[str, str], int], panels: int) -> None:
    """The curves' legend (saying which lies under which, in how many panels) and the limits'."""
    handles, labels = ax.get_legend_handles_labels()
    labels = [lb.split(" (under ")[0] for lb in labels]
    for k, lb in enumerate(labels):
        over = [(o, count) for (h, o), count in hidden.items() if h == lb]
        if over:
            o, count = max(over, key=lambda oc: oc[1])
            labels[k] = f"{lb} (under {o}" + ("" if count == panels else f" in {count} of {panels} panels") + ")"
    first = ax.legend(handles, labels, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    if reasons:
        ax.add_artist(first)
        ax.legend(handles=limit_handles(reasons), fontsize=7, loc="lower left", bbox_to_anchor=(1.01, 0.0),
                  title="bound limited by (filled $p^+$, open $p^-$)", title_fontsize=7)


def bound_label(config: dict | None) -> str:
    """The y label: what p is under the study's ``perturbation`` (the paper's impulse at the CoM by default).

    Parameters
    ----------
    config : dict or None
        The study's configuration (its ``perturbation``).

    Returns
    -------
    str
        The label with its unit [kg m/s].
    """
    push = (config or {}).get("perturbation") or {}
    if push.get("kind") == "pulse":
        return "pulse impulse F x duration [kg m/s]"
    if push.get("height") is not None or push.get("link") is not None:
        return "impulse at the push point [kg m/s]"
    return "impulse at the CoM [kg m/s]"


def _figure(key: str, groups: dict[tuple, list[dict]], values: list, others: list[str], manifest: dict):
    rows = [r for group in groups.values() for r in group]
    contexts = sorted(groups, key=repr)
    ncols = min(len(contexts), 3)
    nrows = math.ceil(len(contexts) / ncols)
    fig, axes = subplots(nrows, ncols, figsize=(4.6 * ncols + 1.6, 3.4 * nrows), squeeze=False)
    fig.set_layout_engine("constrained")
    axes = axes.ravel()
    label, where, ticks = sweep_axis(key, values)
    order = strategy_order({r["strategy"] for r in rows})
    reasons: set[str] = set()
    ylabel = bound_label(manifest.get("config"))
    for ax, ctx in zip(axes, contexts):
        reasons |= _draw_panel(ax, groups[ctx], key, where, order)
        extra = "".join(f", {quantity_text(k, v)}" for k, v in zip(others, ctx[2:]))
        ax.set_title(f"{pose_name(ctx[0])} pose, $y_\\mathrm{{CoM}}$ = {ctx[1]:g} m{extra}", fontsize=8)
        ax.set_xlabel(label)
        ax.set_ylabel(ylabel)
        if ticks is not None:  # values that are not numbers (names, lists): one tick each, slanted
            ax.set_xticks(list(where.values()), ticks, rotation=20, ha="right", fontsize=7)
    for ax in axes[len(contexts):]:
        ax.set_visible(False)
    fig.canvas.draw()  # the layout, so that the curves are compared as drawn
    hidden: dict[tuple[str, str], int] = {}
    for ax in axes[:len(contexts)]:
        for h, o in say_hidden(ax).items():
            hidden[(h, o)] = hidden.get((h, o), 0) + 1
    _legend(axes[min(ncols, len(contexts)) - 1], reasons, hidden, len(contexts))
    what = quantity(key)[0]
    fig.suptitle(figure_title(manifest, "", f"perturbation bounds against the {what}"), fontsize=9)
    add_notes(fig, limit_notes([r for ctx in contexts for r in groups[ctx]], manifest, where=key))
    return fig


def draw_sweeps(tables: dict, manifest: dict, folder: Path, log=None) -> list[Path]:
    """The sweep figures of a study (none without ``sweep``): one per swept key, see the module docstring.
    A key whose figure would need more than :data:`MAX_PANELS` panels (many heights and other swept keys)
    is not drawn; ``log`` (a callable taking a message; default: none) says so.

    Parameters
    ----------
    tables : dict
        The study's tables (its ``bounds`` rows hold the swept keys as columns).
    manifest : dict
        Its manifest (``sweep``, ``config``, ``name``).
    folder : Path
        Where the figures are written (created if missing, its parent must exist).
    log : callable, optional
        Told of each key whose figure is not drawn for its number of panels.

    Returns
    -------
    list of Path
        The files written (PDF and PNG per key).
    """
    sweep = manifest.get("sweep") or {}
    rows = [r for r in tables.get("bounds") or [] if r.get("task_status") == "ok" and not r.get("locked")]
    if not sweep or not rows:
        return []
    folder = Path(folder)
    make_dirs(folder, folder.parent)  # no link followed
    written: list[Path] = []
    for key, values in sweep.items():
        others = [k for k in sweep if k != key]
        groups = _panels(rows, key, others)
        if len(groups) > MAX_PANELS:
            if log is not None:
                log(f"the sweep figure of {key} is not drawn: it would need {len(groups)} panels (at most "
                    f"{MAX_PANELS}: one per pose, height and value of the other swept keys); its bounds are in "
                    f"tables/bounds.csv")
            continue
        with matplotlib.rc_context(STYLE):
            fig = _figure(key, groups, values, others, manifest)
            written += save(fig, folder / f"sweep_{re.sub(r'[^A-Za-z0-9_.=-]', '_', key)}")
    return written
