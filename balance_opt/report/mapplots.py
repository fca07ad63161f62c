"""Figures of survival maps and basin slices (PDF and PNG, the style of :mod:`balance_opt.report.plots`)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib
import numpy as np
from matplotlib import patheffects
from matplotlib.artist import Artist
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from balance_opt.analysis.maps import BasinSlice, SurvivalMap
from balance_opt.reasons import OTHER, REASONS
from balance_opt.reasons import index as reason_index
from balance_opt.report.plots import STYLE, figure_title, save, subplots
from balance_opt.report.rows import ok, pose_name, strategy_order
from balance_opt.report.words import mathtext, quantity

__all__ = ["plot_maps", "plot_basins", "draw_maps"]

AXIS_LABELS = {"height": "push point height above the ankle [m]", "y_com": r"CoM height $y_\mathrm{CoM}$ [m]"}
# a cell's value is its reason's position in the table, so the table's colours in its order map it
_CMAP = ListedColormap([r.colour for r in REASONS])
_NORM = BoundaryNorm(np.arange(len(REASONS) + 1) - 0.5, len(REASONS))


def _edges(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, float)
    if v.size == 1:
        return np.array([v[0] - 0.05, v[0] + 0.05])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.r_[v[0] - (mid[0] - v[0]), mid, v[-1] + (v[-1] - mid[-1])]


def _legend(fig, used: set[int], bound: bool = True) -> None:
    handles: list[Artist] = [Patch(color=REASONS[k].colour, label=mathtext(REASONS[k].label)) for k in sorted(used)]
    if bound:
        handles.append(Line2D([], [], color="k", marker="|", ls="none", ms=8, label="bisected bound"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=7,
               bbox_to_anchor=(0.5, -0.02))


def _axis_label(axis: str) -> str:
    """The y label of a map over a criterion (``fall_angle``, ``q_tol``, ...): the quantity and its unit."""
    what, unit = quantity(f"criteria.{axis}")
    return f"{what} [{unit}]" if unit else what


def _panels(count: int):
    """A row of ``count`` axes sharing y, one per strategy."""
    return subplots(1, count, figsize=(3.2 * count + 0.6, 3.6), sharey=True, squeeze=False)


def _cells(ax, x: np.ndarray, y: np.ndarray, reasons: np.ndarray) -> set[int]:
    """Outcome cells coloured by reason; returns the reasons drawn."""
    ax.pcolormesh(_edges(x), _edges(y), reasons, cmap=_CMAP, norm=_NORM, shading="flat")
    return set(np.unique(reasons).tolist())


def plot_maps(maps: Sequence[SurvivalMap], path: str | Path, title: str | None = None) -> list[Path]:
    """Survival maps side by side (one panel per strategy): cells coloured by outcome, the
    bisected bounds of each row as black ticks; for push-height maps the CoM height dashed."""
    with matplotlib.rc_context(STYLE):
        fig, axes = _panels(len(maps))
        used: set[int] = set()
        for ax, m in zip(axes[0], maps):
            used |= _cells(ax, m.pushes, m.values, m.reasons)
            for v, (bp, bm) in zip(m.values, m.bounds):
                for b in (bp, bm):
                    if m.pushes.min() <= b <= m.pushes.max():
                        ax.plot([b], [v], "k|", ms=6, mew=1.2)
            if m.axis == "height" and "com_height" in m.meta:
                ax.axhline(m.meta["com_height"], color="k", ls="--", lw=0.8)
                ax.text(m.pushes.min(), m.meta["com_height"], " CoM", va="bottom", fontsize=7)
            ax.set_title(m.strategy.upper(), fontsize=9)
            ax.set_xlabel("impulse [kg m/s]")
            ax.grid(False)
        axes[0][0].set_ylabel(AXIS_LABELS.get(maps[0].axis) or _axis_label(maps[0].axis))
        _legend(fig, used)
        if title:
            fig.suptitle(title, fontsize=9)
        fig.tight_layout(rect=(0, 0.08, 1, 1))
        return save(fig, path)


def plot_basins(slices: Sequence[BasinSlice], path: str | Path, title: str | None = None,
                viability=None) -> list[Path]:
    """Basin-of-attraction slices (theta_1 - theta_1,ref, dtheta_1) side by side: cells coloured by
    outcome, the push line (states right after CoM pushes) and the LIPM capture-point region; with
    ``viability`` (a :class:`balance_opt.viability.region.ViabilitySlice`), the certified viability region's
    edges (white-edged black line with crosses) and the NLP's (grey, dashed) on every panel."""
    with matplotlib.rc_context(STYLE):
        fig, axes = _panels(len(slices))
        used: set[int] = set()
        for ax, b in zip(axes[0], slices):
            used |= _cells(ax, b.angles, b.rates, b.reasons)
            ax.contour(b.angles, b.rates, b.capture.astype(float), levels=[0.5], colors="k", linestyles=":",
                       linewidths=1.0)
            inside = (b.push_line[:, 1] >= b.rates.min()) & (b.push_line[:, 1] <= b.rates.max())
            ax.plot(b.push_line[inside, 0], b.push_line[inside, 1], "k-", lw=2.0)
            if viability is not None:
                for j in (0, 1):
                    ax.plot(viability.angles, viability.nlp[:, j], "--", color="0.45", lw=1.0)
                    ax.plot(viability.angles, viability.certified[:, j], "-", color="k", lw=1.4, marker="x", ms=4,
                            path_effects=[patheffects.withStroke(linewidth=3.0, foreground="white")])
            ax.set_xlim(b.angles.min(), b.angles.max())
            ax.set_ylim(b.rates.min(), b.rates.max())
            ax.set_title(b.strategy.upper(), fontsize=9)
            ax.set_xlabel(r"$\theta_1 - \theta_{1,\mathrm{ref}}$ [rad]")
            ax.grid(False)
        axes[0][0].set_ylabel(r"$\dot\theta_1$ [rad/s] (other states at the setpoint)")
        _legend(fig, used, bound=False)
        if title:
            say = "solid: push line; dotted: LIPM capture point at the RoT edges"
            if viability is not None:
                say += ";\ncrosses: certified viability region's edges; dashed grey: the NLP's"
            fig.suptitle(f"{title}  ({say})", fontsize=8)
        fig.tight_layout(rect=(0, 0.08, 1, 1))
        return save(fig, path)


def draw_maps(tables: dict, manifest: dict, folder: Path) -> list[Path]:
    """One figure per (map, pose, height): the strategies' survival maps side by side (study ``maps``)."""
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
            reasons = np.full((values.size, pushes.size), reason_index(OTHER.name), dtype=int)
            bounds = np.full((values.size, 2), np.nan)
            for c in mine:
                i, j = np.searchsorted(values, c["value"]), np.searchsorted(pushes, c["push"])
                reasons[i, j] = reason_index(c["reason"])
                bounds[i] = (c["p_plus"], c["p_minus"])
            axis = mine[0]["axis"]
            meta = {}
            com = [p for p in ok(tables["poses"]) if p["pose"] == pose and p["y_target"] == y]
            if axis == "height" and com:
                meta["com_height"] = com[0]["y_com"]
            maps.append(SurvivalMap(s, axis, values, pushes, reasons, bounds, 0.0, 0.0, meta))
        stem = name + (f"_{pose}_y{y:g}" if several[name] else "")
        title = figure_title(manifest, "", f"survival map {name}: {pose_name(pose)} pose at "
                             f"$y_\\mathrm{{CoM}}$ = {y:g} m", tables)
        if name in specs and specs[name]["axis"] != "height":
            title += f" (over the {quantity('criteria.' + specs[name]['axis'])[0]})"
        written += plot_maps(maps, folder / stem, title=title)
    return written
