"""Progress bars on stderr: a study run's (task counts, a time-left estimate weighted by task class) and
any long loop's (:func:`bar`, tqdm's own time-left estimate), hidden where stderr is no terminal or
output is quieted (:func:`set_quiet`, the command line's ``--quiet``)."""

from __future__ import annotations

import sys
from collections.abc import Iterable

import numpy as np

# Expected seconds per task class before any has been timed (for the time-left estimate).
DEFAULT_COST = {"pose:effort": 0.2, "pose:robust": 20.0, "pose:maximin": 20.0, "bound": 0.5, "trajectory": 0.5,
                "map_row": 1.0, "viability": 40.0}


_QUIET = [False]  # set by the command line's --quiet


def set_quiet(quiet: bool) -> None:
    """Hide every progress bar whose caller did not ask for it explicitly (``--quiet``)."""
    _QUIET[0] = bool(quiet)


def shown(enabled: bool | None = None) -> bool:
    """Whether a bar is drawn: ``enabled`` where given, else only on a terminal and not quieted."""
    if enabled is not None:
        return bool(enabled)
    return not _QUIET[0] and sys.stderr.isatty()


def bar(total: int, desc: str, unit: str, enabled: bool | None = None):
    """A tqdm bar on stderr over ``total`` steps (``unit``), with elapsed time and time left.

    Parameters
    ----------
    total : int
        The number of steps.
    desc : str
        What is counted, shown before the bar.
    unit : str
        The name of one step (``row``, ``frame``, ...).
    enabled : bool, optional
        Draw it (True) or not (False); None: only on a terminal and unless quieted.

    Returns
    -------
    tqdm.tqdm
        Call ``update(k)`` after k steps and ``close()`` at the end (or use it as a context manager).
    """
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=not shown(enabled), dynamic_ncols=True,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} {unit}s "
                           "[{elapsed} elapsed, {remaining} left{postfix}]")


class Progress:
    """A tqdm bar over task counts with a time-left estimate weighted by task class."""

    def __init__(self, total: int, workers: int, enabled: bool | None):
        from tqdm import tqdm

        self.workers = max(workers, 1)
        self.times: dict[str, list[float]] = {}
        self.failed = 0
        disable = not shown(enabled)
        self.bar = tqdm(total=total, unit="task", file=sys.stderr, disable=disable, dynamic_ncols=True,
                        bar_format="{desc}{percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} tasks "
                                   "[{elapsed} elapsed{postfix}]")
        self.bar.set_description_str("study ")
        self.bar.set_postfix_str("estimating time left")

    def observe(self, cost: str, seconds: float) -> None:
        self.times.setdefault(cost, []).append(seconds)

    def expected(self, cost: str) -> float:
        seen = self.times.get(cost)
        if seen:
            return float(np.mean(seen))
        return DEFAULT_COST.get(cost, DEFAULT_COST.get(cost.split(":")[0], 1.0))

    def refresh(self, done: int, remaining: Iterable[str], running: Iterable[tuple[str, float]]) -> None:
        work = sum(self.expected(c) for c in remaining)
        work += sum(max(self.expected(c) - age, 0.0) for c, age in running)
        self.bar.n = done
        fail = f", {self.failed} failed" if self.failed else ""
        self.bar.set_postfix_str(f"~{_hms(work / self.workers)} left{fail}", refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()


def _hms(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


