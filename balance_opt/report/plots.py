"""Figures in one consistent style, written as PDF (vector) and/or PNG with pinned metadata (reproducible bytes)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from balance_opt._util.atomic import atomic_write
from balance_opt._util.confined import make_dirs
from balance_opt.errors import ConfigError
from balance_opt.report.rows import strategy_order

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

__all__ = ["STYLE", "STRATEGY_COLORS", "strategy_color", "strategy_order", "save", "figure_paths", "joint_style",
           "plot_trajectory", "subplots"]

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


# line styles of the joint torques tau_1..tau_n: distinct for any n (none is reused)
_JOINT_DASHES = ["-", "--", "-.", (0, (1, 1.2)), (0, (5, 1.5, 1, 1.5, 1, 1.5)), (0, (8, 2))]


def joint_style(i: int):
    """The line style of the torque of joint i (0-based): fixed for the first six, then longer dash patterns."""
    if i < len(_JOINT_DASHES):
        return _JOINT_DASHES[i]
    return (0, (2 + i, 1.5) + (1, 1.5) * (i - len(_JOINT_DASHES) + 1))


def plot_trajectory(trajectories: Sequence, path: str | Path, rot: Sequence[float] | None = None,
                    title: str | None = None, foot: Sequence[float] | None = None,
                    after_failure: float = 0.3, formats: Sequence[str] | None = None) -> list[Path]:
    """The paper's Fig. 5: (a) joint torques over time, (b) CoP and CoM x over time, per strategy.

    ``trajectories`` are :class:`balance_opt.sim.simulator.Trajectory` objects (or anything with
    ``t``, ``tau``, ``cop``, ``com``, ``strategy`` and ``outcome.survived/reason/t_fail``).
    Colour: the strategy; line style: the joint (tau_1 solid, tau_2 dashed, ..., distinct for any n)
    and in (b) the CoP (solid) or x_CoM (dashed). A run that fails is drawn up to its failure
    (a red cross) and, faint and thin, for ``after_failure`` seconds beyond it (what the model
    would do next, although the run has failed). ``rot`` is shaded (the CoP held on its edge stays
    visible) and ``foot`` drawn as grey lines [m]; legends sit outside the axes. ``formats``: see
    :func:`save`."""
    with matplotlib.rc_context(STYLE):
        fig, (ax_tau, ax_cop) = subplots(2, 1, sharex=True, figsize=(6.4, 6.2))
        cop_seen, tau_seen = [], []
        for tr in trajectories:
            color = strategy_color(tr.strategy, [t.strategy for t in trajectories])
            o = tr.outcome
            if o.survived:
                label, lw, alpha = f"{tr.strategy.upper()} (recovers)", 1.2, 1.0
            else:
                when = "" if o.t_fail is None else f" at {o.t_fail:.2f} s"
                label, lw, alpha = f"{tr.strategy.upper()} (fails: {o.reason}{when})", 1.0, 0.8
            n = tr.tau.shape[1]
            end = after = len(tr.t)
            if not o.survived and o.t_fail is not None:
                end = min(int(np.searchsorted(tr.t, o.t_fail, side="right")), len(tr.t))
                after = min(int(np.searchsorted(tr.t, o.t_fail + after_failure, side="right")), len(tr.t))
            pieces = [(slice(0, max(end, 1)), True)]
            if after > end:
                pieces.append((slice(max(end - 1, 0), after), False))
            for part, before in pieces:
                w, a = (lw, alpha) if before else (0.6, 0.3)
                for i in range(n):
                    ax_tau.plot(tr.t[part], tr.tau[part, i], ls=joint_style(i), color=color, lw=w, alpha=a,
                                label=(f"{label}: tau_{i + 1}" if n > 1 else label) if before else None)
                ax_cop.plot(tr.t[part], tr.cop[part], "-", color=color, lw=w + 0.2, alpha=a,
                            label=f"{label}: CoP xi_x" if before else None)
                ax_cop.plot(tr.t[part], tr.com[part, 0], "--", color=color, lw=w, alpha=a,
                            label=f"{label}: x_CoM" if before else None)
            cop_seen.append(np.r_[tr.cop[:after], tr.com[:after, 0]])
            tau_seen.append(tr.tau[: max(end, 1)])
            if not o.survived and o.t_fail is not None:
                k = min(int(np.searchsorted(tr.t, o.t_fail)), len(tr.t) - 1)
                ax_cop.plot(tr.t[k], tr.cop[k], "x", color="tab:red", ms=7, mew=1.5)
                ax_tau.plot(tr.t[k], tr.tau[k, 0], "x", color="tab:red", ms=7, mew=1.5)
        if rot is not None:
            ax_cop.axhspan(rot[0], rot[1], color="tab:green", alpha=0.12, lw=0, zorder=0,
                           label=f"Region of Trust [{rot[0]:g}, {rot[1]:g}] m")
        if foot is not None:
            for k, edge in enumerate(foot):
                ax_cop.axhline(edge, color="0.5", lw=0.8, ls="-.", zorder=0,
                               label=f"support polygon (heel, toe) [{foot[0]:g}, {foot[1]:g}] m" if k == 0 else None)
        if cop_seen:  # keep the interesting band visible when a failed run's CoP runs away
            lo = min(float(np.nanmin(c)) for c in cop_seen)
            hi = max(float(np.nanmax(c)) for c in cop_seen)
            edges = list(rot or ()) + list(foot or ())
            band = (min([lo] + edges), max([hi] + edges))
            lim_lo = max(band[0], (foot[0] if foot is not None else lo) - 0.15)
            lim_hi = min(band[1], (foot[1] if foot is not None else hi) + 0.15)
            ax_cop.set_ylim(lim_lo - 0.01, lim_hi + 0.01)
        if tau_seen:  # the torques up to the failures set the scale; what comes after may run off
            lo = min(float(np.nanmin(v)) for v in tau_seen)
            hi = max(float(np.nanmax(v)) for v in tau_seen)
            pad = 0.1 * max(hi - lo, 1.0)
            ax_tau.set_ylim(lo - pad, hi + pad)
        ax_tau.set_ylabel("joint torque tau [N m]")
        ax_cop.set_ylabel("CoP xi_x and x_CoM [m]")
        ax_cop.set_xlabel("time t [s]")
        ax_tau.set_title("(a) joint torques" if title is None else title, fontsize=9)
        ax_cop.set_title("(b) CoP (solid) and CoM x (dashed); faint: after a failure (x)", fontsize=9)
        for ax in (ax_tau, ax_cop):
            ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        return save(fig, path) if formats is None else save(fig, path, formats)
