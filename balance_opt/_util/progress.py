"""The progress bar of a run: task counts and a time-left estimate weighted by task class."""

from __future__ import annotations

import sys
from collections.abc import Iterable

import numpy as np

# Expected seconds per task class before any has been timed (for the time-left estimate).
DEFAULT_COST = {"pose:effort": 0.2, "pose:robust": 20.0, "pose:maximin": 20.0, "bound": 0.5, "trajectory": 0.5,
                "map_row": 1.0}


class Progress:
    """A tqdm bar over task counts with a time-left estimate weighted by task class."""

    def __init__(self, total: int, workers: int, enabled: bool | None):
        from tqdm import tqdm

        self.workers = max(workers, 1)
        self.times: dict[str, list[float]] = {}
        self.failed = 0
        disable = (not sys.stderr.isatty()) if enabled is None else not enabled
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


