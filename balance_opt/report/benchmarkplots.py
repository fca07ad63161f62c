"""The figure of the controller benchmark (``studies/beyond/controllers.yaml``): each law's mean score per
condition as a table of coloured cells.

A law's score in one case (robot, height, condition) is its min(p+, -p-) over the best of the benchmark's
laws there (:func:`balance_opt.study.quantities.controllers_ranking`), so 1 is the best law; a cell holds the
mean over the cases and the law's rank in that condition. Drawn with matplotlib's object API (no backend is
chosen, nothing global is changed).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib
import numpy as np

from balance_opt.report.plots import STYLE, add_notes, save, subplots

__all__ = ["draw_ranking", "CONDITION_WORDS"]

# A condition's parts (balance_opt.study.quantities.CONDITIONS) in words, for the column labels.
CONDITION_WORDS = {"nominal": "impulse", "pulse": "pulse", "error": "model error", "delay": "delay"}


def _label(condition: str) -> str:
    return "\n+ ".join(CONDITION_WORDS.get(part, part) for part in condition.split("+"))


def draw_ranking(ranking: list[dict], conditions: Sequence[str], path: str | Path, note: str = "",
                 formats: Sequence[str] | None = None) -> list[Path]:
    """Draw the laws' mean scores (rows) per condition (columns), each cell coloured by its score and
    labelled with it and the law's rank, and write it to ``path`` (PDF and PNG unless ``formats``).

    Parameters
    ----------
    ranking : list of dict
        :func:`~balance_opt.study.quantities.controllers_ranking`'s rows: ``name``, ``score`` and ``rank``
        (condition -> mean score [-] and rank; a score of None leaves its cell blank).
    conditions : sequence of str
        The columns, condition names (``nominal``, ``pulse+error``, ...).
    path : str or Path
        The file to write, its suffix ignored unless ``formats`` is not given (see
        :func:`balance_opt.report.plots.save`).
    note : str
        A line under the figure (what a score is, the cases counted).
    formats : sequence of str, optional
        File formats, e.g. ``("pdf", "png")``.

    Returns
    -------
    list of Path
        The files written.
    """
    scores = np.array([[np.nan if law["score"].get(c) is None else law["score"][c] for c in conditions]
                       for law in ranking], dtype=float)
    with matplotlib.rc_context(STYLE | {"axes.grid": False}):
        fig, ax = subplots(figsize=(1.05 * len(conditions) + 2.2, 0.42 * len(ranking) + 1.6))
        image = ax.imshow(np.ma.masked_invalid(scores), cmap="viridis", vmin=0.0, vmax=1.0, aspect="auto")
        for i, law in enumerate(ranking):
            for j, c in enumerate(conditions):
                if np.isnan(scores[i, j]):
                    continue
                dark = scores[i, j] < 0.6  # light text on the dark end of viridis
                ax.text(j, i, f"{scores[i, j]:.2f} ({law['rank'][c]})", ha="center", va="center", fontsize=7.5,
                        color="white" if dark else "black")
        ax.set_xticks(range(len(conditions)), [_label(c) for c in conditions], fontsize=7)
        ax.set_yticks(range(len(ranking)), [law["name"] for law in ranking])
        ax.tick_params(length=0)
        for side in ("left", "bottom"):
            ax.spines[side].set_visible(False)
        ax.set_title("mean score (rank): min(p+, -p-) over the best law's, per robot and height", fontsize=8)
        bar = fig.colorbar(image, ax=ax, fraction=0.04, pad=0.02)
        bar.set_label("score [-]")
        if note:
            add_notes(fig, [note])
        return save(fig, path, formats)
