"""Figures in one consistent style, each written as PDF (vector) and PNG."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["STYLE", "STRATEGY_COLORS", "strategy_color", "strategy_order", "save", "plot_trajectory"]

STYLE = {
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


def strategy_order(names) -> list[str]:
    """Strategy names in drawing order: the built-ins in the registry's order, then the rest by name."""
    from .strategies import builtin_names

    first = builtin_names()
    names = set(names)
    return [s for s in first if s in names] + sorted(names - set(first))


def strategy_color(name: str, names=()) -> str:
    """The colour of a strategy: fixed for the built-ins; a user strategy's by its place among ``names``."""
    if name in STRATEGY_COLORS:
        return STRATEGY_COLORS[name]
    others = [s for s in strategy_order(set(names) | {name}) if s not in STRATEGY_COLORS]
    return _MORE_COLORS[others.index(name) % len(_MORE_COLORS)]


def save(fig, path: str | Path) -> list[Path]:
    """Write ``fig`` to ``path``; a path without a suffix, or with .pdf/.png, writes both PDF and PNG."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() in (".pdf", ".png", ""):
        stem = path.with_suffix("")
        outs = [stem.with_suffix(".pdf"), stem.with_suffix(".png")]
    else:
        outs = [path]
    for out in outs:
        fig.savefig(out)
    plt.close(fig)
    return outs


def plot_trajectory(trajectories: Sequence, path: str | Path, rot: Sequence[float] | None = None,
                    title: str | None = None, foot: Sequence[float] | None = None,
                    after_failure: float = 0.3) -> list[Path]:
    """The paper's Fig. 5: (a) joint torques over time, (b) CoP and CoM x over time, per strategy.

    ``trajectories`` are :class:`balance_opt.simulate.Trajectory` objects (or anything with
    ``t``, ``tau``, ``cop``, ``com``, ``strategy`` and ``outcome.survived/reason/t_fail``).
    A run that fails is drawn faded up to its failure time (marked by a cross), and dotted for
    ``after_failure`` seconds beyond it (what the model would do next, although the run has
    failed; a run that fails at once stays visible); ``rot`` and ``foot`` draw the Region of
    Trust and the support polygon [m]."""
    with plt.rc_context(STYLE):
        fig, (ax_tau, ax_cop) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 6.2))
        styles = ["-", "--", ":", "-."]
        cop_seen, tau_seen = [], []
        for tr in trajectories:
            color = strategy_color(tr.strategy, [t.strategy for t in trajectories])
            o = tr.outcome
            if o.survived:
                label, lw, alpha = f"{tr.strategy.upper()} (recovers)", 1.2, 1.0
            else:
                when = "" if o.t_fail is None else f" at {o.t_fail:.2f} s"
                label, lw, alpha = f"{tr.strategy.upper()} (fails: {o.reason}{when})", 0.8, 0.5
            n = tr.tau.shape[1]
            end = after = len(tr.t)
            if not o.survived and o.t_fail is not None:
                end = min(int(np.searchsorted(tr.t, o.t_fail, side="right")), len(tr.t))
                after = min(int(np.searchsorted(tr.t, o.t_fail + after_failure, side="right")), len(tr.t))
            pieces = [(slice(0, max(end, 1)), "solid", True)]
            if after > end:
                pieces.append((slice(max(end - 1, 0), after), "dotted", False))
            for part, ls, labelled in pieces:
                for i in range(n):
                    style = styles[i % 4] if ls == "solid" else ":"
                    ax_tau.plot(tr.t[part], tr.tau[part, i], style, color=color, lw=lw, alpha=alpha,
                                label=(f"{label}: tau_{i + 1}" if n > 1 else label) if labelled else None)
                ax_cop.plot(tr.t[part], tr.cop[part], "-" if ls == "solid" else ":", color=color, lw=lw + 0.2,
                            alpha=alpha, label=f"{label}: CoP xi_x" if labelled else None)
                ax_cop.plot(tr.t[part], tr.com[part, 0], "--" if ls == "solid" else ":", color=color, lw=lw,
                            alpha=alpha, label=f"{label}: x_CoM" if labelled else None)
            cop_seen.append(np.r_[tr.cop[:after], tr.com[:after, 0]])
            tau_seen.append(tr.tau[: max(end, 1)])
            if not o.survived and o.t_fail is not None:
                k = min(int(np.searchsorted(tr.t, o.t_fail)), len(tr.t) - 1)
                ax_cop.plot(tr.t[k], tr.cop[k], "x", color="tab:red", ms=7, mew=1.5)
                ax_tau.plot(tr.t[k], tr.tau[k, 0], "x", color="tab:red", ms=7, mew=1.5)
        if rot is not None:
            for edge in rot:
                ax_cop.axhline(edge, color="k", lw=0.8, ls=":")
            ax_cop.text(0.99, rot[1], "RoT edge ", va="bottom", ha="right", fontsize=7,
                        transform=ax_cop.get_yaxis_transform())
        if foot is not None:
            for edge in foot:
                ax_cop.axhline(edge, color="0.5", lw=0.8, ls="-.")
            ax_cop.text(0.99, foot[1], "toe ", va="bottom", ha="right", fontsize=7, color="0.4",
                        transform=ax_cop.get_yaxis_transform())
            if cop_seen:  # keep the interesting band visible when a failed run's CoP runs away
                lo = min(float(np.nanmin(c)) for c in cop_seen)
                hi = max(float(np.nanmax(c)) for c in cop_seen)
                ax_cop.set_ylim(max(lo, foot[0] - 0.15) - 0.01, min(hi, foot[1] + 0.15) + 0.01)
        if tau_seen:  # the torques up to the failures set the scale; what comes after may run off
            lo = min(float(np.nanmin(v)) for v in tau_seen)
            hi = max(float(np.nanmax(v)) for v in tau_seen)
            pad = 0.1 * max(hi - lo, 1.0)
            ax_tau.set_ylim(lo - pad, hi + pad)
        ax_tau.set_ylabel("joint torque tau [N m]")
        ax_cop.set_ylabel("CoP xi_x and x_CoM [m]")
        ax_cop.set_xlabel("time t [s]")
        ax_tau.set_title("(a) joint torques" if title is None else title, fontsize=9)
        ax_cop.set_title("(b) Center of Pressure (solid) and CoM x (dashed); dotted: after a failure", fontsize=9)
        ax_tau.legend(fontsize=6, ncol=2)
        ax_cop.legend(fontsize=6, ncol=2)
        return save(fig, path)
