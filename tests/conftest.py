"""Shared test plumbing: the models and poses that many test files use (defined once here),
and a recorder for the largest deviations against the independent references, printed in
pytest's terminal summary."""

from __future__ import annotations

import os

import numpy as np
import pytest

# The viability NLP through CasADi's virtual machine: compiling it takes seconds to minutes per problem shape
# (chain layout, mesh, push kind), and the tests build dozens of shapes; test_viability_compiled.py checks the
# compiled path against this one. Set BALANCE_OPT_COMPILE_NLP=1 to run every test on the compiled path.
os.environ.setdefault("BALANCE_OPT_COMPILE_NLP", "0")
# A test process of several (pytest -n) is one of as many processes as cores: its compiled simulations keep to
# one thread, as a pool worker's do (the tests of the second thread ask for it themselves).
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("BALANCE_OPT_THREADS", "1")

# The least-effort pose of Atlas at y_CoM = 0.76 m [rad] (absolute link angles from the vertical).
Q_SSE = (0.3546, 1.2473, 1.6096)

_DEVIATIONS: dict[str, float] = {}

# The fast subset (-m "not slow") keeps tests that take at most this much CPU time [s] in this process
# (with the subprocesses it waited for; fixtures' setup and teardown are not counted); a longer unmarked test is listed
# at the end of the run so that it gets the marker.
SLOW_CPU_S = 2.0
_UNMARKED_SLOW: dict[str, float] = {}


@pytest.fixture(scope="session")
def atlas():
    """The built-in 3-link Atlas model (:meth:`balance_opt.Robot.atlas`), compiled once per run."""
    from balance_opt import Model, Robot

    return Model(Robot.atlas())


@pytest.fixture
def q_sse() -> np.ndarray:
    """The least-effort pose of Atlas at y_CoM = 0.76 m [rad], a fresh array per test."""
    return np.array(Q_SSE)


@pytest.fixture(scope="session")
def one_link_robot():
    """A one-link inverted pendulum: 60 kg, 5 kg m^2 about its CoM, 1 m long, CoM 0.9 m above the ankle."""
    from balance_opt import Link, Robot

    return Robot(links=(Link(mass=60.0, inertia=5.0, length=1.0, com=0.9, name="body"),), name="one-link")


@pytest.fixture(scope="session")
def one_link(one_link_robot):
    """The model of :func:`one_link_robot`."""
    from balance_opt import Model

    return Model(one_link_robot)


@pytest.fixture
def record_deviation():
    """``record_deviation(topic, value)`` keeps the largest value seen per topic."""

    def record(topic: str, value: float) -> float:
        value = float(value)
        _DEVIATIONS[topic] = max(_DEVIATIONS.get(topic, 0.0), value)
        return value

    return record


def _cpu() -> float:
    """CPU time [s] of this process and of its children that ended (a command-line test's subprocess)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    start = _cpu()
    yield
    used = _cpu() - start
    if used > SLOW_CPU_S and item.get_closest_marker("slow") is None:
        _UNMARKED_SLOW[item.nodeid] = used


def pytest_terminal_summary(terminalreporter):
    if _UNMARKED_SLOW:
        terminalreporter.section(f"tests over {SLOW_CPU_S:g} s CPU without the slow marker")
        for nodeid, used in sorted(_UNMARKED_SLOW.items(), key=lambda kv: -kv[1]):
            terminalreporter.write_line(f"{used:7.1f} s  {nodeid}")
    if not _DEVIATIONS:
        return
    terminalreporter.section("largest deviations against the independent references")
    for topic in sorted(_DEVIATIONS):
        terminalreporter.write_line(f"{topic:60s} {_DEVIATIONS[topic]:.3e}")
