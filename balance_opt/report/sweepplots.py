"""The figure of a swept study: perturbation bounds against each swept value, per strategy.

One figure per swept key (``figures/sweep_<key>.pdf|png``): p+ (solid, filled markers) and p-
(dashed, open markers) [kg m/s] of every unlocked strategy against the key's values, one panel
per pose, CoM height and combination of the other swept keys. A point's marker names what limits
that bound (bounds.csv's ``limit_plus_reason`` / ``limit_minus_reason``). Drawn with matplotlib's
object API (no backend is chosen, nothing global is changed).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

__all__ = ["draw_sweeps"]

MAX_PANELS = 30


def _panels(rows: list[dict], key: str, others: list[str]) -> dict[tuple, list[dict]]:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        ctx = (r["pose"], r["y_target"], *(r.get(k) for k in others))
        groups.setdefault(ctx, []).append(r)
    return groups


def _positions(values: list) -> tuple[dict, list | None]:
    """x positions of swept values: the values themselves when they are numbers, else 0, 1, ..."""
    from balance_opt.report.columns import cell

    values = [cell(v) for v in values]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return {v: float(v) for v in values}, None
    return {v: float(i) for i, v in enumerate(values)}, [str(v) for v in values]


def _draw_panel(ax, rows: list[dict], key: str, where: dict, order: list[str]) -> set[str]:
    from balance_opt.reasons import marker as reason_marker
    from balance_opt.report.plots import strategy_color

    seen: set[str] = set()
    for s in order:
        mine = sorted((r for r in rows if r["strategy"] == s), key=lambda r: where[r[key]])
        if not mine:
            continue
        color = strategy_color(s, order)
        x = [where[r[key]] for r in mine]
        for side, ls, filled in (("plus", "-", True), ("minus", "--", False)):
            y = [r[f"p_{side}"] for r in mine]
            ax.plot(x, y, ls, color=color, lw=1.3, label=f"{s.upper()}: p{'+' if side == 'plus' else '-'}")
            for xi, yi, r in zip(x, y, mine):
                reason = r.get(f"limit_{side}_reason")
                marker = "o"
                if isinstance(reason, str) and reason:  # none where the bound was found without its limits
                    marker = reason_marker(reason)
                    seen.add(reason)
                ax.plot([xi], [yi], marker, color=color, ms=4.5, mfc=color if filled else "white", mew=1.0)
    ax.axhline(0.0, color="k", lw=0.6)
    return seen


def _legend(fig, ax, reasons: set[str]) -> None:
    from balance_opt.report.figures import limit_handles

    first = ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    if reasons:
        ax.add_artist(first)
        ax.legend(handles=limit_handles(reasons), fontsize=7, loc="lower left", bbox_to_anchor=(1.01, 0.0),
                  title="bound limited by (filled p+, open p-)", title_fontsize=7)


def bound_label(config: dict | None) -> str:
    """The y label: what p is under the study's ``perturbation`` (the paper's impulse at the CoM by default)."""
    push = (config or {}).get("perturbation") or {}
    if push.get("kind") == "pulse":
        return "pulse impulse F x duration [kg m/s]"
    if push.get("height") is not None or push.get("link") is not None:
        return "impulse at the push point [kg m/s]"
    return "impulse at the CoM [kg m/s]"


def _figure(key: str, rows: list[dict], values: list, others: list[str], ylabel: str = "impulse at the CoM [kg m/s]"):
    from balance_opt.report.plots import subplots
    from balance_opt.report.rows import strategy_order

    groups = _panels(rows, key, others)
    contexts = sorted(groups, key=repr)[:MAX_PANELS]
    ncols = min(len(contexts), 3)
    nrows = math.ceil(len(contexts) / ncols)
    fig, axes = subplots(nrows, ncols, figsize=(4.6 * ncols + 1.6, 3.4 * nrows), squeeze=False)
    fig.set_layout_engine("constrained")
    axes = axes.ravel()
    where, labels = _positions(values)
    order = strategy_order({r["strategy"] for r in rows})
    reasons: set[str] = set()
    for ax, ctx in zip(axes, contexts):
        reasons |= _draw_panel(ax, groups[ctx], key, where, order)
        extra = "".join(f", {k} = {v}" for k, v in zip(others, ctx[2:]))
        ax.set_title(f"{ctx[0]} pose, y_CoM = {ctx[1]:g} m{extra}", fontsize=8)
        ax.set_xlabel(key)
        ax.set_ylabel(ylabel)
        if labels is not None:  # values that are not numbers (lists, names): one tick each, slanted
            ax.set_xticks(list(where.values()), labels, rotation=25, ha="right", fontsize=7)
    for ax in axes[len(contexts):]:
        ax.set_visible(False)
    _legend(fig, axes[min(ncols, len(contexts)) - 1], reasons)
    fig.suptitle(f"perturbation bounds against {key}", fontsize=9)
    return fig


def draw_sweeps(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """The sweep figures of a study (none without ``sweep``): one per swept key, see the module docstring."""
    import matplotlib

    from balance_opt._util.confined import make_dirs
    from balance_opt.report.plots import STYLE, save

    sweep = manifest.get("sweep") or {}
    rows = [r for r in tables.get("bounds") or [] if r.get("task_status") == "ok" and not r.get("locked")]
    if not sweep or not rows:
        return []
    folder = Path(folder)
    make_dirs(folder, folder.parent)  # no link followed
    written: list[Path] = []
    for key, values in sweep.items():
        with matplotlib.rc_context(STYLE):
            fig = _figure(key, rows, values, [k for k in sweep if k != key], bound_label(manifest.get("config")))
            written += save(fig, folder / f"sweep_{re.sub(r'[^A-Za-z0-9_.=-]', '_', key)}")
    return written
