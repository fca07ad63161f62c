"""The bracket's arithmetic: a confirmed bracket ``[lo, tol_above(lo, tol)]`` is closed (no run is spent
closing a bracket that rounding left 1 ulp wider than tol), and the t = 0+ crossings of the fast path are
the real roots of their quadratics (against numpy's companion-matrix roots) and put the CoP right after the
push on the RoT edge (against the model's own CoP)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from balance_opt import Model, Robot
from balance_opt.bounds.bracket import Side, search, tol_above
from balance_opt.bounds.fast import _cop0_crossings, _real_roots
from balance_opt.sim.simulator import Simulator


def test_a_bracket_of_lo_and_tol_above_is_closed():
    rng = np.random.default_rng(3)
    widened = 0
    for lo, tol in zip(10 ** rng.uniform(-2, 2.5, 4000), 10 ** rng.uniform(-4, -1, 4000)):
        lo, tol = float(lo), float(tol)
        hi = tol_above(lo, tol)
        assert 0 < hi - lo <= tol and hi >= lo + tol - 4 * math.ulp(lo + tol)
        side = Side(+1, lo, tol, lo=lo, hi=hi)
        assert search(lambda pushes: pytest.fail("a closed bracket ran a push"), [side], tol, 1e3, []) == 0
        widened += (lo + tol) - lo > tol
    assert widened > 100  # the rounding this guards against is common, not hypothetical
    assert tol_above(99.995, 0.01, p_max=100.0) == 100.0


def test_real_roots_are_numpys_real_roots():
    rng = np.random.default_rng(5)
    cases = [rng.normal(size=3) * 10 ** rng.uniform(-3, 3, size=3) for _ in range(5000)]
    cases += [np.array([0.0, 2.0, -3.0]), np.array([1.0, -2.0, 1.0]), np.array([1.0, 0.0, 1.0])]
    for c in cases:
        expected = np.roots(c)
        expected = np.sort(expected[np.abs(expected.imag) < 1e-9 * np.maximum(1.0, np.abs(expected.real))].real)
        got = np.sort(_real_roots(c))
        assert got.size == expected.size, (c, got, expected)
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("q", [(0.25, 0.30, 0.20), (0.3546, 1.2473, 1.6096)])
def test_each_t0_crossing_puts_the_cop_on_an_edge_or_f_y_at_zero(q):
    """At each crossing push p the default law's CoP right after the push is at ``rot edge +- cop_tol``
    or its f_y is 0, by the model's own functions at the state the simulator starts from."""
    model = Model(Robot.atlas())
    sim = Simulator(model, np.array(q), "lqr")
    roots = _cop0_crossings(sim)
    assert roots.size >= 2 and np.any(roots > 0) and np.any(roots < 0)
    lo, hi = model.robot.rot
    edges = np.array([hi + sim.criteria.cop_tol, lo - sim.criteria.cop_tol])
    for p in roots:
        x0 = sim.initial_states([p])[0]
        qq, dq = x0[: model.n], x0[model.n :]
        tau = sim.controller.tau_ref - sim.controller.K @ np.concatenate([qq - sim.q_ref, dq])
        fy = model.grf(qq, dq, tau)[1]
        on_edge = np.min(np.abs(model.cop(qq, dq, tau) - edges)) < 1e-9 if abs(fy) > 1e-6 else True
        assert on_edge or abs(fy) < 1e-6 * model.robot.total_mass * 9.81, (p, fy)
