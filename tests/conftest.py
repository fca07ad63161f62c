"""Shared test plumbing: a recorder for the largest deviations against the
independent references, printed in pytest's terminal summary."""

from __future__ import annotations

import pytest

_DEVIATIONS: dict[str, float] = {}


@pytest.fixture
def record_deviation():
    """``record_deviation(topic, value)`` keeps the largest value seen per topic."""

    def record(topic: str, value: float) -> float:
        value = float(value)
        _DEVIATIONS[topic] = max(_DEVIATIONS.get(topic, 0.0), value)
        return value

    return record


def pytest_terminal_summary(terminalreporter):
    if not _DEVIATIONS:
        return
    terminalreporter.section("largest deviations against the independent references")
    for topic in sorted(_DEVIATIONS):
        terminalreporter.write_line(f"{topic:60s} {_DEVIATIONS[topic]:.3e}")
