"""The basics every report query shares (:mod:`balance_opt.study.document`, :mod:`balance_opt.study.quantities`):
row matching with a tolerance, the relative gain, and the error a query that finds nothing raises."""

from __future__ import annotations

import math
from typing import Any, Iterable

from balance_opt.errors import ConfigError

__all__ = ["HEIGHT_TOL", "ReportError", "equal", "gain", "where", "values"]

HEIGHT_TOL = 1e-9  # [m] two heights (or any query value) closer than this, relatively, are the same


class ReportError(ConfigError):
    """A template names a folder, a table or a row the results do not hold (the message says which)."""


def equal(a: Any, b: Any) -> bool:
    """Whether a cell equals a queried value: numbers to :data:`HEIGHT_TOL` (relative), anything else exactly."""
    if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None:
        return a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return abs(a - b) <= HEIGHT_TOL * max(1.0, abs(a), abs(b))
    return a == b


def gain(a: float, b: float) -> float:
    """The relative gain of magnitude ``a`` over ``b``: ``|a| / |b| - 1`` (inf where b = 0)."""
    return abs(a) / abs(b) - 1.0 if b else math.inf


def where(rows: Iterable[dict], **match: Any) -> list[dict]:
    """The rows whose columns equal ``match`` (numbers to :data:`HEIGHT_TOL`)."""
    return [row for row in rows if all(equal(row.get(k), v) for k, v in match.items())]


def values(rows: Iterable[dict], name: str) -> list:
    """Column ``name`` of ``rows`` (None left out)."""
    return [row[name] for row in rows if row.get(name) is not None]
