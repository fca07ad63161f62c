"""Figures in one consistent style, each written as PDF (vector) and PNG."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["STYLE", "STRATEGY_COLORS", "save", "plot_trajectory"]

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
STRATEGY_COLORS = {"lqr": "tab:gray", "atr": "tab:blue", "utr": "tab:orange", "locked": "tab:green"}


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
                    title: str | None = None) -> list[Path]:
    """The paper's Fig. 5: (a) joint torques over time, (b) CoP and CoM x over time, per strategy."""
    with plt.rc_context(STYLE):
        fig, (ax_tau, ax_cop) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.6))
        for tr in trajectories:
            color = STRATEGY_COLORS.get(tr.strategy, None)
            label = tr.strategy.upper() + ("" if tr.outcome.survived else f" (fails: {tr.outcome.reason})")
            end = len(tr.t) if tr.outcome.t_fail is None else int(np.searchsorted(tr.t, tr.outcome.t_fail)) + 1
            styles = ["-", "--", ":", "-."]
            for i in range(tr.tau.shape[1]):
                ax_tau.plot(tr.t[:end], tr.tau[:end, i], styles[i % 4], color=color,
                            label=f"{label}: tau_{i + 1}" if tr.tau.shape[1] > 1 else label, lw=1.1)
            ax_cop.plot(tr.t[:end], tr.cop[:end], "-", color=color, label=f"{label}: CoP xi_x", lw=1.2)
            ax_cop.plot(tr.t[:end], tr.com[:end, 0], "--", color=color, label=f"{label}: x_CoM", lw=1.0)
        if rot is not None:
            for edge in rot:
                ax_cop.axhline(edge, color="k", lw=0.8, ls=":")
            ax_cop.text(0.99, rot[1], " RoT edge", va="bottom", ha="right", transform=ax_cop.get_yaxis_transform())
        ax_tau.set_ylabel("joint torque tau [N m]")
        ax_cop.set_ylabel("x [m]")
        ax_cop.set_xlabel("time t [s]")
        ax_tau.set_title("(a) joint torques" if title is None else title)
        ax_cop.set_title("(b) Center of Pressure and CoM x")
        ax_tau.legend(fontsize=7, ncol=2)
        ax_cop.legend(fontsize=7, ncol=2)
        return save(fig, path)
